"""The steady answer's record: SteadyResult, how one is built from a solution, checked, and failed.

Shared by both methods (the paper's equations and MuJoCo's) and by every search: the branch
search's roots, the warm Newton's answer and a failure all come out as one SteadyResult.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from samara_mj.core import geometry
from samara_mj.core.layout import O
from samara_mj.core.lunar import (Q_NAMES, body_euler, descent_speed, first_guess_rates, spin_of,
                                  start_from)
from samara_mj.core.params import Params
from samara_mj.core.status import Status

ResidualFn = Callable[[np.ndarray], np.ndarray]
Evaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]

TOLERANCE = 1e-10  # scaled residual (forces / weight, moments / (weight x rotor radius))


#: tip angle of attack above which a state is on the "stalled" branch, rad
STALL_ALPHA = math.radians(15.0)


def x_scale(p: Params) -> np.ndarray:
    """Typical sizes of the 11 unknowns (SI), for steps and finite differences."""
    length = 0.1 * p.chord
    return np.array([100.0, 100.0, 100.0, 10.0, length, length, length, 0.1, 0.1, length, length])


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


@dataclass(frozen=True)
class SolveCounts:
    """How a result was reached: iterations of its Newton, residual evaluations in all, the max
    of the scaled residual, s of the solve, and the Newton's log."""

    iterations: int = 0
    nfev: int = 0
    residual_norm: float = math.inf
    wall_s: float = 0.0
    log: tuple = ()


def report(p: Params, method: str, evaluate: Evaluate, q, *, converged: bool, status: Status,
           message: str, counts: SolveCounts = SolveCounts()) -> SteadyResult:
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
        iterations=int(counts.iterations), nfev=int(counts.nfev),
        residual_norm=float(counts.residual_norm), wall_s=float(counts.wall_s),
        log=tuple(counts.log), params=p)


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


def failure(p: Params, method: str, evaluate: Evaluate, status: Status, message: str, *,
            q=None, nfev: int = 0, t0: float, branches=()) -> SteadyResult:
    """A result that is no answer: status, message with advice, no numbers reported."""
    if status in ADVICE:
        message = f"{message}; {ADVICE[status]}"
    if q is None:
        spin, sink = first_guess_rates(p)
        q = start_from(p, spin=spin, sink=sink)
    res = report(p, method, evaluate, q, converged=False, status=status, message=message,
                 counts=SolveCounts(nfev=nfev, wall_s=time.perf_counter() - t0))
    return dataclasses.replace(res, branches=tuple(branches))


__all__ = ["ADVICE", "Evaluate", "ResidualFn", "STALL_ALPHA", "SolveCounts", "SteadyResult", "TOLERANCE",
           "failure", "flag_extension", "invalid", "report", "x_scale"]
