"""samara_mj: steady lunar rotation, MuJoCo transients and design of samara-wing decelerators.

Layers, each importing only from those below it (docs/architecture.md):
``samara_mj.cli`` > ``samara_mj.studies`` > ``samara_mj.sim`` | ``samara_mj.steady`` >
``samara_mj.mj`` > ``samara_mj.core``.
"""
from __future__ import annotations

import os as _os

from .core import numba_cache as _numba_cache

# Rerun's SDK logs its own (ANSI-coloured) lines on stderr, e.g. when its file writer fails on a
# full disk; the package says in one line what happened and what was kept. RUST_LOG=warn (or
# any value the user sets) brings them back.
_os.environ.setdefault("RUST_LOG", "off")

__version__ = "0.2.0"

_numba_cache.configure()
_numba_cache.matplotlib_config()
