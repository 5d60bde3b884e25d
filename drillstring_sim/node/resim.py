"""``drillstring-sim resim BAG``: re-run the model of a recorded session and compare.

A bag written by ``sim_node`` holds the resolved config and node parameters (latched topic
``sim/config``, YAML, with the node's resolved topic names and time base) and, for every output
period, what the stepping loop handed to ``Simulator.advance`` (``sim/step_inputs``: NaN where
the config's embedded motion drove the model). Resets, snapshots and restores are markers on
``sim/events`` and are replayed at the same period. The topics are found under the names the
node used (namespace and remapping), so a namespaced or remapped bag works as well.

Re-running a fresh Simulator with the same inputs must reproduce every recorded output (the
MRU's ``platform/motion`` too, with the recorded sensor model and seed); this
command reports, for each output topic, the largest absolute difference and how many messages
are identical field by field, bit for bit (stamps included; :func:`message_bits`), and exits 0
only when every topic is within ``rtol * max|recorded| + atol`` (with ``--exact``: only when
every message is bit-identical).
"""

from __future__ import annotations

import argparse
import math
import struct
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from drillstring_sim.measurements import MruSpec
from drillstring_sim.node.motion import MOTION_TOPIC, MotionReference
from drillstring_sim.node.session import (
    CONFIG_TOPIC,
    EVENTS_TOPIC,
    STEP_INPUTS_TOPIC,
    fields_from_row,
    output_topics,
)
from drillstring_sim.node.state import STATE_TOPIC, card_messages, state_message

DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-12


class ResimError(RuntimeError):
    """The bag cannot be re-simulated (not a sim_node bag, unreadable, bad config)."""


@dataclass
class TopicComparison:
    """Result for one output topic."""

    topic: str
    compared: int  # messages compared
    max_abs_diff: float
    max_abs_value: float  # of the recording
    tolerance: float
    identical: int = 0  # messages identical to the recording, bit for bit (stamps included)

    @property
    def ok(self) -> bool:
        """Whether the largest difference is within the tolerance."""
        return self.compared > 0 and self.max_abs_diff <= self.tolerance

    @property
    def exact(self) -> bool:
        """Whether every compared message is bit-identical (see :func:`message_bits`)."""
        return self.compared > 0 and self.identical == self.compared


def message_bits(msg: Any) -> bytes:
    """Every field of a message (headers included), bit for bit: floats by their IEEE-754
    bits (so -0.0 differs from 0.0 and NaN payloads count), ints, bools, strings, sequences.

    Two messages have equal ``message_bits`` exactly when their CDR serialisations are equal
    up to the alignment padding, which the CDR serializer leaves uninitialised (so raw CDR
    bytes of equal messages can differ in those bytes).
    """
    parts: list[bytes] = []

    def walk(m: Any) -> None:
        if isinstance(m, (bool, np.bool_)):
            parts.append(b"b1" if m else b"b0")
        elif isinstance(m, (int, np.integer)):
            parts.append(b"i" + int(m).to_bytes(16, "little", signed=True))
        elif isinstance(m, (float, np.floating)):
            parts.append(b"f" + struct.pack("<d", float(m)))
        elif isinstance(m, str):
            data = m.encode()
            parts.append(b"s" + len(data).to_bytes(8, "little") + data)
        elif isinstance(m, (bytes, bytearray)):
            parts.append(b"y" + len(m).to_bytes(8, "little") + bytes(m))
        elif isinstance(m, np.ndarray):
            parts.append(b"a" + str(m.dtype).encode() + m.size.to_bytes(8, "little") + m.tobytes())
        elif isinstance(m, (list, tuple)) or type(m).__name__ == "array":
            parts.append(b"l" + len(m).to_bytes(8, "little"))
            for item in m:
                walk(item)
        elif hasattr(m, "get_fields_and_field_types"):
            parts.append(b"m" + type(m).__name__.encode())
            for name in m.get_fields_and_field_types():
                walk(getattr(m, name))
        else:
            raise TypeError(f"cannot compare a field of type {type(m).__name__}")

    walk(msg)
    return b"".join(parts)


def numeric_values(msg: Any) -> np.ndarray:
    """Every number of a message, flattened in field order (headers skipped: stamps and frame
    ids are not model outputs). Bools count as 0/1."""
    values: list[float] = []

    def walk(m: Any) -> None:
        if isinstance(m, (bool, np.bool_)):
            values.append(float(m))
        elif isinstance(m, (int, float, np.integer, np.floating)):
            values.append(float(m))
        elif isinstance(m, str):
            return
        elif isinstance(m, (list, tuple, np.ndarray)) or type(m).__name__ == "array":
            for item in m:
                walk(item)
        elif hasattr(m, "get_fields_and_field_types"):
            for name in m.get_fields_and_field_types():
                if name == "header":
                    continue
                walk(getattr(m, name))

    walk(msg)
    return np.asarray(values, dtype=np.float64)


def _session_of(series: Any) -> dict[str, Any] | None:
    """The sim_node session YAML of a String topic's first message (None: not one)."""
    try:
        session = yaml.safe_load(series.messages[0].data)
    except (yaml.YAMLError, AttributeError, IndexError):
        return None
    if isinstance(session, dict) and "config" in session and "node" in session:
        return session
    return None


def find_config_topic(series: dict[str, Any]) -> str | None:
    """The topic holding the sim_node session: ``/sim/config``, else ``<namespace>/sim/config``,
    else (a remapped name) any std_msgs/String topic whose first message is a session."""
    strings = [
        name
        for name, s in series.items()
        if s.msg_type == "std_msgs/msg/String" and len(s) and _session_of(s) is not None
    ]
    for name in strings:
        if name == CONFIG_TOPIC:
            return name
    for name in sorted(strings):
        if name.endswith(CONFIG_TOPIC):
            return name
    return sorted(strings)[0] if strings else None


def load_session(bag: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The recorded session of a sim_node bag (config, node parameters, namespace, resolved
    topic names, time base), and its series."""
    from drillstring_sim.bag import BagError, read_bag

    try:
        series = read_bag(bag)
    except BagError as exc:
        raise ResimError(
            f"cannot read bag {str(bag)!r}: {exc} (a bag whose recorder was killed needs "
            "'drillstring-sim bag repair' first)"
        ) from exc
    config_topic = find_config_topic(series)
    if config_topic is None:
        raise ResimError(
            f"bag {str(bag)!r} has no sim/config (under any namespace): it was not recorded "
            "by sim_node"
        )
    session = _session_of(series[config_topic])
    assert session is not None
    namespace = str(session.get("namespace") or "/")
    names = session.get("topics")
    if not isinstance(names, dict):  # bags of older sim_node versions: namespace only
        names = {t.name: t.resolved(namespace) for t in output_topics()}
        prefix = config_topic[: -len(CONFIG_TOPIC)] if config_topic.endswith(CONFIG_TOPIC) else ""
        names[STEP_INPUTS_TOPIC] = prefix + STEP_INPUTS_TOPIC
        names[EVENTS_TOPIC] = prefix + EVENTS_TOPIC
    step_topic = names.get(STEP_INPUTS_TOPIC, STEP_INPUTS_TOPIC)
    if step_topic not in series or not len(series[step_topic]):
        raise ResimError(f"bag {str(bag)!r} has no {step_topic}: it was not recorded by sim_node")
    recorded = {
        "config": session["config"],
        "node": session["node"],
        "namespace": namespace,
        "topics": {str(k): str(v) for k, v in names.items()},
        "time_base_ns": int(session.get("time_base_ns", 0) or 0),
        "config_topic": config_topic,
    }
    return recorded, series


def recorded_events(recorded: dict[str, Any], series: dict[str, Any]) -> dict[int, list[dict]]:
    """The sim/events markers by the period before which they happened."""
    topic = recorded["topics"].get(EVENTS_TOPIC, EVENTS_TOPIC)
    events: dict[int, list[dict]] = {}
    if topic not in series:
        return events
    for msg in series[topic].messages:
        try:
            ev = yaml.safe_load(msg.data)
            events.setdefault(int(ev["period"]), []).append(ev)
        except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
            raise ResimError(f"{topic}: unreadable event {msg.data!r}") from exc
    return events


def build_config(recorded: dict[str, Any], config_file: str | None, overrides: list[str]) -> Any:
    """The config to re-run: the recorded one (or ``config_file``), then ``overrides``.

    The node's output period (from its publish rate) is applied after a replacement file so
    that the periods match the recording.
    """
    from drillstring_sim import config as config_mod

    node = recorded["node"]
    period = f"numerics.output_period_s={1.0 / float(node['publish_rate_hz'])!r}"
    try:
        if config_file:
            return config_mod.load_config(
                config_file, [*node.get("overrides", []), *overrides, period]
            )
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "recorded.yaml"
            path.write_text(yaml.safe_dump(recorded["config"], sort_keys=False))
            return config_mod.load_config(path, list(overrides))
    except config_mod.ConfigError as exc:
        raise ResimError(f"config error: {exc}") from exc


def resimulate(
    bag: Path,
    config_file: str | None = None,
    overrides: list[str] | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
) -> tuple[list[TopicComparison], int, str | None]:
    """Re-run the session of ``bag``; returns (per-topic comparisons, periods run, failure)."""
    from drillstring_sim.model import Simulator, SolverError, StepInputs

    recorded, series = load_session(bag)
    cfg = build_config(recorded, config_file, overrides or [])
    profile_every = int(recorded["node"].get("profile_every", 1))
    topics_every = int(recorded["node"].get("topics_every", 1))
    topics_spread = bool(recorded["node"].get("topics_spread", False))
    compact = bool(recorded["node"].get("compact_state", False))
    sim = Simulator(cfg)
    initial = sim.save_state()
    snapshot: Any = None
    events = recorded_events(recorded, series)
    time_base_ns = recorded["time_base_ns"]
    step_topic = recorded["topics"].get(STEP_INPUTS_TOPIC, STEP_INPUTS_TOPIC)
    rows = [np.asarray(m.data, dtype=np.float64) for m in series[step_topic].messages]
    resolved = {t.name: recorded["topics"].get(t.name, t.name) for t in output_topics()}
    if compact:
        resolved[STATE_TOPIC] = recorded["topics"].get(STATE_TOPIC, STATE_TOPIC)
    # the MRU (node/motion.py): its sensor model is the recorded config's, its state goes
    # with the model's snapshot and restore, as in sim_node
    motion_full = recorded["topics"].get(MOTION_TOPIC)
    mru: MotionReference | None = None
    if motion_full in series:
        resolved[MOTION_TOPIC] = motion_full
        mru = MotionReference(
            cfg.numerics.output_period_s, MruSpec.from_mapping(recorded["config"])
        )
    mru_snapshot: Any = None
    names = [name for name, full in resolved.items() if full in series]
    recorded_msgs = {name: series[resolved[name]].messages for name in names}
    next_index = dict.fromkeys(names, 0)
    identical = dict.fromkeys(names, 0)
    diffs = dict.fromkeys(names, 0.0)
    scale = dict.fromkeys(names, 0.0)
    failure: str | None = None
    done = 0
    for k, row in enumerate(rows):
        for ev in events.get(k, []):
            if ev.get("event") == "snapshot":
                snapshot = sim.save_state()
                mru_snapshot = None if mru is None else mru.mru.save_state()
            elif ev.get("event") in ("restore", "reset"):
                state = initial if ev["event"] == "reset" else snapshot
                if state is None:
                    failure = f"period {k}: restore without an earlier snapshot in the bag"
                    break
                sim.restore_state(state)
                if mru is not None:
                    mru.mru.restore_state(None if ev["event"] == "reset" else mru_snapshot)
            time_base_ns = int(ev.get("time_base_ns", time_base_ns))
        if failure:
            break
        if not math.isclose(row[0], sim.t_s, rel_tol=0.0, abs_tol=1e-9):
            failure = f"period {k}: recorded start time {row[0]:.6f} s, model at {sim.t_s:.6f} s"
            break
        # a period that failed live (on_solver_error = pause): the node published nothing for
        # it and restored a state (events of period k + 1); whatever the model does here
        if any(ev.get("event") == "solver_error" for ev in events.get(k + 1, [])):
            try:
                sim.advance(StepInputs(**fields_from_row(row)))
            except SolverError:
                pass
            done += 1
            continue
        try:
            out = sim.advance(StepInputs(**fields_from_row(row)))
        except SolverError as exc:
            failure = f"solver failed at t = {sim.t_s:.3f} s: {exc}"
            break
        done += 1
        stamp_ns = time_base_ns + round(out.t_s * 1e9)
        produced = card_messages(out, k, topics_every, profile_every, stamp_ns, topics_spread)
        if compact:
            produced.append((STATE_TOPIC, state_message(out, stamp_ns)))
        if mru is not None:
            produced.append((MOTION_TOPIC, mru.message(out, stamp_ns)))
        for topic, msg in produced:
            if topic not in recorded_msgs:
                continue
            i = next_index[topic]
            if i >= len(recorded_msgs[topic]):
                continue  # the recording stopped before this output was written
            next_index[topic] = i + 1
            if message_bits(msg) == message_bits(recorded_msgs[topic][i]):
                identical[topic] += 1
            ref = numeric_values(recorded_msgs[topic][i])
            new = numeric_values(msg)
            if ref.shape != new.shape or not np.array_equal(np.isnan(ref), np.isnan(new)):
                diffs[topic] = math.inf
                continue
            finite = ~np.isnan(ref)
            if finite.any():
                diff = float(np.max(np.abs(new[finite] - ref[finite])))
                diffs[topic] = max(diffs[topic], diff)
                scale[topic] = max(scale[topic], float(np.max(np.abs(ref[finite]))))
    results = [
        TopicComparison(
            topic=name,
            compared=next_index[name],
            max_abs_diff=diffs[name],
            max_abs_value=scale[name],
            tolerance=rtol * scale[name] + atol,
            identical=identical[name],
        )
        for name in names
    ]
    return results, done, failure


def format_report(results: list[TopicComparison], periods: int) -> str:
    """A table: topic, messages compared, largest |difference|, tolerance, verdict."""
    width = max([len(r.topic) for r in results] + [5])
    lines = [
        f"re-simulated {periods} output periods",
        f"{'topic':<{width}}  {'compared':>8}  {'identical':>9}  {'max |diff|':>11}  "
        f"{'tolerance':>10}  ok",
    ]
    for r in results:
        lines.append(
            f"{r.topic:<{width}}  {r.compared:>8d}  {r.identical:>9d}  {r.max_abs_diff:>11.3e}  "
            f"{r.tolerance:>10.3e}  {'yes' if r.ok else 'NO'}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """The ``resim`` sub-command: 0 reproduced, 1 differences or failure, 2 bad input."""
    try:
        results, periods, failure = resimulate(
            Path(args.bag), args.config, list(args.set or []), rtol=args.rtol
        )
    except ResimError as exc:
        print(f"drillstring-sim resim: error: {exc}", file=sys.stderr)
        return 2
    print(format_report(results, periods))
    if failure:
        print(f"drillstring-sim resim: {failure}", file=sys.stderr)
        return 1
    if not results:
        print("drillstring-sim resim: the bag holds no output topics to compare", file=sys.stderr)
        return 1
    bad = [r.topic for r in results if not r.ok]
    if bad:
        print(f"not reproduced: {', '.join(bad)}")
        return 1
    if getattr(args, "exact", False):
        inexact = [r.topic for r in results if not r.exact]
        if inexact:
            print(f"not bit-identical: {', '.join(inexact)}")
            return 1
        print("all outputs reproduced bit for bit")
        return 0
    print("all outputs reproduced within tolerance")
    return 0


def register(subparsers: Any) -> None:
    """Add the ``resim`` sub-command to the ``drillstring-sim`` dispatcher."""
    p = subparsers.add_parser(
        "resim",
        help="re-run the model from a sim_node bag and compare with the recording",
        description="Re-run the model from a sim_node bag's /sim/step_inputs with the config "
        "recorded in the bag (or --config) and report, per output topic, the largest absolute "
        "difference from the recording. Exit 0 when all are within the tolerance.",
    )
    p.add_argument("bag", help="bag folder written by sim_node")
    p.add_argument(
        "--config", metavar="FILE", help="config YAML to use instead of the one recorded in the bag"
    )
    p.add_argument(
        "--set",
        nargs="+",
        metavar="KEY=VALUE",
        help="config overrides (dotted.key=value) applied on top",
    )
    p.add_argument(
        "--rtol",
        type=float,
        default=DEFAULT_RTOL,
        help=f"relative tolerance (default {DEFAULT_RTOL:g} of the largest |value|)",
    )
    p.add_argument(
        "--exact",
        action="store_true",
        help="exit 0 only when every output message is identical bit for bit (stamps included)",
    )
    p.set_defaults(func=run)
