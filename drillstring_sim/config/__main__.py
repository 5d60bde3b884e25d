"""``python -m drillstring_sim.config [FILE] [--set KEY=VALUE ...]``: check a configuration file
and print it resolved (every default written out), or ``--markdown``: print docs/config.md
(``make docs``)."""

from __future__ import annotations

import argparse
import sys

import yaml

from . import ConfigError, load_config, schema_markdown, to_dict


def main(argv: list[str] | None = None) -> int:
    """The command; returns its exit code (1: the configuration is invalid)."""
    parser = argparse.ArgumentParser(
        prog="python -m drillstring_sim.config",
        description="Check a configuration file, or print the configuration reference.",
    )
    parser.add_argument("config", nargs="?", help="YAML file to check (default: shipped one)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--markdown", action="store_true", help="print docs/config.md")
    args = parser.parse_args(argv)
    if args.markdown:
        sys.stdout.write(schema_markdown())
        return 0
    try:
        cfg = load_config(args.config, args.set)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    sys.stdout.write(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
