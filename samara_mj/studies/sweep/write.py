"""Writing a sweep: rows in the user's units, CSV and JSON, the set of files with the plot, and
the table of results a command prints.

The rows are the output edge of a sweep: every point's SI result becomes the dict of
:func:`samara_mj.studies.report.state_dict` (None for every number where the point did not
converge: marked, never filled), with the varied keys, the warm start and the jump flag.

The CSV is a plain table, its header row first, that any CSV reader takes as it is; what the
sweep was (its title, configuration, method, ranges, counts and how to read the columns) is in
the JSON written beside it.
"""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

from samara_mj.core import units
from samara_mj.core.files import write_set
from samara_mj.studies.report import state_dict

from . import plot
from .run import SweepResult

#: keys of a point that differ from run to run (times), left out when comparing runs
TIMING_KEYS = ("wall_s", "cpu_s", "stability_wall_s")
#: columns of the CSV after the varied keys
CSV_COLUMNS = ("converged", "status", "branch", "stable", "least_damped_mode",
               "least_damped_multiplier_abs", "sink_rate_ft_s", "spin_rate_hz",
               "cone_angle_deg", "flap_angle_deg", "tip_twist_deg", "tip_alpha_deg",
               "phi_angle_deg", "tip_speed_ratio", "inflow_ft_s", "thrust_lbf",
               "normal_force_z1_lbf", "iterations", "function_evaluations", "residual_norm",
               "warm_from", "jump", "message")
#: how to read the CSV's columns (written in the JSON beside it)
CSV_NOTES = {
    "units": "in the column names (paper units)",
    "not_converged": "converged=false and empty numbers: marked, never filled",
    "jump": "jump=true: on another branch than the point it continues from",
    "stable": "stable=false: a steady state a release does not keep",
}
#: a results table longer than this shows its first and last TABLE_ENDS rows
TABLE_ROWS, TABLE_ENDS = 40, 10


def rows(result: SweepResult, *, modes: int | None = 3) -> list[dict[str, Any]]:
    """One dict per grid point (C order): index, the varied keys, state_dict's numbers (user
    units), status and message, counts, warm_from, jump and cpu_s."""
    out = []
    for pt in result.points:
        r = pt.result
        d: dict[str, Any] = {"index": pt.index}
        for key in result.keys:
            d[key] = result.value(pt.index, key)
        d.update(converged=r.converged, status=r.status.value, message=r.message)
        d.update(state_dict(r, modes=modes))
        st = d.get("stability")
        d["least_damped_mode"] = st["least_damped"]["label"] if st else None
        d["least_damped_multiplier_abs"] = st["least_damped"]["multiplier_abs"] if st else None
        d.update(iterations=int(r.iterations), function_evaluations=int(r.nfev),
                 residual_norm=float(r.residual_norm) if r.converged else None,
                 warm_from=pt.warm_from, jump=pt.jump, cpu_s=pt.cpu_s, wall_s=r.wall_s)
        out.append(d)
    return out


def to_dict(result: SweepResult) -> dict[str, Any]:
    """The whole sweep as one JSON-ready dict (None for missing numbers): what it was (title,
    configuration, overrides, method, the varied keys and their ranges, the stability computed),
    the counts, how to read the CSV's columns, and every point. A sweep that ended early also
    says so ("partial", "stopped") and how many points its grid has ("n_planned")."""
    d = {
        "name": result.name, "source": result.source, "overrides": list(result.overrides),
        "method": result.method, "title": result.title, "keys": list(result.keys),
        "values": [list(v) for v in result.values], "shape": list(result.shape),
        "varied": [{"key": k, "start": v[0], "stop": v[-1], "points": len(v)}
                   for k, v in zip(result.keys, result.values)],
        "n_points": result.n_points, "n_failed": result.n_failed,
        "chunk_points": result.chunk_points, "start_value": result.start_value,
        "stability": result.stability, "backend": result.backend, "workers": result.workers,
        "wall_s": result.wall_s,
        "csv": {"columns": list(result.keys) + list(CSV_COLUMNS), "notes": dict(CSV_NOTES)},
    }
    if result.stopped:  # the points solved before the sweep ended, not the whole grid
        d.update(partial=True, stopped=result.stopped, n_planned=result.n_planned)
    d["points"] = rows(result)
    return d


def without_timing(points: list[dict]) -> list[dict]:
    """Rows without their times: equal between runs of the same sweep."""
    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if k not in TIMING_KEYS}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return v
    return [strip(pt) for pt in points]


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def csv_text(result: SweepResult) -> str:
    """The table as CSV: a header row (the varied keys, then CSV_COLUMNS), one row per point;
    empty cells where a point has no value (not converged)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(result.keys) + list(CSV_COLUMNS))
    for d in rows(result):
        w.writerow([_cell(d[k]) for k in result.keys] + [_cell(d.get(c)) for c in CSV_COLUMNS])
    return buf.getvalue()


def results_table(result: SweepResult, *, limit: int = TABLE_ROWS,
                  ends: int = TABLE_ENDS) -> list[str]:
    """The points as lines of a table: the varied values, sink ft/s, spin Hz, cone deg and the
    status (with "jump" where a point is on another branch than its neighbour). More than
    `limit` points: the first and last `ends` rows, and a line counting those between."""
    keys = list(result.keys)
    widths = [max(len(k), 10) for k in keys]
    head = ("  " + "  ".join(f"{k:>{w}s}" for k, w in zip(keys, widths))
            + f"  {'sink ft/s':>10s}  {'spin Hz':>9s}  {'cone deg':>9s}  status")

    def line(pt) -> str:
        r = pt.result
        nums = [(units.m_s_to_ft_s(r.sink_rate), 10), (units.rad_s_to_hz(r.spin_rate), 9),
                (units.rad_to_deg(r.cone_angle), 9)]
        cells = [f"{v:>{w}.4g}" if r.converged else f"{'-':>{w}s}" for v, w in nums]
        status = r.status.value + (" (unstable)" if r.converged and r.stable is False else "")
        status += ", jump" if pt.jump else ""
        return ("  " + "  ".join(f"{result.value(pt.index, k):>{w}.6g}"
                                 for k, w in zip(keys, widths))
                + "  " + "  ".join(cells) + f"  {status}")

    pts = result.points
    if len(pts) <= limit:
        return [head] + [line(pt) for pt in pts]
    between = len(pts) - 2 * ends
    return ([head] + [line(pt) for pt in pts[:ends]]
            + [f"  ... {between} more points (all of them in the CSV) ..."]
            + [line(pt) for pt in pts[-ends:]])


def json_text(result: SweepResult) -> str:
    return json.dumps(to_dict(result), indent=1, allow_nan=False) + "\n"


def read_csv(path) -> tuple[list[str], list[dict[str, str]]]:
    """(columns, rows as dicts of text) of a CSV written by :func:`csv_text` (also one of the
    earlier format that began with ``#`` lines, which are skipped)."""
    with open(path, encoding="utf-8", newline="") as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    reader = csv.DictReader(lines)
    return list(reader.fieldnames or []), list(reader)


def write_all(result: SweepResult, out_dir, stem: str, *, inputs=()) -> dict[str, Path]:
    """CSV, JSON and PNG of a sweep under out_dir as stem.csv/.json/.png, written as a set
    (all or none); stem must be a plain file name."""
    out = Path(out_dir)
    paths = {"csv": out / f"{stem}.csv", "json": out / f"{stem}.json", "png": out / f"{stem}.png"}
    written = write_set([(paths["csv"], csv_text(result)), (paths["json"], json_text(result)),
                         (paths["png"], lambda p: plot.plot_png(result, p))], inputs=inputs,
                        flag="--out")
    return dict(zip(paths, written))


__all__ = ["CSV_COLUMNS", "CSV_NOTES", "TIMING_KEYS", "csv_text", "json_text", "read_csv",
           "results_table", "rows", "to_dict", "without_timing", "write_all"]
