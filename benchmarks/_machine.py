"""What every benchmark shares: its command line from its docstring, and its first line, the
machine and its load, which the figures depend on."""
from __future__ import annotations

import argparse
import os
import platform

import mujoco


def machine_line(**versions: str) -> str:
    """'machine: <platform>, <cores> cores, python, mujoco[, name version ...]; load average
    1, 5, 15 min', with the versions of further libraries the figures depend on (name=version;
    a '_' in the name is written '-')."""
    la = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    more = "".join(f", {k.replace('_', '-')} {v}" for k, v in versions.items())
    return (f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cores, python {platform.python_version()}, mujoco "
            f"{mujoco.__version__}{more}; load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} "
            "(1, 5, 15 min)")


def parser(doc: str) -> argparse.ArgumentParser:
    """A benchmark's argument parser: its docstring's first paragraph as the description, the
    rest as the epilog of --help."""
    return argparse.ArgumentParser(description=" ".join(doc.split("\n\n")[0].split()),
                                   formatter_class=argparse.RawDescriptionHelpFormatter,
                                   epilog=doc.partition("\n\n")[2])
