"""samara_mj: steady lunar rotation, MuJoCo transients and design of samara-wing decelerators."""
from __future__ import annotations

import hashlib
import importlib.util
import os
from pathlib import Path

__version__ = "0.1.0"


#: the modules holding numba kernels or what they read at compile time
_KERNEL_MODULES = {"aero.py", "inflow.py", "cords.py", "tables.py", "userdata.py", "params.py",
                   "lunar.py", "equations.py", "callback.py", "stability.py"}


def _numba_cache_dir() -> None:
    """Point numba's on-disk cache at a folder keyed by the package's source.

    numba invalidates a cached function when its own file changes, not when a function it calls
    in another module does; the kernels here call across modules, so their modules' source
    together is the key (editing any other file leaves the cache alone).
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    digest = hashlib.sha256()
    folders = [Path(__file__).parent]
    for sub in ("samara_mj.sim", "samara_mj.steady"):
        spec = importlib.util.find_spec(sub)
        if spec is not None and spec.submodule_search_locations:
            folders.extend(Path(p) for p in spec.submodule_search_locations)
    for folder in folders:
        for f in sorted(folder.glob("*.py")):
            if f.name in _KERNEL_MODULES:
                digest.update(f.name.encode())
                digest.update(f.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    path = base / "samara_mj" / f"numba-{digest.hexdigest()[:16]}"
    os.environ["NUMBA_CACHE_DIR"] = str(path)
    try:  # numba already imported by the caller: it reads the setting when it writes a cache
        import sys

        if "numba" in sys.modules:
            sys.modules["numba"].config.CACHE_DIR = str(path)
    except Exception:  # pragma: no cover - caching is an optimisation only
        pass


_numba_cache_dir()
