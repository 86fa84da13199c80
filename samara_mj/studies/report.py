"""Results in the user's units (the paper's): JSON-ready dicts and readable text.

The output edge of the package: every result object (SI) becomes a dict in the user's units here,
and nowhere else; conversions come from :mod:`samara_mj.core.units`. A result that did not
converge has None in place of every number (never a number as if it had converged).
"""
from __future__ import annotations

import math
from typing import Any

from samara_mj.core import units
from samara_mj.core.geometry import CORD_NAMES
from samara_mj.core.config import WING_SOLUTION_KEYS
from samara_mj.core.status import Status

_Q_KEYS = (
    ("omega_x1_rad_s", 1.0), ("omega_y1_rad_s", 1.0), ("omega_z1_rad_s", 1.0),
    ("z_dot_1_ft_s", 1.0 / units.FOOT), ("x_1t_in", 1.0 / units.INCH), ("y_1t_in", 1.0 / units.INCH),
    ("z_1t_in", 1.0 / units.INCH), ("psi_2_deg", 1.0 / units.DEG), ("theta_2_deg", 1.0 / units.DEG),
    ("delta_x_in", 1.0 / units.INCH), ("delta_y_in", 1.0 / units.INCH),
)
#: the keys of a steady state's descent characteristics (None where not converged)
STEADY_NUMBERS = ("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg", "flap_angle_deg",
                  "tip_twist_deg", "tip_alpha_deg", "phi_angle_deg", "inflow_ft_s", "thrust_lbf",
                  "normal_force_z1_lbf", "tip_speed_ratio")


def _num(x: float | None, ok: bool = True) -> float | None:
    """A finite number, or None where the solve did not converge (never a number as if it had)."""
    return float(x) if ok and x is not None and math.isfinite(x) else None


def mode_dict(m) -> dict[str, Any]:
    """A mode of :mod:`samara_mj.steady.stability` in words and numbers."""
    return {
        "label": m.label,
        "multiplier_abs": abs(m.multiplier),
        "multiplier_arg_rad": math.atan2(m.multiplier.imag, m.multiplier.real),
        "rate_1_s": m.rate,
        "growing": m.growing,
        "decay_time_s": m.time_constant if m.rate < 0 and math.isfinite(m.time_constant) else None,
        "growth_time_s": m.time_constant if m.rate > 0 and math.isfinite(m.time_constant) else None,
        "frequency_hz": m.frequency,
        "period_s": m.period if math.isfinite(m.period) else None,
    }


def stability_dict(st, *, modes: int | None = None) -> dict[str, Any] | None:
    """A StabilityResult as a dict (all modes, or the first `modes`), None for None."""
    if st is None:
        return None
    listed = st.modes if modes is None else st.modes[:modes]
    return {"stable": st.stable, "message": st.message, "method": st.method,
            "revolution_period_s": st.revolution_period, "dt_s": st.dt, "wall_s": st.wall_s,
            "resolution_1_s": _num(st.resolution),
            "least_damped": mode_dict(st.modes[0]), "modes": [mode_dict(m) for m in listed]}


def state_dict(r, *, modes: int | None = 6) -> dict[str, Any]:
    """The descent characteristics of one steady state (converged or not) in user units."""
    ok = r.converged
    tsr = r.tip_speed_ratio if ok else math.nan
    return {
        "sink_rate_ft_s": _num(units.m_s_to_ft_s(r.sink_rate), ok),
        "spin_rate_hz": _num(units.rad_s_to_hz(r.spin_rate), ok),
        "cone_angle_deg": _num(units.rad_to_deg(r.cone_angle), ok),
        "flap_angle_deg": _num(units.rad_to_deg(r.flap_angle), ok),
        "tip_twist_deg": _num(units.rad_to_deg(r.tip_twist), ok),
        "tip_alpha_deg": _num(units.rad_to_deg(r.tip_alpha), ok),
        "phi_angle_deg": _num(units.rad_to_deg(r.phi_angle), ok),
        "inflow_ft_s": _num(units.m_s_to_ft_s(r.inflow), ok),
        "thrust_lbf": _num(units.n_to_lbf(r.thrust), ok),
        "normal_force_z1_lbf": _num(units.n_to_lbf(r.normal_force_z1), ok),
        "tip_speed_ratio": _num(tsr, ok),
        "branch": r.branch if ok else None,
        "stable": r.stable,
        "stability": stability_dict(r.stability, modes=modes),
        "cord_tensions_lbf": {n: _num(units.n_to_lbf(t), ok) for n, t in zip(CORD_NAMES,
                                                                              r.cord_tensions)},
        "q": {k: _num(v * f, ok) for (k, f), v in zip(_Q_KEYS, r.q)},
    }


def steady_dict(r, *, modes: int | None = 6) -> dict[str, Any]:
    """JSON object of a :class:`~samara_mj.steady.SteadyResult`: the keys of docs/design.md,
    the branch and stability, the other steady states found, and the counts and times.

    A converged answer has its numbers; an answer with status "unstable" has None in the main
    keys and the unstable states under ``unstable_states``; any other failure has None
    throughout.
    """
    ok = r.converged
    d: dict[str, Any] = {"converged": ok, "status": r.status.value, "message": r.message,
                         "method": r.method, "name": r.name}
    own = state_dict(r, modes=modes)
    if not ok:
        own = {k: (None if k not in ("cord_tensions_lbf", "q") else
                   {kk: None for kk in v}) for k, v in own.items()}
    d.update(own)
    d["iterations"] = int(r.iterations)
    d["function_evaluations"] = int(r.nfev)
    d["residual_norm"] = float(r.residual_norm) if math.isfinite(r.residual_norm) else None
    d["wall_s"] = float(r.wall_s)
    d["stability_wall_s"] = (sum(b.stability.wall_s for b in r.branches if b.stability)
                             if r.branches else (r.stability.wall_s if r.stability else None))
    listed = [dict(state_dict(b, modes=modes), converged=b.converged) for b in r.branches]
    if r.status.value == "unstable":
        d["unstable_states"] = listed
        d["branches"] = listed
    else:
        d["branches"] = listed
    return d


def outcome_dict(r, o) -> dict[str, Any]:
    """JSON object of an answer with no stable state and its outcome
    (:class:`samara_mj.studies.outcome.Outcome`): the numbers of the state a release reaches
    (an unstable one's too), ``stable`` false, ``outcome`` and why; ``converged`` says whether a
    release keeps a lunar rotation (bounded) and the amplitude it settles into."""
    d = steady_dict(r)
    if o.state is not None:
        d.update(state_dict(o.state))
        res = o.state.residual_norm
        d["residual_norm"] = float(res) if math.isfinite(res) else None
    d["converged"] = o.keeps_lunar_rotation
    d["outcome"] = o.outcome
    d["outcome_message"] = o.message
    if o.state is not None:
        d["message"] = f"{r.message}; {o.message}"
    amp = o.amplitude
    d["oscillation"] = None if amp is None else {
        "sink_rate_ft_s": _num(units.m_s_to_ft_s(amp[0])),
        "spin_rate_hz": _num(units.rad_s_to_hz(amp[1])),
        "cone_angle_deg": _num(units.rad_to_deg(amp[2]))}
    d["outcome_drop_s"] = float(o.sim_time) if o.state is not None else None
    return d


def _stability_line(d: dict) -> str:
    st = d.get("stability")
    if not st:
        return "not computed"
    return st["message"]


def steady_table(d: dict[str, Any]) -> str:
    """Readable lines of a steady-state dict from :func:`steady_dict`."""
    head = f"{d['name']}: steady lunar rotation ({d['method']} method)"
    counts = (f"{d['iterations']} Newton iterations, {d['function_evaluations']} residual "
              f"evaluations, {d['wall_s'] * 1e3:.1f} ms")
    if d.get("stability_wall_s") is not None:
        counts += f" (+ {d['stability_wall_s'] * 1e3:.1f} ms for the stability)"
    if not d["converged"]:
        lines = [f"{head}", f"  NOT CONVERGED ({d['status']}"
                 + (f", {d['outcome']}" if d.get("outcome") == "departs" else "")
                 + f"): {d['message']}"]
        for s in d.get("unstable_states") or ():
            lines.append(f"  unstable state: {s['sink_rate_ft_s']:.2f} ft/s, {s['spin_rate_hz']:.2f} Hz, "
                         f"cone {s['cone_angle_deg']:.2f} deg ({s['branch']} branch): "
                         f"{_stability_line(s)}")
        return "\n".join(lines)
    rows = [
        ("sink rate", d["sink_rate_ft_s"], "ft/s"),
        ("spin rate", d["spin_rate_hz"], "Hz"),
        ("cone angle", d["cone_angle_deg"], "deg"),
        ("flap angle", d["flap_angle_deg"], "deg"),
        ("tip twist", d["tip_twist_deg"], "deg (leading edge up)"),
        ("tip angle of attack", d["tip_alpha_deg"], f"deg ({d['branch']} branch)"),
        ("tip-speed ratio", d["tip_speed_ratio"], ""),
        ("in-flow", d["inflow_ft_s"], "ft/s"),
        ("thrust", d["thrust_lbf"], "lbf (the wing's force along the spin axis)"),
        ("normal force on z1", d["normal_force_z1_lbf"], "lbf (the paper's in-flow thrust)"),
    ]
    lines = [head] + [f"  {k:<22}{v:>10.3f}  {u}" for k, v, u in rows]
    lines.append("  cord tensions          " + ", ".join(
        f"{n.replace('_', ' ')} {t:.1f}" for n, t in d["cord_tensions_lbf"].items()) + " lbf")
    lines.append(f"  stability              {_stability_line(d)}")
    others = [b for b in d.get("branches", ()) if b["spin_rate_hz"] != d["spin_rate_hz"]]
    for b in others:
        lines.append(f"  other steady state     {b['sink_rate_ft_s']:.2f} ft/s, {b['spin_rate_hz']:.2f} Hz, "
                     f"cone {b['cone_angle_deg']:.2f} deg ({b['branch']}): {_stability_line(b)}")
    lines.append(f"  {d['message']}")
    res = d["residual_norm"]
    lines.append(f"  residual {'-' if res is None else format(res, '.1e')}; {counts}")
    return "\n".join(lines)


def drop_dict(r) -> dict[str, Any]:
    """JSON object of a :class:`~samara_mj.sim.drop.DropResult` (the keys of docs/design.md, and
    the last window's means whatever the outcome, under their own key)."""
    ok = r.converged
    last = None
    if r.last_window is not None:
        sink, spin, cone = r.last_window
        last = {"sink_rate_ft_s": _num(units.m_s_to_ft_s(sink)),
                "spin_rate_hz": _num(units.rad_s_to_hz(spin)),
                "cone_angle_deg": _num(units.rad_to_deg(cone))}
    return {
        "converged": ok,
        "status": r.status.value,
        "message": r.message,
        "name": r.name,
        "scenario": r.scenario,
        "time_to_steady_s": _num(r.time_to_steady, ok),
        "sink_rate_ft_s": _num(units.m_s_to_ft_s(r.sink_rate), ok) if ok else None,
        "spin_rate_hz": _num(units.rad_s_to_hz(r.spin_rate), ok) if ok else None,
        "cone_angle_deg": _num(units.rad_to_deg(r.cone_angle), ok) if ok else None,
        "outcome": "lunar rotation" if ok else (r.reason or r.status.value),
        "last_window": last,
        "oscillation": None if r.oscillation is None else {
            "spin_hz": _num(units.rad_s_to_hz(r.oscillation[0])),
            "cone_deg": _num(units.rad_to_deg(r.oscillation[1]))},
        "max_cord_tension_lbf": _num(units.n_to_lbf(r.max_tension)),
        "steps": int(r.steps),
        "sim_time_s": float(r.sim_time),
        "dt_s": float(r.dt),
        "wall_s": float(r.wall_s),
        "realtime_factor": float(r.realtime_factor) if math.isfinite(r.realtime_factor) else None,
    }


def drop_table(d: dict[str, Any]) -> str:
    """Readable lines of a drop dict from :func:`drop_dict`."""
    head = f"{d['name']}: {d['scenario']} drop, dt {d['dt_s']:g} s"
    tail = (f"  {d['steps']} steps, {d['sim_time_s']:.2f} s simulated in {d['wall_s']:.1f} s "
            f"({d['realtime_factor'] or 0:.1f}x real time)")
    for key, label in (("rrd", "recording"), ("csv", "time series"), ("parquet", "time series"),
                       ("png", "plot")):
        if d.get(key):
            tail += f"\n  {label}: {d[key]}"
    if not d["converged"]:
        lines = [head, f"  NOT STEADY ({d['status']}): {d['message']}"]
        last = d.get("last_window")
        if last and last["sink_rate_ft_s"] is not None:
            lines.append(f"  last window means: {last['sink_rate_ft_s']:.3f} ft/s, "
                         f"{last['spin_rate_hz']:.3f} Hz, cone {last['cone_angle_deg']:.3f} deg")
        return "\n".join(lines + [tail])
    rows = [("sink rate", d["sink_rate_ft_s"], "ft/s"), ("spin rate", d["spin_rate_hz"], "Hz"),
            ("cone angle", d["cone_angle_deg"], "deg"),
            ("time to steady", d["time_to_steady_s"], "s"),
            ("largest cord tension", d["max_cord_tension_lbf"], "lbf")]
    lines = [head] + [f"  {k:<22}{v:>10.3f}  {u}" for k, v, u in rows]
    osc = d.get("oscillation")
    if osc:
        lines.append(f"  oscillation kept       spin {osc['spin_hz']:.4f} Hz, cone "
                     f"{osc['cone_deg']:.4f} deg (largest variation within a revolution)")
    return "\n".join(lines + [tail])


def _finite(x: float) -> float | None:
    """x, or None where it is not finite (a boresight that never meets the ground)."""
    return float(x) if math.isfinite(x) else None


def scan_dict(s) -> dict:
    """A :class:`samara_mj.studies.compare.ScanPattern` in feet and degrees."""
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


def comparison_dict(c) -> dict[str, Any]:
    """JSON object of a :class:`samara_mj.studies.compare.Comparison` (docs/design.md keys)."""
    return {"name": c.name, "paper": steady_dict(c.paper), "mujoco": steady_dict(c.mujoco),
            "transient": drop_dict(c.transient), "rel_diff": c.rel_diff,
            "max_rel_diff": c.max_rel_diff,
            "stability": stability_dict(c.mujoco.stability) if c.mujoco.converged else None,
            "validation": c.validation, "scan": scan_dict(c.scan) if c.scan else None}


# --- designs ------------------------------------------------------------------------------------
#: a design's wing keys by their names in the report: the key without its table ("span_in")
_WING_NAMES = {k: k.partition(".")[2] for k in WING_SOLUTION_KEYS}
#: the statuses of a design whose nearest wing is given with its misses against the targets
#: (the design says how near it came); an inaccurate or failed matrix design's nearest wing has
#: its scaled misses in ``miss`` only
_NEAREST_WITH_MISSES = (Status.UNREACHABLE, Status.OTHER_BRANCH, Status.UNSTABLE)


def targets_dict(t) -> dict[str, float]:
    """A design's :class:`~samara_mj.studies.design.Targets` in the paper's units."""
    return {"sink_rate_ft_s": units.m_s_to_ft_s(t.sink),
            "spin_rate_hz": units.rad_s_to_hz(t.spin),
            "cone_angle_deg": units.rad_to_deg(t.cone)}


def wing_dict(w) -> dict[str, float]:
    """A design's :class:`~samara_mj.studies.design.Wing` as its configuration values, by the
    keys' names (``span_in``, ``tip_mass_lbm``, ``tip_cg_pct_chord``)."""
    return {_WING_NAMES[k]: x for k, x in w.config().items()}


def trial_dict(trial, targets=None) -> dict[str, Any]:
    """A wing of a design and the descent it gives (a
    :class:`~samara_mj.studies.design.common.Trial`) in the paper's units; with the targets,
    how far it is from each (sink and spin in %, the cone in deg)."""
    r = trial.state
    ok = r is not None and r.converged
    d: dict[str, Any] = wing_dict(trial.wing)
    d.update(sink_rate_ft_s=units.m_s_to_ft_s(r.sink_rate) if ok else None,
             spin_rate_hz=units.rad_s_to_hz(r.spin_rate) if ok else None,
             cone_angle_deg=units.rad_to_deg(r.cone_angle) if ok else None,
             branch=r.branch if ok else None, stable=r.stable if ok else None)
    if targets is not None:
        sink, spin, cone = targets.misses(r) if ok else (None, None, None)
        d.update(sink_miss_pct=units.fraction_to_pct(sink) if ok else None,
                 spin_miss_pct=units.fraction_to_pct(spin) if ok else None,
                 cone_miss_deg=units.rad_to_deg(cone) if ok else None)
    return d


def design_dict(r) -> dict[str, Any]:
    """JSON object of a :class:`~samara_mj.studies.design.DesignResult`: the keys of
    docs/design.md (None unless converged), the nearest state of a design that is no answer
    under its own key."""
    ok = r.converged
    wing = wing_dict(r.wing) if ok else {}
    achieved = steady_dict(r.achieved) if r.achieved is not None else None
    t = r.targets
    near_to = t if r.status in _NEAREST_WITH_MISSES else None
    return {
        "converged": ok, "status": r.status.value, "message": r.message, "name": r.name,
        "method": r.method, "approach": r.approach,
        **{name: wing.get(name) for name in _WING_NAMES.values()},
        "sink_rate_ft_s": achieved["sink_rate_ft_s"] if ok else None,
        "spin_rate_hz": achieved["spin_rate_hz"] if ok else None,
        "cone_angle_deg": achieved["cone_angle_deg"] if ok else None,
        "branch": achieved["branch"] if ok else None,
        "stable": achieved["stable"] if ok else None,
        "targets": targets_dict(t) if t else None,
        "fixed": {_WING_NAMES[k]: v for k, v in r.fixed.items()},
        "miss": [float(m) for m in r.miss], "active_bounds": list(r.active_bounds),
        "nearest": trial_dict(r.nearest, near_to) if r.nearest is not None else None,
        "unstable": (dict(trial_dict(r.unstable, t), least_damped=r.unstable.mode)
                     if r.unstable is not None else None),
        "alternatives": [trial_dict(a) for a in r.alternatives],
        "lift_capacity_lbf": _lbf(r.lift_capacity),
        "wing_lift_capacity_lbf": _lbf(r.wing_lift_capacity),
        "steady": achieved, "iterations": r.iterations, "steady_solves": r.steady_solves,
        "wall_s": r.wall_s,
    }


def _lbf(force: float | None) -> float | None:
    return None if force is None else units.n_to_lbf(force)


def design_table(d: dict[str, Any]) -> str:
    """Readable lines of a design dict from :func:`design_dict`."""
    t = d["targets"] or {}
    head = (f"{d['name']}: design ({d['approach']}, {d['method']} method) for sink "
            f"{t.get('sink_rate_ft_s', math.nan):g} ft/s, spin {t.get('spin_rate_hz', math.nan):g} "
            f"Hz, cone {t.get('cone_angle_deg', math.nan):g} deg"
            + (f" with {', '.join(f'{k} = {v:g}' for k, v in d['fixed'].items())} fixed"
               if d["fixed"] else "") + ": "
            + ("CONVERGED" if d["converged"] else f"NOT CONVERGED ({d['status']})"))
    lines = [head]
    if d["converged"]:
        rows = [("span", d["span_in"], "in"), ("tip mass", d["tip_mass_lbm"], "lbm"),
                ("tip mass c.g.", d["tip_cg_pct_chord"], "% chord"),
                ("sink rate", d["sink_rate_ft_s"], "ft/s"), ("spin rate", d["spin_rate_hz"], "Hz"),
                ("cone angle", d["cone_angle_deg"], "deg")]
        lines += [f"  {k:<16}{v:>12.4f}  {u}" for k, v, u in rows]
        lines.append(f"  branch {d['branch']}, "
                     + (d["steady"]["stability"]["message"] if d["steady"]["stability"] else ""))
    else:
        for label, n in (("nearest" + (" stable" if d["unstable"] else ""), d["nearest"]),
                         ("unstable", d["unstable"])):
            if n:
                lines.append(f"  {label}: {_wing_words(n)}")
    if d["lift_capacity_lbf"] is not None:
        lines.append(f"  lift capacity at the targets: at most {d['lift_capacity_lbf']:.4g} lbf "
                     "with the largest span allowed"
                     + (f", {d['wing_lift_capacity_lbf']:.4g} lbf with this wing's span"
                        if d["wing_lift_capacity_lbf"] is not None else ""))
    for alt in d["alternatives"]:
        lines.append(f"  also: span {alt['span_in']:.4f} in, tip mass {alt['tip_mass_lbm']:.4f} "
                     f"lbm, c.g. {alt['tip_cg_pct_chord']:.3f} % ({alt['branch']} branch)")
    lines.append(f"  {d['message']}; {d['iterations']} iterations, {d['steady_solves']} steady "
                 f"solves, {d['wall_s']:.1f} s")
    return "\n".join(lines)


def _wing_words(n: dict) -> str:
    """A wing of a design answer and the descent it gives (with its misses where known)."""
    out = (f"span {n['span_in']:.4g} in, tip mass {n['tip_mass_lbm']:.4g} lbm, c.g. "
           f"{n['tip_cg_pct_chord']:.4g} %")
    if n["sink_rate_ft_s"] is None:
        return out
    miss = n.get("sink_miss_pct") is not None
    out += (f" -> sink {n['sink_rate_ft_s']:.4g} ft/s"
            + (f" ({n['sink_miss_pct']:+.1f} %)" if miss else "")
            + f", spin {n['spin_rate_hz']:.4g} Hz"
            + (f" ({n['spin_miss_pct']:+.1f} %)" if miss else "")
            + f", cone {n['cone_angle_deg']:.4g} deg"
            + (f" ({n['cone_miss_deg']:+.2f} deg)" if miss else "")
            + (f", {n['branch']} branch, {'stable' if n['stable'] else 'unstable'}"
               if n.get("branch") else ""))
    if n.get("least_damped"):
        out += f" ({n['least_damped']})"
    return out


__all__ = ["STEADY_NUMBERS", "comparison_dict", "design_dict", "design_table", "drop_dict",
           "drop_table", "mode_dict", "outcome_dict", "scan_dict", "stability_dict", "state_dict",
           "steady_dict", "steady_table", "targets_dict", "trial_dict", "wing_dict"]
