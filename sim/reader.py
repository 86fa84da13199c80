"""Reading a drop recording back: its entities, series, scene frames and blueprint.

:func:`read_recording` summarises an ``.rrd`` file written by
:class:`samara_mj.sim.recording.DropRecorder` (Rerun 0.41's ``rerun.chunk.RrdReader``), for
scripts that want the series without a viewer and for the tests; :func:`content_digest` is a
digest of what a recording holds, equal for two identical runs (the files themselves never are:
Rerun stamps every row with a time-based id).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import uuid

import numpy as np
import pyarrow as pa
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from .recording import TIMELINE, VEHICLE

_NS = 1_000_000_000


@dataclasses.dataclass(frozen=True)
class RecordingSummary:
    """What a recording holds. Times in seconds of sim time, values in the series' units.

    entity_paths : every entity of the data (sorted, the SDK's ``/__properties`` left out).
    n_times : distinct sim-time points of the series; n_frames : of the scene (/world/vehicle).
    last : series key -> its value at the latest time; series : key -> (times, values) arrays
        (the per-revolution strobe under its ``rev_*`` keys). frame_times : s, the scene frames.
    timelines : the data's timelines; has_blueprint and blueprint_views ((class, origin, name)).
    blueprint : one :class:`BlueprintView` per view, in layout order (main view first).
    """
    entity_paths: tuple
    n_times: int
    last: dict
    series: dict
    n_frames: int = 0
    timelines: tuple = ()
    application_id: str = ""
    recording_id: str = ""
    recording_name: str | None = None
    has_blueprint: bool = False
    blueprint_views: tuple = ()
    blueprint: tuple = ()
    frame_times: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))


@dataclasses.dataclass(frozen=True)
class BlueprintView:
    """One view of a recording's blueprint: cls ("3D", "TimeSeries"), origin, name, contents (the
    entity queries), legend ((corner name, visible) of a plot, or None), eye (the 3D camera's
    settings by component name, e.g. ``{"position": [...]}``, or None), time_ranges (the visible
    time ranges set on single entities: entity path -> ((timeline, start, end), ...), each
    bound ("cursor", ns) relative to the time cursor, ("absolute", ns), or None: unbounded)."""
    cls: str
    origin: str
    name: str
    contents: tuple = ()
    legend: tuple | None = None
    eye: dict | None = None
    time_ranges: dict = dataclasses.field(default_factory=dict)


def _index_ns(col) -> np.ndarray:
    return col.cast(pa.int64()).to_numpy(zero_copy_only=False)


def _latest(rb, col):
    vals = [x for x in rb.column(col).to_pylist() if x is not None]
    return vals[-1] if vals else None


def _time_ranges(rb) -> tuple:
    """The last row of a record batch's VisibleTimeRanges:ranges: ((timeline, start, end), ...),
    each bound ("cursor", ns) relative to the time cursor, ("absolute", ns), or None (unbounded)."""
    col = rb.column("VisibleTimeRanges:ranges")
    ranges = col[len(col) - 1].values if len(col) else None
    if ranges is None:
        return ()
    kinds = {1: "cursor", 2: "absolute"}

    def bounds(union):
        return [(kinds[c], v) if c in kinds else None
                for c, v in zip(union.type_codes.to_pylist(), union.to_pylist())]
    span = ranges.field("range")
    return tuple(zip(ranges.field("timeline").to_pylist(), bounds(span.field("start")),
                     bounds(span.field("end"))))


def _blueprint_layout(reader) -> tuple:
    """The views of the blueprint as BlueprintView, in the order the containers list them."""
    corners = {c.value: c.name for c in rrb.Corner2D}
    views: dict[str, dict] = {}
    containers: dict[str, list] = {}
    root = None
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            ent = chunk.entity_path
            rb = chunk.to_record_batch()
            names = rb.schema.names
            if ent == "/viewport" and "ViewportBlueprint:root_container" in names:
                raw = _latest(rb, "ViewportBlueprint:root_container")
                while isinstance(raw, list) and len(raw) == 1 and isinstance(raw[0], list):
                    raw = raw[0]                          # a batch of one 16-byte id
                if raw is not None and len(raw) == 16:
                    root = f"container/{uuid.UUID(bytes=bytes(raw))}"
                continue
            if ent.startswith("/container/") and "ContainerBlueprint:contents" in names:
                containers[ent[1:]] = _latest(rb, "ContainerBlueprint:contents") or []
                continue
            if not ent.startswith("/view/"):
                continue
            parts = ent.split("/")
            v = views.setdefault(f"view/{parts[2]}", {})
            if len(parts) == 3:
                for key, col in (("cls", "ViewBlueprint:class_identifier"),
                                 ("origin", "ViewBlueprint:space_origin"),
                                 ("name", "ViewBlueprint:display_name")):
                    if col in names and _latest(rb, col) is not None:
                        last = _latest(rb, col)
                        v[key] = last[0] if isinstance(last, list) else last
            elif parts[3] == "ViewContents" and "ViewContents:query" in names:
                v["contents"] = tuple(_latest(rb, "ViewContents:query") or ())
            elif (parts[3:5] == ["ViewContents", "overrides"]
                  and "VisibleTimeRanges:ranges" in names):   # .../overrides/<entity>/visualizers
                entity = "/" + "/".join(parts[5:-1])
                v.setdefault("time_ranges", {})[entity] = _time_ranges(rb)
            elif parts[3] == "PlotLegend":
                corner = _latest(rb, "PlotLegend:corner") if "PlotLegend:corner" in names else None
                vis = _latest(rb, "PlotLegend:visible") if "PlotLegend:visible" in names else None
                corner = corner[0] if isinstance(corner, list) else corner
                vis = vis[0] if isinstance(vis, list) else vis
                v["legend"] = (corners.get(corner), vis)
            elif parts[3] == "EyeControls3D":
                eye = v.setdefault("eye", {})
                for col in names:
                    if col.startswith("EyeControls3D:") and _latest(rb, col) is not None:
                        val = _latest(rb, col)
                        eye[col.split(":", 1)[1]] = val[0] if isinstance(val, list) and len(val) == 1 \
                            and isinstance(val[0], (list, str, int, float)) else val
    order: list[str] = []

    def walk(node, seen=()):
        if node in seen:
            return
        if node.startswith("view/"):
            order.append(node)
        for child in containers.get(node, ()):
            walk(child, seen + (node,))
    if root is not None:
        walk(root)
    order += sorted(k for k in views if k not in order)
    return tuple(BlueprintView(cls=views[k].get("cls", ""), origin=views[k].get("origin", ""),
                               name=views[k].get("name", ""), contents=views[k].get("contents", ()),
                               legend=views[k].get("legend"), eye=views[k].get("eye"),
                               time_ranges=views[k].get("time_ranges", {}))
                 for k in order if k in views)


def _blueprint_views(reader) -> tuple:
    views: dict[str, dict] = {}
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            if not chunk.entity_path.startswith("/view/") or chunk.entity_path.count("/") != 2:
                continue
            rb = chunk.to_record_batch()
            v = views.setdefault(chunk.entity_path, {})
            for key, col in (("cls", "ViewBlueprint:class_identifier"), ("origin", "ViewBlueprint:space_origin"),
                             ("name", "ViewBlueprint:display_name")):
                if col in rb.schema.names:
                    vals = [x for x in rb.column(col).to_pylist() if x]
                    if vals:
                        last = vals[-1]
                        v[key] = last[0] if isinstance(last, list) else last
    return tuple(sorted((v.get("cls", ""), v.get("origin", ""), v.get("name", "")) for v in views.values()))


def read_recording(path) -> RecordingSummary:
    """Read a recording back (Rerun 0.41 ``rerun.chunk.RrdReader``) and summarize it."""
    reader = RrdReader(os.fspath(path))
    stores = reader.recordings()
    if not stores:
        raise ValueError(f"{path}: no recording in the file")
    store = stores[0]
    entities: set[str] = set()
    timelines: set[str] = set()
    parts: dict[str, list] = {}
    frame_times: set[int] = set()
    name = None
    for chunk in reader.stream(store=store):
        ent = chunk.entity_path
        if ent == "/__properties":
            rb = chunk.to_record_batch()
            if "RecordingInfo:name" in rb.schema.names:
                name = rb.column("RecordingInfo:name").to_pylist()[-1]
                name = name[0] if isinstance(name, list) else name
            continue
        entities.add(ent)
        timelines.update(chunk.timeline_names)
        if chunk.is_static:
            continue
        rb = chunk.to_record_batch()
        if ent.startswith("/series/") and "Scalars:scalars" in rb.schema.names:
            col = rb.column("Scalars:scalars")
            flat = col.flatten()
            if len(flat) == len(col) and col.null_count == 0:
                vals = flat.to_numpy(zero_copy_only=False).astype(np.float64)
            else:
                vals = np.array([x[0] if x else np.nan for x in col.to_pylist()], dtype=np.float64)
            parts.setdefault(ent.rsplit("/", 1)[-1], []).append((_index_ns(rb.column(TIMELINE)), vals))
        elif ent in (VEHICLE, "/world/centerbody") and TIMELINE in rb.schema.names:
            # the vehicle's frame (older recordings: the centerbody's)
            frame_times.update(_index_ns(rb.column(TIMELINE)).tolist())
    series, last = {}, {}
    all_times: set[int] = set()
    for key, chunks in parts.items():
        tn = np.concatenate([c[0] for c in chunks])
        vals = np.concatenate([c[1] for c in chunks])
        order = np.argsort(tn, kind="stable")
        tn, vals = tn[order], vals[order]
        all_times.update(tn.tolist())
        series[key] = (tn / _NS, vals)
        last[key] = float(vals[-1])
    return RecordingSummary(
        entity_paths=tuple(sorted(entities)), n_times=len(all_times), last=last, series=series,
        n_frames=len(frame_times), timelines=tuple(sorted(timelines)),
        application_id=store.application_id, recording_id=store.recording_id, recording_name=name,
        has_blueprint=bool(reader.blueprints()), blueprint_views=_blueprint_views(reader),
        blueprint=_blueprint_layout(reader),
        frame_times=np.array(sorted(frame_times), dtype=np.int64) / _NS)


def _canonical(value):
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, dict):
        return {k: _canonical(v) for k, v in value.items()}
    if isinstance(value, bytes):
        return value.hex()
    return value


def content_digest(path) -> str:
    """SHA-256 of what a recording holds, independent of the SDK's row/chunk ids and chunking.

    Covers every row of the data store (entity, static or not, time indexes, component values),
    the application id and the blueprint's view layout (class, origin, name); not the recording
    id, which each run has of its own. Two runs that log the same thing give the same digest even
    though their files differ byte for byte.
    """
    reader = RrdReader(os.fspath(path))
    lines = []
    for store in reader.recordings():
        lines.append(json.dumps(["store", store.application_id]))
        for chunk in reader.stream(store=store):
            rb = chunk.to_record_batch()
            cols = {}
            for name in rb.schema.names:
                if name == "rerun.controls.RowId":
                    continue
                col = rb.column(name)
                if pa.types.is_timestamp(col.type) or pa.types.is_duration(col.type):
                    col = col.cast(pa.int64())
                cols[name] = col.to_pylist()
            for i in range(rb.num_rows):
                row = {k: v[i] for k, v in cols.items() if v[i] is not None}
                lines.append(json.dumps([chunk.entity_path, chunk.is_static, _canonical(row)], sort_keys=True))
    lines.append(json.dumps(["blueprint", _blueprint_views(reader)]))
    h = hashlib.sha256()
    for line in sorted(lines):
        h.update(line.encode())
        h.update(b"\n")
    return h.hexdigest()


__all__ = ["BlueprintView", "RecordingSummary", "content_digest", "read_recording"]
