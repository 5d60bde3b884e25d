"""The node's per-period output schedule and its fast encoders (issue 11, node loop).

``sim/state`` (parameter ``compact_state``) is one ``std_msgs/msg/Float64MultiArray`` per
output period carrying every scalar output of the period, with the fields named in the label of
its single layout dimension (:data:`STATE_FIELDS`, comma-separated) and the stamp in its first
two values (``stamp_sec``, ``stamp_nanosec``: integers, exact in float64). Float64MultiArray is
the standard type that ``ros2 topic echo``, rqt_plot and PlotJuggler read and plot
(``/sim/state/data[2]``) without a custom package; common_interfaces has no stamped array of
named doubles (``sensor_msgs/JointState`` is taken by ``joint_states`` and would mean joints,
``diagnostic_msgs/KeyValue`` carries strings). The layout is the one of ``sim/applied_inputs``.

The design-card topics (``wob``, ..., ``joint_states``, the wrenches, ``sim/applied_inputs``)
follow at ``topics_rate_hz`` (every ``topics_every`` periods) and the lateral profile at
``profile_rate_hz``: :func:`card_messages` is the one schedule, used by the live node and by
``resim``.

Speed: at 1 kHz the node spends its period budget on the model, so what it publishes every
period is serialised without building a message: :class:`ArrayEncoder` serialises the
message once (CDR, by rclpy) at construction and then only replaces the trailing float64 data,
:class:`ClockEncoder` the two stamp fields of ``/clock``; both check their layout against
rclpy's serialiser when built and refuse to work on one they do not recognise.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

STATE_TOPIC = "sim/state"
STATE_MSG_TYPE = "std_msgs/msg/Float64MultiArray"

# (field name, StepOutputs attribute, sign at the REP-103 boundary as on the scalar topics);
# the stamp fields come first and are filled from the stamp, not from an attribute
_STATE_ATTRS: tuple[tuple[str, str, float], ...] = (
    ("model_t_s", "t_s", 1.0),
    ("wob_n", "wob_n", 1.0),
    ("bit_speed_rad_s", "bit_speed_rad_s", 1.0),
    ("bit_torque_nm", "bit_torque_nm", 1.0),
    ("bit_twist_rad", "bit_twist_rad", 1.0),
    ("bit_angle_rad", "bit_angle_rad", 1.0),
    ("top_tension_n", "top_tension_n", 1.0),
    ("top_torque_nm", "top_torque_nm", 1.0),
    ("top_displacement_up_m", "top_displacement_m", -1.0),
    ("top_speed_rad_s", "rotary_speed_rad_s", 1.0),
    ("stroke_m", "stroke_m", 1.0),
    ("monitor_speed_rad_s", "monitor_speed_rad_s", 1.0),
    ("monitor_twist_rad", "monitor_twist_rad", 1.0),
    ("heave_m", "heave_m", 1.0),
    ("drift_x_m", "drift_x_m", 1.0),
    ("drift_y_m", "drift_y_m", 1.0),
    ("rotary_speed_cmd_rad_s", "rotary_speed_cmd_rad_s", 1.0),
    ("compensator_force_cmd_n", "compensator_force_cmd_n", 1.0),
    ("mid_seawater_x_m", "mid_seawater_u_m", 1.0),
    ("mid_seawater_y_m", "mid_seawater_v_m", -1.0),
    ("contact_nodes", "contact_nodes", 1.0),
    ("contact_force_max_n", "contact_force_max_n", 1.0),
    ("wall_torque_nm", "wall_torque_nm", 1.0),
    ("stick", "stick", 1.0),
    ("bounce", "bounce", 1.0),
    ("reverse", "reverse", 1.0),
    ("stroke_limit_hit", "stroke_limit_hit", 1.0),
    ("newton_iterations_max", "newton_iterations_max", 1.0),
    ("step_subdivisions", "step_subdivisions", 1.0),
    ("inputs_slew_limited", "inputs_limited", 1.0),
)
STATE_FIELDS: tuple[str, ...] = ("stamp_sec", "stamp_nanosec", *(a[0] for a in _STATE_ATTRS))
STATE_INDEX: dict[str, int] = {name: i for i, name in enumerate(STATE_FIELDS)}


def state_values(out: Any, stamp_ns: int, into: np.ndarray | None = None) -> np.ndarray:
    """The ``sim/state`` values of one period (``out``: StepOutputs), flags as 0.0 / 1.0."""
    values = np.empty(len(STATE_FIELDS)) if into is None else into
    values[0] = stamp_ns // 1_000_000_000
    values[1] = stamp_ns % 1_000_000_000
    for i, (_, attr, sign) in enumerate(_STATE_ATTRS, start=2):
        values[i] = sign * float(getattr(out, attr))
    return values


def float64_array_message(values: Sequence[float], label: str | None) -> Any:
    """A ``Float64MultiArray`` of ``values``; ``label``: one layout dimension so named (None:
    an empty layout, as ``sim/step_inputs``)."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    if label is not None:
        n = len(values)
        msg.layout.dim = [MultiArrayDimension(label=label, size=n, stride=n)]
    msg.data = [float(v) for v in values]
    return msg


def state_message(out: Any, stamp_ns: int) -> Any:
    """The ``sim/state`` message of one period (what :class:`ArrayEncoder` serialises)."""
    return float64_array_message(state_values(out, stamp_ns), ",".join(STATE_FIELDS))


class EncoderError(RuntimeError):
    """rclpy's serialisation of a message is not laid out as the encoder expects."""


class ArrayEncoder:
    """Serialised ``Float64MultiArray`` of ``n`` values with a fixed layout, built fast.

    The CDR bytes of the message are its layout, the sequence length and (8-aligned) the
    doubles, last. The constant head is serialised once by rclpy; :meth:`encode` appends the
    values' bytes (little-endian, as the head's encapsulation says). Equal, field for field, to
    ``serialize_message(float64_array_message(values, label))`` (checked at construction).
    """

    def __init__(self, n: int, label: str | None = None) -> None:
        from rclpy.serialization import serialize_message

        self.n = int(n)
        self.label = label
        probe = np.arange(self.n, dtype="<f8") + 0.5
        data = serialize_message(float64_array_message(probe, label))
        tail = probe.tobytes()
        if data[:2] != b"\x00\x01" or not data.endswith(tail):  # CDR little-endian, data last
            raise EncoderError(
                "rclpy serialises std_msgs/Float64MultiArray differently than expected"
            )
        self._head = data[: len(data) - len(tail)]
        self._values = np.zeros(self.n, dtype="<f8")

    @property
    def values(self) -> np.ndarray:
        """The buffer :meth:`encode_buffer` serialises (fill it in place)."""
        return self._values

    def encode_buffer(self) -> bytes:
        """The serialised message of the current :attr:`values`."""
        return self._head + self._values.tobytes()

    def encode(self, values: Sequence[float] | np.ndarray) -> bytes:
        """The serialised message of ``values`` (length ``n``)."""
        self._values[:] = values
        return self._head + self._values.tobytes()


class StateEncoder(ArrayEncoder):
    """Serialised ``sim/state`` of a period, without building the message."""

    def __init__(self) -> None:
        super().__init__(len(STATE_FIELDS), ",".join(STATE_FIELDS))

    def encode_state(self, out: Any, stamp_ns: int) -> bytes:
        """The serialised ``sim/state`` of ``out`` stamped ``stamp_ns``."""
        state_values(out, stamp_ns, into=self._values)
        return self.encode_buffer()


class ClockEncoder:
    """Serialised ``rosgraph_msgs/Clock`` of a time in ns: the CDR head and two integers."""

    def __init__(self) -> None:
        from rclpy.serialization import serialize_message
        from rosgraph_msgs.msg import Clock

        from drillstring_sim.topics import stamp_from_ns

        t_ns = 1_234_567_890_987_654_321
        data = serialize_message(Clock(clock=stamp_from_ns(t_ns)))
        self._head = data[:4]
        if self._head[:2] != b"\x00\x01" or data != self.encode(t_ns):
            raise EncoderError("rclpy serialises rosgraph_msgs/Clock differently than expected")

    def encode(self, t_ns: int) -> bytes:
        """The serialised /clock of ``t_ns`` (>= 0)."""
        return self._head + struct.pack("<iI", t_ns // 1_000_000_000, t_ns % 1_000_000_000)


# -- the schedule of the design-card topics ----------------------------------------------------


def card_messages(
    out: Any, k: int, topics_every: int, profile_every: int, stamp_ns: int | None
) -> list[tuple[str, Any]]:
    """The table's output messages due in period ``k`` (0-based): the per-quantity topics every
    ``topics_every`` periods, ``seawater/lateral_profile`` every ``profile_every``."""
    from drillstring_sim import topics as tp

    with_profile = k % profile_every == 0
    if k % topics_every == 0:
        return tp.outputs_to_messages(out, include_profile=with_profile, stamp_ns=stamp_ns)
    if with_profile:
        return [("seawater/lateral_profile", tp.lateral_profile_message(out, stamp_ns))]
    return []
