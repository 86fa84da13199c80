"""Reliability (issue 6): whatever goes in and whatever the physics does, `samara` gives a right
answer or says in one line what went wrong, and leaves no corrupt file or silent wrong number.

* bad input: a catalogue through every command (exit 2, one line naming the key, file or flag,
  nothing on stdout, nothing written), and a property test of random values at every numeric key;
* numerical faults: a time step too large for the cords, a state MuJoCo resets, a configuration
  with no lunar rotation, a Newton that cannot finish: exit 1, the reason, no numbers;
* files: Ctrl-C in the middle of a real drop (a subprocess), a fault in the middle of a
  recording, atomic ``-o``: a complete readable file or none, never a ``.part`` left behind;
* determinism: the same command gives the same JSON (timing keys apart) and the same recording;
* safety: configurations are data (TOML only), paths are never handed to a shell.

`tests/test_cli.py` has the catalogue for `samara steady`; this one exercises the other commands
and the remaining kinds of bad input.
"""
from __future__ import annotations

import ast
import contextlib
import importlib.util
import io
import json
import math
import os
import re
import signal
import stat
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from samara_mj import cli
from samara_mj.core.config import KEYS, dump_toml, load_config

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

STEADY_NUMBERS = ("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg", "flap_angle_deg",
                  "tip_twist_deg", "tip_alpha_deg", "inflow_ft_s", "thrust_lbf")
STEADY_FAILURES = ("no_start", "max_iterations", "stalled", "singular", "slack_cord", "no_spin",
                   "unstable")
DROP_NUMBERS = ("time_to_steady_s", "sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg")
SAMPLE_DT = 2e-3  # s between a drop's series samples (DropOptions.sample_dt)


def run(cap, *argv: str) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of `samara ARGV` run in-process (cap: capsys or capfd)."""
    code = cli.main(list(argv))
    out, err = cap.readouterr()
    return code, out, err


def _no_constant(name: str):
    raise AssertionError(f"non-standard JSON constant {name} in the output")


def strict_json(text: str):
    """JSON that Python's default parser would also accept with NaN / Infinity refused."""
    return json.loads(text, parse_constant=_no_constant)


def _samara() -> list[str]:
    """The installed console script (as a user runs it), or the module."""
    exe = Path(sys.executable).parent / ("samara.exe" if os.name == "nt" else "samara")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "samara_mj.cli"]


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


# --- 1. the catalogue of bad input ------------------------------------------------------------

def _cfg() -> dict:
    return load_config("model-5lb", fill_derived=False)


def _edit(fn) -> bytes:
    cfg = _cfg()
    fn(cfg)
    return dump_toml(cfg).encode()


def _set(table, key, value):
    return lambda cfg: cfg[table].__setitem__(key, value)


def _del(table, key):
    return lambda cfg: cfg[table].pop(key)


FILES = {  # written into tmp_path before each case: name -> bytes (None: a directory)
    "broken.toml": lambda: b'name = "broken"\n[wing\nspan_in = 7.5\n',
    "unterminated.toml": lambda: b'name = "no end\n',
    "centrebody.toml": lambda: dump_toml(_cfg()).replace("[centerbody]", "[centrebody]").encode(),
    "spam_key.toml": lambda: _edit(_set("wing", "spam_in", 7.5)),
    "string_strips.toml": lambda: _edit(_set("model", "strips", "24")),
    "no_chord.toml": lambda: _edit(_del("wing", "chord_in")),
    "nan_tip_mass.toml": lambda: _edit(_set("wing", "tip_mass_lbm", math.nan)),
    "inf_stiffness.toml": lambda: _edit(_set("model", "cord_stiffness_lb_ft", math.inf)),
    "zero_strips.toml": lambda: _edit(_set("model", "strips", 0)),
    "triangle.toml": lambda: _edit(_set("centerbody", "inertia_z_lb_in2", 40.0)),
    "tip_cg_aft.toml": lambda: _edit(_set("wing", "tip_cg_pct_chord", 100.5)),
    "latin1.toml": lambda: 'name = "caf\u00e9"\n'.encode("latin-1"),
    "utf16.toml": lambda: dump_toml(_cfg()).encode("utf-16"),
    "empty.toml": lambda: b"",
    "table_as_value.toml": lambda: b'name = "x"\nwing = 3\n',
    "adir.toml": None,
    "outdir": None,
}

# (id, argv with {tmp} for the temporary folder, texts the error line must contain)
BAD_INPUT = [
    # samara drop: files
    ("drop-broken-toml", ["drop", "{tmp}/broken.toml"], ["broken.toml", "not valid TOML"]),
    ("drop-unterminated-string", ["drop", "{tmp}/unterminated.toml"],
     ["unterminated.toml", "TOML"]),
    ("drop-unknown-table-file", ["drop", "{tmp}/centrebody.toml"],
     ["centrebody", "did you mean 'centerbody'"]),
    ("drop-unknown-key-file", ["drop", "{tmp}/spam_key.toml"],
     ["wing.spam_in", "did you mean 'wing.span_in'"]),
    ("drop-wrong-type-file", ["drop", "{tmp}/string_strips.toml"], ["model.strips", "integer"]),
    ("drop-missing-key-file", ["drop", "{tmp}/no_chord.toml"], ["wing.chord_in", "missing"]),
    ("drop-nan-tip-mass-file", ["drop", "{tmp}/nan_tip_mass.toml"],
     ["wing.tip_mass_lbm", "finite"]),
    ("drop-inf-stiffness-file", ["drop", "{tmp}/inf_stiffness.toml"],
     ["model.cord_stiffness_lb_ft", "finite"]),
    ("drop-zero-strips-file", ["drop", "{tmp}/zero_strips.toml"], ["model.strips"]),
    ("drop-triangle-file", ["drop", "{tmp}/triangle.toml"],
     ["centerbody.inertia_z_lb_in2", "triangle"]),
    ("drop-tip-cg-aft-of-chord-file", ["drop", "{tmp}/tip_cg_aft.toml"],
     ["wing.tip_cg_pct_chord", "100"]),
    ("drop-missing-file", ["drop", "{tmp}/nowhere.toml"], ["{tmp}/nowhere.toml", "not found"]),
    ("drop-directory", ["drop", "{tmp}/adir.toml"], ["{tmp}/adir.toml", "directory"]),
    ("drop-latin1-file", ["drop", "{tmp}/latin1.toml"], ["latin1.toml", "UTF-8"]),
    ("drop-utf16-file", ["drop", "{tmp}/utf16.toml"], ["utf16.toml", "UTF-8"]),
    ("drop-empty-file", ["drop", "{tmp}/empty.toml"], ["missing key centerbody.mass_lbm"]),
    ("drop-table-as-value", ["drop", "{tmp}/table_as_value.toml"], ["wing", "table"]),
    # samara drop: --set
    ("drop-unknown-key-set", ["drop", "model-1.5lb", "--set", "centerbody.mass_lb=1"],
     ["centerbody.mass_lb", "did you mean 'centerbody.mass_lbm'"]),
    ("drop-zero-mass", ["drop", "model-5lb", "--set", "centerbody.mass_lbm=0"],
     ["centerbody.mass_lbm", "> 0"]),
    ("drop-zero-stiffness", ["drop", "model-5lb", "--set", "model.cord_stiffness_lb_ft=0"],
     ["model.cord_stiffness_lb_ft"]),
    # samara drop: flags
    ("drop-dt-zero", ["drop", "model-5lb", "--dt", "0"], ["--dt", "0"]),
    ("drop-dt-negative", ["drop", "model-5lb", "--dt=-1e-4"], ["--dt", "-1e-4"]),
    ("drop-dt-negative-as-flag", ["drop", "model-5lb", "--dt", "-1e-4"], ["--dt"]),
    ("drop-dt-nan", ["drop", "model-5lb", "--dt", "nan"], ["--dt", "nan"]),
    ("drop-dt-too-large", ["drop", "model-1.5lb", "--dt", "2e-3"], ["dt", "too large"]),
    ("drop-dt-text", ["drop", "model-5lb", "--dt", "fast"], ["--dt", "fast"]),
    ("drop-duration-zero", ["drop", "model-5lb", "--duration", "0"], ["--duration"]),
    ("drop-duration-negative", ["drop", "model-5lb", "--duration=-5"], ["--duration", "-5"]),
    ("drop-duration-inf", ["drop", "model-5lb", "--duration", "inf"], ["--duration", "inf"]),
    ("drop-duration-no-value", ["drop", "model-5lb", "--duration"], ["--duration"]),
    ("drop-spin-negative", ["drop", "model-5lb", "--spin=-2"], ["--spin"]),
    ("drop-sink-nan", ["drop", "model-5lb", "--sink", "nan"], ["--sink"]),
    ("drop-rrd-is-a-directory", ["drop", "model-5lb", "--rrd", "{tmp}/outdir"],
     ["--rrd", "{tmp}/outdir", "directory"]),
    ("drop-rrd-under-a-file", ["drop", "model-5lb", "--rrd", "{tmp}/broken.toml/x.rrd"],
     ["--rrd", "not a directory"]),
    # samara mjcf
    ("mjcf-out-is-a-directory", ["mjcf", "model-5lb", "-o", "{tmp}/outdir"],
     ["-o", "{tmp}/outdir"]),
    ("mjcf-unknown-table-set", ["mjcf", "model-5lb", "--set", "wingz.span_in=1"],
     ["wingz.span_in", "did you mean 'wing.span_in'"]),
    ("mjcf-zero-inertia", ["mjcf", "model-5lb", "--set", "centerbody.inertia_xy_lb_in2=0"],
     ["centerbody.inertia_xy_lb_in2"]),
    ("mjcf-negative-chord", ["mjcf", "model-5lb", "--set", "wing.chord_in=-4"], ["wing.chord_in"]),
    ("mjcf-zero-tip-rod-inertia", ["mjcf", "model-5lb", "--set", "model.tip_rod_inertia_lb_in2=0"],
     ["model.tip_rod_inertia_lb_in2"]),
    ("mjcf-strips-401", ["mjcf", "model-5lb", "--set", "model.strips=401"], ["model.strips", "400"]),
    ("mjcf-negative-fabric", ["mjcf", "model-5lb", "--set", "model.fabric_mass_lbm=-0.01"],
     ["model.fabric_mass_lbm"]),
    ("mjcf-array-value", ["mjcf", "model-5lb", "--set", "wing.span_in=[1, 2]"],
     ["wing.span_in", "number"]),
    ("mjcf-design-b-without-wing", ["mjcf", "design-b"], ["design-b", "wing.span_in"]),
    ("mjcf-missing-file", ["mjcf", "{tmp}/nowhere.toml"], ["nowhere.toml", "not found"]),
    ("mjcf-tip-too-light-for-mujoco", ["mjcf", "model-5lb", "--set", "wing.tip_mass_lbm=1e-20"],
     ["MuJoCo"]),
    # samara compare
    ("compare-cant-text", ["compare", "model-5lb", "--cant", "abc"], ["--cant", "abc"]),
    ("compare-cant-nan", ["compare", "model-5lb", "--cant", "nan"], ["--cant", "nan"]),
    ("compare-cant-inf", ["compare", "model-5lb", "--cant", "inf"], ["--cant", "inf"]),
    ("compare-negative-diameter", ["compare", "model-5lb", "--set", "centerbody.diameter_in=-5"],
     ["centerbody.diameter_in"]),
    ("compare-dt-too-large", ["compare", "model-5lb", "--dt", "5e-3"], ["dt", "too large"]),
    ("compare-rrd-missing-directory", ["compare", "model-5lb", "--rrd", "{tmp}/nodir/c.rrd"],
     ["--rrd", "does not exist"]),
    ("compare-triangle-set", ["compare", "model-5lb", "--set", "centerbody.inertia_xy_lb_in2=5"],
     ["centerbody.inertia_z_lb_in2", "centerbody.inertia_xy_lb_in2"]),
    ("compare-design-b-part-of-wing", ["compare", "design-b", "--set", "wing.span_in=10"],
     ["wing.tip_mass_lbm"]),
    ("compare-unknown-key-set", ["compare", "model-5lb", "--set", "air.densty_slug_ft3=0.002"],
     ["air.densty_slug_ft3", "did you mean 'air.density_slug_ft3'"]),
    ("compare-minus-inf-gravity", ["compare", "model-5lb", "--set", "air.gravity_ft_s2=-inf"],
     ["air.gravity_ft_s2"]),
    ("compare-utf16-file", ["compare", "{tmp}/utf16.toml"], ["utf16.toml", "UTF-8"]),
    # samara sweep and samara design
    ("sweep-vary-malformed", ["sweep", "model-5lb", "--vary", "wing.span_in=5:10"],
     ["--vary", "START:STOP:N"]),
    ("sweep-vary-unknown-key", ["sweep", "model-5lb", "--vary", "wing.spam_in=5:10:3"],
     ["wing.spam_in", "did you mean 'wing.span_in'"]),
    ("sweep-vary-nan", ["sweep", "model-5lb", "--vary", "wing.span_in=5:nan:3"],
     ["--vary", "finite"]),
    ("sweep-vary-negative-span", ["sweep", "model-5lb", "--vary", "wing.span_in=-5:10:3"],
     ["wing.span_in"]),
    ("sweep-workers-zero", ["sweep", "model-5lb", "--vary", "wing.span_in=5:10:3", "--workers", "0"],
     ["--workers"]),
    ("sweep-out-is-a-file", ["sweep", "model-5lb", "--vary", "wing.span_in=5:10:3",
                             "--out", "{tmp}/broken.toml"], ["--out", "{tmp}/broken.toml"]),
    ("sweep-out-under-a-file", ["sweep", "model-5lb", "--vary", "wing.span_in=5:10:3",
                                "--out", "{tmp}/broken.toml/sub"], ["--out", "not a directory"]),
    ("design-cone-95", ["design", "design-a", "--sink", "100", "--spin", "25", "--cone", "95"],
     ["cone"]),
    ("design-sink-nan", ["design", "design-a", "--sink", "nan", "--spin", "25", "--cone", "30"],
     ["--sink"]),
    ("design-unknown-key", ["design", "design-a", "--sink", "100", "--spin", "25", "--cone", "30",
                            "--set", "wing.spam=1"], ["wing.spam", "did you mean"]),
    # samara steady: the kinds tests/test_cli.py leaves out
    ("steady-zero-inertia-z", ["steady", "model-5lb", "--set", "centerbody.inertia_z_lb_in2=0"],
     ["centerbody.inertia_z_lb_in2"]),
    ("steady-zero-height", ["steady", "model-5lb", "--set", "centerbody.height_in=0"],
     ["centerbody.height_in"]),
    ("steady-zero-density", ["steady", "model-5lb", "--set", "air.density_slug_ft3=0"],
     ["air.density_slug_ft3"]),
    ("steady-nan-gravity", ["steady", "model-5lb", "--set", "air.gravity_ft_s2=nan"],
     ["air.gravity_ft_s2", "finite"]),
    ("steady-zero-root-z", ["steady", "model-5lb", "--set", "model.root_z_in=0"],
     ["model.root_z_in"]),
    ("steady-negative-strips", ["steady", "model-5lb", "--set", "model.strips=-3"],
     ["model.strips"]),
    ("steady-huge-diameter", ["steady", "model-5lb", "--set", "centerbody.diameter_in=1e308"],
     ["centerbody.diameter_in"]),
    ("steady-subnormal-diameter", ["steady", "model-5lb", "--set", "centerbody.diameter_in=5e-324"],
     ["centerbody.diameter_in"]),
    ("steady-huge-span", ["steady", "model-5lb", "--set", "wing.span_in=1e200"], ["wing.span_in"]),
    ("steady-vacuum", ["steady", "model-5lb", "--set", "air.density_slug_ft3=1e-308"],
     ["air.density_slug_ft3"]),
    ("steady-mujoco-chord-too-short", ["steady", "model-5lb", "--method", "mujoco",
                                       "--set", "wing.chord_in=1e-6"], ["MuJoCo"]),
]


def _write_files(root: Path) -> None:
    for name, make in FILES.items():
        if make is None:
            (root / name).mkdir()
        else:
            (root / name).write_bytes(make())


@pytest.mark.parametrize("as_json", [False, True], ids=["text", "json"])
@pytest.mark.parametrize("argv, expected", [pytest.param(a, e, id=i) for i, a, e in BAD_INPUT])
def test_bad_input_one_line_exit_2_nothing_written(capsys, tmp_path, monkeypatch, argv, expected,
                                                   as_json):
    inputs = tmp_path / "in"
    inputs.mkdir()
    _write_files(inputs)
    cwd = tmp_path / "cwd"  # where a default recordings/ folder would appear
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    before = _tree(tmp_path)
    tmp = str(inputs)
    argv = [a.replace("{tmp}", tmp) for a in argv] + (["--json"] if as_json else [])
    t0 = time.perf_counter()
    code, out, err = run(capsys, *argv)
    assert time.perf_counter() - t0 < 30.0  # refused up front, not after a simulation
    assert code == EXIT_BAD_INPUT, (code, err)
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert err.startswith("samara: error: ") and "Traceback" not in err, err
    for text in expected:
        assert text.replace("{tmp}", tmp) in err, err
    assert _tree(tmp_path) == before  # no recording, no output file, no temporary file


def test_catalogue_covers_the_commands():
    ids = [i for i, _, _ in BAD_INPUT]
    argvs = [tuple(a) for _, a, _ in BAD_INPUT]
    assert len(set(ids)) == len(ids) and len(set(argvs)) == len(argvs) >= 25
    commands = {a[0] for a in argvs}
    assert commands >= {"steady", "drop", "mjcf", "compare", "sweep", "design"}
    for c in ("drop", "mjcf", "compare"):
        assert sum(a[0] == c for a in argvs) >= 8, c


# --- 2. random values at every numeric key ----------------------------------------------------

_BASE = load_config("model-5lb")


def _numeric_keys() -> list[str]:
    keys = []
    for k in KEYS:
        table, _, name = k.partition(".")
        v = _BASE.get(table, {}).get(name) if name else _BASE.get(table)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            keys.append(k)
    return keys


NUMERIC_KEYS = _numeric_keys()

VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),  # 'nan', 'inf', '-0.0', '1e+300'
    st.floats(min_value=-1e3, max_value=1e3).map(repr),
    st.integers(min_value=-(10**20), max_value=10**20).map(str),
    st.sampled_from(["0", "-0.0", "1e400", "-1e400", "5e-324", "1e-308", "1e308", "0x10", "1_000",
                     "+inf", "-nan", "true", "[1.0]", "{x = 1}", "'2.0'", '""', "", "1e", ".5",
                     "5.", "nan(1)", "1,5", "7.5 in"]),
    st.text(max_size=12),
)


def _check_steady_outcome(key: str, value: str, code: int, out: str, err: str) -> None:
    where = f"--set {key}={value!r}: exit {code}, stderr {err!r}"
    assert "Traceback" not in out + err, where
    if code == EXIT_BAD_INPUT:
        assert out == "", where
        assert err.startswith("samara: error: ") and err.count("\n") == 1, where
        assert key in err, where
        return
    assert code in (EXIT_OK, EXIT_FAILED), where
    assert err == "", where
    d = strict_json(out)
    q = list(d["q"].values())
    if code == EXIT_OK:
        assert d["converged"] is True and d["status"] == "converged", where
        for k in STEADY_NUMBERS:
            assert isinstance(d[k], float) and math.isfinite(d[k]), (k, where)
        assert all(isinstance(v, float) and math.isfinite(v) for v in q), where
        assert d["spin_rate_hz"] > 0 and d["sink_rate_ft_s"] > 0, where
    else:
        assert d["converged"] is False and d["status"] in STEADY_FAILURES, where
        assert isinstance(d["message"], str) and d["message"].strip(), where
        assert all(d[k] is None for k in STEADY_NUMBERS), where
        assert all(v is None for v in q), where


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(NUMERIC_KEYS), value=VALUES)
# values that once escaped as an internal error (an overflow in the arithmetic)
@example(key="centerbody.diameter_in", value="1e+308")
@example(key="centerbody.diameter_in", value="5e-324")
@example(key="wing.span_in", value="1e+200")
@example(key="air.density_slug_ft3", value="1e-308")
@example(key="model.tip_rod_inertia_lb_in2", value="1e+308")  # once a 40 s solve
@example(key="wing.tip_mass_lbm", value="0.001")  # no lunar rotation
@example(key="model.strips", value="2")
def test_any_value_at_any_numeric_key_gives_an_answer_or_a_reason(key, value):
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(["steady", "model-5lb", "--json", "--set", f"{key}={value}"])
    assert time.perf_counter() - t0 < 30.0, f"--set {key}={value!r} took too long"
    _check_steady_outcome(key, value, code, out.getvalue(), err.getvalue())


def test_every_numeric_key_is_thrown_at():
    assert len(NUMERIC_KEYS) >= 18
    assert "model.strips" in NUMERIC_KEYS and "centerbody.mass_lbm" in NUMERIC_KEYS
    assert not {"name", "model.section_table", "model.kinematics"} & set(NUMERIC_KEYS)


# --- 3. numerical faults ----------------------------------------------------------------------

def test_time_step_too_large_for_the_cords_is_caught_with_time_and_advice(capfd, tmp_path,
                                                                           monkeypatch):
    """model-1.5lb's stiffest cord mode is 1.3 kHz: at dt = 9e-4 s omega dt = 7.4 > 2.8 (RK4)."""
    from samara_mj.sim.reader import read_recording

    monkeypatch.chdir(tmp_path)
    code, out, err = run(capfd, "drop", "model-1.5lb", "--dt", "9e-4", "--duration", "5",
                         "--rrd", "unstable.rrd", "--json")
    assert code == EXIT_FAILED
    assert err == "", err  # the reason is in the JSON; MuJoCo's own warning is not spilt on stderr
    d = strict_json(out)
    assert d["converged"] is False and d["status"] == "diverged"
    assert all(d[k] is None for k in DROP_NUMBERS)
    msg = d["message"]
    assert "--dt" in msg and "smaller" in msg, msg
    m = re.search(r"t = ([0-9.]+) s", msg)
    assert m, msg
    t_fail = float(m.group(1))
    assert 0.0 < t_fail < 5.0
    # the run stopped there, and says so: no time after the blow-up is reported as simulated
    assert d["sim_time_s"] == pytest.approx(t_fail, abs=2 * SAMPLE_DT)
    assert d["rrd"] == "unstable.rrd"
    # what ran is in a complete recording, up to the last good sample, with no NaN in it
    s = read_recording(tmp_path / "unstable.rrd")
    times, _ = s.series["sink_rate_ft_s"]
    assert times[-1] == pytest.approx(t_fail, abs=2 * SAMPLE_DT)
    assert all(np.all(np.isfinite(v)) for _, v in s.series.values())
    assert s.has_blueprint
    assert sorted(os.listdir(tmp_path)) == ["unstable.rrd"]  # no .part, no MUJOCO_LOG.TXT
    # the text output says the same
    code, out, err = run(capfd, "drop", "model-1.5lb", "--dt", "9e-4", "--duration", "5", "--no-rrd")
    assert code == EXIT_FAILED and err == ""
    assert "NOT STEADY (diverged)" in out and "--dt" in out


def test_a_state_that_mujoco_resets_ends_the_drop(tmp_path, monkeypatch):
    """A state so far off that MuJoCo resets it (time back to 0) must end the run, not loop."""
    monkeypatch.chdir(tmp_path)  # where MuJoCo, left to itself, would write MUJOCO_LOG.TXT
    from samara_mj.core.config import load_params
    from samara_mj.sim.drop import DropOptions, run_drop

    # a 1e12 in body with the wing root at its rim, built past the configuration's checks
    huge = load_params("model-5lb").with_(body_diameter=2.54e10, root_y=1.27e10)

    class Stuck(Exception):
        pass

    def alarm(*_):
        raise Stuck

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(60)
    try:
        r = run_drop(huge, DropOptions(duration=0.05), progress=False)
    except Stuck:
        pytest.fail("the drop did not end: MuJoCo reset the state and the time, again and again")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert not r.converged and r.status == "diverged", r.message
    assert "t = " in r.message and "--dt" in r.message
    assert r.sink_rate is None and r.sim_time <= 0.05 + 1e-9
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("method", ["paper", "mujoco"])
def test_no_lunar_rotation_is_a_reason_not_a_number(capsys, method):
    """A tip mass too small to hold the wing out: no lunar rotation; exit 1, why, no numbers."""
    argv = ["steady", "model-5lb", "--method", method, "--set", "wing.tip_mass_lbm=0.001"]
    code, out, err = run(capsys, *argv, "--json")
    assert code == EXIT_FAILED and err == ""
    d = strict_json(out)
    assert d["converged"] is False and d["status"] in STEADY_FAILURES
    assert len(d["message"]) > 10
    assert all(d[k] is None for k in STEADY_NUMBERS)
    assert all(v is None for v in d["q"].values())
    assert all(v is None for v in d["cord_tensions_lbf"].values())
    code, out, err = run(capsys, *argv)
    assert code == EXIT_FAILED and err == ""
    assert f"NOT CONVERGED ({d['status']}): {d['message']}" in out


def test_no_lunar_rotation_in_compare(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "compare", "model-5lb", "--set", "wing.tip_mass_lbm=0.001",
                         "--duration", "0.2", "--no-rrd", "--json")
    assert code == EXIT_FAILED and "Traceback" not in err
    d = strict_json(out)
    for key in ("paper", "mujoco", "transient"):
        assert d[key]["converged"] is False and d[key]["message"]
        assert d[key]["sink_rate_ft_s"] is None
    assert d["stability"] is None and d["scan"] is None
    assert os.listdir(tmp_path) == []


def _newton_max_iterations(real):
    def newton(fun, x0, **kw):
        return real(fun, x0, **{**kw, "max_iter": 1, "tol": 0.0})
    return newton


def _newton_stalled(real):
    """Every point but the start is worse (the Jacobian is unchanged): no step is accepted."""
    def newton(fun, x0, **kw):
        start = np.array(x0, dtype=float)

        def worse(x):
            r = fun(x)
            return r if np.array_equal(x, start) else r + 1.0
        return real(worse, x0, **{**kw, "full_step_below": 0.0})
    return newton


def _newton_singular(real):
    """The final Newton's Jacobian (given to it, or its own finite differences) is all zero."""
    def newton(fun, x0, **kw):
        def zero(x, steps, cols):
            return np.zeros((11, len(cols)))
        return real(fun, x0, **{**kw, "jacobian": zero})
    return newton


@pytest.mark.parametrize("status", ["max_iterations", "stalled", "singular"])
def test_a_newton_that_cannot_finish_says_so(capsys, monkeypatch, status):
    import samara_mj.steady.newton as newton
    import samara_mj.steady.solve as solve

    if status == "max_iterations":
        monkeypatch.setattr(solve, "damped_newton", _newton_max_iterations(solve.damped_newton))
    elif status == "stalled":
        monkeypatch.setattr(solve, "damped_newton", _newton_stalled(solve.damped_newton))
    else:
        monkeypatch.setattr(solve, "damped_newton", _newton_singular(solve.damped_newton))
    code, out, err = run(capsys, "steady", "model-5lb", "--json")
    assert code == EXIT_FAILED and err == ""
    d = strict_json(out)
    assert d["converged"] is False and d["status"] == status
    assert re.search(r"iterations?\b", d["message"]) and re.search(r"\d", d["message"]), d["message"]
    assert all(d[k] is None for k in STEADY_NUMBERS)
    code, out, _ = run(capsys, "steady", "model-5lb")
    assert code == EXIT_FAILED and f"NOT CONVERGED ({status})" in out


def test_a_boresight_that_misses_the_ground_is_not_infinity(capsys, tmp_path, monkeypatch):
    """A cant that points the sensor above the horizon: no radius (null), not Infinity."""
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "compare", "model-5lb", "--cant", "90", "--duration", "0.2",
                         "--no-rrd", "--json")
    assert code == EXIT_FAILED, err  # the 0.2 s drop is not steady; the rest is there
    assert "internal error" not in err and "Traceback" not in err
    d = strict_json(out)
    assert d["mujoco"]["converged"] is True
    radii = d["scan"]["radius_ft_at_altitude_ft"]
    assert radii and all(r is None or (isinstance(r, float) and math.isfinite(r))
                         for r in radii.values())
    code, out, err = run(capsys, "compare", "model-5lb", "--cant", "90", "--duration", "0.2",
                         "--no-rrd")
    assert code == EXIT_FAILED and "internal error" not in err and "scan:" in out


# --- 4. files ---------------------------------------------------------------------------------

def test_ctrl_c_during_a_drop_keeps_a_readable_recording(tmp_path):
    """SIGINT to a real `samara drop`: exit 130, one line saying when, the recording complete."""
    from samara_mj.sim.reader import read_recording

    samara = _samara()
    # compile (or load) the numba kernels first, so that the signal lands in the simulation
    warm = subprocess.run(samara + ["drop", "model-5lb", "--duration", "0.01", "--no-rrd"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert warm.returncode == EXIT_FAILED, warm.stderr
    path = tmp_path / "x.rrd"
    proc = subprocess.Popen(samara + ["drop", "model-5lb", "--duration", "30", "--rrd", str(path),
                                      "--json"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        first = None
        while True:  # until the temporary file has grown: samples of the simulation are in it
            parts = [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
            if parts:
                size = parts[0].stat().st_size
                first = size if first is None else first
                if size > first + 200_000:
                    break
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the drop did not start"
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, (proc.returncode, err)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.count("\n") == 1 and "interrupted" in err, err
    assert sorted(os.listdir(tmp_path)) == ["x.rrd"]  # no temporary file left
    s = read_recording(path)
    times, _ = s.series["sink_rate_ft_s"]
    assert 0.5 < times[-1] < 30.0
    lengths = {len(t) for t, _ in s.series.values() if not t.size or t[0] < 0.1}
    assert lengths == {len(times)}  # every sampled series up to the same sample
    np.testing.assert_allclose(np.diff(times), SAMPLE_DT, atol=1e-9)  # no gap
    assert all(np.all(np.isfinite(v)) for _, v in s.series.values())
    # scene frames follow the spin: at least 20 a revolution (24 asked for), 30 to 600 a second
    t_spin, spin_hz = s.series["spin_rate_hz"]
    turns = float(np.sum(np.abs(spin_hz[1:]) * np.diff(t_spin)))
    assert 20 * turns <= s.n_frames <= 600 * times[-1] + 2 and s.has_blueprint
    m = re.search(r"t = ([0-9.]+) s", err)  # the one line says when the run stopped ...
    assert m, err
    assert abs(float(m.group(1)) - times[-1]) <= SAMPLE_DT + 1e-9  # ... which is what it kept


def test_a_fault_in_the_middle_of_a_recording_keeps_what_ran(capsys, tmp_path, monkeypatch):
    import samara_mj.sim.drop as drop
    from samara_mj.sim.reader import read_recording

    real, frames = drop._log_frame, []

    def failing(recorder, t, *args):  # the 30th scene frame fails
        frames.append(t)
        if len(frames) == 30:
            raise RuntimeError("a fault\nin the middle")
        return real(recorder, t, *args)

    monkeypatch.setattr(drop, "_log_frame", failing)
    monkeypatch.delenv("SAMARA_DEBUG", raising=False)
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "drop", "model-5lb", "--duration", "5", "--rrd", "f.rrd", "--json")
    assert code == EXIT_FAILED and out == ""
    assert err.count("\n") == 1 and "internal error" in err and "a fault in the middle" in err
    assert "Traceback" not in err
    assert os.listdir(tmp_path) == ["f.rrd"]  # either a complete file or none: here complete
    s = read_recording(tmp_path / "f.rrd")
    times, _ = s.series["sink_rate_ft_s"]
    assert times[-1] == pytest.approx(frames[-1], abs=SAMPLE_DT)
    assert s.n_frames == 29


def test_mjcf_output_is_written_whole_with_ordinary_permissions(capsys, tmp_path):
    code, xml, _ = run(capsys, "mjcf", "model-5lb")
    assert code == EXIT_OK
    target = tmp_path / "m.xml"
    old = os.umask(0o022)
    try:
        code, out, err = run(capsys, "mjcf", "model-5lb", "-o", str(target), "--json")
        assert code == EXIT_OK and err == ""
        summary = strict_json(out)
        assert summary["path"] == str(target) and summary["bytes"] == len(xml.encode())
        assert summary["ntendon"] == 4 and summary["timestep_s"] > 0
        assert target.read_text(encoding="utf-8") == xml
        # as any file the user writes: 0666 less the umask (a temporary file's 0600 is not kept)
        assert stat.S_IMODE(target.stat().st_mode) == 0o644
        target.write_text("old content\n")
        code, out, err = run(capsys, "mjcf", "model-1.5lb", "-o", str(target))
        assert code == EXIT_OK and out == "" and err == ""
    finally:
        os.umask(old)
    assert ET.fromstring(target.read_text(encoding="utf-8")).tag == "mujoco"
    assert os.listdir(tmp_path) == ["m.xml"]


# --- 5. determinism ---------------------------------------------------------------------------

def _flat(d, prefix=""):
    out = {}
    items = d.items() if isinstance(d, dict) else enumerate(d)
    for k, v in items:
        if isinstance(v, (dict, list)):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


#: the keys that are times (their last component), the only ones two runs may differ in
TIMES = {"wall_s", "stability_wall_s", "realtime_factor", "cpu_s"}


def _differing(a: dict, b: dict) -> set[str]:
    """The keys whose values differ between two runs, times left out."""
    fa, fb = _flat(a), _flat(b)
    assert fa.keys() == fb.keys()
    return {k for k in fa if (fa[k] != fb[k] or type(fa[k]) is not type(fb[k]))
            and k.rpartition(".")[2] not in TIMES}


STEADY_TIMING: set = set()
DROP_TIMING: set = set()


@pytest.mark.parametrize("method", ["paper", "mujoco"])
def test_steady_json_is_the_same_run_after_run(capsys, method):
    argv = ["steady", "model-5lb", "--method", method, "--json"]
    runs = [run(capsys, *argv) for _ in range(2)]
    assert all(code == EXIT_OK and err == "" for code, _, err in runs)
    a, b = (strict_json(out) for _, out, _ in runs)
    assert _differing(a, b) <= STEADY_TIMING  # bit-identical numbers, only the timing differs
    # and in a fresh process (nothing cached in this one)
    proc = subprocess.run(_samara() + argv, capture_output=True, text=True, timeout=600)
    assert proc.returncode == EXIT_OK, proc.stderr
    assert _differing(a, strict_json(proc.stdout)) <= STEADY_TIMING


def test_drop_json_and_recording_are_the_same_run_after_run(capsys, tmp_path, monkeypatch):
    from samara_mj.sim.reader import content_digest

    results = []
    for name in ("a", "b"):
        where = tmp_path / name
        where.mkdir()
        monkeypatch.chdir(where)  # the same relative --rrd, so the JSON's "rrd" is the same too
        code, out, err = run(capsys, "drop", "model-5lb", "--duration", "2", "--rrd", "d.rrd",
                             "--json")
        assert code == EXIT_FAILED and err == ""  # 2 s is too short to be steady
        results.append(strict_json(out))
        assert os.listdir(where) == ["d.rrd"]
    assert results[0]["steps"] > 0
    assert _differing(*results) <= DROP_TIMING
    assert content_digest(tmp_path / "a" / "d.rrd") == content_digest(tmp_path / "b" / "d.rrd")


def test_mjcf_and_compare_are_the_same_run_after_run(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    first, second = run(capsys, "mjcf", "model-8lb"), run(capsys, "mjcf", "model-8lb")
    assert first == second and first[0] == EXIT_OK
    argv = ["compare", "model-5lb", "--duration", "0.2", "--no-rrd", "--json"]
    a, b = run(capsys, *argv), run(capsys, *argv)
    assert a[0] == b[0] == EXIT_FAILED and a[2] == b[2] == ""
    differ = _differing(strict_json(a[1]), strict_json(b[1]))
    assert differ == set(), differ


# --- 6. safety --------------------------------------------------------------------------------

def test_configuration_values_are_text_not_code(capsys, tmp_path):
    marker = tmp_path / "pwned"
    payload = f"__import__('os').system('touch {marker}')"
    cfg = _cfg()
    cfg["name"] = payload
    path = tmp_path / "payload.toml"
    path.write_text(dump_toml(cfg), encoding="utf-8")
    code, out, err = run(capsys, "steady", str(path), "--json")
    assert code == EXIT_OK, err
    assert strict_json(out)["name"] == payload
    # on the command line, with shell syntax as well
    shellish = f"$(touch {marker}); `touch {marker}`"
    code, out, err = run(capsys, "steady", "model-5lb", "--json", "--set", f"name={shellish}")
    assert code == EXIT_OK and strict_json(out)["name"] == shellish
    # a number key given code: refused as text, not evaluated
    code, out, err = run(capsys, "steady", "model-5lb", "--set",
                         f"wing.span_in=__import__('os').system('touch {marker}')")
    assert code == EXIT_BAD_INPUT and "wing.span_in" in err and "number" in err
    # the name lands in the MJCF as an escaped attribute, not as markup
    code, out, err = run(capsys, "mjcf", str(path))
    assert code == EXIT_OK
    code, xml, _ = run(capsys, "mjcf", "model-5lb", "--set", "name=a\"<b>&'c")
    assert ET.fromstring(xml).get("model").endswith("a\"<b>&'c")
    assert not marker.exists()


def test_a_python_file_is_not_run_as_a_configuration(capsys, tmp_path):
    marker = tmp_path / "pwned"
    script = tmp_path / "config.py"
    script.write_text(f"import os\nos.system('touch {marker}')\n", encoding="utf-8")
    code, out, err = run(capsys, "steady", str(script), "--json")
    assert code == EXIT_BAD_INPUT and out == ""
    assert str(script) in err and "TOML" in err
    assert not marker.exists()


def test_paths_with_shell_metacharacters_are_just_paths(capsys, tmp_path, monkeypatch):
    from samara_mj.sim.reader import read_recording

    monkeypatch.chdir(tmp_path)
    cfg_path = tmp_path / "a;b$(x).toml"
    cfg_path.write_text(dump_toml(_cfg()), encoding="utf-8")
    code, out, err = run(capsys, "steady", str(cfg_path), "--json")
    assert code == EXIT_OK, err
    assert strict_json(out)["name"] == "model-5lb"
    code, out, err = run(capsys, "steady", "a;b$(x).toml", "--json")  # relative, as typed
    assert code == EXIT_OK, err
    rrd = tmp_path / "r;$(touch pwned) `x` 'q'.rrd"
    code, out, err = run(capsys, "drop", str(cfg_path), "--duration", "0.05", "--rrd", str(rrd),
                         "--json")
    assert code == EXIT_FAILED and err == ""
    assert strict_json(out)["rrd"] == str(rrd)
    assert read_recording(rrd).n_times > 0
    xml = tmp_path / "m;$(touch pwned).xml"
    code, _, err = run(capsys, "mjcf", str(cfg_path), "-o", str(xml))
    assert code == EXIT_OK, err
    assert sorted(os.listdir(tmp_path)) == sorted([cfg_path.name, rrd.name, xml.name])


_FORBIDDEN_CALLS = {"eval", "exec", "compile", "__import__", "breakpoint"}
_FORBIDDEN_MODULES = {"pickle", "cPickle", "dill", "marshal", "shelve", "subprocess", "yaml",
                      "runpy", "pty", "code", "codeop"}
_FORBIDDEN_ATTRS = {("os", "system"), ("os", "popen"), ("os", "execv"), ("os", "execvp"),
                    ("os", "execl"), ("os", "spawnv"), ("os", "startfile"),
                    ("importlib", "import_module"), ("pickle", "loads"), ("pickle", "load")}


def _package_sources() -> list[Path]:
    files = []
    for name in ("samara_mj", "samara_mj.sim", "samara_mj.steady"):
        spec = importlib.util.find_spec(name)
        for folder in spec.submodule_search_locations:
            files.extend(sorted(Path(folder).rglob("*.py")))
    return files


def test_the_package_has_no_way_to_run_code_from_input():
    """No eval/exec/pickle/shell anywhere in the package: input can only ever be data."""
    files = _package_sources()
    assert len(files) >= 15
    problems = []
    for f in files:
        tree = ast.parse(f.read_text(encoding="utf-8"), filename=str(f))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                fn = node.func
                if isinstance(fn, ast.Name) and fn.id in _FORBIDDEN_CALLS:
                    problems.append(f"{f.name}:{node.lineno}: {fn.id}()")
                if isinstance(fn, ast.Attribute) and isinstance(fn.value, ast.Name) and \
                        (fn.value.id, fn.attr) in _FORBIDDEN_ATTRS:
                    problems.append(f"{f.name}:{node.lineno}: {fn.value.id}.{fn.attr}()")
                for kw in node.keywords:
                    if kw.arg == "shell" and not (isinstance(kw.value, ast.Constant)
                                                  and kw.value.value is False):
                        problems.append(f"{f.name}:{node.lineno}: shell=")
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) \
                    else [node.module or ""]
                for n in names:
                    if n.split(".")[0] in _FORBIDDEN_MODULES:
                        problems.append(f"{f.name}:{node.lineno}: import {n}")
    assert problems == []
