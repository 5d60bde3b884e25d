"""Optional numba compilation.

The model runs with or without numba. With numba (the default when it is installed) the hot
kernels are compiled; with ``DRILLSTRING_SIM_NO_NUMBA=1`` or without numba the same Python
functions run interpreted, which gives identical answers and is used to test the compiled path.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

try:  # pragma: no cover - exercised by the environment, not by a test branch
    if os.environ.get("DRILLSTRING_SIM_NO_NUMBA", "") not in ("", "0"):
        raise ImportError("disabled by DRILLSTRING_SIM_NO_NUMBA")
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False


def njit(func: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.njit(cache=True, fastmath=False)`` when numba is available, else identity."""
    if HAVE_NUMBA:
        return numba.njit(cache=True, nogil=True)(func)
    return func
