"""When the stepping loop may advance the model: the clock modes of ``sim_node``.

Nothing here knows about ROS or the model. :class:`SteppingClock` is asked by the stepping loop
(:meth:`SteppingClock.next_period`) whether one output period may be simulated now, and answers
with a :class:`Grant` or ``None`` (nothing to do yet; the loop does its housekeeping and asks
again). Every wait is bounded by ``max_wait_s``, so the loop stays responsive (diagnostics,
commands, stop) in every mode.

Modes (``clock_mode``):

- ``real_time``: one period per wall period (``output_period / time_scale``) on absolute
  deadlines (:class:`~drillstring_sim.node.pacing.Pacer`); the outputs of a period are held and
  published at the next deadline (``Grant.hold_output``), so none is seen before its time.
- ``fast``: back to back, as fast as the model runs.
- ``lockstep``: only when told. A step request (the ``~/step`` service) adds
  ``lockstep_periods`` periods. With ``lockstep_wait_for`` (input topic names) the clock is
  synchronous: before each block of ``lockstep_periods`` periods it waits until every listed
  topic has delivered a new valid message (:meth:`notify_input`). The wait is bounded by
  ``lockstep_timeout_s``: at the timeout the block is stepped with the inputs held, the timeout
  is counted (:attr:`ClockStatus.timeouts`) and the missing topics are named - the node never
  hangs on a controller that died.

The stepping loop may sleep elsewhere than in :meth:`next_period` (synchronous lockstep: in
rcl's wait on the input subscriptions, node/input_poll.py): it then asks :meth:`try_period`
after each wake-up, sleeps at most :meth:`wait_time`, and the clock calls its waker
(:meth:`set_waker`) whenever another thread gives the loop something to do.

``paused`` stops the grants of every mode except explicit step requests (a paused node can be
stepped, in any mode). Changing the mode, the time scale or resuming re-anchors the real-time
deadlines, so the node never races to "catch up" the time it was paused.
"""

from __future__ import annotations

import enum
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from drillstring_sim.node.pacing import Pacer, PacingStats


class ClockMode(enum.StrEnum):
    """The ``clock_mode`` parameter."""

    REAL_TIME = "real_time"
    LOCKSTEP = "lockstep"
    FAST = "fast"


CLOCK_MODES: tuple[str, ...] = tuple(m.value for m in ClockMode)


@dataclass(frozen=True)
class Grant:
    """Permission to simulate one output period."""

    began: float  # monotonic time at which the period began
    hold_output: bool  # real time: publish this period's outputs at the next deadline
    requested: bool  # granted by a step request (not by the pacing or the inputs)
    timed_out: tuple[str, ...] = ()  # synchronous lockstep: listed topics that did not deliver


@dataclass(frozen=True)
class ClockStatus:
    """What /diagnostics and the status line show about the clock."""

    mode: str
    paused: bool
    periods: int  # periods granted since start
    pending_steps: int  # requested periods not yet granted
    wait_for: tuple[str, ...]
    waiting_on: tuple[str, ...]  # synchronous lockstep: listed topics not yet delivered
    waiting_s: float  # how long the current synchronous wait has lasted (0 when none)
    timeouts: int  # synchronous waits that ended at lockstep_timeout_s
    last_timeout_missing: tuple[str, ...]


class SteppingClock:
    """Decides, for the stepping loop, when the next output period is simulated.

    Thread-safe: the stepping loop calls :meth:`next_period` and :meth:`period_done`; the ROS
    callbacks call :meth:`request_steps`, :meth:`wait_done`, :meth:`notify_input`,
    :meth:`set_paused`, :meth:`configure` and :meth:`wake` from other threads.
    """

    def __init__(
        self,
        mode: str | ClockMode,
        sim_period_s: float,
        *,
        time_scale: float = 1.0,
        lockstep_periods: int = 1,
        wait_for: Iterable[str] = (),
        timeout_s: float = 5.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._clock = clock
        self._cond = threading.Condition()
        self._sim_period_s = sim_period_s
        self._mode = ClockMode(mode)
        self._time_scale = time_scale
        self.pacer = Pacer(
            sim_period_s / time_scale,
            sim_period_s,
            real_time=self._mode is ClockMode.REAL_TIME,
            clock=clock,
        )
        self._lockstep_periods = int(lockstep_periods)
        self._wait_for = tuple(wait_for)
        self._timeout_s = float(timeout_s)
        self._paused = False
        self._closed = False
        self._requested = 0  # periods requested by step calls, not yet granted
        self._sync_budget = 0  # periods left of the current synchronous block
        self._fresh: set[str] = set()  # listed topics that delivered since the last block
        self._wait_started: float | None = None
        self._timeouts = 0
        self._last_missing: tuple[str, ...] = ()
        self._granted = 0
        self._done = 0
        self._anchor = True  # (re)start the real-time deadlines at the next grant
        self._waker: Callable[[], None] | None = None

    def set_waker(self, waker: Callable[[], None] | None) -> None:
        """``waker()`` is called (from the calling thread) whenever a request, a pause, a new
        setting, :meth:`wake` or :meth:`close` may let the loop go on: it wakes a loop that
        sleeps outside :meth:`next_period`."""
        self._waker = waker

    def _notify(self) -> None:
        """Wake every waiter (call with the lock held)."""
        self._cond.notify_all()
        if self._waker is not None:
            self._waker()

    # -- configuration (live) -------------------------------------------------------------------

    @property
    def mode(self) -> ClockMode:
        """The current clock mode."""
        return self._mode

    def waits_for_inputs(self) -> bool:
        """Synchronous lockstep: periods are granted when inputs arrive (``wait_for``)."""
        return self._mode is ClockMode.LOCKSTEP and bool(self._wait_for)

    @property
    def paused(self) -> bool:
        """Whether the clock grants only explicit step requests."""
        return self._paused

    def configure(
        self,
        *,
        mode: str | ClockMode | None = None,
        time_scale: float | None = None,
        lockstep_periods: int | None = None,
        wait_for: Iterable[str] | None = None,
        timeout_s: float | None = None,
    ) -> None:
        """Change settings while running (None: unchanged); validated by the caller."""
        with self._cond:
            if mode is not None and ClockMode(mode) is not self._mode:
                self._mode = ClockMode(mode)
                self.pacer.real_time = self._mode is ClockMode.REAL_TIME
                self._anchor = True
                self._reset_sync()
            if time_scale is not None and time_scale != self._time_scale:
                self._time_scale = time_scale
                self.pacer.wall_period_s = self._sim_period_s / time_scale
                self._anchor = True
            if lockstep_periods is not None:
                self._lockstep_periods = int(lockstep_periods)
            if wait_for is not None and tuple(wait_for) != self._wait_for:
                self._wait_for = tuple(wait_for)
                self._reset_sync()
            if timeout_s is not None:
                self._timeout_s = float(timeout_s)
            self._notify()

    def set_paused(self, paused: bool) -> None:
        """Pause (only step requests are granted) or resume."""
        with self._cond:
            if paused != self._paused:
                self._paused = paused
                self._anchor = True
                self._reset_sync()
            self._notify()

    def close(self) -> None:
        """Stop: every wait returns at once and no further period is granted."""
        with self._cond:
            self._closed = True
            self._notify()

    def wake(self) -> None:
        """Make a waiting :meth:`next_period` return (the loop has something else to do)."""
        with self._cond:
            self._notify()

    def _reset_sync(self) -> None:
        self._sync_budget = 0
        self._fresh.clear()
        self._wait_started = None

    # -- requests from the ROS side -------------------------------------------------------------

    def step_allowed(self) -> str | None:
        """Why a step request would be refused now (None: it is accepted)."""
        if self._closed:
            return "the node is shutting down"
        if self._mode is not ClockMode.LOCKSTEP and not self._paused:
            return (
                "stepping needs clock_mode lockstep or a paused node "
                f"(clock_mode is {self._mode.value})"
            )
        return None

    def request_steps(self, periods: int | None = None) -> int:
        """Ask for ``periods`` (default ``lockstep_periods``) more periods; returns the period
        count at which they are all done (for :meth:`wait_done`). Raises ValueError with the
        reason when stepping is not allowed now."""
        with self._cond:
            why = self.step_allowed()
            if why:
                raise ValueError(why)
            n = self._lockstep_periods if periods is None else int(periods)
            if n < 1:
                raise ValueError(f"periods must be >= 1, got {n}")
            self._requested += n
            target = self._granted + self._requested
            self._notify()
            return target

    def wait_done(self, target: int, timeout_s: float) -> bool:
        """Wait until ``target`` periods are done (True) or the timeout / close (False)."""
        deadline = self._clock() + timeout_s
        with self._cond:
            while self._done < target and not self._closed:
                remaining = deadline - self._clock()
                if remaining <= 0:
                    return False
                self._cond.wait(min(remaining, 0.1))
            return self._done >= target

    def notify_input(self, topic: str) -> None:
        """A valid message arrived on ``topic`` (after the input store took it)."""
        with self._cond:
            if topic in self._wait_for:
                self._fresh.add(topic)
                self._cond.notify_all()

    # -- the stepping loop ----------------------------------------------------------------------

    def next_period(self, max_wait_s: float = 0.1) -> Grant | None:
        """Block up to ``max_wait_s``; a Grant when one period may be simulated now, else None."""
        with self._cond:
            if self._closed:
                return None
            grant = self._try_grant()
            if grant is not None:
                return grant
            self._cond.wait(self._wait_time(max_wait_s))
            if self._closed:
                return None
            return self._try_grant()

    def try_period(self) -> Grant | None:
        """A Grant when one period may be simulated now, else None (never blocks)."""
        with self._cond:
            if self._closed:
                return None
            return self._try_grant()

    def wait_time(self, max_wait_s: float = 0.1) -> float:
        """How long the loop may sleep (at most ``max_wait_s``) before a grant can come due on
        its own (a real-time deadline, a synchronous wait's timeout)."""
        with self._cond:
            return 0.0 if self._closed else self._wait_time(max_wait_s)

    def period_done(self, grant: Grant) -> None:
        """The granted period is simulated and its outputs are published (or held)."""
        with self._cond:
            self.pacer.step_done(grant.began)
            self._done += 1
            if self._mode is ClockMode.LOCKSTEP and self._wait_for and self._sync_budget == 0:
                self._wait_started = self._clock()
            self._cond.notify_all()

    def _wait_time(self, max_wait_s: float) -> float:
        """How long next_period may sleep before something can change on its own."""
        now = self._clock()
        wait = max_wait_s
        if self._paused:
            return wait
        if self._mode is ClockMode.REAL_TIME and not self._anchor:
            due = self.pacer.deadline(self.pacer.step_index + 1)
            wait = min(wait, max(0.0, due - now))
        elif self._mode is ClockMode.LOCKSTEP and self._wait_for:
            started = self._wait_started if self._wait_started is not None else now
            wait = min(wait, max(0.0, started + self._timeout_s - now))
        return wait

    def _try_grant(self) -> Grant | None:
        now = self._clock()
        if self._requested > 0:
            self._requested -= 1
            return self._grant(now, hold=False, requested=True)
        if self._paused:
            return None
        if self._mode is ClockMode.FAST:
            return self._grant(now, hold=False, requested=False)
        if self._mode is ClockMode.REAL_TIME:
            if self._anchor:
                self.pacer.start()
                self._anchor = False
            due = self.pacer.deadline(self.pacer.step_index + 1)
            if now < due:
                return None
            return self._grant(self.pacer.wait_next(), hold=True, requested=False, paced=True)
        # lockstep
        if not self._wait_for:
            return None
        if self._sync_budget == 0:
            if self._wait_started is None:
                self._wait_started = now
            missing = tuple(t for t in self._wait_for if t not in self._fresh)
            timed_out: tuple[str, ...] = ()
            if missing:
                if now - self._wait_started < self._timeout_s:
                    return None
                self._timeouts += 1
                self._last_missing = missing
                timed_out = missing
            self._fresh.clear()
            self._wait_started = None
            self._sync_budget = self._lockstep_periods
            self._sync_budget -= 1
            return self._grant(now, hold=False, requested=False, timed_out=timed_out)
        self._sync_budget -= 1
        return self._grant(now, hold=False, requested=False)

    def _grant(
        self,
        began: float,
        *,
        hold: bool,
        requested: bool,
        paced: bool = False,
        timed_out: tuple[str, ...] = (),
    ) -> Grant:
        if not paced:
            if self.pacer.real_time:
                # a step request in paused real time: no deadline; re-anchor afterwards
                self._anchor = True
            else:
                self.pacer.wait_next()  # counts the step; returns at once when not paced
        self._granted += 1
        return Grant(began=began, hold_output=hold, requested=requested, timed_out=timed_out)

    # -- reporting ------------------------------------------------------------------------------

    def take_stats(self) -> PacingStats:
        """Pacing statistics since the last call (see :class:`Pacer`)."""
        with self._cond:
            return self.pacer.take_stats()

    def status(self) -> ClockStatus:
        """A consistent snapshot of the clock's state."""
        with self._cond:
            waiting_on: tuple[str, ...] = ()
            waiting_s = 0.0
            if (
                self._mode is ClockMode.LOCKSTEP
                and self._wait_for
                and self._sync_budget == 0
                and not self._paused
            ):
                waiting_on = tuple(t for t in self._wait_for if t not in self._fresh)
                if self._wait_started is not None:
                    waiting_s = self._clock() - self._wait_started
            return ClockStatus(
                mode=self._mode.value,
                paused=self._paused,
                periods=self._granted,
                pending_steps=self._requested,
                wait_for=self._wait_for,
                waiting_on=waiting_on,
                waiting_s=waiting_s,
                timeouts=self._timeouts,
                last_timeout_missing=self._last_missing,
            )
