"""What ``drillstring-sim chaos`` checks after the storm: the logs and the bag.

- :func:`counted_log_lines`: the node's counted log lines (``<subject>: ... (+n, N in all)``,
  :class:`drillstring_sim.node.diagnostics.CountedLog`), summed per subject;
- :func:`tracebacks`: Python tracebacks in a log;
- :func:`scan_bag`: streamed through the bag, every input message checked as the node checks
  it (``topics.parse_input`` with the recorded configuration's ranges), the node's last
  /diagnostics report (recorded at the stop, after the drain), the markers of ``sim/events``;

and :func:`judge`, every invariant of a finished run (:class:`Invariant`) into its report.
No ROS graph here: only what the run recorded, and files (the bag through its reader).
"""

from __future__ import annotations

import json
import math
import re
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from drillstring_sim.bench.chaos_plan import CONTROLLERS, STALE_TIMEOUT_MAX_S, silence_windows
from drillstring_sim.bench.chaos_storm import CallRecord
from drillstring_sim.bench.soak import MAX_GROWTH_MIB_PER_H, _slope_per_hour

ANSWER_LIMIT_S = 1.0  # every call answered within this (outside a stepped period)
HANG_GAP_S = 5.0  # /diagnostics silent this long: the stepping loop hangs
RSS_JUDGED_FROM_S = 600.0  # shorter runs report the RSS slope without judging it
CPU_IDLE_FACTOR = 1.25  # CPU after the storm within this factor of the idle level ...
CPU_IDLE_SLACK = 0.05  # ... plus this many cores

COUNTED_LINE = re.compile(r"\]: (?P<what>.+?): .*\(\+(?P<n>\d+), (?P<total>\d+) in all\)\s*$")
TRACEBACK = "Traceback (most recent call last)"
# the colours of a log line written to a terminal (ros2 launch's emulate_tty: the node's
# output, prefixed "[sim_node-1] ", coloured and ending in "\x1b[0m\r")
ANSI_ESCAPE = re.compile(r"\x1b\[[0-9;]*m")


def counted_log_lines(text: str) -> dict[str, dict[str, int]]:
    """Per subject of the counted lines: ``{"lines", "sum" (of the +n), "last" (N in all)}``."""
    out: dict[str, dict[str, int]] = {}
    for line in text.splitlines():
        m = COUNTED_LINE.search(ANSI_ESCAPE.sub("", line))
        if not m:
            continue
        entry = out.setdefault(m["what"], {"lines": 0, "sum": 0, "last": 0})
        entry["lines"] += 1
        entry["sum"] += int(m["n"])
        entry["last"] = max(entry["last"], int(m["total"]))
    return out


def tracebacks(text: str) -> int:
    """How many Python tracebacks a log holds."""
    return text.count(TRACEBACK)


def read_session(bag: Path) -> dict[str, Any]:
    """The sim_node session of a bag (its ``sim/config``, under any namespace)."""
    from drillstring_sim.bag import bag_info, read_bag

    names = {t.name for t in bag_info(bag).topics}
    config_topic = next((n for n in sorted(names) if n.endswith("sim/config")), None)
    if config_topic is None:
        raise ValueError(f"bag {bag} has no sim/config")
    config = read_bag(bag, [config_topic])[config_topic]
    return yaml.safe_load(config.messages[0].data)


def input_limits(config: dict[str, Any]) -> dict[str, float]:
    """The |value| ranges of the inputs (``Simulator.input_limits.range_abs``) of a recorded
    configuration mapping."""
    import tempfile

    from drillstring_sim import config as config_mod
    from drillstring_sim.model.inputs import InputLimits

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "recorded.yaml"
        path.write_text(yaml.safe_dump(config, sort_keys=False))
        cfg = config_mod.load_config(path, [])
    return dict(InputLimits.from_config(cfg).range_abs)


@dataclass
class BagScan:
    """What :func:`scan_bag` found: the inputs checked as the node checks them, the node's
    last /diagnostics report (``{status name: {key: value}}``), the sim/events markers."""

    inputs: dict[str, dict[str, int]]  # resolved topic -> {"valid": n, "invalid": n}
    final: dict[str, dict[str, str]]
    events: list[dict[str, Any]]


def scan_bag(bag: Path, session: dict[str, Any], node_name: str) -> BagScan:
    """Stream the bag's inputs, /diagnostics and sim/events (one message in memory at a
    time): every input message checked with ``topics.parse_input`` and the recorded
    configuration's ranges, the last /diagnostics report of ``node_name`` (the node records
    one at the stop, after the drain), the markers."""
    from rclpy.serialization import deserialize_message

    from drillstring_sim import topics as tp
    from drillstring_sim.bag import bag_info, get_message_class, iter_messages

    names = {str(k): str(v) for k, v in (session.get("topics") or {}).items()}
    limits = input_limits(session["config"])
    specs = {names.get(s.name, s.resolved()): s for s in tp.INPUT_TOPICS}
    diag_topic = names.get("/diagnostics", "/diagnostics")
    events_topic = names.get("/sim/events", "/sim/events")
    present = {t.name for t in bag_info(bag).topics}
    inputs = {name: {"valid": 0, "invalid": 0} for name in specs}
    final: dict[str, dict[str, str]] = {}
    events: list[dict[str, Any]] = []
    diag_class = get_message_class("diagnostic_msgs/msg/DiagnosticArray")
    string_class = get_message_class("std_msgs/msg/String")
    wanted = (set(specs) | {diag_topic, events_topic}) & present
    for topic, _, data in iter_messages(bag, wanted):
        if topic in specs:
            spec = specs[topic]
            try:
                tp.parse_input(spec.name, deserialize_message(data, spec.msg_class), limits)
                inputs[topic]["valid"] += 1
            except ValueError:
                inputs[topic]["invalid"] += 1
        elif topic == diag_topic:
            found: dict[str, dict[str, str]] = {}
            for st in deserialize_message(data, diag_class).status:
                values = {kv.key: kv.value for kv in st.values}
                if values.get("node") == node_name:
                    found[st.name] = values
            if found:
                final = found
        else:
            try:
                ev = yaml.safe_load(deserialize_message(data, string_class).data)
            except yaml.YAMLError:
                continue
            if isinstance(ev, dict):
                events.append(ev)
    return BagScan(inputs, final, events)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def _text(path: Path) -> str:
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


def call_table(records: list[CallRecord]) -> dict[str, dict[str, Any]]:
    """Per kind and variant of call: calls, ok, refused, unanswered."""
    table: dict[str, dict[str, Any]] = {}
    for c in records:
        key = f"{c.kind} {c.what}" if c.kind != "param" else f"param {c.what}"
        row = table.setdefault(
            key, {"kind": c.kind, "calls": 0, "ok": 0, "refused": 0, "unanswered": 0}
        )
        row["calls"] += 1
        row["ok" if c.ok else ("unanswered" if c.ok is None else "refused")] += 1
    return table


@dataclass
class Invariant:
    """One checked property, its verdict and its figures."""

    name: str
    ok: bool | None  # None: shown, not judged
    detail: str


def judge(self: Any, t_storm: float, t_end: float) -> None:
    """Every invariant of the run into the report (see the module docstring)."""
    r = self.report
    r.interrupted = self.interrupted.is_set()
    add = r.invariants.append
    node_log = (self.work / "node.log").read_text(errors="replace")
    # what was thrown
    sent = _read_json(self.work / "inputs.json")
    r.inputs_sent = sent.get("sent", {})
    r.inputs_qos = sent.get("qos", {})
    records = list(self.storm.records) if self.storm is not None else []
    r.calls = call_table(records)
    if self.storm is not None:
        r.controller_faults = dict(self.storm.faults)
        r.starved_s = self.storm.starved_s
        r.clock_mode_switches = dict(self.storm.clock_switches)
    m = self.monitor
    r.events = dict(Counter(str(e.get("event")) for e in m.events)) if m else {}
    r.lockstep_timeouts = m.lockstep_timeouts if m else 0
    # the node never dies
    add(
        Invariant(
            "node alive through the storm, exit 0 at the stop",
            self.alive_through and r.exit_code == 0,
            f"alive {self.alive_through}, exit code {r.exit_code} after "
            f"{self.stop_name.upper()} in {r.stop_s:.1f} s",
        )
    )
    # ... and never hangs: every call answered, within 1 s outside a stepped period
    timed = [c for c in records if c.via == "service"]
    unanswered = [c for c in records if c.ok is None]
    free = [c for c in timed if not c.in_step and c.latency_s is not None]
    # a late answer is excused by as much as the host kept the bench from running or a
    # thread of the node waiting to run (not while the bench starves the node on purpose)
    watch = getattr(self.storm, "runqueue", None) if self.storm is not None else None
    for c in free:
        if watch is not None and c.latency_s > ANSWER_LIMIT_S and c.answered_mono:
            c.node_wait_s = watch.waited(c.answered_mono - c.latency_s, c.answered_mono)
    slow = [c for c in free if c.latency_s - _excused(c) > ANSWER_LIMIT_S]
    late = [c for c in free if c.latency_s > ANSWER_LIMIT_S]
    lat = [c.latency_s for c in free]
    r.latency_max_s = max(lat, default=0.0)
    if lat:
        r.latency_p50_s = float(np.percentile(lat, 50))
        r.latency_p99_s = float(np.percentile(lat, 99))
    r.records = [asdict(c) for c in records]
    canary = self.storm.canary if self.storm is not None else None
    r.host_stall_max_s = canary.worst() if canary is not None else 0.0
    r.latency_max_starving_s = max((c.latency_s for c in free if c.starving), default=0.0)
    add(
        Invariant(
            f"every call answered, within {ANSWER_LIMIT_S:g} s outside stepped periods",
            not unanswered and not slow,
            f"{len(records)} calls, {len(unanswered)} unanswered; {len(free)} timed outside "
            f"a step: max {r.latency_max_s:.3f} s ({r.latency_max_starving_s:.3f} s while "
            f"starved), {len(late)} over {ANSWER_LIMIT_S:g} s, {len(slow)} of them by more than "
            f"the host's stalls or the node's run-queue wait (the bench's worst stall "
            f"{r.host_stall_max_s:.2f} s)"
            + "".join(
                f"; slow: {c.what} at {c.sent_s:.1f} s {c.latency_s:.2f} s "
                f"(host {c.host_stall_s:.2f} s, node run queue {c.node_wait_s:.2f} s)"
                for c in slow[:3]
            )
            + "".join(f"; unanswered: {c.what} at {c.sent_s:.1f} s" for c in unanswered[:3]),
        )
    )
    if m is not None and not math.isnan(t_storm):
        gap = m.diag_gap_max(t_storm, t_end)
        add(
            Invariant(
                f"/diagnostics never silent for {HANG_GAP_S:g} s during the storm",
                gap < HANG_GAP_S,
                f"{len(m.diag_times)} reports, longest gap {gap:.2f} s",
            )
        )
        back = len(m.clock_backwards)
        marked = sum(r.events.get(k, 0) for k in ("reset", "restore"))
        add(
            Invariant(
                "/clock never goes backwards",
                back == 0 and m.clock_msgs > 0,
                f"{m.clock_msgs} messages, {back} backwards"
                + "".join(f" ({a} -> {b} ns)" for a, b in m.clock_backwards[:3])
                + f"; {marked} resets/restores on sim/events (the time base moves forward)",
            )
        )
    # the bag, its counts, resim
    _check_bag(self, node_log, records)
    # no traceback anywhere
    logs = {"node": node_log, "inputs": _text(self.work / "inputs.log")}
    if self.controllers is not None:
        logs.update({p.name: _text(p) for p in self.controllers.logs})
    bad = {k: tracebacks(v) for k, v in logs.items() if tracebacks(v)}
    errors = list(self.storm.errors) if self.storm is not None else []
    add(
        Invariant(
            "no traceback in any log, no bench error",
            not bad and not errors,
            f"{len(logs)} logs"
            + (f"; tracebacks in {bad}" if bad else "")
            + (f"; bench errors: {errors[:3]}" if errors else ""),
        )
    )
    if self.controllers is not None:
        stops = self.controllers.stops
        dirty = [s for s in stops if s.exit_code != 0]
        add(
            Invariant(
                "controllers stopped by SIGTERM/SIGINT exit 0",
                not dirty,
                f"{len(stops)} stops, {len(dirty)} not clean"
                + "".join(f"; {s.node} {s.signal} -> {s.exit_code}" for s in dirty[:3]),
            )
        )
    _check_stale(self, t_storm)
    _check_stalls(self)
    # memory and CPU
    after = [(t, v) for t, v in self.rss if t >= 0.0]
    if after:
        r.rss_warmup_mib, r.rss_end_mib = after[0][1], after[-1][1]
        r.rss_growth_mib_per_h = _slope_per_hour(after)
    judged = self.o.duration_s >= RSS_JUDGED_FROM_S and not r.interrupted
    add(
        Invariant(
            "RSS growth after the warm-up below 1 MB/h",
            (r.rss_growth_mib_per_h < MAX_GROWTH_MIB_PER_H) if judged else None,
            f"{r.rss_growth_mib_per_h:+.2f} MiB/h over {len(after)} samples (target < "
            f"{MAX_GROWTH_MIB_PER_H:.3f} MiB/h"
            + ("" if judged else f"; not judged under {RSS_JUDGED_FROM_S:.0f} s")
            + ")",
        )
    )
    if r.settled is not None:
        add(
            Invariant(
                "after the storm the graph settles and every controller is back in the loop",
                r.settled,
                r.settle_detail,
            )
        )
    limit = CPU_IDLE_FACTOR * r.cpu_idle_cores + CPU_IDLE_SLACK
    add(
        Invariant(
            "CPU back to its idle level after the storm",
            r.cpu_after_cores <= limit,
            f"idle {r.cpu_idle_cores:.3f} cores, storm {r.cpu_storm_cores:.3f}, after "
            f"{r.cpu_after_cores:.3f} (limit {limit:.3f})",
        )
    )


def _excused(c: Any) -> float:
    """Of a call's answer time, what the host took: the bench's stalls, and the node's
    run-queue wait unless the bench was starving the node (that answer time is the test)."""
    return c.host_stall_s if c.starving else max(c.host_stall_s, c.node_wait_s)


def _check_bag(self: Any, node_log: str, records: list[Any]) -> None:
    from drillstring_sim.bag import BagError, check_bag
    from drillstring_sim.node.resim import ResimError, resimulate

    r = self.report
    add = r.invariants.append
    folders = (
        sorted(p for p in self.bag_dir.iterdir() if p.is_dir()) if self.bag_dir.is_dir() else []
    )
    if len(folders) != 1:
        add(Invariant("bag finalised", False, f"{len(folders)} bags in {self.bag_dir}"))
        return
    bag = folders[0]
    r.bag = str(bag)
    try:
        report = check_bag(bag)
    except BagError as exc:
        add(Invariant("bag finalised, bag info --check passes", False, str(exc)))
        return
    r.bag_messages = report.message_count
    add(
        Invariant(
            "bag finalised, bag info --check passes",
            report.ok,
            f"{report.message_count} messages verified"
            + ("" if report.ok else ": " + report.format().splitlines()[-1]),
        )
    )
    try:
        session = read_session(bag)
        scan = scan_bag(bag, session, self.node_name)
    except (BagError, ValueError, KeyError) as exc:
        add(Invariant("session readable", False, str(exc)))
        return
    in_bag, final = scan.inputs, scan.final
    r.events = dict(Counter(str(e.get("event")) for e in scan.events))
    counted = counted_log_lines(node_log)
    inputs = final.get("drillstring_sim: inputs", {})
    rows, agree = [], True
    for topic, c in in_bag.items():
        diag = int(inputs.get(f"{topic}/rejected", "-1"))
        log = counted.get(f"rejected input on {topic}", {"sum": 0, "last": 0, "lines": 0})
        same = c["invalid"] == diag == log["sum"] and (log["sum"] == 0 or log["last"] == diag)
        agree &= same
        rows.append(
            f"{topic} {c['invalid']} of {c['invalid'] + c['valid']} in the bag, "
            f"{diag} on /diagnostics, {log['sum']} in {log['lines']} log line(s)"
        )
    sent_bad = sum(v for t in r.inputs_sent.values() for k, v in t.items() if k != "valid")
    add(
        Invariant(
            "every invalid input counted on /diagnostics and in the log once",
            agree and bool(final),
            f"{sent_bad} invalid sent; " + "; ".join(rows),
        )
    )
    requests = final.get("drillstring_sim: requests", {})
    rows, agree = [], bool(requests)
    from drillstring_sim.node.diagnostics import REQUEST_NAMES

    labels = {"parameters": "parameter set", "lifecycle": "lifecycle transition"}
    for name in REQUEST_NAMES:
        mine = [c for c in records if c.request == name and c.node_saw]
        refused = sum(1 for c in mine if c.ok is False)
        answered = sum(1 for c in mine if c.ok is not None)
        unsure = len(mine) - answered
        node_calls = int(requests.get(f"{name}/calls", "-1"))
        node_refused = int(requests.get(f"{name}/refused", "-1"))
        log = counted.get(f"refused {labels.get(name, '~/' + name)}", {"sum": 0, "last": 0})
        same = node_refused == log["sum"] and (
            (refused == node_refused and answered == node_calls)
            if not unsure
            else refused <= node_refused <= refused + unsure
        )
        agree &= same
        rows.append(f"{name} {refused}/{node_refused}/{log['sum']} of {answered}/{node_calls}")
    add(
        Invariant(
            "every refused call counted on /diagnostics and in the log once",
            agree,
            "refused (bench/node/log) of calls (bench/node): " + ", ".join(rows),
        )
    )
    clock = final.get("drillstring_sim: clock", {})
    timeouts = int(clock.get("lockstep_timeouts", "-1"))
    logged = counted.get("lockstep", {"sum": 0, "last": 0, "lines": 0})
    add(
        Invariant(
            "lockstep timeouts counted on /diagnostics and in the log once",
            timeouts == logged["sum"] and (timeouts == 0 or logged["last"] == timeouts),
            f"{timeouts} on /diagnostics, {logged['sum']} in {logged['lines']} log line(s)",
        )
    )
    wrong = [
        c for c in records if c.expected is not None and c.ok is not None and c.ok != c.expected
    ]
    add(
        Invariant(
            "valid parameter sets accepted, invalid ones refused",
            not wrong,
            f"{sum(1 for c in records if c.expected is not None)} sets, {len(wrong)} not as "
            "expected" + "".join(f"; {c.what}: {c.ok} ({c.message[:80]})" for c in wrong[:3]),
        )
    )
    if self.interrupted.is_set():
        add(Invariant("resim --exact", None, "not run: interrupted"))
        return
    self.say("resim --exact of the bag")
    try:
        results, periods, failure = resimulate(bag)
    except ResimError as exc:
        add(Invariant("resim --exact reproduces every output", False, str(exc)))
        return
    r.resim_periods = periods
    exact = failure is None and bool(results) and all(x.exact for x in results)
    inexact = [f"{x.topic} {x.identical}/{x.compared}" for x in results if not x.exact]
    add(
        Invariant(
            "resim --exact reproduces every output bit for bit",
            exact,
            f"{periods} periods, {len(results)} topics, "
            f"{sum(x.compared for x in results)} messages"
            + (f"; {failure}" if failure else "")
            + (f"; not identical: {inexact[:4]}" if inexact else ""),
        )
    )


def _check_stalls(self: Any) -> None:
    """Every controller stall in synchronous lockstep: the node went on stepping."""
    if self.storm is None or self.monitor is None or not self.storm.stalls:
        return
    checked = advanced = timeouts = 0
    for st in self.storm.stalls:
        with self.monitor.lock:
            reports = [
                v for t, v in self.monitor.clock_reports if st.mono0 - 1.2 <= t <= st.mono1 + 1.2
            ]
        if len(reports) < 2 or any(
            v.get("clock_mode") != "lockstep"
            or not v.get("lockstep_wait_for")
            or v.get("paused") == "true"
            for v in reports
        ):
            continue  # another action changed the mode or paused the node meanwhile
        checked += 1
        first, last = reports[0], reports[-1]
        advanced += int(last.get("periods", "0")) > int(first.get("periods", "0"))
        timeouts += int(last.get("lockstep_timeouts", "0")) - int(
            first.get("lockstep_timeouts", "0")
        )
    self.report.invariants.append(
        Invariant(
            "synchronous lockstep goes on stepping while its controller is stopped",
            advanced == checked,
            f"{advanced} of {checked} stalls stepped on (of {len(self.storm.stalls)}; the others "
            f"overlapped a mode change or a pause), {timeouts} timeouts counted during them",
        )
    )


def _check_stale(self: Any, t_storm: float) -> None:
    """Every storm silence longer than stale_timeout_s seen as stale on /diagnostics (the
    topics the storm fed, that no running controller commands)."""
    if self.monitor is None or math.isnan(t_storm):
        return
    fed_by_controllers = set(CONTROLLERS.values()) if self.o.controllers else set()
    watched = [
        self.resolve(t) for t in self.plan.options.input_topics if t not in fed_by_controllers
    ]
    seen = checked = 0
    for s0, s1 in silence_windows(self.plan.actions):
        a, b = t_storm + s0 + STALE_TIMEOUT_MAX_S + 1.0, t_storm + s1
        with self.monitor.lock:
            reports = [v for t, v in self.monitor.input_reports if a <= t <= b]
        topics = [w for w in watched if any(v.get(f"{w}/age_s", "-1") != "-1" for v in reports)]
        if not reports or not topics:
            continue
        checked += 1
        if all(any(v.get(f"{w}/stale") == "true" for v in reports) for w in topics):
            seen += 1
    self.report.invariants.append(
        Invariant(
            "inputs silent beyond stale_timeout_s reported stale",
            seen == checked,
            f"{seen} of {checked} silences (of {len(silence_windows(self.plan.actions))})",
        )
    )
