"""Entry point of the ``sim_node`` program: stop handlers first, everything else after.

SIGINT and SIGTERM are caught from the first moment the program runs code (before rclpy, the
model and the bag are even imported; :mod:`.stop_signals`), so that a signal at any time of
start-up ends the node cleanly with exit code 0: no traceback and no stub bag (see
:func:`drillstring_sim.node.startup.main`). Only a signal during the Python interpreter's own
start-up, before any of this package's code runs, ends the process as Python does; no file has
been created at that point.

The program is started as the console script ``sim_node``, as ``ros2 run drillstring_sim
sim_node`` (the launcher ``lib/drillstring_sim/sim_node``), by ``ros2 launch drillstring_sim
sim.launch.py``, or as ``python -m drillstring_sim.node.launch`` (the tests, the HIL runner,
the ``lockstep_sim`` fixture and the bench tools); each imports the node's modules once.
"""

from __future__ import annotations

import sys

from drillstring_sim.node.stop_signals import install_stop_handlers


def main(args: list[str] | None = None) -> int:
    """Console script ``sim_node``: stop handlers, allocator, memory tracing, then the node."""
    install_stop_handlers()
    from drillstring_sim.node import allocator, memtrace

    allocator.configure()  # before any thread: flat RSS over long runs (allocator.py)
    memtrace.start_from_env()  # DRILLSTRING_SIM_MEMTRACE=<period_s>: soak diagnosis only
    from drillstring_sim.node.startup import main as node_main

    return node_main(args)


if __name__ == "__main__":  # python -m drillstring_sim.node.launch
    sys.exit(main())
