"""Rerun recordings of drops: the scene on a sim-time timeline, the time series, a blueprint.

A :class:`DropRecorder` writes one ``.rrd`` file (Rerun SDK 0.41). A drop hands it its raw state
every sample (``add_state``, the interface of :mod:`samara_mj.sim.series`), which is only copied
into preallocated arrays; when the buffer is full (every ``sample_batch`` samples) and at close,
everything else is done in bulk, vectorized: the unit conversions, the choice of the samples that
get a scene frame (:meth:`DropRecorder.frame_due`'s rule, run over the buffered spins), the
rotations, cord ends, wing corners and scan points of those frames, the trail and the scan. It is
all sent in columns (``RecordingStream.send_columns``, the columns built from numpy as Arrow
arrays of the SDK's own types), so the SDK is called once per entity per batch, not once per
value. ``add_sample``/``frame_due``/``log_frame`` drive the same recording by hand.

The file is written under a temporary name beside the target (``.NAME.PID.part``), finished
(footer and chunk manifest), checked by reading its manifest back, and only then renamed onto the
target: an interrupted run leaves either the complete recording of what ran or nothing.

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
    /world/vehicle/tip          Transform3D per frame relative to /world/vehicle; ./rod its capsule
    /world/vehicle/cords        the four cords, LineStrips3D coloured by tension (relative, m)
    /world/vehicle/wing         the wing surface, a two-triangle Mesh3D (relative, m)
    /world/trail                the descent trail (the centerbody path): a segment a frame
    /world/scan                 the sensor's ground scan (boresight hits on z = 0): a segment a frame
    /world/sensor_ray           the boresight from the centerbody to the ground (empty when it misses)
    /series/<group>/<key>       Scalars; groups sink, spin, angles, tensions, inflow, other
    /series/strobe/rev_<key>    one point per whole revolution: the means over it (sink ft/s,
                                spin Hz, cone deg), drawn as markers on the sink, spin and angle plots

The blueprint (:func:`blueprint`): the main 3D view has its origin on ``/world/vehicle``, so it
follows the vehicle (body-centred, world axes: the wing is seen spinning and coning in place and
fills the view); a second 3D view on ``/world`` shows the trail and the scan; sink, spin, the
angles, the cord tensions and the in-flow each have a time-series plot of their own (one unit per
plot), legends in the lower right corner.

Frames: the scene is logged at ``frames_per_revolution`` frames per revolution of the spin (each
state's, or the one given to :meth:`DropRecorder.frame_due`; 24 by default, never fewer than 20 at
the fastest spin), at least ``display_rate_hz`` (the slow start) and at most ``max_frame_rate_hz``
(frames only come at samples anyway: every 2 ms in a drop). The rule is the same whether it runs
sample by sample or over a batch of states, and its state carries from batch to batch, so the
frames do not depend on where the batches end.

The trail and the scan grow a segment a frame: each frame logs, on one entity, the segment from
the frame before's point to its own (none across a break, a frame whose boresight misses the
ground), and the world view shows each of the two entities over a visible time range, from the
release (or ``trail_s`` seconds back) to the time cursor, so the whole line up to the cursor is
drawn without any frame re-sending what came before.

Determinism: the recording id is deterministic (the name unless given), the SDK's wall-clock
``log_time`` timeline and the recording start-time property are turned off and the batcher has no
time trigger, so two identical runs decode to identical data (:func:`content_digest`). The files are
not byte-identical: every row and chunk id is a Rerun TUID (wall-clock nanoseconds plus a random
counter) and the embedded blueprint is a separate store with a random id, random view/container
UUIDs and its own ``log_time``; none of these is settable through the 0.41 Python API.
"""
from __future__ import annotations

import contextlib
import functools
import math
import os
import pathlib
import re
import shutil
import sys
import warnings
from datetime import timedelta
from glob import escape as glob_escape

import numba
import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from samara_mj.core import geometry, units
from samara_mj.core.signals import deferred

from .series import (MEAN_CHANNELS, REVOLUTION_CHANNELS, SAMPLE_CHANNELS, DropLayout, StateBuffer,
                     _NoDrop, sample_columns)

APPLICATION_ID = "samara_mj"
TIMELINE = "sim_time"
RECORDINGS_DIR = "recordings"

TRAIL, SCAN = "/world/trail", "/world/scan"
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

# series key -> palette index: the drop's keys in a fixed order (the one a drop's batches used to
# meet them in), any other key after them as it comes
_COLOUR_INDEX = {k: i for i, k in enumerate(SAMPLE_CHANNELS + REVOLUTION_CHANNELS + MEAN_CHANNELS)}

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


def blueprint(vehicle_size_m: float | None = None, trail_s: float | None = None):
    """The layout: the vehicle view (main, body-centred) over the world view (trail and scan) on
    the left; sink, spin, angles, tensions and in-flow plots stacked on the right.

    vehicle_size_m : about how far the wing reaches from the centerbody, m; when given, the
    vehicle view's camera starts at a few times that distance (otherwise the viewer frames what
    the view holds, which is the vehicle alone).
    trail_s : how many seconds of the trail and the scan the world view shows behind the time
    cursor, s (None: all of them, from the release).
    """
    eye = None
    if vehicle_size_m is not None and math.isfinite(vehicle_size_m) and vehicle_size_m > 0:
        r = float(vehicle_size_m)
        eye = rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=[2.2 * r, -2.2 * r, 1.4 * r],
                                look_target=[0.0, 0.0, 0.0], eye_up=[0.0, 0.0, 1.0])
    vehicle = rrb.Spatial3DView(origin=VEHICLE, name="Vehicle, body-centred (m)", eye_controls=eye)
    back = (rrb.TimeRangeBoundary.infinite() if trail_s is None else
            rrb.TimeRangeBoundary.cursor_relative(seconds=-float(trail_s)))
    grown = rrb.VisibleTimeRanges([rrb.VisibleTimeRange(
        TIMELINE, start=back, end=rrb.TimeRangeBoundary.cursor_relative())])
    world = rrb.Spatial3DView(origin="/world", name="World: trail and scan (m)",
                              overrides={TRAIL: grown, SCAN: grown})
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


def _unit_quats(q: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions (n, 4) (w, x, y, z) normalised (as ``mjmodel.matrix_from_quat`` does
    before its matrix)."""
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _matrices(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) (columns = body axes) of unit quaternions (n, 4) (w, x, y, z):
    ``mju_quat2Mat``'s arithmetic, vectorized."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    ww, wx, wy, wz = w * w, w * x, w * y, w * z
    xx, xy, xz, yy, yz, zz = x * x, x * y, x * z, y * y, y * z, z * z
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = ww + xx - yy - zz
    R[:, 1, 1] = ww - xx + yy - zz
    R[:, 2, 2] = ww - xx - yy + zz
    R[:, 0, 1] = 2.0 * (xy - wz)
    R[:, 0, 2] = 2.0 * (xz + wy)
    R[:, 1, 0] = 2.0 * (xy + wz)
    R[:, 1, 2] = 2.0 * (yz - wx)
    R[:, 2, 0] = 2.0 * (xz - wy)
    R[:, 2, 1] = 2.0 * (yz + wx)
    return R


def _xyzw(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (n, 4) (w, x, y, z) as Rerun's (x, y, z, w), with the sign
    :func:`_quats_xyzw` gives the rotation (its largest component positive), so a frame's
    quaternion is the same whether it came from the state or from a rotation matrix."""
    big = np.argmax(np.abs(q), axis=1)          # w, x, y, z: the order of Shepperd's four cases
    sign = np.where(q[np.arange(len(q)), big] < 0.0, -1.0, 1.0)
    return q[:, [1, 2, 3, 0]] * sign[:, None]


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
    """RGB (n*4, 3) uint8: blue at zero tension to red at the scale, grey when slack.

    tensions (n, 4) N; scales (n,) N, the tension drawn full red in each row."""
    T = np.asarray(tensions, dtype=float).reshape(-1)
    s = np.repeat(np.asarray(scales, dtype=float), 4)
    frac = np.clip(np.where(s > 0, T / np.where(s > 0, s, 1.0), 0.0), 0.0, 1.0)
    rgb = _LOW_RGB + frac[:, None] * (_HIGH_RGB - _LOW_RGB)
    rgb[~(T > 0.0)] = _SLACK_RGB
    return np.rint(rgb).astype(np.uint8)


def _packed_rgba(rgb: np.ndarray) -> np.ndarray:
    """Opaque colours (n, 3) uint8 packed as Rerun's Color component, 0xRRGGBBAA (n,) uint32."""
    c = np.asarray(rgb, dtype=np.uint32)
    return (c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | np.uint32(255)


# -- columns as Arrow arrays ------------------------------------------------------------------
# The archetypes' ``columns()`` convert (and check) every value in Python, about 0.1-1 ms a call;
# the columns here are built straight from numpy as Arrow arrays of the types the SDK's own
# conversion gives (asked once, on a one-row sample, so the data are what the archetypes write),
# and handed to ``send_columns`` as ``rr.ComponentColumn``.

class _Batch:
    """A prebuilt Arrow array as a component batch (what ``rr.ComponentColumn`` partitions)."""

    __slots__ = ("array",)

    def __init__(self, array):
        self.array = array

    def as_arrow_array(self):
        return self.array


@functools.cache
def _components() -> dict:
    """Component name -> (descriptor, Arrow type) of the columns this module sends."""
    found = {}
    for cols in (rr.Transform3D.columns(translation=np.zeros((1, 3)), quaternion=[[0.0, 0.0, 0.0, 1.0]]),
                 rr.LineStrips3D.columns(strips=[np.zeros((2, 3))], colors=[[0, 0, 0]]),
                 rr.Mesh3D.columns(vertex_positions=np.zeros((1, 3))),
                 rr.Scalars.columns(scalars=np.zeros(1))):
        for c in cols:
            d = c.component_descriptor()
            found[str(d)] = (d, c.component_batch.as_arrow_array().type)
    return found


def _column(name: str, values, offsets: np.ndarray | None = None):
    """The column of component `name` (e.g. ``Transform3D:translation``): values (n, k) or (n,)
    numbers (cast to the component's type), one row each, or rows split at offsets (m + 1,)."""
    desc, typ = _components()[name]
    if pa.types.is_fixed_size_list(typ):               # float32 vectors (n, k)
        flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
        arr = pa.FixedSizeListArray.from_arrays(_arrow(flat), type=typ)
    elif pa.types.is_list(typ):
        arr = values                                   # built by _strips_array
    else:                                              # numbers (n,): float64 scalars, uint32 colours
        arr = _arrow(np.asarray(values, dtype=typ.to_pandas_dtype()))
    if offsets is None:
        offsets = np.arange(len(arr) + 1, dtype=np.int32)
    return rr.ComponentColumn(desc, _Batch(arr), offsets=np.asarray(offsets, dtype=np.int32))


def _arrow(values: np.ndarray, kind: str = ""):
    """A flat Arrow array over a numpy array's memory, without a copy or a conversion (much
    cheaper than ``pa.array``): float32, float64, int32, or int64 (kind "duration": ns)."""
    values = np.ascontiguousarray(values)
    typ = pa.duration("ns") if kind == "duration" else pa.from_numpy_dtype(values.dtype)
    return pa.Array.from_buffers(typ, len(values), [None, pa.py_buffer(values)])


def _offsets(lengths: np.ndarray) -> np.ndarray:
    """Row offsets (m + 1,) int32 from row lengths (m,)."""
    out = np.zeros(len(lengths) + 1, dtype=np.int32)
    np.cumsum(lengths, out=out[1:])
    return out


def _strips_array(points: np.ndarray, lens=None):
    """LineStrip3D components as one Arrow array built in numpy (the SDK converts strip by strip).

    points : (m, k, 3), m strips of k points each (lens None); or (P, 3), the points of strips of
    lengths lens (r,) one after the other.
    """
    dtype = _components()["LineStrips3D:strips"][1]
    points = np.asarray(points, dtype=np.float32)
    if lens is None:
        m, k = points.shape[0], points.shape[1]
        offsets = np.arange(0, (m + 1) * k, k, dtype=np.int32)
    else:
        offsets = _offsets(lens)
    inner = pa.FixedSizeListArray.from_arrays(_arrow(points.reshape(-1)), type=dtype.value_type)
    return pa.ListArray.from_arrays(_arrow(offsets), inner, type=dtype)


# The static styles, as the component batches rec.log takes: made once per process, since an
# archetype's conversion (and its as_component_batches, ~0.2 ms) costs far more than the log.

@functools.lru_cache(maxsize=None)
def _series_style(key: str, colour: int) -> tuple:
    """The static style of a series entity: a line named with its unit in palette colour
    `colour`, or, for the strobe (colour -1), diamond markers."""
    if colour < 0:
        style = rr.SeriesPoints(names=series_label(key), colors=[(20, 20, 20)],
                                markers=["diamond"], marker_sizes=[4.0])
    else:
        style = rr.SeriesLines(names=series_label(key), colors=[_PALETTE[colour % len(_PALETTE)]])
    return tuple(style.as_component_batches())


@functools.cache
def _scene_styles() -> tuple:
    """(entity, batches) of the static scene logged when a recording opens."""
    styles = (
        ("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP),
        (VEHICLE, rr.ViewCoordinates.RIGHT_HAND_Z_UP),   # the vehicle view's origin: up is +z too
        (f"{VEHICLE}/cords", rr.LineStrips3D.from_fields(
            labels=["leading edge", "trailing edge", "diagonal LE-TE", "diagonal TE-LE"])),
        (f"{VEHICLE}/wing", rr.Mesh3D.from_fields(
            triangle_indices=[[0, 1, 2], [0, 2, 3]], albedo_factor=_WING_RGBA,
            face_rendering=rr.components.MeshFaceRendering.DoubleSided)),
        ("/world/sensor_ray", rr.LineStrips3D.from_fields(colors=[_RAY_RGB],
                                                          radii=rr.Radius.ui_points(1.0))),
        (TRAIL, rr.LineStrips3D.from_fields(colors=[_TRAIL_RGB], radii=rr.Radius.ui_points(1.5))),
        (SCAN, rr.LineStrips3D.from_fields(colors=[_SCAN_RGB], radii=rr.Radius.ui_points(1.5))),
    )
    return tuple((entity, tuple(style.as_component_batches())) for entity, style in styles)


@functools.lru_cache(maxsize=16)
def _body_styles(radius: float, height: float, length: float, start: tuple, quat: tuple) -> tuple:
    """(entity, batches) of the static bodies: the centerbody cylinder (m), the tip rod capsule
    of the given length (m) from start (3,) along the quaternion's z (x, y, z, w), tip frame."""
    return ((f"{VEHICLE}/centerbody/body", tuple(rr.Cylinders3D(
                lengths=[height], radii=[radius], colors=[_BODY_RGB]).as_component_batches())),
            (f"{VEHICLE}/tip/rod", tuple(rr.Capsules3D(
                lengths=[length], radii=[max(0.03 * length, 1e-4)], translations=[start],
                quaternions=[rr.Quaternion(xyzw=quat)], colors=[_TIP_RGB]).as_component_batches())))


class _Times:
    """A sim_time index column (``rr.TimeColumn``'s interface) made straight from integer
    nanoseconds, without the SDK's conversions."""

    __slots__ = ("array",)

    def __init__(self, times_ns: np.ndarray):
        self.array = _arrow(np.asarray(times_ns, dtype=np.int64), "duration")

    def timeline_name(self) -> str:
        return TIMELINE

    def as_arrow_array(self):
        return self.array


@numba.njit(cache=True, nogil=True)
def _walk_due(tn, steps, due, none_due):
    """The frame rule's walk over a batch (:meth:`DropRecorder._due_rows`): the rows of times tn
    (n,) int ns that are due, each moving the next frame's time `due` (ns; none_due: none yet,
    the first row is due) on by its frame interval steps[i] (ns), or a whole interval past a
    late frame. Returns (rows (k,) int64, the next frame's time)."""
    rows = np.empty(tn.size, dtype=np.int64)
    k = 0
    for i in range(tn.size):
        t = tn[i]
        if none_due or t >= due:
            rows[k] = i
            k += 1
            step = steps[i]
            due = t + step if none_due or t >= due + step else due + step
            none_due = False
    return rows[:k], due


class _Trail:
    """A line drawn a segment a frame (the trail, the scan): each frame with a point gets the
    segment from the frame before's point to its own, a frame without one (a break) none, and
    the next point starts the line afresh. The last point carries from batch to batch, so the
    segments do not depend on where the batches end."""

    def __init__(self):
        self.last = np.full(3, np.nan)   # the last frame's point (NaN: none, a break)

    def add_many(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A batch of frames, in order: points (m, 3) (a row with a NaN: no point, a break).
        Returns which frames have a segment (m,) bool and the segments' end points (s, 2, 3)
        float32, frame by frame."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        if not len(pts):
            return np.zeros(0, dtype=bool), np.zeros((0, 2, 3), dtype=np.float32)
        ok = np.isfinite(pts).all(axis=1)
        before = np.concatenate([self.last[None], pts[:-1]])
        has = ok & np.isfinite(before).all(axis=1)
        segments = np.stack([before[has], pts[has]], axis=1).astype(np.float32)
        self.last = pts[-1].copy() if ok[-1] else np.full(3, np.nan)
        return has, segments

    def add(self, p) -> np.ndarray | None:
        """One frame's point (3,) or None (a break): its segment (2, 3), or None."""
        row = np.full((1, 3), np.nan) if p is None else np.asarray(p, dtype=float).reshape(1, 3)
        has, segments = self.add_many(row)
        return segments[0] if has[0] else None


def _sigint_deferred():
    """Hold off Ctrl-C, and SIGTERM and SIGHUP where the command line handles them (in the main
    thread), while a batch is sent or the file is finished (:func:`samara_mj.core.signals.deferred`)."""
    return deferred()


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
    frames_per_revolution : scene frames per revolution of the spin (each state's, or the one
        given to :meth:`frame_due`; at least 20, so the wing's turn reads as motion, not as a
        strobe).
    max_frame_rate_hz : the most scene frames per simulated second, Hz (keeps a fast spin's
        recording light; frames only come at samples anyway).
    vehicle_size_m : how far the wing reaches from the centerbody, m (frames the vehicle view;
        see :func:`blueprint`).
    tension_scale_n : cord tension drawn full red (default: the largest seen so far).
    trail_s : how many seconds of the trail and the scan the world view shows behind the time
        cursor, s (None: all of them, from the release; see :func:`blueprint`).
    sample_batch : samples buffered before they are sent: the states of :meth:`add_state` (the
        buffer is preallocated at this size, 8192 states ~ 3 MB, 16 s of a drop; their frames go
        with them: each send has a fixed cost, so fewer and larger batches are cheaper) and,
        separately, the rows of :meth:`add_sample`. frame_batch : frames of :meth:`log_frame`
        buffered.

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

    def __init__(self, path=None, *, name: str, recording_id: str | None = None,
                 display_rate_hz: float = 30.0, frames_per_revolution: float = 24.0,
                 max_frame_rate_hz: float = 600.0, vehicle_size_m: float | None = None,
                 tension_scale_n: float | None = None, trail_s: float | None = None,
                 sample_batch: int = 8192, frame_batch: int = 120):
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
        if trail_s is not None and not (isinstance(trail_s, (int, float)) and math.isfinite(trail_s)
                                        and trail_s > 0):
            raise ValueError(f"trail_s must be a positive number of seconds or None, not {trail_s!r}")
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
        self._layout: DropLayout | None = None
        self._states = _NoDrop("DropRecorder.add_state before start(layout)")
        self._n_states = 0                              # states processed (sent or pending)
        self._rows: list[tuple[int, dict]] = []        # buffered add_sample calls
        self._n_rows = 0                                # add_sample calls, all told
        self._series: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}   # key -> (t ns, values)
        self._blocks: list[dict] = []                   # buffered scene frames, in blocks
        self._n_logged = 0                              # frames of log_frame in the blocks
        self._revs: list[tuple] = []                    # buffered revolutions (t ns, values)
        self.n_revolutions = 0
        self._keys_seen: set[str] = set()               # series keys styled
        self._colour_index = dict(_COLOUR_INDEX)        # series key -> palette index
        self._valid_keys: set[str] = set()
        self._static_done = False
        self._trail = _Trail()
        self._scan = _Trail()
        self.n_frames = 0
        self.path_written: pathlib.Path | None = None

        batcher = rr.ChunkBatcherConfig(flush_tick=timedelta(days=3650), flush_num_bytes=1 << 20,
                                        flush_num_rows=4096)
        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id,
                                       send_properties=False, batcher_config=batcher)
        self._rec.set_log_time_enabled(False)
        self._rec.set_log_tick_enabled(False)
        try:
            self._rec.save(self._tmp, default_blueprint=blueprint(vehicle_size_m, trail_s))
        except Exception as e:
            with contextlib.suppress(Exception):
                self._rec.disconnect()
            with contextlib.suppress(OSError):
                self._tmp.unlink()
            raise OSError(f"cannot write recording {self.path}: {e}") from None
        self._closed = False
        rec = self._rec
        rec.send_recording_name(self.name)
        for entity, batches in _scene_styles():
            rec.log(entity, batches, static=True)

    # -- time ---------------------------------------------------------------------------------
    @staticmethod
    def _ns(t: float) -> int:
        return int(round(float(t) * _NS))

    @property
    def n_samples(self) -> int:
        """Samples taken: states of :meth:`add_state` and calls of :meth:`add_sample`."""
        return self._n_states + self._states.n + self._n_rows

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
        a whole fraction of the sample rate is still kept. (The states of :meth:`add_state` get
        their frames by the same rule, in bulk: :meth:`_due_rows`.)
        """
        self._process_states()           # the rule's state as the states before this left it
        if spin is not None:
            w = abs(float(spin))
            if math.isfinite(w):
                self._spin = w
                if w > self.max_spin:
                    self.max_spin = w
        return self._next_frame_ns is None or self._ns(t) >= self._next_frame_ns

    def _advance_frame_clock(self, tn: int, step: int) -> None:
        """A frame at tn (ns) with the frame interval step (ns): when the next one is due."""
        due = self._next_frame_ns
        if due is None or tn >= due + step:     # the first frame, or late by a whole interval
            self._next_frame_ns = tn + step
        elif tn >= due:                          # due: the next one an interval after this one was due
            self._next_frame_ns = due + step

    def _due_rows(self, tn: np.ndarray, spin: np.ndarray) -> np.ndarray:
        """The rows of a batch of samples (times tn (n,) ns, spins (n,) rad/s, in order) that get
        a scene frame: :meth:`frame_due` and the frame interval of :meth:`log_frame`, sample by
        sample, with the rule's state (the next frame's time, the last finite spin, the fastest
        spin) carried from batch to batch. The rates are vectorized (the same arithmetic as
        :meth:`frame_rate`); only the walk from one due frame to the next is a loop, compiled
        (:func:`_walk_due`)."""
        w = np.abs(np.asarray(spin, dtype=float))
        ok = np.isfinite(w)
        if not ok.all():                 # a non-finite spin leaves the last finite one in force
            last = np.maximum.accumulate(np.where(ok, np.arange(len(w)), -1))
            w = np.where(last >= 0, w[np.maximum(last, 0)], self._spin)
        if ok.any():
            self.max_spin = max(self.max_spin, float(w[ok].max()))
        if len(w):
            self._spin = float(w[-1])
        rate = np.minimum(self._max_rate, np.maximum(self._rate, self._per_rev * w / (2.0 * math.pi)))
        steps = np.maximum(1, np.rint(_NS / rate)).astype(np.int64)
        due = self._next_frame_ns
        rows, due = _walk_due(np.ascontiguousarray(tn, dtype=np.int64), steps,
                              -1 if due is None else due, due is None)
        self._next_frame_ns = int(due) if len(tn) or self._next_frame_ns is not None else None
        return rows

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
        tn = np.rint(b.t[:n] * _NS).astype(np.int64)      # as _ns: round half to even
        tensions = lay.tensions(b.lengths[:n])
        for k, v in sample_columns(b.motion[:n], b.kernel[:n], tensions).items():
            self._series.setdefault(k, []).append((tn, v))
        rows = self._due_rows(tn, b.motion[:n, 1])
        if len(rows):
            self._blocks.append(self._state_frames(tn[rows], b.qpos[rows], tensions[rows]))
        self._n_states += n
        b.n = 0

    def _state_frames(self, tn: np.ndarray, qpos: np.ndarray, tensions: np.ndarray) -> dict:
        """Scene frames (m of them) from states: times tn (m,) ns, qpos (m, nq), cord tensions
        (m, 4) N. The centerbody c.m. x1 and rotation R1, the tip's x2 and R2 from qpos; the cord
        ends, the wing corners and the scan point from the layout's sites, all vectorized."""
        lay = self._layout
        if not self._static_done:
            self._log_bodies(lay.tip_sites[0], lay.tip_sites[1], lay.body_radius, lay.body_height,
                             lay.rod_length)
        x1, x2 = qpos[:, 0:3], qpos[:, 7:10]
        q1, q2 = _unit_quats(qpos[:, 3:7]), _unit_quats(qpos[:, 10:14])
        R1, R2 = _matrices(q1), _matrices(q2)
        # relative to the centerbody, computed so (not as a difference of world points): the
        # vehicle view's frame, and float32 keeps ~0.01 um there where it has ~60 um at 600 m
        roots = lay.root_sites @ R1.transpose(0, 2, 1)                          # (m, 2, 3)
        tips = (x2 - x1)[:, None, :] + lay.tip_sites @ R2.transpose(0, 2, 1)   # (m, 2, 3)
        ends = np.stack([roots[:, geometry.CORD_ROOT], tips[:, geometry.CORD_TIP]], axis=2)
        corners = np.stack([roots[:, 0], roots[:, 1], tips[:, 1], tips[:, 0]], axis=1)
        # the boresight (down the centerbody axis -z1, canted about x1) where it meets z = 0
        c = lay.scan_cant
        axis = -(math.cos(c) * R1[:, :, 2] + math.sin(c) * R1[:, :, 1])
        down = axis[:, 2] < -1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            scan = x1 + (-x1[:, 2] / np.where(down, axis[:, 2], -1.0))[:, None] * axis
        scan[~down] = np.nan
        return self._frames_block(tn, x1, _xyzw(q1), x2 - x1, _xyzw(q2), ends, tensions,
                                  corners, scan)

    def _frames_block(self, tn, x1, q1, tip, q2, ends, tensions, corners, scan) -> dict:
        """m frames, columnar, ready to send: times tn (m,) ns; x1 (m, 3) world m; q1, q2 (m, 4)
        (x, y, z, w); tip (m, 3) m, ends (m, 4, 2, 3) m and corners (m, 4, 3) m relative to x1;
        tensions (m, 4) N; scan (m, 3) world m, NaN where the boresight misses. The tension
        colours, the trail and the scan (in frame order: they carry state) are made here."""
        fin = np.where(np.isfinite(tensions), tensions, -np.inf).max(axis=1)
        peak = np.maximum.accumulate(np.concatenate([[self._max_tension], fin]))[1:]
        self._max_tension = float(peak[-1])
        scale = peak if self._tension_scale is None else np.full(len(tn), self._tension_scale)
        hit = np.isfinite(scan).all(axis=1)
        ray = np.stack([x1[hit], scan[hit]], axis=1).astype(np.float32)       # (h, 2, 3)
        self.n_frames += len(tn)
        return {"tn": tn, "pos": np.asarray(x1, dtype=float), "q1": q1, "tip": tip, "q2": q2,
                "ends": np.asarray(ends, dtype=np.float32),
                "colors": _tension_colors(tensions, scale),
                "corners": np.asarray(corners, dtype=np.float32),
                "trail": self._trail.add_many(x1), "scan": self._scan.add_many(scan),
                "rays": hit.astype(np.int64), "ray_points": ray}

    # -- scene, by hand -----------------------------------------------------------------------
    def log_frame(self, t, *, body_pos, body_rot, tip_pos, tip_rot, cord_ends, cord_tensions,
                  wing_corners, body_radius, body_height, rod_length, scan_point) -> None:
        """Buffer one display frame of the scene at sim time t, s (world metres; rotations'
        columns = body axes); a frame logged before it was due leaves the next one where it was."""
        self._require_open()
        self._process_states()
        tn = self._ns(t)
        x1 = np.array(body_pos, dtype=float).reshape(3)
        R1 = np.array(body_rot, dtype=float).reshape(3, 3)
        x2 = np.array(tip_pos, dtype=float).reshape(3)
        R2 = np.array(tip_rot, dtype=float).reshape(3, 3)
        ends = np.array(cord_ends, dtype=float).reshape(1, 4, 2, 3) - x1
        ten = np.array(cord_tensions, dtype=float).reshape(1, 4)
        corners64 = np.array(wing_corners, dtype=float).reshape(4, 3)
        if not self._static_done:        # the tip rod in the tip's frame: along its LE-TE line
            self._log_bodies(R2.T @ (corners64[3] - x2), R2.T @ (corners64[2] - x2),
                             float(body_radius), float(body_height), float(rod_length))
        scan = np.full((1, 3), np.nan)
        if scan_point is not None:
            scan[0] = np.array(scan_point, dtype=float).reshape(3)
        self._blocks.append(self._frames_block(
            np.array([tn], dtype=np.int64), x1[None], _quats_xyzw(R1), (x2 - x1)[None],
            _quats_xyzw(R2), ends, ten, (corners64 - x1)[None], scan))
        self._n_logged += 1
        self._advance_frame_clock(tn, max(1, int(round(_NS / self.frame_rate()))))
        if self._n_logged >= self._frame_batch:
            self._flush()

    def _log_bodies(self, le, te, radius, height, rod_length) -> None:
        """The static bodies: the centerbody cylinder; the tip rod from its leading-edge end le
        (3,) to its trailing-edge end te (3,) in the tip frame, m (rod_length, when positive,
        drawn centred on that line)."""
        d = np.asarray(te, dtype=float) - np.asarray(le, dtype=float)
        n = float(np.linalg.norm(d))
        u = d / n if n > 0 else np.array([0.0, 0.0, 1.0])
        length = float(rod_length) if rod_length > 0 else n
        start = 0.5 * (np.asarray(le) + np.asarray(te)) - 0.5 * length * u
        for entity, batches in _body_styles(float(radius), float(height), length,
                                            tuple(start.tolist()), tuple(_quat_z_to(u).tolist())):
            self._rec.log(entity, batches, static=True)
        self._static_done = True

    # -- series, by hand ----------------------------------------------------------------------
    def add_sample(self, t, **values: float) -> None:
        """Buffer one sample of the time series at sim time t (keys: see the module docstring)."""
        self._require_open()
        if not values.keys() <= self._valid_keys:
            self._check_keys(values)
        self._rows.append((self._ns(t), values))
        self._n_rows += 1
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
    @staticmethod
    def _time(times_ns) -> list:
        """The indexes of send_columns: the sim_time column of times (n,) ns."""
        return [_Times(times_ns)]

    def _flush(self) -> None:
        with _sigint_deferred():
            self._send_all()

    def _send_all(self) -> None:
        self._rows_to_series()           # first: a bad value fails here, before anything is sent
        self._process_states()
        self._send_series()
        self._send_revolutions()
        self._send_frames()

    def _style(self, key: str) -> None:
        """The static style of a series entity, once: a line in its palette colour (by a fixed
        key order, so a key's colour does not depend on when the batches went), or the strobe's
        markers."""
        if key in self._keys_seen:
            return
        self._keys_seen.add(key)
        if key in STROBE:
            style = _series_style(key, -1)
        else:
            style = _series_style(key, self._colour_index.setdefault(key, len(self._colour_index)))
        self._rec.log(series_entity(key), style, static=True)

    def _send_revolutions(self) -> None:
        revs = self._revs
        if not revs:
            return
        ts = np.fromiter((r[0] for r in revs), dtype=np.int64, count=len(revs))
        vals = np.array([r[1] for r in revs], dtype=np.float64).reshape(-1, 3)
        T = self._time(ts)
        for j, key in enumerate(STROBE):
            self._style(key)
            self._rec.send_columns(series_entity(key), indexes=T,
                                   columns=[_column("Scalars:scalars", vals[:, j])])
        self._revs = []

    def _rows_to_series(self) -> None:
        """The buffered add_sample calls as columns, queued by key; a value that is not a number
        fails the batch (naming it and its time), which is then dropped: what was sent stays."""
        rows = self._rows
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
        for k, tv in cols.items():
            self._series.setdefault(k, []).append(tv)
        self._rows = []

    def _send_series(self) -> None:
        """One send_columns per series key of everything queued (the states' and add_sample's);
        keys queued with the same times (a batch of states) share one index column."""
        index: dict[tuple, list] = {}
        for k, parts in self._series.items():
            if not parts:
                continue
            ids = tuple(id(p[0]) for p in parts)
            T = index.get(ids)
            if T is None:
                T = index[ids] = self._time(np.concatenate([p[0] for p in parts]))
            v = parts[0][1] if len(parts) == 1 else np.concatenate([p[1] for p in parts])
            self._style(k)
            self._rec.send_columns(series_entity(k), indexes=T,
                                   columns=[_column("Scalars:scalars", np.asarray(v, dtype=np.float64))])
            parts.clear()

    def _send_frames(self) -> None:
        """The buffered frames, one send_columns per scene entity."""
        blocks, rec = self._blocks, self._rec
        if not blocks:
            return

        def cat(name):
            return blocks[0][name] if len(blocks) == 1 else np.concatenate([b[name] for b in blocks])
        tn = cat("tn")
        n = len(tn)
        T = self._time(tn)
        by_four = np.arange(0, 4 * n + 1, 4, dtype=np.int32)   # four cords, four corners a frame
        rec.send_columns(VEHICLE, indexes=T, columns=[_column("Transform3D:translation", cat("pos"))])
        rec.send_columns(f"{VEHICLE}/centerbody", indexes=T,
                         columns=[_column("Transform3D:quaternion", cat("q1"))])
        rec.send_columns(f"{VEHICLE}/tip", indexes=T, columns=[
            _column("Transform3D:translation", cat("tip")), _column("Transform3D:quaternion", cat("q2"))])
        rec.send_columns(f"{VEHICLE}/cords", indexes=T, columns=[
            _column("LineStrips3D:strips", _strips_array(cat("ends").reshape(4 * n, 2, 3)), by_four),
            _column("LineStrips3D:colors", _packed_rgba(cat("colors")), by_four)])
        rec.send_columns(f"{VEHICLE}/wing", indexes=T, columns=[
            _column("Mesh3D:vertex_positions", cat("corners").reshape(4 * n, 3), by_four)])
        for entity, key in ((TRAIL, "trail"), (SCAN, "scan")):   # only the frames with a segment
            has = np.concatenate([b[key][0] for b in blocks])
            segments = np.concatenate([b[key][1] for b in blocks])
            if len(segments):
                rec.send_columns(entity, indexes=self._time(tn[has]), columns=[
                    _column("LineStrips3D:strips", _strips_array(segments))])
        rec.send_columns("/world/sensor_ray", indexes=T, columns=[
            _column("LineStrips3D:strips", _strips_array(cat("ray_points")), _offsets(cat("rays")))])
        self._blocks = []
        self._n_logged = 0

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
        self._states = _NoDrop(f"the recording {self.path} is closed")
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
        if getattr(self, "_closed", True):  # closed, or never opened: nothing to release (and
            return                          # at the interpreter's exit, no module to call on)
        try:
            self.abort()
        except Exception:
            pass
