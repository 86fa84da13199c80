"""The scripts in benchmarks/ still run on the current code (they are run by hand and print speed
figures with their targets; no figure is checked here, only that each script works).

Every script answers ``--help``; the slow test runs each with ``--quick`` (a few seconds of work
each, about a minute for all of them on two cores) and checks that it exits 0, prints something
and raises nothing.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = sorted(p.name for p in (ROOT / "benchmarks").glob("*.py") if not p.name.startswith("_"))


def _run(name: str, *args: str, timeout: float) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, str(ROOT / "benchmarks" / name), *args], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=timeout)


def test_scripts_found():
    assert {"batch.py", "compare.py", "cord_frequency.py", "dispersion.py", "drop.py",
            "model_choices.py", "recording.py", "startup.py", "steady.py", "sweep.py",
            "time_step.py"} <= set(SCRIPTS)


@pytest.mark.slow  # a fresh process (or several): seconds each
@pytest.mark.parametrize("name", SCRIPTS)
def test_help(name):
    r = _run(name, "--help", timeout=120)
    assert r.returncode == 0, r.stderr
    assert "usage:" in r.stdout and "--quick" in r.stdout


@pytest.mark.slow
@pytest.mark.parametrize("name", SCRIPTS)
def test_quick(name):
    r = _run(name, "--quick", timeout=300)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "Traceback" not in out, out
    assert r.stdout.strip(), out
