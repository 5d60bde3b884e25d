"""Two rigs on one domain (issue 24): every topic, service, parameter, frame and bag per rig,
one /clock, and a chaos storm on one rig that leaves the other undisturbed.

The quick part runs the node and a controller in a namespace; the slow part launches two rigs
with the stock ``ros2 launch`` (tests/ros2cli_kit.py), throws ``drillstring-sim chaos
--launch`` at rig1 and compares rig2's bag with a solo run of its config.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

COARSE = "overrides:=['numerics.element_length_m=50']"
START_TIMEOUT_S = 120.0
CONTROLLER_ARGS = ("softtorque_node", "--ros-args", "-r", "__ns:=/rig1")


PREFIX = "rig1/"


@pytest.fixture(scope="module")
def out() -> Any:
    from drillstring_sim import config
    from drillstring_sim.model import Simulator

    sim = Simulator(config.load_config(None, ["numerics.element_length_m=50"]))
    for _ in range(5):
        sim.advance(None)
    return sim, sim.advance(None)


def _wait_for(predicate: Any, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, what
        time.sleep(0.1)


def test_a_namespaced_rig_with_its_controller_and_frames(
    start_node: Any, ros_env: dict[str, str], tmp_path: Path
) -> None:
    """A controller in the rig's namespace tunes from the rig's sim/config (it subscribed to the
    absolute /sim/config before, which no namespaced rig publishes, and never tuned); the
    rig's frames carry its prefix, world excepted."""
    from drillstring_sim.bag import read_bag

    sim = start_node(
        "-p",
        COARSE,
        "-p",
        "clock_mode:=lockstep",
        "-p",
        "lockstep_wait_for:=[rotary_speed_cmd]",
        "-p",
        "frame_prefix:=rig1/",
        "-p",
        f"bag_dir:={tmp_path / 'bags'}",
        "-r",
        "__ns:=/rig1",
    )
    log = (tmp_path / "softtorque.log").open("wb")
    ctl = subprocess.Popen(
        [sys.executable, "-m", "drillstring_sim.node.controllers", *CONTROLLER_ARGS],
        env=ros_env,
        cwd=tmp_path,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        text = lambda: (tmp_path / "softtorque.log").read_text(errors="replace")  # noqa: E731
        _wait_for(lambda: "tuned from /rig1/sim/config" in text(), START_TIMEOUT_S, text())
        # the closed loop runs: periods stepped on the controller's answers
        _wait_for(lambda: "lockstep | RTF" in sim.output(), 60.0, sim.output())
    finally:
        ctl.terminate()
        ctl.wait(20)
        log.close()
    assert sim.stop() == 0
    bag = next(p for p in (tmp_path / "bags").iterdir() if p.is_dir())
    names = ["/rig1/bit/wrench", "/rig1/seawater/lateral_profile", "/rig1/wob"]
    series = read_bag(bag, [*names, "/rig1/platform/motion", "/rig1/string/markers"])
    odom = series["/rig1/platform/motion"].messages[0]
    assert (odom.header.frame_id, odom.child_frame_id) == ("rig1/sea_level", "rig1/rig_floor")
    markers = series["/rig1/string/markers"].messages[0].markers
    assert markers and {m.header.frame_id for m in markers} == {"rig1/sea_level"}
    assert series["/rig1/bit/wrench"].messages[0].header.frame_id == "rig1/bit"
    profile = series["/rig1/seawater/lateral_profile"].messages[0]
    assert profile.header.frame_id == "rig1/sea_level"
    assert {p.header.frame_id for p in profile.poses} == {"rig1/sea_level"}
    assert len(series["/rig1/wob"]) > 10


# -- frames and parameters (no node) -------------------------------------------------------------


def test_frame_prefix_is_checked() -> None:
    """A prefix that is no TF frame id part is refused at start, with its reason."""
    from drillstring_sim.node.params import ParamError, validate_params

    assert validate_params({}).frame_prefix == "" and validate_params({}).publish_clock
    assert validate_params({"frame_prefix": "rig1/"}).frame_prefix == "rig1/"
    assert validate_params({"frame_prefix": "fleet/rig_2/"}).frame_prefix == "fleet/rig_2/"
    for bad in ("/rig1/", "rig 1/", "rig1//", "rig-1/", "rig1/\n"):
        with pytest.raises(ParamError, match="frame_prefix"):
            validate_params({"frame_prefix": bad})
    with pytest.raises(ParamError, match="publish_clock"):
        validate_params({"publish_clock": "no"})


def test_every_frame_the_node_names_carries_the_prefix(out: Any) -> None:
    """The wrenches, the lateral profile (message and encoder), platform/motion (message and
    encoder), the markers (message and encoder) and the transforms: the rig's frames prefixed,
    ``world`` shared; the encoders write what rclpy serialises for the prefixed frames."""
    from nav_msgs.msg import Odometry
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import MarkerArray

    from drillstring_sim import topics as tp
    from drillstring_sim.node import motion, visual
    from drillstring_sim.node.state import PathEncoder, card_messages

    sim, o = out
    t_ns = 1_234_567_890_123
    msgs = dict(tp.outputs_to_messages(o, include_profile=True, frame_prefix=PREFIX))
    assert msgs["bit/wrench"].header.frame_id == "rig1/bit"
    assert msgs["top/wrench"].header.frame_id == "rig1/rig_floor"
    profile = msgs["seawater/lateral_profile"]
    assert {profile.header.frame_id} | {p.header.frame_id for p in profile.poses} == {
        "rig1/sea_level"
    }
    plain = dict(tp.outputs_to_messages(o, include_profile=True))
    assert plain["bit/wrench"].header.frame_id == "bit"  # no prefix: the frames as before
    cards = dict(card_messages(o, 0, 1, 1, t_ns, False, PREFIX))
    assert cards["bit/wrench"].header.frame_id == "rig1/bit"

    enc = PathEncoder(len(o.lateral_u_m), "rig1/sea_level")
    ref = tp.lateral_profile_message(o, t_ns, "rig1/sea_level")
    # the same message read back (the padding bytes differ: rclpy leaves them as its buffer had)
    assert deserialize_message(enc.encode(o, t_ns), PathMsg) == ref

    data = motion.MotionReference(0.01, frame_prefix=PREFIX).encode(o, t_ns)
    odom = deserialize_message(data, Odometry)
    assert (odom.header.frame_id, odom.child_frame_id) == ("rig1/sea_level", "rig1/rig_floor")
    check = motion.MotionReference(0.01, frame_prefix=PREFIX).message(o, t_ns)
    assert data == bytes(serialize_message(check))

    p = sim.string_profile()
    scene = visual.Scene.from_model(sim.cfg, p, sim.info.hook_load_static_n)
    got = visual.MarkerEncoder("rig1/sea_level").encode(p, o, scene, t_ns)
    back = deserialize_message(got, MarkerArray)
    assert {m.header.frame_id for m in back.markers} == {"rig1/sea_level"}
    stamp = tp.stamp_from_ns(t_ns)
    assert back == deserialize_message(
        serialize_message(visual.string_markers(p, o, scene, stamp, "rig1/sea_level")), MarkerArray
    )
    (static,) = visual.static_transforms(stamp, PREFIX)
    assert (static.header.frame_id, static.child_frame_id) == ("world", "rig1/sea_level")
    (moving,) = visual.moving_transforms(o, stamp, PREFIX)
    assert (moving.header.frame_id, moving.child_frame_id) == ("rig1/sea_level", "rig1/rig_floor")
    view = visual.View3D(sim.cfg, sim.info.hook_load_static_n, PREFIX)
    markers = dict(view.messages(p, o, stamp, serialized=True))["string/markers"]
    assert {m.header.frame_id for m in deserialize_message(markers, MarkerArray).markers} == {
        "rig1/sea_level"
    }


def test_a_rig_that_follows_the_clock_publishes_none(
    start_node: Any, rclpy_context: Any, tmp_path: Path
) -> None:
    """publish_clock false (``sim.launch.py clock:=follow``): no /clock publisher, the outputs
    flow; the log says so, and warns when the node does not run in real time x1."""
    from rclpy.node import Node

    sim = start_node(
        "-p", COARSE, "-p", "record:=false", "-p", "publish_clock:=false", "-r", "__ns:=/rig2"
    )
    probe = Node("two_rigs_probe", context=rclpy_context)
    try:
        _wait_for(lambda: probe.count_publishers("/rig2/wob") > 0, START_TIMEOUT_S, sim.output())
        _wait_for(lambda: "/clock not published" in sim.output(), 30.0, sim.output())
        time.sleep(1.0)
        assert probe.count_publishers("/clock") == 0
        assert "does not run in real time x1" not in sim.output()
    finally:
        probe.destroy_node()
    assert sim.stop() == 0
    fast = start_node(
        "-p", COARSE, "-p", "record:=false", "-p", "publish_clock:=false", "-p", "clock_mode:=fast"
    )
    _wait_for(
        lambda: "does not run in real time x1" in fast.output(), START_TIMEOUT_S, fast.output()
    )
    assert fast.stop() == 0


# -- two launched rigs, a storm on one (slow) ----------------------------------------------------

RIG2_CASE = "s3_2_case2_heave_only.yaml"  # rig2's config: another case than rig1's default
SOLO_S = 25.0  # wall seconds of the solo run of rig2's config: its first periods are compared
NOT_OUTPUTS = ("/diagnostics", "sim/config", "sim/events")  # wall-time reports, the session
SHARED = ("/diagnostics", "/tf", "/tf_static")  # every rig of the domain publishes on them


def _bag_of(folder: Path) -> Path:
    bags = [p for p in folder.iterdir() if p.is_dir()]
    assert len(bags) == 1, bags
    return bags[0]


def _output_digests(bag: Path, ns: str, limit: int | None = None) -> dict[str, list[bytes]]:
    """Per output topic (relative name): a digest of each message's numbers bit for bit, in
    file order, streamed from the bag. Stamps are left out (the headers, the first number of
    ``sim/applied_inputs``): two runs have two time bases."""
    import hashlib

    from rclpy.serialization import deserialize_message

    from drillstring_sim.bag import get_message_class, iter_messages
    from drillstring_sim.bag.reader import topic_names
    from drillstring_sim.node.resim import numeric_values
    from drillstring_sim.topics import INPUT_TOPICS

    inputs = {f"/{ns}/{t.name}" for t in INPUT_TOPICS}
    types = {
        t: ty
        for t, ty in topic_names(bag).items()
        if t.startswith(f"/{ns}/") and not t.endswith(NOT_OUTPUTS) and t not in inputs
    }
    classes = {t: get_message_class(ty) for t, ty in types.items()}
    out: dict[str, list[bytes]] = {t[len(ns) + 2 :]: [] for t in types}
    for topic, _, data in iter_messages(bag, set(types)):
        seen = out[topic[len(ns) + 2 :]]
        if limit is None or len(seen) < limit:
            msg = deserialize_message(data, classes[topic])
            if topic.endswith("sim/applied_inputs"):
                msg.data[0] = 0.0  # its first number is the stamp (s), as a header's
            values = numeric_values(msg)
            seen.append(hashlib.sha256(values.tobytes()).digest())
    return out


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_two_launched_rigs_and_a_storm_on_one(
    tmp_path: Path, request: pytest.FixtureRequest
) -> None:
    """``ros2 launch`` rig1 (the default config, publishing /clock) and rig2 (another case,
    ``clock:=follow``) on one domain; ``drillstring-sim chaos --launch --namespace rig1`` with
    the controllers holds every invariant beside rig2 (its one /clock is rig1's: no time
    jumps); rig2's bag holds no input and no event, ``resim --exact`` reproduces it, and its
    outputs equal those of a solo run of its config (launched alone), period by period, bit for
    bit."""
    import os

    from ros2cli_kit import Ros2, build_kit_venv, isolated_env, kit_dir
    from test_chaos import _assert_every_invariant

    from drillstring_sim.bag import read_bag
    from drillstring_sim.bag.reader import topic_names
    from drillstring_sim.bench.chaos import ChaosOptions, run_chaos
    from drillstring_sim.topics import INPUT_TOPICS

    kit = kit_dir()
    if kit is None:
        pytest.skip("ros2cli-kit not found: ros2 launch needs it")
    venv = build_kit_venv(kit)
    cli = Ros2(venv, isolated_env(venv, tmp_path), tmp_path)
    request.addfinalizer(cli.close)  # the processes it started, the daemon
    case = venv.path / "share" / "drillstring_sim" / "config" / "cases" / RIG2_CASE
    params = tmp_path / "rig2.params.yaml"
    params.write_text(
        "/**/sim_node:\n  ros__parameters:\n    overrides: ['numerics.element_length_m=50']\n"
    )

    def launch(name: str, folder: Path, *extra: str) -> subprocess.Popen:
        return cli.start(
            "launch",
            "drillstring_sim",
            "sim.launch.py",
            "namespace:=rig2",
            f"config_file:={case}",
            f"params_file:={params}",
            f"bag_dir:={folder}",
            *extra,
            log_name=name,
        )

    def up(log: str) -> bool:
        return "active: stepping" in (tmp_path / f"{log}.log").read_text(errors="replace")

    rig2 = launch("rig2", tmp_path / "rig2", "clock:=follow")
    try:
        _wait_for(lambda: up("rig2"), 240.0, (tmp_path / "rig2.log").read_text())
        report = run_chaos(
            ChaosOptions(
                duration_s=40.0,
                seed=24,
                warmup_s=8.0,
                cooldown_s=6.0,
                controllers=True,
                ros2=str(venv.ros2),
                launch=True,
                namespace="rig1",
                overrides=("numerics.element_length_m=50",),
                domain=int(os.environ["ROS_DOMAIN_ID"]),
                out_dir=tmp_path / "chaos",
                progress=print,
            )
        )
        assert rig2.poll() is None, (tmp_path / "rig2.log").read_text()[-3000:]
    finally:
        rc = cli.interrupt(rig2, group=False)
    rig2_log = (tmp_path / "rig2.log").read_text(errors="replace")
    assert rc == 0 and "Traceback" not in rig2_log, rig2_log[-3000:]
    assert "/clock not published" in rig2_log, rig2_log[-3000:]
    _assert_every_invariant(report)

    # rig1's bag: its own names and frames
    rig1_bag = _bag_of(tmp_path / "chaos" / "bags")
    assert all(t.startswith("/rig1/") for t in topic_names(rig1_bag) if t not in SHARED)
    first = read_bag(rig1_bag, ["/rig1/bit/wrench"])["/rig1/bit/wrench"].messages[0]
    assert first.header.frame_id == "rig1/bit"

    # rig2's bag: no input, no event; resim --exact reproduces it
    bag = _bag_of(tmp_path / "rig2")
    names = topic_names(bag)
    assert all(t.startswith("/rig2/") for t in names if t not in SHARED), names
    quiet = [f"/rig2/{t.name.lstrip('/')}" for t in INPUT_TOPICS] + ["/rig2/sim/events"]
    assert "/rig2/sim/events" in names, names
    counts = {t: len(s) for t, s in read_bag(bag, [t for t in quiet if t in names]).items()}
    assert not any(counts.values()), counts
    r = subprocess.run(
        [sys.executable, "-m", "drillstring_sim.cli", "resim", "--exact", str(bag)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]

    # a solo run of rig2's config (alone on the domain, publishing /clock): the same outputs
    solo = launch("solo", tmp_path / "solo")
    try:
        _wait_for(lambda: up("solo"), 240.0, (tmp_path / "solo.log").read_text())
        time.sleep(SOLO_S)
    finally:
        assert cli.interrupt(solo, group=False) == 0
    alone = _output_digests(_bag_of(tmp_path / "solo"), "rig2")
    beside = _output_digests(_bag_of(tmp_path / "rig2"), "rig2", max(map(len, alone.values())))
    assert set(alone) == set(beside) and "wob" in alone and "platform/motion" in alone, alone
    for topic, digests in alone.items():
        n = min(len(digests), len(beside[topic]))
        assert n > 50, (topic, n)  # 25 s at 10 Hz (the profile, the markers) and more
        diff = next((k for k in range(n) if digests[k] != beside[topic][k]), None)
        assert diff is None, f"{topic}: message {diff} differs from the solo run's"
