"""``sim_node`` as a ROS 2 lifecycle (managed) node, driven by ``ros2 lifecycle``.

The node starts configured and active at once (a plain ``ros2 run`` or launch runs without a
lifecycle manager); a manager or ``ros2 lifecycle set /sim_node <transition>`` then drives it:

| transition | what the simulator does |
|---|---|
| configure | build the model and the ROS interface (first time; after a cleanup: nothing to do) |
| activate | step (start the stepping thread, or resume) |
| deactivate | pause (``~/pause`` true: nothing is stepped; ``~/step`` still works) |
| cleanup | reset the model to its initial state (marker on sim/events) |
| shutdown | stop: finalise the bag, exit 0 |

All the work is :class:`~drillstring_sim.node.sim_node.SimNode`'s; this module only maps the
transitions onto it. A transition the current state does not have is refused (``success:
false``), by label or by id: rclpy's own service raised on an unknown id (``Transition is not
registered``), which ended the node - a lifecycle manager that sends ``activate`` by id to an
active node must get a refusal, not a dead simulator. Every transition requested through the
service and every parameter set (``ros2 param set``, the parameter services) is counted on
/diagnostics (``drillstring_sim: requests``), the refused ones also logged once with counts.

The SimNode is made by the ``create`` function start-up hands in
(:func:`drillstring_sim.node.startup.create`), so this module does not import start-up.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable
from typing import Any

from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from drillstring_sim.node.errors import SolverFailure, StartupError, one_line


class SimLifecycleNode(LifecycleNode):
    """The rclpy lifecycle node hosting a SimNode.

    ``create(node, argv) -> SimNode`` builds the SimNode on configure. ``startup_error`` holds
    (exit code, message) when configure failed: bad parameters or config (2), a model that
    cannot be built (1), or (0, "") when a stop signal came before recording started.
    """

    def __init__(
        self, node_name: str, argv: list[str], create: Callable[[Any, list[str]], Any]
    ) -> None:
        super().__init__(node_name)
        self._argv = argv
        self._create = create
        self.sim_node: Any = None
        self.startup_error: tuple[int, str] | None = None
        service = getattr(self, "_service_change_state", None)
        if service is not None:  # rclpy's change_state service, guarded and counted
            service.callback = self._guarded_change_state(service.callback)

    def _record(self, name: str, ok: bool, reason: str = "") -> None:
        """Count a request on the SimNode's /diagnostics (nothing is served before it
        exists: the executor starts after configure)."""
        if self.sim_node is not None:
            self.sim_node.health.requests.record(name, ok, reason)

    def _state_label(self) -> str:
        try:
            return str(self._state_machine.current_state[1])
        except Exception:  # a state machine already finalised
            return "?"

    def _guarded_change_state(self, upstream: Callable[[Any, Any], Any]) -> Callable:
        def change_state(request: Any, response: Any) -> Any:
            state = self._state_label()
            asked = request.transition.label or f"id {request.transition.id}"
            why = "refused"
            try:
                response = upstream(request, response)
            except RCLError as exc:  # by id: a transition this state does not have
                response.success = False
                why = "not available"
                self.get_logger().debug(one_line(exc))
            reason = "" if response.success else f"{asked} {why} in state {state}"
            self._record("lifecycle", bool(response.success), reason)
            return response

        return change_state

    def set_parameters_atomically(self, parameter_list: list[Any]) -> Any:
        """rclpy's, counted (every parameter service goes through here): a refused set, for
        whatever reason (read-only, wrong type, out of range, undeclared), is counted on
        /diagnostics and logged once with counts."""
        parameter_list = [_empty_array_as_strings(p) for p in parameter_list]
        names = ", ".join(f"{p.name} = {p.value!r}" for p in parameter_list)
        try:
            result = super().set_parameters_atomically(parameter_list)
        except ParameterNotDeclaredException as exc:
            self._record("parameters", False, f"{names}: {one_line(exc)}")
            raise
        self._record("parameters", bool(result.successful), f"{names}: {result.reason}")
        return result

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        from drillstring_sim.node.params import ParamError
        from drillstring_sim.node.recorder import RecorderCancelled

        if self.sim_node is not None:
            return TransitionCallbackReturn.SUCCESS
        try:
            self.sim_node = self._create(self, self._argv)
        except (ParamError, StartupError) as exc:
            if isinstance(exc.__cause__, RecorderCancelled):  # a signal during start-up
                self.startup_error = (0, "")
            else:
                self.startup_error = (2, str(exc))
            return TransitionCallbackReturn.FAILURE
        except SolverFailure as exc:
            self.startup_error = (1, str(exc))
            return TransitionCallbackReturn.FAILURE
        except Exception as exc:  # rclpy's lifecycle swallows a callback's exception unsaid
            traceback.print_exc()
            self.startup_error = (1, f"start-up failed: {type(exc).__name__}: {one_line(exc)}")
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        sim = self.sim_node
        sim.clock.set_paused(False)
        if not sim.running and not sim.stop_event.is_set():
            sim.start()
        self.get_logger().info("active: stepping")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.sim_node.clock.set_paused(True)
        self.get_logger().info("inactive: paused")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        ok, message = self.sim_node.command("reset")
        self.get_logger().info(f"cleanup: {message}")
        return TransitionCallbackReturn.SUCCESS if ok else TransitionCallbackReturn.FAILURE

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.sim_node is not None:
            self.sim_node.stop()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.sim_node is not None:
            self.sim_node.stop()
        return TransitionCallbackReturn.SUCCESS


def _empty_array_as_strings(param: Any) -> Any:
    """An empty array for a string-array parameter, whatever its element type, as the empty
    string array: the stock CLI sends ``ros2 param set /sim_node lockstep_wait_for "[]"`` as
    a BOOL_ARRAY (ros2param reads the YAML ``[]`` as booleans, all of none), which rclpy
    would refuse as the wrong type."""
    from rclpy.parameter import Parameter

    from drillstring_sim.node.params import SPECS_BY_NAME

    spec = SPECS_BY_NAME.get(param.name)
    arrays = (
        Parameter.Type.BOOL_ARRAY,
        Parameter.Type.INTEGER_ARRAY,
        Parameter.Type.DOUBLE_ARRAY,
        Parameter.Type.BYTE_ARRAY,
    )
    if (
        spec is not None
        and spec.kind in ("str_array", "topic_array")
        and param.type_ in arrays
        and len(param.value) == 0
    ):
        return Parameter(param.name, Parameter.Type.STRING_ARRAY, [])
    return param
