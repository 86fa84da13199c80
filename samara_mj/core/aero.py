"""The one aerodynamic model: the state of the two bodies in, forces and moments out (SI, radians).

Strip theory as the paper (Vt, Vn, alpha = eta tau / S + atan2(Vn, Vt), lift q c C_l and drag
q c C_d per span), the in-flow of :mod:`samara_mj.inflow` solved consistently with the thrust, the
chordwise centre of pressure from the table's moment coefficient, the centerbody's axial and normal
force by the crossflow principle, and the load of the strip at span station eta shared eta/S to
the tip mass and the rest to the centerbody (docs/design.md). The kernel is compiled with numba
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
from .layout import O, O_SIZE, P, P_SIZE
from .tables import TABLE_MOMENT_REFERENCE, cylinder_coefficients, samara_section

_DEG = math.pi / 180.0
_INFLOW_TOL = 1e-13  # relative tolerance of the in-flow root, m/s per (m/s of speed scale)
_NEWTON_ACCEPT = 3e-7  # a Newton step this small (relative) leaves an error ~ its square


def pack(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """The kernel inputs for one configuration: parameter vector (P_SIZE,) and table (3, 361)."""
    table, has_cm = samara_section(p.section_table)
    cd_axial, cd_cross = cylinder_coefficients(p.body_height / p.body_diameter)
    vec = np.zeros(P_SIZE)
    vec[P.CHORD] = p.chord
    vec[P.SPAN] = p.span
    vec[P.ROOT_Y] = p.root_y
    vec[P.ROOT_Z] = p.root_z
    vec[P.TIP_CG] = p.tip_cg_fraction
    vec[P.RHO] = p.air_density
    vec[P.BODY_AREA] = 0.25 * math.pi * p.body_diameter**2
    vec[P.CD_AXIAL] = cd_axial
    # crossflow drag on D*H rescaled to the reference area pi D^2 / 4
    vec[P.CN_CROSS] = cd_cross * 4.0 * p.body_height / (math.pi * p.body_diameter)
    vec[P.DISC_AREA] = math.pi * p.rotor_radius**2
    vec[P.STRIPS] = p.strips
    vec[P.EXACT] = 1.0 if p.kinematics == "exact" else 0.0
    use_cm = p.centre_of_pressure == "table" and has_cm
    vec[P.XREF] = TABLE_MOMENT_REFERENCE if use_cm else 0.25
    vec[P.USE_CM] = 1.0 if use_cm else 0.0
    vec[P.PITCH_ARM] = 0.25 if p.pitch_rate == "three-quarter-chord" else 0.0
    return vec, np.ascontiguousarray(table)


@numba.njit(cache=True, error_model="numpy")
def section_coefficients(alpha: float, table: np.ndarray) -> tuple[float, float, float]:
    """(cl, cd, cm) of the samara section at alpha (rad), linear in the 1 deg table."""
    cl, cd, cm, _, _ = _coefficients_and_slopes(alpha, table)
    return cl, cd, cm


@numba.njit(cache=True, error_model="numpy")
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@numba.njit(cache=True, error_model="numpy")
def _thrust(w, vt0, vn0, w_t, w_n, t_x, t_n, alpha0, table, prm):
    """Wing thrust T (N) for in-flow w (m/s), and dT/dw (N s/m).

    Per-strip kinematics are precomputed by the caller: the section velocities without in-flow
    (vt0, vn0), the in-flow's share of each (Vt = vt0 - w_t w, Vn = vn0 - w_n w) and the share of
    the chordwise and normal force along the thrust axis (t_x, t_n). The slope uses the table's
    piecewise constant derivative, so it is exact away from the 1 deg knots.
    """
    n = vt0.size
    ds = prm[P.SPAN] / n
    k = 0.5 * prm[P.RHO] * prm[P.CHORD] * ds
    total = 0.0
    slope = 0.0
    for j in range(n):
        vt = vt0[j] - w_t * w
        vn = vn0[j] - w_n * w
        v2 = vt * vt + vn * vn
        if v2 <= 0.0:
            continue
        v = math.sqrt(v2)
        alpha = alpha0[j] + math.atan2(vn, vt)
        cl, cd, _, dcl, dcd = _coefficients_and_slopes(alpha, table)
        # chordwise (x1) and normal force per span over q c / v
        fx = -cl * vn + cd * vt
        fn = cl * vt + cd * vn
        total += k * v * (t_x * fx + t_n * fn)
        dv = -(vt * w_t + vn * w_n) / v
        dalpha = (vn * w_t - vt * w_n) / v2
        dfx = -dcl * dalpha * vn + cl * w_n + dcd * dalpha * vt - cd * w_t
        dfn = dcl * dalpha * vt - cl * w_t + dcd * dalpha * vn - cd * w_n
        slope += k * (dv * (t_x * fx + t_n * fn) + v * (t_x * dfx + t_n * dfn))
    return total, slope


@numba.njit(cache=True, error_model="numpy")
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


@numba.njit(cache=True, error_model="numpy")
def _inflow_residual(w, vd, vt, vn0, w_t, w_n, t_x, t_n, alpha0, table, prm):
    """g(w) = w - w_i(V_d, T(w)) and g'(w)."""
    rho = prm[P.RHO]
    area = prm[P.DISC_AREA]
    t, dt = _thrust(w, vt, vn0, w_t, w_n, t_x, t_n, alpha0, table, prm)
    disc = 0.25 * vd * vd - t / (2.0 * rho * area)
    # d w_i / d T on either branch of inflow.induced_velocity (infinite at the seam: no slope)
    dwi = 1.0 / (4.0 * rho * area * math.sqrt(abs(disc))) if disc != 0.0 else math.inf
    return w - induced_velocity(vd, t, rho, area), 1.0 - dwi * dt


@numba.njit(cache=True, error_model="numpy")
def solve_inflow(vd, vt, vn0, w_t, w_n, t_x, t_n, alpha0, table, prm, w_guess):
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
            g, dg = _inflow_residual(w, vd, vt, vn0, w_t, w_n, t_x, t_n, alpha0, table, prm)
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
    glo, _ = _inflow_residual(wlo, vd, vt, vn0, w_t, w_n, t_x, t_n, alpha0, table, prm)
    iters += 1
    if glo == 0.0:
        return 0.0, iters
    step = max(abs(glo), 1e-3 * scale)
    whi = wlo
    ghi = glo
    for _ in range(200):
        whi = wlo + (step if glo < 0.0 else -step)
        ghi, _ = _inflow_residual(whi, vd, vt, vn0, w_t, w_n, t_x, t_n, alpha0, table, prm)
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
        fm, _ = _inflow_residual(m, vd, vt, vn0, w_t, w_n, t_x, t_n, alpha0, table, prm)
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


@numba.njit(cache=True, error_model="numpy")
def aero_loads(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, wind, w_guess, out):
    """Aerodynamic loads on both bodies.

    prm, table : from :func:`pack`.
    x1, v1 : centerbody c.m. position and velocity, world, m and m/s, (3,).
    R1 : centerbody orientation (3, 3), columns the body axes in world.
    w1 : centerbody angular velocity, world, rad/s, (3,).
    x2, R2, v2, w2 : the same for the tip mass.
    wind : air velocity at the vehicle, world, m/s, (3,).
    w_guess : a start for the in-flow (m/s), e.g. the last value; NaN for none. The in-flow
              found is the same root to solver tolerance either way.
    out : (O_SIZE,) written: forces (world, N) and moments about each c.m. (world, N m) at O.F1,
          O.M1, O.F2, O.M2, and the diagnostics at O.INFLOW ... (in-flow m/s, thrust N, flap and
          twist rad, tip and root angle of attack rad, tip Vt and Vn m/s, in-flow iterations).
    """
    c = prm[P.CHORD]
    span = prm[P.SPAN]
    yw = prm[P.ROOT_Y]
    zw = prm[P.ROOT_Z]
    pcg = prm[P.TIP_CG]
    rho = prm[P.RHO]
    n = int(prm[P.STRIPS])
    exact = prm[P.EXACT] > 0.5
    xref = prm[P.XREF]
    use_cm = prm[P.USE_CM] > 0.5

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
    # the rod's own rotation relative to the centerbody (zero in lunar rotation, where both turn
    # together) seen at the chord point where quasi-steady thin-aerofoil theory puts a pitching
    # section's effective incidence, three-quarter chord from the leading edge: the twist's
    # aerodynamic damping
    pitch = _cross(R1.T @ (w2 - w1), (prm[P.PITCH_ARM] * c) * d)
    vtip += pitch
    dvtip += pitch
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
    # The in-flow and the thrust of the momentum formula. paper: as printed, the whole w_i off Vn,
    # the descent speed -W0 and the thrust along z1. exact: the momentum in-flow runs along the
    # spin axis of lunar rotation, the vertical Z; the strips see its chordwise and normal parts,
    # and the descent speed and the thrust are taken along Z too.
    if exact:
        ez = R1[2, :]  # world Z in centerbody axes
        w_t = ez[0]
        w_n = ez[1] * normal[1] + ez[2] * normal[2]
        t_x, t_n = w_t, w_n
        descent = -(vb[0] * ez[0] + vb[1] * ez[1] + vb[2] * ez[2])
    else:
        w_t, w_n = 0.0, 1.0
        t_x, t_n = 0.0, cbeta
        descent = -w0

    # in-flow consistent with the thrust
    wi, iters = solve_inflow(descent, vt, vn0, w_t, w_n, t_x, t_n, alpha0, table, prm, w_guess)

    # strip loads with the converged in-flow, shared between root and tip
    f_root = np.zeros(3)
    f_tip = np.zeros(3)
    m_root = np.zeros(3)
    m_tip = np.zeros(3)
    thrust = 0.0
    normal_z1 = 0.0
    for k in range(n):
        vtk = vt[k] - w_t * wi
        vn = vn0[k] - w_n * wi
        v2s = vtk * vtk + vn * vn
        if v2s <= 0.0:
            continue
        v = math.sqrt(v2s)
        alpha = alpha0[k] + math.atan2(vn, vtk)
        if k == n - 1:
            out[O.ALPHA_TIP] = alpha
            out[O.VT_TIP] = vtk
            out[O.VN_TIP] = vn
        if k == 0:
            out[O.ALPHA_ROOT] = alpha
        cl, cd, cm = section_coefficients(alpha, table)
        qc = 0.5 * rho * v2s * c
        fx = qc * (-cl * vn + cd * vtk) / v * ds  # along e_x = x1
        fn = qc * (cl * vtk + cd * vn) / v * ds  # along the strip normal
        fy = fn * normal[1]
        fz = fn * normal[2]
        thrust += t_x * fx + t_n * fn
        normal_z1 += fz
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
    # The tip mass is held so that no moment acts on it about its rod axis (the paper's
    # assumption); the couple's part along a swept rod goes to the centerbody through the wing
    # root instead, so that the pair receives the whole aerodynamic moment.
    along = m_tip[0] * d[0] + m_tip[1] * d[1] + m_tip[2] * d[2]
    m_tip -= along * d
    m_root += along * d

    # centerbody: axial and crossflow drag at its c.m. (reference area pi D^2 / 4)
    qa = 0.5 * rho * prm[P.BODY_AREA]
    vp = math.sqrt(u0 * u0 + v0 * v0)
    fbody = np.array([-qa * prm[P.CN_CROSS] * vp * u0, -qa * prm[P.CN_CROSS] * vp * v0,
                      -qa * prm[P.CD_AXIAL] * w0 * abs(w0)])

    out[O.F1:O.F1 + 3] = R1 @ (f_root + fbody)
    out[O.M1:O.M1 + 3] = R1 @ m_root
    out[O.F2:O.F2 + 3] = R1 @ f_tip
    out[O.M2:O.M2 + 3] = R1 @ m_tip
    out[O.INFLOW] = wi
    out[O.THRUST] = thrust
    out[O.NORMAL_Z1] = normal_z1
    out[O.FLAP] = beta
    out[O.TWIST] = tau
    out[O.INFLOW_ITER] = iters
    out[O.BODY_F:O.BODY_F + 3] = R1 @ fbody
    out[O.WING_F:O.WING_F + 3] = R1 @ (f_root + f_tip)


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
                     float(out[O.INFLOW]), float(out[O.THRUST]), float(out[O.FLAP]),
                     float(out[O.TWIST]), float(out[O.ALPHA_TIP]), float(out[O.ALPHA_ROOT]))
