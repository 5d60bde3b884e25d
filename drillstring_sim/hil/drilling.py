"""Drilling KPIs of a HIL run: WOB set-point tracking per step, ROP, depth, MSE, block travel,
and the drill-off test's fit (issue 19).

The WOB a KPI measures is the bit's (the bag's ``wob``), not the surface WOB the auto-driller
controls: the bench can see what a rig cannot. The set-point timeline and the phases come from
the auto-driller replayed on the run's own samples (:mod:`.autodriller_replay`).

Per WOB step (``wob_steps``; a step runs from its set-point change, the first from when the
bit is on bottom, to the next change or the end of the run):

================================  ==========================================================
``overshoot_n``                   the largest excursion of the averaged WOB beyond the new
                                  set-point, in the step's direction (0: none)
``settling_s``                    from the step to the last time the averaged WOB was outside
                                  +/-5 % of the set-point (None: still outside at the end)
``mean_last_half_n``              mean WOB over the step's second half (and its error, %)
``rms_last_half_n``               RMS of WOB - set-point over the step's second half
================================  ==========================================================

"Averaged": over the auto-driller's averaging window (the heave period, or the stick-slip
period without heave): a step response is judged on the WOB a driller reads, not on the
stick-slip ripple (``wob_std_n`` gives that). Scalars: ``wob_overshoot_n`` and
``wob_settling_s`` are the worst step's (``wob_overshoot_pct``: the worst overshoot over its
set-point; ``wob_step_mean_error_pct``: the worst ``|mean_error_last_half_pct|``),
``wob_tracking_rms_n`` the RMS of WOB - set-point over the drilling samples of the analysis
window and ``wob_mean_error_pct`` their mean error over the mean set-point.

The drill-off test (:func:`drilloff_fit`) is the rig's procedure: with the block locked the
string's stretch is drilled away, ``ROP = -(1 / k) dW/dt`` (``k`` the hoisting stiffness, from
the configuration), read as the time the surface WOB takes to fall through equal decrements;
a straight line through (WOB, ROP) gives the detournay law's ``omega / (2 pi a S)`` (slope) and
``W_f`` (where it crosses zero ROP), ``omega`` the mean top-drive speed and ``a`` the bit
radius. The same fit of the bit's own WOB and ROP (the bag's ``drilling/rop``) says how much of
any difference is the surface measurement.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["drilling_kpis", "drilloff_fit", "moving_average", "wob_step_kpis"]

SETTLING_BAND = 0.05


def moving_average(t_s: np.ndarray, x: np.ndarray, window_s: float) -> np.ndarray:
    """Trailing boxcar average over ``window_s`` (what the auto-driller's MovingAverage gives
    on a regular sample grid); shorter at the start."""
    x = np.asarray(x, dtype=float)
    if x.size < 2:
        return x.copy()
    dt = float(np.median(np.diff(t_s)))
    n = max(1, round(window_s / dt))
    c = np.concatenate(([0.0], np.cumsum(x)))
    idx = np.arange(x.size)
    lo = np.maximum(0, idx - n + 1)
    return (c[idx + 1] - c[lo]) / (idx + 1 - lo)


def _step_windows(replay: Any, t_end: float) -> list[tuple[float, float, float, float]]:
    """(start, end, set-point before, set-point) of each WOB step while drilling."""
    on = replay.first_time("drill")
    if on is None:
        return []
    schedule = replay.law.setpoints.wob_schedule
    starts: list[tuple[float, float, float]] = []
    before = 0.0
    for i, (t_change, wob) in enumerate(schedule):
        nxt = schedule[i + 1][0] if i + 1 < len(schedule) else math.inf
        if nxt <= on:
            before = wob
            continue
        start = max(t_change, on)
        starts.append((start, before if start > on else 0.0, wob))
        before = wob
    out = []
    for k, (start, prev, wob) in enumerate(starts):
        end = starts[k + 1][0] if k + 1 < len(starts) else t_end
        if end > start:
            out.append((start, end, prev, wob))
    return out


def wob_step_kpis(
    t_s: np.ndarray, wob_n: np.ndarray, replay: Any, window_s: float
) -> list[dict[str, Any]]:
    """Per-step WOB KPIs (module docstring) of the bit's WOB ``wob_n`` on ``t_s``."""
    avg = moving_average(t_s, wob_n, window_s)
    steps = []
    for start, end, prev, r in _step_windows(replay, float(t_s[-1]) + 1e-9):
        m = (t_s >= start - 1e-9) & (t_s < end - 1e-9)
        if np.count_nonzero(m) < 4:
            continue
        tt, w, wa = t_s[m], wob_n[m], avg[m]
        up = r >= prev
        overshoot = float(np.max(wa) - r) if up else float(r - np.min(wa))
        outside = np.flatnonzero(np.abs(wa - r) > SETTLING_BAND * r)
        if outside.size == 0:
            settling: float | None = 0.0
        elif outside[-1] == wa.size - 1:
            settling = None  # still outside at the end of the step
        else:
            settling = float(tt[outside[-1] + 1] - start)
        half = w[w.size // 2 :]
        steps.append(
            {
                "t_start_s": float(start),
                "t_end_s": float(end),
                "from_n": float(prev),
                "setpoint_n": float(r),
                "overshoot_n": max(0.0, overshoot),
                "overshoot_pct": 100.0 * max(0.0, overshoot) / r,
                "settling_s": settling,
                "mean_last_half_n": float(np.mean(half)),
                "mean_error_last_half_pct": 100.0 * (float(np.mean(half)) - r) / r,
                "rms_last_half_n": float(np.sqrt(np.mean((half - r) ** 2))),
            }
        )
    return steps


def drilling_kpis(
    record: Any, replay: Any | None, t_start_s: float, steps_from: Any | None = None
) -> dict[str, Any]:
    """The drilling KPIs of one run (``record``: its :class:`~drillstring_sim.analysis.loader.
    Record`; ``replay``: the auto-driller replayed on it, None for a run without one;
    ``steps_from``: the replay whose set-point timeline judges this run, default ``replay``:
    the baseline is judged against the controlled run's set-points)."""
    from drillstring_sim.analysis.metrics import drilling_metrics

    nan = float("nan")
    out: dict[str, Any] = {}
    win = record.window(t_start_s, None)
    if record.rop_m_s is not None:
        d = drilling_metrics(win)
        whole = drilling_metrics(record)
        out.update(
            rop_mean_m_s=d["rop_mean_m_s"],
            depth_drilled_m=d["depth_drilled_m"],
            mse_mean_pa=d["mse_mean_pa"],
            block_travel_m=d["block_travel_m"],
            depth_drilled_total_m=whole["depth_drilled_m"],
            block_travel_total_m=whole["block_travel_m"],
            block_range_m=[whole["block_min_m"], whole["block_max_m"]],
        )
    else:
        out.update(
            rop_mean_m_s=nan,
            depth_drilled_m=nan,
            mse_mean_pa=nan,
            block_travel_m=nan,
            block_travel_total_m=nan,
        )
    out["drilloff_strength_error_pct"] = nan  # the runner's drill-off fit fills it in
    judge = steps_from if steps_from is not None else replay
    if judge is None:
        out.update(
            wob_tracking_rms_n=nan,
            wob_overshoot_n=nan,
            wob_overshoot_pct=nan,
            wob_settling_s=nan,
            wob_step_mean_error_pct=nan,
            wob_mean_error_pct=nan,
            wob_steps=[],
        )
        return out
    window = judge.law.gains.averaging_window_s
    steps = wob_step_kpis(record.t_s, record.wob_n, judge, window)
    out["wob_steps"] = steps
    out["wob_overshoot_n"] = max((s["overshoot_n"] for s in steps), default=nan)
    out["wob_overshoot_pct"] = max((s["overshoot_pct"] for s in steps), default=nan)
    out["wob_step_mean_error_pct"] = max(
        (abs(s["mean_error_last_half_pct"]) for s in steps), default=nan
    )
    settle = [s["settling_s"] for s in steps]
    out["wob_settling_s"] = (
        nan if not settle else (math.inf if None in settle else max(settle))  # type: ignore[type-var]
    )
    # tracking over the analysis window's drilling samples, against the set-point in force
    setpoint = np.interp(record.t_s, judge.t_s, judge.wob_setpoint_n)
    drilling = np.interp(record.t_s, judge.t_s, judge.mask("drill").astype(float)) > 0.5
    sel = drilling & (record.t_s >= t_start_s - 1e-9)
    err = record.wob_n[sel] - setpoint[sel]
    out["wob_tracking_rms_n"] = float(np.sqrt(np.mean(err**2))) if err.size else nan
    out["wob_mean_error_pct"] = (
        float(100.0 * np.mean(err) / np.mean(setpoint[sel])) if err.size else nan
    )
    out["averaging_window_s"] = window
    if replay is not None:
        out["autodriller"] = {
            "events": [f"t = {t:.2f} s: {text}" for t, text in replay.events],
            "tare_hook_load_n": replay.law.tare_hook_load_n,
            "replay_commands_match": replay.commands_match,
            "replay_command_max_difference_m_s": replay.command_max_difference_m_s,
            "final_phase": replay.phase[-1] if replay.phase else "",
            "modes_in_charge": sorted({m for m in replay.mode if m}),
        }
    return out


def _crossing_times(t_s: np.ndarray, x: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """The first time a falling ``x`` reaches each of ``levels`` (linear between samples)."""
    times = np.full(levels.size, np.nan)
    for i, level in enumerate(levels):
        below = np.flatnonzero(x <= level)
        if below.size == 0 or below[0] == 0:
            continue
        k = below[0]
        x0, x1 = x[k - 1], x[k]
        f = (x0 - level) / (x0 - x1) if x0 != x1 else 0.0
        times[i] = t_s[k - 1] + f * (t_s[k] - t_s[k - 1])
    return times


def _line(w: np.ndarray, rop: np.ndarray, omega: float, radius: float) -> dict[str, float]:
    slope, intercept = np.polyfit(w, rop, 1)
    strength = omega / (2.0 * math.pi * radius * slope) if slope > 0 else math.nan
    contact = -intercept / slope if slope > 0 else math.nan
    resid = rop - (slope * w + intercept)
    return {
        "slope_m_s_per_n": float(slope),
        "intercept_m_s": float(intercept),
        "drilling_strength_pa": float(strength),
        "contact_wob_n": float(contact),
        "r2": float(1.0 - np.sum(resid**2) / np.sum((rop - rop.mean()) ** 2)),
    }


def drilloff_fit(
    record: Any, replay: Any, config: Mapping[str, Any], levels: int = 12
) -> dict[str, Any]:
    """The drill-off test of a run (module docstring): S and W_f recovered and configured."""
    lock = replay.mask("drilloff")
    if not np.any(lock):
        raise ValueError("the run has no drill-off phase (drilloff_start_s not reached)")
    law = replay.law
    window = law.gains.averaging_window_s
    k = law.gains.hoisting_stiffness_n_m
    radius = float(config["bit_rock"]["bit_radius_m"])
    pen = config["bit_rock"]["penetration"]
    t = replay.t_s
    idx = np.flatnonzero(lock)
    t_lock, t_end = float(t[idx[0]]), float(t[idx[-1]])
    # the surface WOB as the rig reads it: tare - hook load, averaged like the weight indicator
    wob_s = law.tare_hook_load_n - moving_average(t, replay.hook_load_n, window)
    sel = lock & (t >= t_lock + window)  # the block has stopped and the average is refilled
    ts, ws = t[sel], wob_s[sel]
    omega = float(np.mean(replay.top_drive_speed_rad_s[lock]))
    w_hi, w_lo = float(ws[0]), float(np.min(ws))
    grid = w_lo + (w_hi - w_lo) * np.linspace(0.95, 0.10, levels)
    times = _crossing_times(ts, ws, grid)
    ok = np.isfinite(times)
    dt = np.diff(times[ok])
    dw = -np.diff(grid[ok])
    w_mid = 0.5 * (grid[ok][1:] + grid[ok][:-1])
    rop = dw / (k * dt)
    result: dict[str, Any] = {
        "t_lock_s": t_lock,
        "t_end_s": t_end,
        "stiffness_n_m": k,
        "rotary_speed_rad_s": omega,
        "bit_radius_m": radius,
        "points": [[float(a), float(b)] for a, b in zip(w_mid, rop, strict=True)],
        "configured": {
            "model": pen.get("model"),
            "drilling_strength_pa": float(pen["drilling_strength_pa"]),
            "contact_wob_n": float(pen["contact_wob_n"]),
        },
    }
    if w_mid.size >= 3:
        result["surface"] = _line(w_mid, rop, omega, radius)
    # the bit's own WOB and ROP over the same time (the model's outputs): the same fit
    m = (record.t_s >= t_lock + window) & (record.t_s <= t_end)
    if record.rop_m_s is not None and np.count_nonzero(m) > 10:
        w_bit = moving_average(record.t_s, record.wob_n, window)[m]
        r_bit = moving_average(record.t_s, record.rop_m_s, window)[m]
        result["downhole"] = _line(w_bit, r_bit, omega, radius)
    cfg_s = result["configured"]["drilling_strength_pa"]
    cfg_f = result["configured"]["contact_wob_n"]
    for key in ("surface", "downhole"):
        if key in result:
            s_est = result[key]["drilling_strength_pa"]
            result[key]["strength_error_pct"] = 100.0 * (s_est - cfg_s) / cfg_s
            result[key]["contact_error_n"] = result[key]["contact_wob_n"] - cfg_f
    return result
