"""``drillstring-sim bench``: speed of the coupled model, and of the live node (``--node``).

The model benchmark runs the Table 4-6 string with every effect on (two-way coupling, wall
contact, sea loads, stick-slip, heave compensator), after a warm-up (JIT compilation, first
refreshes), and prints DOFs, steps per second, the real-time factor (simulated seconds per wall
second) and where the time of one step goes.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from drillstring_sim.bench.model import print_table, run_model_benchmark

# The docstring above is the command's --help description. The tools behind the options:
# the model benchmark (.model, the default), --accuracy (.accuracy), --scaling (.scaling),
# --compare TREE (.compare), --node and --lockstep N (.node), --startup (.startup),
# --in-process SCENARIO and --env ID (.closedloop).


def _run(args: argparse.Namespace) -> int:
    if getattr(args, "closed_loop_report", False):
        from drillstring_sim.bench.closedloop import closed_loop_report

        blocks = closed_loop_report(args.write_docs)
        if not args.write_docs:
            print("\n\n".join(blocks.values()))
        return 0
    if getattr(args, "in_process", None) or getattr(args, "env", None):
        from drillstring_sim.bench.closedloop import (
            format_result,
            run_env_benchmark,
            run_loop_benchmark,
        )

        if args.in_process:
            res = run_loop_benchmark(args.in_process, args.periods)
        else:
            res = run_env_benchmark(args.env, args.periods or 3000, tuple(args.set))
        print(json.dumps(res, indent=2) if args.json else format_result(res))
        return 0
    if getattr(args, "accuracy", False):  # speed against accuracy (accuracy.py)
        from drillstring_sim.bench.accuracy import main as accuracy_main

        return accuracy_main(args)
    if getattr(args, "scaling", False):  # cost growth and memory per DOF (scaling.py)
        from drillstring_sim.bench.scaling import main as scaling_main

        return scaling_main(args)
    if getattr(args, "lockstep", 0):
        from drillstring_sim.bench.node import run_lockstep_benchmark

        res = [
            run_lockstep_benchmark(args.lockstep, m, tuple(args.set)) for m in ("service", "sync")
        ]
        print(json.dumps(res, indent=2) if args.json else "\n\n".join(map(_format_node, res)))
        if not args.node:
            return 0
    if args.startup:  # start-up time of the node (startup.py)
        from drillstring_sim.bench.startup import run_startup_benchmark, which_prefix

        res = run_startup_benchmark(which_prefix(args.prefix), keep_cache=args.keep_cache)
        print(json.dumps(res, indent=2) if args.json else _format_node(res))
        return 0
    if args.compare:  # this model against another checkout's, interleaved (compare.py)
        from drillstring_sim.bench.compare import format_compare, run_compare

        try:
            res = run_compare(
                args.compare,
                args.element_length[0],
                args.dt,
                args.duration,
                overrides=tuple(args.set),
                this_overrides=tuple(args.set_this),
            )
        except ValueError as e:
            print(f"drillstring-sim bench: {e}", file=sys.stderr)
            return 2
        print(json.dumps(res, indent=2) if args.json else format_compare(res))
        return 0
    if args.node:
        from drillstring_sim.bench.node import run_node_benchmark

        attach = None
        if args.dashboard:  # the dashboard (and a browser on it) attached: view/bench_attach.py
            from drillstring_sim.view.bench_attach import DashboardAttachment

            attach = DashboardAttachment(
                browser=args.dashboard == "browser", nice=args.dashboard_nice
            )
        res = run_node_benchmark(
            duration_s=args.duration,
            overrides=tuple(args.set),
            publish_rate_hz=args.rate,
            compact_state=args.compact,
            topics_rate_hz=args.topics_rate,
            publish_at=args.publish_at,
            node_params=tuple(args.node_param),
            input_stream_hz=args.input_stream,
            attach=attach,
        )
        print(json.dumps(res, indent=2) if args.json else _format_node(res))
        return 0
    rows = [
        run_model_benchmark(le, args.dt, args.duration, overrides=tuple(args.set))
        for le in args.element_length
    ]
    if args.json:
        print(json.dumps(rows[0] if len(rows) == 1 else rows, indent=2))
    else:
        print_table(rows)
    return 0


def _format_node(res: dict[str, Any]) -> str:
    return "\n".join(f"{k}: {v}" for k, v in res.items())


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench`` to the ``drillstring-sim`` parser."""
    p = subparsers.add_parser(
        "bench",
        help="benchmark the model (or the live node with --node)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--element-length",
        type=float,
        nargs="+",
        default=[10.0],
        metavar="M",
        help="target element length(s) in m (several: one row each)",
    )
    p.add_argument("--dt", type=float, default=0.001, help="time step in s (default 0.001)")
    p.add_argument(
        "--duration",
        type=float,
        default=10.0,
        help="simulated seconds timed per size (default 10; node: wall seconds)",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument(
        "--node",
        action="store_true",
        help="benchmark the live node in real time (jitter, CPU, latency)",
    )
    # --node options (node.py)
    p.add_argument(
        "--rate",
        type=float,
        default=100.0,
        metavar="HZ",
        help="with --node: the node's publish_rate_hz (default 100, at most 1000)",
    )
    p.add_argument(
        "--compact",
        action="store_true",
        help="with --node: compact_state on; jitter and latency measured on sim/state",
    )
    p.add_argument(
        "--topics-rate",
        type=float,
        default=0.0,
        metavar="HZ",
        help="with --node: the node's topics_rate_hz (default 0: every period)",
    )
    p.add_argument(
        "--publish-at",
        choices=("deadline", "computed"),
        default="deadline",
        help="with --node: the node's publish_at (default deadline)",
    )
    p.add_argument(
        "--node-param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="with --node: a further node parameter, e.g. markers_rate_hz:=1.0 (repeatable)",
    )
    p.add_argument(
        "--input-stream",
        type=float,
        default=0.0,
        metavar="HZ",
        help="with --node: another process publishes platform/heave at HZ through the "
        "measurement, as a controller closing its loop every period (default 0: none)",
    )
    p.add_argument(
        "--dashboard",
        nargs="?",
        const="browser",
        choices=("browser", "server"),
        default=None,
        help="with --node: drillstring-sim dashboard attached through the measurement, with a "
        "headless Chromium on its page (browser, the default) or alone (server); adds its CPU, "
        "page load and refresh rate (view/bench_attach.py)",
    )
    p.add_argument(
        "--dashboard-nice",
        type=int,
        default=10,
        metavar="N",
        help="with --dashboard: niceness of the dashboard and of its browser (default 10, the "
        "dashboard's default; 0: normal priority)",
    )
    p.add_argument(
        "--lockstep",
        type=int,
        default=0,
        metavar="N",
        help="benchmark lockstep stepping of the node: N periods through ~/step, then N in "
        "synchronous mode (lockstep_wait_for)",
    )
    p.add_argument(
        "--startup",
        action="store_true",
        help="time the node's start-up to the first /wob: first start after an install "
        "(clears the kernel cache) and cached starts",
    )
    p.add_argument(
        "--prefix",
        metavar="VENV",
        help="with --startup: the venv whose install is timed (default: this Python's)",
    )
    p.add_argument(
        "--keep-cache",
        action="store_true",
        help="with --startup: keep the kernel cache (the first start is then a cached one)",
    )
    p.add_argument(
        "--compare",
        metavar="TREE",
        help="time this model against the one of another source checkout TREE (e.g. a git "
        "worktree of an older commit), both in this process, in alternating slices: the "
        "speed ratio measured in one run, and whether the outputs are identical",
    )
    p.add_argument(
        "--in-process",
        metavar="SCENARIO",
        help="a HIL scenario's open loop against its in-process closed loop, interleaved: "
        "both real-time factors and the loop's overhead per period",
    )
    p.add_argument(
        "--env",
        metavar="ID",
        help="a Gymnasium env (e.g. drillstring_sim/StickSlip-v0) against the model on the same "
        "mesh and inputs, interleaved: both real-time factors (needs the [gym] extra)",
    )
    p.add_argument(
        "--closed-loop-report",
        action="store_true",
        help="every shipped HIL scenario in process, each Gymnasium env against the model and "
        "the docs' gym example: markdown tables (docs/controllers.md's generated blocks)",
    )
    p.add_argument(
        "--write-docs",
        metavar="FILE",
        default=None,
        help="with --closed-loop-report: write the blocks into FILE (docs/controllers.md)",
    )
    p.add_argument(
        "--periods",
        type=int,
        default=None,
        metavar="N",
        help="with --in-process / --env: output periods to time (default: the scenario's "
        "duration / 3000)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="config override (repeatable)",
    )
    p.add_argument(
        "--set-this",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="with --compare: a config override of this tree's model only (repeatable); "
        "with --compare . the cost of an option in one run",
    )
    from drillstring_sim.bench.accuracy import add_arguments as add_accuracy_arguments

    add_accuracy_arguments(p)
    from drillstring_sim.bench.scaling import add_arguments as add_scaling_arguments

    add_scaling_arguments(p)
    p.set_defaults(func=_run)
