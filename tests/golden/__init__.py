"""The golden table: what `samara steady` answers for the Table-1 models and the branch cases,
pinned. Regenerate on purpose only (a physics change, said in its commit) with

    python -m tests.golden

which rewrites tests/golden/table.json; tests/test_golden.py compares against it, each value to
the tolerance stored with it, and never loosens one.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

#: (label, built-in, overrides)
CASES = (
    ("model-1.5lb", "model-1.5lb", ()),
    ("model-5lb", "model-5lb", ()),
    ("model-8lb", "model-8lb", ()),
    ("model-17lb", "model-17lb", ()),
    ("model-1.5lb exact", "model-1.5lb", ("model.kinematics=exact",)),
    ("model-5lb exact", "model-5lb", ("model.kinematics=exact",)),
    ("model-8lb exact", "model-8lb", ("model.kinematics=exact",)),
    ("model-17lb exact", "model-17lb", ("model.kinematics=exact",)),
    ("model-8lb 8 in", "model-8lb", ("wing.span_in=8",)),
    ("model-1.5lb c.g. 22 %", "model-1.5lb", ("wing.tip_cg_pct_chord=22",)),
    ("design A (Table 2)", "design-a", ("wing.span_in=10.77", "wing.tip_mass_lbm=0.100",
                                        "wing.tip_cg_pct_chord=12.4")),
    # the same wing with 3 m2 c^2 / 12 (a tip weight reaching 0.38 in beyond each end of the
    # chord): the paper's stalled branch appears
    ("design A, k = 3", "design-a", ("wing.span_in=10.77", "wing.tip_mass_lbm=0.100",
                                     "wing.tip_cg_pct_chord=12.4",
                                     "model.tip_rod_inertia_lb_in2=0.225",
                                     "model.tip_weight_reach_in=0.38")),
)
#: the cases none of whose walks meets a slack stretch long enough to stop it (the walks of every
#: other case stop at least once)
NO_SLACK_STOP = frozenset({"design A (Table 2)"})
#: tolerances: the steady state is solved to 1e-10 of the weight (relative 1e-9 leaves room for
#: round-off of a kernel rewritten for speed, nothing more); the least damped mode's rate and
#: frequency come from finite differences of the continuous dynamics (steady/linear.py), whose
#: measured resolution is 1e-4 to 5e-4 1/s on these cases: 1e-3 1/s, a tenth of the rate that
#: would turn a verdict (NEUTRAL_RATE, 0.01 1/s); the frequency to 1e-4 of itself
TOL = {"sink_rate_ft_s": ("rel", 1e-9), "spin_rate_hz": ("rel", 1e-9),
       "cone_angle_deg": ("rel", 1e-9), "least_damped_rate_1_s": ("abs", 1e-3),
       "least_damped_frequency_hz": ("rel", 1e-4)}
PATH = Path(__file__).with_name("table.json")


def row(name: str, overrides) -> dict:
    """What the golden table records of one case: the answer's status, and every steady state
    found (sink, spin, cone, branch, stability)."""
    from samara_mj.core import units
    from samara_mj.core.config import load_params
    from samara_mj.steady import steady_state

    r = steady_state(load_params(name, list(overrides)))
    states = []
    for b in r.branches:
        st = b.stability
        states.append({
            "sink_rate_ft_s": units.m_s_to_ft_s(b.sink_rate),
            "spin_rate_hz": units.rad_s_to_hz(b.spin_rate),
            "cone_angle_deg": units.rad_to_deg(b.cone_angle),
            "branch": b.branch, "stable": st.stable,
            "least_damped_rate_1_s": st.least_damped.rate,
            "least_damped_frequency_hz": st.least_damped.frequency,
            "least_damped_label": st.least_damped.label,
        })
    answer = (None if not r.converged else
              min(range(len(states)), key=lambda i: abs(states[i]["spin_rate_hz"]
                                                        - units.rad_s_to_hz(r.spin_rate))))
    return {"status": r.status.value, "answer": answer, "states": states}


def generate() -> dict:
    return {"tolerances": TOL, "cases": {label: {"config": name, "overrides": list(ov),
                                                  **row(name, ov)} for label, name, ov in CASES}}


def main() -> None:
    table = generate()
    PATH.write_text(json.dumps(table, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    for label, case in table["cases"].items():
        s = ", ".join(f"{x['sink_rate_ft_s']:.2f} ft/s {x['spin_rate_hz']:.2f} Hz "
                      f"{x['cone_angle_deg']:.2f} deg {x['branch']} "
                      f"{'stable' if x['stable'] else 'UNSTABLE'}" for x in case["states"])
        print(f"{label}: {case['status']}: {s}")


def close(got: float, want: float, kind: str, tol: float) -> bool:
    if kind == "rel":
        return math.isclose(got, want, rel_tol=tol, abs_tol=0.0)
    return abs(got - want) <= tol
