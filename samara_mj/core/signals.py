"""Stopping a run by a signal the way Ctrl-C stops it: what ran is kept.

The command line turns SIGTERM (``timeout``, a CI cancel, ``kill``) and SIGHUP (a closed terminal
or ssh session) into :class:`Terminated`, an exception that unwinds like ``KeyboardInterrupt``:
a recording is finished with what ran, series files are written, pool workers are stopped, and
the command exits 128 + the signal's number (143, 129; 130 for Ctrl-C).

:func:`deferred` holds these signals off while a file is being finished, so a second signal
cannot cut a recording in half; the signal is delivered when the block ends.
"""
from __future__ import annotations

import contextlib
import signal
import threading

#: the signals that stop a run (those the platform has)
STOP_SIGNALS = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None),
                                 getattr(signal, "SIGHUP", None)) if s is not None)


class Terminated(BaseException):
    """A run stopped by SIGTERM or SIGHUP (handled like Ctrl-C: what ran is kept).

    signum : the signal's number. detail : where the run was (e.g. ``at t = 1.234 s of simulated
    time``), or ""."""

    def __init__(self, signum: int, detail: str = ""):
        super().__init__(signal.Signals(signum).name + (f" {detail}" if detail else ""))
        self.signum = signum
        self.detail = detail

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


def raise_terminated(signum, frame):  # noqa: ARG001 - a signal handler's signature
    """The handler of SIGTERM and SIGHUP: raise :class:`Terminated` in the main thread."""
    raise Terminated(signum)


@contextlib.contextmanager
def deferred():
    """Hold off the stop signals that Python handles (Ctrl-C, and SIGTERM, SIGHUP where the
    command line handles them) for the block; the first that came is delivered at its end."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    hit: list = []
    previous = {}
    for sig in STOP_SIGNALS:
        handler = signal.getsignal(sig)
        if callable(handler):
            previous[sig] = signal.signal(sig, lambda s, f: hit.append((s, f)))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if hit:
        signum, frame = hit[0]
        previous[signum](signum, frame)  # raises (KeyboardInterrupt, Terminated)


__all__ = ["STOP_SIGNALS", "Terminated", "deferred", "raise_terminated"]
