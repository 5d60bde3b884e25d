"""The 2-node, 12-DOF ALT-coupled drill-string element (eqs 25-32, MODEL_NOTES.md §3).

The strain energy per unit length is written once (``energy_density``) in terms of the six strain
measures s = (a, p, q, P, Q, t) = (w', u', v', u'', v'', theta_z'):

    EA/2 (a^2 + xi a (p^2 + q^2 + a^2)) + G I_p/2 t^2 + EI/2 (P^2 + Q^2)
    + xi (EI a t^2 + 3/2 EI a (P^2 + Q^2) + (E - G) I t (p Q - P q))

which is eq 25 with the EI bracket corrected (3w'u'^2 -> 3w'u''^2, MODEL_NOTES.md §3), plus
the quartic terms of the same Green strain, xi EA (a^4/8 + a^2 (p^2 + q^2)/4), and one
element-level term, xi EA l/8 m^2 with m = (1/l) int (p^2 + q^2) dz the element mean of the
squared slope. The paper drops that term of the Green strain as higher order, but it is of the
same order as the xi EA/2 a (p^2 + q^2) term it keeps (the tension strain a ~ 1e-3 is of the
order of p^2 in the seawater section). Without it the lateral stiffness of an element under a
given tension N is EA a = N - EA m/2, which turns negative at slopes of ~0.05 rad: the static
problem of eq 46 has a limit point and the top elements, where the string leaves the clamped top
(eq 39) at ~0.1-0.2 rad when the platform drifts fast, become unstable. With it the axial part of
the energy is EA l/2 (a + m/2)^2 + EA/2 a^3 per element: the von Karman energy with the
element-averaged membrane strain (the usual cure for membrane locking of a linear axial and cubic
lateral interpolation), the axial force is N = EA (a + m/2 + 3a^2/2), constant along the element,
and the lateral stiffness is N. With the quartic terms the axial energy is EA l/2 E^2,
E = a + (a^2 + m)/2, the Green membrane strain: zero for a rigid rotation and bounded below
(truncated after the cubic terms, a rigid rotation by theta released ~EA l theta^6/16, and a
tensioned element leaning beyond ~0.25 rad lost its lateral stiffness: issue 9); the lateral
tension is EA E and N = EA E (1 + a). These deviations are recorded in docs/model.md.

The element internal force f = dV/dd and tangent K = d2V/dd2 follow from the gradient and
Hessian in s, integrated with 3-point Gauss quadrature over the cubic-Hermite / linear shape
functions of eq 27 (exact for this energy). This is the two-way coupling of §2.5 done exactly;
the one-way variants (i = 1, i = 2 of eq 31) and the linear model (xi = 0) are masks on the force
rows:

* ``two_way``: full gradient;
* ``i1`` (lateral and torsional motion drive the axial DOFs): axial rows keep every term, the
  lateral/torsional rows lose the tension-dependent terms (and the membrane term);
* ``i2`` (tension stiffens the lateral and torsional DOFs): lateral/torsional rows keep every term,
  the axial rows keep only EA a + 3/2 EA a^2 (k7), the lateral rows drop the membrane term (whose
  role is to carry the axial shortening the i2 axial rows no longer see);
* ``linear``: xi = 0.

The Hessian used for the Newton matrix is always that of the full energy (symmetric); Newton
converges on the masked residual. The coupling damping of eq 36b is built from this tangent in
damping.py.

Two implementations: a vectorised numpy one over elements and Gauss points (the reference, dense
B matrices) and a compiled loop that uses the sparsity of B (2 or 4 non-zeros per strain row).
Tests check that they agree.
"""

from __future__ import annotations

import numpy as np

from ._jit import njit

# Strain measure indices.
SA, SP, SQ, SPP, SQQ, ST = range(6)

# Element property columns (per element, see ``element_properties``).
EL_L, EL_EA, EL_EI, EL_GJ, EL_EGI = range(5)
N_EL_COLS = 5

COUPLING_MODES = ("two_way", "i1", "i2", "linear")

# 3-point Gauss-Legendre on [0, 1].
GAUSS_S = np.array([0.5 - 0.5 * np.sqrt(0.6), 0.5, 0.5 + 0.5 * np.sqrt(0.6)])
GAUSS_W = np.array([5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0])

# Local DOF positions (eq 27 order u1 u1' v1 v1' w1 th1 u2 u2' v2 v2' w2 th2).
U_LOC = np.array([0, 1, 6, 7])
V_LOC = np.array([2, 3, 8, 9])
W_LOC = np.array([4, 10])
T_LOC = np.array([5, 11])


def coupling_flags(mode: str) -> np.ndarray:
    """(xi, c_ax, c_lt): nonlinearity factor and the two one-way masks for ``mode``."""
    table = {
        "two_way": (1.0, 1.0, 1.0),
        "i1": (1.0, 1.0, 0.0),
        "i2": (1.0, 0.0, 1.0),
        "linear": (0.0, 0.0, 0.0),
    }
    if mode not in table:
        raise ValueError(f"coupling mode {mode!r} not in {COUPLING_MODES}")
    return np.array(table[mode])


def element_properties(
    length_m: np.ndarray,
    ea_n: np.ndarray,
    ei_nm2: np.ndarray,
    gj_nm2: np.ndarray,
    egi_nm2: np.ndarray,
) -> np.ndarray:
    """Pack per-element stiffness data into the (n_el, N_EL_COLS) array the kernels use."""
    return np.column_stack([length_m, ea_n, ei_nm2, gj_nm2, egi_nm2]).astype(np.float64)


def hermite_derivatives(s: float, length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second z-derivatives of the cubic Hermite functions of eq 27 at s = z/l."""
    ll = length_m
    dn = np.array(
        [(-6 * s + 6 * s**2) / ll, 1 - 4 * s + 3 * s**2, (6 * s - 6 * s**2) / ll, 3 * s**2 - 2 * s]
    )
    ddn = np.array(
        [(-6 + 12 * s) / ll**2, (-4 + 6 * s) / ll, (6 - 12 * s) / ll**2, (6 * s - 2) / ll]
    )
    return dn, ddn


# ---------------------------------------------------------------------------------------------
# The energy and its derivatives in strain space (one place for the physics).
# ---------------------------------------------------------------------------------------------


def energy_density(s: np.ndarray, props: np.ndarray, xi: float) -> np.ndarray:
    """Corrected eq 25 strain energy per unit length, with the quartic Green-strain terms;
    ``s`` (..., 6), ``props`` (..., 5). The element-level membrane term is ``membrane_energy``."""
    a, p, q, pp, qq, t = (s[..., k] for k in range(6))
    ea, ei, gj, egi = props[..., EL_EA], props[..., EL_EI], props[..., EL_GJ], props[..., EL_EGI]
    return (
        0.5 * ea * (a**2 + xi * a * (p**2 + q**2 + a**2))
        + xi * ea * (0.125 * a**4 + 0.25 * a**2 * (p**2 + q**2))
        + 0.5 * gj * t**2
        + 0.5 * ei * (pp**2 + qq**2)
        + xi * (ei * a * t**2 + 1.5 * ei * a * (pp**2 + qq**2) + egi * t * (p * qq - pp * q))
    )


def membrane_energy(
    mean_slope2: np.ndarray, ea: np.ndarray, length_m: np.ndarray, xi: float
) -> np.ndarray:
    """Element term xi EA l/8 m^2, m = (1/l) int (u'^2 + v'^2) dz (see the module docstring)."""
    return xi * 0.125 * ea * length_m * mean_slope2**2


@njit
def _gradient(a, p, q, pp, qq, t, ea, ei, gj, egi, xi, c_ax, c_lt, m):
    """dV/ds of the corrected eq 25 (with the quartic Green-strain terms) and the one-way
    masks, plus the membrane term's part at this Gauss point (``m`` = element mean of
    u'^2 + v'^2), for the strain measures s = (a, p, q, pp, qq, t) as scalars (the element loop
    keeps everything in registers); returns the six components."""
    g0 = ea * a + xi * (
        1.5 * ea * a * a
        + c_ax
        * (
            0.5 * ea * (a * a * a + (1.0 + a) * (p * p + q * q))
            + ei * t * t
            + 1.5 * ei * (pp * pp + qq * qq)
        )
    )
    lat2 = 0.5 * c_ax * c_lt * ea * m
    g1 = xi * (c_lt * ea * (a + 0.5 * a * a) * p + lat2 * p + egi * t * qq)
    g2 = xi * (c_lt * ea * (a + 0.5 * a * a) * q + lat2 * q - egi * t * pp)
    g3 = ei * pp + xi * (c_lt * 3.0 * ei * a * pp - egi * t * q)
    g4 = ei * qq + xi * (c_lt * 3.0 * ei * a * qq + egi * t * p)
    g5 = gj * t + xi * (c_lt * 2.0 * ei * a * t + egi * (p * qq - pp * q))
    return g0, g1, g2, g3, g4, g5


@njit
def strain_hessian(s, ea, ei, gj, egi, xi, m, h):
    """d2V/ds2 of the full (two-way) energy into ``h`` (6x6). Of the membrane term only the
    pointwise part m EA/2 (B_p B_p + B_q B_q) is here; its rank-one part is added per element
    by the callers."""
    a = s[0]
    p = s[1]
    q = s[2]
    pp = s[3]
    qq = s[4]
    t = s[5]
    for i in range(6):
        for j in range(6):
            h[i, j] = 0.0
    h[0, 0] = ea
    h[3, 3] = ei
    h[4, 4] = ei
    h[5, 5] = gj
    if xi == 0.0:
        return
    # w-w (k7, and the quartic Green-strain terms)
    h[0, 0] += xi * ea * (3.0 * a + 1.5 * a * a + 0.5 * (p * p + q * q))
    # u-w (k4, k5)
    h[0, 1] = h[1, 0] = xi * ea * (1.0 + a) * p
    h[0, 2] = h[2, 0] = xi * ea * (1.0 + a) * q
    h[0, 3] = h[3, 0] = xi * 3.0 * ei * pp
    h[0, 4] = h[4, 0] = xi * 3.0 * ei * qq
    h[1, 1] += xi * ea * (a + 0.5 * a * a + 0.5 * m)
    h[2, 2] += xi * ea * (a + 0.5 * a * a + 0.5 * m)
    h[3, 3] += xi * 3.0 * ei * a
    h[4, 4] += xi * 3.0 * ei * a
    # w-theta (k6)
    h[0, 5] = h[5, 0] = xi * 2.0 * ei * t
    h[5, 5] += xi * 2.0 * ei * a
    # u-theta (k8)
    h[1, 4] = h[4, 1] = xi * egi * t
    h[2, 3] = h[3, 2] = -xi * egi * t
    h[1, 5] = h[5, 1] = xi * egi * qq
    h[2, 5] = h[5, 2] = -xi * egi * pp
    h[3, 5] = h[5, 3] = -xi * egi * q
    h[4, 5] = h[5, 4] = xi * egi * p


# ---------------------------------------------------------------------------------------------
# Compiled element loops.
# ---------------------------------------------------------------------------------------------


@njit
def _strain_rows(s_gauss, length, dn, ddn, idx, val):
    """Sparse B rows at one Gauss point: row r touches idx[r, :n] with values val[r, :n]."""
    inv_l = 1.0 / length
    idx[0, 0] = 4
    idx[0, 1] = 10
    val[0, 0] = -inv_l
    val[0, 1] = inv_l
    idx[5, 0] = 5
    idx[5, 1] = 11
    val[5, 0] = -inv_l
    val[5, 1] = inv_l
    ublk = (0, 1, 6, 7)
    vblk = (2, 3, 8, 9)
    for k in range(4):
        idx[1, k] = ublk[k]
        val[1, k] = dn[k]
        idx[2, k] = vblk[k]
        val[2, k] = dn[k]
        idx[3, k] = ublk[k]
        val[3, k] = ddn[k]
        idx[4, k] = vblk[k]
        val[4, k] = ddn[k]


@njit
def _shape(s, length, dn, ddn):
    ll = length
    dn[0] = (-6.0 * s + 6.0 * s * s) / ll
    dn[1] = 1.0 - 4.0 * s + 3.0 * s * s
    dn[2] = (6.0 * s - 6.0 * s * s) / ll
    dn[3] = 3.0 * s * s - 2.0 * s
    ddn[0] = (-6.0 + 12.0 * s) / (ll * ll)
    ddn[1] = (-4.0 + 6.0 * s) / ll
    ddn[2] = (6.0 - 12.0 * s) / (ll * ll)
    ddn[3] = (6.0 * s - 2.0) / ll


@njit
def internal_force(d, elem, flags, gauss_s, gauss_w, f):
    """Add the element internal forces dV/dd of every element to the global vector ``f``.

    The shape-function derivatives are recomputed only where the element length changes (a
    section boundary), and each element's forces are summed over its Gauss points before
    they are added to ``f`` (issue 11: 16 -> ~9 us at 265 elements). With the model's 3-point
    rule the Gauss loop is unrolled (``_internal_force_3``, the same bits)."""
    if gauss_s.shape[0] == 3:
        _internal_force_3(d, elem, flags, gauss_s, gauss_w, f)
    else:
        _internal_force_any(d, elem, flags, gauss_s, gauss_w, f)


@njit
def _internal_force_any(d, elem, flags, gauss_s, gauss_w, f):
    """``internal_force`` for any Gauss rule."""
    n_el = elem.shape[0]
    ng = gauss_s.shape[0]
    xi = flags[0]
    c_ax = flags[1]
    c_lt = flags[2]
    dn = np.empty((ng, 4))
    ddn = np.empty((ng, 4))
    sp = np.empty(ng)
    sq = np.empty(ng)
    last_length = -1.0
    for e in range(n_el):
        b = 6 * e
        length = elem[e, 0]
        ea = elem[e, 1]
        ei = elem[e, 2]
        gj = elem[e, 3]
        egi = elem[e, 4]
        if length != last_length:
            for k in range(ng):
                _shape(gauss_s[k], length, dn[k], ddn[k])
            last_length = length
        inv_l = 1.0 / length
        a = (d[b + 10] - d[b + 4]) * inv_l
        t = (d[b + 11] - d[b + 5]) * inv_l
        u0 = d[b]
        u1 = d[b + 1]
        u2 = d[b + 6]
        u3 = d[b + 7]
        v0 = d[b + 2]
        v1 = d[b + 3]
        v2 = d[b + 8]
        v3 = d[b + 9]
        m = 0.0  # element mean of u'^2 + v'^2 (membrane term)
        for k in range(ng):
            sp[k] = dn[k, 0] * u0 + dn[k, 1] * u1 + dn[k, 2] * u2 + dn[k, 3] * u3
            sq[k] = dn[k, 0] * v0 + dn[k, 1] * v1 + dn[k, 2] * v2 + dn[k, 3] * v3
            m += gauss_w[k] * (sp[k] * sp[k] + sq[k] * sq[k])
        fa = 0.0
        ft = 0.0
        f0 = f1 = f2 = f3 = f6 = f7 = f8 = f9 = 0.0
        for k in range(ng):
            wl = gauss_w[k] * length
            pp = ddn[k, 0] * u0 + ddn[k, 1] * u1 + ddn[k, 2] * u2 + ddn[k, 3] * u3
            qq = ddn[k, 0] * v0 + ddn[k, 1] * v1 + ddn[k, 2] * v2 + ddn[k, 3] * v3
            g0, g1, g2, g3, g4, g5 = _gradient(
                a, sp[k], sq[k], pp, qq, t, ea, ei, gj, egi, xi, c_ax, c_lt, m
            )
            fa += wl * g0
            ft += wl * g5
            cu0 = wl * g1
            cu1 = wl * g3
            cv0 = wl * g2
            cv1 = wl * g4
            f0 += cu0 * dn[k, 0] + cu1 * ddn[k, 0]
            f1 += cu0 * dn[k, 1] + cu1 * ddn[k, 1]
            f6 += cu0 * dn[k, 2] + cu1 * ddn[k, 2]
            f7 += cu0 * dn[k, 3] + cu1 * ddn[k, 3]
            f2 += cv0 * dn[k, 0] + cv1 * ddn[k, 0]
            f3 += cv0 * dn[k, 1] + cv1 * ddn[k, 1]
            f8 += cv0 * dn[k, 2] + cv1 * ddn[k, 2]
            f9 += cv0 * dn[k, 3] + cv1 * ddn[k, 3]
        f[b] += f0
        f[b + 1] += f1
        f[b + 2] += f2
        f[b + 3] += f3
        f[b + 4] -= fa * inv_l
        f[b + 5] -= ft * inv_l
        f[b + 6] += f6
        f[b + 7] += f7
        f[b + 8] += f8
        f[b + 9] += f9
        f[b + 10] += fa * inv_l
        f[b + 11] += ft * inv_l


@njit
def _internal_force_3(d, elem, flags, gauss_s, gauss_w, f):
    """``internal_force`` for a 3-point Gauss rule with its loop over the points unrolled by
    hand: the 24 shape-function derivatives stay in registers across elements and the points'
    slopes and sums are locals instead of small arrays. The same operations in the same order
    as the generic loop, so the same bits (tests/test_model_speed.py); faster (issue 11)."""
    n_el = elem.shape[0]
    xi = flags[0]
    c_ax = flags[1]
    c_lt = flags[2]
    w0 = gauss_w[0]
    w1 = gauss_w[1]
    w2 = gauss_w[2]
    dn = np.empty((3, 4))
    ddn = np.empty((3, 4))
    # dn[k, i] as aki, ddn[k, i] as bki
    a00 = a01 = a02 = a03 = a10 = a11 = a12 = a13 = a20 = a21 = a22 = a23 = 0.0
    b00 = b01 = b02 = b03 = b10 = b11 = b12 = b13 = b20 = b21 = b22 = b23 = 0.0
    last_length = -1.0
    for e in range(n_el):
        b = 6 * e
        length = elem[e, 0]
        ea = elem[e, 1]
        ei = elem[e, 2]
        gj = elem[e, 3]
        egi = elem[e, 4]
        if length != last_length:
            for k in range(3):
                _shape(gauss_s[k], length, dn[k], ddn[k])
            a00, a01, a02, a03 = dn[0, 0], dn[0, 1], dn[0, 2], dn[0, 3]
            a10, a11, a12, a13 = dn[1, 0], dn[1, 1], dn[1, 2], dn[1, 3]
            a20, a21, a22, a23 = dn[2, 0], dn[2, 1], dn[2, 2], dn[2, 3]
            b00, b01, b02, b03 = ddn[0, 0], ddn[0, 1], ddn[0, 2], ddn[0, 3]
            b10, b11, b12, b13 = ddn[1, 0], ddn[1, 1], ddn[1, 2], ddn[1, 3]
            b20, b21, b22, b23 = ddn[2, 0], ddn[2, 1], ddn[2, 2], ddn[2, 3]
            last_length = length
        inv_l = 1.0 / length
        a = (d[b + 10] - d[b + 4]) * inv_l
        t = (d[b + 11] - d[b + 5]) * inv_l
        u0 = d[b]
        u1 = d[b + 1]
        u2 = d[b + 6]
        u3 = d[b + 7]
        v0 = d[b + 2]
        v1 = d[b + 3]
        v2 = d[b + 8]
        v3 = d[b + 9]
        sp0 = a00 * u0 + a01 * u1 + a02 * u2 + a03 * u3
        sq0 = a00 * v0 + a01 * v1 + a02 * v2 + a03 * v3
        sp1 = a10 * u0 + a11 * u1 + a12 * u2 + a13 * u3
        sq1 = a10 * v0 + a11 * v1 + a12 * v2 + a13 * v3
        sp2 = a20 * u0 + a21 * u1 + a22 * u2 + a23 * u3
        sq2 = a20 * v0 + a21 * v1 + a22 * v2 + a23 * v3
        m = 0.0  # element mean of u'^2 + v'^2 (membrane term)
        m += w0 * (sp0 * sp0 + sq0 * sq0)
        m += w1 * (sp1 * sp1 + sq1 * sq1)
        m += w2 * (sp2 * sp2 + sq2 * sq2)
        fa = 0.0
        ft = 0.0
        f0 = f1 = f2 = f3 = f6 = f7 = f8 = f9 = 0.0
        # Gauss point 0
        wl = w0 * length
        pp = b00 * u0 + b01 * u1 + b02 * u2 + b03 * u3
        qq = b00 * v0 + b01 * v1 + b02 * v2 + b03 * v3
        g0, g1, g2, g3, g4, g5 = _gradient(
            a, sp0, sq0, pp, qq, t, ea, ei, gj, egi, xi, c_ax, c_lt, m
        )
        fa += wl * g0
        ft += wl * g5
        cu0 = wl * g1
        cu1 = wl * g3
        cv0 = wl * g2
        cv1 = wl * g4
        f0 += cu0 * a00 + cu1 * b00
        f1 += cu0 * a01 + cu1 * b01
        f6 += cu0 * a02 + cu1 * b02
        f7 += cu0 * a03 + cu1 * b03
        f2 += cv0 * a00 + cv1 * b00
        f3 += cv0 * a01 + cv1 * b01
        f8 += cv0 * a02 + cv1 * b02
        f9 += cv0 * a03 + cv1 * b03
        # Gauss point 1
        wl = w1 * length
        pp = b10 * u0 + b11 * u1 + b12 * u2 + b13 * u3
        qq = b10 * v0 + b11 * v1 + b12 * v2 + b13 * v3
        g0, g1, g2, g3, g4, g5 = _gradient(
            a, sp1, sq1, pp, qq, t, ea, ei, gj, egi, xi, c_ax, c_lt, m
        )
        fa += wl * g0
        ft += wl * g5
        cu0 = wl * g1
        cu1 = wl * g3
        cv0 = wl * g2
        cv1 = wl * g4
        f0 += cu0 * a10 + cu1 * b10
        f1 += cu0 * a11 + cu1 * b11
        f6 += cu0 * a12 + cu1 * b12
        f7 += cu0 * a13 + cu1 * b13
        f2 += cv0 * a10 + cv1 * b10
        f3 += cv0 * a11 + cv1 * b11
        f8 += cv0 * a12 + cv1 * b12
        f9 += cv0 * a13 + cv1 * b13
        # Gauss point 2
        wl = w2 * length
        pp = b20 * u0 + b21 * u1 + b22 * u2 + b23 * u3
        qq = b20 * v0 + b21 * v1 + b22 * v2 + b23 * v3
        g0, g1, g2, g3, g4, g5 = _gradient(
            a, sp2, sq2, pp, qq, t, ea, ei, gj, egi, xi, c_ax, c_lt, m
        )
        fa += wl * g0
        ft += wl * g5
        cu0 = wl * g1
        cu1 = wl * g3
        cv0 = wl * g2
        cv1 = wl * g4
        f0 += cu0 * a20 + cu1 * b20
        f1 += cu0 * a21 + cu1 * b21
        f6 += cu0 * a22 + cu1 * b22
        f7 += cu0 * a23 + cu1 * b23
        f2 += cv0 * a20 + cv1 * b20
        f3 += cv0 * a21 + cv1 * b21
        f8 += cv0 * a22 + cv1 * b22
        f9 += cv0 * a23 + cv1 * b23
        f[b] += f0
        f[b + 1] += f1
        f[b + 2] += f2
        f[b + 3] += f3
        f[b + 4] -= fa * inv_l
        f[b + 5] -= ft * inv_l
        f[b + 6] += f6
        f[b + 7] += f7
        f[b + 8] += f8
        f[b + 9] += f9
        f[b + 10] += fa * inv_l
        f[b + 11] += ft * inv_l


@njit
def tangent_band(d, elem, flags, gauss_s, gauss_w, k_band):
    """Add the element tangents d2V/dd2 to ``k_band`` (symmetric lower band storage,
    ab[i - j, j] = A[i, j]). Only the lower triangle of each element tangent is formed (the
    entries the band holds, each summed in the same order as the full product: the same bits,
    in about 0.85 of the time; issue 11)."""
    n_el = elem.shape[0]
    ng = gauss_s.shape[0]
    xi = flags[0]
    dn = np.empty(4)
    ddn = np.empty(4)
    s = np.empty((ng, 6))
    h = np.empty((6, 6))
    idx = np.zeros((ng, 6, 4), dtype=np.int64)
    val = np.zeros((ng, 6, 4))
    nnz = (2, 4, 4, 4, 4, 2)
    ke = np.empty((12, 12))
    gv = np.empty(12)
    for e in range(n_el):
        b = 6 * e
        length = elem[e, 0]
        ea = elem[e, 1]
        ei = elem[e, 2]
        gj = elem[e, 3]
        egi = elem[e, 4]
        inv_l = 1.0 / length
        for i in range(12):
            gv[i] = 0.0
            for j in range(12):
                ke[i, j] = 0.0
        m = 0.0
        for k in range(ng):
            _shape(gauss_s[k], length, dn, ddn)
            _strain_rows(gauss_s[k], length, dn, ddn, idx[k], val[k])
            s[k, 0] = (d[b + 10] - d[b + 4]) * inv_l
            s[k, 5] = (d[b + 11] - d[b + 5]) * inv_l
            for r in range(1, 5):
                acc = 0.0
                for mm in range(4):
                    acc += val[k, r, mm] * d[b + idx[k, r, mm]]
                s[k, r] = acc
            m += gauss_w[k] * (s[k, 1] * s[k, 1] + s[k, 2] * s[k, 2])
            # gv = mean of (u' B_u' + v' B_v'): the membrane term's rank-one part
            for mm in range(4):
                gv[idx[k, 1, mm]] += gauss_w[k] * s[k, 1] * val[k, 1, mm]
                gv[idx[k, 2, mm]] += gauss_w[k] * s[k, 2] * val[k, 2, mm]
        for k in range(ng):
            wl = gauss_w[k] * length
            strain_hessian(s[k], ea, ei, gj, egi, xi, m, h)
            for r in range(6):
                for c in range(6):
                    hrc = h[r, c]
                    if hrc == 0.0:
                        continue
                    for mm in range(nnz[r]):
                        im = idx[k, r, mm]
                        vm = wl * val[k, r, mm]
                        for n in range(nnz[c]):
                            jn = idx[k, c, n]
                            if jn > im:
                                break  # (idx rows ascend) the band holds the lower triangle
                            vv = vm * val[k, c, n]
                            ke[im, jn] += hrc * vv
        kr = xi * ea * length
        for i in range(12):
            for j in range(i + 1):
                ke[i, j] += kr * gv[i] * gv[j]
        for i in range(12):
            for j in range(i + 1):
                k_band[i - j, b + j] += ke[i, j]


# ---------------------------------------------------------------------------------------------
# numpy reference (dense B, einsum over elements and Gauss points).
# ---------------------------------------------------------------------------------------------


def b_matrices(elem: np.ndarray) -> np.ndarray:
    """Dense strain-displacement matrices B (n_el, n_gauss, 6, 12) of eq 27."""
    n_el = elem.shape[0]
    bm = np.zeros((n_el, GAUSS_S.size, 6, 12))
    for e in range(n_el):
        ll = elem[e, EL_L]
        for k, s in enumerate(GAUSS_S):
            dn, ddn = hermite_derivatives(s, ll)
            bm[e, k, SA, W_LOC] = (-1.0 / ll, 1.0 / ll)
            bm[e, k, ST, T_LOC] = (-1.0 / ll, 1.0 / ll)
            bm[e, k, SP, U_LOC] = dn
            bm[e, k, SQ, V_LOC] = dn
            bm[e, k, SPP, U_LOC] = ddn
            bm[e, k, SQQ, V_LOC] = ddn
    return bm


def element_dofs(d: np.ndarray, n_el: int) -> np.ndarray:
    """Element DOF vectors (n_el, 12) from the global vector (elements are contiguous)."""
    idx = 6 * np.arange(n_el)[:, None] + np.arange(12)[None, :]
    return d[idx]


def strains_numpy(d: np.ndarray, elem: np.ndarray, bm: np.ndarray) -> np.ndarray:
    """Strain measures at every Gauss point (n_el, n_gauss, 6)."""
    return np.einsum("egrk,ek->egr", bm, element_dofs(d, elem.shape[0]))


def mean_slope2_numpy(s: np.ndarray) -> np.ndarray:
    """Element mean of u'^2 + v'^2 from the Gauss-point strains (n_el,)."""
    return np.einsum("eg,g->e", s[..., SP] ** 2 + s[..., SQ] ** 2, GAUSS_W)


def strain_energy_numpy(d: np.ndarray, elem: np.ndarray, flags: np.ndarray) -> float:
    """Total strain energy V (eq 23/25 corrected, plus the membrane term) of the string."""
    bm = b_matrices(elem)
    s = strains_numpy(d, elem, bm)
    dens = energy_density(s, elem[:, None, :], flags[0])
    memb = membrane_energy(mean_slope2_numpy(s), elem[:, EL_EA], elem[:, EL_L], flags[0])
    return float(np.einsum("eg,g,e->", dens, GAUSS_W, elem[:, EL_L]) + memb.sum())


def _gradient_numpy(
    s: np.ndarray, props: np.ndarray, flags: np.ndarray, m: np.ndarray
) -> np.ndarray:
    xi, c_ax, c_lt = flags
    a, p, q, pp, qq, t = (s[..., k] for k in range(6))
    ea, ei, gj, egi = (props[..., k] for k in (EL_EA, EL_EI, EL_GJ, EL_EGI))
    g = np.empty_like(s)
    g[..., SA] = ea * a + xi * (
        1.5 * ea * a**2
        + c_ax
        * (0.5 * ea * (a**3 + (1 + a) * (p**2 + q**2)) + ei * t**2 + 1.5 * ei * (pp**2 + qq**2))
    )
    lat2 = 0.5 * c_ax * c_lt * ea * m
    g[..., SP] = xi * (c_lt * ea * (a + 0.5 * a**2) * p + lat2 * p + egi * t * qq)
    g[..., SQ] = xi * (c_lt * ea * (a + 0.5 * a**2) * q + lat2 * q - egi * t * pp)
    g[..., SPP] = ei * pp + xi * (c_lt * 3 * ei * a * pp - egi * t * q)
    g[..., SQQ] = ei * qq + xi * (c_lt * 3 * ei * a * qq + egi * t * p)
    g[..., ST] = gj * t + xi * (c_lt * 2 * ei * a * t + egi * (p * qq - pp * q))
    return g


def internal_force_numpy(d: np.ndarray, elem: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """Reference f_int = dV/dd (with the coupling masks) by einsum."""
    n_el = elem.shape[0]
    bm = b_matrices(elem)
    s = strains_numpy(d, elem, bm)
    g = _gradient_numpy(s, elem[:, None, :], flags, mean_slope2_numpy(s)[:, None])
    fe = np.einsum("egrk,egr,g,e->ek", bm, g, GAUSS_W, elem[:, EL_L])
    f = np.zeros(6 * (n_el + 1))
    idx = 6 * np.arange(n_el)[:, None] + np.arange(12)[None, :]
    np.add.at(f, idx, fe)
    return f


def tangent_dense_numpy(d: np.ndarray, elem: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """Reference global tangent as a dense matrix (tests only)."""
    n_el = elem.shape[0]
    bm = b_matrices(elem)
    s = strains_numpy(d, elem, bm)
    h = np.empty((*s.shape[:2], 6, 6))
    m = mean_slope2_numpy(s)
    for e in range(n_el):
        for k in range(s.shape[1]):
            strain_hessian(s[e, k], *elem[e, 1:5], flags[0], m[e], h[e, k])
    wl = GAUSS_W[None, :] * elem[:, EL_L][:, None]
    ke = np.einsum("egrk,egrs,egsl,eg->ekl", bm, h, bm, wl)
    # rank-one part of the membrane term: xi EA l gv gv^T, gv = mean(u' B_u' + v' B_v')
    w3 = GAUSS_W[None, :, None]
    gv = np.einsum("eg,egk->ek", s[..., SP], bm[:, :, SP, :] * w3) + np.einsum(
        "eg,egk->ek", s[..., SQ], bm[:, :, SQ, :] * w3
    )
    ke = ke + flags[0] * (elem[:, EL_EA] * elem[:, EL_L])[:, None, None] * np.einsum(
        "ek,el->ekl", gv, gv
    )
    n = 6 * (n_el + 1)
    kg = np.zeros((n, n))
    for e in range(n_el):
        sl = slice(6 * e, 6 * e + 12)
        kg[sl, sl] += ke[e]
    return kg


# ---------------------------------------------------------------------------------------------
# The tension-stiffening part of the tangent of elements compressed past buckling (issue 25).
# ---------------------------------------------------------------------------------------------


@njit
def _element_tangent_lower(d, b, length, ea, ei, gj, egi, xi, gauss_s, gauss_w, zero_axial, ke):
    """Lower triangle of one element's tangent d2V/dd2 into ``ke`` (12 x 12, zeroed here), as
    ``tangent_band`` forms it; with ``zero_axial`` at zero axial strain w' (the other strains
    as they are)."""
    ng = gauss_s.shape[0]
    dn = np.empty(4)
    ddn = np.empty(4)
    s = np.empty((ng, 6))
    h = np.empty((6, 6))
    idx = np.zeros((ng, 6, 4), dtype=np.int64)
    val = np.zeros((ng, 6, 4))
    nnz = (2, 4, 4, 4, 4, 2)
    gv = np.zeros(12)
    inv_l = 1.0 / length
    for i in range(12):
        for j in range(12):
            ke[i, j] = 0.0
    m = 0.0
    for k in range(ng):
        _shape(gauss_s[k], length, dn, ddn)
        _strain_rows(gauss_s[k], length, dn, ddn, idx[k], val[k])
        s[k, 0] = 0.0 if zero_axial else (d[b + 10] - d[b + 4]) * inv_l
        s[k, 5] = (d[b + 11] - d[b + 5]) * inv_l
        for r in range(1, 5):
            acc = 0.0
            for mm in range(4):
                acc += val[k, r, mm] * d[b + idx[k, r, mm]]
            s[k, r] = acc
        m += gauss_w[k] * (s[k, 1] * s[k, 1] + s[k, 2] * s[k, 2])
        for mm in range(4):
            gv[idx[k, 1, mm]] += gauss_w[k] * s[k, 1] * val[k, 1, mm]
            gv[idx[k, 2, mm]] += gauss_w[k] * s[k, 2] * val[k, 2, mm]
    for k in range(ng):
        wl = gauss_w[k] * length
        strain_hessian(s[k], ea, ei, gj, egi, xi, m, h)
        for r in range(6):
            for c in range(6):
                hrc = h[r, c]
                if hrc == 0.0:
                    continue
                for mm in range(nnz[r]):
                    im = idx[k, r, mm]
                    vm = wl * val[k, r, mm]
                    for n in range(nnz[c]):
                        jn = idx[k, c, n]
                        if jn > im:
                            break
                        vv = vm * val[k, c, n]
                        ke[im, jn] += hrc * vv
    kr = xi * ea * length
    for i in range(12):
        for j in range(i + 1):
            ke[i, j] += kr * gv[i] * gv[j]


@njit
def element_axial_force(d, e, elem, xi, gauss_s, gauss_w):
    """Axial force N (tension positive, constant along the element) of element ``e``:
    N = EA (a + xi (3/2 a^2 + 1/2 a^3 + (1 + a) m/2)), a = w', m the element mean of
    u'^2 + v'^2 (the corrected energy of MODEL_NOTES.md §3 with the Green membrane strain;
    the small EI terms left out, as ``Simulator.string_profile`` reports it)."""
    b = 6 * e
    length = elem[e, 0]
    ea = elem[e, 1]
    a = (d[b + 10] - d[b + 4]) / length
    m = 0.0
    dn = np.empty(4)
    ddn = np.empty(4)
    for k in range(gauss_s.shape[0]):
        _shape(gauss_s[k], length, dn, ddn)
        p = dn[0] * d[b] + dn[1] * d[b + 1] + dn[2] * d[b + 6] + dn[3] * d[b + 7]
        q = dn[0] * d[b + 2] + dn[1] * d[b + 3] + dn[2] * d[b + 8] + dn[3] * d[b + 9]
        m += gauss_w[k] * (p * p + q * q)
    return ea * (a + xi * (1.5 * a * a + 0.5 * a * a * a + 0.5 * (1.0 + a) * m))


@njit
def compressed_tension_stiffening(d, elem, flags, gauss_s, gauss_w, limit_n, k_band, worst):
    """Add to ``k_band`` (lower band, zeroed by the caller) K_e(d) - K_e(d at w' = 0) of every
    element whose compression exceeds ``limit_n[e]`` (its section's buckling load,
    damping.py): the tangent's part that the axial strain of a compressed element contributes
    (tension stiffening of eq 32b turned negative: k42, k52, k62, k7 and the axial parts of
    the coupling blocks). Returns the number of such elements. A quick test on EA w' skips the
    others (m >= 0 only adds tension). ``worst`` (2): the element whose compression is the
    largest multiple of its limit and that multiple (-1, 0 when there is none)."""
    xi = flags[0]
    count = 0
    worst[0] = -1.0
    worst[1] = 0.0
    ke = np.empty((12, 12))
    k0 = np.empty((12, 12))
    for e in range(elem.shape[0]):
        b = 6 * e
        length = elem[e, 0]
        ea = elem[e, 1]
        a = (d[b + 10] - d[b + 4]) / length
        if ea * (a + xi * (1.5 * a * a + 0.5 * a * a * a)) >= -limit_n[e]:
            continue
        axial = element_axial_force(d, e, elem, xi, gauss_s, gauss_w)
        if axial >= -limit_n[e]:
            continue
        count += 1
        if -axial / limit_n[e] > worst[1]:
            worst[0] = e
            worst[1] = -axial / limit_n[e]
        ei = elem[e, 2]
        gj = elem[e, 3]
        egi = elem[e, 4]
        _element_tangent_lower(d, b, length, ea, ei, gj, egi, xi, gauss_s, gauss_w, False, ke)
        _element_tangent_lower(d, b, length, ea, ei, gj, egi, xi, gauss_s, gauss_w, True, k0)
        for i in range(12):
            for j in range(i + 1):
                k_band[i - j, b + j] += ke[i, j] - k0[i, j]
    return count
