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
follow at ``topics_rate_hz`` (every ``topics_every`` periods; with ``topics_spread`` in turns
over those periods) and the lateral profile at ``profile_rate_hz``: :class:`CardSchedule` is
the one schedule, used by the live node and (through :func:`card_messages`) by ``resim``.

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
PROFILE_TOPIC = "seawater/lateral_profile"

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
    # drilling (issue 19), as on drilling/* and the block joint of joint_states
    ("rop_m_s", "rop_m_s", 1.0),
    ("depth_of_cut_m", "depth_of_cut_m", 1.0),
    ("mse_pa", "mse_pa", 1.0),
    ("bit_depth_m", "bit_depth_m", 1.0),
    ("hole_depth_m", "hole_depth_m", 1.0),
    ("block_position_m", "block_position_m", 1.0),
    ("block_velocity_m_s", "block_velocity_m_s", 1.0),
    ("block_velocity_cmd_m_s", "block_velocity_cmd_m_s", 1.0),
    ("block_end_stop", "block_end_stop", 1.0),
)
STATE_FIELDS: tuple[str, ...] = ("stamp_sec", "stamp_nanosec", *(a[0] for a in _STATE_ATTRS))
STATE_INDEX: dict[str, int] = {name: i for i, name in enumerate(STATE_FIELDS)}


def state_values(out: Any, stamp_ns: int) -> list[float]:
    """The ``sim/state`` values of one period (``out``: StepOutputs), flags as 0.0 / 1.0."""
    values = [float(stamp_ns // 1_000_000_000), float(stamp_ns % 1_000_000_000)]
    values += [sign * float(getattr(out, attr)) for _, attr, sign in _STATE_ATTRS]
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
        self._pack = struct.Struct(f"<{self.n}d").pack

    def encode(self, values: Sequence[float]) -> bytes:
        """The serialised message of ``values`` (``n`` floats)."""
        return self._head + self._pack(*values)


class StateEncoder(ArrayEncoder):
    """Serialised ``sim/state`` of a period, without building the message."""

    def __init__(self) -> None:
        super().__init__(len(STATE_FIELDS), ",".join(STATE_FIELDS))

    def encode_state(self, out: Any, stamp_ns: int) -> bytes:
        """The serialised ``sim/state`` of ``out`` stamped ``stamp_ns``."""
        return self._head + self._pack(*state_values(out, stamp_ns))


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


class PathEncoder:
    """Serialised ``seawater/lateral_profile`` (nav_msgs/Path) of ``n`` poses, built fast.

    The message has a fixed layout for a given pose count and frame: rclpy serialises a probe
    message once, whose sentinel values locate the stamps (path and every pose) and the
    positions; :meth:`encode` writes the period's values into a copy through strided views.
    Equal, field for field, to ``serialize_message(topics.lateral_profile_message(...))``
    (checked at construction and in tests/test_node_state.py). Building the Path of 121 poses
    and serialising it costs milliseconds, a whole 1 kHz period; this costs microseconds.
    """

    _SEC = 0x5A5A5A01  # sentinel stamp of the probe (no other int32 of the message equals it)
    _NSEC = 0x2A5A5A02

    def __init__(self, n: int) -> None:
        from types import SimpleNamespace

        from rclpy.serialization import serialize_message

        from drillstring_sim import topics as tp

        self.n = int(n)
        if self.n < 2:
            raise EncoderError("PathEncoder needs at least 2 poses")
        i = np.arange(self.n, dtype=np.float64)
        probe = SimpleNamespace(
            t_s=0.0,
            lateral_u_m=1.0e6 + i + 0.125,
            lateral_v_m=-(2.0e6 + i + 0.125),
            lateral_z_m=-(3.0e6 + i + 0.125),
        )
        t_ns = self._SEC * 1_000_000_000 + self._NSEC
        ref = serialize_message(tp.lateral_profile_message(probe, t_ns))
        buf = bytes(ref)
        x0 = buf.find(struct.pack("<d", 1.0e6 + 0.125))
        x1 = buf.find(struct.pack("<d", 1.0e6 + 1.125))
        stamp = struct.pack("<iI", self._SEC, self._NSEC)
        # every stamp (the path's and each pose's; the padding before the first pose's
        # position may differ from the others', so the stamps are located one by one)
        stamps = [buf.find(stamp)]
        while stamps[-1] >= 0:
            stamps.append(buf.find(stamp, stamps[-1] + 1))
        stamps.pop()
        if min(x0, x1) < 0 or len(stamps) != self.n + 1 or buf[:2] != b"\x00\x01":
            raise EncoderError("rclpy serialises nav_msgs/Path differently than expected")
        self._stride = x1 - x0
        self._x0 = x0
        # byte indexes of the 8 stamp bytes (sec int32, nanosec uint32) of every stamp
        self._stamp_bytes = np.asarray(stamps)[:, None] + np.arange(8)
        self._template = bytearray(buf)
        expected = np.stack([probe.lateral_u_m, -probe.lateral_v_m, -probe.lateral_z_m], 1)
        if not np.array_equal(self._xyz(self._template), expected):
            raise EncoderError("nav_msgs/Path poses are not laid out at a fixed stride")

    def _xyz(self, buf: bytearray) -> np.ndarray:
        st = self._stride
        return np.ndarray((self.n, 3), dtype="<f8", buffer=buf, offset=self._x0, strides=(st, 8))

    def encode(self, out: Any, stamp_ns: int) -> bytes:
        """The serialised lateral profile of ``out`` stamped ``stamp_ns`` (REP-103 as
        :func:`drillstring_sim.topics.lateral_profile_message`: x = u, y = -v, z = -depth)."""
        u = np.asarray(out.lateral_u_m, dtype=np.float64)
        if u.shape != (self.n,):
            raise ValueError(f"lateral profile of {u.shape} nodes, encoder built for {self.n}")
        buf = bytearray(self._template)
        xyz = self._xyz(buf)
        xyz[:, 0] = u
        xyz[:, 1] = -np.asarray(out.lateral_v_m, dtype=np.float64)
        xyz[:, 2] = -np.asarray(out.lateral_z_m, dtype=np.float64)
        s, ns = divmod(int(stamp_ns), 1_000_000_000)
        raw = np.frombuffer(buf, dtype=np.uint8)
        raw[self._stamp_bytes] = np.frombuffer(struct.pack("<iI", s, ns), dtype=np.uint8)
        return bytes(buf)


# -- the schedule of the design-card topics ----------------------------------------------------


def card_due(k: int, topics_every: int, profile_every: int) -> tuple[bool, bool]:
    """Whether period ``k`` (0-based) publishes the per-quantity topics (every
    ``topics_every`` periods) and ``seawater/lateral_profile`` (every ``profile_every``):
    :class:`CardSchedule` without spreading."""
    topics, _, profile = CardSchedule(topics_every, profile_every).due(k)
    return topics, profile


def card_topic_names() -> tuple[str, ...]:
    """The per-quantity output topics (``topics.per_quantity_topics``), in table order: what
    ``topics_rate_hz`` schedules."""
    from drillstring_sim import topics as tp

    return tp.per_quantity_topics()


class CardSchedule:
    """Which design-card topics period ``k`` publishes (:meth:`due`), the one schedule of the
    live node and of ``resim``.

    The per-quantity topics come every ``topics_every`` periods. Together (``spread`` false),
    all of them in periods 0, N, 2N, ... (N = ``topics_every``). Spread (``topics_spread``),
    topic i of the n in table order in the periods k with k mod N = floor(i N / n): each topic
    still every N periods, at most ceil(n / N) of them in one period, so that at 1 kHz with the
    topics at 100 Hz the 17 publications (about 1 ms of Python and DDS) no longer fall into one
    1 ms period and overrun it. Each message carries the values and the stamp of the period it
    is published in. The lateral profile comes every ``profile_every`` periods."""

    def __init__(self, topics_every: int, profile_every: int, spread: bool = False) -> None:
        self.topics_every = max(1, int(topics_every))
        self.profile_every = max(1, int(profile_every))
        self.spread = bool(spread) and self.topics_every > 1
        names = card_topic_names()
        n = self.topics_every if self.spread else 1
        groups: list[list[str]] = [[] for _ in range(n)]
        for i, name in enumerate(names):
            groups[(i * n) // len(names)].append(name)
        # None: every per-quantity topic (the fast path of outputs_to_messages)
        self._groups: list[frozenset[str] | None] = (
            [frozenset(g) for g in groups] if self.spread else [None]
        )

    def phase(self, name: str) -> int:
        """The period (mod ``topics_every``) in which topic ``name`` is published."""
        if not self.spread:
            return 0
        return next(i for i, g in enumerate(self._groups) if g is not None and name in g)

    def due(self, k: int) -> tuple[bool, frozenset[str] | None, bool]:
        """(per-quantity topics due in period ``k``, which of them: None = all, profile due)."""
        profile = k % self.profile_every == 0
        if self.spread:
            group = self._groups[k % self.topics_every]
            return bool(group), group, profile
        return k % self.topics_every == 0, None, profile


def card_messages(
    out: Any,
    k: int,
    topics_every: int,
    profile_every: int,
    stamp_ns: int | None,
    spread: bool = False,
) -> list[tuple[str, Any]]:
    """The table's output messages due in period ``k`` (:class:`CardSchedule`), in table
    order."""
    from drillstring_sim import topics as tp

    topics, names, profile = CardSchedule(topics_every, profile_every, spread).due(k)
    if topics:
        return tp.outputs_to_messages(out, include_profile=profile, stamp_ns=stamp_ns, only=names)
    if profile:
        return [(PROFILE_TOPIC, tp.lateral_profile_message(out, stamp_ns))]
    return []
