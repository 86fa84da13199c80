"""Rerun recordings of drops: the scene on a sim-time timeline, the time series, a blueprint.

A :class:`DropRecorder` writes one ``.rrd`` file (Rerun SDK 0.41). Everything logged while the
simulation runs is buffered in Python and sent in columns (``RecordingStream.send_columns``, the
strip components built directly as Arrow arrays), so the SDK is called once per entity per batch
(every ``sample_batch`` samples / ``frame_batch`` frames, and at close), not once per value. The file is written under a temporary name beside the target (``.NAME.PID.part``),
finished (footer and chunk manifest), checked by reading its manifest back, and only then renamed
onto the target: an interrupted run leaves either the complete recording of what ran or nothing.

Units: the scene is in metres (SI, world axes, +z up, the ground at z = 0); the series are in the
user's units, named by their key (``sink_rate_ft_s``, ``spin_rate_hz``, ``cone_angle_deg``,
``tension_leading_edge_lbf`` ...), the unit also in the plotted series name.

Entities::

    /world                      view coordinates (right-handed, z up)
    /world/vehicle              Transform3D per frame: a translation only, to the centerbody c.m.
                                (a frame that moves with the vehicle but keeps the world's axes)
    /world/vehicle/centerbody   Transform3D per frame: the centerbody's rotation; ./body its
                                cylinder (static)
    /world/vehicle/tip          Transform3D per frame relative to /world/vehicle; ./rod its capsule
    /world/vehicle/cords        the four cords, LineStrips3D coloured by tension (relative, m)
    /world/vehicle/wing         the wing surface, a two-triangle Mesh3D (relative, m)
    /world/trail/<slot>         the descent trail (the centerbody path), in segments
    /world/scan/<slot>          the sensor's ground scan (boresight hits on z = 0), in segments
    /world/sensor_ray           the boresight from the centerbody to the ground (empty when it misses)
    /series/<group>/<key>       Scalars; groups sink, spin, angles, tensions, inflow, other
    /series/strobe/rev_<key>    one point per whole revolution: the means over it (sink ft/s,
                                spin Hz, cone deg), drawn as markers on the sink, spin and angle plots

The blueprint (:func:`blueprint`): the main 3D view has its origin on ``/world/vehicle``, so it
follows the vehicle (body-centred, world axes: the wing is seen spinning and coning in place and
fills the view); a second 3D view on ``/world`` shows the trail and the scan; sink, spin, the
angles, the cord tensions and the in-flow each have a time-series plot of their own (one unit per
plot), legends in the lower right corner.

Frames: the scene is logged at ``frames_per_revolution`` frames per revolution of the spin given to
:meth:`DropRecorder.frame_due` (24 by default, never fewer than 20 at the fastest spin), at least
``display_rate_hz`` (the slow start) and at most ``max_frame_rate_hz`` (frames only come at
samples anyway: every 2 ms in a drop).

The trail and the scan grow: each is a polyline cut into segments of ``_SEGMENT`` display points
logged on a ring of entity slots, so a frame re-sends only the open segment and the visible line
is bounded to the last ~``trail_points`` points (the oldest segment is overwritten).

Determinism: the recording id is deterministic (the name unless given), the SDK's wall-clock
``log_time`` timeline and the recording start-time property are turned off and the batcher has no
time trigger, so two identical runs decode to identical data (:func:`content_digest`). The files are
not byte-identical: every row and chunk id is a Rerun TUID (wall-clock nanoseconds plus a random
counter) and the embedded blueprint is a separate store with a random id, random view/container
UUIDs and its own ``log_time``; none of these is settable through the 0.41 Python API.
"""
from __future__ import annotations

import contextlib
import math
import os
import pathlib
import re
import shutil
import signal
import sys
import threading
import warnings
from datetime import timedelta
from glob import escape as glob_escape

import numpy as np

from samara_mj.core import units

APPLICATION_ID = "samara_mj"
TIMELINE = "sim_time"
RECORDINGS_DIR = "recordings"

_SEGMENT = 100                   # display points per trail/scan segment
_NS = 1_000_000_000
_KEY = re.compile(r"^[A-Za-z0-9_]+$")

# series key -> group (the time-series view it is drawn in: one unit per view)
_GROUP_OF = {
    "sink_rate_ft_s": "sink", "spin_rate_hz": "spin",
    "cone_angle_deg": "angles", "flap_angle_deg": "angles", "tip_twist_deg": "angles",
    # means over the trailing window of whole revolutions (what a drop reports)
    "mean_sink_rate_ft_s": "sink", "mean_spin_rate_hz": "spin", "mean_cone_angle_deg": "angles",
}
_GROUPS = ("sink", "spin", "angles", "tensions", "inflow", "other")
_VIEW_NAMES = {
    "sink": "Sink rate (ft/s)",
    "spin": "Spin rate (Hz)",
    "angles": "Cone, flap, tip twist (deg)",
    "tensions": "Cord tensions (lbf)",
    "inflow": "In-flow (ft/s)",
}
#: the per-revolution strobe: key -> (plot group it is drawn on, series name with the unit)
STROBE = {
    "rev_sink_rate_ft_s": ("sink", "sink rate per revolution [ft/s]"),
    "rev_spin_rate_hz": ("spin", "spin rate per revolution [Hz]"),
    "rev_cone_angle_deg": ("angles", "cone angle per revolution [deg]"),
}
#: the entity that moves with the vehicle (the main 3D view's origin)
VEHICLE = "/world/vehicle"
_UNITS = (("_ft_s", "ft/s"), ("_m_s", "m/s"), ("_hz", "Hz"), ("_deg", "deg"), ("_rad", "rad"),
          ("_lbf", "lbf"), ("_n", "N"), ("_ft", "ft"), ("_m", "m"), ("_s", "s"))
_PALETTE = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
            (140, 86, 75), (227, 119, 194), (127, 127, 127))

_BODY_RGB = (140, 148, 158)
_TIP_RGB = (217, 115, 38)
_WING_RGBA = (235, 200, 90, 170)
_TRAIL_RGB = (90, 160, 255)
_SCAN_RGB = (60, 200, 90)
_RAY_RGB = (60, 200, 90)
_SLACK_RGB = (150, 150, 150)
_LOW_RGB = np.array([40.0, 90.0, 255.0])
_HIGH_RGB = np.array([255.0, 40.0, 40.0])


def series_group(key: str) -> str:
    """The time-series view (entity group) a sample key is drawn in."""
    if key in STROBE:
        return "strobe"
    if key in _GROUP_OF:
        return _GROUP_OF[key]
    if key.startswith("tension_"):
        return "tensions"
    if key.startswith("inflow"):
        return "inflow"
    return "other"


def series_entity(key: str) -> str:
    """The entity path of a sample key, e.g. ``/series/sink/sink_rate_ft_s``."""
    return f"/series/{series_group(key)}/{key}"


def series_label(key: str) -> str:
    """A plot label with the unit, e.g. ``sink rate [ft/s]``."""
    if key in STROBE:
        return STROBE[key][1]
    for suffix, unit in _UNITS:
        if key.endswith(suffix) and len(key) > len(suffix):
            return f"{key[:-len(suffix)].replace('_', ' ')} [{unit}]"
    return key.replace("_", " ")


def default_path(name: str) -> pathlib.Path:
    """``recordings/<name>.rrd`` relative to the current directory (the name made file-safe)."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._") or "recording"
    return pathlib.Path(RECORDINGS_DIR) / f"{safe}.rrd"


def blueprint(vehicle_size_m: float | None = None):
    """The layout: the vehicle view (main, body-centred) over the world view (trail and scan) on
    the left; sink, spin, angles, tensions and in-flow plots stacked on the right.

    vehicle_size_m : about how far the wing reaches from the centerbody, m; when given, the
    vehicle view's camera starts at a few times that distance (otherwise the viewer frames what
    the view holds, which is the vehicle alone).
    """
    import rerun.blueprint as rrb
    eye = None
    if vehicle_size_m is not None and math.isfinite(vehicle_size_m) and vehicle_size_m > 0:
        r = float(vehicle_size_m)
        eye = rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=[2.2 * r, -2.2 * r, 1.4 * r],
                                look_target=[0.0, 0.0, 0.0], eye_up=[0.0, 0.0, 1.0])
    vehicle = rrb.Spatial3DView(origin=VEHICLE, name="Vehicle, body-centred (m)", eye_controls=eye)
    world = rrb.Spatial3DView(origin="/world", name="World: trail and scan (m)")
    legend = rrb.PlotLegend(corner=rrb.Corner2D.RightBottom, visible=True)

    def plot(group):
        contents = ["$origin/**"] + [f"/series/strobe/{k}" for k, (g, _) in STROBE.items() if g == group]
        return rrb.TimeSeriesView(origin=f"/series/{group}", contents=contents,
                                  name=_VIEW_NAMES[group], plot_legend=legend)

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(vehicle, world, row_shares=[3, 2]),
            rrb.Vertical(*[plot(g) for g in ("sink", "spin", "angles", "tensions", "inflow")]),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


def _quats_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices R (n, 3, 3), vectorized Shepperd."""
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    tr = m00 + m11 + m22
    q = np.empty((len(R), 4))
    cases = np.argmax(np.stack([tr, m00, m11, m22], axis=1), axis=1)
    for c in range(4):
        i = cases == c
        if not np.any(i):
            continue
        r = R[i]
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + tr[i])
            q[i] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / s, (r[:, 0, 2] - r[:, 2, 0]) / s,
                             (r[:, 1, 0] - r[:, 0, 1]) / s, 0.25 * s], axis=1)
        elif c == 1:
            s = 2.0 * np.sqrt(np.maximum(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2], 1e-300))
            q[i] = np.stack([0.25 * s, (r[:, 0, 1] + r[:, 1, 0]) / s, (r[:, 0, 2] + r[:, 2, 0]) / s,
                             (r[:, 2, 1] - r[:, 1, 2]) / s], axis=1)
        elif c == 2:
            s = 2.0 * np.sqrt(np.maximum(1.0 + r[:, 1, 1] - r[:, 0, 0] - r[:, 2, 2], 1e-300))
            q[i] = np.stack([(r[:, 0, 1] + r[:, 1, 0]) / s, 0.25 * s, (r[:, 1, 2] + r[:, 2, 1]) / s,
                             (r[:, 0, 2] - r[:, 2, 0]) / s], axis=1)
        else:
            s = 2.0 * np.sqrt(np.maximum(1.0 + r[:, 2, 2] - r[:, 0, 0] - r[:, 1, 1], 1e-300))
            q[i] = np.stack([(r[:, 0, 2] + r[:, 2, 0]) / s, (r[:, 1, 2] + r[:, 2, 1]) / s, 0.25 * s,
                             (r[:, 1, 0] - r[:, 0, 1]) / s], axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q


def _quat_z_to(d: np.ndarray) -> np.ndarray:
    """The quaternion (x, y, z, w) turning +z onto the unit vector d."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c < -1.0 + 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = np.cross(z, d)
    q = np.array([axis[0], axis[1], axis[2], 1.0 + c])
    return q / np.linalg.norm(q)


def _tension_colors(tensions: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """RGB (n*4, 3) uint8: blue at zero tension to red at the scale, grey when slack."""
    T = np.asarray(tensions, dtype=float).reshape(-1)
    s = np.repeat(np.asarray(scales, dtype=float), 4)
    frac = np.clip(np.where(s > 0, T / np.where(s > 0, s, 1.0), 0.0), 0.0, 1.0)
    rgb = _LOW_RGB + frac[:, None] * (_HIGH_RGB - _LOW_RGB)
    rgb[~(T > 0.0)] = _SLACK_RGB
    return np.rint(rgb).astype(np.uint8)


def _strips_array(strips):
    """LineStrip3D components as one Arrow array built in numpy (the SDK converts strip by strip)."""
    import pyarrow as pa
    from rerun.components import LineStrip3DBatch
    dtype = LineStrip3DBatch._ARROW_DATATYPE
    if isinstance(strips, np.ndarray):                 # (m, k, 3): m strips of k points
        m, k = strips.shape[0], strips.shape[1]
        offsets = np.arange(0, (m + 1) * k, k, dtype=np.int32)
        flat = np.ascontiguousarray(strips, dtype=np.float32).reshape(-1)
    else:
        lens = np.fromiter((len(x) for x in strips), dtype=np.int32, count=len(strips))
        offsets = np.zeros(len(strips) + 1, dtype=np.int32)
        np.cumsum(lens, out=offsets[1:])
        flat = (np.concatenate([np.asarray(x, dtype=np.float32).reshape(-1) for x in strips])
                if len(strips) else np.zeros(0, dtype=np.float32))
    inner = pa.FixedSizeListArray.from_arrays(pa.array(flat, type=pa.float32()), type=dtype.value_type)
    return pa.ListArray.from_arrays(pa.array(offsets), inner, type=dtype)


class _RingPolyline:
    """A growing polyline cut into segments on a ring of entity slots.

    ``add(point or None)`` returns (slot, strips) for this frame: the strips of the open segment
    (None breaks the line). Completed segments stay visible in the viewer (latest-at) until their
    slot is reused ``n_slots`` segments later, which bounds the visible line. A segment's points
    live in one array written in place; the strips handed out are views of its filled part, which
    later points never overwrite (each segment gets a fresh array).
    """

    def __init__(self, max_points: int, segment: int = _SEGMENT):
        self.segment = max(2, int(segment))
        self.n_slots = max(2, math.ceil(max(1, int(max_points)) / self.segment) + 1)
        self.count = self.segment          # forces a fresh segment on the first point
        self.index = -1
        self.buf = np.empty((0, 3), dtype=np.float32)
        self.n = 0                         # points in buf
        self.start = 0                     # where the open strip starts in buf

    def add(self, p) -> tuple[int, list[np.ndarray]]:
        if self.count >= self.segment:     # open the next segment, continuing the line
            buf = np.empty((self.segment + 1, 3), dtype=np.float32)
            carry = self.n > self.start    # the open strip had a point: continue from it
            if carry:
                buf[0] = self.buf[self.n - 1]
            self.buf, self.n, self.start = buf, int(carry), 0
            self.closed: list[np.ndarray] = []
            self.index += 1
            self.count = 0
        if p is None:
            if self.n > self.start:        # break the line: close the open strip
                if self.n - self.start >= 2:
                    self.closed.append(self.buf[self.start:self.n])
                self.start = self.n
        else:
            self.buf[self.n] = p
            self.n += 1
        self.count += 1
        strips = list(self.closed)
        if self.n - self.start >= 2:
            strips.append(self.buf[self.start:self.n])
        return self.index % self.n_slots, strips


@contextlib.contextmanager
def _sigint_deferred():
    """Hold off Ctrl-C (in the main thread) while a batch is sent or the file is finished."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    hit = []
    previous = signal.signal(signal.SIGINT, lambda *_: hit.append(True))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if hit:
        raise KeyboardInterrupt


def _check_output(path: pathlib.Path) -> None:
    """Refuse an output location that cannot be written, with one line naming the path."""
    parent = path.parent
    if path.is_dir():
        raise IsADirectoryError(f"cannot write recording {path}: it is a directory")
    if not parent.exists():
        raise FileNotFoundError(f"cannot write recording {path}: directory {parent} does not exist")
    if not parent.is_dir():
        raise NotADirectoryError(f"cannot write recording {path}: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot write recording {path}: directory {parent} is not writable")


def _remove_stale_parts(path: pathlib.Path) -> None:
    """Remove temporary files of this output left by processes that no longer exist (kill -9)."""
    for part in path.parent.glob(f".{glob_escape(path.name)}.*.part"):
        pid = part.name[len(path.name) + 2:-len(".part")]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            with contextlib.suppress(OSError):
                part.unlink()
        except (PermissionError, OverflowError, OSError):
            pass


def _validate_rrd(path: pathlib.Path, recording_id: str) -> None:
    """Raise unless the file is a finished .rrd (footer and manifest) holding our recording."""
    from rerun.chunk import RrdReader
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reader = RrdReader(path)
        stores = [s for s in reader.recordings() if s.recording_id == recording_id]
        if not stores:
            raise ValueError("the recording store is missing")
        reader.store(store=stores[0])    # reads the footer's manifest: fails on a truncated file


class DropRecorder:
    """Records a drop into a Rerun ``.rrd`` file; see the module docstring.

    path : the output file (None: :func:`default_path` of `name`). A missing ``recordings/``
        directory (relative to the current directory, the default location) is created; any
        other missing directory is refused.
    name : the recording's name (shown in the viewer) and, by default, its recording id.
    recording_id : the Rerun recording id (default: `name`; the same id gives the same recording).
    display_rate_hz : the fewest scene frames per simulated second, Hz (the slow start of a
        drop; also the rate when frame_due is given no spin).
    frames_per_revolution : scene frames per revolution of the spin given to :meth:`frame_due`
        (at least 20, so the wing's turn reads as motion, not as a strobe).
    max_frame_rate_hz : the most scene frames per simulated second, Hz (keeps a fast spin's
        recording light; frames only come at samples anyway).
    vehicle_size_m : how far the wing reaches from the centerbody, m (frames the vehicle view;
        see :func:`blueprint`).
    tension_scale_n : cord tension drawn full red (default: the largest seen so far).
    trail_points : about how many display points of the trail and the scan stay visible.
    sample_batch, frame_batch : samples / frames buffered before they are sent.

    The output location is checked here, before any simulation: a missing or non-writable
    directory raises an ``OSError`` subclass naming the path. Use as a context manager: on normal
    exit and on any exception (KeyboardInterrupt included) :meth:`close` keeps the complete
    recording of what ran, then the exception propagates.
    """

    def __init__(self, path=None, *, name: str, recording_id: str | None = None,
                 display_rate_hz: float = 30.0, frames_per_revolution: float = 24.0,
                 max_frame_rate_hz: float = 600.0, vehicle_size_m: float | None = None,
                 tension_scale_n: float | None = None, trail_points: int = 10000,
                 sample_batch: int = 2000, frame_batch: int = 120):
        import rerun as rr
        self._rr = rr
        self._closed = True                  # until the stream is open (abort/__del__ safety)
        for label, v in (("display_rate_hz", display_rate_hz),
                         ("frames_per_revolution", frames_per_revolution),
                         ("max_frame_rate_hz", max_frame_rate_hz)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{label} must be a positive number, not {v!r}")
        if frames_per_revolution < 20:
            raise ValueError(f"frames_per_revolution must be at least 20, not {frames_per_revolution!r}")
        if max_frame_rate_hz < display_rate_hz:
            raise ValueError(f"max_frame_rate_hz {max_frame_rate_hz!r} is below display_rate_hz "
                             f"{display_rate_hz!r}")
        if tension_scale_n is not None and not (math.isfinite(tension_scale_n) and tension_scale_n > 0):
            raise ValueError(f"tension_scale_n must be positive, not {tension_scale_n!r}")
        self.path = default_path(name) if path is None else pathlib.Path(os.fspath(path))
        if self.path.parent == pathlib.Path(RECORDINGS_DIR) and not self.path.parent.exists():
            try:                            # the default location (however it was spelt) is made
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise type(e)(f"cannot write recording {self.path}: cannot create directory "
                              f"{self.path.parent} ({e.strerror or e})") from None
        _check_output(self.path)
        _remove_stale_parts(self.path)
        self.name = str(name)
        self.recording_id = str(recording_id) if recording_id is not None else self.name
        self._tmp = self.path.parent / f".{self.path.name}.{os.getpid()}.part"
        self._rate = float(display_rate_hz)
        self._per_rev = float(frames_per_revolution)
        self._max_rate = float(max_frame_rate_hz)
        self._spin = 0.0                                # |spin| at the last frame check, rad/s
        self._next_frame_ns: int | None = None
        self.max_spin = 0.0                             # the fastest |spin| seen, rad/s
        self._tension_scale = tension_scale_n
        self._max_tension = 0.0
        self._sample_batch = max(1, int(sample_batch))
        self._frame_batch = max(1, int(frame_batch))
        self._rows: list[tuple[int, dict]] = []        # buffered samples
        self._frames: list[tuple] = []                  # buffered frames
        self._revs: list[tuple] = []                    # buffered revolutions (t ns, values)
        self.n_revolutions = 0
        self._keys_seen: dict[str, int] = {}            # series key -> colour index
        self._valid_keys: set[str] = set()
        self._slots_styled: set[tuple[str, int]] = set()
        self._static_done = False
        self._trail = _RingPolyline(trail_points)
        self._scan = _RingPolyline(trail_points)
        self.n_samples = 0
        self.n_frames = 0
        self.path_written: pathlib.Path | None = None

        batcher = rr.ChunkBatcherConfig(flush_tick=timedelta(days=3650), flush_num_bytes=1 << 20,
                                        flush_num_rows=4096)
        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id,
                                       send_properties=False, batcher_config=batcher)
        self._rec.set_log_time_enabled(False)
        self._rec.set_log_tick_enabled(False)
        try:
            self._rec.save(self._tmp, default_blueprint=blueprint(vehicle_size_m))
        except Exception as e:
            with contextlib.suppress(Exception):
                self._rec.disconnect()
            with contextlib.suppress(OSError):
                self._tmp.unlink()
            raise OSError(f"cannot write recording {self.path}: {e}") from None
        self._closed = False
        rec = self._rec
        rec.send_recording_name(self.name)
        rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        # the vehicle view's own origin: its camera's up is +z too
        rec.log(VEHICLE, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log(f"{VEHICLE}/cords", rr.LineStrips3D.from_fields(
            labels=["leading edge", "trailing edge", "diagonal LE-TE", "diagonal TE-LE"]), static=True)
        rec.log(f"{VEHICLE}/wing", rr.Mesh3D.from_fields(
            triangle_indices=[[0, 1, 2], [0, 2, 3]], albedo_factor=_WING_RGBA,
            face_rendering=rr.components.MeshFaceRendering.DoubleSided), static=True)
        rec.log("/world/sensor_ray", rr.LineStrips3D.from_fields(
            colors=[_RAY_RGB], radii=rr.Radius.ui_points(1.0)), static=True)

    # -- time ---------------------------------------------------------------------------------
    @staticmethod
    def _ns(t: float) -> int:
        return int(round(float(t) * _NS))

    def revolution(self, t: float, *, sink: float, spin: float, cone: float) -> None:
        """The end of a whole revolution at sim time t (s): the means over it, SI (sink m/s,
        spin rad/s, cone rad), logged as one strobe point each in ft/s, Hz and deg."""
        self._require_open()
        vals = (units.m_s_to_ft_s(float(sink)), units.rad_s_to_hz(float(spin)),
                math.degrees(float(cone)))
        self._revs.append((self._ns(t), vals))
        self.n_revolutions += 1

    def frame_rate(self, spin: float | None = None) -> float:
        """Scene frames per simulated second, Hz, at spin (rad/s; None: the last one given)."""
        w = self._spin if spin is None else abs(float(spin))
        per_rev = self._per_rev * w / (2.0 * math.pi) if math.isfinite(w) else 0.0
        return min(self._max_rate, max(self._rate, per_rev))

    def frame_due(self, t: float, spin: float | None = None) -> bool:
        """True when sim time t (s) has reached the next scene frame; spin (rad/s) is the current
        spin, which sets the frame rate (:meth:`frame_rate`) of the frames from here on.

        The first call is due. Frames are spaced 1/rate apart on average (the next one is due a
        frame interval after the previous one was due, not after it came), so a rate that is not
        a whole fraction of the sample rate is still kept.
        """
        if spin is not None:
            w = abs(float(spin))
            if math.isfinite(w):
                self._spin = w
                if w > self.max_spin:
                    self.max_spin = w
        return self._next_frame_ns is None or self._ns(t) >= self._next_frame_ns

    # -- scene --------------------------------------------------------------------------------
    def log_frame(self, t, *, body_pos, body_rot, tip_pos, tip_rot, cord_ends, cord_tensions,
                  wing_corners, body_radius, body_height, rod_length, scan_point) -> None:
        """Buffer one display frame of the scene at sim time t, s (world metres; rotations'
        columns = body axes); a frame logged before it was due leaves the next one where it was."""
        self._require_open()
        tn = self._ns(t)
        x1 = np.array(body_pos, dtype=float).reshape(3)
        R1 = np.array(body_rot, dtype=float).reshape(3, 3)
        x2 = np.array(tip_pos, dtype=float).reshape(3)
        R2 = np.array(tip_rot, dtype=float).reshape(3, 3)
        # relative to the centerbody in double precision, then float32 (the scene's type): at
        # 600 m a float32 world coordinate is good to ~60 um only, the relative one to ~0.01 um
        ends = (np.array(cord_ends, dtype=float).reshape(4, 2, 3) - x1).astype(np.float32)
        ten = np.array(cord_tensions, dtype=float).reshape(4)
        corners64 = np.array(wing_corners, dtype=float).reshape(4, 3)
        corners = (corners64 - x1).astype(np.float32)
        if not self._static_done:
            self._log_bodies(x2, R2, corners64, float(body_radius), float(body_height), float(rod_length))
        finite = ten[np.isfinite(ten)]
        if finite.size:
            self._max_tension = max(self._max_tension, float(finite.max()))
        scale = self._tension_scale if self._tension_scale is not None else self._max_tension
        trail = self._trail.add(x1)
        scan = None if scan_point is None else np.array(scan_point, dtype=float).reshape(3)
        if scan is not None and not np.all(np.isfinite(scan)):
            scan = None
        scan_row = self._scan.add(scan)
        ray = [] if scan is None else [np.array([x1, scan], dtype=np.float32)]
        # the vehicle's parts relative to the centerbody c.m. (the vehicle view's frame)
        self._frames.append((tn, x1, R1, x2 - x1, R2, ends, ten, scale, corners, trail,
                             scan_row, ray))
        self.n_frames += 1
        step = max(1, int(round(_NS / self.frame_rate())))
        due = self._next_frame_ns
        if due is None or tn >= due + step:     # the first frame, or late by a whole interval
            self._next_frame_ns = tn + step
        elif tn >= due:                          # due: the next one an interval after this one was due
            self._next_frame_ns = due + step
        if len(self._frames) >= self._frame_batch:
            self._flush()

    def _log_bodies(self, x2, R2, corners, radius, height, rod_length) -> None:
        rr = self._rr
        self._rec.log(f"{VEHICLE}/centerbody/body", rr.Cylinders3D(
            lengths=[height], radii=[radius], colors=[_BODY_RGB]), static=True)
        # the tip rod in the tip's frame: along its leading-edge -> trailing-edge line (rigid)
        le = R2.T @ (corners[3] - x2)
        te = R2.T @ (corners[2] - x2)
        d = te - le
        n = float(np.linalg.norm(d))
        u = d / n if n > 0 else np.array([0.0, 0.0, 1.0])
        length = rod_length if rod_length > 0 else n
        start = 0.5 * (le + te) - 0.5 * length * u
        self._rec.log(f"{VEHICLE}/tip/rod", rr.Capsules3D(
            lengths=[length], radii=[max(0.03 * length, 1e-4)], translations=[start],
            quaternions=[rr.Quaternion(xyzw=_quat_z_to(u))], colors=[_TIP_RGB]), static=True)
        self._static_done = True

    # -- series -------------------------------------------------------------------------------
    def add_sample(self, t, **values: float) -> None:
        """Buffer one sample of the time series at sim time t (keys: see the module docstring)."""
        self._require_open()
        if not values.keys() <= self._valid_keys:
            self._check_keys(values)
        self._rows.append((self._ns(t), values))
        self.n_samples += 1
        if len(self._rows) >= self._sample_batch:
            self._flush()

    def _check_keys(self, values: dict) -> None:
        for k, v in values.items():
            if not _KEY.match(k):
                raise ValueError(f"series key {k!r} must be letters, digits and underscores")
            if not isinstance(v, (int, float, np.floating, np.integer)):
                raise TypeError(f"series {k!r}: value {v!r} is not a number")
            self._valid_keys.add(k)

    # -- sending ------------------------------------------------------------------------------
    def _time(self, times_ns) -> list:
        arr = np.asarray(times_ns, dtype=np.int64).astype("timedelta64[ns]")
        return [self._rr.TimeColumn(TIMELINE, duration=arr)]

    def _flush(self) -> None:
        with _sigint_deferred():
            self._send_samples()
            self._send_revolutions()
            self._send_frames()

    def _send_revolutions(self) -> None:
        revs, rr, rec = self._revs, self._rr, self._rec
        if not revs:
            return
        ts = np.fromiter((r[0] for r in revs), dtype=np.int64, count=len(revs))
        vals = np.array([r[1] for r in revs], dtype=np.float64).reshape(-1, 3)
        for j, key in enumerate(STROBE):
            if key not in self._keys_seen:
                self._keys_seen[key] = len(self._keys_seen)
                rec.log(series_entity(key), rr.SeriesPoints(
                    names=series_label(key), colors=[(20, 20, 20)], markers=["diamond"],
                    marker_sizes=[4.0]), static=True)
            rec.send_columns(series_entity(key), indexes=self._time(ts),
                             columns=rr.Scalars.columns(scalars=np.ascontiguousarray(vals[:, j])))
        self._revs = []

    def _send_samples(self) -> None:
        rows, rr, rec = self._rows, self._rr, self._rec
        if not rows:
            return
        keys = tuple(rows[0][1])
        kset = rows[0][1].keys()
        n, m = len(rows), len(keys)
        ts = np.fromiter((r[0] for r in rows), dtype=np.int64, count=n)
        cols: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        arr = None
        if all(r[1].keys() == kset for r in rows):        # the usual case: the same keys throughout
            try:
                arr = np.fromiter((r[1][k] for r in rows for k in keys), dtype=np.float64,
                                  count=n * m).reshape(n, m)
            except (TypeError, ValueError):
                arr = None                                 # a bad value: found and named below
        if arr is not None:
            for j, k in enumerate(keys):
                cols[k] = (ts, arr[:, j])
        else:
            per: dict[str, tuple[list, list]] = {}
            for tn, vals in rows:
                for k, v in vals.items():
                    try:
                        v = float(v)
                    except (TypeError, ValueError):
                        self._rows = []    # drop this batch; what was sent before stays good
                        raise TypeError(f"series {k!r} at t = {tn / _NS:g} s: {v!r} is not a number") from None
                    c = per.get(k)
                    if c is None:
                        c = per[k] = ([], [])
                    c[0].append(tn)
                    c[1].append(v)
            for k, (t, v) in per.items():
                cols[k] = (np.asarray(t, dtype=np.int64), np.asarray(v, dtype=np.float64))
        for k, (t, v) in cols.items():
            if k not in self._keys_seen:
                self._keys_seen[k] = len(self._keys_seen)
                rec.log(series_entity(k), rr.SeriesLines(
                    names=series_label(k), colors=[_PALETTE[self._keys_seen[k] % len(_PALETTE)]]),
                    static=True)
            rec.send_columns(series_entity(k), indexes=self._time(t),
                             columns=rr.Scalars.columns(scalars=np.ascontiguousarray(v)))
        self._rows = []

    def _send_frames(self) -> None:
        frames, rr, rec = self._frames, self._rr, self._rec
        if not frames:
            return
        n = len(frames)
        tn = [f[0] for f in frames]
        T = self._time(tn)
        rec.send_columns(VEHICLE, indexes=T, columns=rr.Transform3D.columns(
            translation=np.array([f[1] for f in frames])))
        rec.send_columns(f"{VEHICLE}/centerbody", indexes=T, columns=rr.Transform3D.columns(
            quaternion=_quats_xyzw(np.array([f[2] for f in frames]))))
        rec.send_columns(f"{VEHICLE}/tip", indexes=T, columns=rr.Transform3D.columns(
            translation=np.array([f[3] for f in frames]),
            quaternion=_quats_xyzw(np.array([f[4] for f in frames]))))
        ends = np.concatenate([f[5] for f in frames])        # (4n, 2, 3)
        colors = _tension_colors(np.array([f[6] for f in frames]), np.array([f[7] for f in frames]))
        rec.send_columns(f"{VEHICLE}/cords", indexes=T, columns=rr.LineStrips3D.columns(
            strips=_strips_array(ends), colors=colors).partition([4] * n))
        rec.send_columns(f"{VEHICLE}/wing", indexes=T, columns=rr.Mesh3D.columns(
            vertex_positions=np.concatenate([f[8] for f in frames])).partition([4] * n))
        for base, idx in (("/world/trail", 9), ("/world/scan", 10)):
            by_slot: dict[int, tuple[list, list, list]] = {}
            for f in frames:
                slot, strips = f[idx]
                b = by_slot.setdefault(slot, ([], [], []))
                b[0].append(f[0])
                b[1].extend(strips)
                b[2].append(len(strips))
            for slot, (ts, strips, lens) in by_slot.items():
                if (base, slot) not in self._slots_styled:
                    self._slots_styled.add((base, slot))
                    rec.log(f"{base}/{slot}", rr.LineStrips3D.from_fields(
                        colors=[_TRAIL_RGB if base == "/world/trail" else _SCAN_RGB],
                        radii=rr.Radius.ui_points(1.5)), static=True)
                rec.send_columns(f"{base}/{slot}", indexes=self._time(ts),
                                 columns=rr.LineStrips3D.columns(strips=_strips_array(strips)).partition(lens))
        rays = [s for f in frames for s in f[11]]
        rec.send_columns("/world/sensor_ray", indexes=T, columns=rr.LineStrips3D.columns(
            strips=_strips_array(rays)).partition([len(f[11]) for f in frames]))
        self._frames = []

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
                self._send_samples()
                self._send_revolutions()
                self._send_frames()
                self._rec.flush()
                self._rec.disconnect()
                _validate_rrd(self._tmp, self.recording_id)
                with open(self._tmp, "rb") as fh:
                    os.fsync(fh.fileno())
                os.replace(self._tmp, self.path)
                with contextlib.suppress(OSError):
                    fd = os.open(self.path.parent, os.O_RDONLY)
                    try:
                        os.fsync(fd)
                    finally:
                        os.close(fd)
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

    def abort(self) -> None:
        """Drop the recording: close the stream and remove the temporary file (no output)."""
        if self._closed:
            return
        self._closed = True
        self._discard()

    def _discard(self) -> None:
        with contextlib.suppress(Exception):
            self._rec.disconnect()
        with contextlib.suppress(OSError):
            self._tmp.unlink()

    def __enter__(self) -> DropRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
            return
        try:
            self.close()
        except OSError as e:     # keep the original exception; say why there is no file
            print(f"warning: {e}", file=sys.stderr)

    def __del__(self):
        with contextlib.suppress(Exception):
            self.abort()
