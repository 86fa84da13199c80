"""Columns for ``RecordingStream.send_columns``, built straight from numpy as Arrow arrays.

The archetypes' ``columns()`` convert (and check) every value in Python, about 0.1-1 ms a call;
the columns here are built from numpy as Arrow arrays of the types the SDK's own conversion gives
(asked once, on a one-row sample, so the data are what the archetypes write), and handed to
``send_columns`` as ``rr.ComponentColumn``; the sim-time index column is made from integer
nanoseconds the same way.
"""
from __future__ import annotations

import functools

import numpy as np
import pyarrow as pa
import rerun as rr

from .blueprint import TIMELINE


class _Batch:
    """A prebuilt Arrow array as a component batch (what ``rr.ComponentColumn`` partitions)."""

    __slots__ = ("array",)

    def __init__(self, array):
        self.array = array

    def as_arrow_array(self):
        return self.array


@functools.cache
def components() -> dict:
    """Component name -> (descriptor, Arrow type) of the columns a drop recording sends."""
    found = {}
    for cols in (rr.Transform3D.columns(translation=np.zeros((1, 3)), quaternion=[[0.0, 0.0, 0.0, 1.0]]),
                 rr.LineStrips3D.columns(strips=[np.zeros((2, 3))], colors=[[0, 0, 0]]),
                 rr.Mesh3D.columns(vertex_positions=np.zeros((1, 3))),
                 rr.Scalars.columns(scalars=np.zeros(1))):
        for c in cols:
            d = c.component_descriptor()
            found[str(d)] = (d, c.component_batch.as_arrow_array().type)
    return found


def column(name: str, values, offsets: np.ndarray | None = None):
    """The column of component `name` (e.g. ``Transform3D:translation``): values (n, k) or (n,)
    numbers (cast to the component's type), one row each, or rows split at offsets (m + 1,)."""
    desc, typ = components()[name]
    if pa.types.is_fixed_size_list(typ):               # float32 vectors (n, k)
        flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
        arr = pa.FixedSizeListArray.from_arrays(arrow(flat), type=typ)
    elif pa.types.is_list(typ):
        arr = values                                   # built by strips_array
    else:                                              # numbers (n,): float64 scalars, uint32 colours
        arr = arrow(np.asarray(values, dtype=typ.to_pandas_dtype()))
    if offsets is None:
        offsets = np.arange(len(arr) + 1, dtype=np.int32)
    return rr.ComponentColumn(desc, _Batch(arr), offsets=np.asarray(offsets, dtype=np.int32))


def arrow(values: np.ndarray, kind: str = ""):
    """A flat Arrow array over a numpy array's memory, without a copy or a conversion (much
    cheaper than ``pa.array``): float32, float64, int32, or int64 (kind "duration": ns)."""
    values = np.ascontiguousarray(values)
    typ = pa.duration("ns") if kind == "duration" else pa.from_numpy_dtype(values.dtype)
    return pa.Array.from_buffers(typ, len(values), [None, pa.py_buffer(values)])


def row_offsets(lengths: np.ndarray) -> np.ndarray:
    """Row offsets (m + 1,) int32 from row lengths (m,)."""
    out = np.zeros(len(lengths) + 1, dtype=np.int32)
    np.cumsum(lengths, out=out[1:])
    return out


def strips_array(points: np.ndarray, lens=None):
    """LineStrip3D components as one Arrow array built in numpy (the SDK converts strip by strip).

    points : (m, k, 3), m strips of k points each (lens None); or (P, 3), the points of strips of
    lengths lens (r,) one after the other.
    """
    dtype = components()["LineStrips3D:strips"][1]
    points = np.asarray(points, dtype=np.float32)
    if lens is None:
        m, k = points.shape[0], points.shape[1]
        offsets = np.arange(0, (m + 1) * k, k, dtype=np.int32)
    else:
        offsets = row_offsets(lens)
    inner = pa.FixedSizeListArray.from_arrays(arrow(points.reshape(-1)), type=dtype.value_type)
    return pa.ListArray.from_arrays(arrow(offsets), inner, type=dtype)


def packed_rgba(rgb: np.ndarray) -> np.ndarray:
    """Opaque colours (n, 3) uint8 packed as Rerun's Color component, 0xRRGGBBAA (n,) uint32."""
    c = np.asarray(rgb, dtype=np.uint32)
    return (c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | np.uint32(255)


class TimeIndex:
    """A sim_time index column (``rr.TimeColumn``'s interface) made straight from integer
    nanoseconds, without the SDK's conversions."""

    __slots__ = ("array",)

    def __init__(self, times_ns: np.ndarray):
        self.array = arrow(np.asarray(times_ns, dtype=np.int64), "duration")

    def timeline_name(self) -> str:
        return TIMELINE

    def as_arrow_array(self):
        return self.array


def time_index(times_ns) -> list:
    """The indexes of send_columns: the sim_time column of times (n,) ns."""
    return [TimeIndex(times_ns)]
