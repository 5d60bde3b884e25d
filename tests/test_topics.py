"""Topic table and StepOutputs / StepInputs <-> ROS message conversion (drillstring_sim.topics)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Bool, Float64

from drillstring_sim import topics
from drillstring_sim.bag import msgdefs


@dataclass
class FakeOutputs:
    """A StepOutputs look-alike with distinct values in every field."""

    t_s: float = 12.34
    wob_n: float = 81234.5
    bit_torque_nm: float = 5432.1
    bit_angle_rad: float = 55.5
    bit_speed_rad_s: float = 4.25
    bit_twist_rad: float = -1.75
    top_tension_n: float = 1.2e6
    top_torque_nm: float = 15000.0
    top_displacement_m: float = 0.3  # model z-down: 0.3 m downward
    stroke_m: float = -0.12
    heave_m: float = 0.45
    drift_x_m: float = 21.0
    drift_y_m: float = -3.5
    rotary_speed_cmd_rad_s: float = 5.0
    compensator_force_cmd_n: float = 1000.0
    rotary_speed_rad_s: float = 4.99
    lateral_z_m: np.ndarray = field(default_factory=lambda: np.array([0.0, 600.0, 1200.0]))
    lateral_u_m: np.ndarray = field(default_factory=lambda: np.array([0.0, 2.5, 0.1]))
    lateral_v_m: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.7, -0.2]))
    mid_seawater_u_m: float = 2.5
    mid_seawater_v_m: float = 0.7
    mid_seawater_u_speed_m_s: float = 0.01
    monitor_speed_rad_s: float = 4.8
    monitor_twist_rad: float = -0.9
    contact_nodes: int = 3
    contact_force_max_n: float = 250.0
    wall_torque_nm: float = 120.0
    stick: bool = True
    bounce: bool = False
    reverse: bool = False
    stroke_limit_hit: bool = False
    newton_iterations_max: int = 4
    newton_iterations_mean: float = 2.5
    steps: int = 10
    inputs_limited: int = 2
    inputs_limited_total: int = 7
    step_subdivisions: int = 1
    warnings: tuple[str, ...] = ()
    hole_lateral_max_m: float = 0.09
    hole_lateral_max_depth_m: float = 2400.0
    rop_m_s: float = 0.0081
    depth_of_cut_m: float = 0.0103
    mse_pa: float = 5.1e7
    bit_depth_m: float = 2651.81
    hole_depth_m: float = 2651.806
    block_position_m: float = 27.5
    block_velocity_m_s: float = -0.0081
    block_velocity_cmd_m_s: float = -0.008
    block_end_stop: bool = False


def test_table_matches_architecture() -> None:
    expected = {
        "wob": "std_msgs/msg/Float64",
        "bit/speed": "std_msgs/msg/Float64",
        "bit/torque": "std_msgs/msg/Float64",
        "bit/twist": "std_msgs/msg/Float64",
        "bit/stick": "std_msgs/msg/Bool",
        "bit/bounce": "std_msgs/msg/Bool",
        "bit/reverse": "std_msgs/msg/Bool",
        "top/tension": "std_msgs/msg/Float64",
        "top/torque": "std_msgs/msg/Float64",
        "top/displacement": "std_msgs/msg/Float64",
        "compensator/stroke": "std_msgs/msg/Float64",
        "seawater/lateral_profile": "nav_msgs/msg/Path",
        "string/monitor_speed": "std_msgs/msg/Float64",
        "string/monitor_twist": "std_msgs/msg/Float64",
        "drilling/rop": "std_msgs/msg/Float64",
        "drilling/bit_depth": "std_msgs/msg/Float64",
        "drilling/hole_depth": "std_msgs/msg/Float64",
        "drilling/mse": "std_msgs/msg/Float64",
        "sim/applied_inputs": "std_msgs/msg/Float64MultiArray",
        "joint_states": "sensor_msgs/msg/JointState",
        "bit/wrench": "geometry_msgs/msg/WrenchStamped",
        "top/wrench": "geometry_msgs/msg/WrenchStamped",
        "platform/heave": "std_msgs/msg/Float64",
        "platform/drift": "geometry_msgs/msg/Vector3",
        "rotary_speed_cmd": "std_msgs/msg/Float64",
        "compensator/force_cmd": "std_msgs/msg/Float64",
        "drawworks/block_velocity_cmd": "std_msgs/msg/Float64",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
        "/clock": "rosgraph_msgs/msg/Clock",
    }
    assert {t.name: t.msg_type for t in topics.TOPICS} == expected
    assert {t.name for t in topics.INPUT_TOPICS} == {
        "platform/heave",
        "platform/drift",
        "rotary_speed_cmd",
        "compensator/force_cmd",
        "drawworks/block_velocity_cmd",
    }
    assert topics.topic("seawater/lateral_profile").rate_hz == 10.0
    assert topics.topic("seawater/lateral_profile").frame == "sea_level"
    for spec in topics.TOPICS:
        # every type resolves to an rclpy class and an installed .msg definition
        assert spec.msg_class is msgdefs.get_message_class(spec.msg_type)
        assert msgdefs.ros2msg_schema(spec.msg_type)
        assert spec.unit
    with pytest.raises(KeyError, match="no/such"):
        topics.topic("no/such")


def test_resolved_names() -> None:
    assert topics.topic("wob").resolved() == "/wob"
    assert topics.topic("bit/speed").resolved("/rig1") == "/rig1/bit/speed"
    assert topics.topic("/diagnostics").resolved("/rig1") == "/diagnostics"


def test_qos_rclpy_and_rosbag2_yaml() -> None:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    clock = topics.topic("/clock").qos
    profile = clock.to_rclpy()
    assert profile.depth == 1
    assert profile.reliability == ReliabilityPolicy.BEST_EFFORT
    assert profile.durability == DurabilityPolicy.VOLATILE
    parsed = yaml.safe_load(topics.topic("wob").qos.rosbag2_yaml())
    assert parsed[0]["reliability"] == "reliable"
    assert parsed[0]["history"] == "keep_last"
    assert parsed[0]["depth"] == topics.topic("wob").qos.depth
    assert parsed[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}


def _by_name(pairs: list[tuple[str, object]]) -> dict[str, object]:
    names = [n for n, _ in pairs]
    assert len(names) == len(set(names))
    return dict(pairs)


def test_outputs_to_messages_values_and_signs() -> None:
    out = FakeOutputs()
    msgs = _by_name(topics.outputs_to_messages(out, include_profile=True))
    assert set(msgs) == {t.name for t in topics.OUTPUT_TOPICS} - {"/diagnostics", "/clock"}
    assert msgs["wob"].data == out.wob_n
    assert msgs["bit/speed"].data == out.bit_speed_rad_s
    assert msgs["bit/torque"].data == out.bit_torque_nm
    assert msgs["bit/twist"].data == out.bit_twist_rad
    assert msgs["top/tension"].data == out.top_tension_n
    assert msgs["top/torque"].data == out.top_torque_nm
    # REP-103: up positive, the model's top displacement is z-down
    assert msgs["top/displacement"].data == -0.3
    assert msgs["compensator/stroke"].data == out.stroke_m
    assert msgs["string/monitor_speed"].data == out.monitor_speed_rad_s
    # drilling: as the model gives them (depths down from the rig floor, as drillers read them)
    assert msgs["drilling/rop"].data == out.rop_m_s
    assert msgs["drilling/bit_depth"].data == out.bit_depth_m
    assert msgs["drilling/hole_depth"].data == out.hole_depth_m
    assert msgs["drilling/mse"].data == out.mse_pa
    assert isinstance(msgs["bit/stick"], Bool) and msgs["bit/stick"].data is True
    assert msgs["bit/bounce"].data is False
    applied = topics.parse_applied_inputs(msgs["sim/applied_inputs"])
    assert applied == {
        "t_s": 12.34,
        "heave_m": 0.45,
        "drift_x_m": 21.0,
        "drift_y_m": -3.5,
        "rotary_speed_rad_s": 5.0,
        "compensator_force_n": 1000.0,
        "block_velocity_m_s": -0.008,
    }
    assert msgs["sim/applied_inputs"].layout.dim[0].size == 7
    # a bag recorded before the drawworks: six values
    old = msgs["sim/applied_inputs"]
    old.data = list(old.data)[:6]
    assert "block_velocity_m_s" not in topics.parse_applied_inputs(old)
    without = _by_name(topics.outputs_to_messages(out, include_profile=False))
    assert "seawater/lateral_profile" not in without
    assert set(msgs) - set(without) == {"seawater/lateral_profile"}


def test_lateral_profile_rep103() -> None:
    out = FakeOutputs()
    path = topics.lateral_profile_message(out)
    assert path.header.frame_id == "sea_level"
    assert (path.header.stamp.sec, path.header.stamp.nanosec) == (12, 340_000_000)
    assert len(path.poses) == 3
    mid = path.poses[1]
    assert mid.header.frame_id == "sea_level"
    assert mid.pose.position.x == 2.5  # x = u
    assert mid.pose.position.y == -0.7  # y = -v
    assert mid.pose.position.z == -600.0  # z = -depth (up positive)
    assert mid.pose.orientation.w == 1.0
    assert path.poses[2].pose.position.y == pytest.approx(0.2)
    # serialises and comes back equal
    back = deserialize_message(serialize_message(path), type(path))
    assert back.poses[1].pose.position.z == -600.0
    bad = FakeOutputs(lateral_u_m=np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="differ in length"):
        topics.lateral_profile_message(bad)


def test_stamped_outputs_one_sample_frames_and_signs() -> None:
    out = FakeOutputs()
    stamp_ns = 1_700_000_000_123_456_789
    msgs = _by_name(topics.outputs_to_messages(out, include_profile=True, stamp_ns=stamp_ns))
    for name in ("joint_states", "bit/wrench", "top/wrench", "seawater/lateral_profile"):
        st = msgs[name].header.stamp
        assert (st.sec, st.nanosec) == (1_700_000_000, 123_456_789), name
    assert msgs["sim/applied_inputs"].data[0] == stamp_ns * 1e-9
    js = msgs["joint_states"]
    assert list(js.name) == ["top_drive", "bit", "compensator", "monitor_point", "block"]
    # the block: height in its travel range, velocity up positive, the hook load it carries
    assert (js.position[4], js.velocity[4]) == (out.block_position_m, out.block_velocity_m_s)
    assert js.effort[4] == out.top_tension_n
    top_angle = out.bit_angle_rad - out.bit_twist_rad
    assert list(js.position)[:3] == [top_angle, out.bit_angle_rad, out.stroke_m]
    assert js.position[3] == top_angle + out.monitor_twist_rad
    assert js.velocity[0] == out.rotary_speed_rad_s and js.velocity[1] == out.bit_speed_rad_s
    assert math.isnan(js.velocity[2]) and math.isnan(js.effort[3])
    assert list(js.effort)[:3] == [out.top_torque_nm, out.bit_torque_nm, out.top_tension_n]
    bit = msgs["bit/wrench"]
    assert bit.header.frame_id == "bit"
    assert (bit.wrench.force.z, bit.wrench.torque.z) == (out.wob_n, out.bit_torque_nm)
    top = msgs["top/wrench"]
    assert top.header.frame_id == "rig_floor"
    # REP-103 z up: the drive torque (clockwise seen from above) is negative about z
    assert (top.wrench.force.z, top.wrench.torque.z) == (out.top_tension_n, -out.top_torque_nm)
    # without stamp_ns: the model time
    plain = _by_name(topics.outputs_to_messages(out, include_profile=False))
    st = plain["joint_states"].header.stamp
    assert (st.sec, st.nanosec) == (12, 340_000_000)


def test_stamp_and_time_ns() -> None:
    t = topics.stamp(1.5)
    assert (t.sec, t.nanosec) == (1, 500_000_000)
    assert topics.time_ns(0.01) == 10_000_000
    assert topics.time_ns(240.0) == 240 * 10**9
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match="time"):
            topics.stamp(bad)


def test_inputs_to_messages_roundtrip_through_parse() -> None:
    inputs = SimpleNamespace(
        heave_m=1.5,
        drift_x_m=30.0,
        drift_y_m=-4.0,
        rotary_speed_rad_s=6.0,
        compensator_force_n=-2000.0,
        block_velocity_m_s=-0.25,
    )
    msgs = _by_name(topics.inputs_to_messages(inputs))
    assert set(msgs) == {t.name for t in topics.INPUT_TOPICS}
    assert isinstance(msgs["platform/drift"], Vector3)
    merged: dict[str, float] = {}
    for name, msg in msgs.items():
        merged.update(topics.parse_input(name, msg))
    assert merged == {
        "heave_m": 1.5,
        "drift_x_m": 30.0,
        "drift_y_m": -4.0,
        "rotary_speed_rad_s": 6.0,
        "compensator_force_n": -2000.0,
        "block_velocity_m_s": -0.25,
    }
    partial = SimpleNamespace(
        heave_m=None,
        drift_x_m=None,
        drift_y_m=None,
        rotary_speed_rad_s=3.0,
        compensator_force_n=None,
    )
    assert [n for n, _ in topics.inputs_to_messages(partial)] == ["rotary_speed_cmd"]
    with pytest.raises(ValueError, match="drift_y_m"):
        topics.inputs_to_messages(SimpleNamespace(drift_x_m=1.0, drift_y_m=None))


def test_applied_inputs_to_messages() -> None:
    msgs = _by_name(topics.applied_inputs_to_messages(FakeOutputs()))
    assert msgs["platform/heave"].data == 0.45
    assert (msgs["platform/drift"].x, msgs["platform/drift"].y) == (21.0, -3.5)
    assert msgs["rotary_speed_cmd"].data == 5.0
    assert msgs["compensator/force_cmd"].data == 1000.0
    assert msgs["drawworks/block_velocity_cmd"].data == -0.008


@pytest.mark.parametrize(
    ("name", "msg", "reason"),
    [
        ("platform/heave", Float64(data=math.nan), "not finite"),
        ("platform/heave", Float64(data=math.inf), "not finite"),
        ("platform/heave", Float64(data=20.5), "outside"),
        ("platform/drift", Vector3(x=0.0, y=-501.0, z=0.0), "drift y"),
        ("platform/drift", Vector3(x=math.nan, y=0.0, z=0.0), "drift x"),
        ("rotary_speed_cmd", Float64(data=-50.01), "rotary speed"),
        ("compensator/force_cmd", Float64(data=5.1e6), "compensator force"),
        ("rotary_speed_cmd", Vector3(), "expected std_msgs/Float64"),
        ("drawworks/block_velocity_cmd", Float64(data=math.nan), "not finite"),
        ("drawworks/block_velocity_cmd", Float64(data=-1e9), "block velocity -1e+09 m/s"),
        ("drawworks/block_velocity_cmd", Float64(data=1.01), "outside [-1, 1] m/s"),
        ("drawworks/block_velocity_cmd", Bool(data=True), "expected std_msgs/Float64"),
        ("drawworks/block_velocity_cmd", Vector3(x=0.1), "expected std_msgs/Float64"),
        ("bit/speed", Float64(data=1.0), "not an input topic"),
    ],
)
def test_parse_input_rejects(name: str, msg: object, reason: str) -> None:
    with pytest.raises(topics.InputRejected, match=re.escape(reason)) as info:
        topics.parse_input(name, msg)
    assert reason in info.value.reason
    assert info.value.topic == name


def test_parse_input_accepts_limits_and_namespaces() -> None:
    assert topics.parse_input("/rig1/platform/heave", Float64(data=-3.0)) == {"heave_m": -3.0}
    assert topics.parse_input("rotary_speed_cmd", Float64(data=25.0)) == {
        "rotary_speed_rad_s": 25.0
    }
    # z of the drift vector is ignored, even when it is not finite
    assert topics.parse_input("platform/drift", Vector3(x=120.0, y=0.0, z=math.nan)) == {
        "drift_x_m": 120.0,
        "drift_y_m": 0.0,
    }
    # the physical ranges of the default configuration (config inputs.*, issue 9)
    assert topics.HEAVE_LIMIT_M == 3.0
    assert topics.DRIFT_LIMIT_M == 120.0  # 0.1 x 1200 m water depth
    assert topics.ROTARY_SPEED_LIMIT_RAD_S == 25.0
    assert topics.COMPENSATOR_FORCE_LIMIT_N == 5.0e5
    assert topics.BLOCK_VELOCITY_LIMIT_M_S == 1.0  # drawworks.speed_limit_m_s
    assert topics.parse_input("/rig1/drawworks/block_velocity_cmd", Float64(data=-1.0)) == {
        "block_velocity_m_s": -1.0
    }


def test_parse_input_physical_ranges_from_the_model() -> None:
    """The (500, 500) m drift of issue 9 is refused with the key, value and range; a
    configuration's own ranges (Simulator.input_limits.range_abs) can be passed."""
    with pytest.raises(topics.InputRejected) as info:
        topics.parse_input("platform/drift", Vector3(x=500.0, y=500.0, z=0.0))
    assert "drift x 500 m is outside [-120, 120] m" in info.value.reason
    from drillstring_sim.config import load_config
    from drillstring_sim.model.inputs import InputLimits

    cfg = load_config(None, ["well.water_depth_m=300", "platform.drift.mean_m=10"])
    limits = InputLimits.from_config(cfg).range_abs
    with pytest.raises(topics.InputRejected, match=r"outside \[-30, 30\] m"):
        topics.parse_input("platform/drift", Vector3(x=40.0, y=0.0, z=0.0), limits)
    with pytest.raises(topics.InputRejected, match="compensator force -5e\\+06 N"):
        topics.parse_input("compensator/force_cmd", Float64(data=-5e6))


def test_validate_inputs() -> None:
    assert topics.validate_inputs({"heave_m": 1.0, "drift_x_m": None}) == {"heave_m": 1.0}
    with pytest.raises(topics.InputRejected, match="compensator_force_n"):
        topics.validate_inputs({"compensator_force_n": -6e6})
    with pytest.raises(topics.InputRejected, match="unknown StepInputs field"):
        topics.validate_inputs({"heave": 1.0})
    assert topics.validate_inputs({"block_velocity_m_s": -0.5}) == {"block_velocity_m_s": -0.5}
    with pytest.raises(topics.InputRejected, match="block_velocity_m_s"):
        topics.validate_inputs({"block_velocity_m_s": math.nan})


def test_diagnostics_and_clock() -> None:
    diag = topics.diagnostics_message(FakeOutputs(), real_time_factor=3.25)
    status = diag.status[0]
    assert status.level == DiagnosticStatus.OK
    values = {kv.key: kv.value for kv in status.values}
    assert values["newton_iterations_max"] == "4"
    assert values["contact_nodes"] == "3"
    assert values["real_time_factor"] == "3.250"
    assert (diag.header.stamp.sec, diag.header.stamp.nanosec) == (12, 340_000_000)
    warn = topics.diagnostics_message(FakeOutputs(stroke_limit_hit=True))
    assert warn.status[0].level == DiagnosticStatus.WARN
    assert "stroke limit" in warn.status[0].message
    assert values["inputs_slew_limited"] == "2" and values["inputs_slew_limited_total"] == "7"
    assert values["step_subdivisions"] == "1" and values["model_warnings"] == "0"
    model_warn = topics.diagnostics_message(FakeOutputs(warnings=("input heave_m = 5 m ...",)))
    assert model_warn.status[0].level == DiagnosticStatus.WARN
    assert "input heave_m = 5 m" in model_warn.status[0].message
    clock = topics.clock_message(2.25)
    assert (clock.clock.sec, clock.clock.nanosec) == (2, 250_000_000)
