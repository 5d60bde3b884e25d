"""``drillstring-sim bench --accuracy``: speed against accuracy over a grid of dt and mesh size.

Each grid point (time step ``numerics.dt_s`` x target element length
``numerics.element_length_m``) runs the paper's Section 3.3 case (``config/cases/s3_3_sl15.yaml``
by default, the same as config/default.yaml) for ``--accuracy-duration`` simulated seconds. Its
real-time factor is timed on the stepping loop alone (set-up, static solve and JIT compilation
excluded; wall and CPU time), and the four Section 3.3 validation metrics (docs/validation.md,
:func:`drillstring_sim.validation.sensitivity.variant_values` on
:func:`drillstring_sim.analysis.metrics.compute_metrics`) are compared with those of the finest
point, the *reference* (0.5 ms / 5 m unless ``--reference`` says otherwise):

- ``wob_heave_bin_kn``: WOB amplitude in the spectral bin at the heave frequency (Fig. 13);
- ``bit_speed_max_rad_s``: the bit-speed peak, maximum of the bit speed (Fig. 14, the "nearly
  4 x the rotary speed" claim);
- ``stick_slip_hz``: stick-slip frequency, from complete stick-to-stick cycles (metrics.py),
  a slip shorter than :data:`MIN_SLIP_S` not ending a stick (metrics.py's default counts every
  threshold crossing: kept as ``stick_slip_every_crossing_hz``);
- ``mid_span_u_amp_m``: half the peak-to-peak lateral displacement at mid water depth.

Every point is compared with the reference at the same duration and output period (10 ms), so
the spectral bins are the same. A point that fails (no convergence, non-finite outputs, over
``--max-wall``) is a row with its error; the bench goes on. Points run in this process one
after the other (``--jobs 1``, the default: the timings do not compete), or as Dask tasks on a
LocalCluster of at most :data:`MAX_JOBS` workers (``--jobs 2``, the sweep machinery of
:mod:`drillstring_sim.sweep.cluster`), which is faster on the wall clock but times each point
while another runs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drillstring_sim.bench.common import machine, write_block

GRID_DT_S: tuple[float, ...] = (0.0005, 0.001, 0.002, 0.005)
GRID_ELEMENT_LENGTH_M: tuple[float, ...] = (5.0, 10.0, 20.0, 50.0)
REFERENCE: tuple[float, float] = (0.0005, 5.0)  # (dt_s, element_length_m): the finest point
DEFAULT_CASE = "s3_3_sl15"
DEFAULT_DURATION_S = 120.0
OUTPUT_PERIOD_S = 0.01  # as the validation cases; a multiple of every grid dt
TOLERANCE = 0.01  # "within 1 %" of the reference, per metric
# A stick interrupted by a slip shorter than this is one stick (the stick-slip frequency): the
# bit speed can cross the 0.1 rad/s stick threshold for one output sample inside a stick, and
# counting that as a cycle moves the frequency of a 120 s record by 1/13 (7.7 %) between
# otherwise identical runs (bench --accuracy, 2026-12-15).
MIN_SLIP_S = 0.1
MAX_JOBS = 2  # the project's machines have 2 cores shared by several users


@dataclass(frozen=True)
class Metric:
    """One accuracy metric: key in the row's ``values``, table header, unit."""

    key: str
    header: str
    unit: str


METRICS: tuple[Metric, ...] = (
    Metric("wob_heave_bin_kn", "WOB heave bin", "kN"),
    Metric("bit_speed_max_rad_s", "bit-speed peak", "rad/s"),
    Metric("stick_slip_hz", "stick-slip f", "Hz"),
    Metric("mid_span_u_amp_m", "mid-span u amp", "m"),
)


# Not in the four, shown beside them (sensitivity.py's columns): the true WOB drift
# amplitude, the 0.60-0.73 Hz torsional component at the monitor point (amplitude, frequency),
# the dominant bit-speed frequency and the stick fraction.
OTHER_METRICS: tuple[str, ...] = (
    "wob_drift_kn",
    "monitor_066_amp_rad_s",
    "monitor_066_hz",
    "bit_speed_dominant_hz",
    "stick_fraction",
)


def point_name(dt_s: float, element_length_m: float) -> str:
    """The name of a grid point, e.g. ``dt1ms_el10m``."""
    return f"dt{1e3 * dt_s:g}ms_el{element_length_m:g}m"


def output_period_s(dt_s: float) -> float:
    """10 ms when ``dt_s`` divides it, else the nearest whole multiple of ``dt_s``."""
    return max(1, round(OUTPUT_PERIOD_S / dt_s)) * dt_s


def point_overrides(dt_s: float, element_length_m: float) -> list[str]:
    """The config overrides of one grid point."""
    return [
        f"numerics.dt_s={dt_s!r}",
        f"numerics.element_length_m={element_length_m!r}",
        f"numerics.output_period_s={output_period_s(dt_s)!r}",
    ]


def grid_points(
    dts_s: Sequence[float], element_lengths_m: Sequence[float], reference: tuple[float, float]
) -> list[tuple[float, float]]:
    """The (dt, element length) points, the reference first (added when not in the grid)."""
    points = [(float(dt), float(el)) for dt in dts_s for el in element_lengths_m]
    ref = (float(reference[0]), float(reference[1]))
    return [ref] + [p for p in points if p != ref]


# ---------------------------------------------------------------------------------------------
# One grid point (in this process or in a Dask worker)


def run_point(
    raw_config: Mapping[str, Any],
    overrides: Sequence[str],
    dt_s: float,
    element_length_m: float,
    duration_s: float,
    max_wall_s: float | None = None,
    source: str = "",
) -> dict[str, Any]:
    """Run one grid point; returns its row (never raises: a failure is the row's ``error``)."""
    from drillstring_sim.analysis.metrics import (
        compute_metrics,
        forcing_periods,
        stick_slip_cycles,
        to_json,
    )
    from drillstring_sim.config import apply_overrides, load_config_dict
    from drillstring_sim.runner import simulate
    from drillstring_sim.validation.sensitivity import variant_values

    row: dict[str, Any] = {
        "name": point_name(dt_s, element_length_m),
        "dt_s": dt_s,
        "element_length_m": element_length_m,
        "duration_s": duration_s,
        "error": None,
    }
    t_start = time.perf_counter()
    corrections = 0.0
    wall0 = t_start

    def started(info: Any) -> None:
        row["dofs"] = int(info.dofs)
        row["elements"] = int(info.n_elements)
        row["setup_s"] = time.perf_counter() - t_start

    def check(k: int, out: Any) -> None:
        nonlocal corrections, wall0
        if k == 0:  # untimed: the first period also compiles what is left
            wall0 = time.perf_counter()
            return
        corrections += out.newton_iterations_mean * out.steps
        if not (math.isfinite(out.wob_n) and math.isfinite(out.bit_speed_rad_s)):
            raise FloatingPointError(f"non-finite outputs at t = {out.t_s:.3f} s")
        if max_wall_s and k % 100 == 0 and time.perf_counter() - wall0 > max_wall_s:
            raise TimeoutError(
                f"over --max-wall {max_wall_s:g} s at t = {out.t_s:.2f} of {duration_s:g} s"
            )

    try:
        cfg = load_config_dict(
            apply_overrides(
                dict(raw_config), [*overrides, *point_overrides(dt_s, element_length_m)]
            )
        )
        period = float(cfg.numerics.output_period_s)  # the simulator's: a whole multiple of dt
        n_out = max(2, round(duration_s / period))
        run = simulate(cfg, n_out * period, on_start=started, on_output=check, untimed_outputs=1)
        if run.error is not None:
            raise run.error
        wall, cpu = run.wall_s, run.cpu_s
        simulated = (run.n_outputs - 1) * run.period_s  # the timed part
        steps = (run.n_outputs - 1) * run.info.steps_per_output
        heave_t, drift_t = forcing_periods(cfg)
        record = run.record({"source": source, "case": row["name"]})
        metrics = to_json(compute_metrics(record, heave_period_s=heave_t, drift_period_s=drift_t))
        values = variant_values(metrics, record, wall)
        values["bit_speed_max_rad_s"] = float(record.bit_speed_rad_s.max())
        # metrics.py's cycle count, debounced: a slip shorter than MIN_SLIP_S is no cycle
        values["stick_slip_every_crossing_hz"] = values.pop("stick_slip_hz")
        cycles = stick_slip_cycles(record.t_s, record.bit_speed_rad_s, min_slip_s=MIN_SLIP_S)
        values["stick_slip_hz"] = cycles["frequency_hz"]
        row["stick_slip_cycles"] = cycles["cycles"]
        row.update(
            simulated_s=simulated,
            wall_s=wall,
            cpu_s=cpu,
            real_time_factor=simulated / wall,
            cpu_real_time_factor=simulated / cpu if cpu > 0 else float("nan"),
            step_us=1e6 * wall / steps,
            newton_corrections_per_step=corrections / steps,
            values={k: float(v) for k, v in values.items() if k != "wall_s"},
        )
    except Exception as exc:  # a failing point is a row, never the end of the bench
        row["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    row["elapsed_s"] = time.perf_counter() - t_start
    return row


def _dask_point(name: str, *args: Any) -> dict[str, Any]:
    """:func:`run_point` as a Dask task (single-threaded, reports its start)."""
    from drillstring_sim.sweep.case import limit_threads, notify

    limit_threads()
    notify("start", name)
    return run_point(*args)


# ---------------------------------------------------------------------------------------------
# The grid


def _relative(
    r: Mapping[str, Any], ref_values: Mapping[str, float] | None, keys: Sequence[str]
) -> dict[str, float]:
    dev: dict[str, float] = {}
    for k in keys:
        v = r.get("values", {}).get(k, float("nan")) if not r.get("error") else math.nan
        b = ref_values.get(k, float("nan")) if ref_values else float("nan")
        ok = v is not None and b is not None and math.isfinite(v) and math.isfinite(b) and b != 0
        dev[k] = (v - b) / abs(b) if ok else float("nan")
    return dev


def _max_abs(dev: Mapping[str, float]) -> float:
    """Largest |deviation|, NaN when any is undefined."""
    finite = [abs(d) for d in dev.values() if math.isfinite(d)]
    return max(finite) if finite and len(finite) == len(dev) else float("nan")


def deviations(rows: Sequence[dict[str, Any]], reference_name: str) -> None:
    """Add to every row ``deviation`` (relative, per metric, vs the reference row),
    ``max_abs_deviation`` and ``within_tolerance`` (every metric within :data:`TOLERANCE`),
    and the same for the other validation metrics of the row (:data:`OTHER_METRICS`):
    ``deviation_other``, ``max_abs_deviation_other``, ``within_tolerance_other``."""
    ref = next((r for r in rows if r["name"] == reference_name), None)
    ref_values = ref.get("values") if ref and not ref.get("error") else None
    for r in rows:
        for suffix, keys in (("", [m.key for m in METRICS]), ("_other", OTHER_METRICS)):
            dev = _relative(r, ref_values, keys)
            mx = _max_abs(dev)
            r["deviation" + suffix] = dev
            r["max_abs_deviation" + suffix] = mx
            r["within_tolerance" + suffix] = bool(math.isfinite(mx) and mx <= TOLERANCE)


def run_grid(
    raw_config: Mapping[str, Any],
    points: Sequence[tuple[float, float]],
    duration_s: float,
    overrides: Sequence[str] = (),
    jobs: int = 1,
    max_wall_s: float | None = None,
    source: str = "",
    log: Callable[[str], None] = print,
) -> list[dict[str, Any]]:
    """Run every point (the first is the reference); rows in the order of ``points``."""
    if not 1 <= jobs <= MAX_JOBS:
        raise ValueError(f"--jobs {jobs}: allowed 1 to {MAX_JOBS}")
    args = {
        point_name(dt, el): (raw_config, tuple(overrides), dt, el, duration_s, max_wall_s, source)
        for dt, el in points
    }
    rows: dict[str, dict[str, Any]] = {}

    def done(name: str, value: Any) -> None:
        row = value
        if not isinstance(value, dict):  # the task raised outside run_point or its worker died
            dt, el = args[name][2], args[name][3]
            row = {"name": name, "dt_s": dt, "element_length_m": el, "duration_s": duration_s}
            row["error"] = f"{type(value).__name__}: {value}".splitlines()[0]
        rows[name] = row
        state = (
            f"FAILED: {row['error']}" if row.get("error") else f"RTF {row['real_time_factor']:.2f}"
        )
        log(f"[{len(rows)}/{len(args)}] {name} {state} ({row.get('elapsed_s', 0.0):.0f} s)")

    if jobs == 1:
        for name, a in args.items():
            done(name, run_point(*a))
    else:
        from drillstring_sim.sweep.cluster import Task, dask_client
        from drillstring_sim.sweep.cluster import run_tasks as run_on_dask

        tasks = [Task(name, _dask_point, (name, *a)) for name, a in args.items()]
        with dask_client(None, jobs, dashboard_address="127.0.0.1:0") as (client, info):
            log(f"bench --accuracy: LocalCluster {info.scheduler}, {info.workers} worker(s)")
            run_on_dask(client, tasks, done)
    ordered = [rows[n] for n in args]
    deviations(ordered, point_name(*points[0]))
    return ordered


def accuracy_bench(
    case_path: Path,
    dts_s: Sequence[float] = GRID_DT_S,
    element_lengths_m: Sequence[float] = GRID_ELEMENT_LENGTH_M,
    duration_s: float = DEFAULT_DURATION_S,
    reference: tuple[float, float] = REFERENCE,
    overrides: Sequence[str] = (),
    jobs: int = 1,
    max_wall_s: float | None = None,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """The whole bench as a JSON-ready dict (NaN as None)."""
    from drillstring_sim.analysis.metrics import to_json
    from drillstring_sim.config import read_config_file

    if not duration_s > 0.0:
        raise ValueError(f"--accuracy-duration {duration_s!r}: must be > 0 s")
    raw = read_config_file(case_path)
    points = grid_points(dts_s, element_lengths_m, reference)
    t0 = time.perf_counter()
    rows = run_grid(raw, points, duration_s, overrides, jobs, max_wall_s, str(case_path), log)
    return to_json(
        {
            "case": str(case_path),
            "overrides": list(overrides),
            "duration_s": float(duration_s),
            "output_period_s": OUTPUT_PERIOD_S,
            "reference": {
                "name": point_name(*points[0]),
                "dt_s": points[0][0],
                "element_length_m": points[0][1],
            },
            "tolerance": TOLERANCE,
            "metrics": [{"key": m.key, "name": m.header, "unit": m.unit} for m in METRICS],
            "jobs": jobs,
            "machine": machine(),
            "total_wall_s": time.perf_counter() - t0,
            "rows": rows,
            "within_tolerance": [r["name"] for r in rows if r.get("within_tolerance")],
        }
    )


# ---------------------------------------------------------------------------------------------
# Output


def _f(x: Any, fmt: str) -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else fmt.format(x)


def format_table(res: Mapping[str, Any]) -> str:
    """Markdown table of the bench (one row per point), with the reference named."""
    ref = res["reference"]
    head = ["dt (ms)", "element (m)", "DOFs", "RTF", "RTF (CPU)"]
    head += [f"{m['name']} ({m['unit']}, dev %)" for m in res["metrics"]]
    head += ["max dev %", f"within {100 * res['tolerance']:g} %", "others: max dev %", "status"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in res["rows"]:
        cells = [f"{1e3 * r['dt_s']:g}", f"{r['element_length_m']:g}", _f(r.get("dofs"), "{:d}")]
        if r.get("error"):
            cells += ["n/a"] * (2 + len(res["metrics"]) + 3)
            cells.append("error: " + r["error"].replace("|", "/"))
        else:
            cells += [_f(r["real_time_factor"], "{:.2f}"), _f(r["cpu_real_time_factor"], "{:.2f}")]
            for m in res["metrics"]:
                v = r["values"].get(m["key"])
                d = r["deviation"].get(m["key"])
                dev = (
                    "ref"
                    if r["name"] == ref["name"]
                    else _f(None if d is None else 100 * d, "{:+.2f}")
                )
                cells.append(f"{_f(v, '{:.4g}')} ({dev})")
            mx = r.get("max_abs_deviation")
            cells.append(
                "ref"
                if r["name"] == ref["name"]
                else _f(None if mx is None else 100 * mx, "{:.2f}")
            )
            cells.append("yes" if r.get("within_tolerance") else "no")
            mo = r.get("max_abs_deviation_other")
            cells.append(
                "ref"
                if r["name"] == ref["name"]
                else _f(None if mo is None else 100 * mo, "{:.2f}")
            )
            cells.append("ok")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", *presets_table(res)]
    m = res["machine"]
    lines.append("")
    lines.append(
        f"Case {Path(res['case']).name}, {res['duration_s']:g} s simulated per point, outputs "
        f"every {1e3 * res['output_period_s']:g} ms; reference {1e3 * ref['dt_s']:g} ms / "
        f"{ref['element_length_m']:g} m; RTF timed on the stepping loop ({res['jobs']} "
        f"job(s)); {m['date_utc']}, commit {m['commit']}, load {m['load_average']}."
    )
    return "\n".join(lines)


def _fastest(rows: Sequence[Mapping[str, Any]], other: bool = False) -> str:
    ok = [
        r
        for r in rows
        if r.get("within_tolerance")
        and (r.get("within_tolerance_other") or not other)
        and r.get("cpu_real_time_factor")
    ]
    return max(ok, key=lambda r: r["cpu_real_time_factor"])["name"] if ok else "none"


def presets_table(res: Mapping[str, Any]) -> list[str]:
    """The ``numerics.preset`` values (config.py) with their row of this bench, and the fastest
    points within the tolerance (by CPU RTF: all of them and those at dt = 1 ms)."""
    from drillstring_sim.config import NUMERICS_PRESETS

    rows = res["rows"]
    lines = [
        "| preset | dt (ms) | element (m) | max dev % | within | RTF | RTF (CPU) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, v in NUMERICS_PRESETS.items():
        r = next(
            (
                x
                for x in rows
                if math.isclose(x["dt_s"], v["dt_s"])
                and math.isclose(x["element_length_m"], v["element_length_m"])
            ),
            None,
        )
        cells = [f"`{name}`", f"{1e3 * v['dt_s']:g}", f"{v['element_length_m']:g}"]
        if r is None or r.get("error"):
            cells += ["not in this run" if r is None else "error: " + r["error"]] + [""] * 3
        else:
            mx = r.get("max_abs_deviation")
            cells += [
                "ref"
                if r["name"] == res["reference"]["name"]
                else _f(None if mx is None else 100 * mx, "{:.2f}"),
                "yes" if r.get("within_tolerance") else "no",
                _f(r["real_time_factor"], "{:.2f}"),
                _f(r["cpu_real_time_factor"], "{:.2f}"),
            ]
        lines.append("| " + " | ".join(cells) + " |")
    at_1ms = [r for r in rows if math.isclose(r["dt_s"], 0.001)]
    tol = f"{100 * res['tolerance']:g} %"
    lines.append("")
    lines.append(
        f"Fastest (CPU RTF) with the four metrics within {tol}: {_fastest(rows)}, at dt = 1 ms "
        f"{_fastest(at_1ms)}; with the others ({', '.join(OTHER_METRICS)}) within {tol} too: "
        f"{_fastest(rows, True)}, at dt = 1 ms {_fastest(at_1ms, True)}."
    )
    return lines


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``--accuracy`` options of ``drillstring-sim bench``."""
    g = p.add_argument_group("accuracy bench (--accuracy)")
    g.add_argument(
        "--accuracy",
        action="store_true",
        help="speed against accuracy: the Section 3.3 case over a grid of dt x element length, "
        "metrics compared with the finest point",
    )
    g.add_argument(
        "--grid-dt",
        type=float,
        nargs="+",
        default=list(GRID_DT_S),
        metavar="S",
        help="time steps of the grid in s (default 0.0005 0.001 0.002 0.005)",
    )
    g.add_argument(
        "--grid-element-length",
        type=float,
        nargs="+",
        default=list(GRID_ELEMENT_LENGTH_M),
        metavar="M",
        help="element lengths of the grid in m (default 5 10 20 50)",
    )
    g.add_argument(
        "--reference",
        type=float,
        nargs=2,
        default=list(REFERENCE),
        metavar=("DT_S", "ELEMENT_M"),
        help="the point the others are compared with (default 0.0005 5; run even when not in "
        "the grid)",
    )
    g.add_argument(
        "--accuracy-duration",
        type=float,
        default=DEFAULT_DURATION_S,
        metavar="S",
        help=f"simulated seconds per point (default {DEFAULT_DURATION_S:g})",
    )
    g.add_argument(
        "--case",
        default=DEFAULT_CASE,
        help=f"case file or stem under config/cases (default {DEFAULT_CASE})",
    )
    g.add_argument(
        "--jobs",
        type=int,
        default=1,
        help=f"1: points one after the other in this process; up to {MAX_JOBS}: Dask "
        "LocalCluster workers",
    )
    g.add_argument(
        "--max-wall",
        type=float,
        default=None,
        metavar="S",
        help="a point stepping longer than this (wall s) is stopped and recorded as failed",
    )


def _case_path(name: str) -> Path:
    from drillstring_sim.config import ConfigError, cases_dir

    p = Path(name)
    if p.suffix in (".yaml", ".yml"):
        if not p.is_file():
            raise ConfigError(f"--case {name}: no such file")
        return p
    p = cases_dir() / f"{name}.yaml"
    if not p.is_file():
        have = ", ".join(sorted(q.stem for q in cases_dir().glob("*.yaml")))
        raise ConfigError(f"--case {name}: no such case (have: {have})")
    return p


def main(args: argparse.Namespace) -> int:
    """``bench --accuracy``: run the grid, print the table (or ``--json``)."""
    from drillstring_sim.config import ConfigError
    from drillstring_sim.sweep.cluster import ClusterError

    for flag, values in (
        ("--grid-dt", args.grid_dt),
        ("--grid-element-length", args.grid_element_length),
    ):
        bad = [v for v in values if not (math.isfinite(v) and v > 0)]
        if bad:
            print(f"bench: {flag}: {bad[0]!r} is not a positive number", file=sys.stderr)
            return 2
    if not 1 <= args.jobs <= MAX_JOBS:
        print(f"bench: --jobs {args.jobs}: allowed 1 to {MAX_JOBS}", file=sys.stderr)
        return 2
    if not (math.isfinite(args.accuracy_duration) and args.accuracy_duration > 0):
        print(
            f"bench: --accuracy-duration {args.accuracy_duration!r}: must be > 0 s", file=sys.stderr
        )
        return 2
    try:
        path = _case_path(args.case)
        res = accuracy_bench(
            path,
            args.grid_dt,
            args.grid_element_length,
            args.accuracy_duration,
            (args.reference[0], args.reference[1]),
            tuple(args.set),
            args.jobs,
            args.max_wall,
            log=lambda s: print(s, file=sys.stderr, flush=True),
        )
    except (ConfigError, ClusterError, ValueError) as exc:
        print(f"bench: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(res, indent=1) if args.json else format_table(res))
    if getattr(args, "readme", None):
        try:
            write_block(args.readme, "bench-accuracy", format_table(res))
        except ValueError as exc:
            print(f"bench: {exc}", file=sys.stderr)
            return 2
    return 0
