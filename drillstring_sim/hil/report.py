"""``report.md`` of a HIL scenario and the generated blocks of docs/controllers.md.

Both are written from a run's result (``kpis.json``): the KPI table of every run side by side
(baseline, matched-speed baseline where one ran, controlled), the speed statement that says
whether the comparison is at the same mean speed, the targets and what each run met, and for a
scenario with variants the robustness table (one row per variant). ``report.md`` adds figures
(``figures/``, through :mod:`drillstring_sim.analysis.figures`): bit speed, WOB, surface torque
and compensator stroke against time, and the amplitude spectra of the WOB and the bit speed
over the analysis window. A run that drills adds the WOB against its set-point, the block and
the ROP, the auto-driller's procedure and a table per WOB step; a drill-off test its fit; every
run its pacing. ``write_docs`` replaces the ``<!-- hil:NAME:begin -->`` block of a scenario in
docs/controllers.md (the command, the commit and the date first). A result of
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
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return "nan" if not math.isfinite(x) else f"{x:.4g}"
    return str(x)


def _drilling_tables(result: Mapping[str, Any], level: int = 2) -> list[str]:
    """The drilling tables of a result (the controlled run's WOB steps, the auto-driller's
    procedure, the drill-off fit): for report.md and the docs' block; empty without them."""
    h = "#" * level
    c = next(iter(_runs(result).values()))  # the (first) controlled run
    lines: list[str] = []
    steps = c.get("wob_steps") or []
    if steps:
        lines += [
            "",
            f"{h} WOB set-point steps (controlled run)",
            "",
            f"WOB at the bit, averaged over the auto-driller's window "
            f"({_fmt(c.get('averaging_window_s'))} s) for the overshoot and the settling (band "
            "+/-5 %); the mean and RMS over each step's second half are of the raw WOB.",
            "",
            "| step | t (s) | from (kN) | to (kN) | overshoot (kN) | overshoot | settling (s) "
            "| mean, last half (kN) | error | RMS, last half (kN) |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for i, st in enumerate(steps, 1):
            settle = "not settled" if st["settling_s"] is None else f"{st['settling_s']:.1f}"
            lines.append(
                f"| {i} | {st['t_start_s']:.1f} | {st['from_n'] / 1e3:.1f} | "
                f"{st['setpoint_n'] / 1e3:.1f} | {st['overshoot_n'] / 1e3:.2f} | "
                f"{st['overshoot_pct']:.1f} % | "
                f"{settle} | "
                f"{st['mean_last_half_n'] / 1e3:.2f} | {st['mean_error_last_half_pct']:+.2f} % | "
                f"{st['rms_last_half_n'] / 1e3:.2f} |"
            )
    ad = c.get("autodriller")
    if ad:
        lines += [
            "",
            f"{h} The auto-driller's procedure (replayed on the controlled run's samples)",
            "",
            f"- tare hook load: {_fmt(ad['tare_hook_load_n'])} N; modes that were in charge: "
            f"{', '.join(ad['modes_in_charge']) or 'none'}; final phase: {ad['final_phase']}",
            f"- replay equals the recorded commands: {ad['replay_commands_match']} (largest "
            f"difference {_fmt(ad['replay_command_max_difference_m_s'])} m/s)",
            "",
            *[f"    {e}" for e in ad["events"]],
        ]
    fit = result.get("drilloff")
    if fit:
        conf = fit["configured"]
        lines += [
            "",
            f"{h} Drill-off test",
            "",
            f"Block locked from t = {fit['t_lock_s']:.1f} s to {fit['t_end_s']:.1f} s; ROP = "
            f"dW / (k dt) with k = {fit['stiffness_n_m']:.6g} N/m (the hoisting stiffness from "
            f"the configuration), the time the surface WOB takes to fall through equal "
            f"decrements; omega = {fit['rotary_speed_rad_s']:.4g} rad/s (mean top-drive speed), "
            f"a = {fit['bit_radius_m']:g} m. Line: ROP = omega (W - W_f) / (2 pi a S).",
            "",
            "| | S (MPa) | error | W_f (kN) | error (kN) | R^2 |",
            "|---|---:|---:|---:|---:|---:|",
            f"| configured | {conf['drilling_strength_pa'] / 1e6:.4g} | | "
            f"{conf['contact_wob_n'] / 1e3:.4g} | | |",
        ]
        for key, text in (("surface", "recovered (surface: hook load, block)"),
                          ("downhole", "the bit's own WOB and ROP, same fit")):  # fmt: skip
            f = fit.get(key)
            if f:
                lines.append(
                    f"| {text} | {f['drilling_strength_pa'] / 1e6:.4g} | "
                    f"{f['strength_error_pct']:+.1f} % | {f['contact_wob_n'] / 1e3:.4g} | "
                    f"{f['contact_error_n'] / 1e3:+.2f} | {f['r2']:.4f} |"
                )
    return lines


def _drilling_lines(result: dict[str, Any], records: dict[str, Any], scn: Any, fig_dir: Path):
    """The drilling sections of the report and their figures (empty without drilling)."""
    from drillstring_sim.analysis.figures import plot_time_histories

    c = next(iter(_runs(result).values()))  # the (first) controlled run
    figs: list[tuple[str, Path]] = []
    if all(rec.rop_m_s is None for rec in records.values()):
        return [], figs
    for name, attr, label, scale in (
        ("block", "block_position_m", "block height (m, 0 = lowest)", 1.0),
        ("rop", "rop_m_s", "ROP (m/h)", 3600.0),
        ("hole_depth", "hole_depth_m", "hole depth (m)", 1.0),
    ):
        curves = {
            run: (rec.t_s, getattr(rec, attr))
            for run, rec in records.items()
            if getattr(rec, attr) is not None
        }
        if curves:
            path = plot_time_histories(
                curves, label, f"{scn.name}: {name.replace('_', ' ')}", fig_dir / f"{name}.png",
                scale,
            )  # fmt: skip
            figs.append((f"{name.replace('_', ' ')} against time", path))
    steps = c.get("wob_steps") or []
    if steps:
        path = _plot_wob_setpoint(records, steps, scn, fig_dir / "wob_setpoint.png")
        figs.insert(0, ("WOB and its set-point (controlled)", path))
    fit = result.get("drilloff")
    if fit:
        figs.append(("drill-off: ROP against WOB", _plot_drilloff(fit, fig_dir / "drilloff.png")))
    return _drilling_tables(result), figs


def _plot_wob_setpoint(records: dict[str, Any], steps: list, scn: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(8.0, 3.6), layout="constrained")
    for run, rec in records.items():
        ax.plot(rec.t_s, rec.wob_n / 1e3, lw=0.6, label=f"{run}: WOB at the bit")
    t = [s["t_start_s"] for s in steps] + [steps[-1]["t_end_s"]]
    r = [s["setpoint_n"] / 1e3 for s in steps]
    ax.step(t, [*r, r[-1]], where="post", color="k", lw=1.2, label="set-point")
    for s in steps:
        band = np.array([0.95, 1.05]) * s["setpoint_n"] / 1e3
        ax.fill_between([s["t_start_s"], s["t_end_s"]], *band, color="k", alpha=0.08, lw=0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("WOB (kN)")
    ax.set_title(f"{scn.name}: WOB, set-point and its +/-5 % band")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _plot_drilloff(fit: dict[str, Any], path: Path) -> Path:
    import matplotlib.pyplot as plt
    import numpy as np

    pts = np.array(fit["points"])
    fig, ax = plt.subplots(figsize=(6.0, 4.0), layout="constrained")
    ax.plot(pts[:, 0] / 1e3, pts[:, 1] * 3600.0, "o", label="drill-off (surface)")
    w = np.linspace(0.0, pts[:, 0].max() * 1.05, 50)
    for key, style in (("surface", "-"), ("downhole", "--")):
        f = fit.get(key)
        if f:
            rop = f["slope_m_s_per_n"] * w + f["intercept_m_s"]
            ax.plot(w / 1e3, np.maximum(rop, 0.0) * 3600.0, style, label=f"fit ({key})")
    conf = fit["configured"]
    law = fit["rotary_speed_rad_s"] / (
        2 * np.pi * fit["bit_radius_m"] * conf["drilling_strength_pa"]
    )
    ax.plot(
        w / 1e3, np.maximum(law * (w - conf["contact_wob_n"]), 0.0) * 3600.0, ":k",
        label="the configured law at omega",
    )  # fmt: skip
    ax.set_xlabel("WOB (kN)")
    ax.set_ylabel("ROP (m/h)")
    ax.set_title("drill-off test: ROP against WOB")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _pacing_lines(result: Mapping[str, Any], level: int = 2) -> list[str]:
    keys = ("rtf_min", "rtf_mean", "lag_max_s", "behind_periods_max", "overruns_total",
            "load_mean", "load_max")  # fmt: skip
    runs = {"baseline": result["baseline"], **_runs(result)}
    for m in (result.get("matched_baselines") or {}).values():
        runs[m["label"]] = m
    rows = {run: entry.get("pacing") or {} for run, entry in runs.items()}
    if not any(rows.values()):
        return []
    lines = [
        "",
        f"{'#' * level} Pacing (sim_node's diagnostics)",
        "",
        "Real-time factor per 10 s window (the first, the start-up, left out), how far the "
        "stepping fell behind the wall clock, step overruns and load (step time over period). "
        "In lockstep and fast runs only the real-time factor means anything.",
        "",
        "| | " + " | ".join(keys) + " |",
        "|---|" + "---:|" * len(keys),
    ]
    for run, row in rows.items():
        lines.append(f"| {run} | " + " | ".join(_fmt(row.get(k)) for k in keys) + " |")
    return lines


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
        values = [b.get(key), c.get(key)] + ([m.get(key)] if m else [])
        if not any(_given(v) for v in values):
            continue  # e.g. the drilling KPIs of a scenario that does not drill
        row = f"| {key} | {_fmt(b.get(key))} |"
        if m:
            row += f" {_fmt(m.get(key))} |"
        row += f" {_fmt(c.get(key))} | {_change(b.get(key), c.get(key))} |"
        if m:
            row += f" {_change(m.get(key), c.get(key))} |"
        lines.append(row)
    return lines


def _given(x: Any) -> bool:
    """A KPI value that says something (not None, not NaN)."""
    if x is None:
        return False
    return not (isinstance(x, float) and math.isnan(x))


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
    lines = [head, "", *scenario_markdown(result, level=4)]
    lines += _drilling_tables(result, level=5)
    if result.get("real_time"):  # in lockstep the pacing says nothing about real time
        lines += _pacing_lines(result, level=5)
    return "\n".join(lines)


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
) -> tuple[list[tuple[str, Path]], dict[str, Any], Path]:
    """The figures of every plotted run, their records (``given``, or loaded from the runs'
    bags) and the figures' folder."""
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
    return figs, records, fig_dir


def write_report(
    result: dict[str, Any], scn: Any, out_dir: Path, records: Mapping[str, Any] | None = None
) -> Path:
    """Write ``out_dir/report.md`` (and its figures); returns its path. ``records``: the runs'
    Records by run name (``--in-process``: no bags); default: loaded from the runs' bags."""
    figs, records, fig_dir = _figures(result, scn, out_dir, records)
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
    drill_lines, drill_figs = _drilling_lines(result, records, scn, fig_dir)
    lines += drill_lines
    lines += _pacing_lines(result)
    figs = drill_figs + figs
    lines += ["", "## KPI definitions", "", *kpi_definitions(), "", "## Figures", ""]
    if len(runs) > MAX_PLOTTED_RUNS - 1:
        lines += [f"(the baseline and the first {MAX_PLOTTED_RUNS - 1} controlled runs)", ""]
    for caption, path in figs:
        lines += [f"![{caption}](figures/{path.name})", ""]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return report
