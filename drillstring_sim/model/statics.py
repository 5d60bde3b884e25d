"""Static initialisation (eq 46, §2.7, MODEL_NOTES.md §10).

The nonlinear static equilibrium under gravity (buoyed weight), the bit reaction W_b0, the
platform offset S(0) at the top and the current drag with v_s = 0, with the top axial DOF held,
is solved by Newton's method with the exact tangent and load stepping on the lateral loads, to a
relative residual ``tol``. Its top reaction is the hook load F_T0 and its bit position w_b0.
(The paper's fixed-point iteration on K_i(D) D = F converges to the same state.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from . import integrator as it
from .banded import N_MASS_DIAGONALS, constrain_band, new_band, new_band_rows
from .contact import interior_contact_band
from .element import GAUSS_S, GAUSS_W, tangent_band
from .mesh import DOF_PER_NODE, DU, DV, U, V
from .system import N_CLEAR, N_CUR, N_ECLEAR, N_HOLE, N_KH, StringSystem


class StaticSolveError(RuntimeError):
    """The static equilibrium could not be found (at set-up, t = 0)."""

    t_s = 0.0


@dataclass(frozen=True)
class StaticState:
    """Static equilibrium: displacements and the reactions that define the operating point."""

    d: np.ndarray
    hook_load_n: float  # F_T0
    bit_position_m: float  # w_b0
    top_torque_nm: float
    iterations: int
    relative_residual: float


def solve_static(
    system: StringSystem,
    p: np.ndarray,
    idx: np.ndarray,
    prescribed: np.ndarray,
    prescribed_values: np.ndarray,
    *,
    tol: float,
    extra_load: np.ndarray | None = None,
    bit_torque_nm: float = 0.0,
    max_iterations: int = 60,
    n_load_steps: int = 8,
) -> StaticState:
    """Newton on f_int(d) - F(d) = 0 with the bit force W_b0 (rock spring off), no waves,
    no compensator and no damping; ``prescribed`` DOFs take ``prescribed_values`` scaled by the
    load factor. ``extra_load`` (external, z down) and ``bit_torque_nm`` (eq 45 slip torque held
    constant, for a start from steady rotation) are optional."""
    n = system.n_dofs
    ps = p.copy()
    ps[it.P_KC] = 0.0  # W_b = W_b0 whatever the bit position
    ps[it.P_WAVE_H] = 0.0
    ps[it.P_COMP_ON] = 0.0
    ps[it.P_TD_PI] = 0.0
    ps[it.P_REL_TORSION] = 0.0
    # no mass, no damping: zero matrices in the layouts of the dynamic residual (the compact
    # mass diagonals, the row-major damping band), so that numba compiles the residual once for
    # both (a start-up's compile time, issue 22); zeros in any layout add exactly +0.0
    zero_mass = np.zeros((N_MASS_DIAGONALS, n))
    zero_damping = new_band_rows(n)
    zero = np.zeros(n)
    s = np.zeros(it.N_S)
    s[it.S_BIT_STICK] = 1.0  # no slip torque from the kernel; a given one is added below
    free = np.ones(n, dtype=bool)
    free[prescribed] = False
    d = np.zeros(n)
    r = np.zeros(n)
    diag = np.zeros(it.N_D)
    knode = np.zeros((system.mesh.n_nodes, it.N_KNODE))
    grav_scale = max(float(np.max(np.abs(system.gravity_load_n))), p[it.P_W0], 1.0)
    node_full = system.node.copy()
    extra = np.zeros(n) if extra_load is None else extra_load
    total_iters = 0
    rel = np.inf
    # Stage 0: axial only (lateral loads off); then ramp the lateral loads.
    lateral = np.zeros(n, dtype=bool)
    for kind in (U, DU, V, DV):
        lateral[kind::DOF_PER_NODE] = True
    lam_prev = 0.0
    # The lateral load of the hole inclination (system.py) acts in full from the start, with
    # the hole nodes started on the low-side wall: the Hertz law (eq 44) has no stiffness at
    # zero penetration, and the hole section is decoupled laterally from the seawater section
    # by the wellhead (eq 42), so Newton converges from there and not from the axis. Only the
    # seawater section's lateral loads (current, offset) are ramped.
    load = system.gravity_load_n + extra
    hole_nodes = np.nonzero(system.node[:, N_HOLE] != 0.0)[0]
    in_sea = np.zeros(n, dtype=bool)
    in_sea[DOF_PER_NODE * np.nonzero(system.node[:, N_HOLE] == 0.0)[0][:, None] + np.arange(4)] = (
        True
    )
    ramped = lateral & in_sea
    g_u = system.gravity_load_n[DOF_PER_NODE * hole_nodes]
    g_v = system.gravity_load_n[DOF_PER_NODE * hole_nodes + 2]
    g_r = np.hypot(g_u, g_v)
    if hole_nodes.size and np.any(g_r > 0.0):
        kh = system.node[hole_nodes, N_KH]
        r0 = system.node[hole_nodes, N_CLEAR] + (g_r / kh) ** (2.0 / 3.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            d[DOF_PER_NODE * hole_nodes] = np.where(g_r > 0, r0 * g_u / g_r, 0.0)
            d[DOF_PER_NODE * hole_nodes + 2] = np.where(g_r > 0, r0 * g_v / g_r, 0.0)

    def evaluate(x: np.ndarray, node: np.ndarray) -> float:
        it.residual(
            x,
            zero,
            zero,
            zero_mass,
            zero_damping,
            zero,
            system.elem,
            system.flags,
            GAUSS_S,
            GAUSS_W,
            load,
            node,
            ps,
            idx,
            s,
            r,
            diag,
            knode,
        )
        r[system.bit_th] += bit_torque_nm
        reactions[:] = r
        return it.free_norm(r, free) / grav_scale

    reactions = np.zeros(n)
    # The one-way and linear modes mask rows of the gradient (element.py): their Jacobian is not
    # the symmetric tangent of the energy, so Newton uses a finite-difference banded Jacobian.
    exact_tangent = system.cfg.numerics.coupling == "two_way"
    mu_lm = 10.0
    kb = new_band(n)

    def stages():
        """The load steps without the wall on the elements' interior points (contact.py), then,
        only if the equilibrium found has an interior point beyond its clearance and
        allowance, one more solve at full load with it: where it does not act, the static
        state is the one found without it, to the bit."""
        for lam in np.linspace(0.0, 1.0, n_load_steps + 1):
            yield lam, False
        evaluate(d, node_full)
        if diag[it.D_NINTERIOR] > 0:
            yield 1.0, True

    for lam, interior_wall in stages():
        node = node_full.copy()
        node[:, N_CUR] *= lam
        if not interior_wall:
            node[:, N_ECLEAR] = 0.0
        if lam_prev > 0.0:  # the previous lateral solution, scaled: exact for a linear string
            d[ramped] *= lam / lam_prev
        d[prescribed] = lam * prescribed_values
        lam_prev = lam
        rel = evaluate(d, node)
        for _ in range(max_iterations):
            if not np.isfinite(rel):
                raise StaticSolveError(f"static residual is not finite at load factor {lam}")
            if rel <= tol:
                break
            if exact_tangent:
                kb = new_band(n)
                tangent_band(d, system.elem, system.flags, GAUSS_S, GAUSS_W, kb)
                # wall contact (eq 44): its radial stiffness on u and v, as in the Newton
                # matrix of the time stepping (the residual is exact)
                ex, ey = knode[:, it.K_ERX], knode[:, it.K_ERY]
                kr, kt = knode[:, it.K_LAT_K], knode[:, it.K_TAN]
                kb[0, U::DOF_PER_NODE] += kr * ex * ex + kt * ey * ey
                kb[0, V::DOF_PER_NODE] += kr * ey * ey + kt * ex * ex
                kb[2, U::DOF_PER_NODE] += (kr - kt) * ex * ey
                interior_contact_band(
                    knode, it.K_INTERIOR, 0.0, kb, np.empty(10, dtype=np.int64), np.empty((10, 10))
                )
                constrain_band(kb, prescribed)
                delta = _solve_sym_band(kb, -r)
            else:
                r_here = r.copy()
                delta = _fd_newton_step(lambda x, nd=node: (evaluate(x, nd), r)[1], d, r_here, free)
                r[:] = r_here
            # Backtracking line search on the residual norm.
            step = 1.0
            r_start = r.copy()
            for _ls in range(12):
                trial = d + step * delta
                rel_trial = evaluate(trial, node)
                if np.isfinite(rel_trial) and rel_trial < rel:
                    break
                step *= 0.5
            if step < 0.1 and exact_tangent:
                # Little descent along the Newton step: the tangent is indefinite (compressed
                # collars before they reach the wall) or the Hertz wall contact (eq 44), with
                # no stiffness at zero penetration, makes it overshoot into the wall.
                # Levenberg-Marquardt steps (K + mu M_diag) delta = -r instead.
                r[:] = r_start
                lm = _lm_step(lambda x, nd=node: evaluate(x, nd), d, r, rel, kb, system, mu_lm)
                mu_lm = lm[2]
                if lm[1] < rel_trial:
                    trial, rel_trial = lm[0], lm[1]
                else:
                    rel_trial = evaluate(trial, node)
            d = trial
            rel = rel_trial
            total_iters += 1
        else:
            hint = ""
            if system.cfg.numerics.coupling in ("i1", "linear"):
                hint = (
                    f"; coupling mode {system.cfg.numerics.coupling!r} gives the lateral DOFs no "
                    "tension stiffness, so the seawater section cannot carry the current and "
                    "the platform offset (switch them off to use this mode)"
                )
            raise StaticSolveError(
                f"static equilibrium not reached at load factor {lam} after {max_iterations} "
                f"Newton iterations (relative residual {rel:.3e}, tolerance {tol:.1e}){hint}"
            )
    return StaticState(
        d=d,
        hook_load_n=-float(reactions[system.top_w]),
        bit_position_m=float(d[system.bit_w]),
        top_torque_nm=float(reactions[system.top_th]),
        iterations=total_iters,
        relative_residual=float(rel),
    )


def _lm_step(evaluate, d, r, rel, kb, system, mu):
    """One Levenberg-Marquardt step: (K + mu diag(M)) delta = -r with mu (1/s^2) raised until
    the residual falls (at most 30 tries); returns (d, relative residual, next mu)."""
    m_diag = system.mass_band[0]
    r0 = r.copy()
    for _ in range(30):
        kl = kb.copy()
        kl[0] += mu * m_diag
        delta = _solve_sym_band(kl, -r0)
        trial = d + delta
        rel_trial = evaluate(trial)
        if np.isfinite(rel_trial) and rel_trial < rel:
            return trial, rel_trial, max(mu / 3.0, 1e-6)
        mu *= 4.0
    return trial, rel_trial, mu


def _solve_sym_band(kb: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Symmetric banded solve; falls back to banded LU where the tangent is not positive
    definite (a load step past a limit point)."""
    try:
        return scipy.linalg.solveh_banded(kb, rhs, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        kd, n = kb.shape[0] - 1, kb.shape[1]
        ab = np.zeros((2 * kd + 1, n))
        for k in range(kd + 1):
            ab[kd + k, : n - k] = kb[k, : n - k]  # A[j + k, j]
            ab[kd - k, k:] = kb[k, : n - k]  # A[j - k, j] = A[j, j - k]
        return scipy.linalg.solve_banded((kd, kd), ab, rhs, check_finite=False)


def _fd_newton_step(
    residual_of, d: np.ndarray, r0: np.ndarray, free: np.ndarray, kd: int = 11
) -> np.ndarray:
    """Newton step -J^{-1} r0 with the banded Jacobian of the residual by finite differences.

    Columns 2 kd + 1 apart do not share rows of a band matrix of half-bandwidth kd, so the whole
    Jacobian costs 2 kd + 1 residual evaluations (column colouring). Prescribed DOFs get identity
    rows and columns."""
    n = d.size
    width = 2 * kd + 1
    ab = np.zeros((width, n))  # scipy general band storage: ab[kd + i - j, j] = J[i, j]
    scale = np.maximum(np.abs(d), 1e-3)
    for colour in range(width):
        cols = np.arange(colour, n, width)
        cols = cols[free[cols]]
        if cols.size == 0:
            continue
        h = 1e-7 * scale[cols]
        x = d.copy()
        x[cols] += h
        dr = (residual_of(x) - r0).copy()
        for j, hj in zip(cols, h, strict=True):
            lo, hi = max(0, j - kd), min(n, j + kd + 1)
            ab[kd + np.arange(lo, hi) - j, j] = dr[lo:hi] / hj
    fixed = np.nonzero(~free)[0]
    for j in fixed:
        lo, hi = max(0, j - kd), min(n, j + kd + 1)
        ab[kd + np.arange(lo, hi) - j, j] = 0.0
        ab[kd, j] = 1.0
    for i in fixed:  # zero row i: entries (i, j) for j in [i - kd, i + kd]
        for j in range(max(0, i - kd), min(n, i + kd + 1)):
            ab[kd + i - j, j] = 0.0 if i != j else 1.0
    rhs = np.where(free, -r0, 0.0)
    return scipy.linalg.solve_banded((kd, kd), ab, rhs, check_finite=False)
