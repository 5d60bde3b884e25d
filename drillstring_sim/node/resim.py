"""``drillstring-sim resim BAG``: re-run the model of a recorded session and compare.

A bag written by ``sim_node`` holds the resolved config and node parameters (latched topic
``/sim/config``, YAML) and, for every output period, what the stepping loop handed to
``Simulator.advance`` (``/sim/step_inputs``: NaN where the config's embedded motion drove the
model). Re-running a fresh Simulator with the same inputs must reproduce every recorded output to
round-off; this command reports, for each output topic, the largest absolute difference and
exits 0 only when every topic is within ``rtol * max|recorded| + atol``.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from drillstring_sim.node.sim_node import (
    CONFIG_TOPIC,
    STEP_INPUTS_TOPIC,
    fields_from_row,
    output_messages,
    output_topics,
)

DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-12


class ResimError(RuntimeError):
    """The bag cannot be re-simulated (not a sim_node bag, unreadable, bad config)."""


@dataclass
class TopicComparison:
    """Result for one output topic."""

    topic: str
    compared: int  # messages compared
    max_abs_diff: float
    max_abs_value: float  # of the recording
    tolerance: float

    @property
    def ok(self) -> bool:
        """Whether the largest difference is within the tolerance."""
        return self.compared > 0 and self.max_abs_diff <= self.tolerance


def numeric_values(msg: Any) -> np.ndarray:
    """Every number of a message, flattened in field order (headers skipped: stamps and frame
    ids are not model outputs). Bools count as 0/1."""
    values: list[float] = []

    def walk(m: Any) -> None:
        if isinstance(m, (bool, np.bool_)):
            values.append(float(m))
        elif isinstance(m, (int, float, np.integer, np.floating)):
            values.append(float(m))
        elif isinstance(m, str):
            return
        elif isinstance(m, (list, tuple, np.ndarray)) or type(m).__name__ == "array":
            for item in m:
                walk(item)
        elif hasattr(m, "get_fields_and_field_types"):
            for name in m.get_fields_and_field_types():
                if name == "header":
                    continue
                walk(getattr(m, name))

    walk(msg)
    return np.asarray(values, dtype=np.float64)


def load_session(bag: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The recorded (config dict, node parameters dict) of a sim_node bag, and its series."""
    from drillstring_sim.bag import BagError, read_bag

    try:
        series = read_bag(bag)
    except BagError as exc:
        raise ResimError(
            f"cannot read bag {str(bag)!r}: {exc} (a bag whose recorder was killed needs "
            "'drillstring-sim bag repair' first)"
        ) from exc
    for needed in (CONFIG_TOPIC, STEP_INPUTS_TOPIC):
        if needed not in series or not len(series[needed]):
            raise ResimError(f"bag {str(bag)!r} has no {needed}: it was not recorded by sim_node")
    try:
        session = yaml.safe_load(series[CONFIG_TOPIC].messages[0].data)
        recorded = {
            "config": session["config"],
            "node": session["node"],
            "namespace": session.get("namespace", "/"),
        }
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        raise ResimError(f"bag {str(bag)!r}: {CONFIG_TOPIC} is not a sim_node session") from exc
    return recorded, series


def build_config(recorded: dict[str, Any], config_file: str | None, overrides: list[str]) -> Any:
    """The config to re-run: the recorded one (or ``config_file``), then ``overrides``.

    The node's output period (from its publish rate) is applied after a replacement file so
    that the periods match the recording.
    """
    from drillstring_sim import config as config_mod

    node = recorded["node"]
    period = f"numerics.output_period_s={1.0 / float(node['publish_rate_hz'])!r}"
    try:
        if config_file:
            return config_mod.load_config(
                config_file, [*node.get("overrides", []), *overrides, period]
            )
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "recorded.yaml"
            path.write_text(yaml.safe_dump(recorded["config"], sort_keys=False))
            return config_mod.load_config(path, list(overrides))
    except config_mod.ConfigError as exc:
        raise ResimError(f"config error: {exc}") from exc


def resimulate(
    bag: Path,
    config_file: str | None = None,
    overrides: list[str] | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
) -> tuple[list[TopicComparison], int, str | None]:
    """Re-run the session of ``bag``; returns (per-topic comparisons, periods run, failure)."""
    from drillstring_sim.model import Simulator, SolverError, StepInputs

    recorded, series = load_session(bag)
    cfg = build_config(recorded, config_file, overrides or [])
    profile_every = int(recorded["node"].get("profile_every", 1))
    sim = Simulator(cfg)
    rows = [np.asarray(m.data, dtype=np.float64) for m in series[STEP_INPUTS_TOPIC].messages]
    namespace = str(recorded.get("namespace") or "/")
    resolved = {t.name: t.resolved(namespace) for t in output_topics()}
    names = [name for name, full in resolved.items() if full in series]
    recorded_msgs = {name: series[resolved[name]].messages for name in names}
    next_index = dict.fromkeys(names, 0)
    diffs = dict.fromkeys(names, 0.0)
    scale = dict.fromkeys(names, 0.0)
    failure: str | None = None
    done = 0
    for k, row in enumerate(rows):
        if not math.isclose(row[0], sim.t_s, rel_tol=0.0, abs_tol=1e-9):
            failure = f"period {k}: recorded start time {row[0]:.6f} s, model at {sim.t_s:.6f} s"
            break
        try:
            out = sim.advance(StepInputs(**fields_from_row(row)))
        except SolverError as exc:
            failure = f"solver failed at t = {sim.t_s:.3f} s: {exc}"
            break
        done += 1
        for topic, msg in output_messages(out, k % profile_every == 0):
            if topic not in recorded_msgs:
                continue
            i = next_index[topic]
            if i >= len(recorded_msgs[topic]):
                continue  # the recording stopped before this output was written
            next_index[topic] = i + 1
            ref = numeric_values(recorded_msgs[topic][i])
            new = numeric_values(msg)
            if ref.shape != new.shape:
                diffs[topic] = math.inf
                continue
            if ref.size:
                diffs[topic] = max(diffs[topic], float(np.max(np.abs(new - ref))))
                scale[topic] = max(scale[topic], float(np.max(np.abs(ref))))
    results = [
        TopicComparison(
            topic=name,
            compared=next_index[name],
            max_abs_diff=diffs[name],
            max_abs_value=scale[name],
            tolerance=rtol * scale[name] + atol,
        )
        for name in names
    ]
    return results, done, failure


def format_report(results: list[TopicComparison], periods: int) -> str:
    """A table: topic, messages compared, largest |difference|, tolerance, verdict."""
    width = max([len(r.topic) for r in results] + [5])
    lines = [
        f"re-simulated {periods} output periods",
        f"{'topic':<{width}}  {'compared':>8}  {'max |diff|':>11}  {'tolerance':>10}  ok",
    ]
    for r in results:
        lines.append(
            f"{r.topic:<{width}}  {r.compared:>8d}  {r.max_abs_diff:>11.3e}  "
            f"{r.tolerance:>10.3e}  {'yes' if r.ok else 'NO'}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """The ``resim`` sub-command: 0 reproduced, 1 differences or failure, 2 bad input."""
    try:
        results, periods, failure = resimulate(
            Path(args.bag), args.config, list(args.set or []), rtol=args.rtol
        )
    except ResimError as exc:
        print(f"drillstring-sim resim: error: {exc}", file=sys.stderr)
        return 2
    print(format_report(results, periods))
    if failure:
        print(f"drillstring-sim resim: {failure}", file=sys.stderr)
        return 1
    if not results:
        print("drillstring-sim resim: the bag holds no output topics to compare", file=sys.stderr)
        return 1
    bad = [r.topic for r in results if not r.ok]
    if bad:
        print(f"not reproduced: {', '.join(bad)}")
        return 1
    print("all outputs reproduced within tolerance")
    return 0


def register(subparsers: Any) -> None:
    """Add the ``resim`` sub-command to the ``drillstring-sim`` dispatcher."""
    p = subparsers.add_parser(
        "resim",
        help="re-run the model from a sim_node bag and compare with the recording",
        description="Re-run the model from a sim_node bag's /sim/step_inputs with the config "
        "recorded in the bag (or --config) and report, per output topic, the largest absolute "
        "difference from the recording. Exit 0 when all are within the tolerance.",
    )
    p.add_argument("bag", help="bag folder written by sim_node")
    p.add_argument(
        "--config", metavar="FILE", help="config YAML to use instead of the one recorded in the bag"
    )
    p.add_argument(
        "--set",
        nargs="+",
        metavar="KEY=VALUE",
        help="config overrides (dotted.key=value) applied on top",
    )
    p.add_argument(
        "--rtol",
        type=float,
        default=DEFAULT_RTOL,
        help=f"relative tolerance (default {DEFAULT_RTOL:g} of the largest |value|)",
    )
    p.set_defaults(func=run)
