"""The storm of ``drillstring-sim chaos``: a reproducible random plan of what is thrown at the node.

:func:`make_plan` draws, from a seed, every action of a chaos run and its time (seconds after
the storm begins); the same seed and options give the same plan (:meth:`Plan.digest`). No ROS
and no node here: :mod:`.chaos` carries the plan out, :mod:`.chaos_inputs` publishes its input
streams.

What a plan holds (``Action.kind``):

- ``inputs``: a stream on one input topic for a while, at 5 Hz to 5 kHz (bursts), through a
  publisher of one of the twelve QoS combinations (reliability x durability x history), with
  values of one pattern: ``valid`` (in the configuration's ranges: mostly near an operating
  point, a share anywhere in the range), ``nan``, ``inf``, ``out_of_range``, ``burst`` (valid
  values at 1-5 kHz), ``mixed`` (all of them);
- ``silence``: no input from the storm for longer than any ``stale_timeout_s`` it sets;
- ``service``: ``~/pause`` (true or false), ``~/step``, ``~/reset``, ``~/snapshot``,
  ``~/restore``;
- ``lifecycle``: ``deactivate``, ``activate``, ``cleanup``, ``configure`` (by label, by id, or
  through ``ros2 lifecycle set``), whatever the node's state (a transition the state does not
  have must be refused);
- ``param``: live parameters with valid values (``time_scale``, ``clock_mode`` among the three
  modes, ``lockstep_*``, ``stale_timeout_s``, ``publish_at``, ``status_period_s``) and invalid
  ones (out of range, wrong type, unknown choice), read-only ones, an undeclared one, the
  deletion of a live one; through the parameter service or ``ros2 param set``. A switch to
  ``fast`` is followed within two seconds by one out of it (the bag grows ten times faster);
- ``controller``: with the reference controllers, SIGKILL then a restart, SIGSTOP for seconds
  then SIGCONT or a restart, SIGTERM or SIGINT (a clean stop) then a restart;
- ``sync_stall``: with the controllers, the node put in synchronous lockstep on
  ``softtorque_node``'s command (a short ``lockstep_timeout_s``), then that controller stopped
  (SIGSTOP) for seconds: the node must go on stepping, each wait ended at the timeout and
  counted, then resumed;
- ``starve``: the node's threads pinned to one core with processes spinning on it;
- ``subscriber``: a subscription on an output with a random QoS, some incompatible with the
  node's publisher (reported by the node);
- several of the calls above at one instant (``group``), to run concurrently.

A first part of the run goes through a deck that holds every kind and variant once (so that even
a 20 s run covers them); random draws fill the rest.
"""

from __future__ import annotations

import hashlib
import json
import math
import random
from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any

INPUT_TOPICS: tuple[str, ...] = (
    "platform/heave",
    "platform/drift",
    "rotary_speed_cmd",
    "compensator/force_cmd",
)
PATTERNS: tuple[str, ...] = ("valid", "nan", "inf", "out_of_range", "burst", "mixed")
RELIABILITY = ("reliable", "best_effort")
DURABILITY = ("volatile", "transient_local")
HISTORY = ("keep_last_1", "keep_last_10", "keep_all")
QOS_COMBOS: tuple[tuple[str, str, str], ...] = tuple(
    (r, d, h) for r in RELIABILITY for d in DURABILITY for h in HISTORY
)
SERVICES: tuple[str, ...] = ("pause", "step", "reset", "snapshot", "restore")
TRANSITIONS: tuple[str, ...] = ("deactivate", "activate", "cleanup", "configure")
# lifecycle_msgs/msg/Transition ids of the transitions above
TRANSITION_IDS: dict[str, int] = {"configure": 1, "cleanup": 2, "activate": 3, "deactivate": 4}
CLOCK_MODES: tuple[str, ...] = ("real_time", "lockstep", "fast")
CONTROLLER_FAULTS: tuple[str, ...] = (
    "sigkill",
    "sigstop_resume",
    "sigstop_restart",
    "sigterm",
    "sigint",
)
CONTROLLERS: dict[str, str] = {  # controller node -> the input topic it commands
    "softtorque_node": "rotary_speed_cmd",
    "ahc_node": "compensator/force_cmd",
}
# output subscriptions: (topic, reliability, durability); transient local cannot match the
# node's volatile publishers, reliable cannot match /clock's best-effort one
SUBSCRIBERS: tuple[tuple[str, str, str, bool], ...] = (
    ("wob", "reliable", "volatile", True),
    ("joint_states", "best_effort", "volatile", True),
    ("bit/speed", "reliable", "transient_local", False),
    ("/clock", "reliable", "volatile", False),
    ("sim/applied_inputs", "best_effort", "transient_local", False),
)
# parameter sets drawn at random (weights by repetition)
PARAM_CATEGORIES: tuple[str, ...] = (
    *("valid", "valid", "valid", "clock_mode", "invalid", "invalid"),
    *("read_only", "undeclared", "delete"),
)
STALE_TIMEOUT_MAX_S = 2.0  # the largest stale_timeout_s a plan sets
FAST_MAX_S = 2.0  # a plan leaves clock_mode fast within this long
MAX_BURST_HZ = 5000.0


@dataclass(frozen=True)
class Action:
    """One thing thrown at the node, ``t_s`` seconds after the storm begins."""

    t_s: float
    kind: str
    args: dict[str, Any] = field(default_factory=dict)
    group: int = 0  # actions of one nonzero group start at once, each in its own thread

    def label(self) -> str:
        """What the report counts this action as (kind and variant)."""
        a = self.args
        if self.kind == "inputs":
            return f"inputs {a['pattern']}"
        if self.kind == "service":
            if a["name"] == "pause":
                return f"service pause {'true' if a['data'] else 'false'}"
            return f"service {a['name']}"
        if self.kind == "lifecycle":
            return f"lifecycle {a['transition']} ({a['by']})"
        if self.kind == "param":
            return f"param {a['category']}" + (" (cli)" if a["via"] == "cli" else "")
        if self.kind == "controller":
            return f"controller {a['fault']}"
        if self.kind == "subscriber":
            return "subscriber " + ("compatible" if a["compatible"] else "incompatible")
        return self.kind


@dataclass
class PlanOptions:
    """What a plan may contain besides the always-present storm."""

    duration_s: float
    seed: int
    controllers: bool = False  # controller faults (the reference controllers are running)
    cli: bool = False  # a share of the lifecycle and parameter calls through the ros2 CLI
    starve: bool = True
    rate_per_s: float = 2.0  # random actions per second after the deck
    input_topics: tuple[str, ...] = INPUT_TOPICS


@dataclass
class Plan:
    """A drawn storm: its options and its actions in time order."""

    options: PlanOptions
    actions: list[Action]
    limits: dict[str, float]  # |value| allowed per StepInputs field (out_of_range beyond it)

    def digest(self) -> str:
        """A short fingerprint: the same seed and options give the same digest."""
        data = json.dumps([asdict(a) for a in self.actions], sort_keys=True, default=float).encode()
        return hashlib.sha256(data).hexdigest()[:16]

    def counts(self) -> dict[str, int]:
        """How many actions of each kind and variant (Action.label)."""
        return dict(sorted(Counter(a.label() for a in self.actions).items()))

    def to_json(self) -> dict[str, Any]:
        """The plan as plain data (for the input worker and the report)."""
        return {
            "options": {**asdict(self.options), "input_topics": list(self.options.input_topics)},
            "limits": self.limits,
            "actions": [asdict(a) for a in self.actions],
        }


# StepInputs fields of each input topic
TOPIC_FIELDS: dict[str, tuple[str, ...]] = {
    "platform/heave": ("heave_m",),
    "platform/drift": ("drift_x_m", "drift_y_m"),
    "rotary_speed_cmd": ("rotary_speed_rad_s",),
    "compensator/force_cmd": ("compensator_force_n",),
    "drawworks/block_velocity_cmd": ("block_velocity_m_s",),
}
# an operating point and a spread (fraction of the range) for most valid values
_NOMINAL: dict[str, tuple[float, float]] = {
    "heave_m": (0.0, 0.3),
    "drift_x_m": (0.15, 0.1),
    "drift_y_m": (0.0, 0.05),
    "rotary_speed_rad_s": (0.2, 0.1),
    "compensator_force_n": (0.0, 0.2),
    "block_velocity_m_s": (0.0, 0.2),
}
WIDE_SHARE = 0.2  # of the valid values: anywhere in the range


def valid_value(rng: random.Random, fld: str, limit: float) -> float:
    """A value in the configuration's range of ``fld`` (|value| <= ``limit``)."""
    if rng.random() < WIDE_SHARE:
        return rng.uniform(-limit, limit)
    centre, spread = _NOMINAL.get(fld, (0.0, 0.2))
    return max(-limit, min(limit, limit * (centre + rng.uniform(-spread, spread))))


def bad_value(rng: random.Random, kind: str, limit: float) -> float:
    """A value the node must reject: ``nan``, ``inf`` (either sign) or ``out_of_range``."""
    if kind == "nan":
        return math.nan
    if kind == "inf":
        return math.inf if rng.random() < 0.5 else -math.inf
    return rng.choice((-1.0, 1.0)) * limit * rng.uniform(1.001, 100.0)


class _Drawer:
    def __init__(self, opts: PlanOptions, rng: random.Random) -> None:
        self.o = opts
        self.rng = rng
        self.group = 0
        self.qos_next = 0

    def qos(self) -> dict[str, str]:
        r, d, h = QOS_COMBOS[self.qos_next % len(QOS_COMBOS)]
        self.qos_next += 1
        return {"reliability": r, "durability": d, "history": h}

    def inputs(self, pattern: str | None = None, topic: str | None = None) -> tuple[str, dict]:
        rng = self.rng
        pattern = pattern or rng.choice(PATTERNS)
        if pattern == "burst":
            rate = rng.uniform(1000.0, MAX_BURST_HZ)
            duration = rng.uniform(0.2, 1.0)
        else:
            rate = rng.choice((5.0, 20.0, 50.0, 100.0, 200.0, 500.0))
            duration = rng.uniform(0.5, 4.0)
        return "inputs", {
            "topic": topic or rng.choice(self.o.input_topics),
            "pattern": pattern,
            "rate_hz": round(rate, 1),
            "duration_s": round(duration, 3),
            "qos": self.qos(),
            "seed": rng.getrandbits(32),
        }

    def service(self, name: str | None = None, data: bool | None = None) -> tuple[str, dict]:
        name = name or self.rng.choice(SERVICES)
        args: dict[str, Any] = {"name": name}
        if name == "pause":
            args["data"] = self.rng.random() < 0.5 if data is None else data
        return "service", args

    def lifecycle(self, transition: str | None = None, by: str | None = None) -> tuple[str, dict]:
        transition = transition or self.rng.choice(TRANSITIONS)
        ways = ["label", "id"] + (["cli"] if self.o.cli else [])
        by = by or self.rng.choice(ways)
        return "lifecycle", {"transition": transition, "by": by, "id": TRANSITION_IDS[transition]}

    def param(self, category: str | None = None) -> tuple[str, dict]:
        rng = self.rng
        category = category or rng.choice(PARAM_CATEGORIES)
        if category == "valid":
            name, value = rng.choice(
                (
                    ("time_scale", round(math.exp(rng.uniform(math.log(0.25), math.log(4))), 3)),
                    ("lockstep_periods", rng.randint(1, 20)),
                    ("lockstep_timeout_s", round(rng.uniform(0.1, 1.0), 3)),
                    ("lockstep_wait_for", rng.choice(([], ["rotary_speed_cmd"]))),
                    ("stale_timeout_s", round(rng.uniform(0.2, STALE_TIMEOUT_MAX_S), 3)),
                    ("publish_at", rng.choice(("deadline", "computed"))),
                    ("status_period_s", float(rng.randint(1, 10))),
                    ("time_scale", 1.0),
                )
            )
        elif category == "clock_mode":
            return "param", _clock_mode(rng.choice(CLOCK_MODES))
        elif category == "invalid":
            name, value = rng.choice(
                (
                    ("time_scale", rng.choice((0.0, -1.0, 1000.0, math.nan, math.inf))),
                    ("time_scale", "fast"),
                    ("time_scale", True),
                    ("lockstep_periods", rng.choice((0, -5, 2_000_000))),
                    ("lockstep_periods", 1.5),
                    ("lockstep_wait_for", rng.choice((["wob"], ["no/such/topic"]))),
                    ("clock_mode", rng.choice(("warp", ""))),
                    ("publish_at", "later"),
                    ("stale_timeout_s", rng.choice((0.0, -1.0))),
                    ("duration_s", -1.0),
                    ("status_period_s", -3.0),
                    ("on_solver_error", "explode"),
                )
            )
        elif category == "read_only":
            name, value = rng.choice(
                (
                    ("publish_rate_hz", 50.0),
                    ("record", False),
                    ("bag_dir", "/tmp/elsewhere"),
                    ("compact_state", True),
                    ("thread_priority", 10),
                    ("config_file", "other.yaml"),
                )
            )
        elif category == "undeclared":
            name, value = "warp_drive", rng.choice((1, 2.5, "on"))
        else:  # delete: a parameter set to NOT_SET
            name, value = rng.choice(("time_scale", "lockstep_periods", "clock_mode")), None
        via = "cli" if self.o.cli and category != "delete" and rng.random() < 0.25 else "service"
        return "param", {"category": category, "name": name, "value": value, "via": via}

    def controller(self, fault: str | None = None) -> tuple[str, dict]:
        rng = self.rng
        fault = fault or rng.choice(CONTROLLER_FAULTS)
        return "controller", {
            "fault": fault,
            "node": rng.choice(tuple(CONTROLLERS)),
            "hold_s": round(rng.uniform(0.5, 4.0), 3),
            "restart_after_s": round(rng.uniform(0.2, 2.0), 3),
        }

    def sync_stall(self) -> tuple[str, dict]:
        return "sync_stall", {
            "hold_s": round(self.rng.uniform(1.5, 3.0), 3),
            "timeout_s": round(self.rng.uniform(0.2, 0.5), 3),
        }

    def starve(self) -> tuple[str, dict]:
        return "starve", {"duration_s": round(self.rng.uniform(1.0, 4.0), 3), "spinners": 2}

    def silence(self) -> tuple[str, dict]:
        return "silence", {"duration_s": round(self.rng.uniform(4.5, 7.0), 3)}

    def subscriber(self, index: int | None = None) -> tuple[str, dict]:
        i = self.rng.randrange(len(SUBSCRIBERS)) if index is None else index
        topic, rel, dur, compatible = SUBSCRIBERS[i]
        return "subscriber", {
            "topic": topic,
            "reliability": rel,
            "durability": dur,
            "compatible": compatible,
            "duration_s": round(self.rng.uniform(1.0, 5.0), 3),
        }

    def call(self) -> tuple[str, dict]:
        pick = self.rng.random()
        if pick < 0.45:
            return self.service()
        if pick < 0.75:
            return self.param()
        return self.lifecycle()

    def deck(self) -> list[tuple[str, dict] | list[tuple[str, dict]]]:
        """Every kind and variant once (a list entry: a concurrent group)."""
        o = self.o
        items: list[tuple[str, dict] | list[tuple[str, dict]]] = []
        for i, pattern in enumerate(PATTERNS):
            items.append(self.inputs(pattern, o.input_topics[i % len(o.input_topics)]))
        while self.qos_next < len(QOS_COMBOS):  # every QoS combination at least once
            items.append(self.inputs("valid"))
        items += [self.service(name) for name in SERVICES if name != "pause"]
        items += [self.service("pause", True), self.service("pause", False)]
        for t in TRANSITIONS:
            items.append(self.lifecycle(t, "label"))
        items += [self.lifecycle("activate", "id"), self.lifecycle("configure", "id")]
        if o.cli:
            items += [self.lifecycle("deactivate", "cli"), self.lifecycle("activate", "cli")]
        for category in ("valid", "invalid", "read_only", "undeclared", "delete"):
            items.append(self.param(category))
        for mode in ("lockstep", "real_time", "fast"):
            items.append(("param", _clock_mode(mode)))
        items += [self.subscriber(i) for i in range(len(SUBSCRIBERS))]
        if o.controllers:
            items += [self.controller(f) for f in CONTROLLER_FAULTS]
            items.append(self.sync_stall())
        if o.starve:
            items.append(self.starve())
        items.append([self.call() for _ in range(4)])
        return items


def make_plan(opts: PlanOptions, limits: dict[str, float]) -> Plan:
    """Draw the storm of a chaos run (see the module docstring); deterministic in ``opts``."""
    if not opts.duration_s > 0:
        raise ValueError(f"duration_s must be > 0, got {opts.duration_s}")
    rng = random.Random(opts.seed)
    drawer = _Drawer(opts, rng)
    end = max(opts.duration_s - 1.0, 0.5 * opts.duration_s)  # the last second stays quiet
    raw: list[tuple[float, tuple[str, dict] | list[tuple[str, dict]]]] = []
    deck = drawer.deck()
    rng.shuffle(deck)
    span = 0.7 * end
    for i, item in enumerate(deck):
        raw.append((span * (i + rng.random()) / len(deck), item))
    # one silence after the deck (the inputs have published by then), more at random later
    silence = drawer.silence()
    raw.append((max(0.72 * end, end - silence[1]["duration_s"] - 0.5), silence))
    t = 0.0
    while True:  # the random rest, Poisson arrivals over the whole storm
        t += rng.expovariate(opts.rate_per_s)
        if t >= end:
            break
        pick = rng.random()
        if pick < 0.35:
            item: Any = drawer.inputs()
        elif pick < 0.80:
            item = drawer.call()
        elif pick < 0.85:
            item = [drawer.call() for _ in range(rng.randint(2, 5))]
        elif pick < 0.88:
            item = drawer.subscriber()
        elif pick < 0.91:
            item = drawer.param("clock_mode")
        elif pick < 0.92:
            item = drawer.silence()
            if t < 0.3 * end or _overlaps_silence(raw, t, item[1]["duration_s"]):
                continue  # not before the inputs have published, not over another silence
        elif pick < 0.925:
            item = drawer.starve() if opts.starve else drawer.call()
        elif pick < 0.935 and opts.controllers:
            item = drawer.sync_stall()
        else:
            item = drawer.controller() if opts.controllers else drawer.inputs()
        raw.append((t, item))
    actions: list[Action] = []
    for t_s, item in raw:
        entries = item if isinstance(item, list) else [item]
        group = 0
        if isinstance(item, list):
            drawer.group += 1
            group = drawer.group
        for kind, args in entries:
            actions.append(Action(round(t_s, 4), kind, args, group))
            if kind == "param" and args["name"] == "clock_mode" and args["value"] == "fast":
                back = rng.choice(("real_time", "lockstep"))
                actions.append(
                    Action(round(t_s + rng.uniform(0.5, FAST_MAX_S), 4), "param", _clock_mode(back))
                )
    actions.sort(key=lambda a: (a.t_s, a.group))
    actions = _clear_silences(actions)
    return Plan(opts, actions, dict(limits))


def _overlaps_silence(raw: list[tuple[float, Any]], t: float, duration: float) -> bool:
    """Whether [t, t + duration] comes within a second of a silence already drawn."""
    for u, item in raw:
        if not isinstance(item, list) and item[0] == "silence":
            if t < u + item[1]["duration_s"] + 1.0 and t + duration > u - 1.0:
                return True
    return False


def _clock_mode(mode: str) -> dict[str, Any]:
    return {"category": "clock_mode", "name": "clock_mode", "value": mode, "via": "service"}


def _clear_silences(actions: list[Action]) -> list[Action]:
    """Input streams moved out of the silences (a silence is the storm publishing nothing)."""
    silences = sorted(silence_windows(actions))
    out = []
    for a in actions:
        if a.kind == "inputs":
            t0, d = a.t_s, a.args["duration_s"]
            moved = True
            while moved:  # start after every silence it overlaps
                moved = False
                for s0, s1 in silences:
                    if t0 < s1 and t0 + d > s0:
                        t0, moved = s1 + 0.05, True
            a = Action(round(t0, 4), a.kind, a.args, a.group)
        out.append(a)
    out.sort(key=lambda a: (a.t_s, a.group))
    return out


def silence_windows(actions: list[Action]) -> list[tuple[float, float]]:
    """The storm's silences (start, end), seconds after the storm began."""
    return [(a.t_s, a.t_s + a.args["duration_s"]) for a in actions if a.kind == "silence"]
