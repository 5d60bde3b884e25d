"""Element mass and linear stiffness matrices by direction (eq 32a, MODEL_NOTES.md §2).

m1 + m2: lateral (translational rho*A plus rotary rho*I), with the internal fluid rho_fi*A_i and
the hydrodynamic added mass C_a*rho*A_o added to the translational part (MODEL_NOTES.md §2, eq 43
corrected: C_a = C_M - 1 in the sea, C_a = 1 with the annulus fluid in the hole); m3: axial;
m4: torsional (I_p = 2I). k1, k2, k3 are the linear bending, axial and torsional stiffnesses of
eq 32a. The closed forms below are the exact integrals of the eq 27 shape functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .element import T_LOC, U_LOC, V_LOC, W_LOC


def _hermite_mass(m_per_l: float, ll: float) -> np.ndarray:
    return (
        m_per_l
        * ll
        / 420.0
        * np.array(
            [
                [156.0, 22 * ll, 54.0, -13 * ll],
                [22 * ll, 4 * ll**2, 13 * ll, -3 * ll**2],
                [54.0, 13 * ll, 156.0, -22 * ll],
                [-13 * ll, -3 * ll**2, -22 * ll, 4 * ll**2],
            ]
        )
    )


def _rotary_mass(rho_i: float, ll: float) -> np.ndarray:
    return (
        rho_i
        / (30.0 * ll)
        * np.array(
            [
                [36.0, 3 * ll, -36.0, 3 * ll],
                [3 * ll, 4 * ll**2, -3 * ll, -(ll**2)],
                [-36.0, -3 * ll, 36.0, -3 * ll],
                [3 * ll, -(ll**2), -3 * ll, 4 * ll**2],
            ]
        )
    )


def _bending(ei: float, ll: float) -> np.ndarray:
    return (
        ei
        / ll**3
        * np.array(
            [
                [12.0, 6 * ll, -12.0, 6 * ll],
                [6 * ll, 4 * ll**2, -6 * ll, 2 * ll**2],
                [-12.0, -6 * ll, 12.0, -6 * ll],
                [6 * ll, 2 * ll**2, -6 * ll, 4 * ll**2],
            ]
        )
    )


def _linear_mass(m_per_l: float, ll: float) -> np.ndarray:
    return m_per_l * ll / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])


def _linear_stiff(k: float, ll: float) -> np.ndarray:
    return k / ll * np.array([[1.0, -1.0], [-1.0, 1.0]])


@dataclass(frozen=True)
class DirectionalMatrices:
    """Element matrices (n_el, 12, 12) split by direction, for mass and Rayleigh damping."""

    m_lateral: np.ndarray  # m1 + m2 (incl. fluid and added mass)
    m_axial: np.ndarray  # m3
    m_torsion: np.ndarray  # m4
    k_lateral: np.ndarray  # k1
    k_axial: np.ndarray  # k2
    k_torsion: np.ndarray  # k3

    @property
    def mass(self) -> np.ndarray:
        return self.m_lateral + self.m_axial + self.m_torsion


def directional_matrices(
    length_m: np.ndarray,
    rho_a_kg_m: np.ndarray,
    rho_i_kg_m: np.ndarray,
    lateral_extra_kg_m: np.ndarray,
    ea_n: np.ndarray,
    ei_nm2: np.ndarray,
    gj_nm2: np.ndarray,
) -> DirectionalMatrices:
    """Build every element's directional matrices.

    ``rho_a_kg_m`` = rho_s*A (steel per length), ``rho_i_kg_m`` = rho_s*I (rotary inertia per
    length), ``lateral_extra_kg_m`` = internal fluid + added mass per length (lateral only).
    """
    n = length_m.size
    out = {k: np.zeros((n, 12, 12)) for k in ("ml", "ma", "mt", "kl", "ka", "kt")}
    for e in range(n):
        ll = length_m[e]
        mlat = _hermite_mass(rho_a_kg_m[e] + lateral_extra_kg_m[e], ll) + _rotary_mass(
            rho_i_kg_m[e], ll
        )
        kb = _bending(ei_nm2[e], ll)
        for blk in (U_LOC, V_LOC):
            out["ml"][e][np.ix_(blk, blk)] = mlat
            out["kl"][e][np.ix_(blk, blk)] = kb
        out["ma"][e][np.ix_(W_LOC, W_LOC)] = _linear_mass(rho_a_kg_m[e], ll)
        out["ka"][e][np.ix_(W_LOC, W_LOC)] = _linear_stiff(ea_n[e], ll)
        out["mt"][e][np.ix_(T_LOC, T_LOC)] = _linear_mass(2.0 * rho_i_kg_m[e], ll)
        out["kt"][e][np.ix_(T_LOC, T_LOC)] = _linear_stiff(gj_nm2[e], ll)
    return DirectionalMatrices(
        m_lateral=out["ml"],
        m_axial=out["ma"],
        m_torsion=out["mt"],
        k_lateral=out["kl"],
        k_axial=out["ka"],
        k_torsion=out["kt"],
    )
