"""Running a sweep: every case as a Dask task, results saved as each case finishes.

:func:`run_sweep` plans (skipping, with ``resume``, the cases whose ``result.json`` exists),
warms the cluster up (:func:`~.cluster.warm_up`: imports and compiled kernels loaded in every
worker), submits the rest, the costliest first, through :func:`~.cluster.run_tasks`,
writes each case's files as its result arrives, rewrites the results table every
:data:`TABLE_EVERY_S` and at the end, and shows a progress bar (cases done / failed / running,
ETA). A case that diverges or fails is a row with its status and error; a task whose worker died
is a ``failed`` row too. Ctrl-C keeps what finished.
"""

from __future__ import annotations

import contextlib
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drillstring_sim.sweep import results as res
from drillstring_sim.sweep.case import STATUS_FAILED, STATUS_OK, estimated_cost, run_case
from drillstring_sim.sweep.cluster import (
    ClusterInfo,
    Task,
    WarmUp,
    dask_client,
    run_tasks,
    warm_up,
)
from drillstring_sim.sweep.control_case import run_control_case
from drillstring_sim.sweep.spec import Case, Sweep

TABLE_EVERY_S = 10.0


class SweepRunError(RuntimeError):
    """The sweep cannot run into its output folder (one line)."""


@dataclass
class SweepOutcome:
    """What a sweep run did (the ``--json`` summary)."""

    out_dir: Path
    cases: int
    ran: int = 0
    skipped: int = 0
    ok: int = 0
    diverged: int = 0
    failed: int = 0
    wall_s: float = 0.0  # first submission to last result, on the warm cluster
    startup_s: float = 0.0  # cluster start / connection
    warmup: WarmUp | None = None  # the workers' warm-up (imports, compiled kernels)
    end_to_end_s: float = 0.0  # cluster start to the cluster's end: what the user waits
    case_wall_s: float = 0.0  # sum over the cases run
    case_cpu_s: float = 0.0  # CPU time of the cases' threads, summed
    cluster: ClusterInfo | None = None
    interrupted: bool = False
    rows: list[dict[str, Any]] = field(default_factory=list)
    # with ``task_stream``: Dask's task stream of the cases (one dict per task, times in s
    # from the first submission), see drillstring_sim/sweep/bench.py
    task_stream: list[dict[str, Any]] | None = None
    # case_id -> seconds from the first submission to its result's arrival at the client
    arrived_s: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready summary (without the rows)."""
        c = self.cluster
        return {
            "out": str(self.out_dir),
            "cases": self.cases,
            "ran": self.ran,
            "skipped": self.skipped,
            "ok": self.ok,
            "diverged": self.diverged,
            "failed": self.failed,
            "interrupted": self.interrupted,
            "wall_s": round(self.wall_s, 3),
            "startup_s": round(self.startup_s, 3),
            "warmup_s": round(self.warmup.seconds, 3) if self.warmup else None,
            "warmup": self.warmup.to_json() if self.warmup else None,
            "end_to_end_s": round(self.end_to_end_s, 3),
            "case_wall_s_sum": round(self.case_wall_s, 3),
            "case_cpu_s_sum": round(self.case_cpu_s, 3),
            # share of a core the cases got while running (< 1: other processes took the rest)
            "cpu_share": (
                round(self.case_cpu_s / self.case_wall_s, 3) if self.case_wall_s > 0 else None
            ),
            "parallel_efficiency": (
                round(self.case_wall_s / (self.wall_s * c.threads), 3)
                if c and c.threads and self.wall_s > 0
                else None
            ),
            "scheduler": c.scheduler if c else None,
            "local_cluster": c.local if c else None,
            "workers": c.workers if c else None,
            "threads": c.threads if c else None,
            "dashboard": c.dashboard if c else None,
        }


def _failed_result(case: Case, exc: BaseException) -> dict[str, Any]:
    return {
        "case_id": case.case_id,
        "status": STATUS_FAILED,
        "error": f"{type(exc).__name__}: {exc}".splitlines()[0],
        "worker": "",
        "summary": None,
        "metrics": None,
        "wall_s": None,
    }


def _relative_stream(data: Any, t0_unix: float) -> list[dict[str, Any]]:
    """Dask's task-stream records as worker, key and phases in seconds from ``t0_unix``."""
    out = []
    for rec in data or []:
        phases = [
            {
                "action": str(ss.get("action")),
                "start_s": float(ss["start"]) - t0_unix,
                "stop_s": float(ss["stop"]) - t0_unix,
            }
            for ss in rec.get("startstops", ())
        ]
        out.append({"key": str(rec.get("key")), "worker": str(rec.get("worker")), "phases": phases})
    return out


def _check_out_dir(out_dir: Path, resume: bool) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise SweepRunError(f"--out {out_dir}: exists and is not a folder")
    used = any((out_dir / res.CASES_DIR).glob(f"*/{res.RESULT_FILE}"))
    if used and not resume:
        raise SweepRunError(
            f"--out {out_dir} already holds a sweep: add --resume to continue it, or choose "
            "another folder"
        )


def run_sweep(
    sweep: Sweep,
    out_dir: Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    retry_failed: bool = False,
    bags: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = lambda line: print(line, file=sys.stderr),
    dashboard_address: str | None = "127.0.0.1:8787",
    task_stream: bool = False,
) -> SweepOutcome:
    """Run (or, with ``resume``, continue) a sweep into ``out_dir``; returns what it did.

    ``bags``: each case also writes its bag under ``DIR/cases/<id>/bag`` (from the worker: on a
    cluster ``out_dir`` must be a path the workers share). Raises :class:`SweepRunError` for an
    output folder that holds another run without ``resume``, :class:`~.cluster.ClusterError`
    when no cluster can be had. ``task_stream``: keep Dask's task stream of the cases in the
    outcome (for the benchmark).

    Timing: ``startup_s`` the cluster's start (or connection), then the warm-up, then
    ``wall_s`` from the first submission to the last result (the sweep on a warm cluster);
    ``end_to_end_s`` covers all of it and the cluster's shutdown.
    """
    from tqdm import tqdm

    out_dir = Path(out_dir).resolve()
    if bags and sweep.scenario is not None:
        raise SweepRunError(
            "--bags: a controller sweep runs its cases in process and records no bags "
            "(run a case's configuration with `drillstring-sim hil` to have them)"
        )
    _check_out_dir(out_dir, resume)
    out_dir.mkdir(parents=True, exist_ok=True)
    res.write_manifest(out_dir, sweep.manifest())
    outcome = SweepOutcome(out_dir=out_dir, cases=len(sweep.cases))

    rows: dict[str, dict[str, Any]] = {}
    todo: list[Case] = []
    for case in sweep.cases:
        saved = res.read_case(out_dir, case.case_id) if resume else None
        if saved is not None and not (retry_failed and saved.get("status") == STATUS_FAILED):
            row = dict(saved["row"])
            row["index"] = case.index  # the position in this sweep file
            row.update(case.values)
            rows[case.case_id] = row
            outcome.skipped += 1
            continue
        todo.append(case)
    if outcome.skipped:
        log(f"sweep: --resume: {outcome.skipped} of {len(sweep.cases)} case(s) already done")
    by_id = {c.case_id: c for c in todo}

    def count(status: str) -> None:
        outcome.ran += 1
        if status == STATUS_OK:
            outcome.ok += 1
        elif status == STATUS_FAILED:
            outcome.failed += 1
        else:
            outcome.diverged += 1

    config_ids = {c.case_id: c.config_id for c in sweep.cases}

    def table_rows() -> list[dict[str, Any]]:
        """The rows as the table holds them (a controller sweep's: with its baselines' KPIs)."""
        if not sweep.baseline:
            return list(rows.values())
        return res.join_baselines(rows.values(), config_ids)

    bar = tqdm(total=len(todo), disable=True)  # replaced once the cluster is there
    last_table = time.monotonic()

    def on_result(case_id: str, value: Any) -> None:
        nonlocal last_table
        case = by_id[case_id]
        result = value if isinstance(value, dict) else _failed_result(case, value)
        row = res.make_row(case.index, case.case_id, case.values, result)
        res.write_case(out_dir, row, result)
        rows[case_id] = row
        count(str(result.get("status")))
        outcome.case_wall_s += float(result.get("wall_s") or 0.0)
        outcome.case_cpu_s += float(result.get("cpu_s") or 0.0)
        if result.get("status") != STATUS_OK:
            bar.write(
                f"sweep: case {case.index} ({case.case_id}) {result.get('status')}: "
                f"{result.get('error')}",
                file=sys.stderr,
            )
        bar.set_postfix_str(
            f"ok {outcome.ok}, failed {outcome.failed + outcome.diverged}", refresh=False
        )
        bar.update(1)
        if time.monotonic() - last_table >= TABLE_EVERY_S:
            res.write_table(out_dir, table_rows(), sweep.axes)
            last_table = time.monotonic()

    def on_tick(running: int) -> None:
        bar.set_postfix_str(
            f"ok {outcome.ok}, failed {outcome.failed + outcome.diverged}, running {running}",
            refresh=True,
        )

    tasks = []
    for case in todo:
        bag_dir = None
        if bags:
            bag_dir = str(res.case_dir(out_dir, case.case_id))
        else:  # a bag left by an earlier --bags run of this case is not this run's
            stale = res.case_dir(out_dir, case.case_id) / "bag"
            if stale.is_dir():
                shutil.rmtree(stale)
        if case.controllers is None:
            tasks.append(
                Task(
                    case.case_id,
                    run_case,
                    (case.case_id, case.config, bag_dir),
                    cost=estimated_cost(case.config),
                )
            )
        else:  # a controller sweep's case: the scenario's closed loop in process
            scn = sweep.scenario
            tasks.append(
                Task(
                    case.case_id,
                    run_control_case,
                    (
                        case.case_id,
                        case.config,
                        case.controllers,
                        scn.duration_s,
                        scn.analysis_start_s,
                    ),
                    cost=estimated_cost(case.config, scn.duration_s),
                )
            )

    t1 = 0.0

    def on_arrival(case_id: str, value: Any) -> None:
        outcome.arrived_s[case_id] = time.perf_counter() - t1
        on_result(case_id, value)

    t0 = time.perf_counter()
    try:
        if todo:
            with dask_client(scheduler, workers, dashboard_address) as (client, info):
                outcome.cluster = info
                outcome.startup_s = time.perf_counter() - t0
                where = "LocalCluster" if info.local else "cluster"
                log(
                    f"sweep: {len(todo)} case(s) on the {where} {info.scheduler} "
                    f"({info.workers} worker(s), {info.threads} thread(s))"
                    + (f"; dashboard {info.dashboard}" if info.dashboard else "")
                )
                if info.threads == 0:
                    log("sweep: the scheduler has no workers yet: waiting for some to join")
                outcome.warmup = warm_up(client)
                log(
                    f"sweep: cluster ready in {outcome.startup_s:.1f} s, workers warmed up "
                    f"(imports, compiled kernels) in {outcome.warmup.seconds:.1f} s"
                )
                for line in outcome.warmup.problems:
                    log(f"sweep: warm-up: {line}")
                bar = tqdm(
                    total=len(todo),
                    unit="case",
                    desc="sweep",
                    file=sys.stderr,
                    disable=not progress,
                    dynamic_ncols=True,
                )
                with contextlib.ExitStack() as stack:
                    stream = None
                    if task_stream:  # Dask's record of every task's phases, per worker
                        from distributed import get_task_stream

                        stream = stack.enter_context(get_task_stream(client))
                    t1 = time.perf_counter()
                    t1_unix = time.time()
                    try:
                        run_tasks(client, tasks, on_arrival, on_tick)
                    finally:
                        outcome.wall_s = time.perf_counter() - t1
                if stream is not None:
                    outcome.task_stream = _relative_stream(stream.data, t1_unix)
    except KeyboardInterrupt:
        outcome.interrupted = True
        log(
            f"sweep: interrupted: {outcome.ran} case(s) finished and saved; "
            "run again with --resume to continue"
        )
    finally:
        bar.close()
        if rows:
            res.write_table(out_dir, table_rows(), sweep.axes)
        outcome.end_to_end_s = time.perf_counter() - t0
    outcome.rows = sorted(table_rows(), key=lambda r: int(r["index"]))
    log(
        f"sweep: {out_dir}: {outcome.ok} ok, {outcome.diverged} diverged, {outcome.failed} "
        f"failed, {outcome.skipped} skipped (--resume) of {outcome.cases} case(s) in "
        f"{outcome.wall_s:.1f} s -> {res.TABLE_PARQUET}, {res.TABLE_CSV}"
    )
    return outcome
