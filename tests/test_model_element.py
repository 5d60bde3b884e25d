"""The ALT element (element.py) and the band-matrix kernels (banded.py).

* the compiled internal force equals the numpy reference;
* the internal force is the gradient of the strain energy (central differences);
* tangent_band is the Jacobian of the internal force (central differences), entry by entry;
* the coupling modes i1 / i2 / linear differ from two_way in the documented rows only;
* band Cholesky / solve / matvec match scipy and dense algebra.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from drillstring_sim.model import banded
from drillstring_sim.model import element as el
from drillstring_sim.model.banded import band_to_dense, dense_to_band, new_band
from drillstring_sim.model.mass import directional_matrices

pytestmark = pytest.mark.timeout(60)

E_MOD, G_MOD = 2.1e11, 7.96e10
# Table 4 sections (ORACLES.md): pipe A, I; collar A, I.
PIPE = (3.40473e-3, 5.94189e-6)
COLLAR = (3.64829e-2, 1.32397e-4)
N_EL = 4
N_DOF = 6 * (N_EL + 1)
U_ROWS = np.array([i for i in range(N_DOF) if i % 6 in (0, 1, 2, 3)])
W_ROWS = np.arange(4, N_DOF, 6)
T_ROWS = np.arange(5, N_DOF, 6)


def _elem() -> np.ndarray:
    secs = [PIPE, PIPE, COLLAR, COLLAR]
    ll = np.array([10.0, 7.5, 12.0, 9.0])
    area = np.array([s[0] for s in secs])
    inertia = np.array([s[1] for s in secs])
    return el.element_properties(
        ll, E_MOD * area, E_MOD * inertia, G_MOD * 2 * inertia, (E_MOD - G_MOD) * inertia
    )


def _state(seed: int = 1, lateral: float = 1.0) -> np.ndarray:
    """A realistic state: lateral 0.1 m / slopes 0.01, axial strain 1e-3, twist 0.02 rad/m."""
    rng = np.random.default_rng(seed)
    elem = _elem()
    z = np.concatenate([[0.0], np.cumsum(elem[:, el.EL_L])])
    d = np.zeros(N_DOF)
    d[0::6] = lateral * 0.1 * rng.standard_normal(N_EL + 1)
    d[1::6] = lateral * 0.01 * rng.standard_normal(N_EL + 1)
    d[2::6] = lateral * 0.1 * rng.standard_normal(N_EL + 1)
    d[3::6] = lateral * 0.01 * rng.standard_normal(N_EL + 1)
    d[4::6] = 1e-3 * z * (1.0 + 0.3 * rng.standard_normal(N_EL + 1))
    d[5::6] = 0.02 * z * (1.0 + 0.3 * rng.standard_normal(N_EL + 1))
    return d


def _force(d: np.ndarray, mode: str = "two_way") -> np.ndarray:
    f = np.zeros(N_DOF)
    el.internal_force(d, _elem(), el.coupling_flags(mode), el.GAUSS_S, el.GAUSS_W, f)
    return f


@pytest.mark.parametrize("mode", el.COUPLING_MODES)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_compiled_force_equals_numpy(mode: str, seed: int) -> None:
    d = _state(seed)
    ref = el.internal_force_numpy(d, _elem(), el.coupling_flags(mode))
    got = _force(d, mode)
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(got - ref)) <= 1e-12 * scale
    # also entry by entry, relative to the entry (lateral rows are ~1e5 x smaller)
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9 * scale * 1e-6)


def test_compiled_force_adds_to_the_vector() -> None:
    d = _state(4)
    f = np.ones(N_DOF)
    el.internal_force(d, _elem(), el.coupling_flags("two_way"), el.GAUSS_S, el.GAUSS_W, f)
    np.testing.assert_allclose(f - 1.0, _force(d), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("mode", ["two_way", "linear"])
def test_force_is_energy_gradient(mode: str) -> None:
    d = _state(5)
    elem = _elem()
    flags = el.coupling_flags(mode)
    f = _force(d, mode)
    steps = np.where(np.isin(np.arange(N_DOF) % 6, (4,)), 1e-6, 1e-5)
    fd = np.empty(N_DOF)
    for i in range(N_DOF):
        dp, dm = d.copy(), d.copy()
        dp[i] += steps[i]
        dm[i] -= steps[i]
        fd[i] = (
            el.strain_energy_numpy(dp, elem, flags) - el.strain_energy_numpy(dm, elem, flags)
        ) / (2 * steps[i])
    energy = el.strain_energy_numpy(d, elem, flags)
    # round-off of the energy difference: eps * V / h
    noise = 1e-15 * abs(energy) / steps
    for i in range(N_DOF):
        assert abs(f[i] - fd[i]) <= 1e-5 * abs(f[i]) + 50 * noise[i], (i, f[i], fd[i])


def test_energy_density_matches_strain_energy() -> None:
    """strain_energy_numpy integrates energy_density; a pure axial state has V = EA L/2
    (a + a^2/2)^2 = EA a^2 L/2 (1 + a + a^2/4): the linear and cubic terms of the corrected
    eq 25 and the quartic one of the same Green strain (docs/model.md item 1)."""
    elem = _elem()[:1]
    d = np.zeros(12)
    a = 1e-3
    d[10] = a * elem[0, el.EL_L]
    v = el.strain_energy_numpy(d, elem, el.coupling_flags("two_way"))
    ea, ll = elem[0, el.EL_EA], elem[0, el.EL_L]
    assert v == pytest.approx(0.5 * ea * ll * (a**2 + a**3 + 0.25 * a**4), rel=1e-12)
    s = np.array([a, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert float(el.energy_density(s, elem[0], 1.0)) * ll == pytest.approx(v, rel=1e-12)


def _inclined(theta: float, stretch: float, length: float) -> np.ndarray:
    """One straight element inclined by ``theta`` in the x-z plane and stretched by
    ``stretch``: 1 + w' = stretch cos(theta), u' = stretch sin(theta) (exact in the shape
    functions: u linear, u'' = 0)."""
    d = np.zeros(12)
    p = stretch * np.sin(theta)
    d[[0, 1, 6, 7]] = (0.0, p, p * length, p)
    d[10] = (stretch * np.cos(theta) - 1.0) * length
    return d


@pytest.mark.parametrize("theta", [0.1, 0.3, 0.6])
def test_axial_energy_is_the_green_strain_energy(theta: float) -> None:
    """The axial part of the energy is EA l/2 E^2 with the Green strain
    E = w' + (w'^2 + u'^2 + v'^2)/2 (docs/model.md item 1): a rigid rotation stores no energy,
    a stretch lambda at any inclination stores EA l/2 ((lambda^2 - 1)/2)^2. Truncated after
    the cubic terms (eq 25 as printed), a rigid rotation by theta released ~EA l theta^6/16
    and the element under tension lost its lateral stiffness beyond ~0.25 rad: the failure of
    the seed-5 robustness sequence, docs/model.md "Large slopes at the top"."""
    elem = _elem()[:1]
    ea, ll = elem[0, el.EL_EA], elem[0, el.EL_L]
    flags = el.coupling_flags("two_way")
    rigid = el.strain_energy_numpy(_inclined(theta, 1.0, ll), elem, flags)
    assert abs(rigid) <= 1e-12 * ea * ll
    lam = 1.0 + 1.4e-3  # the top tension of the default string, ~1 MN
    stretched = el.strain_energy_numpy(_inclined(theta, lam, ll), elem, flags)
    assert stretched == pytest.approx(0.5 * ea * ll * (0.5 * (lam * lam - 1.0)) ** 2, rel=1e-9)
    # tensioned and inclined, the element is stable: its tangent has no negative eigenvalue
    # beyond round-off (rigid-body modes are zero)
    kb = new_band(12)
    el.tangent_band(_inclined(theta, lam, ll), elem, flags, el.GAUSS_S, el.GAUSS_W, kb)
    k = band_to_dense(kb)
    assert np.min(np.linalg.eigvalsh(k)) > -1e-9 * np.max(np.abs(k))


@pytest.mark.parametrize("seed", [1, 7])
def test_tangent_is_force_jacobian(seed: int) -> None:
    d = _state(seed)
    elem = _elem()
    kb = new_band(N_DOF)
    el.tangent_band(d, elem, el.coupling_flags("two_way"), el.GAUSS_S, el.GAUSS_W, kb)
    k = band_to_dense(kb)
    steps = np.where(np.arange(N_DOF) % 6 == 4, 1e-7, 1e-6)
    jac = np.empty((N_DOF, N_DOF))
    for j in range(N_DOF):
        dp, dm = d.copy(), d.copy()
        dp[j] += steps[j]
        dm[j] -= steps[j]
        jac[:, j] = (_force(dp) - _force(dm)) / (2 * steps[j])
    diag = np.abs(np.diag(k))
    scale = np.sqrt(np.outer(diag, diag))
    err = np.abs(k - jac)
    # each entry relative to itself, with a floor far below the row/column scale
    bad = err > 1e-5 * np.abs(k) + 1e-8 * scale
    where = np.argwhere(bad)[:5]
    assert not bad.any(), [(i, j, k[i, j], jac[i, j]) for i, j in where]
    # entries spanning many orders of magnitude were checked, each against itself
    nz = np.abs(k[k != 0.0])
    assert np.min(nz) < 1e-5 * np.max(nz)
    # the dense numpy reference agrees
    kd = el.tangent_dense_numpy(d, elem, el.coupling_flags("two_way"))
    np.testing.assert_allclose(k, kd, rtol=1e-10, atol=1e-12 * np.max(diag))


def test_coupling_damping_is_s_kt_s() -> None:
    """Eq 36b corrected (MODEL_NOTES.md §4): linear Rayleigh stiffness part plus coupling
    damping equals S K_T S with S = diag(sqrt(beta of each DOF's direction)), so it is
    positive semi-definite where K_T is, and vanishes when switched off."""
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator
    from drillstring_sim.model.mesh import DOF_PER_NODE, TH, W

    sim = Simulator(load_config(None, ["numerics.element_length_m=100"]))
    dm = sim.damping
    n = sim.system.n_dofs
    d = sim.static.d.copy()
    d[0::DOF_PER_NODE] += np.linspace(0.0, 3.0, n // DOF_PER_NODE) ** 2  # a bent, twisted state
    d[TH::DOF_PER_NODE] += np.linspace(0.0, 20.0, n // DOF_PER_NODE)
    kb = new_band(n)
    el.tangent_band(d, sim.system.elem, sim.system.flags, el.GAUSS_S, el.GAUSS_W, kb)
    beta = np.full(n, dm.lateral.beta_s)
    beta[W::DOF_PER_NODE] = dm.axial.beta_s
    beta[TH::DOF_PER_NODE] = dm.torsion.beta_s
    sq = np.sqrt(beta)
    expected = sq[:, None] * band_to_dense(kb) * sq[None, :]
    lin = band_to_dense(dm.linear_stiffness_band)
    got = band_to_dense(dm.coupling_band(kb)) + sq[:, None] * lin * sq[None, :]
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.max(np.abs(expected)))
    off = Simulator(
        load_config(None, ["numerics.element_length_m=100", "damping.coupling_damping=false"])
    )
    assert np.all(off.damping.coupling_band(kb) == 0.0)


def _newton_matrix_numpy(sim: object, kb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Newton matrix as the numpy expressions before issue 11 built it (the oracle of the
    compiled newton.newton_matrix)."""
    from drillstring_sim.model import integrator as it
    from drillstring_sim.model.mesh import DOF_PER_NODE

    sys_, dm, w = sim.system, sim.damping, sim._work  # type: ignore[attr-defined]
    c1, c2 = sim._c1, sim._c2  # type: ignore[attr-defined]
    damp = dm.linear_band + dm.coupling_band(kb)
    band = kb + c1 * damp + c2 * sys_.mass_band
    kn = w["knode"]
    ex, ey = kn[:, it.K_ERX], kn[:, it.K_ERY]
    contact = (ex != 0.0) | (ey != 0.0)
    c = c1 * kn[:, it.K_LAT_C]
    kr = kn[:, it.K_LAT_K]
    kt = kn[:, it.K_TAN] + c
    iso = np.where(contact, 0.0, c)
    band[0, 0::DOF_PER_NODE] += iso + kr * ex * ex + kt * ey * ey
    band[0, 2::DOF_PER_NODE] += iso + kr * ey * ey + kt * ex * ex
    band[2, 0::DOF_PER_NODE] += (kr - kt) * ex * ey
    cf = kn[:, it.K_LAT_C]
    with np.errstate(invalid="ignore", divide="ignore"):
        radius = np.where(contact & (cf > 0.0), np.sqrt(kn[:, it.K_TOR_C] / cf), 0.0)
    cr = np.where(contact, c * radius, 0.0)
    band[5, 0::DOF_PER_NODE] += -cr * ey
    band[3, 2::DOF_PER_NODE] += cr * ex
    band[0, 5::DOF_PER_NODE] += c1 * kn[:, it.K_TOR_C]
    diag = w["diag"]
    band[0, sys_.bit_w] += diag[it.D_DWOB]
    if sim.cfg.compensator.enabled:  # type: ignore[attr-defined]
        band[0, sys_.top_w] += diag[it.D_KCOMP] + c1 * diag[it.D_CCOMP]
    if sim._pi_mode:  # type: ignore[attr-defined]
        band[0, sys_.top_th] += -c1 * diag[it.D_DTMOTOR]
    banded.constrain_band(band, sim._presc)  # type: ignore[attr-defined]
    return damp, band


@pytest.mark.parametrize(
    "overrides",
    [
        [],  # compensator on, BHA on the wall, seawater nodes
        ["compensator.enabled=false", "damping.coupling_damping=false"],
        ["top_drive.mode=pi"],
    ],
)
def test_compiled_newton_matrix_is_the_numpy_one_to_the_bit(overrides: list[str]) -> None:
    """newton.newton_matrix (one compiled pass, issue 11) against the numpy expressions it
    replaced, after 0.5 s of simulation (wall contact engaged), and its factor (the
    right-looking banded Cholesky) against LAPACK."""
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator
    from drillstring_sim.model import integrator as it

    sim = Simulator(load_config(None, ["numerics.element_length_m=50", *overrides]))
    for _ in range(50):
        sim.advance()
    st = sim._st
    assert sim._refresh(st.d, st.v)
    if not overrides:
        assert sim._work["diag"][it.D_NCONTACT] > 0  # the contact blocks are exercised
    kb = new_band(sim.system.n_dofs)
    el.tangent_band(st.d, sim.system.elem, sim.system.flags, el.GAUSS_S, el.GAUSS_W, kb)
    damp, keff = _newton_matrix_numpy(sim, kb)
    assert np.array_equal(st.damp_band, damp)
    lb = new_band(sim.system.n_dofs)
    assert banded.band_cholesky(keff, lb) == 0
    assert np.array_equal(lb, st.factor)  # the refresh factorised exactly this matrix
    ref = scipy.linalg.cholesky_banded(keff, lower=True)
    np.testing.assert_allclose(1.0 / lb[0], ref[0], rtol=1e-12)
    np.testing.assert_allclose(lb[1:], ref[1:], rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def test_linear_mode_is_the_linear_stiffness_matrix() -> None:
    """xi = 0: f = (k1 + k2 + k3) d with the closed-form matrices of mass.py."""
    elem = _elem()
    ll = elem[:, el.EL_L]
    dm = directional_matrices(
        ll,
        np.ones(N_EL),
        np.ones(N_EL),
        np.zeros(N_EL),
        elem[:, el.EL_EA],
        elem[:, el.EL_EI],
        elem[:, el.EL_GJ],
    )
    klin = band_to_dense(
        banded.scatter_element_matrices(dm.k_lateral + dm.k_axial + dm.k_torsion, N_DOF)
    )
    d = _state(2)
    np.testing.assert_allclose(
        _force(d, "linear"), klin @ d, rtol=1e-9, atol=1e-12 * np.max(np.abs(klin @ d))
    )


def test_i1_rows() -> None:
    """i1: the axial rows keep every term (= two_way); the lateral and torsional rows lose
    the tension terms, so they do not depend on the axial DOFs."""
    d = _state(6)
    f2, f1 = _force(d), _force(d, "i1")
    np.testing.assert_array_equal(f1[W_ROWS], f2[W_ROWS])
    lt = np.concatenate([U_ROWS, T_ROWS])
    assert np.max(np.abs(f1[lt] - f2[lt])) > 1e-3 * np.max(np.abs(f2[lt]))
    d_no_w = d.copy()
    d_no_w[W_ROWS] *= 3.0
    np.testing.assert_allclose(_force(d_no_w, "i1")[lt], f1[lt], rtol=1e-12, atol=1e-9)
    # at zero axial strain the only lateral difference is the quartic term (cubic in u, v)
    d0 = d.copy()
    d0[W_ROWS] = 0.0
    d0[T_ROWS] = 0.0
    diff1 = _force(d0)[U_ROWS] - _force(d0, "i1")[U_ROWS]
    d0[U_ROWS] *= 2.0
    diff2 = _force(d0)[U_ROWS] - _force(d0, "i1")[U_ROWS]
    np.testing.assert_allclose(diff2, 8.0 * diff1, rtol=1e-7, atol=1e-12)


def test_i2_rows() -> None:
    """i2: torsional rows = two_way; lateral rows = two_way minus the quartic term; axial rows
    keep only EA a + 3/2 EA a^2 (independent of the lateral and torsional DOFs)."""
    d = _state(8)
    f2, fi = _force(d), _force(d, "i2")
    np.testing.assert_allclose(fi[T_ROWS], f2[T_ROWS], rtol=1e-12, atol=1e-9)
    diff = f2[U_ROWS] - fi[U_ROWS]
    assert np.max(np.abs(diff)) > 0.0
    # the difference is the quartic term: independent of w and theta, cubic in (u, v)
    d_alt = d.copy()
    d_alt[W_ROWS] *= 2.0
    d_alt[T_ROWS] *= 0.5
    np.testing.assert_allclose(
        _force(d_alt)[U_ROWS] - _force(d_alt, "i2")[U_ROWS],
        diff,
        rtol=1e-6,
        atol=1e-9 * np.max(np.abs(diff)),
    )
    d_lat = d.copy()
    d_lat[U_ROWS] *= 0.5
    np.testing.assert_allclose(
        _force(d_lat)[U_ROWS] - _force(d_lat, "i2")[U_ROWS],
        diff / 8.0,
        rtol=1e-6,
        atol=1e-9 * np.max(np.abs(diff)),
    )
    # axial rows: element forces EA a (1 + 3/2 a), pure axial
    elem = _elem()
    a = np.diff(d[W_ROWS]) / elem[:, el.EL_L]
    n_el = elem[:, el.EL_EA] * (a + 1.5 * a * a)
    expected = np.zeros(N_EL + 1)
    expected[:-1] -= n_el
    expected[1:] += n_el
    np.testing.assert_allclose(fi[W_ROWS], expected, rtol=1e-10)
    # two_way axial rows differ (lateral and torsional motion drive the axial DOFs)
    assert np.max(np.abs(f2[W_ROWS] - fi[W_ROWS])) > 1e-6 * np.max(np.abs(fi[W_ROWS]))


def test_linear_mode_drops_every_coupling() -> None:
    """linear: the axial rows do not see lateral/torsional motion and vice versa."""
    d = _state(9)
    fl = _force(d, "linear")
    d2 = d.copy()
    d2[U_ROWS] = 0.0
    d2[T_ROWS] = 0.0
    np.testing.assert_allclose(_force(d2, "linear")[W_ROWS], fl[W_ROWS], rtol=1e-12)
    d3 = d.copy()
    d3[W_ROWS] = 0.0
    np.testing.assert_allclose(_force(d3, "linear")[U_ROWS], fl[U_ROWS], rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(fl - _force(d))) > 0.0


def test_coupling_flags_reject_unknown() -> None:
    with pytest.raises(ValueError):
        el.coupling_flags("three_way")


# ---------------------------------------------------------------------------------------------
# banded.py


def _spd_band(n: int, kd: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = np.zeros((n, n))
    for k in range(kd + 1):
        vals = rng.standard_normal(n - k)
        a[np.arange(k, n), np.arange(n - k)] = vals
        a[np.arange(n - k), np.arange(k, n)] = vals
    a += np.diag(np.sum(np.abs(a), axis=1) + 1.0)  # diagonally dominant: SPD
    # widely different scales, like axial vs lateral DOFs
    s = np.diag(10.0 ** rng.uniform(-3, 3, n))
    a = s @ a @ s
    return 0.5 * (a + a.T)


@pytest.mark.parametrize("seed", [0, 1])
def test_band_cholesky_and_solve_match_scipy(seed: int) -> None:
    n, kd = 60, banded.HALF_BANDWIDTH
    a = _spd_band(n, kd, seed)
    ab = dense_to_band(a, kd)
    np.testing.assert_array_equal(band_to_dense(ab), a)
    lb = new_band(n, kd)
    assert banded.band_cholesky(ab, lb) == 0
    ref = scipy.linalg.cholesky_banded(np.ascontiguousarray(ab), lower=True)
    # lower band storage of L, except the diagonal row, which holds 1/L_jj (docstring)
    got = lb.copy()
    got[0] = 1.0 / lb[0]
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-12 * np.max(np.abs(ref)))
    b = np.random.default_rng(seed + 10).standard_normal(n)
    x = np.empty(n)
    banded.band_solve(lb, b, x)
    xr = scipy.linalg.cho_solve_banded((ref, True), b)
    np.testing.assert_allclose(x, xr, rtol=1e-9, atol=1e-12 * np.max(np.abs(xr)))
    np.testing.assert_allclose(a @ x, b, rtol=1e-8, atol=1e-8 * np.max(np.abs(b)))


def test_band_cholesky_reports_non_positive_pivot() -> None:
    n, kd = 20, 3
    a = _spd_band(n, kd, 3)
    a[7, 7] = -1.0
    ab = dense_to_band(a, kd)
    info = banded.band_cholesky(ab, new_band(n, kd))
    assert info != 0 and info - 1 <= 7


def test_band_matvec_matches_dense() -> None:
    n, kd = 50, banded.HALF_BANDWIDTH
    a = _spd_band(n, kd, 4)
    c = _spd_band(n, kd, 5)
    rng = np.random.default_rng(6)
    x, z = rng.standard_normal(n), rng.standard_normal(n)
    y = np.full(n, 2.0)
    banded.band_matvec(dense_to_band(a), x, y)
    np.testing.assert_allclose(y, a @ x + 2.0, rtol=1e-12, atol=1e-9 * np.max(np.abs(a @ x)))
    y2 = np.zeros(n)
    banded.band_matvec2(dense_to_band(a), x, dense_to_band(c), z, y2)
    np.testing.assert_allclose(
        y2, a @ x + c @ z, rtol=1e-12, atol=1e-9 * np.max(np.abs(a @ x + c @ z))
    )


def test_constrain_band_keeps_identity_rows() -> None:
    n = 30
    a = _spd_band(n, banded.HALF_BANDWIDTH, 7)
    ab = dense_to_band(a)
    banded.constrain_band(ab, np.array([0, 13, n - 1]))
    dense = band_to_dense(ab)
    for j in (0, 13, n - 1):
        e = np.zeros(n)
        e[j] = 1.0
        np.testing.assert_array_equal(dense[j], e)
        np.testing.assert_array_equal(dense[:, j], e)
    keep = np.setdiff1d(np.arange(n), [0, 13, n - 1])
    np.testing.assert_array_equal(dense[np.ix_(keep, keep)], a[np.ix_(keep, keep)])


def test_scatter_element_matrices_assembles() -> None:
    rng = np.random.default_rng(8)
    ke = rng.standard_normal((3, 12, 12))
    ke = ke + ke.transpose(0, 2, 1)
    ab = banded.scatter_element_matrices(ke, 24)
    dense = np.zeros((24, 24))
    for e in range(3):
        dense[6 * e : 6 * e + 12, 6 * e : 6 * e + 12] += ke[e]
    np.testing.assert_allclose(band_to_dense(ab), dense, rtol=1e-14, atol=1e-14)
