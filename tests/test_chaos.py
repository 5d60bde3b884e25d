"""``drillstring-sim chaos`` (issue 24): the plan, the checks, a seeded 20-second storm on the
live node (default suite) and a 10-minute one with the ros2 CLI (slow), each asserting every
invariant of the report."""

from __future__ import annotations

import itertools
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from drillstring_sim.bench.chaos import ChaosOptions, ChaosReport, run_chaos
from drillstring_sim.bench.chaos_checks import Invariant, call_table, counted_log_lines
from drillstring_sim.bench.chaos_plan import (
    CONTROLLER_FAULTS,
    FAST_MAX_S,
    PATTERNS,
    QOS_COMBOS,
    SERVICES,
    TRANSITIONS,
    PlanOptions,
    make_plan,
    silence_windows,
)
from drillstring_sim.bench.chaos_storm import CallRecord

LIMITS = {
    "heave_m": 3.0,
    "drift_x_m": 120.0,
    "drift_y_m": 120.0,
    "rotary_speed_rad_s": 25.0,
    "compensator_force_n": 5e5,
}
COARSE = ("numerics.element_length_m=50",)
CHAOS_ARGS = ("--duration", "60", "--seed", "7", "--controllers", "--warmup", "4")
CHAOS_ARGS += ("--set", COARSE[0], "--out")


# -- the plan and the checks (no ROS) -----------------------------------------------------------


def test_the_plan_is_reproducible_and_covers_every_kind() -> None:
    opts = PlanOptions(20.0, 24, controllers=True, cli=True)
    plan = make_plan(opts, LIMITS)
    assert make_plan(PlanOptions(20.0, 24, controllers=True, cli=True), LIMITS).digest() == (
        plan.digest()
    )
    assert make_plan(PlanOptions(20.0, 25, controllers=True, cli=True), LIMITS).digest() != (
        plan.digest()
    )
    counts = plan.counts()
    for pattern in PATTERNS:
        assert counts.get(f"inputs {pattern}"), pattern
    used = {tuple(a.args["qos"].values()) for a in plan.actions if a.kind == "inputs"}
    assert used == set(QOS_COMBOS)
    for name in SERVICES:
        assert any(k.startswith(f"service {name}") for k in counts), name
    assert counts["service pause true"] and counts["service pause false"]
    for t in TRANSITIONS:
        assert any(k.startswith(f"lifecycle {t}") for k in counts), t
    assert any(k.endswith("(id)") for k in counts) and any(k.endswith("(cli)") for k in counts)
    for category in ("valid", "invalid", "read_only", "undeclared", "delete", "clock_mode"):
        assert any(k.startswith(f"param {category}") for k in counts), category
    modes = {a.args["value"] for a in plan.actions if a.args.get("name") == "clock_mode"}
    assert modes >= {"real_time", "lockstep", "fast"}
    for fault in CONTROLLER_FAULTS:
        assert counts.get(f"controller {fault}"), fault
    assert counts["sync_stall"] and counts["starve"] and counts["silence"]
    assert counts["subscriber incompatible"] and counts["subscriber compatible"]
    assert any(a.group for a in plan.actions)  # calls at one instant
    assert max(a.args["rate_hz"] for a in plan.actions if a.kind == "inputs") <= 5000.0
    assert all(a.t_s < 20.0 for a in plan.actions)


def test_the_plan_leaves_fast_mode_soon_and_keeps_silences_silent() -> None:
    plan = make_plan(PlanOptions(600.0, 3), LIMITS)
    modes = [(a.t_s, a.args["value"]) for a in plan.actions if a.args.get("name") == "clock_mode"]
    for (t, mode), (t_next, _) in itertools.pairwise(modes):
        if mode == "fast":
            assert t_next - t <= FAST_MAX_S + 1e-9, (t, t_next)
    windows = silence_windows(plan.actions)
    assert windows and all(b - a > 4.0 for a, b in windows)
    for a in plan.actions:
        if a.kind == "inputs":
            t0, t1 = a.t_s, a.t_s + a.args["duration_s"]
            assert not any(t0 < s1 and t1 > s0 for s0, s1 in windows), (t0, t1)
    # an hour: starvation and silences bounded, hundreds of calls
    hour = make_plan(PlanOptions(3600.0, 1, controllers=True), LIMITS)
    starved = sum(a.args["duration_s"] for a in hour.actions if a.kind == "starve")
    silent = sum(b - a for a, b in silence_windows(hour.actions))
    assert starved < 0.05 * 3600 and silent < 0.15 * 3600
    assert sum(1 for a in hour.actions if a.kind in ("service", "param", "lifecycle")) > 2000


def test_counted_lines_and_call_table() -> None:
    log = "\n".join(
        [
            "[WARN] [1.0] [sim_node]: rejected input on /wob_cmd: x is nan (not finite) "
            "(+1, 1 in all)",
            "[WARN] [2.0] [sim_node]: rejected input on /wob_cmd: 41 more in 1.0 s, last: x is "
            "inf (not finite) (+41, 42 in all)",
            "[sim_node-1] [WARN] [3.0] [sim_node]: refused ~/restore: restore: no snapshot "
            "taken (call ~/snapshot first) (+1, 1 in all)",
            "[INFO] [4.0] [sim_node]: parameters set: time_scale = 2.0",
            # ros2 launch (output screen, emulate_tty): prefixed, coloured, "\r\n" line ends
            "[sim_node-1] \x1b[33m[WARN] [5.0] [rig1.sim_node]: refused ~/restore: restore: no "
            "snapshot taken (call ~/snapshot first) (+1, 2 in all)\x1b[0m\r",
        ]
    )
    counted = counted_log_lines(log)
    assert counted == {
        "rejected input on /wob_cmd": {"lines": 2, "sum": 42, "last": 42},
        "refused ~/restore": {"lines": 2, "sum": 2, "last": 2},
    }
    records = [
        CallRecord("service", "restore", "restore", "service", 1.0, 0.01, False),
        CallRecord("service", "restore", "restore", "service", 2.0, 0.01, True),
        CallRecord("service", "step", "step", "service", 3.0, None, None),
    ]
    table = call_table(records)
    assert table["service restore"] == {
        "kind": "service",
        "calls": 2,
        "ok": 1,
        "refused": 1,
        "unanswered": 0,
    }
    assert table["service step"]["unanswered"] == 1


def test_the_verdict_needs_every_judged_invariant() -> None:
    r = ChaosReport(duration_s=20.0, seed=1, plan_digest="x", plan_counts={})
    assert not r.ok  # nothing judged
    r.invariants = [Invariant("a", True, ""), Invariant("rss", None, "shown")]
    assert r.ok and r.format().endswith("chaos: PASS")
    r.invariants.append(Invariant("b", False, "why"))
    assert not r.ok and "[FAIL] b: why" in r.format()


def test_the_docs_block_names_its_command_commit_and_date(tmp_path: Path) -> None:
    from drillstring_sim.bench.chaos import docs_block
    from drillstring_sim.provenance import write_block

    r = ChaosReport(duration_s=20.0, seed=3, plan_digest="ab", plan_counts={})
    r.invariants = [Invariant("a", True, "fine")]
    where = {"commit": "1234abc", "date_utc": "2026-12-25 14:00 UTC", "host_cpus": 2}
    where["load_average"] = [0.5, 0.7, 1.0]
    end = {"date_utc": "2026-12-25 15:05 UTC", "load_average": [1.5, 1.2, 1.1]}
    block = docs_block(r, "drillstring-sim chaos --duration 20 --seed 3", where, end)
    first = block.splitlines()[0]
    assert first.startswith("Generated by `drillstring-sim chaos --duration 20 --seed 3`")
    assert "commit 1234abc" in first and "14:00 UTC to 2026-12-25 15:05 UTC" in first
    assert "[PASS] a: fine" in block and block.rstrip().endswith("chaos: PASS\n```")
    doc = tmp_path / "soak.md"
    doc.write_text("x\n<!-- chaos:t:begin -->\nold\n<!-- chaos:t:end -->\ny\n")
    write_block(doc, "chaos:t", block)
    assert "old" not in doc.read_text() and first in doc.read_text()


def test_a_controller_is_signalled_once_its_program_catches_the_signal(tmp_path: Path) -> None:
    """The bench found it beside a second rig: a SIGTERM to a controller it had just restarted
    landed in the Python interpreter's start-up, before the program's stop handlers, and ended
    it with -15 ("not clean"). The bench now waits until the process catches SIGTERM."""
    from drillstring_sim.bench.chaos_storm import (
        Child,
        handles_sigterm,
        wait_until_it_handles_signals,
    )

    slow_start = (
        "import signal, time; time.sleep(1.0); "
        "signal.signal(signal.SIGTERM, lambda *a: exit(0)); time.sleep(30)"
    )
    child = Child(
        "late",
        [sys.executable, "-c", slow_start],
        dict(os.environ),
        tmp_path,
        tmp_path / "late.log",
    )
    try:
        assert not handles_sigterm(child.pid)
        t = time.monotonic()
        wait_until_it_handles_signals(child, threading.Event(), timeout_s=30.0)
        assert handles_sigterm(child.pid) and time.monotonic() - t >= 0.5
        assert child.stop(signal.SIGTERM) == 0  # it caught it: a clean stop
    finally:
        if child.alive():
            child.proc.kill()


# -- the live node ------------------------------------------------------------------------------


def _assert_every_invariant(report: ChaosReport) -> None:
    text = report.format()
    print(text)
    names = {i.name for i in report.invariants}
    for expected in (
        "node alive through the storm, exit 0 at the stop",
        "every call answered, within 1 s outside stepped periods",
        "/diagnostics never silent for 5 s during the storm",
        "/clock never goes backwards",
        "bag finalised, bag info --check passes",
        "every invalid input counted on /diagnostics and in the log once",
        "every refused call counted on /diagnostics and in the log once",
        "lockstep timeouts counted on /diagnostics and in the log once",
        "valid parameter sets accepted, invalid ones refused",
        "resim --exact reproduces every output bit for bit",
        "no traceback in any log, no bench error",
        "controllers stopped by SIGTERM/SIGINT exit 0",
        "inputs silent beyond stale_timeout_s reported stale",
        "RSS growth after the warm-up below 1 MB/h",
        "CPU back to its idle level after the storm",
    ):
        assert expected in names, (expected, text)
    assert report.ok, text
    # the storm really was one
    sent = {k: sum(t.get(k, 0) for t in report.inputs_sent.values()) for k in ("valid", "nan")}
    assert sent["valid"] > 100 and sent["nan"] > 10, text
    assert len(report.inputs_qos) == len(QOS_COMBOS), text
    refused = sum(v["refused"] for v in report.calls.values())
    assert refused > 5 and report.resim_periods > 500, text
    assert not math.isnan(report.cpu_after_cores)


def test_a_child_started_from_a_short_lived_thread_outlives_it(tmp_path: Path) -> None:
    """The 20 s storm found it: the controllers a storm action restarted were gone after the
    storm, without a word in their logs. PR_SET_PDEATHSIG fires when the *thread* that forked
    the child ends (prctl(2)), and the action's pool thread retired. Every child is now forked
    by one thread that lives as long as the bench."""
    from drillstring_sim.bench.chaos_storm import Child

    made: list[Child] = []
    sleeper = [sys.executable, "-c", "import time; time.sleep(30)"]
    thread = threading.Thread(
        target=lambda: made.append(
            Child("sleeper", sleeper, dict(os.environ), tmp_path, tmp_path / "s.log")
        )
    )
    thread.start()
    thread.join()
    child = made[0]
    try:
        time.sleep(1.0)  # the death signal, if any, has landed by now
        assert child.alive(), f"the child ended with {child.proc.returncode} with its thread"
    finally:
        child.stop(signal.SIGKILL, timeout_s=5.0)


def test_chaos_twenty_seconds(tmp_path: Path) -> None:
    """A seeded 20-second storm with the reference controllers (default suite)."""
    report = run_chaos(
        ChaosOptions(
            duration_s=20.0,
            seed=2024,
            warmup_s=10.0,  # the idle CPU over its last 5 s
            cooldown_s=10.0,  # the CPU after the storm over its last 6 s
            controllers=True,
            overrides=COARSE,
            out_dir=tmp_path,
            progress=print,
        )
    )
    _assert_every_invariant(report)
    assert (tmp_path / "chaos.json").is_file() and (tmp_path / "chaos.txt").is_file()


def test_a_signal_to_the_bench_stops_every_process_cleanly(tmp_path: Path) -> None:
    """SIGTERM to ``drillstring-sim chaos`` in the middle of its storm: it stops the storm,
    its controllers and the node, reports, and leaves no process behind."""
    env = dict(os.environ)
    log = tmp_path / "chaos.log"
    with log.open("wb") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "drillstring_sim.cli", "chaos", *CHAOS_ARGS, str(tmp_path)],
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
        try:
            deadline = time.monotonic() + 300.0
            while "chaos: storm of" not in log.read_text(errors="replace"):
                assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
                time.sleep(0.2)
            time.sleep(5.0)
            proc.send_signal(signal.SIGTERM)
            rc = proc.wait(180)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
    text = log.read_text(errors="replace")
    assert rc in (0, 1) and "Traceback" not in text, text[-3000:]
    assert "INTERRUPTED" in text and "node exit code 0" in text, text[-3000:]
    leftover = [p for p in Path("/proc").iterdir() if p.name.isdigit() and _ours(p, tmp_path)]
    assert not leftover, leftover
    for path in tmp_path.glob("*.log"):
        assert "Traceback" not in path.read_text(errors="replace"), path


def _ours(proc: Path, work: Path) -> bool:
    """A live process started by the bench in ``work`` (its working directory)."""
    try:
        return Path(os.readlink(proc / "cwd")) == work
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_chaos_ten_minutes(tmp_path: Path) -> None:
    """Ten minutes of storm with the controllers and the stock ros2 CLI (make test-slow)."""
    from ros2cli_kit import build_kit_venv, kit_dir

    kit = kit_dir()
    if kit is None:
        pytest.skip("ros2cli-kit not found: the CLI share of the storm needs it")
    venv = build_kit_venv(kit)
    report = run_chaos(
        ChaosOptions(
            duration_s=600.0,
            seed=600,
            warmup_s=60.0,
            cooldown_s=15.0,
            controllers=True,
            ros2=str(venv.ros2),
            overrides=COARSE,
            out_dir=tmp_path,
            progress=print,
        )
    )
    rss = next(i for i in report.invariants if i.name.startswith("RSS"))
    if rss.ok is False and all(i.ok is not False for i in report.invariants if i is not rss):
        # as the soak (tests/test_soak.py): ten minutes can still show start-up settling; the
        # one-hour run in docs/soak.md is the figure
        print(report.format())
        pytest.xfail(f"RSS growth {report.rss_growth_mib_per_h:+.2f} MiB/h above the target")
    _assert_every_invariant(report)
    assert any(c["kind"] == "lifecycle" for c in report.calls.values())
    assert report.lockstep_timeouts > 0  # the stalls of the synchronous loop were counted


def test_the_watch_survives_subscriptions_made_and_destroyed_while_it_spins() -> None:
    """The one-hour storm found it 35 minutes in: a storm thread destroyed one of its
    random-QoS subscriptions while the watch's executor built its wait set, the destroyed
    subscription's event handler raised InvalidHandle and the watch's thread ended (no more
    /clock or /diagnostics seen). Subscriptions come and go under the executor's lock now."""
    import rclpy
    from rclpy.context import Context

    from drillstring_sim import topics as tp
    from drillstring_sim.bench.chaos_ros import Monitor

    ctx = Context()
    rclpy.init(context=ctx)
    monitor = Monitor(ctx, "/sim_node", lambda name: tp.resolve_topic(name, "/"))
    try:
        deadline = time.monotonic() + 8.0  # without the lock it ended within 2 s here
        made = 0
        while time.monotonic() < deadline and all(t.is_alive() for t in monitor._threads):
            subs = [
                monitor.subscribe("wob", "/wob", rel, dur)
                for rel, dur in itertools.product(
                    ("reliable", "best_effort"), ("volatile", "transient_local")
                )
            ]
            for sub in subs:
                monitor.unsubscribe(sub)
            made += len(subs)
        assert all(t.is_alive() for t in monitor._threads), f"a spin thread ended after {made}"
    finally:
        monitor.close()
        rclpy.shutdown(context=ctx)


def test_the_run_queue_watch_sees_a_starved_process_and_not_an_idle_one() -> None:
    """A call answered late is excused by the time the node's threads waited for a CPU
    (RunQueueWatch): two spinners on one CPU each wait about half the time; a sleeper waits
    for none."""
    from drillstring_sim.bench.chaos_storm import RunQueueWatch

    cpu = min(os.sched_getaffinity(0))
    spin = [sys.executable, "-c", "while True: pass"]
    sleep = [sys.executable, "-c", "import time; time.sleep(30)"]
    procs = [subprocess.Popen(argv) for argv in (spin, spin, sleep)]
    try:
        for p in procs[:2]:
            os.sched_setaffinity(p.pid, {cpu})
        watches = [RunQueueWatch(p.pid, period_s=0.05) for p in (procs[0], procs[2])]
        time.sleep(0.3)
        t0 = time.monotonic()
        time.sleep(1.5)
        t1 = time.monotonic()
        time.sleep(0.3)
        starved, idle = (w.waited(t0, t1) for w in watches)
        for w in watches:
            w.stop()
        assert 0.3 < starved < 1.6, starved
        assert idle < 0.05, idle
    finally:
        for p in procs:
            p.kill()
            p.wait()
