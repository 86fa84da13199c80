"""Parameter sweeps of the steady state: continuation, local processes or Dask, CSV/JSON/PNG.

A sweep varies one or more configuration keys over a grid (``KEY=START:STOP:N``, evenly spaced,
ends included) and solves the steady lunar rotation at every point, in the paper's units.

Continuation. The grid is walked in rows: the last varied key runs fastest, and a row is a chain
in which each point is warm-started from the previous one; the first point of a row is
warm-started from the first point of the row before. A point whose neighbour did not converge is
started from the nearest converged point up the chain (or cold). :func:`steady_state` itself falls
back to its own cold start when a warm Newton fails.

Chunks and reproducibility. The rows are cut into chunks of about :data:`CHUNK_POINTS` points
(whole rows grouped together while they fit, long rows split), and every chunk starts with a cold
solve of its first point (or from a given ``start`` state). The chunks depend only on the grid's
shape and `chunk_points`, never on the number of workers or the backend, and the solver is
deterministic, so a sweep gives the same numbers, bit for bit, run serially, on 2 local processes
or on a Dask cluster (the wall and CPU times of the solves differ, nothing else:
:data:`TIMING_KEYS`). A chain may start elsewhere than at its row's first value
(``start_value``): it then walks up from there, and down.

Branches. The steady state has more than one branch (DESIGN section 2); a chain follows the
branch its start is on while that branch lasts, and every point says which branch it is on
(``branch``: "stalled" or "low-alpha"). A cold solve of a single point (``samara steady``) may find
the other one; the plot shows the branch by its markers.

Failed points (no lunar rotation found, slack cords, ...) stay in the table with
``converged = False``, their ``status`` and ``message``, and no numbers: never dropped, never filled.
"""
from __future__ import annotations

import concurrent.futures as cf
import json
import math
import multiprocessing
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

#: points per chunk (a chunk is one chain with one cold start); fixed so that the results do not
#: depend on the number of workers
CHUNK_POINTS = 100
#: keys of a point that differ from run to run (wall times), left out when comparing runs
TIMING_KEYS = ("wall_s", "cpu_s")
#: the descent characteristics plotted, with their axis labels (paper units)
PLOTTED = (("sink_rate_ft_s", "sink rate, ft/s"), ("spin_rate_hz", "spin rate, Hz"),
           ("cone_angle_deg", "cone angle, deg"))
#: columns of the CSV after the varied keys
CSV_COLUMNS = ("converged", "status", "branch", "sink_rate_ft_s", "spin_rate_hz",
               "cone_angle_deg", "flap_angle_deg", "tip_twist_deg", "tip_alpha_deg",
               "phi_angle_deg", "inflow_ft_s", "thrust_lbf", "iterations",
               "function_evaluations", "residual_norm", "warm_from", "message")

Vary = tuple  # (key, start, stop, n) or (key, values)


# --- the result -------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SweepResult:
    """A sweep's table.

    name : configuration name; source : the configuration given (built-in name or path);
    overrides : the fixed ``--set`` items; method : "paper" or "mujoco".
    keys : the varied keys (dotted, config units); values : the grid values of each key;
    shape : points along each key (the last key runs fastest in `points`).
    points : one dict per grid point in C order: ``index``, the varied keys with their values,
    everything of :func:`samara_mj.report.steady_dict` (paper units, None where not converged),
    ``cpu_s`` (CPU time of the solve) and ``warm_from`` (flat index of the point it was
    warm-started from, None for a cold start).
    q : (N, 11) the paper's unknowns in SI, NaN rows where not converged (to warm-start from).
    title : a line saying what was swept; chunk_points : chunking used; backend : "serial",
    "processes" or "dask"; workers : workers used; wall_s : wall time of the sweep;
    start_value : the value of the last key where each row's chain started (None: the first).
    """

    name: str
    source: str
    overrides: tuple[str, ...]
    method: str
    keys: tuple[str, ...]
    values: tuple[tuple[float, ...], ...]
    shape: tuple[int, ...]
    points: tuple[dict, ...]
    q: np.ndarray = field(repr=False)
    title: str = ""
    chunk_points: int = CHUNK_POINTS
    backend: str = "serial"
    workers: int = 1
    wall_s: float = 0.0
    start_value: float | None = None

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def converged(self) -> np.ndarray:
        """(N,) bool: which points converged."""
        return np.array([bool(pt["converged"]) for pt in self.points], dtype=bool)

    @property
    def n_failed(self) -> int:
        return int(np.count_nonzero(~self.converged))

    def column(self, name: str) -> np.ndarray:
        """(N,) floats of one numeric column, NaN where the point has no value (not converged)."""
        return np.array([np.nan if pt.get(name) is None else float(pt[name]) for pt in self.points])

    def grid(self, name: str) -> np.ndarray:
        """A numeric column shaped like the grid (`shape`)."""
        return self.column(name).reshape(self.shape)

    def without_timing(self) -> list[dict]:
        """The points without their wall times: equal between runs of the same sweep."""
        return [{k: v for k, v in pt.items() if k not in TIMING_KEYS} for pt in self.points]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (None for missing numbers)."""
        return {
            "name": self.name, "source": self.source, "overrides": list(self.overrides),
            "method": self.method, "title": self.title, "keys": list(self.keys),
            "values": [list(v) for v in self.values], "shape": list(self.shape),
            "n_points": self.n_points, "n_failed": self.n_failed,
            "chunk_points": self.chunk_points, "start_value": self.start_value,
            "backend": self.backend, "workers": self.workers,
            "wall_s": self.wall_s, "points": list(self.points),
        }


# --- planning ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Plan:
    """A sweep before it runs: its grid, the Params of every point and the chunks."""

    name: str
    source: str
    overrides: tuple[str, ...]
    method: str
    keys: tuple[str, ...]
    values: tuple[tuple[float, ...], ...]
    shape: tuple[int, ...]
    params: tuple  # Params per flat index
    chunks: tuple[tuple[tuple[int, int | None], ...], ...]  # ((flat index, parent flat index))
    title: str
    chunk_points: int
    start_value: float | None = None
    start_q: np.ndarray | None = None


def _value_text(v: float) -> str:
    """An override value that reads back to exactly `v` (integral values as TOML integers, so
    that integer keys such as model.strips can be swept)."""
    v = float(v)
    if v.is_integer() and abs(v) < 2**53:
        return str(int(v))
    return repr(v)


def grid_values(spec: Vary) -> tuple[str, tuple[float, ...]]:
    """(key, values) of one vary item: ``(key, start, stop, n)`` (evenly spaced, ends included)
    or ``(key, values)``. Raises ValueError on a malformed item."""
    if not isinstance(spec, (tuple, list)) or len(spec) not in (2, 4) or not isinstance(spec[0], str):
        raise ValueError(f"vary: expected (key, start, stop, n) or (key, values), got {spec!r}")
    key = spec[0].strip()
    if len(spec) == 4:
        _, start, stop, n = spec
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"vary {key}: the number of points must be an integer >= 1, got {n!r}")
        try:
            start, stop = float(start), float(stop)
        except (TypeError, ValueError):
            raise ValueError(f"vary {key}: start and stop must be numbers, got {spec[1]!r}, "
                             f"{spec[2]!r}") from None
        vals = np.linspace(start, stop, int(n)) if n > 1 else np.array([start])
    else:
        try:
            vals = np.asarray(spec[1], dtype=float).ravel()
        except (TypeError, ValueError):
            raise ValueError(f"vary {key}: values must be numbers, got {spec[1]!r}") from None
        if vals.size < 1:
            raise ValueError(f"vary {key}: no values")
    if not np.all(np.isfinite(vals)):
        raise ValueError(f"vary {key}: values must be finite")
    return key, tuple(float(v) for v in vals)


def _row_order(a: int, b: int, s: int) -> list[tuple[int, int | None]]:
    """(column, parent column) of one row piece [a, b) walked from column s: up to b-1, then from
    s-1 down to a; the start has no parent here."""
    out: list[tuple[int, int | None]] = [(s, None)]
    out += [(j, j - 1) for j in range(s + 1, b)]
    out += [(j, j + 1) for j in range(s - 1, a - 1, -1)]
    return out


def _chunks(shape: tuple[int, ...], chunk_points: int, anchor: int | None = None) -> tuple:
    """Chains of (flat index, neighbours): rows of the last key, grouped whole while they fit in
    `chunk_points`, split when longer. neighbours is a tuple of flat indices already solved in the
    same chunk, the preferred warm start first: the previous point of the row (for a row's start,
    the start of the row before), then the same column of the row before. The first point of a
    chunk has none: it is a cold solve.

    anchor : column (index along the last key) where each row's chain starts, walking up then
    down from it (default 0: the first value).
    """
    length = shape[-1]
    rows = int(np.prod(shape[:-1], dtype=np.int64)) if len(shape) > 1 else 1
    anchor = 0 if anchor is None else int(anchor)
    out = []
    if length >= chunk_points:
        pieces = math.ceil(length / chunk_points)
        bounds = [int(b) for b in np.linspace(0, length, pieces + 1).round()]
        for r in range(rows):
            base = r * length
            for a, b in zip(bounds[:-1], bounds[1:]):
                s = int(min(max(anchor, a), b - 1))
                out.append(tuple((base + j, () if pj is None else (base + pj,))
                                 for j, pj in _row_order(a, b, s)))
        return tuple(out)
    per = max(1, chunk_points // length)
    for r0 in range(0, rows, per):
        chain = []
        for r in range(r0, min(rows, r0 + per)):
            base = r * length
            for j, pj in _row_order(0, length, anchor):
                above = (base - length + j,) if r > r0 else ()  # same column, row before
                if pj is not None:
                    chain.append((base + j, (base + pj,) + above))
                else:
                    chain.append((base + j, above))
        out.append(tuple(chain))
    return tuple(out)


def _plan(source, overrides: Sequence[str], vary: Sequence[Vary], *, method: str = "paper",
          chunk_points: int = CHUNK_POINTS, title: str = "", start_value: float | None = None,
          start=None) -> _Plan:
    """Validate a sweep and build the Params of all its points (ConfigError on a bad key/value)."""
    from samara_mj.config import load_config, load_params
    from samara_mj.steady import METHODS

    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    if isinstance(overrides, str):
        overrides = [overrides]
    overrides = tuple(overrides or ())
    if not vary:
        raise ValueError("vary: give at least one key to vary")
    if isinstance(chunk_points, bool) or not isinstance(chunk_points, int) or chunk_points < 1:
        raise ValueError(f"chunk_points: expected an integer >= 1, got {chunk_points!r}")
    grid = [grid_values(v) for v in vary]
    keys = tuple(k for k, _ in grid)
    if len(set(keys)) != len(keys):
        raise ValueError(f"vary: a key is given twice ({', '.join(keys)})")
    values = tuple(v for _, v in grid)
    shape = tuple(len(v) for v in values)
    cfg = load_config(source, overrides, require_wing=False)  # early, clear errors on the base
    name = cfg["name"]
    texts = [[f"{k}={_value_text(x)}" for x in vals] for k, vals in zip(keys, values)]
    params = []
    for idx in np.ndindex(*shape):
        point = [texts[d][i] for d, i in enumerate(idx)]
        params.append(load_params(source, list(overrides) + point))
    start_q = None
    if start is not None:
        start_q = np.array(getattr(start, "q", start), dtype=float)
        if start_q.shape != (11,) or not np.all(np.isfinite(start_q)):
            raise ValueError("start: expected a steady result or the 11 unknowns q")
    anchor = None
    if start_value is not None:
        last = np.asarray(values[-1])
        anchor = int(np.argmin(np.abs(last - float(start_value))))
    if not title:
        title = f"{name}: " + " x ".join(
            f"{k} {v[0]:g} to {v[-1]:g} ({len(v)} points)" for k, v in zip(keys, values))
    return _Plan(name, str(source), overrides, method, keys, values, shape, tuple(params),
                 _chunks(shape, chunk_points, anchor), title, chunk_points,
                 None if anchor is None else values[-1][anchor], start_q)


# --- running ----------------------------------------------------------------------------------
def _run_chunk(task) -> list[tuple[int, dict, np.ndarray | None, int | None]]:
    """Solve one chain: task = (method, ((flat index, neighbours, Params), ...), start q or None).
    Runs in a worker; deterministic, so the same chain gives the same numbers in any process.

    Each point is warm-started from its first converged neighbour; failing that, from the nearest
    converged point up its chain of warm starts; failing that, from the task's start (the first
    point of the chain too), or cold.
    Returns (flat index, steady dict, q or None, warm_from flat index or None) per point.
    """
    from samara_mj.report import steady_dict
    from samara_mj.steady import steady_state

    method, items, chain_start = task
    solved: dict[int, Any] = {}  # flat index -> SteadyResult (converged ones)
    came_from: dict[int, int | None] = {}  # flat index -> the neighbour it was started from
    out = []
    for index, neighbours, params in items:
        start_index = next((n for n in neighbours if n in solved), None)
        if start_index is None and neighbours:
            start_index = came_from.get(neighbours[0])
            while start_index is not None and start_index not in solved:
                start_index = came_from.get(start_index)
        start = solved.get(start_index) if start_index is not None else chain_start
        came_from[index] = neighbours[0] if neighbours else None
        cpu = time.process_time()
        try:
            r = steady_state(params, method=method, start=start)
        except Exception as err:  # a solver crash is a failed point, never a lost one
            d = _crashed(params, method, err)
            d["cpu_s"] = time.process_time() - cpu
            out.append((index, d, None, start_index))
            continue
        d = steady_dict(r)
        d["cpu_s"] = time.process_time() - cpu
        if r.converged:
            solved[index] = r
        out.append((index, d, r.q.copy() if r.converged else None, start_index))
    return out


def _crashed(params, method: str, err: Exception) -> dict:
    """The dict of a point whose solve raised (same keys as steady_dict, no numbers)."""
    msg = " ".join(f"{type(err).__name__}: {err}".split())
    return {"converged": False, "status": "error", "message": msg, "method": method,
            "name": params.name, "sink_rate_ft_s": None, "spin_rate_hz": None,
            "cone_angle_deg": None, "flap_angle_deg": None, "tip_twist_deg": None,
            "tip_alpha_deg": None, "phi_angle_deg": None, "branch": None, "inflow_ft_s": None,
            "thrust_lbf": None, "cord_tensions_lbf": {}, "iterations": 0,
            "function_evaluations": 0, "residual_norm": None, "wall_s": 0.0, "q": {}}


class _Progress:
    """A one-line progress bar on stderr (only on a terminal unless forced)."""

    def __init__(self, total: int, progress, label: str = "sweep"):
        self.total, self.done, self.failed, self.t0 = total, 0, 0, time.perf_counter()
        self.callback = progress if callable(progress) else None
        if progress is None:
            progress = bool(getattr(sys.stderr, "isatty", lambda: False)())
        self.bar = bool(progress) and self.callback is None
        self.label = label

    def update(self, points: int, failed: int) -> None:
        self.done += points
        self.failed += failed
        if self.callback is not None:
            self.callback(self.done, self.total)
        if self.bar:
            width = 30
            filled = int(width * self.done / max(1, self.total))
            el = time.perf_counter() - self.t0
            sys.stderr.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] "
                             f"{self.done}/{self.total} points, {self.failed} failed, {el:.1f} s ")
            sys.stderr.flush()

    def close(self) -> None:
        if self.bar:
            sys.stderr.write("\n")
            sys.stderr.flush()


def default_workers() -> int:
    """min(2, CPUs): the local default."""
    return max(1, min(2, os.cpu_count() or 1))


def _mp_context():
    """fork where it is safe (Linux, no other threads: cheap, inherits the compiled kernels),
    else spawn."""
    methods = multiprocessing.get_all_start_methods()
    if sys.platform.startswith("linux") and "fork" in methods and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


def _warm_up(params) -> None:
    """Compile (or load from numba's cache) the kernels in this process before forking workers,
    so that they inherit them instead of each compiling its own (10-20 s after a source change)."""
    try:
        from . import equations
        from .solve import start_q

        equations.build(params).residual(start_q(params), 1.0)
    except Exception:  # an optimisation only: the workers compile what they need
        pass


def _execute(plans: Sequence[_Plan], *, workers=None, dask_address=None, progress=None,
             label: str = "sweep") -> list[SweepResult]:
    """Run the chunks of all plans (serially, on local processes or on Dask); one result each."""
    t0 = time.perf_counter()
    tasks, owners = [], []
    for pi, plan in enumerate(plans):
        for chain in plan.chunks:
            tasks.append((plan.method, tuple((i, nb, plan.params[i]) for i, nb in chain),
                          plan.start_q))
            owners.append(pi)
    total = sum(len(t[1]) for t in tasks)
    bar = _Progress(total, progress, label)
    results: list = [None] * len(tasks)

    def done(k, res):
        results[k] = res
        bar.update(len(res), sum(1 for _, d, _, _ in res if not d["converged"]))

    try:
        if dask_address is not None:
            backend, n_workers = "dask", _run_dask(tasks, dask_address, done)
        else:
            n = default_workers() if workers is None else int(workers)
            if n < 1:
                raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
            n = min(n, len(tasks))
            if n <= 1:
                backend, n_workers = "serial", 1
                for k, task in enumerate(tasks):
                    done(k, _run_chunk(task))
            else:
                backend, n_workers = "processes", n
                ctx = _mp_context()
                if ctx.get_start_method() == "fork":
                    _warm_up(plans[0].params[0])
                with cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
                    futs = {pool.submit(_run_chunk, task): k for k, task in enumerate(tasks)}
                    for fut in cf.as_completed(futs):
                        done(futs[fut], fut.result())
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    out = []
    for pi, plan in enumerate(plans):
        n_pts = len(plan.params)
        points: list = [None] * n_pts
        q = np.full((n_pts, 11), np.nan)
        for k, res in enumerate(results):
            if owners[k] != pi:
                continue
            for index, d, qi, warm_from in res:
                idx = np.unravel_index(index, plan.shape)
                pt = {"index": int(index)}
                pt.update({key: plan.values[dim][i] for dim, (key, i) in
                           enumerate(zip(plan.keys, idx))})
                pt.update(d)
                pt["warm_from"] = None if warm_from is None else int(warm_from)
                points[index] = pt
                if qi is not None:
                    q[index] = qi
        assert all(pt is not None for pt in points)
        out.append(SweepResult(plan.name, plan.source, plan.overrides, plan.method, plan.keys,
                               plan.values, plan.shape, tuple(points), q, plan.title,
                               plan.chunk_points, backend, n_workers, wall, plan.start_value))
    return out


def _run_dask(tasks, address, done) -> int:
    """Run the tasks on a Dask distributed cluster; returns the number of workers seen."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:  # pragma: no cover - depends on the environment
        raise RuntimeError("--dask needs dask.distributed: pip install 'samara_mj[dask]'") from None
    own = not isinstance(address, Client)
    client = Client(address) if own else address
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        futures = client.map(_run_chunk, tasks, pure=False)
        index = {f.key: k for k, f in enumerate(futures)}
        for fut in as_completed(futures):
            done(index[fut.key], fut.result())
        return n_workers
    finally:
        if own:
            client.close()


def sweep(source, overrides: Sequence[str] = (), vary: Sequence[Vary] = (), *,
          method: str = "paper", workers: int | None = None, dask_address=None,
          progress: bool | Callable[[int, int], None] | None = None,
          chunk_points: int = CHUNK_POINTS, title: str = "",
          start_value: float | None = None, start=None) -> SweepResult:
    """Steady states over a grid of configuration values, by continuation.

    source : built-in name or TOML path; overrides : fixed ``table.key=value`` items.
    vary : ``[(key, start, stop, n), ...]`` (config units, evenly spaced, ends included) or
    ``(key, values)`` items; the last key runs fastest.
    method : "paper" or "mujoco". workers : local processes (default min(2, CPUs); 1 runs in
    this process). dask_address : a Dask scheduler address (or a ``distributed.Client``) to run
    on instead. progress : None (a bar on stderr when it is a terminal), True/False, or a
    callable(done, total). chunk_points : points per chunk (results depend on it, not on the
    workers). title : a line for the table and plot (default: what was swept).
    start_value : value of the last varied key where each row's chain starts (the grid value
    nearest to it; default the first value), continuing outward both ways: start a sweep at a
    nominal design and follow its branch of solutions. start : a steady result (or its q) to
    warm-start the first point of every chunk from instead of a cold solve (steady_state still
    falls back to its cold start where that fails); default cold.

    Raises ConfigError for a bad configuration or key value, ValueError for a malformed vary.
    """
    plan = _plan(source, overrides, vary, method=method, chunk_points=chunk_points, title=title,
                 start_value=start_value, start=start)
    return _execute([plan], workers=workers, dask_address=dask_address, progress=progress)[0]


# --- writers ----------------------------------------------------------------------------------
def _atomic_write(path, write: Callable[[Path], None]) -> Path:
    """write(tmp) then os.replace(tmp, path): readers never see a half-written file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_csv(result: SweepResult, path) -> Path:
    """The table as CSV: ``#`` comment lines (title, configuration, method, ranges, units), a
    header row, one row per point; empty cells where a point has no value (not converged)."""
    import csv
    import io

    buf = io.StringIO()
    buf.write(f"# {result.title}\n")
    buf.write(f"# configuration {result.source} ({result.name}); fixed overrides: "
              f"{', '.join(result.overrides) or 'none'}; method {result.method}\n")
    for k, v in zip(result.keys, result.values):
        buf.write(f"# varied {k}: {v[0]!r} to {v[-1]!r}, {len(v)} points\n")
    buf.write(f"# {result.n_points} points, {result.n_failed} not converged (converged=false, "
              "empty numbers: marked, never filled); units in the column names (paper units)\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(result.keys) + list(CSV_COLUMNS))
    for pt in result.points:
        w.writerow([_cell(pt[k]) for k in result.keys] + [_cell(pt.get(c)) for c in CSV_COLUMNS])
    text = buf.getvalue()
    return _atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_json(result: SweepResult, path) -> Path:
    """The whole result as one JSON object (:meth:`SweepResult.to_dict`), null for no value."""
    text = json.dumps(result.to_dict(), indent=1, allow_nan=False) + "\n"
    return _atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def read_csv(path) -> tuple[list[str], list[dict[str, str]]]:
    """(columns, rows as dicts of text) of a CSV written by :func:`write_csv`."""
    import csv

    with open(path, encoding="utf-8", newline="") as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    reader = csv.DictReader(lines)
    return list(reader.fieldnames or []), list(reader)


def plot(result: SweepResult, path, *, title: str | None = None) -> Path:
    """PNG of sink, spin and cone against the last varied key (one curve per combination of the
    other keys). Failed points are red crosses on the axis and gaps in the curve; open markers
    are points on the stalled branch (tip angle of attack above 15 deg)."""
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.transforms import blended_transform_factory

    x = np.asarray(result.values[-1])
    curves = int(np.prod(result.shape[:-1], dtype=np.int64)) if len(result.shape) > 1 else 1
    stalled = np.array([pt.get("branch") == "stalled" for pt in result.points]).reshape(curves, -1)
    ok = result.converged.reshape(curves, -1)
    fig = Figure(figsize=(7.0, 8.5))  # no pyplot: no global state, any backend, any thread
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    cmap = colormaps["viridis"]
    outer = list(np.ndindex(*result.shape[:-1])) if len(result.shape) > 1 else [()]
    for ax, (col, label) in zip(axes, PLOTTED):
        y = result.column(col).reshape(curves, -1)
        for c, idx in enumerate(outer):
            colour = "C0" if curves == 1 else cmap(c / max(1, curves - 1))
            name = ", ".join(f"{k} = {result.values[d][i]:g}" for d, (k, i) in
                             enumerate(zip(result.keys[:-1], idx))) or None
            ax.plot(x, y[c], "-", color=colour, lw=1.5, label=name if curves <= 8 else None)
            ax.plot(x[~stalled[c]], y[c][~stalled[c]], "o", color=colour, ms=3.5)
            ax.plot(x[stalled[c]], y[c][stalled[c]], "o", mfc="none", color=colour, ms=4.5)
            bad = ~ok[c]
            if bad.any():
                tr = blended_transform_factory(ax.transData, ax.transAxes)
                ax.plot(x[bad], np.full(bad.sum(), 0.04), "x", color="red", ms=7, mew=2,
                        transform=tr, clip_on=False)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    if 1 < curves <= 8:
        axes[0].legend(fontsize=7)
    elif curves > 8:
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        outer_key = result.keys[-2]
        vals = result.values[-2]
        sm = ScalarMappable(norm=Normalize(vmin=min(vals), vmax=max(vals)), cmap=cmap)
        label = outer_key + (" (and " + ", ".join(result.keys[:-2]) + ")" if len(result.keys) > 2
                             else "")
        fig.colorbar(sm, ax=list(axes), label=label, fraction=0.04, pad=0.02)
    axes[-1].set_xlabel(result.keys[-1])
    note = ("filled: low-alpha branch, open: stalled branch"
            + (f"; red x: not converged ({result.n_failed} of {result.n_points})"
               if result.n_failed else ""))
    fig.suptitle((title or result.title) + f"\n({result.method} method; {note})", fontsize=9)
    if curves <= 8:
        fig.tight_layout()

    def save(p):
        fig.savefig(p, format="png", dpi=110)

    return _atomic_write(path, save)


def write_all(result: SweepResult, out_dir, stem: str) -> dict[str, Path]:
    """CSV, JSON and PNG of a sweep under out_dir as stem.csv/.json/.png."""
    out = Path(out_dir)
    return {"csv": write_csv(result, out / f"{stem}.csv"),
            "json": write_json(result, out / f"{stem}.json"),
            "png": plot(result, out / f"{stem}.png")}


__all__ = ["CHUNK_POINTS", "CSV_COLUMNS", "SweepResult", "TIMING_KEYS", "default_workers",
           "grid_values", "plot", "read_csv", "sweep", "write_all", "write_csv", "write_json"]
