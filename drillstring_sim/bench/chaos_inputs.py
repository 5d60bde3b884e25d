"""The input storm of ``drillstring-sim chaos``: a process of its own that publishes the plan's
input streams (:mod:`.chaos_plan`, actions ``inputs``) on the node's input topics.

A process apart from the bench, so that 5 kHz of publishing in Python does not delay the
bench's service calls whose answer times it measures. Run as ``python -m
drillstring_sim.bench.chaos_inputs PLAN.json WORK_DIR``: it makes one publisher per (topic,
QoS) that the plan uses, writes ``WORK_DIR/inputs.ready`` once they match the node's
subscriptions (or after ``MATCH_TIMEOUT_S``), waits for ``WORK_DIR/inputs.go`` (the storm's
start, a ``time.monotonic()`` value: the clock is the same across processes), publishes every
stream at its times, and writes what it sent, per topic and kind of value, to
``WORK_DIR/inputs.json``. SIGINT and SIGTERM end it cleanly at any moment (the counts are
written).
"""

from __future__ import annotations

import json
import math
import random
import sys
import time
from pathlib import Path
from typing import Any

from drillstring_sim.bench.chaos_plan import TOPIC_FIELDS, bad_value, valid_value

MATCH_TIMEOUT_S = 20.0
GO_TIMEOUT_S = 600.0
TICK_S = 0.001
KINDS = ("valid", "nan", "inf", "out_of_range")


def _qos(spec: dict[str, str]) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    history = spec["history"]
    if history == "keep_all":
        profile = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1)
    else:
        profile = QoSProfile(depth=int(history.rsplit("_", 1)[1]))
    profile.reliability = (
        ReliabilityPolicy.RELIABLE
        if spec["reliability"] == "reliable"
        else ReliabilityPolicy.BEST_EFFORT
    )
    profile.durability = (
        DurabilityPolicy.TRANSIENT_LOCAL
        if spec["durability"] == "transient_local"
        else DurabilityPolicy.VOLATILE
    )
    return profile


def qos_key(spec: dict[str, str]) -> str:
    """One QoS combination as text (reliability/durability/history)."""
    return f"{spec['reliability']}/{spec['durability']}/{spec['history']}"


class _Stream:
    """One ``inputs`` action: its publisher, its values, how many it sent of each kind."""

    def __init__(self, action: dict[str, Any], pub: Any, msg_cls: Any, limits: dict) -> None:
        a = action["args"]
        self.t0 = float(action["t_s"])
        self.t1 = self.t0 + float(a["duration_s"])
        self.rate = float(a["rate_hz"])
        self.topic = a["topic"]
        self.pattern = a["pattern"]
        self.pub = pub
        self.cls = msg_cls
        self.fields = TOPIC_FIELDS[self.topic]
        self.limits = [float(limits.get(f, 1.0)) for f in self.fields]
        self.rng = random.Random(a["seed"])
        self.sent = 0

    def kind(self) -> str:
        if self.pattern in ("valid", "burst"):
            return "valid"
        if self.pattern == "mixed":
            return self.rng.choice(KINDS)
        return self.pattern

    def message(self, kind: str) -> Any:
        values = [
            valid_value(self.rng, f, lim) for f, lim in zip(self.fields, self.limits, strict=False)
        ]
        if kind != "valid":
            i = self.rng.randrange(len(values))
            values[i] = bad_value(self.rng, kind, self.limits[i])
        if len(values) == 2:  # platform/drift: geometry_msgs/Vector3
            return self.cls(x=values[0], y=values[1], z=0.0)
        return self.cls(data=values[0])

    def due(self, now_s: float) -> int:
        """Messages due by ``now_s`` (storm time) not yet sent."""
        if now_s < self.t0:
            return 0
        n = math.floor((min(now_s, self.t1) - self.t0) * self.rate) + 1
        return max(0, n - self.sent)


def main(argv: list[str] | None = None) -> int:
    from drillstring_sim.node.stop_signals import install_stop_handlers

    stop = install_stop_handlers()
    args = sys.argv[1:] if argv is None else argv
    plan = json.loads(Path(args[0]).read_text())
    work = Path(args[1])
    namespace = args[2] if len(args) > 2 else ""
    import rclpy
    from geometry_msgs.msg import Vector3
    from rclpy.context import Context
    from rclpy.node import Node
    from std_msgs.msg import Float64

    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    sent: dict[str, dict[str, int]] = {}
    qos_used: dict[str, int] = {}
    errors: list[str] = []
    node = None
    try:
        node = Node("drillstring_sim_chaos_inputs", context=ctx, namespace=namespace or None)
        pubs: dict[tuple[str, str], Any] = {}
        streams = []
        for action in plan["actions"]:
            if action["kind"] != "inputs":
                continue
            a = action["args"]
            cls = Vector3 if a["topic"] == "platform/drift" else Float64
            key = (a["topic"], qos_key(a["qos"]))
            if key not in pubs:
                pubs[key] = node.create_publisher(cls, a["topic"], _qos(a["qos"]))
            qos_used[key[1]] = qos_used.get(key[1], 0) + 1
            streams.append(_Stream(action, pubs[key], cls, plan["limits"]))
        deadline = time.monotonic() + MATCH_TIMEOUT_S
        while not stop.is_set() and time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in pubs.values()):
                break
            time.sleep(0.05)
        (work / "inputs.ready").write_text(str(len(pubs)))
        go = work / "inputs.go"
        deadline = time.monotonic() + GO_TIMEOUT_S
        while not stop.is_set() and not go.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        t0 = float(go.read_text()) if go.exists() else time.monotonic()
        streams.sort(key=lambda s: s.t0)
        active: list[_Stream] = []
        i = 0
        while not stop.is_set() and (i < len(streams) or active):
            now = time.monotonic() - t0
            while i < len(streams) and streams[i].t0 <= now:
                active.append(streams[i])
                i += 1
            for s in active:
                for _ in range(s.due(now)):
                    kind = s.kind()
                    try:
                        s.pub.publish(s.message(kind))
                    except Exception as exc:  # reported, the storm goes on
                        errors.append(f"{s.topic}: {type(exc).__name__}: {exc}")
                    s.sent += 1
                    per = sent.setdefault(s.topic, dict.fromkeys(KINDS, 0))
                    per[kind] += 1
            active = [s for s in active if now < s.t1]
            nxt = min([s.t0 for s in streams[i : i + 1]] + [now + TICK_S * 20])
            time.sleep(max(0.0, min(TICK_S, nxt - now)) if active else max(0.0, nxt - now))
    finally:
        (work / "inputs.json").write_text(
            json.dumps({"sent": sent, "qos": qos_used, "errors": errors[:50]}, indent=1)
        )
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return 0


if __name__ == "__main__":
    sys.exit(main())
