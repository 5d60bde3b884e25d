"""``drillstring-sim bag info BAG`` and ``drillstring-sim bag repair BAG``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .errors import BagError
from .reader import bag_info, format_bag_info
from .repair import repair_bag


def _info(args: argparse.Namespace) -> int:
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
        description="Show what `ros2 bag info` shows.",
    )
    info.add_argument("bag", help="bag folder (with metadata.yaml) or .mcap file")
    info.set_defaults(func=_info)
    repair = sub.add_parser(
        "repair",
        help="recover a bag whose recorder was killed",
        description="Recover every complete chunk of an unfinished MCAP file, keep the original "
        "as <file>.broken and write a valid .mcap and metadata.yaml.",
    )
    repair.add_argument("bag", help="bag folder (or its .mcap file)")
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
