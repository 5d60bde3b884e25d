"""Start-up of ``sim_node``: the program's ``main`` and :func:`create`, which builds the node.

:func:`main` (run by :func:`drillstring_sim.node.launch.main`, the console script, after the
stop handlers, the allocator and memory tracing are set up) checks the params files, starts
rclpy without its own signal handlers, makes the lifecycle node (:mod:`.lifecycle`) that
configures itself at once, freezes the start-up objects out of the collector's reach, spins
the executor in a thread and waits in the main thread for a stop (signal, ``duration_s``,
failure); then it stops the stepping thread and the executor, records the input messages still
waiting, closes the bag and returns the exit code.

:func:`create` (the lifecycle node's configure transition) declares and checks the parameters,
loads the config, builds and warms up the model, makes the
:class:`~drillstring_sim.node.sim_node.SimNode` and attaches the extra outputs: the MRU
(:mod:`.motion`) and the 3-D view (:mod:`.visual`).

Exit codes: 0 normal end (signal or duration_s, also a signal during start-up), 1 solver
failure, 2 bad parameters/config or too little free space, 3 recording stopped on an error
(:mod:`.errors`, :mod:`.recorder`).
"""

from __future__ import annotations

import gc
import sys
import time
from pathlib import Path
from typing import Any

from drillstring_sim.node.errors import SolverFailure, StartupError, one_line
from drillstring_sim.node.param_args import addressed_parameter_names, unknown_parameters
from drillstring_sim.node.params import PARAM_SPECS, ParamError, declare_params
from drillstring_sim.node.sim_node import SimNode
from drillstring_sim.node.stop_signals import install_stop_handlers

__all__ = ["NODE_NAME", "addressed_parameter_names", "create", "main"]

NODE_NAME = "sim_node"
EXECUTOR_WAIT_S = 0.5  # longest wait of one executor round (executor.SpinThread)
MAIN_WAIT_S = 0.05  # the main thread looks at the stop request this often (also woken by it)
# The interpreter's GIL switch interval in the node process (Python's default 5 ms): a thread
# woken by a deadline or a message waits at most this long for a thread that holds the GIL
# (the stepping thread in the model, an executor thread in a callback). 5 ms is half a period
# at 100 Hz and five at 1 kHz; 0.5 ms keeps the publish jitter and the input latency well
# inside one period (bench --node measures both).
GIL_SWITCH_INTERVAL_S = 0.0005


def create(node: Any, argv: list[str] | None = None) -> SimNode:
    """Declare the parameters on ``node``, load the config, build the model and the adapter.

    ``argv``: the process arguments (default ``sys.argv``), to tell parameters addressed to
    this node (``-p``, or a params-file section naming it) from those of a wildcard section.
    """
    from drillstring_sim import config as config_mod
    from drillstring_sim.model import Simulator, SolverError, StaticSolveError

    params = declare_params(node)
    named, wildcard = unknown_parameters(node, sys.argv if argv is None else argv)
    if named:
        known = ", ".join(s.name for s in PARAM_SPECS)
        raise ParamError(f"unknown parameter(s) {', '.join(named)}; known: {known}")
    if wildcard:
        node.get_logger().info(
            "ignored parameter(s) of a wildcard params-file section that this node does not "
            f"have: {', '.join(wildcard)}"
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
    from drillstring_sim.node import motion, visual

    visual.attach(sim_node)  # string/markers, /tf and /tf_static: the 3-D view
    motion.attach(sim_node)  # platform/motion, the MRU of an active heave compensator
    return sim_node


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


def main(args: list[str] | None = None) -> int:
    """The ``sim_node`` program: init, spin until SIGINT/SIGTERM/duration/failure, shutdown.

    Exit codes: 0 normal end (signal or duration_s, also a signal during start-up), 1 solver
    failure, 2 bad parameters/config or too little free space, 3 recording stopped on an error
    (see :mod:`.recorder`).
    """
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.signals import SignalHandlerOptions

    from drillstring_sim.node.executor import NodeExecutor, SpinThread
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
            f"{one_line(exc)}",
            file=sys.stderr,
        )
        return 2
    node = None
    sim_node: SimNode | None = None
    try:
        # a lifecycle node that configures and activates itself at once (lifecycle.py)
        node = SimLifecycleNode(NODE_NAME, argv, create)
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
