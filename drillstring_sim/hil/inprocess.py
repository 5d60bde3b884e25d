"""``drillstring-sim hil SCENARIO --in-process``: the scenario's runs in this process.

The same scenario as the ROS bench (:mod:`.runner`), the same runs, judged the same way
(:mod:`.results`): the same configuration (the case, the scenario's and the variant's overrides,
and the output period sim_node sets at its default ``publish_rate_hz`` of 100 Hz), the same
reference laws with the same parameters and nameplate factors (control/reference.py, the
builder the controller nodes call), closed through :class:`~drillstring_sim.closedloop.
ClosedLoop`, which hands them what the ROS lockstep hands the controller nodes, bit for bit
(measurements.py's conversion, tests/test_closedloop.py). The KPIs are those of the ROS bench
under the same definitions (:func:`~.kpis.kpis_from_config` of the configuration sim_node would
record on ``/sim/config``; the records carry the commands as sent, as the bag's
``/sim/step_inputs`` does). What differs is only the transport: no processes, no DDS, no bags,
so a controlled run costs what the model costs.

- ``baseline``: the model alone on the case's own inputs (a loop with no controller);
- ``controlled`` (or one run per variant): the scenario's controllers in the loop;
- ``baseline_matched[_<variant>]``: as on the ROS bench, for each controlled run whose mean
  top-drive speed differs from the baseline's by more than 2 %, the model alone again with the
  case's rotary speed at that run's mean speed (it can only start once the controlled runs have
  ended, so these run after them, in alternation among themselves).

The baseline and the controlled runs step period by period in alternation, so that their times
are measured over the same stretch of a shared machine's load, and all are timed the same way:
``build_s`` (the model's build and static solve), ``step_s`` (the stepping, with the
controllers and the record), ``wall_s`` = their sum; ``real_time_factor`` is simulated seconds
per second of stepping; each controlled run has ``wall_ratio_over_baseline`` and
``rtf_ratio_over_baseline``. The compiled kernels are loaded before any run (untimed), so that
none pays for it. A controlled run's time includes what its physics costs: a run that sticks
less can step faster than its baseline. ``DIR/kpis.json`` and ``DIR/report.md`` (with figures)
are those of the ROS bench, with ``clock_mode: in_process``; the records stay in memory.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from drillstring_sim.hil.results import (
    judge,
    matched_label,
    matched_overrides,
    nameplate_of,
    needs_matched_baseline,
    result_header,
)
from drillstring_sim.hil.scenario import ControllerSpec, Scenario

__all__ = [
    "NODE_OUTPUT_PERIOD_OVERRIDE",
    "InProcessError",
    "run_in_process",
    "scenario_config",
    "scenario_controllers",
]

# sim_node sets numerics.output_period_s to 1 / publish_rate_hz (node/params.py
# model_overrides); the HIL runner leaves publish_rate_hz at its default, 100 Hz
NODE_OUTPUT_PERIOD_OVERRIDE = f"numerics.output_period_s={1.0 / 100.0!r}"


class InProcessError(RuntimeError):
    """An in-process run that cannot be made or completed (one line)."""


def scenario_config(
    scn: Scenario, extra_overrides: Sequence[str] = (), *, base: bool = True
) -> Any:
    """The configuration of a run of a scenario, as sim_node would load it: the case, the
    scenario's overrides (``base``) and ``extra_overrides``, and the node's output period."""
    from drillstring_sim import config as config_mod

    return config_mod.load_config(
        None if scn.case is None else str(scn.case),
        [*(scn.overrides if base else ()), *extra_overrides, NODE_OUTPUT_PERIOD_OVERRIDE],
    )


def scenario_controllers(
    scn: Scenario, specs: Sequence[ControllerSpec] | None = None
) -> list[tuple[str, dict[str, Any]]]:
    """``[(node name, parameters), ...]`` of the scenario's controllers (or of ``specs``, e.g.
    ``scn.controllers_of(variant)``); InProcessError for a controller that has no control law
    in process (e.g. ``example_controller``, a ROS node only)."""
    from drillstring_sim.control.reference import REFERENCE_CONTROLLERS

    out = []
    for spec in scn.controllers if specs is None else specs:
        if spec.node not in REFERENCE_CONTROLLERS:
            raise InProcessError(
                f"{scn.path}: controller {spec.node!r} runs only as a ROS node; in process the "
                f"reference laws run: {', '.join(REFERENCE_CONTROLLERS)} (or drop --in-process)"
            )
        out.append((spec.node, dict(spec.parameters)))
    return out


def warm_kernels(cfg: Any) -> float:
    """Load the model's compiled kernels (numba's cache) and the lazy imports of a build
    before any timing: one period of ``cfg`` (a first build in a process takes 2-3 times as
    long as the next ones, more than the coarse warm-up of the sweep workers makes up)."""
    from drillstring_sim.model import Simulator

    t0 = time.perf_counter()
    Simulator(cfg).advance()
    return time.perf_counter() - t0


class _Run:
    """One run: its loop, its record (with the commands as sent) and its timings."""

    def __init__(self, name: str, cfg: Any, laws: list[Any], profile_every: int) -> None:
        from drillstring_sim.analysis.loader import OutputCollector
        from drillstring_sim.closedloop import ClosedLoop
        from drillstring_sim.model import Simulator, SolverError, StaticSolveError

        self.name = name
        self.cfg = cfg
        self.laws = laws
        t0 = time.perf_counter()
        try:
            sim = Simulator(cfg)
        except (SolverError, StaticSolveError) as exc:
            raise InProcessError(f"{name}: the model could not be built: {exc}") from exc
        self.build_s = time.perf_counter() - t0
        self.loop = ClosedLoop(sim, laws)
        self.collector = OutputCollector(profile_every=profile_every)
        self.step_s = 0.0

    def step(self) -> None:
        from drillstring_sim.model import SolverError

        t0 = time.perf_counter()
        try:
            out = self.loop.step()
        except SolverError as exc:
            raise InProcessError(
                f"{self.name}: the model failed at t = {self.loop.t_s:.3f} s: {exc}"
            ) from exc
        assert self.loop.last is not None
        self.collector.add(out, self.loop.last.applied)
        self.step_s += time.perf_counter() - t0

    def figures(self) -> dict[str, Any]:
        loop = self.loop
        simulated = loop.periods * float(loop.sim.output_period_s)
        return {
            "build_s": self.build_s,
            "step_s": self.step_s,
            "wall_s": self.build_s + self.step_s,
            "periods": loop.periods,
            "simulated_s": simulated,
            "real_time_factor": simulated / self.step_s if self.step_s > 0 else None,
            "command_rejections": loop.rejected_commands,
            "last_command_rejection": loop.last_rejection,
            "sample_rejections": sum(law.rejected for law in self.laws),
        }


def run_interleaved(
    runs: Sequence[tuple[str, Any, list[Any]]], duration_s: float, profile_every: int = 10
) -> dict[str, tuple[dict[str, Any], Any]]:
    """Runs ``[(name, cfg, laws), ...]`` period by period in alternation (run 1 period k, run 2
    period k, ...), so that each run's stepping time is measured over the same stretch of the
    machine's load: ``{name: (its timings and loop counters, its Record)}``."""
    made = [_Run(name, cfg, laws, profile_every) for name, cfg, laws in runs]
    n = round(duration_s / float(made[0].loop.sim.output_period_s))
    for _ in range(n):
        for run in made:
            run.step()
    return {
        run.name: (run.figures(), run.collector.record({"source": "in_process"})) for run in made
    }


def run_pair(
    cfg: Any, laws: list[Any], duration_s: float, profile_every: int = 10
) -> dict[str, tuple[dict[str, Any], Any]]:
    """The baseline and one controlled run on ``cfg`` in alternation (:func:`run_interleaved`)."""
    return run_interleaved(
        [("baseline", cfg, []), ("controlled", cfg, laws)], duration_s, profile_every
    )


def run_in_process(
    scn: Scenario,
    out_dir: Path,
    *,
    report: bool = True,
    log: Callable[[str], Any] = print,
    command: str = "",
) -> dict[str, Any]:
    """Every run of the scenario in this process, ``kpis.json`` and (``report``)
    ``report.md``; returns the kpis mapping (the ROS bench's layout, :mod:`.results`, with
    ``clock_mode`` ``in_process``)."""
    from drillstring_sim.closedloop import reference_laws
    from drillstring_sim.config import ConfigError
    from drillstring_sim.hil.kpis import config_kpis

    plan: list[tuple[Any, Any, list[tuple[str, dict[str, Any]]], Any]] = []
    try:
        base_cfg = scenario_config(scn)
        for variant in scn.runs:
            specs = scenario_controllers(scn, scn.controllers_of(variant))
            cfg = scenario_config(scn, scn.overrides_of(variant), base=False)
            laws = reference_laws(cfg, specs)  # every parameter checked before anything runs
            plan.append((variant, cfg, specs, laws))
    except (ConfigError, ValueError) as exc:
        raise InProcessError(f"{scn.path}: {exc}") from exc
    out_dir = Path(out_dir)
    if out_dir.exists() and (out_dir / "kpis.json").exists():
        raise InProcessError(f"{out_dir} holds a run already: choose a new --out")
    out_dir.mkdir(parents=True, exist_ok=True)
    warm_s = warm_kernels(base_cfg)
    result = result_header(scn, real_time=False, command=command)
    result["in_process"] = True
    result["kernels_loaded_s"] = warm_s
    records: dict[str, Any] = {}

    def entry_of(
        name: str,
        cfg: Any,
        figures: Mapping[str, Any],
        record: Any,
        specs: list[tuple[str, dict[str, Any]]],
        overrides: list[str],
    ) -> dict[str, Any]:
        kpis = config_kpis(record, cfg, scn.analysis_start_s)
        kpis.update(figures)
        kpis.update(
            clock_mode="in_process",
            lockstep_wait_for=[],
            bag=None,
            controllers=[{"node": node, "parameters": params} for node, params in specs],
            overrides=overrides,
        )
        records[name] = record
        log(
            f"hil {scn.name}: {name}: {figures['wall_s']:.2f} s wall (build "
            f"{figures['build_s']:.2f} s, stepping {figures['step_s']:.2f} s: RTF "
            f"{figures['real_time_factor']:.2f}; mean top-drive speed "
            f"{kpis['top_drive_speed_mean_rad_s']:.3f} rad/s)"
        )
        if figures["command_rejections"]:
            raise InProcessError(
                f"{name}: {figures['command_rejections']} command(s) refused "
                f"({figures['last_command_rejection']}): sim_node would have refused them too, "
                "and its lockstep would have stalled"
            )
        return kpis

    names = [variant.name for variant, *_ in plan]
    log(f"hil {scn.name}: baseline and {', '.join(names)} in process, period by period ...")
    done = run_interleaved(
        [("baseline", base_cfg, []), *((v.name, cfg, laws) for v, cfg, _, laws in plan)],
        scn.duration_s,
    )
    baseline = entry_of("baseline", base_cfg, *done["baseline"], [], list(scn.overrides))
    result["setpoint_rad_s"] = baseline["setpoint_rad_s"]
    result["baseline"] = baseline
    runs: dict[str, dict[str, Any]] = {}
    for variant, cfg, specs, _ in plan:
        entry = entry_of(variant.name, cfg, *done[variant.name], specs, scn.overrides_of(variant))
        entry["nameplate"] = nameplate_of(scn, variant)
        entry["wall_ratio_over_baseline"] = entry["wall_s"] / baseline["wall_s"]
        entry["rtf_ratio_over_baseline"] = entry["real_time_factor"] / baseline["real_time_factor"]
        runs[variant.name] = entry
    # the matched-speed baselines, as the ROS bench runs them (results.py)
    pending = [
        (variant, matched_label(scn, variant), matched_overrides(scn, runs[variant.name]))
        for variant, *_ in plan
        if needs_matched_baseline(baseline, runs[variant.name])
    ]
    matched: dict[str, dict[str, Any]] = {}
    if pending:
        for variant, label, _ in pending:
            log(
                f"hil {scn.name}: {variant.name} turned at "
                f"{runs[variant.name]['top_drive_speed_mean_rad_s']:.4g} rad/s against the "
                f"baseline's {baseline['top_drive_speed_mean_rad_s']:.4g} (> 2 % apart): "
                f"a baseline at its mean speed as well ({label})"
            )
        try:
            cfgs = {label: scenario_config(scn, ov, base=False) for _, label, ov in pending}
        except ConfigError as exc:
            raise InProcessError(f"{scn.path}: a matched-speed baseline: {exc}") from exc
        more = run_interleaved([(label, cfgs[label], []) for label in cfgs], scn.duration_s)
        for variant, label, ov in pending:
            m = entry_of(label, cfgs[label], *more[label], [], ov)
            m["label"] = label
            matched[variant.name] = m
    for variant, *_ in plan:
        judge(scn, baseline, runs[variant.name], matched.get(variant.name))
    if scn.variants:
        result["variants"] = runs
    else:
        c = result["controlled"] = runs["controlled"]
        result["wall_ratio_controlled_over_baseline"] = c["wall_ratio_over_baseline"]
        result["rtf_ratio_controlled_over_baseline"] = c["rtf_ratio_over_baseline"]
    result["matched_baselines"] = matched
    result["targets_met"] = all(r["targets_met"] for r in runs.values())
    (out_dir / "kpis.json").write_text(json.dumps(result, indent=2, allow_nan=True) + "\n")
    if report:
        from drillstring_sim.hil.report import write_report

        write_report(result, scn, out_dir, records)
    return result
