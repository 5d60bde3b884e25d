"""``drillstring-sim bench --lockstep N``: lockstep throughput of the node, and where a
synchronous period's time goes (node, DDS, client), from the client's clocks and the node's
/diagnostics (node/pacing.py PeriodStages)."""

from __future__ import annotations

import argparse
import json
import math

import pytest

pytestmark = pytest.mark.timeout(600)


def test_bench_lockstep_json_has_the_breakdown(capsys: pytest.CaptureFixture[str]) -> None:
    from drillstring_sim.bench import cli as bench
    from drillstring_sim.bench.node import BREAKDOWN_ROWS, format_lockstep

    parser = argparse.ArgumentParser()
    bench.register(parser.add_subparsers())
    args = parser.parse_args(
        [
            "bench",
            "--lockstep",
            "150",
            "--lockstep-runs",
            "1",
            "--set",
            "numerics.element_length_m=100",
            "--json",
        ]
    )
    assert args.func(args) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["runs"] == 1 and len(res["sync_runs"]) == 1
    assert res["service"]["periods_per_s"] > 0
    run = res["sync_runs"][0]
    assert run["periods"] == 150 and run["periods_per_s"] > 0
    # the node reported its stages at least once in the run (about 1 Hz)
    assert run["node_reports"] >= 1
    for _side, key, _text in BREAKDOWN_ROWS:
        assert math.isfinite(run[key]) and run[key] >= 0.0, key
    # the model's period is part of the node's side, and the outputs take some time
    assert run["node_advance_ms"] > 0.0 and run["node_outputs_ms"] > 0.0
    # joint_states goes out first: before all the period's outputs are out
    assert run["node_loop_outputs_ms"] <= run["node_outputs_ms"]
    assert run["node_cpu_ms"] > run["node_advance_ms"] * 0.5
    text = format_lockstep(res)
    assert "where a synchronous period goes" in text and "periods/s" in text
