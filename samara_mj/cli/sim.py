"""``samara drop``, ``samara compare`` and ``samara mjcf``: the MuJoCo side of the command line.

A drop's recording may be watched as it runs (``--connect``: streamed to a running Rerun viewer;
``--serve``: served by this process, which keeps serving for ``--serve-for`` seconds once the
drop has ended), and the drop may be drawn by MuJoCo's offscreen renderer (``--mp4``,
``--snapshot``: :mod:`samara_mj.sim.video`) beside its other outputs (docs/watching.md).
"""
from __future__ import annotations

import contextlib
import errno
import os
import secrets
import shlex
import shutil
import sys
import tempfile
import time
from pathlib import Path

from samara_mj.core import units
from samara_mj.core.config import dump_toml, load_config, load_params
from samara_mj.core.files import (OutputRefused, check_room, is_stream, no_room, room,
                                  write_atomic)
from samara_mj.sim.about import RecordingAbout, SteadyReference, overrides_digest
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.sim.export import write_outputs
from samara_mj.sim.series import SeriesLog, Tee, parse_channels
from samara_mj.steady import steady_state
from samara_mj.studies.compare import compare
from samara_mj.studies.report import comparison_dict, drop_dict, drop_table

from . import versions
from .common import EXIT_FAILED, EXIT_OK, BadInput, cannot_write, emit, inputs, output_path
from .view import open_recording
from .watch import (finish_video, live_dict, live_ended, live_started, video_lines,
                    drop_video, live_options, serve_on, video_outputs)

#: bytes a recording grows by per sample at most (a scene frame is about 0.9 KiB, the series
#: 0.1 KiB); with the recorder's batch of samples, the most one send can add to the file
_SAMPLE_BYTES = 1280
#: bytes kept free for the end of a recording (its footer: a manifest of every chunk), at least
_RESERVE = 256 * 1024
#: free bytes below which a recording is sent in smaller batches
_ROOMY = 64 << 20
#: the recorder calls between two looks at the room left on the disk
_WATCH_EVERY = 64
#: the recorder calls that carry a time (s) first and may add to the file
_WATCHED = ("add_state", "add_sample", "log_frame", "revolution")


def drop_options(args) -> DropOptions:
    scenario = "hand-launch" if args.hand_launch else ("tunnel" if args.tunnel else "still-air")
    kw = {"scenario": scenario}
    if args.duration is not None:
        kw["duration"] = args.duration
    if args.dt is not None:
        kw["dt"] = args.dt
    if args.spin is not None:
        kw["spin"] = units.hz_to_rad_s(args.spin)
    if args.sink is not None:
        kw["sink"] = units.ft_s_to_m_s(args.sink)
    try:
        return DropOptions(**kw)
    except ValueError as err:
        raise BadInput(f"--{str(err).partition(':')[0].replace('_', '-')}:"
                       f"{str(err).partition(':')[2]}") from None


def run_id() -> str:
    """A recording id of its own for each run (two runs opened together never merge)."""
    return f"{time.strftime('%Y%m%dT%H%M%S')}-{secrets.token_hex(3)}"


class Recording:
    """The recording a command writes: a :class:`DropRecorder` on the file that checks, every
    few samples, that the disk (and ``ulimit -f``) leaves room for the next batch and the file's
    end. When it does not, the run stops there with an OSError naming the file and the time,
    and the recording is finished with what ran. A character device or a pipe (``/dev/null``,
    ``/dev/stdout``) is recorded to a temporary file and copied through at the end: the device
    node is never replaced. Use as a context manager; hand it to the drop as its recorder.

    path : the file the user named (a link's target). make : the recorder's class
    (:class:`samara_mj.sim.recording.DropRecorder`). kw : its arguments.
    """

    def __init__(self, path: Path, make, **kw):
        self.path = Path(path)
        self._folder = Path(tempfile.mkdtemp(prefix="samara-rrd-")) if is_stream(path) else None
        where = self.path if self._folder is None else self._folder / "recording.rrd"
        check_room(where, 4 * _RESERVE)       # a full disk is found before the run, not after
        free, _ = room(where)
        if free < _ROOMY and "sample_batch" not in kw:  # little room: smaller batches, so that
            kw["sample_batch"] = max(256, int(free // (8 * _SAMPLE_BYTES)))  # most of it is used
        try:
            self.rec = make(where, **kw)
        except BaseException:
            self._cleanup()
            raise
        # the room one batch being written and one waiting need, at most
        self._need = 2 * getattr(self.rec, "_sample_batch", 8192) * _SAMPLE_BYTES
        self._calls = 0
        self._t = 0.0

    def __getattr__(self, name):
        if name == "rec" or name.startswith("__"):  # not yet made, or asked of the class
            raise AttributeError(name)
        attr = getattr(self.rec, name)
        if name not in _WATCHED:
            return attr

        def watched(t, *args, **kw):
            self._t = t
            self._calls += 1
            if self._calls % _WATCH_EVERY == 0:
                self._check()
            return attr(t, *args, **kw)
        self.__dict__[name] = watched      # found directly from now on
        return watched

    def _check(self) -> None:
        tmp = getattr(self.rec, "_tmp", None)
        try:
            size = os.path.getsize(tmp) if tmp is not None else 0
        except OSError:
            size = 0
        free, why = room(tmp if tmp is not None else self.path, size)
        if free < self._need + _RESERVE + size // 16:
            err = no_room(self.path, free, why, f"the drop stopped at t = {float(self._t):.3f} s "
                          "and the recording keeps what ran until then")
            err.stopped_at = float(self._t)
            raise err

    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.rec.__exit__(exc_type, exc, tb)   # finishes the file with what ran
            failed = getattr(self.rec, "close_error", None)
            if exc_type is not None and failed is not None:
                # the file could not be finished either (the disk filled while it was written):
                # the truth about what was kept, in the one line of the failure, or beside a
                # stop's (whose exit code stays the signal's)
                cause = " ".join(str(failed.__cause__ or failed).split())  # (Rerun's words)
                if not isinstance(exc, OSError):
                    sys.stderr.write(f"samara: warning: no recording was kept (it could not be "
                                     f"finished: {cause})\n")
                    return
                stopped = getattr(exc, "stopped_at", None)
                when = (f"the drop stopped at t = {stopped:.3f} s; " if stopped is not None
                        else "")
                free, why = room(self.path)
                raise no_room(self.path, free, why, f"{when}no recording was kept (it could not "
                              f"be finished: {cause})") from None
            if self._folder is not None and self.rec.path_written is not None:
                try:
                    write_atomic(self.path, Path(self.rec.path_written), flag="--rrd")
                except OSError as err:
                    if exc_type is None:
                        raise
                    sys.stderr.write(f"samara: warning: {cannot_write(err)}\n")
        finally:
            self._cleanup()

    def _cleanup(self) -> None:
        if self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)


def about(args) -> RecordingAbout:
    """What a recording says about the run: the configuration with its overrides resolved to
    TOML (defaults filled in, derived values left to be derived, so that it reads back to the
    same drop), the overrides, the command line of the process (``sys.argv``), the versions
    (``samara --version``'s line)."""
    overrides = tuple(args.overrides or ())
    cfg = load_config(args.config, overrides, fill_derived=False)
    argv = [os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "samara", *sys.argv[1:]]
    return RecordingAbout(config_toml=dump_toml(cfg), overrides=overrides,
                          command_line=shlex.join(argv), versions=versions())


def steady_reference(params) -> SteadyReference:
    """The steady state of the configuration (the paper's iteration, milliseconds), as the
    reference a drop's recording and figure draw beside the transient."""
    return SteadyReference.of(steady_state(params))


def rrd_path(args, params, label: str) -> Path | None:
    """The checked path of the recording (None with --no-rrd): --rrd, or by default
    ``recordings/NAME-LABEL.rrd`` (with a digest of the ``--set`` overrides when there are
    any); a path that cannot be written is bad input."""
    if args.no_rrd:
        return None
    if args.rrd is not None and args.rrd == "":
        raise BadInput("--rrd: the path is empty")
    from samara_mj.sim.rrd_file import default_path

    overrides = tuple(args.overrides or ())
    return output_path(args, args.rrd if args.rrd else
                       default_path(f"{params.name[:100]}-{label}", overrides), "--rrd")


def recorder(args, params, label: str, live: dict | None = None):
    """The recording the flags ask for (a :class:`Recording`, or None); a location that cannot
    be written is bad input (exit 2), a full disk a failure (exit 1), both before the run.
    The default file name carries a digest of the ``--set`` overrides when there are any
    (``recordings/model-5lb-drop-3fa2c1.rrd``); the recording holds :func:`about` the run.
    live : :func:`live_options` (the recording also streamed to a viewer, or served)."""
    path = rrd_path(args, params, label)
    if path is None:
        return None
    # the recorder's module loads rerun (about 0.3 s): only a drop that records imports it
    from samara_mj.sim import recording

    digest = overrides_digest(tuple(args.overrides or ()))
    streams = {k: live[k] for k in ("connect", "serve") if live and live.get(k) is not None}
    try:
        return Recording(path, recording.DropRecorder,
                         name=f"{params.name} {label}" + (f" {digest}" if digest else ""),
                         recording_id=f"{params.name}-{label}-{run_id()}",
                         vehicle_size_m=params.root_y + params.span, about=about(args), **streams)
    except OSError as err:
        if err.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EIO):
            raise
        raise BadInput(f"--rrd: {' '.join(str(err).split())}") from None


# --- watching the drop live -----------------------------------------------------------------

def _sink(*recorders):
    """What a drop records into: None, the one recorder, or a Tee of them."""
    chosen = [r for r in recorders if r is not None]
    return None if not chosen else chosen[0] if len(chosen) == 1 else Tee(*chosen)


def _series_outputs(args, rrd: Path | None) -> dict:
    """The checked paths of --csv, --parquet, --png (None where not asked) and the --channels;
    bad flags are bad input (exit 2), found before the drop runs. rrd : where the recording
    goes (--rrd or its default; None with --no-rrd): no series file may be it."""
    paths = {}
    for key in ("csv", "parquet", "png"):
        value = getattr(args, key)
        if value is not None and value == "":
            raise BadInput(f"--{key}: the path is empty")
        paths[key] = None if value is None else output_path(args, value, f"--{key}")
    png = paths["png"]
    if png is not None and not is_stream(png) and os.path.splitext(str(png))[1].lower() != ".png":
        # matplotlib would write PNG data under any name: a .jpg that is not one is refused
        raise BadInput(f"--png: the figure is written as PNG; give a path ending in .png, got "
                       f"{str(args.png)!r}")
    chosen = [p for p in paths.values() if p is not None]
    for p in chosen:
        if not is_stream(p):
            check_room(p, 4 * _RESERVE)  # a full disk: one line (exit 1) before the drop runs
    if len({os.path.realpath(p) for p in chosen}) < len(chosen):
        raise BadInput("--csv, --parquet, --png: two outputs name the same file")
    if rrd is not None and any(os.path.realpath(p) == os.path.realpath(rrd) for p in chosen):
        raise BadInput(f"--rrd: the recording ({rrd}) and a series file name the same file")
    channels = None
    if args.channels is not None:
        if paths["csv"] is None and paths["parquet"] is None:
            raise BadInput("--channels: selects the series of --csv or --parquet; give one of them")
        try:
            channels = parse_channels(args.channels)
        except ValueError as err:
            raise BadInput(f"--channels: {err}") from None
    return {"paths": paths, "channels": channels}


def _write_series(args, params, log: SeriesLog, outputs: dict,
                  steady: SteadyReference | None = None) -> dict:
    """Write the series files of a drop (the figure with the steady state beside the drop);
    refusals found only now are bad input."""
    try:
        written = write_outputs(log, **outputs["paths"], channels=outputs["channels"],
                                name=params.name, inputs=inputs(args), steady=steady)
    except OutputRefused as err:
        raise BadInput(str(err)) from None
    return {k: (str(v) if v is not None else None) for k, v in written.items()}


def _keep_series(args, params, log, outputs, steady=None) -> None:
    """A drop stopped (Ctrl-C, a signal, a full disk) or failed: keep the series of what ran,
    as the recording does."""
    if log is not None and len(log):
        try:
            _write_series(args, params, log, outputs, steady)
        except (OSError, BadInput) as err:
            sys.stderr.write(f"samara: warning: the series files were not written: {err}\n")


def _recorded(rec, run):
    """(result, error) of run(recorder) with the recording `rec` (or None): a failure to finish
    the recording after the run ended is returned, not raised, so that the result is shown."""
    result = None
    try:
        with rec if rec is not None else contextlib.nullcontext():
            result = run(rec)
    except OSError as err:
        if result is None:
            raise
        return result, err
    return result, None


def cmd_drop(args) -> int:
    params = load_params(args.config, args.overrides)
    options = drop_options(args)
    outputs = _series_outputs(args, rrd_path(args, params, "drop"))
    if args.open and args.no_rrd:
        raise BadInput("--open: there is no recording to open (--no-rrd)")
    live = live_options(args)
    video = None
    if getattr(args, "draws", False):  # checked against every other output, --rrd's default too
        taken = {f"--{k}": p for k, p in outputs["paths"].items()}
        video = video_outputs(args, options, {**taken, "--rrd": rrd_path(args, params, "drop")})
    if video is not None:
        try:
            drawing = drop_video(args, params, video)
        except RuntimeError as err:  # no OpenGL backend works: said before the drop runs
            sys.stderr.write(f"samara: error: {err}\n")
            return EXIT_FAILED
    else:
        drawing = None
    try:
        rec = recorder(args, params, "drop", live)
    except BaseException:
        if drawing is not None:
            drawing.abort()
        raise
    live_started(rec, live)
    log = SeriesLog() if any(outputs["paths"].values()) else None
    steady = None

    def drop(r):
        # the steady state beside the transient where it is drawn (the recording, the figure):
        # solved once every output has been checked, inside the recording's context
        nonlocal steady
        if r is not None or outputs["paths"]["png"] is not None:
            steady = steady_reference(params)
            if r is not None:
                r.add_steady(steady)
        return run_drop(params, options, recorder=_sink(r, log, drawing))
    try:
        result, failed = _recorded(rec, drop)
    except BaseException:
        _keep_series(args, params, log, outputs, steady)
        if drawing is not None:  # what was drawn of the drop is kept, as the series are
            try:
                drawing.close()
            except Exception as err:  # noqa: BLE001 - the first failure is the one reported
                sys.stderr.write(f"samara: warning: the video was not written: {err}\n")
        if rec is not None:
            rec.stop_serving()
        raise
    live_ended(rec)
    d = drop_dict(result)
    d["rrd"] = str(rec.path) if rec is not None and failed is None else None
    files = _write_series(args, params, log, outputs, steady) if log is not None else {}
    for key in ("csv", "parquet", "png"):
        d[key] = files.get(key)
    drawn, failed_video = finish_video(drawing, video, result)
    d.update(drawn)
    d["live"] = live_dict(rec, live)
    emit(args, d, drop_table(d) + video_lines(d))
    if failed is not None or failed_video is not None:  # the result is shown; the file named
        for err in (failed, failed_video):
            if err is not None:
                sys.stderr.write(f"samara: {cannot_write(err)}\n")
        if rec is not None:
            rec.stop_serving()
        return EXIT_FAILED
    if args.open and rec is not None:
        started, line = open_recording(rec.path)
        if not started:
            sys.stderr.write(f"samara: {line}\n")
            sys.stderr.flush()
    serve_on(rec, live["serve_for"])
    return EXIT_OK if result.converged else EXIT_FAILED


def cmd_compare(args) -> int:
    params = load_params(args.config, args.overrides)
    options = drop_options(args)
    live = live_options(args)
    rec = recorder(args, params, "compare", live)
    live_started(rec, live)
    try:
        c, failed = _recorded(rec, lambda r: compare(params, options, recorder=r,
                                                     cant=units.deg_to_rad(args.cant)))
    except BaseException:
        if rec is not None:
            rec.stop_serving()
        raise
    live_ended(rec)
    out = comparison_dict(c)
    out["transient"]["rrd"] = str(rec.path) if rec is not None and failed is None else None
    if live["connect"] is not None or live["serve"] is not None:
        out["transient"]["live"] = live_dict(rec, live)
    emit(args, out, compare_text(out))
    if failed is not None:
        sys.stderr.write(f"samara: {cannot_write(failed)}\n")
        if rec is not None:
            rec.stop_serving()
        return EXIT_FAILED
    serve_on(rec, live["serve_for"])
    return EXIT_OK if c.converged else EXIT_FAILED


def compare_text(d: dict) -> str:
    lines = [f"{d['name']}: three ways to the steady descent"]
    lines.append(f"  {'':<12}{'sink ft/s':>12}{'spin Hz':>12}{'cone deg':>12}   status")
    for key in ("paper", "mujoco", "transient"):
        r = d[key]
        if r["converged"]:
            lines.append(f"  {key:<12}{r['sink_rate_ft_s']:>12.4f}{r['spin_rate_hz']:>12.4f}"
                         f"{r['cone_angle_deg']:>12.4f}   {r['message']}")
        else:
            lines.append(f"  {key:<12}{'-':>12}{'-':>12}{'-':>12}   NOT CONVERGED: {r['message']}")
    for key, diff in d["rel_diff"].items():
        lines.append(f"  {key} vs paper: sink {diff['sink_rate']:.1e}, spin {diff['spin_rate']:.1e}, "
                     f"cone {diff['cone_angle']:.1e} (relative)")
    v = d.get("validation")
    if v:
        drift = max(v["max_rel_drift"].values())
        lines.append(f"  started at the MuJoCo Newton state: {v['revolutions']} revolutions, "
                     f"largest drift {drift:.1e} (relative): {v['status']}")
    st = d.get("stability")
    if st:
        lines.append(f"  stability: {st['message']}")
        for m in st["modes"][:5]:
            per = f", {m['frequency_hz']:.4g} Hz" if m["frequency_hz"] else ""
            if m["growth_time_s"]:
                tc = f"growth time {m['growth_time_s']:.3g} s"
            elif m["decay_time_s"]:
                tc = f"decay time {m['decay_time_s']:.3g} s"
            else:
                tc = "neutral"
            lines.append(f"    {m['label']:<13} {tc}{per}")
    sc = d.get("scan")
    if sc:
        radii = ", ".join(("never" if r is None else f"{r:.1f} ft") + f" at {h} ft"
                          for h, r in sc["radius_ft_at_altitude_ft"].items())
        lines.append(f"  scan: {sc['scan_rate_hz']:.2f} Hz, {sc['advance_per_revolution_ft']:.2f} ft per "
                     f"revolution, half-angle {sc['half_angle_deg']:.2f} deg; radius {radii}")
    if d["transient"].get("rrd"):
        lines.append(f"  recording: {d['transient']['rrd']}")
    return "\n".join(lines)


__all__ = ["about", "cmd_compare", "cmd_drop", "compare_text", "drop_options", "drop_video",
           "live_options", "recorder", "rrd_path", "run_id", "serve_on", "steady_reference",
           "video_outputs"]
