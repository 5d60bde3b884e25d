"""Tests of the live node: parameters, pacing, inputs, outputs, diagnostics, recording.

The node runs as a subprocess (``python -m drillstring_sim.node.launch``, the production entry
point) on this session's private DDS domain (tests/conftest.py), with a coarse mesh so that it
builds quickly; a probe node in the test process publishes inputs and collects outputs against
bounded deadlines.
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from drillstring_sim.node.pacing import LatencyTracker, Pacer
from drillstring_sim.node.params import NodeParams, ParamError, validate_params

# Coarse mesh and a short static solve keep the node's start-up to a few seconds.
COARSE = "overrides:=['numerics.element_length_m=50']"
START_TIMEOUT_S = 90.0  # a cold numba cache costs tens of seconds


# -- pure parts (no ROS traffic) ---------------------------------------------------------------


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class AdvancingEvent(threading.Event):
    """An Event whose wait() advances a fake clock instead of sleeping."""

    def __init__(self, clock: FakeClock) -> None:
        super().__init__()
        self.clock = clock

    def wait(self, timeout: float | None = None) -> bool:
        if timeout:
            self.clock.t += timeout
        return self.is_set()


def test_pacer_absolute_deadlines_do_not_drift() -> None:
    clock = FakeClock()
    pacer = Pacer(0.01, 0.01, real_time=True, clock=clock, stop_event=AdvancingEvent(clock))
    pacer.start()
    t0 = clock.t
    for k in range(1, 1001):
        began = pacer.wait_next()
        assert began == pytest.approx(t0 + 0.01 * k, abs=1e-9)
        clock.t += 0.003 + 0.0001 * (k % 7)  # work of varying length, always < period
        pacer.step_done(began)
    stats = pacer.take_stats()
    assert stats.steps == 1000
    assert stats.overruns == 0
    assert stats.lag_max_s == pytest.approx(0.0, abs=1e-9)
    assert stats.load == pytest.approx(
        np.mean([0.3 + 0.01 * (k % 7) for k in range(1, 1001)]), rel=1e-6
    )


def test_pacer_reports_overruns_and_lag_then_catches_up() -> None:
    clock = FakeClock()
    pacer = Pacer(0.01, 0.01, real_time=True, clock=clock, stop_event=AdvancingEvent(clock))
    pacer.start()
    for _ in range(5):  # five slow steps of 30 ms: behind by 2 periods more each time
        began = pacer.wait_next()
        clock.t += 0.03
        pacer.step_done(began)
    assert pacer.behind_periods() == pytest.approx(8.0, abs=1e-6)
    stats = pacer.take_stats()
    assert stats.overruns == 5 and stats.overruns_total == 5
    assert stats.lag_s == pytest.approx(0.08, abs=1e-9)
    assert stats.real_time_factor == pytest.approx(0.05 / 0.16, rel=1e-6)  # 1 wait + 5 steps
    # fast steps: the loop runs back to back (no sleep) until it is on schedule again
    for _ in range(20):
        began = pacer.wait_next()
        clock.t += 0.001
        pacer.step_done(began)
    assert pacer.lag_s == pytest.approx(0.0, abs=1e-9)


def test_latency_tracker_statistics() -> None:
    tracker = LatencyTracker()
    assert tracker.take() == (0, 0.0, 0.0, 0.0)
    for x in range(1, 101):
        tracker.add(x * 1e-3)
    n, median, p99, worst = tracker.take()
    assert n == 100
    assert median == pytest.approx(0.0505)
    assert p99 == pytest.approx(0.099)
    assert worst == pytest.approx(0.1)


def test_params_validation_messages() -> None:
    assert validate_params({}) == NodeParams()
    p = validate_params({"publish_rate_hz": 50, "profile_rate_hz": 5})  # YAML ints accepted
    assert p.publish_rate_hz == 50.0 and p.profile_every == 10
    assert p.model_overrides()[-1] == "numerics.output_period_s=0.02"
    with pytest.raises(ParamError, match=r"'publish_rate_hz'.*-1.*\[0.1, 1000\]"):
        validate_params({"publish_rate_hz": -1.0})
    with pytest.raises(ParamError, match=r"'real_time'.*true or false"):
        validate_params({"real_time": "yes"})
    with pytest.raises(ParamError, match=r"'profile_rate_hz'.*at most publish_rate_hz"):
        validate_params({"publish_rate_hz": 10.0, "profile_rate_hz": 20.0})
    with pytest.raises(ParamError, match="output period is set by publish_rate_hz"):
        validate_params({"overrides": ["numerics.output_period_s=0.1"]})
    with pytest.raises(ParamError, match=r"'clock_mode'.*'slow'.*real_time, lockstep, fast"):
        validate_params({"clock_mode": "slow"})
    with pytest.raises(ParamError, match=r"'lockstep_periods'.*0.*integer in \[1, 1e\+06\]"):
        validate_params({"lockstep_periods": 0})
    with pytest.raises(ParamError, match=r"'lockstep_wait_for'.*'wob'.*not an input topic"):
        validate_params({"lockstep_wait_for": ["wob"]})
    p = validate_params({"lockstep_wait_for": ["/rig1/rotary_speed_cmd", "platform/heave"]})
    assert p.lockstep_wait_for == ("rotary_speed_cmd", "platform/heave")
    assert validate_params({"status_period_s": 0}).status_period_s == 0.0
    assert validate_params({"thread_priority": 50}).thread_priority == 50
    with pytest.raises(ParamError, match=r"'thread_priority'.*100.*integer in \[0, 99\]"):
        validate_params({"thread_priority": 100})


def test_thread_priority_is_the_calling_threads_or_a_one_line_refusal() -> None:
    from drillstring_sim.node.pacing import set_thread_priority

    before = os.sched_getscheduler(0)
    assert set_thread_priority(0) is None  # nothing asked
    assert os.sched_getscheduler(0) == before
    seen: dict[str, object] = {}

    def _in_thread() -> None:
        seen["refused"] = set_thread_priority(1)
        seen["policy"] = os.sched_getscheduler(0)

    t = threading.Thread(target=_in_thread)
    t.start()
    t.join(5.0)
    if seen["refused"] is None:
        assert seen["policy"] == os.SCHED_FIFO
    else:  # no CAP_SYS_NICE / rtprio limit here: one line naming the priority and the need
        text = str(seen["refused"])
        assert "thread_priority 1" in text and "CAP_SYS_NICE" in text and "\n" not in text
        assert seen["policy"] == before
    assert os.sched_getscheduler(0) == before  # the test's own thread untouched


def test_deprecated_real_time_alias() -> None:
    assert validate_params({"real_time": False}).clock_mode == "fast"
    assert validate_params({"real_time": True}).clock_mode == "real_time"
    assert validate_params({"real_time": False, "clock_mode": "fast"}).clock_mode == "fast"
    with pytest.raises(ParamError, match="deprecated alias"):
        validate_params({"real_time": True, "clock_mode": "lockstep"})
    # not given: clock_mode's default stands
    assert validate_params({"real_time": True}, given=set()).clock_mode == "real_time"


def test_live_update_validated_and_read_only_refused() -> None:
    from drillstring_sim.node.params import PARAM_SPECS, descriptor_for, validate_update

    p = validate_params({"publish_rate_hz": 50})
    q = validate_update(p, {"time_scale": 2, "clock_mode": "lockstep"})
    assert (q.time_scale, q.clock_mode, q.publish_rate_hz) == (2.0, "lockstep", 50.0)
    with pytest.raises(ParamError, match=r"'time_scale'.*1000.*\[0.01, 100\]"):
        validate_update(p, {"time_scale": 1000.0})
    for name in ("publish_rate_hz", "bag_dir", "config_file", "record", "overrides"):
        with pytest.raises(ParamError, match=f"'{name}' is read-only"):
            validate_update(p, {name: None})
    live = {s.name for s in PARAM_SPECS if s.live}
    assert {"clock_mode", "time_scale", "stale_timeout_s", "lockstep_periods"} <= live
    assert {"publish_rate_hz", "bag_dir", "config_file", "record"}.isdisjoint(live)
    assert all(descriptor_for(s).read_only == (not s.live) for s in PARAM_SPECS)


def test_addressed_parameter_names(tmp_path: Path) -> None:
    from drillstring_sim.node.startup import addressed_parameter_names

    f = tmp_path / "p.yaml"
    f.write_text(
        "/**:\n  ros__parameters:\n    shared_rate: 5\n"
        "sim_node:\n  ros__parameters:\n    record: false\n    typo_param: 1\n"
        "/rig1/sim_node:\n  ros__parameters:\n    nested: {a: 1}\n"
        "controller:\n  ros__parameters:\n    gain: 2\n"
    )
    argv = ["sim_node", "--ros-args", "--params-file", str(f), "-p", "x_param:=3"]
    names = addressed_parameter_names(argv, "sim_node", "/rig1/sim_node")
    assert names == {"record", "typo_param", "nested.a", "x_param"}


def test_input_store_takes_newest_arrival_once() -> None:
    from drillstring_sim.node.input_store import InputStore

    store = InputStore(["platform/heave", "rotary_speed_cmd"], stale_timeout_s=1.0)
    assert store.take() == ({}, None)
    store.accept("platform/heave", {"heave_m": 1.0}, arrival=10.0)
    store.accept("rotary_speed_cmd", {"rotary_speed_rad_s": 3.0}, arrival=10.5)
    fields, newest = store.take()
    assert fields == {"heave_m": 1.0, "rotary_speed_rad_s": 3.0} and newest == 10.5
    assert store.take() == (fields, None)  # held, nothing new
    assert store.reject("platform/heave", "heave is nan") == 1
    summary = {r.topic: r for r in store.summary(now=11.2).reports}
    assert summary["platform/heave"].stale and not summary["rotary_speed_cmd"].stale
    assert summary["platform/heave"].rejected_in_window == 1
    assert store.summary(now=11.2).reports[0].rejected_in_window == 0


def test_step_inputs_row_round_trip() -> None:
    from drillstring_sim.node.session import fields_from_row, step_inputs_row

    row = step_inputs_row(1.25, {"heave_m": 0.5, "rotary_speed_rad_s": 4.0})
    assert row[0] == 1.25 and math.isnan(row[2])
    assert fields_from_row(row) == {"heave_m": 0.5, "rotary_speed_rad_s": 4.0}
    # the drawworks command (issue 19) is the last field; a row recorded before it has 6
    row = step_inputs_row(2.0, {"block_velocity_m_s": -0.01})
    assert len(row) == 7 and fields_from_row(row) == {"block_velocity_m_s": -0.01}
    assert fields_from_row([2.0, 0.5, math.nan, math.nan, 4.0, math.nan]) == {
        "heave_m": 0.5,
        "rotary_speed_rad_s": 4.0,
    }
    with pytest.raises(ValueError, match="row of 3 values"):
        fields_from_row([2.0, 0.5, 1.0])


# -- the node process --------------------------------------------------------------------------


class Probe:
    """A test node: subscribes to the outputs, publishes inputs, spins in a thread."""

    def __init__(self, context: Any) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from drillstring_sim import topics as tp

        self.node = Node(f"probe_{time.monotonic_ns()}", context=context)
        self.lock = threading.Lock()
        self.msgs: dict[str, list[tuple[float, Any]]] = defaultdict(list)
        for spec in tp.OUTPUT_TOPICS:
            if spec.name == "/clock":
                continue
            self.node.create_subscription(
                spec.msg_class, spec.name, self._cb(spec.name), spec.qos.to_rclpy()
            )
        self.pubs = {
            spec.name: self.node.create_publisher(spec.msg_class, spec.name, spec.qos.to_rclpy())
            for spec in tp.INPUT_TOPICS
        }
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _cb(self, name: str) -> Any:
        def callback(msg: Any) -> None:
            with self.lock:
                self.msgs[name].append((time.monotonic(), msg))

        return callback

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.02)

    def count(self, name: str) -> int:
        with self.lock:
            return len(self.msgs[name])

    def since(self, name: str, t: float) -> list[Any]:
        with self.lock:
            return [m for (ta, m) in self.msgs[name] if ta >= t]

    def arrivals(self, name: str) -> np.ndarray:
        with self.lock:
            return np.asarray([ta for ta, _ in self.msgs[name]])

    def wait(self, predicate: Any, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.02)
        return bool(predicate())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def probe(rclpy_context: Any) -> Iterator[Probe]:
    p = Probe(rclpy_context)
    yield p
    p.close()


def _status(arr: Any, name: str) -> Any:
    return next(s for s in arr.status if s.name == name)


def _values(status: Any) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _level(status: Any) -> int:
    lvl = status.level
    return lvl[0] if isinstance(lvl, bytes) else int(lvl)


def _wait_running(node: Any, probe: Probe, topic: str = "wob", n: int = 10) -> None:
    ok = probe.wait(
        lambda: probe.count(topic) >= n or node.proc.poll() is not None, START_TIMEOUT_S
    )
    assert ok and node.proc.poll() is None, f"node did not publish {topic}:\n{node.output()}"


def _only_bag(bag_dir: Path) -> Path:
    folders = [p for p in bag_dir.iterdir() if p.is_dir()]
    assert len(folders) == 1, folders
    return folders[0]


def test_bad_parameters_exit_2_with_one_clear_line(start_node: Any, tmp_path: Path) -> None:
    cases = [
        (["-p", "publish_rate_hz:=-5.0"], ["publish_rate_hz", "[0.1, 1000]"]),
        (["-p", "real_time:=maybe"], ["real_time", "true or false"]),
        (["-p", "no_such_param:=1"], ["unknown parameter", "no_such_param"]),
        (["--params-file", str(tmp_path / "missing.yaml")], ["params file"]),
        (["-p", "overrides:=['numerics.dt_s=-1.0']"], ["numerics.dt_s"]),
        (["-p", f"config_file:={tmp_path / 'nope.yaml'}"], ["config_file", "nope.yaml"]),
    ]
    for args, words in cases:
        node = start_node(*args)
        rc = node.proc.wait(60)
        out = node.output()
        assert rc == 2, (args, out)
        assert "Traceback" not in out, out
        error_lines = [ln for ln in out.splitlines() if ln.startswith("sim_node: error:")]
        assert len(error_lines) == 1 and out.strip().endswith(error_lines[0]), out
        for w in words:
            assert w in error_lines[0], (w, out)


def test_topics_rates_types_and_sigint_bag(start_node: Any, probe: Probe, tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    from drillstring_sim import topics as tp

    params = tmp_path / "params.yaml"
    params.write_text(
        "sim_node:\n  ros__parameters:\n    publish_rate_hz: 50\n    profile_rate_hz: 5\n"
        f"    bag_dir: {tmp_path / 'bags'}\n"
        "    overrides: ['numerics.element_length_m=50']\n"
    )
    node = start_node("--params-file", str(params))
    _wait_running(node, probe)
    t0 = time.monotonic()
    time.sleep(3.0)
    window = time.monotonic() - t0
    names_types = dict(probe.node.get_topic_names_and_types())
    for spec in tp.OUTPUT_TOPICS:  # /clock included: published in every clock mode
        assert names_types.get(spec.resolved()) == [spec.msg_type], spec.name
    for spec in tp.INPUT_TOPICS:
        assert names_types.get(spec.resolved()) == [spec.msg_type], spec.name
    for name, rate in (
        ("wob", 50.0),
        ("bit/speed", 50.0),
        ("sim/applied_inputs", 50.0),
        ("seawater/lateral_profile", 5.0),
    ):
        n = len(probe.since(name, t0))
        assert n == pytest.approx(rate * window, rel=0.10), (name, n, window)
    diags = probe.since("/diagnostics", t0)
    assert 2 <= len(diags) <= 4
    pacing = _values(_status(diags[-1], "drillstring_sim: pacing"))
    assert float(pacing["real_time_factor"]) == pytest.approx(1.0, abs=0.1)
    assert all(s.hardware_id == "drillstring_sim" for s in diags[-1].status)
    assert node.stop(signal.SIGINT) == 0
    out = node.output()
    bag = _only_bag(tmp_path / "bags")
    assert str(bag) in out and "closed" in out
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
    for spec in tp.OUTPUT_TOPICS:
        if spec.name != "/clock":
            assert counts[spec.resolved()] > 0, spec.name
            assert types[spec.resolved()] == spec.msg_type
    for spec in tp.INPUT_TOPICS:
        assert spec.resolved() in counts
    assert counts["/sim/config"] == 1 and counts["/sim/step_inputs"] >= counts["/wob"]


def test_inputs_drive_the_model_and_bad_inputs_are_rejected(
    start_node: Any, probe: Probe, tmp_path: Path
) -> None:
    from std_msgs.msg import Float64

    node = start_node("-p", COARSE, "-p", "record:=false", "-p", "stale_timeout_s:=0.5")
    _wait_running(node, probe)
    time.sleep(0.5)
    embedded_rot = probe.since("sim/applied_inputs", 0.0)[-1].data[4]

    # rotary speed command: applied, and the bit follows
    target = embedded_rot + 3.0
    t_cmd = time.monotonic()
    for _ in range(3):
        probe.pubs["rotary_speed_cmd"].publish(Float64(data=target))
        time.sleep(0.05)
    assert probe.wait(
        lambda: any(
            abs(m.data[4] - target) < 1e-9 for m in probe.since("sim/applied_inputs", t_cmd)
        ),
        5.0,
    )

    # heave: hold the platform 2 m up -> WOB drops by tens of kN
    wob_before = np.mean([m.data for m in probe.since("wob", time.monotonic() - 0.5)])
    t_heave = time.monotonic()
    while time.monotonic() - t_heave < 3.0:
        probe.pubs["platform/heave"].publish(Float64(data=2.0))
        probe.pubs["rotary_speed_cmd"].publish(Float64(data=target))
        time.sleep(0.1)
    wob_after = np.mean([m.data for m in probe.since("wob", time.monotonic() - 0.5)])
    assert wob_before - wob_after > 5e3, (wob_before, wob_after)
    speeds = [m.data for m in probe.since("bit/speed", t_cmd + 2.0)]
    assert np.mean(speeds) > embedded_rot + 1.0, (np.mean(speeds), embedded_rot)

    # bad inputs: rejected, counted, never applied; the node keeps running. The inputs are
    # best effort (docs/ros_interface.md): a burst is sent twice so that a sample dropped by a
    # loaded machine does not decide the test.
    t_bad = time.monotonic()
    for bad in (math.nan, math.inf, 1e9) * 2:
        probe.pubs["rotary_speed_cmd"].publish(Float64(data=bad))
        probe.pubs["platform/heave"].publish(Float64(data=bad))
        time.sleep(0.05)

    def rejected_counted() -> bool:
        for arr in probe.since("/diagnostics", t_bad):
            st = _status(arr, "drillstring_sim: inputs")
            v = _values(st)
            if (
                int(v["/rotary_speed_cmd/rejected"]) >= 3
                and int(v["/platform/heave/rejected"]) >= 3
            ):
                return _level(st) == 1 and "rejected" in st.message
        return False

    assert probe.wait(rejected_counted, 4.0)
    applied = [m.data for m in probe.since("sim/applied_inputs", t_bad)]
    assert applied and all(abs(a[4] - target) < 1e-9 and abs(a[1] - 2.0) < 1e-9 for a in applied)
    assert node.proc.poll() is None

    # stale: inputs stopped for longer than 0.5 s -> WARN naming them, last value held
    def stale_warned() -> bool:
        for arr in probe.since("/diagnostics", time.monotonic() - 1.0):
            st = _status(arr, "drillstring_sim: inputs")
            if _values(st)["/platform/heave/stale"] == "true":
                return _level(st) == 1 and "stale" in st.message
        return False

    assert probe.wait(stale_warned, 4.0)
    assert abs(probe.since("sim/applied_inputs", 0.0)[-1].data[1] - 2.0) < 1e-9
    assert node.stop(signal.SIGTERM) == 0


def test_a_drilling_session_follows_the_block_and_resim_reproduces_it_exactly(
    start_node: Any, probe: Probe, tmp_path: Path
) -> None:
    """Issue 19 through the node: the drawworks input moves the block (joint_states' block
    joint), the bit drills (drilling/* topics, the hole deepens), bad block commands (NaN,
    huge) are refused and counted without ending the session, and ``resim --exact`` of the
    drilling bag reproduces every output bit for bit."""
    from std_msgs.msg import Float64

    from drillstring_sim.node.resim import resimulate

    overrides = (
        "overrides:=['numerics.element_length_m=50', 'bit_rock.penetration.model=detournay', "
        "'drawworks.enabled=true', 'top_drive.rotary_speed_rad_s=12']"
    )
    node = start_node("-p", overrides, "-p", f"bag_dir:={tmp_path / 'bags'}")
    _wait_running(node, probe)
    t0 = time.monotonic()
    for k in range(40):  # feed off, then pick up
        probe.pubs["drawworks/block_velocity_cmd"].publish(Float64(data=-0.05 if k < 25 else 0.2))
        time.sleep(0.05)
    t_bad = time.monotonic()
    for bad in (math.nan, -1e9, math.inf) * 2:
        probe.pubs["drawworks/block_velocity_cmd"].publish(Float64(data=bad))
        time.sleep(0.05)

    def rejected_counted() -> bool:
        for arr in probe.since("/diagnostics", t_bad):
            v = _values(_status(arr, "drillstring_sim: inputs"))
            if int(v["/drawworks/block_velocity_cmd/rejected"]) >= 3:
                return True
        return False

    assert probe.wait(rejected_counted, 4.0)
    assert node.proc.poll() is None
    joints = probe.since("joint_states", t0)
    assert all(list(j.name)[4] == "block" for j in joints)
    heights = [j.position[4] for j in joints]
    assert min(heights) < 28.0 - 0.01 and heights[-1] > min(heights)  # down, then up
    assert all(math.isfinite(j.velocity[4]) for j in joints)
    holes = [m.data for m in probe.since("drilling/hole_depth", t0)]
    assert holes[-1] > holes[0] and max(m.data for m in probe.since("drilling/rop", t0)) > 0.0
    applied = [m.data[6] for m in probe.since("sim/applied_inputs", t_bad)]
    assert applied and all(a == pytest.approx(0.2) for a in applied)  # the bad never applied
    assert node.stop(signal.SIGINT) == 0
    results, periods, failure = resimulate(_only_bag(tmp_path / "bags"))
    assert failure is None and periods > 0
    names = {r.topic for r in results}
    assert {"drilling/rop", "drilling/hole_depth", "joint_states", "sim/applied_inputs"} <= names
    inexact = [r.topic for r in results if not r.exact]
    assert not inexact, inexact


def test_sigkill_bag_is_repaired(start_node: Any, probe: Probe, tmp_path: Path) -> None:
    from drillstring_sim.bag import read_bag, repair_bag

    node = start_node("-p", COARSE, "-p", f"bag_dir:={tmp_path / 'bags'}")
    _wait_running(node, probe)
    time.sleep(2.5)
    published = probe.count("wob")
    node.proc.kill()
    node.proc.wait(10)
    bag = _only_bag(tmp_path / "bags")
    assert not (bag / "metadata.yaml").exists()
    repair_bag(bag)
    series = read_bag(bag)
    recovered = len(series["/wob"])
    # at most about a second (one chunk, 100 messages) lost
    assert recovered >= published - 130, (recovered, published)
    assert len(series["/sim/step_inputs"]) >= recovered - 1


def test_solver_failure_sends_error_and_finalises_the_bag(
    rclpy_context: Any, tmp_path: Path
) -> None:
    """A model that diverges at t = 0.5 s, on_solver_error = exit: ERROR on /diagnostics, bag
    closed, failure message (the default, pause: tests/test_node_solver_failure.py)."""
    from rclpy.node import Node

    from drillstring_sim.bag import read_bag
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator, SolverError
    from drillstring_sim.node.sim_node import SimNode

    params = validate_params(
        {
            "real_time": False,
            "bag_dir": str(tmp_path / "bags"),
            "overrides": ["numerics.element_length_m=50"],
            "on_solver_error": "exit",
        }
    )
    cfg = load_config(None, params.model_overrides())

    class DivergingSimulator(Simulator):
        def advance(self, inputs: Any = None) -> Any:
            if self.t_s >= 0.5 - 1e-9:
                raise SolverError("Newton iterations diverged at node 12", self.t_s)
            return super().advance(inputs)

    node = Node("sim_node_failure_test", context=rclpy_context)
    try:
        sim_node = SimNode(node, params, cfg, DivergingSimulator(cfg))
        sim_node.start()
        sim_node.join(30.0)
        assert not sim_node.running
        sim_node.close_bag()
    finally:
        node.destroy_node()
    assert sim_node.failure is not None
    assert "t = 0.500 s" in sim_node.failure and "diverged at node 12" in sim_node.failure
    series = read_bag(sim_node.bag_folder)  # finalised: metadata.yaml and footer
    assert (sim_node.bag_folder / "metadata.yaml").is_file()
    assert len(series["/wob"]) == 50
    last = series["/diagnostics"].messages[-1]
    solver = _status(last, "drillstring_sim: solver")
    assert _level(solver) == 2 and "diverged at node 12" in solver.message


def test_inputs_waiting_at_the_stop_are_recorded(rclpy_context: Any, tmp_path: Path) -> None:
    """Messages that reached the node's readers but not yet the executor (a loaded machine)
    are taken and recorded at the stop, before the bag closes (SimNode.drain_inputs)."""
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from drillstring_sim.bag import read_bag
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator
    from drillstring_sim.node.sim_node import SimNode
    from drillstring_sim.topics import QOS_INPUT

    params = validate_params(
        {
            "real_time": False,
            "bag_dir": str(tmp_path / "bags"),
            "overrides": ["numerics.element_length_m=50"],
        }
    )
    cfg = load_config(None, params.model_overrides())
    node = Node("sim_node_drain_test", context=rclpy_context)
    source = Node("drain_test_source", context=rclpy_context)
    try:
        sim_node = SimNode(node, params, cfg, Simulator(cfg))  # no executor: nothing is taken
        pub = source.create_publisher(Float64, "/platform/heave", QOS_INPUT.to_rclpy())
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pub.get_subscription_count() == 1
        values = [0.01 * k for k in range(40)]  # within the reader's depth
        for v in values:
            pub.publish(Float64(data=v))
        drained = 0
        deadline = time.monotonic() + 10.0
        while drained < len(values) and time.monotonic() < deadline:
            time.sleep(0.05)  # delivery is asynchronous
            drained += sim_node.drain_inputs()
        assert sim_node.drain_inputs() == 0  # nothing left, nothing twice
        sim_node.close_bag()
    finally:
        source.destroy_node()
        node.destroy_node()
    assert drained == len(values)
    heave = read_bag(sim_node.bag_folder, ["/platform/heave"])["/platform/heave"]
    assert heave.values().tolist() == values  # every one, in order


def test_non_finite_fields_names_each_bad_field() -> None:
    """The node's guard on every period's outputs (fast path: sums) names NaN/Inf scalars and
    arrays, and a sum that overflows on finite values is no false alarm."""
    import dataclasses

    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator
    from drillstring_sim.node.errors import non_finite_fields

    out = Simulator(load_config(None, ["numerics.element_length_m=100"])).advance()
    assert non_finite_fields(out) == []
    assert non_finite_fields(dataclasses.replace(out, wob_n=float("nan"))) == ["wob_n"]
    u = out.lateral_u_m.copy()
    u[3] = -np.inf
    bad = dataclasses.replace(out, lateral_u_m=u, stroke_m=float("inf"))
    assert non_finite_fields(bad) == ["stroke_m", "lateral_u_m"]
    huge = dataclasses.replace(out, wob_n=1.7e308, top_tension_n=1.7e308)
    assert non_finite_fields(huge) == []


_BROKEN_START = """
import sys
from drillstring_sim.node import launch, startup
def create(node, argv):
    raise ModuleNotFoundError("No module named 'threadpoolctl'")
startup.create = create
sys.exit(launch.main())
"""


def test_an_unexpected_error_at_start_up_is_said_not_swallowed(tmp_path: Path) -> None:
    """rclpy's lifecycle turns an exception in on_configure into ERROR without a word: a venv
    without threadpoolctl ended sim_node with a bare AssertionError. Now the traceback, then
    one error line naming the cause, and exit 1."""
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-c", _BROKEN_START, "--ros-args", "-p", f"bag_dir:={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    out = r.stdout + r.stderr
    assert r.returncode == 1, out
    assert "AssertionError" not in out, out
    last = out.strip().splitlines()[-1]
    assert last.startswith("sim_node: error: start-up failed: ModuleNotFoundError"), out
    assert "threadpoolctl" in last and "Traceback" in out
