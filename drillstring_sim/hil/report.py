"""``report.md`` of a HIL scenario and the generated blocks of docs/controllers.md.

Both are written from a run's result (``kpis.json``): the KPI table of every run side by side
(baseline, matched-speed baseline where one ran, controlled), the speed statement that says
whether the comparison is at the same mean speed, the targets and what each run met, and for a
scenario with variants the robustness table (one row per variant). ``report.md`` adds figures
(``figures/``, through :mod:`drillstring_sim.analysis.figures`): bit speed, WOB, surface torque
and compensator stroke against time, and the amplitude spectra of the WOB and the bit speed
over the analysis window. ``write_docs`` replaces the ``<!-- hil:NAME:begin -->`` block of a
scenario in docs/controllers.md (the command, the commit and the date first). A result of
``hil --in-process`` has the same layout (no bags: its Records are handed in).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from drillstring_sim.hil.kpis import KPI_DOCS, KPI_KEYS, SPEED_MATCH_TOLERANCE
from drillstring_sim.hil.scenario import TARGETS

__all__ = [
    "default_docs_path",
    "docs_block",
    "kpi_definitions",
    "speed_statement",
    "write_docs",
    "write_report",
]

_SERIES = (
    ("bit_speed", "bit_speed_rad_s", "bit speed (rad/s)", 1.0),
    ("wob", "wob_n", "WOB (kN)", 1e-3),
    ("surface_torque", "top_torque_nm", "surface torque (kN m)", 1e-3),
    ("stroke", "stroke_m", "compensator stroke (m, z down)", 1.0),
)
MAX_PLOTTED_RUNS = 6


def _fmt(x: Any) -> str:
    if isinstance(x, bool) or x is None:
        return str(x)
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return "nan" if not math.isfinite(x) else f"{x:.4g}"
    return str(x)


def _pct(x: Any) -> str:
    return "" if not (isinstance(x, float) and math.isfinite(x)) else f"{100.0 * x:+.1f} %"


def _change(b: Any, c: Any) -> str:
    numbers = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (b, c))
    if not numbers or b == 0:
        return ""
    if not (math.isfinite(b) and math.isfinite(c)):
        return ""
    return f"{100.0 * (c - b) / abs(b):+.1f} %"


def _runs(result: Mapping[str, Any]) -> dict[str, Mapping[str, Any]]:
    if "variants" in result:
        return dict(result["variants"])
    return {"controlled": result["controlled"]}


def speed_statement(result: Mapping[str, Any], name: str) -> str:
    """Whether the controlled run ``name`` turned at the baseline's mean speed, and what the
    runner did when it did not."""
    b = result["baseline"]
    c = _runs(result)[name]
    mismatch = c["comparison"]["baseline"]["speed_mismatch"]
    speeds = (
        f"mean top-drive speed {b['top_drive_speed_mean_rad_s']:.3f} rad/s (baseline) and "
        f"{c['top_drive_speed_mean_rad_s']:.3f} rad/s ({name}), set-point "
        f"{result['setpoint_rad_s']:g} rad/s; mean bit speed {b['bit_speed_mean_rad_s']:.3f} and "
        f"{c['bit_speed_mean_rad_s']:.3f} rad/s"
    )
    if name not in result.get("matched_baselines", {}):
        return (
            f"{speeds}: the speeds agree within {100 * SPEED_MATCH_TOLERANCE:g} % "
            f"({100 * mismatch:+.2f} %), so the comparison is at the same speed."
        )
    m = result["matched_baselines"][name]
    return (
        f"{speeds}: they differ by {100 * mismatch:+.2f} % (more than "
        f"{100 * SPEED_MATCH_TOLERANCE:g} %), so a baseline at the controlled run's mean speed "
        f"(`{m['label']}`, {m['setpoint_rad_s']:.4g} rad/s, stiff drive) was run as well; the "
        "changes against it are in the last column, and a reduction target must hold against "
        "both baselines."
    )


def _kpi_table(result: Mapping[str, Any], name: str) -> list[str]:
    b = result["baseline"]
    c = _runs(result)[name]
    m = result.get("matched_baselines", {}).get(name)
    head = "| KPI | baseline |" + (f" {m['label']} |" if m else "") + f" {name} | change |"
    head += " change vs matched |" if m else ""
    lines = [head, "|---|---:|" + ("---:|" if m else "") + "---:|---:|" + ("---:|" if m else "")]
    for key in KPI_KEYS:
        row = f"| {key} | {_fmt(b[key])} |"
        if m:
            row += f" {_fmt(m[key])} |"
        row += f" {_fmt(c[key])} | {_change(b[key], c[key])} |"
        if m:
            row += f" {_change(m[key], c[key])} |"
        lines.append(row)
    return lines


def _targets_table(result: Mapping[str, Any]) -> list[str]:
    runs = _runs(result)
    if not result.get("targets"):
        return ["No targets are set for this scenario."]
    lines = ["| run | target | bound | value | met |", "|---|---|---:|---:|---|"]
    for name, entry in runs.items():
        for target, t in entry["targets"].items():
            value = t["value"]
            if isinstance(value, dict):
                value = ", ".join(f"{k} {_pct(v)}" for k, v in value.items())
                bound = _pct(float(t["bound"])).lstrip("+")
            else:
                value, bound = _fmt(value), _fmt(t["bound"])
            lines.append(
                f"| {name} | {target} | {bound} | {value} | {'yes' if t['met'] else '**no**'} |"
            )
    return lines


def _short(key: str) -> str:
    return {
        "compensator.initial_pressure_pa": "P0 (k_T)",
        "compensator.gas_volume_m3": "V0 (1/k_T)",
        "compensator.damping_coefficient": "B",
    }.get(key, key.rsplit(".", 1)[-1])


def _robustness_table(result: Mapping[str, Any]) -> list[str]:
    """One row per controlled run (variants): what the issue's robustness table reports."""
    b = result["baseline"]
    lines = [
        "| variant | nameplate | MRU noise, delay, bias | WOB heave amplitude | WOB heave "
        "reduction | bounce | stroke range (min..max) | active force (min..max) | growth | "
        "stable | targets |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---|---|",
        f"| baseline (passive) | - | - | {b['wob_heave_amplitude_n'] / 1e3:.3g} kN | | "
        f"{b['bounce_events']} | {b['stroke_range_m']:.3f} m ({b['stroke_min_m']:.2f}.."
        f"{b['stroke_max_m']:.2f}) | 0 | {_fmt(b['oscillation_growth'])} | {b['stable']} | |",
    ]
    for name, e in _runs(result).items():
        plate = ", ".join(f"{_short(k)} x{v:g}" for k, v in e.get("nameplate", {}).items())
        s = e.get("sensors") or {}
        mru = (
            f"{100 * s.get('mru_noise_m', 0.0):g} cm, {1e3 * s.get('mru_delay_s', 0.0):g} ms, "
            f"{s.get('mru_bias_m_per_h', 0.0):g} m/h"
        )
        lo, hi = e["compensator_force_cmd_range_n"]
        red = e["comparison"]["baseline"]["wob_heave_reduction"]
        lines.append(
            f"| {name} | {plate or 'as the plant'} | {mru} | "
            f"{e['wob_heave_amplitude_n'] / 1e3:.3g} kN | {_fmt(100.0 * red)} % | "
            f"{e['bounce_events']} | {e['stroke_range_m']:.3f} m ({e['stroke_min_m']:.2f}.."
            f"{e['stroke_max_m']:.2f}) | {e['active_force_range_n'] / 1e3:.1f} kN "
            f"({lo / 1e3:.1f}..{hi / 1e3:.1f}) | {_fmt(e['oscillation_growth'])} | "
            f"{e['stable']} | {'met' if e['targets_met'] else '**not met**'} |"
        )
    return lines


def _run_line(result: Mapping[str, Any]) -> str:
    runs = _runs(result)
    first = next(iter(runs.values()))
    ctl = ", ".join(c["node"] for c in first["controllers"])
    if first["clock_mode"] == "in_process":  # hil --in-process: no DDS, no lockstep
        refused = sum(int(r.get("command_rejections", 0)) for r in runs.values())
        loop = f", in this process (closedloop), {refused} commands refused"
    else:
        timeouts = sum(int(r["lockstep_timeouts"]) for r in runs.values())
        loop = (
            f" on {', '.join(first['lockstep_wait_for'])}" if first["lockstep_wait_for"] else ""
        ) + f", {timeouts} lockstep timeouts"
    return (
        f"{ctl}; controlled run(s) `{first['clock_mode']}`"
        + loop
        + f"; baseline `{result['baseline']['clock_mode']}`; KPIs "
        f"over t = {result['analysis_window_s'][0]:g}..{result['analysis_window_s'][1]:g} s"
        f"; commands past the plant's limits: "
        + ", ".join(f"{r['commands_past_limits']}" for r in runs.values())
    )


def scenario_markdown(result: Mapping[str, Any], level: int = 3) -> list[str]:
    """The tables of one scenario's result (for report.md and the docs)."""
    h = "#" * level
    runs = _runs(result)
    lines = [f"{h} `{result['scenario']}`", "", _run_line(result) + ".", ""]
    overrides = ", ".join(f"`{o}`" for o in result["overrides"]) or "none"
    lines += [f"Case `{Path(result['case']).name if result['case'] else 'default'}`, overrides "
              f"{overrides}; gains: {result['gains']}", ""]  # fmt: skip
    if "variants" in result:
        lines += [
            f"Robustness: {len(runs)} controlled runs against one baseline (WOB heave reduction "
            "against the passive baseline; growth: RMS of the last third of the window over "
            "the first, WOB and bit speed, the larger).",
            "",
            *_robustness_table(result),
            "",
        ]
        for name in runs:
            if name in result.get("matched_baselines", {}):
                lines += [f"- {name}: " + speed_statement(result, name)]
        lines += ["", *_targets_table(result), ""]
        return lines
    lines += [speed_statement(result, "controlled"), "", *_kpi_table(result, "controlled"), ""]
    lines += [*_targets_table(result), ""]
    return lines


def kpi_definitions() -> list[str]:
    """The KPI keys and what each means (the set-point normalisation named)."""
    lines = ["| key | meaning |", "|---|---|"]
    for key, text in KPI_DOCS.items():
        lines.append(f"| `{key}` | {text} |")
    lines += ["", "| target | what it bounds |", "|---|---|"]
    for key, (kpi, kind, text) in TARGETS.items():
        lines.append(f"| `{key}` | {text} (`{kpi}`, {kind}) |")
    return lines


def docs_block(result: Mapping[str, Any]) -> str:
    """The generated block of one scenario in docs/controllers.md."""
    where = result["measured"]
    runs = _runs(result)
    walls = ", ".join(
        f"{n} {r['wall_s']:.0f} s" for n, r in (("baseline", result["baseline"]), *runs.items())
    )
    head = (
        f"Generated by `{result['command'] or 'drillstring-sim hil ' + result['scenario_file']}` "
        f"at commit {where['commit']} on {where['date_utc']} (load average "
        f"{', '.join(str(x) for x in where['load_average'])} on {where['host_cpus']} CPUs; wall "
        f"times {walls})."
    )
    return "\n".join([head, "", *scenario_markdown(result, level=4)])


def default_docs_path() -> Path:
    """docs/controllers.md of the source tree."""
    return Path(__file__).resolve().parents[2] / "docs" / "controllers.md"


def write_docs(path: Path, results: Sequence[Mapping[str, Any]]) -> None:
    """Replace each result's ``hil:NAME`` block of ``path`` and the KPI definitions
    (``hil:kpi-definitions``; ValueError when a block is missing)."""
    from drillstring_sim.provenance import write_block

    for result in results:
        write_block(path, f"hil:{result['scenario']}", docs_block(result))
    write_block(path, "hil:kpi-definitions", "\n".join(kpi_definitions()))


def _figures(
    result: Mapping[str, Any],
    scn: Any,
    out_dir: Path,
    given: Mapping[str, Any] | None = None,
) -> list[tuple[str, Path]]:
    from drillstring_sim.analysis.figures import plot_spectra, plot_time_histories
    from drillstring_sim.analysis.loader import load_record

    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    entries = {"baseline": result["baseline"]}
    for name, entry in list(_runs(result).items())[: MAX_PLOTTED_RUNS - 1]:
        entries[name] = entry
        if name in result.get("matched_baselines", {}):
            m = result["matched_baselines"][name]
            entries[m["label"]] = m
    records = {
        run: given[run] if given is not None else load_record(out_dir / entry["bag"])
        for run, entry in entries.items()
    }
    figs: list[tuple[str, Path]] = []
    for name, attr, label, scale in _SERIES:
        curves = {run: (rec.t_s, getattr(rec, attr)) for run, rec in records.items()}
        path = plot_time_histories(
            curves, label, f"{scn.name}: {name.replace('_', ' ')}", fig_dir / f"{name}.png", scale
        )
        figs.append((f"{name.replace('_', ' ')} against time", path))
    t0 = scn.analysis_start_s
    for name, attr, label, scale in _SERIES[:2]:
        windows = {run: rec.window(t0, None) for run, rec in records.items()}
        curves = {run: (w.t_s, getattr(w, attr)) for run, w in windows.items()}
        path = plot_spectra(
            curves,
            None,
            label,
            f"{scn.name}: {name.replace('_', ' ')} spectrum (t >= {t0:g} s)",
            fig_dir / f"{name}_spectrum.png",
            scale,
        )
        figs.append((f"{name.replace('_', ' ')} amplitude spectrum", path))
    return figs


def write_report(
    result: dict[str, Any], scn: Any, out_dir: Path, records: Mapping[str, Any] | None = None
) -> Path:
    """Write ``out_dir/report.md`` (and its figures); returns its path. ``records``: the runs'
    Records by run name (``--in-process``: no bags); default: loaded from the runs' bags."""
    figs = _figures(result, scn, out_dir, records)
    runs = _runs(result)
    lines = [
        f"# HIL scenario `{scn.name}`",
        "",
        scn.description,
        "",
        f"- scenario file: `{scn.path}`",
        f"- command: `{result['command']}`; commit {result['measured']['commit']}, "
        f"{result['measured']['date_utc']}",
        f"- set-point {result['setpoint_rad_s']:g} rad/s: every ratio KPI is normalised by the "
        "run's set-point (KPI definitions below)",
        *(
            [
                "- in process (`hil --in-process`): the reference laws on the model through "
                "closedloop, the same runs, commands and KPIs as the ROS bench's lockstep, no "
                "bags; wall times: "
                + ", ".join(
                    f"{n} {e['wall_s']:.2f} s (RTF {e['real_time_factor']:.2f})"
                    for n, e in (("baseline", result["baseline"]), *runs.items())
                )
            ]
            if result.get("in_process")
            else []
        ),
        "",
        *scenario_markdown(result, level=2),
    ]
    if "variants" in result:
        for name in runs:
            lines += [f"## `{name}`", "", speed_statement(result, name), ""]
            lines += [*_kpi_table(result, name), ""]
    lines += ["## KPI definitions", "", *kpi_definitions(), "", "## Figures", ""]
    if len(runs) > MAX_PLOTTED_RUNS - 1:
        lines += [f"(the baseline and the first {MAX_PLOTTED_RUNS - 1} controlled runs)", ""]
    for caption, path in figs:
        lines += [f"![{caption}](figures/{path.name})", ""]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return report
