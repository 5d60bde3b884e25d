"""One case of a controller sweep, run where Dask puts it: a scenario's closed loop in process.

:func:`run_control_case` is the Dask task of a sweep that names a HIL scenario (docs/sweeps.md,
"Controller sweeps"). It builds the case's configuration, tunes the scenario's reference laws
with the case's parameters (control/reference.py) and runs them on the model through
:class:`~drillstring_sim.closedloop.ClosedLoop` for the scenario's duration: the same commands
and outputs as ``drillstring-sim hil`` would give for that configuration and those parameters.
An empty controller list is the case's baseline (the model on the case's own inputs). It
returns, as :func:`~.case.run_case` does (JSON-ready, through Dask):

- ``kpis``: the KPIs of ``hil`` (:mod:`drillstring_sim.hil.kpis`) over the scenario's analysis
  window;
- ``metrics``: the analysis metrics of the whole record (as a plain sweep case's);
- ``summary``: the run's figures (periods, build and stepping time, real-time factor, refused
  commands and samples);
- ``status`` ``ok`` | ``diverged`` (the model's ``SolverError``, with the KPIs of what ran when
  that is long enough) | ``failed``.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from drillstring_sim.analysis.metrics import to_json
from drillstring_sim.sweep.case import (
    STATUS_DIVERGED,
    STATUS_FAILED,
    STATUS_OK,
    _metrics,
    limit_threads,
    notify,
    worker_name,
)

__all__ = ["run_control_case"]


def run_control_case(
    case_id: str,
    config: Mapping[str, Any],
    controllers: Sequence[tuple[str, Mapping[str, Any]]],
    duration_s: float,
    analysis_start_s: float,
    notify_start: Callable[[str, str], None] | None = None,
) -> dict[str, Any]:
    """Run one controller case (the Dask task); never raises for a case that fails."""
    limit_threads()
    (notify_start or notify)("start", case_id)
    start, start_cpu = time.perf_counter(), time.thread_time()
    result: dict[str, Any] = {
        "case_id": case_id,
        "status": STATUS_OK,
        "error": "",
        "worker": worker_name(),
        "controlled": bool(controllers),
        "summary": None,
        "metrics": None,
        "kpis": None,
    }
    try:
        from drillstring_sim.analysis.loader import OutputCollector
        from drillstring_sim.closedloop import ClosedLoop, reference_laws
        from drillstring_sim.config import load_config_dict
        from drillstring_sim.hil.kpis import config_kpis
        from drillstring_sim.model import Simulator, SolverError, StaticSolveError

        cfg = load_config_dict(config)
        laws = reference_laws(cfg, [(name, dict(params)) for name, params in controllers])
        t0 = time.perf_counter()
        try:
            sim = Simulator(cfg)
        except (SolverError, StaticSolveError) as exc:
            result["status"] = STATUS_DIVERGED
            result["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
            sim = None
        build_s = time.perf_counter() - t0
        if sim is not None:
            loop = ClosedLoop(sim, laws)
            collector = OutputCollector(profile_every=max(1, round(0.1 / sim.output_period_s)))
            n = round(float(duration_s) / float(sim.output_period_s))
            t1 = time.perf_counter()
            try:
                for _ in range(n):  # the commands as sent beside the outputs (as hil's)
                    out = loop.step()
                    assert loop.last is not None
                    collector.add(out, loop.last.applied)
            except SolverError as exc:
                result["status"] = STATUS_DIVERGED
                result["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
            step_s = time.perf_counter() - t1
            simulated = loop.periods * float(sim.output_period_s)
            result["summary"] = to_json(
                {
                    "n_outputs": loop.periods,
                    "duration_s": simulated,
                    "completed": loop.periods == n,
                    "build_s": build_s,
                    "step_s": step_s,
                    "real_time_factor": simulated / step_s if step_s > 0 else None,
                    "command_rejections": loop.rejected_commands,
                    "sample_rejections": sum(law.rejected for law in laws),
                    "controllers": [name for name, _ in controllers],
                }
            )
            if loop.periods >= 4:
                record = collector.record({"source": "sweep"})
                result["metrics"] = _metrics(cfg, record)
                if record.t_s[-1] > analysis_start_s:
                    result["kpis"] = to_json(config_kpis(record, cfg, analysis_start_s))
    except Exception as exc:  # any other failure is this case's row, not the sweep's end
        result["status"] = STATUS_FAILED
        result["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
        result["traceback"] = traceback.format_exc(limit=6)
    result["wall_s"] = time.perf_counter() - start
    result["cpu_s"] = time.thread_time() - start_cpu
    return result
