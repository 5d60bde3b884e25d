"""``drillstring-sim hil SCENARIO.yaml --out DIR [--real-time]``: a controller test bench.

Plays a scenario (:mod:`.scenario`) twice, each time with fresh processes on a private DDS
domain (:mod:`.processes`):

- ``baseline``: ``sim_node`` alone, the case's own inputs; ``clock_mode`` fast (nothing to wait
  for, so as deterministic as a lockstep, and as quick as the model);
- ``controlled``: the scenario's controller node(s) and ``sim_node`` in a synchronous lockstep
  (``lockstep_wait_for`` = the controllers' command topics): the simulator steps one output
  period per command set, so the run does not depend on the machine's load.

``--real-time`` runs both paced (``clock_mode`` real_time), as a hardware loop would. Each run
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

from drillstring_sim.hil.kpis import KPI_KEYS, kpis_from_bag
from drillstring_sim.hil.processes import NodeProcess, counted_total, private_ros_env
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
    scn: Scenario, run: str, out_dir: Path, *, real_time: bool, timeout_s: float
) -> dict[str, Any]:
    """One run (``baseline`` or ``controlled``); returns its KPIs."""
    run_dir = out_dir / run
    if run_dir.exists() and any(run_dir.iterdir()):
        raise HilError(f"{run_dir} is not empty: choose a new --out")
    run_dir.mkdir(parents=True, exist_ok=True)
    env = private_ros_env(random.SystemRandom().randint(1, 101))
    controllers: list[NodeProcess] = []
    controlled = run == "controlled"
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
    kpis = kpis_from_bag(_bag_folder(run_dir), scn)
    kpis["wall_s"] = wall_s
    kpis["clock_mode"] = clock_mode
    kpis["lockstep_wait_for"] = wait_for
    kpis["lockstep_timeouts"] = counted_total(log, "lockstep")
    kpis["bag"] = str(_bag_folder(run_dir).relative_to(out_dir))
    kpis["controllers"] = [c.node for c in scn.controllers] if controlled else []
    return kpis


def run_scenario(
    scn: Scenario, out_dir: Path, *, real_time: bool = False, timeout_s: float = 3600.0
) -> dict[str, Any]:
    """Both runs, ``kpis.json`` and ``report.md``; returns the kpis mapping."""
    from drillstring_sim.hil.report import write_report

    out_dir.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {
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
        result[run] = run_once(scn, run, out_dir, real_time=real_time, timeout_s=timeout_s)
        print(
            f"hil {scn.name}: {run} done in {result[run]['wall_s']:.1f} s wall "
            f"({result[run]['duration_s']:.1f} s analysed)",
            flush=True,
        )
    (out_dir / "kpis.json").write_text(json.dumps(result, indent=2, allow_nan=True) + "\n")
    write_report(result, scn, out_dir)
    return result


def _cmd(args: argparse.Namespace) -> int:
    try:
        scn = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"drillstring-sim hil: error: {exc}", file=sys.stderr)
        return 2
    try:
        result = run_scenario(
            scn, Path(args.out), real_time=args.real_time, timeout_s=args.timeout_s
        )
    except (HilError, OSError, ValueError) as exc:
        print(f"drillstring-sim hil: error: {exc}", file=sys.stderr)
        return 1
    width = max(len(k) for k in KPI_KEYS)
    print(f"{'KPI':<{width}}  {'baseline':>14}  {'controlled':>14}")
    for key in KPI_KEYS:
        b, c = result["baseline"][key], result["controlled"][key]
        print(f"{key:<{width}}  {b:>14.5g}  {c:>14.5g}")
    print(f"wrote {Path(args.out) / 'kpis.json'} and {Path(args.out) / 'report.md'}")
    return 0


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
        "--timeout-s",
        type=float,
        default=3600.0,
        help="wall-time limit of each run (default 3600 s)",
    )
    p.set_defaults(func=_cmd)
