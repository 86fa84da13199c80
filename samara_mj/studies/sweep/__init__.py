"""Parameter sweeps of the steady state by continuation: planning (:mod:`.plan`), running on
local processes or Dask (:mod:`.run`), writing CSV and JSON (:mod:`.write`), the plot
(:mod:`.plot`)."""
from __future__ import annotations

from .plan import CHUNK_POINTS, SweepPlan, grid_values, plan
from samara_mj.studies.parallel import default_workers

from .run import SweepPoint, SweepResult, execute
from .write import CSV_COLUMNS, TIMING_KEYS, read_csv, rows, to_dict, without_timing, write_all


def sweep(source, overrides=(), vary=(), *, method: str = "paper", workers=None,
          dask_address=None, progress=None, chunk_points: int = CHUNK_POINTS, title: str = "",
          start_value=None, start=None, stability: str = "auto") -> SweepResult:
    """Steady states over a grid of configuration values, by continuation.

    source : built-in name or TOML path; overrides : fixed ``table.key=value`` items.
    vary : ``[(key, start, stop, n), ...]`` (config units, evenly spaced, ends included) or
    ``(key, values)`` items; the last key runs fastest.
    method : "paper" or "mujoco". workers : local processes (default min(2, CPUs); 1 runs in
    this process). dask_address : a Dask scheduler address (or a ``distributed.Client``).
    progress : see :mod:`samara_mj.core.progress`. chunk_points : points per chunk (results
    depend on it, not on the workers). title : a line for the table and plot.
    start_value : value of the last varied key where each row's chain starts (the grid value
    nearest to it; default the first value), continuing outward both ways. start : a steady
    result (or its q) to warm-start the first point of every chunk from. stability : "auto"
    (every point up to 200 points, else "changes"), "all", "changes" (at cold starts and jumps)
    or "none".

    Raises ConfigError for a bad configuration or key value, ValueError for a malformed vary.
    """
    p = plan(source, overrides, vary, method=method, chunk_points=chunk_points, title=title,
             start_value=start_value, start=start, stability=stability)
    return execute([p], workers=workers, dask_address=dask_address, progress=progress)[0]


__all__ = ["CHUNK_POINTS", "CSV_COLUMNS", "SweepPlan", "SweepPoint", "SweepResult", "TIMING_KEYS",
           "default_workers", "execute", "grid_values", "plan", "read_csv", "rows", "sweep",
           "to_dict", "without_timing", "write_all"]
