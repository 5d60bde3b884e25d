"""The ROS side of ``drillstring-sim chaos`` in the bench process: what it watches and how it
calls the node.

:class:`Monitor` holds two rclpy nodes, each spun by its own executor thread: one watches
(/clock, ``sim/events``, the node's /diagnostics reports, subscriptions with random QoS), the
other calls (the node's services, its parameter service, its lifecycle ``change_state``), so
that a flood of /clock messages in fast mode does not delay the answers whose times are
measured. :func:`cli_param_set` and :func:`cli_lifecycle_set` go through the stock ``ros2``
command line (the kit) instead, as an engineer does.
"""

from __future__ import annotations

import itertools
import math
import re
import subprocess
import threading
import time
from collections import Counter
from typing import Any

import yaml

# a ros2 CLI call that failed to find the node (discovery): tried again, this often
CLI_ATTEMPTS = 3


def parameter_value_msg(value: Any) -> Any:
    """An ``rcl_interfaces/ParameterValue`` of a Python value (None: NOT_SET, a deletion)."""
    from rcl_interfaces.msg import ParameterType, ParameterValue

    if value is None:
        return ParameterValue(type=ParameterType.PARAMETER_NOT_SET)
    if isinstance(value, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    if isinstance(value, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    if isinstance(value, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    if isinstance(value, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    return ParameterValue(
        type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=[str(v) for v in value]
    )


def _qos(reliability: str, durability: str, depth: int = 10) -> Any:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE
        if reliability == "reliable"
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if durability == "transient_local"
        else DurabilityPolicy.VOLATILE,
    )


class Monitor:
    """Watches the node and calls it (see the module docstring). Thread-safe."""

    def __init__(self, context: Any, node_name: str, resolve: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String

        self.node_name = node_name  # fully qualified, e.g. /rig1/sim_node
        self.lock = threading.Lock()
        self.watch = Node("drillstring_sim_chaos_watch", context=context)
        self.caller = Node("drillstring_sim_chaos_calls", context=context)
        # /clock
        self.clock_msgs = 0
        self.clock_backwards: list[tuple[int, int]] = []
        self._last_clock = -1
        # /diagnostics of this node: arrival times, the last report, the inputs' states
        self.diag_times: list[float] = []
        self.last_diag: dict[str, dict[str, str]] = {}
        self.input_reports: list[tuple[float, dict[str, str]]] = []
        self.clock_reports: list[tuple[float, dict[str, str]]] = []
        self.lockstep_timeouts = 0
        self.events: list[dict[str, Any]] = []
        self.subscribed: Counter[str] = Counter()  # messages on the random-QoS subscriptions
        best_effort = _qos("best_effort", "volatile", 100)
        self.watch.create_subscription(Clock, "/clock", self._on_clock, best_effort)
        self.watch.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        self.watch.create_subscription(String, resolve("sim/events"), self._on_event, 100)
        self._clients: dict[str, Any] = {}
        self._stop = threading.Event()
        self._threads = []
        self._executors = []
        # The storm's subscriptions come and go on the watch node from the storm's threads.
        # rclpy's executor must not build its wait set while one is destroyed (the destroyed
        # subscription's event handler raises InvalidHandle in add_to_wait_set, which ended
        # this thread 35 minutes into a one-hour storm): its spin_once and every create or
        # destroy take this lock.
        self._watch_lock = threading.Lock()
        for node, lock in ((self.watch, self._watch_lock), (self.caller, None)):
            ex = SingleThreadedExecutor(context=context)
            ex.add_node(node)
            self._executors.append(ex)
            th = threading.Thread(target=self._spin, args=(ex, lock), daemon=True)
            th.start()
            self._threads.append(th)

    def _spin(self, executor: Any, lock: threading.Lock | None) -> None:
        while not self._stop.is_set():
            try:
                if lock is None:
                    executor.spin_once(timeout_sec=0.05)
                else:
                    with lock:
                        executor.spin_once(timeout_sec=0.05)
            except Exception:  # a context shut down under the executor: the end
                if self._stop.is_set():
                    return
                raise

    # watching ----------------------------------------------------------------------------------

    def _on_clock(self, msg: Any) -> None:
        t = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        with self.lock:
            self.clock_msgs += 1
            if t < self._last_clock:
                self.clock_backwards.append((self._last_clock, t))
            self._last_clock = max(self._last_clock, t)

    def _on_diag(self, msg: Any) -> None:
        found: dict[str, dict[str, str]] = {}
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if values.get("node") == self.node_name:
                values["_level"] = str(st.level[0] if isinstance(st.level, bytes) else st.level)
                values["_message"] = st.message
                found[st.name] = values
        if not found:
            return
        now = time.monotonic()
        with self.lock:
            self.diag_times.append(now)
            self.last_diag = found
            inputs = found.get("drillstring_sim: inputs")
            if inputs is not None:
                self.input_reports.append((now, inputs))
            clock = found.get("drillstring_sim: clock", {})
            if clock:
                self.clock_reports.append((now, clock))
            try:
                self.lockstep_timeouts = max(
                    self.lockstep_timeouts, int(clock.get("lockstep_timeouts", "0"))
                )
            except ValueError:
                pass

    def _on_event(self, msg: Any) -> None:
        try:
            ev = yaml.safe_load(msg.data)
        except yaml.YAMLError:
            return
        if isinstance(ev, dict):
            with self.lock:
                self.events.append(ev)

    def diag_gap_max(self, since: float, until: float) -> float:
        """The longest wall time without a /diagnostics report of the node in [since, until]."""
        with self.lock:
            times = [t for t in self.diag_times if since <= t <= until]
        edges = [since, *times, until]
        return max((b - a for a, b in itertools.pairwise(edges)), default=math.inf)

    def subscribe(self, table_name: str, resolved: str, reliability: str, durability: str) -> Any:
        """A raw subscription on an output (``resolved`` name) with this QoS, counting."""
        from rclpy.event_handler import SubscriptionEventCallbacks

        from drillstring_sim import topics as tp

        spec = tp.topic(table_name)

        def count(_data: bytes) -> None:
            with self.lock:
                self.subscribed[resolved] += 1

        # the incompatible ones are on purpose: no warning of rclpy's default handler
        quiet = SubscriptionEventCallbacks(incompatible_qos=lambda _info: None)
        with self._watch_lock:
            return self.watch.create_subscription(
                spec.msg_class,
                resolved,
                count,
                _qos(reliability, durability),
                raw=True,
                event_callbacks=quiet,
            )

    def unsubscribe(self, sub: Any) -> None:
        with self._watch_lock:
            self.watch.destroy_subscription(sub)

    # calling -----------------------------------------------------------------------------------

    def call(self, srv_type: Any, service: str, request: Any, timeout_s: float) -> tuple:
        """Call ``service`` (resolved name); (response or None, latency s or None). The
        latency runs from the request sent to the response received."""
        with self.lock:
            client = self._clients.get(service)
            if client is None:
                client = self._clients[service] = self.caller.create_client(srv_type, service)
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():
            if time.monotonic() > deadline or self._stop.is_set():
                return None, None
            time.sleep(0.02)
        done = threading.Event()
        t0 = time.monotonic()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(max(0.0, deadline - t0)):
            client.remove_pending_request(future)
            return None, None
        return future.result(), time.monotonic() - t0

    def set_parameter(self, name: str, value: Any, timeout_s: float) -> tuple:
        """Through the node's ``set_parameters`` service; (ok, reason, latency) or
        (None, "", None) without an answer."""
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import SetParameters

        req = SetParameters.Request(
            parameters=[Parameter(name=name, value=parameter_value_msg(value))]
        )
        resp, latency = self.call(SetParameters, f"{self.node_name}/set_parameters", req, timeout_s)
        if resp is None:
            return None, "", None
        result = resp.results[0]
        return bool(result.successful), result.reason, latency

    def change_state(self, label: str, transition_id: int, timeout_s: float) -> tuple:
        """``change_state`` by label (``transition_id`` 0) or by id; (ok, latency)."""
        from lifecycle_msgs.srv import ChangeState

        req = ChangeState.Request()
        req.transition.id, req.transition.label = transition_id, label
        resp, latency = self.call(ChangeState, f"{self.node_name}/change_state", req, timeout_s)
        return (None, None) if resp is None else (bool(resp.success), latency)

    def lifecycle_state(self, timeout_s: float = 10.0) -> str | None:
        """The node's lifecycle state label (``get_state``; not a counted request)."""
        from lifecycle_msgs.srv import GetState

        resp, _ = self.call(GetState, f"{self.node_name}/get_state", GetState.Request(), timeout_s)
        return None if resp is None else str(resp.current_state.label)

    def graph_duplicates(self) -> list[str]:
        """Node names the DDS graph holds more than once: a process gone without leaving (a
        SIGKILLed controller) stays matched until its participant's lease runs out."""
        names = Counter(
            (ns.rstrip("/") + "/" + name) for name, ns in self.watch.get_node_names_and_namespaces()
        )
        return sorted(name for name, n in names.items() if n > 1)

    def commanded_since(self, since: float, topics: list[str]) -> list[str]:
        """Those of ``topics`` (resolved names) that the node reported received in a
        /diagnostics window reported after ``since`` (monotonic)."""
        with self.lock:
            reports = [v for t, v in self.input_reports if t >= since]
        got = []
        for topic in topics:
            key = f"{topic}/received_in_window"
            if any(_int(v.get(key)) > 0 for v in reports):
                got.append(topic)
        return got

    def close(self) -> None:
        self._stop.set()
        for th in self._threads:
            th.join(2.0)
        for ex in self._executors:
            ex.shutdown(timeout_sec=1.0)
        self.watch.destroy_node()
        self.caller.destroy_node()


def _int(text: str | None) -> int:
    try:
        return int(text or 0)
    except ValueError:
        return 0


# -- the stock ros2 command line ------------------------------------------------------------------


def _cli_value(value: Any) -> str:
    """A parameter value as ``ros2 param set`` reads it (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(str(v) for v in value) + "]"
    return str(value)


def _cli(ros2: str, args: list[str], env: dict, timeout_s: float) -> tuple[int, str]:
    try:
        r = subprocess.run(
            [ros2, *args], env=env, capture_output=True, text=True, timeout=timeout_s
        )
        return r.returncode, r.stdout + r.stderr
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout or b""
        return -9, out.decode(errors="replace") if isinstance(out, bytes) else str(out)


def cli_param_set(ros2: str, node: str, name: str, value: Any, env: dict) -> tuple:
    """``ros2 param set NODE NAME VALUE``: (ok, reason, node_saw, output) - ok None when the
    CLI got no answer (after ``CLI_ATTEMPTS`` tries while the node was not found)."""
    out = ""
    for _ in range(CLI_ATTEMPTS):
        _, out = _cli(
            ros2,
            ["param", "set", "--no-daemon", "--timeout", "5", node, name, _cli_value(value)],
            env,
            40.0,
        )
        if re.search(r"^Set parameter successful", out, re.M):
            return True, "", True, out
        m = re.search(r"^Setting parameter failed:?\s*(.*)$", out, re.M)
        if m:
            return False, m.group(1), True, out
    return None, "", True, out


def cli_lifecycle_set(ros2: str, node: str, transition: str, env: dict) -> tuple:
    """``ros2 lifecycle set NODE TRANSITION``: (ok, node_saw, output). The CLI refuses a
    transition the state does not have itself (node_saw False); ok None without an answer."""
    out = ""
    for _ in range(CLI_ATTEMPTS):
        _, out = _cli(
            ros2,
            ["lifecycle", "set", "--no-daemon", "--spin-time", "3", node, transition],
            env,
            40.0,
        )
        if "Transitioning successful" in out:
            return True, True, out
        if "Transitioning failed" in out:
            return False, True, out
        if "Unknown transition requested" in out:
            return False, False, out
    return None, True, out
