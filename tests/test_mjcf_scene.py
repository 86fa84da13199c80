"""The scene files of mjcf/ (``<name>-scene.xml``): each includes its model unchanged, adds a sky,
the ground, a camera and a light that follow the vehicle, and a keyframe at steady lunar rotation
that MuJoCo's own dynamics hold (tests/test_model.py checks that the files are current)."""
from __future__ import annotations

import contextlib
import io
import json
import os
import re
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

from samara_mj.mj import callback
from samara_mj.mj import model as M
from samara_mj.steady import mujoco_newton

from .conftest import TABLE1, params, steady

REPO = Path(__file__).resolve().parents[1]
MJCF = REPO / "mjcf"
DOC = REPO / "docs" / "mjcf.md"


def scene(name: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(MJCF / M.scene_file(name)))


def obj(model, kind, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    assert i >= 0, f"no {kind.name} named {name!r}"
    return i


def at_key(model) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, obj(model, mujoco.mjtObj.mjOBJ_KEY, M.LUNAR_KEY))
    return data


@pytest.mark.parametrize("name", TABLE1)
def test_the_scene_includes_the_model_and_adds_sky_ground_camera_light_and_keyframe(name):
    # well-formed XML (other readers than MuJoCo's are strict), the model included by name
    root = ET.parse(MJCF / M.scene_file(name)).getroot()
    assert root.tag == "mujoco" and [e.get("file") for e in root.iter("include")] == [f"{name}.xml"]
    m, mf = scene(name), mujoco.MjModel.from_xml_path(str(MJCF / f"{name}.xml"))
    # the model is the model file's, number for number
    assert (m.nbody, m.nq, m.nv, m.ntendon, m.nsite, m.nskin, m.nuserdata) == \
        (mf.nbody, mf.nq, mf.nv, mf.ntendon, mf.nsite, mf.nskin, mf.nuserdata)
    for field in ("body_mass", "body_inertia", "body_pos", "body_quat", "tendon_stiffness",
                  "tendon_lengthspring", "tendon_damping", "site_pos"):
        np.testing.assert_array_equal(getattr(m, field), getattr(mf, field), err_msg=field)
    assert m.opt.timestep == mf.opt.timestep and m.opt.integrator == mf.opt.integrator
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT   # the ground stops nothing
    # a sky box, and the ground plane at z = 0 that collides with nothing
    assert mujoco.mjtTexture.mjTEXTURE_SKYBOX in list(m.tex_type)
    g = obj(m, mujoco.mjtObj.mjOBJ_GEOM, M.GROUND)
    assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE and m.geom_bodyid[g] == 0
    assert m.geom_pos[g][2] == 0.0 and m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
    # the camera and the light that follow the vehicle's centre of mass
    cam = obj(m, mujoco.mjtObj.mjOBJ_CAMERA, M.CHASE_CAMERA)
    light = obj(m, mujoco.mjtObj.mjOBJ_LIGHT, M.CHASE_LIGHT)
    assert m.cam_mode[cam] == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM and m.cam_bodyid[cam] == 0
    assert m.light_mode[light] == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    # one keyframe, the lunar rotation, off the ground
    assert m.nkey == 1 and mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_KEY, 0) == M.LUNAR_KEY
    assert m.key_qpos[0][2] > 100.0


def residual_at(model, data, p) -> np.ndarray:
    """The MuJoCo method's scaled steady residual (:mod:`samara_mj.steady.mujoco_newton`) at the
    state in `data`: MuJoCo's accelerations (mj_forward with the aerodynamic callback) minus those
    of lunar rotation, which the state itself gives: both bodies turn at the spin W about the
    vertical, so each c.m. accelerates by W z x v (v its velocity, world axes), and no body has
    an angular acceleration (the tip's about its own axis aside)."""
    callback.configure(model, data, p)
    callback.forget_inflow(data)             # each state on its own, as the Newton does
    with callback.installed():
        mujoco.mj_forward(model, data)
    spin = (data.xmat[1].reshape(3, 3) @ data.qvel[3:6])[2]
    up = np.array([0.0, 0.0, 1.0])
    a1, a2 = spin * np.cross(up, data.qvel[0:3]), spin * np.cross(up, data.qvel[6:9])
    qacc = data.qacc
    res = np.concatenate([qacc[3:6], [qacc[2] - a1[2]], qacc[9:11], qacc[6:9] - a2,
                          qacc[0:2] - a1[0:2]])      # rows in the order of the paper's G1..G11
    return res * mujoco_newton.system(p).row_scale


@pytest.mark.parametrize("name", TABLE1)
def test_the_keyframe_is_the_steady_lunar_rotation_in_mujoco(name):
    p, m = params(name), scene(name)
    d = at_key(m)
    mujoco.mj_forward(m, d)
    # both bodies spin about the vertical at the steady spin rate, the c.m. sinks at its rate
    s = steady(name, method="mujoco")
    for b, dof in ((1, 3), (2, 9)):
        w = d.xmat[b].reshape(3, 3) @ d.qvel[dof:dof + 3]
        np.testing.assert_allclose(w, [0.0, 0.0, s.spin_rate], rtol=0, atol=1e-10 * s.spin_rate)
    assert -d.qvel[2] == pytest.approx(s.sink_rate, rel=1e-9)
    # the model as the configuration builds it (full precision), at the keyframe: MuJoCo's
    # accelerations are lunar rotation's to 1e-9 of the weight (the solver stops at 1e-10; the
    # keyframe's positions, 600 m up, carry 1e-13 m less, which the stiff cords feel)
    mb = M.build_model(p)
    db = mujoco.MjData(mb)
    db.qpos[:], db.qvel[:] = d.qpos, d.qvel
    assert np.max(np.abs(residual_at(mb, db, p))) < 1e-9


@pytest.mark.parametrize("name", TABLE1)
def test_loaded_from_the_file_the_keyframe_flies_on_in_lunar_rotation(name):
    """The scene as a user loads it (the model's 6 significant digits), from its keyframe, with
    the aerodynamics of docs/mjcf.md: 1 s later it still spins, cones and sinks as the steady
    state (within 6e-5, 1.3e-3 deg and 3e-6 on this model; bounds ~10x that)."""
    p, m = params(name), scene(name)
    s = steady(name, method="mujoco")
    d = at_key(m)
    callback.configure(m, d, p, hold=True)   # after the reset, which clears the userdata
    spin, cone, sink = [], [], []
    with callback.installed():
        while d.time < 1.0:
            mujoco.mj_step(m, d, nstep=10)
            R = d.xmat[1].reshape(3, 3)
            spin.append(R[2] @ d.qvel[3:6])
            cone.append(np.arccos(R[2, 2]))
            sink.append(-d.qvel[2])
    assert np.max(np.abs(np.array(spin) / s.spin_rate - 1.0)) < 5e-4
    assert np.degrees(np.max(np.abs(np.array(cone) - s.cone_angle))) < 0.01
    assert np.max(np.abs(np.array(sink) / s.sink_rate - 1.0)) < 5e-5


@pytest.mark.parametrize("name", ("model-1.5lb", "model-17lb"))
def test_the_camera_and_the_light_follow_the_vehicle_down(name):
    m = scene(name)
    d = at_key(m)
    cam = obj(m, mujoco.mjtObj.mjOBJ_CAMERA, M.CHASE_CAMERA)
    light = obj(m, mujoco.mjtObj.mjOBJ_LIGHT, M.CHASE_LIGHT)
    extent = m.stat.extent
    heights = []
    for _ in range(2):                       # at the keyframe, then 0.5 s of falling (no air)
        mujoco.mj_forward(m, d)
        com = d.subtree_com[0]
        heights.append(com[2])
        to_com = com - d.cam_xpos[cam]
        # the camera looks at the centre of mass (along its -z axis) from the chase offset
        np.testing.assert_allclose(-to_com, np.array(M.CHASE_CAMERA_OFFSET) * extent, atol=1e-5)
        look = -d.cam_xmat[cam].reshape(3, 3)[:, 2]
        assert look @ to_com / np.linalg.norm(to_com) > 1.0 - 1e-9
        # the light shines down on it from above
        np.testing.assert_allclose(d.light_xpos[light] - com,
                                   np.array(M.CHASE_LIGHT_OFFSET) * extent, atol=1e-5)
        np.testing.assert_allclose(d.light_xdir[light], [0.0, 0.0, -1.0], atol=1e-12)
        mujoco.mj_step(m, d, nstep=round(0.5 / m.opt.timestep))
    assert heights[0] - heights[1] > 1.0     # it fell, and they came along


def test_the_snippet_of_docs_mjcf_starts_in_lunar_rotation(monkeypatch):
    """docs/mjcf.md's "Starting in lunar rotation" code, run as written (from the repository
    root): it prints the steady spin and sink, 1 s below the keyframe's 600 m."""
    text = DOC.read_text()
    section = text[text.index("## Starting in lunar rotation"):]
    section = section[:section.index("\n## ")]
    code = re.findall(r"```python\n(.*?)```", section, flags=re.S)[0]
    assert 'from_xml_path("mjcf/model-5lb-scene.xml")' in code and "mj_resetDataKeyframe" in code
    monkeypatch.chdir(REPO)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(compile(code, str(DOC), "exec"), {"__name__": "__docs_mjcf_scene__"})
    got = re.fullmatch(r"spin ([0-9.]+) Hz, sink ([0-9.]+) ft/s, ([0-9]+) m up\n",
                       printed.getvalue())
    assert got, printed.getvalue()
    s = steady("model-5lb", method="mujoco")
    assert float(got[1]) == pytest.approx(s.spin_rate / (2 * np.pi), abs=0.006)
    assert float(got[2]) == pytest.approx(s.sink_rate / 0.3048, abs=0.06)
    assert float(got[3]) == pytest.approx(600.0 - s.sink_rate, abs=0.6)
    # what the page says it prints is what it prints
    claimed = re.search(r"It prints `(spin [0-9.]+ Hz, sink [0-9.]+ ft/s, [0-9]+ m up)`", section)
    assert claimed and claimed[1] == printed.getvalue().strip()


# --- what a viewer shows: the chase camera's picture -----------------------------------------

_RENDER = textwrap.dedent("""
    import json, sys
    import mujoco
    import numpy as np
    m = mujoco.MjModel.from_xml_path(sys.argv[1])
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    with mujoco.Renderer(m, 240, 320) as r:
        r.update_scene(d, camera=sys.argv[2])
        img = r.render().astype(float)
    wing = np.array(m.skin_rgba[0][:3]) * 255.0
    near_wing = np.linalg.norm(img - wing, axis=2) < 90.0
    rows, cols = np.nonzero(near_wing)
    print(json.dumps({"mean": float(img.mean()), "wing_fraction": float(near_wing.mean()),
                      "wing_centre": [float(rows.mean()), float(cols.mean())] if len(rows) else None}))
""")


def _render(backend: str, path: Path) -> tuple[dict | None, str]:
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    try:
        out = subprocess.run([sys.executable, "-c", _RENDER, str(path), M.CHASE_CAMERA], env=env,
                             capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        return None, f"{backend}: timed out"
    if out.returncode != 0:
        return None, f"{backend}: {(out.stderr.strip().splitlines() or ['no message'])[-1][:200]}"
    return json.loads(out.stdout.strip().splitlines()[-1]), ""


@pytest.mark.gl
def test_the_chase_camera_shows_the_lit_wing_in_the_middle_of_the_sky():
    reasons = []
    for backend in ("egl", "osmesa"):
        stats, why = _render(backend, MJCF / M.scene_file("model-5lb"))
        if stats is not None:
            break
        reasons.append(why)
    else:
        pytest.skip("no OpenGL backend renders here: " + "; ".join(reasons))
    assert stats["mean"] > 120.0, stats                 # a bright sky, not a dark void
    assert stats["wing_fraction"] > 0.003, stats        # the wing, lit, in its own colour
    row, col = stats["wing_centre"]
    assert abs(row - 120) < 60 and abs(col - 160) < 80, stats   # near the middle of the picture
