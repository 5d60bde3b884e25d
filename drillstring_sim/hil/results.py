"""The result of a HIL scenario (``kpis.json``), the same for both loops.

``drillstring-sim hil`` (:mod:`.runner`: ROS processes, bags) and ``hil --in-process``
(:mod:`.inprocess`: :class:`~drillstring_sim.closedloop.ClosedLoop`, no bags) make the same
runs and judge them here, so that their ``kpis.json`` and ``report.md`` have one layout and one
set of KPIs under one set of definitions (:mod:`.kpis`):

- ``baseline``: the case's own inputs, no controller;
- ``controlled``, or one entry per variant under ``variants``: the scenario's controllers
  (the variant's sensor overrides, nameplate factors and parameters on top);
- ``matched_baselines``: for each controlled run whose mean top-drive speed differs from the
  baseline's by more than :data:`~.kpis.SPEED_MATCH_TOLERANCE`, the baseline again with the
  case's rotary speed set to the controlled run's mean (label ``baseline_matched``, or
  ``baseline_matched_<variant>``); each controlled run is compared against every baseline it
  has (``comparison``) and its targets evaluated against all of them (``targets``,
  ``targets_met``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from drillstring_sim.hil.kpis import compare, evaluate_targets
from drillstring_sim.hil.scenario import Scenario, Variant

__all__ = [
    "controlled_runs",
    "judge",
    "matched_label",
    "matched_overrides",
    "nameplate_of",
    "needs_matched_baseline",
    "result_header",
]


def result_header(scn: Scenario, *, real_time: bool, command: str) -> dict[str, Any]:
    """The scenario's part of a result: what was run, by which command, where and when."""
    from drillstring_sim.provenance import measured_where

    return {
        "scenario": scn.name,
        "scenario_file": str(scn.path),
        "case": None if scn.case is None else str(scn.case),
        "overrides": list(scn.overrides),
        "analysis_window_s": [scn.analysis_start_s, scn.duration_s],
        "gains": scn.gains,
        "nameplate": dict(scn.nameplate),
        "targets": dict(scn.targets),
        "real_time": real_time,
        "command": command,
        "measured": measured_where(),
    }


def nameplate_of(scn: Scenario, variant: Variant) -> dict[str, float]:
    """The nameplate factors of one controlled run (the scenario's times the variant's)."""
    factors = dict(scn.nameplate)
    for key, value in variant.nameplate.items():
        factors[key] = factors.get(key, 1.0) * value
    return factors


def needs_matched_baseline(baseline: Mapping[str, Any], entry: Mapping[str, Any]) -> bool:
    """Whether a controlled run turned at another mean speed than the baseline (> 2 %)."""
    return not compare(baseline, entry)["same_speed"]


def matched_label(scn: Scenario, variant: Variant) -> str:
    """The name of the matched-speed baseline of a controlled run."""
    return "baseline_matched" + ("" if not scn.variants else f"_{variant.name}")


def matched_overrides(scn: Scenario, entry: Mapping[str, Any]) -> list[str]:
    """The baseline's overrides with the case's rotary speed at the run's mean speed."""
    speed = float(entry["top_drive_speed_mean_rad_s"])
    return [*scn.overrides, f"top_drive.rotary_speed_rad_s={speed!r}"]


def judge(
    scn: Scenario,
    baseline: Mapping[str, Any],
    entry: dict[str, Any],
    matched: Mapping[str, Any] | None,
) -> None:
    """Compare a controlled run against its baseline(s) and evaluate the scenario's targets
    (sets ``comparison``, ``targets`` and ``targets_met`` of ``entry``)."""
    comparisons = [("baseline", compare(baseline, entry))]
    if matched is not None:
        comparisons.append(("baseline_matched", compare(matched, entry)))
    entry["comparison"] = dict(comparisons)
    entry["targets"] = evaluate_targets(scn.targets, entry, comparisons)
    entry["targets_met"] = all(t["met"] for t in entry["targets"].values())


def controlled_runs(result: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The controlled runs of a result (``kpis.json``): {name: entry}."""
    if "variants" in result:
        return dict(result["variants"])
    return {"controlled": result["controlled"]}
