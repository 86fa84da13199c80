"""Watching a drop live: ``--connect`` streams the recording to a running Rerun viewer and
``--serve`` serves it from the drop's own process; the ``.rrd`` is the offline one either way.

The viewer here is Rerun's own binary without a window: ``rerun --port PORT --save FILE`` hosts
the gRPC proxy an SDK streams to and writes what arrives into FILE (``rerun --connect URL --save
FILE`` does the same as a viewer of a server). The binary is the one installed with rerun-sdk:
``.venv/bin/rerun`` (:func:`samara_mj.cli.view.rerun_executable`) is a Python wrapper that runs
``rerun_cli/rerun`` as its child and kills it on Ctrl-C before it has saved, so the child is run
itself, and stopped with SIGINT, Rerun's documented way to end a save. Where it cannot start, the
tests that need it are skipped with the reason.

The drops are 0.3 s of model-5lb (it does not reach lunar rotation: exit 1); the in-process
checks drive the recorder by hand with the synthetic drop of tests/test_recording.py.
"""
from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from samara_mj import cli
from samara_mj.cli import parsers
from samara_mj.cli import sim as cli_sim
from samara_mj.cli.view import rerun_executable
from samara_mj.sim import recording
from samara_mj.sim.reader import content_digest, read_recording
from samara_mj.sim.recording import DropRecorder
from tests.test_recording import run as synthetic_run

EXIT_FAILED, EXIT_BAD_INPUT = 1, 2
DROP = ("drop", "model-5lb", "--duration", "0.3")


def free_port() -> int:
    """A port nothing listens on now (bound to port 0 and released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rerun_binary() -> str | None:
    """Rerun's executable itself (the child of the .venv/bin/rerun wrapper), else the wrapper."""
    try:
        import rerun_cli
        real = Path(rerun_cli.__file__).parent / ("rerun.exe" if os.name == "nt" else "rerun")
        if real.is_file():
            return str(real)
    except ImportError:
        pass
    return rerun_executable()


def listening(port: int) -> bool:
    with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.2):
        return True
    return False


@contextlib.contextmanager
def viewer(*args: str, port: int):
    """A windowless Rerun with these arguments, listening on `port` (skipped where it cannot
    start); stopped with SIGINT and waited for on the way out, so that its --save is whole."""
    exe = rerun_binary()
    if exe is None:
        pytest.skip("no rerun executable is installed beside this Python")
    log = open(os.devnull, "wb")
    try:
        proc = subprocess.Popen([exe, *args], stdout=log, stderr=subprocess.PIPE)
    except OSError as err:
        log.close()
        pytest.skip(f"the rerun executable cannot start: {err}")
    try:
        deadline = time.monotonic() + 30.0
        while not listening(port):
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                why = (proc.communicate()[1] or b"").decode(errors="replace").strip()
                pytest.skip(f"rerun did not start listening on {port}: {why[-300:] or 'no message'}")
            time.sleep(0.1)
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
        log.close()


def samara(*argv: str, cwd, timeout: float = 900.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "samara_mj", *argv], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout)


def said(stderr: str) -> list[str]:
    """The lines of stderr besides the kernels' compile progress (a cold numba cache)."""
    return [ln for ln in stderr.splitlines() if ln and not ln.startswith("samara: compiling")]


def summary(path):
    with warnings.catch_warnings():  # a viewer's --save has no footer: Rerun warns on reading
        warnings.simplefilter("ignore")
        return read_recording(path), content_digest(path)


# --- the CLI ------------------------------------------------------------------------------------

def test_a_drop_streamed_to_a_viewer_holds_what_its_file_holds(tmp_path):
    port = free_port()
    with viewer("--port", str(port), "--save", str(tmp_path / "stream.rrd"), port=port):
        proc = samara(*DROP, "--connect", f"rerun+http://127.0.0.1:{port}/proxy",
                      "--rrd", "file.rrd", "--json", cwd=tmp_path)
    assert proc.returncode == EXIT_FAILED, proc.stderr      # 0.3 s: no lunar rotation yet
    assert said(proc.stderr) == [], proc.stderr
    d = json.loads(proc.stdout)
    assert d["rrd"] == "file.rrd"
    assert d["live"]["streamed"] is True and d["live"]["notes"] == [] and not d["live"]["error"]
    file, file_digest = summary(tmp_path / "file.rrd")
    stream, stream_digest = summary(tmp_path / "stream.rrd")
    assert file.entity_paths == stream.entity_paths and "/world/vehicle" in file.entity_paths
    assert file.n_frames == stream.n_frames > 10 and file.n_times == stream.n_times > 100
    assert {k: len(v[0]) for k, v in file.series.items()} == \
        {k: len(v[0]) for k, v in stream.series.items()}
    assert file.recording_id == stream.recording_id
    assert file_digest == stream_digest                     # every row, the blueprint's views


def test_connect_to_a_closed_port_warns_once_and_records_the_file_only(tmp_path):
    port = free_port()                                      # nothing listens there
    t0 = time.monotonic()
    proc = samara(*DROP, "--connect", str(port), "--rrd", "file.rrd", "--json", cwd=tmp_path)
    wall = time.monotonic() - t0
    assert proc.returncode == EXIT_FAILED, proc.stderr
    lines = said(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("samara: warning: --connect: the stream could not reach a Rerun "
                               f"viewer at rerun+http://127.0.0.1:{port}/proxy")
    assert "file.rrd only" in lines[0]
    d = json.loads(proc.stdout)
    assert d["live"]["streamed"] is False and len(d["live"]["notes"]) == 1
    s, _ = summary(tmp_path / "file.rrd")
    assert s.n_frames > 10 and "/world/vehicle" in s.entity_paths
    # the drop itself is under a second: no 5 s connection attempt, none at the end
    assert wall - d["wall_s"] < 180  # the kernels may compile in a cold cache


@pytest.mark.slow  # a fresh process drawing or serving a drop: seconds each
def test_a_served_drop_reaches_a_viewer_that_connects_after_it_ended(tmp_path):
    port, viewer_port = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "samara_mj", *DROP, "--serve", str(port),
                             "--serve-for", "120", "--rrd", "served.rrd", "--json"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        deadline = time.monotonic() + 900
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            if not line:
                break
            if not line.startswith("samara: compiling"):
                lines.append(line.rstrip("\n"))
            if "still serving" in line:
                break
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        assert lines[0] == f"samara: serving the drop live at {url}; watch it with: rerun {url}"
        assert lines[1] == (f"samara: the drop has ended and served.rrd is written; still serving "
                            f"it at {url} for 120 s (--serve-for), until Ctrl-C or SIGTERM")
        assert proc.poll() is None                          # it serves on
        late = tmp_path / "late.rrd"
        with viewer("--connect", url, "--port", str(viewer_port), "--save", str(late),
                    port=viewer_port):
            time.sleep(3.0)                                 # what the server kept comes over
        proc.send_signal(signal.SIGTERM)                    # the way to stop serving
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == EXIT_FAILED, err              # the drop's own outcome, not 143
    assert said(err) == [], err
    d = json.loads(out)
    assert d["live"]["serve"] == url and d["live"]["serve_for_s"] == 120
    served, served_digest = summary(tmp_path / "served.rrd")
    got, got_digest = summary(late)
    assert got.entity_paths == served.entity_paths and got.n_frames == served.n_frames > 10
    assert got_digest == served_digest
    assert not listening(port)                              # the server is down


# --- the recorder -------------------------------------------------------------------------------

def test_a_recording_streamed_to_a_viewer_is_the_offline_one(tmp_path):
    port = free_port()
    with viewer("--port", str(port), "--save", str(tmp_path / "stream.rrd"), port=port):
        live = synthetic_run(tmp_path / "live.rrd", connect=str(port))
    synthetic_run(tmp_path / "offline.rrd")
    assert live.connect_url == f"rerun+http://127.0.0.1:{port}/proxy" and live.live_notes == []
    digests = {summary(tmp_path / f)[1] for f in ("live.rrd", "offline.rrd", "stream.rrd")}
    assert len(digests) == 1


def test_a_viewer_lost_during_the_drop_costs_the_stream_not_the_file(tmp_path):
    port = free_port()
    with viewer("--port", str(port), "--save", str(tmp_path / "stream.rrd"), port=port) as v:
        rec = DropRecorder(tmp_path / "live.rrd", name="synthetic", recording_id="synthetic-1",
                           connect=str(port), sample_batch=64)
        with rec:
            for i in range(1, 3001):
                rec.add_sample(i * 1e-3, sink_rate_ft_s=float(i))
                if i == 1000:
                    v.kill()                                # the viewer is gone mid-drop
                    v.wait()
            t0 = time.monotonic()
        closing = time.monotonic() - t0
    assert closing < recording.LIVE_FLUSH_S + 10.0
    s, _ = summary(tmp_path / "live.rrd")
    assert s.n_times == 3000 and s.last == {"sink_rate_ft_s": 3000.0}
    assert rec.live_error                                   # said, not raised


def test_a_closed_port_never_holds_the_recorder_up(tmp_path):
    port = free_port()
    t0 = time.monotonic()
    rec = synthetic_run(tmp_path / "r.rrd", connect=f"rerun+http://127.0.0.1:{port}/proxy")
    assert time.monotonic() - t0 < 4.0        # Rerun alone would try for 5 s, then 5 s more
    assert rec.connect_url is None and "connection refused" in rec.live_notes[0]
    synthetic_run(tmp_path / "offline.rrd")
    assert summary(tmp_path / "r.rrd")[1] == summary(tmp_path / "offline.rrd")[1]


def test_a_served_recording_stops_serving_when_asked(tmp_path):
    port = free_port()
    rec = synthetic_run(tmp_path / "r.rrd", serve=("127.0.0.1", port))
    assert rec.serving and listening(port) and rec.serve_url.endswith(f":{port}/proxy")
    rec.stop_serving()
    rec.stop_serving()                                      # idempotent
    assert not rec.serving and not listening(port)


def test_serving_after_the_drop_is_bounded_and_ends_on_a_signal(capsys):
    class Served:
        path, serve_url, serving, stops = "r.rrd", "rerun+http://127.0.0.1:1/proxy", True, 0

        def stop_serving(self):
            self.stops += 1
            self.serving = False
    rec = Served()
    t0 = time.monotonic()
    cli_sim.serve_on(rec, 0.3)
    assert 0.3 <= time.monotonic() - t0 < 2.0 and rec.stops == 1
    assert capsys.readouterr().err.count("\n") == 1

    def interrupted(_):
        raise cli.Terminated(signal.SIGTERM)
    rec = Served()
    cli_sim.serve_on(rec, 3600.0, sleep=interrupted)        # SIGTERM ends the wait, quietly
    assert rec.stops == 1 and "for 3600 s" in capsys.readouterr().err
    rec = Served()
    cli_sim.serve_on(rec, 0.0)                              # --serve-for 0: no wait, no line
    assert rec.stops == 1 and capsys.readouterr().err == ""


# --- the flags ----------------------------------------------------------------------------------

def test_a_viewer_is_named_by_a_url_rerun_accepts_or_a_port():
    assert parsers.VIEWER_URL == recording.DEFAULT_VIEWER_URL
    assert recording.viewer_url("9877") == "rerun+http://127.0.0.1:9877/proxy"
    for good in ("rerun+http://127.0.0.1:9876/proxy", "rerun+https://example.org:443/proxy",
                 "rerun://host:1234/proxy"):
        assert recording.viewer_url(good) == good
    for bad in ("", "http://127.0.0.1:9876/proxy", "rerun+http://127.0.0.1:9876/catalog",
                "70000", "garbage"):
        with pytest.raises(ValueError):
            recording.viewer_url(bad)
    assert recording.viewer_address("rerun+http://[::1]:9000/proxy") == ("::1", 9000)
    assert recording.serve_address("9877") == ("127.0.0.1", 9877)
    assert recording.serve_address("0.0.0.0:9877") == ("0.0.0.0", 9877)
    assert recording.serve_address("[::1]:9877") == ("::1", 9877)
    for bad in ("", "x", "0", "65536", "host:", "1.2.3.4:port"):
        with pytest.raises(ValueError):
            recording.serve_address(bad)


def _bad(capsys, *argv: str) -> str:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    assert code == EXIT_BAD_INPUT and out == "", (code, err)
    assert err.count("\n") == 1 and err.startswith("samara: error: "), err
    return err


@pytest.mark.parametrize("argv, says", [
    (("--connect", "http://127.0.0.1:9876/proxy"), "--connect: invalid endpoint"),
    (("--connect", ""), "--connect: the URL is empty"),
    (("--connect", "--no-rrd"), "--connect: streams the recording, and --no-rrd asks for none"),
    (("--serve", "--no-rrd"), "--serve: streams the recording"),
    (("--serve", "99999"), "--serve: expected PORT or HOST:PORT"),
    (("--serve-for", "5"), "--serve-for: says how long --serve serves; give --serve too"),
    (("--serve", "9877", "--serve-for", "-1"), "--serve-for"),
])
def test_bad_live_flags_are_refused_before_the_drop(tmp_path, capsys, monkeypatch, argv, says):
    monkeypatch.chdir(tmp_path)
    err = _bad(capsys, *DROP, *argv)
    assert says in err
    assert not (tmp_path / "recordings").exists()           # refused before anything ran


def test_a_port_in_use_is_refused_before_the_drop(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        err = _bad(capsys, *DROP, "--serve", str(port))
        assert f"--serve: cannot listen on 127.0.0.1:{port}: address already in use" in err
        err = _bad(capsys, "compare", "model-5lb", "--duration", "0.3", "--serve", str(port))
        assert "--serve: cannot listen" in err
    assert not (tmp_path / "recordings").exists()
