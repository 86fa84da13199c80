"""Writing a dispersion study: every sample as a row in the user's units (CSV and Parquet), the
summary as JSON, and the pictures (PNG), as one set of files (all or none)."""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from samara_mj.core import units
from samara_mj.core.files import write_set

from . import plot
from .plan import STUDY_KEYS
from .run import DispersionResult, SampleResult
from .summary import OUTPUTS, UNITS, Summary, output

#: keys of the summary that differ from run to run (times, where it ran)
TIMING_KEYS = ("wall_s", "backend", "workers")


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def row(r: SampleResult, keys: list[str], budget: float | None) -> dict[str, Any]:
    """One sample in the user's units: index, the keys' values, the outcome, the outputs."""
    d: dict[str, Any] = {"index": r.index}
    for k in keys:
        d[k] = float(r.values[k])
    d["reached"] = bool(r.reached)
    d["within_budget"] = r.within(budget)
    d["status"] = r.status.value
    d["reason"] = r.reason
    for name in OUTPUTS:
        col, conv = UNITS[name]
        v = output(r, name)
        d[col] = _num(conv(v)) if math.isfinite(v) else None
    d["drift_direction_deg"] = (_num(math.degrees(math.atan2(r.drift[1], r.drift[0])))
                                if r.drift is not None else None)
    d["sim_time_s"] = float(r.sim_time)
    d["revolutions"] = int(r.revolutions)
    d["last_revolution_cone_deg"] = (_num(math.degrees(r.last_cone)) if r.last_cone is not None
                                     else None)
    d["message"] = r.message
    return d


def rows(result: DispersionResult) -> list[dict[str, Any]]:
    keys = [v.key for v in result.study.varies]
    return [row(r, keys, result.study.budget) for r in result.results]


def csv_text(result: DispersionResult) -> str:
    rs = rows(result)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rs[0]), lineterminator="\n")
    w.writeheader()
    for d in rs:
        w.writerow({k: "" if v is None else v for k, v in d.items()})
    return buf.getvalue()


def parquet_writer(result: DispersionResult):
    """A writer of the samples as a Parquet table (the study's plan in its metadata)."""
    rs = rows(result)
    table = pa.Table.from_pylist(rs)
    meta = {b"samara_mj.study": json.dumps(study_dict(result)).encode()}
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **meta})

    def write(path) -> None:
        pq.write_table(table, path)
    return write


def study_dict(result: DispersionResult) -> dict[str, Any]:
    """The plan: configuration, samples, seed, sampling, release, budget, the distributions."""
    s = result.study
    return {
        "name": s.params.name, "n": s.n, "seed": s.seed, "sampling": s.sampling,
        "release": s.release, "method": result.method, "duration_s": s.duration,
        "altitude_budget_ft": None if s.budget is None else units.m_to_ft(s.budget),
        "settle": {"rel_tol": s.settle["rel_tol"],
                   "cone_tol_deg": math.degrees(s.settle["cone_tol"]),
                   "spread_spin": s.settle["spread_spin"],
                   "spread_cone_deg": math.degrees(s.settle["spread_cone"])},
        "vary": {v.key: {"distribution": v.kind, "a": v.a, "b": v.b, "describe": v.describe(),
                         "unit": STUDY_KEYS[v.key][1] if v.key in STUDY_KEYS else None}
                 for v in s.varies},
    }


def summary_dict(result: DispersionResult, summary: Summary) -> dict[str, Any]:
    """The summary in the user's units (JSON)."""
    stats = {}
    for name, st in summary.stats.items():
        col, conv = UNITS[name]
        if st is None:
            stats[col] = None
            continue
        stats[col] = {"n": st.n, "mean": _num(conv(st.mean)), "sd": _num(conv(st.sd)),
                      "min": _num(conv(st.minimum)), "max": _num(conv(st.maximum)),
                      **{f"p{p}": _num(conv(v)) for p, v in st.percentiles.items()}}
    sens: dict[str, Any] = {}
    for name, by_key in summary.sensitivity.items():
        col = UNITS[name][0] if name in UNITS else name
        if summary.sensitivity_method == "sobol":
            sens[col] = {k: {"S1": _num(a), "S1_conf": _num(b), "ST": _num(c), "ST_conf": _num(e)}
                         for k, (a, b, c, e) in by_key.items()}
        else:
            sens[col] = {k: _num(v) for k, v in by_key.items()}
    d = {
        "study": study_dict(result),
        "samples": summary.n,
        "reached_fraction": summary.reached,
        "within_budget_fraction": summary.within_budget,
        "not_reached": summary.reasons,
        "outcomes": {name: {"count": sh.count, "fraction": sh.fraction,
                            "ci95": [sh.lo, sh.hi]} for name, sh in summary.outcomes.items()},
        "stats": stats,
        "sensitivity": {"method": summary.sensitivity_method, "indices": sens,
                        "notes": list(summary.notes)},
        "backend": result.backend, "workers": result.workers, "wall_s": result.wall_s,
    }
    if result.stopped:  # the samples that finished before a stop or a lost worker, not the
        d["partial"], d["stopped"] = True, result.stopped  # whole plan
    if result.agreement is not None:
        a = result.agreement
        d["drop_check"] = {"samples": a.n, "indices": list(a.indices),
                           "max_sink_rel": _num(a.sink), "max_spin_rel": _num(a.spin),
                           "max_cone_deg": _num(math.degrees(a.cone))}
    return d


def json_text(result: DispersionResult, summary: Summary) -> str:
    return json.dumps(summary_dict(result, summary), indent=1, allow_nan=False) + "\n"


def paths(out_dir, stem: str) -> dict[str, Path]:
    """The files a study writes under out_dir."""
    out = Path(out_dir)
    names = {"csv": "samples.csv", "parquet": "samples.parquet", "json": "summary.json",
             **{k: f"{k}.png" for k in plot.PICTURES}}
    return {k: out / f"{stem}-{v}" for k, v in names.items()}


def write_all(result: DispersionResult, summary: Summary, out_dir, stem: str, *,
              inputs=()) -> dict[str, Path]:
    """Every file of the study, written as a set; returns them by kind."""
    where = paths(out_dir, stem)
    files = [(where["csv"], csv_text(result)), (where["parquet"], parquet_writer(result)),
             (where["json"], json_text(result, summary))]
    for kind in plot.PICTURES:
        files.append((where[kind], lambda p, k=kind: plot.save(result, summary, k, p)))
    written = write_set(files, inputs=inputs, flag="--out")
    return dict(zip(where, written))


__all__ = ["TIMING_KEYS", "csv_text", "json_text", "parquet_writer", "paths",
           "row", "rows", "study_dict", "summary_dict", "write_all"]
