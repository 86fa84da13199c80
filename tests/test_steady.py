"""The paper's iteration: residuals, Jacobian, the branch search, the answer and its checks."""
from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from samara_mj.core import cords, geometry
from samara_mj.core.status import Status
from samara_mj.core.lunar import first_guess_rates
from samara_mj.steady import (brackets, continuation, dense, equations, paper, powell,
                             steady_branches, steady_state, walk)
from samara_mj.steady.newton import central_jacobian
from samara_mj.steady.result import TOLERANCE, invalid, x_scale
from samara_mj.studies.report import steady_dict

from .conftest import TABLE1, answer, params, steady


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
    base = params("model-5lb")
    p = base.with_(tip_cg_fraction=0.5, body_inertia_z=base.body_inertia_xy)
    system = paper.system(p)
    q, spin = consistent_rigid_spin(p)
    G, _, tensions = system.raw_residual(q, aero_scale=0.0, gravity_on=False)
    assert spin > 100.0 and np.all(tensions > 10.0)  # a real load case: every cord carries > 10 N
    scale = np.abs(tensions).max()
    # round-off of forces of order the tension: 1e-11 relative
    assert np.max(np.abs(G)) < 1e-11 * scale
    # and the construction is not vacuous: a 1 % spin error leaves a residual of order the load
    q_bad = q.copy()
    q_bad[0:3] *= 1.01
    G_bad, _, _ = system.raw_residual(q_bad, aero_scale=0.0, gravity_on=False)
    assert np.max(np.abs(G_bad)) > 1e-3 * scale


def test_newton_jacobian_matches_an_independent_finite_difference(s5, p5):
    system = paper.system(p5)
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
def test_table1_models_have_a_checked_steady_state(name, kinematics):
    r = steady(name, f"model.kinematics={kinematics}")
    assert r.residual_norm <= TOLERANCE  # scaled residual below 1e-10
    assert np.all(r.cord_tensions > 0.0)  # all cords taut
    # physically plausible: the paper's Table-1 models fall at tens of ft/s and spin at tens of Hz
    assert 10.0 < r.sink_rate / 0.3048 < 200.0
    assert 2.0 < r.spin_rate / (2 * math.pi) < 100.0
    assert 5.0 < math.degrees(r.cone_angle) < 60.0
    assert 5.0 < math.degrees(r.flap_angle) < 60.0
    assert abs(math.degrees(r.tip_twist)) < 20.0
    assert r.stability is not None and r.branch in ("stalled", "low-alpha")


def test_a_residual_check_on_the_solution_itself(s5, p5):
    # the reported solution satisfies the equations: raw forces at round-off of the weight
    system = paper.system(p5)
    G, _, _ = system.raw_residual(s5.q)
    assert np.max(np.abs(G / system.packed.scale)) <= TOLERANCE


def test_the_answer_is_stable_and_carries_its_branch_and_stability():
    r = answer("model-5lb")
    assert r.converged and r.stable is True and r.stability.stable
    d = steady_dict(r)
    assert d["stable"] is True and d["branch"] == r.branch
    assert d["stability"]["least_damped"]["label"] == r.stability.least_damped.label
    assert d["iterations"] >= 1 and d["function_evaluations"] > d["iterations"]


def test_the_steady_state_has_no_net_torque_left_over():
    # in steady lunar rotation the angular momentum about the system c.m. turns with the spin:
    # the aerodynamic moments the two bodies receive (tip couple along the rod carried to the
    # root included) balance exactly Omega x H, to the solver's tolerance of the wing's torque
    from samara_mj.core.lunar import lunar_state

    p, s = params("model-5lb"), steady("model-5lb")
    system = paper.system(p)
    _, out, _ = system.raw_residual(s.q)
    x1, R1, v1, w1, x2, R2, v2, w2, *_ = lunar_state(s.q, p.body_mass, p.tip_mass)
    cm = (p.body_mass * x1 + p.tip_mass * x2) / p.total_mass
    I1, I2 = geometry.body_inertia(p), geometry.tip_mass_inertia(p)
    H = (np.cross(x1 - cm, p.body_mass * v1) + np.cross(x2 - cm, p.tip_mass * v2)
         + R1 @ (I1 * (R1.T @ w1)) + R2 @ (I2 * (R2.T @ w2)))
    torque = (np.cross(x1 - cm, out[0:3]) + out[3:6] + np.cross(x2 - cm, out[6:9]) + out[9:12])
    wing_torque = np.linalg.norm(out[3:6]) + np.linalg.norm(out[9:12])
    np.testing.assert_allclose(torque, np.cross(w1, H), atol=1e-8 * wing_torque)


def test_tip_cg_aft_raises_the_sink_for_the_1p5lb_model():
    # Crimi, Figs. 6-7: moving the tip-mass c.g. aft raises the sink (the cone trend is the
    # validation page's to discuss)
    sinks = [steady("model-1.5lb", f"wing.tip_cg_pct_chord={cg}").sink_rate for cg in (22, 25, 28)]
    assert sinks[0] < sinks[1] < sinks[2]


def test_warm_start_from_a_neighbour_converges_to_the_same_state_as_a_cold_start(s5):
    p = params("model-5lb", "wing.span_in=7.6")
    warm = steady_state(p, start=s5)
    cold = steady_state(p)
    assert warm.converged and cold.converged and warm.warm and not cold.warm
    assert warm.sink_rate == pytest.approx(cold.sink_rate, rel=1e-8)
    assert warm.spin_rate == pytest.approx(cold.spin_rate, rel=1e-8)
    assert warm.nfev < cold.nfev / 10
    assert warm.stability is None  # a warm solve computes none unless asked


def test_only_unstable_states_give_no_answer_and_list_them():
    r = answer("design-a", "wing.span_in=9", "wing.tip_mass_lbm=0.05", "wing.tip_cg_pct_chord=15")
    assert not r.converged and r.status is Status.UNSTABLE
    assert r.branches and all(b.stable is False for b in r.branches)
    d = steady_dict(r)
    assert d["sink_rate_ft_s"] is None and d["spin_rate_hz"] is None and d["cone_angle_deg"] is None
    assert d["unstable_states"] and d["unstable_states"][0]["sink_rate_ft_s"] > 0
    assert d["unstable_states"][0]["stability"]["least_damped"]["growing"] is True


def test_a_solve_that_cannot_finish_says_so_and_carries_no_numbers():
    r = steady_state(params("model-5lb", "wing.tip_mass_lbm=0.001"))
    assert not r.converged and r.status is Status.NO_START
    assert "try" in r.message or "look for" in r.message
    d = steady_dict(r)
    assert d["converged"] is False and d["status"] == "no_start"
    assert d["sink_rate_ft_s"] is None and d["spin_rate_hz"] is None and d["cone_angle_deg"] is None


def test_slack_cord_state_is_not_a_solution(p5):
    # the false solution: cords slack, tiny spin; never reported converged
    system = paper.system(p5)
    q = np.array([0.0, -0.01, 0.05, -30.0, 0.0, p5.root_y + 0.9 * p5.span, p5.root_z,
                  math.pi / 2, math.pi / 2, 0.0, 0.0])
    _, _, tensions = system.raw_residual(q)
    assert np.all(tensions == 0.0)
    assert invalid(p5, system.raw_residual, q)[0] is Status.SLACK_CORD


def test_cord_forces_are_tension_only_and_linear(p5):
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
            np.testing.assert_allclose(out[0:3], -out[6:9], rtol=1e-12)


def test_a_state_on_the_inflow_extension_says_so():
    # with the Sheldahl table model-5lb has a low-alpha state with w_i / V_d = 0.65 > 0.5, past
    # the paper's formula, on the empirical extension
    r = answer("model-5lb", "model.section_table=sheldahl")
    flagged = [b for b in r.branches if "empirical extension" in b.message]
    assert flagged
    assert "empirical extension" not in steady("model-5lb").message


def test_branch_search_lists_every_state_with_its_stability():
    states, search = steady_branches(params("model-5lb"))
    assert len(states) >= 1 and all(s.stability is not None for s in states)
    assert search.family and search.nfev > 0
    spins = [s.spin_rate for s in states]
    assert spins == sorted(spins)


def test_the_continuation_tangent_is_the_null_vector_of_the_family_jacobian():
    """The compiled tangent: J t = 0 (to round-off), |t| = 1, oriented along the vector given;
    a rank-deficient system is refused, not answered."""
    rng = np.random.default_rng(3)
    J = rng.normal(size=(10, 11))
    previous = rng.normal(size=11)
    ok, t = dense.null_vector(J, previous)
    assert ok
    assert np.max(np.abs(J @ t)) <= 1e-12 * np.max(np.abs(J))
    assert abs(np.linalg.norm(t) - 1.0) <= 1e-14 and t @ previous > 0.0
    reference = np.linalg.solve(np.vstack([J, previous]), np.eye(11)[-1])
    assert np.allclose(t, reference / np.linalg.norm(reference), rtol=0, atol=1e-13)
    J[3] = J[2]  # two equal rows: no unique null direction
    J[4] = 0.0
    ok, _ = dense.null_vector(J, np.zeros(11))
    assert not ok


def test_the_compiled_subsystem_is_the_residual_rows_it_names():
    """What MINPACK sees: the rows of the scaled residual at the state with its columns set, bit
    for bit the same as assembling it from the full residual; 1e6 where it is not finite."""
    p = params("model-5lb")
    system = paper.system(p)
    q0 = steady("model-5lb").q * 1.01
    cols = np.array([0, 1, 4, 5, 6, 7, 8, 9, 10])
    rows = cols.copy()
    scale = x_scale(p)[cols]
    z = q0[cols] / scale * 0.99
    q = q0.copy()
    q[cols] = z * scale
    system.memory[equations.INFLOW] = math.nan
    expected = system.residual(q)[rows]
    system.memory[equations.INFLOW] = math.nan
    sub = powell.Subsystem(cols, scale, rows, np.full(9, 1e-7), 3000, 1e-12)
    got = system.sub_residual(z, q0, sub)
    assert np.array_equal(got, expected)
    z_bad = z.copy()
    z_bad[0] = math.nan
    assert np.array_equal(system.sub_residual(z_bad, q0, sub), np.full(9, 1e6))


# --- the compiled search is the Python search ------------------------------------------------

class _Uncompiled:
    """A paper system with some of its compiled search hidden, so that the branch search takes
    its Python path (the continuation loop, MINPACK) for those parts."""

    def __init__(self, system, hidden):
        self._system, self._hidden = system, frozenset(hidden)

    def __getattr__(self, name):
        if name in self._hidden:
            raise AttributeError(name)
        return getattr(self._system, name)


def _walk_both(name, direction, hidden):
    from samara_mj.steady import solve

    p = params(name)
    system = paper.system(p)
    q0 = next(q for q, _ in solve.equilibria(p, system) if q is not None)
    _, sink = first_guess_rates(p)
    spins = tuple(r * sink / p.rotor_radius for r in solve.TIP_SPEED_RATIO_RANGE)
    walks = []
    for s in (system, _Uncompiled(system, hidden)):
        system.memory[equations.INFLOW] = math.nan
        fam = continuation.Family(p, s)
        points, why = solve.trace(fam, q0, direction, spins)
        walks.append((points, why, fam.nfev))
    return walks


@pytest.mark.parametrize("name, direction", [("model-5lb", -1.0), ("model-17lb", -1.0),
                                             ("model-17lb", 1.0)])
def test_the_compiled_walk_takes_the_python_walks_steps(name, direction):
    # model-17lb crosses kinks both ways (the compiled walk hands them back to Python), and
    # model-5lb's walk down ends on its slack stretch: every point bit for bit, the same end
    # and the same count of evaluations
    (a, why_a, n_a), (b, why_b, n_b) = _walk_both(name, direction, {"walk"})
    assert why_a == why_b and n_a == n_b and len(a) == len(b) > 10
    for x, y in zip(a, b):
        assert np.array_equal(x.q, y.q) and (x.g3, x.taut, x.collapsed) == (y.g3, y.taut,
                                                                            y.collapsed)


def test_a_walk_ends_where_the_wing_has_stayed_slack():
    # model-5lb's family below its stalled state runs on with a slack diagonal as the spin
    # falls, never taut again: the walk stops SLACK_STEPS_FALLING points into it rather than at
    # the step limit
    from samara_mj.steady.continuation import SLACK_STEPS_FALLING as N

    (points, why, _), _ = _walk_both("model-5lb", -1.0, {"walk"})
    assert "stays slack as the spin falls" in why
    assert not any(pt.taut for pt in points[-N:]) and points[-N - 1].taut
    assert points[-1].spin < points[-N - 1].spin


def test_a_walk_that_meets_a_family_walked_before_ends_there():
    # model-1.5lb's trial equilibrium at 0.6 of the first-guess spin lies on its family beyond
    # where the first walk stopped (slack, the spin falling): walked up, it meets the first walk
    # and ends JOIN_POINTS points into it, the compiled walk and Python's point for point
    from samara_mj.steady import solve

    p = params("model-1.5lb")
    system = paper.system(p)
    _, sink = first_guess_rates(p)
    spins = tuple(r * sink / p.rotor_radius for r in solve.TIP_SPEED_RATIO_RANGE)
    seeds = [q for q, _ in solve.equilibria(p, system) if q is not None]
    fam = continuation.Family(p, system)
    down, _ = solve.trace(fam, seeds[0], -1.0, spins)
    up, _ = solve.trace(fam, seeds[0], 1.0, spins)
    walked = continuation.Walked().add(fam.u_of_points(down[::-1] + up[1:]))
    q0 = next(q for q in seeds[1:] if not walked.near(fam.u(q)))
    walks = []
    for s in (system, _Uncompiled(system, {"walk"})):
        system.memory[equations.INFLOW] = math.nan
        f = continuation.Family(p, s)
        walks.append((*solve.trace(f, q0, 1.0, spins, walked), f.nfev))
    (a, why_a, n_a), (b, why_b, n_b) = walks
    assert why_a == why_b == "it joins a family walked before" and n_a == n_b
    assert len(a) == len(b) <= 20
    assert all(walked.near(fam.u(pt.q)) for pt in a[-continuation.JOIN_POINTS:])
    assert not walked.near(fam.u(a[-continuation.JOIN_POINTS - 1].q))
    for x, y in zip(a, b):
        assert np.array_equal(x.q, y.q) and (x.g3, x.taut) == (y.g3, y.taut)
    # walked alone, the same walk runs on along the family walked before
    alone, why = solve.trace(continuation.Family(p, system), q0, 1.0, spins)
    assert len(alone) > 2 * len(a) and why != why_a


@pytest.mark.parametrize("name", ["model-5lb", "model-17lb"])
def test_the_compiled_subsystem_solve_lands_where_minpack_does(name):
    """Powell's hybrid method compiled and MINPACK's, on the first step of the branch search
    (the structure at a held spin and sink, from the geometric start of each trial spin): where
    MINPACK settles, the compiled solve settles at the same equilibrium (both solve to 1e-8 of
    the weight; they agree to 1e-9 of the unknowns' sizes)."""
    from samara_mj.steady.seeds import STRUCTURE, _powell, _seed_shapes, _seed_start

    p = params(name)
    system = paper.system(p)
    settled = 0
    for shape in _seed_shapes(p)[:, 0]:
        start = _seed_start(p, system, *shape)
        mine = _powell(system, start, p, STRUCTURE, STRUCTURE)
        minpack = _powell(_Uncompiled(system, {"sub_solve"}), start, p, STRUCTURE, STRUCTURE)
        if minpack.converged:
            settled += 1
            assert mine.converged
            assert np.max(np.abs(mine.x - minpack.x) / x_scale(p)) < 1e-9
        if mine.converged:
            assert np.max(np.abs(system.residual(mine.x)[STRUCTURE])) < 1e-8
    assert settled >= 4  # the comparison is not empty


def test_the_branch_search_does_not_depend_on_what_ran_before_it():
    # each trial, walk and polish starts its in-flow afresh: a search after another one (of
    # another wing, on the same system object too) is bit for bit the first
    from samara_mj.steady.solve import branch_search

    p, other = params("model-1.5lb"), params("model-17lb")
    system = paper.system(p)
    a = branch_search(p, system)
    branch_search(other, paper.system(other))
    system.residual(a.roots[0] * 1.01)  # the system's memory moved elsewhere
    b = branch_search(p, system)
    assert a.nfev == b.nfev and a.ends == b.ends and len(a.roots) == len(b.roots) >= 1
    assert all(np.array_equal(x, y) for x, y in zip(a.roots, b.roots))
    assert all(np.array_equal(x.q, y.q) for x, y in zip(a.family, b.family))


def test_a_process_that_has_searched_still_forks_its_workers():
    # the search runs on its caller's thread and leaves none behind: a pool started after it
    # forks its workers (cheap, the compiled kernels inherited) rather than spawning them
    import multiprocessing

    from samara_mj.steady.solve import branch_search
    from samara_mj.studies.parallel import _mp_context

    before = set(threading.enumerate())
    p = params("model-5lb")
    branch_search(p, paper.system(p))
    assert set(threading.enumerate()) == before
    if "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1:
        assert _mp_context().get_start_method() == "fork"


def test_walk_distance_is_the_largest_coordinate_offset_from_the_nearest_segment():
    # whether a point lies on a family already walked: a point on a segment is at 0, one beside
    # it at its offset, one beyond the ends at its distance from the end point; no segment joins
    # the last point of one walk to the first of the next; segments farther than `within` in the
    # spin coordinate (u2) are passed over
    from samara_mj.steady.walk import walk_distance

    walk = np.zeros((3, 11))
    walk[1, 0], walk[2, 0], walk[2, 1] = 1.0, 1.0, 2.0  # along u0, then along u1
    one = np.array([True, False, False])
    u = np.zeros(11)
    u[0] = 0.25
    assert walk_distance(u, walk, one, 1.0) == 0.0
    u[3] = 0.015  # beside the first segment: the largest coordinate difference
    assert walk_distance(u, walk, one, 1.0) == pytest.approx(0.015, rel=1e-12)
    v = np.zeros(11)
    v[0], v[1] = 1.0 + 0.03, 1.2  # beside the second segment, 0.03 off along u0
    assert walk_distance(v, walk, one, 1.0) == pytest.approx(0.03, rel=1e-12)
    w = np.zeros(11)
    w[0] = -0.5  # before the first point: clipped to it
    assert walk_distance(w, walk, one, 1.0) == pytest.approx(0.5, rel=1e-12)
    assert walk_distance(u, walk[:1], one[:1], 1.0) == math.inf  # no segment
    # two walks, (0 -> 1 along u0) and (1 -> 1 + 2 u1): no segment between them
    two = np.array([True, False, True, False])
    walks = np.zeros((4, 11))
    walks[1, 0], walks[2, 0], walks[3, 0], walks[3, 1] = 1.0, 1.0, 1.0, 2.0
    assert walk_distance(v, walks, two, 1.0) == pytest.approx(0.03, rel=1e-12)
    walks[2, 0] = 5.0  # the second walk now starts far off: v is near neither walk
    assert walk_distance(v, walks, two, 1.0) > 0.5
    # the spin coordinate: a point 0.5 beyond both ends of every segment in u2
    x = np.zeros(11)
    x[2] = 0.5
    assert walk_distance(x, walk, one, 0.1) == math.inf  # passed over
    assert walk_distance(x, walk, one, 1.0) == pytest.approx(0.5, rel=1e-12)


def test_a_walks_stretch_ends_it_by_the_counts_it_is_given():
    # stretch_end: points in a row with a slack cord end a walk after limits[0]; after limits[1]
    # where the spin has fallen below the last taut point's (limits[2] before any point is
    # taut); either only at a point where the slack is the deepest of its stretch yet; points in
    # a row on a walk done before end it after limits[3]
    from samara_mj.steady.walk import ST_SIZE, WalkEnd, new_stretch, stretch_end

    limits = np.array([6, 2, 4, 3], dtype=np.int64)
    s = np.empty(ST_SIZE)

    def run(start_taut, points, start_depth=-0.01):
        new_stretch(start_taut, 10.0, 0.0 if start_taut else start_depth, s)
        for k, (taut, spin, depth, near) in enumerate(points):
            why = stretch_end(s, taut, spin, depth, near, limits)
            if why >= 0:
                return why, k
        return -1, len(points)

    deepening = [-1e-4 * (k + 1) for k in range(8)]  # slack, deeper at every point
    slack_rising = [(False, 10.0 + k, deepening[k], False) for k in range(8)]
    assert run(True, slack_rising) == (WalkEnd.SLACK, 5)  # the 6th slack point
    slack_falling = [(False, 10.0 - k, deepening[k], False) for k in range(1, 8)]
    assert run(True, slack_falling) == (WalkEnd.SLACK_FALLING, 1)  # the 2nd
    # never taut: the 4th, the depth measured from the first point's
    assert run(False, [(False, 10.0 - k, -0.01 - 1e-4 * k, False) for k in range(1, 8)]) == \
        (WalkEnd.SLACK_FALLING, 3)
    # a taut point resets the count and the spin it is measured from
    assert run(True, [(False, 9.0, -1e-4, False), (True, 5.0, 0.0, False),
                      (False, 6.0, -1e-4, False), (False, 4.0, -2e-4, False)]) == \
        (WalkEnd.SLACK_FALLING, 3)
    # the spin must have fallen below the last taut point's, not merely fall
    assert run(True, [(False, 12.0, -1e-4, False), (False, 11.0, -2e-4, False),
                      (False, 10.5, -3e-4, False)]) == (-1, 3)
    # slack that only closes on taut (from a slack start, shallower at every point) runs on,
    # falling or not, however long
    closing = [(False, 10.0 - 0.1 * k, -0.01 + 1e-4 * k, False) for k in range(1, 40)]
    assert run(False, closing) == (-1, 39)
    # ... and a stretch past its deepest point runs on until it is deeper again
    depths = [-1e-3, -8e-4, -6e-4, -4e-4, -2e-4, -3e-4, -5e-4, -1.2e-3]
    back = [(False, 10.0 + k, d, False) for k, d in enumerate(depths)]
    assert run(True, back) == (WalkEnd.SLACK, 7)
    near = [(True, 10.0, 0.0, True), (True, 10.0, 0.0, True), (True, 10.0, 0.0, False),
            (True, 10.0, 0.0, True), (True, 10.0, 0.0, True), (True, 10.0, 0.0, True)]
    assert run(True, near) == (WalkEnd.JOINED, 5)  # three in a row, the count broken once


def test_the_compiled_geometric_start_is_start_from():
    # the trials' starts, built compiled by the hundred, are lunar.start_from's to round-off
    from samara_mj.core.lunar import start_from

    p = params("model-17lb")
    geo = powell.start_geometry(p)
    q = np.empty(11)
    for spin, sink, cone, twist in ((100.0, 30.0, 0.3, 0.0), (60.0, 45.0, 1.1, -0.2)):
        powell.geometric_start(spin, sink, cone, twist, geo, q)
        want = start_from(p, spin=spin, sink=sink, flap=cone, cone=cone, twist=twist)
        assert np.allclose(q, want, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("name", ["model-5lb", "model-1.5lb"])
def test_the_compiled_trials_find_the_equilibria_of_the_python_trials(name):
    """Step 1 of the search compiled (the cone of least structural residual, then the two
    solves) and through Python (start_from, the residual, the same solver): the same
    equilibrium at every trial spin, or none at both (1e-9 of the unknowns' sizes)."""
    from samara_mj.steady.solve import equilibria

    p = params(name)
    system = paper.system(p)
    found = 0
    python = list(equilibria(p, _Uncompiled(system, {"seed_trial"})))
    for i, ((mine, _), (theirs, _)) in enumerate(zip(equilibria(p, system), python)):
        assert (mine is None) == (theirs is None), i
        if mine is not None:
            found += 1
            assert np.max(np.abs(mine - theirs) / x_scale(p)) < 1e-9
    assert found >= 3


def test_the_walks_predictor_follows_the_curve_through_its_last_points():
    # on a circle of radius 1 (in 11 coordinates, the rest zero), points 0.1 apart: the quadratic
    # through the last three lands within 2e-4 of the circle a step ahead (its error ~ h^3), the
    # tangent 5e-3 off (~ h^2 / 2); with fewer than two earlier points, or a step past
    # PREDICT_REACH spacings, the tangent
    def on(a):
        u = np.zeros(11)
        u[2], u[4] = math.cos(a), math.sin(a)
        return u

    back = np.array([on(0.0), on(0.1)])
    u, h = on(0.2), 0.1
    t = np.zeros(11)
    t[2], t[4] = -math.sin(0.2), math.cos(0.2)
    up = np.empty(11)
    walk.family_predict(back, 2, u, t, h, up)
    assert abs(np.hypot(up[2], up[4]) - 1.0) < 2e-4
    assert np.linalg.norm(up - on(0.3)) < 2e-3  # a step on, to the spacing's chord-arc difference
    tangent = u + h * t
    assert abs(np.hypot(tangent[2], tangent[4]) - 1.0) > 4e-3
    for nback, step in ((1, h), (2, 1.01 * walk.PREDICT_REACH * 2.0 * math.sin(0.05))):
        walk.family_predict(back, nback, u, t, step, up)
        assert np.array_equal(up, u + step * t)
    nback = walk.family_remember(back, 2, u)  # the oldest point drops out
    assert nback == 2 and np.array_equal(back, [on(0.1), on(0.2)])


def test_the_walks_stops_lose_no_steady_state_of_varied_wings(monkeypatch):
    # the slack, falling-spin and join stops only cut walks short where nothing more is found:
    # on 24 wings drawn around the built-ins (span +-20 %, tip mass +-30 %, c.g. 10-45 % of the
    # chord; seeded), the branch search finds the same steady states with the stops as with
    # every walk run on to its step limit, the range or a collapse (1e-9); every taut point the
    # walks run on reach lies on the stopped walks (to JOIN_DISTANCE); and the stops save
    # evaluations overall
    from samara_mj.core.config import BUILTIN_NAMES, config_value, load_params
    from samara_mj.steady import paper, solve

    trial = {"design-a": ["wing.span_in=10", "wing.tip_mass_lbm=0.15", "wing.tip_cg_pct_chord=20"],
             "design-b": ["wing.span_in=11", "wing.tip_mass_lbm=0.2", "wing.tip_cg_pct_chord=20"]}
    trace = solve.trace
    halves: list = []

    def recorded(fam, q0, direction, spin_range, walked=None):
        points, why = trace(fam, q0, direction, spin_range, walked)
        halves.append(points)
        return points, why

    monkeypatch.setattr(solve, "trace", recorded)
    rng = np.random.default_rng(7)
    found, with_stops, without = 0, 0, 0
    for k in range(24):
        name = BUILTIN_NAMES[k % len(BUILTIN_NAMES)]
        base = load_params(name, trial.get(name, []))
        p = load_params(name, trial.get(name, []) + [
            f"wing.span_in={config_value(base, 'wing.span_in') * rng.uniform(0.8, 1.2):.3f}",
            f"wing.tip_mass_lbm={config_value(base, 'wing.tip_mass_lbm') * rng.uniform(0.7, 1.3):.4f}",
            f"wing.tip_cg_pct_chord={rng.uniform(10.0, 45.0):.1f}"])
        fam = continuation.Family(p, paper.system(p))
        halves.clear()
        a = solve.branch_search(p, paper.system(p))
        stopped = continuation.Walked()
        for points in halves:
            stopped = stopped.add(fam.u_of_points(points))
        halves.clear()
        with monkeypatch.context() as m:
            m.setattr(continuation, "STRETCH_LIMITS", np.full(4, continuation.MAX_STEPS + 1, dtype=np.int64))
            b = solve.branch_search(p, paper.system(p))
        assert len(a.roots) == len(b.roots), (name, k)
        for x, y in zip(a.roots, b.roots):
            assert np.allclose(x, y, rtol=1e-9, atol=1e-12), (name, k)
        for points in halves:
            for pt in points:
                assert not pt.taut or stopped.near(fam.u(pt.q)), (name, k, pt.spin)
        found += len(a.roots)
        with_stops += a.nfev
        without += b.nfev
    assert found >= 12 and with_stops < 0.85 * without


# --- the polish: every root inside its pair of points, and close clusters of roots ---------------

#: a model-17lb wing whose spin torque wiggles across zero four times within 1.1 Hz (the section
#: data are interpolated linearly): five steady states, four of them at 27.53-28.61 Hz. Its tip
#: weight has 3 m2 c^2 / 12 (0.7136 lbm in^2), more than the 0.389 a weight within the 4 in chord
#: can have at a 16.3 % c.g.: it reaches 0.42 in beyond each end (0.412 would do)
CLUSTER = ("model-17lb", ["wing.span_in=16.396", "wing.tip_mass_lbm=0.1784",
                          "wing.tip_cg_pct_chord=16.3", "model.tip_rod_inertia_lb_in2=0.7136",
                          "model.tip_weight_reach_in=0.42"])
CLUSTER_HZ = (23.559, 27.526, 28.089, 28.290, 28.606)  # found by this search, Newton to 1e-10


@pytest.fixture(scope="module")
def cluster():
    """(params, system, its roots, a function giving the family's held-spin point at a spin in
    Hz) of the CLUSTER wing."""
    from samara_mj.core.config import load_params
    from samara_mj.steady import paper, solve

    p = load_params(*CLUSTER)
    system = paper.system(p)
    roots = solve.branch_search(p, system).roots
    fam = continuation.Family(p, system.fresh())
    return p, system, roots, lambda hz: brackets._held_point(fam, roots[1], 2.0 * math.pi * hz)


def _hz(found) -> list[float]:
    """The spins (Hz) of the converged roots of polish_walk's answer, in order."""
    from samara_mj.core.lunar import spin_of

    return sorted(spin_of(r.x) / (2.0 * math.pi) for _, r, _ in found if r is not None
                  and r.converged)


def test_a_cluster_of_close_steady_states_is_found(cluster):
    from samara_mj.core.lunar import spin_of

    _, _, roots, _ = cluster
    # the walk's points lie 1-2 Hz apart there: the four states at 27.5-28.6 Hz come from the
    # polish (a dip, a pair split around a root that crosses the other way)
    assert np.allclose([spin_of(r) / (2.0 * math.pi) for r in roots], CLUSTER_HZ, atol=1e-3)


def test_a_root_the_newton_finds_outside_its_pair_is_found_inside_it_too(cluster):
    p, system, _, held = cluster
    a, b = held(26.0), held(28.0)  # the spin torque changes sign once between: at 27.526 Hz
    assert a.g3 < 0.0 < b.g3
    found, nfev = brackets.polish_walk(p, [a, b], system.fresh(), tol=TOLERANCE, max_iter=40)
    # the Newton from the pair's interpolated start converges to the next root, 28.089 Hz;
    # the start confined to the pair by regula falsi gives the one inside
    assert np.allclose(_hz(found), [27.526, 28.089], atol=1e-3) and nfev > 0
    start = brackets._confined(continuation.Family(p, system.fresh()), a, b)
    assert a.spin < start.spin < b.spin and abs(start.g3) < 1e-6  # scaled spin torque


def test_a_pair_holding_three_roots_is_split_around_the_middle_one(cluster):
    p, system, roots, held = cluster
    a, b = held(27.4), held(28.5)  # -, +: 27.526 (up), 28.089 (down), 28.290 (up) between
    fam = continuation.Family(p, system.fresh())
    # the middle root crosses zero the other way from the pair: more roots lie on each side
    assert brackets._reversed(fam, roots[2], a, b) and not brackets._reversed(fam, roots[1], a, b)
    found, _ = brackets.polish_walk(p, [a, b], system.fresh(), tol=TOLERANCE, max_iter=40)
    assert np.allclose(sorted(set(np.round(_hz(found), 3))), [27.526, 28.089, 28.290],
                       atol=1e-3)


def test_a_dip_of_the_spin_torque_is_looked_into(cluster):
    p, system, _, held = cluster
    walk = [held(26.2), held(28.2), held(30.2)]  # no sign change, the middle one near zero
    assert all(pt.g3 < 0.0 for pt in walk)
    assert abs(walk[1].g3) < brackets.DIP_RATIO * min(abs(walk[0].g3), abs(walk[2].g3))
    assert brackets._bracket_pairs(walk) == []
    found, _ = brackets.polish_walk(p, walk, system.fresh(), tol=TOLERANCE, max_iter=40)
    assert np.allclose(sorted(set(np.round(_hz(found), 3))), CLUSTER_HZ[1:], atol=1e-3)
    # a walk without a dip costs the polish nothing beyond its pairs' Newtons
    plain = [held(22.0), held(23.0), held(24.5)]
    assert brackets._dip_pairs(continuation.Family(p, system.fresh()), plain) == []
