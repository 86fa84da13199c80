"""The three ways to the steady state side by side, with validation, stability and scan pattern.

1. the paper's iteration on our equations; 2. Newton on MuJoCo's residuals, from its own cold
start; 3. a transient drop in MuJoCo. Then the MuJoCo Newton solution is simulated for 20
revolutions (the drift says whether it is truly steady), its modes are computed,
and the sensor's scan pattern is derived from it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from samara_mj.core import units
from samara_mj.core.lunar import lunar_state
from samara_mj.core.params import Params
from samara_mj.sim.drop import DropOptions, DropResult, run_drop
from samara_mj.steady import SteadyResult, steady_state

QUANTITIES = ("sink_rate", "spin_rate", "cone_angle")


@dataclass(frozen=True)
class ScanPattern:
    """What a sensor designer reads off a lunar rotation (SI).

    advance_per_revolution : descent per revolution of the scan, m. scan_rate : revolutions per
    second, Hz. half_angle : boresight angle from the vertical, rad. radius_at : ((altitude m,
    radius m of the scan circle on the ground), ...). spot_speed_at : ((altitude, m/s), ...).
    """

    advance_per_revolution: float
    scan_rate: float
    half_angle: float
    cant: float
    radius_at: tuple
    spot_speed_at: tuple


#: the altitudes of a scan pattern's circles, m (100, 300 and 1000 ft)
SCAN_ALTITUDES = tuple(float(h) for h in units.ft_to_m((100.0, 300.0, 1000.0)))


def scan_pattern(p: Params, steady, *, cant: float = 0.0,
                 altitudes=SCAN_ALTITUDES) -> ScanPattern:
    """Scan pattern of a steady state for a boresight down the centerbody axis, canted by `cant`
    (rad, about x1 toward +y1); altitudes in m (default SCAN_ALTITUDES)."""
    x1, R1, _, _, x2, *_ = lunar_state(np.ascontiguousarray(steady.q), p.body_mass, p.tip_mass)
    axis = -(math.cos(cant) * R1[:, 2] + math.sin(cant) * R1[:, 1])
    half = math.acos(max(-1.0, min(1.0, -axis[2])))
    cg = (p.tip_mass / p.total_mass) * x2
    centre = cg + np.array([steady.q[9], steady.q[10], 0.0])  # centre of rotation
    hz = units.rad_s_to_hz(steady.spin_rate)
    radii, speeds = [], []
    for h in altitudes:
        ground = x1 + (h / -axis[2]) * axis if axis[2] < 0 else None
        r = math.inf if ground is None else float(np.hypot(*(ground - centre)[0:2]))
        radii.append((h, r))
        speeds.append((h, 2 * math.pi * r * hz))  # a circumference each revolution
    return ScanPattern(steady.sink_rate / hz, hz, half, cant, tuple(radii), tuple(speeds))


def relative_differences(results: dict) -> dict:
    """Relative differences of sink, spin and cone of each method against the paper's."""
    ref = results["paper"]
    out = {}
    for name, r in results.items():
        if name == "paper" or r is None or not r.converged or not ref.converged:
            continue
        out[name] = {q: abs(getattr(r, q) - getattr(ref, q)) / abs(getattr(ref, q)) for q in QUANTITIES}
    return out


def validate_steady(p: Params, steady, *, revolutions: int = 20, tolerance: float = 1e-4) -> dict:
    """Simulate `revolutions` from the steady state: the largest relative drift of the
    revolution means of sink, spin and cone from the steady values, and whether that drift is
    within `tolerance` ("steady") or not ("drifting")."""
    span = (revolutions + 1) * 2 * math.pi / steady.spin_rate  # the first is not whole
    opts = DropOptions(duration=span + 1e-6, min_time=2 * span, window_time=span)
    r = run_drop(p, opts, start_q=steady.q, progress=False)
    drift = {q: 0.0 for q in QUANTITIES}
    for _, sink, spin, cone in r.revolutions:
        for q, v in zip(QUANTITIES, (sink, spin, cone)):
            drift[q] = max(drift[q], abs(v - getattr(steady, q)) / abs(getattr(steady, q)))
    worst = max(drift.values()) if r.revolutions else math.inf
    status = ("steady" if worst <= tolerance else "drifting") if r.status.value in (
        "converged", "not_steady") else r.status.value
    return {"revolutions": len(r.revolutions), "max_rel_drift": drift, "tolerance": tolerance,
            "status": status}


@dataclass(frozen=True)
class Comparison:
    """The three ways to the steady state of one configuration, side by side.

    paper, mujoco : SteadyResults of the two Newton methods (each from its own cold start);
    transient : the DropResult; rel_diff : relative differences of sink, spin and cone of mujoco
    and transient against paper; validation : :func:`validate_steady` of the MuJoCo solution (None
    when it did not converge); scan : its ScanPattern (or None).
    """

    name: str
    paper: SteadyResult
    mujoco: SteadyResult
    transient: DropResult
    rel_diff: dict
    validation: dict | None
    scan: ScanPattern | None

    @property
    def converged(self) -> bool:
        return self.paper.converged and self.mujoco.converged and self.transient.converged

    @property
    def max_rel_diff(self) -> float | None:
        return max((v for d in self.rel_diff.values() for v in d.values()), default=None)


def compare(p: Params, options: DropOptions = DropOptions(), *, recorder=None, progress=None,
            cant: float = 0.0) -> Comparison:
    """Solve `p` by the paper's iteration and by the MuJoCo Newton, drop it, and check the
    MuJoCo solution by simulation; cant : the sensor boresight's cant, rad."""
    paper = steady_state(p, method="paper")
    mujoco_ = steady_state(p, method="mujoco")
    transient = run_drop(p, options, recorder=recorder, progress=progress)
    diffs = relative_differences({"paper": paper, "mujoco": mujoco_, "transient": transient})
    validation = scan = None
    if mujoco_.converged:
        validation = validate_steady(p, mujoco_)
        scan = scan_pattern(p, mujoco_, cant=cant)
    return Comparison(p.name, paper, mujoco_, transient, diffs, validation, scan)


__all__ = ["Comparison", "QUANTITIES", "SCAN_ALTITUDES", "ScanPattern", "compare", "relative_differences",
           "scan_pattern", "validate_steady"]
