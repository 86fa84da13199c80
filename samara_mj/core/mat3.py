"""3 x 3 products for the compiled kernels, written out: numba sends ``@`` on arrays to BLAS,
whose call costs more than the arithmetic at this size. They take and return vectors by
components (tuples): no allocation in the kernels' inner loops."""
from __future__ import annotations

import numba


@numba.njit(cache=True, error_model="numpy", inline="always")
def mtv_parts(R, a0, a1, a2):
    """R^T a for R (3, 3) and a given by components: a tuple (no BLAS, no allocation). R is an
    array or its rows as tuples (rows of a tuple are values: no array to count references to)."""
    return (R[0][0] * a0 + R[1][0] * a1 + R[2][0] * a2,
            R[0][1] * a0 + R[1][1] * a1 + R[2][1] * a2,
            R[0][2] * a0 + R[1][2] * a1 + R[2][2] * a2)


@numba.njit(cache=True, error_model="numpy", inline="always")
def mv_parts(R, a0, a1, a2):
    """R a for R (3, 3) (an array or its rows as tuples) and a given by components: a tuple."""
    return (R[0][0] * a0 + R[0][1] * a1 + R[0][2] * a2,
            R[1][0] * a0 + R[1][1] * a1 + R[1][2] * a2,
            R[2][0] * a0 + R[2][1] * a1 + R[2][2] * a2)


@numba.njit(cache=True, error_model="numpy", inline="always")
def cross_parts(a0, a1, a2, b0, b1, b2):
    """a x b by components."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


__all__ = ["cross_parts", "mtv_parts", "mv_parts"]
