"""The documented targets of the shipped HIL scenarios, asserted (slow: `make test-slow`).

Each scenario runs as `drillstring-sim hil` runs it, on the mesh it ships with (the scenario
file's overrides), 120 s simulated, lockstep; every target of its file (the same numbers
docs/controllers.md prints: stick fraction, severity and WOB heave reductions against each
baseline, bounce, stroke, speed tracking, stability) must be met, and no command may go past the
plant's limits. About 4-8 min per scenario on two cores (the controlled lockstep runs near real
time); the robustness scenario runs five controlled runs.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from drillstring_sim.hil.runner import controlled_runs, run_scenario
from drillstring_sim.hil.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "config" / "scenarios"

pytestmark = [pytest.mark.slow, pytest.mark.timeout(5400)]


def _assert_targets(name: str, tmp_path: Path, in_process: bool = False) -> None:
    scn = load_scenario(SCENARIOS / f"{name}.yaml")
    if in_process:
        from drillstring_sim.hil.inprocess import run_in_process

        result = run_in_process(scn, tmp_path / name, log=print)
    else:
        result = run_scenario(scn, tmp_path / name, timeout_s=2400, progress=print)
    unmet = []
    for run, entry in controlled_runs(result).items():
        if not in_process:  # (in process there is no lockstep to time out)
            assert entry["lockstep_timeouts"] == 0, run
        assert entry["commands_past_limits"] == 0, (run, entry["commands_past_limits"])
        unmet += [
            f"{run}: {target} = {t['value']} (bound {t['bound']})"
            for target, t in entry["targets"].items()
            if not t["met"]
        ]
    assert set(scn.targets) <= set(next(iter(controlled_runs(result).values()))["targets"])
    assert not unmet, "\n".join(unmet)
    assert result["targets_met"]


@pytest.mark.parametrize("name", ["softtorque_kn", "softtorque_s3_3", "ahc_heave1_5"])
def test_target_scenario(name: str, tmp_path: Path) -> None:
    _assert_targets(name, tmp_path)


def test_robustness_to_plant_mismatch(tmp_path: Path) -> None:
    """ahc_heave1_5_mismatch: 1 cm MRU noise, 50 ms delay, k_T +-20 %, B +-30 %: at least
    50 % WOB heave reduction, no bounce, the stroke inside its limits, never unstable. In
    process (`hil --in-process`): its five controlled runs through ROS took 16 min of the slow
    suite, and the in-process loop gives the ROS lockstep's commands and outputs bit for bit
    (tests/test_hil.py, the docs' robustness table); the three scenarios above keep the ROS
    path."""
    _assert_targets("ahc_heave1_5_mismatch", tmp_path, in_process=True)
