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
from .mat3 import cross_parts as _crs, mtv_parts as _tmul, mv_parts as _mul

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


_TWO_PI = 2.0 * math.pi
_INV_DEG = 1.0 / _DEG
# rows of the per-strip scratch of one evaluation
_VT0, _VN0, _ALPHA0, _VT, _VN, _V, _ALPHA, _CL, _CD, _CM, _FLOW = range(11)
#: rows of the scratch of :func:`aero_loads_into`: (SCRATCH_ROWS, strips)
SCRATCH_ROWS = 11
#: a pass again at a nearby in-flow turns each strip's flow angle by the small angle between its
#: old and new velocity, atan(d) = d - d^3/3 + d^5/5 (the next term below 1e-19 of d for
#: |d| <= this); past it, or off the forward half-plane (Vt <= 0, where atan2 may wrap), atan2
_TURN_SERIES = 1e-3


@numba.njit(cache=True, error_model="numpy", inline="always")
def _lookup(alpha, table):
    """(index, fraction) of alpha (rad) on the 1 deg table, wrapped to [-180, 180) deg by floor
    (not a float modulo)."""
    a = alpha + math.pi
    if not 0.0 <= a < _TWO_PI:  # (inside, floor gives 0: the same a, without the division)
        a -= _TWO_PI * math.floor(a / _TWO_PI)
    u = a * _INV_DEG
    i = int(u)
    if i >= 360:
        i = 359
    elif i < 0:
        i = 0
    return i, u - i


@numba.njit(cache=True, error_model="numpy")
def section_coefficients(alpha: float, table: np.ndarray) -> tuple[float, float, float]:
    """(cl, cd, cm) of the samara section at alpha (rad), linear in the 1 deg table."""
    i, f = _lookup(alpha, table)
    return (table[0, i] + f * (table[0, i + 1] - table[0, i]),
            table[1, i] + f * (table[1, i + 1] - table[1, i]),
            table[2, i] + f * (table[2, i + 1] - table[2, i]))


@numba.njit(cache=True, error_model="numpy")
def _thrust_pass(w, sc, w_t, w_n, t_x, t_n, table, k, again, with_slope):
    """Wing thrust T (N) for in-flow w (m/s) and dT/dw (N s/m; 0 unless with_slope: the
    bracketing passes and the loads' pass do without it); the strips' velocities, angles and
    coefficients at this w are left in the scratch sc (so the loads can reuse them).
    again: sc holds a pass of the same state at another in-flow (its velocities and flow
    angles), from which a nearby in-flow's flow angles follow without atan2.

    The in-flow's share of each strip's velocities (Vt = vt0 - w_t w, Vn = vn0 - w_n w) and the
    share of the chordwise and normal force along the thrust axis (t_x, t_n) are given; k is
    rho c ds / 2. The slope uses the table's piecewise constant derivative, so it is exact away
    from the 1 deg knots.
    """
    n = sc.shape[1]
    total = 0.0
    slope = 0.0
    for j in range(n):
        vt = sc[_VT0, j] - w_t * w
        vn = sc[_VN0, j] - w_n * w
        v2 = vt * vt + vn * vn
        flow = math.nan
        if again:
            vt_old, vn_old = sc[_VT, j], sc[_VN, j]
            dot = vt * vt_old + vn * vn_old
            cross = vn * vt_old - vt * vn_old
            if vt > 0.0 and vt_old > 0.0 and abs(cross) <= _TURN_SERIES * dot:
                d = cross / dot
                d2 = d * d
                flow = sc[_FLOW, j] + d * (1.0 - d2 * (1.0 / 3.0 - 0.2 * d2))
        sc[_VT, j] = vt
        sc[_VN, j] = vn
        if v2 <= 0.0:
            sc[_V, j] = 0.0
            sc[_CL, j] = sc[_CD, j] = sc[_CM, j] = 0.0
            sc[_ALPHA, j] = sc[_ALPHA0, j]
            sc[_FLOW, j] = 0.0
            continue
        v = math.sqrt(v2)
        if flow != flow:  # NaN: no nearby pass to turn from
            flow = math.atan2(vn, vt)
        sc[_FLOW, j] = flow
        alpha = sc[_ALPHA0, j] + flow
        i, f = _lookup(alpha, table)
        dl = table[0, i + 1] - table[0, i]
        dd = table[1, i + 1] - table[1, i]
        cl = table[0, i] + f * dl
        cd = table[1, i] + f * dd
        sc[_V, j] = v
        sc[_ALPHA, j] = alpha
        sc[_CL, j] = cl
        sc[_CD, j] = cd
        sc[_CM, j] = table[2, i] + f * (table[2, i + 1] - table[2, i])
        # chordwise (x1) and normal force per span over q c / v
        fx = -cl * vn + cd * vt
        fn = cl * vt + cd * vn
        total += k * v * (t_x * fx + t_n * fn)
        if not with_slope:
            continue
        dcl = dl * _INV_DEG
        dcd = dd * _INV_DEG
        dv = -(vt * w_t + vn * w_n) / v
        dalpha = (vn * w_t - vt * w_n) / v2
        dfx = -dcl * dalpha * vn + cl * w_n + dcd * dalpha * vt - cd * w_t
        dfn = dcl * dalpha * vt - cl * w_t + dcd * dalpha * vn - cd * w_n
        slope += k * (dv * (t_x * fx + t_n * fn) + v * (t_x * dfx + t_n * dfn))
    return total, slope


@numba.njit(cache=True, error_model="numpy")
def _inflow_residual(w, vd, sc, w_t, w_n, t_x, t_n, table, k, rho, area, again, with_slope):
    """g(w) = w - w_i(V_d, T(w)) and g'(w) (NaN unless with_slope; again: as
    :func:`_thrust_pass`)."""
    t, dt = _thrust_pass(w, sc, w_t, w_n, t_x, t_n, table, k, again, with_slope)
    if not with_slope:
        return w - induced_velocity(vd, t, rho, area), math.nan
    disc = 0.25 * vd * vd - t / (2.0 * rho * area)
    # d w_i / d T on either branch of inflow.induced_velocity (infinite at the seam: no slope)
    dwi = 1.0 / (4.0 * rho * area * math.sqrt(abs(disc))) if disc != 0.0 else math.inf
    return w - induced_velocity(vd, t, rho, area), 1.0 - dwi * dt


@numba.njit(cache=True, error_model="numpy")
def solve_inflow(vd, sc, w_t, w_n, t_x, t_n, table, k, rho, area, w_guess, anchored):
    """In-flow w (m/s) with w = w_i(V_d, T(w)); the number of thrust passes; and whether the
    scratch holds the pass at the w returned (then the loads reuse it). anchored: the scratch's
    strip velocities and flow angles are a pass of an earlier state (the first pass turns them
    instead of calling atan2, :func:`_thrust_pass`); otherwise only passes of this one are.

    From a finite w_guess (the last value) a safeguarded Newton; from none, or when Newton does
    not settle, a bracket and Illinois regula falsi. g is increasing in w (more in-flow, less
    thrust, less in-flow demanded), so the root is unique.
    """
    n = sc.shape[1]
    scale = abs(vd) + math.sqrt(sc[_VT0, n - 1] * sc[_VT0, n - 1] + 1.0)
    tol = _INFLOW_TOL * scale
    iters = 0
    if math.isfinite(w_guess):
        w = w_guess
        for _ in range(6):
            g, dg = _inflow_residual(w, vd, sc, w_t, w_n, t_x, t_n, table, k, rho, area,
                                     anchored or iters > 0, True)
            iters += 1
            if abs(g) <= tol:
                return w, iters, True
            if not (dg > 0.0 and math.isfinite(dg)):
                break
            step = g / dg
            w -= step
            # Newton converges quadratically: after a step this small the error is below tol
            if abs(step) <= _NEWTON_ACCEPT * scale:
                return w, iters, False
    wlo = 0.0
    glo, _ = _inflow_residual(wlo, vd, sc, w_t, w_n, t_x, t_n, table, k, rho, area,
                              anchored or iters > 0, False)
    iters += 1
    if glo == 0.0:
        return 0.0, iters, True
    step = max(abs(glo), 1e-3 * scale)
    whi = wlo
    ghi = glo
    for _ in range(200):
        whi = wlo + (step if glo < 0.0 else -step)
        ghi, _ = _inflow_residual(whi, vd, sc, w_t, w_n, t_x, t_n, table, k, rho, area, True,
                                  False)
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
            return b, iters, False
        m = (a * fb - b * fa) / (fb - fa)
        fm, _ = _inflow_residual(m, vd, sc, w_t, w_n, t_x, t_n, table, k, rho, area, True, False)
        iters += 1
        w = m
        if abs(fm) <= tol or abs(b - a) <= tol:
            return w, iters, True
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
    return w, iters, True


@numba.njit(cache=True, error_model="numpy")
def aero_loads(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, wind, w_guess, out):
    """Aerodynamic loads on both bodies: :func:`aero_loads_into` with a scratch of its own."""
    aero_loads_into(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, wind, w_guess, out,
                    np.empty((SCRATCH_ROWS, int(prm[P.STRIPS]))), False)


@numba.njit(cache=True, error_model="numpy")
def aero_loads_into(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, wind, w_guess, out, scratch,
                    anchored):
    """Aerodynamic loads on both bodies.

    prm, table : from :func:`pack`.
    x1, v1 : centerbody c.m. position and velocity, world, m and m/s, (3,).
    R1 : centerbody orientation (3, 3), columns the body axes in world.
    w1 : centerbody angular velocity, world, rad/s, (3,).
    x2, R2, v2, w2 : the same for the tip mass. (The vectors and rotations may be arrays or
           tuples, a vector's components and a rotation's rows: the paper's residual passes
           tuples, values that cost no allocation and no reference counting.)
    wind : air velocity, world, m/s, (6,): at the centerbody c.m. [0:3] and at the tip c.m.
           [3:6] (the wing's strips see the air velocity between them, as they see the motion).
    w_guess : a start for the in-flow (m/s), e.g. the last value; NaN for none. The in-flow
              found is the same root to solver tolerance either way.
    out : (O_SIZE,) written: forces (world, N) and moments about each c.m. (world, N m) at O.F1,
          O.M1, O.F2, O.M2, and the diagnostics at O.INFLOW ... (in-flow m/s, thrust N, flap and
          twist rad, tip and root angle of attack rad, tip Vt and Vn m/s, in-flow iterations).
    scratch : (at least SCRATCH_ROWS, strips), its first SCRATCH_ROWS rows overwritten: the
              strips' working rows (a caller that evaluates many states keeps one).
    anchored : the scratch holds zeros or the passes of an earlier call of this configuration
               (a nearby state, as a solver's next evaluation is): its strips' velocities and
               flow angles anchor the first pass, which then turns each angle by a series where
               the strip's velocity turned little, as a pass again does, exact to round-off;
               False: the scratch's contents are not read (atan2 for every first angle).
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
    u0, v0, w0 = _tmul(R1, v1[0] - wind[0], v1[1] - wind[1], v1[2] - wind[2])
    wb0, wb1, wb2 = _tmul(R1, w1[0], w1[1], w1[2])
    # tip rod relative to the centerbody: its c.m. and its axis (LE end -> TE end)
    rt0, rt1, rt2 = _tmul(R1, x2[0] - x1[0], x2[1] - x1[1], x2[2] - x1[2])
    d0, d1, d2 = _tmul(R1, R2[0][2], R2[1][2], R2[2][2])
    off = (0.5 - pcg) * c
    rm0, rm1, rm2 = rt0 + off * d0, rt1 + off * d1, rt2 + off * d2  # rod mid-point
    beta = math.atan2(rm2 - zw, rm1 - yw)
    sb, cbeta = math.sin(beta), math.cos(beta)
    # normal = (0, -sb, cbeta), span direction = (0, cbeta, sb)
    tau = math.atan2(-(d1 * -sb + d2 * cbeta), d0)  # leading edge up positive

    sc = scratch
    ds = span / n
    # tip rod mid-point velocity relative to the air, in the centerbody frame, and its part
    # that is not the centerbody's rigid rotation: the wing's own flap, lag and stretch rates
    # (zero in steady lunar rotation, so the steady state is the paper's; in a transient it
    # gives the wing its aerodynamic damping)
    a0, a1, a2 = _mul(R1, off * d0, off * d1, off * d2)  # rod mid-point from the tip c.m., world
    c0, c1, c2 = _crs(w2[0], w2[1], w2[2], a0, a1, a2)
    vt0, vt1, vt2 = _tmul(R1, v2[0] - wind[3] + c0, v2[1] - wind[4] + c1, v2[2] - wind[5] + c2)
    r0, r1, r2 = _crs(wb0, wb1, wb2, rm0, rm1, rm2)
    dv0, dv1, dv2 = vt0 - (u0 + r0), vt1 - (v0 + r1), vt2 - (w0 + r2)
    # the rod's own rotation relative to the centerbody (zero in lunar rotation, where both turn
    # together) seen at the chord point where quasi-steady thin-aerofoil theory puts a pitching
    # section's effective incidence, three-quarter chord from the leading edge: the twist's
    # aerodynamic damping
    e0, e1, e2 = _tmul(R1, w2[0] - w1[0], w2[1] - w1[1], w2[2] - w1[2])
    arm = prm[P.PITCH_ARM] * c
    p0, p1, p2 = _crs(e0, e1, e2, arm * d0, arm * d1, arm * d2)
    vt0, vt1, vt2 = vt0 + p0, vt1 + p1, vt2 + p2
    dv0, dv1, dv2 = dv0 + p0, dv1 + p1, dv2 + p2
    q0, q1, q2 = _crs(wb0, wb1, wb2, 0.0, yw, zw)
    vr0, vr1, vr2 = u0 + q0, v0 + q1, w0 + q2  # root chord mid-point
    for k in range(n):
        eta = (k + 0.5) * ds
        s = eta / span
        sc[_ALPHA0, k] = eta * tau / span
        if exact:
            sc[_VT0, k] = -((1.0 - s) * vr0 + s * vt0)
            sc[_VN0, k] = -(((1.0 - s) * vr1 + s * vt1) * -sb + ((1.0 - s) * vr2 + s * vt2) * cbeta)
        else:
            r = yw + eta
            sc[_VT0, k] = -u0 + wb2 * r - wb1 * zw - s * dv0
            sc[_VN0, k] = v0 * sb - w0 * cbeta - wb0 * r - s * (dv1 * -sb + dv2 * cbeta)
    # The in-flow and the thrust of the momentum formula. paper: as printed, the whole w_i off Vn,
    # the descent speed -W0 and the thrust along z1. exact: the momentum in-flow runs along the
    # spin axis of lunar rotation, the vertical Z; the strips see its chordwise and normal parts,
    # and the descent speed and the thrust are taken along Z too.
    if exact:
        ez0, ez1, ez2 = R1[2][0], R1[2][1], R1[2][2]  # world Z in centerbody axes
        w_t = ez0
        w_n = ez1 * -sb + ez2 * cbeta
        t_x, t_n = w_t, w_n
        descent = -(u0 * ez0 + v0 * ez1 + w0 * ez2)
    else:
        w_t, w_n = 0.0, 1.0
        t_x, t_n = 0.0, cbeta
        descent = -w0

    # in-flow consistent with the thrust (the pass at the root is reused for the loads)
    kq = 0.5 * rho * c * ds
    area = prm[P.DISC_AREA]
    wi, iters, fresh = solve_inflow(descent, sc, w_t, w_n, t_x, t_n, table, kq, rho, area, w_guess,
                                    anchored)
    if not fresh:
        _thrust_pass(wi, sc, w_t, w_n, t_x, t_n, table, kq, True, False)

    # strip loads with the converged in-flow, shared between root and tip
    fr0 = fr1 = fr2 = ft0 = ft1 = ft2 = 0.0
    mr1 = mr2 = mt1 = mt2 = 0.0
    thrust = 0.0
    normal_z1 = 0.0
    for k in range(n):
        v = sc[_V, k]
        if v <= 0.0:
            continue
        vtk = sc[_VT, k]
        vn = sc[_VN, k]
        cl, cd = sc[_CL, k], sc[_CD, k]
        qcv = 0.5 * rho * v * c * ds  # q c ds / v
        fx = qcv * (-cl * vn + cd * vtk)  # along e_x = x1
        fn = qcv * (cl * vtk + cd * vn)  # along the strip normal
        fy = fn * -sb
        fz = fn * cbeta
        thrust += t_x * fx + t_n * fn
        normal_z1 += fz
        s = (k + 0.5) / n
        ft0 += s * fx
        ft1 += s * fy
        ft2 += s * fz
        fr0 += (1.0 - s) * fx
        fr1 += (1.0 - s) * fy
        fr2 += (1.0 - s) * fz
        if use_cm:
            couple = qcv * v * c * sc[_CM, k]  # nose-up couple about the span axis
            mt1 += s * couple * cbeta
            mt2 += s * couple * sb
            mr1 += (1.0 - s) * couple * cbeta
            mr2 += (1.0 - s) * couple * sb
    out[O.ALPHA_TIP] = sc[_ALPHA, n - 1]
    out[O.VT_TIP] = sc[_VT, n - 1]
    out[O.VN_TIP] = sc[_VN, n - 1]
    out[O.ALPHA_ROOT] = sc[_ALPHA, 0]
    # load points: the chord's reference point (x_ref from the LE) at the root and on the tip rod
    pr0 = -0.5 * c + xref * c
    lt = (xref - pcg) * c  # the tip's load point from the tip c.m., along the rod
    a0, a1, a2 = _crs(pr0, yw, zw, fr0, fr1, fr2)
    mr0, mr1, mr2 = a0, mr1 + a1, mr2 + a2
    a0, a1, a2 = _crs(lt * d0, lt * d1, lt * d2, ft0, ft1, ft2)
    mt0, mt1, mt2 = a0, mt1 + a1, mt2 + a2
    # The tip mass is held so that no moment acts on it about its rod axis (the paper's
    # assumption); the couple's part along a swept rod goes to the centerbody through the wing
    # root instead, so that the pair receives the whole aerodynamic moment.
    along = mt0 * d0 + mt1 * d1 + mt2 * d2
    mt0, mt1, mt2 = mt0 - along * d0, mt1 - along * d1, mt2 - along * d2
    mr0, mr1, mr2 = mr0 + along * d0, mr1 + along * d1, mr2 + along * d2

    # centerbody: axial and crossflow drag at its c.m. (reference area pi D^2 / 4)
    qa = 0.5 * rho * prm[P.BODY_AREA]
    vp = math.sqrt(u0 * u0 + v0 * v0)
    fb0 = -qa * prm[P.CN_CROSS] * vp * u0
    fb1 = -qa * prm[P.CN_CROSS] * vp * v0
    fb2 = -qa * prm[P.CD_AXIAL] * w0 * abs(w0)

    g0, g1, g2 = _mul(R1, fr0 + fb0, fr1 + fb1, fr2 + fb2)
    out[O.F1], out[O.F1 + 1], out[O.F1 + 2] = g0, g1, g2
    g0, g1, g2 = _mul(R1, mr0, mr1, mr2)
    out[O.M1], out[O.M1 + 1], out[O.M1 + 2] = g0, g1, g2
    g0, g1, g2 = _mul(R1, ft0, ft1, ft2)
    out[O.F2], out[O.F2 + 1], out[O.F2 + 2] = g0, g1, g2
    g0, g1, g2 = _mul(R1, mt0, mt1, mt2)
    out[O.M2], out[O.M2 + 1], out[O.M2 + 2] = g0, g1, g2
    out[O.INFLOW] = wi
    out[O.THRUST] = thrust
    out[O.NORMAL_Z1] = normal_z1
    out[O.FLAP] = beta
    out[O.TWIST] = tau
    out[O.INFLOW_ITER] = iters
    g0, g1, g2 = _mul(R1, fb0, fb1, fb2)
    out[O.BODY_F], out[O.BODY_F + 1], out[O.BODY_F + 2] = g0, g1, g2
    g0, g1, g2 = _mul(R1, fr0 + ft0, fr1 + ft1, fr2 + ft2)
    out[O.WING_F], out[O.WING_F + 1], out[O.WING_F + 2] = g0, g1, g2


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


def air_velocity(wind) -> np.ndarray:
    """The kernel's air velocity (6,), m/s, from one velocity for both bodies (3,) or one each
    (2, 3) (centerbody, tip), world."""
    w = np.asarray(wind, dtype=np.float64)
    if w.shape == (3,):
        return np.concatenate((w, w))
    if w.shape in ((2, 3), (6,)):
        return np.ascontiguousarray(w.reshape(6))
    raise ValueError(f"wind: expected (3,) or (2, 3) m/s, got shape {w.shape}")


def evaluate(p: Params, x1, R1, v1, w1, x2, R2, v2, w2, wind=(0.0, 0.0, 0.0)) -> AeroLoads:
    """Convenience wrapper of :func:`aero_loads` for one state (slow path: packs every call);
    wind : (3,) for both bodies or (2, 3), m/s (see :func:`air_velocity`)."""
    vec, table = pack(p)
    wind = air_velocity(wind)
    out = np.zeros(O_SIZE)
    f = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
    aero_loads(vec, table, f(x1), f(R1), f(v1), f(w1), f(x2), f(R2), f(v2), f(w2), f(wind), math.nan, out)
    return AeroLoads(out[0:3].copy(), out[3:6].copy(), out[6:9].copy(), out[9:12].copy(),
                     float(out[O.INFLOW]), float(out[O.THRUST]), float(out[O.FLAP]),
                     float(out[O.TWIST]), float(out[O.ALPHA_TIP]), float(out[O.ALPHA_ROOT]))
