"""Replay the auto-driller on the surface signals a bag recorded: its state, sample by sample.

autodriller_node keeps its procedure (pick-up, tare, tag, drilling, drill-off), its tare and
its surface WOB to itself; the bag holds only what sim_node published and received. The law is
a pure function of its samples (control/autodriller.py), and in a lockstep run every sample it
got is a ``joint_states`` message of the bag, so a fresh law built from the same parameters and
the same ``/sim/config`` (:func:`drillstring_sim.control.autodriller.from_parameters`) and fed
those messages in order goes through exactly the same states. The replay checks that claim:
its commands must equal the ``drawworks/block_velocity_cmd`` messages the node sent
(``commands_match``), else the replay is not what the node did (e.g. a real-time run, where
samples can be dropped) and says so.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drillstring_sim.control.autodriller import AutoDriller, from_parameters

__all__ = ["COMMAND_TOPIC", "JOINT_STATES", "Replay", "replay_autodriller", "replay_from_topics"]

JOINT_STATES = "joint_states"
COMMAND_TOPIC = "drawworks/block_velocity_cmd"


@dataclass
class Replay:
    """The auto-driller's state at every sample of a run (arrays on the samples' stamps)."""

    t_s: np.ndarray
    phase: list[str]
    mode: list[str]
    surface_wob_n: np.ndarray
    wob_setpoint_n: np.ndarray
    command_m_s: np.ndarray
    hook_load_n: np.ndarray
    block_position_m: np.ndarray
    top_drive_speed_rad_s: np.ndarray
    law: AutoDriller
    recorded_commands: int = 0
    commands_match: bool = False
    command_max_difference_m_s: float = float("nan")
    events: list[tuple[float, str]] = field(default_factory=list)

    def mask(self, phase: str) -> np.ndarray:
        """Samples in ``phase``."""
        return np.array([p == phase for p in self.phase], dtype=bool)

    def first_time(self, phase: str) -> float | None:
        """Sim time of the first sample in ``phase`` (None: never)."""
        idx = np.flatnonzero(self.mask(phase))
        return float(self.t_s[idx[0]]) if idx.size else None


def _topic(topics: Mapping[str, Any], name: str) -> Any:
    matches = [t for t in topics if t.strip("/") == name or t.endswith("/" + name)]
    return topics[min(matches, key=len)] if matches else None


def _joint(names: list[str], name: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise ValueError(f"joint_states has no joint {name!r} (joints: {names})") from None


def replay_autodriller(
    bag: Path | str, config: Mapping[str, Any], parameters: Mapping[str, Any]
) -> Replay:
    """Feed a bag's ``joint_states`` to a fresh auto-driller built from ``parameters``.

    ``config`` is the resolved configuration mapping (what ``/sim/config`` carried);
    ``parameters`` the node's (a scenario's ``controllers[].parameters``).
    """
    from drillstring_sim.bag import read_bag
    from drillstring_sim.bag.reader import topic_names

    names = [
        n for n in topic_names(Path(bag)) if _topic({n: None}, JOINT_STATES) is not None or
        _topic({n: None}, COMMAND_TOPIC) is not None
    ]  # fmt: skip
    topics = read_bag(Path(bag), topics=names, float64_arrays=True)
    return replay_from_topics(topics, config, parameters, source=str(bag))


def replay_from_topics(
    topics: Mapping[str, Any],
    config: Mapping[str, Any],
    parameters: Mapping[str, Any],
    source: str = "bag",
) -> Replay:
    """:func:`replay_autodriller` on topics already read (``read_bag``; the command topic may
    come as ``float64_arrays``)."""
    bag = source
    joints = _topic(topics, JOINT_STATES)
    if joints is None or not joints.messages:
        raise ValueError(f"{bag}: no joint_states messages to replay")
    law = from_parameters(config, parameters)
    names = list(joints.messages[0].name)
    b, d = _joint(names, "block"), _joint(names, "top_drive")
    n = len(joints.messages)
    t = np.empty(n)
    wob = np.empty(n)
    setpoint = np.empty(n)
    command = np.empty(n)
    hook = np.empty(n)
    block = np.empty(n)
    speed = np.empty(n)
    phase: list[str] = []
    mode: list[str] = []
    for i, msg in enumerate(joints.messages):
        # the node's own conversion (node/controllers.py ControllerNode.sample), bit for bit
        stamp = (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) * 1e-9
        m = {
            "hook_load_n": float(msg.effort[b]),
            "block_position_m": float(msg.position[b]),
            "block_velocity_m_s": float(msg.velocity[b]),
            "surface_torque_nm": float(msg.effort[d]),
            "top_drive_speed_rad_s": float(msg.velocity[d]),
        }
        command[i] = law.update(stamp, m)["block_velocity_cmd_m_s"]
        tr = law.trace
        t[i] = stamp
        wob[i] = tr.surface_wob_n
        setpoint[i] = tr.wob_setpoint_n
        hook[i] = m["hook_load_n"]
        block[i] = m["block_position_m"]
        speed[i] = m["top_drive_speed_rad_s"]
        phase.append(tr.phase)
        mode.append(tr.mode)
    replay = Replay(
        t_s=t,
        phase=phase,
        mode=mode,
        surface_wob_n=wob,
        wob_setpoint_n=setpoint,
        command_m_s=command,
        hook_load_n=hook,
        block_position_m=block,
        top_drive_speed_rad_s=speed,
        law=law,
        events=list(law.events),
    )
    sent = _topic(topics, COMMAND_TOPIC)
    recorded = None
    if sent is not None and getattr(sent, "data", None) is not None:
        recorded = np.asarray(sent.data, dtype=float)
    elif sent is not None and sent.messages:
        recorded = np.array([float(m.data) for m in sent.messages])
    if recorded is not None and recorded.size:
        replay.recorded_commands = int(recorded.size)
        replay.command_max_difference_m_s = _command_difference(command, recorded)
        replay.commands_match = replay.command_max_difference_m_s == 0.0
    return replay


def _command_difference(replayed: np.ndarray, recorded: np.ndarray) -> float:
    """Largest difference between the replayed answers and the recorded commands.

    The node sends one or more initial commands before the first sample, then one answer per
    sample; the answer to the last sample is in the bag only when it came before the stop. So
    the answers are the last ``n`` recorded commands, or the last ``n - 1`` (the last answer
    missing): the alignment that fits is taken.
    """
    n = replayed.size
    best = float("nan")
    for answered in (n, n - 1):
        if answered < 1 or recorded.size < answered + 1:
            continue
        diff = float(np.max(np.abs(replayed[:answered] - recorded[recorded.size - answered :])))
        if not diff >= best:  # the first finite one, then any smaller
            best = diff
    return best
