"""The ROS 2 side: the node ``sim_node`` (a thin adapter over the model), its bag recording,
replay and resim, and the reference controllers as ROS nodes.

What the room may import: everything below it (``model``, ``control``, ``config``,
``topics``, ``bag``) and rclpy with the message packages; nothing above it (``analysis``,
``sweep``, ``validation``, ``hil``, the bench tools, ``runner``, ``cli``), which drive the node
from outside. The model stays free of ROS: the node converts at its boundary (topics.py).

The node, by responsibility:

- ``launch.py``: the program's entry point (console script ``sim_node``, ``ros2 run``,
  ``python -m drillstring_sim.node.launch``): stop handlers first, allocator, memory tracing;
- ``stop_signals.py``: the stop event that SIGINT and SIGTERM set (never run as ``__main__``);
- ``startup.py``: ``main`` (rclpy, executor, the wait for the stop, exit codes) and ``create``
  (parameters, config, model, SimNode, the outputs attached at start-up);
- ``lifecycle.py``: the rclpy lifecycle node hosting the SimNode (transitions);
- ``errors.py``: StartupError, SolverFailure, the non-finite output guard;
- ``sim_node.py``: ``SimNode``: ROS wiring, publishing and recording, the stepping loop;
- ``commands.py``: the queue of reset / snapshot / restore for the stepping thread;
- ``input_store.py``, ``input_poll.py``: the latest value of each input, and how it is taken;
- ``diagnostics.py``: /diagnostics statuses and the node's health (QoS counters, status line);
- ``session.py``: the bag session contract (sim/config, sim/step_inputs, sim/events);
- ``motion.py``, ``visual.py``: extra outputs attached at start-up (the MRU; the 3-D view);
- ``clock.py``, ``pacing.py``, ``executor.py``, ``qos_check.py``, ``params.py``, ``state.py``,
  ``cdr.py``, ``recorder.py``, ``allocator.py``, ``memtrace.py``: clock modes, pacing, the
  executor, QoS checks, parameters, the every-period encoders, the recorder, the process's
  allocator and memory tracing.

Beside the node: ``replay.py``, ``resim.py`` (bags back to ROS; re-run a bag's model),
``controllers.py``, ``example_controller.py`` (controller nodes over control/).
"""
