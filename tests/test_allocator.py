"""node/allocator.py: sim_node caps glibc's malloc arenas before its threads start."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from drillstring_sim.node import allocator

# Eight threads allocating at once: glibc gives them up to 8 x cores arenas unless capped.
_THREADS = textwrap.dedent(
    """
    import sys, threading
    from drillstring_sim.node import allocator
    if sys.argv[1] == "cap":
        print("set", allocator.limit_arenas())
    go = threading.Barrier(8)
    def work():
        go.wait()
        keep = [bytearray(2000) for _ in range(20000)]
        del keep[::2]
    threads = [threading.Thread(target=work) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print("arenas", allocator.arena_count())
    """
)


# the malloc settings of the environment, which the tests replace with their own
_MALLOC_ENV = (allocator.ENV_ARENA_MAX, allocator.ENV_MMAP_THRESHOLD, "GLIBC_TUNABLES")


# what the child keeps of this process's environment: nothing else. In a worker of the
# parallel suite (pytest -n 2) that had run other test files first, the plain case mapped the
# 300 KiB block in three tries of three with the whole environment passed on, and never alone
_KEPT_ENV = ("PATH", "HOME", "LANG", "TMPDIR", "PYTHONPATH")


def _run(code: str, *argv: str, **env: str) -> str:
    """stdout of ``python -c code argv`` in a clean environment (no malloc settings, nothing
    that earlier tests of the process set), with ``env``."""
    environ = {k: os.environ[k] for k in _KEPT_ENV if k in os.environ}
    assert not set(environ) & set(_MALLOC_ENV)
    r = subprocess.run(
        [sys.executable, "-c", code, *argv],
        env={**environ, **env},
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return r.stdout


def _arenas(mode: str, **env: str) -> tuple[str, int]:
    out = _run(_THREADS, mode, **env)
    return out, int(out.split("arenas ")[1])


@pytest.mark.skipif(allocator.arena_count() is None, reason="not glibc")
def test_limit_arenas() -> None:
    out, capped = _arenas("cap")
    assert "set True" in out and 1 <= capped <= allocator.ARENA_MAX
    out, chosen = _arenas("cap", MALLOC_ARENA_MAX="3")  # the environment's choice wins
    assert "set False" in out and chosen <= 3
    with pytest.raises(ValueError, match="arena count"):
        allocator.limit_arenas(0)


# sim_node's entry point with the node replaced by the same eight threads.
_LAUNCH = textwrap.dedent(
    """
    import sys, threading
    from drillstring_sim.node import allocator, launch, startup

    def node_main(args):
        go = threading.Barrier(8)
        def work():
            go.wait()
            keep = [bytearray(2000) for _ in range(20000)]
            del keep[::2]
        threads = [threading.Thread(target=work) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        print("arenas", allocator.arena_count())
        return 0

    startup.main = node_main
    sys.exit(launch.main([]))
    """
)


@pytest.mark.skipif(allocator.arena_count() is None, reason="not glibc")
def test_launch_caps_arenas_first() -> None:
    """sim_node's entry point caps the arenas before the node (and its threads) starts."""
    environ = {k: v for k, v in os.environ.items() if k != allocator.ENV_ARENA_MAX}
    r = subprocess.run(
        [sys.executable, "-c", _LAUNCH],
        env=environ,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    assert 1 <= int(r.stdout.split("arenas ")[1]) <= allocator.ARENA_MAX, r.stdout


# A freed mapped block raises glibc's dynamic mmap threshold to its size; fixed, it stays.
_THRESHOLD = textwrap.dedent(
    """
    import sys
    from drillstring_sim.node import allocator
    from drillstring_sim.node.memtrace import _mallinfo2
    if sys.argv[1] == "fix":
        print("set", allocator.fix_mmap_threshold())
    big = bytearray(4 << 20)  # mapped on its own
    del big  # freed: the dynamic threshold rises to 4 MiB
    before = _mallinfo2()().hblks
    mid = bytearray(300 * 1024)
    print("mapped", _mallinfo2()().hblks - before)
    """
)


def _mapped(mode: str, **env: str) -> tuple[str, int]:
    out = _run(_THRESHOLD, mode, **env)
    return out, int(out.split("mapped ")[1])


@pytest.mark.skipif(allocator.arena_count() is None, reason="not glibc")
def test_fixed_mmap_threshold_keeps_large_buffers_off_the_heap() -> None:
    """Without the fix a 300 KiB buffer after a freed 4 MiB one comes from the heap (where it
    leaves a hole when freed); fixed, it is mapped on its own."""
    out, dynamic = _mapped("plain")
    assert dynamic == 0, out
    out, fixed = _mapped("fix")
    assert "set True" in out and fixed == 1, out
    out, chosen = _mapped("fix", MALLOC_MMAP_THRESHOLD_="8388608")  # the environment wins
    assert "set False" in out and chosen == 0, out
    with pytest.raises(ValueError, match="mmap threshold"):
        allocator.fix_mmap_threshold(0)


def test_configure_sets_both() -> None:
    out = _run("from drillstring_sim.node import allocator; print(allocator.configure())")
    expected = allocator.arena_count() is not None  # glibc
    assert f"'arena_max': {expected}, 'mmap_threshold': {expected}" in out, out
