"""``samara steady``: the steady lunar rotation a release reaches, or every branch."""
from __future__ import annotations

from samara_mj.core.config import load_params
from samara_mj.core.progress import note
from samara_mj.steady import steady_branches, steady_state
from samara_mj.studies.report import outcome_dict, state_dict, steady_dict, steady_table

from .common import EXIT_FAILED, EXIT_OK, emit


def cmd_steady(args) -> int:
    params = load_params(args.config, args.overrides)
    if args.branches:
        return _branches(args, params)
    note("searching the steady branches and their stability", progress=None)
    result = steady_state(params, method=args.method)
    if result.converged:
        d = steady_dict(result)
        d["outcome"] = "stable"
        emit(args, d, steady_table(d))
        return EXIT_OK
    if result.branches:
        note("no stable state: dropping from the unstable one a release reaches to see what "
             "it does", progress=None)
    # the drop stack only where a drop runs: a stable answer starts without it
    from samara_mj.studies.outcome import outcome

    o = outcome(params, result)
    d = outcome_dict(result, o)
    emit(args, d, steady_table(d))
    return EXIT_OK if o.keeps_lunar_rotation else EXIT_FAILED


def _branches(args, params) -> int:
    note("searching every steady branch", progress=None)
    found, search = steady_branches(params, method=args.method)
    rows = [dict(state_dict(r), converged=True) for r in found]
    lines = [f"{params.name}: {len(rows)} steady state(s) ({args.method} method); {search.message}"]
    for d in rows:
        lines.append(f"  {d['sink_rate_ft_s']:8.2f} ft/s {d['spin_rate_hz']:7.2f} Hz "
                     f"{d['cone_angle_deg']:6.2f} deg  tip alpha {d['tip_alpha_deg']:6.2f} deg "
                     f"({d['branch']}): {d['stability']['message']}")
    emit(args, {"name": params.name, "method": args.method, "count": len(rows),
                "message": search.message, "branches": rows}, "\n".join(lines))
    return EXIT_OK if rows else EXIT_FAILED


__all__ = ["cmd_steady"]
