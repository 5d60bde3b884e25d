"""The node's executor: rclpy's MultiThreadedExecutor without its busy loop.

rclpy 7.1.x (Jazzy; the PyPI wheels this package runs on) has a MultiThreadedExecutor that
yields a task again while it waits in the thread pool's queue, not yet started
(ros2/rclpy#1452, fixed upstream by ros2/rclpy#1547, not in these wheels):
``wait_for_ready_callbacks`` sees a task that is neither executing nor done, returns it at once
instead of waiting, and the spinning thread loops, building wait sets and holding the GIL, until
a pool thread gets the GIL to start the task. Under a steady stream of inputs (four topics at
50 Hz in ``drillstring-sim soak``) the spinning thread held about 70 % of the GIL and the model's
stepping thread fell to a real-time factor of 0.05-0.2 (issue 10).

:class:`NodeExecutor` hands each task to the pool once and then waits, with the GIL released,
until a pool thread has started it: a queued task is never submitted twice and the spinning
thread never spins on one. Exceptions raised by callbacks still surface in the spinning thread,
as with the upstream executor.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from rclpy.executors import (
    ConditionReachedException,
    ExternalShutdownException,
    MultiThreadedExecutor,
    ShutdownException,
    TimeoutException,
)
from rclpy.task import Task

__all__ = ["NodeExecutor", "SpinThread"]


class NodeExecutor(MultiThreadedExecutor):
    """A MultiThreadedExecutor whose spinning thread blocks while a task waits for a thread.

    ``handoff_timeout_s`` bounds that wait (every pool thread busy, e.g. a blocking ``~/step``
    call and another long callback): the loop then goes round again, which is the upstream
    behaviour, at most once per ``handoff_timeout_s``.
    """

    def __init__(self, num_threads: int = 2, *, handoff_timeout_s: float = 0.05, **kwargs) -> None:
        super().__init__(num_threads=num_threads, **kwargs)
        self._handoff_timeout_s = float(handoff_timeout_s)
        self._lock = threading.Lock()
        self._in_pool: dict[Task, threading.Event] = {}  # submitted and not yet returned
        self._returned: list[Task] = []

    def _run(self, task: Task, started: threading.Event) -> None:
        started.set()
        try:
            task()
        finally:
            with self._lock:
                self._in_pool.pop(task, None)
                self._returned.append(task)

    def spin_once_until(self, timeout_sec: float | None, condition: Callable[[], bool]) -> None:
        """One round as :meth:`spin_once`, also ended by ``condition()`` becoming true once the
        executor is woken (:meth:`wake`): rclpy's own wake only rebuilds the wait set."""
        self._spin_once_impl(timeout_sec, condition)

    def _spin_once_impl(
        self,
        timeout_sec: float | None = None,
        wait_condition: Callable[[], bool] = lambda: False,
    ) -> None:
        try:
            task, _entity, _node = self.wait_for_ready_callbacks(timeout_sec, None, wait_condition)
        except (
            ExternalShutdownException,
            ShutdownException,
            TimeoutException,
            ConditionReachedException,
        ):
            return
        with self._lock:
            started = self._in_pool.get(task)
            if started is None:
                started = threading.Event()
                self._in_pool[task] = started
                self._executor.submit(self._run, task, started)
        started.wait(self._handoff_timeout_s)
        with self._lock:
            returned, self._returned = self._returned, []
        for done in returned:
            if done.done():
                done.result()  # raise any exception of the callback here, as upstream does


class SpinThread:
    """Spin ``executor`` in a thread of its own until :meth:`stop`, waiting up to ``wait_s``
    per round (the executor is woken at once by any event, and by :meth:`stop`).

    ``sim_node``'s main thread used to spin with a 50 ms timeout so as to notice a signal or the
    end of the run: each round rebuilt rclpy's wait set, about 0.7 ms of GIL-holding Python, 20
    times a second; a stepping thread woken at its deadline meanwhile waited for the GIL (up to
    the switch interval), which at 1 kHz is 2 % of the periods (issue 11). In a thread the
    wait can be long; the main thread waits on an event instead, where signals are handled at
    once. An exception of a callback (re-raised by the executor) ends the spinning: it is kept
    in :attr:`error` and ``on_error`` is called (sim_node: stop the node).
    """

    def __init__(
        self,
        executor: NodeExecutor,
        *,
        wait_s: float = 0.5,
        on_error: Callable[[], None] = lambda: None,
    ) -> None:
        self._executor = executor
        self._wait_s = float(wait_s)
        self._on_error = on_error
        self._stopping = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._spin, name="executor_spin", daemon=True)

    def start(self) -> None:
        """Start spinning."""
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._stopping.is_set() and self._executor.context.ok():
                self._executor.spin_once_until(self._wait_s, self._stopping.is_set)
        except BaseException as exc:  # a callback's exception, re-raised by the executor
            self.error = exc
            self._on_error()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop spinning (the round under way is woken) and wait for the thread."""
        self._stopping.set()
        if self._thread.is_alive():
            self._executor.wake()
            self._thread.join(timeout=timeout_s)
