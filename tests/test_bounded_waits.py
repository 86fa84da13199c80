"""Every wait is bounded: a `--dask` peer that accepts and says nothing, or says something that
is not Dask's protocol, is one line within DASK_TIMEOUT s; a Dask study whose only worker dies or
stops answering ends within DASK_TIMEOUT s of the last sign of work, one line, what finished
kept.

The peers are socket servers in a thread; the clusters a scheduler in this process
(``distributed.LocalCluster`` without workers) and one ``dask worker --no-nanny`` process, which
nothing restarts once it is killed. DASK_TIMEOUT is made short here; what is tested is that the
wait ends, and how.
"""
from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from samara_mj.cli import main
from samara_mj.studies import parallel
from samara_mj.studies.sweep import run as sweep_run

distributed = pytest.importorskip("dask.distributed")

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals and processes")

#: seconds the Dask waits are given here (the command's own is 20 s)
SHORT = 2.0


@pytest.fixture
def short_waits(monkeypatch):
    monkeypatch.setattr(parallel, "DASK_TIMEOUT", SHORT)


@contextlib.contextmanager
def peer(greeting: bytes | None):
    """A TCP server on loopback that accepts every connection and sends `greeting` (None:
    nothing at all), keeping the connection open; yields its "127.0.0.1:PORT"."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    held = []
    done = threading.Event()

    def serve():
        srv.settimeout(0.1)
        while not done.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            held.append(conn)
            if greeting is not None:
                conn.sendall(greeting)
    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"127.0.0.1:{srv.getsockname()[1]}"
    finally:
        done.set()
        thread.join(5)
        for conn in held:
            conn.close()
        srv.close()


def _bounded(fn, limit: float):
    """fn() in a thread, waited for `limit` s (a deadline is the property: the test fails, not
    hangs, where the wait has no end); returns what it returned or raised."""
    box = {}

    def run():
        try:
            box["value"] = fn()
        except BaseException as err:
            box["error"] = err
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(limit)
    assert not thread.is_alive(), f"still waiting after {limit} s"
    return box


def _one_line(err: str) -> str:
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert "Traceback" not in err and "internal error" not in err, err
    return err


# --- peers that are not Dask schedulers ---------------------------------------------------------

def test_a_peer_that_accepts_and_says_nothing_is_one_line_in_bounded_time(short_waits):
    with peer(None) as address:
        box = _bounded(lambda: parallel.dask_client(address), 10 * SHORT)
    err = box.get("error")
    assert isinstance(err, ValueError), box
    assert str(err) == (f"--dask {address}: {address} accepted the connection but sent nothing "
                        f"in {SHORT:g} s (a Dask scheduler greets at once: not a scheduler, a "
                        "stuck one, or one that speaks TLS: tls://HOST:PORT)")


@pytest.mark.parametrize("greeting", [
    bytes(range(256)) * 16,                 # random-looking bytes: a length of exbibytes
    b"HTTP/1.1 400 Bad Request\r\n\r\n",     # a web server
    (40).to_bytes(8, "little") + b"\xff" * 40,  # a plausible length, then no Dask message
], ids=["bytes", "http", "framed-garbage"])
def test_a_peer_that_is_not_dask_is_named_so_in_one_line(capsys, short_waits, tmp_path,
                                                          greeting):
    with peer(greeting) as address:
        box = _bounded(lambda: main(["sweep", "model-5lb", "--vary", "wing.span_in=7:8:2",
                                     "--out", str(tmp_path), "--dask", address]), 10 * SHORT)
    assert box.get("value") == 2, box
    out, err = capsys.readouterr()
    assert out == ""
    assert _one_line(err) == (f"samara: error: --dask {address}: {address} does not speak "
                              "Dask's protocol (not a Dask scheduler)\n")


def test_a_real_scheduler_passes_the_greeting(short_waits):
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  protocol="tcp", dashboard_address=None) as cluster:
        box = _bounded(lambda: parallel.dask_client(cluster.scheduler_address), 30)
        client, own = box["value"]
        try:
            assert own and client.submit(sum, [1, 2]).result(timeout=30) == 3
        finally:
            parallel.close_client(client)


# --- a cluster whose only worker is lost --------------------------------------------------------

@contextlib.contextmanager
def one_worker():
    """A scheduler in this process and one worker process without a nanny (nothing restarts
    it); yields (scheduler address, worker process)."""
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp",
                                  dashboard_address=None) as cluster:
        worker = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", cluster.scheduler_address,
             "--no-nanny", "--nthreads", "1", "--no-dashboard"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            with distributed.Client(cluster.scheduler_address, timeout="30s") as client:
                client.wait_for_workers(1, timeout=60)
            yield cluster.scheduler_address, worker
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.kill(worker.pid, signal.SIGCONT)
            worker.kill()
            worker.wait(30)


@pytest.mark.slow  # a worker process: seconds
@pytest.mark.parametrize("how, words", [
    (signal.SIGKILL, "the Dask cluster has no worker left (its workers died)"),
    (signal.SIGSTOP, "the Dask cluster's 1 worker(s) stopped answering their scheduler"),
], ids=["killed", "stopped"])
def test_a_dask_study_whose_only_worker_is_lost_ends_and_keeps_what_finished(short_waits, how,
                                                                             words):
    with one_worker() as (address, worker):
        got = []

        def done(k, result):
            got.append(k)
            if len(got) == 2:
                os.kill(worker.pid, how)
        # two tasks finish at once, the others never could before the worker is lost
        box = _bounded(lambda: parallel.run_on_dask(time.sleep, [0.0, 0.0, 600, 600, 600],
                                                    address, done), 20 * SHORT)
    err = box.get("error")
    assert isinstance(err, parallel.WorkerLost), box
    assert str(err).startswith(words) and f"no task finished in {SHORT:.0f} s" in str(err), err
    assert sorted(got) == [0, 1]


@pytest.mark.slow  # a worker process that loads the kernels: seconds
def test_a_sweep_on_dask_that_loses_its_worker_writes_the_points_that_finished(
        capsys, monkeypatch, short_waits, tmp_path):
    out = tmp_path / "out"
    with one_worker() as (address, worker):
        real = sweep_run.run_on_dask

        def killing(fn, tasks, where, done):  # the worker dies once the first chain is back
            def first_then_kill(k, result):
                done(k, result)
                os.kill(worker.pid, signal.SIGKILL)
            return real(fn, tasks, where, first_then_kill)
        monkeypatch.setattr(sweep_run, "run_on_dask", killing)
        # 150 points: two chains of 75
        box = _bounded(lambda: main(["sweep", "model-5lb", "--vary", "wing.span_in=5:10:150",
                                     "--stability", "none", "--out", str(out), "--dask",
                                     address]), 120)
    assert box.get("value") == 1, box
    _, err = capsys.readouterr()
    _one_line(err)
    assert err.startswith("samara: the Dask cluster has no worker left (its workers died): no "
                          f"task finished in {SHORT:.0f} s after 75 of 150 points; wrote the 75 "
                          "finished points"), err
    d = json.loads((out / "model-5lb-partial.json").read_text())
    assert (d["partial"], d["n_points"], d["n_planned"]) == (True, 75, 150)
    assert not (out / "model-5lb.csv").exists()
