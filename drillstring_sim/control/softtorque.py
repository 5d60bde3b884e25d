"""Stick-slip mitigation at the top drive: torsional impedance control (SoftSpeed / ZTorque).

A stiff speed-controlled top drive reflects the torsional waves that come up the string from the
bit (reflection coefficient -1), so the energy the velocity-weakening bit friction feeds into the
first torsional mode stays in the string and grows into stick-slip. Kyllingstad & Nessjoen
(2009, SoftTorque/SoftSpeed) and Dwars (2015, ZTorque) make the top drive a damper matched to the
string: its speed yields to the dynamic part of the surface torque,

    omega_cmd = omega_set + omega_i - (T_s - T_mean) / Z,     Z = impedance_factor * zeta,

with zeta the characteristic torsional impedance of the top pipe (``tuning.py``). For a
boundary of impedance Z the reflection coefficient of the torsional wave is
``r = (Z - zeta) / (Z + zeta)``: Z = zeta absorbs the wave whole, Z = 2 zeta reflects a third of
its amplitude (a ninth of its energy). ``T_mean`` is a low-pass of the surface torque (time
constant a few stick-slip periods, so the static drilling torque is not fed back), and
``omega_i`` a slow integral that keeps the mean top-drive speed on the set-point, with
back-calculation anti-windup against the speed and acceleration limits.

**Engagement.** The impedance law yields to *every* rise of the surface torque above its mean,
the wind-up of a string starting to turn included: engaged from rest, the top drive would
creep up to speed while the torque mean catches up with the drilling torque (about 30 s on
the shipped strings, a "soft start" that also winds up the set-point integral). As a field
system, the law therefore starts as a stiff speed controller: the command is the set-point
(through the acceleration limit, i.e. the stiff drive of the baseline) until the string has
broken loose and swung once. The breakaway is seen at the surface as the surface torque
falling ``engage_drop`` (10 %) below its peak since the start (the bit's friction drops from
static to kinetic; 10 % is well above the ripple of the wind-up), with the top drive at its
set-point; the law engages at the first trough of that swing (the torque risen again by
``engage_drop`` of the swing), with the torque mean at the middle of the swing, the static
torque the string oscillates about. A string that does not stick is engaged ``engage_after_s``
(one first-mode period) after the top drive reached its set-point, the torque mean at the
torque then. From that sample on the law yields to what is left of the swing.

**Set-point tracking and the torque filter.** ``omega_i`` integrates the speed error with the
gain ``1 / (tracking_periods * tau)``; the fed-back torque passes a first-order low-pass whose
corner is ``filter_factor`` (10) times the first-mode frequency. Together with the torque mean
they give the top drive the impedance ``Z (1 + 1/(j w n tau)) (1 + 1/(j w tau)) (1 + j w tau_f)``
(n = ``tracking_periods``): at the first torsional mode (``w tau = 2 pi`` with the default
``mean_periods`` 1) the reflection coefficient is ``|r|`` = 0.11 for n = 1 (0.07 for n = 2,
0.04 for n = 10; 0.16, 0.12, 0.09 without the filter), against 1 for a stiff drive. The
default n = 1 reflects 1.2 % of the wave energy and follows what loads the top drive slowly
(the engagement transient, the 80 s drift of the default case's platform) with a time
constant of one torque-mean time (9.7 s on the Kyllingstad & Nessjoen string), so that the
mean top-drive speed over an analysis window is on its set-point (the bench reports it,
docs/controllers.md). The filter is there for the sampled loop: without it the law's
high-frequency loop gain is ``zeta / Z`` = 1 with one sample of delay (a speed change at the
top sends back a torque wave ``zeta`` times as large), a loop on its stability margin at the
sampling Nyquist frequency, and the top drive chatters at its slew limit; with it that gain
is 0.02.

**Limits.** The speed and acceleration limits default to the plant's own (config ``inputs``:
``rotary_speed_limit_rad_s``, ``rotary_acceleration_limit_rad_s2``, the top drive's slew), so
the command never asks for what the top drive cannot do and the anti-windup sees every limit
that acts; a lower limit may be given, a higher one is refused (tuning.within_limit).

Only what a rig measures at surface is used: the top-drive speed and the surface torque, plus
the set-point. Tuning is automatic from the string's geometry (:meth:`SoftTorque.from_config`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .base import SampledController
from .discrete import LowPass, RateLimiter, clamp
from .tuning import ActuatorLimits, TorsionalProperties, torsional_properties, within_limit

__all__ = ["SoftTorque", "SoftTorqueGains"]

#: the top drive counts as at its set-point within this fraction of it (for the engagement)
AT_SPEED_FRACTION = 0.02


@dataclass(frozen=True)
class SoftTorqueGains:
    """Gains and limits of :class:`SoftTorque` (SI units)."""

    impedance_nm_s_rad: float  # Z: surface-torque to speed gain is 1/Z
    torque_mean_tau_s: float  # low-pass of the surface torque that is not fed back
    speed_ki_per_s: float  # set-point tracking integral (1/s)
    speed_min_rad_s: float
    speed_max_rad_s: float
    accel_max_rad_s2: float  # top-drive acceleration limit
    engage_drop: float = 0.1  # breakaway: the surface torque this fraction below its peak
    engage_after_s: float = math.inf  # at set-point this long without a breakaway: engage
    torque_filter_tau_s: float = 0.0  # low-pass of the fed-back torque (0: none)

    def __post_init__(self) -> None:
        for name in (
            "impedance_nm_s_rad",
            "torque_mean_tau_s",
            "accel_max_rad_s2",
            "engage_after_s",
        ):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.speed_ki_per_s < 0.0:
            raise ValueError(f"speed_ki_per_s must be >= 0, got {self.speed_ki_per_s!r}")
        if not 0.0 < self.engage_drop < 1.0:
            raise ValueError(f"engage_drop must be in (0, 1), got {self.engage_drop!r}")
        if not self.speed_min_rad_s < self.speed_max_rad_s:
            raise ValueError(
                f"speed_min_rad_s {self.speed_min_rad_s!r} must be < "
                f"speed_max_rad_s {self.speed_max_rad_s!r}"
            )

    @classmethod
    def tuned(
        cls,
        props: TorsionalProperties,
        limits: ActuatorLimits,
        *,
        impedance_factor: float = 1.0,
        mean_periods: float = 1.0,
        tracking_periods: float = 1.0,
        speed_max_rad_s: float | None = None,
        accel_max_rad_s2: float | None = None,
        engage_drop: float = 0.1,
        filter_factor: float = 10.0,
    ) -> SoftTorqueGains:
        """Gains from the string: Z = impedance_factor * zeta; the torque mean over
        ``mean_periods`` first-mode periods; set-point tracking ``tracking_periods`` times
        slower than that (integral gain ``1 / (tracking_periods * tau)``); the torque filter's
        corner ``filter_factor`` times the first-mode frequency (0: no filter); the speed and
        acceleration limits the plant's (``limits``) unless lower ones are given; engaged
        after the breakaway's first swing, or one first-mode period after reaching the
        set-point."""
        if not tracking_periods > 0.0:
            raise ValueError(f"tracking_periods must be > 0, got {tracking_periods!r}")
        if not mean_periods > 0.0:
            raise ValueError(f"mean_periods must be > 0, got {mean_periods!r}")
        tau = mean_periods * props.first_mode_period_s
        return cls(
            impedance_nm_s_rad=impedance_factor * props.impedance_nm_s_rad,
            torque_mean_tau_s=tau,
            speed_ki_per_s=1.0 / (tracking_periods * tau),
            speed_min_rad_s=0.0,
            speed_max_rad_s=within_limit(
                "rotary_speed_max_rad_s", speed_max_rad_s, limits, "speed_max_rad_s"
            ),
            accel_max_rad_s2=within_limit(
                "rotary_accel_max_rad_s2", accel_max_rad_s2, limits, "accel_max_rad_s2"
            ),
            engage_drop=engage_drop,
            engage_after_s=props.first_mode_period_s,
            torque_filter_tau_s=0.0
            if filter_factor == 0.0
            else props.first_mode_period_s / (2.0 * math.pi * filter_factor),
        )


class SoftTorque(SampledController):
    """Torsional impedance control of the top drive (see the module docstring).

    Measurements: ``top_drive_speed_rad_s``, ``surface_torque_nm`` (positive in the drilling
    direction). Command: ``rotary_speed_cmd_rad_s``. ``engaged`` tells whether the impedance
    law has taken over from the stiff start (``engaged_at_s``: when).
    """

    MEASUREMENTS = ("top_drive_speed_rad_s", "surface_torque_nm")
    COMMANDS = ("rotary_speed_cmd_rad_s",)

    def __init__(
        self,
        gains: SoftTorqueGains,
        speed_setpoint_rad_s: float,
        initial_speed_rad_s: float | None = None,
    ) -> None:
        super().__init__()
        self.gains = gains
        # what the top drive turns at before the first sample: the initial command (the
        # set-point when not known), so that not even the first command asks for a jump
        self.initial_speed_rad_s = initial_speed_rad_s
        self.setpoint_rad_s = 0.0
        self.set_setpoint(speed_setpoint_rad_s)
        self._mean = LowPass(gains.torque_mean_tau_s)
        self._filter = (
            LowPass(gains.torque_filter_tau_s) if gains.torque_filter_tau_s > 0.0 else None
        )
        self._rate = RateLimiter(gains.accel_max_rad_s2)
        self._reset_law()

    @classmethod
    def from_config(
        cls, config: dict, speed_setpoint_rad_s: float | None = None, **tuning: float
    ) -> SoftTorque:
        """Tuned from a resolved configuration mapping (``sim/config``): the string, and the
        plant's top-drive limits (``inputs``); the set-point defaults to its
        ``top_drive.rotary_speed_rad_s``; the initial command is the speed the top drive turns
        at when the session starts (at rest from the static state, at that speed from a
        ``steady_rotation`` start). ``tuning``: see :meth:`SoftTorqueGains.tuned`."""
        from .tuning import actuator_limits

        gains = SoftTorqueGains.tuned(
            torsional_properties(config), actuator_limits(config), **tuning
        )
        rotary = float(config["top_drive"]["rotary_speed_rad_s"])
        if speed_setpoint_rad_s is None:
            speed_setpoint_rad_s = rotary
        steady = config.get("numerics", {}).get("initial_state") == "steady_rotation"
        return cls(gains, speed_setpoint_rad_s, rotary if steady else 0.0)

    def set_setpoint(self, speed_rad_s: float) -> None:
        """New speed set-point (rad/s, within the speed limits)."""
        g = self.gains
        if not g.speed_min_rad_s <= speed_rad_s <= g.speed_max_rad_s:
            raise ValueError(
                f"speed set-point {speed_rad_s!r} rad/s outside "
                f"[{g.speed_min_rad_s}, {g.speed_max_rad_s}]"
            )
        self.setpoint_rad_s = float(speed_rad_s)

    def _reset_law(self) -> None:
        self._mean.reset()
        if self._filter is not None:
            self._filter.reset()
        self._rate.reset()
        self.integral_rad_s = 0.0
        self.torque_dynamic_nm = 0.0
        self.limited = False
        self.engaged = False
        self.engaged_at_s: float | None = None
        self._torque_peak_nm = -math.inf
        self._trough_nm: float | None = None
        self._engage_mean_nm = 0.0
        self._at_speed_s = 0.0

    def _initial_command(self) -> dict[str, float]:
        initial = self.initial_speed_rad_s
        return {"rotary_speed_cmd_rad_s": self.setpoint_rad_s if initial is None else initial}

    def _engage_now(self, dt_s: float, speed: float, torque: float) -> bool:
        """The stiff start: whether the impedance law takes over at this sample (it then
        sets the torque mean it starts from, ``_engage_mean_nm``)."""
        g = self.gains
        if self._trough_nm is None:
            self._torque_peak_nm = max(self._torque_peak_nm, torque)
        if speed < (1.0 - AT_SPEED_FRACTION) * self.setpoint_rad_s and self._trough_nm is None:
            self._at_speed_s = 0.0
            return False
        self._at_speed_s += dt_s
        peak = self._torque_peak_nm
        if self._trough_nm is None:
            if torque < (1.0 - g.engage_drop) * peak:  # broke loose: follow the swing down
                self._trough_nm = torque
            elif self._at_speed_s >= g.engage_after_s:  # no breakaway: a string that turns
                self._engage_mean_nm = torque
                return True
            return False
        self._trough_nm = min(self._trough_nm, torque)
        swing = peak - self._trough_nm
        if torque > self._trough_nm + g.engage_drop * swing:  # past the first trough
            self._engage_mean_nm = 0.5 * (peak + self._trough_nm)
            return True
        return False

    def _law(self, dt_s: float | None, m: dict[str, float]) -> dict[str, float]:
        g = self.gains
        torque = m["surface_torque_nm"]
        speed = m["top_drive_speed_rad_s"]
        if dt_s is None:
            self._rate.reset(clamp(speed, g.speed_min_rad_s, g.speed_max_rad_s))
            dt_s = 0.0
        if not self.engaged:
            # stiff start: the set-point through the acceleration limit; the torque mean
            # follows the torque so that the law starts from the torque of its first sample
            self._mean.reset(torque)
            if self._filter is not None:
                self._filter.reset(torque)
            if dt_s > 0.0:
                command = self._rate.update(self.setpoint_rad_s, dt_s)
            else:
                command = self._rate.value
            self.limited = command != self.setpoint_rad_s
            if self._engage_now(dt_s, speed, torque):
                self.engaged = True
                self.engaged_at_s = self.t_last_s
                self._mean.reset(self._engage_mean_nm)
            return {"rotary_speed_cmd_rad_s": float(command)}
        mean = self._mean.update(torque, dt_s)
        fed_back = torque if self._filter is None else self._filter.update(torque, dt_s)
        self.torque_dynamic_nm = fed_back - mean
        unsat = (
            self.setpoint_rad_s
            + self.integral_rad_s
            - self.torque_dynamic_nm / g.impedance_nm_s_rad
        )
        command = clamp(unsat, g.speed_min_rad_s, g.speed_max_rad_s)
        if dt_s > 0.0:
            command = self._rate.update(command, dt_s)
        else:
            command = self._rate.value
        self.limited = command != unsat
        # Set-point tracking of the measured speed, with back-calculation anti-windup: while
        # the speed or acceleration limit clips the command the integral is pulled back toward
        # what was applied, with the torque-mean time constant as tracking time.
        self.integral_rad_s += dt_s * (
            g.speed_ki_per_s * (self.setpoint_rad_s - speed)
            + (command - unsat) / g.torque_mean_tau_s
        )
        return {"rotary_speed_cmd_rad_s": float(command)}
