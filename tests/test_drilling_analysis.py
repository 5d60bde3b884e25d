"""The drilling analysis of issue 19 on records written here: the drilling metrics, the WOB step
KPIs, the drill-off fit, the sweep report's rank correlations, the LD-wells sweep file."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from drillstring_sim import config as config_mod
from drillstring_sim.control.autodriller import AutoDriller, Setpoints
from drillstring_sim.hil.autodriller_replay import Replay
from drillstring_sim.hil.drilling import drilloff_fit, moving_average, wob_step_kpis
from drillstring_sim.sweep.report import plot_scatter, rank_correlation
from drillstring_sim.sweep.spec import SweepError, load_sweep

REPO_ROOT = Path(__file__).resolve().parents[1]
DT = 0.01


def _law(overrides: list[str], setpoints: Setpoints) -> tuple[AutoDriller, dict]:
    cfg = config_mod.to_dict(config_mod.load_config(None, ["drawworks.enabled=true", *overrides]))
    return AutoDriller.from_config(cfg, setpoints), cfg


def _replay(law: AutoDriller, t: np.ndarray, phase: list[str], **series: np.ndarray) -> Replay:
    n = t.size
    zero = np.zeros(n)
    return Replay(
        t_s=t,
        phase=phase,
        mode=["wob" if p == "drill" else "" for p in phase],
        surface_wob_n=series.get("surface_wob_n", zero),
        wob_setpoint_n=series.get("wob_setpoint_n", zero),
        command_m_s=zero,
        hook_load_n=series.get("hook_load_n", zero),
        block_position_m=zero,
        top_drive_speed_rad_s=series.get("speed", np.full(n, 5.0)),
        law=law,
    )


def test_wob_step_kpis_measure_overshoot_settling_and_the_last_half() -> None:
    """A second-order step response written here, with known overshoot and settling."""
    law, _ = _law(["platform.heave.amplitude_m=0.0"], Setpoints(((0.0, 6e4), (100.0, 9e4))))
    t = np.arange(1, 20001) * DT  # 200 s
    w_n, zeta = 0.2, 0.5
    wd = w_n * math.sqrt(1 - zeta**2)

    def step(tau: np.ndarray) -> np.ndarray:
        tau = np.maximum(tau, 0.0)
        return 1 - np.exp(-zeta * w_n * tau) * (
            np.cos(wd * tau) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * tau)
        )

    on = 20.0
    wob = np.where(t < on, 0.0, 6e4 * step(t - on)) + 3e4 * step(t - 100.0)
    phase = ["tag" if x < on else "drill" for x in t]
    setpoint = np.where(t < 100.0, 6e4, 9e4)
    replay = _replay(law, t, phase, wob_setpoint_n=setpoint)
    # no averaging (a window of one sample) to compare with the closed form
    steps = wob_step_kpis(t, wob, replay, window_s=DT)
    assert [s["setpoint_n"] for s in steps] == [6e4, 9e4]
    assert steps[0]["t_start_s"] == pytest.approx(on, abs=DT)
    overshoot = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))  # 16.3 %
    assert steps[0]["overshoot_n"] == pytest.approx(6e4 * overshoot, rel=1e-3)
    # the 90 kN step starts from the 60 kN one's tail: overshoot 3e4 x 16.3 % over 90 kN
    assert steps[1]["overshoot_n"] == pytest.approx(3e4 * overshoot, rel=2e-3)
    assert steps[1]["overshoot_pct"] == pytest.approx(100 * 3e4 * overshoot / 9e4, rel=2e-3)
    # settling to 5 %: the envelope exp(-zeta w_n t) / sqrt(1 - zeta^2) crosses 5 % near 31 s
    assert 20.0 < steps[1]["settling_s"] < 35.0
    assert abs(steps[1]["mean_error_last_half_pct"]) < 0.2
    # an unsettled end gives None, not a number
    short = _replay(law, t[:10500], phase[:10500], wob_setpoint_n=setpoint[:10500])
    assert wob_step_kpis(t[:10500], wob[:10500], short, DT)[1]["settling_s"] is None


def test_drilloff_fit_recovers_the_law_from_the_hook_load() -> None:
    """The block locked, a rate-independent cutting law drills the stretch away: the WOB decays
    exponentially to W_f. The fit of ROP = -(1/k) dW/dt against W recovers S and W_f."""
    law, cfg = _law(
        ["platform.heave.amplitude_m=0.0", "compensator.enabled=false"], Setpoints(((0.0, 1e5),))
    )
    k = law.gains.hoisting_stiffness_n_m
    s_true, w_f, omega = 4.0e7, 1.2e4, 6.0
    a = float(cfg["bit_rock"]["bit_radius_m"])
    c = omega / (2 * math.pi * a * s_true)
    t = np.arange(1, 40001) * DT
    t_lock = 100.0
    w = np.where(t < t_lock, 1e5, w_f + (1e5 - w_f) * np.exp(-k * c * (t - t_lock)))
    tare = 9.0e5
    law.tare_hook_load_n = tare
    phase = ["drill" if x < t_lock else "drilloff" for x in t]
    replay = _replay(law, t, phase, hook_load_n=tare - w, speed=np.full(t.size, omega))
    rop = c * (w - w_f)
    record = SimpleNamespace(t_s=t, wob_n=w, rop_m_s=rop)
    cfg["bit_rock"]["penetration"].update(drilling_strength_pa=s_true, contact_wob_n=w_f)
    fit = drilloff_fit(record, replay, cfg)
    for side in ("surface", "downhole"):
        assert fit[side]["drilling_strength_pa"] == pytest.approx(s_true, rel=0.01), side
        assert fit[side]["contact_wob_n"] == pytest.approx(w_f, abs=300.0), side
        assert abs(fit[side]["strength_error_pct"]) < 1.0
    assert len(fit["points"]) == 11 and fit["configured"]["contact_wob_n"] == w_f
    with pytest.raises(ValueError, match="no drill-off"):
        drilloff_fit(record, _replay(law, t, ["drill"] * t.size), cfg)


def test_moving_average_matches_the_controllers() -> None:
    from drillstring_sim.control.discrete import MovingAverage

    t = np.arange(1, 3001) * DT
    x = np.sin(t) + 0.3 * np.cos(7 * t)
    avg = MovingAverage(2.0)
    ours = np.array([avg.update(v, DT) for v in x])
    # once a whole window has passed (the law weighs its first sample by a zero interval)
    full = t > 2.0 + 2 * DT
    assert np.allclose(moving_average(t, x, 2.0)[full], ours[full], atol=1e-9)


def test_drilling_metrics_from_model_outputs() -> None:
    from drillstring_sim.analysis.loader import OutputCollector
    from drillstring_sim.analysis.metrics import compute_metrics

    def out(i: int) -> SimpleNamespace:
        zeros = np.zeros(3)
        return SimpleNamespace(
            t_s=0.01 * i, wob_n=8e4, bit_speed_rad_s=5.0, bit_torque_nm=6e3, bit_twist_rad=1.0,
            top_displacement_m=0.0, stroke_m=0.0, mid_seawater_u_m=0.0,
            mid_seawater_u_speed_m_s=0.0, monitor_speed_rad_s=5.0, monitor_twist_rad=0.5,
            top_tension_n=8.5e5, top_torque_nm=6.5e3, heave_m=0.0, drift_x_m=0.0, drift_y_m=0.0,
            rotary_speed_cmd_rad_s=5.0, compensator_force_cmd_n=0.0, stick=False, bounce=False,
            lateral_z_m=zeros, lateral_u_m=zeros, lateral_v_m=zeros,
            rop_m_s=0.01 if i % 2 else 0.0, bit_depth_m=2650.0 + 0.005 * i,
            hole_depth_m=2650.0 + 0.005 * i, mse_pa=5e7 if i % 2 else 0.0,
            block_position_m=28.0 - 0.005 * i, block_velocity_m_s=-0.5,
        )  # fmt: skip

    col = OutputCollector()
    for i in range(1, 201):
        col.add(out(i))
    d = compute_metrics(col.record())["drilling"]
    assert d["rop_mean_m_s"] == pytest.approx(0.005)
    assert d["cutting_fraction"] == pytest.approx(0.5)
    assert d["depth_drilled_m"] == pytest.approx(0.995)
    assert d["mse_mean_pa"] == pytest.approx(5e7)  # over the samples that cut
    assert d["block_travel_m"] == pytest.approx(0.995)


def test_rank_correlation_and_the_scatter_figure(tmp_path: Path) -> None:
    rows = [{"x": float(i), "up": float(i**3), "down": -float(i), "flat": 1.0, "w": i % 2}
            for i in range(10)]  # fmt: skip
    rows.append({"x": 11.0, "up": math.nan, "down": math.nan, "flat": 1.0, "w": 0})
    assert rank_correlation(rows, "x", "up")["rho"] == pytest.approx(1.0)
    assert rank_correlation(rows, "x", "up")["n"] == 10  # the NaN row left out
    assert rank_correlation(rows, "x", "down")["rho"] == pytest.approx(-1.0)
    assert math.isnan(rank_correlation(rows, "x", "flat")["rho"])  # no ranks to correlate
    path = plot_scatter(rows, "x", ["up", "down", "flat"], tmp_path / "s.png", colour_by="w")
    assert path.stat().st_size > 1000


def test_ld_wells_sweep_covers_table_3_and_a_bad_scatter_is_refused(tmp_path: Path) -> None:
    sweep = load_sweep(REPO_ROOT / "config" / "sweeps" / "ld_wells.yaml")
    assert len(sweep.cases) == 48
    assert sweep.report_scatter["x"] == "metrics.drilling.rop_mean_m_s"
    depths = set()
    wobs, speeds = set(), set()
    for case in sweep.cases:
        cfg = case.config
        depths.add(round(sum(s["length_m"] for s in cfg["string"]["segments"]), 2))
        assert cfg["string"]["segments"][1]["length_m"] == 132.0  # the HWDP
        assert cfg["bit_rock"]["penetration"]["model"] == "detournay"
        assert cfg["numerics"]["record_length_s"] == 40.0
        wobs.add(cfg["bit_rock"]["wob_static_n"])
        speeds.add(cfg["top_drive"]["rotary_speed_rad_s"])
    assert depths == {4000.0, 4050.0, 4430.0, 4260.0}
    assert min(wobs) == 30e3 and max(wobs) == 180e3
    assert min(speeds) == 5.23 and max(speeds) == 13.39
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "base: default\ngrid:\n  platform.heave.amplitude_m: [0.5, 1.0]\n"
        "report:\n  scatter: {x: a}\n"
    )
    with pytest.raises(SweepError, match=r"report\.scatter"):
        load_sweep(bad)


def test_drilling_targets_judge_the_worst_step_and_the_drilloff_error() -> None:
    """The scalar drilling KPIs the scenarios' targets bound are the worst step's (of the
    per-step table), and each target kind (max, absmax, min) is met only inside its bound."""
    from drillstring_sim.hil.drilling import drilling_kpis
    from drillstring_sim.hil.kpis import evaluate_targets

    law, _ = _law(["platform.heave.amplitude_m=0.0"], Setpoints(((0.0, 6e4), (100.0, 9e4))))
    t = np.arange(1, 20001) * DT
    # first order, time constant 5 s, a 4 kN overshoot bump on the second step
    wob = np.where(t < 20.0, 0.0, 6e4 * (1 - np.exp(-np.maximum(t - 20.0, 0) / 5.0)))
    wob = wob + np.where(t < 100.0, 0.0, 3e4 * (1 - np.exp(-np.maximum(t - 100.0, 0) / 5.0)))
    wob = wob + 4e3 * np.exp(-(((t - 115.0) / 3.0) ** 2))
    phase = ["tag" if x < 20.0 else "drill" for x in t]
    setpoint = np.where(t < 100.0, 6e4, 9e4)
    replay = _replay(law, t, phase, wob_setpoint_n=setpoint)
    record = SimpleNamespace(
        t_s=t, wob_n=wob, rop_m_s=None, window=lambda t0, t1: record
    )  # the whole record as its window
    k = drilling_kpis(record, replay, 0.0)
    steps = wob_step_kpis(t, wob, replay, law.gains.averaging_window_s)
    assert k["wob_overshoot_pct"] == max(s["overshoot_pct"] for s in steps)
    assert k["wob_overshoot_pct"] > 0.0
    assert k["wob_step_mean_error_pct"] == max(abs(s["mean_error_last_half_pct"]) for s in steps)
    assert k["wob_settling_s"] == max(s["settling_s"] for s in steps)
    assert math.isnan(k["drilloff_strength_error_pct"])  # no drill-off: NaN, not 0
    k["block_travel_total_m"] = 24.6
    k["drilloff_strength_error_pct"] = -7.0
    bounds = {
        "wob_overshoot_pct_max": k["wob_overshoot_pct"] * 1.01,
        "wob_settling_s_max": k["wob_settling_s"] * 0.99,  # just too slow: not met
        "block_travel_total_min_m": 24.5,
        "drilloff_strength_error_pct_max": 10.0,  # |-7 %| <= 10 %
        "wob_mean_error_pct_max": 0.0,  # a bound of 0 on a nonzero error: not met
    }
    got = evaluate_targets(bounds, k, [])
    assert {n: t["met"] for n, t in got.items()} == {
        "wob_overshoot_pct_max": True,
        "wob_settling_s_max": False,
        "block_travel_total_min_m": True,
        "drilloff_strength_error_pct_max": True,
        "wob_mean_error_pct_max": False,
    }
    k["block_travel_total_m"] = float("nan")  # a run that did not drill: a min is not met
    assert not evaluate_targets({"block_travel_total_min_m": 0.0}, k, [])[
        "block_travel_total_min_m"
    ]["met"]
