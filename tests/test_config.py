"""Configuration loading and validation (drillstring_sim.config, config/*.yaml, docs/config.md)."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from drillstring_sim import config as c
from drillstring_sim.config import lookup, schema
from drillstring_sim.config.__main__ import main as check_command

REPO = Path(__file__).resolve().parents[1]


def load_with(*overrides: str) -> c.SimConfig:
    return c.load_config(None, list(overrides))


def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted-path leaves of a raw configuration mapping."""
    if isinstance(d, dict):
        out: dict[str, Any] = {}
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}{k}."))
        return out
    if isinstance(d, list) and d and isinstance(d[0], dict):
        out = {}
        for i, v in enumerate(d):
            out.update(flatten(v, f"{prefix}{i}."))
        return out
    return {prefix[:-1]: d}


def minimal_dict() -> dict[str, Any]:
    full = c.to_dict(c.load_config())
    return {"string": {k: full["string"][k] for k in ("segments", "materials")}}


# -- the default and the shipped cases -----------------------------------------------------------


def test_default_is_section_3_3_sl15() -> None:
    cfg = c.load_config()
    assert isinstance(cfg, c.SimConfig)
    assert [s.name for s in cfg.string.segments] == ["drill_pipe", "drill_collar"]
    pipe, collar = cfg.string.segments
    assert (pipe.length_m, pipe.od_m, pipe.id_m) == (2500.0, 0.127, 0.1086)
    assert (collar.length_m, collar.od_m, collar.id_m) == (150.0, 0.2286, 0.0762)
    steel = cfg.string.materials["steel"]
    assert (steel.density_kg_m3, steel.youngs_modulus_pa, steel.shear_modulus_pa) == (
        7850.0,
        2.1e11,
        7.96e10,
    )
    d = cfg.platform.drift
    assert (d.mean_m, d.amplitude_m, d.period_s) == (20.0, 15.0, 80.0)
    assert d.phase_rad == pytest.approx(math.pi / 2, abs=1e-15)
    assert d.mean_m - d.amplitude_m == 5.0  # the platform starts at u = 5 m
    h = cfg.platform.heave
    assert (h.amplitude_m, h.period_s) == (0.5, 11.2)
    assert cfg.compensator.enabled and cfg.compensator.stroke_limits_m == (-3.8, 3.8)
    assert cfg.top_drive.rotary_speed_rad_s == 5.0
    assert cfg.bit_rock.wob_static_n == 80000.0
    assert cfg.well.water_depth_m == 1200.0
    assert cfg.numerics.dt_s == 0.001 and cfg.numerics.record_length_s == 240.0
    assert [(z.to_depth_m, z.drag_coefficient) for z in cfg.sea.drag_zones] == [
        (150.0, 1.2),
        (1200.0, 0.7),
    ]


def test_default_equals_the_schema_in_architecture_md() -> None:
    text = (REPO / "docs" / "architecture.md").read_text(encoding="utf-8")
    block = re.search(r"## Configuration.*?```yaml\n(.*?)```", text, re.S)
    assert block, "architecture.md has no configuration YAML block"
    assert c.load_config_dict(c.parse_yaml(block.group(1))) == c.load_config()


def test_dataclass_defaults_equal_default_yaml() -> None:
    # Every key but string.segments/materials may be omitted; the defaults are default.yaml.
    assert c.load_config_dict(minimal_dict()) == c.load_config()


def test_default_yaml_names_every_key() -> None:
    raw = c.read_config_file(c.default_config_path())
    assert flatten(raw).keys() == flatten(c.to_dict(c.load_config())).keys()


@pytest.mark.parametrize(
    "name",
    ["default.yaml", *(f"cases/{p.name}" for p in sorted((REPO / "config/cases").glob("*.yaml")))],
)
def test_every_value_line_has_a_comment(name: str) -> None:
    # Every key with a value carries a comment: unit, meaning, paper equation or table.
    text = (REPO / "config" / name).read_text(encoding="utf-8")
    bare = [
        line
        for line in text.splitlines()
        if re.match(r"^\s*(- )?\w+: \S", line) and "#" not in line
    ]
    assert bare == []


CASES = sorted(p.name for p in (REPO / "config" / "cases").glob("*.yaml"))


def test_cases_are_complete() -> None:
    expected = {
        "s2_8_kyllingstad.yaml",
        "s3_1_with_compensator.yaml",
        "s3_1_without_compensator.yaml",
        "s3_2_case1_drift_only.yaml",
        "s3_2_case2_heave_only.yaml",
        "s3_2_case3_heave_and_drift.yaml",
        "s3_3_sl10.yaml",
        "s3_3_sl15.yaml",
        "s3_3_sl20.yaml",
        "s3_4_tl40.yaml",
        "s3_4_tl80.yaml",
        "s3_4_tl120.yaml",
        "s3_5_heave0_5.yaml",
        "s3_5_heave1_0.yaml",
        "s3_5_heave1_5.yaml",
        "s3_6_heave_period5_2.yaml",
        "s3_6_heave_period8_2.yaml",
        "s3_6_heave_period11_2.yaml",
    }
    assert set(CASES) == expected
    assert c.cases_dir() == c.default_config_path().parent / "cases"


def _drift(mean: float, amp: float, period: float = 80.0) -> dict[str, float]:
    return {
        "platform.drift.mean_m": mean,
        "platform.drift.amplitude_m": amp,
        "platform.drift.period_s": period,
    }


def _heave(amp: float, period: float = 11.2) -> dict[str, float]:
    return {"platform.heave.amplitude_m": amp, "platform.heave.period_s": period}


# Each Section 3 case against the default (S0 20, SL 15, TL 80, heave 0.5 m at 11.2 s): the keys
# that differ and their values. Keys not listed must equal the default.
CASE_DIFFS: dict[str, dict[str, Any]] = {
    "s3_1_with_compensator.yaml": {**_heave(0.3, 16.0), **_drift(15.0, 10.0)},
    "s3_1_without_compensator.yaml": {
        **_heave(0.3, 16.0),
        **_drift(15.0, 10.0),
        "compensator.enabled": False,
    },
    "s3_2_case1_drift_only.yaml": _heave(0.0),
    "s3_2_case2_heave_only.yaml": {**_heave(1.5), **_drift(5.0, 0.0)},
    "s3_2_case3_heave_and_drift.yaml": _heave(1.5),
    "s3_3_sl10.yaml": _drift(15.0, 10.0),
    "s3_3_sl15.yaml": {},
    "s3_3_sl20.yaml": _drift(25.0, 20.0),
    "s3_4_tl40.yaml": _drift(20.0, 15.0, 40.0),
    "s3_4_tl80.yaml": {},
    "s3_4_tl120.yaml": _drift(20.0, 15.0, 120.0),
    "s3_5_heave0_5.yaml": {},
    "s3_5_heave1_0.yaml": _heave(1.0),
    "s3_5_heave1_5.yaml": _heave(1.5),
    "s3_6_heave_period5_2.yaml": _heave(1.5, 5.2),
    "s3_6_heave_period8_2.yaml": _heave(1.5, 8.2),
    "s3_6_heave_period11_2.yaml": _heave(1.5, 11.2),
}


def _diff(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    keys = a.keys() | b.keys()
    return {k: b.get(k, "<absent>") for k in keys if a.get(k, "<absent>") != b.get(k, "<absent>")}


@pytest.mark.parametrize("name", sorted(CASE_DIFFS))
def test_section_3_case_values(name: str) -> None:
    base = flatten(c.to_dict(c.load_config()))
    case = flatten(c.to_dict(c.load_config(c.cases_dir() / name)))
    expected = {k: v for k, v in CASE_DIFFS[name].items() if base[k] != v}
    assert _diff(base, case) == expected


def test_kyllingstad_case_is_table_1() -> None:
    cfg = c.load_config(c.cases_dir() / "s2_8_kyllingstad.yaml")
    geometry = [(s.length_m, s.od_m, s.id_m) for s in cfg.string.segments]
    assert geometry == [(6200.0, 0.1397, 0.1214), (800.0, 0.127, 0.1086), (100.0, 0.2032, 0.0635)]
    assert cfg.top_drive.rotary_speed_rad_s == 9.42
    assert cfg.platform.heave.amplitude_m == 0.0
    assert cfg.platform.drift.amplitude_m == 0.0 and cfg.platform.drift.mean_m == 0.0
    assert not cfg.sea.current.enabled and not cfg.sea.waves.enabled
    # The assumptions for what Table 1 leaves out are stated in the file.
    text = (c.cases_dir() / "s2_8_kyllingstad.yaml").read_text(encoding="utf-8")
    for word in ("WOB", "bit radius", "friction", "water depth", "hole diameter"):
        assert word in text


# What each case file must say about the values the paper leaves out.
ASSUMPTIONS: dict[str, list[str]] = {
    "s3_2_case2_heave_only.yaml": ["Assumption", "5 m"],
    "s3_6_heave_period5_2.yaml": ["Assumption", "11.2 s"],
    "s3_6_heave_period8_2.yaml": ["Assumption", "11.2 s"],
    "s3_6_heave_period11_2.yaml": ["Assumption", "11.2 s"],
    "s3_4_tl40.yaml": ["Section 3.3"],
    "s2_8_kyllingstad.yaml": ["assumed", "WOB", "bit radius", "water depth", "hole diameter"],
}


@pytest.mark.parametrize("name", CASES)
def test_case_states_its_assumptions(name: str) -> None:
    text = (c.cases_dir() / name).read_text(encoding="utf-8")
    header = text[: text.index("\nstring:")]
    assert "Section" in header
    # the common gaps: hole size, mud density, wavelength, compensator stroke limits
    for word in ("paper leaves out", "hole diameter", "mud", "wavelength", "stroke limits"):
        assert word in header, f"{name}: {word!r}"
    for word in ASSUMPTIONS.get(name, []):
        assert word in header, f"{name}: {word!r}"


# -- round trip ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["default.yaml", *CASES])
def test_round_trip(name: str, tmp_path: Path) -> None:
    path = c.default_config_path() if name == "default.yaml" else c.cases_dir() / name
    cfg = c.load_config(path)
    d = c.to_dict(cfg)
    assert c.load_config_dict(d) == cfg
    out = tmp_path / "cfg.yaml"
    out.write_text(yaml.safe_dump(d, sort_keys=False), encoding="utf-8")
    assert c.load_config(out) == cfg


def test_config_is_frozen() -> None:
    cfg = c.load_config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.numerics.dt_s = 0.002  # type: ignore[misc]
    assert isinstance(cfg.string.segments, tuple)
    assert isinstance(cfg.sea.drag_zones, tuple)


# -- errors: each names the key path, the value and the allowed range or type --------------------


ERROR_CASES: list[tuple[str, list[str]]] = [
    ("numerics.dt_s=0.1", ["numerics.dt_s", "0.1", "(1e-5, 0.05]"]),
    ("numerics.dt_s=1e-5", ["numerics.dt_s", "1e-05", "(1e-5, 0.05]"]),
    ("numerics.element_length_m=0.4", ["numerics.element_length_m", "0.4", "[0.5, 500]"]),
    ("fluids.internal_density_kg_m3=0", ["fluids.internal_density_kg_m3", "0", "(0, 3000]"]),
    ("string.materials.steel.density_kg_m3=-7850", ["density_kg_m3", "-7850", "(0, 25000]"]),
    ("string.segments.0.od_m=-0.1", ["string.segments.0.od_m", "-0.1", "(0, 1]"]),
    ("numerics.dt_s=fast", ["numerics.dt_s", "'fast'", "str", "number"]),
    ("numerics.dt_s=true", ["numerics.dt_s", "True", "bool", "number"]),
    ("damping.mode_i=true", ["damping.mode_i", "True", "bool", "integer"]),
    ("numerics.max_newton_iterations=2.5", ["numerics.max_newton_iterations", "2.5", "integer"]),
    ("sea.waves.height_m=.nan", ["sea.waves.height_m", "nan", "finite"]),
    ("sea.current.wind_speed_m_s=.inf", ["sea.current.wind_speed_m_s", "inf", "finite"]),
    ("compensator.enabled=1", ["compensator.enabled", "1", "int", "boolean"]),
    ("top_drive.mode=pid", ["top_drive.mode", "'pid'", "prescribed, pi"]),
    ("numerics.coupling=full", ["numerics.coupling", "'full'", "two_way, i1, i2, linear"]),
    ("string.segments.0.name=", ["string.segments.0.name", "null", "string"]),
    ("numerics.dt_s=null", ["numerics.dt_s", "null", "number"]),
    ("string.segments.0.id_m=0.2", ["string.segments.0.id_m", "0.2", "[0, 0.127)"]),
    ("string.segments.1.material=titanium", ["string.segments.1.material", "titanium", "steel"]),
    ("well.water_depth_m=2700", ["well.water_depth_m", "2700", "2650"]),
    ("well.hole_diameter_m=0.2", ["well.hole_diameter_m", "0.2", "string.segments.1.od_m"]),
    ("sea.drag_zones.1.to_depth_m=100", ["sea.drag_zones.1.to_depth_m", "100", "ascending"]),
    ("sea.drag_zones.1.to_depth_m=1100", ["sea.drag_zones.1.to_depth_m", "1100", "1200"]),
    ("compensator.stroke_limits_m=[0.5, 2]", ["compensator.stroke_limits_m", "0.5", "min < 0"]),
    ("compensator.stroke_limits_m=[-1, 2, 3]", ["compensator.stroke_limits_m", "3", "[number"]),
    ("compensator.stroke_limits_m=[-60, 2]", ["compensator.stroke_limits_m.0", "-60", "[-50"]),
    ("compensator.stroke_limits_m=3", ["compensator.stroke_limits_m", "3", "[number, number]"]),
    ("numerics.output_period_s=0.0105", ["numerics.output_period_s", "0.0105", "multiple"]),
    ("numerics.output_period_s=0.0100001", ["numerics.output_period_s", "0.0100001", "dt_s"]),
    ("numerics.output_period_s=0.0005", ["numerics.output_period_s", "0.0005", "multiple"]),
    ("bit_rock.coulomb_friction=0.9", ["bit_rock.coulomb_friction", "0.9", "static_friction"]),
    ("damping.mode_j=1", ["damping.mode_j", "1", "mode_i"]),
    ("numerics.monitor_depth_m=3000", ["numerics.monitor_depth_m", "3000", "2650"]),
    (
        "string.materials.steel.shear_modulus_pa=3e11",
        ["shear_modulus_pa", "300000000000.0", "youngs"],
    ),
    ("numerics.record_length_s=0.001", ["numerics.record_length_s", "0.001", "output_period_s"]),
    ("numerics.dtt_s=0.001", ["numerics.dtt_s", "unknown key", "0.001", "dt_s"]),
    ("solver.dt_s=0.001", ["solver", "unknown key", "numerics"]),
    ("well=5", ["well", "5", "mapping", "water_depth_m"]),
    ("string.segments=[]", ["string.segments", "at least 1"]),
    ("sea.drag_zones=[]", ["sea.drag_zones", "at least 1"]),
    ("string.materials={}", ["string.materials", "at least 1"]),
]


@pytest.mark.parametrize(("override", "needles"), ERROR_CASES)
def test_error_names_key_value_and_range(override: str, needles: list[str]) -> None:
    with pytest.raises(c.ConfigError) as info:
        load_with(override)
    message = str(info.value)
    for needle in needles:
        assert needle in message, f"{needle!r} not in {message!r}"
    assert "default.yaml" in message  # which file
    assert isinstance(info.value, ValueError)


def test_values_at_the_range_limits_are_accepted() -> None:
    cfg = load_with(
        "numerics.dt_s=0.05",
        "numerics.output_period_s=0.1",
        "numerics.element_length_m=500",
        "compensator.stroke_limits_m=[-2, 3]",
        "numerics.output_period_s=0.010000000000001",
        "numerics.dt_s=0.001",
    )
    assert cfg.numerics.element_length_m == 500.0
    assert cfg.compensator.stroke_limits_m == (-2.0, 3.0)
    assert all(isinstance(x, float) for x in cfg.compensator.stroke_limits_m)


def test_ints_are_accepted_for_floats() -> None:
    cfg = load_with("numerics.element_length_m=20", "bit_rock.wob_static_n=100000")
    assert cfg.numerics.element_length_m == 20.0 and isinstance(
        cfg.numerics.element_length_m, float
    )
    assert isinstance(cfg.bit_rock.wob_static_n, float)
    assert isinstance(cfg.damping.mode_j, int)


def test_missing_keys() -> None:
    d = minimal_dict()
    del d["string"]["segments"]
    with pytest.raises(c.ConfigError, match=r"string\.segments: missing required key"):
        c.load_config_dict(d)
    d = minimal_dict()
    del d["string"]["segments"][1]["od_m"]
    with pytest.raises(c.ConfigError, match=r"string\.segments\.1\.od_m: missing required key"):
        c.load_config_dict(d)
    d = minimal_dict()
    del d["string"]["materials"]["steel"]["shear_modulus_pa"]
    with pytest.raises(c.ConfigError, match=r"materials\.steel\.shear_modulus_pa: missing"):
        c.load_config_dict(d)
    with pytest.raises(c.ConfigError, match=r"string: missing required key"):
        c.load_config_dict({})


def test_all_errors_are_reported_together() -> None:
    with pytest.raises(c.ConfigError) as info:
        load_with("numerics.dt_s=1", "well.wall_friction=-1", "top_drive.mode=x")
    assert len(info.value.errors) == 3
    text = str(info.value)
    assert "numerics.dt_s" in text and "well.wall_friction" in text and "top_drive.mode" in text
    assert "--set" in text  # says the overrides were involved


def test_every_number_has_a_range_and_every_key_a_meaning() -> None:
    def walk(cls: Any) -> None:
        hints = schema._hints(cls)
        for f in dataclasses.fields(cls):
            assert f.metadata.get("doc"), f"{cls.__name__}.{f.name} has no doc"
            tp = schema._is_optional(hints[f.name])[1]
            if dataclasses.is_dataclass(tp):
                walk(tp)
            elif tp in (float, int) or (tp is not str and tp is not bool and f.name.endswith("_m")):
                assert f.metadata.get("range") is not None, f"{cls.__name__}.{f.name}: no range"
            args = getattr(tp, "__args__", ())
            for a in args:
                if dataclasses.is_dataclass(a):
                    walk(a)

    walk(c.SimConfig)


# -- files ---------------------------------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.yaml"
    with pytest.raises(c.ConfigError, match=r"nope\.yaml: cannot read"):
        c.load_config(path)


def test_bad_yaml_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("string:\n  segments: [\n  well: {\n", encoding="utf-8")
    with pytest.raises(c.ConfigError) as info:
        c.load_config(path)
    assert "bad.yaml" in str(info.value) and "invalid YAML" in str(info.value)
    assert "line" in str(info.value)


def test_duplicate_keys_are_rejected(tmp_path: Path) -> None:
    path = tmp_path / "dup.yaml"
    text = c.default_config_path().read_text(encoding="utf-8")
    path.write_text(text + "\nnumerics:\n  dt_s: 0.002\n", encoding="utf-8")
    with pytest.raises(c.ConfigError, match=r"dup\.yaml: invalid YAML.*duplicate key 'numerics'"):
        c.load_config(path)


def test_top_level_must_be_a_mapping(tmp_path: Path) -> None:
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n", encoding="utf-8")
    with pytest.raises(c.ConfigError, match=r"list\.yaml: the top level must be a mapping"):
        c.load_config(path)
    empty = tmp_path / "empty.yaml"
    empty.write_text("", encoding="utf-8")
    with pytest.raises(c.ConfigError, match=r"empty.yaml: string: missing required key"):
        c.load_config(empty)


def test_yaml_1_2_exponent_floats(tmp_path: Path) -> None:
    # PyYAML alone reads 2e7 as a string; the loader reads it as a number.
    path = tmp_path / "exp.yaml"
    raw = minimal_dict()
    raw["bit_rock"] = {"rock_stiffness_n_m": "@"}
    path.write_text(yaml.safe_dump(raw).replace("'@'", "2e7"), encoding="utf-8")
    assert c.load_config(path).bit_rock.rock_stiffness_n_m == 2.0e7


def test_minimal_file_and_partial_sections(tmp_path: Path) -> None:
    raw = minimal_dict()
    raw["numerics"] = {"dt_s": 0.002, "output_period_s": 0.02}
    path = tmp_path / "minimal.yaml"
    path.write_text(yaml.safe_dump(raw), encoding="utf-8")
    cfg = c.load_config(path)
    assert cfg.numerics.dt_s == 0.002 and cfg.numerics.element_length_m == 10.0
    assert cfg.well == c.WellConfig()


# -- overrides -----------------------------------------------------------------------------------


def test_overrides() -> None:
    cfg = load_with(
        "numerics.dt_s=0.002",
        "numerics.output_period_s=0.02",
        "string.segments.0.length_m=2000",
        "string.segments.-1.name=bha",
        "compensator.stroke_limits_m=[-5, 5]",
        "sea.waves.wavelength_m=null",
        "well.contact_stiffness_n_m1_5=7.2e7",
        "top_drive.mode=pi",
        "sea.current.enabled=false",
        "string.materials.steel.density_kg_m3=7800",
    )
    assert cfg.numerics.dt_s == 0.002 and cfg.numerics.output_period_s == 0.02
    assert cfg.string.segments[0].length_m == 2000.0
    assert cfg.string.segments[1].name == "bha"
    assert cfg.compensator.stroke_limits_m == (-5.0, 5.0)
    assert cfg.sea.waves.wavelength_m is None
    assert cfg.well.contact_stiffness_n_m1_5 == 7.2e7
    assert cfg.top_drive.mode == "pi" and cfg.sea.current.enabled is False
    assert cfg.string.materials["steel"].density_kg_m3 == 7800.0


def test_overrides_add_a_material_and_a_segment() -> None:
    cfg = load_with(
        "string.materials.aluminium={density_kg_m3: 2800, youngs_modulus_pa: 7.0e10, "
        "shear_modulus_pa: 2.6e10}",
        "string.segments.0.material=aluminium",
    )
    assert cfg.string.segments[0].material == "aluminium"
    assert cfg.string.materials["aluminium"].youngs_modulus_pa == 7.0e10


def test_apply_overrides_to_a_config_and_to_a_dict() -> None:
    cfg = c.load_config()
    new = c.apply_overrides(cfg, ["platform.heave.amplitude_m=1.5"])
    assert isinstance(new, c.SimConfig)
    assert new.platform.heave.amplitude_m == 1.5 and cfg.platform.heave.amplitude_m == 0.5
    raw = minimal_dict()
    out = c.apply_overrides(
        raw,
        ["well.water_depth_m=1000", "sea.drag_zones=[{to_depth_m: 1000, drag_coefficient: 1.0}]"],
    )
    assert "well" not in raw and out["well"] == {"water_depth_m": 1000}
    assert c.load_config_dict(out).well.water_depth_m == 1000.0
    with pytest.raises(c.ConfigError, match=r"numerics\.dt_s"):
        c.apply_overrides(cfg, ["numerics.dt_s=1"])


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ("numerics.dt_s", "expected dotted.key=value"),
        ("numerics..dt_s=1", "empty key"),
        ("string.segments.5.length_m=1", "index 5 out of range"),
        ("string.segments.first.length_m=1", "'first' is not a list index"),
        ("numerics.dt_s.x=1", "numerics.dt_s is a value"),
        ("numerics.dt_s=[1", "invalid YAML"),
    ],
)
def test_bad_overrides(override: str, needle: str) -> None:
    with pytest.raises(c.ConfigError) as info:
        load_with(override)
    assert needle in str(info.value) and override.split("=")[0] in str(info.value)


# -- file look-up --------------------------------------------------------------------------------


def _fake_config_dir(root: Path) -> Path:
    d = root / "share" / "drillstring_sim" / "config"
    (d / "cases").mkdir(parents=True)
    (d / "default.yaml").write_text((REPO / "config" / "default.yaml").read_text("utf-8"))
    return d


def test_lookup_source_tree_first() -> None:
    assert c.default_config_path() == REPO / "config" / "default.yaml"
    assert c.cases_dir() == REPO / "config" / "cases"


def test_lookup_env_variable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    d = _fake_config_dir(tmp_path)
    monkeypatch.setenv(c.CONFIG_DIR_ENV, str(d))
    assert c.default_config_path() == d / "default.yaml"
    monkeypatch.setenv(c.CONFIG_DIR_ENV, str(tmp_path))
    with pytest.raises(c.ConfigError, match=c.CONFIG_DIR_ENV):
        c.default_config_path()


def test_lookup_ament_then_sys_prefix(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(c.CONFIG_DIR_ENV, raising=False)
    monkeypatch.setattr(lookup, "_source_config_dir", lambda: None)
    ament = tmp_path / "ament"
    ament_dir = _fake_config_dir(ament)
    venv = tmp_path / "venv"
    venv_dir = _fake_config_dir(venv)
    monkeypatch.setattr(lookup.sys, "prefix", str(venv))
    # A prefix without the ament index marker is not used.
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path / 'other'}:{ament}")
    assert c.cases_dir() == venv_dir / "cases"
    marker = ament / "share" / "ament_index" / "resource_index" / "packages" / "drillstring_sim"
    marker.parent.mkdir(parents=True)
    marker.touch()
    assert c.default_config_path() == ament_dir / "default.yaml"
    monkeypatch.delenv("AMENT_PREFIX_PATH")
    assert c.default_config_path() == venv_dir / "default.yaml"
    monkeypatch.setattr(lookup.sys, "prefix", str(tmp_path / "empty"))
    with pytest.raises(c.ConfigError, match="cannot find the drillstring_sim configuration"):
        c.default_config_path()


# -- docs/config.md ------------------------------------------------------------------------------


def test_docs_config_md_is_up_to_date() -> None:
    committed = (REPO / "docs" / "config.md").read_text(encoding="utf-8")
    assert committed == c.schema_markdown(), (
        "docs/config.md is stale: run `make docs` "
        "(.venv/bin/python -m drillstring_sim.config --markdown > docs/config.md)"
    )


def test_docs_config_md_lists_every_key() -> None:
    doc = c.schema_markdown()
    for path in flatten(c.to_dict(c.load_config())):
        generic = re.sub(r"^string\.segments\.\d+", "string.segments.N", path)
        generic = re.sub(r"^sea\.drag_zones\.\d+", "sea.drag_zones.N", generic)
        generic = re.sub(r"^string\.materials\.\w+\.", "string.materials.NAME.", generic)
        if generic.startswith("compensator.stroke_limits_m"):
            generic = "compensator.stroke_limits_m"
        assert f"| `{generic}` |" in doc, generic


def test_check_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        check_command(
            [
                str(c.cases_dir() / "s3_3_sl10.yaml"),
                "--set",
                "numerics.dt_s=0.002",
                "--set",
                "numerics.output_period_s=0.02",
            ]
        )
        == 0
    )
    out = yaml.safe_load(capsys.readouterr().out)
    assert out["platform"]["drift"]["amplitude_m"] == 10.0 and out["numerics"]["dt_s"] == 0.002
    assert check_command(["--set", "numerics.dt_s=1"]) == 1
    assert "numerics.dt_s" in capsys.readouterr().err
