"""The Gymnasium environments (drillstring_sim.envs): the API checker, seeded determinism, bad
actions, and a reference controller driven through the env reproducing its in-process KPIs.

Coarse meshes (100 m elements) and a few seconds of simulated time.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from drillstring_sim.envs import ENV_IDS, DrillStringEnv, EpisodeOver  # noqa: E402

COARSE = ["numerics.element_length_m=100"]


def _make(env_id: str, **kwargs) -> DrillStringEnv:
    env = gym.make(env_id, overrides=COARSE, episode_s=2.0, **kwargs)
    return env.unwrapped


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_env_checker_passes(env_id: str) -> None:
    from gymnasium.utils.env_checker import check_env

    env = _make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    # the only remarks: physical action units and unbounded observations (as MuJoCo's envs)
    texts = [str(w.message) for w in caught]
    assert all("normalized space" in t or "infinity" in t for t in texts), texts
    assert env.spec is not None and env.spec.id == env_id


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_reset_with_a_seed_is_deterministic_and_episodes_repeat(env_id: str) -> None:
    env = _make(env_id)
    runs = []
    for _ in range(2):
        obs, info = env.reset(seed=7)
        env.action_space.seed(7)
        trace = [obs]
        while True:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            trace.append(np.append(obs, reward))
            if terminated or truncated:
                break
        assert truncated and not terminated and info["periods"] == 200
        runs.append(np.concatenate(trace))
    assert np.array_equal(runs[0], runs[1])
    with pytest.raises(EpisodeOver, match="call reset"):
        env.step(env.action_space.sample())


def test_observations_are_surface_signals_unless_the_rig_has_downhole_data() -> None:
    env = _make("drillstring_sim/StickSlip-v0")
    assert env.observation_names == ("top_drive_speed_rad_s", "surface_torque_nm")
    obs, _info = env.reset()
    sample = env.loop.last
    assert obs.tolist() == [
        sample.out.rotary_speed_rad_s,
        sample.out.top_torque_nm,
    ]  # exactly what joint_states carries, no bit speed, no WOB
    deep = _make("drillstring_sim/HeaveWOB-v0", downhole=True)
    assert deep.observation_names[-2:] == ("bit_speed_rad_s", "wob_n")
    obs, _ = deep.reset()
    assert obs[-1] == deep.loop.last.out.wob_n and obs.shape == (6,)
    assert _make("drillstring_sim/HeaveWOB-v0").observation_space.shape == (4,)


@pytest.mark.parametrize(
    ("action", "text"),
    [
        ([math.nan], "is not finite"),
        ([30.0], "outside the action space"),
        ([-1.0], "outside the action space"),
        ([1.0, 2.0], "expected shape (1,)"),
        ("fast", "not an array of numbers"),
    ],
)
def test_a_bad_action_is_a_clear_error_and_the_episode_goes_on(action, text: str) -> None:
    env = _make("drillstring_sim/StickSlip-v0")
    env.reset(seed=0)
    env.step([5.0])
    t = env.sim.t_s
    with pytest.raises(ValueError) as info:
        env.step(action)
    assert text in str(info.value)
    assert env.sim.t_s == t  # nothing was stepped
    obs, _reward, terminated, _truncated, _ = env.step([5.0])  # the simulator is alive
    assert np.all(np.isfinite(obs)) and not terminated


def test_a_model_failure_terminates_the_episode_and_reset_brings_it_back() -> None:
    from drillstring_sim.model import SolverError

    env = _make("drillstring_sim/HeaveWOB-v0")
    env.reset(seed=0)
    real = env.sim.advance

    def failing(inputs):
        raise SolverError("diverged (test)", env.sim.t_s)

    env.sim.advance = failing
    obs, _reward, terminated, truncated, info = env.step([0.0])
    assert terminated and not truncated and "diverged (test)" in info["error"]
    with pytest.raises(EpisodeOver):
        env.step([0.0])
    env.sim.advance = real
    obs, info = env.reset(seed=0)
    assert info["periods"] == 1 and np.all(np.isfinite(obs))
    assert not env.step([0.0])[2]


def test_control_period_reward_weights_and_randomize() -> None:
    env = _make(
        "drillstring_sim/HeaveWOB-v0",
        control_period_s=0.05,
        reward_weights={"stroke": 0.0},
        randomize={"platform.heave.amplitude_m": (0.5, 1.5)},
    )
    env.reset(seed=3)
    _, _, _, _, info = env.step([0.0])
    assert info["periods"] == 6  # the first period, then one control period of 5
    amp = env.cfg.platform.heave.amplitude_m
    env.reset(seed=3)
    assert env.cfg.platform.heave.amplitude_m == amp and 0.5 <= amp <= 1.5
    env.reset(seed=4)
    assert env.cfg.platform.heave.amplitude_m != amp
    with pytest.raises(ValueError, match="unknown weight 'bit'"):
        _make("drillstring_sim/HeaveWOB-v0", reward_weights={"bit": 1.0})
    with pytest.raises(ValueError, match="whole number of output periods"):
        _make("drillstring_sim/HeaveWOB-v0", control_period_s=0.015)


SCENARIOS = {
    "stick_slip": (
        "name: st\ncase: {cases}/s2_8_kyllingstad.yaml\noverrides: {coarse}\nduration_s: 4.0\n"
        "analysis_start_s: 1.0\ncontrollers:\n  - node: softtorque_node\n"
        "    parameters: {{accel_max_rad_s2: 2.0}}\n"
    ),
    "heave_wob": (
        "name: ahc\ncase: {cases}/s3_5_heave1_5.yaml\noverrides: {coarse}\nduration_s: 4.0\n"
        "analysis_start_s: 1.0\ncontrollers:\n  - node: ahc_node\n"
    ),
}


@pytest.mark.parametrize("task", sorted(SCENARIOS))
def test_a_reference_controller_through_the_env_reproduces_its_in_process_kpis(
    tmp_path: Path, task: str
) -> None:
    from drillstring_sim.closedloop import reference_laws
    from drillstring_sim.hil.inprocess import run_in_process, scenario_controllers
    from drillstring_sim.hil.scenario import load_scenario

    cases = Path(__file__).resolve().parents[1] / "config" / "cases"
    path = tmp_path / "scenario.yaml"
    path.write_text(SCENARIOS[task].format(cases=cases, coarse=COARSE))
    scn = load_scenario(path)
    reference = run_in_process(scn, tmp_path / "hil", report=False, log=lambda _t: None)

    env = DrillStringEnv(scn, task)
    (law,) = reference_laws(env.cfg, scenario_controllers(scn))
    key = law.COMMANDS[0]
    obs, info = env.reset(seed=0)  # the first period runs the neutral command: the law's first
    assert env.loop.last.applied[env.action_names[0]] == law.initial_command()[key]
    while True:
        m = dict(zip(env.observation_names, obs.tolist(), strict=True))
        command = law.update(info["t_s"], m)[key]
        obs, _, terminated, truncated, info = env.step([command])
        if terminated or truncated:
            break
    mine = env.kpis()
    for name, value in reference["controlled"].items():
        if name in mine:
            assert mine[name] == value or (value != value and mine[name] != mine[name]), name


def test_the_docs_example_compares_a_controller_and_a_random_policy() -> None:
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[1] / "docs" / "examples" / "gym_compare.py"
    out = subprocess.run(
        [
            sys.executable,
            str(script),
            *("--episode-s", "3", "--analysis-start-s", "1"),
            *("--set", "numerics.element_length_m=100"),
        ],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    rows = [
        ln
        for ln in out.stdout.splitlines()
        if ln.startswith("| ") and not ln.startswith("| policy |")
    ]
    assert [r.split("|")[1].strip() for r in rows] == [
        "stiff top drive (set-point)",
        "random policy",
        "SoftTorque (control/softtorque.py)",
    ]
