"""The pictures of a dispersion study (PNG; matplotlib without pyplot, so no global state).

* histograms: sink, spin, cone, time and altitude to lunar rotation, scan pitch, over the samples
  that reached it;
* sink-spin: each sample's steady sink against its spin, coloured by its cone;
* altitude: the fraction of samples in lunar rotation against the altitude lost, with the budget;
* footprints: the ground scan of up to twelve samples (the boresight along the centerbody axis):
  the scan circle when lunar rotation begins and halfway down, and the drift of its centre to the
  ground, each from the point below the vehicle when lunar rotation began.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from samara_mj.core import units

from .plan import nominal_value
from .run import DispersionResult
from .summary import Summary, user_column

PICTURES = ("histograms", "sink-spin", "altitude", "footprints")
_LABELS = {
    "sink_rate": "sink rate, ft/s", "spin_rate": "spin rate, Hz", "cone_angle": "cone angle, deg",
    "time_to_steady": "time to lunar rotation, s",
    "altitude_lost": "altitude lost to lunar rotation, ft",
    "scan_pitch": "scan pitch (spiral spacing), ft", "drift_speed": "drift speed, ft/s",
    "max_tension": "largest cord tension, lbf",
}


def _title(result: DispersionResult, summary: Summary, what: str) -> str:
    s = result.study
    return (f"{s.params.name}: {what} ({summary.n} samples, {summary.reached:.0%} in lunar "
            f"rotation; seed {s.seed}, {s.sampling}, release {s.release})")


def figure(result: DispersionResult, summary: Summary, kind: str) -> Figure:
    """The matplotlib Figure of one picture (PICTURES)."""
    if kind not in PICTURES:
        raise ValueError(f"kind: expected one of {PICTURES}, got {kind!r}")
    fig = Figure(figsize=(11, 6.5) if kind == "histograms" else (8, 6.5))
    FigureCanvasAgg(fig)
    if kind == "histograms":
        names = ("sink_rate", "spin_rate", "cone_angle", "time_to_steady", "altitude_lost",
                 "scan_pitch")
        for k, name in enumerate(names):
            ax = fig.add_subplot(2, 3, k + 1)
            x = user_column(result, name)
            x = x[np.isfinite(x)]
            if x.size:
                ax.hist(x, bins=max(5, min(40, int(math.sqrt(x.size)) + 1)), color="#4c72b0",
                        edgecolor="white")
                ax.axvline(float(np.median(x)), color="k", lw=1, ls="--", label="median")
            else:
                ax.text(0.5, 0.5, "no sample has it", ha="center", va="center",
                        transform=ax.transAxes)
            ax.set_xlabel(_LABELS[name])
            ax.set_ylabel("samples")
        fig.suptitle(_title(result, summary, "spread of the outputs"), fontsize=10)
    elif kind == "sink-spin":
        ax = fig.add_subplot(1, 1, 1)
        sink = user_column(result, "sink_rate")
        spin = user_column(result, "spin_rate")
        cone = user_column(result, "cone_angle")
        ok = np.isfinite(sink) & np.isfinite(spin)
        if ok.any():
            sc = ax.scatter(spin[ok], sink[ok], c=cone[ok], cmap="viridis", s=14)
            fig.colorbar(sc, ax=ax, label="cone angle, deg")
        else:
            ax.text(0.5, 0.5, "no sample reached lunar rotation", ha="center", va="center",
                    transform=ax.transAxes)
        ax.set_xlabel("spin rate, Hz")
        ax.set_ylabel("sink rate, ft/s")
        missed = ", ".join(f"{n} {why}" for why, n in summary.reasons.items()) or "none"
        ax.set_title(f"not in lunar rotation: {missed}", fontsize=9)
        fig.suptitle(_title(result, summary, "steady sink against spin"), fontsize=10)
    elif kind == "altitude":
        ax = fig.add_subplot(1, 1, 1)
        alt = user_column(result, "altitude_lost")
        reached = np.array([r.reached for r in result.results])
        x = np.sort(alt[reached & np.isfinite(alt)])
        n = len(result.results)
        if x.size:
            ax.step(np.concatenate(([0.0], x)), np.arange(x.size + 1) / n, where="post",
                    color="#4c72b0", label="in lunar rotation")
        if result.study.budget is not None:
            b = units.m_to_ft(result.study.budget)
            ax.axvline(b, color="#c44e52", ls="--",
                       label=f"budget {b:.0f} ft: {summary.within_budget:.0%} within")
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("altitude lost from release to lunar rotation, ft")
        ax.set_ylabel("fraction of samples in lunar rotation")
        if x.size or result.study.budget is not None:
            ax.legend(loc="lower right")
        else:
            ax.text(0.5, 0.5, "no sample reached lunar rotation", ha="center", va="center",
                    transform=ax.transAxes)
        ax.grid(alpha=0.3)
        fig.suptitle(_title(result, summary, "altitude to lunar rotation"), fontsize=10)
    else:
        _footprints(fig, result, summary)
    return fig


def _footprints(fig: Figure, result: DispersionResult, summary: Summary) -> None:
    ax = fig.add_subplot(1, 1, 1)
    shown = [r for r in result.results if r.reached and r.drift is not None][:12]
    p = result.study.params
    colours = [f"C{k % 10}" for k in range(len(shown))]
    ring = np.linspace(0.0, 2.0 * math.pi, 181)
    for r, colour in zip(shown, colours):
        altitude = units.ft_to_m(r.values.get("release.altitude_ft",
                                               nominal_value(p, "release.altitude_ft")))
        h0 = max(altitude - (r.altitude_lost or 0.0), 0.0)
        fall = h0 / r.sink_rate  # s from lunar rotation to the ground
        for frac, style in ((0.0, "-"), (0.5, ":")):
            t = frac * fall
            cx, cy = r.drift[0] * t, r.drift[1] * t
            radius = (h0 - r.sink_rate * t) * math.tan(r.cone_angle)
            ax.plot(units.m_to_ft(cx + radius * np.cos(ring)),
                    units.m_to_ft(cy + radius * np.sin(ring)), style, color=colour, lw=0.9,
                    label=f"sample {r.index}" if frac == 0.0 else None)
        ax.plot(units.m_to_ft(np.array([0.0, r.drift[0] * fall])),
                units.m_to_ft(np.array([0.0, r.drift[1] * fall])), "-", color=colour, lw=2.0)
    if not shown:
        ax.text(0.5, 0.5, "no sample reached lunar rotation", ha="center", va="center",
                transform=ax.transAxes)
    else:
        ax.legend(fontsize=7, loc="upper right", ncol=2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("ground x, ft (from the point below the vehicle at lunar rotation)")
    ax.set_ylabel("ground y, ft")
    ax.grid(alpha=0.3)
    ax.set_title("scan circle at lunar rotation (solid) and halfway down (dotted); thick: the "
                 "drift to the ground", fontsize=8)
    fig.suptitle(_title(result, summary, "ground scan"), fontsize=10)


def save(result: DispersionResult, summary: Summary, kind: str, path) -> None:
    """Write one picture as PNG to path."""
    figure(result, summary, kind).savefig(path, format="png", dpi=100)


__all__ = ["PICTURES", "figure", "save"]
