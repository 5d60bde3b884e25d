"""Stick-slip, bit-bounce and reversal metrics, spectral peaks: what ``metrics.json`` holds.

Definitions (also in docs/validation.md):

- **stick**: ``|bit speed| < stick_threshold_rad_s`` (default 0.1 rad/s, 2 % of the paper's
  5 rad/s rotary speed; the model's own stick flag uses the much smaller Karnopp band). A
  *cycle* runs from the start of one stick interval to the start of the next; its stick time is
  the length of that stick interval and its slip time the rest. Intervals touching either end of
  the record are incomplete and not counted (the start-up wind-up is one).
- **stick fraction**: stick samples over all samples of the analysed window.
- **severity**: ``(max - min) / (2 * mean)`` of the bit speed: 0 for steady rotation, about
  1.5 for a stick-slip that stops the bit and peaks at 3 x the mean speed.
- **events** are counted as *entries*: the number of times the condition becomes true
  (a record that starts inside it counts once). Bit bounce: ``WOB <= bounce_threshold_n``
  (0 N: the bit-rock law clips WOB at exactly 0). Reverse rotation: ``bit speed <
  -reverse_threshold_rad_s``. Negative torque on bit: ``torque < 0`` (the paper's "inversion
  torque", §3.5).
- spectra: single-sided, rectangular window, over the analysed window (240 s in the paper);
  each peak with its bin frequency/amplitude (the paper's reading) and its true ones.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from drillstring_sim.analysis.loader import Record
from drillstring_sim.analysis.poincare import phase_portrait, poincare_section, poincare_spread
from drillstring_sim.analysis.spectrum import (
    amplitude_at,
    amplitude_spectrum,
    peak_table,
    refine_peak,
)

DEFAULT_STICK_THRESHOLD_RAD_S = 0.1
DEFAULT_REVERSE_THRESHOLD_RAD_S = 1e-3
DEFAULT_BOUNCE_THRESHOLD_N = 0.0
N_PEAKS = 8
SPECTRUM_FMAX_HZ = 2.0  # peaks above this are not reported (the paper's plots stop near 1 Hz)

# metrics.json "spectra" entries: name -> Record attribute
SPECTRUM_SERIES: dict[str, str] = {
    "wob": "wob_n",
    "bit_speed": "bit_speed_rad_s",
    "monitor_speed": "monitor_speed_rad_s",
    "bit_torque": "bit_torque_nm",
    "top_displacement": "top_displacement_m",
}


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True as ``(start, stop)`` sample indices (stop exclusive)."""
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return []
    padded = np.concatenate(([False], m, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def count_entries(mask: np.ndarray) -> int:
    """How many times ``mask`` becomes true (a record starting true counts once)."""
    return len(runs(mask))


def event_time_s(mask: np.ndarray, dt_s: float) -> float:
    """Total time the condition holds (samples times the sample interval)."""
    return float(np.count_nonzero(mask) * dt_s)


def stick_slip_cycles(
    t_s: np.ndarray,
    speed_rad_s: np.ndarray,
    threshold_rad_s: float = DEFAULT_STICK_THRESHOLD_RAD_S,
    min_slip_s: float = 0.0,
) -> dict[str, Any]:
    """Stick/slip statistics of a bit-speed record.

    Returns ``cycles`` (complete cycles), per-cycle means ``stick_time_s``, ``slip_time_s``,
    ``period_s`` and ``frequency_hz`` (NaN without a complete cycle), ``stick_fraction`` over the
    whole record and the times stuck and turning over it (``stick_total_s``, ``slip_total_s``:
    samples times the sample interval, the initial wind-up included), and the per-cycle lists
    ``stick_times_s``, ``slip_times_s``.

    ``min_slip_s`` > 0: two stick intervals separated by a slip shorter than this are one stick
    (a bit speed that crosses the threshold for a sample or two inside a stick does not count
    as a cycle); 0, the default, counts every crossing. ``stick_fraction`` is unaffected.
    """
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(speed_rad_s, dtype=float)
    n = v.size
    dt = float(np.median(np.diff(t))) if n > 1 else float("nan")
    stick = np.abs(v) < threshold_rad_s
    merged: list[tuple[int, int]] = []
    for a, b in runs(stick):
        if merged and min_slip_s > 0.0 and (a - merged[-1][1]) * dt < min_slip_s:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    intervals = [(a, b) for a, b in merged if a > 0 and b < n]
    stick_times: list[float] = []
    slip_times: list[float] = []
    for (a0, b0), (a1, _) in itertools.pairwise(intervals):
        stick_times.append((b0 - a0) * dt)
        slip_times.append((a1 - b0) * dt)
    periods = [s + p for s, p in zip(stick_times, slip_times, strict=True)]

    def mean(values: list[float]) -> float:
        return float(np.mean(values)) if values else float("nan")

    period = mean(periods)
    return {
        "threshold_rad_s": float(threshold_rad_s),
        "cycles": len(periods),
        "stick_time_s": mean(stick_times),
        "slip_time_s": mean(slip_times),
        "period_s": period,
        "frequency_hz": 1.0 / period if period > 0 else float("nan"),
        "stick_fraction": float(np.count_nonzero(stick) / n) if n else float("nan"),
        # over the whole record, the initial wind-up included: stuck and turning, in seconds
        "stick_total_s": float(np.count_nonzero(stick) * dt) if n > 1 else float("nan"),
        "slip_total_s": float((n - np.count_nonzero(stick)) * dt) if n > 1 else float("nan"),
        "stick_times_s": stick_times,
        "slip_times_s": slip_times,
    }


def severity(speed_rad_s: np.ndarray) -> float:
    """Stick-slip severity ``(max - min) / (2 * mean)`` of the bit speed."""
    v = np.asarray(speed_rad_s, dtype=float)
    mean = float(np.mean(v))
    return float((v.max() - v.min()) / (2.0 * mean)) if mean != 0.0 else float("nan")


def _stats(x: np.ndarray) -> dict[str, float]:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        nan = float("nan")
        return {"min": nan, "max": nan, "mean": nan, "range": nan, "max_abs": nan}
    return {
        "min": float(x.min()),
        "max": float(x.max()),
        "mean": float(x.mean()),
        "range": float(np.ptp(x)),
        "max_abs": float(np.max(np.abs(x))),
    }


def _forcing_period_s(t_s: np.ndarray, x: np.ndarray) -> float:
    """Period of the dominant component of an input record (NaN for a constant input)."""
    if x.size < 4 or not np.all(np.isfinite(x)) or np.ptp(x) < 1e-9:
        return float("nan")
    dt = float(np.median(np.diff(t_s)))
    freq, amp = amplitude_spectrum(x, dt)
    k = int(np.argmax(amp[1:])) + 1
    f = refine_peak(x, dt, float(freq[k]))["freq_hz"]
    return 1.0 / f if f > 0 else float("nan")


def _component(x: np.ndarray, dt_s: float, f_hz: float) -> dict[str, float]:
    """A forcing component: amplitude read in the nearest bin and the true one near ``f_hz``."""
    freq, amp = amplitude_spectrum(x, dt_s)
    f_bin, a_bin = amplitude_at(freq, amp, f_hz)
    true = refine_peak(x, dt_s, f_hz, half_width_bins=0.5)
    return {
        "frequency_hz": float(f_hz),
        "bin_freq_hz": f_bin,
        "bin_amp": a_bin,
        "true_freq_hz": true["freq_hz"],
        "true_amp": true["amp"],
    }


def forcing_periods(cfg: Any) -> tuple[float | None, float | None]:
    """(heave period, drift period) of a config's embedded platform motion, the forcing
    periods :func:`compute_metrics` reads the components at; None where the motion is off."""
    heave = cfg.platform.heave
    drift = cfg.platform.drift
    heave_t = float(heave.period_s) if float(heave.amplitude_m) != 0.0 else None
    drift_t = float(drift.period_s) if float(drift.amplitude_m) != 0.0 else None
    return heave_t, drift_t


def compute_metrics(
    series: Record,
    heave_period_s: float | None = None,
    drift_period_s: float | None = None,
    t_start_s: float | None = None,
    t_end_s: float | None = None,
    stick_threshold_rad_s: float = DEFAULT_STICK_THRESHOLD_RAD_S,
    reverse_threshold_rad_s: float = DEFAULT_REVERSE_THRESHOLD_RAD_S,
    bounce_threshold_n: float = DEFAULT_BOUNCE_THRESHOLD_N,
) -> dict[str, Any]:
    """Every metric of one record, as a JSON-ready dict (NaN stays NaN; see :func:`to_json`).

    ``heave_period_s`` / ``drift_period_s``: forcing periods for the component amplitudes and the
    Poincaré map; when None they are estimated from the applied heave / drift inputs.
    """
    rec = series.window(t_start_s, t_end_s)
    t = rec.t_s
    if t.size < 4:
        raise ValueError(f"record window has {t.size} samples; need at least 4")
    dt = rec.dt_s
    rotary = rec.rotary_speed_rad_s
    if heave_period_s is None:
        heave_period_s = _forcing_period_s(t, rec.heave_m)
    if drift_period_s is None:
        drift_period_s = _forcing_period_s(t, rec.drift_x_m)

    spectra: dict[str, Any] = {}
    for name, attr in SPECTRUM_SERIES.items():
        x = getattr(rec, attr)
        if not np.all(np.isfinite(x)):
            spectra[name] = {"peaks": [], "components": {}}
            continue
        entry: dict[str, Any] = {
            "peaks": peak_table(x, dt, n=N_PEAKS, fmax_hz=SPECTRUM_FMAX_HZ),
            "components": {},
        }
        for label, period in (("heave", heave_period_s), ("drift", drift_period_s)):
            if period is not None and math.isfinite(period) and period > 0:
                entry["components"][label] = _component(x, dt, 1.0 / period)
        spectra[name] = entry

    speed = rec.bit_speed_rad_s
    stick_slip = stick_slip_cycles(t, speed, stick_threshold_rad_s)
    stick_slip["severity"] = severity(speed)

    bounce = rec.wob_n <= bounce_threshold_n
    reverse = speed < -reverse_threshold_rad_s
    negative_torque = rec.bit_torque_nm < 0.0
    events = {
        "bounce_entries": count_entries(bounce),
        "bounce_time_s": event_time_s(bounce, dt),
        "reverse_entries": count_entries(reverse),
        "reverse_time_s": event_time_s(reverse, dt),
        "negative_torque_entries": count_entries(negative_torque),
        "negative_torque_time_s": event_time_s(negative_torque, dt),
        "bounce_threshold_n": float(bounce_threshold_n),
        "reverse_threshold_rad_s": float(reverse_threshold_rad_s),
    }

    bit_speed = _stats(speed)
    bit_speed["max_over_rotary"] = bit_speed["max"] / rotary if rotary else float("nan")
    bit_speed["min_over_rotary"] = bit_speed["min"] / rotary if rotary else float("nan")

    poincare: dict[str, Any] = {}
    if heave_period_s is not None and math.isfinite(heave_period_s) and heave_period_s > 0:
        for label, twist, spd in (
            ("bit", rec.bit_twist_rad, speed),
            ("monitor", rec.monitor_twist_rad, rec.monitor_speed_rad_s),
        ):
            x, y = phase_portrait(t, twist, spd)
            if x.size < 4 or x.size != t.size:
                poincare[label] = {"points": 0, "spread": float("nan")}
                continue
            _, pts = poincare_section(t, [twist, spd], heave_period_s)
            poincare[label] = {
                "points": int(pts.shape[0]),
                "spread": poincare_spread(pts, np.column_stack((x, y))),
            }

    result: dict[str, Any] = {
        "record": {
            "t_start_s": float(t[0]),
            "t_end_s": float(t[-1]),
            "samples": int(t.size),
            "dt_s": dt,
            "duration_s": rec.duration_s,
            "frequency_resolution_hz": 1.0 / rec.duration_s,
            "rotary_speed_rad_s": rotary,
            "heave_period_s": heave_period_s,
            "drift_period_s": drift_period_s,
            "source": rec.meta.get("source", ""),
        },
        "spectra": spectra,
        "stick_slip": stick_slip,
        "events": events,
        "bit_speed": bit_speed,
        "bit_torque": _stats(rec.bit_torque_nm),
        "wob": _stats(rec.wob_n),
        "twist": _stats(rec.bit_twist_rad),
        "monitor_twist": _stats(rec.monitor_twist_rad),
        "top_displacement": _stats(rec.top_displacement_m),
        "stroke": _stats(rec.stroke_m),
        "mid_seawater_u": _stats(rec.mid_seawater_u_m),
        "mid_seawater_u_speed": _stats(rec.mid_seawater_u_speed_m_s),
        "poincare": poincare,
    }
    if rec.rop_m_s is not None:
        result["drilling"] = drilling_metrics(rec)
    return result


def drilling_metrics(rec: Record) -> dict[str, Any]:
    """Drilling ahead over a record (issue 19): ROP, depth drilled, MSE, block travel.

    ``rop_mean_m_s``: time mean of the ROP (stick and lift-off included: what a driller's
    footage over the time gives); ``depth_drilled_m``: hole depth at the end minus at the start;
    ``mse_mean_pa``: mean of Teale's MSE over the samples that cut (the model reports 0 when
    nothing was cut); ``block_travel_m``: block height at the start minus at the end (positive:
    lowered), with its range.
    """
    nan = float("nan")
    rop = np.asarray(rec.rop_m_s, dtype=float)
    out: dict[str, Any] = {
        "rop_mean_m_s": float(np.nanmean(rop)) if np.any(np.isfinite(rop)) else nan,
        "rop_max_m_s": float(np.nanmax(rop)) if np.any(np.isfinite(rop)) else nan,
        "cutting_fraction": float(np.mean(rop > 0.0)),
    }
    hole = rec.hole_depth_m
    out["depth_drilled_m"] = (
        float(hole[-1] - hole[0]) if hole is not None and np.isfinite(hole[[0, -1]]).all() else nan
    )
    mse = rec.mse_pa
    cutting = rop > 0.0
    out["mse_mean_pa"] = (
        float(np.mean(mse[cutting])) if mse is not None and np.any(cutting) else nan
    )
    block = rec.block_position_m
    if block is not None and np.isfinite(block[[0, -1]]).all():
        out["block_travel_m"] = float(block[0] - block[-1])
        out["block_min_m"] = float(np.nanmin(block))
        out["block_max_m"] = float(np.nanmax(block))
    else:
        out["block_travel_m"] = out["block_min_m"] = out["block_max_m"] = nan
    return out


def to_json(value: Any) -> Any:
    """Recursively replace non-finite floats by None and numpy scalars by Python ones."""
    if isinstance(value, dict):
        return {str(k): to_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_json(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def metric_value(m: Any, *path: str | int) -> float:
    """The number at ``path`` in a metrics dict (``compute_metrics`` output), NaN when any key
    is missing or the value is not a number."""
    node: Any = m
    for key in path:
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError):
            return float("nan")
    try:
        return float(node)
    except (TypeError, ValueError):
        return float("nan")
