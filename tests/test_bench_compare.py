"""``drillstring-sim bench --compare``: another checkout's model imported beside this one and
stepped in alternating slices (bench/compare.py)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from drillstring_sim.bench import compare as bench_compare

pytestmark = pytest.mark.timeout(600)

TREE = Path(__file__).resolve().parent.parent


def test_a_folder_without_the_package_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no drillstring_sim package"):
        bench_compare.import_other(tmp_path, cache_root=tmp_path / "cache")
    res = subprocess.run(
        [sys.executable, "-m", "drillstring_sim.cli", "bench", "--compare", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2
    assert "no drillstring_sim package" in res.stderr
    assert "Traceback" not in res.stderr


def test_the_copy_is_keyed_by_the_sources(tmp_path: Path) -> None:
    """A changed source or configuration gives another copy (an edited tree is never
    compared stale)."""
    tree = tmp_path / "tree"
    (tree / "drillstring_sim" / "model").mkdir(parents=True)
    (tree / "drillstring_sim" / "__init__.py").write_text("")
    d1 = bench_compare._tree_digest(tree / "drillstring_sim")
    (tree / "drillstring_sim" / "model" / "x.py").write_text("a = 1\n")
    d2 = bench_compare._tree_digest(tree / "drillstring_sim")
    (tree / "drillstring_sim" / "model" / "x.py").write_text("a = 2\n")
    d3 = bench_compare._tree_digest(tree / "drillstring_sim")
    (tree / "config").mkdir()
    (tree / "config" / "default.yaml").write_text("numerics: {}\n")
    d4 = bench_compare._tree_digest(tree / "drillstring_sim")
    assert len({d1, d2, d3, d4}) == 4


@pytest.mark.slow
def test_this_tree_against_itself_is_identical(tmp_path: Path) -> None:
    """The checkout compared with a copy of itself: the same outputs, bit for bit, and a speed
    ratio near one (loosely: both sides share the machine slice by slice)."""
    res = bench_compare.run_compare(
        TREE,
        element_length_m=20.0,
        duration_s=2.0,
        warmup_s=0.2,
        cache_root=tmp_path / "cache",
    )
    assert res["outputs_identical"], res
    assert res["outputs_max_deviation_of_range"] == 0.0
    assert res["outputs_compared"] > 20 and res["outputs_only_this"] == []
    assert res["slices"] >= 8
    assert math.isfinite(res["speed_ratio"]) and 0.5 < res["speed_ratio"] < 2.0
    assert res["this_step_us"] > 0 and res["other_step_us"] > 0
    text = bench_compare.format_compare(res)
    assert "outputs identical: True" in text and "speed ratio this/other" in text


@pytest.mark.slow
def test_an_option_of_this_side_only(tmp_path: Path) -> None:
    """``--set-this``: the override reaches this side's model only (here drilling, issue 19),
    so that ``--compare .`` measures an option's cost in one run; the outputs then differ."""
    drilling = (
        "bit_rock.penetration.model=detournay",
        "drawworks.enabled=true",
        "drawworks.block_velocity_m_s=-0.02",
    )
    res = bench_compare.run_compare(
        TREE,
        element_length_m=50.0,
        duration_s=1.0,
        warmup_s=0.2,
        overrides=("top_drive.rotary_speed_rad_s=15", "numerics.initial_state=steady_rotation"),
        cache_root=tmp_path / "cache",
        this_overrides=drilling,
    )
    assert not res["outputs_identical"] and res["this_overrides"] == list(drilling)
    assert math.isfinite(res["speed_ratio"]) and 0.5 < res["speed_ratio"] < 2.0
    assert f"with {' '.join(drilling)}" in bench_compare.format_compare(res)
