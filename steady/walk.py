"""The held-spin family's pseudo-arclength continuation, compiled: the predictor, the corrector,
the stretch rules that end a walk, and the walk's loop.

The Python loop beside it (:func:`samara_mj.steady.continuation.trace`) takes the same steps on a
system without these kernels, and crosses the kinks this loop hands back.
"""
from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numba
import numpy as np

from samara_mj.core import cords
from samara_mj.core.layout import O_SIZE, slots
from samara_mj.core.lunar import lunar_state_parts

from .dense import lu_solve, null_vector
from .equations import S, fd_jacobian, scaled_residual_into


class WalkEnd(IntEnum):
    """Why a walk ended (the messages are :data:`samara_mj.steady.continuation.WALK_ENDS`)."""

    STEPS = 0          # the step limit
    COLLAPSED = 1      # both edge cords slack
    RANGE = 2          # the spin left the search's range
    SINGULAR = 3       # the tangent's system is singular
    KINK = 4           # no step corrects: the caller crosses it
    SLACK = 5          # too many points in a row with a slack cord
    SLACK_FALLING = 6  # ... and the spin falling
    JOINED = 7         # on a family walked before


class WalkSettings(NamedTuple):
    """What a walk holds fixed: the family's coordinate sizes fscale (11,) and residual rows
    (int64), the corrector's tol (scaled residual) and max_iter, the step's least and largest
    arclength, the spin range [spin_lo, spin_hi] (rad/s), the stretch rules' limits (int64 (4,),
    :func:`stretch_end`) and the join distance (family coordinates, :func:`walk_distance`)."""

    fscale: np.ndarray
    rows: np.ndarray
    tol: float
    max_iter: int
    step_min: float
    step_max: float
    spin_lo: float
    spin_hi: float
    limits: np.ndarray
    join_distance: float


class WalkPoints(NamedTuple):
    """The points a walk writes, one row each: q (n, 11), spin (n,) rad/s, g3 (n,) the scaled spin
    torque, taut (n,) all four cords taut, collapsed (n,) both edge cords slack, depth (n,) the
    slack's depth (:func:`slack_depth`)."""

    q: np.ndarray
    spin: np.ndarray
    g3: np.ndarray
    taut: np.ndarray
    collapsed: np.ndarray
    depth: np.ndarray


def new_points(n: int) -> WalkPoints:
    """Room for n points of a walk."""
    return WalkPoints(np.empty((n, 11)), np.empty(n), np.empty(n), np.empty(n, dtype=np.bool_),
                      np.empty(n, dtype=np.bool_), np.empty(n))


#: a walk's stretch (float (ST_SIZE,), :func:`new_stretch`): points in a row with a slack cord,
#: the spin (rad/s) of the last taut point (the first point's while none has been taut), whether
#: a point has been taut, points in a row on the walks done before, and the slack's deepest
#: depth in the slack stretch so far (the least relative cord stretch, :func:`slack_depth`; NaN
#: while the cords are taut)
ST, ST_SIZE = slots("ST", (("SLACK", 1), ("SPIN", 1), ("TAUT", 1), ("JOINED", 1), ("DEPTH", 1)))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def family_correct(up, t, J, walk, packed, memory):
    """The continuation's corrector, compiled: Newton with Broyden's updates onto the held-spin
    family from the predicted point up (11,) in the family's coordinates (q = u walk.fscale, with
    q[2] = exp(u[2])), on the plane through up normal to the tangent t (11,), to walk.tol in at
    most walk.max_iter iterations (:class:`WalkSettings`); J (len(walk.rows), 11) the family
    Jacobian to start from (updated in place). Returns (iterations, u, full residual) with
    iterations -1 where it failed."""
    fscale, rows, tol, max_iter = walk.fscale, walk.rows, walk.tol, walk.max_iter
    m = rows.size
    n = up.size
    un = up.copy()
    q = np.empty(11)
    out = np.empty(O_SIZE)
    gbuf = np.empty(11)

    def resid(u):  # (its scaled residual, in the one buffer: what is returned is the last)
        family_q(u, fscale, q)
        return scaled_residual_into(q, packed, memory, 1.0, out, gbuf)

    g = resid(un)
    f = np.empty(m)
    for i in range(m):
        f[i] = g[rows[i]]
    A = np.empty((m + 1, n))
    b = np.empty(m + 1)
    du = np.empty(n)
    for it in range(max_iter + 1):
        worst = 0.0
        for i in range(m):
            if not math.isfinite(f[i]):
                return -1, un, g
            worst = max(worst, abs(f[i]))
        if worst <= tol:
            return it, un, g
        if it == max_iter:
            return -1, un, g
        A[:m] = J
        A[m] = t
        for i in range(m):
            b[i] = -f[i]
        acc = 0.0
        for j in range(n):
            acc += t[j] * (un[j] - up[j])
        b[m] = -acc
        if not lu_solve(A, b, du):  # singular: no point on the family here
            return -1, un, g
        for i in range(n):
            if not math.isfinite(du[i]):
                return -1, un, g
        for i in range(n):
            un[i] += du[i]
        g = resid(un)
        # Broyden's update of the family Jacobian: J += (fn - f - J du) du^T / (du . du)
        dd = 0.0
        for j in range(n):
            dd += du[j] * du[j]
        for i in range(m):
            fn = g[rows[i]]
            y = fn - f[i]
            for j in range(n):
                y -= J[i, j] * du[j]
            for j in range(n):
                J[i, j] += y * du[j] / dd
            f[i] = fn
    return -1, un, g


@numba.njit(cache=True, nogil=True, error_model="numpy")
def family_q(u, fscale, q):
    """q (11,) of the family coordinates u: q = u fscale, with q[2] = exp(u[2])."""
    for i in range(11):
        q[i] = u[i] * fscale[i]
    q[2] = math.exp(min(u[2], 700.0))  # beyond, a step has run away: the residual says so


@numba.njit(cache=True, nogil=True, error_model="numpy")
def family_jacobian(u, fscale, rows, packed, memory):
    """DF (len(rows), 11) of the held-spin family in its coordinates u (11,), by forward
    differences of 1e-7 (12 residuals)."""
    q = np.empty(11)
    family_q(u, fscale, q)
    dqdu = fscale.copy()
    dqdu[2] = q[2]
    Jq = fd_jacobian(q, 1e-7 * dqdu, np.arange(11), False, packed, memory, 1.0)
    J = np.empty((rows.size, 11))
    for i in range(rows.size):
        for j in range(11):
            J[i, j] = Jq[rows[i], j] * dqdu[j]
    return J


@numba.njit(cache=True, nogil=True, error_model="numpy")
def walk_distance(u, walk_u, starts, within):
    """How far the point u (11,) lies from the walks through the points walk_u (n, 11), a walk
    starting at each point where starts (n,) is True, all in the family's coordinates: the least,
    over the walks' segments, of the largest coordinate difference from the segment's nearest
    point, where that is below `within`; else a value of at least `within` (inf where no segment
    comes that near: those whose ends both lie farther than `within` in ln spin, coordinate 2,
    are passed over)."""
    best = math.inf
    for k in range(walk_u.shape[0] - 1):
        if starts[k + 1]:
            continue
        a2 = u[2] - walk_u[k, 2]
        b2 = u[2] - walk_u[k + 1, 2]
        if (a2 > within and b2 > within) or (a2 < -within and b2 < -within):
            continue
        num = 0.0
        den = 0.0
        for i in range(u.size):
            d = walk_u[k + 1, i] - walk_u[k, i]
            num += (u[i] - walk_u[k, i]) * d
            den += d * d
        w = min(max(num / max(den, 1e-300), 0.0), 1.0)
        worst = 0.0
        for i in range(u.size):
            a = walk_u[k, i]
            worst = max(worst, abs(u[i] - (a + w * (walk_u[k + 1, i] - a))))
        best = min(best, worst)
    return best


#: the quadratic predictor extrapolates at most this many times its points' shorter spacing
PREDICT_REACH = 3.0



@numba.njit(cache=True, nogil=True, error_model="numpy")
def family_predict(back, nback, u, t, h, up):
    """The continuation's predictor into up (11,), a step of arclength h from the point u (11,):
    along the quadratic through the walk's two points before u, back (2, 11) (the older first;
    nback of them known), and u, parametrised by chord length, where there are two and h is at
    most PREDICT_REACH times their shorter spacing; else along the tangent t (11,). The
    quadratic follows the family's curvature: its residual is ~10 times smaller than the
    tangent's, and the corrector needs fewer iterations."""
    if nback == 2:
        d1 = 0.0
        d2 = 0.0
        for i in range(u.size):
            d1 += (back[1, i] - back[0, i]) ** 2
            d2 += (u[i] - back[1, i]) ** 2
        d1 = math.sqrt(d1)
        d2 = math.sqrt(d2)
        if d1 > 0.0 and d2 > 0.0 and h <= PREDICT_REACH * min(d1, d2):
            x1 = d1
            x2 = d1 + d2
            s = x2 + h
            l0 = (s - x1) * (s - x2) / (x1 * x2)
            l1 = s * (s - x2) / (x1 * (x1 - x2))
            l2 = s * (s - x1) / (x2 * (x2 - x1))
            for i in range(u.size):
                up[i] = l0 * back[0, i] + l1 * back[1, i] + l2 * u[i]
            return
    for i in range(u.size):
        up[i] = u[i] + h * t[i]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def family_remember(back, nback, u):
    """Push the point u (11,) into the predictor's history back (2, 11); the new count."""
    back[0] = back[1]
    back[1] = u
    return min(nback + 1, 2)


@numba.njit(cache=True, nogil=True)
def slack_depth(q, masses, roots, tips, rest):
    """The least relative stretch of the four cords at the state q (11,): negative where one is
    slack, and then how deep the slackest is (:func:`samara_mj.core.cords.least_stretch`)."""
    x1, _, _, x2, _, _, _, _, R1, R2, _ = lunar_state_parts(q, masses[S.M1], masses[S.M2])
    return cords.least_stretch(roots, tips, rest, x1, R1, x2, R2)


@numba.njit(cache=True, nogil=True)
def new_stretch(taut, spin, depth, stretch):
    """stretch (ST_SIZE,) written for a walk that starts at a point with spin (rad/s), taut or not
    (slack to depth, :func:`slack_depth`)."""
    stretch[ST.SLACK] = 0.0
    stretch[ST.SPIN] = spin
    stretch[ST.TAUT] = 1.0 if taut else 0.0
    stretch[ST.JOINED] = 0.0
    stretch[ST.DEPTH] = math.nan if taut else depth


@numba.njit(cache=True, nogil=True)
def stretch_end(stretch, taut, spin, depth, near, limits):
    """Update a walk's stretch (ST_SIZE,) with its new point (taut or not, spin rad/s, the
    slack's depth, near: on a walk done before) and say why the walk ends there (a WalkEnd), or
    -1. A slack stretch ends a walk only at a point where the slack is the deepest of the stretch
    so far: one that is closing on taut again (from a slack start, or past its deepest point)
    runs on, as the stretches do that turn taut again when walked on (limits (4,) int: SLACK
    after limits[0] points in a row with a slack cord; SLACK_FALLING after limits[1] where the
    spin has fallen below that of the last taut point (the cords' pull falls with the spin),
    limits[2] where no point has been taut yet (below the first point's); JOINED after
    limits[3] in a row on the walks done before)."""
    if taut:
        stretch[ST.SLACK] = 0.0
        stretch[ST.SPIN] = spin
        stretch[ST.TAUT] = 1.0
        stretch[ST.DEPTH] = math.nan
    else:
        if not depth > stretch[ST.DEPTH]:  # (NaN: the stretch's first point)
            stretch[ST.DEPTH] = depth
        stretch[ST.SLACK] += 1.0
    slack = stretch[ST.SLACK]
    deeper = depth <= stretch[ST.DEPTH]  # at its deepest yet (False while taut: NaN)
    if slack >= limits[0] and deeper:
        return WalkEnd.SLACK
    falling = limits[1] if stretch[ST.TAUT] != 0.0 else limits[2]
    if slack >= falling and spin < stretch[ST.SPIN] and deeper:
        return WalkEnd.SLACK_FALLING
    stretch[ST.JOINED] = stretch[ST.JOINED] + 1.0 if near else 0.0
    if stretch[ST.JOINED] >= limits[3]:
        return WalkEnd.JOINED
    return -1


@numba.njit(cache=True, nogil=True, error_model="numpy")
def family_walk(at, steps, stretch, walked, walk, packed, memory, points):
    """Steps of the pseudo-arclength continuation of the held-spin family, compiled (the loop of
    samara_mj.steady.continuation.trace): from at = (u, J, t, h), the point u (11,) with its
    family Jacobian J (len(walk.rows), 11) and unit tangent t (11,), at most `steps` steps
    starting at step length h, with the settings `walk` (:class:`WalkSettings`).
    Each step: the predictor of :func:`family_predict` (the walk's points before u are not
    carried into the call: a walk resumed past a kink starts its history there), then
    :func:`family_correct`; where it fails, first a fresh Jacobian and tangent at u, then
    halved steps down to walk.step_min. The step grows by 1.5 after a corrector of at most 5
    iterations, stays after 6-7 and shrinks by 0.7 after more (with a fresh Jacobian there).
    Writes each point to `points` (:class:`WalkPoints`, rows of at least `steps`); stops on a
    collapse, outside [walk.spin_lo, walk.spin_hi] (rad/s), where :func:`stretch_end` says (a
    stretch with a slack cord, or one on the walks done before: within walk.join_distance of
    walked = (u (m, 11), starts (m,)), :func:`walk_distance`; stretch (ST_SIZE,), updated in
    place, carries it from call to call), where the tangent is singular, or where no step down
    to walk.step_min corrects (a kink: the caller crosses it).

    Returns (why (:class:`WalkEnd`), steps taken, points written, u, J, t, h, evaluations): u,
    J, t, h where the walk stands (for a kink: the last point and the step it failed at)."""
    u, J, t, h = at
    fscale, rows, step_min, step_max = walk.fscale, walk.rows, walk.step_min, walk.step_max
    masses, roots, tips, rest = packed.masses, packed.roots, packed.tips, packed.rest
    Q, SPIN, G3, TAUT, COLLAPSED, DEPTH = points
    nfev = 0
    npts = 0
    q = np.empty(11)
    Jt = np.empty_like(J)
    back = np.empty((2, u.size))  # the predictor's points before u (none at a start)
    nback = 0
    up = np.empty(u.size)
    for k in range(steps):
        it = -1
        fresh = False
        un = u
        g = np.empty(11)
        while h >= step_min:
            Jt[:] = J
            family_predict(back, nback, u, t, h, up)
            it, un, g = family_correct(up, t, Jt, walk, packed, memory)
            nfev += (it if it >= 0 else walk.max_iter) + 1
            if it >= 0:
                break
            if not fresh:  # first a fresh Jacobian at the last point, then smaller steps
                J = family_jacobian(u, fscale, rows, packed, memory)
                nfev += 12
                ok, tn = null_vector(J, t)
                if not ok:
                    return WalkEnd.SINGULAR, k, npts, u, J, t, h, nfev
                t = tn
                fresh = True
                continue
            h *= 0.5
        if it < 0:
            return WalkEnd.KINK, k, npts, u, J, t, h, nfev
        J[:] = Jt
        family_q(un, fscale, q)
        x1, _, _, x2, _, _, _, _, R1, R2, spin = lunar_state_parts(q, masses[S.M1], masses[S.M2])
        _, ten = cords.cord_loads_parts(roots, tips, rest, masses[S.K], x1, R1, x2, R2)
        Q[npts] = q
        SPIN[npts] = spin
        G3[npts] = g[2]
        TAUT[npts] = ten[0] > 0.0 and ten[1] > 0.0 and ten[2] > 0.0 and ten[3] > 0.0
        COLLAPSED[npts] = ten[0] <= 0.0 and ten[1] <= 0.0
        DEPTH[npts] = cords.least_stretch(roots, tips, rest, x1, R1, x2, R2)  # (slack_depth)
        npts += 1
        if COLLAPSED[npts - 1]:
            return WalkEnd.COLLAPSED, k + 1, npts, un, J, t, h, nfev
        if not walk.spin_lo <= spin <= walk.spin_hi:
            return WalkEnd.RANGE, k + 1, npts, un, J, t, h, nfev
        near = walk_distance(un, walked[0], walked[1], walk.join_distance) < walk.join_distance
        why = stretch_end(stretch, TAUT[npts - 1], spin, DEPTH[npts - 1], near, walk.limits)
        if why >= 0:
            return why, k + 1, npts, un, J, t, h, nfev
        if it > 7:  # the updated Jacobian has drifted: a fresh one
            J = family_jacobian(un, fscale, rows, packed, memory)
            nfev += 12
        ok, tn = null_vector(J, t)
        if not ok:
            return WalkEnd.SINGULAR, k + 1, npts, un, J, t, h, nfev
        t = tn
        nback = family_remember(back, nback, u)
        u = un
        h = min(step_max, h * (1.5 if it <= 5 else 1.0 if it <= 7 else 0.7))
    return WalkEnd.STEPS, steps, npts, u, J, t, h, nfev


__all__ = ["PREDICT_REACH", "ST", "ST_SIZE", "WalkEnd", "WalkPoints", "WalkSettings",
           "family_correct", "family_jacobian", "family_predict", "family_q", "family_remember",
           "family_walk", "new_points", "new_stretch", "slack_depth", "stretch_end",
           "walk_distance"]
