"""Generate the pages of docs/ whose numbers come from runs of the code: validation.md (with its
figure docs/figures/design-a-inertia.png and that figure's CSV), model.md (from the template
model.in.md) and dispersion.md (with its pictures under docs/dispersion/).

Run by hand from the repository root:
``python docs/generate.py [validation] [model] [performance] [dispersion]`` (default all) (validation about a
minute, model ten seconds, performance and dispersion several minutes each on two cores;
performance runs the benchmarks, best on a quiet machine). ``tests/test_docs.py``
regenerates the steady-state parts of validation.md, which take seconds, and checks that the
page holds them as they are now.
"""
from __future__ import annotations

import argparse
import csv
import functools
import importlib.util
import math
import os
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

from samara_mj.core import units
from samara_mj.core.config import (config_value, format_defaults, load_params,
                                   tip_inertia_bound, update_params)
from samara_mj.core.tables import samara_section
from samara_mj.sim.batch import DropCase, default_threads, run_batch
from samara_mj.sim.detect import SPREAD_CONE, SPREAD_SPIN
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.steady import steady_branches, steady_state
from samara_mj.steady.result import STALL_ALPHA
from samara_mj.steady.stability import NEUTRAL_RATE
from samara_mj.studies import dispersion as ds

DOCS = Path(__file__).resolve().parent
BENCHMARKS = DOCS.parent / "benchmarks"
FIGURES = DOCS / "figures"
TABLE1 = ("model-1.5lb", "model-5lb", "model-8lb", "model-17lb")
#: Design A's wing (paper, Table 2) as configuration overrides
DESIGN_A = {"wing.span_in": 10.77, "wing.tip_mass_lbm": 0.100, "wing.tip_cg_pct_chord": 12.4}
#: Design A's computed descent (paper, Table 2): sink ft/s, spin Hz, cone deg
DESIGN_A_PAPER = (100.0, 25.0, 30.0)
#: the 8 lb model's 7.5 in wing (paper, Table 1, the first of each listed pair)
EIGHT_SHORT = {"wing.span_in": 7.5, "wing.tip_mass_lbm": 0.105}
#: paper, "Results of Computations": 8 lb model, 7.5 in span, spin 12 Hz measured, 18 computed
EIGHT_SHORT_SPIN = (12.0, 18.0)


def _descent(r) -> tuple[float, float, float]:
    return (units.m_s_to_ft_s(r.sink_rate), units.rad_s_to_hz(r.spin_rate),
            math.degrees(r.cone_angle))


# --- validation.md ------------------------------------------------------------------------------
#: Fig. 8's surviving axis labels (paper, Fig. 8: the plot is lost, its tick labels survive):
#: (CSV column, words, unit, lowest tick, highest tick)
FIG8_AXES = (("sink_rate_ft_s", "sink rate", "ft/s", 80.0, 110.0),
             ("cone_angle_deg", "cone angle", "deg", 15.0, 25.0))
#: the tip inertia factors k the tables show, in a uniform rod's m2 c^2 / 12 (None: the default,
#: k_max = 12 p (1 - p), the most a weight within the chord can have)
INERTIA_KS = (1.0, None, 2.0, 2.25, 3.0)
#: the factors k of Design A's inertia figure (with k_max added)
INERTIA_GRID = tuple(round(0.5 + 0.05 * i, 2) for i in range(61))
INERTIA_STEM = "design-a-inertia"
#: a k within this of k_max counts as k_max (the bound's own tolerance is 1e-9)
_K_RTOL = 1e-9


def _tip(p) -> tuple[float, float, float]:
    """(m2, lbm, with half the fabric as the model adds it; c.g. fraction p; chord, in) of p."""
    m2 = config_value(p, "wing.tip_mass_lbm") + config_value(p, "model.fabric_mass_lbm") / 2.0
    return m2, config_value(p, "wing.tip_cg_pct_chord") / 100.0, config_value(p, "wing.chord_in")


def _unit_rod(p) -> float:
    """A uniform rod's transverse inertia m2 c^2 / 12 for p's tip weight, lbm in^2: the unit of
    the factor k."""
    m2, _, c = _tip(p)
    return m2 * c * c / 12.0


def _k_of(p) -> float:
    """The factor k of p's tip inertia."""
    return config_value(p, "model.tip_rod_inertia_lb_in2") / _unit_rod(p)


def _k_max(p) -> float:
    """The factor k of the most inertia a tip weight within the chord can have, 12 p (1 - p)."""
    m2, frac, c = _tip(p)
    return tip_inertia_bound(m2, frac, c) / _unit_rod(p)


def _reach_in(p, k: float) -> float:
    """How far beyond each end of the chord, in, a tip weight must reach for the inertia
    k m2 c^2 / 12: the root e >= 0 of m2 (p c + e) ((1 - p) c + e) = I (0 where the chord holds
    it; ``tip_inertia_bound``)."""
    if k <= _k_max(p) * (1 + _K_RTOL):
        return 0.0
    m2, frac, c = _tip(p)
    return 0.5 * (-c + math.sqrt((c * (1.0 - 2.0 * frac)) ** 2 + 4.0 * k * c * c / 12.0))


def _with_inertia(p, k: float | None):
    """p with the tip rod's transverse inertia k m2 c^2 / 12 and the reach beyond the chord it
    needs (``model.tip_weight_reach_in``); k None: p with its default, k_max."""
    if k is None:
        return p
    return update_params(p, {"model.tip_rod_inertia_lb_in2": k * _unit_rod(p),
                             "model.tip_weight_reach_in": _reach_in(p, k)})


@functools.lru_cache(maxsize=None)
def _states(source: str, overrides: tuple[tuple[str, float], ...],
            k: float | None) -> tuple:
    """Every steady state the branch search finds for a configuration at tip inertia factor k
    (None: the default), each with its stability, lowest spin first (cached: the page and the
    figure share them)."""
    p = _with_inertia(load_params(source, [f"{a}={v!r}" for a, v in overrides]), k)
    return tuple(steady_branches(p)[0])


def _case(source: str, overrides: dict) -> tuple:
    return source, tuple(overrides.items())


def _stability_words(s) -> str:
    stab = s.stability
    if stab is None:
        return "not computed"
    least = stab.least_damped
    # a mode growing slower than NEUTRAL_RATE leaves the state stable: say that it grows
    word = ("unstable" if not stab.stable else "stable, marginal" if least.rate > 0 else "stable")
    return f"{word} ({least.describe()})"


def _diff(ours: float, paper: float, unit: str) -> str:
    d = ours - paper
    return f"{d:+.2f} {unit} ({100.0 * d / paper:+.0f} %)"


def _nearest(states, target: tuple[float, float, float]):
    """The state whose (sink, spin, cone) is nearest the paper's, by the largest relative
    difference (the one compared when the search finds several)."""
    return min(states, key=lambda s: max(abs(x - y) / abs(y) for x, y in
                                         zip(_descent(s), target)))


def _nearest_spin(states, spin_hz: float):
    """The state whose spin is nearest spin_hz."""
    return min(states, key=lambda s: abs(_descent(s)[1] - spin_hz))


def _factors(p) -> list[float | None]:
    """INERTIA_KS in order of k, the default (None) at k_max, a k equal to k_max left out."""
    kmax = _k_max(p)
    ks = [k for k in INERTIA_KS if k is not None and abs(k - kmax) > _K_RTOL * kmax]
    return sorted(ks + [None], key=lambda k: kmax if k is None else k)


def _inertia_rows(case) -> list[str]:
    """A table of every steady state of a configuration at the factors INERTIA_KS: the inertia,
    whether a weight within the chord can have it, the reach beyond the chord it needs."""
    p = load_params(case[0], [f"{a}={v!r}" for a, v in case[1]])
    kmax = _k_max(p)
    rows = ["| tip inertia factor k | lbm in^2 | a weight within the chord? | reach beyond each "
            "end, in | sink ft/s | spin Hz | cone deg | branch | stability |",
            "|---|---:|---|---:|---:|---:|---:|---|---|"]
    for k in _factors(p):
        q = _with_inertia(p, k)
        kq = _k_of(q)
        label = f"{kq:.2f} (k_max, the default)" if k is None else f"{kq:g}"
        within = "yes" if kq <= kmax * (1 + _K_RTOL) else "no"
        head = (f"| {label} | {config_value(q, 'model.tip_rod_inertia_lb_in2'):.4f} | {within} | "
                f"{_reach_in(p, kq):.3f} |")
        states = _states(*case, k)
        if not states:
            rows.append(f"{head} - | - | - | no steady state | - |")
        for s in states:
            sink, spin, cone = _descent(s)
            rows.append(f"{head} {sink:.2f} | {spin:.2f} | {cone:.2f} | {s.branch} | "
                        f"{_stability_words(s)} |")
    return rows


def _table1_section() -> list[str]:
    """(a) What the paper says of each Table-1 model, against our nominal wing's state."""
    fig06 = _figure("fig06")
    key = "wing.tip_cg_pct_chord"
    ours = {}
    for name, source, over in (("model-1.5lb", "model-1.5lb", {}), ("model-5lb", "model-5lb", {}),
                               ("model-8lb", "model-8lb", {}),
                               ("model-8lb 7.5 in", "model-8lb", EIGHT_SHORT),
                               ("model-17lb", "model-17lb", {})):
        p = load_params(source, [f"{a}={v!r}" for a, v in over.items()])
        states = _states(*_case(source, over), None)
        if not states:
            ours[name] = "no steady state"
            continue
        chosen = steady_state(p)
        s = chosen if chosen.converged else states[0]
        sink, spin, cone = _descent(s)
        ours[name] = (f"{sink:.2f} ft/s, {spin:.2f} Hz, {cone:.2f} deg; {_stability_words(s)}; "
                      f"k = {_k_of(p):.2f}"
                      + (" (the only steady state)" if len(states) == 1 else
                         f" ({'the stable one' if chosen.converged else 'the first'} of "
                         f"{len(states)} steady states)"))
    none = "none printed (the plots are lost)"
    cannot = "cannot be formed"
    lost = ("the measured points are in the paper's Refs. 1 and 2 (Avco reports) and on its "
            "plots, which did not survive")
    out = ["### (a) The Table-1 models: what the paper says of each\n",
           "The paper's text (\"Results of Computations\") on each model of Table 1, against our "
           "state of the model's nominal wing (the configurations in `samara_mj/configs/`, "
           "default tip inertia k_max). The paper prints no number for any of these states: its "
           "comparisons are with measured points on plots that are lost.\n",
           "| model, the paper's point | the paper's number | ours | difference | reason |",
           "|---|---|---|---|---|",
           f"| model-1.5lb (Figs. 6-7): \"the computed spin rates are seen to be in very good "
           f"agreement with measured values\" | {none} | {ours['model-1.5lb']} | {cannot} | "
           f"{lost} |",
           f"| model-1.5lb: \"the sink rate and cone angle show differences of about 10-15%\" "
           f"from measured | 10-15 % (from measured values not printed) | the same state | "
           f"{cannot} | {lost} |",
           f"| model-1.5lb: \"the observed sharp drop-off in cone angle and the increase in "
           f"sink rate with aft c.g. movement are well reproduced\" | a trend, no number | "
           f"fig06: cone {_trend(_series(fig06, key, 'cone_angle_deg'))} deg, sink "
           f"{_trend(_series(fig06, key, 'sink_rate_ft_s'))} ft/s | see (d) | the trend can be "
           "checked, the magnitudes cannot |",
           f"| model-5lb (Figs. 8-11): \"the best overall agreement\"; \"the computations match "
           f"all of the data quite well\", but for two anomalous measured cone angles (Figs. 8, "
           f"10) | {none}; Fig. 8's axis labels survive, see (c) | {ours['model-5lb']} | "
           f"{cannot} | {lost} |",
           f"| model-8lb 10 in (Fig. 12): \"fairly good\", against a single data point | {none} "
           f"| {ours['model-8lb']} | {cannot} | {lost} |",
           f"| model-8lb 7.5 in (Fig. 13): \"the greatest percentage difference\" | 12 Hz "
           f"measured, 18 Hz computed, see (b) | {ours['model-8lb 7.5 in']} | see (b) | see "
           "(b) |",
           f"| model-17lb (Fig. 14): \"quite good\", though the measured descent rate varied "
           f"(no steady state in the tunnel) | {none} | {ours['model-17lb']} | {cannot} | "
           f"{lost} |",
           "",
           "To reproduce these: the measured points and the paper's computed curves of Figs. "
           "6-14 (its Refs. 1 and 2), and the tip inertia of the tunnel models, which Table 1 "
           "does not give. Without them only the trends (d) and the few numbers of (b) and (c) "
           "can be compared.\n"]
    return out


def _eight_short_section() -> list[str]:
    """(b) The 8 lb model's 7.5 in wing: the paper's 18 Hz computed, 12 Hz measured."""
    measured, computed = EIGHT_SHORT_SPIN
    case = _case("model-8lb", EIGHT_SHORT)
    p = load_params("model-8lb", [f"{a}={v!r}" for a, v in EIGHT_SHORT.items()])
    states = _states(*case, None)
    out = ["### (b) The 8 lb model's 7.5 in wing (the paper's largest difference)\n",
           "The paper (\"Results of Computations\", Fig. 13): \"the greatest percentage "
           f"difference is in spin rate for the shorter span, with {measured:g} Hz measured and "
           f"{computed:g} Hz computed\". Ours: `model-8lb` with "
           + ", ".join(f"`{a}={v:g}`" for a, v in EIGHT_SHORT.items())
           + f" (Table 1's first wing), default tip inertia k_max = {_k_max(p):.2f} "
           f"(c.g. at {100 * _tip(p)[1]:g} %).\n"]
    if not states:
        out.append("No steady state found.\n")
        return out
    s = _nearest_spin(states, computed)
    spin = _descent(s)[1]
    out += ["| quantity | the paper's number | ours | difference | reason |",
            "|---|---:|---:|---|---|",
            f"| spin, computed | {computed:g} Hz | {spin:.2f} Hz | {_diff(spin, computed, 'Hz')} "
            "| the paper does not give its tip inertia; the bound of a weight within the chord "
            "gives its number without any fitting |",
            f"| spin, measured | {measured:g} Hz | {spin:.2f} Hz | {_diff(spin, measured, 'Hz')} "
            "| the paper's own reason: the models were hand-launched at very low spin, and the "
            "tunnel speed was hard to hold near steady descent |",
            f"| stability | not given (a steady analysis) | {_stability_words(s)} | - | the linearized "
            "dynamics (docs/model.md section 7), which the paper did not compute |",
            "",
            "The same wing by the tip inertia factor:\n"]
    out += _inertia_rows(case)
    spins = [_descent(x)[1] for k in _factors(p) for x in _states(*case, k)]
    out += ["",
            f"To reproduce the measured {measured:g} Hz: no factor in the table gives it (the "
            f"spin spans {min(spins):.2f} to {max(spins):.2f} Hz); a measurement in steady "
            "descent would be needed, which the paper says these runs were not.\n"]
    return out


def _fig8_section() -> list[str]:
    """(c) Fig. 8's surviving axis ranges against our fig08 curve."""
    try:
        rows = _figure("fig08")
    except FileNotFoundError:
        return []
    key = "wing.span_in"
    out = ["### (c) Fig. 8's axis ranges\n",
           "Fig. 8 (5 lb model, 2.3 % tip mass, against span) is lost but for its axis labels: "
           "sink rate 80 to 110 ft/s, cone angle 15 to 25 deg, spin rate without numbers, span "
           "in ft without numbers. Ours: `docs/figures/fig08.csv`, its stable points "
           f"({_counts(rows)}).\n",
           "| axis | the paper's number (Fig. 8's labels) | ours over spans "
           f"{_span(rows, key)} in | difference | reason |",
           "|---|---|---|---|---|"]
    for col, words, unit, lo, hi in FIG8_AXES:
        pts = _series(rows, key, col)
        ys = [y for _, y in pts]
        inside = [x for x, y in pts if lo <= y <= hi]
        where = (f"within it for spans {_intervals(inside, [x for x, _ in pts])} in"
                 if inside else "nowhere within it")
        out.append(f"| {words} | {lo:g} to {hi:g} {unit} | {min(ys):.3g} to {max(ys):.3g} "
                   f"{unit} | {where} | the span range {_span(rows, key)} in is ours; the "
                   "paper's, in ft, is lost with its numbers |")
    pts = _series(rows, key, "spin_rate_hz")
    ys = [y for _, y in pts]
    out.append(f"| spin rate | no number survives | {min(ys):.3g} to {max(ys):.3g} Hz | - | - |")
    out += ["",
            "To reproduce: the spans of Fig. 8's test points (its span axis), to compare the "
            "curve over the paper's own range.\n"]
    return out


def _intervals(xs: list[float], grid: list[float]) -> str:
    """The runs of consecutive grid values in xs, as 'a to b' (joined by 'and')."""
    runs, cur = [], []
    for x in grid:
        if x in xs:
            cur.append(x)
        elif cur:
            runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    return " and ".join(f"{r[0]:g} to {r[-1]:g}" if len(r) > 1 else f"{r[0]:g}" for r in runs)


def _span(rows: list[dict], key: str) -> str:
    xs = [float(r[key]) for r in rows]
    return f"{min(xs):g} to {max(xs):g}"


def _counts(rows: list[dict]) -> str:
    stable = sum(_valid(r) for r in rows)
    shaky = sum(r["converged"] == "true" and r["stable"] == "false" for r in rows)
    failed = sum(r["converged"] != "true" for r in rows)
    return (f"{stable} of {len(rows)} points stable; {shaky} unstable and {failed} without a "
            "stable steady state left out")


def _figure(name: str) -> list[dict]:
    """The rows of one checked-in figure CSV (samara figures), comment lines skipped."""
    with open(FIGURES / f"{name}.csv", newline="") as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    return list(csv.DictReader(lines))


def _valid(r: dict) -> bool:
    """A point a release keeps: converged and not unstable (the CSV marks an unstable steady
    state converged=true, stable=false: a state, but not one to compare)."""
    return r["converged"] == "true" and r["stable"] != "false"


def _series(rows: list[dict], key: str, out: str) -> list[tuple[float, float]]:
    return [(float(r[key]), float(r[out])) for r in rows
            if _valid(r) and r[out] not in ("", None)]


def _trend(pairs: list[tuple[float, float]]) -> str:
    if len(pairs) < 2:
        return "too few stable points"
    (x0, y0), (x1, y1) = pairs[0], pairs[-1]
    ys = [y for _, y in pairs]
    word = "rises" if y1 > y0 else "falls"
    return (f"{word} from {y0:.3g} to {y1:.3g} over {x0:g} to {x1:g} (range {min(ys):.3g} to "
            f"{max(ys):.3g})")


def _rises(pairs: list[tuple[float, float]]) -> bool | None:
    return None if len(pairs) < 2 else pairs[-1][1] > pairs[0][1]


def _trend_sections() -> list[str]:
    out = ["### (d) The paper's figures: what its text says, and what we compute\n",
           "The plots of Figs. 6-14 survive only as captions; the text states a trend for Figs. "
           "6-7 only. Ours: the checked-in `docs/figures/` (regenerated by `samara figures`), "
           "over the stable points of each sweep; an unstable steady state (hollow red in the "
           "figures, stable=false in the CSV) is left out, as is a point without a stable "
           "steady state.\n",
           "| figure | the paper's number (its text) | ours | difference | reason |",
           "|---|---|---|---|---|"]
    aft = "sink rises and cone falls with aft c.g."
    checks = [
        ("fig06", "wing.tip_cg_pct_chord", "1.5 lb, 7.1 in, against the tip c.g.",
         "no number; \"the observed sharp drop-off in cone angle and the increase in sink rate "
         "with aft c.g. movement are well reproduced\"", aft),
        ("fig07", "wing.tip_cg_pct_chord", "1.5 lb, 8.1 in, against the tip c.g.",
         "no number; the same text as Fig. 6", aft),
        ("fig08", "wing.span_in", "5 lb, 2.3 % tip mass, against span",
         "no trend stated; axis labels, see (c)", None),
        ("fig09", "wing.span_in", "5 lb, 4.2 % tip mass, against span", "no trend stated", None),
        ("fig10", "wing.tip_mass_lbm", "5 lb, 5 in, against tip mass", "no trend stated", None),
        ("fig11", "wing.tip_mass_lbm", "5 lb, 7.5 in, against tip mass", "no trend stated",
         None),
        ("fig12", "wing.tip_cg_pct_chord", "8 lb, 10 in, against the tip c.g.",
         "no trend stated", None),
        ("fig13", "wing.tip_cg_pct_chord", "8 lb, 7.5 in, against the tip c.g.",
         "no trend stated; its spin, see (b)", None),
        ("fig14", "wing.tip_cg_pct_chord", "17 lb, against the tip c.g.", "no trend stated",
         None),
    ]
    for fig, key, words, paper, stated in checks:
        try:
            rows = _figure(fig)
        except FileNotFoundError:
            continue
        sink = _series(rows, key, "sink_rate_ft_s")
        cone = _series(rows, key, "cone_angle_deg")
        ours = (f"sink {_trend(sink)} ft/s; spin "
                f"{_trend(_series(rows, key, 'spin_rate_hz'))} Hz; cone {_trend(cone)} deg; "
                f"{_counts(rows)}")
        if stated is None:
            diff, why = "-", "the plot, with its test points, is lost"
        elif _rises(sink) and _rises(cone) is False:
            diff, why = f"none: {stated}", "-"
        else:
            diff, why = f"not as the text says ({stated})", "see ours"
        out.append(f"| **{fig}** ({words}) | {paper} | {ours} | {diff} | {why} |")
    out += ["",
            "To reproduce the magnitudes along each curve: the paper's computed curves or its "
            "test points (lost); of the trends, only Figs. 6-7's are stated.\n"]
    return out


def _inertia_curve() -> list[tuple[float, tuple]]:
    """Design A's wing: (k, every steady state) over INERTIA_GRID with k_max added."""
    case = _case("design-a", DESIGN_A)
    p = load_params("design-a", [f"{a}={v!r}" for a, v in DESIGN_A.items()])
    kmax = _k_max(p)
    ks = sorted(set(INERTIA_GRID) | {kmax})
    return [(k, _states(*case, None if k == kmax else k)) for k in ks]


def _highest(states):
    """The state of the most sink: the stalled one where there is one (the paper's state)."""
    return max(states, key=lambda s: s.sink_rate) if states else None


def _crossing(curve, index: int, target: float) -> float | None:
    """The k, interpolated on the grid, where the stalled state's sink (index 0) or spin (1)
    meets target; None where it does not within the grid."""
    pts = [(k, _descent(s)[index]) for k, st in curve
           for s in [_highest(st)] if s is not None and s.branch == "stalled"]
    for (k0, y0), (k1, y1) in zip(pts, pts[1:]):
        if (y0 - target) * (y1 - target) <= 0 and y0 != y1:
            return k0 + (target - y0) * (k1 - k0) / (y1 - y0)
    return None


def _design_a_section() -> list[str]:
    """(e) Table 2's Design A: the paper's descent against ours, by the tip inertia factor."""
    case = _case("design-a", DESIGN_A)
    p = load_params("design-a", [f"{a}={v!r}" for a, v in DESIGN_A.items()])
    kmax = _k_max(p)
    states = _states(*case, None)
    out = ["### (e) Table 2, Design A (given as the validation case)\n",
           "Design A's wing (Table 2): "
           + ", ".join(f"`{a}={v:g}`" for a, v in DESIGN_A.items())
           + f" on `design-a`; its computed descent (Table 2): {DESIGN_A_PAPER[0]:g} ft/s, "
           f"{DESIGN_A_PAPER[1]:g} Hz, {DESIGN_A_PAPER[2]:g} deg. With the tip c.g. at "
           f"{100 * _tip(p)[1]:g} % of the chord, a weight within the chord has at most "
           f"k_max = {kmax:.2f} (the default).\n"]
    if not states:
        return out + ["No steady state found.\n"]
    s = _nearest(states, DESIGN_A_PAPER)
    which = ("the only steady state" if len(states) == 1 else
             f"the nearest of {len(states)} steady states")
    out += [f"| quantity | the paper's number (Table 2) | ours (k = k_max, {which}, {s.branch}) "
            "| difference | reason |",
            "|---|---:|---:|---|---|"]
    first = next((k for k, st in _inertia_curve() if any(x.branch == "stalled" for x in st)),
                 None)
    why = (f"ours is on the low-alpha branch: at k_max the tip does not pitch into the stall the "
           f"paper's state is in; the stalled state needs k >= {first:g} (the table and figure "
           "below)" if s.branch != "stalled" and first is not None else
           "ours is on the low-alpha branch, and no k of the figure below gives a stalled state"
           if s.branch != "stalled" else "-")
    for (words, unit), ours, paper in zip((("sink", "ft/s"), ("spin", "Hz"), ("cone", "deg")),
                                          _descent(s), DESIGN_A_PAPER):
        out.append(f"| {words} | {paper:.1f} {unit} | {ours:.2f} {unit} | "
                   f"{_diff(ours, paper, unit)} | "
                   f"{why if words != 'cone' else _cone_why(s, _inertia_curve())} |")
    out += [f"| stability | not given (a steady analysis) | {_stability_words(s)} | - | the linearized "
            "dynamics (docs/model.md section 7), which the paper did not compute |", ""]
    exact = steady_state(update_params(p, {"model.kinematics": "exact"}))
    ex = exact if exact.converged else (_nearest(exact.branches, DESIGN_A_PAPER)
                                        if exact.branches else None)
    if ex is not None:
        sink, spin, cone = _descent(ex)
        out.append(f"With the exact kinematics (`model.kinematics = exact`) instead of the "
                   f"paper's: {sink:.2f} ft/s, {spin:.2f} Hz, {cone:.2f} deg, {ex.branch}, "
                   f"{_stability_words(ex)}: the kinematics is not what separates the two.\n")
    out += ["Every steady state of the wing by the tip inertia factor k (in a uniform rod's "
            "m2 c^2 / 12), with the reach beyond each end of the chord that a weight needs to "
            "have it (`model.tip_weight_reach_in`, the root of m2 (p c + e) ((1 - p) c + e) = "
            "I):\n"]
    out += _inertia_rows(case)
    curve = _inertia_curve()
    first = next((k for k, st in curve if any(x.branch == "stalled" for x in st)), None)
    several = next((k for k, st in curve if len(st) > 1), None)
    stalled = [(k, x) for k, st in curve for x in st if x.branch == "stalled"]
    steady = [k for k, x in stalled if x.stability is not None and x.stability.stable]
    step = INERTIA_GRID[1] - INERTIA_GRID[0]
    words = [f"The figure (`docs/figures/{INERTIA_STEM}.png`, its numbers in "
             f"`docs/figures/{INERTIA_STEM}.csv`, made by `python docs/generate.py validation`) "
             f"shows every state over k = {INERTIA_GRID[0]:g} to {INERTIA_GRID[-1]:g} in steps "
             f"of {step:.2g}, k_max added."]
    if several is not None:
        words.append(f"The search finds more than one state from k = {several:g}.")
    if first is not None:
        words.append(f"The highest-sink one is on the stalled branch (tip angle of attack above "
                     f"{math.degrees(STALL_ALPHA):g} deg) from k = {first:g}, "
                     f"{first / kmax:.2f} times k_max: a weight reaching "
                     f"{_reach_in(p, first):.3f} in beyond each end of the "
                     f"{_tip(p)[2]:g} in chord.")
    if stalled:
        words.append("No stalled state on the grid is stable." if not steady else
                     f"The stalled state is stable from k = {min(steady):g} (reach "
                     f"{_reach_in(p, min(steady)):.3f} in)"
                     + ("" if len(steady) == sum(k >= min(steady) for k, _ in stalled) else
                        ", not at every k beyond") + ", unstable below.")
    out += ["",
            f"![Design A's steady states against the tip inertia factor](figures/"
            f"{INERTIA_STEM}.png)\n",
            " ".join(words) + "\n"]
    need = []
    for i, what, unit in ((1, "spin", "Hz"), (0, "sink", "ft/s")):
        target = DESIGN_A_PAPER[i]
        k = _crossing(curve, i, target)
        if k is not None:
            need.append(f"its {target:g} {unit} at k = {k:.2f} ({k / kmax:.2f} k_max, reach "
                        f"{_reach_in(p, k):.3f} in)")
        elif stalled:
            ys = [_descent(x)[i] for _, x in stalled]
            need.append(f"its {target:g} {unit} at no k of the grid (the stalled {what} spans "
                        f"{min(ys):.2f} to {max(ys):.2f} {unit})")
    if need:
        out.append("To reproduce the paper's state: a tip weight with more inertia than one "
                   "within the chord can have. On the stalled branch the curve meets "
                   + ", and ".join(need) + "; the paper gives no tip inertia for Design A, and "
                   "none is tuned here.\n")
    return out


def _cone_why(s, curve) -> str:
    """Why the cone differs: the tip inertia moves it little (the stalled states' range)."""
    cones = [_descent(x)[2] for _, st in curve for x in st if x.branch == "stalled"]
    if not cones:
        return "-"
    return (f"the tip inertia moves it little: the stalled states of the figure below are at "
            f"{min(cones):.1f} to {max(cones):.1f} deg, all above the paper's; a difference the "
            "tip inertia does not explain")


def inertia_figure(path_png: Path, path_csv: Path) -> None:
    """Design A's steady states against k: sink, spin and cone (PNG), and their numbers (CSV).
    Filled: stable; hollow red: unstable; circles low-alpha, squares stalled; k_max as a
    vertical line and the paper's Table 2 values as dashed horizontal lines."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    p = load_params("design-a", [f"{a}={v!r}" for a, v in DESIGN_A.items()])
    kmax = _k_max(p)
    curve = _inertia_curve()
    fig = Figure(figsize=(7.5, 8.8))
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    labels = ("sink rate, ft/s", "spin rate, Hz", "cone angle, deg")
    for i, (ax, label) in enumerate(zip(axes, labels)):
        for k, states in curve:
            for s in states:
                y = _descent(s)[i]
                marker = "s" if s.branch == "stalled" else "o"
                if s.stability is not None and not s.stability.stable:
                    ax.plot(k, y, marker, color="red", mfc="none", ms=5.5, mew=1.2, zorder=3)
                else:
                    ax.plot(k, y, marker, color="C0", ms=4.5)
        ax.axvline(kmax, color="0.2", lw=1.2)
        ax.axhline(DESIGN_A_PAPER[i], color="0.45", lw=1.0, ls="--")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].annotate(f"k_max = {kmax:.2f}: the most a weight\nwithin the chord can have",
                     (kmax, 0.62), xycoords=("data", "axes fraction"), xytext=(5, 0),
                     textcoords="offset points", va="center", fontsize=7.5,
                     bbox={"fc": "white", "ec": "none", "alpha": 0.85})
    axes[-1].set_xlabel("tip inertia factor k (transverse inertia / (m2 c^2 / 12))")
    axes[-1].legend(handles=[
        Line2D([], [], ls="", marker="o", color="C0", ms=4.5, label="stable, low-alpha"),
        Line2D([], [], ls="", marker="s", color="C0", ms=4.5, label="stable, stalled"),
        Line2D([], [], ls="", marker="o", color="red", mfc="none", ms=5.5, mew=1.2,
               label="unstable (a release does not keep it)"),
        Line2D([], [], color="0.45", ls="--", label="paper, Table 2"),
        Line2D([], [], color="0.2", label="k_max")], fontsize=7, loc="best", framealpha=0.8)
    fig.suptitle("Design A's wing (" + ", ".join(f"{a} {v:g}" for a, v in DESIGN_A.items())
                 + "):\nevery steady state against the tip rod's transverse inertia; paper "
                 "method", fontsize=8.5)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    rows = ["k,inertia_lb_in2,reach_in,within_chord,branch,stable,least_damped,sink_rate_ft_s,"
            "spin_rate_hz,cone_angle_deg"]
    for k, states in curve:
        for s in states:
            sink, spin, cone = _descent(s)
            stab = s.stability
            rows.append(f"{k!r},{k * _unit_rod(p)!r},{_reach_in(p, k)!r},"
                        f"{'true' if k <= kmax * (1 + _K_RTOL) else 'false'},{s.branch},"
                        f"{'' if stab is None else str(stab.stable).lower()},"
                        f"{'' if stab is None else stab.least_damped.label},{sink!r},{spin!r},"
                        f"{cone!r}")
    header = (f"# Design A's wing ({', '.join(f'{a}={v!r}' for a, v in DESIGN_A.items())}): "
              f"every steady state (paper method) by the tip inertia factor k; k_max = {kmax!r}; "
              "made by python docs/generate.py validation\n")
    path_csv.write_text(header + "\n".join(rows) + "\n")
    fig.savefig(path_png, format="png", dpi=110)


def _stalled_words(p) -> str:
    """Where on the inertia figure the stalled state appears and where it is stable."""
    curve = _inertia_curve()
    stalled = [(k, x) for k, st in curve for x in st if x.branch == "stalled"]
    if not stalled:
        return ", and the figure's grid has none"
    steady = [k for k, x in stalled if x.stability is not None and x.stability.stable]
    first = min(k for k, _ in stalled)
    return (f": it appears at k = {first:g} ({first / _k_max(p):.2f} k_max), and is "
            + (f"stable from k = {min(steady):g} ({min(steady) / _k_max(p):.2f} k_max, reach "
               f"{_reach_in(p, min(steady)):.2f} in)" if steady else "nowhere stable"))


def _summary() -> list[str]:
    """What the sections say, with their numbers."""
    pa = load_params("design-a", [f"{a}={v!r}" for a, v in DESIGN_A.items()])
    p8 = load_params("model-8lb", [f"{a}={v!r}" for a, v in EIGHT_SHORT.items()])
    a = _states(*_case("design-a", DESIGN_A), None)
    b = _states(*_case("model-8lb", EIGHT_SHORT), None)
    out = ["## 3. What this says\n",
           "- The three methods agree (section 1): the same forces give the same steady state "
           "whether our equations or MuJoCo's dynamics evaluate them, and a drop settles onto "
           "it."]
    if b:
        s8 = _nearest_spin(b, EIGHT_SHORT_SPIN[1])
        out.append("- The tip rod's transverse inertia, which neither table gives, defaults to "
                   "the bound of a weight within the chord. For the 8 lb model's 7.5 in wing "
                   f"(k_max = {_k_max(p8):.2f}) that gives {_descent(s8)[1]:.2f} Hz against the "
                   f"paper's computed {EIGHT_SHORT_SPIN[1]:g} Hz (b), with nothing fitted; the "
                   "state is "
                   f"{'stable' if s8.stability.stable else 'unstable'} in our model.")
    if a:
        sa = _nearest(a, DESIGN_A_PAPER)
        sink, spin, cone = _descent(sa)
        out.append(f"- Design A (e) is not reproduced: at k_max = {_k_max(pa):.2f} its wing "
                   f"descends on the {sa.branch} branch at {sink:.1f} ft/s, {spin:.1f} Hz, "
                   f"{cone:.1f} deg ({'stable' if sa.stability.stable else 'unstable'}), "
                   f"against the paper's {DESIGN_A_PAPER[0]:g} ft/s, {DESIGN_A_PAPER[1]:g} Hz, "
                   f"{DESIGN_A_PAPER[2]:g} deg. The paper's stalled state needs a tip weight "
                   "reaching beyond the chord" + _stalled_words(pa) + " (the table and figure "
                   "of (e)).")
    out += ["- The Table-1 comparisons (a) cannot be made number for number: the measured points "
            "and the computed curves are lost. The trend the text states for Figs. 6-7 is "
            "checked in (d), over stable points only.", ""]
    return out


def steady_sections() -> list[str]:
    """The parts of validation.md that steady solves answer (seconds), and the figure CSVs'
    trends."""
    out = ["## 2. Against the paper's own numbers\n",
           "One table per comparison: the paper's number (with where the paper gives it), ours, "
           "the difference and its reason, then what would be needed to reproduce what is not "
           "reproduced. The tip inertia factor k is the tip rod's transverse inertia in a "
           "uniform rod's m2 c^2 / 12; the default is the most a weight within the chord can "
           "have, m2 p (1 - p) c^2 (k_max = 12 p (1 - p), p the tip c.g.'s fraction of the "
           "chord); a larger k needs `model.tip_weight_reach_in`, how far the weight reaches "
           "beyond the chord.\n"]
    out += _table1_section()
    out += _eight_short_section()
    out += _fig8_section()
    out += _trend_sections()
    out += _design_a_section()
    out += _summary()
    return out


#: the cases of the stability comparison: the Table-1 models and Design A's wing at k = 3
STABILITY_CASES = tuple((n, ()) for n in TABLE1) + (
    ("design A, k = 3", ("design-a", "wing.span_in=10.77", "wing.tip_mass_lbm=0.1",
                         "wing.tip_cg_pct_chord=12.4", "model.tip_rod_inertia_lb_in2=0.225",
                         "model.tip_weight_reach_in=0.38")),)


def _stability_convergence() -> list[str]:
    """The continuous modes against the drop's one-revolution map, at the drop's step with the
    aerodynamics held over the RK4 stages and at an eighth of it with them at every stage."""
    from samara_mj.steady.linear import linear_stability
    from samara_mj.steady.stability import seen_once_a_revolution
    from samara_mj.steady.stability import stability as by_revolution

    out = ["### The modes, from the continuous dynamics and from revolutions of a drop\n",
           "Each of the three least damped modes of the linearized equations, against the mode of "
           "the one-revolution map of the drop's own dynamics (`steady/stability.py`) at the "
           "same frequency modulo the spin, to 0.02 Hz, with the nearest rate (the map sees the "
           "motion once a revolution, so it cannot tell frequencies apart modulo the spin): at "
           "the drop's step (RK4 2e-4 s, the aerodynamics held over the stages) and at 2.5e-5 s "
           "with them at every stage. Rates in 1/s (negative: decays).\n",
           "| case | mode | frequency Hz | rate, continuous | resolution | rate, map 2e-4 s held "
           "| rate, map 2.5e-5 s every stage |", "|---|---|---:|---:|---:|---:|---:|"]
    worst = [0.0, 0.0]  # the largest relative difference of each map's rates from the continuous
    for label, case in STABILITY_CASES:
        name, *ov = case or (label,)
        p = load_params(name, list(ov))
        s = steady_branches(p, with_stability=False)[0][0]
        lin = linear_stability(p, s)
        drop = by_revolution(p, s)
        fine = by_revolution(p, s, dt=2.5e-5, hold=False)
        spin_hz = units.rad_s_to_hz(s.spin_rate)
        for m in lin.modes[:3]:
            cells = []
            for j, rev in enumerate((drop, fine)):
                seen = seen_once_a_revolution(m.frequency, spin_hz)
                near = sorted((x for x in rev.modes if abs(seen - x.frequency) <= 0.02),
                              key=lambda x: abs(x.rate - m.rate))
                cells.append(f"{near[0].rate:+.5f}" if near else "none at this frequency")
                worst[j] = max(worst[j], abs(near[0].rate / m.rate - 1) if near else math.inf)
            out.append(f"| {label} | {m.label} | {m.frequency:.2f} | {m.rate:+.5f} | "
                       f"{lin.resolution:.1e} | {cells[0]} | {cells[1]} |")
    out.append("")
    out.append("With the cords' own damping (`model.cord_damping_ratio`, docs/model.md) the "
               "least damped modes are flight modes. Their rates from the drop's map at its own "
               f"step, with the hold, differ from the continuous ones by {100 * worst[0]:.2g} % "
               f"at most, and at an eighth of the step with the aerodynamics at every stage by "
               f"{100 * worst[1]:.2g} % (`tests/test_stability.py` holds the latter to 3e-3 "
               "1/s). On undamped cords (`model.cord_damping_ratio = 0`) the cords' modes, at "
               "hundreds of Hz, are the least damped, and the drop's step damps them: "
               "`docs/performance.md`, \"The transient\".\n")
    return out


def drop_sections() -> list[str]:
    """The three ways to the steady state of each Table-1 model (drops: about a minute)."""
    out = ["## 1. Three ways to one answer\n",
           "Each Table-1 model solved by the paper's iteration and by Newton on MuJoCo's "
           "residuals (each from its own cold start), and dropped in MuJoCo from release until "
           "lunar rotation (default drop options). Targets: the two Newtons agree within 1e-6, "
           "the drop within 0.5 %.\n",
           "| model | ours, the paper's iteration: sink ft/s, spin Hz, cone deg | MuJoCo "
           "Newton, largest relative "
           "difference | drop: time to lunar rotation | drop, largest relative difference | "
           "least damped mode of the steady state |",
           "|---|---|---:|---:|---:|---|"]
    notes = []
    for name in TABLE1:
        p = load_params(name)
        a = steady_state(p, method="paper")
        b = steady_state(p, method="mujoco")
        d = run_drop(p, DropOptions(duration=90.0), progress=False)
        if not (a.converged and b.converged):
            out.append(f"| {name} | {a.status} | {b.status} | - | - | - |")
            continue
        newton = max(abs(x - y) / abs(y) for x, y in zip(_descent(b), _descent(a)))
        if d.converged:
            drop = max(abs(x - y) / abs(y) for x, y in
                       zip((units.m_s_to_ft_s(d.sink_rate), units.rad_s_to_hz(d.spin_rate),
                            math.degrees(d.cone_angle)), _descent(a)))
            dtext, ttext = f"{drop:.2e}", f"{d.time_to_steady:.1f} s"
        elif d.last_window is not None:  # not settled: how near its last window is
            w = d.last_window
            near = max(abs(x - y) / abs(y) for x, y in
                       zip((units.m_s_to_ft_s(w[0]), units.rad_s_to_hz(w[1]), math.degrees(w[2])),
                           _descent(a)))
            dtext = f"{near:.2e} (last window)"
            notes.append((name, d))
            ttext = f"not in {d.sim_time:.0f} s ({d.reason})"
        else:
            dtext, ttext = str(d.status), "-"
        sink, spin, cone = _descent(a)
        mode = "-"
        if a.stability is not None:
            least = a.stability.least_damped
            mode = f"{least.describe()} (rates resolved to {a.stability.resolution:.1e} 1/s)"
        out.append(f"| {name} | {sink:.2f}, {spin:.2f}, {cone:.2f} | {newton:.1e} | {ttext} | "
                   f"{dtext} | {mode} |")
    out.append("")
    out.append("The least damped mode comes from the equations of motion linearized in the axes "
               "that turn with the wing (`steady/linear.py`): an eigenvalue each, its rate and its "
               "true frequency, with no integrator inside. The resolution beside it is measured "
               "(the rates of two finite-difference Jacobians, one with half the perturbations): a "
               "mode whose rate lies within it is marginal. A growth slower than an e-fold in "
               f"{1 / NEUTRAL_RATE:.0f} s counts as neutral (`NEUTRAL_RATE`; a state with one is "
               "stable, marked marginal).\n")
    out += _stability_convergence()
    for name, d in notes:
        out.append(f"{name}: the drop is not in lunar rotation by the drop's tolerances after "
                   f"{d.sim_time:.0f} s; its message: \"{d.message}\". Its last window's "
                   "means are in the table.\n")
    return out


def validation_page() -> str:
    head = ["# Validation: our answers against the paper and against each other", "",
            "Generated by `python docs/generate.py validation` from the code as it is (the "
            "steady parts are checked to be current by `tests/test_docs.py`), with the figure "
            f"`docs/figures/{INERTIA_STEM}.png`. Numbers in the paper's units. Every paper "
            "number quoted here is from the paper's text, tables or figure labels, named where "
            "it is used.", ""]
    return "\n".join(head + drop_sections() + steady_sections())


# --- model.md ---------------------------------------------------------------------------------
def model_values() -> dict[str, str]:
    """The numbers of docs/model.md, by placeholder."""
    v: dict[str, str] = {"defaults": format_defaults().rstrip()}
    r = steady_state(load_params("model-5lb"), with_stability=False)
    w = r.q[:3]
    v["phi_5lb"] = (f"phi1 = {math.degrees(r.phi_angle):.1f} deg with omega = "
                    f"({w[0]:.2f}, {w[1]:.2f}, {w[2]:.2f}) rad/s")
    table, _ = samara_section("tn3361")
    cps = []
    for a in (5, 10, 20, 30, 45, 90):
        cl, cd, cm = table[:, a + 180]
        ra = math.radians(a)
        cn = cl * math.cos(ra) + cd * math.sin(ra)
        cps.append(f"{100 * (0.75 - cm / cn):.0f} % at {a} deg")
    v["cp"] = ", ".join(cps)
    a_values, clamps, branches = [], [], []
    for name in TABLE1 + ("design-b",):
        if name == "design-b":
            p = load_params(name, ["wing.span_in=10", "wing.tip_mass_lbm=0.15",
                                   "wing.tip_cg_pct_chord=20"])
        else:
            p = load_params(name)
        hd = p.body_height / p.body_diameter
        if hd < 1.0:
            clamps.append(f"{name} (H/D = {hd:.3f})")
        if name == "design-b":
            continue
        s = steady_state(p, with_stability=False)
        a_values.append(f"{s.inflow / s.sink_rate:.3f} ({name})")
        states, _ = steady_branches(p)
        branches.append(f"{name}: " + "; ".join(
            f"{units.rad_s_to_hz(x.spin_rate):.2f} Hz {x.branch} "
            f"({'stable' if x.stability.stable else 'unstable'})" for x in states))
    v["inflow_a"] = ", ".join(a_values)
    v["clamp"] = ", ".join(clamps)
    v["branches"] = "; ".join(branches) + "."
    v["lift_capacity"] = "\n".join(_lift_capacity_rows())
    v["choices"] = _script_output("model_choices.py", "--table-only")
    v["cords"] = _cord_modes()
    o = DropOptions()
    v["rel_tol"] = f"{o.rel_tol:g}"
    v["cone_tol"] = f"{math.degrees(o.cone_tol):g}"
    v["spread_spin"] = f"{100 * SPREAD_SPIN:g} %"
    v["spread_cone"] = f"{math.degrees(SPREAD_CONE):g}"
    return v


def _lift_capacity_rows() -> list[str]:
    """docs/model.md section 8: each built-in's weight against the torque-free maximum and the
    lift-capacity bound at its own steady sink, spin and cone."""
    from samara_mj.studies.design import lift_capacity, torque_free_lift

    rows = ["| model | weight lbf | torque-free maximum lbf | bound lbf | bound / torque-free |",
            "|---|---:|---:|---:|---:|"]
    for name in TABLE1:
        p = load_params(name)
        s = steady_state(p, with_stability=False)
        most = lift_capacity(p, s.sink_rate, s.spin_rate, p.span)
        free = torque_free_lift(p, s.sink_rate, s.spin_rate, s.cone_angle, p.span)
        rows.append(f"| {name} | {units.n_to_lbf(p.weight):.2f} | {units.n_to_lbf(free.total):.2f} "
                    f"| {units.n_to_lbf(most.total):.2f} | {most.total / free.total:.2f} |")
    return rows


def _script_output(name: str, *args: str) -> str:
    r = subprocess.run([sys.executable, str(BENCHMARKS / name), *args],
                       capture_output=True, text=True, check=True, cwd=DOCS.parent)
    return "\n".join(ln for ln in r.stdout.splitlines() if not ln.startswith("<!--")).strip()


def _cord_modes() -> str:
    spec = importlib.util.spec_from_file_location("cord_frequency",
                                                  BENCHMARKS / "cord_frequency.py")
    mod = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(BENCHMARKS))  # the script imports its neighbour _machine.py
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(BENCHMARKS))
    parts = []
    for name in TABLE1:
        f = float(np.max(mod.cord_modes(load_params(name))))
        parts.append(f"{f:.0f} Hz ({name}, omega dt = {2 * math.pi * f * 2e-4:.2f})")
    return ", ".join(parts)


def model_page() -> str:
    text = (DOCS / "model.in.md").read_text()
    values = model_values()
    for key, value in values.items():
        text = text.replace("{{" + key + "}}", value)
    if "{{" in text:
        raise RuntimeError(f"docs/model.in.md: unfilled placeholder near "
                           f"{text[text.index('{{'):text.index('{{') + 30]!r}")
    return text


# --- performance.md ---------------------------------------------------------------------------
#: the benchmark scripts whose output performance.md shows, with their arguments
PERFORMANCE = {"drop": ("drop.py",), "recording": ("recording.py",), "steady": ("steady.py",),
               "sweep": ("sweep.py",), "batch": ("batch.py",), "dispersion": ("dispersion.py",),
               "startup": ("startup.py",), "time_step": ("time_step.py",),
               "transient": ("transient.py",)}


def performance_page() -> str:
    text = (DOCS / "performance.in.md").read_text()
    for key, (script, *args) in PERFORMANCE.items():
        print(f"running benchmarks/{script} ...", flush=True)
        text = text.replace("{{" + key + "}}", _script_output(script, *args))
    return text


# --- dispersion.md ------------------------------------------------------------------------------
def dispersion_page() -> str:
    out_dir = DOCS / "dispersion"
    out_dir.mkdir(exist_ok=True)
    p = load_params("model-5lb")
    lines = ["## Two studies of model-5lb", ""]
    studies = [
        ("tolerances", ds.Study(p, varies=(ds.parse_vary("wing.tip_mass_lbm=normal:0.1065:0.002"),
                                          ds.parse_vary("wing.span_in=normal:7.5:0.05"),
                                          ds.parse_vary("wing.tip_cg_pct_chord=uniform:23:27"),
                                          ds.parse_vary("release.spin_hz=pct:30")),
                                n=64, seed=1, budget=units.ft_to_m(1500.0)),
         "build tolerances and the release spin, still air"),
        # from a tumble, lunar rotation takes tens of seconds and thousands of feet: released
        # high, with time for it
        ("tumble", ds.Study(p, varies=(ds.parse_vary("wing.tip_mass_lbm=pct:2"),
                                       ds.parse_vary("release.altitude_ft=30000")),
                            n=64, seed=2, release="tumble", duration=90.0,
                            budget=units.ft_to_m(10000.0)),
         "a tumbling release: random attitude, rates up to 2 Hz, released at 30,000 ft (one "
         "sample's drop, for the Rerun viewer: add --record INDEX)"),
    ]
    per_drop: list[float] = []
    for stem, study, words in studies:
        t0 = time.perf_counter()
        budget_ft = units.m_to_ft(study.budget)
        result = ds.run_study(study, progress=False)
        summary = ds.summarize(result)
        ds.write_all(result, summary, out_dir, stem)
        for kind in ("samples.csv", "samples.parquet", "summary.json"):
            (out_dir / f"{stem}-{kind}").unlink()  # the pictures stay; the data are re-made
        d = ds.summary_dict(result, summary)
        lines.append(f"### {words[0].upper()}{words[1:]}\n")
        lines.append(f"`samara dispersion model-5lb --n {study.n} --seed {study.seed} "
                     + " ".join(f"--vary {v.key}={v.spec()}" for v in study.varies)
                     + (" --release tumble" if study.release == "tumble" else "")
                     + (f" --duration {study.duration:g}" if study.duration != 40.0 else "")
                     + f" --altitude-budget-ft {budget_ft:.0f}`"
                     f" ({time.perf_counter() - t0:.0f} s on this machine).\n")
        lines.append(f"- in lunar rotation: {summary.reached:.0%}; within {budget_ft:.0f} ft of "
                     "the release: "
                     f"{summary.within_budget:.0%}; not: "
                     + (", ".join(f"{n} {why}" for why, n in summary.reasons.items()) or "none"))
        lines.append("- outcome classes, each with its 95 % bootstrap interval ("
                     f"{ds.summary.BOOTSTRAP_RESAMPLES} resamples): " + ", ".join(
                         f"{name} {sh.fraction:.0%} ({sh.lo:.0%} to {sh.hi:.0%})"
                         for name, sh in summary.outcomes.items()))
        if study.release == "tumble":  # where the samples that did not settle are at the end
            tumbling = [r for r in result.results if r.reason == "tumble"]
            tilts = sorted(math.degrees(r.last_cone) for r in tumbling if r.last_cone is not None)
            rates = sorted(r.revolutions / r.sim_time for r in tumbling if r.sim_time > 0)
            if tilts:
                lines.append(f"- the {len(tilts)} tumbling samples end with the centerbody "
                             f"{tilts[0]:.0f} to {tilts[-1]:.0f} deg from the vertical (median "
                             f"{tilts[len(tilts) // 2]:.0f}) and still turning "
                             f"{rates[0]:.1f} to {rates[-1]:.1f} revolutions a second on average:"
                             " another motion than lunar rotation, which a tumbling release can "
                             "fall into and stay in")
        for col in ("time_to_steady_s", "altitude_lost_ft", "sink_rate_ft_s", "spin_rate_hz",
                    "cone_angle_deg"):
            st = d["stats"].get(col)
            if st:
                lines.append(f"- {col}: mean {st['mean']:.4g}, sd {st['sd']:.3g}, 5-95 % "
                             f"{st['p5']:.4g} to {st['p95']:.4g}")
        sens = d["sensitivity"]
        for col in ("sink_rate_ft_s", "spin_rate_hz", "altitude_lost_ft"):
            by_key = sens["indices"].get(col) or {}
            if by_key:
                ranked = sorted(by_key.items(), key=lambda kv: -abs(kv[1] or 0.0))
                lines.append(f"- what drives {col} (Spearman rank correlation): "
                             + ", ".join(f"{k} {v:+.2f}" for k, v in ranked if v is not None))
        lines.append("")
        lines.append(f"![altitude to lunar rotation](dispersion/{stem}-altitude.png)\n")
        lines.append(f"![spread of the outputs](dispersion/{stem}-histograms.png)\n")
        per_drop.append(result.wall_s / study.n)
    text = (DOCS / "dispersion.in.md").read_text()
    s = ds.SETTLE
    capacity = "\n".join(_capacity(p, per_drop)).rstrip()
    values = {"studies": "\n".join(lines).rstrip(), "capacity": capacity,
              "study_keys": ", ".join(f"`{k}`" for k in sorted(ds.STUDY_KEYS)),
              "rel_tol": f"{100 * s['rel_tol']:g} %", "cone_tol": f"{math.degrees(s['cone_tol']):g}",
              "spread_spin": f"{100 * s['spread_spin']:g} %",
              "spread_cone": f"{math.degrees(s['spread_cone']):g}"}
    for key, value in values.items():
        text = text.replace("{{" + key + "}}", value)
    return text


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def _capacity(p, per_drop: list[float]) -> list[str]:
    """How large a study one machine holds: the plan's memory per sample, a drop in flight's
    memory, the time per drop (measured here)."""
    study = ds.Study(p, varies=(ds.parse_vary("wing.tip_mass_lbm=pct:3"),
                                ds.parse_vary("release.spin_hz=pct:20"),
                                ds.parse_vary("wind.w20_ft_s=10")), n=2000)
    tracemalloc.start()
    plan = ds.samples(study)
    per_sample = tracemalloc.get_traced_memory()[0] / len(plan)
    tracemalloc.stop()
    del plan
    before = _rss_mb()
    k = 256
    run_batch([DropCase(p, DropOptions(duration=0.01))] * k, nthread=default_threads(),
              progress=False)
    per_flight = (_rss_mb() - before) / k
    cores = default_threads()
    gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    t = per_drop[0]   # the still-air release: drops that stop at lunar rotation
    return [
        "## How large a study one machine holds\n",
        f"Measured on this machine ({cores} cores, {gib:.0f} GiB):",
        f"- the plan holds every sample's configuration and release: {per_sample / 1e3:.1f} kB a "
        f"sample, so a million samples take {per_sample * 1e6 / 2**30:.1f} GiB;",
        f"- a drop in flight (its MuJoCo model and state) takes {per_flight:.2f} MB; each local "
        f"worker process keeps {ds.run.SLOTS_PER_THREAD} in flight ({cores} workers: "
        f"{ds.run.SLOTS_PER_THREAD * cores * per_flight:.0f} MB besides the processes "
        "themselves), refilling each slot as its drop finishes;",
        f"- a drop to lunar rotation costs {t:.2f} s of wall time in a study (the first "
        f"study above, on {cores} worker processes), so 1,000 drops take about {1000 * t / 60:.0f} min here; a Dask "
        "cluster divides that by its cores (each task a chunk of 64 drops).",
        "",
        "Memory is not what limits a study on one machine; time is.", ""]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pages", choices=("validation", "model", "performance", "dispersion", "all"),
                    nargs="*", default=["all"], help="the pages to make (default all)")
    a = ap.parse_args(argv)
    pages = {"validation", "model", "performance", "dispersion"} if "all" in a.pages \
        else set(a.pages)
    if "validation" in pages:
        (DOCS / "validation.md").write_text(validation_page() + "\n")
        inertia_figure(FIGURES / f"{INERTIA_STEM}.png", FIGURES / f"{INERTIA_STEM}.csv")
        print(f"wrote docs/validation.md, docs/figures/{INERTIA_STEM}.png and .csv")
    if "model" in pages:
        (DOCS / "model.md").write_text(model_page())
        print("wrote docs/model.md")
    if "performance" in pages:
        (DOCS / "performance.md").write_text(performance_page())
        print("wrote docs/performance.md")
    if "dispersion" in pages:
        (DOCS / "dispersion.md").write_text(dispersion_page() + "\n")
        print("wrote docs/dispersion.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
