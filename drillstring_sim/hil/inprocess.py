"""``drillstring-sim hil SCENARIO --in-process``: the scenario's two runs in this process.

The same scenario as the ROS bench (:mod:`.runner`), the same configuration (the case, the
scenario's overrides, and the output period sim_node sets at its default ``publish_rate_hz`` of
100 Hz), the same reference laws with the same parameters (control/reference.py), closed through
:class:`~drillstring_sim.closedloop.ClosedLoop`, which hands them what the ROS lockstep hands the
controller nodes, bit for bit (tests/test_closedloop.py). What differs is only the transport:
no processes, no DDS, no bags, so a controlled run costs what the model costs.

- ``baseline``: the model alone on the case's own inputs (a loop with no controller);
- ``controlled``: the scenario's controllers in the loop.

The two run period by period in alternation, so that their times are measured over the same
stretch of a shared machine's load, and both are timed the same way: ``build_s`` (the model's
build and static solve), ``step_s`` (the stepping, with the controllers and the record),
``wall_s`` = their sum; ``real_time_factor`` is simulated seconds per second of stepping. The
compiled kernels are loaded before either run (untimed), so that neither pays for it. The
controlled run's time includes what its physics costs: a run that sticks less can step faster
than its baseline. ``DIR/kpis.json`` and ``DIR/report.md`` (with figures)
are those of the ROS bench, with ``clock_mode: in_process``; the records stay in memory.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from drillstring_sim.hil.scenario import Scenario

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
RUNS = ("baseline", "controlled")


class InProcessError(RuntimeError):
    """An in-process run that cannot be made or completed (one line)."""


def scenario_config(scn: Scenario, extra_overrides: list[str] | tuple[str, ...] = ()) -> Any:
    """The configuration both runs of a scenario use, as sim_node would load it."""
    from drillstring_sim import config as config_mod

    return config_mod.load_config(
        None if scn.case is None else str(scn.case),
        [*scn.overrides, *extra_overrides, NODE_OUTPUT_PERIOD_OVERRIDE],
    )


def scenario_controllers(scn: Scenario) -> list[tuple[str, dict[str, Any]]]:
    """``[(node name, parameters), ...]`` of the scenario; InProcessError for a controller
    that has no control law in process (e.g. ``example_controller``, a ROS node only)."""
    from drillstring_sim.control.reference import REFERENCE_CONTROLLERS

    specs = []
    for spec in scn.controllers:
        if spec.node not in REFERENCE_CONTROLLERS:
            raise InProcessError(
                f"{scn.path}: controller {spec.node!r} runs only as a ROS node; in process the "
                f"reference laws run: {', '.join(REFERENCE_CONTROLLERS)} (or drop --in-process)"
            )
        specs.append((spec.node, dict(spec.parameters)))
    return specs


def warm_kernels(cfg: Any) -> float:
    """Load the model's compiled kernels (numba's cache) and the lazy imports of a build
    before any timing: one period of ``cfg`` (a first build in a process takes 2-3 times as
    long as the next ones, more than the coarse warm-up of the sweep workers makes up)."""
    from drillstring_sim.model import Simulator

    t0 = time.perf_counter()
    Simulator(cfg).advance()
    return time.perf_counter() - t0


class _Run:
    """One of the two runs: its loop, its record and its timings."""

    def __init__(self, name: str, cfg: Any, laws: list[Any], profile_every: int) -> None:
        from drillstring_sim.analysis.loader import OutputCollector
        from drillstring_sim.closedloop import ClosedLoop
        from drillstring_sim.model import Simulator, SolverError, StaticSolveError

        self.name = name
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
            self.collector.add(self.loop.step())
        except SolverError as exc:
            raise InProcessError(
                f"{self.name}: the model failed at t = {self.loop.t_s:.3f} s: {exc}"
            ) from exc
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


def run_pair(
    cfg: Any, laws: list[Any], duration_s: float, profile_every: int = 10
) -> dict[str, tuple[dict[str, Any], Any]]:
    """Both runs, period by period in alternation (baseline k, controlled k, ...), so that
    each run's stepping time is measured over the same stretch of the machine's load: ``{run:
    (its timings and loop counters, its Record)}``."""
    runs = [_Run("baseline", cfg, [], profile_every), _Run("controlled", cfg, laws, profile_every)]
    n = round(duration_s / float(runs[0].loop.sim.output_period_s))
    for _ in range(n):
        for run in runs:
            run.step()
    return {
        run.name: (run.figures(), run.collector.record({"source": "in_process"})) for run in runs
    }


def run_in_process(
    scn: Scenario, out_dir: Path, *, report: bool = True, log: Any = print
) -> dict[str, Any]:
    """Both runs in this process, ``kpis.json`` and (``report``) ``report.md``; returns the
    kpis mapping (the ROS bench's layout, ``clock_mode`` ``in_process``)."""
    from drillstring_sim.closedloop import reference_laws
    from drillstring_sim.config import ConfigError
    from drillstring_sim.hil.kpis import scenario_kpis

    specs = scenario_controllers(scn)
    try:
        cfg = scenario_config(scn)
        reference_laws(cfg, specs)  # every parameter checked before anything runs
    except (ConfigError, ValueError) as exc:
        raise InProcessError(f"{scn.path}: {exc}") from exc
    out_dir = Path(out_dir)
    if out_dir.exists() and (out_dir / "kpis.json").exists():
        raise InProcessError(f"{out_dir} holds a run already: choose a new --out")
    out_dir.mkdir(parents=True, exist_ok=True)
    warm_s = warm_kernels(cfg)
    result: dict[str, Any] = {
        "scenario": scn.name,
        "scenario_file": str(scn.path),
        "case": None if scn.case is None else str(scn.case),
        "overrides": list(scn.overrides),
        "analysis_window_s": [scn.analysis_start_s, scn.duration_s],
        "gains": scn.gains,
        "real_time": False,
        "in_process": True,
        "kernels_loaded_s": warm_s,
    }
    log(f"hil {scn.name}: baseline and controlled runs in process, period by period ...")
    pair = run_pair(cfg, reference_laws(cfg, specs), scn.duration_s)
    records = {}
    for run in RUNS:
        figures, record = pair[run]
        kpis = scenario_kpis(record, scn, cfg)
        kpis.update(figures)
        kpis.update(
            clock_mode="in_process",
            lockstep_wait_for=[],
            bag=None,
            controllers=[name for name, _ in specs] if run == "controlled" else [],
        )
        result[run] = kpis
        records[run] = record
        log(
            f"hil {scn.name}: {run}: {figures['wall_s']:.2f} s wall (build "
            f"{figures['build_s']:.2f} s, stepping {figures['step_s']:.2f} s: RTF "
            f"{figures['real_time_factor']:.2f})"
        )
        if figures["command_rejections"]:
            raise InProcessError(
                f"{run}: {figures['command_rejections']} command(s) refused "
                f"({figures['last_command_rejection']}): sim_node would have refused them too, "
                "and its lockstep would have stalled"
            )
    b, c = result["baseline"], result["controlled"]
    result["wall_ratio_controlled_over_baseline"] = c["wall_s"] / b["wall_s"]
    result["rtf_ratio_controlled_over_baseline"] = c["real_time_factor"] / b["real_time_factor"]
    (out_dir / "kpis.json").write_text(json.dumps(result, indent=2, allow_nan=True) + "\n")
    if report:
        from drillstring_sim.hil.report import write_report

        write_report(result, scn, out_dir, records)
    return result
