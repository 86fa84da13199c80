"""Output files written whole or not at all, and never onto anything that is not a plain file.

:func:`write_atomic` is the one writer every output of the package goes through (MJCF, CSV, JSON,
PNG, Parquet, recordings, sets of files). A regular target is written under a temporary name in
its own folder, flushed to disk and renamed onto the target, so a reader sees the old file or the
new one, never half of one. A symbolic link is followed: its target is written, the link stays. A
character device or a named pipe (``/dev/null``, ``/dev/stdout``, a FIFO) is written through, with
no temporary file and no rename, so the device node is never replaced. A directory, a block
device or a socket is refused, and so is an output that is one of the run's inputs.

Refusals raise :class:`OutputRefused` (bad input: the command line exits 2); a failure while
writing (a full disk, a file-size limit, a device that refuses the bytes) raises ``OSError`` (a
failed run: exit 1), and the temporary file is removed.
"""
from __future__ import annotations

import os
import secrets
import stat
from pathlib import Path
from typing import Callable, Iterable, Sequence, Union

Content = Union[str, bytes, Callable[[Path], None]]


class OutputRefused(ValueError):
    """An output path that must not be written (a directory, a device node that is not a
    character device, one of the inputs). ``str(err)`` is one line naming the path."""


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_output(path: str | os.PathLike, *, inputs: Iterable[str | os.PathLike] = (),
                 flag: str = "output") -> Path:
    """The path an output to `path` will really write (a link's target), after the checks of the
    module docstring; raises OutputRefused. Creates nothing."""
    text = os.fspath(path)
    if not text:
        raise OutputRefused(f"{flag}: the path is empty")
    if "\0" in text:
        raise OutputRefused(f"{flag}: the path holds a NUL character")
    target = Path(os.path.realpath(text)) if os.path.islink(text) else Path(text)
    for other in inputs:
        if other is not None and os.fspath(other) and _same_file(target, Path(os.fspath(other))):
            raise OutputRefused(f"{flag}: {text} is one of the inputs; refusing to overwrite it")
    try:
        mode = os.stat(target).st_mode
    except (FileNotFoundError, NotADirectoryError):
        mode = None
    except OSError as err:
        raise OutputRefused(f"{flag}: cannot use {text}: {err.strerror or err}") from None
    if mode is not None:
        if stat.S_ISDIR(mode):
            raise OutputRefused(f"{flag}: {text} is a directory")
        if stat.S_ISBLK(mode) or stat.S_ISSOCK(mode):
            raise OutputRefused(f"{flag}: {text} is a device or socket, not a file")
    parent = target.parent
    probe = parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise OutputRefused(f"{flag}: {probe} is not a directory")
    return target


def is_stream(path: Path) -> bool:
    """Whether `path` is a character device or a named pipe (written through, not replaced)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


def _emit(content: Content, dest: Path) -> None:
    if callable(content):
        content(dest)
    else:
        data = content.encode("utf-8") if isinstance(content, str) else content
        with open(dest, "wb") as fh:
            fh.write(data)
            fh.flush()


def temporary_beside(target: Path) -> Path:
    """A fresh hidden name in the target's folder (``.NAME.PID.RANDOM.part``)."""
    return target.parent / f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.part"


def write_atomic(path: str | os.PathLike, content: Content, *,
                 inputs: Iterable[str | os.PathLike] = (), flag: str = "output",
                 make_parents: bool = True) -> Path:
    """Write `content` to `path` whole or not at all; returns the path written (a link's target).

    content : text (UTF-8), bytes, or a callable that writes the file at the path it is given.
    inputs : files of the run that must not be overwritten. flag : the option named in messages.
    make_parents : create missing parent folders.
    """
    target = check_output(path, inputs=inputs, flag=flag)
    if is_stream(target):
        if callable(content):
            content(target)
        else:
            data = content.encode("utf-8") if isinstance(content, str) else content
            with open(target, "wb", buffering=0) as fh:
                fh.write(data)
        return target
    if make_parents:
        target.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_beside(target)
    try:
        _emit(content, tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        # checked again just before the rename: never onto anything but a plain file
        if target.exists() and not target.is_file():
            raise OutputRefused(f"{flag}: {target} is no longer a plain file")
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return target


def write_set(files: Sequence[tuple[str | os.PathLike, Content]], *,
              inputs: Iterable[str | os.PathLike] = (), flag: str = "output") -> list[Path]:
    """Write several files as a set: every one to its temporary name first, then all renamed; a
    failure before the renames leaves none of them (and no temporary file) behind."""
    inputs = list(inputs)
    targets = [check_output(p, inputs=inputs, flag=flag) for p, _ in files]
    staged: list[tuple[Path, Path]] = []
    try:
        for target, (_, content) in zip(targets, files):
            if is_stream(target):
                staged.append((target, target))
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = temporary_beside(target)
            staged.append((tmp, target))
            _emit(content, tmp)
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.chmod(tmp, 0o666 & ~_umask())
        for (tmp, target), (_, content) in zip(staged, files):
            if tmp == target:
                _emit(content, target)
            else:
                os.replace(tmp, target)
    except BaseException:
        for tmp, target in staged:
            if tmp != target:
                try:
                    os.unlink(tmp)
                except OSError:
                    pass
        raise
    return targets


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


__all__ = ["OutputRefused", "check_output", "is_stream", "temporary_beside", "write_atomic",
           "write_set"]
