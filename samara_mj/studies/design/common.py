"""What both design approaches share: targets, the bounds and fixed values of the wing
variables, the options and the checked problem, the steady solves of trial wings (on Params), the
lift-capacity bound, and the result record (SI, as the engines' results).

The design finds the wing variables of :mod:`.variables` (span, tip mass, tip-mass c.g.; any of
them may be held fixed or given tighter bounds) such that the steady lunar rotation a release
reaches has the wanted sink, spin and cone. Internally the descent is SI; the wing variables stay
in the configuration's units, the form a designer gives and reads them in, and every trial wing
becomes Params by :func:`samara_mj.core.config.update_params`.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from samara_mj.core import units
from samara_mj.core.config import (ConfigError, axis_label, config_value, load_config, to_params,
                                   update_params)
from samara_mj.core.params import Params
from samara_mj.core.progress import ProgressArg
from samara_mj.core.status import Status
from samara_mj.steady import SteadyResult, steady_state

from .capacity import Capacity, lift_capacity
from .variables import DEFAULT_BOUNDS, KEYS, VARIABLES, Variable, Wing, distinct, wing_words
#: a design is accepted when the cold check meets the targets within these
SINK_SPIN_RTOL = 0.005
CONE_ATOL_DEG = 0.2
#: the cone miss is scaled by max(target, this), deg
CONE_SCALE_MIN_DEG = 5.0
#: scaled miss of a trial wing with no lunar rotation
FAILED_MISS = 1e3


@dataclass(frozen=True)
class Targets:
    """The wanted descent, SI: sink (m/s), spin (rad/s), cone (rad)."""

    sink: float
    spin: float
    cone: float

    @classmethod
    def from_user(cls, sink_ft_s, spin_hz, cone_deg) -> "Targets":
        """Targets in the paper's units, checked (ValueError naming the flag)."""
        vals = {}
        for flag, v in (("--sink", sink_ft_s), ("--spin", spin_hz), ("--cone", cone_deg)):
            try:
                x = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"{flag}: expected a number, got {v!r}") from None
            if not math.isfinite(x):
                raise ValueError(f"{flag}: must be finite, got {v!r}")
            vals[flag] = x
        if not 0.1 <= vals["--sink"] <= 1e4:
            raise ValueError(f"--sink: must be within [0.1, 1e4] ft/s, got {vals['--sink']:g}")
        if not 0.01 <= vals["--spin"] <= 1e4:
            raise ValueError(f"--spin: must be within [0.01, 1e4] Hz, got {vals['--spin']:g}")
        if not 0.0 < vals["--cone"] < 90.0:
            raise ValueError(f"--cone: must be within (0, 90) deg, got {vals['--cone']:g}")
        return cls(units.ft_s_to_m_s(vals["--sink"]), units.hz_to_rad_s(vals["--spin"]),
                   units.deg_to_rad(vals["--cone"]))

    def misses(self, r: SteadyResult) -> tuple[float, float, float]:
        """How far a converged steady state is from the targets: sink and spin relative
        (r / target - 1), the cone's difference, rad."""
        return (r.sink_rate / self.sink - 1.0, r.spin_rate / self.spin - 1.0,
                r.cone_angle - self.cone)


def scaled_miss(r: SteadyResult | None, t: Targets) -> np.ndarray:
    """Misses (3,) of a steady state against the targets: sink and spin relative, the cone over
    max(target, 5 deg); FAILED_MISS where there is no lunar rotation."""
    if r is None or not r.converged:
        return np.full(3, FAILED_MISS)
    cone_scale = max(abs(t.cone), math.radians(CONE_SCALE_MIN_DEG))
    return np.array([(r.sink_rate - t.sink) / t.sink, (r.spin_rate - t.spin) / t.spin,
                     (r.cone_angle - t.cone) / cone_scale])


def meets(r: SteadyResult | None, t: Targets, *, rtol: float = SINK_SPIN_RTOL,
          cone_atol_deg: float = CONE_ATOL_DEG) -> bool:
    """Whether a steady state meets the targets within rtol (sink, spin) and the cone tolerance."""
    if r is None or not r.converged:
        return False
    return (abs(r.sink_rate - t.sink) <= rtol * t.sink and abs(r.spin_rate - t.spin) <= rtol * t.spin
            and abs(r.cone_angle - t.cone) <= math.radians(cone_atol_deg))


# --- variables, bounds, constraints -----------------------------------------------------------
@dataclass(frozen=True)
class Space:
    """The wing variables: bounds (config units) and the values held fixed."""

    bounds: dict[str, tuple[float, float]]
    fixed: dict[str, float]

    @property
    def free(self) -> tuple[str, ...]:
        """The keys of the free variables, in the order of KEYS."""
        return tuple(k for k in KEYS if k not in self.fixed)

    @property
    def free_variables(self) -> tuple[Variable, ...]:
        return tuple(v for v in VARIABLES if v.key not in self.fixed)

    def to_z(self, x: Mapping[str, float]) -> np.ndarray:
        """Scaled coordinates of the free variables."""
        return np.array([v.scaled(x[v.key]) for v in self.free_variables])

    def to_x(self, z) -> dict[str, float]:
        """The whole wing (config units) from the free variables' scaled coordinates."""
        out = dict(self.fixed)
        for v, zz in zip(self.free_variables, z):
            out[v.key] = v.unscaled(float(zz))
        return {k: out[k] for k in KEYS}

    def z_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([v.scaled(self.bounds[v.key][0]) for v in self.free_variables])
        hi = np.array([v.scaled(self.bounds[v.key][1]) for v in self.free_variables])
        return lo, hi


def space(bounds=None, fixed: Mapping[str, float] | None = None) -> Space:
    """The variables' bounds (DEFAULT_BOUNDS narrowed by `bounds`: {key: (lo, hi)}) and the fixed
    values ({key: value}); ValueError naming the key on a bad one."""
    out = dict(DEFAULT_BOUNDS)
    for k, v in dict(bounds or {}).items():
        if k not in out:
            raise ValueError(f"--bound {k}: not a design variable (one of {', '.join(KEYS)})")
        lo, hi = (float(v[0]), float(v[1]))
        dlo, dhi = DEFAULT_BOUNDS[k]
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"--bound {k}: expected finite LO < HI, got {lo:g}:{hi:g}")
        if lo < dlo or hi > dhi:
            raise ValueError(f"--bound {k}: must lie within [{dlo:g}, {dhi:g}] "
                             f"({axis_label(k)}), got {lo:g}:{hi:g}")
        out[k] = (lo, hi)
    fix = {}
    for k, v in dict(fixed or {}).items():
        if k not in out:
            raise ValueError(f"--fix {k}: not a design variable (one of {', '.join(KEYS)})")
        x = float(v)
        lo, hi = DEFAULT_BOUNDS[k]
        if not (math.isfinite(x) and lo <= x <= hi):
            raise ValueError(f"--fix {k}: must lie within [{lo:g}, {hi:g}] ({axis_label(k)}), "
                             f"got {x:g}")
        fix[k] = x
    if len(fix) == len(KEYS):
        raise ValueError("--fix: at least one of span, tip mass and tip c.g. must be free")
    return Space(out, fix)


# --- the configuration and its trial wings ------------------------------------------------------
def base_params(source, overrides: Sequence[str] = ()) -> Params:
    """Params of the configuration with a placeholder wing (10 in, 0.1 lbm, 25 %) where it has
    none: the centerbody, chord and air the design works with."""
    cfg = load_config(source, overrides, require_wing=False, fill_derived=False)
    for v, x in zip(VARIABLES, (10.0, 0.1, 25.0)):
        cfg["wing"].setdefault(v.name, x)
    return to_params(cfg, source=str(source))


class Evaluator:
    """Steady solves of trial wings (config units), each warm-started from the nearest solution
    of its own run, counted."""

    def __init__(self, base: Params, method: str):
        self.base, self.method = base, method
        self.solved: list[tuple[np.ndarray, SteadyResult]] = []
        self.solves = 0

    def params(self, wing: Mapping[str, float]) -> Params | None:
        try:
            return update_params(self.base, dict(wing))
        except ConfigError:  # a trial outside what the configuration allows: no lunar rotation
            return None

    def solve(self, wing: Mapping[str, float], *, start="nearest", cold: bool = False
              ) -> SteadyResult | None:
        """The steady state of a trial wing (None where the wing is not a valid configuration).

        start : "nearest" (the nearest solution so far), None (cold) or a SteadyResult / q.
        cold : a cold solve: every branch with its stability, the state a release reaches."""
        p = self.params(wing)
        if p is None:
            return None
        z = np.array([v.scaled(wing[v.key]) for v in VARIABLES])
        if cold:
            s = None
        elif isinstance(start, str):
            s = self.nearest(z)
        else:
            s = start
        r = steady_state(p, method=self.method, start=s, with_stability=cold or None)
        self.solves += 1
        if r.converged:
            self.solved.append((z, r))
        return r

    def nearest(self, z):
        if not self.solved:
            return None
        d = [float(np.sum((zz - z) ** 2)) for zz, _ in self.solved]
        return self.solved[int(np.argmin(d))][1]


# --- lift capacity -------------------------------------------------------------------------------
def _weight(base: Params, mass_lbm: float) -> float:
    """The vehicle's weight, N, with a tip mass of `mass_lbm` (lbm; the fabric as configured)."""
    m2 = base.tip_mass - units.lbm_to_kg(config_value(base, "wing.tip_mass_lbm"))
    return (base.body_mass + m2 + units.lbm_to_kg(mass_lbm)) * base.gravity


def allowed_capacity(base: Params, t: Targets, sp: Space) -> tuple[float, float, Capacity]:
    """(the largest span allowed, in; the vehicle's weight with the smallest tip mass allowed, N;
    the lift-capacity bound of a wing of that span at the targets)."""
    span_in = sp.fixed.get("wing.span_in", sp.bounds["wing.span_in"][1])
    mass_lbm = sp.fixed.get("wing.tip_mass_lbm", sp.bounds["wing.tip_mass_lbm"][0])
    return span_in, _weight(base, mass_lbm), lift_capacity(base, t.sink, t.spin,
                                                           units.in_to_m(span_in))


def capacity_check(base: Params, t: Targets, sp: Space) -> tuple[str | None, float]:
    """(None when the targets are within the lift-capacity bound of the largest span allowed,
    else a message saying by how much they are not; that bound, N)."""
    span_in, weight, most = allowed_capacity(base, t, sp)
    if weight <= most.total:
        return None, most.total
    return (f"beyond the lift capacity: at {units.m_s_to_ft_s(t.sink):g} ft/s and "
            f"{units.rad_s_to_hz(t.spin):g} Hz a wing of {span_in:g} in (the largest allowed) "
            f"carries at most {units.n_to_lbf(most.total):.3g} lbf ({units.n_to_lbf(most.wing):.3g}"
            " lbf with every strip at the section's largest force coefficient, at its largest "
            f"distance from the spin axis and no in-flow, plus {units.n_to_lbf(most.body):.3g} lbf "
            f"of centerbody drag), and the vehicle weighs {units.n_to_lbf(weight):.3g} lbf "
            f"(short by {units.n_to_lbf(weight - most.total):.3g} lbf)"), most.total


def wing_capacity(base: Params, t: Targets, wing: Wing | None) -> float | None:
    """The lift-capacity bound of a wing's span at the targets, N (None without a wing)."""
    if wing is None:
        return None
    return lift_capacity(base, t.sink, t.spin, wing.span).total


# --- the result ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Trial:
    """A wing and the steady state it gives (SI): the nearest wing of a design that is no answer,
    the unstable wing that meets the targets, another wing that also meets them.

    wing : the Wing. state : its steady state (None where there is none). mode : the least damped
    mode of the state in words (the unstable wing's; "" for the others).
    """

    wing: Wing
    state: SteadyResult | None
    mode: str = ""


@dataclass(frozen=True)
class DesignResult:
    """Outcome of a design (SI, like the steady state's SteadyResult).

    converged : a stable wing meets the targets, checked with a cold steady solve of the wing (the
    stable state a release reaches). status : CONVERGED, UNREACHABLE (the nearest achievable
    descent is in ``nearest``), UNSTABLE (only unstable states meet the targets: the nearest
    stable wing is in ``nearest``, an unstable one that meets them in ``unstable``),
    OTHER_BRANCH (met by continuation, but a release reaches another state), INACCURATE (a
    matrix design outside the tolerances), FAILED. wing : the Wing of the design (None unless
    converged). achieved : the SteadyResult of the wing's cold check (None unless converged).
    nearest : for a design that is no answer, the Trial it came nearest to. unstable : the
    unstable Trial that meets the targets, with its least damped mode. iterations : Newton
    iterations or matrix levels; steady_solves : steady solves in all; wall_s. targets : Targets.
    miss : scaled misses of the wing returned or the nearest. active_bounds : the bounds that
    stopped an unreachable design, in words. fixed : the variables held, as given
    ({configuration key: value}). alternatives : other Trials that also give the targets.
    lift_capacity : the lift-capacity bound, N, of a wing of the largest span allowed at the
    targets; wing_lift_capacity : the same at the span of the wing returned (or of the nearest).
    """

    converged: bool
    status: Status
    message: str
    wing: Wing | None
    achieved: SteadyResult | None
    iterations: int
    steady_solves: int
    wall_s: float
    name: str = ""
    method: str = "paper"
    approach: str = "newton"
    targets: Targets | None = None
    miss: tuple = ()
    active_bounds: tuple[str, ...] = ()
    fixed: dict = field(default_factory=dict)
    nearest: Trial | None = None
    alternatives: tuple[Trial, ...] = ()
    lift_capacity: float | None = None
    wing_lift_capacity: float | None = None
    unstable: Trial | None = None


# --- the options and the problem ---------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class DesignOptions:
    """How a design searches (keyword-only, each with its default).

    method : the steady solver of the trial wings ("paper" or "mujoco"). bounds : {key: (lo,
    hi)} narrowing DEFAULT_BOUNDS (config units). fixed : {key: value} held fixed. workers :
    local worker processes for the matrices of solutions (None: the approach's own, 1 for the
    Newton's coarse matrix, which runs in this process, and min(2, CPUs) for the paper's
    matrices). progress : see :mod:`samara_mj.core.progress`. start : (Newton) an initial guess
    {key: value} of the free variables (default: the best points of a coarse matrix).
    max_starts : (Newton) matrix points tried (as many again where only unstable wings meet the
    targets). levels : (matrix) the most matrix levels.
    """

    method: str = "paper"
    bounds: Mapping[str, tuple[float, float]] | None = None
    fixed: Mapping[str, float] | None = None
    workers: int | None = None
    progress: ProgressArg = False
    start: Mapping[str, float] | None = None
    max_starts: int = 4
    levels: int = 8


@dataclass(frozen=True)
class Problem:
    """A design's checked inputs, what each of its steps reads: the configuration (source,
    overrides) and its Params with a placeholder wing (base), the targets, the variables'
    space, the options, the approach ("newton" or "matrix") and when it started
    (time.perf_counter(), s)."""

    source: Any
    overrides: tuple[str, ...]
    base: Params
    targets: Targets
    space: Space
    options: DesignOptions
    approach: str
    t0: float

    def elapsed(self) -> float:
        """Seconds since the design started."""
        return time.perf_counter() - self.t0

    def result(self, status: Status, message: str, *, iterations: int, steady_solves: int,
               wing: Wing | None = None, achieved: SteadyResult | None = None,
               **rest) -> DesignResult:
        """A DesignResult of this design (converged when `status` is CONVERGED), its wall time
        up to now; `rest` : its other fields (miss, nearest, unstable, ...)."""
        return DesignResult(status is Status.CONVERGED, status, message, wing, achieved,
                            iterations, steady_solves, self.elapsed(), name=self.base.name,
                            method=self.options.method, approach=self.approach,
                            targets=self.targets, fixed=dict(self.space.fixed), **rest)


def solve_design(search: Callable[[Problem], DesignResult], approach: str, source, overrides,
                 targets: tuple[float, float, float], options: DesignOptions) -> DesignResult:
    """A design by `search` (the approach's, on the Problem): the targets (sink ft/s, spin Hz,
    cone deg) and the options checked (ValueError naming the flag), the configuration loaded
    (ConfigError), the targets refused where they are beyond the lift capacity of the largest
    span allowed; the result with its lift capacities."""
    t0 = time.perf_counter()
    t = Targets.from_user(*targets)
    sp = space(options.bounds, options.fixed)
    base = base_params(source, overrides)
    beyond, capacity = capacity_check(base, t, sp)
    pb = Problem(source, tuple(overrides or ()), base, t, sp, options, approach, t0)
    if beyond is not None:
        r = pb.result(Status.UNREACHABLE, f"targets unreachable: {beyond}", iterations=0,
                      steady_solves=0)
    else:
        r = search(pb)
    return with_capacity(r, base, capacity)


def descent_words(r: SteadyResult, t: Targets | None = None) -> str:
    """A converged steady state's sink, spin and cone in words, with its misses when `t` is given:
    "sink 49.96 ft/s (-2.0 %), spin 46.88 Hz (-11.8 %), cone 35.14 deg (-1.14 deg)"."""
    if t is None:
        return (f"sink {units.m_s_to_ft_s(r.sink_rate):.4g} ft/s, spin "
                f"{units.rad_s_to_hz(r.spin_rate):.4g} Hz, cone "
                f"{units.rad_to_deg(r.cone_angle):.4g} deg")
    sink, spin, cone = t.misses(r)
    return (f"sink {units.m_s_to_ft_s(r.sink_rate):.4g} ft/s "
            f"({units.fraction_to_pct(sink):+.1f} %), spin {units.rad_s_to_hz(r.spin_rate):.4g} "
            f"Hz ({units.fraction_to_pct(spin):+.1f} %), cone "
            f"{units.rad_to_deg(r.cone_angle):.4g} deg ({units.rad_to_deg(cone):+.2f} deg)")


def finish(pb: Problem, ev: Evaluator, wing: Mapping[str, float], *, iterations: int,
           reference: SteadyResult | None) -> DesignResult:
    """Check a wing (config units) that met the targets (by continuation: `reference`) with a
    cold steady solve, and build the result (an UNSTABLE one carries the wing under
    ``unstable``; its nearest stable wing is :func:`stable_fallback`'s)."""
    t = pb.targets
    cold = ev.solve(wing, cold=True)
    counts = dict(iterations=iterations, steady_solves=ev.solves)
    if meets(cold, t):
        return pb.result(Status.CONVERGED, "targets met; checked by a cold steady solve of the "
                         "wing (the stable state a release reaches)", wing=Wing.of(wing),
                         achieved=cold, miss=tuple(scaled_miss(cold, t)), **counts)
    if cold is not None and cold.status is Status.UNSTABLE:
        meet = [b for b in cold.branches if meets(b, t)]
        state = meet[0] if meet else reference
        mode = (state.stability.least_damped.describe()
                if state is not None and state.stability is not None else cold.message)
        return pb.result(Status.UNSTABLE, f"the state that gives the targets is unstable: {mode}",
                         miss=tuple(scaled_miss(reference, t)),
                         unstable=Trial(Wing.of(wing), state, mode), **counts)
    what = (descent_words(cold) if cold is not None and cold.converged else
            "no stable lunar rotation")
    return pb.result(Status.OTHER_BRANCH, "the targets are met by continuation on the "
                     f"{reference.branch if reference else '?'} branch, but a release of this "
                     f"wing reaches another state ({what})",
                     miss=tuple(scaled_miss(reference, t)),
                     nearest=Trial(Wing.of(wing), reference), **counts)


# --- where only unstable wings meet the targets ------------------------------------------------
#: bisection steps toward the stability boundary on each segment (a 1/64 of its length)
BOUNDARY_STEPS = 6
#: stable wings taken as the far ends of the segments
STABLE_ENDS = 3
#: wings of the pool tried for a stable one (the coarse matrix has 48)
POOL_TRIES = 64


def stable_fallback(pb: Problem, ev: Evaluator, unstable: DesignResult,
                    start: Mapping[str, float], pool: Sequence[Mapping[str, float]]
                    ) -> DesignResult:
    """An UNSTABLE design with the nearest stable wing found: from the unstable wing that meets
    the targets (`start`, config units), toward each of the first STABLE_ENDS stable wings of
    `pool` (config units, best first; a wing is stable when its cold solve finds the stable
    state a release reaches), the stability boundary is bisected (BOUNDARY_STEPS); the stable
    end with the smallest scaled miss is the answer's ``nearest``."""
    sp, t = pb.space, pb.targets
    zu = sp.to_z(start)
    ends = []
    for wing in list(pool)[:POOL_TRIES]:
        r = ev.solve(wing, cold=True)
        if r is not None and r.converged:
            ends.append((sp.to_z(wing), r))
        if len(ends) >= STABLE_ENDS:
            break
    best: tuple[float, dict, SteadyResult] | None = None
    for zs, rs in ends:
        zo = zu.copy()
        for _ in range(BOUNDARY_STEPS):
            zm = 0.5 * (zs + zo)
            rm = ev.solve(sp.to_x(zm), cold=True)
            if rm is not None and rm.converged:
                zs, rs = zm, rm
            else:
                zo = zm
        cost = float(np.sum(scaled_miss(rs, t) ** 2))
        if best is None or cost < best[0]:
            best = (cost, sp.to_x(zs), rs)
    head = f"only unstable states meet the targets ({unstable.unstable.mode})"
    if best is None:
        return dataclasses.replace(
            unstable, message=head + "; no stable wing found near them", nearest=None,
            steady_solves=ev.solves, wall_s=pb.elapsed())
    _, wing, r = best
    msg = (f"{head}; the nearest stable wing found: {wing_words(wing)} gives "
           f"{descent_words(r, t)}, {r.branch} branch")
    return dataclasses.replace(unstable, message=msg, nearest=Trial(Wing.of(wing), r),
                               miss=tuple(float(x) for x in scaled_miss(r, t)),
                               steady_solves=ev.solves, wall_s=pb.elapsed())


def with_capacity(r: DesignResult, base: Params, capacity: float) -> DesignResult:
    """r with the lift-capacity bounds, N: `capacity` (at the largest span allowed), and at the
    span of its wing (or of its nearest)."""
    wing = r.wing if r.wing is not None else (r.nearest.wing if r.nearest is not None else None)
    return dataclasses.replace(r, lift_capacity=capacity,
                               wing_lift_capacity=wing_capacity(base, r.targets, wing))


def pick(pb: Problem, found: Sequence[DesignResult], *, iterations: int, solves: int
         ) -> DesignResult:
    """The design with the smallest span; the other distinct ones become its alternatives."""
    order = sorted(found, key=lambda r: r.wing.span)
    apart: list[DesignResult] = []
    for r in order:
        if all(distinct(r.wing, o.wing) for o in apart):
            apart.append(r)
    alts = tuple(Trial(r.wing, r.achieved) for r in apart[1:])
    msg = apart[0].message + (
        f"; {len(alts)} other wing(s) also give the targets (see alternatives): the smallest span "
        "is returned" if alts else "")
    return dataclasses.replace(apart[0], alternatives=alts, message=msg, iterations=iterations,
                               steady_solves=solves, wall_s=pb.elapsed())


__all__ = ["CONE_ATOL_DEG", "DesignOptions", "DesignResult", "Evaluator", "Problem",
           "SINK_SPIN_RTOL", "Space", "Targets", "Trial", "allowed_capacity", "base_params",
           "capacity_check", "descent_words", "finish", "lift_capacity", "meets", "pick",
           "scaled_miss", "solve_design", "space", "stable_fallback", "wing_capacity",
           "with_capacity"]
