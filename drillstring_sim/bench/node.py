"""Benchmark of the live node (``drillstring-sim bench --node`` prints what this returns), and
of lockstep stepping (``drillstring-sim bench --lockstep N``: :func:`run_lockstep_benchmark`).

:func:`run_node_benchmark` starts ``sim_node`` as a subprocess through its production entry point
(``python -m drillstring_sim.node.launch``; real time, default config unless overridden), on a
private DDS domain restricted to localhost, and measures with a probe node in this process:

- publish-period jitter of ``wob``: deviation of each inter-arrival time from the nominal period
  (median and p99 of ``|dt - T|``), and the arrival rate;
- CPU use of the node process: (utime + stime) from /proc/<pid>/stat over the window, as a
  fraction of one core;
- command latency: once the applied rotary speed is steady, the probe steps
  ``rotary_speed_cmd`` by 0.01 rad/s and times the arrival of the first ``sim/applied_inputs``
  (``sim/state`` with ``compact_state``) whose rotary speed differs from the one before the
  send: the first output computed with the new command (:func:`run_node_benchmark` says why
  it waits);
- both at the probe's callback (what a Python controller sees: it includes the probe's own
  executor, 0.2-0.6 ms a message here) and, ``*_rx_*``, at the DDS reception of the message
  (rclpy's message info ``received_timestamp``: the node and the transport only);
- real-time headroom and the node's own input-to-output latency, from /diagnostics.

With ``input_stream_hz`` another process (:func:`stream_inputs`) publishes ``platform/heave``
at that rate through the measurement, as a controller closing its loop every period would (an
active heave compensator's motion reference): the node then takes one input message per
period (or more) besides the probe's commands.
"""

from __future__ import annotations

import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROTARY_INDEX = 4  # sim/applied_inputs layout [t, heave, dx, dy, rotary speed, force]
# The command latency (run_node_benchmark): the node reaches a new input sample within this
# (config inputs.hold_max_s), and a command is sent once this many applied speeds in a row
# are equal, waiting at most SETTLE_TIMEOUT_S.
PROBE_HOLD_MAX_S = 0.02
SETTLED_OUTPUTS = 3
SETTLE_TIMEOUT_S = 1.0
EFFECT_TIMEOUT_S = 1.0  # a command whose effect has not arrived by then: command_no_effect
NODE_PERIOD_S = 0.01  # sim_node's default output period (publish_rate_hz 100)


class NodeBenchmarkError(RuntimeError):
    """The node did not start or publish within the allotted time."""


def _cpu_seconds(pid: int) -> float:
    """utime + stime of a process (s) from /proc/<pid>/stat."""
    text = Path(f"/proc/{pid}/stat").read_text()
    fields = text[text.rindex(")") + 2 :].split()
    ticks = int(fields[11]) + int(fields[12])  # utime, stime (fields 14, 15 of stat(5))
    return ticks / os.sysconf("SC_CLK_TCK")


def _stats(samples: list[float]) -> dict[str, float]:
    if not samples:
        return {"n": 0, "median": math.nan, "p99": math.nan, "max": math.nan}
    a = np.asarray(samples, dtype=np.float64)
    return {
        "n": int(a.size),
        "median": float(np.median(a)),
        "p99": float(np.quantile(a, 0.99)),
        "max": float(a.max()),
    }


class _Probe:
    """Subscriber/publisher node recording arrival times (monotonic s).

    ``compact``: the jitter and the command's effect are taken on ``sim/state`` (every period),
    else on ``wob`` and ``sim/applied_inputs``.
    """

    def __init__(self, context: Any, compact: bool = False) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from std_msgs.msg import Float64, Float64MultiArray

        from drillstring_sim.node.state import STATE_INDEX, STATE_TOPIC

        self.node = Node("drillstring_sim_bench_probe", context=context)
        self.lock = threading.Lock()
        self.wob_arrivals: list[float] = []  # arrivals of the jitter topic (callback, monotonic)
        self.wob_rx_ns: list[int] = []  # the same messages' DDS reception times (wall clock)
        # (arrival in the callback, monotonic; rotary speed; DDS reception, wall clock ns)
        self.applied: list[tuple[float, float, int]] = []
        self.loads: list[float] = []
        self.rtfs: list[float] = []
        self.overruns: list[int] = []
        self.node_latency_ms: list[float] = []  # /diagnostics windows' median
        self.node_latency_p99_ms: list[float] = []  # and p99
        if compact:
            self._rotary = STATE_INDEX["rotary_speed_cmd_rad_s"]
            self.node.create_subscription(Float64MultiArray, STATE_TOPIC, self._on_state, 200)
        else:
            self._rotary = ROTARY_INDEX
            self.node.create_subscription(Float64, "wob", self._on_wob, 50)
            self.node.create_subscription(
                Float64MultiArray, "sim/applied_inputs", self._on_applied, 50
            )
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.cmd_pub = self.node.create_publisher(Float64, "rotary_speed_cmd", 10)
        self._Float64 = Float64
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    # The callbacks take rclpy's message info: ``received_timestamp`` is when DDS received the
    # message (the middleware's receive thread, wall clock ns), before this probe's Python
    # executor got to it; the ``*_rx_*`` figures use it, the others the callback's time.
    def _on_wob(self, msg: Any, info: dict[str, Any]) -> None:
        t = time.monotonic()
        with self.lock:
            self.wob_arrivals.append(t)
            self.wob_rx_ns.append(int(info["received_timestamp"]))

    def _on_applied(self, msg: Any, info: dict[str, Any]) -> None:
        t = time.monotonic()
        with self.lock:
            self.applied.append((t, float(msg.data[self._rotary]), int(info["received_timestamp"])))

    def _on_state(self, msg: Any, info: dict[str, Any]) -> None:
        t = time.monotonic()
        rx = int(info["received_timestamp"])
        with self.lock:
            self.wob_arrivals.append(t)
            self.wob_rx_ns.append(rx)
            self.applied.append((t, float(msg.data[self._rotary]), rx))

    def _on_diag(self, msg: Any) -> None:
        for status in msg.status:
            if status.name != "drillstring_sim: pacing":
                continue
            values = {kv.key: kv.value for kv in status.values}
            with self.lock:
                try:
                    if int(values.get("steps", "0")) > 0:
                        self.loads.append(float(values["load"]))
                        self.rtfs.append(float(values["real_time_factor"]))
                        self.overruns.append(int(values["overruns"]))
                    if int(values.get("latency_samples", "0")) > 0:
                        self.node_latency_ms.append(float(values["latency_median_ms"]))
                        self.node_latency_p99_ms.append(float(values["latency_p99_ms"]))
                except (KeyError, ValueError):
                    pass

    def send(self, value: float) -> tuple[float, int]:
        """Publish a rotary speed command; returns the send time (monotonic s, wall ns)."""
        t, t_ns = time.monotonic(), time.time_ns()
        self.cmd_pub.publish(self._Float64(data=value))
        return t, t_ns

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()


def run_node_benchmark(
    duration_s: float = 10.0,
    overrides: tuple[str, ...] = (),
    publish_rate_hz: float = 100.0,
    startup_timeout_s: float = 120.0,
    command_period_s: float = 0.05,
    rotary_speeds_rad_s: tuple[float, float] = (5.0, 5.01),
    *,
    compact_state: bool = False,
    topics_rate_hz: float = 0.0,
    publish_at: str = "deadline",
    node_params: tuple[str, ...] = (),
    input_stream_hz: float = 0.0,
    attach: Any = None,
) -> dict[str, Any]:
    """Run ``sim_node`` for ``duration_s`` wall seconds of measurement; return the numbers.

    Times in the result are in milliseconds (keys say so), latencies also in output periods;
    ``cpu_fraction`` is of one core; ``real_time_factor`` and ``overruns`` are the node's own
    (/diagnostics, pacing). ``compact_state``, ``topics_rate_hz``, ``publish_at``: the node's
    parameters; with ``compact_state`` the jitter and the latency are measured on sim/state.
    ``node_params``: further ``name:=value`` node parameters (e.g. ``markers_rate_hz:=1.0``).
    ``input_stream_hz``: a stream of ``platform/heave`` at that rate during the measurement
    (0: none; module docstring). ``attach``: another client of the node run through the
    measurement (``start(env, cwd)``, ``begin()``, ``end() -> dict`` merged into the result,
    ``stop()``), e.g. the dashboard (view/bench_attach.py).

    The command latency needs an applied rotary speed that is steady when a command is sent:
    the node shapes its inputs (model/inputs.py: a new sample is reached over the time since
    the previous one, at most ``inputs.hold_max_s``, under a top-drive acceleration limit), so
    with commands that keep changing every output differs from the one before and "the first
    output that differs" would be the next output, whatever the command did. The probe
    therefore sends small steps (``rotary_speeds_rad_s``, 0.01 rad/s apart), the node runs with
    ``inputs.hold_max_s`` = :data:`PROBE_HOLD_MAX_S` (unless ``overrides`` sets it; it shapes
    the input path only, not the cost of a step), and each command waits until the last
    :data:`SETTLED_OUTPUTS` applied speeds are equal; a command sent before that (after
    :data:`SETTLE_TIMEOUT_S`) is not timed (``command_unsettled``), nor one whose effect has
    not arrived within :data:`EFFECT_TIMEOUT_S` (``command_no_effect``: a late effect inside
    that window is timed, so a slow node shows in the p99 instead of dropping out).
    """
    if not duration_s > 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s!r}")
    if not 0.1 <= publish_rate_hz <= 1000.0:
        raise ValueError(f"publish_rate_hz must be in [0.1, 1000], got {publish_rate_hz!r}")
    if not (input_stream_hz == 0.0 or 1.0 <= input_stream_hz <= 10000.0):
        raise ValueError(f"input_stream_hz must be 0 or in [1, 10000], got {input_stream_hz!r}")
    if publish_at not in ("deadline", "computed"):
        raise ValueError(f"publish_at must be 'deadline' or 'computed', got {publish_at!r}")
    import rclpy
    from rclpy.context import Context

    sys.setswitchinterval(0.0005)  # the probe's callbacks are not held up by the main thread
    domain = random.SystemRandom().randint(1, 101)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    repo = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (repo, env.get("PYTHONPATH", "")) if p)
    if not any(o.split("=", 1)[0].strip() == "inputs.hold_max_s" for o in overrides):
        overrides = (*overrides, f"inputs.hold_max_s={PROBE_HOLD_MAX_S}")
    overrides_arg = "[" + ", ".join(f"'{o}'" for o in overrides) + "]"
    with tempfile.TemporaryDirectory(prefix="drillstring_bench_") as tmp:
        args = [
            sys.executable,
            "-m",
            "drillstring_sim.node.launch",
            "--ros-args",
            "-p",
            "record:=false",
            "-p",
            f"publish_rate_hz:={float(publish_rate_hz)}",
            "-p",
            f"publish_at:={publish_at}",
        ]
        if compact_state:
            args += ["-p", "compact_state:=true"]
        if topics_rate_hz:
            args += ["-p", f"topics_rate_hz:={float(topics_rate_hz)}"]
        if overrides:
            args += ["-p", f"overrides:={overrides_arg}"]
        for item in node_params:
            args += ["-p", item]
        log = open(Path(tmp) / "node.log", "wb")  # closed in finally
        proc = subprocess.Popen(args, env=env, cwd=tmp, stdout=log, stderr=subprocess.STDOUT)
        ctx = Context()
        rclpy.init(
            context=ctx,
            domain_id=domain,
            signal_handler_options=rclpy.signals.SignalHandlerOptions.NO,
        )
        probe = None
        stream: subprocess.Popen[bytes] | None = None
        try:
            probe = _Probe(ctx, compact=compact_state)
            deadline = time.monotonic() + startup_timeout_s
            while time.monotonic() < deadline and proc.poll() is None:
                with probe.lock:
                    if len(probe.wob_arrivals) >= 20 and probe.applied:
                        break
                time.sleep(0.05)
            else:
                log.flush()
                tail = (Path(tmp) / "node.log").read_text(errors="replace")[-2000:]
                raise NodeBenchmarkError(f"sim_node did not start publishing:\n{tail}")
            time.sleep(1.0)  # the first /diagnostics window includes the start
            # Measurement window.
            with probe.lock:
                probe.wob_arrivals.clear()
                probe.wob_rx_ns.clear()
                probe.loads.clear()
                probe.rtfs.clear()
                probe.overruns.clear()
                probe.node_latency_ms.clear()
                probe.node_latency_p99_ms.clear()
            if attach is not None:
                attach.start(env, tmp)
                time.sleep(1.0)
            if input_stream_hz:
                stream = _start_stream(env, tmp, input_stream_hz, duration_s + 2.0)
            if attach is not None:
                attach.begin()
            cpu0, wall0 = _cpu_seconds(proc.pid), time.monotonic()
            latencies: list[float] = []
            latencies_rx: list[float] = []
            k = 0
            unsettled = 0
            missed = 0
            end = wall0 + duration_s
            while time.monotonic() < end - command_period_s:
                k += 1
                settle_end = time.monotonic() + SETTLE_TIMEOUT_S
                while True:  # the applied speed steady: the effect is then the command's
                    with probe.lock:
                        recent = [a[1] for a in probe.applied[-SETTLED_OUTPUTS:]]
                    settled = len(recent) == SETTLED_OUTPUTS and len(set(recent)) == 1
                    if settled or time.monotonic() > settle_end:
                        break
                    time.sleep(0.001)
                # the one of the two speeds that is not applied now (a command equal to the
                # applied speed would have no effect to time)
                lo, hi = rotary_speeds_rad_s
                target = hi if recent and abs(recent[-1] - lo) < 1e-9 else lo
                with probe.lock:
                    seen = len(probe.applied)
                sent, sent_ns = probe.send(target)
                if not settled:
                    unsettled += 1
                    time.sleep(command_period_s)
                    continue
                # wait for the effect up to EFFECT_TIMEOUT_S (a late one still counts), then
                # keep at least command_period_s between two commands
                wait_until = sent + max(command_period_s, EFFECT_TIMEOUT_S)
                hit = None
                while time.monotonic() < wait_until:
                    time.sleep(0.001)
                    with probe.lock:
                        last = probe.applied[seen - 1]
                        new = probe.applied[seen:]
                    # The effect is the first output DDS received after the command was sent
                    # whose applied rotary speed differs from the output received just before
                    # the send. Both go by the reception time, not by the callback's: a probe
                    # behind on its queue (at 1 kHz it can be by tens of periods) still has
                    # outputs of the previous command to take, and would count one of them.
                    after = [a for a in new if a[2] >= sent_ns]
                    if not after:  # the outputs received before the send may still come
                        continue
                    before = [a for a in new if a[2] < sent_ns]
                    prior = before[-1] if before else last
                    hit = next((a for a in after if abs(a[1] - prior[1]) > 1e-9), None)
                    if hit is not None:
                        latencies.append(hit[0] - sent)
                        latencies_rx.append(1e-9 * (hit[2] - sent_ns))
                        break
                if hit is None:
                    missed += 1
                time.sleep(max(0.0, sent + command_period_s - time.monotonic()))
            wall1 = time.monotonic()
            cpu1 = _cpu_seconds(proc.pid)
            attached = attach.end() if attach is not None else {}
            with probe.lock:
                arrivals = list(probe.wob_arrivals)
                rx_ns = list(probe.wob_rx_ns)
                loads = list(probe.loads)
                rtfs = list(probe.rtfs)
                overruns = list(probe.overruns)
                node_lat = list(probe.node_latency_ms)
                node_lat_p99 = list(probe.node_latency_p99_ms)
        finally:
            if attach is not None:
                attach.stop()
            stream_sent = _stop_stream(stream)
            if probe is not None:
                probe.close()
            rclpy.try_shutdown(context=ctx)
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(5)
            log.close()
    period = 1.0 / publish_rate_hz
    dt = np.diff(np.asarray(arrivals))
    jitter = _stats(list(np.abs(dt - period))) if dt.size else _stats([])
    dt_rx = 1e-9 * np.diff(np.asarray(rx_ns, dtype=np.int64))
    jitter_rx = _stats(list(np.abs(dt_rx - period))) if dt_rx.size else _stats([])
    lat = _stats(latencies)
    lat_rx = _stats(latencies_rx)
    mean_load = float(np.mean(loads)) if loads else math.nan
    return {
        "duration_s": wall1 - wall0,
        "publish_rate_hz": publish_rate_hz,
        "period_ms": 1e3 * period,
        "compact_state": compact_state,
        "topics_rate_hz": topics_rate_hz,
        "publish_at": publish_at,
        "node_params": list(node_params),
        "input_stream_hz": input_stream_hz,
        "input_stream_sent": stream_sent,
        "measured_topic": "sim/state" if compact_state else "wob",
        "wob_messages": len(arrivals),
        "wob_rate_hz": (len(arrivals) - 1) / (arrivals[-1] - arrivals[0])
        if len(arrivals) > 1
        else math.nan,
        "jitter_median_ms": 1e3 * jitter["median"],
        "jitter_p99_ms": 1e3 * jitter["p99"],
        "jitter_max_ms": 1e3 * jitter["max"],
        "jitter_rx_median_ms": 1e3 * jitter_rx["median"],
        "jitter_rx_p99_ms": 1e3 * jitter_rx["p99"],
        "jitter_rx_max_ms": 1e3 * jitter_rx["max"],
        "cpu_fraction": (cpu1 - cpu0) / (wall1 - wall0),
        "command_steps": k,
        "command_unsettled": unsettled,
        "command_no_effect": missed,
        "command_rotary_speeds_rad_s": list(rotary_speeds_rad_s),
        "overrides": list(overrides),
        "command_latency_n": lat["n"],
        "command_latency_median_ms": 1e3 * lat["median"],
        "command_latency_p99_ms": 1e3 * lat["p99"],
        "command_latency_max_ms": 1e3 * lat["max"],
        "command_latency_median_periods": lat["median"] / period,
        "command_latency_p99_periods": lat["p99"] / period,
        "command_latency_rx_median_ms": 1e3 * lat_rx["median"],
        "command_latency_rx_p99_ms": 1e3 * lat_rx["p99"],
        "command_latency_rx_median_periods": lat_rx["median"] / period,
        "command_latency_rx_p99_periods": lat_rx["p99"] / period,
        "node_input_latency_median_ms": float(np.median(node_lat)) if node_lat else math.nan,
        # the largest of the 1 s windows' p99 (the node's own part: the input's DDS reception
        # to the publish of the first output computed with it)
        "node_input_latency_p99_ms": max(node_lat_p99) if node_lat_p99 else math.nan,
        "real_time_factor": float(np.mean(rtfs)) if rtfs else math.nan,
        "real_time_factor_min": float(np.min(rtfs)) if rtfs else math.nan,
        "overruns": int(np.sum(overruns)) if overruns else 0,
        "step_load": mean_load,
        "realtime_headroom": 1.0 - mean_load if loads else math.nan,
        **attached,
    }


def stream_inputs(topic: str, rate_hz: float, duration_s: float) -> int:
    """Publish ``topic`` (std_msgs/Float64, 0.0) at ``rate_hz`` for ``duration_s`` on the
    domain of the environment; print and return the number sent. Run in a process of its own
    (``python -m drillstring_sim.bench.node --stream TOPIC HZ S``) so that it takes no
    GIL from the probe."""
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from std_msgs.msg import Float64

    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node(f"bench_stream_{os.getpid()}")
    pub = node.create_publisher(Float64, topic, qos_profile_sensor_data)
    msg = Float64(data=0.0)
    sent = 0
    t0 = time.monotonic()
    period = 1.0 / rate_hz
    try:
        while True:
            now = time.monotonic()
            if now - t0 >= duration_s:
                break
            pub.publish(msg)
            sent += 1
            time.sleep(max(0.0, t0 + sent * period - time.monotonic()))
    except KeyboardInterrupt:
        pass
    finally:
        print(sent, flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return sent


def _start_stream(
    env: dict[str, str], tmp: str, rate_hz: float, duration_s: float
) -> subprocess.Popen[bytes]:
    args = [sys.executable, "-m", "drillstring_sim.bench.node", "--stream"]
    args += ["platform/heave", repr(float(rate_hz)), repr(float(duration_s))]
    return subprocess.Popen(args, env=env, cwd=tmp, stdout=subprocess.PIPE)


def _stop_stream(stream: subprocess.Popen[bytes] | None) -> int:
    """Stop the stream process; the messages it sent (0: none, or unknown)."""
    if stream is None:
        return 0
    if stream.poll() is None:
        stream.send_signal(signal.SIGINT)
    try:
        out, _ = stream.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        stream.kill()
        out, _ = stream.communicate()
    try:
        return int(out.split()[-1])
    except (ValueError, IndexError):
        return 0


# -- lockstep ----------------------------------------------------------------------------------


def _start_node(
    extra_params: list[str], overrides: tuple[str, ...], tmp: str
) -> tuple[subprocess.Popen[bytes], Any, int]:
    """sim_node as a subprocess on a private localhost domain; returns (proc, log, domain)."""
    domain = random.SystemRandom().randint(1, 101)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    repo = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (repo, env.get("PYTHONPATH", "")) if p)
    args = [sys.executable, "-m", "drillstring_sim.node.launch", "--ros-args"]
    args += ["-p", "record:=false", "-p", "status_period_s:=0.0"]
    for p in extra_params:
        args += ["-p", p]
    if overrides:
        args += ["-p", "overrides:=[" + ", ".join(f"'{o}'" for o in overrides) + "]"]
    log = open(Path(tmp) / "node.log", "wb")  # closed by _stop_node
    proc = subprocess.Popen(args, env=env, cwd=tmp, stdout=log, stderr=subprocess.STDOUT)
    return proc, log, domain


def _stop_node(proc: subprocess.Popen[bytes], log: Any) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    log.close()


def run_lockstep_benchmark(
    periods: int = 500,
    mode: str = "service",
    overrides: tuple[str, ...] = (),
    startup_timeout_s: float = 120.0,
) -> dict[str, Any]:
    """Lockstep throughput of ``sim_node`` driven by a client in this process.

    ``mode="service"``: the client calls ``~/step`` (one period each) ``periods`` times, each
    call waiting for the answer; ``mode="sync"``: ``lockstep_wait_for`` rotary_speed_cmd, the
    client answers every ``joint_states`` with a command. Returns periods per wall second and
    the round-trip time per period (ms): request (or command) to answer (or next output).
    """
    if mode not in ("service", "sync"):
        raise ValueError(f"mode must be 'service' or 'sync', got {mode!r}")
    if periods < 1:
        raise ValueError(f"periods must be >= 1, got {periods!r}")
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from std_srvs.srv import Trigger

    params = ["clock_mode:=lockstep"]
    if mode == "sync":
        params += ["lockstep_wait_for:=['rotary_speed_cmd']", "lockstep_timeout_s:=10.0"]
    with tempfile.TemporaryDirectory(prefix="drillstring_bench_") as tmp:
        proc, log, domain = _start_node(params, overrides, tmp)
        ctx = Context()
        rclpy.init(
            context=ctx,
            domain_id=domain,
            signal_handler_options=rclpy.signals.SignalHandlerOptions.NO,
        )
        node = Node("drillstring_sim_bench_lockstep", context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        outputs: list[float] = []  # arrival of each joint_states (monotonic s)
        cmd_pub = node.create_publisher(Float64, "rotary_speed_cmd", 10)

        def on_joint_states(msg: Any) -> None:
            outputs.append(time.monotonic())
            if mode == "sync" and len(outputs) < periods:
                cmd_pub.publish(Float64(data=5.0 + 0.1 * math.tanh(msg.velocity[1])))

        node.create_subscription(JointState, "joint_states", on_joint_states, 100)
        step = node.create_client(Trigger, "/sim_node/step")
        round_trips: list[float] = []
        try:
            deadline = time.monotonic() + startup_timeout_s
            ready = (
                step.service_is_ready
                if mode == "service"
                else (lambda: cmd_pub.get_subscription_count() > 0)
            )
            while not ready() and proc.poll() is None and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            if not ready():
                log.flush()
                tail = (Path(tmp) / "node.log").read_text(errors="replace")[-2000:]
                raise NodeBenchmarkError(f"sim_node did not start in lockstep:\n{tail}")
            time.sleep(0.3)  # discovery settles
            t0 = time.monotonic()
            limit = t0 + 60.0 + 0.5 * periods
            if mode == "service":
                for _ in range(periods):
                    sent = time.monotonic()
                    future = step.call_async(Trigger.Request())
                    while not future.done() and time.monotonic() < limit:
                        executor.spin_once(timeout_sec=0.01)
                    if not future.done() or not future.result().success:
                        raise NodeBenchmarkError("a ~/step call failed or timed out")
                    round_trips.append(time.monotonic() - sent)
            else:
                cmd_pub.publish(Float64(data=5.0))
                while len(outputs) < periods and time.monotonic() < limit:
                    executor.spin_once(timeout_sec=0.01)
                if len(outputs) < periods:
                    raise NodeBenchmarkError(f"only {len(outputs)} of {periods} periods arrived")
                round_trips = list(np.diff(np.asarray([t0, *outputs[:periods]])))
            wall = time.monotonic() - t0
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)
            _stop_node(proc, log)
    rt = _stats(round_trips)
    return {
        "mode": mode,
        "periods": periods,
        "wall_s": wall,
        "periods_per_s": periods / wall,
        "sim_real_time_factor": periods * NODE_PERIOD_S / wall,
        "round_trip_median_ms": 1e3 * rt["median"],
        "round_trip_p99_ms": 1e3 * rt["p99"],
    }


if __name__ == "__main__":  # the input stream of run_node_benchmark(input_stream_hz=...)
    if len(sys.argv) == 5 and sys.argv[1] == "--stream":
        stream_inputs(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]))
    else:
        sys.exit("usage: python -m drillstring_sim.bench.node --stream TOPIC HZ S")
