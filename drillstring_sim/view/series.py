"""Strip-chart series decimated for display (no ROS, no web library).

The node publishes at 100 Hz or 1 kHz; a browser draws a 60 s or a 10 min window in a few
hundred pixels. Samples are folded into fixed time buckets (0.1 s for the 60 s window, 1 s for
10 min: 600 buckets each) holding count, sum, min, max and the last value, so that a chart can
draw the mean as a line and the min-max as a band: a stick-slip spike shorter than a bucket is
still seen at its true height, which plain sub-sampling would miss. Window statistics (stick
fraction, stick-slip severity) come from the same buckets and are exact: the max of the bucket
maxima is the max of the samples, the count-weighted mean of the bucket means their mean.

:class:`StripBuffer` folds a live stream sample by sample; :func:`decimate` does the same to
whole arrays (a recording), with the same bucket edges, so a bag played back and the live
stream it recorded draw the same points.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

SHORT_WINDOW_S = 60.0
LONG_WINDOW_S = 600.0
SHORT_BUCKET_S = 0.1
LONG_BUCKET_S = 1.0
# A sample this close (in buckets) below an edge belongs to the bucket the edge starts: 0.3 s /
# 0.1 s is 2.9999999999999996 in floating point, and a sample stamped on the edge must fall in
# the same bucket whichever way its time was computed.
EDGE_EPS = 1e-9


def bucket_index(t_s: float, bucket_s: float) -> int:
    """The bucket of a time: floor(t / width), edges robust to rounding (EDGE_EPS)."""
    return math.floor(t_s / bucket_s + EDGE_EPS)


@dataclass
class Bucket:
    """Samples of one time bucket ``[index * width, (index + 1) * width)`` (t in s)."""

    index: int
    n: int
    total: float
    lo: float
    hi: float
    last: float

    @property
    def mean(self) -> float:
        return self.total / self.n if self.n else math.nan


class StripBuffer:
    """The last ``capacity`` buckets of width ``bucket_s`` of one signal, filled sample by sample.

    Times must not decrease (a sample older than the open bucket is dropped and counted in
    ``dropped``); a non-finite value is counted in ``non_finite`` and not folded in, so a NaN
    published by mistake neither hides a bucket nor poisons its mean. Closed buckets are numbered
    (``Bucket.index`` = floor(t / bucket_s)); :meth:`closed_since` hands a display the buckets it
    has not drawn yet.
    """

    def __init__(self, bucket_s: float, capacity: int) -> None:
        if not bucket_s > 0:
            raise ValueError(f"bucket_s must be > 0, got {bucket_s!r}")
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity!r}")
        self.bucket_s = float(bucket_s)
        self.closed: deque[Bucket] = deque(maxlen=int(capacity))
        self.open: Bucket | None = None
        self.dropped = 0
        self.non_finite = 0

    def add(self, t_s: float, value: float) -> None:
        """Fold one sample in."""
        if not math.isfinite(value):
            self.non_finite += 1
            return
        k = bucket_index(t_s, self.bucket_s)
        b = self.open
        if b is not None and k < b.index:
            self.dropped += 1
            return
        if b is None or k > b.index:
            if b is not None:
                self.closed.append(b)
            self.open = Bucket(k, 1, value, value, value, value)
            return
        b.n += 1
        b.total += value
        b.lo = min(b.lo, value)
        b.hi = max(b.hi, value)
        b.last = value

    def clear(self) -> None:
        """Forget every sample (a new recording, a new time origin)."""
        self.closed.clear()
        self.open = None

    def closed_since(self, index: int | None) -> list[Bucket]:
        """Closed buckets with an index above ``index`` (None: all), oldest first."""
        if index is None:
            return list(self.closed)
        out: list[Bucket] = []
        for b in reversed(self.closed):
            if b.index <= index:
                break
            out.append(b)
        out.reverse()
        return out

    def buckets_from(self, t_from_s: float) -> list[Bucket]:
        """Closed buckets and the open one whose start is at or after ``t_from_s``."""
        k0 = bucket_index(t_from_s, self.bucket_s)
        out = [b for b in self.closed if b.index >= k0]
        if self.open is not None and self.open.index >= k0:
            out.append(self.open)
        return out


def bucket_centres(indexes: np.ndarray, bucket_s: float) -> np.ndarray:
    """Display time of buckets: their centres (s)."""
    return (np.asarray(indexes, dtype=float) + 0.5) * bucket_s


@dataclass(frozen=True)
class Decimated:
    """Buckets of a series as arrays: centre time (s), count, mean, min, max."""

    t_s: np.ndarray
    n: np.ndarray
    mean: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def empty(cls) -> Decimated:
        z = np.zeros(0)
        return cls(z, np.zeros(0, dtype=np.int64), z, z, z)

    @classmethod
    def from_buckets(cls, buckets: list[Bucket], bucket_s: float) -> Decimated:
        if not buckets:
            return cls.empty()
        idx = np.array([b.index for b in buckets], dtype=np.int64)
        return cls(
            bucket_centres(idx, bucket_s),
            np.array([b.n for b in buckets], dtype=np.int64),
            np.array([b.mean for b in buckets]),
            np.array([b.lo for b in buckets]),
            np.array([b.hi for b in buckets]),
        )


def decimate(t_s: np.ndarray, x: np.ndarray, bucket_s: float) -> Decimated:
    """Fold whole arrays into buckets (as :class:`StripBuffer` would, non-finite values left
    out); ``t_s`` non-decreasing."""
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(x, dtype=float)
    if t.shape != v.shape:
        raise ValueError(f"t_s and x differ in shape: {t.shape} and {v.shape}")
    ok = np.isfinite(v) & np.isfinite(t)
    t, v = t[ok], v[ok]
    if t.size == 0:
        return Decimated.empty()
    if np.any(np.diff(t) < 0):
        raise ValueError("t_s must not decrease")
    k = np.floor(t / bucket_s + EDGE_EPS).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    n = np.diff(np.r_[starts, k.size])
    return Decimated(
        bucket_centres(k[starts], bucket_s),
        n,
        np.add.reduceat(v, starts) / n,
        np.minimum.reduceat(v, starts),
        np.maximum.reduceat(v, starts),
    )


@dataclass(frozen=True)
class WindowStats:
    """Statistics of one signal over a window: samples, mean, min, max."""

    n: int
    mean: float
    lo: float
    hi: float


def window_stats(buckets: list[Bucket] | Decimated) -> WindowStats:
    """Exact count, mean, min and max of the samples folded into ``buckets``."""
    if isinstance(buckets, Decimated):
        n_arr, mean, lo, hi = buckets.n, buckets.mean, buckets.lo, buckets.hi
    else:
        n_arr = np.array([b.n for b in buckets], dtype=np.int64)
        mean = np.array([b.mean for b in buckets])
        lo = np.array([b.lo for b in buckets])
        hi = np.array([b.hi for b in buckets])
    n = int(n_arr.sum())
    if n == 0:
        return WindowStats(0, math.nan, math.nan, math.nan)
    return WindowStats(n, float(np.sum(mean * n_arr) / n), float(np.min(lo)), float(np.max(hi)))


def stick_slip_severity(speed: WindowStats) -> float:
    """Stick-slip severity ``(max - min) / (2 mean)`` of the bit speed over a window: the
    definition of ``drillstring-sim analyze`` (analysis.metrics.severity), from the window's
    exact min, max and mean. NaN without samples or at zero mean speed."""
    if speed.n == 0 or speed.mean == 0.0:
        return math.nan
    return (speed.hi - speed.lo) / (2.0 * speed.mean)
