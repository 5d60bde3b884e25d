"""The sweep speed-up benchmark: ``drillstring-sim sweep SWEEP.yaml --out DIR --bench-workers 1,2``.

The sweep runs afresh once per worker count (``--bench-repeat R``: R rounds, the counts
alternating within each round, so that a change of the machine's load hits every count alike),
each on its own LocalCluster, into ``DIR/bench-r<round>-w<N>``. For each run it reports:

- ``wall_s``: the sweep on a warm cluster (first submission to last result), and the speed-up
  on it against the first count of the same round;
- ``end_to_end_s``: everything the user waits (cluster start, warm-up, sweep, table, shutdown),
  and the speed-up on that;
- where the time goes, from Dask's task stream (:func:`timeline`): per worker the tasks run, the
  time they computed, the idle time before the first task, between tasks and after the last;
  the lag from a task's end on its worker to its result at the client;
- the share of a core the cases got (their CPU time / wall time: below 1 when other processes
  compete for the cores, which caps the speed-up), the machine's 1-minute load average before and
  after, and whether every case's results are identical to the first run's.
"""

from __future__ import annotations

import itertools
import math
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from drillstring_sim.sweep.cluster import task_name
from drillstring_sim.sweep.run import SweepOutcome, run_sweep
from drillstring_sim.sweep.spec import Sweep

TIMING_COLUMNS = (
    "summary.wall_s",
    "summary.build_s",
    "summary.real_time_factor",
    "summary.step_s",  # a controller sweep's case
)


def metric_columns(row: Mapping[str, Any]) -> dict[str, Any]:
    """The result columns that must agree between two runs of a case (not timing or worker)."""
    return {
        k: v
        for k, v in row.items()
        if (
            k.startswith(("metrics.", "summary.", "kpis.", "baseline.kpis."))
            or k in ("status", "controlled")
        )
        and k not in TIMING_COLUMNS
    }


def timeline(outcome: SweepOutcome) -> dict[str, Any]:
    """Where the sweep's wall time went, from its Dask task stream (needs ``task_stream=True``).

    Per worker: ``tasks``, ``compute_s`` (the tasks' compute phases), ``idle_before_first_s``
    (submission to the first compute), ``idle_between_s`` (gaps between its tasks, including
    their transfer and deserialisation), ``idle_after_last_s`` (its last compute to the sweep's
    end: the tail imbalance plus the harvest of the last result). ``outside_cases_s``: worker
    time not computing (wall x workers - compute). ``result_lag_s``: mean and max of the time
    from a task's end on its worker to its result at the client.
    """
    wall = outcome.wall_s
    per: dict[str, dict[str, Any]] = {}
    lags = []
    for rec in outcome.task_stream or []:
        compute = [p for p in rec["phases"] if p["action"] == "compute"]
        if not compute:
            continue
        start, stop = compute[0]["start_s"], compute[-1]["stop_s"]
        per.setdefault(rec["worker"], {"spans": []})["spans"].append((start, stop))
        arrived = outcome.arrived_s.get(task_name(rec["key"]))
        if arrived is not None:
            lags.append(arrived - stop)
    workers: dict[str, dict[str, Any]] = {}
    for address, entry in sorted(per.items()):
        spans = sorted(entry["spans"])
        gaps = sum(max(0.0, b[0] - a[1]) for a, b in itertools.pairwise(spans))
        workers[address] = {
            "tasks": len(spans),
            "compute_s": round(sum(b - a for a, b in spans), 3),
            "idle_before_first_s": round(spans[0][0], 3),
            "idle_between_s": round(gaps, 3),
            "idle_after_last_s": round(wall - spans[-1][1], 3),
        }
    n = outcome.cluster.workers if outcome.cluster else len(workers)
    compute_total = sum(w["compute_s"] for w in workers.values())
    return {
        "workers": workers,
        "outside_cases_s": round(wall * n - compute_total, 3),
        "result_lag_s": {
            "mean": round(sum(lags) / len(lags), 4) if lags else None,
            "max": round(max(lags), 4) if lags else None,
        },
    }


def run_bench(
    sweep: Sweep,
    out_dir: Path,
    counts: Sequence[int],
    *,
    repeat: int = 1,
    bags: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = lambda line: print(line, file=sys.stderr),
) -> dict[str, Any]:
    """Run the benchmark; its JSON report (when interrupted, of the runs that finished, with
    ``interrupted`` true)."""
    import subprocess
    import time

    try:
        commit = subprocess.run(
            ["git", "-C", str(Path(__file__).resolve().parent), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    report: dict[str, Any] = {
        "interrupted": False,
        "commit": commit or None,
        "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "sweep": str(sweep.path),
        "cases": len(sweep.cases),
        "cpu_count": os.cpu_count(),
        "rounds": repeat,
        "runs": [],
    }
    reference: dict[str, dict[str, Any]] | None = None
    for rnd in range(1, repeat + 1):
        first: SweepOutcome | None = None
        for n in counts:
            load_before = os.getloadavg()[0]
            outcome = run_sweep(
                sweep,
                Path(out_dir) / f"bench-r{rnd}-w{n}",
                workers=n,
                resume=False,
                bags=bags,
                progress=progress,
                log=log,
                task_stream=True,
            )
            if outcome.interrupted:
                report["interrupted"] = True
                return report
            load_after = os.getloadavg()[0]
            rows = {r["case_id"]: metric_columns(r) for r in outcome.rows}
            if reference is None:
                reference = rows
            first = first or outcome
            entry = outcome.to_json()
            entry.update(
                round=rnd,
                speedup_vs_first=_ratio(first.wall_s, outcome.wall_s),
                speedup_end_to_end_vs_first=_ratio(first.end_to_end_s, outcome.end_to_end_s),
                identical_to_first=rows == reference,
                load_average_1min_before=round(load_before, 2),
                load_average_1min_after=round(load_after, 2),
                timeline=timeline(outcome),
            )
            report["runs"].append(entry)
            log(_line(entry, counts[0]))
    return report


def _ratio(a: float, b: float) -> float:
    return round(a / b, 3) if b > 0 else math.nan


def _line(e: Mapping[str, Any], n0: int) -> str:
    tl = e["timeline"]
    return (
        f"sweep benchmark: round {e['round']}, {e['workers']} worker(s): sweep on the warm "
        f"cluster {e['wall_s']:.1f} s (speed-up vs {n0}: {e['speedup_vs_first']:.2f}); "
        f"end to end {e['end_to_end_s']:.1f} s (cluster start {e['startup_s']:.1f} s, warm-up "
        f"{e['warmup_s']:.1f} s; speed-up {e['speedup_end_to_end_vs_first']:.2f}); "
        f"{e['ok']} ok / {e['ran']}; worker time outside the cases {tl['outside_cases_s']:.1f} s; "
        f"efficiency {e['parallel_efficiency']}, cases got {e['cpu_share']} of a core; "
        f"results identical: {'yes' if e['identical_to_first'] else 'NO'}; load average "
        f"{e['load_average_1min_before']:.2f} before, {e['load_average_1min_after']:.2f} after"
    )
