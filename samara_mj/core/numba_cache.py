"""Where numba keeps the compiled kernels on disk, keyed by everything they are compiled from.

numba invalidates a cached function when its own file changes, not when a function it calls in
another module does; a kernel also bakes in the constants it reads from other modules (the
userdata slots of :mod:`samara_mj.mj.userdata`, which never mentions numba), and the passive
callback bakes in MuJoCo's struct offsets. So the cache folder is named by a digest of every
source file of the package, the numba version and the MuJoCo version: a change to any of them
starts a fresh folder, nothing stale is ever loaded. :func:`configure` runs once, from
``samara_mj/__init__.py``, before any kernel is compiled.

An unusable folder (no home, a home that does not exist, read-only, ``NUMBA_CACHE_DIR`` pointing
nowhere writable) falls back to a folder of this user's own under the system's temporary
directory (a fresh one when that name is taken by another user or is writable by others), with
one line on stderr saying so; the package source tree is never written to, and a missing home
folder is never created. Each version's first run removes the keyed folders
beside its own that no process has used for 30 days (:func:`prune`), so that old versions' kernels
do not pile up. :func:`matplotlib_config` does the same fallback, silently, for matplotlib's font
cache when the home folder is read-only or missing.

numba's own cache files are guarded (:func:`_guard`, installed when numba is imported): each
index and data file ends in a digest of its content, checked before the file is unpickled or
its machine code handed to LLVM (a flipped byte in the object code would otherwise abort the
process inside LLVM, or run wrong code). A file that fails the check, or cannot be read back
for any other reason (cut short, emptied, garbled), costs its kernel one recompile: its files
are removed, the kernel is compiled and written afresh, and one line says so. A cache that
cannot be written (a full disk) is one line naming the folder; the kernels are then compiled
without being kept, and the command goes on.

:func:`compile_progress` reports a cold cache's compiling on stderr as it goes (numba's
``numba:compile`` event brackets each function's compilation; a warm cache compiles nothing and
says nothing).
"""
from __future__ import annotations

import contextlib
import hashlib
import glob
import importlib.machinery
import importlib.metadata
import importlib.util
import logging
import os
import shutil
import stat
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable

#: the folders of the package's source (samara_mj/, and sim/ and steady/, installed as
#: samara_mj.sim and samara_mj.steady)
_SOURCE_PACKAGES = ("samara_mj", "samara_mj.sim", "samara_mj.steady")


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - source checkouts
        return "unknown"


def kernel_sources() -> list[Path]:
    """Every .py file of the package, in a stable order: the kernels' own, and every module whose
    constants or functions they may bake in (whether or not it mentions numba)."""
    folders: list[Path] = []
    root = Path(__file__).resolve().parents[1]  # samara_mj/
    folders.append(root)
    for sub in _SOURCE_PACKAGES[1:]:
        spec = importlib.util.find_spec(sub)
        if spec is not None and spec.submodule_search_locations:
            folders.extend(Path(p) for p in spec.submodule_search_locations)
    found: dict[str, Path] = {}
    for folder in folders:
        for f in sorted(folder.rglob("*.py")):
            found[str(f.resolve())] = f
    return [found[k] for k in sorted(found)]


def cache_key() -> str:
    """16 hex digits naming the sources, numba and MuJoCo the kernels are compiled from."""
    digest = hashlib.sha256()
    digest.update(f"numba {_version('numba')} mujoco {_version('mujoco')}".encode())
    root = Path(__file__).resolve().parents[2]
    for f in kernel_sources():
        try:
            name = str(f.resolve().relative_to(root))
        except ValueError:
            name = f.name
        digest.update(name.encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        return True
    except OSError:
        return False


def _own(folder: Path) -> bool:
    """Whether a folder in the shared temporary directory is this user's alone (compiled
    kernels are loaded from it: another user's folder could hand us their code)."""
    if not hasattr(os, "getuid"):  # pragma: no cover - Windows: a per-user temporary folder
        return True
    try:
        for f in (folder.parent, folder):
            st = os.lstat(f)
            if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o022:
                return False
    except OSError:
        return False
    return True


def _home() -> str | None:
    """$HOME when it is a usable home folder: absolute, not the root, and an existing folder
    (a missing one is not created: it is not this program's to make)."""
    home = os.environ.get("HOME", "")
    if not home or not os.path.isabs(home) or home == os.sep or not os.path.isdir(home):
        return None
    return home


def _base() -> Path | None:
    """The user's cache folder ($XDG_CACHE_HOME, else ~/.cache), or None without a usable home."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if xdg and os.path.isabs(xdg):
        return Path(xdg)
    home = _home()
    return None if home is None else Path(home) / ".cache"


def configure() -> Path:
    """Point numba's cache at the keyed folder (or a temporary fallback) and guard its files
    (:func:`_guard`, now or when numba is imported); returns the folder."""
    _guard_when_imported()
    given = os.environ.get("NUMBA_CACHE_DIR")
    key = cache_key()
    if given:
        folder = Path(given)
        why = f"NUMBA_CACHE_DIR={given} is not writable"
    else:
        base = _base()
        folder = base / "samara_mj" / f"numba-{key}" if base is not None else None
        home = os.environ.get("HOME", "")
        why = "no usable home folder for the compiled-kernel cache" + (
            f" (HOME={home} does not exist)" if os.path.isabs(home) and home != os.sep
            and not os.path.isdir(home) else "")
    keyed = not given  # a folder of the package's own naming, beside its other versions'
    if folder is None or not _writable(folder):
        fallback = _user_temp() / f"numba-{key}"
        keyed = _writable(fallback) and _own(fallback)
        if not keyed:
            fallback = Path(tempfile.mkdtemp(prefix="samara_mj-numba-"))
        sys.stderr.write(f"samara: {why}; compiled kernels are cached in {fallback}\n")
        folder = fallback
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    if keyed:
        _mark_used(folder)
        if not is_warm(folder):  # a new version's first run: the caches of old ones may go
            prune(folder.parent)
    if "numba" in sys.modules:  # numba already imported: it reads the setting when it caches
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    return folder


#: a version's cache not used for this long is removed when another version first runs, s
STALE_S = 30 * 86400


def _mark_used(folder: Path) -> None:
    """Stamp the folder as used now (loading kernels writes nothing, so its time would not say)."""
    with contextlib.suppress(OSError):
        os.utime(folder)


def prune(parent: Path, *, now: float | None = None) -> list[Path]:
    """Remove the ``numba-*`` cache folders under `parent` (the package's own cache folder, never
    one named by NUMBA_CACHE_DIR) that no process has used for STALE_S: every source change or
    upgrade starts a fresh folder, and the old ones would pile up (5-15 MB each). Returns what
    was removed."""
    now = time.time() if now is None else now
    removed = []
    with contextlib.suppress(OSError):
        for old in parent.glob("numba-*"):
            try:
                if not old.is_dir() or old.is_symlink() or now - old.stat().st_mtime < STALE_S:
                    continue
            except OSError:
                continue
            shutil.rmtree(old, ignore_errors=True)
            removed.append(old)
    return removed


def matplotlib_config() -> None:
    """Give matplotlib a writable config and cache folder when its own (``MPLCONFIGDIR``, else
    ``~/.config/matplotlib``) cannot be written: a temporary one of this user's, so that it does
    not warn on stderr."""
    given = os.environ.get("MPLCONFIGDIR", "")
    if given:
        return
    base = os.environ.get("XDG_CONFIG_HOME", "")
    home = _home()
    if not (base and os.path.isabs(base)):
        base = os.path.join(home, ".config") if home is not None else ""
    if base:
        probe = Path(base) / "matplotlib"
        while not probe.exists() and probe != probe.parent:
            probe = probe.parent
        if probe.is_dir() and os.access(probe, os.W_OK | os.X_OK):
            return
    folder = _user_temp() / "matplotlib"
    if not (_writable(folder) and _own(folder)):
        folder = Path(tempfile.mkdtemp(prefix="samara_mj-matplotlib-"))
    os.environ["MPLCONFIGDIR"] = str(folder)
    # a fresh folder has no font cache yet: building it is no news for the user
    logging.getLogger("matplotlib.font_manager").setLevel(logging.ERROR)


def _user_temp() -> Path:
    """This user's folder under the system's temporary directory (made 0700 if missing)."""
    user = Path(tempfile.gettempdir()) / f"samara_mj-{os.getuid() if hasattr(os, 'getuid') else 0}"
    with contextlib.suppress(OSError):
        user.mkdir(mode=0o700, exist_ok=True)
    return user


def is_warm(folder: Path | None = None) -> bool:
    """Whether the cache folder already holds compiled kernels (so nothing needs compiling)."""
    folder = Path(os.environ.get("NUMBA_CACHE_DIR", "")) if folder is None else folder
    return folder.is_dir() and any(folder.rglob("*.nbi"))


# -- numba's cache files: sealed with a digest, and a damaged one compiled again ---------------

#: what ends every cache file this package's numba writes: this marker, then the BLAKE2b digest
#: of everything before it (numba's reader stops at the end of the pickle it wrote, so the seal
#: changes nothing it reads)
_SEAL = b"samara_mj-digest"
_DIGEST_SIZE = 32


class DamagedCacheFile(Exception):
    """A cache file that is not as it was written: its digest does not match, or it has none."""

    def __init__(self, path, why: str):
        super().__init__(f"{path}: {why}")
        self.path, self.why = os.fspath(path), why


def _digest(body: bytes) -> bytes:
    return hashlib.blake2b(body, digest_size=_DIGEST_SIZE).digest()


def sealed(body: bytes) -> bytes:
    """`body` followed by its seal (the marker and its digest)."""
    return body + _SEAL + _digest(body)


def unsealed(raw: bytes, path) -> bytes:
    """The body of a sealed file's bytes; DamagedCacheFile when the seal is missing (the file
    was cut short or emptied, or not written by this package) or does not match (a changed
    byte anywhere)."""
    tail = len(_SEAL) + _DIGEST_SIZE
    if len(raw) < tail or raw[-tail:-_DIGEST_SIZE] != _SEAL:
        raise DamagedCacheFile(path, "cut short or not sealed" if raw else "empty")
    body = raw[:-tail]
    if _digest(body) != raw[-_DIGEST_SIZE:]:
        raise DamagedCacheFile(path, "its content does not match its digest")
    return body


def check_sealed(path) -> None:
    """Read the cache file at `path` and check its seal (DamagedCacheFile), before numba reads
    it; OSError as reading raises it (a missing file is numba's miss)."""
    with open(path, "rb") as f:
        unsealed(f.read(), path)


class _Sealing:
    """The file numba writes a cache file to, passed through: what is written is digested, and
    the seal follows when numba is done (numba's reader stops at the end of its pickle)."""

    def __init__(self, f):
        self._f = f
        self._digest = hashlib.blake2b(digest_size=_DIGEST_SIZE)

    def write(self, data) -> int:
        self._digest.update(data)
        return self._f.write(data)

    def seal(self) -> None:
        self._f.write(_SEAL + self._digest.digest())


def _sealed_writes(open_for_write):
    @contextlib.contextmanager
    def sealed_open_for_write(self, filepath):
        with open_for_write(self, filepath) as f:
            sealing = _Sealing(f)
            yield sealing
            sealing.seal()
    return sealed_open_for_write


def _checked_index(load_index):
    def load_sealed_index(self):
        try:
            check_sealed(self._index_path)
        except FileNotFoundError:  # no index yet: numba's empty one
            pass
        return load_index(self)
    return load_sealed_index


def _checked_data(load_data):
    def load_sealed_data(self, name):
        check_sealed(self._data_path(name))  # a missing file: OSError, numba's miss
        return load_data(self, name)
    return load_sealed_data


class _Guard:
    """What the guard of numba's cache keeps for the process."""
    imported = False       # numba is imported (its compile events can be listened to)
    guarded = False
    unwritable = False     # a write of the cache failed: no further one is tried
    damaged_said = False   # the line about a damaged file was written
    listeners: list = []   # the compile_progress displays to register when numba is imported
    lock = threading.Lock()


def _say(line: str) -> None:
    """One line on stderr ('samara: ...'), control characters escaped; nothing when stderr is
    gone."""
    text = "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii")
                   for ch in line)
    try:
        sys.stderr.write(f"samara: {text}\n")
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):
        pass


def _why(err: BaseException) -> str:
    if isinstance(err, DamagedCacheFile):
        return err.why
    text = " ".join(str(err).split())
    return type(err).__name__ + (f": {text[:80]}{'...' if len(text) > 80 else ''}"
                                 if text else "")


def _discard(cache, err: BaseException) -> None:
    """Remove the files of the function whose cache entry could not be loaded (its index and
    every data file), so that it is compiled and written afresh; say so once."""
    index = Path(cache._cache_file._index_path)
    stem = index.name[:-len(".nbi")] if index.name.endswith(".nbi") else index.name
    for f in [index, *index.parent.glob(glob.escape(stem) + ".*.nbc")]:
        with contextlib.suppress(OSError):
            f.unlink()
    with _Guard.lock:
        said, _Guard.damaged_said = _Guard.damaged_said, True
    if not said:
        where = err.path if isinstance(err, DamagedCacheFile) else str(index)
        _say(f"a damaged file in the compiled-kernel cache, {where} ({_why(err)}): removed; its "
             "kernel is compiled again")


def _guarded_load(load):
    def load_overload(self, sig, target_context):
        try:
            return load(self, sig, target_context)
        except Exception as err:  # noqa: BLE001 - whatever a damaged file raises: a miss
            _discard(self, err)
            return None
    load_overload.__doc__ = load.__doc__
    return load_overload


def _guarded_save(save):
    def save_overload(self, sig, data):
        if _Guard.unwritable:
            return
        try:
            save(self, sig, data)
        except OSError as err:
            with _Guard.lock:
                said, _Guard.unwritable = _Guard.unwritable, True
            if not said:
                why = err.strerror or " ".join(str(err).split()) or type(err).__name__
                _say(f"cannot write the compiled-kernel cache in {self._cache_path} ({why}); "
                     "this run compiles its kernels without keeping them")
    save_overload.__doc__ = save.__doc__
    return save_overload


def _guard(caching) -> None:
    """Seal numba's cache files and make a damaged or unwritable cache a recompile
    (`caching` is ``numba.core.caching``); registers the pending compile displays."""
    if _Guard.imported:
        return
    _Guard.imported = True
    for progress in list(_Guard.listeners):
        _register(progress)
    files, cache = getattr(caching, "IndexDataCacheFile", None), getattr(caching, "Cache", None)
    if (files is None or cache is None
            or not all(hasattr(files, n) for n in ("_load_index", "_load_data", "_open_for_write",
                                                    "_data_path"))
            or not all(hasattr(cache, n) for n in ("load_overload", "save_overload"))):
        return  # another numba's layout: left as it is
    _Guard.guarded = True
    files._open_for_write = _sealed_writes(files._open_for_write)
    files._load_index = _checked_index(files._load_index)
    files._load_data = _checked_data(files._load_data)
    cache.load_overload = _guarded_load(cache.load_overload)
    cache.save_overload = _guarded_save(cache.save_overload)


class _AfterImport:
    """A finder on sys.meta_path that runs `then(module)` once `name` has been imported (and
    then leaves sys.meta_path): numba is imported only by the commands that run kernels."""

    def __init__(self, name: str, then: Callable):
        self.name, self.then = name, then

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        with contextlib.suppress(ValueError):
            sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        loader = getattr(spec, "loader", None)
        if isinstance(loader, (importlib.machinery.SourceFileLoader,
                               importlib.machinery.SourcelessFileLoader)):
            run, then = loader.exec_module, self.then

            def exec_module(module):
                run(module)
                try:
                    then(module)
                except Exception:  # noqa: BLE001 - the guard never breaks numba's import
                    pass
            loader.exec_module = exec_module
        return spec


def _guard_when_imported() -> None:
    caching = sys.modules.get("numba.core.caching")
    if caching is not None:
        _guard(caching)
    elif not any(isinstance(f, _AfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport("numba.core.caching", _guard))


# -- the compile display ------------------------------------------------------------------------

#: seconds between two lines of the compile display, at least
PROGRESS_S = 5.0


class CompileProgress:
    """Counts the package's functions as numba compiles them and writes a line at most every
    `every` s: ``samara: compiling kernels: 14 done (steady.walk.family_walk), 52 s`` (the
    seconds spent compiling so far); :meth:`summary` is the last line. numba's own helpers
    (its array constructors and the like, compiled inside a kernel) are timed, not counted."""

    def __init__(self, write: Callable[[str], None], every: float = PROGRESS_S,
                 clock: Callable[[], float] = time.monotonic):
        self.write, self.every, self.clock = write, every, clock
        self.done = 0
        self.seconds = 0.0          # spent in finished outermost compilations
        self._depth = 0
        self._since = 0.0           # when the outermost compilation under way began
        self._last = None           # when a line was last written (or the first one began)
        self._lock = threading.Lock()

    def started(self, event=None) -> None:
        with self._lock:
            now = self.clock()
            if self._depth == 0:
                self._since = now
            if self._last is None:
                self._last = now
            self._depth += 1

    def ended(self, event=None) -> None:
        with self._lock:
            now = self.clock()
            self._depth = max(0, self._depth - 1)
            name = _kernel_name(event)
            if name is not None:
                self.done += 1
            spent = self.seconds + now - self._since
            if self._depth == 0:
                self.seconds = spent
            if name is None or self._last is None or now - self._last < self.every:
                return
            self._last = now
        self.write(f"samara: compiling kernels: {self.done} done ({name}), {spent:.0f} s\n")

    def summary(self) -> None:
        """The last line, when anything was compiled: how many, and the seconds it took."""
        if self.done:
            self.write(f"samara: compiling kernels: done, {self.done} in {self.seconds:.0f} s\n")


def _kernel_name(event) -> str | None:
    """'steady.walk.family_walk' for a function of the package, None for numba's own."""
    try:
        f = event.data["dispatcher"].py_func
        module = f.__module__
    except (AttributeError, KeyError, TypeError):
        return None
    if module != "samara_mj" and not module.startswith("samara_mj."):
        return None
    return f"{module.removeprefix('samara_mj.')}.{f.__qualname__}"


def _register(progress: CompileProgress) -> None:
    from numba.core import event

    class Bridge(event.Listener):
        def on_start(self, ev):
            with contextlib.suppress(Exception):
                progress.started(ev)

        def on_end(self, ev):
            with contextlib.suppress(Exception):
                progress.ended(ev)

    bridge = Bridge()
    event.register("numba:compile", bridge)
    progress._bridge = bridge


def _unregister(progress: CompileProgress) -> None:
    bridge = getattr(progress, "_bridge", None)
    if bridge is not None:
        from numba.core import event
        with contextlib.suppress(ValueError, KeyError):
            event.unregister("numba:compile", bridge)
        progress._bridge = None


@contextlib.contextmanager
def compile_progress(write: Callable[[str], None], every: float = PROGRESS_S):
    """Within the block, numba's compiling is shown through `write` (one line, with its newline,
    a call): at most a line every `every` s, then the total when the block ends normally
    (nothing at all when everything is loaded from the cache). numba need not be imported yet:
    the display starts with its import."""
    progress = CompileProgress(write, every)
    with _Guard.lock:
        _Guard.listeners.append(progress)
    if _Guard.imported:
        _register(progress)
    try:
        yield progress
    finally:
        with _Guard.lock:
            _Guard.listeners.remove(progress)
        _unregister(progress)
    progress.summary()


__all__ = ["PROGRESS_S", "STALE_S", "CompileProgress", "DamagedCacheFile", "cache_key",
           "compile_progress", "configure", "is_warm", "kernel_sources", "matplotlib_config",
           "prune", "sealed", "unsealed"]
