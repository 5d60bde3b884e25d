"""Tests of drillstring_sim.validation: claims-table logic, and a short real run."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import pytest

from drillstring_sim.validation import claims as v
from drillstring_sim.validation.cases import CaseRun
from drillstring_sim.validation.cli import validate_main
from drillstring_sim.validation.report import claims_table, discussion_section, write_report


def _peak(f: float, a: float, true_f: float | None = None) -> dict[str, float]:
    return {"bin_freq_hz": f, "bin_amp": a, "true_freq_hz": true_f or f, "true_amp": a}


def _metrics(
    heave_bin_n: float = 7.53e3,
    heave_true_n: float = 10.44e3,
    drift_true_n: float = 2e3,
    top_max_m: float = 1.0,
    stroke_max_m: float = 0.5,
    max_over_rotary: float = 3.8,
    bounce: int = 0,
    reverse: int = 0,
    neg_torque: int = 0,
    wob_min_n: float = 6e4,
) -> dict[str, Any]:
    """Synthetic per-case metrics in the shape compute_metrics/to_json produce."""
    return {
        "spectra": {
            "wob": {
                "peaks": [
                    _peak(0.0875, heave_bin_n, 1 / 11.2),
                    _peak(0.0125, drift_true_n),
                    _peak(0.25, 100.0),
                ],
                "components": {
                    "heave": {
                        "bin_freq_hz": 0.0875,
                        "bin_amp": heave_bin_n,
                        "true_amp": heave_true_n,
                    },
                    "drift": {
                        "bin_freq_hz": 0.0125,
                        "bin_amp": drift_true_n,
                        "true_amp": drift_true_n,
                    },
                },
            },
            "bit_speed": {
                "peaks": [_peak(0.125, 5.0), _peak(0.25, 2.0), _peak(0.0875, 1.0)],
                "components": {"heave": {"bin_freq_hz": 0.0875, "bin_amp": 1.0}},
            },
            "monitor_speed": {
                "peaks": [_peak(0.1208, 3.0), _peak(0.6625, 1.0, 0.663)],
                "components": {},
            },
        },
        "bit_speed": {"max_over_rotary": max_over_rotary, "max": 5.0 * max_over_rotary},
        "top_displacement": {"max_abs": top_max_m, "range": top_max_m},
        "stroke": {"max_abs": stroke_max_m},
        "wob": {"min": wob_min_n, "range": 2 * heave_true_n},
        "events": {
            "bounce_entries": bounce,
            "reverse_entries": reverse,
            "negative_torque_entries": neg_torque,
        },
        "stick_slip": {"frequency_hz": 0.125},
    }


def _by_id(results: list[v.ClaimResult]) -> dict[str, v.ClaimResult]:
    return {r.claim.id: r for r in results}


def test_section_3_3_claims_pass_and_fail_on_synthetic_metrics() -> None:
    good = {
        "s3_3_sl10": _metrics(drift_true_n=1e3, top_max_m=1.0, stroke_max_m=0.3),
        "s3_3_sl15": _metrics(drift_true_n=2e3, top_max_m=1.8, stroke_max_m=0.5),
        "s3_3_sl20": _metrics(drift_true_n=3.5e3, top_max_m=3.1, stroke_max_m=0.8),
    }
    res = _by_id(v.evaluate_claims(good))
    for cid in (
        "s3_3_wob_heave_bin",
        "s3_3_wob_heave_true",
        "s3_3_wob_peaks",
        "s3_3_drift_growth",
        "s3_3_top_displacement",
        "s3_3_stroke_growth",
        "s3_3_bit_speed_max",
        "s3_3_bit_speed_freq",
        "s3_3_monitor_0663",
    ):
        assert res[cid].status == "pass", (cid, res[cid].ours)
    # claims of sections whose cases were not given are "not run"
    assert res["s3_1_compensator"].status == "not run"
    assert res["s2_8_kyllingstad"].status == "not run"

    bad = copy.deepcopy(good)
    bad["s3_3_sl15"]["spectra"]["wob"]["components"]["heave"]["bin_amp"] = 5.0e3  # -34 %
    bad["s3_3_sl20"]["spectra"]["wob"]["components"]["drift"]["true_amp"] = 1.5e3  # < 2x
    bad["s3_3_sl20"]["top_displacement"]["max_abs"] = 1.5  # ratio 1.5, not 3
    bad["s3_3_sl10"]["spectra"]["monitor_speed"]["peaks"] = [_peak(0.1208, 3.0)]
    bad["s3_3_sl10"]["bit_speed"]["max_over_rotary"] = float("nan")  # undefined fails
    res_bad = _by_id(v.evaluate_claims(bad))
    for cid in (
        "s3_3_wob_heave_bin",
        "s3_3_drift_growth",
        "s3_3_top_displacement",
        "s3_3_monitor_0663",
        "s3_3_bit_speed_max",
    ):
        assert res_bad[cid].status == "fail", (cid, res_bad[cid].ours)
    assert res_bad["s3_3_wob_heave_true"].status == "pass"
    assert "5.53" not in res_bad["s3_3_wob_heave_bin"].ours
    assert "5 kN" in res_bad["s3_3_wob_heave_bin"].ours


def test_compensator_claim_and_table() -> None:
    cases = {
        "s3_1_without_compensator": _metrics(bounce=4, reverse=2, wob_min_n=0.0),
        "s3_1_with_compensator": _metrics(wob_min_n=5e4),
    }
    res = _by_id(v.evaluate_claims(cases))
    assert res["s3_1_compensator"].status == "pass"
    cases["s3_1_with_compensator"]["events"]["bounce_entries"] = 1
    res = _by_id(v.evaluate_claims(cases))
    assert res["s3_1_compensator"].status == "fail"
    table = claims_table(list(res.values()))
    lines = table.splitlines()
    assert lines[0].startswith("| claim |") and len(lines) == 2 + len(v.CLAIMS)
    assert any("s3_1_compensator" in ln and "**FAIL**" in ln for ln in lines)


def test_broken_metrics_give_error_not_crash() -> None:
    cases = {c: {"spectra": None} for c in v.S3_3}
    res = v.evaluate_claims(cases)
    assert {r.status for r in res if r.claim.cases[0] in v.S3_3} <= {"fail", "error"}


def test_every_claim_names_existing_case_files() -> None:
    """A claim's cases are case files, or the cases of the Ledong sweep (ld_trend)."""
    from drillstring_sim.config import cases_dir
    from drillstring_sim.validation import ld_trend

    stems = {p.stem for p in cases_dir().glob("*.yaml")} | set(ld_trend.case_names())
    for claim in v.CLAIMS:
        assert set(claim.cases) <= stems, (claim.id, set(claim.cases) - stems)
        assert claim.figure.startswith("Fig.")


def test_write_report_on_synthetic_records(tmp_path: Path) -> None:
    """The report writer: claims table, case table, captioned figures, per-case metrics."""
    import numpy as np

    from drillstring_sim.analysis.loader import Record
    from drillstring_sim.analysis.metrics import compute_metrics, to_json

    t = np.arange(6000) * 0.01
    n = t.size
    runs = {}
    for k, case in enumerate(v.S3_3):
        heave = 0.5 * np.sin(2 * np.pi * t / 11.2)
        drift = 15.0 + (10.0 + 5 * k) * np.sin(2 * np.pi * t / 80.0 - np.pi / 2)
        speed = 5.0 + 4.0 * np.sin(2 * np.pi * 0.125 * t)
        rec = Record(
            t_s=t,
            wob_n=80e3 + 7e3 * np.sin(2 * np.pi * t / 11.2),
            bit_speed_rad_s=speed,
            bit_torque_nm=np.full(n, 6e3),
            bit_twist_rad=-16.6 + np.cos(2 * np.pi * 0.125 * t),
            top_displacement_m=0.1 * drift,
            stroke_m=0.1 * drift + heave,
            mid_seawater_u_m=0.3 * drift,
            mid_seawater_u_speed_m_s=np.gradient(0.3 * drift, t),
            monitor_speed_rad_s=5.0 + np.sin(2 * np.pi * 0.663 * t),
            monitor_twist_rad=-8.0 + 0.2 * np.cos(2 * np.pi * 0.663 * t),
            top_tension_n=np.full(n, 8.5e5),
            top_torque_nm=np.full(n, 1e4),
            heave_m=heave,
            drift_x_m=drift,
            drift_y_m=np.zeros(n),
            rotary_speed_cmd_rad_s=np.full(n, 5.0),
            compensator_force_cmd_n=np.zeros(n),
            profile_t_s=t[::100],
            profile_z_m=np.linspace(0.0, 1200.0, 7),
            profile_u_m=np.outer(drift[::100], np.linspace(1.0, 0.0, 7)),
            profile_v_m=np.zeros((n // 100, 7)),
        )
        metrics = to_json(compute_metrics(rec, heave_period_s=11.2, drift_period_s=80.0))
        runs[case] = CaseRun(case, f"{case}.yaml", metrics, rec, 1.0, 60.0)
    runs["s3_1_with_compensator"] = CaseRun(
        "s3_1_with_compensator", "x.yaml", error="SolverError: diverged at t = 3 s"
    )
    results = write_report(
        runs, tmp_path / "validation.md", tmp_path / "validation", duration_s=60.0
    )
    md = (tmp_path / "validation.md").read_text()
    status = {r.claim.id: r.status for r in results}
    assert status["s3_3_bit_speed_freq"] == "pass"
    assert status["s3_3_monitor_0663"] == "pass"
    assert status["s3_1_compensator"] == "not run"
    assert "error: SolverError" in md
    assert "Fig. 14(g)-(i)" in md and "(validation/fig14g-i.png)" in md
    assert (tmp_path / "validation" / "fig13b-d.png").stat().st_size > 5000
    assert (tmp_path / "validation" / "metrics_s3_3_sl20.json").exists()


@pytest.mark.slow
@pytest.mark.timeout(3000)
def test_validate_short_section_3_3(tmp_path: Path) -> None:
    """A shortened §3.3 case through `validate` (coarse mesh, 20 s): machinery end to end."""
    code = validate_main(
        ["s3_3_sl10"],
        tmp_path,
        jobs=1,
        duration_s=20.0,
        overrides=["numerics.element_length_m=20"],
        log=print,
    )
    assert code == 0
    md = (tmp_path / "validation.md").read_text()
    assert "| s3_3_wob_heave_bin |" in md
    assert "Shortened run" in md
    names = {p.name for p in (tmp_path / "validation").glob("*.png")}
    assert {"fig11a.png", "fig13b-d.png", "fig14g-i.png", "fig15e-g.png"} <= names
    assert "Fig. 13(b)-(d)" in md
    assert (tmp_path / "validation" / "metrics_s3_3_sl10.json").exists()


# ---------------------------------------------------------------------------------------------
# Sensitivity study


def test_every_sensitivity_variant_builds_a_valid_config() -> None:
    from drillstring_sim.config import cases_dir, load_config
    from drillstring_sim.validation import sensitivity as s

    assert set(s.DEFAULT_BASES) == {"s3_3_sl15", "s2_8_kyllingstad"}
    for base, variants in s.SENSITIVITY_VARIANTS.items():
        path = cases_dir() / f"{base}.yaml"
        ids = [var.id for var in variants]
        assert ids[0] == "baseline" and len(set(ids)) == len(ids)
        for var in variants:
            cfg = load_config(path, s.variant_overrides(["numerics.element_length_m=50"], var))
            for o in var.overrides:  # the variant's value wins over the --set overrides
                key, _, val = o.partition("=")
                section, name = key.split(".")
                got = getattr(getattr(cfg, section), name)
                expect: Any = {"false": False, "true": True}.get(val, val)
                if isinstance(got, float):
                    expect = float(val)
                assert got == expect, (base, var.id, key, got)
            if not any(o.startswith("numerics.element_length_m") for o in var.overrides):
                assert cfg.numerics.element_length_m == 50.0
    ky = {var.id: var for var in s.SENSITIVITY_VARIANTS["s2_8_kyllingstad"]}
    assert {"wob40k", "wob160k", "rb0.108"} <= set(ky)
    tasks = s.base_tasks(list(s.DEFAULT_BASES), cases_dir(), ["numerics.element_length_m=50"])
    assert len({t.name for t in tasks}) == len(tasks) == 11 + 14
    with pytest.raises(FileNotFoundError, match="no sensitivity variants"):
        s.base_tasks(["s3_3_sl10"], cases_dir())


def _sens_rows(values: dict[str, dict[str, float]], errors: dict[str, str] | None = None) -> list:
    errors = errors or {}
    return [
        {
            "id": vid,
            "label": vid.upper(),
            "overrides": [] if vid == "baseline" else [f"numerics.dt_s={k}"],
            "values": vals,
            "elapsed_s": vals.get("wall_s", 1.0),
            "simulated_s": 10.0,
            "error": errors.get(vid),
        }
        for k, (vid, vals) in enumerate(values.items())
    ]


def test_sensitivity_table_and_spread_on_synthetic_metrics(tmp_path: Path) -> None:
    from drillstring_sim.validation import sensitivity as s

    nan = float("nan")
    base_vals = s.variant_values(_metrics(heave_bin_n=8e3, max_over_rotary=3.0), wall_s=100.0)
    assert base_vals["wob_heave_bin_kn"] == 8.0 and base_vals["max_over_rotary"] == 3.0
    assert base_vals["bit_speed_dominant_hz"] == 0.125  # 0.0875 Hz peak is smaller
    assert math.isnan(base_vals["monitor_066_amp_rad_s"])  # no record given
    assert all(math.isnan(x) for x in s.variant_values(None).values())
    low = dict(base_vals, wob_heave_bin_kn=6.0, max_over_rotary=3.3, wall_s=50.0)
    high = dict(base_vals, wob_heave_bin_kn=9.0, max_over_rotary=nan, wall_s=400.0)
    broken = dict(base_vals, wob_heave_bin_kn=100.0)
    rows = _sens_rows(
        {"baseline": base_vals, "dta": low, "dtb": high, "dtc": broken},
        errors={"dtc": "SolverError: diverged"},
    )
    # -25 % beats +12.5 %; the failed variant is ignored; NaN values are skipped
    d, label, n = s.spread(rows, "wob_heave_bin_kn")
    assert d == pytest.approx(-0.25) and label == "DTA" and n == 2
    d, label, n = s.spread(rows, "max_over_rotary")
    assert d == pytest.approx(0.1) and label == "DTA" and n == 1
    assert s.spread(rows, "wall_s")[:2] == (pytest.approx(3.0), "DTB")

    table = s.sensitivity_table(rows).splitlines()
    assert len(table) == 2 + len(rows)
    assert table[0].count("|") == len(s.COLUMNS) + 4
    assert "| BASELINE | - | 8 |" in table[2]
    assert "`numerics.dt_s=1`" in table[3] and "| 6 |" in table[3]
    assert "error: SolverError" in table[5]
    para = s.spread_paragraph(rows)
    assert "WOB heave bin (kN): baseline 8, largest deviation -25.0 % (DTA, over 2" in para
    assert "+300.0 % (DTB" in para
    assert "monitor 0.66 Hz amp (rad/s): undefined in the baseline" in para
    failed = _sens_rows({"baseline": base_vals, "dta": low}, errors={"baseline": "boom"})
    assert "baseline run failed" in s.spread_paragraph(failed)
    assert math.isnan(s.spread(failed, "wob_heave_bin_kn")[0])

    res = [
        {
            "case": "s3_3_sl15",
            "duration_s": 10.0,
            "record_length_s": 240.0,
            "overrides": ["numerics.element_length_m=50"],
            "chosen": {"numerics.dt_s": 0.001, "damping.coupling_damping": True},
            "rows": rows,
        }
    ]
    section = s.sensitivity_section(res, "drillstring-sim validate --sensitivity", "today")
    assert section.startswith(s.SECTION_BEGIN) and section.endswith(s.SECTION_END)
    assert "### s3_3_sl15: 10 s, `numerics.element_length_m=50`" in section
    assert "**Shortened run**" in section
    assert "| `numerics.dt_s` | time step |" in section and "s3_3_sl15: 0.001" in section
    assert "s3_3_sl15: true" in section  # coupling damping chosen value
    assert "`bit_rock.wob_static_n`" not in section  # not varied for this base

    # saved results round-trip (NaN <-> null) and rebuild the section
    s.save_results(tmp_path / s.RESULTS_FILE, res, "cmd")
    loaded = s.load_results(tmp_path / s.RESULTS_FILE)
    assert loaded is not None and loaded["command"] == "cmd"
    assert math.isnan(loaded["bases"][0]["rows"][2]["values"]["max_over_rotary"])
    again = s.section_from_saved(tmp_path / s.RESULTS_FILE)
    assert again is not None and "From an earlier" in again
    assert s.sensitivity_table(loaded["bases"][0]["rows"]) == s.sensitivity_table(rows)
    assert s.section_from_saved(tmp_path / "missing.json") is None

    # the section is replaced in place between its markers, or appended
    md = "# Title\n\nclaims\n\n" + section + "\n\n## Figures\n"
    new = s.replace_section(md, s.SECTION_BEGIN + "\nNEW\n" + s.SECTION_END)
    assert new == "# Title\n\nclaims\n\n" + s.SECTION_BEGIN + "\nNEW\n" + s.SECTION_END + (
        "\n\n## Figures\n"
    )
    assert s.replace_section("# T\n", "X").endswith("# T\n\nX\n")


def test_band_component_finds_the_monitor_line() -> None:
    import numpy as np

    from drillstring_sim.validation import sensitivity as s

    t = np.arange(24000) * 0.01
    x = 5.0 + 2.0 * np.sin(2 * np.pi * 0.125 * t) + 0.3 * np.sin(2 * np.pi * 0.663 * t)
    c = s.band_component(x, 0.01)
    assert c["freq_hz"] == pytest.approx(0.663, abs=1e-3)
    assert c["amp"] == pytest.approx(0.3, rel=0.02)
    short = s.band_component(x[:500], 0.01)  # 5 s: bins at 0.6 and 0.8 Hz
    assert math.isfinite(short["amp"])
    assert math.isnan(s.band_component(x[:400], 0.01)["amp"])  # 4 s: bins 0.5, 0.75 Hz


@pytest.mark.slow
@pytest.mark.timeout(3000)
def test_validate_sensitivity_two_variants(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Two variants of s3_3_sl15 through `validate --cases none --sensitivity`, 4 s, 50 m mesh."""
    from drillstring_sim.validation import sensitivity as s

    variants = (
        s.COMMON_VARIANTS[0],
        s.Variant("vd1e-2", "V_d = 1e-2", s.COMMON_VARIANTS[4].overrides),
    )
    monkeypatch.setitem(s.SENSITIVITY_VARIANTS, "s3_3_sl15", variants)
    (tmp_path / "validation.md").write_text("# Validation\n\nclaims stay\n")
    code = validate_main(
        ["none"],
        tmp_path,
        jobs=1,
        duration_s=None,
        overrides=["numerics.element_length_m=20"],
        log=print,
        sensitivity=True,
        sensitivity_cases=["s3_3_sl15"],
        sensitivity_duration_s=4.0,
    )
    assert code == 0
    md = (tmp_path / "validation.md").read_text()
    assert "claims stay" in md and "## Sensitivity" in md
    assert (
        "| baseline (case file) | - |" in md and "`bit_rock.stick_velocity_rad_s=1.0e-3`" not in md
    )
    assert "| V_d = 1e-2 | `bit_rock.stick_velocity_rad_s=1.0e-2` |" in md
    data = s.load_results(tmp_path / "validation" / s.RESULTS_FILE)
    assert data is not None
    rows = data["bases"][0]["rows"]
    assert [r["id"] for r in rows] == ["baseline", "vd1e-2"]
    for r in rows:
        assert r["error"] is None and r["simulated_s"] == pytest.approx(4.0)
        assert 0.0 < r["values"]["wall_s"] and math.isfinite(r["values"]["max_over_rotary"])
        assert math.isfinite(r["values"]["wob_heave_bin_kn"])
    assert data["bases"][0]["chosen"] == {"bit_rock.stick_velocity_rad_s": 1e-6}


def test_every_failed_claim_is_explained_in_the_report() -> None:
    """A failed claim shows its explanation; one without an explanation is flagged."""
    by_id = {c.id: c for c in v.CLAIMS}
    assert set(v.DISCUSSION) <= set(by_id)
    results = [
        v.ClaimResult(by_id["s2_8_kyllingstad"], "x", "fail"),
        v.ClaimResult(by_id["s3_3_wob_heave_bin"], "x", "fail"),
        v.ClaimResult(by_id["s3_1_compensator"], "x", "pass"),
    ]
    text = discussion_section(results)
    assert "## Where we differ" in text
    assert v.DISCUSSION["s2_8_kyllingstad"] in text
    assert "s3_3_wob_heave_bin" in text and "not yet explained" in text
    assert "s3_1_compensator" not in text
    assert discussion_section(results[2:]) == ""


# ---------------------------------------------------------------------------------------------
# Section 2.8 (2): the Ledong wells' trend (claim s2_8_ld_trend)


def _ld_metrics(sign: float) -> dict[str, dict[str, Any]]:
    """Synthetic metrics of the 48 Ledong cases: the stick time falls (sign -1) or rises with
    the ROP; the ROP grows with the WOB and the rotary speed as the cutting law's would."""
    from drillstring_sim.validation import ld_trend

    out = {}
    values = ld_trend.case_values()
    for name in ld_trend.case_names():
        v_ = values[name]
        rop = v_["top_drive.rotary_speed_rad_s"] * v_["bit_rock.wob_static_n"] * 1e-8
        stick = 20.0 + sign * 1e3 * rop
        out[name] = {
            "drilling": {"rop_mean_m_s": rop},
            "wob": {"mean": v_["bit_rock.wob_static_n"]},
            "stick_slip": {
                "stick_total_s": stick,
                "slip_total_s": 40.0 - stick,
                "stick_time_s": None,
                "slip_time_s": None,
            },
        }
    return out


def test_ld_trend_claim_is_the_sign_of_the_rank_correlations(tmp_path: Path) -> None:
    from drillstring_sim.validation import ld_trend

    assert len(ld_trend.case_names()) == len(ld_trend.case_tasks()) == 48
    tasks = ld_trend.case_tasks(["numerics.element_length_m=50"], 2.0)
    assert tasks[0].overrides[-1] == "numerics.element_length_m=50"
    assert tasks[0].duration_s == 2.0 and tasks[0].path.endswith("s2_8_ld_wells.yaml")
    good = _by_id(v.evaluate_claims(_ld_metrics(-1.0)))["s2_8_ld_trend"]
    assert good.status == "pass" and "stick time -1.00" in good.ours, good.ours
    bad = _by_id(v.evaluate_claims(_ld_metrics(+1.0)))["s2_8_ld_trend"]
    assert bad.status == "fail" and "slip time -1.00" in bad.ours
    # one case short: not run, and the table says so in a few words
    partial = _ld_metrics(-1.0)
    partial.pop("ld_wells_07")
    short = _by_id(v.evaluate_claims(partial))["s2_8_ld_trend"]
    assert short.status == "not run" and short.ours == "missing ld_wells_07"
    # the explanation is computed from the run's own metrics
    text = discussion_section([bad], _ld_metrics(+1.0))
    assert "s2_8_ld_trend" in text and "rho +1.00" in text and "at 30 kN" in text
    path = ld_trend.plot_trend(_ld_metrics(+1.0), tmp_path / "fig8.png")
    assert path is not None and path.stat().st_size > 5000


@pytest.mark.slow
@pytest.mark.timeout(3000)
def test_validate_runs_the_ld_wells_sweep(tmp_path: Path) -> None:
    """`validate --cases ld_wells`: the 48 Ledong cases as validate tasks (20 m, 3 s). The
    statics of some wells does not converge on coarser meshes: 24, 28, 32 and 39 on 200 m
    elements, 39 on 100 m, 27, 31, 35, 36 and 40 on 50 m; on 20 m all 48 do."""
    code = validate_main(
        ["ld_wells"],
        tmp_path,
        jobs=2,
        duration_s=3.0,
        overrides=["numerics.element_length_m=20"],
        log=print,
    )
    assert code == 0
    md = (tmp_path / "validation.md").read_text()
    assert "| s2_8_ld_trend |" in md and "ld_wells_00..47 (48 cases" in md
    assert (tmp_path / "validation" / "fig8_ld_wells_trend.png").is_file()
    assert (tmp_path / "validation" / "metrics_ld_wells.json").is_file()
    assert not list((tmp_path / "validation").glob("metrics_ld_wells_*.json"))
