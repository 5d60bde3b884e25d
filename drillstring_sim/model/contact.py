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
