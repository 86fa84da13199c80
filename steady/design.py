"""Design mode: the wing (span, tip mass, tip-mass c.g.) that gives a wanted steady descent.

Given a centerbody, a chord and the descent wanted (sink ft/s, spin Hz, cone deg), find
``wing.span_in``, ``wing.tip_mass_lbm`` and ``wing.tip_cg_pct_chord``. Two independent ways:

:func:`design` (direct). Newton on the three targets over the steady solver: the unknowns are
scaled (span / 2 in, ln of the tip mass, c.g. / 10 % chord), the misses are relative (sink and
spin to their targets, the cone to max(target, 5 deg)), the Jacobian is a forward difference of
three steady solves, each warm-started from the nearest solution already found, and bounds keep
the wing physical (:data:`DEFAULT_BOUNDS`). The iteration is SciPy's bounded trust-region
Gauss-Newton (``least_squares``, method "trf"): on a square system with a root it is Newton's
method with a step limit, and where the targets cannot be met it stops at the least-squares
minimum of the scaled miss inside the bounds, the nearest achievable descent, with the bounds
that stopped it. The initial guesses come from a coarse matrix of solutions over the three
parameters (the paper's way, coarsely): the best few matrix points in turn.

:func:`design_by_matrix` (the paper's way). A matrix of solutions over the three parameters, the
descent interpolated between them (``RegularGridInterpolator``) and the interpolant's root found;
then a finer matrix around that root, interpolated again (cubic). The wing found is solved once
more to report what it really achieves.

Both check the wing they return with a cold steady solve (what ``samara steady`` does): a design
counts as converged only if that solve meets the targets, since the steady state has more than one
branch and a wing met on one branch by continuation could settle on another.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np
from scipy import optimize
from scipy.interpolate import RegularGridInterpolator

#: the three wing keys the design finds, in this order
VARIABLES = ("wing.span_in", "wing.tip_mass_lbm", "wing.tip_cg_pct_chord")
#: bounds that keep the wing physical (config units)
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "wing.span_in": (2.0, 40.0),
    "wing.tip_mass_lbm": (0.005, 2.0),
    "wing.tip_cg_pct_chord": (0.0, 100.0),
}
#: the Newton stops when every scaled miss is below this (1e-6: far inside the tolerances below)
MISS_TOL = 1e-6
#: a design is accepted when the cold check meets the targets within these
SINK_SPIN_RTOL = 0.005
CONE_ATOL_DEG = 0.2
#: the cone miss is scaled by max(target, this), deg
CONE_SCALE_MIN_DEG = 5.0
#: scaled miss returned for a wing where no lunar rotation was found
FAILED_MISS = 1e3
#: the coarse matrix behind the Newton's initial guesses: points along span, tip mass, c.g.
COARSE = (4, 3, 4)
#: the matrices of design_by_matrix: first level, and each finer level around the estimate
MATRIX = (6, 5, 6)
MATRIX_FINE = (3, 3, 3)
#: tip mass of the matrices, as fractions of the centerbody mass (Table 1: 1-5 %)
MASS_FRACTIONS = (0.008, 0.06)
#: tip-mass c.g. of the matrices, % chord
CG_RANGE = (10.0, 40.0)
#: thrust coefficients T / (rho/2 V^2 pi R^2) bounding the matrix spans (Table-1 solutions 0.1-0.4)
THRUST_COEFFICIENTS = (0.6, 0.08)
SPAN_UNIT, CG_UNIT = 2.0, 10.0  # scaling of the unknowns
#: chunk size of the local (warm-started) matrices of design_by_matrix
LOCAL_CHUNK_POINTS = 32


@dataclass(frozen=True)
class DesignResult:
    """Outcome of :func:`design` or :func:`design_by_matrix` (config / paper units).

    converged : the targets met (and checked with a cold solve of the wing). status :
    "converged", "unreachable" (the nearest achievable descent is given), "other_branch" (met by
    continuation, but a cold solve of the wing finds another steady state), "inaccurate" (matrix
    design not within the tolerances), or "failed". message : one line.
    span_in, tip_mass_lbm, tip_cg_pct_chord : the wing (for "unreachable": the nearest one).
    sink_rate_ft_s, spin_rate_hz, cone_angle_deg : what that wing achieves (cold steady solve).
    iterations : Newton iterations (Jacobians) or matrix levels; steady_solves : steady solves in
    all; wall_s : wall time. targets : the three targets; miss : the scaled misses; active_bounds :
    the bounds that stopped an unreachable design ("wing.span_in upper bound 40"); branch : of
    the steady state; approach : "newton" or "matrix"; steady : steady_dict of the check solve;
    alternatives : other wings found that also give the targets (the steady state has two
    branches, and each may have a design); the one returned has the smallest span.
    """

    converged: bool
    status: str
    message: str
    span_in: float | None
    tip_mass_lbm: float | None
    tip_cg_pct_chord: float | None
    sink_rate_ft_s: float | None
    spin_rate_hz: float | None
    cone_angle_deg: float | None
    iterations: int
    steady_solves: int
    wall_s: float
    name: str = ""
    method: str = "paper"
    approach: str = "newton"
    targets: dict = field(default_factory=dict)
    miss: tuple = ()
    active_bounds: tuple[str, ...] = ()
    branch: str | None = None
    steady: dict | None = field(default=None, repr=False)
    alternatives: tuple[dict, ...] = ()

    @property
    def wing(self) -> dict[str, float]:
        """The wing as configuration keys (for load_params overrides)."""
        return dict(zip(VARIABLES, (self.span_in, self.tip_mass_lbm, self.tip_cg_pct_chord)))

    @property
    def overrides(self) -> list[str]:
        """``--set`` items of the wing."""
        return [f"{k}={v!r}" for k, v in self.wing.items() if v is not None]

    def to_dict(self) -> dict[str, Any]:
        d = {
            "converged": self.converged, "status": self.status, "message": self.message,
            "name": self.name, "method": self.method, "approach": self.approach,
            "span_in": self.span_in, "tip_mass_lbm": self.tip_mass_lbm,
            "tip_cg_pct_chord": self.tip_cg_pct_chord, "sink_rate_ft_s": self.sink_rate_ft_s,
            "spin_rate_hz": self.spin_rate_hz, "cone_angle_deg": self.cone_angle_deg,
            "targets": dict(self.targets), "miss": list(self.miss),
            "active_bounds": list(self.active_bounds), "branch": self.branch,
            "iterations": self.iterations, "steady_solves": self.steady_solves,
            "wall_s": self.wall_s, "alternatives": [dict(a) for a in self.alternatives],
        }
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in d.items()}


# --- helpers ----------------------------------------------------------------------------------
def _bounds(bounds) -> dict[str, tuple[float, float]]:
    """Bounds as {key: (lo, hi)} from None, a mapping, or three (lo, hi) pairs."""
    out = dict(DEFAULT_BOUNDS)
    if bounds is None:
        return out
    if isinstance(bounds, Mapping):
        for k, v in bounds.items():
            if k not in out:
                raise ValueError(f"bounds: unknown key {k!r} (expected one of {', '.join(VARIABLES)})")
            out[k] = v
    else:
        pairs = list(bounds)
        if len(pairs) != 3:
            raise ValueError("bounds: expected three (lo, hi) pairs (span, tip mass, c.g.)")
        out = dict(zip(VARIABLES, pairs))
    for k, (lo, hi) in list(out.items()):
        lo, hi = float(lo), float(hi)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"bounds {k}: expected finite lo < hi, got ({lo}, {hi})")
        if k != "wing.tip_cg_pct_chord" and lo <= 0.0:
            raise ValueError(f"bounds {k}: must be positive, got lower bound {lo}")
        if k == "wing.tip_cg_pct_chord" and (lo < 0.0 or hi > 100.0):
            raise ValueError(f"bounds {k}: must lie within [0, 100] % chord")
        out[k] = (lo, hi)
    return out


def _to_z(x) -> np.ndarray:
    return np.array([x[0] / SPAN_UNIT, math.log(x[1]), x[2] / CG_UNIT])


def _to_x(z) -> np.ndarray:
    return np.array([z[0] * SPAN_UNIT, math.exp(z[1]), z[2] * CG_UNIT])


def _check_targets(sink_ft_s, spin_hz, cone_deg) -> dict[str, float]:
    t = {"sink_rate_ft_s": sink_ft_s, "spin_rate_hz": spin_hz, "cone_angle_deg": cone_deg}
    for k, v in t.items():
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"target {k}: expected a number, got {v!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"target {k}: must be finite, got {v}")
        t[k] = v
    if not t["sink_rate_ft_s"] > 0.0:
        raise ValueError(f"target sink rate: must be > 0 ft/s, got {t['sink_rate_ft_s']}")
    if not t["spin_rate_hz"] > 0.0:
        raise ValueError(f"target spin rate: must be > 0 Hz, got {t['spin_rate_hz']}")
    if not 0.0 < t["cone_angle_deg"] < 90.0:
        raise ValueError(f"target cone angle: must be within (0, 90) deg, got {t['cone_angle_deg']}")
    return t


def _scaled_miss(d: Mapping, t: Mapping) -> np.ndarray:
    """Scaled misses of a steady dict against the targets (FAILED_MISS where not converged)."""
    if not d.get("converged"):
        return np.full(3, FAILED_MISS)
    return np.array([
        (d["sink_rate_ft_s"] - t["sink_rate_ft_s"]) / t["sink_rate_ft_s"],
        (d["spin_rate_hz"] - t["spin_rate_hz"]) / t["spin_rate_hz"],
        (d["cone_angle_deg"] - t["cone_angle_deg"]) / max(abs(t["cone_angle_deg"]),
                                                           CONE_SCALE_MIN_DEG),
    ])


def meets(d: Mapping, t: Mapping, *, rtol: float = SINK_SPIN_RTOL,
          cone_atol: float = CONE_ATOL_DEG) -> bool:
    """Whether a steady dict meets the targets within rtol (sink, spin) and cone_atol (deg)."""
    if not d.get("converged"):
        return False
    return (abs(d["sink_rate_ft_s"] - t["sink_rate_ft_s"]) <= rtol * t["sink_rate_ft_s"]
            and abs(d["spin_rate_hz"] - t["spin_rate_hz"]) <= rtol * t["spin_rate_hz"]
            and abs(d["cone_angle_deg"] - t["cone_angle_deg"]) <= cone_atol)


class _Evaluator:
    """Steady solves of wings (x = span_in, tip_mass_lbm, cg %), each warm-started from the
    nearest (in scaled coordinates) solution found so far; counts the solves."""

    def __init__(self, source, overrides: Sequence[str], targets, method: str):
        from samara_mj.config import load_params

        self.load = load_params
        self.source, self.overrides = source, list(overrides or ())
        self.targets, self.method = targets, method
        self.solved: list[tuple[np.ndarray, Any]] = []  # (z, converged SteadyResult or its q)
        self.solves = 0

    def params(self, x):
        items = [f"{k}={float(v)!r}" for k, v in zip(VARIABLES, x)]
        return self.load(self.source, self.overrides + items)

    def nearest(self, z):
        if not self.solved:
            return None
        d = [float(np.sum((zz - z) ** 2)) for zz, _ in self.solved]
        return self.solved[int(np.argmin(d))][1]

    def add(self, z, result) -> None:
        if result.converged:
            self.solved.append((np.array(z, dtype=float), result))

    def add_q(self, z, q) -> None:
        """A converged state q (11,) found elsewhere (a matrix point), to warm-start from."""
        self.solved.append((np.array(z, dtype=float), np.array(q, dtype=float)))

    def solve(self, x, *, start="nearest"):
        """(steady dict, SteadyResult) of wing x; start: "nearest", None (cold) or a result."""
        from samara_mj.report import steady_dict
        from samara_mj.steady import steady_state

        z = _to_z(x)
        s = self.nearest(z) if isinstance(start, str) else start
        r = steady_state(self.params(x), method=self.method, start=s)
        self.solves += 1
        self.add(z, r)
        return steady_dict(r), r


def _matrix_ranges(p, t, bounds) -> dict[str, tuple[float, float]]:
    """Ranges of the matrices: spans from an actuator disc at the target sink with thrust
    coefficients THRUST_COEFFICIENTS, tip mass MASS_FRACTIONS of the centerbody, c.g. CG_RANGE;
    all clipped to the bounds."""
    from samara_mj import units

    v = units.ft_s_to_m_s(t["sink_rate_ft_s"])
    spans = []
    for ct in THRUST_COEFFICIENTS:
        radius = math.sqrt(2.0 * p.weight / (p.air_density * math.pi * ct * v * v))
        spans.append(units.m_to_in(radius - p.root_y))
    m1 = units.kg_to_lbm(p.body_mass)
    wanted = {
        "wing.span_in": (spans[0], spans[1]),
        "wing.tip_mass_lbm": (MASS_FRACTIONS[0] * m1, MASS_FRACTIONS[1] * m1),
        "wing.tip_cg_pct_chord": CG_RANGE,
    }
    out = {}
    for k, (a, b) in wanted.items():
        lo, hi = bounds[k]
        a, b = min(max(a, lo), hi), min(max(b, lo), hi)
        if b - a < 0.05 * (hi - lo) and k != "wing.tip_cg_pct_chord":
            # the estimate lies outside the bounds: the end of the bounds it points to
            a, b = (max(lo, hi / 2.0), hi) if a >= hi else (lo, min(hi, 2.0 * lo))
        elif b - a < 0.05 * (hi - lo):
            a, b = lo, hi
        out[k] = (a, b)
    return out


def _axis(key, lo, hi, n) -> np.ndarray:
    if n == 1:
        return np.array([math.sqrt(lo * hi) if key != "wing.tip_cg_pct_chord" else 0.5 * (lo + hi)])
    if key == "wing.tip_cg_pct_chord":
        return np.linspace(lo, hi, n)
    return np.geomspace(lo, hi, n)


def _matrix(source, overrides, axes, method, *, workers, progress, start=None):
    """SweepResult over the three wing keys (c.g. the fast key, chains from the middle c.g.).

    start : a state to start every chain from (default cold); with one, the chunks are smaller
    (their starts are warm, so cheap), which spreads a small matrix over the workers.
    """
    from .sweep import CHUNK_POINTS, sweep

    vary = [(k, tuple(float(x) for x in a)) for k, a in zip(VARIABLES, axes)]
    mid = float(axes[2][len(axes[2]) // 2])
    return sweep(source, overrides, vary, method=method, workers=workers, progress=progress,
                 start_value=mid, title="design matrix", start=start,
                 chunk_points=CHUNK_POINTS if start is None else LOCAL_CHUNK_POINTS)


def _miss_rows(res, t) -> np.ndarray:
    return np.array([_scaled_miss(pt, t) for pt in res.points])


def _base_params(source, overrides):
    """Params of the configuration with a placeholder wing (for the centerbody and the air)."""
    from samara_mj.config import load_config, load_params

    cfg = load_config(source, overrides, require_wing=False)
    wing = cfg["wing"]
    fill = [f"{k}={v}" for k, v in zip(VARIABLES, (10.0, 0.1, 25.0))
            if k.partition(".")[2] not in wing]
    return load_params(source, list(overrides or ()) + fill)


def _active(z, lo, hi, mask=None) -> tuple[str, ...]:
    out = []
    for i, k in enumerate(VARIABLES):
        at_lo = mask[i] < 0 if mask is not None else False
        at_hi = mask[i] > 0 if mask is not None else False
        at_lo = at_lo or abs(z[i] - lo[i]) <= 1e-7 * max(1.0, abs(lo[i]))
        at_hi = at_hi or abs(z[i] - hi[i]) <= 1e-7 * max(1.0, abs(hi[i]))
        bx = _to_x(lo if at_lo else hi)
        if at_lo or at_hi:
            out.append(f"{k} {'lower' if at_lo else 'upper'} bound {bx[i]:.6g}")
    return tuple(out)


def _finish(ev: _Evaluator, x, t, *, name, method, approach, iterations, t0, status=None,
            message=None, active=(), reference=None) -> DesignResult:
    """Check wing x with a cold steady solve and build the result."""
    d, r = ev.solve(x, start=None)
    used = d
    if not meets(d, t) and reference is not None and meets(reference, t):
        st, msg = "other_branch", (
            "the targets are met on the " + str(reference.get("branch")) + " branch by "
            "continuation, but a cold steady solve of this wing finds another steady state "
            f"(sink {_fmt(d.get('sink_rate_ft_s'))} ft/s, spin {_fmt(d.get('spin_rate_hz'))} Hz, "
            f"cone {_fmt(d.get('cone_angle_deg'))} deg): a drop may settle on either")
        used = reference
    elif status is None:
        if meets(d, t):
            st, msg = "converged", "targets met; checked by a cold steady solve of the wing"
        elif approach == "matrix" and d.get("converged") and meets(d, t, rtol=0.02, cone_atol=1.0):
            st, msg = "inaccurate", ("the interpolated wing misses the targets by more than "
                                     f"{SINK_SPIN_RTOL:.1%} / {CONE_ATOL_DEG} deg (within 2 % / 1 deg)")
        else:
            st, msg = "failed", ("the wing found does not give the targets in a cold steady solve"
                                 + ("" if d.get("converged") else f" ({d.get('status')}: "
                                    f"{d.get('message')})"))
    else:
        st, msg = status, message
        if reference is not None and reference.get("converged"):
            used = reference  # the state the iteration reached (by continuation)
            same = d.get("converged") and all(
                abs(d[k] - reference[k]) <= 1e-6 * max(1.0, abs(reference[k])) for k in
                ("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg"))
            msg += ("; a cold steady solve of this wing finds the same state" if same else
                    "; reached by continuation: a cold steady solve of this wing finds "
                    + (f"another state (sink {_fmt(d.get('sink_rate_ft_s'))} ft/s)"
                       if d.get("converged") else "no steady state"))
    miss = tuple(float(m) for m in _scaled_miss(used, t))
    return DesignResult(
        converged=st == "converged", status=st, message=msg,
        span_in=float(x[0]), tip_mass_lbm=float(x[1]), tip_cg_pct_chord=float(x[2]),
        sink_rate_ft_s=used.get("sink_rate_ft_s"), spin_rate_hz=used.get("spin_rate_hz"),
        cone_angle_deg=used.get("cone_angle_deg"), iterations=int(iterations),
        steady_solves=ev.solves, wall_s=time.perf_counter() - t0, name=name, method=method,
        approach=approach, targets=dict(t), miss=miss, active_bounds=tuple(active),
        branch=used.get("branch"), steady=used)


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.4g}"


# --- direct design ----------------------------------------------------------------------------
def design(source, overrides: Sequence[str] = (), *, sink_ft_s: float, spin_hz: float,
           cone_deg: float, method: str = "paper", start=None, bounds=None, workers: int = 1,
           progress=False, max_starts: int = 4) -> DesignResult:
    """The wing (span, tip mass, tip c.g.) whose steady descent has the targets (direct Newton).

    source, overrides : the configuration (its wing keys, if any, are ignored: the design finds
    them). sink_ft_s, spin_hz, cone_deg : targets. method : steady solver ("paper", "mujoco").
    start : an initial guess (span_in, tip_mass_lbm, tip_cg_pct_chord) or a mapping of those
    keys; default: the best points of a coarse matrix of solutions (:data:`COARSE`).
    bounds : {key: (lo, hi)} or three pairs (default :data:`DEFAULT_BOUNDS`). workers : for the
    coarse matrix (1: this process). max_starts : matrix points tried (the best point of each
    branch of solutions first). Where more than one wing gives the targets, the one with the
    smallest span is returned and the others are listed in ``alternatives``.

    Returns a DesignResult; unreachable targets give converged False, status "unreachable", the
    nearest achievable descent and the bounds that stopped it. Raises ConfigError / ValueError
    on bad input.
    """
    t0 = time.perf_counter()
    t = _check_targets(sink_ft_s, spin_hz, cone_deg)
    b = _bounds(bounds)
    base = _base_params(source, overrides)
    ev = _Evaluator(source, overrides, t, method)
    lo = _to_z([b[k][0] for k in VARIABLES])
    hi = _to_z([b[k][1] for k in VARIABLES])

    starts: list[tuple[np.ndarray, Any]] = []
    extra_solves = 0
    if start is not None:
        x0 = [start[k] for k in VARIABLES] if isinstance(start, Mapping) else list(start)
        if len(x0) != 3:
            raise ValueError("start: expected (span_in, tip_mass_lbm, tip_cg_pct_chord)")
        starts.append((np.clip(_to_z([float(v) for v in x0]), lo, hi), None))
    else:
        ranges = _matrix_ranges(base, t, b)
        axes = [_axis(k, *ranges[k], n) for k, n in zip(VARIABLES, COARSE)]
        res = _matrix(source, overrides, axes, method, workers=workers, progress=progress)
        extra_solves = res.n_points
        miss = _miss_rows(res, t)
        for i in _candidates(res, miss, max(1, max_starts)):
            x = [res.points[i][k] for k in VARIABLES]
            starts.append((_to_z(x), res.q[i]))
        if not starts:
            return DesignResult(False, "failed", "no point of the coarse matrix of solutions "
                                "converged; give a start", None, None, None, None, None, None, 0,
                                extra_solves, time.perf_counter() - t0, name=base.name,
                                method=method, targets=t)

    best = None  # the run with the smallest miss
    other = None  # a run that met the targets by continuation but not in the cold check
    found: list[DesignResult] = []
    iterations = 0
    name = base.name
    for z0, q0 in starts:
        z0 = np.clip(z0, lo + 1e-12 * np.abs(lo), hi - 1e-12 * np.abs(hi))
        ev.solved = []  # warm starts from this run's own solutions only (one branch)
        run = _newton(ev, z0, q0, t, lo, hi)
        iterations += run["iterations"]
        if np.max(np.abs(run["miss"])) <= MISS_TOL:
            res_ = _finish(ev, _to_x(run["z"]), t, name=name, method=method, approach="newton",
                           iterations=iterations, t0=t0, reference=run["dict"])
            if res_.converged:
                found.append(res_)
            else:
                other = other or res_
            continue
        if best is None or run["cost"] < best["cost"]:
            best = run
    ev.solves += extra_solves
    if found:
        return _pick(found, iterations=iterations, solves=ev.solves, t0=t0)
    if other is not None:
        return replace(other, steady_solves=ev.solves, iterations=iterations,
                       wall_s=time.perf_counter() - t0)
    x = _to_x(best["z"])
    if not best["dict"].get("converged"):
        return _finish(ev, x, t, name=name, method=method, approach="newton",
                       iterations=iterations, t0=t0, status="failed",
                       message="no lunar rotation found along the way to the targets")
    active = _active(best["z"], lo, hi, best["active_mask"])
    d = best["dict"]
    z = best["z"].copy()
    for i in range(3):  # a bound that stopped it, exactly
        for bound in (lo[i], hi[i]):
            if abs(z[i] - bound) <= 1e-7 * max(1.0, abs(bound)):
                z[i] = bound
    x = _to_x(z)
    if active:
        stopped = "stopped by " + "; ".join(active)
    elif best["failed_near"] is not None:
        f = best["failed_near"]
        stopped = ("no bound active: stopped by the edge of the region with a lunar rotation (none "
                   f"found at span {f[0]:.4g} in, tip mass {f[1]:.4g} lbm, c.g. {f[2]:.4g} %)")
    else:
        stopped = "no bound active: a local minimum of the miss inside the bounds"
    msg = (f"targets unreachable; nearest achievable descent: sink {_fmt(d['sink_rate_ft_s'])} "
           f"ft/s, spin {_fmt(d['spin_rate_hz'])} Hz, cone {_fmt(d['cone_angle_deg'])} deg at "
           f"span {x[0]:.4g} in, tip mass {x[1]:.4g} lbm, c.g. {x[2]:.4g} % chord; {stopped}")
    return _finish(ev, x, t, name=name, method=method, approach="newton",
                   iterations=iterations, t0=t0, status="unreachable", message=msg,
                   active=active, reference=d)


def _pick(found: Sequence[DesignResult], *, iterations: int, solves: int, t0: float) -> DesignResult:
    """The design with the smallest span; the other distinct ones become its alternatives."""
    order = sorted(found, key=lambda r: r.span_in)
    distinct: list[DesignResult] = []
    for r in order:
        if all(max(abs(r.span_in / o.span_in - 1), abs(r.tip_mass_lbm / o.tip_mass_lbm - 1),
                   abs(r.tip_cg_pct_chord - o.tip_cg_pct_chord) / 100) > 1e-4 for o in distinct):
            distinct.append(r)
    alts = tuple({k: getattr(r, k) for k in ("span_in", "tip_mass_lbm", "tip_cg_pct_chord",
                                             "sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg",
                                             "branch")} for r in distinct[1:])
    msg = distinct[0].message + (
        f"; {len(alts)} other wing(s) also give the targets (see alternatives): the smallest span "
        "is returned" if alts else "")
    return replace(distinct[0], alternatives=alts, message=msg, iterations=iterations,
                   steady_solves=solves, wall_s=time.perf_counter() - t0)


def _candidates(res, miss, n: int) -> list[int]:
    """Up to n converged matrix points to start from, best (smallest miss) first, the best of
    each branch of solutions before the second best of any (the targets may be met on either)."""
    order = [int(i) for i in np.argsort(np.sum(miss**2, axis=1), kind="stable")
             if res.points[i]["converged"]]
    firsts, seen = [], set()
    for i in order:
        if res.points[i]["branch"] not in seen:
            seen.add(res.points[i]["branch"])
            firsts.append(i)
    rest = [i for i in order if i not in firsts]
    return (firsts + rest)[:n]


def _newton(ev: _Evaluator, z0, q0, t, lo, hi, *, h: float = 1e-4, max_nfev: int = 30) -> dict:
    """Bounded trust-region Newton (least_squares 'trf') on the scaled misses from z0.

    Every steady solve is warm-started from the nearest solution of this run, and the run stays
    on the branch of solutions of its start: a solve that lands on the other branch (past a
    fold of this one) counts as a failed one, so that the iteration goes around the fold.
    """
    cache: dict[tuple, tuple[np.ndarray, dict]] = {}
    mine: list[tuple[np.ndarray, Any]] = []  # (z, SteadyResult) on this run's branch
    state = {"q": q0, "branch": None}

    def evaluate(z):
        key = tuple(np.round(z, 15))
        if key in cache:
            return cache[key]
        x = _to_x(z)
        if state["q"] is not None:
            start, state["q"] = state["q"], None
        elif mine:
            start = mine[int(np.argmin([float(np.sum((zz - z) ** 2)) for zz, _ in mine]))][1]
        else:
            start = None
        d, r = ev.solve(x, start=start)
        if d.get("converged"):
            if state["branch"] is None:
                state["branch"] = d["branch"]
            if d["branch"] == state["branch"]:
                mine.append((np.array(z, dtype=float), r))
            else:
                d = dict(d, converged=False, status="other_branch")
        m = _scaled_miss(d, t)
        cache[key] = (m, d)
        return m, d

    def fun(z):
        return evaluate(z)[0]

    def jac(z):
        f0, d0 = evaluate(z)
        J = np.zeros((3, 3))
        for j in range(3):
            for sgn in (1.0, -1.0):
                step = sgn * h
                if not (lo[j] <= z[j] + step <= hi[j]):
                    continue
                zz = z.copy()
                zz[j] += step
                fj, dj = evaluate(zz)
                # a failed solve or a jump to another steady state is no derivative
                if not dj.get("converged") or (d0.get("converged") and np.max(np.abs(fj - f0)) > 0.05):
                    continue
                J[:, j] = (fj - f0) / step
                break
        return J

    # in coordinates relative to the start, so that the first trust region is one unit of the
    # scaled unknowns (2 in of span, a factor e of tip mass, 10 % chord), not |z0|
    sol = optimize.least_squares(lambda w: fun(z0 + w), np.zeros(3), jac=lambda w: jac(z0 + w),
                                 bounds=(lo - z0, hi - z0), method="trf", x_scale=1.0,
                                 ftol=1e-14, xtol=1e-12, gtol=1e-14, max_nfev=max_nfev)
    z = z0 + sol.x
    m, d = evaluate(z)
    # the failed evaluation nearest the end point: the edge of the region with a lunar rotation
    failed = [np.array(k) for k, (mm, dd) in cache.items() if not dd.get("converged")]
    near = None
    if failed:
        dist = [float(np.max(np.abs(f - z))) for f in failed]
        if min(dist) <= 0.1:
            near = _to_x(failed[int(np.argmin(dist))])
    return {"z": z, "miss": m, "dict": d, "cost": float(np.sum(m**2)),
            "iterations": int(sol.njev or 0), "active_mask": sol.active_mask, "failed_near": near}


# --- the paper's way --------------------------------------------------------------------------
def design_by_matrix(source, overrides: Sequence[str] = (), *, sink_ft_s: float, spin_hz: float,
                     cone_deg: float, method: str = "paper", bounds=None, levels: int = 8,
                     shape: Sequence[int] = MATRIX, fine_shape: Sequence[int] = MATRIX_FINE,
                     workers: int | None = None, progress=False) -> DesignResult:
    """The wing that gives the targets the paper's way: matrices of solutions and interpolation.

    Level 1: a matrix of steady solutions over span (geometric), tip mass (geometric) and c.g.
    (linear) (:func:`_matrix_ranges`), `shape` points. Its best point (smallest scaled miss) gives
    the branch of solutions the targets lie on; points on the other branch, like failed points,
    are left out of every interpolation. The descent characteristics are interpolated over
    (span, ln tip mass, c.g.) (linear) and the interpolant's root is found (bounded least
    squares); the root, solved, or the best point when that is nearer, is the estimate.
    Levels 2..`levels`: a matrix `fine_shape` around the estimate (one level-1 cell either side,
    then a third of the width at each level where the root fell inside the matrix), every chain of
    it started from the estimate's solution, interpolated (cubic where the matrix is complete,
    else linear), its root solved; until that wing meets the targets (within SINK_SPIN_RTOL and
    CONE_ATOL_DEG). The final wing is checked with a cold steady solve.
    workers : for the matrices (default: the sweep default, local processes).
    """
    t0 = time.perf_counter()
    t = _check_targets(sink_ft_s, spin_hz, cone_deg)
    b = _bounds(bounds)
    base = _base_params(source, overrides)
    ev = _Evaluator(source, overrides, t, method)
    ranges = _matrix_ranges(base, t, b)
    axes = [_axis(k, *ranges[k], n) for k, n in zip(VARIABLES, shape)]
    res = _matrix(source, overrides, axes, method, workers=workers, progress=progress)
    ev.solves += res.n_points
    miss = _miss_rows(res, t)
    ok = np.flatnonzero(res.converged)
    if ok.size == 0:
        return DesignResult(False, "failed", "no point of the matrix of solutions converged", None,
                            None, None, None, None, None, 1, ev.solves, time.perf_counter() - t0,
                            name=base.name, method=method, approach="matrix", targets=t)
    level1 = res
    # half-widths of the first local matrix: one level-1 cell (ratios for span and tip mass)
    half0 = np.array([(axes[0][-1] / axes[0][0]) ** (1 / max(1, len(axes[0]) - 1)),
                      (axes[1][-1] / axes[1][0]) ** (1 / max(1, len(axes[1]) - 1)),
                      (axes[2][-1] - axes[2][0]) / max(1, len(axes[2]) - 1)])
    iterations, fallback, found = 0, None, []
    # the best point of each branch of solutions in turn (the targets may be met on either)
    order = [int(i) for i in np.argsort(np.sum(miss**2, axis=1), kind="stable")
             if level1.points[i]["converged"]]
    firsts = []
    for i in order:
        if all(level1.points[j]["branch"] != level1.points[i]["branch"] for j in firsts):
            firsts.append(i)
    for i_best in firsts:
        ev.solved = []
        x, q, m, branch, level = _refine(ev, source, overrides, method, t, b, level1, axes,
                                         i_best, half0, levels, fine_shape, workers, progress)
        iterations += level
        res_ = _finish(ev, x, t, name=base.name, method=method, approach="matrix",
                       iterations=iterations, t0=t0, reference=_as_dict(m, t, branch))
        if res_.converged:
            found.append(res_)
        else:
            fallback = fallback or res_
    if found:
        return _pick(found, iterations=iterations, solves=ev.solves, t0=t0)
    return replace(fallback, iterations=iterations, steady_solves=ev.solves,
                   wall_s=time.perf_counter() - t0)


def _refine(ev, source, overrides, method, t, b, res, axes, i_best, half, levels, fine_shape,
            workers, progress):
    """Matrix levels 1..levels on one branch from level-1 point i_best; returns the estimate
    (x, q, scaled miss, branch, levels used).

    Each local level is a matrix of fine_shape points centred on the estimate, all chains started
    from the estimate's solution; a quadratic (or, with few points, linear) surface fitted
    through its points on the branch interpolates the descent, and the root of that surface,
    solved, becomes the estimate when nearer the targets (so does a matrix point). The next
    matrix is centred on the estimate, as wide as twice the step just taken in each parameter,
    but no wider than the last and no narrower than a quarter of it.
    """
    branch = res.points[i_best]["branch"]
    est = {"x": np.array([res.points[i_best][k] for k in VARIABLES]), "q": res.q[i_best],
           "m": _scaled_miss(res.points[i_best], t)}

    def consider(x, d, q) -> bool:
        m = _scaled_miss(d, t)
        if d.get("converged") and d.get("branch") == branch and np.sum(m**2) < np.sum(est["m"]**2):
            est.update(x=np.array(x, dtype=float), q=q, m=m)
            return True
        return False

    def close_enough():
        return meets(_as_dict(est["m"], t), t, rtol=SINK_SPIN_RTOL / 10, cone_atol=CONE_ATOL_DEG / 10)

    level = 1
    keep = np.array([pt["converged"] and pt["branch"] == branch for pt in res.points])
    root = _interpolated_root(res, axes, t, keep, cubic=False)
    if root is not None:
        d, r = ev.solve(root, start=est["q"])
        consider(root, d, r.q)
    width = np.array(half, dtype=float)  # (span ratio, tip-mass ratio, c.g. % chord)
    history = [float(np.sum(est["m"] ** 2))]
    while not close_enough() and level < levels:
        if len(history) >= 3 and history[-1] > 0.25 * history[-3]:
            break  # two levels without real progress: this branch does not lead to the targets
        level += 1
        before = est["x"].copy()
        axes = _local_axes(est["x"], width, b, fine_shape)
        res = _matrix(source, overrides, axes, method, workers=workers, progress=progress,
                      start=est["q"])
        ev.solves += res.n_points
        for i, pt in enumerate(res.points):
            if pt["converged"]:
                ev.add_q(_to_z([pt[k] for k in VARIABLES]), res.q[i])
                consider([pt[k] for k in VARIABLES], pt, res.q[i])
        keep = np.array([pt["converged"] and pt["branch"] == branch for pt in res.points])
        root = _fitted_root(res, t, keep, before, width)
        if root is not None:
            d, r = ev.solve(root, start=est["q"])
            consider(root, d, r.q)
        step = np.array([abs(math.log(est["x"][0] / before[0])), abs(math.log(est["x"][1] / before[1])),
                         abs(est["x"][2] - before[2])])
        old = np.array([math.log(width[0]), math.log(width[1]), width[2]])
        new = np.clip(2.0 * step, old / 4.0, old)
        width = np.array([math.exp(new[0]), math.exp(new[1]), new[2]])
        history.append(float(np.sum(est["m"] ** 2)))
    return est["x"], est["q"], est["m"], branch, level


def _as_dict(m, t, branch=None) -> dict:
    """A steady-like dict of the descent with scaled misses m (for meets and reports)."""
    if np.max(np.abs(m)) >= FAILED_MISS:
        return {"converged": False}
    return {"converged": True, "branch": branch,
            "sink_rate_ft_s": float(t["sink_rate_ft_s"] * (1 + m[0])),
            "spin_rate_hz": float(t["spin_rate_hz"] * (1 + m[1])),
            "cone_angle_deg": float(t["cone_angle_deg"] + m[2] * max(abs(t["cone_angle_deg"]),
                                                                     CONE_SCALE_MIN_DEG))}


def _local_axes(x, half, b, shape):
    """Axes of a matrix centred on wing x with half-widths (ratio, ratio, % chord), in bounds."""
    out = []
    for i, (k, n) in enumerate(zip(VARIABLES, shape)):
        lo_b, hi_b = b[k]
        if k == "wing.tip_cg_pct_chord":
            lo, hi = max(lo_b, x[i] - half[i]), min(hi_b, x[i] + half[i])
            out.append(np.linspace(lo, hi, n))
        else:
            lo, hi = max(lo_b, x[i] / half[i]), min(hi_b, x[i] * half[i])
            out.append(np.geomspace(lo, hi, n))
    return out


def _fitted_root(res, t, keep, centre, width):
    """Root of a quadratic (>= 13 points) or linear (>= 5 points) surface fitted through the
    matrix points kept, in (ln span, ln tip mass, c.g.) around centre, searched up to three
    matrix half-widths from it; None if too few points."""
    pts = [pt for pt, k in zip(res.points, keep) if k]
    if len(pts) < 5:
        return None
    yc = np.array([math.log(centre[0]), math.log(centre[1]), centre[2]])
    w = np.array([math.log(width[0]), math.log(width[1]), width[2]])
    w[w <= 0] = 1.0
    u = np.array([[(math.log(p[VARIABLES[0]]) - yc[0]) / w[0],
                   (math.log(p[VARIABLES[1]]) - yc[1]) / w[1],
                   (p[VARIABLES[2]] - yc[2]) / w[2]] for p in pts])
    quadratic = len(pts) >= 13

    def basis(uu):
        uu = np.atleast_2d(uu)
        cols = [np.ones(len(uu)), uu[:, 0], uu[:, 1], uu[:, 2]]
        if quadratic:
            cols += [uu[:, i] * uu[:, j] for i in range(3) for j in range(i, 3)]
        return np.column_stack(cols)

    A = basis(u)
    ys = np.array([[p["sink_rate_ft_s"], p["spin_rate_hz"], p["cone_angle_deg"]] for p in pts])
    coef, *_ = np.linalg.lstsq(A, ys, rcond=None)

    def f(v):
        vals = basis(v) @ coef
        d = {"converged": True, "sink_rate_ft_s": vals[0, 0], "spin_rate_hz": vals[0, 1],
             "cone_angle_deg": vals[0, 2]}
        return _scaled_miss(d, t)

    miss = np.array([_scaled_miss(p, t) for p in pts])
    u0 = u[int(np.argmin(np.sum(miss**2, axis=1)))]
    sol = optimize.least_squares(f, np.clip(u0, -2.999, 2.999), bounds=(-3.0, 3.0), method="trf",
                                 ftol=1e-14, xtol=1e-12, gtol=1e-14, max_nfev=400)
    y = yc + sol.x * w
    return np.array([math.exp(y[0]), math.exp(y[1]), y[2]])


def _interpolated_root(res, axes, t, keep, *, cubic: bool):
    """Root of the interpolated scaled miss over the matrix (None if nothing usable).

    Searched inside the matrix first; where the best is on its edge without being a root, again
    with the (linear) interpolant extrapolated up to half the matrix's width beyond it.
    """
    coords = (np.asarray(axes[0]), np.log(np.asarray(axes[1])), np.asarray(axes[2]))
    grids = []
    for col in ("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg"):
        v = res.column(col)
        v[~keep] = np.nan
        grids.append(v.reshape(res.shape))
    method = "cubic" if cubic and min(res.shape) >= 4 else "linear"
    inside = [RegularGridInterpolator(coords, g, method=method, bounds_error=False,
                                      fill_value=np.nan) for g in grids]
    beyond = [RegularGridInterpolator(coords, g, method="linear", bounds_error=False,
                                      fill_value=None) for g in grids]
    lo = np.array([c[0] for c in coords])
    hi = np.array([c[-1] for c in coords])
    width = hi - lo
    width[width == 0] = 1.0

    def make(interps, box_lo, box_hi):
        def f(u):
            y = lo + u * width
            if np.any(u < box_lo - 1e-12) or np.any(u > box_hi + 1e-12):
                return np.full(3, FAILED_MISS)
            vals = [float(ip(y[None, :])[0]) for ip in interps]
            if not all(math.isfinite(v) for v in vals):
                return np.full(3, FAILED_MISS)
            d = {"converged": True, "sink_rate_ft_s": vals[0], "spin_rate_hz": vals[1],
                 "cone_angle_deg": vals[2]}
            return _scaled_miss(d, t)
        return f

    miss = np.array([_scaled_miss(pt, t) if k else np.full(3, FAILED_MISS)
                     for pt, k in zip(res.points, keep)])
    order = [i for i in np.argsort(np.sum(miss**2, axis=1), kind="stable") if keep[i]][:3]
    if not order:
        return None
    best = None
    for box_lo, box_hi, interps in ((0.0, 1.0, inside), (-0.5, 1.5, beyond)):
        f = make(interps, box_lo, box_hi)
        starts = [np.clip((np.array([coords[d][idx[d]] for d in range(3)]) - lo) / width,
                          1e-9, 1 - 1e-9) for idx in (np.unravel_index(i, res.shape) for i in order)]
        if best is not None:
            starts.insert(0, best.x)
        for u0 in starts:
            sol = optimize.least_squares(f, u0, bounds=(box_lo, box_hi), method="trf",
                                         diff_step=1e-6, ftol=1e-14, xtol=1e-12, gtol=1e-14,
                                         max_nfev=400)
            if np.max(np.abs(sol.fun)) < FAILED_MISS and (best is None or sol.cost < best.cost):
                best = sol
            if np.max(np.abs(sol.fun)) < 1e-8:
                break
        if best is not None and np.max(np.abs(best.fun)) < 1e-8:
            break
    if best is None:
        return None
    y = lo + best.x * width
    return np.array([y[0], math.exp(y[1]), y[2]])


__all__ = ["CONE_ATOL_DEG", "DEFAULT_BOUNDS", "DesignResult", "SINK_SPIN_RTOL", "VARIABLES",
           "design", "design_by_matrix", "meets"]
