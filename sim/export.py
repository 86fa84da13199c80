"""A drop's time series as files: CSV, Parquet and a PNG figure, from a
:class:`samara_mj.sim.series.SeriesLog`.

Every file goes through :func:`samara_mj.core.files.write_atomic` (one file) or
:func:`samara_mj.core.files.write_set` (several: all or none), so a reader never sees half a file
and an output that is a directory or one of the run's inputs is refused (``OutputRefused``).

Columns: ``t_s`` (simulated time, s) then one per channel, named with its unit (see
:data:`samara_mj.sim.series.CHANNELS`), the altitude ``altitude_ft`` last (the height of the
centerbody c.m. above the drop's ground, z = 0, ft) and the tip twist unwrapped (no jumps of 360
deg). A channel that has no value at a row (the window means and the per-revolution means come
once a revolution) is empty in CSV and null in Parquet.
"""
from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from samara_mj.core.files import write_atomic, write_set

from .about import SteadyReference
from .series import SeriesLog

#: unit of a column, from the end of its name (what Parquet's metadata and the plots say)
_UNITS = (("_ft_s", "ft/s"), ("_ft", "ft"), ("_hz", "Hz"), ("_deg", "deg"), ("_lbf", "lbf"),
          ("_s", "s"))


def unit_of(key: str) -> str:
    """The unit a column name ends with (``sink_rate_ft_s`` -> ``ft/s``), or ``""``."""
    for suffix, unit in _UNITS:
        if key.endswith(suffix):
            return unit
    return ""


def csv_text(log: SeriesLog, channels: Sequence[str] | None = None) -> str:
    """The log as CSV text: a header of column names, one row per sample time; values written
    with Python's shortest round-trip repr (they read back exactly), empty where missing."""
    cols = log.columns(channels)
    names = list(cols)
    out = io.StringIO()
    out.write(",".join(names) + "\n")
    data = [cols[n].tolist() for n in names]
    for row in zip(*data):
        out.write(",".join("" if math.isnan(v) else repr(v) for v in row))
        out.write("\n")
    return out.getvalue()


def parquet_writer(log: SeriesLog, channels: Sequence[str] | None = None, *, name: str = ""):
    """A callable writing the log as a Parquet file at the path it is given (for write_atomic):
    float64 columns, nulls where missing, the units in the schema's metadata."""
    cols = log.columns(channels)
    arrays = {k: pa.array(v, type=pa.float64(), mask=np.isnan(v)) for k, v in cols.items()}
    meta = {"units": json.dumps({k: unit_of(k) for k in cols}), "source": "samara_mj drop"}
    if name:
        meta["name"] = name
    table = pa.table(arrays).replace_schema_metadata({k: str(v) for k, v in meta.items()})

    def write(dest: Path) -> None:
        pq.write_table(table, str(dest))
    return write


def _end_value(log: SeriesLog, key: str, mean: str | None) -> tuple[float, float] | None:
    """(t s, value) at the end of the drop: the last window mean when there is one (what the
    drop reports), else the last sample of `key`; None when neither was logged."""
    for k in (mean, key):
        if k is None:
            continue
        t, v = log.series(k)
        if len(t):
            return float(t[-1]), float(v[-1])
    return None


def _steady_line(ax, log: SeriesLog, key: str, mean: str | None, steady: SteadyReference) -> None:
    """The steady value of `key` as a dashed line across the axis, the difference of the end of
    the drop from it (in the key's unit, and relative) written beside the line's right end."""
    ref = steady.value(key)
    if ref is None:
        return
    ax.axhline(ref, ls="--", lw=1.0, color="0.2", label=f"steady state ({steady.method})")
    end = _end_value(log, key, mean)
    if end is None:
        return
    t, v = end
    diff = v - ref
    rel = f" ({100.0 * diff / ref:+.2f} %)" if ref != 0 else ""
    ax.annotate(f"end - steady: {diff:+.3g} {unit_of(key)}{rel}", xy=(t, ref),
                xytext=(-4, 4 if v >= ref else -4), textcoords="offset points", ha="right",
                va="bottom" if v >= ref else "top", fontsize="small", color="0.2")


def figure(log: SeriesLog, *, title: str = "", steady: SteadyReference | None = None):
    """A matplotlib Figure (no pyplot) of sink, spin, cone, tip twist and cord tensions against
    time, each on an axis of its unit; the per-revolution means as markers, the window means
    dashed; with `steady` (converged), its sink, spin and cone as dark dashed lines, each with the
    difference of the end of the drop from it beside it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # ~0.3 s: only for --png
    from matplotlib.figure import Figure
    panels = (
        ("sink rate (ft/s)", ("sink_rate_ft_s",), "mean_sink_rate_ft_s", "rev_sink_rate_ft_s"),
        ("spin rate (Hz)", ("spin_rate_hz",), "mean_spin_rate_hz", "rev_spin_rate_hz"),
        ("cone angle (deg)", ("cone_angle_deg",), "mean_cone_angle_deg", "rev_cone_angle_deg"),
        ("tip twist (deg)", ("tip_twist_deg",), None, None),
        ("cord tension (lbf)", tuple(k for k in log.keys if k.startswith("tension_")), None, None),
    )
    fig = Figure(figsize=(8.0, 10.5))
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(panels), 1, sharex=True)
    for ax, (label, keys, mean, rev) in zip(axes, panels):
        for k in keys:
            t, v = log.series(k)
            if len(t):
                name = k.removeprefix("tension_").removesuffix("_lbf").replace("_", " ") \
                    if k.startswith("tension_") else "sample"
                ax.plot(t, v, lw=0.8, label=name)
        if rev:
            t, v = log.series(rev)
            if len(t):
                ax.plot(t, v, "d", ms=2, color="k", label="per revolution")
        if mean:
            t, v = log.series(mean)
            if len(t):
                ax.plot(t, v, "--", lw=1.0, color="tab:red", label="window mean")
        if steady is not None and len(keys) == 1:
            _steady_line(ax, log, keys[0], mean, steady)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize="small", framealpha=0.7)
    axes[-1].set_xlabel("simulated time (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def png_writer(log: SeriesLog, *, title: str = "", steady: SteadyReference | None = None):
    """A callable writing :func:`figure` as a PNG at the path it is given (for write_atomic)."""
    fig = figure(log, title=title, steady=steady)

    def write(dest: Path) -> None:
        fig.savefig(str(dest), format="png", dpi=100)
    return write


def write_outputs(log: SeriesLog, *, csv=None, parquet=None, png=None,
                  channels: Sequence[str] | None = None, name: str = "",
                  inputs: Iterable = (), steady: SteadyReference | None = None
                  ) -> dict[str, Path | None]:
    """Write the files asked for (paths; None: not written) as one set (all or none); returns
    ``{"csv": path or None, "parquet": ..., "png": ...}``, the paths written (a link's target).

    channels : the series of the CSV and the Parquet file (default: every one logged); the figure
    always shows sink, spin, cone, tip twist and the tensions, and the steady state beside the
    drop when `steady` is given. Refusals raise OutputRefused.
    """
    jobs: list[tuple[str, object, object]] = []
    if csv is not None:
        jobs.append(("csv", csv, csv_text(log, channels)))
    if parquet is not None:
        jobs.append(("parquet", parquet, parquet_writer(log, channels, name=name)))
    if png is not None:
        jobs.append(("png", png, png_writer(log, title=name, steady=steady)))
    out: dict[str, Path | None] = {"csv": None, "parquet": None, "png": None}
    if len(jobs) == 1:
        key, path, content = jobs[0]
        out[key] = write_atomic(path, content, inputs=inputs, flag=f"--{key}")
    elif jobs:
        written = write_set([(p, c) for _, p, c in jobs], inputs=inputs, flag="output")
        for (key, _, _), path in zip(jobs, written):
            out[key] = path
    return out


__all__ = ["csv_text", "figure", "parquet_writer", "png_writer", "unit_of", "write_outputs"]
