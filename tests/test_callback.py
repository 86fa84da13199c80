"""MuJoCo against our own equations: the same state gives the same cord and aerodynamic forces."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from samara_mj.core import aero, cords
from samara_mj.core.lunar import lunar_state
from samara_mj.mj import callback, structs
from samara_mj.mj import model as mjmodel
from samara_mj.mj.state import cord_tensions, set_lunar_state
from samara_mj.mj.userdata import N_USERDATA, U
from samara_mj.steady.mujoco_newton import MujocoSystem

from .conftest import params, steady


def _state(p, q):
    x1, R1, v1, w1, x2, R2, v2, w2, *_ = lunar_state(q, p.body_mass, p.tip_mass)
    return x1, R1, v1, w1, x2, R2, v2, w2


def _perturbed(s):
    # an arbitrary state near the steady one: not an equilibrium, every load non-trivial
    q = s.q.copy()
    q[0:3] *= 1.03
    q[3] *= 0.95
    q[4:7] += np.array([1e-3, 2e-3, -1.5e-3])
    q[7:9] += (0.02, -0.03)
    return q


def test_mujoco_tendons_pull_like_the_paper_cords(p5, s5):
    q = _perturbed(s5)
    system = MujocoSystem(p5)
    system.forward(q, aero_scale=0.0)
    mj_t = cord_tensions(system.model, system.data)
    x1, R1, _, _, x2, R2, _, _ = _state(p5, q)
    roots, tips, rest = cords.pack(p5)
    out, ten = np.zeros(12), np.zeros(4)
    cords.cord_loads(roots, tips, rest, p5.cord_stiffness, x1, R1, x2, R2, out, ten)
    assert np.all(ten > 0)
    np.testing.assert_allclose(mj_t, ten, rtol=1e-9)  # same state, same cords: 1e-9 relative


def test_callback_generalized_forces_equal_the_aerodynamic_loads(p5, s5):
    q = _perturbed(s5)
    system = MujocoSystem(p5)
    d = system.data
    system.forward(q, aero_scale=0.0)
    base = d.qfrc_passive.copy()
    system.forward(q, aero_scale=1.0)
    qfrc = d.qfrc_passive - base
    x1, R1, v1, w1, x2, R2, v2, w2 = _state(p5, q)
    ref = aero.evaluate(p5, x1, R1, v1, w1, x2, R2, v2, w2)
    expected = np.concatenate([ref.body_force, R1.T @ ref.body_moment, ref.tip_force, R2.T @ ref.tip_moment])
    scale = np.abs(expected).max()
    # 1e-9 relative: the in-flow root is solved to 1e-13 from either start
    np.testing.assert_allclose(qfrc, expected, rtol=0, atol=1e-9 * scale)


def test_mujoco_residual_is_zero_at_the_paper_solution(p5, s5):
    # MuJoCo's rigid-body dynamics, tendons and callback against our Newton-Euler equations
    system = MujocoSystem(p5)
    assert np.max(np.abs(system.residual(s5.q))) < 1e-9


@pytest.mark.parametrize("room", ["none", "enough"])
def test_callback_leaves_other_models_alone_and_is_restored(room):
    # a model without our userdata, and one with room for it but without the marker: the
    # callback runs (it is installed) and leaves both untouched
    size = f"<size nuserdata='{N_USERDATA}'/>" if room == "enough" else ""
    other = mujoco.MjModel.from_xml_string(
        f"<mujoco>{size}<option gravity='0 0 -9.81'/><worldbody><body><freejoint/>"
        "<geom size='.1'/></body></worldbody></mujoco>")
    od = mujoco.MjData(other)
    if room == "enough":
        od.userdata[:] = 1.0  # anything but the marker
    before = mujoco.get_mjcb_passive()
    with callback.installed():
        assert mujoco.get_mjcb_passive() is not None and mujoco.get_mjcb_passive() is not before
        mujoco.mj_forward(other, od)
        assert np.all(od.qfrc_passive == 0.0)  # untouched
        if room == "enough":
            assert np.all(od.userdata == 1.0)
    assert mujoco.get_mjcb_passive() is before


def test_callback_finds_the_data_fields_where_mujoco_puts_them():
    # the struct offsets come from mujoco.introspect and are checked on a live model
    off = structs.checked_offsets()
    assert off["data.qpos"] < off["data.qvel"] and off["model.nuserdata"] > 0
    m = mjmodel.build_model(params("model-5lb"))
    assert m.nuserdata == N_USERDATA and U.MAGIC == 0


def test_two_simulations_in_one_process_keep_their_own_aerodynamics(p5):
    pa = p5
    pb = params("model-8lb")  # its steady state is unstable, but a steady state all the same
    sa, sb = MujocoSystem(pa), MujocoSystem(pb)
    qa, qb = steady("model-5lb").q, steady("model-8lb").q
    ra = sa.residual(qa)
    rb = sb.residual(qb)
    # interleaved evaluations give each its own answer
    assert np.max(np.abs(sa.residual(qa) - ra)) == 0.0
    assert np.max(np.abs(sb.residual(qb) - rb)) == 0.0
    assert np.max(np.abs(ra)) < 1e-9 and np.max(np.abs(rb)) < 1e-9


def test_held_aerodynamics_equal_the_staged_ones_in_steady_rotation(p5, s5):
    # 50 RK4 steps from the steady state with the kernel held over the stages, and with it
    # evaluated at every stage: the body-axes loads change only with the wing's small vibration,
    # so the states agree to 1e-5 relative (4e-6 measured), far below the drop's 0.5 % target
    results = []
    for hold in (False, True):
        m = mjmodel.build_model(p5, timestep=2e-4)
        d = mujoco.MjData(m)
        callback.configure(m, d, p5, hold=hold)
        set_lunar_state(m, d, p5, s5.q)
        with callback.installed():
            mujoco.mj_step(m, d, nstep=50)
        results.append(d.qvel.copy())
    scale = np.abs(results[0]).max()
    assert np.max(np.abs(results[0] - results[1])) < 1e-5 * scale


def test_mujoco_newton_agrees_with_the_paper_iteration_from_its_own_start():
    # docs/design.md targets: relative difference <= 1e-6 in sink, spin and cone
    a = steady("model-5lb")
    b = steady("model-5lb", method="mujoco")
    for f in ("sink_rate", "spin_rate", "cone_angle"):
        assert math.isclose(getattr(a, f), getattr(b, f), rel_tol=1e-6)
    assert b.method == "mujoco" and b.converged
