"""numerics.preset (config.py) and ``drillstring-sim bench --accuracy`` (bench/accuracy.py)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from drillstring_sim import config as c
from drillstring_sim.bench import accuracy as ba
from drillstring_sim.cli import main

REPO = Path(__file__).resolve().parents[1]


def numerics(cfg: c.SimConfig) -> tuple[float, float]:
    return cfg.numerics.dt_s, cfg.numerics.element_length_m


def preset(name: str) -> tuple[float, float]:
    v = c.NUMERICS_PRESETS[name]
    return v["dt_s"], v["element_length_m"]


# -- preset resolution ---------------------------------------------------------------------------


def test_presets_set_only_dt_and_element_length() -> None:
    assert set(c.NUMERICS_PRESETS) == {"reference", "fast", "hil"}
    for values in c.NUMERICS_PRESETS.values():
        assert tuple(values) == c.PRESET_KEYS == ("dt_s", "element_length_m")
    # every preset keeps the default 10 ms output period a whole multiple of its dt
    for name in c.NUMERICS_PRESETS:
        assert c.load_config(None, [f"numerics.preset={name}"]).numerics.output_period_s == 0.01


def test_no_preset_is_the_default_and_reference_reproduces_it() -> None:
    default = c.load_config()
    assert default.numerics.preset is None
    ref = c.load_config(None, ["numerics.preset=reference"])
    assert dataclasses.replace(ref, numerics=dataclasses.replace(ref.numerics, preset=None)) == (
        default
    )
    # ... and the same run: a preset-only config (no numerics key of its own) steps identically
    from drillstring_sim.model import Simulator

    raw = c.read_config_file(c.default_config_path())
    raw["numerics"] = {"preset": "reference"}
    runs = []
    for cfg in (default, c.load_config_dict(raw)):
        sim = Simulator(cfg)
        outs = [sim.advance() for _ in range(5)]
        runs.append([(o.wob_n, o.bit_speed_rad_s, o.top_displacement_m) for o in outs])
    assert np.array_equal(np.array(runs[0]), np.array(runs[1]))


def test_set_preset_wins_over_the_file_keys() -> None:
    # default.yaml writes dt_s and element_length_m: the --set layer is above the file
    for name in c.NUMERICS_PRESETS:
        assert numerics(c.load_config(None, [f"numerics.preset={name}"])) == preset(name)


def test_explicit_key_in_the_same_set_list_wins_in_either_order() -> None:
    a = c.load_config(None, ["numerics.preset=fast", "numerics.element_length_m=20"])
    b = c.load_config(None, ["numerics.element_length_m=20", "numerics.preset=fast"])
    assert numerics(a) == numerics(b) == (preset("fast")[0], 20.0)
    assert a.numerics.preset == "fast"


def test_explicit_key_in_the_same_file_wins(tmp_path: Path) -> None:
    raw = c.read_config_file(c.default_config_path())
    raw["numerics"] = {"preset": "fast", "element_length_m": 20.0, "output_period_s": 0.01}
    path = tmp_path / "p.yaml"
    path.write_text(json.dumps(raw), encoding="utf-8")  # JSON is YAML
    assert numerics(c.load_config(path)) == (preset("fast")[0], 20.0)
    # a later --set preset replaces the file's preset keys but not its own explicit key
    cfg = c.load_config(path, ["numerics.preset=hil", "numerics.element_length_m=30"])
    assert numerics(cfg) == (preset("hil")[0], 30.0)
    assert c.load_config_dict(raw) == c.load_config(path)


def test_overrides_on_a_config_are_a_layer_above_it() -> None:
    fast = c.load_config(None, ["numerics.preset=fast"])
    assert numerics(c.apply_overrides(fast, ["numerics.preset=hil"])) == preset("hil")
    assert c.load_config_dict(c.to_dict(fast)) == fast  # round trip
    raw = c.apply_overrides(c.read_config_file(c.default_config_path()), ["numerics.preset=hil"])
    assert numerics(c.load_config_dict(raw)) == preset("hil")


def test_a_preset_without_effect_is_an_error(tmp_path: Path) -> None:
    # a copy of default.yaml (explicit dt_s and element_length_m) with a preset added
    text = (REPO / "config" / "default.yaml").read_text(encoding="utf-8")
    path = tmp_path / "copy.yaml"
    path.write_text(text.replace("preset: null", "preset: fast"), encoding="utf-8")
    with pytest.raises(c.ConfigError) as err:
        c.load_config(path)
    msg = str(err.value)
    assert "numerics.preset: 'fast' has no effect" in msg and "numerics.dt_s = 0.001" in msg
    # the same preset equal to the explicit values is fine
    path.write_text(text.replace("preset: null", "preset: reference"), encoding="utf-8")
    assert c.load_config(path).numerics.preset == "reference"


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("turbo", "numerics.preset: 'turbo' is not allowed; allowed: reference, fast, hil"),
        ("3", "numerics.preset: 3 has type int; expected a non-empty string"),
    ],
)
def test_bad_preset_names_the_allowed_values(value: str, expected: str) -> None:
    with pytest.raises(c.ConfigError, match=r"numerics\.preset") as err:
        c.load_config(None, [f"numerics.preset={value}"])
    assert expected in str(err.value)


def test_docs_list_the_presets() -> None:
    md = (REPO / "docs" / "config.md").read_text(encoding="utf-8")
    for name, values in c.NUMERICS_PRESETS.items():
        assert f"| `{name}` | {values['dt_s']!r} | {values['element_length_m']!r} |" in md


# -- bench --accuracy ----------------------------------------------------------------------------


def test_grid_points_put_the_reference_first() -> None:
    pts = ba.grid_points([0.001, 0.002], [10.0], (0.0005, 5.0))
    assert pts == [(0.0005, 5.0), (0.001, 10.0), (0.002, 10.0)]
    assert ba.grid_points([0.001], [10.0], (0.001, 10.0)) == [(0.001, 10.0)]
    assert ba.output_period_s(0.005) == pytest.approx(0.01)
    assert ba.output_period_s(0.003) == pytest.approx(0.009)


def test_deviations_against_the_reference() -> None:
    keys = [m.key for m in ba.METRICS]
    rows = [
        {"name": "ref", "error": None, "values": dict.fromkeys(keys, 2.0)},
        {"name": "a", "error": None, "values": dict.fromkeys(keys, 2.01)},
        {"name": "b", "error": None, "values": {**dict.fromkeys(keys, 2.0), keys[0]: 1.9}},
        {"name": "c", "error": "SolverError: no"},
        {"name": "d", "error": None, "values": {**dict.fromkeys(keys, 2.0), keys[2]: math.nan}},
    ]
    ba.deviations(rows, "ref")
    assert rows[0]["within_tolerance"] and rows[0]["max_abs_deviation"] == 0.0
    assert rows[1]["within_tolerance"] and rows[1]["max_abs_deviation"] == pytest.approx(0.005)
    assert not rows[2]["within_tolerance"]
    assert rows[2]["deviation"][keys[0]] == pytest.approx(-0.05)
    assert not rows[3]["within_tolerance"] and math.isnan(rows[3]["max_abs_deviation"])
    assert not rows[4]["within_tolerance"]  # an undefined metric is not "within"


def test_bench_accuracy_json_on_a_tiny_grid(capsys: pytest.CaptureFixture[str]) -> None:
    # 0.1 m elements are out of range: a failing point is a row with its error, and the bench
    # goes on
    argv = ["bench", "--accuracy", "--grid-dt", "0.005", "--grid-element-length", "50", "0.1"]
    argv += ["--reference", "0.0025", "50", "--accuracy-duration", "2", "--json"]
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["reference"] == {"name": "dt2.5ms_el50m", "dt_s": 0.0025, "element_length_m": 50.0}
    assert res["tolerance"] == 0.01 and res["duration_s"] == 2.0
    assert [m["key"] for m in res["metrics"]] == [
        "wob_heave_bin_kn",
        "bit_speed_max_rad_s",
        "stick_slip_hz",
        "mid_span_u_amp_m",
    ]
    assert {"date_utc", "commit", "load_average"} <= set(res["machine"])
    names = [r["name"] for r in res["rows"]]
    assert names == ["dt2.5ms_el50m", "dt5ms_el50m", "dt5ms_el0.1m"]
    ref, coarse, bad = res["rows"]
    for r in (ref, coarse):
        assert r["error"] is None and r["dofs"] > 0
        assert r["real_time_factor"] > 0 and r["cpu_real_time_factor"] > 0
        assert r["values"]["wob_heave_bin_kn"] > 0 and r["values"]["bit_speed_max_rad_s"] >= 0
        assert r["values"]["stick_slip_hz"] is None  # 2 s: no complete stick-slip cycle
        assert r["within_tolerance"] is False  # an undefined metric is never "within"
    assert ref["deviation"]["wob_heave_bin_kn"] == 0.0
    assert coarse["deviation"]["wob_heave_bin_kn"] is not None
    assert bad["error"].startswith("ConfigError: numerics.element_length_m: 0.1 is out of range")
    assert bad["within_tolerance"] is False and "values" not in bad
    assert res["within_tolerance"] == []


def test_bench_accuracy_records_a_solver_failure_and_prints_a_table(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["bench", "--accuracy", "--grid-dt", "0.005", "--grid-element-length", "50"]
    argv += ["--reference", "0.005", "50", "--accuracy-duration", "1"]
    argv += ["--set", "numerics.max_newton_iterations=1"]
    argv += ["--set", "numerics.max_step_subdivision_levels=0"]
    argv += ["--set", "numerics.newton_tolerance=1e-14"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("| dt (ms) | element (m) | DOFs | RTF |")
    row = out.splitlines()[2]
    # the model's physical words first (issue 25, model/envelope.py), then the solver's account
    assert row.startswith("| 5 | 50 |") and "error: SolverError: " in row
    assert "time step to t = " in row


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--jobs", "3"], "--jobs 3: allowed 1 to 2"),
        (["--grid-dt", "nan"], "--grid-dt: nan is not a positive number"),
        (["--accuracy-duration", "0"], "--accuracy-duration 0.0: must be > 0 s"),
        (["--case", "nosuchcase"], "--case nosuchcase: no such case (have: "),
    ],
)
def test_bench_accuracy_bad_options(
    extra: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", "--accuracy", *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


# -- bench --scaling ----------------------------------------------------------------------------


def test_length_overrides_keep_the_section_3_3_proportions() -> None:
    from drillstring_sim.bench.scaling import length_overrides

    cfg = c.load_config(None, length_overrides(2650.0))
    default = c.load_config()
    assert cfg.string.segments == default.string.segments
    assert cfg.well.water_depth_m == pytest.approx(default.well.water_depth_m)
    assert cfg.numerics.monitor_depth_m == pytest.approx(default.numerics.monitor_depth_m)
    eight = c.load_config(None, length_overrides(8000.0))
    assert sum(s.length_m for s in eight.string.segments) == 8000.0
    assert eight.sea.drag_zones[-1].to_depth_m == pytest.approx(eight.well.water_depth_m)
    with pytest.raises(ValueError, match="must exceed the 150 m collar"):
        length_overrides(100.0)


def test_replace_block() -> None:
    from drillstring_sim.bench.common import replace_block

    text = "a\n<!-- x:begin -->\nold\n<!-- x:end -->\nb\n"
    assert replace_block(text, "x", "new\n") == "a\n<!-- x:begin -->\nnew\n<!-- x:end -->\nb\n"
    with pytest.raises(ValueError, match="no <!-- y:begin -->"):
        replace_block(text, "y", "new")


def test_bench_scaling_json_and_readme_block(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("# t\n<!-- bench-scaling:begin -->\n<!-- bench-scaling:end -->\nend\n")
    argv = ["bench", "--scaling", "--scaling-element-length", "50", "--string-length-km", "1"]
    argv += ["--duration", "0.2", "--json", "--readme", str(readme)]
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    (el,) = res["element_count"]
    (km,) = res["string_length"]
    assert el["element_length_m"] == 50.0 and km["string_length_m"] == 1000.0
    for r in (el, km):
        assert r["real_time_factor"] > 0 and r["dofs"] > 0
        assert 0 < r["held_bytes"] < r["construction_peak_bytes"]
    assert km["dofs"] != el["dofs"]
    assert res["memory"]["held_bytes_per_dof"] is not None
    text = readme.read_text()
    assert (
        text.startswith("# t\n<!-- bench-scaling:begin -->\nElement count") and "| 1 km |" in text
    )
    assert text.endswith("<!-- bench-scaling:end -->\nend\n")
    assert main(["bench", "--scaling", "--string-length-km", "-1"]) == 2
    assert "--string-length-km: -1.0 is not a positive number" in capsys.readouterr().err


def test_stick_slip_cycles_debounce() -> None:
    from drillstring_sim.analysis.metrics import stick_slip_cycles

    t = np.arange(0.0, 30.0, 0.01)
    v = np.where((t % 7.0) < 3.0, 0.0, 5.0)
    v[:10] = 5.0  # start in a slip: the first stick is complete
    v[np.searchsorted(t, 8.0)] = 0.2  # one sample over the threshold inside a stick
    every = stick_slip_cycles(t, v)
    debounced = stick_slip_cycles(t, v, min_slip_s=0.1)
    assert every["cycles"] == 4 and debounced["cycles"] == 3
    assert debounced["period_s"] == pytest.approx((6.9 + 7.0 + 7.0) / 3.0)
    assert debounced["stick_fraction"] == every["stick_fraction"]
