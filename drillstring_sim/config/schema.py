"""The schema: one frozen dataclass per configuration section, whose attribute names are the
YAML keys (``docs/architecture.md``) and whose fields carry each key's unit, meaning, allowed
range or choices and default (:func:`key`); :data:`NUMERICS_PRESETS`; and the helpers that read
the schema's types (checker.py, docs.py). Hand-written on purpose: the collected errors and
their messages (checker.py) and docs/config.md (docs.py) are generated from these fields.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field
from typing import Any, Union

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
        doc="physical range of the platform heave |h| (6 m double amplitude, beyond the 4.9 m "
        "(16 ft) of ship heave the JOIDES Resolution drills in with its compensators, ODP "
        "Technical Note 31); also bounds platform.heave.amplitude_m",
        range_=_pos(20.0),
    )
    heave_speed_limit_m_s: float = key(
        3.0,
        unit="m/s",
        doc="slew limit: vessel heave speed (the whole +/-3 m range at a 6.3 s period, "
        "2 pi A / T; the paper's shortest heave period, section 3.6: 1.5 m at 5.2 s, 1.81 m/s)",
        range_=_pos(20.0),
    )
    heave_acceleration_limit_m_s2: float = key(
        3.0,
        unit="m/s^2",
        doc="slew limit: vessel heave acceleration (0.31 g: the +/-3 m range at 6.3 s, "
        "(2 pi / T)^2 A; section 3.6 of the paper: 2.19 m/s^2)",
        range_=_pos(20.0),
    )
    drift_limit_fraction_of_depth: float = key(
        0.1,
        doc="physical range of the drift |x|, |y| as a fraction of well.water_depth_m "
        "(a riserless rig's watch circle); also bounds platform.drift",
        range_=_pos(1.0),
    )
    drift_speed_limit_m_s: float = key(
        3.0,
        unit="m/s",
        doc="slew limit: drift speed of the vessel (the paper's fastest drift, section 3.4, "
        "TL = 40 s: 2.4 m/s)",
        range_=_pos(20.0),
    )
    drift_acceleration_limit_m_s2: float = key(
        0.5,
        unit="m/s^2",
        doc="slew limit: drift acceleration of the vessel (section 3.4: 0.37 m/s^2)",
        range_=_pos(10.0),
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
class SensorsConfig:
    """The rig's sensors as the controllers see them (drillstring_sim/measurements.py): the
    motion reference unit's errors. All zero: the ideal MRU, which reports exactly the applied
    platform motion. The model does not read this section."""

    mru_noise_m: float = key(
        0.0,
        unit="m",
        doc="standard deviation of the white noise on the MRU heave (one draw per output "
        "period; not on the heave rate, which an MRU takes from its accelerometers)",
        range_=_nonneg(1.0),
    )
    mru_delay_s: float = key(
        0.0,
        unit="s",
        doc="MRU latency: the sample of time t reports the motion at t - delay",
        range_=_nonneg(5.0),
    )
    mru_bias_m_per_h: float = key(
        0.0,
        unit="m/h",
        doc="growth rate of the MRU heave bias (b = rate * t / 3600 from the start)",
        range_=_r(-10.0, 10.0),
    )
    mru_seed: int = key(
        0,
        doc="seed of the MRU noise (the draw of a period depends on it and the period index "
        "only: runs, restores and resim repeat it)",
        range_=_r(0, 2**31 - 1),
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
    sensors: SensorsConfig = key(
        doc="the rig's sensors as the controllers see them (MRU errors)", factory=SensorsConfig
    )


# --------------------------------------------------------------------------------------------
# Reading the schema's types (checker.py, docs.py)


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


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _field_names(cls: Any) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def key_unit(path: str) -> str | None:
    """The unit of a configuration key given as a dotted path (``platform.heave.amplitude_m``
    -> ``m``; list entries and mapping names as in ``--set``: ``string.segments.0.length_m``,
    ``string.materials.steel.density_kg_m3``); ``-`` for a dimensionless key, None for a path
    that is not a key."""
    cls: Any = SimConfig
    parts = path.split(".")
    meta: Mapping[str, Any] | None = None
    i = 0
    while i < len(parts):
        if not dataclasses.is_dataclass(cls):
            return None
        fields = {f.name: f for f in dataclasses.fields(cls)}
        f = fields.get(parts[i])
        if f is None:
            return None
        tp = _is_optional(_hints(cls)[f.name])[1]
        meta = f.metadata
        origin, args = typing.get_origin(tp), typing.get_args(tp)
        if origin is tuple and args and dataclasses.is_dataclass(args[0]):
            i += 1  # the list index
            tp = args[0]
        elif origin is dict and len(args) == 2 and dataclasses.is_dataclass(args[1]):
            i += 1  # the mapping's name
            tp = args[1]
        cls = tp
        i += 1
    if dataclasses.is_dataclass(cls) or meta is None:
        return None
    return str(meta.get("unit", "-"))
