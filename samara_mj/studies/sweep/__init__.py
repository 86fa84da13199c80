"""Parameter sweeps of the steady state by continuation: planning (:mod:`.plan`), running on
local processes or Dask (:mod:`.run`), writing CSV and JSON (:mod:`.write`), the plot
(:mod:`.plot`)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from samara_mj.core.progress import ProgressArg
from samara_mj.studies.options import options_of
from samara_mj.studies.parallel import default_workers

from .plan import CHUNK_POINTS, SweepPlan, grid_values, plan
from .run import SweepPoint, SweepResult, execute
from .write import (CSV_COLUMNS, TIMING_KEYS, read_csv, results_table, rows, to_dict,
                    without_timing, write_all)


@dataclass(frozen=True, kw_only=True)
class SweepOptions:
    """How a sweep runs (keyword-only, each with its default).

    method : "paper" or "mujoco". workers : local processes (default min(2, CPUs); 1 runs in
    this process). dask_address : a Dask scheduler address (or a ``distributed.Client``).
    progress : see :mod:`samara_mj.core.progress`. chunk_points : points per chunk (results
    depend on it, not on the workers). title : a line for the table and plot.
    start_value : value of the last varied key where each row's chain starts (the grid value
    nearest to it; default the first value), continuing outward both ways. start : a steady
    result (or its q) to warm-start the first point of every chunk from. stability : "auto"
    (every point up to 200 points, else "changes"), "all", "changes" (at cold starts and jumps)
    or "none".
    """

    method: str = "paper"
    workers: int | None = None
    dask_address: Any = None
    progress: ProgressArg = None
    chunk_points: int = CHUNK_POINTS
    title: str = ""
    start_value: float | None = None
    start: Any = None
    stability: str = "auto"


def sweep(source, overrides=(), vary=(), *, options: SweepOptions | None = None,
          **given) -> SweepResult:
    """Steady states over a grid of configuration values, by continuation.

    source : built-in name or TOML path; overrides : fixed ``table.key=value`` items.
    vary : ``[(key, start, stop, n), ...]`` (config units, evenly spaced, ends included) or
    ``(key, values)`` items; the last key runs fastest. options : a :class:`SweepOptions`, or
    its fields as keywords (``sweep(..., workers=1, stability="none")``).

    Raises ConfigError for a bad configuration or key value, ValueError for a malformed vary,
    TypeError for an unknown option.
    """
    o = options_of(SweepOptions, options, given)
    p = plan(source, overrides, vary, method=o.method, chunk_points=o.chunk_points,
             title=o.title, start_value=o.start_value, start=o.start, stability=o.stability)
    return execute([p], workers=o.workers, dask_address=o.dask_address, progress=o.progress)[0]


__all__ = ["CHUNK_POINTS", "CSV_COLUMNS", "SweepOptions", "SweepPlan", "SweepPoint", "SweepResult",
           "TIMING_KEYS", "default_workers", "execute", "grid_values", "plan", "read_csv",
           "results_table", "rows", "sweep", "to_dict", "without_timing", "write_all"]
