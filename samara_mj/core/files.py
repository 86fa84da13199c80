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

Every wait on a pipe is bounded: a named pipe given as an output waits PIPE_WAIT_S for a process
to read it and then fails (one line, no hang), and a write that makes no progress for PIPE_STALL_S
(a reader that stopped reading) fails too; :func:`read_input` does the same for a pipe given as an
input. The temporary files of runs that died before their rename (``kill -9``) are removed by the
next write into the same folder.
"""
from __future__ import annotations

import contextlib
import errno
import math
import os
import re
import secrets
import select
import shutil
import stat
import tempfile
import time
from pathlib import Path
from typing import Callable, Iterable, Sequence, Union

try:
    import resource  # POSIX only: the file-size limit (ulimit -f)
except ImportError:  # pragma: no cover - Windows
    resource = None

#: what a file is written from: text (UTF-8), bytes, a finished file (a Path: its bytes are
#: copied), or a callable that writes the file at the path it is given
Content = Union[str, bytes, Path, Callable[[Path], None]]
#: s a named pipe waits for the process at its other end to open it
PIPE_WAIT_S = 10.0
#: s a pipe may make no progress (its reader stopped reading, its writer stopped writing)
PIPE_STALL_S = 60.0
#: the longest file name most file systems take, bytes
NAME_MAX = 255
#: the temporary name's tail after the target's name: ``.PID.RANDOM.part``
_PART = re.compile(r"\.(\d+)(?:\.[0-9a-f]{8})?\.part$")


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
    if len(os.fsencode(target.name)) > NAME_MAX:
        raise OutputRefused(f"{flag}: the file name is longer than {NAME_MAX} bytes "
                            f"({_shown(target.name)})")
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
    """A fresh hidden name in the target's folder (``.NAME.PID.RANDOM.part``; NAME cut short
    where the whole would pass NAME_MAX bytes)."""
    tail = f".{os.getpid()}.{secrets.token_hex(4)}.part"
    room_left = NAME_MAX - 1 - len(tail)
    name = os.fsencode(target.name)[:room_left].decode(errors="ignore")
    return target.parent / f".{name}{tail}"


def remove_dead_parts(folder: Path) -> list[Path]:
    """Remove the temporary files (``.NAME.PID[.RANDOM].part``) in `folder` of processes that
    no longer exist: a run killed before its rename (``kill -9``, the out-of-memory killer)
    leaves one behind. Another live process's, and this one's, are left alone. Returns what
    was removed."""
    removed = []
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            m = _PART.search(entry.name)
            if not (entry.name.startswith(".") and m) or int(m.group(1)) == os.getpid():
                continue
            try:
                os.kill(int(m.group(1)), 0)
            except ProcessLookupError:
                with contextlib.suppress(OSError):
                    if entry.is_file(follow_symlinks=False):
                        os.unlink(entry.path)
                        removed.append(Path(entry.path))
            except (PermissionError, OverflowError, OSError):  # alive (another user's), or odd
                pass
    return removed


def _shown(text: str, limit: int = 80) -> str:
    """text as an error message may echo it: at most `limit` characters."""
    return text if len(text) <= limit else text[:limit - 3] + "..."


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
        remove_dead_parts(target.parent)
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
        with _open_stream(target) as fd:
            _write_all(fd, data, target)
        return
    folder = Path(tempfile.mkdtemp(prefix="samara-out-"))
    try:
        made = folder / (target.name or "output")
        content(made)
        _copy(made, target)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _copy(source: Path, dest: Path) -> None:
    """The bytes of the file `source` into `dest` (a file or a device), unbuffered; a pipe's
    waits bounded (:func:`_open_stream`)."""
    if not is_stream(dest):
        with open(source, "rb") as src, open(dest, "wb", buffering=0) as out:
            shutil.copyfileobj(src, out, 1 << 20)
        return
    with open(source, "rb") as src, _open_stream(dest) as fd:
        while chunk := src.read(1 << 20):
            _write_all(fd, chunk, dest)


@contextlib.contextmanager
def _open_stream(target: Path):
    """A descriptor open for writing on a character device or a pipe. A named pipe waits at most
    PIPE_WAIT_S for a reader (opening it would otherwise block for ever) and is then written in
    non-blocking mode (:func:`_write_all` bounds each wait)."""
    if not stat.S_ISFIFO(os.stat(target).st_mode):
        fd = os.open(target, os.O_WRONLY)
    else:
        deadline = time.monotonic() + PIPE_WAIT_S
        while True:
            try:
                fd = os.open(target, os.O_WRONLY | os.O_NONBLOCK)
                break
            except OSError as err:
                if err.errno != errno.ENXIO:  # ENXIO: no process has the pipe open to read
                    raise
                if time.monotonic() >= deadline:
                    raise OSError(errno.ENXIO, f"no process reads from the pipe (waited "
                                               f"{PIPE_WAIT_S:g} s)", os.fspath(target)) from None
                time.sleep(0.05)
    try:
        yield fd
    finally:
        os.close(fd)


def _write_all(fd: int, data: bytes, target: Path) -> None:
    """Write all of data to fd; a pipe that takes nothing for PIPE_STALL_S fails (OSError
    naming the target) instead of blocking for ever."""
    view = memoryview(data)
    while view:
        try:
            n = os.write(fd, view)
        except BlockingIOError:
            n = 0
        if n:
            view = view[n:]
            continue
        _, ready, _ = select.select([], [fd], [], PIPE_STALL_S)
        if not ready:
            raise OSError(errno.ETIMEDOUT, f"the pipe took nothing for {PIPE_STALL_S:g} s (its "
                                           "reader stopped reading)", os.fspath(target))


def read_input(path: str | os.PathLike, limit: int) -> bytes:
    """The bytes of an input file, at most limit + 1 of them (the caller tells a file that is too
    large). A named pipe waits at most PIPE_WAIT_S for a process to write into it and
    PIPE_STALL_S between its writes, and is read once per process: a second read of the same
    pipe gets the same bytes. OSError as ``open`` raises it; ETIMEDOUT naming the path where a
    pipe's writer does not come or stops."""
    text = os.fspath(path)
    if not stat.S_ISFIFO(os.stat(text).st_mode):
        with open(text, "rb") as fh:
            return fh.read(limit + 1)
    key = os.path.realpath(text)
    if key in _PIPES_READ:
        return _PIPES_READ[key]
    fd = os.open(text, os.O_RDONLY | os.O_NONBLOCK)
    chunks, size, started = [], 0, False
    try:
        while size <= limit:
            # a pipe no writer has opened yet shows no event at all: wait for the first
            ready, _, _ = select.select([fd], [], [], PIPE_STALL_S if started else PIPE_WAIT_S)
            if not ready:
                why = ("no process writes to the pipe" if not started else
                       "the pipe's writer stopped writing")
                wait = PIPE_STALL_S if started else PIPE_WAIT_S
                raise OSError(errno.ETIMEDOUT, f"{why} (waited {wait:g} s)", text)
            try:
                chunk = os.read(fd, min(1 << 16, limit + 1 - size))
            except BlockingIOError:
                continue
            if not chunk:
                if started:
                    break
                time.sleep(0.01)  # no writer yet (or one that opened and wrote nothing)
                started = True    # ... a second EOF in a row ends it
                continue
            started = True
            chunks.append(chunk)
            size += len(chunk)
    finally:
        os.close(fd)
    _PIPES_READ[key] = data = b"".join(chunks)
    return data


#: the pipes :func:`read_input` has read in this process, by real path
_PIPES_READ: dict[str, bytes] = {}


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
            remove_dead_parts(target.parent)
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


__all__ = ["NAME_MAX", "OutputRefused", "PIPE_STALL_S", "PIPE_WAIT_S", "check_folder",
           "check_output", "check_room", "cwd_gone", "is_stream", "no_room", "read_input",
           "remove_dead_parts", "room", "temporary_beside", "write_atomic", "write_set"]
