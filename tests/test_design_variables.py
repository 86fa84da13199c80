"""The design's table of wing variables (samara_mj.studies.design.variables): its conversions
are the configuration's, its scaled coordinates and matrix spacing are the search's, and the
parts of the design that used to test key names read it."""
from __future__ import annotations

import math

import numpy as np
import pytest

from samara_mj.core import units
from samara_mj.core.config import WING_SOLUTION_KEYS
from samara_mj.studies.design.common import Evaluator, Targets, base_params, space
from samara_mj.studies.design.newton import axis, matrix_ranges
from samara_mj.studies.design.variables import (BY_FIELD, BY_KEY, DEFAULT_BOUNDS, KEYS, VARIABLES,
                                                Wing, distinct, wing_words)

WING = {"wing.span_in": 10.58, "wing.tip_mass_lbm": 0.0774, "wing.tip_cg_pct_chord": 21.6}


def test_the_table_is_the_configurations_wing_solution_keys_with_their_bounds():
    assert KEYS == WING_SOLUTION_KEYS
    assert [v.name for v in VARIABLES] == ["span_in", "tip_mass_lbm", "tip_cg_pct_chord"]
    assert DEFAULT_BOUNDS == {"wing.span_in": (2.0, 40.0), "wing.tip_mass_lbm": (0.005, 2.0),
                              "wing.tip_cg_pct_chord": (0.0, 100.0)}
    assert set(BY_FIELD) == {"span", "tip_mass", "tip_cg"}
    assert all(BY_KEY[v.key] is v and BY_FIELD[v.field] is v for v in VARIABLES)


@pytest.mark.parametrize("fabric", [0.0, 0.02])
def test_a_wing_in_si_is_what_the_configuration_makes_of_its_values(fabric):
    # the same conversions as update_params: span and c.g. to the bit; the tip mass is the tip
    # weight alone (Params adds half the fabric to it)
    ev = Evaluator(base_params("model-5lb", [f"model.fabric_mass_lbm={fabric!r}"]), "paper")
    p = ev.params(WING)
    w = Wing.of(WING)
    assert w.span == p.span and w.tip_cg == p.tip_cg_fraction
    assert w.tip_mass == pytest.approx(p.tip_mass - p.fabric_mass / 2.0, rel=1e-15)
    assert w.span == units.in_to_m(10.58) and w.tip_cg == 21.6 / 100.0
    back = w.config()
    assert list(back) == list(KEYS)
    assert back == pytest.approx(WING, rel=1e-15)
    # a wing made of configuration values gives them back as they were, though SI and back
    # would move the last digit of 28 %; one made of SI values converts them
    w28 = Wing.of({**WING, "wing.tip_cg_pct_chord": 28.0})
    assert units.fraction_to_pct(w28.tip_cg) != 28.0
    assert w28.config()["wing.tip_cg_pct_chord"] == 28.0
    again = Wing(w28.span, w28.tip_mass, w28.tip_cg)
    assert again == w28 and again.given is None
    assert again.config()["wing.tip_cg_pct_chord"] == units.fraction_to_pct(w28.tip_cg)
    import dataclasses

    moved = dataclasses.replace(w28, span=0.3)
    assert moved.given is None and moved.config()["wing.span_in"] == units.m_to_in(0.3)


def test_the_scaled_coordinates_are_2_in_of_span_a_factor_e_of_tip_mass_and_10_pct_of_cg():
    z = [v.scaled(WING[v.key]) for v in VARIABLES]
    assert z == [10.58 / 2.0, math.log(0.0774), 21.6 / 10.0]
    for v, zz in zip(VARIABLES, z):
        assert v.unscaled(zz) == pytest.approx(WING[v.key], rel=1e-15)
    # the interpolation's coordinates: the logarithm of the tip mass only, arrays or numbers
    a = np.array([0.05, 0.1])
    assert BY_KEY["wing.tip_mass_lbm"].coord(a).tolist() == np.log(a).tolist()
    assert BY_KEY["wing.span_in"].coord(a) is a
    assert BY_KEY["wing.tip_mass_lbm"].value(math.log(0.1)) == pytest.approx(0.1, rel=1e-15)


def test_a_space_round_trips_its_free_variables_and_keeps_the_fixed_one():
    sp = space(fixed={"wing.tip_cg_pct_chord": 20.0})
    assert sp.free == ("wing.span_in", "wing.tip_mass_lbm")
    assert [v.key for v in sp.free_variables] == list(sp.free)
    x = sp.to_x(sp.to_z({**WING, "wing.tip_cg_pct_chord": 20.0}))
    assert x["wing.tip_cg_pct_chord"] == 20.0
    assert x["wing.span_in"] == pytest.approx(10.58, rel=1e-15)
    assert x["wing.tip_mass_lbm"] == pytest.approx(0.0774, rel=1e-15)
    lo, hi = sp.z_bounds()
    assert lo.tolist() == [1.0, math.log(0.005)] and hi.tolist() == [20.0, math.log(2.0)]


def test_the_matrices_space_span_and_tip_mass_geometrically_and_the_cg_evenly():
    assert axis("wing.span_in", 4.0, 16.0, 3).tolist() == pytest.approx([4.0, 8.0, 16.0])
    assert axis("wing.tip_mass_lbm", 0.01, 0.04, 3).tolist() == pytest.approx([0.01, 0.02, 0.04])
    assert axis("wing.tip_cg_pct_chord", 10.0, 40.0, 4).tolist() == [10.0, 20.0, 30.0, 40.0]
    assert axis("wing.span_in", 4.0, 16.0, 1).tolist() == [8.0]
    assert axis("wing.tip_cg_pct_chord", 10.0, 40.0, 1).tolist() == [25.0]


def test_a_matrix_range_outside_the_bounds_takes_the_end_it_points_to_or_all_of_them():
    base = base_params("design-a")
    t = Targets.from_user(100.0, 25.0, 30.0)
    free = matrix_ranges(base, t, space())
    assert 4.5 < free["wing.span_in"][0] < free["wing.span_in"][1] < 18.0
    assert free["wing.tip_cg_pct_chord"] == (10.0, 40.0)
    # spans wanted above bounds of 2-4.5 in: their upper end, down to half of it; below bounds
    # of 18-40 in: their lower end, up to twice it; a c.g. range of 10-40 % against bounds of
    # 45-60 %: the whole bounds
    ranges = matrix_ranges(base, t, space(bounds={"wing.span_in": (2.0, 4.5),
                                                  "wing.tip_cg_pct_chord": (45.0, 60.0)}))
    assert ranges["wing.span_in"] == (2.25, 4.5)
    assert ranges["wing.tip_cg_pct_chord"] == (45.0, 60.0)
    ranges = matrix_ranges(base, t, space(bounds={"wing.span_in": (18.0, 40.0)}))
    assert ranges["wing.span_in"] == (18.0, 36.0)


def test_two_wings_are_two_designs_when_a_variable_differs_by_more_than_1e_4():
    w = Wing.of(WING)
    near = Wing(w.span * (1 + 5e-5), w.tip_mass * (1 - 5e-5), w.tip_cg + 5e-5)
    assert not distinct(w, near) and not distinct(near, w)
    assert distinct(w, Wing(w.span * (1 + 2e-4), w.tip_mass, w.tip_cg))
    assert distinct(w, Wing(w.span, w.tip_mass * (1 - 2e-4), w.tip_cg))
    # the c.g. by an amount of the chord: 2e-4 of it apart, though 1e-3 relative to it
    assert distinct(w, Wing(w.span, w.tip_mass, w.tip_cg + 2e-4))
    assert not distinct(w, Wing(w.span, w.tip_mass, w.tip_cg * (1 + 3e-4)))


def test_a_wing_in_words():
    assert wing_words(WING) == "span 10.58 in, tip mass 0.0774 lbm, c.g. 21.6 % chord"
