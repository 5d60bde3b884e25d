"""Time integration and the Simulator stepping API.

* Newmark average acceleration (integrator.newmark_predict / newmark_update, the project's
  kernels) on an undamped linear SDOF: period ratio and energy (ORACLES.md, Newmark);
* StepOutputs complete and finite; save_state / restore_state bit-exact; SolverError on
  non-convergence; StepInputs reach the model (heave -> WOB, rotary speed -> top speed, drift
  -> top offset, active compensator force -> top tension).
"""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

from drillstring_sim.config import load_config
from drillstring_sim.model import INPUT_FIELDS, Simulator, SolverError, StepInputs, StepOutputs
from drillstring_sim.model import integrator as it

pytestmark = pytest.mark.timeout(120)

COARSE = ["numerics.element_length_m=50"]
QUIET = [
    "sea.current.enabled=false",
    "sea.waves.enabled=false",
    "platform.drift.mean_m=0",
    "platform.drift.amplitude_m=0",
    "platform.heave.amplitude_m=0",
]


# ---------------------------------------------------------------------------------------------
# Newmark on an SDOF


def _sdof_step(state: np.ndarray, omega: float, dt: float) -> np.ndarray:
    """One step of m a + k d = 0 (m = 1, k = omega^2) with the project's predictor, the
    Newton correction on the linear residual and the project's Newmark update."""
    d0, v0, a0 = state[0:1].copy(), state[1:2].copy(), state[2:3].copy()
    d, v, a = np.empty(1), np.empty(1), np.empty(1)
    it.newmark_predict(d0, v0, a0, dt, d, v, a)
    _, c1, c2 = it.newmark_coefficients(dt, 0.5)  # average acceleration
    k_eff = omega**2 + c2
    for _ in range(3):
        r = a + omega**2 * d
        it.newmark_update(d, v, a, -r / k_eff, c1, c2)
    assert abs(a[0] + omega**2 * d[0]) <= 1e-12 * (abs(a[0]) + omega**2 * abs(d[0]) + 1e-300)
    return np.array([d[0], v[0], a[0]])


@pytest.mark.parametrize("wdt, ratio", [(0.1, 1.000833), (1.0, 1.078405)])
def test_newmark_period_ratio(wdt: float, ratio: float) -> None:
    omega = 2.0
    dt = wdt / omega
    # one-step amplification matrix on (d, v) (a is slaved: a = -omega^2 d)
    cols = [
        _sdof_step(np.array([1.0, 0.0, -(omega**2)]), omega, dt)[:2],
        _sdof_step(np.array([0.0, 1.0, 0.0]), omega, dt)[:2],
    ]
    amp = np.column_stack(cols)
    lam = np.linalg.eigvals(amp)
    assert np.allclose(np.abs(lam), 1.0, atol=1e-12)  # no numerical damping
    phase = float(np.max(np.angle(lam)))
    # ORACLES.md Newmark: T_num / T = 1.000833 (w dt = 0.1), 1.078405 (w dt = 1), tol 1e-6
    assert wdt / phase == pytest.approx(ratio, abs=1e-6)
    # the same from a time history: zero up-crossings of d over many periods
    state = np.array([0.0, 1.0, 0.0])
    t_num = 2 * math.pi / omega * ratio
    n = round(6 * t_num / dt) + 2
    hist = np.empty(n)
    for k in range(n):
        hist[k] = state[0]
        state = _sdof_step(state, omega, dt)
    up = np.nonzero((hist[:-1] < 0) & (hist[1:] >= 0))[0]
    tc = (up + hist[up] / (hist[up] - hist[up + 1])) * dt  # linear interpolation
    if wdt <= 0.1:
        assert np.mean(np.diff(tc)) / (2 * math.pi / omega) == pytest.approx(ratio, abs=2e-5)


@pytest.mark.parametrize("wdt", [0.1, 1.0])
def test_newmark_energy_constant(wdt: float) -> None:
    omega = 3.0
    dt = wdt / omega
    state = np.array([0.7, -1.3, -(omega**2) * 0.7])
    e0 = 0.5 * state[1] ** 2 + 0.5 * omega**2 * state[0] ** 2
    worst = 0.0
    for _ in range(2000):
        state = _sdof_step(state, omega, dt)
        e = 0.5 * state[1] ** 2 + 0.5 * omega**2 * state[0] ** 2
        worst = max(worst, abs(e / e0 - 1.0))
    # ORACLES.md Newmark: energy constant to round-off, tolerance 1e-6
    assert worst < 1e-6
    assert worst < 1e-11


# ---------------------------------------------------------------------------------------------
# Simulator API


@pytest.fixture(scope="module")
def coarse_sim() -> Simulator:
    return Simulator(load_config(None, COARSE))


def _all_finite(out: StepOutputs) -> None:
    for f in dataclasses.fields(StepOutputs):
        val = getattr(out, f.name)
        if isinstance(val, np.ndarray):
            assert val.size > 0 and np.all(np.isfinite(val)), f.name
        elif isinstance(val, (bool, np.bool_)):
            continue
        elif isinstance(val, tuple):  # warnings: strings
            assert all(isinstance(x, str) for x in val), f.name
        else:
            assert math.isfinite(float(val)), f.name


def test_advance_returns_every_field(coarse_sim: Simulator) -> None:
    sim = coarse_sim
    info = sim.info
    assert info.dofs == 6 * info.n_nodes and info.n_elements == info.n_nodes - 1
    assert info.steps_per_output == 10 and info.output_period_s == pytest.approx(0.01)
    t0 = sim.t_s
    outs = [sim.advance() for _ in range(30)]
    out = outs[-1]
    assert isinstance(out, StepOutputs)
    assert out.t_s == pytest.approx(t0 + 0.3, abs=1e-9)
    assert out.steps == 10
    for o in outs:
        _all_finite(o)
    nsea = info.seawater_node_z_m.size
    assert out.lateral_z_m.shape == out.lateral_u_m.shape == out.lateral_v_m.shape == (nsea,)
    np.testing.assert_allclose(out.lateral_z_m, info.seawater_node_z_m)
    assert isinstance(out.contact_nodes, int) and isinstance(out.newton_iterations_max, int)
    for name in ("stick", "bounce", "reverse", "stroke_limit_hit"):
        assert isinstance(getattr(out, name), bool)
    assert out.wob_n >= 0.0 and out.bounce == (out.wob_n <= 0.0)
    # embedded inputs are reported as applied
    emb = sim.embedded_inputs(out.t_s)
    assert out.heave_m == pytest.approx(emb.heave_m, abs=1e-12)
    assert out.drift_x_m == pytest.approx(emb.drift_x_m, abs=1e-12)
    assert out.rotary_speed_cmd_rad_s == pytest.approx(5.0)
    assert out.lateral_u_m[0] == pytest.approx(emb.drift_x_m, abs=1e-12)
    assert out.rotary_speed_rad_s == pytest.approx(5.0)
    assert out.top_tension_n == pytest.approx(info.hook_load_static_n, rel=0.05)


def test_save_restore_is_bit_exact() -> None:
    """Restore, then the same inputs: every output of every period is identical (the state
    is saved at t = 0.2 s, where the Newton matrix is refreshed on the next step)."""
    sim = Simulator(load_config(None, COARSE))
    for _ in range(20):
        sim.advance()
    state = pickle.loads(pickle.dumps(sim.save_state()))
    ins = [
        None if k % 3 else StepInputs(heave_m=0.1 * k, rotary_speed_rad_s=4.0) for k in range(30)
    ]
    first = [sim.advance(x) for x in ins]
    sim.restore_state(state)
    second = [sim.advance(x) for x in ins]
    diffs = []
    for a, b in zip(first, second, strict=True):
        for f in dataclasses.fields(StepOutputs):
            va, vb = getattr(a, f.name), getattr(b, f.name)
            if not np.array_equal(np.asarray(va), np.asarray(vb)):
                diffs.append((round(a.t_s, 3), f.name, va, vb))
    assert not diffs, f"{len(diffs)} outputs differ after restore_state, first: {diffs[:3]}"


def test_solver_error_when_newton_cannot_converge() -> None:
    sim = Simulator(
        load_config(
            None, [*COARSE, "numerics.max_newton_iterations=1", "numerics.newton_tolerance=1e-12"]
        )
    )
    with pytest.raises(SolverError) as exc:
        for _ in range(50):
            sim.advance()
    assert exc.value.t_s > 0.0
    assert "converge" in str(exc.value)


@pytest.mark.parametrize(
    ("inputs", "field"),
    [
        (StepInputs(rotary_speed_rad_s=1e6), "rotary_speed_rad_s"),
        (StepInputs(drift_x_m=1e5), "drift_x_m"),
    ],
    ids=["rotary", "drift"],
)
def test_absurd_input_is_warned_and_slew_limited(inputs: StepInputs, field: str) -> None:
    """A value far outside the physical range is warned about once (naming the input, its value
    and the range) and approached at the slew limit, without a solver failure."""
    sim = Simulator(load_config(None, COARSE))
    for _ in range(20):
        out = sim.advance(inputs)
    assert len(out.warnings) == 1
    assert field in out.warnings[0] and "outside the physical range" in out.warnings[0]
    assert out.inputs_limited == 1 and out.inputs_limited_total == 20
    lim = sim._limits
    applied = out.rotary_speed_cmd_rad_s if field == "rotary_speed_rad_s" else out.drift_x_m
    start = 0.0 if field == "rotary_speed_rad_s" else 5.0  # S0 - SL of the default drift
    if field == "rotary_speed_rad_s":  # rate limit only: a straight ramp
        assert applied == pytest.approx(lim.rate_max[field] * 0.2, rel=1e-9)
    else:  # acceleration limit from rest: a parabola
        assert applied - start == pytest.approx(0.5 * lim.accel_max[field] * 0.2**2, rel=0.1)


def test_heave_input_changes_wob() -> None:
    """Platform raised 0.5 m (ramped over 5 s, held): the quasi-static WOB drop is the
    platform rise times the series stiffness string + rock + compensator (ORACLES.md:
    19 878 N/m)."""
    cfg = load_config(None, [*COARSE, *QUIET, "top_drive.rotary_speed_rad_s=0"])
    sim = Simulator(cfg)
    ref = Simulator(cfg)
    wob, wob_ref = [], []
    for k in range(3000):
        t = (k + 1) * sim.output_period_s
        out = sim.advance(StepInputs(heave_m=0.5 * min(t / 5.0, 1.0)))
        out_ref = ref.advance(StepInputs(heave_m=0.0))
        if t > 20.0:
            wob.append(out.wob_n)
            wob_ref.append(out_ref.wob_n)
    assert out.heave_m == pytest.approx(0.5)
    drop = float(np.mean(wob_ref) - np.mean(wob))
    assert np.mean(wob_ref) == pytest.approx(80e3, rel=1e-3)
    assert drop == pytest.approx(0.5 * 19878.0, rel=0.05)
    # the compensator takes most of the rise: stroke = drop / k_T, k_T = 21 394 N/m
    assert out.stroke_m == pytest.approx(drop / 21394.0, rel=0.02)


def test_rotary_speed_input_drives_top() -> None:
    """A commanded rotary speed is reached at the top-drive acceleration limit
    (inputs.rotary_acceleration_limit_rad_s2) and then held exactly."""
    sim = Simulator(load_config(None, COARSE))
    acc = sim.cfg.inputs.rotary_acceleration_limit_rad_s2
    out = sim.advance(StepInputs(rotary_speed_rad_s=3.0))
    assert out.rotary_speed_cmd_rad_s == pytest.approx(acc * 0.01)
    assert out.inputs_limited == 1
    prev = out.rotary_speed_cmd_rad_s
    for _ in range(120):
        out = sim.advance(StepInputs(rotary_speed_rad_s=3.0))
        assert out.rotary_speed_cmd_rad_s - prev <= acc * 0.01 * (1 + 1e-9)
        prev = out.rotary_speed_cmd_rad_s
    assert out.rotary_speed_cmd_rad_s == 3.0
    assert out.rotary_speed_rad_s == pytest.approx(3.0)
    assert out.inputs_limited == 0
    assert out.bit_twist_rad < 0.0  # the top runs ahead of the (stuck or slower) bit
    for _ in range(100):
        out = sim.advance(StepInputs(rotary_speed_rad_s=1.0))
    assert out.rotary_speed_rad_s == pytest.approx(1.0)


def test_active_compensator_force_input() -> None:
    """An upward active force F_a (ramped over 5 s, held) lifts the top by
    F_a / (k_T + k_sr): the WOB falls and the top tension rises by F_a k_sr / (k_T + k_sr),
    k_sr = 280 417 N/m, k_T = 21 394 N/m (ORACLES.md series stiffness)."""
    cfg = load_config(None, [*COARSE, *QUIET, "top_drive.rotary_speed_rad_s=0"])
    sim = Simulator(cfg)
    fa = 5e3
    wob, ten = [], []
    for k in range(3000):
        t = (k + 1) * sim.output_period_s
        out = sim.advance(StepInputs(compensator_force_n=fa * min(t / 5.0, 1.0)))
        if t > 20.0:
            wob.append(out.wob_n)
            ten.append(out.top_tension_n)
    assert out.compensator_force_cmd_n == pytest.approx(fa)
    share = fa * 280417.0 / (280417.0 + 21394.0)
    assert 80e3 - np.mean(wob) == pytest.approx(share, rel=0.05)
    assert np.mean(ten) - sim.info.hook_load_static_n == pytest.approx(share, rel=0.05)


def test_drift_inputs() -> None:
    sim = Simulator(load_config(None, [*COARSE, *QUIET]))
    sim.advance()
    for _ in range(500):  # a 2 m step at 0.5 m/s^2, braking: 2 sqrt(2 / 0.5) = 4 s
        out = sim.advance(StepInputs(drift_x_m=2.0, drift_y_m=1.0))
    assert out.drift_x_m == pytest.approx(2.0) and out.drift_y_m == pytest.approx(1.0)
    assert out.lateral_u_m[0] == pytest.approx(2.0)
    assert out.lateral_v_m[0] == pytest.approx(-1.0)  # model y = -y (REP-103 at the boundary)
    # the reconstructed inputs, and the drawworks command (its own drive, model/drawworks.py)
    fields = {f.name for f in dataclasses.fields(StepInputs)}
    assert set(INPUT_FIELDS) | {"block_velocity_m_s"} == fields
