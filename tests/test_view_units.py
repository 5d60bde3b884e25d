"""The dashboard's pure parts: units, decimation, window statistics, CDR decoding, the rate
gate (drillstring_sim/view: units.py, series.py, live.py's decoders)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_sim.analysis.metrics import severity
from drillstring_sim.view import series as sr
from drillstring_sim.view import units as un

# Independent definitions (NIST SP 811): the pound is 0.45359237 kg, standard gravity
# 9.80665 m/s^2, the foot 12 x 0.0254 m; a revolution is 2 pi rad.
LBF = 0.45359237 * 9.80665
FT = 12 * 0.0254


def test_oilfield_units_from_their_definitions() -> None:
    force = un.unit("force", "oilfield")
    assert force.label == "klbf"
    assert force.show(1000 * LBF) == pytest.approx(1.0, rel=1e-12)
    assert force.show(80e3) == pytest.approx(17.985, abs=5e-4)  # 80 kN WOB = 18.0 klbf
    torque = un.unit("torque", "oilfield")
    assert torque.label == "kft-lbf"
    assert torque.show(1000 * LBF * FT) == pytest.approx(1.0, rel=1e-12)
    speed = un.unit("speed", "oilfield")
    assert speed.label == "rpm" and speed.show(2 * math.pi) == pytest.approx(60.0)
    assert un.unit("length", "oilfield").show(FT) == pytest.approx(1.0)
    rate = un.unit("rate", "oilfield")
    assert rate.label == "ft/h" and rate.show(FT / 3600) == pytest.approx(1.0)
    assert un.unit("pressure", "oilfield").show(LBF / 0.0254**2) == pytest.approx(1.0)


def test_si_display_units_and_round_trip() -> None:
    assert un.unit("force", "si").format(857_812.0) == "857.8 kN"
    assert un.unit("torque", "si").label == "kN m"
    assert un.unit("rate", "si").show(1.0 / 3600) == pytest.approx(1.0)  # m/h
    for quantity in un.QUANTITIES:
        for system in un.SYSTEMS:
            u = un.unit(quantity, system)
            assert u.to_si(u.show(123.456)) == pytest.approx(123.456, rel=1e-12)
    assert un.unit("force", "si").format(math.nan) == "- kN"


def test_speed_text_shows_rpm_beside_rad_s() -> None:
    assert un.speed_text(5.0, "si") == "5.00 rad/s (47.7 rpm)"
    assert un.speed_text(5.0, "oilfield") == "47.7 rpm (5.00 rad/s)"
    assert "-" in un.speed_text(math.nan, "si")


def test_unknown_system_or_quantity_is_an_error_naming_the_known() -> None:
    with pytest.raises(ValueError, match="oilfield"):
        un.unit("force", "imperial")
    with pytest.raises(ValueError, match="torque"):
        un.unit("voltage", "si")


def _stream(seed: int = 3, n: int = 4000, rate_hz: float = 100.0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = 12.34 + np.arange(n) / rate_hz
    x = np.sin(2 * math.pi * 0.13 * t) + 0.1 * rng.standard_normal(n)
    x[1234] = 9.0  # a one-sample spike
    return t, x


def test_strip_buffer_equals_whole_array_decimation() -> None:
    t, x = _stream()
    for width in (sr.SHORT_BUCKET_S, sr.LONG_BUCKET_S):
        buf = sr.StripBuffer(width, 10_000)
        for ti, xi in zip(t, x, strict=True):
            buf.add(ti, xi)
        live = sr.Decimated.from_buckets([*buf.closed, buf.open], width)
        whole = sr.decimate(t, x, width)
        for a, b in zip(
            (live.t_s, live.n, live.mean, live.lo, live.hi),
            (whole.t_s, whole.n, whole.mean, whole.lo, whole.hi),
            strict=True,
        ):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
        assert whole.hi.max() == 9.0  # the spike survives decimation at its height
        assert int(whole.n.sum()) == t.size


def test_window_stats_are_exact_and_severity_is_analyze_s() -> None:
    t, x = _stream()
    speed = 5.0 + 4.0 * x  # a bit speed with stick-slip-like swings
    dec = sr.decimate(t, speed, sr.SHORT_BUCKET_S)
    st = sr.window_stats(dec)
    assert st.n == speed.size
    assert st.mean == pytest.approx(float(np.mean(speed)), rel=1e-12)
    assert (st.lo, st.hi) == (float(speed.min()), float(speed.max()))
    assert sr.stick_slip_severity(st) == pytest.approx(severity(speed), rel=1e-12)
    assert math.isnan(sr.stick_slip_severity(sr.WindowStats(0, math.nan, math.nan, math.nan)))


def test_buffer_keeps_capacity_drops_old_samples_and_skips_non_finite() -> None:
    buf = sr.StripBuffer(1.0, 5)
    for k in range(20):
        buf.add(float(k), float(k))
    assert [b.index for b in buf.closed] == [14, 15, 16, 17, 18] and buf.open.index == 19
    assert [b.index for b in buf.closed_since(16)] == [17, 18]
    buf.add(3.0, 1.0)  # older than the open bucket
    buf.add(19.5, math.nan)
    assert buf.dropped == 1 and buf.non_finite == 1 and buf.open.n == 1
    assert [b.index for b in buf.buckets_from(17.0)] == [17, 18, 19]
    with pytest.raises(ValueError, match="decrease"):
        sr.decimate(np.array([1.0, 0.5]), np.array([1.0, 2.0]), 0.1)


def test_cdr_decoders_match_rclpy_serialisation() -> None:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool, Float64

    from drillstring_sim.view.live import decode_bool, decode_float64, header_stamp_ns

    for v in (0.0, -1.5, 857812.25, 1e-300):
        assert decode_float64(serialize_message(Float64(data=v))) == v
    assert decode_bool(serialize_message(Bool(data=True))) is True
    assert decode_bool(serialize_message(Bool(data=False))) is False
    js = JointState()
    js.header.stamp.sec, js.header.stamp.nanosec = 1798176660, 93_000_001
    assert header_stamp_ns(serialize_message(js)) == 1798176660_093_000_001
    with pytest.raises(ValueError, match="12 bytes"):
        decode_float64(b"\x00\x01\x00\x00")


def test_rate_gate_decimates_by_stamp_time() -> None:
    from drillstring_sim.view.live import RateGate

    gate = RateGate(200.0)
    kept = [t for t in np.arange(0, 1.0, 0.001) if gate.admit(float(t))]  # 1 kHz for 1 s
    assert 195 <= len(kept) <= 201 and gate.skipped == 1000 - len(kept)
    gate100 = RateGate(200.0)
    assert all(gate100.admit(float(t)) for t in np.arange(0, 1.0, 0.01))  # 100 Hz all kept


def test_commands_without_the_view_extra_say_how_to_install_it(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import argparse
    import sys

    from drillstring_sim.view import cli

    for module, command in (("bokeh", cli._dashboard), ("foxglove", cli._foxglove)):
        monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
        args = argparse.Namespace(port=0, bag=None, with_node=False, namespace="/")
        assert command(args) == 2
        err = capsys.readouterr().err
        assert f"'{module}'" in err and "drillstring_sim[view]" in err


def test_the_node_and_the_cli_import_no_view_library() -> None:
    import subprocess
    import sys

    code = (
        "import sys; import drillstring_sim.cli as c; c.build_parser();"
        "import drillstring_sim.node.sim_node;"
        "bad = [m for m in ('bokeh', 'foxglove', 'playwright') if m in sys.modules];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr


def test_a_restarted_node_starts_a_new_time_axis() -> None:
    from drillstring_sim.view.rigstate import RigState

    st = RigState()
    st.set_config("time_base_ns: 5000000000\nnode_name: /sim_node\n")
    st.add("wob", 6_000_000_000, 80e3)
    assert st.t0_ns == 5_000_000_000 and st.strips["wob"].short.open is not None
    st.set_config("time_base_ns: 5000000000\nnode_name: /sim_node\n")  # the same session again
    assert st.generation == 0 and "wob" in st.readouts
    st.set_config("time_base_ns: 0\nnode_name: /sim_node\n")  # restarted in lockstep: from 0
    assert st.generation == 1 and not st.readouts and st.t0_ns == 0
    st.add("wob", 10_000_000, 81e3)  # earlier than before the restart: drawn, not dropped
    assert st.strips["wob"].short.dropped == 0 and st.readouts["wob"].value == 81e3
