"""The computed curves of the paper's Figs. 6-14: one command, nine sweeps, CSV + PNG + index.

Each figure of the paper plots sink rate, spin rate and cone angle against one wing parameter for
one Table-1 model (the captions say which; the plots themselves, with the test points, did not
survive, see the paper's note). The ranges are ours, chosen as a reader of the paper would expect
(the values of Table 1 and the captions inside them) and written into every CSV header and plot
title: tip-mass c.g. 15-45 % chord, span 4-12 in, tip mass 1-6 % of the centerbody mass.

Every curve is a continuation (:mod:`samara_mj.studies.sweep`) that starts with a cold steady
solve at the model's nominal value (Table 1 / the caption) and walks outward both ways, so that it
follows the branch of solutions the nominal configuration is on; where that branch ends, the cold
search finds the stable state a release reaches (a jump, drawn unjoined); points with no steady
state are marked, not dropped. The stability of every point is computed and shown (unstable
points hollow and red: the Newton converged there, but a release does not keep that state). The
nine sweeps run together on local processes (or a Dask cluster), and give the same numbers either
way.

Reproduce with ``samara figures --out DIR`` (or :func:`figures`).
"""
from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from samara_mj.core.config import axis_label
from samara_mj.core.files import write_set
from samara_mj.studies.stops import PARTIAL, STOPS, keep_partial
from samara_mj.studies.sweep import execute, plan
from samara_mj.studies.sweep.plot import plot_png
from samara_mj.studies.sweep.write import csv_text, json_text

#: Table 1 centerbody mass of the 5 lb model, lbm (the captions give tip masses as % of it)
M1_5LB = 4.63


@dataclass(frozen=True)
class FigureSpec:
    """One figure: paper number, caption (as printed), configuration, fixed overrides, the varied
    key and its range (config units), the nominal value the continuation starts from, and a note
    on the choices made."""

    number: int
    caption: str
    source: str
    overrides: tuple[str, ...]
    key: str
    start: float
    stop: float
    n: int
    nominal: float
    note: str

    @property
    def stem(self) -> str:
        return f"fig{self.number:02d}"

    @property
    def title(self) -> str:
        return (f"Fig. {self.number} ({self.caption}): {axis_label(self.key)} {self.start:g} to "
                f"{self.stop:g} ({self.n} points; range ours), continuation from {self.nominal:g}")


CG = ("wing.tip_cg_pct_chord", 15.0, 45.0, 31)
SPAN = ("wing.span_in", 4.0, 12.0, 33)
MASS = ("wing.tip_mass_lbm", 0.01 * M1_5LB, 0.06 * M1_5LB, 26)

FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec(6, "1.5 lb model, 7.1 in. span", "model-1.5lb", ("wing.span_in=7.1",), *CG, 25.0,
               "m2 0.075 lbm (Table 1); c.g. 15-45 % chord around Table 1's 25 %"),
    FigureSpec(7, "1.5 lb model, 8.1 in. span", "model-1.5lb", ("wing.span_in=8.1",), *CG, 25.0,
               "m2 0.075 lbm (Table 1); c.g. 15-45 % chord around Table 1's 25 %"),
    FigureSpec(8, "5 lb model, 2.3% tip mass", "model-5lb",
               (f"wing.tip_mass_lbm={0.023 * M1_5LB!r}",), *SPAN, 7.5,
               "m2 = 0.023 m1 = 0.1065 lbm; c.g. 25 % (Table 1); spans 4-12 in around the 5 and "
               "7.5 in of Figs. 10-11"),
    FigureSpec(9, "5 lb model, 4.2% tip mass", "model-5lb",
               (f"wing.tip_mass_lbm={0.042 * M1_5LB!r}",), *SPAN, 7.5,
               "m2 = 0.042 m1 = 0.1945 lbm; c.g. 25 % (Table 1); spans 4-12 in"),
    FigureSpec(10, "5 lb model, 5 in. span", "model-5lb", ("wing.span_in=5",), *MASS,
               0.023 * M1_5LB, "tip mass 1-6 % of m1 = 4.63 lbm (0.046-0.278 lbm), around the "
               "2.3 and 4.2 % of Figs. 8-9; c.g. 25 %"),
    FigureSpec(11, "5 lb model, 7.5 in. span", "model-5lb", ("wing.span_in=7.5",), *MASS,
               0.023 * M1_5LB, "tip mass 1-6 % of m1 = 4.63 lbm (0.046-0.278 lbm); c.g. 25 %"),
    FigureSpec(12, "8 lb model, 10 in. span", "model-8lb",
               ("wing.span_in=10", "wing.tip_mass_lbm=0.195"), *CG, 25.0,
               "m2 0.195 lbm (Table 1, paired with the 10 in span); c.g. 15-45 %"),
    FigureSpec(13, "8 lb model, 7.5 in. span", "model-8lb",
               ("wing.span_in=7.5", "wing.tip_mass_lbm=0.105"), *CG, 25.0,
               "m2 0.105 lbm (Table 1 pairs it with the 7.5 in span); c.g. 15-45 %"),
    FigureSpec(14, "17 lb model", "model-17lb", (), *CG, 26.0,
               "span 14 in, m2 0.173 lbm (Table 1); c.g. 15-45 % around Table 1's 26 %"),
)


def plans(specs: Sequence[FigureSpec] = FIGURES, *, method: str = "paper"):
    """The sweeps of the figures (validated plans; stability at every point)."""
    return [plan(s.source, list(s.overrides), [(s.key, s.start, s.stop, s.n)], method=method,
                 title=s.title, start_value=s.nominal, stability="all") for s in specs]


def figures(out_dir, *, workers: int | None = None, dask_address=None, progress=None,
            method: str = "paper", specs: Sequence[FigureSpec] = FIGURES) -> list[Path]:
    """Compute the nine figures and write figNN.csv, figNN.png, figNN.json and index.html under
    out_dir, as one set (all or none). Returns the paths written (CSV and PNG of each figure,
    then the index).

    Stopped by Ctrl-C or a stop signal, or by a lost worker, the figures write what finished
    as a partial set of its own (figNN-partial.csv, .png, .json of each figure with a point
    solved, and index-partial.html), never over a whole set, and raise the stop again, its line
    saying where."""
    out = Path(out_dir)
    try:
        results = execute(plans(specs, method=method), workers=workers,
                          dask_address=dask_address, progress=progress, label="figures")
    except STOPS as err:
        partial = err.partial
        keep_partial(err, sum(r.n_points for r in partial), "point",
                     lambda: str(_write(out, specs, partial, PARTIAL)[-1]))
        raise
    return _write(out, specs, results, "")


def _write(out: Path, specs, results, suffix: str) -> list[Path]:
    """The figures' files as one set: CSV, PNG and JSON of each figure (of a partial set, each
    figure with a point solved), then the index; returns the CSV and PNG paths and the index."""
    files = []
    for spec, res in zip(specs, results):
        if not res.n_points:
            continue
        stem = f"{spec.stem}{suffix}"
        files.append((out / f"{stem}.csv", csv_text(res)))
        files.append((out / f"{stem}.png", lambda p, r=res: plot_png(r, p)))
        files.append((out / f"{stem}.json", json_text(res)))
    files.append((out / f"index{suffix}.html", _index_html(specs, results, suffix)))
    written = write_set(files, flag="--out")
    return [w for w, (path, _) in zip(written, files) if path.suffix in (".csv", ".png")] + [written[-1]]


def _index_html(specs, results, suffix: str = "") -> str:
    e = html.escape
    parts = ["<!doctype html>", "<html><head><meta charset='utf-8'>",
             "<title>samara_mj: computed curves of Crimi's Figs. 6-14</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
             "figure{display:inline-block;width:520px;vertical-align:top;margin:8px}"
             "img{width:100%}figcaption{font-size:13px}</style></head><body>",
             "<h1>Computed steady descent, the paper's Figs. 6-14</h1>",
             "<p>Sink rate, spin rate and cone angle against the parameter each caption varies, "
             "computed by the paper's iteration (continuation from the nominal value both ways). "
             "The ranges are ours (the paper's plots did not survive). Circles: low-alpha "
             "branch; squares: stalled branch (tip angle of attack above 15 deg); hollow red "
             "markers on a dotted line: unstable, a steady state a release does not keep (in the "
             "CSV converged=true, stable=false: read the stable column before using a point); "
             "red crosses: no steady state found (kept in the CSV as converged=false); "
             "a jump to another branch is not joined. Reproduce with "
             "<code>samara figures --out DIR</code>.</p>"]
    stopped = next((r.stopped for r in results if r.stopped), "")
    if stopped:
        parts.append(f"<p><b>A partial set</b>: the run was stopped ({e(stopped)}); each figure "
                     "shows the points solved before, and a figure without one is left "
                     "out.</p>")
    for spec, res in zip(specs, results):
        stem = f"{spec.stem}{suffix}"
        caption = (f"<b>Fig. {spec.number}</b>: {e(spec.caption)}. Varied "
                   f"{e(axis_label(spec.key))} (<code>{e(spec.key)}</code>) "
                   f"{spec.start:g}-{spec.stop:g} ({spec.n} points); {e(spec.note)}. ")
        if not res.n_points:
            parts.append(f"<figure><figcaption>{caption}Not computed: stopped before any point "
                         "was solved.</figcaption></figure>")
            continue
        counted = (f"{res.n_points - res.n_failed} of {res.n_points} converged" if not res.stopped
                   else f"{res.n_points} of {res.n_planned} points solved, "
                        f"{res.n_points - res.n_failed} converged")
        parts.append(
            f"<figure><a href='{stem}.png'><img src='{stem}.png' alt='Fig. {spec.number}'>"
            f"</a><figcaption>{caption}{counted}. "
            f"<a href='{stem}.csv'>CSV</a> · <a href='{stem}.json'>JSON</a>"
            "</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


__all__ = ["FIGURES", "FigureSpec", "figures", "plans"]
