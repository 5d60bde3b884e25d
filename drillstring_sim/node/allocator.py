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
"""

from __future__ import annotations

import ctypes
import os

ARENA_MAX = 2
ENV_ARENA_MAX = "MALLOC_ARENA_MAX"
_M_ARENA_MAX = -8  # glibc malloc.h


def limit_arenas(n: int = ARENA_MAX) -> bool:
    """Cap glibc's malloc arenas at ``n`` (>= 1); True when set here, False when the
    environment already chose or the C library has no ``mallopt``."""
    if n < 1:
        raise ValueError(f"arena count must be >= 1, got {n}")
    if os.environ.get(ENV_ARENA_MAX, "").strip():
        return False
    try:
        mallopt = getattr(ctypes.CDLL(None), "mallopt", None)
    except OSError:
        return False
    if mallopt is None:
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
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
