"""The one aerodynamic model: the state of the two bodies in, forces and moments out (SI, radians).

Strip theory as the paper (Vt, Vn, alpha = eta tau / S + atan2(Vn, Vt), lift q c C_l and drag
q c C_d per span), the in-flow of :mod:`samara_mj.inflow` solved consistently with the thrust, the
chordwise centre of pressure from the table's moment coefficient, the centerbody's axial and normal
force by the crossflow principle, and the load of the strip at span station eta shared eta/S to
the tip mass and the rest to the centerbody (DESIGN section 1). The kernel is compiled with numba
and is called unchanged by the paper's iteration, the MuJoCo passive-force callback and the drops.

Conventions: positions, velocities and forces in world axes; the centerbody frame's axes are the
columns of R1, the tip frame's the columns of R2 (see :mod:`samara_mj.geometry`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .inflow import induced_velocity
from .params import Params
from .tables import TABLE_MOMENT_REFERENCE, cylinder_coefficients, samara_section

# Layout of the packed parameter vector (float64) read by the kernels.
P_CHORD, P_SPAN, P_ROOT_Y, P_ROOT_Z, P_TIP_CG = 0, 1, 2, 3, 4
P_RHO, P_BODY_AREA, P_CD_AXIAL, P_CN_CROSS, P_DISC_AREA = 5, 6, 7, 8, 9
P_STRIPS, P_EXACT, P_XREF, P_USE_CM = 10, 11, 12, 13
P_SIZE = 14

# Layout of the kernel's output vector.
O_F1, O_M1, O_F2, O_M2 = 0, 3, 6, 9  # force (world), moment about own c.m. (world), each (3,)
O_INFLOW, O_THRUST, O_FLAP, O_TWIST = 12, 13, 14, 15
O_ALPHA_TIP, O_ALPHA_ROOT, O_VT_TIP, O_VN_TIP, O_INFLOW_ITER = 16, 17, 18, 19, 20
O_BODY_F = 21  # centerbody's own aerodynamic force (world), (3,)
O_SIZE = 24

_DEG = math.pi / 180.0
_INFLOW_TOL = 1e-13  # relative tolerance of the in-flow root, m/s per (m/s of speed scale)
_NEWTON_ACCEPT = 3e-7  # a Newton step this small (relative) leaves an error ~ its square


def pack(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """The kernel inputs for one configuration: parameter vector (P_SIZE,) and table (3, 361)."""
    table, has_cm = samara_section(p.section_table)
    cd_axial, cd_cross = cylinder_coefficients(p.body_height / p.body_diameter)
    vec = np.zeros(P_SIZE)
    vec[P_CHORD] = p.chord
    vec[P_SPAN] = p.span
    vec[P_ROOT_Y] = p.root_y
    vec[P_ROOT_Z] = p.root_z
    vec[P_TIP_CG] = p.tip_cg_fraction
    vec[P_RHO] = p.air_density
    vec[P_BODY_AREA] = 0.25 * math.pi * p.body_diameter**2
    vec[P_CD_AXIAL] = cd_axial
    # crossflow drag on D*H rescaled to the reference area pi D^2 / 4
    vec[P_CN_CROSS] = cd_cross * 4.0 * p.body_height / (math.pi * p.body_diameter)
    vec[P_DISC_AREA] = math.pi * p.rotor_radius**2
    vec[P_STRIPS] = p.strips
    vec[P_EXACT] = 1.0 if p.kinematics == "exact" else 0.0
    use_cm = p.centre_of_pressure == "table" and has_cm
    vec[P_XREF] = TABLE_MOMENT_REFERENCE if use_cm else 0.25
    vec[P_USE_CM] = 1.0 if use_cm else 0.0
    return vec, np.ascontiguousarray(table)


@numba.njit(cache=True)
def section_coefficients(alpha: float, table: np.ndarray) -> tuple[float, float, float]:
    """(cl, cd, cm) of the samara section at alpha (rad), linear in the 1 deg table."""
    cl, cd, cm, _, _ = _coefficients_and_slopes(alpha, table)
    return cl, cd, cm


@numba.njit(cache=True)
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@numba.njit(cache=True)
def _thrust(w, vt, vn0, wcoef, alpha0, normal_z, table, P):
    """Wing thrust T (N) along z1 for in-flow w (m/s), and dT/dw (N s/m).

    Per-strip kinematics are precomputed by the caller; the slope uses the table's piecewise
    constant derivative, so it is exact away from the 1 deg knots.
    """
    n = vt.size
    ds = P[P_SPAN] / n
    k = 0.5 * P[P_RHO] * P[P_CHORD] * normal_z * ds
    total = 0.0
    slope = 0.0
    for j in range(n):
        vn = vn0[j] - wcoef * w
        v2 = vt[j] * vt[j] + vn * vn
        if v2 <= 0.0:
            continue
        v = math.sqrt(v2)
        alpha = alpha0[j] + math.atan2(vn, vt[j])
        cl, cd, _, dcl, dcd = _coefficients_and_slopes(alpha, table)
        # normal force per span (lift and drag resolved on the section normal); e_x has no z1 part
        total += k * v * (cl * vt[j] + cd * vn)
        dv = -wcoef * vn / v
        dalpha = -wcoef * vt[j] / v2
        slope += k * (dv * (cl * vt[j] + cd * vn)
                      + v * (dcl * dalpha * vt[j] + dcd * dalpha * vn - cd * wcoef))
    return total, slope


@numba.njit(cache=True)
def _coefficients_and_slopes(alpha, table):
    """(cl, cd, cm, dcl/dalpha, dcd/dalpha) at alpha (rad), linear in the 1 deg table."""
    a = (alpha + math.pi) % (2.0 * math.pi)
    u = a / _DEG
    i = int(u)
    if i >= 360:
        i = 359
    f = u - i
    dl = table[0, i + 1] - table[0, i]
    dd = table[1, i + 1] - table[1, i]
    return (table[0, i] + f * dl, table[1, i] + f * dd,
            table[2, i] + f * (table[2, i + 1] - table[2, i]), dl / _DEG, dd / _DEG)


@numba.njit(cache=True)
def _inflow_residual(w, vd, vt, vn0, wcoef, alpha0, normal_z, table, P):
    """g(w) = w - w_i(V_d, T(w)) and g'(w)."""
    rho = P[P_RHO]
    area = P[P_DISC_AREA]
    t, dt = _thrust(w, vt, vn0, wcoef, alpha0, normal_z, table, P)
    disc = 0.25 * vd * vd - t / (2.0 * rho * area)
    # d w_i / d T on either branch of inflow.induced_velocity (infinite at the seam: no slope)
    dwi = 1.0 / (4.0 * rho * area * math.sqrt(abs(disc))) if disc != 0.0 else math.inf
    return w - induced_velocity(vd, t, rho, area), 1.0 - dwi * dt


@numba.njit(cache=True)
def solve_inflow(vd, vt, vn0, wcoef, alpha0, normal_z, table, P, w_guess):
    """In-flow w (m/s) with w = w_i(V_d, T(w)), and the number of thrust evaluations.

    From a finite w_guess (the last value, in a time-stepping run) a safeguarded Newton; from
    none, or when Newton does not settle, a bracket and Illinois regula falsi. g is increasing in
    w (more in-flow, less thrust, less in-flow demanded), so the root is unique.
    """
    scale = abs(vd) + math.sqrt(vt[vt.size - 1] * vt[vt.size - 1] + 1.0)
    tol = _INFLOW_TOL * scale
    iters = 0
    if math.isfinite(w_guess):
        w = w_guess
        for _ in range(6):
            g, dg = _inflow_residual(w, vd, vt, vn0, wcoef, alpha0, normal_z, table, P)
            iters += 1
            if abs(g) <= tol:
                return w, iters
            if not (dg > 0.0 and math.isfinite(dg)):
                break
            step = g / dg
            w -= step
            # Newton converges quadratically: after a step this small the error is below tol
            if abs(step) <= _NEWTON_ACCEPT * scale:
                return w, iters
    wlo = 0.0
    glo, _ = _inflow_residual(wlo, vd, vt, vn0, wcoef, alpha0, normal_z, table, P)
    iters += 1
    if glo == 0.0:
        return 0.0, iters
    step = max(abs(glo), 1e-3 * scale)
    whi = wlo
    ghi = glo
    for _ in range(200):
        whi = wlo + (step if glo < 0.0 else -step)
        ghi, _ = _inflow_residual(whi, vd, vt, vn0, wcoef, alpha0, normal_z, table, P)
        iters += 1
        if (ghi > 0.0) != (glo > 0.0) or ghi == 0.0:
            break
        wlo, glo = whi, ghi
        step *= 2.0
    a, fa, b, fb = wlo, glo, whi, ghi
    w = b
    side = 0
    for _ in range(200):
        if fb == 0.0:
            return b, iters
        m = (a * fb - b * fa) / (fb - fa)
        fm, _ = _inflow_residual(m, vd, vt, vn0, wcoef, alpha0, normal_z, table, P)
        iters += 1
        w = m
        if abs(fm) <= tol or abs(b - a) <= tol:
            break
        if (fm > 0.0) == (fb > 0.0):
            b, fb = m, fm
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = m, fm
            if side == 1:
                fb *= 0.5
            side = 1
    return w, iters


@numba.njit(cache=True)
def aero_loads(P, table, x1, R1, v1, w1, x2, R2, v2, w2, wind, w_guess, out):
    """Aerodynamic loads on both bodies.

    P, table : from :func:`pack`.
    x1, v1 : centerbody c.m. position and velocity, world, m and m/s, (3,).
    R1 : centerbody orientation (3, 3), columns the body axes in world.
    w1 : centerbody angular velocity, world, rad/s, (3,).
    x2, R2, v2, w2 : the same for the tip mass.
    wind : air velocity at the vehicle, world, m/s, (3,).
    w_guess : a start for the in-flow (m/s), e.g. the last value; NaN for none. The in-flow
              found is the same root to solver tolerance either way.
    out : (O_SIZE,) written: forces (world, N) and moments about each c.m. (world, N m) at O_F1,
          O_M1, O_F2, O_M2, and the diagnostics at O_INFLOW ... (in-flow m/s, thrust N, flap and
          twist rad, tip and root angle of attack rad, tip Vt and Vn m/s, in-flow iterations).
    """
    c = P[P_CHORD]
    span = P[P_SPAN]
    yw = P[P_ROOT_Y]
    zw = P[P_ROOT_Z]
    pcg = P[P_TIP_CG]
    rho = P[P_RHO]
    n = int(P[P_STRIPS])
    exact = P[P_EXACT] > 0.5
    xref = P[P_XREF]
    use_cm = P[P_USE_CM] > 0.5

    # centerbody-frame kinematics: velocity relative to the air, angular velocity
    vb = R1.T @ (v1 - wind)
    wb = R1.T @ w1
    u0, v0, w0 = vb[0], vb[1], vb[2]
    # tip rod relative to the centerbody
    rt = R1.T @ (x2 - x1)
    rrel = R1.T @ R2
    d = rrel[:, 2].copy()  # rod axis, LE end -> TE end
    rod_mid = rt + (0.5 - pcg) * c * d
    root_mid = np.array([0.0, yw, zw])
    dy = rod_mid[1] - yw
    dz = rod_mid[2] - zw
    beta = math.atan2(dz, dy)
    sb, cbeta = math.sin(beta), math.cos(beta)
    normal = np.array([0.0, -sb, cbeta])
    e_span = np.array([0.0, cbeta, sb])
    tau = math.atan2(-(d[1] * normal[1] + d[2] * normal[2]), d[0])  # leading edge up positive

    vt = np.empty(n)
    vn0 = np.empty(n)
    alpha0 = np.empty(n)
    ds = span / n
    # tip rod mid-point velocity relative to the air, in the centerbody frame, and its part
    # that is not the centerbody's rigid rotation: the wing's own flap, lag and stretch rates
    # (zero in steady lunar rotation, so the steady state is the paper's; in a transient it
    # gives the wing its aerodynamic damping)
    rm_world = R1 @ (rod_mid - rt)
    vtip = R1.T @ (v2 - wind + _cross(w2, rm_world))
    dvtip = vtip - (vb + _cross(wb, rod_mid))
    vroot = vb + _cross(wb, root_mid)
    for k in range(n):
        eta = (k + 0.5) * ds
        s = eta / span
        alpha0[k] = eta * tau / span
        if exact:
            vel = (1.0 - s) * vroot + s * vtip
            vt[k] = -vel[0]
            vn0[k] = -(vel[1] * normal[1] + vel[2] * normal[2])
        else:
            r = yw + eta
            vt[k] = -u0 + wb[2] * r - wb[1] * zw - s * dvtip[0]
            vn0[k] = v0 * sb - w0 * cbeta - wb[0] * r - s * (dvtip[1] * normal[1] + dvtip[2] * normal[2])
    wcoef = cbeta if exact else 1.0

    # in-flow consistent with the thrust
    wi, iters = solve_inflow(-w0, vt, vn0, wcoef, alpha0, cbeta, table, P, w_guess)

    # strip loads with the converged in-flow, shared between root and tip
    f_root = np.zeros(3)
    f_tip = np.zeros(3)
    m_root = np.zeros(3)
    m_tip = np.zeros(3)
    thrust = 0.0
    for k in range(n):
        vn = vn0[k] - wcoef * wi
        v2s = vt[k] * vt[k] + vn * vn
        if v2s <= 0.0:
            continue
        v = math.sqrt(v2s)
        alpha = alpha0[k] + math.atan2(vn, vt[k])
        if k == n - 1:
            out[O_ALPHA_TIP] = alpha
            out[O_VT_TIP] = vt[k]
            out[O_VN_TIP] = vn
        if k == 0:
            out[O_ALPHA_ROOT] = alpha
        cl, cd, cm = section_coefficients(alpha, table)
        qc = 0.5 * rho * v2s * c
        fx = qc * (-cl * vn + cd * vt[k]) / v  # along e_x = x1
        fn = qc * (cl * vt[k] + cd * vn) / v  # along the normal
        fy = fn * normal[1] * ds
        fz = fn * normal[2] * ds
        fx *= ds
        thrust += fz
        s = (k + 0.5) * ds / span
        f_tip[0] += s * fx
        f_tip[1] += s * fy
        f_tip[2] += s * fz
        f_root[0] += (1.0 - s) * fx
        f_root[1] += (1.0 - s) * fy
        f_root[2] += (1.0 - s) * fz
        if use_cm:
            couple = qc * c * cm * ds  # nose-up couple about the span axis
            m_tip[1] += s * couple * e_span[1]
            m_tip[2] += s * couple * e_span[2]
            m_root[1] += (1.0 - s) * couple * e_span[1]
            m_root[2] += (1.0 - s) * couple * e_span[2]
    # load points: the chord's reference point (x_ref from the LE) at the root and on the tip rod
    p_root = np.array([-0.5 * c + xref * c, yw, zw])
    p_tip = rt - pcg * c * d + xref * c * d
    m_root += _cross(p_root, f_root)
    m_tip += _cross(p_tip - rt, f_tip)
    # the tip mass is held so that no moment acts about the rod's own axis (the paper's
    # assumption); the couple about the span line has a small component along a swept rod
    m_tip -= (m_tip[0] * d[0] + m_tip[1] * d[1] + m_tip[2] * d[2]) * d

    # centerbody: axial and crossflow drag at its c.m. (reference area pi D^2 / 4)
    qa = 0.5 * rho * P[P_BODY_AREA]
    vp = math.sqrt(u0 * u0 + v0 * v0)
    fbody = np.array([-qa * P[P_CN_CROSS] * vp * u0, -qa * P[P_CN_CROSS] * vp * v0,
                      -qa * P[P_CD_AXIAL] * w0 * abs(w0)])

    out[O_F1:O_F1 + 3] = R1 @ (f_root + fbody)
    out[O_M1:O_M1 + 3] = R1 @ m_root
    out[O_F2:O_F2 + 3] = R1 @ f_tip
    out[O_M2:O_M2 + 3] = R1 @ m_tip
    out[O_INFLOW] = wi
    out[O_THRUST] = thrust
    out[O_FLAP] = beta
    out[O_TWIST] = tau
    out[O_INFLOW_ITER] = iters
    out[O_BODY_F:O_BODY_F + 3] = R1 @ fbody


@dataclass(frozen=True)
class AeroLoads:
    """Aerodynamic loads of one state (world axes, SI), from :func:`evaluate`."""

    body_force: np.ndarray  # (3,) N, on the centerbody c.m. (wing share + body drag)
    body_moment: np.ndarray  # (3,) N m about the centerbody c.m.
    tip_force: np.ndarray  # (3,) N on the tip c.m.
    tip_moment: np.ndarray  # (3,) N m about the tip c.m.
    inflow: float  # w_i, m/s
    thrust: float  # T along z1, N
    flap: float  # beta, rad
    twist: float  # tau, rad
    alpha_tip: float  # rad, outermost strip
    alpha_root: float  # rad, innermost strip


def evaluate(p: Params, x1, R1, v1, w1, x2, R2, v2, w2, wind=(0.0, 0.0, 0.0)) -> AeroLoads:
    """Convenience wrapper of :func:`aero_loads` for one state (slow path: packs every call)."""
    vec, table = pack(p)
    out = np.zeros(O_SIZE)
    f = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
    aero_loads(vec, table, f(x1), f(R1), f(v1), f(w1), f(x2), f(R2), f(v2), f(w2), f(wind), math.nan, out)
    return AeroLoads(out[0:3].copy(), out[3:6].copy(), out[6:9].copy(), out[9:12].copy(),
                     float(out[O_INFLOW]), float(out[O_THRUST]), float(out[O_FLAP]),
                     float(out[O_TWIST]), float(out[O_ALPHA_TIP]), float(out[O_ALPHA_ROOT]))
