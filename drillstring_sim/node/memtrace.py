"""Memory tracing of a running node, for soak investigations (issue 10).

Set ``DRILLSTRING_SIM_MEMTRACE=<period_s>`` in the environment of ``sim_node`` (or of
``drillstring-sim soak``, which passes its environment on) and the node, from its first line of
code, traces Python allocations with :mod:`tracemalloc` and, every ``period_s`` seconds, writes
one block to stderr (the node's log):

- resident memory (VmRSS), the Python heap traced by tracemalloc, and glibc's ``mallinfo2``
  (bytes in use by ``malloc`` and held from the system: Python objects, numpy buffers and the
  native rclpy / Fast DDS allocations together), so that a growth of RSS can be put on the
  Python heap or on native memory;
- the ``top`` allocation sites (file:line, ``DRILLSTRING_SIM_MEMTRACE_FRAMES`` frames, default
  1) whose traced size grew most since the first report (the baseline, taken after one period:
  choose a period longer than the warm-up).

Tracing costs the node CPU (every Python allocation is recorded, and a snapshot of a few hundred
thousand blocks takes seconds and tens of MiB); it is meant for diagnosis, not for measuring the
real-time factor or the RSS. ``DRILLSTRING_SIM_MEMTRACE_FRAMES=0`` traces nothing and reports
only the cheap totals (RSS, malloc, Python's allocated blocks and gc-tracked objects), which
separate Python's heap from native growth without disturbing the node.
``DRILLSTRING_SIM_MEMTRACE_TRIM=1`` also calls glibc's ``malloc_trim(0)`` after each report and
gives the RSS after it: memory that comes back is free memory malloc held (fragmentation), not
a leak. Without ``DRILLSTRING_SIM_MEMTRACE`` nothing here runs.
"""

from __future__ import annotations

import ctypes
import functools
import gc
import os
import sys
import threading
import time
import tracemalloc
from pathlib import Path
from typing import Any, TextIO

from drillstring_sim.node.allocator import arena_count

ENV_PERIOD = "DRILLSTRING_SIM_MEMTRACE"
ENV_FRAMES = "DRILLSTRING_SIM_MEMTRACE_FRAMES"
ENV_TRIM = "DRILLSTRING_SIM_MEMTRACE_TRIM"
TOP_SITES = 12


class _MallInfo2(ctypes.Structure):
    _fields_ = [
        (name, ctypes.c_size_t)
        for name in (
            "arena",
            "ordblks",
            "smblks",
            "hblks",
            "hblkhd",
            "usmblks",
            "fsmblks",
            "uordblks",
            "fordblks",
            "keepcost",
        )
    ]


@functools.cache
def _mallinfo2() -> Any:
    """glibc's ``mallinfo2`` (2.33 and later), or None."""
    try:
        fn = getattr(ctypes.CDLL(None), "mallinfo2", None)  # the process's own symbols
    except OSError:
        return None
    if fn is not None:
        fn.restype = _MallInfo2
    return fn


def malloc_trim() -> bool:
    """glibc's ``malloc_trim(0)``: give free heap memory back to the system; False elsewhere."""
    try:
        fn = getattr(ctypes.CDLL(None), "malloc_trim", None)
    except OSError:
        return False
    return bool(fn is not None and fn(0) >= 0)


def malloc_bytes() -> tuple[int, int] | None:
    """(bytes in use, bytes held from the system) of glibc's malloc, or None elsewhere."""
    fn = _mallinfo2()
    if fn is None:
        return None
    info = fn()
    return info.uordblks + info.hblkhd, info.arena + info.hblkhd


def rss_self_bytes() -> int:
    """This process's VmRSS (bytes); 0 where /proc is missing."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _mib(n: float) -> str:
    return f"{n / 2**20:.2f} MiB"


class MemTracer:
    """Periodic tracemalloc reports to ``out``; see the module docstring."""

    def __init__(
        self, period_s: float, frames: int = 1, out: TextIO | None = None, trim: bool = False
    ) -> None:
        self.period_s = period_s
        self.frames = frames
        self.trim = trim
        self.out = out if out is not None else sys.stderr
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="memtrace", daemon=True)
        self._t0 = time.monotonic()

    def start(self) -> None:
        """Start tracing and the reporting thread."""
        if self.frames > 0 and not tracemalloc.is_tracing():
            tracemalloc.start(self.frames)
        self._thread.start()

    def stop(self) -> None:
        """Stop the reporting thread (tracing stays on)."""
        self._stop.set()

    def _run(self) -> None:
        baseline: tracemalloc.Snapshot | None = None
        base_line = ""
        filters = [
            tracemalloc.Filter(False, tracemalloc.__file__),
            tracemalloc.Filter(False, __file__),
        ]
        while not self._stop.wait(self.period_s):
            line = self._totals()
            if self.trim:
                malloc_trim()
                line += f"; after malloc_trim RSS {_mib(rss_self_bytes())}"
            if self.frames == 0:
                self._write(f"memtrace: {line}")
                continue
            snap = tracemalloc.take_snapshot().filter_traces(filters)
            if baseline is None:
                baseline, base_line = snap, line
                self._write(f"memtrace baseline: {line}")
                continue
            growth = snap.compare_to(baseline, "traceback" if self.frames > 1 else "lineno")
            lines = [f"memtrace: {line} (baseline: {base_line})"]
            for stat in growth[:TOP_SITES]:
                if stat.size_diff <= 0:
                    break
                where = " <- ".join(
                    f"{Path(f.filename).name}:{f.lineno}" for f in stat.traceback[: self.frames]
                )
                lines.append(
                    f"  {stat.size_diff / 1024:+9.1f} KiB {stat.count_diff:+7d} blocks "
                    f"(now {stat.size / 1024:.1f} KiB)  {where}"
                )
            self._write("\n".join(lines))

    def _totals(self) -> str:
        text = f"t {time.monotonic() - self._t0:.0f} s, RSS {_mib(rss_self_bytes())}"
        if self.frames > 0:
            traced, _peak = tracemalloc.get_traced_memory()
            text += f", python traced {_mib(traced)}"
        m = malloc_bytes()
        if m is not None:
            text += f", malloc in use {_mib(m[0])}, held {_mib(m[1])} in {arena_count()} arena(s)"
        return (
            text + f", python blocks {sys.getallocatedblocks()}, gc objects {len(gc.get_objects())}"
        )

    def _write(self, text: str) -> None:
        try:
            print(text, file=self.out, flush=True)
        except (OSError, ValueError):
            self._stop.set()


def start_from_env() -> MemTracer | None:
    """Start a :class:`MemTracer` when ``DRILLSTRING_SIM_MEMTRACE`` holds a positive period (s);
    a bad value is reported in one line and ignored."""
    raw = os.environ.get(ENV_PERIOD, "").strip()
    if not raw:
        return None
    try:
        period = float(raw)
        frames = int(os.environ.get(ENV_FRAMES, "1") or 1)
        if not (period > 0.0 and period < float("inf")) or not 0 <= frames <= 50:
            raise ValueError
    except ValueError:
        print(
            f"memtrace: ignoring {ENV_PERIOD}={raw!r} / {ENV_FRAMES}: need a period > 0 s and "
            "0..50 frames",
            file=sys.stderr,
        )
        return None
    tracer = MemTracer(period, frames, trim=os.environ.get(ENV_TRIM, "") not in ("", "0"))
    tracer.start()
    return tracer
