"""The measured effect of each open modelling choice on model-5lb (for docs/model.md).

Run by hand: ``python benchmarks/model_choices.py [CONFIG] [--table-only] [--quick]`` (default
model-5lb; ``--quick``: the baseline and two cases only, a few seconds). No speed target: it
regenerates the table of docs/model.md section 6. Each open choice of docs/model.md section 3 (every other
value of the enumerated choices: section table, kinematics, centre of pressure, pitch rate) is
flipped or varied one at a time from the configuration's defaults; every case is solved from
the automatic (cold) start, as `samara steady` does, and again by the final Newton alone started
from the baseline solution (continuation of the baseline's branch, no fallback). The table gives
the cold-start result; where the warm Newton lands on a different solution (another branch), or
only one of the two converged, the note column says so; where the configuration has no stable
state (status unstable), the lowest-spin unstable steady state is shown with a note. The exit
status is 0 when the table was made (a row that did not converge is a result), 1 when the
baseline itself did not converge.
Prints Markdown the doc can include as it is: a first line (an HTML comment, invisible once
rendered) with the machine and the load average, a comment saying what was run, the table --
choice, value, sink (ft/s), spin (Hz), cone (deg), tip angle of attack, the in-flow ratio w_i/V_d
and the differences from the baseline -- and (unless ``--table-only``) the notes below it.
"""
from __future__ import annotations

import math
import sys

from samara_mj.core import units
from samara_mj.core.config import load_config, load_params
from samara_mj.core.lunar import spin_of
from samara_mj.core.params import CENTRES_OF_PRESSURE, KINEMATICS, PITCH_RATES, SECTION_TABLES
from samara_mj.steady import paper, steady_state
from samara_mj.steady.newton import damped_newton
from samara_mj.steady.result import TOLERANCE, x_scale

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script

#: the enumerated choices: key -> every value it may take
CHOICES = {"model.section_table": SECTION_TABLES, "model.kinematics": KINEMATICS,
           "model.centre_of_pressure": CENTRES_OF_PRESSURE, "model.pitch_rate": PITCH_RATES}



def machine_comment() -> str:
    return f"<!-- {machine_line()} -->"


def _g(x: float) -> str:
    return f"{x:.4g}"


def cases(name: str) -> list[tuple[str, str, list[str]]]:
    """(choice, value shown, --set overrides) of every case, the baseline first."""
    cfg = load_config(name)
    m, air = cfg["model"], cfg["air"]
    ry, rz = m["root_y_in"], m["root_z_in"]
    it, ia = m["tip_rod_inertia_lb_in2"], m["tip_rod_axial_inertia_lb_in2"]
    k, rho = m["cord_stiffness_lb_ft"], air["density_slug_ft3"]
    flips = [(key, v, [f"{key}={v}"]) for key, values in CHOICES.items()
             for v in values if v != m[key.partition(".")[2]]]
    return [("baseline (defaults)", "-", [])] + flips + [
        ("model.root_y_in", f"{_g(0.8 * ry)} (80 %)", [f"model.root_y_in={0.8 * ry!r}"]),
        ("model.root_z_in", f"{_g(0.8 * rz)} (80 %)", [f"model.root_z_in={0.8 * rz!r}"]),
        ("model.tip_rod_inertia_lb_in2", f"{_g(2 * it)} (x2, weight reaching c/2 past each end)",
         [f"model.tip_rod_inertia_lb_in2={2 * it!r}",
          f"model.tip_weight_reach_in={cfg['wing']['chord_in'] / 2!r}"]),
        ("model.tip_rod_inertia_lb_in2", f"{_g(0.5 * it)} (x0.5)",
         [f"model.tip_rod_inertia_lb_in2={0.5 * it!r}"]),
        ("model.tip_rod_axial_inertia_lb_in2", f"{_g(10 * ia)} (x10)",
         [f"model.tip_rod_axial_inertia_lb_in2={10 * ia!r}"]),
        ("model.strips", "12", ["model.strips=12"]),
        ("model.strips", "48", ["model.strips=48"]),
        ("model.strips", "96", ["model.strips=96"]),
        ("model.cord_stiffness_lb_ft", f"{_g(0.5 * k)} (x0.5)",
         [f"model.cord_stiffness_lb_ft={0.5 * k!r}"]),
        ("model.cord_stiffness_lb_ft", f"{_g(2 * k)} (x2)", [f"model.cord_stiffness_lb_ft={2 * k!r}"]),
        ("model.fabric_mass_lbm", "0.05", ["model.fabric_mass_lbm=0.05"]),
        ("air.density_slug_ft3", f"{_g(0.9 * rho)} (-10 %)", [f"air.density_slug_ft3={0.9 * rho!r}"]),
    ]


def warm_newton(p, base):
    """The final Newton alone, started from the baseline solution (no fallback to the cold start,
    unlike ``steady_state(p, start=base)``): (converged with taut cords and positive spin, q)."""
    system = paper.system(p)
    r = damped_newton(lambda q: system.residual(q, 1.0), base.q, x_scale=x_scale(p),
                      tol=TOLERANCE, max_iter=40, max_step=2.0)
    if not r.converged:
        return False, r.x, r.status
    _, _, tensions = system.raw_residual(r.x)
    ok = spin_of(r.x) > 0.0 and all(t > 0.0 for t in tensions)
    return ok, r.x, "converged" if ok else "slack cord or no spin"


def _values(r):
    return (units.m_s_to_ft_s(r.sink_rate), units.rad_s_to_hz(r.spin_rate),
            units.rad_to_deg(r.cone_angle), units.rad_to_deg(r.tip_alpha))


def _same(a, b) -> bool:
    return all(abs(x - y) <= 1e-6 * max(1.0, abs(x)) for x, y in zip(_values(a), _values(b)))


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("config", nargs="?", default="model-5lb", help="built-in name or TOML path")
    ap.add_argument("--table-only", action="store_true", help="leave out the notes below the table")
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds: the baseline and the first two cases only")
    args = ap.parse_args(argv)
    name = args.config
    print(machine_comment())
    steady_state(load_params(name))  # numba compile / cache load
    rows = []
    base = None
    todo = cases(name)
    for choice, shown, sets in (todo[:3] if args.quick else todo):
        p = load_params(name, sets)
        cold = steady_state(p)
        if base is None:
            base = cold
            if not cold.converged:
                print(f"<!-- baseline of {name} did not converge: {cold.message} -->")
                return 1
            rows.append((choice, shown, cold, ""))
            continue
        ok, qw, why = warm_newton(p, base)
        note = ""
        shown_state = cold
        if not cold.converged and cold.branches:
            # no stable state: the lowest-spin steady state found stands in, said so
            shown_state = cold.branches[0]
            note = (f"no stable lunar rotation ({len(cold.branches)} unstable steady state(s)): "
                    f"the lowest-spin one shown, {shown_state.stability.least_damped.describe()}")
        if ok:
            warm = steady_state(p, start=qw)  # the report of that solution (already converged)
            if not shown_state.converged:
                note += ("; " if note else "") + (f"cold start NOT converged ({cold.status.value}: "
                                                  f"{cold.message}); warm Newton from the "
                                                  "baseline shown")
                shown_state = warm
            elif not _same(shown_state, warm):
                ws, wp, wc, wa = _values(warm)
                note += ("; " if note else "") + (
                    f"warm Newton from the baseline finds another solution: {ws:.2f} ft/s, "
                    f"{wp:.2f} Hz, {wc:.2f} deg, tip alpha {wa:.1f} deg ({warm.branch})")
        else:
            note += ("; " if note else "") + f"warm Newton from the baseline: not converged ({why})"
        rows.append((choice, shown, shown_state, note))

    bs, bp, bc, _ = _values(base)
    print(f"<!-- effect of each modelling choice on {name} (method paper; one change at a time), "
          f"printed by python benchmarks/model_choices.py"
          f"{' --quick: a few cases only' if args.quick else ''} -->\n")
    print("| choice | value | sink ft/s | spin Hz | cone deg | tip alpha deg (branch) "
          "| w_i/V_d | d sink | d spin | d cone | note |")
    print("|---|---|---:|---:|---:|---|---:|---:|---:|---:|---|")
    for choice, shown, r, note in rows:
        if not r.converged:
            print(f"| `{choice}` | {shown} | - | - | - | - | - | - | - | - | NOT CONVERGED "
                  f"({r.status.value}: {r.message}){'; ' + note if note else ''} |")
            continue
        s, sp, c, alpha = _values(r)
        ds, dp, dc = s - bs, sp - bp, c - bc
        rel = (f"{ds:+.3f} ({100 * ds / bs:+.1f} %) | {dp:+.3f} ({100 * dp / bp:+.1f} %) "
               f"| {dc:+.3f}")
        if r is base:
            rel = "- | - | -"
        print(f"| `{choice}` | {shown} | {s:.2f} | {sp:.2f} | {c:.2f} | {alpha:.1f} ({r.branch}) "
              f"| {r.inflow / r.sink_rate:.3f} | {rel} | {note} |")
    if not args.table_only:
        print("\nd sink, d spin (ft/s, Hz, and % of the baseline), d cone (deg): the row minus the "
              "baseline.\nw_i/V_d: in-flow over descent speed; above 0.5 the in-flow is on the "
              "empirical extension of\nthe momentum formula (samara_mj/core/inflow.py), not on "
              "the paper's formula.\nThe Sheldahl-Klimas table has no moment coefficient, so with "
              "it the centre of pressure falls back\nto the quarter chord: compare that row with "
              "the quarter-chord row, not with the baseline, for the table alone.")
    return 0 if not math.isnan(bs) else 1


if __name__ == "__main__":
    sys.exit(main())
