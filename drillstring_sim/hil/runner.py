"""``drillstring-sim hil SCENARIO.yaml --out DIR``: a controller bench whose comparison is fair.

Plays a scenario (:mod:`.scenario`) with fresh processes on a private DDS domain for each run
(:mod:`.processes`):

- ``baseline``: ``sim_node`` alone, the case's own inputs; ``clock_mode`` fast (nothing to wait
  for, so as deterministic as a lockstep, and as quick as the model);
- ``controlled`` (or one run per variant of the scenario, all against the one baseline): the
  scenario's controller node(s) and ``sim_node`` in a synchronous lockstep
  (``lockstep_wait_for`` = the controllers' command topics): the simulator steps one output
  period per command set, so the run does not depend on the machine's load;
- ``baseline_matched`` (for each controlled run whose mean top-drive speed over the analysis
  window differs from the baseline's by more than 2 %): the baseline again with the case's
  rotary speed set to the controlled run's mean, because stick-slip falls with speed by itself
  and a controller must not be credited for turning faster. The report compares the
  controlled run against both baselines, and a reduction target must hold against each.

With the auto-driller in the scenario, its state is replayed on each controlled run's samples
(:mod:`.autodriller_replay`): its set-points judge every run's WOB, the baselines' too
(:mod:`.drilling`), and a drill-off test in its parameters (``drilloff_start_s``) is fitted
(``kpis.json`` "drilloff": the drilling strength S and the contact force W_f recovered, beside
the configured ones). Every run's pacing comes from sim_node's diagnostics in its bag
(:mod:`.pacing`).

``--in-process`` makes the same runs in this process instead (:mod:`.inprocess`: the reference
laws on the model through :class:`~drillstring_sim.closedloop.ClosedLoop`, bit for bit the
lockstep's commands and outputs, no bags), judged the same way (:mod:`.results`).

``--real-time`` runs every run paced (``clock_mode`` real_time), as a hardware loop would
(``--fast-baseline``: only the controlled ones; the baselines as fast as they go). Each
run records one bag (``DIR/<run>/<bag>``); ``DIR/kpis.json`` holds the KPIs of every run
(:mod:`.kpis`), the comparisons and the targets of the scenario with what each run met;
``DIR/report.md`` shows them with figures (``DIR/figures/``). ``--all`` runs every shipped
scenario (``config/scenarios/*.yaml``) into ``DIR/<scenario>/``; ``--write-docs`` rewrites
the scenario's generated block of docs/controllers.md (``<!-- hil:NAME:begin -->``) with the
tables, the command, the commit and the date (:mod:`.report`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from drillstring_sim.hil.kpis import KPI_KEYS, kpis_from_bag
from drillstring_sim.hil.processes import NodeProcess, error_line, lease_domain, private_ros_env
from drillstring_sim.hil.results import (
    controlled_runs,
    judge,
    matched_label,
    matched_overrides,
    nameplate_of,
    needs_matched_baseline,
    result_header,
)
from drillstring_sim.hil.scenario import ControllerSpec, Scenario, ScenarioError, load_scenario

__all__ = ["HilError", "controlled_runs", "reanalyse", "register", "run_once", "run_scenario"]

LOCKSTEP_TIMEOUT_MARK = "lockstep: no new message"


class HilError(RuntimeError):
    """A run that could not be completed (the message says which process and why)."""


def _sim_params(
    scn: Scenario, run_dir: Path, clock_mode: str, wait_for: list[str], overrides: list[str]
) -> dict:
    params: dict[str, Any] = {
        "clock_mode": clock_mode,
        "duration_s": scn.duration_s,
        "bag_dir": str(run_dir),
        "record": True,
        "status_period_s": 30.0,
    }
    if scn.case is not None:
        params["config_file"] = str(scn.case)
    if overrides:
        params["overrides"] = list(overrides)
    if wait_for:
        params["lockstep_wait_for"] = wait_for
        params["lockstep_timeout_s"] = 10.0
    return params


def _bag_folder(run_dir: Path) -> Path:
    bags = sorted(p for p in run_dir.iterdir() if (p / "metadata.yaml").is_file())
    if len(bags) != 1:
        raise HilError(f"{run_dir}: expected one bag folder, found {len(bags)}")
    return bags[0]


def run_once(
    scn: Scenario,
    label: str,
    out_dir: Path,
    *,
    controllers: Sequence[ControllerSpec] = (),
    overrides: Sequence[str] | None = None,
    real_time: bool = False,
    timeout_s: float = 3600.0,
    store: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """One run into ``out_dir/label``: ``sim_node`` with ``controllers`` (none: a baseline,
    fast; some: a synchronous lockstep on their command topics) and the configuration
    ``overrides`` (default: the scenario's); returns its KPIs (``store``: gets the run's
    record and its auto-driller replay under ``label``, for the drilling KPIs of the others)."""
    run_dir = out_dir / label
    if run_dir.exists() and any(run_dir.iterdir()):
        raise HilError(f"{run_dir} is not empty: choose a new --out")
    run_dir.mkdir(parents=True, exist_ok=True)
    overrides = list(scn.overrides if overrides is None else overrides)
    lease = lease_domain()
    env = private_ros_env(lease.domain_id)
    nodes: list[NodeProcess] = []
    topics = list(dict.fromkeys(c.command_topic for c in controllers))
    wait_for = topics if not real_time else []
    clock_mode = "real_time" if real_time else ("lockstep" if controllers else "fast")
    t0 = time.monotonic()
    sim: NodeProcess | None = None
    try:
        for spec in controllers:
            nodes.append(NodeProcess(spec.node, spec.parameters, env, run_dir / f"{spec.node}.log"))
        sim = NodeProcess(
            "sim_node",
            _sim_params(scn, run_dir, clock_mode, wait_for, overrides),
            env,
            run_dir / "sim_node.log",
        )
        deadline = t0 + timeout_s
        rc = None
        while rc is None:
            rc = sim.wait(0.5)
            for c in nodes:
                if not c.running():
                    raise HilError(
                        f"{label}: {c.name} exited with code {c.proc.returncode} during the "
                        f"run: {error_line(c.output())} (log: {c.log_path})"
                    )
            if rc is None and time.monotonic() > deadline:
                raise HilError(f"{label}: sim_node did not finish within {timeout_s:g} s")
            if rc is None and wait_for and LOCKSTEP_TIMEOUT_MARK in sim.output():
                # a period stepped without the controller's answer: the run is no longer the
                # deterministic closed loop it claims to be, and each further one costs
                # lockstep_timeout_s. Seen when the DDS connection is cut under the bench
                # (e.g. its Fast DDS shared-memory files removed by another process).
                raise HilError(
                    f"{label}: the controller(s) stopped answering ({LOCKSTEP_TIMEOUT_MARK} "
                    f"on {', '.join(wait_for)} within lockstep_timeout_s); see "
                    f"{sim.log_path} and the controller logs; run again"
                )
        wall_s = time.monotonic() - t0
        if rc != 0:
            raise HilError(
                f"{label}: sim_node exited with code {rc}: {error_line(sim.output())} "
                f"(log: {sim.log_path})"
            )
        log = sim.output()
    finally:
        for c in nodes:
            c.stop()
        if sim is not None and sim.running():
            sim.stop()
        lease.release()
    bag = _bag_folder(run_dir)
    kpis, record, replay = _analyse(scn, bag, controllers)
    if store is not None:
        store[label] = (record, replay)
    kpis["wall_s"] = wall_s
    kpis["clock_mode"] = clock_mode
    kpis["lockstep_wait_for"] = wait_for
    kpis["lockstep_timeouts"] = log.count(LOCKSTEP_TIMEOUT_MARK)
    kpis["bag"] = str(bag.relative_to(out_dir))
    kpis["controllers"] = [{"node": c.node, "parameters": c.parameters} for c in controllers]
    kpis["overrides"] = overrides
    return kpis


def _analyse(
    scn: Scenario, bag: Path, controllers: Sequence[ControllerSpec]
) -> tuple[dict[str, Any], Any, Any]:
    """A run's KPIs from its bag, read once (the record's topics, the auto-driller's command,
    sim_node's diagnostics), its record and its auto-driller replay (None without one)."""
    from drillstring_sim.analysis.loader import record_from_topics, record_topic_keys
    from drillstring_sim.bag import read_bag
    from drillstring_sim.bag.reader import topic_names
    from drillstring_sim.hil import autodriller_replay as adr
    from drillstring_sim.hil.kpis import run_config
    from drillstring_sim.hil.pacing import DIAGNOSTICS_TOPIC, pacing_from_series

    extra = (adr.COMMAND_TOPIC, DIAGNOSTICS_TOPIC)
    topics = read_bag(bag, record_topic_keys(topic_names(bag), extra), float64_arrays=True)
    record = record_from_topics(topics, source=str(bag))
    diag = [v for k, v in topics.items() if k.strip("/").endswith(DIAGNOSTICS_TOPIC)]
    pacing = pacing_from_series(diag[0] if diag else None)
    spec = next((c for c in controllers if c.node == "autodriller_node"), None)
    replay = None
    if spec is not None:
        replay = adr.replay_from_topics(topics, run_config(bag), spec.parameters, str(bag))
        if not replay.commands_match:
            print(
                f"hil {scn.name}: the replayed auto-driller differs from the recorded commands "
                f"by up to {replay.command_max_difference_m_s:.3g} m/s (real time: samples can "
                "be dropped); its state in the KPIs is the replay's",
                flush=True,
            )
    del topics
    kpis = kpis_from_bag(bag, scn.analysis_start_s, replay=replay, record=record, pacing=pacing)
    return kpis, record, replay


def _judge_drilling(
    scn: Scenario, result: dict[str, Any], store: dict[str, Any], config: dict[str, Any] | None
) -> None:
    """The baselines' WOB judged against the (first) controlled run's auto-driller set-points,
    and each controlled run's drill-off fit (its ``drilloff_strength_error_pct``; the first's
    fit is ``result["drilloff"]``); nothing without the auto-driller."""
    from drillstring_sim.hil.drilling import drilling_kpis, drilloff_fit

    runs = controlled_runs(result)
    first = next((name for name in runs if store.get(name, (None, None))[1] is not None), None)
    if first is None:
        return
    replay = store[first][1]
    baselines = {"baseline": result["baseline"]}
    for m in result.get("matched_baselines", {}).values():
        baselines[m["label"]] = m
    for label, entry in baselines.items():
        if label in store:
            entry.update(drilling_kpis(store[label][0], None, scn.analysis_start_s, replay))
    if config is None:
        return
    # each controlled run's own drill-off test (the first's in the report)
    for name, entry in runs.items():
        rec, rep = store.get(name, (None, None))
        if rep is None or not np.any(rep.mask("drilloff")):
            continue
        fit = drilloff_fit(rec, rep, config)
        surface = fit.get("surface") or {}
        entry["drilloff_strength_error_pct"] = float(surface.get("strength_error_pct", np.nan))
        if name == first:
            result["drilloff"] = fit


def run_scenario(
    scn: Scenario,
    out_dir: Path,
    *,
    real_time: bool = False,
    timeout_s: float = 3600.0,
    progress: Callable[[str], None] | None = None,
    command: str = "",
    fast_baseline: bool = False,
) -> dict[str, Any]:
    """Every run of a scenario, ``kpis.json`` and ``report.md``; returns the kpis mapping
    (``fast_baseline``: with ``real_time``, the baselines as fast as they go)."""
    from drillstring_sim.hil.report import write_report

    say = progress or (lambda text: print(text, flush=True))
    out_dir.mkdir(parents=True, exist_ok=True)
    result = result_header(scn, real_time=real_time, command=command)
    result["fast_baseline"] = fast_baseline

    store: dict[str, Any] = {}

    def once(label: str, **kw: Any) -> dict[str, Any]:
        say(f"hil {scn.name}: {label} run ...")
        paced = real_time and not (fast_baseline and not kw.get("controllers"))
        kpis = run_once(
            scn, label, out_dir, real_time=paced, timeout_s=timeout_s, store=store, **kw
        )
        say(
            f"hil {scn.name}: {label} done in {kpis['wall_s']:.1f} s wall "
            f"({kpis['duration_s']:.1f} s analysed, mean top-drive speed "
            f"{kpis['top_drive_speed_mean_rad_s']:.3f} rad/s)"
        )
        return kpis

    baseline = once("baseline")
    result["setpoint_rad_s"] = baseline["setpoint_rad_s"]
    result["baseline"] = baseline
    runs: dict[str, dict[str, Any]] = {}
    matched: dict[str, dict[str, Any]] = {}
    for variant in scn.runs:
        entry = once(
            variant.name,
            controllers=scn.controllers_of(variant),
            overrides=scn.overrides_of(variant),
        )
        entry["nameplate"] = nameplate_of(scn, variant)
        if needs_matched_baseline(baseline, entry):
            label = matched_label(scn, variant)
            speed = entry["top_drive_speed_mean_rad_s"]
            say(
                f"hil {scn.name}: {variant.name} turned at {speed:.4g} rad/s against the "
                f"baseline's {baseline['top_drive_speed_mean_rad_s']:.4g} (> 2 % apart): "
                "a baseline at its mean speed as well"
            )
            matched[variant.name] = once(label, overrides=matched_overrides(scn, entry))
            matched[variant.name]["label"] = label
        runs[variant.name] = entry  # judged by _finish, after the drilling judgement
    if scn.variants:
        result["variants"] = runs
    else:
        result["controlled"] = runs["controlled"]
    result["matched_baselines"] = matched
    _finish(scn, result, out_dir, store)
    (out_dir / "kpis.json").write_text(json.dumps(result, indent=2, allow_nan=True) + "\n")
    write_report(result, scn, out_dir)
    return result


def _finish(scn: Scenario, result: dict[str, Any], out_dir: Path, store: dict[str, Any]) -> None:
    """The drilling judgement (:func:`_judge_drilling`), then each controlled run judged
    (:func:`.results.judge`: comparisons and targets; a drilling target needs the drill-off
    fit first)."""
    runs = controlled_runs(result)
    first_bag = out_dir / next(iter(runs.values()))["bag"]
    _judge_drilling(scn, result, store, _run_config_or_none(first_bag))
    for name, entry in runs.items():
        judge(scn, result["baseline"], entry, result["matched_baselines"].get(name))
    result["targets_met"] = all(r["targets_met"] for r in runs.values())


def _run_config_or_none(bag: Path) -> dict[str, Any] | None:
    from drillstring_sim.hil.kpis import run_config

    try:
        return run_config(bag)
    except ValueError:
        return None


#: what a run's entry says about how it ran (kept by :func:`reanalyse`)
RUN_INFO_KEYS = ("wall_s", "clock_mode", "lockstep_wait_for", "lockstep_timeouts", "bag",
                 "controllers", "overrides", "nameplate", "label")  # fmt: skip


def reanalyse(scn: Scenario, out_dir: Path) -> dict[str, Any]:
    """KPIs, comparisons, targets and report again from the bags of an earlier run in
    ``out_dir`` (its kpis.json gives how each run went): for a changed analysis, without
    running the scenario again."""
    from drillstring_sim.hil.report import write_report
    from drillstring_sim.provenance import measured_where

    path = out_dir / "kpis.json"
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise HilError(f"{path}: cannot read the earlier run ({exc})") from None
    if old.get("scenario") != scn.name:
        raise HilError(f"{path} is of scenario {old.get('scenario')!r}, not {scn.name!r}")
    store: dict[str, Any] = {}

    def again(label: str, entry: dict[str, Any]) -> dict[str, Any]:
        info = {k: entry[k] for k in RUN_INFO_KEYS if k in entry}
        specs = [ControllerSpec(c["node"], dict(c["parameters"])) for c in entry["controllers"]]
        kpis, record, replay = _analyse(scn, out_dir / entry["bag"], specs)
        store[label] = (record, replay)
        return {**kpis, **info}

    result = {k: v for k, v in old.items() if k not in ("controlled", "variants", "drilloff")}
    result["reanalysed"] = measured_where()
    baseline = again("baseline", old["baseline"])
    result["baseline"] = baseline
    matched = {name: again(m["label"], m) for name, m in old.get("matched_baselines", {}).items()}
    result["matched_baselines"] = matched
    runs: dict[str, dict[str, Any]] = {}
    for name, entry in controlled_runs(old).items():
        runs[name] = again(name, entry)  # judged by _finish
    result["variants" if "variants" in old else "controlled"] = (
        runs if "variants" in old else runs["controlled"]
    )
    _finish(scn, result, out_dir, store)
    path.write_text(json.dumps(result, indent=2, allow_nan=True) + "\n")
    write_report(result, scn, out_dir)
    return result


def shipped_scenarios() -> list[Path]:
    """The shipped scenario files (``config/scenarios/*.yaml``; sweeps in ``sweeps/`` apart)."""
    from drillstring_sim import config as config_mod

    return sorted((config_mod.config_dir() / "scenarios").glob("*.yaml"))


def _print_table(result: dict[str, Any]) -> None:
    runs = controlled_runs(result)
    cols = {"baseline": result["baseline"]}
    for name, entry in runs.items():
        if name in result["matched_baselines"]:
            cols[result["matched_baselines"][name]["label"]] = result["matched_baselines"][name]
        cols[name] = entry
    width = max(len(k) for k in KPI_KEYS)
    print(f"{'KPI':<{width}}  " + "  ".join(f"{c[:14]:>14}" for c in cols))
    for key in KPI_KEYS:
        print(f"{key:<{width}}  " + "  ".join(f"{_num(v.get(key)):>14.5g}" for v in cols.values()))
    for name, entry in runs.items():
        for target, t in entry["targets"].items():
            print(f"target {name}: {target} {'met' if t['met'] else 'NOT MET'} ({t['value']})")
    fit = (result.get("drilloff") or {}).get("surface")
    if fit:
        conf = result["drilloff"]["configured"]
        print(
            f"drill-off: S = {fit['drilling_strength_pa'] / 1e6:.4g} MPa (configured "
            f"{conf['drilling_strength_pa'] / 1e6:.4g}, {fit['strength_error_pct']:+.1f} %), "
            f"W_f = {fit['contact_wob_n'] / 1e3:.4g} kN (configured "
            f"{conf['contact_wob_n'] / 1e3:.4g})"
        )


def _num(x: Any) -> float:
    return float("nan") if x is None else float(x)


def _print_in_process(result: dict[str, Any]) -> None:
    b = result["baseline"]
    for name, c in controlled_runs(result).items():
        print(
            f"in process: wall {b['wall_s']:.2f} s baseline, {c['wall_s']:.2f} s {name} "
            f"(x{c['wall_ratio_over_baseline']:.3f}); stepping RTF "
            f"{b['real_time_factor']:.2f} open loop, {c['real_time_factor']:.2f} closed loop "
            f"(x{c['rtf_ratio_over_baseline']:.3f})"
        )


def _command_text(args: argparse.Namespace) -> str:
    """The command line of this run, as a user would type it (for the docs' blocks)."""
    words = ["drillstring-sim", "hil", "--all" if args.all else str(args.scenario)]
    words += ["--out", str(args.out)]
    words += ["--in-process"] * bool(args.in_process) + ["--real-time"] * bool(args.real_time)
    words += ["--fast-baseline"] * bool(args.fast_baseline)
    words += ["--reanalyse"] * bool(args.reanalyse) + ["--write-docs"] * bool(args.write_docs)
    return " ".join(words)


def _cmd(args: argparse.Namespace) -> int:
    from drillstring_sim.hil.report import default_docs_path, write_docs

    if bool(args.all) == bool(args.scenario):
        print("drillstring-sim hil: error: give one SCENARIO or --all", file=sys.stderr)
        return 2
    if args.in_process and args.real_time:
        print("drillstring-sim hil: error: --in-process runs as fast as the model", file=sys.stderr)
        return 2
    paths = shipped_scenarios() if args.all else [Path(args.scenario)]
    try:
        scenarios = [load_scenario(p) for p in paths]
    except ScenarioError as exc:
        print(f"drillstring-sim hil: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if args.in_process and (args.reanalyse or args.fast_baseline):
        print(
            "drillstring-sim hil: error: --in-process makes its runs anew, as fast as the model",
            file=sys.stderr,
        )
        return 2
    if args.all and args.reanalyse:
        print("drillstring-sim hil: error: --reanalyse takes one SCENARIO", file=sys.stderr)
        return 2
    if args.all and out.exists() and any(out.iterdir()):
        print(
            f"drillstring-sim hil: error: {out} is not empty: choose a new --out", file=sys.stderr
        )
        return 1
    command = _command_text(args)
    results = []
    for scn in scenarios:
        try:
            if args.in_process:
                from drillstring_sim.hil.inprocess import InProcessError, run_in_process

                try:
                    result = run_in_process(
                        scn,
                        out / scn.name if args.all else out,
                        log=lambda t: print(t, flush=True),
                        command=command,
                    )
                except InProcessError as exc:
                    raise HilError(str(exc)) from exc
            elif args.reanalyse:
                result = reanalyse(scn, out)
            else:
                result = run_scenario(
                    scn,
                    out / scn.name if args.all else out,
                    real_time=args.real_time,
                    timeout_s=args.timeout_s,
                    command=command,
                    fast_baseline=args.fast_baseline,
                )
        except (HilError, OSError, ValueError) as exc:
            print(f"drillstring-sim hil: error: {scn.name}: {exc}", file=sys.stderr)
            return 1
        _print_table(result)
        if args.in_process:
            _print_in_process(result)
        results.append(result)
        print(f"wrote {(out / scn.name if args.all else out) / 'kpis.json'} and report.md")
    if args.write_docs:
        docs = Path(args.docs) if args.docs else default_docs_path()
        try:
            write_docs(docs, results)
        except ValueError as exc:
            print(f"drillstring-sim hil: error: {exc}", file=sys.stderr)
            return 1
        print(f"wrote the results of {', '.join(r['scenario'] for r in results)} into {docs}")
    met = all(r["targets_met"] for r in results)
    if not met:
        print("drillstring-sim hil: some targets were not met (kpis.json, report.md)")
    return 0 if met or not args.check_targets else 3


def register(subparsers: Any) -> None:
    """Add the ``hil`` sub-command."""
    p = subparsers.add_parser(
        "hil",
        help="run a HIL scenario without and with its controller(s); KPIs and report",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("scenario", nargs="?", help="scenario YAML (config/scenarios/*.yaml)")
    p.add_argument(
        "--all", action="store_true", help="every shipped scenario, into OUT/<scenario>/"
    )
    p.add_argument("--out", required=True, help="output folder (bags, kpis.json, report.md)")
    p.add_argument(
        "--real-time",
        action="store_true",
        help="pace every run in real time (default: lockstep, deterministic)",
    )
    p.add_argument(
        "--in-process",
        action="store_true",
        help="run the reference control laws in this process on the model (no ROS: the same "
        "commands and outputs as the lockstep, the same runs and KPIs, at model speed; "
        "docs/controllers.md)",
    )
    p.add_argument(
        "--fast-baseline",
        action="store_true",
        help="with --real-time: pace only the controlled runs (the baselines as fast as they go)",
    )
    p.add_argument(
        "--reanalyse",
        action="store_true",
        help="KPIs and report again from the bags already in --out (no new runs)",
    )
    p.add_argument(
        "--timeout-s",
        type=float,
        default=3600.0,
        help="wall-time limit of each run (default 3600 s)",
    )
    p.add_argument(
        "--write-docs",
        action="store_true",
        help="rewrite the scenario's generated block of docs/controllers.md (hil:NAME)",
    )
    p.add_argument("--docs", help="the file --write-docs writes (default docs/controllers.md)")
    p.add_argument(
        "--check-targets",
        action="store_true",
        help="exit 3 when a target of a scenario is not met",
    )
    p.set_defaults(func=_cmd)
