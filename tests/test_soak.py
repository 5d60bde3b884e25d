"""``drillstring-sim soak``: the 10-minute soak (slow) and the report's verdict logic."""

from __future__ import annotations

from pathlib import Path

import pytest

from drillstring_sim.bench.soak import (
    CHUNK_TABLE_BYTES,
    MATCH_GRACE_S,
    MAX_GROWTH_MIB_PER_H,
    PERIOD_TOPICS,
    SoakReport,
    _slope_per_hour,
    _times_text,
    locate_losses,
    run_soak,
    udp_receive_buffer_errors,
)


def _report(**kw: object) -> SoakReport:
    base: dict[str, object] = dict(
        duration_s=600.0,
        warmup_s=60.0,
        exit_code=0,
        rss_warmup_mib=200.0,
        rss_end_mib=200.05,
        rss_growth_mib_per_h=0.3,
        published={"/platform/heave": 100},
        received={"/wob": 90},
        in_bag={"/platform/heave": 100, **{t: 1000 for t in PERIOD_TOPICS}},
    )
    base.update(kw)
    return SoakReport(**base)  # type: ignore[arg-type]


def test_soak_verdict() -> None:
    assert _report().ok
    assert not _report(rss_growth_mib_per_h=1.5).ok
    assert _report(rss_growth_mib_per_h=1.5).records_ok
    assert not _report(exit_code=1).records_ok
    assert not _report(in_bag={"/platform/heave": 99, **{t: 1000 for t in PERIOD_TOPICS}}).ok
    assert not _report(received={"/wob": 1001}).ok  # more received than recorded
    assert not _report(in_bag={"/platform/heave": 100, "/wob": 1000}).ok  # periods disagree
    assert not _report(exit_code=1).ok
    assert _slope_per_hour([(0.0, 100.0), (1800.0, 100.5), (3600.0, 101.0)]) == pytest.approx(1.0)
    assert MAX_GROWTH_MIB_PER_H == pytest.approx(1e6 / 2**20)  # the 1 MB/h
    assert not _report(rss_growth_mib_per_h=float("nan")).memory_ok  # too few samples


def test_soak_report_figures() -> None:
    # one 1 s chunk per second for an hour: the chunk table grows 3600 x 56 B = 0.19 MiB/h
    r = _report(duration_s=3600.0, bag_chunks=3600, rss_max_mib=201.0)
    assert CHUNK_TABLE_BYTES == 56
    assert r.index_growth_mib_per_h == pytest.approx(3600 * 56 / 2**20)
    text = r.format()
    assert "RSS at 60 s: 200.0 MiB, at the end: 200.1 MiB, max 201.0 MiB" in text
    assert "chunk table" in text and "3600 chunks" in text
    assert text.endswith("soak: PASS")


def test_losses_are_located_by_matching_the_published_values() -> None:
    sent = [(0.02 * k, 1.0 + 1e-3 * k) for k in range(1000)]  # 20 s at 50 Hz
    kept = [v for t, v in sent if not (5.0 <= t < 5.1) and t < 19.9]
    lost, before = locate_losses(sent, kept)
    assert before == 0
    assert lost == pytest.approx([5.0, 5.02, 5.04, 5.06, 5.08, 19.9, 19.92, 19.94, 19.96, 19.98])
    assert _times_text(lost) == "5.00-5.08, 19.90-19.98 s"
    # not delivered before the node's reader matched: apart, within the grace only
    lost, before = locate_losses(sent, [v for t, v in sent if t >= 0.3])
    assert (lost, before) == ([], 15)
    late = [(MATCH_GRACE_S + 0.02 * k, v) for k, (_, v) in enumerate(sent)]
    lost, before = locate_losses(late, [v for t, v in late if t >= MATCH_GRACE_S + 0.3])
    assert (len(lost), before) == (0, 15)
    lost, before = locate_losses(sent, [v for t, v in sent if t >= MATCH_GRACE_S + 1.0])
    assert (len(lost), before) == (50, 500)  # the last second before the first delivery: lost
    lost, before = locate_losses(sent, [])
    assert (len(lost), before) == (500, 500)  # nothing delivered: lost after the grace
    # the matched losses are the verdict's
    r = _report(inputs_lost_matched={"/platform/heave": 0}, in_bag={"/platform/heave": 90})
    assert r.inputs_lost == {"/platform/heave": 0}
    r = _report(
        inputs_lost_matched={"/platform/heave": 2}, inputs_lost_at_s={"/platform/heave": [1, 2]}
    )
    assert not r.records_ok and "lost on /platform/heave: 2, published at 1.00-2.00 s" in r.format()
    drops = udp_receive_buffer_errors()
    assert drops is None or drops >= 0


# What a 10-minute soak can assert about memory (docs/soak.md, "Measured"): in the one-hour soak
# the resident size after the 60 s warm-up stayed within 221.7..223.1 MiB (221.8 MiB at 60 s,
# 221.7 at 10 min: flat from the warm-up on), +1.3 MiB at most, a transient. A 10-minute window
# cannot resolve the 1 MB/h target (0.16 MiB in 10 min, below those transients): the test
# asserts instead that the RSS never rises more than RSS_BAND_MIB above its value at the warm-up,
# which the one-hour run met with margin and which any leak of 2 MiB / 9 min = 13 MiB/h or more
# breaks. The 1 MB/h target is the one-hour soak's to show.
SOAK_WARMUP_S = 60.0
RSS_BAND_MIB = 2.0


def test_rss_band_of_a_report() -> None:
    samples = [(t, 200.0 + (0.5 if t == 300.0 else 0.0)) for t in range(0, 600, 5)]
    assert _rss_rise_after_warmup(_report(rss_samples=samples)) == pytest.approx(0.5)
    leak = [(t, 200.0 + 13.0 * t / 3600.0) for t in range(0, 600, 5)]
    assert _rss_rise_after_warmup(_report(rss_samples=leak)) > RSS_BAND_MIB


def _rss_rise_after_warmup(report: SoakReport) -> float:
    after = [v for t, v in report.rss_samples if t >= report.warmup_s]
    return max(after) - report.rss_warmup_mib


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_soak_ten_minutes(tmp_path: Path) -> None:
    """10 minutes of the live node under a controller-like load (make test-slow): every
    message recorded, and the resident size within RSS_BAND_MIB of its value at the warm-up."""
    report = run_soak(600.0, warmup_s=SOAK_WARMUP_S, out_dir=tmp_path, progress=print)
    print(report.format())
    assert report.records_ok, report.format()
    rise = _rss_rise_after_warmup(report)
    assert rise <= RSS_BAND_MIB, (
        f"RSS rose {rise:.2f} MiB above its {report.rss_warmup_mib:.1f} MiB at the warm-up "
        f"(bound {RSS_BAND_MIB} MiB, from the one-hour soak):\n{report.format()}"
    )
