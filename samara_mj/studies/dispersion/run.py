"""Running a dispersion study: every sample's drop through the batch path, here or on Dask, or
every sample's steady state by continuation from the nominal one (the fast path).

Drops run in chunks, each a one-thread :func:`samara_mj.sim.batch.run_batch`: in this process,
on a pool of local worker processes (one per core), or one chunk per Dask task. A batched drop is
bit-identical to the same drop alone, and every sample is fixed by the seed and its index, so
the results do not depend on the chunking, the worker count or where the chunks run.

The samples are planned as their drops are sent (a study of 100,000 samples starts at once), and
a study that is stopped (Ctrl-C, a stop signal) or loses a worker keeps every drop that finished:
in this process the batch hands each drop back as it finishes; a task of the local pool is one
drop unless ``chunk`` says otherwise, so a stop loses only the drops in flight.

Results are SI :class:`SampleResult` records; units are converted when the study is written.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
import time
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from samara_mj.core.progress import Progress, ProgressArg
from samara_mj.core.status import Status
from samara_mj.sim.batch import DropCase, default_threads, run_batch
from samara_mj.sim.drop import DropResult
from samara_mj.steady import steady_state
from samara_mj.studies.parallel import run_on_dask, run_on_pool
from samara_mj.studies.stops import STOPS, restated

from .keys import METHODS
from .plan import Sample, Study, sample_maker

#: drops per chunk (a Dask task): many, so that a task's overhead is small against its drops
DEFAULT_CHUNK = 64
#: drops in flight at once per thread: a finished drop's slot takes the next, so every thread
#: stays busy to the end and memory stays bounded (about 0.3 MB a drop)
SLOTS_PER_THREAD = 8
#: drops per task of the local process pool: one, so that a study that is stopped keeps every
#: drop that finished (the drops a worker has not handed back are lost with it) and the workers'
#: load is balanced to the end; a batch of several slots steps its drops a few per cent faster
LOCAL_CHUNK = 1


@dataclass(frozen=True)
class SampleResult:
    """One sample's outcome (SI).

    reached : lunar rotation reached (method "drop"), or a converged, stable steady state
    (method "steady"). status : the drop's or the steady solve's Status (ERROR for a sample
    whose configuration is invalid); message : its line. reason : why not, one word ("" when reached): tumble, wobble, settling,
    ground, diverged, invalid (the sample's configuration), no_state, unstable. time_to_steady
    s, altitude_lost m (release to lunar rotation, or to the end), sink_rate m/s, spin_rate rad/s,
    cone_angle rad (whole-revolution means at lunar rotation; the steady state on the fast path),
    drift (vx, vy) m/s of the c.g. over the last window, max_tension N, sim_time s.
    revolutions : whole revolutions the wing completed; last_cone : the centerbody's angle from
    the vertical over the last of them, rad (None before one; how far off a tumbling sample
    ends).
    """

    index: int
    values: Mapping[str, float]
    reached: bool
    status: Status
    reason: str
    message: str
    time_to_steady: float | None = None
    altitude_lost: float | None = None
    sink_rate: float | None = None
    spin_rate: float | None = None
    cone_angle: float | None = None
    drift: tuple[float, float] | None = None
    max_tension: float | None = None
    sim_time: float = 0.0
    revolutions: int = 0
    last_cone: float | None = None

    def within(self, budget: float | None) -> bool | None:
        """Whether lunar rotation came within `budget` m of altitude (None: no budget)."""
        if budget is None:
            return None
        return bool(self.reached and self.altitude_lost is not None
                    and self.altitude_lost <= budget)


@dataclass(frozen=True)
class Agreement:
    """The fast path checked against drops on the samples both ran: the largest relative
    difference of sink and spin and the largest cone difference (rad), over `n` samples."""

    n: int
    sink: float
    spin: float
    cone: float
    indices: tuple[int, ...]


@dataclass(frozen=True)
class DispersionResult:
    """A study and its samples' results; backend "serial", "processes", "dask" or "steady"; wall_s s.

    stopped : "" for a whole study; for one stopped by a signal or a lost worker, which and when
    (e.g. "SIGTERM after 412 of 1000 samples"): `results` then holds the samples that finished,
    in order.
    """

    study: Study
    method: str
    results: tuple[SampleResult, ...]
    backend: str
    workers: int
    wall_s: float
    agreement: Agreement | None = None
    stopped: str = ""


def _stopped(err: BaseException, partial: DispersionResult) -> BaseException:
    """The stop's exception again (KeyboardInterrupt, Terminated or WorkerLost, so that it
    unwinds and exits as before), saying how far the study came, with the finished samples as
    its `partial` (a DispersionResult) for the caller to write."""
    where = f"after {len(partial.results)} of {partial.study.n} samples"
    new, name = restated(err, where)
    new.partial = dataclasses.replace(partial, stopped=f"{name} {where}")
    return new


def from_drop(sample: Sample, r: DropResult) -> SampleResult:
    """A sample's result from its drop."""
    return SampleResult(
        index=sample.index, values=dict(sample.values), reached=r.converged, status=r.status,
        reason=r.reason, message=r.message, time_to_steady=r.time_to_steady,
        altitude_lost=r.altitude_lost if r.converged else None, sink_rate=r.sink_rate, spin_rate=r.spin_rate,
        cone_angle=r.cone_angle, drift=r.drift_velocity if r.converged else None,
        max_tension=r.max_tension, sim_time=r.sim_time, revolutions=len(r.revolutions),
        last_cone=float(r.revolutions[-1][3]) if r.revolutions else None)


def _invalid(sample: Sample) -> SampleResult:
    return SampleResult(index=sample.index, values=dict(sample.values), reached=False,
                        status=Status.ERROR, reason="invalid", message=sample.error)


def run_cases(cases: Sequence[DropCase]) -> list[DropResult]:
    """One chunk's drops in one batch on one thread (a Dask task; top level, so it pickles)."""
    return run_batch(cases, nthread=1, progress=False, slots=SLOTS_PER_THREAD)


def run_study(study: Study, *, method: str = "drop", workers: int | None = None,
              dask=None, chunk: int | None = None, check: int = 8,
              with_stability: bool = False, progress: ProgressArg = None) -> DispersionResult:
    """Run every sample of `study`.

    method : "drop" (every sample dropped) or "steady" (the fast path: each sample's steady
        state, continued from the nominal one; only where just the configuration varies).
    workers : local worker processes, each stepping its chunks in a 1-thread batch (default
        the cores this process may use; 1 runs the study in this process). Processes, not the
        batch's threads: processes have no serial part between sample steps, and they scale at
        least as well (``benchmarks/batch.py`` times both). dask : a Dask scheduler address
        (or Client) to run the chunks on instead. chunk : drops per chunk (default: one batch
        in this process with one worker, its drops planned as its slots free up; LOCAL_CHUNK
        per task of a local pool; DEFAULT_CHUNK per Dask task).

    A study stopped by Ctrl-C or a stop signal raises KeyboardInterrupt or Terminated, and one
    that loses a worker WorkerLost, each with `partial`: a DispersionResult of the samples that
    finished (its ``stopped`` says what happened and when).
    check : on the fast path, drop this many samples too and report how they agree.
    with_stability : on the fast path, the stability of each sample's state (about 0.1 s each).
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    if chunk is not None and not (isinstance(chunk, int) and chunk >= 1):
        raise ValueError(f"chunk: expected a whole number >= 1, got {chunk!r}")
    t0 = time.perf_counter()
    results: list[SampleResult | None] = [None] * study.n
    if method == "steady":
        if not study.tolerance_only:
            raise ValueError("method steady: only a study that varies the configuration alone "
                             "(no release or wind key, no tumble) has a steady answer per sample;"
                             " drop the samples instead")
        try:
            _steady(study, results, with_stability, progress)
            agreement = _check(study, results, check, workers) if check > 0 else None
        except STOPS as err:  # keep what was solved
            finished = tuple(r for r in results if r is not None)
            raise _stopped(err, DispersionResult(study, method, finished, "steady", 1,
                                                 time.perf_counter() - t0)) from None
        return DispersionResult(study, method, tuple(results), "steady", 1,
                                time.perf_counter() - t0, agreement)
    n_workers = default_threads() if workers is None else int(workers)
    if dask is None and n_workers < 1:
        raise ValueError(f"workers: expected a whole number >= 1, got {workers!r}")
    if dask is not None:
        backend, size = "dask", DEFAULT_CHUNK if chunk is None else chunk
    elif n_workers > 1 and study.n > (LOCAL_CHUNK if chunk is None else chunk):
        backend, size = "processes", LOCAL_CHUNK if chunk is None else chunk
        n_workers = min(n_workers, -(-study.n // size))  # at most one a chunk
    else:  # in this process: one batch whose slots refill as drops finish (or the chunks asked)
        backend, size, n_workers = "serial", chunk, 1
    label = f"{study.params.name} dispersion"
    try:
        with Progress(study.n, label, unit="drop", progress=progress) as bar:
            n_workers = _run_drops(backend, study, size, results, n_workers, dask, bar)
    except STOPS as err:  # keep the samples that finished
        finished = tuple(r for r in results if r is not None)
        raise _stopped(err, DispersionResult(study, method, finished, backend, n_workers,
                                             time.perf_counter() - t0)) from None
    return DispersionResult(study, method, tuple(results), backend, n_workers,
                            time.perf_counter() - t0)


def _run_drops(backend: str, study: Study, size: int | None, results: list, n_workers: int,
               dask, bar) -> int:
    """Drop every sample of `study` on the backend in chunks of `size` (None: in one batch
    here), planned as they are sent, filling results[index] as each drop (in this process) or
    each chunk (elsewhere) finishes, so that a stopped study keeps them; a sample whose
    configuration is invalid is recorded as it is planned. Returns the workers used."""
    counts = [0, 0]  # samples finished, of them in lunar rotation
    held: dict = {}  # what was sent and is not yet back: samples (one batch) or chunks
    bar.set(0)

    def record(s: Sample, r: SampleResult, reached: bool) -> None:
        results[s.index] = r
        counts[0] += 1
        counts[1] += reached
        bar.set(counts[0], f"{counts[1]} in lunar rotation")

    def dropped():
        """The samples with a drop, in order, each planned when it is asked for."""
        make = sample_maker(study)
        for i in range(study.n):
            s = make(i)
            if s.case is None:
                record(s, _invalid(s), False)
            else:
                yield s

    def chunks():
        piece: list[Sample] = []
        for s in dropped():
            piece.append(s)
            if len(piece) == size:
                yield piece
                piece = []
        if piece:
            yield piece

    def tasks():
        for k, piece in enumerate(chunks()):
            held[k] = piece
            yield [s.case for s in piece]

    def done(k: int, drops: list[DropResult]) -> None:
        for s, r in zip(held.pop(k), drops):
            record(s, from_drop(s, r), r.converged)

    if backend == "dask":
        return run_on_dask(run_cases, tasks(), dask, done)
    if backend == "processes":
        return run_on_pool(run_cases, tasks(), n_workers, done, study.params)
    if size is None:  # one batch, its cases planned as its slots free up
        def cases():
            for j, s in enumerate(dropped()):
                held[j] = s
                yield s.case

        def handed(j: int, r: DropResult) -> None:
            s = held.pop(j)
            record(s, from_drop(s, r), r.converged)
        planned = cases()
        head = next(planned, None)
        if head is not None:  # (every sample invalid: no drop to run)
            run_batch(itertools.chain([head], planned), nthread=1, slots=SLOTS_PER_THREAD,
                      progress=False, on_result=handed)
        return 1
    for piece in chunks():
        run_batch([s.case for s in piece], nthread=1, slots=SLOTS_PER_THREAD, progress=False,
                  on_result=lambda j, r, c=piece: record(c[j], from_drop(c[j], r), r.converged))
    return 1


def _on_processes(chunks: list[list[DropCase]], n_workers: int, done) -> int:
    """Each chunk of drops as one task (:func:`run_cases`) on a pool of local worker processes
    (at most one per chunk); done(k, drops) with each chunk's results as it finishes. Returns
    the workers used. (Processes, not a batch's threads: see :func:`run_study`.)"""
    return run_on_pool(run_cases, chunks, n_workers, done, chunks[0][0].params)


def _steady(study: Study, out: list, with_stability: bool, progress: ProgressArg) -> None:
    """Each sample's steady state, warm-started from the nominal one, else cold, into
    out[index] as it is solved (so that a stopped study keeps them)."""
    nominal = steady_state(study.params)
    make = sample_maker(study)
    with Progress(study.n, f"{study.params.name} dispersion (steady)", unit="pt",
                  progress=progress) as bar:
        for i in range(study.n):
            s = make(i)
            if s.case is None:
                out[i] = _invalid(s)
                bar.advance()
                continue
            p = s.case.params
            start = nominal if nominal.converged else None
            r = steady_state(p, start=start, with_stability=with_stability)
            stable = r.stability.stable if (with_stability and r.stability is not None) else None
            reached = bool(r.converged and (stable is None or stable))
            reason = "" if reached else ("unstable" if r.converged else "no_state")
            out[i] = SampleResult(
                index=s.index, values=dict(s.values), reached=reached, status=r.status,
                reason=reason, message=r.message,
                sink_rate=r.sink_rate if r.converged else None,
                spin_rate=r.spin_rate if r.converged else None,
                cone_angle=r.cone_angle if r.converged else None,
                max_tension=float(np.max(r.cord_tensions)) if r.converged else None)
            bar.advance()


def _check(study: Study, results: list[SampleResult], n: int,
           workers: int | None) -> Agreement | None:
    """Drop the first n samples with a steady state and compare."""
    make = sample_maker(study)
    picked = [make(r.index) for r in results if r.sink_rate is not None][:n]
    if not picked:
        return None
    n_workers = min(workers or default_threads(), len(picked))
    if n_workers > 1:  # on processes, as the drops of a study
        chunks = [[s.case for s in picked[j::n_workers]] for j in range(n_workers)]
        parts: list = [None] * n_workers
        _on_processes(chunks, n_workers, parts.__setitem__)
        drops = [None] * len(picked)
        for j, part in enumerate(parts):
            drops[j::n_workers] = part
    else:
        drops = run_cases([s.case for s in picked])
    sink = spin = cone = 0.0
    used = []
    for s, d in zip(picked, drops):
        if not d.converged:
            continue
        r = results[s.index]
        sink = max(sink, abs(d.sink_rate - r.sink_rate) / abs(r.sink_rate))
        spin = max(spin, abs(d.spin_rate - r.spin_rate) / abs(r.spin_rate))
        cone = max(cone, abs(d.cone_angle - r.cone_angle))
        used.append(s.index)
    if not used:
        return Agreement(0, math.nan, math.nan, math.nan, ())
    return Agreement(len(used), sink, spin, cone, tuple(used))


__all__ = ["Agreement", "DEFAULT_CHUNK", "LOCAL_CHUNK", "SLOTS_PER_THREAD",
           "DispersionResult", "METHODS", "SampleResult", "from_drop", "run_cases", "run_study"]
