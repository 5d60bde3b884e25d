"""Fast-mode recording, replay timing and exact re-simulation of a recorded session."""

from __future__ import annotations

import argparse
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import NodeProcess

DURATION_S = 3.0
PERIOD_S = 0.01


class Collector:
    """Subscribes to a few topics and records (arrival, message)."""

    def __init__(self, context: Any, topics: dict[str, Any]) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.node = Node(f"collector_{time.monotonic_ns()}", context=context)
        self.lock = threading.Lock()
        self.msgs: dict[str, list[tuple[float, Any]]] = {t: [] for t in topics}
        for name, cls in topics.items():
            # /clock is offered best effort (as rclpy's time source subscribes)
            qos = QoSProfile(depth=1000)
            if name == "/clock":
                qos.reliability = ReliabilityPolicy.BEST_EFFORT
            self.node.create_subscription(cls, name, self._cb(name), qos)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _cb(self, name: str) -> Any:
        def cb(msg: Any) -> None:
            with self.lock:
                self.msgs[name].append((time.monotonic(), msg))

        return cb

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.01)

    def get(self, name: str) -> list[tuple[float, Any]]:
        with self.lock:
            return list(self.msgs[name])

    def activate(self, node_name: str, timeout_s: float = 30.0) -> None:
        """The lifecycle transition activate of ``node_name`` (asserts success)."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        client = self.node.create_client(ChangeState, f"{node_name}/change_state")
        try:
            assert client.wait_for_service(timeout_sec=timeout_s), "no change_state service"
            req = ChangeState.Request()
            req.transition.id = Transition.TRANSITION_ACTIVATE
            future = client.call_async(req)
            deadline = time.monotonic() + timeout_s
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.005)
            assert future.done() and future.result().success, "activate failed"
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture(scope="module")
def fast_bag(
    tmp_path_factory: pytest.TempPathFactory, ros_env: dict[str, str], rclpy_context: Any
) -> Iterator[tuple[Path, list[Any]]]:
    """A fast-mode (real_time false) session of DURATION_S with rotary/heave commands.

    Yields the bag folder and the /clock messages received during the run.
    """
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    work = tmp_path_factory.mktemp("fast")
    node = NodeProcess(
        [
            "--ros-args",
            "-p",
            "real_time:=false",
            "-p",
            f"duration_s:={DURATION_S}",
            "-p",
            "time_scale:=1.0",
            "-p",
            f"bag_dir:={work / 'bags'}",
            "-p",
            "overrides:=['numerics.element_length_m=50']",
            "-p",
            "autostart:=false",  # inactive until every probe has matched (a fast run is short)
        ],
        ros_env,
        work,
    )
    collector = Collector(rclpy_context, {"/clock": Clock, "wob": Float64})
    pub_node = Node("fast_bag_inputs", context=rclpy_context)
    rot = pub_node.create_publisher(Float64, "rotary_speed_cmd", 10)
    heave = pub_node.create_publisher(Float64, "platform/heave", 10)
    try:
        deadline = time.monotonic() + 60.0
        while node.proc.poll() is None and not (
            collector.node.count_publishers("/wob") > 0
            and collector.node.count_publishers("/clock") > 0
            and rot.get_subscription_count() > 0
            and heave.get_subscription_count() > 0
        ):
            assert time.monotonic() < deadline, node.output()
            time.sleep(0.01)
        time.sleep(0.2)
        collector.activate("/sim_node")
        while not collector.get("wob") and node.proc.poll() is None:
            assert time.monotonic() < deadline, node.output()
            time.sleep(0.005)
        value = 6.0
        while node.proc.poll() is None and time.monotonic() < deadline:
            rot.publish(Float64(data=value))
            heave.publish(Float64(data=0.3))
            value = 13.0 - value  # alternate 6 / 7 rad/s
            time.sleep(0.02)
        rc = node.proc.wait(30)
        assert rc == 0, node.output()
        bags = [p for p in (work / "bags").iterdir() if p.is_dir()]
        assert len(bags) == 1
        time.sleep(0.2)
        yield bags[0], [m for _, m in collector.get("/clock")]
    finally:
        collector.close()
        pub_node.destroy_node()
        if node.proc.poll() is None:
            node.stop(signal.SIGKILL)


def test_fast_mode_publishes_clock_and_ends_at_duration(fast_bag: tuple[Path, list[Any]]) -> None:
    from drillstring_sim.bag import read_bag

    bag, clocks = fast_bag
    assert clocks, "no /clock in fast mode"
    t = np.asarray([c.clock.sec + 1e-9 * c.clock.nanosec for c in clocks])
    # while inactive (autostart false) /clock repeats the initial time 0; then it only advances
    stepping = np.flatnonzero(t > 0)
    assert stepping.size and np.all(t[: stepping[0]] == 0.0)
    t = t[stepping[0] :]
    assert np.all(np.diff(t) > 0)
    assert t[-1] == pytest.approx(DURATION_S, abs=1e-6)
    series = read_bag(bag)
    assert len(series["/wob"]) == round(DURATION_S / PERIOD_S)
    # log times are sim time: exactly one period apart
    assert np.all(np.diff(series["/wob"].t_ns) == round(PERIOD_S * 1e9))
    rows = np.asarray([m.data for m in series["/sim/step_inputs"].messages])
    assert np.isnan(rows[0, 4]) and np.any(~np.isnan(rows[:, 4])), "inputs were not applied"


def _resim_args(bag: Path, *extra: str) -> argparse.Namespace:
    from drillstring_sim.node import resim

    parser = argparse.ArgumentParser()
    resim.register(parser.add_subparsers())
    return parser.parse_args(["resim", str(bag), *extra])


def test_resim_reproduces_the_recording(
    fast_bag: tuple[Path, list[Any]], capsys: pytest.CaptureFixture[str]
) -> None:
    from drillstring_sim.node.resim import resimulate

    bag, _ = fast_bag
    results, periods, failure = resimulate(bag)
    assert failure is None
    assert periods == round(DURATION_S / PERIOD_S)
    names = {r.topic for r in results}
    assert {
        "wob",
        "bit/speed",
        "top/tension",
        "seawater/lateral_profile",
        "sim/applied_inputs",
    } <= names
    for r in results:
        assert r.ok, r
        assert r.compared > 0
    args = _resim_args(bag)
    assert args.func(args) == 0
    assert "all outputs reproduced" in capsys.readouterr().out


def test_resim_detects_a_different_model(fast_bag: tuple[Path, list[Any]]) -> None:
    from drillstring_sim.node.resim import resimulate

    bag, _ = fast_bag
    # another static weight on bit: a different static state, so WOB differs from t = 0
    results, periods, _ = resimulate(bag, overrides=["bit_rock.wob_static_n=70000.0"])
    assert periods > 0
    bad = {r.topic for r in results if not r.ok}
    assert {"wob", "top/tension"} <= bad


def test_resim_refuses_a_foreign_bag(tmp_path: Path) -> None:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from drillstring_sim.bag import BagWriter

    with BagWriter(tmp_path / "foreign") as w:
        w.add_topic("/wob", "std_msgs/msg/Float64")
        w.write("/wob", 1, serialize_message(Float64(data=1.0)))
    args = _resim_args(tmp_path / "foreign")
    assert args.func(args) == 2


def test_replay_keeps_timing(fast_bag: tuple[Path, list[Any]], rclpy_context: Any) -> None:
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    from drillstring_sim.bag import read_bag
    from drillstring_sim.node.replay import replay

    bag, _ = fast_bag
    recorded = read_bag(bag, ["/wob"])["/wob"]
    rate = 2.0
    collector = Collector(rclpy_context, {"wob": Float64, "/clock": Clock})
    try:
        count = {}
        thread = threading.Thread(
            target=lambda: count.setdefault(
                "n",
                replay(
                    bag,
                    rate=rate,
                    clock=True,
                    topics=["wob"],
                    context=rclpy_context,
                    start_delay_s=1.0,
                ),
            ),
        )
        thread.start()
        thread.join(30)
        assert not thread.is_alive()
        time.sleep(0.2)
        got = collector.get("wob")
        clocks = collector.get("/clock")
    finally:
        collector.close()
    assert count["n"] == len(recorded)
    values = [m.data for _, m in got]
    assert values == list(recorded.values())
    arrivals = np.asarray([t for t, _ in got])
    dt = np.diff(arrivals)
    nominal = PERIOD_S / rate
    # arrivals at this subscriber bunch on a loaded host (two test workers: 4.5 ms against
    # 5.0 once): the median a loose check, the span of the whole replay the timing
    assert np.median(dt) == pytest.approx(nominal, rel=0.25)
    span = arrivals[-1] - arrivals[0]
    assert span == pytest.approx((len(got) - 1) * nominal, rel=0.05)
    clock_t = np.asarray([c.clock.sec * 1_000_000_000 + c.clock.nanosec for _, c in clocks])
    assert set(clock_t.tolist()) <= set(recorded.t_ns.tolist())
