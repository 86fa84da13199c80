"""Planning a sweep: the grid, the Params of every point, and the chains of the continuation.

A sweep varies one or more configuration keys over a grid (``KEY=START:STOP:N``, evenly spaced,
ends included) and solves the steady lunar rotation at every point. Every point's Params comes
from the base configuration by :func:`samara_mj.core.config.update_params` (each key converted to
its Params field once, through the schema), never by re-reading the configuration.

Continuation. The grid is walked in rows: the last varied key runs fastest, and a row is a chain
in which each point is warm-started from the previous one; the first point of a row is
warm-started from the first point of the row before. A chain may start elsewhere than at its
row's first value (``start_value``): it then walks up from there, and down.

Chunks and reproducibility. The rows are cut into chunks of about :data:`CHUNK_POINTS` points
(whole rows grouped together while they fit, long rows split), and every chunk starts with a cold
solve of its first point (or from a given ``start`` state). The chunks depend only on the grid's
shape and `chunk_points`, never on the number of workers or the backend, and the solver is
deterministic, so a sweep gives the same numbers, bit for bit, run serially, on local processes or
on a Dask cluster.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from samara_mj.core.config import (KEYS, WING_SOLUTION_KEYS, ConfigError, key_kind, load_config,
                                   to_params, update_params)
from samara_mj.core.choices import STABILITY_MODES
from samara_mj.core.params import Params
from samara_mj.steady import METHODS

#: points per chunk (a chunk is one chain with one cold start); fixed so that the results do not
#: depend on the number of workers
CHUNK_POINTS = 100
#: a sweep of at most this many points computes the stability of every point by default
STABILITY_ALL_MAX = 200
#: the most points one sweep may have
MAX_POINTS = 1_000_000

Vary = tuple  # (key, start, stop, n) or (key, values)


@dataclass(frozen=True)
class SweepPlan:
    """A sweep before it runs: its grid, the Params of every point and the chains.

    name, source, overrides, method : the configuration and solver. keys, values, shape : the
    grid (the last key runs fastest). params : Params per flat index. chunks : chains of (flat
    index, neighbours to warm-start from, preferred first). title : a line saying what was
    swept. start_value : the value of the last key where each row's chain starts. start_q : a
    state every chunk starts from (None: cold). stability : "all", "changes" or "none".
    """

    name: str
    source: str
    overrides: tuple[str, ...]
    method: str
    keys: tuple[str, ...]
    values: tuple[tuple[float, ...], ...]
    shape: tuple[int, ...]
    params: tuple[Params, ...]
    chunks: tuple
    title: str
    chunk_points: int
    start_value: float | None = None
    start_q: np.ndarray | None = None
    stability: str = "changes"

    @property
    def n_points(self) -> int:
        return len(self.params)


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
        if n > MAX_POINTS:
            raise ValueError(f"vary {key}: at most {MAX_POINTS} points, got {n}")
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


def chunks(shape: tuple[int, ...], chunk_points: int, anchor: int | None = None) -> tuple:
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


def plan(source, overrides: Sequence[str], vary: Sequence[Vary], *, method: str = "paper",
         chunk_points: int = CHUNK_POINTS, title: str = "", start_value: float | None = None,
         start=None, stability: str = "auto") -> SweepPlan:
    """Validate a sweep and build the Params of all its points (ConfigError on a bad key or value,
    ValueError on a malformed sweep)."""
    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    if stability not in STABILITY_MODES:
        raise ValueError(f"stability: expected one of {STABILITY_MODES}, got {stability!r}")
    if isinstance(overrides, str):
        overrides = [overrides]
    overrides = tuple(overrides or ())
    if not vary:
        raise ValueError("vary: give at least one key to vary")
    if isinstance(chunk_points, bool) or not isinstance(chunk_points, int) or chunk_points < 1:
        raise ValueError(f"chunk_points: expected an integer >= 1, got {chunk_points!r}")
    grid = [grid_values(v) for v in vary]
    keys = tuple(k for k, _ in grid)
    values = []
    for k, vals in grid:
        if k not in KEYS:
            key_kind(k)  # raises the 'unknown key' error with its suggestion
        kind = key_kind(k)
        if kind not in ("number", "int"):
            raise ConfigError(f"--vary {k}: not a numeric key", key=k)
        if kind == "int":
            if not all(float(v).is_integer() for v in vals):
                raise ConfigError(f"--vary {k}: an integer key takes whole values, got "
                                  f"{', '.join(f'{v:g}' for v in vals[:4])}", key=k)
            vals = tuple(int(v) for v in vals)
        values.append(vals)
    if len(set(keys)) != len(keys):
        raise ValueError(f"vary: a key is given twice ({', '.join(keys)})")
    values = tuple(values)
    shape = tuple(len(v) for v in values)
    n = int(np.prod(shape, dtype=np.int64))
    if n > MAX_POINTS:
        raise ValueError(f"vary: the grid has {n} points; at most {MAX_POINTS}")
    cfg = load_config(source, overrides, require_wing=False, fill_derived=False)
    missing = [k for k in WING_SOLUTION_KEYS if k.partition(".")[2] not in cfg["wing"]]
    unvaried = [k for k in missing if k not in keys]
    if unvaried:
        first = unvaried[0]
        raise ConfigError(f"missing key {first} (set it with --set {first}=VALUE or vary it)",
                          key=first, source=str(source))
    for k in missing:  # a wing key the configuration lacks: its first grid value
        cfg["wing"][k.partition(".")[2]] = values[keys.index(k)][0]
    base = to_params(cfg, source=str(source))
    label = os.fspath(source)
    params = []
    for idx in np.ndindex(*shape):
        params.append(update_params(base, {k: values[d][i] for d, (k, i) in
                                           enumerate(zip(keys, idx))}, source=label))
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
        title = f"{base.name}: " + " x ".join(
            f"{k} {v[0]:g} to {v[-1]:g} ({len(v)} points)" for k, v in zip(keys, values))
    mode = stability
    if mode == "auto":
        mode = "all" if n <= STABILITY_ALL_MAX else "changes"
    return SweepPlan(base.name, label, overrides, method, keys, values, shape, tuple(params),
                     chunks(shape, chunk_points, anchor), title, chunk_points,
                     None if anchor is None else values[-1][anchor], start_q, mode)


__all__ = ["CHUNK_POINTS", "MAX_POINTS", "STABILITY_ALL_MAX", "STABILITY_MODES", "SweepPlan",
           "chunks", "grid_values", "plan"]
