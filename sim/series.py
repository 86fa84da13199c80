"""The time series of a drop kept in memory, for files other than a Rerun recording.

:class:`SeriesLog` takes the recorder calls of :func:`samara_mj.sim.drop.run_drop` (the same
interface as :class:`samara_mj.sim.recording.DropRecorder`) and keeps the samples as rows of
numbers; :mod:`samara_mj.sim.export` writes them as CSV, Parquet or a PNG figure. :class:`Tee` hands
every call to several recorders, so one drop feeds a recording and a log together.

Units: the sample keys name their unit (``sink_rate_ft_s``, ``spin_rate_hz``, ``cone_angle_deg``,
``tension_leading_edge_lbf`` ...: the paper's units, as the drop gives them); the per-revolution
means of :meth:`SeriesLog.revolution` are kept under ``rev_sink_rate_ft_s``, ``rev_spin_rate_hz``
and ``rev_cone_angle_deg`` (converted from SI there). Times are simulated seconds.
"""
from __future__ import annotations

import math
from array import array

import numpy as np

from samara_mj.core import geometry, units

#: the sample keys of a drop, in the order they are written (the channels ``--channels`` picks)
SAMPLE_CHANNELS = (("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg", "flap_angle_deg",
                    "tip_twist_deg", "inflow_ft_s")
                   + tuple(f"tension_{name}_lbf" for name in geometry.CORD_NAMES))
#: the means over the trailing window of whole revolutions (at the end of each revolution)
MEAN_CHANNELS = ("mean_sink_rate_ft_s", "mean_spin_rate_hz", "mean_cone_angle_deg")
#: the means over each whole revolution (the strobe), at the end of it
REVOLUTION_CHANNELS = ("rev_sink_rate_ft_s", "rev_spin_rate_hz", "rev_cone_angle_deg")
CHANNELS = SAMPLE_CHANNELS + MEAN_CHANNELS + REVOLUTION_CHANNELS
#: the time column, s of simulated time
TIME = "t_s"


def parse_channels(text: str) -> tuple[str, ...]:
    """The channels of a comma-separated list (``sink_rate_ft_s,spin_rate_hz``), in the order
    given, duplicates dropped; ValueError (one line) naming an unknown or empty one."""
    out: list[str] = []
    for raw in str(text).split(","):
        name = raw.strip()
        if not name:
            raise ValueError(f"an empty channel name in {text!r}")
        if name == TIME:
            continue                      # the time is always written
        if name not in CHANNELS:
            raise ValueError(f"unknown channel {name!r}; known: {', '.join(CHANNELS)}")
        if name not in out:
            out.append(name)
    if not out:
        raise ValueError(f"no channel in {text!r}")
    return tuple(out)


class SeriesLog:
    """The series of one drop, in memory: one row per sample time, a column per key.

    The recorder interface of ``run_drop``: :meth:`add_sample` (values at a time; several calls at
    the same time fill one row), :meth:`frame_due` (always False: a log keeps no scene),
    :meth:`log_frame` (does nothing) and :meth:`revolution`.
    """

    def __init__(self):
        # compact columns (16 bytes a value, not a dict a row): a long drop has 500 rows a second
        self._times = array("d")
        self._cols: dict[str, tuple[array, array]] = {}    # key -> (row indices, values)
        self.revolutions: list[tuple[float, float, float, float]] = []   # (t s, sink, spin, cone) SI

    # -- the recorder interface -----------------------------------------------------------------
    def add_sample(self, t: float, **values: float) -> None:
        """Values (in the units their keys name) at sim time t, s; a second call at the same
        time (the window means come at the sample's own time) fills the same row."""
        t = round(float(t), 9)       # the nanosecond grid of the recording's sim_time
        if not (self._times and self._times[-1] == t):
            self._times.append(t)
        row = len(self._times) - 1
        for k, v in values.items():
            col = self._cols.get(k)
            if col is None:
                col = self._cols[k] = (array("q"), array("d"))
            if col[0] and col[0][-1] == row:
                col[1][-1] = float(v)
            else:
                col[0].append(row)
                col[1].append(float(v))

    def frame_due(self, t: float, spin: float | None = None) -> bool:  # noqa: ARG002
        """Never: a log keeps no scene frames."""
        return False

    def log_frame(self, t: float, **scene) -> None:  # noqa: ARG002
        """Nothing (see :meth:`frame_due`)."""

    def revolution(self, t: float, *, sink: float, spin: float, cone: float) -> None:
        """The means over a whole revolution ending at sim time t (s): sink m/s, spin rad/s,
        cone rad; kept, and added to the row at t in ft/s, Hz and deg (``rev_*``)."""
        self.revolutions.append((round(float(t), 9), float(sink), float(spin), float(cone)))
        self.add_sample(t, rev_sink_rate_ft_s=units.m_s_to_ft_s(float(sink)),
                        rev_spin_rate_hz=units.rad_s_to_hz(float(spin)),
                        rev_cone_angle_deg=math.degrees(float(cone)))

    # -- reading ----------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._times)

    @property
    def keys(self) -> tuple[str, ...]:
        """The keys logged, the known channels in :data:`CHANNELS` order, then any others."""
        known = [k for k in CHANNELS if k in self._cols]
        return tuple(known + [k for k in self._cols if k not in CHANNELS])

    def times(self) -> np.ndarray:
        """The row times, s (n,)."""
        return np.frombuffer(self._times, dtype=np.float64).copy()

    def column(self, key: str) -> np.ndarray:
        """A key's values (n,), NaN in rows without it (the window means come once a revolution)."""
        out = np.full(len(self._times), math.nan)
        col = self._cols.get(key)
        if col is not None and col[0]:
            out[np.frombuffer(col[0], dtype=np.int64)] = np.frombuffer(col[1], dtype=np.float64)
        return out

    def series(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        """(times s, values) of the rows that hold the key."""
        t = self.times()
        v = self.column(key)
        keep = ~np.isnan(v)
        return t[keep], v[keep]

    def columns(self, channels=None) -> dict[str, np.ndarray]:
        """``{t_s: times, key: values, ...}`` for the channels (default: every key logged);
        a channel that was not logged is a column of NaN."""
        keys = self.keys if channels is None else tuple(channels)
        out = {TIME: self.times()}
        for k in keys:
            out[k] = self.column(k)
        return out


class Tee:
    """Several recorders as one: each call goes to all of them.

    ``frame_due`` is True when any member's frame is due, and the frame that follows goes only to
    those members (each keeps its own frame rate).
    """

    def __init__(self, *recorders):
        self.recorders = tuple(r for r in recorders if r is not None)
        self._due: tuple = ()

    def add_sample(self, t: float, **values: float) -> None:
        for r in self.recorders:
            r.add_sample(t, **values)

    def frame_due(self, t: float, spin: float | None = None) -> bool:
        self._due = tuple(r for r in self.recorders if r.frame_due(t, spin))
        return bool(self._due)

    def log_frame(self, t: float, **scene) -> None:
        for r in self._due:
            r.log_frame(t, **scene)
        self._due = ()

    def revolution(self, t: float, *, sink: float, spin: float, cone: float) -> None:
        for r in self.recorders:
            r.revolution(t, sink=sink, spin=spin, cone=cone)


__all__ = ["CHANNELS", "MEAN_CHANNELS", "REVOLUTION_CHANNELS", "SAMPLE_CHANNELS", "SeriesLog",
           "TIME", "Tee", "parse_channels"]
