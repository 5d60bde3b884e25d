"""Carrying out a chaos plan (:mod:`.chaos_plan`): the bench's processes and its actions.

- :class:`Child`: a process of the bench (the node, a controller, a spinner, the input storm)
  in its own session, killed with the bench (``PR_SET_PDEATHSIG``), its output in a log file.
  Every child is forked by one long-lived thread (:func:`_spawn`): Linux sends the death
  signal when the *thread* that forked the child ends (prctl(2), PR_SET_PDEATHSIG), so a
  controller restarted by a storm action's pool thread would otherwise get SIGTERM, and stop
  cleanly and silently, as soon as that thread retired;
- :class:`Controllers`: the reference controller nodes, started, faulted (SIGKILL, SIGSTOP,
  SIGTERM, SIGINT) and restarted; every incarnation has its own log, and every signalled stop
  its exit code;
- :class:`Storm`: the scheduler that runs each action of the plan (but the input streams, which
  :mod:`.chaos_inputs` publishes) at its time on a thread pool, so that the actions of a group,
  and any that overlap, run concurrently; it records every call (:class:`CallRecord`).
"""

from __future__ import annotations

import bisect
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from array import array
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drillstring_sim.bench.chaos_plan import CONTROLLERS, Action, Plan
from drillstring_sim.bench.chaos_ros import Monitor, cli_lifecycle_set, cli_param_set

CALL_TIMEOUT_S = 10.0  # a call with no answer by then is unanswered (a hang)
LONG_CALL_TIMEOUT_S = 45.0  # ~/step, reset, snapshot, restore: the node's own limit is 30 s
POOL_THREADS = 12
# parameters that change when and how the node steps (a stall keeps them while it lasts)
CLOCK_PARAMS = ("clock_mode", "lockstep_wait_for", "lockstep_timeout_s", "lockstep_periods")
SPIN = (
    "import signal, sys\n"
    "signal.signal(signal.SIGTERM, lambda *a: sys.exit(0))\n"
    "signal.signal(signal.SIGINT, lambda *a: sys.exit(0))\n"
    "while True:\n    pass\n"
)
_LIBC = None
# the one thread that forks the bench's children (see the module docstring); it lives as long
# as the bench's process
_SPAWNER = ThreadPoolExecutor(max_workers=1, thread_name_prefix="chaos_spawner")


def _spawn(*args: Any, **kwargs: Any) -> subprocess.Popen:
    """``subprocess.Popen(*args, **kwargs)``, forked by the spawner thread."""
    return _SPAWNER.submit(subprocess.Popen, *args, **kwargs).result()


def _die_with_parent() -> None:  # runs in the child, before exec
    """A new session (a terminal's Ctrl-C reaches the bench only, which stops its processes
    itself) and SIGTERM when the bench dies (no orphan)."""
    os.setsid()
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (s), all its threads."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def descendant(pid: int, needle: str) -> int | None:
    """A descendant process of ``pid`` whose command line holds ``needle``."""
    children: dict[int, list[int]] = {}
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(p.name))
    todo = list(children.get(pid, []))
    while todo:
        c = todo.pop()
        try:
            if needle in Path(f"/proc/{c}/cmdline").read_bytes().replace(b"\0", b" ").decode():
                return c
        except OSError:
            pass
        todo += children.get(c, [])
    return None


def handles_sigterm(pid: int) -> bool:
    """Whether process ``pid`` catches SIGTERM (the SigCgt mask of /proc/PID/status).

    A controller's program installs its stop handlers first thing (node/stop_signals.py);
    before that, during the Python interpreter's own start-up (seconds on a loaded machine),
    a SIGTERM ends it as it ends any Python program (exit -15), before any of its code ran."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool((int(line.split()[1], 16) >> (signal.SIGTERM - 1)) & 1)
    except (OSError, ValueError, IndexError):
        pass
    return False


def wait_until_it_handles_signals(child: Child, stop: Any, timeout_s: float = 60.0) -> None:
    """Wait (bounded; ``stop``: a threading.Event that ends the wait) until ``child`` catches
    SIGTERM, or has exited: a stop signal then lands in the program, not in the interpreter's
    start-up."""
    deadline = time.monotonic() + timeout_s
    while child.alive() and not handles_sigterm(child.pid) and time.monotonic() < deadline:
        if stop.wait(0.02):
            return


class Child:
    """A process of the bench, in its own session, its output in a log file."""

    def __init__(
        self,
        name: str,
        argv: list[str],
        env: dict[str, str],
        cwd: Path,
        log: Path,
        cpus: set[int] | None = None,
    ) -> None:
        self.name = name
        self.log_path = log
        self._log = log.open("wb")

        def setup() -> None:
            _die_with_parent()
            if cpus:
                os.sched_setaffinity(0, cpus)

        self.proc = _spawn(
            argv, env=env, cwd=cwd, stdout=self._log, stderr=subprocess.STDOUT, preexec_fn=setup
        )
        self.stopped = False  # SIGSTOPped

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def send(self, sig: int) -> None:
        if self.alive():
            self.proc.send_signal(sig)

    def cont(self) -> None:
        if self.stopped:
            self.send(signal.SIGCONT)
            self.stopped = False

    def wait(self, timeout_s: float) -> int | None:
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 20.0) -> int:
        """Resume if stopped, signal, wait; SIGKILL after ``timeout_s``; the exit code."""
        self.cont()
        self.send(sig)
        rc = self.wait(timeout_s)
        if rc is None:
            self.proc.kill()
            rc = self.proc.wait(10)
        self.close()
        return rc

    def close(self) -> None:
        if not self._log.closed:
            self._log.close()

    def text(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")


class HostCanary:
    """How long the host kept this process from running: a thread that sleeps ``period_s``
    and records how much later it woke (a loaded machine of 2 cores shared by a team runs
    every process late now and then; a call answered late only by that much did not hang).
    """

    def __init__(self, period_s: float = 0.01, min_delay_s: float = 0.02) -> None:
        self.period_s = period_s
        self.min_delay_s = min_delay_s
        self._lock = threading.Lock()
        self._delays: list[tuple[float, float]] = []  # (woke at, how late), late ones only
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="chaos_canary", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            t = time.monotonic()
            time.sleep(self.period_s)
            now = time.monotonic()
            late = now - t - self.period_s
            if late >= self.min_delay_s:
                with self._lock:
                    self._delays.append((now, late))

    def stalled(self, t0: float, t1: float) -> float:
        """Seconds of [t0, t1] (monotonic) the host did not run this process."""
        with self._lock:
            return sum(min(late, now - t0) for now, late in self._delays if t0 < now <= t1 + 0.05)

    def worst(self) -> float:
        with self._lock:
            return max((late for _, late in self._delays), default=0.0)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(1.0)


class RunQueueWatch:
    """How long the host kept the node's threads waiting to run: every ``period_s`` the
    run-queue delay of each thread of ``pid`` (/proc/PID/task/TID/schedstat, its second
    field: the time a runnable thread waited for a CPU). A call answered late because the
    node's threads were runnable but not run did not find a hung node; one answered late while
    they were idle did. Each sample keeps the largest wait of any one thread since the one
    before (16 bytes a sample, an hour's run at 10 Hz in 0.6 MB)."""

    def __init__(self, pid: int, period_s: float = 0.1) -> None:
        self.pid = pid
        self.period_s = period_s
        self._lock = threading.Lock()
        self._times = array("d")
        self._waits = array("d")  # s: the largest one thread's wait since the sample before
        self._last: dict[int, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="chaos_runqueue", daemon=True)
        self._thread.start()

    def _sample(self) -> dict[int, int] | None:
        waits: dict[int, int] = {}
        try:
            tasks = list(Path(f"/proc/{self.pid}/task").iterdir())
        except OSError:
            return None
        for task in tasks:
            try:
                waits[int(task.name)] = int((task / "schedstat").read_text().split()[1])
            except (OSError, ValueError, IndexError):
                continue
        return waits

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            waits = self._sample()
            if waits is None:
                return
            worst = max((w - self._last[t] for t, w in waits.items() if t in self._last), default=0)
            first = not self._last
            self._last = waits
            if first:
                continue
            with self._lock:
                self._times.append(time.monotonic())
                self._waits.append(worst / 1e9)

    def waited(self, t0: float, t1: float) -> float:
        """About how long one thread of the node waited on the run queue within [t0, t1]
        (monotonic), in seconds: the samples' largest waits from t0 to the first sample after
        t1 (0 without samples)."""
        with self._lock:
            i = bisect.bisect_right(self._times, t0)
            j = bisect.bisect_left(self._times, t1)
            return float(sum(self._waits[i : j + 1]))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(1.0)


@dataclass
class CallRecord:
    """One request of the bench to the node and what came of it."""

    kind: str  # service | lifecycle | param
    request: str  # the node's name for it (diagnostics.REQUEST_NAMES)
    what: str  # e.g. "pause true", "activate (id)", "time_scale"
    via: str  # service | cli
    sent_s: float  # storm time (s); negative: before the storm
    latency_s: float | None = None  # None: no answer
    ok: bool | None = None
    message: str = ""
    in_step: bool = False  # a ~/step was being served (or this is one)
    starving: bool = False
    node_saw: bool = True  # False: refused by the CLI itself (never reached the node)
    expected: bool | None = None  # the plan's expectation for a parameter set
    host_stall_s: float = 0.0  # of the latency: the host ran nothing of the bench (HostCanary)
    node_wait_s: float = 0.0  # of the latency: a node thread runnable but not run (RunQueueWatch)
    answered_mono: float = 0.0  # when the answer came (monotonic)


@dataclass
class StallRecord:
    """A synchronous-lockstep stall: the commanding controller stopped for ``hold_s``."""

    t_s: float  # storm time the controller was stopped
    hold_s: float
    timeout_s: float
    mono0: float = 0.0  # monotonic times of the hold
    mono1: float = 0.0


@dataclass
class StopResult:
    """A controller stopped by a signal on purpose."""

    node: str
    signal: str
    exit_code: int | None
    log: Path


class Controllers:
    """The reference controller nodes of the bench (:data:`.chaos_plan.CONTROLLERS`)."""

    def __init__(self, env: dict[str, str], work: Path, namespace: str) -> None:
        self.env = env
        self.work = work
        self.namespace = namespace
        self.procs: dict[str, Child] = {}
        self.locks = {name: threading.Lock() for name in CONTROLLERS}
        self.incarnations: Counter[str] = Counter()
        self.logs: list[Path] = []
        self.stops: list[StopResult] = []

    def start(self, name: str) -> Child:
        self.incarnations[name] += 1
        log = self.work / f"{name}_{self.incarnations[name]}.log"
        argv = [sys.executable, "-m", "drillstring_sim.node.controllers", name, "--ros-args"]
        if self.namespace:
            argv += ["-r", f"__ns:=/{self.namespace}"]
        child = Child(name, argv, self.env, self.work, log)
        self.procs[name] = child
        self.logs.append(log)
        return child

    def fault(self, fault: str, name: str, hold_s: float, restart_s: float, stop: Any) -> str:
        """Carry out one fault on controller ``name``; what was done."""
        lock = self.locks[name]
        if not lock.acquire(blocking=False):
            return "skipped (busy)"
        try:
            child = self.procs[name]
            if fault == "sigkill":
                child.proc.kill()
                child.wait(10)
                child.close()
                stop.wait(restart_s)
                self.start(name)
            elif fault in ("sigstop_resume", "sigstop_restart"):
                child.send(signal.SIGSTOP)
                child.stopped = True
                stop.wait(hold_s)
                if fault == "sigstop_resume":
                    child.cont()
                else:
                    child.proc.kill()
                    child.wait(10)
                    child.close()
                    child.stopped = False
                    stop.wait(restart_s)
                    self.start(name)
            else:  # sigterm | sigint: a clean stop, then a restart
                sig = signal.SIGTERM if fault == "sigterm" else signal.SIGINT
                wait_until_it_handles_signals(child, stop)  # a restart may be starting still
                rc = child.stop(sig, timeout_s=20.0)
                self.stops.append(StopResult(name, fault, rc, child.log_path))
                stop.wait(restart_s)
                self.start(name)
            return "done"
        finally:
            lock.release()

    def resume_all(self) -> None:
        """Every controller running (a stopped one resumed, a dead one restarted)."""
        for name in CONTROLLERS:
            with self.locks[name]:
                child = self.procs.get(name)
                if child is None or not child.alive():
                    self.start(name)
                else:
                    child.cont()

    def stop_all(self, sig: int) -> None:
        for name, child in self.procs.items():
            with self.locks[name]:
                if child.alive():
                    child.cont()
                    wait_until_it_handles_signals(child, threading.Event())
                    rc = child.stop(sig)
                    how = signal.Signals(sig).name.lower()
                    self.stops.append(StopResult(name, how, rc, child.log_path))
                child.close()


class Storm:
    """Runs a plan's actions at their times (see the module docstring)."""

    def __init__(
        self,
        plan: Plan,
        monitor: Monitor,
        *,
        node_pid: int,
        env: dict[str, str],
        work: Path,
        controllers: Controllers | None,
        ros2: str | None,
        resolve: Any,
    ) -> None:
        self.plan = plan
        self.monitor = monitor
        self.node_pid = node_pid
        self.env = env
        self.work = work
        self.controllers = controllers
        self.ros2 = ros2
        self.resolve = resolve
        self.node_name = monitor.node_name
        self.t0 = time.monotonic()
        self.lock = threading.Lock()
        self.records: list[CallRecord] = []
        self.errors: list[str] = []
        self.faults: Counter[str] = Counter()
        self.clock_switches: Counter[str] = Counter()
        self.incompatible_subscriptions = 0
        self.stalls: list[StallRecord] = []
        self.starved_s = 0.0
        # held by a synchronous-lockstep stall while it lasts: the actions that would change
        # the clock under it (mode, lockstep settings, pause, lifecycle) wait for its end
        self._clock_owner = threading.RLock()
        self._steps_in_flight = 0
        self._starving = False
        self._starve_lock = threading.Lock()
        self._stop = threading.Event()
        self._pool = ThreadPoolExecutor(POOL_THREADS, thread_name_prefix="chaos")
        self.canary: HostCanary | None = HostCanary()
        self.runqueue: RunQueueWatch | None = RunQueueWatch(node_pid)
        self._thread: threading.Thread | None = None

    # the scheduler -----------------------------------------------------------------------------

    def start(self, t0: float) -> None:
        """Run the plan from ``t0`` (monotonic) on."""
        self.t0 = t0
        self._thread = threading.Thread(target=self._schedule, name="chaos_plan", daemon=True)
        self._thread.start()

    def _schedule(self) -> None:
        for action in self.plan.actions:
            if action.kind in ("inputs", "silence"):  # the input process's
                continue
            wait = self.t0 + action.t_s - time.monotonic()
            if wait > 0 and self._stop.wait(wait):
                return
            self._pool.submit(self._run, action)

    def stop(self, timeout_s: float = 60.0) -> None:
        """No further action; wait for those running (each bounded by its timeouts)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        self._pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        """The end of the run: the canary too."""
        self.stop()
        if self.canary is not None:
            self.canary.stop()
        if self.runqueue is not None:
            self.runqueue.stop()

    def now_s(self) -> float:
        return time.monotonic() - self.t0

    def _run(self, action: Action) -> None:
        a = action.args
        clocky = (
            action.kind == "lifecycle"
            or (action.kind == "service" and a["name"] == "pause")
            or (action.kind == "param" and a["name"] in CLOCK_PARAMS)
        )
        owned = clocky and self._clock_owner.acquire(timeout=CALL_TIMEOUT_S)
        try:
            self._do(action)
        finally:
            if owned:
                self._clock_owner.release()

    def _do(self, action: Action) -> None:
        try:
            a = action.args
            if action.kind == "service":
                self.service(a["name"], a.get("data"))
            elif action.kind == "lifecycle":
                self.lifecycle(a["transition"], a["by"], a["id"])
            elif action.kind == "param":
                expected = a["category"] in ("valid", "clock_mode")
                self.param(a["name"], a["value"], a["via"], expected)
            elif action.kind == "controller" and self.controllers is not None:
                done = self.controllers.fault(
                    a["fault"], a["node"], a["hold_s"], a["restart_after_s"], self._stop
                )
                with self.lock:
                    self.faults[a["fault"] if done == "done" else f"{a['fault']} {done}"] += 1
            elif action.kind == "sync_stall" and self.controllers is not None:
                self.sync_stall(a["hold_s"], a["timeout_s"])
            elif action.kind == "starve":
                self.starve(a["duration_s"], a["spinners"])
            elif action.kind == "subscriber":
                self.subscriber(a)
        except Exception as exc:  # a bench error, reported (the storm goes on)
            with self.lock:
                self.errors.append(
                    f"{action.kind} at {action.t_s:.2f} s: {type(exc).__name__}: {exc}"
                )

    def _record(self, rec: CallRecord) -> CallRecord:
        if rec.latency_s is not None and self.canary is not None:
            t1 = time.monotonic()
            rec.host_stall_s = self.canary.stalled(t1 - rec.latency_s, t1)
        rec.answered_mono = time.monotonic()  # the node's run-queue wait: judged later
        with self.lock:
            self.records.append(rec)
        return rec

    def _begin(self, kind: str, request: str, what: str, via: str) -> CallRecord:
        with self.lock:
            in_step = self._steps_in_flight > 0 and kind == "service"
            if request == "step":
                self._steps_in_flight += 1
                in_step = True
            rec = CallRecord(kind, request, what, via, self.now_s(), in_step=in_step)
            rec.starving = self._starving
            return rec

    def _end_step(self) -> None:
        with self.lock:
            self._steps_in_flight -= 1

    # the calls ---------------------------------------------------------------------------------

    def service(self, name: str, data: bool | None = None) -> CallRecord:
        """``~/<name>`` (``data`` for ~/pause); recorded."""
        from std_srvs.srv import SetBool, Trigger

        what = f"pause {'true' if data else 'false'}" if name == "pause" else name
        rec = self._begin("service", name, what, "service")
        timeout = CALL_TIMEOUT_S if name == "pause" else LONG_CALL_TIMEOUT_S
        try:
            if name == "pause":
                resp, latency = self.monitor.call(
                    SetBool, f"{self.node_name}/pause", SetBool.Request(data=bool(data)), timeout
                )
            else:
                resp, latency = self.monitor.call(
                    Trigger, f"{self.node_name}/{name}", Trigger.Request(), timeout
                )
        finally:
            if name == "step":
                self._end_step()
        if resp is not None:
            rec.ok, rec.message, rec.latency_s = bool(resp.success), resp.message, latency
        return self._record(rec)

    def lifecycle(self, transition: str, by: str, transition_id: int) -> CallRecord:
        """A lifecycle transition by label, by id or through ``ros2 lifecycle set``."""
        rec = self._begin("lifecycle", "lifecycle", f"{transition} ({by})", by)
        if by == "cli" and self.ros2:
            t = time.monotonic()
            ok, saw, out = cli_lifecycle_set(self.ros2, self.node_name, transition, self.env)
            rec.ok, rec.node_saw, rec.message = ok, saw, out.strip()[-300:]
            rec.latency_s = None if ok is None else time.monotonic() - t
            rec.via = "cli"
        else:
            label, tid = (transition, 0) if by == "label" else ("", transition_id)
            rec.ok, rec.latency_s = self.monitor.change_state(label, tid, CALL_TIMEOUT_S)
            rec.via = "service"
        return self._record(rec)

    def param(self, name: str, value: Any, via: str, expected: bool | None = None) -> CallRecord:
        """A parameter set through the parameter service or ``ros2 param set``."""
        rec = self._begin("param", "parameters", name, via)
        rec.expected = expected
        if via == "cli" and self.ros2:
            t = time.monotonic()
            ok, reason, saw, out = cli_param_set(self.ros2, self.node_name, name, value, self.env)
            rec.ok, rec.message, rec.node_saw = ok, reason or out.strip()[-300:], saw
            rec.latency_s = None if ok is None else time.monotonic() - t
        else:
            rec.via = "service"
            rec.ok, rec.message, rec.latency_s = self.monitor.set_parameter(
                name, value, CALL_TIMEOUT_S
            )
        if rec.ok and name == "clock_mode":
            with self.lock:
                self.clock_switches[str(value)] += 1
        return self._record(rec)

    # faults ------------------------------------------------------------------------------------

    def _threads(self) -> list[int]:
        try:
            return [int(t.name) for t in Path(f"/proc/{self.node_pid}/task").iterdir()]
        except OSError:
            return []

    def starve(self, duration_s: float, spinners: int) -> None:
        """The node's threads on one core with ``spinners`` processes spinning there."""
        if not self._starve_lock.acquire(blocking=False):
            return
        procs: list[Child] = []
        original: set[int] = set()
        try:
            original = os.sched_getaffinity(self.node_pid)
            cpu = min(original)
            for tid in self._threads():
                try:
                    os.sched_setaffinity(tid, {cpu})
                except OSError:
                    pass
            for k in range(spinners):
                procs.append(
                    Child(
                        "spinner",
                        [sys.executable, "-c", SPIN],
                        self.env,
                        self.work,
                        self.work / f"spinner_{k}.log",
                        cpus={cpu},
                    )
                )
            with self.lock:
                self._starving = True
            t = time.monotonic()
            self._stop.wait(duration_s)
            with self.lock:
                self.starved_s += time.monotonic() - t
        finally:
            for p in procs:
                p.stop(signal.SIGTERM, timeout_s=5.0)
            for tid in self._threads():
                try:
                    os.sched_setaffinity(tid, original)
                except OSError:
                    pass
            with self.lock:
                self._starving = False
            self._starve_lock.release()

    def sync_stall(self, hold_s: float, timeout_s: float) -> None:
        """Synchronous lockstep on softtorque_node's command, then that node SIGSTOPped for
        ``hold_s`` and resumed (skipped while another fault has the controller)."""
        assert self.controllers is not None
        name = "softtorque_node"
        lock = self.controllers.locks[name]
        if not lock.acquire(blocking=False):
            with self.lock:
                self.faults["sync_stall skipped (busy)"] += 1
            return
        self._clock_owner.acquire()
        try:
            self.param("lockstep_timeout_s", timeout_s, "service", True)
            self.param("lockstep_wait_for", [CONTROLLERS[name]], "service", True)
            self.param("clock_mode", "lockstep", "service", True)
            if self._stop.wait(1.0):
                return
            child = self.controllers.procs[name]
            rec = StallRecord(self.now_s(), hold_s, timeout_s, mono0=time.monotonic())
            child.send(signal.SIGSTOP)
            child.stopped = True
            self._stop.wait(hold_s)
            rec.mono1 = time.monotonic()
            child.cont()
            with self.lock:
                self.stalls.append(rec)
                self.faults["sync_stall"] += 1
        finally:
            self._clock_owner.release()
            lock.release()

    def subscriber(self, a: dict[str, Any]) -> None:
        """A subscription with this QoS for a while (an incompatible one the node reports)."""
        sub = self.monitor.subscribe(
            a["topic"], self.resolve(a["topic"]), a["reliability"], a["durability"]
        )
        if not a["compatible"]:
            with self.lock:
                self.incompatible_subscriptions += 1
        try:
            self._stop.wait(a["duration_s"])
        finally:
            self.monitor.unsubscribe(sub)

    def restore(self) -> list[str]:
        """The node back to its start state: active, running, real time x1, no synchronous
        lockstep, the model reset to its initial state (the idle after the storm is compared
        with the warm-up's: the same model state, not whatever the storm left it in); what
        was done."""
        done = []
        for _ in range(3):
            state = self.monitor.lifecycle_state()
            if state == "unconfigured":
                self.lifecycle("configure", "label", 1)
                done.append("configure")
            elif state == "inactive":
                self.lifecycle("activate", "label", 3)
                done.append("activate")
            else:
                break
        self.service("pause", False)
        for name, value in (
            ("clock_mode", "real_time"),
            ("time_scale", 1.0),
            ("lockstep_wait_for", []),
            ("lockstep_periods", 1),
            ("publish_at", "deadline"),
            ("stale_timeout_s", 1.0),
        ):
            self.param(name, value, "service", expected=True)
        self.service("reset")
        done.append("reset")
        return done
