"""How much weight a wing can carry at a wanted sink and spin: a bound that no steady state can
exceed (the design's early refusal), and the torque-free maximum that says how far the bound is
from what a lunar rotation could carry.

Both drop the in-flow, which in the windmill state of a descending rotor only slows the air
through the disc, and both take each strip of the wing (span S, chord c, root at y1w, z1w in the
centerbody frame) at the air speed it sees in the rotation: tangential Omega r with
r = cos(theta) (y1w + eta) + sin(theta) z1w at cone theta, axial the sink V. The centerbody adds
its axial drag at V.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from samara_mj.core.params import Params
from samara_mj.core.tables import cylinder_coefficients, samara_section

#: strips of the capacity integrals (the bound converges as 1/n^2: 200 gives 1e-5)
CAPACITY_STRIPS = 200


@dataclass(frozen=True)
class Capacity:
    """Weight a wing can carry at a sink and spin, N.

    total : wing + body. wing : the wing's part. body : the centerbody's axial drag at the sink.
    """

    total: float
    wing: float
    body: float


def _strips(p: Params, span: float, n: int) -> tuple[np.ndarray, float]:
    """Strip centres eta (n,), m from the root, and the strip width, m."""
    d = span / n
    return (np.arange(n) + 0.5) * d, d


def _body_drag(p: Params, sink: float) -> float:
    """The centerbody's axial drag at `sink` (m/s), N."""
    cd_axial, _ = cylinder_coefficients(p.body_height / p.body_diameter)
    return 0.5 * p.air_density * sink**2 * 0.25 * math.pi * p.body_diameter**2 * cd_axial


def lift_capacity(p: Params, sink: float, spin: float, span: float, *,
                  n: int = CAPACITY_STRIPS) -> Capacity:
    """An upper bound on the weight a wing of `span` (m) carries at `sink` (m/s) and `spin`
    (rad/s), any cone: every strip at the section's largest force coefficient
    max sqrt(cl^2 + cd^2), in the largest air speed it can see, Omega sqrt((y1w + eta)^2 + z1w^2)
    (the largest over the cone of the strip's distance from the spin axis) with the sink and no
    in-flow; plus the centerbody's axial drag."""
    table, _ = samara_section(p.section_table)
    c_max = float(np.max(np.hypot(table[0], table[1])))
    eta, d = _strips(p, span, n)
    r = np.hypot(p.root_y + eta, p.root_z)
    v2 = (spin * r) ** 2 + sink**2
    wing = float(np.sum(0.5 * p.air_density * v2 * p.chord * c_max * d))
    body = _body_drag(p, sink)
    return Capacity(wing + body, wing, body)


def torque_free_lift(p: Params, sink: float, spin: float, cone: float, span: float, *,
                     n: int = CAPACITY_STRIPS) -> Capacity:
    """The most weight a wing of `span` (m) carries at `sink` (m/s), `spin` (rad/s) and `cone`
    (rad) when each strip's angle of attack is free but the wing's aerodynamic spin torque is
    zero (a lunar rotation needs it), with no in-flow; plus the centerbody's axial drag.

    Strip i at radius r_i sees the wind at phi_i = atan(V / (Omega r_i)) below its plane; at angle
    of attack a it gives the vertical force F_i(a) = q c (cl cos phi + cd sin phi) and the driving
    force T_i(a) = q c (cl sin phi - cd cos phi). The maximum of sum F_i subject to
    sum r_i T_i = 0 over the section table's angles (1 deg) is found from its dual: the smallest
    over lambda of sum_i max_a (F_i + lambda r_i T_i), a convex function of one variable, which
    equals the maximum when strips may share their width between two angles."""
    table, _ = samara_section(p.section_table)
    cl, cd = table[0][None, :], table[1][None, :]
    eta, d = _strips(p, span, n)
    r = math.cos(cone) * (p.root_y + eta) + math.sin(cone) * p.root_z
    ut = spin * r
    phi = np.arctan2(sink, ut)[:, None]
    qcd = (0.5 * p.air_density * (ut**2 + sink**2) * p.chord * d)[:, None]
    lift = qcd * (cl * np.cos(phi) + cd * np.sin(phi))      # (n, angles)
    drive = qcd * (cl * np.sin(phi) - cd * np.cos(phi)) * r[:, None]

    def dual(lam: float) -> float:
        return float(np.sum(np.max(lift + lam * drive, axis=1)))

    # the dual is convex and piecewise linear; its minimum lies where lambda r T ~ F in size
    span_lam = 10.0 / max(float(np.max(r)), 1e-9)
    lo, hi = -span_lam, span_lam
    for _ in range(40):  # widen until the minimum is inside
        sol = optimize.minimize_scalar(dual, bounds=(lo, hi), method="bounded",
                                       options={"xatol": 1e-12 * (hi - lo)})
        if lo + 1e-3 * (hi - lo) < sol.x < hi - 1e-3 * (hi - lo):
            break
        lo, hi = 4.0 * lo, 4.0 * hi
    wing = float(sol.fun)
    body = _body_drag(p, sink)
    return Capacity(wing + body, wing, body)


__all__ = ["CAPACITY_STRIPS", "Capacity", "lift_capacity", "torque_free_lift"]
