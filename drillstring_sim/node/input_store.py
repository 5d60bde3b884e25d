"""The latest-input store of ``sim_node``: the newest valid value of each input topic.

The input callbacks (:meth:`InputStore.accept` / :meth:`InputStore.reject`, from the executor
or the stepping thread's :class:`~drillstring_sim.node.input_poll.InputPoller`) write into it;
the stepping thread copies the values at the start of each period (:meth:`InputStore.take`);
/diagnostics reads the per-topic counts (:meth:`InputStore.summary`: received, rejected,
superseded, age, stale). The store keeps only the latest value of a topic: a value replaced
before the model took it is counted as superseded, not queued.
"""

from __future__ import annotations

import dataclasses
import threading

from drillstring_sim.node import diagnostics as diag

__all__ = ["InputStore"]


@dataclasses.dataclass
class _Slot:
    fields: dict[str, float] | None = None  # StepInputs field -> value; None: not yet received
    arrival: float = 0.0  # monotonic time of the last accepted message
    applied_arrival: float = -1.0  # arrival of the value the model last took
    received: int = 0
    rejected: int = 0
    rejected_reported: int = 0
    last_rejection: str = ""
    # input bursts: values replaced by a newer one before the model took them (the store keeps
    # only the latest value of a topic per period), and the window's counts
    superseded: int = 0
    superseded_reported: int = 0
    received_reported: int = 0


class InputStore:
    """Latest valid value of each input topic; shared by callbacks and the stepping thread.

    Every method takes the lock; the stepping thread holds it only to copy the values.
    """

    def __init__(self, topics: list[str], stale_timeout_s: float) -> None:
        self._lock = threading.Lock()
        self._slots = {t: _Slot() for t in topics}
        self.stale_timeout_s = stale_timeout_s

    def accept(self, topic: str, fields: dict[str, float], arrival: float) -> None:
        """Store a validated value."""
        with self._lock:
            slot = self._slots[topic]
            if slot.fields is not None and slot.arrival != slot.applied_arrival:
                slot.superseded += 1
            slot.fields = dict(fields)
            slot.arrival = arrival
            slot.received += 1

    def reject(self, topic: str, reason: str) -> int:
        """Count a rejected message; returns the topic's rejected count."""
        with self._lock:
            slot = self._slots[topic]
            slot.rejected += 1
            slot.last_rejection = reason
            return slot.rejected

    def take(self) -> tuple[dict[str, float], float | None]:
        """The StepInputs fields of every topic that has published, and the arrival time of
        the newest value not applied before (None when no new value is taken)."""
        fields: dict[str, float] = {}
        newest: float | None = None
        with self._lock:
            for slot in self._slots.values():
                if slot.fields is None:
                    continue
                fields.update(slot.fields)
                if slot.arrival != slot.applied_arrival:
                    slot.applied_arrival = slot.arrival
                    newest = slot.arrival if newest is None else max(newest, slot.arrival)
        return fields, newest

    def summary(self, now: float) -> diag.InputsSummary:
        """Per-topic state for /diagnostics; starts a new rejection window."""
        reports = []
        with self._lock:
            for topic, slot in self._slots.items():
                age = None if slot.fields is None else now - slot.arrival
                reports.append(
                    diag.InputReport(
                        topic=topic,
                        received=slot.received,
                        rejected=slot.rejected,
                        rejected_in_window=slot.rejected - slot.rejected_reported,
                        age_s=age,
                        stale=age is not None and age > self.stale_timeout_s,
                        last_rejection=slot.last_rejection,
                        received_in_window=slot.received - slot.received_reported,
                        superseded=slot.superseded,
                        superseded_in_window=slot.superseded - slot.superseded_reported,
                    )
                )
                slot.rejected_reported = slot.rejected
                slot.received_reported = slot.received
                slot.superseded_reported = slot.superseded
        return diag.InputsSummary(reports)
