"""Stability of lunar rotation, the scan pattern and the three-way comparison."""
from __future__ import annotations

import json
from pathlib import Path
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
    # (at 20 % chord this wing's twist grows: its tip weight holds at most m2 p (1 - p) c^2)
    ("design-b", "wing.span_in=11", "wing.tip_mass_lbm=0.2", "wing.tip_cg_pct_chord=30"),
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


# --- the continuous dynamics: eigenvalues with no integrator inside ---------------------------
#: Design A's wing (Table 2) given 3 m2 c^2 / 12: the paper's stalled state
DESIGN_A_K3 = ("design-a", "wing.span_in=10.77", "wing.tip_mass_lbm=0.1",
               "wing.tip_cg_pct_chord=12.4", "model.tip_rod_inertia_lb_in2=0.225",
               "model.tip_weight_reach_in=0.38")
#: the same on elastic cords without damping, where its twist grows (e-fold 44 s)
DESIGN_A_K3_ELASTIC = DESIGN_A_K3 + ("model.cord_damping_ratio=0",)


def _first_state(*case):
    from samara_mj.steady import steady_branches

    return steady_branches(params(*case), with_stability=False)[0][0]


def _congruent(f_true: float, f_map: float, spin_hz: float, tol: float) -> bool:
    """Whether a map sampled once a revolution shows f_true (Hz) as f_map."""
    from samara_mj.steady.stability import seen_once_a_revolution

    return abs(seen_once_a_revolution(f_true, spin_hz) - f_map) <= tol


@pytest.mark.parametrize("case", [DESIGN_A_K3, pytest.param(("model-5lb",), marks=pytest.mark.slow),
                                  pytest.param(("model-17lb",), marks=pytest.mark.slow),
                                  pytest.param(DESIGN_A_K3_ELASTIC, marks=pytest.mark.slow)],
                         ids=["design A k=3", "model-5lb", "model-17lb", "design A k=3 elastic"])
def test_the_continuous_modes_are_what_revolutions_at_a_small_step_converge_to(case):
    # the one-revolution map with the aerodynamics at every RK4 stage, at 2.5e-5 s (an eighth of
    # the drop's step): each of its least damped modes is a mode of the linearized equations,
    # its rate within 3e-3 1/s (RK4's own damping of an 800 Hz cord mode at that step,
    # (omega dt)^6 / 144 a step, is 1.2e-3 1/s; the linear rates' resolution below 2e-3) and its
    # frequency that mode's, seen modulo the spin
    from samara_mj.steady.linear import linear_stability

    p, s = params(*case), _first_state(*case)
    lin = linear_stability(p, s)
    rev = stability(p, s, dt=2.5e-5, hold=False)
    spin_hz = s.spin_rate / (2 * math.pi)
    for m in rev.modes[:6]:
        match = [x for x in lin.modes if abs(x.rate - m.rate) <= 3e-3
                 and _congruent(x.frequency, m.frequency, spin_hz, 0.02)]
        assert match, (m.label, m.rate, m.frequency)
    assert lin.resolution < 2e-3 and lin.method == "continuous" and lin.dt == 0.0


def test_a_frequency_seen_once_a_revolution_is_folded_into_half_the_spin():
    from samara_mj.steady.stability import seen_once_a_revolution

    # Design A's twist at k = 3: 103.27 Hz at 25.875 Hz a revolution is 4 x 25.875 - 0.23
    assert seen_once_a_revolution(103.27, 25.875) == pytest.approx(0.23, abs=1e-9)
    assert seen_once_a_revolution(13.0, 25.875) == pytest.approx(12.875, abs=1e-9)
    assert seen_once_a_revolution(3.3, 15.4) == pytest.approx(3.3, abs=1e-12)


def test_design_a_at_k_3_twists_at_its_true_frequency_and_grows():
    # the revolution map showed this twist as "period 4.33 s": an alias of 103.27 Hz seen
    # once a revolution (4 x 25.87 - 0.23 Hz); the linearized equations give it directly
    # (on undamped cords; the cords' damping, model.cord_damping_ratio, damps it)
    from samara_mj.steady.linear import linear_stability

    p, s = params(*DESIGN_A_K3_ELASTIC), _first_state(*DESIGN_A_K3_ELASTIC)
    lin = linear_stability(p, s)
    m = lin.least_damped
    assert m.label == "twist" and m.frequency == pytest.approx(103.27, abs=0.02)
    assert m.growing and not lin.stable and 40.0 < m.time_constant < 50.0
    assert "103.3 Hz" in m.describe() and "growth time" in m.describe()
    damped = linear_stability(params(*DESIGN_A_K3), _first_state(*DESIGN_A_K3))
    twist = [x for x in damped.modes if x.label == "twist"
             and x.frequency == pytest.approx(103.27, abs=0.5)]
    assert twist and twist[0].rate < 0 and damped.stable


def test_the_steady_state_is_an_equilibrium_of_the_rates_the_jacobian_differentiates():
    # F(y*) = 0 in the turning axes, to the time difference's truncation (Omega h)^2 / 6
    import mujoco

    from samara_mj.mj import callback
    from samara_mj.mj import model as mjmodel
    from samara_mj.mj.state import reduced_scales, set_lunar_state
    from samara_mj.steady.linear import TIME_STEP, _rate_function

    p, s = params("model-5lb"), steady("model-5lb")
    model = mjmodel.build_model(p)
    data = mujoco.MjData(model)
    callback.configure(model, data, p)
    set_lunar_state(model, data, p, s.q)
    rate, _, nv = _rate_function(model, data)
    with callback.installed():
        f1, f2 = (rate(np.zeros(2 * nv), h) for h in (TIME_STEP, TIME_STEP / 2))
    # each rate over its coordinate's size, in revolutions; what is left is the truncation of
    # the time difference (a rotating velocity: 2 pi (Omega h)^2 / 6 of its size over 0.1 of it,
    # 1e-5 to 1e-4): halving h quarters it
    size = reduced_scales(p, s.spin_rate) / (2 * math.pi / s.spin_rate)
    a, b = np.max(np.abs(f1) / size), np.max(np.abs(f2) / size)
    assert a < 1e-4 and b == pytest.approx(a / 4, rel=0.02), (a, b)


def test_the_cord_modes_of_the_linearized_flight_are_the_cords_at_rest():
    # the three fastest modes are the cords' (benchmarks/cord_frequency.py: the model at rest,
    # without gravity): in flight the tension and the spin move them by under 3 %
    import importlib.util
    import sys

    from samara_mj.steady.linear import linear_stability

    bench = Path(__file__).resolve().parents[1] / "benchmarks"
    spec = importlib.util.spec_from_file_location("cord_frequency", bench / "cord_frequency.py")
    mod = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(bench))
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(bench))
    p, s = params("model-5lb"), steady("model-5lb")
    rest = np.sort(mod.cord_modes(p))[-3:]
    flight = np.sort([m.frequency for m in linear_stability(p, s).modes])[-3:]
    assert flight == pytest.approx(rest, rel=0.03)


def test_the_answer_carries_the_continuous_stability_and_its_resolution(capsys):
    s = steady("model-5lb")
    assert s.stability.method == "continuous" and 0 < s.stability.resolution < 2e-3
    assert cli.main(["steady", "model-5lb", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    st = d["stability"]
    assert st["method"] == "continuous" and st["resolution_1_s"] == pytest.approx(
        s.stability.resolution, rel=1e-6)
    # the cords' own modes are damped (model.cord_damping_ratio): a flight mode is the least
    assert st["least_damped"]["label"] == "coning"
    assert st["least_damped"]["frequency_hz"] == pytest.approx(3.318, abs=0.01)


# --- what a release does: the outcome class, and steady and drop telling the same story -------
DESIGN_A_PAPER = ("design-a", "wing.span_in=10.77", "wing.tip_mass_lbm=0.1",
                  "wing.tip_cg_pct_chord=12.4")


def _steady_cli(capsys, case) -> tuple[int, dict]:
    name, *ov = case
    argv = ["steady", name, "--json"]
    for o in ov:
        argv += ["--set", o]
    code = cli.main(argv)
    return code, json.loads(capsys.readouterr().out)


def test_a_stable_answer_is_the_stable_outcome(capsys):
    code, d = _steady_cli(capsys, ("model-5lb",))
    assert code == 0 and d["outcome"] == "stable" and d["stable"] is True


def test_design_as_paper_wing_is_unstable_and_departs_with_its_numbers_given(capsys):
    # at the within-chord inertia the wing's only state (low-alpha, 51.0 ft/s) cones away in
    # about a second: exit 1, but the state's numbers are given, never null
    code, d = _steady_cli(capsys, DESIGN_A_PAPER)
    assert code == 1 and d["outcome"] == "departs" and d["converged"] is False
    assert d["stable"] is False and d["status"] == "unstable"
    assert d["sink_rate_ft_s"] == pytest.approx(51.00, abs=0.01)
    assert d["spin_rate_hz"] == pytest.approx(53.18, abs=0.01)
    assert "coning" in d["outcome_message"] and "departs" in d["outcome_message"]
    # where it goes: the drop's means at its end are far from the state
    assert abs(d["oscillation"]["cone_angle_deg"]) > 1.0


@pytest.mark.slow
def test_design_a_at_k_3_is_unstable_but_bounded(capsys):
    # on undamped cords the twist grows (e-fold 44 s) and saturates: a release keeps a lunar rotation within
    # 0.1 % of the unstable state (240 s of drop): exit 0, the oscillation's amplitude given
    code, d = _steady_cli(capsys, DESIGN_A_K3_ELASTIC)
    assert code == 0 and d["outcome"] == "bounded" and d["converged"] is True
    assert d["stable"] is False and d["spin_rate_hz"] == pytest.approx(25.87, abs=0.01)
    osc = d["oscillation"]
    assert osc["spin_rate_hz"] < 1e-3 * d["spin_rate_hz"]
    assert osc["cone_angle_deg"] < 0.05 and d["outcome_drop_s"] == pytest.approx(240.0)


@pytest.mark.slow
@pytest.mark.parametrize("case", [("model-1.5lb",), ("model-5lb",), ("model-8lb",),
                                  ("model-17lb",), DESIGN_A_PAPER],
                         ids=lambda c: c[0] if len(c) == 1 else "design A")
def test_steady_and_drop_tell_the_same_story(capsys, case):
    # `samara steady` keeps a lunar rotation (exit 0) exactly where a default drop from
    # release reaches one within 120 s, at the steady numbers
    code, d = _steady_cli(capsys, case)
    name, *ov = case
    drop = run_drop(params(name, *ov), DropOptions(duration=120.0), progress=False)
    assert (code == 0) == drop.converged, (d["message"], drop.message)
    if drop.converged:
        assert drop.spin_rate == pytest.approx(d["spin_rate_hz"] * 2 * math.pi, rel=2e-3)
