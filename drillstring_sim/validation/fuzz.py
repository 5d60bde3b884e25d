"""``drillstring-sim fuzz``: the model's envelope, fuzzed (issue 25).

Seeded random-walk controller inputs over the documented input ranges, stepped through the
model's public stepping API as the node and a controller step it: every output period the latest
value of each input goes to ``Simulator.advance(StepInputs(...))``
(:func:`drillstring_sim.runner.simulate` with ``inputs``).

One **sequence** is fully determined by its seed: the shipped case it runs
(``config/default.yaml``, ``config/cases/*.yaml``, or the case and overrides of a
``config/scenarios/*.yaml``), the mesh (5, 10, 20 or 50 m elements), the compensator on or off,
which inputs a "controller" drives (each with probability 0.85; the others follow the case's
embedded motion, as when a topic is never published) and, per driven input, a reflected random
walk over its documented range (the config's ``inputs.*``, the ranges the ROS boundary enforces:
heave +/-3 m, drift +/-0.1 x the water depth in x and in y, rotary speed 0-25 rad/s, active
compensator force +/-0.5 MN; with ``drawworks.enabled``, as in the drilling scenarios, also
the block velocity command within +/- ``drawworks.speed_limit_m_s``, 1 m/s, the range
``drawworks/block_velocity_cmd`` accepts) with random steps to a uniform value and random
holds, published at a rate drawn log-uniformly in 1-100 Hz and redrawn at random times.
Every choice comes from its own ``numpy.random.SeedSequence([seed, purpose])`` stream, so a
sequence is the same on every machine, does not depend on the others of a campaign, and
restricting one choice (say the mesh) leaves the others as they were.

A sequence **fails** when its run ends early: ``SolverError`` (a step that does not converge
even subdivided, a non-finite state), ``StaticSolveError`` at set-up, or any other exception.
Every failure is reported with the seed that reproduces it (``drillstring-sim fuzz --seeds N``
with the same restrictions). ``--jobs N`` runs the sequences as Dask tasks (the machinery of
``drillstring-sim sweep``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

INPUT_FIELDS = (
    "heave_m",
    "drift_x_m",
    "drift_y_m",
    "rotary_speed_rad_s",
    "compensator_force_n",
    "block_velocity_m_s",  # the drawworks command: driven only where the drawworks is on
)
DRAWWORKS_INPUT = "block_velocity_m_s"
MESHES_M = (5.0, 10.0, 20.0, 50.0)
PUBLISH_RATE_HZ = (1.0, 100.0)
DEFAULT_DURATION_S = 120.0
# stream purposes (SeedSequence([seed, purpose])): one per choice
_CASE, _MESH, _COMPENSATOR = 100, 101, 102
_WALK = 200  # + input index: the walk's parameters
_STREAM = 1  # + input index: the walk itself


# ------------------------------------------------------------------------------ the cases
def shipped_cases() -> list[str]:
    """Names of every shipped case: ``default``, ``cases/<stem>``, ``scenarios/<stem>``."""
    from drillstring_sim.config import config_dir

    root = config_dir()
    names = ["default"]
    names += [f"cases/{p.stem}" for p in sorted((root / "cases").glob("*.yaml"))]
    names += [f"scenarios/{p.stem}" for p in sorted((root / "scenarios").glob("*.yaml"))]
    return names


def case_source(name: str) -> tuple[Path | None, list[str]]:
    """(config file, None for the default; overrides) of a shipped case name. A scenario
    (hil/scenario.py owns the format) names its case relative to itself (null: the default)
    and config overrides; its controllers are not used here."""
    from drillstring_sim.config import config_dir, parse_yaml

    root = config_dir()
    if name == "default":
        return None, []
    kind, _, stem = name.partition("/")
    if kind == "cases":
        return root / "cases" / f"{stem}.yaml", []
    if kind == "scenarios":
        path = root / "scenarios" / f"{stem}.yaml"
        data = parse_yaml(path.read_text(encoding="utf-8"), str(path))
        case = data.get("case")
        return (None if case is None else (path.parent / case).resolve()), list(
            data.get("overrides") or []
        )
    raise ValueError(f"unknown case {name!r}: default, cases/<name> or scenarios/<name>")


# ------------------------------------------------------------------------------ the spec
@dataclass(frozen=True)
class InputWalk:
    """How one driven input moves: a reflected random walk with steps and holds, published at
    a rate that is redrawn at random times."""

    name: str
    volatility: float  # random-walk scale, in ranges per sqrt(s)
    step_rate_hz: float  # mean rate of steps to a uniform value of the range (0: none)
    hold_fraction: float  # share of the time the controller holds its value
    rate_change_hz: float  # mean rate at which the publication rate is redrawn


@dataclass(frozen=True)
class FuzzSpec:
    """Everything that defines one sequence (derived from ``seed`` by :func:`draw_spec`)."""

    seed: int
    case: str
    element_length_m: float
    compensator: bool
    duration_s: float
    walks: tuple[InputWalk, ...]  # the driven inputs; the others follow the embedded motion
    overrides: tuple[str, ...] = ()  # a campaign's extra config overrides (not the seed's)

    def config_overrides(self) -> list[str]:
        """The case's overrides, then the fuzz's (mesh, compensator), then the extra ones."""
        _, case_over = case_source(self.case)
        return [
            *case_over,
            f"numerics.element_length_m={self.element_length_m:g}",
            f"compensator.enabled={'true' if self.compensator else 'false'}",
            *self.overrides,
        ]

    def load_config(self) -> Any:
        """The sequence's SimConfig."""
        from drillstring_sim.config import load_config

        path, _ = case_source(self.case)
        return load_config(path, self.config_overrides())

    def describe(self) -> str:
        driven = ", ".join(w.name for w in self.walks) or "none"
        extra = f", --set {' '.join(self.overrides)}" if self.overrides else ""
        return (
            f"seed {self.seed}: {self.case}, {self.element_length_m:g} m elements, compensator "
            f"{'on' if self.compensator else 'off'}, {self.duration_s:g} s, driven: "
            f"{driven}{extra}"
        )


def _rng(seed: int, purpose: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, purpose]))


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def draw_spec(
    seed: int,
    *,
    cases: Sequence[str] | None = None,
    meshes: Sequence[float] = MESHES_M,
    compensator: bool | None = None,
    duration_s: float = DEFAULT_DURATION_S,
    overrides: Sequence[str] = (),
) -> FuzzSpec:
    """The sequence of ``seed``: case, mesh, compensator and input walks drawn from it.

    ``cases``, ``meshes`` and ``compensator`` restrict the draw; each choice has its own
    stream, so that restricting one leaves the others as they were. The block velocity
    command is driven only where the sequence's config has the drawworks on (its walk is
    drawn all the same, so that the other walks do not depend on it)."""
    names = list(cases) if cases else shipped_cases()
    case = names[int(_rng(seed, _CASE).integers(len(names)))]
    mesh = float(meshes[int(_rng(seed, _MESH).integers(len(meshes)))])
    comp = bool(_rng(seed, _COMPENSATOR).integers(2)) if compensator is None else compensator
    walks = []
    drawworks = _drawworks_on(case, mesh, bool(comp), overrides)
    for k, name in enumerate(INPUT_FIELDS):
        rng = _rng(seed, _WALK + k)
        driven = rng.uniform() < 0.85
        vol = _log_uniform(rng, 0.02, 0.5)
        steps = _log_uniform(rng, 0.005, 0.5)
        if rng.uniform() < 0.5:
            steps = 0.0
        hold = float(rng.uniform(0.0, 0.5))
        rate_change = _log_uniform(rng, 0.01, 0.5)
        if driven and (name != DRAWWORKS_INPUT or drawworks):
            walks.append(InputWalk(name, vol, steps, hold, rate_change))
    return FuzzSpec(seed, case, mesh, bool(comp), float(duration_s), tuple(walks), tuple(overrides))


def _drawworks_on(case: str, mesh: float, compensator: bool, overrides: Sequence[str]) -> bool:
    """Whether the sequence's config (case, its overrides, the fuzz's, the extra ones) has the
    drawworks on."""
    probe = FuzzSpec(0, case, mesh, compensator, 0.0, (), tuple(overrides))
    return bool(probe.load_config().drawworks.enabled)


# ------------------------------------------------------------------------------ the suite
# The suite (the slow test, ``drillstring-sim fuzz --suite``, the table of docs/model.md "The
# model's envelope"): first the four sequences that ended the run before issue 25's mends
# (commit 3529791's campaign, seeds 0-39 on 20 and 50 m, when the shipped cases were the default,
# 18 cases of sections 2.8-3.6 and five scenarios), pinned to the case and mesh drawn then,
# so that a case shipped since does not move them (their walks and compensator are their
# seed's: each choice has its own stream); then 16 seeds of the draw over every shipped case on
# 10, 20 and 50 m (5 m runs at 0.2-0.5 x real time; it is in the by-hand campaigns), not
# picked by outcome.
FORMER_FAILURES: tuple[tuple[int, str, float], ...] = (
    (13, "cases/s3_1_with_compensator", 20.0),
    (15, "cases/s2_8_kyllingstad", 20.0),
    (19, "cases/s3_2_case3_heave_and_drift", 20.0),
    (24, "cases/s3_4_tl40", 20.0),
)
SUITE_SEEDS = (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 14, 16, 17, 18)
SUITE_MESHES_M = (10.0, 20.0, 50.0)


def suite_specs(
    duration_s: float = DEFAULT_DURATION_S, overrides: Sequence[str] = ()
) -> list[FuzzSpec]:
    """The suite's 20 sequences (above), ``duration_s`` each."""
    pinned = [
        draw_spec(s, cases=[case], meshes=(mesh,), duration_s=duration_s, overrides=overrides)
        for s, case, mesh in FORMER_FAILURES
    ]
    drawn = [
        draw_spec(s, meshes=SUITE_MESHES_M, duration_s=duration_s, overrides=overrides)
        for s in SUITE_SEEDS
    ]
    return pinned + drawn


# ------------------------------------------------------------------------------ the inputs
def input_ranges(cfg: Any) -> dict[str, tuple[float, float]]:
    """The documented range of every input for ``cfg`` (config ``inputs``, as the ROS boundary
    checks them, model/inputs.InputLimits): symmetric, the rotary speed from 0; the block
    velocity command within the drive's speed limit (docs/ros_interface.md "Drilling")."""
    ip = cfg.inputs
    drift = ip.drift_limit_fraction_of_depth * cfg.well.water_depth_m
    block = cfg.drawworks.speed_limit_m_s
    return {
        "heave_m": (-ip.heave_limit_m, ip.heave_limit_m),
        "drift_x_m": (-drift, drift),
        "drift_y_m": (-drift, drift),
        "rotary_speed_rad_s": (0.0, ip.rotary_speed_limit_rad_s),
        "compensator_force_n": (-ip.compensator_force_limit_n, ip.compensator_force_limit_n),
        "block_velocity_m_s": (-block, block),
    }


def embedded_start(cfg: Any) -> dict[str, float]:
    """The embedded inputs at t = 0 (eqs 40-41, the configured rotary speed, no force, the
    configured block velocity command), where the walks start (StepInputs frame: heave up,
    drift along the drift direction)."""
    pf = cfg.platform
    hv, dr = pf.heave, pf.drift
    s0 = dr.mean_m + dr.amplitude_m * math.sin(-dr.phase_rad)
    td = cfg.top_drive
    return {
        "heave_m": hv.amplitude_m * math.sin(hv.phase_rad),
        "drift_x_m": s0 * math.cos(dr.direction_rad),
        "drift_y_m": s0 * math.sin(dr.direction_rad),
        "rotary_speed_rad_s": 0.0 if td.ramp_time_s > 0.0 else td.rotary_speed_rad_s,
        "compensator_force_n": 0.0,
        "block_velocity_m_s": cfg.drawworks.block_velocity_m_s,
    }


def _reflect(x: float, lo: float, hi: float) -> float:
    span = hi - lo
    if span <= 0.0:
        return lo
    y = (x - lo) % (2.0 * span)
    return lo + (y if y <= span else 2.0 * span - y)


def input_stream(
    walk: InputWalk,
    seed: int,
    purpose: int,
    lo: float,
    hi: float,
    start: float,
    period_s: float,
    n_periods: int,
) -> Iterator[float]:
    """The value the node holds for this input at each output period: the controller's last
    publication. The publication rate is drawn log-uniformly in 1-100 Hz and redrawn at random
    times (mean interval 1 / ``rate_change_hz``); each publication moves the value by a
    reflected random-walk step, or steps it to a uniform value, or (while the controller
    holds, switching every 10 s on average) leaves it."""
    rng = _rng(seed, purpose)
    span = hi - lo
    x = min(max(start, lo), hi)
    log_lo, log_hi = (math.log(r) for r in PUBLISH_RATE_HZ)
    rate = math.exp(rng.uniform(log_lo, log_hi))
    t_next = 0.0
    t_rate = rng.exponential(1.0 / walk.rate_change_hz)
    holding = False
    t_hold = rng.exponential(10.0)
    for k in range(n_periods):
        t = k * period_s
        while t + 1e-12 >= t_next:
            if t_next >= t_rate:
                rate = math.exp(rng.uniform(log_lo, log_hi))
                t_rate = t_next + rng.exponential(1.0 / walk.rate_change_hz)
            if t_next >= t_hold:
                holding = rng.uniform() < walk.hold_fraction
                t_hold = t_next + rng.exponential(10.0)
            dt = 1.0 / rate
            if not holding:
                if walk.step_rate_hz > 0.0 and rng.uniform() < walk.step_rate_hz * dt:
                    x = float(rng.uniform(lo, hi))
                else:
                    x = _reflect(x + walk.volatility * span * math.sqrt(dt) * rng.normal(), lo, hi)
            t_next += dt
        yield x


def input_sequence(spec: FuzzSpec, cfg: Any) -> Iterator[dict[str, float]]:
    """Per output period, the StepInputs fields the node would pass: the driven inputs (the
    others are left out: embedded)."""
    period = float(cfg.numerics.output_period_s)
    n = round(spec.duration_s / period)
    ranges = input_ranges(cfg)
    start = embedded_start(cfg)
    streams = {}
    for w in spec.walks:
        lo, hi = ranges[w.name]
        purpose = _STREAM + INPUT_FIELDS.index(w.name)
        streams[w.name] = input_stream(w, spec.seed, purpose, lo, hi, start[w.name], period, n)
    for _ in range(n):
        yield {name: next(s) for name, s in streams.items()}


# ------------------------------------------------------------------------------ running
@dataclass
class FuzzResult:
    """What one sequence did."""

    seed: int
    description: str
    ok: bool
    t_end_s: float = 0.0
    wall_s: float = 0.0
    cpu_s: float = 0.0  # this process's CPU time (the machine may be shared)
    error_type: str = ""
    error: str = ""  # the failure's message (the model's names the state)
    # extremes over the run: the physical context of a failure
    wob_max_n: float = 0.0
    top_tension_min_n: float = math.inf
    top_tension_max_n: float = -math.inf
    stroke_abs_max_m: float = 0.0
    bit_speed_abs_max_rad_s: float = 0.0
    hole_lateral_max_m: float = 0.0
    subdivided_steps: int = 0
    inputs_limited_total: int = 0
    warnings: list[str] = field(default_factory=list)
    last_inputs: dict[str, float] = field(default_factory=dict)

    def line(self) -> str:
        head = f"{self.description}: "
        if self.ok:
            return head + (
                f"ok ({self.t_end_s:.1f} s in {self.cpu_s:.0f} s CPU, {self.wall_s:.0f} s wall; "
                f"WOB max "
                f"{self.wob_max_n / 1e3:.0f} kN, top tension {self.top_tension_min_n / 1e3:.0f}"
                f"..{self.top_tension_max_n / 1e3:.0f} kN, {self.subdivided_steps} subdivided "
                f"steps, {self.inputs_limited_total} inputs limited)"
            )
        return head + f"FAILED at t = {self.t_end_s:.3f} s: {self.error_type}: {self.error}"


def run_sequence(spec: FuzzSpec, on_output: Callable[[Any], None] | None = None) -> FuzzResult:
    """Run the sequence of ``spec`` (runner.simulate with its inputs); a model failure, or any
    other exception, is the result, not raised. ``on_output(out)`` sees every StepOutputs."""
    from drillstring_sim.runner import simulate

    t0, c0 = time.perf_counter(), time.process_time()
    res = FuzzResult(seed=spec.seed, description=spec.describe(), ok=False)

    def take(k: int) -> dict[str, float]:
        res.last_inputs = next(seq)
        return res.last_inputs

    def seen(k: int, out: Any) -> None:
        res.t_end_s = out.t_s
        res.wob_max_n = max(res.wob_max_n, out.wob_n)
        res.top_tension_min_n = min(res.top_tension_min_n, out.top_tension_n)
        res.top_tension_max_n = max(res.top_tension_max_n, out.top_tension_n)
        res.stroke_abs_max_m = max(res.stroke_abs_max_m, abs(out.stroke_m))
        res.bit_speed_abs_max_rad_s = max(res.bit_speed_abs_max_rad_s, abs(out.bit_speed_rad_s))
        res.hole_lateral_max_m = max(res.hole_lateral_max_m, out.hole_lateral_max_m)
        res.subdivided_steps += out.step_subdivisions
        res.inputs_limited_total = out.inputs_limited_total
        if len(out.warnings) != len(res.warnings):
            res.warnings = list(out.warnings)
        if on_output is not None:
            on_output(out)

    try:
        cfg = spec.load_config()
        seq = input_sequence(spec, cfg)
        run = simulate(cfg, spec.duration_s, collect=False, on_output=seen, inputs=take)
        if run.error is not None:
            res.error_type = type(run.error).__name__
            res.error = str(run.error)
            t = getattr(run.error, "t_s", None)
            res.t_end_s = res.t_end_s if t is None else float(t)
        else:
            res.ok = True
    except Exception as exc:  # every way a run ends is the result (a bug is a failure too)
        res.error_type = type(exc).__name__
        res.error = f"{exc}\n{traceback.format_exc()}"
    res.wall_s = time.perf_counter() - t0
    res.cpu_s = time.process_time() - c0
    return res


def run_campaign(
    specs: Sequence[FuzzSpec],
    jobs: int = 1,
    scheduler: str | None = None,
    log: Callable[[str], None] = print,
) -> list[FuzzResult]:
    """Run every sequence, in this process (``jobs`` 1, no scheduler) or as Dask tasks (the
    sweep machinery, drillstring_sim.sweep.cluster); results in the order of ``specs``."""
    if jobs <= 1 and scheduler is None:
        results = []
        for sp in specs:
            results.append(run_sequence(sp))
            log(results[-1].line())
        return results
    from drillstring_sim.sweep.cluster import Task, dask_client, run_tasks

    by_seed: dict[str, FuzzResult] = {}

    def on_result(name: str, value: Any) -> None:
        sp = next(s for s in specs if f"seed{s.seed}" == name)
        if not isinstance(value, FuzzResult):  # the task raised or its worker died
            value = FuzzResult(sp.seed, sp.describe(), False, error_type=type(value).__name__,
                               error=str(value))  # fmt: skip
        by_seed[name] = value
        log(value.line())

    tasks = [Task(f"seed{sp.seed}", run_sequence, (sp,), cost=sp.duration_s) for sp in specs]
    with dask_client(scheduler, jobs, dashboard_address=None) as (client, _info):
        run_tasks(client, tasks, on_result)
    return [by_seed[f"seed{sp.seed}"] for sp in specs]


# ------------------------------------------------------------------------------ the CLI
def parse_seeds(text: str) -> list[int]:
    """``3`` | ``0-19`` | ``1,4,7-9``."""
    seeds: list[int] = []
    for part in text.split(","):
        a, _, b = part.strip().partition("-")
        seeds += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return seeds


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", help="seeds: 3 | 0-19 | 1,4,7-9 (0-19)")
    parser.add_argument(
        "--duration", type=float, default=DEFAULT_DURATION_S, help="s per sequence (120)"
    )
    parser.add_argument(
        "--case",
        action="append",
        metavar="NAME",
        help="draw among these cases only: default, cases/STEM, scenarios/STEM (repeatable)",
    )
    parser.add_argument(
        "--mesh",
        type=float,
        action="append",
        metavar="M",
        help="draw among these element lengths only (m, repeatable; default 5, 10, 20, 50)",
    )
    parser.add_argument("--compensator", choices=["on", "off"], help="fix the compensator")
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="extra config override"
    )
    parser.add_argument("--jobs", type=int, default=1, help="Dask worker processes (1: none)")
    parser.add_argument("--scheduler", help="address of a running Dask scheduler")
    parser.add_argument("--json", type=Path, help="write every result to this JSON file")
    parser.add_argument(
        "--markdown", type=Path, help="write the results as a table (with command, commit, date)"
    )
    parser.add_argument(
        "--suite",
        action="store_true",
        help="the slow suite's 20 sequences (the four former failures, then 16 drawn seeds; "
        "--duration and --set apply, --case, --mesh and --compensator do not; --seeds, if "
        "given, picks among them)",
    )
    parser.add_argument("--list", action="store_true", help="print the sequences, run nothing")


def specs_from_args(args: argparse.Namespace) -> list[FuzzSpec]:
    if getattr(args, "suite", False):
        specs = suite_specs(args.duration, args.set)
        if args.seeds is not None:
            wanted = set(parse_seeds(args.seeds))
            specs = [sp for sp in specs if sp.seed in wanted]
        return specs
    comp = None if args.compensator is None else args.compensator == "on"
    return [
        draw_spec(
            s,
            cases=args.case,
            meshes=tuple(args.mesh) if args.mesh else MESHES_M,
            compensator=comp,
            duration_s=args.duration,
            overrides=args.set,
        )
        for s in parse_seeds(args.seeds or "0-19")
    ]


def fuzz_main(args: argparse.Namespace) -> int:
    """Run the sequences; exit 0 iff none failed (2 for bad arguments)."""
    try:
        specs = specs_from_args(args)
    except (ValueError, OSError) as exc:
        print(f"fuzz: {exc}", file=sys.stderr)
        return 2
    if args.list:
        for sp in specs:
            print(sp.describe())
        return 0
    t0 = time.perf_counter()
    commit = _commit()  # the code that runs: a commit made during a long campaign is not it
    results = run_campaign(specs, args.jobs, args.scheduler)
    if args.json is not None:
        args.json.write_text(json.dumps([asdict(r) for r in results], indent=1, default=str))
    if args.markdown is not None:
        args.markdown.write_text(results_markdown(specs, results, sys.argv[1:], commit))
    failed = [r for r in results if not r.ok]
    print(
        f"{len(results)} sequences of {args.duration:g} s, {len(failed)} failed"
        + (f" (seeds {', '.join(str(r.seed) for r in failed)})" if failed else "")
        + f"; {time.perf_counter() - t0:.0f} s wall"
    )
    return 1 if failed else 0


def _commit() -> str:
    """The checkout's commit (``git describe``), or "unknown" outside a git checkout."""
    import subprocess

    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


def results_markdown(
    specs: Sequence[FuzzSpec],
    results: Sequence[FuzzResult],
    argv: Sequence[str],
    commit: str | None = None,
) -> str:
    """The campaign as a markdown table, headed by the command, commit (None: the checkout's
    now) and date that made it."""
    import datetime as _dt

    date = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    failed = sum(not r.ok for r in results)
    commit = commit or _commit()
    lines = [
        f"Generated by `drillstring-sim {' '.join(argv)}` at commit {commit} on {date}: "
        f"{len(results)} sequences, {failed} failed.",
        "",
        "| seed | case | mesh | compensator | driven | result | WOB max | top tension | "
        "subdivided steps | CPU |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for sp, r in zip(specs, results, strict=True):
        driven = ", ".join(w.name.rsplit("_", 1)[0] for w in sp.walks) or "-"
        result = "ok" if r.ok else f"**{r.error_type} at {r.t_end_s:.2f} s**"
        tension = (
            f"{r.top_tension_min_n / 1e3:.0f}..{r.top_tension_max_n / 1e3:.0f} kN"
            if math.isfinite(r.top_tension_min_n)
            else "-"
        )
        lines.append(
            f"| {sp.seed} | {sp.case} | {sp.element_length_m:g} m | "
            f"{'on' if sp.compensator else 'off'} | {driven} | {result} | "
            f"{r.wob_max_n / 1e3:.0f} kN | {tension} | {r.subdivided_steps} | "
            f"{r.cpu_s:.0f} s |"
        )
    return "\n".join(lines) + "\n"


def register(subparsers: Any) -> None:
    """Add the ``fuzz`` sub-command."""
    p = subparsers.add_parser(
        "fuzz",
        help="fuzz the model with seeded random controller inputs over the documented ranges",
        description=__doc__.split("\n\n")[1].replace("\n", " "),
    )
    add_arguments(p)
    p.set_defaults(func=fuzz_main)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m drillstring_sim.validation.fuzz")
    add_arguments(parser)
    return fuzz_main(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
