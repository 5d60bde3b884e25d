"""``sim_node``: the drill-string simulator as a ROS 2 node (a thin adapter over the model).

The node owns no physics. A dedicated stepping thread calls ``Simulator.advance`` once per
output period when the clock (:mod:`.clock`: real_time, lockstep or fast) grants it, converts
each StepOutputs to messages with :mod:`drillstring_sim.topics`, serialises every message once
and publishes and records the same bytes, stamped on one time base. The main thread spins the
executor for the input subscriptions, the services (``~/step``, ``~/pause``, ``~/reset``,
``~/snapshot``, ``~/restore``) and the parameter services; the latest valid value of each input
is kept in a locked store that the stepping thread reads at the start of each period.
Diagnostics (pacing, inputs, clock, QoS, solver) go to /diagnostics at about 1 Hz, a one-line
status to the log every ``status_period_s``.

Start: ``sim_node [--ros-args --params-file F -p name:=value ...]``. Parameters: see
:mod:`.params` and docs/ros_interface.md.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from drillstring_sim.node import diagnostics as diag
from drillstring_sim.node.clock import ClockMode, SteppingClock
from drillstring_sim.node.pacing import LatencyTracker, set_thread_priority
from drillstring_sim.node.params import (
    PARAM_SPECS,
    SPECS_BY_NAME,
    NodeParams,
    ParamError,
    declare_params,
)
from drillstring_sim.node.qos_check import PublisherQosWatch
from drillstring_sim.node.state import (
    PROFILE_TOPIC,
    STATE_MSG_TYPE,
    STATE_TOPIC,
    ArrayEncoder,
    CardSchedule,
    ClockEncoder,
    PathEncoder,
    StateEncoder,
)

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
# Published and recorded: markers of reset / snapshot / restore (YAML: event, period index,
# model time, new time base), so that resim replays them at the same period.
EVENTS_TOPIC = "/sim/events"
WARN_THROTTLE_S = 1.0
EXECUTOR_WAIT_S = 0.5  # longest wait of one executor round (executor.SpinThread)
MAIN_WAIT_S = 0.05  # the main thread looks at the stop request this often (also woken by it)
POLL_WAIT_S = 0.01  # ... while the stepping thread takes the inputs (input_poll.py)
LOOP_WAIT_S = 0.1  # longest sleep of the stepping loop between two housekeeping passes
STEP_TIMEOUT_S = 30.0  # ~/step answers failure when its periods are not done in time
STEP_TIMEOUT_PER_PERIOD_S = 0.5
COMMAND_TIMEOUT_S = 30.0  # reset / snapshot / restore
# The interpreter's GIL switch interval in the node process (Python's default 5 ms): a thread
# woken by a deadline or a message waits at most this long for a thread that holds the GIL
# (the stepping thread in the model, an executor thread in a callback). 5 ms is half a period
# at 100 Hz and five at 1 kHz; 0.5 ms keeps the publish jitter and the input latency well
# inside one period (bench --node measures both).
GIL_SWITCH_INTERVAL_S = 0.0005
# While no period is stepped (lockstep waiting for ~/step, paused, failed) /clock is published
# again at this wall period with the unchanged sim time, as a paused Gazebo does: a node that
# starts later (a controller with use_sim_time) learns the sim time without a step.
CLOCK_IDLE_PERIOD_S = 0.5
# At the stop, the input messages still waiting in the DDS readers are taken and recorded
# within this wall time (SimNode.drain_inputs).
DRAIN_TIMEOUT_S = 2.0
# How often the graph is read for subscriptions that cannot match the node's publishers
# (qos_check.PublisherQosWatch; in the executor, never the stepping thread).
QOS_CHECK_PERIOD_S = 1.0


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
    """Names of StepOutputs fields holding NaN or Inf (scalars and arrays).

    Every period, so a fast path first: the sum of the float fields, and of each float array,
    is finite when each of them is (NaN and Inf propagate through a sum); only when a sum is
    not (or a field's type is not the one seen first) are the fields looked at one by one."""
    kinds = _FIELD_KINDS.get(type(out))
    if kinds is None:
        kinds = _FIELD_KINDS[type(out)] = _field_kinds(out)
    floats, arrays = kinds
    try:
        total = 0.0
        for name in floats:
            total += getattr(out, name)
        for name in arrays:
            total += float(getattr(out, name).sum())
        if math.isfinite(total):
            return []
    except (TypeError, AttributeError):
        pass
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


_FIELD_KINDS: dict[type, tuple[tuple[str, ...], tuple[str, ...]]] = {}


def _field_kinds(out: Any) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(float fields, float-array fields) of a StepOutputs, as :func:`non_finite_fields` checks
    them (bools and integers cannot be non-finite)."""
    floats, arrays = [], []
    for f in dataclasses.fields(out):
        value = getattr(out, f.name)
        if isinstance(value, float):
            floats.append(f.name)
        elif isinstance(value, np.ndarray) and value.dtype.kind == "f":
            arrays.append(f.name)
    return tuple(floats), tuple(arrays)


def step_inputs_row(t_start_s: float, fields: dict[str, float]) -> list[float]:
    """The /sim/step_inputs data of one period (NaN where the embedded motion drove)."""
    return [t_start_s] + [float(fields.get(k, math.nan)) for k in STEP_INPUT_FIELDS]


def fields_from_row(row: list[float] | np.ndarray) -> dict[str, float]:
    """Inverse of :func:`step_inputs_row` (without the time): NaN entries are left out."""
    values = zip(STEP_INPUT_FIELDS, row[1:], strict=True)
    return {k: float(v) for k, v in values if not math.isnan(v)}


def session_config_yaml(
    cfg: Any, params: NodeParams, namespace: str = "/", extra: dict[str, Any] | None = None
) -> str:
    """The YAML recorded on /sim/config: resolved config, node parameters, namespace and
    ``extra`` (the node's name, resolved topic names and time base)."""
    from drillstring_sim import config as config_mod
    from drillstring_sim.node.recorder import shareable_node_params

    return yaml.safe_dump(
        {
            "config": config_mod.to_dict(cfg),
            "node": shareable_node_params(params.as_dict()),
            "namespace": namespace,
            **(extra or {}),
        },
        sort_keys=False,
        default_flow_style=None,
    )


def output_topics() -> list[Any]:
    """The table's output topics that the stepping loop publishes (not /diagnostics, /clock)."""
    from drillstring_sim import topics as tp

    return [t for t in tp.OUTPUT_TOPICS if t.name not in ("/diagnostics", "/clock")]


def output_messages(
    out: Any,
    include_profile: bool,
    stamp_ns: int | None = None,
    only: frozenset[str] | None = None,
) -> list[tuple[str, Any]]:
    """One period's output messages by table name (topics.py's conversion), stamped
    ``stamp_ns`` (default: the model time); ``only``: just these topics (None: all)."""
    from drillstring_sim import topics as tp

    return tp.outputs_to_messages(
        out, include_profile=include_profile, stamp_ns=stamp_ns, only=only
    )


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


@dataclasses.dataclass
class _Command:
    """A request (reset, snapshot, restore) run by the stepping thread between two periods."""

    name: str
    done: threading.Event = dataclasses.field(default_factory=threading.Event)
    ok: bool = False
    message: str = ""


class _StatusWindow:
    """What the one-line status log summarises over its window."""

    def __init__(self, now: float) -> None:
        self.wall0 = now
        self.periods = 0
        self.stick = 0

    def add(self, out: Any) -> None:
        self.periods += 1
        self.stick += bool(out.stick)


def ns_text(t_ns: int) -> str:
    """Integer nanoseconds as seconds with all nine decimals (no float rounding)."""
    return f"{t_ns // 1_000_000_000}.{t_ns % 1_000_000_000:09d}"


class SimNode:
    """The ROS side of the simulator: publishers, subscriptions, services, recording, loop.

    Built by :func:`create` (which makes the rclpy Node, declares the parameters and builds the
    model) so that parameter and config errors surface before anything is published.

    The stepping thread asks the :class:`~drillstring_sim.node.clock.SteppingClock` for each
    period; everything else (parameters, services, input callbacks) only talks to the clock,
    the input store or the command queue, never to the model directly.

    Time base: every stamp, /clock, the bag's log times and ``sim/applied_inputs`` use
    ``time_base_ns + model time``. ``time_base_ns`` is the wall time at start in clock_mode
    real_time and 0 otherwise; a reset or restore moves the model time back and the base
    forward by as much, so that the time base never runs backwards.
    """

    def __init__(self, node: Any, params: NodeParams, cfg: Any, sim: Any) -> None:
        from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
        from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from rclpy.serialization import serialize_message
        from std_msgs.msg import String
        from std_srvs.srv import SetBool, Trigger

        from drillstring_sim import topics as tp
        from drillstring_sim.node import visual
        from drillstring_sim.node.input_poll import InputGroup, InputPoller

        self.node = node
        self.params = params
        # the design-card topics' schedule (read-only parameters: fixed for the run)
        self._card = CardSchedule(params.topics_every, params.profile_every, params.topics_spread)
        self.cfg = cfg
        self.sim = sim
        self.log = node.get_logger()
        self._serialize = serialize_message
        self._tp = tp
        self._String = String
        self.stop_event = threading.Event()
        self.failure: str | None = None
        self.recorder: Any = None  # node.recorder.Recorder when recording
        self.bag_folder: Path | None = None
        self._status_log = diag.StatusChangeLog(self.log)
        self.namespace = node.get_namespace()
        self.node_name = node.get_fully_qualified_name()
        self._initial_state = sim.save_state()
        self._snapshot: Any = None
        self._commands: list[_Command] = []
        self._commands_lock = threading.Lock()
        self._periods = 0  # periods stepped (and rows of /sim/step_inputs recorded)
        self._last_out: Any = None
        self._status = _StatusWindow(time.monotonic())
        # the one time base (see the class docstring); set again in start() for real time
        self.time_base_ns = 0
        self._now_ns = 0  # stamp of the latest published period (the node's current time)

        self.outputs = output_topics()
        self.inputs = list(tp.INPUT_TOPICS)
        self.store = InputStore([t.name for t in self.inputs], params.stale_timeout_s)
        self.latency = LatencyTracker()
        self.clock = SteppingClock(
            params.clock_mode,
            params.output_period_s,
            time_scale=params.time_scale,
            lockstep_periods=params.lockstep_periods,
            wait_for=params.lockstep_wait_for,
            timeout_s=params.lockstep_timeout_s,
        )
        self.pacer = self.clock.pacer
        self._qos_lock = threading.Lock()
        self.qos_incompatible: dict[str, int] = {}
        self._qos_reported = 0

        # Every name as the node resolves it (namespace and -r remapping applied): the bag,
        # sim/config and resim use these.
        self.resolved: dict[str, str] = {
            t.name: node.resolve_topic_name(t.name) for t in (*self.outputs, *self.inputs)
        }
        # Publishers without rclpy's per-publisher QoS event handlers (each one a waitable in
        # every wait set of the executor): PublisherQosWatch reads incompatible subscriptions
        # from the graph instead (qos_check.py, issue 11).
        self._no_events = PublisherEventCallbacks(use_default_callbacks=False)
        self.pubs: dict[str, Any] = {
            t.name: node.create_publisher(
                t.msg_class, t.name, t.qos.to_rclpy(), event_callbacks=self._no_events
            )
            for t in self.outputs
        }
        self._bag_topics: list[tuple[str, str, str | None]] = [
            (self.resolved[t.name], t.msg_type, t.qos.rosbag2_yaml())
            for t in (*self.outputs, *self.inputs)
        ]
        # extra per-period outputs (e.g. visualisation): producers (out, t_ns, k) -> [(name,
        # msg)] published and recorded by _publish_outputs through _emit; see register_output
        self._extra_producers: list[Any] = []
        diag_spec = tp.topic("/diagnostics")
        self.diag_topic = node.resolve_topic_name(diag_spec.name)
        self.diag_pub = node.create_publisher(
            diag_spec.msg_class,
            diag_spec.name,
            diag_spec.qos.to_rclpy(),
            event_callbacks=self._no_events,
        )
        self._bag_topics.append((self.diag_topic, diag_spec.msg_type, diag_spec.qos.rosbag2_yaml()))
        clock_spec = tp.topic("/clock")
        self.clock_pub = node.create_publisher(
            clock_spec.msg_class,
            clock_spec.name,
            clock_spec.qos.to_rclpy(),
            event_callbacks=self._no_events,
        )
        self.config_topic = node.resolve_topic_name(CONFIG_TOPIC.lstrip("/"))
        self.step_inputs_topic = node.resolve_topic_name(STEP_INPUTS_TOPIC.lstrip("/"))
        self.events_topic = node.resolve_topic_name(EVENTS_TOPIC.lstrip("/"))
        self._step_inputs_encoder = ArrayEncoder(1 + len(STEP_INPUT_FIELDS))
        self._clock_encoder = ClockEncoder()
        self._clock_published_mono = -math.inf
        self._profile_encoder = PathEncoder(len(sim.info.seawater_node_z_m))
        self._bag_topics += [
            (self.config_topic, "std_msgs/msg/String", CONFIG_QOS_YAML),
            (self.step_inputs_topic, "std_msgs/msg/Float64MultiArray", None),
            (self.events_topic, "std_msgs/msg/String", None),
        ]
        if params.record:
            self._open_bag()
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.config_pub = node.create_publisher(
            String, CONFIG_TOPIC.lstrip("/"), latched, event_callbacks=self._no_events
        )
        self.events_pub = node.create_publisher(
            String, EVENTS_TOPIC.lstrip("/"), 10, event_callbacks=self._no_events
        )
        self._qos_watch = PublisherQosWatch(
            node,
            {
                **{self.resolved[t.name]: t.qos.to_rclpy() for t in self.outputs},
                self.diag_topic: diag_spec.qos.to_rclpy(),
                node.resolve_topic_name(clock_spec.name): clock_spec.qos.to_rclpy(),
                self.config_topic: latched,
                self.events_topic: QoSProfile(depth=10),
            },
        )
        self._qos_timer = node.create_timer(QOS_CHECK_PERIOD_S, self._check_qos)
        self.config_yaml = ""
        # Inputs: taken by the stepping thread as each period starts, by the executor only in
        # synchronous lockstep (input_poll.py: an executor round per message costs 0.4-0.7 ms
        # of GIL, too much for a controller at 1 kHz)
        executor_takes = self.clock.waits_for_inputs
        self._input_group = InputGroup(executor_takes)
        self.subs = [
            node.create_subscription(
                t.msg_class,
                t.name,
                self._make_callback(t),
                t.qos.to_rclpy(),
                raw=True,
                callback_group=self._input_group,
                event_callbacks=SubscriptionEventCallbacks(
                    incompatible_qos=self._qos_callback(self.resolved[t.name])
                ),
            )
            for t in self.inputs
        ]
        self._input_poller = InputPoller(
            self.subs,
            self._input_group,
            executor_takes,
            lambda sub, data, arrival: sub.callback(data, arrival),
            on_error=lambda text: self.log.warning(f"inputs no longer taken: {text}"),
        )
        # Services in their own callback group: a blocking ~/step (waiting for its periods)
        # never holds up the input callbacks that a synchronous lockstep waits for.
        services = MutuallyExclusiveCallbackGroup()
        self.services = [
            node.create_service(Trigger, "~/step", self._on_step, callback_group=services),
            node.create_service(SetBool, "~/pause", self._on_pause, callback_group=services),
            node.create_service(Trigger, "~/reset", self._on_reset, callback_group=services),
            node.create_service(Trigger, "~/snapshot", self._on_snapshot, callback_group=services),
            node.create_service(Trigger, "~/restore", self._on_restore, callback_group=services),
        ]
        node.add_on_set_parameters_callback(self._on_set_parameters)
        self._thread = threading.Thread(target=self._loop, name="sim_stepping", daemon=True)
        # 3-D view (node/visual.py): string/markers and /tf at markers_rate_hz, /tf_static once
        self.view = visual.View3D(cfg, sim.info.hook_load_static_n)
        self._view_encoder_reported = False
        for name, msg_type, qos in self.view.topics():
            self.register_output(name, msg_type, qos)
        self.add_producer(self._view_messages)
        # sim/state (compact_state): every scalar output in one message, every period
        self._state_encoder: StateEncoder | None = None
        if params.compact_state:
            self._state_encoder = StateEncoder()
            self.state_topic = self.register_output(STATE_TOPIC, STATE_MSG_TYPE, tp.QOS_STREAM)
        if not self.view.has_tf:
            self.log.info(
                "tf2_msgs is not installed (no PyPI wheel): /tf and /tf_static are not "
                f"published; {self.resolved[visual.MARKERS_TOPIC]} is drawn in frame "
                f"{visual.SEA_FRAME!r} without TF"
            )

    # names and time ---------------------------------------------------------------------------

    def stamp_ns(self, model_t_s: float) -> int:
        """The time-base stamp (ns) of a model time."""
        return self.time_base_ns + round(model_t_s * 1e9)

    def session_yaml(self) -> str:
        """What /sim/config records: config, parameters, names, time base."""
        return session_config_yaml(
            self.cfg,
            self.params,
            self.namespace,
            extra={
                "node_name": self.node_name,
                "time_base_ns": self.time_base_ns,
                "topics": {
                    **self.resolved,
                    "/diagnostics": self.diag_topic,
                    CONFIG_TOPIC: self.config_topic,
                    STEP_INPUTS_TOPIC: self.step_inputs_topic,
                    EVENTS_TOPIC: self.events_topic,
                },
            },
        )

    def register_output(self, name: str, msg_type: str, qos: Any) -> str:
        """Add an extra output topic (``qos``: a topics.QosSpec) before :meth:`start`; returns
        its resolved name. Produce its messages with :meth:`add_producer`."""
        if self._thread.is_alive():
            raise RuntimeError("register_output must be called before start()")
        from drillstring_sim.bag import get_message_class

        cls = get_message_class(msg_type)
        resolved = self.node.resolve_topic_name(name)
        self.resolved[name] = resolved
        self.pubs[name] = self.node.create_publisher(
            cls, name, qos.to_rclpy(), event_callbacks=self._no_events
        )
        self._qos_watch.add(resolved, qos.to_rclpy())
        if self.recorder is not None:
            self.recorder.add_topic(resolved, msg_type, qos.rosbag2_yaml())
        return resolved

    def _view_messages(self, out: Any, t_ns: int, k: int) -> list[tuple[str, Any]]:
        """The 3-D view's messages of period k (every markers_every periods)."""
        if k % self.params.markers_every:
            return []
        stamp = self._tp.stamp_from_ns(t_ns)
        msgs = self.view.messages(self.sim.string_profile(), out, stamp, serialized=True)
        if self.view.encoder_problem and not self._view_encoder_reported:
            self._view_encoder_reported = True
            self.log.warning(
                f"string/markers serialised by rclpy (slower): {self.view.encoder_problem}"
            )
        return msgs

    def add_producer(self, producer: Any) -> None:
        """``producer(out, t_ns, k) -> [(name, msg), ...]``: extra messages of period k, each
        on a name given to :meth:`register_output`; published and recorded like the others.
        ``msg`` is a message, or its serialised CDR bytes (an encoder's, as node/motion.py)."""
        self._extra_producers.append(producer)

    # recording --------------------------------------------------------------------------------

    def _open_bag(self) -> None:
        from drillstring_sim.node.launch import install_stop_handlers
        from drillstring_sim.node.recorder import Recorder, RecorderError

        try:
            self.recorder = Recorder.open(
                new_bag_folder(Path(self.params.bag_dir)),
                self._bag_topics,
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

    def _emit(self, topic: str, pub: Any, msg: Any, t_ns: int | None = None) -> None:
        """Serialise once (``msg`` may be serialised already: bytes); publish and record the
        same bytes (log time: the time base)."""
        data = msg if isinstance(msg, bytes) else self._serialize(msg)
        pub.publish(data)
        self._record(topic, self._now_ns if t_ns is None else t_ns, data)

    # inputs and QoS ---------------------------------------------------------------------------

    def _make_callback(self, topic: Any) -> Any:
        from rclpy.serialization import deserialize_message

        resolved = self.resolved[topic.name]
        parse_input = self._tp.parse_input
        limits = self.sim.input_limits.range_abs  # the configuration's physical ranges

        def _callback(data: bytes, arrival: float | None = None) -> None:
            """One input message (``arrival``: its reception, monotonic s; default now)."""
            if arrival is None:
                arrival = time.monotonic()
            self._record(resolved, self._now_ns, data)
            try:
                msg = deserialize_message(data, topic.msg_class)
                fields = parse_input(topic.name, msg, limits)
            except ValueError as exc:  # topics.InputRejected
                n = self.store.reject(topic.name, str(exc))
                self.log.warning(
                    f"rejected input on {resolved} (#{n}): {exc}",
                    throttle_duration_sec=WARN_THROTTLE_S,
                )
                return
            self.store.accept(topic.name, fields, arrival)
            self.clock.notify_input(topic.name)

        return _callback

    def _qos_callback(self, resolved: str) -> Any:
        """An input subscription's incompatible-QoS event: count and log it (the publishers'
        side is PublisherQosWatch's)."""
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

    def _check_qos(self) -> None:
        """Timer (executor): incompatible subscriptions on the node's topics, from the graph."""
        self._qos_watch.run(self._report_incompatible_subscription)

    def _report_incompatible_subscription(self, topic: str, policy: str, who: str) -> None:
        with self._qos_lock:
            n = self.qos_incompatible.get(topic, 0) + 1
            self.qos_incompatible[topic] = n
        self.log.warning(
            f"incompatible QoS on {topic}: a subscriber ({who}) cannot match this node's "
            f"profile ({policy} policy; {n} so far); the profiles are in docs/ros_interface.md"
        )

    # services ---------------------------------------------------------------------------------

    def _on_step(self, request: Any, response: Any) -> Any:
        try:
            target = self.clock.request_steps()
        except ValueError as exc:
            response.success, response.message = False, f"step refused: {exc}"
            return response
        periods = self.params.lockstep_periods
        timeout = STEP_TIMEOUT_S + periods * STEP_TIMEOUT_PER_PERIOD_S
        done = self.clock.wait_done(target, timeout)
        now = ns_text(self._now_ns)
        if done and self.failure is None:
            response.success, response.message = True, f"sim time {now} s"
        else:
            why = self.failure or (
                "the node is stopping" if self.stop_event.is_set() else f"not done in {timeout:g} s"
            )
            response.success, response.message = False, f"step failed ({why}); sim time {now} s"
        return response

    def _on_pause(self, request: Any, response: Any) -> Any:
        self.clock.set_paused(bool(request.data))
        state = "paused" if request.data else "running"
        response.success, response.message = True, f"{state} at sim time {ns_text(self._now_ns)} s"
        self.log.info(response.message)
        return response

    def command(self, name: str) -> tuple[bool, str]:
        """Run ``reset``, ``snapshot`` or ``restore`` between two periods; (ok, message).

        Queued to the stepping thread while it runs (and waited for), else run at once.
        """
        if not self._thread.is_alive():
            if self._thread.ident is not None:  # the loop has ended
                return False, f"{name}: the node has stopped"
            if name == "reset" and self._periods == 0:
                return True, "reset: the model is at its initial state (not stepped yet)"
            return self._command(name)
        cmd = _Command(name)
        with self._commands_lock:
            self._commands.append(cmd)
        self.clock.wake()
        if not cmd.done.wait(COMMAND_TIMEOUT_S):
            return False, f"{name}: not done in {COMMAND_TIMEOUT_S:g} s"
        return cmd.ok, cmd.message

    def _run_on_loop(self, name: str, response: Any) -> Any:
        response.success, response.message = self.command(name)
        return response

    def _on_reset(self, request: Any, response: Any) -> Any:
        return self._run_on_loop("reset", response)

    def _on_snapshot(self, request: Any, response: Any) -> Any:
        return self._run_on_loop("snapshot", response)

    def _on_restore(self, request: Any, response: Any) -> Any:
        return self._run_on_loop("restore", response)

    def _run_commands(self) -> None:
        """Run the queued reset/snapshot/restore commands (stepping thread, between periods)."""
        with self._commands_lock:
            commands, self._commands = self._commands, []
        for cmd in commands:
            try:
                cmd.ok, cmd.message = self._command(cmd.name)
            except Exception as exc:  # a failed restore must answer, not kill the loop
                cmd.ok, cmd.message = False, f"{cmd.name} failed: {type(exc).__name__}: {exc}"
            if cmd.ok:
                self.log.info(cmd.message)
            cmd.done.set()

    def _command(self, name: str) -> tuple[bool, str]:
        if name == "snapshot":
            self._snapshot = self.sim.save_state()
            self._event("snapshot")
            return True, f"snapshot at model time {self.sim.t_s:.6f} s"
        if name == "restore" and self._snapshot is None:
            return False, "restore: no snapshot taken (call ~/snapshot first)"
        state = self._initial_state if name == "reset" else self._snapshot
        self.sim.restore_state(state)
        # the model time moves back, the time base forward: stamps never run backwards
        self.time_base_ns = self._now_ns - round(self.sim.t_s * 1e9)
        self.store.take()  # inputs already applied stay applied (held), not counted as new
        self._event(name)
        return True, (
            f"{name}: model time {self.sim.t_s:.6f} s at sim time {ns_text(self._now_ns)} s "
            "(bag continues; marker on sim/events)"
        )

    def _event(self, name: str) -> None:
        """Publish and record a marker on sim/events (resim replays it at the same period)."""
        text = yaml.safe_dump(
            {
                "event": name,
                "period": self._periods,
                "model_t_s": float(self.sim.t_s),
                "time_base_ns": self.time_base_ns,
            },
            default_flow_style=True,
        ).strip()
        self._emit(self.events_topic, self.events_pub, self._String(data=text))

    # parameters -------------------------------------------------------------------------------

    def _on_set_parameters(self, parameters: list[Any]) -> Any:
        from rcl_interfaces.msg import SetParametersResult

        from drillstring_sim.node.params import parameter_value, validate_update

        changed = {p.name: parameter_value(p) for p in parameters if p.name in SPECS_BY_NAME}
        if not changed:
            return SetParametersResult(successful=True)
        try:
            new = validate_update(self.params, changed)
        except ParamError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.params = new
        self.store.stale_timeout_s = new.stale_timeout_s
        executor_took = self.clock.waits_for_inputs()
        self.clock.configure(
            mode=new.clock_mode,
            time_scale=new.time_scale,
            lockstep_periods=new.lockstep_periods,
            wait_for=new.lockstep_wait_for,
            timeout_s=new.lockstep_timeout_s,
        )
        executor = self.node.executor
        if executor is not None and self.clock.waits_for_inputs() != executor_took:
            executor.wake()  # its wait set takes the inputs in, or leaves them out, now
        self.log.info("parameters set: " + ", ".join(f"{k} = {getattr(new, k)!r}" for k in changed))
        return SetParametersResult(successful=True)

    # stepping ---------------------------------------------------------------------------------

    def start(self) -> None:
        """Fix the time base, publish sim/config and the first /clock, start stepping."""
        if self.params.real_time:
            self.time_base_ns = time.time_ns()
        self._now_ns = self.stamp_ns(self.sim.t_s)
        self.config_yaml = self.session_yaml()
        self._emit(self.config_topic, self.config_pub, self._String(data=self.config_yaml))
        for name, msg in self.view.static_messages(self._tp.stamp_from_ns(self._now_ns)):
            self._emit(self.resolved[name], self.pubs[name], msg)  # /tf_static (latched)
        self._publish_clock(self._now_ns)
        self._thread.start()

    def _publish_clock(self, t_ns: int) -> None:
        """/clock at sim time ``t_ns`` (published, not recorded: the bag's log times are the
        sim time)."""
        self.clock_pub.publish(self._clock_encoder.encode(t_ns))
        self._clock_published_mono = time.monotonic()

    def stop(self) -> None:
        """Ask the stepping thread to stop (returns at once)."""
        self.stop_event.set()
        self.clock.close()

    def join(self, timeout: float | None = None) -> None:
        """Wait for the stepping thread."""
        self._thread.join(timeout)

    @property
    def running(self) -> bool:
        """Whether the stepping thread is alive."""
        return self._thread.is_alive()

    def drain_inputs(self, timeout_s: float = DRAIN_TIMEOUT_S) -> int:
        """Take and record every input message still waiting in the subscriptions' reader
        histories; returns how many.

        For the stop, once the stepping thread and the executor have ended and before the bag
        is closed: on a loaded machine the executor can be some messages behind the DDS
        readers, and a message that reached the node before the stop belongs in the bag (the
        soak counts every input from publication to bag). The messages go through the input
        callback as any other (recorded at the last sim time, validated, counted); nothing is
        simulated with them. Bounded by ``timeout_s`` against a publisher that never stops.
        """
        from drillstring_sim.node.input_poll import take_waiting

        n = 0
        deadline = time.monotonic() + timeout_s
        for sub in self.subs:
            try:
                n += take_waiting(sub, sub.callback, deadline_s=deadline)
            except Exception as exc:  # a destroyed subscription or context: nothing to take
                self.log.warning(f"inputs not drained at the stop: {_one_line(exc)}")
                return n
        return n

    def _loop(self) -> None:
        from drillstring_sim.model import SolverError, StepInputs

        refused = set_thread_priority(self.params.thread_priority)  # this thread only
        if refused:
            self.log.warning(refused)
        elif self.params.thread_priority:
            self.log.info(f"stepping thread at SCHED_FIFO priority {self.params.thread_priority}")
        last_diag = time.monotonic()
        self._status = _StatusWindow(last_diag)
        # Real time: the period computed after deadline k is held and published at deadline
        # k + 1, so the publish period jitters only with the wake-up, not with the varying cost
        # of a step, and no output is seen before the wall clock reaches its time stamp
        # (publish_at = deadline). publish_at = computed, and the other modes, publish at once.
        pending: tuple[Any, float | None] | None = None
        try:
            while not self.stop_event.is_set():
                if self._commands:
                    if pending is not None:
                        self._publish_pending(pending)
                        pending = None
                    self._run_commands()
                p = self.params
                if p.duration_s > 0 and self._periods >= round(p.duration_s / p.output_period_s):
                    break
                grant = self.clock.next_period(
                    POLL_WAIT_S if self._input_poller.active else LOOP_WAIT_S
                )
                now = time.monotonic()
                if grant is None:
                    self._input_poller.poll()  # recorded (and held) while no period runs
                    if pending is not None and (
                        self.clock.paused or self.clock.mode is not ClockMode.REAL_TIME
                    ):
                        self._publish_pending(pending)
                        pending = None
                    if now - self._clock_published_mono >= CLOCK_IDLE_PERIOD_S:
                        self._publish_clock(self._now_ns)  # idle: the same sim time again
                else:
                    if pending is not None:
                        self._publish_pending(pending)
                        pending = None
                    if grant.timed_out:
                        self.log.warning(
                            "lockstep: no new message on "
                            + ", ".join(self.resolved[t] for t in grant.timed_out)
                            + f" within lockstep_timeout_s = {p.lockstep_timeout_s:g} s; "
                            "stepping with the inputs held",
                            throttle_duration_sec=WARN_THROTTLE_S,
                        )
                    try:
                        out, newest = self._step(StepInputs, SolverError)
                    except SolverFailure as exc:
                        if p.on_solver_error == "exit":
                            raise
                        self._pause_after_failure(str(exc))
                        self.clock.period_done(grant)
                        continue
                    if grant.hold_output and p.publish_at == "deadline":
                        pending = (out, newest)
                    else:
                        self._publish_pending((out, newest))
                    # the refresh the next period would start with, now, in this period's
                    # spare time (the same bits): not between the next input and its output
                    self.sim.refresh_ahead()
                    self.clock.period_done(grant)
                if now - last_diag >= DIAGNOSTICS_PERIOD_S:
                    last_diag = now
                    self._publish_diagnostics()
                if p.status_period_s > 0 and now - self._status.wall0 >= p.status_period_s:
                    self._log_status(now)
            if pending is not None:  # the last computed period (duration reached or stopped)
                self._publish_pending(pending)
        except SolverFailure as exc:
            self.failure = str(exc)
            self.log.error(self.failure)
            self._publish_diagnostics(error=self.failure)
        except Exception as exc:  # any crash of the loop must end the node
            self.failure = f"stepping loop crashed: {type(exc).__name__}: {exc}"
            self.log.error(self.failure)
            self._publish_diagnostics(error=self.failure)
        finally:
            self.stop_event.set()
            self.clock.close()

    def _pause_after_failure(self, text: str) -> None:
        """on_solver_error = pause: report, restore the last snapshot (or the initial state),
        pause. The failed period counts (its sim/step_inputs row is in the bag) and the markers
        ``solver_error`` and ``restore``/``reset`` on sim/events let resim repeat it."""
        self._periods += 1
        back = "restore" if self._snapshot is not None else "reset"
        self._event("solver_error")
        self._command(back)
        self.clock.set_paused(True)
        where = "the last ~/snapshot" if back == "restore" else "the initial state"
        self.log.error(
            f"{text}; model back to {where}, paused (on_solver_error = pause): change the "
            "inputs, then ~/pause false or ~/step to go on"
        )
        self._publish_diagnostics(error=text)

    def _step(self, step_inputs_cls: Any, solver_error: Any) -> tuple[Any, float | None]:
        """Simulate one period with the latest inputs; record what advance() was given."""
        self._input_poller.poll()  # every input that arrived before this period started
        fields, newest = self.store.take()
        t_start = self.sim.t_s
        if self.recorder is not None:
            row = self._step_inputs_encoder.encode(step_inputs_row(t_start, fields))
            self._record(self.step_inputs_topic, self.stamp_ns(t_start), row)
        try:
            out = self.sim.advance(step_inputs_cls(**fields))
        except solver_error as exc:
            raise SolverFailure(f"solver failed at t = {self.sim.t_s:.3f} s: {exc}") from exc
        bad = non_finite_fields(out)
        if bad:
            raise SolverFailure(f"non-finite outputs at t = {out.t_s:.3f} s: {', '.join(bad)}")
        self._periods += 1
        return out, newest

    def _publish_pending(self, pending: tuple[Any, float | None]) -> None:
        out, newest = pending
        self._publish_outputs(out)
        if newest is not None:
            self.latency.add(time.monotonic() - newest)

    def _publish_outputs(self, out: Any) -> None:
        """Publish and record one period: the table's outputs, the extra producers' messages
        (same stamp, same path) and /clock."""
        k = self._periods - 1  # index of the period these outputs end
        t_ns = self.stamp_ns(out.t_s)
        if self._state_encoder is not None:  # first: the every-period topic at its deadline
            data = self._state_encoder.encode_state(out, t_ns)
            self.pubs[STATE_TOPIC].publish(data)
            self._record(self.state_topic, t_ns, data)
        topics_due, topic_names, profile_due = self._card.due(k)
        if topics_due:
            for name, msg in output_messages(out, False, t_ns, topic_names):
                self._emit(self.resolved[name], self.pubs[name], msg, t_ns)
        if profile_due:
            if self._profile_encoder.n != len(out.lateral_u_m):
                self._profile_encoder = PathEncoder(len(out.lateral_u_m))
            data = self._profile_encoder.encode(out, t_ns)
            self.pubs[PROFILE_TOPIC].publish(data)
            self._record(self.resolved[PROFILE_TOPIC], t_ns, data)
        for producer in self._extra_producers:
            for name, msg in producer(out, t_ns, k):
                self._emit(self.resolved[name], self.pubs[name], msg, t_ns)
        self._now_ns = t_ns
        self._publish_clock(t_ns)
        self._last_out = out
        self._status.add(out)

    def _log_status(self, now: float) -> None:
        """The one-line status: sim time, mode, real-time factor, main outputs, stick %."""
        w = self._status
        out = self._last_out
        wall = max(now - w.wall0, 1e-9)
        rtf = w.periods * self.params.output_period_s / wall
        mode = self.clock.mode.value + (" (paused)" if self.clock.paused else "")
        if out is None:
            line = f"sim time {ns_text(self._now_ns)} s | {mode} | not stepped yet"
        else:
            stick = 100.0 * w.stick / w.periods if w.periods else 0.0
            line = (
                f"sim time {ns_text(self._now_ns)[:-6]} s | {mode} | RTF {rtf:.2f} | "
                f"WOB {out.wob_n / 1e3:.1f} kN | bit {out.bit_speed_rad_s:.2f} rad/s | "
                f"hook load {out.top_tension_n / 1e3:.1f} kN | stroke {out.stroke_m:.3f} m | "
                f"stick {stick:.0f} % of {w.periods} periods in {wall:.0f} s"
            )
        self.log.info(line)
        self._status = _StatusWindow(now)

    def _publish_diagnostics(self, error: str | None = None) -> None:
        now = time.monotonic()
        stats = self.clock.take_stats()
        last = self._last_out
        with self._qos_lock:
            qos_counts = dict(self.qos_incompatible)
        qos_total = sum(qos_counts.values())
        statuses = [
            diag.pacing_status(
                stats, self.clock.pacer.wall_period_s, self.params.real_time, self.latency.take()
            ),
            diag.inputs_status(self.store.summary(now), self.resolved),
            diag.clock_status(self.clock.status(), self._now_ns, self.resolved),
            diag.qos_status(qos_counts, qos_total - self._qos_reported),
        ]
        self._qos_reported = qos_total
        if error is None and last is not None:
            # the model's own status (solver and contact figures), from topics.py
            msg = self._tp.diagnostics_message(last, real_time_factor=stats.real_time_factor)
            statuses += list(msg.status)
        else:
            statuses.append(
                diag.solver_status(
                    self.sim.t_s,
                    int(getattr(last, "newton_iterations_max", 0) or 0),
                    float(getattr(last, "newton_iterations_mean", 0.0) or 0.0),
                    error,
                )
            )
        for s in statuses:
            s.values.append(diag.KeyValue(key="node", value=self.node_name))
        arr = diag.diagnostic_array(statuses, self._tp.stamp_from_ns(self._now_ns))
        self._emit(self.diag_topic, self.diag_pub, arr)
        self._status_log.update(statuses)


# -- start-up and main ---------------------------------------------------------------------------


def create(node: Any, argv: list[str] | None = None) -> SimNode:
    """Declare the parameters on ``node``, load the config, build the model and the adapter.

    ``argv``: the process arguments (default ``sys.argv``), to tell parameters addressed to
    this node (``-p``, or a params-file section naming it) from those of a wildcard section.
    """
    from drillstring_sim import config as config_mod
    from drillstring_sim.model import Simulator, SolverError, StaticSolveError

    params = declare_params(node)
    unknown = sorted(n for n in _parameter_overrides(node) if not node.has_parameter(n))
    if unknown:
        addressed = addressed_parameter_names(
            sys.argv if argv is None else argv, node.get_name(), node.get_fully_qualified_name()
        )
        named = [n for n in unknown if n in addressed]
        if named:
            known = ", ".join(s.name for s in PARAM_SPECS)
            raise ParamError(f"unknown parameter(s) {', '.join(named)}; known: {known}")
        node.get_logger().info(
            "ignored parameter(s) of a wildcard params-file section that this node does not "
            f"have: {', '.join(unknown)}"
        )
    path = params.config_file or None
    if path is not None and not Path(path).is_file():
        raise ParamError(f"parameter 'config_file': no such file {path!r}")
    try:
        cfg = config_mod.load_config(path, params.model_overrides())
    except config_mod.ConfigError as exc:
        raise StartupError(f"config error: {exc}") from exc
    from drillstring_sim.model._jit import compile_notice

    if notice := compile_notice():  # first start after an install: say why it takes seconds
        node.get_logger().info(notice)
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
    if params.clock_mode == "real_time":
        pace = "real time" + (f" x{params.time_scale:g}" if params.time_scale != 1.0 else "")
    elif params.clock_mode == "fast":
        pace = "as fast as possible"
    elif params.lockstep_wait_for:
        pace = "lockstep, synchronous on " + ", ".join(params.lockstep_wait_for)
    else:
        pace = "lockstep (~/step)"
    node.get_logger().info(
        f"model ready in {time.monotonic() - t0:.2f} s: {sim.info.n_elements} elements, "
        f"{sim.info.dofs} DOF, dt {sim.info.dt_s * 1e3:g} ms, output every "
        f"{params.output_period_s * 1e3:g} ms, {pace}; /clock published"
    )
    sim_node = SimNode(node, params, cfg, sim)
    from drillstring_sim.node import motion

    motion.attach(sim_node)  # platform/motion, the MRU of an active heave compensator
    return sim_node


def _parameter_overrides(node: Any) -> list[str]:
    """Names given with -p or a params file (rclpy keeps them, undeclared, on the node)."""
    return list(getattr(node, "_parameter_overrides", {}))


def _ros_arg_pairs(argv: list[str]) -> list[tuple[str, str]]:
    """(flag, value) pairs of ``-p``/``--param`` and ``--params-file`` inside ``--ros-args``."""
    pairs = []
    in_ros_args = False
    for i, arg in enumerate(argv):
        if arg == "--ros-args":
            in_ros_args = True
        elif arg == "--":
            in_ros_args = False
        elif in_ros_args and arg in ("-p", "--param", "--params-file") and i + 1 < len(argv):
            pairs.append(("--params-file" if arg == "--params-file" else "-p", argv[i + 1]))
    return pairs


def _flatten(prefix: str, value: Any, names: set[str]) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            _flatten(f"{prefix}.{key}" if prefix else str(key), item, names)
    else:
        names.add(prefix)


def addressed_parameter_names(argv: list[str], node_name: str, fq_name: str) -> set[str]:
    """Parameter names given to this node by name: ``-p name:=value``, and params-file
    sections keyed by the node's name or fully qualified name (not ``/**`` or other
    wildcards, whose parameters a node that does not know them ignores)."""
    names: set[str] = set()
    keys = {node_name, fq_name, fq_name.lstrip("/")}
    for flag, value in _ros_arg_pairs(argv):
        if flag == "-p":
            names.add(value.split(":=", 1)[0])
            continue
        try:
            doc = yaml.safe_load(Path(value).read_text())
        except (OSError, yaml.YAMLError):
            continue
        if not isinstance(doc, dict):
            continue
        for key, section in doc.items():
            if "*" in str(key) or str(key) not in keys or not isinstance(section, dict):
                continue
            _flatten("", section.get("ros__parameters", {}), names)
    return names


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
    from rclpy.signals import SignalHandlerOptions

    from drillstring_sim.node.executor import NodeExecutor, SpinThread
    from drillstring_sim.node.launch import install_stop_handlers
    from drillstring_sim.node.lifecycle import SimLifecycleNode
    from drillstring_sim.node.recorder import EXIT_RECORD_ERROR

    # Before anything is built or opened: a signal from now on only asks the node to stop.
    requested = install_stop_handlers()
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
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
        # a lifecycle node that configures and activates itself at once (lifecycle.py)
        node = SimLifecycleNode(NODE_NAME, argv)
        node.trigger_configure()
        if node.startup_error is not None:
            code, message = node.startup_error
            if message:  # (0, "") is a stop requested during start-up: nothing was recorded
                print(f"{NODE_NAME}: error: {message}", file=sys.stderr)
            return code
        sim_node = node.sim_node
        assert sim_node is not None
        stop = sim_node.stop_event
        if requested.is_set():  # stopped during start-up, before the first period
            if sim_node.recorder is not None:
                sim_node.recorder.discard()
            return 0
        # The ~120 000 objects of start-up (model, numba, rclpy, config) live as long as the
        # process: out of the collector's reach, a full collection no longer walks them (43 ms
        # at the paper's size, a stall of several periods); cycles made later are still
        # collected. 100 Hz publish jitter p99 2.5-3.2 ms instead of 3.5-4.0 (issue 11).
        gc.freeze()
        # two threads: the services' group (a ~/step call blocks until its periods are done)
        # and the default group (inputs, parameters); NodeExecutor: rclpy's MultiThreadedExecutor
        # without the busy loop of the Jazzy wheels (executor.py)
        executor = NodeExecutor(num_threads=2)
        executor.add_node(node)
        if sim_node.params.autostart:
            node.trigger_activate()  # starts the stepping thread
        else:  # configured and inactive: the stepping thread runs paused until activate
            sim_node.clock.set_paused(True)
            sim_node.start()
            node.get_logger().info("inactive (autostart false): paused until activate")
        spinner = SpinThread(executor, wait_s=EXECUTOR_WAIT_S, on_error=stop.set)
        spinner.start()
        try:
            while not stop.is_set() and not requested.is_set():
                stop.wait(MAIN_WAIT_S)  # a signal is handled here at once
        finally:
            sim_node.stop()
            sim_node.join(timeout=10.0)
            spinner.stop()
            executor.shutdown(timeout_sec=2.0)
            drained = sim_node.drain_inputs()
            if drained:
                node.get_logger().info(
                    f"recorded {drained} input messages that were waiting at the stop"
                )
        if spinner.error is not None:  # a callback raised: as from spin_once before
            raise spinner.error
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
