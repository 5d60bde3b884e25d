"""The string seen in 3-D: TF frames and a ``visualization_msgs/MarkerArray`` for RViz / Foxglove.

Frames (REP-103, z up; REP-105 style tree)::

    world --(static, identity)--> sea_level --(moves with heave and drift)--> rig_floor

``sea_level`` is the frame of ``seawater/lateral_profile`` and of the markers: origin at the mean
sea surface above the well (the model's rig floor is taken at sea level, MODEL_NOTES.md §1),
x along the model's x (drift/current direction), y = -y_model, z up. ``rig_floor`` is the
platform: at (drift x, drift y, heave) in ``sea_level``, axes parallel to it.

Markers (``string/markers``, frame ``sea_level``, one array per profile period, namespace
``drillstring_sim``): the whole string, seawater section and hole, as a LINE_STRIP through every
node at its deformed position (x = u, y = -v, z = -(depth + w)) coloured per node by the axial
force (blue compression, green zero, red tension, full colour at the static hook load) and
magenta where the node touches the wall; the contacting nodes again as spheres; the hole (a
cylinder of the hole diameter from the mudline to the bit), the sea surface, the seabed and the
platform as reference shapes.

/tf and /tf_static carry ``tf2_msgs/msg/TFMessage``. That package is part of every ROS 2 install
(and so wherever RViz runs) but is not published as a PyPI wheel: without it the node publishes
the markers only, which need no TF (set the fixed/display frame to ``sea_level``), and says so
once in the log.

The message builders are plain functions of the model's ``Simulator.string_profile()`` and
``StepOutputs``; :class:`View3D` gives the topics and the messages of a period by name.
:func:`attach` adds the view to a :class:`~drillstring_sim.node.sim_node.SimNode` at start-up
(``startup.create``, as :func:`drillstring_sim.node.motion.attach` adds the MRU) through the
node's extension points: its topics as extra outputs (``register_output``), the markers and /tf
every ``markers_every`` periods (``add_producer``) and /tf_static once at the start
(``add_start_producer``), so they are published and recorded with the period's stamp like every
other output.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, TransformStamped
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from drillstring_sim import topics as tp
from drillstring_sim.node.cdr import CdrWriter

WORLD_FRAME = "world"
SEA_FRAME = tp.PROFILE_FRAME  # "sea_level"
RIG_FLOOR_FRAME = "rig_floor"
MARKERS_TOPIC = "string/markers"  # relative: the node namespace applies
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
MARKER_NS = "drillstring_sim"
TF_MESSAGE_TYPE = "tf2_msgs/msg/TFMessage"
MARKER_ARRAY_TYPE = "visualization_msgs/msg/MarkerArray"

# QoS: the markers like the profile (newest few); /tf and /tf_static as tf2's broadcasters
# (DynamicBroadcasterQoS: reliable, keep last 100; StaticBroadcasterQoS: transient local, 1).
QOS_MARKERS = tp.QosSpec("markers", depth=2)
QOS_TF = tp.QosSpec("tf", depth=100)
QOS_TF_STATIC = tp.QosSpec("tf_static", depth=1, durability="transient_local")

# Drawing sizes (m). The string is kilometres long and 0.1-0.3 m wide: drawn to scale it would
# be invisible in a view of the whole string, so the line and the spheres are wider than the
# pipe; the hole is drawn at its true diameter (zoom in to see the string in it).
LINE_WIDTH_M = 0.5
CONTACT_SPHERE_M = 2.0
SURFACE_SIZE_M = 300.0
SURFACE_THICKNESS_M = 0.05
PLATFORM_SIZE_M = (40.0, 40.0, 2.0)

# Marker ids in the array.
ID_STRING, ID_CONTACTS, ID_HOLE, ID_SEA, ID_SEABED, ID_PLATFORM = range(6)

CONTACT_RGBA = (1.0, 0.0, 1.0, 1.0)
HOLE_RGBA = (0.55, 0.4, 0.25, 0.35)
SEA_RGBA = (0.1, 0.35, 0.8, 0.25)
SEABED_RGBA = (0.45, 0.35, 0.2, 0.6)
PLATFORM_RGBA = (0.6, 0.6, 0.6, 0.9)


@dataclass(frozen=True)
class Scene:
    """What does not change during a run: the well geometry and the colour scale."""

    water_depth_m: float
    hole_diameter_m: float
    bit_depth_m: float
    force_scale_n: float  # |axial force| drawn at full colour (the static hook load)

    @classmethod
    def from_model(cls, cfg: Any, profile: dict[str, Any], hook_load_n: float) -> Scene:
        """From the config and one ``Simulator.string_profile()``."""
        z = np.asarray(profile["node_z_m"], dtype=float)
        return cls(
            water_depth_m=float(cfg.well.water_depth_m),
            hole_diameter_m=float(cfg.well.hole_diameter_m),
            bit_depth_m=float(z[-1]),
            force_scale_n=max(abs(float(hook_load_n)), 1.0),
        )


def _color(rgba: tuple[float, float, float, float]) -> ColorRGBA:
    return ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def force_colors(force_n: np.ndarray, scale_n: float) -> np.ndarray:
    """(n, 4) RGBA of axial forces: blue (compression) - green (zero) - red (tension),
    saturated at ``scale_n``; a non-finite force is drawn as zero."""
    f = np.asarray(force_n, dtype=float)
    x = np.where(np.isfinite(f), np.clip(f / scale_n, -1.0, 1.0), 0.0)
    rgba = np.empty((x.size, 4))
    pos = x >= 0.0
    rgba[:, 0] = np.where(pos, x, 0.0)
    rgba[:, 1] = np.where(pos, 1.0 - x, 1.0 + x)
    rgba[:, 2] = np.where(pos, 0.0, -x)
    rgba[:, 3] = 1.0
    return rgba


def force_color(force_n: float, scale_n: float) -> ColorRGBA:
    """Colour of one axial force (:func:`force_colors`)."""
    r, g, b, a = force_colors(np.array([force_n]), scale_n)[0]
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def node_forces(axial_force_n: np.ndarray) -> np.ndarray:
    """Per-node axial force: the mean of the two adjacent elements (an end takes its element)."""
    f = np.asarray(axial_force_n, dtype=float)
    nodes = np.empty(f.size + 1)
    nodes[0], nodes[-1] = f[0], f[-1]
    nodes[1:-1] = 0.5 * (f[:-1] + f[1:])
    return nodes


def string_points(profile: dict[str, Any]) -> np.ndarray:
    """Deformed node positions (n, 3) in ``sea_level`` (REP-103) from the model frame."""
    z = np.asarray(profile["node_z_m"], dtype=float) + np.asarray(profile["w_m"], dtype=float)
    return np.column_stack(
        [np.asarray(profile["u_m"], dtype=float), -np.asarray(profile["v_m"], dtype=float), -z]
    )


@dataclass
class MarkerSpec:
    """What one marker of the array draws (frame ``sea_level``, namespace ``drillstring_sim``,
    identity orientation, lifetime 0): built once per period by :func:`marker_specs`, turned
    into a message by :func:`string_markers` or into CDR bytes by :class:`MarkerEncoder`."""

    mid: int
    mtype: int
    color: tuple[float, float, float, float]
    scale: tuple[float, float, float]
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    action: int = 0  # Marker.ADD
    points: np.ndarray | None = None  # (n, 3)
    colors: np.ndarray | None = None  # (n, 4)


def marker_specs(profile: dict[str, Any], out: Any, scene: Scene) -> list[MarkerSpec]:
    """The six markers of one profile period (see the module docstring)."""
    pts = string_points(profile)
    if not np.all(np.isfinite(pts)):
        raise ValueError("string profile holds non-finite positions")
    contact = np.asarray(profile["contact"], dtype=bool)
    colors = force_colors(node_forces(profile["axial_force_n"]), scene.force_scale_n)
    colors[contact] = CONTACT_RGBA
    hole_len = max(scene.bit_depth_m - scene.water_depth_m, 0.0)
    x, y, z = rig_floor_offset(out)
    surface = (SURFACE_SIZE_M, SURFACE_SIZE_M, SURFACE_THICKNESS_M)
    return [
        MarkerSpec(
            ID_STRING,
            Marker.LINE_STRIP,
            (1.0, 1.0, 1.0, 1.0),
            (LINE_WIDTH_M, 0.0, 0.0),
            points=pts,
            colors=colors,
        ),
        MarkerSpec(
            ID_CONTACTS,
            Marker.SPHERE_LIST,
            CONTACT_RGBA,
            (CONTACT_SPHERE_M,) * 3,
            # nothing touches the wall: remove the last spheres
            action=Marker.ADD if contact.any() else Marker.DELETE,
            points=pts[contact],
        ),
        MarkerSpec(
            ID_HOLE,
            Marker.CYLINDER,
            HOLE_RGBA,
            (scene.hole_diameter_m, scene.hole_diameter_m, hole_len),
            position=(0.0, 0.0, -(scene.water_depth_m + 0.5 * hole_len)),
        ),
        MarkerSpec(ID_SEA, Marker.CUBE, SEA_RGBA, surface),
        MarkerSpec(
            ID_SEABED, Marker.CUBE, SEABED_RGBA, surface, position=(0.0, 0.0, -scene.water_depth_m)
        ),
        MarkerSpec(
            ID_PLATFORM,
            Marker.CUBE,
            PLATFORM_RGBA,
            PLATFORM_SIZE_M,
            position=(x, y, z + 0.5 * PLATFORM_SIZE_M[2]),
        ),
    ]


def _marker(spec: MarkerSpec, stamp: Time) -> Marker:
    m = Marker()
    m.header.stamp = stamp
    m.header.frame_id = SEA_FRAME
    m.ns = MARKER_NS
    m.id = spec.mid
    m.type = spec.mtype
    m.action = spec.action
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in spec.position)
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in spec.scale)
    m.color = _color(spec.color)
    m.lifetime = Duration(sec=0, nanosec=0)  # until replaced
    if spec.points is not None:
        m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in spec.points]
    if spec.colors is not None:
        m.colors = [_color(tuple(float(v) for v in c)) for c in spec.colors]
    return m


def string_markers(profile: dict[str, Any], out: Any, scene: Scene, stamp: Time) -> MarkerArray:
    """The MarkerArray of one profile period (see the module docstring). The node publishes
    the same bytes through :class:`MarkerEncoder`, without building this message."""
    return MarkerArray(markers=[_marker(s, stamp) for s in marker_specs(profile, out, scene)])


class MarkerEncoder:
    """Serialised ``string/markers`` of a period, written from :func:`marker_specs` with
    :class:`~drillstring_sim.node.cdr.CdrWriter`: the message that
    ``serialize_message(string_markers(...))`` gives, of the same length and read back equal
    (the padding bytes are zeros here, whatever rclpy's buffer held; checked by :meth:`check`
    at the view's first serialised period, and in tests/test_visual.py), in about 0.2 ms
    instead of about 4 ms (the node's stepping thread builds it every ``markers_every``
    periods; issue 11, latency)."""

    def encode(self, profile: dict[str, Any], out: Any, scene: Scene, t_ns: int) -> bytes:
        """The serialised MarkerArray of one profile period stamped ``t_ns``."""
        specs = marker_specs(profile, out, scene)
        sec, nanosec = divmod(int(t_ns), 1_000_000_000)
        w = CdrWriter()
        w.uint32(len(specs))
        for spec in specs:
            w.stamp(sec, nanosec)  # header
            w.string(SEA_FRAME)
            w.string(MARKER_NS)
            w.int32(spec.mid)
            w.int32(spec.mtype)
            w.int32(spec.action)
            w.float64s((*spec.position, 0.0, 0.0, 0.0, 1.0))  # pose: position, orientation
            w.float64s(spec.scale)
            w.float32s(spec.color)
            w.stamp(0, 0)  # lifetime
            w.boolean(False)  # frame_locked
            for items, align in ((spec.points, 8), (spec.colors, 4)):
                if items is None:
                    w.empty_sequence()
                else:
                    w.sequence(items.astype("<f8" if align == 8 else "<f4"), align)
            w.string("")  # texture_resource
            w.stamp(0, 0)  # texture: header stamp, frame_id, format, data
            w.string("")
            w.string("")
            w.empty_sequence()
            w.empty_sequence()  # uv_coordinates
            w.string("")  # text
            w.string("")  # mesh_resource
            w.string("")  # mesh_file: filename, data
            w.empty_sequence()
            w.boolean(False)  # mesh_use_embedded_materials
        return w.getvalue()

    def check(self, profile: dict[str, Any], out: Any, scene: Scene, t_ns: int) -> None:
        """Raise EncoderError unless :meth:`encode` is rclpy's serialisation here: of the same
        length, read back as the same message. (Not compared byte for byte: rclpy leaves the
        alignment padding as it finds it in its buffer; this writer writes zeros.)"""
        from rclpy.serialization import deserialize_message, serialize_message

        from drillstring_sim.node.state import EncoderError

        ref = serialize_message(string_markers(profile, out, scene, tp.stamp_from_ns(t_ns)))
        got = self.encode(profile, out, scene, t_ns)
        if len(got) != len(ref) or deserialize_message(got, MarkerArray) != deserialize_message(
            ref, MarkerArray
        ):
            raise EncoderError(
                "rclpy serialises visualization_msgs/MarkerArray differently than expected"
            )


def rig_floor_offset(out: Any) -> tuple[float, float, float]:
    """Rig floor in ``sea_level``: (drift x, drift y, heave) applied over the last period."""
    return float(out.drift_x_m), float(out.drift_y_m), float(out.heave_m)


def transform(parent: str, child: str, xyz: tuple[float, float, float], stamp: Time) -> Any:
    """A ``geometry_msgs/TransformStamped`` (translation only, identity rotation)."""
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = xyz
    t.transform.rotation.w = 1.0
    return t


def static_transforms(stamp: Time) -> list[Any]:
    """world -> sea_level (identity)."""
    return [transform(WORLD_FRAME, SEA_FRAME, (0.0, 0.0, 0.0), stamp)]


def moving_transforms(out: Any, stamp: Time) -> list[Any]:
    """sea_level -> rig_floor at the platform position of ``out``."""
    return [transform(SEA_FRAME, RIG_FLOOR_FRAME, rig_floor_offset(out), stamp)]


def tf_message_class() -> type | None:
    """``tf2_msgs.msg.TFMessage`` where installed (any ROS 2 install), else None (PyPI wheels)."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


class View3D:
    """The 3-D view without ROS plumbing: its topics and the messages of each profile period.

    ``hook_load_n`` (the static hook load) sets the colour scale of the axial force. Topic names
    are table names (``string/markers`` relative, ``/tf`` and ``/tf_static`` absolute).
    """

    def __init__(self, cfg: Any, hook_load_n: float) -> None:
        self.cfg = cfg
        self.hook_load_n = hook_load_n
        self.tf_class = tf_message_class()
        self._scene: Scene | None = None
        # serialized messages (messages(serialized=True)): checked against rclpy on first use
        self._encoder: MarkerEncoder | None = MarkerEncoder()
        self._encoder_checked = False
        self.encoder_problem = ""  # why the markers are serialised by rclpy (empty: they are not)

    @property
    def has_tf(self) -> bool:
        """Whether /tf and /tf_static are produced (tf2_msgs importable)."""
        return self.tf_class is not None

    def topics(self) -> list[tuple[str, str, Any]]:
        """(name, type, topics.QosSpec) of each topic of the view."""
        result: list[tuple[str, str, Any]] = [(MARKERS_TOPIC, MARKER_ARRAY_TYPE, QOS_MARKERS)]
        if self.has_tf:
            result += [
                (TF_TOPIC, TF_MESSAGE_TYPE, QOS_TF),
                (TF_STATIC_TOPIC, TF_MESSAGE_TYPE, QOS_TF_STATIC),
            ]
        return result

    def static_messages(self, stamp: Time) -> list[tuple[str, Any]]:
        """(name, message): /tf_static (latched), once at start; empty without tf2_msgs."""
        if self.tf_class is None:
            return []
        return [(TF_STATIC_TOPIC, self.tf_class(transforms=static_transforms(stamp)))]

    def messages(
        self, profile: dict[str, Any], out: Any, stamp: Time, serialized: bool = False
    ) -> list[tuple[str, Any]]:
        """(name, message): the markers (and /tf) of one profile period; ``profile``
        (``Simulator.string_profile()``) must be of ``out``'s time. ``serialized``: the markers
        as their CDR bytes (:class:`MarkerEncoder`; the first call checks it against rclpy and,
        should they differ, serialises with rclpy from then on, saying why in
        :attr:`encoder_problem`)."""
        if abs(float(profile["t_s"]) - float(out.t_s)) > 1e-9:
            raise ValueError(
                f"string profile at t = {profile['t_s']!r} s does not belong to the outputs "
                f"at t = {out.t_s!r} s"
            )
        if self._scene is None:
            self._scene = Scene.from_model(self.cfg, profile, self.hook_load_n)
        markers: Any = None
        if serialized and self._encoder is not None:
            t_ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
            if not self._encoder_checked:
                self._encoder_checked = True
                try:
                    self._encoder.check(profile, out, self._scene, t_ns)
                except Exception as exc:  # EncoderError, or a message package that differs
                    self._encoder = None
                    self.encoder_problem = f"{type(exc).__name__}: {exc}"
            if self._encoder is not None:
                markers = self._encoder.encode(profile, out, self._scene, t_ns)
        if markers is None:
            markers = string_markers(profile, out, self._scene, stamp)
            if serialized:
                from rclpy.serialization import serialize_message

                markers = serialize_message(markers)
        result = [(MARKERS_TOPIC, markers)]
        if self.tf_class is not None:
            result.append((TF_TOPIC, self.tf_class(transforms=moving_transforms(out, stamp))))
        return result


def attach(sim_node: Any) -> View3D:
    """Add the 3-D view to a SimNode (before it starts): string/markers and /tf every
    ``markers_every`` periods (a live parameter), /tf_static once at the start; returns the
    view. Without tf2_msgs the markers only, which the log says once."""
    view = View3D(sim_node.cfg, sim_node.sim.info.hook_load_static_n)
    for name, msg_type, qos in view.topics():
        sim_node.register_output(name, msg_type, qos)
    reported = False

    def _produce(out: Any, t_ns: int, k: int) -> list[tuple[str, Any]]:
        """The view's messages of period k (every markers_every periods)."""
        nonlocal reported
        if k % sim_node.params.markers_every:
            return []
        stamp = tp.stamp_from_ns(t_ns)
        msgs = view.messages(sim_node.sim.string_profile(), out, stamp, serialized=True)
        if view.encoder_problem and not reported:
            reported = True
            sim_node.log.warning(
                f"string/markers serialised by rclpy (slower): {view.encoder_problem}"
            )
        return msgs

    sim_node.add_producer(_produce)
    sim_node.add_start_producer(lambda t_ns: view.static_messages(tp.stamp_from_ns(t_ns)))
    if not view.has_tf:
        sim_node.log.info(
            "tf2_msgs is not installed (no PyPI wheel): /tf and /tf_static are not "
            f"published; {sim_node.resolved[MARKERS_TOPIC]} is drawn in frame "
            f"{SEA_FRAME!r} without TF"
        )
    return view
