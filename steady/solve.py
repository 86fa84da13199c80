"""Steady lunar rotation: the branch search, the warm solve, and the choice of the answer.

The residual function is supplied by the caller (the paper's equations or MuJoCo's), so both
methods share everything here and the damped Newton of :mod:`samara_mj.steady.newton`.

Cold solve: the branch search, in three steps, each a module of its own.

1. A first equilibrium of the wing at a held spin (:mod:`samara_mj.steady.seeds`).
2. From there the one-parameter family of equilibria at held spin is followed both ways by
   pseudo-arclength continuation (:mod:`samara_mj.steady.continuation`; compiled for the
   paper's system in :mod:`samara_mj.steady.walk`).
3. Every sign change of the spin torque along the family is a steady state, polished to
   round-off by the full 11-unknown Newton (:mod:`samara_mj.steady.brackets`).

Each walk and each walk's polish starts its in-flow afresh, so the search's result does not depend
on what ran before it. (Sharing its parts with a second thread gains less than a thread's code
would have to pay for: benchmarks/steady.py measures it against one thread.)

A root counts as a solution only with all four cords taut, positive spin and the residual at the
tolerance (:func:`samara_mj.steady.result.invalid`). The caller
(:func:`samara_mj.steady.steady_state`) then computes the stability of each and answers with the
stable one a release reaches (:func:`select`).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from samara_mj.core.lunar import adapt_start, first_guess_rates, release_rates, spin_of
from samara_mj.core.params import Params
from samara_mj.core.status import Status

from .continuation import Family, FamilyPoint, Walked, trace
from .newton import system_newton
from .result import (ADVICE, STALL_ALPHA, TOLERANCE, SolveCounts, SteadyResult, failure,
                     flag_extension, invalid, report, x_scale)
from .brackets import polish_walk
from .seeds import SEED_SPINS, equilibria

#: spin range of the branch search, as tip-speed ratios (spin x rotor radius / first-guess sink)
TIP_SPEED_RATIO_RANGE = (0.15, 15.0)


@dataclass(frozen=True)
class BranchSearch:
    """What the branch search found: the polished steady states (valid ones, lowest spin first),
    the family points walked (each walk down then up), the evaluations, why each walk stopped
    each way ((down, up) per walk), and a message."""

    roots: tuple[np.ndarray, ...]
    family: tuple[FamilyPoint, ...]
    nfev: int
    ends: tuple[tuple[str, str], ...]
    message: str
    rejected: tuple[tuple[np.ndarray, Status, str], ...] = ()
    iterations: tuple[int, ...] = ()  # of each root's Newton


def branch_search(p: Params, system, *, tol: float = TOLERANCE,
                  max_iter: int = 40) -> BranchSearch:
    """Every steady state on the held-spin families of `p` (steps 1-3 of the module docstring):
    each first equilibrium not on a family already walked starts a walk of its own."""
    evaluate = system.raw_residual
    fam = Family(p, system)
    _, guess_sink = first_guess_rates(p)
    spin_range = tuple(r * guess_sink / p.rotor_radius for r in TIP_SPEED_RATIO_RANGE)
    nfev = 0
    walks: list[list[FamilyPoint]] = []
    walked = Walked()  # the walks' points in the family's coordinates
    ends: list[tuple[str, str]] = []

    fresh = getattr(system, "fresh", lambda: system)  # a copy with its own in-flow memory

    def walk_from(q0, direction, walked):
        family = Family(p, fresh())
        points, why = trace(family, q0, direction, spin_range, walked)
        return points, why, family.nfev

    for q0, n in equilibria(p, system):
        nfev += n
        if q0 is None or walked.near(fam.u(q0)):
            continue
        (down, why_down, n_down), (up, why_up, n_up) = (walk_from(q0, d, walked)
                                                        for d in (-1.0, 1.0))
        nfev += n_down + n_up
        walks.append(down[::-1] + up[1:])
        walked = walked.add(fam.u_of_points(walks[-1]))
        ends.append((why_down, why_up))
    # each walk's roots polished on a system of its own, its in-flow started afresh
    polished = [polish_walk(p, w, fresh(), tol=tol, max_iter=max_iter) for w in walks]
    if not walks:
        hz = ", ".join(f"{f * first_guess_rates(p)[0] / (2 * math.pi):.0f}" for f in SEED_SPINS)
        return BranchSearch((), (), nfev, (), "the wing found no equilibrium with the "
                            f"weight carried at any trial spin ({hz} Hz)")
    roots, rejected = [], []
    iterations: dict[int, int] = {}
    nfev += sum(extra for _, extra in polished)
    for qs, r, why in (f for found, _ in polished for f in found):
        if r is None:
            rejected.append((qs, Status.STALLED, why))
            continue
        nfev += r.nfev
        if not r.converged:
            rejected.append((r.x, r.status, r.message))
            continue
        bad = invalid(p, evaluate, r.x)
        if bad is not None:
            rejected.append((r.x, *bad))
            continue
        if all(abs(spin_of(r.x) - spin_of(o)) > 1e-6 * spin_of(r.x) for o in roots):
            roots.append(r.x)
            iterations[len(roots) - 1] = r.iterations
    order = sorted(range(len(roots)), key=lambda i: spin_of(roots[i]))
    family = tuple(pt for w in walks for pt in w)
    spans = ", ".join(f"{w[0].spin / (2 * math.pi):.1f}-{w[-1].spin / (2 * math.pi):.1f} Hz"
                      for w in walks)
    return BranchSearch(tuple(roots[i] for i in order), family, nfev,
                        tuple(ends), f"{len(roots)} steady state(s) on the held-spin "
                        f"famil{'y' if len(walks) == 1 else 'ies'} walked ({spans})",
                        tuple(rejected), tuple(iterations[i] for i in order))


def select(p: Params, states: list[SteadyResult], family: tuple[FamilyPoint, ...]
           ) -> SteadyResult | None:
    """The stable state a release reaches, or None when none is stable.

    The release spins up or down as the spin torque at its spin pushes it along the family (up
    where G3 > 0), and settles at the first stable state it meets that way; failing one that
    way, the nearest stable state the other way.
    """
    stable = [s for s in states if s.stable]
    if not stable:
        return None
    if len(stable) == 1:
        return stable[0]
    spin0 = release_rates(p)[0]
    g = None
    if family:
        nearest = min(family, key=lambda pt: abs(math.log(pt.spin / spin0)))
        g = nearest.g3 if nearest.spin <= spin0 * 1.5 else family[0].g3
    up = g is None or g > 0.0 or spin0 < min(s.spin_rate for s in stable)
    ahead = [s for s in stable if (s.spin_rate >= spin0) == up]
    pool = ahead if ahead else stable
    return min(pool, key=lambda s: abs(s.spin_rate - spin0))


def warm_solve(p: Params, system, method: str, start, *,
               tol: float = TOLERANCE, max_iter: int = 40) -> SteadyResult | None:
    """Newton from a neighbouring solution (a SteadyResult, whose geometry is carried over, or q);
    the checked result, or None when it does not give a valid solution."""
    t0 = time.perf_counter()
    if isinstance(start, SteadyResult):
        q0 = start.q if start.params is None else adapt_start(start.q, start.params, p)
    else:
        q0 = np.asarray(start, dtype=float)
    if q0.shape != (11,):
        raise ValueError(f"start: expected 11 unknowns, got shape {q0.shape}")
    if not np.all(np.isfinite(q0)):
        return None
    try:
        r = system_newton(system, q0, p, tol=tol, max_iter=max_iter, reuse_jacobian=True)
    except FloatingPointError:  # the residual is not finite at the start
        return None
    evaluate = system.raw_residual
    if not r.converged or invalid(p, evaluate, r.x) is not None:
        return None
    res = report(p, method, evaluate, r.x, converged=True, status=Status.CONVERGED,
                 message=f"{r.message} from a warm start",
                 counts=SolveCounts(r.iterations, r.nfev, r.residual_norm,
                                    time.perf_counter() - t0, r.log))
    return flag_extension(p, dataclasses.replace(res, warm=True))


def polish(p: Params, system, method: str, q, *, nfev: int,
           iterations: int, t0: float, message: str, tol: float = TOLERANCE) -> SteadyResult:
    """The result of a root found by the branch search (already polished by `iterations` of
    Newton: checked here once more), counted."""
    r = system_newton(system, q, p, tol=tol, max_iter=4)
    res = report(p, method, system.raw_residual, r.x, converged=r.converged, status=r.status,
                 message=message,
                 counts=SolveCounts(iterations + r.iterations, nfev + r.nfev, r.residual_norm,
                                    time.perf_counter() - t0, r.log))
    return flag_extension(p, res)


__all__ = ["ADVICE", "BranchSearch", "FamilyPoint", "STALL_ALPHA", "SteadyResult",
           "TIP_SPEED_RATIO_RANGE", "TOLERANCE", "branch_search", "equilibria", "failure", "invalid", "polish", "report",
           "select", "warm_solve", "x_scale"]
