"""Axial and torsional natural frequencies (linear, pre-stress ignored) against ORACLES.md.

damping.axial_frequencies_hz / torsional_frequencies_hz on the project's mesh and matrices
(build_system), with the oracle's boundary conditions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillstring_sim.config import load_config, load_config_dict, to_dict
from drillstring_sim.model import damping
from drillstring_sim.model.system import StringSystem, build_system

pytestmark = pytest.mark.timeout(60)


@pytest.fixture(scope="module")
def table4() -> StringSystem:
    sys_ = build_system(load_config(None, ["numerics.element_length_m=10"]))
    assert np.max(sys_.mesh.elem_length_m) <= 10.0 + 1e-9
    return sys_


def test_axial_compensator_and_rock(table4: StringSystem) -> None:
    k_rock = table4.cfg.bit_rock.rock_stiffness_n_m
    assert table4.k_gas_n_m == pytest.approx(21394.0, rel=1e-4)
    assert k_rock == 2e7
    f = damping.axial_frequencies_hz(
        table4, 3, top="spring", bit="rock", k_top_n_m=table4.k_gas_n_m, k_bit_n_m=k_rock
    )
    # ORACLES.md Axial: 0.52210, 1.51906, 2.47925 Hz within 0.2 % (<= 10 m elements).
    assert f == pytest.approx([0.52210, 1.51906, 2.47925], rel=2e-3)


def test_axial_top_fixed_bit_free(table4: StringSystem) -> None:
    f = damping.axial_frequencies_hz(table4, 3, top="fixed", bit="free")
    # ORACLES.md Axial: 0.32902, 1.16860, 2.14231 Hz within 0.2 %.
    assert f == pytest.approx([0.32902, 1.16860, 2.14231], rel=2e-3)


def test_axial_uniform_pipe_fixed_free() -> None:
    cfg = load_config(None, ["numerics.element_length_m=25"])
    raw = to_dict(cfg)
    raw["string"]["segments"] = raw["string"]["segments"][:1]  # 2500 m of drill pipe
    sys_ = build_system(load_config_dict(raw))
    f = damping.axial_frequencies_hz(sys_, 2, top="fixed", bit="free")
    # ORACLES.md Axial: c / 4L = 0.51722 Hz within 0.1 %.
    assert f[0] == pytest.approx(0.51722, rel=1e-3)
    assert f[0] == pytest.approx(math.sqrt(2.1e11 / 7850.0) / (4.0 * 2500.0), rel=1e-3)
    assert f[1] == pytest.approx(3.0 * f[0], rel=1e-3)  # fixed-free: odd multiples


def test_torsional_bit_free(table4: StringSystem) -> None:
    f = damping.torsional_frequencies_hz(table4, 2, bit="free")
    # ORACLES.md Torsional: 0.1562, 0.6807 Hz within 0.3 %.
    assert f == pytest.approx([0.1562, 0.6807], rel=3e-3)


def test_torsional_bit_stuck(table4: StringSystem) -> None:
    f = damping.torsional_frequencies_hz(table4, 1, bit="stuck")
    # ORACLES.md Torsional: 0.6351 Hz within 0.3 %.
    assert f[0] == pytest.approx(0.6351, rel=3e-3)


def test_rayleigh_coefficients() -> None:
    """Eq 35: the fitted damping ratio is xi0 at both fitting frequencies."""
    r = damping.rayleigh(0.03, 2.0, 20.0)
    for om in (2.0, 20.0):
        assert 0.5 * (r.alpha_1_s / om + r.beta_s * om) == pytest.approx(0.03, rel=1e-12)
