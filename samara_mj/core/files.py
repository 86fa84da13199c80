"""Output files written whole or not at all, and never onto anything that is not a plain file.

:func:`write_atomic` is the one writer every output of the package goes through (MJCF, CSV, JSON,
PNG, Parquet, recordings, sets of files). A regular target is written under a temporary name in
its own folder, flushed to disk and renamed onto the target, so a reader sees the old file or the
new one, never half of one. A symbolic link is followed: its target is written, the link stays. A
character device or a named pipe (``/dev/null``, ``/dev/stdout``, a FIFO) is written through, with
no rename, so the device node is never replaced (a writer that needs a path writes a temporary
file elsewhere, which is then copied through). A directory, a block
device or a socket is refused, and so is an output that is one of the run's inputs.

Refusals raise :class:`OutputRefused` (bad input: the command line exits 2): a folder that is
not one or cannot be written, a relative path when the working directory was deleted. A failure
while writing (a full disk, a file-size limit, a device that refuses the bytes) raises ``OSError``
naming the output, not its temporary file (a failed run: exit 1), and the temporary file is
removed. :func:`room` and :func:`check_room` tell, before a long run, whether the disk (and the
process's file-size limit, ``ulimit -f``) leaves room for its output.
"""
from __future__ import annotations

import errno
import math
import os
import secrets
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Callable, Iterable, Sequence, Union

try:
    import resource  # POSIX only: the file-size limit (ulimit -f)
except ImportError:  # pragma: no cover - Windows
    resource = None

#: what a file is written from: text (UTF-8), bytes, a finished file (a Path: its bytes are
#: copied), or a callable that writes the file at the path it is given
Content = Union[str, bytes, Path, Callable[[Path], None]]


class OutputRefused(ValueError):
    """An output path that must not be written (a directory, a device node that is not a
    character device, one of the inputs). ``str(err)`` is one line naming the path."""


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def cwd_gone() -> bool:
    """Whether the working directory has been deleted (a relative path then leads nowhere)."""
    try:
        os.getcwd()
    except FileNotFoundError:
        return True
    except OSError:
        return False
    return False


def check_folder(path: str | os.PathLike, flag: str) -> Path:
    """The nearest existing folder at or above `path`, checked to be a folder this process can
    write in; raises OutputRefused (it is a file, read-only, or the working directory is gone)."""
    text = os.fspath(path)
    if not os.path.isabs(text) and cwd_gone():
        raise OutputRefused(f"{flag}: the working directory no longer exists; give an absolute "
                            f"path for {text}")
    probe = Path(text)
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise OutputRefused(f"{flag}: {probe} is not a directory")
    if probe.exists() and not os.access(probe, os.W_OK | os.X_OK):
        raise OutputRefused(f"{flag}: {probe} is not writable")
    return probe


def check_output(path: str | os.PathLike, *, inputs: Iterable[str | os.PathLike] = (),
                 flag: str = "output") -> Path:
    """The path an output to `path` will really write (a link's target), after the checks of the
    module docstring; raises OutputRefused. Creates nothing."""
    text = os.fspath(path)
    if not text:
        raise OutputRefused(f"{flag}: the path is empty")
    if "\0" in text:
        raise OutputRefused(f"{flag}: the path holds a NUL character")
    if not os.path.isabs(text) and cwd_gone():
        raise OutputRefused(f"{flag}: the working directory no longer exists; give an absolute "
                            f"path for {text}")
    try:
        followed = os.stat(text).st_mode  # a link to a device or a pipe (/dev/stdout) is
    except OSError:                       # written through as it is: its target may be no path
        followed = None
    if followed is not None and (stat.S_ISCHR(followed) or stat.S_ISFIFO(followed)):
        if not os.access(text, os.W_OK):
            raise OutputRefused(f"{flag}: {text} is not writable")
        return Path(text)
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
    check_folder(target.parent, flag)
    return target


def room(path: str | os.PathLike, size: int = 0) -> tuple[float, int]:
    """(bytes, errno): how much a file at `path`, now `size` bytes long, may still grow, and
    what bounds it: ``ENOSPC`` the free space of its file system (what an ordinary user may
    use), ``EFBIG`` this process's file-size limit (``ulimit -f``). inf when nothing tells."""
    free, why = math.inf, errno.ENOSPC
    probe = Path(os.fspath(path))
    while not probe.is_dir() and probe != probe.parent:
        probe = probe.parent
    try:
        st = os.statvfs(probe)
        free = float(st.f_bavail) * st.f_frsize
    except (OSError, AttributeError):  # no statvfs (Windows) or no folder: nothing to tell
        pass
    if resource is not None:
        try:
            soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
            if soft != resource.RLIM_INFINITY and soft - size < free:
                free, why = float(max(0, soft - size)), errno.EFBIG
        except (OSError, ValueError):
            pass
    return free, why


def no_room(path: str | os.PathLike, free: float, why: int, what: str = "") -> OSError:
    """The OSError of an output that does not fit, naming the path and the bound."""
    kib = int(free // 1024)
    reason = (f"the file-size limit (ulimit -f) leaves {kib} KiB" if why == errno.EFBIG
              else f"the disk is full ({kib} KiB free)")
    return OSError(why, reason + (f"; {what}" if what else ""), os.fspath(path))


def check_room(path: str | os.PathLike, need: int) -> None:
    """Raise OSError (ENOSPC, EFBIG) naming `path` unless `need` bytes fit there."""
    free, why = room(path)
    if free < need:
        raise no_room(path, free, why)


def _named(err: OSError, target: Path) -> OSError:
    """The same failure, naming the output rather than its temporary file."""
    return OSError(err.errno, err.strerror or str(err), os.fspath(target))


def _never_onto_other(target: Path, flag: str) -> None:
    """Just before a rename: the target is a plain file or nothing, never a device or a folder."""
    try:
        mode = os.lstat(target).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        raise OutputRefused(f"{flag}: {target} is no longer a plain file")


def is_stream(path: Path) -> bool:
    """Whether `path` is a character device or a named pipe (written through, not replaced)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


def _emit(content: Content, dest: Path) -> None:
    if isinstance(content, Path):
        _copy(content, dest)
    elif callable(content):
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

    content : text (UTF-8), bytes, a finished file (a Path, copied), or a callable that writes the
        file at the path it is given.
    inputs : files of the run that must not be overwritten. flag : the option named in messages.
    make_parents : create missing parent folders.
    """
    target = check_output(path, inputs=inputs, flag=flag)
    if is_stream(target):
        try:
            _through(content, target)
        except OSError as err:
            raise _named(err, target) from None
        return target
    tmp = temporary_beside(target)
    try:
        if make_parents:
            target.parent.mkdir(parents=True, exist_ok=True)
        _emit(content, tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        _never_onto_other(target, flag)  # checked again just before the rename
        os.replace(tmp, target)
    except OSError as err:
        _unlink(tmp)
        raise _named(err, target) from None
    except BaseException:
        _unlink(tmp)
        raise
    return target


def _through(content: Content, target: Path) -> None:
    """Write to a character device or a pipe as it is (no rename onto it); a device that refuses
    the bytes (``/dev/full``) raises. A writer given as a callable writes a temporary file that
    is then copied through: it never sees the device's path (a library that removes its output
    on a failure would remove the device node); a finished file is copied through at once."""
    if isinstance(content, Path):
        _copy(content, target)
        return
    if not callable(content):
        data = content.encode("utf-8") if isinstance(content, str) else content
        with open(target, "wb", buffering=0) as fh:
            view = memoryview(data)
            while view:
                view = view[fh.write(view):]
        return
    folder = Path(tempfile.mkdtemp(prefix="samara-out-"))
    try:
        made = folder / (target.name or "output")
        content(made)
        _copy(made, target)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _copy(source: Path, dest: Path) -> None:
    """The bytes of the file `source` into `dest` (a file or a device), unbuffered."""
    with open(source, "rb") as src, open(dest, "wb", buffering=0) as out:
        shutil.copyfileobj(src, out, 1 << 20)


def _unlink(path: Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def write_set(files: Sequence[tuple[str | os.PathLike, Content]], *,
              inputs: Iterable[str | os.PathLike] = (), flag: str = "output") -> list[Path]:
    """Write several files as a set: every one to its temporary name first, then all renamed; a
    failure before the renames leaves none of them (and no temporary file) behind."""
    inputs = list(inputs)
    targets = [check_output(p, inputs=inputs, flag=flag) for p, _ in files]
    staged: list[tuple[Path, Path]] = []
    current = targets[0] if targets else None
    try:
        for target, (_, content) in zip(targets, files):
            current = target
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
        for tmp, target in staged:
            if tmp != target:
                _never_onto_other(target, flag)
        # devices and pipes first: they cannot be taken back, so a failure there renames nothing
        for (tmp, target), (_, content) in zip(staged, files):
            if tmp == target:
                current = target
                _through(content, target)
        for tmp, target in staged:
            if tmp != target:
                current = target
                os.replace(tmp, target)
    except BaseException as err:
        for tmp, target in staged:
            if tmp != target:
                _unlink(tmp)
        if isinstance(err, OSError) and current is not None:
            raise _named(err, current) from None
        raise
    return targets


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


__all__ = ["OutputRefused", "check_folder", "check_output", "check_room", "cwd_gone", "is_stream",
           "no_room", "room", "temporary_beside", "write_atomic", "write_set"]
