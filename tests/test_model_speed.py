"""The fast paths of issue 11: the half-bandwidth-11 banded kernels agree with the generic ones
and with dense algebra, and the benchmark's step breakdown leaves the model as it found it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drillstring_sim.model import banded
from drillstring_sim.model.banded import band_to_dense, dense_to_band, new_band


def _spd_band(n: int, kd: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = np.zeros((n, n))
    for k in range(1, kd + 1):
        off = rng.standard_normal(n - k)
        a[np.arange(k, n), np.arange(n - k)] = off
        a[np.arange(n - k), np.arange(k, n)] = off
    a[np.arange(n), np.arange(n)] = 2.0 * kd + 1.0 + rng.random(n)
    return a


@pytest.mark.parametrize("n", [25, 26, 37, 300])
def test_band_solve_11_matches_generic_and_dense(n: int) -> None:
    a = _spd_band(n, banded.HALF_BANDWIDTH, n)
    lb = new_band(n)
    assert banded.band_cholesky(dense_to_band(a), lb) == 0
    b = np.random.default_rng(n + 1).standard_normal(n)
    fast, generic = np.empty(n), np.empty(n)
    banded.band_solve(lb, b, fast)  # n > 24: the register-window kernel
    banded._band_solve_any(lb, b, generic)
    # the same operations in the same order: the same bits (the backward sweep's unsigned
    # indices change only the code, not the arithmetic)
    np.testing.assert_array_equal(fast, generic)
    interpreted = np.empty(n)
    getattr(banded._band_solve_11, "py_func", banded._band_solve_11)(lb, b, interpreted)
    np.testing.assert_array_equal(interpreted, fast)
    np.testing.assert_allclose(a @ fast, b, rtol=1e-10, atol=1e-10)
    inplace = b.copy()
    banded.band_solve(lb, inplace, inplace)  # x may alias b
    np.testing.assert_array_equal(inplace, fast)


@pytest.mark.parametrize("n", [25, 26, 37, 300])
def test_band_matvec2_11_matches_generic_and_dense(n: int) -> None:
    kd = banded.HALF_BANDWIDTH
    a, c = _spd_band(n, kd, 2 * n), _spd_band(n, kd, 2 * n + 1)
    rng = np.random.default_rng(n)
    x, z, y0 = rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(n)
    ab, cb = dense_to_band(a), dense_to_band(c)
    fast, generic = y0.copy(), y0.copy()
    banded.band_matvec2(ab, x, cb, z, fast)
    banded._band_matvec2_any(ab, x, cb, z, generic)
    ref = y0 + a @ x + c @ z
    np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(fast, generic, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_array_equal(band_to_dense(ab), a)


@pytest.mark.parametrize("n", [12, 13, 23, 25, 26, 37, 300])
def test_band_matvec2_with_the_mass_diagonals_is_the_full_product(n: int) -> None:
    """A in the compact form of banded.mass_diagonals (nonzeros on MASS_OFFSETS only, row-major)
    and C row-major (banded.new_band_rows), as the simulator keeps them: the dense product to
    round-off, in both storage orders of C, including the 11 rows at each end; a band with
    another nonzero diagonal is not compacted."""
    kd = banded.HALF_BANDWIDTH
    a, c = _spd_band(n, kd, 3 * n), _spd_band(n, kd, 3 * n + 1)
    i, j = np.indices(a.shape)
    a[~np.isin(np.abs(i - j), banded.MASS_OFFSETS)] = 0.0
    rng = np.random.default_rng(n)
    x, z, y0 = rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(n)
    ab, cb = dense_to_band(a), dense_to_band(c)
    mb = banded.mass_diagonals(ab)
    assert mb.shape == (banded.N_MASS_DIAGONALS, n)
    assert mb.flags.c_contiguous
    rows = banded.new_band_rows(n)
    rows[:] = cb
    assert rows.flags.c_contiguous
    ref = y0 + a @ x + c @ z
    tol = {"rtol": 1e-12, "atol": 1e-12 * np.abs(ref).max()}
    for damp in (rows, cb):
        compact, full = y0.copy(), y0.copy()
        banded.band_matvec2(mb, x, damp, z, compact)
        banded.band_matvec2(ab, x, cb, z, full)
        np.testing.assert_allclose(compact, ref, **tol)
        np.testing.assert_allclose(compact, full, **tol)
    # each row's sum is in a fixed order: the two storage orders give the same bits
    r1, r2 = y0.copy(), y0.copy()
    banded.band_matvec2(mb, x, rows, z, r1)
    banded.band_matvec2(mb, x, cb, z, r2)
    np.testing.assert_array_equal(r1, r2)
    ab[2, 0] = 1.0  # an entry off the mass diagonals: kept as a full band
    assert banded.mass_diagonals(ab) is ab


def test_the_simulator_multiplies_its_mass_matrix_in_compact_form() -> None:
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator

    sim = Simulator(load_config(None, ["numerics.element_length_m=100"]))
    assert sim._mass_m.shape[0] == banded.N_MASS_DIAGONALS
    for band in (sim._mass_m, sim._st.damp_band):  # the layout the product vectorises over
        assert band.flags.c_contiguous
    sim.advance()  # refreshed: still row-major
    assert sim._st.damp_band.flags.c_contiguous


@pytest.mark.parametrize("stick", [False, True])
def test_attempt_is_predict_then_iterate(stick: bool) -> None:
    """newton.attempt (one compiled call per step) gives the bits of its pieces called one by
    one: predict, iterate, the predictor increment and the finite check of the top and bit."""
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator
    from drillstring_sim.model import integrator as it
    from drillstring_sim.model import newton as nw

    sim = Simulator(load_config(None, ["numerics.element_length_m=50"]))
    for _ in range(30):
        sim.advance()
    st = sim._st
    t1 = st.t_s + sim.dt_s
    kin = sim._kin_at(t1)
    sim._fill_step_values(sim._work["s"], t1, kin)
    sim._prescribed_top(kin, st.top_angle_rad, 1.0, 0.0)
    saved = sim.save_state()
    counts = sim.newton_counts.copy()
    args = sim._attempt_args(stick, True)
    n_fused = nw.attempt(*args)
    fused = [x.copy() for x in (sim._d1, sim._v1, sim._a1, sim._increment1, sim._react)]
    assert n_fused >= 0 and sim._status[0] == 1.0
    # the same pieces, one call each, from the same state
    sim.restore_state(saved)
    sim.newton_counts[:] = counts
    (d0, v0, a0, dt, incr, fixed, top_dofs, top_mask, top, stick_, d, v, a) = args[:13]
    rest = args[13:]
    bth = sim.system.bit_th
    nw.predict(d0, v0, a0, dt, incr, sim._c1, sim._c2, fixed, top_dofs, top_mask, top, bth,
               stick_, d, v, a)  # fmt: skip
    it_args = (d, v, a, *rest[:18], bth if stick else -1, *rest[18:-2])
    n_split = nw.iterate(*it_args)
    out = np.empty_like(d)
    it.predictor_increment(d0, v0, a0, dt, d, out)
    assert n_split == n_fused
    for x, y in zip(fused, (d, v, a, out, sim._react), strict=True):
        np.testing.assert_array_equal(x, y)


def test_benchmark_breakdown_leaves_the_run_unchanged() -> None:
    from drillstring_sim.bench.model import _kernel_profile
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator

    cfg = load_config(None, ["numerics.element_length_m=50", "numerics.output_period_s=0.01"])
    probed, plain = Simulator(cfg), Simulator(cfg)
    for sim in (probed, plain):
        for _ in range(20):
            sim.advance()
    calls = probed.newton_counts.copy()
    prof = _kernel_profile(probed)
    assert np.array_equal(probed.newton_counts, calls)
    keys = ("residual_us", "correction_us", "newton_pair_us", "refresh_us", "python_step_us")
    for key in (*keys, "loop_call_us"):
        assert prof[key] > 0.0, key
    # a difference of two timings (the bounded attempt less the loop's entry): at 50 m
    # elements the predictor is within the noise of the entry
    assert prof["newton_call_us"] >= 0.0
    assert np.isfinite(prof["newton_pair_extra_us"])  # a difference too: either sign
    for _ in range(20):
        a, b = probed.advance(), plain.advance()
    assert a.wob_n == b.wob_n and a.bit_speed_rad_s == b.bit_speed_rad_s
    np.testing.assert_array_equal(probed._st.d, plain._st.d)
    calls, residuals, corrections, loops = plain.newton_counts
    assert loops > 0  # the steps ran in the compiled loop
    assert residuals >= corrections and residuals >= calls > 0


# the compiled stepping loop against the Python path, over what a step can meet: stick-slip
# through rotary-speed steps and a compensator force step (controller inputs on the planned
# path), the embedded heave and drift, one step per period, the PI top drive, a top without a
# compensator, and Newton bounded to one iteration (the loop hands failed steps back: the
# refresh at the state, the re-solve and the subdivision of the Python path)
_DRILLING = [
    "bit_rock.penetration.model=detournay",
    "bit_rock.penetration.contact_wob_n=5000",
    "drawworks.enabled=true",
    "drawworks.block_velocity_m_s=-0.2",
]
_LOOP_CASES = {
    "inputs": [],
    "one_step_periods": ["numerics.output_period_s=0.001"],
    "pi_top_drive": ["top_drive.mode=pi"],
    "no_compensator": ["compensator.enabled=false"],
    "fallbacks": ["numerics.max_newton_iterations=1"],
    # drilling (issue 19): the block feeding the string from the drawworks, the rock cut by
    # the penetration law; and so through the fallbacks (the block in the substeps)
    "drilling": _DRILLING,
    "drilling_fallbacks": [*_DRILLING, "numerics.max_newton_iterations=1"],
}


@pytest.mark.parametrize("case", list(_LOOP_CASES))
def test_compiled_stepping_loop_gives_the_python_bits(case: str) -> None:
    """stepping.run_steps (the steps of a period in one compiled call) gives every output,
    the state, the Newton counts and the refreshes of the Python path (compiled_steps False)
    to the bit."""
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator, StepInputs

    cfg = load_config(None, ["numerics.element_length_m=50", *_LOOP_CASES[case]])
    loop, python = Simulator(cfg), Simulator(cfg)
    python.compiled_steps = False
    n = round(1.5 / loop.output_period_s)
    for k in range(n):
        speed = 2.0 if k < n // 3 else (9.0 if k < 2 * n // 3 else 0.5)
        force = 0.0 if k < n // 2 else 2.0e4
        inputs = (
            None if k < n // 10 else StepInputs(rotary_speed_rad_s=speed, compensator_force_n=force)
        )
        a, b = loop.advance(inputs), python.advance(inputs)
        for name, value in vars(a).items():
            np.testing.assert_array_equal(value, getattr(b, name), err_msg=f"{name} at {k}")
    for name in ("d", "v", "a", "increment"):
        np.testing.assert_array_equal(getattr(loop._st, name), getattr(python._st, name))
    assert loop._st.refreshes == python._st.refreshes
    np.testing.assert_array_equal(loop.newton_counts[:3], python.newton_counts[:3])
    # every period enters the loop unless a refresh is due at its first step
    assert loop.newton_counts[3] >= n - loop._st.refreshes and python.newton_counts[3] == 0
    if case == "fallbacks":  # failed steps handed back, and subdivided by the Python path
        assert loop._st.subdivisions > 0 and loop.newton_counts[3] > 0


@pytest.mark.parametrize("period_s", [0.001, 0.005])
def test_refresh_ahead_gives_the_same_bits(period_s: float) -> None:
    """Simulator.refresh_ahead (sim_node calls it after each period, in its spare time) does
    the refresh the next advance() would do first, at the same state: every output, the state
    and the number of refreshes are the same to the bit as without it, through rotary-speed
    steps (stick-slip, slow steps) and a change of the compensator force."""
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator, StepInputs

    cfg = load_config(
        None, ["numerics.element_length_m=50", f"numerics.output_period_s={period_s}"]
    )
    ahead, plain = Simulator(cfg), Simulator(cfg)
    n = round(2.0 / period_s)
    refreshed = 0
    for k in range(n):
        speed = 2.0 if k < n // 3 else (9.0 if k < 2 * n // 3 else 0.5)
        force = 0.0 if k < n // 2 else 2.0e4  # the active compensator force steps at mid-run
        inputs = StepInputs(rotary_speed_rad_s=speed, compensator_force_n=force)
        a, b = ahead.advance(inputs), plain.advance(inputs)
        for name, value in vars(a).items():
            np.testing.assert_array_equal(value, getattr(b, name), err_msg=f"{name} at {k}")
        refreshed += ahead.refresh_ahead()
    np.testing.assert_array_equal(ahead._st.d, plain._st.d)
    np.testing.assert_array_equal(ahead._st.v, plain._st.v)
    assert ahead._st.refreshes == plain._st.refreshes
    # with one step a period every timed refresh is done ahead; with several, those due at a
    # period's first step
    assert refreshed >= (0.8 if period_s == 0.001 else 0.1) * ahead._st.refreshes > 0
    assert not ahead.refresh_ahead()  # just refreshed: nothing due


def test_stale_kernel_caches_are_purged_once(tmp_path: Path) -> None:
    """numba keys a cache by its own file only: after a change of any model source the model's
    cache files go (once), other files stay."""
    from drillstring_sim.model import _jit

    if not _jit.HAVE_NUMBA:
        pytest.skip("numba not installed")
    mirrored = tmp_path / "work" / "drillstring_sim" / "model"  # as under NUMBA_CACHE_DIR
    mirrored.mkdir(parents=True)
    stale = [mirrored / "integrator.residual-103.py311.nbi", mirrored / "banded.x-1.py311.1.nbc"]
    others = [mirrored / "someone_else.f-1.py311.nbi", tmp_path / "lib" / "banded.f-1.py311.nbi"]
    others[1].parent.mkdir()
    for f in [*stale, *others]:
        f.write_bytes(b"old")
    (tmp_path / _jit.DIGEST_FILENAME).write_text("a digest of other sources\n")
    assert _jit.purge_stale_cache(tmp_path) == 2
    assert not any(f.exists() for f in stale) and all(f.exists() for f in others)
    assert (tmp_path / _jit.DIGEST_FILENAME).read_text().strip() == _jit.sources_digest()
    stale[0].write_bytes(b"compiled from these sources")
    assert _jit.purge_stale_cache(tmp_path) == 0 and stale[0].exists()
    empty = tmp_path / "fresh"  # a cache folder that does not exist yet gets the digest
    assert _jit.purge_stale_cache(empty) == 0
    assert (empty / _jit.DIGEST_FILENAME).is_file()


@pytest.mark.parametrize("mode", ["two_way", "i1", "linear"])
def test_internal_force_3_point_kernel_gives_the_generic_bits(mode: str) -> None:
    """The unrolled 3-point kernel (issue 11) performs the generic loop's operations in its
    order: the same bits, on a mesh with several section lengths (the shape-derivative cache
    is refreshed at each change) and a vector that already holds values (it adds)."""
    from drillstring_sim.model import element as el

    rng = np.random.default_rng(7)
    lengths = np.array([10.0] * 5 + [7.5] * 3 + [12.0] * 4 + [9.0, 10.0])
    n_el = lengths.size
    props = rng.uniform(0.5, 2.0, (4, n_el)) * np.array([[7e8], [1.2e6], [9e5], [3e5]])
    elem = el.element_properties(lengths, *props)
    d = np.zeros(6 * (n_el + 1))
    z = np.concatenate([[0.0], np.cumsum(lengths)])
    for c, scale in enumerate((0.1, 0.01, 0.1, 0.01)):
        d[c::6] = scale * rng.standard_normal(n_el + 1)
    d[4::6] = 1e-3 * z * (1.0 + 0.3 * rng.standard_normal(n_el + 1))
    d[5::6] = 0.02 * z * (1.0 + 0.3 * rng.standard_normal(n_el + 1))
    flags = el.coupling_flags(mode)
    start = rng.standard_normal(d.size)
    fast, generic = start.copy(), start.copy()
    el.internal_force(d, elem, flags, el.GAUSS_S, el.GAUSS_W, fast)  # 3 points: unrolled
    el._internal_force_any(d, elem, flags, el.GAUSS_S, el.GAUSS_W, generic)
    np.testing.assert_array_equal(fast, generic)
    interpreted = start.copy()
    kernel = getattr(el._internal_force_3, "py_func", el._internal_force_3)
    kernel(d, elem, flags, el.GAUSS_S, el.GAUSS_W, interpreted)
    np.testing.assert_array_equal(interpreted, fast)
