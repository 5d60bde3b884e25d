"""The auto-driller (control/autodriller.py) without ROS and without the model, on a small plant
written here: the block an integrator of its velocity (with the drawworks' limits), the string a
spring from the block to the bit, the rock an integrator of the ROP, the hook-load cell a lag.
Step response, mode switching, anti-windup, the tare procedure, the travel ends, the limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from drillstring_sim import config as config_mod
from drillstring_sim.control import axial_properties, drawworks_properties
from drillstring_sim.control.autodriller import (
    AutoDriller,
    AutoDrillerGains,
    Procedure,
    Setpoints,
    schedule_from_lists,
)
from drillstring_sim.control.discrete import MovingAverage

DT = 0.01  # s, the node's output period


def _config(*, compensator: bool = True, heave_m: float = 0.0) -> dict:
    cfg = config_mod.to_dict(config_mod.load_config(None))
    cfg["drawworks"].update(
        enabled=True, speed_limit_m_s=1.0, acceleration_limit_m_s2=0.5, travel_range_m=[0.0, 30.0]
    )
    cfg["compensator"]["enabled"] = compensator
    cfg["platform"]["heave"]["amplitude_m"] = heave_m
    return cfg


@dataclass
class SpringPlant:
    """Block -> spring -> bit on a rock that the ROP moves; what a rig's sensors read.

    ``W = max(0, k (x_top - x_rock))`` (x down), ``x_top`` = block travel below ``block0``;
    ROP = ``c (W - W_f)+`` (a rate-independent cutting law's shape at a fixed bit speed);
    hook load = string weight - W, through a first-order lag (the string's axial response).
    """

    k_n_m: float
    block_m: float = 20.0
    weight_n: float = 9.0e5
    wob_n: float = 8.0e4  # on bottom at the start
    rop_per_n: float = 5.0e-8  # m/s per N
    contact_wob_n: float = 1.0e4
    torque_off_bottom_nm: float = 1500.0
    torque_per_wob_m: float = 0.08  # mu R_b
    lag_s: float = 1.0
    ring_period_s: float = 0.0  # > 0: the hook load rings (second order, 3 % damping)
    mass_kg: float = 1.34e5  # the string's, for the inertial hook load of block accelerations
    speed_max_m_s: float = 1.0
    accel_max_m_s2: float = 0.5
    travel_m: tuple[float, float] = (0.0, 30.0)

    def __post_init__(self) -> None:
        self.block0_m = self.block_m
        self.rock_m = -self.wob_n / self.k_n_m  # x_rock relative to x_top at the start
        self.velocity_m_s = 0.0
        self.hook_n = self.weight_n - self.wob_n
        self.hook_rate = 0.0
        self.t_s = 0.0
        self.drilled_m = 0.0
        self.commands: list[float] = []

    def step(self, command_m_s: float, dt_s: float) -> None:
        self.commands.append(command_m_s)
        step = self.accel_max_m_s2 * dt_s
        dv = min(step, max(-step, command_m_s - self.velocity_m_s))
        accel = dv / dt_s
        v = self.velocity_m_s + dv
        self.velocity_m_s = min(self.speed_max_m_s, max(-self.speed_max_m_s, v))
        x = self.block_m + self.velocity_m_s * dt_s
        self.block_m = min(self.travel_m[1], max(self.travel_m[0], x))
        x_top = self.block0_m - self.block_m
        self.wob_n = max(0.0, self.k_n_m * (x_top - self.rock_m))
        rop = self.rop_per_n * max(0.0, self.wob_n - self.contact_wob_n)
        self.rock_m += rop * dt_s
        self.drilled_m += rop * dt_s
        target = self.weight_n - self.wob_n
        if self.ring_period_s > 0.0:
            # an axial mode of the hanging string: the block's acceleration (up positive)
            # loads the hook by M a, and the hook load rings at the mode's period
            w = 2.0 * math.pi / self.ring_period_s
            acc = w * w * (target + self.mass_kg * accel - self.hook_n) - 0.06 * w * self.hook_rate
            self.hook_rate += acc * dt_s
            self.hook_n += self.hook_rate * dt_s
        else:
            self.hook_n += (target - self.hook_n) * (1.0 - math.exp(-dt_s / self.lag_s))
        self.t_s += dt_s

    def measurements(self) -> dict[str, float]:
        return {
            "hook_load_n": self.hook_n,
            "block_position_m": self.block_m,
            "block_velocity_m_s": self.velocity_m_s,
            "surface_torque_nm": self.torque_off_bottom_nm + self.torque_per_wob_m * self.wob_n,
            "top_drive_speed_rad_s": 5.0,
        }


@dataclass
class Run:
    t: np.ndarray
    wob: np.ndarray
    surface_wob: np.ndarray
    setpoint: np.ndarray
    phase: list[str]
    mode: list[str]
    block: np.ndarray
    command: np.ndarray
    law: AutoDriller
    plant: SpringPlant


def _run(law: AutoDriller, plant: SpringPlant, duration_s: float) -> Run:
    rows = []
    command = law.initial_command()["block_velocity_cmd_m_s"]
    for _ in range(round(duration_s / DT)):
        plant.step(command, DT)
        command = law.update(plant.t_s, plant.measurements())["block_velocity_cmd_m_s"]
        tr = law.trace
        rows.append(
            (
                plant.t_s,
                plant.wob_n,
                tr.surface_wob_n,
                tr.wob_setpoint_n,
                tr.phase,
                tr.mode,
                plant.block_m,
                command,
            )
        )
    cols = list(zip(*rows, strict=True))
    return Run(
        t=np.array(cols[0]),
        wob=np.array(cols[1]),
        surface_wob=np.array(cols[2]),
        setpoint=np.array(cols[3]),
        phase=list(cols[4]),
        mode=list(cols[5]),
        block=np.array(cols[6]),
        command=np.array(cols[7]),
        law=law,
        plant=plant,
    )


def _plant_for(law: AutoDriller, **kw: float) -> SpringPlant:
    return SpringPlant(k_n_m=law.gains.hoisting_stiffness_n_m, **kw)


# -- tuning ------------------------------------------------------------------------------------


def test_axial_tuning_matches_the_series_stiffness_oracle() -> None:
    """ORACLES.md: series stiffness string + rock 280 417 N/m, with the compensator in series
    19 878 N/m. The tuning leaves the rock spring (k_c = 2e7 N/m, a rock parameter) out; put
    back in series here, it must give the oracle's numbers."""
    props = axial_properties(_config())
    k_c = 2.0e7
    assert 1.0 / (1.0 / props.string_stiffness_n_m + 1.0 / k_c) == pytest.approx(280417, 2e-3)
    assert 1.0 / (1.0 / props.hoisting_stiffness_n_m + 1.0 / k_c) == pytest.approx(19878, 2e-3)
    # quarter-wave estimate of the first axial mode against ORACLES' FE value 0.5221 Hz (top on
    # the gas spring, bit on rock): within 10 % (the collar's mass lowers it)
    assert 1.0 / props.first_mode_period_s == pytest.approx(0.5221, rel=0.10)
    assert axial_properties(_config(compensator=False)).compensator_stiffness_n_m is None


def test_gains_follow_the_hoisting_stiffness_and_the_averaging_window() -> None:
    still = AutoDriller.from_config(_config()).gains
    heave = AutoDriller.from_config(_config(heave_m=1.5)).gains
    stiff = AutoDriller.from_config(_config(compensator=False)).gains
    assert heave.averaging_window_s == pytest.approx(11.2)
    assert still.averaging_window_s < heave.averaging_window_s
    for g in (still, heave, stiff):
        w_n = 2.0 * math.pi / (10.0 * g.averaging_window_s)
        assert g.natural_frequency_rad_s == pytest.approx(w_n)
        assert g.wob_kp == pytest.approx(2.0 * w_n / g.hoisting_stiffness_n_m)
        assert g.wob_ki == pytest.approx(w_n**2 / g.hoisting_stiffness_n_m)
    # no compensator: the string alone, 14 x stiffer, 14 x lower gains
    assert stiff.hoisting_stiffness_n_m / still.hoisting_stiffness_n_m == pytest.approx(14.3, 0.02)
    ahc = AutoDriller.from_config(_config(), compensator_stiffness_factor=2.0).gains
    k_s = axial_properties(_config()).string_stiffness_n_m
    k_t = axial_properties(_config()).compensator_stiffness_n_m
    assert ahc.hoisting_stiffness_n_m == pytest.approx(1.0 / (1.0 / k_s + 1.0 / (2.0 * k_t)))


def test_gains_never_exceed_the_drawworks_limits() -> None:
    cfg = _config()
    dw = drawworks_properties(cfg)
    g = AutoDriller.from_config(cfg, acceleration_max_m_s2=5.0).gains
    assert g.acceleration_max_m_s2 == dw.acceleration_max_m_s2
    with pytest.raises(ValueError, match="speed limit"):
        AutoDriller.from_config(cfg, feed_velocity_max_m_s=2.0)
    with pytest.raises(ValueError, match="speed limit"):
        AutoDriller.from_config(cfg, procedure=Procedure(pickup_velocity_m_s=1.5))
    cfg["drawworks"]["enabled"] = False
    with pytest.raises(ValueError, match="disabled"):
        AutoDriller.from_config(cfg)


def test_bad_setpoints_and_schedules_are_refused() -> None:
    with pytest.raises(ValueError, match="increase"):
        Setpoints(((0.0, 6e4), (0.0, 9e4)))
    with pytest.raises(ValueError, match="> 0"):
        Setpoints(((0.0, -1.0),))
    with pytest.raises(ValueError, match="pair up"):
        schedule_from_lists([0.0, 10.0], [6e4], 8e4)
    assert schedule_from_lists([], [], 8e4) == ((0.0, 8e4),)
    sp = Setpoints(((0.0, 6e4), (100.0, 9e4)))
    assert sp.wob_at(99.99) == 6e4 and sp.wob_at(100.0) == 9e4


def test_moving_average_removes_a_whole_period_exactly() -> None:
    avg = MovingAverage(11.2)
    t = np.arange(1, 3000) * DT
    for ti in t:
        y = avg.update(5.0 + 3.0 * math.sin(2.0 * math.pi * ti / 11.2), DT)
    assert avg.filled and y == pytest.approx(5.0, abs=2e-3)


# -- closed loop on the spring plant ---------------------------------------------------------


def _step_kpis(run: Run, t0: float, t1: float) -> dict[str, float]:
    m = (run.t >= t0) & (run.t < t1)
    w, r = run.wob[m], run.setpoint[m][-1]
    outside = np.flatnonzero(np.abs(w - r) > 0.05 * r)
    return {
        "overshoot": (w.max() - r) / r,
        "settling_s": float(run.t[m][outside[-1]] - t0) if outside.size else 0.0,
        "last_half": float(np.mean(w[w.size // 2 :]) / r - 1.0),
    }


@pytest.mark.parametrize("compensator", [True, False])
def test_wob_steps_settle_without_overshoot(compensator: bool) -> None:
    """60 -> 90 -> 120 kN: each step settles within 5 % inside 60 s, overshoot < 10 %, the mean
    of its last half within 2 %: the targets of issue 19, on the plant the gains assume."""
    law = AutoDriller.from_config(
        _config(compensator=compensator), Setpoints(((0.0, 6e4), (400.0, 9e4), (600.0, 1.2e5)))
    )
    run = _run(law, _plant_for(law), 800.0)
    drilling = np.flatnonzero(np.array(run.phase) == "drill")
    t_on = run.t[drilling[0]]
    assert t_on < 300.0
    for t0, t1 in ((t_on, 400.0), (400.0, 600.0), (600.0, 800.0)):
        k = _step_kpis(run, t0, t1)
        assert k["overshoot"] < 0.10, k
        assert k["settling_s"] < 60.0 if t0 > t_on else k["settling_s"] < 120.0, k
        assert abs(k["last_half"]) < 0.02, k
    # the surface WOB (tare - hook load) is what the bit gets, here: the tare is exact
    late = run.t > 700.0
    assert np.allclose(run.surface_wob[late], run.wob[late], rtol=0.01, atol=200.0)
    assert set(run.mode[drilling[0] :]) == {"wob"}


def test_tare_procedure_picks_up_tares_and_sets_down() -> None:
    law = AutoDriller.from_config(_config(), Setpoints(((0.0, 6e4),)))
    plant = _plant_for(law)
    run = _run(law, plant, 400.0)
    phases = [text.split(":")[0] for _, text in law.events]
    assert phases == ["pickup", "settle", "tare", "approach", "tag", "drill"]
    # off bottom the hook load is the string's weight: the tare is that, to 0.1 %
    assert law.tare_hook_load_n == pytest.approx(plant.weight_n, rel=1e-3)
    assert law.tare_torque_nm == pytest.approx(plant.torque_off_bottom_nm, rel=1e-3)
    # the bit came off bottom (WOB 0) during the tare, and the block went up then down
    tare = np.array([p == "tare" for p in run.phase])
    assert np.all(run.wob[tare] == 0.0)
    assert run.block.max() > 20.0 + 8e4 / plant.k_n_m  # above where the bit lifted off
    # the lift-off estimate is above the true lift-off point (safe: the tag starts early)
    assert law.liftoff_block_m > 20.0 + 8e4 / plant.k_n_m
    # no hard tag: the WOB when drilling starts is near the tag threshold
    on = np.flatnonzero(np.array(run.phase) == "drill")[0]
    assert run.wob[on] < 3.0 * law.procedure.tag_wob_n


@pytest.mark.parametrize("compensator", [True, False])
def test_a_ringing_hook_load_is_not_taken_for_bottom(compensator: bool) -> None:
    """Off bottom the hook load rings at the hanging string's axial period after each change
    of the block's speed (on the gas spring: 15.7 s; the BHA on the pipe: 3.2 s), with the
    string's inertia M a on top: bottom is tagged where it is, not where the ringing says."""
    cfg = _config(compensator=compensator)
    law = AutoDriller.from_config(cfg, Setpoints(((0.0, 6e4),)))
    props = axial_properties(cfg)
    assert law.gains.tag_window_s == pytest.approx(props.hanging_period_s)
    plant = _plant_for(
        law, block_m=24.0, ring_period_s=props.hanging_period_s, mass_kg=props.mass_kg
    )
    run = _run(law, plant, 300.0)
    on = [t for t, text in law.events if text.startswith("drill: on bottom")]
    assert on, law.events
    i = int(np.searchsorted(run.t, on[0]))
    # the bit carries the WOB that tagged it: within a few tag thresholds, never 0
    assert 0.0 < run.wob[i] < 4.0 * law.procedure.tag_wob_n, (run.wob[i], law.events)
    assert law.tare_hook_load_n == pytest.approx(plant.weight_n, rel=2e-3)


def test_no_room_to_pick_up_is_a_fault_that_holds_the_block() -> None:
    law = AutoDriller.from_config(_config(), Setpoints(((0.0, 6e4),)))
    plant = _plant_for(law, block_m=29.5)  # a stand's worth above: no room for the pick-up
    run = _run(law, plant, 120.0)
    assert law.phase == "fault" and "no room" in law.fault_reason
    assert run.block.max() <= 30.0 - law.gains.end_margin_m + 1e-6
    assert run.command[-1] == 0.0


def test_rop_ceiling_takes_charge_and_hands_back_without_windup() -> None:
    """ROP ceiling below the ROP the WOB set-point would give: the ROP mode is in charge and
    the WOB stays below its set-point while the WOB PI tracks (no windup). When the WOB
    set-point drops below what the ceiling allows, the WOB mode takes over within seconds."""
    rop_max = 2.0e-3  # m/s; 90 kN would drill at 4e-3 on this plant
    law = AutoDriller.from_config(
        _config(compensator=False),
        Setpoints(((0.0, 9e4), (500.0, 3e4)), rop_max_m_s=rop_max),
    )
    plant = _plant_for(law)
    run = _run(law, plant, 700.0)
    mode = np.array(run.mode)
    window = (run.t > 350.0) & (run.t < 500.0)
    assert set(mode[window]) == {"rop"}
    # the feed is the ceiling; the WOB is what that ROP needs, below the set-point
    feed = -run.command[window]
    assert np.mean(feed) == pytest.approx(rop_max, rel=0.02)
    wob_for_ceiling = plant.contact_wob_n + rop_max / plant.rop_per_n
    assert np.mean(run.wob[window]) == pytest.approx(wob_for_ceiling, rel=0.03)
    # anti-windup: the inactive WOB mode's proposal stays within its tracking band of the
    # applied feed (k_p e), not an integral of 150 s of error
    g = law.gains
    wob_out = law.trace.outputs["wob"]
    e = 9e4 - run.surface_wob[window][-1]
    assert wob_out - feed[-1] < 1.5 * g.wob_kp * e + 1e-6
    # the hand-back: the WOB mode is in charge within 15 s of the set-point drop
    after = np.flatnonzero((run.t >= 500.0) & (mode == "wob"))
    assert after.size and run.t[after[0]] - 500.0 < 15.0
    assert abs(np.mean(run.wob[run.t > 650.0]) / 3e4 - 1.0) < 0.02


def test_torque_ceiling_takes_charge() -> None:
    """Surface torque ceiling below what the WOB set-point gives: torque mode in charge, the
    surface torque held at the ceiling (the loop assumes mu = 1: slow but sure)."""
    torque_max = 1500.0 + 0.08 * 6e4  # the torque of 60 kN on this plant
    law = AutoDriller.from_config(
        _config(compensator=False), Setpoints(((0.0, 1e5),), torque_max_nm=torque_max)
    )
    plant = _plant_for(law)
    run = _run(law, plant, 900.0)
    late = run.t > 700.0
    assert set(np.array(run.mode)[late]) == {"torque"}
    torque = plant.torque_off_bottom_nm + plant.torque_per_wob_m * run.wob[late]
    assert np.mean(torque) == pytest.approx(torque_max, rel=0.01)
    assert np.mean(run.wob[late]) < 0.7 * 1e5


def test_commands_respect_the_ceiling_the_acceleration_and_the_drawworks() -> None:
    law = AutoDriller.from_config(
        _config(), Setpoints(((0.0, 6e4), (300.0, 1.5e5))), feed_velocity_max_m_s=0.05
    )
    run = _run(law, _plant_for(law), 500.0)
    g = law.gains
    assert np.all(np.abs(run.command) <= g.speed_limit_m_s)
    drilling = np.array([p == "drill" for p in run.phase])
    assert np.all(-run.command[drilling] <= 0.05 + 1e-12)
    assert np.max(np.abs(np.diff(run.command))) <= g.acceleration_max_m_s2 * DT * (1 + 1e-9)
    # the 90 kN jump at 300 s: limited by the ceiling, no overshoot once it is off
    assert np.max(-run.command[(run.t > 300.0) & drilling]) == pytest.approx(0.05, rel=1e-6)
    k = _step_kpis(run, 300.0, 500.0)
    assert k["overshoot"] < 0.10 and abs(k["last_half"]) < 0.02


def test_stand_drilled_stops_the_block_at_the_end_of_its_travel() -> None:
    """A soft rock drills fast: the block reaches the lower end of its travel, brakes, holds."""
    law = AutoDriller.from_config(_config(compensator=False), Setpoints(((0.0, 1.2e5),)))
    plant = _plant_for(law, block_m=8.0, rop_per_n=5e-7)  # 0.05 m/s at 120 kN
    run = _run(law, plant, 600.0)
    assert law.phase == "stand_drilled"
    low = law.gains.travel_range_m[0] + law.gains.end_margin_m
    assert run.block.min() >= low - 0.02
    assert run.command[-1] == 0.0 and plant.velocity_m_s == 0.0


def test_drilloff_locks_the_block_and_the_wob_decays() -> None:
    law = AutoDriller.from_config(
        _config(compensator=False),
        Setpoints(((0.0, 1.2e5),)),
        Procedure(drilloff_start_s=300.0, drilloff_duration_s=200.0),
    )
    plant = _plant_for(law)
    run = _run(law, plant, 560.0)
    locked = np.array([p == "drilloff" for p in run.phase])
    assert run.t[locked][0] == pytest.approx(300.0, abs=DT)
    assert np.all(run.command[locked][100:] == 0.0)
    w = run.wob[locked]
    assert np.all(np.diff(w[200:]) <= 1e-6) and w[-1] < 0.6 * w[0]
    # the decay is what the law and the stiffness give: dW/dt = -k ROP(W)
    rate = -np.diff(w) / DT
    rop = plant.rop_per_n * (w[:-1] - plant.contact_wob_n)
    assert np.allclose(rate[300:], plant.k_n_m * rop[300:], rtol=0.02)
    # after the test the auto-driller drills on, without a bump
    assert law.phase == "drill" and np.max(np.abs(np.diff(run.command))) <= 0.5 * DT


def test_bad_samples_hold_the_command_and_are_counted() -> None:
    law = AutoDriller.from_config(_config(), Setpoints(((0.0, 6e4),)))
    plant = _plant_for(law)
    run = _run(law, plant, 30.0)
    last = run.command[-1]
    bad = dict(plant.measurements(), hook_load_n=math.nan)
    assert law.update(plant.t_s + DT, bad)["block_velocity_cmd_m_s"] == last
    assert law.update(plant.t_s, plant.measurements())["block_velocity_cmd_m_s"] == last
    assert law.rejected == 2
    assert "hook_load_n" in law.last_reject_reason or "increase" in law.last_reject_reason


def test_gains_dataclass_rejects_inconsistent_limits() -> None:
    g = AutoDriller.from_config(_config()).gains
    fields = dict(vars(g))
    with pytest.raises(ValueError, match="setpoint_weight"):
        AutoDrillerGains(**{**fields, "setpoint_weight": 1.5})
    with pytest.raises(ValueError, match="no room"):
        AutoDrillerGains(**{**fields, "travel_range_m": (0.0, 0.4)})
