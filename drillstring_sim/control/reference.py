"""The reference controllers by name: their parameters, and how each one's law is built.

One table for every loop that runs them: the ROS nodes (``softtorque_node``, ``ahc_node`` in
node/controllers.py) declare these parameters with these defaults and ranges, and the in-process
loop (:mod:`drillstring_sim.closedloop`), the HIL bench's ``--in-process`` runs and the
controller sweeps build the same law from the same values, so that a scenario's
``parameters: {impedance_factor: 2.0}`` means the same law in all of them.

A parameter is a float with a default and an inclusive range ``[low, high]`` (the ROS nodes'
``FloatingPointRange``). :meth:`ReferenceController.resolve` checks a mapping of given values
(unknown names, non-numbers, NaN and values out of range are refused with one line naming the
controller, the parameter, the value and the range) and fills in the defaults;
:meth:`ReferenceController.build` tunes the law from a resolved configuration mapping (what
``/sim/config`` carries, ``config.to_dict(cfg)``) and those values. :data:`SAMPLING_PARAMETERS`
are the nodes' own (sample age, initial-command period): they mean something only where samples
travel through DDS, and an in-process loop accepts and ignores them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .ahc import ActiveHeaveCompensation
from .base import SampledController
from .softtorque import SoftTorque

__all__ = [
    "REFERENCE_CONTROLLERS",
    "SAMPLING_PARAMETERS",
    "Parameter",
    "ReferenceController",
    "reference_controller",
]


@dataclass(frozen=True)
class Parameter:
    """One float parameter: default, inclusive range, one line of description."""

    default: float
    low: float
    high: float
    description: str


def _check(owner: str, name: str, spec: Parameter, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{owner}: parameter {name} = {value!r} is not a number")
    x = float(value)
    if not math.isfinite(x) or not spec.low <= x <= spec.high:
        raise ValueError(
            f"{owner}: parameter {name} = {value!r} is outside [{spec.low:g}, {spec.high:g}]"
        )
    return x


#: parameters of every controller node (sampling through DDS); no effect in an in-process loop
SAMPLING_PARAMETERS: dict[str, Parameter] = {
    "max_sample_age_s": Parameter(
        1.0, 1e-3, 3600.0, "reject a sample older than this on the node's clock (s)"
    ),
    "initial_command_period_s": Parameter(
        1.0, 0.05, 60.0, "offer the initial command this often (wall s) until the first sample"
    ),
}


@dataclass(frozen=True)
class ReferenceController:
    """A reference controller: its name, its command, its parameters and its law's builder."""

    name: str  # the ROS node's name, as scenario files write it
    command: str  # the key of the command its law returns (SampledController.COMMANDS)
    parameters: Mapping[str, Parameter]
    _build: Callable[[Mapping[str, Any], Mapping[str, float]], SampledController]

    def resolve(self, given: Mapping[str, Any] | None = None) -> dict[str, float]:
        """Every law parameter: the given values (checked), the defaults for the rest.

        :data:`SAMPLING_PARAMETERS` are checked too and left out of the result. ValueError
        (one line) for an unknown name, a value that is not a number, or one out of range."""
        values = {k: p.default for k, p in self.parameters.items()}
        for name, value in (given or {}).items():
            if name in self.parameters:
                values[name] = _check(self.name, name, self.parameters[name], value)
            elif name in SAMPLING_PARAMETERS:
                _check(self.name, name, SAMPLING_PARAMETERS[name], value)
            else:
                known = ", ".join([*self.parameters, *SAMPLING_PARAMETERS])
                raise ValueError(f"{self.name}: unknown parameter {name!r}; known: {known}")
        return values

    def build(
        self, config: Mapping[str, Any], given: Mapping[str, Any] | None = None
    ) -> SampledController:
        """The law tuned from a resolved configuration mapping and the given parameters."""
        return self._build(config, self.resolve(given))


def _softtorque(config: Mapping[str, Any], p: Mapping[str, float]) -> SoftTorque:
    setpoint = p["speed_setpoint_rad_s"]
    return SoftTorque.from_config(
        dict(config),
        None if setpoint < 0.0 else setpoint,
        impedance_factor=p["impedance_factor"],
        mean_periods=p["mean_periods"],
        tracking_periods=p["tracking_periods"],
        speed_max_rad_s=p["speed_max_rad_s"],
        accel_max_rad_s2=p["accel_max_rad_s2"],
    )


def _ahc(config: Mapping[str, Any], p: Mapping[str, float]) -> ActiveHeaveCompensation:
    return ActiveHeaveCompensation.from_config(
        dict(config),
        feedforward_gain=p["feedforward_gain"],
        position_stiffness_factor=p["position_stiffness_factor"],
        integral_periods=p["integral_periods"],
        force_max_n=p["force_max_n"],
        force_rate_max_n_s=p["force_rate_max_n_s"],
        stroke_margin_m=p["stroke_margin_m"],
        guard_factor=p["guard_factor"],
        hook_load_max_n=p["hook_load_max_n"] or None,
    )


SOFTTORQUE = ReferenceController(
    "softtorque_node",
    "rotary_speed_cmd_rad_s",
    {
        "speed_setpoint_rad_s": Parameter(
            -1.0,
            -1.0,
            25.0,
            "top-drive speed set-point (rad/s); < 0: the config's top_drive.rotary_speed_rad_s",
        ),
        "impedance_factor": Parameter(
            1.0, 0.1, 20.0, "Z / zeta: top-drive impedance over the string's characteristic one"
        ),
        "mean_periods": Parameter(
            1.0, 0.1, 20.0, "surface-torque mean time constant, in first torsional mode periods"
        ),
        "tracking_periods": Parameter(
            10.0, 0.5, 1000.0, "set-point tracking integral time, in torque-mean time constants"
        ),
        "speed_max_rad_s": Parameter(25.0, 0.1, 25.0, "top-drive speed command limit (rad/s)"),
        "accel_max_rad_s2": Parameter(50.0, 0.1, 1000.0, "top-drive acceleration limit (rad/s^2)"),
    },
    _softtorque,
)

AHC = ReferenceController(
    "ahc_node",
    "compensator_force_cmd_n",
    {
        "feedforward_gain": Parameter(
            1.0, 0.0, 2.0, "g_ff: 1 cancels the heave-induced passive force"
        ),
        "position_stiffness_factor": Parameter(
            1.0, 0.0, 100.0, "earth-frame position stiffness over the gas-spring stiffness k_T"
        ),
        "integral_periods": Parameter(5.0, 0.1, 1000.0, "position integral time, in heave periods"),
        "force_max_n": Parameter(5.0e5, 1.0, 5.0e5, "active force limit (N)"),
        "force_rate_max_n_s": Parameter(5.0e5, 1.0, 1.0e8, "active force rate limit (N/s)"),
        "stroke_margin_m": Parameter(
            0.25, 0.0, 10.0, "guard engages this close to a stroke limit (m)"
        ),
        "guard_factor": Parameter(3.0, 0.0, 100.0, "stroke guard stiffness over k_T"),
        "hook_load_max_n": Parameter(0.0, 0.0, 1.0e8, "hook-load limit (N); 0: none"),
    },
    _ahc,
)

#: node name -> reference controller
REFERENCE_CONTROLLERS: dict[str, ReferenceController] = {c.name: c for c in (SOFTTORQUE, AHC)}


def reference_controller(name: str) -> ReferenceController:
    """The reference controller of a node name; ValueError naming the known ones."""
    try:
        return REFERENCE_CONTROLLERS[name]
    except KeyError:
        known = ", ".join(REFERENCE_CONTROLLERS)
        raise ValueError(f"no reference control law {name!r}; known: {known}") from None
