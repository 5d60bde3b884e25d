"""The dashboard's ROS side: a client of a running ``sim_node``, never a second simulator.

:class:`LiveClient` is an rclpy node (``drillstring_dashboard``, in the simulator's namespace)
that

- subscribes to the node's outputs **best effort** (a best-effort reader never holds a
  reliable writer back: the node publishes as it does with no one listening) and takes the
  high-rate ones itself, every :data:`POLL_PERIOD_S`, straight from the subscriptions, as the
  node takes its inputs (node/input_poll.py): an rclpy executor would spend 0.2-0.6 ms of Python
  on each of 300-3000 messages a second. Each topic is decimated by its DDS reception time to at
  most ``max_rate_hz`` samples a second, the Float64 / Bool ones are decoded from their CDR
  bytes, and of the large messages (lateral profile, markers) only the newest of a poll is
  deserialised;
- feeds a :class:`~drillstring_sim.view.rigstate.RigState` with the messages' stamps;
- sends the operator's commands on the node's own interfaces: ``rotary_speed_cmd`` and
  ``compensator/force_cmd`` (std_msgs/Float64, as any controller), the services ``~/pause``,
  ``~/step``, ``~/reset``, ``~/snapshot``, ``~/restore`` and the parameter service
  (``clock_mode``, ``time_scale``). Every answer, a refusal included, comes back as text through
  a callback; an input the node refuses is reported on its /diagnostics, which the page shows.

The low-rate topics (/diagnostics, ``sim/config``, ``sim/events``) and the service answers are
served by a single-threaded executor in its own thread.
"""

from __future__ import annotations

import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from drillstring_sim.view import rigstate as rs

POLL_PERIOD_S = 0.02  # the poll thread takes the waiting messages 50 times a second
DEFAULT_MAX_RATE_HZ = 200.0  # samples a second kept per topic (the display's decimation)
LARGE_MAX_RATE_HZ = 5.0  # lateral profile and markers deserialised at most this often
CLIENT_NODE_NAME = "drillstring_dashboard"
SERVICE_TIMEOUT_S = 10.0

_F64_LE = struct.Struct("<d")
_STAMP_LE = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")
# messages whose CDR starts with a std_msgs/Header (its stamp right after the encapsulation)
_HEADER_FIRST = ("joint_states", "bit/wrench")
_F64_BE = struct.Struct(">d")


def decode_float64(data: bytes) -> float:
    """std_msgs/Float64 from its CDR bytes (4-byte encapsulation header, then the double)."""
    if len(data) < 12:
        raise ValueError(f"Float64 CDR needs 12 bytes, got {len(data)}")
    return (_F64_LE if data[1] == 1 else _F64_BE).unpack_from(data, 4)[0]


def header_stamp_ns(data: bytes) -> int:
    """The header stamp (ns) of a message whose CDR starts with std_msgs/Header."""
    if len(data) < 12:
        raise ValueError(f"a stamped message needs >= 12 CDR bytes, got {len(data)}")
    sec, nsec = (_STAMP_LE if data[1] == 1 else _STAMP_BE).unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


def decode_bool(data: bytes) -> bool:
    """std_msgs/Bool from its CDR bytes."""
    if len(data) < 5:
        raise ValueError(f"Bool CDR needs 5 bytes, got {len(data)}")
    return data[4] != 0


class RateGate:
    """Keeps at most ``max_rate_hz`` samples a second of a stream, by their time (the
    message's sim-time stamp: a burst of a node catching up is decimated as the steady
    stream is; the large messages by their arrival)."""

    def __init__(self, max_rate_hz: float) -> None:
        if not max_rate_hz > 0:
            raise ValueError(f"max_rate_hz must be > 0, got {max_rate_hz!r}")
        self.min_gap_s = 1.0 / max_rate_hz
        self._next = -float("inf")
        self.passed = 0
        self.skipped = 0

    def admit(self, t_s: float) -> bool:
        if t_s + 1e-9 < self._next:
            self.skipped += 1
            return False
        self._next = t_s + self.min_gap_s
        self.passed += 1
        return True


class LiveClient:
    """See the module docstring. ``start()`` spins; ``close()`` stops and destroys it."""

    def __init__(
        self,
        state: rs.RigState,
        *,
        namespace: str = "/",
        node_name: str = "sim_node",
        max_rate_hz: float = DEFAULT_MAX_RATE_HZ,
        context: Any = None,
    ) -> None:
        import rclpy
        from rclpy.callback_groups import CallbackGroup, MutuallyExclusiveCallbackGroup
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from drillstring_sim import topics as tp

        class _Polled(CallbackGroup):
            """Never served by the executor (not even waited on): the poll thread takes."""

            def can_execute(self, entity: Any) -> bool:
                return False

            def beginning_execution(self, entity: Any) -> bool:
                return False

            def ending_execution(self, entity: Any) -> None:
                return None

        self.state = state
        self._own_context = context is None
        if context is None:
            from rclpy.context import Context

            context = Context()
            rclpy.init(
                context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO
            )
        self.context = context
        ns = "/" + namespace.strip("/") if namespace.strip("/") else "/"
        self.node = Node(CLIENT_NODE_NAME, namespace=ns, context=context)
        self.namespace = ns
        self.sim_node_name = node_name
        self.max_rate_hz = float(max_rate_hz)
        best_effort = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
        large_qos = QoSProfile(depth=2, reliability=ReliabilityPolicy.BEST_EFFORT)
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        polled = _Polled()
        self._served = MutuallyExclusiveCallbackGroup()
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Path
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Bool, Float64, Float64MultiArray, String
        from visualization_msgs.msg import MarkerArray

        self._deserialize = deserialize_message
        sub = self.node.create_subscription
        # (subscription, handler(data, arrival) ) for the poll thread
        self._polled: list[tuple[Any, Callable[[bytes, int], None], RateGate, bool]] = []
        # stamps of the newest joint_states (every message, kept or not): the unstamped
        # messages of a poll are given the stamps of their periods (the node publishes one of
        # each topic per period)
        self._stamps: deque[int] = deque(maxlen=1000)

        def polled_sub(
            topic: str, cls: type, handler: Callable[[bytes, int], None], qos: Any, rate: float
        ) -> None:
            s = sub(cls, topic, lambda _m: None, qos, callback_group=polled, raw=True)
            self._polled.append((s, handler, RateGate(rate), topic in _HEADER_FIRST))

        rate = self.max_rate_hz
        polled_sub("joint_states", JointState, self._on_joint_states, best_effort, rate)
        polled_sub("bit/wrench", WrenchStamped, self._on_bit_wrench, best_effort, rate)
        polled_sub("sim/applied_inputs", Float64MultiArray, self._on_applied, best_effort, rate)
        for topic in rs.SCALAR_TOPICS:
            cls = Bool if topic == "bit/stick" else Float64
            polled_sub(topic, cls, self._scalar_handler(topic, cls is Bool), best_effort, rate)
        self._large: dict[str, tuple[Any, type, Callable[[Any], None], RateGate]] = {}
        for topic, cls, fn in (
            (
                "seawater/lateral_profile",
                Path,
                lambda m: state.set_profile(rs.profile_from_path(m)),
            ),
            ("string/markers", MarkerArray, lambda m: state.set_string(rs.string_from_markers(m))),
        ):
            s = sub(cls, topic, lambda _m: None, large_qos, callback_group=polled, raw=True)
            self._large[topic] = (s, cls, fn, RateGate(LARGE_MAX_RATE_HZ))
        sub(
            DiagnosticArray,
            "/diagnostics",
            self._on_diagnostics,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
            callback_group=self._served,
        )
        sub(
            String,
            "sim/config",
            lambda m: state.set_config(m.data),
            latched,
            callback_group=self._served,
        )
        sub(
            String,
            "sim/events",
            lambda m: state.add_event(m.data),
            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
            callback_group=self._served,
        )
        self._float = Float64
        self.pub_rotary = self.node.create_publisher(
            Float64, tp.TOPIC_BY_NAME["rotary_speed_cmd"].name, 10
        )
        self.pub_force = self.node.create_publisher(
            Float64, tp.TOPIC_BY_NAME["compensator/force_cmd"].name, 10
        )
        from rcl_interfaces.srv import SetParameters
        from std_srvs.srv import SetBool, Trigger

        base = f"{node_name}"
        self._trigger = {
            name: self.node.create_client(Trigger, f"{base}/{name}", callback_group=self._served)
            for name in ("step", "reset", "snapshot", "restore")
        }
        self._pause = self.node.create_client(SetBool, f"{base}/pause", callback_group=self._served)
        self._params = self.node.create_client(
            SetParameters, f"{base}/set_parameters", callback_group=self._served
        )
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self.node)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.poll_errors = 0
        self.last_poll_error = ""

    # -- feeding ------------------------------------------------------------------------------
    def _on_joint_states(self, data: bytes, _t_ns: int) -> None:
        from sensor_msgs.msg import JointState

        self.state.add_joint_states(self._deserialize(data, JointState))

    def _on_bit_wrench(self, data: bytes, _t_ns: int) -> None:
        from geometry_msgs.msg import WrenchStamped

        self.state.add_bit_wrench(self._deserialize(data, WrenchStamped))

    def _on_applied(self, data: bytes, t_ns: int) -> None:
        from std_msgs.msg import Float64MultiArray

        msg = self._deserialize(data, Float64MultiArray)
        # its own time is the stamp in float seconds: at an epoch of 1.8e9 s that is off by up
        # to a few hundred ns, so the period's exact stamp is taken when it is that one
        own = round(float(msg.data[0]) * 1e9) if len(msg.data) else t_ns
        self.state.add_applied(msg, t_ns if abs(own - t_ns) < 10_000 else own)

    def _scalar_handler(self, topic: str, is_bool: bool) -> Callable[[bytes, int], None]:
        def handle(data: bytes, t_ns: int) -> None:
            value = float(decode_bool(data)) if is_bool else decode_float64(data)
            self.state.add_scalar_topic(topic, t_ns, value)

        return handle

    def _assign_stamps(self, k: int) -> list[int | None]:
        """Stamps for the ``k`` unstamped messages of one topic taken in a poll: the newest
        ``k`` period stamps seen (None where fewer are known)."""
        known = list(self._stamps)[-k:] if k else []
        return [None] * (k - len(known)) + known

    def _on_diagnostics(self, msg: Any) -> None:
        self.state.set_diagnostics(msg)

    def poll_once(self) -> int:
        """Take every waiting message of the polled topics; returns how many were taken."""
        from drillstring_sim.node.input_poll import take_waiting

        n = 0
        for sub, handler, gate, stamped in self._polled:
            taken: list[bytes] = []
            n += take_waiting(sub, lambda d, _a, taken=taken: taken.append(d), max_takes=1000)
            if not taken:
                continue
            if stamped:
                stamps: list[int | None] = [header_stamp_ns(d) for d in taken]
                if sub.topic_name.endswith("joint_states"):
                    self._stamps.extend(t for t in stamps if t is not None)
            else:
                stamps = self._assign_stamps(len(taken))
            for data, t_ns in zip(taken, stamps, strict=True):
                if t_ns is None or not gate.admit(t_ns * 1e-9):
                    continue
                try:
                    handler(data, t_ns)
                except Exception as exc:  # one bad message, not the others
                    self.poll_errors += 1
                    self.last_poll_error = f"{type(exc).__name__}: {exc}"
        for sub, cls, fn, gate in self._large.values():
            newest: list[tuple[bytes, float]] = []
            n += take_waiting(sub, lambda d, a, newest=newest: newest.append((d, a)), max_takes=100)
            if newest and gate.admit(newest[-1][1]):
                fn(self._deserialize(newest[-1][0], cls))
        return n

    def _poll_loop(self) -> None:
        while not self._stop.is_set():
            t0 = time.monotonic()
            try:
                self.poll_once()
            except Exception as exc:  # a destroyed context at shutdown, a bad message
                if self._stop.is_set():
                    return
                self.poll_errors += 1
                self.last_poll_error = f"{type(exc).__name__}: {exc}"
            self._stop.wait(max(0.0, POLL_PERIOD_S - (time.monotonic() - t0)))

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.2)
            except Exception:
                if self._stop.is_set() or not self.context.ok():
                    return
                raise

    def start(self) -> None:
        for target, name in ((self._spin, "dashboard_ros"), (self._poll_loop, "dashboard_poll")):
            t = threading.Thread(target=target, name=name, daemon=True)
            t.start()
            self._threads.append(t)

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(2.0)
        try:
            self._executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            if self._own_context:
                import rclpy

                rclpy.try_shutdown(context=self.context)

    # -- commands -----------------------------------------------------------------------------
    def publish_rotary(self, rad_s: float) -> str:
        """Send a rotary-speed set-point (rad/s) on ``rotary_speed_cmd``; the node checks it."""
        self.pub_rotary.publish(self._float(data=float(rad_s)))
        return f"sent rotary_speed_cmd {rad_s:g} rad/s"

    def publish_force(self, newton: float) -> str:
        """Send an active compensator force (N, up positive) on ``compensator/force_cmd``."""
        self.pub_force.publish(self._float(data=float(newton)))
        return f"sent compensator/force_cmd {newton:g} N"

    def _call(
        self,
        client: Any,
        request: Any,
        what: str,
        done: Callable[[bool, str], None],
        answer: Callable[[Any], tuple[bool, str]],
    ) -> None:
        if not client.service_is_ready():
            done(False, f"{what}: service {client.srv_name} not available (is the node running?)")
            return
        future = client.call_async(request)
        started = time.monotonic()

        def finished(f: Any) -> None:
            exc = f.exception()
            if exc is not None:
                done(False, f"{what}: {type(exc).__name__}: {exc}")
                return
            ok, text = answer(f.result())
            done(ok, f"{what}: {text} ({1e3 * (time.monotonic() - started):.0f} ms)")

        future.add_done_callback(finished)

    def call_trigger(self, name: str, done: Callable[[bool, str], None]) -> None:
        """``~/step`` | ``~/reset`` | ``~/snapshot`` | ``~/restore``; ``done(ok, text)``."""
        from std_srvs.srv import Trigger

        self._call(
            self._trigger[name],
            Trigger.Request(),
            name,
            done,
            lambda r: (bool(r.success), str(r.message) or ("ok" if r.success else "refused")),
        )

    def call_pause(self, paused: bool, done: Callable[[bool, str], None]) -> None:
        """``~/pause`` (std_srvs/SetBool)."""
        from std_srvs.srv import SetBool

        self._call(
            self._pause,
            SetBool.Request(data=bool(paused)),
            "pause" if paused else "resume",
            done,
            lambda r: (bool(r.success), str(r.message)),
        )

    def set_parameter(self, name: str, value: Any, done: Callable[[bool, str], None]) -> None:
        """Set one live parameter of the node; its refusal reason comes back in ``done``."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        request = SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]
        )

        def answer(r: Any) -> tuple[bool, str]:
            res = r.results[0] if r.results else None
            if res is None:
                return False, "no answer"
            if res.successful:
                return True, f"{name} = {value!r}"
            return False, f"refused: {res.reason}"

        self._call(self._params, request, f"set {name}", done, answer)
