"""Tests of drillstring_sim.analysis.validate: claims-table logic, and a short real run."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest

from drillstring_sim.analysis import validate as v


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
    table = v.claims_table(list(res.values()))
    lines = table.splitlines()
    assert lines[0].startswith("| claim |") and len(lines) == 2 + len(v.CLAIMS)
    assert any("s3_1_compensator" in ln and "**FAIL**" in ln for ln in lines)


def test_broken_metrics_give_error_not_crash() -> None:
    cases = {c: {"spectra": None} for c in v.S3_3}
    res = v.evaluate_claims(cases)
    assert {r.status for r in res if r.claim.cases[0] in v.S3_3} <= {"fail", "error"}


def test_every_claim_names_existing_case_files() -> None:
    from drillstring_sim.config import cases_dir

    stems = {p.stem for p in cases_dir().glob("*.yaml")}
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
        runs[case] = v.CaseRun(case, f"{case}.yaml", metrics, rec, 1.0, 60.0)
    runs["s3_1_with_compensator"] = v.CaseRun(
        "s3_1_with_compensator", "x.yaml", error="SolverError: diverged at t = 3 s"
    )
    results = v.write_report(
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
    code = v.validate_main(
        ["s3_3_sl10"],
        tmp_path,
        jobs=1,
        duration_s=20.0,
        overrides=["numerics.element_length_m=50"],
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
