"""Robustness of the model under controller inputs (issue 9): the documented input ranges thrown
at it in seeded random sequences of steps, ramps and bursts; the cases of the issue; the input
reconstruction and its slew limits; the start-up fixes; the stick/slip consistency.

Offline, coarse mesh (50 m elements), so that the whole file stays within a few seconds of the
default suite per test; the resim test runs the live node (its bag is what resim replays)."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from drillstring_sim.config import ConfigError, load_config
from drillstring_sim.model import Simulator, StepInputs, StepOutputs
from drillstring_sim.model import inputs as ip
from drillstring_sim.model.bitrock import slip_torque

pytestmark = pytest.mark.timeout(300)

COARSE = ["numerics.element_length_m=50"]
QUIET = [
    "sea.current.enabled=false",
    "sea.waves.enabled=false",
    "platform.drift.mean_m=0",
    "platform.drift.amplitude_m=0",
    "platform.heave.amplitude_m=0",
]


def _finite(out: StepOutputs) -> None:
    for f in dataclasses.fields(out):
        val = getattr(out, f.name)
        if isinstance(val, np.ndarray):
            assert np.all(np.isfinite(val)), f.name
        elif isinstance(val, float):
            assert math.isfinite(val), f.name


def _physical(sim: Simulator, out: StepOutputs) -> None:
    """Bounds no admissible input may break: the rock pushes only, the wall holds the string
    (Hertz penetration of centimetres at most, on 50 m elements that slam into it), the bit does
    not spin wildly. The WOB bound allows for a string lifted tens of metres off bottom by
    +5e5 N of active force and dropped again (a real compensator would hit its end stops)."""
    _finite(out)
    assert 0.0 <= out.wob_n < 2e7
    assert abs(out.top_tension_n) < 2e7  # end-stop impacts of a slammed string: finite
    assert abs(out.bit_speed_rad_s) < 200.0
    clearance = max(0.5 * (sim.cfg.well.hole_diameter_m - s.od_m) for s in sim.cfg.string.segments)
    assert out.hole_lateral_max_m < clearance + 0.05


def _random_sequence(rng: np.random.Generator, limits: ip.InputLimits, n: int, rate_hz: float):
    """Per period, a dict of StepInputs fields: every input follows its own random mix of holds,
    steps to any admissible value, ramps and bursts (new values every period), updated at
    ``rate_hz`` (a slow publisher holds its value in between)."""
    every = max(1, round(100.0 / rate_hz))
    state = {}
    plan = {}
    seq = []
    for k in range(n):
        for name in ip.INPUT_FIELDS:
            lim = limits.range_abs[name]
            if name not in plan or k >= plan[name][0]:
                kind = rng.choice(["hold", "step", "ramp", "burst"])
                length = int(rng.integers(20, 300))
                target = float(rng.uniform(-lim, lim))
                if name == "rotary_speed_rad_s":
                    target = float(rng.uniform(0.0, lim))
                plan[name] = (k + length, kind, target, state.get(name, 0.0), k, length)
            _end, kind, target, origin, k0, length = plan[name]
            if k % every:
                continue
            if kind == "step":
                state[name] = target
            elif kind == "ramp":
                state[name] = origin + (target - origin) * (k - k0 + 1) / length
            elif kind == "burst":
                state[name] = (
                    float(rng.uniform(-lim, lim))
                    if name != "rotary_speed_rad_s"
                    else (float(rng.uniform(0.0, lim)))
                )
            else:
                state.setdefault(name, 0.0)
        seq.append(dict(state))
    return seq


@pytest.mark.parametrize(
    ("seed", "compensator", "rate_hz", "periods"),
    [
        (2, True, 10.0, 1000),
        (3, False, 100.0, 1000),
        pytest.param(1, True, 100.0, 1500, marks=pytest.mark.slow),
        pytest.param(2, True, 10.0, 1500, marks=pytest.mark.slow),
        pytest.param(4, False, 7.0, 1500, marks=pytest.mark.slow),
        # seed 5 drifts the vessel 23 m at up to 3 m/s while the active force lifts and drops
        # the bit: the string leaves the top at ~0.3 rad, where the energy truncated after its
        # cubic terms buckled the top element (docs/model.md "Large slopes at the top"). It
        # needs many subdivided steps: ~90 s on a quiet machine, more under load
        pytest.param(5, True, 3.0, 3000, marks=[pytest.mark.slow, pytest.mark.timeout(1200)]),
        pytest.param(6, False, 100.0, 3000, marks=pytest.mark.slow),
    ],
)
def test_random_admissible_sequences_never_fail(
    seed: int, compensator: bool, rate_hz: float, periods: int
) -> None:
    """Seeded random steps, ramps and bursts over the whole documented range of every input
    (the config's ``inputs`` ranges, the same as the ROS boundary's), published at 100 Hz or
    slower: no exception, finite state, outputs within physical bounds. Without a compensator
    the heave is bounded to +/-1.5 m: beyond k_s h ~ F_T0 the rig would push the string down,
    which a hook cannot do (warned as outside the model's validity)."""
    over = [*COARSE, f"compensator.enabled={str(compensator).lower()}"]
    if not compensator:
        over.append("inputs.heave_limit_m=1.5")
    sim = Simulator(load_config(None, over))
    rng = np.random.default_rng(seed)
    seq = _random_sequence(rng, sim.input_limits, periods, rate_hz)
    limited = 0
    for fields in seq:
        out = sim.advance(StepInputs(**fields))
        _physical(sim, out)
        limited += out.inputs_limited
    assert limited > 0  # the sequences do hit the slew limits
    assert out.inputs_limited_total == limited


def test_issue_cases_survive() -> None:
    """The fatal cases of issue 9 on the default string: a (500, 500) m drift message, a
    -5e5 N force command (the new range limit; -5e6 is outside the ROS range now) and the
    slow 10 Hz heave without a compensator that reverse-slipped the bit."""
    sim = Simulator(load_config(None, COARSE))
    for _ in range(300):
        out = sim.advance(StepInputs(drift_x_m=500.0, drift_y_m=500.0))
        _finite(out)
    assert any("drift_x_m = 500" in w for w in out.warnings)
    # slew-limited from rest at 0.5 m/s^2, the rate raised by a P each period: after n
    # periods a P^2 n (n + 1) / 2 (~ a t^2 / 2), from the 5 m start offset
    n, a, p = 300, 0.5, 0.01
    assert out.drift_x_m == pytest.approx(5.0 + a * p * p * n * (n + 1) / 2, rel=1e-9)

    sim = Simulator(load_config(None, COARSE))
    for _ in range(500):
        out = sim.advance(StepInputs(compensator_force_n=-5e5))
        _physical(sim, out)
    assert out.compensator_force_cmd_n == -5e5

    sim = Simulator(load_config(None, [*COARSE, "compensator.enabled=false"]))
    held = 0.0
    for k in range(800):
        if k % 10 == 0:
            held = 0.5 * math.sin(2 * math.pi * sim.t_s / 11.2)
        out = sim.advance(StepInputs(heave_m=held))
        _physical(sim, out)


def test_heave_beyond_vessel_limits_is_a_config_error() -> None:
    """platform.heave.amplitude_m = 20 (diverged at 6.64 s before) is refused at load, naming the
    key, the value and the limit it breaks."""
    with pytest.raises(ConfigError) as exc:
        load_config(None, ["platform.heave.amplitude_m=20"])
    text = str(exc.value)
    assert "platform.heave.amplitude_m" in text and "20.0" in text
    assert "inputs.heave_speed_limit_m_s" in text


def test_implausible_force_is_warned_once() -> None:
    """+5e5 N lifts the bit off bottom and then strokes against the gas spring alone: the
    steady stroke estimate exceeds a real compensator's, warned once, not refused."""
    sim = Simulator(load_config(None, [*COARSE, *QUIET]))
    outs = [sim.advance(StepInputs(compensator_force_n=5e5)) for _ in range(3)]
    warned = [w for w in outs[-1].warnings if "compensator force command" in w]
    assert len(warned) == 1 and "inputs.plausible_stroke_m" in warned[0]
    expected = ip.steady_stroke_m(5e5, sim.system.k_gas_n_m, sim.string_stiffness_n_m, 80e3)
    assert f"{expected:.3g}" in warned[0]
    # ORACLES.md: string + rock in series 280 417 N/m (50 m elements: same, the axial part
    # of the string is linear in the mesh)
    assert sim.string_stiffness_n_m == pytest.approx(280417.0, rel=2e-3)


# ---------------------------------------------------------------------------------------------
# Input reconstruction


def test_slow_stream_is_interpolated_with_one_interval_delay() -> None:
    """A 10 Hz heave stream (0.5 m (1 - cos), 11.2 s: starting at rest) is reconstructed as the
    straight lines between its samples, one update interval late; within the slew limits
    nothing is counted."""
    sim = Simulator(load_config(None, [*COARSE, *QUIET]))
    samples = {}
    applied = []
    for k in range(300):
        t0 = sim.t_s
        if k % 10 == 0:
            samples[round(t0, 6)] = 0.5 * (1.0 - math.cos(2 * math.pi * t0 / 11.2))
        held = samples[max(samples)]
        out = sim.advance(StepInputs(heave_m=held))
        assert out.inputs_limited == 0
        applied.append((out.t_s, out.heave_m))
    ts = np.array(sorted(samples))
    ys = np.array([samples[t] for t in ts])
    for t, h in applied[20:]:
        # the sample taken at t_k is reached at t_k + 0.1 s
        assert h == pytest.approx(float(np.interp(t - 0.1, ts, ys)), abs=1e-9)


@pytest.mark.parametrize("compensator", [True, False])
def test_heave_step_is_slew_limited(compensator: bool) -> None:
    """A 0.5 m heave step (7.8 MN top tension without compensator, and a WOB drop to 12 kN for
    a 1 m step with it, before): the applied heave moves within the vessel's speed and
    acceleration limits, without overshoot, and the top tension stays near the hook load."""
    over = [*COARSE, *QUIET, f"compensator.enabled={str(compensator).lower()}"]
    sim = Simulator(load_config(None, over))
    lim = sim.cfg.inputs
    step = 1.0 if compensator else 0.5
    hs, tens, wobs = [], [], []
    for _ in range(400):
        out = sim.advance(StepInputs(heave_m=step))
        hs.append(out.heave_m)
        tens.append(out.top_tension_n)
        wobs.append(out.wob_n)
    h = np.array([0.0, *hs])
    rate = np.diff(h) / 0.01
    assert np.max(np.abs(rate)) <= lim.heave_speed_limit_m_s * (1 + 1e-9)
    assert np.max(np.abs(np.diff(rate))) <= lim.heave_acceleration_limit_m_s2 * 0.01 * (1 + 1e-6)
    assert np.max(h) <= step + 1e-4 and h[-1] == step  # overshoot < a P^2, then landed
    f_t0 = sim.info.hook_load_static_n
    if compensator:
        assert min(wobs) > 40e3  # was 12 kN with the one-period ramp
    else:
        # the platform rise lifts the string: the tension rise is at most the rigid-body
        # stretch k_s h plus a dynamic overshoot, far from the 7.8 MN of the one-period ramp
        assert max(tens) < f_t0 + 2.5 * sim.string_stiffness_n_m * step


RESIM_PERIODS = 200


def test_resim_of_recorded_inputs_is_exact(
    start_node: Any, rclpy_context: Any, ros_env: dict[str, str], tmp_path: Path
) -> None:
    """The seeded random inputs of the documented ranges (holds, steps, ramps and bursts at
    10 Hz on all four inputs) fed to the live node in a synchronous lockstep; its bag,
    re-simulated by ``drillstring-sim resim --exact``, is the recording bit for bit (every
    output topic, stamps included): the node records all that a fresh model needs."""
    import rclpy
    from geometry_msgs.msg import Vector3
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from drillstring_sim.bag import read_bag

    limits = ip.InputLimits.from_config(load_config(None, COARSE))
    seq = _random_sequence(np.random.default_rng(7), limits, RESIM_PERIODS + 1, 10.0)
    node = start_node(
        "-p",
        "overrides:=['numerics.element_length_m=50']",
        "-p",
        "clock_mode:=lockstep",
        "-p",
        "lockstep_wait_for:=['rotary_speed_cmd']",
        "-p",
        "lockstep_timeout_s:=20.0",
        "-p",
        f"duration_s:={RESIM_PERIODS * 0.01}",
        "-p",
        f"bag_dir:={tmp_path / 'bags'}",
    )
    client = rclpy.create_node("resim_inputs", context=rclpy_context)
    pubs = {
        "heave_m": client.create_publisher(Float64, "platform/heave", 10),
        "drift": client.create_publisher(Vector3, "platform/drift", 10),
        "compensator_force_n": client.create_publisher(Float64, "compensator/force_cmd", 10),
        "rotary_speed_rad_s": client.create_publisher(Float64, "rotary_speed_cmd", 10),
    }
    sent = [0]

    def publish(k: int) -> None:
        f = seq[min(k, len(seq) - 1)]
        pubs["heave_m"].publish(Float64(data=f.get("heave_m", 0.0)))
        pubs["drift"].publish(Vector3(x=f.get("drift_x_m", 0.0), y=f.get("drift_y_m", 0.0)))
        pubs["compensator_force_n"].publish(Float64(data=f.get("compensator_force_n", 0.0)))
        pubs["rotary_speed_rad_s"].publish(Float64(data=f.get("rotary_speed_rad_s", 0.0)))
        sent[0] += 1

    def on_sample(msg: JointState) -> None:
        publish(sent[0])

    client.create_subscription(JointState, "joint_states", on_sample, 10)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(client)
    try:
        deadline = time.monotonic() + 120.0
        while (
            pubs["rotary_speed_rad_s"].get_subscription_count() < 1
            and node.proc.poll() is None
            and time.monotonic() < deadline
        ):
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.3)  # the node's readers of the other inputs match too
        publish(0)  # the first inputs: the loop starts
        while node.proc.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert node.proc.poll() == 0, node.output()[-3000:]
    finally:
        executor.shutdown()
        client.destroy_node()
    assert "lockstep: no new message" not in node.output()
    bag = next(p for p in (tmp_path / "bags").iterdir() if p.is_dir())
    rows = np.asarray([m.data for m in read_bag(bag)["/sim/step_inputs"].messages])
    # the inputs it drove, every period (the last column, the block velocity, stays NaN: no
    # drawworks here)
    assert len(rows) == RESIM_PERIODS and not np.isnan(rows[:, 1:6]).any()
    assert np.isnan(rows[:, 6]).all()
    assert np.ptp(rows[:, 4]) > 1.0 and np.ptp(rows[:, 1]) > 0.1  # and they moved
    proc = subprocess.run(
        [sys.executable, "-m", "drillstring_sim.cli", "resim", str(bag), "--exact"],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]


# ---------------------------------------------------------------------------------------------
# Stick-slip treatment


def test_slip_torque_is_one_sided_and_c1() -> None:
    """eq 45 slip branch in the slip direction: A29 for a positive slip speed, its tangent line
    beyond zero (no cusp), and the returned slope is the derivative everywhere."""
    args = (80e3, 0.1555, 0.8, 0.5, 0.9)
    for direction in (1.0, -1.0):
        for v in (-2.0, -0.3, -1e-9, 0.0, 1e-9, 0.4, 5.0):
            _t, dt = slip_torque(v * direction, direction, *args)
            h = 1e-6
            tp = slip_torque(v * direction + h, direction, *args)[0]
            tm = slip_torque(v * direction - h, direction, *args)[0]
            assert (tp - tm) / (2 * h) == pytest.approx(dt, rel=1e-5)
            assert dt < 0.0
    t0 = slip_torque(0.0, 1.0, *args)[0]
    assert t0 == pytest.approx(0.8 * 0.1555 * 80e3)  # T_0 at zero slip speed
    # the continuation raises the torque as the iterate crosses zero: it pushes back
    assert slip_torque(-0.1, 1.0, *args)[0] > t0


@pytest.mark.parametrize("compiled", [True, False])
def test_stick_flag_matches_the_state_when_switching_is_exhausted(compiled: bool) -> None:
    """A bit forced to chatter (no friction: it breaks away at any torque; stick velocity 1
    rad/s: it sticks at any speed) exhausts the four stick/slip attempts of every step: the
    flag must be the one the accepted state was solved with (a stuck bit has speed exactly
    zero), in the compiled stepping loop and in the Python path."""
    cfg = load_config(
        None,
        [
            *COARSE,
            *QUIET,
            "bit_rock.stick_velocity_rad_s=1",
            "bit_rock.static_friction=0",
            "bit_rock.coulomb_friction=0",
        ],
    )
    sim = Simulator(cfg)
    sim.compiled_steps = compiled
    for _ in range(5):
        out = sim.advance()
        assert (not out.stick) or out.bit_speed_rad_s == 0.0
    assert sim.newton_counts[0] == 4 * sim._st.step  # four attempts in every step


def test_subdivision_rescues_a_step_and_restores_the_state(monkeypatch) -> None:
    """A step whose Newton solve fails at full length is re-solved in substeps from the exact
    start state: the result equals a run whose steps all succeed, to the Newton tolerance."""
    cfg = load_config(None, [*COARSE, *QUIET])
    ref = Simulator(cfg)
    sim = Simulator(cfg)
    sim.compiled_steps = False  # every step through _solve_step, where the failure is made
    calls = {"n": 0}
    original = Simulator._solve_step

    def failing(self, t1, kin, *rest, **kw):
        calls["n"] += 1
        if abs(self.dt_s - 0.001) < 1e-15 and 0.2005 < t1 < 0.2015:
            return -1  # the full step to t = 0.201 s "fails"
        return original(self, t1, kin, *rest, **kw)

    monkeypatch.setattr(Simulator, "_solve_step", failing)
    outs = [sim.advance() for _ in range(40)]
    monkeypatch.undo()
    refs = [ref.advance() for _ in range(40)]
    assert sum(o.step_subdivisions for o in outs) == 1
    assert outs[-1].t_s == pytest.approx(refs[-1].t_s, abs=1e-12)
    assert outs[-1].wob_n == pytest.approx(refs[-1].wob_n, rel=1e-4)
    assert outs[-1].bit_twist_rad == pytest.approx(refs[-1].bit_twist_rad, rel=1e-3, abs=1e-6)


# ---------------------------------------------------------------------------------------------
# Start-up


def test_steady_rotation_starts_at_the_static_wob() -> None:
    """numerics.initial_state = steady_rotation: the WOB reference is the twisted state's, so
    the WOB at the first output is W_b0 within 0.5 kN (it started at 75.5 kN and rang at the
    axial mode, 76-83 kN, before) and stays within 1 kN without heave."""
    sim = Simulator(load_config(None, [*COARSE, *QUIET, "numerics.initial_state=steady_rotation"]))
    wob = np.array([sim.advance().wob_n for _ in range(200)])
    assert abs(wob[0] - 80e3) < 500.0
    assert np.max(np.abs(wob - 80e3)) < 1000.0


def test_steady_rotation_at_zero_speed_is_not_pre_twisted() -> None:
    sim = Simulator(
        load_config(
            None,
            [
                *COARSE,
                *QUIET,
                "numerics.initial_state=steady_rotation",
                "top_drive.rotary_speed_rad_s=0",
            ],
        )
    )
    out = sim.advance()
    assert out.stick
    assert abs(out.bit_twist_rad) < 1e-9
    assert abs(out.wob_n - 80e3) < 1.0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_state_scan_finds_a_non_finite_entry_anywhere(bad: float) -> None:
    # outputs._scan_state checks finiteness as a sum (d * 0 is 0 unless d is inf or nan):
    # one bad entry at the start, the middle or the end of the state is found, compiled or not
    from drillstring_sim.model.outputs import _scan_state

    hole_u = np.array([0, 6], dtype=np.int64)
    d = np.zeros(1001)
    d[6], d[8] = 3.0, 4.0
    d[13], d[15] = 0.5, 1.0  # node 2's slopes (u', v'): the largest squared slope
    assert _scan_state(d, hole_u) == (True, 5.0, 1, 1.25)
    for i in (0, 500, 1000):
        e = d.copy()
        e[i] = bad
        assert _scan_state(e, hole_u) == (False, 0.0, -1, 0.0)
