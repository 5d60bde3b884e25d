"""Controller nodes against sim_node in lockstep (drillstring_sim.testing), the HIL runner.

Coarse meshes (100 m elements) and a few seconds of simulated time: these prove the wiring
(signals, stamps, one command per period, determinism, KPI files), not the control quality,
which the runner measures on the shipped scenarios (docs/controllers.md).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from drillstring_sim.bag.reader import bag_info, read_bag, read_float64
from drillstring_sim.hil.kpis import KPI_KEYS
from drillstring_sim.hil.scenario import ScenarioError, load_scenario

REPO = Path(__file__).resolve().parents[1]
CASES = REPO / "config" / "cases"
SCENARIOS = REPO / "config" / "scenarios"
COARSE = ["numerics.element_length_m=100"]


def _count(bag: Path, topic: str) -> int:
    return {t.name: t.message_count for t in bag_info(bag).topics}[topic]


def test_softtorque_node_closes_the_loop_in_lockstep(lockstep_sim) -> None:
    sim = lockstep_sim(
        config_file=str(CASES / "s2_8_kyllingstad.yaml"),
        overrides=COARSE,
        wait_for=["rotary_speed_cmd"],
        duration_s=2.0,
    )
    sim.start_node("softtorque_node", {"accel_max_rad_s2": 50.0})
    assert sim.run(timeout_s=180) == 0, sim.sim.output()[-2000:]
    assert sim.lockstep_timeouts == 0
    bag = sim.bag()
    periods = _count(bag, "/sim/applied_inputs")
    assert periods == 200
    # one command per period (the initial one, then one answer per sample)
    assert _count(bag, "/rotary_speed_cmd") in (periods, periods + 1)
    _, cmd = read_float64(bag, ["/rotary_speed_cmd"])["/rotary_speed_cmd"]
    assert np.all(np.isfinite(cmd)) and np.all((cmd >= 0.0) & (cmd <= 25.0))
    rec = sim.record()
    # the applied rotary speed is the controller's (slew-limited by the model), not the case's
    # constant 9.42 rad/s step: it yields to the wind-up torque
    assert np.ptp(rec.rotary_speed_cmd_rad_s) > 0.1
    assert "tuned from /sim/config" in sim.nodes[0].output()


def _ahc_run(lockstep_sim, duration_s: float):
    sim = lockstep_sim(
        config_file=str(CASES / "s3_5_heave1_5.yaml"),
        overrides=COARSE,
        wait_for=["compensator/force_cmd"],
        duration_s=duration_s,
    )
    sim.start_node("ahc_node")
    assert sim.run(timeout_s=180) == 0, sim.sim.output()[-2000:]
    assert sim.lockstep_timeouts == 0
    return sim


def test_ahc_node_closes_the_loop_deterministically(lockstep_sim) -> None:
    first = _ahc_run(lockstep_sim, 1.5)
    bag = first.bag()
    assert _count(bag, "/compensator/force_cmd") in (150, 151)
    rec = first.record()
    # feed-forward against the heave-induced passive force: opposite sign to the heave
    force, heave = rec.compensator_force_cmd_n, rec.heave_m
    assert np.max(np.abs(force)) > 1e3
    late = rec.t_s > 0.5
    assert np.all(np.sign(force[late]) == -np.sign(heave[late]))
    # the MRU output: heave as applied, rate = its backward difference, same stamps
    motion = read_bag(bag, ["/platform/motion"])["/platform/motion"]
    z = np.array([m.pose.pose.position.z for m in motion.messages])
    dz = np.array([m.twist.twist.linear.z for m in motion.messages])
    assert np.allclose(z, heave, atol=1e-12)
    omega = 2 * math.pi / 11.2
    expected = 1.5 * omega * np.cos(omega * rec.t_s)  # the case's heave 1.5 sin(omega t)
    assert np.allclose(dz[1:], expected[1:], atol=1.5 * omega * omega * 0.01)
    # lockstep: a second run is the same to the bit
    second = _ahc_run(lockstep_sim, 1.5)
    assert np.array_equal(second.record().wob_n, rec.wob_n)
    assert np.array_equal(second.record().compensator_force_cmd_n, force)


def test_example_controller_with_the_fixture(lockstep_sim) -> None:
    sim = lockstep_sim(
        config_file=str(CASES / "s2_8_kyllingstad.yaml"),
        overrides=COARSE,
        wait_for=["rotary_speed_cmd"],
        duration_s=1.0,
    )
    sim.start_node("example_controller", {"speed_rad_s": 4.0})
    assert sim.run(timeout_s=180) == 0
    assert sim.lockstep_timeouts == 0
    _, cmd = read_float64(sim.bag(), ["/rotary_speed_cmd"])["/rotary_speed_cmd"]
    assert cmd.size in (100, 101) and cmd[0] == pytest.approx(4.0)


def test_hil_runner_writes_kpis_and_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from drillstring_sim.cli import main

    scenario = tmp_path / "short.yaml"
    scenario.write_text(
        "name: short\n"
        f"case: {CASES / 's3_5_heave1_5.yaml'}\n"
        f"overrides: {COARSE}\n"
        "duration_s: 3.0\nanalysis_start_s: 1.0\n"
        "controllers:\n  - node: ahc_node\n"
        "gains: automatic\n"
    )
    out = tmp_path / "out"
    assert main(["hil", str(scenario), "--out", str(out), "--timeout-s", "300"]) == 0
    err = capsys.readouterr().err  # the progress of each run, as run shows its own
    for run in ("baseline", "controlled"):
        assert f"hil short: {run}: model time 3.0 of 3 s" in err, err
    kpis = json.loads((out / "kpis.json").read_text())
    for run in ("baseline", "controlled"):
        assert set(KPI_KEYS) <= set(kpis[run])
        assert kpis[run]["duration_s"] == pytest.approx(2.0, abs=0.02)
        assert (out / kpis[run]["bag"] / "metadata.yaml").is_file()
    assert kpis["controlled"]["lockstep_wait_for"] == ["compensator/force_cmd"]
    assert kpis["controlled"]["lockstep_timeouts"] == 0
    assert kpis["baseline"]["clock_mode"] == "fast"
    # the AHC acts: the WOB heave component is not the baseline's
    assert kpis["controlled"]["wob_heave_amplitude_n"] != kpis["baseline"]["wob_heave_amplitude_n"]
    report = (out / "report.md").read_text()
    assert "| stick_fraction |" in report
    for fig in ("bit_speed", "wob", "surface_torque", "stroke", "wob_spectrum"):
        assert (out / "figures" / f"{fig}.png").is_file()
    # a second run into the same folder is refused, with a one-line error
    assert main(["hil", str(scenario), "--out", str(out)]) == 1


@pytest.mark.parametrize("name", ["softtorque_kn", "softtorque_s3_3", "ahc_heave1_5"])
def test_shipped_scenarios_load(name: str) -> None:
    scn = load_scenario(SCENARIOS / f"{name}.yaml")
    assert scn.controllers and scn.gains and scn.analysis_start_s < scn.duration_s


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("duration_s: 1\ncontrollers: [{node: nope}]\n", "controllers.0"),
        ("duration_s: -1\ncontrollers: [{node: ahc_node}]\n", "duration_s = -1"),
        ("duration_s: 5\nanalysis_start_s: 6\ncontrollers: [{node: ahc_node}]\n", "< duration_s"),
        ("duration_s: 5\ncase: missing.yaml\ncontrollers: [{node: ahc_node}]\n", "no such file"),
        ("duration_s: 5\nspeed: 3\ncontrollers: [{node: ahc_node}]\n", "unknown key(s) speed"),
        ("[1, 2", "not valid YAML"),
    ],
)
def test_bad_scenarios_are_refused(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=None) as info:
        load_scenario(path)
    assert message in str(info.value)


def test_run_progress_reads_the_node_status_lines(tmp_path: Path) -> None:
    """hil's progress (issue 23 part 4): the model time of the node's status lines, read as
    the log grows (a partial last line waits for its end), printed as plain lines off a
    terminal, the last state at close."""
    import io

    from drillstring_sim.hil.progress import RunProgress, parse_status

    first = (
        "[INFO] [sim_node]: stepping: model time 0.01 s | lockstep | WOB 80.0 kN | bit 0.00 "
        "rad/s | hook load 857.8 kN | stroke 0.000 m | stamps, /clock and bag times = model time"
    )
    periodic = (
        "[INFO] [sim_node]: model time 12.34 s | lockstep (paused) | RTF 1.23 | WOB 80.0 kN | "
        "bit 5.02 rad/s | hook load 857.8 kN | stroke 0.003 m | stick 12 % of 1000 periods in 1 s"
    )
    assert parse_status(first) == (0.01, None)
    assert parse_status(first + "\n" + periodic) == (12.34, 1.23)
    assert parse_status("recording to bag /x") is None
    log = tmp_path / "sim_node.log"
    stream = io.StringIO()
    progress = RunProgress("hil x: controlled", 40.0, log, stream=stream)
    progress.poll()  # no log yet
    assert stream.getvalue() == ""
    log.write_text(first + "\n" + periodic[:30])
    progress.poll()
    assert progress.model_t_s == 0.01 and progress.rtf is None
    assert "hil x: controlled: model time 0.0 of 40 s" in stream.getvalue()
    with log.open("a") as f:
        f.write(periodic[30:] + "\n")
    progress.poll()  # within PLAIN_PERIOD_S of the last line: read, not printed
    assert progress.model_t_s == 12.34 and progress.rtf == 1.23
    progress.close(completed=True)
    last = stream.getvalue().splitlines()[-1]
    assert (
        last.startswith("hil x: controlled: model time 40.0 of 40 s, RTF 1.23") and "done" in last
    )
