"""glibc ``malloc`` settings for the long-running node (issue 10, soak).

The node's memory in use is flat over a soak (Python objects, numpy buffers, rclpy and Fast DDS
allocations: see docs/soak.md), but with glibc's default of up to eight malloc arenas per core
the memory *held* by malloc, free but fragmented across the arenas of the stepping, executor
and DDS threads, kept growing for several minutes and with it the resident size.
:func:`limit_arenas` caps the arenas (``mallopt(M_ARENA_MAX)``), as ``MALLOC_ARENA_MAX=2`` in
the environment would: the threads then share two arenas and reuse each other's free memory.

It must run before the threads are started (arenas already made stay): ``sim_node``'s entry
point (:mod:`.launch`) calls it first. A ``MALLOC_ARENA_MAX`` set in the environment wins; on a
C library without ``mallopt`` (musl, macOS) nothing is done.

With the arenas capped, the memory held still grew by about 2 MiB over the first minutes of a
session, and the resident size with it, while the memory in use stayed flat: glibc's *dynamic*
mmap threshold. A block of 128 KiB or more is first mapped on its own, but freeing it raises
the threshold to its size, so that from then on buffers of that size (such as the recorder's
chunk buffers: a second of messages, several hundred KiB, built, compressed and freed once a
second) come from the heap, where the small long-lived allocations made in between pin the
space they leave; the heap grows until that settles. :func:`fix_mmap_threshold` sets the
threshold (``mallopt(M_MMAP_THRESHOLD)``, 128 KiB, glibc's initial value), which keeps it
there: such buffers are mapped and unmapped whole and leave no holes (issue 10; docs/soak.md).
``MALLOC_MMAP_THRESHOLD_`` or a ``glibc.malloc.mmap_threshold`` tunable in the environment
wins.
"""

from __future__ import annotations

import ctypes
import os
from typing import Any

ARENA_MAX = 2
ENV_ARENA_MAX = "MALLOC_ARENA_MAX"
_M_ARENA_MAX = -8  # glibc malloc.h
MMAP_THRESHOLD_BYTES = 128 * 1024  # glibc's initial (and documented default) threshold
ENV_MMAP_THRESHOLD = "MALLOC_MMAP_THRESHOLD_"
_M_MMAP_THRESHOLD = -3  # glibc malloc.h


def _mallopt() -> Any:
    try:
        fn = getattr(ctypes.CDLL(None), "mallopt", None)
    except OSError:
        return None
    if fn is not None:
        fn.argtypes = (ctypes.c_int, ctypes.c_int)
        fn.restype = ctypes.c_int
    return fn


def configure() -> dict[str, bool]:
    """What ``sim_node`` sets first (before any thread): the arena cap and the fixed mmap
    threshold; returns which of them were set here."""
    return {"arena_max": limit_arenas(), "mmap_threshold": fix_mmap_threshold()}


def fix_mmap_threshold(n_bytes: int = MMAP_THRESHOLD_BYTES) -> bool:
    """Fix glibc's mmap threshold at ``n_bytes`` (no dynamic raise; see the module docstring);
    True when set here, False when the environment already chose or there is no ``mallopt``."""
    if n_bytes < 1:
        raise ValueError(f"mmap threshold must be >= 1 byte, got {n_bytes}")
    if os.environ.get(ENV_MMAP_THRESHOLD, "").strip() or "mmap_threshold" in os.environ.get(
        "GLIBC_TUNABLES", ""
    ):
        return False
    mallopt = _mallopt()
    if mallopt is None:
        return False
    return mallopt(_M_MMAP_THRESHOLD, n_bytes) == 1


def limit_arenas(n: int = ARENA_MAX) -> bool:
    """Cap glibc's malloc arenas at ``n`` (>= 1); True when set here, False when the
    environment already chose or the C library has no ``mallopt``."""
    if n < 1:
        raise ValueError(f"arena count must be >= 1, got {n}")
    if os.environ.get(ENV_ARENA_MAX, "").strip():
        return False
    mallopt = _mallopt()
    if mallopt is None:
        return False
    return mallopt(_M_ARENA_MAX, n) == 1


def arena_count() -> int | None:
    """Number of malloc arenas (heaps) this process has, from glibc's ``malloc_info``; None
    where it is missing."""
    try:
        libc = ctypes.CDLL(None)
        malloc_info = libc.malloc_info
        open_memstream, fclose, free = libc.open_memstream, libc.fclose, libc.free
    except (OSError, AttributeError):
        return None
    buf, size = ctypes.c_void_p(), ctypes.c_size_t()
    open_memstream.restype = ctypes.c_void_p
    open_memstream.argtypes = (ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_size_t))
    malloc_info.argtypes = (ctypes.c_int, ctypes.c_void_p)
    fclose.argtypes = (ctypes.c_void_p,)
    free.argtypes = (ctypes.c_void_p,)
    stream = open_memstream(ctypes.byref(buf), ctypes.byref(size))
    if not stream:
        return None
    try:
        malloc_info(0, stream)
    finally:
        fclose(stream)
    try:
        text = ctypes.string_at(buf, size.value).decode("ascii", "replace")
    finally:
        free(buf)
    return text.count("<heap nr=")
