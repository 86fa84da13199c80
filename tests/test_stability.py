"""Stability of lunar rotation, the scan pattern and the three-way comparison."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from samara_mj import cli
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.steady.stability import (NEUTRAL_RATE, simulate_mode, stability,
                                        stability_by_revolution)
from samara_mj.studies.compare import scan_pattern

from .conftest import answer, params, steady


@pytest.fixture(scope="module")
def st5():
    return stability(params("model-5lb"), steady("model-5lb"))


def test_model_5lb_lunar_rotation_is_stable_with_named_modes(st5):
    assert st5.stable
    assert all(not m.growing for m in st5.modes)
    assert st5.modes == tuple(sorted(st5.modes, key=lambda m: -m.rate))
    labels = {m.label for m in st5.modes}
    assert {"coning", "flap and lag"} <= labels
    # 18 reduced coordinates: 18 multipliers, a complex pair counted once
    count = sum(2 if abs(m.multiplier.imag) > 1e-12 else 1 for m in st5.modes)
    assert count == 18


@pytest.mark.parametrize("case", [("model-5lb",), ("model-17lb",), ("model-8lb",)])
def test_the_reduced_and_the_tangent_shooting_agree(case):
    # two independent differentiations of the one-revolution map: 18 lifted reduced directions
    # (forward differences) against the 24 tangent directions (central): |mu| within 2e-5
    p, s = params(*case), steady(*case)
    a, b = stability(p, s), stability_by_revolution(p, s)
    for ma, mb in zip(a.modes[:4], b.modes[:4]):
        assert abs(ma.multiplier) == pytest.approx(abs(mb.multiplier), abs=2e-5)
    assert a.stable == b.stable


@pytest.mark.parametrize("central", [False, True])
def test_the_revolutions_on_threads_give_the_serial_map_bit_for_bit(central):
    # MuJoCo's batch steps each perturbed revolution exactly as mj_step alone would
    p, s = params("model-1.5lb"), steady("model-1.5lb")
    one = stability(p, s, nthread=1, central=central)
    two = stability(p, s, nthread=2, central=central)
    assert np.array_equal(one.jacobian, two.jacobian)
    assert [m.multiplier for m in one.modes] == [m.multiplier for m in two.modes]


@pytest.mark.parametrize("bad", [0, -1, 1.5, "2"])
def test_a_thread_count_that_is_not_a_whole_number_is_named(bad):
    with pytest.raises(ValueError, match="nthread"):
        stability(params("model-5lb"), steady("model-5lb"), nthread=bad)


def test_a_pool_worker_steps_its_batches_on_one_thread():
    from samara_mj.studies.parallel import process_pool, shutdown
    from samara_mj.core.threads import default_threads

    pool = process_pool(1)
    try:
        assert pool.submit(default_threads).result(timeout=60) == 1
    finally:
        shutdown(pool)


def test_growth_and_decay_are_named_for_what_they_are():
    r = answer("design-a", "wing.span_in=9", "wing.tip_mass_lbm=0.05", "wing.tip_cg_pct_chord=15")
    m = r.branches[0].stability.least_damped
    assert m.rate > NEUTRAL_RATE and m.growing and "growth time" in m.describe()
    m5 = steady("model-5lb").stability.modes[-1]
    assert m5.rate < 0 and "decay time" in m5.describe()


@pytest.mark.slow
def test_a_perturbation_decays_and_oscillates_as_a_slow_mode_predicts():
    # a small perturbation along a well-damped mode, simulated, decays at the mode's rate and
    # turns at its frequency (seen once a revolution: modulo the spin rate), within 10 %
    p, s = params("model-17lb"), steady("model-17lb")
    st = stability(p, s)
    m = next(md for md in st.modes if md.rate < -0.1)
    sigma, freq = simulate_mode(p, s, st, m, revolutions=300)
    assert sigma == pytest.approx(m.rate, rel=0.10)
    if m.frequency > 0:
        assert freq == pytest.approx(m.frequency, rel=0.10)


def test_scan_pattern_geometry():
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
    code = cli.main(["compare", "model-5lb", "--json", "--rrd", str(tmp_path / "c.rrd")])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in ("paper", "mujoco", "transient", "max_rel_diff", "stability", "scan", "validation"):
        assert key in out
    # docs/design.md targets: paper vs MuJoCo Newton <= 1e-6; transient vs Newton <= 0.5 %
    for q in ("sink_rate", "spin_rate", "cone_angle"):
        assert out["rel_diff"]["mujoco"][q] <= 1e-6
        assert out["rel_diff"]["transient"][q] <= 5e-3
    assert out["stability"]["stable"] is True
    assert max(out["validation"]["max_rel_drift"].values()) < 1e-3  # 20 revolutions: < 0.1 %
    assert out["validation"]["revolutions"] >= 20 and out["validation"]["status"] == "steady"


THREE_WAY = [
    ("model-1.5lb",), ("model-5lb",), ("model-17lb",),
    # design-a/-b carry no wing (Table 2's Design B is withheld); these wings are our own
    ("design-a", "wing.span_in=10", "wing.tip_mass_lbm=0.15", "wing.tip_cg_pct_chord=20"),
    ("design-b", "wing.span_in=11", "wing.tip_mass_lbm=0.2", "wing.tip_cg_pct_chord=20"),
]


@pytest.mark.slow
@pytest.mark.parametrize("case", THREE_WAY, ids=lambda c: c[0])
def test_three_methods_agree(case):
    name, *ov = case
    paper = answer(name, *ov)
    mj = answer(name, *ov, method="mujoco")
    assert paper.converged and mj.converged, (paper.message, mj.message)
    drop = run_drop(params(name, *ov), DropOptions(duration=90.0), progress=False)
    assert drop.converged, drop.message
    for q in ("sink_rate", "spin_rate", "cone_angle"):
        ref = getattr(paper, q)
        assert abs(getattr(mj, q) - ref) <= 1e-6 * abs(ref)  # docs/design.md targets
        assert abs(getattr(drop, q) - getattr(mj, q)) <= 5e-3 * abs(ref)


def test_the_reduced_coordinates_are_those_of_the_lunar_state_and_ignore_heading_and_place():
    """The 18 coordinates the stability differentiates: for the lunar state of model-5lb's
    answer they are its cone, roll and body rates (as set), and turning the whole vehicle about
    the vertical, or moving it, leaves them as they were (what makes lunar rotation an
    equilibrium of them), to round-off."""
    import mujoco

    from samara_mj.mj import model as mjmodel
    from samara_mj.mj.state import move_rigidly, reduced_state, set_lunar_state

    p, s = params("model-5lb"), steady("model-5lb")
    model = mjmodel.build_model(p)
    data = mujoco.MjData(model)
    set_lunar_state(model, data, p, s.q)
    r = reduced_state(data.qpos, data.qvel)
    assert r[0] == pytest.approx(s.cone_angle, abs=1e-12)
    assert r[1] == pytest.approx(s.phi_angle, abs=1e-12)
    assert np.allclose(r[7:10], s.q[0:3], rtol=0, atol=1e-12)  # omega in body axes, rad/s
    assert r[12] == pytest.approx(-s.sink_rate, abs=1e-12)  # vertical velocity, m/s
    turn = 1.1  # rad about the vertical
    c, sn = math.cos(turn), math.sin(turn)
    move_rigidly(model, data, p, rotation=np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]]))
    data.qpos[0:3] += [3.0, -2.0, 50.0]  # m
    data.qpos[7:10] += [3.0, -2.0, 50.0]
    assert np.allclose(reduced_state(data.qpos, data.qvel), r, rtol=0, atol=1e-12)
