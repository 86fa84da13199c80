"""The held-spin family of equilibria, followed by pseudo-arclength continuation.

Step 2 of the branch search (:mod:`samara_mj.steady.solve`): from a first equilibrium
(:mod:`samara_mj.steady.seeds`), the one-parameter family of equilibria at held spin (every
residual but the spin torque G3) is followed both ways (quadratic predictor, Newton corrector),
through folds, over the spin range, until the wing no longer holds together (its edge cords
slack, or no step corrects), it has stayed slack for SLACK_STEPS points (fewer where the spin has
fallen meanwhile), it joins a family walked before, or the range ends. The paper's system walks
compiled (:mod:`samara_mj.steady.walk`), the same steps; the loop here serves MuJoCo's and
crosses the kinks (a cord engaging or letting go) the compiled walk hands back.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from samara_mj.core.lunar import first_guess_rates, spin_of, with_spin
from samara_mj.core.params import Params

from .dense import null_vector
from .equations import INFLOW, pack_bodies
from .seeds import NO_SPIN, _powell
from .walk import (ST_SIZE, WalkEnd, WalkSettings, family_predict, family_remember, new_stretch,
                   slack_depth, stretch_end, walk_distance)

#: the continuation's step (scaled arclength, ~ the relative change of the spin): first,
#: smallest, largest
STEP_FIRST, STEP_MIN, STEP_MAX = 0.05, 1e-3, 0.25


#: at most this many continuation steps each way
MAX_STEPS = 160


#: a walk ends after this many points in a row with a slack cord (a steady state needs all four
#: taut), at a point where the slack is the deepest of the stretch yet: a stretch closing on taut
#: (from a slack start, or past its deepest point) runs on, as those do that turn taut again.
#: These stops are rules of thumb: walked without them, no family of the golden cases turns taut
#: again past them (tests/test_golden.py), and on 24 wings drawn around the built-ins the search
#: finds the same steady states with them (tests/test_steady.py; docs/model.md, section 5)
SLACK_STEPS = 60


#: ... and after this many where the spin has fallen below that of the walk's last taut point
#: (the cords' pull falls with the spin: in those walks, no such stretch turns taut again). A
#: walk that has not been taut yet (from a slack trial equilibrium) is given more: stopped at
#: 12 as well, it leaves more of its family unwalked, and a trial equilibrium that lies there
#: starts a walk of its own, which must wait for the walk it joins (design-a: ~2.5 ms more)
SLACK_STEPS_FALLING, SLACK_STEPS_FALLING_UNTAUT = 12, 30


#: a point lies on a family already walked within this largest coordinate offset (the family's
#: coordinates, ~ relative) from its polyline; a seed there starts no walk, and a walk ends after
#: JOIN_POINTS points in a row there (what lies beyond has been walked)
JOIN_DISTANCE, JOIN_POINTS = 0.02, 3


#: the stops of stretch_end (samara_mj.steady.walk)
STRETCH_LIMITS = np.array([SLACK_STEPS, SLACK_STEPS_FALLING, SLACK_STEPS_FALLING_UNTAUT,
                           JOIN_POINTS], dtype=np.int64)


#: corrector: iterations at most (Newton with Broyden's updates), and the scaled residual that
#: ends them (a point has only to tell the spin torque's sign; the Newton polishes the roots)
CORRECTOR_ITERATIONS, CORRECTOR_TOL = 10, 1e-6


@dataclass(frozen=True)
class Walked:
    """The points of the walks done, u (m, 11) in the family's coordinates, and starts (m,)
    True at each walk's first point."""

    u: np.ndarray = field(default_factory=lambda: np.empty((0, 11)))
    starts: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.bool_))

    def add(self, u: np.ndarray) -> "Walked":
        """These walks and one more, its points u (n, 11)."""
        first = np.zeros(len(u), dtype=np.bool_)
        first[:1] = True
        return Walked(np.concatenate([self.u, u]), np.concatenate([self.starts, first]))

    def near(self, u: np.ndarray) -> bool:
        """Whether the point u (11,) lies on a walk done (between two of its points, to
        JOIN_DISTANCE; compiled)."""
        return walk_distance(u, self.u, self.starts, JOIN_DISTANCE) < JOIN_DISTANCE


@dataclass(frozen=True)
class FamilyPoint:
    """A point of the held-spin family: q (11,), spin (rad/s), the scaled spin torque G3,
    whether all four cords are taut, whether both edge cords are slack (the wing has collapsed;
    a diagonal alone going slack is a kink the family passes through), and the slack's depth
    (the least relative cord stretch: negative where a cord is slack)."""

    q: np.ndarray
    spin: float
    g3: float
    taut: bool
    collapsed: bool = False
    depth: float = math.nan


def family_scale(p: Params) -> np.ndarray:
    """Sizes of the unknowns in the continuation's coordinates: the angular velocity in units of
    the first-guess spin, the sink in units of its first guess, lengths in spans, angles in
    radians; an arclength step is then mostly a relative change of the spin."""
    spin, sink = first_guess_rates(p)
    return np.array([spin, spin, 1.0, sink, p.span, p.span, p.span, 1.0, 1.0, p.span, p.span])


class Family:
    """Coordinates of the continuation: u = (q / family_scale, with q[2] replaced by
    ln omega_z1)."""

    def __init__(self, p: Params, system):
        self.p, self.system = p, system
        self.fun, self.evaluate = system.residual, system.raw_residual
        self.scale = family_scale(p)
        self.rows = NO_SPIN
        self.nfev = 0
        self.bodies = pack_bodies(p)  # what a point's slack depth is computed from

    def q(self, u):
        q = u * self.scale
        q[2] = math.exp(min(u[2], 700.0))  # beyond, a step has run away: the residual says so
        return q

    def u(self, q):
        u = np.asarray(q, dtype=float) / self.scale
        u[2] = math.log(q[2])
        return u

    def u_of_points(self, points) -> np.ndarray:
        """u (n, 11) of family points (:meth:`u` of each)."""
        q = np.array([pt.q for pt in points], dtype=float).reshape(-1, 11)
        u = q / self.scale
        u[:, 2] = np.log(q[:, 2])
        return u

    def full(self, u):
        self.nfev += 1
        if not np.all(np.isfinite(u)):
            return np.full(11, np.nan)
        try:
            return self.fun(self.q(u))
        except (OverflowError, FloatingPointError, ZeroDivisionError):
            return np.full(11, np.nan)

    def point(self, u, g=None) -> FamilyPoint:
        q = self.q(u)
        g = self.full(u) if g is None else g
        memory = getattr(self.system, "memory", None)
        inflow = None if memory is None else memory[INFLOW]
        _, _, tensions = self.evaluate(q)
        if memory is not None:  # the walk's in-flow goes on from its corrector's, as compiled
            memory[INFLOW] = inflow
        return FamilyPoint(q, spin_of(q), float(g[2]), bool(np.all(tensions > 0.0)),
                           bool(tensions[0] <= 0.0 and tensions[1] <= 0.0),
                           float(slack_depth(q, *self.bodies)))

    def compiled_jac(self, q) -> np.ndarray:
        """DF (11, 11), every residual, in the family's coordinates at the state q (11,), by
        forward differences of 1e-7 from the system's compiled Jacobian (dq/du is the scale, and
        q2 for ln q2)."""
        dqdu = self.scale.copy()
        dqdu[2] = q[2]
        Jq = self.system.jacobian(q, 1e-7 * dqdu, None, central=False)
        self.nfev += 12
        return Jq * dqdu

    def jac(self, u, f0=None):
        """DF (10, 11) by forward differences, and F(u) (10,)."""
        h = 1e-7
        if hasattr(self.system, "jacobian"):
            J = self.compiled_jac(self.q(u))[self.rows]
            if f0 is None:
                f0 = self.full(u)[self.rows]
            return J, f0
        f0 = self.full(u)[self.rows] if f0 is None else f0
        J = np.empty((self.rows.size, u.size))
        for j in range(u.size):
            uu = u.copy()
            uu[j] += h
            J[:, j] = (self.full(uu)[self.rows] - f0) / h
        return J, f0

    def settings(self, spin_range: tuple[float, float]) -> WalkSettings:
        """What the compiled walk and corrector hold fixed on this family, over spin_range
        (rad/s): the module's step, corrector and stop constants as they are now."""
        return WalkSettings(self.scale, np.asarray(self.rows, dtype=np.int64), CORRECTOR_TOL,
                            CORRECTOR_ITERATIONS, STEP_MIN, STEP_MAX, float(spin_range[0]),
                            float(spin_range[1]), STRETCH_LIMITS, JOIN_DISTANCE)


def _tangent(J: np.ndarray, previous: np.ndarray) -> np.ndarray | None:
    """Unit null vector of J (10, 11) oriented along `previous` (11,); None where singular."""
    ok, t = null_vector(np.ascontiguousarray(J, dtype=float),
                        np.ascontiguousarray(previous, dtype=float))
    return t if ok else None


def _correct(fam: Family, up: np.ndarray, t: np.ndarray, J: np.ndarray):
    """Newton-Broyden corrector onto the family from the predicted point `up`, on the plane
    normal to the tangent t; returns (u, full residual, updated J, iterations) or None."""
    if hasattr(fam.system, "correct"):  # compiled
        J = np.ascontiguousarray(J, dtype=float).copy()
        try:
            it, un, g = fam.system.correct(up, np.ascontiguousarray(t), J,
                                           fam.settings((0.0, math.inf)))
        except np.linalg.LinAlgError:  # a singular corrector matrix: no point on the family here
            fam.nfev += CORRECTOR_ITERATIONS + 1
            return None
        fam.nfev += (it if it >= 0 else CORRECTOR_ITERATIONS) + 1  # at most, where it failed
        return None if it < 0 else (un, g, J, it)
    un = up.copy()
    g = fam.full(un)
    f = g[fam.rows]
    J = J.copy()
    for it in range(CORRECTOR_ITERATIONS + 1):
        if not np.all(np.isfinite(f)):
            return None
        if np.max(np.abs(f)) <= CORRECTOR_TOL:
            return un, g, J, it
        if it == CORRECTOR_ITERATIONS:
            return None
        A = np.vstack([J, t])
        try:
            du = np.linalg.solve(A, -np.concatenate([f, [t @ (un - up)]]))
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(du)):
            return None
        un = un + du
        g = fam.full(un)
        fn = g[fam.rows]
        J += np.outer((fn - f) - J @ du, du) / (du @ du)  # Broyden's update
        f = fn
    return None


def _held(fam: Family, q: np.ndarray, spin: float) -> np.ndarray | None:
    """q (11,) of the family at `spin` (rad/s): every residual but the spin torque settled by the
    trust-region solve from q (11,) with that spin; None where it does not settle."""
    r = _powell(fam.system, with_spin(q, spin), fam.p, NO_SPIN, NO_SPIN, maxfev=600)
    fam.nfev += r.nfev
    return r.x if r.converged and r.x[2] > 0.0 else None


def _across_kink(fam: Family, u: np.ndarray, t: np.ndarray):
    """The family a little past a kink (a cord engaging or letting go) in the direction the
    tangent t turns the spin: the held-spin structure settled at 1-5 % more (or less) spin from
    the last point u; (u, full residual, Jacobian, 0) or None."""
    q = fam.q(u)
    sign = 1.0 if t[2] >= 0.0 else -1.0
    for frac in (0.01, 0.03, 0.06):
        x = _held(fam, q, spin_of(q) * (1.0 + sign * frac))
        if x is not None:
            un = fam.u(x)
            g = fam.full(un)
            J, _ = fam.jac(un, g[fam.rows])
            return un, g, J, 0
    return None


#: why a walk ended, in words, by its WalkEnd (a kink is crossed, never an end)
WALK_ENDS = {WalkEnd.STEPS: "the step limit", WalkEnd.JOINED: "it joins a family walked before",
             WalkEnd.COLLAPSED: "the wing collapses (its edge cords go slack)",
             WalkEnd.RANGE: "the end of the spin range", WalkEnd.SINGULAR: "singular",
             WalkEnd.SLACK: f"the wing stays slack ({SLACK_STEPS} points in a row with a slack "
                            "cord)",
             WalkEnd.SLACK_FALLING: "the wing stays slack as the spin falls "
                                    f"({SLACK_STEPS_FALLING} points in a row with a slack cord, "
                                    f"{SLACK_STEPS_FALLING_UNTAUT} before any point is taut)"}
FAILS = "the wing no longer holds together (the continuation fails)"


def _stop(pt: FamilyPoint, u, spin_range, stretch: np.ndarray, walked: Walked) -> str | None:
    """Why a walk ends at its new point pt, u (11,) in the family's coordinates (None: it goes
    on); its stretch (ST_SIZE,) is updated in place
    (:func:`samara_mj.steady.walk.stretch_end`)."""
    if pt.collapsed:
        return WALK_ENDS[WalkEnd.COLLAPSED]
    if not spin_range[0] <= pt.spin <= spin_range[1]:
        return WALK_ENDS[WalkEnd.RANGE]
    why = stretch_end(stretch, pt.taut, pt.spin, pt.depth, walked.near(u), STRETCH_LIMITS)
    return WALK_ENDS[why] if why >= 0 else None


def _first_stretch(pt: FamilyPoint) -> np.ndarray:
    """The stretch (ST_SIZE,) of a walk that starts at pt (see :func:`_stop`)."""
    stretch = np.empty(ST_SIZE)
    new_stretch(pt.taut, pt.spin, pt.depth, stretch)
    return stretch


def _accept(fam: Family, pts: list, un, g, J, t, spin_range, stretch, walked: Walked,
            fresh: bool):
    """Add the point un (its full residual g) to the walk pts; (why the walk ends there or None,
    Jacobian, tangent): a fresh Jacobian where `fresh`, the tangent from J along t; its stretch
    (ST_SIZE,) is updated in place (see :func:`_stop`)."""
    pt = fam.point(un, g)
    pts.append(pt)
    why = _stop(pt, un, spin_range, stretch, walked)
    if why is not None:
        return why, J, t
    if fresh:
        J, _ = fam.jac(un, g[fam.rows])
    t_new = _tangent(J, t)
    if t_new is None:
        return WALK_ENDS[WalkEnd.SINGULAR], J, t
    return None, J, t_new


def trace(fam: Family, q0: np.ndarray, direction: float, spin_range: tuple[float, float],
          walked: Walked | None = None) -> tuple[list[FamilyPoint], str]:
    """Follow the family from q0 in the direction of rising (+1) or falling (-1) omega_z1,
    until it ends or joins one of the walks done before, `walked`; returns the points (q0 first)
    and why it stopped."""
    walked = Walked() if walked is None else walked
    u = fam.u(q0)
    g = fam.full(u)
    pts = [fam.point(u, g)]
    J, _ = fam.jac(u, g[fam.rows])
    seed = np.zeros(u.size)
    seed[2] = direction
    t = _tangent(J, seed)
    if t is None:
        return pts, "singular at the start"
    if hasattr(fam.system, "walk"):
        return _trace_compiled(fam, u, J, t, pts, spin_range, walked)
    h, stretch = STEP_FIRST, _first_stretch(pts[0])
    back, nback = np.empty((2, u.size)), 0  # the predictor's points before u
    up = np.empty(u.size)
    for _ in range(MAX_STEPS):
        step = None
        fresh = kinked = False
        while h >= STEP_MIN:
            family_predict(back, nback, u, t, h, up)
            step = _correct(fam, up, t, J)  # (the corrector starts from a copy)
            if step is not None:
                break
            if not fresh:  # first a fresh Jacobian at the last point, then smaller steps
                J, _ = fam.jac(u, g[fam.rows])
                t_new = _tangent(J, t)
                if t_new is None:
                    return pts, WALK_ENDS[WalkEnd.SINGULAR]
                t, fresh = t_new, True
                continue
            h *= 0.5
        if step is None:
            # a cord engaging or letting go is a kink the corrector may not cross: settle the
            # structure a little further on by the trust-region solve and carry on from there
            resumed = _across_kink(fam, u, t)
            if resumed is None:
                return pts, FAILS
            step = resumed
            h = STEP_FIRST
            kinked = True
        un, g, J, iterations = step
        # after more than 7 corrector iterations the updated Jacobian has drifted: a fresh one
        why, J, t = _accept(fam, pts, un, g, J, t, spin_range, stretch, walked, iterations > 7)
        if why is not None:
            return pts, why
        # the family's curve does not run on through a kink: the predictor's history starts past it
        nback = 0 if kinked else family_remember(back, nback, u)
        u = un
        h = min(STEP_MAX, h * (1.5 if iterations <= 5 else 1.0 if iterations <= 7 else 0.7))
    return pts, WALK_ENDS[WalkEnd.STEPS]


def _trace_compiled(fam: Family, u, J, t, pts: list, spin_range, walked: Walked
                    ) -> tuple[list[FamilyPoint], str]:
    """The loop of :func:`trace` in the system's compiled walk; back here only to cross a kink
    (the trust-region solve of :func:`_across_kink`), with the same steps and ends."""
    h, left, stretch = STEP_FIRST, MAX_STEPS, _first_stretch(pts[0])
    while True:
        why, k, (Q, spins, G3, taut, collapsed, depth), u, J, t, h, nfev = fam.system.walk(
            (u, J, t, h), left, stretch, (walked.u, walked.starts), fam.settings(spin_range))
        fam.nfev += nfev
        left -= k
        pts.extend(FamilyPoint(q, float(w), float(g3), bool(a), bool(c), float(s))
                   for q, w, g3, a, c, s in zip(Q, spins, G3, taut, collapsed, depth))
        if why != WalkEnd.KINK:
            return pts, WALK_ENDS[why]
        # a kink the corrector did not cross: as trace does, settle the structure beyond it
        left -= 1
        resumed = _across_kink(fam, u, t)
        if resumed is None:
            return pts, FAILS
        un, g, J, _ = resumed
        why, J, t = _accept(fam, pts, un, g, J, t, spin_range, stretch, walked, False)
        if why is not None:
            return pts, why
        u = un
        h = min(STEP_MAX, STEP_FIRST * 1.5)
        if left <= 0:
            return pts, WALK_ENDS[WalkEnd.STEPS]


__all__ = ["CORRECTOR_ITERATIONS", "CORRECTOR_TOL", "FAILS", "Family", "FamilyPoint",
           "JOIN_DISTANCE", "JOIN_POINTS", "MAX_STEPS", "SLACK_STEPS", "SLACK_STEPS_FALLING",
           "SLACK_STEPS_FALLING_UNTAUT", "STEP_FIRST", "STEP_MAX", "STEP_MIN", "STRETCH_LIMITS",
           "WALK_ENDS", "Walked", "family_scale", "trace"]
