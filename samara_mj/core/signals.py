"""Stopping a run by a signal the way Ctrl-C stops it: what ran is kept.

The command line turns the stop signals other than SIGINT into :class:`Terminated`, an
exception that unwinds like ``KeyboardInterrupt``: a recording is finished with what ran, series
files and a study's finished work are written, pool workers are stopped, and the command exits
128 + the signal's number (130 for Ctrl-C). They are SIGTERM (``timeout``, a CI cancel,
``kill``), SIGHUP (a closed terminal or ssh session) and the ones batch schedulers send before
they end a job: SIGXCPU (a processor-time limit reached: ``ulimit -S -t``, a queue's soft CPU
limit), SIGUSR1 and SIGUSR2 (the warnings of Slurm's ``--signal``, Grid Engine's ``-notify``, LSF
and others) and SIGALRM (a time limit's alarm). SIGQUIT (Ctrl-\\) keeps its default: it is the
way to end a process at once, with a core dump, when a stop is not wanted.

:func:`deferred` holds these signals off while a file is being finished, so a second signal
cannot cut a recording in half; the signal is delivered when the block ends.
"""
from __future__ import annotations

import contextlib
import signal
import threading

#: the signals that stop a run, keeping what ran (those the platform has)
STOP_SIGNALS = tuple(s for s in (signal.SIGINT, *(getattr(signal, name, None) for name in (
    "SIGTERM", "SIGHUP", "SIGXCPU", "SIGUSR1", "SIGUSR2", "SIGALRM"))) if s is not None)


class Terminated(BaseException):
    """A run stopped by one of the STOP_SIGNALS other than SIGINT (handled like Ctrl-C: what ran
    is kept).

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
    """The handler of the stop signals other than SIGINT: raise :class:`Terminated` in the main
    thread."""
    raise Terminated(signum)


@contextlib.contextmanager
def deferred():
    """Hold off the stop signals that Python handles (Ctrl-C, and the others where the command
    line handles them) for the block; the first that came is delivered at its end."""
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
