"""Watching a drop: a live Rerun viewer (``--connect``, ``--serve``), the video and the pictures
(``--mp4``, ``--snapshot``) of ``samara drop``, their checks before the work and their lines after.
"""
from __future__ import annotations

import os
import sys
import time
import warnings
from pathlib import Path

from samara_mj.core.files import check_room, is_stream
from samara_mj.core.signals import Terminated

from .common import BadInput, output_path
from .parsers import SERVE_FOR_S

#: bytes free a video or a picture needs before the drop starts (as much as a recording's start)
_ROOM_NEEDED = 1 << 20


def live_options(args) -> dict:
    """The checked --connect, --serve and --serve-for: {"connect": URL or None, "serve": (address,
    port) or None, "serve_for": s}. Bad flags (a URL Rerun does not accept, a port this process
    cannot listen on, either without a recording) are bad input, found before the drop."""
    connect, serve = getattr(args, "connect", None), getattr(args, "serve", None)
    serve_for = getattr(args, "serve_for", None)
    if serve_for is not None and serve is None:
        raise BadInput("--serve-for: says how long --serve serves; give --serve too")
    if connect is None and serve is None:
        return {"connect": None, "serve": None, "serve_for": 0.0}
    flag = "--connect" if connect is not None else "--serve"
    if args.no_rrd:
        raise BadInput(f"{flag}: streams the recording, and --no-rrd asks for none; drop one of "
                       "them")
    from samara_mj.sim import recording

    out = {"connect": None, "serve": None,
           "serve_for": SERVE_FOR_S if serve_for is None else float(serve_for)}
    if connect is not None:
        try:
            out["connect"] = recording.viewer_url(connect)
        except ValueError as err:
            raise BadInput(f"--connect: {err}") from None
    if serve is not None:
        try:
            out["serve"] = recording.serve_address(serve)
            recording.check_serve_address(*out["serve"])
        except ValueError as err:
            raise BadInput(f"--serve: {err}") from None
        except OSError as err:
            raise BadInput(f"--serve: {err} (a Rerun viewer listens on 9876 by default; give "
                           "another port, e.g. --serve 9877)") from None
    return out


def live_started(rec, live: dict) -> None:
    """The lines of a live recording as it opens: a viewer that could not be reached, and where
    this process serves the drop."""
    if rec is None:
        return
    for note in getattr(rec, "live_notes", ()):
        sys.stderr.write(f"samara: warning: --connect: {note}\n")
    if getattr(rec, "serve_url", None):
        url = rec.serve_url
        sys.stderr.write(f"samara: serving the drop live at {url}; watch it with: rerun {url}\n")
    sys.stderr.flush()


def live_dict(rec, live: dict) -> dict | None:
    """What the JSON says of the live stream (None when none was asked for)."""
    if live["connect"] is None and live["serve"] is None:
        return None
    return {"connect": live["connect"],
            "streamed": rec is not None and getattr(rec, "connect_url", None) is not None,
            "serve": getattr(rec, "serve_url", None) if rec is not None else None,
            "serve_for_s": live["serve_for"] if live["serve"] is not None else None,
            "notes": list(getattr(rec, "live_notes", ())) if rec is not None else [],
            "error": getattr(rec, "live_error", None) if rec is not None else None}


def live_ended(rec) -> None:
    """The line of a live stream that ended badly (a viewer gone during the drop)."""
    error = getattr(rec, "live_error", None) if rec is not None else None
    if error:
        written = rec.path if rec.path_written is not None else "the recording"
        sys.stderr.write(f"samara: warning: the live stream did not end cleanly ({error}); "
                         f"{written} is complete\n")
        sys.stderr.flush()


def serve_on(rec, seconds: float, *, sleep=time.sleep) -> None:
    """Keep the recording's gRPC server up for `seconds` once the drop has ended (one line says
    so), or until Ctrl-C or SIGTERM, then shut it down; nothing when it is not serving."""
    if rec is None or not getattr(rec, "serving", False):
        return
    try:
        if seconds > 0:
            sys.stderr.write(f"samara: the drop has ended and {rec.path} is written; still serving "
                             f"it at {rec.serve_url} for {seconds:g} s (--serve-for), until Ctrl-C "
                             "or SIGTERM\n")
            sys.stderr.flush()
            deadline = time.monotonic() + seconds
            while (left := deadline - time.monotonic()) > 0:
                sleep(min(left, 0.25))
    except (KeyboardInterrupt, Terminated):
        pass                     # the way to stop serving: the drop's outcome is the exit code
    finally:
        rec.stop_serving()


# --- drawing the drop -----------------------------------------------------------------------

def _suffix_is(path, name: str, suffix: str) -> bool:
    """Whether the output `name` (as given; `path` where it leads) ends in `suffix`: a character
    device or a pipe is written through whatever its name."""
    return is_stream(Path(path)) or os.path.splitext(str(name))[1].lower() == suffix


def video_outputs(args, options, taken: dict) -> dict | None:
    """The checked --mp4, --mp4-mode and --snapshot (None when the drop draws nothing):
    {"mp4": path or None, "mode", "snapshots": ((t s, path), ...)}. Bad input (exit 2), found
    before the drop: a path the output checks refuse, an --mp4 not ending in .mp4, a snapshot
    FILE not ending in .png or a time past --duration, two outputs naming the same file (taken:
    flag -> path of the drop's other outputs, the recording's default included)."""
    mp4, shots = getattr(args, "mp4", None), list(getattr(args, "snapshot", None) or ())
    if mp4 is None and not shots:
        return None
    chosen = dict(taken)
    out = {"mp4": None, "mode": args.mp4_mode, "snapshots": ()}
    if mp4 is not None:
        if mp4 == "":
            raise BadInput("--mp4: the path is empty")
        path = output_path(args, mp4, "--mp4")
        if not _suffix_is(path, mp4, ".mp4"):
            raise BadInput(f"--mp4: the video is written as MP4 (H.264); give a path ending in "
                           f".mp4, got {mp4!r}")
        out["mp4"] = chosen["--mp4"] = path
    snapshots = []
    for i, (t, name) in enumerate(shots):
        path = output_path(args, name, "--snapshot")
        if not _suffix_is(path, name, ".png"):
            raise BadInput(f"--snapshot: the picture is written as PNG; give a FILE ending in "
                           f".png, got {name!r}")
        if t > options.duration:
            raise BadInput(f"--snapshot: {t:g} s is past the drop's end (--duration "
                           f"{options.duration:g} s)")
        snapshots.append((t, path))
        chosen[f"--snapshot {t:g}:{name}" if len(shots) > 1 else "--snapshot"] = path
    out["snapshots"] = tuple(snapshots)
    for p in (out["mp4"], *(p for _, p in snapshots)):
        if p is not None and not is_stream(p):
            check_room(p, _ROOM_NEEDED)
    seen: dict[str, str] = {}
    for flag, p in chosen.items():
        if p is None:
            continue
        real = os.path.realpath(p)
        if real in seen:
            raise BadInput(f"{flag}: names the same file as {seen[real]} ({p})")
        seen[real] = flag
    return out


def _gl_line(err: Exception, chosen: str | None, warned=()) -> str:
    """The line of a drawing that cannot start: MUJOCO_GL, how it came, MuJoCo's reason (and
    what the backend warned of first)."""
    gl = os.environ.get("MUJOCO_GL")
    how = (f"MUJOCO_GL={chosen} (chosen because there is no display)" if chosen else
           f"MUJOCO_GL={gl}" if gl is not None else "MUJOCO_GL unset (MuJoCo's default, GLFW)")
    why = " ".join(str(err).split()) or type(err).__name__
    if warned:
        why += f" ({' '.join(str(warned[0]).split())})"
    return (f"--mp4/--snapshot: MuJoCo cannot draw here with {how}: {why}; set MUJOCO_GL to egl "
            "(a GPU or Mesa's EGL) or osmesa (software), or run where there is a display")


def drop_video(args, params, video: dict):
    """The drop's :class:`samara_mj.sim.video.DropVideo`, its renderer tried first (so that a
    machine where no OpenGL backend works is told before the drop runs). RuntimeError with the
    line (:func:`_gl_line`) when it cannot draw."""
    import mujoco

    from samara_mj.sim.video import DropVideo, VideoOptions

    v = DropVideo(params, VideoOptions(mp4=video["mp4"], snapshots=video["snapshots"],
                                       mode=video["mode"]))
    with warnings.catch_warnings(record=True) as said:  # GLFW warns before MuJoCo raises
        warnings.simplefilter("always")
        try:
            w, h = v.options.size
            mujoco.Renderer(v.model, h, w).close()
        except Exception as err:  # noqa: BLE001 - whatever the backend raises, it cannot draw
            v.abort()
            raise RuntimeError(_gl_line(err, getattr(args, "gl_chosen", None),
                                        [str(m.message) for m in said])) from None
    return v


def finish_video(v, video: dict, result) -> tuple[dict, OSError | None]:
    """Write the video and the snapshots drawn; the JSON's part (files, frames, the snapshots the
    drop did not reach) and a failure to write, returned so that the result is still shown."""
    out = {"mp4": None, "mp4_mode": None, "mp4_frames": None, "snapshots": [],
           "snapshots_missed": []}
    if v is None:
        return out, None
    failed = None
    try:
        v.close()
    except OSError as err:
        failed = err
    written = {os.path.realpath(p) for p in v.written}
    missed = set(v.missed)
    if video["mp4"] is not None:
        out["mp4_mode"], out["mp4_frames"] = video["mode"], int(v.frames)
        if os.path.realpath(video["mp4"]) in written:
            out["mp4"] = str(video["mp4"])
    for t, path in video["snapshots"]:
        if t in missed:
            out["snapshots_missed"].append({"t_s": t, "png": str(path)})
        elif os.path.realpath(path) in written:
            out["snapshots"].append({"t_s": t, "png": str(path)})
    if out["snapshots_missed"]:
        end = float(result.sim_time) if result is not None else None
        where = f"the drop ended at t = {end:.3f} s ({result.message})" if end is not None \
            else "the drop ended"
        times = ", ".join(f"{s['t_s']:g} s ({s['png']})" for s in out["snapshots_missed"])
        sys.stderr.write(f"samara: warning: --snapshot: {where} before {times}: not drawn\n")
        sys.stderr.flush()
    return out, failed


def video_lines(d: dict) -> str:
    lines = []
    if d.get("mp4"):
        lines.append(f"  video: {d['mp4']} ({d['mp4_frames']} frames, {d['mp4_mode']})")
    for shot in d.get("snapshots") or ():
        lines.append(f"  snapshot at {shot['t_s']:g} s: {shot['png']}")
    for shot in d.get("snapshots_missed") or ():
        lines.append(f"  snapshot at {shot['t_s']:g} s: not reached ({shot['png']} not written)")
    live = d.get("live")
    if live and live.get("serve"):
        lines.append(f"  served at: {live['serve']}")
    if live and live.get("connect"):
        state = "streamed" if live["streamed"] else "not reached"
        lines.append(f"  viewer {live['connect']}: {state}")
    return "".join("\n" + line for line in lines)


__all__ = ["drop_video", "finish_video", "live_dict", "live_ended", "live_options", "live_started",
           "serve_on", "video_lines", "video_outputs"]
