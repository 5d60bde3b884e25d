"""qos_check: the QoS compatibility rules the node applies to subscriptions on its topics."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from drillstring_sim.node.qos_check import PublisherQosWatch, incompatible_policy, profile_of
from drillstring_sim.topics import QOS_CLOCK, QOS_STREAM


def _qos(**kw: Any) -> QoSProfile:
    return QoSProfile(depth=10, **kw)


def test_compatibility_rules() -> None:
    stream = profile_of(QOS_STREAM.to_rclpy())  # reliable, volatile: the scalar outputs
    clock = profile_of(QOS_CLOCK.to_rclpy())  # best effort
    assert incompatible_policy(stream, profile_of(_qos())) is None
    assert incompatible_policy(stream, profile_of(qos_profile_sensor_data)) is None
    assert incompatible_policy(clock, profile_of(qos_profile_sensor_data)) is None
    assert incompatible_policy(clock, profile_of(_qos())) == "reliability"
    latched = _qos(durability=DurabilityPolicy.TRANSIENT_LOCAL)
    assert incompatible_policy(stream, profile_of(latched)) == "durability"
    assert incompatible_policy(profile_of(latched), profile_of(_qos())) is None
    # a subscription asking a deadline of an infinite-deadline publisher
    assert incompatible_policy(stream, profile_of(_qos(deadline=Duration(seconds=1)))) == (
        "deadline"
    )
    fast = profile_of(_qos(deadline=Duration(seconds=0.5)))
    assert incompatible_policy(fast, profile_of(_qos(deadline=Duration(seconds=1)))) is None
    manual = _qos(liveliness=LivelinessPolicy.MANUAL_BY_TOPIC)
    assert incompatible_policy(stream, profile_of(manual)) == "liveliness"
    lease = _qos(liveliness_lease_duration=Duration(seconds=2))
    assert incompatible_policy(stream, profile_of(lease)) == "liveliness"
    best = _qos(reliability=ReliabilityPolicy.BEST_AVAILABLE)
    assert incompatible_policy(clock, profile_of(best)) is None
    # the graph reports an infinite duration as rmw's maximum: infinite, as unspecified is
    assert profile_of(_qos()).deadline_ns is None
    big = _qos(deadline=Duration(nanoseconds=2**63 - 1))
    assert profile_of(big).deadline_ns is None


class _Graph:
    """count_subscribers / get_subscriptions_info_by_topic of a fake node."""

    def __init__(self) -> None:
        self.subs: dict[str, list[Any]] = {}
        self.info_calls = 0

    def count_subscribers(self, topic: str) -> int:
        return len(self.subs.get(topic, []))

    def get_subscriptions_info_by_topic(self, topic: str) -> list[Any]:
        self.info_calls += 1
        return list(self.subs.get(topic, []))


def _endpoint(gid: int, qos: QoSProfile) -> Any:
    return SimpleNamespace(
        endpoint_gid=[gid] * 16, qos_profile=qos, node_name="probe", node_namespace="/"
    )


def test_watch_reports_each_incompatible_subscription_once() -> None:
    g = _Graph()
    watch = PublisherQosWatch(g, {"/wob": QOS_STREAM.to_rclpy(), "/clock": QOS_CLOCK.to_rclpy()})
    assert watch.poll() == []
    g.subs["/wob"] = [_endpoint(1, _qos())]
    assert watch.poll() == []
    g.subs["/wob"].append(_endpoint(2, _qos(durability=DurabilityPolicy.TRANSIENT_LOCAL)))
    assert watch.poll() == [("/wob", "durability", "/probe")]
    calls = g.info_calls
    assert watch.poll() == []  # unchanged counts: the endpoints are not read again
    assert g.info_calls == calls
    g.subs["/clock"] = [_endpoint(3, _qos())]
    g.subs["/wob"].append(_endpoint(4, _qos()))
    assert watch.poll() == [("/clock", "reliability", "/probe")]  # the old one not again
    watch.add("/markers", QOS_CLOCK.to_rclpy())
    g.subs["/markers"] = [_endpoint(5, _qos())]
    found: list[tuple[str, str, str]] = []
    watch.run(lambda *f: found.append(f))
    assert found == [("/markers", "reliability", "/probe")]
