"""Geometry of the two bodies and the four cords (SI, radians).

Frames (docs/design.md):

* centerbody (x1, y1, z1) at its c.m.: z1 along the cylinder axis toward the top face that carries
  the wing root, y1 along the unflapped span, x1 along the chord. The sharp leading edge is at
  -x1, so the wing advances toward -x1 and spins positively about z1.
* tip rod (x2, y2, z2) at its c.m.: z2 along the rod from the leading-edge end to the trailing-edge
  end. In the unloaded wing x2 = y1 (span), y2 = z1, z2 = x1; that is the z-x-z Euler triple
  (psi2, theta2, phi2) = (pi/2, pi/2, 0) relative to the centerbody.

The root chord lies on the top face (z = root_z) at y = root_y, centred on the y1 axis. The cords
join the root leading edge (LE) and trailing edge (TE) to the ends of the tip rod.
"""
from __future__ import annotations

import math

import numpy as np

from .params import Params

#: The four cords as (name, index of the root site, index of the tip site); sites: 0 = LE, 1 = TE.
CORDS = (
    ("leading_edge", 0, 0),
    ("trailing_edge", 1, 1),
    ("diagonal_le_te", 0, 1),
    ("diagonal_te_le", 1, 0),
)
CORD_NAMES = tuple(c[0] for c in CORDS)
CORD_ROOT = np.array([c[1] for c in CORDS], dtype=np.int64)
CORD_TIP = np.array([c[2] for c in CORDS], dtype=np.int64)


def rot_x(a: float) -> np.ndarray:
    """Rotation matrix (3, 3) about x by a (rad)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation matrix (3, 3) about z by a (rad)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_zxz(psi: float, theta: float, phi: float) -> np.ndarray:
    """Rotation matrix (3, 3) of the paper's z-x-z Euler angles (Fig. 2), rad.

    Columns are the rotated frame's axes in the reference frame: R = Rz(psi) Rx(theta) Rz(phi).
    """
    return rot_z(psi) @ rot_x(theta) @ rot_z(phi)


def zxz_of_axis(axis: np.ndarray) -> tuple[float, float]:
    """(psi, theta), rad, of the z-x-z triple whose third axis is the unit vector `axis` (3,)."""
    a0, a1, a2 = (float(v) for v in axis)
    norm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    # numpy's arccos and arctan2, as elsewhere in the package (math's can differ in the last bit)
    theta = float(np.arccos(min(max(a2 / norm, -1.0), 1.0)))
    # third column of Rz(psi) Rx(theta) is (sin psi sin theta, -cos psi sin theta, cos theta)
    psi = float(np.arctan2(a0 / norm, -(a1 / norm)))
    return psi, theta


def root_sites(p: Params) -> np.ndarray:
    """Root LE and TE in the centerbody frame, shape (2, 3), m."""
    half = 0.5 * p.chord
    return np.array([[-half, p.root_y, p.root_z], [half, p.root_y, p.root_z]])


def tip_sites(p: Params) -> np.ndarray:
    """Tip-rod LE and TE ends in the tip frame (along z2), shape (2, 3), m."""
    return np.array(
        [[0.0, 0.0, -p.tip_cg_fraction * p.chord], [0.0, 0.0, (1.0 - p.tip_cg_fraction) * p.chord]]
    )


def cord_rest_lengths(p: Params) -> np.ndarray:
    """Unstretched cord lengths (4,), m: the unloaded rectangular wing."""
    diag = float(np.hypot(p.span, p.chord))
    return np.array([p.span, p.span, diag, diag])


def unloaded_tip_pose(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Tip c.m. position (3,) and orientation (3, 3) in the centerbody frame for the flat wing."""
    pos = np.array([-0.5 * p.chord + p.tip_cg_fraction * p.chord, p.root_y + p.span, p.root_z])
    rot = euler_zxz(0.5 * np.pi, 0.5 * np.pi, 0.0)
    return pos, rot


def tip_pose_from_flap_twist(p: Params, flap: float, twist: float) -> tuple[np.ndarray, np.ndarray]:
    """Tip c.m. position (3,) and orientation (3, 3) in the centerbody frame, cords at rest length.

    flap : beta, rad, the span line raised from the x1-y1 plane about the root.
    twist : tau, rad, the tip rod pitched leading edge up about the span line.
    The rod centre sits one span out along the flapped span line; this is a start for the solvers,
    not an equilibrium.
    """
    # by components: the branch search builds 24 of these starts each cold solve
    cf, sf = math.cos(flap), math.sin(flap)
    ct, st = math.cos(twist), math.sin(twist)
    # x2 = e_span (0, cf, sf); z2 = chord_dir = ct e_x - st (0, -sf, cf); y2 = z2 x x2
    z0, z1, z2 = ct, st * sf, -st * cf
    off = (p.tip_cg_fraction - 0.5) * p.chord
    pos = np.array([off * z0, p.root_y + p.span * cf + off * z1,
                    p.root_z + p.span * sf + off * z2])
    rot = np.array([[0.0, z1 * sf - z2 * cf, z0],
                    [cf, z2 * 0.0 - z0 * sf, z1],
                    [sf, z0 * cf - z1 * 0.0, z2]])
    return pos, rot


def tip_mass_inertia(p: Params) -> np.ndarray:
    """Principal inertia of the tip rod (Ix2, Iy2, Iz2), kg m^2; z2 is the rod axis."""
    return np.array([p.tip_inertia_transverse, p.tip_inertia_transverse, p.tip_inertia_axial])


def body_inertia(p: Params) -> np.ndarray:
    """Principal inertia of the centerbody (Ix1, Iy1, Iz1), kg m^2."""
    return np.array([p.body_inertia_xy, p.body_inertia_xy, p.body_inertia_z])
