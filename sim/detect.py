"""Lunar-rotation detection: means of sink, spin and cone over whole revolutions of the wing.

Every sample step a compiled pass (:func:`advance`) reads each drop's state and updates its row of
a track array (:data:`K`): the sink, spin and cone of the sample, the wing's azimuth about the
vertical, the turns since the last whole revolution and the sums and extremes over the current
revolution, and, in the wind tunnel, the speed controller. One pass serves one drop
(:func:`samara_mj.sim.drop.run_drop`, a track of one row) and a batch of them
(:func:`samara_mj.sim.batch.run_batch`, a row each), so a batched drop computes exactly what the
same drop computes alone.

When a revolution completes, its means go to that drop's :class:`RevolutionMeans`. Lunar rotation
is reached when the means over the last window of whole revolutions agree with the means over the
window before it, and nothing varies within any revolution of the window (a motion with steady
means that wobbles within each turn is not lunar rotation).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from samara_mj.core.layout import slots
from samara_mj.mj.userdata import U

#: largest spin variation within a revolution of lunar rotation, relative: lunar rotation is
#: judged by its per-revolution means standing still; a small bounded oscillation within each
#: revolution (a saturated mode, a residual twist) is reported beside it, and only one beyond
#: these (the bounds an outcome calls bounded, samara_mj.studies.outcome) is a wobble
SPREAD_SPIN = 1e-2
#: largest cone variation within a revolution, rad
SPREAD_CONE = math.radians(1.0)

#: PID gains of the tunnel's speed controller: 1/s, 1/s^2, dimensionless
TUNNEL_KP, TUNNEL_KI, TUNNEL_KD = 6.0, 3.0, 4.0

#: One drop's row of the track array.
K, K_SIZE = slots("K", (
    ("M1", 1), ("M2", 1),          # centerbody and tip mass, kg (inputs)
    ("TUNNEL", 1),                 # 1: the tunnel's controller sets the vertical air speed
    ("Z_REF", 1),                  # tunnel: the height the controller holds, m
    ("INTEGRAL", 1),               # tunnel: the controller's integral term, m/s
    ("AZIMUTH", 1),                # the wing's azimuth at the last sample, rad (NaN: none yet)
    ("TURNS", 1),                  # turns since the last whole revolution
    ("SUM_T", 1), ("SUM_SINK", 1), ("SUM_SPIN", 1), ("SUM_CONE", 1),  # over the revolution
    ("SUM_VX", 1), ("SUM_VY", 1),  # the c.g.'s horizontal velocity (ground axes) over it
    ("LO_SPIN", 1), ("LO_CONE", 1), ("HI_SPIN", 1), ("HI_CONE", 1),
    ("SINK", 1), ("SPIN", 1), ("CONE", 1),  # this sample: m/s (through the air), rad/s, rad
    ("REV", 1),                    # 1: a revolution completed at this sample
    ("REV_SINK", 1), ("REV_SPIN", 1), ("REV_CONE", 1),  # its means
    ("REV_DSPIN", 1), ("REV_DCONE", 1),                 # its spreads (max - min)
    ("REV_VX", 1), ("REV_VY", 1),                       # its mean drift, m/s
    ("Z", 1),                      # height of the system c.g. at this sample, m
    ("BAD", 1),                    # 1: the state is not finite
))


def new_track(masses) -> np.ndarray:
    """A track (n, K_SIZE) for drops of the given (centerbody, tip) masses, kg, (n, 2)."""
    masses = np.asarray(masses, dtype=float).reshape(-1, 2)
    track = np.zeros((masses.shape[0], K_SIZE))
    track[:, K.M1] = masses[:, 0]
    track[:, K.M2] = masses[:, 1]
    track[:, K.AZIMUTH] = math.nan
    _clear_revolution(track)
    return track


def _clear_revolution(track):
    track[:, K.LO_SPIN] = track[:, K.LO_CONE] = math.inf
    track[:, K.HI_SPIN] = track[:, K.HI_CONE] = -math.inf


def start_tunnel(track: np.ndarray, row: int, qpos: np.ndarray, upflow: float) -> None:
    """Put drop `row` under the tunnel's speed controller: it holds the system c.g. at its height
    in `qpos` (nq,) and starts from the air speed `upflow`, m/s."""
    m1, m2 = track[row, K.M1], track[row, K.M2]
    track[row, K.TUNNEL] = 1.0
    track[row, K.Z_REF] = (m1 * qpos[2] + m2 * qpos[9]) / (m1 + m2)
    track[row, K.INTEGRAL] = upflow


@numba.njit(cache=True, error_model="numpy")
def advance(qpos, qvel, user, rows, sample_dt, track):
    """One sample step of the drops `rows` (k,) int64: qpos (n, 14), qvel (n, 12), user (n, nu)
    are the drops' states (all n rows; only `rows` are read), track (n, K_SIZE) their tracks.

    Sets SINK, SPIN, CONE, REV (and the revolution's means and spreads) and BAD of each row; in
    the tunnel also the vertical air speed in the userdata. The quantities come straight from
    the centerbody's quaternion (its axis z1 is the third row of the rotation): the spin is the
    angular velocity along z1, the cone the angle of z1 from the vertical, the azimuth that of the
    tip about the centerbody.
    """
    two_pi = 2.0 * math.pi
    for r in range(rows.shape[0]):
        i = rows[r]
        q = qpos[i]
        v = qvel[i]
        tr = track[i]
        tr[K.REV] = 0.0
        s = 0.0
        for j in range(q.shape[0]):
            s += q[j] * q[j]
        for j in range(v.shape[0]):
            s += v[j] * v[j]
        if not math.isfinite(s):
            tr[K.BAD] = 1.0
            continue
        w, x, y, z = q[3], q[4], q[5], q[6]
        n = w * w + x * x + y * y + z * z
        r20 = 2.0 * (x * z - w * y) / n
        r21 = 2.0 * (y * z + w * x) / n
        r22 = 1.0 - 2.0 * (x * x + y * y) / n
        m1, m2 = tr[K.M1], tr[K.M2]
        tr[K.Z] = (m1 * q[2] + m2 * q[9]) / (m1 + m2)
        if tr[K.TUNNEL] != 0.0:
            # PID on the system c.g. (which the cords' vibration does not move): U = U_i - kp e -
            # kd v_z, U_i' = -ki e; with the drag slope a = 2 g / V the loop s^3 + a (kd + 1) s^2
            # + a kp s + a ki is stable and settles in a few seconds for a from 0.6 to 1.2 1/s
            err = tr[K.Z] - tr[K.Z_REF]
            vc = (m1 * v[2] + m2 * v[8]) / (m1 + m2)
            tr[K.INTEGRAL] -= sample_dt * TUNNEL_KI * err
            upflow = tr[K.INTEGRAL] - TUNNEL_KP * err - TUNNEL_KD * vc
            user[i, U.WIND + 2] = upflow
            user[i, U.WIND + 5] = upflow
        sink = user[i, U.WIND + 2] - v[2]
        spin = r20 * v[3] + r21 * v[4] + r22 * v[5]
        cone = math.acos(max(-1.0, min(1.0, r22)))
        azimuth = math.atan2(q[8] - q[1], q[7] - q[0])
        tr[K.SINK], tr[K.SPIN], tr[K.CONE] = sink, spin, cone
        last = tr[K.AZIMUTH]
        tr[K.AZIMUTH] = azimuth
        if math.isnan(last):
            continue
        d = azimuth - last + math.pi
        d -= two_pi * math.floor(d / two_pi)
        tr[K.TURNS] += (d - math.pi) / two_pi
        tr[K.SUM_T] += sample_dt
        tr[K.SUM_SINK] += sink * sample_dt
        tr[K.SUM_SPIN] += spin * sample_dt
        tr[K.SUM_CONE] += cone * sample_dt
        tr[K.SUM_VX] += (m1 * v[0] + m2 * v[6]) / (m1 + m2) * sample_dt
        tr[K.SUM_VY] += (m1 * v[1] + m2 * v[7]) / (m1 + m2) * sample_dt
        tr[K.LO_SPIN] = min(tr[K.LO_SPIN], spin)
        tr[K.LO_CONE] = min(tr[K.LO_CONE], cone)
        tr[K.HI_SPIN] = max(tr[K.HI_SPIN], spin)
        tr[K.HI_CONE] = max(tr[K.HI_CONE], cone)
        if abs(tr[K.TURNS]) >= 1.0:
            tr[K.TURNS] -= 1.0 if tr[K.TURNS] > 0.0 else -1.0
            span = tr[K.SUM_T]
            tr[K.REV] = 1.0
            tr[K.REV_SINK] = tr[K.SUM_SINK] / span
            tr[K.REV_SPIN] = tr[K.SUM_SPIN] / span
            tr[K.REV_CONE] = tr[K.SUM_CONE] / span
            tr[K.REV_DSPIN] = tr[K.HI_SPIN] - tr[K.LO_SPIN]
            tr[K.REV_DCONE] = tr[K.HI_CONE] - tr[K.LO_CONE]
            tr[K.REV_VX] = tr[K.SUM_VX] / span
            tr[K.REV_VY] = tr[K.SUM_VY] / span
            tr[K.SUM_T] = tr[K.SUM_SINK] = tr[K.SUM_SPIN] = tr[K.SUM_CONE] = 0.0
            tr[K.SUM_VX] = tr[K.SUM_VY] = 0.0
            tr[K.LO_SPIN] = tr[K.LO_CONE] = math.inf
            tr[K.HI_SPIN] = tr[K.HI_CONE] = -math.inf


class RevolutionMeans:
    """Means of sink, spin and cone over whole revolutions of the wing's azimuth, one drop."""

    def __init__(self):
        self.done: list[tuple[float, float, float, float]] = []  # (t_end, sink, spin, cone)
        self.spread: list[tuple[float, float]] = []  # (spin, cone) max - min within each
        self.drift_v: list[tuple[float, float]] = []  # mean horizontal c.g. velocity, m/s
        self._ends: list[float] = []

    def complete(self, t: float, row: np.ndarray) -> None:
        """Record the revolution that `row` (a track row, REV set) completed at time t, s."""
        self.done.append((t, float(row[K.REV_SINK]), float(row[K.REV_SPIN]),
                          float(row[K.REV_CONE])))
        self.spread.append((float(row[K.REV_DSPIN]), float(row[K.REV_DCONE])))
        self.drift_v.append((float(row[K.REV_VX]), float(row[K.REV_VY])))
        self._ends.append(t)

    def _count(self, window_time: float) -> int:
        """Revolutions that ended within `window_time` s of the last one."""
        ends = self._ends
        n = 0
        while n < len(ends) and ends[-1 - n] > ends[-1] - window_time:
            n += 1
        return n

    def _windows(self, window_time):
        """Means (sink, spin, cone) over the last whole revolutions spanning `window_time` s and
        over as many revolutions before them, or None while there are too few."""
        if not self.done:
            return None
        n = self._count(window_time)
        if n < 1 or 2 * n + 1 > len(self.done):
            return None
        rows = np.array(self.done[-2 * n - 1:])
        span = np.diff(rows[:, 0])  # durations of the revolutions; the oldest only starts one
        w_last, w_prev = span[-n:], span[:n]
        m_last = (w_last / w_last.sum()) @ rows[-n:, 1:4]
        m_prev = (w_prev / w_prev.sum()) @ rows[1:n + 1, 1:4]
        return m_last, m_prev

    def window_drift(self, window_time) -> tuple[float, float] | None:
        """Mean horizontal velocity (vx, vy), m/s, of the c.g. over the last revolutions spanning
        `window_time` s (weighted as :meth:`window_mean`), or None."""
        if self._windows(window_time) is None:
            return None
        n = self._count(window_time)
        span = np.diff(np.array(self._ends[-n - 1:]))
        v = (span / span.sum()) @ np.array(self.drift_v[-n:])
        return float(v[0]), float(v[1])

    def window_mean(self, window_time):
        """Mean (sink, spin, cone) over the last revolutions spanning `window_time` s, or None."""
        w = self._windows(window_time)
        return None if w is None else tuple(float(v) for v in w[0])

    def steady(self, window_time, rel_tol, cone_tol, *, spread_spin=SPREAD_SPIN,
               spread_cone=SPREAD_CONE):
        """The window mean if it agrees with the mean over the window before it and no
        revolution of the window varies by more than `spread_spin` (relative) in spin or
        `spread_cone` (rad) in cone, else None.

        A slow exponential approach with time constant tau leaves an error of about (change
        between windows) x tau / window_time, which the tolerances keep well inside the 0.5 %
        the comparison needs."""
        w = self._windows(window_time)
        if w is None:
            return None
        m_last, m_prev = w
        spread = np.array(self.spread[-self._count(window_time):])
        if np.any(spread[:, 0] > spread_spin * abs(m_last[1])) or np.any(spread[:, 1] > spread_cone):
            return None  # steady means, but not a lunar rotation: the motion varies within a turn
        ok = (abs(m_last[0] - m_prev[0]) <= rel_tol * abs(m_last[0])
              and abs(m_last[1] - m_prev[1]) <= rel_tol * abs(m_last[1])
              and abs(m_last[2] - m_prev[2]) <= cone_tol)
        return tuple(float(v) for v in m_last) if ok else None

    def window_spread(self, window_time) -> tuple[float, float] | None:
        """Largest (spin rad/s, cone rad) variation within a revolution of the last window, or
        None before there is one: the oscillation a lunar rotation keeps."""
        if self._windows(window_time) is None:
            return None
        s = np.max(np.array(self.spread[-self._count(window_time):]), axis=0)
        return float(s[0]), float(s[1])

    def last_spread(self, n: int = 20) -> tuple[float, float]:
        """Largest (spin rad/s, cone rad) variation within any of the last n revolutions."""
        if not self.spread:
            return 0.0, 0.0
        s = np.max(np.array(self.spread[-n:]), axis=0)
        return float(s[0]), float(s[1])

    def drift(self, window_time: float) -> tuple[float, float, float] | None:
        """Change of the (sink, spin, cone) means between the last two windows, or None."""
        w = self._windows(window_time)
        if w is None:
            return None
        return tuple(float(v) for v in (w[0] - w[1]))


__all__ = ["K", "K_SIZE", "RevolutionMeans", "SPREAD_CONE", "SPREAD_SPIN", "TUNNEL_KD",
           "TUNNEL_KI", "TUNNEL_KP", "advance", "new_track", "start_tunnel"]
