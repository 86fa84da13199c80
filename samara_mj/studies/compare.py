"""The three ways to the steady state side by side, with validation, stability and scan pattern.

1. the paper's iteration on our equations; 2. Newton on MuJoCo's residuals, from its own cold
start; 3. a transient drop in MuJoCo. Then the MuJoCo Newton solution is simulated for 20
revolutions (the drift says whether it is truly steady), its Floquet multipliers are computed,
and the sensor's scan pattern is derived from it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import units
from .params import Params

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


def scan_pattern(p: Params, steady, *, cant: float = 0.0,
                 altitudes=(30.48, 91.44, 304.8)) -> ScanPattern:
    """Scan pattern of a steady state for a boresight down the centerbody axis, canted by `cant`
    (rad, about x1 toward +y1); altitudes in m (default 100, 300, 1000 ft)."""
    from .steady.lunar import lunar_state

    x1, R1, _, _, x2, *_ = lunar_state(np.ascontiguousarray(steady.q), p.body_mass, p.tip_mass)
    axis = -(math.cos(cant) * R1[:, 2] + math.sin(cant) * R1[:, 1])
    half = math.acos(max(-1.0, min(1.0, -axis[2])))
    cg = (p.tip_mass / p.total_mass) * x2
    centre = cg + np.array([steady.q[9], steady.q[10], 0.0])  # centre of rotation
    hz = steady.spin_rate / (2 * math.pi)
    radii, speeds = [], []
    for h in altitudes:
        ground = x1 + (h / -axis[2]) * axis if axis[2] < 0 else None
        r = math.inf if ground is None else float(np.hypot(*(ground - centre)[0:2]))
        radii.append((h, r))
        speeds.append((h, 2 * math.pi * r * hz))
    return ScanPattern(steady.sink_rate / hz, hz, half, cant, tuple(radii), tuple(speeds))


def _finite(x: float) -> float | None:
    """x, or None where it is not finite (a boresight that never meets the ground)."""
    return float(x) if math.isfinite(x) else None


def scan_dict(s: ScanPattern) -> dict:
    return {
        "advance_per_revolution_ft": _finite(units.m_to_ft(s.advance_per_revolution)),
        "scan_rate_hz": _finite(s.scan_rate),
        "half_angle_deg": _finite(units.rad_to_deg(s.half_angle)),
        "cant_deg": _finite(units.rad_to_deg(s.cant)),
        "radius_ft_at_altitude_ft": {f"{units.m_to_ft(h):.0f}": _finite(units.m_to_ft(r))
                                     for h, r in s.radius_at},
        "spot_speed_ft_s_at_altitude_ft": {f"{units.m_to_ft(h):.0f}": _finite(units.m_to_ft(v))
                                           for h, v in s.spot_speed_at},
    }


def stability_dict(st) -> dict:
    modes = []
    for m in st.modes:
        modes.append({
            "label": m.label,
            "multiplier_abs": abs(m.multiplier),
            "multiplier_arg_rad": math.atan2(m.multiplier.imag, m.multiplier.real),
            "decay_rate_1_s": m.decay_rate,
            "decay_time_s": m.decay_time if math.isfinite(m.decay_time) else None,
            "frequency_hz": m.frequency,
            "period_s": m.period if math.isfinite(m.period) else None,
        })
    return {"stable": st.stable, "message": st.message, "revolution_period_s": st.revolution_period,
            "least_damped": modes[0], "modes": modes}


def relative_differences(results: dict) -> dict:
    """Relative differences of sink, spin and cone of each method against the paper's."""
    ref = results["paper"]
    out = {}
    for name, r in results.items():
        if name == "paper" or r is None or not r.converged or not ref.converged:
            continue
        out[name] = {q: abs(getattr(r, q) - getattr(ref, q)) / abs(getattr(ref, q)) for q in QUANTITIES}
    return out


def validate_steady(p: Params, steady, *, revolutions: int = 20) -> dict:
    """Simulate `revolutions` from the steady state: the largest relative drift of the
    revolution means of sink, spin and cone from the steady values."""
    from .sim.drop import DropOptions, run_drop

    span = (revolutions + 1) * 2 * math.pi / steady.spin_rate  # the first is not whole
    opts = DropOptions(duration=span + 1e-6, min_time=2 * span, window_time=span)
    r = run_drop(p, opts, start_q=steady.q, progress=False)
    drift = {q: 0.0 for q in QUANTITIES}
    for _, sink, spin, cone in r.revolutions:
        for q, v in zip(QUANTITIES, (sink, spin, cone)):
            drift[q] = max(drift[q], abs(v - getattr(steady, q)) / abs(getattr(steady, q)))
    return {"revolutions": len(r.revolutions), "max_rel_drift": drift, "status": r.status}
