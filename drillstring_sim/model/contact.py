"""Hertz wellbore contact with wall friction in the hole (eq 44, MODEL_NOTES.md §8).

Radial displacement r = sqrt(u^2 + v^2), clearance c = (d_hole - D_o)/2. For r > c the wall pushes
the string back toward the hole axis with F_n = K_h (r - c)^(3/2), K_h = 1.9 E b^2 / D_o sqrt(b/D_o)
(b the wall thickness; the printed units do not work out and K_h is taken numerically as
N/m^1.5, MODEL_NOTES.md §8). Friction mu_w F_n opposes the slip velocity of the contact point,
R theta_dot plus the whirl velocity, with the sign regularised linearly below ``v_reg``; the
friction torque arm is the outer radius D_o/2 (the paper prints the inner one).
"""

from __future__ import annotations

import math

from ._jit import njit


def hertz_stiffness(youngs_modulus_pa: float, od_m: float, id_m: float) -> float:
    """K_h of eq 44 (N/m^1.5)."""
    b = 0.5 * (od_m - id_m)
    return 1.9 * youngs_modulus_pa * b * b / od_m * math.sqrt(b / od_m)


@njit
def wall_contact(u, v, du, dv, dth, clearance_m, kh, mu, radius_m, v_reg_m_s):
    """Contact force on one node.

    Returns (fx, fy, torque, fn, kn, c_fric): lateral force components and torque on the string,
    the normal force, the normal stiffness dF_n/dr and the friction damping for the Newton
    matrix: the slope mu F_n / v_reg inside the regularisation band and the secant
    mu F_n / |v_slip| outside it. (With the exact slope, zero outside the band, Newton iterates
    of a node whose contact point should roll on the wall hop across the band and the friction
    force flips every iteration; the secant slope damps them. The residual is exact.)"""
    r = math.sqrt(u * u + v * v)
    pen = r - clearance_m
    if pen <= 0.0 or r == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    fn = kh * pen * math.sqrt(pen)
    kn = 1.5 * kh * math.sqrt(pen)
    erx = u / r
    ery = v / r
    # tangential unit vector e_t = z x e_r (z down, right-handed x, y, z)
    etx = -ery
    ety = erx
    v_slip = du * etx + dv * ety + radius_m * dth
    if v_slip > v_reg_m_s:
        sgn = 1.0
        c_fric = mu * fn / v_slip
    elif v_slip < -v_reg_m_s:
        sgn = -1.0
        c_fric = -mu * fn / v_slip
    else:
        sgn = v_slip / v_reg_m_s
        c_fric = mu * fn / v_reg_m_s
    ft = -mu * fn * sgn
    fx = -fn * erx + ft * etx
    fy = -fn * ery + ft * ety
    return fx, fy, ft * radius_m, fn, kn, c_fric


# ---------------------------------------------------------------------------------------------
# The wall along an element's interior (issue 25).
#
# Eq 44 is applied at the nodes (MODEL_NOTES.md §8, docs/model.md item 8): each node carries the
# Hertz law of its tributary length. That lumping stands for the wall along the whole element as
# long as the element's interior follows its nodes; an element bowed between them (compressed
# beyond its own buckling load, 31-123 kN for a 20 m length of 5 in pipe, by the wave of a bit
# landing on bottom; a BHA pressed with MN) passes through the wall between its nodes, where
# no wall acts: in the fuzz sequences of issue 25 such elements reached 0.3 m beyond the
# wall at 8-13 m/s and the time step could not be solved. The wall therefore also acts on two
# interior points of every hole element, s = 1/3 and 2/3 of its length (they see both a bow,
# u ~ s(1 - s), at 89 % of its peak and an S shape, u ~ s(1 - s)(1 - 2s), at 77 %), with the
# same Hertz law and friction, each for a third of the element's length, on the penetration
# beyond the element's clearance plus an allowance: the interior sag that the nodal lumping
# already tolerates at rest (at most 4 mm, on 20 m elements; 0.7 mm on 10 m ones) is left to
# it, so that a string lying on the wall is modelled as before, to the bit. The point values
# use the element's cubic Hermite (u, v) and linear (theta) shape functions of eq 27, and the
# forces go back to the element's DOFs through the same functions (virtual work).

INTERIOR_POINTS = (1.0 / 3.0, 2.0 / 3.0)
N_INTERIOR = 2
# Beyond the clearance, the interior points of an element may pass the wall by this fraction of
# the clearance before the wall acts on them (the sag of the nodal lumping at rest, above).
INTERIOR_ALLOWANCE_FRACTION = 0.1
# Per interior point, the Newton-matrix data written by the residual (columns of a knode row,
# from the point's base column): normal stiffness dF_n/dr, friction damping, e_r (x, y),
# F_n / r, torque arm, element length.
KI_K, KI_C, KI_ERX, KI_ERY, KI_TAN, KI_RAD, KI_LEN = range(7)
N_KI = 7


@njit
def hermite_values(s, length_m):
    """Cubic Hermite values of eq 27 at s = z/l on (w_1, w_1', w_2, w_2')."""
    s2 = s * s
    s3 = s2 * s
    return (
        1.0 - 3.0 * s2 + 2.0 * s3,
        length_m * (s - 2.0 * s2 + s3),
        3.0 * s2 - 2.0 * s3,
        length_m * (s3 - s2),
    )


# interior_bound's relative margin: far above its rounding (a few ulp), so that a bound within
# the clearance is one of the exact values too
BOUND_MARGIN = 1e-9


@njit
def interior_bound(d, b, length_m):
    """A bound of |(u, v)| along the whole element whose DOFs start at ``b``: (u, v)(s) =
    h_1 P_1 + h_2 T_1 + h_3 P_2 + h_4 T_2 with P the nodal (u, v), T the nodal (u', v'),
    h_1 + h_3 = 1 with both >= 0 and |h_2|, |h_4| <= 4 l / 27 on [0, 1], so |(u, v)| <=
    max(|P_1|, |P_2|) + 4 l / 27 (|T_1| + |T_2|), raised by ``BOUND_MARGIN``. Within the
    clearance (the usual case, a string lying on the wall or clear of it) no interior point can
    touch: the result is the one of the exact test of ``interior_wall_contact``, to the bit, at
    a fraction of its cost. (A 1-norm bound, issue 25's first, let 72 of the 145 hole elements
    of the default 10 m mesh on average to the exact test: a string lying on the wall at an
    angle has |u| + |v| up to sqrt(2) times its radius.)"""
    p1 = math.sqrt(d[b] * d[b] + d[b + 2] * d[b + 2])
    p2 = math.sqrt(d[b + 6] * d[b + 6] + d[b + 8] * d[b + 8])
    t1 = math.sqrt(d[b + 1] * d[b + 1] + d[b + 3] * d[b + 3])
    t2 = math.sqrt(d[b + 7] * d[b + 7] + d[b + 9] * d[b + 9])
    return (max(p1, p2) + (4.0 / 27.0) * length_m * (t1 + t2)) * (1.0 + BOUND_MARGIN)


@njit
def interior_wall_contact(
    d, v, e, length_m, clearance_m, kh, mu, radius_m, v_reg_m_s, r, knode, col0
):
    """The wall on the interior points of hole element ``e`` (DOFs 6e .. 6e + 11): adds the
    forces to the residual ``r`` (r -= f), writes the Newton-matrix data of each point into
    ``knode[e, col0 + k N_KI + ...]`` (e_r zero where the point is clear of the wall) and returns
    (points in contact, largest normal force, wall torque). ``clearance_m`` includes the
    allowance (``INTERIOR_ALLOWANCE_FRACTION``)."""
    b = 6 * e
    n_on = 0
    fn_max = 0.0
    torque = 0.0
    for k in range(N_INTERIOR):  # e_r = 0 marks a point clear of the wall (contact_band)
        knode[e, col0 + k * N_KI + KI_ERX] = 0.0
        knode[e, col0 + k * N_KI + KI_ERY] = 0.0
    if interior_bound(d, b, length_m) <= clearance_m:
        return n_on, fn_max, torque
    for k in range(N_INTERIOR):
        base = col0 + k * N_KI
        s = INTERIOR_POINTS[k]
        h = hermite_values(s, length_m)
        u = h[0] * d[b] + h[1] * d[b + 1] + h[2] * d[b + 6] + h[3] * d[b + 7]
        w = h[0] * d[b + 2] + h[1] * d[b + 3] + h[2] * d[b + 8] + h[3] * d[b + 9]
        if u * u + w * w <= clearance_m * clearance_m:
            continue
        du = h[0] * v[b] + h[1] * v[b + 1] + h[2] * v[b + 6] + h[3] * v[b + 7]
        dw = h[0] * v[b + 2] + h[1] * v[b + 3] + h[2] * v[b + 8] + h[3] * v[b + 9]
        dth = (1.0 - s) * v[b + 5] + s * v[b + 11]
        fx, fy, tq, fn, kn, cf = wall_contact(
            u, w, du, dw, dth, clearance_m, kh, mu, radius_m, v_reg_m_s
        )
        if fn <= 0.0:
            continue
        for i in range(4):
            loc = i if i < 2 else i + 4  # local u DOFs 0, 1, 6, 7
            r[b + loc] -= h[i] * fx
            r[b + loc + 2] -= h[i] * fy
        r[b + 5] -= (1.0 - s) * tq
        r[b + 11] -= s * tq
        rr = math.sqrt(u * u + w * w)
        knode[e, base + KI_K] = kn
        knode[e, base + KI_C] = cf
        knode[e, base + KI_ERX] = u / rr
        knode[e, base + KI_ERY] = w / rr
        knode[e, base + KI_TAN] = fn / rr
        knode[e, base + KI_RAD] = radius_m
        knode[e, base + KI_LEN] = length_m
        n_on += 1
        if fn > fn_max:
            fn_max = fn
        torque += tq
    return n_on, fn_max, torque


@njit
def interior_contact_band(knode, col0, c1, band, g, m):
    """Add the Newton-matrix blocks of the interior wall points (``interior_wall_contact``) to
    the lower band ``band`` (half-bandwidth 11): per point the 2x2 lateral block
    k_n e_r e_r^T + (F_n / r + c1 c_f) e_t e_t^T spread over the element's eight lateral DOFs
    by the Hermite values, and the friction damping c1 c_f g g^T coupling the slip velocity
    e_t . v + R theta_dot to the two theta DOFs (linear shape). ``c1`` = 0: no damping (statics).
    ``g`` (10 ints), ``m`` (10 x 10): scratch."""
    kd = band.shape[0] - 1
    for e in range(knode.shape[0]):
        for k in range(N_INTERIOR):
            base = col0 + k * N_KI
            ex = knode[e, base + KI_ERX]
            ey = knode[e, base + KI_ERY]
            if ex == 0.0 and ey == 0.0:
                continue
            s = INTERIOR_POINTS[k]
            h = hermite_values(s, knode[e, base + KI_LEN])
            c = c1 * knode[e, base + KI_C]
            kr = knode[e, base + KI_K]
            kt = knode[e, base + KI_TAN] + c
            cr = c * knode[e, base + KI_RAD]
            b = 6 * e
            # local DOFs: 0-3 u (u1, u1', u2, u2'), 4-7 v, 8-9 theta (theta1, theta2)
            vec_u = (kr * ex * ex + kt * ey * ey, (kr - kt) * ex * ey)
            for i in range(4):
                loc = i if i < 2 else i + 4
                g[i] = b + loc
                g[4 + i] = b + loc + 2
            g[8] = b + 5
            g[9] = b + 11
            buu = vec_u[0]
            buv = vec_u[1]
            bvv = kr * ey * ey + kt * ex * ex
            tsh = (1.0 - s, s)
            for i in range(4):
                for j in range(4):
                    hij = h[i] * h[j]
                    m[i, j] = buu * hij
                    m[4 + i, 4 + j] = bvv * hij
                    m[i, 4 + j] = buv * hij
                    m[4 + j, i] = buv * hij
            for a in range(2):
                for i in range(4):
                    m[8 + a, i] = -cr * ey * tsh[a] * h[i]  # e_t,x = -e_y
                    m[i, 8 + a] = m[8 + a, i]
                    m[8 + a, 4 + i] = cr * ex * tsh[a] * h[i]  # e_t,y = e_x
                    m[4 + i, 8 + a] = m[8 + a, 4 + i]
                for b2 in range(2):
                    m[8 + a, 8 + b2] = cr * knode[e, base + KI_RAD] * tsh[a] * tsh[b2]
            for i in range(10):
                for j in range(10):
                    row = g[i]
                    col = g[j]
                    if row >= col and row - col <= kd:
                        band[row - col, col] += m[i, j]
