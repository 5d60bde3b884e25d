"""The sweep file (``SWEEP.yaml``): a base configuration and the axes, validated at load.

A sweep file has these keys (``base`` and at least one of ``grid``, ``zip``, ``random``)::

    base: ../cases/s3_3_sl15.yaml   # configuration file, relative to the sweep file; or default
    description: free text          # optional
    set:                            # optional overrides of every case (dotted key: value)
      numerics.record_length_s: 240.0
    grid:                           # every combination of the listed values (product)
      compensator.gas_volume_m3: [5.0, 10.5, 21.0]
      platform.heave.amplitude_m: [0.5, 1.0, 1.5]
    zip:                            # lists of one length, taken together (row k of each)
      platform.heave.period_s: [5.2, 8.2, 11.2]
      sea.waves.period_s: [5.2, 8.2, 11.2]
    random:                         # seeded uniform samples within ranges
      samples: 20
      seed: 1
      ranges:
        bit_rock.wob_static_n: [40000.0, 120000.0]
        top_drive.rotary_speed_rad_s: {low: 2.0, high: 10.0, log: true}
    report:                         # optional: the metrics sweep-report plots
      metrics: [metrics.stick_slip.severity, summary.stick_fraction]
      scatter:                      # optional: y against x over all cases, rank correlations
        x: metrics.drilling.rop_mean_m_s
        y: [metrics.stick_slip.stick_total_s]
        colour: bit_rock.wob_static_n   # optional: the axis that colours the points

The blocks combine as a product: every grid point x every zip row x every random sample (a
missing block counts as one empty row). A key may appear in one block only. Every case is the
base file with ``set``, then the command line's ``--set``, then the case's axis values applied
as ``--set`` overrides, validated by :func:`drillstring_sim.config.load_config_dict`: a bad
value is reported with the sweep file, the dotted key, the value and what the key allows, before
anything runs.

A case's identity (:attr:`Case.case_id`) is a hash of its resolved configuration (every key after
defaults and overrides), so ``--resume`` recognises a case however it was written.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drillstring_sim.config import (
    ConfigError,
    SimConfig,
    apply_overrides,
    default_config_path,
    load_config_dict,
    parse_yaml,
    read_config_file,
    to_dict,
)

TOP_KEYS = ("base", "scenario", "baseline", "description", "set", "grid", "zip", "random", "report")
# an axis ``controllers.<node>.<parameter>`` varies a parameter of a scenario's controller
CONTROLLER_PREFIX = "controllers."
RANDOM_KEYS = ("samples", "seed", "ranges")
RANGE_KEYS = ("low", "high", "log")
MAX_CASES = 100_000
ID_LENGTH = 16  # hex digits of the sha256 of the resolved configuration


class SweepError(ValueError):
    """A sweep file that cannot be used; the message names the file, the key and the value."""


@dataclass(frozen=True)
class Case:
    """One run of a sweep: its axis values and the overrides that make its configuration."""

    index: int
    case_id: str
    values: dict[str, Any]  # axis key -> value (as in the sweep file)
    overrides: tuple[str, ...]  # every override applied to the base file, in order
    config: dict[str, Any] = field(repr=False, compare=False)  # resolved raw configuration
    # a controller sweep's case: the scenario's controllers with this case's parameters
    # ((node, parameters), ...; empty: the case's baseline); None in a plain sweep
    controllers: tuple[tuple[str, dict[str, Any]], ...] | None = None
    config_id: str = ""  # hash of the configuration alone (a case and its baseline share it)


@dataclass
class Sweep:
    """A loaded, validated sweep: the base file, its axes and every case."""

    path: Path
    base: Path
    description: str
    axes: list[str]  # axis keys in file order
    kinds: dict[str, str]  # axis key -> grid | zip | random
    common: list[str]  # sweep ``set`` + command-line ``--set`` overrides
    cases: list[Case]
    report_metrics: list[str]
    source: dict[str, Any]  # the sweep file as read
    report_scatter: dict[str, Any] | None = None  # {x: column, y: [column, ...]}
    scenario: Any = None  # hil.scenario.Scenario of a controller sweep (None: a plain sweep)
    baseline: bool = False  # a controller sweep with one uncontrolled case per configuration

    def manifest(self) -> dict[str, Any]:
        """JSON-ready description written to ``DIR/sweep.json``."""
        scn = self.scenario
        return {
            "sweep": str(self.path),
            "scenario": None
            if scn is None
            else {
                "file": str(scn.path),
                "name": scn.name,
                "duration_s": scn.duration_s,
                "analysis_start_s": scn.analysis_start_s,
                "controllers": [[c.node, dict(c.parameters)] for c in scn.controllers],
                "baseline": self.baseline,
            },
            "base": str(self.base),
            "description": self.description,
            "axes": list(self.axes),
            "axis_kinds": dict(self.kinds),
            "overrides": list(self.common),
            "report_metrics": list(self.report_metrics),
            "report_scatter": self.report_scatter,
            "cases": [
                {"index": c.index, "case_id": c.case_id, "values": c.values}
                | ({} if c.controllers is None else {"controlled": bool(c.controllers)})
                for c in self.cases
            ],
            "source": self.source,
        }


def _where(path: Path, key: str) -> str:
    return f"{path}: {key}"


def override_text(key: str, value: Any) -> str:
    """``key=value`` with the value written as YAML flow (JSON), so it parses back exactly."""
    return f"{key}={json.dumps(value)}"


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _check_value(path: Path, where: str, value: Any) -> None:
    """Axis values are YAML scalars or lists of them; floats must be finite."""
    items = value if isinstance(value, list) else [value]
    for item in items:
        if isinstance(item, dict | list):
            raise SweepError(f"{_where(path, where)}: {item!r} is not a scalar value")
        if isinstance(item, float) and not math.isfinite(item):
            raise SweepError(f"{_where(path, where)}: {item!r} is not allowed; need a finite value")


def _mapping(path: Path, where: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict) or not value:
        raise SweepError(
            f"{_where(path, where)}: expected a non-empty mapping of dotted config keys, "
            f"got {value!r}"
        )
    for key in value:
        if not isinstance(key, str) or not all(key.split(".")):
            raise SweepError(f"{_where(path, where)}: {key!r} is not a dotted config key")
    return value


def _list_axis(path: Path, where: str, value: Any) -> list[Any]:
    if not isinstance(value, list) or not value:
        raise SweepError(
            f"{_where(path, where)}: expected a non-empty list of values, got {value!r}"
        )
    for k, item in enumerate(value):
        _check_value(path, f"{where}[{k}]", item)
    return value


def _grid_rows(path: Path, grid: Any) -> tuple[list[str], list[dict[str, Any]]]:
    if grid is None:
        return [], [{}]
    grid = _mapping(path, "grid", grid)
    keys = list(grid)
    lists = [_list_axis(path, f"grid.{k}", grid[k]) for k in keys]
    return keys, [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*lists)]


def _zip_rows(path: Path, zipped: Any) -> tuple[list[str], list[dict[str, Any]]]:
    if zipped is None:
        return [], [{}]
    zipped = _mapping(path, "zip", zipped)
    keys = list(zipped)
    lists = [_list_axis(path, f"zip.{k}", zipped[k]) for k in keys]
    lengths = {k: len(v) for k, v in zip(keys, lists, strict=True)}
    if len(set(lengths.values())) != 1:
        raise SweepError(
            f"{_where(path, 'zip')}: the lists must have one length; got "
            + ", ".join(f"{k}: {n}" for k, n in lengths.items())
        )
    return keys, [dict(zip(keys, row, strict=True)) for row in zip(*lists, strict=True)]


def _range_of(path: Path, where: str, spec: Any) -> tuple[float, float, bool]:
    if isinstance(spec, list) and len(spec) == 2:
        low, high, log = spec[0], spec[1], False
    elif isinstance(spec, dict):
        unknown = set(spec) - set(RANGE_KEYS)
        if unknown or "low" not in spec or "high" not in spec:
            raise SweepError(
                f"{_where(path, where)}: {spec!r}: expected {{low, high, log}} "
                f"(log optional){'; unknown ' + ', '.join(map(str, unknown)) if unknown else ''}"
            )
        low, high, log = spec["low"], spec["high"], spec.get("log", False)
    else:
        raise SweepError(
            f"{_where(path, where)}: {spec!r}: expected [low, high] or {{low: .., high: ..}}"
        )
    if not (_is_number(low) and _is_number(high)) or not (
        math.isfinite(low) and math.isfinite(high) and low < high
    ):
        raise SweepError(
            f"{_where(path, where)}: low {low!r}, high {high!r}: need finite numbers, low < high"
        )
    if not isinstance(log, bool):
        raise SweepError(f"{_where(path, where)}.log: {log!r} is not allowed; allowed: true, false")
    if log and low <= 0.0:
        raise SweepError(f"{_where(path, where)}: log sampling needs low > 0, got {low!r}")
    return float(low), float(high), log


def _random_rows(path: Path, rnd: Any) -> tuple[list[str], list[dict[str, Any]]]:
    if rnd is None:
        return [], [{}]
    if not isinstance(rnd, dict):
        raise SweepError(f"{_where(path, 'random')}: expected a mapping, got {rnd!r}")
    unknown = [k for k in rnd if k not in RANDOM_KEYS]
    if unknown:
        raise SweepError(
            f"{_where(path, 'random.' + str(unknown[0]))}: unknown key; allowed keys here: "
            + ", ".join(RANDOM_KEYS)
        )
    samples, seed = rnd.get("samples"), rnd.get("seed")
    if not isinstance(samples, int) or isinstance(samples, bool) or not 1 <= samples <= MAX_CASES:
        raise SweepError(
            f"{_where(path, 'random.samples')}: {samples!r} is not allowed; "
            f"allowed: an integer in [1, {MAX_CASES}]"
        )
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SweepError(
            f"{_where(path, 'random.seed')}: {seed!r} is not allowed; allowed: an integer >= 0 "
            "(required, so that the samples are reproducible)"
        )
    ranges = _mapping(path, "random.ranges", rnd.get("ranges"))
    keys = list(ranges)
    rng = np.random.default_rng(seed)
    columns: list[list[float]] = []
    for key in keys:  # one column of draws per key, in file order
        low, high, log = _range_of(path, f"random.ranges.{key}", ranges[key])
        u = rng.uniform(0.0, 1.0, samples)
        if log:
            x = np.exp(np.log(low) + u * (np.log(high) - np.log(low)))
        else:
            x = low + u * (high - low)
        columns.append([float(v) for v in x])
    return keys, [dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)]


def _common_overrides(path: Path, value: Any) -> list[str]:
    if value is None:
        return []
    value = _mapping(path, "set", value)
    out = []
    for key, v in value.items():
        _check_value(path, f"set.{key}", v)
        out.append(override_text(key, v))
    return out


def case_identity(config: Mapping[str, Any]) -> str:
    """Hash of a resolved raw configuration (canonical JSON, sorted keys)."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:ID_LENGTH]


def resolve_base(sweep_path: Path, base: Any) -> Path:
    """The base configuration file: ``default`` (the shipped default) or a path relative to the
    sweep file (absolute paths as they are)."""
    if not isinstance(base, str) or not base.strip():
        raise SweepError(
            f"{_where(sweep_path, 'base')}: {base!r}: expected the path of a configuration "
            "file (relative to the sweep file) or 'default'"
        )
    if base == "default":
        return default_config_path()
    p = Path(os.path.expanduser(base))
    if not p.is_absolute():
        p = sweep_path.parent / p
    if not p.is_file():
        raise SweepError(f"{_where(sweep_path, 'base')}: {base!r}: no such file ({p})")
    return p.resolve()


def _resolve(
    path: Path, base_raw: dict[str, Any], overrides: list[str], what: str
) -> tuple[SimConfig, dict[str, Any]]:
    try:
        raw = apply_overrides(base_raw, overrides)
        cfg = load_config_dict(raw)
    except ConfigError as exc:
        raise SweepError(f"{path}: {what}: {exc}") from None
    return cfg, to_dict(cfg)


def _load_scenario(sweep_path: Path, value: Any) -> Any:
    """The HIL scenario a controller sweep names (a path relative to the sweep file)."""
    from drillstring_sim.hil.scenario import ScenarioError, load_scenario

    if not isinstance(value, str) or not value.strip():
        raise SweepError(
            f"{_where(sweep_path, 'scenario')}: {value!r}: expected the path of a HIL scenario "
            "file (relative to the sweep file)"
        )
    path = Path(os.path.expanduser(value))
    if not path.is_absolute():
        path = sweep_path.parent / path
    try:
        scenario = load_scenario(path)
    except ScenarioError as exc:
        raise SweepError(f"{_where(sweep_path, 'scenario')}: {exc}") from None
    from drillstring_sim.control.reference import REFERENCE_CONTROLLERS

    for spec in scenario.controllers:
        if spec.node not in REFERENCE_CONTROLLERS:
            raise SweepError(
                f"{_where(sweep_path, 'scenario')}: controller {spec.node!r} runs only as a ROS "
                f"node; a controller sweep runs the reference laws in process: "
                f"{', '.join(REFERENCE_CONTROLLERS)}"
            )
    return scenario


def _scenario_overrides(scenario: Any) -> list[str]:
    """The scenario's overrides, then the output period sim_node would set (hil --in-process)."""
    from drillstring_sim.hil.inprocess import NODE_OUTPUT_PERIOD_OVERRIDE

    return [*scenario.overrides, NODE_OUTPUT_PERIOD_OVERRIDE]


def _controller_axis(sweep_path: Path, where: str, key: str, scenario: Any) -> None:
    """``controllers.<node>.<parameter>``: a controller of the scenario, one of its parameters."""
    from drillstring_sim.control.reference import reference_controller

    if scenario is None:
        raise SweepError(
            f"{_where(sweep_path, where)}: a controller parameter needs a scenario (give "
            "scenario: FILE instead of base)"
        )
    parts = key.split(".")
    nodes = [c.node for c in scenario.controllers]
    if len(parts) != 3 or parts[1] not in nodes:
        raise SweepError(
            f"{_where(sweep_path, where)}: expected controllers.<node>.<parameter> with a node "
            f"of the scenario ({', '.join(nodes)})"
        )
    params = reference_controller(parts[1]).parameters
    if parts[2] not in params:
        raise SweepError(
            f"{_where(sweep_path, where)}: {parts[1]} has no parameter {parts[2]!r}; known: "
            + ", ".join(params)
        )


def _case_controllers(
    sweep_path: Path, scenario: Any, values: Mapping[str, Any], what: str
) -> tuple[tuple[str, dict[str, Any]], ...]:
    """The scenario's controllers with the case's parameter values, each checked."""
    from drillstring_sim.control.reference import reference_controller

    out = []
    for spec in scenario.controllers:
        params = dict(spec.parameters)
        for key, value in values.items():
            parts = key.split(".")
            if key.startswith(CONTROLLER_PREFIX) and parts[1] == spec.node:
                params[parts[2]] = value
        try:
            reference_controller(spec.node).resolve(params)
        except ValueError as exc:
            raise SweepError(f"{sweep_path}: {what}: {exc}") from None
        out.append((spec.node, params))
    return tuple(out)


def _controller_case_identity(
    config: Mapping[str, Any], controllers: Sequence[tuple[str, Mapping[str, Any]]], scenario: Any
) -> str:
    """Hash of a controller case: configuration, controllers and parameters, duration, window."""
    return case_identity(
        {
            "config": config,
            "controllers": [[name, dict(sorted(params.items()))] for name, params in controllers],
            "duration_s": scenario.duration_s,
            "analysis_start_s": scenario.analysis_start_s,
        }
    )


def load_sweep(
    path: str | os.PathLike[str], extra_overrides: Sequence[str] = (), max_cases: int = MAX_CASES
) -> Sweep:
    """Read and validate a sweep file; every case's configuration is built and checked.

    ``extra_overrides``: the command line's ``--set`` (after the sweep's own ``set``, before the
    axis values). Raises :class:`SweepError` with one line naming the file, the key and the value.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepError(f"{p}: cannot read sweep file: {exc}") from None
    try:
        data = parse_yaml(text, str(p))
    except ConfigError as exc:
        raise SweepError(str(exc)) from None
    if not isinstance(data, dict):
        raise SweepError(f"{p}: the top level must be a mapping (base, grid, zip, random, ...)")
    unknown = [k for k in data if k not in TOP_KEYS]
    if unknown:
        raise SweepError(
            f"{_where(p, str(unknown[0]))}: unknown key; allowed keys here: {', '.join(TOP_KEYS)}"
        )
    scenario = None
    scenario_overrides: list[str] = []
    if data.get("scenario") is not None:
        if "base" in data:
            raise SweepError(
                f"{_where(p, 'base')}: a controller sweep takes its configuration from its "
                "scenario (case and overrides): give base or scenario, not both"
            )
        scenario = _load_scenario(p, data["scenario"])
        base = default_config_path() if scenario.case is None else scenario.case
        scenario_overrides = _scenario_overrides(scenario)
    elif "base" not in data:
        raise SweepError(f"{_where(p, 'base')}: missing: name the base configuration file")
    else:
        base = resolve_base(p, data["base"])
    baseline = data.get("baseline", False)
    if not isinstance(baseline, bool):
        raise SweepError(
            f"{_where(p, 'baseline')}: {baseline!r} is not allowed; allowed: true, false"
        )
    if baseline and scenario is None:
        raise SweepError(f"{_where(p, 'baseline')}: needs a scenario (a controller sweep)")
    description = data.get("description") or ""
    if not isinstance(description, str):
        raise SweepError(f"{_where(p, 'description')}: expected text, got {description!r}")
    if not any(data.get(k) is not None for k in ("grid", "zip", "random")):
        raise SweepError(f"{p}: no axes: give at least one of grid, zip, random")

    blocks = [_grid_rows(p, data.get("grid")), _zip_rows(p, data.get("zip"))]
    blocks.append(_random_rows(p, data.get("random")))
    axes: list[str] = []
    kinds: dict[str, str] = {}
    for kind, (keys, _) in zip(("grid", "zip", "random"), blocks, strict=True):
        for key in keys:
            if key in kinds:
                raise SweepError(
                    f"{_where(p, kind + '.' + key)}: the key is already an axis of {kinds[key]}; "
                    "a key may be in one block only"
                )
            kinds[key] = kind
            axes.append(key)
    n_cases = math.prod(len(rows) for _, rows in blocks)
    if n_cases > max_cases:
        raise SweepError(f"{p}: {n_cases} cases; at most {max_cases} are allowed in one sweep")

    controller_axes = [a for a in axes if a.startswith(CONTROLLER_PREFIX)]
    for key in controller_axes:
        _controller_axis(p, kinds[key] + "." + key, key, scenario)
    common = scenario_overrides + _common_overrides(p, data.get("set")) + list(extra_overrides)
    try:
        base_raw = read_config_file(base)
    except ConfigError as exc:
        raise SweepError(f"{_where(p, 'base')}: {exc}") from None
    _resolve(p, base_raw, common, f"base {base.name} with set/--set")

    report = data.get("report") or {}
    if not isinstance(report, dict) or set(report) - {"metrics", "scatter"}:
        raise SweepError(
            f"{_where(p, 'report')}: expected {{metrics: [column, ...], scatter: {{x: column, "
            "y: [column, ...]}}}}"
        )
    metrics = report.get("metrics", [])
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise SweepError(f"{_where(p, 'report.metrics')}: expected a list of column names")
    scatter = report.get("scatter")
    if scatter is not None:
        ys = scatter.get("y") if isinstance(scatter, dict) else None
        if (
            not isinstance(scatter, dict)
            or not {"x", "y"} <= set(scatter) <= {"x", "y", "colour"}
            or not isinstance(scatter["x"], str)
            or not isinstance(ys, list)
            or not ys
            or not all(isinstance(y, str) for y in ys)
            or not isinstance(scatter.get("colour", ""), str)
        ):
            raise SweepError(
                f"{_where(p, 'report.scatter')}: expected {{x: column, y: [column, ...], "
                "colour: axis (optional)}}"
            )
        scatter = {"x": scatter["x"], "y": list(ys), "colour": scatter.get("colour")}

    cases: list[Case] = []
    seen: dict[str, int] = {}
    configs: dict[str, Case] = {}  # config_id -> the first case of that configuration
    for index, parts in enumerate(itertools.product(*(rows for _, rows in blocks))):
        values: dict[str, Any] = {}
        for part in parts:
            values.update(part)
        values = {k: values[k] for k in axes}
        overrides = tuple(
            common + [override_text(k, v) for k, v in values.items() if k not in controller_axes]
        )
        shown = ", ".join(f"{k} = {v!r}" for k, v in values.items())
        _, resolved = _resolve(p, base_raw, list(overrides), f"case {index} ({shown})")
        config_id = case_identity(resolved)
        controllers = None
        case_id = config_id
        if scenario is not None:
            controllers = _case_controllers(p, scenario, values, f"case {index} ({shown})")
            case_id = _controller_case_identity(resolved, controllers, scenario)
        if case_id in seen:
            raise SweepError(
                f"{p}: case {index} ({shown}) has the same configuration as case "
                f"{seen[case_id]}: every case must differ"
            )
        seen[case_id] = index
        case = Case(index, case_id, values, overrides, resolved, controllers, config_id)
        cases.append(case)
        configs.setdefault(config_id, case)
    if baseline:  # one case without controllers per configuration, after the others
        for first in list(configs.values()):
            values = {k: (None if k in controller_axes else v) for k, v in first.values.items()}
            case_id = _controller_case_identity(first.config, (), scenario)
            cases.append(
                Case(
                    len(cases), case_id, values, first.overrides, first.config, (), first.config_id
                )
            )
    return Sweep(
        path=p,
        base=base,
        description=description,
        axes=axes,
        kinds=kinds,
        common=common,
        cases=cases,
        report_metrics=list(metrics),
        source=json.loads(json.dumps(data, default=str)),
        report_scatter=scatter,
        scenario=scenario,
        baseline=baseline,
    )
