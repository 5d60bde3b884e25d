"""The reference controllers by name: their parameters, and how each one's law is built.

One table for every loop that runs them: the parameters are those of control/parameters.py
(:data:`~.parameters.NODE_PARAMETERS`, which the ROS nodes ``softtorque_node`` and ``ahc_node``
of node/controllers.py declare with these defaults and ranges, and against which scenario files
are checked), and the builder here is the one the nodes call too, so that the in-process loop
(:mod:`drillstring_sim.closedloop`), the HIL bench's ``--in-process`` runs and the controller
sweeps build the same law from the same values: a scenario's ``parameters: {impedance_factor:
2.0}`` means the same law in all of them.

:meth:`ReferenceController.resolve` checks a mapping of given values (unknown names, values of
the wrong type and values out of range are refused with one line naming the controller, the
parameter and the range) and fills in the defaults of the law's parameters;
:meth:`ReferenceController.build` tunes the law from a resolved configuration mapping (what
``/sim/config`` carries, ``config.to_dict(cfg)``), with the nameplate factors of a
``nameplate_factors`` entry applied to it first, as the nodes do (tuning.with_nameplate_factors).
:data:`SAMPLING_PARAMETERS` are the nodes' own (sample age, initial-command period): they mean
something only where samples travel through DDS, and an in-process loop accepts and ignores them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .ahc import ActiveHeaveCompensation
from .base import SampledController
from .parameters import COMMON, NODE_PARAMETERS, ControllerParameter
from .softtorque import SoftTorque
from .tuning import parse_nameplate_factors, with_nameplate_factors

__all__ = [
    "AHC",
    "NAMEPLATE_PARAMETER",
    "REFERENCE_CONTROLLERS",
    "SAMPLING_PARAMETERS",
    "SOFTTORQUE",
    "ReferenceController",
    "reference_controller",
]

#: the parameter that hands a controller a nameplate that differs from the plant's
NAMEPLATE_PARAMETER = "nameplate_factors"
#: parameters of every controller node (sampling through DDS); no effect in an in-process loop
SAMPLING_PARAMETERS: dict[str, ControllerParameter] = {
    p.name: p for p in COMMON if p.name != NAMEPLATE_PARAMETER
}
_COMMON_NAMES = frozenset(p.name for p in COMMON)


def _float_default(spec: ControllerParameter) -> float:
    assert not spec.is_list and isinstance(spec.default, (int, float)), spec.name
    return float(spec.default)


@dataclass(frozen=True)
class ReferenceController:
    """A reference controller: its name, its command, its law's parameters and builder."""

    name: str  # the ROS node's name, as scenario files write it
    command: str  # the key of the command its law returns (SampledController.COMMANDS)
    parameters: Mapping[str, ControllerParameter]  # the law's (NODE_PARAMETERS less COMMON)
    _build: Callable[[Mapping[str, Any], Mapping[str, float]], SampledController]

    @classmethod
    def of_node(
        cls,
        name: str,
        command: str,
        build: Callable[[Mapping[str, Any], Mapping[str, float]], SampledController],
    ) -> ReferenceController:
        """The controller of a node of :data:`~.parameters.NODE_PARAMETERS`."""
        law = {p.name: p for p in NODE_PARAMETERS[name] if p.name not in _COMMON_NAMES}
        return cls(name, command, law, build)

    def _check(self, name: str, spec: ControllerParameter, value: Any) -> None:
        why = spec.check(value)
        if why:
            raise ValueError(f"{self.name}: parameter {why}")

    def resolve(self, given: Mapping[str, Any] | None = None) -> dict[str, float]:
        """Every law parameter: the given values (checked), the defaults for the rest.

        :data:`SAMPLING_PARAMETERS` and ``nameplate_factors`` are checked too and left out of
        the result. ValueError (one line) for an unknown name, a value of the wrong type, or
        one out of range."""
        values = {k: _float_default(p) for k, p in self.parameters.items()}
        for name, value in (given or {}).items():
            if name in self.parameters:
                self._check(name, self.parameters[name], value)
                values[name] = float(value)
            elif name in SAMPLING_PARAMETERS:
                self._check(name, SAMPLING_PARAMETERS[name], value)
            elif name == NAMEPLATE_PARAMETER:
                spec = next(p for p in COMMON if p.name == NAMEPLATE_PARAMETER)
                self._check(name, spec, value)
                try:
                    parse_nameplate_factors(value)
                except ValueError as exc:
                    raise ValueError(f"{self.name}: {exc}") from None
            else:
                known = ", ".join(p.name for p in NODE_PARAMETERS[self.name])
                raise ValueError(f"{self.name}: unknown parameter {name!r}; known: {known}")
        return values

    def build(
        self, config: Mapping[str, Any], given: Mapping[str, Any] | None = None
    ) -> SampledController:
        """The law tuned from a resolved configuration mapping and the given parameters (a
        ``nameplate_factors`` entry scales the configuration's nameplate values first)."""
        values = self.resolve(given)
        factors = parse_nameplate_factors((given or {}).get(NAMEPLATE_PARAMETER) or ())
        if factors:
            config = with_nameplate_factors(config, factors)
        return self._build(config, values)


def _softtorque(config: Mapping[str, Any], p: Mapping[str, float]) -> SoftTorque:
    setpoint = p["speed_setpoint_rad_s"]
    return SoftTorque.from_config(
        dict(config),
        None if setpoint < 0.0 else setpoint,
        impedance_factor=p["impedance_factor"],
        mean_periods=p["mean_periods"],
        tracking_periods=p["tracking_periods"],
        engage_drop=p["engage_drop"],
        filter_factor=p["filter_factor"],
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


SOFTTORQUE = ReferenceController.of_node("softtorque_node", "rotary_speed_cmd_rad_s", _softtorque)
AHC = ReferenceController.of_node("ahc_node", "compensator_force_cmd_n", _ahc)

#: node name -> reference controller
REFERENCE_CONTROLLERS: dict[str, ReferenceController] = {c.name: c for c in (SOFTTORQUE, AHC)}


def reference_controller(name: str) -> ReferenceController:
    """The reference controller of a node name; ValueError naming the known ones."""
    try:
        return REFERENCE_CONTROLLERS[name]
    except KeyError:
        known = ", ".join(REFERENCE_CONTROLLERS)
        raise ValueError(f"no reference control law {name!r}; known: {known}") from None
