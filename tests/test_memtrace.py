"""node/memtrace.py: the soak's memory diagnosis (DRILLSTRING_SIM_MEMTRACE)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

from drillstring_sim.node import memtrace

# A process that grows one list of 100 kB buffers for ~1.5 s under the tracer.
_GROWER = textwrap.dedent(
    """
    import time
    from drillstring_sim.node import memtrace
    tracer = memtrace.start_from_env()
    print("tracer", tracer is not None, flush=True)
    kept = []
    t_end = time.monotonic() + 1.5
    while time.monotonic() < t_end:
        kept.append(bytearray(100_000))
        time.sleep(0.02)
    """
)


def _run(env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", _GROWER],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_memtrace_names_the_growing_line() -> None:
    r = _run({memtrace.ENV_PERIOD: "0.4", memtrace.ENV_FRAMES: "1"})
    assert r.returncode == 0, r.stderr
    assert "tracer True" in r.stdout
    assert "memtrace baseline: " in r.stderr
    reports = [block for block in r.stderr.split("memtrace: ")[1:]]
    assert reports, r.stderr
    # the first growth site of a later report is the line appending the buffers
    line = 1 + _GROWER.splitlines().index("    kept.append(bytearray(100_000))")
    top = reports[-1].splitlines()[1]
    assert f"<string>:{line}" in top and "KiB" in top, r.stderr
    assert "malloc in use" in reports[-1] and "python traced" in reports[-1]


def test_memtrace_light_mode_and_trim() -> None:
    r = _run({memtrace.ENV_PERIOD: "0.4", memtrace.ENV_FRAMES: "0", memtrace.ENV_TRIM: "1"})
    assert r.returncode == 0, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.startswith("memtrace: ")]
    assert len(lines) >= 2, r.stderr
    assert all("python traced" not in x for x in lines)  # nothing traced
    assert all("gc objects" in x and "after malloc_trim RSS" in x for x in lines)


def test_memtrace_off_and_bad_values() -> None:
    r = _run({memtrace.ENV_PERIOD: ""})
    assert "tracer False" in r.stdout and r.stderr == ""
    for env in (
        {memtrace.ENV_PERIOD: "soon"},
        {memtrace.ENV_PERIOD: "1", memtrace.ENV_FRAMES: "99"},
    ):
        r = _run(env)
        assert r.returncode == 0 and "tracer False" in r.stdout
        assert r.stderr.count("\n") == 1 and "memtrace: ignoring" in r.stderr
