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
``StepOutputs``; :class:`View3D` gives the topics and the messages of a period by name;
``sim_node`` registers those topics as extra outputs (``SimNode.register_output``), so they are
published and recorded with the period's stamp like every other output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, TransformStamped
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from drillstring_sim import topics as tp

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


def force_color(force_n: float, scale_n: float) -> ColorRGBA:
    """Colour of an axial force: blue (compression) - green (zero) - red (tension), saturated
    at ``scale_n``."""
    x = max(-1.0, min(1.0, force_n / scale_n)) if math.isfinite(force_n) else 0.0
    if x >= 0.0:
        return ColorRGBA(r=x, g=1.0 - x, b=0.0, a=1.0)
    return ColorRGBA(r=0.0, g=1.0 + x, b=-x, a=1.0)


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


def _marker(mid: int, mtype: int, stamp: Time, frame: str) -> Marker:
    m = Marker()
    m.header.stamp = stamp
    m.header.frame_id = frame
    m.ns = MARKER_NS
    m.id = mid
    m.type = mtype
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.lifetime = Duration(sec=0, nanosec=0)  # until replaced
    return m


def _box(
    mid: int, stamp: Time, center: tuple[float, float, float], size: tuple[float, float, float]
) -> Marker:
    m = _marker(mid, Marker.CUBE, stamp, SEA_FRAME)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = center
    m.scale.x, m.scale.y, m.scale.z = size
    return m


def string_markers(profile: dict[str, Any], out: Any, scene: Scene, stamp: Time) -> MarkerArray:
    """The MarkerArray of one profile period (see the module docstring)."""
    pts = string_points(profile)
    if not np.all(np.isfinite(pts)):
        raise ValueError("string profile holds non-finite positions")
    forces = node_forces(profile["axial_force_n"])
    contact = np.asarray(profile["contact"], dtype=bool)
    points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in pts]

    line = _marker(ID_STRING, Marker.LINE_STRIP, stamp, SEA_FRAME)
    line.scale.x = LINE_WIDTH_M
    line.color = _color((1.0, 1.0, 1.0, 1.0))
    line.points = points
    contact_color = _color(CONTACT_RGBA)
    line.colors = [
        contact_color if c else force_color(float(f), scene.force_scale_n)
        for f, c in zip(forces, contact, strict=True)
    ]

    spheres = _marker(ID_CONTACTS, Marker.SPHERE_LIST, stamp, SEA_FRAME)
    spheres.scale.x = spheres.scale.y = spheres.scale.z = CONTACT_SPHERE_M
    spheres.color = contact_color
    spheres.points = [p for p, c in zip(points, contact, strict=True) if c]
    if not spheres.points:
        spheres.action = Marker.DELETE  # nothing touches the wall: remove the last spheres

    hole_len = max(scene.bit_depth_m - scene.water_depth_m, 0.0)
    hole = _marker(ID_HOLE, Marker.CYLINDER, stamp, SEA_FRAME)
    hole.pose.position.z = -(scene.water_depth_m + 0.5 * hole_len)
    hole.scale.x = hole.scale.y = scene.hole_diameter_m
    hole.scale.z = hole_len
    hole.color = _color(HOLE_RGBA)

    sea = _box(
        ID_SEA, stamp, (0.0, 0.0, 0.0), (SURFACE_SIZE_M, SURFACE_SIZE_M, SURFACE_THICKNESS_M)
    )
    sea.color = _color(SEA_RGBA)
    seabed = _box(
        ID_SEABED,
        stamp,
        (0.0, 0.0, -scene.water_depth_m),
        (SURFACE_SIZE_M, SURFACE_SIZE_M, SURFACE_THICKNESS_M),
    )
    seabed.color = _color(SEABED_RGBA)
    x, y, z = rig_floor_offset(out)
    platform = _box(ID_PLATFORM, stamp, (x, y, z + 0.5 * PLATFORM_SIZE_M[2]), PLATFORM_SIZE_M)
    platform.color = _color(PLATFORM_RGBA)
    return MarkerArray(markers=[line, spheres, hole, sea, seabed, platform])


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

    def messages(self, profile: dict[str, Any], out: Any, stamp: Time) -> list[tuple[str, Any]]:
        """(name, message): the markers (and /tf) of one profile period; ``profile``
        (``Simulator.string_profile()``) must be of ``out``'s time."""
        if abs(float(profile["t_s"]) - float(out.t_s)) > 1e-9:
            raise ValueError(
                f"string profile at t = {profile['t_s']!r} s does not belong to the outputs "
                f"at t = {out.t_s!r} s"
            )
        if self._scene is None:
            self._scene = Scene.from_model(self.cfg, profile, self.hook_load_n)
        result = [(MARKERS_TOPIC, string_markers(profile, out, self._scene, stamp))]
        if self.tf_class is not None:
            result.append((TF_TOPIC, self.tf_class(transforms=moving_transforms(out, stamp))))
        return result
