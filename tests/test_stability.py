"""Stability of lunar rotation and the three-way comparison."""
from __future__ import annotations

import json
import math

import pytest

from samara_mj.steady.stability import simulate_mode, stability

from .conftest import params, steady


@pytest.fixture(scope="module")
def st5():
    return stability(params("model-5lb"), steady("model-5lb"))


def test_model_5lb_lunar_rotation_is_stable_with_named_modes(st5):
    assert st5.stable
    assert all(abs(m.multiplier) < 1.0 for m in st5.modes)
    assert st5.modes == tuple(sorted(st5.modes, key=lambda m: -m.decay_rate))
    labels = {m.label for m in st5.modes}
    assert {"coning", "flap and lag"} <= labels
    # 18 reduced coordinates: 18 multipliers, a complex pair counted once
    count = sum(2 if m.frequency > 0 and abs(m.multiplier.imag) > 1e-12 else 1 for m in st5.modes)
    assert count == 18


@pytest.mark.slow
def test_a_perturbation_decays_and_oscillates_as_the_least_damped_mode_predicts(st5):
    # issue 4: a small perturbation, simulated, decays at the rate and oscillates at the period
    # of the least-damped mode (within 10 %)
    m = st5.least_damped
    sigma, freq = simulate_mode(params("model-5lb"), steady("model-5lb"), st5, m, revolutions=300)
    assert sigma == pytest.approx(m.decay_rate, rel=0.10)
    if m.frequency > 0:
        assert freq == pytest.approx(m.frequency, rel=0.10)


def test_scan_pattern_geometry():
    from samara_mj.compare import scan_pattern

    s = steady("model-5lb")
    sc = scan_pattern(params("model-5lb"), s)
    # boresight down the body axis: the scan half-angle is the cone angle
    assert sc.half_angle == pytest.approx(s.cone_angle, abs=1e-9)
    assert sc.advance_per_revolution == pytest.approx(s.sink_rate / (s.spin_rate / (2 * math.pi)), rel=1e-12)
    (h1, r1), (h2, r2), (h3, r3) = sc.radius_at
    # nearly h tan(cone) (the body is a few inches off the spin axis)
    assert r3 == pytest.approx(h3 * math.tan(s.cone_angle), rel=0.01)
    assert r1 < r2 < r3


@pytest.mark.slow
def test_compare_prints_one_json_object_with_the_three_methods(tmp_path, capsys):
    from samara_mj import cli

    code = cli.main(["compare", "model-5lb", "--json", "--rrd", str(tmp_path / "c.rrd")])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in ("paper", "mujoco", "transient", "max_rel_diff", "stability", "scan", "validation"):
        assert key in out
    # DESIGN section 5: paper vs MuJoCo Newton <= 1e-6; transient vs Newton <= 0.5 %
    for q in ("sink_rate", "spin_rate", "cone_angle"):
        assert out["rel_diff"]["mujoco"][q] <= 1e-6
        assert out["rel_diff"]["transient"][q] <= 5e-3
    assert out["stability"]["stable"] is True
    assert max(out["validation"]["max_rel_drift"].values()) < 1e-3  # 20 revolutions: < 0.1 %
    assert out["validation"]["revolutions"] >= 20


def test_branch_search_finds_the_stalled_and_the_fast_branch_and_their_stability():
    from samara_mj.steady import steady_branches

    p = params("model-1.5lb")
    found = steady_branches(p)
    assert len(found) >= 2
    spins = [r.spin_rate for r in found]
    assert spins == sorted(spins)
    assert found[0].branch == "stalled" and found[-1].branch == "low-alpha"
    # the default solve lands on the lowest-spin branch a release spins up into
    assert found[0].spin_rate == pytest.approx(steady("model-1.5lb").spin_rate, rel=1e-9)
    # between two branches the spin torque turns the other way: that middle one is a saddle
    if len(found) >= 3:
        assert not stability(p, found[1]).stable


def test_drop_that_ends_in_a_wobble_is_not_called_lunar_rotation():
    # a wing whose release settles into a motion that varies within each revolution: the
    # revolution means alone would look steady
    from samara_mj.sim.drop import DropOptions, run_drop

    p = params("design-b", "wing.span_in=10", "wing.tip_mass_lbm=0.1", "wing.tip_cg_pct_chord=25")
    r = run_drop(p, DropOptions(duration=12.0), progress=False)
    assert not r.converged
    assert "varies within each revolution" in r.message


THREE_WAY = [
    ("model-1.5lb",), ("model-5lb",), ("model-8lb",), ("model-17lb",),
    # design-a/-b carry no wing (Table 2 is withheld); these wings are our own choices
    ("design-a", "wing.span_in=10", "wing.tip_mass_lbm=0.1", "wing.tip_cg_pct_chord=25"),
    ("design-b", "wing.span_in=11", "wing.tip_mass_lbm=0.2", "wing.tip_cg_pct_chord=30"),
]


@pytest.mark.slow
@pytest.mark.parametrize("case", THREE_WAY, ids=lambda c: c[0])
def test_three_methods_agree(case):
    from samara_mj.sim.drop import DropOptions, run_drop

    name, *ov = case
    paper = steady(name, *ov)
    mj = steady(name, *ov, method="mujoco")
    drop = run_drop(params(name, *ov), DropOptions(), progress=False)
    assert drop.converged, drop.message
    for q in ("sink_rate", "spin_rate", "cone_angle"):
        ref = getattr(paper, q)
        assert abs(getattr(mj, q) - ref) <= 1e-6 * abs(ref)  # DESIGN section 5
        assert abs(getattr(drop, q) - getattr(mj, q)) <= 5e-3 * abs(ref)  # DESIGN section 5
