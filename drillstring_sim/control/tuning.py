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

Axially (the auto-driller), for segments of area ``A_i = pi (D_o^2 - D_i^2) / 4``:

- static stiffness of the string ``k_s = 1 / sum(L_i / (E A_i))``: hook-load change per metre
  of block travel with the bit on bottom and a stiff hoisting line;
- with the passive compensator in line, its gas spring in series:
  ``k_h = 1 / (1 / k_s + 1 / k_T)`` (the hoisting stiffness; ORACLES.md's 19 878 N/m for the
  Table 4 string includes the rock spring as well, which the tuning leaves out: it is a rock
  parameter, and 70 times stiffer than the string);
- the first axial mode, quarter-wave estimate of a string held at the bit and soft at the top:
  ``T_ax = 4 sum(L_i / c_i)``, ``c = sqrt(E / rho)`` (2.05 s against the FE model's
  1 / 0.5221 Hz = 1.915 s for Table 4 with the compensator, ORACLES.md);
- the string hanging off bottom, its slowest axial mode: on the gas spring the whole string
  bounces, ``T_hang = 2 pi sqrt(M / k_T)`` (M the steel and the mud inside it: 15.7 s for
  Table 4); held by the block, the pendulum estimate of the BHA on the pipe spring,
  ``T_hang = 2 pi sqrt((m_BHA + m_pipe / 3) / k_s)`` (3.0 s for Table 4 against the FE
  model's 1 / 0.32902 Hz = 3.04 s, top fixed and bit free, ORACLES.md). The hook load rings at
  that period after every change of the block's speed.

The drawworks' nameplate (speed and acceleration limits, block travel range) comes from the
configuration's ``drawworks`` section.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ActuatorLimits",
    "AxialProperties",
    "CompensatorProperties",
    "DrawworksProperties",
    "TorsionalProperties",
    "actuator_limits",
    "axial_properties",
    "compensator_properties",
    "drawworks_properties",
    "heave_period_s",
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


@dataclass(frozen=True)
class AxialProperties:
    """What the auto-driller is tuned from (SI units)."""

    string_stiffness_n_m: float  # k_s, whole string, static
    compensator_stiffness_n_m: float | None  # k_T in series, None: no compensator in line
    first_mode_period_s: float  # quarter-wave estimate
    length_m: float
    mass_kg: float = 0.0  # steel and the mud inside it
    hanging_period_s: float = 0.0  # off bottom: on the gas spring, or the BHA on the pipe

    @property
    def hoisting_stiffness_n_m(self) -> float:
        """``k_h``: string and gas spring in series (the string alone without a compensator)."""
        if self.compensator_stiffness_n_m is None:
            return self.string_stiffness_n_m
        return 1.0 / (1.0 / self.string_stiffness_n_m + 1.0 / self.compensator_stiffness_n_m)


@dataclass(frozen=True)
class DrawworksProperties:
    """The drawworks' nameplate: what the block can do (SI units, block velocity up positive)."""

    enabled: bool
    speed_max_m_s: float
    acceleration_max_m_s2: float
    travel_range_m: tuple[float, float]  # block height, 0 = lowest


def axial_properties(config: Mapping[str, Any]) -> AxialProperties:
    """Axial properties of the string (and compensator) of a resolved configuration mapping."""
    try:
        segments = list(config["string"]["segments"])
        materials = config["string"]["materials"]
    except (KeyError, TypeError) as exc:
        raise ValueError(f"configuration has no string.segments/materials ({exc})") from exc
    if not segments:
        raise ValueError("configuration has an empty string.segments")
    try:
        mud = float(config["fluids"]["internal_density_kg_m3"])
        top_mass = float(config["string"].get("top_mass_kg", 0.0))
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"configuration has no fluids.internal_density_kg_m3 ({exc})") from exc
    compliance = 0.0
    travel_time = 0.0
    masses = []
    for i, seg in enumerate(segments):
        try:
            mat = materials[seg["material"]]
            e = float(mat["youngs_modulus_pa"])
            rho = float(mat["density_kg_m3"])
            od, id_ = float(seg["od_m"]), float(seg["id_m"])
            area = math.pi * (od**2 - id_**2) / 4.0
            length = float(seg["length_m"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(
                f"string.segments.{i}: incomplete segment or material ({exc})"
            ) from exc
        compliance += length / (e * area)
        travel_time += length / math.sqrt(e / rho)
        masses.append((rho * area + mud * math.pi * id_**2 / 4.0) * length)
    comp = compensator_properties(config)
    k_s = 1.0 / compliance
    mass = sum(masses) + top_mass
    if comp.enabled:
        hanging = 2.0 * math.pi * math.sqrt(mass / comp.gas_stiffness_n_m)
    else:
        bottom = masses[-1] if len(masses) > 1 else 0.0
        pipe = sum(masses[:-1]) if len(masses) > 1 else masses[0]
        hanging = 2.0 * math.pi * math.sqrt((bottom + pipe / 3.0) / k_s)
    return AxialProperties(
        string_stiffness_n_m=k_s,
        compensator_stiffness_n_m=comp.gas_stiffness_n_m if comp.enabled else None,
        first_mode_period_s=4.0 * travel_time,
        length_m=sum(float(s["length_m"]) for s in segments),
        mass_kg=mass,
        hanging_period_s=hanging,
    )


def drawworks_properties(config: Mapping[str, Any]) -> DrawworksProperties:
    """The drawworks section of a resolved configuration mapping."""
    try:
        dw = config["drawworks"]
        low, high = (float(x) for x in dw["travel_range_m"])
        props = DrawworksProperties(
            enabled=bool(dw["enabled"]),
            speed_max_m_s=float(dw["speed_limit_m_s"]),
            acceleration_max_m_s2=float(dw["acceleration_limit_m_s2"]),
            travel_range_m=(low, high),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"configuration has no complete drawworks section ({exc})") from exc
    if not (props.speed_max_m_s > 0.0 and props.acceleration_max_m_s2 > 0.0 and low < high):
        raise ValueError(f"drawworks section out of range: {props}")
    return props


def heave_period_s(config: Mapping[str, Any]) -> float | None:
    """The sea state's heave period (the MRU's), None when the platform does not heave."""
    try:
        heave = config["platform"]["heave"]
        amplitude, period = float(heave["amplitude_m"]), float(heave["period_s"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"configuration has no platform.heave ({exc})") from exc
    return period if amplitude > 0.0 and period > 0.0 else None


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
