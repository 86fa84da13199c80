"""The picture of a sweep: sink, spin and cone against the last varied key.

One curve per combination of the other keys. Filled markers in the curve's colour: stable (or
stability not computed); hollow red markers on a dotted line: unstable, a steady state that a
release does not keep, so that it cannot be read as one; circles the low-alpha branch, squares
the stalled one. A curve is never drawn across a jump to another branch or across a failed point
(red cross on the axis). A legend says what each marker is.
"""
from __future__ import annotations

import textwrap
import warnings

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.transforms import blended_transform_factory

from samara_mj.core import units
from samara_mj.core.config import axis_label

from .run import SweepResult

#: the descent characteristics plotted: (SI attribute, conversion, axis label)
PLOTTED = (("sink_rate", units.m_s_to_ft_s, "sink rate, ft/s"),
           ("spin_rate", units.rad_s_to_hz, "spin rate, Hz"),
           ("cone_angle", units.rad_to_deg, "cone angle, deg"))
#: the colour of what is not a state a release keeps: unstable points and failed ones
BAD = "red"


def _spans(ok, broken):
    """(start, stop) of the pieces of a curve that do not cross a failed point or a jump
    (broken[k]: no line between points k and k + 1)."""
    start = 0
    for i in range(1, len(ok) + 1):
        if i == len(ok) or not ok[i] or not ok[i - 1] or broken[i - 1]:
            if i - start > 1 and ok[start]:
                yield start, i
            start = i


def _segments(x, y, ok, broken):
    """Pieces of a curve that do not cross a failed point or a jump."""
    for a, b in _spans(ok, broken):
        yield x[a:b], y[a:b]


def _links(x, y, ok, broken, unstable):
    """The pieces of :func:`_segments`, cut where stability changes: (xs, ys, shaky), shaky when
    each link of the piece has an unstable end."""
    for a, b in _spans(ok, broken):
        shaky = unstable[a:b - 1] | unstable[a + 1:b]  # link k joins points a + k, a + k + 1
        start = 0
        for j in range(1, len(shaky) + 1):
            if j == len(shaky) or shaky[j] != shaky[start]:
                yield x[a + start:a + j + 1], y[a + start:a + j + 1], bool(shaky[start])
                start = j


def _marker_legend(stalled, low, unstable, failed) -> list:
    """Legend handles for the kinds of point the figure shows (bool arrays over all points)."""
    grey = "0.35"
    kinds = []
    if (low & ~unstable).any():
        kinds.append(Line2D([], [], ls="", marker="o", color=grey, ms=4.0,
                            label="stable, low-alpha"))
    if (stalled & ~unstable).any():
        kinds.append(Line2D([], [], ls="", marker="s", color=grey, ms=4.0,
                            label="stable, stalled"))
    if unstable.any():  # the shape of the unstable points' branch where they share one
        shape = "s" if not (unstable & low).any() else "o"
        kinds.append(Line2D([], [], ls=":", marker=shape, color=BAD, mfc="none", ms=5.5,
                            mew=1.3, label="unstable (a release does not keep it)"))
    if failed.any():
        kinds.append(Line2D([], [], ls="", marker="x", color=BAD, ms=7, mew=2,
                            label="no stable steady state found"))
    return kinds


def _broken(result: SweepResult, curves: int) -> np.ndarray:
    """(curves, n - 1) bool: the links of each curve that a jump breaks."""
    n = result.shape[-1]
    out = np.zeros((curves, max(0, n - 1)), dtype=bool)
    for pt in result.points:
        if not pt.jump or pt.neighbour is None:
            continue
        c, k = divmod(pt.index, n)
        c2, k2 = divmod(pt.neighbour, n)
        if c == c2 and abs(k - k2) == 1:
            out[c, min(k, k2)] = True
    return out


def figure(result: SweepResult, *, title: str | None = None):
    """A matplotlib Figure of the sweep (no pyplot: no global state, any thread)."""

    x = np.asarray(result.values[-1], dtype=float)
    curves = int(np.prod(result.shape[:-1], dtype=np.int64)) if len(result.shape) > 1 else 1
    # every grid point, by its index: a stopped sweep's points not solved are drawn as nothing
    # (neither a point nor a failure), and no curve crosses them
    solved = np.zeros(curves * x.size, dtype=bool)
    stalled, unstable, ok = solved.copy(), solved.copy(), solved.copy()
    for pt in result.points:
        solved[pt.index] = True
        stalled[pt.index] = pt.result.branch == "stalled"
        unstable[pt.index] = pt.result.stable is False
        ok[pt.index] = pt.result.converged
    solved, stalled, unstable, ok = (a.reshape(curves, -1) for a in (solved, stalled, unstable,
                                                                     ok))
    broken = _broken(result, curves)
    fig = Figure(figsize=(7.5, 8.8))
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    cmap = colormaps["viridis"]
    outer = list(np.ndindex(*result.shape[:-1])) if len(result.shape) > 1 else [()]
    for ax, (attr, conv, label) in zip(axes, PLOTTED):
        y = conv(result.grid(attr)).reshape(curves, -1)
        for c, idx in enumerate(outer):
            colour = "C0" if curves == 1 else cmap(c / max(1, curves - 1))
            name = ", ".join(f"{axis_label(k)} {result.values[d][i]:g}" for d, (k, i) in
                             enumerate(zip(result.keys[:-1], idx))) or None
            first = True
            for xs, ys, shaky in _links(x, y[c], ok[c], broken[c], unstable[c]):
                # a link to an unstable point is dotted: that part of the branch is not flown
                ax.plot(xs, ys, ":" if shaky else "-", color=colour, lw=1.0 if shaky else 1.5,
                        label=name if (first and curves <= 8 and not shaky) else None)
                first = first and shaky
            for sel, marker, bad_point in ((~stalled[c] & ~unstable[c], "o", False),
                                           (stalled[c] & ~unstable[c], "s", False),
                                           (~stalled[c] & unstable[c], "o", True),
                                           (stalled[c] & unstable[c], "s", True)):
                sel = sel & ok[c]
                if sel.any():
                    if bad_point:
                        ax.plot(x[sel], y[c][sel], marker, color=BAD, ms=5.5, mew=1.3,
                                mfc="none", zorder=3)
                    else:
                        ax.plot(x[sel], y[c][sel], marker, color=colour, ms=4.0, mfc=colour)
            bad = solved[c] & ~ok[c]
            if bad.any():
                tr = blended_transform_factory(ax.transData, ax.transAxes)
                ax.plot(x[bad], np.full(bad.sum(), 0.04), "x", color=BAD, ms=7, mew=2,
                        transform=tr, clip_on=False)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    kinds = _marker_legend(stalled & ok, ~stalled & ok, unstable & ok, solved & ~ok)
    if kinds:  # what the markers are, on the last axes (the first holds the curves' names)
        axes[-1].legend(handles=kinds, fontsize=7, loc="best", framealpha=0.8)
    if 1 < curves <= 8:
        axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    elif curves > 8:

        vals = result.values[-2]
        sm = ScalarMappable(norm=Normalize(vmin=min(vals), vmax=max(vals)), cmap=cmap)
        fig.colorbar(sm, ax=list(axes), label=axis_label(result.keys[-2]), fraction=0.04,
                     pad=0.02)
    axes[-1].set_xlabel(axis_label(result.keys[-1]))
    note = ("circles: low-alpha branch, squares: stalled; hollow red: unstable"
            + ("" if result.stability == "all" else
               f" (stability computed at {'no point' if result.stability == 'none' else 'cold starts and jumps'})")
            + (f"; red x: not converged ({result.n_failed} of {result.n_points})"
               if result.n_failed else "")
            + (f"\na partial sweep, stopped ({result.stopped}): the points not solved are left "
               "out" if result.stopped else ""))
    head = textwrap.fill(title or result.title, 90)
    fig.suptitle(f"{head}\n{result.method} method; {note}", fontsize=8.5)
    with warnings.catch_warnings():  # the colorbar's axes: tight_layout lays out the rest and
        warnings.simplefilter("ignore", UserWarning)  # would say so on stderr
        fig.tight_layout(rect=(0, 0, 0.82 if 1 < curves <= 8 else 1,
                               0.935 if result.stopped else 0.95))
    return fig


def plot_png(result: SweepResult, path, *, title: str | None = None) -> None:
    """Write the sweep's figure to `path` as PNG."""
    figure(result, title=title).savefig(path, format="png", dpi=110)


__all__ = ["PLOTTED", "figure", "plot_png"]
