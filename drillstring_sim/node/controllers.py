"""ROS 2 adapters of the reference control laws: ``softtorque_node`` and ``ahc_node``.

Thin adapters over :mod:`drillstring_sim.control` (docs/controllers.md):

- the law is tuned automatically from the latched ``/sim/config`` of the simulator (the string's
  geometry, the compensator's nameplate, the sea state's heave period); the node does nothing
  until it has that configuration, then logs the gains it derived;
- every sample is one stamped message set of one output period: ``joint_states`` (top-drive
  speed, surface torque, stroke, hook load) and, for the AHC, ``platform/motion`` (MRU heave and
  heave rate) with the same stamp. The law's time is the header stamp, i.e. simulation time;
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
(sim_node subscribes its inputs best effort).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import Any, ClassVar

import yaml

from drillstring_sim.control import ActiveHeaveCompensation, SampledController, SoftTorque

__all__ = ["AhcNode", "ControllerNode", "SoftTorqueNode", "ahc_main", "softtorque_main"]

CONFIG_TOPIC = "/sim/config"
JOINT_STATES_TOPIC = "joint_states"
MOTION_TOPIC = "platform/motion"  # node/motion.py
LOG_THROTTLE_S = 5.0


def _float_descriptor(description: str, low: float, high: float, read_only: bool = True) -> Any:
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor

    return ParameterDescriptor(
        description=description,
        read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high, step=0.0)],
    )


def _joint(msg: Any, name: str) -> int:
    try:
        return list(msg.name).index(name)
    except ValueError:
        raise KeyError(f"joint_states has no joint {name!r}") from None


class ControllerNode:
    """Common plumbing of a controller node: config, sampling, staleness, the command.

    Subclasses set ``COMMAND_TOPIC``, ``PARAMETERS`` (name -> (default, low, high,
    description)) and implement :meth:`build_law` and :meth:`command_value`, and call
    :meth:`sample` with ``(stamp_ns, measurements)``.
    """

    NODE_NAME = ""
    COMMAND_TOPIC = ""
    COMMAND_KEY = ""
    PARAMETERS: ClassVar[dict[str, tuple[float, float, float, str]]] = {}
    #: parameters that may be set while the node runs (the others are read-only)
    WRITABLE: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, node: Any) -> None:
        from rclpy.clock import Clock, ClockType
        from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
        from std_msgs.msg import Float64, String

        self.node = node
        self.log = node.get_logger()
        self._Float64 = Float64
        self.params: dict[str, float] = {}
        for name, (default, low, high, text) in self.PARAMETERS.items():
            value = node.declare_parameter(
                name,
                float(default),
                _float_descriptor(text, low, high, read_only=name not in self.WRITABLE),
            ).value
            self.params[name] = float(value)
        self.params["max_sample_age_s"] = float(
            node.declare_parameter(
                "max_sample_age_s",
                1.0,
                _float_descriptor(
                    "reject a sample older than this on the node's clock (s)", 1e-3, 3600.0
                ),
            ).value
        )
        self.params["initial_command_period_s"] = float(
            node.declare_parameter(
                "initial_command_period_s",
                1.0,
                _float_descriptor(
                    "offer the initial command this often (wall s) until the first sample",
                    0.05,
                    60.0,
                ),
            ).value
        )
        self.law: SampledController | None = None
        self.samples = 0
        self.commands = 0
        self.rejected = 0
        self._last_log: dict[str, float] = {}
        self.pub = node.create_publisher(Float64, self.COMMAND_TOPIC, qos_profile_sensor_data)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.config_sub = node.create_subscription(String, CONFIG_TOPIC, self._on_config, latched)
        self.sensor_qos = qos_profile_sensor_data
        # wall-clock timer: with use_sim_time the ROS clock stands still until /clock runs
        self._initial_timer = node.create_timer(
            0.05, self._offer_initial, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self._offered_at: float | None = None

    # configuration ---------------------------------------------------------------------------

    def _on_config(self, msg: Any) -> None:
        if self.law is not None:
            return
        try:
            session = yaml.safe_load(msg.data)
            config = session["config"]
            self.law = self.build_law(config)
        except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
            self.log.error(f"cannot tune from {CONFIG_TOPIC}: {exc}")
            return
        self.log.info(f"tuned from {CONFIG_TOPIC}: {self.describe_gains()}")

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
    COMMAND_TOPIC = "rotary_speed_cmd"
    COMMAND_KEY = "rotary_speed_cmd_rad_s"
    PARAMETERS: ClassVar[dict[str, tuple[float, float, float, str]]] = {
        "speed_setpoint_rad_s": (
            -1.0,
            -1.0,
            25.0,
            "top-drive speed set-point (rad/s); < 0: the config's top_drive.rotary_speed_rad_s",
        ),
        "impedance_factor": (
            1.0,
            0.1,
            20.0,
            "Z / zeta: top-drive impedance over the string's characteristic impedance",
        ),
        "mean_periods": (
            1.0,
            0.1,
            20.0,
            "surface-torque mean time constant, in first torsional mode periods",
        ),
        "tracking_periods": (
            10.0,
            0.5,
            1000.0,
            "set-point tracking integral time, in torque-mean time constants",
        ),
        "speed_max_rad_s": (25.0, 0.1, 25.0, "top-drive speed command limit (rad/s)"),
        "accel_max_rad_s2": (50.0, 0.1, 1000.0, "top-drive acceleration limit (rad/s^2)"),
    }

    def __init__(self, node: Any) -> None:
        from sensor_msgs.msg import JointState

        super().__init__(node)
        self.sub = node.create_subscription(
            JointState, JOINT_STATES_TOPIC, self._on_joints, self.sensor_qos
        )

    def build_law(self, config: dict) -> SoftTorque:
        p = self.params
        setpoint = p["speed_setpoint_rad_s"]
        return SoftTorque.from_config(
            config,
            None if setpoint < 0.0 else setpoint,
            impedance_factor=p["impedance_factor"],
            mean_periods=p["mean_periods"],
            tracking_periods=p["tracking_periods"],
            speed_max_rad_s=p["speed_max_rad_s"],
            accel_max_rad_s2=p["accel_max_rad_s2"],
        )

    def _on_joints(self, msg: Any) -> None:
        try:
            i = _joint(msg, "top_drive")
            m = {
                "top_drive_speed_rad_s": float(msg.velocity[i]),
                "surface_torque_nm": float(msg.effort[i]),
            }
        except (KeyError, IndexError) as exc:
            self.rejected += 1
            self._throttled("msg", f"joint_states rejected: {exc}")
            return
        self.sample(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, m)


class AhcNode(ControllerNode):
    """``ahc_node``: active heave compensation (control/ahc.py).

    In: ``platform/motion`` (MRU: pose z = heave, twist linear z = heave rate) and
    ``joint_states`` (compensator position = stroke, effort = hook load) of the same stamp.
    Out: ``compensator/force_cmd`` (N, up positive).
    """

    NODE_NAME = "ahc_node"
    COMMAND_TOPIC = "compensator/force_cmd"
    COMMAND_KEY = "compensator_force_cmd_n"
    PARAMETERS: ClassVar[dict[str, tuple[float, float, float, str]]] = {
        "feedforward_gain": (1.0, 0.0, 2.0, "g_ff: 1 cancels the heave-induced passive force"),
        "position_stiffness_factor": (
            1.0,
            0.0,
            100.0,
            "earth-frame position stiffness over the gas-spring stiffness k_T",
        ),
        "integral_periods": (5.0, 0.1, 1000.0, "position integral time, in heave periods"),
        "force_max_n": (5.0e5, 1.0, 5.0e5, "active force limit (N)"),
        "force_rate_max_n_s": (5.0e5, 1.0, 1.0e8, "active force rate limit (N/s)"),
        "stroke_margin_m": (0.25, 0.0, 10.0, "guard engages this close to a stroke limit (m)"),
        "guard_factor": (3.0, 0.0, 100.0, "stroke guard stiffness over k_T"),
        "hook_load_max_n": (0.0, 0.0, 1.0e8, "hook-load limit (N); 0: none"),
    }

    def __init__(self, node: Any) -> None:
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState

        super().__init__(node)
        self._joints: dict[int, dict[str, float]] = {}
        self._motion: dict[int, dict[str, float]] = {}
        self.subs = [
            node.create_subscription(
                JointState, JOINT_STATES_TOPIC, self._on_joints, self.sensor_qos
            ),
            node.create_subscription(Odometry, MOTION_TOPIC, self._on_motion, self.sensor_qos),
        ]

    def build_law(self, config: dict) -> ActiveHeaveCompensation:
        p = self.params
        return ActiveHeaveCompensation.from_config(
            config,
            feedforward_gain=p["feedforward_gain"],
            position_stiffness_factor=p["position_stiffness_factor"],
            integral_periods=p["integral_periods"],
            force_max_n=p["force_max_n"],
            force_rate_max_n_s=p["force_rate_max_n_s"],
            stroke_margin_m=p["stroke_margin_m"],
            guard_factor=p["guard_factor"],
            hook_load_max_n=p["hook_load_max_n"] or None,
        )

    @staticmethod
    def _stamp_ns(msg: Any) -> int:
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def _on_joints(self, msg: Any) -> None:
        try:
            i = _joint(msg, "compensator")
            part = {"stroke_m": float(msg.position[i]), "hook_load_n": float(msg.effort[i])}
        except (KeyError, IndexError) as exc:
            self.rejected += 1
            self._throttled("msg", f"joint_states rejected: {exc}")
            return
        self._joints[self._stamp_ns(msg)] = part
        self._match(self._stamp_ns(msg))

    def _on_motion(self, msg: Any) -> None:
        part = {
            "heave_m": float(msg.pose.pose.position.z),
            "heave_velocity_m_s": float(msg.twist.twist.linear.z),
        }
        self._motion[self._stamp_ns(msg)] = part
        self._match(self._stamp_ns(msg))

    def _match(self, stamp_ns: int) -> None:
        """Run the law once both halves of the sample of ``stamp_ns`` are in; drop older ones."""
        if stamp_ns in self._joints and stamp_ns in self._motion:
            m = {**self._joints.pop(stamp_ns), **self._motion.pop(stamp_ns)}
            for store in (self._joints, self._motion):
                for old in [s for s in store if s < stamp_ns]:
                    del store[old]
            self.sample(stamp_ns, m)
        for store in (self._joints, self._motion):  # bound the buffers (a half never matched)
            while len(store) > 50:
                del store[min(store)]


def _main(cls: type[ControllerNode], args: list[str] | None) -> int:
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    argv = sys.argv if args is None else args
    try:
        rclpy.init(args=argv)
    except RCLError as exc:
        print(f"{cls.NODE_NAME}: error: cannot start ROS: {exc}".splitlines()[0], file=sys.stderr)
        return 2
    node = None
    try:
        # simulation time by default: the samples are stamped with the simulator's time base
        node = Node(
            cls.NODE_NAME,
            parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)],
            allow_undeclared_parameters=False,
        )
        adapter = cls(node)
        node.get_logger().info(
            f"waiting for {CONFIG_TOPIC}; publishing {node.resolve_topic_name(cls.COMMAND_TOPIC)}"
        )
        rclpy.spin(node)
        del adapter
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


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
