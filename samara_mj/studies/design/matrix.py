"""The paper's way to a design: matrices of solutions and interpolation.

Level 1: a matrix of steady solutions over the free wing variables (span and tip mass
geometric, c.g. linear; :func:`samara_mj.studies.design.newton.matrix_ranges`). The best point
(smallest scaled miss) gives the branch of solutions the targets lie on; points on the other
branch, like failed points, are left out of the interpolation. The descent is interpolated over
(span, ln tip mass, c.g.) and the interpolant's root is found inside the bounds; the root,
solved, or the best point when that is nearer, is the estimate. Levels 2...: a small matrix
around the estimate (a third as wide at each level), every chain of it warm-started from the
estimate's solution, a surface fitted through its points on the branch, its root solved; until
that wing meets the targets. The final wing is checked with a cold steady solve.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
from scipy import optimize
from scipy.interpolate import RegularGridInterpolator

from samara_mj.core.status import Status
from samara_mj.studies.options import options_of

from .common import (CONE_ATOL_DEG, FAILED_MISS, POOL_TRIES, SINK_SPIN_RTOL, DesignOptions,
                     DesignResult, Evaluator, Problem, Space, Targets, Trial, finish, meets, pick,
                     scaled_miss, solve_design, stable_fallback)
from .newton import axis, candidates, matrix, matrix_ranges
from .variables import KEYS, Wing

#: points of the first matrix along span, tip mass, c.g.
MATRIX = {"wing.span_in": 6, "wing.tip_mass_lbm": 5, "wing.tip_cg_pct_chord": 6}
#: points of each finer matrix along each free variable
MATRIX_FINE = 3
#: chunk size of the local (warm-started) matrices
LOCAL_CHUNK_POINTS = 32


def _coords(sp: Space, wing) -> np.ndarray:
    """The interpolation's coordinates of the free variables (span, ln tip mass, c.g.)."""
    return np.array([v.coord(wing[v.key]) for v in sp.free_variables])


def _wing(sp: Space, y) -> dict:
    """The whole wing (config units) at interpolation coordinates y, inside the bounds."""
    w = dict(sp.fixed)
    for v, yy in zip(sp.free_variables, y):
        lo, hi = sp.bounds[v.key]
        w[v.key] = min(max(v.value(yy), lo), hi)
    return {k: w[k] for k in KEYS}


def _interpolated_root(res, sp: Space, axes, t: Targets, keep):
    """Root (interpolation coordinates) of the linearly interpolated scaled miss over the matrix,
    inside it, from its best points; None if nothing usable."""
    coords = tuple(v.coord(np.asarray(axes[v.key])) for v in sp.free_variables)
    grids = []
    for attr in ("sink_rate", "spin_rate", "cone_angle"):
        v = res.column(attr)
        v[~keep] = np.nan
        grids.append(v.reshape(res.shape))
    interps = [RegularGridInterpolator(coords, g, method="linear", bounds_error=False,
                                       fill_value=np.nan) for g in grids]
    lo = np.array([c[0] for c in coords])
    hi = np.array([c[-1] for c in coords])
    width = np.where(hi > lo, hi - lo, 1.0)

    def f(u):
        y = lo + u * width
        vals = [float(ip(y[None, :])[0]) for ip in interps]
        if not all(math.isfinite(v) for v in vals):
            return np.full(3, FAILED_MISS)
        return scaled_miss(_Fake(*vals), t)

    miss = np.array([scaled_miss(pt.result, t) if k else np.full(3, FAILED_MISS)
                     for pt, k in zip(res.points, keep)])
    order = [i for i in np.argsort(np.sum(miss**2, axis=1), kind="stable") if keep[i]][:3]
    best = None
    for i in order:
        idx = np.unravel_index(i, res.shape)
        u0 = np.clip((np.array([coords[d][idx[d]] for d in range(len(coords))]) - lo) / width,
                     1e-9, 1 - 1e-9)
        sol = optimize.least_squares(f, u0, bounds=(0.0, 1.0), method="trf", diff_step=1e-6,
                                     ftol=1e-14, xtol=1e-12, gtol=1e-14, max_nfev=400)
        if np.max(np.abs(sol.fun)) < FAILED_MISS and (best is None or sol.cost < best.cost):
            best = sol
    return None if best is None else lo + best.x * width


@dataclasses.dataclass(frozen=True)
class _Fake:  # the descent of an interpolated point, for scaled_miss
    sink_rate: float
    spin_rate: float
    cone_angle: float
    converged: bool = True


def _fitted_root(res, sp: Space, t: Targets, keep, centre, width):
    """Root of a quadratic (enough points) or linear surface fitted through the matrix points
    kept, in interpolation coordinates around `centre`, searched up to three half-widths away."""
    pts = [pt for pt, k in zip(res.points, keep) if k]
    d = len(sp.free)
    n_quad = 1 + d + d * (d + 1) // 2
    if len(pts) < d + 2:
        return None
    w = np.where(width > 0, width, 1.0)
    u = np.array([(_coords(sp, {k: res.value(pt.index, k) for k in sp.free}) - centre) / w
                  for pt in pts])
    quadratic = len(pts) >= n_quad + 2

    def basis(uu):
        uu = np.atleast_2d(uu)
        cols = [np.ones(len(uu))] + [uu[:, i] for i in range(d)]
        if quadratic:
            cols += [uu[:, i] * uu[:, j] for i in range(d) for j in range(i, d)]
        return np.column_stack(cols)

    ys = np.array([[pt.result.sink_rate, pt.result.spin_rate, pt.result.cone_angle] for pt in pts])
    coef, *_ = np.linalg.lstsq(basis(u), ys, rcond=None)

    def f(v):
        vals = (basis(v) @ coef)[0]
        return scaled_miss(_Fake(*vals), t)

    miss = np.array([scaled_miss(pt.result, t) for pt in pts])
    u0 = u[int(np.argmin(np.sum(miss**2, axis=1)))]
    sol = optimize.least_squares(f, np.clip(u0, -2.999, 2.999), bounds=(-3.0, 3.0), method="trf",
                                 ftol=1e-14, xtol=1e-12, gtol=1e-14, max_nfev=400)
    return centre + sol.x * w


def design_by_matrix(source, overrides: Sequence[str] = (), *, sink_ft_s: float, spin_hz: float,
                     cone_deg: float, options: DesignOptions | None = None,
                     **given) -> DesignResult:
    """The wing that gives the targets the paper's way (see the module docstring); arguments as
    :func:`samara_mj.studies.design.newton.design` (of the options: method, bounds, fixed,
    workers for the matrices, progress, levels)."""
    return solve_design(_design, "matrix", source, overrides, (sink_ft_s, spin_hz, cone_deg),
                        options_of(DesignOptions, options, given))


def _design(pb: Problem) -> DesignResult:
    """:func:`design_by_matrix` once its inputs are checked (without the lift capacities)."""
    sp, t = pb.space, pb.targets
    ev = Evaluator(pb.base, pb.options.method)
    ranges = matrix_ranges(pb.base, t, sp)
    axes = {k: axis(k, *ranges[k], MATRIX[k]) for k in sp.free}
    res = matrix(pb, axes, workers=pb.options.workers)
    ev.solves += res.n_points
    firsts = candidates(res, t, 2)
    if not firsts:
        return pb.result(Status.FAILED, "no point of the matrix of solutions converged",
                         iterations=1, steady_solves=ev.solves)
    cell = np.array([(v.coord(float(axes[v.key][-1])) - v.coord(float(axes[v.key][0])))
                     / max(1, len(axes[v.key]) - 1) for v in sp.free_variables])
    found, fallback, fallback_wing, iterations = [], None, None, 0
    for i_best in firsts:
        ev.solved = []
        wing, r, level = _refine(pb, ev, res, axes, i_best, cell)
        iterations += level
        if meets(r, t):
            out = finish(pb, ev, wing, iterations=iterations, reference=r)
            if out.converged:
                found.append(out)
                continue
            if fallback is None or fallback.status is not Status.UNSTABLE:
                fallback, fallback_wing = out, wing
        elif fallback is None or (r is not None and fallback.nearest is not None
                                  and fallback.status is not Status.UNSTABLE):
            inaccurate = r is not None and meets(r, t, rtol=0.02, cone_atol_deg=1.0)
            fallback = pb.result(
                Status.INACCURATE if inaccurate else Status.FAILED,
                ("the interpolated wing misses the targets by more than "
                 f"{SINK_SPIN_RTOL:.1%} / {CONE_ATOL_DEG} deg (within 2 % / 1 deg)") if inaccurate
                else "the matrices did not lead to the targets", iterations=iterations,
                steady_solves=ev.solves, miss=tuple(scaled_miss(r, t)),
                nearest=Trial(Wing.of(wing), r))
    if found:
        return pick(pb, found, iterations=iterations, solves=ev.solves)
    if fallback.status is Status.UNSTABLE:
        pool = [{**sp.fixed, **{k: res.value(i, k) for k in sp.free}}
                for i in candidates(res, t, POOL_TRIES)]
        return stable_fallback(pb, ev, dataclasses.replace(fallback, iterations=iterations),
                               fallback_wing, pool)
    return dataclasses.replace(fallback, iterations=iterations, steady_solves=ev.solves,
                               wall_s=pb.elapsed())


def _refine(pb: Problem, ev: Evaluator, res, axes, i_best: int, cell):
    """Matrix levels on one branch from level-1 point i_best (cell : the first matrix's spacing
    in interpolation coordinates); returns (wing, its steady state, levels used)."""
    sp, t = pb.space, pb.targets
    r0 = res.points[i_best].result
    branch = r0.branch
    est = {"wing": {**sp.fixed, **{k: res.value(i_best, k) for k in sp.free}}, "r": r0,
           "m": scaled_miss(r0, t)}

    def consider(wing, r) -> None:
        m = scaled_miss(r, t)
        if r is not None and r.converged and r.branch == branch and np.sum(m**2) < np.sum(est["m"]**2):
            est.update(wing=dict(wing), r=r, m=m)

    keep = np.array([pt.result.converged and pt.result.branch == branch for pt in res.points])
    root = _interpolated_root(res, sp, axes, t, keep)
    if root is not None:
        wing = _wing(sp, root)
        consider(wing, ev.solve(wing, start=est["r"]))
    width = cell.copy()
    level = 1
    while level < pb.options.levels and not meets(est["r"], t, rtol=SINK_SPIN_RTOL / 10,
                                                  cone_atol_deg=CONE_ATOL_DEG / 10):
        level += 1
        centre = _coords(sp, est["wing"])
        local = {}
        for v, c, w in zip(sp.free_variables, centre, width):
            lo, hi = (v.coord(b) for b in sp.bounds[v.key])
            local[v.key] = v.value(np.linspace(max(lo, c - w), min(hi, c + w), MATRIX_FINE))
        before = dict(est["wing"])
        loc = matrix(pb, local, workers=pb.options.workers, start=est["r"],
                     chunk_points=LOCAL_CHUNK_POINTS)
        ev.solves += loc.n_points
        for pt in loc.points:
            consider({**sp.fixed, **{k: loc.value(pt.index, k) for k in sp.free}}, pt.result)
        keep = np.array([pt.result.converged and pt.result.branch == branch for pt in loc.points])
        root = _fitted_root(loc, sp, t, keep, centre, width)
        if root is not None:
            wing = _wing(sp, root)
            consider(wing, ev.solve(wing, start=est["r"]))
        if est["wing"] == before and root is None:
            break
        width = width / 3.0
    return est["wing"], est["r"], level


__all__ = ["MATRIX", "MATRIX_FINE", "design_by_matrix"]
