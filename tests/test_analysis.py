"""Tests of drillstring_sim.analysis: spectra, metrics, Poincaré maps, loader, `analyze`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from drillstring_sim.analysis.loader import Record, record_from_topics
from drillstring_sim.analysis.metrics import (
    compute_metrics,
    count_entries,
    severity,
    stick_slip_cycles,
)
from drillstring_sim.analysis.poincare import poincare_section, poincare_spread
from drillstring_sim.analysis.spectrum import (
    amplitude_spectrum,
    dominant_frequency,
    parabolic_peak,
    peak_table,
    refine_peak,
    spectral_peaks,
)

DT = 0.01
T240 = np.arange(24000) * DT  # the paper's 240 s record at the 100 Hz output rate


# --- spectrum -----------------------------------------------------------------------------------


def test_sum_of_bin_sinusoids_reads_exact_amplitudes() -> None:
    # bins of a 240 s record: 3/240 = 0.0125 Hz, 21/240 = 0.0875 Hz, 30/240 = 0.125 Hz
    comps = {3: 4000.0, 21: 7530.0, 30: 1200.0}
    x = 80e3 + sum(a * np.sin(2 * np.pi * k / 240.0 * T240 + 0.3 * k) for k, a in comps.items())
    freq, amp = amplitude_spectrum(x, DT)
    assert freq.size == 12001
    assert freq[1] == pytest.approx(1 / 240.0)
    assert amp[0] == pytest.approx(80e3, rel=1e-12)  # DC bin is the mean
    for k, a in comps.items():
        assert amp[k] == pytest.approx(a, rel=1e-9)
    others = np.delete(amp, [0, *comps])
    assert others.max() < 1e-6 * 7530.0
    peaks = spectral_peaks(freq, amp, n=5)
    assert [p["freq_hz"] for p in peaks] == pytest.approx([0.0875, 0.0125, 0.125])
    assert [p["amp"] for p in peaks] == pytest.approx([7530.0, 4000.0, 1200.0])
    assert dominant_frequency(freq, amp) == pytest.approx(0.0875)
    assert spectral_peaks(freq, amp, n=1, exclude_dc=False)[0]["freq_hz"] == 0.0


def test_odd_length_and_nyquist_scaling() -> None:
    n = 101
    t = np.arange(n) * DT
    x = 2.0 * np.cos(2 * np.pi * (10 / (n * DT)) * t)
    _freq, amp = amplitude_spectrum(x, DT)
    assert amp[10] == pytest.approx(2.0, rel=1e-12)
    even = np.cos(np.pi * np.arange(64))  # alternating +-1 sits on the Nyquist bin
    _, amp_e = amplitude_spectrum(even, DT)
    assert amp_e[-1] == pytest.approx(1.0)
    with pytest.raises(ValueError):
        amplitude_spectrum(np.array([1.0]), DT)
    with pytest.raises(ValueError):
        amplitude_spectrum(np.ones(10), 0.0)


def test_off_bin_heave_true_frequency_and_amplitude() -> None:
    f_heave = 1 / 11.2  # 0.0893 Hz, between bins 21 and 22 of a 240 s record
    x = (
        80e3
        + 10.44e3 * np.sin(2 * np.pi * f_heave * T240)
        + 3e3 * np.sin(2 * np.pi * T240 / 80.0 + 0.3)
        + 500 * np.sin(2 * np.pi * 0.663 * T240)
    )
    freq, amp = amplitude_spectrum(x, DT)
    top = spectral_peaks(freq, amp, n=1)[0]
    assert top["freq_hz"] == pytest.approx(0.0875)  # what the paper reads
    assert top["amp"] < 0.8 * 10.44e3  # scalloping loss of the rectangular window
    single = refine_peak(x, DT, top["freq_hz"])
    assert single["freq_hz"] == pytest.approx(f_heave, rel=1e-4)
    assert single["amp"] == pytest.approx(10.44e3, rel=0.01)
    table = peak_table(x, DT, n=3)
    by_bin = {round(r["bin_freq_hz"], 4): r for r in table}
    assert by_bin[0.0875]["true_freq_hz"] == pytest.approx(f_heave, rel=1e-6)
    assert by_bin[0.0875]["true_amp"] == pytest.approx(10.44e3, rel=1e-5)
    assert by_bin[0.0125]["true_freq_hz"] == pytest.approx(0.0125, rel=1e-5)
    assert by_bin[0.0125]["true_amp"] == pytest.approx(3e3, rel=1e-4)
    assert by_bin[0.6625]["true_freq_hz"] == pytest.approx(0.663, rel=1e-6)
    f_par, _ = parabolic_peak(freq, amp, top["index"])
    assert abs(f_par - f_heave) < abs(top["freq_hz"] - f_heave)  # better than the bin


# --- metrics ------------------------------------------------------------------------------------


def _stick_slip_square(
    period: float = 8.0, stick: float = 3.0, n_cycles: int = 10, peak: float = 15.0
) -> tuple[np.ndarray, np.ndarray]:
    """Bit speed: zero for `stick` s, then a half-sine of height `peak` for the rest."""
    t = np.arange(round(n_cycles * period / DT)) * DT + 4.0  # starts 1 s into a slip
    phase = np.mod(t, period)
    slip = period - stick
    speed = np.where(phase < stick, 0.0, peak * np.sin(np.pi * (phase - stick) / slip))
    return t, speed


def test_stick_slip_square_wave() -> None:
    t, speed = _stick_slip_square()
    res = stick_slip_cycles(t, speed, threshold_rad_s=0.1)
    # stick intervals: |speed| < 0.1 also holds at the ends of each half-sine
    edge = 2 * (5.0 / np.pi) * np.arcsin(0.1 / 15.0)
    assert res["cycles"] == 9
    assert res["period_s"] == pytest.approx(8.0, abs=DT)
    assert res["frequency_hz"] == pytest.approx(0.125, rel=2e-3)
    assert res["stick_time_s"] == pytest.approx(3.0 + edge, abs=2 * DT)
    assert res["slip_time_s"] == pytest.approx(5.0 - edge, abs=2 * DT)
    assert res["stick_fraction"] == pytest.approx((3.0 + edge) / 8.0, abs=0.005)
    assert severity(speed) == pytest.approx(15.0 / (2 * speed.mean()))


def test_event_entries() -> None:
    mask = np.array([1, 1, 0, 0, 1, 0, 1, 1, 1, 0], dtype=bool)
    assert count_entries(mask) == 3
    assert count_entries(np.zeros(5, dtype=bool)) == 0
    assert count_entries(np.ones(5, dtype=bool)) == 1


# --- Poincaré -----------------------------------------------------------------------------------


def test_periodic_orbit_gives_one_point() -> None:
    t = np.arange(0.0, 200.0, DT)
    period = 11.2
    twist = -16.6 + 2.0 * np.cos(2 * np.pi * t / period) + 0.5 * np.sin(4 * np.pi * t / period)
    speed = 5.0 + 8.0 * np.sin(2 * np.pi * t / period)
    tk, pts = poincare_section(t, [twist, speed], period)
    assert tk.size == 18
    assert np.allclose(pts, pts[0], atol=1e-3)
    ref = np.column_stack((twist, speed))
    assert poincare_spread(pts, ref) < 1e-3
    # sampling off the period spreads the points over the orbit
    _, pts_off = poincare_section(t, [twist, speed], period * 0.77)
    assert poincare_spread(pts_off, ref) > 0.1


# --- records, loader, analyze -------------------------------------------------------------------


def synthetic_record(duration_s: float = 60.0) -> dict[str, np.ndarray]:
    """Signals of the paper's kinds with known content (model frame)."""
    t = np.arange(round(duration_s / DT)) * DT
    heave = 1.5 * np.sin(2 * np.pi * t / 11.2)
    drift = 20.0 + 15.0 * np.sin(2 * np.pi * t / 80.0 - np.pi / 2)
    _, speed = _stick_slip_square(n_cycles=int(np.ceil(duration_s / 8.0)) + 1)
    speed = speed[: t.size].copy()
    speed[(t > 17.0) & (t < 17.3)] = -0.5  # one reverse event
    wob = np.maximum(0.0, 80e3 + 90e3 * np.sin(2 * np.pi * t / 11.2))  # bounces every cycle
    torque = np.where(speed > 0.1, 6e3, 9e3) - 1e4 * ((t > 17.0) & (t < 17.3))
    twist = -16.6 + np.cumsum(speed - 5.0) * DT
    stroke = -heave * 0.9
    return {
        "t": t,
        "heave": heave,
        "drift": drift,
        "speed": speed,
        "wob": wob,
        "torque": torque,
        "twist": twist,
        "stroke": stroke,
        "top": stroke - heave,
        "monitor": 5.0 + 2.0 * np.sin(2 * np.pi * 0.663 * t),
    }


def write_synthetic_bag(folder: Path, sig: dict[str, np.ndarray]) -> None:
    """A bag with the project's topics (REP-103 on the wire), via the project's BagWriter."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Bool, Float64, Float64MultiArray

    from drillstring_sim.bag import BagWriter

    w = BagWriter(folder)
    scalars = {
        "/wob": sig["wob"],
        "/bit/speed": sig["speed"],
        "/bit/torque": sig["torque"],
        "/bit/twist": sig["twist"],
        "/top/tension": 8.5e5 + 0 * sig["t"],
        "/top/torque": 1e4 + 0 * sig["t"],
        "/top/displacement": -sig["top"],
        "/compensator/stroke": sig["stroke"],
        "/string/monitor_speed": sig["monitor"],
    }
    for topic in scalars:
        w.add_topic(topic, "std_msgs/msg/Float64")
    w.add_topic("/bit/stick", "std_msgs/msg/Bool")
    w.add_topic("/sim/applied_inputs", "std_msgs/msg/Float64MultiArray")
    w.add_topic("/seawater/lateral_profile", "nav_msgs/msg/Path")
    z = np.linspace(0.0, 1200.0, 13)
    for i, t in enumerate(sig["t"]):
        t_ns = round(t * 1e9)
        for topic, y in scalars.items():
            w.write(topic, t_ns, serialize_message(Float64(data=float(y[i]))))
        w.write("/bit/stick", t_ns, serialize_message(Bool(data=bool(abs(sig["speed"][i]) < 1e-6))))
        arr = Float64MultiArray(
            data=[float(t), float(sig["heave"][i]), float(sig["drift"][i]), 0.0, 5.0, 0.0]
        )
        w.write("/sim/applied_inputs", t_ns, serialize_message(arr))
        if i % 10 == 0:
            msg = PathMsg()
            msg.header.frame_id = "sea_level"
            for zz in z:
                pose = PoseStamped()
                pose.pose.position.x = float(sig["drift"][i] * (1.0 - zz / 1200.0) ** 2)
                pose.pose.position.y = -0.1
                pose.pose.position.z = -float(zz)
                msg.poses.append(pose)
            w.write("/seawater/lateral_profile", t_ns, serialize_message(msg))
    w.close()


@pytest.fixture(scope="module")
def synthetic_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    sig = synthetic_record(60.0)
    folder = tmp_path_factory.mktemp("bags") / "synthetic"
    write_synthetic_bag(folder, sig)
    return folder, sig


def test_loader_converts_frames(synthetic_bag: tuple[Path, dict]) -> None:
    from drillstring_sim.analysis.loader import load_record

    folder, sig = synthetic_bag
    rec = load_record(folder)
    assert isinstance(rec, Record)
    assert rec.t_s.size == sig["t"].size
    assert np.allclose(rec.wob_n, sig["wob"])
    assert np.allclose(rec.top_displacement_m, sig["top"])  # back to z-down
    assert np.allclose(rec.heave_m, sig["heave"])
    assert rec.rotary_speed_rad_s == pytest.approx(5.0)
    assert rec.profile_u_m.shape == (sig["t"].size // 10, 13)
    assert np.allclose(rec.profile_v_m, 0.1)  # y_model = -y_ros
    assert rec.profile_z_m[-1] == pytest.approx(1200.0)
    # mid-seawater (600 m) u = drift * 0.25; velocity by differentiation
    assert np.allclose(rec.mid_seawater_u_m[::10][:-1], 0.25 * sig["drift"][::10][:-1])
    v_true = 0.25 * 15.0 * 2 * np.pi / 80.0 * np.cos(2 * np.pi * sig["t"] / 80.0 - np.pi / 2)
    inner = slice(20, -20)
    assert np.allclose(rec.mid_seawater_u_speed_m_s[inner], v_true[inner], atol=2e-3)
    # monitor twist integrated from (monitor speed - rotary): zero mean oscillation here
    assert np.abs(rec.monitor_twist_rad).max() < 2.0 / (2 * np.pi * 0.663) * 2 + 1e-6
    assert "string/monitor_twist" not in rec.meta["missing_topics"]


def test_record_from_topics_requires_wob() -> None:
    from drillstring_sim.analysis.loader import RecordError

    with pytest.raises(RecordError, match="wob"):
        record_from_topics({}, source="empty")


def analysis_parser() -> argparse.ArgumentParser:
    """A parser with just ``analyze`` and ``validate`` (as drillstring_sim.cli registers them)."""
    from drillstring_sim.analysis.cli import register
    from drillstring_sim.validation.cli import register as register_validate

    parser = argparse.ArgumentParser(prog="drillstring-sim")
    sub = parser.add_subparsers(dest="command")
    register(sub)
    register_validate(sub)
    return parser


def test_register_adds_analyze_and_validate() -> None:
    parser = analysis_parser()
    args = parser.parse_args(
        [
            "validate",
            "--cases",
            "s3_3_sl10",
            "--duration",
            "2",
            "--set",
            "numerics.element_length_m=50",
        ]
    )
    assert args.jobs == 2 and args.duration == 2.0 and callable(args.func)
    assert args.set == ["numerics.element_length_m=50"]
    with pytest.raises(SystemExit):
        parser.parse_args(["analyze", "bag", "--heave-period", "-1"])


EXPECTED_FIGURES = {
    "time_wob",
    "time_bit_speed",
    "time_bit_torque",
    "time_bit_twist",
    "time_top_displacement",
    "time_stroke",
    "time_mid_seawater_u",
    "time_mid_seawater_u_speed",
    "time_monitor_speed",
    "spectrum_wob",
    "spectrum_bit_speed",
    "spectrum_monitor_speed",
    "phase_bit",
    "phase_monitor",
    "lateral_profiles",
}
EXPECTED_KEYS = {
    "record",
    "spectra",
    "stick_slip",
    "events",
    "bit_speed",
    "bit_torque",
    "wob",
    "twist",
    "monitor_twist",
    "top_displacement",
    "stroke",
    "mid_seawater_u",
    "mid_seawater_u_speed",
    "poincare",
    "figures",
}


def test_analyze_writes_every_figure_and_metric(
    synthetic_bag: tuple[Path, dict], tmp_path: Path
) -> None:
    folder, _sig = synthetic_bag
    out = tmp_path / "analysis"
    args = analysis_parser().parse_args(
        ["analyze", str(folder), "--out", str(out), "--heave-period", "11.2"]
    )
    assert args.func(args) == 0
    data = json.loads((out / "metrics.json").read_text())
    assert EXPECTED_KEYS <= set(data)
    assert set(data["figures"]) == EXPECTED_FIGURES
    for name in data["figures"].values():
        png = out / name
        assert png.stat().st_size > 5000
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for key in ("wob", "bit_speed", "monitor_speed"):
        for p in data["spectra"][key]["peaks"]:
            assert {"bin_freq_hz", "bin_amp", "true_freq_hz", "true_amp"} <= set(p)
    heave = data["spectra"]["wob"]["components"]["heave"]
    assert heave["true_freq_hz"] == pytest.approx(1 / 11.2, rel=2e-3)
    mon = data["spectra"]["monitor_speed"]["peaks"][0]
    assert mon["true_freq_hz"] == pytest.approx(0.663, rel=1e-4)
    assert mon["true_amp"] == pytest.approx(2.0, rel=1e-3)
    ss = data["stick_slip"]
    assert ss["frequency_hz"] == pytest.approx(0.125, rel=0.01)
    assert ss["stick_time_s"] > 3.0 and ss["slip_time_s"] < 5.0
    ev = data["events"]
    n_heave = int(np.floor(60.0 / 11.2 + 0.5))
    assert ev["bounce_entries"] == pytest.approx(n_heave, abs=1)
    assert ev["reverse_entries"] == 1
    assert ev["negative_torque_entries"] == 1
    assert data["bit_speed"]["max_over_rotary"] == pytest.approx(15.0 / 5.0, rel=1e-3)
    assert data["stroke"]["range"] == pytest.approx(2 * 1.35, rel=1e-3)
    assert data["record"]["heave_period_s"] == 11.2
    assert data["poincare"]["bit"]["points"] == 6


def test_compute_metrics_estimates_forcing_periods() -> None:
    sig = synthetic_record(240.0)
    n = sig["t"].size
    rec = Record(
        t_s=sig["t"],
        wob_n=sig["wob"],
        bit_speed_rad_s=sig["speed"],
        bit_torque_nm=sig["torque"],
        bit_twist_rad=sig["twist"],
        top_displacement_m=sig["top"],
        stroke_m=sig["stroke"],
        mid_seawater_u_m=0.25 * sig["drift"],
        mid_seawater_u_speed_m_s=np.gradient(0.25 * sig["drift"], DT),
        monitor_speed_rad_s=sig["monitor"],
        monitor_twist_rad=np.zeros(n),
        top_tension_n=np.full(n, 8.5e5),
        top_torque_nm=np.full(n, 1e4),
        heave_m=sig["heave"],
        drift_x_m=sig["drift"],
        drift_y_m=np.zeros(n),
        rotary_speed_cmd_rad_s=np.full(n, 5.0),
        compensator_force_cmd_n=np.zeros(n),
        profile_t_s=np.zeros(0),
        profile_z_m=np.zeros(0),
        profile_u_m=np.zeros((0, 0)),
        profile_v_m=np.zeros((0, 0)),
    )
    m = compute_metrics(rec)
    assert m["record"]["heave_period_s"] == pytest.approx(11.2, rel=1e-5)
    assert m["record"]["drift_period_s"] == pytest.approx(80.0, rel=1e-4)
    drift = m["spectra"]["top_displacement"]["components"]["drift"]
    assert drift["bin_freq_hz"] == pytest.approx(0.0125)
    assert m["record"]["frequency_resolution_hz"] == pytest.approx(1 / 240.0)
