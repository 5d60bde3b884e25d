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
    from drillstring_sim.node.sim_node import GIL_SWITCH_INTERVAL_S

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
