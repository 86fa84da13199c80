"""Every wait on a pipe is bounded, and what dead runs left behind is cleaned up.

A named pipe given as an output with no process reading it, one whose reader stopped reading,
and a pipe given as the configuration with no process writing it each end in one line instead of
a hang. The waits are shortened here (PIPE_WAIT_S, PIPE_STALL_S); each call runs on a thread
joined with a deadline, the property under test being that it returns at all.
"""
from __future__ import annotations

import errno
import os
import subprocess
import sys
import threading

import pytest

from samara_mj.core import files
from samara_mj.core.config import ConfigError, load_config

KERNELS = False

#: s a call under test may take before it counts as hanging (a deadline: the bound is the property)
DEADLINE_S = 20.0

pytestmark = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes here")


def _returns(fn, *args, **kwargs):
    """(result, exception) of fn(*args) on a thread, failing the test if it does not return
    within DEADLINE_S."""
    out: dict = {}

    def call():
        try:
            out["result"] = fn(*args, **kwargs)
        except BaseException as err:  # handed to the test
            out["error"] = err

    th = threading.Thread(target=call, daemon=True)
    th.start()
    th.join(DEADLINE_S)
    assert not th.is_alive(), f"{fn.__name__} still waiting after {DEADLINE_S} s"
    return out.get("result"), out.get("error")


@pytest.fixture
def short_waits(monkeypatch):
    monkeypatch.setattr(files, "PIPE_WAIT_S", 0.3)
    monkeypatch.setattr(files, "PIPE_STALL_S", 0.3)


def test_a_pipe_no_process_reads_is_refused_after_its_wait(tmp_path, short_waits):
    fifo = tmp_path / "out.csv"
    os.mkfifo(fifo)
    _, err = _returns(files.write_atomic, fifo, "t_s\n0\n")
    assert isinstance(err, OSError) and err.errno == errno.ENXIO
    assert "no process reads from the pipe" in str(err) and str(fifo) in str(err)
    assert fifo.exists() and os.path.isfile(fifo) is False  # the pipe itself is left as it was


def test_a_pipe_that_is_read_gets_the_whole_output(tmp_path, short_waits):
    fifo = tmp_path / "out.csv"
    os.mkfifo(fifo)
    data = b"x" * (1 << 20)  # more than a pipe holds: the writer waits on the reader
    reader = subprocess.Popen([sys.executable, "-c",
                               "import sys; sys.stdout.write(str(len(open(sys.argv[1], 'rb')"
                               ".read())))", str(fifo)], stdout=subprocess.PIPE, text=True)
    _, err = _returns(files.write_atomic, fifo, data)
    out, _ = reader.communicate(timeout=DEADLINE_S)
    assert err is None and int(out) == len(data)


def test_a_pipe_whose_reader_stopped_reading_fails_instead_of_blocking(tmp_path, short_waits):
    fifo = tmp_path / "out.bin"
    os.mkfifo(fifo)
    # a reader that opens the pipe and never reads: the writer fills it, then waits
    reader = subprocess.Popen([sys.executable, "-c",
                               "import sys, time; f = open(sys.argv[1], 'rb'); time.sleep(30)",
                               str(fifo)])
    try:
        _, err = _returns(files.write_atomic, fifo, b"y" * (4 << 20))
    finally:
        reader.kill()
        reader.wait()
    assert isinstance(err, OSError) and err.errno == errno.ETIMEDOUT
    assert "stopped reading" in str(err)


def test_a_configuration_pipe_no_process_writes_is_one_error(tmp_path, short_waits):
    fifo = tmp_path / "wing.toml"
    os.mkfifo(fifo)
    _, err = _returns(load_config, str(fifo))
    assert isinstance(err, ConfigError)
    assert "no process writes to the pipe" in str(err) and "\n" not in str(err)


def test_a_configuration_pipe_is_read_once_and_read_again_the_same(tmp_path, short_waits):
    # a command that loads its configuration twice (the run, then the recording's copy of it)
    # gets the same text from a pipe that can be read only once
    fifo = tmp_path / "wing.toml"
    os.mkfifo(fifo)
    text = (files.Path(__file__).resolve().parents[1] / "samara_mj" / "configs" /
            "model-5lb.toml").read_bytes()
    writer = subprocess.Popen([sys.executable, "-c",
                               "import sys; open(sys.argv[1], 'wb').write(sys.stdin.buffer.read())",
                               str(fifo)], stdin=subprocess.PIPE)
    writer.stdin.write(text)
    writer.stdin.close()
    first, err = _returns(files.read_input, fifo, 1 << 20)
    writer.wait(timeout=DEADLINE_S)
    assert err is None and first == text
    assert files.read_input(fifo, 1 << 20) == text


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_the_temporary_files_of_dead_runs_are_removed_by_the_next_write(tmp_path):
    dead = _dead_pid()
    stale = [tmp_path / f".out.csv.{dead}.0a1b2c3d.part", tmp_path / f".drop.rrd.{dead}.part"]
    for f in stale:
        f.write_bytes(b"half a file")
    alive = tmp_path / f".out.csv.{os.getppid()}.0a1b2c3d.part"  # a live process's: kept
    alive.write_bytes(b"being written")
    mine = files.temporary_beside(tmp_path / "other.csv")  # this process's own name pattern
    mine.write_bytes(b"in progress")
    files.write_atomic(tmp_path / "new.csv", "t_s\n")
    assert not any(f.exists() for f in stale)
    assert alive.exists() and mine.exists() and (tmp_path / "new.csv").read_text() == "t_s\n"


def test_a_name_too_long_for_the_file_system_is_refused_before_the_work(tmp_path):
    with pytest.raises(files.OutputRefused, match="longer than 255 bytes"):
        files.check_output(tmp_path / ("x" * 260 + ".csv"))
    # 240 characters fit, and so does the temporary name it is written under first
    long = tmp_path / ("y" * 236 + ".csv")
    files.write_atomic(long, "ok")
    assert long.read_text() == "ok"
    assert len(files.temporary_beside(long).name.encode()) <= files.NAME_MAX


def test_a_configuration_name_too_long_to_look_up_is_bad_input():
    # the operating system refuses the name itself (ENAMETOOLONG): a ConfigError, one line
    with pytest.raises(ConfigError, match="File name too long") as err:
        load_config("x" * 300 + ".toml")
    assert "\n" not in str(err.value)
