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

import itertools
import math
import time
from dataclasses import dataclass
from typing import Callable, Iterable

import mujoco
import numba
import numpy as np
from mujoco.batch import Batch

from samara_mj.core.params import Params
from samara_mj.core.progress import Progress, ProgressArg
from samara_mj.core.status import Status
from samara_mj.core.threads import default_threads
from samara_mj.mj import callback
from samara_mj.mj.stepping import BAD_STATE, collect_warnings

from samara_mj.core.wind import W_SIZE

from .air import blow
from .detect import K, K_SIZE, advance, new_track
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


#: what :func:`_triage` found of a drop at a sample (bits of its flag)
BAD, LANDED, REVOLUTION, STOP = 1, 2, 4, 8


@numba.njit(cache=True, error_model="numpy")
def _triage(active, before, sim_time, track, warning, bad_warnings, grounded, t_stop, steps,
            max_steps, substeps, flags):
    """After a sample step of the drops `active` (k,): counts their steps and sets flags[j]
    (k,) to the BAD, LANDED, REVOLUTION and STOP bits of drop active[j]; returns how many drops
    have a flag. before (k,) : each drop's time before the step, s; sim_time (n,), track (n,
    K_SIZE), warning (n, mjNWARN, 2), grounded, t_stop (s), steps, max_steps (n,) : per slot.
    Compiled, because the threads wait while this runs once a sample."""
    flagged = 0
    for j in range(active.shape[0]):
        i = active[j]
        steps[i] += substeps
        now = sim_time[i]
        bad = now < before[j] or track[i, K.BAD] != 0.0
        for w in bad_warnings:
            bad |= warning[i, w, 1] > 0
        f = 0
        if bad:
            f = BAD | STOP
        elif grounded[i] and track[i, K.Z] <= 0.0:
            f = LANDED | STOP
        elif track[i, K.REV] != 0.0:
            f = REVOLUTION
        if now >= t_stop[i] or steps[i] >= max_steps[i]:
            f |= STOP
        flags[j] = f
        flagged += f != 0
    return flagged


def run_batch(cases: Iterable[DropCase], *, nthread: int | None = None,
              progress: ProgressArg = None, persistent: bool = False,
              slots: int | None = None,
              on_result: Callable[[int, DropResult], None] | None = None,
              total: int | None = None) -> list[DropResult]:
    """Run the drops `cases` together; returns their results in order.

    cases : a sequence of DropCase, or any iterable of them (a generator that plans each drop
        when a slot takes it) with `slots` given: its cases are then checked as they are taken,
        and `total`, how many it will give where that is known, is what the progress counts
        to. nthread : threads stepping the drops (default: the cores this process may use; 1
        steps them one after another in this thread). progress : see
        :mod:`samara_mj.core.progress` (counts finished drops). persistent : one MjData per drop
        instead of one per thread (more memory; the results are the same). slots : how many
        drops are in flight at once (default all); a finished drop's slot takes the next case,
        so memory stays bounded and every thread stays busy to the end. on_result : called with
        (the case's index, its result) as each drop finishes, before the progress is told: what
        finished is the caller's even when the batch is stopped later (Ctrl-C, a stop signal),
        which ends it without a return.

    A result's ``wall_s`` is the wall time of the batch until that drop finished.
    """
    if hasattr(cases, "__len__"):
        cases = list(cases)
        if not cases:
            raise ValueError("cases: no drops to run")
        for i, c in enumerate(cases):
            _check(i, c, cases[0])
        n: int | None = len(cases)
        source = iter(cases)
    else:
        if slots is None:
            raise ValueError("slots: needed when the cases are not a sequence")
        source = iter(cases)
        head = next(source, None)
        if head is None:
            raise ValueError("cases: no drops to run")
        _check(0, head, head)
        source = itertools.chain([head], source)
        n = total
    if nthread is None:
        nthread = default_threads()
    if not (isinstance(nthread, int) and nthread >= 1):
        raise ValueError(f"nthread: must be a whole number >= 1, got {nthread!r}")
    if slots is not None and not (isinstance(slots, int) and slots >= 1):
        raise ValueError(f"slots: must be a whole number >= 1, got {slots!r}")
    k = n if slots is None else slots if n is None else max(1, min(slots, n))
    taken = enumerate(source)
    i0, c0 = next(taken)
    first_case = c0
    flights: dict[int, Flight] = {}
    results: dict[int, DropResult] = {}
    first = _flight(first_case)
    batch = Batch(first.model, k, nthread=min(nthread, k), persistent=persistent)
    track = np.zeros((k, K_SIZE))
    winds = np.zeros((k, W_SIZE))
    owner = np.full(k, -1, dtype=np.int64)  # the case each slot flies
    steps = np.zeros(k, dtype=np.int64)
    max_steps = np.zeros(k, dtype=np.int64)
    t_stop = np.zeros(k)
    grounded = np.zeros(k, dtype=bool)
    windy = np.zeros(k, dtype=bool)
    models: list = [first.model] * k
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    queue = itertools.chain([(i0, c0)], taken)

    def load(slot: int) -> bool:
        """Start the next case in `slot`; False when there is none."""
        i, c = next(queue, (None, None))
        if i is None:
            owner[slot] = -1
            return False
        _check(i, c, first_case)
        f = first if i == 0 else _flight(c)
        flights[i] = f
        track[slot] = new_track([[c.params.body_mass, c.params.tip_mass]])[0]
        winds[slot] = 0.0
        data = mujoco.MjData(f.model)
        f.start(data, track, slot, winds)
        mujoco.mj_getState(f.model, data, batch.state[slot], spec)
        models[slot] = f.model
        owner[slot], steps[slot], max_steps[slot] = i, 0, f.max_steps
        t_stop[slot] = f.options.duration - 1e-12
        grounded[slot] = f.options.stop_at_ground
        windy[slot] = f.wind is not None
        return True

    for slot in range(k):
        load(slot)
    batch.set_models(models)
    qpos, qvel, user = batch.bind("qpos"), batch.bind("qvel"), batch.bind("userdata")
    sim_time, ten_length = batch.bind("time"), batch.bind("ten_length")
    substeps, step_dt = first.substeps, first.sample_dt
    active = np.flatnonzero(owner >= 0).astype(np.int64)  # fewer cases than slots: some idle
    finished = 0
    bad_warnings = np.array(_BAD, dtype=np.int64)
    flag_rows = np.empty(k, dtype=np.int64)  # _triage writes every entry it is given
    warnings_seen: list[str] = []
    bar = Progress(n if n is not None else math.nan, f"{n} drops" if n is not None else "drops",
                   unit="drop", progress=progress if n is not None or callable(progress) else False)
    wall0 = time.perf_counter()
    try:
        with callback.installed(), collect_warnings(warnings_seen):
            while active.size:
                every = active.size == k  # None steps them all, without checking the ids
                before = sim_time.copy() if every else sim_time[active]
                if windy.any():
                    blown = active[windy[active]]
                    if blown.size:
                        blow(qpos, user, blown, step_dt, winds)
                batch.step(None if every else active, nstep=substeps)
                advance(qpos, qvel, user, active, step_dt, track)
                flags = flag_rows[:active.size]
                if not _triage(active, before, sim_time, track, batch.warning, bad_warnings,
                               grounded, t_stop, steps, max_steps, substeps, flags):
                    continue
                for j in np.flatnonzero(flags & (BAD | LANDED | REVOLUTION)):
                    slot = active[j]
                    f = flights[owner[slot]]
                    f.steps = int(steps[slot])
                    if flags[j] & BAD:
                        f.t = float(before[j])
                        f.blew_up(f.t, _what(batch.warning[slot]))
                    elif flags[j] & LANDED:
                        f.landed(float(sim_time[slot]), track[slot])
                    else:
                        f.sampled(float(sim_time[slot]), track[slot], ten_length[slot])
                    if not f.running:
                        flags[j] |= STOP
                stop = (flags & STOP) != 0
                if not stop.any():
                    continue
                refilled = False
                for slot in active[stop]:
                    i = owner[slot]
                    f = flights[i]
                    if f.status not in (Status.DIVERGED, Status.GROUND):
                        f.t, f.steps = float(sim_time[slot]), int(steps[slot])
                    results[i] = f.result(time.perf_counter() - wall0, qpos[slot], qvel[slot])
                    del flights[i]  # its model and state are no longer needed
                    finished += 1
                    if on_result is not None:
                        on_result(i, results[i])
                    refilled |= load(slot)
                bar.set(finished)
                if refilled:
                    batch.set_models(models)
                active = np.flatnonzero(owner >= 0).astype(np.int64)
    except KeyboardInterrupt:
        of = f" of {n}" if n is not None else ""
        raise KeyboardInterrupt(f"interrupted with {finished}{of} drops finished") from None
    finally:
        bar.close()
    return [results[i] for i in range(len(results))]


def _check(i: int, case, first) -> None:
    """TypeError for a case that is not a DropCase, ValueError for one whose steps differ from
    the first case's (a batch steps its drops together)."""
    if not isinstance(case, DropCase):
        raise TypeError(f"cases[{i}]: expected a DropCase, got {type(case).__name__}")
    dt, sample_dt = first.options.dt, first.options.sample_dt
    if case.options.dt != dt or case.options.sample_dt != sample_dt:
        raise ValueError(f"cases[{i}]: dt {case.options.dt:g} s and sample_dt "
                         f"{case.options.sample_dt:g} s differ from the first case's ({dt:g}, "
                         f"{sample_dt:g}); a batch steps its drops together")


def _flight(case: DropCase) -> Flight:
    return Flight(case.params, case.options, case.start_q, carrier=case.carrier, wind=case.wind)


def _what(warning: np.ndarray) -> str:
    """MuJoCo's words for the bad state one drop's warning counters (mjNWARN, 2) report."""
    for w in _BAD:
        if warning[w, 1]:
            return _WHAT[w]
    return "non-finite state"


__all__ = ["DropCase", "default_threads", "run_batch"]
