"""The reference controller nodes (softtorque, AHC, the auto-driller) stop cleanly on SIGINT
and SIGTERM at any moment (issue 24).

Before, rclpy's own signal handlers shut the context down under whatever the node was doing: a
SIGTERM during ``hil`` left "publisher's context is invalid" (a sample being answered) or
"rcl node's context is invalid" (the node being built) tracebacks in softtorque_node.log, and
one before rclpy started killed the process (exit -15). Here signals land at start-up and while
the controllers answer a fast-mode simulator's 1 kHz samples.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

# a drawworks: the auto-driller's plant (without one it refuses the configuration, exit 2)
COARSE = "overrides:=['numerics.element_length_m=50', 'drawworks.enabled=true']"
START_TIMEOUT_S = 120.0
# when each controller is signalled: (what it has done by then, seconds after that). "rclpy":
# its process has mapped rclpy's extension, i.e. the program's own code runs (a signal before
# that, in the interpreter's start-up, ends any Python program as Python does); "waiting": it
# logged that it waits for /sim/config; "tuned": it has its law and answers the samples.
MOMENTS = (
    ("rclpy", 0.0),
    ("rclpy", 0.15),
    ("rclpy", 0.4),
    ("waiting", 0.0),
    ("tuned", 0.0),
    ("tuned", 0.5),
    ("tuned", 1.5),
    ("tuned", 3.0),
)

KINDS = ("softtorque_node", "ahc_node", "autodriller_node")
PROGRAMS = {
    "softtorque_node": ["-m", "drillstring_sim.node.controllers", "softtorque_node"],
    "ahc_node": ["-m", "drillstring_sim.node.controllers", "ahc_node"],
    "autodriller_node": ["-m", "drillstring_sim.node.autodriller_node"],
}


def _reached(proc: subprocess.Popen, log: Path, what: str) -> bool:
    if what == "rclpy":
        try:
            return "_rclpy_pybind11" in Path(f"/proc/{proc.pid}/maps").read_text()
        except OSError:
            return False
    text = log.read_text(errors="replace")
    return ("waiting for /sim/config" if what == "waiting" else "tuned from /sim/config") in text


def test_controllers_stop_cleanly_on_sigint_and_sigterm_at_any_moment(
    start_node: Any, ros_env: dict[str, str], tmp_path: Path
) -> None:
    sim = start_node("-p", COARSE, "-p", "record:=false", "-p", "clock_mode:=fast")
    deadline = time.monotonic() + START_TIMEOUT_S
    while "active: stepping" not in sim.output():
        assert sim.proc.poll() is None and time.monotonic() < deadline, sim.output()
        time.sleep(0.1)
    procs = []
    for k, (what, after) in enumerate(MOMENTS):
        kind = KINDS[k % len(KINDS)]
        path = tmp_path / f"controller_{k}.log"
        log = path.open("wb")
        proc = subprocess.Popen(
            [sys.executable, *PROGRAMS[kind], "--ros-args", "-r", f"__node:={kind}_{k}"],
            env=ros_env,
            cwd=tmp_path,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        sig = signal.SIGTERM if k % 2 else signal.SIGINT  # each kind gets both
        procs.append([proc, log, path, what, after, sig, None])  # None: when it got there
    try:
        deadline = time.monotonic() + 90.0
        while any(p[5] is not None for p in procs) and time.monotonic() < deadline:
            now = time.monotonic()
            for p in procs:
                proc, _, path, what, after, sig, reached = p
                if sig is None:
                    continue
                if reached is None and _reached(proc, path, what):
                    p[6] = reached = now
                if reached is not None and now >= reached + after:
                    proc.send_signal(sig)
                    p[5] = None
            time.sleep(0.01)
        assert all(p[5] is None for p in procs), "a controller never reached its moment"
        codes = [p[0].wait(30) for p in procs]
    finally:
        for proc, log, *_ in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
            log.close()
    logs = [p[2].read_text(errors="replace") for p in procs]
    assert sim.proc.poll() is None, sim.output()
    assert sim.stop() == 0
    for k, (code, text) in enumerate(zip(codes, logs, strict=True)):
        assert code == 0 and "Traceback" not in text, (k, MOMENTS[k], code, text[-3000:])


# A module named ``yaml`` first on the path: it loads the real one, then signals its own
# process, i.e. the signal lands while the program imports its first third-party module.
_SIGNAL_AT_IMPORT = """
import os, signal, sys
here = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != here]
del sys.modules["yaml"]
import yaml as real
sys.modules["yaml"] = real
os.kill(os.getpid(), getattr(signal, os.environ["SIGNAL_AT_IMPORT"]))
"""


def test_a_signal_while_the_controller_program_imports_ends_it_cleanly(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """The chaos bench found it: a SIGINT while ``python -m ...controllers`` imported yaml
    (before its handlers) left a KeyboardInterrupt traceback; a SIGTERM killed it (-15)."""
    shim = tmp_path / "shim"
    shim.mkdir()
    (shim / "yaml.py").write_text(_SIGNAL_AT_IMPORT)
    cases = (("softtorque_node", "SIGINT"), ("ahc_node", "SIGTERM"), ("autodriller_node", "SIGINT"))
    for kind, sig in cases:
        env = dict(ros_env, SIGNAL_AT_IMPORT=sig)
        env["PYTHONPATH"] = os.pathsep.join((str(shim), env.get("PYTHONPATH", "")))
        r = subprocess.run(
            [sys.executable, *PROGRAMS[kind]],
            env=env,
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert r.returncode == 0 and "Traceback" not in r.stderr, (
            kind,
            sig,
            r.returncode,
            r.stderr,
        )
