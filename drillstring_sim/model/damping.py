"""Natural frequencies by direction and Rayleigh damping (eqs 34-37, MODEL_NOTES.md §4).

Each direction (axial: m3, k2; lateral: m1 + m2, k1; torsion: m4, k3) gets
alpha = 2 xi0 w_i w_j / (w_i + w_j), beta = 2 xi0 / (w_i + w_j) (eq 35) with w_i, w_j its
``mode_i``-th and ``mode_j``-th natural frequencies (rad/s) of the linearised, pre-stressed
system with the operating boundary conditions, computed here at set-up (never hard-coded).

Eq 36b is dimensionally inconsistent (beta_u sqrt(beta_w) has units s^1.5); the coupling damping
uses sqrt(beta_a beta_b) times the coupling tangent blocks (beta_w for the pure axial block k7),
MODEL_NOTES.md §4. The eigenproblems are small dense ones on one direction's DOFs (set-up only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .banded import band_matvec, band_to_dense, scatter_element_matrices
from .element import EL_EI, GAUSS_S, GAUSS_W, compressed_tension_stiffening
from .mesh import DOF_PER_NODE, DU, DV, TH, U, V, W
from .newton import remove_compressed_damping
from .system import StringSystem


@dataclass(frozen=True)
class Rayleigh:
    """Rayleigh coefficients of one direction and the frequencies they were fitted to."""

    alpha_1_s: float
    beta_s: float
    omega_i_rad_s: float
    omega_j_rad_s: float


def rayleigh(xi0: float, omega_i: float, omega_j: float) -> Rayleigh:
    """Eq 35."""
    return Rayleigh(
        alpha_1_s=2.0 * xi0 * omega_i * omega_j / (omega_i + omega_j),
        beta_s=2.0 * xi0 / (omega_i + omega_j),
        omega_i_rad_s=omega_i,
        omega_j_rad_s=omega_j,
    )


def _eig_hz(k: np.ndarray, m: np.ndarray, n_modes: int) -> np.ndarray:
    """Lowest ``n_modes`` frequencies (Hz); a mode of non-positive stiffness (a static
    instability of the linearisation, e.g. the compressed collar without wall contact) is
    returned as a negative number -sqrt(-w^2)/2pi so that callers can tell and skip it."""
    n_modes = min(n_modes, k.shape[0])
    w2 = scipy.linalg.eigh(k, m, eigvals_only=True, subset_by_index=[0, n_modes - 1])
    return np.sign(w2) * np.sqrt(np.abs(w2)) / (2.0 * math.pi)


def _select(n_nodes: int, kinds: tuple[int, ...], drop: set[int]) -> np.ndarray:
    dofs = [DOF_PER_NODE * i + k for i in range(n_nodes) for k in kinds]
    return np.array([x for x in dofs if x not in drop])


def _direction_matrices(
    system: StringSystem, k_elem: np.ndarray, m_elem: np.ndarray, tangent_band: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Dense global stiffness (the given tangent, else the direction's linear k) and mass of
    one direction, for a set-up eigenproblem."""
    n = system.mesh.n_dofs
    kd = band_to_dense(
        tangent_band if tangent_band is not None else scatter_element_matrices(k_elem, n)
    )
    return kd, band_to_dense(scatter_element_matrices(m_elem, n))


def axial_frequencies_hz(
    system: StringSystem,
    n_modes: int,
    *,
    top: str,
    bit: str,
    k_top_n_m: float = 0.0,
    k_bit_n_m: float = 0.0,
    tangent_band: np.ndarray | None = None,
) -> np.ndarray:
    """Axial natural frequencies. ``top``: 'fixed' | 'spring' | 'free'; ``bit``: 'rock' |
    'free' | 'fixed'. With ``tangent_band`` the pre-stressed tangent is used, else k2."""
    mesh = system.mesh
    dm = system.directional
    kd, md = _direction_matrices(system, dm.k_axial, dm.m_axial, tangent_band)
    md[system.top_w, system.top_w] += system.cfg.string.top_mass_kg
    drop: set[int] = set()
    if top == "fixed":
        drop.add(system.top_w)
    elif top == "spring":
        kd[system.top_w, system.top_w] += k_top_n_m
    if bit == "fixed":
        drop.add(system.bit_w)
    elif bit == "rock":
        kd[system.bit_w, system.bit_w] += k_bit_n_m
    dofs = _select(mesh.n_nodes, (W,), drop)
    return _eig_hz(kd[np.ix_(dofs, dofs)], md[np.ix_(dofs, dofs)], n_modes)


def torsional_frequencies_hz(
    system: StringSystem, n_modes: int, *, bit: str, tangent_band: np.ndarray | None = None
) -> np.ndarray:
    """Torsional natural frequencies with the top fixed (rotating frame); ``bit``: 'free' |
    'stuck'."""
    mesh = system.mesh
    dm = system.directional
    kd, md = _direction_matrices(system, dm.k_torsion, dm.m_torsion, tangent_band)
    drop = {system.top_th}
    if bit == "stuck":
        drop.add(system.bit_th)
    dofs = _select(mesh.n_nodes, (TH,), drop)
    return _eig_hz(kd[np.ix_(dofs, dofs)], md[np.ix_(dofs, dofs)], n_modes)


def lateral_frequencies_hz(
    system: StringSystem, n_modes: int, tangent_band: np.ndarray | None = None
) -> np.ndarray:
    """Lateral (x-z plane) natural frequencies with top, mudline and bit held as in operation;
    pre-stressed when ``tangent_band`` (the tangent at the static state) is given."""
    mesh = system.mesh
    dm = system.directional
    kd, md = _direction_matrices(system, dm.k_lateral, dm.m_lateral, tangent_band)
    drop = set(int(x) for x in system.top_lateral) | set(int(x) for x in system.lateral_fixed)
    dofs = _select(mesh.n_nodes, (U, DU), drop)
    return _eig_hz(kd[np.ix_(dofs, dofs)], md[np.ix_(dofs, dofs)], n_modes)


@dataclass(frozen=True)
class DampingModel:
    """Directional Rayleigh damping and the coupling-damping factors."""

    axial: Rayleigh
    lateral: Rayleigh
    torsion: Rayleigh
    frequencies_hz: dict[str, list[float]]
    linear_band: np.ndarray  # eq 36a, band storage
    sqrt_beta: np.ndarray  # per DOF: sqrt of its direction's beta (zeros: coupling damping off)
    linear_stiffness_band: np.ndarray  # k1 + k2 + k3, whose damping is in linear_band
    rigid_rotation_force: np.ndarray  # C @ (1 on theta DOFs): drag torque per unit spin rate
    unstable_lateral_modes: int
    # per element: the compression beyond which its section buckles where it is (issue 25;
    # ``compression_limits``); beyond it the coupling damping drops the element's
    # compressive tension stiffening (``compressed_correction``)
    compression_limit_n: np.ndarray

    def coupling_band(self, tangent_band: np.ndarray) -> np.ndarray:
        """Coupling damping (eq 36b, corrected as MODEL_NOTES.md §4) from the tangent K_T:

            C_c[i, j] = sqrt(beta_i beta_j) (K_T - k1 - k2 - k3)[i, j],

        beta_i the Rayleigh beta of DOF i's direction. The coupling blocks (u-w, w-theta,
        u-theta) get sqrt(beta_a beta_b), the pure axial nonlinear block beta_w, and the
        nonlinear parts of the lateral and torsional blocks (tension stiffening, k42/k52/k62)
        their own direction's beta. With eq 36a this makes the whole stiffness-proportional
        damping S K_T S, S = diag(sqrt(beta_i)): positive semi-definite wherever K_T is, so
        that it can only dissipate. (Weighting the tension-stiffening terms of the lateral
        block by sqrt(beta_u beta_w), as eq 36b groups them, makes it indefinite once the
        string is inclined by more than sqrt(N / (EA sqrt(beta_u / beta_w))) ~ 0.01 rad, and
        that negative damping drives an axial-lateral instability of the top elements when the
        platform drifts fast; see docs/model.md.)"""
        s = self.sqrt_beta
        kd, n = tangent_band.shape[0] - 1, tangent_band.shape[1]
        out = tangent_band - self.linear_stiffness_band
        for k in range(kd + 1):
            out[k, : n - k] *= s[k:] * s[: n - k]
        return out

    def compressed_correction(
        self, system: StringSystem, d: np.ndarray, out: np.ndarray, worst: np.ndarray
    ) -> int:
        """Into ``out`` (a zeroed lower band), the tension-stiffening part K_e(d) - K_e(d at
        w' = 0) of every element compressed beyond ``compression_limit_n`` (its section's
        buckling load); returns how many. The coupling damping S (K_T - k1 - k2 - k3) S of
        ``coupling_band`` is positive semi-definite only where K_T is: past buckling, the
        compressive tension stiffening of those elements (eq 32b, k42/k52/k62 with N < 0) is
        negative, and as damping it feeds energy into the buckling modes it should damp (issue
        25: 5 in pipe pressed with 0.5 MN in the hole whirled at 10-35 m/s, without rotation
        and whatever the Newmark numerical damping, until no step could be solved; calm with
        the coupling damping off). The Newton matrix refresh removes S out S from the
        damping there (newton.remove_compressed_damping): the element is damped as at zero
        axial strain. Below the buckling loads nothing changes, to the bit. ``worst`` (2): the
        element compressed the most beyond its limit and the multiple of it."""
        if not np.any(self.sqrt_beta):
            return 0
        return compressed_tension_stiffening(
            d, system.elem, system.flags, GAUSS_S, GAUSS_W, self.compression_limit_n, out, worst
        )

    def drop_compressed(
        self,
        system: StringSystem,
        d: np.ndarray,
        c1: float,
        free: np.ndarray,
        damp_band: np.ndarray,
        keff: np.ndarray,
        scratch: np.ndarray,
        worst: np.ndarray,
    ) -> int:
        """At a Newton-matrix refresh: ``compressed_correction`` into ``scratch`` (a zeroed
        lower band, left zeroed), taken out of ``damp_band`` and, times ``c1``, out of the
        Newton matrix ``keff`` (newton.remove_compressed_damping); returns how many elements
        (0: nothing changed, the usual case), ``worst`` as ``compressed_correction``'s."""
        count = self.compressed_correction(system, d, scratch, worst)
        remove_compressed_damping(count, scratch, self.sqrt_beta, c1, free, damp_band, keff)
        if count:
            scratch[:] = 0.0
        return count

    def fluid_drag_torque_nm(self, spin_rad_s: float) -> float:
        """Steady drag torque alpha m4 Omega of the mass-proportional torsional damping
        (MODEL_NOTES.md §4); reported, since it acts as a drilling-fluid drag."""
        return float(np.sum(self.rigid_rotation_force)) * spin_rad_s


def build_damping(system: StringSystem, static_tangent_band: np.ndarray) -> DampingModel:
    """Fit eq 35 per direction to the computed frequencies and assemble eq 36a."""
    cfg = system.cfg
    dc = cfg.damping
    n = max(dc.mode_i, dc.mode_j)
    comp = cfg.compensator
    top_bc = "spring" if comp.enabled else "fixed"
    f_ax = axial_frequencies_hz(
        system,
        n,
        top=top_bc,
        bit="rock",
        k_top_n_m=system.k_gas_n_m,
        k_bit_n_m=cfg.bit_rock.rock_stiffness_n_m,
        tangent_band=static_tangent_band,
    )
    f_lat = lateral_frequencies_hz(system, n, tangent_band=static_tangent_band)
    f_tor = torsional_frequencies_hz(system, n, bit="free", tangent_band=static_tangent_band)
    # The lateral linearisation about the static state has unstable modes where the collar is
    # in compression and the wall is not yet touched (MODEL_NOTES.md §8): the fit skips them.
    n_unstable = int(np.sum(f_lat <= 1e-6))
    if n_unstable:
        f_lat = lateral_frequencies_hz(system, n + n_unstable, tangent_band=static_tangent_band)
    i, j = dc.mode_i - 1, dc.mode_j - 1
    two_pi = 2.0 * math.pi
    fits = (("axial", f_ax), ("lateral", f_lat[f_lat > 1e-6]), ("torsion", f_tor))
    ray = {name: rayleigh(dc.ratio, two_pi * f[i], two_pi * f[j]) for name, f in fits}
    dm = system.directional
    ce = (
        ray["lateral"].alpha_1_s * dm.m_lateral
        + ray["lateral"].beta_s * dm.k_lateral
        + ray["axial"].alpha_1_s * dm.m_axial
        + ray["axial"].beta_s * dm.k_axial
        + ray["torsion"].alpha_1_s * dm.m_torsion
        + ray["torsion"].beta_s * dm.k_torsion
    )
    band = scatter_element_matrices(ce, system.n_dofs)
    beta = np.zeros(system.n_dofs)
    if dc.coupling_damping:
        for kinds, name in (((U, DU, V, DV), "lateral"), ((W,), "axial"), ((TH,), "torsion")):
            for kind in kinds:
                beta[kind::DOF_PER_NODE] = ray[name].beta_s
    k_lin = scatter_element_matrices(dm.k_lateral + dm.k_axial + dm.k_torsion, system.n_dofs)
    ones_th = np.zeros(system.n_dofs)
    ones_th[TH::DOF_PER_NODE] = 1.0
    rigid = np.zeros(system.n_dofs)
    band_matvec(band, ones_th, rigid)
    return DampingModel(
        axial=ray["axial"],
        lateral=ray["lateral"],
        torsion=ray["torsion"],
        frequencies_hz={
            "axial": f_ax.tolist(),
            "lateral": f_lat.tolist(),
            "torsion": f_tor.tolist(),
        },
        linear_band=band,
        sqrt_beta=np.sqrt(beta),
        linear_stiffness_band=k_lin,
        rigid_rotation_force=rigid,
        unstable_lateral_modes=n_unstable,
        compression_limit_n=compression_limits(system),
    )


def compression_limits(system: StringSystem) -> np.ndarray:
    """Per element, the axial compression (N) at which its section buckles where it lies:

    * in the sea (no wall): first-order buckling of a vertical string under its own buoyed
      weight w, F = 1.94 (EI w^2)^(1/3) (Lubinski, A. (1950), "A study of the buckling of
      rotary drilling strings", API Drilling and Production Practice): 7.8 kN for the 5 in
      pipe of Table 4, 107 kN for its 9 in collar;
    * in the hole: the larger of that and the sinusoidal buckling load of a string lying on
      the low side of a hole inclined by alpha, F = 2 sqrt(EI w sin(alpha) / r), r the radial
      clearance (Dawson, R. and Paslay, P.R. (1984), "Drillpipe buckling in inclined holes",
      J. Petroleum Technology 36(10), SPE-11167-PA): 14.7 kN for the pipe, 339 kN for the
      collar at the default 1 deg.

    The shipped cases stay below (the largest compression is half the collar's sinusoidal
    load, s3_1 without compensator; issue 25), so the coupling damping is the paper's there."""
    cfg = system.cfg
    mesh = system.mesh
    ei = system.elem[:, EL_EI]
    w = np.maximum(system.buoyed_weight_n_m, 0.0)
    limit = 1.94 * np.cbrt(ei * w * w)
    hole = ~mesh.elem_in_sea
    od = np.array([mesh.sections[i].od_m for i in mesh.elem_segment])
    r = 0.5 * (cfg.well.hole_diameter_m - od)
    sin_a = math.sin(cfg.well.inclination_rad)
    with np.errstate(divide="ignore", invalid="ignore"):
        dawson = np.where(hole & (r > 0.0), 2.0 * np.sqrt(ei * w * sin_a / r), 0.0)
    return np.maximum(limit, dawson)
