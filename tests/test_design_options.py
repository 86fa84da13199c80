"""A study's options as one frozen, keyword-only dataclass (samara_mj.studies.options): passed
whole or field by field as keywords, with the same result; an unknown keyword refused by name."""
from __future__ import annotations

import dataclasses

import pytest

from samara_mj.studies import options as options_mod
from samara_mj.studies.design import DesignOptions, design, design_by_matrix
from samara_mj.studies.design import matrix as matrix_mod
from samara_mj.studies.design import newton as newton_mod

TARGETS = dict(sink_ft_s=5.0, spin_hz=1.0, cone_deg=20.0)  # beyond model-17lb's lift capacity


def test_options_of_fills_the_fields_given_and_refuses_others():
    base = DesignOptions(method="mujoco")
    assert options_mod.options_of(DesignOptions, None, {}) == DesignOptions()
    assert options_mod.options_of(DesignOptions, base, {}) is base
    got = options_mod.options_of(DesignOptions, base, {"levels": 3})
    assert (got.method, got.levels) == ("mujoco", 3) and base.levels == 8
    with pytest.raises(TypeError, match="'wrkers'.*DesignOptions"):
        options_mod.options_of(DesignOptions, None, {"wrkers": 2})
    with pytest.raises(TypeError, match="expected a DesignOptions, got dict"):
        options_mod.options_of(DesignOptions, {"levels": 3}, {})


def test_the_options_are_frozen_and_keyword_only():
    with pytest.raises(TypeError):
        DesignOptions("paper")
    with pytest.raises(dataclasses.FrozenInstanceError):
        DesignOptions().method = "mujoco"


@pytest.mark.parametrize("approach", [design, design_by_matrix])
def test_a_design_takes_its_options_whole_or_as_keywords(approach):
    fixed = {"wing.span_in": 12.0}
    a = approach("model-17lb", **TARGETS, fixed=fixed, method="mujoco")
    b = approach("model-17lb", **TARGETS, options=DesignOptions(fixed=fixed, method="mujoco"))
    c = approach("model-17lb", **TARGETS, options=DesignOptions(method="mujoco"), fixed=fixed)
    for r in (b, c):
        assert dataclasses.replace(r, wall_s=0.0) == dataclasses.replace(a, wall_s=0.0)
    assert a.method == "mujoco" and a.fixed == fixed and "12 in" in a.message
    with pytest.raises(TypeError, match="'wrkers'"):
        approach("model-17lb", **TARGETS, wrkers=2)


class _Stop(Exception):
    pass


@pytest.mark.parametrize("approach, module, given, want", [
    (design, newton_mod, {}, 1),               # the Newton's coarse matrix: in this process
    (design, newton_mod, {"workers": 3}, 3),
    (design_by_matrix, newton_mod, {}, None),  # the paper's matrices: the sweep's default
    (design_by_matrix, newton_mod, {"workers": 2}, 2),
])
def test_each_approach_runs_its_matrix_on_the_workers_it_is_given(monkeypatch, approach,
                                                                   module, given, want):
    seen = []

    def execute(plans, *, workers, progress, label):
        seen.append(workers)
        raise _Stop

    monkeypatch.setattr(module, "execute", execute)
    assert matrix_mod.matrix is newton_mod.matrix  # the matrix approach's matrices are these
    with pytest.raises(_Stop):
        approach("design-a", sink_ft_s=100.0, spin_hz=25.0, cone_deg=30.0, **given)
    assert seen == [want]
