"""3 x 3 products for the compiled kernels, written out: numba sends ``@`` on arrays to BLAS,
whose call costs more than the arithmetic at this size."""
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


__all__ = ["mm", "mtv", "mv"]
