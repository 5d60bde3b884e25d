"""Two rigs on one domain (issue 24): every topic, service, parameter, frame and bag per rig,
one /clock, and a chaos storm on one rig that leaves the other undisturbed.

The quick part runs the node and a controller in a namespace; the slow part launches two rigs
with the stock ``ros2 launch`` (tests/ros2cli_kit.py), throws ``drillstring-sim chaos
--launch`` at rig1 and compares rig2's bag with a solo run of its config.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

COARSE = "overrides:=['numerics.element_length_m=50']"
START_TIMEOUT_S = 120.0
CONTROLLER_ARGS = ("softtorque_node", "--ros-args", "-r", "__ns:=/rig1")


def _wait_for(predicate: Any, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, what
        time.sleep(0.1)


def test_a_namespaced_rig_with_its_controller_and_frames(
    start_node: Any, ros_env: dict[str, str], tmp_path: Path
) -> None:
    """A controller in the rig's namespace tunes from the rig's sim/config (it subscribed to the
    absolute /sim/config before, which no namespaced rig publishes, and never tuned); the
    rig's frames carry its prefix, world excepted."""
    from drillstring_sim.bag import read_bag

    sim = start_node(
        "-p",
        COARSE,
        "-p",
        "clock_mode:=lockstep",
        "-p",
        "lockstep_wait_for:=[rotary_speed_cmd]",
        "-p",
        "frame_prefix:=rig1/",
        "-p",
        f"bag_dir:={tmp_path / 'bags'}",
        "-r",
        "__ns:=/rig1",
    )
    log = (tmp_path / "softtorque.log").open("wb")
    ctl = subprocess.Popen(
        [sys.executable, "-m", "drillstring_sim.node.controllers", *CONTROLLER_ARGS],
        env=ros_env,
        cwd=tmp_path,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        text = lambda: (tmp_path / "softtorque.log").read_text(errors="replace")  # noqa: E731
        _wait_for(lambda: "tuned from /rig1/sim/config" in text(), START_TIMEOUT_S, text())
        # the closed loop runs: periods stepped on the controller's answers
        _wait_for(lambda: "lockstep | RTF" in sim.output(), 60.0, sim.output())
    finally:
        ctl.terminate()
        ctl.wait(20)
        log.close()
    assert sim.stop() == 0
    bag = next(p for p in (tmp_path / "bags").iterdir() if p.is_dir())
    series = read_bag(bag, ["/rig1/bit/wrench", "/rig1/seawater/lateral_profile", "/rig1/wob"])
    assert series["/rig1/bit/wrench"].messages[0].header.frame_id == "rig1/bit"
    profile = series["/rig1/seawater/lateral_profile"].messages[0]
    assert profile.header.frame_id == "rig1/sea_level"
    assert {p.header.frame_id for p in profile.poses} == {"rig1/sea_level"}
    assert len(series["/rig1/wob"]) > 10
