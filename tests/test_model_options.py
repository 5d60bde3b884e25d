"""The model's configuration options beyond the paper's default path: start from steady
rotation, PI top drive, compensator end stops and rigid top, torsion damping reference, and the
one-way coupling modes (docs/model.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_sim.config import load_config
from drillstring_sim.model import Simulator, StaticSolveError, StepInputs

pytestmark = pytest.mark.timeout(300)

COARSE = ["numerics.element_length_m=50"]


def _run(overrides: list[str], seconds: float, inputs: StepInputs | None = None):
    sim = Simulator(load_config(None, COARSE + overrides))
    outs = [sim.advance(inputs) for _ in range(round(seconds / sim.output_period_s))]
    return sim, outs


def test_steady_rotation_start_slips_at_the_rotary_speed() -> None:
    """MODEL_NOTES §10 option: pre-twisted, spinning at Omega, the bit slipping from t = 0, with
    the surface torque of the slip torque plus the fluid drag (no wind-up from rest)."""
    sim, outs = _run(
        ["numerics.initial_state=steady_rotation", "platform.heave.amplitude_m=0"], 0.5
    )
    om = sim.cfg.top_drive.rotary_speed_rad_s
    speeds = np.array([o.bit_speed_rad_s for o in outs])
    assert not outs[0].stick
    assert np.all(np.abs(speeds - om) < 0.3 * om)
    br = sim.cfg.bit_rock
    mu = br.coulomb_friction + (br.static_friction - br.coulomb_friction) * math.exp(
        -br.decay_s_rad * om
    )
    slip = mu * br.bit_radius_m * br.wob_static_n
    expected = slip + sim.info.fluid_drag_torque_nm
    assert outs[0].top_torque_nm == pytest.approx(expected, rel=0.1)
    # the static start instead begins stuck, at rest
    _, outs_static = _run([], 0.05)
    assert outs_static[0].stick and abs(outs_static[0].bit_speed_rad_s) < 1e-9


def test_pi_top_drive_tracks_the_command_within_its_torque_limit() -> None:
    limit = 15000.0
    _sim, outs = _run(
        [
            "top_drive.mode=pi",
            f"top_drive.torque_limit_nm={limit}",
            "numerics.initial_state=steady_rotation",
        ],
        3.0,
        StepInputs(rotary_speed_rad_s=7.0),
    )
    torques = np.array([o.top_torque_nm for o in outs])
    assert np.all(np.abs(torques) <= limit + 1e-6)
    top = np.array([o.rotary_speed_rad_s for o in outs])
    assert abs(np.mean(top[-50:]) - 7.0) < 0.5
    assert outs[-1].rotary_speed_cmd_rad_s == pytest.approx(7.0)


def test_compensator_end_stops_are_hit_and_reported() -> None:
    _, free = _run(["platform.heave.amplitude_m=1.0", "platform.heave.period_s=4"], 2.0)
    assert not any(o.stroke_limit_hit for o in free)
    stroke = max(abs(o.stroke_m) for o in free)
    lim = 0.5 * stroke
    _, stop = _run(
        [
            "platform.heave.amplitude_m=1.0",
            "platform.heave.period_s=4",
            f"compensator.stroke_limits_m=[{-lim}, {lim}]",
        ],
        2.0,
    )
    assert any(o.stroke_limit_hit for o in stop)
    assert max(abs(o.stroke_m) for o in stop) < stroke


def test_rigid_top_follows_the_heave() -> None:
    """compensator.enabled=false: w_top = w_platform (prescribed), stroke zero, and the hook
    load is the reaction."""
    sim, outs = _run(["compensator.enabled=false"], 1.0)
    for o in outs[::10]:
        assert o.top_displacement_m == pytest.approx(-o.heave_m, abs=1e-9)
        assert o.stroke_m == pytest.approx(0.0, abs=1e-9)
    assert outs[0].top_tension_n == pytest.approx(sim.info.hook_load_static_n, rel=0.05)


def test_relative_torsion_damping_removes_the_drag_torque() -> None:
    """damping.torsion_reference=relative: the rigid spin is not damped, so the surface torque
    of a steadily rotating string drops by the fluid drag alpha m4 Omega."""
    common = ["numerics.initial_state=steady_rotation", "platform.heave.amplitude_m=0"]
    sim_a, abs_out = _run(common, 0.2)
    _, rel_out = _run([*common, "damping.torsion_reference=relative"], 0.2)
    drop = abs_out[-1].top_torque_nm - rel_out[-1].top_torque_nm
    assert drop == pytest.approx(sim_a.info.fluid_drag_torque_nm, rel=0.25)


def test_one_way_modes() -> None:
    """i2 runs the paper's case; i1 (no tension stiffness laterally) cannot carry the current
    and says so; without lateral loads it runs."""
    _, outs = _run(["numerics.coupling=i2"], 0.5)
    assert all(np.isfinite(o.wob_n) for o in outs)
    with pytest.raises(StaticSolveError, match="no tension stiffness"):
        Simulator(load_config(None, [*COARSE, "numerics.coupling=i1"]))
    calm = [
        "sea.current.enabled=false",
        "platform.drift.mean_m=0",
        "platform.drift.amplitude_m=0",
        "sea.waves.enabled=false",
    ]
    for mode in ("i1", "linear"):
        _, outs = _run([f"numerics.coupling={mode}", *calm], 0.3)
        assert all(np.isfinite(o.wob_n) for o in outs)
