"""Where a study's work runs besides this process: a pool of local worker processes that die
with it, or an existing Dask cluster (sweeps, figures, dispersion studies)."""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
import sys
import threading

from samara_mj.core.lunar import first_guess_rates, start_from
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



def run_on_dask(fn, tasks, address, done) -> int:
    """Run fn(task) for every task on a Dask distributed cluster (`address`, or a Client);
    done(k, result) as each finishes; returns the number of workers seen. An error in a task
    is raised here."""
    from dask.distributed import as_completed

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
           "shutdown", "worker_init"]
