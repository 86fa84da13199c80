"""Shared fixtures: configurations in SI and solved steady states (cached per session)."""
from __future__ import annotations

import functools

import pytest

from samara_mj.config import load_params

TABLE1 = ("model-1.5lb", "model-5lb", "model-8lb", "model-17lb")


@functools.lru_cache(maxsize=None)
def params(name: str, *overrides: str):
    """Params of a built-in with overrides (cached)."""
    return load_params(name, list(overrides))


@functools.lru_cache(maxsize=None)
def steady(name: str, *overrides: str, method: str = "paper"):
    """Converged steady state of a built-in (cached; fails the test if it does not converge)."""
    from samara_mj.steady import steady_state

    r = steady_state(params(name, *overrides), method=method)
    assert r.converged, f"{name} {overrides}: {r.message}"
    return r


@pytest.fixture(scope="session")
def p5():
    return params("model-5lb")


@pytest.fixture(scope="session")
def s5():
    return steady("model-5lb")
