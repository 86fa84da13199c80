"""Section tables, the in-flow, and the aerodynamic kernel."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from samara_mj.core import aero, inflow, tables
from samara_mj.core.geometry import euler_zxz
from samara_mj.core.layout import O
from samara_mj.core.lunar import lunar_state
from samara_mj.steady import paper

from .conftest import params, steady

DEG = math.pi / 180.0
MEASURED = "naca0012_tn3361_measured_0_180.csv"


def coeff(alpha_deg, name="tn3361"):
    table, _ = tables.samara_section(name)
    return aero.section_coefficients(alpha_deg * DEG, np.ascontiguousarray(table))


def measured_rows():
    header, data = tables._read_csv(MEASURED)
    assert header == ["alpha_deg", "cl", "cd", "cm"]
    return data


def test_section_table_equals_the_measured_rows_at_their_knots():
    # samara alpha a reads the NACA 0012 at a + 180 deg: NACA a_n in (0, 180) is samara a_n - 180
    # and, by symmetry, NACA -a_n is samara 180 - a_n with cl, cm negated and cd kept
    for a_n, cl, cd, cm in measured_rows():
        if a_n in (0.0, 180.0):
            continue
        got = coeff(a_n - 180.0)
        assert got == pytest.approx((cl, cd, cm), abs=1e-12)
        got = coeff(180.0 - a_n)
        assert got == pytest.approx((-cl, cd, -cm), abs=1e-12)


def test_section_table_is_odd_in_cl_and_cm_and_even_in_cd():
    for a in np.linspace(-179.5, 179.5, 719):
        cl1, cd1, cm1 = coeff(a)
        cl2, cd2, cm2 = coeff(-a)
        assert (cl1, cd1, cm1) == pytest.approx((-cl2, cd2, -cm2), abs=1e-12)


def test_section_table_crosses_0_and_180_deg_linearly_through_zero_cm():
    # the digitized cm at NACA 0 and 180 deg (-0.0149, -0.0405; the data file) is not zero; the
    # odd table puts 0 there and joins the neighbouring measured knots by straight lines
    data = {row[0]: row for row in measured_rows()}
    assert coeff(0.0) == pytest.approx((0.0, data[180.0][2], 0.0), abs=1e-12)  # samara 0 = NACA 180
    assert coeff(180.0) == pytest.approx((0.0, data[0.0][2], 0.0), abs=1e-12)  # samara 180 = NACA 0
    # halfway to the 175 deg knot (samara -5 deg): half its cm
    assert coeff(-2.5)[2] == pytest.approx(0.5 * data[175.0][3], abs=1e-12)
    assert coeff(2.5)[2] == pytest.approx(-0.5 * data[175.0][3], abs=1e-12)


def test_section_interpolation_is_linear_between_knots_and_periodic():
    data = {row[0]: row for row in measured_rows()}
    # samara -7.5 deg = NACA 172.5 deg, halfway between the 170 and 175 knots
    cl, _, _ = coeff(-7.5)
    assert cl == pytest.approx(0.5 * (data[170.0][1] + data[175.0][1]), abs=1e-12)
    for a in (-179.3, -90.0, 33.3, 179.9):
        assert coeff(a) == pytest.approx(coeff(a + 360.0), abs=1e-12)  # wrapped
    # continuity across the +-180 deg seam (samara 180 = NACA 0)
    assert coeff(179.999) == pytest.approx(coeff(-179.999), abs=1e-3)


def test_centre_of_pressure_from_the_moment_coefficient_is_where_a_reversed_section_puts_it():
    # x_cp = 0.75 - cm / cn (cm about the NACA quarter chord, 75 % from the samara's leading
    # edge): ahead of mid-chord at small angles, near mid-chord at 90 deg (a reversed section)
    def xcp(a):
        cl, cd, cm = coeff(a)
        cn = cl * math.cos(a * DEG) + cd * math.sin(a * DEG)
        return tables.TABLE_MOMENT_REFERENCE - cm / cn

    assert 0.15 <= xcp(5.0) <= 0.35
    assert 0.15 <= xcp(10.0) <= 0.35
    assert 0.44 <= xcp(90.0) <= 0.52


def test_sheldahl_table_is_mirrored_for_negative_angles():
    table, has_cm = tables.samara_section("sheldahl")
    assert not has_cm
    for a in (-60.0, -30.0, 40.0, 100.0):
        cl1, cd1, _ = coeff(a, "sheldahl")
        cl2, cd2, _ = coeff(-a, "sheldahl")
        assert cl1 == pytest.approx(-cl2, abs=1e-12) and cd1 == pytest.approx(cd2, abs=1e-12)


def test_cylinder_coefficients_interpolate_the_tables():
    # axial table: l/d 0 -> 1.17, 1 -> 0.91 (cylinder_axial_drag_vs_fineness.csv)
    cd_axial, cd_cross = tables.cylinder_coefficients(0.5)
    assert cd_axial == pytest.approx(1.04, abs=1e-12)
    assert cd_cross == pytest.approx(0.63, abs=1e-12)  # clamped below l/d = 1
    _, cd_cross = tables.cylinder_coefficients(3.5)
    assert cd_cross == pytest.approx(0.68 + 0.5 * (0.74 - 0.68), abs=1e-12)


RHO, AREA = 1.225, 0.2


def paper_formula(vd, thrust):
    disc = (vd / 2) ** 2 - thrust / (2 * RHO * AREA)
    return vd / 2 - math.sqrt(disc) if disc >= 0 else None


@settings(max_examples=400, deadline=None)
@given(vd=st.floats(-200.0, 200.0), thrust=st.floats(-500.0, 500.0))
def test_inflow_equals_the_paper_where_it_has_a_root_and_is_finite_everywhere(vd, thrust):
    w = inflow.induced_velocity(vd, thrust, RHO, AREA)
    assert math.isfinite(w)
    ref = paper_formula(vd, thrust)
    if ref is not None:
        assert w == pytest.approx(ref, rel=1e-12, abs=1e-12)


def test_inflow_is_continuous_across_the_momentum_boundary():
    thrust = 20.0
    vh = math.sqrt(thrust / (2 * RHO * AREA))
    for edge in (2 * vh, -2 * vh):
        lo = inflow.induced_velocity(edge - 1e-9, thrust, RHO, AREA)
        hi = inflow.induced_velocity(edge + 1e-9, thrust, RHO, AREA)
        assert abs(lo - hi) < 1e-3  # square-root behaviour: |dw| ~ sqrt(dV) ~ 1e-4.5
    vds = np.linspace(-3 * vh, 3 * vh, 200001)
    w = np.array([inflow.induced_velocity(v, thrust, RHO, AREA) for v in vds])
    step = vds[1] - vds[0]
    assert np.max(np.abs(np.diff(w))) < 2.0 * math.sqrt(vh * step) + step
    # hover: w = v_h; the extension peaks at sqrt(2) v_h at V_d = sqrt(2) v_h (inflow.py)
    assert inflow.induced_velocity(0.0, thrust, RHO, AREA) == pytest.approx(vh, rel=1e-12)
    assert inflow.induced_velocity(math.sqrt(2) * vh, thrust, RHO, AREA) == pytest.approx(
        math.sqrt(2) * vh, rel=1e-12)


def _state(kinematics):
    p = params("model-5lb", f"model.kinematics={kinematics}")
    s = steady("model-5lb", f"model.kinematics={kinematics}")
    return p, s, lunar_state(s.q, p.body_mass, p.tip_mass)


@pytest.mark.parametrize("kinematics", ["paper", "exact"])
def test_kernel_inflow_is_consistent_with_its_thrust(kinematics):
    # the kernel solves w = w_i(V_d, T(w)); its thrust and in-flow satisfy the formula, with the
    # descent speed along z1 (paper) or along the vertical, the spin axis (exact)
    p, s, (x1, R1, v1, *_) = _state(kinematics)
    _, out, _ = paper.system(p).raw_residual(s.q)
    vd = -(R1.T @ v1)[2] if kinematics == "paper" else -v1[2]
    w = inflow.induced_velocity(vd, out[O.THRUST], p.air_density, math.pi * p.rotor_radius**2)
    assert out[O.INFLOW] == pytest.approx(w, rel=1e-10)
    if kinematics == "exact":  # the thrust is the wing force's vertical part there
        assert out[O.THRUST] == pytest.approx(out[O.WING_F + 2], rel=1e-12)


@pytest.mark.parametrize("kinematics", ["paper", "exact"])
def test_kernel_loads_are_frame_invariant(kinematics):
    # paper kinematics: any rotation of the whole state rotates the loads with it; exact: any
    # rotation about the vertical (the in-flow runs along the vertical)
    p, s, (x1, R1, v1, w1, x2, R2, v2, w2, *_) = _state(kinematics)
    a = aero.evaluate(p, x1, R1, v1, w1, x2, R2, v2, w2)
    Q = euler_zxz(0.7, 0.4, -1.1) if kinematics == "paper" else euler_zxz(0.7, 0.0, 0.0)
    b = aero.evaluate(p, Q @ x1 + 1.0, Q @ R1, Q @ v1, Q @ w1, Q @ x2 + 1.0, Q @ R2, Q @ v2,
                      Q @ w2, wind=np.zeros(3))
    for fa, fb in ((a.body_force, b.body_force), (a.tip_force, b.tip_force),
                   (a.body_moment, b.body_moment), (a.tip_moment, b.tip_moment)):
        np.testing.assert_allclose(Q @ fa, fb, rtol=1e-10, atol=1e-10 * np.abs(fa).max())
    assert b.twist == pytest.approx(a.twist, abs=1e-12)


def _strip_theory_total(p, out, x1, R1, v1, w1, x2, R2):
    """The whole wing's aerodynamic force and moment about the root-chord midpoint (centerbody
    axes), by an independent numpy strip theory with the paper's kinematics and the kernel's
    in-flow: each strip's lift and drag at its chordwise load point on the straight line from
    the root chord's to the tip rod's, and its couple about the span line."""
    table, _ = tables.samara_section(p.section_table)
    n = p.strips
    c, span = p.chord, p.span
    vb, wb = R1.T @ v1, R1.T @ w1
    rt, rrel = R1.T @ (x2 - x1), R1.T @ R2
    d = rrel[:, 2]
    rod_mid = rt + (0.5 - p.tip_cg_fraction) * c * d
    beta = math.atan2(rod_mid[2] - p.root_z, rod_mid[1] - p.root_y)
    normal = np.array([0.0, -math.sin(beta), math.cos(beta)])
    e_span = np.array([0.0, math.cos(beta), math.sin(beta)])
    tau = math.atan2(-(d @ normal), d[0])
    eta = (np.arange(n) + 0.5) * span / n
    s = eta / span
    r = p.root_y + eta
    vt = -vb[0] + wb[2] * r - wb[1] * p.root_z
    vn = vb[1] * math.sin(beta) - vb[2] * math.cos(beta) - out[O.INFLOW] - wb[0] * r
    alpha = eta * tau / span + np.arctan2(vn, vt)
    grid = np.radians(tables.GRID_DEG)
    a = (alpha + math.pi) % (2 * math.pi) - math.pi
    cl, cd, cm = (np.interp(a, grid, table[i]) for i in range(3))
    v = np.hypot(vt, vn)
    qc = 0.5 * p.air_density * v * v * c * (span / n)
    fx = qc * (-cl * vn + cd * vt) / v
    fn = qc * (cl * vt + cd * vn) / v
    forces = fx[:, None] * np.array([1.0, 0.0, 0.0]) + fn[:, None] * normal
    xref = tables.TABLE_MOMENT_REFERENCE
    p_root = np.array([-0.5 * c + xref * c, p.root_y, p.root_z])
    p_tip = rt - p.tip_cg_fraction * c * d + xref * c * d
    points = (1 - s)[:, None] * p_root + s[:, None] * p_tip
    mid = np.array([0.0, p.root_y, p.root_z])
    moment = np.cross(points - mid, forces).sum(0) + (qc * c * cm).sum() * e_span
    return forces.sum(0), moment


@pytest.mark.parametrize("kinematics", ["paper", "exact"])
def test_the_kernel_takes_the_state_as_arrays_or_as_tuples_bit_for_bit(kinematics):
    # the MuJoCo callback passes arrays, the paper's residual tuples (values: no allocation, no
    # reference counting) and its own scratch; the same loads to the last bit, off the steady
    # state too (a crosswind at both bodies, the tip turning against the centerbody)
    p, s, (x1, R1, v1, w1, x2, R2, v2, w2, *_) = _state(kinematics)
    w2 = w2 + np.array([0.3, -0.2, 0.5])
    wind = np.array([1.5, -0.7, 0.4, 1.1, -0.2, 0.3])
    prm, table = aero.pack(p)
    a, b = np.zeros(aero.O_SIZE), np.zeros(aero.O_SIZE)
    aero.aero_loads(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, wind, math.nan, a)
    rows = lambda R: tuple(tuple(float(x) for x in r) for r in R)  # noqa: E731
    vec = lambda v: tuple(float(x) for x in v)  # noqa: E731
    scratch = np.full((aero.SCRATCH_ROWS + 1, p.strips), np.nan)  # not read unless anchored
    aero.aero_loads_into(prm, table, vec(x1), rows(R1), vec(v1), vec(w1), vec(x2), rows(R2),
                         vec(v2), vec(w2), vec(wind), math.nan, b, scratch, False)
    assert np.array_equal(a, b)
    assert np.all(np.isfinite(a)) and np.abs(a[O.F1:O.F1 + 3]).max() > 0.0


@pytest.mark.parametrize("kinematics", ["paper", "exact"])
@pytest.mark.parametrize("change", [1e-9, 1e-5, 1e-2, 0.3])
def test_an_evaluation_anchored_on_an_earlier_ones_strips_gives_the_same_loads(kinematics,
                                                                              change):
    # a residual's memory keeps the kernel's scratch: the strips of its last evaluation anchor
    # the next one's first pass (its flow angles turned by a series, not atan2, where a strip
    # turned little). From an evaluation at a state `change` away (relative, in the velocities
    # and the tip's rates: an FD column to a far jump), the loads equal a fresh evaluation's to
    # round-off; from a zeroed scratch (a new memory), bit for bit.
    p, s, (x1, R1, v1, w1, x2, R2, v2, w2, *_) = _state(kinematics)
    prm, table = aero.pack(p)
    wind = np.zeros(6)
    fresh = np.zeros(aero.O_SIZE)
    aero.aero_loads(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, wind, math.nan, fresh)
    scratch = np.zeros((aero.SCRATCH_ROWS + 1, p.strips))
    zeroed = np.zeros(aero.O_SIZE)
    aero.aero_loads_into(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, wind, math.nan, zeroed,
                         scratch, True)
    assert np.array_equal(zeroed, fresh)
    earlier = np.zeros(aero.O_SIZE)  # only its strips, left in the scratch, are wanted
    f = 1.0 + change
    aero.aero_loads_into(prm, table, x1, R1, v1 * f, w1 * f, x2, R2, v2 * f,
                         w2 * f + change * np.array([1.0, -2.0, 0.5]), wind, math.nan, earlier,
                         scratch, True)
    anchored = np.zeros(aero.O_SIZE)
    aero.aero_loads_into(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, wind, math.nan, anchored,
                         scratch, True)
    loads = slice(O.F1, O.M2 + 3)
    scale = np.abs(fresh[loads]).max()
    np.testing.assert_allclose(anchored[loads], fresh[loads], rtol=0, atol=1e-13 * scale)
    assert anchored[O.INFLOW] == pytest.approx(fresh[O.INFLOW], rel=1e-12)


def test_the_two_bodies_receive_the_whole_strip_theory_load():
    # the load sharing and the tip couple moved to the root keep the wing's total force and
    # moment: the kernel's loads on both bodies, about the root midpoint, equal an independent
    # strip theory's (and the tip gets no moment about its own rod axis)
    p, s, (x1, R1, v1, w1, x2, R2, v2, w2, *_) = _state("paper")
    out = np.zeros(aero.O_SIZE)
    prm, table = aero.pack(p)
    aero.aero_loads(prm, table, x1, R1, v1, w1, x2, R2, v2, w2, np.zeros(6), math.nan, out)
    F1 = R1.T @ (out[O.F1:O.F1 + 3] - out[O.BODY_F:O.BODY_F + 3])
    F2, M1, M2 = R1.T @ out[O.F2:O.F2 + 3], R1.T @ out[O.M1:O.M1 + 3], R1.T @ out[O.M2:O.M2 + 3]
    rt = R1.T @ (x2 - x1)
    mid = np.array([0.0, p.root_y, p.root_z])
    total_f = F1 + F2
    total_m = M1 + np.cross(-mid, F1) + M2 + np.cross(rt - mid, F2)
    ref_f, ref_m = _strip_theory_total(p, out, x1, R1, v1, w1, x2, R2)
    scale = np.abs(ref_f).max()
    np.testing.assert_allclose(total_f, ref_f, rtol=1e-10, atol=1e-12 * scale)
    np.testing.assert_allclose(total_m, ref_m, rtol=1e-9, atol=1e-11 * scale * p.span)
    d = (R1.T @ R2)[:, 2]
    assert abs(M2 @ d) <= 1e-12 * np.abs(M2).max()


def test_a_pass_again_at_a_nearby_inflow_turns_the_flow_angles_as_atan2_gives_them():
    # the kernel's repeated thrust passes (the in-flow's Newton, the loads' pass) turn each
    # strip's flow angle by a series instead of calling atan2: the same angles, coefficients,
    # thrust and slope to round-off, with atan2 kept where a strip's velocity turns far or runs
    # backwards (Vt <= 0)
    rng = np.random.default_rng(7)
    table, _ = tables.samara_section("tn3361")
    n = 24
    base = np.zeros((aero.SCRATCH_ROWS, n))
    base[aero._VT0] = rng.uniform(-5.0, 40.0, n)  # some strips with Vt < 0
    base[aero._VN0] = rng.uniform(-10.0, 10.0, n)
    base[aero._ALPHA0] = rng.uniform(-0.3, 0.3, n)
    args = (0.1, 0.95, 0.02, 0.9, table, 0.03)
    for w_old, w_new in ((2.0, 2.0 + 1e-7), (2.0, 2.003), (2.0, 2.4), (0.0, 30.0)):
        again = base.copy()
        aero._thrust_pass(w_old, again, *args, False, True)
        t_again = aero._thrust_pass(w_new, again, *args, True, True)
        fresh = base.copy()
        t_fresh = aero._thrust_pass(w_new, fresh, *args, False, True)
        for row in (aero._VT, aero._VN, aero._V, aero._ALPHA, aero._CL, aero._CD, aero._CM):
            np.testing.assert_allclose(again[row], fresh[row], rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(t_again, t_fresh, rtol=1e-13)
        # without the slope (the bracketing and the loads' passes): the same thrust and strips
        bare = base.copy()
        assert aero._thrust_pass(w_new, bare, *args, False, False) == (t_fresh[0], 0.0)
        assert np.array_equal(bare, fresh)
