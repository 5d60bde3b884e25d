"""``drillstring-sim bench --scaling``: how the cost of the model grows with the string.

Three measurements, each a table of the README's "Performance" section:

- **element count**: the Section 3.3 string (config/default.yaml) at ``--element-length``
  (default 5 10 20 m), timed by :func:`drillstring_sim.bench.model.run_model_benchmark` (the
  figures of ``drillstring-sim bench``);
- **string length**: the same string lengthened or shortened to ``--string-length-km`` (default
  1 2 4 8 km) at 10 m elements, with the Section 3.3 proportions kept (:func:`length_overrides`:
  the 150 m collar, the water depth at 1200/2650 of the string, the monitor point at 1250/2650,
  the lower drag zone down to the mudline);
- **memory per DOF**: for every configuration of the two tables, the bytes the
  :class:`~drillstring_sim.model.Simulator` holds after construction and a first output period,
  and the peak during construction, both from :mod:`tracemalloc` (numpy arrays and Python
  objects; numba's compiled code and caches are not counted), with the least-squares slope
  against the DOF count.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import sys
import time
import tracemalloc
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from drillstring_sim.bench.common import machine, write_block

DEFAULT_ELEMENT_LENGTHS_M: tuple[float, ...] = (5.0, 10.0, 20.0)
DEFAULT_STRING_LENGTHS_KM: tuple[float, ...] = (1.0, 2.0, 4.0, 8.0)
STRING_ELEMENT_LENGTH_M = 10.0
# Section 3.3 proportions (config/default.yaml): 2650 m string, 150 m collar, 1200 m of water,
# monitor point at 1250 m.
BASE_STRING_M = 2650.0
COLLAR_M = 150.0
WATER_FRACTION = 1200.0 / BASE_STRING_M
MONITOR_FRACTION = 1250.0 / BASE_STRING_M


def length_overrides(string_length_m: float) -> list[str]:
    """Config overrides giving the default string a total length of ``string_length_m``."""
    if not string_length_m > COLLAR_M + 1.0:
        raise ValueError(
            f"string length {string_length_m:g} m: must exceed the {COLLAR_M:g} m collar"
        )
    water = WATER_FRACTION * string_length_m
    return [
        f"string.segments.0.length_m={string_length_m - COLLAR_M!r}",
        f"well.water_depth_m={water!r}",
        f"sea.drag_zones.1.to_depth_m={max(water, 150.0 + 1.0)!r}",
        f"numerics.monitor_depth_m={MONITOR_FRACTION * string_length_m!r}",
    ]


def measure_memory(overrides: Sequence[str]) -> dict[str, Any]:
    """tracemalloc bytes held by a Simulator (after one output period) and peak while built."""
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator

    cfg = load_config(None, list(overrides))
    gc.collect()
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        sim = Simulator(cfg)
        built_peak = tracemalloc.get_traced_memory()[1]
        sim.advance()
        gc.collect()
        held = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    dofs = int(sim.info.dofs)
    del sim
    gc.collect()
    return {
        "dofs": dofs,
        "held_bytes": held - base,
        "construction_peak_bytes": built_peak - base,
    }


def slope_per_dof(points: Sequence[tuple[int, float]], power: int = 1) -> float:
    """Least-squares ``b`` of ``bytes = a + b * DOFs**power`` (NaN with fewer than 2 distinct
    DOF counts)."""
    x = np.array([p[0] for p in points], dtype=float) ** power
    y = np.array([p[1] for p in points], dtype=float)
    if np.unique(x).size < 2:
        return float("nan")
    return float(np.polyfit(x, y, 1)[0])


def scaling_bench(
    element_lengths_m: Sequence[float] = DEFAULT_ELEMENT_LENGTHS_M,
    string_lengths_km: Sequence[float] = DEFAULT_STRING_LENGTHS_KM,
    dt_s: float = 0.001,
    duration_s: float = 10.0,
    overrides: Sequence[str] = (),
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """The three tables as a JSON-ready dict."""
    from drillstring_sim.analysis.metrics import to_json
    from drillstring_sim.bench.model import run_model_benchmark

    def timed(label: str, el: float, extra: list[str]) -> dict[str, Any]:
        log(f"bench --scaling: {label}")
        row = run_model_benchmark(el, dt_s, duration_s, overrides=(*extra, *overrides))
        mem_overrides = [
            f"numerics.element_length_m={el!r}",
            f"numerics.dt_s={dt_s!r}",
            f"numerics.output_period_s={max(dt_s, round(0.01 / dt_s) * dt_s)!r}",
            *extra,
            *overrides,
        ]
        row.update(measure_memory(mem_overrides))
        return row

    elements = [timed(f"{el:g} m elements", el, []) for el in element_lengths_m]
    strings = []
    for km in string_lengths_km:
        row = timed(f"{km:g} km string", STRING_ELEMENT_LENGTH_M, length_overrides(1e3 * km))
        row["string_length_m"] = 1e3 * km
        row["water_depth_m"] = WATER_FRACTION * 1e3 * km
        strings.append(row)
    rows = elements + strings
    return to_json(
        {
            "dt_s": dt_s,
            "duration_s": duration_s,
            "overrides": list(overrides),
            "machine": machine(),
            "element_count": elements,
            "string_length": strings,
            "memory": {
                "held_bytes_per_dof": slope_per_dof([(r["dofs"], r["held_bytes"]) for r in rows]),
                # the set-up solves dense eigenproblems per direction (model/damping.py,
                # Rayleigh fit of eqs 34-37): its peak grows as DOFs squared
                "construction_peak_bytes_per_dof2": slope_per_dof(
                    [(r["dofs"], r["construction_peak_bytes"]) for r in rows], power=2
                ),
                "held_bytes_per_dof_max": max(r["held_bytes"] / r["dofs"] for r in rows),
            },
        }
    )


def _num(x: Any, fmt: str) -> str:
    return "n/a" if x is None or not math.isfinite(x) else fmt.format(x)


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def format_tables(res: dict[str, Any]) -> str:
    """The README tables (markdown) of a :func:`scaling_bench` result."""

    def common(r: dict[str, Any]) -> list[str]:
        return [
            f"{r['dofs']:d}",
            f"{r['step_us']:.0f}",
            f"{r['real_time_factor']:.1f}",
            _num(r["simulated_s"] / r["cpu_s"] if r.get("cpu_s") else None, "{:.1f}"),
            f"{r['step_us_per_element']:.3f}",
            f"{r['newton_corrections_per_step']:.2f}",
            f"{r['held_bytes'] / 1e6:.1f}",
            f"{r['construction_peak_bytes'] / 1e6:.0f}",
        ]

    head = ["DOFs", "us/step", "RTF", "RTF (CPU)", "us/step/element", "corrections/step"]
    head += ["held MB", "build peak MB"]
    out = ["Element count (the 2650 m Section 3.3 string):", ""]
    out += [_row(["elements", *head]), "|" + "---|" * (len(head) + 1)]
    out += [_row([f"{r['element_length_m']:g} m", *common(r)]) for r in res["element_count"]]
    out += ["", f"String length ({STRING_ELEMENT_LENGTH_M:g} m elements):", ""]
    out += [_row(["string", "water depth", *head]), "|" + "---|" * (len(head) + 2)]
    out += [
        _row([f"{r['string_length_m'] / 1e3:g} km", f"{r['water_depth_m']:.0f} m", *common(r)])
        for r in res["string_length"]
    ]
    mem = res["memory"]
    m = res["machine"]

    def kb(x: Any) -> str:
        return "n/a" if x is None or not math.isfinite(x) else f"{x / 1e3:.2f} kB"

    out += [
        "",
        f"Memory per DOF (least-squares slope over every row above): held by a Simulator "
        f"{kb(mem['held_bytes_per_dof'])} per DOF; the peak while it is built grows as DOFs "
        f"squared, {_num(mem['construction_peak_bytes_per_dof2'], '{:.1f}')} bytes x DOFs^2.",
        "",
        f"dt {1e3 * res['dt_s']:g} ms, {res['duration_s']:g} s simulated per row; RTF on the "
        "wall clock and on the process CPU time (the latter less sensitive to other load); "
        f"{m['date_utc']}, commit {m['commit']}, {m['host_cpus']} CPUs, load {m['load_average']}.",
    ]
    return "\n".join(out)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``--scaling`` options of ``drillstring-sim bench``."""
    g = p.add_argument_group("scaling bench (--scaling; with --dt, --duration, --set)")
    g.add_argument(
        "--scaling",
        action="store_true",
        help="cost against element count and string length, memory per DOF (README tables)",
    )
    g.add_argument(
        "--scaling-element-length",
        type=float,
        nargs="+",
        default=list(DEFAULT_ELEMENT_LENGTHS_M),
        metavar="M",
        help="element lengths of the element-count table (default 5 10 20)",
    )
    g.add_argument(
        "--string-length-km",
        type=float,
        nargs="+",
        default=list(DEFAULT_STRING_LENGTHS_KM),
        metavar="KM",
        help="string lengths of the scaling table at 10 m elements (default 1 2 4 8)",
    )
    g.add_argument(
        "--readme",
        metavar="FILE",
        help="with --scaling or --accuracy: also write the tables into FILE (README.md) "
        "between its <!-- bench-scaling:begin/end --> or <!-- bench-accuracy:begin/end --> "
        "markers",
    )


def main(args: argparse.Namespace) -> int:
    """``bench --scaling``: print the tables (or ``--json``)."""
    from drillstring_sim.config import ConfigError
    from drillstring_sim.model import SolverError

    els = args.scaling_element_length
    for flag, values in (
        ("--scaling-element-length", els),
        ("--string-length-km", args.string_length_km),
    ):
        bad = [v for v in values if not (math.isfinite(v) and v > 0)]
        if bad:
            print(f"bench: {flag}: {bad[0]!r} is not a positive number", file=sys.stderr)
            return 2
    t0 = time.perf_counter()
    try:
        res = scaling_bench(
            els,
            args.string_length_km,
            args.dt,
            args.duration,
            tuple(args.set),
            log=lambda s: print(s, file=sys.stderr, flush=True),
        )
    except (ConfigError, SolverError, ValueError) as exc:
        print(f"bench: {exc}", file=sys.stderr)
        return 2
    res["total_wall_s"] = time.perf_counter() - t0
    print(json.dumps(res, indent=1) if args.json else format_tables(res))
    if args.readme:
        try:
            write_block(args.readme, "bench-scaling", format_tables(res))
        except ValueError as exc:
            print(f"bench: {exc}", file=sys.stderr)
            return 2
    return 0
