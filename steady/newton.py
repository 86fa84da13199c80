"""Damped Newton with a central-difference Jacobian: the paper's iteration (Eq. 16).

One solver serves every residual function (the paper's own equations, MuJoCo's mj_forward).
Far from the solution the step is a weighted average of the old estimate and the Newton estimate
(a step fraction chosen so the residual falls); once the Newton step is small the full step is
taken, as the paper describes.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import warnings
from typing import Callable

import numpy as np
from scipy import linalg

from samara_mj.core.status import Status

from .result import x_scale


@dataclass(frozen=True)
class IterationLog:
    """One Newton iteration: scaled residual norm before it, step norm (scaled), step fraction."""

    iteration: int
    residual_norm: float
    step_norm: float
    step_fraction: float


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of :func:`damped_newton`.

    x : (n,) final unknowns. fun : (m,) scaled residual there. converged : whether the residual
    reached the tolerance. status : CONVERGED, MAX_ITERATIONS, STALLED or SINGULAR.
    message : one line for a person. iterations, nfev : counts. residual_norm : max |fun|.
    """

    x: np.ndarray
    fun: np.ndarray
    converged: bool
    status: Status
    message: str
    iterations: int
    nfev: int
    residual_norm: float
    log: tuple[IterationLog, ...] = field(default=())


def central_jacobian(fun: Callable[[np.ndarray], np.ndarray], x: np.ndarray, steps: np.ndarray,
                     columns: np.ndarray | None = None) -> np.ndarray:
    """Central-difference Jacobian (m, len(columns)) of fun at x with per-variable steps (n,)."""
    cols = np.arange(x.size) if columns is None else columns
    jac = None
    for j, col in enumerate(cols):
        xp = x.copy()
        xm = x.copy()
        xp[col] += steps[col]
        xm[col] -= steps[col]
        d = (fun(xp) - fun(xm)) / (2.0 * steps[col])
        if jac is None:
            jac = np.empty((d.size, cols.size))
        jac[:, j] = d
    return jac


def damped_newton(
    fun: Callable[[np.ndarray], np.ndarray],
    x0: np.ndarray,
    *,
    x_scale: np.ndarray,
    fd_step: float = 1e-6,
    tol: float = 1e-10,
    max_iter: int = 60,
    max_step: float = 1.0,
    full_step_below: float = 1e-2,
    jacobian: Callable | None = None,
    reuse_jacobian: bool = False,
) -> NewtonResult:
    """Solve fun(x) = 0 by damped Newton.

    fun : x (n,) -> residual (m,), already scaled to order one; NaN or Inf raises at the start.
    x0 : (n,) start. x_scale : (n,) typical size of each unknown; steps and the finite-difference
    increments (fd_step * x_scale) are measured in these units.
    tol : convergence when max |residual| <= tol. max_step : largest scaled step (inf-norm).
    full_step_below : scaled step size under which the full Newton step is always taken.
    jacobian : (x, steps, cols) -> the central-difference Jacobian of fun (all rows) by columns
        cols, where one is faster than calling fun column by column (a compiled system's).
    reuse_jacobian : keep the factored Jacobian while full steps shrink the residual at least
        tenfold (a start near the solution: each such iteration costs one evaluation); it is
        computed afresh whenever they do not. The solution is the same to the tolerance.
    """
    x = np.array(x0, dtype=float)
    scale = np.asarray(x_scale, dtype=float)
    if x.shape != scale.shape:
        raise ValueError(f"x_scale: shape {scale.shape} does not match x0 {x.shape}")
    cols = np.arange(x.size)
    nfev = 0

    def f(z):
        nonlocal nfev
        nfev += 1
        return fun(z)

    g = f(x)
    if not np.all(np.isfinite(g)):
        raise FloatingPointError("residual is not finite at the starting point")
    if not np.all(np.isfinite(x)):
        raise FloatingPointError("the starting point is not finite")
    norm = float(np.max(np.abs(g)))
    merit = float(np.dot(g, g))
    log: list[IterationLog] = []
    steps = fd_step * scale
    status, message = Status.MAX_ITERATIONS, f"no convergence in {max_iter} iterations"
    it = 0
    factored = None  # (lu, piv) of the scaled Jacobian in use, when reused
    fresh = True
    for it in range(1, max_iter + 1):
        if norm <= tol:
            status, message = Status.CONVERGED, f"converged in {it - 1} iterations"
            it -= 1
            break
        if factored is None:
            if jacobian is not None:
                jac = jacobian(x, steps, cols)
                nfev += 2 * cols.size
            else:
                jac = central_jacobian(f, x, steps, cols)
            fresh = True
        try:
            if reuse_jacobian:
                if factored is None:
                    js = jac * scale[cols]
                    if not np.all(np.isfinite(js)):
                        raise np.linalg.LinAlgError("not finite")
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", linalg.LinAlgWarning)
                        factored = linalg.lu_factor(js, check_finite=False)
                    if np.any(np.diagonal(factored[0]) == 0.0):
                        raise np.linalg.LinAlgError("singular")
                dx = -linalg.lu_solve(factored, g, check_finite=False) * scale[cols]
            else:
                dx = -np.linalg.solve(jac * scale[cols], g) * scale[cols]
        except (np.linalg.LinAlgError, ValueError):
            status, message = Status.SINGULAR, f"singular Jacobian at iteration {it}"
            break
        snorm = float(np.max(np.abs(dx / scale[cols])))
        lam = 1.0 if snorm <= full_step_below else min(1.0, max_step / snorm)
        accepted = False
        for _ in range(30):
            xt = x.copy()
            xt[cols] += lam * dx
            gt = f(xt)
            nt = float(np.max(np.abs(gt))) if np.all(np.isfinite(gt)) else np.inf
            mt = float(np.dot(gt, gt)) if np.isfinite(nt) else np.inf
            # merit: the sum of squares, for which the Newton step is a descent direction
            if snorm <= full_step_below and np.isfinite(nt) or mt < merit * (1.0 - 1e-4 * lam):
                accepted = True
                break
            lam *= 0.5
        if reuse_jacobian and not fresh and not accepted:
            factored = None  # the old Jacobian gives no descent here: a fresh one, same x
            continue
        log.append(IterationLog(it, norm, snorm, lam if accepted else 0.0))
        if not accepted:
            status, message = Status.STALLED, f"no step reduced the residual at iteration {it} (residual {norm:.3g})"
            break
        if reuse_jacobian and not (lam == 1.0 and nt <= 0.1 * norm):
            factored = None  # it no longer contracts well: a fresh one at the next iteration
        x, g, norm, merit = xt, gt, nt, mt
        fresh = False
    else:
        if norm <= tol:
            status, message = Status.CONVERGED, f"converged in {max_iter} iterations"
    return NewtonResult(x=x, fun=g, converged=status is Status.CONVERGED, status=status, message=message,
                        iterations=it, nfev=nfev, residual_norm=norm, log=tuple(log))


def system_newton(system, q0: np.ndarray, p, **options) -> NewtonResult:
    """:func:`damped_newton` on a steady system's scaled residual from q0 (11,), with the
    system's compiled Jacobian where it has one; p : its Params (the unknowns' sizes, x_scale);
    options : damped_newton's (tol, max_iter, reuse_jacobian)."""
    jac = getattr(system, "jacobian", None)
    wrapped = (lambda x, steps, cols: jac(x, steps, cols, central=True)) if jac else None
    return damped_newton(system.residual, q0, x_scale=x_scale(p), max_step=2.0, jacobian=wrapped,
                         **options)
