"""Watching a drop: `samara view` and `samara drop --open`, the paths without a display (one line,
no traceback), the viewer commands they would start, and the passive viewer's stepping loop run
against a stand-in viewer (the real windows need a display, which tests do not have)."""
from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from samara_mj import cli
from samara_mj.cli import view
from samara_mj.sim.reader import read_recording

from .conftest import params, steady

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
HEADLESS_PLATFORM = not (sys.platform == "darwin" or sys.platform.startswith("win"))
needs_headless = pytest.mark.skipif(not HEADLESS_PLATFORM,
                                    reason="macOS and Windows always count as having a display")


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def headless(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)


@pytest.fixture
def tiny_rrd(tmp_path):
    from samara_mj.sim.recording import DropRecorder
    path = tmp_path / "tiny.rrd"
    with DropRecorder(path, name="tiny") as rec:
        rec.add_sample(0.002, sink_rate_ft_s=1.0)
    return path


class Spawned:
    """A stand-in for view.spawn_and_open that records the files it was asked to open."""
    calls: list = []

    def __call__(self, path):
        Spawned.calls.append(Path(path))


def test_display_detection():
    assert view.display_available({"DISPLAY": ":0"}, "linux")
    assert view.display_available({"WAYLAND_DISPLAY": "wayland-0"}, "linux")
    assert not view.display_available({}, "linux")
    assert not view.display_available({"DISPLAY": "  "}, "linux")
    assert view.display_available({}, "darwin")
    assert view.display_available({}, "win32")


def test_the_rerun_viewer_and_how_to_open_a_file():
    exe = view.rerun_executable()          # installed with rerun-sdk beside this Python
    assert exe is None or Path(exe).name.startswith("rerun")
    assert view.how_to_open("a b.rrd") == "rerun 'a b.rrd'"


def test_open_without_a_display_says_how():
    def never(path):
        raise AssertionError("no viewer without a display")
    started, line = view.open_recording("x.rrd", env={}, platform="linux", spawn=never)
    assert not started and line.endswith("rerun x.rrd") and "\n" not in line


def test_open_with_a_display_starts_the_viewer():
    Spawned.calls = []
    started, line = view.open_recording("x.rrd", env={"DISPLAY": ":0"}, platform="linux",
                                        spawn=Spawned())
    assert started and line == "" and Spawned.calls == [Path("x.rrd")]


def test_a_viewer_that_cannot_start_is_one_line():
    def broken(path):
        raise ConnectionError("transport error\nNo graphics adapter was found")
    started, line = view.open_recording("x.rrd", env={"DISPLAY": ":0"}, platform="linux",
                                        spawn=broken)
    assert not started and "\n" not in line
    assert line == ("could not start the Rerun viewer (transport error No graphics adapter was "
                    "found); open the recording with: rerun x.rrd")


@needs_headless
def test_view_a_recording_without_a_display(headless, tiny_rrd, capsys):
    code, out, err = run(capsys, "view", str(tiny_rrd))
    assert code == EXIT_FAILED and out == ""
    assert err.count("\n") == 1 and f"rerun {tiny_rrd}" in err and "Traceback" not in err


def test_view_a_recording_with_a_display_opens_it(monkeypatch, tiny_rrd, capsys):
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(view, "spawn_and_open", Spawned())
    Spawned.calls = []
    code, out, err = run(capsys, "view", str(tiny_rrd))
    assert code == EXIT_OK and err == "" and Spawned.calls == [tiny_rrd]


@needs_headless
def test_view_a_configuration_without_a_display(headless, capsys):
    code, out, err = run(capsys, "view", "model-5lb")
    assert code == EXIT_FAILED and out == ""
    assert err.count("\n") == 1 and "no display" in err and "MuJoCo viewer" in err


@pytest.mark.slow  # a fresh process (or several): seconds each
@needs_headless
def test_view_without_a_display_in_a_fresh_process():
    """The installed entry point, with no display in its environment: one line, exit 1."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run([sys.executable, "-m", "samara_mj.cli", "view", "model-5lb"], env=env,
                         capture_output=True, text=True, timeout=120)
    lines = [l for l in out.stderr.splitlines() if not l.startswith("samara: compiling")]
    assert out.returncode == EXIT_FAILED and out.stdout == ""
    assert len(lines) == 1 and "no display" in lines[0] and "Traceback" not in out.stderr


@pytest.mark.parametrize("argv, words", [
    (("view", "{tmp}/missing.rrd"), ["no such recording"]),
    (("view", "{tmp}/dir.rrd"), ["directory"]),
    (("view", "{tmp}/tiny.rrd", "--set", "wing.span_in=8"), ["--set", "not to a recording"]),
    (("view", "no-such-config"), ["no-such-config"]),
], ids=["missing", "directory", "set-on-recording", "unknown-config"])
def test_view_bad_input_is_one_line_and_exit_2(tmp_path, tiny_rrd, capsys, argv, words):
    (tmp_path / "dir.rrd").mkdir()
    code, out, err = run(capsys, *[a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert code == EXIT_BAD_INPUT and out == "" and err.count("\n") == 1, err
    for w in words:
        assert w in err


@needs_headless
def test_drop_open_without_a_display_says_how(headless, tmp_path, capsys):
    path = tmp_path / "d.rrd"
    code, out, err = run(capsys, "drop", "model-5lb", "--duration", "0.3", "--rrd", str(path),
                         "--open", "--json")
    assert code == EXIT_FAILED                                  # 0.3 s: not steady; --open aside
    assert read_recording(path).n_frames > 0
    lines = [l for l in err.splitlines() if l]
    assert lines == [f"samara: no display here (DISPLAY and WAYLAND_DISPLAY are unset); open the "
                     f"recording where there is one with: rerun {path}"]


def test_drop_open_with_a_display_starts_the_viewer(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(view, "spawn_and_open", Spawned())
    Spawned.calls = []
    path = tmp_path / "d.rrd"
    code, out, err = run(capsys, "drop", "model-5lb", "--duration", "0.3", "--rrd", str(path), "--open")
    assert err == "" and f"recording: {path}" in out
    assert Spawned.calls == [path] and read_recording(path).n_frames > 0   # opened once written


def test_the_package_starts_no_process_itself():
    """The viewer is started through Rerun's API (the package has no subprocess: see
    test_reliability's check that input can only ever be data)."""
    import inspect
    source = inspect.getsource(view)
    assert "import subprocess" not in source and "ViewerClient.spawn" in source


# --- the passive viewer's loop, against a stand-in ----------------------------------------------

class FakeViewer:
    """What the loop uses of mujoco.viewer.launch_passive's handle: is_running, lock, sync."""

    def __init__(self, frames: int):
        self.left = frames
        self.synced = 0

    def is_running(self):
        return self.left > 0

    @contextlib.contextmanager
    def lock(self):
        yield

    def sync(self):
        self.synced += 1
        self.left -= 1


def test_the_viewer_loop_flies_the_drop_in_real_time():
    """3 s of (fake) wall clock at 50 frames a second: 3 s of drop, the wing spinning up."""
    import mujoco

    from samara_mj.mj import callback
    p = params("model-5lb")
    model, data, reset = view.flight(p)
    assert model.opt.timestep == 2e-4 and data.qpos[2] > 599.0
    w0 = float(data.xmat[1].reshape(3, 3)[2] @ data.qvel[3:6])
    clock = iter(np.arange(0.0, 100.0, 0.02))
    fake = FakeViewer(150)
    with callback.installed():
        shown = view.run_viewer(model, data, fake, reset, clock=lambda: float(next(clock)),
                                sleep=lambda s: None)
    assert shown == fake.synced == 150
    assert data.time == pytest.approx(3.0, abs=0.03)
    w = float(data.xmat[1].reshape(3, 3)[2] @ data.qvel[3:6])
    assert w > w0 and w < 1.1 * steady("model-5lb").spin_rate   # spinning up toward 15.4 Hz
    # at the ground the drop starts again from release
    data.qpos[2] = data.qpos[9] = -1.0
    with callback.installed():
        view.run_viewer(model, data, FakeViewer(1), reset, clock=lambda: float(next(clock)),
                        sleep=lambda s: None)
    assert data.qpos[2] > 599.0 and data.time < 0.1
    assert math.isfinite(float(data.qvel @ data.qvel))
    mujoco.mj_forward(model, data)
