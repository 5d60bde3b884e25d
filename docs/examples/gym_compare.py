"""A controller and a random policy through the Gymnasium environment, compared.

    python docs/examples/gym_compare.py [--episode-s 120] [--set numerics.element_length_m=50]

Three policies drive ``drillstring_sim/StickSlip-v0`` (the Kyllingstad & Nessjoen string of
scenario softtorque_kn): the stiff top drive (the set-point, constant), a uniformly random
rotary speed command, and SoftTorque, the reference control law, fed from the observation (the
top-drive speed and the surface torque) and the sample time in ``info``. It prints one markdown
table: the episode's return and the KPIs of ``drillstring-sim hil`` (docs/controllers.md).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import drillstring_sim.envs  # noqa: F401  (registers the ids)
from drillstring_sim.closedloop import reference_laws
from drillstring_sim.hil.inprocess import scenario_controllers


def episode(env: gym.Env, policy, seed: int = 0) -> tuple[float, dict]:
    """One episode of ``policy(obs, info) -> action``; (return, the hil KPIs)."""
    obs, info = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += reward
        done = terminated or truncated
    return total, env.unwrapped.kpis()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episode-s", type=float, default=None, help="default: 120 s")
    parser.add_argument("--analysis-start-s", type=float, default=None, help="default: 60 s")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    env = gym.make("drillstring_sim/StickSlip-v0", episode_s=args.episode_s, overrides=args.set)
    base = env.unwrapped
    setpoint = np.array([base.cfg.top_drive.rotary_speed_rad_s])  # the stiff drive
    (law,) = reference_laws(base.cfg, scenario_controllers(base.scenario))
    names = base.observation_names

    def softtorque(obs, info):
        m = dict(zip(names, obs.tolist(), strict=True))
        return [law.update(info["t_s"], m)["rotary_speed_cmd_rad_s"]]

    env.action_space.seed(0)
    policies = {
        "stiff top drive (set-point)": lambda obs, info: setpoint,
        "random policy": lambda obs, info: env.action_space.sample(),
        "SoftTorque (control/softtorque.py)": softtorque,
    }
    if args.analysis_start_s is not None:  # a shortened episode: an earlier KPI window
        base.scenario = type(base.scenario)(
            **{**vars(base.scenario), "analysis_start_s": args.analysis_start_s}
        )
    commit = subprocess.run(
        ["git", "-C", str(Path(__file__).parent), "rev-parse", "--short", "HEAD"],
        capture_output=True,
        text=True,
    ).stdout.strip()
    print(
        f"`{' '.join(['python docs/examples/gym_compare.py', *sys.argv[1:]])}`"
        f" at commit {commit or 'unknown'}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
        f"; {base.episode_periods} steps of {base.control_period_s * 1e3:g} ms, KPIs over "
        f"t >= {base.scenario.analysis_start_s:g} s\n"
    )
    print(
        "| policy | return | stick_fraction | stick_slip_severity | bit_speed_max_over_setpoint |"
    )
    print("|---|---:|---:|---:|---:|")
    for name, policy in policies.items():
        ret, kpis = episode(env, policy)
        print(
            f"| {name} | {ret:.1f} | {kpis['stick_fraction']:.3f} | "
            f"{kpis['stick_slip_severity']:.3f} | {kpis['bit_speed_max_over_setpoint']:.3f} |"
        )


if __name__ == "__main__":
    main()
