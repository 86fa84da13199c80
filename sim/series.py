"""The time series of a drop kept in memory, for files other than a Rerun recording, and the
interface between :func:`samara_mj.sim.drop.run_drop` and its recorders.

:class:`SeriesLog` takes the recorder calls of ``run_drop`` (the same interface as
:class:`samara_mj.sim.recording.DropRecorder`) and keeps the samples as rows of numbers;
:mod:`samara_mj.sim.export` writes them as CSV, Parquet or a PNG figure. :class:`Tee` hands
every call to several recorders, so one drop feeds a recording and a log together.

The recorder interface. A drop calls, on its recorder:

* ``start(layout)`` once, before the first sample: the drop's constants (:class:`DropLayout`);
* ``add_state(t, qpos, ten_length, motion, userdata)`` every sample: the raw state, SI (see
  :meth:`StateBuffer.append`). A recorder only copies it into preallocated arrays
  (:class:`StateBuffer`, about a microsecond); the unit conversions, the cord tensions and (for a
  recording) the scene are computed in bulk, vectorized, when the buffer is read or sent;
* ``revolution(t, sink=, spin=, cone=)`` at the end of each whole revolution (SI means over it);
* ``add_sample(t, **values)`` for the means over the trailing window, once a revolution (user
  units, the key names the unit); also the way to log any other series by hand.

Units: the sample keys name their unit (``sink_rate_ft_s``, ``spin_rate_hz``, ``cone_angle_deg``,
``tension_leading_edge_lbf`` ...: the paper's units, converted from the SI state by
:func:`sample_columns`); the per-revolution means of :meth:`SeriesLog.revolution` are kept under
``rev_sink_rate_ft_s``, ``rev_spin_rate_hz`` and ``rev_cone_angle_deg`` (converted from SI there).
Times are simulated seconds.

A :class:`SeriesLog` adds, from the states, the altitude ``altitude_ft`` (:data:`POSE_CHANNELS`:
the height of the centerbody c.m. above the ground of the drop, z = 0, ft), after every other
channel so that the columns before it keep their places; and its tip twist ``tip_twist_deg`` is
unwrapped (:func:`unwrapped`: the kernel's twist is an atan2, which jumps by 360 deg when the rod
turns past 180 deg; the log's turns on continuously).
"""
from __future__ import annotations

import math
from array import array
from dataclasses import dataclass

import numpy as np

from samara_mj.core import geometry, units
from samara_mj.core.layout import O, O_SIZE

#: the sample keys of a drop, in the order they are written (the channels ``--channels`` picks)
SAMPLE_CHANNELS = (("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg", "flap_angle_deg",
                    "tip_twist_deg", "inflow_ft_s")
                   + tuple(f"tension_{name}_lbf" for name in geometry.CORD_NAMES))
#: the means over the trailing window of whole revolutions (at the end of each revolution)
MEAN_CHANNELS = ("mean_sink_rate_ft_s", "mean_spin_rate_hz", "mean_cone_angle_deg")
#: the means over each whole revolution (the strobe), at the end of it
REVOLUTION_CHANNELS = ("rev_sink_rate_ft_s", "rev_spin_rate_hz", "rev_cone_angle_deg")
#: what a :class:`SeriesLog` adds from the pose of each state: the height of the centerbody c.m.
#: above the ground of the drop (z = 0, the release `altitude` below it), ft
ALTITUDE = "altitude_ft"
POSE_CHANNELS = (ALTITUDE,)
#: every channel, in the order of the columns (those added later come last, so that a reader that
#: counts columns still finds the earlier ones where they were)
CHANNELS = SAMPLE_CHANNELS + MEAN_CHANNELS + REVOLUTION_CHANNELS + POSE_CHANNELS
#: the time column, s of simulated time
TIME = "t_s"


@dataclass(frozen=True, eq=False)
class DropLayout:
    """The constants of a drop that its recorders need to turn the raw per-sample state of
    ``add_state`` into series and a scene; handed over once, by ``start(layout)``.

    nq : length of MuJoCo's qpos (14: the centerbody's free joint x, y, z, qw, qx, qy, qz, then
        the tip's). ntendon : number of MuJoCo tendons (length of ``ten_length``).
    tendons : (4,) int, the cords' indices into ``ten_length``, in ``geometry.CORDS`` order.
    cord_stiffness : (4,) N/m, cord_rest : (4,) m: the cords' springs, which pull only when
        stretched (as :meth:`samara_mj.sim.drop.Flight.tensions`).
    root_sites : (2, 3) m, the wing root's leading and trailing edge in the centerbody frame.
    tip_sites : (2, 3) m, the tip rod's leading- and trailing-edge ends in the tip frame.
    body_radius, body_height : m, the centerbody cylinder. rod_length : m, the tip rod drawn.
    scan_cant : rad, the sensor boresight's cant from the centerbody axis (-z1, about x1).
    kernel_offset : where the aerodynamic kernel's output row (``samara_mj.core.layout.O``,
        O_SIZE values) starts in the ``userdata`` array given to ``add_state`` (MuJoCo's
        userdata: ``samara_mj.mj.userdata.U.OUT``; 0 for a bare kernel row).
    """

    nq: int
    ntendon: int
    tendons: np.ndarray
    cord_stiffness: np.ndarray
    cord_rest: np.ndarray
    root_sites: np.ndarray
    tip_sites: np.ndarray
    body_radius: float
    body_height: float
    rod_length: float
    scan_cant: float = 0.0
    kernel_offset: int = 0

    def tensions(self, lengths: np.ndarray) -> np.ndarray:
        """Cord tensions (n, 4), N, from tendon lengths (n, ntendon), m (:func:`cord_tensions`,
        as the drop computes them: the numbers are the drop's to the last bit)."""
        lengths = np.asarray(lengths, dtype=float).reshape(-1, self.ntendon)
        return cord_tensions(lengths, self.tendons, self.cord_stiffness, self.cord_rest)


def cord_tensions(lengths: np.ndarray, tendons: np.ndarray, stiffness: np.ndarray,
                  rest: np.ndarray) -> np.ndarray:
    """Cord tensions (..., 4), N, from MuJoCo's tendon lengths (..., ntendon), m: the cords'
    indices `tendons` (4,), their springs' stiffness (4,) N/m and rest lengths (4,) m; a cord
    pulls only when stretched (MuJoCo's spring with its dead band)."""
    return stiffness * np.maximum(lengths[..., tendons] - rest, 0.0)


class StateBuffer:
    """A drop's raw per-sample state in preallocated arrays: filled a row per sample (one
    compiled copy, :func:`samara_mj.sim.rows.copy_row`; no conversion), read in bulk. Rows from
    n on are stale.

    t : (capacity,) s. motion : (capacity, 3) sink m/s (through the air, positive down), spin
    rad/s, cone rad, as the revolution detection measures them. kernel : (capacity, O_SIZE) the
    aerodynamic kernel's output row (``samara_mj.core.layout.O``: in-flow m/s, flap and twist
    rad, ... SI), taken from ``userdata`` at kernel_offset. qpos : (capacity, nq) MuJoCo's qpos,
    m and unit quaternions (w, x, y, z), or None when not kept (pose=False: a series log draws
    no scene). lengths : (capacity, ntendon) MuJoCo's tendon lengths, m. n : the rows filled.
    All five are column blocks (views) of one array of rows, filled a row at a time.
    """

    __slots__ = ("t", "motion", "kernel", "qpos", "lengths", "n", "capacity", "_k0", "_nq",
                 "_ntendon", "_rows", "_no_pose", "_copy_row")

    def __init__(self, capacity: int, *, nq: int, ntendon: int, kernel_offset: int = 0,
                 pose: bool = True):
        self._k0 = int(kernel_offset)
        self._nq = int(nq) if pose else 0
        self._ntendon = int(ntendon)
        self._no_pose = np.empty(0)
        from .rows import copy_row  # compiled: loaded with the first buffer, not with the module
        self._copy_row = copy_row
        self.capacity = max(1, int(capacity))
        self._allocate(0)
        self.n = 0

    def _allocate(self, keep: int) -> None:
        """Rows for the capacity, the first `keep` of the old ones copied over; the views."""
        a, b = 4 + O_SIZE, 4 + O_SIZE + self._nq
        rows = np.empty((self.capacity, b + self._ntendon))
        if keep:
            rows[:keep] = self._rows[:keep]
        self._rows = rows
        self.t = rows[:, 0]
        self.motion = rows[:, 1:4]
        self.kernel = rows[:, 4:a]
        self.qpos = rows[:, a:b] if self._nq else None
        self.lengths = rows[:, b:]

    def append(self, t, qpos, ten_length, motion, userdata) -> bool:
        """Copy one sample in; True when the buffer is now full (the caller empties or grows it).

        t : s. qpos : (nq,) (ignored when the pose is not kept). ten_length : (ntendon,) m.
        motion : (3,) sink m/s, spin rad/s, cone rad. userdata : an array holding the kernel's
        output row at kernel_offset (MuJoCo's userdata: no copy of it is made to pass it).
        Arrays are copied (they may be views of MuJoCo's data, which the next step overwrites).
        The row counts only once it is complete (n is raised last), so an interruption in the
        middle of a copy leaves no half-written sample behind.
        """
        i = self.n
        try:
            done = self._copy_row(self._rows, i, t, motion, userdata, self._k0,
                                  qpos if self._nq else self._no_pose, ten_length)
        except TypeError:  # not float arrays (lists, ints ...)
            done = False
        if not done:  # converted and copied by numpy, which names a size that does not fit
            self._copy_converted(i, t, qpos, ten_length, motion, userdata)
        self.n = i = i + 1
        return i == self.capacity

    def _copy_converted(self, i, t, qpos, ten_length, motion, userdata) -> None:
        kernel = np.asarray(userdata, dtype=float)[self._k0:self._k0 + O_SIZE]
        if len(kernel) != O_SIZE:
            raise ValueError(f"userdata holds {len(kernel)} values from kernel_offset "
                             f"{self._k0}, not the kernel's {O_SIZE}")
        self.t[i] = t
        self.motion[i] = motion
        self.kernel[i] = kernel
        if self.qpos is not None:
            self.qpos[i] = qpos
        self.lengths[i] = ten_length

    def grow(self) -> None:
        """Double the capacity, keeping the rows filled."""
        self.capacity *= 2
        self._allocate(self.n)


def sample_columns(motion: np.ndarray, kernel: np.ndarray, tensions: np.ndarray) -> dict[str, np.ndarray]:
    """The per-sample series of :data:`SAMPLE_CHANNELS` in their units (ft/s, Hz, deg, lbf), each
    (n,), from n states: motion (n, 3) and kernel (n, O_SIZE) (:class:`StateBuffer`) and the cord
    tensions (n, 4), N.

    Vectorized with the same operations (``units``' divisions, ``np.degrees``) a per-sample
    ``units``/``math.degrees`` conversion does, so the numbers are the same to the last bit.
    """
    out = {
        "sink_rate_ft_s": units.m_s_to_ft_s(motion[:, 0]),
        "spin_rate_hz": units.rad_s_to_hz(motion[:, 1]),
        "cone_angle_deg": np.degrees(motion[:, 2]),
        "flap_angle_deg": np.degrees(kernel[:, O.FLAP]),
        "tip_twist_deg": np.degrees(kernel[:, O.TWIST]),
        "inflow_ft_s": units.m_s_to_ft_s(kernel[:, O.INFLOW]),
    }
    for j, name in enumerate(geometry.CORD_NAMES):
        out[f"tension_{name}_lbf"] = units.n_to_lbf(tensions[:, j])
    return out


def unwrapped(angle: np.ndarray) -> np.ndarray:
    """Angles (n,), rad, with the jumps of 2 pi that an atan2 makes past +-pi taken out
    (``numpy.unwrap``: a step between neighbours of more than pi is taken as the short way
    round). A value that needs no turn added is returned as it is, to the bit (-0.0 stays -0.0)."""
    angle = np.asarray(angle, dtype=float)
    turned = np.unwrap(angle)
    return np.where(turned == angle, angle, turned)


def pose_columns(qpos: np.ndarray) -> dict[str, np.ndarray]:
    """The series of :data:`POSE_CHANNELS` (each (n,)) from n poses qpos (n, nq), MuJoCo's (the
    centerbody's free joint first: x, y, z m, then its quaternion): the altitude, ft."""
    return {ALTITUDE: units.m_to_ft(qpos[:, 2])}


class _NoDrop:
    """Stands in for the state buffer before ``start`` (and after close): ``add_state`` fails
    with a message instead of a check on every sample."""

    n = 0

    def __init__(self, message: str):
        self.message = message

    def append(self, *state) -> bool:
        raise RuntimeError(self.message)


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

    The recorder interface of ``run_drop`` (see the module docstring): :meth:`start` and
    :meth:`add_state` (the raw state, kept in a growing :class:`StateBuffer`, converted when read),
    :meth:`add_sample` (values at a time; several calls at the same time fill one row),
    :meth:`revolution`, and :meth:`frame_due` (always False: a log keeps no scene) and
    :meth:`log_frame` (does nothing) for callers that drive a scene by hand.

    From the states the log also keeps the altitude (:data:`POSE_CHANNELS`), and it unwraps the
    tip twist over the drop (:func:`unwrapped`, on the radians, before they are turned into deg).
    """

    def __init__(self):
        # compact columns (16 bytes a value, not a dict a row): a long drop has 500 rows a second
        self._times = array("d")
        self._cols: dict[str, tuple[array, array]] = {}    # key -> (row indices, values)
        self.revolutions: list[tuple[float, float, float, float]] = []   # (t s, sink, spin, cone) SI
        self._layout: DropLayout | None = None
        self._states = _NoDrop("SeriesLog.add_state before start(layout)")
        self._state_rows = array("q")                      # the row of each buffered state
        # (states converted, their columns, their tip twist as the kernel gives it, rad)
        self._converted: tuple[int, dict[str, np.ndarray], np.ndarray] = (0, {}, np.empty(0))

    # -- the recorder interface -----------------------------------------------------------------
    def start(self, layout: DropLayout) -> None:
        """The drop's constants (before its first :meth:`add_state`); a second drop logged into
        the same log continues its rows (states so far are converted with their own layout)."""
        if self._states.n:
            self._freeze_states()
        self._layout = layout
        self._states = StateBuffer(4096, nq=layout.nq, ntendon=layout.ntendon,
                                   kernel_offset=layout.kernel_offset, pose=True)
        self._state_rows = array("q")

    def add_state(self, t, qpos, ten_length, motion, userdata) -> None:
        """One sample's raw state at sim time t, s (arguments: :meth:`StateBuffer.append`). Its
        row holds the :data:`SAMPLE_CHANNELS` and :data:`POSE_CHANNELS`, converted when read."""
        t = round(float(t), 9)       # the nanosecond grid of the recording's sim_time
        times = self._times
        if not (times and times[-1] == t):
            times.append(t)
        if self._states.append(t, qpos, ten_length, motion, userdata):
            self._states.grow()
        self._state_rows.append(len(times) - 1)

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

    # -- the states, in bulk ----------------------------------------------------------------------
    def _state_columns(self) -> dict[str, np.ndarray]:
        """Every state's :data:`SAMPLE_CHANNELS` and :data:`POSE_CHANNELS` (one array per key, a
        value per state, in the order of the states), converted once and again only when states
        came since; the tip twist unwrapped over all of them."""
        done, cols, twist = self._converted
        b = self._states
        n = self._n_states()
        if n == done:
            return cols
        new = sample_columns(b.motion[done:n], b.kernel[done:n],
                             self._layout.tensions(b.lengths[done:n]))
        new.update(pose_columns(b.qpos[done:n]))
        cols = {k: np.concatenate([cols[k], v]) if k in cols else v for k, v in new.items()}
        # the twist, rad, of every state so far, unwrapped as one series (a turn made before
        # the last conversion carries on into the states that came after it)
        twist = np.concatenate([twist, b.kernel[done:n, O.TWIST]])
        cols["tip_twist_deg"] = np.degrees(unwrapped(twist))
        self._converted = (n, cols, twist)
        return cols

    def _n_states(self) -> int:
        """The states with a row (an interruption between the two appends of add_state leaves
        one of them a state ahead)."""
        return min(self._states.n, len(self._state_rows))

    def _freeze_states(self) -> None:
        """Move the buffered states into the by-key columns (before a new layout replaces the
        one they were taken with)."""
        rows = np.frombuffer(self._state_rows, dtype=np.int64)[:self._n_states()]
        for k, v in self._state_columns().items():
            col = self._cols.get(k)
            if col is None:
                col = self._cols[k] = (array("q"), array("d"))
            col[0].extend(rows.tolist())
            col[1].extend(v.tolist())
        self._converted = (0, {}, np.empty(0))

    # -- reading ----------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._times)

    @property
    def keys(self) -> tuple[str, ...]:
        """The keys logged, the known channels in :data:`CHANNELS` order, then any others."""
        have = set(self._cols)
        if self._n_states():
            have.update(SAMPLE_CHANNELS + POSE_CHANNELS)
        known = [k for k in CHANNELS if k in have]
        return tuple(known + [k for k in self._cols if k not in CHANNELS])

    def times(self) -> np.ndarray:
        """The row times, s (n,)."""
        return np.frombuffer(self._times, dtype=np.float64).copy()

    def column(self, key: str) -> np.ndarray:
        """A key's values (n,), NaN in rows without it (the window means come once a revolution)."""
        out = np.full(len(self._times), math.nan)
        if self._n_states() and key in SAMPLE_CHANNELS + POSE_CHANNELS:
            rows = np.frombuffer(self._state_rows, dtype=np.int64)[:self._n_states()]
            out[rows] = self._state_columns()[key]
        col = self._cols.get(key)
        if col is not None and col[0]:   # what add_sample gave (it wins in a row both filled)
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

    ``frame_due`` (the hand-driven scene) is True when any member's frame is due, and the frame
    that follows goes only to those members (each keeps its own frame rate); the states of
    ``add_state`` go to every member, each picking its own frames from them.
    """

    def __init__(self, *recorders):
        self.recorders = tuple(r for r in recorders if r is not None)
        self._due: tuple = ()

    def start(self, layout: DropLayout) -> None:
        for r in self.recorders:
            r.start(layout)

    def add_state(self, t, qpos, ten_length, motion, userdata) -> None:
        for r in self.recorders:
            r.add_state(t, qpos, ten_length, motion, userdata)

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


__all__ = ["ALTITUDE", "CHANNELS", "DropLayout", "MEAN_CHANNELS", "POSE_CHANNELS",
           "REVOLUTION_CHANNELS", "SAMPLE_CHANNELS", "SeriesLog", "StateBuffer", "TIME", "Tee",
           "cord_tensions", "parse_channels", "pose_columns", "sample_columns", "unwrapped"]
