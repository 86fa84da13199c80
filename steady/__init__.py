"""Steady lunar rotation: the paper's iteration, the MuJoCo Newton, the branches and their stability.

:func:`steady_state` is what ``samara steady`` answers: without a start it searches every steady
branch (:func:`samara_mj.steady.solve.branch_search`), computes the stability of each from the
continuous dynamics (:func:`samara_mj.steady.linear.linear_stability`; the drop's one-revolution
map, :func:`samara_mj.steady.stability.stability`, is the check beside it) and returns the stable
one a release reaches; with
a start (a neighbouring solution) it is a warm Newton that stays on the start's branch.
"""
from __future__ import annotations

import dataclasses
import time

from samara_mj.core.choices import STEADY_METHODS
from samara_mj.core.lunar import Q_NAMES, Q_UNITS
from samara_mj.core.params import Params
from samara_mj.core.status import Status

from . import mujoco_newton, paper
from .solve import (SteadyResult, branch_search, failure, polish, select, warm_solve)
from .linear import linear_stability
from .stability import StabilityResult

#: the stability every answer carries: the continuous dynamics' eigenvalues
stability = linear_stability

METHODS = STEADY_METHODS


def _system(p: Params, method: str):
    if method == "paper":
        return paper.system(p)
    if method == "mujoco":
        return mujoco_newton.system(p)
    raise ValueError(f"method: expected one of {METHODS}, got {method!r}")


def _with_stability(p: Params, r: SteadyResult) -> SteadyResult:
    t0 = time.perf_counter()
    st = stability(p, r)
    # its time is its whole call, the release of its own MuJoCo model included (not the solve's)
    st = dataclasses.replace(st, wall_s=time.perf_counter() - t0)
    return dataclasses.replace(r, stability=st)


def steady_branches(p: Params, *, method: str = "paper", with_stability: bool = True,
                    system=None) -> tuple[list[SteadyResult], object]:
    """Every steady state the branch search finds (lowest spin first), each with its stability
    (unless with_stability is False), and the search record (family walked, why it ended).
    system : the method's packed system of `p`, when the caller has built it already."""
    t0 = time.perf_counter()
    sys_ = _system(p, method) if system is None else system
    search = branch_search(p, sys_)
    states = []
    for q, its in zip(search.roots, search.iterations):
        r = polish(p, sys_, method, q, nfev=search.nfev,
                   iterations=its, t0=t0, message=search.message)
        if r.converged:
            states.append(_with_stability(p, r) if with_stability else r)
    return states, search


def steady_state(p: Params, *, method: str = "paper", start=None, with_stability: bool | None = None,
                 max_iter: int = 40, cold: bool = True) -> SteadyResult:
    """Steady lunar rotation of configuration `p` (SI :class:`~samara_mj.core.params.Params`).

    method : "paper" (our equations, the paper's iteration) or "mujoco" (Newton on mj_forward).
    start : a previous SteadyResult or q (11,) to warm-start from: a Newton that stays on the
        start's branch (a sweep's continuation, a design's trial); when it fails the cold search
        runs. Without a start, the cold search: every branch, each with its stability, and the
        answer is the stable state a release reaches (status UNSTABLE, converged False, the
        states in ``branches``, when none is stable).
    with_stability : compute the stability of the answer (default: yes for a cold solve, no for
        a warm one; a cold solve without it answers by the spin torque alone).
    cold : with a start, fall back to the cold search when the warm Newton fails (False: report
        the failure, status NO_START, without searching).
    """
    t0 = time.perf_counter()
    sys_ = _system(p, method)
    if start is not None:
        warm = warm_solve(p, sys_, method, start, max_iter=max_iter)
        if warm is not None:
            return _with_stability(p, warm) if with_stability else warm
        if not cold:
            return failure(p, method, sys_.raw_residual, Status.NO_START,
                           "no lunar rotation continued from the start (no cold search run)",
                           t0=t0)
    want = True if with_stability is None else with_stability
    # (a system a warm start has used carries its in-flow memory: the search starts afresh)
    states, search = steady_branches(p, method=method, with_stability=want,
                                     system=sys_ if start is None else None)
    wall = time.perf_counter() - t0 - sum(s.stability.wall_s for s in states if s.stability)
    if not states:
        why = search.message
        if search.rejected:  # the spin torque changes sign, but no root gave a solution
            q, status, msg = search.rejected[0]
            return failure(p, method, sys_.raw_residual, status,
                           f"no lunar rotation: the spin torque changes sign "
                           f"{len(search.rejected)} time(s) on the held-spin family, and no "
                           f"root gave a solution ({msg})", q=q, nfev=search.nfev, t0=t0)
        return failure(p, method, sys_.raw_residual, Status.NO_START,
                       f"no lunar rotation: {why}", nfev=search.nfev, t0=t0)
    if want:
        chosen = select(p, states, search.family)
    else:
        chosen = select(p, [dataclasses.replace(s, stability=_AlwaysStable) for s in states],
                        search.family)
        chosen = next(s for s in states if s.spin_rate == chosen.spin_rate)
    states = tuple(states)
    if chosen is None:
        listed = "; ".join(f"{s.spin_rate / 6.283185307179586:.2f} Hz ({s.branch}): "
                           f"{s.stability.least_damped.describe()}" for s in states)
        res = failure(p, method, sys_.raw_residual, Status.UNSTABLE,
                      f"no stable lunar rotation: {len(states)} steady state(s), all unstable "
                      f"({listed})", q=states[0].q, nfev=search.nfev, t0=t0, branches=states)
        return dataclasses.replace(res, wall_s=wall)
    others = len(states) - 1
    msg = ("the stable state a release reaches" if want else
           "the state a release reaches by the spin torque (stability not computed)")
    msg += (f"; {others} other steady state(s) (samara steady --branches)" if others else
            "; the only steady state found")
    return dataclasses.replace(chosen, message=msg, branches=states, wall_s=wall)


class _AlwaysStable:  # stand-in stability for a selection by the spin torque alone
    stable = True
    wall_s = 0.0


__all__ = ["METHODS", "Q_NAMES", "Q_UNITS", "StabilityResult", "SteadyResult", "linear_stability",
           "stability",
           "steady_branches", "steady_state"]
