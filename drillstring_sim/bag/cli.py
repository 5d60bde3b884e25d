"""``drillstring-sim bag info BAG`` and ``drillstring-sim bag repair BAG``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .errors import BagError
from .reader import bag_info, check_bag, format_bag_info
from .repair import repair_bag


def _info(args: argparse.Namespace) -> int:
    if args.check:
        try:
            report = check_bag(args.bag)
        except BagError as exc:
            print(f"drillstring-sim bag info: {exc}", file=sys.stderr)
            return 1
        print(report.format())
        return 0 if report.ok else 1
    try:
        info = bag_info(args.bag)
    except BagError as exc:
        print(f"drillstring-sim bag info: {exc}", file=sys.stderr)
        return 1
    print(format_bag_info(info))
    return 0


def _repair(args: argparse.Namespace) -> int:
    try:
        report = repair_bag(args.bag)
    except BagError as exc:
        print(f"drillstring-sim bag repair: {exc}", file=sys.stderr)
        return 1
    print(report.format())
    return 0


def register(subparsers: Any) -> None:
    """Add the ``bag`` command with its ``info`` and ``repair`` sub-commands."""
    parser = subparsers.add_parser(
        "bag",
        help="inspect or repair a recorded bag",
        description="Inspect (info) or repair (repair) a rosbag2-layout MCAP bag.",
    )
    sub = parser.add_subparsers(dest="bag_command", metavar="ACTION")
    info = sub.add_parser(
        "info",
        help="duration, start, message counts per topic",
        description="Show what `ros2 bag info` shows. Every chunk is checked against its CRC "
        "(a corrupt chunk: one line naming it, exit 1).",
    )
    info.add_argument("bag", help="bag folder (with metadata.yaml) or .mcap file")
    info.add_argument(
        "--check",
        action="store_true",
        help="verify the bag whole: every chunk CRC, the structure of the data section, "
        "message indexes, statistics, summary CRC and metadata.yaml; lists every problem, "
        "exit 1 if there is one",
    )
    info.set_defaults(func=_info)
    repair = sub.add_parser(
        "repair",
        help="recover a bag whose recorder was killed",
        description="Recover every good chunk of an unfinished or damaged MCAP file (bad chunks "
        "are skipped and reported), write the repaired bag beside it and swap it in only when "
        "complete; the original is kept as <file>.broken. A finished bag that passes every "
        "check is left alone. Exit 1 with one line when nothing can be done.",
    )
    repair.add_argument("bag", help="bag folder, its .mcap file or an .mcap.broken backup")
    repair.set_defaults(func=_repair)

    def _usage(_args: argparse.Namespace) -> int:
        parser.print_help(sys.stderr)
        return 2

    parser.set_defaults(func=_usage)


def main(argv: list[str] | None = None) -> int:
    """Run the ``bag`` command on its own (``python -m drillstring_sim.bag.cli info BAG``)."""
    top = argparse.ArgumentParser(prog="drillstring-sim")
    sub = top.add_subparsers(dest="command")
    register(sub)
    args = top.parse_args(["bag", *(sys.argv[1:] if argv is None else argv)])
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
