"""Discrete-time building blocks of the control laws: filters, a rate limiter and a PI.

Everything here is sampled-data: each ``update`` takes the sample interval ``dt_s`` that has
passed since the previous sample, so the same law runs at any control rate and in lockstep,
where the interval is exactly the output period. First-order filters use the exact
zero-order-hold discretisation (``alpha = 1 - exp(-dt/tau)``), stable for every ``dt``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["PI", "LowPass", "RateLimiter", "clamp"]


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
