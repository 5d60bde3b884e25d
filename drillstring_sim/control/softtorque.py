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

Only what a rig measures at surface is used: the top-drive speed and the surface torque, plus
the set-point. Tuning is automatic from the string's geometry (:meth:`SoftTorque.from_config`).
"""

from __future__ import annotations

from dataclasses import dataclass

from .base import SampledController
from .discrete import LowPass, RateLimiter, clamp
from .tuning import TorsionalProperties, torsional_properties

__all__ = ["SoftTorque", "SoftTorqueGains"]


@dataclass(frozen=True)
class SoftTorqueGains:
    """Gains and limits of :class:`SoftTorque` (SI units)."""

    impedance_nm_s_rad: float  # Z: surface-torque to speed gain is 1/Z
    torque_mean_tau_s: float  # low-pass of the surface torque that is not fed back
    speed_ki_per_s: float  # slow set-point tracking integral (1/s)
    speed_min_rad_s: float
    speed_max_rad_s: float
    accel_max_rad_s2: float  # top-drive acceleration limit

    def __post_init__(self) -> None:
        for name in ("impedance_nm_s_rad", "torque_mean_tau_s", "accel_max_rad_s2"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.speed_ki_per_s < 0.0:
            raise ValueError(f"speed_ki_per_s must be >= 0, got {self.speed_ki_per_s!r}")
        if not self.speed_min_rad_s < self.speed_max_rad_s:
            raise ValueError(
                f"speed_min_rad_s {self.speed_min_rad_s!r} must be < "
                f"speed_max_rad_s {self.speed_max_rad_s!r}"
            )

    @classmethod
    def tuned(
        cls,
        props: TorsionalProperties,
        *,
        impedance_factor: float = 1.0,
        mean_periods: float = 1.0,
        tracking_periods: float = 10.0,
        speed_max_rad_s: float = 30.0,
        accel_max_rad_s2: float = 20.0,
    ) -> SoftTorqueGains:
        """Gains from the string: Z = impedance_factor * zeta; the torque mean over
        ``mean_periods`` first-mode periods; set-point tracking ``tracking_periods`` times
        slower than that (integral gain ``1 / (tracking_periods * tau)``)."""
        if not tracking_periods > 0.0:
            raise ValueError(f"tracking_periods must be > 0, got {tracking_periods!r}")
        tau = mean_periods * props.first_mode_period_s
        return cls(
            impedance_nm_s_rad=impedance_factor * props.impedance_nm_s_rad,
            torque_mean_tau_s=tau,
            speed_ki_per_s=1.0 / (tracking_periods * tau),
            speed_min_rad_s=0.0,
            speed_max_rad_s=speed_max_rad_s,
            accel_max_rad_s2=accel_max_rad_s2,
        )


class SoftTorque(SampledController):
    """Torsional impedance control of the top drive (see the module docstring).

    Measurements: ``top_drive_speed_rad_s``, ``surface_torque_nm`` (positive in the drilling
    direction). Command: ``rotary_speed_cmd_rad_s``.
    """

    MEASUREMENTS = ("top_drive_speed_rad_s", "surface_torque_nm")
    COMMANDS = ("rotary_speed_cmd_rad_s",)

    def __init__(self, gains: SoftTorqueGains, speed_setpoint_rad_s: float) -> None:
        super().__init__()
        self.gains = gains
        self.setpoint_rad_s = 0.0
        self.set_setpoint(speed_setpoint_rad_s)
        self._mean = LowPass(gains.torque_mean_tau_s)
        self._rate = RateLimiter(gains.accel_max_rad_s2)
        self.integral_rad_s = 0.0
        self.torque_dynamic_nm = 0.0
        self.limited = False

    @classmethod
    def from_config(
        cls, config: dict, speed_setpoint_rad_s: float | None = None, **tuning: float
    ) -> SoftTorque:
        """Tuned from a resolved configuration mapping (``sim/config``); the set-point defaults
        to its ``top_drive.rotary_speed_rad_s``. ``tuning``: see :meth:`SoftTorqueGains.tuned`."""
        gains = SoftTorqueGains.tuned(torsional_properties(config), **tuning)
        if speed_setpoint_rad_s is None:
            speed_setpoint_rad_s = float(config["top_drive"]["rotary_speed_rad_s"])
        return cls(gains, speed_setpoint_rad_s)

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
        self._rate.reset()
        self.integral_rad_s = 0.0
        self.torque_dynamic_nm = 0.0
        self.limited = False

    def _initial_command(self) -> dict[str, float]:
        return {"rotary_speed_cmd_rad_s": self.setpoint_rad_s}

    def _law(self, dt_s: float | None, m: dict[str, float]) -> dict[str, float]:
        g = self.gains
        torque = m["surface_torque_nm"]
        if dt_s is None:
            self._mean.reset(torque)
            self._rate.reset(
                clamp(m["top_drive_speed_rad_s"], g.speed_min_rad_s, g.speed_max_rad_s)
            )
            dt_s = 0.0
        mean = self._mean.update(torque, dt_s)
        self.torque_dynamic_nm = torque - mean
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
            g.speed_ki_per_s * (self.setpoint_rad_s - m["top_drive_speed_rad_s"])
            + (command - unsat) / g.torque_mean_tau_s
        )
        return {"rotary_speed_cmd_rad_s": float(command)}
