"""The stop request of the ``sim_node`` process: SIGINT and SIGTERM set one event.

One module-level event for the whole process, set by the handlers that
:func:`install_stop_handlers` installs. The entry point (:mod:`.launch`) installs them before it
imports anything heavy, start-up (:mod:`.startup`) again before rclpy starts, and the bag
recorder watches the same event to give up opening a bag when a stop comes during start-up
(``Recorder.open(cancelled=...)``).

This module imports nothing of the package and is never run as ``__main__``: whichever way the
program starts (console script, ``ros2 run``, ``python -m drillstring_sim.node.launch``), there
is exactly one copy of it and so one event (a module that is both ``__main__`` and imported
exists twice, each copy with its own event).
"""

from __future__ import annotations

import signal
import threading

__all__ = ["install_stop_handlers"]

_STOP = threading.Event()


def _on_signal(signum: int, frame: object) -> None:
    _STOP.set()


def install_stop_handlers() -> threading.Event:
    """Make SIGINT and SIGTERM set (only) the returned event; safe to call again."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_signal)
    return _STOP
