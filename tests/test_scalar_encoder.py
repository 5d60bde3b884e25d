"""node/state.py ScalarEncoder: the table's Float64 and Bool topics serialised without building
the messages, equal field for field (Float64: byte for byte) to topics.outputs_to_messages."""

from __future__ import annotations

import dataclasses
import math

import pytest

pytestmark = pytest.mark.timeout(300)


def test_scalar_topics_equal_rclpys_serialisation() -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Bool, Float64

    from drillstring_sim import config as config_mod
    from drillstring_sim import topics as tp
    from drillstring_sim.model import Simulator
    from drillstring_sim.node.state import ScalarEncoder

    sim = Simulator(config_mod.load_config(None, ["numerics.element_length_m=100"]))
    out = sim.advance(None)
    enc = ScalarEncoder()
    # every Float64 / Bool output of the table, and nothing else
    scalar_topics = {
        t.name
        for t in tp.OUTPUT_TOPICS
        if t.msg_type in ("std_msgs/msg/Float64", "std_msgs/msg/Bool")
    }
    assert enc.names == scalar_topics
    # a period's values, and edge values of the float topics (signed zero, inf, NaN)
    cases = [out]
    for value in (-0.0, math.inf, -math.inf, math.nan, 1e-310):
        cases.append(dataclasses.replace(out, wob_n=value, top_displacement_m=value))
    cases.append(dataclasses.replace(out, stick=not out.stick, bounce=True, reverse=False))
    for case in cases:
        expected = dict(tp.outputs_to_messages(case, include_profile=False, only=enc.names))
        assert set(expected) == enc.names
        for name, msg in expected.items():
            data = enc.encode(case, name)
            cls = Float64 if isinstance(msg, Float64) else Bool
            back = deserialize_message(data, cls)
            if cls is Float64:
                assert data == serialize_message(msg), name  # the same bytes
                assert math.copysign(1.0, back.data) == math.copysign(1.0, msg.data) or (
                    math.isnan(msg.data)
                )
            assert (back.data == msg.data) or (math.isnan(back.data) and math.isnan(msg.data))


def test_joint_states_equal_rclpys_message_field_for_field() -> None:
    """node/state.py JointStateEncoder: the bytes deserialise to topics.joint_state_message's
    message, every double bit for bit (NaN, signed zero, inf), the stamp and the names; the
    length is rclpy's and the padding is zeros (the same bytes in every run)."""
    import struct

    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from drillstring_sim import config as config_mod
    from drillstring_sim import topics as tp
    from drillstring_sim.model import Simulator
    from drillstring_sim.node.state import JointStateEncoder

    sim = Simulator(config_mod.load_config(None, ["numerics.element_length_m=100"]))
    outs = [sim.advance(None) for _ in range(2)]
    enc = JointStateEncoder()
    cases = [*outs]
    for value in (-0.0, math.inf, math.nan, 1e-310):
        cases.append(
            dataclasses.replace(
                outs[-1], bit_speed_rad_s=value, top_tension_n=value, stroke_m=value
            )
        )
    for k, case in enumerate(cases):
        t_ns = 1_000_000_000 * k + 999_999_999
        data = enc.encode(case, t_ns)
        msg = tp.joint_state_message(case, t_ns)
        assert len(data) == len(serialize_message(msg))
        assert data == enc.encode(case, t_ns)  # no uninitialised bytes
        back = deserialize_message(data, JointState)
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == (
            msg.header.stamp.sec,
            msg.header.stamp.nanosec,
        )
        assert back.header.frame_id == msg.header.frame_id == ""
        assert list(back.name) == list(msg.name) == list(tp.JOINT_NAMES)
        for field in ("position", "velocity", "effort"):
            got, want = list(getattr(back, field)), list(getattr(msg, field))
            n = len(want)
            assert struct.pack(f"<{n}d", *got) == struct.pack(f"<{n}d", *want), (k, field)
