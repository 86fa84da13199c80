"""The golden table pins the physics: the answer and every steady state of the Table-1 models
and the branch cases, against tests/golden/table.json (regenerated on purpose only:
python -m tests.golden)."""
from __future__ import annotations

import json

import pytest

from .golden import CASES, PATH, close, row

TABLE = json.loads(PATH.read_text(encoding="utf-8"))


@pytest.mark.parametrize("label, name, overrides", CASES, ids=[c[0] for c in CASES])
def test_golden_table(label, name, overrides):
    want = TABLE["cases"][label]
    got = row(name, overrides)
    assert got["status"] == want["status"]
    assert got["answer"] == want["answer"]
    assert len(got["states"]) == len(want["states"])
    for g, w in zip(got["states"], want["states"]):
        assert (g["branch"], g["stable"], g["least_damped_label"]) == \
            (w["branch"], w["stable"], w["least_damped_label"])
        for key, (kind, tol) in TABLE["tolerances"].items():
            assert close(g[key], w[key], kind, tol), (label, key, g[key], w[key])


def test_the_tolerances_are_the_ones_declared():
    from .golden import TOL

    assert TABLE["tolerances"] == {k: list(v) for k, v in TOL.items()}
