"""``drillstring-sim compile``: compile and cache the model's kernels now (after an install).

The first start of the node or of an offline run after an install or an upgrade otherwise
compiles them itself (several seconds; see drillstring_sim/model/_jit.py). Run it as the last
install step, e.g. ``pip install drillstring_sim && drillstring-sim compile``.
"""

from __future__ import annotations

import argparse
import sys
import time

# A coarse mesh builds quickly; the kernels' signatures do not depend on the mesh size.
WARM_UP_OVERRIDES = ("numerics.element_length_m=100",)
WARM_UP_PERIODS = 3


def compile_kernels() -> dict[str, object]:
    """Build a small model and step it (compiling what is not cached); what was done."""
    from drillstring_sim import config
    from drillstring_sim.model import Simulator, _jit

    t0 = time.monotonic()
    cold = _jit.uncached_kernels()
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


def _run(args: argparse.Namespace) -> int:
    res = compile_kernels()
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
