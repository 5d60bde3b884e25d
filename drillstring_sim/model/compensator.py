"""Passive heave compensator at the top of the string (A25 corrected, MODEL_NOTES.md §6).

Stroke s = w_top - w_platform (z down). Upward force on the string:

    F_T = F_T0 + k_T s + B |s_dot|^alpha sign(s_dot) + F_active (+ end stops),
    k_T = A_c^2 P0 a / V0,

(A25's k_r, c_l, m_l read k_T, c_T, m_T; the lumped top mass m_T is in the mass matrix). F_T0 is
the hook load of the static equilibrium, so s(0) = 0 (P0*A_c = 780 kN is not that load). The
damper's slope is infinite at s_dot = 0; it is made linear below ``v_reg``.
"""

from __future__ import annotations

import math

from ._jit import njit


def gas_spring_stiffness(
    piston_area_m2: float, initial_pressure_pa: float, gas_volume_m3: float, heat_ratio: float
) -> float:
    """k_T = A_c^2 P0 a / V0 (N/m)."""
    return piston_area_m2**2 * initial_pressure_pa * heat_ratio / gas_volume_m3


@njit
def damper_force(rate_m_s, coefficient, exponent, v_reg_m_s):
    """B |s_dot|^alpha sign(s_dot), linear below v_reg; returns (force, dforce/drate)."""
    speed = abs(rate_m_s)
    if speed >= v_reg_m_s:
        f = coefficient * speed**exponent
        return math.copysign(f, rate_m_s), exponent * f / speed
    slope = coefficient * v_reg_m_s ** (exponent - 1.0)
    return slope * rate_m_s, slope


@njit
def compensator_force(
    stroke_m,
    stroke_rate_m_s,
    f_static_n,
    k_gas_n_m,
    coefficient,
    exponent,
    v_reg_m_s,
    stroke_min_m,
    stroke_max_m,
    stop_stiffness_n_m,
):
    """Upward force on the string (N), its stroke and rate derivatives, and whether an end stop
    is engaged. ``stroke_min_m >= stroke_max_m`` means no end stops."""
    fd, cd = damper_force(stroke_rate_m_s, coefficient, exponent, v_reg_m_s)
    force = f_static_n + k_gas_n_m * stroke_m + fd
    k = k_gas_n_m
    hit = False
    if stroke_min_m < stroke_max_m:
        if stroke_m > stroke_max_m:
            force += stop_stiffness_n_m * (stroke_m - stroke_max_m)
            k += stop_stiffness_n_m
            hit = True
        elif stroke_m < stroke_min_m:
            force += stop_stiffness_n_m * (stroke_m - stroke_min_m)
            k += stop_stiffness_n_m
            hit = True
    return force, k, cd, hit
