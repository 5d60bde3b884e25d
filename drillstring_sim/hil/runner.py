"""``drillstring-sim hil SCENARIO.yaml --out DIR [--real-time]``: a controller test bench.

Plays a scenario (:mod:`.scenario`) twice, each time with fresh processes on a private DDS
domain (:mod:`.processes`):

- ``baseline``: ``sim_node`` alone, the case's own inputs; ``clock_mode`` fast (nothing to wait
  for, so as deterministic as a lockstep, and as quick as the model);
- ``controlled``: the scenario's controller node(s) and ``sim_node`` in a synchronous lockstep
  (``lockstep_wait_for`` = the controllers' command topics): the simulator steps one output
  period per command set, so the run does not depend on the machine's load.

With the auto-driller in the scenario, its state is replayed on the controlled run's samples
(:mod:`.autodriller_replay`): its set-points judge both runs' WOB (:mod:`.drilling`), and a
drill-off test in its parameters (``drilloff_start_s``) is fitted (``kpis.json`` "drilloff":
the drilling strength S and the contact force W_f recovered, beside the configured ones).

``--real-time`` runs both paced (``clock_mode`` real_time), as a hardware loop would
(``--fast-baseline``: only the controlled one; the baseline as fast as it goes). Each run
records one bag (``DIR/baseline/<bag>``, ``DIR/controlled/<bag>``); ``DIR/kpis.json`` holds
the KPIs of both (:mod:`.kpis`, from :mod:`drillstring_sim.analysis`) and ``DIR/report.md``
shows them side by side with figures (``DIR/figures/``).
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from drillstring_sim.hil.kpis import KPI_KEYS, kpis_from_bag
from drillstring_sim.hil.processes import NodeProcess, private_ros_env
from drillstring_sim.hil.scenario import Scenario, ScenarioError, load_scenario

__all__ = ["HilError", "register", "run_scenario"]

RUNS = ("baseline", "controlled")
LOCKSTEP_TIMEOUT_MARK = "lockstep: no new message"


class HilError(RuntimeError):
    """A run that could not be completed (the message says which process and why)."""


def _sim_params(scn: Scenario, run_dir: Path, clock_mode: str, wait_for: list[str]) -> dict:
    params: dict[str, Any] = {
        "clock_mode": clock_mode,
        "duration_s": scn.duration_s,
        "bag_dir": str(run_dir),
        "record": True,
        "status_period_s": 30.0,
    }
    if scn.case is not None:
        params["config_file"] = str(scn.case)
    if scn.overrides:
        params["overrides"] = list(scn.overrides)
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
    run: str,
    out_dir: Path,
    *,
    real_time: bool,
    timeout_s: float,
    fast_baseline: bool = False,
) -> dict[str, Any]:
    """One run (``baseline`` or ``controlled``); returns how it ran (the KPIs come after both:
    :func:`add_kpis`)."""
    run_dir = out_dir / run
    if run_dir.exists() and any(run_dir.iterdir()):
        raise HilError(f"{run_dir} is not empty: choose a new --out")
    run_dir.mkdir(parents=True, exist_ok=True)
    env = private_ros_env(random.SystemRandom().randint(1, 101))
    controllers: list[NodeProcess] = []
    controlled = run == "controlled"
    if fast_baseline and not controlled:
        real_time = False
    wait_for = scn.command_topics if controlled and not real_time else []
    clock_mode = "real_time" if real_time else ("lockstep" if controlled else "fast")
    t0 = time.monotonic()
    sim: NodeProcess | None = None
    try:
        if controlled:
            for spec in scn.controllers:
                controllers.append(
                    NodeProcess(spec.node, spec.parameters, env, run_dir / f"{spec.node}.log")
                )
        sim = NodeProcess(
            "sim_node",
            _sim_params(scn, run_dir, clock_mode, wait_for),
            env,
            run_dir / "sim_node.log",
        )
        deadline = t0 + timeout_s
        rc = None
        while rc is None:
            rc = sim.wait(0.5)
            for c in controllers:
                if not c.running():
                    raise HilError(
                        f"{run}: {c.name} exited with code {c.proc.returncode} during the run; "
                        f"see {c.log_path}"
                    )
            if rc is None and time.monotonic() > deadline:
                raise HilError(f"{run}: sim_node did not finish within {timeout_s:g} s")
            if rc is None and wait_for and LOCKSTEP_TIMEOUT_MARK in sim.output():
                # a period stepped without the controller's answer: the run is no longer the
                # deterministic closed loop it claims to be, and each further one costs
                # lockstep_timeout_s. Seen when the DDS connection is cut under the bench
                # (e.g. its Fast DDS shared-memory files removed by another process).
                raise HilError(
                    f"{run}: the controller(s) stopped answering ({LOCKSTEP_TIMEOUT_MARK} "
                    f"on {', '.join(wait_for)} within lockstep_timeout_s); see "
                    f"{sim.log_path} and the controller logs; run again"
                )
        wall_s = time.monotonic() - t0
        if rc != 0:
            tail = sim.output().strip().splitlines()[-3:]
            raise HilError(f"{run}: sim_node exited with code {rc}: " + " | ".join(tail))
        log = sim.output()
    finally:
        for c in controllers:
            c.stop()
        if sim is not None and sim.running():
            sim.stop()
    kpis: dict[str, Any] = {}
    kpis["wall_s"] = wall_s
    kpis["clock_mode"] = clock_mode
    kpis["lockstep_wait_for"] = wait_for
    kpis["lockstep_timeouts"] = log.count(LOCKSTEP_TIMEOUT_MARK)
    kpis["bag"] = str(_bag_folder(run_dir).relative_to(out_dir))
    kpis["controllers"] = [c.node for c in scn.controllers] if controlled else []
    return kpis


def run_scenario(
    scn: Scenario,
    out_dir: Path,
    *,
    real_time: bool = False,
    timeout_s: float = 3600.0,
    fast_baseline: bool = False,
) -> dict[str, Any]:
    """Both runs, ``kpis.json`` and ``report.md``; returns the kpis mapping."""
    from drillstring_sim.hil.report import write_report

    out_dir.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {
        "generated": _provenance(scn, out_dir, real_time, fast_baseline),
        "scenario": scn.name,
        "scenario_file": str(scn.path),
        "case": None if scn.case is None else str(scn.case),
        "overrides": list(scn.overrides),
        "analysis_window_s": [scn.analysis_start_s, scn.duration_s],
        "gains": scn.gains,
        "real_time": real_time,
    }
    for run in RUNS:
        print(f"hil {scn.name}: {run} run ...", flush=True)
        result[run] = run_once(
            scn,
            run,
            out_dir,
            real_time=real_time,
            timeout_s=timeout_s,
            fast_baseline=fast_baseline,
        )
        print(f"hil {scn.name}: {run} done in {result[run]['wall_s']:.1f} s wall", flush=True)
    add_kpis(scn, out_dir, result)
    (out_dir / "kpis.json").write_text(json.dumps(result, indent=2, allow_nan=True) + "\n")
    write_report(result, scn, out_dir)
    return result


RUN_INFO_KEYS = ("wall_s", "clock_mode", "lockstep_wait_for", "lockstep_timeouts", "bag",
                 "controllers")  # fmt: skip


def reanalyse(scn: Scenario, out_dir: Path) -> dict[str, Any]:
    """KPIs and report again from the bags of an earlier run in ``out_dir`` (its kpis.json
    gives how each run went): for a changed analysis, without running the scenario again."""
    from drillstring_sim.hil.report import write_report

    path = out_dir / "kpis.json"
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise HilError(f"{path}: cannot read the earlier run ({exc})") from None
    if old.get("scenario") != scn.name:
        raise HilError(f"{path} is of scenario {old.get('scenario')!r}, not {scn.name!r}")
    result = {k: v for k, v in old.items() if k not in (*RUNS, "drilloff")}
    for run in RUNS:
        result[run] = {k: old[run][k] for k in RUN_INFO_KEYS if k in old[run]}
    result.setdefault("generated", {})["reanalysed"] = _provenance(scn, out_dir, False)
    add_kpis(scn, out_dir, result)
    path.write_text(json.dumps(result, indent=2, allow_nan=True) + "\n")
    write_report(result, scn, out_dir)
    return result


def _provenance(
    scn: Scenario, out_dir: Path, real_time: bool, fast_baseline: bool = False
) -> dict[str, Any]:
    """What produced the results: the command, the package's commit, the date and the load."""
    import datetime
    import os
    import subprocess

    try:
        git = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
        commit = git.stdout.strip() if git.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        commit = None
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {
        "command": f"drillstring-sim hil {scn.path} --out {out_dir}"
        + (" --real-time" if real_time else "")
        + (" --fast-baseline" if fast_baseline else ""),
        "commit": commit,
        "date_utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "load": None if load is None else ", ".join(f"{x:.2f}" for x in load),
    }


def add_kpis(scn: Scenario, out_dir: Path, result: dict[str, Any]) -> None:
    """The KPIs of both runs into ``result`` (and the drill-off fit), from their bags."""
    from drillstring_sim import config as config_mod
    from drillstring_sim.analysis.loader import record_from_topics, record_topic_keys
    from drillstring_sim.bag import read_bag
    from drillstring_sim.bag.reader import topic_names
    from drillstring_sim.hil import autodriller_replay as adr
    from drillstring_sim.hil.drilling import drilloff_fit
    from drillstring_sim.hil.kpis import scenario_config
    from drillstring_sim.hil.pacing import DIAGNOSTICS_TOPIC, pacing_from_series

    bags = {run: out_dir / result[run]["bag"] for run in RUNS}
    records: dict[str, Any] = {}
    pacing: dict[str, Any] = {}
    replay = None
    spec = scn.controller("autodriller_node")
    config = config_mod.to_dict(scenario_config(scn))
    for run in RUNS:
        # one pass over each bag: the record's topics, the command and the diagnostics
        extra = (adr.COMMAND_TOPIC, DIAGNOSTICS_TOPIC)
        topics = read_bag(
            bags[run], record_topic_keys(topic_names(bags[run]), extra), float64_arrays=True
        )
        records[run] = record_from_topics(topics, source=str(bags[run]))
        diag = [v for k, v in topics.items() if k.strip("/").endswith(DIAGNOSTICS_TOPIC)]
        pacing[run] = pacing_from_series(diag[0] if diag else None)
        if run == "controlled" and spec is not None:
            replay = adr.replay_from_topics(topics, config, spec.parameters, str(bags[run]))
        del topics
    if replay is not None:
        if not replay.commands_match:
            print(
                f"hil {scn.name}: the replayed auto-driller differs from the recorded commands "
                f"by up to {replay.command_max_difference_m_s:.3g} m/s (real time: samples can "
                "be dropped); its state in the KPIs is the replay's",
                flush=True,
            )
    for run in RUNS:
        kpis = kpis_from_bag(
            bags[run],
            scn,
            replay=replay if run == "controlled" else None,
            steps_from=replay,
            record=records[run],
            pacing=pacing[run],
        )
        result[run] = {**kpis, **result[run]}
        print(f"hil {scn.name}: {run}: {result[run]['duration_s']:.1f} s analysed", flush=True)
    if replay is not None and np.any(replay.mask("drilloff")):
        result["drilloff"] = drilloff_fit(records["controlled"], replay, config)


def _cmd(args: argparse.Namespace) -> int:
    try:
        scn = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"drillstring-sim hil: error: {exc}", file=sys.stderr)
        return 2
    try:
        if args.reanalyse:
            result = reanalyse(scn, Path(args.out))
        else:
            result = run_scenario(
                scn,
                Path(args.out),
                real_time=args.real_time,
                timeout_s=args.timeout_s,
                fast_baseline=args.fast_baseline,
            )
    except (HilError, OSError, ValueError) as exc:
        print(f"drillstring-sim hil: error: {exc}", file=sys.stderr)
        return 1
    width = max(len(k) for k in KPI_KEYS)
    print(f"{'KPI':<{width}}  {'baseline':>14}  {'controlled':>14}")
    for key in KPI_KEYS:
        b, c = result["baseline"][key], result["controlled"][key]
        print(f"{key:<{width}}  {_num(b):>14.5g}  {_num(c):>14.5g}")
    fit = result.get("drilloff", {}).get("surface")
    if fit:
        conf = result["drilloff"]["configured"]
        print(
            f"drill-off: S = {fit['drilling_strength_pa'] / 1e6:.4g} MPa (configured "
            f"{conf['drilling_strength_pa'] / 1e6:.4g}, {fit['strength_error_pct']:+.1f} %), "
            f"W_f = {fit['contact_wob_n'] / 1e3:.4g} kN (configured "
            f"{conf['contact_wob_n'] / 1e3:.4g})"
        )
    print(f"wrote {Path(args.out) / 'kpis.json'} and {Path(args.out) / 'report.md'}")
    return 0


def _num(x: Any) -> float:
    return float("nan") if x is None else float(x)


def register(subparsers: Any) -> None:
    """Add the ``hil`` sub-command."""
    p = subparsers.add_parser(
        "hil",
        help="run a HIL scenario without and with its controller(s); KPIs and report",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("scenario", help="scenario YAML (config/scenarios/*.yaml)")
    p.add_argument("--out", required=True, help="output folder (bags, kpis.json, report.md)")
    p.add_argument(
        "--real-time",
        action="store_true",
        help="pace both runs in real time (default: lockstep, deterministic)",
    )
    p.add_argument(
        "--fast-baseline",
        action="store_true",
        help="with --real-time: pace only the controlled run (the baseline as fast as it goes)",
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
    p.set_defaults(func=_cmd)
