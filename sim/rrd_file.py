"""Where a recording's ``.rrd`` file goes and how it is made whole: paths, checks, the final rename.

A recording is written under a temporary name beside the target (``.NAME.PID.part``,
:func:`temporary_path`), finished, checked by reading its manifest back (:func:`validate_rrd`),
and only then renamed onto the target (:func:`move_into_place`): an interrupted run leaves either
the complete recording of what ran or nothing. The output location is checked before anything
runs (:func:`prepare_output`), and a temporary file of a killed process is removed by the next
recording to the same path.
"""
from __future__ import annotations

import contextlib
import os
import pathlib
import re
import warnings
from glob import escape as glob_escape
from typing import Sequence

from rerun.chunk import RrdReader

from .about import overrides_digest

RECORDINGS_DIR = "recordings"


def default_path(name: str, overrides: Sequence[str] = ()) -> pathlib.Path:
    """``recordings/<name>.rrd`` relative to the current directory (the name made file-safe);
    with ``--set`` overrides, ``recordings/<name>-<digest>.rrd``, the digest of the overrides
    (:func:`samara_mj.sim.about.overrides_digest`), so that a drop of a changed configuration
    does not replace the nominal one's recording."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._") or "recording"
    digest = overrides_digest(overrides)
    return pathlib.Path(RECORDINGS_DIR) / (f"{safe}-{digest}.rrd" if digest else f"{safe}.rrd")


def temporary_path(path: pathlib.Path) -> pathlib.Path:
    """The hidden name a recording is written under until it is finished."""
    return path.parent / f".{path.name}.{os.getpid()}.part"


def prepare_output(path: pathlib.Path) -> None:
    """Make the default ``recordings/`` directory if it is missing (no other directory is made),
    refuse a location that cannot be written (an OSError subclass naming the path, one line) and
    remove the temporary files of this output left by processes that no longer exist."""
    if path.parent == pathlib.Path(RECORDINGS_DIR) and not path.parent.exists():
        try:                            # the default location (however it was spelt) is made
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise type(e)(f"cannot write recording {path}: cannot create directory "
                          f"{path.parent} ({e.strerror or e})") from None
    check_output(path)
    remove_stale_parts(path)


def check_output(path: pathlib.Path) -> None:
    """Refuse an output location that cannot be written, with one line naming the path."""
    parent = path.parent
    if path.is_dir():
        raise IsADirectoryError(f"cannot write recording {path}: it is a directory")
    if not parent.exists():
        raise FileNotFoundError(f"cannot write recording {path}: directory {parent} does not exist")
    if not parent.is_dir():
        raise NotADirectoryError(f"cannot write recording {path}: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot write recording {path}: directory {parent} is not writable")


def remove_stale_parts(path: pathlib.Path) -> None:
    """Remove temporary files of this output left by processes that no longer exist (kill -9)."""
    for part in path.parent.glob(f".{glob_escape(path.name)}.*.part"):
        pid = part.name[len(path.name) + 2:-len(".part")]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            with contextlib.suppress(OSError):
                part.unlink()
        except (PermissionError, OverflowError, OSError):
            pass


def validate_rrd(path: pathlib.Path, recording_id: str) -> None:
    """Raise unless the file is a finished .rrd (footer and manifest) holding our recording."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reader = RrdReader(path)
        stores = [s for s in reader.recordings() if s.recording_id == recording_id]
        if not stores:
            raise ValueError("the recording store is missing")
        reader.store(store=stores[0])    # reads the footer's manifest: fails on a truncated file


def move_into_place(tmp: pathlib.Path, path: pathlib.Path) -> None:
    """Flush the finished temporary file to disk, rename it onto `path` and flush the
    directory, so that the complete file, and only it, is there after a crash."""
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    with contextlib.suppress(OSError):
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
