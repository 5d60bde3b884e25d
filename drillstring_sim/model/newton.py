"""One time step's predictor and Newton iteration, compiled (issue 11).

``Simulator._solve_step`` decides stick or slip (eq 45); what it runs for each decision is here:
``predict`` (the Newmark predictor with the extrapolated correction, the prescribed DOFs and the
held bit) and ``iterate`` (modified Newton on the exact residual of integrator.py with the
factorised matrix of ``Simulator._refresh``). Compiled as one call each, so that an iteration
does not go back to Python between the residual, its norm and the correction (about a third
of the step time before).

Paper §2.5 (eq 38 with Newmark-beta) solved as MODEL_NOTES.md §5 asks: Newton on the full nonlinear
residual with a reused factorised matrix (modified Newton), iterations bounded, a step that
does not converge reported (-1). Two choices beyond the notes, recorded in docs/model.md
("Predictor"): the predictor extrapolates the last step's correction (only Newton's start
moves; the residual is exact), and inside an output period a correction whose predicted
residual (measured contraction rate x SAFETY) is below the tolerance is accepted without one
more residual evaluation; the last step of every output period is always checked exactly.
"""

from __future__ import annotations

import math

import numpy as np

from . import integrator as it
from ._jit import njit
from .banded import band_solve
from .contact import interior_contact_band
from .integrator import K_ERX, K_ERY, K_INTERIOR, K_LAT_C, K_LAT_K, K_TAN, K_TOR_C

# Safety factor on the measured contraction rate of modified Newton (see ``iterate``).
SAFETY = 4.0
# A Newton correction below this (m or rad) with a residual within ROUNDOFF_FACTOR of the
# tolerance is convergence to round-off (``iterate``).
INCREMENT_FLOOR = 1e-11
ROUNDOFF_FACTOR = 1e4
# Damped iteration (``iterate``): halvings of a correction that did not lower the residual.
MAX_BACKTRACKS = 12

# Prescribed top values: rows (value, rate, acceleration) of the columns below, in the order of
# the DOF array ``top_dofs`` that ``predict`` takes.
TOP_U, TOP_DU, TOP_V, TOP_DV, TOP_TH, TOP_W = range(6)
N_TOP = 6


@njit
def newton_matrix(
    kb, k_lin, sqrt_beta, c_lin, mass, knode, c1, c2, slope_dofs, slopes, presc, damp, keff
):
    """The Newton matrix of a refresh, in one pass over the band (``Simulator._refresh``):

        damp = C_lin + S (K_T - K_lin) S                  (eq 36a + 36b, MODEL_NOTES.md §4)
        keff = K_T + c1 damp + c2 M + the nodal blocks    (Newmark, §2.5)

    ``kb`` the tangent K_T, ``k_lin`` its linear part (k1 + k2 + k3, whose damping is in
    ``c_lin``), ``sqrt_beta`` S per DOF (DampingModel.coupling_band is the same formula). The
    nodal blocks from ``knode`` (the last residual's load slopes): isotropic Morison damping on
    seawater nodes; on wall-contact nodes (eq 44) the 2x2 block k_n e_r e_r^T + (F_n/r) e_t
    e_t^T + c1 c_f g g^T, e_t = (-e_y, e_x), g = (e_t, R) on (u, v, theta): the Hertz stiffness
    acts radially, the rotation of the normal force tangentially, and the regularised friction
    on the slip velocity e_t . v + R theta_dot. The prescribed DOFs ``presc`` get identity rows
    and columns, after the scalar load slopes ``slopes`` (WOB, compensator, top drive) are added
    to the diagonal at ``slope_dofs``.

    The operations are those of the numpy expressions this replaces, in the same order, so the
    matrix is the same to the last bit (tests/test_model_element.py); one compiled call instead
    of a dozen array expressions takes a refresh from about 1.3 to 0.6 ms at 1596 DOF."""
    kd = kb.shape[0] - 1
    n = kb.shape[1]
    for j in range(n):
        for k in range(kd + 1):
            x = kb[k, j] - k_lin[k, j]
            if j + k < n:
                x *= sqrt_beta[j + k] * sqrt_beta[j]
            dk = c_lin[k, j] + x
            damp[k, j] = dk
            keff[k, j] = (kb[k, j] + c1 * dk) + c2 * mass[k, j]
    for j in range(knode.shape[0]):
        ex = knode[j, K_ERX]
        ey = knode[j, K_ERY]
        contact = ex != 0.0 or ey != 0.0
        cf = knode[j, K_LAT_C]
        c = c1 * cf
        kr = knode[j, K_LAT_K]
        kt = knode[j, K_TAN] + c
        iso = 0.0 if contact else c
        iu = 6 * j
        keff[0, iu] += (iso + kr * ex * ex) + kt * ey * ey
        keff[0, iu + 2] += (iso + kr * ey * ey) + kt * ex * ex
        keff[2, iu] += (kr - kt) * ex * ey  # entry (v_j, u_j)
        # friction coupling of the slip velocity: c R e_t on (theta_j, u_j) and (theta_j, v_j),
        # R = sqrt(c_f R^2 / c_f)
        radius = math.sqrt(knode[j, K_TOR_C] / cf) if contact and cf > 0.0 else 0.0
        cr = c * radius if contact else 0.0
        keff[5, iu] += -cr * ey  # (theta_j, u_j): e_t,x = -e_y
        keff[3, iu + 2] += cr * ex  # (theta_j, v_j): e_t,y = e_x
        keff[0, iu + 5] += c1 * knode[j, K_TOR_C]
    # the wall on the interior points of the hole elements (contact.py; none in contact: no-op)
    interior_contact_band(
        knode, K_INTERIOR, c1, keff, np.empty(10, dtype=np.int64), np.empty((10, 10))
    )
    for m in range(slope_dofs.shape[0]):
        keff[0, slope_dofs[m]] += slopes[m]
    for m in range(presc.shape[0]):
        j = presc[m]
        for k in range(kd + 1):
            keff[k, j] = 0.0
            if j - k >= 0:
                keff[k, j - k] = 0.0
        keff[0, j] = 1.0


@njit
def remove_compressed_damping(count, corr, sqrt_beta, c1, free, damp, keff):
    """Take S corr S out of the damping band ``damp`` and c1 S corr S out of the Newton matrix
    ``keff`` (the refresh's, before it is factorised; its rows and columns of the prescribed
    DOFs, ``free`` False, stay the identity's): ``corr`` the compressive tension stiffening of
    the elements compressed past buckling (DampingModel.compressed_correction, issue 25),
    S = diag(sqrt(beta)) as in ``newton_matrix``. ``count`` 0 (no such element, the usual
    case): nothing to do (called at every refresh all the same, so that it is compiled)."""
    if count == 0:
        return
    kd = corr.shape[0] - 1
    n = corr.shape[1]
    for j in range(n):
        for k in range(kd + 1):
            x = corr[k, j]
            if x == 0.0 or j + k >= n:
                continue
            x *= sqrt_beta[j + k] * sqrt_beta[j]
            damp[k, j] -= x
            if free[j] and free[j + k]:
                keff[k, j] -= c1 * x


@njit
def correct(factor, r, delta, stick_column, stick_dof, bit_dof, slip_sigma, d, v, a, c1, c2):
    """Solve K delta = -r, hold the stuck bit (bordered system) or add the slip-torque slope
    sigma e e^T (Sherman-Morrison with the column K^-1 e), update d, v, a (Newmark); returns
    max |delta|."""
    band_solve(factor, r, delta)
    for i in range(delta.shape[0]):
        delta[i] = -delta[i]
    if stick_dof < 0 and slip_sigma != 0.0:
        f = slip_sigma * delta[bit_dof] / (1.0 + slip_sigma * stick_column[bit_dof])
        for i in range(delta.shape[0]):
            delta[i] -= f * stick_column[i]
    if stick_dof >= 0:
        lam = delta[stick_dof] / stick_column[stick_dof]
        for i in range(delta.shape[0]):
            delta[i] -= lam * stick_column[i]
        delta[stick_dof] = 0.0  # exactly, not to round-off: the stuck bit does not move
    it.newmark_update(d, v, a, delta, c1, c2)
    m = 0.0
    for i in range(delta.shape[0]):
        x = abs(delta[i])
        if x > m:
            m = x
    return m


@njit
def _scaled_update(d, v, a, delta, f, c1, c2):
    """The Newmark update (integrator.newmark_update) of the increment f delta."""
    for i in range(d.shape[0]):
        x = f * delta[i]
        d[i] += x
        v[i] += c1 * x
        a[i] += c2 * x


@njit
def predict(
    d0, v0, a0, dt, increment, c1, c2, fixed, top_dofs, top_mask, top, bit_dof, stick, d, v, a
):
    """Start a step: the Newmark predictor from (d0, v0, a0) plus the last step's correction
    ``increment`` (extrapolating the change of acceleration; the residual is exact, so this only
    moves Newton's start), the prescribed DOFs (``fixed`` zero, ``top_dofs[k]`` where
    ``top_mask[k]`` to ``top[:, k]`` = value, rate, acceleration) and, if ``stick``, the bit
    held (its speed zero at the step end, the trapezoidal displacement)."""
    it.newmark_predict(d0, v0, a0, dt, d, v, a)
    it.newmark_update(d, v, a, increment, c1, c2)
    for k in range(fixed.shape[0]):
        j = fixed[k]
        d[j] = 0.0
        v[j] = 0.0
        a[j] = 0.0
    for k in range(top_dofs.shape[0]):
        if top_mask[k]:
            j = top_dofs[k]
            d[j] = top[0, k]
            v[j] = top[1, k]
            a[j] = top[2, k]
    if stick:
        d[bit_dof] = d0[bit_dof] + 0.5 * dt * v0[bit_dof]
        v[bit_dof] = 0.0
        a[bit_dof] = 0.0


@njit
def iterate(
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
    factor,
    delta,
    stick_column,
    stick_dof,
    slip_sigma,
    free,
    c1,
    c2,
    tol,
    max_it,
    exact_end,
    rho,
    react,
    counts,
    damped=False,
):
    """Iterate one step from the predicted (d, v, a) to convergence; returns the number of
    corrections, or -1.

    Modified Newton contracts linearly; its rate ``rho[0]`` is measured whenever two residuals
    are seen in a row. A correction whose predicted residual (rate x safety x current residual)
    is already below the tolerance is accepted without evaluating the residual once more (an
    inexact-Newton acceptance that halves the cost of most steps). With ``exact_end`` (the last
    step of an output period) the residual is always checked, so that the published outputs and
    the reactions ``react`` (top w, top theta, bit theta) are those of a converged state.
    ``counts`` (calls, residual evaluations, corrections) is incremented for the benchmark.

    ``damped`` (the last rung of the re-solve ladder, ``Simulator._subdivided_step``; issue 25):
    a correction that does not lower the residual is taken back by halves (at most
    ``MAX_BACKTRACKS`` times) until it does, and the corrections after it are scaled by the
    factor found, which doubles again (up to 1) after each correction that lowers the residual.
    Modified Newton cycles, without it, where the residual's true slope exceeds twice the
    matrix's: a wall-contact node whose slip velocity crosses the friction regularisation band
    of eq 44 (slope mu F_n / v_reg, beyond the mass term c2 m once F_n is MN, when a buckled
    pipe is pressed on the wall), where the correction flips the friction force each iteration
    (period-2 cycle of the residual seen in issue 25). Every point is checked (no inexact
    acceptance)."""
    top_w = idx[it.I_TOP_W]
    top_th = idx[it.I_TOP_TH]
    bth = idx[it.I_BIT_TH]
    err_prev = -1.0
    inc = math.inf
    omega = 1.0  # damped: the factor of the last correction applied
    counts[0] += 1
    for k in range(max_it + 1):
        it.residual(
            d, v, a, mass_band, damp_band, c_rigid, elem, flags, gauss_s, gauss_w, grav, node,
            p, idx, s, r, diag, knode,
        )  # fmt: skip
        counts[1] += 1
        react[0] = r[top_w]
        react[1] = r[top_th]
        react[2] = r[bth]
        err = it.free_norm(r, free)
        if damped and err_prev > 0.0 and not (err < err_prev):
            # take the last correction back by halves until the residual falls
            for _ in range(MAX_BACKTRACKS):
                half = 0.5 * omega
                _scaled_update(d, v, a, delta, -half, c1, c2)
                omega = half
                it.residual(
                    d, v, a, mass_band, damp_band, c_rigid, elem, flags, gauss_s, gauss_w,
                    grav, node, p, idx, s, r, diag, knode,
                )  # fmt: skip
                counts[1] += 1
                react[0] = r[top_w]
                react[1] = r[top_th]
                react[2] = r[bth]
                err = it.free_norm(r, free)
                if err < err_prev:
                    break
            inc = omega * inc
        elif damped and err_prev > 0.0:
            omega = min(1.0, 2.0 * omega)
        if err_prev > 0.0 and not damped:
            rho[0] = max(err / err_prev, 0.8 * rho[0])
        if err <= tol:
            return k
        if inc <= INCREMENT_FLOOR and err <= ROUNDOFF_FACTOR * tol:
            # the correction is at round-off: the residual is as small as the inertia
            # terms' rounding lets it be (deeply subdivided steps: 4/h^2 M a is large)
            return k
        if not math.isfinite(err) or k == max_it:
            return -1
        inc = correct(factor, r, delta, stick_column, stick_dof, bth, slip_sigma, d, v, a, c1, c2)
        if damped and omega < 1.0:
            # apply omega delta: take back (1 - omega) of the full correction
            _scaled_update(d, v, a, delta, omega - 1.0, c1, c2)
            inc = omega * inc
        counts[2] += 1
        if not exact_end and not damped and SAFETY * rho[0] * err <= tol:
            return k + 1
        err_prev = err
    return -1


@njit
def attempt(
    d0,
    v0,
    a0,
    dt,
    increment,
    fixed,
    top_dofs,
    top_mask,
    top,
    stick,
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
    factor,
    delta,
    stick_column,
    slip_sigma,
    free,
    c1,
    c2,
    tol,
    max_it,
    exact_end,
    rho,
    react,
    counts,
    increment_out,
    status,
    damped=False,
):
    """One attempt at a time step, in one call from Python (issue 11: the per-step cost of
    entering compiled code is paid once, not four times): ``predict`` from (d0, v0, a0) with
    ``increment``, ``iterate`` to convergence (the bit held if ``stick``), then, if it
    converged, the correction it made into ``increment_out`` (``predictor_increment``: what
    the next step extrapolates if this one is accepted) and in ``status[0]`` whether the top
    and bit DOFs are finite (1.0) or not (0.0). Returns ``iterate``'s count or -1.
    ``damped``: ``iterate``'s backtracking (the last rung of the re-solve ladder)."""
    bth = idx[it.I_BIT_TH]
    predict(d0, v0, a0, dt, increment, c1, c2, fixed, top_dofs, top_mask, top, bth, stick, d, v, a)
    stick_dof = bth if stick else -1
    n_it = iterate(
        d, v, a, mass_band, damp_band, c_rigid, elem, flags, gauss_s, gauss_w, grav, node, p,
        idx, s, r, diag, knode, factor, delta, stick_column, stick_dof, slip_sigma,
        free, c1, c2, tol, max_it, exact_end, rho, react, counts, damped,
    )  # fmt: skip
    status[0] = 1.0
    if n_it >= 0:
        it.predictor_increment(d0, v0, a0, dt, d, increment_out)
        for k in range(idx.shape[0]):
            if not math.isfinite(d[idx[k]]):
                status[0] = 0.0
    return n_it
