"""Steady lunar rotation: the branch search, the warm solve, and the result record.

The residual function is supplied by the caller (the paper's equations or MuJoCo's), so both
methods share everything here and the damped Newton of :mod:`samara_mj.steady.newton`.

Cold solve: the branch search.

1. A first equilibrium of the wing at a held spin: the structure alone (cone, tip pose, centre of
   rotation) at a trial spin and sink, then the sink released; Powell's hybrid method on these
   subsystems, from the geometric start of :func:`samara_mj.core.lunar.start_from` (with the
   cone, of a few, that leaves the least structural residual), trying a few spins. (The
   paper's system has it compiled; MuJoCo's uses MINPACK's.)
2. From there the one-parameter family of equilibria at held spin (every residual but the spin
   torque G3) is followed both ways by pseudo-arclength continuation (quadratic predictor,
   Newton corrector), through folds, over the spin range, until the wing no longer holds
   together (its edge cords slack, or no step corrects), it has stayed slack for SLACK_STEPS
   points (fewer where the spin has fallen meanwhile), it joins a family walked before, or the
   range ends. (Compiled for the paper's system, the same steps.)
3. Every sign change of the spin torque along the family is a steady state: the full
   11-unknown Newton polishes it to round-off, kept inside its pair of points (a start found
   there by regula falsi where the Newton leaves it), the pair split around a root that crosses
   the other way, and held-spin points put into a dip of the spin torque (:func:`polish_walk`).

For the paper's system the trials, the walks each way and the polish of each walk's roots are
parts that the caller and a helper thread (:class:`_Parts`, where there is a second core) take
as they come: compiled, the trials and walks hold no GIL, and each part starts its in-flow
afresh, so the search is the same on one core.

A root counts as a solution only with all four cords taut, positive spin and the residual at the
tolerance. The caller (:func:`samara_mj.steady.steady_state`) then computes the stability of each
and answers with the stable one a release reaches (:func:`select`).
"""
from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from samara_mj.core import geometry
from samara_mj.core.layout import O
from samara_mj.core.lunar import (Q_NAMES, adapt_start, body_euler, descent_speed,
                                  first_guess_rates, release_rates, spin_of, start_from,
                                  with_spin)
from samara_mj.core.params import Params
from samara_mj.core.status import Status
from samara_mj.core.threads import default_threads

from .equations import (INFLOW, STRETCH_SIZE, WALK_COLLAPSED, WALK_JOINED, WALK_KINK, WALK_RANGE,
                        WALK_SINGULAR, WALK_SLACK, WALK_SLACK_FALLING, WALK_STEPS,
                        family_predict, family_remember, new_memory, new_stretch, null_vector,
                        pack_bodies, slack_depth, stretch_end, walk_distance)
from .newton import damped_newton

ResidualFn = Callable[[np.ndarray], np.ndarray]
Evaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]

#: residual and unknown indices: G3 is the centerbody spin torque, G4 its vertical force
STRUCTURE = np.array([0, 1, 4, 5, 6, 7, 8, 9, 10])
NO_SPIN = np.array([0, 1, 3, 4, 5, 6, 7, 8, 9, 10])
TOLERANCE = 1e-10  # scaled residual (forces / weight, moments / (weight x rotor radius))
#: tip angle of attack above which a state is on the "stalled" branch, rad
STALL_ALPHA = math.radians(15.0)
#: spin range of the branch search, as tip-speed ratios (spin x rotor radius / first-guess sink)
TIP_SPEED_RATIO_RANGE = (0.15, 15.0)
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
#: the stops of stretch_end (samara_mj.steady.equations)
STRETCH_LIMITS = np.array([SLACK_STEPS, SLACK_STEPS_FALLING, SLACK_STEPS_FALLING_UNTAUT,
                           JOIN_POINTS], dtype=np.int64)
#: corrector: iterations at most (Newton with Broyden's updates), and the scaled residual that
#: ends them (a point has only to tell the spin torque's sign; the Newton polishes the roots)
CORRECTOR_ITERATIONS, CORRECTOR_TOL = 10, 1e-6


def x_scale(p: Params) -> np.ndarray:
    """Typical sizes of the 11 unknowns (SI), for steps and finite differences."""
    length = 0.1 * p.chord
    return np.array([100.0, 100.0, 100.0, 10.0, length, length, length, 0.1, 0.1, length, length])


# --- result -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class SteadyResult:
    """Steady lunar rotation of one configuration (SI units and radians).

    converged : True only for a checked solution (residual at tolerance, all cords taut, positive
    spin) that is the answer: with ``select``, a stable one. status : Status. message : one line.
    q : (11,) the paper's unknowns (Q_NAMES); sink_rate (m/s, positive down), spin_rate
    (psi_1-dot, rad/s), cone_angle (theta_1, rad), phi_angle (phi_1, rad), flap_angle (beta, rad),
    tip_twist (tau, rad, leading edge up), tip_alpha (rad, outermost strip), cord_tensions (4,) N in
    geometry.CORD_NAMES order, inflow (w_i, m/s), thrust (the wing's aerodynamic force along the
    spin axis, N), normal_force_z1 (the z1 part of the wing's normal force, the thrust of the
    paper's in-flow formula, N), branch ("stalled" or "low-alpha").
    iterations : of the final Newton; nfev : residual evaluations in all; residual_norm : max of the
    scaled residual; wall_s : s of the solve (the stability has its own time).
    stability : a :class:`samara_mj.steady.stability.StabilityResult` or None (not computed).
    branches : every steady state the branch search found (each with its stability), lowest spin
    first; for an answer with status UNSTABLE these are the unstable states.
    """

    method: str
    name: str
    converged: bool
    status: Status
    message: str
    q: np.ndarray
    sink_rate: float
    spin_rate: float
    cone_angle: float
    phi_angle: float
    flap_angle: float
    tip_twist: float
    tip_alpha: float
    cord_tensions: np.ndarray
    inflow: float
    thrust: float
    normal_force_z1: float
    branch: str
    iterations: int
    nfev: int
    residual_norm: float
    wall_s: float
    log: tuple = field(default=(), repr=False)
    params: Params | None = field(default=None, repr=False)
    stability: object | None = field(default=None, repr=False)
    branches: tuple = field(default=(), repr=False)
    warm: bool = False  # found by the warm Newton from a neighbour (not by the branch search)

    @property
    def q_named(self) -> dict[str, float]:
        """The 11 unknowns by name (SI)."""
        return {k: float(v) for k, v in zip(Q_NAMES, self.q)}

    @property
    def stable(self) -> bool | None:
        """Whether the state is stable (None: not computed)."""
        return None if self.stability is None else bool(self.stability.stable)

    @property
    def tip_speed_ratio(self) -> float:
        """Tip speed over the descent speed, spin x (y1w + S) / sink."""
        p = self.params
        return float(self.spin_rate * p.rotor_radius / self.sink_rate) if p else math.nan


def report(p: Params, method: str, evaluate: Evaluate, q, *, converged: bool, status: Status,
           message: str, iterations: int = 0, nfev: int = 0, residual_norm: float = math.inf,
           wall_s: float = 0.0, log=()) -> SteadyResult:
    """The SteadyResult of unknowns q, with the by-products of one evaluation."""
    _, out, tensions = evaluate(q)
    phi, theta, spin = body_euler(np.ascontiguousarray(q[0:3], dtype=float))
    alpha_tip = float(out[O.ALPHA_TIP])
    return SteadyResult(
        method=method, name=p.name, converged=bool(converged), status=Status(status),
        message=message, q=np.array(q, dtype=float), sink_rate=float(-q[3]),
        spin_rate=float(spin), cone_angle=float(theta), phi_angle=float(phi),
        flap_angle=float(out[O.FLAP]), tip_twist=float(out[O.TWIST]), tip_alpha=alpha_tip,
        cord_tensions=np.array(tensions, dtype=float), inflow=float(out[O.INFLOW]),
        thrust=float(out[O.WING_F + 2]), normal_force_z1=float(out[O.NORMAL_Z1]),
        branch="stalled" if abs(alpha_tip) > STALL_ALPHA else "low-alpha",
        iterations=int(iterations), nfev=int(nfev), residual_norm=float(residual_norm),
        wall_s=float(wall_s), log=tuple(log), params=p)


#: what to try, by status of a solve that did not finish
ADVICE = {
    Status.NO_START: "look for other branches (samara steady --branches), or start from a "
                     "neighbouring configuration (samara sweep)",
    Status.MAX_ITERATIONS: "start from a neighbouring solution (samara sweep) or look for other "
                           "branches (samara steady --branches)",
    Status.STALLED: "the residual stopped falling: start from a neighbouring solution, or look "
                    "for other branches (samara steady --branches)",
    Status.SINGULAR: "the Jacobian is singular (a fold of the branch): move the configuration a "
                     "little",
    Status.SLACK_CORD: "a wing with slack cords is no lunar rotation: more tip mass holds it out",
    Status.NO_SPIN: "no spin: look for other branches (samara steady --branches)",
}


def invalid(p: Params, evaluate: Evaluate, q: np.ndarray) -> tuple[Status, str] | None:
    """None for a physical solution, else (status, message): taut cords and positive spin."""
    _, _, tensions = evaluate(q)
    if spin_of(q) <= 0.0:
        return Status.NO_SPIN, "the solution found does not spin (a false solution with slack cords)"
    slack = [name for name, t in zip(geometry.CORD_NAMES, tensions) if not t > 0.0]
    if slack:
        return (Status.SLACK_CORD,
                f"the solution found has slack cords ({', '.join(slack)}); not a lunar rotation")
    return None


def flag_extension(p: Params, r: SteadyResult) -> SteadyResult:
    """A converged result whose in-flow lies on the empirical extension says so."""
    vd = descent_speed(p, r.q)
    if r.converged and vd > 0 and r.inflow / vd > 0.5:
        # past a = 1/2 the paper's momentum formula has no root: the sink rests on the
        # empirical extension of samara_mj.core.inflow (the vortex-ring / turbulent-wake region)
        return dataclasses.replace(r, message=r.message + (
            f"; the in-flow is {r.inflow / vd:.2f} of the descent speed, on the empirical"
            " extension of the momentum formula (vortex-ring region): treat the sink with care"))
    return r


# --- the first equilibrium of the family ------------------------------------------------------
@dataclass(frozen=True)
class _Sub:
    x: np.ndarray
    converged: bool
    nfev: int


def _powell(system, q0: np.ndarray, p: Params, cols: np.ndarray, rows: np.ndarray, *,
            maxfev: int = 3000) -> _Sub:
    """Square subsystem residual(q)[rows] = 0 over q[cols] by Powell's hybrid method: the
    system's compiled one (:func:`samara_mj.steady.equations.sub_solve`) where it has one, else
    MINPACK's (with the system's compiled Jacobian where it has one).

    Used only to get near the family: the trust region keeps it out of the stalls that the
    tension-only cords and the stalled sections put in a plain Newton's way.
    """
    full = x_scale(p)
    scale = full[cols]
    fun = system.residual
    counted = [0]

    def state(z):
        q = q0.copy()
        q[cols] = z * scale
        return q

    if hasattr(system, "sub_solve"):  # compiled: the whole solve in one call
        z, worst, nfev = system.sub_solve(
            np.ascontiguousarray(q0[cols] / scale), np.ascontiguousarray(q0, dtype=float),
            np.asarray(cols, dtype=np.int64), np.ascontiguousarray(scale, dtype=float),
            np.asarray(rows, dtype=np.int64), np.full(cols.size, 1e-7), maxfev, 1e-12)
        return _Sub(state(z), bool(worst < 1e-8), int(nfev))

    from scipy import optimize  # MINPACK: only MuJoCo's residuals need it (0.1 s of a start)

    def f(z):
        r = fun(state(z))[rows]
        return r if np.all(np.isfinite(r)) else np.full(rows.size, 1e6)

    def compiled_jacobian(z):
        counted[0] += cols.size
        J = system.jacobian(state(z), 1e-7 * full, cols, central=False)[rows] * scale
        return J if np.all(np.isfinite(J)) else np.eye(rows.size)

    jac = compiled_jacobian if hasattr(system, "jacobian") else None
    sol = optimize.root(f, q0[cols] / scale, method="hybr", jac=jac,
                        options={"xtol": 1e-12, "maxfev": maxfev})
    ok = bool(np.all(np.isfinite(sol.fun)) and np.max(np.abs(sol.fun)) < 1e-8)
    return _Sub(state(sol.x), ok, int(sol.nfev) + counted[0])


def _newton(system, q0, p: Params, **kw):
    """damped_newton on the system's residual (with its compiled Jacobian where it has one)."""
    jac = getattr(system, "jacobian", None)
    wrapped = (lambda x, steps, cols: jac(x, steps, cols, central=True)) if jac else None
    return damped_newton(system.residual, q0, x_scale=x_scale(p), max_step=2.0, jacobian=wrapped,
                         **kw)


#: trial spins of the first equilibria (multiples of the first-guess spin), and the trial
#: (sink multiple, tip twist in deg) of each, in order
SEED_SPINS = (1.0, 0.8, 1.25, 0.6, 1.6, 2.0)
SEED_SHAPES = ((1.0, 0.0), (1.4, 0.0), (1.0, -10.0), (1.4, -10.0))
#: cones (deg) a trial may start from besides the geometric one: the one whose start is nearest
#: the structure's balance (least residual) is taken, a shorter way for the solves
SEED_CONES_DEG = tuple(range(5, 66, 5))


def _seed_cones(p: Params) -> np.ndarray:
    """The cones (rad) a trial may start from: the geometric one (the cords' pull through the
    centerbody c.g., atan(z1w / y1w)), then SEED_CONES_DEG."""
    return np.radians([math.degrees(math.atan2(p.root_z, p.root_y)), *SEED_CONES_DEG])


def _seed_shapes(p: Params, spins=SEED_SPINS) -> np.ndarray:
    """(spin rad/s, sink m/s, twist rad) of each trial at trial spins `spins` (multiples of the
    first-guess spin), (len(spins), len(SEED_SHAPES), 3)."""
    guess_spin, guess_sink = first_guess_rates(p)
    return np.array([[(f * guess_spin, g * guess_sink, math.radians(twist))
                      for g, twist in SEED_SHAPES] for f in spins])


def _seed_start(p: Params, system, spin: float, sink: float, twist: float) -> np.ndarray:
    """The geometric start (11,) of a trial at spin (rad/s), sink (m/s) and twist (rad): of the
    cones of :func:`_seed_cones` (flap = cone: the span level), the one that leaves the least
    structural residual (the rows the trial's first solve settles)."""
    best, q = math.inf, None
    for cone in _seed_cones(p):
        trial = start_from(p, spin=spin, sink=sink, flap=cone, cone=cone, twist=twist)
        g = system.residual(trial)[STRUCTURE]
        norm = float(g @ g) if np.all(np.isfinite(g)) else math.inf
        if norm < best:
            best, q = norm, trial
    return q


def _trial(p: Params, system, i: int, j: int, stop=None) -> tuple[np.ndarray | None, int]:
    """One trial of step 1 of the module, shape SEED_SHAPES[j] at trial spin SEED_SPINS[i]: from
    its geometric start (:func:`_seed_start`) the structure settled and then, the sink released,
    settled again; (q or None, evaluations spent). It starts its in-flow afresh, so its result
    does not depend on what ran before it. stop (1,) int64: set by another thread, the
    compiled trial ends at once (its result is then not used)."""
    spin, sink, twist = _seed_shapes(p, SEED_SPINS[i:i + 1])[0, j]
    if hasattr(system, "seed_trial"):  # compiled: the whole trial in one call
        settled, q, nfev = system.seed_trial(spin, sink, twist, _seed_cones(p), x_scale(p),
                                             STRUCTURE, NO_SPIN, 3000, 1e-12, 1e-8,
                                             new_memory(p), stop)
        return (q if settled else None), int(nfev)
    start = _seed_start(p, system, spin, sink, twist)
    nfev = len(_seed_cones(p))  # the starts' residuals
    if start is None:  # no start with a finite residual
        return None, nfev
    r = _powell(system, start, p, STRUCTURE, STRUCTURE)
    nfev += r.nfev
    if r.converged:
        r = _powell(system, r.x, p, NO_SPIN, NO_SPIN)
        nfev += r.nfev
        if r.converged:
            return r.x, nfev
    return None, nfev


def _seed(trials: dict, i: int):
    """(q or None, evaluations) of trial spin i from the trials done, (i, j) -> (q or None,
    evaluations): its first shape that settles, once every shape before it is known to fail;
    None while that is not known. The evaluations are those of the shapes up to it."""
    nfev = 0
    for j in range(len(SEED_SHAPES)):
        r = trials.get((i, j))
        if r is None:
            return None
        nfev += r[1]
        if r[0] is not None:
            return r[0], nfev
    return None, nfev


def equilibria(p: Params, system):
    """First equilibria of the wing at held spins (step 1 of the module), one trial spin after
    another: yields (q or None, evaluations spent). (A seed inside the spin range of a family
    already walked is not skipped: another family may lie at the same spins.)"""
    for i in range(len(SEED_SPINS)):
        trials: dict = {}
        for j in range(len(SEED_SHAPES)):
            trials[i, j] = _trial(p, system, i, j)
            if trials[i, j][0] is not None:
                break
        yield _seed(trials, i)


class _Parts:
    """The parts of the branch search (the trials of step 1, the walks each way, the polish of
    each walk's roots), done by whoever gets to them first: the caller, and a helper thread
    where `threaded` (a second core, and a compiled system, whose calls hold no GIL). The next
    part is a walk if one waits, else the first trial the search needs next (the next shape of a
    trial spin whose earlier shapes failed), else a walk's polish, else, for a thread with
    nothing needed to do, the next shape of a trial spin whose earlier shape is still running
    (its result is used only if that one fails). Each part starts its in-flow afresh, so the
    results, and the evaluations counted (those the search needs), do not depend on which thread
    did what."""

    def __init__(self, trial, threaded: bool):
        self.trial = trial  # trial(i, j, stop) -> (q or None, evaluations)
        self.trials: dict = {}  # (i, j) -> (q or None, evaluations), those done
        self.running: dict = {}  # (i, j) -> its stop flag (1,) int64
        self.walks: list = []  # (key, function) not yet started: before the trials
        self.later: list = []  # (key, function) not yet started: after the needed trials
        self.results: dict = {}
        self.cond = threading.Condition()
        self.closed = False
        self.error: BaseException | None = None
        self.helped = threading.Event()  # set once the helper has left this search
        self.helper = _Helper.lend(self) if threaded else None

    def post(self, key, fn, *, urgent: bool = True) -> None:
        """Post a part that is a function of its own: urgent (a walk) before the trials, or not
        (the polish of a walk's roots, wanted only at the end) after the trials the search needs
        and before the spare ones."""
        with self.cond:
            (self.walks if urgent else self.later).append((key, fn))
            self.cond.notify_all()

    def _next(self):
        """The next part to do (under the lock; marked running), or None."""
        if self.walks:
            return self.walks.pop(0)
        spare = None
        for i in range(len(SEED_SPINS)):
            if _seed(self.trials, i) is not None:
                continue
            for j in range(len(SEED_SHAPES)):
                r = self.trials.get((i, j))
                if r is not None and r[0] is not None:
                    break  # the shapes after one that settles are never needed
                if r is not None or (i, j) in self.running:
                    continue
                if all((i, k) in self.trials for k in range(j)):
                    self.running[i, j] = np.zeros(1, dtype=np.int64)
                    return (i, j), None
                spare = spare or (i, j)
                break
        if self.later:
            return self.later.pop(0)
        if spare is not None:
            self.running[spare] = np.zeros(1, dtype=np.int64)
            return spare, None
        return None

    def _do(self, key, fn) -> None:
        try:
            result = self.trial(*key, self.running[key]) if fn is None else fn()
        except BaseException as err:  # re-raised to the caller
            with self.cond:
                self.error = err
                self.cond.notify_all()
            return
        with self.cond:
            if fn is None:
                stopped = self.running.pop(key)[0] != 0
                if not stopped:  # a stopped trial's result is never wanted
                    self.trials[key] = result
                if result[0] is not None:  # the shapes after it are not wanted: stop them
                    for (i, j), flag in self.running.items():
                        if i == key[0] and j > key[1]:
                            flag[0] = 1
            else:
                self.results[key] = result
            self.cond.notify_all()

    def _help(self) -> None:
        while True:
            with self.cond:
                job = None
                while not self.closed and self.error is None and (job := self._next()) is None:
                    self.cond.wait()
                if job is None:
                    return
            self._do(*job)

    def _wait(self, ready):
        """ready() (under the lock) once it is not None, doing the next parts meanwhile."""
        while True:
            with self.cond:
                if self.error is not None:
                    raise self.error
                got = ready()
                if got is not None:
                    return got
                job = self._next()
                if job is None:  # another thread has what is wanted
                    self.cond.wait()
                    continue
            self._do(*job)

    def seed(self, i: int):
        """(q or None, evaluations) of trial spin i (see :func:`_seed`)."""
        return self._wait(lambda: _seed(self.trials, i))

    def result(self, key):
        """What the part `key` returned (a walk, or the polish of a walk's roots)."""
        return self._wait(lambda: self.results.get(key))

    def close(self) -> None:
        """End the help: nothing new starts, a trial the helper has started is stopped, and this
        returns once the helper has left the search (no work of the search outlives it)."""
        with self.cond:
            self.closed = True
            for flag in self.running.values():
                flag[0] = 1
            self.cond.notify_all()
        if self.helper is not None:
            self.helped.wait()


_STOP = object()  # the job that ends the helper's thread (:meth:`_Helper.release`)


class _Helper:
    """The helper thread of the branch searches, one per process, started by the first search
    that wants it and then kept, idle between searches: a thread's start costs the caller
    ~0.2 ms here (it waits until the new thread runs), a cold search ~10 ms. A search borrows it
    (:meth:`lend`) and :meth:`_Parts.close` waits until it has left; while another search in
    the process has it, a search runs on its caller alone (the same answer, later). Daemon:
    an idle helper never holds the process open; :func:`release_helper` ends it (a process
    that forks its workers first makes itself one thread again)."""

    _lock = threading.Lock()
    _mine: tuple[int, "_Helper"] | None = None  # (the process that started it, it)

    def __init__(self):
        self.cond = threading.Condition()
        self.job: _Parts | None = None
        self.thread = threading.Thread(target=self._loop, name="samara-search", daemon=True)
        self.thread.start()

    @classmethod
    def lend(cls, parts: _Parts) -> "_Helper | None":
        """This process's helper, now helping `parts`; None while another search has it."""
        with cls._lock:
            mine = cls._mine
            if mine is None or mine[0] != os.getpid() or not mine[1].thread.is_alive():
                mine = cls._mine = (os.getpid(), cls())  # (a fork's child has no thread)
            helper = mine[1]
        with helper.cond:
            if helper.job is not None:
                return None
            helper.job = parts
            helper.cond.notify()
        return helper

    @property
    def idle(self) -> bool:
        """Whether no search has it."""
        with self.cond:
            return self.job is None

    @classmethod
    def release(cls) -> bool:
        """End this process's helper thread unless a search has it (False then); the next
        search that wants one starts it again."""
        with cls._lock:
            mine = cls._mine
            cls._mine = None
            if mine is None or mine[0] != os.getpid():  # none, or a parent's (no thread here)
                return True
            helper = mine[1]
            with helper.cond:
                if helper.job is not None:
                    cls._mine = mine
                    return False
                helper.job = _STOP
                helper.cond.notify()
        helper.thread.join()
        return True

    def _loop(self) -> None:
        while True:
            with self.cond:
                while self.job is None:
                    self.cond.wait()
                parts = self.job
            if parts is _STOP:
                return
            try:
                parts._help()
            finally:
                with self.cond:
                    self.job = None
                parts.helped.set()


def release_helper() -> bool:
    """End the branch searches' idle helper thread in this process (before a fork, so that the
    process is one thread again); False, and nothing ended, while a search is using it."""
    return _Helper.release()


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


# --- the held-spin family, by pseudo-arclength continuation ------------------------------------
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


class _Family:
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


def _tangent(J: np.ndarray, previous: np.ndarray) -> np.ndarray | None:
    """Unit null vector of J (10, 11) oriented along `previous` (11,); None where singular."""
    ok, t = null_vector(np.ascontiguousarray(J, dtype=float),
                        np.ascontiguousarray(previous, dtype=float))
    return t if ok else None


def _correct(fam: _Family, up: np.ndarray, t: np.ndarray, J: np.ndarray):
    """Newton-Broyden corrector onto the family from the predicted point `up`, on the plane
    normal to the tangent t; returns (u, full residual, updated J, iterations) or None."""
    if hasattr(fam.system, "correct"):  # compiled
        J = np.ascontiguousarray(J, dtype=float).copy()
        try:
            it, un, g = fam.system.correct(up, np.ascontiguousarray(t), J, fam.scale, fam.rows,
                                           CORRECTOR_TOL, CORRECTOR_ITERATIONS)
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


def _held(fam: _Family, q: np.ndarray, spin: float) -> np.ndarray | None:
    """q (11,) of the family at `spin` (rad/s): every residual but the spin torque settled by the
    trust-region solve from q (11,) with that spin; None where it does not settle."""
    r = _powell(fam.system, with_spin(q, spin), fam.p, NO_SPIN, NO_SPIN, maxfev=600)
    fam.nfev += r.nfev
    return r.x if r.converged and r.x[2] > 0.0 else None


def _across_kink(fam: _Family, u: np.ndarray, t: np.ndarray):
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


#: why a walk ended, by the code of the compiled walk (samara_mj.steady.equations.WALK_*)
WALK_ENDS = {WALK_STEPS: "the step limit", WALK_JOINED: "it joins a family walked before",
             WALK_COLLAPSED: "the wing collapses (its edge cords go slack)",
             WALK_RANGE: "the end of the spin range", WALK_SINGULAR: "singular",
             WALK_SLACK: f"the wing stays slack ({SLACK_STEPS} points in a row with a slack cord)",
             WALK_SLACK_FALLING: "the wing stays slack as the spin falls "
                                 f"({SLACK_STEPS_FALLING} points in a row with a slack cord, "
                                 f"{SLACK_STEPS_FALLING_UNTAUT} before any point is taut)"}
FAILS = "the wing no longer holds together (the continuation fails)"


def _stop(pt: FamilyPoint, u, spin_range, stretch: np.ndarray, walked: Walked) -> str | None:
    """Why a walk ends at its new point pt, u (11,) in the family's coordinates (None: it goes
    on); its stretch (5,) is updated in place
    (:func:`samara_mj.steady.equations.stretch_end`)."""
    if pt.collapsed:
        return WALK_ENDS[WALK_COLLAPSED]
    if not spin_range[0] <= pt.spin <= spin_range[1]:
        return WALK_ENDS[WALK_RANGE]
    why = stretch_end(stretch, pt.taut, pt.spin, pt.depth, walked.near(u), STRETCH_LIMITS)
    return WALK_ENDS[why] if why >= 0 else None


def _first_stretch(pt: FamilyPoint) -> np.ndarray:
    """The stretch (5,) of a walk that starts at pt (see :func:`_stop`)."""
    stretch = np.empty(STRETCH_SIZE)
    new_stretch(pt.taut, pt.spin, pt.depth, stretch)
    return stretch


def _accept(fam: _Family, pts: list, un, g, J, t, spin_range, stretch, walked: Walked,
            fresh: bool):
    """Add the point un (its full residual g) to the walk pts; (why the walk ends there or None,
    Jacobian, tangent): a fresh Jacobian where `fresh`, the tangent from J along t; its stretch
    (5,) is updated in place (see :func:`_stop`)."""
    pt = fam.point(un, g)
    pts.append(pt)
    why = _stop(pt, un, spin_range, stretch, walked)
    if why is not None:
        return why, J, t
    if fresh:
        J, _ = fam.jac(un, g[fam.rows])
    t_new = _tangent(J, t)
    if t_new is None:
        return WALK_ENDS[WALK_SINGULAR], J, t
    return None, J, t_new


def trace(fam: _Family, q0: np.ndarray, direction: float, spin_range: tuple[float, float],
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
                    return pts, WALK_ENDS[WALK_SINGULAR]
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
    return pts, WALK_ENDS[WALK_STEPS]


def _trace_compiled(fam: _Family, u, J, t, pts: list, spin_range, walked: Walked
                    ) -> tuple[list[FamilyPoint], str]:
    """The loop of :func:`trace` in the system's compiled walk; back here only to cross a kink
    (the trust-region solve of :func:`_across_kink`), with the same steps and ends."""
    h, left, stretch = STEP_FIRST, MAX_STEPS, _first_stretch(pts[0])
    while True:
        why, k, (Q, spins, G3, taut, collapsed, depth), u, J, t, h, nfev = fam.system.walk(
            u, J, t, h, left, stretch, STRETCH_LIMITS, walked.u, walked.starts, JOIN_DISTANCE,
            spin_range, fam.scale, fam.rows, CORRECTOR_TOL,
            CORRECTOR_ITERATIONS, STEP_MIN, STEP_MAX)
        fam.nfev += nfev
        left -= k
        pts.extend(FamilyPoint(q, float(w), float(g3), bool(a), bool(c), float(s))
                   for q, w, g3, a, c, s in zip(Q, spins, G3, taut, collapsed, depth))
        if why != WALK_KINK:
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
            return pts, WALK_ENDS[WALK_STEPS]


#: a point where the spin torque comes closer to zero than DIP_RATIO of both its neighbours'
#: without changing sign is a dip: a close pair of steady states may lie inside it, between the
#: walk's points; DIP_POINTS held-spin points, evenly spaced in spin, look inside
DIP_RATIO, DIP_POINTS = 0.5, 8
#: regula-falsi steps over held-spin points that confine a root to the walk's bracket, where
#: the Newton from the bracket's interpolated start leaves it
BRACKET_STEPS = 8


def _held_point(fam: _Family, q: np.ndarray, spin: float) -> FamilyPoint | None:
    """The family's point at `spin` (rad/s) settled from q (11,) (:func:`_held`), or None."""
    x = _held(fam, q, spin)
    return None if x is None else fam.point(fam.u(x))


def _bracket_pairs(points) -> list[tuple[FamilyPoint, FamilyPoint]]:
    """The consecutive pairs of points, one taut, between which the spin torque changes sign."""
    return [(a, b) for a, b in zip(points[:-1], points[1:])
            if (a.g3 > 0.0) != (b.g3 > 0.0) and (a.taut or b.taut)]


def _dip_pairs(fam: _Family, walk) -> list[tuple[FamilyPoint, FamilyPoint]]:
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


def _confined(fam: _Family, a: FamilyPoint, b: FamilyPoint) -> FamilyPoint | None:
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


def _reversed(fam: _Family, q: np.ndarray, a: FamilyPoint, b: FamilyPoint) -> bool:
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
    fam = _Family(p, sub)
    found = []
    pairs = [(a, b, 0) for a, b in _bracket_pairs(walk) + _dip_pairs(fam, walk)]
    while pairs:
        a, b, splits = pairs.pop(0)
        w = a.g3 / (a.g3 - b.g3)
        qs = a.q + w * (b.q - a.q)
        try:
            r = _newton(sub, qs, p, tol=tol, max_iter=max_iter)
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
                r = _newton(sub, start.q, p, tol=tol, max_iter=max_iter)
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
    fam = _Family(p, system)
    _, guess_sink = first_guess_rates(p)
    spin_range = tuple(r * guess_sink / p.rotor_radius for r in TIP_SPEED_RATIO_RANGE)
    nfev = 0
    walks: list[list[FamilyPoint]] = []
    walked = Walked()  # the walks' points in the family's coordinates
    ends: list[tuple[str, str]] = []

    fresh = getattr(system, "fresh", lambda: system)  # a copy with its own in-flow memory

    def walk_from(q0, direction, walked):
        family = _Family(p, fresh())
        points, why = trace(family, q0, direction, spin_range, walked)
        return points, why, family.nfev

    compiled = hasattr(system, "walk") and hasattr(system, "seed_trial")
    threaded = compiled and default_threads() > 1
    parts = _Parts(lambda i, j, stop: _trial(p, system, i, j, stop), threaded=threaded)
    try:
        for i in range(len(SEED_SPINS)):
            q0, n = parts.seed(i)
            nfev += n
            if q0 is None or walked.near(fam.u(q0)):
                continue
            # the walk up first: it mostly runs on to the range's end, the longer of the two,
            # and the caller, free at once, takes it; the helper the walk down when it is free
            for direction in (1.0, -1.0):
                parts.post(("walk", i, direction),
                           lambda d=direction, q=q0, w=walked: walk_from(q, d, w))
            (down, why_down, n_down), (up, why_up, n_up) = (
                parts.result(("walk", i, d)) for d in (-1.0, 1.0))
            nfev += n_down + n_up
            walks.append(down[::-1] + up[1:])
            walked = walked.add(fam.u_of_points(walks[-1]))
            ends.append((why_down, why_up))
            if threaded:  # its roots are polished by a thread that is free, beside the search
                parts.post(("polish", len(walks) - 1),
                           lambda w=walks[-1]: polish_walk(p, w, fresh(), tol=tol,
                                                          max_iter=max_iter),
                           urgent=False)
        # (each walk's polish on a system of its own, as a part: the same on one core)
        polished = ([parts.result(("polish", k)) for k in range(len(walks))] if threaded else
                    [polish_walk(p, w, fresh(), tol=tol, max_iter=max_iter) for w in walks])
    finally:
        parts.close()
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


# --- the answer -------------------------------------------------------------------------------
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
        r = _newton(system, q0, p, tol=tol, max_iter=max_iter, reuse_jacobian=True)
    except FloatingPointError:  # the residual is not finite at the start
        return None
    evaluate = system.raw_residual
    if not r.converged or invalid(p, evaluate, r.x) is not None:
        return None
    res = report(p, method, evaluate, r.x, converged=True, status=Status.CONVERGED,
                 message=f"{r.message} from a warm start", iterations=r.iterations, nfev=r.nfev,
                 residual_norm=r.residual_norm, wall_s=time.perf_counter() - t0, log=r.log)
    return flag_extension(p, dataclasses.replace(res, warm=True))


def polish(p: Params, system, method: str, q, *, nfev: int,
           iterations: int, t0: float, message: str, tol: float = TOLERANCE) -> SteadyResult:
    """The result of a root found by the branch search (already polished by `iterations` of
    Newton: checked here once more), counted."""
    r = _newton(system, q, p, tol=tol, max_iter=4)
    res = report(p, method, system.raw_residual, r.x, converged=r.converged, status=r.status,
                 message=message, iterations=iterations + r.iterations, nfev=nfev + r.nfev,
                 residual_norm=r.residual_norm, wall_s=time.perf_counter() - t0, log=r.log)
    return flag_extension(p, res)


def failure(p: Params, method: str, evaluate: Evaluate, status: Status, message: str, *,
            q=None, nfev: int = 0, t0: float, branches=()) -> SteadyResult:
    """A result that is no answer: status, message with advice, no numbers reported."""
    if status in ADVICE:
        message = f"{message}; {ADVICE[status]}"
    if q is None:
        spin, sink = first_guess_rates(p)
        q = start_from(p, spin=spin, sink=sink)
    res = report(p, method, evaluate, q, converged=False, status=status, message=message,
                 nfev=nfev, wall_s=time.perf_counter() - t0)
    return dataclasses.replace(res, branches=tuple(branches))


__all__ = ["ADVICE", "BranchSearch", "FamilyPoint", "STALL_ALPHA", "SteadyResult", "TOLERANCE",
           "branch_search", "equilibria", "failure", "invalid", "polish",
           "report", "select", "warm_solve", "x_scale"]
