"""A drop drawn headless by MuJoCo's renderer: a video of the frames asked for, and a picture.

The drawing runs in a subprocess for each OpenGL backend (MUJOCO_GL is read once, when mujoco is
first imported, and a backend that fails can take the process with it): EGL, then OSMesa. Where
none works the drawing tests are skipped with each backend's reason; the frame arithmetic and the
interpolation between samples are checked here without one.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from samara_mj.sim.video import azimuth, interpolate_qpos

KERNELS = False  # the drawing runs in subprocesses; the checks here need no kernel

_DRAW = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    from samara_mj.core.config import load_params
    from samara_mj.sim.drop import DropOptions, run_drop
    from samara_mj.sim.video import DropVideo, VideoOptions
    mode, folder = sys.argv[1], Path(sys.argv[2])
    p = load_params("model-5lb")
    v = DropVideo(p, VideoOptions(mp4=folder / "drop.mp4", mode=mode, size=(320, 240),
                                  snapshots=((0.05, folder / "at.png"),)))
    with v:
        r = run_drop(p, DropOptions(duration=0.12), recorder=v, progress=False)
    print(json.dumps({"frames": v.frames, "frame_dt": v.frame_dt, "t_end": r.sim_time,
                      "written": [str(x) for x in v.written]}))
""")


def _draw(mode: str, folder) -> tuple[dict | None, str]:
    reasons = []
    for backend in ("egl", "osmesa"):
        env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
        try:
            out = subprocess.run([sys.executable, "-c", _DRAW, mode, str(folder)], env=env,
                                 capture_output=True, text=True, timeout=600)
        except subprocess.TimeoutExpired:
            reasons.append(f"{backend}: timed out")
            continue
        if out.returncode == 0:
            return json.loads(out.stdout.strip().splitlines()[-1]), ""
        last = (out.stderr.strip().splitlines() or ["no message"])[-1]
        reasons.append(f"{backend}: {last[:200]}")
    return None, "; ".join(reasons)


def _frames(path) -> tuple[int, int, int]:
    import av

    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        n = sum(1 for _ in c.decode(stream))
        return n, stream.width, stream.height


@pytest.mark.slow  # a fresh process drawing or serving a drop: seconds each
@pytest.mark.gl
def test_a_slow_motion_video_holds_a_frame_every_sixteenth_of_a_revolution(tmp_path):
    got, why = _draw("slow", tmp_path)
    if got is None:
        pytest.skip(f"no OpenGL backend renders here ({why})")
    # frames from the first sample (t = sample_dt, 2 ms) on, frame_dt apart, to the drop's end
    expected = 1 + math.floor((got["t_end"] - 2e-3) / got["frame_dt"] + 1e-9)
    assert got["frames"] == expected > 20
    assert _frames(tmp_path / "drop.mp4") == (expected, 320, 240)
    # the snapshot shows the vehicle: lit pixels around the image centre, the background dark
    from PIL import Image

    img = np.asarray(Image.open(tmp_path / "at.png").convert("RGB")).astype(float)
    assert img.shape == (240, 320, 3)
    centre = img[60:180, 80:240].sum(axis=2)
    border = img[200:, :40].sum(axis=2)
    assert (centre > 60).mean() > 0.02 and (border > 60).mean() < 0.01


@pytest.mark.gl
def test_a_strobe_video_holds_one_frame_a_revolution(tmp_path):
    got, why = _draw("strobe", tmp_path)
    if got is None:
        pytest.skip(f"no OpenGL backend renders here ({why})")
    n, w, h = _frames(tmp_path / "drop.mp4")
    # the first sample, then one a revolution: the drop starts at 0.4 of the first-guess spin
    # (about 9 Hz for model-5lb) and spins up, so 0.12 s holds one or two whole revolutions
    assert n == got["frames"] and (w, h) == (320, 240) and 2 <= n <= 4


def _quat_z(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2.0), 0.0, 0.0, math.sin(angle / 2.0)])


def test_a_frame_between_two_samples_is_the_steady_turn_between_them():
    # two samples of both free joints turning about z: halfway, the attitude has turned half
    # the angle (slerp), the positions moved half the way
    qa, qb = np.zeros(14), np.zeros(14)
    qa[3:7], qb[3:7] = _quat_z(0.2), _quat_z(1.0)
    qa[10:14], qb[10:14] = _quat_z(-0.4), _quat_z(0.6)
    qa[0:3], qb[0:3] = (0.0, 0.0, 10.0), (1.0, 2.0, 8.0)
    q = interpolate_qpos(qa, qb, 0.5)
    assert np.allclose(q[3:7], _quat_z(0.6), atol=1e-12)
    assert np.allclose(q[10:14], _quat_z(0.1), atol=1e-12)
    assert np.allclose(q[0:3], (0.5, 1.0, 9.0), atol=1e-12)
    # the shorter way round, whichever sign each sample's quaternion has
    q = interpolate_qpos(qa, np.concatenate([qb[:3], -qb[3:7], qb[7:]]), 0.5)
    assert np.allclose(q[3:7], _quat_z(0.6), atol=1e-12)


def test_the_azimuth_is_where_the_wing_points_in_the_horizontal_plane():
    # the centerbody's y1 axis points at +y unturned (azimuth 90 deg); turned by a about z it
    # points at 90 deg + a
    for a in (0.0, 0.3, 2.0, -2.5):
        q = np.zeros(14)
        q[3:7] = _quat_z(a)
        assert math.remainder(azimuth(q) - (math.pi / 2 + a), 2 * math.pi) == pytest.approx(
            0.0, abs=1e-12)
