"""A design's result is SI, like the engines' results: its wing a Wing (m, kg, a fraction of the
chord), its lift capacities in N, its nearest, unstable and other wings Trials (a Wing and its
SteadyResult); the report (samara_mj.studies.report) writes them in the paper's units, with the
keys and values `samara design --json` has always had."""
from __future__ import annotations

import math

import pytest

from samara_mj.core import units
from samara_mj.core.status import Status
from samara_mj.studies.design import DesignResult, Targets, Wing, design, lift_capacity
from samara_mj.studies.design.common import Evaluator, Trial, base_params
from samara_mj.studies.report import design_dict, design_table, targets_dict, trial_dict

from .conftest import params

WING = {"wing.span_in": 11.0, "wing.tip_mass_lbm": 0.09, "wing.tip_cg_pct_chord": 28.0}
NAMES = ["span_in", "tip_mass_lbm", "tip_cg_pct_chord"]
DESCENT = ["sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg", "branch", "stable"]
MISSES = ["sink_miss_pct", "spin_miss_pct", "cone_miss_deg"]


@pytest.fixture(scope="module")
def design_a():
    # the paper's Table 2 goals for Design A's body: a stable stalled wing
    return design("design-a", sink_ft_s=100.0, spin_hz=25.0, cone_deg=30.0)


def test_a_converged_design_holds_its_wing_and_lift_capacities_in_si(design_a):
    r = design_a
    assert r.converged and r.status is Status.CONVERGED and isinstance(r.wing, Wing)
    d = design_dict(r)
    assert (r.wing.span, r.wing.tip_mass, r.wing.tip_cg) == (
        units.in_to_m(d["span_in"]), units.lbm_to_kg(d["tip_mass_lbm"]),
        units.pct_to_fraction(d["tip_cg_pct_chord"]))
    # the wing is the one the steady state was solved with: its Params hold the same SI values
    p = Evaluator(base_params("design-a"), "paper").params(r.wing.config())
    assert (p.span, p.tip_cg_fraction) == (r.wing.span, r.wing.tip_cg)
    assert r.achieved.sink_rate == pytest.approx(units.ft_s_to_m_s(100.0), rel=0.005)
    # the capacities in N; the report's lbf are their conversions
    assert r.wing_lift_capacity == lift_capacity(p, r.targets.sink, r.targets.spin, p.span).total
    assert r.lift_capacity > r.wing_lift_capacity > p.weight
    assert d["lift_capacity_lbf"] == units.n_to_lbf(r.lift_capacity)
    assert d["wing_lift_capacity_lbf"] == units.n_to_lbf(r.wing_lift_capacity)
    assert d["targets"] == targets_dict(r.targets) == pytest.approx(
        {"sink_rate_ft_s": 100.0, "spin_rate_hz": 25.0, "cone_angle_deg": 30.0}, rel=1e-14)
    assert d["nearest"] is None and d["unstable"] is None and d["fixed"] == {}
    assert "CONVERGED" in design_table(d) and "lift capacity" in design_table(d)


def test_an_unstable_design_holds_trials_whose_misses_the_report_gives():
    # Design A's own wing at the default inertia is unstable (coning): asking for its descent
    # finds only unstable wings, and the nearest stable one
    r = design("design-a", sink_ft_s=51.0, spin_hz=53.18, cone_deg=36.28)
    assert r.status is Status.UNSTABLE and not r.converged and r.wing is None
    u, n = r.unstable, r.nearest
    assert isinstance(u, Trial) and isinstance(u.wing, Wing) and "growth" in u.mode
    assert u.state.converged and not u.state.stable
    assert isinstance(n, Trial) and n.state.stable and n.mode == ""
    d = design_dict(r)
    assert list(d["unstable"]) == NAMES + DESCENT + MISSES + ["least_damped"]
    assert list(d["nearest"]) == NAMES + DESCENT + MISSES
    assert d["unstable"]["least_damped"] == u.mode
    sink, spin, cone = r.targets.misses(n.state)
    assert d["nearest"]["sink_miss_pct"] == 100.0 * sink
    assert d["nearest"]["spin_miss_pct"] == 100.0 * spin
    assert d["nearest"]["cone_miss_deg"] == pytest.approx(math.degrees(cone), rel=1e-14)
    assert d["nearest"]["sink_rate_ft_s"] == units.m_s_to_ft_s(n.state.sink_rate)
    # the lift capacity at the nearest wing's span
    assert r.wing_lift_capacity == lift_capacity(
        params("design-a", *(f"{k}={v!r}" for k, v in n.wing.config().items())),
        r.targets.sink, r.targets.spin, n.wing.span).total


def test_targets_beyond_the_lift_capacity_give_it_in_n_and_the_fixed_values_as_given():
    # 28 % is 0.28000000000000003 of the chord and comes back as 28.000000000000004: the held
    # values are kept as they were given
    r = design("model-17lb", sink_ft_s=5.0, spin_hz=1.0, cone_deg=20.0,
               fixed={"wing.tip_cg_pct_chord": 28.0})
    assert r.status is Status.UNREACHABLE and r.steady_solves == 0 and r.nearest is None
    assert r.fixed == {"wing.tip_cg_pct_chord": 28.0}
    p = base_params("model-17lb")
    assert r.lift_capacity == lift_capacity(p, r.targets.sink, r.targets.spin,
                                            units.in_to_m(40.0)).total
    assert r.lift_capacity < p.weight and r.wing_lift_capacity is None
    d = design_dict(r)
    assert d["fixed"] == {"tip_cg_pct_chord": 28.0}
    assert d["lift_capacity_lbf"] == units.n_to_lbf(r.lift_capacity)
    assert d["wing_lift_capacity_lbf"] is None and d["span_in"] is None


@pytest.mark.parametrize("status, with_misses", [
    (Status.UNREACHABLE, True), (Status.OTHER_BRANCH, True), (Status.UNSTABLE, True),
    (Status.INACCURATE, False), (Status.FAILED, False)])
def test_the_nearest_wing_has_its_misses_where_the_design_says_how_near_it_came(status,
                                                                                with_misses):
    t = Targets.from_user(100.0, 25.0, 30.0)
    r = DesignResult(False, status, "a message", None, None, 1, 1, 0.0, targets=t,
                     nearest=Trial(Wing.of(WING), None))
    n = design_dict(r)["nearest"]
    assert list(n) == NAMES + DESCENT + (MISSES if with_misses else [])
    # a wing with no steady state: its numbers None, its configuration values as given
    assert all(n[k] is None for k in DESCENT + (MISSES if with_misses else []))
    assert [n[k] for k in NAMES] == [11.0, 0.09, 28.0]


def test_an_alternative_wing_is_given_without_misses():
    t = Targets.from_user(100.0, 25.0, 30.0)
    trial = Trial(Wing.of(WING), None)
    assert list(trial_dict(trial)) == NAMES + DESCENT
    assert list(trial_dict(trial, t)) == NAMES + DESCENT + MISSES
