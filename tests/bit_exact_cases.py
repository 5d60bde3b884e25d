"""The cases of the bit-for-bit check of issue 19 (shared by tests/data/make_bit_exact.py and
tests/test_bit_exact.py): with the rock fixed (``bit_rock.penetration.model: none``) and the
paper's fixed top (``drawworks.enabled: false``) the model computes what it computed before
drilling was added (commit a895541), to the bit.

Short runs on the coarse mesh, over what a period can meet: the embedded heave, drift, current
and waves with the compensator (stick-slip from the paper's start); a rigid top; the PI top
drive from steady rotation; one step per period; controller inputs (rotary-speed and
compensator-force steps through the input reconstruction).
"""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np

BASE = ("numerics.element_length_m=50",)
CASES: dict[str, tuple[str, ...]] = {
    "default": (),
    "rigid_top": ("compensator.enabled=false",),
    "pi_steady_rotation": ("top_drive.mode=pi", "numerics.initial_state=steady_rotation"),
    "one_step_periods": ("numerics.output_period_s=0.001",),
    "controller_inputs": (),
}
DURATION_S = 1.5
DURATION_ONE_STEP_S = 0.4  # 400 periods


def _inputs(case: str, k: int, n: int, step_inputs: Any) -> Any:
    if case != "controller_inputs" or k < n // 10:
        return None
    speed = 2.0 if k < n // 2 else 9.0
    return step_inputs(rotary_speed_rad_s=speed, compensator_force_n=0.0 if k < n // 2 else 2e4)


def run_case(package: str, case: str, extra: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Every scalar output of every period of ``case`` as computed by the package named
    ``package`` (this one, or another checkout imported by bench_compare.import_other)."""
    config = importlib.import_module(f"{package}.config")
    model = importlib.import_module(f"{package}.model")
    sim = model.Simulator(config.load_config(None, [*BASE, *CASES[case], *extra]))
    n = round(
        (DURATION_ONE_STEP_S if case == "one_step_periods" else DURATION_S) / sim.output_period_s
    )
    rows: list[dict[str, float]] = []
    for k in range(n):
        out = sim.advance(_inputs(case, k, n, model.StepInputs))
        rows.append({a: float(v) for a, v in vars(out).items() if isinstance(v, (int, float))})
    names = list(rows[0])
    return {"fields": np.array(names), "values": np.array([[r[f] for f in names] for r in rows])}
