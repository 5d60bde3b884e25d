"""A recording played back on the dashboard: ``drillstring-sim dashboard BAG`` (no web library).

:class:`Recording` reads a bag of ``sim_node`` (or of ``drillstring-sim run``) with the
project's bag reader (chunk CRCs checked) into per-signal arrays on the bag's log time, which is
the sim time of the one time base. :meth:`Recording.state_at` gives the :class:`RigState` the
live dashboard would have held at that moment: the newest value of every signal at or before
it, both strip-chart windows decimated with the live buckets' edges
(:func:`~drillstring_sim.view.series.decimate`), the newest profile, string and /diagnostics.
So moving the time slider is one call, and a bag and the live session it recorded draw the same.

Topics are found by their table name at the end of the recorded name, so a namespaced or
remapped bag (``/rig1/joint_states``) plays as well. The large messages (lateral profile,
markers) are kept as CDR bytes and deserialised only when shown.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drillstring_sim.view import rigstate as rs
from drillstring_sim.view import series as sr

# table names of the topics a recording is read for
STAMPED = ("joint_states", "bit/wrench", "sim/applied_inputs")
LARGE = ("seawater/lateral_profile", "string/markers")
TEXT = ("sim/config", "sim/events")
DIAGNOSTICS = "/diagnostics"


class PlaybackError(RuntimeError):
    """The bag cannot be played (not a bag, none of the node's topics)."""


def match_topic(recorded: list[str], table_name: str) -> str | None:
    """The recorded topic whose name is ``table_name`` or ends with ``/table_name``; with
    several (two namespaces in one bag) the shortest."""
    if table_name.startswith("/"):
        return table_name if table_name in recorded else None
    hits = [t for t in recorded if t.strip("/") == table_name or t.endswith("/" + table_name)]
    return min(hits, key=len) if hits else None


@dataclass
class Series:
    """One signal: log times (ns) and SI values."""

    t_ns: np.ndarray
    values: np.ndarray


@dataclass
class Recording:
    """What a bag holds for the dashboard (see the module docstring)."""

    path: str
    signals: dict[str, Series]
    start_ns: int
    end_ns: int
    origin_ns: int  # strip-chart time 0: the node's time base at start, else the first stamp
    config_text: str | None = None
    events: list[tuple[int, str]] = field(default_factory=list)
    diagnostics: list[tuple[int, Any]] = field(default_factory=list)
    large: dict[str, tuple[type, np.ndarray, list[bytes]]] = field(default_factory=dict)

    @classmethod
    def from_bag(cls, path: Path | str) -> Recording:
        """Read a bag folder or .mcap (BagReadError / BagCorruptError from the reader)."""
        from rclpy.serialization import deserialize_message

        from drillstring_sim.bag import TopicSeries, get_message_class, read_payloads
        from drillstring_sim.view.live import decode_bool, decode_float64

        raw = read_payloads(path)  # one pass over the file, every chunk's CRC checked
        recorded = list(raw)
        wanted = {
            name: match_topic(recorded, name)
            for name in (*STAMPED, *rs.SCALAR_TOPICS, *LARGE, *TEXT, DIAGNOSTICS)
        }
        present = {k: v for k, v in wanted.items() if v is not None}
        if not any(n in present for n in STAMPED):
            raise PlaybackError(
                f"{path}: no joint_states, bit/wrench or sim/applied_inputs: not a recording of "
                f"the simulator (topics: {', '.join(recorded) or 'none'})"
            )

        def series_of(table: str) -> TopicSeries:
            msg_type, t_ns, payloads = raw[present[table]]
            if table in rs.SCALAR_TOPICS:  # Float64 / Bool: decoded from the CDR directly
                decode = decode_bool if msg_type == "std_msgs/msg/Bool" else decode_float64
                values = [float(decode(d)) for d in payloads]
                return TopicSeries(present[table], msg_type, t_ns, values)
            msg_cls = get_message_class(msg_type)
            return TopicSeries(
                present[table], msg_type, t_ns, [deserialize_message(d, msg_cls) for d in payloads]
            )

        series = {
            present[n]: series_of(n)
            for n in (*STAMPED, *rs.SCALAR_TOPICS, *TEXT, DIAGNOSTICS)
            if n in present
        }
        samples: dict[str, tuple[list[int], list[float]]] = {}

        def put(name: str, t: int, v: float) -> None:
            ts, vs = samples.setdefault(name, ([], []))
            ts.append(t)
            vs.append(v)

        by_table = {table: series[rec] for table, rec in present.items() if rec in series}
        if "joint_states" in by_table:
            s = by_table["joint_states"]
            for t, msg in zip(s.t_ns.tolist(), s.messages, strict=True):
                for k, v in rs.joint_values(msg).items():
                    put(k, t, v)
        if "bit/wrench" in by_table:
            s = by_table["bit/wrench"]
            for t, msg in zip(s.t_ns.tolist(), s.messages, strict=True):
                put("wob", t, float(msg.wrench.force.z))
        if "sim/applied_inputs" in by_table:
            s = by_table["sim/applied_inputs"]
            for t, msg in zip(s.t_ns.tolist(), s.messages, strict=True):
                for k, v in rs.applied_values(msg.data).items():
                    put(k, t, v)
        for table, signal in rs.SCALAR_TOPICS.items():
            if table in by_table:
                s = by_table[table]
                for t, value in zip(s.t_ns.tolist(), s.messages, strict=True):
                    put(signal, t, value)
        signals = {
            k: Series(np.asarray(ts, dtype=np.int64), np.asarray(vs, dtype=float))
            for k, (ts, vs) in samples.items()
        }
        for s in signals.values():  # log-time order (a stable sort keeps equal stamps' order)
            order = np.argsort(s.t_ns, kind="stable")
            s.t_ns, s.values = s.t_ns[order], s.values[order]
        config_text = None
        if "sim/config" in by_table and len(by_table["sim/config"]):
            config_text = str(by_table["sim/config"].messages[0].data)
        events = []
        if "sim/events" in by_table:
            s = by_table["sim/events"]
            events = [(int(t), str(m.data)) for t, m in zip(s.t_ns, s.messages, strict=True)]
        diags = []
        if DIAGNOSTICS in by_table:
            s = by_table[DIAGNOSTICS]
            diags = list(zip(s.t_ns.tolist(), s.messages, strict=True))
        large = {}
        for table in LARGE:
            if table in present:
                msg_type, t_ns, payloads = raw[present[table]]
                large[table] = (get_message_class(msg_type), t_ns, payloads)
        all_t = [s.t_ns for s in signals.values() if s.t_ns.size]
        if not all_t:
            raise PlaybackError(f"{path}: the simulator's topics hold no messages")
        start = int(min(int(t[0]) for t in all_t))
        end = int(max(int(t[-1]) for t in all_t))
        origin = start
        if config_text is not None:
            probe = rs.RigState()
            probe.set_config(config_text)
            if probe.time_base_ns is not None and probe.time_base_ns <= start:
                origin = probe.time_base_ns
        return cls(str(path), signals, start, end, origin, config_text, events, diags, large)

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9

    def chart_time_s(self, t_ns: int) -> float:
        """A log time on the strip-chart axis (s from the origin)."""
        return (t_ns - self.origin_ns) * 1e-9

    def _newest_large(self, table: str, t_ns: int) -> Any | None:
        entry = self.large.get(table)
        if entry is None:
            return None
        cls, times, payloads = entry
        i = int(np.searchsorted(times, t_ns, side="right")) - 1
        if i < 0:
            return None
        from rclpy.serialization import deserialize_message

        return deserialize_message(payloads[i], cls)

    def state_at(self, t_ns: int) -> rs.RigState:
        """The dashboard's state at log time ``t_ns`` (clipped to the recording)."""
        t_ns = int(min(max(t_ns, self.start_ns), self.end_ns))
        state = rs.RigState()
        if self.config_text is not None:
            state.set_config(self.config_text)
        state.t0_ns = self.origin_ns
        tb0 = state.time_base_ns
        for t, text in self.events:
            if t <= t_ns:
                state.add_event(text)
        if state.time_base_ns is None:
            state.time_base_ns = tb0
        now_s = self.chart_time_s(t_ns)
        latest = None
        for name, s in self.signals.items():
            i = int(np.searchsorted(s.t_ns, t_ns, side="right"))
            if i == 0:
                continue
            state.readouts[name] = rs.Readout(int(s.t_ns[i - 1]), float(s.values[i - 1]))
            latest = max(latest or 0, int(s.t_ns[i - 1]))
            t_s = (s.t_ns[:i] - self.origin_ns) * 1e-9
            strips = state.strips[name]
            for buf, span in ((strips.short, sr.SHORT_WINDOW_S), (strips.long, sr.LONG_WINDOW_S)):
                j = int(np.searchsorted(t_s, now_s - span - buf.bucket_s, side="left"))
                load_buffer(buf, sr.decimate(t_s[j:], s.values[j:i], buf.bucket_s))
        state.latest_ns = latest
        i = bisect.bisect_right([d[0] for d in self.diagnostics], t_ns)
        # the newest array of each status name up to t (statuses arrive in several arrays)
        for t, msg in self.diagnostics[max(0, i - 20) : i]:
            state.set_diagnostics(msg, t)
        state.rejections.clear()
        for _t, msg in self.diagnostics[:i]:
            for st in msg.status:
                if str(st.name).endswith(": inputs") and "rejected input" in str(st.message):
                    state.rejections.append(str(st.message))
        path = self._newest_large("seawater/lateral_profile", t_ns)
        if path is not None:
            state.set_profile(rs.profile_from_path(path))
        markers = self._newest_large("string/markers", t_ns)
        if markers is not None:
            state.set_string(rs.string_from_markers(markers))
        state.version += 1
        return state


def load_buffer(buf: sr.StripBuffer, dec: sr.Decimated) -> None:
    """Fill a strip buffer with decimated arrays (the last bucket left open, as live)."""
    buf.clear()
    if dec.t_s.size == 0:
        return
    idx = np.floor(dec.t_s / buf.bucket_s).astype(np.int64)  # centres: no edge question
    buckets = [
        sr.Bucket(int(k), int(n), float(m) * int(n), float(lo), float(hi), float(m))
        for k, n, m, lo, hi in zip(idx, dec.n, dec.mean, dec.lo, dec.hi, strict=True)
    ]
    buf.closed.extend(buckets[:-1])
    buf.open = buckets[-1]
