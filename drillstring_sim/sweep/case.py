"""One sweep case, run where Dask puts it: the model to the record length, reduced to metrics.

:func:`run_case` is the Dask task. It builds the case's configuration, steps
:class:`drillstring_sim.model.Simulator` to ``numerics.record_length_s`` and returns (through
Dask, so no shared file system is needed) a JSON-ready result:

- ``summary``: the keys of the offline runner's ``summary.json`` (the model run of
  :func:`drillstring_sim.runner.simulate`: its figures and record statistics);
- ``metrics``: :func:`drillstring_sim.analysis.metrics.compute_metrics` of the record, plus
  ``top_tension`` statistics (the analysis metrics have none);
- ``status`` ``ok`` | ``diverged`` (the model's ``SolverError`` / ``StaticSolveError``) |
  ``failed`` (any other error), with ``error`` one line and the traceback for ``failed``.

With ``bag_dir`` the case runs through :func:`drillstring_sim.runner.run_simulation` instead and
its bag (and ``summary.json``) are written there by the worker (a path the worker can write: a
shared file system on a cluster); the metrics are then computed from the bag, as ``analyze``
does. That path needs the ROS 2 message packages on the workers; the default path does not.
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import time
import traceback
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from drillstring_sim.analysis.loader import Record
from drillstring_sim.analysis.metrics import compute_metrics, forcing_periods, to_json

# The model is single-threaded: one BLAS / OpenMP / numba thread per worker process, so that
# N worker processes on N cores do not oversubscribe them.
THREAD_ENV: dict[str, str] = {
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}
PROGRESS_TOPIC = "drillstring-sim-sweep"
STATUS_OK = "ok"
STATUS_DIVERGED = "diverged"
STATUS_FAILED = "failed"
# The warm-up case of every worker (:func:`warm_worker`): a coarse mesh and a short record, so
# that it builds the model, steps it and computes the metrics in about a second (the kernels'
# signatures do not depend on the mesh, see drillstring_sim/precompile.py).
WARM_UP_OVERRIDES = {"numerics.element_length_m": 100.0, "numerics.record_length_s": 0.5}


def limit_threads() -> None:
    """Set :data:`THREAD_ENV` in this process (before the model's libraries are imported)."""
    os.environ.update(THREAD_ENV)


def worker_name() -> str:
    """The Dask worker address running this task (the host name outside a worker)."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return socket.gethostname()


def notify(state: str, case_id: str) -> None:
    """Tell the client that a task started (a Dask event, see :func:`~.cluster.run_tasks`;
    nothing outside a worker)."""
    try:
        from distributed import get_worker

        get_worker().log_event(PROGRESS_TOPIC, {"state": state, "case_id": case_id})
    except (ImportError, ValueError):
        pass


def top_tension_stats(rec: Record) -> dict[str, float]:
    """min / max / mean / range of the top tension (N)."""
    x = np.asarray(rec.top_tension_n, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        nan = float("nan")
        return {"min": nan, "max": nan, "mean": nan, "range": nan}
    return {
        "min": float(x.min()),
        "max": float(x.max()),
        "mean": float(x.mean()),
        "range": float(np.ptp(x)),
    }


def _metrics(cfg: Any, record: Record) -> dict[str, Any]:
    heave_t, drift_t = forcing_periods(cfg)
    metrics = compute_metrics(record, heave_period_s=heave_t, drift_period_s=drift_t)
    metrics["top_tension"] = top_tension_stats(record)
    return to_json(metrics)


def _simulate(cfg: Any) -> tuple[dict[str, Any], Record | None, BaseException | None]:
    """Step the model to the record length: (summary, record, solver error or None)."""
    from drillstring_sim import __version__
    from drillstring_sim.runner import simulate

    summary: dict[str, Any] = {
        "version": f"drillstring_sim {__version__}",
        "requested_duration_s": float(cfg.numerics.record_length_s),
        "output_period_s": float(cfg.numerics.output_period_s),
    }
    run = simulate(cfg)
    summary.update(run.summary())  # the runner's summary.json figures
    record = run.record({"source": "sweep"}) if run.n_outputs >= 2 else None
    return summary, record, run.error


def _simulate_with_bag(
    cfg: Any, bag_dir: Path
) -> tuple[dict[str, Any], Record | None, BaseException | None]:
    """The runner's offline run into ``bag_dir`` (bag + summary.json), metrics from the bag."""
    from drillstring_sim.analysis.loader import load_record
    from drillstring_sim.runner import BAG_SUBFOLDER, EXIT_OK, SUMMARY_FILENAME, run_simulation

    for old in (bag_dir / BAG_SUBFOLDER, bag_dir / SUMMARY_FILENAME):  # a re-run replaces
        if old.is_dir():
            shutil.rmtree(old)
        elif old.exists():
            old.unlink()
    result = run_simulation(cfg, out_dir=bag_dir, progress=False, log=lambda _line: None)
    record = None
    if result.summary.get("n_outputs", 0) >= 2:
        record = load_record(bag_dir / BAG_SUBFOLDER)
    error = None if result.exit_code == EXIT_OK else RuntimeError(result.message)
    return result.summary, record, error


def run_case(
    case_id: str,
    config: Mapping[str, Any],
    bag_dir: str | None = None,
    notify_start: Callable[[str, str], None] | None = None,
) -> dict[str, Any]:
    """Run one case (the Dask task); never raises for a case that fails: its result says so."""
    limit_threads()
    (notify_start or notify)("start", case_id)
    start, start_cpu = time.perf_counter(), time.thread_time()
    result: dict[str, Any] = {
        "case_id": case_id,
        "status": STATUS_OK,
        "error": "",
        "worker": worker_name(),
        "summary": None,
        "metrics": None,
    }
    try:
        from drillstring_sim.config import load_config_dict

        cfg = load_config_dict(config)
        if bag_dir is None:
            summary, record, error = _simulate(cfg)
        else:
            summary, record, error = _simulate_with_bag(cfg, Path(bag_dir))
        result["summary"] = to_json(summary)
        if error is not None:
            result["status"] = STATUS_DIVERGED
            result["error"] = f"{type(error).__name__}: {error}".splitlines()[0]
        if record is not None and record.t_s.size >= 4:
            result["metrics"] = _metrics(cfg, record)
    except Exception as exc:  # any other failure is this case's row, not the sweep's end
        result["status"] = STATUS_FAILED
        result["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
        result["traceback"] = traceback.format_exc(limit=6)
    result["wall_s"] = time.perf_counter() - start
    result["cpu_s"] = time.thread_time() - start_cpu  # below wall_s: the core was shared
    return result


def warm_worker() -> dict[str, Any]:
    """Make this process ready for cases (a Dask task pinned to each worker before a sweep).

    Sets :data:`THREAD_ENV`, imports the package (model, runner, analysis) and runs one tiny case
    of the default configuration (:data:`WARM_UP_OVERRIDES`), which loads every compiled model
    kernel the cases use from numba's cache (or compiles it on the first run after an install)
    and the analysis' lazy imports. Nothing of it stays in the model's state: a case builds its
    own simulator. Returns the worker, the seconds it took, how many kernels had no cached code
    before, and the tiny case's status.
    """
    limit_threads()
    t0 = time.perf_counter()
    from drillstring_sim.config import default_config_path, read_config_file
    from drillstring_sim.model import _jit

    cold = len(_jit.uncached_kernels())
    config = read_config_file(default_config_path())
    for dotted, value in WARM_UP_OVERRIDES.items():
        section, key = dotted.split(".")
        config[section][key] = value
    result = run_case("warm-up", config, notify_start=lambda *_: None)
    return {
        "worker": result["worker"],
        "seconds": time.perf_counter() - t0,
        "kernels_compiled": cold,
        "status": result["status"],
        "error": result["error"],
    }


def estimated_cost(config: Mapping[str, Any], duration_s: float | None = None) -> float:
    """A case's relative cost: elements x time steps (its run time grows linearly with both).

    Used to start the longest cases first, so that a sweep's last cases are short ones and the
    workers finish together. ``duration_s``: the simulated time (default the configuration's
    ``numerics.record_length_s``). An estimate only: 1.0 when the configuration lacks the keys.
    """
    try:
        numerics = config["numerics"]
        h = float(numerics["element_length_m"])
        length = numerics["record_length_s"] if duration_s is None else duration_s
        steps = float(length) / float(numerics["dt_s"])
        elements = sum(
            max(1, math.ceil(float(s["length_m"]) / h - 1e-9)) for s in config["string"]["segments"]
        )
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return 1.0
    cost = elements * steps
    return cost if math.isfinite(cost) and cost > 0 else 1.0
