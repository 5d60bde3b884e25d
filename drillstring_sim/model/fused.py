"""One output period of the stepping loop of simulator.py in a single compiled call.

This is the same algorithm as ``Simulator._advance_python`` (Newmark predictor, prescribed DOFs,
modified Newton with the inexact acceptance, the Karnopp stick/slip switching of eq 45, the
Newton-matrix refresh), written as one numba function so that a time step costs only its
kernels: the Python version spends ~25 us a step in orchestration. The per-step kinematics of the
inputs are computed in Python for the whole period beforehand (``Simulator._period_kinematics``).
Tests check that both paths give the same outputs.
"""

from __future__ import annotations

import math

import numpy as np

from . import integrator as it
from ._jit import njit
from .banded import band_cholesky, band_solve
from .element import tangent_band
from .integrator import newmark_predict, newmark_update, residual

# Evolving scalars (``sc``).
(
    SC_T,
    SC_STEP,
    SC_STICK,
    SC_DIR,
    SC_PI,
    SC_ANGLE,
    SC_LAST_REFRESH,
    SC_SLOW,
    SC_REFRESHES,
    SC_RHO,
    SC_LAST_OM,
    SC_HIT,
    SC_ITMAX,
    SC_ITSUM,
    SC_STATUS,
    SC_FAIL_T,
) = range(16)
N_SC = 16

# Status codes (``sc[SC_STATUS]``).
OK, DIVERGED, NOT_PD, NON_FINITE = 0, 1, 2, 3

# Per-step input kinematics (``kin`` columns).
(
    K_H,
    K_HD,
    K_HDD,
    K_X,
    K_XD,
    K_XDD,
    K_Y,
    K_YD,
    K_YDD,
    K_OM,
    K_FORCE,
) = range(11)
N_K = 11

SAFETY = 4.0  # on the measured contraction rate of modified Newton (simulator._SAFETY)
SLOW_STEP_CORRECTIONS = 6


@njit
def _constrain(ab, dofs):
    kd = ab.shape[0] - 1
    for m in range(dofs.shape[0]):
        j = dofs[m]
        for k in range(kd + 1):
            ab[k, j] = 0.0
            if k >= 1 and j - k >= 0:
                ab[k, j - k] = 0.0
        ab[0, j] = 1.0


@njit
def refresh_matrix(
    d,
    elem,
    flags,
    gs,
    gw,
    kb,
    linear_band,
    k_lin_band,
    sqrt_beta,
    damp_band,
    mass_band,
    c1,
    c2,
    knode,
    diag,
    idx,
    p,
    presc,
    keff,
    factor,
    stick_column,
    scratch,
):
    """Simulator._refresh: tangent, coupling damping S (K_T - k_lin) S, effective matrix with
    the nodal load slopes, constraints, Cholesky and the stuck-bit column. Returns the
    Cholesky status (0 = positive definite)."""
    kd = kb.shape[0] - 1
    n = kb.shape[1]
    for j in range(n):
        for k in range(kd + 1):
            kb[k, j] = 0.0
    tangent_band(d, elem, flags, gs, gw, kb)
    for j in range(n):
        for k in range(kd + 1):
            if j + k < n:
                cc = (kb[k, j] - k_lin_band[k, j]) * (sqrt_beta[j + k] * sqrt_beta[j])
            else:
                cc = kb[k, j] - k_lin_band[k, j]
            damp_band[k, j] = linear_band[k, j] + cc
            keff[k, j] = kb[k, j] + c1 * damp_band[k, j] + c2 * mass_band[k, j]
    for node in range(knode.shape[0]):
        lat = knode[node, it.K_LAT_K] + c1 * knode[node, it.K_LAT_C]
        keff[0, 6 * node] += lat
        keff[0, 6 * node + 2] += lat
        keff[0, 6 * node + 5] += c1 * knode[node, it.K_TOR_C]
    keff[0, idx[it.I_BIT_W]] += diag[it.D_DWOB]
    if p[it.P_COMP_ON] != 0.0:
        keff[0, idx[it.I_TOP_W]] += diag[it.D_KCOMP] + c1 * diag[it.D_CCOMP]
    if p[it.P_TD_PI] != 0.0:
        keff[0, idx[it.I_TOP_TH]] += -c1 * diag[it.D_DTMOTOR]
    _constrain(keff, presc)
    info = band_cholesky(keff, factor)
    if info != 0:
        return info
    for i in range(n):
        scratch[i] = 0.0
    scratch[idx[it.I_BIT_TH]] = 1.0
    band_solve(factor, scratch, stick_column)
    return 0


@njit
def _free_norm_mask(r, free):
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
def _predict(
    d,
    v,
    a,
    d1,
    v1,
    a1,
    dt,
    kin_row,
    top_angle,
    top_speed,
    top_acc,
    lateral_fixed,
    top_lateral,
    idx,
    pi_mode,
    comp_on,
    stick,
):
    """Simulator._predict and _apply_prescribed."""
    newmark_predict(d, v, a, dt, d1, v1, a1)
    for m in range(lateral_fixed.shape[0]):
        j = lateral_fixed[m]
        d1[j] = 0.0
        v1[j] = 0.0
        a1[j] = 0.0
    u, du, vv, dv = top_lateral[0], top_lateral[1], top_lateral[2], top_lateral[3]
    d1[u] = kin_row[K_X]
    v1[u] = kin_row[K_XD]
    a1[u] = kin_row[K_XDD]
    d1[vv] = -kin_row[K_Y]
    v1[vv] = -kin_row[K_YD]
    a1[vv] = -kin_row[K_YDD]
    d1[du] = 0.0
    v1[du] = 0.0
    a1[du] = 0.0
    d1[dv] = 0.0
    v1[dv] = 0.0
    a1[dv] = 0.0
    if not pi_mode:
        th = idx[it.I_TOP_TH]
        d1[th] = top_angle
        v1[th] = top_speed
        a1[th] = top_acc
    if not comp_on:
        tw = idx[it.I_TOP_W]
        d1[tw] = -kin_row[K_H]
        v1[tw] = -kin_row[K_HD]
        a1[tw] = -kin_row[K_HDD]
    if stick:
        bth = idx[it.I_BIT_TH]
        d1[bth] = d[bth] + 0.5 * dt * v[bth]
        v1[bth] = 0.0
        a1[bth] = 0.0


@njit
def _newton(
    d1,
    v1,
    a1,
    mass_band,
    damp_band,
    c_rigid,
    elem,
    flags,
    gs,
    gw,
    grav,
    node,
    p,
    idx,
    s,
    r,
    diag,
    knode,
    react,
    free,
    stick_dof,
    factor,
    delta,
    stick_column,
    c1,
    c2,
    tol,
    max_it,
    exact_end,
    sc,
):
    """Simulator._newton: corrections to convergence, or -1."""
    err_prev = -1.0
    for k in range(max_it + 1):
        residual(
            d1,
            v1,
            a1,
            mass_band,
            damp_band,
            c_rigid,
            elem,
            flags,
            gs,
            gw,
            grav,
            node,
            p,
            idx,
            s,
            r,
            diag,
            knode,
        )
        react[0] = r[idx[it.I_TOP_W]]
        react[1] = r[idx[it.I_TOP_TH]]
        react[2] = r[idx[it.I_BIT_TH]]
        err = _free_norm_mask(r, free)
        if err_prev > 0.0:
            sc[SC_RHO] = max(err / err_prev, 0.8 * sc[SC_RHO])
        if err <= tol:
            return k
        if not math.isfinite(err) or k == max_it:
            return -1
        band_solve(factor, r, delta)
        for i in range(delta.shape[0]):
            delta[i] = -delta[i]
        if stick_dof >= 0:
            lam = delta[stick_dof] / stick_column[stick_dof]
            for i in range(delta.shape[0]):
                delta[i] -= lam * stick_column[i]
            delta[stick_dof] = 0.0
        newmark_update(d1, v1, a1, delta, c1, c2)
        if not exact_end and SAFETY * sc[SC_RHO] * err <= tol:
            return k + 1
        err_prev = err
    return -1


@njit
def run_period(
    kin,
    dt,
    c1,
    c2,
    tol,
    max_it,
    refresh_interval,
    vd,
    mus,
    rb,
    d,
    v,
    a,
    d1,
    v1,
    a1,
    mass_band,
    damp_band,
    linear_band,
    k_lin_band,
    sqrt_beta,
    c_rigid,
    elem,
    flags,
    gs,
    gw,
    grav,
    node,
    p,
    idx,
    s,
    r,
    delta,
    diag,
    knode,
    react,
    factor,
    stick_column,
    kb,
    keff,
    scratch,
    presc,
    free,
    free_stick,
    lateral_fixed,
    top_lateral,
    sc,
):
    """Advance ``kin.shape[0]`` time steps (one output period); see Simulator.advance."""
    n_sub = kin.shape[0]
    pi_mode = p[it.P_TD_PI] != 0.0
    comp_on = p[it.P_COMP_ON] != 0.0
    bth = idx[it.I_BIT_TH]
    bw = idx[it.I_BIT_W]
    itmax = 0
    itsum = 0
    hit = 0.0
    sc[SC_STATUS] = OK
    for k in range(n_sub):
        t1 = sc[SC_T] + dt
        om0 = sc[SC_LAST_OM]
        om1 = kin[k, K_OM]
        top_angle = sc[SC_ANGLE] + 0.5 * dt * (om0 + om1)
        top_acc = (om1 - om0) / dt
        s[it.S_T] = t1
        s[it.S_OMEGA_CMD] = om1
        s[it.S_WPLAT] = -kin[k, K_H]
        s[it.S_WPLAT_DOT] = -kin[k, K_HD]
        s[it.S_FACTIVE] = kin[k, K_FORCE]
        s[it.S_PI_INT] = sc[SC_PI]
        if sc[SC_T] - sc[SC_LAST_REFRESH] >= refresh_interval or sc[SC_SLOW] > 0.0:
            info = refresh_matrix(
                d,
                elem,
                flags,
                gs,
                gw,
                kb,
                linear_band,
                k_lin_band,
                sqrt_beta,
                damp_band,
                mass_band,
                c1,
                c2,
                knode,
                diag,
                idx,
                p,
                presc,
                keff,
                factor,
                stick_column,
                scratch,
            )
            if info != 0:
                sc[SC_STATUS] = NOT_PD
                sc[SC_FAIL_T] = sc[SC_T]
                return
            sc[SC_LAST_REFRESH] = sc[SC_T]
            sc[SC_REFRESHES] += 1.0
            sc[SC_SLOW] = 0.0
        stick = sc[SC_STICK] != 0.0
        bdir = sc[SC_DIR]
        exact_end = k == n_sub - 1
        total = 0
        for _attempt in range(4):
            s[it.S_BIT_STICK] = 1.0 if stick else 0.0
            s[it.S_BIT_DIR] = bdir
            fr = free_stick if stick else free
            sd = bth if stick else -1
            _predict(
                d,
                v,
                a,
                d1,
                v1,
                a1,
                dt,
                kin[k],
                top_angle,
                om1,
                top_acc,
                lateral_fixed,
                top_lateral,
                idx,
                pi_mode,
                comp_on,
                stick,
            )
            n_it = _newton(
                d1,
                v1,
                a1,
                mass_band,
                damp_band,
                c_rigid,
                elem,
                flags,
                gs,
                gw,
                grav,
                node,
                p,
                idx,
                s,
                r,
                diag,
                knode,
                react,
                fr,
                sd,
                factor,
                delta,
                stick_column,
                c1,
                c2,
                tol,
                max_it,
                exact_end,
                sc,
            )
            if n_it < 0:
                # Refresh the Newton matrix at the last good state and try once more.
                info = refresh_matrix(
                    d,
                    elem,
                    flags,
                    gs,
                    gw,
                    kb,
                    linear_band,
                    k_lin_band,
                    sqrt_beta,
                    damp_band,
                    mass_band,
                    c1,
                    c2,
                    knode,
                    diag,
                    idx,
                    p,
                    presc,
                    keff,
                    factor,
                    stick_column,
                    scratch,
                )
                if info != 0:
                    sc[SC_STATUS] = NOT_PD
                    sc[SC_FAIL_T] = sc[SC_T]
                    return
                sc[SC_LAST_REFRESH] = sc[SC_T]
                sc[SC_REFRESHES] += 1.0
                _predict(
                    d,
                    v,
                    a,
                    d1,
                    v1,
                    a1,
                    dt,
                    kin[k],
                    top_angle,
                    om1,
                    top_acc,
                    lateral_fixed,
                    top_lateral,
                    idx,
                    pi_mode,
                    comp_on,
                    stick,
                )
                n_it = _newton(
                    d1,
                    v1,
                    a1,
                    mass_band,
                    damp_band,
                    c_rigid,
                    elem,
                    flags,
                    gs,
                    gw,
                    grav,
                    node,
                    p,
                    idx,
                    s,
                    r,
                    diag,
                    knode,
                    react,
                    fr,
                    sd,
                    factor,
                    delta,
                    stick_column,
                    c1,
                    c2,
                    tol,
                    max_it,
                    exact_end,
                    sc,
                )
                if n_it < 0:
                    sc[SC_STATUS] = DIVERGED
                    sc[SC_FAIL_T] = t1
                    return
            total += n_it
            if not stick:
                if v1[bth] * bdir <= vd:
                    stick = True  # speed reached zero within the step: hold the bit
                    continue
                break
            t_hold = react[2]  # torque the rock must supply to hold the bit
            t0 = mus * rb * diag[it.D_WOB]
            if abs(t_hold) > t0:
                stick = False
                bdir = -1.0 if t_hold > 0.0 else 1.0
                continue
            break
        sc[SC_STICK] = 1.0 if stick else 0.0
        sc[SC_DIR] = bdir
        if total > SLOW_STEP_CORRECTIONS:
            sc[SC_SLOW] += 1.0
        if total > itmax:
            itmax = total
        itsum += total
        for i in range(d.shape[0]):
            d[i] = d1[i]
            v[i] = v1[i]
            a[i] = a1[i]
        sc[SC_T] = t1
        sc[SC_STEP] += 1.0
        sc[SC_ANGLE] = top_angle
        sc[SC_LAST_OM] = om1
        if pi_mode:
            sc[SC_PI] = diag[it.D_PI_INT]
        if diag[it.D_HIT] != 0.0:
            hit = 1.0
        if not math.isfinite(d[bw]):
            sc[SC_STATUS] = NON_FINITE
            sc[SC_FAIL_T] = t1
            return
    sc[SC_ITMAX] = itmax
    sc[SC_ITSUM] = itsum
    sc[SC_HIT] = hit


def new_scalars() -> np.ndarray:
    """A zeroed ``sc`` vector."""
    return np.zeros(N_SC)
