"""The paper's residuals G1..G11 (Eqs. 1-16) from our own Newton-Euler equations of both bodies.

Forces: the aerodynamic kernel of :mod:`samara_mj.core.aero`, the tension-only cords of
:mod:`samara_mj.core.cords`, and gravity. The centerbody's Euler equations (G1-G3), its vertical force
(G4), the tip rod's Euler equations about its two transverse axes (G5, G6; its spin about its own
axis is extraneous), and the horizontal forces against the centripetal accelerations of the
prescribed rotation (G7, G8, G10, G11) with the tip's vertical force (G9). Unlike the printed
Eqs. 7-8 the tip's gyroscopic terms are kept (full Euler equations), so that the same state gives
the same answer as MuJoCo's rigid-body dynamics.

The compiled kernels take one configuration as one value, :class:`Packed` (a NamedTuple numba
reads as a tuple of arrays), and a per-thread memory (:func:`new_memory`).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from samara_mj.core import aero, cords, geometry
from samara_mj.core.layout import O, O_SIZE, P, slots
from samara_mj.core.lunar import lunar_state_parts
from samara_mj.core.mat3 import mtv_parts
from samara_mj.core.params import Params

#: Layout of the packed masses, inertias, gravity and cord stiffness (SI).
S, S_SIZE = slots("S", (("M1", 1), ("M2", 1), ("I1", 3), ("I2", 3), ("G", 1), ("K", 1)))
G_NAMES = ("G1_Mx1", "G2_My1", "G3_Mz1", "G4_FZ1", "G5_Mx2", "G6_My2", "G7_FX2", "G8_FY2",
           "G9_FZ2", "G10_FX1", "G11_FY1")
MOMENT_ROWS = np.array([0, 1, 2, 4, 5])


class Packed(NamedTuple):
    """One configuration as the compiled residual reads it (SI), built by :func:`pack`.

    prm, table : the aerodynamic kernel's inputs (core.aero.pack); masses : (S_SIZE,) in the
    layout S; roots, tips (4, 3), rest (4,) : the cords (core.cords.pack); scale : (11,) N or
    N m per unit of scaled residual (forces over the weight, moments over weight x rotor radius).
    """

    prm: np.ndarray
    table: np.ndarray
    masses: np.ndarray
    roots: np.ndarray
    tips: np.ndarray
    rest: np.ndarray
    scale: np.ndarray


#: A residual's memory, (aero.SCRATCH_ROWS + 1, strips): the kernel's scratch in its first rows
#: and, at INFLOW, the in-flow (m/s) its next evaluation starts from (NaN: none). One per thread
#: of a search: the scratch costs no allocation per evaluation, and the strips of the last
#: evaluation anchor the next one's flow angles (no atan2 where a strip turned little, exact to
#: round-off; core.aero.aero_loads_into). See :func:`new_memory`.
INFLOW = (aero.SCRATCH_ROWS, 0)


def new_memory(p: Params) -> np.ndarray:
    """A fresh residual memory for `p`: no in-flow yet."""
    memory = np.zeros((aero.SCRATCH_ROWS + 1, p.strips))
    memory[INFLOW] = math.nan
    return memory


@numba.njit(cache=True, error_model="numpy", inline="always")
def _residual_parts(q, packed, aero_scale, gravity_on, w_guess, aero_out, scratch, anchored):
    """:func:`paper_residual` as values: (G, the cords' tensions) as an 11-tuple and a 4-tuple;
    aero_out (O_SIZE,) written; scratch and anchored the kernel's (core.aero.aero_loads_into)."""
    prm, table, masses = packed.prm, packed.table, packed.masses
    m1, m2 = masses[S.M1], masses[S.M2]
    # the states' vectors and rotations, and the cords' loads, are values (tuples), not arrays:
    # no allocation, and no views whose references the kernel's calls would count (each cost
    # about as much as an allocation, a fiftieth of a residual)
    x1, v1, w1, x2, v2, w2, a1, a2, R1, R2, _ = lunar_state_parts(q, m1, m2)
    aero_out[:] = 0.0
    if aero_scale != 0.0:
        aero.aero_loads_into(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, (0.0,) * 6, w_guess,
                             aero_out, scratch, anchored)
        aero_out[O.F1:O.M2 + 3] *= aero_scale
    cl, tensions = cords.cord_loads_parts(packed.roots, packed.tips, packed.rest,
                                            masses[S.K], x1, R1, x2, R2)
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
    # tip rod Euler equations about its transverse axes x2, y2
    wb20, wb21, wb22 = mtv_parts(R2, w2[0], w2[1], w2[2])
    mb20, mb21, _ = mtv_parts(R2, M20, M21, M22)
    h20, h21, h22 = masses[S.I2] * wb20, masses[S.I2 + 1] * wb21, masses[S.I2 + 2] * wb22
    G = (h11 * wb12 - h12 * wb11 + mb10,
         h12 * wb10 - h10 * wb12 + mb11,
         h10 * wb11 - h11 * wb10 + mb12,
         F12,
         h21 * wb22 - h22 * wb21 + mb20,
         h22 * wb20 - h20 * wb22 + mb21,
         F20 - m2 * a2[0],
         F21 - m2 * a2[1],
         F22,
         F10 - m1 * a1[0],
         F11 - m1 * a1[1])
    return G, tensions


@numba.njit(cache=True, nogil=True, error_model="numpy")
def paper_residual(q, packed, aero_scale, gravity_on, w_guess, G, aero_out, tensions):
    """Raw residuals G (11,), N and N m, for unknowns q (11,) of the configuration `packed`
    (:class:`Packed`; its scale is not used). aero_out (O_SIZE,) and the cord tensions (4,) are
    written as by-products. aero_scale multiplies the aerodynamic loads (1 for the physics; 0
    switches them off for tests); gravity_on switches gravity; w_guess : the in-flow to start its
    solve from (m/s; NaN: none), the same root to solver tolerance either way.
    """
    g, pulls = _residual_parts(q, packed, aero_scale, gravity_on, w_guess, aero_out,
                               np.empty((aero.SCRATCH_ROWS, int(packed.prm[P.STRIPS]))), False)
    for i in range(11):
        G[i] = g[i]
    for i in range(4):
        tensions[i] = pulls[i]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def scaled_residual_into(q, packed, memory, aero_scale, out, scaled):
    """:func:`scaled_residual` written into scaled (11,), with out (O_SIZE,) the kernel's
    output row: the solvers' loops keep both, instead of two allocations an evaluation."""
    g, _ = _residual_parts(q, packed, aero_scale, True, memory[INFLOW], out, memory, True)
    if math.isfinite(out[O.INFLOW]):
        memory[INFLOW] = out[O.INFLOW]
    for i in range(11):
        scaled[i] = g[i] / packed.scale[i]
    return scaled


@numba.njit(cache=True, nogil=True, error_model="numpy")
def scaled_residual(q, packed, memory, aero_scale):
    """The scaled residual G / scale (11,) for unknowns q (11,); memory (:func:`new_memory`)
    holds the in-flow the solve starts from, updated to this state's (the next state is usually
    a neighbour), and is the kernel's scratch."""
    return scaled_residual_into(q, packed, memory, aero_scale, np.empty(O_SIZE), np.empty(11))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def fd_jacobian(q, steps, cols, central, packed, memory, aero_scale):
    """Finite-difference Jacobian (11, len(cols)) of the scaled residual at q, by columns `cols`
    with steps `steps` (per unknown), central or forward; every perturbed state starts its
    in-flow from the base state's, so the columns do not depend on their order."""
    out = np.empty(O_SIZE)
    base = np.empty(11)
    fp = np.empty(11)
    fm = np.empty(11)
    scaled_residual_into(q, packed, memory, aero_scale, out, base)
    w0 = memory[INFLOW]
    J = np.empty((11, cols.size))
    x = q.copy()
    for j in range(cols.size):
        c = cols[j]
        h = steps[c]
        x[c] = q[c] + h
        memory[INFLOW] = w0
        scaled_residual_into(x, packed, memory, aero_scale, out, fp)
        if central:
            x[c] = q[c] - h
            memory[INFLOW] = w0
            scaled_residual_into(x, packed, memory, aero_scale, out, fm)
            for i in range(11):
                J[i, j] = (fp[i] - fm[i]) / (2.0 * h)
        else:
            for i in range(11):
                J[i, j] = (fp[i] - base[i]) / h
        x[c] = q[c]
    memory[INFLOW] = w0
    return J


def pack_bodies(p: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The two bodies and their cords as the residual takes them: masses (S_SIZE,) (masses,
    inertias, gravity, cord stiffness), root sites, tip sites, rest lengths (:func:`cords.pack`)."""
    roots, tips, rest = cords.pack(p)
    masses = np.zeros(S_SIZE)
    masses[S.M1], masses[S.M2] = p.body_mass, p.tip_mass
    masses[S.I1:S.I1 + 3] = geometry.body_inertia(p)
    masses[S.I2:S.I2 + 3] = geometry.tip_mass_inertia(p)
    masses[S.G] = p.gravity
    masses[S.K] = p.cord_stiffness
    return masses, roots, tips, rest


def pack(p: Params) -> Packed:
    """The configuration `p` as the compiled residual reads it."""
    prm, table = aero.pack(p)
    masses, roots, tips, rest = pack_bodies(p)
    scale = np.full(11, p.weight)
    scale[MOMENT_ROWS] = p.weight * p.rotor_radius
    return Packed(prm, table, masses, roots, tips, rest, scale)


__all__ = ["G_NAMES", "INFLOW", "MOMENT_ROWS", "Packed", "S", "S_SIZE", "fd_jacobian", "new_memory",
           "pack", "pack_bodies", "paper_residual", "scaled_residual", "scaled_residual_into"]
