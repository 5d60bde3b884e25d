"""What the dashboard shows, as data: the rig-floor figures, their strip charts, the string, the
diagnostics (no ROS, no web library).

One :class:`RigState` is fed by the live client (view/live.py, from the node's topics) or by a
recording (view/playback.py) through the same methods, with the messages' sim-time stamps, and
read by every browser session (view/app.py). It holds:

- the newest value of each signal of :data:`SIGNALS` with its stamp (the readouts);
- per signal two :class:`~drillstring_sim.view.series.StripBuffer` (60 s in 0.1 s buckets,
  10 min in 1 s buckets), on a time axis in seconds from the session's start (the node's time
  base at start, from ``sim/config``; else the first stamp);
- the seawater section's lateral profile (``seawater/lateral_profile``) and the whole string
  with its wall contacts and the hole (``string/markers``);
- the /diagnostics statuses (level, message, values), the clock mode and pause state, the
  input rejections the node reported, and the ``sim/events`` markers.

Messages are read by attribute (duck typing), so a deserialised rclpy message and a bag's
message are the same to it. The values are SI as published; units are the display's concern.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import yaml

from drillstring_sim.view import series as sr

# Joint names of joint_states (topics.JOINT_NAMES; `block` comes with the drilling issue).
TOP_JOINT, BIT_JOINT, COMP_JOINT, BLOCK_JOINT = "top_drive", "bit", "compensator", "block"
# sim/applied_inputs layout (topics.APPLIED_INPUTS_FIELDS): [t, heave, dx, dy, rotary, force]
APPLIED_INDEX = {"heave": 1, "rotary_cmd": 4, "force_cmd": 5}
# string/markers ids (node/visual.py): the string line strip, the contact spheres, the hole
MARKER_STRING, MARKER_CONTACTS, MARKER_HOLE = 0, 1, 2
DIAG_LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


@dataclass(frozen=True)
class Signal:
    """One figure of the rig floor: its name, label, quantity (units.QUANTITIES) and group."""

    name: str
    label: str
    quantity: str
    group: str  # "rig" | "drilling" | "stick"


SIGNALS: tuple[Signal, ...] = (
    Signal("hook_load", "Hook load", "force", "rig"),
    Signal("wob", "WOB", "force", "rig"),
    Signal("surface_torque", "Surface torque", "torque", "rig"),
    Signal("top_speed", "Top drive", "speed", "rig"),
    Signal("bit_speed", "Bit", "speed", "rig"),
    Signal("stroke", "Compensator stroke", "length", "rig"),
    Signal("heave", "Heave", "length", "rig"),
    Signal("rotary_cmd", "Rotary set-point (applied)", "speed", "rig"),
    Signal("force_cmd", "Active compensator force (applied)", "force", "rig"),
    Signal("stick", "Bit in stick", "fraction", "stick"),
    Signal("rop", "ROP", "rate", "drilling"),
    Signal("bit_depth", "Bit depth", "depth", "drilling"),
    Signal("hole_depth", "Hole depth", "depth", "drilling"),
    Signal("block_position", "Block position", "length", "drilling"),
    Signal("mse", "MSE", "pressure", "drilling"),
)
SIGNAL_BY_NAME: dict[str, Signal] = {s.name: s for s in SIGNALS}
DRILLING_SIGNALS: tuple[str, ...] = tuple(s.name for s in SIGNALS if s.group == "drilling")

# Float64 / Bool topics (table names) -> signal. The drilling topics are those agreed for
# issue 19 (/work STATUS "Agreed interfaces"): shown once they publish.
SCALAR_TOPICS: dict[str, str] = {
    "bit/stick": "stick",
    "drilling/rop": "rop",
    "drilling/bit_depth": "bit_depth",
    "drilling/hole_depth": "hole_depth",
    "drilling/mse": "mse",
}


@dataclass
class StringView:
    """The string as last drawn: node positions in ``sea_level`` (REP-103, z up, m), the
    contact mask, the hole (top and bottom depth, diameter) and the stamp."""

    t_ns: int
    x_m: np.ndarray
    y_m: np.ndarray
    depth_m: np.ndarray  # positive down (= -z)
    contact: np.ndarray
    hole_top_m: float
    hole_bottom_m: float
    hole_diameter_m: float


@dataclass
class ProfileView:
    """``seawater/lateral_profile``: depth (m, down) and the lateral offsets x, y (m)."""

    t_ns: int
    depth_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray


@dataclass
class DiagStatus:
    """One /diagnostics status as last received."""

    name: str
    level: int
    message: str
    values: dict[str, str]
    t_ns: int

    @property
    def level_name(self) -> str:
        return DIAG_LEVELS.get(self.level, str(self.level))


@dataclass
class Readout:
    """The newest sample of a signal: stamp (sim time, ns) and SI value."""

    t_ns: int
    value: float


@dataclass
class Strips:
    """The two windows of one signal."""

    short: sr.StripBuffer = field(
        default_factory=lambda: sr.StripBuffer(
            sr.SHORT_BUCKET_S, round(sr.SHORT_WINDOW_S / sr.SHORT_BUCKET_S)
        )
    )
    long: sr.StripBuffer = field(
        default_factory=lambda: sr.StripBuffer(
            sr.LONG_BUCKET_S, round(sr.LONG_WINDOW_S / sr.LONG_BUCKET_S)
        )
    )

    def add(self, t_s: float, value: float) -> None:
        self.short.add(t_s, value)
        self.long.add(t_s, value)

    def window(self, name: str) -> sr.StripBuffer:
        return self.short if name == "short" else self.long


def level_of(status: Any) -> int:
    """A DiagnosticStatus level as an int (rclpy gives one byte)."""
    lvl = status.level
    return lvl[0] if isinstance(lvl, (bytes, bytearray)) else int(lvl)


def stamp_ns(header_stamp: Any) -> int:
    """builtin_interfaces/Time -> ns."""
    return int(header_stamp.sec) * 1_000_000_000 + int(header_stamp.nanosec)


def joint_values(msg: Any) -> dict[str, float]:
    """The rig-floor signals carried by one ``joint_states`` (by joint name, so that a joint
    added later, such as ``block``, does not shift the others): top-drive and bit speed,
    surface torque (top drive effort), stroke and hook load (compensator position and effort),
    block position (``block`` position)."""
    names = list(msg.name)
    pos, vel, eff = list(msg.position), list(msg.velocity), list(msg.effort)

    def get(arr: list[float], joint: str) -> float | None:
        try:
            i = names.index(joint)
        except ValueError:
            return None
        return float(arr[i]) if i < len(arr) else None

    out: dict[str, float | None] = {
        "top_speed": get(vel, TOP_JOINT),
        "bit_speed": get(vel, BIT_JOINT),
        "surface_torque": get(eff, TOP_JOINT),
        "stroke": get(pos, COMP_JOINT),
        "hook_load": get(eff, COMP_JOINT),
        "block_position": get(pos, BLOCK_JOINT),
    }
    return {k: v for k, v in out.items() if v is not None}


def applied_values(data: Any) -> dict[str, float]:
    """Heave, rotary set-point and active force applied, from ``sim/applied_inputs`` data."""
    d = list(data)
    return {k: float(d[i]) for k, i in APPLIED_INDEX.items() if i < len(d)}


def string_from_markers(msg: Any) -> StringView | None:
    """The string, its contacts and the hole from one ``string/markers`` MarkerArray; None
    when the array has no string line (another publisher's markers)."""
    by_id = {int(m.id): m for m in msg.markers}
    line = by_id.get(MARKER_STRING)
    if line is None or not line.points:
        return None
    pts = np.array([(p.x, p.y, p.z) for p in line.points], dtype=float)
    contact = np.zeros(len(pts), dtype=bool)
    spheres = by_id.get(MARKER_CONTACTS)
    if spheres is not None and int(spheres.action) == 0 and spheres.points:
        cp = np.array([(p.x, p.y, p.z) for p in spheres.points], dtype=float)
        # the spheres sit on string nodes: mark the nodes they coincide with
        for q in cp:
            contact |= np.all(np.abs(pts - q) < 1e-9, axis=1)
    hole = by_id.get(MARKER_HOLE)
    if hole is not None:
        length = float(hole.scale.z)
        centre = -float(hole.pose.position.z)
        top, bottom, diam = centre - 0.5 * length, centre + 0.5 * length, float(hole.scale.x)
    else:
        top = bottom = diam = math.nan
    return StringView(
        stamp_ns(line.header.stamp), pts[:, 0], pts[:, 1], -pts[:, 2], contact, top, bottom, diam
    )


def profile_from_path(msg: Any) -> ProfileView:
    """``seawater/lateral_profile`` (nav_msgs/Path, z = -depth, x = u, y = -v)."""
    pts = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in msg.poses])
    if pts.size == 0:
        pts = np.zeros((0, 3))
    return ProfileView(stamp_ns(msg.header.stamp), -pts[:, 2], pts[:, 0], pts[:, 1])


class RigState:
    """The dashboard's data, shared by its feed (one thread) and the browser sessions."""

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self.generation = 0  # a new session of the node (or a cleared state): redraw all
        self._reset()

    def _reset(self) -> None:
        self.readouts: dict[str, Readout] = {}
        self.strips: dict[str, Strips] = {s.name: Strips() for s in SIGNALS}
        self.t0_ns: int | None = None  # origin of the strip-chart time axis
        self.latest_ns: int | None = None  # newest stamp seen (sim time)
        self.time_base_ns: int | None = None  # sim time at model time 0 (sim/config, events)
        self.config: dict[str, Any] | None = None
        self.profile: ProfileView | None = None
        self.string: StringView | None = None
        self.diagnostics: dict[str, DiagStatus] = {}
        self.events: deque[dict[str, Any]] = deque(maxlen=50)
        self.rejections: deque[str] = deque(maxlen=20)  # node's input refusals, newest last
        self.version = 0  # bumped by every change a display may redraw
        self.profile_version = 0
        self.string_version = 0
        self.diag_version = 0

    # -- feeding ------------------------------------------------------------------------------
    def _origin(self, t_ns: int) -> float:
        """Seconds of ``t_ns`` on the strip-chart axis (the first stamp fixes the origin when
        sim/config has not)."""
        if self.t0_ns is None:
            self.t0_ns = t_ns
        if self.latest_ns is None or t_ns > self.latest_ns:
            self.latest_ns = t_ns
        return (t_ns - self.t0_ns) * 1e-9

    def add(self, name: str, t_ns: int, value: float) -> None:
        """One sample of signal ``name`` at sim time ``t_ns`` (SI)."""
        with self.lock:
            t = self._origin(t_ns)
            v = float(value)
            self.readouts[name] = Readout(t_ns, v)
            self.strips[name].add(t, v)
            self.version += 1

    def add_many(self, t_ns: int, values: dict[str, float]) -> None:
        """Several signals of one stamped message."""
        with self.lock:
            for name, v in values.items():
                self.add(name, t_ns, v)

    def add_joint_states(self, msg: Any, t_ns: int | None = None) -> None:
        self.add_many(stamp_ns(msg.header.stamp) if t_ns is None else t_ns, joint_values(msg))

    def add_bit_wrench(self, msg: Any, t_ns: int | None = None) -> None:
        """``bit/wrench``: force.z = WOB."""
        t = stamp_ns(msg.header.stamp) if t_ns is None else t_ns
        self.add("wob", t, float(msg.wrench.force.z))

    def add_applied(self, msg: Any, t_ns: int | None = None) -> None:
        """``sim/applied_inputs`` (its first value is the stamp time in s)."""
        d = list(msg.data)
        t = round(d[0] * 1e9) if t_ns is None else t_ns
        self.add_many(t, applied_values(d))

    def add_scalar_topic(self, topic: str, t_ns: int, value: float) -> None:
        """A Float64 / Bool topic of :data:`SCALAR_TOPICS` (table name)."""
        self.add(SCALAR_TOPICS[topic], t_ns, float(value))

    def set_profile(self, profile: ProfileView) -> None:
        with self.lock:
            self.profile = profile
            self.profile_version += 1

    def set_string(self, view: StringView | None) -> None:
        if view is None:
            return
        with self.lock:
            self.string = view
            self.string_version += 1

    def set_config(self, text: str) -> None:
        """``sim/config`` (YAML): the time base at start fixes the chart origin."""
        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError:
            return
        if not isinstance(doc, dict):
            return
        with self.lock:
            if self.config is not None and doc != self.config:
                # the node was restarted (or another one took its name): a new time axis
                self._reset()
                self.generation += 1
            self.config = doc
            tb = doc.get("time_base_ns")
            if isinstance(tb, int):
                self.time_base_ns = tb
                if self.t0_ns is None or self.t0_ns > tb:
                    self.t0_ns = tb
            self.version += 1

    def add_event(self, text: str) -> None:
        """A ``sim/events`` marker (reset / snapshot / restore / solver_error)."""
        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError:
            return
        if not isinstance(doc, dict):
            return
        with self.lock:
            self.events.append(doc)
            tb = doc.get("time_base_ns")
            if isinstance(tb, int):
                self.time_base_ns = tb
            self.version += 1

    def set_diagnostics(self, msg: Any, t_ns: int | None = None) -> None:
        """One /diagnostics array: every status by name; input refusals are kept."""
        t = stamp_ns(msg.header.stamp) if t_ns is None else t_ns
        with self.lock:
            for s in msg.status:
                st = DiagStatus(
                    str(s.name),
                    level_of(s),
                    str(s.message),
                    {str(kv.key): str(kv.value) for kv in s.values},
                    t,
                )
                old = self.diagnostics.get(st.name)
                self.diagnostics[st.name] = st
                if st.name.endswith(": inputs") and "rejected input" in st.message:
                    if old is None or old.message != st.message or old.t_ns != t:
                        self.rejections.append(st.message)
            self.diag_version += 1
            self.version += 1

    def clear(self) -> None:
        """Forget everything (a new session): every display redraws from scratch."""
        with self.lock:
            self._reset()
            self.generation += 1

    # -- reading ------------------------------------------------------------------------------
    def model_time_s(self) -> float | None:
        """Model time of the newest sample (sim time minus the time base), s."""
        if self.latest_ns is None or self.time_base_ns is None:
            return None
        return (self.latest_ns - self.time_base_ns) * 1e-9

    def clock(self) -> dict[str, str]:
        """The node's clock status values (clock_mode, paused, ...); {} before the first."""
        for name, st in self.diagnostics.items():
            if name.endswith(": clock"):
                return dict(st.values, message=st.message)
        return {}

    def has_drilling(self) -> bool:
        """Whether any drilling figure has arrived (issue 19's topics or the block joint)."""
        return any(n in self.readouts for n in DRILLING_SIGNALS)

    def window_stats(self, name: str, window: str) -> sr.WindowStats:
        """Exact statistics of a signal over the chosen window up to its newest sample."""
        strip = self.strips[name].window(window)
        span = sr.SHORT_WINDOW_S if window == "short" else sr.LONG_WINDOW_S
        if self.latest_ns is None or self.t0_ns is None:
            return sr.WindowStats(0, math.nan, math.nan, math.nan)
        now = (self.latest_ns - self.t0_ns) * 1e-9
        return sr.window_stats(strip.buckets_from(now - span))

    def stick_slip(self, window: str) -> tuple[float, float]:
        """(stick fraction, stick-slip severity) over the window."""
        stick = self.window_stats("stick", window)
        speed = self.window_stats("bit_speed", window)
        return stick.mean, sr.stick_slip_severity(speed)

    def input_limits(self) -> dict[str, float]:
        """The configuration's input ranges (``inputs`` section of sim/config), for hints."""
        cfg = (self.config or {}).get("config") or {}
        inputs = cfg.get("inputs") or {}
        return {k: float(v) for k, v in inputs.items() if isinstance(v, (int, float))}

    def well(self) -> dict[str, Any]:
        """The configuration's ``well`` and ``string`` sections (for the wall of the hole)."""
        cfg = (self.config or {}).get("config") or {}
        return {"well": cfg.get("well") or {}, "string": cfg.get("string") or {}}

    def clearance_m(self, depth_m: np.ndarray) -> np.ndarray:
        """Radial room of the pipe centre in the hole at each depth: hole radius minus the
        pipe's outer radius there (segments of the config, top to bottom); NaN unknown."""
        w = self.well()
        hole_d = w["well"].get("hole_diameter_m")
        segs = w["string"].get("segments") or []
        out = np.full(np.shape(depth_m), np.nan)
        if not hole_d or not segs:
            return out
        top = 0.0
        for seg in segs:
            length, od = float(seg.get("length_m", 0.0)), float(seg.get("od_m", 0.0))
            sel = (depth_m >= top) & (depth_m <= top + length)
            out[sel] = 0.5 * (float(hole_d) - od)
            top += length
        return out
