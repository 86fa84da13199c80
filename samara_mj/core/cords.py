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
from .mat3 import mv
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
    x1, R1, x2, R2 : positions (world, m) and orientations (3, 3) of the two c.m. frames.
    out : (12,) written with F1, M1, F2, M2 (world; moments about each c.m.), N and N m.
    tensions : (4,) written with each cord's tension, N (zero when slack).
    Cord order and ends as geometry.CORDS (CORD_ROOT, CORD_TIP: site indices, 0 = LE, 1 = TE).
    """
    out[:] = 0.0
    for i in range(4):
        ra = mv(R1, root_sites[CORD_ROOT[i]])
        rb = mv(R2, tip_sites[CORD_TIP[i]])
        dvec = (x2 + rb) - (x1 + ra)
        length = math.sqrt(dvec[0] ** 2 + dvec[1] ** 2 + dvec[2] ** 2)
        stretch = length - rest[i]
        t = stiffness * stretch if stretch > 0.0 else 0.0
        tensions[i] = t
        if t == 0.0:
            continue
        f = (t / length) * dvec  # pulls the root toward the tip
        out[0:3] += f
        out[3] += ra[1] * f[2] - ra[2] * f[1]
        out[4] += ra[2] * f[0] - ra[0] * f[2]
        out[5] += ra[0] * f[1] - ra[1] * f[0]
        out[6:9] -= f
        out[9] -= rb[1] * f[2] - rb[2] * f[1]
        out[10] -= rb[2] * f[0] - rb[0] * f[2]
        out[11] -= rb[0] * f[1] - rb[1] * f[0]
