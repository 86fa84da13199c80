"""Kinematics of steady lunar rotation from the paper's 11 unknowns (SI, radians).

q = (omega_x1, omega_y1, omega_z1, Zdot_1, x_1t, y_1t, z_1t, psi_2, theta_2, dX, dY): the
centerbody's body-frame angular velocity (rad/s), its vertical velocity (m/s, negative in
descent), the tip c.m. in the centerbody frame (m), the z-x-z Euler angles of the tip rod relative
to the centerbody (rad; the rod's roll phi_2 is extraneous and set to zero), and the horizontal
offset of the centre of rotation from the system c.m. (m, world). The instant is taken with
psi_1 = 0 and the centerbody c.m. at the origin; the problem does not depend on either.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from . import geometry
from .mat3 import mv_parts
from .params import Params

Q_NAMES = (
    "omega_x1", "omega_y1", "omega_z1", "z_dot_1", "x_1t", "y_1t", "z_1t",
    "psi_2", "theta_2", "delta_x", "delta_y",
)
Q_UNITS = ("rad/s", "rad/s", "rad/s", "m/s", "m", "m", "m", "rad", "rad", "m", "m")


@numba.njit(cache=True, error_model="numpy", inline="always")
def rot_zxz_rows(psi, theta, phi):
    """Rz(psi) Rx(theta) Rz(phi) as its rows (three 3-tuples), angles in rad."""
    cs, ss = math.cos(psi), math.sin(psi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(phi), math.sin(phi)
    return ((cs * cp - ss * ct * sp, -cs * sp - ss * ct * cp, ss * st),
            (ss * cp + cs * ct * sp, -ss * sp + cs * ct * cp, -cs * st),
            (st * sp, st * cp, ct))


@numba.njit(cache=True, error_model="numpy")
def rot_zxz(psi, theta, phi):
    """Rotation matrix (3, 3) Rz(psi) Rx(theta) Rz(phi), angles in rad."""
    return np.array(rot_zxz_rows(psi, theta, phi))


@numba.njit(cache=True, error_model="numpy")
def body_euler(omega_body):
    """(phi_1, theta_1, psi_1-dot) of lunar rotation from the body angular velocity, Eqs. 12-14."""
    wx, wy, wz = omega_body[0], omega_body[1], omega_body[2]
    wh = math.sqrt(wx * wx + wy * wy)
    phi = math.atan2(wx, wy) if wh > 0.0 else 0.0
    theta = math.atan(wh / wz) if wz != 0.0 else 0.5 * math.pi
    spin = wz / math.cos(theta)
    return phi, theta, spin


@numba.njit(cache=True, error_model="numpy")
def lunar_state(q, m1, m2):
    """The two bodies' state and required accelerations for the unknowns q (11,).

    Returns x1, R1, v1, w1, x2, R2, v2, w2, a1, a2 (world; R the body axes as columns; w the
    angular velocities in world axes; a the centripetal accelerations of both c.m.) and the spin
    rate psi_1-dot (rad/s).
    """
    x1, v1, w1, x2, v2, w2, a1, a2, R1, R2, spin = lunar_state_parts(q, m1, m2)
    return (np.array(x1), np.array(R1), np.array(v1), np.array(w1), np.array(x2), np.array(R2),
            np.array(v2), np.array(w2), np.array(a1), np.array(a2), spin)


@numba.njit(cache=True, error_model="numpy", inline="always")
def lunar_state_parts(q, m1, m2):
    """:func:`lunar_state` as values (the residual's inner loop: no array, no allocation):
    (x1, v1, w1, x2, v2, w2, a1, a2, R1, R2, spin), the vectors 3-tuples and the rotations their
    rows (three 3-tuples), the spin rate in rad/s."""
    phi, theta, spin = body_euler((q[0], q[1], q[2]))
    R1 = rot_zxz_rows(0.0, theta, phi)
    x1 = (0.0, 0.0, 0.0)
    x2 = mv_parts(R1, q[4], q[5], q[6])
    rod = rot_zxz_rows(q[7], q[8], 0.0)  # the rod relative to the centerbody, then R1 times it
    c0 = mv_parts(R1, rod[0][0], rod[1][0], rod[2][0])
    c1 = mv_parts(R1, rod[0][1], rod[1][1], rod[2][1])
    c2 = mv_parts(R1, rod[0][2], rod[1][2], rod[2][2])
    R2 = ((c0[0], c1[0], c2[0]), (c0[1], c1[1], c2[1]), (c0[2], c1[2], c2[2]))
    f = m2 / (m1 + m2)
    cr0 = f * x2[0] + q[9]
    cr1 = f * x2[1] + q[10]
    r10, r11 = x1[0] - cr0, x1[1] - cr1
    r20, r21 = x2[0] - cr0, x2[1] - cr1
    v1 = (-spin * r11, spin * r10, q[3])
    v2 = (-spin * r21, spin * r20, q[3])
    w1 = (0.0, 0.0, spin)
    w2 = (0.0, 0.0, spin)
    a1 = (-spin * spin * r10, -spin * spin * r11, 0.0)
    a2 = (-spin * spin * r20, -spin * spin * r21, 0.0)
    return x1, v1, w1, x2, v2, w2, a1, a2, R1, R2, spin


def spin_of(q: np.ndarray) -> float:
    """Spin rate psi_1-dot (rad/s) of unknowns q (11,)."""
    return float(body_euler(np.ascontiguousarray(q[0:3], dtype=float))[2])


def with_spin(q: np.ndarray, spin: float) -> np.ndarray:
    """q (11,) with the angular velocity rescaled to the spin rate `spin` (rad/s), cone and phi
    kept."""
    out = np.array(q, dtype=float)
    out[0:3] *= spin / spin_of(q)
    return out


def first_guess_rates(p: Params) -> tuple[float, float]:
    """(spin rad/s, sink m/s) to start from: an actuator disc of thrust coefficient 0.35 on the
    descent speed, and a tip-speed ratio of 1.6 (typical of the Table-1 solutions)."""
    area = math.pi * p.rotor_radius**2
    sink = math.sqrt(2.0 * p.weight / (p.air_density * area * 0.35))
    return 1.6 * sink / p.rotor_radius, sink


#: the standard still-air release: spin and descent speed as fractions of the first guesses
RELEASE_SPIN_FRACTION, RELEASE_SINK_FRACTION = 0.4, 0.5


def release_rates(p: Params) -> tuple[float, float]:
    """(spin rad/s, sink m/s) of the standard still-air release of a drop."""
    spin, sink = first_guess_rates(p)
    return RELEASE_SPIN_FRACTION * spin, RELEASE_SINK_FRACTION * sink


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


def adapt_start(q: np.ndarray, old: Params, new: Params) -> np.ndarray:
    """The unknowns q (11,) of a solution for `old` carried over to the geometry of `new`: the
    wing's shape kept, stretched to the new span and root and shifted to the new tip c.g., so
    that the stiff cords do not start far from their length (a warm start for a neighbour)."""
    out = np.array(q, dtype=float)
    d = rot_zxz(q[7], q[8], 0.0)[:, 2]  # rod axis in the centerbody frame
    root_old = np.array([0.0, old.root_y, old.root_z])
    root_new = np.array([0.0, new.root_y, new.root_z])
    rod_mid = q[4:7] + (0.5 - old.tip_cg_fraction) * old.chord * d
    rod_mid = root_new + (rod_mid - root_old) * (new.span / old.span)
    out[4:7] = rod_mid - (0.5 - new.tip_cg_fraction) * new.chord * d
    return out


def descent_speed(p: Params, q: np.ndarray) -> float:
    """V_d = -W0, the axial descent speed of the centerbody relative to still air, m/s."""
    _, R1, v1, *_ = lunar_state(np.ascontiguousarray(q, dtype=float), p.body_mass, p.tip_mass)
    return float(-(R1.T @ v1)[2])
