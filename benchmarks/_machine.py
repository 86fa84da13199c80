"""The first line of every benchmark: the machine and its load, which the figures depend on."""
from __future__ import annotations

import os
import platform

import mujoco


def machine_line() -> str:
    """'machine: <platform>, <cores> cores, python, mujoco; load average 1, 5, 15 min'."""
    la = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return (f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cores, python {platform.python_version()}, mujoco "
            f"{mujoco.__version__}; load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} "
            "(1, 5, 15 min)")
