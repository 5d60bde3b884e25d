"""The node's input subscriptions, taken by the stepping thread itself.

An rclpy executor serves a message by rebuilding its wait set over every entity of the node
(about 30 services of the lifecycle node, parameters and ``~/step`` ..., the timers, the
subscriptions), then handing the callback to a thread: 0.4-0.7 ms of GIL-holding Python per
message on this project's machines. A controller closing its loop at 1 kHz sends a command
every period: with the executor serving such a stream the 1 kHz node took 0.8-0.95 cores and
overran 400-3400 periods in 15 s, against 0.4-0.5 cores and 70-300 overruns with the inputs
taken here (``drillstring-sim bench --node --rate 1000 --compact --topics-rate 100
--input-stream 1000``; issue 11). Taking a message straight from the subscription
(``take_message``, what the executor does underneath) costs about 1 us when none waits.

So the input subscriptions are in an :class:`InputGroup`, which the executor never serves (it
leaves them out of its wait set); :meth:`InputPoller.poll`, called by the stepping thread as
each period is granted (and every ``idle_wait_s`` while no period is), takes every message
waiting and passes it to the node's callback, with its DDS reception time as its arrival: a
period applies the newest valid value that arrived before it started.

In synchronous lockstep the periods wait for the inputs. Until issue 22 the executor served
them there: the command's arrival woke the executor's thread, which rebuilt its wait set and
handed the callback to a pool thread, which woke the stepping thread: three threads and two
wait-set rebuilds per period between a controller's command and the next step, each waiting
for the GIL and, on a busy machine, for a core. Now the stepping thread itself waits on an
:class:`InputWaiter`: rcl's wait (the GIL released) over the input subscriptions only and a
guard condition that the clock triggers when something else needs the loop (a step request, a
pause, a parameter change, the stop). It wakes when the command arrives, takes it and steps.

Both paths hold the group (mutually exclusive, as rclpy's own group), so that no two threads
handle one topic at once (the stop's drain runs after the stepping thread) and the messages
stay in order. Nothing here knows the node: the callbacks, the subscriptions and the context
are passed in.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from typing import Any

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup

__all__ = [
    "InputGroup",
    "InputPoller",
    "InputWaiter",
    "arrival_from_info",
    "take_waiting",
    "transport_s",
]

# a burst larger than the reader history cannot be waiting: a bound against a publisher that
# outpaces the take (the rest waits for the next period)
MAX_TAKES_PER_TOPIC = 1000


def _never() -> bool:
    return False


class InputGroup(MutuallyExclusiveCallbackGroup):
    """A mutually exclusive callback group that the executor may serve only while
    ``executor_takes()`` (default: never); :class:`InputPoller` serves it otherwise."""

    def __init__(self, executor_takes: Callable[[], bool] = _never) -> None:
        super().__init__()
        self._executor_takes = executor_takes

    def can_execute(self, entity: Any) -> bool:
        """False (the entity is not even waited on) unless the executor takes the inputs."""
        return self._executor_takes() and super().can_execute(entity)


def arrival_from_info(info: dict[str, Any], now_mono: float, now_ns: int) -> float:
    """The monotonic time a message was received by DDS (``received_timestamp``, system clock
    ns) given the monotonic and system clocks read now; ``now_mono`` when not known."""
    rx_ns = int(info.get("received_timestamp") or 0) if isinstance(info, dict) else 0
    if rx_ns <= 0:
        return now_mono
    return now_mono - max(0, now_ns - rx_ns) * 1e-9


def transport_s(info: dict[str, Any]) -> float | None:
    """DDS transport time of a message (s): its reception less its publication, both on the
    system clock of this machine (None when either is not known)."""
    if not isinstance(info, dict):
        return None
    rx = int(info.get("received_timestamp") or 0)
    tx = int(info.get("source_timestamp") or 0)
    if rx <= 0 or tx <= 0:
        return None
    return max(0, rx - tx) * 1e-9


def take_waiting(
    sub: Any,
    handle_message: Callable[[Any, float], None],
    *,
    max_takes: int | None = None,
    deadline_s: float | None = None,
    on_info: Callable[[dict[str, Any]], None] | None = None,
) -> int:
    """Take the messages waiting on one rclpy subscription (``raw``: bytes, else the message),
    oldest first, and call ``handle_message(data, arrival_s)`` for each (arrival: the DDS
    reception, monotonic s) after ``on_info(message_info)``; returns how many. At most
    ``max_takes``, and none after the monotonic ``deadline_s``. Raises what ``take_message``
    raises (a destroyed subscription or context)."""
    n = 0
    while (max_takes is None or n < max_takes) and (
        deadline_s is None or time.monotonic() < deadline_s
    ):
        with sub.handle:  # as rclpy's executor takes a message
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
        if taken is None:
            break
        data, info = taken
        if on_info is not None:
            on_info(info)
        handle_message(data, arrival_from_info(info, time.monotonic(), time.time_ns()))
        n += 1
    return n


class InputWaiter:
    """Blocks its caller until a message waits on one of ``subscriptions``, :meth:`wake` is
    called (from any thread) or a timeout: one rcl wait (the GIL released) over these
    subscriptions and a guard condition, nothing else of the node.

    ``context``: the rclpy Context of the subscriptions. :meth:`close` (by the waiting thread,
    before the context is shut down) releases the guard condition; a wait or wake after it
    returns at once. A wait that raises (a destroyed subscription or context) sets
    :attr:`failed`; the caller then waits otherwise.
    """

    def __init__(self, subscriptions: Sequence[Any], context: Any) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        self._subs = list(subscriptions)
        self._context = context
        self._lock = threading.Lock()  # the guard's life (wake from other threads, close)
        self._guard: Any = _rclpy.GuardCondition(context.handle)
        self._wait_set = _rclpy.WaitSet(len(self._subs), 1, 0, 0, 0, 0, context.handle)
        self.failed = False

    def wake(self) -> None:
        """Make the current (or the next) :meth:`wait` return."""
        with self._lock:
            if self._guard is not None:
                self._guard.trigger_guard_condition()

    def wait(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` (s) for a message on a subscription, or a wake."""
        guard = self._guard
        if guard is None or self.failed:
            return
        try:
            with ExitStack() as held:  # the handles stay valid through the wait
                for sub in self._subs:
                    held.enter_context(sub.handle)
                held.enter_context(guard)
                held.enter_context(self._context.handle)
                ws = self._wait_set
                ws.clear_entities()
                for sub in self._subs:
                    ws.add_subscription(sub.handle)
                ws.add_guard_condition(guard)
                ws.wait(max(0, round(timeout_s * 1e9)))
        except Exception:  # a destroyed subscription, guard or context: no more waits here
            self.failed = True

    def close(self) -> None:
        """Release the guard condition (no wait may be under way)."""
        with self._lock:
            guard, self._guard = self._guard, None
        if guard is not None:
            try:
                guard.destroy_when_not_in_use()
            except Exception:  # the context is gone already
                pass


class InputPoller:
    """Takes the messages waiting on ``subscriptions`` (rclpy Subscriptions created ``raw``
    in ``group``) and calls ``callback(subscription, data, arrival_s)`` for each, in order."""

    def __init__(
        self,
        subscriptions: Sequence[Any],
        group: InputGroup,
        executor_takes: Callable[[], bool],
        callback: Callable[[Any, bytes, float], None],
        *,
        on_error: Callable[[str], None] = lambda _text: None,
        on_info: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        self._subs = list(subscriptions)
        self._group = group
        self._executor_takes = executor_takes
        self._callback = callback
        self._on_error = on_error
        self._on_info = on_info
        self.failed = False  # a take raised (subscription or context destroyed): no more polls

    @property
    def active(self) -> bool:
        """Whether :meth:`poll` takes the inputs now (the executor does not)."""
        return not self.failed and not self._executor_takes()

    def poll(self) -> int:
        """Take and handle every message waiting; returns how many (0 while the executor takes
        the inputs). A topic the executor is serving at this moment is left to it."""
        if not self.active:
            return 0
        n = 0
        for sub in self._subs:
            if not self._group.beginning_execution(sub):
                continue
            try:
                n += take_waiting(
                    sub,
                    lambda data, arrival, sub=sub: self._callback(sub, data, arrival),
                    max_takes=MAX_TAKES_PER_TOPIC,
                    on_info=self._on_info,
                )
            except Exception as exc:  # a destroyed subscription or context
                self.failed = True
                self._on_error(f"{type(exc).__name__}: {exc}")
                return n
            finally:
                self._group.ending_execution(sub)
        return n
