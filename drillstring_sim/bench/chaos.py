"""``drillstring-sim chaos``: storms of inputs, commands, services and faults on the live node,
and the invariants a HIL bench relies on, checked during and after.

:func:`run_chaos` starts ``sim_node`` (real time, recording; as ``python -m
drillstring_sim.node.launch``, or with ``ros2 launch``) and, with ``controllers``, the
reference controller nodes, on a private localhost DDS domain; lets it warm up idle; then, for
``duration_s``, carries out a plan drawn from the seed (:mod:`.chaos_plan`): input streams from a
process of their own (:mod:`.chaos_inputs`), service calls, lifecycle transitions and parameter
sets from this process (some through the ``ros2`` CLI, some at one instant from several
threads), controller faults (SIGKILL, SIGSTOP, SIGTERM/SIGINT and restarts), CPU starvation of
the node, subscriptions with random QoS. After the storm it brings the node back to its start
state (active, real time x1), waits until the graph holds no departed participant and the
controllers' commands come in again (:meth:`_Run.settle`), lets it idle for ``cooldown_s``,
and stops every process with SIGINT or SIGTERM (seeded).

The invariants (:class:`ChaosReport`, each with its count):

- the node never dies or hangs: alive through the storm, exit code 0 at the stop; every call
  answered, within 1 s of wall time unless a ``~/step`` was being served (the services share one
  callback group); /diagnostics (about 1 Hz of wall time in every mode) never silent for
  ``HANG_GAP_S``; /clock never goes backwards (a reset or restore moves the time base forward:
  the markers on ``sim/events`` are counted beside);
- every invalid input counted on /diagnostics and in the log once: the bag's invalid input
  messages (checked as the node checks them), the final /diagnostics report's ``rejected``
  and the counted log lines (:mod:`.chaos_checks`) agree per topic; every refused call: the
  refusals answered to this bench, the node's ``refused`` counts and its log lines agree per
  kind of request; no traceback in any process's log;
- the bag is finalised and whole (``bag info --check``) and ``resim --exact`` reproduces every
  output of the session bit for bit;
- the node's RSS after the warm-up grows less than 1 MB/h (judged for runs of 10 minutes or
  more), and its CPU after the storm returns to its idle level (measured once the graph
  settled, the controllers back in the loop: the warm-up's state);
- after the storm every controller is back in the loop (its commands reach the node);
- inputs silent for longer than ``stale_timeout_s`` are reported stale; controllers stopped by a
  signal exit 0 without a traceback.

Exit 0 when every invariant holds. docs/soak.md, beside the soak: the bench and its runs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import shlex
import signal
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from drillstring_sim.bench import chaos_checks as checks
from drillstring_sim.bench.chaos_checks import Invariant
from drillstring_sim.bench.chaos_plan import (
    CONTROLLERS,
    PlanOptions,
    make_plan,
)
from drillstring_sim.bench.chaos_storm import (
    Child,
    Controllers,
    Storm,
    cpu_seconds,
    descendant,
)
from drillstring_sim.bench.soak import (
    SOAK_DOMAINS,
    rss_bytes,
)

START_TIMEOUT_S = 300.0  # a first start compiles the model's kernels
STOP_TIMEOUT_S = 60.0
SAMPLE_PERIOD_S = 1.0
# after the storm: Fast DDS drops a participant gone without a word when its lease (20 s by
# default, rmw_fastrtps on Jazzy) runs out; a restarted controller takes a few seconds more
SETTLE_TIMEOUT_S = 45.0
NODE_NAME = "sim_node"


class ChaosError(RuntimeError):
    """The bench could not start the node or its helpers."""


@dataclass
class ChaosReport:
    """What a chaos run threw and found (:meth:`format`, the same style as the soak's)."""

    duration_s: float
    seed: int
    plan_digest: str
    plan_counts: dict[str, int]
    exit_code: int | None = None
    stop_signal: str = ""
    stop_s: float = math.nan
    interrupted: bool = False
    inputs_sent: dict[str, dict[str, int]] = field(default_factory=dict)
    inputs_qos: dict[str, int] = field(default_factory=dict)
    calls: dict[str, dict[str, int]] = field(default_factory=dict)  # what -> ok/refused/...
    latency_max_s: float = 0.0
    latency_max_starving_s: float = 0.0
    latency_p50_s: float = math.nan
    latency_p99_s: float = math.nan
    host_stall_max_s: float = 0.0  # the longest the host did not run the bench (HostCanary)
    controller_faults: dict[str, int] = field(default_factory=dict)
    starved_s: float = 0.0
    clock_mode_switches: dict[str, int] = field(default_factory=dict)
    events: dict[str, int] = field(default_factory=dict)
    lockstep_timeouts: int = 0
    rss_warmup_mib: float = math.nan
    rss_end_mib: float = math.nan
    rss_growth_mib_per_h: float = math.nan
    cpu_idle_cores: float = math.nan
    cpu_storm_cores: float = math.nan
    cpu_after_cores: float = math.nan
    # after the storm: the graph rid of departed participants and the controllers' commands in
    # again (None: not waited for, the node died or the run was interrupted)
    settled: bool | None = None
    settle_s: float = math.nan
    settle_detail: str = ""
    bag: str = ""
    bag_messages: int = 0
    resim_periods: int = 0
    invariants: list[Invariant] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    records: list[dict[str, Any]] = field(default_factory=list)  # every call (chaos.json)

    @property
    def ok(self) -> bool:
        """Every judged invariant holds (and at least one was judged)."""
        judged = [i.ok for i in self.invariants if i.ok is not None]
        return bool(judged) and all(judged)

    def format(self) -> str:
        """The report: what was thrown, then every invariant with its verdict."""
        sent = {k: sum(t.get(k, 0) for t in self.inputs_sent.values()) for k in _VALUE_KINDS}
        call_sum = {
            kind: sum(v["calls"] for w, v in self.calls.items() if v["kind"] == kind)
            for kind in ("service", "lifecycle", "param")
        }
        lines = [
            f"chaos: {self.duration_s:.0f} s storm, seed {self.seed} (plan {self.plan_digest}), "
            f"node exit code {self.exit_code} ({self.stop_signal}, stopped in "
            f"{self.stop_s:.1f} s)" + (" INTERRUPTED" if self.interrupted else ""),
            f"  thrown: input messages {sum(sent.values())} ("
            + ", ".join(f"{k} {v}" for k, v in sent.items())
            + f") on {len(self.inputs_sent)} topics through {len(self.inputs_qos)} QoS "
            f"combinations; service calls {call_sum['service']}, lifecycle transitions "
            f"{call_sum['lifecycle']}, parameter sets {call_sum['param']}",
            "  plan: " + ", ".join(f"{k} {v}" for k, v in self.plan_counts.items()),
            "  calls: "
            + ", ".join(
                f"{w} {v['calls']} ({v['ok']} ok, {v['refused']} refused"
                + (f", {v['unanswered']} unanswered" if v["unanswered"] else "")
                + ")"
                for w, v in sorted(self.calls.items())
            ),
            "  clock_mode switches: "
            + (", ".join(f"to {k} {v}" for k, v in self.clock_mode_switches.items()) or "none")
            + "; controller faults: "
            + (", ".join(f"{k} {v}" for k, v in self.controller_faults.items()) or "none")
            + f"; starved {self.starved_s:.1f} s; sim/events: "
            + (", ".join(f"{k} {v}" for k, v in self.events.items()) or "none")
            + f"; lockstep timeouts (node) {self.lockstep_timeouts}",
            f"  answer times outside steps: median {self.latency_p50_s * 1e3:.0f} ms, p99 "
            f"{self.latency_p99_s * 1e3:.0f} ms, max {self.latency_max_s * 1e3:.0f} ms "
            f"({self.latency_max_starving_s * 1e3:.0f} ms while starved)",
            f"  RSS {self.rss_warmup_mib:.1f} MiB after the warm-up, {self.rss_end_mib:.1f} MiB "
            f"at the end, {self.rss_growth_mib_per_h:+.2f} MiB/h; CPU idle "
            f"{self.cpu_idle_cores:.2f} cores, storm {self.cpu_storm_cores:.2f}, after "
            f"{self.cpu_after_cores:.2f}",
            f"  bag {self.bag} ({self.bag_messages} messages)",
        ]
        for inv in self.invariants:
            mark = "PASS" if inv.ok else ("shown" if inv.ok is None else "FAIL")
            lines.append(f"  [{mark}] {inv.name}: {inv.detail}")
        lines += [f"  note: {n}" for n in self.notes]
        lines.append(f"chaos: {'PASS' if self.ok else 'FAIL'}")
        return "\n".join(lines)


_VALUE_KINDS = ("valid", "nan", "inf", "out_of_range")


@dataclass
class ChaosOptions:
    """A chaos run (see :func:`run_chaos`)."""

    duration_s: float = 60.0
    seed: int | None = None  # None: drawn (and reported)
    warmup_s: float | None = None  # None: 10 % of the duration, 8 to 60 s
    cooldown_s: float = 10.0
    controllers: bool = False
    ros2: str | None = None  # a ros2 CLI: a share of the lifecycle and parameter calls
    launch: bool = False  # start the node with `ros2 launch drillstring_sim sim.launch.py`
    launch_args: tuple[str, ...] = ()
    namespace: str = ""
    overrides: tuple[str, ...] = ()
    node_params: tuple[str, ...] = ()  # name:=value
    stop_signal: str = "random"  # sigint | sigterm | random (from the seed)
    starve: bool = True
    domain: int | None = None
    out_dir: Path | None = None
    transport: str | None = "UDPv4"
    progress: Any = None


def _param_args(node_params: tuple[str, ...]) -> list[str]:
    out: list[str] = []
    for p in node_params:
        out += ["-p", p]
    return out


class _Run:
    """One chaos run: the phases of :func:`run_chaos`."""

    def __init__(self, o: ChaosOptions) -> None:
        from drillstring_sim import config as config_mod
        from drillstring_sim import topics as tp
        from drillstring_sim.model.inputs import InputLimits

        self.o = o
        self.seed = o.seed if o.seed is not None else random.SystemRandom().randrange(2**31)
        pick = random.Random(self.seed + 1).choice(("sigint", "sigterm"))
        self.stop_name = pick if o.stop_signal == "random" else o.stop_signal
        self.stop_sig = signal.SIGTERM if self.stop_name == "sigterm" else signal.SIGINT
        self.interrupted = threading.Event()
        self.ns = o.namespace.strip("/")
        self.node_name = f"/{self.ns}/{NODE_NAME}" if self.ns else f"/{NODE_NAME}"
        self.resolve = lambda name: tp.resolve_topic(name, "/" + self.ns)
        self.warmup_s = (
            o.warmup_s if o.warmup_s is not None else min(60.0, max(8.0, 0.1 * o.duration_s))
        )
        self._tmp = None
        if o.out_dir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="drillstring_chaos_")
            self.work = Path(self._tmp.name)
        else:
            self.work = Path(o.out_dir)
        self.work.mkdir(parents=True, exist_ok=True)
        self.bag_dir = self.work / "bags"
        config_file = next(
            (p.split(":=", 1)[1] for p in o.node_params if p.startswith("config_file:=")), None
        )
        cfg = config_mod.load_config(config_file, list(o.overrides))
        limits = dict(InputLimits.from_config(cfg).range_abs)
        self.plan = make_plan(
            PlanOptions(
                o.duration_s,
                self.seed,
                controllers=o.controllers,
                cli=bool(o.ros2),
                starve=o.starve,
                input_topics=tuple(t.name for t in tp.INPUT_TOPICS),
            ),
            limits,
        )
        (self.work / "plan.json").write_text(json.dumps(self.plan.to_json(), indent=1, default=str))
        self.domain = o.domain or random.SystemRandom().choice(SOAK_DOMAINS)
        base = {k: v for k, v in os.environ.items() if k != "ROS_STATIC_PEERS"}
        base.update(ROS_DOMAIN_ID=str(self.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        base.update(PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0")
        base.setdefault("ROS_LOG_DIR", str(self.work / "ros_log"))
        # the ros2 CLI (and a launched node) run from their own venv: no source tree, the
        # default transports (the kit: a UDP-only CLI misses nodes now and then)
        self.cli_env = {k: v for k, v in base.items() if not k.startswith(("PYTHON", "VIRTUAL"))}
        self.cli_env.pop("FASTDDS_BUILTIN_TRANSPORTS", None)
        self.cli_env.update(PYTHONUNBUFFERED="1")
        if o.ros2:
            bindir = str(Path(o.ros2).parent)
            self.cli_env["PATH"] = bindir + os.pathsep + os.environ.get("PATH", "")
        self.env = dict(base)
        if o.transport:
            self.env["FASTDDS_BUILTIN_TRANSPORTS"] = o.transport
        repo = str(Path(__file__).resolve().parents[2])
        self.env["PYTHONPATH"] = os.pathsep.join(
            p for p in (repo, os.environ.get("PYTHONPATH", "")) if p
        )
        self.report = ChaosReport(
            duration_s=o.duration_s,
            seed=self.seed,
            plan_digest=self.plan.digest(),
            plan_counts=self.plan.counts(),
            stop_signal=self.stop_name.upper(),
        )
        self.node: Child | None = None
        self.node_pid = 0
        self.controllers: Controllers | None = None
        self.inputs: Child | None = None
        self.monitor: Any = None
        self.storm: Storm | None = None
        self.rss: list[tuple[float, float]] = []  # (s since the warm-up ended, MiB)
        self.cpu: list[tuple[float, float]] = []  # (monotonic, CPU s)
        self.alive_through = True

    def say(self, text: str) -> None:
        if self.o.progress is not None:
            self.o.progress(f"chaos: {text}")

    # processes ---------------------------------------------------------------------------------

    def start_node(self) -> None:
        o = self.o
        log = self.work / "node.log"
        if o.launch:
            if not o.ros2:
                raise ChaosError("--launch needs --ros2 (the ros2 command line of the install)")
            params = {"bag_dir": str(self.bag_dir), "status_period_s": 5.0}
            if o.overrides:
                params["overrides"] = list(o.overrides)
            for p in o.node_params:
                name, value = p.split(":=", 1)
                params[name] = yaml_value(value)
            pfile = self.work / "chaos.params.yaml"
            pfile.write_text(json.dumps({"/**/sim_node": {"ros__parameters": params}}, indent=1))
            argv = [o.ros2, "launch", "drillstring_sim", "sim.launch.py", f"params_file:={pfile}"]
            if self.ns:
                argv.append(f"namespace:={self.ns}")
            argv += list(o.launch_args)
            self.node = Child("ros2 launch", argv, self.cli_env, self.work, log)
        else:
            argv = [sys.executable, "-m", "drillstring_sim.node.launch", "--ros-args"]
            argv += ["-p", f"bag_dir:={self.bag_dir}", "-p", "status_period_s:=5.0"]
            if self.ns:
                argv += ["-r", f"__ns:=/{self.ns}"]
            if o.overrides:
                argv += ["-p", "overrides:=[" + ", ".join(f"'{x}'" for x in o.overrides) + "]"]
            argv += _param_args(o.node_params)
            self.node = Child(NODE_NAME, argv, self.env, self.work, log)

    def wait_ready(self) -> None:
        assert self.node is not None
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            if not self.node.alive():
                raise ChaosError(f"sim_node exited at start:\n{self.node.text()[-3000:]}")
            if self.o.launch and not self.node_pid:
                self.node_pid = descendant(self.node.pid, "drillstring_sim.node.launch") or 0
            elif not self.o.launch:
                self.node_pid = self.node.pid
            with self.monitor.lock:
                ready = bool(self.monitor.last_diag)
            if ready and self.node_pid and self.monitor.lifecycle_state(2.0) == "active":
                return
            if time.monotonic() > deadline or self.interrupted.is_set():
                raise ChaosError(f"sim_node not ready in {START_TIMEOUT_S:.0f} s")
            time.sleep(0.2)

    def node_alive(self) -> bool:
        try:
            os.kill(self.node_pid, 0)
        except OSError:
            return False
        return self.node is not None and self.node.alive()

    def sample(self, t0: float) -> None:
        try:
            self.rss.append((time.monotonic() - t0, rss_bytes(self.node_pid) / 2**20))
            self.cpu.append((time.monotonic(), cpu_seconds(self.node_pid)))
        except (OSError, RuntimeError, ValueError, IndexError):
            pass

    def sleep_sampling(self, seconds: float, t0: float) -> bool:
        """Sample RSS and CPU every second for ``seconds``; False when the node died or the
        run was interrupted."""
        end = time.monotonic() + seconds
        while (now := time.monotonic()) < end:
            if not self.node_alive():
                self.alive_through = False
                return False
            self.sample(t0)
            if self.interrupted.wait(min(SAMPLE_PERIOD_S, max(0.0, end - now))):
                return False
        return True

    def cores(self, since: float, until: float) -> float:
        pts = [(t, c) for t, c in self.cpu if since <= t <= until]
        if len(pts) < 2 or pts[-1][0] <= pts[0][0]:
            return math.nan
        return (pts[-1][1] - pts[0][1]) / (pts[-1][0] - pts[0][0])

    # the run -----------------------------------------------------------------------------------

    def run(self) -> ChaosReport:
        import rclpy
        from rclpy.context import Context

        from drillstring_sim.bench.chaos_ros import Monitor

        o = self.o
        if o.transport:
            os.environ["FASTDDS_BUILTIN_TRANSPORTS"] = o.transport  # this process's participant
        ctx = Context()
        rclpy.init(
            context=ctx,
            domain_id=self.domain,
            signal_handler_options=rclpy.signals.SignalHandlerOptions.NO,
        )
        r = self.report
        t_storm = t_end = math.nan
        try:
            self.say(f"domain {self.domain}, seed {self.seed}, plan {r.plan_digest}, {self.work}")
            self.start_node()
            self.monitor = Monitor(ctx, self.node_name, self.resolve)
            self.wait_ready()
            self.say(f"node ready (pid {self.node_pid})")
            if o.controllers:
                self.controllers = Controllers(self.env, self.work, self.ns)
                for name in CONTROLLERS:
                    self.controllers.start(name)
                self._wait_tuned()
            self.inputs = Child(
                "inputs",
                [
                    sys.executable,
                    "-m",
                    "drillstring_sim.bench.chaos_inputs",
                    str(self.work / "plan.json"),
                    str(self.work),
                    self.ns,
                ],
                self.env,
                self.work,
                self.work / "inputs.log",
            )
            t_warm = time.monotonic()
            ok = self.sleep_sampling(self.warmup_s, t_warm + self.warmup_s)
            self._wait_file(self.work / "inputs.ready", 30.0)
            r.cpu_idle_cores = self.cores(t_warm + 0.5 * self.warmup_s, time.monotonic())
            if ok:
                self.storm = Storm(
                    self.plan,
                    self.monitor,
                    node_pid=self.node_pid,
                    env=self.cli_env,
                    work=self.work,
                    controllers=self.controllers,
                    ros2=o.ros2,
                    resolve=self.resolve,
                )
                t_storm = time.monotonic() + 0.2
                # whole or not at all: the inputs process reads it as soon as it exists (it
                # once read it empty, between the file's creation and its write)
                go = self.work / "inputs.go"
                go.with_suffix(".tmp").write_text(repr(t_storm))
                os.replace(go.with_suffix(".tmp"), go)
                self.storm.start(t_storm)
                self.say(f"storm of {len(self.plan.actions)} actions for {o.duration_s:g} s")
                ok = self.sleep_sampling(
                    t_storm + o.duration_s - time.monotonic(), t_warm + self.warmup_s
                )
                self.storm.stop()
            t_end = time.monotonic()
            r.cpu_storm_cores = self.cores(t_storm, t_end) if ok else math.nan
            self.inputs.stop(signal.SIGINT, timeout_s=20.0)
            if self.node_alive():
                self.say("storm over: the node back to its start state, idle")
                if self.controllers is not None:
                    self.controllers.resume_all()
                if self.storm is not None:
                    self.storm.restore()
                t_cool = self.settle(t_warm + self.warmup_s)
                self.sleep_sampling(o.cooldown_s, t_warm + self.warmup_s)
                r.cpu_after_cores = self.cores(t_cool + 0.4 * o.cooldown_s, time.monotonic())
            self.stop_all()
        finally:
            self._cleanup(ctx)
        self.check(t_storm, t_end)
        if self._tmp is not None:
            self._tmp.cleanup()
        return r

    def settle(self, t0: float) -> float:
        """After the storm, before the idle that is compared with the warm-up's: wait (at most
        :data:`SETTLE_TIMEOUT_S`) until the DDS graph holds no departed participant any more
        (a SIGKILLed controller's readers stay matched, and cost the node a send per message,
        until their lease runs out: Fast DDS's default lease is 20 s) and, with controllers,
        until the node receives their commands again. Sets the report's ``settled``; the
        monotonic time it ended."""
        r = self.report
        t_start = time.monotonic()
        topics = [self.resolve(t) for t in CONTROLLERS.values()] if self.controllers else []
        dup: list[str] = []
        missing: list[str] = topics
        while True:
            now = time.monotonic()
            dup = self.monitor.graph_duplicates()
            got = self.monitor.commanded_since(t_start + 1.0, topics)
            missing = [t for t in topics if t not in got]
            if not dup and not missing:
                r.settled = True
                break
            if now - t_start > SETTLE_TIMEOUT_S or not self.sleep_sampling(0.5, t0):
                r.settled = False if self.node_alive() and not self.interrupted.is_set() else None
                break
        r.settle_s = time.monotonic() - t_start
        r.settle_detail = (
            f"in {r.settle_s:.1f} s"
            + (f" ({len(topics)} controllers' commands in again)" if topics else "")
            if r.settled
            else f"not within {SETTLE_TIMEOUT_S:.0f} s: "
            + "; ".join(
                part
                for part in (
                    f"still in the graph twice: {', '.join(dup)}" if dup else "",
                    f"no command on {', '.join(missing)}" if missing else "",
                )
                if part
            )
        )
        self.say(f"after the storm, settled {r.settle_detail}")
        return time.monotonic()

    def _wait_file(self, path: Path, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not path.exists() and time.monotonic() < deadline:
            if self.interrupted.wait(0.05):
                return

    def _wait_tuned(self) -> None:
        assert self.controllers is not None
        deadline = time.monotonic() + 90.0
        while time.monotonic() < deadline and not self.interrupted.is_set():
            if all("tuned from" in c.text() for c in self.controllers.procs.values()):
                return
            time.sleep(0.2)
        self.report.notes.append("a controller was not tuned 90 s after its start")

    def stop_all(self) -> None:
        """SIGINT or SIGTERM (the run's choice) to the controllers and the node."""
        r = self.report
        if self.controllers is not None:
            self.controllers.stop_all(self.stop_sig)
        assert self.node is not None
        if not self.node.alive():
            r.exit_code = self.node.proc.returncode
            r.stop_s = 0.0
            return
        t = time.monotonic()
        if self.o.launch and self.stop_sig == signal.SIGTERM and self.node_pid:
            # ros2 launch does not stop its processes on SIGTERM: it ends and leaves them running
            # (launch_service.py: "using SIGTERM can result in orphaned processes"), the bag open.
            # The SIGTERM goes to the node, as a process manager sends it; ros2 launch ends
            # when its one process has. SIGINT goes to ros2 launch, which passes it on.
            try:
                os.kill(self.node_pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        else:
            self.node.send(self.stop_sig)
        rc = self.node.wait(STOP_TIMEOUT_S)
        r.stop_s = time.monotonic() - t
        if rc is None:
            r.notes.append(f"sim_node did not exit within {STOP_TIMEOUT_S:.0f} s: killed")
            self.node.proc.kill()
            rc = self.node.proc.wait(10)
        if self.o.launch:
            rc = _launched_exit_code(self.node.text(), self.node_pid, rc)
        r.exit_code = rc
        self.node.close()

    def _cleanup(self, ctx: Any) -> None:
        import rclpy

        if self.storm is not None:
            self.storm.close()
        for child in [self.inputs, *(self.controllers.procs.values() if self.controllers else [])]:
            if child is not None and child.alive():
                child.stop(signal.SIGKILL if self.interrupted.is_set() else signal.SIGINT)
        if self.node is not None and self.node.alive():
            self.node.stop(signal.SIGINT, timeout_s=STOP_TIMEOUT_S)
        if self.monitor is not None:
            self.monitor.close()
        rclpy.try_shutdown(context=ctx)

    def check(self, t_storm: float, t_end: float) -> None:
        """Every invariant of the run into the report (chaos_checks.judge)."""
        checks.judge(self, t_storm, t_end)


def yaml_value(text: str) -> Any:
    """A ``-p name:=value`` value as ROS reads it (YAML)."""
    import yaml

    return yaml.safe_load(text)


def _launched_exit_code(log: str, pid: int, launch_rc: int | None) -> int | None:
    """The node's exit code from ``ros2 launch``'s log (its own, else the launch's)."""
    import re

    if re.search(rf"process has finished cleanly \[pid {pid}\]", log):
        return 0
    m = re.search(rf"process has died \[pid {pid}, exit code (-?\d+)", log)
    return int(m.group(1)) if m else launch_rc


def run_chaos(options: ChaosOptions) -> ChaosReport:
    """Run the bench (see the module docstring); the report is also written as chaos.json in
    ``options.out_dir``. SIGINT/SIGTERM of this process, when it runs in the main thread, end
    the storm early, and the run stops and reports cleanly (``report.interrupted``)."""
    run = _Run(options)
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: run.interrupted.set())
    try:
        report = run.run()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if options.out_dir is not None:
        Path(options.out_dir, "chaos.json").write_text(
            json.dumps(asdict(report), indent=1, default=str) + "\n"
        )
        Path(options.out_dir, "chaos.txt").write_text(report.format() + "\n")
    return report


def docs_block(report: ChaosReport, command: str, where: dict[str, Any], end: dict) -> str:
    """The docs block of a chaos run: its command, commit, date and load first, then the
    report as the command printed it (``--write-docs``)."""
    load = ", ".join(f"{x:g}" for x in where.get("load_average", [])) or "?"
    load_end = ", ".join(f"{x:g}" for x in end.get("load_average", [])) or "?"
    return (
        f"Generated by `{command}` at commit {where.get('commit') or '(no git)'}, "
        f"{where.get('date_utc')} to {end.get('date_utc')}, on {where.get('host_cpus')} CPUs "
        f"(load average {load} at the start, {load_end} at the end).\n\n"
        "```text\n" + report.format() + "\n```"
    )


def _run(args: argparse.Namespace) -> int:
    from drillstring_sim.provenance import measured_where, write_block

    if args.write_docs is not None and not args.write_docs.is_file():
        print(f"chaos: --write-docs {args.write_docs}: no such file", file=sys.stderr)
        return 1
    where = measured_where()
    command = "drillstring-sim chaos " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    try:
        report = run_chaos(
            ChaosOptions(
                duration_s=args.duration,
                seed=args.seed,
                warmup_s=args.warmup,
                cooldown_s=args.cooldown,
                controllers=args.controllers,
                ros2=args.ros2,
                launch=args.launch,
                launch_args=tuple(args.launch_arg or ()),
                namespace=args.namespace,
                overrides=tuple(args.set or ()),
                node_params=tuple(args.node_param or ()),
                stop_signal=args.stop_signal,
                starve=not args.no_starve,
                domain=args.domain,
                out_dir=args.out,
                transport=None if args.shm else "UDPv4",
                progress=lambda text: print(text, flush=True),
            )
        )
    except (ChaosError, ValueError) as exc:
        print(f"chaos: {exc}", file=sys.stderr)
        return 1
    print(report.format())
    if args.write_docs is not None:
        block = docs_block(report, command, where, measured_where())
        try:
            write_block(args.write_docs, args.docs_block, block)
        except ValueError as exc:
            print(f"chaos: --write-docs: {exc}", file=sys.stderr)
            return 1
        print(f"chaos: the report written into {args.write_docs} ({args.docs_block})")
    return 0 if report.ok else 1


def register(subparsers: Any) -> None:
    """Add the ``chaos`` sub-command."""
    p = subparsers.add_parser(
        "chaos",
        help="storms of inputs, commands, services and faults on the live node; invariants",
        description="Run sim_node on a private domain and throw a reproducible random storm at "
        "it (inputs valid and not, bursts, silences, every QoS; service calls, lifecycle "
        "transitions and parameter sets, some concurrent; clock_mode switches; controller "
        "faults; CPU starvation), then check that it never died or hung, counted every bad "
        "input and refused call, recorded a whole bag that resim --exact reproduces, and did "
        "not grow. Exit 0 when every invariant holds.",
    )
    p.add_argument("--duration", type=float, default=60.0, metavar="S", help="storm (default 60)")
    p.add_argument("--seed", type=int, default=None, help="plan seed (default: drawn, reported)")
    p.add_argument("--warmup", type=float, default=None, metavar="S", help="idle warm-up")
    p.add_argument("--cooldown", type=float, default=10.0, metavar="S", help="idle after")
    p.add_argument(
        "--controllers", action="store_true", help="run the reference controllers and fault them"
    )
    p.add_argument("--ros2", metavar="PATH", help="ros2 CLI for a share of the calls")
    p.add_argument("--launch", action="store_true", help="start the node with ros2 launch")
    p.add_argument("--launch-arg", action="append", metavar="ARG:=VALUE", help="to ros2 launch")
    p.add_argument("--namespace", default="", help="namespace of the node (e.g. rig1)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="config override")
    p.add_argument("--node-param", action="append", metavar="NAME:=VALUE", help="node parameter")
    p.add_argument("--stop-signal", choices=("sigint", "sigterm", "random"), default="random")
    p.add_argument("--no-starve", action="store_true", help="no CPU starvation of the node")
    p.add_argument("--domain", type=int, default=None, help="DDS domain (default: drawn)")
    p.add_argument("--shm", action="store_true", help="Fast DDS default transports (not UDP)")
    p.add_argument("--out", type=Path, default=None, help="keep the bag, logs and report here")
    p.add_argument(
        "--write-docs",
        type=Path,
        default=None,
        metavar="FILE",
        help="write the report, with its command, commit and date, into FILE's block",
    )
    p.add_argument(
        "--docs-block",
        default="chaos:report",
        metavar="NAME",
        help="the block of --write-docs (<!-- NAME:begin --> ... <!-- NAME:end -->)",
    )
    p.set_defaults(func=_run)
