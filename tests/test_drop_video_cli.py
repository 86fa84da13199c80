"""``samara drop --mp4 / --snapshot``: a drop drawn by MuJoCo's offscreen renderer on a machine
with no display, beside the drop's other outputs.

The drawing runs in subprocesses (MUJOCO_GL is read once, when mujoco is first imported), with
MUJOCO_GL=egl, then osmesa, as tests/test_video.py does; where neither renders, the drawing tests
are skipped with each backend's reason. The refusals of bad flags need no OpenGL and run here
in-process (they end before anything is drawn or dropped).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from samara_mj import cli
from samara_mj.cli import parsers
from samara_mj.cli import sim as cli_sim  # the drop stack, and mujoco with it
from samara_mj.sim.video import MODES, SIZE

from .test_live import _bad as _one_bad_line  # (the same check of a refusal: one line, exit 2)

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
SHORT = ("drop", "model-5lb", "--duration", "0.12")
_BACKENDS: dict[str, str] = {}  # backend -> "" where it renders, else why not (found once)


def samara(argv, cwd, env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "samara_mj", *argv], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=900)


def said(stderr: str) -> list[str]:
    """stderr's lines besides the kernels' compile progress (a cold numba cache)."""
    return [ln for ln in stderr.splitlines() if ln and not ln.startswith("samara: compiling")]


def _env(backend: str | None) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
    if backend is not None:
        env["MUJOCO_GL"] = env["PYOPENGL_PLATFORM"] = backend
    return env


def drawn(argv, cwd):
    """Run `samara argv` with EGL, then OSMesa: (process, backend) of the first backend that
    draws, else skip with each one's reason."""
    reasons = []
    for backend in ("egl", "osmesa"):
        if _BACKENDS.get(backend):
            reasons.append(f"{backend}: {_BACKENDS[backend]}")
            continue
        proc = samara(argv, cwd, _env(backend))
        lines = said(proc.stderr)
        if proc.returncode == EXIT_FAILED and lines and "MuJoCo cannot draw here" in lines[-1]:
            _BACKENDS[backend] = lines[-1][:300]
            reasons.append(f"{backend}: {_BACKENDS[backend]}")
            continue
        _BACKENDS[backend] = ""
        return proc, backend
    pytest.skip(f"no OpenGL backend renders here ({'; '.join(reasons)})")


def decoded(path) -> tuple[int, int, int]:
    import av

    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        return sum(1 for _ in c.decode(stream)), stream.width, stream.height


def shows_the_vehicle(path) -> bool:
    """Lit pixels around the image's centre, a dark border: the vehicle, not a blank frame."""
    from PIL import Image

    img = np.asarray(Image.open(path).convert("RGB")).astype(float)
    h, w, _ = img.shape
    centre = img[h // 4:3 * h // 4, w // 4:3 * w // 4].sum(axis=2)
    border = img[h - h // 6:, : w // 8].sum(axis=2)
    return (centre > 60).mean() > 0.02 and (border > 60).mean() < 0.01 and img.std() > 5


# --- drawing ------------------------------------------------------------------------------------

@pytest.mark.slow  # a fresh process drawing or serving a drop: seconds each
@pytest.mark.gl
def test_a_drop_draws_a_video_and_a_picture_with_no_display(tmp_path):
    proc, _ = drawn([*SHORT, "--mp4", "x.mp4", "--mp4-mode", "slow", "--snapshot", "0.05:a.png",
                     "--no-rrd", "--json"], tmp_path)
    assert proc.returncode == EXIT_FAILED, proc.stderr     # 0.12 s: no lunar rotation yet
    assert said(proc.stderr) == [], proc.stderr
    d = json.loads(proc.stdout)
    assert d["mp4"] == "x.mp4" and d["mp4_mode"] == "slow"
    assert d["snapshots"] == [{"t_s": 0.05, "png": "a.png"}] and d["snapshots_missed"] == []
    assert decoded(tmp_path / "x.mp4") == (d["mp4_frames"], 640, 480) and d["mp4_frames"] > 20
    assert SIZE == (640, 480)
    assert shows_the_vehicle(tmp_path / "a.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "x.mp4"]  # nothing left over


@pytest.mark.slow  # a fresh process drawing or serving a drop: seconds each
@pytest.mark.gl
def test_a_snapshot_the_drop_does_not_reach_is_said_and_listed(tmp_path):
    # model-5lb reaches lunar rotation at about 21 s of simulated time: 29.5 s is never drawn
    proc, _ = drawn(["drop", "model-5lb", "--duration", "30", "--snapshot", "29.5:late.png",
                     "--snapshot", "0:first.png", "--no-rrd", "--json"], tmp_path)
    assert proc.returncode == EXIT_OK, proc.stderr
    d = json.loads(proc.stdout)
    assert d["sim_time_s"] < 29.5
    assert d["snapshots"] == [{"t_s": 0.0, "png": "first.png"}]
    assert d["snapshots_missed"] == [{"t_s": 29.5, "png": "late.png"}]
    assert d["mp4"] is None and d["mp4_frames"] is None
    lines = said(proc.stderr)
    assert len(lines) == 1 and lines[0].startswith("samara: warning: --snapshot: the drop ended "
                                                   "at t = ") and "29.5 s (late.png)" in lines[0]
    assert (tmp_path / "first.png").is_file() and not (tmp_path / "late.png").exists()
    assert shows_the_vehicle(tmp_path / "first.png")


@pytest.mark.slow  # a fresh process drawing or serving a drop: seconds each
@pytest.mark.gl
def test_without_a_display_or_mujoco_gl_the_drop_draws_with_egl(tmp_path):
    drawn([*SHORT, "--snapshot", "0:probe.png", "--no-rrd"], tmp_path)  # skips where none draws
    if _BACKENDS.get("egl"):
        pytest.skip(f"EGL does not render here ({_BACKENDS['egl']})")
    proc = samara([*SHORT, "--mp4", "x.mp4", "--rrd", "r.rrd", "--json"], tmp_path, _env(None))
    assert proc.returncode == EXIT_FAILED and said(proc.stderr) == [], proc.stderr
    d = json.loads(proc.stdout)
    assert d["mp4_mode"] == "strobe" and decoded(tmp_path / "x.mp4")[0] == d["mp4_frames"] >= 1
    assert d["rrd"] == "r.rrd" and (tmp_path / "r.rrd").is_file()


def test_where_opengl_cannot_start_the_drop_is_refused_before_it_runs(tmp_path):
    if not sys.platform.startswith("linux"):
        pytest.skip("GLFW needs an X11 or Wayland display only on Linux")
    env = {**_env(None), "MUJOCO_GL": "glfw"}                # GLFW with no display: never draws
    proc = samara([*SHORT, "--mp4", "x.mp4", "--rrd", "r.rrd", "--csv", "s.csv"], tmp_path, env)
    assert proc.returncode == EXIT_FAILED
    lines = said(proc.stderr)
    assert len(lines) == 1 and lines[0].startswith("samara: error: --mp4/--snapshot: MuJoCo "
                                                   "cannot draw here with MUJOCO_GL=glfw"), lines
    assert "osmesa" in lines[0] and proc.stdout == ""
    assert list(tmp_path.iterdir()) == []                   # told before the drop ran


# --- the flags ----------------------------------------------------------------------------------

def _bad(capsys, *argv: str) -> str:
    # mujoco is loaded here already, so that a drawing flag run in-process never picks a
    # MUJOCO_GL for this process (and the subprocesses of later tests)
    assert "mujoco" in sys.modules and cli_sim.__name__ in sys.modules
    return _one_bad_line(capsys, *argv)


@pytest.mark.parametrize("argv, says", [
    (("--mp4", "x.avi"), "--mp4: the video is written as MP4 (H.264); give a path ending in .mp4"),
    (("--mp4", ""), "--mp4: the path is empty"),
    (("--mp4", "sub/"), "--mp4: sub/ names a folder"),
    (("--mp4", "x.mp4", "--mp4-mode", "fast"), "--mp4-mode: invalid choice: 'fast'"),
    (("--snapshot", "a.png"), "--snapshot: expected T:FILE"),
    (("--snapshot", "0.05"), "--snapshot: expected T:FILE"),
    (("--snapshot", "0.05:"), "--snapshot: expected T:FILE"),
    (("--snapshot", "-1:a.png"), "argument --snapshot: expected one argument"),
    (("--snapshot=-1:a.png",), "--snapshot: expected T:FILE"),
    (("--snapshot", "nan:a.png"), "--snapshot: expected T:FILE"),
    (("--snapshot", "x:a.png"), "--snapshot: expected T:FILE"),
    (("--snapshot", "0.5:a.png"), "--snapshot: 0.5 s is past the drop's end (--duration 0.12 s)"),
    (("--snapshot", "0.05:a.jpg"), "--snapshot: the picture is written as PNG; give a FILE ending "
                                   "in .png"),
    (("--snapshot", "0.05:a.png", "--snapshot", "0.1:a.png"), "names the same file as"),
    (("--snapshot", "0.05:f.png", "--png", "f.png"), "--snapshot: names the same file as --png"),
    (("--mp4", "v.mp4", "--rrd", "v.mp4"), "--mp4: names the same file as --rrd"),
    (("--mp4", "v.mp4", "--csv", "v.mp4"), "--mp4: names the same file as --csv"),
])
def test_bad_video_flags_are_refused_before_the_drop(tmp_path, capsys, monkeypatch, argv, says):
    monkeypatch.chdir(tmp_path)
    err = _bad(capsys, *SHORT, *argv)
    assert says in err, err
    assert list(tmp_path.iterdir()) == []                   # nothing written, nothing made


def test_the_recordings_default_file_counts_among_the_outputs(tmp_path, capsys, monkeypatch):
    # a picture whose name leads to the file the recording takes when --rrd is not given
    monkeypatch.chdir(tmp_path)
    (tmp_path / "recordings").mkdir()
    (tmp_path / "shot.png").symlink_to(tmp_path / "recordings" / "model-5lb-drop.rrd")
    err = _bad(capsys, *SHORT, "--snapshot", "0.05:shot.png")
    assert "--snapshot: names the same file as --rrd" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["recordings", "shot.png"]
    assert list((tmp_path / "recordings").iterdir()) == []


def test_the_drawing_flags_mark_the_command_as_one_that_draws():
    p = cli.build_parser()
    assert p.parse_args(list(SHORT)).draws is False
    assert p.parse_args([*SHORT, "--mp4", "x.mp4"]).draws is True
    assert p.parse_args([*SHORT, "--snapshot", "0:a.png", "--snapshot", "0.1:b.png"]).snapshot \
        == [(0.0, "a.png"), (0.1, "b.png")]
    assert parsers.VIDEO_MODES == MODES


@pytest.mark.parametrize("env, modules, chosen", [
    ({}, {}, "egl"),                                        # headless: EGL
    ({"PYOPENGL_PLATFORM": "osmesa"}, {}, "osmesa"),        # the platform PyOpenGL is told
    ({"MUJOCO_GL": "osmesa"}, {}, None),                    # the user's choice stands
    ({"MUJOCO_GL": ""}, {}, None),
    ({"DISPLAY": ":0"}, {}, None),                          # a display: MuJoCo's default
    ({}, {"mujoco": object()}, None),                       # too late: mujoco has read it
])
def test_a_drawing_command_gets_egl_only_where_nothing_else_is_chosen(env, modules, chosen,
                                                                      monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    args = argparse.Namespace()
    given = dict(env)
    parsers.headless_gl(args, env=given, modules=modules)
    assert args.gl_chosen == chosen
    assert given.get("MUJOCO_GL") == (chosen if chosen else env.get("MUJOCO_GL"))
