"""Drilling ahead (issue 19): the moving rock surface and its cutting law, the drawworks.

* the cutting law of Detournay & Defourny (1992) and the rock surface of A30 (bitrock.py);
* the block as a speed-controlled drive with its end stops (drawworks.py);
* the simulator drilling: steady drilling against the law, pick-up off bottom and set-down
  (tagging bottom), stick and reverse rotation cut nothing, the top hanging from the block,
  the end stops, bad block commands, snapshots.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_sim.config import ConfigError, load_config
from drillstring_sim.model import Simulator, StepInputs
from drillstring_sim.model.bitrock import (
    cut_step,
    depth_of_cut,
    mechanical_specific_energy,
    penetration_rate,
    rop_gain,
    weight_on_bit,
)
from drillstring_sim.model.drawworks import (
    AT_LOWER_END,
    AT_NO_END,
    AT_UPPER_END,
    block_at,
    block_step,
)

pytestmark = pytest.mark.timeout(300)

A = 0.1555  # bit radius of Table 4 (m)
S = 5.0e7  # the default drilling strength (Pa)
COARSE = ["numerics.element_length_m=50"]
# steady drilling: no heave, no drift oscillation, fast rotation (no stick-slip), pre-twisted
STEADY = [
    *COARSE,
    "platform.heave.amplitude_m=0",
    "platform.drift.amplitude_m=0",
    "top_drive.rotary_speed_rad_s=15",
    "numerics.initial_state=steady_rotation",
    "bit_rock.penetration.model=detournay",
    "drawworks.enabled=true",
]


def feed_at(wob_n: float, speed_rad_s: float, contact_wob_n: float = 0.0) -> float:
    """The block velocity (up positive) that drills at ``wob_n``: minus the law's ROP."""
    return -speed_rad_s * (wob_n - contact_wob_n) / (2.0 * math.pi * A * S)


# -- the cutting law -----------------------------------------------------------------------------
def test_the_cutting_law_and_its_threshold() -> None:
    gain = rop_gain(A, S)
    assert gain == pytest.approx(1.0 / (2.0 * math.pi * A * S))
    # ROP = omega (W - W_f) / (2 pi a S): 10 rad/s, 90 kN over a 10 kN contact force
    assert penetration_rate(10.0, 9.0e4, gain, 1.0e4) == pytest.approx(10.0 * 8.0e4 * gain)
    # the depth of cut per revolution is ROP / (omega / 2 pi) = (W - W_f) / (a S)
    rop = penetration_rate(10.0, 9.0e4, gain, 1.0e4)
    assert 2.0 * math.pi * rop / 10.0 == pytest.approx(depth_of_cut(9.0e4, A, S, 1.0e4))
    # nothing is cut below the contact force, in stick, in reverse, or off bottom
    assert penetration_rate(10.0, 9.0e3, gain, 1.0e4) == 0.0
    assert penetration_rate(0.0, 9.0e4, gain, 1.0e4) == 0.0
    assert penetration_rate(-3.0, 9.0e4, gain, 1.0e4) == 0.0
    assert penetration_rate(10.0, 0.0, gain, 0.0) == 0.0
    assert depth_of_cut(5.0e3, A, S, 1.0e4) == 0.0
    # Teale: W/A + 2 pi N T / (A ROP), here over one second
    w, t, om = 8.0e4, 6.0e3, 5.0
    rop = penetration_rate(om, w, gain, 0.0)
    teale = w / (math.pi * A * A) + om * t / (math.pi * A * A * rop)
    assert mechanical_specific_energy(w, t * om * 1.0, rop * 1.0, A) == pytest.approx(teale)


def test_the_rock_surface_moves_the_spring_of_a30() -> None:
    """W_b = max(0, k_c (w_bit - z_r)) with z_r = w_ref - W_b0 / k_c: the rock surface
    drilled by ``drilled`` moves the whole law by that much."""
    kc, wb0, w_ref = 2.0e7, 8.0e4, 1.5
    z_r = w_ref - wb0 / kc
    for drilled in (0.0, 0.01, 2.5):
        for w in (z_r + drilled - 0.01, z_r + drilled + 0.001, z_r + drilled + 0.004):
            wob, slope = weight_on_bit(w, w_ref + drilled, wb0, kc)
            assert wob == pytest.approx(max(0.0, kc * (w - z_r - drilled)), abs=1e-6)
            assert slope == (kc if wob > 0.0 else 0.0)


def test_a_step_cuts_by_the_law_and_not_in_stick_or_reverse() -> None:
    gain, dt = rop_gain(A, S), 1e-3
    kc, wb0, w_ref = 2.0e7, 8.0e4, 1.5
    args = (w_ref, wb0, kc, A, 0.8, 0.5, 0.9, gain, 1.0e4, dt)
    cut, forward, work, wob = cut_step(w_ref + 5e-4, 12.0, False, 1.0, *args)
    assert wob == pytest.approx(wb0 + kc * 5e-4)
    assert cut == pytest.approx(dt * penetration_rate(12.0, wob, gain, 1.0e4))
    assert forward == pytest.approx(12.0 * dt)
    mu = 0.5 + 0.3 * math.exp(-0.9 * 12.0)
    assert work == pytest.approx(mu * A * wob * 12.0 * dt)  # T_b omega dt (eq 45 slip)
    stuck = cut_step(w_ref + 5e-4, 0.0, True, 1.0, *args)
    assert stuck[:3] == (0.0, 0.0, 0.0)
    back = cut_step(w_ref + 5e-4, -2.0, False, -1.0, *args)
    assert back[0] == 0.0 and back[1] == 0.0 and back[2] > 0.0  # reverse: friction work only
    lifted = cut_step(w_ref - 0.01, 12.0, False, 1.0, *args)
    assert lifted[0] == 0.0 and lifted[3] == 0.0 and lifted[2] == 0.0


# -- the drawworks ---------------------------------------------------------------------------
def _drive(x, v, commands, dt=1e-3, v_max=1.0, a_max=0.5, lo=0.0, hi=30.0):
    xs, vs, accs, hits = [], [], [], []
    for cmd in commands:
        x, v, acc, hit = block_step(x, v, cmd, dt, v_max, a_max, lo, hi)
        xs.append(x)
        vs.append(v)
        accs.append(acc)
        hits.append(hit)
    return np.array(xs), np.array(vs), np.array(accs), hits


def test_the_block_ramps_to_its_command_within_the_limits() -> None:
    x, v, acc, hits = _drive(10.0, 0.0, [0.4] * 2000)
    assert np.all(np.abs(acc) <= 0.5 * (1 + 1e-9))
    assert v[799] == pytest.approx(0.4) and np.all(v[800:] == v[-1])  # 0.4 m/s after 0.8 s
    assert np.all(np.diff(x) > 0.0) and hits.count(AT_NO_END) == len(hits)
    # the position is the trapezoidal integral of the velocity
    assert x[-1] == pytest.approx(10.0 + 0.5 * 0.4 * 0.8 + 0.4 * 1.2, rel=1e-9)
    # beyond the speed limit: driven at the limit
    _, v, _, _ = _drive(5.0, 0.0, [-7.0] * 3000)
    assert v.min() == pytest.approx(-1.0) and np.all(v >= -1.0)
    # a constant-acceleration step: the substep path ends where the step does
    x1, v1, a1, _ = block_step(3.0, 0.2, 1.0, 0.01, 1.0, 0.5, 0.0, 30.0)
    assert block_at(3.0, 0.2, a1, 0.01) == pytest.approx((x1, v1), rel=1e-12)


@pytest.mark.parametrize(
    ("start", "command", "end", "hit"),
    [(25.0, 1.0, 30.0, AT_UPPER_END), (4.0, -1.0, 0.0, AT_LOWER_END)],
)
def test_the_ends_of_the_travel_stop_the_block(start, command, end, hit) -> None:
    """Full speed towards an end: the block brakes at the acceleration limit and stops on the
    end exactly, never beyond it; then the command is held at zero there (hit reported)."""
    x, v, acc, hits = _drive(start, 0.0, [command] * 20000)
    assert np.all((x >= 0.0) & (x <= 30.0))
    assert x[-1] == end and v[-1] == 0.0
    assert np.max(np.abs(acc)) <= 0.5 * (1 + 1e-6)  # braking within the drive's limit
    first = hits.index(hit)
    assert x[first] == end and all(h == hit for h in hits[first:])
    assert np.max(np.abs(v)) == pytest.approx(1.0)  # it got to full speed on the way
    # away from the end again, at once
    x2, _, _, hits2 = _drive(end, 0.0, [-command] * 100)
    assert abs(x2[-1] - end) > 0.0 and hits2.count(AT_NO_END) == 100


def test_a_block_moving_down_reverses_before_the_lower_end() -> None:
    x, _, acc, _ = _drive(1.5, -1.0, [1.0] * 10000)
    assert x.min() >= 0.0 and x.min() == pytest.approx(1.5 - 1.0, abs=2e-3)  # v^2 / (2 a)
    assert np.max(np.abs(acc)) <= 0.5 * (1 + 1e-9)


# -- the simulator drilling --------------------------------------------------------------------
def _run(sim: Simulator, seconds: float, inputs: StepInputs | None = None) -> list:
    return [sim.advance(inputs) for _ in range(round(seconds / sim.output_period_s))]


@pytest.mark.parametrize("compensator", [False, True])
def test_steady_drilling_follows_the_law(compensator: bool) -> None:
    """The block feeds at the law's ROP for 80 kN: the WOB stays there, the hole deepens at
    the feed rate, and the simulated ROP equals the law's value for the mean WOB and mean bit
    speed within 2 % (the issue's target); MSE is Teale's from the outputs."""
    wf = 1.0e4
    cfg = load_config(
        None,
        [
            *STEADY,
            f"compensator.enabled={str(compensator).lower()}",
            f"bit_rock.penetration.contact_wob_n={wf}",
            f"drawworks.block_velocity_m_s={feed_at(8.0e4, 15.0, wf)}",
        ],
    )
    sim = Simulator(cfg)
    outs = _run(sim, 12.0)
    late = outs[len(outs) // 3 :]
    wob = np.array([o.wob_n for o in late])
    speed = np.array([o.bit_speed_rad_s for o in late])
    assert not any(o.stick for o in late) and wob.min() > wf
    duration = late[-1].t_s - outs[len(outs) // 3 - 1].t_s
    rop_sim = (late[-1].hole_depth_m - outs[len(outs) // 3 - 1].hole_depth_m) / duration
    rop_law = speed.mean() * (wob.mean() - wf) / (2.0 * math.pi * A * S)
    assert rop_sim == pytest.approx(rop_law, rel=0.02)
    assert rop_sim == pytest.approx(-feed_at(8.0e4, 15.0, wf), rel=0.02)
    assert wob.mean() == pytest.approx(8.0e4, rel=0.02)
    # the per-period ROP is the hole's rate; the depth of cut the law's
    assert np.mean([o.rop_m_s for o in late]) == pytest.approx(rop_sim, rel=1e-6)
    doc = np.mean([o.depth_of_cut_m for o in late])
    assert doc == pytest.approx((wob.mean() - wf) / (A * S), rel=0.02)
    torque = np.array([o.bit_torque_nm for o in late])
    teale = wob.mean() / (math.pi * A * A) + np.mean(torque * speed) / (math.pi * A * A * rop_sim)
    assert np.mean([o.mse_pa for o in late]) == pytest.approx(teale, rel=0.02)
    # on bottom the bit sits in the rock by W / k_c (the WOB of the period's last step, before
    # that step's cut moved the rock on); the block went down by the hole drilled
    last = late[-1]
    lag = last.rop_m_s * sim.dt_s
    assert last.bit_depth_m - last.hole_depth_m == pytest.approx(last.wob_n / 2.0e7 - lag, abs=lag)
    drilled = last.hole_depth_m - outs[0].hole_depth_m
    assert 28.0 - last.block_position_m == pytest.approx(drilled, rel=0.05)


def test_pick_up_off_bottom_and_set_down_again() -> None:
    """Drilling, the block picks the bit up off bottom (W_b = 0, the rock surface stays),
    holds, and sets it down again: the bit tags bottom where it left it and drills on."""
    cfg = load_config(
        None,
        [*STEADY, "compensator.enabled=false", f"drawworks.block_velocity_m_s={feed_at(8e4, 15)}"],
    )
    sim = Simulator(cfg)
    _run(sim, 2.0)
    up = _run(sim, 2.0, StepInputs(block_velocity_m_s=0.3))
    hold = _run(sim, 2.0, StepInputs(block_velocity_m_s=0.0))
    down = _run(sim, 6.0, StepInputs(block_velocity_m_s=-0.1))
    hole = hold[0].hole_depth_m
    assert hole > up[0].hole_depth_m  # it cut on while the WOB fell
    assert all(o.wob_n == 0.0 and o.bounce and o.rop_m_s == 0.0 for o in hold)
    assert all(o.hole_depth_m == hole for o in hold)  # z_r stays
    assert all(o.bit_depth_m < hole - 0.05 for o in hold)  # (the string rings axially)
    assert all(o.mse_pa == 0.0 for o in hold)
    tag = next(i for i, o in enumerate(down) if o.wob_n > 0.0)
    assert tag > 0 and down[tag - 1].bit_depth_m < hole <= down[tag].bit_depth_m
    assert down[tag - 1].hole_depth_m == hole
    assert down[-1].wob_n > 0.0 and down[-1].hole_depth_m > hole  # drilling again


def test_stick_and_reverse_rotation_cut_nothing() -> None:
    """One step per period: a stuck bit cuts nothing (ROP and depth of cut 0, the hole
    unchanged), a slipping bit cuts; driven backwards the bit cuts nothing on bottom."""
    cfg = load_config(
        None,
        [
            *COARSE,
            "numerics.output_period_s=0.001",
            "bit_rock.penetration.model=detournay",
        ],
    )
    sim = Simulator(cfg)
    outs = _run(sim, 11.0)  # stuck from the start, slipping 5.5-9.6 s, stuck again
    stuck = [i for i, o in enumerate(outs) if o.stick]
    slipping = [o for o in outs if not o.stick and o.bit_speed_rad_s > 0.5]
    assert len(stuck) > 100 and len(slipping) > 100
    for i in stuck[1:]:
        o = outs[i]
        assert o.rop_m_s == 0.0 and o.depth_of_cut_m == 0.0 and o.mse_pa == 0.0
        assert o.hole_depth_m == outs[i - 1].hole_depth_m
    assert all(o.rop_m_s > 0.0 for o in slipping)
    back = _run(sim, 12.0, StepInputs(rotary_speed_rad_s=-6.0))  # unwinds, winds back: slips
    reverse = [o for o in back if o.reverse and o.wob_n > 0.0]
    assert len(reverse) > 100
    assert all(o.rop_m_s == 0.0 and o.depth_of_cut_m == 0.0 for o in reverse)
    assert reverse[-1].hole_depth_m == reverse[0].hole_depth_m


def test_the_top_hangs_from_the_block() -> None:
    """Without a compensator the top follows heave and block travel exactly; with one, the
    stroke is measured from the block (top = heave + travel + stroke)."""
    for comp in ("false", "true"):
        cfg = load_config(None, [*COARSE, "drawworks.enabled=true", f"compensator.enabled={comp}"])
        sim = Simulator(cfg)
        outs = _run(sim, 1.5, StepInputs(block_velocity_m_s=0.4))
        for o in outs:
            travel = o.block_position_m - 28.0
            if comp == "false":
                assert o.top_displacement_m == -o.heave_m - travel
            else:
                assert o.stroke_m == pytest.approx(o.top_displacement_m + o.heave_m + travel)
        assert outs[-1].block_position_m > 28.3 and outs[-1].block_velocity_m_s == 0.4


def test_the_upper_end_stops_the_block_with_one_warning() -> None:
    cfg = load_config(None, [*COARSE, "drawworks.enabled=true", "compensator.enabled=false"])
    sim = Simulator(cfg)
    outs = _run(sim, 6.0, StepInputs(block_velocity_m_s=1.0))
    assert outs[-1].block_position_m == 30.0 and outs[-1].block_velocity_m_s == 0.0
    assert max(o.block_position_m for o in outs) == 30.0
    assert outs[-1].block_end_stop and not outs[0].block_end_stop
    warned = [w for w in outs[-1].warnings if "upper end of its travel" in w]
    assert len(warned) == 1
    assert all(np.isfinite(o.top_tension_n) for o in outs)


def test_bad_block_commands_are_refused_or_limited_never_fatal() -> None:
    cfg = load_config(None, [*COARSE, "drawworks.enabled=true"])
    sim = Simulator(cfg)
    _run(sim, 0.5, StepInputs(block_velocity_m_s=-0.2))
    for bad in (math.nan, math.inf, "fast"):
        out = sim.advance(StepInputs(block_velocity_m_s=bad))  # type: ignore[arg-type]
        assert math.isfinite(out.block_velocity_m_s)
    assert any("not a finite number" in w for w in out.warnings)
    assert out.block_velocity_m_s == pytest.approx(-0.2)  # the last good command holds
    out = _run(sim, 1.0, StepInputs(block_velocity_m_s=50.0))[-1]
    assert out.inputs_limited == 1 and out.block_velocity_m_s <= 1.0
    assert any("speed limit" in w for w in out.warnings)
    # the fixed top of the paper ignores a block command, with a warning
    fixed = Simulator(load_config(None, COARSE))
    out = fixed.advance(StepInputs(block_velocity_m_s=0.5))
    assert out.block_position_m == 28.0 and out.block_velocity_m_s == 0.0
    assert any("drawworks.enabled is false" in w for w in out.warnings)


def test_a_snapshot_restores_the_hole_and_the_block_bit_for_bit() -> None:
    cfg = load_config(
        None,
        [*STEADY, "compensator.enabled=false", f"drawworks.block_velocity_m_s={feed_at(8e4, 15)}"],
    )
    sim = Simulator(cfg)
    _run(sim, 1.0)
    snap = sim.save_state()
    first = _run(sim, 1.0, StepInputs(block_velocity_m_s=0.1))
    sim.restore_state(snap)
    again = _run(sim, 1.0, StepInputs(block_velocity_m_s=0.1))
    for a, b in zip(first, again, strict=True):
        for name in ("hole_depth_m", "bit_depth_m", "rop_m_s", "block_position_m", "wob_n"):
            assert getattr(a, name) == getattr(b, name), name


def test_the_config_checks_the_drawworks() -> None:
    with pytest.raises(ConfigError, match="initial_position_m"):
        load_config(None, ["drawworks.initial_position_m=31"])
    with pytest.raises(ConfigError, match="travel_range_m"):
        load_config(None, ["drawworks.travel_range_m=[5, 2]"])
    with pytest.raises(ConfigError, match="speed_limit_m_s"):
        load_config(None, ["drawworks.enabled=true", "drawworks.block_velocity_m_s=2.0"])
    with pytest.raises(ConfigError, match=r"has no effect: drawworks\.enabled is false"):
        load_config(None, ["drawworks.block_velocity_m_s=-0.01"])
    with pytest.raises(ConfigError, match=r"penetration\.model"):
        load_config(None, ["bit_rock.penetration.model=regenerative"])
