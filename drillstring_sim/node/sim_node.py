"""``sim_node``: the drill-string simulator as a ROS 2 node (a thin adapter over the model).

The node owns no physics. A dedicated stepping thread calls ``Simulator.advance`` once per output
period on an absolute wall-clock schedule (:mod:`.pacing`), converts each StepOutputs to messages
with :mod:`drillstring_sim.topics`, serialises every message once and publishes and records the
same bytes. The main thread spins the executor for the input subscriptions; the latest valid
value of each input is kept in a locked store that the stepping thread reads at the start of
each period. Diagnostics (pacing, inputs, solver) go to /diagnostics at about 1 Hz.

Start: ``sim_node [--ros-args --params-file F -p name:=value ...]``. Parameters: see
:mod:`.params` and docs/ros_interface.md.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from drillstring_sim.node import diagnostics as diag
from drillstring_sim.node.pacing import LatencyTracker, Pacer
from drillstring_sim.node.params import PARAM_SPECS, NodeParams, ParamError, declare_params

NODE_NAME = "sim_node"
DIAGNOSTICS_PERIOD_S = 1.0
# Recorded only (not published): what the stepping loop handed to Simulator.advance in each
# period, NaN where the field was None (the config's embedded motion drove the model).
# Layout: [t_start_s, heave_m, drift_x_m, drift_y_m, rotary_speed_rad_s, compensator_force_n].
STEP_INPUTS_TOPIC = "/sim/step_inputs"
STEP_INPUT_FIELDS = (
    "heave_m",
    "drift_x_m",
    "drift_y_m",
    "rotary_speed_rad_s",
    "compensator_force_n",
)
# Latched (transient local), published once and recorded: the resolved config and the node
# parameters as YAML, so that resim can rebuild the model of a bag.
CONFIG_TOPIC = "/sim/config"
CONFIG_QOS_YAML = """\
- history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
  deadline: {sec: 9223372036, nsec: 854775807}
  lifespan: {sec: 9223372036, nsec: 854775807}
  liveliness: automatic
  liveliness_lease_duration: {sec: 9223372036, nsec: 854775807}
  avoid_ros_namespace_conventions: false
"""
WARN_THROTTLE_S = 1.0


class StartupError(RuntimeError):
    """The node cannot start: bad parameters, config or bag folder (exit code 2)."""


class SolverFailure(RuntimeError):
    """The model diverged (SolverError or non-finite outputs); the message says what and when."""


# -- the latest-input store --------------------------------------------------------------------


@dataclasses.dataclass
class _Slot:
    fields: dict[str, float] | None = None  # StepInputs field -> value; None: not yet received
    arrival: float = 0.0  # monotonic time of the last accepted message
    applied_arrival: float = -1.0  # arrival of the value the model last took
    received: int = 0
    rejected: int = 0
    rejected_reported: int = 0
    last_rejection: str = ""
    # input bursts: values replaced by a newer one before the model took them (the store keeps
    # only the latest value of a topic per period), and the window's counts
    superseded: int = 0
    superseded_reported: int = 0
    received_reported: int = 0


class InputStore:
    """Latest valid value of each input topic; shared by callbacks and the stepping thread.

    Every method takes the lock; the stepping thread holds it only to copy the values.
    """

    def __init__(self, topics: list[str], stale_timeout_s: float) -> None:
        self._lock = threading.Lock()
        self._slots = {t: _Slot() for t in topics}
        self.stale_timeout_s = stale_timeout_s

    def accept(self, topic: str, fields: dict[str, float], arrival: float) -> None:
        """Store a validated value."""
        with self._lock:
            slot = self._slots[topic]
            if slot.fields is not None and slot.arrival != slot.applied_arrival:
                slot.superseded += 1
            slot.fields = dict(fields)
            slot.arrival = arrival
            slot.received += 1

    def reject(self, topic: str, reason: str) -> int:
        """Count a rejected message; returns the topic's rejected count."""
        with self._lock:
            slot = self._slots[topic]
            slot.rejected += 1
            slot.last_rejection = reason
            return slot.rejected

    def take(self) -> tuple[dict[str, float], float | None]:
        """The StepInputs fields of every topic that has published, and the arrival time of
        the newest value not applied before (None when no new value is taken)."""
        fields: dict[str, float] = {}
        newest: float | None = None
        with self._lock:
            for slot in self._slots.values():
                if slot.fields is None:
                    continue
                fields.update(slot.fields)
                if slot.arrival != slot.applied_arrival:
                    slot.applied_arrival = slot.arrival
                    newest = slot.arrival if newest is None else max(newest, slot.arrival)
        return fields, newest

    def summary(self, now: float) -> diag.InputsSummary:
        """Per-topic state for /diagnostics; starts a new rejection window."""
        reports = []
        with self._lock:
            for topic, slot in self._slots.items():
                age = None if slot.fields is None else now - slot.arrival
                reports.append(
                    diag.InputReport(
                        topic=topic,
                        received=slot.received,
                        rejected=slot.rejected,
                        rejected_in_window=slot.rejected - slot.rejected_reported,
                        age_s=age,
                        stale=age is not None and age > self.stale_timeout_s,
                        last_rejection=slot.last_rejection,
                        received_in_window=slot.received - slot.received_reported,
                        superseded=slot.superseded,
                        superseded_in_window=slot.superseded - slot.superseded_reported,
                    )
                )
                slot.rejected_reported = slot.rejected
                slot.received_reported = slot.received
                slot.superseded_reported = slot.superseded
        return diag.InputsSummary(reports)


# -- helpers -----------------------------------------------------------------------------------


def non_finite_fields(out: Any) -> list[str]:
    """Names of StepOutputs fields holding NaN or Inf (scalars and arrays)."""
    bad = []
    for f in dataclasses.fields(out):
        value = getattr(out, f.name)
        if isinstance(value, (bool, int, np.bool_, np.integer)) or value is None:
            continue
        if isinstance(value, float):
            if not math.isfinite(value):
                bad.append(f.name)
        elif isinstance(value, np.ndarray) and value.dtype.kind == "f":
            if not np.all(np.isfinite(value)):
                bad.append(f.name)
    return bad


def step_inputs_row(t_start_s: float, fields: dict[str, float]) -> list[float]:
    """The /sim/step_inputs data of one period (NaN where the embedded motion drove)."""
    return [t_start_s] + [float(fields.get(k, math.nan)) for k in STEP_INPUT_FIELDS]


def fields_from_row(row: list[float] | np.ndarray) -> dict[str, float]:
    """Inverse of :func:`step_inputs_row` (without the time): NaN entries are left out."""
    values = zip(STEP_INPUT_FIELDS, row[1:], strict=True)
    return {k: float(v) for k, v in values if not math.isnan(v)}


def session_config_yaml(cfg: Any, params: NodeParams, namespace: str = "/") -> str:
    """The YAML recorded on /sim/config: resolved config, node parameters and namespace."""
    from drillstring_sim import config as config_mod
    from drillstring_sim.node.recorder import shareable_node_params

    return yaml.safe_dump(
        {
            "config": config_mod.to_dict(cfg),
            "node": shareable_node_params(params.as_dict()),
            "namespace": namespace,
        },
        sort_keys=False,
        default_flow_style=None,
    )


def output_topics() -> list[Any]:
    """The table's output topics that the stepping loop publishes (not /diagnostics, /clock)."""
    from drillstring_sim import topics as tp

    return [t for t in tp.OUTPUT_TOPICS if t.name not in ("/diagnostics", "/clock")]


def output_messages(out: Any, include_profile: bool) -> list[tuple[str, Any]]:
    """One period's output messages by table name (topics.py's conversion)."""
    from drillstring_sim import topics as tp

    return tp.outputs_to_messages(out, include_profile=include_profile)


def new_bag_folder(bag_dir: Path) -> Path:
    """``bag_dir/<UTC timestamp>/`` (with a suffix if that exists already)."""
    stamp = time.strftime("%Y%m%d_%H%M%S", time.gmtime())
    folder = bag_dir / stamp
    n = 1
    while folder.exists():
        folder = bag_dir / f"{stamp}_{n}"
        n += 1
    return folder


# -- the node ----------------------------------------------------------------------------------


class SimNode:
    """The ROS side of the simulator: publishers, subscriptions, recording, stepping loop.

    Built by :func:`create` (which makes the rclpy Node, declares the parameters and builds the
    model) so that parameter and config errors surface before anything is published.
    """

    def __init__(self, node: Any, params: NodeParams, cfg: Any, sim: Any) -> None:
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from rclpy.serialization import serialize_message
        from std_msgs.msg import Float64MultiArray, String

        from drillstring_sim import topics as tp

        self.node = node
        self.params = params
        self.cfg = cfg
        self.sim = sim
        self.log = node.get_logger()
        self._serialize = serialize_message
        self._tp = tp
        self.stop_event = threading.Event()
        self.failure: str | None = None
        self.recorder: Any = None  # node.recorder.Recorder when recording
        self.bag_folder: Path | None = None
        self._status_log = diag.StatusChangeLog(self.log)
        self._wall0_ns = time.time_ns()
        self._mono0 = time.monotonic()
        self._Float64MultiArray = Float64MultiArray
        self.namespace = node.get_namespace()

        self.outputs = output_topics()
        self.inputs = list(tp.INPUT_TOPICS)
        self.store = InputStore([t.name for t in self.inputs], params.stale_timeout_s)
        self.latency = LatencyTracker()
        self.pacer = Pacer(
            params.wall_period_s,
            params.output_period_s,
            real_time=params.real_time,
            stop_event=self.stop_event,
        )

        # Publishers and recorded topics by table name; the bag uses the resolved names.
        self.pubs = {
            t.name: node.create_publisher(t.msg_class, t.name, t.qos.to_rclpy())
            for t in self.outputs
        }
        self.resolved = {t.name: t.resolved(self.namespace) for t in (*self.outputs, *self.inputs)}
        diag_spec = tp.topic("/diagnostics")
        self.diag_pub = node.create_publisher(
            diag_spec.msg_class, diag_spec.name, diag_spec.qos.to_rclpy()
        )
        self.clock_pub = None
        if not params.real_time:
            clock_spec = tp.topic("/clock")
            self.clock_pub = node.create_publisher(
                clock_spec.msg_class, clock_spec.name, clock_spec.qos.to_rclpy()
            )
        self.config_topic = tp.resolve_topic(CONFIG_TOPIC.lstrip("/"), self.namespace)
        self.step_inputs_topic = tp.resolve_topic(STEP_INPUTS_TOPIC.lstrip("/"), self.namespace)
        if params.record:
            self._open_bag()
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.config_pub = node.create_publisher(String, CONFIG_TOPIC.lstrip("/"), latched)
        self.config_yaml = session_config_yaml(cfg, params, self.namespace)
        self._emit(
            self.config_topic, self.config_pub, String(data=self.config_yaml), self._wall0_ns
        )
        self.subs = [
            node.create_subscription(
                t.msg_class, t.name, self._make_callback(t), t.qos.to_rclpy(), raw=True
            )
            for t in self.inputs
        ]
        self._thread = threading.Thread(target=self._loop, name="sim_stepping", daemon=True)

    # recording --------------------------------------------------------------------------------

    def _open_bag(self) -> None:
        from drillstring_sim.node.launch import install_stop_handlers
        from drillstring_sim.node.recorder import Recorder, RecorderError

        diag_spec = self._tp.topic("/diagnostics")
        topics = [
            (self.resolved[t.name], t.msg_type, t.qos.rosbag2_yaml())
            for t in (*self.outputs, *self.inputs)
        ]
        topics += [
            (diag_spec.name, diag_spec.msg_type, diag_spec.qos.rosbag2_yaml()),
            (self.config_topic, "std_msgs/msg/String", CONFIG_QOS_YAML),
            (self.step_inputs_topic, "std_msgs/msg/Float64MultiArray", None),
        ]
        try:
            self.recorder = Recorder.open(
                new_bag_folder(Path(self.params.bag_dir)),
                topics,
                min_free_bytes=round(self.params.record_min_free_mb * 2**20),
                on_error=self.params.on_record_error,
                log_info=self.log.info,
                log_error=self.log.error,
                on_stop=self.stop_event.set,
                cancelled=install_stop_handlers(),
            )
        except RecorderError as exc:
            raise StartupError(str(exc)) from exc
        self.bag_folder = self.recorder.folder
        self.log.info(f"recording to bag {self.bag_folder}")

    def _record(self, topic: str, t_ns: int, data: bytes) -> None:
        if self.recorder is not None:
            self.recorder.write(topic, t_ns, data)

    def close_bag(self) -> None:
        """Finalise the bag (footer, metadata.yaml); safe to call twice."""
        if self.recorder is not None:
            self.recorder.close()

    def _stamp_ns(self, sim_t_s: float | None = None) -> int:
        """Log time of a message: the wall clock, or in fast mode start + sim time."""
        if self.params.real_time or sim_t_s is None:
            return time.time_ns()
        return self._wall0_ns + round(sim_t_s * 1e9)

    def _emit(self, topic: str, pub: Any, msg: Any, t_ns: int | None = None) -> None:
        """Serialise once; publish and record the same bytes."""
        data = self._serialize(msg)
        pub.publish(data)
        self._record(topic, self._stamp_ns() if t_ns is None else t_ns, data)

    # inputs -----------------------------------------------------------------------------------

    def _make_callback(self, topic: Any) -> Any:
        from rclpy.serialization import deserialize_message

        resolved = self.resolved[topic.name]
        parse_input = self._tp.parse_input

        def _callback(data: bytes) -> None:
            arrival = time.monotonic()
            sim_t = None if self.params.real_time else self.sim.t_s
            self._record(resolved, self._stamp_ns(sim_t), data)
            try:
                msg = deserialize_message(data, topic.msg_class)
                fields = parse_input(topic.name, msg)
            except ValueError as exc:  # topics.InputRejected
                n = self.store.reject(topic.name, str(exc))
                self.log.warning(
                    f"rejected input on {topic.name} (#{n}): {exc}",
                    throttle_duration_sec=WARN_THROTTLE_S,
                )
                return
            self.store.accept(topic.name, fields, arrival)

        return _callback

    # stepping ---------------------------------------------------------------------------------

    def start(self) -> None:
        """Start the stepping thread."""
        self._thread.start()

    def join(self, timeout: float | None = None) -> None:
        """Wait for the stepping thread."""
        self._thread.join(timeout)

    @property
    def running(self) -> bool:
        """Whether the stepping thread is alive."""
        return self._thread.is_alive()

    def _loop(self) -> None:
        from drillstring_sim.model import SolverError, StepInputs

        p = self.params
        steps_total = math.inf if p.duration_s <= 0 else round(p.duration_s / p.output_period_s)
        k = 0
        last_diag = time.monotonic()
        self.pacer.start()
        # Outputs are published at the wall-clock deadline of their simulated time: the period
        # computed after deadline k is held and published at deadline k + 1, so the publish
        # period jitters only with the wake-up, not with the varying cost of a step, and no
        # output is seen before the wall clock reaches its time stamp.
        pending: tuple[Any, float | None, int] | None = None
        try:
            while not self.stop_event.is_set() and k < steps_total:
                began = self.pacer.wait_next()
                if self.stop_event.is_set():
                    break
                if pending is not None:
                    self._publish_pending(pending)
                    pending = None
                fields, newest = self.store.take()
                t_start = self.sim.t_s
                row = self._Float64MultiArray(data=step_inputs_row(t_start, fields))
                self._record(self.step_inputs_topic, self._stamp_ns(t_start), self._serialize(row))
                try:
                    out = self.sim.advance(StepInputs(**fields))
                except SolverError as exc:
                    raise SolverFailure(
                        f"solver failed at t = {self.sim.t_s:.3f} s: {exc}"
                    ) from exc
                bad = non_finite_fields(out)
                if bad:
                    raise SolverFailure(
                        f"non-finite outputs at t = {out.t_s:.3f} s: {', '.join(bad)}"
                    )
                pending = (out, newest, k)
                self.pacer.step_done(began)
                k += 1
                if time.monotonic() - last_diag >= DIAGNOSTICS_PERIOD_S:
                    last_diag = time.monotonic()
                    self._publish_diagnostics(out)
            if pending is not None:  # the last computed period (duration reached or stopped)
                self._publish_pending(pending)
        except SolverFailure as exc:
            self.failure = str(exc)
            self.log.error(self.failure)
            self._publish_diagnostics(None, error=self.failure)
        except Exception as exc:  # any crash of the loop must end the node
            self.failure = f"stepping loop crashed: {type(exc).__name__}: {exc}"
            self.log.error(self.failure)
            self._publish_diagnostics(None, error=self.failure)
        finally:
            self.stop_event.set()

    def _publish_pending(self, pending: tuple[Any, float | None, int]) -> None:
        out, newest, k = pending
        self._publish_outputs(out, k)
        if newest is not None:
            self.latency.add(time.monotonic() - newest)

    def _publish_outputs(self, out: Any, k: int) -> None:
        t_ns = self._stamp_ns(out.t_s)
        with_profile = k % self.params.profile_every == 0
        for name, msg in output_messages(out, with_profile):
            self._emit(self.resolved[name], self.pubs[name], msg, t_ns)
        if self.clock_pub is not None:
            self.clock_pub.publish(self._tp.clock_message(out.t_s))
        self._last_out = out

    def _publish_diagnostics(self, out: Any, error: str | None = None) -> None:
        now = time.monotonic()
        stats = self.pacer.take_stats()
        last = out if out is not None else getattr(self, "_last_out", None)
        statuses = [
            diag.pacing_status(
                stats, self.params.wall_period_s, self.params.real_time, self.latency.take()
            ),
            diag.inputs_status(self.store.summary(now)),
        ]
        if error is None and last is not None:
            # the model's own status (solver and contact figures), from topics.py
            statuses += list(
                self._tp.diagnostics_message(last, real_time_factor=stats.real_time_factor).status
            )
        else:
            statuses.append(
                diag.solver_status(
                    self.sim.t_s,
                    int(getattr(last, "newton_iterations_max", 0) or 0),
                    float(getattr(last, "newton_iterations_mean", 0.0) or 0.0),
                    error,
                )
            )
        arr = diag.diagnostic_array(statuses, self.node.get_clock().now().to_msg())
        self._emit(
            self._tp.topic("/diagnostics").name, self.diag_pub, arr, self._stamp_ns(self.sim.t_s)
        )
        self._status_log.update(statuses)


# -- start-up and main ---------------------------------------------------------------------------


def create(node: Any) -> SimNode:
    """Declare the parameters on ``node``, load the config, build the model and the adapter."""
    from drillstring_sim import config as config_mod
    from drillstring_sim.model import Simulator, SolverError, StaticSolveError

    params = declare_params(node)
    unknown = sorted(n for n in _parameter_overrides(node) if not node.has_parameter(n))
    if unknown:
        known = ", ".join(s.name for s in PARAM_SPECS)
        raise ParamError(f"unknown parameter(s) {', '.join(unknown)}; known: {known}")
    path = params.config_file or None
    if path is not None and not Path(path).is_file():
        raise ParamError(f"parameter 'config_file': no such file {path!r}")
    try:
        cfg = config_mod.load_config(path, params.model_overrides())
    except config_mod.ConfigError as exc:
        raise StartupError(f"config error: {exc}") from exc
    t0 = time.monotonic()
    try:
        sim = Simulator(cfg)
    except (SolverError, StaticSolveError) as exc:
        raise SolverFailure(f"the model could not be built: {exc}") from exc
    try:
        # One period forward and back: compiled kernels are built (numba) before the pacing
        # starts, and restore_state puts the model back bit-exactly at t = 0.
        state = sim.save_state()
        sim.advance(None)
        sim.restore_state(state)
    except SolverError as exc:
        raise SolverFailure(f"the model failed in its first period: {exc}") from exc
    node.get_logger().info(
        f"model ready in {time.monotonic() - t0:.2f} s: {sim.info.n_elements} elements, "
        f"{sim.info.dofs} DOF, dt {sim.info.dt_s * 1e3:g} ms, output every "
        f"{params.output_period_s * 1e3:g} ms, "
        + (
            "real time" + (f" x{params.time_scale:g}" if params.time_scale != 1.0 else "")
            if params.real_time
            else "as fast as possible (/clock published)"
        )
    )
    return SimNode(node, params, cfg, sim)


def _parameter_overrides(node: Any) -> list[str]:
    """Names given with -p or a params file (rclpy keeps them, undeclared, on the node)."""
    return list(getattr(node, "_parameter_overrides", {}))


def _missing_params_files(argv: list[str]) -> str | None:
    """The first ``--params-file`` argument (after ``--ros-args``) that cannot be read."""
    in_ros_args = False
    for i, arg in enumerate(argv):
        if arg == "--ros-args":
            in_ros_args = True
        elif arg == "--":
            in_ros_args = False
        elif in_ros_args and arg == "--params-file" and i + 1 < len(argv):
            path = Path(argv[i + 1])
            if not path.is_file():
                return str(path)
            try:
                path.open("rb").close()
            except OSError:
                return str(path)
    return None


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(args: list[str] | None = None) -> int:
    """Console script ``sim_node``: init, spin until SIGINT/SIGTERM/duration/failure, shutdown.

    Exit codes: 0 normal end (signal or duration_s, also a signal during start-up), 1 solver
    failure, 2 bad parameters/config or too little free space, 3 recording stopped on an error
    (see :mod:`.recorder`).
    """
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from drillstring_sim.node.launch import install_stop_handlers
    from drillstring_sim.node.recorder import EXIT_RECORD_ERROR, RecorderCancelled

    # Before anything is built or opened: a signal from now on only asks the node to stop.
    requested = install_stop_handlers()
    argv = sys.argv if args is None else args
    missing = _missing_params_files(argv)
    if missing:
        print(
            f"{NODE_NAME}: error: params file {missing!r} does not exist or is not readable",
            file=sys.stderr,
        )
        return 2
    try:
        # rclpy's own SIGINT handler would shut the context down under the stepping thread and
        # lose the bag; ours only asks the loop to stop.
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        print(
            f"{NODE_NAME}: error: cannot start ROS (bad --ros-args or params file?): "
            f"{_one_line(exc)}",
            file=sys.stderr,
        )
        return 2
    node = None
    sim_node: SimNode | None = None
    try:
        node = Node(NODE_NAME)
        try:
            sim_node = create(node)
        except StartupError as exc:
            if isinstance(exc.__cause__, RecorderCancelled):
                return 0  # stopped during start-up: nothing was recorded
            print(f"{NODE_NAME}: error: {exc}", file=sys.stderr)
            return 2
        except ParamError as exc:
            print(f"{NODE_NAME}: error: {exc}", file=sys.stderr)
            return 2
        except SolverFailure as exc:
            print(f"{NODE_NAME}: error: {exc}", file=sys.stderr)
            return 1
        stop = sim_node.stop_event
        if requested.is_set():  # stopped during start-up, before the first period
            if sim_node.recorder is not None:
                sim_node.recorder.discard()
            return 0
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        sim_node.start()
        while not stop.is_set() and not requested.is_set():
            executor.spin_once(timeout_sec=0.05)
        stop.set()
        sim_node.join(timeout=10.0)
        sim_node.close_bag()
        if sim_node.failure:
            print(f"{NODE_NAME}: error: {sim_node.failure}", file=sys.stderr)
            return 1
        if sim_node.recorder is not None and sim_node.recorder.failure:
            return EXIT_RECORD_ERROR
        return 0
    finally:
        if sim_node is not None:
            sim_node.close_bag()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
