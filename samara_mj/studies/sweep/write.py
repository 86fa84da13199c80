"""Writing a sweep: rows in the user's units, CSV and JSON, and the set of files with the plot.

The rows are the output edge of a sweep: every point's SI result becomes the dict of
:func:`samara_mj.studies.report.state_dict` (None for every number where the point did not
converge: marked, never filled), with the varied keys, the warm start and the jump flag.
"""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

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
    """The whole sweep as one JSON-ready dict (None for missing numbers)."""
    return {
        "name": result.name, "source": result.source, "overrides": list(result.overrides),
        "method": result.method, "title": result.title, "keys": list(result.keys),
        "values": [list(v) for v in result.values], "shape": list(result.shape),
        "n_points": result.n_points, "n_failed": result.n_failed,
        "chunk_points": result.chunk_points, "start_value": result.start_value,
        "stability": result.stability, "backend": result.backend, "workers": result.workers,
        "wall_s": result.wall_s, "points": rows(result),
    }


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
    """The table as CSV: ``#`` comment lines (title, configuration, method, ranges, units), a
    header row, one row per point; empty cells where a point has no value (not converged)."""
    buf = io.StringIO()
    buf.write(f"# {result.title}\n")
    buf.write(f"# configuration {result.source} ({result.name}); fixed overrides: "
              f"{', '.join(result.overrides) or 'none'}; method {result.method}; stability "
              f"computed: {result.stability}\n")
    for k, v in zip(result.keys, result.values):
        buf.write(f"# varied {k}: {v[0]!r} to {v[-1]!r}, {len(v)} points\n")
    buf.write(f"# {result.n_points} points, {result.n_failed} not converged (converged=false, "
              "empty numbers: marked, never filled); units in the column names (paper units); "
              "jump=true: on another branch than the point it continues from\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(result.keys) + list(CSV_COLUMNS))
    for d in rows(result):
        w.writerow([_cell(d[k]) for k in result.keys] + [_cell(d.get(c)) for c in CSV_COLUMNS])
    return buf.getvalue()


def json_text(result: SweepResult) -> str:
    return json.dumps(to_dict(result), indent=1, allow_nan=False) + "\n"


def read_csv(path) -> tuple[list[str], list[dict[str, str]]]:
    """(columns, rows as dicts of text) of a CSV written by :func:`csv_text`."""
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


__all__ = ["CSV_COLUMNS", "TIMING_KEYS", "csv_text", "json_text", "read_csv", "rows", "to_dict",
           "without_timing", "write_all"]
