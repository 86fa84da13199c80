"""``samara view FILE``: a recording in the Rerun viewer, or a configuration flying in MuJoCo's
viewer; and the display check that ``samara drop --open`` shares.

* ``FILE.rrd``: opens it in the Rerun viewer (a new one, started through Rerun's own API, or
  the one already running), which then runs on its own.
* a configuration (a built-in name or a TOML file): builds its MuJoCo model, installs the
  aerodynamic callback and flies a still-air drop from release in
  ``mujoco.viewer.launch_passive``, in real time, the camera tracking the centerbody; the drop
  starts again from release when it reaches the ground or blows up.

Without a display (no DISPLAY or WAYLAND_DISPLAY, not macOS or Windows) nothing is started: one
line says so (for a recording, how to open it elsewhere) and the command exits 1; so does a
display that cannot be opened (GLFW is asked first: MuJoCo's viewer would print its warnings and
end the process). A ``.rrd`` that does not begin with Rerun's header is bad input (exit 2).
"""
from __future__ import annotations

import math
import os
import shlex
import stat
import sys
import time
from pathlib import Path

import mujoco

from samara_mj.core.config import load_params
from samara_mj.mj import callback
from samara_mj.mj import model as mjmodel
from samara_mj.mj.state import set_lunar_state
from samara_mj.sim.drop import DEFAULT_DT
from samara_mj.sim.scenarios import release

from .common import EXIT_FAILED, EXIT_OK, BadInput

#: simulated seconds stepped at most between two viewer frames (a stalled window does not make
#: the simulation run away to catch up)
_MAX_CATCH_UP_S = 0.05


def display_available(env=None, platform: str | None = None) -> bool:
    """Whether a window can be opened: DISPLAY or WAYLAND_DISPLAY is set (X11, Wayland), or the
    platform is macOS or Windows (which always have one for a desktop session)."""
    env = os.environ if env is None else env
    platform = sys.platform if platform is None else platform
    if platform == "darwin" or platform.startswith("win"):
        return True
    return bool(env.get("DISPLAY", "").strip() or env.get("WAYLAND_DISPLAY", "").strip())


def how_to_open(path) -> str:
    """The command that opens a recording, for a user to run where there is a display."""
    return f"rerun {shlex.quote(os.fspath(path))}"


def rerun_executable() -> str | None:
    """The ``rerun`` viewer installed with rerun-sdk in this Python's environment (found even
    when that environment is not activated), or None: then Rerun looks it up on PATH."""
    here = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    return str(here) if here.is_file() else None


def spawn_and_open(path) -> None:
    """Start a Rerun viewer (or use the one already listening on Rerun's port) and open the
    recording in it; the viewer runs on its own. Rerun's own API starts the process (this
    package starts no processes itself); raises on failure."""
    from rerun.experimental import ViewerClient
    client = ViewerClient.spawn(detach_process=True, executable_path=rerun_executable())
    client.open(str(Path(path).resolve()))


def open_recording(path, *, env=None, platform: str | None = None,
                   spawn=None) -> tuple[bool, str]:
    """Open a recording in the Rerun viewer: (opened, a line for the user, "" when opened).

    Without a display, or when the viewer cannot be started, nothing runs and the line says how
    to open the file. spawn : what starts the viewer on the file (default :func:`spawn_and_open`).
    """
    if not display_available(env, platform):
        return False, f"no display here (DISPLAY and WAYLAND_DISPLAY are unset); open the " \
                      f"recording where there is one with: {how_to_open(path)}"
    spawn = spawn_and_open if spawn is None else spawn
    try:
        spawn(path)
    except Exception as err:  # noqa: BLE001 - any failure of the viewer is one line, not a traceback
        why = " ".join(str(err).split()) or type(err).__name__
        return False, (f"could not start the Rerun viewer ({why}); open the recording with: "
                       f"{how_to_open(path)}")
    return True, ""


def _note(line: str) -> None:
    sys.stderr.write(f"samara: {line}\n")
    sys.stderr.flush()


def _is_recording(target: str) -> bool:
    return target.lower().endswith(".rrd")


#: the first bytes of a Rerun recording (RRF2 since Rerun 0.17; RRF0 and RRF1 before it)
RRD_MAGICS = (b"RRF2", b"RRF1", b"RRF0")


def check_recording(path: Path) -> None:
    """BadInput unless `path` begins as a Rerun recording does (its 4-byte header): a file of
    other bytes named .rrd is not handed to the viewer, nor advised to be."""
    try:
        with open(path, "rb") as f:
            head = f.read(4)
    except OSError as err:
        raise BadInput(f"view: cannot read {path}: {err.strerror or err}") from None
    if not head:
        raise BadInput(f"view: {path} is empty, not a Rerun recording")
    if head not in RRD_MAGICS:
        raise BadInput(f"view: {path} is not a Rerun recording (it does not begin with Rerun's "
                       "header, RRF2)")


def cmd_view(args) -> int:
    target = args.file
    if not target:
        raise BadInput("view: the file name is empty")
    if _is_recording(target):
        if args.overrides:
            raise BadInput("--set: applies to a configuration, not to a recording")
        path = Path(target)
        try:
            mode = path.stat().st_mode
        except (FileNotFoundError, NotADirectoryError):
            raise BadInput(f"view: {target}: no such recording") from None
        except OSError as err:  # a name too long, a folder that cannot be searched
            raise BadInput(f"view: cannot use {target}: {err.strerror or err}") from None
        if stat.S_ISDIR(mode):
            raise BadInput(f"view: {target} is a directory, not a recording")
        if not stat.S_ISREG(mode):
            raise BadInput(f"view: {target}: no such recording")
        check_recording(path)
        started, line = open_recording(path)
        if not started:
            _note(line)
            return EXIT_FAILED
        return EXIT_OK
    params = load_params(target, args.overrides)   # a bad configuration is bad input (exit 2)
    if not display_available():
        _note(f"no display here (DISPLAY and WAYLAND_DISPLAY are unset): the MuJoCo viewer needs "
              f"one; record a drop instead (samara drop {shlex.quote(target)} --rrd PATH) and open "
              "it where there is a display")
        return EXIT_FAILED
    return fly_in_viewer(params)


def flight(params):
    """(model, data, reset) of a still-air drop of `params` with the aerodynamics configured
    (hold over the RK4 stages, as a drop); reset() puts it back at release, 600 m up."""
    model = mjmodel.build_model(params, timestep=DEFAULT_DT)
    data = mujoco.MjData(model)

    def reset() -> None:
        mujoco.mj_resetData(model, data)
        callback.configure(model, data, params, hold=True)
        q, upflow = release(params, "still-air")
        set_lunar_state(model, data, params, q, altitude=600.0)
        callback.set_wind(data, (0.0, 0.0, upflow))
        mujoco.mj_forward(model, data)
    reset()
    return model, data, reset


def run_viewer(model, data, viewer, reset, *, speed: float = 1.0, clock=time.perf_counter,
               sleep=time.sleep, max_frames: int | None = None) -> int:
    """Step the drop in (scaled) real time while the passive viewer runs; returns the frames shown.

    viewer : what ``mujoco.viewer.launch_passive`` returns (is_running, lock, sync, cam). The
    callback must be installed around this (``samara_mj.mj.callback.installed``). At most
    ``_MAX_CATCH_UP_S`` of simulated time is stepped per frame; the drop is reset at the ground
    or on a non-finite state.
    """
    dt = model.opt.timestep
    wall0, sim0 = clock(), data.time
    frames = 0
    while viewer.is_running() and (max_frames is None or frames < max_frames):
        due = sim0 + speed * (clock() - wall0)
        n = int(min(due - data.time, _MAX_CATCH_UP_S) / dt)
        if n > 0:
            with viewer.lock():
                mujoco.mj_step(model, data, nstep=n)
                if data.qpos[2] <= 0.0 or not math.isfinite(float(data.qpos @ data.qpos)):
                    reset()
            if data.time < sim0 or due - data.time > _MAX_CATCH_UP_S:
                wall0, sim0 = clock(), data.time      # after a reset or a stall: real time anew
        viewer.sync()
        frames += 1
        sleep(0.002)
    return frames


def display_refused() -> str | None:
    """Why GLFW cannot open the display (``X11: Failed to open display :99``), or None when it
    can (it is then left initialised, as MuJoCo's viewer would leave it). Asked before the
    viewer starts: the viewer's own attempt prints GLFW's warning and MuJoCo's error on stderr
    and ends the process."""
    try:
        import glfw
    except ImportError:  # the viewer says what is missing
        return None
    reporting = glfw.ERROR_REPORTING
    glfw.ERROR_REPORTING = "ignore"  # the reason is read below, not printed as a warning
    try:
        if glfw.init():
            return None
        code, why = glfw.get_error()
    except Exception as err:  # noqa: BLE001 - a GLFW that cannot even be asked: one line
        return " ".join(str(err).split()) or type(err).__name__
    finally:
        glfw.ERROR_REPORTING = reporting
    if isinstance(why, bytes):
        why = why.decode("utf-8", "replace")
    return " ".join(str(why or "").split()) or f"GLFW error {code}"


def fly_in_viewer(params) -> int:
    """Open MuJoCo's passive viewer on a still-air drop of `params` until its window is closed."""
    import mujoco.viewer  # GUI toolkit bindings, loaded only when a window is opened

    refused = display_refused()
    if refused is not None:
        _note(f"cannot open the MuJoCo viewer: the display cannot be opened ({refused})")
        return EXIT_FAILED
    model, data, reset = flight(params)
    try:
        handle = mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)
    except (RuntimeError, OSError) as err:   # e.g. macOS without mjpython, a display refused
        _note(f"cannot open the MuJoCo viewer: {' '.join(str(err).split())}")
        return EXIT_FAILED
    with callback.installed(), handle as viewer:
        with viewer.lock():
            viewer.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            viewer.cam.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "centerbody")
            viewer.cam.distance = 1.5 * model.stat.extent
            viewer.cam.elevation = -20.0
        run_viewer(model, data, viewer, reset)
    return EXIT_OK


__all__ = ["RRD_MAGICS", "check_recording", "cmd_view", "display_available", "display_refused",
           "flight", "fly_in_viewer", "how_to_open", "open_recording", "rerun_executable",
           "run_viewer", "spawn_and_open"]
