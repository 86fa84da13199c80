"""The paper's residuals G1..G11 (Eqs. 1-16) from our own Newton-Euler equations of both bodies.

Forces: the aerodynamic kernel of :mod:`samara_mj.core.aero`, the tension-only cords of
:mod:`samara_mj.core.cords`, and gravity. The centerbody's Euler equations (G1-G3), its vertical force
(G4), the tip rod's Euler equations about its two transverse axes (G5, G6; its spin about its own
axis is extraneous), and the horizontal forces against the centripetal accelerations of the
prescribed rotation (G7, G8, G10, G11) with the tip's vertical force (G9). Unlike the printed
Eqs. 7-8 the tip's gyroscopic terms are kept (full Euler equations), so that the same state gives
the same answer as MuJoCo's rigid-body dynamics.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from samara_mj.core import aero, cords, geometry
from samara_mj.core.layout import O, O_SIZE, slots
from samara_mj.core.lunar import lunar_state
from samara_mj.core.params import Params

#: Layout of the packed masses, inertias, gravity and cord stiffness (SI).
S, S_SIZE = slots("S", (("M1", 1), ("M2", 1), ("I1", 3), ("I2", 3), ("G", 1), ("K", 1)))
G_NAMES = ("G1_Mx1", "G2_My1", "G3_Mz1", "G4_FZ1", "G5_Mx2", "G6_My2", "G7_FX2", "G8_FY2",
           "G9_FZ2", "G10_FX1", "G11_FY1")
MOMENT_ROWS = np.array([0, 1, 2, 4, 5])


@numba.njit(cache=True, error_model="numpy")
def paper_residual(q, prm, table, masses, roots, tips, rest, aero_scale, gravity_on, G, aero_out, tensions):
    """Raw residuals G (11,), N and N m, for unknowns q (11,).

    prm, table : the kernel inputs (core.aero.pack); masses : (S_SIZE,) in the layout S; roots,
    tips, rest : the cords (core.cords.pack). aero_out (O_SIZE,) and the cord tensions (4,) are
    written as by-products. aero_scale multiplies the aerodynamic loads (1 for the physics; 0
    switches them off for tests); gravity_on switches gravity.
    """
    m1, m2 = masses[S.M1], masses[S.M2]
    x1, R1, v1, w1, x2, R2, v2, w2, a1, a2, spin = lunar_state(q, m1, m2)
    aero_out[:] = 0.0
    if aero_scale != 0.0:
        aero.aero_loads(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, np.zeros(3), math.nan, aero_out)
        aero_out[O.F1:O.M2 + 3] *= aero_scale
    cl = np.zeros(12)
    cords.cord_loads(roots, tips, rest, masses[S.K], x1, R1, x2, R2, cl, tensions)
    grav = masses[S.G] if gravity_on else 0.0
    F1 = aero_out[O.F1:O.F1 + 3] + cl[0:3]
    M1 = aero_out[O.M1:O.M1 + 3] + cl[3:6]
    F2 = aero_out[O.F2:O.F2 + 3] + cl[6:9]
    M2 = aero_out[O.M2:O.M2 + 3] + cl[9:12]
    F1[2] -= m1 * grav
    F2[2] -= m2 * grav
    # centerbody Euler equations in body axes: 0 = h x w + M (Eqs. 1-3 with h-dot = 0)
    wb1 = R1.T @ w1
    mb1 = R1.T @ M1
    h1 = np.array([masses[S.I1] * wb1[0], masses[S.I1 + 1] * wb1[1], masses[S.I1 + 2] * wb1[2]])
    G[0] = h1[1] * wb1[2] - h1[2] * wb1[1] + mb1[0]
    G[1] = h1[2] * wb1[0] - h1[0] * wb1[2] + mb1[1]
    G[2] = h1[0] * wb1[1] - h1[1] * wb1[0] + mb1[2]
    G[3] = F1[2]
    # tip rod Euler equations about its transverse axes x2, y2
    wb2 = R2.T @ w2
    mb2 = R2.T @ M2
    h2 = np.array([masses[S.I2] * wb2[0], masses[S.I2 + 1] * wb2[1], masses[S.I2 + 2] * wb2[2]])
    G[4] = h2[1] * wb2[2] - h2[2] * wb2[1] + mb2[0]
    G[5] = h2[2] * wb2[0] - h2[0] * wb2[2] + mb2[1]
    G[6] = F2[0] - m2 * a2[0]
    G[7] = F2[1] - m2 * a2[1]
    G[8] = F2[2]
    G[9] = F1[0] - m1 * a1[0]
    G[10] = F1[1] - m1 * a1[1]


@dataclass(frozen=True)
class PaperSystem:
    """Packed inputs of the paper's residual for one configuration (see :func:`build`)."""

    params: Params
    P: np.ndarray
    table: np.ndarray
    masses: np.ndarray
    roots: np.ndarray
    tips: np.ndarray
    rest: np.ndarray
    residual_scale: np.ndarray  # (11,) N or N m per unit of scaled residual

    def raw_residual(self, q, *, aero_scale: float = 1.0, gravity_on: bool = True):
        """(G (11,), aero output (O_SIZE,), tensions (4,)) in SI for unknowns q (11,)."""
        G = np.empty(11)
        out = np.empty(O_SIZE)
        ten = np.empty(4)
        paper_residual(np.ascontiguousarray(q, dtype=float), self.P, self.table, self.masses, self.roots,
                       self.tips, self.rest, float(aero_scale), gravity_on, G, out, ten)
        return G, out, ten

    def residual(self, q, aero_scale: float = 1.0):
        """Scaled residual (11,): forces over the weight, moments over weight x rotor radius."""
        G, _, _ = self.raw_residual(q, aero_scale=aero_scale)
        return G / self.residual_scale


def build(p: Params) -> PaperSystem:
    """Pack a configuration for the paper's residual."""
    P, table = aero.pack(p)
    roots, tips, rest = cords.pack(p)
    masses = np.zeros(S_SIZE)
    masses[S.M1], masses[S.M2] = p.body_mass, p.tip_mass
    masses[S.I1:S.I1 + 3] = geometry.body_inertia(p)
    masses[S.I2:S.I2 + 3] = geometry.tip_mass_inertia(p)
    masses[S.G] = p.gravity
    masses[S.K] = p.cord_stiffness
    scale = np.full(11, p.weight)
    scale[MOMENT_ROWS] = p.weight * p.rotor_radius
    return PaperSystem(p, P, table, masses, roots, tips, rest, scale)
