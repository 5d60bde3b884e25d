"""Active heave compensation on top of the passive gas-spring compensator (eq A25).

The passive compensator pushes the string up with ``F = F_0 + k_T s + B |s'|^alpha sgn(s') +
F_active`` (``model/compensator.py``), ``s`` the z-down stroke (extension). With a platform heave
``h`` (up positive) and an earth-frame top displacement ``x`` (down positive) the stroke is
``s = x + h``, so ``x = s - h`` is known from the stroke sensor and the motion reference unit
(MRU). When the platform heaves under a still top, the spring and the damper change the force on
the string by ``k_T h + B |h'|^alpha sgn(h')``, which the string passes to the bit as a WOB
oscillation. The active force is

    F_active = -g_ff (k_T h + B |h'|^alpha sgn(h'))        feed-forward from the MRU
               + PI(x)                                     hold the top still in the earth frame
               + F_guard                                   stroke protection

- the feed-forward cancels the heave-induced part of the passive force (``g_ff`` = 1 cancels it
  all, with the compensator's nameplate data);
- the PI on the earth-frame top position ``x = s - h`` stiffens the top against what the
  feed-forward misses (model error, string dynamics); slow integral, back-calculation
  anti-windup, frozen while the guard acts;
- ``F_guard`` is a stiff spring that engages within ``stroke_margin_m`` of the stroke limits and
  pushes the stroke back (an upward force shortens it): the stroke limits win over the WOB
  when the heave is larger than the stroke allows;
- the command is limited in magnitude and rate (a cylinder's force rating and its valve
  bandwidth: the plant's own limits from config ``inputs`` unless lower ones are given, never
  higher, tuning.within_limit), and the total hook load (passive + active, what the hook-load
  cell reads) is kept below ``hook_load_max_n``: a **hook-load limiter** (overload
  protection), not a feedback loop. The hook load is not fed back otherwise: with a force
  actuator it is an algebraic function of the command itself.

The feed-forward uses the nameplate's damper law ``B |h'|^alpha sgn(h')`` as the data sheet
gives it; the model's regularisation of the sign near zero speed (a numerical device of the
plant, ``compensator.velocity_regularisation_m_s``) is not something a rig knows and is not
copied. What the controller believes of the compensator is its nameplate in ``/sim/config``; a
scenario may hand it a perturbed one (docs/controllers.md, "Robustness").

Measurements: ``heave_m`` (up positive), ``heave_velocity_m_s`` (MRU), ``hook_load_n``,
``stroke_m`` (z-down extension, as ``compensator/stroke`` publishes it). Command:
``compensator_force_cmd_n`` (up positive, ``compensator/force_cmd``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .base import SampledController
from .discrete import PI, RateLimiter, clamp
from .tuning import (
    ActuatorLimits,
    CompensatorProperties,
    actuator_limits,
    compensator_properties,
    within_limit,
)

__all__ = ["ActiveHeaveCompensation", "AhcGains"]


@dataclass(frozen=True)
class AhcGains:
    """Gains and limits of :class:`ActiveHeaveCompensation` (SI units)."""

    gas_stiffness_n_m: float  # k_T of the passive spring (feed-forward)
    damping_coefficient: float  # B (feed-forward of the damper)
    damping_exponent: float  # alpha
    feedforward_gain: float  # g_ff, 1 = cancel the heave-induced passive force
    position_kp_n_m: float  # PI on the earth-frame top position x = s - h
    position_ki_n_m_s: float
    force_max_n: float
    force_rate_max_n_s: float
    stroke_limits_m: tuple[float, float] | None
    stroke_margin_m: float
    guard_stiffness_n_m: float
    hook_load_max_n: float | None  # the hook-load limiter (None: none)

    def __post_init__(self) -> None:
        for name in ("gas_stiffness_n_m", "force_max_n", "force_rate_max_n_s"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in (
            "feedforward_gain",
            "position_kp_n_m",
            "position_ki_n_m_s",
            "stroke_margin_m",
            "guard_stiffness_n_m",
        ):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if self.stroke_limits_m is not None:
            low, high = self.stroke_limits_m
            if not low + 2.0 * self.stroke_margin_m < high:
                raise ValueError(
                    f"stroke_limits_m {self.stroke_limits_m!r} leave no room inside the "
                    f"margin {self.stroke_margin_m!r} m"
                )

    @classmethod
    def tuned(
        cls,
        comp: CompensatorProperties,
        heave_period_s: float,
        limits: ActuatorLimits | None = None,
        *,
        feedforward_gain: float = 1.0,
        position_stiffness_factor: float = 1.0,
        integral_periods: float = 5.0,
        force_max_n: float | None = None,
        force_rate_max_n_s: float | None = None,
        stroke_margin_m: float = 0.25,
        guard_factor: float = 3.0,
        hook_load_max_n: float | None = None,
    ) -> AhcGains:
        """Gains from the compensator's nameplate and the sea state's heave period.

        The position stiffness is ``position_stiffness_factor`` times the gas spring, its
        integral time ``integral_periods`` heave periods (well below the heave band, so it only
        removes offsets); the guard spring is ``guard_factor`` times the gas spring. The force
        and force-rate limits are the plant's (``limits``; None or 0: theirs) unless lower
        ones are given; without ``limits`` the given ones are used as they are (500 kN and
        500 kN/s when None).
        """
        if not heave_period_s > 0.0:
            raise ValueError(f"heave_period_s must be > 0, got {heave_period_s!r}")
        if limits is not None:
            force_max_n = within_limit("force_max_n", force_max_n, limits, "force_max_n")
            force_rate_max_n_s = within_limit(
                "force_rate_max_n_s", force_rate_max_n_s, limits, "force_rate_max_n_s"
            )
        else:
            force_max_n = force_max_n or 5.0e5
            force_rate_max_n_s = force_rate_max_n_s or 5.0e5
        kp = position_stiffness_factor * comp.gas_stiffness_n_m
        return cls(
            gas_stiffness_n_m=comp.gas_stiffness_n_m,
            damping_coefficient=comp.damping_coefficient,
            damping_exponent=comp.damping_exponent,
            feedforward_gain=feedforward_gain,
            position_kp_n_m=kp,
            position_ki_n_m_s=kp / (integral_periods * heave_period_s),
            force_max_n=force_max_n,
            force_rate_max_n_s=force_rate_max_n_s,
            stroke_limits_m=comp.stroke_limits_m,
            stroke_margin_m=stroke_margin_m,
            guard_stiffness_n_m=guard_factor * comp.gas_stiffness_n_m,
            hook_load_max_n=hook_load_max_n,
        )


class ActiveHeaveCompensation(SampledController):
    """Feed-forward from the MRU, earth-frame position PI, stroke guard, hook-load limiter
    (module docstring)."""

    MEASUREMENTS = ("heave_m", "heave_velocity_m_s", "hook_load_n", "stroke_m")
    COMMANDS = ("compensator_force_cmd_n",)

    def __init__(self, gains: AhcGains) -> None:
        super().__init__()
        self.gains = gains
        self._rate = RateLimiter(gains.force_rate_max_n_s)
        self._pi = PI(
            kp=gains.position_kp_n_m,
            ki=gains.position_ki_n_m_s,
            out_min=-gains.force_max_n,
            out_max=gains.force_max_n,
        )
        self.guard_active = False
        self.limited = False

    @classmethod
    def from_config(cls, config: dict, **tuning: float) -> ActiveHeaveCompensation:
        """Tuned from a resolved configuration mapping (``sim/config``): the compensator's
        nameplate, ``platform.heave.period_s`` and the plant's force limits (``inputs``).
        ``tuning``: see :meth:`AhcGains.tuned`."""
        try:
            period = float(config["platform"]["heave"]["period_s"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"configuration has no platform.heave.period_s ({exc})") from exc
        return cls(
            AhcGains.tuned(
                compensator_properties(config), period, actuator_limits(config), **tuning
            )
        )

    def _reset_law(self) -> None:
        self._rate.reset()
        self._pi.reset()
        self.guard_active = False
        self.limited = False

    def _initial_command(self) -> dict[str, float]:
        return {"compensator_force_cmd_n": 0.0}

    def _passive_heave_force_n(self, heave_m: float, heave_velocity_m_s: float) -> float:
        """What the passive spring and damper add when the platform heaves under a still top."""
        g = self.gains
        damper = math.copysign(
            g.damping_coefficient * abs(heave_velocity_m_s) ** g.damping_exponent,
            heave_velocity_m_s,
        )
        return g.gas_stiffness_n_m * heave_m + damper

    def _guard_force_n(self, stroke_m: float) -> float:
        g = self.gains
        if g.stroke_limits_m is None:
            return 0.0
        low, high = g.stroke_limits_m
        if stroke_m > high - g.stroke_margin_m:  # too long: pull up (positive force)
            return g.guard_stiffness_n_m * (stroke_m - (high - g.stroke_margin_m))
        if stroke_m < low + g.stroke_margin_m:  # too short: ease off (negative force)
            return g.guard_stiffness_n_m * (stroke_m - (low + g.stroke_margin_m))
        return 0.0

    def _law(self, dt_s: float | None, m: dict[str, float]) -> dict[str, float]:
        g = self.gains
        if dt_s is None:
            self._pi.reset()
            dt_s = 0.0
        feedforward = -g.feedforward_gain * self._passive_heave_force_n(
            m["heave_m"], m["heave_velocity_m_s"]
        )
        guard = self._guard_force_n(m["stroke_m"])
        self.guard_active = guard != 0.0
        position_m = m["stroke_m"] - m["heave_m"]
        held = self._pi.integral
        unsat = self._pi.update(position_m, dt_s, feedforward + guard)
        if self.guard_active:  # conditional integration: never fight the guard
            self._pi.integral = held
        force = unsat
        if g.hook_load_max_n is not None:
            # the hook-load limiter: the cell reads passive + current active force; keep the
            # total below the limit with the next command
            passive = m["hook_load_n"] - (self._rate.value or 0.0)
            force = min(force, g.hook_load_max_n - passive)
        force = clamp(force, -g.force_max_n, g.force_max_n)
        if dt_s > 0.0:
            force = self._rate.update(force, dt_s)
        else:
            self._rate.reset(force)
        self.limited = force != unsat
        return {"compensator_force_cmd_n": float(force)}
