"""Generate the pages of docs/ whose numbers come from runs of the code: validation.md, model.md
(from the template model.in.md) and dispersion.md (with its pictures under docs/dispersion/).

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
from samara_mj.core.config import config_value, format_defaults, load_params, update_params
from samara_mj.core.tables import samara_section
from samara_mj.sim.batch import DropCase, default_threads, run_batch
from samara_mj.sim.detect import SPREAD_CONE, SPREAD_SPIN
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.steady import steady_branches, steady_state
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
def steady_sections() -> list[str]:
    """The parts of validation.md that steady solves answer (seconds)."""
    out: list[str] = []
    out.append("## 2. Against the paper's own numbers\n")
    out.append("### Table 2, Design A (given as the validation case)\n")
    p = load_params("design-a", [f"{k}={v!r}" for k, v in DESIGN_A.items()])
    rows = ["| kinematics | sink ft/s | spin Hz | cone deg | stability |", "|---|---:|---:|---:|---|"]
    for kin in ("paper", "exact"):
        r = steady_state(update_params(p, {"model.kinematics": kin}))
        s = r if r.converged else (r.branches[0] if r.branches else None)
        if s is None:
            rows.append(f"| {kin} | - | - | - | {r.status} |")
            continue
        sink, spin, cone = _descent(s)
        rows.append(f"| {kin} | {sink:.2f} | {spin:.2f} | {cone:.2f} | "
                    f"{_stability_words(s)} |")
    rows.append(f"| paper (Table 2) | {DESIGN_A_PAPER[0]:.1f} | {DESIGN_A_PAPER[1]:.1f} | "
                f"{DESIGN_A_PAPER[2]:.1f} | not given |")
    out.extend(rows)
    out.append("")
    out.append(
        "The tip rod's transverse inertia is the one input Table 1 and Table 2 do not give, and it "
        "moves the spin strongly (section 4 of docs/model.md). Its default, three times a uniform "
        "rod's (the tip weight as two equal end masses at the cord attachments), is a calibration "
        "on this case: it is the factor that puts Design A on the stalled branch the paper "
        "reports. Sink and spin here are therefore not an independent check; the cone, the "
        "stability and the other cases below are.\n")
    out.append("Design A's inertia factor, against what it gives:\n")
    out.extend(_inertia_rows(p))
    out.append("")
    out.append("### The 8 lb model's 7.5 in wing (the paper's largest difference)\n")
    measured, computed = EIGHT_SHORT_SPIN
    out.append(f"The paper: spin {measured:g} Hz measured, {computed:g} Hz computed. Ours, by "
               "the tip inertia factor (k = 3 is the default, fixed on Design A, not on this "
               "case):\n")
    p8 = load_params("model-8lb", [f"{k}={v!r}" for k, v in EIGHT_SHORT.items()])
    out.extend(_inertia_rows(p8))
    out.append("")
    out.append("The paper's 18 Hz lies between k = 1 and k = 2: its own tip inertia was not the "
               "default's. The measurement (12 Hz) is below all of them, which the paper puts "
               "down to the hand launch and the tunnel control of those runs.\n")
    out.extend(_trend_sections())
    return out


def _inertia_rows(p) -> list[str]:
    """A table of the steady state of p at tip inertia factors k = 1, 2, 3."""
    rows = ["| tip inertia factor k | sink ft/s | spin Hz | cone deg | branch |",
            "|---:|---:|---:|---:|---|"]
    for k in (1.0, 2.0, 3.0):
        r = steady_state(_with_inertia(p, k), with_stability=False)
        if not r.converged:
            rows.append(f"| {k:g} | - | - | - | {r.status} |")
            continue
        sink, spin, cone = _descent(r)
        rows.append(f"| {k:g} | {sink:.2f} | {spin:.2f} | {cone:.2f} | {r.branch} |")
    return rows


def _stability_words(s) -> str:
    stab = s.stability
    if stab is None:
        return "not computed"
    return ("stable" if stab.stable else "unstable") + f" (least damped: {stab.least_damped.describe()})"


def _with_inertia(p, k: float):
    """p with the tip rod's transverse inertia k m2 c^2 / 12."""
    m2 = config_value(p, "wing.tip_mass_lbm") + config_value(p, "model.fabric_mass_lbm") / 2.0
    c = config_value(p, "wing.chord_in")
    return update_params(p, {"model.tip_rod_inertia_lb_in2": k * m2 * c * c / 12.0})


def _figure(name: str) -> list[dict]:
    """The rows of one checked-in figure CSV (samara figures), comment lines skipped."""
    with open(FIGURES / f"{name}.csv", newline="") as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    return list(csv.DictReader(lines))


def _series(rows: list[dict], key: str, out: str) -> list[tuple[float, float]]:
    return [(float(r[key]), float(r[out])) for r in rows
            if r["converged"] == "true" and r[out] not in ("", None)]


def _trend(pairs: list[tuple[float, float]]) -> str:
    if len(pairs) < 2:
        return "too few converged points"
    (x0, y0), (x1, y1) = pairs[0], pairs[-1]
    ys = [y for _, y in pairs]
    word = "rises" if y1 > y0 else "falls"
    return (f"{word} from {y0:.3g} to {y1:.3g} over {x0:g} to {x1:g} (range {min(ys):.3g} to "
            f"{max(ys):.3g})")


def _trend_sections() -> list[str]:
    out = ["### The paper's figures: what its text says, and what we compute\n",
           "The plots of Figs. 6-14 survive only as captions; the text states their trends. The "
           "curves below are the checked-in `docs/figures/` (regenerated by `samara figures`), "
           "over the converged points of each sweep.\n"]
    checks = [
        ("fig06", "wing.tip_cg_pct_chord", "1.5 lb, 7.1 in: the text: \"the observed sharp "
         "drop-off in cone angle and the increase in sink rate with aft c.g. movement are well "
         "reproduced\""),
        ("fig07", "wing.tip_cg_pct_chord", "1.5 lb, 8.1 in: the same trends"),
        ("fig08", "wing.span_in", "5 lb, 2.3 % tip mass, against span: the surviving axis labels "
         "read sink 80-110 ft/s and cone 15-25 deg"),
        ("fig10", "wing.tip_mass_lbm", "5 lb, 5 in span, against tip mass"),
        ("fig12", "wing.tip_cg_pct_chord", "8 lb, 10 in, against the tip c.g."),
        ("fig14", "wing.tip_cg_pct_chord", "17 lb, against the tip c.g."),
    ]
    for fig, key, words in checks:
        try:
            rows = _figure(fig)
        except FileNotFoundError:
            continue
        out.append(f"- **{fig}** ({words}): sink "
                   f"{_trend(_series(rows, key, 'sink_rate_ft_s'))} ft/s; spin "
                   f"{_trend(_series(rows, key, 'spin_rate_hz'))} Hz; cone "
                   f"{_trend(_series(rows, key, 'cone_angle_deg'))} deg; "
                   f"{sum(r['converged'] == 'true' for r in rows)} of {len(rows)} points "
                   "converged.")
    out.append("")
    return out


def drop_sections() -> list[str]:
    """The three ways to the steady state of each Table-1 model (drops: about a minute)."""
    out = ["## 1. Three ways to one answer\n",
           "Each Table-1 model solved by the paper's iteration and by Newton on MuJoCo's "
           "residuals (each from its own cold start), and dropped in MuJoCo from release until "
           "lunar rotation (default drop options). Targets: the two Newtons agree within 1e-6, "
           "the drop within 0.5 %.\n",
           "| model | paper: sink ft/s, spin Hz, cone deg | MuJoCo Newton, largest relative "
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
            mode = f"{least.describe()} (1 - abs mu {1.0 - abs(least.multiplier):.1e} a revolution)"
        out.append(f"| {name} | {sink:.2f}, {spin:.2f}, {cone:.2f} | {newton:.1e} | {ttext} | "
                   f"{dtext} | {mode} |")
    out.append("")
    out.append("The least damped mode comes from the return map over whole revolutions, by finite "
               "differences (`steady/stability.py`): its multiplier mu is resolved to about 3e-5 "
               "(the difference between two CPUs' runs of the same code, "
               "`tests/test_sweep_design.py`). A mode whose 1 - abs mu a revolution is near that "
               "is neutral within the resolution: its decay time (thousands of seconds) is good to "
               "its order of magnitude only, and it could as well grow as slowly; the verdict does "
               "not turn on it, since a growth slower than an e-fold in "
               f"{1 / NEUTRAL_RATE:.0f} s counts as neutral (`NEUTRAL_RATE`, a state with one "
               "is stable, marked marginal).\n")
    for name, d in notes:
        out.append(f"{name}: the drop is not in lunar rotation by the drop's tolerances after "
                   f"{d.sim_time:.0f} s; its message: \"{d.message}\". Its last window's "
                   "means are in the table.\n")
    return out


def validation_page() -> str:
    head = ["# Validation: our answers against the paper and against each other", "",
            "Generated by `python docs/generate.py validation` from the code as it is (the "
            "steady parts are checked to be current by `tests/test_docs.py`). Numbers in the "
            "paper's units. Every paper number quoted here is from the paper's text or tables, "
            "named where it is used.", ""]
    body = drop_sections() + steady_sections()
    tail = ["## 3. What this says", "",
            "- The three methods agree (section 1): the same forces give the same steady state "
            "whether our equations or MuJoCo's dynamics evaluate them, and a drop settles onto "
            "it.",
            "- Against the paper, agreement is as good as the unknown tip inertia allows: the "
            "spin moves with it by tens of percent (Design A, the 8 lb model), while the sink "
            "and the cone move less. The trends the paper's text describes are reproduced where "
            "the sweeps converge.",
            "- Design A's state as the paper gives it is, in our model, unstable: a drop still "
            "settles onto its neighbourhood for tens of seconds (the growth time above), which "
            "the paper's steady analysis could not see.", ""]
    return "\n".join(head + body + tail)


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
    v["choices"] = _script_output("model_choices.py", "--table-only")
    v["cords"] = _cord_modes()
    o = DropOptions()
    v["rel_tol"] = f"{o.rel_tol:g}"
    v["cone_tol"] = f"{math.degrees(o.cone_tol):g}"
    v["spread_spin"] = f"{100 * SPREAD_SPIN:g} %"
    v["spread_cone"] = f"{math.degrees(SPREAD_CONE):g}"
    return v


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
               "startup": ("startup.py",), "time_step": ("time_step.py",)}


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
        print("wrote docs/validation.md")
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
