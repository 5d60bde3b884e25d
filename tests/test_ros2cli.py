"""sim_node driven with the real ROS 2 command line (ros2cli-kit) after a regular pip install.

What a ROS 2 engineer does by hand: ``ros2 run``, ``ros2 topic list/hz/echo``, ``ros2 param
get/set/describe``, ``ros2 service list/call`` and ``ros2 launch`` (tests/ros2cli_kit.py makes the
venv and isolates DDS). A test skips only where the kit is absent; a feature of the node that is
missing (the lockstep ``~/step`` service, read-only and live parameters, ``joint_states``) fails
its test.

Slow: the first run makes the venv (pip, 1-3 min) and the first start after each reinstall
compiles the kernels (~10 s); later runs reuse both (about 40 s in all on 2 cores).
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from ros2cli_kit import (  # noqa: F401 (ros2_venv: a fixture)
    PARAM_TIMEOUT,
    SPIN_TIME,
    KitVenv,
    Ros2,
    isolated_env,
    ros2_venv,
)

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1500)]

COARSE = "overrides:=['numerics.element_length_m=50']"


def _start_wait_s(venv: KitVenv) -> float:
    return 180.0 if venv.reinstalled else 60.0  # a reinstalled package compiles its kernels


@pytest.fixture(scope="module")
def cli(ros2_venv: KitVenv, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Ros2]:  # noqa: F811
    """One CLI environment for the module (one domain; the daemon stopped at the end)."""
    tmp = tmp_path_factory.mktemp("ros2cli")
    c = Ros2(ros2_venv, isolated_env(ros2_venv, tmp), tmp)
    yield c
    c.close()


@pytest.fixture
def running(cli: Ros2) -> Iterator[Any]:
    """``ros2 run drillstring_sim sim_node`` (real time, recording under the temp dir), one per
    test: a test that starts a node of its own must not find a second /sim_node on the domain."""
    proc = cli.start(
        "run",
        "drillstring_sim",
        "sim_node",
        "--ros-args",
        "-p",
        COARSE,
        "-p",
        f"bag_dir:={cli.cwd / 'bags'}",
        log_name="sim_node",
    )
    # the first /wob once the model is built (a reinstalled package compiles first)
    out = cli.echo_once("/wob", "std_msgs/msg/Float64", deadline_s=_start_wait_s(cli.venv))
    assert re.match(r"data: [0-9.e+-]+", out), out + cli.logs()
    yield proc
    if proc.poll() is None:
        assert cli.interrupt(proc) == 0, cli.logs()


def _number(text: str) -> float:
    m = re.search(r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?", text)
    assert m, text
    return float(m.group(0))


def _message(response: str) -> str:
    """The ``message`` field of a printed std_srvs response."""
    m = re.search(r"message='([^']*)'", response)
    assert m, response
    return m.group(1)


# -- today's interface -----------------------------------------------------------------------------


def test_ros2_run_publishes_wob_at_the_publish_rate(cli: Ros2, running: Any) -> None:
    # A node that fell behind the wall clock (a loaded host: the slow suite runs on two
    # workers) steps back to back until it has caught up (node/pacing.py: no simulated time is
    # skipped), and `topic hz` then counts 300-500 Hz for a while: up to four windows of 7 s,
    # the rate of the first steady one
    seen: list[list[float]] = []
    for _ in range(4):
        rates = cli.hz("/wob", seconds=7.0)
        assert rates, f"ros2 topic hz /wob printed no rate{cli.logs()}"
        seen.append(rates)
        if rates[-1] == pytest.approx(100.0, rel=0.15):
            break
    assert seen[-1][-1] == pytest.approx(100.0, rel=0.15), seen


def test_ros2_topic_echo_once_of_a_stamped_topic(cli: Ros2, running: Any) -> None:
    out = cli.echo_once("/seawater/lateral_profile", "nav_msgs/msg/Path")
    assert "frame_id: sea_level" in out and "stamp:" in out
    assert out.count("pose:") > 5
    out = cli.echo_once(
        "/string/markers", "visualization_msgs/msg/MarkerArray", "--field", "markers"
    )
    assert "frame_id='sea_level'" in out and "type=4" in out  # the LINE_STRIP of the string


def test_ros2_param_get_and_set(cli: Ros2, running: Any) -> None:
    assert cli.param_get("/sim_node", "publish_rate_hz") == "Double value is: 100.0"
    assert "numerics.element_length_m=50" in cli.param_get("/sim_node", "overrides")
    assert cli.param_set("/sim_node", "stale_timeout_s", "2.5") == "Set parameter successful"
    assert cli.param_get("/sim_node", "stale_timeout_s") == "Double value is: 2.5"
    # an empty list as the stock CLI sends it (a BOOL_ARRAY) clears a string-array parameter
    assert cli.param_set("/sim_node", "lockstep_wait_for", "[]") == "Set parameter successful"
    args = ("param", "describe", "/sim_node", "publish_rate_hz", "--no-daemon", *PARAM_TIMEOUT)
    out = cli.wait_for(args, r"Min value")
    assert "Min value: 0.1" in out and "Max value: 1000.0" in out, out


def test_ros2_service_list(cli: Ros2, running: Any) -> None:
    args = ("service", "list", "--no-daemon", *SPIN_TIME)
    out = cli.wait_for(args, r"^/sim_node/set_parameters$")
    for name in ("get_parameters", "set_parameters", "list_parameters", "describe_parameters"):
        assert f"/sim_node/{name}" in out.split(), out


def test_ros2_topic_echo_with_an_incompatible_qos_is_reported_by_the_node(
    cli: Ros2, running: Any
) -> None:
    """A stock subscriber asking transient-local durability of the volatile /wob: the node's
    graph watch (qos_check.py) logs it with the policy, within a few of its 1 s polls."""
    args = (
        "topic", "echo", "--no-daemon", "--qos-durability", "transient_local",
        "/wob", "std_msgs/msg/Float64",
    )  # fmt: skip
    log = cli.cwd / "sim_node.log"
    end = time.monotonic() + 60.0
    while "incompatible QoS on /wob" not in log.read_text() and time.monotonic() < end:
        cli.run(*args, timeout=8.0)  # receives nothing: killed after 8 s
    text = log.read_text()
    assert "incompatible QoS on /wob" in text and "durability policy" in text, cli.logs()


def test_ros2_run_sigint_finalises_the_bag(cli: Ros2, running: Any) -> None:
    assert cli.interrupt(running) == 0, cli.logs()
    bag = sorted(p for p in (cli.cwd / "bags").iterdir() if p.is_dir())[-1]  # this test's
    assert (bag / "metadata.yaml").is_file() and list(bag.glob("*.mcap"))
    assert "closed" in (cli.cwd / "sim_node.log").read_text()


def test_ros2_launch_show_args(cli: Ros2) -> None:
    r = cli.run("launch", "drillstring_sim", "sim.launch.py", "--show-args", timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    for name in ("config_file", "params_file", "namespace", "clock_mode", "record", "bag_dir"):
        assert f"'{name}':" in r.stdout, (name, r.stdout)
    share = cli.venv.path / "share" / "drillstring_sim" / "config" / "sim_node.params.yaml"
    assert share.is_file() and "sim_node.params.yaml" in r.stdout, r.stdout


def _launch(cli: Ros2, *args: str, node: str) -> Any:
    proc = cli.start("launch", "drillstring_sim", "sim.launch.py", *args, log_name="launch")
    try:
        pattern = rf"^{re.escape(node)}$"
        cli.wait_for(("node", "list", "--no-daemon", *SPIN_TIME), pattern, _start_wait_s(cli.venv))
    except BaseException:
        cli.interrupt(proc, group=False)
        raise
    return proc


def _coarse_config(cli: Ros2, folder: Path) -> Path:
    """The installed default config with 50 m elements (a light model on a busy machine)."""
    share = cli.venv.path / "share" / "drillstring_sim" / "config" / "default.yaml"
    cfg = yaml.safe_load(share.read_text())
    cfg.setdefault("numerics", {})["element_length_m"] = 50.0
    path = folder / "coarse.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_ros2_launch_with_the_installed_params_file(cli: Ros2, tmp_path: Path) -> None:
    config_file = _coarse_config(cli, tmp_path)
    proc = _launch(
        cli,
        "namespace:=rig1",
        "record:=false",
        f"config_file:={config_file}",
        node="/rig1/sim_node",
    )
    try:
        # data first: the node's services answer reliably once it is up and discovered
        assert "data:" in cli.echo_once("/rig1/wob", "std_msgs/msg/Float64")
        assert cli.param_get("/rig1/sim_node", "record") == "Boolean value is: False"
        assert cli.param_get("/rig1/sim_node", "publish_rate_hz") == "Double value is: 100.0"
    finally:
        rc = cli.interrupt(proc, group=False)  # ros2 launch forwards SIGINT to the node
    out = (cli.cwd / "launch.log").read_text()
    assert rc == 0 and "process has finished cleanly" in out, out[-3000:]


def test_ros2_launch_with_a_params_file_and_a_config(cli: Ros2, tmp_path: Path) -> None:
    params = tmp_path / "my.params.yaml"
    params.write_text(
        "/**/sim_node:\n  ros__parameters:\n    publish_rate_hz: 50.0\n"
        "    overrides: ['numerics.element_length_m=50']\n"
    )
    cases = cli.venv.path / "share" / "drillstring_sim" / "config" / "cases"
    config_file = sorted(cases.glob("*.yaml"))[0]
    proc = _launch(
        cli,
        f"params_file:={params}",
        f"config_file:={config_file}",
        f"bag_dir:={tmp_path / 'bags'}",
        node="/sim_node",
    )
    try:
        assert "data:" in cli.echo_once("/wob", "std_msgs/msg/Float64")
        assert cli.param_get("/sim_node", "publish_rate_hz") == "Double value is: 50.0"
        assert cli.param_get("/sim_node", "config_file") == f"String value is: {config_file}"
    finally:
        rc = cli.interrupt(proc, group=False)
    assert rc == 0, (cli.cwd / "launch.log").read_text()[-3000:]
    assert [p for p in (tmp_path / "bags").iterdir() if p.is_dir()]  # record: the default


def test_ros2_launch_hil_autodriller_with_ahc_in_lockstep(cli: Ros2, tmp_path: Path) -> None:
    """``hil.launch.py controller:=autodriller+ahc``: both controllers and sim_node up, the
    simulator stepping in lockstep on both command topics (the block moves: the pick-up)."""
    share = cli.venv.path / "share" / "drillstring_sim" / "config" / "default.yaml"
    cfg = yaml.safe_load(share.read_text())
    cfg.setdefault("numerics", {})["element_length_m"] = 50.0
    cfg.setdefault("drawworks", {}).update(enabled=True, initial_position_m=24.0)
    cfg.setdefault("bit_rock", {}).setdefault("penetration", {})["model"] = "detournay"
    config_file = tmp_path / "drilling.yaml"
    config_file.write_text(yaml.safe_dump(cfg))
    r = cli.run("launch", "drillstring_sim", "hil.launch.py", "--show-args", timeout=60)
    assert r.returncode == 0 and "autodriller" in r.stdout, r.stdout + r.stderr
    proc = cli.start(
        "launch", "drillstring_sim", "hil.launch.py", "controller:=autodriller+ahc",
        f"config_file:={config_file}", f"bag_dir:={tmp_path / 'bags'}", log_name="launch",
    )  # fmt: skip
    try:
        for node in ("/autodriller_node", "/ahc_node", "/sim_node"):
            cli.wait_for(
                ("node", "list", "--no-daemon", *SPIN_TIME),
                rf"^{re.escape(node)}$",
                _start_wait_s(cli.venv),
            )
        # lockstep on both command topics: the simulation advances, the block is hoisted (the
        # first command flows once sim_node has compiled its kernels: a reinstalled package's
        # first start, the nodes are listed before that)
        assert "data:" in cli.echo_once(
            "/drawworks/block_velocity_cmd",
            "std_msgs/msg/Float64",
            deadline_s=_start_wait_s(cli.venv),
        )
        end = time.monotonic() + 120.0
        text = ""
        while "pickup: hoisting off bottom" not in text and time.monotonic() < end:
            time.sleep(1.0)
            text = (cli.cwd / "launch.log").read_text()
        assert "pickup: hoisting off bottom" in text, text[-3000:]
    finally:
        rc = cli.interrupt(proc, group=False)
    assert rc == 0, (cli.cwd / "launch.log").read_text()[-3000:]


# -- the bench interface of issue 7: clock modes, services, parameters, joint_states ------------


def _start_node(cli: Ros2, *params: str, log_name: str) -> Any:
    args = ["run", "drillstring_sim", "sim_node", "--ros-args", "-p", COARSE, "-p", "record:=false"]
    for p in params:
        args += ["-p", p]
    return cli.start(*args, log_name=log_name)


def test_ros2_param_set_read_only_refused_and_live_applied(cli: Ros2) -> None:
    proc = _start_node(cli, log_name="params_node")
    try:
        cli.echo_once("/wob", "std_msgs/msg/Float64", deadline_s=_start_wait_s(cli.venv))
        cli.require_parameter("/sim_node", "clock_mode")
        out = cli.param_set("/sim_node", "publish_rate_hz", "20.0")
        assert out.startswith("Setting parameter failed") and "read" in out.lower(), out
        assert cli.param_get("/sim_node", "publish_rate_hz") == "Double value is: 100.0"
        # time_scale is live: half speed halves the publish rate
        assert cli.param_set("/sim_node", "time_scale", "0.5") == "Set parameter successful"
        rates = cli.hz("/wob", seconds=7.0)
        assert rates and rates[-1] == pytest.approx(50.0, rel=0.15), rates
    finally:
        assert cli.interrupt(proc) == 0, cli.logs()


def test_ros2_service_call_step_in_lockstep(cli: Ros2) -> None:
    proc = _start_node(cli, "clock_mode:=lockstep", log_name="lockstep_node")
    try:
        deadline = time.monotonic() + _start_wait_s(cli.venv)
        while proc.poll() is None and time.monotonic() < deadline:
            r = cli.run("service", "list", "--no-daemon", *SPIN_TIME)
            if "/sim_node/get_parameters" in r.stdout.split():
                break
        assert proc.poll() is None, (cli.cwd / "lockstep_node.log").read_text()[-3000:]
        cli.require_service("/sim_node/step")
        times = []
        for _ in range(3):
            out = cli.call("/sim_node/step", "std_srvs/srv/Trigger")
            assert "success=True" in out, out
            times.append(_number(_message(out)))
        assert times[0] < times[1] < times[2], times  # each step advances the sim time
        # stepped, not free-running: a second without a step adds no sim time, only the steps
        # (a retried call may have been served once more: a whole number of steps)
        time.sleep(1.0)
        t3 = _number(_message(cli.call("/sim_node/step", "std_srvs/srv/Trigger")))
        step = min(times[1] - times[0], times[2] - times[1])
        n = round((t3 - times[2]) / step)
        assert n in (1, 2) and t3 - times[2] == pytest.approx(n * step, rel=1e-6), (times, t3)
    finally:
        assert cli.interrupt(proc) == 0, cli.logs()


def test_ros2_topic_echo_once_joint_states(cli: Ros2) -> None:
    proc = _start_node(cli, log_name="joint_states_node")
    try:
        cli.echo_once("/wob", "std_msgs/msg/Float64", deadline_s=_start_wait_s(cli.venv))
        args = ("topic", "list", "--no-daemon", *SPIN_TIME)
        topics = cli.wait_for(args, r"^/joint_states$").split()
        assert "/joint_states" in topics, topics
        out = cli.echo_once("/joint_states", "sensor_msgs/msg/JointState")
        assert "stamp:" in out and "name:" in out and "effort:" in out, out
        names = re.findall(r"^- (\S+)", out.split("name:", 1)[1].split("position:")[0], re.M)
        # issue 19 added the drawworks' travelling block
        assert names == ["top_drive", "bit", "compensator", "monitor_point", "block"], out
    finally:
        assert cli.interrupt(proc) == 0, cli.logs()


def test_ros2_topic_echo_once_compact_state(cli: Ros2) -> None:
    """`compact_state` (issue 11): `ros2 topic echo` reads sim/state with its named layout."""
    proc = _start_node(cli, "compact_state:=true", "topics_rate_hz:=10.0", log_name="state_node")
    try:
        out = cli.echo_once(
            "/sim/state", "std_msgs/msg/Float64MultiArray", deadline_s=_start_wait_s(cli.venv)
        )
        label = re.search(r"label: (\S+)", out)
        assert label and label.group(1).startswith("stamp_sec,stamp_nanosec,"), out
        assert "wob_n" in label.group(1).split(","), out
        assert "data:" in out, out
    finally:
        assert cli.interrupt(proc) == 0, cli.logs()


def test_ros2_topic_echo_once_clock_in_lockstep_before_any_step(cli: Ros2) -> None:
    """A late subscriber (the CLI starts after the node) gets the lockstep sim time from /clock
    without a step: the node republishes it while idle."""
    proc = _start_node(cli, "clock_mode:=lockstep", log_name="idle_clock_node")
    try:
        out = cli.echo_once("/clock", "rosgraph_msgs/msg/Clock", deadline_s=_start_wait_s(cli.venv))
        assert re.search(r"sec: 0\s+nanosec: 0", out), out
    finally:
        assert cli.interrupt(proc) == 0, cli.logs()


def test_ros2_lifecycle_activates_a_node_started_with_autostart_false(cli: Ros2) -> None:
    """`autostart:=false`: `ros2 lifecycle get` shows inactive, /clock holds the initial time
    and nothing is stepped until `ros2 lifecycle set /sim_node activate`."""
    proc = _start_node(cli, "clock_mode:=fast", "autostart:=false", log_name="autostart_node")
    try:
        out = cli.echo_once("/clock", "rosgraph_msgs/msg/Clock", deadline_s=_start_wait_s(cli.venv))
        assert re.search(r"sec: 0\s+nanosec: 0", out), out
        state = cli.wait_for(("lifecycle", "get", "/sim_node"), r"^inactive")
        assert state.startswith("inactive"), state
        # a retried attempt may find the node active already (its first answer lost)
        cli.wait_for(("lifecycle", "set", "/sim_node", "activate"), r"Transitioning|Unknown")
        assert cli.wait_for(("lifecycle", "get", "/sim_node"), r"^active").startswith("active")
        out = cli.echo_once("/clock", "rosgraph_msgs/msg/Clock")
        assert not re.search(r"sec: 0\s+nanosec: 0", out), out  # stepping: time has moved on
    finally:
        assert cli.interrupt(proc) == 0, cli.logs()


# -- start-up (issue 7 item 9) -----------------------------------------------------------------


def test_compile_command_fills_the_cache_and_the_node_announces_compilation(
    cli: Ros2, tmp_path: Path
) -> None:
    """In the regular install: an empty cache is announced and filled by `drillstring-sim
    compile`; the second run compiles nothing."""
    import os
    import subprocess

    venv = cli.venv
    env = isolated_env(venv, tmp_path)
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba")  # a fresh, private cache
    exe = str(venv.path / "bin" / "drillstring-sim")
    notice = subprocess.run(
        [
            str(venv.python),
            "-c",
            "import drillstring_sim.model as m, drillstring_sim.model._jit as j; "
            "print(j.compile_notice())",
        ],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert notice.stdout.startswith("compiling ") and str(tmp_path / "numba") in notice.stdout
    first = subprocess.run(
        [exe, "compile"], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert first.returncode == 0, first.stdout + first.stderr
    # (after the progress line of issue 22's first start)
    ready = re.search(r"^(\d+) kernels ready \((\d+) compiled now\)", first.stdout, re.M)
    assert ready, first.stdout
    n = int(ready.group(2))
    assert n > 10 and any(os.scandir(tmp_path / "numba"))
    second = subprocess.run(
        [exe, "compile"], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert "(0 compiled now)" in second.stdout, second.stdout + second.stderr


def test_bench_startup_times_ros2_run(cli: Ros2) -> None:
    from drillstring_sim.bench.startup import run_startup_benchmark

    res = run_startup_benchmark(cli.venv.path, runs=1, keep_cache=True, timeout_s=120.0)
    assert res["command"] == "ros2 run drillstring_sim sim_node"
    assert 0.0 < res["first_start_s"] < 120.0 and 0.0 < res["cached_start_s"] < 120.0
    assert res["cache_files_removed"] == 0


def _applied(cli: Ros2) -> list[float]:
    """The values of one ``sim/applied_inputs`` [t, heave, dx, dy, rotary speed, force]."""
    out = cli.echo_once("/sim/applied_inputs", "std_msgs/msg/Float64MultiArray")
    return [float(v) for v in re.findall(r"^- (\S+)$", out.split("data:", 1)[1], re.M)]


def test_ros2_topic_pub_drives_the_node(cli: Ros2) -> None:
    """`ros2 topic pub` is the client of the input path (issue 11: in real time the stepping
    thread takes the input messages itself, out of the executor): the commanded rotary speed
    is applied, and the stream keeps the input fresh (no stale warning)."""
    proc = _start_node(cli, log_name="pub_node")
    pub = None
    try:
        cli.echo_once("/wob", "std_msgs/msg/Float64", deadline_s=_start_wait_s(cli.venv))
        pub = cli.start(
            "topic", "pub", "-r", "20", "/rotary_speed_cmd", "std_msgs/msg/Float64",
            "{data: 6.5}", log_name="pub_rotary",
        )  # fmt: skip
        deadline = time.monotonic() + 60.0
        while abs(_applied(cli)[4] - 6.5) > 1e-6:
            assert time.monotonic() < deadline, "rotary speed 6.5 never applied" + cli.logs()
            time.sleep(0.5)
        time.sleep(3.0)  # more than stale_timeout_s (1 s) of the stream
        assert _applied(cli)[4] == pytest.approx(6.5)
        log = (cli.cwd / "pub_node.log").read_text(errors="replace")
        assert "stale input" not in log, log[-3000:]
    finally:
        if pub is not None:
            cli.interrupt(pub)
        assert cli.interrupt(proc) == 0, cli.logs()
