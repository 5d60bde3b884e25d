"""One closed-form or conservation check per physical effect of the model.

* energy conservation of the undamped linear model (Simulator state, Newmark + Newton);
* static lateral deflection of a clamped, tensioned span under uniform current drag;
* Karnopp stick-slip of a torsional pendulum (light pipe, heavy collar) against its analytic
  period and peak bit speed;
* Hertz wall contact, compensator law, WOB law with bounce, current profile (A27), wave
  number from dispersion (A28).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_sim.config import load_config
from drillstring_sim.model import Simulator, StepInputs
from drillstring_sim.model import element as el
from drillstring_sim.model.banded import band_matvec
from drillstring_sim.model.bitrock import (
    friction_coefficient,
    karnopp_switch,
    slip_torque,
    static_torque_limit,
    weight_on_bit,
)
from drillstring_sim.model.compensator import compensator_force, damper_force, gas_spring_stiffness
from drillstring_sim.model.contact import hertz_stiffness, wall_contact
from drillstring_sim.model.environment import current_speed, wave_number
from drillstring_sim.model.mesh import DOF_PER_NODE, U, W

pytestmark = pytest.mark.timeout(120)

E_MOD, G_MOD = 2.1e11, 7.96e10
QUIET = [
    "sea.current.enabled=false",
    "sea.waves.enabled=false",
    "platform.drift.mean_m=0",
    "platform.drift.amplitude_m=0",
    "platform.heave.amplitude_m=0",
]


def _ip(od: float, idia: float) -> float:
    return math.pi / 32.0 * (od**4 - idia**4)


# ---------------------------------------------------------------------------------------------
# Energy conservation


def _energy(sim: Simulator) -> tuple[float, float]:
    """(kinetic, potential) of the Simulator's state: strain energy - gravity work + rock
    spring potential (W_b = W_b0 + k_c (w - w_b0) while on bottom)."""
    st = sim._st
    sys_ = sim.system
    mv = np.zeros_like(st.v)
    band_matvec(sys_.mass_band, st.v, mv)
    kinetic = 0.5 * float(st.v @ mv)
    strain = el.strain_energy_numpy(st.d, sys_.elem, sys_.flags)
    grav = -float(sys_.gravity_load_n @ st.d)
    dw = st.d[sys_.bit_w] - sim.static.bit_position_m
    br = sim.cfg.bit_rock
    rock = br.wob_static_n * dw + 0.5 * br.rock_stiffness_n_m * dw * dw
    return kinetic, strain + grav + rock


@pytest.mark.parametrize(
    "inputs",
    [StepInputs(heave_m=0.001), StepInputs(drift_x_m=1.0)],
    ids=["axial", "lateral"],
)
def test_energy_conservation_undamped_linear(inputs: StepInputs) -> None:
    """Undamped (damping.ratio = 0), linear, no sea loads (C_D = 0, no current or waves), top
    held after one output period of prescribed motion, bit stuck (rotary 0) and on bottom:
    kinetic + potential energy is constant (Newmark average acceleration is energy
    conserving for a linear system)."""
    cfg = load_config(
        None,
        [
            *QUIET,
            "compensator.enabled=false",
            "damping.ratio=0",
            "numerics.coupling=linear",
            "top_drive.rotary_speed_rad_s=0",
            "numerics.element_length_m=50",
            "sea.drag_zones=[{to_depth_m: 1200.0, drag_coefficient: 0.0}]",
        ],
    )
    sim = Simulator(cfg)
    for _ in range(300):  # the top moves to the input at the slew limits, then is held
        out = sim.advance(inputs)
    assert out.inputs_limited == 0
    kin, tot = [], []
    for _ in range(300):
        out = sim.advance(inputs)
        assert out.wob_n > 0.0  # no bounce
        k, p = _energy(sim)
        kin.append(k)
        tot.append(k + p)
    kin_a, tot_a = np.array(kin), np.array(tot)
    swing = kin_a.max() - kin_a.min()
    assert swing > 0.2 * kin_a.max()  # energy really moves between kinetic and potential
    assert np.max(np.abs(tot_a - tot_a[0])) <= 1e-6 * kin_a.max()


# ---------------------------------------------------------------------------------------------
# Static lateral deflection under uniform drag


def test_lateral_deflection_under_uniform_drag() -> None:
    """A 60 m seawater span, clamped at the top (u' = 0, drift 0) and at the wellhead, under
    a uniform current drag q = 1/2 C_D rho D_o v^2 and the tension T from the collar below.
    Beam-column closed form at mid-span: q L^2 / (8T) - q L / (2 k T) tanh(k L / 4),
    k = sqrt(T / EI). The current is the A27 wind part with an Ekman depth of 2000 m, so its
    speed varies by 3 % over the span (linear part: no effect at mid-span by symmetry)."""
    depth, v0, ekman, cd = 60.0, 1.0, 2000.0, 1.2
    cfg = load_config(
        None,
        [
            f"well.water_depth_m={depth}",
            "well.inclination_rad=0",  # no hole-side load: the seawater span alone
            "string.segments.0.length_m=200",
            "bit_rock.wob_static_n=0",
            "sea.current.tidal_surface_speed_m_s=0",
            f"sea.current.wind_speed_m_s={v0 / 0.03}",
            "sea.current.wind_factor=0.03",
            f"sea.current.ekman_depth_m={ekman}",
            f"sea.drag_zones=[{{to_depth_m: {depth}, drag_coefficient: {cd}}}]",
            "sea.waves.enabled=false",
            "platform.drift.mean_m=0",
            "platform.drift.amplitude_m=0",
            "platform.heave.amplitude_m=0",
            "numerics.element_length_m=2",
            "numerics.monitor_depth_m=100",
        ],
    )
    sim = Simulator(cfg)
    sys_ = sim.system
    z = sys_.mesh.node_z_m
    d = sim.static.d
    mid = int(np.argmin(np.abs(z - 0.5 * depth)))
    assert z[mid] == pytest.approx(0.5 * depth)
    u_mid = d[DOF_PER_NODE * mid + U]
    # tension at mid-span from the model's static axial strain
    a = np.diff(d[W::DOF_PER_NODE]) / np.diff(z)
    ea = sys_.elem[:, el.EL_EA]
    force = ea * a * (1.0 + 1.5 * a)
    tension = float(np.interp(0.5 * depth, 0.5 * (z[1:] + z[:-1]), force))
    ei = E_MOD * math.pi / 64.0 * (0.127**4 - 0.1086**4)
    v_mid = v0 * (ekman - 0.5 * depth) / ekman
    q = 0.5 * cd * 1025.0 * 0.127 * v_mid**2
    k = math.sqrt(tension / ei)
    taut = q * depth**2 / (8.0 * tension)
    expected = taut - q * depth / (2.0 * k * tension) * math.tanh(0.25 * k * depth)
    assert u_mid == pytest.approx(expected, rel=0.02)
    assert abs(u_mid / taut - 1.0) > 0.05  # the bending correction is really tested
    # the profile is symmetric about mid-span (uniform load), and zero in the hole
    u = d[U::DOF_PER_NODE]
    sea = z <= depth + 1e-9
    np.testing.assert_allclose(u[sea], u[sea][::-1], rtol=0.02, atol=0.01 * u_mid)
    assert np.max(np.abs(u[~sea])) < 1e-6 * u_mid


# ---------------------------------------------------------------------------------------------
# Karnopp stick-slip pendulum


def _pendulum(omega: float, decay: float, wob: float = 10e3) -> tuple[Simulator, dict]:
    """500 m of drill pipe (torsion spring) over a 30 m heavy collar (inertia), undamped,
    top axially fixed, WOB held, top speed ramped to ``omega`` in 1 s (no pipe waves)."""
    cfg = load_config(
        None,
        [
            *QUIET,
            "well.water_depth_m=100",
            "well.inclination_rad=0",  # no wall contact: the torsional pendulum alone
            "well.hole_diameter_m=0.35",
            "string.segments.0.length_m=500",
            "string.segments.1.length_m=30",
            "string.segments.1.od_m=0.3",
            "string.segments.1.id_m=0.05",
            "string.materials.heavy={density_kg_m3: 25000.0, youngs_modulus_pa: 2.1e11, "
            "shear_modulus_pa: 7.96e10}",
            "string.segments.1.material=heavy",
            f"bit_rock.wob_static_n={wob}",
            f"bit_rock.decay_s_rad={decay}",
            "damping.ratio=0",
            "compensator.enabled=false",
            f"top_drive.rotary_speed_rad_s={omega}",
            "top_drive.ramp_time_s=1.0",
            "numerics.monitor_depth_m=100",
            "numerics.output_period_s=0.005",
            "numerics.element_length_m=10",
            "sea.drag_zones=[{to_depth_m: 100.0, drag_coefficient: 0.7}]",
        ],
    )
    sim = Simulator(cfg)
    stiff = 1.0 / (500.0 / (G_MOD * _ip(0.127, 0.1086)) + 30.0 / (G_MOD * _ip(0.3, 0.05)))
    inertia = 25000.0 * _ip(0.3, 0.05) * 30.0 + 7850.0 * _ip(0.127, 0.1086) * 500.0 / 3.0
    r_b = sim.cfg.bit_rock.bit_radius_m
    return sim, {
        "k": stiff,
        "J": inertia,
        "w": math.sqrt(stiff / inertia),
        "Ts": sim.cfg.bit_rock.static_friction * r_b * wob,
        "Tc": sim.cfg.bit_rock.coulomb_friction * r_b * wob,
    }


def _run(sim: Simulator, t_end: float) -> dict[str, np.ndarray]:
    rec: dict[str, list] = {"t": [], "speed": [], "stick": [], "wob": []}
    while sim.t_s < t_end - 1e-9:
        out = sim.advance()
        rec["t"].append(out.t_s)
        rec["speed"].append(out.bit_speed_rad_s)
        rec["stick"].append(out.stick)
        rec["wob"].append(out.wob_n)
    return {k: np.array(v) for k, v in rec.items()}


def test_torsional_pendulum_frequency_matches_closed_form() -> None:
    """The lumped pendulum the stick-slip analysis uses: k = 1/(sum L/GJ), J = J_collar +
    J_pipe/3. The model's first torsional frequency (bit free) agrees within 0.5 %."""
    sim, ref = _pendulum(2.0, 100.0)
    f1 = sim.info.frequencies_hz["torsion"][0]
    assert f1 == pytest.approx(ref["w"] / (2 * math.pi), rel=5e-3)


def test_stick_slip_constant_friction_limit() -> None:
    """decay_s_rad = 0 makes A29 give mu = mu_s in slip (not mu_c): T_slip = T_0, so the
    pendulum never sticks for finite time. Analytic: bit speed Omega (1 - cos w t), period
    2 pi / w, peak 2 Omega, minimum 0."""
    omega = 1.0
    sim, ref = _pendulum(omega, 0.0)
    rec = _run(sim, 12.0)
    t, v = rec["t"], rec["speed"]
    late = t > 1.5
    assert np.max(v[late]) == pytest.approx(2.0 * omega, rel=0.02)
    assert np.min(v[late]) > -0.02 * omega
    # period from the bit-speed maxima
    i = np.nonzero(late)[0]
    vi = v[i]
    peaks = i[1:-1][(vi[1:-1] > vi[:-2]) & (vi[1:-1] >= vi[2:]) & (vi[1:-1] > 1.5 * omega)]
    assert peaks.size >= 2
    period = float(np.mean(np.diff(t[peaks])))
    assert period == pytest.approx(2 * math.pi / ref["w"], rel=0.02)
    assert np.ptp(rec["wob"]) < 0.01 * sim.cfg.bit_rock.wob_static_n  # WOB held


def test_stick_slip_period_and_peak_speed() -> None:
    """Karnopp pendulum J th'' = k (Omega t - th) - T_b with static torque T_s = mu_s R W and
    slip torque T_c = mu_c R W (decay_s_rad = 100 s/rad: mu ~ mu_c once |th'| > 0.05 rad/s).
    With D = (T_s - T_c)/k, w = sqrt(k/J), starting to slip at twist T_s/k with th' = 0:
    th' = Omega (1 - cos w t) + D w sin w t, slip lasts (2/w)(pi - atan(D w / Omega)) and ends at
    twist (2 T_c - T_s)/k; the stick phase lasts 2 D / Omega. Period
    P = 2 D / Omega + (2 / w)(pi - atan(D w / Omega)), peak speed Omega + sqrt(Omega^2 + D^2 w^2).
    """
    omega = 2.0
    sim, ref = _pendulum(omega, 100.0)
    dd = (ref["Ts"] - ref["Tc"]) / ref["k"]
    w = ref["w"]
    period = 2 * dd / omega + 2 / w * (math.pi - math.atan(dd * w / omega))
    peak = omega + math.sqrt(omega**2 + (dd * w) ** 2)
    rec = _run(sim, 16.0)
    t, v, stick = rec["t"], rec["speed"], rec["stick"]
    assert stick.any() and (~stick).any()
    # starts of the long slip phases (> 1 s), ignoring the micro-slips while sticking
    starts = []
    k = 0
    while k < t.size:
        if not stick[k] and (k == 0 or stick[k - 1]):
            j = k
            while j < t.size and not stick[j]:
                j += 1
            if j >= t.size or t[j - 1] - t[k] > 1.0:
                starts.append(t[k])
            k = j
        else:
            k += 1
    assert len(starts) >= 4
    measured = (starts[-1] - starts[1]) / (len(starts) - 2)
    assert measured == pytest.approx(period, rel=0.05)
    assert np.max(v) == pytest.approx(peak, rel=0.03)
    assert np.min(v) > -0.05 * omega
    assert np.ptp(rec["wob"]) < 0.01 * sim.cfg.bit_rock.wob_static_n


# ---------------------------------------------------------------------------------------------
# Contact, compensator, bit-rock, environment laws


@pytest.mark.parametrize("od, idia, kh", [(0.127, 0.1086, 7.157e7), (0.2286, 0.0762, 5.851e9)])
def test_hertz_contact_force(od: float, idia: float, kh: float) -> None:
    # MODEL_NOTES.md §8: K_h = 1.9 E b^2 / D_o sqrt(b / D_o) = 7.157e7 (pipe), 5.851e9 (collar)
    k = hertz_stiffness(E_MOD, od, idia)
    assert k == pytest.approx(kh, rel=1e-3)
    clearance = 0.5 * (0.311 - od)
    pen = 2e-3
    ang = 0.7
    r = clearance + pen
    u, v = r * math.cos(ang), r * math.sin(ang)
    fx, fy, tq, fn, kn, _ = wall_contact(u, v, 0.0, 0.0, 5.0, clearance, k, 0.3, od / 2, 0.01)
    assert fn == pytest.approx(k * pen**1.5, rel=1e-12)
    assert kn == pytest.approx(1.5 * k * pen**0.5, rel=1e-12)
    # normal part toward the axis, friction tangential with |F_t| = mu F_n opposing the spin
    radial = fx * math.cos(ang) + fy * math.sin(ang)
    tang = -fx * math.sin(ang) + fy * math.cos(ang)
    assert radial == pytest.approx(-fn, rel=1e-12)
    assert tang == pytest.approx(-0.3 * fn, rel=1e-12)
    assert tq == pytest.approx(-0.3 * fn * od / 2, rel=1e-12)  # outer radius arm
    # no force inside the clearance
    assert (
        wall_contact(0.5 * clearance, 0.0, 0.0, 0.0, 5.0, clearance, k, 0.3, od / 2, 0.01)[3] == 0.0
    )
    # kn is dF_n/dr
    h = 1e-7
    fp = wall_contact(r + h, 0.0, 0, 0, 0, clearance, k, 0.3, od / 2, 0.01)[3]
    fm = wall_contact(r - h, 0.0, 0, 0, 0, clearance, k, 0.3, od / 2, 0.01)[3]
    assert (fp - fm) / (2 * h) == pytest.approx(kn, rel=1e-5)


def test_compensator_law() -> None:
    cfg = load_config(None)
    c = cfg.compensator
    kt = gas_spring_stiffness(
        c.piston_area_m2, c.initial_pressure_pa, c.gas_volume_m3, c.heat_capacity_ratio
    )
    assert kt == pytest.approx(21394.0, rel=1e-4)  # A^2 P0 a / V0 (MODEL_NOTES.md §6)
    f0, b, alpha, vreg = 856.29e3, 2860.0, 0.52, 1e-3
    no_stop = (0.0, 0.0, 1e7)
    # spring + damper: F_T0 + k s + B |s'|^alpha sign(s')
    for stroke, rate in ((0.3, 0.5), (-0.2, -0.8), (0.1, 0.0)):
        f, k, _, hit = compensator_force(stroke, rate, f0, kt, b, alpha, vreg, *no_stop)
        damp = math.copysign(b * abs(rate) ** alpha, rate) if rate else 0.0
        assert f == pytest.approx(f0 + kt * stroke + damp, rel=1e-12)
        assert k == kt and not hit
    fd, cd = damper_force(0.5, b, alpha, vreg)
    assert fd == pytest.approx(b * 0.5**alpha, rel=1e-12)
    assert cd == pytest.approx(alpha * b * 0.5 ** (alpha - 1), rel=1e-12)
    # regularised linear below v_reg, continuous at v_reg
    fd_lo, _ = damper_force(0.5 * vreg, b, alpha, vreg)
    assert fd_lo == pytest.approx(0.5 * b * vreg**alpha, rel=1e-12)
    assert damper_force(vreg * (1 - 1e-9), b, alpha, vreg)[0] == pytest.approx(
        damper_force(vreg, b, alpha, vreg)[0], rel=1e-6
    )
    assert damper_force(-0.5, b, alpha, vreg)[0] == pytest.approx(-fd, rel=1e-12)
    # end stops
    kstop = 1e7
    f, k, _, hit = compensator_force(2.5, 0.0, f0, kt, b, alpha, vreg, -2.0, 2.0, kstop)
    assert hit and k == kt + kstop
    assert f == pytest.approx(f0 + kt * 2.5 + kstop * 0.5, rel=1e-12)
    f, _, _, hit = compensator_force(-2.2, 0.0, f0, kt, b, alpha, vreg, -2.0, 2.0, kstop)
    assert hit and f == pytest.approx(f0 - kt * 2.2 - kstop * 0.2, rel=1e-12)
    assert not compensator_force(1.9, 0.0, f0, kt, b, alpha, vreg, -2.0, 2.0, kstop)[3]


def test_weight_on_bit_law_with_bounce() -> None:
    w0, kc, wb0 = 80e3, 2e7, 1.9997
    wob, dw = weight_on_bit(wb0 + 1e-3, wb0, w0, kc)  # bit pushed 1 mm further in
    assert wob == pytest.approx(100e3, rel=1e-9) and dw == kc
    wob, _ = weight_on_bit(wb0 - 2e-3, wb0, w0, kc)
    assert wob == pytest.approx(40e3, rel=1e-9)
    assert weight_on_bit(wb0 - 4e-3, wb0, w0, kc) == (0.0, 0.0)  # off bottom: bounce
    assert weight_on_bit(wb0 - 5e-3, wb0, w0, kc) == (0.0, 0.0)
    # A29 friction and eq 45 slip torque
    assert friction_coefficient(0.0, 0.8, 0.5, 0.9) == pytest.approx(0.8)
    assert friction_coefficient(5.0, 0.8, 0.5, 0.9) == pytest.approx(0.5 + 0.3 * math.exp(-4.5))
    tb, _ = slip_torque(5.0, 1.0, 80e3, 0.1555, 0.8, 0.5, 0.9)
    # ORACLES.md stick-slip: steady slip torque at 5 rad/s = 6261.5 N m, T_0 = 9952 N m
    assert tb == pytest.approx(6261.5, rel=1e-4)
    assert static_torque_limit(80e3, 0.1555, 0.8) == pytest.approx(9952.0, rel=1e-4)
    assert slip_torque(-5.0, -1.0, 80e3, 0.1555, 0.8, 0.5, 0.9)[0] == pytest.approx(-tb)


def test_karnopp_switch_eq45() -> None:
    # (stick, direction, bit speed, holding torque, WOB, R_b, mu_s, stick velocity): T_0 = 9952
    args = (80e3, 0.1555, 0.8, 0.1)
    assert karnopp_switch(False, 1.0, 2.0, 0.0, *args) == (True, False, 1.0)  # slips on
    assert karnopp_switch(False, 1.0, 0.05, 0.0, *args) == (False, True, 1.0)  # speed reached 0
    assert karnopp_switch(False, -1.0, 0.5, 0.0, *args) == (False, True, -1.0)  # reversed: held
    assert karnopp_switch(True, 1.0, 0.0, 9000.0, *args) == (True, True, 1.0)  # held within T_0
    # beyond T_0 the bit breaks away against the holding torque
    assert karnopp_switch(True, 1.0, 0.0, 11000.0, *args) == (False, False, -1.0)
    assert karnopp_switch(True, 1.0, 0.0, -11000.0, *args) == (False, False, 1.0)


def test_current_profile_a27() -> None:
    z = np.array([0.0, 100.0, 200.0, 600.0, 1200.0, 1300.0])
    v = current_speed(z, 1200.0, 0.93, 15.43, 0.03, 200.0)
    # MODEL_NOTES.md §7: surface total 1.393 m/s
    assert v[0] == pytest.approx(1.393, abs=5e-4)
    assert v[1] == pytest.approx(0.93 * (1100 / 1200) ** (1 / 7) + 0.03 * 15.43 * 0.5, rel=1e-9)
    assert v[2] == pytest.approx(0.93 * (1000 / 1200) ** (1 / 7), rel=1e-9)  # below Ekman
    assert v[4] == pytest.approx(0.0, abs=1e-12) and v[5] == 0.0
    assert np.all(np.diff(v[:5]) < 0)


def test_wave_number_from_dispersion() -> None:
    k = wave_number(11.2, 1200.0, 9.81)
    # MODEL_NOTES.md §7: wavelength 195.85 m for an 11.2 s wave in 1200 m of water
    assert 2 * math.pi / k == pytest.approx(195.85, abs=0.01)
    assert (2 * math.pi / 11.2) ** 2 == pytest.approx(9.81 * k * math.tanh(k * 1200.0), rel=1e-12)
    k_shallow = wave_number(11.2, 20.0, 9.81)
    assert (2 * math.pi / 11.2) ** 2 == pytest.approx(
        9.81 * k_shallow * math.tanh(k_shallow * 20.0), rel=1e-12
    )
    sim = Simulator(load_config(None, ["numerics.element_length_m=100"]))
    assert sim.info.wave_length_m == pytest.approx(195.85, abs=0.01)
