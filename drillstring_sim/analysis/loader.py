"""A simulator record as numpy arrays on one time base, from a bag or from model outputs.

:class:`Record` is what the metrics and figures work on. It is filled either from a bag written
by the project (offline ``run`` or the live node) through :func:`drillstring_sim.bag.read_bag`
(:func:`load_record`), or directly from the model's ``StepOutputs`` (:func:`record_from_outputs`,
used by ``validate``).

Conventions inside a :class:`Record` are the model's (docs/architecture.md): z down, so
``top_displacement_m`` is positive downward and ``stroke_m`` is the z-down compensator stroke; the
paper uses the same frame. Bag topics are REP-103 (z up, y = -y_model) and are converted back
here. The applied inputs keep their StepInputs meaning (heave up positive, drift x/y as on the
ROS side).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

# Bag topic (relative name, as in the architecture's topic table) -> Record field.
SCALAR_TOPICS: dict[str, str] = {
    "wob": "wob_n",
    "bit/speed": "bit_speed_rad_s",
    "bit/torque": "bit_torque_nm",
    "bit/twist": "bit_twist_rad",
    "top/tension": "top_tension_n",
    "top/torque": "top_torque_nm",
    "top/displacement": "top_displacement_m",
    "compensator/stroke": "stroke_m",
    "string/monitor_speed": "monitor_speed_rad_s",
    "string/monitor_twist": "monitor_twist_rad",
}
BOOL_TOPICS: dict[str, str] = {"bit/stick": "stick", "bit/bounce": "bounce"}
# Drilling ahead (issue 19): optional, None in bags written before it.
DRILLING_TOPICS: dict[str, str] = {
    "drilling/rop": "rop_m_s",
    "drilling/bit_depth": "bit_depth_m",
    "drilling/hole_depth": "hole_depth_m",
    "drilling/mse": "mse_pa",
}
JOINT_STATES_TOPIC = "joint_states"
BLOCK_JOINT = "block"
PROFILE_TOPIC = "seawater/lateral_profile"
INPUTS_TOPIC = "sim/applied_inputs"
STEP_INPUTS_TOPIC = "sim/step_inputs"  # node/session.py: what each period was given
TIME_BASE_TOPIC = "wob"
# Topics published up positive (REP-103) whose Record field is z-down.
_Z_UP_TOPICS = frozenset({"top/displacement"})


class RecordError(ValueError):
    """A bag or output list cannot be turned into a Record (what is missing, in which input)."""


@dataclass
class Record:
    """Time series of one simulation on a common time base ``t_s`` (model frame, SI units).

    Every array has the length of ``t_s`` (the stamps of the ``wob`` topic, or the outputs'
    model times), except the profiles. From a bag, topics with other stamps are interpolated
    onto ``t_s``; a missing topic gives NaN (named in ``meta["missing_topics"]``).

    ======================================  =====================================================
    ``t_s``                                  time of each output period's end (s): the stamps
    ``wob_n``                                weight on bit (N, >= 0)
    ``bit_speed_rad_s``                      bit speed (rad/s, + drilling direction)
    ``bit_torque_nm``                        torque on bit (N m, + resisting)
    ``bit_twist_rad``                        bit angle minus top angle (rad)
    ``top_displacement_m``                   top axial displacement from the static state (m,
                                             z down: + downward)
    ``stroke_m``                             compensator stroke (m, z-down extension)
    ``mid_seawater_u_m``, ``..._speed_m_s``  lateral displacement and speed at the middle of the
                                             seawater section (from the 10 Hz profile)
    ``monitor_speed_rad_s``, ``..._twist``   speed and twist at numerics.monitor_depth_m
    ``top_tension_n``                        hook load (N)
    ``top_torque_nm``                        surface torque (N m, + driving forward)
    ``heave_m``, ``drift_x_m``, ``drift_y_m`` applied platform motion (m; heave up positive)
    ``rotary_speed_cmd_rad_s``               rotary speed command *applied* over the period (the
                                             plant's slew-limited input path; rad/s)
    ``compensator_force_cmd_n``              active compensator force applied (N, up positive)
    ``profile_t_s``, ``profile_z_m``,        lateral profile of the seawater section: times,
    ``profile_u_m``, ``profile_v_m``         depths, x and y displacement (rows: times)
    ``stick``, ``bounce``                    bit stuck / WOB = 0 flags (None: not recorded)
    ``meta``                                 source, missing topics
    ``contact_nodes``, ...                   hole section (model outputs only; None from a bag)
    ``top_drive_speed_rad_s``                the top drive's actual speed (rad/s): joint_states
                                             top_drive velocity (what the rig measures and the
                                             controllers read); None: not recorded
    ``rotary_speed_cmd_raw_rad_s``           the rotary speed command as sent (the controller's
                                             raw command, before the plant's slew limit), beside
                                             the applied one; NaN where no command was given (the
                                             configuration's embedded input drove the period)
    ``compensator_force_cmd_raw_n``          the active force command as sent, likewise
    ======================================  =====================================================

    The raw commands come from a node's ``/sim/step_inputs`` (what each period was given, the
    row of the period that ends at ``t_s``); the offline runner gives none (NaN).
    """

    t_s: np.ndarray
    wob_n: np.ndarray
    bit_speed_rad_s: np.ndarray
    bit_torque_nm: np.ndarray
    bit_twist_rad: np.ndarray
    top_displacement_m: np.ndarray
    stroke_m: np.ndarray
    mid_seawater_u_m: np.ndarray
    mid_seawater_u_speed_m_s: np.ndarray
    monitor_speed_rad_s: np.ndarray
    monitor_twist_rad: np.ndarray
    top_tension_n: np.ndarray
    top_torque_nm: np.ndarray
    heave_m: np.ndarray
    drift_x_m: np.ndarray
    drift_y_m: np.ndarray
    rotary_speed_cmd_rad_s: np.ndarray
    compensator_force_cmd_n: np.ndarray
    profile_t_s: np.ndarray
    profile_z_m: np.ndarray
    profile_u_m: np.ndarray  # (len(profile_t_s), len(profile_z_m))
    profile_v_m: np.ndarray
    stick: np.ndarray | None = None
    bounce: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    # hole section (model outputs only; None from a bag): wall contact and BHA lateral motion
    contact_nodes: np.ndarray | None = None
    contact_force_max_n: np.ndarray | None = None
    wall_torque_nm: np.ndarray | None = None
    hole_lateral_max_m: np.ndarray | None = None
    # drilling ahead (issue 19; None when the source has none): the period's cut, depths from
    # the rig floor, the block (height in its travel, up positive) and its velocity command
    rop_m_s: np.ndarray | None = None
    bit_depth_m: np.ndarray | None = None
    hole_depth_m: np.ndarray | None = None
    mse_pa: np.ndarray | None = None
    block_position_m: np.ndarray | None = None
    block_velocity_m_s: np.ndarray | None = None
    block_velocity_cmd_m_s: np.ndarray | None = None
    # the top drive as measured, and the raw commands beside the applied ones
    top_drive_speed_rad_s: np.ndarray | None = None
    rotary_speed_cmd_raw_rad_s: np.ndarray | None = None
    compensator_force_cmd_raw_n: np.ndarray | None = None

    @property
    def dt_s(self) -> float:
        """Sample interval (median spacing of ``t_s``)."""
        if self.t_s.size < 2:
            return float("nan")
        return float(np.median(np.diff(self.t_s)))

    @property
    def duration_s(self) -> float:
        """Record length as the spectra see it: number of samples times the sample interval."""
        return float(self.t_s.size * self.dt_s)

    @property
    def rotary_speed_rad_s(self) -> float:
        """Nominal rotary speed: median of the commanded speed over the record."""
        rot = self.rotary_speed_cmd_rad_s[np.isfinite(self.rotary_speed_cmd_rad_s)]
        return float(np.median(rot)) if rot.size else float("nan")

    def window(self, t_start_s: float | None = None, t_end_s: float | None = None) -> Record:
        """The part of the record with ``t_start_s <= t <= t_end_s`` (profiles cut likewise)."""
        lo = -np.inf if t_start_s is None else t_start_s
        hi = np.inf if t_end_s is None else t_end_s
        keep = (self.t_s >= lo - 1e-9) & (self.t_s <= hi + 1e-9)
        pkeep = (self.profile_t_s >= lo - 1e-9) & (self.profile_t_s <= hi + 1e-9)
        values: dict[str, Any] = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if name in ("profile_t_s", "profile_u_m", "profile_v_m"):
                values[name] = value[pkeep]
            elif name in ("profile_z_m", "meta"):
                values[name] = value
            elif value is None:
                values[name] = None
            else:
                values[name] = value[keep]
        return Record(**values)


def _series_value(msg: Any) -> float:
    return float(msg.data)


def _scalar_values(series: Any) -> np.ndarray:
    """A scalar topic's values: decoded ``data`` (read_bag's ``float64_arrays``) or from its
    messages."""
    data = getattr(series, "data", None)
    if isinstance(data, np.ndarray):
        return np.asarray(data, dtype=float)
    return np.array([_series_value(m) for m in series.messages], dtype=float)


def _topic_key(name: str, topics: Iterable[str]) -> str | None:
    """The stored topic whose name is ``name`` or ends with ``/name`` (any namespace)."""
    name = name.strip("/")
    matches = [t for t in topics if t.strip("/") == name or t.endswith("/" + name)]
    if not matches:
        return None
    return min(matches, key=len)


def _t_s(series: Any) -> np.ndarray:
    return np.asarray(series.t_ns, dtype=np.int64).astype(float) * 1e-9


def _resample(t_src: np.ndarray, y: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    if t_src.size == t_dst.size and np.allclose(t_src, t_dst, rtol=0.0, atol=1e-9):
        return y
    if t_src.size == 0:
        return np.full(t_dst.shape, np.nan)
    order = np.argsort(t_src, kind="stable")
    return np.interp(t_dst, t_src[order], y[order], left=np.nan, right=np.nan)


def _resample_nearest(t_src: np.ndarray, y: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """``y`` at the sample of ``t_src`` nearest each ``t_dst`` (within half a spacing, else
    NaN): for held values such as commands, which must not be interpolated across a NaN."""
    out = np.full(t_dst.shape, np.nan)
    if t_src.size == 0:
        return out
    order = np.argsort(t_src, kind="stable")
    ts, ys = t_src[order], y[order]
    idx = np.clip(np.searchsorted(ts, t_dst), 1, max(1, ts.size - 1))
    left = np.clip(idx - 1, 0, ts.size - 1)
    right = np.clip(idx, 0, ts.size - 1)
    pick = np.where(np.abs(ts[left] - t_dst) <= np.abs(ts[right] - t_dst), left, right)
    spacing = float(np.median(np.diff(ts))) if ts.size >= 2 else np.inf
    close = np.abs(ts[pick] - t_dst) <= 0.5 * spacing + 1e-9
    out[close] = ys[pick][close]
    return out


def _joint_value(msg: Any, joint: str, field_name: str) -> float:
    try:
        return float(getattr(msg, field_name)[list(msg.name).index(joint)])
    except (ValueError, IndexError):
        return float("nan")


def _mid_seawater(z_m: np.ndarray, profile_u_m: np.ndarray) -> np.ndarray:
    """Lateral u at the midpoint of the seawater section, interpolated along the profile."""
    if z_m.size == 0 or profile_u_m.size == 0:
        return np.full(profile_u_m.shape[0], np.nan)
    z_mid = 0.5 * (float(z_m.min()) + float(z_m.max()))
    order = np.argsort(z_m)
    return np.array([np.interp(z_mid, z_m[order], row[order]) for row in profile_u_m])


def record_from_topics(topics: Mapping[str, Any], source: str = "") -> Record:
    """Build a :class:`Record` from what :func:`drillstring_sim.bag.read_bag` returns.

    ``topics`` maps topic name to an object with ``t_ns`` (int array), ``msg_type`` and
    ``messages`` (deserialised). Topic names may carry a namespace (``/drillstring/wob``). The
    time base is the ``wob`` topic; other topics are linearly interpolated onto it when their
    stamps differ (the live node). Without ``string/monitor_twist`` the monitor twist is the
    integral of (monitor speed - rotary speed) from zero at the first sample (the model starts
    from zero twist). The mid-seawater lateral displacement comes from the 10 Hz profile
    (interpolated at the middle depth of the section) and its velocity from differentiating it.
    """
    key = _topic_key(TIME_BASE_TOPIC, topics)
    if key is None:
        raise RecordError(
            f"{source or 'bag'}: no '{TIME_BASE_TOPIC}' topic (topics: {sorted(topics)})"
        )
    t = _t_s(topics[key])
    if t.size < 2:
        raise RecordError(f"{source or 'bag'}: topic '{key}' has {t.size} message(s)")
    values: dict[str, Any] = {"t_s": t}
    missing: list[str] = []
    for name, attr in SCALAR_TOPICS.items():
        k = _topic_key(name, topics)
        if k is None:
            values[attr] = np.full(t.shape, np.nan)
            if name != "string/monitor_twist":
                missing.append(name)
            continue
        series = topics[k]
        y = _scalar_values(series)
        if name in _Z_UP_TOPICS:
            y = -y
        values[attr] = _resample(_t_s(series), y, t)
    for name, attr in BOOL_TOPICS.items():
        k = _topic_key(name, topics)
        if k is None:
            values[attr] = None
            continue
        series = topics[k]
        y = np.array([bool(m.data) for m in series.messages], dtype=float)
        values[attr] = _resample(_t_s(series), y, t) > 0.5

    for name, attr in DRILLING_TOPICS.items():
        k = _topic_key(name, topics)
        if k is None:
            values[attr] = None
            continue
        series = topics[k]
        values[attr] = _resample(_t_s(series), _scalar_values(series), t)
    values["block_position_m"] = values["block_velocity_m_s"] = None
    k = _topic_key(JOINT_STATES_TOPIC, topics)
    if k is not None and topics[k].messages and BLOCK_JOINT in topics[k].messages[0].name:
        series = topics[k]
        i = list(series.messages[0].name).index(BLOCK_JOINT)
        ts = _t_s(series)
        pos = np.array([m.position[i] for m in series.messages], dtype=float)
        vel = np.array([m.velocity[i] for m in series.messages], dtype=float)
        values["block_position_m"] = _resample(ts, pos, t)
        values["block_velocity_m_s"] = _resample(ts, vel, t)

    # Applied inputs: Float64MultiArray [t, heave, dx, dy, rot, force(, block velocity)].
    k = _topic_key(INPUTS_TOPIC, topics)
    input_names = (
        "heave_m",
        "drift_x_m",
        "drift_y_m",
        "rotary_speed_cmd_rad_s",
        "compensator_force_cmd_n",
    )
    values["block_velocity_cmd_m_s"] = None
    if k is None:
        missing.append(INPUTS_TOPIC)
        for attr in input_names:
            values[attr] = np.full(t.shape, np.nan)
    else:
        series = topics[k]
        if series.messages and len(series.messages[0].data) >= 7:
            block = np.array([m.data[6] for m in series.messages], dtype=float)
            values["block_velocity_cmd_m_s"] = _resample(_t_s(series), block, t)
        rows = np.array([list(m.data)[:6] for m in series.messages], dtype=float)
        if rows.ndim != 2 or rows.shape[1] < 6:
            raise RecordError(
                f"{source or 'bag'}: '{k}' messages must hold 6 values "
                "[t, heave, dx, dy, rot, force]"
            )
        ts = _t_s(series)
        for col, attr in enumerate(input_names, start=1):
            values[attr] = _resample(ts, rows[:, col], t)

    # Lateral profile: nav_msgs/Path in frame sea_level (REP-103: z up, y = -y_model).
    k = _topic_key(PROFILE_TOPIC, topics)
    if k is None or len(topics[k].messages) == 0:
        missing.append(PROFILE_TOPIC)
        values.update(
            profile_t_s=np.zeros(0),
            profile_z_m=np.zeros(0),
            profile_u_m=np.zeros((0, 0)),
            profile_v_m=np.zeros((0, 0)),
        )
        values["mid_seawater_u_m"] = np.full(t.shape, np.nan)
        values["mid_seawater_u_speed_m_s"] = np.full(t.shape, np.nan)
    else:
        series = topics[k]
        pt = _t_s(series)
        first = series.messages[0].poses
        z = np.array([-p.pose.position.z for p in first], dtype=float)
        u = np.array([[p.pose.position.x for p in m.poses] for m in series.messages], dtype=float)
        v = np.array([[-p.pose.position.y for p in m.poses] for m in series.messages], dtype=float)
        if u.ndim != 2 or u.shape[1] != z.size:
            raise RecordError(f"{source or 'bag'}: '{k}' messages do not all have {z.size} poses")
        values.update(profile_t_s=pt, profile_z_m=z, profile_u_m=u, profile_v_m=v)
        u_mid = _mid_seawater(z, u)
        du = np.gradient(u_mid, pt) if pt.size >= 2 else np.zeros_like(u_mid)
        values["mid_seawater_u_m"] = _resample(pt, u_mid, t)
        values["mid_seawater_u_speed_m_s"] = _resample(pt, du, t)

    # The top drive as measured: joint_states, top_drive velocity (measurements.JOINT_FIELDS).
    k = _topic_key(JOINT_STATES_TOPIC, topics)
    values["top_drive_speed_rad_s"] = None
    if k is not None and len(topics[k].messages):
        series = topics[k]
        speed = np.array(
            [_joint_value(m, "top_drive", "velocity") for m in series.messages], dtype=float
        )
        values["top_drive_speed_rad_s"] = _resample(_t_s(series), speed, t)
    # The raw commands: /sim/step_inputs rows, stamped at the start of their period.
    k = _topic_key(STEP_INPUTS_TOPIC, topics)
    for attr in ("rotary_speed_cmd_raw_rad_s", "compensator_force_cmd_raw_n"):
        values[attr] = np.full(t.shape, np.nan)
    if k is not None and len(topics[k].messages):
        series = topics[k]
        rows = np.array([list(m.data)[:6] for m in series.messages], dtype=float)
        if rows.ndim == 2 and rows.shape[1] >= 6 and t.size >= 2:
            t_end = _t_s(series) + float(np.median(np.diff(t)))
            for col, attr in (
                (4, "rotary_speed_cmd_raw_rad_s"),
                (5, "compensator_force_cmd_raw_n"),
            ):
                values[attr] = _resample_nearest(t_end, rows[:, col], t)

    if np.all(np.isnan(values["monitor_twist_rad"])):
        rel = values["monitor_speed_rad_s"] - values["rotary_speed_cmd_rad_s"]
        if np.all(np.isfinite(rel)):
            dt = np.diff(t)
            values["monitor_twist_rad"] = np.concatenate(
                ([0.0], np.cumsum(0.5 * (rel[1:] + rel[:-1]) * dt))
            )
    values["meta"] = {"source": source, "missing_topics": missing}
    return Record(**values)


def load_record(path: str | Path) -> Record:
    """Load a bag folder or a ``.mcap`` file written by the project into a :class:`Record`.

    Only the topics a Record holds are read, in one pass over the bag; the Float64 ones are
    decoded straight from their CDR bytes (``read_bag``'s ``float64_arrays``), the others go
    through rclpy: a long live session's bag (millions of messages) loads without its markers,
    wrenches and diagnostics in memory.
    """
    from drillstring_sim.bag import read_bag
    from drillstring_sim.bag.reader import topic_names

    path = Path(path)
    if not path.exists():
        raise RecordError(f"bag {path} does not exist")
    keys = record_topic_keys(topic_names(path))
    topics = read_bag(path, keys, float64_arrays=True) if keys else {}
    return record_from_topics(topics, source=str(path))


RECORD_TOPICS: tuple[str, ...] = (
    *SCALAR_TOPICS, *BOOL_TOPICS, INPUTS_TOPIC, PROFILE_TOPIC, *DRILLING_TOPICS,
    JOINT_STATES_TOPIC, STEP_INPUTS_TOPIC,
)  # fmt: skip


def record_topic_keys(names: Iterable[str], extra: Iterable[str] = ()) -> list[str]:
    """The stored topic names (any namespace) a :class:`Record` is built from, and those of
    ``extra`` (relative names): what to read of a bag with ``names`` for it."""
    names = list(names)
    wanted = (*RECORD_TOPICS, *extra)
    return sorted({k for rel in wanted if (k := _topic_key(rel, names)) is not None})


_OUTPUT_SCALARS: tuple[str, ...] = (
    "wob_n",
    "bit_speed_rad_s",
    "bit_torque_nm",
    "bit_twist_rad",
    "top_displacement_m",
    "stroke_m",
    "mid_seawater_u_m",
    "mid_seawater_u_speed_m_s",
    "monitor_speed_rad_s",
    "monitor_twist_rad",
    "top_tension_n",
    "top_torque_nm",
    "heave_m",
    "drift_x_m",
    "drift_y_m",
    "rotary_speed_cmd_rad_s",
    "compensator_force_cmd_n",
)


_HOLE_SERIES = ("contact_nodes", "contact_force_max_n", "wall_torque_nm", "hole_lateral_max_m")
# StepOutputs field -> Record field (drilling ahead, issue 19)
_DRILLING_SERIES = {
    "rop_m_s": "rop_m_s",
    "bit_depth_m": "bit_depth_m",
    "hole_depth_m": "hole_depth_m",
    "mse_pa": "mse_pa",
    "block_position_m": "block_position_m",
    "block_velocity_m_s": "block_velocity_m_s",
}


class OutputCollector:
    """Accumulates ``StepOutputs`` into arrays; profiles every ``profile_every`` outputs.

    Used by ``validate`` (and usable by anything that steps the model): keeps only what the
    analysis needs, so a 240 s run at 100 Hz output costs a few MB.
    """

    def __init__(self, profile_every: int = 10) -> None:
        self.profile_every = max(1, int(profile_every))
        self._t: list[float] = []
        self._scalars: dict[str, list[float]] = {name: [] for name in _OUTPUT_SCALARS}
        self._stick: list[bool] = []
        self._bounce: list[bool] = []
        self._pt: list[float] = []
        self._pu: list[np.ndarray] = []
        self._pv: list[np.ndarray] = []
        self._pz: np.ndarray | None = None
        self._hole: dict[str, list[float]] = {name: [] for name in _HOLE_SERIES}
        self._drilling: dict[str, list[float]] = {name: [] for name in _DRILLING_SERIES}
        self._top_speed: list[float] = []
        self._raw_rotary: list[float] = []
        self._raw_force: list[float] = []

    def add(self, out: Any, given: Mapping[str, float] | None = None) -> None:
        """Append one ``StepOutputs``; ``given``: the plant inputs the period was given as sent
        (StepInputs fields, as a node's ``/sim/step_inputs`` row: a closed loop's commands,
        before the plant's slew limits), for the record's raw commands (None: none, NaN)."""
        n = len(self._t)
        given = given or {}
        self._raw_rotary.append(float(given.get("rotary_speed_rad_s", float("nan"))))
        self._raw_force.append(float(given.get("compensator_force_n", float("nan"))))
        self._t.append(float(out.t_s))
        for name in _OUTPUT_SCALARS:
            value = getattr(out, name, None)
            self._scalars[name].append(float("nan") if value is None else float(value))
        self._stick.append(bool(out.stick))
        self._bounce.append(bool(out.bounce))
        self._top_speed.append(float(getattr(out, "rotary_speed_rad_s", float("nan"))))
        for name in _HOLE_SERIES:
            value = getattr(out, name, None)
            self._hole[name].append(float("nan") if value is None else float(value))
        for name in _DRILLING_SERIES:
            value = getattr(out, name, None)
            self._drilling[name].append(float("nan") if value is None else float(value))
        if n % self.profile_every == 0:
            if self._pz is None:
                self._pz = np.asarray(out.lateral_z_m, dtype=float).copy()
            self._pt.append(float(out.t_s))
            self._pu.append(np.asarray(out.lateral_u_m, dtype=float).copy())
            self._pv.append(np.asarray(out.lateral_v_m, dtype=float).copy())

    def record(self, meta: dict[str, Any] | None = None) -> Record:
        """The accumulated :class:`Record`."""
        if len(self._t) < 2:
            raise RecordError(f"need at least 2 outputs, got {len(self._t)}")
        nz = 0 if self._pz is None else self._pz.size
        values: dict[str, Any] = {
            name: np.asarray(v, dtype=float) for name, v in self._scalars.items()
        }
        values.update(
            t_s=np.asarray(self._t, dtype=float),
            profile_t_s=np.asarray(self._pt, dtype=float),
            profile_z_m=np.zeros(0) if self._pz is None else self._pz,
            profile_u_m=np.asarray(self._pu, dtype=float).reshape(len(self._pt), nz),
            profile_v_m=np.asarray(self._pv, dtype=float).reshape(len(self._pt), nz),
            stick=np.asarray(self._stick, dtype=bool),
            bounce=np.asarray(self._bounce, dtype=bool),
            meta=dict(meta or {}),
        )
        for name, series in self._hole.items():
            values[name] = np.asarray(series, dtype=float)
        for name, series in self._drilling.items():
            x = np.asarray(series, dtype=float)
            values[_DRILLING_SERIES[name]] = None if np.all(np.isnan(x)) else x
        values["top_drive_speed_rad_s"] = np.asarray(self._top_speed, dtype=float)
        # the commands as sent (NaN where none was: the embedded inputs drove the period, as
        # in the offline runner)
        values["rotary_speed_cmd_raw_rad_s"] = np.asarray(self._raw_rotary, dtype=float)
        values["compensator_force_cmd_raw_n"] = np.asarray(self._raw_force, dtype=float)
        return Record(**values)


def record_from_outputs(
    outputs: Iterable[Any], profile_every: int = 10, meta: dict[str, Any] | None = None
) -> Record:
    """Build a :class:`Record` from a sequence of model ``StepOutputs``."""
    collector = OutputCollector(profile_every=profile_every)
    for out in outputs:
        collector.add(out)
    return collector.record(meta)
