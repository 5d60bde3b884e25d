"""What a rig measures (drillstring_sim/measurements.py): the surface signals, the MRU and its
sensor model, and the ROS path that must hand the controllers the same numbers bit for bit."""

from __future__ import annotations

import math
import struct
from types import SimpleNamespace

import numpy as np
import pytest

from drillstring_sim import config as config_mod
from drillstring_sim.measurements import (
    JOINT_FIELDS,
    MEASUREMENT_KEYS,
    MOTION_FIELDS,
    MRU_KEYS,
    SURFACE_KEYS,
    Mru,
    MruSpec,
    RigMeasurements,
    standard_normal,
    surface,
)

PERIOD = 0.01


def _out(t: float, heave: float, dx: float = 0.0, dy: float = 0.0, **kw: float):
    """A stand-in for StepOutputs with the attributes the measurements read."""
    values = dict(
        t_s=t,
        heave_m=heave,
        drift_x_m=dx,
        drift_y_m=dy,
        rotary_speed_rad_s=5.0 + 0.1 * t,
        top_torque_nm=9000.0 + t,
        stroke_m=0.3 - 0.01 * t,
        top_tension_n=1.2e6 - 3.0 * t,
        bit_angle_rad=2.0 * t,
        bit_twist_rad=-0.5,
        bit_speed_rad_s=4.0,
        bit_torque_nm=8000.0,
        monitor_twist_rad=-0.2,
        monitor_speed_rad_s=4.5,
        block_position_m=20.0 - 0.004 * t,
        block_velocity_m_s=-0.004,
    )
    values.update(kw)
    return SimpleNamespace(**values)


def _heave(t: float) -> float:
    return 1.5 * math.sin(2 * math.pi * t / 11.2)


def _run(mru: Mru, n: int, t0: float = 0.0) -> np.ndarray:
    times = [t0 + k * PERIOD for k in range(1, n)]
    return np.array([mru.sample(_out(t, _heave(t), 10.0 * t)) for t in times])


def test_keys_and_surface_signals() -> None:
    assert MEASUREMENT_KEYS == SURFACE_KEYS + MRU_KEYS
    assert set(JOINT_FIELDS) == set(SURFACE_KEYS) and set(MOTION_FIELDS) == set(MRU_KEYS)
    out = _out(2.0, 0.1)
    assert surface(out) == {
        "top_drive_speed_rad_s": out.rotary_speed_rad_s,
        "surface_torque_nm": out.top_torque_nm,
        "stroke_m": out.stroke_m,
        "hook_load_n": out.top_tension_n,
        "block_position_m": out.block_position_m,
        "block_velocity_m_s": out.block_velocity_m_s,
    }
    m = RigMeasurements(PERIOD).measure(out)
    assert list(m) == list(MEASUREMENT_KEYS)


def test_the_ideal_mru_reports_the_applied_motion() -> None:
    rows = _run(Mru(PERIOD), 200)
    t = np.arange(1, 200) * PERIOD
    heave = np.array([_heave(x) for x in t])
    assert np.array_equal(rows[:, 2], heave)  # exactly the applied heave
    assert np.array_equal(rows[:, 0], 10.0 * t)
    assert rows[0, 5] == 0.0  # no previous sample: zero rate
    assert np.array_equal(rows[1:, 5], (heave[1:] - heave[:-1]) / (t[1:] - t[:-1]))


def test_delay_bias_and_noise() -> None:
    n = 1200
    t = np.arange(1, n) * PERIOD
    heave = np.array([_heave(x) for x in t])
    # a delay of three periods: the heave of three periods earlier; the first held
    rows = _run(Mru(PERIOD, MruSpec(delay_s=0.03)), n)
    assert np.allclose(rows[3:, 2], heave[:-3], rtol=0, atol=1e-12)
    assert np.all(rows[:3, 2] == heave[0])
    # a fractional delay interpolates linearly between the periods
    rows = _run(Mru(PERIOD, MruSpec(delay_s=0.025)), n)
    assert np.allclose(rows[3:, 2], 0.5 * (heave[:-3] + heave[1:-2]), rtol=0, atol=1e-12)
    # bias drift: rate * t / 3600, in the heave and its rate
    rows = _run(Mru(PERIOD, MruSpec(bias_m_per_h=3.6)), n)
    assert np.allclose(rows[:, 2] - heave, 1e-3 * t, rtol=0, atol=1e-12)
    ideal_rate = _run(Mru(PERIOD), n)[:, 5]
    assert np.allclose(rows[1:, 5] - ideal_rate[1:], 1e-3, rtol=0, atol=1e-9)
    # noise: white, of the given deviation, on the heave only (not its rate), seeded
    noisy = _run(Mru(PERIOD, MruSpec(noise_m=0.01, seed=3)), n)
    err = noisy[:, 2] - heave
    assert 0.009 < np.std(err) < 0.011 and abs(np.mean(err)) < 0.001
    assert abs(np.corrcoef(err[1:], err[:-1])[0, 1]) < 0.1
    assert np.array_equal(noisy[:, 5], ideal_rate)
    again = _run(Mru(PERIOD, MruSpec(noise_m=0.01, seed=3)), n)
    other = _run(Mru(PERIOD, MruSpec(noise_m=0.01, seed=4)), n)
    assert np.array_equal(noisy, again) and not np.array_equal(noisy, other)


def test_the_noise_depends_on_the_seed_and_the_period_only() -> None:
    draws = np.array([standard_normal(11, k) for k in range(20000)])
    assert abs(draws.mean()) < 0.03 and 0.97 < draws.std() < 1.03
    assert abs(np.mean(draws**4) - 3.0) < 0.2  # Gaussian kurtosis
    # pinned draws: a change of the generator changes every noisy run and its bags (resim of
    # an older bag would differ); if it must change, say so in docs/controllers.md
    assert [standard_normal(0, k) for k in range(3)] == [
        -0.8868456834934261,
        -0.31801826775296105,
        0.603436789470489,
    ]
    assert standard_normal(12345, 10**9) == -1.1191050641335984


def test_a_reset_or_restore_repeats_the_samples() -> None:
    """After a reset (time back to the start) the MRU repeats its first samples bit for bit;
    restored to a saved state (as sim_node does with the model's snapshot) it repeats the
    samples after the snapshot, the delay line and the rate included."""
    spec = MruSpec(noise_m=0.01, delay_s=0.05, bias_m_per_h=1.0, seed=9)
    mru = Mru(PERIOD, spec)
    first = _run(mru, 100)
    again = _run(mru, 100)  # time runs back to 0.01: a reset
    assert np.array_equal(first, again)
    mru.restore_state(None)
    assert np.array_equal(_run(mru, 100), first)
    mru = Mru(PERIOD, spec)
    _run(mru, 51)  # up to t = 0.50
    saved = mru.save_state()
    after = _run(mru, 60, t0=0.50)  # 0.51 .. 1.09: the line has moved past 0.50
    mru.restore_state(saved)
    assert np.array_equal(_run(mru, 60, t0=0.50), after)


def test_spec_validation_and_config() -> None:
    for bad in (
        dict(noise_m=-1.0),
        dict(delay_s=math.nan),
        dict(bias_m_per_h=math.inf),
        dict(seed=-1),
        dict(seed=1.5),
    ):
        with pytest.raises(ValueError, match="MRU"):
            MruSpec(**bad)
    cfg = config_mod.load_config(
        None, ["sensors.mru_noise_m=0.01", "sensors.mru_delay_s=0.05", "sensors.mru_seed=7"]
    )
    spec = MruSpec.from_config(cfg)
    assert spec == MruSpec(0.01, 0.05, 0.0, 7) and not spec.ideal
    assert MruSpec.from_mapping(config_mod.to_dict(cfg)) == spec
    assert MruSpec.from_mapping({}).ideal  # a bag of an earlier version: the ideal MRU
    assert MruSpec.from_config(config_mod.load_config(None)).ideal
    with pytest.raises(config_mod.ConfigError, match="mru_delay_s"):
        config_mod.load_config(None, ["sensors.mru_delay_s=-1"])


def test_the_ros_messages_carry_the_measurements_bit_for_bit() -> None:
    """joint_states and platform/motion as sim_node builds them, serialised and read back the
    way the controller nodes read them (JOINT_FIELDS, MOTION_FIELDS): the measurement dict."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from drillstring_sim import topics as tp
    from drillstring_sim.node.motion import MotionReference

    spec = MruSpec(noise_m=0.01, delay_s=0.05, bias_m_per_h=2.0, seed=5)
    rig = RigMeasurements(PERIOD, spec)
    ref = MotionReference(PERIOD, spec)
    for k in range(1, 30):
        t = k * PERIOD
        out = _out(t, _heave(t), 0.3 * t, -0.2 * t, top_torque_nm=9000.0 + math.pi * t)
        expected = rig.measure(out)
        js = deserialize_message(
            serialize_message(tp.joint_state_message(out, stamp_ns=k * 10_000_000)), JointState
        )
        got = {}
        for key, (joint, field) in JOINT_FIELDS.items():
            got[key] = getattr(js, field)[list(js.name).index(joint)]
        odo = deserialize_message(ref.encode(out, k * 10_000_000), Odometry)
        for key, path in MOTION_FIELDS.items():
            value = odo
            for name in path:
                value = getattr(value, name)
            got[key] = value
        assert {k2: struct.pack("<d", v) for k2, v in got.items()} == {
            k2: struct.pack("<d", v) for k2, v in expected.items()
        }
    # the downhole values of joint_states are the model's (not measurements)
    assert js.velocity[1] == out.bit_speed_rad_s and math.isnan(js.velocity[2])
