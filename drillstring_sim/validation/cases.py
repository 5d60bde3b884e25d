"""The validation cases run as Dask tasks: one case file to its metrics and record.

:func:`run_case` runs one case file (or its contents, read by the client) with the runner's
:func:`drillstring_sim.runner.simulate` and reduces the outputs to a
:class:`~drillstring_sim.analysis.loader.Record` and to the metrics of
:func:`~drillstring_sim.analysis.metrics.compute_metrics`; :func:`run_tasks` runs named
:class:`CaseTask` s (the claim cases, the sensitivity variants) on a Dask LocalCluster of
single-threaded workers or on a running cluster (:mod:`drillstring_sim.sweep.cluster`), with the
workers' progress logged by the client.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drillstring_sim.analysis.loader import Record
from drillstring_sim.analysis.metrics import compute_metrics, forcing_periods, to_json


@dataclass
class CaseRun:
    """Result of one case: metrics, the record (for the figures), timing, or the error."""

    name: str
    path: str
    metrics: dict[str, Any] | None = None
    record: Record | None = None
    elapsed_s: float = 0.0
    simulated_s: float = 0.0
    error: str | None = None
    info: dict[str, Any] = field(default_factory=dict)


def run_case(
    path: str,
    overrides: Sequence[str] = (),
    duration_s: float | None = None,
    progress: Any = None,
    progress_every_s: float = 5.0,
    name: str | None = None,
    raw_config: Mapping[str, Any] | None = None,
) -> CaseRun:
    """Run one case file with the model (:func:`drillstring_sim.runner.simulate`) and reduce it
    to metrics (runs in a worker process).

    ``duration_s`` None: the case's ``numerics.record_length_s``. ``progress``: an object whose
    ``put`` receives ``(name, simulated_s, total_s)`` about every ``progress_every_s`` of wall
    time. ``name``: the run's name (default: the file stem), e.g. ``case@variant`` for a
    sensitivity variant of a case. ``raw_config``: the file's contents as read by the caller
    (a worker of a remote cluster need not have the file); None: read ``path``.
    """
    from drillstring_sim.config import apply_overrides, load_config, load_config_dict
    from drillstring_sim.runner import simulate

    name = Path(path).stem if name is None else name
    start = time.perf_counter()
    run = CaseRun(name=name, path=str(path))
    last = start

    def started(_info: Any) -> None:
        nonlocal last
        last = time.perf_counter()

    def report(_k: int, out: Any) -> None:
        nonlocal last
        now = time.perf_counter()
        if progress is not None and now - last >= progress_every_s:
            progress.put((name, float(out.t_s), total))
            last = now

    try:
        if raw_config is None:
            cfg = load_config(path, list(overrides))
        else:
            cfg = load_config_dict(apply_overrides(dict(raw_config), list(overrides)))
        total = float(cfg.numerics.record_length_s if duration_s is None else duration_s)
        result = simulate(cfg, total, on_start=started, on_output=report)
        if result.error is not None:  # the model failed: this case's error
            raise result.error
        heave_t, drift_t = forcing_periods(cfg)
        record = result.record({"source": str(path), "case": name})
        run.record = record
        run.simulated_s = float(record.t_s[-1])
        run.metrics = to_json(
            compute_metrics(record, heave_period_s=heave_t, drift_period_s=drift_t)
        )
        run.info = {
            "n_elements": int(result.info.n_elements),
            "dofs": int(result.info.dofs),
            "heave_period_s": heave_t,
            "drift_period_s": drift_t,
            "overrides": list(overrides),
        }
    except Exception as exc:
        run.error = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}"
    run.elapsed_s = time.perf_counter() - start
    if progress is not None:
        progress.put((name, run.simulated_s, -1.0))
    return run


def find_cases(names: Sequence[str] | None, cases_dir: Path) -> list[Path]:
    """Case files by stem (or glob) under ``cases_dir``; all ``*.yaml`` when ``names`` is empty."""
    if not cases_dir.is_dir():
        raise FileNotFoundError(f"cases directory {cases_dir} does not exist")
    available = sorted(cases_dir.glob("*.yaml"))
    if not names:
        return available
    chosen: list[Path] = []
    for name in names:
        p = Path(name)
        if p.suffix in (".yaml", ".yml") and p.exists():
            chosen.append(p)
            continue
        matches = [a for a in available if a.stem == name] or sorted(cases_dir.glob(name + "*"))
        matches = [m for m in matches if m.suffix in (".yaml", ".yml")]
        if not matches:
            raise FileNotFoundError(
                f"no case {name!r} in {cases_dir} (have: {', '.join(a.stem for a in available)})"
            )
        chosen.extend(m for m in matches if m not in chosen)
    return chosen


@dataclass(frozen=True)
class CaseTask:
    """One run for the worker pool: a case file under a name, with its own overrides."""

    name: str
    path: str
    overrides: tuple[str, ...] = ()
    duration_s: float | None = None


def run_cases(
    paths: Sequence[Path],
    overrides: Sequence[str] = (),
    duration_s: float | None = None,
    jobs: int = 2,
    log: Callable[[str], None] = print,
    scheduler: str | None = None,
) -> dict[str, CaseRun]:
    """Run cases as Dask tasks, logging progress; returns runs by case name."""
    tasks = [CaseTask(Path(p).stem, str(p), tuple(overrides), duration_s) for p in paths]
    return run_tasks(tasks, jobs, log, scheduler)


PROGRESS_TOPIC = "drillstring-sim-validate"


class _EventProgress:
    """The ``progress`` of :func:`run_case` on a Dask worker: each item becomes an event of
    :data:`PROGRESS_TOPIC`, which the client logs."""

    def put(self, item: tuple[str, float, float]) -> None:
        from distributed import get_worker

        get_worker().log_event(PROGRESS_TOPIC, list(item))


def _dask_case(task: CaseTask, raw_config: Mapping[str, Any]) -> CaseRun:
    """:func:`run_case` of one task, as a Dask task (reports its start and progress)."""
    from drillstring_sim.sweep.case import limit_threads, notify

    limit_threads()
    notify("start", task.name)
    return run_case(
        task.path,
        list(task.overrides),
        task.duration_s,
        _EventProgress(),
        5.0,
        task.name,
        raw_config,
    )


def run_tasks(
    tasks: Sequence[CaseTask],
    jobs: int = 2,
    log: Callable[[str], None] = print,
    scheduler: str | None = None,
) -> dict[str, CaseRun]:
    """Run named tasks on Dask, logging progress; returns runs by name.

    ``scheduler`` None: a LocalCluster of ``jobs`` single-threaded worker processes; else the
    address of a running scheduler (``jobs`` is then unused). The case files are read here and
    sent with the tasks. A task whose worker died, or whose file cannot be read, is a run with
    its error. Raises :class:`drillstring_sim.sweep.cluster.ClusterError` when no cluster can
    be had.
    """
    from drillstring_sim.config import ConfigError, read_config_file
    from drillstring_sim.sweep.cluster import Task, dask_client
    from drillstring_sim.sweep.cluster import run_tasks as run_on_dask

    runs: dict[str, CaseRun] = {}
    if not tasks:
        return runs
    names = [t.name for t in tasks]
    if len(set(names)) != len(names):
        raise ValueError(f"task names must be unique, got {names}")
    by_name = {t.name: t for t in tasks}
    t0 = time.perf_counter()
    submit: list[Task] = []
    for t in tasks:
        try:
            submit.append(Task(t.name, _dask_case, (t, read_config_file(t.path))))
        except ConfigError as exc:  # unreadable or not YAML: this case's error, not the run's
            runs[t.name] = CaseRun(t.name, t.path, error=f"ConfigError: {exc}")
            log(f"[{len(runs)}/{len(tasks)}] {t.name} FAILED: {exc}")

    def on_progress(event: Any) -> None:
        name, sim_t, total = event[1]
        if total > 0:
            log(f"  {name}: t = {sim_t:.1f} / {total:.0f} s ({100.0 * sim_t / total:.0f} %)")

    def on_result(name: str, value: Any) -> None:
        if isinstance(value, CaseRun):
            run = value
        else:  # the task raised outside run_case, or its worker died (KilledWorker)
            run = CaseRun(name, by_name[name].path, error=f"{type(value).__name__}: {value}")
        runs[run.name] = run
        state = "FAILED" if run.error else "done"
        log(
            f"[{len(runs)}/{len(tasks)}] {run.name} {state}: "
            f"{run.simulated_s:.1f} s simulated in {run.elapsed_s:.1f} s wall "
            f"(elapsed {time.perf_counter() - t0:.0f} s)"
        )
        if run.error:
            log("    " + run.error.strip().splitlines()[0])

    if not submit:
        return runs
    with dask_client(scheduler, None if scheduler else max(1, jobs)) as (client, info):
        where = "LocalCluster" if info.local else "cluster"
        board = f", dashboard {info.dashboard}" if info.dashboard else ""
        log(f"validate: {where} {info.scheduler}, {info.workers} worker(s){board}")
        client.subscribe_topic(PROGRESS_TOPIC, on_progress)
        try:
            run_on_dask(client, submit, on_result)
        finally:
            client.unsubscribe_topic(PROGRESS_TOPIC)
    return runs


__all__ = [
    "CaseRun",
    "CaseTask",
    "find_cases",
    "run_case",
    "run_cases",
    "run_tasks",
]
