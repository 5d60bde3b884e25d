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
        parameters: {impedance_factor: 1.0}   # ROS parameters of the node, optional
    gains: text saying where the gains come from (e.g. "automatic, from /sim/config")
    nameplate: {compensator.initial_pressure_pa: 1.2}   # optional: the controllers' nameplate
                                           # differs from the plant (factors on config keys)
    variants:                              # optional: several controlled runs, one baseline
      - name: kT+20_B-30                   # each: sensor overrides (sensors.*: the variants
        overrides: [sensors.mru_noise_m=0.01]  # share the baseline), nameplate factors and
                                           # controller parameters of its own (on top)
        nameplate: {compensator.initial_pressure_pa: 1.2, compensator.damping_coefficient: 0.7}
        parameters: {ahc_node: {feedforward_gain: 1.0}}
    grid:                                  # optional, instead of variants: their product
      softtorque_node.impedance_factor: [0.7, 1.0, 2.0]
    targets:                               # optional: what the controlled run(s) must meet
      stick_fraction_max: 0.02             # (TARGETS; hil/kpis.py evaluates them)

Validated at load: every error names the key, the value and what is allowed. Controller
parameters are checked against the node's own table (control/parameters.py; example_controller:
its two), nameplate keys and overrides against the case's configuration, so a typo fails here
with the names that exist instead of running a default.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from drillstring_sim.control.parameters import NODE_PARAMETERS, ControllerParameter

__all__ = [
    "COMMAND_TOPICS",
    "TARGETS",
    "ControllerSpec",
    "Scenario",
    "ScenarioError",
    "Variant",
    "load_scenario",
]

# controller node -> the sim_node input topic it commands (the lockstep waits for it)
COMMAND_TOPICS: dict[str, str] = {
    "softtorque_node": "rotary_speed_cmd",
    "ahc_node": "compensator/force_cmd",
    "autodriller_node": "drawworks/block_velocity_cmd",
    "example_controller": "rotary_speed_cmd",
}
# the parameters of each node a scenario may set (example_controller: node/example_controller.py)
_EXAMPLE_PARAMETERS = (
    ControllerParameter("speed_rad_s", 5.0, 0.0, 100.0, "speed set-point (rad/s)"),
    ControllerParameter("gain", 0.5, 0.0, 100.0, "proportional gain"),
)
NODE_PARAMETER_TABLE: dict[str, tuple[ControllerParameter, ...]] = {
    **NODE_PARAMETERS,
    "example_controller": _EXAMPLE_PARAMETERS,
}
#: target name -> (KPI it bounds, "max" | "absmax" | "min" | "reduction" | "true", what it
#: means); the drilling ones (issue 19) bound the KPIs of hil/drilling.py
TARGETS: dict[str, tuple[str, str, str]] = {
    "stick_fraction_max": ("stick_fraction", "max", "stick fraction of the controlled run"),
    "severity_reduction_min": (
        "stick_slip_severity",
        "reduction",
        "relative reduction of the stick-slip severity against each baseline",
    ),
    "wob_heave_reduction_min": (
        "wob_heave_amplitude_n",
        "reduction",
        "relative reduction of the WOB amplitude at the heave frequency against the baseline",
    ),
    "bounce_events_max": ("bounce_events", "max", "bit bounces (entries into WOB = 0)"),
    "stroke_within_limits": ("stroke_within_limits", "true", "stroke inside its limits"),
    "speed_tracking_max": (
        "speed_tracking",
        "absmax",
        "|mean top-drive speed - set-point| / set-point of the controlled run",
    ),
    "stable": ("stable", "true", "no growing oscillation, no saturated actuator"),
    "wob_overshoot_pct_max": (
        "wob_overshoot_pct",
        "max",
        "the worst WOB step's overshoot beyond its set-point, % of the set-point",
    ),
    "wob_settling_s_max": (
        "wob_settling_s",
        "max",
        "the worst WOB step's settling time to +/-5 % of its set-point (s)",
    ),
    "wob_step_mean_error_pct_max": (
        "wob_step_mean_error_pct",
        "max",
        "the worst WOB step's |mean WOB over its second half - set-point|, % of the set-point",
    ),
    "wob_mean_error_pct_max": (
        "wob_mean_error_pct",
        "absmax",
        "|mean WOB - set-point| while drilling in the analysis window, % of the set-point",
    ),
    "block_travel_total_min_m": (
        "block_travel_total_m",
        "min",
        "the block lowered over the whole run, start minus end (m): the stand drilled",
    ),
    "drilloff_strength_error_pct_max": (
        "drilloff_strength_error_pct",
        "absmax",
        "|S the drill-off fit recovers from surface signals - S configured|, % of S configured",
    ),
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
    "nameplate",
    "variants",
    "grid",
    "targets",
}
_VARIANT_KEYS = {"name", "overrides", "nameplate", "parameters"}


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
class Variant:
    """One controlled run of a scenario: overrides of the plant (on top of the scenario's),
    nameplate factors for the controllers, and controller parameters (node -> {name: value},
    on top of the scenario's)."""

    name: str
    overrides: tuple[str, ...] = ()
    nameplate: dict[str, float] = field(default_factory=dict)
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)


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
    nameplate: dict[str, float] = field(default_factory=dict)
    variants: tuple[Variant, ...] = ()
    targets: dict[str, Any] = field(default_factory=dict)

    def controller(self, node: str) -> ControllerSpec | None:
        """The scenario's controller ``node`` (None: not in the scenario)."""
        return next((c for c in self.controllers if c.node == node), None)

    @property
    def command_topics(self) -> list[str]:
        """The command topics of the controllers, each once, in order."""
        return list(dict.fromkeys(c.command_topic for c in self.controllers))

    @property
    def runs(self) -> tuple[Variant, ...]:
        """The controlled runs: the variants, or one named ``controlled``."""
        return self.variants or (Variant("controlled"),)

    def controllers_of(self, variant: Variant) -> list[ControllerSpec]:
        """The controllers of one run: the scenario's parameters, the variant's on top, and
        the nameplate factors (the scenario's and the variant's, multiplied) as the nodes'
        ``nameplate_factors`` parameter (example_controller takes none)."""
        factors = dict(self.nameplate)
        for key, value in variant.nameplate.items():
            factors[key] = factors.get(key, 1.0) * value
        specs = []
        for c in self.controllers:
            params = {**c.parameters, **variant.parameters.get(c.node, {})}
            if factors and c.node in NODE_PARAMETERS:
                params["nameplate_factors"] = [f"{k}={v!r}" for k, v in factors.items()]
            specs.append(ControllerSpec(c.node, params))
        return specs

    def overrides_of(self, variant: Variant) -> list[str]:
        """The configuration overrides of one run (the scenario's, then the variant's)."""
        return [*self.overrides, *variant.overrides]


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
    ):  # the keys are checked with the case below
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
        unknown = sorted(set(entry) - {"node", "parameters"})
        if unknown:
            raise ScenarioError(
                f"{where}: controllers.{i}: unknown key(s) {', '.join(unknown)}; "
                "allowed: node, parameters"
            )
        params = entry.get("parameters") or {}
        _check_parameters(params, entry["node"], f"{where}: controllers.{i}.parameters")
        controllers.append(ControllerSpec(entry["node"], dict(params)))
    topics = [c.command_topic for c in controllers]
    if len(set(topics)) != len(topics):
        raise ScenarioError(f"{where}: two controllers command the same topic ({topics})")
    nodes = [c.node for c in controllers]
    config = _case_config(case_path, list(overrides), where)
    nameplate = _nameplate(data.get("nameplate"), config, f"{where}: nameplate", nodes)
    variants = _variants(data, config, case_path, list(overrides), nodes, where)
    targets = _targets(data.get("targets"), where)
    setpoint = float(config["top_drive"]["rotary_speed_rad_s"])
    for run in variants or (Variant("controlled"),):
        for c in controllers:
            sp = {**c.parameters, **run.parameters.get(c.node, {})}.get("speed_setpoint_rad_s")
            if sp is not None and sp >= 0.0 and sp != setpoint:
                raise ScenarioError(
                    f"{where}: {run.name}: {c.node} speed_setpoint_rad_s = {sp!r} differs from "
                    f"the case's top_drive.rotary_speed_rad_s = {setpoint!r}, the baseline's "
                    "speed: set that key (overrides) instead, so both runs share the set-point"
                )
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
        nameplate=nameplate,
        variants=variants,
        targets=targets,
    )


def _check_parameters(params: Any, node: str, where: str) -> None:
    if not isinstance(params, dict):
        raise ScenarioError(f"{where} = {params!r} is not a mapping")
    if node == "autodriller_node":
        # the auto-driller's own table (names, types, ranges): the bench replays its law from
        # these parameters (hil/autodriller_replay.py)
        from drillstring_sim.control.autodriller import parameter_values

        try:
            parameter_values(params)
        except ValueError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
        return
    table = {p.name: p for p in NODE_PARAMETER_TABLE[node]}
    unknown = sorted(set(params) - set(table))
    if unknown:
        raise ScenarioError(
            f"{where}: unknown parameter(s) {', '.join(unknown)} of {node}; "
            f"known: {', '.join(table)}"
        )
    for name, value in params.items():
        if name == "nameplate_factors":
            raise ScenarioError(f"{where}: set nameplate factors with the key nameplate")
        why = table[name].check(value)
        if why:
            raise ScenarioError(f"{where}: {why}")


def _case_config(case: Path | None, overrides: list[str], where: str) -> dict[str, Any]:
    """The resolved configuration mapping of the case with the overrides (checked)."""
    from drillstring_sim import config as config_mod

    try:
        cfg = config_mod.load_config(None if case is None else str(case), overrides)
    except config_mod.ConfigError as exc:
        raise ScenarioError(f"{where}: the case with its overrides: {exc}") from exc
    return config_mod.to_dict(cfg)


def _nameplate(raw: Any, config: dict[str, Any], where: str, nodes: list[str]) -> dict[str, float]:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ScenarioError(f"{where} = {raw!r} must map config keys to factors")
    if not any(n in NODE_PARAMETERS for n in nodes):
        raise ScenarioError(f"{where}: none of the controllers ({', '.join(nodes)}) takes one")
    from drillstring_sim.control import with_nameplate_factors

    try:
        with_nameplate_factors(config, raw)
    except ValueError as exc:
        raise ScenarioError(f"{where}: {exc}") from exc
    return {str(k): float(v) for k, v in raw.items()}


def _variants(
    data: dict[str, Any],
    config: dict[str, Any],
    case: Path | None,
    overrides: list[str],
    nodes: list[str],
    where: str,
) -> tuple[Variant, ...]:
    raw, grid = data.get("variants"), data.get("grid")
    if raw is not None and grid is not None:
        raise ScenarioError(f"{where}: give variants or grid, not both")
    if grid is not None:
        raw = _grid_variants(grid, nodes, f"{where}: grid")
    if raw is None:
        return ()
    if not isinstance(raw, list) or not raw:
        raise ScenarioError(f"{where}: variants = {raw!r} must be a non-empty list")
    out: list[Variant] = []
    for i, entry in enumerate(raw):
        at = f"{where}: variants.{i}"
        if not isinstance(entry, dict):
            raise ScenarioError(f"{at} = {entry!r} is not a mapping")
        unknown = sorted(set(entry) - _VARIANT_KEYS)
        if unknown:
            raise ScenarioError(
                f"{at}: unknown key(s) {', '.join(unknown)}; allowed: "
                f"{', '.join(sorted(_VARIANT_KEYS))}"
            )
        name = entry.get("name")
        if not isinstance(name, str) or not name or "/" in name or name in ("baseline",):
            raise ScenarioError(f"{at}: name = {name!r} must be a non-empty word (no '/')")
        extra = entry.get("overrides") or []
        if not isinstance(extra, list) or not all(isinstance(o, str) and "=" in o for o in extra):
            raise ScenarioError(f"{at}: overrides = {extra!r} must be a list of 'key=value'")
        plant = [o for o in extra if not o.strip().startswith("sensors.")]
        if plant:
            raise ScenarioError(
                f"{at}: overrides {plant!r}: the variants share one baseline, so they may only "
                "change the rig's sensors (sensors.*); give the plant its own scenario"
            )
        run_config = _case_config(case, [*overrides, *extra], at) if extra else config
        nameplate = _nameplate(entry.get("nameplate"), run_config, f"{at}.nameplate", nodes)
        params = entry.get("parameters") or {}
        if not isinstance(params, dict) or not all(n in nodes for n in params):
            raise ScenarioError(
                f"{at}: parameters = {params!r} must map controller nodes of the scenario "
                f"({', '.join(nodes)}) to their parameters"
            )
        for node, values in params.items():
            _check_parameters(values, node, f"{at}.parameters.{node}")
        out.append(Variant(name, tuple(extra), nameplate, {n: dict(v) for n, v in params.items()}))
    names = [v.name for v in out]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{where}: variant names repeat ({names})")
    return tuple(out)


def _grid_variants(grid: Any, nodes: list[str], where: str) -> list[dict[str, Any]]:
    """``{node.parameter: [values]}`` -> one variant per combination, named by its values."""
    if not isinstance(grid, dict) or not grid:
        raise ScenarioError(f"{where} = {grid!r} must map 'node.parameter' to lists of values")
    axes = []
    for key, values in grid.items():
        node, _, param = str(key).partition(".")
        if node not in nodes or not param:
            raise ScenarioError(
                f"{where}: {key!r} must be 'node.parameter' with a node of the scenario "
                f"({', '.join(nodes)})"
            )
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{where}: {key} = {values!r} must be a non-empty list")
        axes.append([(node, param, v) for v in values])
    variants = []
    for combo in itertools.product(*axes):
        params: dict[str, dict[str, Any]] = {}
        for node, param, value in combo:
            params.setdefault(node, {})[param] = value
        name = "_".join(f"{param}={value:g}" if isinstance(value, float) else f"{param}={value}"
                        for _, param, value in combo)  # fmt: skip
        variants.append({"name": name, "parameters": params})
    return variants


def _targets(raw: Any, where: str) -> dict[str, Any]:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ScenarioError(f"{where}: targets = {raw!r} must be a mapping")
    unknown = sorted(set(raw) - set(TARGETS))
    if unknown:
        raise ScenarioError(
            f"{where}: targets: unknown {', '.join(unknown)}; known: {', '.join(TARGETS)}"
        )
    out: dict[str, Any] = {}
    for name, value in raw.items():
        kind = TARGETS[name][1]
        if kind == "true":
            if value is not True:
                raise ScenarioError(f"{where}: targets.{name} = {value!r} must be true")
        elif isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
            raise ScenarioError(f"{where}: targets.{name} = {value!r} must be a number >= 0")
        out[name] = value
    return out
