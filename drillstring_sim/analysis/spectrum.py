"""Single-sided amplitude spectra as the paper plots them, and true-frequency estimates.

The paper's spectra (Figs 13-30) are single-sided amplitude spectra of a 240 s record with a
rectangular window: every peak it quotes (0.0125, 0.0875, 0.121, 0.125, 0.663 Hz) is an exact bin
k/240 Hz. The heave frequency 1/11.2 s = 0.0893 Hz falls between bins 21 and 22 and reads as
0.0875 Hz there, with an amplitude lowered by the scalloping loss of the rectangular window
(MODEL_NOTES.md section 11). :func:`amplitude_spectrum` reproduces that reading;
:func:`refine_peak` recovers the true frequency and amplitude of a peak.

Conventions of :func:`amplitude_spectrum`:

- no window (rectangular) and no detrending: the DC bin is the magnitude of the record mean;
- bins 1 .. N/2 - 1 read ``2 |X_k| / N`` so that a sinusoid of amplitude A exactly on a bin reads
  A; the Nyquist bin (N even) reads ``|X_{N/2}| / N``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar


def _as_record(x: np.ndarray, dt_s: float) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"expected a 1-D record, got shape {arr.shape}")
    if arr.size < 2:
        raise ValueError(f"a spectrum needs at least 2 samples, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("record contains non-finite samples")
    if not (dt_s > 0.0 and np.isfinite(dt_s)):
        raise ValueError(f"dt_s must be a positive finite sample interval, got {dt_s}")
    return arr


def amplitude_spectrum(x: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum of a uniformly sampled record (rectangular window).

    Returns ``(freq_hz, amp)`` with ``freq_hz[k] = k / (N dt_s)`` for ``k = 0 .. N // 2`` and
    ``amp`` in the unit of ``x``. The bin spacing is the inverse record length ``1 / (N dt_s)``
    (1/240 Hz = 0.004167 Hz for the paper's records).
    """
    arr = _as_record(x, dt_s)
    n = arr.size
    spec = np.fft.rfft(arr)
    amp = np.abs(spec) / n
    if n % 2 == 0:
        amp[1:-1] *= 2.0
    else:
        amp[1:] *= 2.0
    freq = np.fft.rfftfreq(n, d=dt_s)
    return freq, amp


def spectral_peaks(
    freq_hz: np.ndarray,
    amp: np.ndarray,
    n: int = 5,
    exclude_dc: bool = True,
    fmin_hz: float | None = None,
    fmax_hz: float | None = None,
    min_rel_amp: float = 1e-6,
) -> list[dict[str, float]]:
    """The ``n`` largest local maxima of a spectrum, largest first.

    A bin is a local maximum when it is strictly above its left neighbour and not below its
    right one (so a flat top counts once); the first and last bins compare with their one
    neighbour. ``exclude_dc`` drops the 0 Hz bin; ``fmin_hz``/``fmax_hz`` bound the band.
    Maxima below ``min_rel_amp`` times the largest one are round-off ripple and are dropped.
    Each entry is ``{"freq_hz": ..., "amp": ..., "index": ...}`` (``index`` the bin number).
    """
    f = np.asarray(freq_hz, dtype=float)
    a = np.asarray(amp, dtype=float)
    if f.shape != a.shape or f.ndim != 1:
        raise ValueError(f"freq_hz and amp must be 1-D of equal length, got {f.shape}, {a.shape}")
    if a.size == 0 or n <= 0:
        return []
    left = np.concatenate(([-np.inf], a[:-1]))
    right = np.concatenate((a[1:], [-np.inf]))
    is_max = (a > left) & (a >= right)
    if exclude_dc:
        is_max &= f > 0.0
    if fmin_hz is not None:
        is_max &= f >= fmin_hz
    if fmax_hz is not None:
        is_max &= f <= fmax_hz
    idx = np.flatnonzero(is_max)
    if idx.size:
        idx = idx[a[idx] >= min_rel_amp * a[idx].max()]
    order = idx[np.argsort(-a[idx], kind="stable")][:n]
    return [{"freq_hz": float(f[k]), "amp": float(a[k]), "index": int(k)} for k in order]


def dominant_frequency(
    freq_hz: np.ndarray,
    amp: np.ndarray,
    exclude_dc: bool = True,
    fmin_hz: float | None = None,
    fmax_hz: float | None = None,
) -> float:
    """Bin frequency of the largest local maximum (NaN when the spectrum has none)."""
    peaks = spectral_peaks(
        freq_hz, amp, n=1, exclude_dc=exclude_dc, fmin_hz=fmin_hz, fmax_hz=fmax_hz
    )
    return peaks[0]["freq_hz"] if peaks else float("nan")


def parabolic_peak(freq_hz: np.ndarray, amp: np.ndarray, index: int) -> tuple[float, float]:
    """Quadratic interpolation of ``log(amp)`` through a bin and its two neighbours.

    Cheap, and exact for a Gaussian-shaped peak; for the rectangular window it is biased by up to
    about a tenth of a bin. Use :func:`refine_peak` on the record for an accurate value. Returns
    ``(freq_hz, amp)`` at the vertex (the bin itself at the ends of the spectrum).
    """
    f = np.asarray(freq_hz, dtype=float)
    a = np.asarray(amp, dtype=float)
    if index <= 0 or index >= a.size - 1:
        return float(f[index]), float(a[index])
    tiny = np.finfo(float).tiny
    y0, y1, y2 = np.log(np.maximum(a[index - 1 : index + 2], tiny))
    denom = y0 - 2.0 * y1 + y2
    if denom >= 0.0:
        return float(f[index]), float(a[index])
    delta = 0.5 * (y0 - y2) / denom
    df = f[1] - f[0]
    return float(f[index] + delta * df), float(np.exp(y1 - 0.25 * (y0 - y2) * delta))


def _sinusoid_fit(t: np.ndarray, x: np.ndarray, f_hz: float) -> tuple[float, np.ndarray]:
    """Least-squares fit of ``c + a cos(2 pi f t) + b sin(2 pi f t)``: (residual, [c, a, b]).

    Solved through the 3 x 3 normal equations (well conditioned once the record holds more than
    a fraction of a cycle, which the bounds of :func:`refine_peak` guarantee).
    """
    w = 2.0 * np.pi * f_hz * t
    c, s = np.cos(w), np.sin(w)
    n = float(t.size)
    gram = np.array(
        [
            [n, c.sum(), s.sum()],
            [c.sum(), c @ c, c @ s],
            [s.sum(), c @ s, s @ s],
        ]
    )
    rhs = np.array([x.sum(), c @ x, s @ x])
    coef = np.linalg.solve(gram, rhs)
    resid = float(x @ x - coef @ rhs)
    return resid, coef


def _fit_result(t: np.ndarray, x: np.ndarray, f_hz: float) -> dict[str, float]:
    _, coef = _sinusoid_fit(t, x, f_hz)
    return {
        "freq_hz": float(f_hz),
        "amp": float(np.hypot(coef[1], coef[2])),
        "phase_rad": float(np.arctan2(-coef[2], coef[1])),
    }


def refine_peak(
    x: np.ndarray, dt_s: float, f_bin_hz: float, half_width_bins: float = 1.0
) -> dict[str, float]:
    """True frequency and amplitude of a spectral peak from the record itself.

    Fits ``c + A cos(2 pi f t + phi)`` by least squares for ``f`` within ``half_width_bins`` bins
    of ``f_bin_hz`` and keeps the ``f`` of smallest residual (a coarse scan, then Brent's method).
    For a single sinusoid plus offset this is the maximum-likelihood estimate, unbiased by the
    window's scalloping or the negative-frequency image. With several components the leakage of
    the others biases it slightly: :func:`refine_peaks` removes that. Returns
    ``{"freq_hz", "amp", "phase_rad"}`` (cosine phase at the first sample).
    """
    arr = _as_record(x, dt_s)
    t = np.arange(arr.size) * dt_s
    return _refine(t, arr, dt_s, f_bin_hz, half_width_bins)


def _refine(
    t: np.ndarray, x: np.ndarray, dt_s: float, f_bin_hz: float, half_width_bins: float
) -> dict[str, float]:
    df = 1.0 / (x.size * dt_s)
    lo = max(f_bin_hz - half_width_bins * df, 0.25 * df)
    hi = min(f_bin_hz + half_width_bins * df, 0.5 / dt_s - 0.25 * df)
    if hi <= lo:
        return _fit_result(t, x, f_bin_hz)
    grid = np.linspace(lo, hi, 21)
    cost = np.array([_sinusoid_fit(t, x, f)[0] for f in grid])
    k = int(np.argmin(cost))
    a = grid[max(k - 1, 0)]
    b = grid[min(k + 1, grid.size - 1)]
    res = minimize_scalar(
        lambda f: _sinusoid_fit(t, x, f)[0],
        bounds=(a, b),
        method="bounded",
        options={"xatol": 1e-7 * df},
    )
    f_best = float(res.x) if res.fun <= cost[k] else float(grid[k])
    return _fit_result(t, x, f_best)


def refine_peaks(
    x: np.ndarray,
    dt_s: float,
    f_bins_hz: list[float],
    iterations: int = 3,
    half_width_bins: float = 1.0,
) -> list[dict[str, float]]:
    """Joint refinement of several peaks (cyclic: refine one on the record minus the others).

    Each round refits every peak on the record from which the current fits of all the other
    peaks are subtracted, so the leakage of a strong neighbour no longer biases a weak peak.
    The search for peak ``i`` stays within ``half_width_bins`` of its bin ``f_bins_hz[i]``.
    """
    arr = _as_record(x, dt_s)
    t = np.arange(arr.size) * dt_s
    fits = [_refine(t, arr, dt_s, f, half_width_bins) for f in f_bins_hz]

    def wave(fit: dict[str, float]) -> np.ndarray:
        return fit["amp"] * np.cos(2.0 * np.pi * fit["freq_hz"] * t + fit["phase_rad"])

    if len(fits) < 2:
        return fits
    waves = [wave(fit) for fit in fits]
    total = np.sum(waves, axis=0)
    for _ in range(iterations):
        for i, f_bin in enumerate(f_bins_hz):
            others = total - waves[i]
            fits[i] = _refine(t, arr - others, dt_s, f_bin, half_width_bins)
            waves[i] = wave(fits[i])
            total = others + waves[i]
    return fits


def peak_table(
    x: np.ndarray,
    dt_s: float,
    n: int = 5,
    fmin_hz: float | None = None,
    fmax_hz: float | None = None,
) -> list[dict[str, float]]:
    """The ``n`` largest spectral peaks of a record with their bin and true values.

    Each entry: ``bin_freq_hz``, ``bin_amp`` (as read in the rectangular-window spectrum, the
    paper's reading), ``true_freq_hz``, ``true_amp`` (from :func:`refine_peaks`, all peaks
    jointly), ``index``.
    """
    freq, amp = amplitude_spectrum(x, dt_s)
    rows = []
    peaks = spectral_peaks(freq, amp, n=n, exclude_dc=True, fmin_hz=fmin_hz, fmax_hz=fmax_hz)
    trues = refine_peaks(x, dt_s, [p["freq_hz"] for p in peaks])
    for p, true in zip(peaks, trues, strict=True):
        rows.append(
            {
                "bin_freq_hz": p["freq_hz"],
                "bin_amp": p["amp"],
                "true_freq_hz": true["freq_hz"],
                "true_amp": true["amp"],
                "index": p["index"],
            }
        )
    return rows


def amplitude_at(freq_hz: np.ndarray, amp: np.ndarray, f_hz: float) -> tuple[float, float]:
    """Bin nearest to ``f_hz`` and the amplitude read there: ``(bin_freq_hz, amp)``."""
    f = np.asarray(freq_hz, dtype=float)
    k = int(np.argmin(np.abs(f - f_hz)))
    return float(f[k]), float(np.asarray(amp)[k])
