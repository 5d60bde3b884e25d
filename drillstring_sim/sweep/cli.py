"""``drillstring-sim sweep SWEEP.yaml --out DIR``: run a parameter sweep on Dask.

``[--scheduler ADDRESS] [--workers N] [--resume [--retry-failed]] [--set KEY=VALUE ...]
[--bags] [--report] [--json] [--no-progress] [--bench-workers 1,2]``

Exit codes: 0 every case ran (diverged / failed cases are rows of the table, not errors of the
sweep: the JSON summary and the log count them), 1 no cluster or an output folder that cannot
be written, 2 a bad sweep file, option or output folder, 130 interrupted by Ctrl-C or SIGTERM
(what finished is saved; ``--resume`` continues).

``--bench-workers 1,2 [--bench-repeat R]`` is the speed-up benchmark (:mod:`.bench`): the sweep
runs afresh once per worker count (R rounds, the counts alternating), each on its own warmed-up
LocalCluster, into ``DIR/bench-r<round>-w<N>``; it prints the sweep's wall time on the warm
cluster and end to end (cluster start included), the speed-ups of both against the first count,
where the time went (Dask's task stream), the share of a core the cases got, the machine's load
average and whether every case's metrics are identical across the runs (one JSON object on
stdout with ``--json``).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path
from typing import Any

EXIT_OK = 0
EXIT_CLUSTER = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


def _err(text: str) -> None:
    print(f"drillstring-sim sweep: {text}", file=sys.stderr)


def _worker_counts(text: str) -> list[int]:
    try:
        counts = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected worker counts like 1,2") from None
    if not counts or any(n < 1 for n in counts) or len(set(counts)) != len(counts):
        raise argparse.ArgumentTypeError(f"{text!r}: expected distinct worker counts >= 1")
    return counts


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n}: need at least 1")
    return n


def _bench(args: argparse.Namespace, sweep: Any) -> int:
    from drillstring_sim.sweep.bench import run_bench

    report = run_bench(
        sweep,
        Path(args.out),
        args.bench_workers,
        repeat=args.bench_repeat,
        bags=args.bags,
        progress=not args.no_progress,
    )
    if args.json:
        print(json.dumps(report, indent=1))
    return EXIT_INTERRUPTED if report["interrupted"] else EXIT_OK


def _interrupt(signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


def _run(args: argparse.Namespace) -> int:
    """The ``sweep`` command; SIGTERM stops it like Ctrl-C (finished cases kept, cluster shut)."""
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        return _run_sweep_command(args)
    except OSError as exc:  # the output folder cannot be written
        _err(f"cannot write into {args.out}: {exc}")
        return EXIT_CLUSTER
    except KeyboardInterrupt:  # before or after the cases ran (during them run_sweep keeps it)
        _err("interrupted")
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run_sweep_command(args: argparse.Namespace) -> int:
    from drillstring_sim.sweep.cluster import ClusterError
    from drillstring_sim.sweep.run import SweepRunError, run_sweep
    from drillstring_sim.sweep.spec import SweepError, load_sweep

    try:
        sweep = load_sweep(args.sweep, args.set or [])
    except SweepError as exc:
        _err(str(exc))
        return EXIT_USAGE
    if args.scheduler and args.workers is not None:
        _err("--workers sets the size of the LocalCluster: the cluster at --scheduler has its own")
        return EXIT_USAGE
    if args.retry_failed and not args.resume:
        _err("--retry-failed needs --resume")
        return EXIT_USAGE
    if args.bench_repeat != 1 and not args.bench_workers:
        _err("--bench-repeat needs --bench-workers")
        return EXIT_USAGE
    if args.bench_workers:
        if args.scheduler or args.resume:
            _err("--bench-workers starts its own LocalClusters: no --scheduler or --resume")
            return EXIT_USAGE
        try:
            return _bench(args, sweep)
        except (SweepRunError, ClusterError) as exc:
            _err(str(exc))
            return EXIT_USAGE if isinstance(exc, SweepRunError) else EXIT_CLUSTER
    try:
        outcome = run_sweep(
            sweep,
            Path(args.out),
            scheduler=args.scheduler,
            workers=args.workers,
            resume=args.resume,
            retry_failed=args.retry_failed,
            bags=args.bags,
            progress=not args.no_progress,
        )
    except SweepRunError as exc:
        _err(str(exc))
        return EXIT_USAGE
    except ClusterError as exc:
        _err(str(exc))
        return EXIT_CLUSTER
    if args.json:
        print(json.dumps(outcome.to_json(), indent=1))
    if outcome.interrupted:
        return EXIT_INTERRUPTED
    if args.report and outcome.rows:
        from drillstring_sim.sweep.report import write_report

        md = write_report(outcome.out_dir)
        print(f"drillstring-sim sweep: report {md}", file=sys.stderr)
    return EXIT_OK


def register(subparsers: Any) -> None:
    """Add the ``sweep`` command."""
    p = subparsers.add_parser(
        "sweep",
        help="parameter sweep on Dask: one row of metrics per case",
        description="Run every case of SWEEP.yaml (a base config and grid / zip / random "
        "axes over dotted config keys) as a Dask task, on a LocalCluster of single-threaded "
        "workers or on a running cluster, into DIR/cases/<id>/ and one table "
        "DIR/results.parquet (+ results.csv). See docs/sweeps.md.",
    )
    p.add_argument("sweep", metavar="SWEEP.yaml", help="sweep file (see config/sweeps/)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder of the sweep")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="address of a running Dask scheduler, e.g. tcp://scheduler-host:8786 "
        "(default: a LocalCluster on this machine)",
    )
    p.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        metavar="N",
        help="worker processes of the LocalCluster (default: one per usable core)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue a sweep in DIR: skip cases whose result exists (same resolved config)",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="with --resume, run the cases that failed (not those that diverged) again",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override applied to every case, e.g. numerics.record_length_s=20 (repeatable)",
    )
    p.add_argument(
        "--bags",
        action="store_true",
        help="also record each case's bag in DIR/cases/<id>/bag (needs DIR shared with the "
        "workers on a cluster)",
    )
    p.add_argument("--report", action="store_true", help="write the sweep-report when done")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument(
        "--bench-workers",
        type=_worker_counts,
        default=None,
        metavar="N1,N2",
        help="benchmark: run the sweep afresh on LocalClusters of N1, N2, ... workers into "
        "DIR/bench-w<N> and print the speed-ups",
    )
    p.add_argument(
        "--bench-repeat",
        type=_positive_int,
        default=1,
        metavar="R",
        help="with --bench-workers: R rounds, the worker counts alternating (default 1)",
    )
    p.set_defaults(func=_run)


def main(argv: list[str] | None = None) -> int:
    """``python -m drillstring_sim.sweep.cli SWEEP.yaml ...``."""
    top = argparse.ArgumentParser(prog="drillstring-sim")
    sub = top.add_subparsers(dest="command")
    register(sub)
    args = top.parse_args(["sweep", *(sys.argv[1:] if argv is None else argv)])
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
