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

``--in-process`` makes the same runs in this process instead (:mod:`.inprocess`: the reference
laws on the model through :class:`~drillstring_sim.closedloop.ClosedLoop`, bit for bit the
lockstep's commands and outputs, no bags), judged the same way (:mod:`.results`).
``--real-time`` runs every run paced (``clock_mode`` real_time), as a hardware loop would. Each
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

__all__ = ["HilError", "controlled_runs", "register", "run_once", "run_scenario"]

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
) -> dict[str, Any]:
    """One run into ``out_dir/label``: ``sim_node`` with ``controllers`` (none: a baseline,
    fast; some: a synchronous lockstep on their command topics) and the configuration
    ``overrides`` (default: the scenario's); returns its KPIs."""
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
    kpis = kpis_from_bag(bag, scn.analysis_start_s)
    kpis["wall_s"] = wall_s
    kpis["clock_mode"] = clock_mode
    kpis["lockstep_wait_for"] = wait_for
    kpis["lockstep_timeouts"] = log.count(LOCKSTEP_TIMEOUT_MARK)
    kpis["bag"] = str(bag.relative_to(out_dir))
    kpis["controllers"] = [{"node": c.node, "parameters": c.parameters} for c in controllers]
    kpis["overrides"] = overrides
    return kpis


def run_scenario(
    scn: Scenario,
    out_dir: Path,
    *,
    real_time: bool = False,
    timeout_s: float = 3600.0,
    progress: Callable[[str], None] | None = None,
    command: str = "",
) -> dict[str, Any]:
    """Every run of a scenario, ``kpis.json`` and ``report.md``; returns the kpis mapping."""
    from drillstring_sim.hil.report import write_report

    say = progress or (lambda text: print(text, flush=True))
    out_dir.mkdir(parents=True, exist_ok=True)
    result = result_header(scn, real_time=real_time, command=command)

    def once(label: str, **kw: Any) -> dict[str, Any]:
        say(f"hil {scn.name}: {label} run ...")
        kpis = run_once(scn, label, out_dir, real_time=real_time, timeout_s=timeout_s, **kw)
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
        judge(scn, baseline, entry, matched.get(variant.name))
        runs[variant.name] = entry
    if scn.variants:
        result["variants"] = runs
    else:
        result["controlled"] = runs["controlled"]
    result["matched_baselines"] = matched
    result["targets_met"] = all(r["targets_met"] for r in runs.values())
    (out_dir / "kpis.json").write_text(json.dumps(result, indent=2, allow_nan=True) + "\n")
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
        print(f"{key:<{width}}  " + "  ".join(f"{float(v[key]):>14.5g}" for v in cols.values()))
    for name, entry in runs.items():
        for target, t in entry["targets"].items():
            print(f"target {name}: {target} {'met' if t['met'] else 'NOT MET'} ({t['value']})")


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
    words += ["--write-docs"] * bool(args.write_docs)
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
            else:
                result = run_scenario(
                    scn,
                    out / scn.name if args.all else out,
                    real_time=args.real_time,
                    timeout_s=args.timeout_s,
                    command=command,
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
