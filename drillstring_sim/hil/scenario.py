"""HIL scenario files (``config/scenarios/*.yaml``): which case, which controllers, how long.

A scenario names a simulation case and the controller node(s) that close the loop::

    name: softtorque_kn
    description: free text (what is tested, expected result)
    case: ../cases/s2_8_kyllingstad.yaml   # relative to the scenario file; null: default case
    overrides: [numerics.element_length_m=50]   # config overrides (key=value), optional
    duration_s: 120.0                      # simulated time of each run
    analysis_start_s: 60.0                 # KPIs over [analysis_start_s, duration_s]
    controllers:
      - node: softtorque_node              # softtorque_node | ahc_node | autodriller_node |
                                           # example_controller
        parameters: {accel_max_rad_s2: 50.0}   # ROS parameters of the node, optional
    gains: text saying where the gains come from (e.g. "automatic, from /sim/config")

Validated at load: every error names the key, the value and what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

__all__ = ["COMMAND_TOPICS", "ControllerSpec", "Scenario", "ScenarioError", "load_scenario"]

# controller node -> the sim_node input topic it commands (the lockstep waits for it)
COMMAND_TOPICS: dict[str, str] = {
    "softtorque_node": "rotary_speed_cmd",
    "ahc_node": "compensator/force_cmd",
    "autodriller_node": "drawworks/block_velocity_cmd",
    "example_controller": "rotary_speed_cmd",
}
_KEYS = {
    "name",
    "description",
    "case",
    "overrides",
    "duration_s",
    "analysis_start_s",
    "controllers",
    "gains",
}


class ScenarioError(ValueError):
    """A scenario file that cannot be used (the message names the key and the value)."""


@dataclass(frozen=True)
class ControllerSpec:
    node: str
    parameters: dict[str, Any] = field(default_factory=dict)

    @property
    def command_topic(self) -> str:
        return COMMAND_TOPICS[self.node]


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    case: Path | None
    overrides: tuple[str, ...]
    duration_s: float
    analysis_start_s: float
    controllers: tuple[ControllerSpec, ...]
    gains: str
    path: Path

    def controller(self, node: str) -> ControllerSpec | None:
        """The scenario's controller ``node`` (None: not in the scenario)."""
        return next((c for c in self.controllers if c.node == node), None)

    @property
    def command_topics(self) -> list[str]:
        """The command topics of the controllers, each once, in order."""
        return list(dict.fromkeys(c.command_topic for c in self.controllers))


def _number(data: dict, key: str, where: str, low: float, default: float | None = None) -> float:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where}: {key} = {value!r} is not a number")
    if not math.isfinite(value) or value < low:
        raise ScenarioError(f"{where}: {key} = {value!r} must be finite and >= {low:g}")
    return float(value)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    path = Path(path)
    where = str(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read the scenario ({exc.strerror or exc})") from exc
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{where}: not valid YAML ({str(exc).splitlines()[0]})") from exc
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: a scenario is a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise ScenarioError(
            f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(_KEYS))}"
        )
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{where}: name = {name!r} must be a non-empty string")
    case = data.get("case")
    case_path: Path | None = None
    if case is not None:
        if not isinstance(case, str):
            raise ScenarioError(f"{where}: case = {case!r} must be a path or null")
        case_path = (path.parent / case).resolve()
        if not case_path.is_file():
            raise ScenarioError(f"{where}: case = {case!r}: no such file {str(case_path)!r}")
    overrides = data.get("overrides") or []
    if not isinstance(overrides, list) or not all(
        isinstance(o, str) and "=" in o for o in overrides
    ):
        raise ScenarioError(f"{where}: overrides = {overrides!r} must be a list of 'key=value'")
    duration = _number(data, "duration_s", where, 0.01)
    start = _number(data, "analysis_start_s", where, 0.0, 0.0)
    if not start < duration:
        raise ScenarioError(
            f"{where}: analysis_start_s = {start!r} must be < duration_s = {duration!r}"
        )
    raw = data.get("controllers")
    if not isinstance(raw, list) or not raw:
        raise ScenarioError(f"{where}: controllers = {raw!r} must be a non-empty list")
    controllers = []
    for i, entry in enumerate(raw):
        if not isinstance(entry, dict) or entry.get("node") not in COMMAND_TOPICS:
            raise ScenarioError(
                f"{where}: controllers.{i} = {entry!r}: needs node: one of "
                f"{', '.join(COMMAND_TOPICS)}"
            )
        params = entry.get("parameters") or {}
        if not isinstance(params, dict):
            raise ScenarioError(f"{where}: controllers.{i}.parameters = {params!r} not a mapping")
        if entry["node"] == "autodriller_node":
            # the auto-driller's parameters are checked here (names, types, ranges): the bench
            # replays its law from them (hil/autodriller_replay.py)
            from drillstring_sim.control.autodriller import parameter_values

            try:
                parameter_values(params)
            except ValueError as exc:
                raise ScenarioError(f"{where}: controllers.{i}.parameters: {exc}") from None
        controllers.append(ControllerSpec(entry["node"], dict(params)))
    topics = [c.command_topic for c in controllers]
    if len(set(topics)) != len(topics):
        raise ScenarioError(f"{where}: two controllers command the same topic ({topics})")
    gains = data.get("gains", "")
    description = data.get("description", "")
    return Scenario(
        name=name,
        description=str(description).strip(),
        case=case_path,
        overrides=tuple(overrides),
        duration_s=duration,
        analysis_start_s=start,
        controllers=tuple(controllers),
        gains=str(gains).strip(),
        path=path.resolve(),
    )
