"""``autodriller_node``: the ROS 2 adapter of the auto-driller (control/autodriller.py).

In: ``joint_states`` (``block``: position = block height, velocity = block velocity, effort =
hook load; ``top_drive``: velocity = top-drive speed, effort = surface torque), one sample per
message. Out: ``drawworks/block_velocity_cmd`` (std_msgs/Float64, m/s, up positive), one
command per sample. Tuned from the latched ``/sim/config`` (the string, the compensator's gas
spring, the heave period, the bit radius, the drawworks' limits), as the other controllers
(:mod:`.controllers`); docs/controllers.md.

Parameters: the set-points (``wob_setpoint_n``, ``rop_max_m_s``, ``torque_max_nm``: writable
while running, a driller's knobs), a WOB schedule (``wob_schedule_t_s``, ``wob_schedule_n``),
the tuning, the tare procedure and the drill-off test (read-only). An unknown parameter given to
the node is refused (one line, exit code 2), as sim_node does; so are parameters the plant
cannot follow (a feed ceiling above the drawworks' speed limit in ``/sim/config``): the node
then exits with code 2 once it has the configuration.
"""

from __future__ import annotations

import math
import sys
from typing import Any, ClassVar

from drillstring_sim.control.autodriller import (
    AutoDriller,
    Procedure,
    Setpoints,
    schedule_from_lists,
)
from drillstring_sim.node.controllers import (
    CONFIG_TOPIC,
    JOINT_STATES_TOPIC,
    ControllerNode,
    _joint,
)

__all__ = ["AutoDrillerNode", "main"]

NODE_NAME = "autodriller_node"
EXIT_BAD_PARAMETERS = 2


class AutoDrillerNode(ControllerNode):
    """``autodriller_node``: WOB / ROP / torque auto-driller on the drawworks."""

    NODE_NAME = NODE_NAME
    COMMAND_TOPIC = "drawworks/block_velocity_cmd"
    COMMAND_KEY = "block_velocity_cmd_m_s"
    WRITABLE: ClassVar[frozenset[str]] = frozenset(
        {"wob_setpoint_n", "rop_max_m_s", "torque_max_nm"}
    )
    PARAMETERS: ClassVar[dict[str, tuple[float, float, float, str]]] = {
        # set-points (writable)
        "wob_setpoint_n": (
            -1.0,
            -1.0,
            1.0e7,
            "WOB set-point (N); < 0: the config's bit_rock.wob_static_n (ignored with a schedule)",
        ),
        "rop_max_m_s": (0.0, 0.0, 1.0, "ROP mode ceiling (m/s, block feed rate); 0: off"),
        "torque_max_nm": (0.0, 0.0, 1.0e6, "torque mode ceiling (surface, N m); 0: off"),
        # tuning
        "bandwidth_periods": (
            10.0,
            2.0,
            1000.0,
            "WOB loop natural period in averaging windows (w_n = 2 pi / (n T_avg))",
        ),
        "damping_ratio": (1.0, 0.3, 5.0, "WOB loop damping ratio zeta"),
        "setpoint_weight": (0.5, 0.0, 1.0, "set-point weight b of the proportional terms"),
        "compensator_stiffness_factor": (
            1.0,
            0.1,
            100.0,
            "compensator stiffness the loop sees over the gas spring k_T (AHC on: 1 + its "
            "position_stiffness_factor)",
        ),
        "feed_velocity_max_m_s": (0.1, 1e-4, 10.0, "feed-velocity ceiling (m/s, down)"),
        "hoist_velocity_max_m_s": (
            0.1,
            0.0,
            10.0,
            "the most a mode may hoist while drilling (m/s, up)",
        ),
        "acceleration_max_m_s2": (0.05, 1e-4, 10.0, "block velocity command rate limit"),
        "end_margin_m": (0.25, 0.0, 10.0, "the block stops this far inside its travel range"),
        # tare procedure and drill-off test
        "pickup_velocity_m_s": (0.1, 1e-3, 10.0, "hoisting off bottom (and approach) speed"),
        "pickup_clearance_m": (0.5, 0.0, 10.0, "further hoist once off bottom (m)"),
        "offbottom_slope_fraction": (
            0.1,
            0.01,
            0.9,
            "off bottom: hook-load rise per metre below this fraction of k_h",
        ),
        "settle_s": (0.0, 0.0, 3600.0, "hold before the tare (s); 0: one averaging window"),
        "tare_s": (0.0, 0.0, 3600.0, "tare averaging time (s); 0: two averaging windows"),
        "tag_velocity_m_s": (0.02, 1e-4, 1.0, "set-down speed for the last of the way (m/s)"),
        "tag_clearance_m": (1.0, 0.0, 30.0, "slow down this far above the lift-off point (m)"),
        "tag_wob_n": (5000.0, 1.0, 1.0e6, "bottom found: surface WOB above this (N)"),
        "drilloff_start_s": (
            -1.0,
            -1.0,
            1.0e7,
            "drill-off test: lock the block at (sim s); < 0 off",
        ),
        "drilloff_duration_s": (0.0, 0.0, 1.0e6, "drill-off test: how long the block is locked"),
    }
    ARRAYS: ClassVar[dict[str, str]] = {
        "wob_schedule_t_s": "WOB schedule: sim times (s) of the set-points; empty: none",
        "wob_schedule_n": "WOB schedule: the set-points (N), paired with wob_schedule_t_s",
    }
    BOOLS: ClassVar[dict[str, tuple[bool, str]]] = {
        "skip_tare": (False, "start drilling at once with the first hook load as the tare"),
    }

    def __init__(self, node: Any) -> None:
        from rcl_interfaces.msg import ParameterDescriptor, ParameterType
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import JointState

        super().__init__(node)
        self.arrays: dict[str, list[float]] = {}
        for name, text in self.ARRAYS.items():
            value = node.declare_parameter(
                name,
                Parameter.Type.DOUBLE_ARRAY,
                ParameterDescriptor(
                    description=text,
                    read_only=True,
                    type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                ),
            ).value
            self.arrays[name] = [float(x) for x in (value or [])]
        self.bools: dict[str, bool] = {}
        for name, (default, text) in self.BOOLS.items():
            self.bools[name] = bool(
                node.declare_parameter(
                    name, default, ParameterDescriptor(description=text, read_only=True)
                ).value
            )
        self.fatal: str | None = None
        self._config: dict | None = None
        self._logged = 0
        node.add_on_set_parameters_callback(self._on_set_parameters)
        self.sub = node.create_subscription(
            JointState, JOINT_STATES_TOPIC, self._on_joints, self.sensor_qos
        )

    # the law from the configuration ----------------------------------------------------------

    def _setpoints(self, config: dict, values: dict[str, float]) -> Setpoints:
        default = values["wob_setpoint_n"]
        if default < 0.0:
            default = float(config["bit_rock"]["wob_static_n"])
        schedule = schedule_from_lists(
            self.arrays["wob_schedule_t_s"], self.arrays["wob_schedule_n"], default
        )
        return Setpoints(
            schedule,
            rop_max_m_s=values["rop_max_m_s"] or None,
            torque_max_nm=values["torque_max_nm"] or None,
        )

    def build_law(self, config: dict) -> AutoDriller:
        p = self.params
        procedure = Procedure(
            pickup_velocity_m_s=p["pickup_velocity_m_s"],
            pickup_clearance_m=p["pickup_clearance_m"],
            offbottom_slope_fraction=p["offbottom_slope_fraction"],
            settle_s=p["settle_s"],
            tare_s=p["tare_s"],
            tag_velocity_m_s=p["tag_velocity_m_s"],
            tag_clearance_m=p["tag_clearance_m"],
            tag_wob_n=p["tag_wob_n"],
            skip_tare=self.bools["skip_tare"],
            drilloff_start_s=None if p["drilloff_start_s"] < 0.0 else p["drilloff_start_s"],
            drilloff_duration_s=p["drilloff_duration_s"],
        )
        self._config = config
        try:
            return AutoDriller.from_config(
                config,
                self._setpoints(config, p),
                procedure,
                bandwidth_periods=p["bandwidth_periods"],
                damping_ratio=p["damping_ratio"],
                setpoint_weight=p["setpoint_weight"],
                compensator_stiffness_factor=p["compensator_stiffness_factor"],
                feed_velocity_max_m_s=p["feed_velocity_max_m_s"],
                hoist_velocity_max_m_s=p["hoist_velocity_max_m_s"],
                acceleration_max_m_s2=p["acceleration_max_m_s2"],
                end_margin_m=p["end_margin_m"],
            )
        except ValueError as exc:
            # parameters the plant cannot follow: say so once and end the node (exit 2)
            self.fatal = f"parameters do not fit the plant in {CONFIG_TOPIC}: {exc}"
            raise

    def _on_set_parameters(self, params: list[Any]) -> Any:
        from rcl_interfaces.msg import SetParametersResult

        changed = dict(self.params)
        for param in params:
            if param.name not in self.WRITABLE:
                continue
            value = param.value
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return SetParametersResult(successful=False, reason=f"{param.name}: not a number")
            if not math.isfinite(value):
                return SetParametersResult(successful=False, reason=f"{param.name}: not finite")
            changed[param.name] = float(value)
        if self.law is not None and self._config is not None:
            try:
                setpoints = self._setpoints(self._config, changed)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            assert isinstance(self.law, AutoDriller)
            self.law.set_setpoints(setpoints)
            self.log.info(f"set-points: {setpoints}")
        self.params.update({k: changed[k] for k in self.WRITABLE})
        return SetParametersResult(successful=True)

    # samples ---------------------------------------------------------------------------------

    def _on_joints(self, msg: Any) -> None:
        try:
            b = _joint(msg, "block")
            d = _joint(msg, "top_drive")
            m = {
                "hook_load_n": float(msg.effort[b]),
                "block_position_m": float(msg.position[b]),
                "block_velocity_m_s": float(msg.velocity[b]),
                "surface_torque_nm": float(msg.effort[d]),
                "top_drive_speed_rad_s": float(msg.velocity[d]),
            }
        except (KeyError, IndexError) as exc:
            self.rejected += 1
            self._throttled("msg", f"joint_states rejected: {exc}")
            return
        self.sample(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, m)
        law = self.law
        if isinstance(law, AutoDriller) and len(law.events) > self._logged:
            # one log line per procedure step (pick-up, tare, tag, drilling, drill-off, end)
            for t_s, text in law.events[self._logged :]:
                self.log.info(f"t = {t_s:.2f} s: {text}")
            self._logged = len(law.events)


def unknown_parameters(node: Any, argv: list[str]) -> list[str]:
    """Parameters given to this node by name (``-p``, its params-file section) that it does
    not declare; those of wildcard sections are ignored, as sim_node does."""
    from drillstring_sim.node.sim_node import addressed_parameter_names

    overrides = list(getattr(node, "_parameter_overrides", {}))
    unknown = sorted(n for n in overrides if not node.has_parameter(n))
    addressed = addressed_parameter_names(argv, node.get_name(), node.get_fully_qualified_name())
    return [n for n in unknown if n in addressed]


def main(args: list[str] | None = None) -> int:
    """Console script ``autodriller_node``. Exit codes: 0 normal end, 2 bad parameters."""
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.exceptions import (
        InvalidParameterTypeException,
        InvalidParameterValueException,
        ParameterException,
    )
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    argv = sys.argv if args is None else args
    try:
        rclpy.init(args=argv)
    except RCLError as exc:
        print(f"{NODE_NAME}: error: cannot start ROS: {exc}".splitlines()[0], file=sys.stderr)
        return EXIT_BAD_PARAMETERS
    node = None
    try:
        node = Node(
            NODE_NAME,
            parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)],
            allow_undeclared_parameters=False,
        )
        try:
            adapter = AutoDrillerNode(node)
        except (
            InvalidParameterTypeException,
            InvalidParameterValueException,
            ParameterException,
        ) as exc:
            print(f"{NODE_NAME}: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return EXIT_BAD_PARAMETERS
        unknown = unknown_parameters(node, argv)
        if unknown:
            known = ", ".join(
                [
                    *adapter.PARAMETERS,
                    *adapter.ARRAYS,
                    *adapter.BOOLS,
                    "max_sample_age_s",
                    "initial_command_period_s",
                    "use_sim_time",
                ]
            )
            print(
                f"{NODE_NAME}: error: unknown parameter(s) {', '.join(unknown)}; known: {known}",
                file=sys.stderr,
            )
            return EXIT_BAD_PARAMETERS
        node.get_logger().info(
            f"waiting for {CONFIG_TOPIC}; publishing "
            f"{node.resolve_topic_name(adapter.COMMAND_TOPIC)}"
        )
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and adapter.fatal is None:
            executor.spin_once(timeout_sec=0.1)
        if adapter.fatal is not None:
            print(f"{NODE_NAME}: error: {adapter.fatal}", file=sys.stderr)
            return EXIT_BAD_PARAMETERS
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
