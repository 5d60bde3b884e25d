"""The node's executor (drillstring_sim/node/executor.py): rclpy's MultiThreadedExecutor without
the busy loop of the Jazzy wheels (ros2/rclpy#1452), which starved the stepping thread."""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

import pytest

pytestmark = pytest.mark.timeout(60)


def _node(context: Any, name: str) -> Any:
    from rclpy.node import Node

    return Node(f"{name}_{time.monotonic_ns()}", context=context)


def test_each_task_is_submitted_once_under_a_message_stream(rclpy_context: Any) -> None:
    """Four topics at 50 Hz into the executor while another Python thread computes (the stepping
    thread's situation in the soak). The upstream executor yields a task again while it waits for
    a pool thread and submits it again each time: measured here 7 400-9 400 submissions for
    430-460 callbacks with Python's default 5 ms GIL switch interval, 1 380 for 380 with the
    node's 0.5 ms (its list of futures grows and is scanned on every loop, holding the GIL).
    NodeExecutor submits each task once. (With the 5 ms interval and a reader history of 10,
    NodeExecutor itself delivered only 221 of 336 messages on a slow machine: the node runs with
    0.5 ms and keeps the last 100 inputs, and so does this test.)"""
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from drillstring_sim import topics as tp
    from drillstring_sim.node.executor import NodeExecutor
    from drillstring_sim.node.startup import GIL_SWITCH_INTERVAL_S

    # as in sim_node: its GIL switch interval and its input reader history (keep last 100)
    switch_interval = sys.getswitchinterval()
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    node = _node(rclpy_context, "executor_probe")
    received: list[int] = []
    depth = tp.QOS_INPUT.depth
    for i in range(4):
        node.create_subscription(
            Float64, f"executor_probe_t{i}", lambda _m: received.append(1), depth
        )
    source = Node(f"executor_source_{time.monotonic_ns()}", context=rclpy_context)
    pubs = [source.create_publisher(Float64, f"executor_probe_t{i}", 10) for i in range(4)]
    executor = NodeExecutor(num_threads=2, context=rclpy_context)
    executor.add_node(node)
    submitted = 0
    real_submit = executor._executor.submit

    def counting_submit(*args: Any) -> Any:
        nonlocal submitted
        submitted += 1
        return real_submit(*args)

    executor._executor.submit = counting_submit  # type: ignore[method-assign]
    stop = threading.Event()

    def compute() -> None:  # a Python thread that wants the GIL, as the stepping thread does
        while not stop.is_set():
            sum(range(200))

    def spin() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    threads = [threading.Thread(target=compute), threading.Thread(target=spin)]
    for t in threads:
        t.start()
    try:
        deadline = time.monotonic() + 10.0
        while not all(p.get_subscription_count() for p in pubs) and time.monotonic() < deadline:
            time.sleep(0.05)
        published = 0
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            for p in pubs:
                p.publish(Float64(data=1.0))
            published += 4
            time.sleep(0.02)
        t_end = time.monotonic() + 2.0
        while len(received) < published and time.monotonic() < t_end:
            time.sleep(0.05)
    finally:
        stop.set()
        for t in threads:
            t.join(5.0)
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        source.destroy_node()
        sys.setswitchinterval(switch_interval)
    assert len(received) >= 0.9 * published > 0
    assert submitted <= len(received) + 4, (submitted, len(received))


def test_callback_exceptions_reach_the_spinning_thread(rclpy_context: Any) -> None:
    from drillstring_sim.node.executor import NodeExecutor

    node = _node(rclpy_context, "executor_raise")

    def boom() -> None:
        raise RuntimeError("callback failed")

    timer = node.create_timer(0.01, boom)
    executor = NodeExecutor(num_threads=2, context=rclpy_context)
    executor.add_node(node)
    try:
        with pytest.raises(RuntimeError, match="callback failed"):
            t_end = time.monotonic() + 2.0
            while time.monotonic() < t_end:
                executor.spin_once(timeout_sec=0.05)
    finally:
        timer.cancel()
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()


def test_spin_thread_waits_long_wakes_at_once_and_hands_over_errors(rclpy_context: Any) -> None:
    """SpinThread (sim_node's main thread no longer spins): with nothing to do it rebuilds the
    wait set once per wait_s, not 20 times a second; a message is served at once; stop() ends
    it at once though it waits 5 s a round; a callback's exception ends the spinning, is kept in
    ``error`` and calls on_error."""
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from drillstring_sim.node.executor import NodeExecutor, SpinThread

    node = _node(rclpy_context, "spin_thread")
    received: list[float] = []
    node.create_subscription(Float64, "spin_thread_in", lambda _m: received.append(1.0), 10)
    source = Node(f"spin_thread_source_{time.monotonic_ns()}", context=rclpy_context)
    pub = source.create_publisher(Float64, "spin_thread_in", 10)
    executor = NodeExecutor(num_threads=2, context=rclpy_context)
    executor.add_node(node)
    rounds = 0
    real_spin_once = executor.spin_once_until

    def counting_spin_once(*args: Any, **kwargs: Any) -> None:
        nonlocal rounds
        rounds += 1
        real_spin_once(*args, **kwargs)

    executor.spin_once_until = counting_spin_once  # type: ignore[method-assign]
    errors: list[bool] = []
    spinner = SpinThread(executor, wait_s=5.0, on_error=lambda: errors.append(True))
    spinner.start()
    try:
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.5)
        idle_rounds = rounds
        assert idle_rounds <= 3  # 0.5 s idle: one round waiting (20 Hz spinning: 10)
        sent = time.monotonic()
        pub.publish(Float64(data=1.0))
        while not received and time.monotonic() < deadline:
            time.sleep(0.001)
        assert received and time.monotonic() - sent < 1.0  # served at once, not after wait_s
        t0 = time.monotonic()
        spinner.stop()
        assert time.monotonic() - t0 < 2.0 and spinner.error is None and not errors
        # a callback that raises ends a spinner and reaches error / on_error
        node.create_timer(0.01, lambda: (_ for _ in ()).throw(RuntimeError("callback failed")))
        failing = SpinThread(executor, wait_s=5.0, on_error=lambda: errors.append(True))
        failing.start()
        deadline = time.monotonic() + 5.0
        while not errors and time.monotonic() < deadline:
            time.sleep(0.01)
        assert errors == [True]
        assert isinstance(failing.error, RuntimeError) and "callback failed" in str(failing.error)
        failing.stop()
    finally:
        spinner.stop()
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        source.destroy_node()
