"""``drillstring-sim foxglove``: the node's topics on a Foxglove WebSocket (foxglove-sdk).

What foxglove_bridge does for a ROS install, for a pip install (no ``ros2``, no bridge
package): every topic of the node (its namespace, plus /diagnostics, /clock, /tf, /tf_static)
is advertised as a channel with its ROS 2 type as a ``ros2msg`` schema (the full ``.msg`` text
with its nested types, as rosbag2 writes it: ``bag.msgdefs.ros2msg_schema``) and message
encoding ``cdr``; the CDR bytes are forwarded as received (rclpy raw subscriptions), so Foxglove
decodes them as it does from foxglove_bridge or from the node's bags. A topic is subscribed in
ROS only while a Foxglove client subscribes to its channel (as foxglove_bridge does), best
effort (transient local where the publisher latches: ``sim/config``, /tf_static), and taken
from the subscription by a poll thread, not by rclpy's executor.

Time: the server declares the ``time`` capability and broadcasts the node's /clock (sim time),
and every message is logged at that sim time, as the node's bag logs it, so a live session and
a recording of it have the same time axis in Foxglove.

Protocol facts (foxglove-sdk 0.30.3; /work/shared/ROS_NOTES.md): the server negotiates the
WebSocket subprotocol ``foxglove.sdk.v1`` and refuses a client offering only the older name
``foxglove.websocket.v1`` (HTTP 400); the Foxglove app offers both.
"""

from __future__ import annotations

import signal
import threading
import time
from typing import Any

POLL_PERIOD_S = 0.005
DISCOVERY_PERIOD_S = 1.0
GLOBAL_TOPICS = ("/diagnostics", "/clock", "/tf", "/tf_static")
SKIPPED_TOPICS = ("/rosout", "/parameter_events")  # every node's; not the simulator's
NODE_NAME = "drillstring_foxglove"


def in_namespace(node_namespace: str, namespace: str) -> bool:
    """Whether a publisher's node namespace is the bridged one."""
    return node_namespace.rstrip("/") == ("/" + namespace.strip("/")).rstrip("/")


class FoxgloveBridge:
    """See the module docstring. ``start()``, then ``close()``."""

    def __init__(
        self,
        *,
        namespace: str = "/",
        port: int = 8765,
        max_rate_hz: float = 0.0,
        context: Any = None,
    ) -> None:
        import foxglove
        import rclpy
        from foxglove import Capability
        from rclpy.callback_groups import CallbackGroup
        from rclpy.node import Node

        class _Polled(CallbackGroup):
            def can_execute(self, entity: Any) -> bool:
                return False

            def beginning_execution(self, entity: Any) -> bool:
                return False

            def ending_execution(self, entity: Any) -> None:
                return None

        self._group = _Polled()
        self._own_context = context is None
        if context is None:
            from rclpy.context import Context

            context = Context()
            rclpy.init(
                context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO
            )
        self.context = context
        self.namespace = namespace
        ns = "/" + namespace.strip("/") if namespace.strip("/") else "/"
        self.node = Node(NODE_NAME, namespace=ns, context=context)
        self.max_rate_hz = float(max_rate_hz)
        self._lock = threading.Lock()
        self.channels: dict[str, Any] = {}  # topic -> foxglove Channel
        self._types: dict[str, str] = {}
        self._subs: dict[str, Any] = {}  # topic -> rclpy raw subscription (while wanted)
        self._wanted: dict[str, int] = {}  # topic -> Foxglove subscribers
        self._next_log: dict[str, float] = {}
        self._clock_sub: Any = None
        self.sim_time_ns: int | None = None
        self.forwarded = 0
        self.errors: list[str] = []
        bridge = self

        class Listener(foxglove.ServerListener):
            def on_subscribe(self, client: Any, channel: Any) -> None:
                bridge._want(channel.topic, +1)

            def on_unsubscribe(self, client: Any, channel: Any) -> None:
                bridge._want(channel.topic, -1)

        self.server = foxglove.start_server(
            name="drillstring_sim",
            host="127.0.0.1",
            port=port,
            capabilities=[Capability.Time],
            server_listener=Listener(),
        )
        self.port = self.server.port
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    # -- ROS side -----------------------------------------------------------------------------
    def _qos(self, topic: str) -> Any:
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        latched = any(
            i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
            for i in self.node.get_publishers_info_by_topic(topic)
        )
        if latched:
            return QoSProfile(
                depth=1,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL,
            )
        return QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)

    def _subscribe(self, topic: str) -> Any:
        from drillstring_sim.bag.msgdefs import get_message_class

        cls = get_message_class(self._types[topic])
        return self.node.create_subscription(
            cls, topic, lambda _m: None, self._qos(topic), callback_group=self._group, raw=True
        )

    def _want(self, topic: str, delta: int) -> None:
        """A Foxglove client (un)subscribed to a channel: (un)subscribe in ROS."""
        with self._lock:
            n = max(0, self._wanted.get(topic, 0) + delta)
            self._wanted[topic] = n
            try:
                if n > 0 and topic not in self._subs and topic in self._types:
                    self._subs[topic] = self._subscribe(topic)
                elif n == 0 and topic in self._subs and topic != "/clock":
                    self.node.destroy_subscription(self._subs.pop(topic))
            except Exception as exc:  # an unknown type: the channel stays silent, said once
                self.errors.append(f"{topic}: {type(exc).__name__}: {exc}")

    def discover(self) -> int:
        """Advertise a channel for every new topic of the node; returns how many were added."""
        from foxglove import Channel, Schema

        from drillstring_sim.bag.msgdefs import MessageTypeError, ros2msg_schema

        added = 0
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.channels or topic in self._types or not types:
                continue
            if topic in SKIPPED_TOPICS or topic.endswith(("/rosout", "/parameter_events")):
                continue
            if topic not in GLOBAL_TOPICS and not any(
                in_namespace(i.node_namespace, self.namespace)
                for i in self.node.get_publishers_info_by_topic(topic)
                if i.node_name != NODE_NAME
            ):
                continue  # another namespace's, or only this bridge's (none)
            msg_type = types[0]
            try:
                schema = ros2msg_schema(msg_type)
            except MessageTypeError as exc:  # a type not installed here
                if topic not in self._types:
                    self.errors.append(f"{topic}: {exc}")
                    self._types[topic] = ""
                continue
            with self._lock:
                self._types[topic] = msg_type
                self.channels[topic] = Channel(
                    topic,
                    schema=Schema(name=msg_type, encoding="ros2msg", data=schema.encode()),
                    message_encoding="cdr",
                )
                if topic == "/clock" and self._clock_sub is None:
                    self._clock_sub = self._subs.setdefault(topic, self._subscribe(topic))
            added += 1
        return added

    def poll_once(self) -> int:
        """Forward every waiting message of the subscribed topics; returns how many."""
        from drillstring_sim.node.input_poll import take_waiting

        with self._lock:
            subs = list(self._subs.items())
        # every waiting message, then in the order DDS received them: each is logged at the
        # /clock time received just before it (a late poll does not stamp a second of
        # messages with the newest clock)
        waiting: list[tuple[float, int, str, bytes]] = []
        for topic, sub in subs:
            try:
                take_waiting(
                    sub,
                    lambda d, a, topic=topic: waiting.append((a, len(waiting), topic, d)),
                    max_takes=1000,
                )
            except Exception as exc:  # a subscription destroyed meanwhile
                if not self._stop.is_set():
                    self.errors.append(f"{topic}: {type(exc).__name__}: {exc}")
        waiting.sort()
        for arrival, _k, topic, data in waiting:
            if topic == "/clock":
                # builtin_interfaces/Time right after the CDR header
                sec = int.from_bytes(data[4:8], "little", signed=True)
                nsec = int.from_bytes(data[8:12], "little")
                self.sim_time_ns = sec * 1_000_000_000 + nsec
                self.server.broadcast_time(self.sim_time_ns)
                if self._wanted.get(topic, 0) == 0:
                    continue
            if self.max_rate_hz > 0:
                if arrival < self._next_log.get(topic, 0.0):
                    continue
                self._next_log[topic] = arrival + 1.0 / self.max_rate_hz
            channel = self.channels.get(topic)
            if channel is not None:
                channel.log(data, log_time=self.sim_time_ns or time.time_ns())
                self.forwarded += 1
        return len(waiting)

    def _poll_loop(self) -> None:
        next_discovery = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_discovery:
                try:
                    self.discover()
                except Exception as exc:
                    if self._stop.is_set():
                        return
                    self.errors.append(f"discovery: {type(exc).__name__}: {exc}")
                next_discovery = now + DISCOVERY_PERIOD_S
            self.poll_once()
            self._stop.wait(POLL_PERIOD_S)

    def start(self) -> None:
        t = threading.Thread(target=self._poll_loop, name="foxglove_poll", daemon=True)
        t.start()
        self._threads.append(t)

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(2.0)
        self.server.stop()
        self.node.destroy_node()
        if self._own_context:
            import rclpy

            rclpy.try_shutdown(context=self.context)


def run_bridge(
    *,
    namespace: str = "/",
    port: int = 8765,
    max_rate_hz: float = 0.0,
    with_node: bool = False,
    node_args: str = "",
    nice: int = 10,
) -> int:
    """The ``foxglove`` command: serve until SIGINT / SIGTERM (or the started node's end)."""
    from drillstring_sim.view import server

    if not 0 <= port <= 65535:
        print(f"error: --port must be in [0, 65535], got {port}")
        return 2
    busy = server.check_port(port)
    if busy is not None:
        print(f"error: {busy}")
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = server.start_node(node_args) if with_node else None
    server.lower_priority(nice)  # after the node's start: the node keeps its priority
    bridge = FoxgloveBridge(namespace=namespace, port=port, max_rate_hz=max_rate_hz)
    bridge.start()
    print(
        f"foxglove: ws://127.0.0.1:{bridge.port}  (open it in Foxglove: Open connection > "
        "Foxglove WebSocket; layout config/foxglove/drillstring_sim.json; Ctrl-C stops)",
        flush=True,
    )
    reported = 0
    try:
        while not stop.wait(0.5):
            if node is not None and node.poll() is not None:
                print(f"foxglove: the node exited with code {node.returncode}; stopping")
                break
            for text in bridge.errors[reported:]:
                print(f"foxglove: {text}", flush=True)
            reported = len(bridge.errors)
    finally:
        bridge.close()
        server.stop_node(node)
    return 0
