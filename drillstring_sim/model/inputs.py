"""Reconstruction of controller inputs between messages, with physical slew limits.

A controller publishes its inputs (heave, drift, rotary speed, compensator force) at its own rate,
often slower than the model's output period, and may step them. ``Simulator.advance`` receives
the latest value of every input each output period; this module turns that sequence of held
values into a continuous, rate-limited path (a **rate-limited first-order hold**):

* A new sample y (a value different from the last one) is reached by a straight line over the
  estimated update interval T_u = time since the previous change, clamped to
  [output period, ``inputs.hold_max_s``]. For a stream published at a steady rate this is linear
  interpolation between the samples with a delay of one update interval; for a stream at the
  output rate it is the ramp over one period that the model used before. Within an output period
  the path is linear (constant rate), so the Newmark steps see no velocity pulses.
* The rate of that path is limited per input to what the physics allows (vessel heave speed and
  acceleration, drift speed and acceleration, top-drive acceleration, compensator force rate),
  the acceleration limit as a limit on the rate change between periods. A period where a limit
  acts is counted; the input then catches up with the sample along a time-optimal, braking path
  (it stops on the sample instead of overshooting it).
* Values beyond the physical range of this rig (config ``inputs.*``) or implausible ones (an
  active compensator force whose steady stroke exceeds ``inputs.plausible_stroke_m``) are warned
  about once per input and run; they are neither clamped nor refused here (the ROS boundary
  refuses out-of-range messages, drillstring_sim/topics.py).

The state of the reconstruction lives in the simulator's state, so that save/restore and an
offline re-simulation of recorded step inputs (``resim``) repeat a live session exactly: the node,
the offline runner and resim all go through ``Simulator.advance`` and hence through this code.
Fields left None (offline runs) take the configuration's embedded motion, evaluated analytically
at every time step and not shaped.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

INPUT_FIELDS = ("heave_m", "drift_x_m", "drift_y_m", "rotary_speed_rad_s", "compensator_force_n")

_LOG = logging.getLogger("drillstring_sim.model.inputs")

# Relative tolerance for "the limit acted" and "the sample is reached".
_EPS = 1e-12


@dataclass(frozen=True)
class InputLimits:
    """Physical ranges and slew limits of the inputs (from config ``inputs``)."""

    range_abs: dict[str, float]  # |value| beyond this: warned about (once)
    rate_max: dict[str, float]  # |d value / dt| (inf: none)
    accel_max: dict[str, float]  # |d^2 value / dt^2| as a limit on the rate change (inf: none)
    hold_max_s: float
    plausible_stroke_m: float

    @classmethod
    def from_config(cls, cfg) -> InputLimits:
        """The limits of ``cfg.inputs``; the drift range is a fraction of the water depth."""
        ip = cfg.inputs
        drift = ip.drift_limit_fraction_of_depth * cfg.well.water_depth_m
        inf = math.inf
        return cls(
            range_abs={
                "heave_m": ip.heave_limit_m,
                "drift_x_m": drift,
                "drift_y_m": drift,
                "rotary_speed_rad_s": ip.rotary_speed_limit_rad_s,
                "compensator_force_n": ip.compensator_force_limit_n,
                # the drawworks command (drawworks.py: not reconstructed here; the ROS
                # boundary refuses commands beyond the drive's speed limit)
                "block_velocity_m_s": cfg.drawworks.speed_limit_m_s,
            },
            rate_max={
                "heave_m": ip.heave_speed_limit_m_s,
                "drift_x_m": ip.drift_speed_limit_m_s,
                "drift_y_m": ip.drift_speed_limit_m_s,
                "rotary_speed_rad_s": ip.rotary_acceleration_limit_rad_s2,
                "compensator_force_n": ip.compensator_force_rate_limit_n_s,
            },
            accel_max={
                "heave_m": ip.heave_acceleration_limit_m_s2,
                "drift_x_m": ip.drift_acceleration_limit_m_s2,
                "drift_y_m": ip.drift_acceleration_limit_m_s2,
                "rotary_speed_rad_s": inf,
                "compensator_force_n": inf,
            },
            hold_max_s=ip.hold_max_s,
            plausible_stroke_m=ip.plausible_stroke_m,
        )


UNITS = {
    "heave_m": "m",
    "drift_x_m": "m",
    "drift_y_m": "m",
    "rotary_speed_rad_s": "rad/s",
    "compensator_force_n": "N",
}
_CONFIG_KEY = {
    "heave_m": "inputs.heave_limit_m",
    "drift_x_m": "inputs.drift_limit_fraction_of_depth",
    "drift_y_m": "inputs.drift_limit_fraction_of_depth",
    "rotary_speed_rad_s": "inputs.rotary_speed_limit_rad_s",
    "compensator_force_n": "inputs.compensator_force_limit_n",
}


@dataclass
class ShaperState:
    """Evolving state of the reconstruction (part of the simulator state; deep-copied)."""

    value: dict[str, float]  # applied value at the start of the next period
    rate: dict[str, float]  # applied rate during the last period
    sample: dict[str, float | None] = field(default_factory=dict)  # last controller sample
    t_change_s: dict[str, float] = field(default_factory=dict)  # when the sample last changed
    t_due_s: dict[str, float] = field(default_factory=dict)  # when it should be reached
    catching_up: dict[str, bool] = field(default_factory=dict)  # a limit acted, not yet reached
    limited_total: int = 0
    warned: list[str] = field(default_factory=list)  # every warning issued, in order
    warned_keys: set[str] = field(default_factory=set)


def new_state(initial: dict[str, float]) -> ShaperState:
    """Reconstruction state that starts from the applied values ``initial``."""
    return ShaperState(value=dict(initial), rate=dict.fromkeys(INPUT_FIELDS, 0.0))


@dataclass(frozen=True)
class PeriodPlan:
    """Linear path of each controller-driven input over one output period [t0, t0 + P]."""

    t0_s: float
    start: dict[str, float]  # value at t0
    rate: dict[str, float]  # constant rate over the period
    limited: int  # inputs whose slew limit acted in this period


def warn_once(state: ShaperState, key: str, message: str) -> None:
    """Record (and log) ``message`` the first time ``key`` is seen in this run."""
    if key in state.warned_keys:
        return
    state.warned_keys.add(key)
    state.warned.append(message)
    _LOG.warning(message)


def plan_period(
    state: ShaperState,
    limits: InputLimits,
    t0_s: float,
    period_s: float,
    samples: dict[str, float],
) -> PeriodPlan:
    """Plan the path of every field in ``samples`` (controller values) over one period and
    advance ``state`` to the period end. Fields not in ``samples`` are left to the caller."""
    start: dict[str, float] = {}
    rate: dict[str, float] = {}
    limited = 0
    for name, y in samples.items():
        _check_range(state, limits, name, y)
        x = state.value[name]
        v_prev = state.rate[name]
        if state.sample.get(name) != y:  # a new sample: reach it over the update interval
            last = state.t_change_s.get(name, 0.0)
            t_u = min(max(t0_s - last, period_s), limits.hold_max_s)
            state.sample[name] = y
            state.t_change_s[name] = t0_s
            state.t_due_s[name] = t0_s + max(t_u, period_s)
        e = y - x
        a_max = limits.accel_max[name]
        v_max = limits.rate_max[name]
        if state.catching_up.get(name, False):
            # time-optimal approach with braking: reach y and stop there. With the rate
            # changing by at most a P per period, the largest rate that can still stop within
            # |e| is v_b with |e| = P (v_b + (v_b - a P) + ...) ~ v_b^2 / (2 a) + v_b P / 2.
            ap = a_max * period_s
            if math.isinf(ap):
                v_brake = abs(e) / period_s
            else:
                v_brake = ap * (-0.5 + math.sqrt(0.25 + 2.0 * abs(e) / (ap * period_s)))
            v_des = math.copysign(min(abs(e) / period_s, v_brake), e)
        else:
            v_des = e / max(state.t_due_s[name] - t0_s, period_s)
        v = min(max(v_des, -v_max), v_max)
        dv = a_max * period_s
        v = min(max(v, v_prev - dv), v_prev + dv)
        scale = _EPS * (abs(v_des) + abs(e) / period_s + 1.0)
        if abs(v - v_des) > scale:
            limited += 1
            state.catching_up[name] = True
        x_end = x + v * period_s
        if (
            state.catching_up.get(name, False)
            and (y - x_end) * e <= 0.0
            and abs(e / period_s - v_prev) <= dv * (1.0 + 1e-9)
        ):
            # reaching (or about to cross) the sample within the limits: land on it
            v = e / period_s
            x_end = y
            state.catching_up[name] = False
        start[name] = x
        rate[name] = v
        state.value[name] = x_end
        state.rate[name] = v
    state.limited_total += limited
    return PeriodPlan(t0_s=t0_s, start=start, rate=rate, limited=limited)


def _check_range(state: ShaperState, limits: InputLimits, name: str, y: float) -> None:
    lim = limits.range_abs[name]
    if abs(y) > lim:
        unit = UNITS[name]
        warn_once(
            state,
            f"range:{name}",
            f"input {name} = {y:g} {unit} is outside the physical range "
            f"[-{lim:g}, {lim:g}] {unit} of this rig ({_CONFIG_KEY[name]}); applied as given",
        )


def steady_stroke_m(
    force_n: float, k_gas_n_m: float, k_string_n_m: float, wob_static_n: float
) -> float:
    """Steady compensator stroke change (m) that a constant active force ``force_n`` (up
    positive) produces: the gas spring k_T in parallel with the string and rock k_s at the top,
    and k_T alone once an upward force has lifted the bit off bottom."""
    k_both = k_gas_n_m + k_string_n_m
    if force_n <= 0.0:
        return -force_n / k_both
    f_lift = wob_static_n * k_both / k_string_n_m  # the bit leaves the rock at this force
    if force_n <= f_lift:
        return force_n / k_both
    return f_lift / k_both + (force_n - f_lift) / k_gas_n_m
