"""A study that ends before its plan does: stopped by Ctrl-C or a stop signal, or by a lost
worker. Its exception is raised again saying how far the study came, carrying what finished
(``partial``) for the command line to write under a name of its own."""
from __future__ import annotations

from samara_mj.core.files import OutputRefused
from samara_mj.core.signals import Terminated, deferred
from samara_mj.studies.parallel import WorkerLost

#: what ends a study early and leaves its finished work to keep
STOPS = (KeyboardInterrupt, Terminated, WorkerLost)
#: the suffix of the files of a study that did not finish (a whole study's files keep theirs)
PARTIAL = "-partial"


def restated(err: BaseException, where: str) -> tuple[BaseException, str]:
    """(the same kind of exception saying `where` the study was, e.g. "after 12 of 40 points";
    what ended it: the signal's name, or the lost worker's line)."""
    if isinstance(err, Terminated):
        return Terminated(err.signum, where), err.name
    if isinstance(err, WorkerLost):
        return WorkerLost(f"{err} {where}"), str(err)
    return KeyboardInterrupt(f"interrupted {where}"), "SIGINT"


def add_detail(err: BaseException, text: str) -> None:
    """Append to what the one line of a study that ended early says (Terminated.detail, or the
    message of KeyboardInterrupt or WorkerLost)."""
    if isinstance(err, Terminated):
        err.detail += text
    else:
        err.args = ((err.args[0] if err.args else "interrupted") + text,)


def keep_partial(err: BaseException, count: int, unit: str, write) -> None:
    """A study that ended early: write what finished (``write()``, returning the paths written
    as text, under the names of a partial set) with further stop signals held off, and say in
    its one line how many and where."""
    if count == 0:
        add_detail(err, f"; no {unit} had finished, nothing written")
        return
    with deferred():
        try:
            files = write()
        except (OSError, OutputRefused) as e:
            add_detail(err, f"; the finished {unit}s could not be written ({e})")
            return
    add_detail(err, f"; wrote the {count} finished {unit}{'s' if count != 1 else ''} "
                    f"(a partial set, marked so in its JSON): {files}")


__all__ = ["PARTIAL", "STOPS", "add_detail", "keep_partial", "restated"]
