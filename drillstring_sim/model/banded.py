"""Symmetric banded matrices in LAPACK lower storage, ab[i - j, j] = A[i, j] for 0 <= i - j <= kd.

Nothing on the stepping path forms a dense global matrix: the mass, damping and effective
matrices are kept in band storage (half-bandwidth 11 for the node-by-node DOF numbering) and
factorised with a banded Cholesky. The compiled routines here are small enough to read; they
match LAPACK dpbtrf/dpbtrs (tests compare with scipy.linalg.cholesky_banded/cho_solve_banded).
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit

HALF_BANDWIDTH = 11
# The nonzero diagonals (offsets i - j) of the consistent mass matrix in the node-by-node
# numbering (u, u', v, v', w, theta per node): u-u' within a node (1), and u', u, u' of the next
# node (5, 6, 7).
MASS_OFFSETS = (0, 1, 5, 6, 7)
N_MASS_DIAGONALS = len(MASS_OFFSETS)
MASS_OFFSETS_ARRAY = np.array(MASS_OFFSETS, dtype=np.int64)
# Unsigned array indices carry no negative-index wraparound in numba's code (see
# ``_band_solve_11``); the interpreted fallback indexes with them just as well.
_U = np.uint64


def new_band(n_dofs: int, kd: int = HALF_BANDWIDTH) -> np.ndarray:
    """Zeroed band storage. Column-major, so that one column of the band (the entries
    A[j..j+kd, j] the kernels walk through) is contiguous in memory."""
    return np.zeros((kd + 1, n_dofs), order="F")


def new_band_rows(n_dofs: int, kd: int = HALF_BANDWIDTH) -> np.ndarray:
    """Zeroed band storage, the same indexing as ``new_band`` but row-major: each diagonal
    ab[k, :] is contiguous, the layout the residual's products (``band_matvec2`` with the mass
    diagonals) run through in vector registers. Kernels that walk columns (factorisation,
    solve) keep ``new_band``."""
    return np.zeros((kd + 1, n_dofs))


@njit
def band_matvec2(ab, x, cb, z, y):
    """y += A x + C z for two symmetric band matrices of the same shape (one pass), or with A
    in the compact form of :func:`mass_diagonals` (its nonzero diagonals only; fastest with C
    in ``new_band_rows`` storage, as the simulator keeps its damping matrix)."""
    if ab.shape[0] == N_MASS_DIAGONALS and cb.shape[0] == 12:
        _band_matvec2_rows_mass(ab, x, cb, z, y)
    elif ab.shape[0] == 12 and ab.shape[1] > 24:
        _band_matvec2_11(ab, x, cb, z, y)
    else:
        _band_matvec2_any(ab, x, cb, z, y)


@njit
def _band_matvec2_11(ab, x, cb, z, y):
    """``band_matvec2`` for half-bandwidth 11: the partial sums y[j..j+10] that the columns
    scatter into stay in local variables, and the dot product of each column runs as two
    interleaved sums, so no step waits on a store or on a chain of 22 additions. Needs
    n > 24. (~3x faster than the generic loop at 1596 DOF, issue 11.)"""
    n = ab.shape[1]
    w0 = y[0]
    w1 = y[1]
    w2 = y[2]
    w3 = y[3]
    w4 = y[4]
    w5 = y[5]
    w6 = y[6]
    w7 = y[7]
    w8 = y[8]
    w9 = y[9]
    w10 = y[10]
    for j in range(n - 11):
        xj = x[j]
        zj = z[j]
        s0 = ab[0, j] * xj + cb[0, j] * zj
        s1 = 0.0
        a1 = ab[1, j]
        c1 = cb[1, j]
        s1 += a1 * x[j + 1] + c1 * z[j + 1]
        a2 = ab[2, j]
        c2 = cb[2, j]
        s0 += a2 * x[j + 2] + c2 * z[j + 2]
        a3 = ab[3, j]
        c3 = cb[3, j]
        s1 += a3 * x[j + 3] + c3 * z[j + 3]
        a4 = ab[4, j]
        c4 = cb[4, j]
        s0 += a4 * x[j + 4] + c4 * z[j + 4]
        a5 = ab[5, j]
        c5 = cb[5, j]
        s1 += a5 * x[j + 5] + c5 * z[j + 5]
        a6 = ab[6, j]
        c6 = cb[6, j]
        s0 += a6 * x[j + 6] + c6 * z[j + 6]
        a7 = ab[7, j]
        c7 = cb[7, j]
        s1 += a7 * x[j + 7] + c7 * z[j + 7]
        a8 = ab[8, j]
        c8 = cb[8, j]
        s0 += a8 * x[j + 8] + c8 * z[j + 8]
        a9 = ab[9, j]
        c9 = cb[9, j]
        s1 += a9 * x[j + 9] + c9 * z[j + 9]
        a10 = ab[10, j]
        c10 = cb[10, j]
        s0 += a10 * x[j + 10] + c10 * z[j + 10]
        a11 = ab[11, j]
        c11 = cb[11, j]
        s1 += a11 * x[j + 11] + c11 * z[j + 11]
        y[j] = w0 + (s0 + s1)
        w0 = w1 + (a1 * xj + c1 * zj)
        w1 = w2 + (a2 * xj + c2 * zj)
        w2 = w3 + (a3 * xj + c3 * zj)
        w3 = w4 + (a4 * xj + c4 * zj)
        w4 = w5 + (a5 * xj + c5 * zj)
        w5 = w6 + (a6 * xj + c6 * zj)
        w6 = w7 + (a7 * xj + c7 * zj)
        w7 = w8 + (a8 * xj + c8 * zj)
        w8 = w9 + (a9 * xj + c9 * zj)
        w9 = w10 + (a10 * xj + c10 * zj)
        w10 = y[j + 11] + (a11 * xj + c11 * zj)
    y[n - 11] = w0
    y[n - 10] = w1
    y[n - 9] = w2
    y[n - 8] = w3
    y[n - 7] = w4
    y[n - 6] = w5
    y[n - 5] = w6
    y[n - 4] = w7
    y[n - 3] = w8
    y[n - 2] = w9
    y[n - 1] = w10
    for j in range(n - 11, n):
        xj = x[j]
        zj = z[j]
        acc = ab[0, j] * xj + cb[0, j] * zj
        for i in range(j + 1, n):
            aij = ab[i - j, j]
            cij = cb[i - j, j]
            y[i] += aij * xj + cij * zj
            acc += aij * x[i] + cij * z[i]
        y[j] += acc


@njit
def _band_matvec2_rows_mass(mb, x, cb, z, y):
    """``band_matvec2`` for A a consistent mass matrix in ``mass_diagonals`` form (its nonzero
    diagonals MASS_OFFSETS only) and C a half-bandwidth-11 band, both best in row-major
    storage (``new_band_rows``: each diagonal contiguous). Row by row, y[i] += sum_k
    (C[i + k, i] z[i + k] + C[i, i - k] z[i - k]) + the same over the mass diagonals: every
    row's sum reads only, so the compiler runs four rows at once in the vector unit (the
    column-wise scatter of ``_band_matvec2_11`` cannot; 15 -> 8.5 us at 1596 DOF, issue 11).
    The sum of each row is in a fixed order, the same on every run. Any n (the rows within 11
    of an end take the bounds-checked loop)."""
    n = cb.shape[1]
    for j in range(n - 22):
        i = j + 11  # written as j + constant: every index is provably in range
        s = cb[0, i] * z[i] + mb[0, i] * x[i]
        s += cb[1, i] * z[j + 12] + cb[1, j + 10] * z[j + 10]
        s += cb[2, i] * z[j + 13] + cb[2, j + 9] * z[j + 9]
        s += cb[3, i] * z[j + 14] + cb[3, j + 8] * z[j + 8]
        s += cb[4, i] * z[j + 15] + cb[4, j + 7] * z[j + 7]
        s += cb[5, i] * z[j + 16] + cb[5, j + 6] * z[j + 6]
        s += cb[6, i] * z[j + 17] + cb[6, j + 5] * z[j + 5]
        s += cb[7, i] * z[j + 18] + cb[7, j + 4] * z[j + 4]
        s += cb[8, i] * z[j + 19] + cb[8, j + 3] * z[j + 3]
        s += cb[9, i] * z[j + 20] + cb[9, j + 2] * z[j + 2]
        s += cb[10, i] * z[j + 21] + cb[10, j + 1] * z[j + 1]
        s += cb[11, i] * z[j + 22] + cb[11, j] * z[j]
        s += mb[1, i] * x[j + 12] + mb[1, j + 10] * x[j + 10]
        s += mb[2, i] * x[j + 16] + mb[2, j + 6] * x[j + 6]
        s += mb[3, i] * x[j + 17] + mb[3, j + 5] * x[j + 5]
        s += mb[4, i] * x[j + 18] + mb[4, j + 4] * x[j + 4]
        y[i] += s
    # the 11 rows at each end, where a diagonal runs out (all rows when n < 22)
    for i in range(min(11, n)):
        _band_row_rows_mass(mb, x, cb, z, y, i)
    for i in range(max(11, n - 11), n):
        _band_row_rows_mass(mb, x, cb, z, y, i)


@njit
def _band_row_rows_mass(mb, x, cb, z, y, i):
    """Row ``i`` of ``_band_matvec2_rows_mass`` with every index checked."""
    n = cb.shape[1]
    s = cb[0, i] * z[i] + mb[0, i] * x[i]
    for k in range(1, 12):
        if i + k < n:
            s += cb[k, i] * z[i + k]
        if i - k >= 0:
            s += cb[k, i - k] * z[i - k]
    for r in range(1, N_MASS_DIAGONALS):
        k = MASS_OFFSETS_ARRAY[r]
        if i + k < n:
            s += mb[r, i] * x[i + k]
        if i - k >= 0:
            s += mb[r, i - k] * x[i - k]
    y[i] += s


@njit
def _band_matvec2_any(ab, x, cb, z, y):
    """``band_matvec2`` for any half-bandwidth."""
    kd = ab.shape[0] - 1
    n = ab.shape[1]
    for j in range(n):
        xj = x[j]
        zj = z[j]
        acc = ab[0, j] * xj + cb[0, j] * zj
        top = min(n - 1, j + kd)
        for i in range(j + 1, top + 1):
            aij = ab[i - j, j]
            cij = cb[i - j, j]
            y[i] += aij * xj + cij * zj
            acc += aij * x[i] + cij * z[i]
        y[j] += acc


def mass_diagonals(mass_band: np.ndarray) -> np.ndarray:
    """The compact form of a band matrix with nonzeros only on MASS_OFFSETS (its rows of those
    diagonals, row-major as ``new_band_rows``), which ``band_matvec2`` multiplies with 9 instead
    of 23 products per row; the band itself if it has other nonzero diagonals or another
    bandwidth."""
    if mass_band.shape[0] != HALF_BANDWIDTH + 1:
        return mass_band
    others = [k for k in range(mass_band.shape[0]) if k not in MASS_OFFSETS]
    if np.any(mass_band[others] != 0.0):
        return mass_band
    return np.ascontiguousarray(mass_band[list(MASS_OFFSETS)])


@njit
def band_matvec(ab, x, y):
    """y += A x for symmetric A in lower band storage."""
    kd = ab.shape[0] - 1
    n = ab.shape[1]
    for j in range(n):
        xj = x[j]
        acc = ab[0, j] * xj
        top = min(n - 1, j + kd)
        for i in range(j + 1, top + 1):
            aij = ab[i - j, j]
            y[i] += aij * xj
            acc += aij * x[i]
        y[j] += acc


@njit
def band_cholesky(ab, lb):
    """Banded Cholesky A = L L^T into ``lb`` (lower band storage, except that the diagonal row
    lb[0, :] holds the reciprocals 1/L_jj, so that the solves multiply instead of divide).
    Returns 0 on success or 1 + the index of the first non-positive pivot.

    Right-looking: column j of L scales, then updates the kd columns after it (contiguous
    runs of the column-major band); for half-bandwidth 11 the loops of a full column have
    constant bounds, which the compiler unrolls (4-5x faster than the left-looking loop at
    1596 DOF, issue 11). Each entry receives its subtractions in the order of the left-looking
    form, so the factor is the same to the last bit."""
    kd = ab.shape[0] - 1
    n = ab.shape[1]
    for j in range(n):
        for k in range(kd + 1):
            lb[k, j] = ab[k, j]
    for j in range(n):
        s = lb[0, j]
        if not s > 0.0:
            return j + 1
        inv = 1.0 / math.sqrt(s)
        lb[0, j] = inv
        if kd == HALF_BANDWIDTH and j + HALF_BANDWIDTH < n:
            for p in range(1, HALF_BANDWIDTH + 1):
                lb[p, j] *= inv
            for p in range(1, HALF_BANDWIDTH + 1):
                lp = lb[p, j]
                jp = j + p
                for q in range(p, HALF_BANDWIDTH + 1):
                    lb[q - p, jp] -= lb[q, j] * lp
        else:
            m = min(kd, n - 1 - j)
            for p in range(1, m + 1):
                lb[p, j] *= inv
            for p in range(1, m + 1):
                lp = lb[p, j]
                jp = j + p
                for q in range(p, m + 1):
                    lb[q - p, jp] -= lb[q, j] * lp
    return 0


@njit
def band_solve(lb, b, x):
    """Solve L L^T x = b with the factor from ``band_cholesky`` (x may alias b)."""
    if lb.shape[0] == 12 and lb.shape[1] > 24:
        _band_solve_11(lb, b, x)
    else:
        _band_solve_any(lb, b, x)


@njit
def _band_solve_any(lb, b, x):
    """``band_solve`` for any half-bandwidth: column-oriented forward and backward sweeps."""
    kd = lb.shape[0] - 1
    n = lb.shape[1]
    for i in range(n):
        x[i] = b[i]
    for j in range(n):  # forward: L y = b
        xj = x[j] * lb[0, j]
        x[j] = xj
        top = min(n - 1, j + kd)
        for i in range(j + 1, top + 1):
            x[i] -= lb[i - j, j] * xj
    for j in range(n - 1, -1, -1):  # backward: L^T x = y (x_j known: remove it above)
        xj = x[j] * lb[0, j]
        x[j] = xj
        for i in range(max(0, j - kd), j):
            x[i] -= lb[j - i, i] * xj


@njit
def _band_solve_11(lb, b, x):
    """``band_solve`` for half-bandwidth 11 with the 11 open unknowns of each sweep held in
    local variables (registers) instead of being stored and reloaded every column: the same
    operations in the same order as the generic loops (forward sweep) and the column-oriented
    backward sweep. Needs n > 24.

    (~2x faster than the generic loops at 1596 DOF, issue 11. The backward sweep indexes with
    unsigned integers: with signed ones numba's negative-index wraparound, which LLVM cannot
    rule out for j - k, cost two instructions and a multiply per load and tripled that sweep's
    time, 8.9 -> 3.5 ns per column; the whole solve 24 -> 13 us at 1596 DOF, same bits.)"""
    n = lb.shape[1]
    # forward L y = b: w0..w10 hold y[j..j+10], partially reduced
    w0 = b[0]
    w1 = b[1]
    w2 = b[2]
    w3 = b[3]
    w4 = b[4]
    w5 = b[5]
    w6 = b[6]
    w7 = b[7]
    w8 = b[8]
    w9 = b[9]
    w10 = b[10]
    for j in range(n - 11):
        xj = w0 * lb[0, j]
        x[j] = xj
        w0 = w1 - lb[1, j] * xj
        w1 = w2 - lb[2, j] * xj
        w2 = w3 - lb[3, j] * xj
        w3 = w4 - lb[4, j] * xj
        w4 = w5 - lb[5, j] * xj
        w5 = w6 - lb[6, j] * xj
        w6 = w7 - lb[7, j] * xj
        w7 = w8 - lb[8, j] * xj
        w8 = w9 - lb[9, j] * xj
        w9 = w10 - lb[10, j] * xj
        w10 = b[j + 11] - lb[11, j] * xj
    x[n - 11] = w0
    x[n - 10] = w1
    x[n - 9] = w2
    x[n - 8] = w3
    x[n - 7] = w4
    x[n - 6] = w5
    x[n - 5] = w6
    x[n - 4] = w7
    x[n - 3] = w8
    x[n - 2] = w9
    x[n - 1] = w10
    for j in range(n - 11, n):
        xj = x[j] * lb[0, j]
        x[j] = xj
        for i in range(j + 1, n):
            x[i] -= lb[i - j, j] * xj
    # backward L^T x = y, column oriented: once x_j is known its multiples leave the 11
    # unknowns above it; w1..w11 hold x[j-1..j-11], partially reduced
    for j in range(n - 1, n - 1 - 11, -1):
        xj = x[j] * lb[0, j]
        x[j] = xj
        for i in range(max(0, j - 11), j):
            x[i] -= lb[j - i, i] * xj
    j0 = n - 1 - 11
    w1 = x[j0 - 0]
    w2 = x[j0 - 1]
    w3 = x[j0 - 2]
    w4 = x[j0 - 3]
    w5 = x[j0 - 4]
    w6 = x[j0 - 5]
    w7 = x[j0 - 6]
    w8 = x[j0 - 7]
    w9 = x[j0 - 8]
    w10 = x[j0 - 9]
    w11 = x[j0 - 10]
    # the indices as unsigned integers: numba adds a negative-index wraparound to every signed
    # index that LLVM cannot prove non-negative (j - k here), which tripled this loop's time
    for jj in range(j0 - 10):
        j = _U(j0 - jj)  # j0 down to 11
        xj = w1 * lb[0, j]
        x[j] = xj
        w1 = w2 - lb[1, j - _U(1)] * xj
        w2 = w3 - lb[2, j - _U(2)] * xj
        w3 = w4 - lb[3, j - _U(3)] * xj
        w4 = w5 - lb[4, j - _U(4)] * xj
        w5 = w6 - lb[5, j - _U(5)] * xj
        w6 = w7 - lb[6, j - _U(6)] * xj
        w7 = w8 - lb[7, j - _U(7)] * xj
        w8 = w9 - lb[8, j - _U(8)] * xj
        w9 = w10 - lb[9, j - _U(9)] * xj
        w10 = w11 - lb[10, j - _U(10)] * xj
        w11 = x[j - _U(11)] - lb[11, j - _U(11)] * xj
    x[11 - 1] = w1
    x[11 - 2] = w2
    x[11 - 3] = w3
    x[11 - 4] = w4
    x[11 - 5] = w5
    x[11 - 6] = w6
    x[11 - 7] = w7
    x[11 - 8] = w8
    x[11 - 9] = w9
    x[11 - 10] = w10
    x[11 - 11] = w11
    for j in range(10, -1, -1):
        xj = x[j] * lb[0, j]
        x[j] = xj
        for i in range(0, j):
            x[i] -= lb[j - i, i] * xj


def band_to_dense(ab: np.ndarray) -> np.ndarray:
    """Dense symmetric matrix from lower band storage (tests and set-up only)."""
    kd, n = ab.shape[0] - 1, ab.shape[1]
    a = np.zeros((n, n))
    for k in range(kd + 1):
        idx = np.arange(n - k)
        a[idx + k, idx] = ab[k, : n - k]
        a[idx, idx + k] = ab[k, : n - k]
    return a


def dense_to_band(a: np.ndarray, kd: int = HALF_BANDWIDTH) -> np.ndarray:
    """Lower band storage of the symmetric matrix ``a`` (set-up and tests only)."""
    n = a.shape[0]
    ab = new_band(n, kd)
    for k in range(kd + 1):
        idx = np.arange(n - k)
        ab[k, : n - k] = a[idx + k, idx]
    return ab


def constrain_band(ab: np.ndarray, dofs: np.ndarray) -> None:
    """Replace rows and columns of ``dofs`` by those of the identity (prescribed DOFs),
    keeping the band structure."""
    kd, n = ab.shape[0] - 1, ab.shape[1]
    for j in dofs:
        ab[:, j] = 0.0
        for k in range(1, kd + 1):
            if j - k >= 0:
                ab[k, j - k] = 0.0
        ab[0, j] = 1.0
    del n


def scatter_element_matrices(ke: np.ndarray, n_dofs: int, kd: int = HALF_BANDWIDTH) -> np.ndarray:
    """Assemble (n_el, 12, 12) element matrices on contiguous DOFs 6e..6e+11 into band storage."""
    ab = new_band(n_dofs, kd)
    for e in range(ke.shape[0]):
        base = 6 * e
        for i in range(12):
            for j in range(i + 1):
                ab[i - j, base + j] += ke[e, i, j]
    return ab
