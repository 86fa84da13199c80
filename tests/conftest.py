"""Shared fixtures: configurations in SI and solved steady states (cached per session).

Markers: ``slow`` (long drops, many solves; still run in CI), ``gl`` (needs an OpenGL backend:
skipped with the reason where there is none).
"""
from __future__ import annotations

import functools

import pytest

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
