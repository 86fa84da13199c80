"""How many threads a process steps MuJoCo's batches on (drops, the stability's revolutions)."""
from __future__ import annotations

import os

_one = False  # set in the workers of a process pool, which already uses every core


def default_threads() -> int:
    """The cores this process may run on; 1 in a pool worker (:func:`one_thread`)."""
    if _one:
        return 1
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - platforms without affinity
        return os.cpu_count() or 1


def one_thread() -> None:
    """Make :func:`default_threads` 1 in this process: a pool worker beside others, one a core,
    would otherwise start a thread for every core."""
    global _one
    _one = True


__all__ = ["default_threads", "one_thread"]
