"""Torsional and axial properties of a string from its configuration, for automatic tuning.

Computed from the resolved configuration (the ``sim/config`` YAML a node publishes, or
``config.to_dict(cfg)``), never from the model internals, so that a controller tuned here needs
nothing a rig would not know: the string's geometry and material, and the compensator's
nameplate data.

Torsion of a pipe of polar moment ``J = pi (D_o^4 - D_i^4) / 32``:

- wave speed ``c = sqrt(G / rho)``;
- characteristic impedance ``zeta = J sqrt(G rho)`` (N m s/rad): the torque a torsional wave
  carries per unit angular speed. A top drive whose speed responds to surface torque as
  ``d omega = -d T / zeta`` absorbs the waves arriving from below (Kyllingstad & Nessjoen
  2009; Dwars 2015, "ZTorque");
- static stiffness of the whole string ``k = 1 / sum(L_i / (G J_i))``;
- first torsional mode with the bit free, the pendulum estimate of the torsional pendulum
  (BHA inertia on the pipe spring, a third of the pipe inertia added):
  ``f_1 = sqrt(k / (I_BHA + I_pipe / 3)) / (2 pi)``; stick-slip occurs near it (slightly
  below: the stick phase lengthens the cycle).

The compensator's gas-spring stiffness is eq A25's ``k_T = A_c^2 P0 a / V0``; its damper is
``B |v|^alpha sgn(v)`` (the nameplate's coefficient and exponent; the model's regularisation of
the sign near zero speed is a numerical device, not nameplate data, and is not read here).

The actuators' limits (:func:`actuator_limits`) are the plant's own, as a rig knows its top
drive and its cylinder: the section ``inputs`` of the configuration (the limits the model
enforces on every command, model/inputs.py). A controller never commands past them
(:func:`within_limit`). :func:`with_nameplate_factors` gives a scenario's perturbed nameplate:
the configuration a controller tunes from with some of its values scaled (docs/controllers.md,
"Robustness").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ActuatorLimits",
    "CompensatorProperties",
    "TorsionalProperties",
    "actuator_limits",
    "compensator_properties",
    "parse_nameplate_factors",
    "torsional_properties",
    "with_nameplate_factors",
    "within_limit",
]


@dataclass(frozen=True)
class TorsionalProperties:
    """What the stick-slip controller is tuned from (SI units)."""

    impedance_nm_s_rad: float  # zeta of the top segment (what the top drive sees)
    stiffness_nm_rad: float  # whole string, static
    pipe_inertia_kg_m2: float  # all segments but the bottom one
    bha_inertia_kg_m2: float  # the bottom segment
    wave_speed_m_s: float  # top segment
    length_m: float
    first_mode_hz: float  # bit free, pendulum estimate

    @property
    def first_mode_period_s(self) -> float:
        """``1 / first_mode_hz``."""
        return 1.0 / self.first_mode_hz


@dataclass(frozen=True)
class CompensatorProperties:
    """What the active heave compensation is tuned from (SI units)."""

    enabled: bool
    gas_stiffness_n_m: float  # k_T of eq A25
    damping_coefficient: float  # B, N (s/m)^alpha
    damping_exponent: float  # alpha
    stroke_limits_m: tuple[float, float] | None  # z-down stroke, as published


@dataclass(frozen=True)
class ActuatorLimits:
    """The plant's actuator limits (config ``inputs``, SI units)."""

    rotary_speed_max_rad_s: float  # inputs.rotary_speed_limit_rad_s
    rotary_accel_max_rad_s2: float  # inputs.rotary_acceleration_limit_rad_s2 (top-drive slew)
    force_max_n: float  # inputs.compensator_force_limit_n
    force_rate_max_n_s: float  # inputs.compensator_force_rate_limit_n_s


def _polar_moment_m4(od_m: float, id_m: float) -> float:
    return math.pi * (od_m**4 - id_m**4) / 32.0


def torsional_properties(config: Mapping[str, Any]) -> TorsionalProperties:
    """Torsional properties of the string described by a resolved configuration mapping.

    Raises ``ValueError`` naming the key when the mapping lacks the string description.
    """
    try:
        segments = list(config["string"]["segments"])
        materials = config["string"]["materials"]
    except (KeyError, TypeError) as exc:
        raise ValueError(f"configuration has no string.segments/materials ({exc})") from exc
    if not segments:
        raise ValueError("configuration has an empty string.segments")
    compliance = 0.0
    inertias = []
    for i, seg in enumerate(segments):
        try:
            mat = materials[seg["material"]]
            g = float(mat["shear_modulus_pa"])
            rho = float(mat["density_kg_m3"])
            j = _polar_moment_m4(float(seg["od_m"]), float(seg["id_m"]))
            length = float(seg["length_m"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(
                f"string.segments.{i}: incomplete segment or material ({exc})"
            ) from exc
        compliance += length / (g * j)
        inertias.append(rho * j * length)
    top = segments[0]
    mat = materials[top["material"]]
    g_top, rho_top = float(mat["shear_modulus_pa"]), float(mat["density_kg_m3"])
    j_top = _polar_moment_m4(float(top["od_m"]), float(top["id_m"]))
    stiffness = 1.0 / compliance
    bha = inertias[-1] if len(inertias) > 1 else 0.0
    pipe = sum(inertias[:-1]) if len(inertias) > 1 else inertias[0]
    omega1 = math.sqrt(stiffness / (bha + pipe / 3.0))
    return TorsionalProperties(
        impedance_nm_s_rad=j_top * math.sqrt(g_top * rho_top),
        stiffness_nm_rad=stiffness,
        pipe_inertia_kg_m2=pipe,
        bha_inertia_kg_m2=bha,
        wave_speed_m_s=math.sqrt(g_top / rho_top),
        length_m=sum(float(s["length_m"]) for s in segments),
        first_mode_hz=omega1 / (2.0 * math.pi),
    )


def compensator_properties(config: Mapping[str, Any]) -> CompensatorProperties:
    """The passive compensator of a resolved configuration mapping (eq A25)."""
    try:
        comp = config["compensator"]
        area = float(comp["piston_area_m2"])
        k_gas = area**2 * float(comp["initial_pressure_pa"]) * float(comp["heat_capacity_ratio"])
        k_gas /= float(comp["gas_volume_m3"])
        limits = comp.get("stroke_limits_m")
        return CompensatorProperties(
            enabled=bool(comp["enabled"]),
            gas_stiffness_n_m=k_gas,
            damping_coefficient=float(comp["damping_coefficient"]),
            damping_exponent=float(comp["damping_exponent"]),
            stroke_limits_m=None if limits is None else (float(limits[0]), float(limits[1])),
        )
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise ValueError(f"configuration has no complete compensator section ({exc})") from exc


# ActuatorLimits field -> the configuration key it comes from
LIMIT_KEYS: dict[str, str] = {
    "rotary_speed_max_rad_s": "inputs.rotary_speed_limit_rad_s",
    "rotary_accel_max_rad_s2": "inputs.rotary_acceleration_limit_rad_s2",
    "force_max_n": "inputs.compensator_force_limit_n",
    "force_rate_max_n_s": "inputs.compensator_force_rate_limit_n_s",
}


def actuator_limits(config: Mapping[str, Any]) -> ActuatorLimits:
    """The plant's actuator limits from a resolved configuration mapping (``inputs``)."""
    values = {}
    for name, dotted in LIMIT_KEYS.items():
        section, key = dotted.split(".")
        try:
            value = float(config[section][key])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"configuration has no {dotted} ({exc})") from exc
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"configuration {dotted} = {value!r} is not a positive limit")
        values[name] = value
    return ActuatorLimits(**values)


def within_limit(
    name: str, requested: float | None, limits: ActuatorLimits, param: str | None = None
) -> float:
    """The limit a controller uses for ``name`` (an :class:`ActuatorLimits` field): the
    plant's when ``requested`` is None or 0, else ``requested`` when it does not exceed the
    plant's (a controller may be more cautious than its actuator, never less). Raises
    ``ValueError`` naming the parameter (``param``, default ``name``) and the configuration
    key otherwise."""
    plant = float(getattr(limits, name))
    label = param or name
    if requested is None or requested == 0.0:
        return plant
    requested = float(requested)
    if not (math.isfinite(requested) and requested > 0.0):
        raise ValueError(f"{label} = {requested!r} must be > 0 (0: the plant's {plant:g})")
    if requested > plant:
        raise ValueError(
            f"{label} = {requested:g} exceeds the plant's limit {plant:g} "
            f"({LIMIT_KEYS[name]} in /sim/config): a controller never commands past it"
        )
    return requested


def parse_nameplate_factors(entries: list[str] | tuple[str, ...]) -> dict[str, float]:
    """``['compensator.initial_pressure_pa=1.2', ...]`` (the controller nodes'
    ``nameplate_factors`` parameter) -> {key: factor}; ValueError naming the entry when it is
    not ``dotted.key=positive number``."""
    factors: dict[str, float] = {}
    for entry in entries:
        key, sep, text = str(entry).partition("=")
        try:
            factor = float(text)
        except ValueError:
            factor = math.nan
        if not sep or not key.strip() or not (math.isfinite(factor) and factor > 0.0):
            raise ValueError(
                f"nameplate_factors entry {entry!r}: expected 'dotted.key=factor' (factor > 0)"
            )
        factors[key.strip()] = factor
    return factors


def with_nameplate_factors(
    config: Mapping[str, Any], factors: Mapping[str, float]
) -> dict[str, Any]:
    """A copy of a resolved configuration mapping with the numeric values at the dotted keys
    of ``factors`` multiplied by their factors: the nameplate a controller is handed when it
    differs from the plant (e.g. ``{"compensator.initial_pressure_pa": 1.2}``: k_T + 20 %).

    Raises ``ValueError`` naming the key when it is not a number of the configuration or the
    factor is not a positive finite number.
    """
    import copy

    out = copy.deepcopy(dict(config))
    for dotted, factor in factors.items():
        if isinstance(factor, bool) or not isinstance(factor, (int, float)):
            raise ValueError(f"nameplate factor of {dotted!r} = {factor!r} is not a number")
        if not (math.isfinite(factor) and factor > 0.0):
            raise ValueError(f"nameplate factor of {dotted!r} = {factor!r} must be > 0")
        *path, last = dotted.split(".")
        node: Any = out
        for part in path:
            node = node.get(part) if isinstance(node, dict) else None
        value = node.get(last) if isinstance(node, dict) else None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"nameplate factor: {dotted!r} is not a number of the configuration")
        node[last] = float(value) * float(factor)
    return out
