"""Node logs and diagnostics: WARN/ERROR status changes logged once with counts, pacing WARN on
the window's worst lag, input bursts counted and warned."""

from __future__ import annotations

from drillstring_sim.node import diagnostics as diag
from drillstring_sim.node.pacing import Pacer, PacingStats


class _Logger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def warning(self, text: str) -> None:
        self.lines.append(("WARN", text))

    def error(self, text: str) -> None:
        self.lines.append(("ERROR", text))

    def info(self, text: str) -> None:
        self.lines.append(("INFO", text))


def _stats(lag_s: float, lag_max_s: float) -> PacingStats:
    return PacingStats(
        steps=1000,
        window_wall_s=1.0,
        real_time_factor=0.9,
        lag_s=lag_s,
        lag_max_s=lag_max_s,
        overruns=3,
        overruns_total=3,
        step_time_mean_s=0.0008,
        step_time_max_s=0.05,
        load=0.8,
    )


def test_warn_level_compares_as_int() -> None:
    status = diag.inputs_status(diag.InputsSummary([]))
    assert diag.level_of(status) == diag.OK
    warn = diag.pacing_status(_stats(0.2, 0.2), 0.01, True, (0, 0.0, 0.0, 0.0))
    assert diag.level_of(warn) == diag.WARN == 1


def test_pacing_warns_on_the_worst_lag_of_the_window() -> None:
    # 1 kHz, 116 periods behind during the window, caught up by report time
    status = diag.pacing_status(_stats(0.0, 0.116), 0.001, True, (0, 0.0, 0.0, 0.0))
    assert diag.level_of(status) == diag.WARN
    assert "116 periods" in status.message
    ok = diag.pacing_status(_stats(0.0, 0.004), 0.001, True, (0, 0.0, 0.0, 0.0))
    assert diag.level_of(ok) == diag.OK
    # the Pacer keeps the window's worst lag
    t = [0.0]
    pacer = Pacer(0.001, 0.001, clock=lambda: t[0])
    pacer.start()
    t[0] = 0.2  # a stall: the next step begins 199 ms late
    pacer.wait_next()
    t[0] = 0.2005
    pacer.step_done(0.2)
    stats = pacer.take_stats()
    assert stats.lag_max_s >= 0.199


def test_status_changes_are_logged_once_with_counts() -> None:
    log = _Logger()
    clock = [0.0]
    tracker = diag.StatusChangeLog(log, remind_period_s=10.0, clock=lambda: clock[0])
    ok = diag.inputs_status(diag.InputsSummary([]))
    stale = diag.inputs_status(
        diag.InputsSummary([diag.InputReport("platform/heave", 5, 0, 0, 3.0, True)])
    )
    tracker.update([ok])
    assert log.lines == []
    for k in range(25):  # 25 s of the same WARN
        clock[0] = 1.0 + k
        tracker.update([stale])
    warns = [text for level, text in log.lines if level == "WARN"]
    assert len(warns) == 3  # the change, then a reminder every 10 s
    assert "occurrence 1" in warns[0] and "stale input" in warns[0]
    assert "still WARN for 10.0 s (11 report(s))" in warns[1]
    clock[0] = 30.0
    tracker.update([ok])
    assert log.lines[-1][0] == "INFO" and "back to OK after 29.0 s" in log.lines[-1][1]
    clock[0] = 31.0
    tracker.update([stale])
    assert "occurrence 2" in log.lines[-1][1]
    error = diag.solver_status(3.0, 25, 20.0, "solver failed at t = 3.000 s")
    tracker.update([error])
    assert log.lines[-1][0] == "ERROR" and "solver failed" in log.lines[-1][1]


def test_input_bursts_are_counted_and_warned() -> None:
    from drillstring_sim.node.input_store import InputStore

    store = InputStore(["rotary_speed_cmd"], stale_timeout_s=1.0)
    # a 5 kHz burst into a 100 Hz node: 50 messages per period, only the last one applied
    t = 0.0
    for _period in range(10):
        for _ in range(50):
            t += 0.0002
            store.accept("rotary_speed_cmd", {"rotary_speed_rad_s": 5.0}, arrival=t)
        store.take()
    (report,) = store.summary(now=t).reports
    assert report.received == report.received_in_window == 500
    assert report.superseded == report.superseded_in_window == 490
    status = diag.inputs_status(diag.InputsSummary([report]))
    assert diag.level_of(status) == diag.WARN and "input burst" in status.message
    assert "500 received, 490 superseded" in status.message
    # next window: a normal controller rate, one message per period: no burst
    for _period in range(20):
        t += 0.01
        store.accept("rotary_speed_cmd", {"rotary_speed_rad_s": 5.0}, arrival=t)
        store.take()
    (report,) = store.summary(now=t).reports
    assert report.superseded_in_window == 0 and not report.burst
