"""When a drop recording logs a scene frame: the frame rate against the spin, per sample or in bulk.

The scene is logged at ``frames_per_revolution`` frames per revolution of the spin (24 by default,
never fewer than 20, so the wing's turn reads as motion, not as a strobe), at least
``display_rate_hz`` (the slow start) and at most ``max_frame_rate_hz`` (frames only come at samples
anyway: every 2 ms in a drop). Frames are spaced 1/rate apart on average: the next one is due a
frame interval after the previous one was due, not after it came, so a rate that is not a whole
fraction of the sample rate is still kept. The rule is the same whether it runs sample by sample
(:meth:`FrameClock.due`, :meth:`FrameClock.advance`) or over a batch of states
(:meth:`FrameClock.due_rows`), and its state carries from batch to batch, so the frames do not
depend on where the batches end.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .blueprint import NS


def _positive(label: str, v) -> None:
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise ValueError(f"{label} must be a positive number, not {v!r}")


@dataclass(frozen=True)
class FrameRule:
    """The scene's frame rate: display_rate_hz, the fewest frames per simulated second, Hz (the
    slow start of a drop; also the rate when no spin is given); frames_per_revolution, frames per
    revolution of the spin (at least 20); max_frame_rate_hz, the most frames per simulated second,
    Hz (keeps a fast spin's recording light). Raises ValueError on a rule that is not one."""

    display_rate_hz: float = 30.0
    frames_per_revolution: float = 24.0
    max_frame_rate_hz: float = 600.0

    def __post_init__(self):
        _positive("display_rate_hz", self.display_rate_hz)
        _positive("frames_per_revolution", self.frames_per_revolution)
        _positive("max_frame_rate_hz", self.max_frame_rate_hz)
        if self.frames_per_revolution < 20:
            raise ValueError(f"frames_per_revolution must be at least 20, not "
                             f"{self.frames_per_revolution!r}")
        if self.max_frame_rate_hz < self.display_rate_hz:
            raise ValueError(f"max_frame_rate_hz {self.max_frame_rate_hz!r} is below "
                             f"display_rate_hz {self.display_rate_hz!r}")


@numba.njit(cache=True, nogil=True)
def _walk_due(tn, steps, due, none_due):
    """The frame rule's walk over a batch (:meth:`FrameClock.due_rows`): the rows of times tn
    (n,) int ns that are due, each moving the next frame's time `due` (ns; none_due: none yet,
    the first row is due) on by its frame interval steps[i] (ns), or a whole interval past a
    late frame. Returns (rows (k,) int64, the next frame's time)."""
    rows = np.empty(tn.size, dtype=np.int64)
    k = 0
    for i in range(tn.size):
        t = tn[i]
        if none_due or t >= due:
            rows[k] = i
            k += 1
            step = steps[i]
            due = t + step if none_due or t >= due + step else due + step
            none_due = False
    return rows[:k], due


class FrameClock:
    """The frame rule's state: the next frame's time, the spin that sets the rate, the fastest
    spin seen (``max_spin``, rad/s)."""

    def __init__(self, rule: FrameRule):
        self.rule = rule
        self._rate = float(rule.display_rate_hz)
        self._per_rev = float(rule.frames_per_revolution)
        self._max_rate = float(rule.max_frame_rate_hz)
        self.spin = 0.0                                 # |spin| at the last frame check, rad/s
        self.next_ns: int | None = None                 # when the next frame is due, ns
        self.max_spin = 0.0                             # the fastest |spin| seen, rad/s

    def rate(self, spin: float | None = None) -> float:
        """Scene frames per simulated second, Hz, at spin (rad/s; None: the last one given)."""
        w = self.spin if spin is None else abs(float(spin))
        per_rev = self._per_rev * w / (2.0 * math.pi) if math.isfinite(w) else 0.0
        return min(self._max_rate, max(self._rate, per_rev))

    def step_ns(self) -> int:
        """The frame interval at the current spin, ns."""
        return max(1, int(round(NS / self.rate())))

    def due(self, tn: int, spin: float | None = None) -> bool:
        """True when sim time tn (ns) has reached the next frame; spin (rad/s; a non-finite one
        is ignored) sets the rate of the frames from here on. The first call is due."""
        if spin is not None:
            w = abs(float(spin))
            if math.isfinite(w):
                self.spin = w
                if w > self.max_spin:
                    self.max_spin = w
        return self.next_ns is None or tn >= self.next_ns

    def advance(self, tn: int, step: int) -> None:
        """A frame at tn (ns) with the frame interval step (ns): when the next one is due."""
        due = self.next_ns
        if due is None or tn >= due + step:     # the first frame, or late by a whole interval
            self.next_ns = tn + step
        elif tn >= due:                          # due: the next one an interval after this one was due
            self.next_ns = due + step

    def due_rows(self, tn: np.ndarray, spin: np.ndarray) -> np.ndarray:
        """The rows of a batch of samples (times tn (n,) ns, spins (n,) rad/s, in order) that get
        a frame: :meth:`due` and the interval of :meth:`advance`, sample by sample, with the
        rule's state (the next frame's time, the last finite spin, the fastest spin) carried from
        batch to batch. The rates are vectorized (the same arithmetic as :meth:`rate`); only the
        walk from one due frame to the next is a loop, compiled (:func:`_walk_due`)."""
        w = np.abs(np.asarray(spin, dtype=float))
        ok = np.isfinite(w)
        if not ok.all():                 # a non-finite spin leaves the last finite one in force
            last = np.maximum.accumulate(np.where(ok, np.arange(len(w)), -1))
            w = np.where(last >= 0, w[np.maximum(last, 0)], self.spin)
        if ok.any():
            self.max_spin = max(self.max_spin, float(w[ok].max()))
        if len(w):
            self.spin = float(w[-1])
        rate = np.minimum(self._max_rate, np.maximum(self._rate, self._per_rev * w / (2.0 * math.pi)))
        steps = np.maximum(1, np.rint(NS / rate)).astype(np.int64)
        due = self.next_ns
        rows, due = _walk_due(np.ascontiguousarray(tn, dtype=np.int64), steps,
                              -1 if due is None else due, due is None)
        self.next_ns = int(due) if len(tn) or self.next_ns is not None else None
        return rows
