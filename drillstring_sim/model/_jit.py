"""Optional numba compilation, and where the compiled kernels are cached.

The model runs with or without numba. With numba (the default when it is installed) the hot
kernels are compiled; with ``DRILLSTRING_SIM_NO_NUMBA=1`` or without numba the same Python
functions run interpreted, which gives identical answers and is used to test the compiled path.

Compiled code is cached on disk (``cache=True``): the first start after an install or an upgrade
compiles every kernel (several seconds), later starts load them (a fraction of a second). numba
caches next to the sources (``__pycache__`` in the installed package); where that folder is not
writable (a system or shared install) and ``NUMBA_CACHE_DIR`` is not set, the cache goes to
``$XDG_CACHE_HOME/drillstring_sim/numba`` (default ``~/.cache/...``). :func:`compile_notice`
tells, before the model is built, whether compilation is about to happen;
``drillstring-sim compile`` does it at install time.

numba keys a kernel's cache by the content of the kernel's own source file only, while the
compiled code inlines the kernels it calls from other files; and cache files survive a
``pip install --upgrade`` (they are not in the wheel's RECORD). So a kernel whose file did not
change would load code with an old callee inlined (after an upgrade that changed only
banded.py, the cached residual diverged in its first step). :func:`purge_stale_cache` therefore
records a digest of every model source beside the cache and, when it differs, removes the
model's cache files once before any kernel is loaded.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

try:  # pragma: no cover - exercised by the environment, not by a test branch
    if os.environ.get("DRILLSTRING_SIM_NO_NUMBA", "") not in ("", "0"):
        raise ImportError("disabled by DRILLSTRING_SIM_NO_NUMBA")
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False

MODEL_DIR = Path(__file__).resolve().parent
# every compiled kernel, in the order its module defined it (for compile_notice)
KERNELS: list[Any] = []


def fallback_cache_dir() -> Path:
    """The per-user cache folder used when the installed package is read-only."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "drillstring_sim" / "numba"


def _in_tree_writable() -> bool:
    cache = MODEL_DIR / "__pycache__"
    return os.access(cache if cache.is_dir() else MODEL_DIR, os.W_OK)


# Before the first njit below: numba picks a function's cache folder when it is decorated.
if HAVE_NUMBA and not os.environ.get("NUMBA_CACHE_DIR") and not _in_tree_writable():
    numba.config.CACHE_DIR = str(fallback_cache_dir())


def cache_dir() -> str:
    """Where the compiled kernels are cached (NUMBA_CACHE_DIR / fallback, or in the package)."""
    if HAVE_NUMBA and numba.config.CACHE_DIR:
        return str(numba.config.CACHE_DIR)
    return str(MODEL_DIR / "__pycache__")


DIGEST_FILENAME = "drillstring_sim_kernels.sha256"


def sources_digest() -> str:
    """sha256 of every model source file (name and content) and of the numba version."""
    h = hashlib.sha256(str(getattr(numba, "__version__", "")).encode())
    for path in sorted(MODEL_DIR.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _model_cache_files(root: Path) -> list[Path]:
    """The model's numba cache files under ``root``: in the package's ``__pycache__``, or in the
    folder under NUMBA_CACHE_DIR that numba mirrors the package path into."""
    if not root.is_dir():
        return []
    modules = {p.stem for p in MODEL_DIR.glob("*.py")}
    files = []
    for pattern in ("*.nbi", "*.nbc"):
        for f in root.rglob(pattern):
            in_model = f.parent == root or "drillstring_sim" in f.parent.parts
            if in_model and f.name.split(".", 1)[0] in modules:
                files.append(f)
    return files


def purge_stale_cache(root: Path | None = None) -> int:
    """Remove the model's numba cache files under ``root`` (default :func:`cache_dir`) when the
    model sources differ from those recorded in its digest file (see the module docstring);
    returns how many were removed. Failures to read or write (a read-only install) leave the
    cache as it is."""
    if not HAVE_NUMBA:
        return 0
    root = Path(cache_dir()) if root is None else root
    stamp = root / DIGEST_FILENAME
    removed = 0
    try:
        digest = sources_digest()
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return 0
        for f in _model_cache_files(root):
            f.unlink(missing_ok=True)
            removed += 1
        root.mkdir(parents=True, exist_ok=True)
        tmp = root / f".{DIGEST_FILENAME}.{os.getpid()}"
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)
    except OSError:
        pass
    return removed


# Before any kernel is called (every model module imports this one first).
purge_stale_cache()


def package_dir() -> str:
    """The folder of the installed drillstring_sim package."""
    return str(MODEL_DIR.parent)


def njit(func: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.njit(cache=True, nogil=True)`` when numba is available, else identity."""
    if HAVE_NUMBA:
        kernel = numba.njit(cache=True, nogil=True)(func)
        KERNELS.append(kernel)
        return kernel
    return func


def uncached_kernels() -> list[str]:
    """Names of the kernels (of the modules imported so far) that have no valid cached code:
    their first call compiles them. A kernel whose cache cannot be inspected is not listed."""
    names = []
    for kernel in KERNELS:
        try:
            index = kernel._cache._cache_file._load_index()  # {} when missing or stale
        except Exception:  # numba internals differ: do not guess
            continue
        if not index:
            names.append(kernel.py_func.__qualname__)
    return names


# What a cold compile of the default case costs, for the notice: CPU seconds of
# `drillstring-sim compile` on the project's 2-core machine (issue 22: 29 s for the 46 kernels
# of 4392383 at a load of 1.6; 36-48 s for the 52 kernels with the drilling of issue 19 at loads
# of 6-18, CPU time grows somewhat with the load); wall time is that or more on a busy machine.
COLD_COMPILE_CPU_S = (25, 50)


def compile_notice() -> str | None:
    """A log line announcing compilation when kernels are not cached yet, else None."""
    cold = uncached_kernels()
    if not cold:
        return None
    low, high = COLD_COMPILE_CPU_S
    return (
        f"compiling {len(cold)} model kernels with numba: the first start after an install or "
        f"an upgrade, once, {low}-{high} s on an idle 2-core machine (longer on a busy one; "
        f"progress below); cache in {cache_dir()}. `drillstring-sim compile` (run by `make "
        "venv`) does this at install time"
    )


class CompileProgress:
    """While in use (``with CompileProgress(report): ...``), counts the model's kernels as numba
    compiles them and calls ``report(done, total, seconds)`` at most every ``every_s`` seconds
    (and once at the end when anything was compiled). ``total``: the kernels not cached when
    it started (a kernel compiled for several array layouts counts once)."""

    def __init__(self, report: Callable[[int, int, float], None], every_s: float = 5.0) -> None:
        import time

        self._report = report
        self._every_s = float(every_s)
        self._clock = time.monotonic
        self._ours = {id(k) for k in KERNELS}
        self.total = len(uncached_kernels())
        self.done: set[int] = set()
        self._t0 = self._last = 0.0
        self._listener: Any = None

    def __enter__(self) -> CompileProgress:
        self._t0 = self._last = self._clock()
        if not HAVE_NUMBA or self.total == 0:
            return self
        from numba.core import event

        progress = self

        class _Listener(event.Listener):
            def on_start(self, ev: Any) -> None:
                pass

            def on_end(self, ev: Any) -> None:
                progress._compiled(ev.data.get("dispatcher"))

        self._listener = _Listener()
        event.register("numba:compile", self._listener)
        return self

    def _compiled(self, dispatcher: Any) -> None:
        if id(dispatcher) not in self._ours:
            return
        self.done.add(id(dispatcher))
        now = self._clock()
        if now - self._last >= self._every_s:
            self._last = now
            self._report(len(self.done), max(self.total, len(self.done)), now - self._t0)

    def __exit__(self, *exc: object) -> None:
        if self._listener is not None:
            from numba.core import event

            event.unregister("numba:compile", self._listener)
            self._listener = None
            if self.done:
                n = len(self.done)
                self._report(n, max(self.total, n), self._clock() - self._t0)
