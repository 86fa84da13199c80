"""Results in the user's units (the paper's): JSON-ready dicts and readable tables.

The one place where results leave SI; conversions come from :mod:`samara_mj.units`.
"""
from __future__ import annotations

import math
from typing import Any

from . import units
from .geometry import CORD_NAMES

_Q_KEYS = (
    ("omega_x1_rad_s", 1.0), ("omega_y1_rad_s", 1.0), ("omega_z1_rad_s", 1.0),
    ("z_dot_1_ft_s", 1.0 / units.FOOT), ("x_1t_in", 1.0 / units.INCH), ("y_1t_in", 1.0 / units.INCH),
    ("z_1t_in", 1.0 / units.INCH), ("psi_2_deg", 1.0 / units.DEG), ("theta_2_deg", 1.0 / units.DEG),
    ("delta_x_in", 1.0 / units.INCH), ("delta_y_in", 1.0 / units.INCH),
)


def _num(x: float, ok: bool) -> float | None:
    """A finite number, or None where the solve did not converge (never a number as if it had)."""
    return float(x) if ok and math.isfinite(x) else None


def steady_dict(r) -> dict[str, Any]:
    """JSON object of a :class:`~samara_mj.steady.SteadyResult` (DESIGN section 4 keys, and more)."""
    ok = r.converged
    return {
        "converged": ok,
        "status": r.status,
        "message": r.message,
        "method": r.method,
        "name": r.name,
        "sink_rate_ft_s": _num(units.m_s_to_ft_s(r.sink_rate), ok),
        "spin_rate_hz": _num(units.rad_s_to_hz(r.spin_rate), ok),
        "cone_angle_deg": _num(units.rad_to_deg(r.cone_angle), ok),
        "flap_angle_deg": _num(units.rad_to_deg(r.flap_angle), ok),
        "tip_twist_deg": _num(units.rad_to_deg(r.tip_twist), ok),
        "tip_alpha_deg": _num(units.rad_to_deg(r.tip_alpha), ok),
        "phi_angle_deg": _num(units.rad_to_deg(r.phi_angle), ok),
        "branch": r.branch if ok else None,
        "inflow_ft_s": _num(units.m_s_to_ft_s(r.inflow), ok),
        "thrust_lbf": _num(units.n_to_lbf(r.thrust), ok),
        "cord_tensions_lbf": {n: _num(units.n_to_lbf(t), ok) for n, t in zip(CORD_NAMES, r.cord_tensions)},
        "iterations": int(r.iterations),
        "function_evaluations": int(r.nfev),
        "residual_norm": float(r.residual_norm) if math.isfinite(r.residual_norm) else None,
        "wall_s": float(r.wall_time),
        "q": {k: _num(v * f, ok) for (k, f), v in zip(_Q_KEYS, r.q)},
    }


def steady_table(d: dict[str, Any]) -> str:
    """Readable lines of a steady-state dict from :func:`steady_dict`."""
    head = f"{d['name']}: steady lunar rotation ({d['method']} method)"
    if not d["converged"]:
        return f"{head}\n  NOT CONVERGED ({d['status']}): {d['message']}"
    rows = [
        ("sink rate", d["sink_rate_ft_s"], "ft/s"),
        ("spin rate", d["spin_rate_hz"], "Hz"),
        ("cone angle", d["cone_angle_deg"], "deg"),
        ("flap angle", d["flap_angle_deg"], "deg"),
        ("tip twist", d["tip_twist_deg"], "deg (leading edge up)"),
        ("tip angle of attack", d["tip_alpha_deg"], f"deg ({d['branch']} branch)"),
        ("in-flow", d["inflow_ft_s"], "ft/s"),
        ("thrust", d["thrust_lbf"], "lbf"),
    ]
    lines = [head] + [f"  {k:<22}{v:>10.3f}  {u}" for k, v, u in rows]
    lines.append("  cord tensions          " + ", ".join(
        f"{n.replace('_', ' ')} {t:.1f}" for n, t in d["cord_tensions_lbf"].items()) + " lbf")
    lines.append(f"  {d['message']}; residual {d['residual_norm']:.1e}, {d['function_evaluations']} "
                 f"evaluations, {d['wall_s'] * 1e3:.1f} ms")
    return "\n".join(lines)


def drop_dict(r) -> dict[str, Any]:
    """JSON object of a :class:`~samara_mj.sim.drop.DropResult` (DESIGN section 4 keys, and more)."""
    ok = r.converged
    return {
        "converged": ok,
        "status": r.status,
        "message": r.message,
        "name": r.name,
        "scenario": r.scenario,
        "time_to_steady_s": _num(r.time_to_steady, ok) if ok else None,
        "sink_rate_ft_s": _num(units.m_s_to_ft_s(r.sink_rate), ok) if ok else None,
        "spin_rate_hz": _num(units.rad_s_to_hz(r.spin_rate), ok) if ok else None,
        "cone_angle_deg": _num(units.rad_to_deg(r.cone_angle), ok) if ok else None,
        "steps": int(r.steps),
        "sim_time_s": float(r.sim_time),
        "dt_s": float(r.dt),
        "wall_s": float(r.wall_time),
        "realtime_factor": float(r.realtime_factor) if math.isfinite(r.realtime_factor) else None,
    }


def drop_table(d: dict[str, Any]) -> str:
    """Readable lines of a drop dict from :func:`drop_dict`."""
    head = f"{d['name']}: {d['scenario']} drop, dt {d['dt_s']:g} s"
    tail = (f"  {d['steps']} steps, {d['sim_time_s']:.2f} s simulated in {d['wall_s']:.1f} s "
            f"({d['realtime_factor'] or 0:.1f}x real time)")
    if d.get("rrd"):
        tail += f"\n  recording: {d['rrd']}"
    if not d["converged"]:
        return f"{head}\n  NOT STEADY ({d['status']}): {d['message']}\n{tail}"
    rows = [("sink rate", d["sink_rate_ft_s"], "ft/s"), ("spin rate", d["spin_rate_hz"], "Hz"),
            ("cone angle", d["cone_angle_deg"], "deg"),
            ("time to steady", d["time_to_steady_s"], "s")]
    return "\n".join([head] + [f"  {k:<22}{v:>10.3f}  {u}" for k, v, u in rows] + [tail])
