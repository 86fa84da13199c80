"""Running a sweep: the chains of the continuation, serially, on local processes or on Dask.

Each chain walks its points warm-started from a neighbour, so it follows the branch its start is
on. A warm Newton that fails (the branch ended at a fold) falls back to the cold branch search,
which answers with the stable state a release reaches: the point is then a jump, and so is a warm
point whose spin or sink moved far more than its neighbours' did. A jump is never joined to its
neighbour in the plot, and the stability is computed there (mode "changes"), at every point (mode
"all"), or nowhere (mode "none").

Results cross process boundaries as :class:`SweepPoint` records holding SI SteadyResults; units
are converted only when the sweep is written (:mod:`samara_mj.studies.sweep.write`).

A sweep stopped by Ctrl-C or a stop signal, or one that loses a worker, keeps the chunks that
finished: its exception carries them as ``partial``, one SweepResult per plan holding the points
solved (``stopped`` says what happened and when).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from samara_mj.core.lunar import first_guess_rates, start_from
from samara_mj.core.params import Params
from samara_mj.core.progress import Progress, ProgressArg
from samara_mj.core.status import Status
from samara_mj.steady import SteadyResult, stability, steady_state

from samara_mj.studies.parallel import default_workers, run_on_dask, run_on_pool
from samara_mj.studies.stops import STOPS, restated

from .plan import SweepPlan

#: a warm point whose relative change of spin or sink exceeds this many times the change its
#: neighbour had (plus JUMP_FLOOR) is a jump to another branch
JUMP_FACTOR, JUMP_FLOOR = 5.0, 0.02
#: a chain's first step (no step before it to compare with) is a jump beyond this change
FIRST_JUMP = 0.25
#: points in a row that skip the cold search after one found nothing
SKIP_COLD = 3


@dataclass(frozen=True)
class SweepPoint:
    """One solved point of a sweep: the flat index, the SteadyResult (SI; its log and the other
    branches dropped), the flat index of the point it was warm-started from (None: a cold solve),
    the neighbour it continues from (warm or not), whether it jumped from that neighbour's
    branch, and the CPU time of its solve."""

    index: int
    result: SteadyResult
    warm_from: int | None
    jump: bool
    cpu_s: float
    neighbour: int | None = None


@dataclass(frozen=True, eq=False)
class SweepResult:
    """A sweep's results.

    name, source, overrides, method, keys, values, shape, title, chunk_points, start_value,
    stability : as the plan. points : one SweepPoint per grid point in C order (the last key
    fastest). backend : "serial", "processes" or "dask"; workers : workers used; wall_s : wall
    time of the sweep. stopped : "" for a whole sweep; for one that ended early (a stop signal,
    a lost worker), what ended it and when: `points` then holds the points solved, in C order,
    of the `planned` ones.
    """

    name: str
    source: str
    overrides: tuple[str, ...]
    method: str
    keys: tuple[str, ...]
    values: tuple[tuple[float, ...], ...]
    shape: tuple[int, ...]
    points: tuple[SweepPoint, ...]
    title: str = ""
    chunk_points: int = 100
    backend: str = "serial"
    workers: int = 1
    wall_s: float = 0.0
    start_value: float | None = None
    stability: str = "changes"
    stopped: str = ""
    planned: int | None = None

    @property
    def n_points(self) -> int:
        """Points solved (all of the grid's, unless the sweep was stopped)."""
        return len(self.points)

    @property
    def n_planned(self) -> int:
        """Points of the grid."""
        return len(self.points) if self.planned is None else self.planned

    @property
    def converged(self) -> np.ndarray:
        """(N,) bool: which points converged."""
        return np.array([pt.result.converged for pt in self.points], dtype=bool)

    @property
    def n_failed(self) -> int:
        return int(np.count_nonzero(~self.converged))

    @property
    def q(self) -> np.ndarray:
        """(N, 11) the paper's unknowns in SI, NaN rows where not converged."""
        return np.array([pt.result.q if pt.result.converged else np.full(11, np.nan)
                         for pt in self.points])

    def column(self, attr: str) -> np.ndarray:
        """(N,) floats of one SI attribute of the results (sink_rate, spin_rate, ...), NaN where
        the point did not converge."""
        return np.array([float(getattr(pt.result, attr)) if pt.result.converged else np.nan
                         for pt in self.points])

    def grid(self, attr: str) -> np.ndarray:
        """A column shaped like the grid (`shape`), NaN where a point did not converge or (a
        stopped sweep) was not solved."""
        out = np.full(int(np.prod(self.shape, dtype=np.int64)), np.nan)
        out[[pt.index for pt in self.points]] = self.column(attr)
        return out.reshape(self.shape)

    def value(self, index: int, key: str) -> float:
        """The value of varied `key` at flat index `index`."""
        idx = np.unravel_index(index, self.shape)
        d = self.keys.index(key)
        return self.values[d][idx[d]]


def _compact(r: SteadyResult) -> SteadyResult:
    return dataclasses.replace(r, log=(), branches=())


def _changed(a: SteadyResult, b: SteadyResult) -> float:
    """Largest relative change of sink and spin from a to b."""
    return max(abs(b.sink_rate / a.sink_rate - 1.0), abs(b.spin_rate / a.spin_rate - 1.0))


def run_chunk(task) -> list[SweepPoint]:
    """Solve one chain: task = (method, stability mode, ((flat index, neighbours, Params), ...),
    start q or None). Runs in a worker; deterministic, so the same chain gives the same numbers
    in any process.

    Each point is warm-started from its first converged neighbour; failing that, from the
    nearest converged point up its chain of warm starts; failing that, from the task's start
    (the first point of the chain too), or cold. Where the cold search already found nothing at
    the point before it in the chain, a point whose warm Newton fails does not search again, up
    to SKIP_COLD points in a row (a region without lunar rotation costs a search every
    SKIP_COLD + 1 points, not one per point); its message says so. When the branch comes back
    within that many points, the skipped points are continued backwards from where it was found
    (:func:`_back_fill`).
    """
    method, mode, items, chain_start = task
    solved: dict[int, SteadyResult] = {}
    came_from: dict[int, int | None] = {}
    steps: dict[int, float] = {}  # flat index -> relative change from its own warm start
    barren: dict[int, int] = {}  # points that found nothing -> cold searches skipped in a row
    unsearched: list[tuple[int, int, Params]] = []  # (place in out, index, params) of the points
    out = []                                          # that skipped the search, in chain order
    for index, neighbours, params in items:
        start_index = next((n for n in neighbours if n in solved), None)
        if start_index is None and neighbours:
            start_index = came_from.get(neighbours[0])
            while start_index is not None and start_index not in solved:
                start_index = came_from.get(start_index)
        start = solved.get(start_index) if start_index is not None else chain_start
        came_from[index] = neighbours[0] if neighbours else None
        cpu = time.process_time()
        skipped = barren.get(neighbours[0], SKIP_COLD) if neighbours else SKIP_COLD
        skip = skipped < SKIP_COLD and start is not None
        try:
            r = steady_state(params, method=method, start=start,
                             with_stability=(mode == "all"), cold=not skip)
            if skip and not r.converged:
                r = dataclasses.replace(r, message=(
                    "no lunar rotation continued from the neighbours, and the cold search found "
                    "none at the point before this one, so it was not run again here "
                    "(samara steady searches this point in full)"))
        except Exception as err:  # a solver crash is a failed point, never a lost one
            msg = " ".join(f"{type(err).__name__}: {err}".split())
            r = _crash(params, method, msg)
        warm = r.warm
        jump = False
        if r.converged and start_index is not None and start_index in solved:
            prev = solved[start_index]
            change = _changed(prev, r)
            before = steps.get(start_index)
            # against the neighbour's own step where there is one; a chain's first step has
            # none, and only a change beyond FIRST_JUMP counts there
            jump = (change > FIRST_JUMP if before is None
                    else change > JUMP_FACTOR * before + JUMP_FLOOR)
            steps[index] = change
            if jump and mode == "changes":
                if r.stability is None:
                    r = dataclasses.replace(r, stability=stability(params, r))
                if prev.stability is None:  # the other side of the jump too
                    solved[start_index] = dataclasses.replace(
                        prev, stability=stability(prev.params, prev))
        elif r.converged and mode == "changes" and r.stability is None:
            r = dataclasses.replace(r, stability=stability(params, r))  # a chain's first point
        cpu = time.process_time() - cpu
        if r.converged:
            solved[index] = r
        elif not r.warm and r.status != Status.UNSTABLE:  # no lunar rotation at all (a stable
            barren[index] = skipped + 1 if skip else 0     # state may follow unstable ones)
        out.append(SweepPoint(index, _compact(r), start_index if warm else None, jump, cpu,
                              start_index))
        if skip and not r.converged:
            unsearched.append((len(out) - 1, index, params))
        elif r.converged and unsearched and neighbours and unsearched[-1][1] == neighbours[0]:
            _back_fill(method, mode, unsearched, index, solved, came_from, out)
            unsearched = []
        else:   # a point searched in full ends a run of skipped ones
            unsearched = []
    # a neighbour's stability computed after it was recorded (at a jump) goes in its record
    return [dataclasses.replace(pt, result=_compact(solved[pt.index]))
            if pt.index in solved and solved[pt.index].stability is not None
            and pt.result.stability is None else pt for pt in out]


def _back_fill(method: str, mode: str, unsearched: list, found: int, solved: dict,
               came_from: dict, out: list) -> None:
    """Continue backwards from the point `found` (solved just after a run of points that skipped
    the cold search) over that run, nearest first, while the warm Newton converges: a branch
    that comes back within SKIP_COLD points is then found at every point it covers, as a full
    search would have."""
    start_index = found
    for place, index, params in reversed(unsearched):
        cpu = time.process_time()
        try:
            r = steady_state(params, method=method, start=solved[start_index],
                             with_stability=(mode == "all"), cold=False)
        except Exception:  # the point keeps its failed record
            return
        if not r.converged:
            return
        if mode == "changes" and r.stability is None:
            r = dataclasses.replace(r, stability=stability(params, r))
        cpu = out[place].cpu_s + time.process_time() - cpu
        solved[index] = r
        came_from[index] = start_index
        out[place] = SweepPoint(index, _compact(r), start_index,
                                _changed(solved[start_index], r) > FIRST_JUMP, cpu, start_index)
        start_index = index


def _crash(params, method: str, message: str) -> SteadyResult:
    """A failed result for a point whose solve raised (no numbers)."""
    spin, sink = first_guess_rates(params)
    q = start_from(params, spin=spin, sink=sink)
    nan = math.nan
    return SteadyResult(method=method, name=params.name, converged=False, status=Status.ERROR,
                        message=message, q=q, sink_rate=nan, spin_rate=nan, cone_angle=nan,
                        phi_angle=nan, flap_angle=nan, tip_twist=nan, tip_alpha=nan,
                        cord_tensions=np.full(4, nan), inflow=nan, thrust=nan,
                        normal_force_z1=nan, branch="", iterations=0, nfev=0,
                        residual_norm=math.inf, wall_s=0.0, params=params)


def execute(plans: Sequence[SweepPlan], *, workers=None, dask_address=None,
            progress: ProgressArg = None, label: str = "sweep") -> list[SweepResult]:
    """Run the chunks of all plans (serially, on local processes or on Dask); one result each.

    Stopped by Ctrl-C or a stop signal (KeyboardInterrupt, Terminated), or by a lost worker
    (WorkerLost), the exception is raised again saying how many points were solved, with
    `partial`: one SweepResult a plan of the chunks that finished."""
    t0 = time.perf_counter()
    tasks, owners = [], []
    for pi, plan in enumerate(plans):
        for chain in plan.chunks:
            tasks.append((plan.method, plan.stability,
                          tuple((i, nb, plan.params[i]) for i, nb in chain), plan.start_q))
            owners.append(pi)
    total = sum(len(t[2]) for t in tasks)
    results: list[Any] = [None] * len(tasks)
    n = default_workers() if workers is None else int(workers)
    if dask_address is None and n < 1:
        raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
    n = min(n, len(tasks))
    backend = "dask" if dask_address is not None else "serial" if n <= 1 else "processes"
    n_workers = 1 if backend == "serial" else n
    try:
        with Progress(total, label, unit="pt", progress=progress) as bar:
            failed = [0]

            def done(k, res):
                results[k] = res
                failed[0] += sum(1 for pt in res if not pt.result.converged)
                bar.advance(len(res), f"{failed[0]} failed")

            if backend == "dask":
                n_workers = run_on_dask(run_chunk, tasks, dask_address, done)
            elif backend == "serial":
                for k, task in enumerate(tasks):
                    done(k, run_chunk(task))
            else:
                n_workers = run_on_pool(run_chunk, tasks, n, done, plans[0].params[0])
    except STOPS as err:  # the chunks that finished are kept
        partial = _results(plans, results, owners, backend, n_workers,
                           time.perf_counter() - t0, complete=False)
        solved = sum(r.n_points for r in partial)
        new, name = restated(err, f"after {solved} of {total} points")
        new.partial = [dataclasses.replace(r, stopped=f"{name} after {solved} of {total} "
                                           "points") for r in partial]
        raise new from None
    return _results(plans, results, owners, backend, n_workers, time.perf_counter() - t0)


def _results(plans, results, owners, backend: str, n_workers: int, wall: float, *,
             complete: bool = True) -> list[SweepResult]:
    """One SweepResult a plan from the chunks' results (None: a chunk not finished)."""
    out = []
    for pi, plan in enumerate(plans):
        points: list[Any] = [None] * plan.n_points
        for k, res in enumerate(results):
            if owners[k] == pi and res is not None:
                for pt in res:
                    points[pt.index] = pt
        if not complete:
            points = [pt for pt in points if pt is not None]
        out.append(SweepResult(plan.name, plan.source, plan.overrides, plan.method, plan.keys,
                               plan.values, plan.shape, tuple(points), plan.title,
                               plan.chunk_points, backend, n_workers, wall, plan.start_value,
                               plan.stability, planned=None if complete else plan.n_points))
    return out


__all__ = ["SweepPoint", "SweepResult", "execute", "run_chunk"]
