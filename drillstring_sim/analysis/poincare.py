"""Phase portraits and Poincaré maps of the torsional response (paper Figs 14-15, 19-20, 24-25,
29-30 (g)-(i)).

The paper plots speed against relative twist (the angle of a section minus the top angle) and
marks the state sampled once per forcing period (the heave period for §3.3-3.6). A periodic
orbit whose period divides the sampling period gives one point; a quasi-periodic one a closed
curve; chaos a scattered cloud.
"""

from __future__ import annotations

import numpy as np


def phase_portrait(
    t_s: np.ndarray,
    twist_rad: np.ndarray,
    speed_rad_s: np.ndarray,
    t_start_s: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory ``(twist, speed)`` from ``t_start_s`` on (all of it when None)."""
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(twist_rad, dtype=float)
    y = np.asarray(speed_rad_s, dtype=float)
    if not (t.shape == x.shape == y.shape):
        raise ValueError(f"t, twist, speed differ in shape: {t.shape}, {x.shape}, {y.shape}")
    keep = np.ones(t.shape, dtype=bool) if t_start_s is None else t >= t_start_s
    keep &= np.isfinite(x) & np.isfinite(y)
    return x[keep], y[keep]


def poincare_section(
    t_s: np.ndarray,
    states: np.ndarray | list[np.ndarray],
    period_s: float,
    t0_s: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Stroboscopic Poincaré map: every state interpolated at ``t0 + k * period``.

    ``states`` is a sequence of arrays on the time base ``t_s`` (e.g. twist and speed).
    ``t0_s`` defaults to the first sample. Returns ``(t_k, points)`` with ``points`` of shape
    ``(K, len(states))``, for every ``t_k`` inside the record.
    """
    if not (period_s > 0.0 and np.isfinite(period_s)):
        raise ValueError(f"period_s must be positive and finite, got {period_s}")
    t = np.asarray(t_s, dtype=float)
    if t.size < 2:
        return np.zeros(0), np.zeros((0, len(states)))
    start = float(t[0]) if t0_s is None else float(t0_s)
    k0 = int(np.ceil((float(t[0]) - start) / period_s - 1e-9))
    k1 = int(np.floor((float(t[-1]) - start) / period_s + 1e-9))
    tk = start + period_s * np.arange(max(k0, 0), k1 + 1)
    tk = tk[(tk >= t[0] - 1e-9) & (tk <= t[-1] + 1e-9)]
    cols = [np.interp(tk, t, np.asarray(s, dtype=float)) for s in states]
    return tk, np.column_stack(cols) if cols else np.zeros((tk.size, 0))


def poincare_spread(points: np.ndarray, reference: np.ndarray | None = None) -> float:
    """Scatter of Poincaré points: RMS distance from their centroid over the orbit's size.

    Each coordinate is scaled by the range of ``reference`` (the full trajectory, shape
    ``(N, d)``) or, without it, of the points themselves. About 0 for a periodic orbit locked to
    the sampling period; of order 0.3 for points spread over the whole attractor.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[0] < 2:
        return float("nan")
    ref = pts if reference is None else np.asarray(reference, dtype=float)
    scale = np.ptp(ref, axis=0)
    scale = np.where(scale > 0.0, scale, 1.0)
    z = pts / scale
    return float(np.sqrt(np.mean(np.sum((z - z.mean(axis=0)) ** 2, axis=1))))
