"""``python -m drillstring_sim.bench [OPTIONS]``: the same as ``drillstring-sim bench OPTIONS``."""

from __future__ import annotations

import sys

from drillstring_sim.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
