"""Tests of the MuJoCo model builder (samara_mj.mj.model): parameters, conventions, conservation laws,
cord stiffness and the saved MJCF (the model files and their scenes)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import pytest

from samara_mj.core import geometry
from samara_mj.core.config import load_params
from samara_mj.core.params import Params
from samara_mj.mj import model as M
from samara_mj.mj import state as MS

from .conftest import steady

LBM = 0.45359237  # kg
IN = 0.0254  # m
LBF = 4.4482216152605  # N
FT = 0.3048  # m
REPO = Path(__file__).resolve().parents[1]


def params_5lb(**changes) -> Params:
    """model-5lb (Table 1, 7.5 in span, 2.3 % tip mass), built by hand so that these tests do not
    depend on the configuration loader."""
    c = 4.0 * IN
    m2 = 0.1065 * LBM
    p = Params(
        name="model-5lb",
        body_mass=4.63 * LBM,
        body_diameter=5.0 * IN,
        body_height=4.32 * IN,
        body_inertia_xy=15.5 * LBM * IN**2,
        body_inertia_z=18.3 * LBM * IN**2,
        span=7.5 * IN,
        chord=c,
        tip_mass=m2,
        tip_cg_fraction=0.25,
        root_y=2.5 * IN,
        root_z=2.16 * IN,
        tip_inertia_transverse=m2 * c**2 / 12.0,
        tip_inertia_axial=m2 * (c / 10.0) ** 2 / 2.0,
        cord_stiffness=1e4 * LBF / FT,
        strips=24,
        cord_damping_ratio=0.0,  # the elastic cords: conservation and natural frequencies
    )
    return p.with_(**changes)


def rel(a, b) -> float:
    """|a - b| / |b| (norms for arrays)."""
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(np.asarray(b)))


def place(m, d, p, *, R=np.eye(3), tip_offset=np.zeros(3), v=np.zeros(3), w_body=np.zeros(3)):
    """Centerbody at the origin with orientation R (3, 3), linear velocity v (world) and angular
    velocity w_body (body axes); tip at the unloaded pose moved by tip_offset (centerbody axes, m),
    moving rigidly with the centerbody. Calls mj_forward."""
    tp, tr = geometry.unloaded_tip_pose(p)
    tp = R @ (tp + tip_offset)
    Rt = R @ tr
    w = R @ np.asarray(w_body, float)
    MS.set_state(
        m, d,
        body_pos=np.zeros(3), body_quat=M.quat_from_matrix(R),
        body_linvel_world=v, body_angvel_body=w_body,
        tip_pos=tp, tip_quat=M.quat_from_matrix(Rt),
        tip_linvel_world=np.asarray(v, float) + np.cross(w, tp), tip_angvel_body=Rt.T @ w,
    )
    mujoco.mj_forward(m, d)


def spinning_state(m, d, p, *, stretch_factor=1.5):
    """A tilted pair spinning at 10 Hz about z1 with a 2.2 rad/s wobble, the tip pushed out along
    y1 by stretch_factor times the quasi-static centrifugal stretch (so the cords vibrate)."""
    omega = 2.0 * np.pi * 10.0
    tp, _ = geometry.unloaded_tip_pose(p)
    mu = p.body_mass * p.tip_mass / p.total_mass
    S, c = p.span, p.chord
    k_span = 2.0 * p.cord_stiffness * (1.0 + S**2 / (S**2 + c**2))
    s_eq = mu * omega**2 * np.linalg.norm(tp) / k_span
    place(
        m, d, p,
        R=geometry.euler_zxz(0.3, 0.4, 0.1),
        tip_offset=np.array([0.0, stretch_factor * s_eq, 0.0]),
        v=np.array([0.3, -0.2, 0.1]),
        w_body=np.array([1.0, -2.0, omega]),
    )


def mech_energy(m, d) -> float:
    """Kinetic + cord spring energy, J (needs positions computed)."""
    return MS.kinetic_energy(m, d) + MS.cord_energy(m, d)


# --------------------------------------------------------------------------- parameters


def test_mass_and_inertia_exact():
    p = params_5lb()
    m = M.build_model(p)
    cb, tip = MS.body_ids(m)
    # exact: the builder sets mass and inertia explicitly (rel 1e-12)
    assert m.body_mass[cb] == pytest.approx(p.body_mass, rel=1e-12)
    assert m.body_mass[tip] == pytest.approx(p.tip_mass, rel=1e-12)
    np.testing.assert_allclose(m.body_inertia[cb], [p.body_inertia_xy, p.body_inertia_xy, p.body_inertia_z], rtol=1e-12)
    np.testing.assert_allclose(
        m.body_inertia[tip], [p.tip_inertia_transverse, p.tip_inertia_transverse, p.tip_inertia_axial], rtol=1e-12
    )
    # body frames at the c.m., principal axes = body axes (abs 0: set, not computed)
    np.testing.assert_array_equal(m.body_ipos[[cb, tip]], 0.0)
    np.testing.assert_array_equal(m.body_iquat[[cb, tip]], [[1, 0, 0, 0], [1, 0, 0, 0]])
    # geoms visual only: no collisions (exact)
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT


def test_options():
    p = params_5lb()
    m = M.build_model(p)
    np.testing.assert_array_equal(m.opt.gravity, [0.0, 0.0, -p.gravity])  # exact copy
    assert m.opt.timestep == 1e-4 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.density == 0.0 and m.opt.viscosity == 0.0
    m2 = M.build_model(p, timestep=2e-4, integrator="Euler")
    assert m2.opt.timestep == 2e-4 and m2.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    with pytest.raises(ValueError):
        M.build_spec(p, integrator="leapfrog")
    with pytest.raises(ValueError):
        M.build_spec(p, cords=("leading_edge", "nonsense"))


def test_tendons_match_geometry():
    p = params_5lb()
    m = M.build_model(p)
    ids = MS.tendon_ids(m)
    assert MS.cord_names(m) == geometry.CORD_NAMES and len(ids) == 4
    L0 = geometry.cord_rest_lengths(p)
    # exact copies (rel 1e-12)
    np.testing.assert_allclose(m.tendon_lengthspring[ids, 1], L0, rtol=1e-12)
    np.testing.assert_array_equal(m.tendon_lengthspring[ids, 0], 0.0)
    np.testing.assert_allclose(m.tendon_stiffness[ids], p.cord_stiffness, rtol=1e-12)
    np.testing.assert_array_equal(m.tendon_damping[ids], 0.0)
    assert not np.any(m.tendon_limited[ids])
    # each tendon joins the root and tip sites of geometry.CORDS
    site = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)
    for t, (name, i_root, i_tip) in zip(ids, geometry.CORDS):
        adr = m.tendon_adr[t]
        assert m.tendon_num[t] == 2
        assert list(m.wrap_objid[adr : adr + 2]) == [site(M.ROOT_SITE_NAMES[i_root]), site(M.TIP_SITE_NAMES[i_tip])]
    # site positions in the body frames (rel 1e-12)
    cb, tip = MS.body_ids(m)
    np.testing.assert_allclose(m.site_pos[[site(n) for n in M.ROOT_SITE_NAMES]], geometry.root_sites(p), rtol=1e-12)
    np.testing.assert_allclose(m.site_pos[[site(n) for n in M.TIP_SITE_NAMES]], geometry.tip_sites(p), rtol=1e-12)
    assert all(m.site_bodyid[site(n)] == cb for n in M.ROOT_SITE_NAMES)
    assert all(m.site_bodyid[site(n)] == tip for n in M.TIP_SITE_NAMES)


def test_unloaded_pose_zero_force():
    p = params_5lb()
    m = M.build_model(p)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # default qpos: centerbody upright at the origin, tip unloaded
    # lengths equal the rest lengths to round-off (abs 1e-14 m)
    np.testing.assert_allclose(d.ten_length[MS.tendon_ids(m)], geometry.cord_rest_lengths(p), rtol=0, atol=1e-14)
    # round-off stretch of 1e-14 m gives < 1e-9 N
    np.testing.assert_allclose(MS.cord_tensions(m, d), 0.0, atol=1e-9)
    np.testing.assert_allclose(d.qfrc_passive, 0.0, atol=1e-9)


def test_cords_subset():
    p = params_5lb()
    m = M.build_model(p, cords=("trailing_edge", "leading_edge"))
    assert MS.cord_names(m) == ("leading_edge", "trailing_edge") and m.ntendon == 2


# --------------------------------------------------------------------------- conventions


def test_free_joint_state_convention():
    """qvel of a free joint = (linear velocity of the body origin, world axes; angular velocity,
    body axes), checked against mj_objectVelocity; set_state/get_state round trip."""
    p = params_5lb()
    m = M.build_model(p)
    d = mujoco.MjData(m)
    R = geometry.euler_zxz(0.3, 0.4, 0.1)
    Rt = geometry.euler_zxz(-0.7, 1.1, 0.5)
    st = dict(
        body_pos=np.array([0.1, -0.2, 0.3]), body_quat=M.quat_from_matrix(R),
        body_linvel_world=np.array([1.0, 2.0, 3.0]), body_angvel_body=np.array([0.1, 0.2, 0.3]),
        tip_pos=np.array([0.0, 0.3, 0.1]), tip_quat=M.quat_from_matrix(Rt),
        tip_linvel_world=np.array([-1.0, 0.5, 0.0]), tip_angvel_body=np.array([4.0, -5.0, 6.0]),
    )
    MS.set_state(m, d, **st)
    mujoco.mj_forward(m, d)
    got = MS.get_state(m, d)
    for k, v in st.items():
        np.testing.assert_allclose(got[k], v, rtol=0, atol=1e-15)  # stored as given (abs 1e-15)
    for b, Rb, vk, wk in zip(MS.body_ids(m), (R, Rt), ("body_linvel_world", "tip_linvel_world"),
                             ("body_angvel_body", "tip_angvel_body")):
        np.testing.assert_allclose(d.xmat[b].reshape(3, 3), Rb, atol=1e-15)  # quaternion round trip
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)  # world axes: (ang, lin)
        np.testing.assert_allclose(vel[3:], st[vk], atol=1e-14)
        np.testing.assert_allclose(vel[:3], Rb @ st[wk], atol=1e-14)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 1)  # body axes
        np.testing.assert_allclose(vel[:3], st[wk], atol=1e-14)
    # quaternion helpers invert each other (abs 1e-15)
    np.testing.assert_allclose(M.matrix_from_quat(M.quat_from_matrix(R)), R, atol=1e-15)


def test_energy_helpers_match_mujoco():
    p = params_5lb()
    m = M.build_model(p)
    m.opt.gravity[:] = 0.0
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = mujoco.MjData(m)
    spinning_state(m, d, p)
    assert MS.cord_energy(m, d) > 0.0
    # MuJoCo's own energy (potential = tendon springs with dead band here; kinetic), rel 1e-12
    assert MS.cord_energy(m, d) == pytest.approx(d.energy[0], rel=1e-12)
    assert MS.kinetic_energy(m, d) == pytest.approx(d.energy[1], rel=1e-12)


# --------------------------------------------------------------------------- dynamics


@pytest.mark.parametrize("tip_offset", [np.zeros(3), np.array([0.0, 3e-4, 1e-4])])
def test_free_fall_of_the_system_cm(tip_offset):
    """No aerodynamics: the system c.m. falls at g, cords at rest or stretched (internal forces)."""
    p = params_5lb()
    m = M.build_model(p)
    d = mujoco.MjData(m)
    place(m, d, p, R=geometry.euler_zxz(0.2, 0.5, -0.3), tip_offset=tip_offset, v=np.array([0.5, 0.0, -1.0]))
    cb, tip = MS.body_ids(m)
    a = [d.qacc[m.jnt_dofadr[m.body_jntadr[b]] :][:3] for b in (cb, tip)]
    a_cm = (p.body_mass * a[0] + p.tip_mass * a[1]) / p.total_mass
    # rel 1e-9 of g
    np.testing.assert_allclose(a_cm, [0.0, 0.0, -p.gravity], rtol=0, atol=1e-9 * p.gravity)
    if np.any(tip_offset):
        assert MS.cord_tensions(m, d).max() > 10.0  # the stretched case really pulls


def test_slack_cords_pull_nothing():
    p = params_5lb()
    m = M.build_model(p)
    d = mujoco.MjData(m)
    # tip 0.3 chord closer to the root than unloaded, pitched: every cord shorter than its rest length
    place(m, d, p, tip_offset=np.array([0.01, -0.3 * p.chord, 0.005]), v=np.array([1.0, -2.0, 0.5]))
    L0 = geometry.cord_rest_lengths(p)
    assert np.all(d.ten_length[MS.tendon_ids(m)] < L0)
    np.testing.assert_array_equal(MS.cord_tensions(m, d), 0.0)  # exact zero in the dead band
    np.testing.assert_array_equal(d.qfrc_passive, 0.0)
    expect = np.zeros(m.nv)
    expect[2] = expect[8] = -p.gravity  # pure gravity on both free joints (no rotation)
    np.testing.assert_allclose(d.qacc, expect, rtol=0, atol=1e-12)  # abs 1e-12 m/s^2


def _run_conservation(p, dt, t_end=0.2):
    m = M.build_model(p, timestep=dt)
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    spinning_state(m, d, p)
    p0, h0 = MS.momenta(m, d)
    e0 = mech_energy(m, d)
    e_err = 0.0
    for i in range(int(round(t_end / dt))):
        mujoco.mj_step(m, d)
        if i % 10 == 9:
            mujoco.mj_fwdPosition(m, d)
            e_err = max(e_err, abs(mech_energy(m, d) - e0) / e0)
    p1, h1 = MS.momenta(m, d)
    return rel(p1, p0), rel(h1, h0), e_err


def test_conservation_spinning_stretched_pair():
    """Gravity off, no aerodynamics: a tilted, wobbling pair spinning at 10 Hz with vibrating
    cords (some go slack and taut again during the run). Measured (RK4, 0.2 s, relative):

    ======  ======  ======  ======
    dt, s   dp      dh      dE
    ======  ======  ======  ======
    1e-4    4e-15   8.8e-9  2.9e-5
    5e-5    1e-15   7.3e-10 1.2e-6
    2.5e-5  3e-15   4.8e-11 3.3e-7
    ======  ======  ======  ======

    dh falls as h^4. dE falls faster than h^4 from 1e-4 to 5e-5 (RK4's amplitude error of the
    ~1 kHz cord mode, ~(omega h)^6) and then slower: each slack-to-taut crossing of L0, where the
    cord force has a kink, costs RK4 an O(h^2) local error.
    """
    p = params_5lb()
    dp1, dh1, de1 = _run_conservation(p, 1e-4)
    dp2, dh2, de2 = _run_conservation(p, 5e-5)
    dp3, dh3, de3 = _run_conservation(p, 2.5e-5)
    # linear momentum: a linear invariant, kept by any Runge-Kutta step to round-off (rel 1e-12)
    assert max(dp1, dp2, dp3) < 1e-12
    # angular momentum, rel: 3e-8 at the default dt 1e-4, 3e-9 at 5e-5, 1e-9 at 2.5e-5;
    # at least 8x smaller each time dt is halved (4th order: 16x)
    assert dh1 < 3e-8
    assert dh2 < 3e-9
    assert dh3 < 1e-9
    assert dh2 < dh1 / 8.0 and dh3 < dh2 / 8.0
    # mechanical energy, rel: 1e-4 at dt 1e-4, at least 8x smaller at 5e-5, and still smaller
    # at 2.5e-5 (see the docstring for why not 8x there)
    assert de1 < 1e-4
    assert de2 < de1 / 8.0
    assert de3 < de2


def _two_mass_oscillator(p, cords, k_eff, omega, *, periods, timestep=None):
    """The two bodies pre-tensioned apart along y1 by equal and opposite forces k_eff u_eq
    (u_eq = 1e-4 m) and released 0.5 u_eq beyond it, gravity off, stepped for `periods` periods
    of `omega` (rad/s): (model, data, t (n+1,) s, x (n+1,) the tip's y1 offset from the loaded
    rest, m)."""
    m = M.build_model(p, cords=cords, **({} if timestep is None else {"timestep": timestep}))
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    u_eq = 1e-4  # m
    force = k_eff * u_eq
    place(m, d, p, tip_offset=np.array([0.0, 1.5 * u_eq, 0.0]))  # amplitude 0.5 u_eq about u_eq
    cb, tip = MS.body_ids(m)
    d.xfrc_applied[cb, 1] = -force
    d.xfrc_applied[tip, 1] = force
    y0 = geometry.unloaded_tip_pose(p)[0][1] + u_eq
    n = int(round(periods * 2 * np.pi / omega / m.opt.timestep))
    x = np.empty(n + 1)
    x[0] = d.xpos[tip, 1] - d.xpos[cb, 1] - y0
    for i in range(n):
        mujoco.mj_step(m, d)
        x[i + 1] = d.xpos[tip, 1] - d.xpos[cb, 1] - y0
    return m, d, np.arange(n + 1) * m.opt.timestep, x


@pytest.mark.parametrize("cords", [("leading_edge", "trailing_edge"), None])
def test_cord_frequency_two_mass_oscillator(cords):
    """1-D two-mass oscillator along the span.

    A symmetric variant (tip c.g. at mid-chord, root chord through the centerbody c.m.: root_z = 0)
    keeps the cord resultant through both c.m.s, so stretching along y1 excites no rotation.
    Equal and opposite forces F along y1 on the two c.m.s (xfrc_applied) pre-tension the cords so
    that they stay taut during the oscillation (a tension-only cord would go slack at the first
    half-swing otherwise). Along y1 the LE and TE cords give k each, each diagonal k cos^2(a) with
    cos(a) = S / sqrt(S^2 + c^2) (its stretch is u cos a, its pull along y1 cos a times that).
    """
    p = params_5lb(tip_cg_fraction=0.5, root_z=0.0)
    k, S, c = p.cord_stiffness, p.span, p.chord
    k_eff = 2.0 * k if cords is not None else 2.0 * k * (1.0 + S**2 / (S**2 + c**2))
    mu = p.body_mass * p.tip_mass / p.total_mass
    omega = np.sqrt(k_eff / mu)
    m, d, t, x = _two_mass_oscillator(p, cords, k_eff, omega, periods=12)  # RK4, dt = 1e-4
    assert np.all(MS.cord_tensions(m, d) > 0.0)
    i = np.nonzero((x[:-1] > 0) != (x[1:] > 0))[0]
    tz = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])  # linear interpolation
    period = 2.0 * (tz[-1] - tz[0]) / (len(tz) - 1)
    omega_sim = 2.0 * np.pi / period
    assert len(tz) >= 20
    # within 1e-3 (measured 3e-5; RK4's own frequency error is ~(omega dt)^4 / 120 = 1e-4)
    assert omega_sim == pytest.approx(omega, rel=1e-3)
    # no rotation excited (the test's premise): angular velocities stay at round-off (1e-9 rad/s)
    assert np.abs(d.qvel[[3, 4, 5, 9, 10, 11]]).max() < 1e-9


def test_the_cords_damping_decays_the_two_mass_oscillator_at_its_rate():
    """The same 1-D oscillator on the LE and TE cords, with each cord's damping
    c = 2 zeta sqrt(k m2): the relative motion x of the reduced mass mu = m1 m2 / (m1 + m2) on
    2k and 2c decays as exp(-c t / mu) (the rate c_eff / (2 mu) with c_eff = 2c)."""
    zeta = 0.02
    p = params_5lb(tip_cg_fraction=0.5, root_z=0.0, cord_damping_ratio=zeta)
    k = p.cord_stiffness
    c = 2.0 * zeta * np.sqrt(k * p.tip_mass)
    assert p.cord_damping == pytest.approx(c, rel=1e-15)
    mu = p.body_mass * p.tip_mass / p.total_mass
    omega = np.sqrt(2.0 * k / mu)
    _, _, t, x = _two_mass_oscillator(p, ("leading_edge", "trailing_edge"), 2.0 * k, omega,
                                      periods=6, timestep=2.5e-5)
    n = len(x) - 1
    peaks = [i for i in range(1, n) if x[i] > x[i - 1] and x[i] >= x[i + 1] and x[i] > 0]
    rate = -np.polyfit(t[peaks], np.log(x[peaks]), 1)[0]
    # within 2 % (the peaks sit a step apart from the true maxima; RK4's own damping at
    # omega dt = 0.2 is 1e-6 of it)
    assert len(peaks) >= 5 and rate == pytest.approx(c / mu, rel=0.02)
    # (a lunar rotation stretches no cord at any rate, so it feels none of the damping:
    # tests/test_stability.py checks its rates vanish there with the default damping on)


def test_steps_without_warnings():
    p = params_5lb()
    m = M.build_model(p)
    d = mujoco.MjData(m)
    spinning_state(m, d, p)
    for _ in range(1000):
        mujoco.mj_step(m, d)
    assert all(w.number == 0 for w in d.warning)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))


# --------------------------------------------------------------------------- saved MJCF


def mjcf_generator():
    """mjcf/generate.py, the writer of mjcf/ (the models and their scenes), as a module."""
    spec = importlib.util.spec_from_file_location("mjcf_generate", REPO / "mjcf" / "generate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_saved_mjcf_is_current():
    G = mjcf_generator()
    for name in M.MJCF_BUILTINS:
        path = REPO / "mjcf" / f"{name}.xml"
        assert path.exists(), f"{path} missing: run python -m samara_mj.mj.model"
        p = load_params(name)
        assert path.read_text() == M.mjcf_xml(p), f"{path} is stale: run python -m samara_mj.mj.model"
        mf = mujoco.MjModel.from_xml_path(str(path))
        mb = M.build_model(p)
        assert (mf.nbody, mf.ntendon, mf.nsite, mf.nq) == (mb.nbody, mb.ntendon, mb.nsite, mb.nq)
        # MuJoCo's XML writer prints 6 significant digits: rel 1e-5
        np.testing.assert_allclose(mf.body_mass, mb.body_mass, rtol=1e-5)
        np.testing.assert_allclose(mf.body_inertia, mb.body_inertia, rtol=1e-5)
        np.testing.assert_allclose(mf.tendon_stiffness, mb.tendon_stiffness, rtol=1e-5)
        np.testing.assert_allclose(mf.tendon_lengthspring, mb.tendon_lengthspring, rtol=1e-5)
        # the scene: the text as the generator writes it around the keyframe the file holds ...
        scene = REPO / "mjcf" / M.scene_file(name)
        assert scene.exists(), f"{scene} missing: run python mjcf/generate.py"
        ms = mujoco.MjModel.from_xml_path(str(scene))
        key_qpos, key_qvel = ms.key_qpos[0].copy(), ms.key_qvel[0].copy()
        assert scene.read_text() == M.scene_xml(p, key_qpos, key_qvel, note=G.note(p)), \
            f"{scene} is stale: run python mjcf/generate.py"
        # ... and that keyframe is the state of today's steady solution; its last digits move
        # with the rounding (a warm solve from a start 1e-7 away lands within 1e-11 in qpos, m
        # and quaternion, and 5e-9 in qvel, m/s and rad/s), hence 10x that, not bit equality
        qpos, qvel = G.lunar_keyframe(p, steady(name, method=G.METHOD).q)
        np.testing.assert_allclose(key_qpos, qpos, rtol=0, atol=1e-10,
                                   err_msg=f"{scene} is stale: run python mjcf/generate.py")
        np.testing.assert_allclose(key_qvel, qvel, rtol=0, atol=5e-8,
                                   err_msg=f"{scene} is stale: run python mjcf/generate.py")
