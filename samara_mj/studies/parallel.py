"""Where a study's work runs besides this process: a pool of local worker processes that die
with it, or an existing Dask cluster (sweeps, figures, dispersion studies).

Every wait is bounded. A local worker that dies (the out-of-memory killer's SIGKILL, a crash)
ends the pool's work with :class:`WorkerLost` naming how it died; a Dask peer has DASK_TIMEOUT s
to greet (one that accepts the connection and says nothing, or says something that is not
Dask's protocol, is refused by name), and a Dask study ends with :class:`WorkerLost` once no
task has finished and no worker has answered its scheduler for DASK_TIMEOUT s. The work that
finished before is the caller's: it was handed to ``done`` as it came.
"""
from __future__ import annotations

import concurrent.futures as cf
import ctypes
import itertools
import multiprocessing
import os
import signal
import socket
import struct
import sys
import threading
import time
from typing import Iterable

from samara_mj.core.lunar import first_guess_rates, start_from
from samara_mj.core.progress import note
from samara_mj.core.signals import STOP_SIGNALS
from samara_mj.core.threads import one_thread
from samara_mj.steady import paper

#: seconds to wait for a Dask scheduler (its greeting, its answer) and its first worker; and
#: how long a Dask study waits with no task finished and no worker answering before it ends
DASK_TIMEOUT = 20.0
#: the largest greeting a Dask peer may send first, bytes (Dask's is under 100)
_GREETING_MAX = 1 << 16
#: tasks in flight on a local pool, per worker: the next is queued before a worker frees up
_QUEUED_PER_WORKER = 2


class WorkerLost(RuntimeError):
    """A worker died or stopped answering, and the work it held with it: the message says how
    (one line). A study that catches it sets `partial` to what finished before, for the caller
    to write."""

    partial = None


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
    parent (which stops the pool), and take the default of the other stop signals (a worker has
    nothing of its own to keep: its parent keeps what finished); MuJoCo's batches step on one
    thread (the pool fills the cores)."""
    one_thread()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in STOP_SIGNALS:
        if sig != signal.SIGINT:
            signal.signal(sig, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):  # held since the fork (process_pool): delivered now
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    if sys.platform.startswith("linux"):  # prctl(PR_SET_PDEATHSIG) is Linux's
        try:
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
    """A pool of n local worker processes that die with this one (every command's pool).

    Forked workers are started here, with the stop signals held until :func:`worker_init` has
    given them their defaults: a SIGTERM to the whole process group at that moment would
    otherwise find the parent's handler in them."""
    ctx = _mp_context()
    forked = ctx.get_start_method() == "fork"
    if first_params is not None and forked:
        _warm_up(first_params)
    pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=worker_init)
    if forked and hasattr(signal, "pthread_sigmask"):
        held = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        try:
            pool.submit(int)  # with fork, the first task starts every worker
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)
    return pool


def shutdown(pool: cf.ProcessPoolExecutor) -> None:
    """Stop a pool now: queued work cancelled, workers terminated (on an error or a signal)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=2)
        if proc.is_alive():
            proc.kill()
    if manager is not None:  # let the pool's own thread finish, so that nothing of it is left
        manager.join(timeout=5)  # for the interpreter's exit to trip over


def _reachable(host: str, port: int, address: str) -> None:
    """A quick look before Dask's own connection, which retries for DASK_TIMEOUT s: an unknown
    host or a port where nothing listens is one line at once (ValueError naming --dask)."""
    host = host.strip("[]") or "127.0.0.1"
    try:
        socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError, OSError) as err:
        raise ValueError(f"--dask {address}: unknown host {host!r} "
                         f"({getattr(err, 'strerror', None) or err})") from None
    try:
        with socket.create_connection((host, port), timeout=5.0):
            pass
    except ConnectionRefusedError:
        raise ValueError(f"--dask {address}: nothing listens at {host}:{port} (connection "
                         "refused); start the scheduler first (dask scheduler)") from None
    except OSError:  # a timeout or a route that is down: left to Dask's own wait and message
        pass


def _greeting(host: str, port: int, address: str) -> None:
    """Read the greeting a Dask scheduler sends as soon as it accepts a connection (the
    handshake of Dask's TCP protocol: a length, then a small message), within DASK_TIMEOUT s.
    Dask's own connection waits for it without a bound, and reads whatever comes as a length to
    allocate: a peer that says nothing, or sends bytes of another protocol, is one line here
    (ValueError naming --dask) instead of a wait without end or a failed allocation of exbibytes.
    """
    host = host.strip("[]") or "127.0.0.1"
    where = f"{host}:{port}"
    deadline = time.monotonic() + DASK_TIMEOUT

    def read(n: int, sock) -> bytes:
        got = b""
        while len(got) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            sock.settimeout(left)
            part = sock.recv(n - len(got))
            if not part:
                break
            got += part
        return got

    foreign = ValueError(f"--dask {address}: {where} does not speak Dask's protocol (not a Dask "
                         "scheduler)")
    try:
        sock = socket.create_connection((host, port), timeout=min(5.0, DASK_TIMEOUT))
    except OSError:  # no connection (a timeout, a route that is down): Dask's own wait says why
        return
    try:
        with sock:
            head = read(8, sock)
            if len(head) < 8:
                raise ValueError(f"--dask {address}: {where} closed the connection without a "
                                 "word (not a Dask scheduler)")
            (size,) = struct.unpack("<Q", head)
            if not 0 < size <= _GREETING_MAX:
                raise foreign
            body = read(size, sock)
    except TimeoutError:
        raise ValueError(f"--dask {address}: {where} accepted the connection but sent nothing in "
                         f"{DASK_TIMEOUT:g} s (a Dask scheduler greets at once: not a scheduler, "
                         "a stuck one, or one that speaks TLS: tls://HOST:PORT)") from None
    except OSError as err:  # the connection reset: what Dask would meet too
        raise ValueError(f"--dask {address}: cannot reach a Dask scheduler ({type(err).__name__}: "
                         f"{' '.join(str(err).split())[:160]})") from None
    if len(body) < size:
        raise foreign
    try:
        from distributed.protocol.core import loads
        from distributed.protocol.utils import unpack_frames

        frames, rest = unpack_frames(body, partial=True)
        info = loads(frames, deserialize=False) if not rest else None
    except Exception:  # any failure to read it: not Dask's framing
        raise foreign from None
    if not (isinstance(info, dict) and "python" in info):
        raise foreign


def _within(seconds: float, make, what: str):
    """make() in a thread of its own, waited for `seconds` (TimeoutError naming `what` after
    that; whatever it makes later is closed by that thread)."""
    box: dict = {}
    gave_up = threading.Event()

    def run() -> None:
        try:
            box["value"] = make()
        except BaseException as err:  # handed to the caller
            box["error"] = err
        if gave_up.is_set() and "value" in box:
            try:
                box["value"].close()
            except Exception:  # best effort: nobody is waiting for it
                pass

    thread = threading.Thread(target=run, name="samara-dask-connect", daemon=True)
    thread.start()
    thread.join(seconds)
    if thread.is_alive():
        gave_up.set()
        raise TimeoutError(f"{what}: no answer in {seconds:g} s")
    if "error" in box:
        raise box["error"]
    return box["value"]


def dask_client(address):
    """A Dask distributed Client for `address` (or the Client given), checked to greet in
    Dask's protocol, to answer and to have a worker within DASK_TIMEOUT s each; ValueError
    naming --dask otherwise.

    Dask sends the work and its results as pickled Python objects: the scheduler and its workers
    must be trusted like code you run."""
    try:
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - depends on the environment
        raise ValueError("--dask needs dask.distributed: pip install 'samara_mj[dask]'") from None
    if not isinstance(address, str):
        return address, False
    text = address.strip()
    scheme, sep, rest = text.partition("://")
    if not sep or scheme in ("tcp", "tls"):  # other schemes (inproc://, ucx://) are Dask's own
        host, _, port = (rest if sep else text).rpartition(":")
        if not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(f"--dask {address!r}: expected HOST:PORT with a port from 1 to "
                             "65535")
        _reachable(host, int(port), text)
        if scheme != "tls":  # TLS greets only once its own handshake is done: Dask's to make
            _greeting(host, int(port), text)
    note(f"connecting to the Dask scheduler at {text} (up to {DASK_TIMEOUT:g} s, and as long "
         "again for its first worker)")
    try:  # Dask bounds its connection, not every read of it: the whole is bounded here
        client = _within(2 * DASK_TIMEOUT + 5.0,
                         lambda: Client(text, timeout=f"{DASK_TIMEOUT:g}s"), text)
    except Exception as err:
        raise ValueError(f"--dask {address}: cannot reach a Dask scheduler "
                         f"({type(err).__name__}: {' '.join(str(err).split())[:160]})") from None
    try:
        client.wait_for_workers(1, timeout=DASK_TIMEOUT)
    except Exception:
        close_client(client)
        raise ValueError(f"--dask {address}: the scheduler has no workers (waited "
                         f"{DASK_TIMEOUT:g} s)") from None
    return client, True


def close_client(client) -> None:
    """Close a Dask Client within DASK_TIMEOUT s, whatever its scheduler does (a scheduler that
    stopped answering must not hold the command's end)."""
    try:
        _within(DASK_TIMEOUT, lambda: client.close(timeout=DASK_TIMEOUT / 2), "closing")
    except Exception:  # gone or stuck: nothing of it is needed any more
        pass


def run_on_pool(fn, tasks: Iterable, n: int, done, first_params=None) -> int:
    """Run fn(task) for every task on n local worker processes (:func:`process_pool`, at most
    one per task where `tasks` has a length); done(k, result) as each finishes, k its place in
    `tasks`; returns the workers used.

    `tasks` may be a generator: a few tasks per worker are queued at a time, the next made as
    one finishes (a study's plan is made as it runs). An error in a task, or a signal, stops the
    pool at once and is raised here; a worker that dies is :class:`WorkerLost` saying how."""
    if hasattr(tasks, "__len__"):
        n = min(n, len(tasks))
    n = max(1, n)
    pool = process_pool(n, first_params)
    procs: dict = {}  # every worker the pool started: how the one that died ended
    source = enumerate(tasks)
    pending: dict = {}
    try:
        def fill() -> None:
            for k, task in itertools.islice(source, max(0, _QUEUED_PER_WORKER * n - len(pending))):
                pending[pool.submit(fn, task)] = k
            procs.update(getattr(pool, "_processes", None) or {})

        fill()
        while pending:
            finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            # the tasks that finished first, then any error: a lost worker keeps what came
            for fut in sorted(finished, key=lambda f: f.exception() is not None):
                k = pending.pop(fut)
                done(k, fut.result())
            fill()
    except cf.process.BrokenProcessPool:
        shutdown(pool)
        raise WorkerLost(_how_it_died(procs.values())) from None
    except BaseException:
        shutdown(pool)
        raise
    pool.shutdown(wait=True)
    return n


def _how_it_died(procs) -> str:
    """One line on the worker that died: by which signal, or with which exit status. The pool
    terminates the other workers (SIGTERM) once one has died; the one that differs is named."""
    codes = []
    for proc in procs:
        proc.join(timeout=2)
        if proc.exitcode not in (None, 0):
            codes.append(proc.exitcode)
    code = next((c for c in codes if c != -signal.SIGTERM), codes[0] if codes else None)
    if code is None:
        return "a worker process died"
    if code > 0:
        return f"a worker process died, exit status {code}"
    try:
        name = signal.Signals(-code).name
    except ValueError:
        name = "unknown"
    why = ", which the out-of-memory killer sends" if -code == signal.SIGKILL else ""
    return f"a worker process died, killed by signal {-code} ({name}{why})"


class _Watch:
    """Whether a Dask cluster still does the work: a task finished, or a worker answered its
    scheduler (its heartbeat, `last_seen`, moved), within DASK_TIMEOUT s. Measured on this
    process's clock alone (the scheduler's may differ)."""

    def __init__(self, client):
        self.client = client
        now = time.monotonic()
        self.progress = self.alive = self.asked = now
        self.beats: dict = {}  # worker -> (its last_seen, when it last moved here)
        self.workers = 0
        self.answered = True

    def finished(self) -> None:
        self.progress = time.monotonic()

    def look(self) -> None:
        """Ask the scheduler for its workers (bounded), note who is alive, and raise
        :class:`WorkerLost` after DASK_TIMEOUT s of no task finished and nobody alive."""
        now = time.monotonic()
        self.asked = now
        try:
            info = self.client.sync(self.client.scheduler.identity, n_workers=-1,
                                    callback_timeout=max(0.5, min(5.0, DASK_TIMEOUT / 4)))
            workers = dict(info.get("workers") or {})
            self.answered = True
        except Exception:  # a scheduler that died or stopped answering
            workers, self.answered = None, False
        if workers is not None:
            self.workers = len(workers)
            for name, w in workers.items():
                beat = w.get("last_seen") if isinstance(w, dict) else None
                seen = self.beats.get(name)
                if seen is None or seen[0] != beat:
                    self.beats[name] = (beat, now)
            self.beats = {k: v for k, v in self.beats.items() if k in workers}
            if any(now - at < DASK_TIMEOUT for _, at in self.beats.values()):
                self.alive = now
        quiet = now - max(self.progress, self.alive)
        if quiet < DASK_TIMEOUT:
            return
        if not self.answered:
            why = "the Dask scheduler stopped answering"
        elif not self.workers:
            why = "the Dask cluster has no worker left (its workers died)"
        else:
            why = (f"the Dask cluster's {self.workers} worker(s) stopped answering their "
                   "scheduler")
        raise WorkerLost(f"{why}: no task finished in {quiet:.0f} s")


def run_on_dask(fn, tasks: Iterable, address, done) -> int:
    """Run fn(task) for every task on a Dask distributed cluster (`address`, or a Client);
    done(k, result) as each finishes; returns the number of workers seen. An error in a task
    is raised here; a cluster that stops doing the work (no task finished and no worker
    answering for DASK_TIMEOUT s, a worker that the scheduler gave up on) is
    :class:`WorkerLost`. `tasks` may be a generator: a few tasks per worker are in flight at a
    time, the next made as one finishes."""
    from dask.distributed import wait as dask_wait

    client, own = dask_client(address)
    pending: dict = {}
    try:
        watch = _Watch(client)
        watch.look()
        n_workers = max(1, watch.workers)
        source = enumerate(tasks)
        lazy = not hasattr(tasks, "__len__")

        def fill() -> None:
            room = max(0, 4 * max(1, watch.workers) + 8 - len(pending)) if lazy else None
            for k, task in itertools.islice(source, room):
                pending[client.submit(fn, task, pure=False)] = k

        fill()
        poll = max(0.05, min(1.0, DASK_TIMEOUT / 4))
        while pending:
            try:
                finished = dask_wait(list(pending), timeout=poll,
                                     return_when="FIRST_COMPLETED").done
            except TimeoutError:
                finished = ()
            for fut in sorted(finished, key=lambda f: f.status != "finished"):
                k = pending.pop(fut)
                done(k, _result(fut))
                watch.finished()
            if not finished or time.monotonic() - watch.asked >= 5.0:
                watch.look()
                n_workers = max(n_workers, watch.workers)
            fill()
        return n_workers
    finally:
        pending.clear()  # futures let go: the scheduler forgets what nobody waits for
        if own:
            close_client(client)


def _result(fut):
    """A Dask future's result; a task the scheduler gave up on because the workers running it
    died (KilledWorker), or lost, is :class:`WorkerLost`."""
    try:
        return fut.result()
    except Exception as err:
        kind = type(err).__name__
        if kind in ("KilledWorker", "CancelledError", "FutureCancelledError"):
            raise WorkerLost(f"a Dask worker died with a task ({kind}: "
                             f"{' '.join(str(err).split())[:160]})") from None
        raise


__all__ = ["DASK_TIMEOUT", "WorkerLost", "close_client", "dask_client", "default_workers",
           "process_pool", "run_on_dask", "run_on_pool", "shutdown", "worker_init"]
