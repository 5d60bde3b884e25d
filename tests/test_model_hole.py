"""The BHA in the hole (issue 9): the hole inclination puts the string on the low side of the
wall, the Hertz contact (eq 44) and the wall friction torque act, and the wall stiffness per
metre does not depend on the element length. Closed forms of the contact law, no pasted
numbers; and the lateral natural frequency of the tensioned seawater span against a
travel-time (taut-string) estimate."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from drillstring_sim.config import load_config
from drillstring_sim.model import Simulator
from drillstring_sim.model.contact import hertz_stiffness
from drillstring_sim.model.mesh import DOF_PER_NODE
from drillstring_sim.model.system import N_CLEAR, N_HOLE, N_KH, N_RAD, build_system

pytestmark = pytest.mark.timeout(300)

QUIET = [
    "sea.current.enabled=false",
    "sea.waves.enabled=false",
    "platform.drift.mean_m=0",
    "platform.drift.amplitude_m=0",
    "platform.heave.amplitude_m=0",
]
E_MOD = 2.1e11


@pytest.mark.parametrize("element_length", [10.0, 5.0])
def test_wall_stiffness_is_per_metre(element_length: float) -> None:
    """K_h acts per well.contact_length_m of string: interior hole nodes carry
    K_h x l_trib / 10 m, so the stiffness per metre is K_h / 10 m for any mesh."""
    cfg = load_config(None, [*QUIET, f"numerics.element_length_m={element_length}"])
    sys_ = build_system(cfg)
    z = sys_.mesh.node_z_m
    hole = np.nonzero(sys_.node[:, N_HOLE] != 0.0)[0]
    k_pipe = hertz_stiffness(E_MOD, 0.127, 0.1086)
    k_collar = hertz_stiffness(E_MOD, 0.2286, 0.0762)
    for j in hole:
        if abs(z[j] - 2500.0) < 1e-6 or j + 1 >= z.size:
            continue  # the pipe-collar junction takes the collar's K_h on its whole length
        l_trib = 0.5 * (z[j + 1] - z[j - 1])
        k_h = k_collar if z[j] > 2500.0 else k_pipe
        assert sys_.node[j, N_KH] / l_trib == pytest.approx(k_h / 10.0, rel=1e-12)


def _static_contact(element_length: float, extra: tuple[str, ...] = ()):
    cfg = load_config(None, [*QUIET, f"numerics.element_length_m={element_length}", *extra])
    sim = Simulator(cfg)
    sys_ = sim.system
    d = sim.static.d
    hole = np.nonzero(sys_.node[:, N_HOLE] != 0.0)[0]
    r = np.hypot(d[DOF_PER_NODE * hole], d[DOF_PER_NODE * hole + 2])
    pen = np.maximum(r - sys_.node[hole, N_CLEAR], 0.0)
    force = sys_.node[hole, N_KH] * pen**1.5
    return sim, hole, r, force


@pytest.mark.parametrize("element_length", [10.0, pytest.param(5.0, marks=pytest.mark.slow)])
def test_pipe_lies_on_the_low_side_with_the_hertz_force_of_its_weight(
    element_length: float,
) -> None:
    """Inclined hole (1 deg): away from the wellhead, the junction and the bit, the pipe lies
    straight on the low side (azimuth 0: +x), so every node's wall force balances its share of
    the lateral weight, F = q sin(alpha) l_trib, and its radial position is the clearance plus
    the Hertz penetration (F / K_node)^(2/3): the same position on both meshes (per-metre K_h)."""
    sim, hole, r, force = _static_contact(element_length)
    sys_ = sim.system
    z = sys_.mesh.node_z_m
    alpha = sim.cfg.well.inclination_rad
    q = sys_.buoyed_weight_n_m[0]  # pipe, buoyed
    inner = (z[hole] > 1500.0) & (z[hole] < 2300.0)
    assert inner.sum() >= 50
    d = sim.static.d
    assert np.all(d[DOF_PER_NODE * hole[inner]] > 0.0)  # low side toward +x
    assert np.allclose(d[DOF_PER_NODE * hole[inner] + 2], 0.0, atol=1e-9)
    f_expected = q * math.sin(alpha) * element_length
    assert force[inner] == pytest.approx(np.full(inner.sum(), f_expected), rel=2e-3)
    k_per_m = hertz_stiffness(E_MOD, 0.127, 0.1086) / 10.0
    pen = (q * math.sin(alpha) / k_per_m) ** (2.0 / 3.0)
    assert r[inner] == pytest.approx(np.full(inner.sum(), 0.092 + pen), rel=1e-4)
    # the compressed collars are on the wall too (but for the last ~30 m above the pinned bit):
    # the unstable straight state is left
    collar = (z[hole] > 2500.0) & (z[hole] < 2620.0)
    assert np.all(r[collar] > sys_.node[hole[collar], N_CLEAR])


def test_wall_friction_torque_in_rotation() -> None:
    """Start from steady rotation at 5 rad/s: every contact point slips at about R Omega
    (0.32 m/s for the pipe, far beyond the 0.01 m/s regularisation), so the wall torque is
    -mu_w sum(F_n R_o) of the static contact forces (eq 44 with the outer radius)."""
    sim, hole, _r, force = _static_contact(
        10.0, ("numerics.initial_state=steady_rotation", "numerics.element_length_m=10")
    )
    out = sim.advance()
    mu = sim.cfg.well.wall_friction
    expected = -mu * float(np.sum(force * sim.system.node[hole, N_RAD]))
    assert out.contact_nodes == int(np.sum(force > 0.0))
    assert out.wall_torque_nm == pytest.approx(expected, rel=0.02)
    assert out.wall_torque_nm < -50.0


def test_lateral_frequency_of_the_tensioned_seawater_span() -> None:
    """First lateral natural frequency of the seawater span (wellhead to a top held by the
    platform) against the travel-time estimate of a taut string with varying tension,
    f1 = 1 / (2 int dz / c(z)), c = sqrt(T(z) / m), m = steel + internal fluid + added mass
    (C_a = C_M - 1): the hole section is made short (50 m of collar below a 1250 m pipe) so
    that the span's mode is the first one."""
    cfg = load_config(
        None,
        [
            *QUIET,
            "string.segments.0.length_m=1250",
            "string.segments.1.length_m=50",
            "bit_rock.wob_static_n=40000",
            "numerics.element_length_m=10",
        ],
    )
    sim = Simulator(cfg)
    f_model = min(f for f in sim.info.frequencies_hz["lateral"] if f > 0.0)
    sys_ = sim.system
    z = sys_.mesh.node_z_m
    w = sim.static.d[4::DOF_PER_NODE]
    strain = np.diff(w) / np.diff(z)
    ea = 2.1e11 * math.pi / 4 * (0.127**2 - 0.1086**2)
    zm = 0.5 * (z[1:] + z[:-1])
    sea = zm < 1200.0
    tension = ea * strain[sea] * (1 + 1.5 * strain[sea])
    rho_w = 1025.0
    m = (
        7850.0 * math.pi / 4 * (0.127**2 - 0.1086**2)
        + rho_w * math.pi / 4 * 0.1086**2
        + (2.0 - 1.0) * rho_w * math.pi / 4 * 0.127**2
    )
    travel = float(np.sum(np.diff(z)[sea] / np.sqrt(tension / m)))
    f_string = 1.0 / (2.0 * travel)
    assert f_model == pytest.approx(f_string, rel=0.02)


def test_element_energy_coefficients_by_hand() -> None:
    """One 12 m element in a state that the shape functions represent exactly: u = a z^2 / 2,
    v = b z, w = s z, theta = t z. The corrected energy of MODEL_NOTES §3 with the membrane term
    of docs/model.md item 1, integrated by hand:
    EA l/2 (s^2 + s m + m^2/4) + EA l/2 s^3,  m = a^2 l^2/3 + b^2  (axial, membrane, w'^3)
    + EA l (s^4/8 + s^2 m/4)                                   (quartic Green-strain terms)
    + GJ/2 t^2 l + EI s t^2 l                                        (torsion, xi EI w' theta'^2)
    + EI/2 a^2 l + 3/2 EI s a^2 l                                     (bending, xi 3/2 EI w' u''^2)
    - (E - G) I t a b l                                               (twist-bending coupling)."""
    from drillstring_sim.model import element as el

    length, ea, ei, gj, egi = 12.0, 7.1e8, 1.25e6, 0.95e6, 0.77e6
    elem = el.element_properties(
        np.array([length]), np.array([ea]), np.array([ei]), np.array([gj]), np.array([egi])
    )
    flags = el.coupling_flags("two_way")
    a, b, s, t = 2e-4, 3e-3, 1.5e-3, 0.02
    d = np.zeros(12)
    d[[6, 7]] = (a * length**2 / 2.0, a * length)  # u, u' at z = l (zero at z = 0)
    d[[2, 3, 8, 9]] = (0.0, b, b * length, b)  # v, v'
    d[10] = s * length  # w
    d[11] = t * length  # theta
    m = a * a * length**2 / 3.0 + b * b
    expected = (
        ea * length / 2.0 * (s * s + s * m + m * m / 4.0)
        + ea * length / 2.0 * s**3
        + ea * length * (s**4 / 8.0 + s * s * m / 4.0)
        + gj / 2.0 * t * t * length
        + ei * s * t * t * length
        + ei / 2.0 * a * a * length
        + 1.5 * ei * s * a * a * length
        - egi * t * a * b * length
    )
    assert el.strain_energy_numpy(d, elem, flags) == pytest.approx(expected, rel=1e-12)


def test_wave_force_on_a_fixed_pipe_matches_the_airy_morison_integral() -> None:
    """Total Morison wave force on the string held straight and still (d = v = 0), with no
    current: the nodal loads of the model summed over the seawater section against the integral
    of eq 43 over deep-water Airy kinematics (kh = 38) at x = 0, u = (H/2) w e^{-kz} cos(wt),
    a = -(H/2) w^2 e^{-kz} sin(wt) (A28 with the phase k x - w t):
    inertia -rho C_M A_o (H/2) w^2 / k at wt = pi/2, drag
    1/2 rho D_o (H w / 2)^2 sum_zones C_D (e^{-2k z1} - e^{-2k z2}) / (2k) at wt = 0."""
    from drillstring_sim.model import integrator as it
    from drillstring_sim.model.element import GAUSS_S, GAUSS_W
    from drillstring_sim.model.mesh import U

    cfg = load_config(
        None,
        ["sea.current.enabled=false", "numerics.element_length_m=2", "well.inclination_rad=0"],
    )
    from drillstring_sim.model.banded import new_band
    from drillstring_sim.model.parameters import build_parameters

    sys_ = build_system(cfg)
    p_model, idx = build_parameters(sys_)
    n = sys_.n_dofs
    zero = np.zeros(n)
    band = new_band(n)
    w = it.empty_work_arrays(n, sys_.mesh.n_nodes)

    def lateral_load(t_s: float, waves: bool) -> float:
        p = p_model.copy()
        if not waves:
            p[it.P_WAVE_H] = 0.0
        s = w["s"]
        s[:] = 0.0
        s[it.S_T] = t_s
        s[it.S_BIT_STICK] = 1.0
        it.residual(
            zero,
            zero,
            zero,
            sys_.mass_band,
            band,
            zero,
            sys_.elem,
            sys_.flags,
            GAUSS_S,
            GAUSS_W,
            sys_.gravity_load_n,
            sys_.node,
            p,
            idx,
            s,
            w["r"],
            w["diag"],
            w["knode"],
        )
        return -float(np.sum(w["r"][U::DOF_PER_NODE]))

    wv = cfg.sea.waves
    om = 2 * math.pi / wv.period_s
    k = sys_.wave_number_rad_m
    amp = wv.height_m / 2.0
    rho = cfg.fluids.seawater_density_kg_m3
    area = math.pi / 4 * 0.127**2
    period = wv.period_s
    inertia = lateral_load(period / 4, True) - lateral_load(period / 4, False)
    assert inertia == pytest.approx(-rho * 2.0 * area * amp * om * om / k, rel=2e-3)
    drag = lateral_load(0.0, True) - lateral_load(0.0, False)
    zones = [(0.0, 150.0, 1.2), (150.0, 1200.0, 0.7)]
    integral = sum(
        cd * (math.exp(-2 * k * z1) - math.exp(-2 * k * z2)) / (2 * k) for z1, z2, cd in zones
    )
    assert drag == pytest.approx(0.5 * rho * 0.127 * (amp * om) ** 2 * integral, rel=2e-3)


@pytest.mark.slow
def test_morison_drag_free_decay_of_the_seawater_span() -> None:
    """A 60 m seawater span (tension ~40 kN, no structural damping, still water), set swinging
    by a 0.1 m offset of the top: quadratic Morison drag (eq 43, relative velocity) takes
    Delta A = (64 / (9 pi)) (c_q / m) A^2 per cycle off the first-mode amplitude
    (mode sin(pi z / L); energy loss c_q int|phi|^3 A^3 w^2 8/3 per cycle), c_q = rho C_D D / 2,
    m = steel + internal fluid + added mass. So 1 / A grows by that slope per cycle."""
    from drillstring_sim.model import StepInputs

    depth, cd = 60.0, 1.2
    cfg = load_config(
        None,
        [
            *QUIET,
            f"well.water_depth_m={depth}",
            "well.inclination_rad=0",
            "string.segments.0.length_m=200",
            "bit_rock.wob_static_n=0",
            "top_drive.rotary_speed_rad_s=0",
            "damping.ratio=0",
            f"sea.drag_zones=[{{to_depth_m: {depth}, drag_coefficient: {cd}}}]",
            "numerics.element_length_m=2",
            "numerics.monitor_depth_m=100",
            "damping.coupling_damping=false",
        ],
    )
    sim = Simulator(cfg)
    t, u = [], []
    for _ in range(2500):
        out = sim.advance(StepInputs(drift_x_m=0.1))
        t.append(out.t_s)
        u.append(out.mid_seawater_u_m - 0.05)  # about the straight line to the wellhead
    t, u = np.array(t), np.array(u)
    keep = t > 2.0  # the top has stopped (slew-limited offset)
    t, u = t[keep], u[keep]
    # peaks of |u| per half cycle
    sign = np.sign(u)
    cuts = np.nonzero(np.diff(sign) != 0)[0]
    amps = np.array([np.max(np.abs(u[a:b])) for a, b in itertools.pairwise(cuts)])
    assert amps.size >= 8
    rho = 1025.0
    m = (
        7850.0 * math.pi / 4 * (0.127**2 - 0.1086**2)
        + rho * math.pi / 4 * 0.1086**2
        + rho * math.pi / 4 * 0.127**2
    )
    c_q = 0.5 * rho * cd * 0.127
    slope_per_cycle = 64.0 / (9.0 * math.pi) * c_q / m
    inv = 1.0 / amps
    n_half = np.arange(inv.size)
    fit = np.polyfit(n_half, inv, 1)[0] * 2.0  # per cycle (two half cycles)
    assert fit == pytest.approx(slope_per_cycle, rel=0.15), (fit, slope_per_cycle)
