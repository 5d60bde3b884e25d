"""The dashboard in a real browser, and the Foxglove server with a protocol client (slow).

The node is started through its production entry point (``start_node``, tests/conftest.py), in a
namespace; ``drillstring-sim dashboard`` attaches to it and headless Chromium (Debian's
``chromium``, driven by Playwright: its own browser download is not used) drives the page. The
Foxglove test speaks the documented WebSocket protocol with tornado's client.

``DRILLSTRING_SIM_DASHBOARD_SCREENSHOT=docs/dashboard.png`` also writes the page's screenshot
there (the README's picture).
"""

from __future__ import annotations

import asyncio
import json
import os
import re
import select
import shutil
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from conftest import wait_for

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.slow
NS = "/vt"
CHROMIUM_ARGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
START_TIMEOUT_S = 180.0  # a first start compiles the model's kernels; CI machines are shared


class Command:
    """A ``drillstring-sim`` sub-command as a subprocess; its address read from its output."""

    def __init__(self, args: list[str], env: dict[str, str], cwd: Path, pattern: str) -> None:
        self.log = cwd / f"{args[0]}.log"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "drillstring_sim.cli", *args],
            env=env,
            cwd=cwd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        self.lines: list[str] = []
        self.address = self._read_until(pattern, START_TIMEOUT_S)

    def _read_until(self, pattern: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        assert self.proc.stdout is not None
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.5)
            if ready:
                line = self.proc.stdout.readline().decode(errors="replace")
                if not line and self.proc.poll() is not None:
                    break
                self.lines.append(line)
                m = re.search(pattern, line)
                if m:
                    return m.group(0)
            elif self.proc.poll() is not None:
                break
        raise AssertionError(f"no {pattern!r} in the output:\n{''.join(self.lines)[-3000:]}")

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
            return -9


class Probe:
    """The node's stamped outputs as a plain subscriber sees them."""

    def __init__(self, ctx: Any) -> None:
        from geometry_msgs.msg import WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.node = Node("view_test_probe", namespace=NS, context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.joints: dict[int, Any] = {}
        self.wob: dict[int, float] = {}
        self.applied: list[list[float]] = []
        self.newest_ns = 0

        def on_js(m: Any) -> None:
            t = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            self.joints[t] = m
            self.newest_ns = max(self.newest_ns, t)

        def on_wrench(m: Any) -> None:
            t = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            self.wob[t] = m.wrench.force.z

        self.node.create_subscription(JointState, "joint_states", on_js, 200)
        self.node.create_subscription(WrenchStamped, "bit/wrench", on_wrench, 200)
        self.node.create_subscription(
            Float64MultiArray,
            "sim/applied_inputs",
            lambda m: self.applied.append(list(m.data)),
            200,
        )

        # spun all the time in a thread of its own, so it keeps up while the test waits on the page
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop:
            self.executor.spin_once(timeout_sec=0.1)

    def spin(self) -> None:
        time.sleep(0.05)

    def close(self) -> None:
        self._stop = True
        self._thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()


def _readouts(page: Any) -> dict[str, tuple[float, int]]:
    """{signal: (SI value, stamp ns)} of the page's readouts."""
    cells = page.evaluate(
        """() => Array.from(document.querySelectorAll('#ds-readouts td[data-signal]')).map(
            td => [td.dataset.signal, td.dataset.si, td.dataset.tNs, td.textContent])"""
    )
    return {name: (float(si), int(t)) for name, si, t, _text in cells}


def _text(page: Any, element_id: str) -> str:
    return page.evaluate(f"() => document.getElementById('{element_id}').textContent")


def _wait_page(page: Any, predicate: Any, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        page.wait_for_timeout(100)
    raise AssertionError(f"page: {what} not within {timeout} s")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium (Debian package) is not installed")
def test_dashboard_in_headless_chromium(
    start_node: Any, ros_env: dict[str, str], rclpy_context: Any, tmp_path: Path
) -> None:
    from playwright.sync_api import sync_playwright

    node = start_node("-r", f"__ns:={NS}", "-p", "record:=false")
    dash = Command(
        ["dashboard", "--port", "0", "--namespace", NS],
        ros_env,
        tmp_path,
        r"http://127\.0\.0\.1:\d+/",
    )
    probe = Probe(rclpy_context)
    console: list[tuple[str, str]] = []
    try:
        assert wait_for(lambda: len(probe.joints) > 20, START_TIMEOUT_S, probe.spin), node.output()
        with sync_playwright() as pw:
            context = pw.chromium.launch_persistent_context(
                str(tmp_path / "chromium-profile"),  # empty: a fresh user data dir
                executable_path=CHROMIUM,
                args=CHROMIUM_ARGS,
                headless=True,
                viewport={"width": 1500, "height": 1050},
            )
            context.set_default_timeout(120_000)  # a shared, busy machine
            page = context.new_page()
            page.on("console", lambda m: console.append((m.type, m.text)))
            page.on("pageerror", lambda e: console.append(("pageerror", str(e))))
            t0 = time.monotonic()
            page.goto(dash.address, timeout=180_000)
            _wait_page(page, lambda: "wob" in _readouts(page), 60, "the first readouts")
            load_s = time.monotonic() - t0
            # refresh rate: the page acknowledges every refresh it has painted
            n0 = int(page.evaluate("() => document.body.dataset.refreshes || 0"))
            page.wait_for_timeout(3000)
            n1 = int(page.evaluate("() => document.body.dataset.refreshes || 0"))
            rate_hz = (n1 - n0) / 3.0
            print(f"page load {load_s:.2f} s (to the first values), refresh {rate_hz:.1f} Hz")
            # the rate is the benchmark's target (bench --node --dashboard); here: it refreshes
            assert n1 > n0, "the page did not refresh in 3 s"

            # the values shown are the published ones, and recent: a period the probe has
            # received (on a busy machine a reliable reader can miss one: read again)
            deadline = time.monotonic() + 60.0
            while True:
                for _ in range(20):
                    probe.spin()
                shown = _readouts(page)
                newest_at_read = probe.newest_ns
                t_page, wob_t = shown["hook_load"][1], shown["wob"][1]
                received = t_page in probe.joints and wob_t in probe.wob
                if received or time.monotonic() > deadline:
                    break
            assert received, ("no period shown was received", t_page, newest_at_read)
            js = probe.joints[t_page]
            assert shown["hook_load"][0] == js.effort[2]
            assert shown["surface_torque"][0] == js.effort[0]
            assert shown["top_speed"][0] == js.velocity[0]
            assert shown["bit_speed"][0] == js.velocity[1]
            assert shown["stroke"][0] == js.position[2]
            assert shown["wob"][0] == probe.wob[wob_t]
            lag_s = (newest_at_read - t_page) * 1e-9
            print(f"page behind the newest joint_states by {lag_s * 1e3:.0f} ms (sim time)")
            assert lag_s < 3.0 / max(rate_hz, 1.0) + 0.3

            # units: oilfield, remembered by the browser across a reload
            page.get_by_text("Oilfield", exact=True).click()
            _wait_page(page, lambda: "klbf" in _text(page, "ds-readouts"), 10, "klbf")
            page.reload()
            _wait_page(page, lambda: "klbf" in _text(page, "ds-readouts"), 30, "klbf again")
            assert "rpm (" in _text(page, "ds-readouts")
            page.get_by_text("SI", exact=True).click()
            _wait_page(page, lambda: "kN" in _text(page, "ds-readouts"), 10, "kN")

            # the rotary set-point changes the applied rotary speed
            box = page.locator(".ds-setpoint input")
            box.fill("6.5")
            box.press("Enter")
            page.locator(".ds-set-rotary button").click()
            assert wait_for(
                lambda: any(a[4] == 6.5 for a in probe.applied[-500:]), 60.0, probe.spin
            ), "sim/applied_inputs never carried the 6.5 rad/s set-point"
            _wait_page(
                page,
                lambda: "applied by the node" in _text(page, "ds-answers"),
                10,
                "the set-point applied",
            )
            # out of range: the node's own refusal is shown, the node runs on
            box.fill("30")
            box.press("Enter")
            page.locator(".ds-set-rotary button").click()
            _wait_page(
                page,
                lambda: "refused by the node" in _text(page, "ds-answers"),
                15,
                "the node's refusal",
            )
            assert "outside" in _text(page, "ds-answers")
            assert probe.applied[-1][4] == 6.5
            # a refused parameter: time_scale beyond its range
            ts = page.locator(".ds-time-scale input")
            ts.fill("1000")
            ts.press("Enter")
            _wait_page(
                page,
                lambda: (
                    "set time_scale: refused" in _text(page, "ds-answers")
                    and float(ts.input_value() or "nan") == 1.0
                ),  # the node's value shown again
                15,
                "the refused time_scale",
            )

            # pause stops sim time; a step advances it by one period
            page.locator(".ds-pause button").click()
            _wait_page(page, lambda: "pause: paused" in _text(page, "ds-answers"), 15, "paused")
            sim_time = "() => document.querySelector('[data-sim-time-ns]').dataset.simTimeNs"
            page.wait_for_timeout(1500)
            t_a = int(page.evaluate(sim_time))
            page.wait_for_timeout(1500)
            t_b = int(page.evaluate(sim_time))
            assert t_a == t_b, "sim time went on after the pause"
            # the probe (its queue drained) saw the same last period, and nothing after it
            assert wait_for(lambda: probe.newest_ns == t_a, 20.0, probe.spin), (
                t_a,
                probe.newest_ns,
            )
            frozen = t_a
            assert not wait_for(lambda: probe.newest_ns > frozen, 1.0, probe.spin)
            assert _readouts(page)["hook_load"][0] == probe.joints[frozen].effort[2]
            page.locator(".ds-step button").click()
            _wait_page(page, lambda: "step: sim time" in _text(page, "ds-answers"), 15, "a step")
            assert wait_for(lambda: probe.newest_ns == frozen + 10_000_000, 10.0, probe.spin)
            page.wait_for_timeout(1000)  # the page shows the stepped period (paused: exactly)
            assert (
                int(
                    page.evaluate(
                        "() => document.querySelector('[data-sim-time-ns]').dataset.simTimeNs"
                    )
                )
                == frozen + 10_000_000
            )
            _wait_page(page, lambda: "(paused)" in _text(page, "ds-readouts"), 5, "(paused)")
            page.locator(".ds-pause button").click()  # now labelled Resume
            _wait_page(page, lambda: "resume: running" in _text(page, "ds-answers"), 15, "resume")
            assert wait_for(lambda: probe.newest_ns > frozen + 50_000_000, 10.0, probe.spin)
            assert "OK" in _text(page, "ds-diag") and "drillstring_sim: simulator" in _text(
                page, "ds-diag"
            )

            shot = tmp_path / "dashboard.png"
            page.wait_for_timeout(2000)
            page.screenshot(path=str(shot), timeout=60_000)
            assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
            keep = os.environ.get("DRILLSTRING_SIM_DASHBOARD_SCREENSHOT")
            if keep:
                shutil.copy(shot, keep)
            context.close()
        errors = [c for c in console if c[0] in ("error", "pageerror")]
        assert not errors, errors
    finally:
        probe.close()
        rc = dash.stop()
        node_rc = node.stop()
    assert rc == 0, "".join(dash.lines)[-2000:]
    assert node_rc == 0, node.output()[-2000:]


def _foxglove_session(url: str, topic: str, seconds: float) -> tuple[dict, list, str | None]:
    """Connect, read the advertisements, subscribe ``topic``, collect its messages."""
    from tornado.websocket import websocket_connect

    async def run() -> tuple[dict, list, str | None]:
        ws = await websocket_connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"])
        channels: dict[str, dict] = {}
        received: list[tuple[int, bytes]] = []
        info = None
        sub_id = 7
        end = time.monotonic() + seconds
        subscribed_at = None
        while time.monotonic() < end:
            try:
                msg = await asyncio.wait_for(ws.read_message(), 0.5)
            except TimeoutError:
                continue
            if msg is None:
                break
            if isinstance(msg, str):
                d = json.loads(msg)
                if d["op"] == "serverInfo":
                    info = d
                elif d["op"] == "advertise":
                    channels.update({c["topic"]: c for c in d["channels"]})
                    if topic in channels and subscribed_at is None:
                        subscribe = {"id": sub_id, "channelId": channels[topic]["id"]}
                        await ws.write_message(
                            json.dumps({"op": "subscribe", "subscriptions": [subscribe]})
                        )
                        subscribed_at = time.monotonic()
                        end = subscribed_at + seconds
            elif msg[0] == 0x01:  # Message Data: opcode, uint32 subscription, uint64 time
                sid, log_time = struct.unpack_from("<IQ", msg, 1)
                assert sid == sub_id
                received.append((log_time, bytes(msg[13:])))
        protocol = ws.selected_subprotocol
        ws.close()
        return channels, received, protocol if info else None

    return asyncio.run(run())


def test_foxglove_server_advertises_ros2msg_and_serves_the_bag_s_values(
    start_node: Any, ros_env: dict[str, str], tmp_path: Path
) -> None:
    from drillstring_sim.bag import read_float64

    node = start_node("-p", f"bag_dir:={tmp_path / 'bags'}")
    fox = Command(["foxglove", "--port", "0"], ros_env, tmp_path, r"ws://127\.0\.0\.1:\d+")
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        channels: dict = {}
        while time.monotonic() < deadline and "/joint_states" not in channels:
            channels, _, _ = _foxglove_session(fox.address, "/none", 1.0)
        channels, received, protocol = _foxglove_session(fox.address, "/wob", 3.0)
    finally:
        fox_rc = fox.stop()
        node_rc = node.stop()
    assert fox_rc == 0 and node_rc == 0, "".join(fox.lines)[-2000:] + node.output()[-2000:]
    assert protocol == "foxglove.sdk.v1"
    for topic, msg_type in (
        ("/wob", "std_msgs/msg/Float64"),
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/string/markers", "visualization_msgs/msg/MarkerArray"),
        ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
        ("/sim/config", "std_msgs/msg/String"),
        ("/clock", "rosgraph_msgs/msg/Clock"),
    ):
        c = channels[topic]
        assert (c["encoding"], c["schemaName"], c.get("schemaEncoding")) == (
            "cdr",
            msg_type,
            "ros2msg",
        )
    assert channels["/wob"]["schema"].strip().endswith("\nfloat64 data")  # the .msg text
    assert "MSG: std_msgs/Header" in channels["/joint_states"]["schema"]
    assert "/rosout" not in channels
    assert len(received) > 100, len(received)
    values = [struct.unpack_from("<d", data, 4)[0] for _, data in received]
    bags = sorted((tmp_path / "bags").iterdir())
    t_bag, wob_bag = read_float64(bags[-1], ["/wob"])["/wob"]
    bag_values = wob_bag.tolist()
    start = bag_values.index(values[0])
    assert bag_values[start : start + len(values)] == values  # every message, in order, exact
    # logged at the sim time (the node's /clock), as the bag logs them: within a few periods
    for (log_time, _), t in zip(received, t_bag[start : start + len(values)], strict=True):
        assert abs(int(log_time) - int(t)) < 500_000_000
