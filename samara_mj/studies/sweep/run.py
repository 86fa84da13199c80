"""Running a sweep: the chains of the continuation, serially, on local processes or on Dask.

Each chain walks its points warm-started from a neighbour, so it follows the branch its start is
on. A warm Newton that fails (the branch ended at a fold) falls back to the cold branch search,
which answers with the stable state a release reaches: the point is then a jump, and so is a warm
point whose spin or sink moved far more than its neighbours' did. A jump is never joined to its
neighbour in the plot, and the stability is computed there (mode "changes"), at every point (mode
"all"), or nowhere (mode "none").

Results cross process boundaries as :class:`SweepPoint` records holding SI SteadyResults; units
are converted only when the sweep is written (:mod:`samara_mj.studies.sweep.write`).
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from samara_mj.core.lunar import first_guess_rates, start_from
from samara_mj.core.progress import Progress, ProgressArg
from samara_mj.core.status import Status
from samara_mj.steady import SteadyResult, paper, stability, steady_state

from .plan import SweepPlan

#: a warm point whose relative change of spin or sink exceeds this many times the change its
#: neighbour had (plus JUMP_FLOOR) is a jump to another branch
JUMP_FACTOR, JUMP_FLOOR = 5.0, 0.02
#: a chain's first step (no step before it to compare with) is a jump beyond this change
FIRST_JUMP = 0.25
#: how long to wait for a Dask cluster to answer or to have a worker, s
DASK_TIMEOUT = 20.0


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
    time of the sweep.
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

    @property
    def n_points(self) -> int:
        return len(self.points)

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
        """A column shaped like the grid (`shape`)."""
        return self.column(attr).reshape(self.shape)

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
    (the first point of the chain too), or cold.
    """
    method, mode, items, chain_start = task
    solved: dict[int, SteadyResult] = {}
    came_from: dict[int, int | None] = {}
    steps: dict[int, float] = {}  # flat index -> relative change from its own warm start
    out = []
    for index, neighbours, params in items:
        start_index = next((n for n in neighbours if n in solved), None)
        if start_index is None and neighbours:
            start_index = came_from.get(neighbours[0])
            while start_index is not None and start_index not in solved:
                start_index = came_from.get(start_index)
        start = solved.get(start_index) if start_index is not None else chain_start
        came_from[index] = neighbours[0] if neighbours else None
        cpu = time.process_time()
        try:
            r = steady_state(params, method=method, start=start,
                             with_stability=(mode == "all"))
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
        out.append(SweepPoint(index, _compact(r), start_index if warm else None, jump, cpu,
                              start_index))
    # a neighbour's stability computed after it was recorded (at a jump) goes in its record
    return [dataclasses.replace(pt, result=_compact(solved[pt.index]))
            if pt.index in solved and solved[pt.index].stability is not None
            and pt.result.stability is None else pt for pt in out]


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


def default_workers() -> int:
    """min(2, CPUs): the local default."""
    return max(1, min(2, os.cpu_count() or 1))


def _mp_context():
    """fork where it is safe (Linux, no other threads: cheap, inherits the compiled kernels),
    else spawn."""
    methods = multiprocessing.get_all_start_methods()
    if sys.platform.startswith("linux") and "fork" in methods and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


def worker_init() -> None:
    """In a pool worker: die with the parent (Linux PR_SET_PDEATHSIG), leave SIGINT to the
    parent (which stops the pool), and take SIGTERM's default."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
            if os.getppid() == 1:  # the parent died before prctl took effect
                os._exit(1)
        except OSError:  # pragma: no cover - another libc
            pass


def _warm_up(params) -> None:
    """Compile (or load from numba's cache) the kernels in this process before forking workers,
    so that they inherit them instead of each loading its own."""
    try:
        spin, sink = first_guess_rates(params)
        paper.system(params).residual(start_from(params, spin=spin, sink=sink))
    except Exception:  # an optimisation only: the workers compile what they need
        pass


def process_pool(n: int, first_params=None) -> cf.ProcessPoolExecutor:
    """A pool of n local worker processes that die with this one (every command's pool)."""
    ctx = _mp_context()
    if first_params is not None and ctx.get_start_method() == "fork":
        _warm_up(first_params)
    return cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=worker_init)


def shutdown(pool: cf.ProcessPoolExecutor) -> None:
    """Stop a pool now: queued work cancelled, workers terminated (on an error or a signal)."""
    procs = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=2)
        if proc.is_alive():
            proc.kill()


def dask_client(address):
    """A Dask distributed Client for `address` (or the Client given), checked to answer and to
    have a worker within DASK_TIMEOUT s; ValueError naming --dask otherwise."""
    try:
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - depends on the environment
        raise ValueError("--dask needs dask.distributed: pip install 'samara_mj[dask]'") from None
    if not isinstance(address, str):
        return address, False
    text = address.strip()
    host, _, port = text.rpartition(":") if "://" not in text else text.split("://", 1)[1].rpartition(":")
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--dask {address!r}: expected HOST:PORT with a port from 1 to 65535")
    try:
        client = Client(text, timeout=f"{DASK_TIMEOUT:g}s")
    except Exception as err:
        raise ValueError(f"--dask {address}: cannot reach a Dask scheduler "
                         f"({type(err).__name__}: {' '.join(str(err).split())[:160]})") from None
    try:
        client.wait_for_workers(1, timeout=DASK_TIMEOUT)
    except Exception:
        client.close()
        raise ValueError(f"--dask {address}: the scheduler has no workers (waited "
                         f"{DASK_TIMEOUT:g} s)") from None
    return client, True


def _run_dask(tasks, address, done) -> int:
    """Run the tasks on a Dask distributed cluster; returns the number of workers seen."""
    from dask.distributed import as_completed

    client, own = dask_client(address)
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        futures = client.map(run_chunk, tasks, pure=False)
        index = {f.key: k for k, f in enumerate(futures)}
        for fut in as_completed(futures):
            done(index[fut.key], fut.result())
        return n_workers
    finally:
        if own:
            client.close()


def execute(plans: Sequence[SweepPlan], *, workers=None, dask_address=None,
            progress: ProgressArg = None, label: str = "sweep") -> list[SweepResult]:
    """Run the chunks of all plans (serially, on local processes or on Dask); one result each."""
    t0 = time.perf_counter()
    tasks, owners = [], []
    for pi, plan in enumerate(plans):
        for chain in plan.chunks:
            tasks.append((plan.method, plan.stability,
                          tuple((i, nb, plan.params[i]) for i, nb in chain), plan.start_q))
            owners.append(pi)
    total = sum(len(t[2]) for t in tasks)
    results: list[Any] = [None] * len(tasks)
    with Progress(total, label, unit="pt", progress=progress) as bar:
        failed = [0]

        def done(k, res):
            results[k] = res
            failed[0] += sum(1 for pt in res if not pt.result.converged)
            bar.advance(len(res), f"{failed[0]} failed")

        if dask_address is not None:
            backend, n_workers = "dask", _run_dask(tasks, dask_address, done)
        else:
            n = default_workers() if workers is None else int(workers)
            if n < 1:
                raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
            n = min(n, len(tasks))
            if n <= 1:
                backend, n_workers = "serial", 1
                for k, task in enumerate(tasks):
                    done(k, run_chunk(task))
            else:
                backend, n_workers = "processes", n
                pool = process_pool(n, plans[0].params[0])
                try:
                    futs = {pool.submit(run_chunk, task): k for k, task in enumerate(tasks)}
                    for fut in cf.as_completed(futs):
                        done(futs[fut], fut.result())
                except BaseException:
                    shutdown(pool)
                    raise
                pool.shutdown(wait=True)
    wall = time.perf_counter() - t0
    out = []
    for pi, plan in enumerate(plans):
        points: list[Any] = [None] * plan.n_points
        for k, res in enumerate(results):
            if owners[k] == pi:
                for pt in res:
                    points[pt.index] = pt
        out.append(SweepResult(plan.name, plan.source, plan.overrides, plan.method, plan.keys,
                               plan.values, plan.shape, tuple(points), plan.title,
                               plan.chunk_points, backend, n_workers, wall, plan.start_value,
                               plan.stability))
    return out


__all__ = ["DASK_TIMEOUT", "SweepPoint", "SweepResult", "dask_client", "default_workers",
           "execute", "process_pool", "run_chunk", "shutdown", "worker_init"]
