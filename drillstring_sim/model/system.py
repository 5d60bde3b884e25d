"""Assembly of the string model from a configuration: mesh, element data, banded mass matrix,
gravity, node data for the sea loads and the wall contact, boundary DOFs and parameters.

Everything here is computed once at set-up; the stepping path uses only the arrays it builds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import element as el
from .banded import HALF_BANDWIDTH, scatter_element_matrices
from .compensator import gas_spring_stiffness
from .contact import INTERIOR_ALLOWANCE_FRACTION, N_INTERIOR, hertz_stiffness
from .environment import current_speed, resolve_wave_number, wave_depth_factor
from .mass import DirectionalMatrices, directional_matrices
from .mesh import DOF_PER_NODE, DU, DV, TH, Mesh, Section, U, V, W, build_mesh

# Node data columns (``StringSystem.node``).
N_Z, N_SEA, N_DO, N_LTRIB, N_CD, N_CUR, N_HOLE, N_CLEAR, N_KH, N_RAD, N_WAVE = range(11)
# Row e also holds element e's data for the wall on its interior points (contact.py,
# issue 25): the clearance plus allowance (0: not a hole element), K_h per interior point, the
# torque arm and the element length.
N_ECLEAR, N_EKH, N_ERAD, N_ELEN = range(11, 15)
N_NODE_COLS = 15  # N_WAVE: the wave depth factor of A28 (environment.wave_depth_factor)


@dataclass
class StringSystem:
    """The discretised string and every constant array the integrator needs."""

    cfg: object
    mesh: Mesh
    elem: np.ndarray  # (n_el, N_EL_COLS) stiffness data
    flags: np.ndarray  # (xi, c_ax, c_lt)
    directional: DirectionalMatrices
    mass_band: np.ndarray  # lower band storage, incl. top mass and top-drive inertia
    gravity_load_n: np.ndarray  # consistent buoyed-weight load vector (z down)
    node: np.ndarray  # (n_nodes, N_NODE_COLS)
    buoyed_weight_n_m: np.ndarray  # per element
    k_gas_n_m: float
    wave_number_rad_m: float
    lateral_fixed: np.ndarray  # DOFs held at zero always (mudline, bit)
    top_lateral: np.ndarray  # top u, u', v, v' DOFs (prescribed by the drift)
    top_w: int
    top_th: int
    bit_w: int
    bit_th: int
    seawater_nodes: np.ndarray
    mid_seawater_node: int
    monitor_node: int

    @property
    def n_dofs(self) -> int:
        return self.mesh.n_dofs


def _sections(cfg) -> list[Section]:
    out = []
    for seg in cfg.string.segments:
        mat = cfg.string.materials[seg.material]
        out.append(
            Section(
                od_m=seg.od_m,
                id_m=seg.id_m,
                density_kg_m3=mat.density_kg_m3,
                youngs_modulus_pa=mat.youngs_modulus_pa,
                shear_modulus_pa=mat.shear_modulus_pa,
            )
        )
    return out


def build_system(cfg) -> StringSystem:
    """Build the discretised model of ``cfg`` (a ``config.SimConfig``)."""
    sections = _sections(cfg)
    water_depth = cfg.well.water_depth_m
    mesh = build_mesh(
        [s.length_m for s in cfg.string.segments],
        sections,
        water_depth,
        cfg.numerics.element_length_m,
    )
    fl = cfg.fluids
    sec = [sections[i] for i in mesh.elem_segment]
    ll = mesh.elem_length_m
    area = np.array([s.area_m2 for s in sec])
    a_out = np.array([s.outer_area_m2 for s in sec])
    a_in = np.array([s.inner_area_m2 for s in sec])
    inertia = np.array([s.inertia_m4 for s in sec])
    rho = np.array([s.density_kg_m3 for s in sec])
    e_mod = np.array([s.youngs_modulus_pa for s in sec])
    g_mod = np.array([s.shear_modulus_pa for s in sec])
    in_sea = mesh.elem_in_sea
    rho_out = np.where(in_sea, fl.seawater_density_kg_m3, fl.annulus_density_kg_m3)
    # MODEL_NOTES.md §3: buoyed weight per length, so that EA w' is the effective tension.
    q = (rho * area - rho_out * a_out + fl.internal_density_kg_m3 * a_in) * fl.gravity_m_s2
    # MODEL_NOTES.md §2: internal fluid and added mass on the lateral DOFs.
    c_a = np.where(in_sea, cfg.sea.inertia_coefficient - 1.0, cfg.sea.hole_added_mass_coefficient)
    lat_extra = fl.internal_density_kg_m3 * a_in + c_a * rho_out * a_out
    elem = el.element_properties(
        ll, e_mod * area, e_mod * inertia, g_mod * 2.0 * inertia, (e_mod - g_mod) * inertia
    )
    dm = directional_matrices(
        ll,
        rho * area,
        rho * inertia,
        lat_extra,
        e_mod * area,
        e_mod * inertia,
        g_mod * 2.0 * inertia,
    )
    n = mesh.n_dofs
    mass_band = scatter_element_matrices(dm.mass, n, HALF_BANDWIDTH)
    top_w, top_th = mesh.dof(0, W), mesh.dof(0, TH)
    mass_band[0, top_w] += cfg.string.top_mass_kg
    if cfg.top_drive.mode == "pi":
        mass_band[0, top_th] += cfg.top_drive.inertia_kg_m2
    grav = np.zeros(n)
    w_dofs = DOF_PER_NODE * np.arange(mesh.n_nodes) + W
    np.add.at(grav, w_dofs[:-1], 0.5 * q * ll)
    np.add.at(grav, w_dofs[1:], 0.5 * q * ll)
    grav += _inclination_load(cfg, mesh, q)

    node = _node_data(cfg, mesh, sections)
    bit = mesh.bit_node
    mud = mesh.mudline_node
    lateral_fixed = np.array(
        [mesh.dof(mud, k) for k in (U, DU, V, DV)] + [mesh.dof(bit, U), mesh.dof(bit, V)]
    )
    top_lateral = np.array([mesh.dof(0, k) for k in (U, DU, V, DV)])
    comp = cfg.compensator
    k_gas = gas_spring_stiffness(
        comp.piston_area_m2,
        comp.initial_pressure_pa,
        comp.gas_volume_m3,
        comp.heat_capacity_ratio,
    )
    wv = cfg.sea.waves
    k_wave = resolve_wave_number(wv.period_s, water_depth, fl.gravity_m_s2, wv.wavelength_m)
    # the A28 depth factor is a constant of each node: the residual adds only the phase
    node[:, N_WAVE] = [wave_depth_factor(float(z), k_wave, water_depth) for z in mesh.node_z_m]
    sea_nodes = np.nonzero(mesh.node_z_m <= water_depth + 1e-9)[0]
    return StringSystem(
        cfg=cfg,
        mesh=mesh,
        elem=elem,
        flags=el.coupling_flags(cfg.numerics.coupling),
        directional=dm,
        mass_band=mass_band,
        gravity_load_n=grav,
        node=node,
        buoyed_weight_n_m=q,
        k_gas_n_m=k_gas,
        wave_number_rad_m=k_wave,
        lateral_fixed=lateral_fixed,
        top_lateral=top_lateral,
        top_w=top_w,
        top_th=top_th,
        bit_w=mesh.dof(bit, W),
        bit_th=mesh.dof(bit, TH),
        seawater_nodes=sea_nodes,
        mid_seawater_node=mesh.node_at_depth(0.5 * water_depth),
        monitor_node=mesh.node_at_depth(cfg.numerics.monitor_depth_m),
    )


def _inclination_load(cfg, mesh: Mesh, q: np.ndarray) -> np.ndarray:
    """Lateral component q sin(alpha) of the buoyed weight in a hole inclined by alpha toward
    azimuth beta (well.inclination_rad, well.inclination_azimuth_rad), lumped on the nodes of
    the hole elements (model y = -y_ros is not involved: the azimuth is in the model frame).

    The hole axis is taken as the string's z axis (a straight hole from the wellhead); the
    axial component q cos(alpha) is kept at q (cos 1 deg = 0.99985). This is the asymmetry
    that makes the compressed collars leave the unstable straight state toward the low side,
    as the linearisation says they must (docs/model.md)."""
    load = np.zeros(mesh.n_dofs)
    alpha = cfg.well.inclination_rad
    if alpha == 0.0:
        return load
    beta = cfg.well.inclination_azimuth_rad
    hole = ~mesh.elem_in_sea
    f = 0.5 * q * mesh.elem_length_m * math.sin(alpha) * hole
    u_dofs = DOF_PER_NODE * np.arange(mesh.n_nodes) + U
    for k, c in ((0, math.cos(beta)), (2, math.sin(beta))):
        np.add.at(load, u_dofs[:-1] + k, c * f)
        np.add.at(load, u_dofs[1:] + k, c * f)
    return load


def _node_data(cfg, mesh: Mesh, sections: list[Section]) -> np.ndarray:
    """Per-node data for the Morison loads (tributary length in the sea, weighted D_o, C_D,
    current speed) and the wall contact (clearance, K_h, torque arm)."""
    nn = mesh.n_nodes
    node = np.zeros((nn, N_NODE_COLS))
    z = mesh.node_z_m
    node[:, N_Z] = z
    depth = cfg.well.water_depth_m
    od_e = mesh.elem_values("od_m")
    id_e = mesh.elem_values("id_m")
    e_e = mesh.elem_values("youngs_modulus_pa")
    half = 0.5 * mesh.elem_length_m
    for e in range(mesh.n_elements):
        if mesh.elem_in_sea[e]:
            for nd in (e, e + 1):
                node[nd, N_LTRIB] += half[e]
                node[nd, N_DO] += half[e] * od_e[e]
    sea = node[:, N_LTRIB] > 0.0
    node[sea, N_DO] /= node[sea, N_LTRIB]
    node[:, N_SEA] = sea & (z < depth - 1e-9)
    cd = np.zeros(nn)
    zones = cfg.sea.drag_zones
    for i in range(nn):
        for zone in zones:
            if z[i] <= zone.to_depth_m + 1e-9:
                cd[i] = zone.drag_coefficient
                break
    node[:, N_CD] = cd
    cur = cfg.sea.current
    if cur.enabled:
        node[:, N_CUR] = current_speed(
            z,
            depth,
            cur.tidal_surface_speed_m_s,
            cur.wind_speed_m_s,
            cur.wind_factor,
            cur.ekman_depth_m,
        )
    # Contact: nodes strictly below the mudline and above the bit (both are held laterally).
    # K_h (eq 44) acts per well.contact_length_m of string: a node carries its tributary
    # length's share, so that the wall stiffness per metre is independent of the mesh.
    hole_d = cfg.well.hole_diameter_m
    override = cfg.well.contact_stiffness_n_m1_5
    l_ref = cfg.well.contact_length_m
    for i in range(mesh.mudline_node + 1, nn - 1):
        adj = [e for e in (i - 1, i) if 0 <= e < mesh.n_elements]
        big = max(adj, key=lambda e: od_e[e])  # the larger section touches the wall first
        l_trib = sum(half[e] for e in adj)
        node[i, N_HOLE] = 1.0
        node[i, N_CLEAR] = 0.5 * (hole_d - od_e[big])
        k_h = override if override is not None else hertz_stiffness(e_e[big], od_e[big], id_e[big])
        node[i, N_KH] = k_h * l_trib / l_ref
        node[i, N_RAD] = 0.5 * od_e[big]
    # The wall on the interior points of the hole elements (contact.py): each point carries
    # the Hertz law of its share of the element, l / N_INTERIOR, per well.contact_length_m, of
    # the element's own section, beyond its clearance plus the allowance.
    for e in range(mesh.n_elements):
        if mesh.elem_in_sea[e]:
            continue
        clear = 0.5 * (hole_d - od_e[e])
        k_h = override if override is not None else hertz_stiffness(e_e[e], od_e[e], id_e[e])
        node[e, N_ECLEAR] = clear * (1.0 + INTERIOR_ALLOWANCE_FRACTION)
        node[e, N_EKH] = k_h * mesh.elem_length_m[e] / N_INTERIOR / l_ref
        node[e, N_ERAD] = 0.5 * od_e[e]
        node[e, N_ELEN] = mesh.elem_length_m[e]

    return node
