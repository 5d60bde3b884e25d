"""``report.md`` of a HIL scenario: the KPI table side by side and the figures.

Figures (``figures/``, through :mod:`drillstring_sim.analysis.figures`): bit speed, WOB,
surface torque and compensator stroke against time (both runs on one plot, the whole record),
and the amplitude spectra of the WOB and the bit speed over the analysis window.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from drillstring_sim.analysis.figures import START_XLABEL, plot_spectra, plot_time_histories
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
        return "nan" if not math.isfinite(x) else f"{x:.4g}"
    return str(x)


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
    t0 = scn.analysis_start_s
    # the driller's set-point: the rotary speed the baseline was commanded
    setpoint = result.get("setpoint_rad_s", records["baseline"].rotary_speed_rad_s)
    for name, attr, label, scale in _SERIES:
        # time from each record's start (a real-time run's stamps are a UNIX epoch)
        curves = {
            run: (rec.since_start(rec.t_s), getattr(rec, attr)) for run, rec in records.items()
        }
        path = plot_time_histories(
            curves,
            label,
            f"{scn.name}: {name.replace('_', ' ')}",
            fig_dir / f"{name}.png",
            scale,
            xlabel=START_XLABEL,
            window_s=(t0, scn.duration_s),
            window_label=f"KPI window (t >= {t0:g} s)",
            references={f"set-point {setpoint:.3g} rad/s": setpoint}
            if name == "bit_speed"
            else None,
        )
        figs.append((f"{name.replace('_', ' ')} against time", path))
    for name, attr, label, scale in _SERIES[:2]:
        windows = {run: rec.window(rec.start_s + t0, None) for run, rec in records.items()}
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
    lines = [
        f"# HIL scenario `{scn.name}`",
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
    lines += ["", "## Figures", ""]
    for caption, path in figs:
        lines += [f"![{caption}](figures/{path.name})", ""]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return report
