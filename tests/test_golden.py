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


@pytest.mark.parametrize("label, name, overrides", CASES, ids=[c[0] for c in CASES])
def test_no_golden_family_comes_back_taut_after_the_slack_stretch_a_walk_stops_at(
        label, name, overrides, monkeypatch):
    # the walks run here without the limit (to the step limit, as they did before it): every
    # stretch of points with a slack cord that a walk crosses to taut cords again is shorter
    # than SLACK_STEPS, so stopping there loses no point where a steady state could lie
    from samara_mj.core.config import load_params
    from samara_mj.steady import equations, solve

    limit = solve.SLACK_STEPS
    monkeypatch.setattr(solve, "SLACK_STEPS", solve.MAX_STEPS + 1)
    p = load_params(name, list(overrides))
    system = equations.build(p)
    _, sink = solve.first_guess_rates(p)
    spins = tuple(r * sink / p.rotor_radius for r in solve.TIP_SPEED_RATIO_RANGE)
    walked = 0
    for q0, _ in solve.equilibria(p, system):
        if q0 is None:
            continue
        for direction in (-1.0, 1.0):
            points, _ = solve.trace(solve._Family(p, system), q0, direction, spins)
            walked += len(points)
            slack = 0
            for pt in points:
                if pt.taut:
                    assert slack < limit, (label, direction, slack)
                    slack = 0
                else:
                    slack += 1
    assert walked > 100
