"""The command queue of ``sim_node``: reset, snapshot and restore, run between two periods.

A service callback (``~/reset``, ``~/snapshot``, ``~/restore``) or a lifecycle transition
(cleanup) runs in an executor thread, but the model belongs to the stepping thread. So the
request is queued (:meth:`CommandQueue.submit`), the stepping thread is woken, runs every
queued command before its next period (:meth:`CommandQueue.run`) and answers each; the caller
waits for its answer at most ``COMMAND_TIMEOUT_S``. What a command does to the model and the
time base is :class:`~drillstring_sim.node.sim_node.SimNode`'s (``SimNode.command``).
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable

__all__ = ["COMMAND_TIMEOUT_S", "Command", "CommandQueue"]

COMMAND_TIMEOUT_S = 30.0  # reset / snapshot / restore


@dataclasses.dataclass
class Command:
    """A request (reset, snapshot, restore) run by the stepping thread between two periods."""

    name: str
    done: threading.Event = dataclasses.field(default_factory=threading.Event)
    ok: bool = False
    message: str = ""


class CommandQueue:
    """Commands waiting for the stepping thread; any thread submits, the stepping thread runs."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pending: list[Command] = []

    @property
    def pending(self) -> bool:
        """Whether a command waits (read without the lock: the stepping loop looks every pass,
        and a command queued just after the look is run on the next pass)."""
        return bool(self._pending)

    def submit(
        self, name: str, wake: Callable[[], None], timeout_s: float = COMMAND_TIMEOUT_S
    ) -> tuple[bool, str]:
        """Queue ``name``, ``wake()`` the stepping thread and wait for the answer (ok,
        message); (False, "... not done in ...") after ``timeout_s``."""
        cmd = Command(name)
        with self._lock:
            self._pending.append(cmd)
        wake()
        if not cmd.done.wait(timeout_s):
            return False, f"{name}: not done in {timeout_s:g} s"
        return cmd.ok, cmd.message

    def run(
        self, execute: Callable[[str], tuple[bool, str]], log_info: Callable[[str], None]
    ) -> None:
        """Run the queued commands with ``execute(name) -> (ok, message)`` (stepping thread,
        between periods), log each success and answer each; a command that raises answers
        failure instead of ending the loop."""
        with self._lock:
            commands, self._pending = self._pending, []
        for cmd in commands:
            try:
                cmd.ok, cmd.message = execute(cmd.name)
            except Exception as exc:  # a failed restore must answer, not kill the loop
                cmd.ok, cmd.message = False, f"{cmd.name} failed: {type(exc).__name__}: {exc}"
            if cmd.ok:
                log_info(cmd.message)
            cmd.done.set()
