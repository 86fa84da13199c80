"""The paper's residuals G1..G11 (Eqs. 1-16) from our own Newton-Euler equations of both bodies.

Forces: the aerodynamic kernel of :mod:`samara_mj.core.aero`, the tension-only cords of
:mod:`samara_mj.core.cords`, and gravity. The centerbody's Euler equations (G1-G3), its vertical force
(G4), the tip rod's Euler equations about its two transverse axes (G5, G6; its spin about its own
axis is extraneous), and the horizontal forces against the centripetal accelerations of the
prescribed rotation (G7, G8, G10, G11) with the tip's vertical force (G9). Unlike the printed
Eqs. 7-8 the tip's gyroscopic terms are kept (full Euler equations), so that the same state gives
the same answer as MuJoCo's rigid-body dynamics.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numba
import numpy as np

from samara_mj.core import aero, cords, geometry
from samara_mj.core.layout import O, O_SIZE, P, slots
from samara_mj.core.lunar import lunar_state_parts
from samara_mj.core.mat3 import mtv_parts
from samara_mj.core.params import Params

#: Layout of the packed masses, inertias, gravity and cord stiffness (SI).
S, S_SIZE = slots("S", (("M1", 1), ("M2", 1), ("I1", 3), ("I2", 3), ("G", 1), ("K", 1)))
G_NAMES = ("G1_Mx1", "G2_My1", "G3_Mz1", "G4_FZ1", "G5_Mx2", "G6_My2", "G7_FX2", "G8_FY2",
           "G9_FZ2", "G10_FX1", "G11_FY1")
MOMENT_ROWS = np.array([0, 1, 2, 4, 5])


#: A residual's memory, (aero.SCRATCH_ROWS + 1, strips): the kernel's scratch in its first rows
#: and, at INFLOW, the in-flow (m/s) its next evaluation starts from (NaN: none). One per thread
#: of a search: the scratch costs no allocation per evaluation, and the strips of the last
#: evaluation anchor the next one's flow angles (no atan2 where a strip turned little, exact to
#: round-off; core.aero.aero_loads_into). See :func:`new_memory`.
INFLOW = (aero.SCRATCH_ROWS, 0)


def new_memory(p: Params) -> np.ndarray:
    """A fresh residual memory for `p`: no in-flow yet."""
    memory = np.zeros((aero.SCRATCH_ROWS + 1, p.strips))
    memory[INFLOW] = math.nan
    return memory


@numba.njit(cache=True, error_model="numpy", inline="always")
def _residual_parts(q, prm, table, masses, roots, tips, rest, aero_scale, gravity_on, w_guess,
                    aero_out, scratch, anchored):
    """:func:`paper_residual` as values: (G, the cords' tensions) as an 11-tuple and a 4-tuple;
    aero_out (O_SIZE,) written; scratch and anchored the kernel's (core.aero.aero_loads_into)."""
    m1, m2 = masses[S.M1], masses[S.M2]
    # the states' vectors and rotations, and the cords' loads, are values (tuples), not arrays:
    # no allocation, and no views whose references the kernel's calls would count (each cost
    # about as much as an allocation, a fiftieth of a residual)
    x1, v1, w1, x2, v2, w2, a1, a2, R1, R2, _ = lunar_state_parts(q, m1, m2)
    aero_out[:] = 0.0
    if aero_scale != 0.0:
        aero.aero_loads_into(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, (0.0,) * 6, w_guess,
                             aero_out, scratch, anchored)
        aero_out[O.F1:O.M2 + 3] *= aero_scale
    cl, tensions = cords.cord_loads_parts(roots, tips, rest, masses[S.K], x1, R1, x2, R2)
    grav = masses[S.G] if gravity_on else 0.0
    a = aero_out
    F10, F11, F12 = a[O.F1] + cl[0], a[O.F1 + 1] + cl[1], a[O.F1 + 2] + cl[2]
    M10, M11, M12 = a[O.M1] + cl[3], a[O.M1 + 1] + cl[4], a[O.M1 + 2] + cl[5]
    F20, F21, F22 = a[O.F2] + cl[6], a[O.F2 + 1] + cl[7], a[O.F2 + 2] + cl[8]
    M20, M21, M22 = a[O.M2] + cl[9], a[O.M2 + 1] + cl[10], a[O.M2 + 2] + cl[11]
    F12 -= m1 * grav
    F22 -= m2 * grav
    # centerbody Euler equations in body axes: 0 = h x w + M (Eqs. 1-3 with h-dot = 0)
    wb10, wb11, wb12 = mtv_parts(R1, w1[0], w1[1], w1[2])
    mb10, mb11, mb12 = mtv_parts(R1, M10, M11, M12)
    h10, h11, h12 = masses[S.I1] * wb10, masses[S.I1 + 1] * wb11, masses[S.I1 + 2] * wb12
    # tip rod Euler equations about its transverse axes x2, y2
    wb20, wb21, wb22 = mtv_parts(R2, w2[0], w2[1], w2[2])
    mb20, mb21, _ = mtv_parts(R2, M20, M21, M22)
    h20, h21, h22 = masses[S.I2] * wb20, masses[S.I2 + 1] * wb21, masses[S.I2 + 2] * wb22
    G = (h11 * wb12 - h12 * wb11 + mb10,
         h12 * wb10 - h10 * wb12 + mb11,
         h10 * wb11 - h11 * wb10 + mb12,
         F12,
         h21 * wb22 - h22 * wb21 + mb20,
         h22 * wb20 - h20 * wb22 + mb21,
         F20 - m2 * a2[0],
         F21 - m2 * a2[1],
         F22,
         F10 - m1 * a1[0],
         F11 - m1 * a1[1])
    return G, tensions


@numba.njit(cache=True, nogil=True, error_model="numpy")
def paper_residual(q, prm, table, masses, roots, tips, rest, aero_scale, gravity_on, w_guess, G,
                   aero_out, tensions):
    """Raw residuals G (11,), N and N m, for unknowns q (11,).

    prm, table : the kernel inputs (core.aero.pack); masses : (S_SIZE,) in the layout S; roots,
    tips, rest : the cords (core.cords.pack). aero_out (O_SIZE,) and the cord tensions (4,) are
    written as by-products. aero_scale multiplies the aerodynamic loads (1 for the physics; 0
    switches them off for tests); gravity_on switches gravity; w_guess : the in-flow to start its
    solve from (m/s; NaN: none), the same root to solver tolerance either way.
    """
    g, pulls = _residual_parts(q, prm, table, masses, roots, tips, rest, aero_scale, gravity_on,
                               w_guess, aero_out,
                               np.empty((aero.SCRATCH_ROWS, int(prm[P.STRIPS]))), False)
    for i in range(11):
        G[i] = g[i]
    for i in range(4):
        tensions[i] = pulls[i]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def scaled_residual_into(q, prm, table, masses, roots, tips, rest, scale, memory, aero_scale,
                         out, scaled):
    """:func:`scaled_residual` written into scaled (11,), with out (O_SIZE,) the kernel's
    output row: the solvers' loops keep both, instead of two allocations an evaluation."""
    g, _ = _residual_parts(q, prm, table, masses, roots, tips, rest, aero_scale, True,
                           memory[INFLOW], out, memory, True)
    if math.isfinite(out[O.INFLOW]):
        memory[INFLOW] = out[O.INFLOW]
    for i in range(11):
        scaled[i] = g[i] / scale[i]
    return scaled


@numba.njit(cache=True, nogil=True, error_model="numpy")
def scaled_residual(q, prm, table, masses, roots, tips, rest, scale, memory, aero_scale):
    """The scaled residual G / scale (11,) for unknowns q (11,); memory (:func:`new_memory`)
    holds the in-flow the solve starts from, updated to this state's (the next state is usually
    a neighbour), and is the kernel's scratch."""
    return scaled_residual_into(q, prm, table, masses, roots, tips, rest, scale, memory,
                                aero_scale, np.empty(O_SIZE), np.empty(11))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _lu_solve(A, b, x):
    """x (n,) with A x = b for A (n, n) and b (n,), both overwritten (A is left holding no
    factors: only what the solve reads): Gaussian elimination with partial pivoting, no
    allocation (the corrector solves one such system an iteration). False where A is
    singular."""
    n = b.size
    for k in range(n):
        p = k
        largest = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > largest:
                p = i
                largest = abs(A[i, k])
        pivot = A[p, k]
        if pivot == 0.0 or not math.isfinite(pivot):
            return False
        # the columns left of k (eliminated) and column k below the pivot are never read
        # again: neither swapped nor updated
        if p != k:
            for j in range(k, n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            b[k], b[p] = b[p], b[k]
        for i in range(k + 1, n):
            f = A[i, k] / pivot
            for j in range(k + 1, n):
                A[i, j] -= f * A[k, j]
            b[i] -= f * b[k]
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * x[j]
        x[i] = acc / A[i, i]
    return True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def null_vector(J, previous):
    """(ok, t): the unit null vector t (n,) of J (n - 1, n) with t . previous = 1 before it is
    normed (so it points along `previous`); ok False where that system is singular or t is not
    finite. Compiled for the continuation, which needs one each step."""
    m, n = J.shape
    A = np.empty((n, n))
    A[:m] = J
    A[m] = previous
    b = np.zeros(n)
    b[n - 1] = 1.0
    t = np.empty(n)
    if not _lu_solve(A, b, t):  # by hand, not LAPACK: a singular matrix is an answer, no exception
        return False, b
    norm = 0.0
    for i in range(n):
        norm += t[i] * t[i]
    norm = math.sqrt(norm)
    if not (math.isfinite(norm) and norm > 0.0):
        return False, t
    return True, t / norm


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _sub_eval(z, q, cols, zscale, rows, prm, table, masses, roots, tips, rest, scale, memory,
              f, out, g):
    """f (len(rows),) = rows `rows` of the scaled residual at q with q[cols] = z * zscale (q is
    overwritten there); 1e6 in every row where it is not finite (the trust region backs off).
    out (O_SIZE,) and g (11,): scratch (:func:`scaled_residual_into`)."""
    for j in range(cols.size):
        q[cols[j]] = z[j] * zscale[j]
    scaled_residual_into(q, prm, table, masses, roots, tips, rest, scale, memory, 1.0, out, g)
    finite = True
    for i in range(rows.size):
        f[i] = g[rows[i]]
        finite = finite and math.isfinite(f[i])
    if not finite:
        f[:] = 1e6
    return finite


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _norm(x):
    acc = 0.0
    for i in range(x.size):
        acc += x[i] * x[i]
    return math.sqrt(acc)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _dogleg(J, f, diag, delta, p, A, b, gn, grad):
    """Powell's dogleg step p (n,) for J p = -f inside the trust region |diag p| <= delta: the
    Gauss-Newton step where it fits, else the point of the path from the scaled steepest-descent
    step to it that meets the boundary (MINPACK's dogleg, on J itself rather than its QR
    factors). A, b, gn, grad are scratch."""
    n = f.size
    A[:] = J
    for i in range(n):
        b[i] = -f[i]
    newton = _lu_solve(A, b, gn)
    qnorm = 0.0
    if newton:
        for i in range(n):
            newton = newton and math.isfinite(gn[i])
            qnorm += (diag[i] * gn[i]) ** 2
        qnorm = math.sqrt(qnorm)
    if newton and qnorm <= delta:
        p[:] = gn
        return
    # the scaled gradient direction, -(J^T f) / diag, and the length of the Cauchy step along it
    for j in range(n):
        acc = 0.0
        for i in range(n):
            acc += J[i, j] * f[i]
        grad[j] = -acc / diag[j]
    gnorm = _norm(grad)
    if gnorm == 0.0 or not math.isfinite(gnorm):
        if newton:
            for i in range(n):
                p[i] = gn[i] * (delta / qnorm)
        else:
            p[:] = 0.0
        return
    for j in range(n):
        grad[j] = grad[j] / gnorm / diag[j]
    jg = 0.0
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += J[i, j] * grad[j]
        jg += acc * acc
    jg = math.sqrt(jg)
    sgnorm = gnorm / jg / jg  # the minimum of |J p + f| along the scaled gradient
    alpha = 0.0
    if newton and sgnorm < delta:
        bnorm = _norm(f)
        temp = bnorm / gnorm * (bnorm / qnorm) * (sgnorm / delta)
        temp = (temp - delta / qnorm * (sgnorm / delta) ** 2
                + math.sqrt((temp - delta / qnorm) ** 2
                            + (1.0 - (delta / qnorm) ** 2) * (1.0 - (sgnorm / delta) ** 2)))
        alpha = delta / qnorm * (1.0 - (sgnorm / delta) ** 2) / temp
    temp = (1.0 - alpha) * min(sgnorm, delta)
    for i in range(n):
        p[i] = temp * grad[i] + (alpha * gn[i] if newton else 0.0)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def sub_solve(z0, q0, cols, zscale, rows, steps, maxfev, xtol, prm, table, masses, roots, tips,
              rest, scale, memory, stop):
    """A root of the square subsystem rows `rows` of the scaled residual over q[cols] = z * zscale
    (the other unknowns held at q0), from z0, by Powell's hybrid method: dogleg steps in a trust
    region, the Jacobian by forward differences (steps (len(cols),) in z) at the start and after
    two failed steps in a row, Broyden's rank-one updates in between; MINPACK's hybrj, compiled
    (and with no QR factors: n is at most 11). Stops where the trust region falls below xtol of
    the scaled unknowns, after maxfev residuals, or after five Jacobians or ten steps without
    progress, or as soon as stop[0] is set (by another thread: a trial no longer wanted).
    Returns (z, max |residual|, evaluations, the Jacobians' included; inf where stopped); the
    caller judges convergence by the residual."""
    n = cols.size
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
    _sub_eval(z, q, cols, zscale, rows, prm, table, masses, roots, tips, rest, scale, memory, f,
              out, g)
    wz = memory[INFLOW]  # the in-flow at z (the memory holds the last state tried, not z's)
    nfev = 1
    calls = 1  # residuals outside the Jacobians: what maxfev bounds, as in MINPACK
    fnorm = _norm(f)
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
            _sub_eval(zt, q, cols, zscale, rows, prm, table, masses, roots, tips, rest, scale,
                      memory, fn, out, g)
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
            if stop[0] != 0:
                return z, math.inf, nfev
            _dogleg(J, f, diag, delta, p, A, b, gn, grad)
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
            _sub_eval(zt, q, cols, zscale, rows, prm, table, masses, roots, tips, rest, scale,
                      memory, fn, out, g)
            nfev += 1
            calls += 1
            fnorm1 = _norm(fn)
            actred = 1.0 - (fnorm1 / fnorm) ** 2 if fnorm1 < fnorm else -1.0
            # the reduction the linear model predicts, |J p + f| against |f|
            for i in range(n):
                acc = f[i]
                for j in range(n):
                    acc += J[i, j] * p[j]
                y[i] = acc
            temp = _norm(y)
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
    """What :func:`geometric_start` needs of `p` (SI): root y1w, root z1w, span, chord, tip c.g.
    fraction, tip mass, cord stiffness."""
    return np.array([p.root_y, p.root_z, p.span, p.chord, p.tip_cg_fraction, p.tip_mass,
                     p.cord_stiffness])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def geometric_start(spin, sink, cone, twist, geo, q):
    """q (11,) written with the geometric start of :func:`samara_mj.core.lunar.start_from` at
    spin (rad/s), sink (m/s), twist (rad) and flap = cone = `cone` (rad), compiled (the branch
    search builds some three hundred); geo : :func:`start_geometry`."""
    root_y, root_z, span, chord, tip_cg, tip_mass, k = geo[0], geo[1], geo[2], geo[3], geo[4], \
        geo[5], geo[6]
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
def seed_trial(spin, sink, twist, cones, geo, full, structure, no_spin, maxfev, xtol, tol, prm,
               table, masses, roots, tips, rest, scale, memory, stop):
    """One trial of the branch search's first equilibria, compiled in one call (no Python, no
    GIL: a thread may solve it beside the continuation), at spin (rad/s), sink (m/s) and twist
    (rad): from the geometric start (:func:`geometric_start`) whose cone, of `cones` (rad),
    leaves the least structural residual (rows `structure`), the structure (rows and unknowns
    `structure`) settled to tol and then, the sink released (`no_spin`), settled again, by
    :func:`sub_solve` (steps 1e-7 of the unknowns' sizes `full` (11,)); stop (1,): set by
    another thread, the trial ends unsettled. Returns (settled, q (11,), evaluations)."""
    q = np.empty(11)
    trial = np.empty(11)
    nfev = 0
    best = math.inf
    out = np.empty(O_SIZE)
    g = np.empty(11)
    for c in range(cones.size):  # the cone whose start is nearest the structure's balance
        geometric_start(spin, sink, cones[c], twist, geo, trial)
        scaled_residual_into(trial, prm, table, masses, roots, tips, rest, scale, memory, 1.0,
                             out, g)
        nfev += 1
        norm = 0.0
        for r in range(structure.size):
            norm += g[structure[r]] * g[structure[r]]
        if norm < best:  # a norm that is not finite is never the least
            best = norm
            q[:] = trial
    if best == math.inf:
        return False, q, nfev
    for cols in (structure, no_spin):
        zscale = np.empty(cols.size)
        z0 = np.empty(cols.size)
        for c in range(cols.size):
            zscale[c] = full[cols[c]]
            z0[c] = q[cols[c]] / zscale[c]
        z, worst, n = sub_solve(z0, q, cols, zscale, cols, np.full(cols.size, 1e-7), maxfev,
                                xtol, prm, table, masses, roots, tips, rest, scale, memory, stop)
        nfev += n
        for c in range(cols.size):
            q[cols[c]] = z[c] * zscale[c]
        if not worst < tol:
            return False, q, nfev
    return True, q, nfev


@numba.njit(cache=True, nogil=True, error_model="numpy")
def fd_jacobian(q, steps, cols, central, prm, table, masses, roots, tips, rest, scale, memory,
                aero_scale):
    """Finite-difference Jacobian (11, len(cols)) of the scaled residual at q, by columns `cols`
    with steps `steps` (per unknown), central or forward; every perturbed state starts its
    in-flow from the base state's, so the columns do not depend on their order."""
    out = np.empty(O_SIZE)
    base = np.empty(11)
    fp = np.empty(11)
    fm = np.empty(11)
    scaled_residual_into(q, prm, table, masses, roots, tips, rest, scale, memory, aero_scale,
                         out, base)
    w0 = memory[INFLOW]
    J = np.empty((11, cols.size))
    x = q.copy()
    for j in range(cols.size):
        c = cols[j]
        h = steps[c]
        x[c] = q[c] + h
        memory[INFLOW] = w0
        scaled_residual_into(x, prm, table, masses, roots, tips, rest, scale, memory, aero_scale,
                             out, fp)
        if central:
            x[c] = q[c] - h
            memory[INFLOW] = w0
            scaled_residual_into(x, prm, table, masses, roots, tips, rest, scale, memory,
                                 aero_scale, out, fm)
            for i in range(11):
                J[i, j] = (fp[i] - fm[i]) / (2.0 * h)
        else:
            for i in range(11):
                J[i, j] = (fp[i] - base[i]) / h
        x[c] = q[c]
    memory[INFLOW] = w0
    return J


@numba.njit(cache=True, nogil=True, error_model="numpy")
def family_correct(up, t, J, fscale, rows, tol, max_iter, prm, table, masses, roots, tips, rest,
                   scale, memory):
    """The continuation's corrector, compiled: Newton with Broyden's updates onto the held-spin
    family from the predicted point up (11,) in the family's coordinates (q = u fscale, with q[2]
    = exp(u[2])), on the plane through up normal to the tangent t (11,); J (len(rows), 11) the
    family Jacobian to start from (updated in place). Returns (iterations, u, full residual) with
    iterations -1 where it failed."""
    m = rows.size
    n = up.size
    un = up.copy()
    q = np.empty(11)
    out = np.empty(O_SIZE)
    gbuf = np.empty(11)

    def resid(u):  # (its scaled residual, in the one buffer: what is returned is the last)
        _family_q(u, fscale, q)
        return scaled_residual_into(q, prm, table, masses, roots, tips, rest, scale, memory, 1.0,
                                    out, gbuf)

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
        if not _lu_solve(A, b, du):  # singular: no point on the family here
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
def _family_q(u, fscale, q):
    """q (11,) of the family coordinates u: q = u fscale, with q[2] = exp(u[2])."""
    for i in range(11):
        q[i] = u[i] * fscale[i]
    q[2] = math.exp(min(u[2], 700.0))  # beyond, a step has run away: the residual says so


@numba.njit(cache=True, nogil=True, error_model="numpy")
def family_jacobian(u, fscale, rows, prm, table, masses, roots, tips, rest, scale, memory):
    """DF (len(rows), 11) of the held-spin family in its coordinates u (11,), by forward
    differences of 1e-7 (12 residuals)."""
    q = np.empty(11)
    _family_q(u, fscale, q)
    dqdu = fscale.copy()
    dqdu[2] = q[2]
    Jq = fd_jacobian(q, 1e-7 * dqdu, np.arange(11), False, prm, table, masses, roots, tips,
                     rest, scale, memory, 1.0)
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


#: why family_walk stopped
WALK_STEPS, WALK_COLLAPSED, WALK_RANGE, WALK_SINGULAR, WALK_KINK, WALK_SLACK = 0, 1, 2, 3, 4, 5
WALK_SLACK_FALLING, WALK_JOINED = 6, 7


#: a walk's stretch (float (5,), :func:`new_stretch`): points in a row with a slack cord, the
#: spin (rad/s) of the last taut point (the first point's while none has been taut), whether a
#: point has been taut, points in a row on the walks done before, and the slack's deepest depth
#: in the slack stretch so far (the least relative cord stretch, :func:`slack_depth`; NaN while
#: the cords are taut)
STRETCH_SLACK, STRETCH_SPIN, STRETCH_TAUT, STRETCH_JOINED, STRETCH_DEPTH = 0, 1, 2, 3, 4
STRETCH_SIZE = 5


@numba.njit(cache=True, nogil=True)
def slack_depth(q, masses, roots, tips, rest):
    """The least relative stretch of the four cords at the state q (11,): negative where one is
    slack, and then how deep the slackest is (:func:`samara_mj.core.cords.least_stretch`)."""
    x1, _, _, x2, _, _, _, _, R1, R2, _ = lunar_state_parts(q, masses[S.M1], masses[S.M2])
    return cords.least_stretch(roots, tips, rest, x1, R1, x2, R2)


@numba.njit(cache=True, nogil=True)
def new_stretch(taut, spin, depth, stretch):
    """stretch (5,) written for a walk that starts at a point with spin (rad/s), taut or not
    (slack to depth, :func:`slack_depth`)."""
    stretch[STRETCH_SLACK] = 0.0
    stretch[STRETCH_SPIN] = spin
    stretch[STRETCH_TAUT] = 1.0 if taut else 0.0
    stretch[STRETCH_JOINED] = 0.0
    stretch[STRETCH_DEPTH] = math.nan if taut else depth


@numba.njit(cache=True, nogil=True)
def stretch_end(stretch, taut, spin, depth, near, limits):
    """Update a walk's stretch (5,) with its new point (taut or not, spin rad/s, the slack's
    depth, near: on a walk done before) and say why the walk ends there (WALK_*), or -1. A slack
    stretch ends a walk only at a point where the slack is the deepest of the stretch so far: one
    that is closing on taut again (from a slack start, or past its deepest point) runs on, as the
    stretches do that turn taut again when walked on (limits (4,)
    int: WALK_SLACK after limits[0] points in a row with a slack cord; WALK_SLACK_FALLING after
    limits[1] where the spin has fallen below that of the last taut point (the cords' pull falls
    with the spin), limits[2] where no point has been taut yet (below the first point's);
    WALK_JOINED after limits[3] in a row on the walks done before)."""
    if taut:
        stretch[STRETCH_SLACK] = 0.0
        stretch[STRETCH_SPIN] = spin
        stretch[STRETCH_TAUT] = 1.0
        stretch[STRETCH_DEPTH] = math.nan
    else:
        if not depth > stretch[STRETCH_DEPTH]:  # (NaN: the stretch's first point)
            stretch[STRETCH_DEPTH] = depth
        stretch[STRETCH_SLACK] += 1.0
    slack = stretch[STRETCH_SLACK]
    deeper = depth <= stretch[STRETCH_DEPTH]  # at its deepest yet (False while taut: NaN)
    if slack >= limits[0] and deeper:
        return WALK_SLACK
    falling = limits[1] if stretch[STRETCH_TAUT] != 0.0 else limits[2]
    if slack >= falling and spin < stretch[STRETCH_SPIN] and deeper:
        return WALK_SLACK_FALLING
    stretch[STRETCH_JOINED] = stretch[STRETCH_JOINED] + 1.0 if near else 0.0
    if stretch[STRETCH_JOINED] >= limits[3]:
        return WALK_JOINED
    return -1


@numba.njit(cache=True, nogil=True, error_model="numpy")
def family_walk(u, J, t, h, steps, stretch, limits, walked, walked_starts, join_distance,
                spin_lo, spin_hi, fscale, rows, tol, max_iter, step_min, step_max, prm, table,
                masses, roots, tips, rest, scale, memory, Q, SPIN, G3, TAUT, COLLAPSED, DEPTH):
    """Steps of the pseudo-arclength continuation of the held-spin family, compiled (the loop of
    samara_mj.steady.solve.trace): from the point u (11,) with its family Jacobian J
    (len(rows), 11) and unit tangent t (11,), at most `steps` steps starting at step length h.
    Each step: the predictor of :func:`family_predict` (the walk's points before u are not
    carried into the call: a walk resumed past a kink starts its history there), then
    :func:`family_correct`; where it fails, first a fresh Jacobian and tangent at u, then
    halved steps down to step_min. The step grows by 1.5 after
    a corrector of at most 5 iterations, stays after 6-7 and shrinks by 0.7 after more (with a
    fresh Jacobian there). Writes each point to Q (steps, 11) q, SPIN (steps,) its spin rate
    (rad/s), G3 (steps,) the scaled spin torque, TAUT and COLLAPSED (steps,) (all four cords
    taut; both edge cords slack), DEPTH (steps,) the slack's depth (:func:`slack_depth`); stops
    on a collapse, outside [spin_lo, spin_hi] (rad/s), where :func:`stretch_end` says (a stretch
    with a slack cord, or one on the walks done before: within join_distance of walked (m, 11),
    walked_starts (m,), :func:`walk_distance`; stretch (5,), updated in place, carries it from
    call to call), where the tangent is singular, or where no step down to step_min corrects (a
    kink: the caller crosses it).

    Returns (why (WALK_*), steps taken, points written, u, J, t, h, evaluations): u, J, t, h
    where the walk stands (for a kink: the last point and the step it failed at)."""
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
            it, un, g = family_correct(up, t, Jt, fscale, rows, tol, max_iter, prm, table,
                                       masses, roots, tips, rest, scale, memory)
            nfev += (it if it >= 0 else max_iter) + 1
            if it >= 0:
                break
            if not fresh:  # first a fresh Jacobian at the last point, then smaller steps
                J = family_jacobian(u, fscale, rows, prm, table, masses, roots, tips, rest, scale,
                                    memory)
                nfev += 12
                ok, tn = null_vector(J, t)
                if not ok:
                    return WALK_SINGULAR, k, npts, u, J, t, h, nfev
                t = tn
                fresh = True
                continue
            h *= 0.5
        if it < 0:
            return WALK_KINK, k, npts, u, J, t, h, nfev
        J[:] = Jt
        _family_q(un, fscale, q)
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
            return WALK_COLLAPSED, k + 1, npts, un, J, t, h, nfev
        if not spin_lo <= spin <= spin_hi:
            return WALK_RANGE, k + 1, npts, un, J, t, h, nfev
        near = walk_distance(un, walked, walked_starts, join_distance) < join_distance
        why = stretch_end(stretch, TAUT[npts - 1], spin, DEPTH[npts - 1], near, limits)
        if why >= 0:
            return why, k + 1, npts, un, J, t, h, nfev
        if it > 7:  # the updated Jacobian has drifted: a fresh one
            J = family_jacobian(un, fscale, rows, prm, table, masses, roots, tips, rest, scale,
                                memory)
            nfev += 12
        ok, tn = null_vector(J, t)
        if not ok:
            return WALK_SINGULAR, k + 1, npts, un, J, t, h, nfev
        t = tn
        nback = family_remember(back, nback, u)
        u = un
        h = min(step_max, h * (1.5 if it <= 5 else 1.0 if it <= 7 else 0.7))
    return WALK_STEPS, steps, npts, u, J, t, h, nfev


@dataclass(frozen=True)
class PaperSystem:
    """Packed inputs of the paper's residual for one configuration (see :func:`build`)."""

    params: Params
    P: np.ndarray
    table: np.ndarray
    masses: np.ndarray
    roots: np.ndarray
    tips: np.ndarray
    rest: np.ndarray
    residual_scale: np.ndarray  # (11,) N or N m per unit of scaled residual
    memory: np.ndarray = None  # (new_memory): the last in-flow and the kernel's scratch

    def fresh(self) -> "PaperSystem":
        """This system with a memory of its own (a part of a search that another thread may
        run, started afresh so that its result does not depend on the thread)."""
        return dataclasses.replace(self, memory=new_memory(self.params))

    def raw_residual(self, q, *, aero_scale: float = 1.0, gravity_on: bool = True):
        """(G (11,), aero output (O_SIZE,), tensions (4,)) in SI for unknowns q (11,)."""
        G = np.empty(11)
        out = np.empty(O_SIZE)
        ten = np.empty(4)
        paper_residual(np.ascontiguousarray(q, dtype=float), self.P, self.table, self.masses,
                       self.roots, self.tips, self.rest, float(aero_scale), gravity_on,
                       self.memory[INFLOW], G, out, ten)
        if np.isfinite(out[O.INFLOW]):  # the next state is a neighbour: start from this in-flow
            self.memory[INFLOW] = out[O.INFLOW]
        return G, out, ten

    def residual(self, q, aero_scale: float = 1.0):
        """Scaled residual (11,): forces over the weight, moments over weight x rotor radius."""
        return scaled_residual(np.ascontiguousarray(q, dtype=float), self.P, self.table,
                               self.masses, self.roots, self.tips, self.rest, self.residual_scale,
                               self.memory, float(aero_scale))

    def correct(self, up, t, J, fscale, rows, tol, max_iter):
        """The continuation's corrector, compiled (see :func:`family_correct`): (iterations or
        -1, u, full scaled residual); J is updated in place."""
        return family_correct(up, t, J, fscale, rows, tol, max_iter, self.P, self.table,
                              self.masses, self.roots, self.tips, self.rest, self.residual_scale,
                              self.memory)

    def walk(self, u, J, t, h, steps, stretch, limits, walked, walked_starts, join_distance,
             spin_range, fscale, rows, tol, max_iter, step_min, step_max):
        """Continuation steps of the held-spin family (compiled; see :func:`family_walk`;
        stretch (5,) is updated in place): (why, steps taken, points (q (n, 11), spin (n,),
        g3 (n,), taut (n,), collapsed (n,), depth (n,)), u, J, t, h, evaluations)."""
        Q = np.empty((steps, 11))
        spin = np.empty(steps)
        G3 = np.empty(steps)
        taut = np.empty(steps, dtype=np.bool_)
        collapsed = np.empty(steps, dtype=np.bool_)
        depth = np.empty(steps)
        why, k, n, u, J, t, h, nfev = family_walk(
            np.ascontiguousarray(u, dtype=float), np.ascontiguousarray(J, dtype=float),
            np.ascontiguousarray(t, dtype=float), float(h), int(steps), stretch, limits, walked,
            walked_starts, float(join_distance), float(spin_range[0]),
            float(spin_range[1]), fscale, rows, float(tol), int(max_iter), float(step_min),
            float(step_max), self.P, self.table, self.masses, self.roots, self.tips, self.rest,
            self.residual_scale, self.memory, Q, spin, G3, taut, collapsed, depth)
        return (why, k, (Q[:n], spin[:n], G3[:n], taut[:n], collapsed[:n], depth[:n]), u, J, t,
                h, nfev)

    def sub_residual(self, z, q0, cols, zscale, rows):
        """Rows `rows` of :meth:`residual` at q0 with q0[cols] = z * zscale, 1e6 in every row
        where it is not finite: the subsystem :func:`sub_solve` solves (its compiled residual)."""
        f = np.empty(len(rows))
        _sub_eval(np.ascontiguousarray(z, dtype=float), np.array(q0, dtype=float), cols, zscale,
                  rows, self.P, self.table, self.masses, self.roots, self.tips, self.rest,
                  self.residual_scale, self.memory, f, np.empty(O_SIZE), np.empty(11))
        return f

    def sub_solve(self, z0, q0, cols, zscale, rows, steps, maxfev, xtol, memory=None,
                  stop=None):
        """A root of rows `rows` over q[cols] = z * zscale from z0 (compiled; see
        :func:`sub_solve`): (z, max |residual|, evaluations). memory (:func:`new_memory`):
        the in-flow its residuals start from and update, and their scratch (default this
        system's; a thread of its own passes its own)."""
        return sub_solve(z0, q0, cols, zscale, rows, steps, int(maxfev), float(xtol), self.P,
                         self.table, self.masses, self.roots, self.tips, self.rest,
                         self.residual_scale, self.memory if memory is None else memory,
                         np.zeros(1, dtype=np.int64) if stop is None else stop)

    def seed_trial(self, spin, sink, twist, cones, full, structure, no_spin, maxfev, xtol, tol,
                   memory, stop=None):
        """One trial of the branch search's first equilibria (compiled; see
        :func:`seed_trial`): (settled, q (11,), evaluations); memory (:func:`new_memory`): the
        in-flow it starts from, and its residuals' scratch; stop (1,) int64: another thread may
        set it to end the trial early."""
        return seed_trial(float(spin), float(sink), float(twist),
                          np.ascontiguousarray(cones, dtype=float), start_geometry(self.params),
                          np.ascontiguousarray(full, dtype=float),
                          np.asarray(structure, dtype=np.int64),
                          np.asarray(no_spin, dtype=np.int64), int(maxfev), float(xtol),
                          float(tol), self.P, self.table, self.masses, self.roots, self.tips,
                          self.rest, self.residual_scale, memory,
                          np.zeros(1, dtype=np.int64) if stop is None else stop)

    def jacobian(self, q, steps, cols=None, *, central: bool = True, aero_scale: float = 1.0):
        """Finite-difference Jacobian (11, len(cols)) of :meth:`residual` at q (compiled: one
        call for all the columns); steps (11,) per unknown; cols default all 11."""
        cols = np.arange(11) if cols is None else np.asarray(cols, dtype=np.int64)
        return fd_jacobian(np.ascontiguousarray(q, dtype=float),
                           np.ascontiguousarray(steps, dtype=float), cols, central, self.P,
                           self.table, self.masses, self.roots, self.tips, self.rest,
                           self.residual_scale, self.memory, float(aero_scale))


def pack_bodies(p: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The two bodies and their cords as the residual takes them: masses (S_SIZE,) (masses,
    inertias, gravity, cord stiffness), root sites, tip sites, rest lengths (:func:`cords.pack`)."""
    roots, tips, rest = cords.pack(p)
    masses = np.zeros(S_SIZE)
    masses[S.M1], masses[S.M2] = p.body_mass, p.tip_mass
    masses[S.I1:S.I1 + 3] = geometry.body_inertia(p)
    masses[S.I2:S.I2 + 3] = geometry.tip_mass_inertia(p)
    masses[S.G] = p.gravity
    masses[S.K] = p.cord_stiffness
    return masses, roots, tips, rest


def build(p: Params) -> PaperSystem:
    """Pack a configuration for the paper's residual."""
    P, table = aero.pack(p)
    masses, roots, tips, rest = pack_bodies(p)
    scale = np.full(11, p.weight)
    scale[MOMENT_ROWS] = p.weight * p.rotor_radius
    return PaperSystem(p, P, table, masses, roots, tips, rest, scale, new_memory(p))
