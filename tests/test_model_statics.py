"""Statics of the model (eq 46) against the independent numbers of ORACLES.md, section Statics.

The oracle numbers are closed forms for the Table 4 string (pipe 0-2500 m, collar 2500-2650 m,
seawater inside and outside) with no current, no platform offset and no waves. The model's
static state is computed here with the project's Simulator/solve_static and compared.

The oracle displacements are linear-elastic (N = EA w'). The nonlinear (two_way) model carries
the eq 25 term xi EA/2 w'^3 and the quartic term of the same Green strain (docs/model.md
item 1), i.e. N = EA (w' + 3/2 w'^2 + 1/2 w'^3), which shortens the string by
O(strain) ~ 0.13 %: the oracle tolerance (0.1 %) is tested on the linear model, and the
nonlinear model is tested against the closed form of its own constitutive law.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from drillstring_sim.config import load_config, load_config_dict, to_dict
from drillstring_sim.model import Simulator
from drillstring_sim.model.banded import band_to_dense, scatter_element_matrices
from drillstring_sim.model.mesh import DOF_PER_NODE, W

pytestmark = pytest.mark.timeout(120)

QUIET = [
    "sea.current.enabled=false",
    "platform.drift.mean_m=0",
    "platform.drift.amplitude_m=0",
    "sea.waves.enabled=false",
    "platform.heave.amplitude_m=0",
]


def _sim(*overrides: str) -> Simulator:
    return Simulator(load_config(None, QUIET + list(overrides)))


@pytest.fixture(scope="module")
def on_bottom_linear() -> Simulator:
    return _sim("numerics.coupling=linear")


@pytest.fixture(scope="module")
def hanging_linear() -> Simulator:
    return _sim("numerics.coupling=linear", "bit_rock.wob_static_n=0")


@pytest.fixture(scope="module")
def on_bottom_two_way() -> Simulator:
    return _sim("numerics.coupling=two_way")


def _axial_force(sim: Simulator) -> tuple[np.ndarray, np.ndarray]:
    """Element axial force from the static state: dV/dw' = EA a (+ EA (3/2 a^2 + 1/2 a^3) if
    nonlinear), at the element midpoints (exact there for linear elements under a uniform
    load)."""
    sys_ = sim.system
    z = sys_.mesh.node_z_m
    w = sim.static.d[W::DOF_PER_NODE]
    a = np.diff(w) / np.diff(z)
    ea = sys_.elem[:, 1]
    xi = sys_.flags[0]
    force = ea * a + xi * ea * (1.5 * a * a + 0.5 * a**3)
    return 0.5 * (z[1:] + z[:-1]), force


def test_buoyed_weight_per_length(on_bottom_linear: Simulator) -> None:
    sys_ = on_bottom_linear.system
    seg = sys_.mesh.elem_segment
    q = sys_.buoyed_weight_n_m
    # ORACLES.md Statics: 227.96 / 2442.65 N/m ("exact": to the printed digits).
    assert np.allclose(q[seg == 0], 227.96, atol=0.006)
    assert np.allclose(q[seg == 1], 2442.65, atol=0.006)


@pytest.mark.parametrize("fixture", ["on_bottom_linear", "on_bottom_two_way"])
def test_hook_load_80kn(fixture: str, request: pytest.FixtureRequest) -> None:
    sim = request.getfixturevalue(fixture)
    # ORACLES.md Statics: F_T0 = 856.29 kN within 0.1 % (statically determinate: any law).
    assert sim.static.hook_load_n == pytest.approx(856.29e3, rel=1e-3)
    assert sim.info.hook_load_static_n == pytest.approx(856.29e3, rel=1e-3)


@pytest.mark.parametrize("fixture", ["on_bottom_linear", "on_bottom_two_way"])
def test_mudline_tension(fixture: str, request: pytest.FixtureRequest) -> None:
    zm, force = _axial_force(request.getfixturevalue(fixture))
    # ORACLES.md Statics: tension at z = 1200 m is 582.74 kN within 0.2 %.
    assert np.interp(1200.0, zm, force) == pytest.approx(582.74e3, rel=2e-3)


@pytest.mark.parametrize("fixture", ["on_bottom_linear", "on_bottom_two_way"])
def test_neutral_point(fixture: str, request: pytest.FixtureRequest) -> None:
    sim = request.getfixturevalue(fixture)
    zm, force = _axial_force(sim)
    assert force[-1] < 0.0 < force[0]  # compression at the bit, tension at the top
    k = int(np.nonzero(force < 0.0)[0][0])  # first compressed element from the top
    z0 = zm[k - 1] + (zm[k] - zm[k - 1]) * force[k - 1] / (force[k - 1] - force[k])
    above_bit = sim.system.mesh.node_z_m[-1] - z0
    # ORACLES.md Statics: neutral point 32.75 m above the bit within 0.5 %.
    assert above_bit == pytest.approx(32.75, rel=5e-3)


def test_bit_displacement_on_bottom(on_bottom_linear: Simulator) -> None:
    # ORACLES.md Statics: 1.9997 m within 0.1 % (top held, on bottom at 80 kN).
    assert on_bottom_linear.static.bit_position_m == pytest.approx(1.9997, rel=1e-3)
    assert on_bottom_linear.info.bit_position_static_m == pytest.approx(1.9997, rel=1e-3)


def test_bit_displacement_hanging_free(hanging_linear: Simulator) -> None:
    # ORACLES.md Statics: 2.2810 m within 0.1 % (hanging free, no WOB).
    assert hanging_linear.static.bit_position_m == pytest.approx(2.2810, rel=1e-3)
    assert hanging_linear.static.hook_load_n == pytest.approx(856.29e3 + 80e3, rel=1e-3)


def test_bit_displacement_two_way_matches_its_constitutive_law(
    on_bottom_two_way: Simulator,
) -> None:
    """The nonlinear model's stretch: the element force is statically determinate (hook load
    minus the buoyed weight above), so a + 3/2 a^2 + 1/2 a^3 = N/EA gives the exact stretch of
    the corrected eq 25 energy; and it stays within 0.3 % of the linear oracle 1.9997 m."""
    sim = on_bottom_two_way
    sys_ = sim.system
    ll = sys_.mesh.elem_length_m
    q = sys_.buoyed_weight_n_m
    ea = sys_.elem[:, 1]
    top_force = 856.29e3  # ORACLES.md hook load
    above = np.concatenate([[0.0], np.cumsum(q * ll)])
    n_mid = top_force - 0.5 * (above[:-1] + above[1:])  # element midpoint force
    eps = n_mid / ea
    a = (-1.0 + np.sqrt(1.0 + 6.0 * eps)) / 3.0  # the root without the a^3 term
    for _ in range(2):  # Newton on the cubic from there (a^3 ~ 1e-9: converged at once)
        a -= (a + 1.5 * a * a + 0.5 * a**3 - eps) / (1.0 + 3.0 * a + 1.5 * a * a)
    expected = float(np.sum(a * ll))
    assert sim.static.bit_position_m == pytest.approx(expected, rel=2e-4)
    assert sim.static.bit_position_m == pytest.approx(1.9997, rel=3e-3)


def test_uniform_rod_in_air() -> None:
    """A 2500 m steel rod hanging in air: tip stretch rho g L^2 / (2 E). The config does not
    allow zero fluid densities, so the validated config is copied with the fluids set to 0."""
    cfg = load_config(
        None,
        [
            *QUIET,
            "numerics.coupling=linear",
            "bit_rock.wob_static_n=0",
            "numerics.element_length_m=50",
        ],
    )
    raw = to_dict(cfg)
    raw["string"]["segments"] = raw["string"]["segments"][:1]
    cfg = load_config_dict(raw)
    cfg = dataclasses.replace(
        cfg,
        fluids=dataclasses.replace(
            cfg.fluids,
            seawater_density_kg_m3=0.0,
            internal_density_kg_m3=0.0,
            annulus_density_kg_m3=0.0,
        ),
    )
    sim = Simulator(cfg)
    # ORACLES.md Statics: 1.14596 m, 1e-6 relative (rho g L^2 / (2E) = 1.1459598 m).
    assert sim.static.bit_position_m == pytest.approx(1.14596, rel=1e-6)
    assert sim.static.bit_position_m == pytest.approx(
        7850.0 * 9.81 * 2500.0**2 / (2.0 * 2.1e11), rel=1e-6
    )


def test_series_stiffness_from_two_static_solves(
    on_bottom_linear: Simulator, hanging_linear: Simulator
) -> None:
    """String compliance from the bit displacement under two WOB values (top held); the rock
    spring and the compensator gas spring in series."""
    dw = hanging_linear.static.bit_position_m - on_bottom_linear.static.bit_position_m
    compliance = dw / 80e3
    k_rock = on_bottom_linear.cfg.bit_rock.rock_stiffness_n_m
    k_gas = on_bottom_linear.info.compensator_stiffness_n_m
    k_sr = 1.0 / (compliance + 1.0 / k_rock)
    k_all = 1.0 / (compliance + 1.0 / k_rock + 1.0 / k_gas)
    # ORACLES.md Statics: 280 417 / 19 878 N/m within 0.2 %.
    assert k_sr == pytest.approx(280417.0, rel=2e-3)
    assert k_all == pytest.approx(19878.0, rel=2e-3)


def test_series_stiffness_from_axial_matrix(on_bottom_linear: Simulator) -> None:
    """Unit force at the free top, bit on the rock spring: the top displacement is the
    compliance of string + rock; add the compensator in series."""
    sys_ = on_bottom_linear.system
    n = sys_.n_dofs
    k = band_to_dense(scatter_element_matrices(sys_.directional.k_axial, n))
    k[sys_.bit_w, sys_.bit_w] += on_bottom_linear.cfg.bit_rock.rock_stiffness_n_m
    dofs = np.arange(W, n, DOF_PER_NODE)
    kw = k[np.ix_(dofs, dofs)]
    rhs = np.zeros(dofs.size)
    rhs[0] = 1.0  # top node
    x = np.linalg.solve(kw, rhs)
    k_sr = 1.0 / x[0]
    k_all = 1.0 / (x[0] + 1.0 / sys_.k_gas_n_m)
    assert sys_.k_gas_n_m == pytest.approx(21394.0, rel=1e-4)  # MODEL_NOTES.md §6
    # ORACLES.md Statics: 280 417 / 19 878 N/m within 0.2 %.
    assert k_sr == pytest.approx(280417.0, rel=2e-3)
    assert k_all == pytest.approx(19878.0, rel=2e-3)
    assert math.isfinite(k_all)
