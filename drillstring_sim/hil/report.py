"""``report.md`` of a HIL scenario: the KPI table side by side and the figures.

Figures (``figures/``, through :mod:`drillstring_sim.analysis.figures`): bit speed, WOB,
surface torque and compensator stroke against time (both runs on one plot, the whole record),
and the amplitude spectra of the WOB and the bit speed over the analysis window. A run that
drills adds the WOB against its set-point, the block and the ROP, the auto-driller's
procedure and a table per WOB step; a drill-off test its fit; every run its pacing.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from drillstring_sim.analysis.figures import plot_spectra, plot_time_histories
from drillstring_sim.analysis.loader import load_record
from drillstring_sim.hil.kpis import KPI_KEYS

__all__ = ["write_report"]

_SERIES = (
    ("bit_speed", "bit_speed_rad_s", "bit speed (rad/s)", 1.0),
    ("wob", "wob_n", "WOB (kN)", 1e-3),
    ("surface_torque", "top_torque_nm", "surface torque (kN m)", 1e-3),
    ("stroke", "stroke_m", "compensator stroke (m, z down)", 1.0),
)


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


def _drilling_lines(result: dict[str, Any], records: dict[str, Any], scn: Any, fig_dir: Path):
    """The drilling sections of the report and their figures (empty without drilling)."""
    from drillstring_sim.analysis.figures import plot_time_histories

    c = result["controlled"]
    lines: list[str] = []
    figs: list[tuple[str, Path]] = []
    if all(rec.rop_m_s is None for rec in records.values()):
        return lines, figs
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
        lines += [
            "",
            "## WOB set-point steps (controlled run)",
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
            "## The auto-driller's procedure (replayed on the controlled run's samples)",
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
            "## Drill-off test",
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
        figs.append(("drill-off: ROP against WOB", _plot_drilloff(fit, fig_dir / "drilloff.png")))
    return lines, figs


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


def _pacing_lines(result: dict[str, Any]) -> list[str]:
    keys = ("rtf_min", "rtf_mean", "lag_max_s", "behind_periods_max", "overruns_total",
            "load_mean", "load_max")  # fmt: skip
    rows = {run: result[run].get("pacing") or {} for run in ("baseline", "controlled")}
    if not any(rows.values()):
        return []
    lines = [
        "",
        "## Pacing (sim_node's diagnostics)",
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


def _change(b: Any, c: Any) -> str:
    numbers = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (b, c))
    if not numbers or b == 0:
        return ""
    if not (math.isfinite(b) and math.isfinite(c)):
        return ""
    return f"{100.0 * (c - b) / abs(b):+.1f} %"


def write_report(result: dict[str, Any], scn: Any, out_dir: Path) -> Path:
    """Write ``out_dir/report.md`` (and its figures); returns its path."""
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    records = {run: load_record(out_dir / result[run]["bag"]) for run in ("baseline", "controlled")}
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
    b, c = result["baseline"], result["controlled"]
    gen = result.get("generated") or {}
    lines = [
        f"# HIL scenario `{scn.name}`",
        "",
        f"Generated by `{gen.get('command', 'drillstring-sim hil')}` at commit "
        f"{gen.get('commit') or 'unknown'} on {gen.get('date_utc', '?')} (load average "
        f"{gen.get('load', '?')} at the start).",
        "",
        scn.description,
        "",
        f"- scenario file: `{scn.path}`",
        f"- case: `{result['case']}`; overrides: {', '.join(scn.overrides) or 'none'}",
        f"- controllers: {', '.join(s.node for s in scn.controllers)}; gains: {scn.gains}",
        f"- runs: baseline `{b['clock_mode']}`, controlled `{c['clock_mode']}`"
        + (f" waiting for {', '.join(c['lockstep_wait_for'])}" if c["lockstep_wait_for"] else "")
        + f" ({c['lockstep_timeouts']} lockstep timeouts)",
        f"- KPIs over t = {t0:g} .. {scn.duration_s:g} s; bags: `{b['bag']}`, `{c['bag']}`",
        "",
        "| KPI | baseline | controlled | change |",
        "|---|---:|---:|---:|",
    ]
    extra = ("bit_speed_min_rad_s", "bit_speed_max_rad_s", "stroke_min_m", "stroke_max_m")
    for key in (*KPI_KEYS, *extra, "stroke_within_limits"):
        lines.append(f"| {key} | {_fmt(b[key])} | {_fmt(c[key])} | {_change(b[key], c[key])} |")
    drill_lines, drill_figs = _drilling_lines(result, records, scn, fig_dir)
    lines += drill_lines
    lines += _pacing_lines(result)
    figs = drill_figs + figs
    lines += ["", "## Figures", ""]
    for caption, path in figs:
        lines += [f"![{caption}](figures/{path.name})", ""]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return report
