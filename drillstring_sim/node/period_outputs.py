"""One period's outputs of :class:`~drillstring_sim.node.sim_node.SimNode`, published and
recorded: the table's topics (the fast encoders of :mod:`.state` where they exist, topics.py
otherwise), the profile, the extra producers' messages and /clock, in the order of the mode.

A mixin of SimNode (its attributes: the publishers, the card schedule, the encoders, the
recorder, the period stages), kept apart so that sim_node.py holds the wiring and the loop.
In a synchronous lockstep the loop's outputs (:data:`LOOP_OUTPUTS`, the ``loop`` producers)
go out first, so that the controllers answer sooner; the bag gets the same messages in the
order of the other modes (the same bag).
"""

from __future__ import annotations

import time
from typing import Any

from drillstring_sim.node.session import output_messages
from drillstring_sim.node.state import PROFILE_TOPIC, STATE_TOPIC, PathEncoder

__all__ = ["JOINT_STATES", "LOOP_OUTPUTS", "PeriodOutputs"]

JOINT_STATES = "joint_states"
LOOP_OUTPUTS = (JOINT_STATES,)


class PeriodOutputs:
    """The publishing half of SimNode's period (see the module docstring)."""

    # provided by SimNode
    pubs: dict[str, Any]
    resolved: dict[str, str]
    recorder: Any
    stages: Any
    params: Any
    clock: Any
    health: Any
    state_topic: str

    def _publish_outputs(self, out: Any) -> None:
        """Publish and record one period: the table's outputs, the extra producers' messages
        (same stamp, same path) and /clock."""
        began = time.monotonic()
        k = self._periods - 1  # index of the period these outputs end
        t_ns = self.stamp_ns(out.t_s)
        if self.clock.waits_for_inputs():
            self._publish_loop_first(out, t_ns, k, began)
        else:
            if self._state_encoder is not None:  # first: the every-period topic at its deadline
                data = self._state_encoder.encode_state(out, t_ns)
                self.pubs[STATE_TOPIC].publish(data)
                self._record(self.state_topic, t_ns, data)
            topics_due, topic_names, profile_due = self._card.due(k)
            if topics_due:
                for name, msg in self._table_messages(out, t_ns, topic_names):
                    self._emit(self.resolved[name], self.pubs[name], msg, t_ns)
            if profile_due:
                self._publish_profile(out, t_ns, record=True)
            for producer in self._extra_producers:
                for name, msg in producer(out, t_ns, k):
                    self._emit(self.resolved[name], self.pubs[name], msg, t_ns)
        self._now_ns = t_ns
        self._publish_clock(t_ns)
        self._last_out = out
        self.health.window.add(out)
        self.stages.add("outputs", time.monotonic() - began)

    def _table_messages(
        self, out: Any, t_ns: int, names: frozenset[str] | None
    ) -> list[tuple[str, Any]]:
        """The table's messages of ``names`` (None: all) in table order: the Float64 and Bool
        topics serialised by :class:`~drillstring_sim.node.state.ScalarEncoder`, joint_states
        by :class:`~drillstring_sim.node.state.JointStateEncoder`, the others built by
        topics.py (``output_messages``)."""
        scalars = self._scalar_encoder.names
        if names is None:
            names = self._table_names
        others = names - scalars - {JOINT_STATES}
        prefix = self.params.frame_prefix
        messages = output_messages(out, False, t_ns, others, prefix) if others else []
        encode = self._scalar_encoder.encode
        messages += [(name, encode(out, name)) for name in names & scalars]
        if JOINT_STATES in names:
            messages.append((JOINT_STATES, self._joint_encoder.encode(out, t_ns)))
        index = self._card_index
        messages.sort(key=lambda m: index[m[0]])
        return messages

    def _publish_profile(self, out: Any, t_ns: int, *, record: bool) -> bytes:
        if self._profile_encoder.n != len(out.lateral_u_m):
            self._profile_encoder = PathEncoder(len(out.lateral_u_m), self._profile_frame)
        data = self._profile_encoder.encode(out, t_ns)
        self.pubs[PROFILE_TOPIC].publish(data)
        if record:
            self._record(self.resolved[PROFILE_TOPIC], t_ns, data)
        return data

    def _publish_loop_first(self, out: Any, t_ns: int, k: int, began: float) -> None:
        """Synchronous lockstep: the same messages as the other modes, the loop's outputs
        (:data:`LOOP_OUTPUTS`, the ``loop`` producers) published first, then the rest; the
        bag gets them all afterwards in the usual order (the same bag)."""
        serialize = self._serialize
        recorded: list[tuple[tuple[int, ...], str, bytes]] = []  # (order, topic, data)
        topics_due, topic_names, profile_due = self._card.due(k)
        if topic_names is None:  # all of them
            topic_names = self._table_names
        loop_names = self._loop_topics & topic_names if topics_due else frozenset()
        table_index = self._card_index
        # 1. the loop's outputs
        if loop_names:
            for name, msg in self._table_messages(out, t_ns, loop_names):
                data = msg if isinstance(msg, bytes) else serialize(msg)
                self.pubs[name].publish(data)
                recorded.append(((1, table_index[name]), self.resolved[name], data))
        late_producers = []
        for i, producer in enumerate(self._extra_producers):
            if not self._loop_producers[i]:
                late_producers.append(i)
                continue
            for j, (name, msg) in enumerate(producer(out, t_ns, k)):
                data = msg if isinstance(msg, bytes) else serialize(msg)
                self.pubs[name].publish(data)
                recorded.append(((3, i, j), self.resolved[name], data))
        self.stages.add("loop_outputs", time.monotonic() - began)
        # 2. the rest of the period
        if self._state_encoder is not None:
            data = self._state_encoder.encode_state(out, t_ns)
            self.pubs[STATE_TOPIC].publish(data)
            recorded.append(((0,), self.state_topic, data))
        if topics_due:
            for name, msg in self._table_messages(out, t_ns, topic_names - loop_names):
                data = msg if isinstance(msg, bytes) else serialize(msg)
                self.pubs[name].publish(data)
                recorded.append(((1, table_index[name]), self.resolved[name], data))
        if profile_due:
            data = self._publish_profile(out, t_ns, record=False)
            recorded.append(((2,), self.resolved[PROFILE_TOPIC], data))
        for i in late_producers:
            for j, (name, msg) in enumerate(self._extra_producers[i](out, t_ns, k)):
                data = msg if isinstance(msg, bytes) else serialize(msg)
                self.pubs[name].publish(data)
                recorded.append(((3, i, j), self.resolved[name], data))
        # 3. the bag, in the order of the other modes
        if self.recorder is not None:
            recorded.sort(key=lambda r: r[0])
            for _, topic, data in recorded:
                self.recorder.write(topic, t_ns, data)
