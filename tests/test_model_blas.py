"""model/blas.py: the model's set-up runs on one BLAS thread, so that a build is the same bits
whatever the caller's (or the machine's) BLAS thread count, and the caller's count is kept."""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

pytestmark = pytest.mark.timeout(300)


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_build_is_the_same_bits_on_one_or_two_blas_threads() -> None:
    from drillstring_sim import config
    from drillstring_sim.model import Simulator

    cfg = config.load_config(None, [])  # the default mesh: eigenproblems of 265-527 DOFs
    runs = []
    for threads in (2, 1):
        with threadpool_limits(limits=threads, user_api="blas"):
            sim = Simulator(cfg)
            assert set(_blas_threads()) == {threads}  # the caller's count, restored
        out = [sim.advance(None) for _ in range(3)][-1]
        runs.append((sim.damping.frequencies_hz, sim.static.d.copy(), out))
    (f2, d2, out2), (f1, d1, out1) = runs
    for direction in ("axial", "lateral", "torsion"):
        assert np.array_equal(f2[direction], f1[direction]), direction
    assert np.array_equal(d2, d1)
    assert (out2.wob_n, out2.top_torque_nm, out2.top_tension_n) == (
        out1.wob_n,
        out1.top_torque_nm,
        out1.top_tension_n,
    )
