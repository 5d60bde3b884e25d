"""/diagnostics content of ``sim_node`` (diagnostic_msgs/DiagnosticArray, about 1 Hz).

Three statuses, all with hardware_id ``drillstring_sim``:

- ``drillstring_sim: pacing`` - real-time factor, lag behind the wall clock, step overruns, step
  time and load (fraction of the period spent stepping), input-to-output latency. WARN when the
  loop was behind the wall clock by more than ``LAG_WARN_PERIODS`` periods at any moment of the
  window (its worst lag, not the lag at report time).
- ``drillstring_sim: inputs`` - per input topic: received, rejected, superseded (replaced by a
  newer value before the model took it), age, stale. WARN when an input is stale, an input was
  rejected in the window, or a burst arrived (more than half of at least ``BURST_MIN_MESSAGES``
  messages of the window superseded: only the latest value of a period reaches the model).
- ``drillstring_sim: clock`` - clock mode, paused, sim time, periods, and in synchronous
  lockstep the topics waited for; WARN when a wait ended at lockstep_timeout_s.
- ``drillstring_sim: qos`` - incompatible-QoS events per topic; WARN when one happened in the
  window.
- ``drillstring_sim: solver`` - simulated time, Newton iterations. ERROR on solver failure.

Every status also carries the node's fully qualified name (key ``node``), and topics are named
as the node resolves them (namespace and remapping applied).

:class:`StatusChangeLog` writes every change of a status to WARN or ERROR to the node's log
once (and its return to OK), with a reminder every ``REMIND_PERIOD_S`` while it lasts and the
count of reports in that state.

:class:`NodeHealth` is what the node knows about its own health between two reports: the
incompatible-QoS counters (both sides: the input subscriptions' events and the graph's view of
the publishers), the window of the one-line status log (:meth:`NodeHealth.status_line`) and the
assembly of one /diagnostics report from the clock, the input store and the model's last
period (:meth:`NodeHealth.statuses`). The node publishes and records what it returns.
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from drillstring_sim import topics as tp
from drillstring_sim.node.clock import ClockStatus
from drillstring_sim.node.pacing import PacingStats

HARDWARE_ID = "drillstring_sim"
LAG_WARN_PERIODS = 5.0  # "behind the wall clock by more than a few periods"
BURST_MIN_MESSAGES = 10
REMIND_PERIOD_S = 10.0

# Levels as ints (rclpy's DiagnosticStatus constants are one-byte ``bytes``), comparable with
# level_of(status).
OK = DiagnosticStatus.OK[0]
WARN = DiagnosticStatus.WARN[0]
ERROR = DiagnosticStatus.ERROR[0]
STALE = DiagnosticStatus.STALE[0]
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}


def _kv(key: str, value: object) -> KeyValue:
    if isinstance(value, float):
        text = f"{value:.6g}"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    else:
        text = str(value)
    return KeyValue(key=key, value=text)


def _status(
    name: str, level: bytes | int, message: str, values: list[KeyValue]
) -> DiagnosticStatus:
    lvl = level if isinstance(level, bytes) else bytes([level])
    return DiagnosticStatus(
        level=lvl, name=name, message=message, hardware_id=HARDWARE_ID, values=values
    )


def level_of(status: DiagnosticStatus) -> int:
    """The status level as an int (rclpy stores it as a one-byte ``bytes``)."""
    lvl = status.level
    return lvl[0] if isinstance(lvl, (bytes, bytearray)) else int(lvl)


def pacing_status(
    stats: PacingStats,
    wall_period_s: float,
    real_time: bool,
    latency: tuple[int, float, float, float],
) -> DiagnosticStatus:
    """Status of the stepping loop over the last window."""
    n_lat, lat_med, lat_p99, lat_max = latency
    behind = stats.lag_s / wall_period_s
    worst = max(stats.lag_s, stats.lag_max_s)
    behind_max = worst / wall_period_s
    values = [
        _kv("real_time", real_time),
        _kv("real_time_factor", stats.real_time_factor),
        _kv("lag_s", stats.lag_s),
        _kv("lag_max_s", stats.lag_max_s),
        _kv("behind_periods", behind),
        _kv("behind_periods_max", behind_max),
        _kv("steps", stats.steps),
        _kv("overruns", stats.overruns),
        _kv("overruns_total", stats.overruns_total),
        _kv("step_time_mean_ms", 1e3 * stats.step_time_mean_s),
        _kv("step_time_max_ms", 1e3 * stats.step_time_max_s),
        _kv("load", stats.load),
        _kv("headroom", 1.0 - stats.load),
        _kv("latency_samples", n_lat),
        _kv("latency_median_ms", 1e3 * lat_med),
        _kv("latency_p99_ms", 1e3 * lat_p99),
        _kv("latency_max_ms", 1e3 * lat_max),
    ]
    if real_time and behind_max > LAG_WARN_PERIODS:
        return _status(
            "drillstring_sim: pacing",
            WARN,
            f"fell behind the wall clock by up to {worst:.3f} s ({behind_max:.0f} periods) "
            f"in the last {stats.window_wall_s:.1f} s, now {stats.lag_s:.3f} s; real-time "
            f"factor {stats.real_time_factor:.3f}, {stats.overruns} step overrun(s)",
            values,
        )
    msg = f"real-time factor {stats.real_time_factor:.3f}, load {100 * stats.load:.0f} %"
    if stats.overruns:
        msg += f", {stats.overruns} step overrun(s)"
    return _status("drillstring_sim: pacing", OK, msg, values)


@dataclass
class InputReport:
    """State of one input topic for the diagnostics window."""

    topic: str
    received: int
    rejected: int
    rejected_in_window: int
    age_s: float | None  # None: never received
    stale: bool
    last_rejection: str = ""
    received_in_window: int = 0
    superseded: int = 0  # replaced by a newer value before the model took them
    superseded_in_window: int = 0

    @property
    def burst(self) -> bool:
        """More than half of at least BURST_MIN_MESSAGES messages of the window superseded."""
        return (
            self.received_in_window >= BURST_MIN_MESSAGES
            and 2 * self.superseded_in_window > self.received_in_window
        )


@dataclass
class InputsSummary:
    """All inputs; built by the node from its input store."""

    reports: list[InputReport] = field(default_factory=list)


def inputs_status(summary: InputsSummary, names: dict[str, str] | None = None) -> DiagnosticStatus:
    """Status of the input topics: WARN on stale inputs or rejections in the window.

    ``names`` maps table names to the resolved names shown (default: the table names).
    """
    values: list[KeyValue] = []
    stale: list[str] = []
    rejected: list[str] = []
    names = names or {}
    bursts: list[str] = []
    for r in summary.reports:
        name = names.get(r.topic, r.topic)
        values.append(_kv(f"{name}/received", r.received))
        values.append(_kv(f"{name}/rejected", r.rejected))
        values.append(_kv(f"{name}/superseded", r.superseded))
        values.append(_kv(f"{name}/received_in_window", r.received_in_window))
        values.append(_kv(f"{name}/age_s", -1.0 if r.age_s is None else r.age_s))
        values.append(_kv(f"{name}/stale", r.stale))
        values.append(_kv(f"{name}/source", "embedded" if r.age_s is None else "topic"))
        if r.stale:
            stale.append(name)
        if r.rejected_in_window:
            rejected.append(f"{name} ({r.rejected_in_window}: {r.last_rejection})")
        if r.burst:
            bursts.append(
                f"{name} ({r.received_in_window} received, {r.superseded_in_window} "
                "superseded before the model took them)"
            )
    parts = []
    if stale:
        parts.append("stale input(s), holding last value: " + ", ".join(stale))
    if rejected:
        parts.append("rejected input(s): " + "; ".join(rejected))
    if bursts:
        parts.append(
            "input burst(s), only the latest value per period is used: " + "; ".join(bursts)
        )
    if parts:
        return _status("drillstring_sim: inputs", WARN, "; ".join(parts), values)
    return _status("drillstring_sim: inputs", OK, "inputs ok", values)


def clock_status(
    st: ClockStatus, now_ns: int, names: dict[str, str] | None = None
) -> DiagnosticStatus:
    """Status of the clock: WARN while the latest synchronous wait ended at its timeout."""
    names = names or {}
    values = [
        _kv("clock_mode", st.mode),
        _kv("paused", st.paused),
        _kv("sim_time_s", f"{now_ns // 1_000_000_000}.{now_ns % 1_000_000_000:09d}"),
        _kv("periods", st.periods),
        _kv("pending_steps", st.pending_steps),
        _kv("lockstep_wait_for", ", ".join(names.get(t, t) for t in st.wait_for)),
        _kv("waiting_on", ", ".join(names.get(t, t) for t in st.waiting_on)),
        _kv("waiting_s", st.waiting_s),
        _kv("lockstep_timeouts", st.timeouts),
    ]
    state = st.mode + (" (paused)" if st.paused else "")
    if st.last_timeout_missing and st.timeouts:
        missing = ", ".join(names.get(t, t) for t in st.last_timeout_missing)
        return _status(
            "drillstring_sim: clock",
            WARN,
            f"{state}: {st.timeouts} lockstep wait(s) timed out (last missing: {missing})",
            values,
        )
    if st.waiting_on:
        waiting = ", ".join(names.get(t, t) for t in st.waiting_on)
        return _status(
            "drillstring_sim: clock",
            OK,
            f"{state}: waiting {st.waiting_s:.1f} s for {waiting}",
            values,
        )
    return _status("drillstring_sim: clock", OK, state, values)


def qos_status(counts: dict[str, int], new_in_window: int) -> DiagnosticStatus:
    """Incompatible-QoS events per topic (totals); WARN when there were new ones."""
    values = [_kv("incompatible_qos_total", sum(counts.values()))]
    values += [_kv(f"{topic}/incompatible_qos", n) for topic, n in sorted(counts.items())]
    if new_in_window > 0:
        topics = ", ".join(sorted(counts))
        return _status(
            "drillstring_sim: qos",
            WARN,
            f"{new_in_window} incompatible QoS request(s) on {topics}",
            values,
        )
    return _status("drillstring_sim: qos", OK, "no incompatible QoS", values)


def solver_status(
    t_s: float, newton_max: int, newton_mean: float, error: str | None = None
) -> DiagnosticStatus:
    """Status of the model: ERROR with the SolverError message on failure."""
    values = [
        _kv("t_s", t_s),
        _kv("newton_iterations_max", newton_max),
        _kv("newton_iterations_mean", newton_mean),
    ]
    if error:
        return _status("drillstring_sim: solver", ERROR, error, values)
    return _status("drillstring_sim: solver", OK, f"t = {t_s:.2f} s", values)


def diagnostic_array(statuses: list[DiagnosticStatus], stamp: object) -> DiagnosticArray:
    """Wrap statuses into a DiagnosticArray with the given header stamp."""
    arr = DiagnosticArray(status=statuses)
    arr.header.stamp = stamp
    return arr


def _shape(message: str) -> str:
    """A status message with its numbers masked: a change of shape is a change of state."""
    return re.sub(r"[-+]?\d[\d.e+-]*", "#", message)


@dataclass
class _Tracked:
    level: int
    shape: str
    since: float
    reports: int = 0
    episodes: int = 0  # times the status entered a non-OK level
    last_log: float = 0.0


class StatusChangeLog:
    """Log WARN/ERROR status changes once, remind while they last, note the return to OK.

    ``logger`` is an rclpy logger (``warning``, ``error``, ``info``); ``clock`` a monotonic
    clock in seconds.
    """

    def __init__(
        self,
        logger: Any,
        remind_period_s: float = REMIND_PERIOD_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._log = logger
        self._remind = remind_period_s
        self._clock = clock
        self._state: dict[str, _Tracked] = {}

    def _emit(self, level: int, text: str) -> None:
        if level >= ERROR:
            self._log.error(text)
        elif level == WARN:
            self._log.warning(text)
        else:
            self._log.info(text)

    def update(self, statuses: list[DiagnosticStatus]) -> None:
        """Take one /diagnostics report."""
        now = self._clock()
        for s in statuses:
            level = level_of(s)
            shape = _shape(s.message)
            t = self._state.get(s.name)
            if t is None:
                t = self._state[s.name] = _Tracked(level=OK, shape="", since=now)
            if level != t.level or (level != OK and shape != t.shape):
                was = t.level
                if level != OK:
                    if was == OK:
                        t.episodes += 1
                    t.reports = 1
                    self._emit(
                        level,
                        f"{s.name}: {LEVEL_NAMES.get(level, level)}: {s.message} "
                        f"(occurrence {t.episodes})",
                    )
                    t.last_log = now
                elif was != OK:
                    self._log.info(
                        f"{s.name}: back to OK after {now - t.since:.1f} s in "
                        f"{LEVEL_NAMES.get(was, was)} ({t.reports} report(s))"
                    )
                if level != was:
                    t.since = now
                t.level, t.shape = level, shape
            elif level != OK:
                t.reports += 1
                if now - t.last_log >= self._remind:
                    self._emit(
                        level,
                        f"{s.name}: still {LEVEL_NAMES.get(level, level)} for "
                        f"{now - t.since:.1f} s ({t.reports} report(s)): {s.message}",
                    )
                    t.last_log = now


# -- the node's own health: QoS counters, the status line, one report's statuses ---------------


def ns_text(t_ns: int) -> str:
    """Integer nanoseconds as seconds with all nine decimals (no float rounding)."""
    return f"{t_ns // 1_000_000_000}.{t_ns % 1_000_000_000:09d}"


class StatusWindow:
    """What the one-line status log summarises over its window."""

    def __init__(self, now: float) -> None:
        self.wall0 = now
        self.periods = 0
        self.stick = 0

    def add(self, out: Any) -> None:
        self.periods += 1
        self.stick += bool(out.stick)


class NodeHealth:
    """The node's health between two reports (see the module docstring).

    ``log``: the node's rclpy logger; ``node_name``: its fully qualified name, carried by
    every status (key ``node``). The QoS counters are written by executor threads and read by
    the stepping thread (under a lock); the status window and the change log belong to the
    stepping thread.
    """

    def __init__(self, log: Any, node_name: str) -> None:
        self.log = log
        self.node_name = node_name
        self._qos_lock = threading.Lock()
        self.qos_incompatible: dict[str, int] = {}  # resolved topic -> incompatible-QoS events
        self._qos_reported = 0
        self.window = StatusWindow(time.monotonic())
        self._changes = StatusChangeLog(log)

    # incompatible QoS --------------------------------------------------------------------------

    def subscription_qos_callback(self, resolved: str) -> Callable[[Any], None]:
        """An input subscription's incompatible-QoS event: count and log it (the publishers'
        side is :meth:`report_incompatible_subscription`'s)."""
        from rclpy.qos import QoSPolicyKind

        def _callback(info: Any) -> None:
            try:
                policy = QoSPolicyKind(info.last_policy_kind).name.lower()
            except ValueError:
                policy = str(info.last_policy_kind)
            with self._qos_lock:
                self.qos_incompatible[resolved] = int(info.total_count)
            self.log.warning(
                f"incompatible QoS on {resolved}: a publisher cannot match this node's profile "
                f"({policy} policy; {info.total_count} so far); the profiles are in "
                "docs/ros_interface.md"
            )

        return _callback

    def report_incompatible_subscription(self, topic: str, policy: str, who: str) -> None:
        """A subscription on one of the node's topics that cannot match its publisher
        (qos_check.PublisherQosWatch, from the graph): count and log it."""
        with self._qos_lock:
            n = self.qos_incompatible.get(topic, 0) + 1
            self.qos_incompatible[topic] = n
        self.log.warning(
            f"incompatible QoS on {topic}: a subscriber ({who}) cannot match this node's "
            f"profile ({policy} policy; {n} so far); the profiles are in docs/ros_interface.md"
        )

    # the one-line status -----------------------------------------------------------------------

    def status_line(
        self, now: float, now_ns: int, mode: str, output_period_s: float, out: Any
    ) -> str:
        """The one-line status of the window ending ``now``: sim time ``now_ns``, clock
        ``mode``, real-time factor, main outputs of the latest period ``out`` (None: not
        stepped yet), stick %; starts a new window."""
        w = self.window
        wall = max(now - w.wall0, 1e-9)
        rtf = w.periods * output_period_s / wall
        if out is None:
            line = f"sim time {ns_text(now_ns)} s | {mode} | not stepped yet"
        else:
            stick = 100.0 * w.stick / w.periods if w.periods else 0.0
            line = (
                f"sim time {ns_text(now_ns)[:-6]} s | {mode} | RTF {rtf:.2f} | "
                f"WOB {out.wob_n / 1e3:.1f} kN | bit {out.bit_speed_rad_s:.2f} rad/s | "
                f"hook load {out.top_tension_n / 1e3:.1f} kN | stroke {out.stroke_m:.3f} m | "
                f"stick {stick:.0f} % of {w.periods} periods in {wall:.0f} s"
            )
        self.window = StatusWindow(now)
        return line

    # one /diagnostics report -------------------------------------------------------------------

    def statuses(
        self,
        clock: Any,
        latency: Any,
        store: Any,
        resolved: dict[str, str],
        real_time: bool,
        now_ns: int,
        last_out: Any,
        model_t_s: float,
        error: str | None = None,
    ) -> list[DiagnosticStatus]:
        """The statuses of one report: pacing (``clock``'s statistics window and the
        ``latency`` tracker's), inputs (``store``), clock, QoS, and the model's own status from
        ``last_out`` (topics.py), or the solver status with ``error``. Takes (ends) the
        windows of the clock, the latency tracker, the input store and the QoS counters."""
        now = time.monotonic()
        stats = clock.take_stats()
        with self._qos_lock:
            qos_counts = dict(self.qos_incompatible)
        qos_total = sum(qos_counts.values())
        statuses = [
            pacing_status(stats, clock.pacer.wall_period_s, real_time, latency.take()),
            inputs_status(store.summary(now), resolved),
            clock_status(clock.status(), now_ns, resolved),
            qos_status(qos_counts, qos_total - self._qos_reported),
        ]
        self._qos_reported = qos_total
        if error is None and last_out is not None:
            # the model's own status (solver and contact figures), from topics.py
            msg = tp.diagnostics_message(last_out, real_time_factor=stats.real_time_factor)
            statuses += list(msg.status)
        else:
            statuses.append(
                solver_status(
                    model_t_s,
                    int(getattr(last_out, "newton_iterations_max", 0) or 0),
                    float(getattr(last_out, "newton_iterations_mean", 0.0) or 0.0),
                    error,
                )
            )
        for s in statuses:
            s.values.append(KeyValue(key="node", value=self.node_name))
        return statuses

    def log_changes(self, statuses: list[DiagnosticStatus]) -> None:
        """Log the statuses' changes to and from WARN/ERROR (:class:`StatusChangeLog`)."""
        self._changes.update(statuses)
