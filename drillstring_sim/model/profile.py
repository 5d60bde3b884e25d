"""The whole string at one instant, for 3-D views (``Simulator.string_profile``; node/visual.py
draws it): node positions, contact with the wall and the axial force per element. Read-only: a
function of the state and the set-up arrays, never on the stepping path."""

from __future__ import annotations

import numpy as np

from .element import EL_EA, EL_L, GAUSS_S, GAUSS_W
from .mesh import DOF_PER_NODE, DU, DV, U, V, W
from .system import N_CLEAR, N_HOLE, StringSystem


def string_profile(
    system: StringSystem, d: np.ndarray, t_s: float
) -> dict[str, np.ndarray | float]:
    """The whole string at state ``d`` and time ``t_s``: model frame, z down from the rig floor.

    Keys: ``t_s``; per node ``node_z_m`` (undeformed depth), ``u_m``, ``v_m`` (lateral
    displacement), ``w_m`` (axial displacement, down positive, from the unstretched string:
    the node is at depth ``node_z_m + w_m``), ``in_hole`` (below the mudline, where eq 44
    applies), ``contact`` (touching the wall: |(u, v)| beyond the clearance, eq 44); per
    element ``axial_force_n`` (tension positive): the axial part of dV/dw' of the corrected
    energy, N = EA (a + xi (3/2 a^2 + c_ax m/2)) with a = w', m the element mean of
    u'^2 + v'^2 (MODEL_NOTES.md §3, element.py), the small EI terms left out.
    """
    sys_ = system
    nodes = d.reshape(-1, DOF_PER_NODE)
    length = sys_.elem[:, EL_L]
    a = (nodes[1:, W] - nodes[:-1, W]) / length
    m = np.zeros_like(length)
    for s_g, w_g in zip(GAUSS_S, GAUSS_W, strict=True):
        # first z-derivatives of the cubic Hermite functions of eq 27 at s = z/l
        dn = ((6 * s_g * s_g - 6 * s_g) / length, 1 - 4 * s_g + 3 * s_g * s_g)
        dn = (*dn, -dn[0], 3 * s_g * s_g - 2 * s_g)
        for lat, slope in ((U, DU), (V, DV)):
            p = (
                dn[0] * nodes[:-1, lat]
                + dn[1] * nodes[:-1, slope]
                + dn[2] * nodes[1:, lat]
                + dn[3] * nodes[1:, slope]
            )
            m += w_g * p * p
    xi, c_ax = float(sys_.flags[0]), float(sys_.flags[1])
    in_hole = sys_.node[:, N_HOLE] != 0.0
    radial = np.hypot(nodes[:, U], nodes[:, V])
    return {
        "t_s": float(t_s),
        "node_z_m": sys_.mesh.node_z_m.copy(),
        "u_m": nodes[:, U].copy(),
        "v_m": nodes[:, V].copy(),
        "w_m": nodes[:, W].copy(),
        "in_hole": in_hole,
        "contact": in_hole & (radial > sys_.node[:, N_CLEAR]),
        "axial_force_n": sys_.elem[:, EL_EA] * (a + xi * (1.5 * a * a + 0.5 * c_ax * m)),
    }
