"""samara_mj: steady lunar rotation, MuJoCo transients and design of samara-wing decelerators.

Layers, each importing only from those below it (docs/architecture.md):
``samara_mj.cli`` > ``samara_mj.studies`` > ``samara_mj.sim`` | ``samara_mj.steady`` >
``samara_mj.mj`` > ``samara_mj.core``.
"""
from __future__ import annotations

from .core import numba_cache as _numba_cache

__version__ = "0.2.0"

_numba_cache.configure()
_numba_cache.matplotlib_config()
