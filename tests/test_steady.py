"""The paper's iteration: residuals, Jacobian, convergence of the Table-1 models, trends."""
from __future__ import annotations

import math

import numpy as np
import pytest

from samara_mj import geometry
from samara_mj.steady import equations, steady_state
from samara_mj.steady.newton import central_jacobian
from samara_mj.steady.solve import TOLERANCE, x_scale

from .conftest import TABLE1, params, steady


def consistent_rigid_spin(p, stretch_ratio=1.002):
    """A state whose residual is zero by construction (aerodynamics and gravity off).

    The span line through the centerbody c.m. and horizontal (flap = cone = atan(z1w / y1w)),
    the tip rod flat along x1 with its c.g. at mid-chord, a body with Ixy = Iz (no gyroscopic
    moment), the cords stretched and the spin chosen so that their pull is exactly the tip's
    centripetal force about the system c.g.
    """
    beta = math.atan2(p.root_z, p.root_y)
    length = p.span * stretch_ratio
    k = p.cord_stiffness
    diag0 = math.hypot(p.span, p.chord)
    diag = math.hypot(length, p.chord)
    pull = 2 * k * (length - p.span) + 2 * k * (diag - diag0) * length / diag
    d = math.hypot(p.root_y, p.root_z) + length  # tip c.m. from the centerbody c.m.
    r2 = d * p.body_mass / p.total_mass  # tip c.m. from the system c.g.
    spin = math.sqrt(pull / (p.tip_mass * r2))
    omega = spin * np.array([0.0, -math.sin(beta), math.cos(beta)])
    tip = np.array([0.0, p.root_y + length * math.cos(beta), p.root_z + length * math.sin(beta)])
    return np.array([*omega, -20.0, *tip, math.pi / 2, math.pi / 2, 0.0, 0.0]), spin


def test_hand_built_rigid_spin_has_zero_residual():
    p = params("model-5lb").with_(tip_cg_fraction=0.5, body_inertia_z=params("model-5lb").body_inertia_xy)
    system = equations.build(p)
    q, spin = consistent_rigid_spin(p)
    G, _, tensions = system.raw_residual(q, aero_scale=0.0, gravity_on=False)
    assert spin > 100.0 and np.all(tensions > 10.0)  # a real load case: every cord carries > 10 N
    scale = np.abs(tensions).max()
    # round-off of forces of order the tension: 1e-12 relative
    assert np.max(np.abs(G)) < 1e-12 * scale * 10
    # and the construction is not vacuous: a 1 % spin error leaves a residual of order the load
    q_bad = q.copy()
    q_bad[0:3] *= 1.01
    G_bad, _, _ = system.raw_residual(q_bad, aero_scale=0.0, gravity_on=False)
    assert np.max(np.abs(G_bad)) > 1e-3 * scale


def test_newton_jacobian_matches_an_independent_finite_difference(s5, p5):
    system = equations.build(p5)
    q = s5.q
    steps = 1e-6 * x_scale(p5)
    jac = central_jacobian(system.residual, q, steps)
    # independent: five-point stencil at ten times the step (fourth order)
    ref = np.empty_like(jac)
    for j in range(11):
        e = np.zeros(11)
        e[j] = 10 * steps[j]
        f = system.residual
        ref[:, j] = (-f(q + 2 * e) + 8 * f(q + e) - 8 * f(q - e) + f(q - 2 * e)) / (12 * e[j])
    # column-wise agreement to 1e-5 of the column's size (table kinks are 1 deg apart, the
    # steps are 1e-5 of the unknowns' scale)
    for j in range(11):
        size = np.max(np.abs(ref[:, j]))
        assert np.max(np.abs(jac[:, j] - ref[:, j])) <= 1e-5 * size, f"column {j}"


@pytest.mark.parametrize("kinematics", ["paper", "exact"])
@pytest.mark.parametrize("name", TABLE1)
def test_table1_models_converge_from_the_automatic_guess(name, kinematics):
    r = steady_state(params(name, f"model.kinematics={kinematics}"))
    assert r.converged, r.message
    assert r.residual_norm <= TOLERANCE  # scaled residual below 1e-10 (<= 1e-9 asked)
    assert np.all(r.cord_tensions > 0.0)  # all cords taut
    # physically plausible: the paper's Table-1 models fall at tens of ft/s and spin at tens of Hz
    assert 10.0 < r.sink_rate / 0.3048 < 200.0
    assert 2.0 < r.spin_rate / (2 * math.pi) < 100.0
    assert 5.0 < math.degrees(r.cone_angle) < 60.0
    assert 5.0 < math.degrees(r.flap_angle) < 60.0
    assert abs(math.degrees(r.tip_twist)) < 20.0


def test_a_residual_check_on_the_solution_itself(s5, p5):
    # the reported solution satisfies the equations: raw forces at round-off of the weight
    system = equations.build(p5)
    G, _, _ = system.raw_residual(s5.q)
    assert np.max(np.abs(G / system.residual_scale)) <= TOLERANCE


def test_tip_cg_aft_lowers_cone_and_raises_sink_for_the_1p5lb_model():
    # Crimi, Figs. 6-7: moving the tip-mass c.g. aft lowers the cone angle and raises the sink
    results = [steady("model-1.5lb", f"wing.tip_cg_pct_chord={cg}") for cg in (25, 30, 35)]
    cones = [r.cone_angle for r in results]
    sinks = [r.sink_rate for r in results]
    assert cones[0] > cones[1] > cones[2]
    assert sinks[0] < sinks[1] < sinks[2]


def test_warm_start_from_a_neighbour_converges_to_the_same_state_as_a_cold_start(s5):
    p = params("model-5lb", "wing.span_in=7.6")
    warm = steady_state(p, start=s5)
    cold = steady_state(p)
    assert warm.converged and cold.converged
    assert warm.sink_rate == pytest.approx(cold.sink_rate, rel=1e-8)
    assert warm.spin_rate == pytest.approx(cold.spin_rate, rel=1e-8)
    assert warm.nfev < cold.nfev


def test_a_solve_that_cannot_finish_says_so_and_carries_no_numbers():
    from samara_mj.report import steady_dict

    r = steady_state(params("model-5lb"), max_iter=0)
    assert not r.converged and r.status == "max_iterations"
    d = steady_dict(r)
    assert d["converged"] is False
    assert d["sink_rate_ft_s"] is None and d["spin_rate_hz"] is None and d["cone_angle_deg"] is None


def test_slack_cord_state_is_not_a_solution(p5):
    # the false solution of DESIGN section 2: cords slack, tiny spin; never reported converged
    from samara_mj.steady.solve import _valid

    system = equations.build(p5)
    q = np.array([0.0, -0.01, 0.05, -30.0, 0.0, p5.root_y + 0.9 * p5.span, p5.root_z,
                  math.pi / 2, math.pi / 2, 0.0, 0.0])
    _, _, tensions = system.raw_residual(q)
    assert np.all(tensions == 0.0)
    assert _valid(p5, system.raw_residual, q)[0] == "slack_cord"


def test_cord_forces_are_tension_only_and_linear(p5):
    from samara_mj import cords

    roots, tips, rest = cords.pack(p5)
    pos, rot = geometry.unloaded_tip_pose(p5)
    out = np.zeros(12)
    ten = np.zeros(4)
    for scale, expect_slack in ((0.99, True), (1.0, True), (1.001, False)):
        x2 = pos.copy()
        x2[1] = p5.root_y + (pos[1] - p5.root_y) * scale
        cords.cord_loads(roots, tips, rest, p5.cord_stiffness, np.zeros(3), np.eye(3), x2, rot, out, ten)
        if expect_slack:
            assert np.all(ten == 0.0) and np.all(out == 0.0)
        else:
            # LE and TE cords stretched by 0.001 S: tension k * 0.001 S (1e-9 relative)
            assert ten[0] == pytest.approx(p5.cord_stiffness * 0.001 * p5.span, rel=1e-9)
            # equal and opposite forces on the two bodies
            np.testing.assert_allclose(out[0:3], -out[6:9], rtol=1e-12)


def test_a_state_on_the_inflow_extension_says_so():
    # the Sheldahl table's low-alpha state has w_i / V_d > 0.5: past the paper's formula
    r = steady("model-5lb", "model.section_table=sheldahl")
    assert "empirical extension" in r.message
    assert "empirical extension" not in steady("model-5lb").message


def test_a_failed_solve_says_what_to_try():
    r = steady_state(params("model-5lb", "wing.tip_mass_lbm=0.001"))
    assert not r.converged and r.status == "no_start"
    assert "try" in r.message
