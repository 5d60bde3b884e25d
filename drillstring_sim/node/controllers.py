"""ROS 2 adapters of the reference control laws: ``softtorque_node`` and ``ahc_node``.

Thin adapters over :mod:`drillstring_sim.control` (docs/controllers.md):

- the law is tuned automatically from the latched ``/sim/config`` of the simulator (the string's
  geometry, the compensator's nameplate, the sea state's heave period, the plant's actuator
  limits; ``nameplate_factors`` scales some of those values first, a controller whose data
  sheet is not the plant's); the node does nothing until it has that configuration, then logs
  the gains it derived. A configuration it cannot tune from (or a limit above the plant's) is
  one error line and exit code 2;
- every sample is one stamped message set of one output period: ``joint_states`` (top-drive
  speed, surface torque, stroke, hook load) and, for the AHC, ``platform/motion`` (MRU heave and
  heave rate) with the same stamp, read into the measurement dict of
  :mod:`drillstring_sim.measurements` (its ``JOINT_FIELDS`` and ``MOTION_FIELDS``: the same
  numbers an in-process loop hands the law). The law's time is the header stamp, i.e.
  simulation time;
- each sample produces exactly one command message: in a synchronous lockstep
  (``lockstep_wait_for`` on the command topic) the simulator steps one period per command;
- before the first sample the initial command is offered (once the simulator subscribes, and
  again every ``initial_command_period_s`` of wall time while no sample comes), which starts a
  synchronous lockstep;
- a sample older than ``max_sample_age_s`` on the node's clock (``use_sim_time`` true: the
  simulator's /clock, the default; false: the wall clock, for a real-time simulator) is
  rejected, as are samples the law refuses (non-finite, time not increasing): a logged,
  throttled rejection, never a crash; the command is then not published.

Subscriptions use the sensor-data QoS (best effort, keep last 5), as do the command publishers
(sim_node subscribes its inputs best effort). The parameters are control/parameters.py's and
the law is built by control/reference.py, as in the in-process loop; one given by name that the
node does not have is refused (one line, exit code 2), as sim_node does.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import Any, ClassVar

import yaml

from drillstring_sim.control import (
    ActiveHeaveCompensation,
    SampledController,
    SoftTorque,
    parse_nameplate_factors,
    with_nameplate_factors,
)
from drillstring_sim.control.parameters import NODE_PARAMETERS, ControllerParameter
from drillstring_sim.control.reference import AHC, SOFTTORQUE, ReferenceController
from drillstring_sim.measurements import JOINT_FIELDS, MOTION_FIELDS

__all__ = [
    "AhcNode",
    "ControllerNode",
    "SoftTorqueNode",
    "ahc_main",
    "parse_nameplate_factors",
    "softtorque_main",
]

CONFIG_TOPIC = "/sim/config"
JOINT_STATES_TOPIC = "joint_states"
MOTION_TOPIC = "platform/motion"  # node/motion.py
LOG_THROTTLE_S = 5.0
EXIT_BAD_PARAMETERS = 2


def _float_descriptor(description: str, low: float, high: float, read_only: bool = True) -> Any:
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor

    return ParameterDescriptor(
        description=description,
        read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high, step=0.0)],
    )


def _descriptor(spec: ControllerParameter) -> Any:
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType

    desc = ParameterDescriptor(description=spec.description, read_only=True)
    if spec.is_list:
        desc.type = ParameterType.PARAMETER_STRING_ARRAY
    else:
        assert spec.low is not None and spec.high is not None
        desc.floating_point_range = [
            FloatingPointRange(from_value=spec.low, to_value=spec.high, step=0.0)
        ]
    return desc


def _law_values(ref: ReferenceController, params: dict[str, Any]) -> dict[str, float]:
    """The node's values of its law's parameters (control/reference.py builds the law from
    them, as the in-process loop does; the nameplate factors are applied by the node)."""
    return {k: params[k] for k in ref.parameters}


def _joint(msg: Any, name: str) -> int:
    try:
        return list(msg.name).index(name)
    except ValueError:
        raise KeyError(f"joint_states has no joint {name!r}") from None


def _field(msg: Any, path: tuple[str, ...]) -> float:
    for name in path:
        msg = getattr(msg, name)
    return float(msg)


class ControllerNode:
    """Common plumbing of a controller node: config, sampling, staleness, the command.

    Subclasses set ``NODE_NAME``, ``LAW``, ``COMMAND_TOPIC``, ``COMMAND_KEY`` and implement
    :meth:`build_law`. A sample is the measurement dict of one stamp: the ``joint_states``
    entries of :data:`~drillstring_sim.measurements.JOINT_FIELDS` and, when the law reads an
    MRU value, the ``platform/motion`` ones of ``MOTION_FIELDS``, matched by their stamp.
    """

    NODE_NAME = ""
    LAW: ClassVar[type[SampledController]] = SampledController
    COMMAND_TOPIC = ""
    COMMAND_KEY = ""

    def __init__(self, node: Any) -> None:
        from nav_msgs.msg import Odometry
        from rclpy.clock import Clock, ClockType
        from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64, String

        self.node = node
        self.log = node.get_logger()
        self._Float64 = Float64
        self.params: dict[str, Any] = self.declare_parameters(node)
        self.nameplate_factors = parse_nameplate_factors(self.params.get("nameplate_factors", []))
        self.law: SampledController | None = None
        self.fatal: str | None = None  # a configuration the node cannot work with: exit 2
        self.on_fatal: Callable[[], None] | None = None
        self.samples = 0
        self.commands = 0
        self.rejected = 0
        self._last_log: dict[str, float] = {}
        self.pub = node.create_publisher(Float64, self.COMMAND_TOPIC, qos_profile_sensor_data)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.config_sub = node.create_subscription(String, CONFIG_TOPIC, self._on_config, latched)
        self.sensor_qos = qos_profile_sensor_data
        # what the law reads, by source: joint_states entries and platform/motion entries
        self._joint_keys = [k for k in self.LAW.MEASUREMENTS if k in JOINT_FIELDS]
        self._motion_keys = [k for k in self.LAW.MEASUREMENTS if k in MOTION_FIELDS]
        self._joints: dict[int, dict[str, float]] = {}
        self._motion: dict[int, dict[str, float]] = {}
        self.subs = [
            node.create_subscription(
                JointState, JOINT_STATES_TOPIC, self._on_joints, self.sensor_qos
            )
        ]
        if self._motion_keys:
            self.subs.append(
                node.create_subscription(Odometry, MOTION_TOPIC, self._on_motion, self.sensor_qos)
            )
        # wall-clock timer: with use_sim_time the ROS clock stands still until /clock runs
        self._initial_timer = node.create_timer(
            0.05, self._offer_initial, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self._offered_at: float | None = None

    # configuration ---------------------------------------------------------------------------

    def _on_config(self, msg: Any) -> None:
        if self.law is not None or self.fatal is not None:
            return
        try:
            session = yaml.safe_load(msg.data)
            config = session["config"]
            if self.nameplate_factors:
                config = with_nameplate_factors(config, self.nameplate_factors)
            self.law = self.build_law(config)
        except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
            self.fatal = f"cannot tune from {CONFIG_TOPIC}: {exc}"
            self.log.error(self.fatal)
            if self.on_fatal is not None:
                self.on_fatal()
            return
        scaled = (
            " (nameplate scaled: "
            + ", ".join(f"{k} x {v:g}" for k, v in self.nameplate_factors.items())
            + ")"
            if self.nameplate_factors
            else ""
        )
        self.log.info(f"tuned from {CONFIG_TOPIC}{scaled}: {self.describe_gains()}")

    def declare_parameters(self, node: Any) -> dict[str, Any]:
        """Declare the node's ROS parameters (read-only, with their ranges) and return their
        values: the node's table of control/parameters.py (a subclass with a table of its own,
        as the auto-driller, overrides this)."""
        from rclpy.parameter import Parameter

        params: dict[str, Any] = {}
        for spec in NODE_PARAMETERS[self.NODE_NAME]:
            default = Parameter.Type.STRING_ARRAY if spec.is_list else float(spec.default)
            value = node.declare_parameter(spec.name, default, _descriptor(spec)).value
            if spec.is_list:
                params[spec.name] = list(value or [])
            else:
                params[spec.name] = float(value)
        return params

    def build_law(self, config: dict) -> SampledController:
        """The control law tuned from the resolved configuration mapping."""
        raise NotImplementedError

    def describe_gains(self) -> str:
        """One line: the gains in use."""
        assert self.law is not None
        gains = getattr(self.law, "gains", None)
        if gains is None:
            return ""
        return ", ".join(
            f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
            for k, v in vars(gains).items()
        )

    # sampling --------------------------------------------------------------------------------

    def _offer_initial(self) -> None:
        if self.law is None or self.samples > 0 or self.pub.get_subscription_count() == 0:
            return
        now = time.monotonic()
        if (
            self._offered_at is not None
            and now - self._offered_at < self.params["initial_command_period_s"]
        ):
            return
        self._offered_at = now
        command = self.law.initial_command()
        self._publish(command[self.COMMAND_KEY])

    def _throttled(self, key: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last_log.get(key, -math.inf) >= LOG_THROTTLE_S:
            self._last_log[key] = now
            self.log.warning(text + f" ({self.rejected} rejected so far)")

    @staticmethod
    def _stamp_ns(msg: Any) -> int:
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def _on_joints(self, msg: Any) -> None:
        try:
            names = list(msg.name)
            part = {}
            for key in self._joint_keys:
                joint, field = JOINT_FIELDS[key]
                part[key] = float(getattr(msg, field)[names.index(joint)])
        except (ValueError, IndexError) as exc:
            self.rejected += 1
            self._throttled("msg", f"joint_states rejected: {exc}")
            return
        self._joints[self._stamp_ns(msg)] = part
        self._match(self._stamp_ns(msg))

    def _on_motion(self, msg: Any) -> None:
        part = {key: _field(msg, MOTION_FIELDS[key]) for key in self._motion_keys}
        self._motion[self._stamp_ns(msg)] = part
        self._match(self._stamp_ns(msg))

    def _match(self, stamp_ns: int) -> None:
        """Run the law once every part of the sample of ``stamp_ns`` is in; drop older ones."""
        stores = [self._joints] + ([self._motion] if self._motion_keys else [])
        if all(stamp_ns in store for store in stores):
            m: dict[str, float] = {}
            for store in stores:
                m.update(store.pop(stamp_ns))
                for old in [s for s in store if s < stamp_ns]:
                    del store[old]
            self.sample(stamp_ns, m)
        for store in stores:  # bound the buffers (a part never matched)
            while len(store) > 50:
                del store[min(store)]

    def sample(self, stamp_ns: int, measurements: dict[str, float]) -> None:
        """One sample of the plant: check its age, run the law, publish the command."""
        if self.law is None:
            self._throttled("config", f"sample ignored: no {CONFIG_TOPIC} received yet")
            return
        t_s = stamp_ns * 1e-9
        now_s = self.node.get_clock().now().nanoseconds * 1e-9
        if now_s - t_s > self.params["max_sample_age_s"]:
            self.rejected += 1
            self._throttled(
                "stale",
                f"stale sample rejected: stamp {t_s:.3f} s is {now_s - t_s:.3f} s old "
                f"(max_sample_age_s {self.params['max_sample_age_s']:g}; use_sim_time?)",
            )
            return
        before = self.law.rejected
        command = self.law.update(t_s, measurements)
        if self.law.rejected != before:
            self.rejected += 1
            self._throttled("law", f"sample rejected: {self.law.last_reject_reason}")
            return
        self.samples += 1
        self._publish(command[self.COMMAND_KEY])

    def _publish(self, value: float) -> None:
        self.pub.publish(self._Float64(data=float(value)))
        self.commands += 1


class SoftTorqueNode(ControllerNode):
    """``softtorque_node``: torsional impedance control of the top drive (control/softtorque.py).

    In: ``joint_states`` (top_drive velocity = top-drive speed, effort = surface torque).
    Out: ``rotary_speed_cmd`` (rad/s).
    """

    NODE_NAME = "softtorque_node"
    LAW = SoftTorque
    COMMAND_TOPIC = "rotary_speed_cmd"
    COMMAND_KEY = "rotary_speed_cmd_rad_s"

    def build_law(self, config: dict) -> SoftTorque:
        law = SOFTTORQUE.build(config, _law_values(SOFTTORQUE, self.params))
        assert isinstance(law, SoftTorque)
        return law


class AhcNode(ControllerNode):
    """``ahc_node``: active heave compensation (control/ahc.py).

    In: ``platform/motion`` (MRU: pose z = heave, twist linear z = heave rate) and
    ``joint_states`` (compensator position = stroke, effort = hook load) of the same stamp.
    Out: ``compensator/force_cmd`` (N, up positive).
    """

    NODE_NAME = "ahc_node"
    LAW = ActiveHeaveCompensation
    COMMAND_TOPIC = "compensator/force_cmd"
    COMMAND_KEY = "compensator_force_cmd_n"

    def build_law(self, config: dict) -> ActiveHeaveCompensation:
        law = AHC.build(config, _law_values(AHC, self.params))
        assert isinstance(law, ActiveHeaveCompensation)
        return law


def _main(cls: type[ControllerNode], args: list[str] | None) -> int:
    """Run a controller node until SIGINT or a fatal configuration; the exit code (0, or 2
    for a bad parameter or a configuration it cannot tune from, with one error line)."""
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from drillstring_sim.node.param_args import unknown_parameters

    argv = sys.argv if args is None else args
    try:
        rclpy.init(args=argv)
    except RCLError as exc:
        print(f"{cls.NODE_NAME}: error: cannot start ROS: {exc}".splitlines()[0], file=sys.stderr)
        return EXIT_BAD_PARAMETERS
    node = None
    code = 0
    try:
        # simulation time by default: the samples are stamped with the simulator's time base
        node = Node(
            cls.NODE_NAME,
            parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)],
            allow_undeclared_parameters=False,
        )
        try:
            adapter = cls(node)
        except (InvalidParameterValueException, InvalidParameterTypeException, ValueError) as exc:
            print(f"{cls.NODE_NAME}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
            return EXIT_BAD_PARAMETERS
        named, wildcard = unknown_parameters(node, list(argv))
        if named:
            known = ", ".join(p.name for p in NODE_PARAMETERS[cls.NODE_NAME])
            print(
                f"{cls.NODE_NAME}: error: unknown parameter(s) {', '.join(named)}; known: {known}",
                file=sys.stderr,
            )
            return EXIT_BAD_PARAMETERS
        if wildcard:
            node.get_logger().info(
                "ignored parameter(s) of a wildcard params-file section that this node does "
                f"not have: {', '.join(wildcard)}"
            )
        stop = Future()
        adapter.on_fatal = lambda: stop.set_result(True)
        node.get_logger().info(
            f"waiting for {CONFIG_TOPIC}; publishing {node.resolve_topic_name(cls.COMMAND_TOPIC)}"
        )
        rclpy.spin_until_future_complete(node, stop)
        if adapter.fatal is not None:
            print(f"{cls.NODE_NAME}: error: {adapter.fatal}", file=sys.stderr)
            code = EXIT_BAD_PARAMETERS
        del adapter
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


def softtorque_main(args: list[str] | None = None) -> int:
    """Console script ``softtorque_node``."""
    return _main(SoftTorqueNode, args)


def ahc_main(args: list[str] | None = None) -> int:
    """Console script ``ahc_node``."""
    return _main(AhcNode, args)


MAINS: dict[str, Callable[[list[str] | None], int]] = {
    "softtorque_node": softtorque_main,
    "ahc_node": ahc_main,
}

if __name__ == "__main__":  # python -m drillstring_sim.node.controllers NAME [--ros-args ...]
    sys.exit(MAINS[sys.argv[1]](sys.argv[1:]) if len(sys.argv) > 1 and sys.argv[1] in MAINS else 2)
