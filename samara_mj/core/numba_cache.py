"""Where numba keeps the compiled kernels on disk, keyed by everything they are compiled from.

numba invalidates a cached function when its own file changes, not when a function it calls in
another module does, and the passive callback bakes in MuJoCo's struct offsets. So the cache
folder is named by a digest of every source file of the package that uses numba, the numba
version and the MuJoCo version: a change to any of them starts a fresh folder, nothing stale is
ever loaded. :func:`configure` runs once, from ``samara_mj/__init__.py``, before any kernel is
compiled.

An unusable folder (no home, read-only, ``NUMBA_CACHE_DIR`` pointing nowhere writable) falls back
to a folder under the system's temporary directory, with one line on stderr saying so; the
package source tree is never written to.
"""
from __future__ import annotations

import hashlib
import importlib.metadata
import os
import sys
import tempfile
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
    """Every .py file of the package that uses numba, in a stable order."""
    import importlib.util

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
            if "numba" in f.read_text(encoding="utf-8", errors="replace"):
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
    if folder is None or not _writable(folder):
        fallback = Path(tempfile.gettempdir()) / f"samara_mj-{os.getuid() if hasattr(os, 'getuid') else 0}" / f"numba-{key}"
        if not _writable(fallback):
            fallback = Path(tempfile.mkdtemp(prefix="samara_mj-numba-"))
        sys.stderr.write(f"samara: {why}; compiled kernels are cached in {fallback}\n")
        folder = fallback
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    if "numba" in sys.modules:  # numba already imported: it reads the setting when it caches
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    return folder


def is_warm(folder: Path | None = None) -> bool:
    """Whether the cache folder already holds compiled kernels (so nothing needs compiling)."""
    folder = Path(os.environ.get("NUMBA_CACHE_DIR", "")) if folder is None else folder
    return folder.is_dir() and any(folder.rglob("*.nbi"))


__all__ = ["cache_key", "configure", "is_warm", "kernel_sources"]
