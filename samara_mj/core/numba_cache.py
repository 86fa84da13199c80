"""Where numba keeps the compiled kernels on disk, keyed by everything they are compiled from.

numba invalidates a cached function when its own file changes, not when a function it calls in
another module does; a kernel also bakes in the constants it reads from other modules (the
userdata slots of :mod:`samara_mj.mj.userdata`, which never mentions numba), and the passive
callback bakes in MuJoCo's struct offsets. So the cache folder is named by a digest of every
source file of the package, the numba version and the MuJoCo version: a change to any of them
starts a fresh folder, nothing stale is ever loaded. :func:`configure` runs once, from
``samara_mj/__init__.py``, before any kernel is compiled.

An unusable folder (no home, read-only, ``NUMBA_CACHE_DIR`` pointing nowhere writable) falls back
to a folder of this user's own under the system's temporary directory (a fresh one when that
name is taken by another user or is writable by others), with one line on stderr saying so; the
package source tree is never written to. Each version's first run removes the keyed folders
beside its own that no process has used for 30 days (:func:`prune`), so that old versions' kernels
do not pile up. :func:`matplotlib_config` does the same fallback, silently, for matplotlib's font
cache when the home folder is read-only.
"""
from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import importlib.util
import logging
import os
import shutil
import stat
import sys
import tempfile
import time
from pathlib import Path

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


def _base() -> Path | None:
    """The user's cache folder ($XDG_CACHE_HOME, else ~/.cache), or None without a usable home."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if xdg and os.path.isabs(xdg):
        return Path(xdg)
    home = os.environ.get("HOME", "")
    if not home or not os.path.isabs(home) or home == os.sep:
        return None
    return Path(home) / ".cache"


def configure() -> Path:
    """Point numba's cache at the keyed folder (or a temporary fallback); returns the folder."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    key = cache_key()
    if given:
        folder = Path(given)
        why = f"NUMBA_CACHE_DIR={given} is not writable"
    else:
        base = _base()
        folder = base / "samara_mj" / f"numba-{key}" if base is not None else None
        why = "no usable home folder for the compiled-kernel cache"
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
    home = os.environ.get("HOME", "")
    if not (base and os.path.isabs(base)):
        base = os.path.join(home, ".config") if home and os.path.isabs(home) and home != os.sep \
            else ""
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


__all__ = ["STALE_S", "cache_key", "configure", "is_warm", "kernel_sources", "matplotlib_config",
           "prune"]
