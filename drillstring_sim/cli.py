"""The ``drillstring-sim`` command: a dispatcher over sub-command modules.

Each sub-command module provides ``register(subparsers) -> None``, which adds its parser and
sets ``func`` (a callable taking the parsed arguments and returning an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import sys

# Sub-command modules in the order shown by --help.
SUBCOMMAND_MODULES: tuple[str, ...] = (
    "drillstring_sim.runner",
    "drillstring_sim.bench.cli",
    "drillstring_sim.precompile",
    "drillstring_sim.bag.cli",
    "drillstring_sim.node.replay",
    "drillstring_sim.node.resim",
    "drillstring_sim.bench.soak",
    "drillstring_sim.bench.chaos",
    "drillstring_sim.analysis.cli",
    "drillstring_sim.validation.cli",
    "drillstring_sim.validation.fuzz",
    "drillstring_sim.sweep.cli",
    "drillstring_sim.sweep.report",
    "drillstring_sim.hil.runner",
    "drillstring_sim.view.cli",
)


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every available sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="drillstring-sim",
        description="Riserless drill-string simulator: offline runs, benchmark, bags, analysis.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        module = importlib.import_module(name)
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``drillstring-sim`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
