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
transitions onto it. The SimNode is made by the ``create`` function start-up hands in
(:func:`drillstring_sim.node.startup.create`), so this module does not import start-up.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from drillstring_sim.node.errors import SolverFailure, StartupError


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
