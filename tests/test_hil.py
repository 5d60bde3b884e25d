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


def test_hil_runner_writes_kpis_and_report(tmp_path: Path) -> None:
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
    # in process: the same laws on the same configuration, the same KPIs (the records differ
    # only in where the time axis comes from: the bag's stamps or the model's time)
    inproc = tmp_path / "inproc"
    assert main(["hil", str(scenario), "--out", str(inproc), "--in-process"]) == 0
    mine = json.loads((inproc / "kpis.json").read_text())
    for run in ("baseline", "controlled"):
        assert mine[run]["clock_mode"] == "in_process" and mine[run]["command_rejections"] == 0
        for key in KPI_KEYS:
            if key != "wall_s":
                assert mine[run][key] == pytest.approx(kpis[run][key], rel=1e-9, nan_ok=True), key
    assert (inproc / "report.md").is_file() and (inproc / "figures" / "wob.png").is_file()


def test_hil_in_process_refuses_what_it_cannot_run(tmp_path: Path, capsys) -> None:
    from drillstring_sim.cli import main

    def scenario(controllers: str) -> Path:
        path = tmp_path / f"s{len(list(tmp_path.iterdir()))}.yaml"
        path.write_text(
            f"name: x\noverrides: {COARSE}\nduration_s: 1.0\ncontrollers: {controllers}\n"
        )
        return path

    cases = [
        (scenario("[{node: example_controller}]"), ["--in-process"], "runs only as a ROS node"),
        (
            scenario("[{node: softtorque_node, parameters: {impedance_factr: 2.0}}]"),
            ["--in-process"],
            "unknown parameter 'impedance_factr'",
        ),
        (scenario("[{node: ahc_node}]"), ["--in-process", "--real-time"], "as fast as the model"),
    ]
    for path, flags, text in cases:
        code = main(["hil", str(path), "--out", str(tmp_path / "out"), *flags])
        assert code in (1, 2)
        assert text in capsys.readouterr().err
    assert not (tmp_path / "out" / "kpis.json").exists()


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
