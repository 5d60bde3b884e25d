"""The parameters of the reference controller nodes, as data (no ROS).

``softtorque_node`` and ``ahc_node`` (node/controllers.py) declare exactly these ROS parameters
(read-only, with these ranges and descriptions) and refuse any other given to them by name;
scenario files (hil/scenario.py) are checked against the same tables, so a typo fails at load
with the names that exist. Most are the keyword arguments of the laws' tuning
(:meth:`SoftTorqueGains.tuned <drillstring_sim.control.softtorque.SoftTorqueGains.tuned>`,
:meth:`AhcGains.tuned <drillstring_sim.control.ahc.AhcGains.tuned>`); a limit of 0 means the
plant's own (config ``inputs``, tuning.within_limit).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["NODE_PARAMETERS", "ControllerParameter"]


@dataclass(frozen=True)
class ControllerParameter:
    """One ROS parameter of a controller node: a float in ``[low, high]``, or (``low`` None) a
    list of strings."""

    name: str
    default: float | tuple[str, ...]
    low: float | None
    high: float | None
    description: str

    @property
    def is_list(self) -> bool:
        return self.low is None

    def check(self, value: object) -> str:
        """Why ``value`` is not valid for this parameter ('' when it is)."""
        if self.is_list:
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                return f"{self.name} = {value!r} must be a list of strings"
            return ""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{self.name} = {value!r} must be a number"
        assert self.low is not None and self.high is not None
        if not self.low <= float(value) <= self.high:
            return f"{self.name} = {value!r} outside [{self.low:g}, {self.high:g}]"
        return ""


_P = ControllerParameter

COMMON: tuple[ControllerParameter, ...] = (
    _P(
        "max_sample_age_s",
        1.0,
        1e-3,
        3600.0,
        "reject a sample older than this on the node's clock (s)",
    ),
    _P(
        "initial_command_period_s",
        1.0,
        0.05,
        60.0,
        "offer the initial command this often (wall s) until the first sample",
    ),
    _P(
        "nameplate_factors",
        (),
        None,
        None,
        "scale nameplate values of /sim/config before tuning: 'dotted.key=factor' entries "
        "(a controller whose data sheet differs from the plant; docs/controllers.md)",
    ),
)

SOFTTORQUE: tuple[ControllerParameter, ...] = (
    _P(
        "speed_setpoint_rad_s",
        -1.0,
        -1.0,
        100.0,
        "top-drive speed set-point (rad/s); < 0: the config's top_drive.rotary_speed_rad_s",
    ),
    _P(
        "impedance_factor",
        1.0,
        0.1,
        20.0,
        "Z / zeta: top-drive impedance over the string's characteristic impedance",
    ),
    _P(
        "mean_periods",
        1.0,
        0.1,
        20.0,
        "surface-torque mean time constant, in first torsional mode periods",
    ),
    _P(
        "tracking_periods",
        1.0,
        0.5,
        1000.0,
        "set-point tracking integral time, in torque-mean time constants",
    ),
    _P(
        "filter_factor",
        10.0,
        0.0,
        1000.0,
        "corner of the fed-back torque's low-pass over the first-mode frequency; 0: none",
    ),
    _P(
        "engage_drop",
        0.1,
        0.01,
        0.9,
        "stiff start until the surface torque falls this fraction below its peak (breakaway)",
    ),
    _P(
        "speed_max_rad_s",
        0.0,
        0.0,
        100.0,
        "top-drive speed command limit (rad/s); 0: the plant's inputs.rotary_speed_limit_rad_s",
    ),
    _P(
        "accel_max_rad_s2",
        0.0,
        0.0,
        1000.0,
        "top-drive acceleration limit (rad/s^2); 0: the plant's slew limit "
        "inputs.rotary_acceleration_limit_rad_s2",
    ),
)

AHC: tuple[ControllerParameter, ...] = (
    _P("feedforward_gain", 1.0, 0.0, 2.0, "g_ff: 1 cancels the heave-induced passive force"),
    _P(
        "position_stiffness_factor",
        1.0,
        0.0,
        100.0,
        "earth-frame position stiffness over the gas-spring stiffness k_T",
    ),
    _P("integral_periods", 5.0, 0.1, 1000.0, "position integral time, in heave periods"),
    _P(
        "force_max_n",
        0.0,
        0.0,
        1.0e8,
        "active force limit (N); 0: the plant's inputs.compensator_force_limit_n",
    ),
    _P(
        "force_rate_max_n_s",
        0.0,
        0.0,
        1.0e10,
        "active force rate limit (N/s); 0: the plant's inputs.compensator_force_rate_limit_n_s",
    ),
    _P("stroke_margin_m", 0.25, 0.0, 10.0, "guard engages this close to a stroke limit (m)"),
    _P("guard_factor", 3.0, 0.0, 100.0, "stroke guard stiffness over k_T"),
    _P("hook_load_max_n", 0.0, 0.0, 1.0e8, "hook-load limiter (N); 0: none"),
)

#: node name -> its parameters (besides ROS's own, e.g. use_sim_time)
NODE_PARAMETERS: dict[str, tuple[ControllerParameter, ...]] = {
    "softtorque_node": SOFTTORQUE + COMMON,
    "ahc_node": AHC + COMMON,
}
