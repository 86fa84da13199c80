"""Faults in what the program is given besides its flags, and in what it echoes: environment
variables the libraries read at import, a closed stderr, a display that cannot be opened, a
file named .rrd that is no recording, outputs named '-' or ending in a separator, and values
too long to echo. Each is one line on stderr (none where stderr is closed) and exit 2 for bad
input, 1 for a failure; never a traceback.

Where the environment matters the command runs in a fresh process (``python -m samara_mj``).
"""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from samara_mj import cli
from samara_mj.cli import view
from samara_mj.cli.common import ECHO_LIMIT, BadInput, capped

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _samara(argv, tmp_path, *, env=None, preexec=None, **kw) -> subprocess.CompletedProcess:
    full = {**os.environ, **(env or {})}
    for key in [k for k, v in (env or {}).items() if v is None]:
        full.pop(key)
    full.pop("SAMARA_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "samara_mj", *argv], cwd=tmp_path, env=full,
                          capture_output=True, text=True, timeout=300, preexec_fn=preexec, **kw)


def _lines(stderr: str) -> list[str]:
    """stderr's lines, less the compile display (a cold cache)."""
    return [line for line in stderr.splitlines() if not line.startswith("samara: compiling")]


# environment variables

@pytest.mark.slow  # fresh processes
@pytest.mark.parametrize("name, value, words", [
    ("NUMBA_NUM_THREADS", "0", ["NUMBA_NUM_THREADS", "integer >= 1", "'0'"]),
    ("NUMBA_NUM_THREADS", "-3", ["NUMBA_NUM_THREADS", "integer >= 1", "'-3'"]),
    ("NUMBA_NUM_THREADS", "two", ["NUMBA_NUM_THREADS", "integer >= 1", "'two'"]),
    ("MUJOCO_GL", "bogus", ["MUJOCO_GL", "glfw", "egl", "osmesa", "disable", "'bogus'"]),
], ids=lambda v: v if isinstance(v, str) else None)
def test_a_bad_library_variable_is_one_line_naming_it_and_exit_2(tmp_path, name, value, words):
    proc = _samara(["steady", "model-5lb", "--json"], tmp_path, env={name: value})
    assert proc.returncode == EXIT_BAD_INPUT and proc.stdout == "", proc.stderr
    lines = _lines(proc.stderr)
    assert len(lines) == 1 and lines[0].startswith(f"samara: error: {name}: "), proc.stderr
    assert all(w in lines[0] for w in words), lines[0]
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr


@pytest.mark.slow  # a fresh process
def test_an_empty_numba_num_threads_is_unset_not_a_warning(tmp_path):
    proc = _samara(["steady", "model-5lb", "--json"], tmp_path, env={"NUMBA_NUM_THREADS": ""})
    assert proc.returncode == EXIT_OK and _lines(proc.stderr) == [], proc.stderr


def test_the_accepted_library_variables_pass():
    for env in ({}, {"NUMBA_NUM_THREADS": "1"}, {"NUMBA_NUM_THREADS": " 4 "},
                {"MUJOCO_GL": "EGL"}, {"MUJOCO_GL": "osmesa"}, {"MUJOCO_GL": "disable"},
                {"MUJOCO_GL": ""}, {"MUJOCO_GL": "glfw"}):
        cli.check_environment(dict(env))
    with pytest.raises(BadInput, match="MUJOCO_GL"):
        cli.check_environment({"MUJOCO_GL": "vulkan"})


# a closed stderr

def _closed_stderr(argv, tmp_path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "samara_mj", *argv], cwd=tmp_path,
                          stdout=subprocess.PIPE, text=True, timeout=300,
                          preexec_fn=lambda: os.close(2))


@pytest.mark.slow  # fresh processes
def test_with_stderr_closed_bad_input_still_exits_2_and_a_run_still_runs(tmp_path):
    bad = _closed_stderr(["steady", "model-5lb", "--method", "nope"], tmp_path)
    assert bad.returncode == EXIT_BAD_INPUT and bad.stdout == ""
    good = _closed_stderr(["steady", "model-5lb", "--json"], tmp_path)
    assert good.returncode == EXIT_OK and '"converged": true' in good.stdout
    assert list(tmp_path.iterdir()) == []  # nothing took descriptor 2 and wrote a file


# samara view

@pytest.mark.slow  # a fresh process
def test_view_on_a_display_that_cannot_be_opened_is_one_line(tmp_path):
    pytest.importorskip("glfw")
    if not sys.platform.startswith("linux"):
        pytest.skip("an X11 display name")
    proc = _samara(["view", "model-5lb"], tmp_path,
                   env={"DISPLAY": ":4242", "WAYLAND_DISPLAY": None})
    assert proc.returncode == EXIT_FAILED and proc.stdout == "", proc.stderr
    lines = _lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("samara: cannot open the MuJoCo viewer: the display cannot be "
                               "opened") and ":4242" in lines[0]
    assert "GLFWError" not in proc.stderr and "warnings.warn" not in proc.stderr


@pytest.mark.parametrize("content, words", [
    (bytes(range(256)) * 20, ["not a Rerun recording"]),
    (b"", ["empty"]),
    (b"RRF", ["not a Rerun recording"]),
], ids=["random", "empty", "cut"])
@pytest.mark.parametrize("display", [None, ":0"], ids=["headless", "display"])
def test_view_of_a_file_that_is_not_a_recording_is_bad_input(tmp_path, capsys, monkeypatch,
                                                            content, words, display):
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if display is None:
        monkeypatch.delenv("DISPLAY", raising=False)
    else:
        monkeypatch.setenv("DISPLAY", display)
    opened = []
    monkeypatch.setattr(view, "spawn_and_open", opened.append)
    path = tmp_path / "x.rrd"
    path.write_bytes(content)
    code, out, err = run(capsys, "view", str(path))
    assert code == EXIT_BAD_INPUT and out == "" and opened == []
    assert err.count("\n") == 1 and err.startswith(f"samara: error: view: {path}")
    assert all(w in err for w in words) and "rerun " not in err


# outputs named '-' or ending in a separator

@pytest.mark.parametrize("argv, flag", [
    (["drop", "model-5lb", "--duration", "0.05", "--no-rrd", "--csv", "-"], "--csv"),
    (["drop", "model-5lb", "--duration", "0.05", "--no-rrd", "--parquet", "-"], "--parquet"),
    (["drop", "model-5lb", "--duration", "0.05", "--rrd", "-"], "--rrd"),
    (["mjcf", "model-5lb", "-o", "-"], "-o"),
], ids=lambda v: v if isinstance(v, str) else None)
def test_an_output_named_dash_is_refused_not_a_file_named_dash(tmp_path, capsys, monkeypatch,
                                                               argv, flag):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert code == EXIT_BAD_INPUT and out == "" and err.count("\n") == 1, err
    assert err.startswith(f"samara: error: {flag}: '-'") and "/dev/stdout" in err
    assert not (tmp_path / "-").exists()


@pytest.mark.parametrize("argv, flag", [
    (["drop", "model-5lb", "--duration", "0.05", "--no-rrd", "--csv", "newdir/"], "--csv"),
    (["drop", "model-5lb", "--duration", "0.05", "--rrd", "newdir/"], "--rrd"),
    (["mjcf", "model-5lb", "-o", "newdir/"], "-o"),
], ids=lambda v: v if isinstance(v, str) else None)
def test_an_output_ending_in_a_separator_names_a_folder(tmp_path, capsys, monkeypatch, argv,
                                                        flag):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert code == EXIT_BAD_INPUT and out == "" and err.count("\n") == 1, err
    assert err.startswith(f"samara: error: {flag}: newdir/ names a folder"), err
    assert not (tmp_path / "newdir").exists()


# long values echoed

LONG = "x" * 65_000


@pytest.mark.parametrize("argv", [
    ["drop", "model-5lb", "--duration", "0.05", "--no-rrd", "--csv", "o.csv", "--channels", LONG],
    ["drop", "model-5lb", "--duration", "0.05", "--no-rrd", "--csv", "o.csv", "--channels",
     LONG + ","],
    ["steady", "model-5lb", "--set", f"{LONG}=3"],
    ["steady", "c" * 250],  # a name the file system takes: not found, and not a built-in
    ["steady", "model-5lb", "--method", LONG],
    ["view", LONG + ".rrd"],
    ["view", "v" * 250 + ".rrd"],
], ids=["channel", "channels", "set-key", "config", "choice", "view-too-long", "view-missing"])
def test_a_long_value_is_echoed_cut_short(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert code == EXIT_BAD_INPUT and out == "" and err.count("\n") == 1, err[:300]
    assert len(err) < 600, err[:300]
    assert "..." in err and "characters)" in err, err


def test_capped_keeps_short_words_and_cuts_long_ones():
    assert capped("--out: /a/b is not a directory") == "--out: /a/b is not a directory"
    path = "/home/user/" + "deep/" * 20 + "model-5lb-drop.rrd"  # 129 characters
    shown = capped(f"cannot write {path}: No space left on device")
    assert shown.startswith("cannot write /home/user/deep/") and "drop.rrd" in shown
    assert f"({len(path) + 1} characters)" in shown and shown.endswith("device")
    word = capped("k " + "y" * 1000)
    assert len(word) < ECHO_LIMIT + 30 and word.startswith("k yyy")
    assert len(capped("a " * 50_000)) <= 2000
