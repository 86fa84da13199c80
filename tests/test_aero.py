"""Section tables, the in-flow, and the aerodynamic kernel."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from samara_mj import aero, inflow, tables

DEG = math.pi / 180.0


def coeff(alpha_deg, name="tn3361"):
    table, _ = tables.samara_section(name)
    return aero.section_coefficients(alpha_deg * DEG, np.ascontiguousarray(table))


def test_samara_section_is_the_table_shifted_180_deg():
    # TN 3361 table (samara_mj/data/naca0012_critzos_tn3361_re1.8e6.csv): at -175 deg
    # cl 0.5037, cd 0.0311, cm 0.2147; at +180 deg cl 0, cd 0.0192, cm -0.0405.
    cl, cd, cm = coeff(5.0)
    assert (cl, cd, cm) == pytest.approx((0.5037, 0.0311, 0.2147), abs=1e-12)
    cl, cd, cm = coeff(0.0)
    assert (cl, cd, cm) == pytest.approx((0.0, 0.0192, -0.0405), abs=1e-12)
    # -5 deg samara = +175 deg NACA: cl -0.5395, cd 0.0650 (same file)
    cl, cd, _ = coeff(-5.0)
    assert (cl, cd) == pytest.approx((-0.5395, 0.0650), abs=1e-12)


def test_section_interpolation_is_linear_between_knots_and_periodic():
    # samara 7.5 deg = NACA -172.5 deg, halfway between the -175 and -170 knots
    cl, _, _ = coeff(7.5)
    assert cl == pytest.approx(0.5 * (0.5037 + 0.7293), abs=1e-12)
    for a in (-179.3, -90.0, 33.3, 179.9):
        assert coeff(a) == pytest.approx(coeff(a + 360.0), abs=1e-12)  # wrapped
    # continuity across the +-180 deg seam (samara 180 = NACA 0)
    assert coeff(179.999) == pytest.approx(coeff(-179.999), abs=1e-3)


def test_centre_of_pressure_from_the_moment_coefficient_is_where_a_reversed_section_puts_it():
    # DESIGN section 1: near 27-32 % chord from the samara leading edge at small angles and near
    # mid-chord at 90 deg; x_cp = 0.75 - cm / cn with cn the normal-force coefficient.
    def xcp(a):
        cl, cd, cm = coeff(a)
        cn = cl * math.cos(a * DEG) + cd * math.sin(a * DEG)
        return tables.TABLE_MOMENT_REFERENCE - cm / cn

    assert 0.26 <= xcp(5.0) <= 0.33
    assert 0.26 <= xcp(10.0) <= 0.33
    assert 0.44 <= xcp(90.0) <= 0.52


def test_sheldahl_table_is_mirrored_for_negative_angles():
    # SAND80-2114 table starts at -22 deg: cl(-a) = -cl(a), cd(-a) = cd(a) below that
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
    # a dense grid: no jumps larger than the square-root modulus of continuity allows
    vds = np.linspace(-3 * vh, 3 * vh, 200001)
    w = np.array([inflow.induced_velocity(v, thrust, RHO, AREA) for v in vds])
    step = vds[1] - vds[0]
    assert np.max(np.abs(np.diff(w))) < 2.0 * math.sqrt(vh * step) + step
    # hover: w = v_h; the extension peaks at sqrt(2) v_h at V_d = sqrt(2) v_h (inflow.py)
    assert inflow.induced_velocity(0.0, thrust, RHO, AREA) == pytest.approx(vh, rel=1e-12)
    assert inflow.induced_velocity(math.sqrt(2) * vh, thrust, RHO, AREA) == pytest.approx(
        math.sqrt(2) * vh, rel=1e-12)


def test_kernel_inflow_is_consistent_with_its_thrust(s5, p5):
    # the kernel solves w = w_i(V_d, T(w)); its reported thrust and in-flow satisfy the formula
    from samara_mj.steady import equations

    system = equations.build(p5)
    _, out, _ = system.raw_residual(s5.q)
    from samara_mj.steady.lunar import lunar_state

    x1, R1, v1, *_ = lunar_state(s5.q, p5.body_mass, p5.tip_mass)
    w0 = (R1.T @ v1)[2]
    w = inflow.induced_velocity(-w0, out[aero.O_THRUST], p5.air_density, math.pi * p5.rotor_radius**2)
    assert out[aero.O_INFLOW] == pytest.approx(w, rel=1e-10)


def test_kernel_loads_are_frame_invariant(s5, p5):
    # rotating the whole state about the vertical (and any axis) rotates the loads with it
    from samara_mj.geometry import euler_zxz
    from samara_mj.steady.lunar import lunar_state

    x1, R1, v1, w1, x2, R2, v2, w2, *_ = lunar_state(s5.q, p5.body_mass, p5.tip_mass)
    a = aero.evaluate(p5, x1, R1, v1, w1, x2, R2, v2, w2)
    Q = euler_zxz(0.7, 0.4, -1.1)
    b = aero.evaluate(p5, Q @ x1 + 1.0, Q @ R1, Q @ v1, Q @ w1, Q @ x2 + 1.0, Q @ R2, Q @ v2,
                      Q @ w2, wind=np.zeros(3))
    for fa, fb in ((a.body_force, b.body_force), (a.tip_force, b.tip_force),
                   (a.body_moment, b.body_moment), (a.tip_moment, b.tip_moment)):
        np.testing.assert_allclose(Q @ fa, fb, rtol=1e-10, atol=1e-10 * np.abs(fa).max())
    assert b.twist == pytest.approx(a.twist, abs=1e-12)
