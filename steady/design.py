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
#: the matrices of design_by_matrix: first level, and each finer level around the root
MATRIX = (6, 5, 6)
MATRIX_FINE = (5, 5, 5)
#: tip mass of the matrices, as fractions of the centerbody mass (Table 1: 1-5 %)
MASS_FRACTIONS = (0.008, 0.06)
#: tip-mass c.g. of the matrices, % chord
CG_RANGE = (12.0, 45.0)
#: thrust coefficients T / (rho/2 V^2 pi R^2) bounding the matrix spans (Table-1 solutions 0.1-0.4)
THRUST_COEFFICIENTS = (0.6, 0.08)
SPAN_UNIT, CG_UNIT = 2.0, 10.0  # scaling of the unknowns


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
    the bounds that stopped an unreachable design ("wing.span_in upper 40"); branch : of the
    steady state; approach : "newton" or "matrix"; steady : steady_dict of the check solve.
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
            "wall_s": self.wall_s,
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


def _matrix(source, overrides, axes, method, *, workers, progress):
    """SweepResult over the three wing keys (c.g. the fast key, chains from the middle c.g.)."""
    from .sweep import sweep

    vary = [(k, tuple(float(x) for x in a)) for k, a in zip(VARIABLES, axes)]
    mid = float(axes[2][len(axes[2]) // 2])
    return sweep(source, overrides, vary, method=method, workers=workers, progress=progress,
                 start_value=mid, title="design matrix")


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
        if not d.get("converged") and reference is not None:
            used = reference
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
           progress=False, max_starts: int = 3) -> DesignResult:
    """The wing (span, tip mass, tip c.g.) whose steady descent has the targets (direct Newton).

    source, overrides : the configuration (its wing keys, if any, are ignored: the design finds
    them). sink_ft_s, spin_hz, cone_deg : targets. method : steady solver ("paper", "mujoco").
    start : an initial guess (span_in, tip_mass_lbm, tip_cg_pct_chord) or a mapping of those
    keys; default: the best points of a coarse matrix of solutions (:data:`COARSE`).
    bounds : {key: (lo, hi)} or three pairs (default :data:`DEFAULT_BOUNDS`). workers : for the
    coarse matrix (1: this process). max_starts : matrix points tried in turn.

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
        order = np.argsort(np.sum(miss**2, axis=1), kind="stable")
        for i in order[: max(1, max_starts)]:
            if not res.points[i]["converged"]:
                continue
            x = [res.points[i][k] for k in VARIABLES]
            starts.append((_to_z(x), res.q[i]))
        if not starts:
            return DesignResult(False, "failed", "no point of the coarse matrix of solutions "
                                "converged; give a start", None, None, None, None, None, None, 0,
                                extra_solves, time.perf_counter() - t0, name=base.name,
                                method=method, targets=t)

    best = None  # (cost, z, dict, iterations, active)
    iterations = 0
    for z0, q0 in starts:
        z0 = np.clip(z0, lo + 1e-12 * np.abs(lo), hi - 1e-12 * np.abs(hi))
        run = _newton(ev, z0, q0, t, lo, hi)
        iterations += run["iterations"]
        if best is None or run["cost"] < best["cost"]:
            best = run
        if np.max(np.abs(run["miss"])) <= MISS_TOL:
            break
    ev.solves += extra_solves
    x = _to_x(best["z"])
    name = base.name
    if np.max(np.abs(best["miss"])) <= MISS_TOL or meets(best["dict"], t):
        return _finish(ev, x, t, name=name, method=method, approach="newton",
                       iterations=iterations, t0=t0, reference=best["dict"])
    if not best["dict"].get("converged"):
        return _finish(ev, x, t, name=name, method=method, approach="newton",
                       iterations=iterations, t0=t0, status="failed",
                       message="no lunar rotation found along the way to the targets")
    active = _active(best["z"], lo, hi, best["active_mask"])
    d = best["dict"]
    stopped = ("stopped by " + "; ".join(active)) if active else (
        "no bound active: the nearest descent the steady solver reaches inside the bounds "
        "(a local minimum of the miss, or the edge of the region with a lunar rotation)")
    msg = (f"targets unreachable; nearest achievable descent: sink {_fmt(d['sink_rate_ft_s'])} "
           f"ft/s, spin {_fmt(d['spin_rate_hz'])} Hz, cone {_fmt(d['cone_angle_deg'])} deg at "
           f"span {x[0]:.4g} in, tip mass {x[1]:.4g} lbm, c.g. {x[2]:.4g} % chord; {stopped}")
    return _finish(ev, x, t, name=name, method=method, approach="newton",
                   iterations=iterations, t0=t0, status="unreachable", message=msg,
                   active=active, reference=d)


def _newton(ev: _Evaluator, z0, q0, t, lo, hi, *, h: float = 1e-4, max_nfev: int = 60) -> dict:
    """Bounded trust-region Newton (least_squares 'trf') on the scaled misses from z0."""
    cache: dict[tuple, tuple[np.ndarray, dict]] = {}
    first = {"q": q0}

    def evaluate(z):
        key = tuple(np.round(z, 15))
        if key in cache:
            return cache[key]
        x = _to_x(z)
        if first.get("q") is not None:
            start, first["q"] = first["q"], None
            d, _ = ev.solve(x, start=start)
        else:
            d, _ = ev.solve(x)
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

    sol = optimize.least_squares(fun, z0, jac=jac, bounds=(lo, hi), method="trf", x_scale=1.0,
                                 ftol=1e-14, xtol=1e-12, gtol=1e-14, max_nfev=max_nfev)
    # the best evaluated point (least_squares returns its last accepted one)
    z = sol.x
    m, d = evaluate(z)
    return {"z": z, "miss": m, "dict": d, "cost": float(np.sum(m**2)),
            "iterations": int(sol.njev or 0), "active_mask": sol.active_mask}


# --- the paper's way --------------------------------------------------------------------------
def design_by_matrix(source, overrides: Sequence[str] = (), *, sink_ft_s: float, spin_hz: float,
                     cone_deg: float, method: str = "paper", bounds=None, levels: int = 3,
                     shape: Sequence[int] = MATRIX, fine_shape: Sequence[int] = MATRIX_FINE,
                     workers: int | None = None, progress=False) -> DesignResult:
    """The wing that gives the targets the paper's way: matrices of solutions and interpolation.

    Level 1: a matrix of steady solutions over span (geometric), tip mass (geometric) and c.g.
    (:func:`_matrix_ranges`), `shape` points; the three descent characteristics interpolated
    (linear) over (span, ln tip mass, c.g.), and the interpolant's root found (bounded least
    squares from the best matrix point). Points on the other branch of solutions than the best
    one's are left out of the interpolation (as failed points are). Levels 2..`levels`: a matrix
    `fine_shape` one cell of the previous one either side of the root, cubic interpolation, root
    again. The final wing is solved (warm, then checked cold) and reported with what it achieves.
    workers : for the matrices (default: the sweep default, local processes).
    """
    t0 = time.perf_counter()
    t = _check_targets(sink_ft_s, spin_hz, cone_deg)
    b = _bounds(bounds)
    base = _base_params(source, overrides)
    ev = _Evaluator(source, overrides, t, method)
    ranges = _matrix_ranges(base, t, b)
    axes = [_axis(k, *ranges[k], n) for k, n in zip(VARIABLES, shape)]
    branch = None
    root = None
    level = 0
    for level in range(1, max(1, int(levels)) + 1):
        res = _matrix(source, overrides, axes, method, workers=workers, progress=progress)
        ev.solves += res.n_points
        for i, pt in enumerate(res.points):
            if pt["converged"]:
                ev.add_q(_to_z([pt[k] for k in VARIABLES]), res.q[i])
        miss = _miss_rows(res, t)
        if branch is None:
            ok = np.flatnonzero(res.converged)
            if ok.size == 0:
                return DesignResult(False, "failed", "no point of the matrix of solutions "
                                    "converged", None, None, None, None, None, None, level,
                                    ev.solves, time.perf_counter() - t0, name=base.name,
                                    method=method, approach="matrix", targets=t)
            branch = res.points[ok[np.argmin(np.sum(miss[ok] ** 2, axis=1))]]["branch"]
        keep = np.array([pt["converged"] and pt["branch"] == branch for pt in res.points])
        root = _interpolated_root(res, axes, t, keep, cubic=level > 1)
        if root is None:
            break
        if level == levels:
            break
        axes = _refined_axes(axes, root, b, fine_shape)
    if root is None:
        return DesignResult(False, "failed", "the interpolated matrix has no usable root "
                            "(too few converged points on the branch of the targets)", None, None,
                            None, None, None, None, level, ev.solves, time.perf_counter() - t0,
                            name=base.name, method=method, approach="matrix", targets=t,
                            branch=branch)
    d, _ = ev.solve(root)  # warm from the nearest matrix point: the matrix's branch
    return _finish(ev, root, t, name=base.name, method=method, approach="matrix",
                   iterations=level, t0=t0, reference=d)


def _interpolated_root(res, axes, t, keep, *, cubic: bool):
    """Root of the interpolated scaled miss over the matrix (None if nothing usable)."""
    coords = (np.asarray(axes[0]), np.log(np.asarray(axes[1])), np.asarray(axes[2]))
    grids = []
    for col in ("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg"):
        v = res.column(col)
        v[~keep] = np.nan
        grids.append(v.reshape(res.shape))
    method = "cubic" if cubic and min(res.shape) >= 4 else "linear"
    interps = [RegularGridInterpolator(coords, g, method=method, bounds_error=False,
                                       fill_value=np.nan) for g in grids]
    lo = np.array([c[0] for c in coords])
    hi = np.array([c[-1] for c in coords])
    span_ = hi - lo
    span_[span_ == 0] = 1.0

    def f(u):
        y = lo + u * span_
        vals = [float(ip(y[None, :])[0]) for ip in interps]
        if not all(math.isfinite(v) for v in vals):
            return np.full(3, FAILED_MISS)
        d = {"converged": True, "sink_rate_ft_s": vals[0], "spin_rate_hz": vals[1],
             "cone_angle_deg": vals[2]}
        return _scaled_miss(d, t)

    miss = np.array([_scaled_miss(pt, t) if k else np.full(3, FAILED_MISS)
                     for pt, k in zip(res.points, keep)])
    order = np.argsort(np.sum(miss**2, axis=1), kind="stable")
    best = None
    for i in order[:3]:
        if not keep[i]:
            continue
        idx = np.unravel_index(i, res.shape)
        y0 = np.array([coords[d][idx[d]] for d in range(3)])
        u0 = np.clip((y0 - lo) / span_, 1e-9, 1 - 1e-9)
        sol = optimize.least_squares(f, u0, bounds=(0.0, 1.0), method="trf", diff_step=1e-6,
                                     ftol=1e-14, xtol=1e-12, gtol=1e-14, max_nfev=400)
        if best is None or sol.cost < best.cost:
            best = sol
        if np.max(np.abs(sol.fun)) < 1e-8:
            break
    if best is None or np.max(np.abs(best.fun)) >= FAILED_MISS:
        return None
    y = lo + best.x * span_
    return np.array([y[0], math.exp(y[1]), y[2]])


def _refined_axes(axes, root, b, fine_shape):
    """Axes of a finer matrix: one cell of the previous one either side of the root."""
    out = []
    for k, a, r, n in zip(VARIABLES, axes, root, fine_shape):
        a = np.asarray(a)
        lo_b, hi_b = b[k]
        if k == "wing.tip_cg_pct_chord":
            cell = (a[-1] - a[0]) / max(1, len(a) - 1)
            lo, hi = max(lo_b, r - cell), min(hi_b, r + cell)
            out.append(np.linspace(lo, hi, n))
        else:
            ratio = (a[-1] / a[0]) ** (1.0 / max(1, len(a) - 1))
            lo, hi = max(lo_b, r / ratio), min(hi_b, r * ratio)
            out.append(np.geomspace(lo, hi, n))
    return out


__all__ = ["CONE_ATOL_DEG", "DEFAULT_BOUNDS", "DesignResult", "SINK_SPIN_RTOL", "VARIABLES",
           "design", "design_by_matrix", "meets"]
