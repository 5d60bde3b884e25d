"""Configuration: YAML loading, validation and look-up of the shipped configuration files.

A configuration is a tree of frozen dataclasses whose attribute names equal the YAML keys
(``docs/architecture.md``, ``docs/config.md``). Every value is checked once, at load: an unknown
key, a missing required key, a wrong type, a value outside its physical range or an inconsistent
combination raises one :class:`ConfigError` that names the dotted key path, the value and the
allowed range or type. Every key has a default equal to ``config/default.yaml`` except
``string.segments`` and ``string.materials``, which describe the string and must be given.

Public API::

    load_config(path | None, overrides=()) -> SimConfig      # None: the shipped default
    load_config_dict(d) -> SimConfig
    to_dict(cfg) -> dict                                      # round-trips through load
    apply_overrides(cfg_or_dict, ["numerics.dt_s=0.002", ...])
    default_config_path() -> Path; cases_dir() -> Path
    schema_markdown() -> str                                  # the text of docs/config.md
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import re
import sys
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, dataclass, field
from pathlib import Path
from typing import Any, Union, overload

import yaml

PACKAGE = "drillstring_sim"
CONFIG_DIR_ENV = "DRILLSTRING_SIM_CONFIG_DIR"

__all__ = [
    "BitRockConfig",
    "CompensatorConfig",
    "ConfigError",
    "Current",
    "DampingConfig",
    "DragZone",
    "DrawworksConfig",
    "Drift",
    "FluidsConfig",
    "Heave",
    "Material",
    "NumericsConfig",
    "PenetrationConfig",
    "PlatformConfig",
    "SeaConfig",
    "Segment",
    "SimConfig",
    "StringConfig",
    "TopDriveConfig",
    "Waves",
    "WellConfig",
    "apply_overrides",
    "cases_dir",
    "config_dir",
    "default_config_path",
    "expand_preset",
    "load_config",
    "load_config_dict",
    "schema_markdown",
    "to_dict",
]


class ConfigError(ValueError):
    """An invalid configuration. ``errors`` holds one message per problem found."""

    def __init__(self, message: str, errors: list[str] | None = None) -> None:
        super().__init__(message)
        self.errors: list[str] = list(errors) if errors else [message]


# --------------------------------------------------------------------------------------------
# Schema helpers: each key carries its unit, meaning and allowed range in the field metadata.


@dataclass(frozen=True)
class Range:
    """A closed, open or half-open interval; None is unbounded."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, x: float) -> bool:
        if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
            return False
        return not (self.hi is not None and (x > self.hi or (self.hi_open and x == self.hi)))

    def __str__(self) -> str:
        left = "-inf" if self.lo is None else _fmt_num(self.lo)
        right = "inf" if self.hi is None else _fmt_num(self.hi)
        lb = "(" if self.lo is None or self.lo_open else "["
        rb = ")" if self.hi is None or self.hi_open else "]"
        return f"{lb}{left}, {right}{rb}"


def _fmt_num(x: float) -> str:
    """Compact number for ranges: 1e-5, 0.05, 20000, 1e8, 6.28319."""
    text = f"{x:.6g}"
    return re.sub(
        r"e([+-])0*(\d)", lambda m: "e" + ("-" if m.group(1) == "-" else "") + m.group(2), text
    )


def key(
    default: Any = MISSING,
    *,
    unit: str = "-",
    doc: str,
    range_: Range | None = None,
    choices: tuple[str, ...] | None = None,
    note: str = "",
    min_items: int = 0,
    factory: Any = MISSING,
) -> Any:
    """A dataclass field with the schema metadata used for validation and docs/config.md."""
    meta = {
        "unit": unit,
        "doc": doc,
        "range": range_,
        "choices": choices,
        "note": note,
        "min_items": min_items,
    }
    if factory is not MISSING:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def _r(
    lo: float | None = None,
    hi: float | None = None,
    *,
    open_lo: bool = False,
    open_hi: bool = False,
) -> Range:
    return Range(lo, hi, open_lo, open_hi)


def _pos(hi: float | None = None) -> Range:
    """(0, hi]: strictly positive."""
    return Range(0.0, hi, lo_open=True)


def _nonneg(hi: float | None = None) -> Range:
    """[0, hi]."""
    return Range(0.0, hi)


_ANGLE = Range(-2.0 * math.pi, 2.0 * math.pi)


# --------------------------------------------------------------------------------------------
# The schema. Attribute names are the YAML keys (docs/architecture.md); defaults equal
# config/default.yaml (the paper's Section 3.3 case with SL = 15 m on Tables 4-6).


@dataclass(frozen=True)
class Segment:
    """One string segment (drill pipe, HWDP, collar/BHA), listed top to bottom."""

    name: str = key(doc="label used in outputs and messages")
    length_m: float = key(unit="m", doc="segment length along the string", range_=_pos(20000.0))
    od_m: float = key(unit="m", doc="outer diameter D_o (Table 4)", range_=_pos(1.0))
    id_m: float = key(
        unit="m", doc="inner diameter D_i (Table 4)", range_=_nonneg(1.0), note="< od_m"
    )
    material: str = key(doc="name of the material", note="a key of string.materials")


@dataclass(frozen=True)
class Material:
    """Elastic material of the string (Table 4)."""

    density_kg_m3: float = key(unit="kg/m^3", doc="material density rho_s", range_=_pos(25000.0))
    youngs_modulus_pa: float = key(unit="Pa", doc="Young's modulus E", range_=_r(1e9, 1e12))
    shear_modulus_pa: float = key(
        unit="Pa", doc="shear modulus G", range_=_r(1e8, 1e12), note="< youngs_modulus_pa"
    )


@dataclass(frozen=True)
class StringConfig:
    segments: tuple[Segment, ...] = key(
        doc="string segments, top to bottom (Table 4: pipe 2500 m, collar 150 m)",
        min_items=1,
        note="sum of length_m > well.water_depth_m",
    )
    materials: dict[str, Material] = key(doc="materials by name", min_items=1)
    top_mass_kg: float = key(
        0.0,
        unit="kg",
        doc="lumped mass m_T at the top node: compensator piston, rod, hook (MODEL_NOTES 2)",
        range_=_nonneg(1e6),
    )


@dataclass(frozen=True)
class WellConfig:
    water_depth_m: float = key(
        1200.0,
        unit="m",
        doc="mudline depth H below the rig floor (= sea level); wellhead node (eq 42, Table 5)",
        range_=_pos(5000.0),
    )
    hole_diameter_m: float = key(
        0.311,
        unit="m",
        doc="borehole diameter below the mudline (bit diameter 2 x 0.1555 m, MODEL_NOTES 1)",
        range_=_pos(2.0),
        note="> every segment od_m",
    )
    wall_friction: float = key(
        0.3, doc="string-wall friction coefficient mu_w (eq 44, Table 6)", range_=_nonneg(2.0)
    )
    contact_stiffness_n_m1_5: float | None = key(
        None,
        unit="N/m^1.5",
        doc="Hertz wall-contact stiffness K_h; null: eq 44 formula per segment",
        range_=_pos(1e14),
    )
    friction_velocity_m_s: float = key(
        0.01,
        unit="m/s",
        doc="slip velocity below which the wall-friction sign is regularised",
        range_=_pos(10.0),
    )
    contact_length_m: float = key(
        10.0,
        unit="m",
        doc="length of string over which K_h acts: a node gets K_h x (its tributary length in "
        "the hole) / contact_length_m, so the wall stiffness per metre does not depend on the "
        "element length (10 m: the paper's point law at 10 m elements)",
        range_=_pos(1000.0),
    )
    inclination_rad: float = key(
        0.0175,
        unit="rad",
        doc="hole inclination below the mudline (1 deg; near-vertical top holes run 0.5-3 deg): "
        "the buoyed weight's component q sin(inclination) pushes the string to the low side",
        range_=_nonneg(0.2),
    )
    inclination_azimuth_rad: float = key(
        0.0,
        unit="rad",
        doc="direction of the low side of the hole from the model x axis",
        range_=_ANGLE,
    )


@dataclass(frozen=True)
class FluidsConfig:
    seawater_density_kg_m3: float = key(
        1025.0, unit="kg/m^3", doc="seawater density rho_w (Table 5)", range_=_r(900.0, 1100.0)
    )
    internal_density_kg_m3: float = key(
        1025.0, unit="kg/m^3", doc="fluid (mud) inside the string rho_fi", range_=_pos(3000.0)
    )
    annulus_density_kg_m3: float = key(
        1025.0,
        unit="kg/m^3",
        doc="fluid outside the string in the hole rho_fo",
        range_=_pos(3000.0),
    )
    gravity_m_s2: float = key(
        9.81, unit="m/s^2", doc="gravitational acceleration g", range_=_r(1.0, 20.0)
    )


@dataclass(frozen=True)
class Current:
    """Ocean current profile (eq A27): wind-driven part to the Ekman depth plus tidal part."""

    enabled: bool = key(True, doc="apply the current load")
    tidal_surface_speed_m_s: float = key(
        0.93, unit="m/s", doc="tidal current at the surface v_d (Table 5)", range_=_nonneg(5.0)
    )
    wind_speed_m_s: float = key(
        15.43, unit="m/s", doc="wind speed v_w (Table 5)", range_=_nonneg(100.0)
    )
    wind_factor: float = key(
        0.03, doc="wind-driven current factor k_w (Table 5)", range_=_nonneg(0.1)
    )
    ekman_depth_m: float = key(
        200.0, unit="m", doc="friction (Ekman) depth M (Table 5)", range_=_pos(2000.0)
    )
    direction_rad: float = key(
        0.0, unit="rad", doc="current heading from the model x axis", range_=_ANGLE
    )


@dataclass(frozen=True)
class Waves:
    """Airy waves (eq A28)."""

    enabled: bool = key(True, doc="apply the wave kinematics")
    height_m: float = key(6.0, unit="m", doc="wave height H_w (Table 5)", range_=_nonneg(40.0))
    period_s: float = key(11.2, unit="s", doc="wave period T_w (Table 5)", range_=_r(1.0, 30.0))
    wavelength_m: float | None = key(
        None,
        unit="m",
        doc="wavelength; null: from dispersion w^2 = g k tanh(k h) (Table 5's 10.2 m is "
        "impossible for 11.2 s, MODEL_NOTES 7)",
        range_=_pos(5000.0),
    )
    direction_rad: float = key(
        0.0, unit="rad", doc="wave heading from the model x axis", range_=_ANGLE
    )


@dataclass(frozen=True)
class DragZone:
    """Morison drag coefficient from the previous zone's depth (or the surface) down to here."""

    to_depth_m: float = key(
        unit="m", doc="lower end of the zone below sea level", range_=_pos(5000.0)
    )
    drag_coefficient: float = key(doc="drag coefficient C_D (Table 5)", range_=_nonneg(5.0))


@dataclass(frozen=True)
class SeaConfig:
    current: Current = key(doc="ocean current", factory=Current)
    waves: Waves = key(doc="waves", factory=Waves)
    drag_zones: tuple[DragZone, ...] = key(
        (DragZone(150.0, 1.2), DragZone(1200.0, 0.7)),
        doc="C_D by depth, top to bottom (Table 5: 1.2 to 150 m, 0.7 below)",
        min_items=1,
        note="to_depth_m strictly ascending; last >= well.water_depth_m",
    )
    inertia_coefficient: float = key(
        2.0,
        doc="Morison inertia coefficient C_M (eq 43, Table 5); added mass C_M - 1",
        range_=_r(1.0, 5.0),
    )
    hole_added_mass_coefficient: float = key(
        1.0,
        doc="added-mass coefficient C_a below the mudline (MODEL_NOTES 2)",
        range_=_nonneg(5.0),
    )


@dataclass(frozen=True)
class Heave:
    """Platform heave h_s*sin(2*pi*t/T + phase), up positive (eq 41)."""

    amplitude_m: float = key(0.5, unit="m", doc="heave amplitude h_s", range_=_nonneg(20.0))
    period_s: float = key(11.2, unit="s", doc="heave period", range_=_r(1.0, 100.0))
    phase_rad: float = key(0.0, unit="rad", doc="heave phase", range_=_ANGLE)


@dataclass(frozen=True)
class Drift:
    """Platform slow drift S0 + SL*sin(2*pi*t/TL - alpha_L) (eq 40)."""

    mean_m: float = key(20.0, unit="m", doc="mean offset S0", range_=_r(-1000.0, 1000.0))
    amplitude_m: float = key(15.0, unit="m", doc="drift amplitude SL", range_=_nonneg(1000.0))
    period_s: float = key(80.0, unit="s", doc="drift period TL", range_=_r(1.0, 100000.0))
    phase_rad: float = key(
        math.pi / 2,
        unit="rad",
        doc="phase alpha_L, subtracted; pi/2 starts at S0 - SL with zero velocity",
        range_=_ANGLE,
    )
    direction_rad: float = key(
        0.0,
        unit="rad",
        doc="drift heading theta_d from the model x axis (eq 39)",
        range_=_ANGLE,
    )


@dataclass(frozen=True)
class PlatformConfig:
    heave: Heave = key(doc="platform heave", factory=Heave)
    drift: Drift = key(doc="platform slow drift", factory=Drift)


@dataclass(frozen=True)
class CompensatorConfig:
    """Passive heave compensator at the top (eq A25 corrected, MODEL_NOTES 6)."""

    enabled: bool = key(True, doc="true: compensator; false: top follows the platform heave")
    piston_area_m2: float = key(
        0.24, unit="m^2", doc="piston area A_c (Table 4)", range_=_pos(10.0)
    )
    initial_pressure_pa: float = key(
        3.25e6, unit="Pa", doc="initial gas pressure P0 (Table 4)", range_=_pos(1e8)
    )
    gas_volume_m3: float = key(
        10.5, unit="m^3", doc="total gas volume V0 (Table 4)", range_=_pos(1000.0)
    )
    heat_capacity_ratio: float = key(
        1.2, doc="polytropic exponent a (Table 4)", range_=_r(1.0, 1.67)
    )
    damping_coefficient: float = key(
        2860.0, unit="N (s/m)^alpha", doc="damper coefficient B (eq A25)", range_=_nonneg(1e8)
    )
    damping_exponent: float = key(
        0.52, doc="damper exponent alpha (eq A25)", range_=_r(0.0, 2.0, open_lo=True)
    )
    velocity_regularisation_m_s: float = key(
        0.001,
        unit="m/s",
        doc="stroke speed below which the damper law is linearised",
        range_=_pos(1.0),
    )
    stroke_limits_m: tuple[float, float] | None = key(
        (-3.8, 3.8),
        unit="m",
        doc="end stops [min, max] of the stroke (z down), a 25 ft (7.6 m) compensator; the "
        "paper gives none (its cases stay within +/-2 m); null: unlimited",
        range_=_r(-50.0, 50.0),
        note="min < 0 < max",
    )
    end_stop_stiffness_n_m: float = key(
        1.0e7, unit="N/m", doc="stiffness of the end stops", range_=_pos(1e12)
    )


@dataclass(frozen=True)
class TopDriveConfig:
    mode: str = key(
        "prescribed",
        doc="prescribed: top speed imposed (the paper); pi: inertia + PI speed controller",
        choices=("prescribed", "pi"),
    )
    rotary_speed_rad_s: float = key(
        5.0, unit="rad/s", doc="rotary speed command Omega (Table 4)", range_=_nonneg(50.0)
    )
    ramp_time_s: float = key(
        0.0,
        unit="s",
        doc="linear ramp to the rotary speed; 0: step at t = 0 (the paper)",
        range_=_nonneg(3600.0),
    )
    inertia_kg_m2: float = key(
        500.0, unit="kg m^2", doc="top-drive inertia (pi mode)", range_=_pos(1e5)
    )
    kp_nm_s_rad: float = key(
        20000.0, unit="N m s/rad", doc="proportional gain (pi mode)", range_=_nonneg(1e8)
    )
    ki_nm_rad: float = key(
        5000.0, unit="N m/rad", doc="integral gain (pi mode)", range_=_nonneg(1e8)
    )
    torque_limit_nm: float = key(
        60000.0, unit="N m", doc="motor torque limit (pi mode)", range_=_pos(1e6)
    )


@dataclass(frozen=True)
class PenetrationConfig:
    """How the rock surface under the bit moves (issue 19, docs/model.md "Drilling ahead")."""

    model: str = key(
        "none",
        doc="none: the rock surface stays (the paper, A30); detournay: the rate-independent "
        "cutting law ROP = omega (W_b - W_f)+ / (2 pi a S) (Detournay & Defourny 1992)",
        choices=("none", "detournay"),
    )
    drilling_strength_pa: float = key(
        5.0e7,
        unit="Pa",
        doc="drilling strength S = zeta epsilon, axial cutting force per cut area (DrillPyze "
        "default; docs/model.md)",
        range_=_pos(1e10),
    )
    contact_wob_n: float = key(
        0.0,
        unit="N",
        doc="contact (wear-flat) force W_f the bit carries without cutting; 0: a sharp bit",
        range_=_nonneg(1e7),
    )


@dataclass(frozen=True)
class BitRockConfig:
    """Bit-rock interaction (eq 45, A29-A30 corrected, MODEL_NOTES 9)."""

    wob_static_n: float = key(
        80000.0, unit="N", doc="static weight on bit W_b0 (Table 6)", range_=_nonneg(1e6)
    )
    rock_stiffness_n_m: float = key(
        2.0e7, unit="N/m", doc="rock contact stiffness k_c", range_=_pos(1e11)
    )
    bit_radius_m: float = key(0.1555, unit="m", doc="bit radius R_b (Table 4)", range_=_pos(0.5))
    static_friction: float = key(0.8, doc="static friction mu_s (Table 6)", range_=_nonneg(2.0))
    coulomb_friction: float = key(
        0.5,
        doc="Coulomb friction mu_c (Table 6)",
        range_=_nonneg(2.0),
        note="<= static_friction",
    )
    decay_s_rad: float = key(
        0.9, unit="s/rad", doc="friction decay gamma (Table 6)", range_=_nonneg(100.0)
    )
    stick_velocity_rad_s: float = key(
        1.0e-6, unit="rad/s", doc="stick band V_d (Table 6, printed as m/s)", range_=_pos(1.0)
    )
    penetration: PenetrationConfig = key(
        doc="rock surface under the bit: fixed or drilled", factory=PenetrationConfig
    )


@dataclass(frozen=True)
class DrawworksConfig:
    """The drawworks: the block as a speed-controlled drive (issue 19, model/drawworks.py)."""

    enabled: bool = key(
        False, doc="true: the top hangs from a moving block; false: the paper's fixed top"
    )
    block_velocity_m_s: float = key(
        0.0,
        unit="m/s",
        doc="embedded block velocity command, up positive (until a controller commands)",
        range_=_r(-10.0, 10.0),
        note="within speed_limit_m_s",
    )
    speed_limit_m_s: float = key(
        1.0, unit="m/s", doc="block speed limit of the drive", range_=_pos(10.0)
    )
    acceleration_limit_m_s2: float = key(
        0.5, unit="m/s^2", doc="block acceleration limit of the drive", range_=_pos(100.0)
    )
    travel_range_m: tuple[float, float] = key(
        (0.0, 30.0),
        unit="m",
        doc="block travel [lowest, highest]: a stand; its ends stop the block",
        range_=_r(-100.0, 100.0),
        note="lowest < highest",
    )
    initial_position_m: float = key(
        28.0,
        unit="m",
        doc="block height at the static state (room above it to pick up off bottom)",
        range_=_r(-100.0, 100.0),
        note="within travel_range_m",
    )


@dataclass(frozen=True)
class DampingConfig:
    """Rayleigh damping per direction (eqs 34-37, MODEL_NOTES 4)."""

    ratio: float = key(0.03, doc="damping ratio xi0 (eq 35)", range_=_r(0.0, 1.0, open_hi=True))
    mode_i: int = key(1, doc="lower mode i of the Rayleigh fit", range_=_r(1, 1000))
    mode_j: int = key(
        10, doc="upper mode j of the Rayleigh fit", range_=_r(1, 1000), note="> mode_i"
    )
    coupling_damping: bool = key(True, doc="damping on the coupling tangent blocks (eq 36b)")
    torsion_reference: str = key(
        "absolute",
        doc="torsional mass-proportional damping on the absolute spin rate or relative to the "
        "rotary speed",
        choices=("absolute", "relative"),
    )


# numerics.preset: named numerics for users who trade accuracy for speed, chosen with
# `drillstring-sim bench --accuracy` (README "Performance", docs/config.md "Presets"). A preset
# sets exactly these keys; every other key keeps its own value or default.
PRESET_KEYS: tuple[str, ...] = ("dt_s", "element_length_m")
NUMERICS_PRESETS: dict[str, dict[str, float]] = {
    # the defaults of config/default.yaml: the numerics every validation figure is made with
    "reference": {"dt_s": 0.001, "element_length_m": 10.0},
    # the fastest grid point with every Section 3.3 metric (the four and the others) within 1 %
    # of 0.5 ms / 5 m (bench --accuracy, 2026-12-19: 2.4x the reference's speed)
    "fast": {"dt_s": 0.005, "element_length_m": 10.0},
    # within 1 % too, outputs up to 500 Hz (1.5x); a 1 kHz node needs dt = 1 ms: `reference`
    # (20 m elements at 1 ms miss the stick-slip frequency by one cycle in 120 s, 7.7 %)
    "hil": {"dt_s": 0.002, "element_length_m": 10.0},
}


@dataclass(frozen=True)
class NumericsConfig:
    preset: str | None = key(
        None,
        doc='named numerics: sets dt_s and element_length_m (docs/config.md "Presets"); keys '
        "written in the same file, or in the same --set list, win over it; null: none",
        choices=tuple(NUMERICS_PRESETS),
    )
    dt_s: float = key(
        0.001,
        unit="s",
        doc="time step (Newmark average acceleration)",
        range_=_r(1e-5, 0.05, open_lo=True),
    )
    element_length_m: float = key(
        10.0, unit="m", doc="target finite-element length", range_=_r(0.5, 500.0)
    )
    coupling: str = key(
        "two_way",
        doc="two_way: exact gradient (reference); i1, i2: one-way (section 2.4); linear: xi = 0",
        choices=("two_way", "i1", "i2", "linear"),
    )
    newton_tolerance: float = key(
        1.0e-8, doc="relative residual at which Newton stops", range_=_pos(1e-2)
    )
    max_newton_iterations: int = key(
        25,
        doc="Newton iterations per step before the step is re-solved (refresh, subdivision)",
        range_=_r(1, 1000),
    )
    max_step_subdivision_levels: int = key(
        6,
        doc="a step that does not converge is re-solved in 2, 4, ... 2**levels substeps "
        "before SolverError",
        range_=_r(0, 12),
    )
    refresh_interval_s: float = key(
        0.05,
        unit="s",
        doc="period of the tangent / coupling-damping refresh",
        range_=_pos(10.0),
    )
    static_tolerance: float = key(
        1.0e-6, doc="relative residual of the static equilibrium (eq 46)", range_=_pos(1e-2)
    )
    output_period_s: float = key(
        0.01,
        unit="s",
        doc="period of the outputs (one Simulator.advance)",
        range_=_pos(10.0),
        note="a multiple of dt_s",
    )
    record_length_s: float = key(
        240.0,
        unit="s",
        doc="length of an offline run",
        range_=_pos(1e6),
        note=">= output_period_s",
    )
    initial_state: str = key(
        "static",
        doc="static: eq 46 equilibrium, rotary starts at t = 0; steady_rotation: pre-twisted",
        choices=("static", "steady_rotation"),
    )
    monitor_depth_m: float = key(
        1250.0,
        unit="m",
        doc="depth of the second torsion output point",
        range_=_nonneg(20000.0),
        note="<= string length",
    )
    newmark_gamma: float = key(
        0.5,
        doc="Newmark gamma, beta = (gamma + 1/2)^2/4: 0.5 is the average acceleration method "
        "(no numerical damping, MODEL_NOTES 5); larger values damp the highest frequencies",
        range_=_r(0.5, 0.7),
    )


@dataclass(frozen=True)
class InputsConfig:
    """Controller inputs: reconstruction between messages, slew limits and physical ranges
    (model/inputs.py, docs/model.md "Inputs from a controller")."""

    hold_max_s: float = key(
        0.5,
        unit="s",
        doc="longest interval over which a new input sample is interpolated (first-order hold)",
        range_=_r(0.001, 10.0),
    )
    heave_limit_m: float = key(
        3.0,
        unit="m",
        doc="physical range of the platform heave |h| (6 m double amplitude, beyond the usual "
        "drilling limit of a 7.6 m stroke compensator); also bounds platform.heave.amplitude_m",
        range_=_pos(20.0),
    )
    heave_speed_limit_m_s: float = key(
        3.0, unit="m/s", doc="slew limit: vessel heave speed", range_=_pos(20.0)
    )
    heave_acceleration_limit_m_s2: float = key(
        3.0, unit="m/s^2", doc="slew limit: vessel heave acceleration", range_=_pos(20.0)
    )
    drift_limit_fraction_of_depth: float = key(
        0.1,
        doc="physical range of the drift |x|, |y| as a fraction of well.water_depth_m "
        "(a riserless rig's watch circle); also bounds platform.drift",
        range_=_pos(1.0),
    )
    drift_speed_limit_m_s: float = key(
        3.0, unit="m/s", doc="slew limit: drift speed of the vessel", range_=_pos(20.0)
    )
    drift_acceleration_limit_m_s2: float = key(
        0.5, unit="m/s^2", doc="slew limit: drift acceleration of the vessel", range_=_pos(10.0)
    )
    rotary_speed_limit_rad_s: float = key(
        25.0,
        unit="rad/s",
        doc="physical range of the rotary speed (25 rad/s = 239 rpm, a top drive's top speed)",
        range_=_pos(100.0),
    )
    rotary_acceleration_limit_rad_s2: float = key(
        3.0,
        unit="rad/s^2",
        doc="slew limit: top-drive acceleration of a commanded rotary speed",
        range_=_pos(1000.0),
    )
    compensator_force_limit_n: float = key(
        5.0e5,
        unit="N",
        doc="physical range of the active compensator force |F|",
        range_=_pos(1e7),
    )
    compensator_force_rate_limit_n_s: float = key(
        1.0e6,
        unit="N/s",
        doc="slew limit: rate of the active compensator force",
        range_=_pos(1e9),
    )
    plausible_stroke_m: float = key(
        3.8,
        unit="m",
        doc="half stroke of a real compensator (25 ft total): larger steady strokes of a force "
        "command, and larger strokes in a run, are warned about once",
        range_=_pos(50.0),
    )


@dataclass(frozen=True)
class SimConfig:
    """A complete simulation configuration."""

    string: StringConfig = key(doc="the drill string")
    well: WellConfig = key(doc="water depth and the hole", factory=WellConfig)
    fluids: FluidsConfig = key(doc="fluid densities and gravity", factory=FluidsConfig)
    sea: SeaConfig = key(doc="current, waves, Morison coefficients", factory=SeaConfig)
    platform: PlatformConfig = key(doc="platform motion", factory=PlatformConfig)
    compensator: CompensatorConfig = key(doc="heave compensator", factory=CompensatorConfig)
    top_drive: TopDriveConfig = key(doc="rotary / top drive", factory=TopDriveConfig)
    bit_rock: BitRockConfig = key(doc="bit-rock interaction", factory=BitRockConfig)
    drawworks: DrawworksConfig = key(doc="drawworks and block", factory=DrawworksConfig)
    damping: DampingConfig = key(doc="structural damping", factory=DampingConfig)
    numerics: NumericsConfig = key(doc="time stepping and solver", factory=NumericsConfig)
    inputs: InputsConfig = key(
        doc="controller inputs: reconstruction, slew limits, ranges", factory=InputsConfig
    )


# --------------------------------------------------------------------------------------------
# Building and checking


_NONE_TYPE = type(None)


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _is_optional(tp: Any) -> tuple[bool, Any]:
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not _NONE_TYPE]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return True, args[0]
    return False, tp


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _type_name(tp: Any, meta: Mapping[str, Any] | None = None) -> str:
    optional, inner = _is_optional(tp)
    if optional:
        return f"{_type_name(inner, meta)} or null"
    if meta and meta.get("choices"):
        return "one of " + ", ".join(meta["choices"])
    if dataclasses.is_dataclass(tp):
        return "mapping"
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_name(args[0])}"
        return "[" + ", ".join(_type_name(a) for a in args) + "]"
    if origin is dict:
        return f"mapping of name to {_type_name(typing.get_args(tp)[1])}"
    return {float: "number", int: "integer", bool: "boolean", str: "string"}.get(tp, str(tp))


class _Checker:
    """Walks raw YAML data against the dataclass schema, collecting every error."""

    def __init__(self) -> None:
        self.errors: list[str] = []

    def error(self, path: str, message: str) -> None:
        self.errors.append(f"{path}: {message}")

    def convert(self, value: Any, tp: Any, path: str, meta: Mapping[str, Any]) -> Any:
        optional, inner = _is_optional(tp)
        if value is None:
            if optional:
                return None
            self.error(path, f"null is not allowed; expected {_type_name(tp, meta)}")
            return None
        tp = inner
        unit = meta.get("unit", "-")
        unit_text = "" if unit in ("-", "") else f" {unit}"
        in_unit = "" if unit in ("-", "") else f" in {unit}"
        if dataclasses.is_dataclass(tp):
            return self.build(tp, value, path)
        origin = typing.get_origin(tp)
        if origin is tuple:
            return self._sequence(value, tp, path, meta)
        if origin is dict:
            return self._mapping(value, tp, path, meta)
        if tp is bool:
            if not isinstance(value, bool):
                self.error(
                    path,
                    f"{_show(value)} has type {type(value).__name__}; "
                    "expected boolean (true or false)",
                )
                return None
            return value
        if tp is str:
            if not isinstance(value, str) or not value:
                self.error(
                    path,
                    f"{_show(value)} has type {type(value).__name__}; "
                    "expected a non-empty string"
                    + (f" (one of {', '.join(meta['choices'])})" if meta.get("choices") else ""),
                )
                return None
            choices = meta.get("choices")
            if choices and value not in choices:
                self.error(path, f"{_show(value)} is not allowed; allowed: {', '.join(choices)}")
                return None
            return value
        if tp in (float, int):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                self.error(
                    path,
                    f"{_show(value)} has type {type(value).__name__}; "
                    f"expected {_type_name(tp)}{in_unit}",
                )
                return None
            if tp is int and not isinstance(value, int):
                self.error(path, f"{_show(value)} is not an integer; expected integer")
                return None
            if not math.isfinite(value):
                self.error(
                    path,
                    f"{_show(value)} is not finite; expected a finite {_type_name(tp)}{in_unit}",
                )
                return None
            rng: Range | None = meta.get("range")
            if rng is not None and not rng.contains(value):
                self.error(path, f"{_show(value)} is out of range; allowed {rng}{unit_text}")
                return None
            return float(value) if tp is float else int(value)
        raise TypeError(f"unsupported schema type {tp!r} at {path}")  # a bug in the schema

    def _sequence(self, value: Any, tp: Any, path: str, meta: Mapping[str, Any]) -> Any:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            self.error(
                path, f"{_show(value)} has type {type(value).__name__}; expected {_type_name(tp)}"
            )
            return None
        if len(args) == 2 and args[1] is Ellipsis:
            if len(value) < meta.get("min_items", 0):
                self.error(
                    path,
                    f"{_show(value)} has {len(value)} entries; "
                    f"expected at least {meta['min_items']}",
                )
                return None
            item_meta = {} if dataclasses.is_dataclass(args[0]) else meta
            return tuple(
                self.convert(v, args[0], f"{path}.{i}", item_meta) for i, v in enumerate(value)
            )
        if len(value) != len(args):
            self.error(path, f"{_show(value)} has {len(value)} entries; expected {_type_name(tp)}")
            return None
        return tuple(
            self.convert(v, a, f"{path}.{i}", meta)
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )

    def _mapping(self, value: Any, tp: Any, path: str, meta: Mapping[str, Any]) -> Any:
        _, item_tp = typing.get_args(tp)
        if not isinstance(value, Mapping):
            self.error(
                path, f"{_show(value)} has type {type(value).__name__}; expected {_type_name(tp)}"
            )
            return None
        if len(value) < meta.get("min_items", 0):
            self.error(path, f"has {len(value)} entries; expected at least {meta['min_items']}")
            return None
        out: dict[str, Any] = {}
        for name, item in value.items():
            if not isinstance(name, str) or not name:
                self.error(f"{path}.{name}", "names must be non-empty strings")
                continue
            out[name] = self.convert(item, item_tp, f"{path}.{name}", {})
        return out

    def build(self, cls: Any, value: Any, path: str) -> Any:
        where = path or "top level"
        if not isinstance(value, Mapping):
            self.error(
                where,
                f"{_show(value)} has type {type(value).__name__}; "
                f"expected a mapping with keys {', '.join(_field_names(cls))}",
            )
            return None
        hints = _hints(cls)
        names = _field_names(cls)
        for k, v in value.items():
            if k not in names:
                self.error(
                    _join(path, str(k)),
                    f"unknown key (value {_show(v)}); allowed keys here: {', '.join(names)}",
                )
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            sub = _join(path, f.name)
            if f.name not in value:
                if f.default is MISSING and f.default_factory is MISSING:
                    self.error(
                        sub, f"missing required key ({_type_name(hints[f.name], f.metadata)})"
                    )
                continue
            kwargs[f.name] = self.convert(value[f.name], hints[f.name], sub, f.metadata)
        if self.errors:
            return None
        return cls(**kwargs)


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _field_names(cls: Any) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _cross_checks(cfg: SimConfig) -> list[str]:
    """Constraints between keys, checked once every key is valid on its own."""
    errors: list[str] = []
    s = cfg.string
    for i, seg in enumerate(s.segments):
        p = f"string.segments.{i}"
        if not seg.id_m < seg.od_m:
            errors.append(
                f"{p}.id_m: {seg.id_m!r} must be smaller than od_m = {seg.od_m!r}; "
                f"allowed [0, {seg.od_m!r})"
            )
        if seg.material not in s.materials:
            errors.append(
                f"{p}.material: {seg.material!r} is not defined; allowed: "
                f"{', '.join(s.materials)} (keys of string.materials)"
            )
        if not seg.od_m < cfg.well.hole_diameter_m:
            errors.append(
                f"well.hole_diameter_m: {cfg.well.hole_diameter_m!r} must exceed every "
                f"segment od_m; {p}.od_m = {seg.od_m!r}"
            )
    for name, mat in s.materials.items():
        if not mat.shear_modulus_pa < mat.youngs_modulus_pa:
            errors.append(
                f"string.materials.{name}.shear_modulus_pa: "
                f"{mat.shear_modulus_pa!r} must be smaller than youngs_modulus_pa = "
                f"{mat.youngs_modulus_pa!r}"
            )
    total = sum(seg.length_m for seg in s.segments)
    if not total > cfg.well.water_depth_m:
        errors.append(
            f"well.water_depth_m: {cfg.well.water_depth_m!r} must be smaller than the "
            f"string length (sum of string.segments.*.length_m = {total!r})"
        )
    zones = cfg.sea.drag_zones
    for i in range(1, len(zones)):
        if not zones[i].to_depth_m > zones[i - 1].to_depth_m:
            errors.append(
                f"sea.drag_zones.{i}.to_depth_m: {zones[i].to_depth_m!r} must exceed "
                f"the previous zone's {zones[i - 1].to_depth_m!r} (ascending)"
            )
    if zones[-1].to_depth_m < cfg.well.water_depth_m:
        errors.append(
            f"sea.drag_zones.{len(zones) - 1}.to_depth_m: {zones[-1].to_depth_m!r} "
            f"must be >= well.water_depth_m = {cfg.well.water_depth_m!r} (zones must "
            "cover the water depth)"
        )
    lim = cfg.compensator.stroke_limits_m
    if lim is not None and not lim[0] < 0.0 < lim[1]:
        errors.append(f"compensator.stroke_limits_m: {list(lim)!r} must satisfy min < 0 < max")
    br = cfg.bit_rock
    if br.coulomb_friction > br.static_friction:
        errors.append(
            f"bit_rock.coulomb_friction: {br.coulomb_friction!r} must be <= "
            f"static_friction = {br.static_friction!r}"
        )
    dw = cfg.drawworks
    lo, hi = dw.travel_range_m
    if not lo < hi:
        errors.append(
            f"drawworks.travel_range_m: {list(dw.travel_range_m)!r} must satisfy lowest < highest"
        )
    elif not lo <= dw.initial_position_m <= hi:
        errors.append(
            f"drawworks.initial_position_m: {dw.initial_position_m!r} is outside "
            f"drawworks.travel_range_m; allowed [{lo!r}, {hi!r}]"
        )
    if dw.block_velocity_m_s != 0.0 and not dw.enabled:
        errors.append(
            f"drawworks.block_velocity_m_s: {dw.block_velocity_m_s!r} has no effect: "
            "drawworks.enabled is false (the paper's fixed top); enable the drawworks or "
            "remove the velocity"
        )
    if abs(dw.block_velocity_m_s) > dw.speed_limit_m_s:
        errors.append(
            f"drawworks.block_velocity_m_s: {dw.block_velocity_m_s!r} is beyond "
            f"drawworks.speed_limit_m_s = {dw.speed_limit_m_s!r}; allowed "
            f"[{-dw.speed_limit_m_s!r}, {dw.speed_limit_m_s!r}]"
        )
    d = cfg.damping
    if not d.mode_j > d.mode_i:
        errors.append(f"damping.mode_j: {d.mode_j!r} must exceed mode_i = {d.mode_i!r}")
    n = cfg.numerics
    if n.preset is not None:
        # the keys in which the preset differs from the default numerics (``reference``): it
        # has no effect when every one of them is set explicitly to another value
        preset = {
            k: v
            for k, v in NUMERICS_PRESETS[n.preset].items()
            if v != NUMERICS_PRESETS["reference"][k]
        }
        if preset and all(getattr(n, k) != v for k, v in preset.items()):
            given = ", ".join(f"numerics.{k} = {getattr(n, k)!r}" for k in preset)
            wanted = ", ".join(f"{k} {v!r}" for k, v in preset.items())
            errors.append(
                f"numerics.preset: {n.preset!r} has no effect: {given} are set explicitly and "
                f"win over it; remove them to get the preset's {wanted}, or remove the preset"
            )
    ratio = n.output_period_s / n.dt_s
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > 1e-9 * ratio:
        errors.append(
            f"numerics.output_period_s: {n.output_period_s!r} must be a whole multiple "
            f"(>= 1) of numerics.dt_s = {n.dt_s!r} (ratio {ratio!r})"
        )
    if n.record_length_s < n.output_period_s:
        errors.append(
            f"numerics.record_length_s: {n.record_length_s!r} must be >= "
            f"output_period_s = {n.output_period_s!r}"
        )
    errors += _input_checks(cfg)
    if n.monitor_depth_m > total:
        errors.append(
            f"numerics.monitor_depth_m: {n.monitor_depth_m!r} is below the bit; "
            f"allowed [0, {total!r}] (string length)"
        )
    return errors


def _input_checks(cfg: SimConfig) -> list[str]:
    """The embedded platform motion and rotary speed within the physical ranges and slew
    limits of ``inputs`` (the same limits a controller's inputs are held to)."""
    ip = cfg.inputs
    hv = cfg.platform.heave
    w = 2.0 * math.pi / hv.period_s
    dr = cfg.platform.drift
    wd = 2.0 * math.pi / dr.period_s
    drift_lim = ip.drift_limit_fraction_of_depth * cfg.well.water_depth_m
    rot = cfg.top_drive.rotary_speed_rad_s
    # (key, value, what it gives, unit, limit key, limit, largest allowed value of the key)
    checks = [
        ("platform.heave.amplitude_m", hv.amplitude_m, hv.amplitude_m, "m",
         "inputs.heave_limit_m", ip.heave_limit_m, ip.heave_limit_m),
        ("platform.heave.amplitude_m", hv.amplitude_m, w * hv.amplitude_m, "m/s",
         "inputs.heave_speed_limit_m_s", ip.heave_speed_limit_m_s, ip.heave_speed_limit_m_s / w),
        ("platform.heave.amplitude_m", hv.amplitude_m, w * w * hv.amplitude_m, "m/s^2",
         "inputs.heave_acceleration_limit_m_s2", ip.heave_acceleration_limit_m_s2,
         ip.heave_acceleration_limit_m_s2 / (w * w)),
        ("platform.drift.amplitude_m", dr.amplitude_m, abs(dr.mean_m) + dr.amplitude_m, "m",
         "inputs.drift_limit_fraction_of_depth x well.water_depth_m", drift_lim,
         drift_lim - abs(dr.mean_m)),
        ("platform.drift.amplitude_m", dr.amplitude_m, wd * dr.amplitude_m, "m/s",
         "inputs.drift_speed_limit_m_s", ip.drift_speed_limit_m_s, ip.drift_speed_limit_m_s / wd),
        ("platform.drift.amplitude_m", dr.amplitude_m, wd * wd * dr.amplitude_m, "m/s^2",
         "inputs.drift_acceleration_limit_m_s2", ip.drift_acceleration_limit_m_s2,
         ip.drift_acceleration_limit_m_s2 / (wd * wd)),
        ("top_drive.rotary_speed_rad_s", rot, abs(rot), "rad/s",
         "inputs.rotary_speed_limit_rad_s", ip.rotary_speed_limit_rad_s,
         ip.rotary_speed_limit_rad_s),
    ]  # fmt: skip
    labels = {"m": "reaches", "m/s": "needs a speed of", "m/s^2": "needs an acceleration of"}
    errors: list[str] = []
    for path, value, derived, unit, limit_key, limit, allowed in checks:
        if derived > limit * (1.0 + 1e-12):
            key_unit = "rad/s" if path.startswith("top_drive") else "m"
            lo = -allowed if path.startswith("top_drive") else 0.0
            errors.append(
                f"{path}: {value!r} {labels.get(unit, 'reaches')} {derived:.4g} {unit}, beyond "
                f"{limit_key} = {limit:.4g} {unit}; allowed [{lo:.4g}, {max(allowed, 0.0):.4g}] "
                f"{key_unit} here"
            )
    return errors


def expand_preset(d: Mapping[str, Any], explicit: Iterable[str] | None = None) -> dict[str, Any]:
    """``d`` with ``numerics.preset`` written out: each key the preset sets
    (:data:`NUMERICS_PRESETS`) that is not in ``explicit`` takes the preset's value.

    ``explicit`` None: the keys written in ``d["numerics"]`` (a single file: its own keys win
    over its preset). An unknown or mistyped preset is left for the validation to report.
    """
    out = dict(d)
    numerics = out.get("numerics")
    if not isinstance(numerics, Mapping):
        return out
    name = numerics.get("preset")
    if not isinstance(name, str) or name not in NUMERICS_PRESETS:
        return out
    keep = set(numerics) if explicit is None else set(explicit)
    out["numerics"] = dict(numerics)
    for k, v in NUMERICS_PRESETS[name].items():
        if k not in keep:
            out["numerics"][k] = v
    return out


def _override_numerics_keys(overrides: Iterable[str]) -> set[str]:
    """The ``numerics`` keys a list of overrides sets."""
    keys: set[str] = set()
    for item in overrides:
        parts, value = _split_override(item)
        if parts[0] != "numerics":
            continue
        if len(parts) == 1 and isinstance(value, Mapping):
            keys.update(str(k) for k in value)
        elif len(parts) >= 2:
            keys.add(parts[1])
    return keys


def _layered(base: Mapping[str, Any], overrides: list[str]) -> dict[str, Any]:
    """``base`` (one layer: its preset, then its own keys) under ``overrides`` (the next layer:
    a preset named there replaces every preset key the overrides do not set themselves)."""
    raw = _apply_to_dict(expand_preset(base), overrides)
    keys = _override_numerics_keys(overrides)
    if "preset" in keys:
        raw = expand_preset(raw, explicit=keys)
    return raw


def load_config_dict(d: Mapping[str, Any]) -> SimConfig:
    """Validate a raw mapping (as parsed from YAML) and build a :class:`SimConfig`.

    A ``numerics.preset`` is written out first (:func:`expand_preset`: keys of ``d`` win).
    """
    checker = _Checker()
    cfg = checker.build(SimConfig, expand_preset(d), "")
    if checker.errors:
        raise _error(checker.errors)
    errors = _cross_checks(cfg)
    if errors:
        raise _error(errors)
    return cfg


def _error(errors: list[str], prefix: str = "") -> ConfigError:
    if len(errors) == 1:
        return ConfigError(prefix + errors[0], errors)
    lines = "\n  ".join(errors)
    return ConfigError(f"{prefix}{len(errors)} configuration errors:\n  {lines}", errors)


# --------------------------------------------------------------------------------------------
# YAML


class _Loader(yaml.SafeLoader):
    """Safe loader that reads YAML 1.2 floats such as ``2e7`` and rejects duplicate keys."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _construct_mapping(loader: _Loader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        k = loader.construct_object(key_node, deep=deep)
        if k in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {k!r}", key_node.start_mark
            )
        seen.add(k)
    return loader.construct_mapping(node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def parse_yaml(text: str, source: str = "<string>") -> Any:
    """Parse YAML text with the configuration loader; errors become ConfigError."""
    try:
        return yaml.load(text, Loader=_Loader)  # _Loader is a SafeLoader
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: invalid YAML: {exc}") from exc


def read_config_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a configuration file into a raw mapping (no validation)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read configuration file: {exc}") from exc
    data = parse_yaml(text, str(p))
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(
            f"{p}: the top level must be a mapping of sections, not {type(data).__name__}"
        )
    return data


# --------------------------------------------------------------------------------------------
# Overrides


def _split_override(item: str) -> tuple[list[str], Any]:
    if "=" not in item:
        raise ConfigError(f"override {item!r}: expected dotted.key=value")
    path, text = item.split("=", 1)
    parts = path.strip().split(".")
    if not all(parts):
        raise ConfigError(f"override {item!r}: empty key in the dotted path {path!r}")
    return parts, parse_yaml(text, f"override {item!r}")


def _apply_to_dict(d: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    out = copy.deepcopy(d)
    for item in overrides:
        parts, value = _split_override(item)
        node: Any = out
        for depth, part in enumerate(parts):
            last = depth == len(parts) - 1
            where = ".".join(parts[: depth + 1])
            if isinstance(node, list):
                try:
                    index = int(part)
                except ValueError:
                    raise ConfigError(
                        f"override {item!r}: {where}: {part!r} is not a list index"
                    ) from None
                if not -len(node) <= index < len(node):
                    raise ConfigError(
                        f"override {item!r}: {where}: index {index} out of range; "
                        f"the list has {len(node)} entries"
                    ) from None
                if last:
                    node[index] = value
                else:
                    node = node[index]
            elif isinstance(node, dict):
                if last:
                    node[part] = value
                else:
                    if node.get(part) is None:
                        node[part] = {}
                    node = node[part]
            else:
                raise ConfigError(
                    f"override {item!r}: {'.'.join(parts[:depth])} is a value, "
                    "not a section or list"
                )
    return out


@overload
def apply_overrides(cfg: SimConfig, overrides: Iterable[str]) -> SimConfig: ...
@overload
def apply_overrides(cfg: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]: ...
def apply_overrides(cfg: SimConfig | dict[str, Any], overrides: Iterable[str]) -> Any:
    """Apply ``dotted.key=value`` overrides (values parsed as YAML).

    Given a SimConfig, returns a new, validated SimConfig; given a raw mapping, returns a new
    raw mapping (validated later by :func:`load_config_dict`). List entries are addressed by
    index: ``string.segments.0.length_m=2000``. The overrides are a layer above ``cfg``: a
    ``numerics.preset=...`` among them replaces the preset keys of ``cfg`` except those the
    overrides set themselves (docs/config.md "Presets").
    """
    overrides = list(overrides)
    if isinstance(cfg, SimConfig):
        return load_config_dict(_layered(to_dict(cfg), overrides))
    return _layered(dict(cfg), overrides)


# --------------------------------------------------------------------------------------------
# Public loading API


def load_config(
    path: str | os.PathLike[str] | None = None, overrides: Iterable[str] = ()
) -> SimConfig:
    """Load, override and validate a configuration file (None: the shipped default)."""
    p = default_config_path() if path is None else Path(path)
    overrides = list(overrides)
    raw = _layered(read_config_file(p), overrides)
    try:
        return load_config_dict(raw)
    except ConfigError as exc:
        where = f"{p} with --set {' '.join(overrides)}" if overrides else str(p)
        raise _error(exc.errors, prefix=f"{where}: ") from None


def to_dict(cfg: Any) -> Any:
    """The raw mapping of a configuration (tuples become lists); round-trips through load."""
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        return {f.name: to_dict(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    if isinstance(cfg, (list, tuple)):
        return [to_dict(v) for v in cfg]
    if isinstance(cfg, Mapping):
        return {k: to_dict(v) for k, v in cfg.items()}
    return cfg


# --------------------------------------------------------------------------------------------
# Locating the shipped configuration files


def _source_config_dir() -> Path | None:
    """config/ of a source checkout when this module is imported from one (editable install)."""
    root = Path(__file__).resolve().parent.parent
    if (root / "package.xml").is_file() and (root / "config" / "default.yaml").is_file():
        return root / "config"
    return None


def _ament_config_dir() -> Path | None:
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if not prefix:
            continue
        marker = Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
        candidate = Path(prefix) / "share" / PACKAGE / "config"
        if marker.is_file() and (candidate / "default.yaml").is_file():
            return candidate
    return None


def config_dir() -> Path:
    """The directory holding default.yaml and cases/.

    Look-up order: ``$DRILLSTRING_SIM_CONFIG_DIR``; the source checkout this module is imported
    from (so an editable install never reads a stale installed copy); the ament index (when
    ``AMENT_PREFIX_PATH`` lists a prefix holding the package); ``sys.prefix/share/drillstring_sim/
    config`` (pip install).
    """
    env = os.environ.get(CONFIG_DIR_ENV)
    if env:
        p = Path(env)
        if not (p / "default.yaml").is_file():
            raise ConfigError(f"{CONFIG_DIR_ENV}={env}: no default.yaml in that directory")
        return p
    for candidate in (_source_config_dir(), _ament_config_dir()):
        if candidate is not None:
            return candidate
    installed = Path(sys.prefix) / "share" / PACKAGE / "config"
    if (installed / "default.yaml").is_file():
        return installed
    raise ConfigError(
        f"cannot find the {PACKAGE} configuration files: looked in the source tree, the ament "
        f"index (AMENT_PREFIX_PATH) and {installed}; set {CONFIG_DIR_ENV}"
    )


def default_config_path() -> Path:
    """Path of the shipped ``default.yaml``."""
    return config_dir() / "default.yaml"


def cases_dir() -> Path:
    """Directory of the shipped Section 3 case files."""
    return config_dir() / "cases"


# --------------------------------------------------------------------------------------------
# docs/config.md


def _yaml_value(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if v != 0.0 and abs(v) >= 1e6:  # 3.25e6 rather than 3250000.0
            mantissa, exponent = f"{v:.12e}".split("e")
            return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_yaml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{k}: {_yaml_value(x)}" for k, x in v.items()) + "}"
    return str(v)


def _schema_rows(cls: Any, path: str, rows: list[tuple[str, ...]]) -> None:
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        meta = f.metadata
        sub = _join(path, f.name)
        if dataclasses.is_dataclass(tp):
            _schema_rows(tp, sub, rows)
            continue
        origin = typing.get_origin(tp)
        args = typing.get_args(tp)
        if f.default is not MISSING:
            default = _yaml_value(to_dict(f.default))
        elif f.default_factory is not MISSING:
            default = _yaml_value(to_dict(f.default_factory()))
        else:
            default = "required"
        if origin is tuple and dataclasses.is_dataclass(args[0]):
            n = meta.get("min_items", 0)
            items = f"at least {n} {'entry' if n == 1 else 'entries'}" if n else ""
            allowed = "; ".join(x for x in (items, meta.get("note", "")) if x)
            rows.append((sub, "list", "-", default, allowed or "-", meta["doc"]))
            _schema_rows(args[0], f"{sub}.N", rows)
            continue
        if origin is dict:
            rows.append((sub, "mapping", "-", default, "at least 1 entry", meta["doc"]))
            _schema_rows(args[1], f"{sub}.NAME", rows)
            continue
        rng = meta.get("range")
        parts = []
        if rng is not None:
            is_pair = typing.get_origin(_is_optional(tp)[1]) is tuple
            parts.append(f"each in {rng}" if is_pair else str(rng))
        if meta.get("note"):
            parts.append(meta["note"])
        if meta.get("choices"):
            parts.append(" | ".join(meta["choices"]))
        rows.append(
            (
                sub,
                _type_name(tp),
                meta.get("unit", "-"),
                default,
                "; ".join(parts) or "-",
                meta["doc"],
            )
        )


_DOC_HEADER = """\
# Configuration reference

<!-- Generated by drillstring_sim.config.schema_markdown(); do not edit by hand.
     Regenerate with: .venv/bin/python -m drillstring_sim.config --markdown > docs/config.md -->

A run is configured by one YAML file; `config/default.yaml` is the paper's Section 3.3 case with
a slow-drift amplitude SL = 15 m on Tables 4-6, and `config/cases/` holds one file per Section 3
case. Units are SI and every key name carries its unit. A key may be omitted when it has a
default; `string.segments` and `string.materials` must be given. Loading checks every key
(unknown or missing keys, types, ranges, the constraints below) and reports each problem with
its dotted key path, the value and what is allowed. Integers are accepted for numbers, booleans
are not; NaN and infinities are rejected.

Override any key on the command line with `--set dotted.key=value` (value parsed as YAML), for
example `--set numerics.dt_s=0.002`, `--set string.segments.0.length_m=2000` or
`--set compensator.stroke_limits_m=[-5,5]`. In Python: `load_config(path, overrides=[...])`.

Ranges are written as intervals: `(a, b]` excludes a and includes b.
In key paths, `N` is a list index (from 0) and `NAME` a material name.

"""

_DOC_CONSTRAINTS = """
## Constraints between keys

- every `string.segments.N.id_m` < its `od_m`, and every `od_m` < `well.hole_diameter_m`;
- every `string.segments.N.material` is a key of `string.materials`;
- every material's `shear_modulus_pa` < its `youngs_modulus_pa`;
- the string is longer than the water depth: sum of `length_m` > `well.water_depth_m`;
- `sea.drag_zones` are strictly ascending in `to_depth_m` and the last reaches
  `well.water_depth_m`;
- `compensator.stroke_limits_m` is null or `[min, max]` with min < 0 < max;
- `bit_rock.coulomb_friction` <= `bit_rock.static_friction`;
- `drawworks.travel_range_m` is `[lowest, highest]` with lowest < highest, and
  `drawworks.initial_position_m` lies in it; |`drawworks.block_velocity_m_s`| <=
  `drawworks.speed_limit_m_s`, and a velocity other than 0 needs `drawworks.enabled`;
- `damping.mode_j` > `damping.mode_i`;
- `numerics.output_period_s` is a whole multiple of `numerics.dt_s` (within 1e-9 relative);
- `numerics.record_length_s` >= `numerics.output_period_s`;
- `numerics.monitor_depth_m` <= the string length;
- a `numerics.preset` has an effect: not every key it sets is set explicitly to another value.

## Presets

`numerics.preset` names a set of numerics for users who trade accuracy for speed. A preset sets
`numerics.dt_s` and `numerics.element_length_m`, nothing else (the refresh interval, the
tolerances and `numerics.output_period_s` keep their own values: the output period must stay a
multiple of the preset's `dt_s`). The values come from `drillstring-sim bench --accuracy` on the
Section 3.3 case (README "Performance"): every metric it checks (WOB heave bin, bit-speed peak,
stick-slip frequency, mid-span lateral amplitude) within 1 % of the finest grid point,
dt = 0.5 ms with 5 m elements.

PRESET_TABLE

Precedence: a key written in the same place as the preset wins over it, and a later place wins
over an earlier one. The places are the configuration file, then the `--set` list:

- a file with `preset: fast` and `element_length_m: 20` runs the preset's time step with 20 m
  elements;
- `--set numerics.preset=fast` on a file that writes `dt_s` and `element_length_m` (as
  `config/default.yaml` and every case file do) runs the preset's values;
- `--set numerics.preset=fast --set numerics.element_length_m=20` runs the preset's time step
  with 20 m elements, in either order;
- a preset every one of whose keys that differ from `reference` is overridden with another value
  in its place is an error (it would do nothing: a copy of `config/default.yaml` with
  `preset: fast` added, or `preset: fast` with an explicit `dt_s`), so is an unknown name.

`reference` is the default numerics: a run with it is the same run as one without a preset.
"""


def _preset_table() -> str:
    lines = ["| preset | " + " | ".join(f"`numerics.{k}`" for k in PRESET_KEYS) + " |"]
    lines.append("|---|" + "---|" * len(PRESET_KEYS))
    for name, values in NUMERICS_PRESETS.items():
        lines.append(
            f"| `{name}` | " + " | ".join(_yaml_value(values[k]) for k in PRESET_KEYS) + " |"
        )
    return "\n".join(lines)


def schema_markdown() -> str:
    """The text of docs/config.md, generated from the schema."""
    rows: list[tuple[str, ...]] = []
    _schema_rows(SimConfig, "", rows)
    out = [_DOC_HEADER]
    section = None
    for row in rows:
        top = row[0].split(".")[0]
        if top != section:
            section = top
            out.append(f"\n## `{top}`\n\n")
            doc = next(f.metadata["doc"] for f in dataclasses.fields(SimConfig) if f.name == top)
            out.append(f"{doc[0].upper()}{doc[1:]}.\n\n")
            out.append("| key | type | unit | default | allowed | meaning |\n")
            out.append("|---|---|---|---|---|---|\n")
        cells = [f"`{row[0]}`", *row[1:]]
        out.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |\n")
    out.append(_DOC_CONSTRAINTS.replace("PRESET_TABLE", _preset_table()))
    return "".join(out)


def _main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m drillstring_sim.config",
        description="Check a configuration file, or print the configuration reference.",
    )
    parser.add_argument("config", nargs="?", help="YAML file to check (default: shipped one)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--markdown", action="store_true", help="print docs/config.md")
    args = parser.parse_args(argv)
    if args.markdown:
        sys.stdout.write(schema_markdown())
        return 0
    try:
        cfg = load_config(args.config, args.set)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    sys.stdout.write(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    return 0


if __name__ == "__main__":
    sys.exit(_main())
