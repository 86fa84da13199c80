"""The direct design: Newton on the three targets over the steady solver.

The unknowns are the free wing variables, scaled (span / 2 in, ln of the tip mass, c.g. / 10 %
chord); the misses are relative (sink and spin to their targets, the cone to max(target, 5 deg));
the Jacobian is a forward difference of steady solves, each warm-started from the nearest
solution of the run; bounds keep the wing physical. The iteration is SciPy's bounded
trust-region Gauss-Newton (``least_squares``, method "trf"): with three free variables and a root
it is Newton's method with a step limit; with fewer free variables (some held fixed), or where
the targets cannot be met, it stops at the least-squares minimum of the scaled miss inside the
bounds, the nearest achievable descent, with the bounds that stopped it. The initial guesses come
from a coarse matrix of solutions over the free variables (the paper's way, coarsely): the best
few matrix points in turn, the best of each branch first.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Sequence

import numpy as np
from scipy import optimize

from samara_mj.core import units
from samara_mj.core.status import Status
from samara_mj.studies.options import options_of
from samara_mj.studies.sweep import execute, plan

from .common import (DesignOptions, DesignResult, Evaluator, Problem, Space, Targets, Trial,
                     finish, pick, scaled_miss, solve_design, stable_fallback)
from .variables import BY_KEY, Wing, wing_words

#: the Newton stops when every scaled miss is below this (far inside the acceptance)
MISS_TOL = 1e-6
#: the coarse matrix behind the initial guesses: points along span, tip mass, c.g.
COARSE = {"wing.span_in": 4, "wing.tip_mass_lbm": 3, "wing.tip_cg_pct_chord": 4}
#: tip mass of the matrices, as fractions of the centerbody mass (Table 1: 1-5 %)
MASS_FRACTIONS = (0.008, 0.06)
#: tip-mass c.g. of the matrices, % chord
CG_RANGE = (10.0, 40.0)
#: thrust coefficients T / (rho/2 V^2 pi R^2) bounding the matrix spans (Table-1 solutions 0.1-0.4)
THRUST_COEFFICIENTS = (0.6, 0.08)


def matrix_ranges(p, t: Targets, sp: Space) -> dict[str, tuple[float, float]]:
    """Ranges of the matrices of the free variables: spans from an actuator disc at the target
    sink with thrust coefficients THRUST_COEFFICIENTS, tip mass MASS_FRACTIONS of the
    centerbody, c.g. CG_RANGE; all clipped to the bounds. Where the estimate of a geometric
    variable lies outside its bounds, the end of the bounds it points to (a factor of 2); where
    the range of the c.g. is too narrow inside them, all of its bounds."""
    spans = []
    for ct in THRUST_COEFFICIENTS:
        radius = math.sqrt(2.0 * p.weight / (p.air_density * math.pi * ct * t.sink * t.sink))
        spans.append(units.m_to_in(radius - p.root_y))
    m1 = units.kg_to_lbm(p.body_mass)
    wanted = {
        "wing.span_in": (spans[0], spans[1]),
        "wing.tip_mass_lbm": (MASS_FRACTIONS[0] * m1, MASS_FRACTIONS[1] * m1),
        "wing.tip_cg_pct_chord": CG_RANGE,
    }
    out = {}
    for v in sp.free_variables:
        a, b = wanted[v.key]
        lo, hi = sp.bounds[v.key]
        a, b = min(max(a, lo), hi), min(max(b, lo), hi)
        if b - a < 0.05 * (hi - lo) and v.geometric:
            a, b = (max(lo, hi / 2.0), hi) if a >= hi else (lo, min(hi, 2.0 * lo))
        elif b - a < 0.05 * (hi - lo):
            a, b = lo, hi
        out[v.key] = (a, b)
    return out


def axis(key: str, lo: float, hi: float, n: int) -> np.ndarray:
    """n matrix values of `key` in [lo, hi]: geometric or evenly spaced, as the variable is."""
    if not BY_KEY[key].geometric:
        return np.linspace(lo, hi, n) if n > 1 else np.array([0.5 * (lo + hi)])
    return np.geomspace(lo, hi, n) if n > 1 else np.array([math.sqrt(lo * hi)])


def matrix(pb: Problem, axes: Mapping[str, np.ndarray], *, workers, start=None,
           chunk_points: int = 100):
    """A SweepResult over the free variables (the fixed ones as overrides; no stability)."""
    sp = pb.space
    fixed = [f"{k}={v!r}" for k, v in sp.fixed.items()]
    vary = [(k, tuple(float(x) for x in axes[k])) for k in sp.free]
    last = sp.free[-1]
    mid = float(axes[last][len(axes[last]) // 2])
    pl = plan(pb.source, list(pb.overrides) + fixed, vary, method=pb.options.method,
              title="design matrix", start_value=mid, start=start, chunk_points=chunk_points,
              stability="none")
    return execute([pl], workers=workers, progress=pb.options.progress,
                   label="design matrix")[0]


def candidates(res, t: Targets, n: int) -> list[int]:
    """Up to n converged matrix points to start from, best (smallest miss) first, the best of
    each branch of solutions before the second best of any (the targets may be met on either)."""
    miss = np.array([scaled_miss(pt.result, t) for pt in res.points])
    order = [int(i) for i in np.argsort(np.sum(miss**2, axis=1), kind="stable")
             if res.points[i].result.converged]
    firsts, seen = [], set()
    for i in order:
        if res.points[i].result.branch not in seen:
            seen.add(res.points[i].result.branch)
            firsts.append(i)
    rest = [i for i in order if i not in firsts]
    return (firsts + rest)[:n]


def _newton(ev: Evaluator, sp: Space, z0, q0, t: Targets, *, h: float = 1e-4,
            max_nfev: int = 30) -> dict:
    """Bounded trust-region Newton (least_squares 'trf') on the scaled misses from z0.

    Every steady solve is warm-started from the nearest solution of this run, and the run stays
    on the branch of solutions of its start: a solve that lands on the other branch (past a
    fold of this one) counts as a failed one, so that the iteration goes around the fold.
    """
    lo, hi = sp.z_bounds()
    cache: dict[tuple, tuple[np.ndarray, Any]] = {}
    mine: list[tuple[np.ndarray, Any]] = []
    state = {"q": q0, "branch": None}

    def evaluate(z):
        key = tuple(np.round(z, 15))
        if key in cache:
            return cache[key]
        wing = sp.to_x(z)
        if state["q"] is not None:
            start, state["q"] = state["q"], None
        elif mine:
            start = mine[int(np.argmin([float(np.sum((zz - z) ** 2)) for zz, _ in mine]))][1]
        else:
            start = "nearest"
        r = ev.solve(wing, start=start)
        if r is not None and r.converged:
            if state["branch"] is None:
                state["branch"] = r.branch
            if r.branch == state["branch"]:
                mine.append((np.array(z, dtype=float), r))
            else:
                r = None  # the other branch: no derivative across the fold
        m = scaled_miss(r, t)
        cache[key] = (m, r)
        return m, r

    def jac(z):
        f0, r0 = evaluate(z)
        J = np.zeros((3, z.size))
        for j in range(z.size):
            for sgn in (1.0, -1.0):
                step = sgn * h
                if not (lo[j] <= z[j] + step <= hi[j]):
                    continue
                zz = z.copy()
                zz[j] += step
                fj, rj = evaluate(zz)
                if rj is None or (r0 is not None and np.max(np.abs(fj - f0)) > 0.05):
                    continue
                J[:, j] = (fj - f0) / step
                break
        return J

    # in coordinates relative to the start, so that the first trust region is one unit of the
    # scaled unknowns (2 in of span, a factor e of tip mass, 10 % chord), not |z0|
    sol = optimize.least_squares(lambda w: evaluate(z0 + w)[0], np.zeros(z0.size),
                                 jac=lambda w: jac(z0 + w), bounds=(lo - z0, hi - z0),
                                 method="trf", x_scale=1.0, ftol=1e-14, xtol=1e-12, gtol=1e-14,
                                 max_nfev=max_nfev)
    z = z0 + sol.x
    m, r = evaluate(z)
    return {"z": z, "miss": m, "result": r, "cost": float(np.sum(m**2)),
            "iterations": int(sol.njev or 0), "active_mask": sol.active_mask}


def _active(sp: Space, z, mask) -> tuple[str, ...]:
    lo, hi = sp.z_bounds()
    out = []
    for i, k in enumerate(sp.free):
        at_lo = mask[i] < 0 or abs(z[i] - lo[i]) <= 1e-7 * max(1.0, abs(lo[i]))
        at_hi = mask[i] > 0 or abs(z[i] - hi[i]) <= 1e-7 * max(1.0, abs(hi[i]))
        if at_lo or at_hi:
            b = sp.bounds[k][0 if at_lo else 1]
            out.append(f"{k} {'lower' if at_lo else 'upper'} bound {b:.6g}")
    return tuple(out)


def design(source, overrides: Sequence[str] = (), *, sink_ft_s: float, spin_hz: float,
           cone_deg: float, options: DesignOptions | None = None, **given) -> DesignResult:
    """The wing whose steady descent has the targets (direct Newton).

    source, overrides : the configuration (its wing keys, if any, are ignored: the design finds
    them). sink_ft_s, spin_hz, cone_deg : targets. options : a :class:`DesignOptions` (method,
    bounds, fixed, workers for the coarse matrix, progress, start, max_starts), or its fields as
    keywords (``design(..., fixed={"wing.span_in": 8.0})``). max_starts matrix points are tried
    (as many again where only unstable wings meet the targets; then the nearest stable wing is
    searched, see :func:`.common.stable_fallback`). Where more than one wing gives the targets,
    the one with the smallest span is returned, the others listed in ``alternatives``.

    Raises ConfigError / ValueError on bad input (TypeError on an unknown option); every other
    outcome is a DesignResult.
    """
    return solve_design(_design, "newton", source, overrides, (sink_ft_s, spin_hz, cone_deg),
                        options_of(DesignOptions, options, given))


def _design(pb: Problem) -> DesignResult:
    """:func:`design` once its inputs are checked (without the lift capacities)."""
    sp, t, o = pb.space, pb.targets, pb.options
    ev = Evaluator(pb.base, o.method)
    lo, hi = sp.z_bounds()
    starts: list[tuple[np.ndarray, Any]] = []
    pool: list[dict] = []  # converged matrix wings, best first: the far ends toward stability
    extra = 0
    if o.start is not None:
        guess = {**sp.fixed, **{k: float(v) for k, v in dict(o.start).items() if k in sp.free}}
        missing = [k for k in sp.free if k not in guess]
        if missing:
            raise ValueError(f"start: give {', '.join(missing)}")
        starts.append((np.clip(sp.to_z(guess), lo, hi), None))
    else:
        ranges = matrix_ranges(pb.base, t, sp)
        axes = {k: axis(k, *ranges[k], COARSE[k]) for k in sp.free}
        res = matrix(pb, axes, workers=1 if o.workers is None else o.workers)
        extra = res.n_points
        # the first max_starts; where only unstable wings come of them, as many again
        for n, i in enumerate(candidates(res, t, res.n_points)):
            wing = {**sp.fixed, **{k: res.value(i, k) for k in sp.free}}
            if n < 2 * max(1, o.max_starts):
                starts.append((sp.to_z(wing), res.points[i].result))
            pool.append(wing)
        if not starts:
            return pb.result(Status.FAILED, "no point of the coarse matrix of solutions "
                             "converged; give a start", iterations=0, steady_solves=extra)
    best, other, other_wing, found, iterations = None, None, None, [], 0
    for n, (z0, q0) in enumerate(starts):
        if n >= max(1, o.max_starts) and (found or other is None
                                          or other.status is not Status.UNSTABLE):
            break  # the extra starts only look for a stable wing where unstable ones met them
        z0 = np.clip(z0, lo + 1e-12 * np.abs(lo), hi - 1e-12 * np.abs(hi))
        ev.solved = []  # warm starts from this run's own solutions only (one branch)
        run = _newton(ev, sp, z0, q0, t)
        iterations += run["iterations"]
        if np.max(np.abs(run["miss"])) <= MISS_TOL:
            wing = sp.to_x(run["z"])
            res_ = finish(pb, ev, wing, iterations=iterations, reference=run["result"])
            if res_.converged:
                found.append(res_)
            elif other is None or (res_.status is Status.UNSTABLE
                                   and other.status is not Status.UNSTABLE):
                other, other_wing = res_, wing
            continue
        if best is None or run["cost"] < best["cost"]:
            best = run
    ev.solves += extra
    if found:
        return pick(pb, found, iterations=iterations, solves=ev.solves)
    if other is not None:
        other = dataclasses.replace(other, iterations=iterations)
        if other.status is Status.UNSTABLE:
            return stable_fallback(pb, ev, other, other_wing, pool)
        return dataclasses.replace(other, steady_solves=ev.solves, wall_s=pb.elapsed())
    wing = sp.to_x(best["z"])
    if best["result"] is None or not best["result"].converged:
        return pb.result(Status.FAILED, "no lunar rotation found along the way to the targets",
                         iterations=iterations, steady_solves=ev.solves,
                         nearest=Trial(Wing.of(wing), None))
    active = _active(sp, best["z"], best["active_mask"])
    r = best["result"]
    stopped = ("stopped by " + "; ".join(active)) if active else (
        "no bound active: a local minimum of the miss" + (" with fixed " + ", ".join(sp.fixed)
                                                           if sp.fixed else ""))
    miss = best["miss"]
    msg = (f"targets unreachable; nearest achievable descent: sink "
           f"{units.m_s_to_ft_s(r.sink_rate):.4g} ft/s ({miss[0]:+.1%}), spin "
           f"{units.rad_s_to_hz(r.spin_rate):.4g} Hz ({miss[1]:+.1%}), cone "
           f"{units.rad_to_deg(r.cone_angle):.4g} deg at {wing_words(wing)}; {stopped}")
    return pb.result(Status.UNREACHABLE, msg, iterations=iterations, steady_solves=ev.solves,
                     miss=tuple(float(x) for x in miss), active_bounds=active,
                     nearest=Trial(Wing.of(wing), r))


__all__ = ["COARSE", "MISS_TOL", "axis", "candidates", "design", "matrix", "matrix_ranges"]
