"""Many drops at once: MuJoCo's batch stepping on every core, one model per drop.

Each drop keeps its own model (its configuration's geometry, masses and cords) and carries its
own aerodynamics in its userdata, so the one process-global passive callback serves them all;
:class:`mujoco.batch.Batch` steps the drops on a thread pool between sample steps, and the same
compiled detection pass as a single drop (:func:`samara_mj.sim.detect.advance`) updates every
drop's track. A drop that finishes (lunar rotation, its duration, a blow-up) leaves the set that
is stepped. The results are bit-identical to :func:`samara_mj.sim.drop.run_drop` of each drop
alone, at any thread count.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np
from mujoco.batch import Batch

from samara_mj.core.params import Params
from samara_mj.core.progress import Progress, ProgressArg
from samara_mj.core.status import Status
from samara_mj.mj import callback
from samara_mj.mj.stepping import BAD_STATE, collect_warnings

from samara_mj.core.wind import W_SIZE

from .air import blow
from .detect import K, advance, new_track
from .drop import DropOptions, DropResult, Flight
from .scenarios import Carrier


@dataclass(frozen=True)
class DropCase:
    """One drop of a batch: a configuration, its options and optionally a start state.

    params : the configuration. options : the drop's options; every case of a batch must share
    ``dt`` and ``sample_dt`` (they are stepped together). start_q : release at this
    lunar-rotation state (11,) instead of the scenario's. carrier, wind : the carrier's release
    and the air (see :class:`samara_mj.sim.drop.Flight`).
    """

    params: Params
    options: DropOptions = DropOptions()
    start_q: np.ndarray | None = None
    carrier: Carrier | None = None
    wind: np.ndarray | None = None


_BAD = tuple(int(w) for w in BAD_STATE)
_WHAT = {int(mujoco.mjtWarning.mjWARN_BADQPOS): "MuJoCo: Nan, Inf or huge value in QPOS",
         int(mujoco.mjtWarning.mjWARN_BADQVEL): "MuJoCo: Nan, Inf or huge value in QVEL",
         int(mujoco.mjtWarning.mjWARN_BADQACC): "MuJoCo: Nan, Inf or huge value in QACC"}


def default_threads() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - platforms without affinity
        return os.cpu_count() or 1


def run_batch(cases: Sequence[DropCase], *, nthread: int | None = None,
              progress: ProgressArg = None, persistent: bool = False) -> list[DropResult]:
    """Run the drops `cases` together; returns their results in order.

    nthread : threads stepping the drops (default: the cores this process may use; 1 steps
        them one after another in this thread). progress : see :mod:`samara_mj.core.progress`
        (counts finished drops). persistent : one MjData per drop instead of one per thread
        (more memory; the results are the same).

    A result's ``wall_s`` is the wall time of the whole batch, shared by its drops.
    """
    cases = list(cases)
    if not cases:
        raise ValueError("cases: no drops to run")
    for i, c in enumerate(cases):
        if not isinstance(c, DropCase):
            raise TypeError(f"cases[{i}]: expected a DropCase, got {type(c).__name__}")
    dt, sample_dt = cases[0].options.dt, cases[0].options.sample_dt
    for i, c in enumerate(cases):
        if c.options.dt != dt or c.options.sample_dt != sample_dt:
            raise ValueError(f"cases[{i}]: dt {c.options.dt:g} s and sample_dt "
                             f"{c.options.sample_dt:g} s differ from the first case's ({dt:g}, "
                             f"{sample_dt:g}); a batch steps its drops together")
    if nthread is None:
        nthread = default_threads()
    if not (isinstance(nthread, int) and nthread >= 1):
        raise ValueError(f"nthread: must be a whole number >= 1, got {nthread!r}")
    flights = [Flight(c.params, c.options, c.start_q, carrier=c.carrier, wind=c.wind)
               for c in cases]
    n = len(flights)
    batch = Batch(flights[0].model, n, nthread=min(nthread, n), persistent=persistent)
    batch.set_models([f.model for f in flights])
    track = new_track([[c.params.body_mass, c.params.tip_mass] for c in cases])
    winds = np.zeros((n, W_SIZE))
    windy = np.array([i for i, f in enumerate(flights) if f.wind is not None], dtype=np.int64)
    grounded = np.array([f.options.stop_at_ground for f in flights])
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    for i, f in enumerate(flights):
        data = mujoco.MjData(f.model)
        f.start(data, track, i, winds)
        mujoco.mj_getState(f.model, data, batch.state[i], spec)
    qpos, qvel, user = batch.bind("qpos"), batch.bind("qvel"), batch.bind("userdata")
    sim_time, ten_length = batch.bind("time"), batch.bind("ten_length")
    substeps, step_dt = flights[0].substeps, flights[0].sample_dt
    # the drops' clocks, step counts and limits as arrays: a drop needs Python only when a
    # revolution completes or something went wrong
    steps = np.zeros(n, dtype=np.int64)
    max_steps = np.array([f.max_steps for f in flights], dtype=np.int64)
    t_stop = np.array([f.options.duration - 1e-12 for f in flights])
    active = np.arange(n, dtype=np.int64)
    left = n
    warnings_seen: list[str] = []
    bar = Progress(n, f"{n} drops", unit="drop", progress=progress)
    wall0 = time.perf_counter()
    try:
        with callback.installed(), collect_warnings(warnings_seen):
            while active.size:
                before = sim_time[active]
                if windy.size:
                    blow(qpos, user, np.intersect1d(windy, active), step_dt, winds)
                batch.step(active, nstep=substeps)
                advance(qpos, qvel, user, active, step_dt, track)
                steps[active] += substeps
                now = sim_time[active]
                bad = ((now < before) | (track[active, K.BAD] != 0.0)
                       | (batch.warning[active][:, _BAD, 1].sum(axis=1) > 0))
                landed = ~bad & grounded[active] & (track[active, K.Z] <= 0.0)
                stop = bad | landed | (now >= t_stop[active]) | (steps[active] >= max_steps[active])
                for k in np.flatnonzero(bad | landed | (track[active, K.REV] != 0.0)):
                    i = active[k]
                    f = flights[i]
                    f.steps = int(steps[i])
                    if bad[k]:
                        f.t = float(before[k])
                        f.blew_up(f.t, _what(batch.warning[i]))
                    elif landed[k]:
                        f.landed(float(now[k]), track[i])
                    else:
                        f.sampled(float(now[k]), track[i], ten_length[i])
                    stop[k] |= not f.running
                if stop.any():
                    for i in active[stop]:
                        f = flights[i]
                        if f.status not in (Status.DIVERGED, Status.GROUND):
                            f.t, f.steps = float(sim_time[i]), int(steps[i])
                    left -= int(stop.sum())
                    bar.set(n - left)
                    active = active[~stop]
    except KeyboardInterrupt:
        raise KeyboardInterrupt(f"interrupted with {n - left} of {n} drops finished") from None
    finally:
        bar.close()
    wall = time.perf_counter() - wall0
    return [f.result(wall, qpos[i], qvel[i]) for i, f in enumerate(flights)]


def _what(warning: np.ndarray) -> str:
    """MuJoCo's words for the bad state one drop's warning counters (mjNWARN, 2) report."""
    for w in _BAD:
        if warning[w, 1]:
            return _WHAT[w]
    return "non-finite state"


__all__ = ["DropCase", "default_threads", "run_batch"]
