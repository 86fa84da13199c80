"""The golden table pins the physics: the answer and every steady state of the Table-1 models
and the branch cases, against tests/golden/table.json (regenerated on purpose only:
python -m tests.golden)."""
from __future__ import annotations

import json

import pytest

from .golden import CASES, NO_SLACK_STOP, PATH, close, row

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
    # the walks run here without the slack stops (to the step limit, as they did before them):
    # past the point where a stop would end a walk (SLACK_STEPS points in a row with a slack cord;
    # SLACK_STEPS_FALLING where the spin has fallen since the last taut point; either only at a
    # point where the slack is the deepest of its stretch yet), no point of any walk is taut again, so
    # stopping there loses no point where a steady state could lie
    import numpy as np

    from samara_mj.core.config import load_params
    from samara_mj.core.lunar import first_guess_rates
    from samara_mj.steady import continuation, paper, seeds, solve, walk

    limits = continuation.STRETCH_LIMITS.copy()
    limits[3] = continuation.MAX_STEPS + 1  # these walks are alone: nothing to join
    monkeypatch.setattr(continuation, "STRETCH_LIMITS",
                        np.full(4, continuation.MAX_STEPS + 1, dtype=np.int64))
    p = load_params(name, list(overrides))
    system = paper.system(p)
    _, sink = first_guess_rates(p)
    spins = tuple(r * sink / p.rotor_radius for r in solve.TIP_SPEED_RATIO_RANGE)
    walked, stopped = 0, 0
    for q0, _ in seeds.equilibria(p, system):
        if q0 is None:
            continue
        for direction in (-1.0, 1.0):
            points, _ = continuation.trace(continuation.Family(p, system), q0, direction, spins)
            walked += len(points)
            stretch = np.empty(walk.ST_SIZE)
            walk.new_stretch(points[0].taut, points[0].spin, points[0].depth, stretch)
            for k, pt in enumerate(points[1:], start=1):
                if walk.stretch_end(stretch, pt.taut, pt.spin, pt.depth, False,
                                         limits) >= 0:
                    stopped += 1
                    assert not any(later.taut for later in points[k + 1:]), (label, direction, k)
                    break
    assert walked > 100 and (stopped == 0) == (label in NO_SLACK_STOP), (label, stopped)
