"""The set-up of the compiled kernels' parameters, from a configuration and its built system.

What the kernels read for the simulator's life, built once by ``Simulator.__init__``: the
residual's parameter vector ``p`` and index vector (integrator.py ``P_*``; ``P_FT0`` and
``P_WB0`` are set after the static solve, ``P_DT`` by a subdivided step), the constant part of
the compiled stepping loop's parameters (stepping.py ``F_*``, ``N_*``), the prescribed DOFs and
the free masks of the Newton solve (slip and stick), the prescribed top DOFs of the predictor
(newton.py), the absolute Newton tolerance, and the static axial stiffness of string and rock
(which the input check of a compensator force uses, input_path.py). Pure functions: the same
configuration gives the same arrays, to the bit.
"""

from __future__ import annotations

import math

import numpy as np

from . import integrator as it
from . import stepping as stp
from .bitrock import rop_gain
from .system import StringSystem


def build_parameters(system: StringSystem) -> tuple[np.ndarray, np.ndarray]:
    """The residual's parameter vector (integrator ``P_*``) and its index vector (top w,
    top theta, bit w, bit theta DOFs)."""
    cfg = system.cfg
    p = np.zeros(it.N_P)
    p[it.P_DT] = cfg.numerics.dt_s
    p[it.P_RHO_W] = cfg.fluids.seawater_density_kg_m3
    p[it.P_CM] = cfg.sea.inertia_coefficient
    wv = cfg.sea.waves
    if wv.enabled:
        p[it.P_WAVE_H] = wv.height_m
        p[it.P_WAVE_OM] = 2.0 * math.pi / wv.period_s
        p[it.P_WAVE_K] = system.wave_number_rad_m
    p[it.P_WAVE_CX] = math.cos(wv.direction_rad)
    p[it.P_WAVE_CY] = math.sin(wv.direction_rad)
    p[it.P_DEPTH] = cfg.well.water_depth_m
    p[it.P_CUR_CX] = math.cos(cfg.sea.current.direction_rad)
    p[it.P_CUR_CY] = math.sin(cfg.sea.current.direction_rad)
    p[it.P_MU_W] = cfg.well.wall_friction
    p[it.P_VREG_W] = cfg.well.friction_velocity_m_s
    br = cfg.bit_rock
    p[it.P_KC] = br.rock_stiffness_n_m
    p[it.P_W0] = br.wob_static_n
    p[it.P_RB] = br.bit_radius_m
    p[it.P_MUS] = br.static_friction
    p[it.P_MUC] = br.coulomb_friction
    p[it.P_GAM] = br.decay_s_rad
    comp = cfg.compensator
    p[it.P_COMP_ON] = 1.0 if comp.enabled else 0.0
    p[it.P_KT] = system.k_gas_n_m
    p[it.P_BDAMP] = comp.damping_coefficient
    p[it.P_ALPHA] = comp.damping_exponent
    p[it.P_VREG_C] = comp.velocity_regularisation_m_s
    if comp.stroke_limits_m is not None:
        p[it.P_SMIN], p[it.P_SMAX] = comp.stroke_limits_m
    p[it.P_KSTOP] = comp.end_stop_stiffness_n_m
    td = cfg.top_drive
    p[it.P_TD_PI] = 1.0 if td.mode == "pi" else 0.0
    p[it.P_KP] = td.kp_nm_s_rad
    p[it.P_KI] = td.ki_nm_rad
    p[it.P_TLIM] = td.torque_limit_nm
    p[it.P_REL_TORSION] = 1.0 if cfg.damping.torsion_reference == "relative" else 0.0
    idx = np.array([system.top_w, system.top_th, system.bit_w, system.bit_th], dtype=np.int64)
    return p, idx


def prescribed_dofs(system: StringSystem) -> np.ndarray:
    """The DOFs whose motion is prescribed, sorted: the top's lateral DOFs and the fixed
    lateral ones, the top's rotation unless a PI top drive turns it, the top's axial DOF
    unless a compensator carries it."""
    cfg = system.cfg
    presc = list(system.top_lateral) + list(system.lateral_fixed)
    if cfg.top_drive.mode != "pi":
        presc.append(system.top_th)
    if not cfg.compensator.enabled:
        presc.append(system.top_w)
    return np.array(sorted(set(int(x) for x in presc)), dtype=np.int64)


def free_masks(system: StringSystem, presc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The free DOFs of a slipping bit and of a stuck one (its rotation held, eq 45)."""
    free = np.ones(system.n_dofs, dtype=bool)
    free[presc] = False
    free_stick = free.copy()
    free_stick[system.bit_th] = False
    return free, free_stick


def newton_force_tolerance_n(system: StringSystem) -> float:
    """Newton's absolute tolerance on the residual (N): ``numerics.newton_tolerance`` times the
    larger of the largest nodal weight and the static WOB."""
    cfg = system.cfg
    return cfg.numerics.newton_tolerance * max(
        float(np.max(np.abs(system.gravity_load_n))), cfg.bit_rock.wob_static_n
    )


def top_dofs(system: StringSystem) -> tuple[np.ndarray, np.ndarray]:
    """The top DOFs of the predictor (newton.predict: lateral, rotation, axial) and which of
    them are prescribed (the rotation unless a PI top drive, the axial DOF unless a
    compensator)."""
    cfg = system.cfg
    dofs = np.array([*system.top_lateral, system.top_th, system.top_w], dtype=np.int64)
    mask = np.array(
        [True] * 4 + [cfg.top_drive.mode != "pi", not cfg.compensator.enabled], dtype=np.bool_
    )
    return dofs, mask


def loop_parameters(system: StringSystem, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The float and integer parameter arrays of stepping.run_steps with their constant
    entries set (the time step, the refresh interval, the bit's stick velocity, radius and
    static friction, the PI mode; the penetration law, issue 19: on, 1 / (2 pi a S), W_f; the
    drawworks: on, the drive's limits, the travel range, the block's static height); the
    simulator writes the state entries before each call."""
    cfg = system.cfg
    br = cfg.bit_rock
    fs = np.zeros(stp.N_F)
    fs[stp.F_DT] = dt_s
    fs[stp.F_REFRESH_INTERVAL] = cfg.numerics.refresh_interval_s
    fs[stp.F_STICK_VEL] = br.stick_velocity_rad_s
    fs[stp.F_BIT_RADIUS] = br.bit_radius_m
    fs[stp.F_MU_STATIC] = br.static_friction
    pen = br.penetration
    fs[stp.F_PEN_ON] = 1.0 if pen.model == "detournay" else 0.0
    fs[stp.F_ROP_GAIN] = rop_gain(br.bit_radius_m, pen.drilling_strength_pa)
    fs[stp.F_CONTACT_WOB] = pen.contact_wob_n
    dw = cfg.drawworks
    fs[stp.F_DW_ON] = 1.0 if dw.enabled else 0.0
    fs[stp.F_BLK_VMAX] = dw.speed_limit_m_s
    fs[stp.F_BLK_AMAX] = dw.acceleration_limit_m_s2
    fs[stp.F_BLK_LO], fs[stp.F_BLK_HI] = dw.travel_range_m
    fs[stp.F_BLK_X0] = dw.initial_position_m
    ns = np.zeros(stp.N_N, dtype=np.int64)
    ns[stp.N_PI_MODE] = 1 if cfg.top_drive.mode == "pi" else 0
    return fs, ns


def axial_stiffness_n_m(system: StringSystem) -> float:
    """Static axial stiffness of string and rock in series at the top (N/m)."""
    mesh = system.mesh
    sec = [mesh.sections[i] for i in mesh.elem_segment]
    ea = np.array([s.youngs_modulus_pa * s.area_m2 for s in sec])
    compliance = float(np.sum(mesh.elem_length_m / ea))
    return 1.0 / (compliance + 1.0 / system.cfg.bit_rock.rock_stiffness_n_m)
