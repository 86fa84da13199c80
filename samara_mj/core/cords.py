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


@numba.njit(cache=True, error_model="numpy", inline="always")
def _span(root_sites, tip_sites, x1, R1, x2, R2, i):
    """Cord i from its root to its tip attachment: (the span (3-tuple, world, m), the root's and
    the tip's attachment from their c.m. (world, m))."""
    a, b = CORD_ROOT[i], CORD_TIP[i]
    ra = mv_parts(R1, root_sites[a, 0], root_sites[a, 1], root_sites[a, 2])
    rb = mv_parts(R2, tip_sites[b, 0], tip_sites[b, 1], tip_sites[b, 2])
    d = ((x2[0] + rb[0]) - (x1[0] + ra[0]), (x2[1] + rb[1]) - (x1[1] + ra[1]),
         (x2[2] + rb[2]) - (x1[2] + ra[2]))
    return d, ra, rb


@numba.njit(cache=True, error_model="numpy", inline="always")
def _pull(root_sites, tip_sites, rest, stiffness, x1, R1, x2, R2, i):
    """Cord i of :func:`cord_loads_parts`: (its tension N, its force on the root (3-tuple, world,
    N; 0 when slack), and the root's and the tip's attachment from their c.m. (world, m))."""
    (d0, d1, d2), ra, rb = _span(root_sites, tip_sites, x1, R1, x2, R2, i)
    length = math.sqrt(d0 ** 2 + d1 ** 2 + d2 ** 2)
    stretch = length - rest[i]
    t = stiffness * stretch if stretch > 0.0 else 0.0
    s = t / length if t != 0.0 else 0.0
    return t, (s * d0, s * d1, s * d2), ra, rb  # the force pulls the root toward the tip


@numba.njit(cache=True, error_model="numpy", inline="always")
def _add_pull(acc, t, f, ra, rb):
    """The loads acc (12-tuple: F1, M1, F2, M2) with one cord's pull added (none when slack)."""
    if t == 0.0:
        return acc
    f0, f1, f2 = f
    return (acc[0] + f0, acc[1] + f1, acc[2] + f2,
            acc[3] + (ra[1] * f2 - ra[2] * f1), acc[4] + (ra[2] * f0 - ra[0] * f2),
            acc[5] + (ra[0] * f1 - ra[1] * f0),
            acc[6] - f0, acc[7] - f1, acc[8] - f2,
            acc[9] - (rb[1] * f2 - rb[2] * f1), acc[10] - (rb[2] * f0 - rb[0] * f2),
            acc[11] - (rb[0] * f1 - rb[1] * f0))


@numba.njit(cache=True, error_model="numpy")
def least_stretch(root_sites, tip_sites, rest, x1, R1, x2, R2):
    """The least relative stretch, (length - rest) / rest, of the four cords: negative where one
    is slack, and then how deep the slackest is (the arguments as :func:`cord_loads_parts`')."""
    least = math.inf
    for i in range(4):
        (d0, d1, d2), _, _ = _span(root_sites, tip_sites, x1, R1, x2, R2, i)
        least = min(least, (math.sqrt(d0 ** 2 + d1 ** 2 + d2 ** 2) - rest[i]) / rest[i])
    return least


@numba.njit(cache=True, error_model="numpy", inline="always")
def cord_loads_parts(root_sites, tip_sites, rest, stiffness, x1, R1, x2, R2):
    """:func:`cord_loads` as values (the residual's inner loop: no array): (F1, M1, F2, M2 as a
    12-tuple, the four tensions as a 4-tuple)."""
    t0, f, ra, rb = _pull(root_sites, tip_sites, rest, stiffness, x1, R1, x2, R2, 0)
    acc = _add_pull((0.0,) * 12, t0, f, ra, rb)
    t1, f, ra, rb = _pull(root_sites, tip_sites, rest, stiffness, x1, R1, x2, R2, 1)
    acc = _add_pull(acc, t1, f, ra, rb)
    t2, f, ra, rb = _pull(root_sites, tip_sites, rest, stiffness, x1, R1, x2, R2, 2)
    acc = _add_pull(acc, t2, f, ra, rb)
    t3, f, ra, rb = _pull(root_sites, tip_sites, rest, stiffness, x1, R1, x2, R2, 3)
    acc = _add_pull(acc, t3, f, ra, rb)
    return acc, (t0, t1, t2, t3)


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
    loads, pulls = cord_loads_parts(root_sites, tip_sites, rest, stiffness, x1, R1, x2, R2)
    for k in range(12):
        out[k] = loads[k]
    for i in range(4):
        tensions[i] = pulls[i]
