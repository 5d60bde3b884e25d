"""Entry point of the ``sim_node`` program: stop handlers first, everything else after.

SIGINT and SIGTERM are caught from the first moment the program runs code (before rclpy, the
model and the bag are even imported), so that a signal at any time of start-up ends the node
cleanly with exit code 0: no traceback and no stub bag (see
:func:`drillstring_sim.node.sim_node.main`). Only a signal during the Python interpreter's own
start-up, before any of this package's code runs, ends the process as Python does; no file has
been created at that point.
"""

from __future__ import annotations

import signal
import sys
import threading

_STOP = threading.Event()


def _on_signal(signum: int, frame: object) -> None:
    _STOP.set()


def install_stop_handlers() -> threading.Event:
    """Make SIGINT and SIGTERM set (only) the returned event; safe to call again."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_signal)
    return _STOP


def main(args: list[str] | None = None) -> int:
    """Console script ``sim_node``."""
    install_stop_handlers()
    from drillstring_sim.node import allocator, memtrace

    allocator.configure()  # before any thread: flat RSS over long runs (allocator.py)
    memtrace.start_from_env()  # DRILLSTRING_SIM_MEMTRACE=<period_s>: soak diagnosis only
    from drillstring_sim.node.sim_node import main as node_main

    return node_main(args)


if __name__ == "__main__":  # python -m drillstring_sim.node.launch
    # Run the importable module's main, not this __main__ copy's: sim_node imports
    # drillstring_sim.node.launch, whose stop event must be the one the handlers set.
    from drillstring_sim.node import launch as _launch

    sys.exit(_launch.main())
