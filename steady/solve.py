"""Steady lunar rotation: the automatic start, the staged solve, and the result record.

The residual function is supplied by the caller (the paper's equations or MuJoCo's), so both
methods share the cold start and the damped Newton of :mod:`samara_mj.steady.newton`.

Cold start (DESIGN section 2 lists why a naive start fails):

1. the structure alone, at a trial spin and sink: cone, tip pose and centre of rotation solved
   with spin and sink held, from the geometric start, trying a few spins from high to low (the
   centrifugal load stiffens the wing);
2. the sink released, the spin still held (10 unknowns, all residuals but the spin torque G3);
3. the spin stepped up or down, in the direction the spin torque points, until G3 changes sign,
   each step warm-started from the last; a secant on the bracket closes in on G3 = 0.
   Steps 1-3 use MINPACK's hybrid Powell method (trust region) on the subsystems;
4. the full 11-unknown Newton with full steps to round-off.

A result counts as a solution only with all four cords taut, positive spin and the residual at
the tolerance; anything else is reported as not converged with the reason.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from samara_mj import geometry
from samara_mj.params import Params

from .lunar import Q_NAMES, body_euler
from .newton import NewtonResult, damped_newton
from scipy import optimize

ResidualFn = Callable[[np.ndarray, float], np.ndarray]

#: residual and unknown indices: G3 is the centerbody spin torque, G4 its vertical force
STRUCTURE = np.array([0, 1, 4, 5, 6, 7, 8, 9, 10])
NO_SPIN = np.array([0, 1, 3, 4, 5, 6, 7, 8, 9, 10])
ALL = np.arange(11)
TOLERANCE = 1e-10  # scaled residual (forces / weight, moments / (weight x rotor radius))


def x_scale(p: Params) -> np.ndarray:
    """Typical sizes of the 11 unknowns (SI), for steps and finite differences."""
    length = 0.1 * p.chord
    return np.array([100.0, 100.0, 100.0, 10.0, length, length, length, 0.1, 0.1, length, length])


def start_from(p: Params, *, spin: float, sink: float, flap: float | None = None,
               cone: float | None = None, twist: float = 0.0) -> np.ndarray:
    """Unknowns q (11,) of a geometric start: spin (rad/s), sink (m/s), angles (rad).

    Flap and cone default to atan(z1w / y1w): the cords' pull passes near the centerbody c.g.,
    the span is then horizontal. The wing extends radially outward at phi_1 = 180 deg in this
    frame, so omega = spin (0, -sin cone, cos cone). The cords are pre-stretched by the
    centrifugal load so that none starts slack.
    """
    beta = math.atan2(p.root_z, p.root_y) if flap is None else flap
    theta = beta if cone is None else cone
    omega = spin * np.array([0.0, -math.sin(theta), math.cos(theta)])
    pos, rot = geometry.tip_pose_from_flap_twist(p, beta, twist)
    radius = p.root_y * math.cos(beta) + p.root_z * math.sin(beta) + p.span
    stretch = p.tip_mass * spin**2 * radius / (3.0 * p.cord_stiffness)
    pos = pos + stretch * np.array([0.0, math.cos(beta), math.sin(beta)])
    psi2, theta2 = geometry.zxz_of_axis(rot[:, 2])
    return np.array([*omega, -sink, *pos, psi2, theta2, 0.0, 0.0])


def spin_of(q: np.ndarray) -> float:
    """Spin rate psi_1-dot (rad/s) of unknowns q."""
    return float(body_euler(np.ascontiguousarray(q[0:3], dtype=float))[2])


def with_spin(q: np.ndarray, spin: float) -> np.ndarray:
    """q with the angular velocity rescaled to the given spin rate, cone and phi kept."""
    out = q.copy()
    out[0:3] *= spin / spin_of(q)
    return out


def first_guess_rates(p: Params) -> tuple[float, float]:
    """(spin rad/s, sink m/s) to start from: an actuator disc of thrust coefficient 0.35 on the
    descent speed, and a tip-speed ratio of 1.6 (typical of the Table-1 solutions)."""
    area = math.pi * p.rotor_radius**2
    sink = math.sqrt(2.0 * p.weight / (p.air_density * area * 0.35))
    return 1.6 * sink / p.rotor_radius, sink


@dataclass(frozen=True)
class ColdStart:
    """Outcome of :func:`cold_start`: the start for the final Newton, or why there is none."""

    q: np.ndarray | None
    message: str
    nfev: int
    spin_bracket: tuple[float, float] | None = None
    scanned: tuple[tuple[float, float], ...] = field(default=())  # (spin rad/s, scaled G3)
    roots: tuple = field(default=())  # with all_roots: a start near each sign change of G3


def _newton(fun, q, p, **kw) -> NewtonResult:
    return damped_newton(fun, q, x_scale=x_scale(p), max_step=2.0, **kw)


@dataclass(frozen=True)
class _Sub:
    x: np.ndarray
    converged: bool
    nfev: int
    message: str


def _powell(fun, q0: np.ndarray, p: Params, cols: np.ndarray, rows: np.ndarray, *,
            maxfev: int = 3000) -> _Sub:
    """Square subsystem fun(q)[rows] = 0 over q[cols] by MINPACK's hybrid Powell method.

    Used only to get near a solution: the trust region keeps it out of the stalls that the
    tension-only cords and the stalled sections put in a plain Newton's way. The result is
    always polished by :func:`damped_newton`, and checked by the caller.
    """
    scale = x_scale(p)[cols]

    def f(z):
        q = q0.copy()
        q[cols] = z * scale
        r = fun(q)[rows]
        return r if np.all(np.isfinite(r)) else np.full(rows.size, 1e6)

    sol = optimize.root(f, q0[cols] / scale, method="hybr", options={"xtol": 1e-12, "maxfev": maxfev})
    q = q0.copy()
    q[cols] = sol.x * scale
    ok = bool(np.all(np.isfinite(sol.fun)) and np.max(np.abs(sol.fun)) < 1e-8)
    return _Sub(q, ok, int(sol.nfev), str(sol.message).strip().splitlines()[0])


def cold_start(p: Params, residual: ResidualFn, *, spin: float | None = None,
               sink: float | None = None, spin_factor: float = 1.15,
               spin_range: tuple[float, float] = (2.0 * math.pi * 2.0, 2.0 * math.pi * 200.0),
               restoring_only: bool = True, all_roots: bool = False) -> ColdStart:
    """Find a start close to a steady state (steps 1-3 of the module docstring).

    residual : (q, aero_scale) -> scaled residual (11,).
    spin, sink : rad/s and m/s to try first (default: :func:`first_guess_rates`).
    spin_factor : ratio of successive spins in the search. spin_range : rad/s searched.
    restoring_only : accept only a root where the spin torque restores the spin (positive below,
    negative above), the kind a release can settle into; others are passed over.
    all_roots : walk the whole spin range both ways and return a start near every sign change
    of the spin torque (``roots``), for the branch search.
    """
    guess_spin, guess_sink = first_guess_rates(p)
    sink = guess_sink if sink is None else sink
    spins = (1.6 * guess_spin, 1.25 * guess_spin, 2.0 * guess_spin, guess_spin, 2.5 * guess_spin)
    if spin is not None:
        spins = (spin,) + spins
    full = lambda z: residual(z, 1.0)  # noqa: E731
    nfev = 0

    def settle(qs, maxfev=3000):
        res = _powell(full, qs, p, NO_SPIN, NO_SPIN, maxfev=maxfev)
        return res, float(full(res.x)[2]) if res.converged else math.nan

    q = None
    seeds = [(s, v) for v in (sink, 1.4 * sink) for s in spins]
    for trial, trial_sink in seeds:
        r = _powell(full, start_from(p, spin=trial, sink=trial_sink), p, STRUCTURE, STRUCTURE)
        nfev += r.nfev
        if not r.converged:
            continue
        r, g3 = settle(r.x)
        nfev += r.nfev
        if r.converged:
            q, spin = r.x, trial
            break
    if q is None:
        return ColdStart(None, "the wing found no equilibrium with the weight carried at any trial "
                         f"spin ({', '.join(f'{s / (2 * math.pi):.0f}' for s in spins)} Hz)", nfev)
    scanned = [(spin, g3)]

    def walk(direction, *, stop_at_first):
        """Step the spin one way from the start; returns the sign changes of G3 met, in order,
        each as ((q, spin, g3) at the lower spin, (q, spin, g3) at the higher spin)."""
        nonlocal nfev
        found = []
        ends.append(None)
        factor = spin_factor
        prev = (q, spin, g3)
        while True:
            trial_spin = prev[1] * factor**direction
            if not spin_range[0] <= trial_spin <= spin_range[1]:
                return found
            # a warm step settles in well under a hundred evaluations; one that does not is
            # better retried with a smaller step than pursued
            r, g = settle(with_spin(prev[0], trial_spin), maxfev=300)
            nfev += r.nfev
            if not r.converged:
                if factor < spin_factor ** 0.25:
                    ends[-1] = prev
                    return found  # the wing no longer holds together this way
                factor = math.sqrt(factor)  # smaller steps through a difficult region
                continue
            scanned.append((trial_spin, g))
            here = (r.x, trial_spin, g)
            if (g > 0.0) != (prev[2] > 0.0):
                found.append((prev, here) if direction > 0 else (here, prev))
                if stop_at_first and (found[-1][0][2] > 0.0 or not restoring_only):
                    return found
            prev = here

    def refine(bracket):
        """Secant (Illinois) on a bracket of G3: the settled q nearest G3 = 0."""
        nonlocal nfev
        (qa, a, fa), (qb, b, fb) = bracket
        side = 0
        for _ in range(30):
            m = (a * fb - b * fa) / (fb - fa)
            rm, fm = settle(with_spin(qa if abs(m - a) < abs(m - b) else qb, m))
            nfev += rm.nfev
            if not rm.converged:
                break
            if abs(fm) < 1e-6 or abs(b - a) < 1e-9 * abs(m):
                return rm.x
            if (fm > 0.0) == (fb > 0.0):
                b, fb, qb = m, fm, rm.x
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a, fa, qa = m, fm, rm.x
                if side == 1:
                    fb *= 0.5
                side = 1
        return qa if abs(fa) < abs(fb) else qb

    ends: list = []
    if all_roots:
        found = walk(-1.0, stop_at_first=False)[::-1] + walk(1.0, stop_at_first=False)
        roots = tuple(refine(b) for b in found)
        return ColdStart(roots[0] if roots else None, f"{len(roots)} sign changes of the spin torque",
                         nfev, None, tuple(scanned), roots)
    # A release spins up from low spin and stops at the first root where the spin torque turns
    # from positive to negative: look below the start first, then above it.
    below = walk(-1.0, stop_at_first=False)
    restoring_below = [b for b in below if b[0][2] > 0.0 or not restoring_only]
    if restoring_below:
        bracket = restoring_below[-1]  # the lowest spin
    else:
        above = walk(1.0, stop_at_first=True)
        restoring = [b for b in above if b[0][2] > 0.0 or not restoring_only]
        others = below[::-1] + above
        # only roots the spin torque does not restore: the stability analysis says more
        bracket = restoring[0] if restoring else (others[0] if others else None)
    if bracket is None:
        # the sign change may sit where the settled wing folds over: let the spin go free too
        for end in ends:
            if end is None:
                continue
            r = _powell(full, end[0], p, ALL, ALL)
            nfev += r.nfev
            if r.converged:
                return ColdStart(r.x, "found with the spin free past the end of the spin search",
                                 nfev, None, tuple(scanned))
        return ColdStart(None, "the spin torque does not change sign between "
                         f"{spin_range[0] / (2 * math.pi):.0f} and {spin_range[1] / (2 * math.pi):.0f} Hz "
                         "where the wing holds together (no lunar rotation found)", nfev, None,
                         tuple(scanned))
    lo, hi = bracket[0][1], bracket[1][1]
    return ColdStart(refine(bracket), "bracketed", nfev, (lo, hi), tuple(scanned))


STALL_ALPHA = math.radians(15.0)  # tip angle of attack above which a branch is called "stalled"


@dataclass(frozen=True)
class SteadyResult:
    """Steady lunar rotation of one configuration (SI units and radians).

    converged : True only with the residual at tolerance, all cords taut and positive spin.
    status : "converged", or why not ("no_start", "max_iterations", "stalled", "singular",
    "slack_cord", "no_spin"). message : one line for a person.
    q : (11,) the paper's unknowns (Q_NAMES); sink_rate (m/s, positive down), spin_rate
    (psi_1-dot, rad/s), cone_angle (theta_1, rad), phi_angle (phi_1, rad), flap_angle (beta, rad),
    tip_twist (tau, rad, leading edge up), tip_alpha (rad, outermost strip), cord_tensions (4,) N in
    geometry.CORD_NAMES order, inflow (w_i, m/s), thrust (N), branch ("stalled" or "low-alpha").
    iterations : of the final Newton; nfev : residual evaluations in all; residual_norm : max of the
    scaled residual; wall_time : s.
    """

    method: str
    name: str
    converged: bool
    status: str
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
    branch: str
    iterations: int
    nfev: int
    residual_norm: float
    wall_time: float
    log: tuple = field(default=(), repr=False)
    params: Params | None = field(default=None, repr=False)

    @property
    def q_named(self) -> dict[str, float]:
        """The 11 unknowns by name (SI)."""
        return {k: float(v) for k, v in zip(Q_NAMES, self.q)}


Evaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def solve(p: Params, residual: ResidualFn, evaluate: Evaluate, *, method: str,
          start: "SteadyResult | np.ndarray | None" = None, tol: float = TOLERANCE,
          max_iter: int = 40) -> SteadyResult:
    """Steady state from a residual function; see :func:`samara_mj.steady.steady_state`.

    residual : (q, aero_scale) -> scaled residual (11,). evaluate : q -> (raw residual,
    aerodynamic kernel output, cord tensions) for the report. start : a previous result or q to
    warm-start from; the cold start runs when there is none or the warm start fails.
    """
    t0 = time.perf_counter()
    nfev = 0
    full = lambda z: residual(z, 1.0)  # noqa: E731
    result = None
    if start is not None:
        if isinstance(start, SteadyResult):
            q0 = start.q if start.params is None else adapt_start(start.q, start.params, p)
        else:
            q0 = np.asarray(start, dtype=float)
        if q0.shape != (11,):
            raise ValueError(f"start: expected 11 unknowns, got shape {q0.shape}")
        result = damped_newton(full, q0, x_scale=x_scale(p), tol=tol, max_iter=max_iter, max_step=2.0)
        nfev += result.nfev
        if not (result.converged and _valid(p, evaluate, result.x) is None):
            result = None
    if result is None:
        cs = cold_start(p, residual)
        nfev += cs.nfev
        if cs.q is None:
            return _report(p, method, evaluate, start_q(p), False, "no_start",
                           cs.message + "; " + ADVICE["no_start"], 0, nfev,
                           math.inf, time.perf_counter() - t0, ())
        result = damped_newton(full, cs.q, x_scale=x_scale(p), tol=tol, max_iter=max_iter, max_step=2.0)
        nfev += result.nfev
    status, message = result.status, result.message
    if result.converged:
        problem = _valid(p, evaluate, result.x)
        if problem is not None:
            status, message = problem
    if status != "converged":
        message = f"{message}; {ADVICE.get(status, ADVICE['no_start'])}"
    report = _report(p, method, evaluate, result.x, status == "converged", status, message,
                     result.iterations, nfev, result.residual_norm, time.perf_counter() - t0, result.log)
    if report.converged:
        vd = _descent_speed(p, report.q)
        if vd > 0 and report.inflow / vd > 0.5:
            # past a = 1/2 the paper's momentum formula has no root: the sink rests on the
            # empirical extension of samara_mj.inflow (the vortex-ring / turbulent-wake region)
            report = dataclasses.replace(report, message=report.message + (
                f"; the in-flow is {report.inflow / vd:.2f} of the descent speed, on the empirical"
                " extension of the momentum formula (vortex-ring region): treat the sink with care"))
    return report


#: what to try, by status of a solve that did not finish
ADVICE = {
    "no_start": "try a neighbouring configuration first and continue from it (samara sweep), or "
                "check that the tip mass holds the wing out",
    "max_iterations": "start from a neighbouring solution (samara sweep) or look for other "
                      "branches (samara steady --branches)",
    "stalled": "the residual stopped falling: start from a neighbouring solution, or look for "
               "other branches (samara steady --branches)",
    "singular": "the Jacobian is singular (a fold of the branch): move the configuration a little",
    "slack_cord": "a wing with slack cords is no lunar rotation: more tip mass or a shorter span",
    "no_spin": "no spin: look for other branches (samara steady --branches)",
}


def _descent_speed(p: Params, q: np.ndarray) -> float:
    """V_d = -W0, the axial descent speed of the centerbody relative to the air, m/s."""
    from .lunar import lunar_state

    _, R1, v1, *_ = lunar_state(np.ascontiguousarray(q, dtype=float), p.body_mass, p.tip_mass)
    return float(-(R1.T @ v1)[2])


def adapt_start(q: np.ndarray, old: Params, new: Params) -> np.ndarray:
    """The unknowns of a solution for `old` carried over to the geometry of `new`: the wing's
    shape kept, stretched to the new span and root and shifted to the new tip c.g., so that the
    stiff cords do not start far from their length (a warm start for a neighbouring design)."""
    from samara_mj.steady.lunar import rot_zxz

    out = np.array(q, dtype=float)
    d = rot_zxz(q[7], q[8], 0.0)[:, 2]  # rod axis in the centerbody frame
    root_old = np.array([0.0, old.root_y, old.root_z])
    root_new = np.array([0.0, new.root_y, new.root_z])
    rod_mid = q[4:7] + (0.5 - old.tip_cg_fraction) * old.chord * d
    rod_mid = root_new + (rod_mid - root_old) * (new.span / old.span)
    out[4:7] = rod_mid - (0.5 - new.tip_cg_fraction) * new.chord * d
    return out


def start_q(p: Params) -> np.ndarray:
    """The geometric start at the first-guess spin and sink (for reports of a failed start)."""
    spin, sink = first_guess_rates(p)
    return start_from(p, spin=spin, sink=sink)


def _valid(p: Params, evaluate: Evaluate, q: np.ndarray):
    """None for a physical solution, else (status, message): taut cords and positive spin."""
    _, _, tensions = evaluate(q)
    if spin_of(q) <= 0.0:
        return "no_spin", "the solution found does not spin (the false solution of DESIGN section 2)"
    slack = [name for name, t in zip(geometry.CORD_NAMES, tensions) if not t > 0.0]
    if slack:
        return "slack_cord", f"the solution found has slack cords ({', '.join(slack)}); not a lunar rotation"
    return None


def _report(p, method, evaluate, q, converged, status, message, iterations, nfev, residual_norm,
            wall, log) -> SteadyResult:
    from samara_mj import aero

    _, out, tensions = evaluate(q)
    phi, theta, spin = body_euler(np.ascontiguousarray(q[0:3], dtype=float))
    alpha_tip = float(out[aero.O_ALPHA_TIP])
    return SteadyResult(
        method=method, name=p.name, converged=bool(converged), status=status, message=message,
        q=np.array(q, dtype=float), sink_rate=float(-q[3]), spin_rate=float(spin),
        cone_angle=float(theta), phi_angle=float(phi), flap_angle=float(out[aero.O_FLAP]),
        tip_twist=float(out[aero.O_TWIST]), tip_alpha=alpha_tip,
        cord_tensions=np.array(tensions, dtype=float), inflow=float(out[aero.O_INFLOW]),
        thrust=float(out[aero.O_THRUST]),
        branch="stalled" if abs(alpha_tip) > STALL_ALPHA else "low-alpha",
        iterations=int(iterations), nfev=int(nfev), residual_norm=float(residual_norm),
        wall_time=float(wall), log=tuple(log), params=p)


def branches(p: Params, residual: ResidualFn, evaluate: Evaluate, *, method: str,
             tol: float = TOLERANCE, max_iter: int = 40) -> list[SteadyResult]:
    """Every steady branch the spin search finds (DESIGN section 2), lowest spin first.

    The spin is walked over its whole range from several starts; each sign change of the spin
    torque is polished by the final Newton; duplicates and non-solutions are dropped.
    """
    t0 = time.perf_counter()
    full = lambda z: residual(z, 1.0)  # noqa: E731
    found: list[SteadyResult] = []
    guess_spin, guess_sink = first_guess_rates(p)
    for spin in (1.6 * guess_spin, 0.8 * guess_spin, 3.2 * guess_spin):
        cs = cold_start(p, residual, spin=spin, all_roots=True)
        for q in cs.roots:
            r = damped_newton(full, q, x_scale=x_scale(p), tol=tol, max_iter=max_iter, max_step=2.0)
            if not r.converged or _valid(p, evaluate, r.x) is not None:
                continue
            res = _report(p, method, evaluate, r.x, True, "converged", r.message, r.iterations,
                          cs.nfev + r.nfev, r.residual_norm, time.perf_counter() - t0, r.log)
            if all(abs(res.spin_rate - f.spin_rate) > 1e-6 * res.spin_rate for f in found):
                found.append(res)
    return sorted(found, key=lambda r: r.spin_rate)
