"""The ROS 2 interface of the simulator: topic table and message conversion.

Shared by the live node and the offline runner so that both publish / record the same topic
names, types, units and QoS (docs/architecture.md, "Topics"). This is the one place where the
model frame (z down from the rig floor, x along the drift, y completing a right-handed set) is
turned into REP-103 (z up): ``top/displacement`` is published up positive
(``-top_displacement_m``) and the lateral profile is a ``nav_msgs/Path`` in frame ``sea_level``
with ``z = -depth``, ``x = u``, ``y = -v``. Message stamps are simulation time: by default
the model time from 0 (the offline runner); the live node passes ``stamp_ns`` (its one time base,
docs/ros_interface.md), and the same time is written in ``sim/applied_inputs``.

Stamped outputs: ``joint_states`` (sensor_msgs/JointState: top drive, bit, compensator,
monitor point) and the wrenches ``bit/wrench`` (frame ``bit``) and ``top/wrench`` (frame
``rig_floor``) carry the same sample as the scalar topics. Joint angles and speeds keep the
drilling convention (positive = drilling direction, clockwise seen from above, i.e. about the
downward string axis); the wrenches are REP-103 (z up): the rock pushes the bit up
(``force.z = WOB``) and resists its rotation (``torque.z = + torque on bit``); the rig holds the
string up (``force.z = hook load``) and drives it clockwise from above (``torque.z = - surface
torque``).

Drilling (issue 19): ``drilling/rop``, ``drilling/bit_depth``, ``drilling/hole_depth`` and
``drilling/mse`` are the period's cut (StepOutputs ``rop_m_s``, ``bit_depth_m``,
``hole_depth_m``, ``mse_pa``; depths measured down from the rig floor, as a driller reads them);
``joint_states`` has a ``block`` joint (position: block height in its travel range, 0 = lowest;
velocity up positive; effort: hook load).

Inputs (``platform/heave``, ``platform/drift``, ``rotary_speed_cmd``, ``compensator/force_cmd``,
``drawworks/block_velocity_cmd``) already carry the ROS-side meaning of ``StepInputs`` (heave
up positive, drift in REP-103 x/y, force upward positive, block velocity up positive):
:func:`parse_input` only checks them and maps them onto ``StepInputs`` field names;
:class:`InputRejected` says why a message was refused.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Vector3, WrenchStamped
from nav_msgs.msg import Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Float64MultiArray, MultiArrayDimension

from drillstring_sim.measurements import JOINT_FIELDS
from drillstring_sim.measurements import surface as surface_measurements

# -- validation ranges of incoming inputs (ROS side, SI units) ---------------------------------
# The physical ranges of the default configuration (config ``inputs``, model/inputs.py): a
# node built on another configuration passes ``limits=sim.input_limits.range_abs``.
HEAVE_LIMIT_M = 3.0  # |platform heave| (inputs.heave_limit_m)
DRIFT_LIMIT_M = 120.0  # |drift x|, |drift y|: 0.1 x the 1200 m water depth
ROTARY_SPEED_LIMIT_RAD_S = 25.0  # rotary speed command in [-limit, limit] (239 rpm)
COMPENSATOR_FORCE_LIMIT_N = 5.0e5  # |active compensator force|
BLOCK_VELOCITY_LIMIT_M_S = 1.0  # |block velocity command| (drawworks.speed_limit_m_s)
_DEFAULT_LIMITS = {
    "heave_m": HEAVE_LIMIT_M,
    "drift_x_m": DRIFT_LIMIT_M,
    "drift_y_m": DRIFT_LIMIT_M,
    "rotary_speed_rad_s": ROTARY_SPEED_LIMIT_RAD_S,
    "compensator_force_n": COMPENSATOR_FORCE_LIMIT_N,
    "block_velocity_m_s": BLOCK_VELOCITY_LIMIT_M_S,
}

PROFILE_FRAME = "sea_level"
BIT_FRAME = "bit"  # at the bit, REP-103 axes (z up)
TOP_FRAME = "rig_floor"  # at the hook on the rig floor, REP-103 axes (z up)
# joint_states: names in message order
JOINT_NAMES: tuple[str, ...] = ("top_drive", "bit", "compensator", "monitor_point", "block")
_JOINT_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}
PROFILE_RATE_HZ = 10.0
DIAGNOSTICS_RATE_HZ = 1.0
DIAGNOSTICS_NAME = "drillstring_sim: simulator"
HARDWARE_ID = "drillstring_sim"

# order of the values of ``sim/applied_inputs`` (std_msgs/Float64MultiArray)
APPLIED_INPUTS_FIELDS: tuple[str, ...] = (
    "t_s",
    "heave_m",
    "drift_x_m",
    "drift_y_m",
    "rotary_speed_rad_s",
    "compensator_force_n",
    "block_velocity_m_s",  # the drawworks command (issue 19; bags before it hold 6 values)
)


# -- QoS -----------------------------------------------------------------------------------------
_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # rmw's "infinite" duration, 2^63 - 1 ns


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile, convertible to rclpy and to the rosbag2 ``offered_qos_profiles`` YAML."""

    name: str
    depth: int
    reliability: str = "reliable"  # reliable | best_effort
    durability: str = "volatile"  # volatile | transient_local
    history: str = "keep_last"

    def to_rclpy(self) -> Any:
        """The ``rclpy.qos.QoSProfile``."""
        from rclpy.qos import (
            DurabilityPolicy,
            HistoryPolicy,
            QoSProfile,
            ReliabilityPolicy,
        )

        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST
            if self.history == "keep_last"
            else HistoryPolicy.KEEP_ALL,
            depth=self.depth,
            reliability=ReliabilityPolicy.RELIABLE
            if self.reliability == "reliable"
            else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL
            if self.durability == "transient_local"
            else DurabilityPolicy.VOLATILE,
        )

    def rosbag2_profile(self) -> dict[str, Any]:
        """One entry of rosbag2 (metadata version 9) ``offered_qos_profiles``."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": dict(_INFINITE),
            "lifespan": dict(_INFINITE),
            "liveliness": "automatic",
            "liveliness_lease_duration": dict(_INFINITE),
            "avoid_ros_namespace_conventions": False,
        }

    def rosbag2_yaml(self) -> str:
        """``offered_qos_profiles`` YAML text for ``BagWriter.add_topic``."""
        from drillstring_sim.bag.writer import qos_profiles_to_yaml

        return qos_profiles_to_yaml([self.rosbag2_profile()])


# Scalars: reliable so that a recorder or a controller sees every sample.
QOS_STREAM = QosSpec("stream", depth=10)
# Large, low-rate messages: only the newest few matter.
QOS_PROFILE = QosSpec("profile", depth=2)
# Inputs are subscribed best effort: a best-effort subscription matches reliable and
# best-effort (sensor-data) publishers alike; the node keeps the newest valid value. Keep last
# 100 (2 s of a 50 Hz controller): the node records every input it takes, and a shallow reader
# history lost inputs before the callbacks ran on a loaded machine (soak, issue 10).
QOS_INPUT = QosSpec("input", depth=100, reliability="best_effort")
QOS_DIAGNOSTICS = QosSpec("diagnostics", depth=10)
# as rclpy's time source subscribes to /clock (keep last 1, best effort)
QOS_CLOCK = QosSpec("clock", depth=1, reliability="best_effort")


# -- topic table ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class TopicSpec:
    """One row of the topic table of docs/architecture.md."""

    name: str  # as in the table: relative to the node namespace unless it starts "/"
    msg_type: str  # pkg/msg/Type
    unit: str
    frame: str  # "" when the message has no frame
    direction: str  # "out" | "in"
    rate_hz: float | None  # None: every output period
    qos: QosSpec
    description: str

    @property
    def msg_class(self) -> type:
        """The rclpy message class."""
        return _MSG_CLASSES[self.msg_type]

    def resolved(self, namespace: str = "/") -> str:
        """Fully qualified name (as rosbag2 records it) for a node in ``namespace``."""
        return resolve_topic(self.name, namespace)


def resolve_topic(name: str, namespace: str = "/") -> str:
    """``wob`` in namespace ``/rig1`` -> ``/rig1/wob``; absolute names are kept."""
    if name.startswith("/"):
        return name
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{name}"


_MSG_CLASSES: dict[str, type] = {
    "std_msgs/msg/Float64": Float64,
    "std_msgs/msg/Bool": Bool,
    "std_msgs/msg/Float64MultiArray": Float64MultiArray,
    "nav_msgs/msg/Path": Path,
    "sensor_msgs/msg/JointState": JointState,
    "geometry_msgs/msg/WrenchStamped": WrenchStamped,
    "geometry_msgs/msg/Vector3": Vector3,
    "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray,
    "rosgraph_msgs/msg/Clock": Clock,
}

_F64 = "std_msgs/msg/Float64"
_BOOL = "std_msgs/msg/Bool"

TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec("wob", _F64, "N", "", "out", None, QOS_STREAM, "weight on bit (>= 0)"),
    TopicSpec(
        "bit/speed",
        _F64,
        "rad/s",
        "",
        "out",
        None,
        QOS_STREAM,
        "bit angular speed, positive in the drilling direction",
    ),
    TopicSpec(
        "bit/torque",
        _F64,
        "N m",
        "",
        "out",
        None,
        QOS_STREAM,
        "torque on bit from the rock, positive resisting forward rotation",
    ),
    TopicSpec("bit/twist", _F64, "rad", "", "out", None, QOS_STREAM, "bit angle minus top angle"),
    TopicSpec("bit/stick", _BOOL, "-", "", "out", None, QOS_STREAM, "bit in stick phase"),
    TopicSpec("bit/bounce", _BOOL, "-", "", "out", None, QOS_STREAM, "bit off bottom (WOB == 0)"),
    TopicSpec(
        "bit/reverse", _BOOL, "-", "", "out", None, QOS_STREAM, "bit turning backwards (slipping)"
    ),
    TopicSpec("top/tension", _F64, "N", "", "out", None, QOS_STREAM, "hook load"),
    TopicSpec(
        "top/torque",
        _F64,
        "N m",
        "",
        "out",
        None,
        QOS_STREAM,
        "surface torque applied by the rotary",
    ),
    TopicSpec(
        "top/displacement",
        _F64,
        "m, up positive",
        "",
        "out",
        None,
        QOS_STREAM,
        "top axial displacement from the static state, up positive (REP-103)",
    ),
    TopicSpec(
        "compensator/stroke",
        _F64,
        "m, extension (z-down stroke)",
        "",
        "out",
        None,
        QOS_STREAM,
        "heave compensator stroke, z-down as in the model",
    ),
    TopicSpec(
        "seawater/lateral_profile",
        "nav_msgs/msg/Path",
        "m",
        PROFILE_FRAME,
        "out",
        PROFILE_RATE_HZ,
        QOS_PROFILE,
        "lateral deflection of the seawater section: x = u, y = -v, z = -depth",
    ),
    TopicSpec(
        "string/monitor_speed",
        _F64,
        "rad/s",
        "",
        "out",
        None,
        QOS_STREAM,
        "angular speed at numerics.monitor_depth_m",
    ),
    TopicSpec(
        "string/monitor_twist",
        _F64,
        "rad",
        "",
        "out",
        None,
        QOS_STREAM,
        "twist at numerics.monitor_depth_m relative to the top",
    ),
    TopicSpec(
        "sim/applied_inputs",
        "std_msgs/msg/Float64MultiArray",
        "[s, m, m, m, rad/s, N, m/s]",
        "",
        "out",
        None,
        QOS_STREAM,
        "inputs applied over the last period: " + ", ".join(APPLIED_INPUTS_FIELDS),
    ),
    TopicSpec(
        "joint_states",
        "sensor_msgs/msg/JointState",
        "rad, rad/s, N m; compensator, block m, m/s, N",
        "",
        "out",
        None,
        QOS_STREAM,
        "joints " + ", ".join(JOINT_NAMES) + ": position, velocity, effort (NaN: not modelled)",
    ),
    TopicSpec(
        "bit/wrench",
        "geometry_msgs/msg/WrenchStamped",
        "N, N m",
        BIT_FRAME,
        "out",
        None,
        QOS_STREAM,
        "wrench of the rock on the bit: force.z = WOB, torque.z = torque on bit",
    ),
    TopicSpec(
        "top/wrench",
        "geometry_msgs/msg/WrenchStamped",
        "N, N m",
        TOP_FRAME,
        "out",
        None,
        QOS_STREAM,
        "wrench of the rig on the string: force.z = hook load, torque.z = -surface torque",
    ),
    # drilling (issue 19): depths down from the rig floor, as a driller reads them
    TopicSpec("drilling/rop", _F64, "m/s", "", "out", None, QOS_STREAM, "rate of penetration"),
    TopicSpec("drilling/bit_depth", _F64, "m, down", "", "out", None, QOS_STREAM, "bit depth"),
    TopicSpec("drilling/hole_depth", _F64, "m, down", "", "out", None, QOS_STREAM, "hole depth"),
    TopicSpec("drilling/mse", _F64, "Pa", "", "out", None, QOS_STREAM, "Teale's MSE at the bit"),
    TopicSpec(
        "platform/heave", _F64, "m, up positive", "", "in", None, QOS_INPUT, "platform heave"
    ),
    TopicSpec(
        "platform/drift",
        "geometry_msgs/msg/Vector3",
        "m (x, y; z ignored)",
        "",
        "in",
        None,
        QOS_INPUT,
        "platform horizontal offset (REP-103 x, y)",
    ),
    TopicSpec(
        "rotary_speed_cmd",
        _F64,
        "rad/s",
        "",
        "in",
        None,
        QOS_INPUT,
        "rotary speed command, positive = drilling direction",
    ),
    TopicSpec(
        "compensator/force_cmd",
        _F64,
        "N, up positive",
        "",
        "in",
        None,
        QOS_INPUT,
        "active force added to the passive compensator",
    ),
    TopicSpec(
        "drawworks/block_velocity_cmd",
        _F64,
        "m/s, up positive",
        "",
        "in",
        None,
        QOS_INPUT,
        "block velocity command to the drawworks (drawworks.enabled)",
    ),
    TopicSpec(
        "/diagnostics",
        "diagnostic_msgs/msg/DiagnosticArray",
        "-",
        "",
        "out",
        DIAGNOSTICS_RATE_HZ,
        QOS_DIAGNOSTICS,
        "solver and contact status",
    ),
    TopicSpec(
        "/clock",
        "rosgraph_msgs/msg/Clock",
        "-",
        "",
        "out",
        None,
        QOS_CLOCK,
        "simulation time (every mode)",
    ),
)

TOPIC_BY_NAME: dict[str, TopicSpec] = {t.name: t for t in TOPICS}
OUTPUT_TOPICS: tuple[TopicSpec, ...] = tuple(t for t in TOPICS if t.direction == "out")
INPUT_TOPICS: tuple[TopicSpec, ...] = tuple(t for t in TOPICS if t.direction == "in")

# scalar output topic -> (StepOutputs attribute, sign applied at the REP-103 boundary)
_FLOAT_OUTPUTS: dict[str, tuple[str, float]] = {
    "wob": ("wob_n", 1.0),
    "bit/speed": ("bit_speed_rad_s", 1.0),
    "bit/torque": ("bit_torque_nm", 1.0),
    "bit/twist": ("bit_twist_rad", 1.0),
    "top/tension": ("top_tension_n", 1.0),
    "top/torque": ("top_torque_nm", 1.0),
    "top/displacement": ("top_displacement_m", -1.0),
    "compensator/stroke": ("stroke_m", 1.0),
    "string/monitor_speed": ("monitor_speed_rad_s", 1.0),
    "string/monitor_twist": ("monitor_twist_rad", 1.0),
    "drilling/rop": ("rop_m_s", 1.0),
    "drilling/bit_depth": ("bit_depth_m", 1.0),
    "drilling/hole_depth": ("hole_depth_m", 1.0),
    "drilling/mse": ("mse_pa", 1.0),
}
_BOOL_OUTPUTS: dict[str, str] = {
    "bit/stick": "stick",
    "bit/bounce": "bounce",
    "bit/reverse": "reverse",
}

# StepOutputs attributes holding the applied inputs, in APPLIED_INPUTS_FIELDS order (after t_s)
_APPLIED_OUTPUT_ATTRS: tuple[str, ...] = (
    "heave_m",
    "drift_x_m",
    "drift_y_m",
    "rotary_speed_cmd_rad_s",
    "compensator_force_cmd_n",
    "block_velocity_cmd_m_s",
)


def topic(name: str) -> TopicSpec:
    """The table row of ``name``; :class:`KeyError` naming it when it is not in the table."""
    try:
        return TOPIC_BY_NAME[name]
    except KeyError:
        raise KeyError(f"topic {name!r} is not in the topic table") from None


# -- outputs -------------------------------------------------------------------------------------
def stamp(t_s: float) -> Time:
    """``builtin_interfaces/Time`` of a simulation time in seconds (rounded to the ns)."""
    if not math.isfinite(t_s) or t_s < 0.0:
        raise ValueError(f"simulation time {t_s!r} s cannot be a ROS stamp (finite, >= 0)")
    ns = round(t_s * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def time_ns(t_s: float) -> int:
    """Simulation time in integer nanoseconds (bag log time)."""
    if not math.isfinite(t_s) or t_s < 0.0:
        raise ValueError(f"simulation time {t_s!r} s is not a finite time >= 0")
    return round(t_s * 1e9)


def stamp_from_ns(t_ns: int) -> Time:
    """``builtin_interfaces/Time`` of an integer time in nanoseconds (>= 0)."""
    if t_ns < 0:
        raise ValueError(f"time {t_ns} ns cannot be a ROS stamp (>= 0)")
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def lateral_profile_message(out: Any, stamp_ns: int | None = None) -> Path:
    """``seawater/lateral_profile``: nav_msgs/Path in frame ``sea_level`` (REP-103).

    Each pose is one seawater-section node: ``x = u``, ``y = -v``, ``z = -depth``, identity
    orientation; the path and every pose carry the stamp (``stamp_ns``, default the model time).
    """
    z = list(map(float, out.lateral_z_m))
    u = list(map(float, out.lateral_u_m))
    v = list(map(float, out.lateral_v_m))
    if not (len(z) == len(u) == len(v)):
        raise ValueError(
            f"lateral profile arrays differ in length: z {len(z)}, u {len(u)}, v {len(v)}"
        )
    t = stamp(out.t_s) if stamp_ns is None else stamp_from_ns(stamp_ns)
    msg = Path()
    msg.header.stamp = t
    msg.header.frame_id = PROFILE_FRAME
    poses = []
    for depth, ux, vy in zip(z, u, v, strict=True):
        pose = PoseStamped()
        pose.header.stamp = t
        pose.header.frame_id = PROFILE_FRAME
        pose.pose.position.x = ux
        pose.pose.position.y = -vy
        pose.pose.position.z = -depth
        pose.pose.orientation.w = 1.0
        poses.append(pose)
    msg.poses = poses
    return msg


def applied_inputs_message(out: Any, stamp_ns: int | None = None) -> Float64MultiArray:
    """``sim/applied_inputs``: [t, heave, drift x, drift y, rotary speed cmd, force cmd, block
    velocity cmd].

    ``t`` is the stamp time in seconds (``stamp_ns``; default the model time).
    """
    msg = Float64MultiArray()
    t_s = float(out.t_s) if stamp_ns is None else stamp_ns * 1e-9
    values = [t_s] + [float(getattr(out, a)) for a in _APPLIED_OUTPUT_ATTRS]
    msg.layout.dim = [
        MultiArrayDimension(
            label=",".join(APPLIED_INPUTS_FIELDS), size=len(values), stride=len(values)
        )
    ]
    msg.layout.data_offset = 0
    msg.data = values
    return msg


def joint_state_message(out: Any, stamp_ns: int | None = None) -> JointState:
    """``joint_states``: the top drive, the bit, the compensator, the monitor point and the
    block.

    Angles (rad) and speeds (rad/s) in the drilling convention (positive clockwise seen from
    above); efforts: surface torque, torque on bit (N m, positive resisting), compensator force
    = hook load (N). The compensator position is the stroke (m, z-down as
    ``compensator/stroke``). The block: its height in the travel range (m, 0 = lowest), its
    velocity (m/s, up positive) and the hook load (N) it carries. NaN where the model has no
    such value (compensator velocity, monitor-point torque). The rig's surface measurements
    (top-drive speed, surface torque, stroke, hook load, block height and velocity) are those of
    :func:`drillstring_sim.measurements.surface`, where
    :data:`~drillstring_sim.measurements.JOINT_FIELDS` says which joint and field carries each.
    """
    top_angle = float(out.bit_angle_rad) - float(out.bit_twist_rad)
    msg = JointState()
    msg.header.stamp = stamp(out.t_s) if stamp_ns is None else stamp_from_ns(stamp_ns)
    msg.name = list(JOINT_NAMES)
    # the downhole values (simulation outputs a rig does not measure) and the monitor point;
    # NaN in the places of the surface measurements, filled in below
    nan = math.nan
    fields = {
        "position": [
            top_angle,
            float(out.bit_angle_rad),
            nan,
            top_angle + float(out.monitor_twist_rad),
            nan,
        ],
        "velocity": [nan, float(out.bit_speed_rad_s), nan, float(out.monitor_speed_rad_s), nan],
        "effort": [nan, float(out.bit_torque_nm), nan, nan, nan],
    }
    measured = surface_measurements(out)
    for name, value in measured.items():
        joint, field = JOINT_FIELDS[name]
        fields[field][_JOINT_INDEX[joint]] = value
    # the block carries the hook load too (the same measurement as the compensator's effort)
    fields["effort"][_JOINT_INDEX["block"]] = measured["hook_load_n"]
    msg.position = fields["position"]
    msg.velocity = fields["velocity"]
    msg.effort = fields["effort"]
    return msg


def wrench_message(frame: str, force_z_n: float, torque_z_nm: float, t: Time) -> WrenchStamped:
    """A WrenchStamped with only the axial force and torque (REP-103 z up)."""
    msg = WrenchStamped()
    msg.header.stamp = t
    msg.header.frame_id = frame
    msg.wrench.force.z = float(force_z_n)
    msg.wrench.torque.z = float(torque_z_nm)
    return msg


# the per-quantity topics that are not a single Float64 / Bool
_MESSAGE_OUTPUTS = ("sim/applied_inputs", "joint_states", "bit/wrench", "top/wrench")


def per_quantity_topics() -> tuple[str, ...]:
    """The topics :func:`outputs_to_messages` makes every period it is asked (all but the
    lateral profile), in table order: what the node's ``topics_rate_hz`` schedules."""
    return tuple(
        t.name
        for t in OUTPUT_TOPICS
        if t.name in _FLOAT_OUTPUTS or t.name in _BOOL_OUTPUTS or t.name in _MESSAGE_OUTPUTS
    )


def outputs_to_messages(
    out: Any,
    *,
    include_profile: bool,
    stamp_ns: int | None = None,
    only: frozenset[str] | None = None,
) -> list[tuple[str, Any]]:
    """One output period as ``[(topic name, message), ...]`` in table order.

    ``out`` is a ``StepOutputs``. Scalars become std_msgs Float64 / Bool (REP-103 signs), plus
    ``sim/applied_inputs``, ``joint_states`` and the wrenches; ``include_profile`` adds
    ``seawater/lateral_profile`` (publish it at :data:`PROFILE_RATE_HZ`). Stamps and the time of
    ``sim/applied_inputs`` are ``stamp_ns`` (default: the model time ``out.t_s``). ``only``:
    just these topics (and the profile if ``include_profile``), e.g. a spread schedule's share
    of a period (node/state.py, CardSchedule). ``/diagnostics`` and ``/clock`` have their own
    functions.
    """
    t = stamp(out.t_s) if stamp_ns is None else stamp_from_ns(stamp_ns)
    result: list[tuple[str, Any]] = []
    for spec in OUTPUT_TOPICS:
        name = spec.name
        if only is not None and name not in only and name != "seawater/lateral_profile":
            continue
        if name in _FLOAT_OUTPUTS:
            attr, sign = _FLOAT_OUTPUTS[name]
            result.append((name, Float64(data=sign * float(getattr(out, attr)))))
        elif name in _BOOL_OUTPUTS:
            result.append((name, Bool(data=bool(getattr(out, _BOOL_OUTPUTS[name])))))
        elif name == "seawater/lateral_profile":
            if include_profile:
                result.append((name, lateral_profile_message(out, stamp_ns)))
        elif name == "sim/applied_inputs":
            result.append((name, applied_inputs_message(out, stamp_ns)))
        elif name == "joint_states":
            result.append((name, joint_state_message(out, stamp_ns)))
        elif name == "bit/wrench":
            result.append((name, wrench_message(BIT_FRAME, out.wob_n, out.bit_torque_nm, t)))
        elif name == "top/wrench":
            result.append(
                (name, wrench_message(TOP_FRAME, out.top_tension_n, -out.top_torque_nm, t))
            )
    return result


def clock_message(t_s: float) -> Clock:
    """``/clock`` for simulation time ``t_s``."""
    return Clock(clock=stamp(t_s))


def clock_message_ns(t_ns: int) -> Clock:
    """``/clock`` for a time in integer nanoseconds."""
    return Clock(clock=stamp_from_ns(t_ns))


def diagnostics_message(
    out: Any, *, real_time_factor: float | None = None, message: str | None = None
) -> DiagnosticArray:
    """``/diagnostics``: one status with the solver and contact figures of the last period.

    Level WARN when the compensator hit its stroke limit, the bit rotates backwards, or the
    model has warned (an input out of its physical range or implausible, the model outside its
    validity: ``out.warnings``, each issued once and kept), else OK.
    """
    warnings = []
    if bool(out.stroke_limit_hit):
        warnings.append("compensator stroke limit hit")
    if bool(out.reverse):
        warnings.append("bit rotating backwards")
    if bool(out.block_end_stop):
        warnings.append("block held at an end of its travel")
    model_warnings = tuple(out.warnings)
    warnings.extend(model_warnings)
    status = DiagnosticStatus()
    status.level = DiagnosticStatus.WARN if warnings else DiagnosticStatus.OK
    status.name = DIAGNOSTICS_NAME
    status.hardware_id = HARDWARE_ID
    status.message = message or ("; ".join(warnings) if warnings else "running")
    pairs: list[tuple[str, str]] = [
        ("t_s", f"{float(out.t_s):.6f}"),
        ("newton_iterations_max", str(int(out.newton_iterations_max))),
        ("newton_iterations_mean", f"{float(out.newton_iterations_mean):.3f}"),
        ("steps", str(int(out.steps))),
        ("contact_nodes", str(int(out.contact_nodes))),
        ("contact_force_max_n", f"{float(out.contact_force_max_n):.6g}"),
        ("wall_torque_nm", f"{float(out.wall_torque_nm):.6g}"),
        ("stick", str(bool(out.stick)).lower()),
        ("bounce", str(bool(out.bounce)).lower()),
        ("reverse", str(bool(out.reverse)).lower()),
        ("stroke_limit_hit", str(bool(out.stroke_limit_hit)).lower()),
        ("block_end_stop", str(bool(out.block_end_stop)).lower()),
        ("inputs_slew_limited", str(int(out.inputs_limited))),
        ("inputs_slew_limited_total", str(int(out.inputs_limited_total))),
        ("step_subdivisions", str(int(out.step_subdivisions))),
        ("model_warnings", str(len(model_warnings))),
    ]
    if real_time_factor is not None:
        pairs.append(("real_time_factor", f"{real_time_factor:.3f}"))
    status.values = [KeyValue(key=k, value=v) for k, v in pairs]
    msg = DiagnosticArray()
    msg.header.stamp = stamp(out.t_s)
    msg.status = [status]
    return msg


# -- inputs --------------------------------------------------------------------------------------
class InputRejected(ValueError):
    """An incoming input message was refused; ``reason`` says why."""

    def __init__(self, topic_name: str, reason: str) -> None:
        super().__init__(f"{topic_name}: {reason}")
        self.topic = topic_name
        self.reason = reason


def _checked(topic_name: str, label: str, value: Any, limit: float, unit: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputRejected(topic_name, f"{label} {value!r} is not a number") from None
    if not math.isfinite(x):
        raise InputRejected(topic_name, f"{label} is {x} (not finite)")
    if abs(x) > limit:
        raise InputRejected(
            topic_name, f"{label} {x:g} {unit} is outside [-{limit:g}, {limit:g}] {unit}"
        )
    return x


def _expect(topic_name: str, msg: Any, cls: type) -> None:
    if not isinstance(msg, cls):
        raise InputRejected(
            topic_name,
            f"expected {cls.__module__.split('.')[0]}/{cls.__name__}, got {type(msg).__name__}",
        )


def parse_input(
    topic_name: str, msg: Any, limits: Mapping[str, float] | None = None
) -> dict[str, float]:
    """Check one input message and map it onto ``StepInputs`` field names.

    ``topic_name`` is the table name (``platform/heave``, ...; a leading namespace is accepted:
    the table name is matched at the end). ``limits`` maps StepInputs field names to the
    allowed |value| (default: the ranges of this module, those of the default configuration;
    ``Simulator.input_limits.range_abs`` gives a configuration's). Raises
    :class:`InputRejected` for an unknown topic, a wrong message type, NaN/Inf, or a value
    outside the ranges.
    """
    lim = _DEFAULT_LIMITS if limits is None else {**_DEFAULT_LIMITS, **limits}
    name = _table_input_name(topic_name)
    if name == "platform/heave":
        _expect(topic_name, msg, Float64)
        return {"heave_m": _checked(topic_name, "heave", msg.data, lim["heave_m"], "m")}
    if name == "platform/drift":
        _expect(topic_name, msg, Vector3)
        return {
            "drift_x_m": _checked(topic_name, "drift x", msg.x, lim["drift_x_m"], "m"),
            "drift_y_m": _checked(topic_name, "drift y", msg.y, lim["drift_y_m"], "m"),
        }
    if name == "rotary_speed_cmd":
        _expect(topic_name, msg, Float64)
        return {
            "rotary_speed_rad_s": _checked(
                topic_name, "rotary speed", msg.data, lim["rotary_speed_rad_s"], "rad/s"
            )
        }
    if name == "drawworks/block_velocity_cmd":
        _expect(topic_name, msg, Float64)
        return {
            "block_velocity_m_s": _checked(
                topic_name, "block velocity", msg.data, lim["block_velocity_m_s"], "m/s"
            )
        }
    # compensator/force_cmd (the only input left after _table_input_name)
    _expect(topic_name, msg, Float64)
    return {
        "compensator_force_n": _checked(
            topic_name, "compensator force", msg.data, lim["compensator_force_n"], "N"
        )
    }


def _table_input_name(topic_name: str) -> str:
    stripped = topic_name.strip()
    for spec in INPUT_TOPICS:
        if stripped == spec.name or stripped.endswith("/" + spec.name):
            return spec.name
    names = ", ".join(s.name for s in INPUT_TOPICS)
    raise InputRejected(topic_name, f"not an input topic (inputs: {names})")


def validate_inputs(fields: Mapping[str, float | None]) -> dict[str, float]:
    """Check ``StepInputs`` field values (None skipped) against the same ranges.

    Raises :class:`InputRejected` (topic = the field name) for an unknown field, NaN/Inf or an
    out-of-range value; returns the non-None fields as floats.
    """
    limits = {
        "heave_m": (HEAVE_LIMIT_M, "m"),
        "drift_x_m": (DRIFT_LIMIT_M, "m"),
        "drift_y_m": (DRIFT_LIMIT_M, "m"),
        "rotary_speed_rad_s": (ROTARY_SPEED_LIMIT_RAD_S, "rad/s"),
        "compensator_force_n": (COMPENSATOR_FORCE_LIMIT_N, "N"),
        "block_velocity_m_s": (BLOCK_VELOCITY_LIMIT_M_S, "m/s"),
    }
    result: dict[str, float] = {}
    for key, value in fields.items():
        if key not in limits:
            raise InputRejected(key, f"unknown StepInputs field (known: {', '.join(limits)})")
        if value is None:
            continue
        limit, unit = limits[key]
        result[key] = _checked(key, key, value, limit, unit)
    return result


def inputs_to_messages(inputs: Any) -> list[tuple[str, Any]]:
    """``StepInputs`` (or any object with its field names) -> input topic messages.

    Fields that are None are skipped; drift needs both ``drift_x_m`` and ``drift_y_m`` (a
    Vector3 carries both) and raises :class:`ValueError` naming the missing one otherwise.
    """
    result: list[tuple[str, Any]] = []
    heave = getattr(inputs, "heave_m", None)
    if heave is not None:
        result.append(("platform/heave", Float64(data=float(heave))))
    dx = getattr(inputs, "drift_x_m", None)
    dy = getattr(inputs, "drift_y_m", None)
    if (dx is None) != (dy is None):
        missing = "drift_y_m" if dy is None else "drift_x_m"
        raise ValueError(f"drift needs both components: {missing} is None")
    if dx is not None and dy is not None:
        result.append(("platform/drift", Vector3(x=float(dx), y=float(dy), z=0.0)))
    rot = getattr(inputs, "rotary_speed_rad_s", None)
    if rot is not None:
        result.append(("rotary_speed_cmd", Float64(data=float(rot))))
    force = getattr(inputs, "compensator_force_n", None)
    if force is not None:
        result.append(("compensator/force_cmd", Float64(data=float(force))))
    block = getattr(inputs, "block_velocity_m_s", None)
    if block is not None:
        result.append(("drawworks/block_velocity_cmd", Float64(data=float(block))))
    return result


@dataclass(frozen=True)
class _AppliedInputs:
    heave_m: float
    drift_x_m: float
    drift_y_m: float
    rotary_speed_rad_s: float
    compensator_force_n: float
    block_velocity_m_s: float


def applied_inputs(out: Any) -> _AppliedInputs:
    """The inputs a ``StepOutputs`` reports as applied, under ``StepInputs`` field names."""
    return _AppliedInputs(
        heave_m=float(out.heave_m),
        drift_x_m=float(out.drift_x_m),
        drift_y_m=float(out.drift_y_m),
        rotary_speed_rad_s=float(out.rotary_speed_cmd_rad_s),
        compensator_force_n=float(out.compensator_force_cmd_n),
        block_velocity_m_s=float(out.block_velocity_cmd_m_s),
    )


def applied_inputs_to_messages(out: Any) -> list[tuple[str, Any]]:
    """The applied inputs of one period on the input topics (so a bag can drive a replay)."""
    return inputs_to_messages(applied_inputs(out))


def parse_applied_inputs(msg: Float64MultiArray) -> dict[str, float]:
    """``sim/applied_inputs`` -> ``{"t_s": ..., "heave_m": ..., ...}``. A bag recorded before
    the drawworks (issue 19) holds the first six values; the block velocity is then absent."""
    values = list(msg.data)
    if len(values) not in (len(APPLIED_INPUTS_FIELDS) - 1, len(APPLIED_INPUTS_FIELDS)):
        raise ValueError(
            f"sim/applied_inputs holds {len(values)} values, expected "
            f"{len(APPLIED_INPUTS_FIELDS)} ({', '.join(APPLIED_INPUTS_FIELDS)})"
        )
    return dict(zip(APPLIED_INPUTS_FIELDS, map(float, values), strict=False))
