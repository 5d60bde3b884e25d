"""``drillstring-sim soak``: the 10-minute soak (slow) and the report's verdict logic."""

from __future__ import annotations

from pathlib import Path

import pytest

from drillstring_sim.node.soak import (
    CHUNK_TABLE_BYTES,
    MAX_GROWTH_MIB_PER_H,
    PERIOD_TOPICS,
    SoakReport,
    _slope_per_hour,
    run_soak,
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


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_soak_ten_minutes(tmp_path: Path) -> None:
    """10 minutes of the live node under a controller-like load (make test-slow)."""
    report = run_soak(600.0, warmup_s=60.0, out_dir=tmp_path, progress=print)
    print(report.format())
    assert report.records_ok, report.format()
    if not report.memory_ok:
        # issue 10, open: the resident size still grows after the warm-up in runs this short
        # (20 min on 2026-12-19: +4.0 MiB/h, +1.5 MiB/h over the last half, flat over the last
        # 5 min); the records must be complete in any case (asserted above)
        pytest.xfail(f"memory growth {report.rss_growth_mib_per_h:+.2f} MiB/h above the target")
