"""Lunar-rotation detection: means of sink, spin and cone over whole revolutions of the wing.

A drop feeds :class:`RevolutionMeans` one sample per sample step (time, the wing's azimuth about
the vertical, sink, spin, cone); a revolution completes each time the azimuth has turned once.
Lunar rotation is reached when the means over the last window of whole revolutions agree with the
means over the window before it, and nothing varies within any revolution of the window (a motion
with steady means that wobbles within each turn is not lunar rotation).
"""
from __future__ import annotations

import math

import numpy as np

#: largest spin variation within a revolution of lunar rotation, relative
SPREAD_SPIN = 1e-3
#: largest cone variation within a revolution, rad
SPREAD_CONE = math.radians(0.05)


class RevolutionMeans:
    """Means of sink, spin and cone over whole revolutions of the wing's azimuth."""

    def __init__(self):
        self.last_azimuth = None
        self.turns = 0.0
        self.acc = np.zeros(4)  # time, sink*dt, spin*dt, cone*dt
        self.done: list[tuple[float, float, float, float]] = []
        self.spread: list[tuple[float, float]] = []  # (spin, cone) max - min within each revolution
        self._lo = np.full(2, np.inf)
        self._hi = np.full(2, -np.inf)

    def add(self, t, dt, azimuth, sink, spin, cone) -> bool:
        """Accumulate one sample; True when a revolution completed."""
        if self.last_azimuth is None:
            self.last_azimuth = azimuth
            return False
        d = (azimuth - self.last_azimuth + math.pi) % (2 * math.pi) - math.pi
        self.last_azimuth = azimuth
        self.turns += d / (2 * math.pi)
        self.acc += (dt, sink * dt, spin * dt, cone * dt)
        self._lo = np.minimum(self._lo, (spin, cone))
        self._hi = np.maximum(self._hi, (spin, cone))
        if abs(self.turns) >= 1.0:
            self.turns -= math.copysign(1.0, self.turns)
            span = self.acc[0]
            self.done.append((t, self.acc[1] / span, self.acc[2] / span, self.acc[3] / span))
            self.spread.append(tuple(self._hi - self._lo))
            self.acc[:] = 0.0
            self._lo[:] = np.inf
            self._hi[:] = -np.inf
            return True
        return False

    def _windows(self, window_time):
        """Means (sink, spin, cone) over the last whole revolutions spanning `window_time` s and
        over as many revolutions before them, or None while there are too few."""
        if not self.done:
            return None
        ends = np.array([r[0] for r in self.done])
        n = int(np.count_nonzero(ends > ends[-1] - window_time))
        if n < 1 or 2 * n + 1 > len(self.done):
            return None
        rows = np.array(self.done)
        span = np.diff(ends)  # durations of revolutions 1..; revolution 0 is dropped
        w_last, w_prev = span[-n:], span[-2 * n:-n]
        m_last = (w_last / w_last.sum()) @ rows[-n:, 1:4]
        m_prev = (w_prev / w_prev.sum()) @ rows[-2 * n:-n, 1:4]
        return m_last, m_prev

    def window_mean(self, window_time):
        """Mean (sink, spin, cone) over the last revolutions spanning `window_time` s, or None."""
        w = self._windows(window_time)
        return None if w is None else tuple(float(v) for v in w[0])

    def steady(self, window_time, rel_tol, cone_tol):
        """The window mean if it agrees with the mean over the window before it, else None.

        A slow exponential approach with time constant tau leaves an error of about (change
        between windows) x tau / window_time, which the tolerances keep well inside the 0.5 %
        the comparison needs."""
        w = self._windows(window_time)
        if w is None:
            return None
        m_last, m_prev = w
        n = int(np.count_nonzero(np.array([r[0] for r in self.done]) > self.done[-1][0] - window_time))
        spread = np.array(self.spread[-n:])
        if np.any(spread[:, 0] > SPREAD_SPIN * abs(m_last[1])) or np.any(spread[:, 1] > SPREAD_CONE):
            return None  # steady means, but not a lunar rotation: the motion varies within a turn
        ok = (abs(m_last[0] - m_prev[0]) <= rel_tol * abs(m_last[0])
              and abs(m_last[1] - m_prev[1]) <= rel_tol * abs(m_last[1])
              and abs(m_last[2] - m_prev[2]) <= cone_tol)
        return tuple(float(v) for v in m_last) if ok else None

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


__all__ = ["RevolutionMeans", "SPREAD_CONE", "SPREAD_SPIN"]
