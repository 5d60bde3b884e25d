"""A solver failure that survives every re-solve does not end the session (on_solver_error).

The failure is injected (``Simulator.advance`` raises ``SolverError`` at one call) in the node's
own process: the model no longer fails on any admissible input the tests know of (issue 9), but
the node must still handle the day it does.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from drillstring_sim.bag import read_bag

pytestmark = pytest.mark.timeout(180)

WRAPPER = """
import sys
from drillstring_sim.model import SolverError, simulator

_advance = simulator.Simulator.advance
_calls = [0]


def advance(self, inputs=None):
    _calls[0] += 1  # call 1 is the node's warm-up period
    if _calls[0] == {fail_at}:
        # the model's own account of the state, in physical words (model/envelope.py)
        what, advice = self.failure_words()
        raise SolverError(f"{{what}}. injected failure", self.t_s, physical=what, advice=advice)
    return _advance(self, inputs)


simulator.Simulator.advance = advance
from drillstring_sim.node.launch import main

sys.exit(main(sys.argv))
"""


def _start(tmp_path: Path, ros_env: dict[str, str], *params: str) -> subprocess.Popen:
    script = tmp_path / "failing_node.py"
    script.write_text(WRAPPER.format(fail_at=40))
    args = [sys.executable, str(script), "--ros-args", "-p", "clock_mode:=fast"]
    args += ["-p", "overrides:=[numerics.element_length_m=50]", "-p", "status_period_s:=0.0"]
    args += ["-p", f"bag_dir:={tmp_path / 'bags'}"]
    for p in params:
        args += ["-p", p]
    log = (tmp_path / "node.log").open("wb")
    return subprocess.Popen(args, env=ros_env, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT)


def _wait_for_log(tmp_path: Path, text: str, proc: subprocess.Popen, timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        log = (tmp_path / "node.log").read_text(errors="replace")
        if text in log or proc.poll() is not None:
            return log
        time.sleep(0.2)
    return (tmp_path / "node.log").read_text(errors="replace")


def test_solver_failure_pauses_restores_and_resim_repeats_it(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    proc = _start(tmp_path, ros_env)
    try:
        log = _wait_for_log(tmp_path, "paused (on_solver_error = pause)", proc, 120.0)
        assert "injected failure" in log and "model back to the initial state" in log, log
        # the ERROR line says what physically happened and what the user can do (issue 25)
        line = next(x for x in log.splitlines() if "paused (on_solver_error = pause)" in x)
        assert "no monitored quantity near its limit" in line, line
        assert "to go on: restore the last snapshot (~/restore) or reset (~/reset)" in line
        time.sleep(1.0)
        assert proc.poll() is None, log  # the session goes on
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        rc = proc.wait(30)
    log = (tmp_path / "node.log").read_text(errors="replace")
    assert rc == 0, log
    assert "Traceback" not in log
    (bag,) = (tmp_path / "bags").iterdir()
    series = read_bag(bag)
    events_topic = next(t for t in series if t.endswith("sim/events"))
    events = [yaml.safe_load(m.data) for m in series[events_topic].messages]
    kinds = [e["event"] for e in events]
    assert kinds[:2] == ["solver_error", "reset"], kinds
    assert events[0]["period"] == events[1]["period"] == 39  # the failed 39th period counts
    wob = next(t for t in series if t.endswith("/wob"))
    assert len(series[wob].messages) == 38  # nothing published for the failed period
    diag = next(t for t in series if t.endswith("/diagnostics"))
    levels = [s.level for m in series[diag].messages for s in m.status]
    assert any(lv in (b"\x02", 2) for lv in levels)  # ERROR reported on /diagnostics
    res = subprocess.run(
        [sys.executable, "-m", "drillstring_sim.cli", "resim", str(bag)],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "all outputs reproduced" in res.stdout


def test_solver_failure_exits_1_when_asked(tmp_path: Path, ros_env: dict[str, str]) -> None:
    proc = _start(tmp_path, ros_env, "on_solver_error:=exit")
    rc = proc.wait(120)
    log = (tmp_path / "node.log").read_text(errors="replace")
    assert rc == 1, log
    assert "injected failure" in log and "Traceback" not in log
    (bag,) = (tmp_path / "bags").iterdir()
    assert (bag / "metadata.yaml").is_file()  # the bag is finalised
