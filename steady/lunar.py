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

Q_NAMES = (
    "omega_x1", "omega_y1", "omega_z1", "z_dot_1", "x_1t", "y_1t", "z_1t",
    "psi_2", "theta_2", "delta_x", "delta_y",
)
Q_UNITS = ("rad/s", "rad/s", "rad/s", "m/s", "m", "m", "m", "rad", "rad", "m", "m")


@numba.njit(cache=True)
def rot_zxz(psi, theta, phi):
    """Rotation matrix (3, 3) Rz(psi) Rx(theta) Rz(phi), angles in rad."""
    cs, ss = math.cos(psi), math.sin(psi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(phi), math.sin(phi)
    return np.array([
        [cs * cp - ss * ct * sp, -cs * sp - ss * ct * cp, ss * st],
        [ss * cp + cs * ct * sp, -ss * sp + cs * ct * cp, -cs * st],
        [st * sp, st * cp, ct],
    ])


@numba.njit(cache=True)
def body_euler(omega_body):
    """(phi_1, theta_1, psi_1-dot) of lunar rotation from the body angular velocity, Eqs. 12-14."""
    wx, wy, wz = omega_body[0], omega_body[1], omega_body[2]
    wh = math.sqrt(wx * wx + wy * wy)
    phi = math.atan2(wx, wy) if wh > 0.0 else 0.0
    theta = math.atan(wh / wz) if wz != 0.0 else 0.5 * math.pi
    spin = wz / math.cos(theta)
    return phi, theta, spin


@numba.njit(cache=True)
def lunar_state(q, m1, m2):
    """The two bodies' state and required accelerations for the unknowns q (11,).

    Returns x1, R1, v1, w1, x2, R2, v2, w2, a1, a2 (world; R the body axes as columns; w the
    angular velocities in world axes; a the centripetal accelerations of both c.m.) and the spin
    rate psi_1-dot (rad/s).
    """
    phi, theta, spin = body_euler(q[0:3])
    R1 = rot_zxz(0.0, theta, phi)
    x1 = np.zeros(3)
    rt = np.array([q[4], q[5], q[6]])
    x2 = R1 @ rt
    R2 = R1 @ rot_zxz(q[7], q[8], 0.0)
    cg = (m2 / (m1 + m2)) * x2
    cr = np.array([cg[0] + q[9], cg[1] + q[10], 0.0])
    w = np.array([0.0, 0.0, spin])
    r1 = x1 - cr
    r2 = x2 - cr
    v1 = np.array([-spin * r1[1], spin * r1[0], q[3]])
    v2 = np.array([-spin * r2[1], spin * r2[0], q[3]])
    a1 = np.array([-spin * spin * r1[0], -spin * spin * r1[1], 0.0])
    a2 = np.array([-spin * spin * r2[0], -spin * spin * r2[1], 0.0])
    return x1, R1, v1, w.copy(), x2, R2, v2, w.copy(), a1, a2, spin


def q_from_state(m1: float, m2: float, qpos, qvel) -> np.ndarray:
    """The 11 unknowns of lunar rotation nearest to a MuJoCo state of the two free bodies.

    qpos (14,), qvel (12,) in MuJoCo's free-joint convention (world linear velocity, body
    angular velocity). The heading and the absolute position, on which nothing depends, are
    dropped; the centre of rotation is taken from the centerbody's horizontal velocity.
    """
    from samara_mj.geometry import zxz_of_axis
    from samara_mj.model import matrix_from_quat

    R1, R2 = matrix_from_quat(qpos[3:7]), matrix_from_quat(qpos[10:14])
    wb = np.array(qvel[3:6], dtype=float)
    rt = R1.T @ (np.asarray(qpos[7:10]) - np.asarray(qpos[0:3]))
    psi2, theta2 = zxz_of_axis(R1.T @ R2[:, 2])
    _, _, spin = body_euler(wb)
    psi = math.atan2(R1[0, 2], -R1[1, 2])
    c, s = math.cos(psi), math.sin(psi)
    unturn = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # world -> psi_1 = 0 axes
    v1 = unturn @ np.asarray(qvel[0:3], dtype=float)
    x2 = unturn @ (np.asarray(qpos[7:10]) - np.asarray(qpos[0:3]))
    # v1 = spin Z x (x1 - CR) = spin (CR_y, -CR_x) with x1 at the origin
    cr = np.array([-v1[1] / spin, v1[0] / spin]) if spin != 0 else np.zeros(2)
    cg = (m2 / (m1 + m2)) * x2[0:2]
    return np.array([*wb, v1[2], *rt, psi2, theta2, cr[0] - cg[0], cr[1] - cg[1]])
