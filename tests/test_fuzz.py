"""The fuzz suite of issue 25 (drillstring_sim/validation/fuzz.py, ``drillstring-sim fuzz``).

Default suite: the generator is seeded and reproducible, spreads over the documented ranges at
1-100 Hz, restricting one choice leaves the others alone; one short sequence runs through the
stepping API; a failure is reported with its seed and its physical words.

Slow suite: the 20 sequences of 120 s of ``fuzz.suite_specs`` (``drillstring-sim fuzz
--suite``) over the shipped cases, meshes and the compensator on and off, among them the four
that ended the run before issue 25's mends (seeds 13, 15, 19, 24, pinned to the case and 20 m
mesh they were drawn with): none fails.
"""

from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest

from drillstring_sim.config import load_config
from drillstring_sim.validation import fuzz

pytestmark = pytest.mark.timeout(600)


def _values(spec: fuzz.FuzzSpec, n: int) -> dict[str, np.ndarray]:
    cfg = spec.load_config()
    rows = list(itertools.islice(fuzz.input_sequence(spec, cfg), n))
    return {name: np.array([r[name] for r in rows]) for name in rows[0]}


def test_a_seed_is_the_same_sequence_every_time() -> None:
    a, b = fuzz.draw_spec(7), fuzz.draw_spec(7)
    assert a == b
    va, vb = _values(a, 3000), _values(b, 3000)
    assert va.keys() == vb.keys()
    for name in va:
        assert np.array_equal(va[name], vb[name]), name
    other = _values(fuzz.draw_spec(8), 3000)
    assert any(not np.array_equal(va[k], other[k]) for k in va.keys() & other.keys())


def test_restricting_one_choice_leaves_the_others() -> None:
    for seed in range(12):
        full = fuzz.draw_spec(seed)
        coarse = fuzz.draw_spec(seed, meshes=(50.0,))
        assert coarse.element_length_m == 50.0
        assert (coarse.case, coarse.compensator, coarse.walks) == (
            full.case,
            full.compensator,
            full.walks,
        )
        on = fuzz.draw_spec(seed, compensator=True)
        assert on.compensator and (on.case, on.walks) == (full.case, full.walks)


def test_the_draws_cover_cases_meshes_and_the_compensator() -> None:
    specs = [fuzz.draw_spec(s) for s in range(60)]
    assert {s.element_length_m for s in specs} == set(fuzz.MESHES_M)
    assert {s.compensator for s in specs} == {True, False}
    cases = {s.case for s in specs}
    assert len(cases) > 15 and any(c.startswith("scenarios/") for c in cases)
    assert set(fuzz.shipped_cases()) >= cases
    driven = [w.name for s in specs for w in s.walks]
    assert set(driven) == set(fuzz.INPUT_FIELDS)


def test_inputs_stay_in_the_documented_ranges_and_are_published_at_1_to_100_hz() -> None:
    """Every value within the config's ``inputs`` ranges (as the ROS boundary checks them);
    the held value changes at most every output period (100 Hz) and, while a walk is not
    holding, at least once a second."""
    cfg = load_config(None)
    ranges = fuzz.input_ranges(cfg)
    assert ranges["heave_m"] == (-3.0, 3.0) and ranges["drift_x_m"] == (-120.0, 120.0)
    assert ranges["rotary_speed_rad_s"] == (0.0, 25.0)
    assert ranges["compensator_force_n"] == (-5e5, 5e5)
    assert ranges["block_velocity_m_s"] == (-1.0, 1.0)  # drawworks.speed_limit_m_s
    spread: dict[str, list[float]] = {}
    for seed in range(8):
        # the default case (no drawworks) and a drilling scenario (drawworks on)
        case = "default" if seed % 2 else "scenarios/drill_stand"
        spec = fuzz.draw_spec(seed, cases=[case])
        vals = _values(spec, 12000)
        for name, x in vals.items():
            lo, hi = ranges[name]
            assert np.all((x >= lo) & (x <= hi)), (seed, name)
            spread.setdefault(name, []).append(float(np.ptp(x)))
            changes = np.nonzero(np.diff(x))[0]
            assert changes.size > 20, (seed, name)  # a walk that publishes
    assert set(spread) == set(fuzz.INPUT_FIELDS)
    for name, s in spread.items():
        lo, hi = ranges[name]
        assert max(s) > 0.3 * (hi - lo), name  # the walks reach across the range


def test_the_block_command_is_driven_only_where_the_drawworks_is_on() -> None:
    """The drawworks command (issue 19) is a walk of its own: drawn for every seed, driven
    only where the sequence's config has the drawworks on, so that the other walks are the
    same with it or without it."""
    name = fuzz.DRAWWORKS_INPUT
    on_seen = 0
    for seed in range(12):
        off = fuzz.draw_spec(seed, cases=["default"])
        on = fuzz.draw_spec(seed, cases=["default"], overrides=["drawworks.enabled=true"])
        assert name not in {w.name for w in off.walks}
        assert [w for w in on.walks if w.name != name] == list(off.walks)
        on_seen += name in {w.name for w in on.walks}
        if name in {w.name for w in on.walks}:
            cfg = on.load_config()
            x = _values(on, 3000)[name]
            assert np.all(np.abs(x) <= cfg.drawworks.speed_limit_m_s)
            # the run takes them: the applied block command follows the walk
            short = fuzz.draw_spec(
                seed,
                cases=["default"],
                meshes=(50.0,),
                duration_s=2.0,
                overrides=["drawworks.enabled=true"],
            )
            seen = []
            res = fuzz.run_sequence(short, on_output=seen.append)
            assert res.ok, res.line()
            cmd = np.array([o.block_velocity_cmd_m_s for o in seen])
            assert np.ptp(cmd) > 0.0 and np.all(np.abs(cmd) <= 1.0)
            break
    assert on_seen == 1


def test_a_short_sequence_runs_through_the_stepping_api() -> None:
    spec = fuzz.draw_spec(3, meshes=(50.0,), duration_s=3.0)
    seen = []
    res = fuzz.run_sequence(spec, on_output=seen.append)
    assert res.ok, res.line()
    assert res.t_end_s == pytest.approx(3.0) and len(seen) == 300
    assert res.wob_max_n > 0.0 and res.top_tension_max_n > 0.0
    applied = {w.name for w in spec.walks}
    assert "heave_m" in applied
    # the node's path: the applied heave follows the walk's samples (slew-limited)
    heave = np.array([o.heave_m for o in seen])
    assert np.ptp(heave) > 0.0 and res.last_inputs.keys() == applied
    assert res.line().startswith(f"seed 3: {spec.case}, 50 m elements")


def test_a_failure_is_reported_with_its_seed_and_physical_words(tmp_path, capsys) -> None:
    """Newton bounded to one correction, to an unreachable tolerance: the sequence fails, the
    command names its seed and exits 1; the result holds the model's physical words."""
    bad = [
        "numerics.max_newton_iterations=1",
        "numerics.newton_tolerance=1e-16",
        "numerics.max_step_subdivision_levels=0",
    ]
    spec = fuzz.draw_spec(5, meshes=(50.0,), duration_s=0.2, overrides=bad)
    res = fuzz.run_sequence(spec)
    assert not res.ok and res.error_type == "SolverError"
    assert res.error.startswith("no monitored quantity near its limit")
    assert "FAILED at t = 0.001 s" in res.line()
    args = [sys.executable, "-m", "drillstring_sim.cli", "fuzz", "--seeds", "5", "--mesh", "50"]
    args += ["--duration", "0.2", "--json", str(tmp_path / "r.json")]
    for o in bad:
        args += ["--set", o]
    run = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "1 sequences of 0.2 s, 1 failed (seeds 5)" in run.stdout
    assert (tmp_path / "r.json").is_file()
    assert fuzz.main(["--list", "--seeds", "0-2"]) == 0
    assert capsys.readouterr().out.count("seed ") == 3


def test_the_suite_pins_the_former_failures_and_covers_the_inputs() -> None:
    specs = fuzz.suite_specs()
    assert len(specs) == 20 and len({s.seed for s in specs}) == 20
    for sp, (seed, case, mesh) in zip(specs, fuzz.FORMER_FAILURES, strict=False):
        assert (sp.seed, sp.case, sp.element_length_m) == (seed, case, mesh)
        assert sp.walks == fuzz.draw_spec(seed, cases=["default"]).walks  # its seed's walks
    assert {s.compensator for s in specs} == {True, False}
    assert {s.element_length_m for s in specs} == {10.0, 20.0, 50.0}
    driven = {w.name for s in specs for w in s.walks}
    assert driven == set(fuzz.INPUT_FIELDS)  # the drawworks command among them


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_twenty_sequences_of_120_s_never_fail() -> None:
    specs = fuzz.suite_specs()
    lines: list[str] = []
    results = fuzz.run_campaign(specs, jobs=2, log=lines.append)
    failed = [r.line() for r in results if not r.ok]
    assert not failed, "\n".join(failed)
    assert len(results) == 20 and all(r.t_end_s == pytest.approx(120.0) for r in results)
    assert {s.compensator for s in specs} == {True, False}
