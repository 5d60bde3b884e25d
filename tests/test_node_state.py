"""The node loop at high rates (issue 11): sim/state, the card schedule, the fast encoders,
a 1 kHz session (bag, resim, analysis loader) and ``bench --node --json``."""

from __future__ import annotations

import dataclasses
import json
import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import NodeProcess

COARSE = "overrides:=['numerics.element_length_m=50']"


@pytest.fixture(scope="module")
def outputs() -> list[Any]:
    """A few periods of the coarse default model with inputs applied."""
    from drillstring_sim import config as config_mod
    from drillstring_sim.model import Simulator, StepInputs

    cfg = config_mod.load_config(None, ["numerics.element_length_m=50"])
    sim = Simulator(cfg)
    outs = [sim.advance(StepInputs(rotary_speed_rad_s=6.0, heave_m=0.4)) for _ in range(30)]
    return outs


# -- encoders and schedule (no node) ------------------------------------------------------------


def test_state_encoder_matches_the_per_quantity_messages(outputs: list[Any]) -> None:
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    from drillstring_sim import topics as tp
    from drillstring_sim.node.resim import message_bits
    from drillstring_sim.node.state import STATE_FIELDS, STATE_INDEX, StateEncoder, state_message

    enc = StateEncoder()
    out = outputs[-1]
    t_ns = 1_797_355_682_972_000_123
    msg = deserialize_message(enc.encode_state(out, t_ns), Float64MultiArray)
    assert message_bits(msg) == message_bits(state_message(out, t_ns))
    assert msg.layout.dim[0].label.split(",") == list(STATE_FIELDS)
    assert msg.layout.dim[0].size == len(msg.data) == len(STATE_FIELDS)
    v = dict(zip(STATE_FIELDS, msg.data, strict=True))
    assert int(v["stamp_sec"]) * 1_000_000_000 + int(v["stamp_nanosec"]) == t_ns
    cards = dict(tp.outputs_to_messages(out, include_profile=False, stamp_ns=t_ns))
    pairs = {
        "wob": "wob_n",
        "bit/speed": "bit_speed_rad_s",
        "bit/torque": "bit_torque_nm",
        "bit/twist": "bit_twist_rad",
        "top/tension": "top_tension_n",
        "top/torque": "top_torque_nm",
        "top/displacement": "top_displacement_up_m",  # up positive on both
        "compensator/stroke": "stroke_m",
        "string/monitor_speed": "monitor_speed_rad_s",
        "string/monitor_twist": "monitor_twist_rad",
        "drilling/rop": "rop_m_s",
        "drilling/bit_depth": "bit_depth_m",
        "drilling/hole_depth": "hole_depth_m",
        "drilling/mse": "mse_pa",
    }
    for topic, field in pairs.items():
        assert v[field] == cards[topic].data, topic
    for topic, field in (("bit/stick", "stick"), ("bit/bounce", "bounce")):
        assert v[field] == float(cards[topic].data), topic
    applied = cards["sim/applied_inputs"].data
    for i, field in enumerate(tp.APPLIED_INPUTS_FIELDS[1:], start=1):
        name = {"rotary_speed_rad_s": "rotary_speed_cmd_rad_s"}.get(field, field)
        name = {"compensator_force_n": "compensator_force_cmd_n"}.get(name, name)
        name = {"block_velocity_m_s": "block_velocity_cmd_m_s"}.get(name, name)
        assert v[name] == applied[i], field
    assert v["top_speed_rad_s"] == cards["joint_states"].velocity[0]
    assert v["bit_angle_rad"] == cards["joint_states"].position[1]
    assert v["block_position_m"] == cards["joint_states"].position[4]
    assert v["block_velocity_m_s"] == cards["joint_states"].velocity[4]
    assert 0.0 < v["rotary_speed_cmd_rad_s"] <= 6.0  # the command, slew limited
    assert msg.data[STATE_INDEX["model_t_s"]] == out.t_s


def test_array_clock_and_path_encoders_match_rclpy(outputs: list[Any]) -> None:
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    from drillstring_sim import topics as tp
    from drillstring_sim.node.resim import message_bits
    from drillstring_sim.node.state import ArrayEncoder, ClockEncoder, PathEncoder

    row = [0.25, math.nan, 1.0, -2.0, 6.0, math.nan]
    got = deserialize_message(ArrayEncoder(6).encode(row), Float64MultiArray)
    assert message_bits(got) == message_bits(Float64MultiArray(data=row))
    for t_ns in (0, 999_999_999, 1_797_355_682_972_000_123):
        clock = deserialize_message(ClockEncoder().encode(t_ns), Clock)
        assert (clock.clock.sec, clock.clock.nanosec) == divmod(t_ns, 1_000_000_000)
    out = outputs[-1]
    enc = PathEncoder(len(out.lateral_u_m))
    for t_ns in (5_000_000, 1_797_355_682_972_000_123):
        path = deserialize_message(enc.encode(out, t_ns), PathMsg)
        assert message_bits(path) == message_bits(tp.lateral_profile_message(out, t_ns))
    with pytest.raises(ValueError, match="encoder built for"):
        PathEncoder(len(out.lateral_u_m) + 1).encode(out, 0)


def test_motion_encoder_is_the_serialised_odometry(outputs: list[Any]) -> None:
    """platform/motion every period: MotionReference.encode gives the bytes rclpy gives for
    MotionReference.message (heave, drift and their backward-difference rates), NaN included."""
    from rclpy.serialization import serialize_message

    from drillstring_sim.node.motion import MotionReference

    built, encoded = MotionReference(0.01), MotionReference(0.01)
    for k, out in enumerate(outputs):
        t_ns = 1_797_355_682_972_000_123 + 10_000_000 * k
        assert encoded.encode(out, t_ns) == bytes(serialize_message(built.message(out, t_ns)))
    assert any(m != 0.0 for m in (outputs[-1].heave_m, outputs[-1].drift_x_m))
    odd = dataclasses.replace(outputs[-1], heave_m=math.nan, t_s=outputs[-1].t_s + 0.01)
    assert encoded.encode(odd, 0) == bytes(serialize_message(built.message(odd, 0)))


def test_card_schedule_and_rate_parameters() -> None:
    from drillstring_sim.node.params import ParamError, validate_params
    from drillstring_sim.node.state import card_due

    p = validate_params({"publish_rate_hz": 1000.0, "topics_rate_hz": 100.0})
    assert (p.topics_every, p.profile_every, p.markers_every) == (10, 100, 100)
    assert validate_params({"markers_rate_hz": 1.0}).markers_every == 100
    assert validate_params({}).topics_every == 1  # 0: every period
    due = [card_due(k, 10, 100) for k in range(200)]
    assert [k for k, (t, _) in enumerate(due) if t] == list(range(0, 200, 10))
    assert [k for k, (_, pr) in enumerate(due) if pr] == [0, 100]
    with pytest.raises(ParamError, match=r"'topics_rate_hz'.*above publish_rate_hz"):
        validate_params({"publish_rate_hz": 100.0, "topics_rate_hz": 200.0})
    with pytest.raises(ParamError, match=r"'publish_at'.*one of deadline, computed"):
        validate_params({"publish_at": "soon"})
    with pytest.raises(ParamError, match="'compact_state'"):
        validate_params({"compact_state": "yes"})
    with pytest.raises(ParamError, match="'topics_spread'"):
        validate_params({"topics_spread": "yes"})
    spread = validate_params(
        {"publish_rate_hz": 1000.0, "topics_rate_hz": 100.0, "topics_spread": True}
    )
    assert spread.topics_spread and spread.as_dict()["topics_spread"] is True
    assert validate_params({}).as_dict()["topics_spread"] is False


# -- a 1 kHz session ----------------------------------------------------------------------------


@pytest.mark.parametrize("every", [1, 2, 10, 17, 100])
def test_spread_card_schedule_publishes_each_topic_once_per_topics_period(
    every: int, outputs: list[Any]
) -> None:
    """topics_spread: every per-quantity topic once in each run of ``every`` periods, at a
    fixed phase, at most ceil(n / every) of them in one period; together: all in period 0."""
    from drillstring_sim.node.state import CardSchedule, card_messages, card_topic_names

    names = card_topic_names()
    assert len(names) == 21 and "seawater/lateral_profile" not in names
    spread = CardSchedule(every, 100, spread=True)
    together = CardSchedule(every, 100, spread=False)
    seen: dict[str, list[int]] = {n: [] for n in names}
    for k in range(3 * every):
        due, group, profile = spread.due(k)
        assert profile == (k % 100 == 0)
        if every == 1:
            assert group is None and due  # nothing to spread: as together
            group = frozenset(names)
        for n in group or ():
            seen[n].append(k)
        assert len(group or ()) <= math.ceil(len(names) / every)
        t_due, t_group, _ = together.due(k)
        assert t_group is None and t_due == (k % every == 0)
    for n, ks in seen.items():
        assert ks == [spread.phase(n) + every * j for j in range(3)], n
    phases = [spread.phase(n) for n in names]
    assert phases == sorted(phases)  # table order
    if every >= len(names):
        assert len(set(phases)) == len(names)  # one topic per period at most
    # the messages follow the schedule, in table order
    from drillstring_sim import topics as tp

    table = [t.name for t in tp.OUTPUT_TOPICS]
    out = outputs[-1]
    for k in range(every):
        got = [n for n, _ in card_messages(out, k, every, 100, 5, spread=True)]
        want = [n for n in names if every == 1 or spread.phase(n) == k]
        if k == 0:
            want.append("seawater/lateral_profile")
        assert sorted(got) == sorted(want)
        assert got == [n for n in table if n in got]  # table order


class _Counter:
    """Counts sim/state messages (arrival time, data) in the test process."""

    def __init__(self, context: Any) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile
        from std_msgs.msg import Float64MultiArray

        self.node = Node(f"state_counter_{time.monotonic_ns()}", context=context)
        self.lock = threading.Lock()
        self.msgs: list[tuple[float, Any]] = []
        self.node.create_subscription(
            Float64MultiArray, "sim/state", self._cb, QoSProfile(depth=5000)
        )
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _cb(self, msg: Any) -> None:
        with self.lock:
            self.msgs.append((time.monotonic(), list(msg.data[:2])))

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()


RT_DURATION_S = 2.0


def _khz_node(work: Path, ros_env: dict[str, str], duration_s: float, *params: str) -> Any:
    """sim_node at 1 kHz with compact_state and the topics at 100 Hz, recording into
    ``work/bags`` for ``duration_s``, plus ``params`` (``name:=value``)."""
    args = [
        "publish_rate_hz:=1000.0",
        "compact_state:=true",
        "topics_rate_hz:=100.0",
        *params,
        f"duration_s:={duration_s}",
        f"bag_dir:={work / 'bags'}",
        "status_period_s:=0.0",
        COARSE,
    ]
    return NodeProcess(["--ros-args", *(x for a in args for x in ("-p", a))], ros_env, work)


@pytest.fixture(scope="module")
def khz_session(
    tmp_path_factory: pytest.TempPathFactory, ros_env: dict[str, str], rclpy_context: Any
) -> Iterator[tuple[Path, list[tuple[float, Any]]]]:
    """A real-time 1 kHz session with compact_state, topics at 100 Hz, recorded."""
    work = tmp_path_factory.mktemp("khz")
    counter = _Counter(rclpy_context)
    node = _khz_node(work, ros_env, RT_DURATION_S)
    try:
        rc = node.proc.wait(90)
        assert rc == 0, node.output()
        time.sleep(0.3)
        bags = [p for p in (work / "bags").iterdir() if p.is_dir()]
        assert len(bags) == 1
        with counter.lock:
            received = list(counter.msgs)
        yield bags[0], received
    finally:
        counter.close()
        if node.proc.poll() is None:
            node.stop()


def test_khz_session_publishes_every_period_on_the_time_base(
    khz_session: tuple[Path, list[tuple[float, Any]]],
) -> None:
    from drillstring_sim.bag import read_bag
    from drillstring_sim.node.state import STATE_FIELDS

    bag, received = khz_session
    series = read_bag(bag)
    periods = round(RT_DURATION_S * 1000)
    state = series["/sim/state"]
    assert len(state) == periods
    assert len(series["/wob"]) == periods // 10
    assert len(series["/sim/step_inputs"]) == periods
    # the stamp in the message is the bag's log time, one period (1 ms) apart
    stamps = np.asarray(
        [int(m.data[0]) * 1_000_000_000 + int(m.data[1]) for m in state.messages], dtype=np.int64
    )
    assert np.array_equal(stamps, np.asarray(state.t_ns, dtype=np.int64))
    assert np.all(np.diff(stamps) == 1_000_000)
    assert state.messages[0].layout.dim[0].label == ",".join(STATE_FIELDS)
    # every per-quantity message equals the sim/state of the same stamp
    by_t = dict(zip(state.t_ns, state.messages, strict=True))
    i_wob, i_stroke = STATE_FIELDS.index("wob_n"), STATE_FIELDS.index("stroke_m")
    for t, msg in zip(series["/wob"].t_ns, series["/wob"].messages, strict=True):
        assert by_t[t].data[i_wob] == msg.data
    for t, msg in zip(
        series["/compensator/stroke"].t_ns, series["/compensator/stroke"].messages, strict=True
    ):
        assert by_t[t].data[i_stroke] == msg.data
    # a subscriber got them live, in order, about 1000 per wall second (count, loose bound),
    # from the first one it got on: a node that starts quickly publishes before discovery has
    # matched the subscriber (a volatile topic keeps nothing for late joiners)
    got = [int(s) * 1_000_000_000 + int(ns) for _, (s, ns) in received]
    assert got == sorted(got) and set(got) <= set(stamps.tolist())
    live = periods - stamps.tolist().index(got[0])
    assert live >= 500, f"the subscriber was matched only for the last {live} periods"
    assert len(received) >= 0.95 * live
    wall = received[-1][0] - received[0][0]
    assert len(received) / wall > 250.0, f"{len(received)} messages in {wall:.2f} s"


def test_khz_bag_resims_and_loads(khz_session: tuple[Path, list[tuple[float, Any]]]) -> None:
    from drillstring_sim.analysis.loader import load_record
    from drillstring_sim.node.resim import resimulate

    bag, _ = khz_session
    results, periods, failure = resimulate(bag)
    assert failure is None
    assert periods == round(RT_DURATION_S * 1000)
    by_topic = {r.topic: r for r in results}
    assert by_topic["sim/state"].compared == periods
    assert by_topic["wob"].compared == periods // 10
    for r in results:
        assert r.ok, r
    record = load_record(bag)
    assert len(record.wob_n) == periods // 10


SPREAD_DURATION_S = 1.0


@pytest.fixture(scope="module")
def khz_spread_bag(tmp_path_factory: pytest.TempPathFactory, ros_env: dict[str, str]) -> Path:
    """A real-time 1 kHz session with compact_state and the topics at 100 Hz, spread."""
    work = tmp_path_factory.mktemp("khz_spread")
    node = _khz_node(work, ros_env, SPREAD_DURATION_S, "topics_spread:=true")
    try:
        rc = node.proc.wait(90)
        assert rc == 0, node.output()
    finally:
        if node.proc.poll() is None:
            node.stop()
    bags = [p for p in (work / "bags").iterdir() if p.is_dir()]
    assert len(bags) == 1
    return bags[0]


def test_spread_topics_keep_their_rate_at_their_phase_and_resim(khz_spread_bag: Path) -> None:
    """topics_spread: each per-quantity topic every 10 periods (10 ms of log time apart), at the
    phase of the schedule, with the values of sim/state at its stamp; resim repeats it."""
    from drillstring_sim.bag import read_bag
    from drillstring_sim.node.resim import resimulate
    from drillstring_sim.node.state import STATE_FIELDS, CardSchedule, card_topic_names

    series = read_bag(khz_spread_bag)
    periods = round(SPREAD_DURATION_S * 1000)
    state = series["/sim/state"]
    assert len(state) == periods
    t0 = int(state.t_ns[0])
    schedule = CardSchedule(10, 100, spread=True)
    phases = set()
    for name in card_topic_names():
        t = np.asarray(series["/" + name].t_ns, dtype=np.int64)
        assert len(t) == periods // 10, name
        assert np.all(np.diff(t) == 10_000_000), name
        assert (t[0] - t0) // 1_000_000 == schedule.phase(name), name
        phases.add(schedule.phase(name))
    assert phases == set(range(10))
    by_t = dict(zip(state.t_ns, state.messages, strict=True))
    for name, field in (("wob", "wob_n"), ("compensator/stroke", "stroke_m")):
        i = STATE_FIELDS.index(field)
        for t, msg in zip(series["/" + name].t_ns, series["/" + name].messages, strict=True):
            assert by_t[t].data[i] == msg.data, name
    results, done, failure = resimulate(khz_spread_bag)
    assert failure is None and done == periods
    for r in results:
        assert r.ok, r
    assert {r.topic: r.compared for r in results}["top/wrench"] == periods // 10


# -- bench --node --json --------------------------------------------------------------------------


@pytest.mark.slow
def test_bench_node_json_at_1khz(capsys: pytest.CaptureFixture[str]) -> None:
    import argparse

    from drillstring_sim.bench import cli as bench

    parser = argparse.ArgumentParser()
    bench.register(parser.add_subparsers())
    args = parser.parse_args(
        [
            "bench",
            "--node",
            "--duration",
            "3",
            "--rate",
            "1000",
            "--compact",
            "--topics-rate",
            "100",
            "--publish-at",
            "computed",
            "--input-stream",
            "500",
            "--set",
            "numerics.element_length_m=50",
            "--json",
        ]
    )
    assert args.func(args) == 0
    res = json.loads(capsys.readouterr().out)
    # a controller's stream of platform/heave from a third process through the window
    assert res["input_stream_hz"] == 500.0 and res["input_stream_sent"] > 300
    for key in (
        "jitter_median_ms",
        "jitter_p99_ms",
        "jitter_max_ms",
        "command_latency_median_ms",
        "command_latency_p99_ms",
        "command_latency_median_periods",
        "command_latency_p99_periods",
        "real_time_factor",
        "overruns",
        "cpu_fraction",
    ):
        assert isinstance(res[key], (int, float)), key
    assert res["publish_rate_hz"] == 1000.0 and res["publish_at"] == "computed"
    assert res["measured_topic"] == "sim/state"
    # at the DDS reception: the same messages, before the probe's executor took them
    for key in ("jitter_rx_p99_ms", "command_latency_rx_median_ms", "command_latency_rx_p99_ms"):
        assert math.isfinite(res[key]), key
    assert 0.0 < res["command_latency_rx_median_ms"] <= res["command_latency_median_ms"]
    assert res["wob_messages"] > 1000  # sim/state arrivals in the 3 s window
    assert res["command_latency_n"] > 0
    # commands are timed only from a steady applied speed (the node's input shaping reaches a
    # sample within inputs.hold_max_s, which the benchmark shortens)
    assert "inputs.hold_max_s=0.02" in res["overrides"]
    assert res["command_latency_n"] >= 10
    assert res["command_unsettled"] <= res["command_steps"] // 10
    assert res["command_no_effect"] <= res["command_steps"] // 10
    assert 0.0 <= res["jitter_median_ms"] <= res["jitter_p99_ms"] <= res["jitter_max_ms"]
