"""One BLAS thread for the model's set-up linear algebra (issue 22, the start-up).

The set-up solves dense and banded LAPACK problems (the static state's banded solves in
statics.py, the directional eigenproblems of damping.py: 265-527 DOFs on the default mesh).
OpenBLAS runs them on as many threads as the machine has cores; on matrices this small the
threads only hand the work to and fro, and on a busy machine each hand-over waits for a core:
on the project's 2-core machine at a load of 6 the three eigenproblems took 2.3 s of CPU and
6.8 s of wall time on two threads, 0.03 s on one (a cached start's model build 8.5 s -> 1.2 s;
``drillstring-sim bench --startup``). The thread count also changes the eigenvalues' last bits
(a different summation order), and through the damping every output: with one thread the model
is the same bits on every machine, whatever its cores or the caller's BLAS settings.

:func:`one_blas_thread` limits the BLAS libraries loaded in the process to one thread while the
model is built (threadpoolctl, which finds OpenBLAS, MKL or BLIS however numpy and scipy link
them) and restores the caller's setting afterwards.
"""

from __future__ import annotations

from typing import Any

__all__ = ["one_blas_thread"]


def one_blas_thread() -> Any:
    """A context manager: one BLAS thread inside, the caller's thread counts restored after."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")
