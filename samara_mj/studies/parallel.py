"""Where a study's work runs besides this process: a pool of local worker processes that die
with it, or an existing Dask cluster (sweeps, figures, dispersion studies)."""
from __future__ import annotations

import concurrent.futures as cf
import ctypes
import multiprocessing
import os
import signal
import socket
import sys
import threading

from samara_mj.core.lunar import first_guess_rates, start_from
from samara_mj.core.progress import note
from samara_mj.core.signals import STOP_SIGNALS
from samara_mj.core.threads import one_thread
from samara_mj.steady import paper

#: seconds to wait for a Dask scheduler and its first worker
DASK_TIMEOUT = 20.0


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
    parent (which stops the pool), and take the default of SIGTERM and SIGHUP (a worker has
    nothing of its own to keep); MuJoCo's batches step on one thread (the pool fills the cores)."""
    one_thread()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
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
    procs = list(getattr(pool, "_processes", {}).values())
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


def dask_client(address):
    """A Dask distributed Client for `address` (or the Client given), checked to answer and to
    have a worker within DASK_TIMEOUT s; ValueError naming --dask otherwise.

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
    note(f"connecting to the Dask scheduler at {text} (up to {DASK_TIMEOUT:g} s, and as long "
         "again for its first worker)")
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



def run_on_pool(fn, tasks, n: int, done, first_params=None) -> int:
    """Run fn(task) for every task on n local worker processes (:func:`process_pool`, at most
    one per task); done(k, result) as each finishes; returns the workers used. An error in a
    task, or a signal, stops the pool at once and is raised here."""
    n = max(1, min(n, len(tasks)))
    pool = process_pool(n, first_params)
    try:
        futs = {pool.submit(fn, task): k for k, task in enumerate(tasks)}
        for fut in cf.as_completed(futs):
            done(futs[fut], fut.result())
    except BaseException:
        shutdown(pool)
        raise
    pool.shutdown(wait=True)
    return n


def run_on_dask(fn, tasks, address, done) -> int:
    """Run fn(task) for every task on a Dask distributed cluster (`address`, or a Client);
    done(k, result) as each finishes; returns the number of workers seen. An error in a task
    is raised here."""
    from dask.distributed import as_completed  # optional dependency, ~1 s to import

    client, own = dask_client(address)
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        futures = client.map(fn, tasks, pure=False)
        index = {f.key: k for k, f in enumerate(futures)}
        for fut in as_completed(futures):
            done(index[fut.key], fut.result())
        return n_workers
    finally:
        if own:
            client.close()


__all__ = ["DASK_TIMEOUT", "dask_client", "default_workers", "process_pool", "run_on_dask",
           "run_on_pool", "shutdown", "worker_init"]
