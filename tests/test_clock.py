"""The clock modes (drillstring_sim.node.clock) against a fake monotonic clock: no ROS, no model.

A fake clock that advances when the SteppingClock waits makes every test deterministic and
instant; the threaded tests (step requests answered while another thread steps) are bounded by
short real timeouts.
"""

from __future__ import annotations

import threading
import time

import pytest

from drillstring_sim.node.clock import ClockMode, Grant, SteppingClock

PERIOD = 0.01


class FakeTime:
    """A monotonic clock that only moves when told (or when the clock under test waits)."""

    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def fake_clock(mode: str, **kw: object) -> tuple[SteppingClock, FakeTime]:
    now = FakeTime()
    clock = SteppingClock(mode, PERIOD, clock=now, **kw)  # type: ignore[arg-type]
    # waits advance the fake time instead of sleeping
    original_wait = clock._cond.wait

    def wait(timeout: float | None = None) -> bool:
        if timeout:
            now.t += timeout
        return original_wait(0)

    clock._cond.wait = wait  # type: ignore[method-assign]
    return clock, now


def run(clock: SteppingClock, calls: int) -> list[Grant]:
    grants = []
    for _ in range(calls):
        g = clock.next_period(0.1)
        if g is not None:
            grants.append(g)
            clock.period_done(g)
    return grants


def test_real_time_grants_on_absolute_deadlines_and_holds_outputs() -> None:
    clock, now = fake_clock("real_time")
    t0 = now.t
    grants = run(clock, 50)
    assert len(grants) == 50  # each call sleeps up to the next deadline (< max wait)
    assert all(g.hold_output and not g.requested for g in grants)
    for k, g in enumerate(grants, start=1):
        assert g.began == pytest.approx(t0 + k * PERIOD, abs=1e-9)


def test_real_time_long_deadline_returns_none_within_max_wait() -> None:
    clock, now = fake_clock("real_time", time_scale=0.01)  # a wall period of 1 s
    t0 = now.t
    assert clock.next_period(0.1) is None
    assert now.t - t0 == pytest.approx(0.1)


def test_fast_grants_at_once_and_never_waits() -> None:
    clock, now = fake_clock("fast")
    t0 = now.t
    grants = run(clock, 100)
    assert len(grants) == 100 and now.t == t0
    assert not any(g.hold_output for g in grants)


def test_lockstep_without_requests_grants_nothing() -> None:
    clock, _ = fake_clock("lockstep")
    assert run(clock, 20) == []
    assert clock.status().periods == 0


def test_lockstep_step_request_grants_exactly_lockstep_periods() -> None:
    clock, _ = fake_clock("lockstep", lockstep_periods=3)
    target = clock.request_steps()
    assert target == 3
    grants = run(clock, 10)
    assert len(grants) == 3 and all(g.requested for g in grants)
    assert clock.wait_done(target, 0.0)
    assert clock.request_steps(2) == 5
    assert len(run(clock, 10)) == 2


def test_step_refused_outside_lockstep_unless_paused() -> None:
    clock, _ = fake_clock("real_time")
    with pytest.raises(ValueError, match="needs clock_mode lockstep or a paused node"):
        clock.request_steps()
    clock.set_paused(True)
    assert run(clock, 5) == []  # paused: no real-time grants
    clock.request_steps(2)
    grants = run(clock, 5)
    assert len(grants) == 2 and not any(g.hold_output for g in grants)


def test_synchronous_lockstep_waits_for_every_listed_topic() -> None:
    clock, _ = fake_clock(
        "lockstep", wait_for=("rotary_speed_cmd", "platform/heave"), timeout_s=10.0
    )
    assert run(clock, 3) == []
    clock.notify_input("rotary_speed_cmd")
    clock.notify_input("compensator/force_cmd")  # not listed: ignored
    assert run(clock, 3) == []
    assert clock.status().waiting_on == ("platform/heave",)
    clock.notify_input("platform/heave")
    grants = run(clock, 3)
    assert len(grants) == 1 and grants[0].timed_out == ()
    # one block per complete set of new messages
    clock.notify_input("rotary_speed_cmd")
    clock.notify_input("platform/heave")
    assert len(run(clock, 3)) == 1
    assert clock.status().timeouts == 0


def test_synchronous_lockstep_periods_per_input_set() -> None:
    clock, _ = fake_clock("lockstep", wait_for=("rotary_speed_cmd",), lockstep_periods=4)
    clock.notify_input("rotary_speed_cmd")
    assert len(run(clock, 10)) == 4


def test_synchronous_timeout_steps_with_held_inputs_and_is_counted() -> None:
    clock, now = fake_clock("lockstep", wait_for=("rotary_speed_cmd",), timeout_s=0.25)
    t0 = now.t
    grants = run(clock, 10)  # every call waits at most 0.1 s of fake time
    assert grants, "the timeout must step, never hang"
    assert grants[0].timed_out == ("rotary_speed_cmd",)
    assert now.t - t0 == pytest.approx(0.25 * len(grants), abs=0.11)
    status = clock.status()
    assert status.timeouts == len(grants)
    assert status.last_timeout_missing == ("rotary_speed_cmd",)


def test_live_mode_change_and_pause() -> None:
    clock, _ = fake_clock("lockstep")
    assert run(clock, 3) == []
    clock.configure(mode="fast")
    assert clock.mode is ClockMode.FAST
    assert len(run(clock, 3)) == 3
    clock.set_paused(True)
    assert run(clock, 3) == []
    clock.set_paused(False)
    assert len(run(clock, 3)) == 3


def test_resume_reanchors_real_time_instead_of_catching_up() -> None:
    clock, now = fake_clock("real_time")
    run(clock, 5)
    clock.set_paused(True)
    now.t += 10.0  # paused for 10 s
    clock.set_paused(False)
    t_resume = now.t
    grants = run(clock, 3)
    assert grants[0].began == pytest.approx(t_resume + PERIOD, abs=1e-9)


def test_step_service_waits_while_another_thread_steps() -> None:
    clock = SteppingClock("lockstep", PERIOD, lockstep_periods=5)
    done = threading.Event()
    steps = []

    def loop() -> None:
        while not done.is_set():
            g = clock.next_period(0.02)
            if g is not None:
                steps.append(g)
                clock.period_done(g)

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    try:
        target = clock.request_steps()
        assert clock.wait_done(target, 5.0)
        assert len(steps) == 5
    finally:
        done.set()
        thread.join(2.0)


def test_close_releases_waiters_at_once() -> None:
    clock = SteppingClock("lockstep", PERIOD)
    target = clock.request_steps()
    t0 = time.monotonic()
    threading.Timer(0.05, clock.close).start()
    assert not clock.wait_done(target, 5.0)
    assert time.monotonic() - t0 < 2.0
    assert clock.next_period(1.0) is None
    with pytest.raises(ValueError, match="shutting down"):
        clock.request_steps()
