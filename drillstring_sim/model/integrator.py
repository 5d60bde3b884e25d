"""Residual of the semi-discrete equations of motion (eq 38) and its Newmark update (§2.5).

    R(d, v, a) = M a + C v + f_int(d) - F_gravity - F_nodal(d, v, t)

f_int is the exact gradient of the corrected strain energy (element.py) with the coupling masks;
C is the directional Rayleigh damping of eq 36a plus the coupling damping of eq 36b (corrected,
MODEL_NOTES.md §4; refreshed with the tangent); F_nodal gathers the Morison loads (eq 43), the
wall contact (eq 44), weight and torque on bit (eq 45), the heave compensator (A25) and the top
drive. The Newmark average-acceleration update (gamma = 1/2, beta = 1/4, MODEL_NOTES.md §5) of an
increment delta is d += delta, v += 2/dt delta, a += 4/dt^2 delta.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .banded import band_matvec2
from .bitrock import slip_torque, weight_on_bit
from .compensator import compensator_force
from .contact import (
    KI_ERX,
    KI_ERY,
    N_INTERIOR,
    N_KI,
    interior_bound,
    interior_wall_contact,
    wall_contact,
)
from .element import internal_force
from .environment import wave_kinematics_scaled
from .sealoads import morison_node
from .system import (
    N_CD,
    N_CLEAR,
    N_CUR,
    N_DO,
    N_ECLEAR,
    N_EKH,
    N_ELEN,
    N_ERAD,
    N_HOLE,
    N_KH,
    N_LTRIB,
    N_RAD,
    N_SEA,
    N_WAVE,
)
from .topdrive import pi_torque

# Parameter vector P.
(
    P_DT,
    P_RHO_W,
    P_CM,
    P_WAVE_H,
    P_WAVE_OM,
    P_WAVE_K,
    P_WAVE_CX,
    P_WAVE_CY,
    P_DEPTH,
    P_CUR_CX,
    P_CUR_CY,
    P_MU_W,
    P_VREG_W,
    P_KC,
    P_W0,
    P_WB0,
    P_RB,
    P_MUS,
    P_MUC,
    P_GAM,
    P_COMP_ON,
    P_FT0,
    P_KT,
    P_BDAMP,
    P_ALPHA,
    P_VREG_C,
    P_SMIN,
    P_SMAX,
    P_KSTOP,
    P_TD_PI,
    P_KP,
    P_KI,
    P_TLIM,
    P_REL_TORSION,
) = range(34)
N_P = 34

# Integer DOF indices I.
I_TOP_W, I_TOP_TH, I_BIT_W, I_BIT_TH = range(4)

# Per-step values S (S_WPLAT: the compensator frame, platform plus block travel, z down;
# S_DRILLED: the hole drilled since the start, which moves the rock surface of A30).
(
    S_T,
    S_OMEGA_CMD,
    S_WPLAT,
    S_WPLAT_DOT,
    S_FACTIVE,
    S_PI_INT,
    S_BIT_STICK,
    S_BIT_DIR,
    S_DRILLED,
) = range(9)
N_S = 9

# Diagnostics D written by the residual.
(
    D_WOB,
    D_DWOB,
    D_TBIT,
    D_DTBIT,
    D_FCOMP,
    D_KCOMP,
    D_CCOMP,
    D_HIT,
    D_TMOTOR,
    D_DTMOTOR,
    D_PI_INT,
    D_NCONTACT,
    D_FNMAX,
    D_TWALL,
    D_NINTERIOR,
) = range(15)
N_D = 15  # D_NINTERIOR: interior wall points in contact (contact.interior_wall_contact)

# Per-node matrix estimates K_NODE written by the residual (for the Newton matrix refresh).
# Contact nodes: radial stiffness dF_n/dr, friction damping, its torsional part, the radial unit
# vector (e_x, e_y) and the tangential (geometric) stiffness F_n/r; the Newton matrix builds
# the 2x2 lateral block k_n e_r e_r^T + (F_n/r) e_t e_t^T + c e_t e_t^T from them.
K_LAT_K, K_LAT_C, K_TOR_C, K_ERX, K_ERY, K_TAN = range(6)
# Row e from K_INTERIOR on: the interior wall points of element e (contact.KI_* per point).
K_INTERIOR = 6
N_KNODE = K_INTERIOR + N_INTERIOR * N_KI


@njit
def _interior_walls(d, v, node, p, r, knode, fn_max, t_wall):
    """The wall on the interior points of every hole element (contact.interior_wall_contact,
    which tests the element's bound again): adds the forces to ``r``, writes ``knode``'s
    interior columns; returns (points in contact, ``fn_max`` and ``t_wall`` updated)."""
    n_interior = 0
    for e in range(node.shape[0] - 1):
        if node[e, N_ECLEAR] > 0.0:
            n_on, fmax_e, tw_e = interior_wall_contact(
                d,
                v,
                e,
                node[e, N_ELEN],
                node[e, N_ECLEAR],
                node[e, N_EKH],
                p[P_MU_W],
                node[e, N_ERAD],
                p[P_VREG_W],
                r,
                knode,
                K_INTERIOR,
            )
            if n_on > 0:
                n_interior += n_on
                if fmax_e > fn_max:
                    fn_max = fmax_e
                t_wall += tw_e
    return n_interior, fn_max, t_wall


@njit
def residual(
    d,
    v,
    a,
    mass_band,
    damp_band,
    c_rigid,
    elem,
    flags,
    gauss_s,
    gauss_w,
    grav,
    node,
    p,
    idx,
    s,
    r,
    diag,
    knode,
):
    """Full residual vector ``r`` (all DOFs; the caller zeroes the prescribed ones)."""
    n = r.shape[0]
    for i in range(n):
        r[i] = -grav[i]
    band_matvec2(mass_band, a, damp_band, v, r)
    top_th = idx[I_TOP_TH]
    if p[P_REL_TORSION] != 0.0:
        om = v[top_th]
        for i in range(n):
            r[i] -= om * c_rigid[i]
    internal_force(d, elem, flags, gauss_s, gauss_w, r)

    t = s[S_T]
    n_nodes = node.shape[0]
    n_contact = 0
    fn_max = 0.0
    t_wall = 0.0
    for j in range(n_nodes):
        for c in range(K_INTERIOR):  # the interior columns: interior_wall_contact
            knode[j, c] = 0.0
        iu = 6 * j
        iv = 6 * j + 2
        ith = 6 * j + 5
        if node[j, N_SEA] != 0.0:
            cur = node[j, N_CUR]
            ufx = cur * p[P_CUR_CX]
            ufy = cur * p[P_CUR_CY]
            afx = 0.0
            afy = 0.0
            if p[P_WAVE_H] != 0.0:
                x_along = d[iu] * p[P_WAVE_CX] + d[iv] * p[P_WAVE_CY]
                uw, aw = wave_kinematics_scaled(
                    node[j, N_WAVE], x_along, t, p[P_WAVE_H], p[P_WAVE_OM], p[P_WAVE_K]
                )
                ufx += uw * p[P_WAVE_CX]
                ufy += uw * p[P_WAVE_CY]
                afx = aw * p[P_WAVE_CX]
                afy = aw * p[P_WAVE_CY]
            fx, fy, c = morison_node(
                v[iu],
                v[iv],
                ufx,
                ufy,
                afx,
                afy,
                p[P_RHO_W],
                node[j, N_CD],
                p[P_CM],
                node[j, N_DO],
                node[j, N_LTRIB],
            )
            r[iu] -= fx
            r[iv] -= fy
            knode[j, 1] = c
        elif node[j, N_HOLE] != 0.0:
            fx, fy, tq, fn, kn, cf = wall_contact(
                d[iu],
                d[iv],
                v[iu],
                v[iv],
                v[ith],
                node[j, N_CLEAR],
                node[j, N_KH],
                p[P_MU_W],
                node[j, N_RAD],
                p[P_VREG_W],
            )
            if fn > 0.0:
                r[iu] -= fx
                r[iv] -= fy
                r[ith] -= tq
                n_contact += 1
                if fn > fn_max:
                    fn_max = fn
                t_wall += tq
                knode[j, 0] = kn
                knode[j, 1] = cf
                knode[j, 2] = cf * node[j, N_RAD] * node[j, N_RAD]
                r_j = math.sqrt(d[iu] * d[iu] + d[iv] * d[iv])
                knode[j, 3] = d[iu] / r_j
                knode[j, 4] = d[iv] / r_j
                knode[j, 5] = fn / r_j
    # The wall on the interior points of the hole elements (contact.py, issue 25): the bound
    # of each element is tested here (a few loads, and its points' e_r cleared: contact_band
    # reads e_r = 0 as clear); only if one is past it, _interior_walls does the exact test
    # (called, not in this loop: with it here, the residual cost half as much again on the
    # 10 m mesh where no interior point touches).
    n_past = 0
    for e in range(n_nodes - 1):
        clear_e = node[e, N_ECLEAR]
        if clear_e > 0.0:
            if interior_bound(d, 6 * e, node[e, N_ELEN]) <= clear_e:
                for k in range(N_INTERIOR):
                    knode[e, K_INTERIOR + k * N_KI + KI_ERX] = 0.0
                    knode[e, K_INTERIOR + k * N_KI + KI_ERY] = 0.0
            else:
                n_past += 1
    n_interior = 0
    if n_past > 0:
        n_interior, fn_max, t_wall = _interior_walls(d, v, node, p, r, knode, fn_max, t_wall)
    diag[D_NCONTACT] = n_contact
    diag[D_FNMAX] = fn_max
    diag[D_TWALL] = t_wall
    diag[D_NINTERIOR] = n_interior

    # Bit: WOB (A30 corrected) pushes the string up (-z); slip torque (eq 45) resists rotation.
    # The rock surface moves with the hole drilled (bitrock.py; + 0.0 when it does not).
    bw = idx[I_BIT_W]
    bth = idx[I_BIT_TH]
    wob, dwob = weight_on_bit(d[bw], p[P_WB0] + s[S_DRILLED], p[P_W0], p[P_KC])
    r[bw] += wob
    diag[D_WOB] = wob
    diag[D_DWOB] = dwob
    if s[S_BIT_STICK] == 0.0:
        tb, dtb = slip_torque(v[bth], s[S_BIT_DIR], wob, p[P_RB], p[P_MUS], p[P_MUC], p[P_GAM])
        r[bth] += tb
        diag[D_TBIT] = tb
        diag[D_DTBIT] = dtb
    else:
        diag[D_TBIT] = 0.0
        diag[D_DTBIT] = 0.0

    # Top: heave compensator (A25 corrected) holds the string up; its frame moves with the
    # platform and the block.
    tw = idx[I_TOP_W]
    if p[P_COMP_ON] != 0.0:
        stroke = d[tw] - s[S_WPLAT]
        rate = v[tw] - s[S_WPLAT_DOT]
        fc, kc, cc, hit = compensator_force(
            stroke,
            rate,
            p[P_FT0],
            p[P_KT],
            p[P_BDAMP],
            p[P_ALPHA],
            p[P_VREG_C],
            p[P_SMIN],
            p[P_SMAX],
            p[P_KSTOP],
        )
        fc += s[S_FACTIVE]
        r[tw] += fc
        diag[D_FCOMP] = fc
        diag[D_KCOMP] = kc
        diag[D_CCOMP] = cc
        diag[D_HIT] = 1.0 if hit else 0.0
    # Top drive in PI mode drives the top rotation.
    if p[P_TD_PI] != 0.0:
        tm, dtm, z_new = pi_torque(
            s[S_OMEGA_CMD], v[top_th], s[S_PI_INT], p[P_DT], p[P_KP], p[P_KI], p[P_TLIM]
        )
        r[top_th] -= tm
        diag[D_TMOTOR] = tm
        diag[D_DTMOTOR] = dtm
        diag[D_PI_INT] = z_new


@njit
def free_norm(r, free):
    """max |r_i| over the free DOFs; prescribed entries of ``r`` are set to zero."""
    m = 0.0
    for i in range(r.shape[0]):
        if free[i]:
            x = abs(r[i])
            if x > m:
                m = x
        else:
            r[i] = 0.0
    return m


@njit
def newmark_update(d, v, a, delta, c1, c2):
    """Newmark update for an increment ``delta`` of d_{n+1}: d += delta, v += c1 delta,
    a += c2 delta with c1 = gamma/(beta dt), c2 = 1/(beta dt^2) (2/dt, 4/dt^2 for the average
    acceleration method)."""
    for i in range(d.shape[0]):
        x = delta[i]
        d[i] += x
        v[i] += c1 * x
        a[i] += c2 * x


def newmark_coefficients(dt_s: float, gamma: float) -> tuple[float, float, float]:
    """(beta, c1, c2) of the Newmark family with beta = (gamma + 1/2)^2 / 4: gamma = 1/2 is the
    average acceleration method (no numerical damping, MODEL_NOTES.md §5); gamma > 1/2 damps the
    highest frequencies (spectral radius at infinity (1.5 - gamma)/(gamma + 0.5))."""
    beta = 0.25 * (gamma + 0.5) ** 2
    return beta, gamma / (beta * dt_s), 1.0 / (beta * dt_s * dt_s)


@njit
def newmark_predict(d0, v0, a0, dt, d, v, a):
    """Constant-acceleration predictor, consistent with the Newmark relations."""
    for i in range(d0.shape[0]):
        d[i] = d0[i] + dt * v0[i] + 0.5 * dt * dt * a0[i]
        v[i] = v0[i] + dt * a0[i]
        a[i] = a0[i]


@njit
def predictor_increment(d0, v0, a0, dt, d1, out):
    """out = d1 - (the ``newmark_predict`` displacement from d0, v0, a0): the Newton
    correction a step made, same arithmetic as the predictor."""
    for i in range(d0.shape[0]):
        out[i] = d1[i] - (d0[i] + dt * v0[i] + 0.5 * dt * dt * a0[i])


def empty_work_arrays(n_dofs: int, n_nodes: int) -> dict[str, np.ndarray]:
    """Preallocated work arrays of the stepping path."""
    return {
        "r": np.zeros(n_dofs),
        "delta": np.zeros(n_dofs),
        "diag": np.zeros(N_D),
        "knode": np.zeros((n_nodes, N_KNODE)),
        "s": np.zeros(N_S),
    }
