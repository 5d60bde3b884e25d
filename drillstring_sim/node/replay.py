"""``drillstring-sim replay BAG``: republish a bag's messages with their original timing.

The messages are published as the CDR bytes stored in the bag (no deserialisation), each on its
recorded topic with the recorded type and offered QoS, on an absolute schedule: message i goes
out at ``start + (t_i - t_0) / rate`` of the monotonic clock, so timing errors never accumulate.
``--clock`` also publishes rosgraph_msgs/Clock on /clock with the bag time (rosbag2's log time)
before each message time, so that nodes with use_sim_time follow the replay. A sim_node bag's
log times are its one time base (the stamps of the messages), so /clock agrees with them.

``--ros-args ...`` (last on the command line) is handed to ROS as for any node: ``-r
/rig1/wob:=/wob`` remaps a recorded topic, ``-r __node:=name`` renames the replay node; the
recorded names are fully qualified, so a namespaced bag replays on its own names.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml


class ReplayError(RuntimeError):
    """The bag cannot be replayed (missing, unreadable, unknown type, no matching topic)."""


@dataclass(frozen=True)
class BagTopic:
    """One recorded topic: name, ``pkg/msg/Type`` and the offered QoS YAML."""

    name: str
    msg_type: str
    qos_yaml: str


def mcap_file(bag: Path) -> Path:
    """The .mcap file of a bag folder (or the file itself)."""
    if bag.is_file():
        return bag
    if not bag.is_dir():
        raise ReplayError(f"bag {str(bag)!r} does not exist")
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise ReplayError(f"bag folder {str(bag)!r} holds no .mcap file")
    return files[0]


def read_messages(bag: Path) -> tuple[dict[str, BagTopic], list[tuple[int, str, bytes]]]:
    """All topics and (log_time_ns, topic, cdr_bytes) in log-time order.

    A bag without a footer (its recorder was killed) is refused with a hint to repair it.
    """
    from drillstring_sim.bag import BagError, read_raw

    path = mcap_file(bag)
    topics: dict[str, BagTopic] = {}
    messages: list[tuple[int, str, bytes]] = []
    try:
        items = read_raw(path)  # every chunk checked against its CRC
    except BagError as exc:
        raise ReplayError(str(exc)) from exc
    for schema, channel, message in items:
        if channel.topic not in topics:
            if schema is None:
                raise ReplayError(f"topic {channel.topic!r} has no schema in {path}")
            topics[channel.topic] = BagTopic(
                channel.topic,
                schema.name,
                channel.metadata.get("offered_qos_profiles", ""),
            )
        messages.append((message.log_time, channel.topic, message.data))
    return topics, messages


def message_class(msg_type: str) -> Any:
    """``"std_msgs/msg/Float64"`` -> the rclpy message class."""
    from drillstring_sim.bag import MessageTypeError, get_message_class

    try:
        return get_message_class(msg_type)
    except MessageTypeError as exc:
        raise ReplayError(str(exc)) from exc


def qos_from_yaml(qos_yaml: str) -> Any:
    """The first offered QoS profile of a bag topic as an rclpy QoSProfile (default: depth 10)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    try:
        profiles = yaml.safe_load(qos_yaml) if qos_yaml.strip() else None
    except yaml.YAMLError:
        profiles = None
    qos = QoSProfile(depth=10)
    if isinstance(profiles, list) and profiles and isinstance(profiles[0], dict):
        p = profiles[0]
        if p.get("reliability") == "best_effort":
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        if p.get("durability") == "transient_local":
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
        if p.get("history") == "keep_all":
            qos.history = HistoryPolicy.KEEP_ALL
        depth = p.get("depth")
        if isinstance(depth, int) and depth > 0:
            qos.depth = depth
    return qos


def schedule(
    messages: list[tuple[int, str, bytes]], rate: float
) -> Iterator[tuple[float, int, str, bytes]]:
    """(offset_s from the replay start, log_time_ns, topic, data) for each message."""
    if not messages:
        return
    t0 = messages[0][0]
    for t_ns, topic, data in messages:
        yield (t_ns - t0) * 1e-9 / rate, t_ns, topic, data


def replay(
    bag: Path,
    rate: float = 1.0,
    clock: bool = False,
    topics: list[str] | None = None,
    loop: bool = False,
    stop: threading.Event | None = None,
    context: Any = None,
    start_delay_s: float = 0.0,
) -> int:
    """Replay ``bag``; returns the number of messages published. Needs rclpy initialised."""
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    if not rate > 0.0:
        raise ReplayError(f"--rate must be > 0, got {rate!r}")
    stop = stop or threading.Event()
    bag_topics, messages = read_messages(bag)
    if topics:
        wanted = {t if t.startswith("/") else "/" + t for t in topics}
        unknown = sorted(wanted - set(bag_topics))
        if unknown:
            raise ReplayError(
                f"topic(s) {', '.join(unknown)} not in the bag; it has: "
                + ", ".join(sorted(bag_topics))
            )
        messages = [m for m in messages if m[1] in wanted]
    if clock:
        messages = [m for m in messages if m[1] != "/clock"]
    if not messages:
        raise ReplayError(f"bag {str(bag)!r} has no messages to replay")

    node = Node("drillstring_sim_replay", context=context)
    try:
        pubs = {
            name: node.create_publisher(message_class(t.msg_type), name, qos_from_yaml(t.qos_yaml))
            for name, t in bag_topics.items()
            if any(m[1] == name for m in messages)
        }
        clock_pub = node.create_publisher(Clock, "/clock", QoSProfile(depth=10)) if clock else None
        node.get_logger().info(
            f"replaying {len(messages)} messages on {len(pubs)} topics from {bag} "
            f"at rate {rate:g}{' with /clock' if clock else ''}"
        )
        # Give DDS discovery time to match the subscribers before the first message.
        if start_delay_s > 0 and stop.wait(start_delay_s):
            return 0
        count = 0
        while True:
            start = time.monotonic()
            last_clock_ns = -1
            for offset, t_ns, topic, data in schedule(messages, rate):
                delay = start + offset - time.monotonic()
                if delay > 0 and stop.wait(delay):
                    return count
                if stop.is_set():
                    return count
                if clock_pub is not None and t_ns != last_clock_ns:
                    msg = Clock()
                    msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
                    clock_pub.publish(msg)
                    last_clock_ns = t_ns
                pubs[topic].publish(data)
                count += 1
            if not loop:
                return count
    finally:
        node.destroy_node()


def run(args: argparse.Namespace) -> int:
    """The ``replay`` sub-command."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()

    def _on_signal(signum: int, frame: object) -> None:
        stop.set()

    from rclpy._rclpy_pybind11 import RCLError

    ros_args = getattr(args, "ros_args", None)
    argv = ["drillstring-sim", "--ros-args", *ros_args] if ros_args else None
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        text = " ".join(str(exc).split())
        print(f"drillstring-sim replay: error: bad --ros-args: {text}", file=sys.stderr)
        return 2
    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        count = replay(
            Path(args.bag),
            rate=args.rate,
            clock=args.clock,
            topics=args.topics,
            loop=args.loop,
            stop=stop,
            start_delay_s=args.delay,
        )
    except ReplayError as exc:
        print(f"drillstring-sim replay: error: {exc}", file=sys.stderr)
        return 2
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        rclpy.try_shutdown()
    print(f"replayed {count} messages from {args.bag}")
    return 0


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def register(subparsers: Any) -> None:
    """Add the ``replay`` sub-command to the ``drillstring-sim`` dispatcher."""
    p = subparsers.add_parser(
        "replay",
        help="republish a bag's messages with their original timing",
        description="Republish the messages of a bag (folder or .mcap) on their topics, with "
        "the recorded types and QoS, on the original schedule scaled by --rate.",
    )
    p.add_argument("bag", help="bag folder (rosbag2 layout) or .mcap file")
    p.add_argument(
        "--rate",
        type=_positive_float,
        default=1.0,
        help="playback speed factor (2 = twice as fast; default 1)",
    )
    p.add_argument(
        "--clock",
        action="store_true",
        help="also publish /clock (rosgraph_msgs/Clock) with the bag time",
    )
    p.add_argument(
        "--topics", nargs="+", metavar="TOPIC", help="replay only these topics (default: all)"
    )
    p.add_argument("--loop", action="store_true", help="start again at the end, until SIGINT")
    p.add_argument(
        "--ros-args",
        dest="ros_args",
        nargs=argparse.REMAINDER,
        default=None,
        metavar="ARG",
        help="ROS arguments (remapping -r from:=to, -r __node:=name, ...); must come last",
    )
    p.add_argument(
        "--delay",
        type=float,
        default=0.5,
        metavar="S",
        help="wait S seconds after creating the publishers (discovery; default 0.5)",
    )
    p.set_defaults(func=run)
