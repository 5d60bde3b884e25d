"""The HIL bench interface of sim_node (issue 7), through rclpy: clock modes and lockstep,
services, one time base, stamped outputs, QoS, names, live parameters, status line, and the
determinism of a closed loop in synchronous lockstep (twice, and against resim).

Every node runs as a subprocess on this session's private DDS domain (tests/conftest.py) with a
coarse mesh; every wait is bounded.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

COARSE = "overrides:=['numerics.element_length_m=50']"
START_TIMEOUT_S = 90.0
PERIOD_S = 0.01


class Client:
    """A test participant: subscriptions by (name, class), publishers, service calls."""

    def __init__(self, context: Any, subs: dict[str, Any], qos: dict[str, Any] | None = None):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.node = Node(f"hil_client_{time.monotonic_ns()}", context=context)
        self.lock = threading.Lock()
        self.msgs: dict[str, list[tuple[float, Any]]] = defaultdict(list)
        self.callbacks: dict[str, Callable[[Any], None]] = {}
        for name, cls in subs.items():
            profile = (qos or {}).get(name)
            if profile is None:
                profile = QoSProfile(depth=1000)
                if name == "/clock":
                    profile.reliability = ReliabilityPolicy.BEST_EFFORT
            self.node.create_subscription(cls, name, self._cb(name), profile)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _cb(self, name: str) -> Any:
        def callback(msg: Any) -> None:
            with self.lock:
                self.msgs[name].append((time.time(), msg))
            extra = self.callbacks.get(name)
            if extra is not None:
                extra(msg)

        return callback

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.01)

    def get(self, name: str) -> list[Any]:
        with self.lock:
            return [m for _, m in self.msgs[name]]

    def timed(self, name: str) -> list[tuple[float, Any]]:
        with self.lock:
            return list(self.msgs[name])

    def wait(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.01)
        return predicate()

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 30.0) -> Any:
        client = self.node.create_client(srv_type, name)
        try:
            assert client.wait_for_service(timeout_sec=timeout), f"no service {name}"
            future = client.call_async(request)
            deadline = time.monotonic() + timeout
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.002)
            assert future.done(), f"{name}: no answer in {timeout} s"
            return future.result()
        finally:
            self.node.destroy_client(client)

    def step(self, name: str = "/sim_node/step") -> Any:
        from std_srvs.srv import Trigger

        return self.call(Trigger, name, Trigger.Request())

    def set_params(self, node_name: str, **values: Any) -> list[Any]:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request()
        req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return list(self.call(SetParameters, f"{node_name}/set_parameters", req).results)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def client_factory(rclpy_context: Any) -> Iterator[Callable[..., Client]]:
    made: list[Client] = []

    def make(subs: dict[str, Any], qos: dict[str, Any] | None = None) -> Client:
        c = Client(rclpy_context, subs, qos)
        made.append(c)
        return c

    yield make
    for c in made:
        c.close()


def _stamp_ns(msg: Any) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _sim_time_ns(text: str) -> int:
    """'sim time 0.050000000 s' (a ~/step answer) -> ns."""
    word = text.split("sim time ")[1].split()[0]
    sec, frac = word.split(".")
    return int(sec) * 1_000_000_000 + int(frac)


def _only_bag(bag_dir: Path) -> Path:
    folders = [p for p in bag_dir.iterdir() if p.is_dir()]
    assert len(folders) == 1, folders
    return folders[0]


def _status(arr: Any, name: str) -> Any:
    return next(s for s in arr.status if s.name == name)


def _values(status: Any) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


# -- lockstep through ~/step, and the other services ---------------------------------------


def test_lockstep_step_pause_snapshot_restore_reset(
    start_node: Any, client_factory: Any, tmp_path: Path
) -> None:
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String
    from std_srvs.srv import SetBool, Trigger

    # an MRU with noise and delay (measurements.py): its delay line is saved and restored with
    # the model, so the restored periods repeat its samples and resim reproduces them
    mru = "'sensors.mru_noise_m=0.01','sensors.mru_delay_s=0.03'"
    node = start_node(
        "-p",
        f"overrides:=['numerics.element_length_m=50',{mru}]",
        "-p",
        "clock_mode:=lockstep",
        "-p",
        "lockstep_periods:=5",
        "-p",
        f"bag_dir:={tmp_path / 'bags'}",
    )
    c = client_factory(
        {"wob": Float64, "joint_states": JointState, "/clock": Clock, "sim/events": String}
    )
    # lockstep: nothing moves without a step (only the first /clock at the epoch 0)
    assert c.wait(lambda: bool(c.get("/clock")) or node.proc.poll() is not None, START_TIMEOUT_S)
    time.sleep(0.5)
    assert c.get("wob") == [] and node.proc.poll() is None, node.output()
    first_clock = c.get("/clock")[0].clock
    assert (first_clock.sec, first_clock.nanosec) == (0, 0)

    answers = [c.step() for _ in range(3)]
    assert all(a.success for a in answers), answers
    assert [_sim_time_ns(a.message) for a in answers] == [50_000_000, 100_000_000, 150_000_000]
    assert c.wait(lambda: len(c.get("wob")) >= 15, 5.0)
    time.sleep(0.2)
    assert len(c.get("wob")) == 15  # exactly lockstep_periods per step
    stamps = [_stamp_ns(m) for m in c.get("joint_states")]
    assert stamps == [k * 10_000_000 for k in range(1, 16)]  # end of each period, from 0
    clocks = [m.clock.sec * 10**9 + m.clock.nanosec for m in c.get("/clock")]
    assert clocks[-1] == 150_000_000
    # a node with use_sim_time follows the lockstep clock
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    follower = Node(
        "sim_time_follower",
        context=c.node.context,
        parameter_overrides=[Parameter("use_sim_time", value=True)],
    )
    try:
        c.executor.add_node(follower)
        assert c.step().success
        assert c.wait(lambda: follower.get_clock().now().nanoseconds == 200_000_000, 5.0)
        c.executor.remove_node(follower)
    finally:
        follower.destroy_node()
    c.step()  # (15 + 10 periods from here on, as below)

    # snapshot, two steps, restore, two steps: the same outputs again, later stamps
    assert c.call(Trigger, "/sim_node/snapshot", Trigger.Request()).success
    c.step()
    c.step()
    assert c.wait(lambda: len(c.get("joint_states")) >= 35, 5.0)
    after_snapshot = c.get("joint_states")[25:35]
    restored = c.call(Trigger, "/sim_node/restore", Trigger.Request())
    assert restored.success and "model time 0.250000" in restored.message, restored
    c.step()
    c.step()
    assert c.wait(lambda: len(c.get("joint_states")) >= 45, 5.0)
    after_restore = c.get("joint_states")[35:45]
    assert [list(m.position) for m in after_restore] == [list(m.position) for m in after_snapshot]
    assert [_stamp_ns(m) for m in after_restore] == [k * 10_000_000 for k in range(36, 46)]

    # pause: a paused lockstep node still steps on request; reset: back to the first outputs
    paused = c.call(SetBool, "/sim_node/pause", SetBool.Request(data=True))
    assert paused.success and "paused" in paused.message
    reset = c.call(Trigger, "/sim_node/reset", Trigger.Request())
    assert reset.success and "model time 0.000000" in reset.message
    assert c.step().success
    assert c.wait(lambda: len(c.get("joint_states")) >= 50, 5.0)
    first = c.get("joint_states")[0:5]
    again = c.get("joint_states")[45:50]
    assert [list(m.position) for m in again] == [list(m.position) for m in first]
    assert [_stamp_ns(m) for m in again] == [k * 10_000_000 for k in range(46, 51)]
    events = [m.data for m in c.get("sim/events")]
    assert [e.split(",")[0] for e in events] == [
        "{event: snapshot",
        "{event: restore",
        "{event: reset",
    ]
    assert node.stop(signal.SIGINT) == 0

    # the bag: one time base (log time = header stamp) and resim replays the events exactly
    from drillstring_sim.bag import read_bag
    from drillstring_sim.node.resim import resimulate

    bag = _only_bag(tmp_path / "bags")
    series = read_bag(bag)
    js = series["/joint_states"]
    assert [int(t) for t in js.t_ns] == [_stamp_ns(m) for m in js.messages]
    applied = series["/sim/applied_inputs"]
    assert np.allclose([m.data[0] for m in applied.messages], applied.t_ns * 1e-9, atol=1e-12)
    results, periods, failure = resimulate(bag)
    assert failure is None and periods == 50
    for r in results:
        assert r.ok and r.exact, r
    assert {"platform/motion", "joint_states"} <= {r.topic for r in results}
    motion = series["/platform/motion"].messages
    z = [m.pose.pose.position.z for m in motion]
    assert z[35:45] == z[25:35]  # the restore repeats the MRU's samples, noise and delay


def test_step_refused_in_real_time_and_live_parameters(
    start_node: Any, client_factory: Any
) -> None:
    from std_msgs.msg import Float64

    node = start_node("-p", COARSE, "-p", "record:=false")
    c = client_factory({"wob": Float64})
    assert c.wait(lambda: len(c.get("wob")) >= 5 or node.proc.poll() is not None, START_TIMEOUT_S)
    refused = c.step()
    assert not refused.success and "needs clock_mode lockstep" in refused.message

    # read-only parameters: refused with the reason, nothing changes
    for name, value in (("publish_rate_hz", 20.0), ("bag_dir", "x"), ("record", True)):
        (result,) = c.set_params("/sim_node", **{name: value})
        assert not result.successful and "read-only" in result.reason, (name, result)
    # a live parameter with a bad value: refused with the validation message
    (result,) = c.set_params("/sim_node", time_scale=1000.0)
    assert not result.successful and "out of range" in result.reason, result
    (result,) = c.set_params("/sim_node", lockstep_wait_for=["wob"])
    assert not result.successful and "not an input topic" in result.reason, result
    # an empty list as the stock CLI sends it (`ros2 param set ... "[]"`: a BOOL_ARRAY) is
    # the empty string array; a non-empty bool array is still refused
    from rcl_interfaces.msg import Parameter as ParamMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    for bools, ok in (([], True), ([True], False)):
        value = ParameterValue(type=ParameterType.PARAMETER_BOOL_ARRAY, bool_array_value=bools)
        req = SetParameters.Request(parameters=[ParamMsg(name="lockstep_wait_for", value=value)])
        (result,) = c.call(SetParameters, "/sim_node/set_parameters", req).results
        assert result.successful is ok, (bools, result)

    # live: lockstep now; steps of 3 periods
    (r1, r2) = c.set_params("/sim_node", lockstep_periods=3, clock_mode="lockstep")
    assert r1.successful and r2.successful
    time.sleep(0.3)
    n0 = len(c.get("wob"))
    time.sleep(0.5)
    assert len(c.get("wob")) == n0  # stopped
    answer = c.step()
    assert answer.success, answer
    assert c.wait(lambda: len(c.get("wob")) >= n0 + 3, 5.0)
    time.sleep(0.2)
    assert len(c.get("wob")) == n0 + 3
    # and back to real time
    (result,) = c.set_params("/sim_node", clock_mode="real_time")
    assert result.successful
    assert c.wait(lambda: len(c.get("wob")) >= n0 + 30, 5.0)
    assert node.stop(signal.SIGINT) == 0


# -- one time base, stamped outputs, QoS, status line ----------------------------------------


def test_real_time_time_base_qos_and_status_line(
    start_node: Any, client_factory: Any, tmp_path: Path
) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, Float64MultiArray

    node = start_node(
        "-p", COARSE, "-p", "status_period_s:=1.0", "-p", f"bag_dir:={tmp_path / 'bags'}"
    )
    c = client_factory(
        {
            "joint_states": JointState,
            "bit/wrench": WrenchStamped,
            "top/wrench": WrenchStamped,
            "sim/applied_inputs": Float64MultiArray,
            "wob": Float64,
            "/clock": Clock,
            "/diagnostics": DiagnosticArray,
        }
    )
    assert c.wait(
        lambda: len(c.get("joint_states")) >= 20 or node.proc.poll() is not None, START_TIMEOUT_S
    ), node.output()
    # real time: the epoch is the wall time at start, so stamps are about the wall clock
    arrival, js = c.timed("joint_states")[-1]
    assert abs(_stamp_ns(js) * 1e-9 - arrival) < 0.5
    clock = c.get("/clock")[-1].clock
    assert abs(clock.sec + 1e-9 * clock.nanosec - time.time()) < 0.5
    bit, top = c.get("bit/wrench")[-1], c.get("top/wrench")[-1]
    assert bit.header.frame_id == "bit" and top.header.frame_id == "rig_floor"
    assert bit.wrench.force.z > 0 and top.wrench.force.z > 0

    # a best-effort (sensor-data QoS) controller is matched and applied
    pub = c.node.create_publisher(Float64, "rotary_speed_cmd", qos_profile_sensor_data)
    t_cmd = time.time()

    def applied() -> list[Any]:
        return [
            m
            for t, m in c.timed("sim/applied_inputs")
            if t > t_cmd and abs(m.data[4] - 7.25) < 1e-12
        ]

    deadline = time.monotonic() + 5.0
    while not applied() and time.monotonic() < deadline:
        pub.publish(Float64(data=7.25))
        time.sleep(0.05)
    assert applied(), "a best-effort command was not applied"

    # an incompatible subscriber (transient local requested of a volatile publisher) is
    # logged and counted on /diagnostics
    bad_qos = QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    c.node.create_subscription(Float64, "wob", lambda m: None, bad_qos)

    def qos_counted() -> bool:
        for arr in c.get("/diagnostics"):
            st = _status(arr, "drillstring_sim: qos")
            if int(_values(st)["incompatible_qos_total"]) >= 1:
                return _values(st).get("/wob/incompatible_qos") is not None
        return False

    assert c.wait(qos_counted, 5.0), [
        _status(a, "drillstring_sim: qos") for a in c.get("/diagnostics")
    ]
    time.sleep(1.2)
    assert node.stop(signal.SIGINT) == 0
    out = node.output()
    assert "incompatible QoS on /wob" in out
    status_lines = [ln for ln in out.splitlines() if "| real_time | RTF" in ln]
    assert len(status_lines) >= 2, out
    for word in ("model time", "WOB", "kN", "bit", "rad/s", "hook load", "stroke", "stick"):
        assert word in status_lines[-1], status_lines[-1]
    # the model time, not the epoch, in the periodic lines (seconds since the model's start)
    model_t = float(status_lines[-1].split("model time ")[1].split()[0])
    assert 0.0 < model_t < 600.0, status_lines[-1]
    # one line at once when stepping starts, before the first periodic one: it says what the
    # stamps are (here a UNIX epoch: the wall clock at start)
    first = [ln for ln in out.splitlines() if "stepping: model time" in ln]
    assert len(first) == 1, out
    assert out.index(first[0]) < out.index(status_lines[0])
    assert "UNIX epoch at model time 0" in first[0], first[0]
    epoch = float(first[0].split("bag times = ")[1].split()[0])
    assert abs(epoch - time.time()) < 3600.0, first[0]

    # the bag's log times are the header stamps; sim/applied_inputs carries the same time
    from drillstring_sim.bag import read_bag

    series = read_bag(_only_bag(tmp_path / "bags"))
    js = series["/joint_states"]
    assert [int(t) for t in js.t_ns] == [_stamp_ns(m) for m in js.messages]
    ai = series["/sim/applied_inputs"]
    assert np.allclose([m.data[0] for m in ai.messages], ai.t_ns * 1e-9, rtol=0, atol=1e-6)
    diag = series["/diagnostics"]
    assert [int(t) for t in diag.t_ns] == [_stamp_ns(m) for m in diag.messages]
    assert int(series["/wob"].t_ns[0]) > 1.5e18  # wall-clock epoch (ns since 1970)


# -- names: namespace and remapping everywhere; resim and replay of a namespaced bag ----------


def test_namespace_and_remap_in_bag_resim_and_replay(
    start_node: Any, client_factory: Any, tmp_path: Path, ros_env: dict[str, str]
) -> None:
    from std_msgs.msg import Float64

    from drillstring_sim.bag import read_bag
    from drillstring_sim.node.resim import resimulate

    node = start_node(
        "-r",
        "__ns:=/rig1",
        "-r",
        "wob:=weight_on_bit",
        "-p",
        COARSE,
        "-p",
        "clock_mode:=fast",
        "-p",
        "duration_s:=0.5",
        "-p",
        f"bag_dir:={tmp_path / 'bags'}",
    )
    assert node.proc.wait(START_TIMEOUT_S) == 0, node.output()
    bag = _only_bag(tmp_path / "bags")
    series = read_bag(bag)
    assert len(series["/rig1/weight_on_bit"]) == 50
    assert "/rig1/wob" not in series and "/wob" not in series
    for name in ("/rig1/sim/config", "/rig1/sim/step_inputs", "/rig1/joint_states"):
        assert name in series, sorted(series)
    assert "/rig1/weight_on_bit" in series["/rig1/sim/config"].messages[0].data
    results, periods, failure = resimulate(bag)
    assert failure is None and periods == 50
    assert "wob" in {r.topic for r in results}
    assert all(r.ok and r.exact for r in results), results

    # replay of the namespaced bag, with --ros-args remapping one of its topics
    c = client_factory({"/replayed_wob": Float64})
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "drillstring_sim.cli",
            "replay",
            str(bag),
            "--rate",
            "1",
            "--delay",
            "6.0",  # discovery of the client can take seconds on a loaded 2-core machine
            "--topics",
            "/rig1/weight_on_bit",
            "--ros-args",
            "-r",
            "/rig1/weight_on_bit:=/replayed_wob",
        ],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert c.wait(lambda: len(c.get("/replayed_wob")) >= 45, 3.0)
    recorded = [m.data for m in series["/rig1/weight_on_bit"].messages]
    got = [m.data for m in c.get("/replayed_wob")]
    # the replayed values in order: a contiguous run of the recording (the first may have been
    # published before discovery completed, the last may still be in flight)
    n = len(got)
    assert any(recorded[i : i + n] == got for i in range(len(recorded) - n + 1)), got


def test_wildcard_params_ignored_named_unknown_exits_2(start_node: Any, tmp_path: Path) -> None:
    shared = tmp_path / "shared.yaml"
    shared.write_text(
        "/**:\n  ros__parameters:\n    controller_gain: 3.0\n    record: false\n"
        "sim_node:\n  ros__parameters:\n    clock_mode: fast\n    duration_s: 0.2\n"
        "    overrides: ['numerics.element_length_m=50']\n"
    )
    node = start_node("--params-file", str(shared))
    assert node.proc.wait(START_TIMEOUT_S) == 0, node.output()
    assert "ignored parameter(s)" in node.output() and "controller_gain" in node.output()

    named = tmp_path / "named.yaml"
    named.write_text("sim_node:\n  ros__parameters:\n    controller_gain: 3.0\n")
    node = start_node("--params-file", str(named))
    assert node.proc.wait(60) == 2
    out = node.output()
    assert "unknown parameter(s) controller_gain" in out and "Traceback" not in out


# -- item 11: determinism of a closed loop in synchronous lockstep ----------------------------

LOOP_PERIODS = 120


def _closed_loop_run(start_node: Any, rclpy_context: Any, bag_dir: Path) -> Path:
    """One session: sim_node in synchronous lockstep on rotary_speed_cmd; a scripted
    controller answers each period with a command computed from that period's outputs."""
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    node = start_node(
        "-p",
        COARSE,
        "-p",
        "clock_mode:=lockstep",
        "-p",
        "lockstep_wait_for:=['rotary_speed_cmd']",
        "-p",
        "lockstep_timeout_s:=20.0",
        "-p",
        f"duration_s:={LOOP_PERIODS * PERIOD_S}",
        "-p",
        f"bag_dir:={bag_dir}",
    )
    c = Client(rclpy_context, {"joint_states": JointState, "bit/wrench": WrenchStamped})
    try:
        pub = c.node.create_publisher(Float64, "rotary_speed_cmd", 10)
        pending: dict[int, dict[str, Any]] = defaultdict(dict)
        lock = threading.Lock()

        def controller(kind: str) -> Callable[[Any], None]:
            def on_msg(msg: Any) -> None:
                with lock:
                    sample = pending[_stamp_ns(msg)]
                    sample[kind] = msg
                    if len(sample) < 2:
                        return
                    bit_speed = sample["js"].velocity[1]
                    wob = sample["bit"].wrench.force.z
                # a PI-like law on the bit speed with a WOB feed-forward: depends on outputs
                cmd = 5.0 + 0.8 * math.tanh(6.0 - bit_speed) - 1e-5 * (wob - 80e3)
                pub.publish(Float64(data=cmd))

            return on_msg

        c.callbacks["joint_states"] = controller("js")
        c.callbacks["bit/wrench"] = controller("bit")
        assert c.wait(lambda: pub.get_subscription_count() >= 1, START_TIMEOUT_S), node.output()
        time.sleep(0.3)
        pub.publish(Float64(data=5.0))  # the first command: the loop starts
        assert node.proc.wait(60) == 0, node.output()
    finally:
        c.close()
    assert len(c.get("joint_states")) == LOOP_PERIODS
    assert "timed out" not in node.output() and "lockstep: no new message" not in node.output()
    return _only_bag(bag_dir)


def test_closed_loop_lockstep_is_deterministic_and_equals_resim(
    start_node: Any, rclpy_context: Any, tmp_path: Path
) -> None:
    from drillstring_sim.bag import read_bag
    from drillstring_sim.node.resim import message_bits, resimulate
    from drillstring_sim.node.session import output_topics

    bags = [_closed_loop_run(start_node, rclpy_context, tmp_path / f"run{i}") for i in (1, 2)]
    a, b = (read_bag(bag) for bag in bags)
    compared = 0
    for spec in output_topics():
        name = spec.resolved()
        assert [message_bits(m) for m in a[name].messages] == [
            message_bits(m) for m in b[name].messages
        ], name
        assert a[name].t_ns.tolist() == b[name].t_ns.tolist(), name
        compared += len(a[name])
    assert compared > 15 * LOOP_PERIODS
    assert [message_bits(m) for m in a["/sim/step_inputs"].messages] == [
        message_bits(m) for m in b["/sim/step_inputs"].messages
    ]
    # the commands: the first one and the answers to periods 1 .. N-1 were applied and are in
    # both bags, equal. The answer to the last period is never applied: it is in a bag only if
    # it reached the node before the bag closed (the stop does not wait for it), a race.
    cmds = [[message_bits(m) for m in x["/rotary_speed_cmd"].messages] for x in (a, b)]
    for run in cmds:
        assert len(run) in (LOOP_PERIODS, LOOP_PERIODS + 1), len(run)
    assert cmds[0][:LOOP_PERIODS] == cmds[1][:LOOP_PERIODS]
    assert cmds[0][LOOP_PERIODS:] == cmds[1][LOOP_PERIODS:] or min(map(len, cmds)) == LOOP_PERIODS
    # the commands really closed the loop: one per period, applied, not all equal
    rows = np.asarray([m.data for m in a["/sim/step_inputs"].messages])
    assert len(rows) == LOOP_PERIODS and not np.isnan(rows[:, 4]).any()
    assert np.ptp(rows[:, 4]) > 1e-3
    for bag in bags:
        results, periods, failure = resimulate(bag)
        assert failure is None and periods == LOOP_PERIODS
        assert all(r.exact for r in results), [r for r in results if not r.exact]


# -- lifecycle ---------------------------------------------------------------------------------


def test_lifecycle_transitions_drive_the_simulator(start_node: Any, client_factory: Any) -> None:
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    from sensor_msgs.msg import JointState

    # autostart false: configured and inactive, so that the client matches before the first
    # period (in fast mode a late subscriber would miss the first messages)
    node = start_node(
        "-p", COARSE, "-p", "record:=false", "-p", "clock_mode:=fast", "-p", "autostart:=false"
    )
    c = client_factory({"joint_states": JointState})
    assert c.wait(
        lambda: c.node.count_publishers("/joint_states") > 0 or node.proc.poll() is not None,
        START_TIMEOUT_S,
    ), node.output()
    state = c.call(GetState, "/sim_node/get_state", GetState.Request()).current_state
    assert state.label == "inactive"
    time.sleep(0.5)
    assert c.get("joint_states") == [], "an inactive node stepped"

    def change(transition_id: int) -> None:
        req = ChangeState.Request()
        req.transition.id = transition_id
        assert c.call(ChangeState, "/sim_node/change_state", req).success, transition_id

    change(Transition.TRANSITION_ACTIVATE)
    assert c.wait(
        lambda: len(c.get("joint_states")) >= 10 or node.proc.poll() is not None, START_TIMEOUT_S
    ), node.output()
    state = c.call(GetState, "/sim_node/get_state", GetState.Request()).current_state
    assert state.label == "active"
    first = c.get("joint_states")[0]
    assert _stamp_ns(first) == round(PERIOD_S * 1e9)  # the first period, none missed

    change(Transition.TRANSITION_DEACTIVATE)  # = pause
    time.sleep(0.3)
    n = len(c.get("joint_states"))
    time.sleep(0.5)
    assert len(c.get("joint_states")) == n
    change(Transition.TRANSITION_CLEANUP)  # = reset
    change(Transition.TRANSITION_CONFIGURE)
    change(Transition.TRANSITION_ACTIVATE)  # = step again, from the initial state
    assert c.wait(lambda: len(c.get("joint_states")) >= n + 5, 10.0)
    after_reset = c.get("joint_states")[n]
    assert list(after_reset.position) == list(first.position)
    assert _stamp_ns(after_reset) > _stamp_ns(c.get("joint_states")[n - 1])  # time runs on
    state = c.call(GetState, "/sim_node/get_state", GetState.Request()).current_state
    assert state.label == "active"
    change(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert node.proc.wait(20) == 0, node.output()
