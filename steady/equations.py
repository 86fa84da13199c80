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

import math
from dataclasses import dataclass

import numba
import numpy as np

from samara_mj.core import aero, cords, geometry
from samara_mj.core.layout import O, O_SIZE, slots
from samara_mj.core.lunar import lunar_state_into
from samara_mj.core.mat3 import mtv_parts
from samara_mj.core.params import Params

#: Layout of the packed masses, inertias, gravity and cord stiffness (SI).
S, S_SIZE = slots("S", (("M1", 1), ("M2", 1), ("I1", 3), ("I2", 3), ("G", 1), ("K", 1)))
G_NAMES = ("G1_Mx1", "G2_My1", "G3_Mz1", "G4_FZ1", "G5_Mx2", "G6_My2", "G7_FX2", "G8_FY2",
           "G9_FZ2", "G10_FX1", "G11_FY1")
MOMENT_ROWS = np.array([0, 1, 2, 4, 5])


@numba.njit(cache=True, error_model="numpy")
def paper_residual(q, prm, table, masses, roots, tips, rest, aero_scale, gravity_on, w_guess, G,
                   aero_out, tensions):
    """Raw residuals G (11,), N and N m, for unknowns q (11,).

    prm, table : the kernel inputs (core.aero.pack); masses : (S_SIZE,) in the layout S; roots,
    tips, rest : the cords (core.cords.pack). aero_out (O_SIZE,) and the cord tensions (4,) are
    written as by-products. aero_scale multiplies the aerodynamic loads (1 for the physics; 0
    switches them off for tests); gravity_on switches gravity; w_guess : the in-flow to start its
    solve from (m/s; NaN: none), the same root to solver tolerance either way.
    """
    m1, m2 = masses[S.M1], masses[S.M2]
    # four scratch arrays in all, the states' vectors and matrices their rows: no allocation
    # per vector (at a few microseconds a residual, allocation was half its cost)
    vec = np.empty((8, 3))
    rot = np.empty((2, 3, 3))
    lunar_state_into(q, m1, m2, vec, rot)
    x1, v1, w1, x2, v2, w2, a1, a2 = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5], vec[6], vec[7]
    R1, R2 = rot[0], rot[1]
    aero_out[:] = 0.0
    if aero_scale != 0.0:
        aero.aero_loads(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, np.zeros(6), w_guess, aero_out)
        aero_out[O.F1:O.M2 + 3] *= aero_scale
    cl = np.zeros(12)
    cords.cord_loads(roots, tips, rest, masses[S.K], x1, R1, x2, R2, cl, tensions)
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
    G[0] = h11 * wb12 - h12 * wb11 + mb10
    G[1] = h12 * wb10 - h10 * wb12 + mb11
    G[2] = h10 * wb11 - h11 * wb10 + mb12
    G[3] = F12
    # tip rod Euler equations about its transverse axes x2, y2
    wb20, wb21, wb22 = mtv_parts(R2, w2[0], w2[1], w2[2])
    mb20, mb21, _ = mtv_parts(R2, M20, M21, M22)
    h20, h21, h22 = masses[S.I2] * wb20, masses[S.I2 + 1] * wb21, masses[S.I2 + 2] * wb22
    G[4] = h21 * wb22 - h22 * wb21 + mb20
    G[5] = h22 * wb20 - h20 * wb22 + mb21
    G[6] = F20 - m2 * a2[0]
    G[7] = F21 - m2 * a2[1]
    G[8] = F22
    G[9] = F10 - m1 * a1[0]
    G[10] = F11 - m1 * a1[1]


@numba.njit(cache=True, error_model="numpy")
def scaled_residual(q, prm, table, masses, roots, tips, rest, scale, memory, aero_scale):
    """The scaled residual G / scale (11,) for unknowns q (11,); memory[0] holds the in-flow the
    solve starts from and is updated to this state's (the next state is usually a neighbour)."""
    G = np.empty(11)
    out = np.empty(O_SIZE)
    ten = np.empty(4)
    paper_residual(q, prm, table, masses, roots, tips, rest, aero_scale, True, memory[0], G, out,
                   ten)
    if math.isfinite(out[O.INFLOW]):
        memory[0] = out[O.INFLOW]
    return G / scale


@numba.njit(cache=True, error_model="numpy")
def _lu_solve(A, b, x):
    """x (n,) with A x = b for A (n, n) and b (n,), both overwritten: Gaussian elimination with
    partial pivoting, no allocation (the corrector solves one such system an iteration). False
    where A is singular."""
    n = b.size
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(A[i, k]) > abs(A[p, k]):
                p = i
        if A[p, k] == 0.0 or not math.isfinite(A[p, k]):
            return False
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            b[k], b[p] = b[p], b[k]
        for i in range(k + 1, n):
            f = A[i, k] / A[k, k]
            for j in range(k, n):
                A[i, j] -= f * A[k, j]
            b[i] -= f * b[k]
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * x[j]
        x[i] = acc / A[i, i]
    return True


@numba.njit(cache=True, error_model="numpy")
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


@numba.njit(cache=True, error_model="numpy")
def sub_residual(z, q0, cols, zscale, rows, prm, table, masses, roots, tips, rest, scale, memory):
    """The rows `rows` of the scaled residual at q0 with q0[cols] = z * zscale: a square
    subsystem for MINPACK (one compiled call an evaluation); a residual that is not finite is
    1e6 in every row (the trust region then backs off)."""
    q = q0.copy()
    for j in range(cols.size):
        q[cols[j]] = z[j] * zscale[j]
    g = scaled_residual(q, prm, table, masses, roots, tips, rest, scale, memory, 1.0)
    r = np.empty(rows.size)
    finite = True
    for i in range(rows.size):
        r[i] = g[rows[i]]
        finite = finite and math.isfinite(r[i])
    if not finite:
        r[:] = 1e6
    return r


@numba.njit(cache=True, error_model="numpy")
def fd_jacobian(q, steps, cols, central, prm, table, masses, roots, tips, rest, scale, memory,
                aero_scale):
    """Finite-difference Jacobian (11, len(cols)) of the scaled residual at q, by columns `cols`
    with steps `steps` (per unknown), central or forward; every perturbed state starts its
    in-flow from the base state's, so the columns do not depend on their order."""
    base = scaled_residual(q, prm, table, masses, roots, tips, rest, scale, memory, aero_scale)
    w0 = memory[0]
    J = np.empty((11, cols.size))
    x = q.copy()
    for j in range(cols.size):
        c = cols[j]
        h = steps[c]
        x[c] = q[c] + h
        memory[0] = w0
        fp = scaled_residual(x, prm, table, masses, roots, tips, rest, scale, memory, aero_scale)
        if central:
            x[c] = q[c] - h
            memory[0] = w0
            fm = scaled_residual(x, prm, table, masses, roots, tips, rest, scale, memory,
                                 aero_scale)
            for i in range(11):
                J[i, j] = (fp[i] - fm[i]) / (2.0 * h)
        else:
            for i in range(11):
                J[i, j] = (fp[i] - base[i]) / h
        x[c] = q[c]
    memory[0] = w0
    return J


@numba.njit(cache=True, error_model="numpy")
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

    def resid(u):
        q = u * fscale
        q[2] = math.exp(min(u[2], 700.0))
        return scaled_residual(q, prm, table, masses, roots, tips, rest, scale, memory, 1.0)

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
    last_inflow: np.ndarray = None  # (1,) the last in-flow, where the next solve starts

    def raw_residual(self, q, *, aero_scale: float = 1.0, gravity_on: bool = True):
        """(G (11,), aero output (O_SIZE,), tensions (4,)) in SI for unknowns q (11,)."""
        G = np.empty(11)
        out = np.empty(O_SIZE)
        ten = np.empty(4)
        paper_residual(np.ascontiguousarray(q, dtype=float), self.P, self.table, self.masses,
                       self.roots, self.tips, self.rest, float(aero_scale), gravity_on,
                       self.last_inflow[0], G, out, ten)
        if np.isfinite(out[O.INFLOW]):  # the next state is a neighbour: start from this in-flow
            self.last_inflow[0] = out[O.INFLOW]
        return G, out, ten

    def residual(self, q, aero_scale: float = 1.0):
        """Scaled residual (11,): forces over the weight, moments over weight x rotor radius."""
        return scaled_residual(np.ascontiguousarray(q, dtype=float), self.P, self.table,
                               self.masses, self.roots, self.tips, self.rest, self.residual_scale,
                               self.last_inflow, float(aero_scale))

    def correct(self, up, t, J, fscale, rows, tol, max_iter):
        """The continuation's corrector, compiled (see :func:`family_correct`): (iterations or
        -1, u, full scaled residual); J is updated in place."""
        return family_correct(up, t, J, fscale, rows, tol, max_iter, self.P, self.table,
                              self.masses, self.roots, self.tips, self.rest, self.residual_scale,
                              self.last_inflow)

    def sub_residual(self, z, q0, cols, zscale, rows):
        """Rows `rows` of :meth:`residual` at q0 with q0[cols] = z * zscale (compiled; see
        :func:`sub_residual`)."""
        return sub_residual(z, q0, cols, zscale, rows, self.P, self.table, self.masses,
                            self.roots, self.tips, self.rest, self.residual_scale,
                            self.last_inflow)

    def jacobian(self, q, steps, cols=None, *, central: bool = True, aero_scale: float = 1.0):
        """Finite-difference Jacobian (11, len(cols)) of :meth:`residual` at q (compiled: one
        call for all the columns); steps (11,) per unknown; cols default all 11."""
        cols = np.arange(11) if cols is None else np.asarray(cols, dtype=np.int64)
        return fd_jacobian(np.ascontiguousarray(q, dtype=float),
                           np.ascontiguousarray(steps, dtype=float), cols, central, self.P,
                           self.table, self.masses, self.roots, self.tips, self.rest,
                           self.residual_scale, self.last_inflow, float(aero_scale))


def build(p: Params) -> PaperSystem:
    """Pack a configuration for the paper's residual."""
    P, table = aero.pack(p)
    roots, tips, rest = cords.pack(p)
    masses = np.zeros(S_SIZE)
    masses[S.M1], masses[S.M2] = p.body_mass, p.tip_mass
    masses[S.I1:S.I1 + 3] = geometry.body_inertia(p)
    masses[S.I2:S.I2 + 3] = geometry.tip_mass_inertia(p)
    masses[S.G] = p.gravity
    masses[S.K] = p.cord_stiffness
    scale = np.full(11, p.weight)
    scale[MOMENT_ROWS] = p.weight * p.rotor_radius
    return PaperSystem(p, P, table, masses, roots, tips, rest, scale, np.array([math.nan]))
