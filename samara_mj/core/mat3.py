"""3 x 3 products for the compiled kernels, written out: numba sends ``@`` on arrays to BLAS,
whose call costs more than the arithmetic at this size. The ``_parts`` forms take and return
vectors by components (tuples): no allocation, for the aerodynamic kernel's inner loop."""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, error_model="numpy", inline="always")
def mv(A, x):
    """A x for A (3, 3) and x (3,): a new (3,) array."""
    return np.array([A[0, 0] * x[0] + A[0, 1] * x[1] + A[0, 2] * x[2],
                     A[1, 0] * x[0] + A[1, 1] * x[1] + A[1, 2] * x[2],
                     A[2, 0] * x[0] + A[2, 1] * x[1] + A[2, 2] * x[2]])


@numba.njit(cache=True, error_model="numpy", inline="always")
def mtv(A, x):
    """A^T x for A (3, 3) and x (3,): a new (3,) array."""
    return np.array([A[0, 0] * x[0] + A[1, 0] * x[1] + A[2, 0] * x[2],
                     A[0, 1] * x[0] + A[1, 1] * x[1] + A[2, 1] * x[2],
                     A[0, 2] * x[0] + A[1, 2] * x[1] + A[2, 2] * x[2]])


@numba.njit(cache=True, error_model="numpy", inline="always")
def mm(A, B):
    """A B for A, B (3, 3): a new (3, 3) array."""
    C = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
    return C


@numba.njit(cache=True, error_model="numpy", inline="always")
def mtv_parts(R, a0, a1, a2):
    """R^T a for R (3, 3) and a given by components: a tuple (no BLAS, no allocation)."""
    return (R[0, 0] * a0 + R[1, 0] * a1 + R[2, 0] * a2,
            R[0, 1] * a0 + R[1, 1] * a1 + R[2, 1] * a2,
            R[0, 2] * a0 + R[1, 2] * a1 + R[2, 2] * a2)


@numba.njit(cache=True, error_model="numpy", inline="always")
def mv_parts(R, a0, a1, a2):
    """R a for R (3, 3) and a given by components: a tuple."""
    return (R[0, 0] * a0 + R[0, 1] * a1 + R[0, 2] * a2,
            R[1, 0] * a0 + R[1, 1] * a1 + R[1, 2] * a2,
            R[2, 0] * a0 + R[2, 1] * a1 + R[2, 2] * a2)


@numba.njit(cache=True, error_model="numpy", inline="always")
def cross_parts(a0, a1, a2, b0, b1, b2):
    """a x b by components."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


__all__ = ["cross_parts", "mm", "mtv", "mtv_parts", "mv", "mv_parts"]
