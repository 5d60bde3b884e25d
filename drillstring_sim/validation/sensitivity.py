"""Sensitivity of the validation metrics to the choices the paper leaves open.

Where a claim of the paper cannot be reproduced, the first question is whether a choice the paper
does not fix (time step, element length, the stick band V_d of eq 45, the damping variants, the
Kyllingstad string's WOB and bit radius) could explain it. Each base case is re-run with one
choice moved at a time (:data:`SENSITIVITY_VARIANTS`, config overrides on top of the case file
and of any ``--set`` overrides) through the same worker pool as the claim cases
(:func:`~.cases.run_tasks`), and the metrics of
:func:`~drillstring_sim.analysis.metrics.compute_metrics` are tabulated per variant with their
largest deviation from the baseline. Nothing here is tuned: the values of the case files are
chosen once for all cases, and the table says how much hangs on each.

The results are kept in ``docs/validation/sensitivity.json`` so that the report's
"Sensitivity" section survives a later ``validate`` run of the claim cases alone.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drillstring_sim.analysis.loader import Record
from drillstring_sim.analysis.metrics import metric_value
from drillstring_sim.analysis.spectrum import amplitude_spectrum, refine_peak
from drillstring_sim.validation.cases import CaseTask

Metrics = Mapping[str, Any]

SECTION_BEGIN = "<!-- sensitivity:begin -->"
SECTION_END = "<!-- sensitivity:end -->"
RESULTS_FILE = "sensitivity.json"
MONITOR_BAND_HZ = (0.60, 0.73)  # around the paper's 0.663 Hz component at 1250 m (Fig. 15)
DOMINANT_FMIN_HZ = 0.05  # above the drift (0.0125 Hz) and the DC bin, as the 0.125 Hz claim


@dataclass(frozen=True)
class Variant:
    """One sensitivity run: config overrides applied on top of the base case file."""

    id: str  # run-name suffix: <case>@<id>
    label: str
    overrides: tuple[str, ...] = ()


@dataclass(frozen=True)
class OpenParameter:
    """A choice the paper leaves open (or one we vary to show its weight)."""

    key: str
    what: str
    paper: str


COMMON_VARIANTS: tuple[Variant, ...] = (
    Variant("baseline", "baseline (case file)"),
    Variant(
        "dt0.5ms",
        "dt = 0.5 ms",
        ("numerics.dt_s=0.0005", "numerics.output_period_s=0.01"),
    ),
    Variant("dt2ms", "dt = 2 ms", ("numerics.dt_s=0.002", "numerics.output_period_s=0.01")),
    Variant("vd1e-3", "V_d = 1e-3 rad/s", ("bit_rock.stick_velocity_rad_s=1.0e-3",)),
    Variant("vd1e-2", "V_d = 1e-2 rad/s", ("bit_rock.stick_velocity_rad_s=1.0e-2",)),
    Variant("nocoupling", "no coupling damping", ("damping.coupling_damping=false",)),
    Variant("torsionrel", "torsion damping relative", ("damping.torsion_reference=relative",)),
    Variant("xi0.015", "xi0 = 0.015", ("damping.ratio=0.015",)),
    Variant("xi0.06", "xi0 = 0.06", ("damping.ratio=0.06",)),
    Variant("el5m", "elements 5 m", ("numerics.element_length_m=5",)),
    Variant("el20m", "elements 20 m", ("numerics.element_length_m=20",)),
)

# Table 1 (Kyllingstad & Nessjoen string) gives neither WOB nor bit radius.
KYLLINGSTAD_VARIANTS: tuple[Variant, ...] = (
    Variant("wob40k", "WOB 40 kN", ("bit_rock.wob_static_n=40000",)),
    Variant("wob160k", "WOB 160 kN", ("bit_rock.wob_static_n=160000",)),
    Variant("rb0.108", "bit radius 0.108 m (8.5 in)", ("bit_rock.bit_radius_m=0.108",)),
)

SENSITIVITY_VARIANTS: dict[str, tuple[Variant, ...]] = {
    "s3_3_sl15": COMMON_VARIANTS,
    "s2_8_kyllingstad": COMMON_VARIANTS + KYLLINGSTAD_VARIANTS,
}
DEFAULT_BASES: tuple[str, ...] = tuple(SENSITIVITY_VARIANTS)

OPEN_PARAMETERS: tuple[OpenParameter, ...] = (
    OpenParameter("numerics.dt_s", "time step", "not given (Newmark, §2.5)"),
    OpenParameter("numerics.element_length_m", "target element length", "not given"),
    OpenParameter(
        "bit_rock.stick_velocity_rad_s",
        "stick band V_d (eq 45)",
        "Table 6: 1e-6, printed in m/s; with the stick constraint (docs/model.md item 7) it "
        "only decides when the bit speed has reached zero",
    ),
    OpenParameter(
        "damping.ratio", "Rayleigh target ratio xi0 (eq 35)", "given: 0.03 (varied only)"
    ),
    OpenParameter(
        "damping.coupling_damping",
        "damping on the coupling tangent (eq 36b)",
        "printed inconsistently (MODEL_NOTES 4)",
    ),
    OpenParameter(
        "damping.torsion_reference",
        "torsional damping on the absolute spin or relative to the rotary",
        "not stated (docs/model.md item 13)",
    ),
    OpenParameter(
        "bit_rock.wob_static_n",
        "static WOB of the Kyllingstad string",
        "Table 1 omits it (Table 6's value used)",
    ),
    OpenParameter(
        "bit_rock.bit_radius_m",
        "bit radius of the Kyllingstad string",
        "Table 1 omits it (Table 4's value used; the field well drilled 8.5 in)",
    ),
)


def variant_name(base: str, variant: Variant) -> str:
    """The run name of a variant: ``<case>@<variant id>``."""
    return f"{base}@{variant.id}"


def variant_overrides(global_overrides: Sequence[str], variant: Variant) -> list[str]:
    """The ``--set`` overrides first, then the variant's (so the variant wins)."""
    return list(global_overrides) + list(variant.overrides)


def varied_keys(variants: Sequence[Variant]) -> list[str]:
    """The config keys the variants move (first appearance order, output period excluded)."""
    keys: list[str] = []
    for v in variants:
        for o in v.overrides:
            key = o.split("=", 1)[0].strip()
            if key != "numerics.output_period_s" and key not in keys:
                keys.append(key)
    return keys


def lookup(d: Mapping[str, Any], dotted: str) -> Any:
    """``d['a']['b']`` for ``'a.b'`` (None if absent)."""
    node: Any = d
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


# ---------------------------------------------------------------------------------------------
# Metrics of one variant


_num = metric_value


def _dominant_bit_speed_hz(m: Metrics) -> float:
    try:
        pk = [p for p in m["spectra"]["bit_speed"]["peaks"] if p["bin_freq_hz"] >= DOMINANT_FMIN_HZ]
    except (KeyError, TypeError):
        return float("nan")
    if not pk:
        return float("nan")
    best = max(pk, key=lambda p: p["bin_amp"])
    return _num(best, "true_freq_hz")


def band_component(
    x: np.ndarray, dt_s: float, band_hz: tuple[float, float] = MONITOR_BAND_HZ
) -> dict[str, float]:
    """Largest spectral bin of ``x`` in ``band_hz``, with its true frequency and amplitude.

    NaN when the band holds no bin (a record shorter than 1 / band width) or ``x`` is not finite.
    """
    nan = {"freq_hz": float("nan"), "amp": float("nan")}
    x = np.asarray(x, dtype=float)
    if x.size < 4 or not np.all(np.isfinite(x)):
        return nan
    freq, amp = amplitude_spectrum(x, dt_s)
    inside = np.flatnonzero((freq >= band_hz[0]) & (freq <= band_hz[1]))
    if inside.size == 0:
        return nan
    k = int(inside[np.argmax(amp[inside])])
    fit = refine_peak(x, dt_s, float(freq[k]), half_width_bins=0.5)
    return {"freq_hz": float(fit["freq_hz"]), "amp": float(fit["amp"])}


@dataclass(frozen=True)
class Column:
    """One metric column of the sensitivity table."""

    key: str
    header: str
    digits: int = 4


COLUMNS: tuple[Column, ...] = (
    Column("wob_heave_bin_kn", "WOB heave bin (kN)"),
    Column("wob_drift_kn", "WOB drift (kN)"),
    Column("max_over_rotary", "max speed / rotary"),
    Column("stick_slip_hz", "stick-slip f (Hz)"),
    Column("stick_fraction", "stick fraction", 3),
    Column("bit_speed_dominant_hz", "dominant bit-speed f (Hz)"),
    Column("monitor_066_amp_rad_s", "monitor 0.66 Hz amp (rad/s)", 3),
    Column("monitor_066_hz", "monitor 0.66 Hz f (Hz)"),
    Column("mid_span_u_amp_m", "mid-span u amp (m)", 3),
    Column("contact_nodes_mean", "hole contact nodes (mean)", 3),
    Column("wall_torque_mean_nm", "wall torque (mean, N m)", 3),
    Column("wall_s", "wall (s)", 3),
)


def variant_values(
    metrics: Metrics | None, record: Record | None = None, wall_s: float = float("nan")
) -> dict[str, float]:
    """The table's values of one run (NaN where undefined or the run failed).

    WOB heave: the amplitude in the bin at the heave frequency (the paper's reading of its 240 s
    spectrum); WOB drift: the true amplitude of the drift component (as the drift-growth claim);
    stick-slip frequency and stick fraction of metrics.py; dominant bit-speed frequency: true
    frequency of the largest reported peak at or above 0.05 Hz; monitor: the largest component
    of the monitor-point speed between 0.60 and 0.73 Hz (from the record when given).
    """
    m: Metrics = metrics or {}
    monitor = {"freq_hz": float("nan"), "amp": float("nan")}
    lateral = dict.fromkeys(("mid_span", "contact", "torque"), float("nan"))
    if record is not None and metrics is not None:
        monitor = band_component(record.monitor_speed_rad_s, record.dt_s)
        lateral = _lateral_values(record)
    return {
        "wob_heave_bin_kn": _num(m, "spectra", "wob", "components", "heave", "bin_amp") / 1e3,
        "wob_drift_kn": _num(m, "spectra", "wob", "components", "drift", "true_amp") / 1e3,
        "max_over_rotary": _num(m, "bit_speed", "max_over_rotary"),
        "stick_slip_hz": _num(m, "stick_slip", "frequency_hz"),
        "stick_fraction": _num(m, "stick_slip", "stick_fraction"),
        "bit_speed_dominant_hz": _dominant_bit_speed_hz(m),
        "monitor_066_amp_rad_s": monitor["amp"],
        "monitor_066_hz": monitor["freq_hz"],
        "mid_span_u_amp_m": lateral["mid_span"],
        "contact_nodes_mean": lateral["contact"],
        "wall_torque_mean_nm": lateral["torque"],
        "wall_s": float(wall_s),
    }


def _lateral_values(record: Record) -> dict[str, float]:
    """Lateral metrics: half the peak-to-peak lateral displacement at the seawater midpoint,
    and the mean number of hole nodes on the wall and mean wall friction torque."""
    u = np.asarray(record.mid_seawater_u_m, dtype=float)
    out = {"mid_span": float(0.5 * np.ptp(u)) if u.size else float("nan")}
    for key, series in (("contact", record.contact_nodes), ("torque", record.wall_torque_nm)):
        out[key] = float(np.mean(series)) if series is not None and len(series) else float("nan")
    return out


# ---------------------------------------------------------------------------------------------
# Tasks and results


def base_tasks(
    bases: Sequence[str],
    cases_dir: Path,
    global_overrides: Sequence[str] = (),
    duration_s: float | None = None,
) -> list[CaseTask]:
    """The :class:`~.cases.CaseTask` of every variant of every base case."""
    tasks = []
    for base in bases:
        if base not in SENSITIVITY_VARIANTS:
            raise FileNotFoundError(
                f"no sensitivity variants for {base!r} (have: {', '.join(SENSITIVITY_VARIANTS)})"
            )
        path = cases_dir / f"{base}.yaml"
        if not path.is_file():
            raise FileNotFoundError(f"sensitivity base case {path} does not exist")
        for v in SENSITIVITY_VARIANTS[base]:
            tasks.append(
                CaseTask(
                    variant_name(base, v),
                    str(path),
                    tuple(variant_overrides(global_overrides, v)),
                    duration_s,
                )
            )
    return tasks


def chosen_values(path: Path, global_overrides: Sequence[str], keys: Sequence[str]) -> dict:
    """The baseline config's value of each varied key (the value chosen for all cases)."""
    from drillstring_sim.config import load_config, to_dict

    raw = to_dict(load_config(path, list(global_overrides)))
    return {k: lookup(raw, k) for k in keys}


def collect(
    bases: Sequence[str],
    runs: Mapping[str, Any],
    cases_dir: Path,
    global_overrides: Sequence[str] = (),
    duration_s: float | None = None,
) -> list[dict[str, Any]]:
    """Per base case, the JSON-ready sensitivity result built from the finished runs.

    ``runs`` maps run names (``<case>@<variant>``, :func:`variant_name`) to
    :class:`~.cases.CaseRun`; a missing run reads as an error row.
    """
    from drillstring_sim.config import load_config

    results = []
    for base in bases:
        variants = SENSITIVITY_VARIANTS[base]
        path = cases_dir / f"{base}.yaml"
        record_length = float(load_config(path, list(global_overrides)).numerics.record_length_s)
        rows = []
        for v in variants:
            run = runs.get(variant_name(base, v))
            if run is None:
                values, error, wall, simulated = variant_values(None), "not run", 0.0, 0.0
            else:
                values = variant_values(run.metrics, run.record, run.elapsed_s)
                error, wall, simulated = run.error, run.elapsed_s, run.simulated_s
            rows.append(
                {
                    "id": v.id,
                    "label": v.label,
                    "overrides": list(v.overrides),
                    "values": values,
                    "elapsed_s": wall,
                    "simulated_s": simulated,
                    "error": error.strip().splitlines()[0] if error else None,
                }
            )
        keys = varied_keys(variants)
        results.append(
            {
                "case": base,
                "duration_s": record_length if duration_s is None else float(duration_s),
                "record_length_s": record_length,
                "overrides": list(global_overrides),
                "chosen": chosen_values(path, global_overrides, keys),
                "rows": rows,
            }
        )
    return results


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def save_results(path: Path, results: Sequence[Mapping[str, Any]], command: str = "") -> None:
    """Write the sensitivity results (NaN as null) with the command and the date."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {
        "command": command,
        "generated": time.strftime("%Y-%m-%d %H:%M %Z"),
        "bases": _json_safe(list(results)),
    }
    path.write_text(json.dumps(data, indent=1) + "\n")


def load_results(path: Path) -> dict[str, Any] | None:
    """The saved results (nulls back to NaN), or None if there are none."""
    if not path.is_file():
        return None
    data = json.loads(path.read_text())
    for base in data.get("bases", []):
        for row in base["rows"]:
            row["values"] = {
                k: float("nan") if x is None else float(x) for k, x in row["values"].items()
            }
    return data


# ---------------------------------------------------------------------------------------------
# Report section


def _fmt(x: Any, digits: int = 4) -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return "n/a"
    return f"{x:.{digits}g}" if math.isfinite(x) else "n/a"


def _fmt_value(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return f"{x:g}"
    return "n/a" if x is None else str(x)


def relative_deviation(value: float, baseline: float) -> float:
    """``(value - baseline) / |baseline|`` (NaN when either is undefined or baseline is 0)."""
    if not (math.isfinite(value) and math.isfinite(baseline)) or baseline == 0.0:
        return float("nan")
    return (value - baseline) / abs(baseline)


def spread(rows: Sequence[Mapping[str, Any]], key: str) -> tuple[float, str, int]:
    """Largest relative deviation from the baseline row over the other successful rows.

    Returns ``(signed deviation, variant label, number of rows compared)``; NaN, "" and 0 when
    the baseline failed or its value is undefined or zero.
    """
    base = next((r for r in rows if r["id"] == "baseline"), None)
    if base is None or base.get("error"):
        return float("nan"), "", 0
    b = float(base["values"].get(key, float("nan")))
    best, label, n = float("nan"), "", 0
    for r in rows:
        if r is base or r.get("error"):
            continue
        d = relative_deviation(float(r["values"].get(key, float("nan"))), b)
        if not math.isfinite(d):
            continue
        n += 1
        if not math.isfinite(best) or abs(d) > abs(best):
            best, label = d, r["label"]
    return best, label, n


def sensitivity_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown table: rows = variants, columns = metrics."""
    head = ["variant", "overrides", *(c.header for c in COLUMNS), "status"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        overrides = ", ".join(f"`{o}`" for o in r["overrides"]) or "-"
        cells = [r["label"], overrides]
        cells += [_fmt(r["values"].get(c.key), c.digits) for c in COLUMNS]
        cells.append("error: " + r["error"] if r.get("error") else "ok")
        lines.append("| " + " | ".join(str(x).replace("|", "/") for x in cells) + " |")
    return "\n".join(lines)


def spread_paragraph(rows: Sequence[Mapping[str, Any]]) -> str:
    """One sentence per metric: the baseline and the largest deviation from it."""
    base = next((r for r in rows if r["id"] == "baseline"), None)
    if base is None or base.get("error"):
        return "The baseline run failed or is missing: no spread can be given."
    parts = []
    for c in COLUMNS:
        b = float(base["values"].get(c.key, float("nan")))
        d, label, n = spread(rows, c.key)
        if not math.isfinite(b):
            parts.append(f"{c.header}: undefined in the baseline")
        elif not math.isfinite(d):
            parts.append(f"{c.header}: baseline {_fmt(b, c.digits)}, no variant to compare")
        else:
            parts.append(
                f"{c.header}: baseline {_fmt(b, c.digits)}, largest deviation "
                f"{100.0 * d:+.1f} % ({label}, over {n} variants)"
            )
    return "Spread (largest relative deviation from the baseline): " + "; ".join(parts) + "."


def open_parameters_table(results: Sequence[Mapping[str, Any]]) -> str:
    """What the paper says of each varied choice and the one value used for all cases."""
    lines = [
        "| parameter | what | paper | chosen (baseline config) | varied to |",
        "|---|---|---|---|---|",
    ]
    for p in OPEN_PARAMETERS:
        chosen, varied = [], []
        for res in results:
            if p.key in res["chosen"]:
                chosen.append(f"{res['case']}: {_fmt_value(res['chosen'][p.key])}")
                for r in res["rows"]:
                    for o in r["overrides"]:
                        k, _, val = o.partition("=")
                        if k.strip() == p.key and val not in varied:
                            varied.append(val)
        if not chosen:
            continue
        cells = [f"`{p.key}`", p.what, p.paper, "; ".join(chosen), ", ".join(varied)]
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    return "\n".join(lines)


def sensitivity_section(
    results: Sequence[Mapping[str, Any]], command: str = "", generated: str = "", note: str = ""
) -> str:
    """The "Sensitivity" section of docs/validation.md, between its markers."""
    lines = [
        SECTION_BEGIN,
        "## Sensitivity",
        "",
        "Each base case re-run with one choice moved at a time (the `--set` overrides of the "
        "run first, then the variant's). No parameter is tuned to a claim: the values of the "
        "case files are chosen once, for all cases, and this table says how much each metric "
        "hangs on them. Columns: WOB heave component as read in the spectral bin at the heave "
        "frequency (the paper's reading of its 240 s spectrum), true amplitude of the WOB drift "
        "component, maximum bit speed over the rotary speed, stick-slip frequency and stick "
        "fraction (|bit speed| < 0.1 rad/s, metrics.py), true frequency of the largest "
        "bit-speed peak at or above 0.05 Hz, the largest monitor-point speed component in "
        "0.60-0.73 Hz (the paper's 0.663 Hz at 1250 m), and the wall time of the run. n/a: "
        "undefined (no heave or drift, no complete stick-slip cycle, or a record too short to "
        "resolve the band).",
        "",
    ]
    if note:
        lines += [note, ""]
    if command or generated:
        lines += [f"Sensitivity run: `{command}` ({generated}).", ""]
    lines += ["Choices the paper leaves open:", "", open_parameters_table(results), ""]
    for res in results:
        title = f"### {res['case']}: {_fmt(res['duration_s'])} s"
        if res["overrides"]:
            title += ", " + ", ".join(f"`{o}`" for o in res["overrides"])
        lines += [title, ""]
        if res["duration_s"] < res["record_length_s"]:
            lines += [
                f"**Shortened run** ({_fmt(res['duration_s'])} s of the case's "
                f"{_fmt(res['record_length_s'])} s record): spectral bins and stick-slip "
                "statistics are not those of the paper's record.",
                "",
            ]
        lines += [sensitivity_table(res["rows"]), "", spread_paragraph(res["rows"]), ""]
    lines.append(SECTION_END)
    return "\n".join(lines)


def replace_section(md: str, section: str) -> str:
    """``md`` with its sensitivity section (between the markers) replaced, or appended."""
    if SECTION_BEGIN in md and SECTION_END in md:
        head, rest = md.split(SECTION_BEGIN, 1)
        _, tail = rest.split(SECTION_END, 1)
        return head + section + tail
    return md.rstrip("\n") + "\n\n" + section + "\n"


def section_from_saved(path: Path) -> str | None:
    """The section rebuilt from saved results (marked as from an earlier run), or None."""
    data = load_results(path)
    if not data or not data.get("bases"):
        return None
    return sensitivity_section(
        data["bases"],
        data.get("command", ""),
        data.get("generated", ""),
        note="From an earlier `validate --sensitivity` run (its saved "
        f"`{path.name}`); rerun it after a model change.",
    )


__all__ = [
    "COLUMNS",
    "COMMON_VARIANTS",
    "DEFAULT_BASES",
    "KYLLINGSTAD_VARIANTS",
    "OPEN_PARAMETERS",
    "SENSITIVITY_VARIANTS",
    "Variant",
    "band_component",
    "base_tasks",
    "collect",
    "load_results",
    "replace_section",
    "save_results",
    "sensitivity_section",
    "sensitivity_table",
    "spread",
    "variant_values",
]
