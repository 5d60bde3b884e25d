"""The speed work of issue 11 keeps the model's results: a 20 s run of the benchmark
configuration (every effect on) compared with the trace main computed before it
(tests/data/model_reference_10m.npz, made by tests/data/make_model_reference.py at commit
9f436eb, the physics of issue 9 before the speed work; nothing of it is in the code path).

Tolerance. The kernel rewrites only change the rounding. The extrapolating predictor
(Simulator._predict) changes where Newton starts, so the accepted state of a step moves within
the Newton tolerance (numerics.newton_tolerance = 1e-8 of the largest load), not to round-off.
Over 20 s of stick-slip with wall contact this moves the outputs the validation metrics are
made of (WOB, bit speed and torque, top tension, stroke, mid-span lateral motion) by less than
1e-4 of their range, and the contact diagnostics (a maximum over ~120 contact nodes, which
jumps from node to node) by less than 1e-3 (0.1 %): the bounds this test checks. The stick /
slip sequence at the sampled times is identical.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from model_reference import FIELDS, run_reference

REFERENCE = Path(__file__).parent / "data" / "model_reference_10m.npz"
# largest |new - reference| / range of the output over the run
TOL_VALIDATION = 1e-4
TOL_CONTACT = 1e-3
CONTACT_FIELDS = ("contact_force_max_n", "hole_lateral_max_m", "wall_torque_nm")


def test_20s_run_matches_the_pre_issue_11_reference() -> None:
    ref = np.load(REFERENCE)
    assert tuple(ref["fields"]) == FIELDS
    new = run_reference()
    assert new["samples"].shape == ref["samples"].shape
    np.testing.assert_array_equal(new["stick"], ref["stick"])
    a, b = new["samples"], ref["samples"]
    dev = np.max(np.abs(a - b), axis=0) / np.ptp(b, axis=0)
    worst = {f: float(x) for f, x in zip(FIELDS, dev, strict=True)}
    print("largest deviation / range:", worst)
    for name, x in worst.items():
        tol = TOL_CONTACT if name in CONTACT_FIELDS else TOL_VALIDATION
        assert x <= tol, (name, x, tol)
    for key in ("d_final", "v_final"):
        x, y = new[key], ref[key]
        assert np.max(np.abs(x - y)) <= TOL_VALIDATION * np.max(np.abs(y)), key
