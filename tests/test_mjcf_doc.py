"""The saved MJCF stands on its own: the drop's time step, a wing that is drawn and weighs nothing,
cords with widths and colours, and docs/mjcf.md's snippet, run as it is written there, flies the
file to lunar rotation."""
from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from samara_mj.mj import callback
from samara_mj.mj import model as M
from samara_mj.mj.state import set_lunar_state
from samara_mj.sim.drop import DEFAULT_DT
from samara_mj.sim.scenarios import release

from .conftest import TABLE1, params, steady

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "mjcf.md"


def doc_snippet() -> str:
    """The python code block of docs/mjcf.md's "Flying it to lunar rotation" section."""
    text = DOC.read_text()
    section = text[text.index("## Flying it to lunar rotation"):]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, "no python block in the section"
    return blocks[0]


@pytest.mark.parametrize("name", TABLE1)
def test_saved_mjcf_has_the_drops_time_step_and_draws_everything(name):
    m = mujoco.MjModel.from_xml_path(str(REPO / "mjcf" / f"{name}.xml"))
    assert m.opt.timestep == DEFAULT_DT and m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    # cords: explicit, finite, positive widths and one colour each
    assert np.all(np.isfinite(m.tendon_width)) and np.all(m.tendon_width > 0)
    assert len({tuple(c) for c in m.tendon_rgba}) == 4 and np.all(m.tendon_rgba[:, 3] == 1.0)
    # the wing: a skin between the root chord and the rod, drawn in the visual group
    assert m.nskin == 1 and mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SKIN, 0) == M.WING_SKIN
    assert list(m.skin_group) == [M.VISUAL_GROUP] and list(m.geom_group) == [M.VISUAL_GROUP] * 2
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    assert m.nflex == 0                                       # nothing deformable is simulated


def test_rendered_scene_has_finite_sizes_and_the_wing_follows_the_tip():
    """The scene MuJoCo draws (mjv_updateScene, no OpenGL needed): every geom finite (the cords
    included), the wing's corners on the four cord sites with the tip moved."""
    m = mujoco.MjModel.from_xml_path(str(REPO / "mjcf" / "model-5lb.xml"))
    d = mujoco.MjData(m)
    d.qpos[7:10] += [0.01, 0.02, -0.03]                       # flap and lag the tip
    d.qpos[10:14] = [0.9, 0.1, 0.3, 0.2]
    mujoco.mj_forward(m, d)
    scene = mujoco.MjvScene(m, maxgeom=200)
    mujoco.mjv_updateScene(m, d, mujoco.MjvOption(), mujoco.MjvPerturb(), mujoco.MjvCamera(),
                           mujoco.mjtCatBit.mjCAT_ALL, scene)
    geoms = [scene.geoms[i] for i in range(scene.ngeom)]
    cords = [g for g in geoms if g.objtype == mujoco.mjtObj.mjOBJ_TENDON]
    assert len(cords) == 4
    for g in geoms:
        assert np.all(np.isfinite(g.size)) and np.all(np.isfinite(g.pos)), g
    np.testing.assert_allclose([g.size[0] for g in cords], m.tendon_width, rtol=1e-6)
    site = lambda n: d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)]
    corners = scene.skinvert.reshape(-1, 3)
    np.testing.assert_allclose(corners, [site("root_le"), site("root_te"), site("tip_te"),
                                         site("tip_le")], atol=1e-5)


def test_the_drawn_wing_does_not_change_the_dynamics():
    """The same drop steps bit for bit alike with and without the skin and the light."""
    p = params("model-5lb")
    xml = M.mjcf_xml(p)
    bare = re.sub(r"\s*<deformable>.*?</deformable>", "", xml, flags=re.S)
    bare = re.sub(r"\s*<light [^>]*/>", "", bare)
    assert "<skin" in xml and "<skin" not in bare and "<light" not in bare
    out = []
    for text in (xml, bare):
        m = mujoco.MjModel.from_xml_string(text)
        d = mujoco.MjData(m)
        callback.configure(m, d, p, hold=True)
        q, upflow = release(p, "still-air")
        set_lunar_state(m, d, p, q, altitude=600.0)
        with callback.installed():
            mujoco.mj_step(m, d, nstep=500)
        out.append((d.qpos.copy(), d.qvel.copy(), m.body_mass.copy(), m.body_inertia.copy()))
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)


def test_the_builder_keeps_its_own_default_time_step():
    """Simulations pass their time step; the builder's default stays the studies' 1e-4 s."""
    p = params("model-5lb")
    assert M.build_model(p).opt.timestep == 1e-4
    assert mujoco.MjModel.from_xml_string(M.mjcf_xml(p)).opt.timestep == DEFAULT_DT
    assert mujoco.MjModel.from_xml_string(M.mjcf_xml(p, timestep=5e-5)).opt.timestep == 5e-5


def test_the_snippet_of_docs_mjcf_flies_to_lunar_rotation(monkeypatch):
    """docs/mjcf.md's code, run as written (from the repository root): 16 s of drop, ~2 s."""
    monkeypatch.chdir(REPO)
    code = doc_snippet()
    assert "from_xml_path(\"mjcf/model-5lb.xml\")" in code and "hold=True" in code
    namespace: dict = {"__name__": "__docs_mjcf__"}
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(compile(code, str(DOC), "exec"), namespace)
    spin_hz = steady("model-5lb").spin_rate / (2 * np.pi)      # samara steady: 15.4 Hz
    assert spin_hz == pytest.approx(15.4, abs=0.05)
    assert namespace["spin"] == pytest.approx(spin_hz, rel=0.01)
    # what the page says it prints is what it prints (to the digits shown)
    claimed = re.search(r"It prints `spin ([0-9.]+) Hz, sink ([0-9.]+) ft/s", DOC.read_text())
    got = re.match(r"spin ([0-9.]+) Hz, sink ([0-9.]+) ft/s", printed.getvalue())
    assert claimed and got, printed.getvalue()
    assert abs(float(claimed[1]) - float(got[1])) <= 0.011
    assert abs(float(claimed[2]) - float(got[2])) <= 0.11
