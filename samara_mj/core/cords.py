"""The four elastic cords: tension only, linear above their rest length (SI).

Used by the paper's iteration; the MuJoCo model carries the same cords as spatial tendons with a
dead band, and a test checks that both give the same forces for the same state.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from . import geometry
from .geometry import CORD_ROOT, CORD_TIP
from .mat3 import mv_parts
from .params import Params


def pack(p: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Root sites (2, 3) in the centerbody frame, tip sites (2, 3) in the tip frame, rest lengths (4,)."""
    return geometry.root_sites(p), geometry.tip_sites(p), geometry.cord_rest_lengths(p)


@numba.njit(cache=True, error_model="numpy")
def cord_loads(root_sites, tip_sites, rest, stiffness, x1, R1, x2, R2, out, tensions):
    """Cord forces on both bodies.

    root_sites : (2, 3) LE and TE of the root chord, centerbody frame, m.
    tip_sites : (2, 3) LE and TE ends of the tip rod, tip frame, m.
    rest : (4,) unstretched lengths, m; stiffness : N/m, each cord.
    x1, R1, x2, R2 : positions (world, m) and orientations (3, 3) of the two c.m. frames
        (arrays, or tuples: a vector's components, a rotation's rows).
    out : (12,) written with F1, M1, F2, M2 (world; moments about each c.m.), N and N m.
    tensions : (4,) written with each cord's tension, N (zero when slack).
    Cord order and ends as geometry.CORDS (CORD_ROOT, CORD_TIP: site indices, 0 = LE, 1 = TE).
    """
    out[:] = 0.0
    for i in range(4):  # by components: no allocation (the residual's inner loop)
        a, b = CORD_ROOT[i], CORD_TIP[i]
        ra0, ra1, ra2 = mv_parts(R1, root_sites[a, 0], root_sites[a, 1], root_sites[a, 2])
        rb0, rb1, rb2 = mv_parts(R2, tip_sites[b, 0], tip_sites[b, 1], tip_sites[b, 2])
        d0 = (x2[0] + rb0) - (x1[0] + ra0)
        d1 = (x2[1] + rb1) - (x1[1] + ra1)
        d2 = (x2[2] + rb2) - (x1[2] + ra2)
        length = math.sqrt(d0 ** 2 + d1 ** 2 + d2 ** 2)
        stretch = length - rest[i]
        t = stiffness * stretch if stretch > 0.0 else 0.0
        tensions[i] = t
        if t == 0.0:
            continue
        s = t / length
        f0, f1, f2 = s * d0, s * d1, s * d2  # pulls the root toward the tip
        out[0] += f0
        out[1] += f1
        out[2] += f2
        out[3] += ra1 * f2 - ra2 * f1
        out[4] += ra2 * f0 - ra0 * f2
        out[5] += ra0 * f1 - ra1 * f0
        out[6] -= f0
        out[7] -= f1
        out[8] -= f2
        out[9] -= rb1 * f2 - rb2 * f1
        out[10] -= rb2 * f0 - rb0 * f2
        out[11] -= rb0 * f1 - rb1 * f0
