"""``SimNode``: the drill-string simulator's ROS side (a thin adapter over the model).

The node owns no physics. A dedicated stepping thread calls ``Simulator.advance`` once per
output period when the clock (:mod:`.clock`: real_time, lockstep or fast) grants it, converts
each StepOutputs to messages with :mod:`drillstring_sim.topics`, serialises every message once
and publishes and records the same bytes, stamped on one time base. The main thread spins the
executor for the input subscriptions, the services (``~/step``, ``~/pause``, ``~/reset``,
``~/snapshot``, ``~/restore``) and the parameter services; the latest valid value of each input
is kept in a locked store (:mod:`.input_store`) that the stepping thread reads at the start of
each period. Diagnostics (pacing, inputs, clock, QoS, solver) go to /diagnostics at about 1 Hz,
a one-line status to the log every ``status_period_s`` (:class:`.diagnostics.NodeHealth`).

This module holds the ROS wiring, publishing and recording, and the stepping loop. The rest of
the node is in rooms of its own: start-up and ``main`` (:mod:`.startup`, run by the entry point
:mod:`.launch`), the stop signals (:mod:`.stop_signals`), the errors (:mod:`.errors`), the
command queue (:mod:`.commands`), health and diagnostics (:mod:`.diagnostics`), the bag session
contract (:mod:`.session`), and the extra outputs attached at start-up (:mod:`.motion`,
:mod:`.visual`).

Start: ``sim_node [--ros-args --params-file F -p name:=value ...]``. Parameters: see
:mod:`.params` and docs/ros_interface.md.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path
from typing import Any

from drillstring_sim.node import diagnostics as diag
from drillstring_sim.node.clock import ClockMode, SteppingClock
from drillstring_sim.node.commands import CommandQueue
from drillstring_sim.node.diagnostics import NodeHealth, ns_text
from drillstring_sim.node.errors import SolverFailure, StartupError, non_finite_fields, one_line
from drillstring_sim.node.input_store import InputStore
from drillstring_sim.node.pacing import LatencyTracker, PeriodStages, set_thread_priority
from drillstring_sim.node.params import SPECS_BY_NAME, NodeParams, ParamError
from drillstring_sim.node.period_outputs import LOOP_OUTPUTS, PeriodOutputs
from drillstring_sim.node.qos_check import PublisherQosWatch
from drillstring_sim.node.session import (
    CONFIG_QOS_YAML,
    CONFIG_TOPIC,
    EVENTS_TOPIC,
    STEP_INPUT_FIELDS,
    STEP_INPUTS_TOPIC,
    event_text,
    new_bag_folder,
    output_topics,
    session_config_yaml,
    step_inputs_row,
)
from drillstring_sim.node.state import (
    STATE_MSG_TYPE,
    STATE_TOPIC,
    ArrayEncoder,
    CardSchedule,
    ClockEncoder,
    JointStateEncoder,
    PathEncoder,
    ScalarEncoder,
    StateEncoder,
)
from drillstring_sim.node.stop_signals import install_stop_handlers

DIAGNOSTICS_PERIOD_S = 1.0
POLL_WAIT_S = 0.01  # longest sleep of the stepping loop while it takes the inputs (input_poll.py)
LOOP_WAIT_S = 0.1  # longest sleep of the stepping loop between two housekeeping passes
STEP_TIMEOUT_S = 30.0  # ~/step answers failure when its periods are not done in time
STEP_TIMEOUT_PER_PERIOD_S = 0.5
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
# The outputs a controller closes its loop on (joint_states; the MRU's platform/motion is an
# extra producer added with loop=True): published first in synchronous lockstep.


class SimNode(PeriodOutputs):
    """The ROS side of the simulator: publishers, subscriptions, services, recording, loop.

    Built by :func:`drillstring_sim.node.startup.create` (which declares the parameters on the
    rclpy node and builds the model, so that parameter and config errors surface before
    anything is published, and then attaches the extra outputs).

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
        from drillstring_sim.node.input_poll import (
            InputGroup,
            InputPoller,
            InputWaiter,
            transport_s,
        )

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
        self.namespace = node.get_namespace()
        self.node_name = node.get_fully_qualified_name()
        # QoS counters, the status line's window, the /diagnostics statuses (diagnostics.py)
        self.health = NodeHealth(self.log, self.node_name)
        self._initial_state = sim.save_state()
        self._snapshot: Any = None
        self._commands = CommandQueue()  # reset / snapshot / restore for the stepping thread
        self._periods = 0  # periods stepped (and rows of /sim/step_inputs recorded)
        self._last_out: Any = None
        self._status_logged = False  # the first status line (at the first period) written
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
        # extra outputs (attached at start-up: motion.py, visual.py; see register_output):
        # producers (out, t_ns, k) -> [(name, msg)] published and recorded by _publish_outputs
        # through _emit, and start producers (t_ns) -> [(name, msg)] once by start()
        self._extra_producers: list[Any] = []
        self._loop_producers: list[bool] = []
        self._start_producers: list[Any] = []
        # state of the extra outputs that goes with the model's (the MRU's delay line):
        # (save() -> state, restore(state | None)) pairs, see add_state_hook
        self._state_hooks: list[tuple[Any, Any]] = []
        self._hook_snapshot: list[Any] | None = None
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
        # publish_clock false: another simulator of the domain publishes /clock (one per domain)
        self.clock_pub = (
            node.create_publisher(
                clock_spec.msg_class,
                clock_spec.name,
                clock_spec.qos.to_rclpy(),
                event_callbacks=self._no_events,
            )
            if params.publish_clock
            else None
        )
        self.config_topic = node.resolve_topic_name(CONFIG_TOPIC.lstrip("/"))
        self.step_inputs_topic = node.resolve_topic_name(STEP_INPUTS_TOPIC.lstrip("/"))
        self.events_topic = node.resolve_topic_name(EVENTS_TOPIC.lstrip("/"))
        self._step_inputs_encoder = ArrayEncoder(1 + len(STEP_INPUT_FIELDS))
        self._clock_encoder = ClockEncoder()
        self._clock_published_mono = -math.inf
        self._profile_frame = params.frame_prefix + tp.PROFILE_FRAME
        self._profile_encoder = PathEncoder(len(sim.info.seawater_node_z_m), self._profile_frame)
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
                **(
                    {node.resolve_topic_name(clock_spec.name): clock_spec.qos.to_rclpy()}
                    if self.clock_pub is not None
                    else {}
                ),
                self.config_topic: latched,
                self.events_topic: QoSProfile(depth=10),
            },
        )
        self._qos_timer = node.create_timer(QOS_CHECK_PERIOD_S, self._check_qos)
        self.config_yaml = ""
        # Inputs: taken by the stepping thread, never by the executor (input_poll.py: an
        # executor round per message costs 0.4-0.7 ms of GIL, too much for a controller at
        # 1 kHz; in synchronous lockstep the stepping thread waits on them itself)
        self._input_group = InputGroup()
        self.subs = [
            node.create_subscription(
                t.msg_class,
                t.name,
                self._make_callback(t),
                t.qos.to_rclpy(),
                raw=True,
                callback_group=self._input_group,
                event_callbacks=SubscriptionEventCallbacks(
                    incompatible_qos=self.health.subscription_qos_callback(self.resolved[t.name])
                ),
            )
            for t in self.inputs
        ]
        # where a period's time goes (the pacing status on /diagnostics; bench --lockstep)
        self.stages = PeriodStages()
        self._input_poller = InputPoller(
            self.subs,
            self._input_group,
            lambda: False,
            lambda sub, data, arrival: sub.callback(data, arrival),
            on_error=lambda text: self.log.warning(f"inputs no longer taken: {text}"),
            on_info=lambda info: self.stages.add("input_transport", transport_s(info)),
        )
        # synchronous lockstep: the stepping thread sleeps in rcl's wait on the inputs, woken by
        # a message or by the clock (a step request, a pause, a parameter, the stop)
        self._input_waiter = InputWaiter(self.subs, node.context)
        self.clock.set_waker(self._input_waiter.wake)
        # outputs a controller closes its loop on: in synchronous lockstep published first
        # (then the rest of the period, recorded in the usual order), so that the controller
        # computes its command while the node publishes and records the rest
        self._loop_topics = frozenset(LOOP_OUTPUTS)
        self._card_index = {t.name: i for i, t in enumerate(tp.OUTPUT_TOPICS)}
        self._table_names = frozenset(self._card_index)
        self._scalar_encoder = ScalarEncoder()
        self._joint_encoder = JointStateEncoder()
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
        # sim/state (compact_state): every scalar output in one message, every period
        self._state_encoder: StateEncoder | None = None
        if params.compact_state:
            self._state_encoder = StateEncoder()
            self.state_topic = self.register_output(STATE_TOPIC, STATE_MSG_TYPE, tp.QOS_STREAM)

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

    def add_producer(self, producer: Any, *, loop: bool = False) -> None:
        """``producer(out, t_ns, k) -> [(name, msg), ...]``: extra messages of period k, each
        on a name given to :meth:`register_output`; published and recorded like the others.
        ``msg`` is a message, or its serialised CDR bytes (an encoder's, as node/motion.py).
        ``loop``: a controller closes its loop on these (as on joint_states): in synchronous
        lockstep they are published first."""
        self._extra_producers.append(producer)
        self._loop_producers.append(loop)

    def add_state_hook(self, save: Any, restore: Any) -> None:
        """State an extra output keeps across periods (e.g. the MRU's delay line, motion.py):
        ``save() -> state`` is called with each ~/snapshot, ``restore(state)`` with a restore
        and ``restore(None)`` with a reset, so that a restored session repeats its messages."""
        self._state_hooks.append((save, restore))

    def add_start_producer(self, producer: Any) -> None:
        """``producer(t_ns) -> [(name, msg), ...]``: extra messages published and recorded once
        by :meth:`start` (after sim/config, before the first /clock), stamped ``t_ns`` (the
        start's sim time), each on a name given to :meth:`register_output` (e.g. /tf_static,
        node/visual.py)."""
        self._start_producers.append(producer)

    # recording --------------------------------------------------------------------------------

    def _open_bag(self) -> None:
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
                reason = getattr(exc, "reason", None) or str(exc)
                self.store.reject(topic.name, reason)
                # logged once per episode with counts (diagnostics.CountedLog)
                self.health.rejections.note(f"rejected input on {resolved}", reason)
                return
            self.store.accept(topic.name, fields, arrival)
            self.clock.notify_input(topic.name)

        return _callback

    def _check_qos(self) -> None:
        """Timer (executor): incompatible subscriptions on the node's topics, from the graph."""
        self._qos_watch.run(self.health.report_incompatible_subscription)

    # services ---------------------------------------------------------------------------------

    def _on_step(self, request: Any, response: Any) -> Any:
        response = self._step_service(response)
        self.health.requests.record("step", response.success, response.message)
        return response

    def _step_service(self, response: Any) -> Any:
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
        self.health.requests.record("pause", True)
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
        return self._commands.submit(name, self.clock.wake)

    def _run_on_loop(self, name: str, response: Any) -> Any:
        response.success, response.message = self.command(name)
        self.health.requests.record(name, response.success, response.message)
        return response

    def _on_reset(self, request: Any, response: Any) -> Any:
        return self._run_on_loop("reset", response)

    def _on_snapshot(self, request: Any, response: Any) -> Any:
        return self._run_on_loop("snapshot", response)

    def _on_restore(self, request: Any, response: Any) -> Any:
        return self._run_on_loop("restore", response)

    def _command(self, name: str) -> tuple[bool, str]:
        if name == "snapshot":
            self._snapshot = self.sim.save_state()
            self._hook_snapshot = [save() for save, _ in self._state_hooks]
            self._event("snapshot")
            return True, f"snapshot at model time {self.sim.t_s:.6f} s"
        if name == "restore" and self._snapshot is None:
            return False, "restore: no snapshot taken (call ~/snapshot first)"
        state = self._initial_state if name == "reset" else self._snapshot
        self.sim.restore_state(state)
        saved = self._hook_snapshot if name == "restore" else None
        for i, (_, restore) in enumerate(self._state_hooks):
            restore(None if saved is None else saved[i])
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
        text = event_text(name, self._periods, self.sim.t_s, self.time_base_ns)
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
        self.clock.configure(
            mode=new.clock_mode,
            time_scale=new.time_scale,
            lockstep_periods=new.lockstep_periods,
            wait_for=new.lockstep_wait_for,
            timeout_s=new.lockstep_timeout_s,
        )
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
        for producer in self._start_producers:  # e.g. /tf_static (latched, visual.py)
            for name, msg in producer(self._now_ns):
                self._emit(self.resolved[name], self.pubs[name], msg)
        self._publish_clock(self._now_ns)
        self._thread.start()

    def _publish_clock(self, t_ns: int) -> None:
        """/clock at sim time ``t_ns`` (published, not recorded: the bag's log times are the
        sim time)."""
        if self.clock_pub is not None:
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
                self.log.warning(f"inputs not drained at the stop: {one_line(exc)}")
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
        self.health.window = diag.StatusWindow(last_diag)
        # Real time: the period computed after deadline k is held and published at deadline
        # k + 1, so the publish period jitters only with the wake-up, not with the varying cost
        # of a step, and no output is seen before the wall clock reaches its time stamp
        # (publish_at = deadline). publish_at = computed, and the other modes, publish at once.
        pending: tuple[Any, float | None] | None = None
        try:
            while not self.stop_event.is_set():
                if self._commands.pending:
                    if pending is not None:
                        self._publish_pending(pending)
                        pending = None
                    # between two periods: reset / snapshot / restore (commands.py)
                    self._commands.run(self._command, self.log.info)
                p = self.params
                if p.duration_s > 0 and self._periods >= round(p.duration_s / p.output_period_s):
                    break
                grant = self._next_grant()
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
                    if grant.timed_out:  # counted on /diagnostics, logged once with counts
                        self.health.timeouts.note(
                            "lockstep",
                            "no new message on "
                            + ", ".join(self.resolved[t] for t in grant.timed_out)
                            + f" within lockstep_timeout_s = {p.lockstep_timeout_s:g} s; "
                            "stepping with the inputs held",
                        )
                    try:
                        out, newest = self._step(StepInputs, SolverError)
                    except SolverFailure as exc:
                        if p.on_solver_error == "exit":
                            raise
                        self._pause_after_failure(str(exc), exc.advice)
                        self.clock.period_done(grant)
                        continue
                    if grant.hold_output and p.publish_at == "deadline":
                        pending = (out, newest)
                    else:
                        self._publish_pending((out, newest))
                    # the refresh the next period would start with, now, in this period's
                    # spare time (the same bits): not between the next input and its output
                    t_refresh = time.monotonic()
                    self.sim.refresh_ahead()
                    self.stages.add("refresh", time.monotonic() - t_refresh)
                    self.clock.period_done(grant)
                if now - last_diag >= DIAGNOSTICS_PERIOD_S:
                    last_diag = now
                    self._publish_diagnostics()
                if p.status_period_s > 0 and (
                    now - self.health.window.wall0 >= p.status_period_s
                    or (not self._status_logged and self._last_out is not None)
                ):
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
            self.clock.set_waker(None)
            self.clock.close()
            self._input_waiter.close()

    def _next_grant(self) -> Any:
        """The next period's Grant, or None after at most one bounded wait (the loop then does
        its housekeeping and asks again)."""
        poller = self._input_poller
        if self.clock.waits_for_inputs() and poller.active and not self._input_waiter.failed:
            # synchronous lockstep: take what has arrived and ask; else sleep in rcl's wait on
            # the inputs (ended by a message or by the clock's waker), take, ask again
            poller.poll()
            grant = self.clock.try_period()
            if grant is None:
                self._input_waiter.wait(self.clock.wait_time(LOOP_WAIT_S))
                poller.poll()
                grant = self.clock.try_period()
            return grant
        return self.clock.next_period(POLL_WAIT_S if poller.active else LOOP_WAIT_S)

    def _pause_after_failure(self, text: str, advice: str = "") -> None:
        """on_solver_error = pause: report, restore the last snapshot (or the initial state),
        pause. The failed period counts (its sim/step_inputs row is in the bag) and the markers
        ``solver_error`` and ``restore``/``reset`` on sim/events let resim repeat it. The ERROR
        line and /diagnostics say what physically happened (the message starts with it) and
        what the user can do (the model's ``advice``: which input to change)."""
        self._periods += 1
        back = "restore" if self._snapshot is not None else "reset"
        self._event("solver_error")
        self._command(back)
        self.clock.set_paused(True)
        where = "the last ~/snapshot" if back == "restore" else "the initial state"
        todo = f"to go on: {advice}; " if advice else "to go on: change the inputs; "
        self.log.error(
            f"{text}; model back to {where}, paused (on_solver_error = pause); {todo}then "
            "~/pause false or ~/step"
        )
        self._publish_diagnostics(error=f"{text}; model back to {where}, paused; {todo}")

    def _step(self, step_inputs_cls: Any, solver_error: Any) -> tuple[Any, float | None]:
        """Simulate one period with the latest inputs; record what advance() was given."""
        self._input_poller.poll()  # every input that arrived before this period started
        fields, newest = self.store.take()
        began = time.monotonic()
        if newest is not None:  # the newest applied input's reception to this period's start
            self.stages.add("input_wait", began - newest)
        t_start = self.sim.t_s
        if self.recorder is not None:
            row = self._step_inputs_encoder.encode(step_inputs_row(t_start, fields))
            self._record(self.step_inputs_topic, self.stamp_ns(t_start), row)
        try:
            out = self.sim.advance(step_inputs_cls(**fields))
        except solver_error as exc:
            raise SolverFailure(
                f"solver failed at t = {self.sim.t_s:.3f} s: {exc}", getattr(exc, "advice", "")
            ) from exc
        self.stages.add("advance", time.monotonic() - began)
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

    def _log_status(self, now: float) -> None:
        """The one-line status: model time, mode, real-time factor, main outputs, stick %; the
        first, once the first period is out, also says what the stamps' time base is."""
        mode = self.clock.mode.value + (" (paused)" if self.clock.paused else "")
        first = not self._status_logged and self._last_out is not None
        out = self._last_out
        line = self.health.status_line(
            now,
            self.sim.t_s if out is None else float(out.t_s),  # the period last published
            mode,
            self.params.output_period_s,
            out,
            time_base_ns=self.time_base_ns if first else None,
        )
        self._status_logged = self._status_logged or first
        self.log.info(line)

    def final_report(self) -> None:
        """The last /diagnostics report, published and recorded before the bag is closed, and
        every counted rejection and refusal still to be logged: for the stop, once the
        stepping thread and the executor have ended and the waiting inputs are drained, so
        that the bag's last report counts every input and request the node took."""
        if self.running:
            return
        try:
            self._publish_diagnostics(final=True)
        except Exception as exc:  # a destroyed publisher or context: the log lines still come
            self.log.warning(f"no final /diagnostics report: {one_line(exc)}")
            for counted in (self.health.rejections, self.health.requests, self.health.timeouts):
                counted.flush(force=True)

    def _publish_diagnostics(self, error: str | None = None, final: bool = False) -> None:
        """One /diagnostics report (diagnostics.NodeHealth), published and recorded."""
        statuses = self.health.statuses(
            self.clock,
            self.latency,
            self.store,
            self.resolved,
            self.params.real_time,
            self._now_ns,
            self._last_out,
            self.sim.t_s,
            error,
            stages=self.stages.take(),
        )
        arr = diag.diagnostic_array(statuses, self._tp.stamp_from_ns(self._now_ns))
        self._emit(self.diag_topic, self.diag_pub, arr)
        self.health.log_changes(statuses, final=final)


if __name__ == "__main__":
    # ``python -m drillstring_sim.node.sim_node`` (the spelling of earlier versions): the
    # production entry point, run as a program (by name, not imported: start-up imports this
    # module). The node's programs are ``sim_node``, ``ros2 run drillstring_sim sim_node`` and
    # ``python -m drillstring_sim.node.launch``.
    import runpy

    runpy.run_module("drillstring_sim.node.launch", run_name="__main__", alter_sys=True)
