"""The time series of a drop recording, queued by key and sent in columns.

Values come as rows by hand (:meth:`SeriesQueue.add_sample`, one call per sample time, keys in the
units they name), as columns converted in bulk from a drop's states
(:meth:`SeriesQueue.add_columns`), and as the per-revolution strobe
(:meth:`SeriesQueue.revolution`); a steady reference (:meth:`SeriesQueue.add_steady`) is queued
with each sample of the series it is the reference of, a flat line on its plot.
:meth:`SeriesQueue.send` sends all that is queued with one ``send_columns`` per series entity
(see :func:`samara_mj.sim.blueprint.series_entity`), each entity's static style logged once
before its first values.
"""
from __future__ import annotations

import math
import re

import numpy as np

from samara_mj.core import units

from .blueprint import (COLOUR_INDEX, NS, STEADY, STEADY_STYLE, STROBE, STROBE_STYLE,
                        series_entity, series_style)
from .rerun_columns import column, time_index

_KEY = re.compile(r"^[A-Za-z0-9_]+$")


class SeriesQueue:
    """The series of one recording stream `rec`, queued until :meth:`send`.

    sample_batch : rows of :meth:`add_sample` buffered before it asks for a send.
    """

    def __init__(self, rec, sample_batch: int):
        self._rec = rec
        self._sample_batch = max(1, int(sample_batch))
        self._rows: list[tuple[int, dict]] = []        # buffered add_sample calls
        self.n_rows = 0                                 # add_sample calls, all told
        self._series: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}   # key -> (t ns, values)
        self._revs: list[tuple] = []                    # buffered revolutions (t ns, values)
        self.n_revolutions = 0
        self._keys_seen: set[str] = set()               # series keys styled
        self._colour_index = dict(COLOUR_INDEX)         # series key -> palette index
        self._valid_keys: set[str] = set()
        self._steady: dict[str, float] = {}             # the drop's key -> its steady value

    def add_sample(self, tn: int, values: dict) -> bool:
        """One row of values at sim time tn (ns), checked: a key of letters, digits and
        underscores (ValueError), a number (TypeError). Returns True when ``sample_batch`` rows
        are waiting to be sent."""
        if not values.keys() <= self._valid_keys:
            self._check_keys(values)
        self._rows.append((tn, values))
        self.n_rows += 1
        return len(self._rows) >= self._sample_batch

    def _check_keys(self, values: dict) -> None:
        for k, v in values.items():
            if not _KEY.match(k):
                raise ValueError(f"series key {k!r} must be letters, digits and underscores")
            if not isinstance(v, (int, float, np.floating, np.integer)):
                raise TypeError(f"series {k!r}: value {v!r} is not a number")
            self._valid_keys.add(k)

    def add_columns(self, tn: np.ndarray, columns: dict) -> None:
        """Series columns at times tn (n,) ns: key -> values (n,), queued as they are (with their
        steady references)."""
        for k, v in columns.items():
            self._queue(k, tn, v)

    def _queue(self, key: str, tn: np.ndarray, values: np.ndarray) -> None:
        """Queue values of `key` at times tn (ns); where `key` has a steady value, the reference
        series ``steady_<key>`` gets it at the same times."""
        self._series.setdefault(key, []).append((tn, values))
        ref = self._steady.get(key)
        if ref is not None:
            self._series.setdefault(f"steady_{key}", []).append((tn, np.full(len(tn), ref)))

    def add_steady(self, values: dict) -> None:
        """A steady reference: the drop's series key (those of :data:`STEADY`) -> its steady
        value in the key's unit, queued from now on with each sample of the key as the series
        ``steady_<key>``: a flat line on the key's plot, as long as the key's own series."""
        known = set(STEADY.values())
        self._steady = {k: float(v) for k, v in values.items() if k in known}

    def revolution(self, tn: int, *, sink: float, spin: float, cone: float) -> None:
        """The end of a whole revolution at sim time tn (ns): the means over it, SI (sink m/s,
        spin rad/s, cone rad), queued as one strobe point each in ft/s, Hz and deg."""
        vals = (units.m_s_to_ft_s(float(sink)), units.rad_s_to_hz(float(spin)),
                math.degrees(float(cone)))
        self._revs.append((tn, vals))
        self.n_revolutions += 1

    def rows_to_series(self) -> None:
        """The buffered add_sample calls as columns, queued by key; a value that is not a number
        fails the batch (naming it and its time), which is then dropped: what was sent stays."""
        rows = self._rows
        if not rows:
            return
        keys = tuple(rows[0][1])
        kset = rows[0][1].keys()
        n, m = len(rows), len(keys)
        ts = np.fromiter((r[0] for r in rows), dtype=np.int64, count=n)
        cols: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        arr = None
        if all(r[1].keys() == kset for r in rows):        # the usual case: the same keys throughout
            try:
                arr = np.fromiter((r[1][k] for r in rows for k in keys), dtype=np.float64,
                                  count=n * m).reshape(n, m)
            except (TypeError, ValueError):
                arr = None                                 # a bad value: found and named below
        if arr is not None:
            for j, k in enumerate(keys):
                cols[k] = (ts, arr[:, j])
        else:
            per: dict[str, tuple[list, list]] = {}
            for tn, vals in rows:
                for k, v in vals.items():
                    try:
                        v = float(v)
                    except (TypeError, ValueError):
                        self._rows = []    # drop this batch; what was sent before stays good
                        raise TypeError(f"series {k!r} at t = {tn / NS:g} s: {v!r} is not a number") from None
                    c = per.get(k)
                    if c is None:
                        c = per[k] = ([], [])
                    c[0].append(tn)
                    c[1].append(v)
            for k, (t, v) in per.items():
                cols[k] = (np.asarray(t, dtype=np.int64), np.asarray(v, dtype=np.float64))
        for k, (t, v) in cols.items():
            self._queue(k, t, v)
        self._rows = []

    def send(self) -> None:
        """Everything queued: the series (after :meth:`rows_to_series`), then the strobe."""
        self._send_series()
        self._send_revolutions()

    def _style(self, key: str) -> None:
        """The static style of a series entity, once: a line in its palette colour (by a fixed
        key order, so a key's colour does not depend on when the batches went), the strobe's
        markers, or the steady reference's line."""
        if key in self._keys_seen:
            return
        self._keys_seen.add(key)
        if key in STROBE:
            style = series_style(key, STROBE_STYLE)
        elif key in STEADY:
            style = series_style(key, STEADY_STYLE)
        else:
            style = series_style(key, self._colour_index.setdefault(key, len(self._colour_index)))
        self._rec.log(series_entity(key), style, static=True)

    def _send_revolutions(self) -> None:
        revs = self._revs
        if not revs:
            return
        ts = np.fromiter((r[0] for r in revs), dtype=np.int64, count=len(revs))
        vals = np.array([r[1] for r in revs], dtype=np.float64).reshape(-1, 3)
        T = time_index(ts)
        for j, key in enumerate(STROBE):
            self._style(key)
            self._rec.send_columns(series_entity(key), indexes=T,
                                   columns=[column("Scalars:scalars", vals[:, j])])
        self._revs = []

    def _send_series(self) -> None:
        """One send_columns per series key of everything queued (the states' and add_sample's);
        keys queued with the same times (a batch of states) share one index column."""
        index: dict[tuple, list] = {}
        for k, parts in self._series.items():
            if not parts:
                continue
            ids = tuple(id(p[0]) for p in parts)
            T = index.get(ids)
            if T is None:
                T = index[ids] = time_index(np.concatenate([p[0] for p in parts]))
            v = parts[0][1] if len(parts) == 1 else np.concatenate([p[1] for p in parts])
            self._style(k)
            self._rec.send_columns(series_entity(k), indexes=T,
                                   columns=[column("Scalars:scalars", np.asarray(v, dtype=np.float64))])
            parts.clear()
