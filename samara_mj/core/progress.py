"""One progress display for every long command, on tqdm: a bar on stderr when stderr is a
terminal, nothing otherwise (pipes, files, CI logs stay clean).

``progress`` is what the library functions accept: None (a bar when stderr is a terminal), True or
False (forced on or off), or a callable ``f(done, total)`` that is told instead.
"""
from __future__ import annotations

import sys
from typing import Callable, Union

from tqdm import tqdm

ProgressArg = Union[None, bool, Callable[[float, float], None]]


def _on_terminal() -> bool:
    stream = sys.stderr
    try:
        return bool(stream is not None and stream.isatty())
    except (AttributeError, ValueError):
        return False


class Progress:
    """A progress display of `total` units; use as a context manager.

    total : units of work (points, seconds of simulated time, ...). desc : what is running.
    unit : the unit's name. progress : see the module docstring.
    """

    def __init__(self, total: float, desc: str, *, unit: str = "it", progress: ProgressArg = None):
        self.total = float(total)
        self.done = 0.0
        self._callback = progress if callable(progress) else None
        shown = _on_terminal() if progress is None else (progress is True)
        self._bar = None
        if shown and self._callback is None:
            is_int = float(total).is_integer() and unit != "s"
            self._bar = tqdm(total=int(total) if is_int else float(total), desc=desc, unit=unit,
                             file=sys.stderr, leave=False, dynamic_ncols=True,
                             bar_format=None if is_int else
                             "{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.0f} " + unit
                             + " [{elapsed}<{remaining}]{postfix}")

    def advance(self, amount: float = 1.0, note: str | None = None) -> None:
        """Count `amount` more units done; `note` replaces the text shown beside the bar."""
        self.done += amount
        if self._callback is not None:
            self._callback(self.done, self.total)
        if self._bar is not None:
            self._bar.update(amount)
            if note is not None:
                self._bar.set_postfix_str(note, refresh=False)

    def set(self, done: float, note: str | None = None) -> None:
        """Set the units done (for work measured by a clock, e.g. simulated time)."""
        self.advance(done - self.done, note)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def note(text: str, *, progress: ProgressArg = None) -> None:
    """One line on stderr saying what a long silent step is doing (only where a bar would show)."""
    if (_on_terminal() if progress is None else progress is True):
        sys.stderr.write(f"samara: {text}\n")
        sys.stderr.flush()


__all__ = ["Progress", "ProgressArg", "note"]
