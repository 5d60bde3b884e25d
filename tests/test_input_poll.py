"""The node's input path (drillstring_sim/node/input_poll.py): the stepping thread takes the
input messages at each period's start; the executor serves them only in synchronous lockstep."""

from __future__ import annotations

import time
from typing import Any

import pytest

pytestmark = pytest.mark.timeout(60)


def test_arrival_from_info_is_the_dds_reception_on_the_monotonic_clock() -> None:
    from drillstring_sim.node.input_poll import arrival_from_info

    now_mono, now_ns = 100.0, 1_800_000_000_000_000_000
    rx = {"received_timestamp": now_ns - 2_500_000}  # received 2.5 ms ago
    assert arrival_from_info(rx, now_mono, now_ns) == pytest.approx(100.0 - 0.0025)
    assert arrival_from_info({"received_timestamp": 0}, now_mono, now_ns) == now_mono
    assert arrival_from_info({}, now_mono, now_ns) == now_mono
    # a reception stamp ahead of the system clock read now: not in the future
    assert arrival_from_info({"received_timestamp": now_ns + 10**6}, now_mono, now_ns) == now_mono


def test_inputs_are_polled_in_order_unless_the_executor_takes_them(rclpy_context: Any) -> None:
    """With executor_takes() false the executor does not even wait on the input subscription
    (a message never wakes it) and poll() takes every waiting message, in order, with its
    reception time; with it true the executor serves them and poll() takes none."""
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64

    from drillstring_sim.node.executor import NodeExecutor
    from drillstring_sim.node.input_poll import InputGroup, InputPoller

    executor_on = [False]
    group = InputGroup(lambda: executor_on[0])
    node = Node(f"input_poll_{time.monotonic_ns()}", context=rclpy_context)
    by_executor: list[float] = []
    sub = node.create_subscription(
        Float64,
        "input_poll_in",
        lambda data, arrival=None: by_executor.append(deserialize_message(data, Float64).data),
        100,
        raw=True,
        callback_group=group,
    )
    source = Node(f"input_poll_source_{time.monotonic_ns()}", context=rclpy_context)
    pub = source.create_publisher(Float64, "input_poll_in", 100)
    polled: list[tuple[float, float]] = []
    poller = InputPoller(
        [sub],
        group,
        lambda: executor_on[0],
        lambda s, data, arrival: polled.append((deserialize_message(data, Float64).data, arrival)),
    )
    executor = NodeExecutor(num_threads=2, context=rclpy_context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        before = time.monotonic()
        for i in range(20):
            pub.publish(Float64(data=float(i)))
        t_end = time.monotonic() + 0.5
        while time.monotonic() < t_end:  # the executor never serves the polled inputs
            executor.spin_once(timeout_sec=0.05)
        assert by_executor == []
        taken = poller.poll()
        assert taken == 20 and [v for v, _ in polled] == [float(i) for i in range(20)]
        arrivals = [a for _, a in polled]
        assert all(before - 0.05 <= a <= time.monotonic() for a in arrivals)
        assert arrivals == sorted(arrivals)
        assert poller.poll() == 0  # nothing waits
        # synchronous lockstep: the executor serves them, the poller leaves them alone
        executor_on[0] = True
        executor.wake()
        pub.publish(Float64(data=99.0))
        t_end = time.monotonic() + 5.0
        while not by_executor and time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.05)
        assert by_executor == [99.0] and not poller.active and poller.poll() == 0
    finally:
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        source.destroy_node()
