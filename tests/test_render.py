"""The saved model renders offscreen (mujoco.Renderer): the bodies, the cords and the wing show.

Each OpenGL backend is tried in a subprocess of its own (MUJOCO_GL is read once, at the first
import of mujoco, and a backend that fails can take the process with it): EGL, then OSMesa, then
GLFW where there is a display. Where none works the test is skipped with each backend's reason.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.gl

_RENDER = textwrap.dedent("""
    import json, sys
    import mujoco
    import numpy as np
    m = mujoco.MjModel.from_xml_path(sys.argv[1])
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = m.stat.center
    cam.distance = 1.2 * m.stat.extent
    cam.azimuth, cam.elevation = 90.0, -60.0
    with mujoco.Renderer(m, 240, 320) as r:
        r.update_scene(d, camera=cam)
        img = r.render().astype(float)
    wing = np.array(m.skin_rgba[0][:3]) * 255.0
    near_wing = np.linalg.norm(img - wing, axis=2) < 90.0
    print(json.dumps({"std": float(img.std()), "distinct": int(len(np.unique(img.reshape(-1, 3), axis=0))),
                      "wing_fraction": float(near_wing.mean()), "shape": list(img.shape)}))
""")


def _render(backend: str) -> tuple[dict | None, str]:
    env = {**os.environ, "MUJOCO_GL": backend}
    if backend in ("egl", "osmesa"):
        env["PYOPENGL_PLATFORM"] = backend
    try:
        out = subprocess.run([sys.executable, "-c", _RENDER, str(REPO / "mjcf" / "model-5lb.xml")],
                             env=env, capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        return None, f"{backend}: timed out"
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["no message"])[-1]
        return None, f"{backend}: {last[:200]}"
    return json.loads(out.stdout.strip().splitlines()[-1]), ""


def test_the_model_renders_offscreen():
    backends = ["egl", "osmesa"]
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        backends.append("glfw")
    reasons = []
    for backend in backends:
        stats, why = _render(backend)
        if stats is not None:
            break
        reasons.append(why)
    else:
        pytest.skip("no OpenGL backend renders here: " + "; ".join(reasons))
    assert stats["shape"] == [240, 320, 3]
    # not a uniform image: the bodies, the cords and the wing are drawn on the background
    assert stats["std"] > 5.0 and stats["distinct"] > 50, stats
    # the wing (a skin, seen from above) covers a good part of the view
    assert stats["wing_fraction"] > 0.02, stats


def test_a_backend_that_cannot_render_gives_its_reason():
    stats, why = _render("no-such-backend")
    assert stats is None and why.startswith("no-such-backend: ") and len(why) > len("no-such-backend: ")
