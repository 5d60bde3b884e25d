"""Morison sea loads on the seawater section (eq 43, MODEL_NOTES.md §7).

Per unit length, with the relative velocity (the paper's + v_s is a sign error that would make
drag a negative damping):

    f = rho_w A_o C_M a_fluid - rho_w A_o (C_M - 1) a_s + 1/2 C_D rho_w D_o |v_rel| v_rel,
    v_rel = v_current + v_wave - v_s.

The -(C_M - 1) rho_w A_o a_s term is the added mass, carried by the mass matrix (mass.py). The
distributed load is lumped on the nodes with their tributary length.
"""

from __future__ import annotations

import math

from ._jit import njit


@njit
def morison_node(vsx, vsy, ufx, ufy, afx, afy, rho_kg_m3, cd, cm, od_m, length_m):
    """Lumped Morison force on one node and the drag damping coefficient.

    Returns (fx, fy, c) with the force in N and c = dF/dv_s magnitude (N s/m) along v_rel, used
    as the damping estimate for the Newton matrix."""
    rx = ufx - vsx
    ry = ufy - vsy
    speed = math.sqrt(rx * rx + ry * ry)
    kd = 0.5 * cd * rho_kg_m3 * od_m * length_m
    ki = rho_kg_m3 * cm * 0.25 * math.pi * od_m * od_m * length_m
    fx = kd * speed * rx + ki * afx
    fy = kd * speed * ry + ki * afy
    return fx, fy, 2.0 * kd * speed
