"""``drillstring-sim sweep-report DIR``: figures and a markdown summary of a sweep's results.

For each chosen metric (``--metrics``, else the sweep file's ``report.metrics``, else
:data:`DEFAULT_METRICS` that the table has) and each axis: the metric against the axis (one line
per combination of the other axes' values; points for random axes), and for every pair of grid
or zip axes a heat map of the metric (mean over the other axes). With the sweep file's
``report.scatter`` (``{x: column, y: [column, ...]}``): each ``y`` against ``x`` over all cases
in one figure, with Spearman's rank correlation in a table. Only cases with status ``ok`` are
plotted; the others are listed with their errors. Output: ``DIR/report/*.png`` and
``DIR/report.md``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import re
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from drillstring_sim.sweep import results as res

REPORT_DIR = "report"
REPORT_MD = "report.md"
MAX_TABLE_ROWS = 200
MAX_LINES = 12  # curves per "metric vs axis" plot; beyond, the other axes are averaged
DEFAULT_METRICS: tuple[str, ...] = (
    # a controller sweep's: the KPIs of hil (docs/controllers.md)
    "kpis.stick_fraction",
    "kpis.stick_slip_severity",
    "kpis.wob_heave_amplitude_n",
    "kpis.stroke_range_m",
    "kpis.bounce_events",
    "kpis.surface_torque_max_nm",
    "metrics.spectra.wob.components.heave.true_amp",
    "metrics.stroke.range",
    "metrics.wob.min",
    "metrics.mid_seawater_u.range",
    "metrics.top_tension.max",
    "metrics.top_tension.range",
    "summary.stick_fraction",
    "metrics.stick_slip.severity",
    "metrics.bit_speed.max_over_rotary",
    "metrics.events.bounce_entries",
)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)


def _number(x: Any) -> float:
    if isinstance(x, bool) or x is None:
        return math.nan
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _sort_key(values: tuple) -> tuple:
    """Numbers in numeric order, other values after them by text."""
    return tuple(
        (0, _number(v), "") if math.isfinite(_number(v)) else (1, 0.0, str(v)) for v in values
    )


def _is_numeric_axis(rows: Sequence[Mapping[str, Any]], axis: str) -> bool:
    return all(math.isfinite(_number(r.get(axis))) for r in rows)


def choose_metrics(rows: Sequence[Mapping[str, Any]], requested: Sequence[str] = ()) -> list[str]:
    """The metric columns to plot: ``requested`` (each must be a column), else the defaults
    present with at least one finite value."""
    cols = {k for r in rows for k in r}
    if requested:
        missing = [m for m in requested if m not in cols]
        if missing:
            raise ValueError(
                f"no column {missing[0]!r} in the results table; columns start with "
                "summary. or metrics. (see results.csv)"
            )
        return list(requested)
    return [m for m in DEFAULT_METRICS if any(math.isfinite(_number(r.get(m))) for r in rows)]


def _label(values: Mapping[str, Any]) -> str:
    return ", ".join(
        f"{k.rsplit('.', 1)[-1]} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
        for k, v in values.items()
    )


def plot_metric_vs_axis(
    rows: Sequence[Mapping[str, Any]], metric: str, axis: str, axes: Sequence[str], path: Path
) -> Path:
    """One PNG: ``metric`` against ``axis``, a line per combination of the other axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    others = [a for a in axes if a != axis]
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(a) for a in others), []).append(r)
    numeric = _is_numeric_axis(rows, axis)
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=100)
    if len(groups) > MAX_LINES or not numeric:
        xs = [r.get(axis) if not numeric else _number(r.get(axis)) for r in rows]
        ax.plot(
            xs if numeric else [str(x) for x in xs],
            [_number(r.get(metric)) for r in rows],
            "o",
            ms=4,
        )
    else:
        for key, members in sorted(groups.items(), key=lambda kv: _sort_key(kv[0])):
            members = sorted(members, key=lambda r: _number(r.get(axis)))
            label = _label(dict(zip(others, key, strict=True))) if others else None
            ax.plot(
                [_number(r.get(axis)) for r in members],
                [_number(r.get(metric)) for r in members],
                "o-",
                ms=4,
                label=label,
            )
        if others:
            ax.legend(fontsize=7)
    ax.set_xlabel(axis)
    ax.set_ylabel(metric.replace("metrics.", "").replace("summary.", ""))
    ax.set_title(f"{metric}\nagainst {axis}", fontsize=9)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_heat_map(
    rows: Sequence[Mapping[str, Any]], metric: str, x_axis: str, y_axis: str, path: Path
) -> Path:
    """One PNG: the mean of ``metric`` over the cases at each (x, y) pair of axis values."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    xs = sorted({r.get(x_axis) for r in rows}, key=_number)
    ys = sorted({r.get(y_axis) for r in rows}, key=_number)
    grid = np.full((len(ys), len(xs)), np.nan)
    for j, y in enumerate(ys):
        for i, x in enumerate(xs):
            vals = [
                _number(r.get(metric)) for r in rows if r.get(x_axis) == x and r.get(y_axis) == y
            ]
            vals = [v for v in vals if math.isfinite(v)]
            if vals:
                grid[j, i] = float(np.mean(vals))
    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=100)
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")
    im = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap=cmap)
    ax.set_xticks(range(len(xs)), [f"{_number(x):g}" for x in xs], fontsize=8)
    ax.set_yticks(range(len(ys)), [f"{_number(y):g}" for y in ys], fontsize=8)
    for j, i in itertools.product(range(len(ys)), range(len(xs))):
        if math.isfinite(grid[j, i]):
            ax.text(i, j, f"{grid[j, i]:.3g}", ha="center", va="center", fontsize=7, color="w")
    ax.set_xlabel(x_axis)
    ax.set_ylabel(y_axis)
    ax.set_title(metric, fontsize=9)
    fig.colorbar(im, ax=ax)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def rank_correlation(rows: Sequence[Mapping[str, Any]], x: str, y: str) -> dict[str, float | int]:
    """Spearman's rank correlation of columns ``y`` and ``x`` over the rows where both are
    finite: ``rho``, its two-sided ``p`` (no correlation as the null hypothesis) and ``n``.
    A constant column has no rank correlation (NaN)."""
    import numpy as np
    from scipy.stats import spearmanr

    pairs = [(_number(r.get(x)), _number(r.get(y))) for r in rows]
    pairs = [(a, b) for a, b in pairs if math.isfinite(a) and math.isfinite(b)]
    n = len(pairs)
    if n < 3:
        return {"rho": math.nan, "p": math.nan, "n": n}
    xs, ys = np.array(pairs).T
    if np.ptp(xs) == 0.0 or np.ptp(ys) == 0.0:
        return {"rho": math.nan, "p": math.nan, "n": n}
    result = spearmanr(xs, ys)
    return {"rho": float(result.statistic), "p": float(result.pvalue), "n": n}


def plot_scatter(
    rows: Sequence[Mapping[str, Any]],
    x: str,
    ys: Sequence[str],
    path: Path,
    colour_by: str | None = None,
    title: str = "",
) -> Path:
    """One PNG: a panel per ``ys`` column against ``x``, every case a point (coloured by the
    values of ``colour_by``), Spearman's rho in each panel's title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(ys)
    cols = min(n, 2)
    nrows = math.ceil(n / cols)
    fig, axs = plt.subplots(nrows, cols, figsize=(5.2 * cols, 3.8 * nrows), dpi=100, squeeze=False)
    groups: dict[Any, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault(r.get(colour_by) if colour_by else None, []).append(r)
    for ax, y in zip(axs.flat, ys, strict=False):
        for key in sorted(groups, key=lambda k: _sort_key((k,))):
            members = groups[key]
            label = None if colour_by is None else f"{colour_by.rsplit('.', 1)[-1]} = {key}"
            ax.plot(
                [_number(r.get(x)) for r in members],
                [_number(r.get(y)) for r in members],
                "o",
                ms=4,
                label=label,
            )
        c = rank_correlation(rows, x, y)
        ax.set_title(
            f"{y.rsplit('.', 1)[-1]}: Spearman rho = {_fmt(c['rho'])} (p = {_fmt(c['p'])}, "
            f"n = {c['n']})",
            fontsize=8,
        )
        ax.set_xlabel(x.replace("metrics.", "").replace("summary.", ""), fontsize=8)
        ax.set_ylabel(y.replace("metrics.", "").replace("summary.", ""), fontsize=8)
        ax.grid(True, alpha=0.3)
        if colour_by is not None:
            ax.legend(fontsize=6)
    for ax in list(axs.flat)[n:]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.4g}" if math.isfinite(x) else "n/a"
    return "" if x is None else str(x).replace("|", "/")


def write_report(out_dir: Path, metrics: Sequence[str] = ()) -> Path:
    """Write ``DIR/report/*.png`` and ``DIR/report.md``; returns the markdown path."""
    out_dir = Path(out_dir)
    manifest = res.read_manifest(out_dir)
    rows = res.read_table(out_dir)
    axes = [a for a in manifest["axes"] if any(a in r for r in rows)]
    kinds = manifest.get("axis_kinds", {})
    chosen = choose_metrics(rows, metrics or manifest.get("report_metrics") or ())
    # a controller sweep's baselines (no controller: the controller axes are empty) are a
    # table of their own; the figures are of the controlled cases
    baselines = [r for r in rows if r.get("controlled") is False]
    ok = [r for r in rows if r.get("status") == "ok" and r.get("controlled") is not False]
    fig_dir = out_dir / REPORT_DIR
    fig_dir.mkdir(parents=True, exist_ok=True)
    figures: list[tuple[str, Path]] = []
    plottable = [a for a in axes if _is_numeric_axis(ok, a)] if ok else []
    if ok:
        for metric in chosen:
            if not any(math.isfinite(_number(r.get(metric))) for r in ok):
                continue
            for axis in axes:
                p = fig_dir / f"{_safe(metric)}__vs__{_safe(axis)}.png"
                plot_metric_vs_axis(ok, metric, axis, axes, p)
                figures.append((f"{metric} against {axis}", p))
            # zipped axes move together: the first one stands for its block in the maps
            first_zip = next((a for a in plottable if kinds.get(a) == "zip"), None)
            paired = [
                a
                for a in plottable
                if kinds.get(a) == "grid" or (kinds.get(a) == "zip" and a == first_zip)
            ]
            for x_axis, y_axis in itertools.combinations(paired, 2):
                if kinds.get(x_axis) == kinds.get(y_axis) == "zip":
                    continue  # zipped axes move together: no grid to map
                p = fig_dir / f"{_safe(metric)}__map__{_safe(x_axis)}__{_safe(y_axis)}.png"
                plot_heat_map(ok, metric, x_axis, y_axis, p)
                figures.append((f"{metric} over {x_axis} x {y_axis}", p))

    scatter = manifest.get("report_scatter")
    correlations: list[tuple[str, dict[str, float | int]]] = []
    if ok and scatter:
        colour = scatter.get("colour") or next(
            (a for a in axes if kinds.get(a) == "zip"), axes[0] if axes else None
        )
        p = fig_dir / f"{_safe(scatter['x'])}__scatter.png"
        plot_scatter(ok, scatter["x"], scatter["y"], p, colour_by=colour)
        figures.insert(0, (f"{', '.join(scatter['y'])} against {scatter['x']}", p))
        correlations = [(y, rank_correlation(ok, scatter["x"], y)) for y in scatter["y"]]

    counts: dict[str, int] = {}
    for r in rows:
        counts[str(r.get("status"))] = counts.get(str(r.get("status")), 0) + 1
    walls = [_number(r.get("wall_s")) for r in rows]
    walls = [w for w in walls if math.isfinite(w)]
    lines = [
        f"# Sweep report: {Path(manifest.get('sweep', '')).name}",
        "",
        f"Generated by `drillstring-sim sweep-report {out_dir}` from {res.TABLE_PARQUET}.",
        "",
        f"- sweep file: `{manifest.get('sweep')}`; base: `{manifest.get('base')}`"
        + (
            f"; scenario: `{manifest['scenario']['file']}` (controllers in process, "
            f"{manifest['scenario']['duration_s']:g} s, KPIs from "
            f"{manifest['scenario']['analysis_start_s']:g} s)"
            if manifest.get("scenario")
            else ""
        ),
        f"- {manifest.get('description') or 'no description'}",
        "- axes: " + (", ".join(f"`{a}` ({kinds.get(a, '?')})" for a in axes) or "none"),
        "- overrides of every case: "
        + (", ".join(f"`{o}`" for o in manifest.get("overrides", [])) or "none"),
        f"- cases: {len(manifest.get('cases', []))} planned, {len(rows)} with results: "
        + ", ".join(f"{n} {s}" for s, n in sorted(counts.items())),
        "- wall time per case: "
        + (f"mean {sum(walls) / len(walls):.1f} s, max {max(walls):.1f} s" if walls else "n/a"),
        "",
        "## Cases",
        "",
    ]
    head = ["index", *axes, "status", *[m.split(".", 1)[-1] for m in chosen]]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows[:MAX_TABLE_ROWS]:
        cells = [r.get("index"), *[r.get(a) for a in axes], r.get("status")]
        cells += [r.get(m) for m in chosen]
        lines.append("| " + " | ".join(_fmt(c) for c in cells) + " |")
    if len(rows) > MAX_TABLE_ROWS:
        lines.append(f"\n({len(rows) - MAX_TABLE_ROWS} more rows in {res.TABLE_CSV})")
    if correlations:
        lines += [
            "",
            f"## Rank correlations with `{scatter['x']}`",
            "",
            "Spearman's rho over the cases that completed (p: two-sided, no correlation as the "
            "null hypothesis).",
            "",
            "| column | rho | p | n |",
            "|---|---:|---:|---:|",
        ]
        for y, c in correlations:
            lines.append(f"| `{y}` | {_fmt(c['rho'])} | {_fmt(c['p'])} | {c['n']} |")
    if baselines:
        config_axes = [a for a in axes if not a.startswith("controllers.")]
        lines += [
            "",
            "## Baselines (no controller)",
            "",
            "The scenario's case without its controllers, once per configuration; the table "
            "above has their rows too (controller axes empty), the figures do not.",
            "",
        ]
        head = [*config_axes, "status", *[m.split(".", 1)[-1] for m in chosen]]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in baselines:
            cells = [*[r.get(a) for a in config_axes], r.get("status")]
            cells += [r.get(m) for m in chosen]
            lines.append("| " + " | ".join(_fmt(c) for c in cells) + " |")
    bad = [r for r in rows if r.get("status") != "ok"]
    if bad:
        lines += ["", "## Cases that did not complete", ""]
        for r in bad:
            where = ", ".join(f"{a} = {_fmt(r.get(a))}" for a in axes)
            lines.append(
                f"- case {r.get('index')} (`{r.get('case_id')}`, {where}): {r.get('status')}: "
                f"{_fmt(r.get('error'))}"
            )
    lines += ["", "## Figures", ""]
    if not figures:
        lines.append("No case completed: nothing to plot.")
    for caption, p in figures:
        lines += [f"![{caption}]({REPORT_DIR}/{p.name})", ""]
    md = out_dir / REPORT_MD
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return md


def replace_block(text: str, name: str, block: str) -> str:
    """``text`` with the lines between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``
    replaced by ``block`` (ValueError when the markers are missing)."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise ValueError(f"no {begin} ... {end} markers")
    return text[: i + len(begin)] + "\n" + block.rstrip("\n") + "\n" + text[j:]


def bench_docs_block(bench_dir: Path, bench: Mapping[str, Any], docs: Path) -> str:
    """The markdown block of a ``--bench-workers`` run of a sweep for the docs: how it was
    made (command, commit, date), the runs (cases, wall time per worker count, speed-up, load),
    the controlled cases' heat maps (copied to ``<docs folder>/sweeps/<sweep name>/``) and,
    for a controller sweep, its baselines."""
    import shutil

    runs = list(bench["runs"])
    if not runs:
        raise ValueError("the benchmark has no finished run")
    last = runs[-1]
    run_dir = Path(last["out"])
    if not run_dir.is_dir():
        run_dir = Path(bench_dir) / Path(last["out"]).name
    md = write_report(run_dir)
    stem = Path(bench["sweep"]).stem
    fig_dir = docs.parent / "sweeps" / stem
    fig_dir.mkdir(parents=True, exist_ok=True)
    for old in fig_dir.glob("*.png"):
        old.unlink()
    maps = sorted((run_dir / REPORT_DIR).glob("*__map__*.png"))
    for p in maps:
        shutil.copy2(p, fig_dir / p.name)
    rel = fig_dir.relative_to(docs.parent)
    sweep_file = Path(bench["sweep"])
    try:
        shown = sweep_file.resolve().relative_to(Path.cwd())
    except ValueError:
        shown = sweep_file
    counts = ",".join(str(r["workers"]) for r in runs if r["round"] == 1)
    lines = [
        f"Generated by `drillstring-sim sweep {shown} --out DIR --bench-workers {counts} --json "
        f"> BENCH.json` and `drillstring-sim sweep-report DIR --bench-json BENCH.json "
        f"--write-docs {docs.name}`; commit {bench.get('commit') or 'unknown'}, "
        f"{bench.get('date_utc') or 'date unknown'}, {bench['cases']} cases, "
        f"{bench.get('cpu_count')} cores shared with the rest of the team (load average below).",
        "",
        "| round | workers | sweep on the warm cluster (s) | speed-up vs 1 | end to end (s) | "
        "cases got (share of a core) | load average before / after | results identical |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        lines.append(
            f"| {r['round']} | {r['workers']} | {r['wall_s']:.1f} | {r['speedup_vs_first']:.2f} | "
            f"{r['end_to_end_s']:.1f} | {r['cpu_share']} | "
            f"{r['load_average_1min_before']:.1f} / {r['load_average_1min_after']:.1f} | "
            f"{'yes' if r['identical_to_first'] else 'NO'} |"
        )
    text = md.read_text(encoding="utf-8")
    k = text.find("## Baselines (no controller)")
    if k >= 0:
        part = text[k:].split("\n## ", 1)[0]
        table = [ln for ln in part.splitlines() if ln.startswith("|")]
        lines += ["", "Baselines (the scenario without its controller):", "", *table]
    for p in maps:
        lines += ["", f"![{p.stem}]({rel}/{p.name})"]
    return "\n".join(lines) + "\n"


def _run(args: argparse.Namespace) -> int:
    if args.bench_json:
        import json

        try:
            bench = json.loads(Path(args.bench_json).read_text(encoding="utf-8"))
            docs = Path(args.write_docs) if args.write_docs else None
            block = bench_docs_block(Path(args.dir), bench, docs or Path("docs/sweeps.md"))
            if docs is None:
                print(block)
            else:
                name = "sweep-" + Path(bench["sweep"]).stem
                docs.write_text(
                    replace_block(docs.read_text(encoding="utf-8"), name, block), encoding="utf-8"
                )
                print(f"drillstring-sim sweep-report: wrote {name} in {docs}", file=sys.stderr)
        except (OSError, ValueError, KeyError) as exc:
            print(f"drillstring-sim sweep-report: {args.dir}: {exc}", file=sys.stderr)
            return 2
        return 0
    try:
        md = write_report(Path(args.dir), args.metrics or ())
    except (OSError, ValueError, KeyError) as exc:
        print(f"drillstring-sim sweep-report: {args.dir}: {exc}", file=sys.stderr)
        return 2
    print(f"drillstring-sim sweep-report: wrote {md}", file=sys.stderr)
    return 0


def register(subparsers: Any) -> None:
    """Add the ``sweep-report`` command."""
    p = subparsers.add_parser(
        "sweep-report",
        help="figures and a markdown summary of a sweep's results",
        description="Plot each metric of DIR/results.parquet against each axis of the sweep "
        "(heat maps for pairs of axes) into DIR/report/ and write DIR/report.md.",
    )
    p.add_argument("dir", metavar="DIR", help="output folder of `drillstring-sim sweep`")
    p.add_argument(
        "--metrics",
        nargs="+",
        default=None,
        metavar="COLUMN",
        help="result columns to plot (default: the sweep file's report.metrics, else a "
        "standard set)",
    )
    p.add_argument(
        "--bench-json",
        metavar="FILE",
        default=None,
        help="the --json output of `sweep ... --bench-workers` whose runs are under DIR: print "
        "(or, with --write-docs, write) the docs block of the benchmark and its heat maps",
    )
    p.add_argument(
        "--write-docs",
        metavar="FILE",
        default=None,
        help="with --bench-json: replace the block <!-- sweep-NAME:begin/end --> in FILE",
    )
    p.set_defaults(func=_run)
