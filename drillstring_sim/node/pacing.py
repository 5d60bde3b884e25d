"""Wall-clock pacing of the stepping loop, and what it measures.

The loop wakes at absolute deadlines ``t0 + k * period`` (never ``now + period``), so rounding
and scheduling delays do not accumulate into drift. When a step takes longer than a period the
loop does not skip simulated time: it runs the next steps back to back until it has caught up,
and the lag behind the wall clock is measured and reported, so that the node never falls behind
silently. Nothing here knows about ROS.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass


def set_thread_priority(priority: int) -> str | None:
    """Put the calling thread under SCHED_FIFO at ``priority`` (1-99; 0 leaves it alone).

    Returns None when done (or nothing asked), else why not (one line): the policy needs
    CAP_SYS_NICE or an rtprio limit (``ulimit -r``), and Linux. A thread at real-time priority
    is woken at its deadline ahead of every normal thread, so that the others' time slices no
    longer delay it; the kernel's real-time throttling (``sched_rt_runtime_us``, 95 % by
    default) still leaves the rest of a core to the others when it runs back to back.
    """
    if priority <= 0:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        return (
            f"thread_priority {priority}: SCHED_FIFO refused ({reason}); needs CAP_SYS_NICE or "
            "an rtprio limit (ulimit -r), stepping under the normal scheduler"
        )
    return None


@dataclass
class PacingStats:
    """Measurements over one reporting window (between two :meth:`Pacer.take_stats` calls)."""

    steps: int
    window_wall_s: float
    real_time_factor: float  # simulated seconds per wall second over the window
    lag_s: float  # how late the latest step started after its deadline (>= 0)
    lag_max_s: float
    overruns: int  # steps in the window that took longer than one period
    overruns_total: int
    step_time_mean_s: float  # stepping + publishing time per output period
    step_time_max_s: float
    load: float  # step_time_mean_s / wall period: fraction of the period spent working


class Pacer:
    """Absolute-deadline pacing for a loop with a fixed wall period.

    ``real_time=False`` never sleeps (as fast as possible); the statistics are kept all the same.
    ``sleep`` may return early when ``stop_event`` is set, so stopping never waits a period.
    """

    def __init__(
        self,
        wall_period_s: float,
        sim_period_s: float,
        real_time: bool = True,
        clock: Callable[[], float] = time.monotonic,
        stop_event: threading.Event | None = None,
    ) -> None:
        if not wall_period_s > 0.0 or not sim_period_s > 0.0:
            raise ValueError("pacing periods must be positive")
        self.wall_period_s = wall_period_s
        self.sim_period_s = sim_period_s
        self.real_time = real_time
        self._clock = clock
        self._stop = stop_event if stop_event is not None else threading.Event()
        self._t0 = 0.0
        self._k = 0
        self._overruns_total = 0
        self._reset_window(self._clock())

    def _reset_window(self, now: float) -> None:
        self._win_start = now
        self._win_steps = 0
        self._win_busy = 0.0
        self._win_busy_max = 0.0
        self._win_overruns = 0
        self._win_lag_max = 0.0
        self._lag = 0.0

    def start(self) -> None:
        """Set the time origin: step k is due at ``t0 + k * wall_period_s``."""
        self._t0 = self._clock()
        self._k = 0
        self._reset_window(self._t0)

    @property
    def step_index(self) -> int:
        """Number of steps begun so far."""
        return self._k

    def deadline(self, k: int) -> float:
        """Wall (monotonic) time at which step k is due."""
        return self._t0 + k * self.wall_period_s

    def wait_next(self) -> float:
        """Sleep until the next step is due; return when it began (monotonic s).

        In fast mode this returns at once. The lag (start minus deadline) is recorded.
        """
        self._k += 1
        due = self.deadline(self._k)
        now = self._clock()
        if self.real_time and now < due:
            self._stop.wait(due - now)
            now = self._clock()
        self._lag = max(0.0, now - due) if self.real_time else 0.0
        self._win_lag_max = max(self._win_lag_max, self._lag)
        return now

    def step_done(self, began: float) -> float:
        """Record the end of the step begun at ``began``; return its duration (s)."""
        busy = self._clock() - began
        self._win_steps += 1
        self._win_busy += busy
        self._win_busy_max = max(self._win_busy_max, busy)
        if busy > self.wall_period_s:
            self._win_overruns += 1
            self._overruns_total += 1
        return busy

    @property
    def lag_s(self) -> float:
        """How late the latest step began after its deadline (s)."""
        return self._lag

    def behind_periods(self) -> float:
        """Lag expressed in wall periods."""
        return self._lag / self.wall_period_s

    def take_stats(self) -> PacingStats:
        """Statistics since the previous call, and start a new window."""
        now = self._clock()
        wall = max(now - self._win_start, 1e-12)
        n = self._win_steps
        mean = self._win_busy / n if n else 0.0
        stats = PacingStats(
            steps=n,
            window_wall_s=wall,
            real_time_factor=n * self.sim_period_s / wall if n else 0.0,
            lag_s=self._lag,
            lag_max_s=self._win_lag_max,
            overruns=self._win_overruns,
            overruns_total=self._overruns_total,
            step_time_mean_s=mean,
            step_time_max_s=self._win_busy_max,
            load=mean / self.wall_period_s if math.isfinite(mean) else math.inf,
        )
        lag = self._lag
        self._reset_window(now)
        self._lag = lag
        return stats


class LatencyTracker:
    """Input-to-output latency: arrival of the newest applied input to the publish using it."""

    def __init__(self, capacity: int = 4096) -> None:
        self._samples: list[float] = []
        self._capacity = capacity

    def add(self, latency_s: float) -> None:
        """Record one latency sample (s)."""
        if len(self._samples) < self._capacity:
            self._samples.append(latency_s)

    def take(self) -> tuple[int, float, float, float]:
        """(count, median, p99, max) in seconds since the last call; zeros when empty."""
        samples = sorted(self._samples)
        self._samples = []
        if not samples:
            return 0, 0.0, 0.0, 0.0
        n = len(samples)
        median = samples[n // 2] if n % 2 else 0.5 * (samples[n // 2 - 1] + samples[n // 2])
        p99 = samples[min(n - 1, math.ceil(0.99 * n) - 1)]
        return n, median, p99, samples[-1]


class PeriodStages:
    """Where the periods' time goes, per stage, between two /diagnostics reports (medians and
    p99 in the pacing status; ``drillstring-sim bench --lockstep`` prints them):

    - ``input_transport``: an input message's DDS transport (its publication to its reception,
      both on this machine's system clock);
    - ``input_wait``: the newest applied input's reception to the start of the period that
      applies it (in synchronous lockstep: the node's wake-up on a controller's command);
    - ``advance``: the model's period (``Simulator.advance``);
    - ``loop_outputs``: from the outputs' start to the loop's outputs published (synchronous
      lockstep: joint_states and platform/motion, published first);
    - ``outputs``: every output of the period published (and recorded), /clock included;
    - ``refresh``: the Newton-matrix refresh done ahead in the period's spare time.
    """

    NAMES = ("input_transport", "input_wait", "advance", "loop_outputs", "outputs", "refresh")

    def __init__(self) -> None:
        self._trackers = {name: LatencyTracker() for name in self.NAMES}

    def add(self, name: str, seconds: float | None) -> None:
        """One sample of stage ``name`` (s); None is ignored."""
        if seconds is not None:
            self._trackers[name].add(seconds)

    def take(self) -> dict[str, tuple[int, float, float, float]]:
        """Per stage (count, median, p99, max) in seconds since the last call."""
        return {name: tracker.take() for name, tracker in self._trackers.items()}
