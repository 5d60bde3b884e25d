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


def new_band(n_dofs: int, kd: int = HALF_BANDWIDTH) -> np.ndarray:
    """Zeroed band storage. Column-major, so that one column of the band (the entries
    A[j..j+kd, j] the kernels walk through) is contiguous in memory."""
    return np.zeros((kd + 1, n_dofs), order="F")


@njit
def band_matvec2(ab, x, cb, z, y):
    """y += A x + C z for two symmetric band matrices of the same shape (one pass)."""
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
    Returns 0 on success or 1 + the index of the first non-positive pivot."""
    kd = ab.shape[0] - 1
    n = ab.shape[1]
    for j in range(n):
        for k in range(kd + 1):
            lb[k, j] = ab[k, j]
    for j in range(n):
        s = lb[0, j]
        for k in range(max(0, j - kd), j):
            ljk = lb[j - k, k]
            s -= ljk * ljk
        if not s > 0.0:
            return j + 1
        inv = 1.0 / math.sqrt(s)
        lb[0, j] = inv
        top = min(n - 1, j + kd)
        for i in range(j + 1, top + 1):
            s = lb[i - j, j]
            for k in range(max(0, i - kd), j):
                s -= lb[i - k, k] * lb[j - k, k]
            lb[i - j, j] = s * inv
    return 0


@njit
def band_solve(lb, b, x):
    """Solve L L^T x = b with the factor from ``band_cholesky`` (x may alias b)."""
    kd = lb.shape[0] - 1
    n = lb.shape[1]
    for i in range(n):
        x[i] = b[i]
    for j in range(n):  # forward: L y = b (column oriented)
        xj = x[j] * lb[0, j]
        x[j] = xj
        top = min(n - 1, j + kd)
        for i in range(j + 1, top + 1):
            x[i] -= lb[i - j, j] * xj
    for j in range(n - 1, -1, -1):  # backward: L^T x = y
        s = x[j]
        top = min(n - 1, j + kd)
        for i in range(j + 1, top + 1):
            s -= lb[i - j, j] * x[i]
        x[j] = s * lb[0, j]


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
