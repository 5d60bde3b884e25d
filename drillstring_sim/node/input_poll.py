"""The node's input subscriptions, taken by the stepping thread at each period's start.

An rclpy executor serves a message by rebuilding its wait set over every entity of the node
(about 30 services of the lifecycle node, parameters and ``~/step`` ..., the timers, the
subscriptions), then handing the callback to a thread: 0.4-0.7 ms of GIL-holding Python per
message on this project's machines. A controller closing its loop at 1 kHz sends a command
every period: with the executor serving such a stream the 1 kHz node took 0.8-0.95 cores and
overran 400-3400 periods in 15 s, against 0.4-0.5 cores and 70-300 overruns with the inputs
taken here (``drillstring-sim bench --node --rate 1000 --compact --topics-rate 100
--input-stream 1000``; issue 11). Taking a message straight from the subscription
(``take_message``, what the executor does underneath) costs about 1 us when none waits.

So the input subscriptions are in an :class:`InputGroup`: the executor waits on them and
serves them only while ``executor_takes()`` is true (synchronous lockstep, where the clock
waits for their arrival and the stepping thread is blocked until then); otherwise the executor
leaves them out of its wait set and :meth:`InputPoller.poll`, called by the stepping thread as
each period is granted (and every ``idle_wait_s`` while no period is), takes every message
waiting and passes it to the same callback, with its DDS reception time as its arrival. The
semantics are those of the executor path: a period applies the newest valid value that
arrived before it started. Both paths hold the group (mutually exclusive, as rclpy's own
group), so that while the clock mode changes no two threads handle one topic at once and the
messages stay in order.

Nothing here knows the node: the callbacks, the subscriptions and the predicate are passed in.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup

__all__ = ["InputGroup", "InputPoller", "arrival_from_info", "take_waiting"]

# a burst larger than the reader history cannot be waiting: a bound against a publisher that
# outpaces the take (the rest waits for the next period)
MAX_TAKES_PER_TOPIC = 1000


class InputGroup(MutuallyExclusiveCallbackGroup):
    """A mutually exclusive callback group that the executor may serve only while
    ``executor_takes()``; :class:`InputPoller` serves it otherwise."""

    def __init__(self, executor_takes: Callable[[], bool]) -> None:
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


def take_waiting(
    sub: Any,
    handle_message: Callable[[bytes, float], None],
    *,
    max_takes: int | None = None,
    deadline_s: float | None = None,
) -> int:
    """Take the messages waiting on one ``raw`` rclpy subscription, oldest first, and call
    ``handle_message(data, arrival_s)`` for each (arrival: the DDS reception, monotonic s);
    returns how many. At most ``max_takes``, and none after the monotonic ``deadline_s``.
    Raises what ``take_message`` raises (a destroyed subscription or context)."""
    n = 0
    while (max_takes is None or n < max_takes) and (
        deadline_s is None or time.monotonic() < deadline_s
    ):
        with sub.handle:  # as rclpy's executor takes a message
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
        if taken is None:
            break
        data, info = taken
        handle_message(data, arrival_from_info(info, time.monotonic(), time.time_ns()))
        n += 1
    return n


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
    ) -> None:
        self._subs = list(subscriptions)
        self._group = group
        self._executor_takes = executor_takes
        self._callback = callback
        self._on_error = on_error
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
                )
            except Exception as exc:  # a destroyed subscription or context
                self.failed = True
                self._on_error(f"{type(exc).__name__}: {exc}")
                return n
            finally:
                self._group.ending_execution(sub)
        return n
