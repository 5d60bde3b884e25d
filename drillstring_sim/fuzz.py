"""Fuzzing the model's envelope (issue 25): seeded random-walk controller inputs over the
documented input ranges, driven through the public stepping API as the node and a controller
drive it.

One **sequence** is fully determined by its seed: the shipped case it runs (``config/default.yaml``,
``config/cases/*.yaml`` or the case and overrides of a ``config/scenarios/*.yaml``), the mesh
(5, 10, 20 or 50 m elements), the compensator on or off, which inputs a "controller" drives
(the others follow the case's embedded motion, as when a topic has never been published), and,
per driven input, a random walk over its documented range (``inputs.*`` of the config, the same
ranges the ROS boundary enforces: heave +/-3 m, drift +/-0.1 x the water depth in x and y,
rotary speed 0-25 rad/s, active compensator force +/-0.5 MN) published at a rate drawn between
1 and 100 Hz that changes at random times, with random holds and steps (a controller under
development). The node passes the latest value of every topic once per output period
(``Simulator.advance(StepInputs(...))``); so does :func:`run_sequence`.

A sequence **fails** when a run ends: ``SolverError`` (a step that does not converge even
subdivided, a non-finite state), ``StaticSolveError`` at set-up, or any other exception. Every
failure is reported with the seed that reproduces it (``drillstring-sim fuzz --seed N``).

The generator uses only ``numpy.random.default_rng(seed)`` streams, derived per purpose with
``SeedSequence.spawn``-like keys, so that a sequence is the same on every machine and does not
depend on the other sequences of a campaign.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import traceback
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

INPUT_FIELDS = ("heave_m", "drift_x_m", "drift_y_m", "rotary_speed_rad_s", "compensator_force_n")
MESHES_M = (5.0, 10.0, 20.0, 50.0)
PUBLISH_RATE_HZ = (1.0, 100.0)
DEFAULT_DURATION_S = 120.0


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
    """(config file or None for the default, overrides) of a shipped case name."""
    from drillstring_sim.config import config_dir

    root = config_dir()
    if name == "default":
        return None, []
    kind, _, stem = name.partition("/")
    if kind == "cases":
        return root / "cases" / f"{stem}.yaml", []
    if kind == "scenarios":
        from drillstring_sim.hil.scenario import load_scenario

        sc = load_scenario(root / "scenarios" / f"{stem}.yaml")
        return sc.case, list(sc.overrides)
    raise ValueError(f"unknown case {name!r}: default, cases/<name> or scenarios/<name>")


# ------------------------------------------------------------------------------ the spec
@dataclass(frozen=True)
class InputWalk:
    """How one driven input moves: a reflected random walk plus holds and steps, published at
    a rate that is redrawn at random times."""

    name: str
    volatility: float  # random-walk scale, in units of the range per sqrt(s)
    step_rate_hz: float  # mean rate of steps to a uniform value in the range
    hold_fraction: float  # fraction of the time the controller holds its value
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
    overrides: tuple[str, ...] = ()  # extra config overrides (a campaign's, not the seed's)

    def config_overrides(self) -> list[str]:
        """The case's overrides, then the fuzz's (mesh, compensator), then the extra ones."""
        _, case_over = case_source(self.case)
        return [
            *case_over,
            f"numerics.element_length_m={self.element_length_m:g}",
            f"compensator.enabled={'true' if self.compensator else 'false'}",
            *self.overrides,
        ]

    def describe(self) -> str:
        driven = ", ".join(w.name for w in self.walks) or "none"
        return (
            f"seed {self.seed}: {self.case}, {self.element_length_m:g} m elements, compensator "
            f"{'on' if self.compensator else 'off'}, {self.duration_s:g} s, driven: {driven}"
        )


def _rng(seed: int, purpose: int) -> np.random.Generator:
    """An independent stream per (seed, purpose): the spec, then one per input."""
    return np.random.default_rng(np.random.SeedSequence([seed, purpose]))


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

    ``cases``, ``meshes`` and ``compensator`` restrict the draw (a campaign on one mesh, say);
    with the same restrictions the same seed gives the same sequence."""
    # one stream per choice, so that restricting one choice leaves the others as they were
    names = list(cases) if cases is not None else shipped_cases()
    case = names[int(_rng(seed, 100).integers(len(names)))]
    mesh = float(meshes[int(_rng(seed, 101).integers(len(meshes)))])
    comp = bool(_rng(seed, 102).integers(2)) if compensator is None else bool(compensator)
    walks = []
    for k, name in enumerate(INPUT_FIELDS):
        rng = _rng(seed, 200 + k)
        driven = rng.uniform() < 0.85
        vol = float(np.exp(rng.uniform(math.log(0.02), math.log(0.5))))
        steps = float(np.exp(rng.uniform(math.log(0.005), math.log(0.5))))
        if rng.uniform() < 0.5:
            steps = 0.0
        hold = float(rng.uniform(0.0, 0.5))
        rate_change = float(np.exp(rng.uniform(math.log(0.01), math.log(0.5))))
        if driven:
            walks.append(InputWalk(name, vol, steps, hold, rate_change))
    return FuzzSpec(
        seed=seed,
        case=case,
        element_length_m=mesh,
        compensator=comp,
        duration_s=float(duration_s),
        walks=tuple(walks),
        overrides=tuple(overrides),
    )


def input_ranges(cfg) -> dict[str, tuple[float, float]]:
    """The documented range of every input for ``cfg`` (config ``inputs``, as the ROS boundary
    checks them): symmetric except the rotary speed, 0 .. limit."""
    from drillstring_sim.model.inputs import InputLimits

    lim = InputLimits.from_config(cfg).range_abs
    out = {k: (-v, v) for k, v in lim.items()}
    out["rotary_speed_rad_s"] = (0.0, lim["rotary_speed_rad_s"])
    return out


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
    """The value the node holds for this input at each output period: what the controller
    published last. The controller publishes at a rate drawn log-uniformly in 1-100 Hz
    (redrawn at random times); each publication moves the value by a reflected random walk
    step, or steps it to a uniform value, or (holding) leaves it."""
    rng = _rng(seed, purpose)
    span = hi - lo
    x = min(max(start, lo), hi)
    log_lo, log_hi = (math.log(r) for r in PUBLISH_RATE_HZ)
    rate = math.exp(rng.uniform(log_lo, log_hi))
    t_next = 0.0  # next publication
    t_rate = rng.exponential(1.0 / walk.rate_change_hz)  # next change of the publication rate
    holding = False
    t_hold = rng.exponential(10.0)  # the controller switches between walking and holding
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


def input_sequence(spec: FuzzSpec, cfg, initial: dict[str, float], period_s: float):
    """Per output period, the dict of StepInputs fields the node would pass (driven inputs
    only; the others None: embedded)."""
    n = round(spec.duration_s / period_s)
    ranges = input_ranges(cfg)
    streams = {}
    for walk in spec.walks:
        purpose = 1 + INPUT_FIELDS.index(walk.name)
        lo, hi = ranges[walk.name]
        streams[walk.name] = input_stream(
            walk, spec.seed, purpose, lo, hi, initial[walk.name], period_s, n
        )
    for _ in range(n):
        yield {name: next(s) for name, s in streams.items()}


# ------------------------------------------------------------------------------ running
@dataclass
class FuzzResult:
    """What one sequence did."""

    seed: int
    description: str
    ok: bool
    t_end_s: float
    wall_s: float
    error: str = ""  # type and message of the failure
    error_type: str = ""
    # extremes over the run (physical context of a failure)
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
            return (
                head + f"ok ({self.t_end_s:.1f} s in {self.wall_s:.0f} s wall; WOB max "
                f"{self.wob_max_n / 1e3:.0f} kN, top tension {self.top_tension_min_n / 1e3:.0f}"
                f"..{self.top_tension_max_n / 1e3:.0f} kN, {self.subdivided_steps} subdivided "
                f"steps, {self.inputs_limited_total} limited)"
            )
        return head + f"FAILED at t = {self.t_end_s:.3f} s: {self.error_type}: {self.error}"


def run_sequence(spec: FuzzSpec, *, on_output=None, compiled_steps: bool = True) -> FuzzResult:
    """Run the sequence of ``spec`` through ``Simulator.advance``; never raises for a model
    failure (it is the result). ``on_output(out)`` sees every StepOutputs."""
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator, StepInputs

    t0 = time.perf_counter()
    res = FuzzResult(seed=spec.seed, description=spec.describe(), ok=False, t_end_s=0.0, wall_s=0)
    try:
        path, _ = case_source(spec.case)
        cfg = load_config(path, spec.config_overrides())
        sim = Simulator(cfg)
        emb = sim.embedded_inputs(0.0)
        initial = {name: float(getattr(emb, name) or 0.0) for name in INPUT_FIELDS}
        for fields in input_sequence(spec, cfg, initial, sim.output_period_s):
            res.last_inputs = fields
            out = sim.advance(StepInputs(**fields))
            res.t_end_s = out.t_s
            res.wob_max_n = max(res.wob_max_n, out.wob_n)
            res.top_tension_min_n = min(res.top_tension_min_n, out.top_tension_n)
            res.top_tension_max_n = max(res.top_tension_max_n, out.top_tension_n)
            res.stroke_abs_max_m = max(res.stroke_abs_max_m, abs(out.stroke_m))
            res.bit_speed_abs_max_rad_s = max(res.bit_speed_abs_max_rad_s, abs(out.bit_speed_rad_s))
            res.hole_lateral_max_m = max(res.hole_lateral_max_m, out.hole_lateral_max_m)
            res.subdivided_steps += out.step_subdivisions
            res.inputs_limited_total = out.inputs_limited_total
            res.warnings = list(out.warnings)
            if on_output is not None:
                on_output(out)
        res.ok = True
    except Exception as exc:  # every way a run ends is the result
        res.error_type = type(exc).__name__
        res.error = str(exc)
        if res.error_type not in ("SolverError", "StaticSolveError"):
            res.error += "\n" + traceback.format_exc()
        t = getattr(exc, "t_s", None)
        if t is not None:
            res.t_end_s = float(t)
    res.wall_s = time.perf_counter() - t0
    return res


# ------------------------------------------------------------------------------ the CLI
def _parse_seeds(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        seeds += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m drillstring_sim.fuzz", description=__doc__.splitlines()[0]
    )
    add_arguments(parser)
    return run_cli(parser.parse_args(argv))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", default="0-19", help="seeds: 3 | 0-19 | 1,4,7-9")
    parser.add_argument("--duration", type=float, default=DEFAULT_DURATION_S, help="s per seq.")
    parser.add_argument("--case", action="append", help="restrict to these cases (repeatable)")
    parser.add_argument(
        "--mesh", type=float, action="append", help="restrict to these element lengths (m)"
    )
    parser.add_argument("--compensator", choices=["on", "off"], help="restrict the compensator")
    parser.add_argument("--set", action="append", default=[], help="extra config override")
    parser.add_argument("--json", type=Path, help="write every result to this JSON file")
    parser.add_argument("--list", action="store_true", help="print the specs, run nothing")


def run_cli(args: argparse.Namespace) -> int:
    comp = None if args.compensator is None else args.compensator == "on"
    specs = [
        draw_spec(
            s,
            cases=args.case,
            meshes=tuple(args.mesh) if args.mesh else MESHES_M,
            compensator=comp,
            duration_s=args.duration,
            overrides=args.set,
        )
        for s in _parse_seeds(args.seeds)
    ]
    if args.list:
        for sp in specs:
            print(sp.describe())
        return 0
    results = []
    for sp in specs:
        res = run_sequence(sp)
        results.append(res)
        print(res.line(), flush=True)
        if args.json is not None:
            args.json.write_text(json.dumps([asdict(r) for r in results], indent=1, default=str))
    failed = [r for r in results if not r.ok]
    print(f"{len(results)} sequences, {len(failed)} failed: seeds {[r.seed for r in failed]}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
