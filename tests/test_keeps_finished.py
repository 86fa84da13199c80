"""Long work keeps what finished: a study stopped by Ctrl-C or a stop signal, or one that loses a
worker, writes the work that had finished, as a partial set of its own.

- a batch hands each drop back as it finishes, so a dispersion study in one batch keeps every
  drop that finished, and a study on a local pool (one drop a task) keeps every drop handed back;
- a pool worker killed (the out-of-memory killer's SIGKILL) is one line naming it, exit 1, and
  the finished samples are written;
- a stopped sweep, `samara figures` and a steady-method study write what finished, marked
  partial in their JSON, under names of their own: a whole study of the same name is kept;
- the signals batch schedulers send (SIGXCPU, SIGUSR1, SIGUSR2, SIGALRM) stop a run the way
  SIGTERM does;
- `--n` beyond what a study can hold is one line and exit 2; a study within it starts its drops
  before it has planned them all.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from samara_mj.cli import main
from samara_mj.core.signals import Terminated
from samara_mj.sim.batch import DropCase, run_batch
from samara_mj.sim.drop import DropOptions
from samara_mj.studies import dispersion as ds
from samara_mj.studies import parallel
from samara_mj.studies.dispersion import keys as ds_keys
from samara_mj.studies.dispersion import plan as ds_plan
from samara_mj.studies.dispersion import run as ds_run
from samara_mj.studies.sweep import run as sweep_run

from .test_reliability_signals import _cpu_seconds, _wait_for

from .conftest import params

posix = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")


def _study(n: int, duration: float = 0.3) -> ds.Study:
    return ds.Study(params("model-5lb"), varies=(ds.parse_vary("release.spin_hz=uniform:4:8"),),
                    n=n, seed=5, duration=duration)


def _one_line(err: str) -> str:
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert "Traceback" not in err and "internal error" not in err, err
    return err


class _StopAt:
    """A progress callable that stops the study (raises `stop`) once `at` drops are done, and
    records every count it was told."""

    def __init__(self, at: int, stop=KeyboardInterrupt):
        self.at, self.stop, self.seen = at, stop, []

    def __call__(self, done, _total):
        self.seen.append(int(done))
        if done >= self.at:
            raise self.stop() if isinstance(self.stop, type) else self.stop


# --- the batch and the study in one process ----------------------------------------------------

def test_a_batch_hands_back_each_drop_as_it_finishes():
    p = params("model-5lb")
    cases = [DropCase(p, DropOptions(duration=d)) for d in (0.05, 0.3, 0.1, 0.2)]
    handed: dict = {}
    with pytest.raises(KeyboardInterrupt):
        run_batch(cases, nthread=1, slots=4, on_result=handed.__setitem__,
                  progress=_StopAt(3))
    # the three shortest finished before the stop, and each was handed back as it finished
    assert sorted(handed) == [0, 2, 3]
    whole = run_batch(cases, nthread=1, slots=4, progress=False)
    for i, r in handed.items():
        assert (r.sim_time, r.status, r.steps) == (whole[i].sim_time, whole[i].status,
                                                   whole[i].steps)


def test_a_batch_takes_its_cases_as_its_slots_free_up():
    p = params("model-5lb")
    durations = (0.05, 0.3, 0.1, 0.2, 0.15)
    taken, when = [], []

    def planned():
        for d in durations:
            taken.append(d)
            yield DropCase(p, DropOptions(duration=d))
    results = run_batch(planned(), nthread=1, slots=2, progress=False,
                        on_result=lambda i, r: when.append(len(taken)))
    assert when[0] == 2  # the first drop finished with only the two in flight taken
    whole = run_batch([DropCase(p, DropOptions(duration=d)) for d in durations], nthread=1,
                      slots=2, progress=False)
    assert [(r.sim_time, r.steps) for r in results] == [(r.sim_time, r.steps) for r in whole]


@pytest.mark.parametrize("stop", [KeyboardInterrupt, Terminated(signal.SIGTERM)],
                         ids=["ctrl-c", "sigterm"])
def test_a_study_in_one_batch_keeps_every_drop_that_finished(stop):
    study = _study(8)
    stopper = _StopAt(5, stop)
    with pytest.raises((KeyboardInterrupt, Terminated)) as info:
        ds.run_study(study, workers=1, progress=stopper)  # one batch: no chunk asked for
    partial = info.value.partial
    assert len(partial.results) == 5 and "after 5 of 8 samples" in str(info.value)
    whole = ds.run_study(study, workers=1, progress=False)
    assert partial.results == tuple(r for r in whole.results if r.index in
                                    {p.index for p in partial.results})
    assert stopper.seen[-5:] == [1, 2, 3, 4, 5]  # told as each drop finished


def test_a_study_on_a_pool_keeps_every_drop_handed_back():
    study = _study(10)
    stopper = _StopAt(4)
    with pytest.raises(KeyboardInterrupt) as info:
        ds.run_study(study, workers=2, progress=stopper)
    partial = info.value.partial
    assert partial.backend == "processes"
    # a task is one drop: the count moves one drop at a time, and what it counted is kept
    assert stopper.seen == [0, 1, 2, 3, 4]
    assert len(partial.results) == 4
    whole = ds.run_study(study, workers=1, progress=False)
    assert all(r == whole.results[r.index] for r in partial.results)


def test_a_stopped_steady_study_keeps_what_was_solved():
    study = ds.Study(params("model-5lb"), varies=(ds.parse_vary("wing.tip_mass_lbm=pct:5"),),
                     n=12, seed=1)
    with pytest.raises(KeyboardInterrupt) as info:
        ds.run_study(study, method="steady", check=0, progress=_StopAt(5))
    partial = info.value.partial
    assert partial.stopped == "SIGINT after 5 of 12 samples"
    assert [r.index for r in partial.results] == [0, 1, 2, 3, 4]
    d = ds.summary_dict(partial, ds.summarize(partial))
    assert (d["partial"], d["samples"], d["study"]["n"]) == (True, 5, 12)


# --- a lost pool worker -------------------------------------------------------------------------

def test_a_killed_pool_worker_is_named_and_the_finished_samples_kept(monkeypatch):
    pools = []
    made = parallel.process_pool

    def recorded(n, first_params=None):
        pool = made(n, first_params)
        pools.append(pool)
        return pool
    monkeypatch.setattr(parallel, "process_pool", recorded)
    killed = []

    def progress(done, _total):
        if done >= 3 and not killed:  # the out-of-memory killer picks a worker
            pid = next(iter(pools[0]._processes))
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    study = _study(12)
    with pytest.raises(parallel.WorkerLost) as info:
        ds.run_study(study, workers=2, progress=progress)
    err = info.value
    assert "a worker process died, killed by signal 9 (SIGKILL" in str(err), err
    partial = err.partial
    assert len(partial.results) >= 3 and f"after {len(partial.results)} of 12 samples" in str(err)
    whole = ds.run_study(study, workers=1, progress=False)
    assert all(r == whole.results[r.index] for r in partial.results)


# --- partial sets under their own names ---------------------------------------------------------

def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_a_stopped_dispersion_study_keeps_a_whole_one_of_the_same_name(capsys, monkeypatch,
                                                                        tmp_path):
    out = tmp_path / "out"
    common = ["dispersion", "model-5lb", "--vary", "release.spin_hz=uniform:4:8", "--duration",
              "0.3", "--workers", "1", "--out", str(out), "--stem", "x"]
    assert main(common + ["--n", "4"]) in (0, 1)
    capsys.readouterr()
    whole = _files(out)
    assert "x-samples.csv" in whole
    calls = []
    real = ds_run.from_drop

    def stopping(sample, r):  # Ctrl-C as the third drop finishes
        calls.append(sample.index)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(sample, r)
    monkeypatch.setattr(ds_run, "from_drop", stopping)
    code = main(common + ["--n", "8"])
    _, err = capsys.readouterr()
    assert code == 130
    _one_line(err)
    assert err.startswith("samara: interrupted after 2 of 8 samples; wrote the 2 finished "
                          "samples"), err
    assert str(out / "x-partial-samples.csv") in err
    now = _files(out)
    assert {k: now[k] for k in whole} == whole  # the whole study is untouched
    rows = (out / "x-partial-samples.csv").read_text().splitlines()
    assert len(rows) == 3
    summary = json.loads((out / "x-partial-summary.json").read_text())
    assert (summary["partial"], summary["samples"], summary["study"]["n"]) == (True, 2, 8)
    assert summary["stopped"] == "SIGINT after 2 of 8 samples"


def _stop_at_chunk(monkeypatch, k: int, stop):
    """run_chunk stops the run (raises `stop`) when called for the k-th time (1-based)."""
    calls = []
    real = sweep_run.run_chunk

    def stopping(task):
        calls.append(1)
        if len(calls) == k:
            raise stop
        return real(task)
    monkeypatch.setattr(sweep_run, "run_chunk", stopping)


@pytest.mark.parametrize("stop, code, words", [
    (KeyboardInterrupt(), 130, "interrupted"),
    (Terminated(signal.SIGTERM), 143, "stopped by SIGTERM"),
], ids=["ctrl-c", "sigterm"])
def test_a_stopped_sweep_writes_the_points_that_finished(capsys, monkeypatch, tmp_path, stop,
                                                         code, words):
    out = tmp_path / "out"
    common = ["sweep", "model-5lb", "--workers", "1", "--stability", "none", "--out", str(out),
              "--stem", "s"]
    assert main(common + ["--vary", "wing.span_in=5:10:4"]) == 0
    capsys.readouterr()
    whole = _files(out)
    # 150 points in two chains of 75: the second is stopped
    _stop_at_chunk(monkeypatch, 2, stop)
    got = main(common + ["--vary", "wing.span_in=5:10:150"])
    _, err = capsys.readouterr()
    assert got == code, err
    _one_line(err)
    assert err.startswith(f"samara: {words} after 75 of 150 points; wrote the 75 finished "
                          "points"), err
    assert str(out / "s-partial.csv") in err
    now = _files(out)
    assert {k: now[k] for k in whole} == whole
    assert set(now) - set(whole) == {"s-partial.csv", "s-partial.json", "s-partial.png"}
    rows = (out / "s-partial.csv").read_text().splitlines()
    assert len(rows) == 76 and rows[0].startswith("wing.span_in,converged,")
    d = json.loads((out / "s-partial.json").read_text())
    name = "SIGINT" if isinstance(stop, KeyboardInterrupt) else "SIGTERM"
    assert (d["partial"], d["n_points"], d["n_planned"]) == (True, 75, 150)
    assert d["stopped"] == f"{name} after 75 of 150 points"
    assert [p["index"] for p in d["points"]] == list(range(75))


def test_stopped_figures_write_the_figures_that_finished(monkeypatch, tmp_path):
    from samara_mj.studies.figures import FIGURES, figures

    _stop_at_chunk(monkeypatch, 2, KeyboardInterrupt())  # Fig. 6 solved, Fig. 7 stopped
    n6 = FIGURES[0].n
    with pytest.raises(KeyboardInterrupt) as info:
        figures(tmp_path, workers=1, specs=FIGURES[:2])
    text = str(info.value)
    assert text.startswith(f"interrupted after {n6} of {n6 + FIGURES[1].n} points; wrote the "
                           f"{n6} finished points"), text
    assert str(tmp_path / "index-partial.html") in text
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fig06-partial.csv", "fig06-partial.json", "fig06-partial.png", "index-partial.html"]
    d = json.loads((tmp_path / "fig06-partial.json").read_text())
    assert d["partial"] is True and d["n_points"] == d["n_planned"] == n6
    index = (tmp_path / "index-partial.html").read_text()
    assert "A partial set" in index and "fig06-partial.png" in index
    assert "Not computed" in index  # Fig. 7


# --- the signals of batch schedulers ------------------------------------------------------------

SCHEDULER_SIGNALS = [s for s in (getattr(signal, n, None) for n in
                                 ("SIGXCPU", "SIGUSR1", "SIGUSR2", "SIGALRM")) if s is not None]


def _samara() -> list[str]:
    exe = Path(sys.executable).parent / "samara"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "samara_mj.cli"]


def _defaults() -> None:
    """preexec_fn: every stop signal at its default in the child, whatever this process was
    started with (a background job ignores SIGINT), so that the child's own handling is tested."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, *SCHEDULER_SIGNALS):
        signal.signal(sig, signal.SIG_DFL)


def _start(argv, cwd) -> subprocess.Popen:
    return subprocess.Popen(_samara() + argv, cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_defaults)




def _children(pid: int) -> list[int]:
    import psutil
    try:
        return [c.pid for c in psutil.Process(pid).children()]
    except psutil.NoSuchProcess:
        return []


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """The kernels loaded once, so that a signal lands in the work."""
    proc = subprocess.run(_samara() + ["drop", "model-5lb", "--duration", "0.01", "--no-rrd"],
                          cwd=tmp_path_factory.mktemp("warm"), capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 1, proc.stderr


@posix
@pytest.mark.slow  # a fresh process: seconds each
@pytest.mark.parametrize("sig", SCHEDULER_SIGNALS, ids=lambda s: s.name)
def test_a_schedulers_signal_stops_a_drop_and_keeps_its_recording(tmp_path, warm, sig):
    from samara_mj.sim.reader import read_recording

    path = tmp_path / "x.rrd"
    proc = _start(["drop", "model-5lb", "--dt", "5e-5", "--duration", "30", "--rrd", str(path)],
                  tmp_path)
    _wait_for(lambda: any(p.name.endswith(".part") for p in tmp_path.iterdir()), proc)
    start = _cpu_seconds([proc.pid])
    _wait_for(lambda: _cpu_seconds([proc.pid]) >= start + 1.0, proc)  # the drop is under way
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, (proc.returncode, err)
    _one_line(err)
    m = re.match(rf"samara: stopped by {sig.name} at t = ([0-9.]+) s", err)
    assert m, err
    times, _ = read_recording(path).series["sink_rate_ft_s"]
    assert abs(times[-1] - float(m.group(1))) < 3e-3  # the recording holds what ran
    assert os.listdir(tmp_path) == ["x.rrd"]


DISPERSION = ["dispersion", "model-5lb", "--n", "400", "--duration", "2", "--vary",
              "wing.tip_mass_lbm=pct:2", "--workers", "2"]


@posix
@pytest.mark.slow  # a fresh process: seconds
def test_a_schedulers_signal_stops_a_study_on_a_pool_and_keeps_its_samples(tmp_path, warm):
    out = tmp_path / "out"
    proc = _start(DISPERSION + ["--out", str(out)], tmp_path)
    workers = _wait_for(lambda: (lambda c: c if len(c) >= 2 else None)(_children(proc.pid)),
                        proc)
    _wait_for(lambda: _cpu_seconds(workers) >= 3.0, proc)  # tens of drops done
    proc.send_signal(signal.SIGUSR1)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGUSR1, (proc.returncode, err)
    _one_line(err)
    m = re.match(r"samara: stopped by SIGUSR1 after (\d+) of 400 samples; wrote the (\d+) "
                 r"finished samples", err)
    assert m and m.group(1) == m.group(2) and int(m.group(1)) > 0, err
    rows = (out / "model-5lb-dispersion-partial-samples.csv").read_text().splitlines()
    assert len(rows) == int(m.group(1)) + 1


@posix
@pytest.mark.slow  # a fresh process: seconds
def test_a_worker_killed_by_the_oom_killer_is_one_line_and_the_samples_are_written(tmp_path,
                                                                                    warm):
    out = tmp_path / "out"
    proc = _start(DISPERSION + ["--out", str(out)], tmp_path)
    workers = _wait_for(lambda: (lambda c: c if len(c) >= 2 else None)(_children(proc.pid)),
                        proc)
    _wait_for(lambda: _cpu_seconds(workers) >= 3.0, proc)  # tens of drops done
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, (proc.returncode, err)
    _one_line(err)
    m = re.match(r"samara: a worker process died, killed by signal 9 \(SIGKILL[^)]*\) after "
                 r"(\d+) of 400 samples; wrote the (\d+) finished samples", err)
    assert m and m.group(1) == m.group(2) and int(m.group(1)) > 0, err
    rows = (out / "model-5lb-dispersion-partial-samples.csv").read_text().splitlines()
    assert len(rows) == int(m.group(1)) + 1
    summary = json.loads((out / "model-5lb-dispersion-partial-summary.json").read_text())
    assert summary["partial"] and "killed by signal 9" in summary["stopped"]


# --- how many samples -----------------------------------------------------------------------

def test_more_samples_than_a_study_holds_is_one_line_and_nothing_runs(capsys, monkeypatch,
                                                                      tmp_path):
    ran = []
    monkeypatch.setattr(ds_run, "run_study", lambda *a, **k: ran.append(1))
    monkeypatch.setattr(ds, "run_study", lambda *a, **k: ran.append(1))
    code = main(["dispersion", "model-5lb", "--n", "1000000", "--vary",
                 "wing.tip_mass_lbm=pct:2", "--out", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and not ran
    assert "--n" in _one_line(err) and f"{ds_keys.MAX_SAMPLES}" in err, err
    assert ds_keys.MAX_SAMPLES <= 100_000  # as a sweep's points from the command line


def test_the_largest_study_starts_its_drops_before_it_has_planned_them_all(monkeypatch):
    planned = []
    real = ds_plan._case

    def counted(*a, **k):
        planned.append(1)
        return real(*a, **k)
    monkeypatch.setattr(ds_plan, "_case", counted)
    study = ds.Study(params("model-5lb"), varies=(ds.parse_vary("wing.tip_mass_lbm=pct:2"),),
                     n=ds_keys.MAX_SAMPLES, duration=0.02)
    at_first_drop = []

    def progress(done, _total):
        if done >= 1:
            at_first_drop.append(len(planned))
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt) as info:
        ds.run_study(study, workers=1, progress=progress)
    assert len(info.value.partial.results) == 1
    # planned as the batch's slots took them: those in flight when the first drop finished
    assert at_first_drop and at_first_drop[0] <= ds_run.SLOTS_PER_THREAD
