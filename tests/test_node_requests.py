"""Requests to the live node (services, parameter sets, lifecycle transitions) and rejected
inputs: every one counted on /diagnostics (``drillstring_sim: requests``, ``inputs``) and in the
log once, with counts; a transition the state does not have is refused, never the end of the
node (issue 24: storms of commands).

The node runs as a subprocess (the production entry point) on this session's private domain,
with a coarse mesh; a probe in the test process calls its services.
"""

from __future__ import annotations

import math
import re
import signal
import time
from pathlib import Path
from typing import Any

from drillstring_sim.node.diagnostics import CountedLog, RequestLog, level_of

COARSE = "overrides:=['numerics.element_length_m=50']"
START_TIMEOUT_S = 120.0
COUNTED_LINE = re.compile(r"\] \[[^\]]+\]: (.+?): .*\(\+(\d+), (\d+) in all\)$")


def counted_lines(text: str) -> dict[str, tuple[int, int]]:
    """Per subject of the counted log lines: (sum of the +n, the last 'in all')."""
    out: dict[str, tuple[int, int]] = {}
    for line in text.splitlines():
        m = COUNTED_LINE.search(line.strip())
        if m:
            plus, _total = out.get(m.group(1), (0, 0))
            out[m.group(1)] = (plus + int(m.group(2)), int(m.group(3)))
    return out


# -- pure parts --------------------------------------------------------------------------------


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_counted_log_lines_add_up_to_the_count() -> None:
    clock = _Clock()
    lines: list[str] = []
    log = CountedLog(lines.append, quiet_s=1.0, remind_s=10.0, clock=clock)
    for _ in range(5000):  # a 5 kHz storm of one second
        log.note("rejected input on /x", "value is nan (not finite)")
        clock.t += 2e-4
    log.flush()  # still going on, not due: nothing
    assert len(lines) == 1 and lines[0].endswith("(+1, 1 in all)")
    clock.t += 1.5  # quiet for a second: the episode ends in one line
    log.flush()
    assert len(lines) == 2 and lines[1].endswith("(+4999, 5000 in all)"), lines
    log.note("rejected input on /x", "value 1e9 is outside [-25, 25]")  # a new episode
    assert lines[-1] == "rejected input on /x: value 1e9 is outside [-25, 25] (+1, 5001 in all)"
    for _ in range(30):  # a long storm: a line every remind_s while it lasts
        clock.t += 0.5
        log.note("rejected input on /x", "value is inf (not finite)")
        log.flush()
    assert len(lines) == 4, lines  # one episode with the 1e9: a line 10 s after its start
    log.note("rejected input on /y", "r")
    log.flush(force=True)  # the stop: every pending count
    parsed = counted_lines("\n".join(f"[W] [n]: {line}" for line in lines))
    assert parsed == {"rejected input on /x": (5031, 5031), "rejected input on /y": (1, 1)}
    assert log.total("rejected input on /x") == 5031 and log.total("/z") == 0


def test_request_log_counts_calls_and_refusals() -> None:
    lines: list[str] = []

    class Log:
        def warning(self, text: str) -> None:
            lines.append(text)

    requests = RequestLog(Log())
    requests.record("step", True)
    requests.record("step", False, "step refused: stepping needs clock_mode lockstep")
    requests.record("parameters", False, "time_scale = 1000.0: out of range")
    requests.flush(force=True)
    st = requests.status()
    values = {kv.key: kv.value for kv in st.values}
    assert values["step/calls"] == "2" and values["step/refused"] == "1"
    assert values["parameters/refused"] == "1" and values["refused_total"] == "2"
    assert level_of(st) == 0 and "2 request(s) refused" in st.message
    assert lines == [
        "refused ~/step: step refused: stepping needs clock_mode lockstep (+1, 1 in all)",
        "refused parameter set: time_scale = 1000.0: out of range (+1, 1 in all)",
    ]


# -- the live node -----------------------------------------------------------------------------


class _Client:
    """Service clients of the probe (the test process's rclpy context)."""

    def __init__(self, context: Any) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.node = Node(f"requests_probe_{time.monotonic_ns()}", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.clients: dict[str, Any] = {}

    def call(self, srv_type: Any, name: str, request: Any, timeout_s: float = 10.0) -> Any:
        client = self.clients.get(name)
        if client is None:
            client = self.clients[name] = self.node.create_client(srv_type, name)
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():
            assert time.monotonic() < deadline, f"no service {name}"
            self.executor.spin_once(timeout_sec=0.05)
        future = client.call_async(request)
        while not future.done():
            assert time.monotonic() < deadline, f"no answer from {name}"
            self.executor.spin_once(timeout_sec=0.05)
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def _change_state(client: _Client, transition_id: int = 0, label: str = "") -> bool:
    from lifecycle_msgs.srv import ChangeState

    req = ChangeState.Request()
    req.transition.id, req.transition.label = transition_id, label
    return bool(client.call(ChangeState, "/sim_node/change_state", req).success)


def _set_param(client: _Client, name: str, value: Any) -> bool:
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    if value is None:
        pv = ParameterValue(type=ParameterType.PARAMETER_NOT_SET)
    elif isinstance(value, float):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=int(value))
    req = SetParameters.Request(parameters=[Parameter(name=name, value=pv)])
    return bool(client.call(SetParameters, "/sim_node/set_parameters", req).results[0].successful)


def _trigger(client: _Client, service: str) -> bool:
    from std_srvs.srv import Trigger

    return bool(client.call(Trigger, f"/sim_node/{service}", Trigger.Request()).success)


def test_refused_requests_and_rejected_inputs_are_counted_once(
    start_node: Any, rclpy_context: Any, tmp_path: Path
) -> None:
    """A lifecycle manager asking by id for a transition the state does not have ended the
    node before (rclpy raised "Transition is not registered" in the service callback)."""
    from std_msgs.msg import Float64

    from drillstring_sim.bag import read_bag

    node = start_node(
        "-p", COARSE, "-p", "clock_mode:=lockstep", "-p", f"bag_dir:={tmp_path / 'bags'}"
    )
    client = _Client(rclpy_context)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while "active: stepping" not in node.output():
            assert node.proc.poll() is None and time.monotonic() < deadline, node.output()
            time.sleep(0.1)
        # lifecycle: activate (3) while active, by id and by label; an unknown label
        assert not _change_state(client, 3)
        assert not _change_state(client, label="activate")
        assert not _change_state(client, label="bogus")
        assert _change_state(client, 4)  # deactivate
        assert not _change_state(client, 4)  # deactivate again, by id
        assert _change_state(client, 3)  # activate
        assert node.proc.poll() is None, node.output()
        # services: a restore before any snapshot, a step of the lockstep node
        assert not _trigger(client, "restore")
        assert _trigger(client, "step")
        # parameters: out of range, read-only, undeclared, an attempt to delete, a valid one
        assert not _set_param(client, "time_scale", 1000.0)
        assert not _set_param(client, "publish_rate_hz", 50.0)
        assert not _set_param(client, "no_such_parameter", 1)
        assert not _set_param(client, "time_scale", None)
        assert _set_param(client, "time_scale", 2.0)
        # rejected inputs: NaN and out-of-range commands
        pub = client.node.create_publisher(Float64, "/rotary_speed_cmd", 10)
        t0 = time.monotonic()
        while pub.get_subscription_count() == 0:
            assert time.monotonic() - t0 < 20.0
            time.sleep(0.05)
        time.sleep(0.5)
        for k in range(40):
            pub.publish(Float64(data=math.nan if k % 2 else 1e9))
            time.sleep(0.005)
        time.sleep(1.0)
        assert node.proc.poll() is None, node.output()
    finally:
        client.close()
    assert node.stop(signal.SIGINT) == 0
    log = node.output()
    assert "Traceback" not in log, log[-3000:]
    bag = next(p for p in (tmp_path / "bags").iterdir() if p.is_dir())
    series = read_bag(bag, ["/diagnostics", "/rotary_speed_cmd"])
    in_bag = len(series["/rotary_speed_cmd"])
    assert 0 < in_bag <= 40
    last = series["/diagnostics"].messages[-1]  # the final report, after the stop's drain
    values: dict[str, str] = {}
    for st in last.status:
        values.update({f"{st.name}|{kv.key}": kv.value for kv in st.values})
    req = "drillstring_sim: requests|"
    expected = {
        "lifecycle/calls": 6,
        "lifecycle/refused": 4,
        "restore/refused": 1,
        "step/calls": 1,
        "step/refused": 0,
        "parameters/calls": 5,
        "parameters/refused": 4,
    }
    assert {k: int(values[req + k]) for k in expected} == expected, values
    assert int(values["drillstring_sim: inputs|/rotary_speed_cmd/rejected"]) == in_bag
    counted = counted_lines(log)
    assert counted["rejected input on /rotary_speed_cmd"] == (in_bag, in_bag), counted
    assert counted["refused lifecycle transition"] == (4, 4), counted
    assert counted["refused parameter set"] == (4, 4), counted
    assert counted["refused ~/restore"] == (1, 1), counted
    # each refusal's line says what was asked and why
    assert re.search(r"refused lifecycle transition: id 3 not available in state active", log)
    assert "Trying to set a read-only parameter" in log and "no_such_parameter" in log


def test_lockstep_timeouts_are_counted_on_diagnostics_and_in_the_log(
    start_node: Any, tmp_path: Path
) -> None:
    """Each synchronous wait that ends at lockstep_timeout_s counts once on /diagnostics and in
    the log (the log had one throttled line a second: five timeouts a second were one line)."""
    from drillstring_sim.bag import read_bag
    from drillstring_sim.hil.processes import counted_total

    node = start_node(
        "-p",
        COARSE,
        "-p",
        "clock_mode:=lockstep",
        "-p",
        "lockstep_wait_for:=[rotary_speed_cmd]",
        "-p",
        "lockstep_timeout_s:=0.2",
        "-p",
        f"bag_dir:={tmp_path / 'bags'}",
    )
    deadline = time.monotonic() + START_TIMEOUT_S
    while counted_total(node.output(), "lockstep") < 1:
        assert node.proc.poll() is None and time.monotonic() < deadline, node.output()
        time.sleep(0.1)
    time.sleep(3.0)  # no controller answers: about five timeouts a second
    assert node.stop(signal.SIGTERM) == 0
    log = node.output()
    bag = next(p for p in (tmp_path / "bags").iterdir() if p.is_dir())
    last = read_bag(bag, ["/diagnostics"])["/diagnostics"].messages[-1]
    clock = next(st for st in last.status if st.name == "drillstring_sim: clock")
    timeouts = int({kv.key: kv.value for kv in clock.values}["lockstep_timeouts"])
    assert timeouts >= 10, log[-2000:]
    assert counted_lines(log)["lockstep"] == (timeouts, timeouts), log[-2000:]
