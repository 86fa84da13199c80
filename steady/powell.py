"""Powell's hybrid method on square subsystems of the residual, compiled, and the branch search's
trials of a first equilibrium built on it.

MINPACK's hybrj without its QR factors (n is at most 11), with the in-flow of each evaluation
started from its neighbour's; a whole trial (the structure settled, then the sink released) is one
call. The subsystem and the trial's settings are NamedTuples, which numba reads as values.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from samara_mj.core.layout import O_SIZE, slots
from samara_mj.core.params import Params

from .dense import dogleg, vector_norm
from .equations import INFLOW, scaled_residual_into


class Subsystem(NamedTuple):
    """A square subsystem of the scaled residual: rows `rows` (int64 (n,)) over the unknowns
    q[cols] = z * zscale (cols int64 (n,), zscale (n,) SI per unit of z), solved by
    :func:`sub_solve` with forward-difference steps `steps` (n,) in z, at most `maxfev`
    residuals outside the Jacobians, to a trust region of `xtol` of the scaled unknowns."""

    cols: np.ndarray
    zscale: np.ndarray
    rows: np.ndarray
    steps: np.ndarray
    maxfev: int
    xtol: float


class TrialSettings(NamedTuple):
    """What a trial of :func:`seed_trial` holds fixed: the cones it may start from (rad), the
    configuration's start geometry (:func:`start_geometry`), the unknowns' sizes full (11,) SI,
    the rows and unknowns of the structure and of the released sink (int64), and the
    subsystem solves' maxfev, xtol and the residual tol that counts as settled."""

    cones: np.ndarray
    geo: np.ndarray
    full: np.ndarray
    structure: np.ndarray
    no_spin: np.ndarray
    maxfev: int
    xtol: float
    tol: float


#: What :func:`geometric_start` reads of a configuration (SI): the root site y1w, z1w (m), the
#: span and chord (m), the tip c.g. (fraction of the chord), the tip mass (kg), the cord
#: stiffness (N/m)
GEO, GEO_SIZE = slots("GEO", (("ROOT_Y", 1), ("ROOT_Z", 1), ("SPAN", 1), ("CHORD", 1),
                              ("TIP_CG", 1), ("TIP_MASS", 1), ("K", 1)))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def sub_eval(z, q, sub, packed, memory, f, out, g):
    """f (len(sub.rows),) = rows sub.rows of the scaled residual at q with q[sub.cols] = z *
    sub.zscale (q is overwritten there); 1e6 in every row where it is not finite (the trust
    region backs off). out (O_SIZE,) and g (11,): scratch (:func:`scaled_residual_into`)."""
    cols, zscale, rows = sub.cols, sub.zscale, sub.rows
    for j in range(cols.size):
        q[cols[j]] = z[j] * zscale[j]
    scaled_residual_into(q, packed, memory, 1.0, out, g)
    finite = True
    for i in range(rows.size):
        f[i] = g[rows[i]]
        finite = finite and math.isfinite(f[i])
    if not finite:
        f[:] = 1e6
    return finite


@numba.njit(cache=True, nogil=True, error_model="numpy")
def sub_solve(z0, q0, sub, packed, memory):
    """A root of the square subsystem `sub` (:class:`Subsystem`: rows sub.rows of the scaled
    residual over q[sub.cols] = z * sub.zscale, the other unknowns held at q0) from z0, by
    Powell's hybrid method: dogleg steps in a trust
    region, the Jacobian by forward differences (steps sub.steps in z) at the start and after
    two failed steps in a row, Broyden's rank-one updates in between; MINPACK's hybrj, compiled
    (and with no QR factors: n is at most 11). Stops where the trust region falls below xtol of
    the scaled unknowns, after maxfev residuals, or after five Jacobians or ten steps without
    progress. Returns (z, max |residual|, evaluations, the Jacobians' included); the caller
    judges convergence by the residual."""
    steps, maxfev, xtol = sub.steps, sub.maxfev, sub.xtol
    n = sub.cols.size
    q = q0.copy()
    z = z0.copy()
    f = np.empty(n)
    fn = np.empty(n)
    zt = np.empty(n)
    p = np.empty(n)
    J = np.empty((n, n))
    A = np.empty((n, n))
    b = np.empty(n)
    gn = np.empty(n)
    grad = np.empty(n)
    y = np.empty(n)
    diag = np.zeros(n)
    out = np.empty(O_SIZE)
    g = np.empty(11)
    dw = np.zeros(n)  # d(in-flow)/dz of the last Jacobian's columns, m/s per unit of z
    sub_eval(z, q, sub, packed, memory, f, out, g)
    wz = memory[INFLOW]  # the in-flow at z (the memory holds the last state tried, not z's)
    nfev = 1
    calls = 1  # residuals outside the Jacobians: what maxfev bounds, as in MINPACK
    fnorm = vector_norm(f)
    delta = 0.0
    first = True
    nslow1 = 0
    nslow2 = 0
    eps = 2.220446049250313e-16
    while True:
        # a fresh Jacobian; every column's in-flow starts from the base state's (z's, not that
        # of a step just refused: one in-flow pass a column instead of two)
        w0 = wz
        for j in range(n):
            zt[:] = z
            zt[j] = z[j] + steps[j]
            memory[INFLOW] = w0
            sub_eval(zt, q, sub, packed, memory, fn, out, g)
            dw[j] = (memory[INFLOW] - w0) / steps[j]
            for i in range(n):
                J[i, j] = (fn[i] - f[i]) / steps[j]
        memory[INFLOW] = w0
        nfev += n
        jeval = True
        for j in range(n):
            acc = 0.0
            for i in range(n):
                acc += J[i, j] * J[i, j]
            cn = math.sqrt(acc) if math.isfinite(acc) else 0.0
            if first:
                diag[j] = cn if cn > 0.0 else 1.0
            else:
                diag[j] = max(diag[j], cn)
        if first:
            acc = 0.0
            for j in range(n):
                acc += (diag[j] * z[j]) ** 2
            delta = 100.0 * math.sqrt(acc) if acc > 0.0 else 100.0
        ncfail = 0
        ncsuc = 0
        while True:
            dogleg(J, f, diag, delta, p, A, b, gn, grad)
            pnorm = 0.0
            for j in range(n):
                pnorm += (diag[j] * p[j]) ** 2
                zt[j] = z[j] + p[j]
            pnorm = math.sqrt(pnorm)
            if first:
                delta = min(delta, pnorm)
                first = False
            # the step's in-flow starts from z's, moved along the Jacobian's in-flow slopes (the
            # root is the same to the in-flow's tolerance from any start; a nearer one is cheaper)
            guess = wz
            for j in range(n):
                guess += dw[j] * p[j]
            memory[INFLOW] = guess if math.isfinite(guess) else wz
            sub_eval(zt, q, sub, packed, memory, fn, out, g)
            nfev += 1
            calls += 1
            fnorm1 = vector_norm(fn)
            actred = 1.0 - (fnorm1 / fnorm) ** 2 if fnorm1 < fnorm else -1.0
            # the reduction the linear model predicts, |J p + f| against |f|
            for i in range(n):
                acc = f[i]
                for j in range(n):
                    acc += J[i, j] * p[j]
                y[i] = acc
            temp = vector_norm(y)
            prered = 1.0 - (temp / fnorm) ** 2 if temp < fnorm else 0.0
            ratio = actred / prered if prered > 0.0 else 0.0
            if ratio < 0.1:
                ncsuc = 0
                ncfail += 1
                delta = 0.5 * delta
            else:
                ncfail = 0
                ncsuc += 1
                if ratio >= 0.5 or ncsuc > 1:
                    delta = max(delta, pnorm / 0.5)
                if abs(ratio - 1.0) <= 0.1:
                    delta = pnorm / 0.5
            # Broyden's update, scaled as MINPACK's: J += (fn - f - J p)(diag^2 p)^T / |diag p|^2
            if pnorm > 0.0:
                for i in range(n):
                    r = fn[i] - f[i]
                    for j in range(n):
                        r -= J[i, j] * p[j]
                    y[i] = r / (pnorm * pnorm)
            accepted = ratio >= 1e-4
            if accepted:
                for j in range(n):
                    z[j] = zt[j]
                f[:] = fn
                fnorm = fnorm1
                wz = memory[INFLOW]
            if pnorm > 0.0:
                for i in range(n):
                    for j in range(n):
                        J[i, j] += y[i] * diag[j] * diag[j] * p[j]
            nslow1 = 0 if actred >= 1e-3 else nslow1 + 1
            if jeval:
                nslow2 = 0 if actred >= 0.1 else nslow2 + 1
            jeval = False
            xnorm = 0.0
            for j in range(n):
                xnorm += (diag[j] * z[j]) ** 2
            xnorm = math.sqrt(xnorm)
            if (delta <= xtol * xnorm or fnorm == 0.0 or calls >= maxfev
                    or 0.1 * max(0.1 * delta, pnorm) <= eps * xnorm
                    or nslow2 == 5 or nslow1 == 10):
                worst = 0.0
                for i in range(n):
                    worst = max(worst, abs(f[i]))
                memory[INFLOW] = wz  # the next solve starts from z, the state returned
                return z, worst, nfev
            if ncfail == 2:
                break


def start_geometry(p: Params) -> np.ndarray:
    """What :func:`geometric_start` needs of `p` (SI), (GEO_SIZE,) in the layout GEO."""
    geo = np.empty(GEO_SIZE)
    geo[GEO.ROOT_Y], geo[GEO.ROOT_Z], geo[GEO.SPAN] = p.root_y, p.root_z, p.span
    geo[GEO.CHORD], geo[GEO.TIP_CG], geo[GEO.TIP_MASS] = p.chord, p.tip_cg_fraction, p.tip_mass
    geo[GEO.K] = p.cord_stiffness
    return geo


@numba.njit(cache=True, nogil=True, error_model="numpy")
def geometric_start(spin, sink, cone, twist, geo, q):
    """q (11,) written with the geometric start of :func:`samara_mj.core.lunar.start_from` at
    spin (rad/s), sink (m/s), twist (rad) and flap = cone = `cone` (rad), compiled (the branch
    search builds some three hundred); geo : :func:`start_geometry`."""
    root_y, root_z, span = geo[GEO.ROOT_Y], geo[GEO.ROOT_Z], geo[GEO.SPAN]
    chord, tip_cg, tip_mass, k = geo[GEO.CHORD], geo[GEO.TIP_CG], geo[GEO.TIP_MASS], geo[GEO.K]
    cf, sf = math.cos(cone), math.sin(cone)
    ct, st = math.cos(twist), math.sin(twist)
    z0, z1, z2 = ct, st * sf, -st * cf  # the rod axis (geometry.tip_pose_from_flap_twist)
    off = (tip_cg - 0.5) * chord
    stretch = tip_mass * spin * spin * (root_y * cf + root_z * sf + span) / (3.0 * k)
    q[0], q[1], q[2] = 0.0, -spin * sf, spin * cf
    q[3] = -sink
    q[4] = off * z0
    q[5] = root_y + span * cf + off * z1 + stretch * cf
    q[6] = root_z + span * sf + off * z2 + stretch * sf
    n = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
    q[7] = math.atan2(z0 / n, -(z1 / n))
    q[8] = math.acos(min(max(z2 / n, -1.0), 1.0))
    q[9] = 0.0
    q[10] = 0.0


@numba.njit(cache=True, nogil=True, error_model="numpy")
def seed_trial(spin, sink, twist, trial, packed, memory):
    """One trial of the branch search's first equilibria, compiled in one call, at spin (rad/s),
    sink (m/s) and twist (rad), with the settings `trial` (:class:`TrialSettings`): from the
    geometric start (:func:`geometric_start`) whose cone, of trial.cones (rad), leaves the least
    structural residual (rows trial.structure), the structure (rows and unknowns
    trial.structure) settled to trial.tol and then, the sink released (trial.no_spin), settled
    again, by :func:`sub_solve` (steps 1e-7 of the unknowns' sizes trial.full (11,)). Returns
    (settled, q (11,), evaluations)."""
    cones, geo, full, structure = trial.cones, trial.geo, trial.full, trial.structure
    q = np.empty(11)
    start = np.empty(11)
    nfev = 0
    best = math.inf
    out = np.empty(O_SIZE)
    g = np.empty(11)
    for c in range(cones.size):  # the cone whose start is nearest the structure's balance
        geometric_start(spin, sink, cones[c], twist, geo, start)
        scaled_residual_into(start, packed, memory, 1.0, out, g)
        nfev += 1
        norm = 0.0
        for r in range(structure.size):
            norm += g[structure[r]] * g[structure[r]]
        if norm < best:  # a norm that is not finite is never the least
            best = norm
            q[:] = start
    if best == math.inf:
        return False, q, nfev
    for cols in (structure, trial.no_spin):
        zscale = np.empty(cols.size)
        z0 = np.empty(cols.size)
        for c in range(cols.size):
            zscale[c] = full[cols[c]]
            z0[c] = q[cols[c]] / zscale[c]
        sub = Subsystem(cols, zscale, cols, np.full(cols.size, 1e-7), trial.maxfev, trial.xtol)
        z, worst, n = sub_solve(z0, q, sub, packed, memory)
        nfev += n
        for c in range(cols.size):
            q[cols[c]] = z[c] * zscale[c]
        if not worst < trial.tol:
            return False, q, nfev
    return True, q, nfev


__all__ = ["GEO", "GEO_SIZE", "Subsystem", "TrialSettings", "geometric_start", "seed_trial",
           "start_geometry", "sub_eval", "sub_solve"]
