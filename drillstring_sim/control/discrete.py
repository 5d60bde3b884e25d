"""Discrete-time building blocks of the control laws: filters, a rate limiter and a PI.

Everything here is sampled-data: each ``update`` takes the sample interval ``dt_s`` that has
passed since the previous sample, so the same law runs at any control rate and in lockstep,
where the interval is exactly the output period. First-order filters use the exact
zero-order-hold discretisation (``alpha = 1 - exp(-dt/tau)``), stable for every ``dt``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

__all__ = ["PI", "LowPass", "MovingAverage", "RateLimiter", "clamp"]


def clamp(value: float, low: float, high: float) -> float:
    """``value`` limited to ``[low, high]`` (``low <= high``)."""
    return low if value < low else high if value > high else value


def _check_positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


class LowPass:
    """First-order low-pass ``tau x' + x = u``, exact for an input held over the sample."""

    def __init__(self, tau_s: float) -> None:
        self.tau_s = _check_positive("tau_s", tau_s)
        self.value: float | None = None

    def reset(self, value: float | None = None) -> None:
        """Forget the state; the next sample initialises it (or start from ``value``)."""
        self.value = value

    def update(self, u: float, dt_s: float) -> float:
        """Advance by ``dt_s`` with input ``u``; return the filtered value."""
        if self.value is None:
            self.value = float(u)
        else:
            alpha = 1.0 - math.exp(-dt_s / self.tau_s)
            self.value += alpha * (u - self.value)
        return self.value


class MovingAverage:
    """Time-weighted moving average over the last ``window_s`` (a boxcar over time).

    Each sample holds its value over the interval that led to it (zero-order hold), so the
    average is exact for any sample interval; until a whole window has passed it averages what
    it has. Over exactly one period of a periodic signal it removes the periodic part entirely
    (zeros at ``1 / window_s`` and its multiples): the heave-averaged WOB of a floater.
    """

    _REFRESH = 4096  # samples between exact re-summations (bounds the running sum's round-off)

    def __init__(self, window_s: float) -> None:
        self.window_s = _check_positive("window_s", window_s)
        self.reset()

    def reset(self, value: float | None = None) -> None:
        """Forget the history (or start from ``value``, as if held for a whole window)."""
        self._items: deque[tuple[float, float]] = deque()
        self._weight = 0.0
        self._sum = 0.0
        self._count = 0
        self.value: float | None = None
        if value is not None:
            self._push(self.window_s, float(value))
            self.value = float(value)

    @property
    def filled(self) -> bool:
        """True once the history spans a whole window."""
        return self._weight >= self.window_s * (1.0 - 1e-9)

    def _push(self, dt_s: float, value: float) -> None:
        self._items.append((dt_s, value))
        self._weight += dt_s
        self._sum += dt_s * value

    def update(self, u: float, dt_s: float) -> float:
        """Add ``u`` held over ``dt_s``; return the average over the last window."""
        u = float(u)
        if self.value is None or dt_s <= 0.0:
            if self.value is None:
                self._push(0.0, u)
                self.value = u
            return self.value
        self._push(float(dt_s), u)
        # drop whole samples that lie outside the window, trim the oldest one partly
        while self._items and self._weight - self._items[0][0] >= self.window_s:
            old_dt, old_u = self._items.popleft()
            self._weight -= old_dt
            self._sum -= old_dt * old_u
        excess = self._weight - self.window_s
        total, weight = self._sum, self._weight
        if excess > 0.0 and self._items:
            total -= excess * self._items[0][1]
            weight -= excess
        self._count += 1
        if self._count % self._REFRESH == 0:
            self._weight = math.fsum(d for d, _ in self._items)
            self._sum = math.fsum(d * v for d, v in self._items)
        self.value = total / weight if weight > 0.0 else u
        return self.value


class RateLimiter:
    """Output follows the target with ``|dy/dt| <= max_rate`` (per second)."""

    def __init__(self, max_rate_per_s: float) -> None:
        self.max_rate_per_s = _check_positive("max_rate_per_s", max_rate_per_s)
        self.value: float | None = None
        self.limited = False

    def reset(self, value: float | None = None) -> None:
        """Forget the state; the next target is taken as it is (or start from ``value``)."""
        self.value = value
        self.limited = False

    def update(self, target: float, dt_s: float) -> float:
        """Move toward ``target`` by at most ``max_rate * dt_s``; return the new output."""
        if self.value is None:
            self.value = float(target)
            self.limited = False
            return self.value
        step = self.max_rate_per_s * dt_s
        delta = target - self.value
        self.limited = abs(delta) > step
        self.value += clamp(delta, -step, step)
        return self.value


@dataclass
class PI:
    """PI with output limits and back-calculation anti-windup.

    ``u = sat(kp e + I)``, ``I += dt (ki e + (u - u_unsat) / t_track)``: while the output is
    saturated the integral is pulled back toward the limit with the tracking time ``t_track_s``
    (Astrom & Hagglund's back-calculation), so it never winds up and the output leaves the
    limit as soon as the error changes sign. ``t_track_s = None`` takes the integral time
    ``Ti = kp / ki`` (1 s when either gain is zero).
    """

    kp: float
    ki: float
    out_min: float
    out_max: float
    t_track_s: float | None = None
    integral: float = 0.0
    saturated: bool = False

    def __post_init__(self) -> None:
        for name in ("kp", "ki"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not self.out_min < self.out_max:
            raise ValueError(f"out_min {self.out_min!r} must be < out_max {self.out_max!r}")
        if self.t_track_s is None:
            self.t_track_s = self.kp / self.ki if self.ki > 0 and self.kp > 0 else 1.0
        _check_positive("t_track_s", self.t_track_s)

    def reset(self, integral: float = 0.0) -> None:
        """Zero (or set) the integral state."""
        self.integral = float(integral)
        self.saturated = False

    def update(self, error: float, dt_s: float, feedforward: float = 0.0) -> float:
        """One sample: the saturated output ``sat(feedforward + kp e + I)``."""
        unsat = feedforward + self.kp * error + self.integral
        out = clamp(unsat, self.out_min, self.out_max)
        self.saturated = out != unsat
        self.integral += dt_s * (self.ki * error + (out - unsat) / self.t_track_s)
        return out
