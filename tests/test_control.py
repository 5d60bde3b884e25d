"""Control laws without ROS and without the model: building blocks, tuning, closed loops on
small plants written here (a torsional pendulum with bit friction, a heaving top on a spring)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_sim import config as config_mod
from drillstring_sim.control import (
    ActiveHeaveCompensation,
    AhcGains,
    SoftTorque,
    SoftTorqueGains,
    actuator_limits,
    compensator_properties,
    torsional_properties,
    with_nameplate_factors,
)
from drillstring_sim.control.discrete import PI, LowPass, RateLimiter
from drillstring_sim.control.parameters import NODE_PARAMETERS


@pytest.fixture(scope="module")
def default_cfg() -> dict:
    return config_mod.to_dict(config_mod.load_config(None))


# -- building blocks -----------------------------------------------------------------------------


@pytest.mark.parametrize("dt_s", [0.001, 0.01, 0.37])
def test_low_pass_step_response_is_exact_at_any_sample_interval(dt_s: float) -> None:
    lp = LowPass(2.0)
    lp.reset(0.0)
    t = 0.0
    for _ in range(int(6.0 / dt_s)):
        y = lp.update(1.0, dt_s)
        t += dt_s
        assert y == pytest.approx(1.0 - math.exp(-t / 2.0), rel=1e-9, abs=1e-12)


def test_rate_limiter_bounds_the_slope_and_then_holds_the_target() -> None:
    rl = RateLimiter(2.0)
    rl.reset(0.0)
    ys = [rl.update(1.0, 0.1) for _ in range(10)]
    assert np.allclose(np.diff([0.0, *ys])[:5], 0.2)
    assert ys[-1] == 1.0 and not rl.limited


def test_pi_back_calculation_prevents_windup() -> None:
    """Saturated for 100 s, the output must leave the limit within a second of the error
    reversing; a plain integral would need about 100 s."""
    pi = PI(kp=1.0, ki=1.0, out_min=-1.0, out_max=1.0)
    for _ in range(10000):
        assert pi.update(5.0, 0.01) == 1.0
    assert pi.saturated
    assert pi.integral < 2.0  # a plain integral would hold 500
    samples = 0
    while pi.update(-0.5, 0.01) >= 1.0 and samples < 1000:
        samples += 1
    assert samples * 0.01 < 1.0


def test_pi_rejects_bad_gains() -> None:
    with pytest.raises(ValueError, match="ki"):
        PI(kp=1.0, ki=-1.0, out_min=0.0, out_max=1.0)
    with pytest.raises(ValueError, match="out_min"):
        PI(kp=1.0, ki=1.0, out_min=1.0, out_max=1.0)


# -- tuning from the configuration ---------------------------------------------------------------


def test_torsional_properties_match_the_first_torsional_mode_oracle(default_cfg: dict) -> None:
    """ORACLES.md: the Table 4 string's first torsional mode with the bit free is 0.1562 Hz (FE).
    The pendulum estimate the tuning uses must be within 2 % of it."""
    props = torsional_properties(default_cfg)
    assert props.first_mode_hz == pytest.approx(0.1562, rel=0.02)
    # zeta = J sqrt(G rho) of the 5 in drill pipe, by hand: J = 1.1880e-5 m^4
    assert props.impedance_nm_s_rad == pytest.approx(1.1880e-5 * math.sqrt(7.96e10 * 7850), 1e-3)
    assert props.length_m == pytest.approx(2650.0)


def test_compensator_properties_give_the_a25_gas_spring(default_cfg: dict) -> None:
    comp = compensator_properties(default_cfg)
    assert comp.gas_stiffness_n_m == pytest.approx(21394.0, rel=1e-3)  # ORACLES.md k_T


def test_tuning_names_the_missing_key() -> None:
    with pytest.raises(ValueError, match="string"):
        torsional_properties({"well": {}})
    with pytest.raises(ValueError, match="compensator"):
        compensator_properties({})


# -- SoftTorque ----------------------------------------------------------------------------------


def _softtorque(default_cfg: dict, **tuning: float) -> SoftTorque:
    return SoftTorque.from_config(default_cfg, **tuning)


def _with_limits(cfg: dict, **inputs: float) -> dict:
    """A copy of ``cfg`` whose plant has other actuator limits (config ``inputs``)."""
    return {**cfg, "inputs": {**cfg["inputs"], **inputs}}


def _engage(ctl: SoftTorque, speed: float, torque: float, t: float = 0.0) -> float:
    """Samples at constant speed and torque until the law engages (a string that does not
    stick: one first-mode period at the set-point); returns the time of the last sample."""
    while not ctl.engaged:
        ctl.update(t, {"top_drive_speed_rad_s": speed, "surface_torque_nm": torque})
        t += 0.01
        assert t < 100.0
    return t - 0.01


def test_softtorque_yields_to_a_torque_step_by_one_over_z_then_recovers(
    default_cfg: dict,
) -> None:
    cfg = _with_limits(default_cfg, rotary_acceleration_limit_rad_s2=1000.0)
    ctl = _softtorque(cfg, filter_factor=0.0)
    g = ctl.gains
    assert g.accel_max_rad_s2 == 1000.0  # the plant's limit by default
    t = _engage(ctl, 5.0, 10000.0)
    assert ctl.engaged_at_s == pytest.approx(g.engage_after_s, abs=0.011)
    t += 0.01
    cmd = ctl.update(t, {"top_drive_speed_rad_s": 5.0, "surface_torque_nm": 10500.0})
    drop = 500.0 * (1.0 - (1.0 - math.exp(-0.01 / g.torque_mean_tau_s)))
    assert cmd["rotary_speed_cmd_rad_s"] == pytest.approx(5.0 - drop / g.impedance_nm_s_rad, 1e-3)
    for _ in range(int(10 * g.torque_mean_tau_s / 0.01)):
        t += 0.01
        cmd = ctl.update(t, {"top_drive_speed_rad_s": 5.0, "surface_torque_nm": 10500.0})
    assert cmd["rotary_speed_cmd_rad_s"] == pytest.approx(5.0, abs=0.01)


def test_softtorque_filters_the_fed_back_torque(default_cfg: dict) -> None:
    """The torque filter: a corner filter_factor times the first-mode frequency, so a
    one-sample torque spike moves the command by a small fraction of spike / Z."""
    cfg = _with_limits(default_cfg, rotary_acceleration_limit_rad_s2=1000.0)
    ctl = _softtorque(cfg)
    props = torsional_properties(cfg)
    tau_f = props.first_mode_period_s / (2 * math.pi * 10.0)
    assert ctl.gains.torque_filter_tau_s == pytest.approx(tau_f)
    t = _engage(ctl, 5.0, 10000.0) + 0.01
    cmd = ctl.update(t, {"top_drive_speed_rad_s": 5.0, "surface_torque_nm": 11000.0})
    unfiltered = 1000.0 / ctl.gains.impedance_nm_s_rad
    assert 5.0 - cmd["rotary_speed_cmd_rad_s"] < 0.1 * unfiltered


def test_softtorque_starts_stiff_and_engages_after_the_breakaway(default_cfg: dict) -> None:
    """From rest: the command ramps to the set-point at the plant's slew limit and holds it
    (no soft start) while the string winds up; the law engages at the first trough after the
    torque has fallen from its peak (the bit broke loose), the torque mean at the middle of the
    swing."""
    ctl = _softtorque(default_cfg)
    limits = actuator_limits(default_cfg)
    assert ctl.gains.accel_max_rad_s2 == limits.rotary_accel_max_rad_s2 == 3.0
    speed, t, last = 0.0, 0.0, None
    torques = [19500.0, 20000.0, 17000.0, 14000.0, 12500.0, 13000.0, 14000.0]
    cmds = []
    for k in range(400):  # 4 s: the ramp (5 rad/s at 3 rad/s^2) and a wind-up
        torque = min(50.0 * k, 19000.0)
        cmd = ctl.update(t, {"top_drive_speed_rad_s": speed, "surface_torque_nm": torque})
        cmds.append(cmd["rotary_speed_cmd_rad_s"])
        if last is not None:
            assert cmd["rotary_speed_cmd_rad_s"] - last <= 3.0 * 0.01 + 1e-12
        last = cmd["rotary_speed_cmd_rad_s"]
        speed = last
        t += 0.01
    assert cmds[-1] == pytest.approx(5.0) and not ctl.engaged  # at speed, still winding up
    assert ctl.integral_rad_s == 0.0
    for torque in torques:  # the peak (20 kN m), the fall (breakaway) and the trough (12.5)
        ctl.update(t, {"top_drive_speed_rad_s": 5.0, "surface_torque_nm": torque})
        t += 0.01
    assert ctl.engaged and ctl.engaged_at_s == pytest.approx(t - 0.01)
    assert ctl._mean.value == pytest.approx(0.5 * (20000.0 + 12500.0))


def test_softtorque_respects_the_plant_limits(default_cfg: dict) -> None:
    ctl = _softtorque(default_cfg, speed_max_rad_s=8.0, accel_max_rad_s2=2.0)
    rng = np.random.default_rng(1)
    t, last = 0.0, None
    for _ in range(3000):
        t += 0.01
        cmd = ctl.update(
            t,
            {
                "top_drive_speed_rad_s": float(rng.uniform(0, 10)),
                "surface_torque_nm": float(rng.uniform(0, 30000)),
            },
        )["rotary_speed_cmd_rad_s"]
        assert 0.0 <= cmd <= 8.0
        if last is not None:
            assert abs(cmd - last) <= 2.0 * 0.01 + 1e-12
        last = cmd
    assert ctl.engaged  # the random torque broke loose
    # the plant's limits are the ceiling: a controller never commands past them
    with pytest.raises(ValueError, match=r"accel_max_rad_s2 = 50 exceeds .* 3 \(inputs\."):
        _softtorque(default_cfg, accel_max_rad_s2=50.0)
    with pytest.raises(ValueError, match=r"speed_max_rad_s = 30 .*rotary_speed_limit_rad_s"):
        _softtorque(default_cfg, speed_max_rad_s=30.0)


def test_controllers_hold_their_command_on_bad_samples(default_cfg: dict) -> None:
    ctl = _softtorque(default_cfg)
    good = ctl.update(0.0, {"top_drive_speed_rad_s": 5.0, "surface_torque_nm": 9000.0})
    assert ctl.update(0.01, {"top_drive_speed_rad_s": math.nan, "surface_torque_nm": 1.0}) == good
    assert ctl.update(0.0, {"top_drive_speed_rad_s": 5.0, "surface_torque_nm": 1.0}) == good
    assert ctl.update(0.02, {"top_drive_speed_rad_s": 5.0}) == good
    assert ctl.rejected == 3 and "surface_torque_nm" in ctl.last_reject_reason
    with pytest.raises(ValueError, match="set-point"):
        ctl.set_setpoint(-1.0)


def _pendulum_run(default_cfg: dict, controller: SoftTorque | None, duration_s: float = 120.0):
    """Torsional pendulum of the Table 4 string (tuning.py's k and inertia) with the bit-rock
    friction of eq 45 (MODEL_NOTES 9: mu_c + (mu_s - mu_c) exp(-gamma |w|), Karnopp stick),
    driven at the top by a speed source that follows the command. Returns the fraction of the
    last half that the bit is stuck and the bit-speed range there."""
    props = torsional_properties(default_cfg)
    br = default_cfg["bit_rock"]
    k, inertia = props.stiffness_nm_rad, props.bha_inertia_kg_m2 + props.pipe_inertia_kg_m2 / 3
    wr = br["wob_static_n"] * br["bit_radius_m"]
    mu_s, mu_c, gamma = br["static_friction"], br["coulomb_friction"], br["decay_s_rad"]
    setpoint = float(default_cfg["top_drive"]["rotary_speed_rad_s"])
    dt, ctl_every = 1e-3, 10
    theta_top = theta_bit = w_bit = 0.0
    w_top = setpoint
    stuck, speeds = [], []
    n = int(duration_s / dt)
    for i in range(n):
        torque = k * (theta_top - theta_bit)
        if controller is not None and i % ctl_every == 0:
            w_top = controller.update(
                i * dt, {"top_drive_speed_rad_s": w_top, "surface_torque_nm": torque}
            )["rotary_speed_cmd_rad_s"]
        theta_top += w_top * dt
        if abs(w_bit) < 1e-6 and abs(torque) <= mu_s * wr:
            w_bit, is_stuck = 0.0, True
        else:
            friction = math.copysign(
                wr * (mu_c + (mu_s - mu_c) * math.exp(-gamma * abs(w_bit))), w_bit or torque
            )
            w_new = w_bit + dt * (torque - friction) / inertia
            w_bit = 0.0 if w_bit != 0.0 and w_new * w_bit < 0.0 else w_new
            is_stuck = False
        theta_bit += w_bit * dt
        if i >= n // 2:
            stuck.append(is_stuck)
            speeds.append(w_bit)
    return float(np.mean(stuck)), float(np.min(speeds)), float(np.max(speeds))


def test_softtorque_cures_stick_slip_of_a_torsional_pendulum(default_cfg: dict) -> None:
    stuck0, _, vmax0 = _pendulum_run(default_cfg, None)
    assert stuck0 > 0.1 and vmax0 > 2.0 * 5.0  # the stiff top drive: full stick-slip
    stuck1, vmin1, vmax1 = _pendulum_run(default_cfg, _softtorque(default_cfg))
    assert stuck1 == 0.0
    assert 0.5 * 5.0 < vmin1 and vmax1 < 1.5 * 5.0


# -- active heave compensation -------------------------------------------------------------------


def _heave_run(
    default_cfg: dict, controller: ActiveHeaveCompensation | None, limits=None, amp_m: float = 1.5
):
    """A top mass on the passive compensator (eq A25 with the config's nameplate) under the
    platform, hanging on the string spring k_s to the bit; WOB = W0 + k_s x. Returns the WOB
    amplitude at the heave frequency over the last half and the stroke range."""
    comp = compensator_properties(default_cfg)
    period = default_cfg["platform"]["heave"]["period_s"]
    k_t, k_s, mass = comp.gas_stiffness_n_m, 2.8e5, 2.0e5  # string: ORACLES series stiffness
    b, alpha = comp.damping_coefficient, comp.damping_exponent
    vreg = default_cfg["compensator"]["velocity_regularisation_m_s"]  # the plant's (the model's)
    dt, ctl_every = 1e-3, 10
    x = v = force = 0.0
    n = int(6 * period / dt)
    wob, stroke = [], []
    for i in range(n):
        t = i * dt
        h = amp_m * math.sin(2 * math.pi * t / period)
        hd = amp_m * 2 * math.pi / period * math.cos(2 * math.pi * t / period)
        s, sd = x + h, v + hd
        damper = (
            math.copysign(b * abs(sd) ** alpha, sd)
            if abs(sd) >= vreg
            else b * vreg ** (alpha - 1) * sd
        )
        if controller is not None and i % ctl_every == 0:
            force = controller.update(
                t,
                {
                    "heave_m": h,
                    "heave_velocity_m_s": hd,
                    "hook_load_n": 1e6 + k_t * s + damper + force,
                    "stroke_m": s,
                },
            )["compensator_force_cmd_n"]
        # net downward force on the top: -(spring + damper + active) from the compensator,
        # -k_s x from the string (static balance removed)
        acc = (-(k_t * s + damper + force) - k_s * x) / mass
        v += acc * dt
        x += v * dt
        if i >= n // 2:
            wob.append(k_s * x)
            stroke.append(s)
    w = np.asarray(wob)
    ts = np.arange(len(w)) * dt
    phasor = 2 * np.mean(w * np.exp(-2j * np.pi * ts / period))
    return abs(phasor), min(stroke), max(stroke)


def test_ahc_cancels_most_of_the_heave_induced_wob(default_cfg: dict) -> None:
    amp0, _, _ = _heave_run(default_cfg, None)
    amp1, _, _ = _heave_run(default_cfg, ActiveHeaveCompensation.from_config(default_cfg))
    assert amp0 > 1e3
    assert amp1 < 0.2 * amp0


def test_ahc_keeps_the_stroke_inside_its_limits(default_cfg: dict) -> None:
    """A compensator sized for the sea state (limits 1.7 m, heave 1.5 m): the guard keeps the
    stroke inside the limits while the WOB heave component still falls by more than 80 %."""
    cfg = dict(default_cfg)
    cfg["compensator"] = {**default_cfg["compensator"], "stroke_limits_m": [-1.7, 1.7]}
    amp0, _, _ = _heave_run(cfg, None, amp_m=1.5)
    ctl = ActiveHeaveCompensation.from_config(cfg, stroke_margin_m=0.25)
    amp1, smin, smax = _heave_run(cfg, ctl, amp_m=1.5)
    assert -1.7 < smin and smax < 1.7
    assert smax > 1.45  # the guard zone was entered
    assert amp1 < 0.2 * amp0
    assert ctl.gains.stroke_limits_m == (-1.7, 1.7)


def test_ahc_output_is_limited_and_rejects_bad_gains(default_cfg: dict) -> None:
    ctl = ActiveHeaveCompensation.from_config(default_cfg, force_max_n=1e4)
    ctl.update(
        0.0, {"heave_m": 0.0, "heave_velocity_m_s": 0.0, "hook_load_n": 8e5, "stroke_m": 0.0}
    )
    t = 0.0
    for _ in range(500):
        t += 0.01
        f = ctl.update(
            t, {"heave_m": 5.0, "heave_velocity_m_s": 3.0, "hook_load_n": 9e5, "stroke_m": 5.0}
        )
        assert abs(f["compensator_force_cmd_n"]) <= 1e4
    with pytest.raises(ValueError, match="heave_period_s"):
        AhcGains.tuned(compensator_properties(default_cfg), 0.0)
    with pytest.raises(ValueError, match="margin"):
        AhcGains.tuned(
            compensator_properties(
                {
                    **default_cfg,
                    "compensator": {**default_cfg["compensator"], "stroke_limits_m": [-0.2, 0.2]},
                }
            ),
            10.0,
        )
    with pytest.raises(ValueError, match="impedance"):
        SoftTorqueGains(0.0, 1.0, 0.0, 0.0, 1.0, 1.0)


def test_ahc_takes_the_plant_limits_and_the_nameplate_law(default_cfg: dict) -> None:
    ctl = ActiveHeaveCompensation.from_config(default_cfg)
    limits = actuator_limits(default_cfg)
    assert ctl.gains.force_max_n == limits.force_max_n == 5.0e5
    assert ctl.gains.force_rate_max_n_s == limits.force_rate_max_n_s == 1.0e6
    with pytest.raises(ValueError, match=r"force_max_n = 1e\+06 exceeds"):
        ActiveHeaveCompensation.from_config(default_cfg, force_max_n=1.0e6)
    lower = ActiveHeaveCompensation.from_config(default_cfg, force_rate_max_n_s=2.0e5)
    assert lower.gains.force_rate_max_n_s == 2.0e5
    # the feed-forward is the nameplate's damper law, not the model's regularised one
    g = ctl.gains
    for v in (-0.8, -1e-5, 0.0, 1e-5, 0.3):
        expected = g.gas_stiffness_n_m * 0.2 + math.copysign(
            g.damping_coefficient * abs(v) ** g.damping_exponent, v
        )
        assert ctl._passive_heave_force_n(0.2, v) == expected


def test_nameplate_factors_scale_what_the_controller_tunes_from(default_cfg: dict) -> None:
    scaled = with_nameplate_factors(
        default_cfg,
        {"compensator.initial_pressure_pa": 1.2, "compensator.damping_coefficient": 0.7},
    )
    assert default_cfg["compensator"]["initial_pressure_pa"] == 3.25e6  # the plant's: unchanged
    k0 = compensator_properties(default_cfg).gas_stiffness_n_m
    k1 = compensator_properties(scaled).gas_stiffness_n_m
    assert k1 == pytest.approx(1.2 * k0)
    assert ActiveHeaveCompensation.from_config(scaled).gains.damping_coefficient == pytest.approx(
        0.7 * 2860.0
    )
    with pytest.raises(ValueError, match=r"compensator\.pressure"):
        with_nameplate_factors(default_cfg, {"compensator.pressure": 1.2})
    with pytest.raises(ValueError, match="must be > 0"):
        with_nameplate_factors(default_cfg, {"compensator.gas_volume_m3": -1.0})


def test_node_parameter_tables_are_the_tuning_arguments() -> None:
    """Every parameter of a controller node (control/parameters.py) is a keyword of its
    law's tuning, or the node's own plumbing: a renamed tuning argument fails here."""
    import inspect

    plumbing = {"max_sample_age_s", "initial_command_period_s", "nameplate_factors"}
    for node, tuned, extra in (
        ("softtorque_node", SoftTorqueGains.tuned, {"speed_setpoint_rad_s"}),
        ("ahc_node", AhcGains.tuned, set()),
    ):
        kwargs = {
            n
            for n, p in inspect.signature(tuned).parameters.items()
            if p.kind is inspect.Parameter.KEYWORD_ONLY
        }
        names = {p.name for p in NODE_PARAMETERS[node]}
        assert names - plumbing - extra == kwargs, node
        for p in NODE_PARAMETERS[node]:
            assert p.check(p.default) == "", p
