"""``bench --in-process SCENARIO`` and ``bench --env ID``: what closing the loop in process costs.

Both measure, in one process and in alternating slices of ``SLICE`` output periods (so that a
change of the machine's load hits both sides alike), the model stepping alone against the
same model stepping inside the loop, on the same configuration and mesh:

- ``--in-process SCENARIO``: the scenario's open loop (the model on the case's inputs, as
  ``hil --in-process`` runs its baseline) against its closed loop (the reference laws in a
  :class:`~drillstring_sim.closedloop.ClosedLoop`). The two runs' physics differ (a controlled
  string may stick less, and stepping through stick costs more Newton work), so the loop's own
  cost is given too: the time outside ``Simulator.advance`` per period.
- ``--env ID``: the model advanced with a constant action's inputs (its real-time factor: what
  the model costs on that mesh with those inputs) against the Gymnasium environment stepped with
  the same constant action: the same physics, so the ratio is the environment's overhead
  (measurements, observation, reward, record, the action's checks). A policy's own cost is not
  in it.

Each prints the real-time factors (simulated seconds per wall second of stepping), their ratio,
the overhead per period and the machine's load average before and after.
"""

from __future__ import annotations

import time
from typing import Any

from drillstring_sim.bench.common import machine

__all__ = ["SLICE", "format_result", "run_env_benchmark", "run_loop_benchmark"]

SLICE = 100  # output periods per slice


def _load() -> list[float]:
    return machine()["load_average"]


def run_loop_benchmark(scenario: str, periods: int | None = None) -> dict[str, Any]:
    """The scenario's open loop against its closed loop, interleaved (module docstring)."""
    from drillstring_sim.closedloop import ClosedLoop, reference_laws
    from drillstring_sim.hil.inprocess import scenario_config, scenario_controllers, warm_kernels
    from drillstring_sim.hil.scenario import load_scenario
    from drillstring_sim.model import Simulator

    scn = load_scenario(scenario)
    cfg = scenario_config(scn)
    warm_kernels(cfg)
    load0 = _load()
    open_loop = ClosedLoop(Simulator(cfg), [])
    closed = ClosedLoop(Simulator(cfg), reference_laws(cfg, scenario_controllers(scn)))
    period = float(closed.sim.output_period_s)
    n = round(scn.duration_s / period) if periods is None else int(periods)
    advance, refresh = closed.sim.advance, closed.sim.refresh_ahead
    inside = [0.0]  # the model's own time in the closed loop: advance and its refresh

    def timed(inputs: Any) -> Any:
        t0 = time.perf_counter()
        out = advance(inputs)
        inside[0] += time.perf_counter() - t0
        return out

    def timed_refresh() -> bool:
        t0 = time.perf_counter()
        done = refresh()
        inside[0] += time.perf_counter() - t0
        return done

    closed.sim.advance = timed  # type: ignore[method-assign]
    closed.sim.refresh_ahead = timed_refresh  # type: ignore[method-assign]
    t_open = t_closed = 0.0
    done = 0
    while done < n:
        k = min(SLICE, n - done)
        t0 = time.perf_counter()
        for _ in range(k):
            open_loop.step()
        t1 = time.perf_counter()
        for _ in range(k):
            closed.step()
        t2 = time.perf_counter()
        t_open += t1 - t0
        t_closed += t2 - t1
        done += k
    sim_s = n * period
    return {
        "benchmark": "in_process",
        "scenario": scn.name,
        "elements": closed.sim.info.n_elements,
        "periods": n,
        "model_rtf": sim_s / t_open,
        "closed_loop_rtf": sim_s / t_closed,
        "ratio": (sim_s / t_closed) / (sim_s / t_open),
        "loop_overhead_us_per_period": (t_closed - inside[0]) / n * 1e6,
        "note": "open and closed loop differ in physics; the overhead is the time outside "
        "Simulator.advance and refresh_ahead",
        "load_before": load0,
        "load_after": _load(),
    }


def run_env_benchmark(
    env_id: str, periods: int = 3000, overrides: tuple[str, ...] = ()
) -> dict[str, Any]:
    """The model with a constant action against the environment with it (module docstring)."""
    import gymnasium as gym
    import numpy as np

    import drillstring_sim.envs  # noqa: F401  (registers the ids)
    from drillstring_sim.hil.inprocess import warm_kernels
    from drillstring_sim.model import Simulator, StepInputs

    env = gym.make(env_id, overrides=list(overrides), disable_env_checker=True).unwrapped
    warm_kernels(env.cfg)
    action = np.array(env.task.neutral_action(env.cfg), dtype=np.float64)
    inputs = StepInputs(**dict(zip(env.action_names, action.tolist(), strict=True)))
    sim = Simulator(env.cfg)
    initial = sim.save_state()
    load0 = _load()
    env.reset(seed=0)
    sim.advance(inputs)  # the env's reset stepped its first period
    t_model = t_env = 0.0
    done = 0
    n = min(int(periods), env.episode_periods - 1)
    identical = True
    while done < n:
        k = min(SLICE, n - done)
        t0 = time.perf_counter()
        for _ in range(k):
            out = sim.advance(inputs)
            sim.refresh_ahead()
        t1 = time.perf_counter()
        for _ in range(k):
            env.step(action)
        t2 = time.perf_counter()
        identical &= out.bit_speed_rad_s == env.loop.last.out.bit_speed_rad_s
        t_model += t1 - t0
        t_env += t2 - t1
        done += k
    sim.restore_state(initial)
    sim_s = n * float(sim.output_period_s)
    return {
        "benchmark": "env",
        "env": env_id,
        "elements": sim.info.n_elements,
        "periods": n,
        "model_rtf": sim_s / t_model,
        "env_rtf": sim_s / t_env,
        "env_steps_per_s": n / t_env,
        "ratio": t_model / t_env,
        "env_overhead_us_per_step": (t_env - t_model) / n * 1e6,
        "same_outputs": bool(identical),
        "load_before": load0,
        "load_after": _load(),
    }


def format_result(res: dict[str, Any]) -> str:
    """Lines for the terminal."""
    load = f"load {res['load_before'][0]:.1f} -> {res['load_after'][0]:.1f}"
    if res["benchmark"] == "in_process":
        return (
            f"in-process loop, scenario {res['scenario']} ({res['elements']} elements, "
            f"{res['periods']} periods, interleaved in slices of {SLICE}; {load}):\n"
            f"  model open loop RTF {res['model_rtf']:.2f}\n"
            f"  closed loop RTF     {res['closed_loop_rtf']:.2f}  (x{res['ratio']:.3f})\n"
            f"  loop overhead {res['loop_overhead_us_per_period']:.1f} us per period "
            "(outside the model's advance and refresh: measurements, laws, checks)"
        )
    return (
        f"Gymnasium env {res['env']} ({res['elements']} elements, {res['periods']} steps, "
        f"constant action, interleaved in slices of {SLICE}; {load}):\n"
        f"  model RTF {res['model_rtf']:.2f}\n"
        f"  env RTF   {res['env_rtf']:.2f}  (x{res['ratio']:.3f}; "
        f"{res['env_steps_per_s']:.0f} steps/s)\n"
        f"  env overhead {res['env_overhead_us_per_step']:.1f} us per step; same outputs: "
        f"{res['same_outputs']}"
    )


def closed_loop_report(docs: str | None = None, log: Any = print) -> dict[str, str]:
    """``bench --closed-loop-report [--write-docs FILE]``: every shipped HIL scenario run
    ``hil --in-process`` (wall time of both runs, their real-time factors), each Gymnasium env
    against the model (:func:`run_env_benchmark`), and the docs example's comparison; the three
    markdown blocks ``inprocess-hil``, ``gym-bench`` and ``gym-example`` (written into
    ``docs`` between their markers, else returned)."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    from drillstring_sim.bench.common import write_block
    from drillstring_sim.config import default_config_path
    from drillstring_sim.hil.inprocess import run_in_process
    from drillstring_sim.hil.scenario import load_scenario

    info = machine()
    head = f"commit {info.get('commit') or 'unknown'}, {info['date_utc']}"
    cmd = "drillstring-sim bench --closed-loop-report" + (f" --write-docs {docs}" if docs else "")
    scenarios = sorted((default_config_path().parent / "scenarios").glob("*.yaml"))
    rows = [
        f"Generated by `{cmd}` ({head}). Each scenario's baseline and controlled runs (every "
        "variant's) step in alternation in one process (`hil --in-process`; a matched-speed "
        "baseline, where one is needed, runs after them and is not timed here); wall = build + "
        "stepping; RTF = "
        "simulated s per s of stepping; load = the 1-minute load average before / after.",
        "",
        "| scenario | wall baseline (s) | wall controlled (s) | ratio | RTF open loop | "
        "RTF closed loop | ratio | load |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for path in scenarios:
            load0 = _load()[0]
            res = run_in_process(
                load_scenario(path), Path(tmp) / path.stem, report=False, log=lambda _t: None
            )
            b = res["baseline"]
            runs = res["variants"] if "variants" in res else {"controlled": res["controlled"]}
            for name, c in runs.items():  # one row per controlled run (variants: each)
                label = path.stem if name == "controlled" else f"{path.stem} / {name}"
                rows.append(
                    f"| {label} | {b['wall_s']:.1f} | {c['wall_s']:.1f} | "
                    f"{c['wall_ratio_over_baseline']:.3f} | "
                    f"{b['real_time_factor']:.2f} | {c['real_time_factor']:.2f} | "
                    f"{c['rtf_ratio_over_baseline']:.3f} | "
                    f"{load0:.1f} / {_load()[0]:.1f} |"
                )
                log(rows[-1])
    gym_rows = [
        f"Generated by `{cmd}` ({head}): `drillstring-sim bench --env ID` for each id, 3000 "
        "steps, the env and the model on the same mesh and inputs in alternating slices.",
        "",
        "| env | elements | model RTF | env RTF | ratio | env steps/s | overhead (us/step) | "
        "same outputs | load |",
        "|---|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    import drillstring_sim.envs as envs

    for env_id in envs.ENV_IDS:
        r = run_env_benchmark(env_id)
        gym_rows.append(
            f"| `{env_id}` | {r['elements']} | {r['model_rtf']:.2f} | {r['env_rtf']:.2f} | "
            f"{r['ratio']:.3f} | {r['env_steps_per_s']:.0f} | "
            f"{r['env_overhead_us_per_step']:.1f} | {r['same_outputs']} | "
            f"{r['load_before'][0]:.1f} / {r['load_after'][0]:.1f} |"
        )
        log(gym_rows[-1])
    example = Path(__file__).resolve().parents[2] / "docs" / "examples" / "gym_compare.py"
    out = subprocess.run(
        [sys.executable, str(example)], capture_output=True, text=True, check=True
    ).stdout
    blocks = {
        "inprocess-hil": "\n".join(rows) + "\n",
        "gym-bench": "\n".join(gym_rows) + "\n",
        "gym-example": f"Generated by `{cmd}`, which runs " + out,
    }
    if docs:
        for name, block in blocks.items():
            write_block(docs, name, block)
    return blocks
