"""The branch search's first equilibria: the wing settled at a held spin, from a few trials.

Step 1 of the search (:mod:`samara_mj.steady.solve`): the structure alone (cone, tip pose,
centre of rotation) at a trial spin and sink, then the sink released; Powell's hybrid method on
these subsystems, from the geometric start of :func:`samara_mj.core.lunar.start_from` (with the
cone, of a few, that leaves the least structural residual), trying a few spins and shapes. The
paper's system has a trial compiled in one call (:func:`samara_mj.steady.powell.seed_trial`);
MuJoCo's uses MINPACK's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from samara_mj.core.lunar import first_guess_rates, start_from
from samara_mj.core.params import Params

from .powell import Subsystem
from .result import x_scale

#: residual and unknown indices: G3 is the centerbody spin torque, G4 its vertical force
#: residual and unknown indices: G3 is the centerbody spin torque, G4 its vertical force
STRUCTURE = np.array([0, 1, 4, 5, 6, 7, 8, 9, 10])


NO_SPIN = np.array([0, 1, 3, 4, 5, 6, 7, 8, 9, 10])


@dataclass(frozen=True)
class _Sub:
    x: np.ndarray
    converged: bool
    nfev: int


def _powell(system, q0: np.ndarray, p: Params, cols: np.ndarray, rows: np.ndarray, *,
            maxfev: int = 3000) -> _Sub:
    """Square subsystem residual(q)[rows] = 0 over q[cols] by Powell's hybrid method: the
    system's compiled one (:func:`samara_mj.steady.powell.sub_solve`) where it has one, else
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
        sub = Subsystem(np.asarray(cols, dtype=np.int64), np.ascontiguousarray(scale, dtype=float),
                        np.asarray(rows, dtype=np.int64), np.full(cols.size, 1e-7), int(maxfev),
                        1e-12)
        z, worst, nfev = system.sub_solve(np.ascontiguousarray(q0[cols] / scale),
                                          np.ascontiguousarray(q0, dtype=float), sub)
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


def _trial(p: Params, system, i: int, j: int) -> tuple[np.ndarray | None, int]:
    """One trial of step 1 of the search, shape SEED_SHAPES[j] at trial spin SEED_SPINS[i]: from
    its geometric start (:func:`_seed_start`) the structure settled and then, the sink released,
    settled again; (q or None, evaluations spent). It starts its in-flow afresh, so its result
    does not depend on what ran before it."""
    spin, sink, twist = _seed_shapes(p, SEED_SPINS[i:i + 1])[0, j]
    if hasattr(system, "seed_trial"):  # compiled: the whole trial in one call
        trial = system.trial_settings(_seed_cones(p), x_scale(p), STRUCTURE, NO_SPIN,
                                      (3000, 1e-12, 1e-8))
        settled, q, nfev = system.fresh().seed_trial(spin, sink, twist, trial)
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
    """First equilibria of the wing at held spins (step 1 of the search), one trial spin after
    another: yields (q or None, evaluations spent). (A seed inside the spin range of a family
    already walked is not skipped: another family may lie at the same spins.)"""
    for i in range(len(SEED_SPINS)):
        trials: dict = {}
        for j in range(len(SEED_SHAPES)):
            trials[i, j] = _trial(p, system, i, j)
            if trials[i, j][0] is not None:
                break
        yield _seed(trials, i)


__all__ = ["NO_SPIN", "SEED_CONES_DEG", "SEED_SHAPES", "SEED_SPINS", "STRUCTURE", "equilibria"]
