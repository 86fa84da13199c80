"""Small dense linear algebra for the compiled solvers: no allocation, a singular matrix an answer.

The systems are at most 11 by 11 and solved once a step, inside loops that hold no GIL: Gaussian
elimination by hand (LAPACK's would raise on a singular matrix), the null vector of the
continuation's tangent, and Powell's dogleg step of the trust-region solve.
"""
from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, error_model="numpy")
def lu_solve(A, b, x):
    """x (n,) with A x = b for A (n, n) and b (n,), both overwritten (A is left holding no
    factors: only what the solve reads): Gaussian elimination with partial pivoting, no
    allocation (the corrector solves one such system an iteration). False where A is
    singular."""
    n = b.size
    for k in range(n):
        p = k
        largest = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > largest:
                p = i
                largest = abs(A[i, k])
        pivot = A[p, k]
        if pivot == 0.0 or not math.isfinite(pivot):
            return False
        # the columns left of k (eliminated) and column k below the pivot are never read
        # again: neither swapped nor updated
        if p != k:
            for j in range(k, n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            b[k], b[p] = b[p], b[k]
        for i in range(k + 1, n):
            f = A[i, k] / pivot
            for j in range(k + 1, n):
                A[i, j] -= f * A[k, j]
            b[i] -= f * b[k]
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * x[j]
        x[i] = acc / A[i, i]
    return True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def null_vector(J, previous):
    """(ok, t): the unit null vector t (n,) of J (n - 1, n) with t . previous = 1 before it is
    normed (so it points along `previous`); ok False where that system is singular or t is not
    finite. Compiled for the continuation, which needs one each step."""
    m, n = J.shape
    A = np.empty((n, n))
    A[:m] = J
    A[m] = previous
    b = np.zeros(n)
    b[n - 1] = 1.0
    t = np.empty(n)
    if not lu_solve(A, b, t):  # by hand, not LAPACK: a singular matrix is an answer, no exception
        return False, b
    norm = 0.0
    for i in range(n):
        norm += t[i] * t[i]
    norm = math.sqrt(norm)
    if not (math.isfinite(norm) and norm > 0.0):
        return False, t
    return True, t / norm


@numba.njit(cache=True, nogil=True, error_model="numpy")
def vector_norm(x):
    """The Euclidean norm of x (n,)."""
    acc = 0.0
    for i in range(x.size):
        acc += x[i] * x[i]
    return math.sqrt(acc)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def dogleg(J, f, diag, delta, p, A, b, gn, grad):
    """Powell's dogleg step p (n,) for J p = -f inside the trust region |diag p| <= delta: the
    Gauss-Newton step where it fits, else the point of the path from the scaled steepest-descent
    step to it that meets the boundary (MINPACK's dogleg, on J itself rather than its QR
    factors). A, b, gn, grad are scratch."""
    n = f.size
    A[:] = J
    for i in range(n):
        b[i] = -f[i]
    newton = lu_solve(A, b, gn)
    qnorm = 0.0
    if newton:
        for i in range(n):
            newton = newton and math.isfinite(gn[i])
            qnorm += (diag[i] * gn[i]) ** 2
        qnorm = math.sqrt(qnorm)
    if newton and qnorm <= delta:
        p[:] = gn
        return
    # the scaled gradient direction, -(J^T f) / diag, and the length of the Cauchy step along it
    for j in range(n):
        acc = 0.0
        for i in range(n):
            acc += J[i, j] * f[i]
        grad[j] = -acc / diag[j]
    gnorm = vector_norm(grad)
    if gnorm == 0.0 or not math.isfinite(gnorm):
        if newton:
            for i in range(n):
                p[i] = gn[i] * (delta / qnorm)
        else:
            p[:] = 0.0
        return
    for j in range(n):
        grad[j] = grad[j] / gnorm / diag[j]
    jg = 0.0
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += J[i, j] * grad[j]
        jg += acc * acc
    jg = math.sqrt(jg)
    sgnorm = gnorm / jg / jg  # the minimum of |J p + f| along the scaled gradient
    alpha = 0.0
    if newton and sgnorm < delta:
        bnorm = vector_norm(f)
        temp = bnorm / gnorm * (bnorm / qnorm) * (sgnorm / delta)
        temp = (temp - delta / qnorm * (sgnorm / delta) ** 2
                + math.sqrt((temp - delta / qnorm) ** 2
                            + (1.0 - (delta / qnorm) ** 2) * (1.0 - (sgnorm / delta) ** 2)))
        alpha = delta / qnorm * (1.0 - (sgnorm / delta) ** 2) / temp
    temp = (1.0 - alpha) * min(sgnorm, delta)
    for i in range(n):
        p[i] = temp * grad[i] + (alpha * gn[i] if newton else 0.0)


__all__ = ["dogleg", "lu_solve", "null_vector", "vector_norm"]
