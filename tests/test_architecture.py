"""The layers of docs/architecture.md, checked by import-linter on the package as installed.

``sim/`` and ``steady/`` are installed as ``samara_mj.sim`` and ``samara_mj.steady`` (a
package-dir mapping), which import-linter cannot follow in the source tree: the test lays the
package out as it is installed, in a temporary folder, and runs ``lint-imports`` on it with the
contracts of pyproject.toml: the command import-linter declares (its console-script entry point),
run by this interpreter, so that it is found wherever the package is installed (a virtual
environment layered on another keeps it beside the other's interpreter, not this one's).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
KERNELS = False  # the layers are read from the source: nothing is compiled


def _installed_layout(tmp_path: Path) -> Path:
    """The package as installed (sim/ and steady/ inside samara_mj/) under tmp_path."""
    pkg = tmp_path / "samara_mj"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "samara_mj", pkg, ignore=ignore)
    shutil.copytree(ROOT / "sim", pkg / "sim", ignore=ignore)
    shutil.copytree(ROOT / "steady", pkg / "steady", ignore=ignore)
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return pkg


def _lint_command() -> list[str]:
    """``lint-imports`` as this interpreter runs it: the entry point import-linter declares."""
    found = entry_points(group="console_scripts", name="lint-imports")
    assert found, "import-linter declares no lint-imports command"
    (ep,) = found
    call = (f"import sys; from {ep.module} import {ep.attr} as command; "
            "sys.argv[0] = 'lint-imports'; sys.exit(command())")
    return [sys.executable, "-c", call]


def _lint(tmp_path: Path) -> subprocess.CompletedProcess:
    return subprocess.run(_lint_command() + ["--config", str(tmp_path / "pyproject.toml")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin",
                               "HOME": str(tmp_path)})


def test_every_layer_imports_only_from_the_layers_below(tmp_path):
    pytest.importorskip("importlinter")
    _installed_layout(tmp_path)
    r = _lint(tmp_path)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "Contracts: 2 kept, 0 broken" in r.stdout, r.stdout[-2000:]


def test_the_contracts_catch_an_engine_importing_the_other_and_the_core_importing_mujoco(tmp_path):
    pytest.importorskip("importlinter")
    pkg = _installed_layout(tmp_path)
    with open(pkg / "steady" / "paper.py", "a") as fh:
        fh.write("\nimport samara_mj.sim.drop  # a violation, on purpose\n")
    with open(pkg / "core" / "units.py", "a") as fh:
        fh.write("\nimport mujoco  # a violation, on purpose\n")
    r = _lint(tmp_path)
    assert r.returncode != 0
    assert "Contracts: 0 kept, 2 broken" in r.stdout, r.stdout[-2000:]
    assert "samara_mj.steady is not allowed to import samara_mj.sim" in r.stdout
    assert "samara_mj.core is not allowed to import mujoco" in r.stdout
