"""Figures of the paper's kinds (matplotlib, Agg backend): each function works alone on arrays.

- :func:`plot_time_histories`: one quantity against time, several cases overlaid (Figs 9-13,
  16-18, 21-23, 26-28 (a)).
- :func:`plot_spectra`: single-sided amplitude spectra, one panel per case, peaks labelled with
  their bin frequency (the paper's reading) and their true frequency (Figs 13-30 (b)-(f)).
- :func:`plot_phase_portraits`: speed against relative twist with the Poincaré points (Figs 14,
  15, 19, 20, 24, 25, 29, 30 (g)-(i)).
- :func:`plot_lateral_profiles`: lateral displacement along the seawater section at several
  times (Figs 11, 16 (a)-(c)).

:func:`figures_for_record` writes the whole set for one :class:`~.loader.Record` (``analyze``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from drillstring_sim.analysis.loader import Record
from drillstring_sim.analysis.poincare import poincare_section
from drillstring_sim.analysis.spectrum import (
    amplitude_spectrum,
    peak_table,
    refine_peak,
)

DPI = 110

# Record attribute -> (file stem, axis label, scale to the plotted unit, title)
TIME_HISTORY_QUANTITIES: dict[str, tuple[str, str, float, str]] = {
    "wob_n": ("time_wob", "WOB (kN)", 1e-3, "Weight on bit"),
    "bit_speed_rad_s": ("time_bit_speed", "bit speed (rad/s)", 1.0, "Bit speed"),
    "bit_torque_nm": ("time_bit_torque", "torque on bit (kN m)", 1e-3, "Torque on bit"),
    "bit_twist_rad": (
        "time_bit_twist",
        "relative bit twist (rad)",
        1.0,
        "Relative twist of the bit (bit angle - top angle)",
    ),
    "top_displacement_m": (
        "time_top_displacement",
        "top axial displacement (m, down)",
        1.0,
        "Axial displacement of the string top",
    ),
    "stroke_m": (
        "time_stroke",
        "compensator stroke (m)",
        1.0,
        "Compensator stroke (string top - platform)",
    ),
    "mid_seawater_u_m": (
        "time_mid_seawater_u",
        "lateral displacement u (m)",
        1.0,
        "Lateral displacement at the seawater midpoint",
    ),
    "mid_seawater_u_speed_m_s": (
        "time_mid_seawater_u_speed",
        "lateral velocity du/dt (m/s)",
        1.0,
        "Lateral velocity at the seawater midpoint",
    ),
    "monitor_speed_rad_s": (
        "time_monitor_speed",
        "speed at monitor depth (rad/s)",
        1.0,
        "Rotational speed at the monitor depth",
    ),
}

# spectrum name -> (Record attribute, axis label, scale, title)
SPECTRUM_QUANTITIES: dict[str, tuple[str, str, float, str]] = {
    "wob": ("wob_n", "WOB amplitude (kN)", 1e-3, "WOB amplitude spectrum"),
    "bit_speed": (
        "bit_speed_rad_s",
        "bit speed amplitude (rad/s)",
        1.0,
        "Bit speed amplitude spectrum",
    ),
    "monitor_speed": (
        "monitor_speed_rad_s",
        "speed amplitude (rad/s)",
        1.0,
        "Monitor-depth speed amplitude spectrum",
    ),
}

Curve = tuple[np.ndarray, np.ndarray]
START_XLABEL = "time from the record's start (s)"


def _finish(fig: plt.Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_hole_contact(record: Record, path: str | Path) -> Path:
    """Four panels over time: contact nodes, largest contact force, wall friction torque and the
    largest radial displacement below the mudline (issue 9: the BHA in the hole)."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    t = record.since_start(record.t_s)
    panels = (
        (record.contact_nodes, 1.0, "contact nodes"),
        (record.contact_force_max_n, 1e-3, "max contact force (kN)"),
        (record.wall_torque_nm, 1e-3, "wall torque (kN m)"),
        (record.hole_lateral_max_m, 1e3, "max radial displacement (mm)"),
    )
    for ax, (y, scale, label) in zip(axes, panels, strict=True):
        ax.plot(t, scale * np.asarray(y), lw=0.6)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel(START_XLABEL)
    axes[0].set_title("Hole section: wall contact and BHA lateral motion")
    return _finish(fig, path)


def plot_time_histories(
    curves: Mapping[str, Curve],
    ylabel: str,
    title: str,
    path: str | Path,
    scale: float = 1.0,
    xlabel: str = "time (s)",
    window_s: tuple[float, float | None] | None = None,
    window_label: str = "analysis window",
    references: Mapping[str, float] | None = None,
) -> Path:
    """One quantity against time; ``curves`` maps a case label to ``(t_s, y)``.

    ``window_s`` ``(start, end)`` (end None: to the end of the curves) is shaded and named
    ``window_label`` (e.g. the window the KPIs are computed over); ``references`` maps a label
    to a level in the curves' SI unit (scaled like them), drawn as a dashed line (a set-point).
    """
    fig, ax = plt.subplots(figsize=(8.0, 3.6), layout="constrained")
    for label, (t, y) in curves.items():
        ax.plot(np.asarray(t), np.asarray(y) * scale, lw=0.9, label=label)
    if window_s is not None:
        ends = [float(np.max(t)) for t, _ in curves.values() if np.size(t)]
        end = window_s[1] if window_s[1] is not None else (max(ends) if ends else window_s[0])
        ax.axvspan(window_s[0], end, color="0.85", alpha=0.5, lw=0, zorder=0, label=window_label)
    for i, (label, level) in enumerate((references or {}).items()):
        if np.isfinite(level):
            ax.axhline(level * scale, ls="--", lw=1.0, color=f"C{len(curves) + i}", label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    return _finish(fig, path)


PEAK_LABEL_WIDTH = 0.3  # a two-line peak label at 7 pt, as a fraction of an 8-inch panel


def _axes_x(ax: plt.Axes, x: float) -> float:
    lo, hi = ax.get_xlim()
    return (x - lo) / (hi - lo) if hi > lo else 0.5


def label_slots(wanted: Sequence[float], width: float) -> list[float]:
    """Centres in [width/2, 1 - width/2] (axes fraction) for labels of ``width`` wanted at
    the increasing positions ``wanted``: each as near its own as keeps every two centres at
    least ``width`` apart (forward, then backward from the right edge)."""
    half = 0.5 * width
    xs = [min(max(x, half), 1.0 - half) for x in wanted]
    for i in range(1, len(xs)):
        xs[i] = max(xs[i], xs[i - 1] + width)
    if xs:
        xs[-1] = min(xs[-1], 1.0 - half)
    for i in range(len(xs) - 2, -1, -1):
        xs[i] = min(xs[i], xs[i + 1] - width)
    return xs


def place_peak_labels(
    ax: plt.Axes, peaks: Sequence[Mapping[str, float]], scale: float = 1.0
) -> list[plt.Annotation]:
    """Mark and label spectral peaks (``peak_table`` rows) so that no two labels overlap.

    Peaks of a spectrum often sit a bin or two apart (0.10, 0.15 and 0.25 Hz in a 20 s
    record), so a label beside each peak covers its neighbour's. The labels go instead into
    one row along the top of the panel, in the order of their frequencies, each as near
    above its peak as the others leave room for (at least a slot of ``1 / len(peaks)`` of the
    panel's width, at most :data:`PEAK_LABEL_WIDTH`, between two label centres), with a line
    to its peak.
    """
    rows = sorted(peaks, key=lambda p: p["bin_freq_hz"])
    xs = label_slots(
        [_axes_x(ax, p["bin_freq_hz"]) for p in rows],
        min(PEAK_LABEL_WIDTH, 1.0 / max(1, len(rows))),
    )
    notes = []
    for p, x_text in zip(rows, xs, strict=True):
        x, y = p["bin_freq_hz"], p["bin_amp"] * scale
        ax.plot(x, y, "v", color="C3", ms=5)
        notes.append(
            ax.annotate(
                f"{p['bin_freq_hz']:.4f} Hz: {p['bin_amp'] * scale:.3g}\n"
                f"(true {p['true_freq_hz']:.4f} Hz: {p['true_amp'] * scale:.3g})",
                (x, y),
                xycoords="data",
                xytext=(x_text, 0.97),
                textcoords="axes fraction",
                ha="center",
                va="top",
                fontsize=7,
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.7", "alpha": 0.9},
                arrowprops={"arrowstyle": "-", "color": "C3", "lw": 0.6, "alpha": 0.7},
            )
        )
    return notes


def plot_spectra(
    records: Mapping[str, Curve],
    dt_s: float | None,
    ylabel: str,
    title: str,
    path: str | Path,
    scale: float = 1.0,
    fmax_hz: float = 1.0,
    n_labels: int = 3,
) -> Path:
    """Amplitude spectra, one panel per case; ``records`` maps a label to ``(t_s, x)``.

    The spectrum is :func:`~.spectrum.amplitude_spectrum` of the whole record (rectangular
    window); the ``n_labels`` largest peaks below ``fmax_hz`` carry ``bin / true`` frequency
    labels. ``dt_s`` None: taken from each record's time base.
    """
    n = max(1, len(records))
    fig, axes = plt.subplots(
        n, 1, figsize=(8.0, 2.6 * n + 0.4), layout="constrained", squeeze=False
    )
    for ax, (label, (t, x)) in zip(axes[:, 0], records.items(), strict=False):
        t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float)
        dt = float(np.median(np.diff(t))) if dt_s is None else dt_s
        freq, amp = amplitude_spectrum(x, dt)
        keep = (freq <= fmax_hz) & (freq > 0.0)
        ax.plot(freq[keep], amp[keep] * scale, lw=0.9, color="C0")
        ax.set_xlim(0.0, fmax_hz)  # before the labels: they are placed in axes fractions
        place_peak_labels(ax, peak_table(x, dt, n=n_labels, fmax_hz=fmax_hz), scale)
        ax.set_ylabel(ylabel)
        ax.set_title(
            f"{label}  (record {x.size * dt:.0f} s, "
            f"bin {1.0 / (x.size * dt):.5f} Hz, DC bin excluded from view)",
            fontsize=9,
        )
        positive = amp[keep] * scale
        if positive.size:  # room above the highest peak for the row of labels
            ax.set_ylim(0.0, 1.6 * float(positive.max()) or 1.0)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("frequency (Hz)")
    fig.suptitle(title)
    return _finish(fig, path)


def plot_phase_portraits(
    cases: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
    title: str,
    path: str | Path,
    xlabel: str = "relative twist (rad)",
    ylabel: str = "speed (rad/s)",
) -> Path:
    """Phase portraits with Poincaré points, one panel per case.

    ``cases`` maps a label to ``(twist, speed, poincare_points)`` with ``poincare_points`` of
    shape ``(K, 2)`` (twist, speed) as :func:`~.poincare.poincare_section` returns.
    """
    n = max(1, len(cases))
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.8), layout="constrained", squeeze=False)
    for ax, (label, (x, y, pts)) in zip(axes[0], cases.items(), strict=False):
        ax.plot(x, y, lw=0.5, color="0.45", label="trajectory")
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        ax.plot(pts[:, 0], pts[:, 1], "o", color="C3", ms=3.5, label=f"Poincaré ({len(pts)})")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(label, fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    fig.suptitle(title)
    return _finish(fig, path)


def plot_lateral_profiles(
    z_m: np.ndarray,
    times_s: Sequence[float],
    profiles_m: np.ndarray,
    title: str,
    path: str | Path,
    xlabel: str = "lateral displacement u (m)",
) -> Path:
    """Lateral displacement along the seawater section (depth down) at several times.

    ``profiles_m`` has one row per entry of ``times_s`` and one column per depth in ``z_m``.
    """
    fig, ax = plt.subplots(figsize=(5.2, 5.6), layout="constrained")
    prof = np.asarray(profiles_m, dtype=float).reshape(len(times_s), -1)
    colors = plt.cm.viridis(np.linspace(0.0, 0.9, max(1, len(times_s))))
    for t, row, c in zip(times_s, prof, colors, strict=True):
        ax.plot(row, z_m, color=c, lw=1.2, label=f"t = {t:.0f} s")
    ax.invert_yaxis()
    ax.set_xlabel(xlabel)
    ax.set_ylabel("depth below sea level (m)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    return _finish(fig, path)


def profile_snapshots(record: Record, count: int = 6) -> tuple[list[float], np.ndarray]:
    """``count`` profiles evenly spread over the record: ``(times, profiles)``."""
    if record.profile_t_s.size == 0:
        return [], np.zeros((0, 0))
    idx = np.unique(np.linspace(0, record.profile_t_s.size - 1, count).round().astype(int))
    return [float(record.profile_t_s[i]) for i in idx], record.profile_u_m[idx]


def poincare_points(
    t_s: np.ndarray, twist: np.ndarray, speed: np.ndarray, period_s: float | None
) -> np.ndarray:
    """Poincaré points (twist, speed) at the given period; none without a period."""
    if period_s is None or not np.isfinite(period_s) or period_s <= 0:
        return np.zeros((0, 2))
    return poincare_section(t_s, [twist, speed], period_s)[1]


def figures_for_record(
    record: Record,
    out_dir: str | Path,
    heave_period_s: float | None = None,
    label: str = "",
    fmax_hz: float = 1.0,
) -> dict[str, Path]:
    """Write every figure of one record into ``out_dir``; returns ``{name: path}``.

    ``label`` names the run in the legends (``analyze``: the run's folder). Time axes count
    from the record's start (:attr:`~.loader.Record.start_s`): a live node's stamps are a UNIX
    epoch in real time, and seconds of 1.8e9 would leave matplotlib an offset of +1.798e9."""
    out = Path(out_dir)
    label = label or "record"
    paths: dict[str, Path] = {}
    t = record.t_s
    t_axis = record.since_start(t)
    for attr, (stem, ylabel, scale, title) in TIME_HISTORY_QUANTITIES.items():
        y = getattr(record, attr)
        if not np.any(np.isfinite(y)):
            continue
        paths[stem] = plot_time_histories(
            {label: (t_axis, y)},
            ylabel,
            title,
            out / f"{stem}.png",
            scale=scale,
            xlabel=START_XLABEL,
        )
    for name, (attr, ylabel, scale, title) in SPECTRUM_QUANTITIES.items():
        x = getattr(record, attr)
        if not np.all(np.isfinite(x)):
            continue
        paths[f"spectrum_{name}"] = plot_spectra(
            {label: (t, x)},
            record.dt_s,
            ylabel,
            title,
            out / f"spectrum_{name}.png",
            scale=scale,
            fmax_hz=fmax_hz,
        )
    period_note = (
        f"Poincaré period {heave_period_s:.3g} s" if heave_period_s else "no Poincaré period"
    )
    for name, twist, speed, where in (
        ("bit", record.bit_twist_rad, record.bit_speed_rad_s, "bit"),
        ("monitor", record.monitor_twist_rad, record.monitor_speed_rad_s, "monitor depth"),
    ):
        if not (np.all(np.isfinite(twist)) and np.all(np.isfinite(speed))):
            continue
        pts = poincare_points(t, twist, speed, heave_period_s)
        paths[f"phase_{name}"] = plot_phase_portraits(
            {label: (twist, speed, pts)},
            f"Phase portrait at the {where} ({period_note})",
            out / f"phase_{name}.png",
        )
    times, profiles = profile_snapshots(record)
    if times:
        paths["lateral_profiles"] = plot_lateral_profiles(
            record.profile_z_m,
            [float(x) for x in record.since_start(np.asarray(times))],
            profiles,
            f"Lateral profile of the seawater section ({label})",
            out / "lateral_profiles.png",
        )
    return paths


# ---------------------------------------------------------------------------------------------
# The paper's figures from several cases (``validate``)


@dataclass(frozen=True)
class PaperFigure:
    """A written figure and its caption (naming the paper's figure it reproduces)."""

    path: Path
    caption: str


# case stem -> legend label
CASE_LABELS: dict[str, str] = {
    "s3_1_without_compensator": "without compensator",
    "s3_1_with_compensator": "with compensator",
    "s3_2_case1_drift_only": "case 1 (drift only)",
    "s3_2_case2_heave_only": "case 2 (heave only)",
    "s3_2_case3_heave_and_drift": "case 3 (drift + heave)",
    "s3_3_sl10": "SL = 10 m",
    "s3_3_sl15": "SL = 15 m",
    "s3_3_sl20": "SL = 20 m",
    "s3_4_tl40": "TL = 40 s",
    "s3_4_tl80": "TL = 80 s",
    "s3_4_tl120": "TL = 120 s",
    "s3_5_heave0_5": "heave 0.5 m",
    "s3_5_heave1_0": "heave 1.0 m",
    "s3_5_heave1_5": "heave 1.5 m",
    "s3_6_heave_period5_2": "heave period 5.2 s",
    "s3_6_heave_period8_2": "heave period 8.2 s",
    "s3_6_heave_period11_2": "heave period 11.2 s",
    "s2_8_kyllingstad": "Kyllingstad & Nessjoen string",
}

# (section, cases, first figure number) of the parameter sweeps: five figures each, the paper's
# order: lateral, top axial, WOB, bit torsion, monitor-depth torsion.
SWEEPS: tuple[tuple[str, tuple[str, ...], int, float | None], ...] = (
    ("3.3", ("s3_3_sl10", "s3_3_sl15", "s3_3_sl20"), 11, 11.2),
    ("3.4", ("s3_4_tl40", "s3_4_tl80", "s3_4_tl120"), 16, 11.2),
    ("3.5", ("s3_5_heave0_5", "s3_5_heave1_0", "s3_5_heave1_5"), 21, 11.2),
    ("3.6", ("s3_6_heave_period5_2", "s3_6_heave_period8_2", "s3_6_heave_period11_2"), 26, None),
)
FOUR_PANEL: tuple[tuple[str, tuple[str, ...], int], ...] = (
    ("3.1", ("s3_1_without_compensator", "s3_1_with_compensator"), 9),
    ("3.2", ("s3_2_case1_drift_only", "s3_2_case2_heave_only", "s3_2_case3_heave_and_drift"), 10),
)


def _heave_period(record: Record, default: float | None) -> float | None:
    """The Poincaré period: the given one, else the dominant period of the heave input."""
    if default is not None:
        return default
    h = record.heave_m
    if h.size < 4 or not np.all(np.isfinite(h)) or np.ptp(h) < 1e-9:
        return None
    freq, amp = amplitude_spectrum(h, record.dt_s)
    k = int(np.argmax(amp[1:])) + 1
    f = refine_peak(h, record.dt_s, float(freq[k]))["freq_hz"]
    return 1.0 / f if f > 0 else None


def paper_figures(records: Mapping[str, Record], fig_dir: str | Path) -> list[PaperFigure]:
    """Every paper figure of which at least one case is in ``records``, written to ``fig_dir``.

    Cases missing from ``records`` are left out of the overlays and panels.
    """
    out = Path(fig_dir)
    figs: list[PaperFigure] = []

    def present(cases: Sequence[str]) -> tuple[str, ...]:
        return tuple(c for c in cases if c in records)

    def curves(cases: Sequence[str], attr: str) -> dict[str, Curve]:
        return {CASE_LABELS.get(c, c): (records[c].t_s, getattr(records[c], attr)) for c in cases}

    def history(cases: Sequence[str], attr: str, stem: str, caption: str) -> None:
        _, ylabel, scale, title = TIME_HISTORY_QUANTITIES[attr]
        path = plot_time_histories(
            curves(cases, attr), ylabel, title, out / f"{stem}.png", scale=scale
        )
        figs.append(PaperFigure(path, caption))

    def spectra(cases: Sequence[str], name: str, stem: str, caption: str) -> None:
        attr, ylabel, scale, title = SPECTRUM_QUANTITIES[name]
        path = plot_spectra(
            curves(cases, attr), None, ylabel, title, out / f"{stem}.png", scale=scale
        )
        figs.append(PaperFigure(path, caption))

    def phases(
        cases: Sequence[str], where: str, stem: str, caption: str, period: float | None
    ) -> None:
        panels = {}
        for c in cases:
            r = records[c]
            twist, speed = (
                (r.bit_twist_rad, r.bit_speed_rad_s)
                if where == "bit"
                else (r.monitor_twist_rad, r.monitor_speed_rad_s)
            )
            pts = poincare_points(r.t_s, twist, speed, _heave_period(r, period))
            panels[CASE_LABELS.get(c, c)] = (twist, speed, pts)
        path = plot_phase_portraits(
            panels, f"Phase portrait and Poincaré map ({where})", out / f"{stem}.png"
        )
        figs.append(PaperFigure(path, caption))

    for section, all_cases, n in FOUR_PANEL:
        cases = present(all_cases)
        if not cases:
            continue
        for letter, attr, what in (
            ("a", "top_displacement_m", "top axial displacement"),
            ("b", "wob_n", "WOB"),
            ("c", "mid_seawater_u_m", "lateral displacement at 600 m"),
            ("d", "bit_speed_rad_s", "bit speed"),
        ):
            history(cases, attr, f"fig{n:02d}{letter}", f"Fig. {n}({letter}) (§{section}): {what}")

    for section, all_cases, n, period in SWEEPS:
        cases = present(all_cases)
        if not cases:
            continue
        for c in cases:
            i = all_cases.index(c)
            times, profiles = profile_snapshots(records[c])
            if times:
                letter = "abc"[i] if i < 3 else str(i)
                path = plot_lateral_profiles(
                    records[c].profile_z_m,
                    times,
                    profiles,
                    f"Seawater section, {CASE_LABELS.get(c, c)}",
                    out / f"fig{n:02d}{letter}.png",
                )
                figs.append(
                    PaperFigure(
                        path,
                        f"Fig. {n}({letter}) (§{section}): lateral "
                        f"profiles, {CASE_LABELS.get(c, c)}",
                    )
                )
        history(
            cases,
            "mid_seawater_u_m",
            f"fig{n:02d}d",
            f"Fig. {n}(d) (§{section}): lateral displacement at the seawater midpoint",
        )
        history(
            cases,
            "mid_seawater_u_speed_m_s",
            f"fig{n:02d}e",
            f"Fig. {n}(e) (§{section}): lateral velocity at the seawater midpoint",
        )
        history(
            cases,
            "top_displacement_m",
            f"fig{n + 1:02d}a",
            f"Fig. {n + 1}(a) (§{section}): top axial displacement",
        )
        history(
            cases,
            "stroke_m",
            f"fig{n + 1:02d}b",
            f"Fig. {n + 1}(b) (§{section}): compensator stroke (top - platform)",
        )
        history(cases, "wob_n", f"fig{n + 2:02d}a", f"Fig. {n + 2}(a) (§{section}): WOB")
        spectra(
            cases,
            "wob",
            f"fig{n + 2:02d}b-d",
            f"Fig. {n + 2}(b)-(d) (§{section}): WOB amplitude spectra",
        )
        history(
            cases,
            "bit_torque_nm",
            f"fig{n + 3:02d}a",
            f"Fig. {n + 3}(a) (§{section}): torque on bit",
        )
        history(
            cases,
            "bit_twist_rad",
            f"fig{n + 3:02d}b",
            f"Fig. {n + 3}(b) (§{section}): relative bit twist",
        )
        history(
            cases, "bit_speed_rad_s", f"fig{n + 3:02d}c", f"Fig. {n + 3}(c) (§{section}): bit speed"
        )
        spectra(
            cases,
            "bit_speed",
            f"fig{n + 3:02d}d-f",
            f"Fig. {n + 3}(d)-(f) (§{section}): bit speed amplitude spectra",
        )
        phases(
            cases,
            "bit",
            f"fig{n + 3:02d}g-i",
            f"Fig. {n + 3}(g)-(i) (§{section}): bit phase portraits, Poincaré points at "
            "the heave period",
            period,
        )
        history(
            cases,
            "monitor_speed_rad_s",
            f"fig{n + 4:02d}a",
            f"Fig. {n + 4}(a) (§{section}): speed at 1250 m",
        )
        spectra(
            cases,
            "monitor_speed",
            f"fig{n + 4:02d}b-d",
            f"Fig. {n + 4}(b)-(d) (§{section}): speed spectra at 1250 m",
        )
        phases(
            cases,
            "monitor",
            f"fig{n + 4:02d}e-g",
            f"Fig. {n + 4}(e)-(g) (§{section}): phase portraits at 1250 m, Poincaré points "
            "at the heave period",
            period,
        )

    if present(("s3_3_sl15",)) and records["s3_3_sl15"].contact_nodes is not None:
        path = plot_hole_contact(records["s3_3_sl15"], out / "hole_contact_s3_3.png")
        figs.append(
            PaperFigure(
                path,
                "Hole section (§3.3, SL = 15 m; not in the paper): wall-contact nodes, largest "
                "contact force, wall friction torque and largest BHA radial displacement",
            )
        )
    if present(("s2_8_kyllingstad",)):
        history(
            ("s2_8_kyllingstad",),
            "bit_speed_rad_s",
            "fig07a",
            "Fig. 7(a) (§2.8): bit speed, Kyllingstad & Nessjoen (2009) string",
        )
    return figs
