"""Shared fixtures: configurations in SI and solved steady states (cached per session).

Markers: ``slow`` (long drops, many solves; still run in CI), ``gl`` (needs an OpenGL backend:
skipped with the reason where there is none).

The numba kernels are compiled (or loaded from numba's cache) once, before the first test that
may use them, and the session says so with the time it took: a cold cache is a minute or two of
compiling that would otherwise be charged to whichever test first calls a kernel. A test module
that uses no kernel says ``KERNELS = False`` and runs without waiting for them.
"""
from __future__ import annotations

import contextlib
import functools
import os
import tempfile
import time
from pathlib import Path

import pytest

from samara_mj.core import numba_cache
from samara_mj.core.config import load_params
from samara_mj.core.status import Status
from samara_mj.steady import steady_state

TABLE1 = ("model-1.5lb", "model-5lb", "model-8lb", "model-17lb")


@functools.lru_cache(maxsize=None)
def params(name: str, *overrides: str):
    """Params of a built-in with overrides (cached)."""
    return load_params(name, list(overrides))


@functools.lru_cache(maxsize=None)
def answer(name: str, *overrides: str, method: str = "paper"):
    """What `samara steady` answers for a built-in with overrides (cached)."""
    return steady_state(params(name, *overrides), method=method)


def steady(name: str, *overrides: str, method: str = "paper"):
    """A solved steady state of a built-in: the answer, or, where only unstable states exist,
    the first of them (fails the test when there is none)."""
    r = answer(name, *overrides, method=method)
    if r.status is Status.UNSTABLE:
        return r.branches[0]
    assert r.converged, f"{name} {overrides}: {r.message}"
    return r


@pytest.fixture(scope="session")
def p5():
    return params("model-5lb")


@pytest.fixture(scope="session")
def s5():
    return steady("model-5lb")


def _load_kernels(folder: Path) -> None:
    """Call every kernel the program runs, on the 5 lb model: the steady search and its
    stability (the residuals, Newton, the family walk), a drop recorded to Rerun and to the
    series (MuJoCo's passive callback, the aerodynamics, the steadiness detection, the
    recording's kernels) and a batch drop in turbulent wind (the batch's triage, the wind)."""
    from samara_mj.core.wind import wind_row
    from samara_mj.sim.batch import DropCase, run_batch
    from samara_mj.sim.drop import DropOptions, run_drop
    from samara_mj.sim.recording import DropRecorder
    from samara_mj.sim.series import SeriesLog, Tee

    p = params("model-5lb")
    steady_state(p)
    short = DropOptions(duration=0.05)
    with DropRecorder(folder / "kernels.rrd", name="kernels") as rec:
        run_drop(p, short, recorder=Tee(rec, SeriesLog()))
    run_batch([DropCase(p, short, wind=wind_row(speed=1.0, w20=1.0, key=1))])


@pytest.fixture(scope="session")
def kernels(request):
    """The numba kernels compiled, or loaded from the cache, once a session (a line says which,
    and how long it took)."""
    warm = numba_cache.is_warm()
    cache = Path(os.environ.get("NUMBA_CACHE_DIR", ""))

    def indexed() -> set:  # one index file a compiled function (numba's cache layout)
        return set(cache.rglob("*.nbi")) if cache.is_dir() else set()
    before = indexed()
    plugins = request.config.pluginmanager
    reporter, capture = plugins.get_plugin("terminalreporter"), plugins.get_plugin("capturemanager")

    def say(line: str) -> None:  # to the terminal, past the capture of the test's setup
        with capture.global_and_fixture_disabled() if capture else contextlib.nullcontext():
            (reporter.write_line if reporter is not None else print)(line)
    doing = ("loading the numba kernels from the cache (compiling any it lacks)" if warm else
             "compiling the numba kernels (an empty cache: a minute or two on two cores)")
    say(f"conftest: {doing} ...")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="samara-kernels-") as folder:
        _load_kernels(Path(folder))
    fresh = len(indexed() - before)
    say(f"conftest: numba kernels ready in {time.perf_counter() - t0:.1f} s "
        f"({fresh} function(s) compiled afresh, the rest loaded from {cache})")


@pytest.fixture(scope="module", autouse=True)
def _kernels_first(request):
    """Every module that may use the kernels waits for them before its first test (the first
    module for as long as it takes; module-wide, as property tests take no per-test fixture)."""
    if getattr(request.module, "KERNELS", True):
        request.getfixturevalue("kernels")
