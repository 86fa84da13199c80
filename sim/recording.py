"""Rerun recordings of drops: :class:`DropRecorder` writes a drop's scene and series to an ``.rrd``.

A drop hands the recorder its raw state every sample (``add_state``, the interface of
:mod:`samara_mj.sim.series`), which is only copied into preallocated arrays; when the buffer is
full (every ``sample_batch`` samples) and at close, everything else is done in bulk, vectorized:
the unit conversions (:func:`samara_mj.sim.series.sample_columns`), the choice of the samples that
get a scene frame (:class:`samara_mj.sim.frame_clock.FrameClock`), the scene of those frames
(:class:`samara_mj.sim.scene_frames.SceneFrames`). It is all sent in columns
(``RecordingStream.send_columns``, the columns built from numpy as Arrow arrays:
:mod:`samara_mj.sim.rerun_columns`), so the SDK is called once per entity per batch, not once per
value. ``add_sample``/``frame_due``/``log_frame`` drive the same recording by hand.

The file is written under a temporary name and renamed onto the target once finished and checked
(:mod:`samara_mj.sim.rrd_file`): an interrupted run leaves either the complete recording of what
ran or nothing.

The command line imports this module only when a drop records (``samara_mj.cli.sim.recorder``),
so that a command that records nothing (``--no-rrd``, ``steady``) does not load rerun.

Units: the scene is in metres (SI, world axes, +z up, the ground at z = 0); the series are in the
user's units, named by their key (``sink_rate_ft_s``, ``spin_rate_hz``, ``cone_angle_deg``,
``tension_leading_edge_lbf`` ...), the unit also in the plotted series name.

Entities::

    /world                      view coordinates (right-handed, z up)
    /world/vehicle              Transform3D per frame: a translation only, to the centerbody c.m.
                                (a frame that moves with the vehicle but keeps the world's axes)
    /world/vehicle/centerbody   Transform3D per frame: the centerbody's rotation; ./body its
                                cylinder (static)
    /world/vehicle/turning      Transform3D per frame: the turn about the vertical by the
                                centerbody's yaw (the turning view's origin)
    /world/vehicle/tip          Transform3D per frame relative to /world/vehicle; ./rod its
                                capsule
    /world/vehicle/cords        the four cords, LineStrips3D coloured by tension (relative, m)
    /world/vehicle/wing         the wing surface, a two-triangle Mesh3D (relative, m)
    /world/trail                the descent trail (the centerbody path): a segment a frame
    /world/scan                 the sensor's ground scan (boresight hits on z = 0): a segment a
                                frame
    /world/sensor_ray           the boresight from the centerbody to the ground (empty when it
                                misses)
    /series/<group>/<key>       Scalars; groups sink, spin, angles, tensions, inflow, other
    /series/strobe/rev_<key>    one point per whole revolution: the means over it (sink ft/s,
                                spin Hz, cone deg), markers on the sink, spin and angle plots
    /series/<group>/steady_<key>
                                the steady state of the same configuration (sink ft/s, spin Hz,
                                cone deg), logged with each sample of <key>: a flat line on its
                                plot
    /__properties/samara        recording properties: the configuration (TOML), the overrides, the
    /__properties/steady        command line, the versions; the steady state or why there is none
                                (:mod:`samara_mj.sim.recording_about`)

The blueprint (:func:`samara_mj.sim.blueprint.blueprint`): the main 3D view has its origin on
``/world/vehicle``, so it follows the vehicle (body-centred, world axes: the wing is seen spinning
and coning in place and fills the view); a second 3D view on ``/world`` shows the trail and the
scan; a third, beside them, has its origin on ``/world/vehicle/turning`` and shows the vehicle
in a frame that turns with the centerbody's yaw (the wing stands still there, its flap and the
tip's twist seen as they change); sink, spin, the angles, the cord tensions and the in-flow each
have a time-series plot of their own (one unit per plot), legends in the lower right corner.

Frames: at ``frames_per_revolution`` frames per revolution of the spin, between
``display_rate_hz`` and ``max_frame_rate_hz`` (:class:`samara_mj.sim.frame_clock.FrameRule`).
The trail and the scan grow a segment a frame: each frame logs, on one entity, the segment from
the frame before's point to its own (none across a break, a frame whose boresight misses the
ground), and the world view shows each of the two entities over a visible time range, from the
release (or ``trail_s`` seconds back) to the time cursor, so the whole line up to the cursor is
drawn without any frame re-sending what came before.

Live: ``connect`` streams the recording to a running Rerun viewer as it is made, and ``serve``
makes this process a gRPC server that viewers connect to (:func:`serve_address`); both are extra
sinks beside the file (``rr.set_sinks(rr.FileSink(tmp), rr.GrpcSink(url), ...)``), so the
``.rrd`` gets exactly what an offline recording gets. A viewer that is not there never holds the
drop up: its port is tried first (:func:`probe_viewer`, a TCP connect of at most
``PROBE_TIMEOUT_S``), and where nothing answers the recording goes to the file only and
:attr:`DropRecorder.live_notes` says why (Rerun itself would wait 5 s to connect and 5 s more at
the end). A viewer lost during the drop costs the stream, never the file: the end of the
recording waits at most ``LIVE_FLUSH_S`` for the viewer and :attr:`DropRecorder.live_error`
says what happened. The server is a second stream of the same recording id that logs nothing
and only holds Rerun's gRPC server (``rr.GrpcServerSink``); the recording streams into it as into
any viewer, so the file is finished when the drop ends while the server, which keeps everything
it received in memory for viewers that connect late, serves on until :meth:`stop_serving`.

Determinism: the recording id is deterministic (the name unless given), the SDK's wall-clock
``log_time`` timeline and the recording start-time property are turned off and the batcher has no
time trigger, so two identical runs decode to identical data (``reader.content_digest``). The
files are not byte-identical: every row and chunk id is a Rerun TUID (wall-clock nanoseconds plus
a random counter) and the embedded blueprint is a separate store with a random id, random
view/container UUIDs and its own ``log_time``; none of these is settable through the 0.41 Python
API.
"""
from __future__ import annotations

import contextlib
import math
import os
import pathlib
import shutil
import threading
from datetime import timedelta

import numpy as np
import rerun as rr

from samara_mj.core.signals import deferred

from .about import RecordingAbout, SteadyReference
from .blueprint import (APPLICATION_ID, NS, SCAN, STROBE, TIMELINE, TRAIL, TURNING, VEHICLE,
                        blueprint, scene_styles, series_entity, series_group, series_label)
from .frame_clock import FrameClock, FrameRule
from .live import (DEFAULT_PORT, DEFAULT_VIEWER_URL, PROBE_TIMEOUT_S, _local_url,
                   check_serve_address, probe_viewer, serve_address, viewer_address, viewer_url)
from .recording_about import send_properties
from .rrd_file import (RECORDINGS_DIR, default_path, move_into_place, prepare_output,
                       temporary_path)
from .scene_frames import FramePoses, SceneFrames
from .series import DropLayout, StateBuffer, _NoDrop, sample_columns
from .series_queue import SeriesQueue

# the module's private names that the recording tests reach for (close() looks _validate_rrd up
# here, so a test can replace it)
from .rrd_file import validate_rrd as _validate_rrd
from .scene_frames import HIGH_RGB as _HIGH_RGB, SLACK_RGB as _SLACK_RGB  # noqa: F401
from .scene_frames import Trail as _Trail, quats_xyzw as _quats_xyzw  # noqa: F401


#: seconds the end of a recording waits for a live viewer to take what is left
LIVE_FLUSH_S = 10.0
#: seconds the end of a recording waits for Rerun's file writer (a writer that died on a full
#: disk would otherwise be waited on for ever)
FILE_FLUSH_S = 120.0


def _within(fn, seconds: float, what: str) -> None:
    """fn() on a thread of its own, waited on at most `seconds`: OSError naming `what` when it
    has not returned by then (the thread is a daemon, left to the process's exit)."""
    failed: list[BaseException] = []

    def call():
        try:
            fn()
        except BaseException as err:  # handed to the caller
            failed.append(err)

    th = threading.Thread(target=call, name=f"samara-{what}", daemon=True)
    th.start()
    th.join(seconds)
    if th.is_alive():
        raise OSError(f"Rerun's file writer did not finish {what} within {seconds:g} s")
    if failed:
        raise failed[0]


def _sigint_deferred():
    """Hold off Ctrl-C, and SIGTERM and SIGHUP where the command line handles them (in the main
    thread), while a batch is sent or the file is finished (:func:`samara_mj.core.signals.deferred`)."""
    return deferred()


class DropRecorder:
    """Records a drop into a Rerun ``.rrd`` file; see the module docstring.

    path : the output file (None: :func:`default_path` of `name`). A missing ``recordings/``
        directory (relative to the current directory, the default location) is created; any
        other missing directory is refused.
    name : the recording's name (shown in the viewer) and, by default, its recording id.
    recording_id : the Rerun recording id (default: `name`; the same id gives the same recording).
    frames : the scene's frame rate against the spin (:class:`FrameRule`: 24 frames per
        revolution, 30 to 600 a simulated second, by default).
    vehicle_size_m : how far the wing reaches from the centerbody, m (frames the vehicle view;
        see :func:`samara_mj.sim.blueprint.blueprint`).
    tension_scale_n : cord tension drawn full red (default: the largest seen so far).
    trail_s : how many seconds of the trail and the scan the world view shows behind the time
        cursor, s (None: all of them, from the release).
    sample_batch : samples buffered before they are sent: the states of :meth:`add_state` (the
        buffer is preallocated at this size, 8192 states ~ 3 MB, 16 s of a drop; their frames go
        with them: each send has a fixed cost, so fewer and larger batches are cheaper) and,
        separately, the rows of :meth:`add_sample`. frame_batch : frames of :meth:`log_frame`
        buffered.
    about : what the recording says about its drop (:class:`samara_mj.sim.about.RecordingAbout`:
        the configuration, overrides, command line, versions), sent as recording properties when
        it opens (None: nothing). The steady state of the configuration comes later, if at all
        (:meth:`add_steady`).
    connect : a viewer's URL or port (:func:`viewer_url`) to stream the recording to as well;
        where nothing answers there the recording goes to the file only and
        :attr:`live_notes` says so. serve : (address, port) to serve the recording on over gRPC
        (:func:`serve_address`; :attr:`serve_url` is what a viewer connects to) until
        :meth:`stop_serving`. See the module docstring (Live).

    A drop feeds it through :meth:`start` and :meth:`add_state` (see :mod:`samara_mj.sim.series`):
    a sample costs a copy into the state buffer, and when that is full the series, the choice of
    the frames (:meth:`frame_due`'s rule, run over the buffered spins) and the scene are computed
    in bulk and sent. :meth:`add_sample`, :meth:`frame_due` and :meth:`log_frame` drive the same
    recording by hand (one call per value or frame).

    The output location is checked here, before any simulation: a missing or non-writable
    directory raises an ``OSError`` subclass naming the path. Use as a context manager: on normal
    exit and on any exception (KeyboardInterrupt included) :meth:`close` keeps the complete
    recording of what ran, then the exception propagates.
    """

    #: why the file could not be finished when the recorder was left by an exception (the
    #: exception itself goes on; there is then no file), else None
    close_error: OSError | None = None

    def __init__(self, path=None, *, name: str, recording_id: str | None = None,
                 frames: FrameRule = FrameRule(), vehicle_size_m: float | None = None,
                 tension_scale_n: float | None = None, trail_s: float | None = None,
                 sample_batch: int = 8192, frame_batch: int = 120,
                 about: RecordingAbout | None = None, connect: str | None = None,
                 serve: tuple[str, int] | None = None):
        self._closed = True                  # until the stream is open (abort/__del__ safety)
        self._server = None                  # the stream that holds the gRPC server (serve)
        if not isinstance(frames, FrameRule):
            raise TypeError(f"frames must be a FrameRule, not {frames!r}")
        if tension_scale_n is not None and not (math.isfinite(tension_scale_n) and tension_scale_n > 0):
            raise ValueError(f"tension_scale_n must be positive, not {tension_scale_n!r}")
        if trail_s is not None and not (isinstance(trail_s, (int, float)) and math.isfinite(trail_s)
                                        and trail_s > 0):
            raise ValueError(f"trail_s must be a positive number of seconds or None, not {trail_s!r}")
        self.path = default_path(name) if path is None else pathlib.Path(os.fspath(path))
        prepare_output(self.path)
        self.name = str(name)
        self.recording_id = str(recording_id) if recording_id is not None else self.name
        self._tmp = temporary_path(self.path)
        self._clock = FrameClock(frames)
        self._sample_batch = max(1, int(sample_batch))
        self._layout: DropLayout | None = None
        self._states = _NoDrop("DropRecorder.add_state before start(layout)")
        self._n_states = 0                              # states processed (sent or pending)
        self.path_written: pathlib.Path | None = None
        self.about = about
        self.steady: SteadyReference | None = None
        #: the viewer the recording streams to (None: none), what a viewer connects to when
        #: this process serves, what kept the stream from a viewer, and how a stream ended badly
        self.connect_url: str | None = None
        self.serve_url: str | None = None
        self.live_notes: list[str] = []
        self.live_error: str | None = None
        live = []                            # the gRPC URLs streamed to
        if connect is not None:
            url = viewer_url(connect)
            why = probe_viewer(url)
            if why is None:
                self.connect_url = url
                live.append(url)
            else:
                self.live_notes.append(f"the stream could not reach a Rerun viewer at {url} "
                                       f"({why}); the drop is recorded to {self.path} only")
        if serve is not None:
            host, port = serve
            check_serve_address(host, port)
            local = _local_url(host, port)
            if local in live:
                raise ValueError(f"serve: {local} is the viewer the recording streams to")
            self._server = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id,
                                              send_properties=False)
            rr.set_sinks(rr.GrpcServerSink(bind_ip=host, port=port), recording=self._server)
            self.serve_url = local
            live.append(local)
        self._live = bool(live)

        batcher = rr.ChunkBatcherConfig(flush_tick=timedelta(days=3650), flush_num_bytes=1 << 20,
                                        flush_num_rows=4096)
        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id,
                                       send_properties=False, batcher_config=batcher)
        self._rec.set_log_time_enabled(False)
        self._rec.set_log_tick_enabled(False)
        self._series = SeriesQueue(self._rec, self._sample_batch)
        self._frames = SceneFrames(self._rec, tension_scale_n, frame_batch)
        try:
            view = blueprint(vehicle_size_m, trail_s)
            if live:                     # the file and the viewers get the same stream
                rr.set_sinks(rr.FileSink(str(self._tmp)), *(rr.GrpcSink(u) for u in live),
                             default_blueprint=view, recording=self._rec)
            else:
                self._rec.save(self._tmp, default_blueprint=view)
        except Exception as e:
            with contextlib.suppress(Exception):
                self._rec.disconnect()
            with contextlib.suppress(OSError):
                self._tmp.unlink()
            self.stop_serving()
            raise OSError(f"cannot write recording {self.path}: {e}") from None
        self._closed = False
        self._rec.send_recording_name(self.name)
        if about is not None:
            send_properties(self._rec, about.properties())
        for entity, batches in scene_styles():
            self._rec.log(entity, batches, static=True)

    # -- counts -------------------------------------------------------------------------------
    @staticmethod
    def _ns(t: float) -> int:
        return int(round(float(t) * NS))

    @property
    def n_samples(self) -> int:
        """Samples taken: states of :meth:`add_state` and calls of :meth:`add_sample`."""
        return self._n_states + self._states.n + self._series.n_rows

    @property
    def n_frames(self) -> int:
        """Scene frames made (sent or pending)."""
        return self._frames.n_frames

    @property
    def n_revolutions(self) -> int:
        """Strobe points logged: calls of :meth:`revolution`."""
        return self._series.n_revolutions

    @property
    def max_spin(self) -> float:
        """The fastest |spin| seen by the frame rule, rad/s."""
        return self._clock.max_spin

    # -- the frame rule -----------------------------------------------------------------------
    def revolution(self, t: float, *, sink: float, spin: float, cone: float) -> None:
        """The end of a whole revolution at sim time t (s): the means over it, SI (sink m/s,
        spin rad/s, cone rad), logged as one strobe point each in ft/s, Hz and deg."""
        self._require_open()
        self._series.revolution(self._ns(t), sink=sink, spin=spin, cone=cone)

    def frame_rate(self, spin: float | None = None) -> float:
        """Scene frames per simulated second, Hz, at spin (rad/s; None: the last one given)."""
        return self._clock.rate(spin)

    def frame_due(self, t: float, spin: float | None = None) -> bool:
        """True when sim time t (s) has reached the next scene frame; spin (rad/s) is the current
        spin, which sets the frame rate (:meth:`frame_rate`) of the frames from here on.

        The first call is due. Frames are spaced 1/rate apart on average (the next one is due a
        frame interval after the previous one was due, not after it came), so a rate that is not
        a whole fraction of the sample rate is still kept. (The states of :meth:`add_state` get
        their frames by the same rule, in bulk: :meth:`FrameClock.due_rows`.)
        """
        self._process_states()           # the rule's state as the states before this left it
        return self._clock.due(self._ns(t), spin)

    # -- a drop's states ----------------------------------------------------------------------
    def start(self, layout: DropLayout) -> None:
        """The drop's constants (:class:`samara_mj.sim.series.DropLayout`), before its first
        :meth:`add_state`; the state buffer is allocated here (``sample_batch`` rows)."""
        self._require_open()
        self._process_states()
        self._layout = layout
        self._states = StateBuffer(self._sample_batch, nq=layout.nq, ntendon=layout.ntendon,
                                   kernel_offset=layout.kernel_offset)

    def add_state(self, t, qpos, ten_length, motion, userdata) -> None:
        """One sample's raw state at sim time t, s (arguments: :meth:`StateBuffer.append`, SI):
        copied into the state buffer, which is processed and sent when full."""
        if self._states.append(t, qpos, ten_length, motion, userdata):
            self._flush()

    def _process_states(self) -> None:
        """Turn the buffered states into series columns and scene frames (queued to be sent),
        in bulk, and empty the buffer."""
        if self._states.n:
            with _sigint_deferred():     # no Ctrl-C half-way: no state is processed twice
                self._process_buffer()

    def _process_buffer(self) -> None:
        b = self._states
        n = b.n
        lay = self._layout
        tn = np.rint(b.t[:n] * NS).astype(np.int64)       # as _ns: round half to even
        tensions = lay.tensions(b.lengths[:n])
        self._series.add_columns(tn, sample_columns(b.motion[:n], b.kernel[:n], tensions))
        rows = self._clock.due_rows(tn, b.motion[:n, 1])
        if len(rows):
            self._frames.add_states(lay, tn[rows], b.qpos[rows], tensions[rows])
        self._n_states += n
        b.n = 0

    def add_steady(self, reference: SteadyReference) -> None:
        """The steady state of the recorded configuration (:class:`SteadyReference`), sent now as
        the recording property ``steady``, and logged with each sample of sink, spin and cone
        not yet sent (``steady_<key>``: a flat reference line on their plots); no line where it
        did not converge (the property then holds the note saying why)."""
        self._require_open()
        self.steady = reference
        send_properties(self._rec, reference.properties())
        self._series.add_steady(dict(reference.values))

    # -- by hand ------------------------------------------------------------------------------
    def log_frame(self, t, *, poses: FramePoses, cord_ends, cord_tensions, wing_corners,
                  body_radius, body_height, rod_length, scan_point=None) -> None:
        """Buffer one display frame of the scene at sim time t, s: the bodies' poses
        (:class:`FramePoses`, world m), the cord ends (4, 2, 3) m (root, tip of each cord), their
        tensions (4,) N, the wing's corners (4, 3) m, the centerbody's radius and height and the
        tip rod's length, m (drawn once, with the first frame), the boresight's ground point (3,)
        m or None where it misses. A frame logged before it was due leaves the next one where it
        was."""
        self._require_open()
        self._process_states()
        tn = self._ns(t)
        full = self._frames.add_frame(tn, poses, cord_ends=cord_ends, cord_tensions=cord_tensions,
                                      wing_corners=wing_corners, body_radius=body_radius,
                                      body_height=body_height, rod_length=rod_length,
                                      scan_point=scan_point)
        self._clock.advance(tn, self._clock.step_ns())
        if full:
            self._flush()

    def add_sample(self, t, **values: float) -> None:
        """Buffer one sample of the time series at sim time t (keys: see the module docstring)."""
        self._require_open()
        if self._series.add_sample(self._ns(t), values):
            self._flush()

    # -- sending ------------------------------------------------------------------------------
    def _flush(self) -> None:
        with _sigint_deferred():
            self._send_all()

    def _send_all(self) -> None:
        self._series.rows_to_series()    # first: a bad value fails here, before anything is sent
        self._process_states()
        self._series.send()
        self._frames.send()

    # -- finishing ----------------------------------------------------------------------------
    def _require_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"the recording {self.path} is closed")

    def close(self) -> pathlib.Path:
        """Send everything buffered, finish the file and rename it onto `path`; idempotent.

        On a failure (e.g. a full disk) the temporary file is removed and an OSError naming the
        path is raised: there is then no file, never a truncated one.
        """
        if self._closed:
            if self.path_written is None:
                raise OSError(f"the recording {self.path} was not written")
            return self.path_written
        with _sigint_deferred():
            self._closed = True
            try:
                self._send_all()
                self._states = _NoDrop(f"the recording {self.path} is closed")
                self._finish_stream()
                _validate_rrd(self._tmp, self.recording_id)
                move_into_place(self._tmp, self.path)
            except Exception as e:
                self._discard()
                hint = ""
                with contextlib.suppress(OSError):
                    if shutil.disk_usage(self.path.parent).free < (1 << 20):
                        hint = " (the disk is full)"
                raise OSError(f"could not write recording {self.path}: {e}{hint}") from e
            except BaseException:
                self._discard()
                raise
        self.path_written = self.path
        return self.path

    def _finish_stream(self) -> None:
        """Flush the stream into its sinks and close them (the file gets its footer). A live
        viewer that does not take the rest within LIVE_FLUSH_S, or has gone, is noted in
        :attr:`live_error`: the file sink is flushed and finished all the same."""
        if self._live:
            try:
                self._rec.flush(timeout_sec=LIVE_FLUSH_S)
            except RuntimeError as e:
                self.live_error = " ".join(str(e).split())
        else:
            try:
                self._rec.flush(timeout_sec=FILE_FLUSH_S)
            except RuntimeError as e:  # a file writer that cannot finish (a full disk)
                raise OSError(" ".join(str(e).split())) from None
        _within(self._rec.disconnect, FILE_FLUSH_S, "closing the file")

    def stop_serving(self) -> None:
        """Shut the gRPC server down (serve); idempotent. The viewers keep what they got."""
        server, self._server = self._server, None
        if server is not None:
            with contextlib.suppress(Exception):
                server.disconnect()

    @property
    def serving(self) -> bool:
        """Whether this recording's gRPC server is up (serve, not yet stopped)."""
        return self._server is not None

    def abort(self) -> None:
        """Drop the recording: close the stream and remove the temporary file (no output)."""
        if self._closed:
            self.stop_serving()
            return
        self._closed = True
        self._states = _NoDrop(f"the recording {self.path} is closed")
        self._discard()

    def _discard(self) -> None:
        with contextlib.suppress(Exception):  # (bounded: a writer stuck on a full disk)
            _within(self._rec.disconnect, FILE_FLUSH_S, "closing the file")
        with contextlib.suppress(OSError):
            self._tmp.unlink()
        self.stop_serving()

    def __enter__(self) -> DropRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
            return
        try:
            self.close()
        except OSError as e:     # keep the original exception; the caller says there is no file
            self.close_error = e

    def __del__(self):
        if getattr(self, "_closed", True):  # closed, or never opened: nothing to release (and
            return                          # at the interpreter's exit, no module to call on)
        try:
            self.abort()
        except Exception:
            pass


__all__ = ["APPLICATION_ID", "DEFAULT_PORT", "DEFAULT_VIEWER_URL", "DropRecorder", "FILE_FLUSH_S",
           "FramePoses", "FrameRule", "LIVE_FLUSH_S", "PROBE_TIMEOUT_S", "RECORDINGS_DIR",
           "RecordingAbout",
           "SCAN", "STROBE", "SteadyReference", "TIMELINE", "TRAIL", "TURNING", "VEHICLE",
           "blueprint", "check_serve_address", "default_path", "probe_viewer", "serve_address",
           "series_entity", "series_group", "series_label", "viewer_address", "viewer_url"]
