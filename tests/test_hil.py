"""Controller nodes against sim_node in lockstep (drillstring_sim.testing), the HIL runner.

Coarse meshes (100 m elements) and a few seconds of simulated time: these prove the wiring
(signals, stamps, one command per period, determinism, the plant's limits, refusals, KPI
files, the matched-speed baseline), not the control quality, which the slow test
tests/test_hil_targets.py asserts on the shipped scenarios (docs/controllers.md).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drillstring_sim.bag.reader import bag_info, read_bag, read_float64
from drillstring_sim.hil.kpis import KPI_KEYS, run_config
from drillstring_sim.hil.scenario import ScenarioError, load_scenario
from drillstring_sim.measurements import Mru, MruSpec
from drillstring_sim.testing import LockstepSim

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
    sim.start_node("softtorque_node")
    sim.run(timeout_s=180)
    bag = sim.bag()
    periods = _count(bag, "/sim/applied_inputs")
    assert periods == 200
    # one command per period (the initial one, then one answer per sample)
    assert _count(bag, "/rotary_speed_cmd") in (periods, periods + 1)
    _, cmd = read_float64(bag, ["/rotary_speed_cmd"])["/rotary_speed_cmd"]
    assert np.all(np.isfinite(cmd)) and np.all((cmd >= 0.0) & (cmd <= 25.0))
    rec = sim.record()
    # the stiff start: from rest (the static state) to the set-point at the plant's slew limit
    # (inputs.rotary_acceleration_limit_rad_s2 = 3 rad/s^2, read from /sim/config), never
    # faster: the raw commands the node sent step by at most 3 rad/s^2 x 10 ms
    raw = rec.rotary_speed_cmd_raw_rad_s
    assert np.all(np.isfinite(raw)) and raw[0] == 0.0
    assert np.max(np.diff(raw)) <= 3.0 * 0.01 + 1e-9
    # (the initial command and the first sample's answer hold the measured 0; then 198 steps)
    assert np.max(raw) == pytest.approx(3.0 * 0.01 * 198, abs=1e-9)
    # the applied command follows the raw one through the plant's first-order hold (a step
    # behind at most); the measured top speed (joint_states) is what the prescribed top drive
    # turns at
    assert np.max(np.abs(rec.rotary_speed_cmd_rad_s - raw)) <= 3.0 * 0.01 + 1e-9
    assert np.allclose(rec.top_drive_speed_rad_s, rec.rotary_speed_cmd_rad_s, rtol=0, atol=1e-9)
    log = sim.nodes[0].output()
    assert "tuned from /sim/config" in log and "accel_max_rad_s2 = 3" in log


def _ahc_run(lockstep_sim, duration_s: float, overrides: list[str] = ()) -> LockstepSim:
    sim = lockstep_sim(
        config_file=str(CASES / "s3_5_heave1_5.yaml"),
        overrides=[*COARSE, *overrides],
        wait_for=["compensator/force_cmd"],
        duration_s=duration_s,
    )
    sim.start_node("ahc_node")
    sim.run(timeout_s=180)
    return sim


def _motion(bag: Path) -> np.ndarray:
    msgs = read_bag(bag, ["/platform/motion"])["/platform/motion"].messages
    return np.array([[m.pose.pose.position.z, m.twist.twist.linear.z] for m in msgs])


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
    # the ideal MRU: heave as applied, rate = its backward difference, same stamps
    z, dz = _motion(bag).T
    assert np.array_equal(z, heave)
    omega = 2 * math.pi / 11.2
    expected = 1.5 * omega * np.cos(omega * rec.t_s)  # the case's heave 1.5 sin(omega t)
    assert np.allclose(dz[1:], expected[1:], atol=1.5 * omega * omega * 0.01)
    # an MRU with noise, delay and bias drift (config sensors): what measurements.Mru makes of
    # the applied heave, and a lockstep run again the same to the bit
    sensors = ["sensors.mru_noise_m=0.01", "sensors.mru_delay_s=0.05", "sensors.mru_seed=4"]
    sensors.append("sensors.mru_bias_m_per_h=3.6")
    noisy = [_ahc_run(lockstep_sim, 1.5, sensors) for _ in range(2)]
    config = run_config(noisy[0].bag())
    assert config["sensors"]["mru_noise_m"] == 0.01  # recorded in the bag
    mru = Mru(0.01, MruSpec.from_mapping(config))
    rec_n = noisy[0].record()
    outs = [
        type("Out", (), {"t_s": t, "heave_m": h, "drift_x_m": x, "drift_y_m": y})
        for t, h, x, y in zip(
            rec_n.t_s, rec_n.heave_m, rec_n.drift_x_m, rec_n.drift_y_m, strict=True
        )
    ]
    model = np.array([mru.sample(o)[2::3] for o in outs])
    measured = _motion(noisy[0].bag())
    # (the record's times are the stamps, the MRU's the model times: equal to a few ulp)
    assert np.allclose(measured, model, rtol=0, atol=1e-9)
    assert 0.005 < np.std(measured[:, 0] - rec_n.heave_m) < 0.02
    assert np.array_equal(measured, _motion(noisy[1].bag()))
    assert np.array_equal(noisy[1].record().compensator_force_cmd_n, rec_n.compensator_force_cmd_n)
    assert not np.array_equal(rec_n.compensator_force_cmd_n, force)  # the errors act


def test_example_controller_with_the_fixture(lockstep_sim) -> None:
    sim = lockstep_sim(
        config_file=str(CASES / "s2_8_kyllingstad.yaml"),
        overrides=COARSE,
        wait_for=["rotary_speed_cmd"],
        duration_s=1.0,
    )
    sim.start_node("example_controller", {"speed_rad_s": 4.0})
    sim.run(timeout_s=180)
    _, cmd = read_float64(sim.bag(), ["/rotary_speed_cmd"])["/rotary_speed_cmd"]
    assert cmd.size in (100, 101) and cmd[0] == pytest.approx(4.0)


@pytest.mark.parametrize(
    ("node", "args", "message"),
    [
        ("softtorque_node", ["-p", "impedance_factr:=2.0"], "unknown parameter(s) impedance_factr"),
        ("ahc_node", ["-p", "force_max_n:=-5.0"], "force_max_n"),
        ("ahc_node", ["-p", "nameplate_factors:=['compensator.initial_pressure_pa']"], "entry"),
        ("example_controller", ["-p", "gian:=1.0"], "unknown parameter(s) gian"),
    ],
)
def test_controller_nodes_refuse_bad_parameters(
    node: str, args: list[str], message: str, ros_env: dict[str, str]
) -> None:
    from drillstring_sim.hil.processes import NODE_MODULES

    proc = subprocess.run(
        [sys.executable, *NODE_MODULES[node], "--ros-args", *args],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    err = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(err) == 1 and message in err[0] and f"{node}: error:" in err[0], proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr


def test_a_limit_above_the_plants_ends_the_controller_with_its_reason(lockstep_sim) -> None:
    """The plant's top-drive slew is 3 rad/s^2 (/sim/config): a controller told 50 refuses
    to run (exit 2), and the fixture fails the test with the node's own error line."""
    sim = lockstep_sim(
        config_file=str(CASES / "s2_8_kyllingstad.yaml"),
        overrides=COARSE,
        wait_for=["rotary_speed_cmd"],
        duration_s=1.0,
        params={"lockstep_timeout_s": 60.0},
    )
    sim.start_node("softtorque_node", {"accel_max_rad_s2": 50.0})
    with pytest.raises(pytest.fail.Exception) as info:
        sim.run(timeout_s=180)
    text = str(info.value)
    assert "softtorque_node exited with code 2" in text
    assert "accel_max_rad_s2 = 50 exceeds the plant's limit 3" in text.splitlines()[0]


def test_the_fixture_resolves_from_the_caller_and_fails_with_the_reason(
    lockstep_sim, tmp_path: Path
) -> None:
    (tmp_path / "ctl.py").write_text("print('hello')\n")
    sim = LockstepSim(tmp_path / "w", base_dir=tmp_path, config_file="nope.yaml", duration_s=1)
    try:
        assert sim.command(["python3", "ctl.py", "--x"]) == [
            sys.executable,
            str(tmp_path / "ctl.py"),
            "--x",
        ]
        assert sim.sim_params["config_file"] == "nope.yaml"  # not there: left as given
        # a bench's domain is its own: not the session's, not another bench's
        other = lockstep_sim(duration_s=1.0)
        assert len({sim.domain_id, other.domain_id, int(os.environ["ROS_DOMAIN_ID"])}) == 3
    finally:
        sim.stop()
    # sim_node refuses the missing file: the test fails with its own line, not `2 == 0`
    bad = lockstep_sim(config_file="no_such_case.yaml", duration_s=1.0)
    with pytest.raises(pytest.fail.Exception) as info:
        bad.run(timeout_s=120)
    first = str(info.value).splitlines()[0]
    assert "sim_node exited with code 2" in first and "no_such_case.yaml" in first
    assert bad.run(timeout_s=120, check=False) == 2


def test_the_fixture_fails_on_a_lockstep_timeout(lockstep_sim, tmp_path: Path) -> None:
    """A controller that answers only the first sample: the fixture fails at the first
    lockstep timeout instead of letting the run go on without the controller."""
    script = tmp_path / "mute.py"
    script.write_text(
        "import sys, rclpy\n"
        "from rclpy.node import Node\n"
        "from rclpy.qos import qos_profile_sensor_data\n"
        "from sensor_msgs.msg import JointState\n"
        "from std_msgs.msg import Float64\n"
        "rclpy.init(args=sys.argv)\n"
        "node = Node('mute')\n"
        "pub = node.create_publisher(Float64, 'rotary_speed_cmd', qos_profile_sensor_data)\n"
        "state = {'answered': 0}\n"
        "def on(msg):\n"
        "    if state['answered'] < 1:\n"
        "        state['answered'] += 1\n"
        "        pub.publish(Float64(data=1.0))\n"
        "node.create_subscription(JointState, 'joint_states', on, qos_profile_sensor_data)\n"
        "def first():\n"
        "    if state['answered'] == 0 and pub.get_subscription_count():\n"
        "        pub.publish(Float64(data=1.0))\n"
        "node.create_timer(0.5, first)\n"
        "rclpy.spin(node)\n"
    )
    sim = lockstep_sim(
        config_file=str(CASES / "s2_8_kyllingstad.yaml"),
        overrides=COARSE,
        wait_for=["rotary_speed_cmd"],
        duration_s=2.0,
        params={"lockstep_timeout_s": 2.0},
        base_dir=tmp_path,
    )
    sim.start_node(["python3", "mute.py"])
    with pytest.raises(pytest.fail.Exception, match="lockstep timeout"):
        sim.run(timeout_s=180)


def _short_scenario(tmp_path: Path, text: str, name: str = "short") -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def test_hil_runner_writes_kpis_and_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from drillstring_sim.cli import main

    scenario = _short_scenario(
        tmp_path,
        "name: short\n"
        f"case: {CASES / 's3_5_heave1_5.yaml'}\n"
        f"overrides: {COARSE}\n"
        "duration_s: 3.0\nanalysis_start_s: 1.0\n"
        "controllers:\n  - node: ahc_node\n"
        "gains: automatic\n"
        "targets: {bounce_events_max: 0, stable: true}\n",
    )
    out = tmp_path / "out"
    assert main(["hil", str(scenario), "--out", str(out), "--timeout-s", "300"]) == 0
    # the progress of each run on stderr (model time of its node's status lines), as run
    # shows its own; "... done in" on stdout
    err = capsys.readouterr().err
    for run in ("baseline", "controlled"):
        assert re.search(rf"hil short: {run}: model time \d+\.\d of 3 s", err), err
    kpis = json.loads((out / "kpis.json").read_text())
    for run in ("baseline", "controlled"):
        assert set(KPI_KEYS) <= set(kpis[run])
        assert kpis[run]["duration_s"] == pytest.approx(2.0, abs=0.02)
        assert (out / kpis[run]["bag"] / "metadata.yaml").is_file()
        assert kpis[run]["setpoint_rad_s"] == 5.0
        assert kpis[run]["commands_past_limits"] == 0
    c = kpis["controlled"]
    assert c["lockstep_wait_for"] == ["compensator/force_cmd"] and c["lockstep_timeouts"] == 0
    assert kpis["baseline"]["clock_mode"] == "fast"
    # the AHC acts: the WOB heave component is not the baseline's
    assert c["wob_heave_amplitude_n"] != kpis["baseline"]["wob_heave_amplitude_n"]
    # the AHC does not touch the top drive: the same speed, no matched baseline
    assert c["comparison"]["baseline"]["same_speed"] and kpis["matched_baselines"] == {}
    assert set(c["targets"]) == {"bounce_events_max", "stable"}
    assert kpis["targets_met"] == all(t["met"] for t in c["targets"].values())
    assert kpis["measured"]["commit"] and kpis["command"].startswith("drillstring-sim hil ")
    report = (out / "report.md").read_text()
    assert "| stick_fraction |" in report and "the comparison is at the same speed" in report
    assert "## KPI definitions" in report and "(max - min) / (2 set-point)" in report
    for fig in ("bit_speed", "wob", "surface_torque", "stroke", "wob_spectrum"):
        assert (out / "figures" / f"{fig}.png").is_file()
    # a second run into the same folder is refused, with a one-line error
    assert main(["hil", str(scenario), "--out", str(out)]) == 1
    # in process: the same laws on the same configuration, the same KPIs (the records differ
    # only in where the time axis comes from: the bag's stamps or the model's time)
    inproc = tmp_path / "inproc"
    assert main(["hil", str(scenario), "--out", str(inproc), "--in-process"]) == 0
    mine = json.loads((inproc / "kpis.json").read_text())
    _assert_same_kpis(mine, kpis)
    assert mine["targets_met"] == kpis["targets_met"] and mine["matched_baselines"] == {}
    report = (inproc / "report.md").read_text()
    assert "in this process (closedloop), 0 commands refused" in report
    assert "the comparison is at the same speed" in report and "## KPI definitions" in report
    assert (inproc / "figures" / "wob.png").is_file()


# what tells the transport, not the run: left out of the comparison of the two loops' KPIs
_TRANSPORT = {
    "wall_s",
    "clock_mode",
    "lockstep_wait_for",
    "lockstep_timeouts",
    "bag",
    "build_s",
    "step_s",
    "periods",
    "simulated_s",
    "real_time_factor",
    "command_rejections",
    "last_command_rejection",
    "sample_rejections",
    "wall_ratio_over_baseline",
    "rtf_ratio_over_baseline",
    "pacing",  # sim_node's own diagnostics (real-time factor, lag): the ROS runs' alone
}


def _same(mine: object, ros: object, where: str) -> None:
    if isinstance(ros, dict):
        assert isinstance(mine, dict), where
        keys = set(ros) - _TRANSPORT
        assert keys <= set(mine), (where, keys - set(mine))
        for key in keys:
            _same(mine[key], ros[key], f"{where}.{key}")
    elif isinstance(ros, float):
        assert mine == pytest.approx(ros, rel=1e-9, abs=1e-12, nan_ok=True), where
    else:
        assert mine == ros, where


def _assert_same_kpis(mine: dict, ros: dict) -> None:
    """Every KPI, comparison and target of every run of ``hil --in-process`` (``mine``) is
    the ROS bench's (``ros``), to the last few ulp (the records' time axes: the bag's stamps
    or the model's time)."""
    from drillstring_sim.hil.results import controlled_runs

    runs = {"baseline": (mine["baseline"], ros["baseline"])}
    for name, entry in controlled_runs(ros).items():
        runs[name] = (controlled_runs(mine)[name], entry)
    for name, entry in ros["matched_baselines"].items():
        runs[entry["label"]] = (mine["matched_baselines"][name], entry)
    for name, (m, r) in runs.items():
        assert m["clock_mode"] == "in_process" and m["command_rejections"] == 0, name
        assert set(KPI_KEYS) <= set(m), name
        _same(m, r, name)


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
            "unknown parameter(s) impedance_factr",  # the scenario's check, as the ROS bench's
        ),
        (
            scenario("[{node: softtorque_node, parameters: {accel_max_rad_s2: 50.0}}]"),
            ["--in-process"],
            "accel_max_rad_s2 = 50 exceeds the plant's limit 3",  # the node's refusal, in process
        ),
        (scenario("[{node: ahc_node}]"), ["--in-process", "--real-time"], "as fast as the model"),
    ]
    for path, flags, text in cases:
        code = main(["hil", str(path), "--out", str(tmp_path / "out"), *flags])
        assert code in (1, 2)
        assert text in capsys.readouterr().err
    assert not (tmp_path / "out" / "kpis.json").exists()


def test_hil_all_in_process_leaves_out_the_scenarios_without_an_in_process_law(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    """The auto-driller has no in-process law: its shipped scenarios are named as left out, in
    one line naming the node (``hil SCENARIO --in-process`` refuses them), and ``--all
    --in-process`` goes on with the others."""
    import drillstring_sim.hil.runner as runner
    from drillstring_sim.cli import main
    from drillstring_sim.hil.inprocess import in_process_refusal

    shipped = {p.stem: p for p in runner.shipped_scenarios()}
    refused = {n for n, p in shipped.items() if in_process_refusal(load_scenario(p))}
    assert {"autodriller_wob_steps", "autodriller_heave", "drilloff_test", "drill_stand"} <= refused
    assert {"softtorque_kn", "ahc_heave1_5"}.isdisjoint(refused)
    assert "'autodriller_node' runs only as a ROS node" in in_process_refusal(
        load_scenario(shipped["drill_stand"])
    )
    code = main(
        ["hil", str(shipped["drilloff_test"]), "--in-process", "--out", str(tmp_path / "a")]
    )
    assert code == 1 and "'autodriller_node' runs only as a ROS node" in capsys.readouterr().err
    short = _short_scenario(
        tmp_path,
        f"name: short\noverrides: {COARSE}\nduration_s: 0.5\n"
        "controllers: [{node: softtorque_node}]\n",
    )
    monkeypatch.setattr(runner, "shipped_scenarios", lambda: [shipped["drill_stand"], short])
    assert main(["hil", "--all", "--in-process", "--out", str(tmp_path / "all")]) == 0
    out = capsys.readouterr().out
    assert "hil drill_stand: left out (--in-process): controller 'autodriller_node'" in out
    assert (tmp_path / "all" / "short" / "kpis.json").exists()
    assert not (tmp_path / "all" / "drill_stand").exists()


def test_hil_runner_adds_a_baseline_at_the_controlled_speed(tmp_path: Path) -> None:
    """A controller that turns at 4 rad/s on the 9.42 rad/s case: not the baseline's speed,
    so the runner adds a baseline at the controlled run's mean speed and reports both."""
    from drillstring_sim.hil.runner import run_scenario

    scenario = _short_scenario(
        tmp_path,
        "name: slow\n"
        f"case: {CASES / 's2_8_kyllingstad.yaml'}\n"
        f"overrides: {COARSE}\n"
        "duration_s: 3.0\nanalysis_start_s: 2.0\n"
        "controllers:\n  - node: example_controller\n    parameters: {speed_rad_s: 4.0}\n"
        "gains: fixed\n",
        "slow",
    )
    scn = load_scenario(scenario)
    result = run_scenario(scn, tmp_path / "out", timeout_s=300, progress=lambda _: None)
    c, m = result["controlled"], result["matched_baselines"]["controlled"]
    assert c["comparison"]["baseline"]["same_speed"] is False
    assert m["label"] == "baseline_matched"
    assert m["setpoint_rad_s"] == pytest.approx(c["top_drive_speed_mean_rad_s"])
    assert m["top_drive_speed_mean_rad_s"] == pytest.approx(m["setpoint_rad_s"], rel=1e-9)
    assert c["comparison"]["baseline_matched"]["same_speed"] is True
    # ratios over each run's own set-point: the matched baseline's is the matched speed
    assert m["bit_speed_max_over_setpoint"] == pytest.approx(
        m["bit_speed_max_rad_s"] / m["setpoint_rad_s"]
    )
    assert c["bit_speed_max_over_setpoint"] == pytest.approx(c["bit_speed_max_rad_s"] / 9.42)
    report = (tmp_path / "out" / "report.md").read_text()
    assert "a baseline at the controlled run's mean speed" in report
    assert "| KPI | baseline | baseline_matched | controlled |" in report


def test_hil_in_process_runs_the_matched_baseline_as_the_ros_bench(tmp_path: Path) -> None:
    """A reference law that turns slower than the case (SoftTorque at a high impedance on the
    coarse K&N string): both loops add the baseline at the controlled run's mean speed, and
    every KPI of the three runs is the same in process as through ROS."""
    from drillstring_sim.hil.inprocess import run_in_process
    from drillstring_sim.hil.runner import run_scenario

    scenario = _short_scenario(
        tmp_path,
        "name: stiffer\n"
        f"case: {CASES / 's2_8_kyllingstad.yaml'}\n"
        f"overrides: {COARSE}\n"
        "duration_s: 3.0\nanalysis_start_s: 2.0\n"
        "controllers:\n  - node: softtorque_node\n    parameters: {impedance_factor: 5.0}\n"
        "gains: automatic\ntargets: {speed_tracking_max: 0.02, stable: true}\n",
        "stiffer",
    )
    scn = load_scenario(scenario)
    ros = run_scenario(scn, tmp_path / "ros", timeout_s=300, progress=lambda _: None)
    assert ros["controlled"]["comparison"]["baseline"]["same_speed"] is False
    mine = run_in_process(scn, tmp_path / "mine", log=lambda _t: None)
    assert list(mine["matched_baselines"]) == ["controlled"]
    _assert_same_kpis(mine, ros)
    assert mine["controlled"]["targets"]["speed_tracking_max"]["met"] is False
    report = (tmp_path / "mine" / "report.md").read_text()
    assert "| KPI | baseline | baseline_matched | controlled |" in report


def test_every_shipped_scenario_loads() -> None:
    """Every scenario file and sweep that ships is valid: its case, overrides, controller
    parameters (against each node's own table), nameplate keys and targets."""
    paths = sorted(SCENARIOS.glob("*.yaml")) + sorted(SCENARIOS.glob("sweeps/*.yaml"))
    assert len(paths) >= 7
    for path in paths:
        scn = load_scenario(path)
        assert scn.controllers and scn.gains and scn.analysis_start_s < scn.duration_s, path
        assert scn.targets, f"{path}: no targets"
    mismatch = load_scenario(SCENARIOS / "ahc_heave1_5_mismatch.yaml")
    assert len(mismatch.runs) == 5
    specs = mismatch.controllers_of(mismatch.runs[1])
    assert specs[0].parameters["nameplate_factors"] == [
        "compensator.initial_pressure_pa=1.2",
        "compensator.damping_coefficient=1.3",
    ]
    sweep = load_scenario(SCENARIOS / "sweeps" / "softtorque_only_s3_3_impedance.yaml")
    assert len(sweep.runs) == 15
    assert sweep.runs[0].parameters == {
        "softtorque_node": {"impedance_factor": 0.7, "mean_periods": 0.5}
    }


_OK = "duration_s: 5\ncontrollers: [{node: ahc_node}]\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("duration_s: 1\ncontrollers: [{node: nope}]\n", "controllers.0"),
        ("duration_s: -1\ncontrollers: [{node: ahc_node}]\n", "duration_s = -1"),
        ("duration_s: 5\nanalysis_start_s: 6\ncontrollers: [{node: ahc_node}]\n", "< duration_s"),
        ("duration_s: 5\ncase: missing.yaml\ncontrollers: [{node: ahc_node}]\n", "no such file"),
        ("duration_s: 5\nspeed: 3\ncontrollers: [{node: ahc_node}]\n", "unknown key(s) speed"),
        ("[1, 2", "not valid YAML"),
        (
            "duration_s: 5\ncontrollers: [{node: softtorque_node, parameters: "
            "{accel_max_rad_s: 3}}]\n",
            "unknown parameter(s) accel_max_rad_s of softtorque_node; known:",
        ),
        (
            "duration_s: 5\ncontrollers: [{node: ahc_node, parameters: {guard_factor: -1}}]\n",
            "guard_factor = -1 outside",
        ),
        ("duration_s: 5\ncontrollers: [{node: ahc_node, param: {}}]\n", "unknown key(s) param"),
        (_OK + "overrides: [numerics.dt=1]\n", "the case with its overrides"),
        (_OK + "nameplate: {compensator.pressure: 1.1}\n", "compensator.pressure"),
        (_OK + "variants: [{name: a, overrides: [platform.heave.amplitude_m=1]}]\n", "sensors"),
        (_OK + "variants: [{name: a}, {name: a}]\n", "variant names repeat"),
        (_OK + "variants: [{name: a, parameters: {softtorque_node: {}}}]\n", "map controller"),
        (_OK + "targets: {wob_heave_max: 1}\n", "targets: unknown wob_heave_max"),
        (_OK + "targets: {stable: false}\n", "must be true"),
        (_OK + "grid: {ahc_node.feedforward_gain: [0.5, 5.0]}\n", "feedforward_gain = 5.0"),
        (_OK + "grid: {a: [1]}\nvariants: [{name: b}]\n", "not both"),
        (
            "duration_s: 5\ncontrollers: [{node: softtorque_node, parameters: "
            "{speed_setpoint_rad_s: 6.0}}]\n",
            "differs from the case's top_drive.rotary_speed_rad_s",
        ),
    ],
)
def test_bad_scenarios_are_refused(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert message in str(info.value)


#: shipped scenarios whose results block is not generated yet, and why (each one's block must
#: say how to generate it; the list must shrink, never hide a block that has been generated)
PENDING_DOCS_BLOCKS: dict[str, str] = {
    "drill_stand": "issue 19: 2100 s in real time on the default mesh, needs a quiet host",
}


def test_docs_hold_a_generated_block_for_every_shipped_scenario() -> None:
    """docs/controllers.md: each shipped scenario's results are a block that `hil
    --write-docs` wrote (its command, commit and date first), none copied by hand; a pending
    one (PENDING_DOCS_BLOCKS) holds only the command that generates it."""
    text = (REPO / "docs" / "controllers.md").read_text()
    paths = sorted(SCENARIOS.glob("*.yaml")) + sorted(SCENARIOS.glob("sweeps/*.yaml"))
    names = set()
    for path in paths:
        name = load_scenario(path).name
        names.add(name)
        begin, end = f"<!-- hil:{name}:begin -->", f"<!-- hil:{name}:end -->"
        assert begin in text and end in text, name
        block = text.split(begin, 1)[1].split(end, 1)[0].strip()
        if name in PENDING_DOCS_BLOCKS:
            assert block.startswith("(run `drillstring-sim hil "), (name, block[:80])
            assert len(block.splitlines()) <= 3, f"{name}: results in a pending block"
            continue
        assert block.startswith("Generated by `drillstring-sim hil "), (name, block[:80])
        assert " at commit " in block.splitlines()[0], name
    assert set(PENDING_DOCS_BLOCKS) <= names, "a pending block of no shipped scenario"


def test_write_docs_replaces_the_block(tmp_path: Path) -> None:
    from drillstring_sim.hil.report import docs_block, write_docs

    docs = tmp_path / "c.md"
    docs.write_text(
        "head\n<!-- hil:x:begin -->\nold\n<!-- hil:x:end -->\n"
        "<!-- hil:kpi-definitions:begin -->\n<!-- hil:kpi-definitions:end -->\ntail\n"
    )
    base = {
        "stick_fraction": 0.4,
        "stick_slip_severity": 1.0,
        "bit_speed_max_over_setpoint": 2.0,
        "top_drive_speed_mean_rad_s": 5.0,
        "bit_speed_mean_rad_s": 5.0,
        "wob_std_n": 1.0,
        "wob_heave_amplitude_n": 1e4,
        "bounce_events": 0,
        "top_tension_range_n": 1.0,
        "stroke_range_m": 1.0,
        "active_force_range_n": 0.0,
        "surface_torque_max_nm": 1.0,
        "duration_s": 10.0,
        "wall_s": 3.0,
        "clock_mode": "fast",
        "lockstep_wait_for": [],
        "lockstep_timeouts": 0,
        "controllers": [],
        "commands_past_limits": 0,
    }
    ctl = {
        **base,
        "stick_fraction": 0.0,
        "clock_mode": "lockstep",
        "controllers": [{"node": "ahc_node"}],
        "lockstep_wait_for": ["compensator/force_cmd"],
        "comparison": {"baseline": {"speed_mismatch": 0.0, "same_speed": True}},
        "targets": {"stick_fraction_max": {"value": 0.0, "bound": 0.02, "met": True}},
        "targets_met": True,
    }
    result = {
        "scenario": "x",
        "scenario_file": "x.yaml",
        "case": None,
        "overrides": [],
        "analysis_window_s": [1.0, 11.0],
        "gains": "g",
        "targets": {"stick_fraction_max": 0.02},
        "command": "drillstring-sim hil --all --out o --write-docs",
        "measured": {"commit": "abc123", "date_utc": "d", "load_average": [1.0], "host_cpus": 2},
        "setpoint_rad_s": 5.0,
        "baseline": base,
        "controlled": ctl,
        "matched_baselines": {},
    }
    write_docs(docs, [result])
    text = docs.read_text()
    assert "old" not in text and text.startswith("head\n") and text.endswith("tail\n")
    assert docs_block(result) in text and "at commit abc123" in text
    assert "| stick_fraction | 0.4 | 0 | -100.0 % |" in text
    assert "| `bit_speed_max_over_setpoint` | bit speed maximum / the run's set-point |" in text
    with pytest.raises(ValueError, match="hil:y"):
        write_docs(docs, [{**result, "scenario": "y"}])
    # a drilling scenario's block holds its WOB step table and drill-off fit; a real-time
    # run's its pacing (a lockstep run's pacing says nothing about real time: left out)
    step = {"t_start_s": 350.0, "t_end_s": 550.0, "from_n": 6e4, "setpoint_n": 9e4,
            "overshoot_n": 450.0, "overshoot_pct": 0.5, "settling_s": 18.3,
            "mean_last_half_n": 89812.0, "mean_error_last_half_pct": -0.21,
            "rms_last_half_n": 1259.0}  # fmt: skip
    fit = {"t_lock_s": 320.0, "t_end_s": 520.0, "stiffness_n_m": 284405.0,
           "rotary_speed_rad_s": 5.0, "bit_radius_m": 0.1555,
           "configured": {"drilling_strength_pa": 5e7, "contact_wob_n": 1e4},
           "surface": {"drilling_strength_pa": 4.8e7, "strength_error_pct": -4.0,
                       "contact_wob_n": 1.1e4, "contact_error_n": 1e3, "r2": 0.999}}  # fmt: skip
    drilling = {**result, "controlled": {**ctl, "wob_steps": [step], "averaging_window_s": 6.4},
                "drilloff": fit}  # fmt: skip
    block = docs_block(drilling)
    assert "| 1 | 350.0 | 60.0 | 90.0 | 0.45 | 0.5 % | 18.3 |" in block
    assert "##### Drill-off test" in block and "| -4.0 % |" in block
    assert "Pacing" not in block
    paced = {**drilling, "real_time": True, "baseline": {**base, "pacing": {"rtf_min": 0.99}}}
    assert "##### Pacing (sim_node's diagnostics)" in docs_block(paced)


def test_hil_in_process_runs_the_variants_as_the_ros_bench(tmp_path: Path) -> None:
    """A scenario with variants (a noisy, delayed MRU; a nameplate that is off): in process
    each variant gets its sensors and its nameplate factors as the ROS nodes do, and every KPI
    of every run is the ROS bench's."""
    from drillstring_sim.hil.inprocess import run_in_process
    from drillstring_sim.hil.runner import run_scenario

    scenario = _short_scenario(
        tmp_path,
        "name: mismatch\n"
        f"case: {CASES / 's3_5_heave1_5.yaml'}\n"
        f"overrides: {COARSE}\n"
        "duration_s: 3.0\nanalysis_start_s: 1.0\n"
        "controllers:\n  - node: ahc_node\n"
        "variants:\n"
        "  - name: sensors_only\n"
        "    overrides: [sensors.mru_noise_m=0.01, sensors.mru_delay_s=0.05]\n"
        "  - name: kT+20_B-30\n"
        "    overrides: [sensors.mru_noise_m=0.01]\n"
        "    nameplate: {compensator.initial_pressure_pa: 1.2, "
        "compensator.damping_coefficient: 0.7}\n"
        "targets: {bounce_events_max: 0, stable: true}\n",
        "mismatch",
    )
    scn = load_scenario(scenario)
    ros = run_scenario(scn, tmp_path / "ros", timeout_s=300, progress=lambda _: None)
    mine = run_in_process(scn, tmp_path / "mine", log=lambda _t: None)
    assert list(mine["variants"]) == ["sensors_only", "kT+20_B-30"]
    _assert_same_kpis(mine, ros)
    a, b = (mine["variants"][n] for n in ("sensors_only", "kT+20_B-30"))
    assert b["nameplate"] == {
        "compensator.initial_pressure_pa": 1.2,
        "compensator.damping_coefficient": 0.7,
    }
    assert a["wob_heave_amplitude_n"] != b["wob_heave_amplitude_n"]  # the nameplate acts
    report = (tmp_path / "mine" / "report.md").read_text()
    assert "Robustness: 2 controlled runs against one baseline" in report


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
    n_lines = len(stream.getvalue().splitlines())
    progress.close()  # ended early (an error): the last state it reached
    last = stream.getvalue().splitlines()[-1]
    assert last.startswith("hil x: controlled: model time 12.3 of 40 s, RTF 1.23"), last
    assert len(stream.getvalue().splitlines()) == n_lines + 1
    done = RunProgress("hil x: baseline", 40.0, log, stream=stream)
    done.close(completed=True)  # the runner says "done in ..." itself: no second line
    assert done.model_t_s == 40.0
