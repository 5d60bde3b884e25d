"""The mends of issue 25 (the model's envelope), kernel by kernel and on the mechanisms the fuzz
suite found (docs/model.md "The model's envelope"):

* the wall on the interior points of the hole elements: its forces are the gradient of the
  Hertz potential through the shape functions, its Newton-matrix block is their Jacobian, it
  holds a bowed element within the hole and leaves a string lying on the wall alone;
* the compressive tension stiffening of elements past buckling: K_e(d) - K_e(d at w' = 0) by
  the numpy reference tangent, only beyond the element's limit; the limits (Lubinski,
  Dawson & Paslay) by hand;
* the damped Newton iteration (backtracking), on a step of the model, converges where modified
  Newton with a too soft matrix does not, and it runs only after the finest subdivision fails;
* the removal of the compressed elements' damping, and the Hermite values of the interior points;
* a string pushed into the rock with the whole heave, without compensator, stays calm (it
  whirled at 10-35 m/s until no step could be solved before);
* a step that cannot be solved says what physically happened and what to do.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_sim.config import load_config
from drillstring_sim.model import Simulator, SolverError, StepInputs, envelope
from drillstring_sim.model import contact as ct
from drillstring_sim.model import element as el
from drillstring_sim.model import newton as nw
from drillstring_sim.model.banded import band_to_dense, new_band
from drillstring_sim.model.damping import compression_limits

pytestmark = pytest.mark.timeout(300)

E_MOD, G_MOD = 2.1e11, 7.96e10
PIPE_OD, PIPE_ID = 0.127, 0.1086
QUIET = [
    "sea.current.enabled=false",
    "sea.waves.enabled=false",
    "platform.drift.mean_m=0",
    "platform.drift.amplitude_m=0",
    "platform.heave.amplitude_m=0",
]


def _one_element(length: float = 20.0) -> np.ndarray:
    area = math.pi / 4 * (PIPE_OD**2 - PIPE_ID**2)
    inertia = math.pi / 64 * (PIPE_OD**4 - PIPE_ID**4)
    return el.element_properties(
        np.array([length]),
        np.array([E_MOD * area]),
        np.array([E_MOD * inertia]),
        np.array([G_MOD * 2 * inertia]),
        np.array([(E_MOD - G_MOD) * inertia]),
    )


# ---------------------------------------------------------------------------------------------
# the wall on the elements' interior points


def _bowed(bow: float, length: float = 20.0) -> np.ndarray:
    """One element whose nodes lie on the wall (r = clearance) and whose slopes bow it out."""
    c = 0.092
    d = np.zeros(12)
    d[0] = d[6] = c  # u at both nodes on the wall
    d[1], d[7] = bow, -bow  # u' opposite: a symmetric bow, u(1/2) = c + l bow / 4
    d[2], d[8] = 0.01, -0.004  # a little v, so that e_r is not along x only
    return d


def _interior(d: np.ndarray, v: np.ndarray, length: float, mu: float):
    r = np.zeros(12)
    knode = np.zeros((2, ct.N_INTERIOR * ct.N_KI))
    res = ct.interior_wall_contact(d, v, 0, length, 0.1012, 3.6e7, mu, 0.0635, 0.01, r, knode, 0)
    return r, knode, res


def _potential(d: np.ndarray, length: float) -> float:
    """sum over the interior points of K (pen)^2.5 / 2.5: the Hertz law's potential."""
    total = 0.0
    for s in ct.INTERIOR_POINTS:
        h = ct.hermite_values(s, length)
        u = h[0] * d[0] + h[1] * d[1] + h[2] * d[6] + h[3] * d[7]
        w = h[0] * d[2] + h[1] * d[3] + h[2] * d[8] + h[3] * d[9]
        pen = math.hypot(u, w) - 0.1012
        if pen > 0.0:
            total += 3.6e7 * pen**2.5 / 2.5
    return total


def test_interior_wall_force_is_the_gradient_of_the_hertz_potential() -> None:
    length = 20.0
    d = _bowed(0.006, length)
    r, _, (n_on, fn_max, _) = _interior(d, np.zeros(12), length, 0.0)
    assert n_on == 2 and fn_max > 0.0
    h = 1e-7
    for i in (0, 1, 2, 3, 6, 7, 8, 9):
        dp, dm = d.copy(), d.copy()
        dp[i] += h
        dm[i] -= h
        grad = (_potential(dp, length) - _potential(dm, length)) / (2 * h)
        assert r[i] == pytest.approx(grad, rel=1e-5, abs=1e-3 * fn_max), i
    assert np.all(r[[4, 5, 10, 11]] == 0.0)  # no axial force, no torque without friction


def test_interior_wall_band_is_the_jacobian_of_its_force() -> None:
    length = 20.0
    d = _bowed(0.006, length)
    _, knode, _ = _interior(d, np.zeros(12), length, 0.0)
    band = new_band(12)
    ct.interior_contact_band(knode, 0, 0.0, band, np.empty(10, dtype=np.int64), np.empty((10, 10)))
    dense = band_to_dense(band)
    h = 1e-8
    for j in (0, 1, 2, 3, 6, 7, 8, 9):
        dp, dm = d.copy(), d.copy()
        dp[j] += h
        dm[j] -= h
        col = (
            _interior(dp, np.zeros(12), length, 0.0)[0]
            - _interior(dm, np.zeros(12), length, 0.0)[0]
        ) / (2 * h)
        np.testing.assert_allclose(dense[:, j], col, rtol=2e-4, atol=1e-6 * np.max(np.abs(dense)))


def test_interior_wall_friction_opposes_the_slip_and_turns_the_string() -> None:
    length = 20.0
    d = _bowed(0.006, length)
    v = np.zeros(12)
    v[5] = v[11] = 10.0  # spinning at 10 rad/s: the contact points slip along e_t
    r, _, (_, _, torque) = _interior(d, v, length, 0.3)
    assert torque < 0.0  # the wall torque brakes the rotation
    assert r[5] > 0.0 and r[11] > 0.0  # r -= f: the torque on theta is negative


def test_interior_points_leave_a_string_on_the_wall_alone() -> None:
    """A straight element lying on the wall (its interior within the clearance plus the
    allowance): no interior force, so the model is the one before, to the bit."""
    d = _bowed(0.0)
    r, knode, (n_on, _, _) = _interior(d, np.zeros(12), 20.0, 0.3)
    assert n_on == 0 and not np.any(r) and not np.any(knode)


# ---------------------------------------------------------------------------------------------
# the compressive tension stiffening


def _compressed_state(strain: float, length: float = 20.0) -> np.ndarray:
    rng = np.random.default_rng(3)
    d = np.zeros(12)
    d[[0, 2, 6, 8]] = 0.05 * rng.standard_normal(4)
    d[[1, 3, 7, 9]] = 0.004 * rng.standard_normal(4)
    d[4], d[10] = 0.0, strain * length
    d[5], d[11] = 0.0, 0.3
    return d


def test_compressed_tension_stiffening_is_the_tangent_at_the_strain_less_at_none() -> None:
    elem = _one_element()
    flags = el.coupling_flags("two_way")
    d = _compressed_state(-2e-4)  # 143 kN of compression in 5 in pipe
    n_ax = el.element_axial_force(d, 0, elem, 1.0, el.GAUSS_S, el.GAUSS_W)
    assert n_ax < -100e3
    band = new_band(12)
    worst = np.zeros(2)
    count = el.compressed_tension_stiffening(
        d, elem, flags, el.GAUSS_S, el.GAUSS_W, np.array([50e3]), band, worst
    )
    assert count == 1 and worst[0] == 0 and worst[1] == pytest.approx(-n_ax / 50e3)
    d0 = d.copy()
    d0[10] = d0[4]  # the same element at zero axial strain
    expected = el.tangent_dense_numpy(d, elem, flags) - el.tangent_dense_numpy(d0, elem, flags)
    np.testing.assert_allclose(
        band_to_dense(band), expected, rtol=1e-9, atol=1e-9 * np.max(np.abs(expected))
    )
    # the lateral block of the difference is the negative tension stiffening
    lat = [0, 1, 2, 3, 6, 7, 8, 9]
    assert np.max(np.linalg.eigvalsh(expected[np.ix_(lat, lat)])) < 1e-6 * np.max(np.abs(expected))
    # below the limit (or in tension) nothing is added
    band[:] = 0.0
    assert (
        el.compressed_tension_stiffening(
            d, elem, flags, el.GAUSS_S, el.GAUSS_W, np.array([200e3]), band, worst
        )
        == 0
    )
    assert not np.any(band) and worst[0] == -1.0


def test_compression_limits_by_hand() -> None:
    """Lubinski 1.94 (EI w^2)^(1/3) in the sea; in the hole also Dawson & Paslay
    2 sqrt(EI w sin(alpha) / r): the numbers of damping.compression_limits' docstring."""
    sim = Simulator(load_config(None, ["numerics.element_length_m=50"]))
    sys_ = sim.system
    lim = compression_limits(sys_)
    sea = np.nonzero(sys_.mesh.elem_in_sea)[0][0]
    hole_pipe = np.nonzero(~sys_.mesh.elem_in_sea & (sys_.mesh.elem_segment == 0))[0][0]
    collar = np.nonzero(sys_.mesh.elem_segment == 1)[0][0]
    ei_p, ei_c = E_MOD * 5.94189e-6, E_MOD * 1.32397e-4
    w_p, w_c = 227.96, 2442.65  # ORACLES.md buoyed weights
    assert lim[sea] == pytest.approx(1.94 * (ei_p * w_p**2) ** (1 / 3), rel=1e-3)
    sin_a = math.sin(0.0175)
    assert lim[hole_pipe] == pytest.approx(2 * math.sqrt(ei_p * w_p * sin_a / 0.092), rel=1e-3)
    assert lim[collar] == pytest.approx(2 * math.sqrt(ei_c * w_c * sin_a / 0.0412), rel=1e-3)
    assert lim[sea] == pytest.approx(7.8e3, rel=0.02)
    assert lim[collar] == pytest.approx(339e3, rel=0.01)


# ---------------------------------------------------------------------------------------------
# the damped iteration


def _soft_factor(sim: Simulator, c: float) -> tuple[np.ndarray, np.ndarray]:
    """The simulator's Newton matrix K (its band Cholesky factor, whose diagonal row holds the
    reciprocals 1/L_jj) and the bordered column K^-1 e scaled as for c K: a matrix c times the
    true one, whose corrections are 1/c times too long."""
    st = sim._st
    factor = st.factor.copy()
    factor[1:] *= math.sqrt(c)
    factor[0] /= math.sqrt(c)
    return factor, st.stick_column / c


def _attempt(sim: Simulator, factor, column, damped: bool) -> tuple[int, np.ndarray]:
    """newton.attempt from the simulator's accepted state with the given factor and column
    (the simulator's arrays untouched but the trial ones); (corrections or -1, trial d)."""
    st = sim._st
    args = list(sim._attempt_args(st.stick, True))
    for i, x in enumerate(args):
        if x is st.factor:
            args[i] = factor
        elif x is st.stick_column:
            args[i] = column
        elif x is sim._rho:
            args[i] = sim._rho.copy()
    n_it = nw.attempt(*args, damped)
    return n_it, sim._d1.copy()


def test_damped_iteration_converges_where_modified_newton_diverges() -> None:
    """newton.attempt on one step of the model with a Newton matrix 0.45 x the true one (each
    correction 2.2 x too long: modified Newton overshoots by 1.2 x each iteration and does not
    converge): the damped iteration (backtracking, the last rung of the re-solve ladder) takes
    the corrections back by halves and converges to the step's solution, the one the true
    matrix finds."""
    sim = Simulator(
        load_config(None, ["numerics.element_length_m=50", "numerics.max_newton_iterations=60"])
    )
    for _ in range(20):
        sim.advance()
    good, column = _soft_factor(sim, 1.0)
    n_ref, d_ref = _attempt(sim, good, column, False)
    assert n_ref > 0
    soft, soft_column = _soft_factor(sim, 0.45)
    n_plain, _ = _attempt(sim, soft, soft_column, False)
    assert n_plain == -1
    n_damped, d_damped = _attempt(sim, soft, soft_column, True)
    assert 0 < n_damped <= 60
    scale = np.max(np.abs(d_ref - sim._st.d))
    assert np.max(np.abs(d_damped - d_ref)) < 1e-6 * scale
    # with the true matrix the damped iteration is modified Newton, checked at every point
    n_true, d_true = _attempt(sim, good, column, True)
    assert n_true > 0 and np.max(np.abs(d_true - d_ref)) < 1e-6 * scale


def test_the_damped_rung_runs_only_after_the_finest_level_fails(monkeypatch) -> None:
    """Newton bounded to one correction, to an unreachable tolerance, one subdivision level:
    the step is tried whole, then in 2 substeps, then in 2 substeps with the damped iteration,
    and only then the run ends; the steps before it are plain."""
    calls: list[bool] = []
    real = nw.attempt

    def spy(*args):
        calls.append(bool(args[-1]))
        return real(*args)

    sim = Simulator(load_config(None, ["numerics.element_length_m=50", *QUIET]))
    sim.advance()
    monkeypatch.setattr(nw, "attempt", spy)
    for _ in range(5):
        sim.advance()
    assert calls and not any(calls)  # the ordinary steps (stepped in Python or compiled)
    sim = Simulator(
        load_config(
            None,
            [
                "numerics.element_length_m=50",
                "numerics.max_newton_iterations=1",
                "numerics.newton_tolerance=1e-16",
                "numerics.max_step_subdivision_levels=1",
                *QUIET,
            ],
        )
    )
    calls.clear()
    with pytest.raises(SolverError):
        sim.advance()
    assert calls[-1] is True and calls.count(True) >= 1
    first = calls.index(True)
    assert first > 0 and not any(calls[:first])
    assert sim._damped is False  # reset for the next step


def test_remove_compressed_damping_takes_s_corr_s_out_of_the_free_rows() -> None:
    rng = np.random.default_rng(5)
    n = 24
    corr = new_band(n)
    corr[:] = rng.standard_normal(corr.shape)
    sqrt_beta = rng.uniform(0.01, 0.1, n)
    free = np.ones(n, dtype=np.bool_)
    free[[4, 10]] = False  # prescribed: their rows and columns of keff stay as they are
    damp = rng.standard_normal(corr.shape)
    keff = rng.standard_normal(corr.shape)
    damp0, keff0 = damp.copy(), keff.copy()
    c1 = 2000.0
    nw.remove_compressed_damping(0, corr, sqrt_beta, c1, free, damp, keff)
    assert np.array_equal(damp, damp0) and np.array_equal(keff, keff0)  # none: untouched
    nw.remove_compressed_damping(3, corr, sqrt_beta, c1, free, damp, keff)
    s = np.diag(sqrt_beta)
    full = band_to_dense(corr)
    expected_damp = band_to_dense(damp0) - s @ full @ s
    mask = np.outer(free, free)
    expected_keff = band_to_dense(keff0) - c1 * np.where(mask, s @ full @ s, 0.0)
    np.testing.assert_allclose(band_to_dense(damp), expected_damp, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(band_to_dense(keff), expected_keff, rtol=1e-12, atol=1e-9)


def test_hermite_values_interpolate_the_nodal_values_and_slopes() -> None:
    length = 20.0
    assert ct.hermite_values(0.0, length) == pytest.approx((1.0, 0.0, 0.0, 0.0))
    assert ct.hermite_values(1.0, length) == pytest.approx((0.0, 0.0, 1.0, 0.0))
    h = 1e-6
    for s, expected in ((0.0, (0.0, 1.0, 0.0, 0.0)), (1.0, (0.0, 0.0, 0.0, 1.0))):
        lo = np.array(ct.hermite_values(max(s - h, 0.0), length))
        hi = np.array(ct.hermite_values(min(s + h, 1.0), length))
        slope = (hi - lo) / ((min(s + h, 1.0) - max(s - h, 0.0)) * length)  # d/dz
        np.testing.assert_allclose(slope, expected, atol=1e-5)
    for s in ct.INTERIOR_POINTS:  # a rigid shift and a rigid tilt are reproduced
        v = ct.hermite_values(s, length)
        assert v[0] + v[2] == pytest.approx(1.0)
        assert v[1] + v[3] + length * v[2] == pytest.approx(s * length)


# ---------------------------------------------------------------------------------------------
# the mechanisms, on the model


def _hold_heave(sim: Simulator, heave: float, periods: int, rotary: float) -> list:
    return [
        sim.advance(StepInputs(heave_m=heave, rotary_speed_rad_s=rotary)) for _ in range(periods)
    ]


def test_string_pushed_into_the_rock_without_compensator_stays_calm() -> None:
    """No compensator, the platform 3 m down at 1 m/s (the whole heave range): the rig pushes
    the string into the rock with ~1 MN and the pipe above the collar is compressed 20-40 x
    past its buckling load in the hole. Its coupling damping was negative there, and it whirled
    at 10-35 m/s until no step could be solved (issue 25); now it lies buckled and calm, the
    first refresh past the load says so in physical words, and the envelope finds it."""
    over = [
        "numerics.element_length_m=20",
        "compensator.enabled=false",
        *QUIET,
        "inputs.heave_speed_limit_m_s=1",
    ]
    sim = Simulator(load_config(None, over))
    _hold_heave(sim, 0.0, 50, 0.0)
    outs = _hold_heave(sim, -3.0, 500, 0.0)  # 3 s down, then held 2 s
    wob = np.array([o.wob_n for o in outs])
    assert wob.max() > 700e3
    speeds = []
    for _ in range(20):
        sim.advance(StepInputs(heave_m=-3.0, rotary_speed_rad_s=0.0))
        v = sim._st.v.reshape(-1, 6)
        speeds.append(float(np.max(np.hypot(v[:, 0], v[:, 2]))))
    assert max(speeds) < 0.5, speeds  # it whirled at 10-35 m/s
    warned = [w for w in outs[-1].warnings if "buckling load" in w]
    assert len(warned) == 1 and "in the hole" in warned[0] and "kN" in warned[0]
    found = sim.envelope()
    assert found and "drill_pipe" in found[0].text and "buckling load" in found[0].text
    assert found[0].ratio > 5.0


def test_a_step_that_cannot_be_solved_says_what_happened_and_what_to_do() -> None:
    """Newton bounded to one iteration, to an unreachable tolerance, and no subdivision: the
    first step fails; the error
    starts with the state in physical words and names what the user can do."""
    sim = Simulator(
        load_config(
            None,
            [
                "numerics.element_length_m=50",
                "numerics.max_newton_iterations=1",
                "numerics.newton_tolerance=1e-16",
                "numerics.max_step_subdivision_levels=0",
                "compensator.enabled=false",
                *QUIET,
            ],
        )
    )
    with pytest.raises(SolverError) as exc:
        for _ in range(50):
            sim.advance(StepInputs(heave_m=-3.0, rotary_speed_rad_s=20.0))
    err = exc.value
    assert err.physical and str(err).startswith(err.physical)
    assert "restore the last snapshot" in err.advice and "reset" in err.advice
    assert "did not converge" in str(err)  # the solver's account follows


def test_envelope_words_rank_and_advise() -> None:
    findings = [
        envelope.Finding(0.9, "a", "do a"),
        envelope.Finding(5.0, "b", "do b"),
        envelope.Finding(2.0, "c", "do b"),
    ]
    findings.sort(key=lambda f: -f.ratio)
    what, todo = envelope.words(findings, n=2)
    assert what == "b; c"
    assert todo == "restore the last snapshot (~/restore) or reset (~/reset); do b"
    what, todo = envelope.words([])
    assert what.startswith("no monitored quantity near its limit")
    assert todo == "restore the last snapshot (~/restore) or reset (~/reset)"


def test_a_string_leaning_past_the_formulation_is_warned_once_in_words() -> None:
    """The slope warning of outputs.collect (model/envelope.py SLOPE_LIMIT_RAD, docs/model.md
    'Large slopes at the top'): a node bent past the limit is named with its depth, its
    slope and what to do, once per run; below the limit nothing is said."""
    from drillstring_sim.model.mesh import DOF_PER_NODE, DU, DV

    sim = Simulator(load_config(None, ["numerics.element_length_m=50"]))
    out = sim.advance(StepInputs())
    assert not [w for w in out.warnings if "leans" in w]
    st, collect = sim._st, sim._out.collect  # the accepted state and its collector
    node = 3
    u = DOF_PER_NODE * node
    saved = st.d.copy()
    st.d[u + DU], st.d[u + DV] = 0.9 * envelope.SLOPE_LIMIT_RAD, 0.0  # below: silent
    out = collect(st, sim._kin, 1, 1.0, False, 0, 0)
    assert not [w for w in out.warnings if "leans" in w]
    # past it, split over both planes (the slope is |(u', v')|)
    st.d[u + DU] = st.d[u + DV] = 0.25
    out = collect(st, sim._kin, 1, 1.0, False, 0, 0)
    leans = [w for w in out.warnings if "leans" in w]
    assert len(leans) == 1, out.warnings
    z = sim.system.mesh.node_z_m[node]
    assert f"at {z:.0f} m leans {math.hypot(0.25, 0.25):.3g} rad" in leans[0]
    assert f"{envelope.SLOPE_LIMIT_RAD:g} rad" in leans[0] and "more slowly" in leans[0]
    st.d[u + DU] = st.d[u + DV] = 0.4  # once per run
    out = collect(st, sim._kin, 1, 1.0, False, 0, 0)
    assert len([w for w in out.warnings if "leans" in w]) == 1
    st.d[:] = saved
