"""autodriller_node against sim_node in lockstep (drillstring_sim.testing): the wiring, the
replay of its states from the bag, the refusal of bad parameters.

A short string (650 m, 50 m elements: 13 elements) keeps the first-mode periods, and so the
auto-driller's averaging window and procedure, short; these tests prove the loop (signals,
stamps, one command per period, determinism, limits), the shipped scenarios measure the control
(docs/controllers.md).
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from drillstring_sim import config as config_mod
from drillstring_sim.bag.reader import bag_info, read_float64
from drillstring_sim.hil.autodriller_replay import replay_autodriller
from drillstring_sim.hil.processes import NodeProcess, private_ros_env

NODE = [sys.executable, "-m", "drillstring_sim.node.autodriller_node"]
COMMAND = "drawworks/block_velocity_cmd"
SHORT = [
    "numerics.element_length_m=50",
    "string.segments.0.length_m=500.0",
    "well.water_depth_m=200.0",
    "sea.drag_zones.1.to_depth_m=200.0",
    "numerics.monitor_depth_m=300.0",
    "platform.heave.amplitude_m=0.0",
    "platform.drift.amplitude_m=0.0",
    "compensator.enabled=false",
    "bit_rock.penetration.model=detournay",
    "drawworks.enabled=true",
    "drawworks.initial_position_m=26.0",
]


def _count(bag, topic: str) -> int:
    return {t.name: t.message_count for t in bag_info(bag).topics}[topic]


def _run(lockstep_sim, duration_s: float, params: dict, timeout_s: float = 300.0):
    sim = lockstep_sim(overrides=SHORT, wait_for=[COMMAND], duration_s=duration_s)
    sim.start_node(NODE, params)
    assert sim.run(timeout_s=timeout_s) == 0, sim.sim.output()[-2000:]
    assert sim.lockstep_timeouts == 0
    return sim


def test_autodriller_node_closes_the_loop_and_its_bag_replays_bit_for_bit(lockstep_sim) -> None:
    sim = _run(lockstep_sim, 4.0, {"wob_setpoint_n": 60000.0})
    bag = sim.bag()
    periods = _count(bag, "/joint_states")
    assert periods == 400
    # one command per period: the initial one, then one answer per sample
    assert _count(bag, "/" + COMMAND) in (periods, periods + 1)
    _, cmd = read_float64(bag, ["/" + COMMAND])["/" + COMMAND]
    assert np.all(np.isfinite(cmd)) and np.all(np.abs(cmd) <= 1.0)  # drawworks.speed_limit
    assert np.max(np.abs(np.diff(cmd))) <= 0.05 * 0.01 * (1 + 1e-9)  # acceleration limit
    out = sim.nodes[0].output()
    assert "tuned from /sim/config" in out and "pickup: hoisting off bottom" in out
    # the procedure started: the block goes up at the pick-up speed, the hook load rises
    rec = sim.record()
    assert rec.block_position_m is not None
    assert rec.block_position_m[-1] > 26.0 + 0.2
    assert np.max(rec.block_velocity_m_s) == pytest.approx(0.1, rel=1e-6)
    # the law replayed on the bag's joint_states gives the node's commands bit for bit
    cfg = config_mod.to_dict(config_mod.load_config(None, SHORT))
    replay = replay_autodriller(bag, cfg, {"wob_setpoint_n": 60000.0})
    assert replay.commands_match, replay.command_max_difference_m_s
    assert replay.phase[0] == "pickup"


@pytest.mark.slow
@pytest.mark.timeout(1200)  # 80 s in lockstep: minutes on a loaded 2-core machine
def test_autodriller_node_tares_tags_bottom_and_holds_the_wob(lockstep_sim) -> None:
    sim = _run(lockstep_sim, 80.0, {"wob_setpoint_n": 60000.0}, timeout_s=900.0)
    out = sim.nodes[0].output()
    for step in ("pickup:", "settle:", "tare:", "approach:", "tag:", "drill: on bottom"):
        assert step in out, out[-3000:]
    rec = sim.record()
    cfg = config_mod.to_dict(config_mod.load_config(None, SHORT))
    replay = replay_autodriller(sim.bag(), cfg, {"wob_setpoint_n": 60000.0})
    assert replay.commands_match
    # off bottom the tare is the string's weight: the hook load when the bit carries nothing
    tare = replay.law.tare_hook_load_n
    off = rec.wob_n == 0.0
    assert tare == pytest.approx(float(np.mean(rec.top_tension_n[off])), rel=2e-3)
    on = replay.first_time("drill")
    assert on is not None and on < 50.0
    late = rec.t_s > rec.t_s[-1] - 10.0
    assert np.mean(rec.wob_n[late]) == pytest.approx(60000.0, rel=0.05)
    assert rec.rop_m_s is not None and np.mean(rec.rop_m_s[late]) > 0.0


def test_unknown_parameter_is_refused_in_one_line(tmp_path) -> None:
    env = private_ros_env()
    proc = NodeProcess(NODE, {"wob_setpoint_n": 6e4, "bogus_gain": 1.0}, env, tmp_path / "n.log")
    rc = proc.wait(60)
    text = proc.output()
    proc.stop()
    assert rc == 2, text
    lines = [ln for ln in text.splitlines() if "error" in ln]
    assert len(lines) == 1 and "unknown parameter(s) bogus_gain" in lines[0]


def test_parameters_beyond_the_drawworks_limits_end_the_node(lockstep_sim) -> None:
    """A feed ceiling above the drawworks' speed limit in /sim/config: exit code 2 once the
    configuration is in, with the reason; never a command past the limit."""
    sim = lockstep_sim(overrides=SHORT, wait_for=[COMMAND], duration_s=2.0)
    node = sim.start_node(NODE, {"feed_velocity_max_m_s": 5.0})
    sim.start()
    deadline = time.monotonic() + 120.0
    rc = None
    while rc is None and time.monotonic() < deadline:
        rc = node.wait(0.5)
    assert rc == 2, node.output()[-2000:]
    assert "exceeds the drawworks' speed limit" in node.output()
