"""Bag playback of the dashboard and its page model, without a browser (view/playback.py,
view/rigstate.py, view/app.py): a bag written here with known messages, in a namespace, with the
drilling topics agreed for issue 19."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("bokeh", reason="the [view] extra (bokeh) is not installed")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Float64MultiArray, String
from visualization_msgs.msg import Marker, MarkerArray

from drillstring_sim import topics as tp
from drillstring_sim.bag import BagWriter
from drillstring_sim.view import series as sr
from drillstring_sim.view.playback import PlaybackError, Recording

NS = "/rig1"
BASE_NS = 1_798_176_660_000_000_000  # a real-time node's epoch
RATE_HZ = 50.0
DURATION_S = 64.0  # longer than the 60 s window


def _stamp(msg, t_ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)


def signals(k: int) -> dict[str, float]:
    t = k / RATE_HZ
    return {
        "top": 5.0,
        "bit": max(0.0, 5.0 + 6.0 * math.sin(2 * math.pi * t / 7.0)),
        "torque": 8000.0 + 3000.0 * math.sin(t),
        "stroke": 0.5 * math.sin(2 * math.pi * t / 11.2),
        "hook": 857_000.0 + 10_000.0 * math.cos(2 * math.pi * t / 11.2),
        "wob": 80_000.0 + 5_000.0 * math.sin(2 * math.pi * t / 11.2),
        "heave": 0.5 * math.sin(2 * math.pi * t / 11.2 + 0.3),
        "rot": 5.0 if t < 40 else 6.0,
        "block": 20.0 - 0.001 * t,
        "rop": 0.004,
        "bit_depth": 2650.0 + 0.004 * t,
    }


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("bag") / "session"
    w = BagWriter(folder)
    names = {
        "joint_states": "sensor_msgs/msg/JointState",
        "bit/wrench": "geometry_msgs/msg/WrenchStamped",
        "sim/applied_inputs": "std_msgs/msg/Float64MultiArray",
        "bit/stick": "std_msgs/msg/Bool",
        "drilling/rop": "std_msgs/msg/Float64",
        "drilling/bit_depth": "std_msgs/msg/Float64",
        "sim/config": "std_msgs/msg/String",
        "seawater/lateral_profile": "nav_msgs/msg/Path",
        "string/markers": "visualization_msgs/msg/MarkerArray",
    }
    for name, msg_type in names.items():
        w.add_topic(f"{NS}/{name}", msg_type, None)
    w.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", None)
    config = {
        "config": {
            "well": {"water_depth_m": 1200.0, "hole_diameter_m": 0.311},
            "string": {
                "segments": [
                    {"length_m": 2500.0, "od_m": 0.127},
                    {"length_m": 150.0, "od_m": 0.2286},
                ]
            },
            "inputs": {"rotary_speed_limit_rad_s": 25.0},
        },
        "node": {"time_scale": 1.0},
        "namespace": NS,
        "time_base_ns": BASE_NS,
    }
    w.write(f"{NS}/sim/config", BASE_NS, serialize_message(String(data=yaml.safe_dump(config))))
    n = round(DURATION_S * RATE_HZ)
    for k in range(1, n + 1):
        t_ns = BASE_NS + round(k * 1e9 / RATE_HZ)
        s = signals(k)
        js = JointState(name=["top_drive", "bit", "compensator", "monitor_point", "block"])
        _stamp(js, t_ns)
        js.position = [0.0, 0.0, s["stroke"], 0.0, s["block"]]
        js.velocity = [s["top"], s["bit"], math.nan, 0.0, 0.0]
        js.effort = [s["torque"], 0.0, s["hook"], math.nan, s["hook"]]
        w.write(f"{NS}/joint_states", t_ns, serialize_message(js))
        wr = WrenchStamped()
        _stamp(wr, t_ns)
        wr.wrench.force.z = s["wob"]
        w.write(f"{NS}/bit/wrench", t_ns, serialize_message(wr))
        ap = Float64MultiArray(data=[t_ns * 1e-9, s["heave"], 20.0, 0.0, s["rot"], 0.0])
        w.write(f"{NS}/sim/applied_inputs", t_ns, serialize_message(ap))
        w.write(f"{NS}/bit/stick", t_ns, serialize_message(Bool(data=s["bit"] < 0.1)))
        w.write(f"{NS}/drilling/rop", t_ns, serialize_message(Float64(data=s["rop"])))
        w.write(f"{NS}/drilling/bit_depth", t_ns, serialize_message(Float64(data=s["bit_depth"])))
        if k % 5 == 0:  # 10 Hz: profile and markers
            path = PathMsg()
            _stamp(path, t_ns)
            for depth in (0.0, 600.0, 1200.0):
                p = PoseStamped()
                p.pose.position.x, p.pose.position.z = 0.001 * depth * (1 + k * 1e-4), -depth
                path.poses.append(p)
            w.write(f"{NS}/seawater/lateral_profile", t_ns, serialize_message(path))
            line = Marker(id=0, type=Marker.LINE_STRIP)
            _stamp(line, t_ns)
            depths = np.linspace(0.0, 2650.0, 6)
            line.points = [
                type(p.pose.position)(x=0.05 if d > 1500 else 0.0, y=0.0, z=-d) for d in depths
            ]
            spheres = Marker(id=1, type=Marker.SPHERE_LIST, action=Marker.ADD)
            spheres.points = [line.points[-1]]
            hole = Marker(id=2, type=Marker.CYLINDER)
            hole.scale.x = hole.scale.y = 0.311
            hole.scale.z = 1450.0
            hole.pose.position.z = -(1200.0 + 725.0)
            w.write(
                f"{NS}/string/markers",
                t_ns,
                serialize_message(MarkerArray(markers=[line, spheres, hole])),
            )
        if k % 50 == 0:  # 1 Hz diagnostics; a refused set-point at 50 s
            inputs = DiagnosticStatus(
                name="drillstring_sim: inputs", level=DiagnosticStatus.OK, message="inputs ok"
            )
            if k == 2500:
                inputs.level = DiagnosticStatus.WARN
                inputs.message = (
                    f"rejected input(s): {NS}/rotary_speed_cmd (1: rotary_speed_cmd: rotary "
                    "speed 30 rad/s is outside [-25, 25] rad/s)"
                )
            inputs.values = [
                KeyValue(key=f"{NS}/rotary_speed_cmd/rejected", value="1" if k >= 2500 else "0")
            ]
            clock = DiagnosticStatus(
                name="drillstring_sim: clock",
                level=DiagnosticStatus.OK,
                message="real_time",
                values=[
                    KeyValue(key="clock_mode", value="real_time"),
                    KeyValue(key="paused", value="false"),
                ],
            )
            arr = DiagnosticArray(status=[inputs, clock])
            _stamp(arr, t_ns)
            w.write("/diagnostics", t_ns, serialize_message(arr))
    w.close()
    return folder


@pytest.fixture(scope="module")
def rec(bag: Path) -> Recording:
    return Recording.from_bag(bag)


def test_state_at_is_what_the_live_dashboard_held(rec: Recording) -> None:
    assert rec.origin_ns == BASE_NS  # the node's time base from sim/config
    assert rec.duration_s == pytest.approx(DURATION_S - 1 / RATE_HZ)
    k = 3123  # 62.46 s: the 60 s window is full, the 10 min window is not
    t_ns = BASE_NS + round(k * 1e9 / RATE_HZ)
    st = rec.state_at(t_ns + 3_000_000)  # between two periods: the one before holds
    s = signals(k)
    expected = {
        "hook_load": s["hook"],
        "wob": s["wob"],
        "surface_torque": s["torque"],
        "top_speed": s["top"],
        "bit_speed": s["bit"],
        "stroke": s["stroke"],
        "heave": s["heave"],
        "rotary_cmd": s["rot"],
        "block_position": s["block"],
        "rop": s["rop"],
        "bit_depth": s["bit_depth"],
    }
    for name, value in expected.items():
        assert st.readouts[name].value == value, name
        assert st.readouts[name].t_ns == t_ns, name
    assert st.has_drilling()
    assert st.model_time_s() == pytest.approx(k / RATE_HZ)
    # the windows: the same buckets as a decimation of the raw samples
    ks = np.arange(1, k + 1)
    t_rel = ks / RATE_HZ
    wob = np.array([signals(int(j))["wob"] for j in ks])
    short = st.strips["wob"].short
    dec = sr.decimate(t_rel, wob, sr.SHORT_BUCKET_S)
    got = sr.Decimated.from_buckets([*short.closed, short.open], sr.SHORT_BUCKET_S)
    m = dec.t_s.size - got.t_s.size
    assert got.t_s.size == 600 + 1 or got.t_s.size >= 600
    np.testing.assert_allclose(got.mean, dec.mean[m:], rtol=1e-12)
    np.testing.assert_array_equal(got.hi, dec.hi[m:])
    # stick fraction and severity over the 10 min window: every sample so far
    bit = np.array([signals(int(j))["bit"] for j in ks])
    frac, sev = st.stick_slip("long")
    assert frac == pytest.approx(np.mean(bit < 0.1), abs=1e-12)
    assert sev == pytest.approx((bit.max() - bit.min()) / (2 * bit.mean()), rel=1e-12)
    # diagnostics, the refusal, the string
    assert st.clock()["clock_mode"] == "real_time"
    assert any("outside [-25, 25]" in r for r in st.rejections)
    assert st.profile is not None and st.profile.depth_m.tolist() == [0.0, 600.0, 1200.0]
    assert st.string is not None and st.string.contact.tolist() == [False] * 5 + [True]
    assert (st.string.hole_top_m, st.string.hole_bottom_m) == (1200.0, 2650.0)
    np.testing.assert_allclose(
        st.clearance_m(np.array([100.0, 2600.0])), [0.5 * (0.311 - 0.127), 0.5 * (0.311 - 0.2286)]
    )
    early = rec.state_at(BASE_NS + 2_000_000_000)
    assert not early.rejections and early.readouts["rotary_cmd"].value == 5.0


def test_page_model_shows_the_recording_in_either_unit_system(rec: Recording) -> None:
    from bokeh.document import Document

    from drillstring_sim.view import app

    doc = Document()
    holder = {}
    s = app.Session(doc, lambda: holder["state"], recording=rec, title="test")
    holder["state"] = rec.state_at(rec.end_ns)
    s.refresh()
    html = s.panels.data["readouts"][0]
    last = signals(round(DURATION_S * RATE_HZ))
    assert f"data-signal='wob' data-si='{last['wob']!r}'" in html
    assert "kN" in html and "klbf" not in html
    assert "Bit depth" in html  # the drilling figures, present in this recording
    src = next(c[2]["short"] for c in s.charts if c[0] == "WOB")
    assert len(src.data["t"]) >= 590 and max(src.data["wob_hi"]) == pytest.approx(85.0, abs=0.05)
    s._on_units("active", 0, 1)  # oilfield
    html = s.panels.data["readouts"][0]
    assert "klbf" in html and "ft/h" in html and "rpm (" in html
    src = next(c[2]["short"] for c in s.charts if c[0] == "WOB")
    assert max(src.data["wob_hi"]) == pytest.approx(85.0 / 4.4482216152605, abs=0.02)
    hook = next(c for c in s.charts if c[0] == "Hook load")[1]
    assert hook.yaxis[0].axis_label == "klbf"


def test_a_bag_without_the_simulator_s_topics_is_refused(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / "other")
    w.add_topic("/chatter", "std_msgs/msg/String", None)
    w.write("/chatter", 1, serialize_message(String(data="hi")))
    w.close()
    with pytest.raises(PlaybackError, match="not a recording of the simulator"):
        Recording.from_bag(tmp_path / "other")
    assert tp.TOPIC_BY_NAME["joint_states"].msg_type == "sensor_msgs/msg/JointState"


def test_the_node_s_refusal_is_quoted_for_its_topic() -> None:
    from drillstring_sim.view.app import rejection_reason

    message = (
        "stale input(s), holding last value: /rig1/rotary_speed_cmd; rejected input(s): "
        "/rig1/rotary_speed_cmd (1: rotary_speed_cmd: rotary speed 30 rad/s is outside [-25, 25]"
        " rad/s); /rig1/compensator/force_cmd (2: compensator/force_cmd: compensator force is "
        "nan (not finite))"
    )
    assert rejection_reason(message, "rotary_speed_cmd") == (
        "rotary_speed_cmd: rotary speed 30 rad/s is outside [-25, 25] rad/s"
    )
    assert rejection_reason(message, "compensator/force_cmd").endswith("is nan (not finite)")
    assert rejection_reason("inputs ok", "rotary_speed_cmd") is None
