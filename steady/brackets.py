"""The steady states on a walked family: the spin torque's roots, bracketed and polished.

Step 3 of the branch search (:mod:`samara_mj.steady.solve`): every sign change of the spin torque
G3 along a walk is a steady state, polished to round-off by the full 11-unknown Newton, kept
inside its pair of points (a start found there by regula falsi where the Newton leaves it), the
pair split around a root that crosses the other way, and held-spin points put into a dip of the
spin torque (:func:`polish_walk`).
"""
from __future__ import annotations

import math

import numpy as np

from samara_mj.core.lunar import spin_of
from samara_mj.core.params import Params

from .continuation import Family, FamilyPoint, _held, _tangent
from .newton import system_newton

#: a point where the spin torque comes closer to zero than DIP_RATIO of both its neighbours'
#: without changing sign is a dip: a close pair of steady states may lie inside it, between the
#: walk's points; DIP_POINTS held-spin points, evenly spaced in spin, look inside
DIP_RATIO, DIP_POINTS = 0.5, 8


#: regula-falsi steps over held-spin points that confine a root to the walk's bracket, where
#: the Newton from the bracket's interpolated start leaves it
BRACKET_STEPS = 8


def _held_point(fam: Family, q: np.ndarray, spin: float) -> FamilyPoint | None:
    """The family's point at `spin` (rad/s) settled from q (11,) (:func:`_held`), or None."""
    x = _held(fam, q, spin)
    return None if x is None else fam.point(fam.u(x))


def _bracket_pairs(points) -> list[tuple[FamilyPoint, FamilyPoint]]:
    """The consecutive pairs of points, one taut, between which the spin torque changes sign."""
    return [(a, b) for a, b in zip(points[:-1], points[1:])
            if (a.g3 > 0.0) != (b.g3 > 0.0) and (a.taut or b.taut)]


def _dip_pairs(fam: Family, walk) -> list[tuple[FamilyPoint, FamilyPoint]]:
    """Brackets inside the walk's dips: held-spin points between each dip's neighbours, and the
    sign changes among them."""
    pairs = []
    for a, b, c in zip(walk[:-2], walk[1:-1], walk[2:]):
        if ((a.g3 > 0.0) != (b.g3 > 0.0) or (b.g3 > 0.0) != (c.g3 > 0.0)
                or not (a.taut or b.taut or c.taut)
                or abs(b.g3) >= DIP_RATIO * min(abs(a.g3), abs(c.g3))):
            continue
        inside = [a]
        for k in range(1, DIP_POINTS + 1):
            spin = a.spin + k / (DIP_POINTS + 1) * (c.spin - a.spin)
            near, far = (a, b) if (spin - b.spin) * (a.spin - b.spin) > 0.0 else (b, c)
            w = (spin - near.spin) / (far.spin - near.spin)
            pt = _held_point(fam, near.q + w * (far.q - near.q), spin)
            if pt is not None:
                inside.append(pt)
        pairs.extend(_bracket_pairs(sorted(inside + [b, c], key=lambda pt: pt.spin
                                           * math.copysign(1.0, c.spin - a.spin))))
    return pairs


def _confined(fam: Family, a: FamilyPoint, b: FamilyPoint) -> FamilyPoint | None:
    """A start for the Newton inside the bracket a, b (the spin torque of opposite signs): the
    held-spin point of the least spin torque after BRACKET_STEPS steps of regula falsi (the
    Illinois rule) on the spin; None where a held-spin point does not settle."""
    lo, hi, glo, ghi, kept = a, b, a.g3, b.g3, 0
    best = None
    for _ in range(BRACKET_STEPS):
        w = glo / (glo - ghi)
        pt = _held_point(fam, lo.q + w * (hi.q - lo.q), lo.spin + w * (hi.spin - lo.spin))
        if pt is None:
            break
        if best is None or abs(pt.g3) < abs(best.g3):
            best = pt
        if (pt.g3 > 0.0) == (glo > 0.0):
            lo, glo = pt, pt.g3
            ghi, kept = (ghi * 0.5 if kept == 1 else ghi), 1  # hi kept twice: halve its weight
        else:
            hi, ghi = pt, pt.g3
            glo, kept = (glo * 0.5 if kept == -1 else glo), -1
    return best


def _within(q: np.ndarray, a: FamilyPoint, b: FamilyPoint) -> bool:
    """Whether the spin of q (11,) lies between those of a and b (to 1e-9 of it)."""
    spin, margin = spin_of(q), 1e-9 * max(a.spin, b.spin)
    return min(a.spin, b.spin) - margin <= spin <= max(a.spin, b.spin) + margin


def _reversed(fam: Family, q: np.ndarray, a: FamilyPoint, b: FamilyPoint) -> bool:
    """Whether the spin torque crosses zero at the root q (11,) the other way from the bracket
    a, b (from a's sign at a's spin to b's at b's): then the bracket holds at least one more
    root on each side of q. The crossing's direction is that of G3 along the family's tangent
    at q (one forward-difference Jacobian); False for a system without a compiled one."""
    if not hasattr(fam.system, "jacobian"):
        return False
    u = fam.u(q)
    J = fam.compiled_jac(q)
    t = _tangent(J[fam.rows], np.eye(11)[2])
    if t is None or not np.all(np.isfinite(J[2])):
        return False
    dspin = spin_of(fam.q(u + 1e-6 * t)) - spin_of(fam.q(u - 1e-6 * t))
    return (float(J[2] @ t) * dspin > 0.0) != ((b.g3 - a.g3) * (b.spin - a.spin) > 0.0)


#: how many times a bracket is split around a root that crosses the other way (:func:`_reversed`)
SPLITS = 2


def polish_walk(p: Params, walk, sub, *, tol: float, max_iter: int):
    """The roots of one walk, polished on `sub`: ([(start, Newton result or None, why not)], the
    evaluations spent outside those Newtons). One Newton for each pair of points, one taut,
    between which the spin torque changes sign, and for each such pair inside a dip (a close
    pair of roots the walk stepped over, :func:`_dip_pairs`). Where the Newton from a pair's
    interpolated start converges outside the pair (to the next root, say), a start confined to
    it (:func:`_confined`) is polished as well; what the first one found is kept. Where a root
    crosses the other way from its pair (:func:`_reversed`: an odd number of further roots on
    each side), the pair is split there, held-spin points just beside the root closing each
    part, up to SPLITS times."""
    fam = Family(p, sub)
    found = []
    pairs = [(a, b, 0) for a, b in _bracket_pairs(walk) + _dip_pairs(fam, walk)]
    while pairs:
        a, b, splits = pairs.pop(0)
        w = a.g3 / (a.g3 - b.g3)
        qs = a.q + w * (b.q - a.q)
        try:
            r = system_newton(sub, qs, p, tol=tol, max_iter=max_iter)
        except FloatingPointError as err:  # the residual is not finite there
            found.append((qs, None, str(err)))
            continue
        found.append((qs, r, ""))
        if not r.converged:
            continue
        if not _within(r.x, a, b):
            start = _confined(fam, a, b)
            if start is None:
                continue
            try:
                r = system_newton(sub, start.q, p, tol=tol, max_iter=max_iter)
            except FloatingPointError:
                continue
            if not (r.converged and _within(r.x, a, b)):
                continue
            found.append((start.q, r, ""))
        if splits >= SPLITS or not _reversed(fam, r.x, a, b):
            continue
        spin = spin_of(r.x)
        for end in (a, b):  # a held-spin point 0.2 % of the spin from the root, toward each end
            pt = _held_point(fam, r.x, spin + math.copysign(2e-3 * spin, end.spin - spin))
            if pt is not None and (pt.g3 > 0.0) != (end.g3 > 0.0) and _within(pt.q, a, b):
                pairs.append((end, pt, splits + 1))
    return found, fam.nfev


__all__ = ["BRACKET_STEPS", "DIP_POINTS", "DIP_RATIO", "SPLITS", "polish_walk"]
