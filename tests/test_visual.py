"""The 3-D view (node/visual.py, Simulator.string_profile), the launch file and the shipped params
file (config/sim_node.params.yaml): content, installation, and the live node's markers and bag.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from drillstring_sim import config
from drillstring_sim import topics as tp
from drillstring_sim.model import Simulator
from drillstring_sim.node import visual
from drillstring_sim.node.params import PARAM_SPECS, params_yaml, validate_params

REPO = Path(__file__).resolve().parents[1]
PKG = "drillstring_sim"
COARSE = ["numerics.element_length_m=50"]


@pytest.fixture(scope="module")
def sim() -> Simulator:
    s = Simulator(config.load_config(None, COARSE))
    for _ in range(20):
        s.advance(None)
    return s


# -- params file and launch file -----------------------------------------------------------------


def test_shipped_params_file_is_the_generated_one() -> None:
    shipped = (REPO / "config" / "sim_node.params.yaml").read_text(encoding="utf-8")
    assert shipped == params_yaml(), (
        "config/sim_node.params.yaml is stale: regenerate it with "
        "`python -m drillstring_sim.node.params --yaml > config/sim_node.params.yaml` (make docs)"
    )
    cli = subprocess.run(
        [sys.executable, "-m", "drillstring_sim.node.params", "--yaml"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    assert cli.stdout == shipped


def test_params_file_holds_every_parameter_with_its_default_and_meaning() -> None:
    text = params_yaml()
    doc = yaml.safe_load(text)
    values = doc["/**/sim_node"]["ros__parameters"]
    for spec in PARAM_SPECS:
        assert spec.description.split(";")[0][:40] in " ".join(text.split()), spec.name
        if isinstance(spec.default, (list, tuple)) and not spec.default:
            assert spec.name not in values and f"# {spec.name}: [...]" in text
        elif spec.description.lower().startswith("deprecated"):
            assert spec.name not in values and f"# {spec.name}: " in text
        else:
            assert values[spec.name] == spec.default, spec.name
            assert type(values[spec.name]) is type(spec.default), spec.name
    assert set(values) <= {s.name for s in PARAM_SPECS}
    validate_params(values)  # the node accepts every value of the file


def test_setup_installs_launch_and_params_files(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "setup.py", "-q", "install_data", "--install-dir", str(tmp_path)],
        cwd=REPO,
        check=True,
        capture_output=True,
        timeout=120,
    )
    share = tmp_path / "share" / PKG
    assert (share / "launch" / "sim.launch.py").read_bytes() == (
        REPO / "launch" / "sim.launch.py"
    ).read_bytes()
    assert (share / "config" / "sim_node.params.yaml").read_text() == params_yaml()


# -- Simulator.string_profile --------------------------------------------------------------------


def test_string_profile_matches_the_outputs_and_the_end_forces(sim: Simulator) -> None:
    out = sim.advance(None)
    p = sim.string_profile()
    sys_ = sim.system
    n = sys_.mesh.n_nodes
    assert p["t_s"] == out.t_s
    for key in ("node_z_m", "u_m", "v_m", "w_m", "in_hole", "contact"):
        assert np.shape(p[key]) == (n,), key
    assert np.shape(p["axial_force_n"]) == (n - 1,)
    sea = sys_.seawater_nodes
    np.testing.assert_array_equal(p["u_m"][sea], out.lateral_u_m)
    np.testing.assert_array_equal(p["v_m"][sea], out.lateral_v_m)
    assert p["u_m"][0] == pytest.approx(out.drift_x_m, abs=1e-9)
    # The element force differs from the end load by at most the buoyed weight of the element
    # (it is the force at the element's middle) plus the inertia of a quasi-static string.
    w_elem = sys_.buoyed_weight_n_m * sys_.mesh.elem_length_m
    assert abs(p["axial_force_n"][0] - out.top_tension_n) < w_elem[0] + 0.01 * out.top_tension_n
    assert abs(p["axial_force_n"][-1] + out.wob_n) < w_elem[-1] + 0.01 * out.top_tension_n
    assert p["axial_force_n"][0] > 0 > p["axial_force_n"][-1]  # tension on top, bit compressed
    mudline = sys_.mesh.mudline_node
    assert not p["in_hole"][: mudline + 1].any() and p["in_hole"][mudline + 1 : -1].all()
    assert p["contact"].sum() == out.contact_nodes


def test_string_profile_contact_flags_follow_the_clearance(sim: Simulator) -> None:
    from drillstring_sim.model.mesh import DOF_PER_NODE, U
    from drillstring_sim.model.system import N_CLEAR

    saved = sim.save_state()
    try:
        state = sim.save_state()
        j = sim.system.mesh.mudline_node + 3
        clearance = sim.system.node[j, N_CLEAR]
        state.d[DOF_PER_NODE * j + U] = 1.01 * clearance
        state.d[DOF_PER_NODE * (j + 1) + U] = 0.99 * clearance
        sim.restore_state(state)
        contact = sim.string_profile()["contact"]
        assert contact[j] and not contact[j + 1]
    finally:
        sim.restore_state(saved)


# -- message builders ----------------------------------------------------------------------------


def _stamp() -> Any:
    from drillstring_sim import topics as tp

    return tp.stamp(12.5)


def test_markers_are_the_deformed_string_in_rep103(sim: Simulator) -> None:
    from visualization_msgs.msg import Marker

    out = sim.advance(None)
    p = sim.string_profile()
    scene = visual.Scene.from_model(sim.cfg, p, sim.info.hook_load_static_n)
    arr = visual.string_markers(p, out, scene, _stamp())
    by_id = {m.id: m for m in arr.markers}
    assert set(by_id) == set(range(6)) and len(arr.markers) == 6
    line = by_id[visual.ID_STRING]
    assert line.type == Marker.LINE_STRIP and line.header.frame_id == "sea_level"
    assert line.header.stamp.sec == 12 and line.header.stamp.nanosec == 500_000_000
    n = sim.system.mesh.n_nodes
    assert len(line.points) == len(line.colors) == n
    xyz = np.array([(q.x, q.y, q.z) for q in line.points])
    np.testing.assert_allclose(xyz[:, 0], p["u_m"])
    np.testing.assert_allclose(xyz[:, 1], -p["v_m"])
    np.testing.assert_allclose(xyz[:, 2], -(p["node_z_m"] + p["w_m"]))
    assert xyz[-1, 2] < -sim.cfg.well.water_depth_m < xyz[0, 2]  # bit below the mudline, z up
    top, bit = line.colors[0], line.colors[-1]
    assert top.r > 0.9 and top.b == 0.0  # tension: red
    assert bit.b > 0.0 and bit.r == 0.0  # compression: blue
    # the inclined hole (well.inclination_rad) lays the collars on the wall: contact spheres
    contacts = by_id[visual.ID_CONTACTS]
    assert p["contact"].any() and contacts.action == Marker.ADD
    assert len(contacts.points) == int(p["contact"].sum())
    magenta = [c for c, touching in zip(line.colors, p["contact"], strict=True) if touching]
    assert all(c.r == 1.0 and c.b == 1.0 and c.g == 0.0 for c in magenta)
    hole = by_id[visual.ID_HOLE]
    assert hole.scale.x == pytest.approx(sim.cfg.well.hole_diameter_m)
    assert hole.pose.position.z + 0.5 * hole.scale.z == pytest.approx(-sim.cfg.well.water_depth_m)
    platform = by_id[visual.ID_PLATFORM]
    assert platform.pose.position.x == pytest.approx(out.drift_x_m)
    assert by_id[visual.ID_SEABED].pose.position.z == -sim.cfg.well.water_depth_m


def test_contact_nodes_are_magenta_and_get_spheres(sim: Simulator) -> None:
    from visualization_msgs.msg import Marker

    out = sim.advance(None)
    p = dict(sim.string_profile())
    contact = np.zeros_like(p["contact"])
    contact[[-3, -4]] = True
    p["contact"] = contact
    scene = visual.Scene.from_model(sim.cfg, p, sim.info.hook_load_static_n)
    by_id = {m.id: m for m in visual.string_markers(p, out, scene, _stamp()).markers}
    colors = by_id[visual.ID_STRING].colors
    assert (colors[-3].r, colors[-3].g, colors[-3].b) == (1.0, 0.0, 1.0)
    assert (colors[-2].r, colors[-2].g, colors[-2].b) != (1.0, 0.0, 1.0)
    spheres = by_id[visual.ID_CONTACTS]
    assert spheres.action == Marker.ADD and len(spheres.points) == 2
    assert spheres.points[0] == by_id[visual.ID_STRING].points[-4]


@pytest.mark.parametrize("contacts", ["model", "none", "all", "random"])
def test_marker_encoder_writes_what_rclpy_serialises(sim: Simulator, contacts: str) -> None:
    """MarkerEncoder's bytes: the length of rclpy's serialisation and, read back, the same
    message (the padding bytes differ: rclpy leaves them as its buffer had them), for the
    model's contacts, none (the spheres are deleted, an empty sequence), all, and random ones,
    with random displacements and forces (non-finite forces included)."""
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import Marker, MarkerArray

    rng = np.random.default_rng(["model", "none", "all", "random"].index(contacts))
    out = sim.advance(None)
    p = dict(sim.string_profile())
    n = len(p["u_m"])
    if contacts != "model":
        p["u_m"] = p["u_m"] + rng.normal(0.0, 0.3, n)
        p["v_m"] = p["v_m"] + rng.normal(0.0, 0.3, n)
        forces = rng.normal(0.0, 2e6, n - 1)
        forces[[5, n // 2, n - 3]] = [np.nan, np.inf, -np.inf]
        p["axial_force_n"] = forces
        p["contact"] = {
            "none": np.zeros(n, bool),
            "all": np.ones(n, bool),
            "random": rng.random(n) < 0.3,
        }[contacts]
    scene = visual.Scene.from_model(sim.cfg, p, sim.info.hook_load_static_n)
    t_ns = int(rng.integers(0, 2**31)) * 1_000_000_000 + int(rng.integers(0, 10**9))
    got = visual.MarkerEncoder().encode(p, out, scene, t_ns)
    ref = serialize_message(visual.string_markers(p, out, scene, tp.stamp_from_ns(t_ns)))
    assert len(got) == len(ref)
    back = deserialize_message(got, MarkerArray)
    assert back == deserialize_message(ref, MarkerArray)
    spheres = back.markers[visual.ID_CONTACTS]
    assert len(spheres.points) == int(np.sum(p["contact"]))
    assert spheres.action == (Marker.ADD if np.any(p["contact"]) else Marker.DELETE)
    assert back.markers[0].header.stamp.sec * 10**9 + back.markers[0].header.stamp.nanosec == t_ns
    visual.MarkerEncoder().check(p, out, scene, t_ns)  # what the view runs on first use


def test_view3d_serialized_markers_fall_back_to_rclpy(
    sim: Simulator, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An encoder that does not match rclpy is found on the first call; the view then
    serialises with rclpy and says why."""
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import MarkerArray

    out = sim.advance(None)
    stamp = tp.stamp_from_ns(3_000_000_007)
    view = visual.View3D(sim.cfg, sim.info.hook_load_static_n)
    good = dict(view.messages(sim.string_profile(), out, stamp, serialized=True))
    assert isinstance(good["string/markers"], bytes) and view.encoder_problem == ""
    monkeypatch.setattr(visual.MarkerEncoder, "encode", lambda *a: b"\x00\x01\x00\x00")
    bad = visual.View3D(sim.cfg, sim.info.hook_load_static_n)
    data = dict(bad.messages(sim.string_profile(), out, stamp, serialized=True))["string/markers"]
    assert "EncoderError" in bad.encoder_problem
    assert deserialize_message(data, MarkerArray) == deserialize_message(
        good["string/markers"], MarkerArray
    )


def test_force_colour_scale() -> None:
    red, green, blue = (visual.force_color(f, 100.0) for f in (500.0, 0.0, -100.0))
    assert (red.r, red.g, red.b) == (1.0, 0.0, 0.0)
    assert (green.r, green.g, green.b) == (0.0, 1.0, 0.0)
    assert (blue.r, blue.g, blue.b) == (0.0, 0.0, 1.0)
    np.testing.assert_allclose(visual.node_forces(np.array([4.0, 2.0, -2.0])), [4, 3, 0, -2])


def test_transforms_follow_heave_and_drift(sim: Simulator) -> None:
    out = sim.advance(None)
    (static,) = visual.static_transforms(_stamp())
    assert (static.header.frame_id, static.child_frame_id) == ("world", "sea_level")
    assert static.transform.rotation.w == 1.0 and static.transform.translation.z == 0.0
    (rig,) = visual.moving_transforms(out, _stamp())
    assert (rig.header.frame_id, rig.child_frame_id) == ("sea_level", "rig_floor")
    tr = rig.transform.translation
    assert (tr.x, tr.y, tr.z) == (out.drift_x_m, out.drift_y_m, out.heave_m)


# -- the live node -------------------------------------------------------------------------------


def test_node_publishes_and_records_the_markers(
    start_node: Any, rclpy_context: Any, tmp_path: Path
) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosbags.highlevel import AnyReader
    from visualization_msgs.msg import MarkerArray

    probe = Node(f"visual_probe_{time.monotonic_ns()}", context=rclpy_context)
    got: list[tuple[float, Any]] = []
    probe.create_subscription(
        MarkerArray,
        "/rig1/string/markers",
        lambda m: got.append((time.monotonic(), m)),
        visual.QOS_MARKERS.to_rclpy(),
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)
    node = start_node(
        "-r",
        "__ns:=/rig1",
        "-p",
        f"overrides:={COARSE!r}",
        "-p",
        "profile_rate_hz:=5.0",
        "-p",
        f"bag_dir:={tmp_path / 'bags'}",
    )
    try:
        deadline = time.monotonic() + 90.0
        while len(got) < 8 and node.proc.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert len(got) >= 8, node.output()
        span = got[-1][0] - got[1][0]
        assert (len(got) - 2) / span == pytest.approx(5.0, rel=0.2)
        names = dict(probe.get_topic_names_and_types())
        assert ("/tf" in names) == (visual.tf_message_class() is not None)
    finally:
        executor.shutdown()
        probe.destroy_node()
    assert node.stop(signal.SIGINT) == 0, node.output()
    (bag,) = [p for p in (tmp_path / "bags").iterdir() if p.is_dir()]
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/rig1/string/markers"]
        assert conns and conns[0].msgtype == "visualization_msgs/msg/MarkerArray"
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
        wob = next(c for c in reader.connections if c.topic == "/rig1/wob").msgcount
    assert wob / len(msgs) == pytest.approx(100.0 / 5.0, rel=0.15)
    line = msgs[-1].markers[0]
    assert line.header.frame_id == "sea_level" and len(line.points) > 10


def test_view3d_topics_and_messages_by_name(sim: Simulator) -> None:
    from visualization_msgs.msg import MarkerArray

    view = visual.View3D(sim.cfg, sim.info.hook_load_static_n)
    names = [name for name, _, _ in view.topics()]
    assert names[0] == "string/markers"
    assert ("/tf" in names and "/tf_static" in names) == view.has_tf
    out = sim.advance(None)
    stamp = tp.stamp_from_ns(1_500_000_123)
    assert (stamp.sec, stamp.nanosec) == (1, 500_000_123)
    msgs = dict(view.messages(sim.string_profile(), out, stamp))
    assert isinstance(msgs["string/markers"], MarkerArray)
    assert msgs["string/markers"].markers[0].header.stamp == stamp
    assert ("/tf" in msgs) == view.has_tf
    sim.advance(None)
    with pytest.raises(ValueError, match="does not belong"):
        view.messages(sim.string_profile(), out, stamp)  # a profile of another period
