"""The names and looks of a drop recording: entity paths, series groups and labels, the blueprint.

A drop recording (:class:`samara_mj.sim.recording.DropRecorder`) logs its scene under ``/world``
and its time series under ``/series/<group>/<key>``; this module says which entity a series key
goes to, what its plot calls it (with its unit), how each entity is drawn (the static styles, made
once per process) and how the viewer lays the views out (:func:`blueprint`).
"""
from __future__ import annotations

import functools
import math

import rerun as rr
import rerun.blueprint as rrb

from .about import STEADY_KEYS
from .series import MEAN_CHANNELS, REVOLUTION_CHANNELS, SAMPLE_CHANNELS

APPLICATION_ID = "samara_mj"
#: the sim-time timeline: integer nanoseconds of simulated time (NS a second)
TIMELINE = "sim_time"
NS = 1_000_000_000

TRAIL, SCAN = "/world/trail", "/world/scan"
#: the entity that moves with the vehicle (the main 3D view's origin)
VEHICLE = "/world/vehicle"
#: a frame at the centerbody c.m. turned about the vertical by the centerbody's yaw, the turning
#: view's origin: seen from it the vehicle does not spin, and up stays up
TURNING = f"{VEHICLE}/turning"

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
#: the steady state of the same configuration, drawn as a flat reference line on the plot of
#: the drop's series: series key of the reference -> the drop's series key (STEADY_KEYS)
STEADY = {f"steady_{k}": k for k in STEADY_KEYS}
_UNITS = (("_ft_s", "ft/s"), ("_m_s", "m/s"), ("_hz", "Hz"), ("_deg", "deg"), ("_rad", "rad"),
          ("_lbf", "lbf"), ("_n", "N"), ("_ft", "ft"), ("_m", "m"), ("_s", "s"))
_PALETTE = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
            (140, 86, 75), (227, 119, 194), (127, 127, 127))
#: palette indexes that are not colours of the palette: the strobe's markers, the steady line
STROBE_STYLE, STEADY_STYLE = -1, -2

# series key -> palette index: the drop's keys in a fixed order (the one a drop's batches used to
# meet them in), any other key after them as it comes
COLOUR_INDEX = {k: i for i, k in enumerate(SAMPLE_CHANNELS + REVOLUTION_CHANNELS + MEAN_CHANNELS)}

_BODY_RGB = (140, 148, 158)
_TIP_RGB = (217, 115, 38)
_WING_RGBA = (235, 200, 90, 170)
_TRAIL_RGB = (90, 160, 255)
_SCAN_RGB = (60, 200, 90)
_RAY_RGB = (60, 200, 90)
_STEADY_RGB = (30, 30, 30)


def series_group(key: str) -> str:
    """The time-series view (entity group) a sample key is drawn in."""
    if key in STROBE:
        return "strobe"
    if key in STEADY:
        return series_group(STEADY[key])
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


def blueprint(vehicle_size_m: float | None = None, trail_s: float | None = None):
    """The layout: the vehicle view (main, body-centred) over the world view (trail and scan) on
    the left; beside them the turning view (the vehicle in a frame turned with the centerbody's
    yaw, so that the flap and the tip's twist are seen standing still); sink, spin, angles,
    tensions and in-flow plots stacked on the right.

    vehicle_size_m : about how far the wing reaches from the centerbody, m; when given, the
    vehicle views' cameras start at a few times that distance (otherwise the viewer frames what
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
    turning = rrb.Spatial3DView(origin=TURNING, contents=[f"{VEHICLE}/**"],
                                name="Vehicle, turning with the centerbody (m)", eye_controls=eye)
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
            turning,
            rrb.Vertical(*[plot(g) for g in ("sink", "spin", "angles", "tensions", "inflow")]),
            column_shares=[3, 2, 2],
        ),
        collapse_panels=False,
    )


# The static styles, as the component batches rec.log takes: made once per process, since an
# archetype's conversion (and its as_component_batches, ~0.2 ms) costs far more than the log.

@functools.lru_cache(maxsize=None)
def series_style(key: str, colour: int) -> tuple:
    """The static style of a series entity: a line named with its unit in palette colour
    `colour`; for the strobe (STROBE_STYLE) diamond markers; for a steady reference
    (STEADY_STYLE) a dark, wider line."""
    if colour == STROBE_STYLE:
        style = rr.SeriesPoints(names=series_label(key), colors=[(20, 20, 20)],
                                markers=["diamond"], marker_sizes=[4.0])
    elif colour == STEADY_STYLE:
        style = rr.SeriesLines(names=series_label(key), colors=[_STEADY_RGB], widths=[2.0])
    else:
        style = rr.SeriesLines(names=series_label(key), colors=[_PALETTE[colour % len(_PALETTE)]])
    return tuple(style.as_component_batches())


@functools.cache
def scene_styles() -> tuple:
    """(entity, batches) of the static scene logged when a recording opens."""
    styles = (
        ("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP),
        (VEHICLE, rr.ViewCoordinates.RIGHT_HAND_Z_UP),   # the vehicle view's origin: up is +z too
        (TURNING, rr.ViewCoordinates.RIGHT_HAND_Z_UP),   # and the turning view's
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
def body_styles(radius: float, height: float, length: float, start: tuple, quat: tuple) -> tuple:
    """(entity, batches) of the static bodies: the centerbody cylinder (m), the tip rod capsule
    of the given length (m) from start (3,) along the quaternion's z (x, y, z, w), tip frame."""
    return ((f"{VEHICLE}/centerbody/body", tuple(rr.Cylinders3D(
                lengths=[height], radii=[radius], colors=[_BODY_RGB]).as_component_batches())),
            (f"{VEHICLE}/tip/rod", tuple(rr.Capsules3D(
                lengths=[length], radii=[max(0.03 * length, 1e-4)], translations=[start],
                quaternions=[rr.Quaternion(xyzw=quat)], colors=[_TIP_RGB]).as_component_batches())))
