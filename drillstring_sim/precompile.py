"""``drillstring-sim compile``: compile and cache the model's kernels now (after an install).

The first start of the node or of an offline run after an install or an upgrade otherwise
compiles them itself (several seconds; see drillstring_sim/model/_jit.py). Run it as the last
install step, e.g. ``pip install drillstring_sim && drillstring-sim compile``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import TextIO

# A coarse mesh builds quickly; the kernels' signatures do not depend on the mesh size.
WARM_UP_OVERRIDES = ("numerics.element_length_m=100",)
WARM_UP_PERIODS = 3


def compile_kernels(
    report: Callable[[int, int, float], None] | None = None, every_s: float = 2.0
) -> dict[str, object]:
    """Build a small model and step it (compiling what is not cached); what was done.
    ``report(done, total, seconds)``: progress, at most every ``every_s`` seconds."""
    from drillstring_sim import config
    from drillstring_sim.model import Simulator, _jit

    t0 = time.monotonic()
    cold = _jit.uncached_kernels()
    with _jit.CompileProgress(report or (lambda *_: None), every_s):
        sim = Simulator(config.load_config(None, list(WARM_UP_OVERRIDES)))
        for _ in range(WARM_UP_PERIODS):
            sim.advance(None)
    return {
        "numba": _jit.HAVE_NUMBA,
        "compiled": len(cold),
        "kernels": len(_jit.KERNELS),
        "still_uncached": _jit.uncached_kernels(),
        "cache_dir": _jit.cache_dir(),
        "seconds": time.monotonic() - t0,
    }


def _progress_printer(stream: TextIO) -> Callable[[int, int, float], None]:
    """One progress line: redrawn in place on a terminal, a line per report elsewhere (make)."""
    tty = stream.isatty()

    def report(done: int, total: int, seconds: float) -> None:
        text = f"compiling the model's kernels: {done} of {total} ({seconds:.0f} s)"
        stream.write(("\r" + text) if tty else text + "\n")
        stream.flush()

    return report


def _run(args: argparse.Namespace) -> int:
    from drillstring_sim.model import _jit

    cold = len(_jit.uncached_kernels())
    if cold:
        low, high = _jit.COLD_COMPILE_CPU_S
        print(
            f"compiling {cold} model kernels with numba, once ({low}-{high} s on an idle "
            "2-core machine; the node and offline runs then start from the cache)",
            flush=True,
        )
    res = compile_kernels(_progress_printer(sys.stdout))
    if cold and sys.stdout.isatty():
        print()
    if not res["numba"]:
        print("numba is not available (or DRILLSTRING_SIM_NO_NUMBA is set): nothing to compile")
        return 0
    print(
        f"{res['kernels']} kernels ready ({res['compiled']} compiled now) in "
        f"{res['seconds']:.1f} s; cache: {res['cache_dir']}"
    )
    if res["still_uncached"]:
        print(
            "warning: not cached (is the cache folder writable?): "
            + ", ".join(map(str, res["still_uncached"])),
            file=sys.stderr,
        )
        return 1
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``compile`` to the ``drillstring-sim`` parser."""
    p = subparsers.add_parser(
        "compile",
        help="compile and cache the model's numba kernels (run once after an install)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.set_defaults(func=_run)
