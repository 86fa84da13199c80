"""Stopping `samara` by any means keeps what it computed and leaves nothing running.

Ctrl-C (SIGINT), ``timeout`` and ``kill`` (SIGTERM) and a closed terminal or ssh session (SIGHUP)
stop a run the same way: exit 128 + the signal's number, one line on stderr, the recording (and
the series files) finished with what ran. The pool workers of a sweep, a design or the figures
die with their parent, so that ``$(samara ...)`` and ``communicate()`` return at once.

Each case runs the installed command in a subprocess in a temporary folder, with the stop
signals at their defaults whatever this process was started with, waits until it is demonstrably
at work (its recording is open and it has used processor time since, or its workers have), sends
the signal and checks what is left. No case waits a fixed time for the run to get somewhere.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from samara_mj.core.signals import raise_terminated

from .test_reliability import EXIT_FAILED, SAMPLE_DT, _samara, default_stop_signals, run

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")

CODE = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
#: a drop that is still running seconds after it starts (a quarter of the usual time step; the
#: 5 lb model reaches lunar rotation at about 20 s of simulated time)
_SLOW = ["--dt", "5e-5", "--duration", "30"]
SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """The compiled kernels loaded (or compiled) once, so that a signal lands in the work."""
    where = tmp_path_factory.mktemp("warm")
    proc = subprocess.run(_samara() + ["drop", "model-5lb", "--duration", "0.01", "--no-rrd"],
                          cwd=where, capture_output=True, text=True, timeout=600)
    assert proc.returncode == EXIT_FAILED, proc.stderr


def _children(pid: int) -> list[int]:
    """The processes whose parent is `pid` (psutil where installed, else /proc)."""
    try:
        import psutil
        try:
            return [c.pid for c in psutil.Process(pid).children(recursive=True)]
        except psutil.NoSuchProcess:
            return []
    except ImportError:
        found = []
        for entry in Path("/proc").iterdir():
            if entry.name.isdigit():
                try:
                    fields = (entry / "stat").read_text().rpartition(")")[2].split()
                except OSError:
                    continue
                if int(fields[1]) == pid:
                    found.append(int(entry.name))
        return found


def _alive(pid: int) -> bool:
    """Whether a process is still there (and not a zombie waiting to be reaped)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True
    return state not in ("Z", "X")


def _start(argv, cwd, *, then=None, **kw) -> subprocess.Popen:
    """The command in a child whose stop signals are at their defaults (then `then()` in the
    child before it starts: a test's own disposition, nohup's)."""
    def dispositions():
        default_stop_signals()
        if then is not None:
            then()
    return subprocess.Popen(_samara() + argv, cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=dispositions, **kw)


def _wait_for(what, proc: subprocess.Popen, limit: float = 300.0):
    """Poll `what()` every 20 ms until it is true (returned); fails if the process exits first.
    The limit bounds the wait only (a loaded machine is slow, a broken run never gets there)."""
    deadline = time.monotonic() + limit
    while True:
        got = what()
        if got:
            return got
        if proc.poll() is not None:
            raise AssertionError(f"exited {proc.returncode} before it was at work: "
                                 f"{proc.communicate()}")
        assert time.monotonic() < deadline, "never got to work"
        time.sleep(0.02)


def _wait_at_work(where: Path, proc: subprocess.Popen, cpu: float = 1.0) -> None:
    """Wait until the run's recording is open (its temporary file in `where`) and the process
    has used `cpu` s of processor time since: its drop is under way, a few simulated seconds in
    (a comparison's two steady solves take about 0.3 s of it; a drop recorded at the _SLOW step
    runs about 3 s of simulated time a second). Processor time, not a pause: on a loaded
    machine the wait is longer and the work done the same."""
    _wait_for(lambda: _recording_part(where), proc)
    start = _cpu_seconds([proc.pid])
    _wait_for(lambda: _cpu_seconds([proc.pid]) >= start + cpu, proc)


def _cpu_seconds(pids) -> float:
    """Processor time (user + system) the processes have used, s (those gone count 0)."""
    total = 0.0
    tick = os.sysconf("SC_CLK_TCK")
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
            total += (int(fields[11]) + int(fields[12])) / tick
        except (OSError, IndexError, ValueError):
            try:
                import psutil
                t = psutil.Process(pid).cpu_times()
                total += t.user + t.system
            except Exception:  # gone, or neither /proc nor psutil
                pass
    return total


def _stop(proc: subprocess.Popen, sig, timeout: float = 60.0) -> tuple[str, str]:
    """Send `sig`, then (stdout, stderr): communicate() must return, nothing holds the pipes."""
    proc.send_signal(sig)
    try:
        return proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def _recording_part(where: Path):
    return [p for p in where.iterdir() if p.name.endswith(".part")]


def _check_recording(path: Path, err: str) -> float:
    from samara_mj.sim.reader import read_recording

    s = read_recording(path)
    times, _ = s.series["sink_rate_ft_s"]
    assert 0.05 < times[-1] < 30.0
    lengths = {len(t) for t, _ in s.series.values() if not t.size or t[0] < 0.1}
    assert lengths == {len(times)}  # every sampled series up to the same sample
    np.testing.assert_allclose(np.diff(times), SAMPLE_DT, atol=1e-9)
    assert s.has_blueprint and all(np.all(np.isfinite(v)) for _, v in s.series.values())
    return float(times[-1])


def _one_line(err: str) -> None:
    assert err.count("\n") == 1 and err.endswith("\n"), repr(err)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "Exception ignored" not in err and "internal error" not in err, err


# --- a drop, a comparison: the recording keeps what ran ----------------------------------------

@pytest.mark.parametrize("command, sig, series", [
    ("drop", signal.SIGINT, False), ("drop", signal.SIGTERM, False),
    ("drop", signal.SIGHUP, False), ("drop", signal.SIGTERM, True),
    ("compare", signal.SIGHUP, False), ("compare", signal.SIGTERM, False),
], ids=lambda v: v.name if isinstance(v, signal.Signals) else str(v))
@pytest.mark.slow  # a fresh process (or several): seconds each
def test_a_signal_keeps_the_recording_of_what_ran(tmp_path, warm, command, sig, series):
    path = tmp_path / "x.rrd"
    extra = ["--csv", "x.csv", "--parquet", "x.parquet", "--png", "x.png"] if series else []
    proc = _start([command, "model-5lb", *_SLOW, "--rrd", str(path), *extra], tmp_path)
    _wait_at_work(tmp_path, proc)
    out, err = _stop(proc, sig)
    assert proc.returncode == CODE[sig], (proc.returncode, err)
    _one_line(err)
    if sig == signal.SIGINT:
        assert err.startswith("samara: interrupted"), err
    else:
        assert err.startswith(f"samara: stopped by {sig.name}"), err
    t_end = _check_recording(path, err)
    if command == "drop":  # the one line says when the run stopped: what the recording kept
        m = __import__("re").search(r"t = ([0-9.]+) s", err)
        assert m and abs(float(m.group(1)) - t_end) <= SAMPLE_DT + 1e-9, err
    expected = ["x.rrd"] + (["x.csv", "x.parquet", "x.png"] if series else [])
    assert sorted(os.listdir(tmp_path)) == sorted(expected)  # no temporary file left
    if series:
        rows = (tmp_path / "x.csv").read_text().splitlines()
        assert float(rows[-1].split(",")[0]) == pytest.approx(t_end, abs=SAMPLE_DT)
        assert (tmp_path / "x.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow  # a fresh process (or several): seconds each
def test_a_second_signal_while_the_recording_is_finished_loses_nothing(tmp_path, warm):
    path = tmp_path / "x.rrd"
    proc = _start(["drop", "model-5lb", *_SLOW, "--rrd", str(path)], tmp_path)
    _wait_at_work(tmp_path, proc)
    proc.send_signal(signal.SIGTERM)
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):  # an impatient supervisor
        time.sleep(0.01)  # its interval between signals: the scenario, not a wait for the run
        try:
            proc.send_signal(sig)
        except ProcessLookupError:
            break
    out, err = proc.communicate(timeout=60)
    assert proc.returncode in (129, 130, 143), (proc.returncode, err)
    _one_line(err)
    _check_recording(path, err)
    assert os.listdir(tmp_path) == ["x.rrd"]


@pytest.mark.slow  # a fresh process (or several): seconds each
def test_a_hangup_ignored_by_nohup_stays_ignored(tmp_path, warm):
    path = tmp_path / "x.rrd"
    proc = _start(["drop", "model-5lb", *_SLOW, "--rrd", str(path)], tmp_path,
                  then=lambda: signal.signal(signal.SIGHUP, signal.SIG_IGN))
    _wait_at_work(tmp_path, proc, cpu=0.5)
    proc.send_signal(signal.SIGHUP)
    _wait_at_work(tmp_path, proc, cpu=0.5)  # it works on after the hangup (fails if it ends)
    assert proc.poll() is None, proc.communicate()  # still at work
    out, err = _stop(proc, signal.SIGTERM)
    assert proc.returncode == 143 and err.startswith("samara: stopped by SIGTERM"), err
    _check_recording(path, err)


# --- pools: the workers die with their parent --------------------------------------------------

SWEEP = ["sweep", "model-5lb", "--vary", "wing.span_in=5:10:40", "--vary",
         "wing.tip_mass_lbm=0.05:0.2:40", "--workers", "2", "--stability", "none"]
DESIGN = ["design", "design-a", "--sink", "100", "--spin", "25", "--cone", "30", "--approach",
          "matrix", "--workers", "2"]
FIGURES = ["figures", "--workers", "2"]
DISPERSION = ["dispersion", "model-5lb", "--n", "16", "--vary", "wing.tip_mass_lbm=pct:2",
              "--workers", "2"]


def _gone(pids, within: float = 5.0) -> list[int]:
    deadline = time.monotonic() + within
    left = list(pids)
    while left and time.monotonic() < deadline:
        left = [p for p in left if _alive(p)]
        time.sleep(0.05)
    return left


@pytest.mark.parametrize("argv, sig", [
    (SWEEP, signal.SIGTERM), (SWEEP, signal.SIGHUP), (SWEEP, signal.SIGINT),
    (DESIGN, signal.SIGTERM), (FIGURES, signal.SIGTERM), (FIGURES, signal.SIGHUP),
    (DISPERSION, signal.SIGTERM), (DISPERSION, signal.SIGINT),
], ids=lambda v: v.name if isinstance(v, signal.Signals) else v[0])
@pytest.mark.slow  # a fresh process (or several): seconds each
def test_pool_workers_die_with_the_parent(tmp_path, warm, argv, sig):
    proc = _start(argv + ["--out", str(tmp_path / "out")] if argv[0] != "design" else argv,
                  tmp_path)
    workers = _wait_for(lambda: (lambda c: c if len(c) >= 2 else None)(_children(proc.pid)),
                        proc)
    _wait_for(lambda: _cpu_seconds(workers) >= 0.5, proc)  # the workers are solving
    # a deadline is the property: communicate() returns within it because no worker holds the
    # caller's pipes (one that did would hold them until its work ended, minutes later)
    out, err = _stop(proc, sig, timeout=30)
    assert proc.returncode == CODE[sig], (proc.returncode, err)
    _one_line(err)
    assert _gone(workers) == [], "workers outlived their parent"
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").rglob("*.part"))


@pytest.mark.slow  # a fresh process (or several): seconds each
def test_workers_die_when_their_parent_is_killed(tmp_path, warm):
    """kill -9 leaves no handler to run: the workers go by the parent-death signal."""
    proc = _start(SWEEP + ["--out", str(tmp_path / "out")], tmp_path)
    workers = _wait_for(lambda: (lambda c: c if len(c) >= 2 else None)(_children(proc.pid)),
                        proc)
    _stop(proc, signal.SIGKILL, timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert _gone(workers) == [], "workers outlived their parent"


@pytest.mark.slow  # a fresh process (or several): seconds each
def test_a_signal_to_the_whole_process_group(tmp_path, warm):
    """A CI cancel or a closed terminal signals the group: parent and workers together."""
    proc = _start(SWEEP + ["--out", str(tmp_path / "out")], tmp_path, start_new_session=True)
    workers = _wait_for(lambda: (lambda c: c if len(c) >= 2 else None)(_children(proc.pid)),
                        proc)
    os.killpg(proc.pid, signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 143, err
    _one_line(err)
    assert _gone(workers) == []


# --- in-process: the handlers are put back -----------------------------------------------------

@pytest.mark.parametrize("raised", ["KeyboardInterrupt", "SIGTERM"])
def test_main_puts_every_signal_handler_back(capsys, monkeypatch, raised):
    import samara_mj.cli.steady as steady_cli
    from samara_mj.core.signals import Terminated

    during = {}

    def stopped(args):  # the command, stopped; it sees the handlers main() installed
        during.update({s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)})
        if raised == "SIGTERM":
            raise Terminated(signal.SIGTERM, "at t = 1.000 s of simulated time")
        raise KeyboardInterrupt("interrupted at t = 1.000 s of simulated time")
    monkeypatch.setattr(steady_cli, "cmd_steady", stopped)
    stops = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    # SIGTERM and SIGHUP at their defaults, as a program starts from a shell: main() takes them
    started_with = {s: signal.signal(s, signal.SIG_DFL) for s in stops[1:]}
    try:
        before = {s: signal.getsignal(s) for s in stops}
        code, out, err = run(capsys, "steady", "model-5lb")
        after = {s: signal.getsignal(s) for s in stops}
    finally:
        for s, handler in started_with.items():
            signal.signal(s, handler)
    assert code == (143 if raised == "SIGTERM" else 130)
    assert err == ("samara: stopped by SIGTERM at t = 1.000 s of simulated time\n"
                   if raised == "SIGTERM" else "samara: interrupted at t = 1.000 s of simulated "
                   "time\n")
    assert during == {signal.SIGTERM: raise_terminated, signal.SIGHUP: raise_terminated}
    assert after == before  # and put them back when the command ended


# --- a dispersion study: the samples that finished are written ---------------------------------

@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=lambda s: s.name)
@pytest.mark.slow  # a fresh process: seconds
def test_a_stopped_dispersion_study_writes_the_samples_that_finished(tmp_path, warm, sig):
    out = tmp_path / "out"
    # 200 short drops, one a task, on two workers: a drop finishes every fraction of a second
    proc = _start(["dispersion", "model-5lb", "--n", "200", "--duration", "2", "--vary",
                   "wing.tip_mass_lbm=pct:2", "--workers", "2", "--out", str(out)], tmp_path)
    workers = _wait_for(lambda: (lambda c: c if len(c) >= 2 else None)(_children(proc.pid)),
                        proc)
    # some drops done, most of the study still to come: the 200 drops are about 20 s of the
    # workers' processor time
    _wait_for(lambda: _cpu_seconds(workers) >= 6.0, proc)
    _, err = _stop(proc, sig)
    assert proc.returncode == CODE[sig], (proc.returncode, err)
    _one_line(err)
    m = re.search(r"after (\d+) of 200 samples", err)
    assert m, err
    k = int(m.group(1))
    assert 0 <= k < 200, err
    if k == 0:  # a machine so slow that no chunk finished: nothing is written, and it says so
        assert "nothing written" in err and not list(out.glob("*"))
        return
    assert f"wrote the {k} finished samples" in err, err
    # a stopped study's set has a name of its own (a complete one there is never replaced)
    rows = (out / "model-5lb-dispersion-partial-samples.csv").read_text().splitlines()
    assert len(rows) == k + 1  # the header and one row a finished sample
    summary = json.loads((out / "model-5lb-dispersion-partial-summary.json").read_text())
    assert summary["samples"] == k and summary["study"]["n"] == 200
    assert summary["stopped"] == f"{sig.name} after {k} of 200 samples"
    assert not list(out.rglob("*.part"))
