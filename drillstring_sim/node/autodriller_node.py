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
    ARRAY_PARAMETERS,
    BOOL_PARAMETERS,
    PARAMETERS,
    WRITABLE_PARAMETERS,
    AutoDriller,
    Setpoints,
    from_parameters,
    setpoints_from_parameters,
)
from drillstring_sim.control.parameters import COMMON
from drillstring_sim.node.controllers import CONFIG_TOPIC, ControllerNode, _descriptor

__all__ = ["AutoDrillerNode", "main"]

NODE_NAME = "autodriller_node"
EXIT_BAD_PARAMETERS = 2


class AutoDrillerNode(ControllerNode):
    """``autodriller_node``: WOB / ROP / torque auto-driller on the drawworks."""

    NODE_NAME = NODE_NAME
    LAW = AutoDriller
    COMMAND_TOPIC = "drawworks/block_velocity_cmd"
    COMMAND_KEY = "block_velocity_cmd_m_s"
    WRITABLE: ClassVar[frozenset[str]] = WRITABLE_PARAMETERS
    PARAMETERS: ClassVar[dict[str, tuple[float, float, float, str]]] = PARAMETERS
    ARRAYS: ClassVar[dict[str, str]] = ARRAY_PARAMETERS
    BOOLS: ClassVar[dict[str, tuple[bool, str]]] = BOOL_PARAMETERS

    def __init__(self, node: Any) -> None:
        from rcl_interfaces.msg import ParameterDescriptor, ParameterType
        from rclpy.parameter import Parameter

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
        self._config: dict | None = None
        self._logged = 0
        node.add_on_set_parameters_callback(self._on_set_parameters)

    def declare_parameters(self, node: Any) -> dict[str, Any]:
        """The law's numeric parameters (the set-points writable, the rest read-only) and the
        node's common ones (sample age, initial command period, nameplate factors)."""
        from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
        from rclpy.parameter import Parameter

        params: dict[str, Any] = {}
        for name, (default, low, high, text) in self.PARAMETERS.items():
            desc = ParameterDescriptor(
                description=text,
                read_only=name not in self.WRITABLE,
                floating_point_range=[FloatingPointRange(from_value=low, to_value=high, step=0.0)],
            )
            params[name] = float(node.declare_parameter(name, float(default), desc).value)
        for spec in COMMON:
            default = Parameter.Type.STRING_ARRAY if spec.is_list else float(spec.default)
            value = node.declare_parameter(spec.name, default, _descriptor(spec)).value
            params[spec.name] = list(value or []) if spec.is_list else float(value)
        return params

    # the law from the configuration ----------------------------------------------------------

    def _values(self) -> dict[str, Any]:
        return {**self.params, **self.arrays, **self.bools}

    def _setpoints(self, config: dict, values: dict[str, Any]) -> Setpoints:
        return setpoints_from_parameters(config, values)

    def build_law(self, config: dict) -> AutoDriller:
        self._config = config
        values = {k: v for k, v in self._values().items() if k in self.known_names()}
        try:
            return from_parameters(config, values)
        except ValueError as exc:
            # parameters the plant cannot follow: the base class says so once and ends the
            # node (exit 2)
            raise ValueError(f"the parameters do not fit the plant: {exc}") from None

    @classmethod
    def known_names(cls) -> set[str]:
        """The law's parameters (not the node's own: sample age, initial command period)."""
        return {*cls.PARAMETERS, *cls.ARRAYS, *cls.BOOLS}

    def _on_set_parameters(self, params: list[Any]) -> Any:
        from rcl_interfaces.msg import SetParametersResult

        changed = self._values()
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

    def sample(self, stamp_ns: int, measurements: dict[str, float]) -> None:
        """One sample (the base class's), then one log line per procedure step of the law
        (pick-up, tare, tag, drilling, drill-off, end)."""
        super().sample(stamp_ns, measurements)
        law = self.law
        if isinstance(law, AutoDriller) and len(law.events) > self._logged:
            for t_s, text in law.events[self._logged :]:
                self.log.info(f"t = {t_s:.2f} s: {text}")
            self._logged = len(law.events)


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

    from drillstring_sim.node.param_args import unknown_parameters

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
        unknown, wildcard = unknown_parameters(node, list(argv))
        if unknown:
            known = ", ".join(
                [
                    *adapter.PARAMETERS,
                    *adapter.ARRAYS,
                    *adapter.BOOLS,
                    *(p.name for p in COMMON),
                    "use_sim_time",
                ]
            )
            print(
                f"{NODE_NAME}: error: unknown parameter(s) {', '.join(unknown)}; known: {known}",
                file=sys.stderr,
            )
            return EXIT_BAD_PARAMETERS
        if wildcard:
            node.get_logger().info(
                "ignored parameter(s) of a wildcard params-file section that this node does "
                f"not have: {', '.join(wildcard)}"
            )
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
