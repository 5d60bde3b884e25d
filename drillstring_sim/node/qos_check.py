"""Incompatible-QoS detection for the node's publishers, read from the ROS graph.

rclpy gives every publisher two QoS event handlers by default (incompatible QoS, incompatible
type), and each one is a waitable that the executor adds to its wait set, checks and takes out
again on every wake-up, in Python and holding the GIL. With the node's ~25 publishers that was
50 of its 58 waitables, and a wake-up with nothing to do cost about 1.0 ms instead of 0.4 ms
(``spin_once(timeout_sec=0)`` on the configured node, 2-core machine, 2026-12-20): with four
input topics at 50 Hz the executor spent about a quarter of a core on wait sets, competing with
the stepping thread for the GIL (issue 11). The node therefore creates its publishers without
event handlers and looks at the graph instead, once a second (:class:`PublisherQosWatch`): a
new subscription on one of its topics is compared with the profile the node offers, by the
rules of the ROS 2 QoS compatibility table (``incompatible_policy``), and reported once.

The subscribing side reports the mismatch too (its own default handler), so a user sees it
whatever this node does. Nothing here touches the model or the stepping thread.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["Profile", "PublisherQosWatch", "incompatible_policy", "profile_of"]

# A duration at or above this (about 68 years, DDS's "infinite" 0x7fffffff s and rmw's
# RMW_DURATION_INFINITE alike), or zero ("unspecified": the default, infinite), is infinite.
_INFINITE_NS = 2**31 * 10**9


@dataclass(frozen=True)
class Profile:
    """The policies that decide whether a publisher and a subscription match."""

    reliability: str  # reliable | best_effort | best_available
    durability: str  # volatile | transient_local | best_available
    deadline_ns: int | None  # None: infinite
    liveliness: str  # automatic | manual_by_topic | best_available
    lease_ns: int | None  # None: infinite


def _ns(duration: Any) -> int | None:
    ns = int(duration.nanoseconds)
    return None if ns <= 0 or ns >= _INFINITE_NS else ns


def _name(policy: Any) -> str:
    return getattr(policy, "name", str(policy)).lower()


def profile_of(qos: Any) -> Profile:
    """The matching policies of an rclpy ``QoSProfile`` (ours, or a graph endpoint's)."""
    return Profile(
        reliability=_name(qos.reliability),
        durability=_name(qos.durability),
        deadline_ns=_ns(qos.deadline),
        liveliness=_name(qos.liveliness),
        lease_ns=_ns(qos.liveliness_lease_duration),
    )


def _longer(offered: int | None, requested: int | None) -> bool:
    """The offered period is longer than the requested one (None: infinite)."""
    if requested is None:
        return False
    return offered is None or offered > requested


def incompatible_policy(offered: Profile, requested: Profile) -> str | None:
    """The first policy by which a publisher offering ``offered`` cannot match a subscription
    requesting ``requested`` (ROS 2's QoS compatibility rules), or None when they match.

    ``best_available`` and ``system_default`` on the subscription's side match anything; on
    the publisher's side ``system_default`` is what a DDS writer defaults to (reliable,
    volatile, automatic liveliness).
    """
    rel = "reliable" if offered.reliability == "system_default" else offered.reliability
    dur = "volatile" if offered.durability == "system_default" else offered.durability
    live = "automatic" if offered.liveliness == "system_default" else offered.liveliness
    if requested.reliability == "reliable" and rel == "best_effort":
        return "reliability"
    if requested.durability == "transient_local" and dur == "volatile":
        return "durability"
    if _longer(offered.deadline_ns, requested.deadline_ns):
        return "deadline"
    if requested.liveliness == "manual_by_topic" and live == "automatic":
        return "liveliness"
    if _longer(offered.lease_ns, requested.lease_ns):
        return "liveliness"
    return None


class PublisherQosWatch:
    """Finds subscriptions on the node's topics that cannot match its publishers.

    ``offered`` maps each resolved topic name to the rclpy ``QoSProfile`` the node publishes it
    with. :meth:`poll` asks the graph for the subscriber count of every topic (cheap) and for the
    endpoints only of a topic whose count changed; it returns each incompatible subscription
    once, as (topic, policy, subscribing node).
    """

    def __init__(self, node: Any, offered: dict[str, Any]) -> None:
        self._node = node
        self._offered = {topic: profile_of(qos) for topic, qos in offered.items()}
        self._counts: dict[str, int] = {}
        self._seen: set[tuple[str, bytes]] = set()

    def add(self, topic: str, qos: Any) -> None:
        """Watch one more topic (an extra output registered later)."""
        self._offered[topic] = profile_of(qos)

    def poll(self) -> list[tuple[str, str, str]]:
        """New incompatible subscriptions since the last poll."""
        found: list[tuple[str, str, str]] = []
        for topic, offered in self._offered.items():
            n = self._node.count_subscribers(topic)
            if n == self._counts.get(topic):
                continue
            self._counts[topic] = n
            for info in self._node.get_subscriptions_info_by_topic(topic):
                key = (topic, bytes(info.endpoint_gid))
                if key in self._seen:
                    continue
                policy = incompatible_policy(offered, profile_of(info.qos_profile))
                if policy is not None:
                    self._seen.add(key)
                    who = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                    found.append((topic, policy, who))
        return found

    def run(self, report: Callable[[str, str, str], None]) -> None:
        """:meth:`poll` and hand each finding to ``report``."""
        for topic, policy, who in self.poll():
            report(topic, policy, who)
