"""Reliability: whatever goes in and whatever the physics does, `samara` gives a right answer or
says in one line what went wrong, and leaves no corrupt file or silent wrong number.

* bad input: a catalogue through every command (exit 2, one line naming the key, file or flag,
  nothing on stdout, nothing written), and a property test of random values at every numeric key;
* numerical faults: a time step too large for the cords, a state MuJoCo resets, a configuration
  with no lunar rotation, a Newton that cannot finish: exit 1, the reason, no numbers;
* files: Ctrl-C in the middle of a real drop (a subprocess), a fault in the middle of a
  recording, atomic ``-o``: a complete readable file or none, never a ``.part`` left behind;
* determinism: the same command gives the same JSON (timing keys apart) and the same recording;
* safety: configurations are data (TOML only), paths are never handed to a shell;
* outputs and the machine: a device node is written through, never replaced; an output is never
  one of the inputs nor outside the chosen folder; a full disk, a file-size limit, a closed or
  full stdout, a deleted working directory, an unreachable cluster each give one line, early.
  Stopping by a signal is in `tests/test_reliability_signals.py`.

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


def default_stop_signals() -> None:
    """preexec_fn of a child that a test stops by a signal: SIGINT, SIGTERM and SIGHUP at their
    defaults, whatever the test runner was started with (a shell's background job ignores
    SIGINT, nohup SIGHUP), so that the child's own handling is what is tested."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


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
    "valid.toml": lambda: dump_toml(_cfg()).encode(),
    "deep.toml": lambda: b"x = " + b"[" * 3000 + b"]" * 3000 + b"\n",
    "bigint.toml": lambda: b'name = "x"\n[wing]\nspan_in = ' + b"9" * 5000 + b"\n",
    "escape_name.toml": lambda: _edit(lambda cfg: cfg.__setitem__("name", "a\x1b[31mred")),
}

_V = ["--vary", "wing.span_in=5:10:3"]
_DESIGN = ["design", "design-a", "--sink", "100", "--spin", "25", "--cone", "30"]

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
    # nesting, huge integers and absurd magnitudes: bad input, never an internal error
    ("drop-nested-3000-deep-file", ["drop", "{tmp}/deep.toml"], ["deep.toml", "nested too deeply"]),
    ("steady-integer-of-5000-digits-file", ["steady", "{tmp}/bigint.toml"],
     ["bigint.toml", "4300 digits"]),
    ("steady-nested-2000-deep-set", ["steady", "model-5lb", "--set",
                                     "wing.span_in=" + "[" * 2000 + "]" * 2000], ["wing.span_in"]),
    ("steady-nested-3000-deep-set", ["steady", "model-5lb", "--set",
                                     "wing.span_in=" + "[" * 3000 + "]" * 3000], ["wing.span_in"]),
    ("steady-integer-of-5000-digits-set", ["steady", "model-5lb", "--set",
                                           "wing.span_in=" + "9" * 5000], ["wing.span_in"]),
    ("steady-integer-of-400-digits-set", ["steady", "model-5lb", "--set",
                                          "wing.span_in=" + "9" * 400],
     ["wing.span_in", "an integer of 400 digits"]),
    ("drop-dt-1e-300", ["drop", "model-5lb", "--dt", "1e-300"], ["--dt", "too small"]),
    ("compare-dt-1e-9", ["compare", "model-5lb", "--dt", "1e-9"], ["--dt", "too small"]),
    ("drop-spin-1e200", ["drop", "model-5lb", "--spin", "1e200"], ["--spin", "at most 1000"]),
    ("drop-spin-400-digits", ["drop", "model-5lb", "--spin", "9" * 400],
     ["--spin", "at most 1000", "(400 characters)"]),
    ("compare-cant-400-digits", ["compare", "model-5lb", "--cant", "9" * 400],
     ["--cant", "(400 characters)"]),
    ("design-spin-1e-300", _DESIGN[:5] + ["1e-300"] + _DESIGN[6:], ["--spin"]),
    ("design-sink-400-digits", _DESIGN[:3] + ["9" * 400] + _DESIGN[4:],
     ["--sink", "(400 characters)"]),
    ("design-fix-400-digits", _DESIGN + ["--fix", "span_in=" + "9" * 400],
     ["--fix", "wing.span_in", "far outside"]),
    ("design-bound-400-digits", _DESIGN + ["--bound", "span_in=1:" + "9" * 400],
     ["--bound", "wing.span_in", "far outside"]),
    ("sweep-vary-a-million", ["sweep", "model-5lb", "--vary", "wing.span_in=5:10:1000000"],
     ["--vary", "100000"]),
    ("sweep-grid-of-a-million", ["sweep", "model-5lb", "--vary", "wing.span_in=5:10:1000",
                                 "--vary", "wing.tip_mass_lbm=0.1:0.2:1000"],
     ["--vary", "1000000 points"]),
    ("sweep-from-400-digits", ["sweep", "model-5lb", *_V, "--from", "9" * 400], ["--from"]),
    # names and paths that would choose where a run writes
    ("sweep-stem-up-two", ["sweep", "model-5lb", *_V, "--stem", "../../x"], ["--stem", "../../x"]),
    ("sweep-stem-absolute", ["sweep", "model-5lb", *_V, "--stem", "/tmp/x"], ["--stem"]),
    ("sweep-stem-hidden", ["sweep", "model-5lb", *_V, "--stem", ".hidden"], ["--stem"]),
    ("sweep-stem-dot-dot", ["sweep", "model-5lb", *_V, "--stem", ".."], ["--stem"]),
    ("steady-escape-in-name-set", ["steady", "model-5lb", "--set", "name=a\x1b[31mred"],
     ["name", "U+001B"]),
    ("mjcf-escape-in-name-file", ["mjcf", "{tmp}/escape_name.toml"], ["name", "U+001B"]),
    ("mjcf-bell-in-name-set", ["mjcf", "model-5lb", "--set", "name=a\x07b"], ["name", "U+0007"]),
    ("mjcf-bidi-override-in-name-set", ["mjcf", "model-5lb", "--set", "name=a\u202eb"],
     ["name", "U+202E"]),
    # an output that is one of the inputs (the configuration file)
    ("mjcf-out-is-the-config", ["mjcf", "{tmp}/valid.toml", "-o", "{tmp}/valid.toml"],
     ["-o", "one of the inputs"]),
    ("mjcf-out-is-the-config-spelt-otherwise", ["mjcf", "{tmp}/valid.toml", "-o",
                                                "{tmp}/outdir/../valid.toml"],
     ["-o", "one of the inputs"]),
    ("drop-rrd-is-the-config", ["drop", "{tmp}/valid.toml", "--rrd", "{tmp}/valid.toml"],
     ["--rrd", "one of the inputs"]),
    ("drop-csv-is-the-config", ["drop", "{tmp}/valid.toml", "--csv", "{tmp}/valid.toml"],
     ["--csv", "one of the inputs"]),
    ("drop-parquet-is-the-config", ["drop", "{tmp}/valid.toml", "--no-rrd", "--parquet",
                                    "{tmp}/valid.toml"], ["--parquet", "one of the inputs"]),
    ("drop-png-is-the-config", ["drop", "{tmp}/valid.toml", "--no-rrd", "--png",
                                "{tmp}/valid.toml"], ["--png", "one of the inputs"]),
    ("compare-rrd-is-the-config", ["compare", "{tmp}/valid.toml", "--rrd", "{tmp}/valid.toml"],
     ["--rrd", "one of the inputs"]),
    # empty paths
    ("mjcf-out-empty", ["mjcf", "model-5lb", "-o", ""], ["-o", "empty"]),
    ("drop-rrd-empty", ["drop", "model-5lb", "--rrd", ""], ["--rrd", "empty"]),
    ("compare-rrd-empty", ["compare", "model-5lb", "--rrd", ""], ["--rrd", "empty"]),
    ("drop-csv-empty", ["drop", "model-5lb", "--csv", ""], ["--csv", "empty"]),
    ("drop-png-empty", ["drop", "model-5lb", "--png", ""], ["--png", "empty"]),
    ("steady-config-empty", ["steady", ""], ["config", "empty"]),
    ("sweep-out-empty", ["sweep", "model-5lb", *_V, "--out", ""], ["--out", "empty"]),
    # samara figures
    ("figures-out-is-a-file", ["figures", "--out", "{tmp}/broken.toml"],
     ["--out", "{tmp}/broken.toml", "not a directory"]),
    ("figures-out-under-a-file", ["figures", "--out", "{tmp}/broken.toml/sub"],
     ["--out", "not a directory"]),
    ("figures-out-empty", ["figures", "--out", ""], ["--out", "empty"]),
    ("figures-workers-zero", ["figures", "--workers", "0"], ["--workers"]),
    # --dask addresses refused before anything connects
    ("sweep-dask-port-99999", ["sweep", "model-5lb", *_V, "--dask", "127.0.0.1:99999"],
     ["--dask", "65535"]),
    ("sweep-dask-no-port", ["sweep", "model-5lb", *_V, "--dask", "localhost"], ["--dask"]),
    ("figures-dask-empty", ["figures", "--dask", ""], ["--dask"]),
]


def _work_entries():
    """(module, name) of every entry where a command's work begins: a steady solve (cold search
    or warm Newton: the steady command, the sweep points and design trials run in this process),
    a drop or comparison, a sweep's chunks (its workers), the figures and a dispersion study."""
    import samara_mj.cli.sim as sim_cli
    import samara_mj.cli.studies as studies_cli
    import samara_mj.steady as steady_pkg
    import samara_mj.studies.dispersion as dispersion
    import samara_mj.studies.sweep as sweep_pkg
    return ((steady_pkg, "branch_search"), (steady_pkg, "warm_solve"), (sim_cli, "run_drop"),
            (sim_cli, "compare"), (sweep_pkg, "execute"), (studies_cli, "figures"),
            (dispersion, "run_study"))


def _forbid_the_work(mp) -> list[str]:
    """Make every work entry record its call and raise (mp: a pytest MonkeyPatch); returns the
    list of those called. A caller that catches the error still leaves its name in the list."""
    started: list[str] = []

    def forbidden(name):
        def work(*args, **kw):
            started.append(name)
            raise AssertionError(f"{name} ran although the command was refused")
        return work
    for module, name in _work_entries():
        assert callable(getattr(module, name)), name  # the entry is still where it is patched
        mp.setattr(module, name, forbidden(f"{module.__name__}.{name}"))
    return started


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
    started = _forbid_the_work(monkeypatch)
    code, out, err = run(capsys, *argv)
    assert started == []  # refused up front: no solve, drop, sweep or study began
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
    if code == EXIT_OK and d.get("outcome") == "bounded":  # unstable, but a release keeps it
        assert d["converged"] is True and d["status"] == "unstable", where
        assert d["stable"] is False and d["oscillation"] is not None, where
        for k in STEADY_NUMBERS:
            assert isinstance(d[k], float) and math.isfinite(d[k]), (k, where)
    elif code == EXIT_OK:
        assert d["converged"] is True and d["status"] == "converged", where
        for k in STEADY_NUMBERS:
            assert isinstance(d[k], float) and math.isfinite(d[k]), (k, where)
        assert all(isinstance(v, float) and math.isfinite(v) for v in q), where
        assert d["spin_rate_hz"] > 0 and d["sink_rate_ft_s"] > 0, where
    elif d.get("outcome") == "departs":  # a steady state, unstable, that a release leaves
        assert d["converged"] is False and d["status"] == "unstable", where
        assert d["stable"] is False and d["message"].strip(), where
        for k in STEADY_NUMBERS:
            assert isinstance(d[k], float) and math.isfinite(d[k]), (k, where)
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
@example(key="model.tip_rod_inertia_lb_in2", value="1e+308")  # once a 40 s solve, now refused
@example(key="wing.tip_mass_lbm", value="0.001")  # no lunar rotation
@example(key="model.strips", value="2")
def test_any_value_at_any_numeric_key_gives_an_answer_or_a_reason(key, value):
    import samara_mj.steady as steady_pkg

    out, err = io.StringIO(), io.StringIO()
    solves = []

    def counted(name, real):
        def solve(*args, **kw):
            solves.append(name)
            return real(*args, **kw)
        return solve
    with pytest.MonkeyPatch.context() as mp:  # (hypothesis: no function-scoped fixture)
        for name in ("branch_search", "warm_solve"):  # where every steady solve begins
            mp.setattr(steady_pkg, name, counted(name, getattr(steady_pkg, name)))
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = cli.main(["steady", "model-5lb", "--json", "--set", f"{key}={value}"])
    _check_steady_outcome(key, value, code, out.getvalue(), err.getvalue())
    if code == EXIT_BAD_INPUT:  # a value refused is refused before any solve begins
        assert solves == [], f"--set {key}={value!r}: refused after {solves}"
    else:  # an answer, or a reason, comes from the solve
        assert solves, f"--set {key}={value!r}: exit {code} without a solve"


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
    import samara_mj.steady.newton as newton  # every steady Newton goes through damped_newton

    if status == "max_iterations":
        monkeypatch.setattr(newton, "damped_newton", _newton_max_iterations(newton.damped_newton))
    elif status == "stalled":
        monkeypatch.setattr(newton, "damped_newton", _newton_stalled(newton.damped_newton))
    else:
        monkeypatch.setattr(newton, "damped_newton", _newton_singular(newton.damped_newton))
    code, out, err = run(capsys, "steady", "model-5lb", "--json")
    assert code == EXIT_FAILED and err == ""
    d = strict_json(out)
    assert d["converged"] is False and d["status"] == status
    assert re.search(r"iterations?\b", d["message"]) and re.search(r"\d", d["message"]), d["message"]
    assert all(d[k] is None for k in STEADY_NUMBERS)
    code, out, _ = run(capsys, "steady", "model-5lb")
    assert code == EXIT_FAILED and f"NOT CONVERGED ({status})" in out


@pytest.mark.slow  # a fresh process (or several): seconds each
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

@pytest.mark.slow  # a fresh process (or several): seconds each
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
                            stderr=subprocess.PIPE, text=True, preexec_fn=default_stop_signals)
    try:
        deadline = time.monotonic() + 300  # bounds the wait only: a drop that never starts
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

    real, samples = drop._record_sample, []

    def failing(recorder, flight, *args):  # the 1000th sample fails, after 999 were handed over
        if len(samples) == 999:
            raise RuntimeError("a fault\nin the middle")
        samples.append(flight.t)
        return real(recorder, flight, *args)

    monkeypatch.setattr(drop, "_record_sample", failing)
    monkeypatch.delenv("SAMARA_DEBUG", raising=False)
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "drop", "model-5lb", "--duration", "5", "--rrd", "f.rrd", "--json")
    assert code == EXIT_FAILED and out == ""
    assert err.count("\n") == 1 and "internal error" in err and "a fault in the middle" in err
    assert "Traceback" not in err
    assert os.listdir(tmp_path) == ["f.rrd"]  # either a complete file or none: here complete
    s = read_recording(tmp_path / "f.rrd")
    times, _ = s.series["sink_rate_ft_s"]
    assert len(samples) == 999
    assert times[-1] == pytest.approx(samples[-1], abs=1e-9)  # the last sample handed over is kept
    # the scene frames of what ran are there (~24 a revolution at ~22 Hz over ~2 s), none later
    assert s.n_frames > 20 and float(np.max(s.frame_times)) <= samples[-1] + 1e-9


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


@pytest.mark.slow  # a fresh process (or several): seconds each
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


@pytest.mark.slow  # a fresh process (or several): seconds each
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


# --- 7. devices, paths, full disks, stdout and the machine ------------------------------------

def _make_devices(root: Path) -> dict[str, Path]:
    """Character devices null (1, 3), full (1, 7) and zero (1, 5) made in `root` with mknod;
    the test is skipped, with the reason, where that is not permitted or they do not work."""
    root.mkdir(exist_ok=True)
    made = {}
    for name, minor in (("null", 3), ("full", 7), ("zero", 5)):
        path = root / name
        try:
            os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, minor))
            with open(path, "rb", buffering=0) as fh:  # a node the cgroup refuses fails here
                fh.read(0)
        except (OSError, AttributeError) as err:
            pytest.skip(f"cannot make a working character device with mknod here "
                        f"({getattr(err, 'strerror', None) or err}); needs root")
        made[name] = path
    return made


@pytest.fixture
def devices(tmp_path):
    return _make_devices(tmp_path / "dev")


def _is_device(path: Path, minor: int) -> bool:
    st = os.lstat(path)
    return stat.S_ISCHR(st.st_mode) and os.minor(st.st_rdev) == minor


_MINOR = {"null": 3, "full": 7, "zero": 5}


@pytest.fixture
def tmpfs(tmp_path):
    """tmpfs(size, readonly=False): a small tmpfs mounted in tmp_path (unmounted after the test);
    the test is skipped, with the reason, where mount is not permitted."""
    mounted = []

    def mount(size: str, readonly: bool = False) -> Path:
        where = tmp_path / f"mnt{len(mounted)}"
        where.mkdir()
        opts = f"size={size},mode=0777" + (",ro" if readonly else "")
        try:
            r = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(where)],
                               capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired) as err:
            pytest.skip(f"cannot run mount here ({err})")
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip() or r.returncode}); "
                        "needs root")
        mounted.append(where)
        return where

    yield mount
    for where in reversed(mounted):
        subprocess.run(["umount", "-l", str(where)], capture_output=True, timeout=30)


def _one_line(err: str) -> str:
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert "Traceback" not in err and "internal error" not in err and "\x1b" not in err, err
    return err


# devices: written through (or refused), never replaced; a device that refuses the bytes is an
# error. (command, device, exit code, whether stdout holds the result)
DEVICE_CASES = [
    (["mjcf", "model-5lb", "-o", "{null}"], "null", EXIT_OK, False),
    (["mjcf", "model-5lb", "-o", "{null}", "--json"], "null", EXIT_OK, True),
    (["mjcf", "model-5lb", "-o", "{full}"], "full", EXIT_FAILED, False),
    (["mjcf", "model-5lb", "-o", "{full}", "--json"], "full", EXIT_FAILED, False),
    (["drop", "model-5lb", "--duration", "0.2", "--rrd", "{null}", "--json"], "null", EXIT_FAILED,
     True),
    (["drop", "model-5lb", "--duration", "0.2", "--rrd", "{full}", "--json"], "full", EXIT_FAILED,
     True),
    (["compare", "model-5lb", "--duration", "0.2", "--rrd", "{null}", "--json"], "null",
     EXIT_FAILED, True),
    (["compare", "model-5lb", "--duration", "0.2", "--rrd", "{full}", "--json"], "full",
     EXIT_FAILED, True),
    (["drop", "model-5lb", "--duration", "0.2", "--no-rrd", "--csv", "{null}", "--json"], "null",
     EXIT_FAILED, True),
    (["drop", "model-5lb", "--duration", "0.2", "--no-rrd", "--csv", "{full}", "--json"], "full",
     EXIT_FAILED, False),
    (["drop", "model-5lb", "--duration", "0.2", "--no-rrd", "--parquet", "{null}", "--json"],
     "null", EXIT_FAILED, True),
    (["drop", "model-5lb", "--duration", "0.2", "--no-rrd", "--parquet", "{full}", "--json"],
     "full", EXIT_FAILED, False),
    (["drop", "model-5lb", "--duration", "0.2", "--no-rrd", "--png", "{null}", "--json"], "null",
     EXIT_FAILED, True),
    (["drop", "model-5lb", "--duration", "0.2", "--no-rrd", "--png", "{full}", "--json"], "full",
     EXIT_FAILED, False),
    (["drop", "model-5lb", "--duration", "0.2", "--rrd", "{null}", "--csv", "{tmp}/s.csv",
      "--png", "{full}", "--json"], "full", EXIT_FAILED, False),
    (["sweep", "model-5lb", "--vary", "wing.span_in=5:10:2", "--out", "{null}"], "null",
     EXIT_BAD_INPUT, False),
    (["figures", "--out", "{full}"], "full", EXIT_BAD_INPUT, False),
    (["steady", "{zero}"], "zero", EXIT_BAD_INPUT, False),
    (["view", "{null}"], "null", EXIT_BAD_INPUT, False),
]


@pytest.mark.parametrize("argv, device, expected, result",
                         DEVICE_CASES, ids=[" ".join(a[:1] + a[-3:]).replace("{", "").replace(
                             "}", "") for a, *_ in DEVICE_CASES])
def test_a_device_node_is_written_through_never_replaced(capsys, tmp_path, monkeypatch, devices,
                                                         argv, device, expected, result):
    import tempfile

    monkeypatch.chdir(tmp_path)
    (tmp_path / "tmp").mkdir()  # where a recording for a device is made, then copied through
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    before = {n: os.lstat(p) for n, p in devices.items()}
    argv = [a.format(tmp=tmp_path, **devices) for a in argv]
    code, out, err = run(capsys, *argv)
    for name, path in devices.items():  # still the same device node, not a file put in its place
        assert _is_device(path, _MINOR[name]), name
        assert os.lstat(path).st_ino == before[name].st_ino, name
    assert sorted(os.listdir(tmp_path / "dev")) == ["full", "null", "zero"]  # no .part beside it
    assert code == expected, (code, err)
    if device == "full" and expected == EXIT_FAILED:  # a device that refuses the bytes: one line
        assert _one_line(err).startswith("samara: cannot write ") and str(devices["full"]) in err
        assert "No space left on device" in err
    if expected == EXIT_BAD_INPUT:
        assert out == "" and _one_line(err).startswith("samara: error: ")
    if result:  # the run's result is shown even when its recording could not be written
        d = strict_json(out)
        assert isinstance(d, dict) and d
    if "--rrd" in argv and device == "full" and result:
        key = d["transient"]["rrd"] if argv[0] == "compare" else d["rrd"]
        assert key is None
    assert not [p for p in tmp_path.rglob("*.part")]
    assert os.listdir(tmp_path / "tmp") == []  # the recording made for a device is gone
    if "{tmp}/s.csv" in argv[-4:] or any(a.endswith("s.csv") for a in argv):
        assert not (tmp_path / "s.csv").exists()  # a set: the csv only with the png


@pytest.mark.slow  # a fresh process (or several): seconds each
@pytest.mark.parametrize("via", ["fifo", "/dev/stdout"])
def test_a_recording_through_a_pipe_is_the_whole_recording(tmp_path, via):
    """--rrd to a named pipe, or to /dev/stdout when stdout is a pipe (``samara drop --rrd
    /dev/stdout | rerun -``): the recording comes through whole."""
    import threading

    from samara_mj.sim.reader import read_recording

    argv = _samara() + ["drop", "model-5lb", "--duration", "0.3"]
    rrd = tmp_path / "through.rrd"
    if via == "fifo":
        fifo = tmp_path / "pipe"
        os.mkfifo(fifo)
        got = []
        reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), daemon=True)
        reader.start()
        proc = subprocess.run(argv + ["--rrd", str(fifo), "--json"], cwd=tmp_path,
                              capture_output=True, timeout=300)
        reader.join(30)
        rrd.write_bytes(got[0])
        assert strict_json(proc.stdout)["rrd"] == str(fifo)
        assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    else:
        proc = subprocess.run(argv + ["--rrd", "/dev/stdout"], cwd=tmp_path,
                              capture_output=True, timeout=300)
        end = proc.stdout.rindex(b"model-5lb: still-air drop")  # the table after the recording
        rrd.write_bytes(proc.stdout[:end])
    assert proc.returncode == EXIT_FAILED, proc.stderr  # 0.3 s is not steady
    assert proc.stderr == b""
    s = read_recording(rrd)
    assert s.series["sink_rate_ft_s"][0][-1] == pytest.approx(0.3, abs=2 * SAMPLE_DT)


def test_a_finished_file_is_copied_onto_a_file_or_through_a_pipe_once(tmp_path, monkeypatch):
    # a recording bound for a pipe is copied straight through, not first into another temporary
    import tempfile
    import threading

    from samara_mj.core import files

    source = tmp_path / "made.rrd"
    source.write_bytes(b"\x00recording\xff" * 1000)
    made = []
    real = tempfile.mkdtemp
    monkeypatch.setattr(tempfile, "mkdtemp", lambda *a, **k: made.append(1) or real(*a, **k))
    assert files.write_atomic(tmp_path / "copy.rrd", source) == tmp_path / "copy.rrd"
    assert (tmp_path / "copy.rrd").read_bytes() == source.read_bytes()
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    files.write_atomic(fifo, source)
    reader.join(10)
    assert got == [source.read_bytes()] and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert made == []  # no temporary folder on the way


def test_a_fifo_is_written_through_and_never_renamed_onto(tmp_path):
    import threading

    from samara_mj.core import files

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    files.write_atomic(fifo, "through the pipe\n")
    reader.join(10)
    assert got == [b"through the pipe\n"] and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    # a plain file that becomes something else while it is written: no rename onto it
    target = tmp_path / "out.txt"

    def swap(dest: Path) -> None:
        dest.write_text("new")
        target.unlink(missing_ok=True)
        os.mkfifo(target)
    with pytest.raises(files.OutputRefused, match="no longer a plain file"):
        files.write_atomic(target, swap)
    assert stat.S_ISFIFO(os.lstat(target).st_mode)
    assert sorted(os.listdir(tmp_path)) == ["out.txt", "pipe"]  # no temporary file left


def test_a_set_of_files_is_never_renamed_onto_a_device(tmp_path, devices):
    from samara_mj.core import files

    target = tmp_path / "b.csv"

    def swap(dest: Path) -> None:  # the second file of the set becomes a device meanwhile
        dest.write_text("b")
        os.mknod(target, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    with pytest.raises(files.OutputRefused, match="no longer a plain file"):
        files.write_set([(tmp_path / "a.csv", "a"), (target, swap)])
    assert _is_device(target, 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.csv", "dev"]  # no a.csv, no .part


# paths from names: a configuration or a flag never chooses where a run writes

@pytest.mark.parametrize("how", ["file-name-up", "set-name-absolute", "set-name-up", "file-name-dot"])
def test_sweep_files_stay_in_the_out_folder_whatever_the_name(capsys, tmp_path, monkeypatch, how):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "work").mkdir()
    cfg = _cfg()
    argv = ["sweep"]
    if how.startswith("file"):
        cfg["name"] = "../escaped" if how == "file-name-up" else ".."
        (tmp_path / "work" / "shared.toml").write_text(dump_toml(cfg), encoding="utf-8")
        argv.append(str(tmp_path / "work" / "shared.toml"))
    else:
        argv += ["model-5lb", "--set",
                 f"name={tmp_path}/abs/x" if how == "set-name-absolute" else "name=../../up"]
    out_dir = tmp_path / "work" / "out"
    code, out, err = run(capsys, *argv, "--vary", "wing.span_in=7:8:2", "--stability", "none",
                         "--out", str(out_dir), "--json")
    assert code == EXIT_OK, err
    written = [Path(p) for p in strict_json(out)["files"].values()]
    assert len(written) == 3
    for p in written:
        assert p.parent == out_dir and not p.name.startswith("."), p
    everything = {p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()}
    assert everything == {p.relative_to(tmp_path) for p in written} | (
        {Path("work/shared.toml")} if how.startswith("file") else set())


@pytest.mark.parametrize("flag, value", [("--stem", "../../x"), ("--stem", "/abs/x"),
                                         ("--stem", "a/b"), ("--stem", "..")])
def test_a_stem_that_names_a_folder_is_refused_before_the_sweep(capsys, tmp_path, monkeypatch,
                                                                flag, value):
    import samara_mj.cli.studies as studies_cli
    monkeypatch.setattr(studies_cli, "sweep", _must_not_run)
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "sweep", "model-5lb", "--vary", "wing.span_in=7:8:2",
                         flag, value)
    assert code == EXIT_BAD_INPUT and flag in _one_line(err) and out == ""
    assert os.listdir(tmp_path) == []


def _must_not_run(*args, **kw):
    raise AssertionError("the work ran although the command was refused")


# an output that is one of the inputs

@pytest.mark.parametrize("argv", [
    ["mjcf", "{cfg}", "-o", "{cfg}"], ["mjcf", "{cfg}", "-o", "{link}"],
    ["mjcf", "{link}", "-o", "{cfg}"], ["mjcf", "{cfg}", "-o", "{hard}"],
    ["drop", "{cfg}", "--rrd", "{cfg}"], ["drop", "{cfg}", "--rrd", "{link}"],
    ["drop", "{cfg}", "--no-rrd", "--csv", "{hard}"], ["drop", "{cfg}", "--png", "{cfg}"],
    ["drop", "{cfg}", "--no-rrd", "--parquet", "{link}"], ["compare", "{cfg}", "--rrd", "{hard}"],
], ids=lambda a: "-".join(x.strip("{}") for x in a))
def test_an_output_that_is_an_input_is_refused_and_the_input_kept(capsys, tmp_path, monkeypatch,
                                                                   argv):
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "cfg.toml"
    text = dump_toml(_cfg())
    cfg.write_text(text, encoding="utf-8")
    os.symlink("cfg.toml", tmp_path / "link.toml")
    os.link(cfg, tmp_path / "hard.toml")
    names = {"cfg": str(cfg), "link": str(tmp_path / "link.toml"),
             "hard": str(tmp_path / "hard.toml")}
    code, out, err = run(capsys, *[a.format(**names) for a in argv])
    assert code == EXIT_BAD_INPUT and "one of the inputs" in _one_line(err) and out == ""
    assert cfg.read_text(encoding="utf-8") == text and os.path.islink(tmp_path / "link.toml")
    assert sorted(os.listdir(tmp_path)) == ["cfg.toml", "hard.toml", "link.toml"]


def test_the_built_in_configurations_files_are_inputs_of_every_command():
    """A built-in name reads a file of the package: `mjcf model-5lb -o <that file>` (or any
    output onto any built-in's file) would break every later command. Every built-in's file,
    resolved as the package reads it, is among the inputs no output may replace."""
    from importlib import resources

    from samara_mj.cli.common import inputs
    from samara_mj.core.config import BUILTIN_NAMES
    files = {os.path.realpath(p) for p in inputs(cli.build_parser().parse_args(
        ["mjcf", "model-1.5lb"]))}
    for name in BUILTIN_NAMES:
        path = os.path.realpath(resources.files("samara_mj.configs").joinpath(f"{name}.toml"))
        assert os.path.isfile(path) and path in files, name


@pytest.mark.parametrize("argv", [
    ["mjcf", "model-5lb", "-o", "{builtin}"], ["mjcf", "model-8lb", "-o", "{builtin}"],
    ["drop", "model-5lb", "--rrd", "{builtin}"], ["drop", "model-5lb", "--no-rrd", "--csv",
                                                   "{builtin}"],
    ["sweep", "model-5lb", "--vary", "wing.span_in=7:8:2", "--out", "{folder}", "--stem",
     "built"],
], ids=lambda a: "-".join(a[:2]) + ("-" + a[-2] if a[0] != "sweep" else ""))
def test_an_output_onto_a_built_in_configuration_is_refused(capsys, tmp_path, monkeypatch, argv):
    """The same refusal end to end, on a stand-in for the package's file (the test never aims
    an output at the installed one): the built-in files are where inputs() says they are."""
    import samara_mj.cli.common as common
    stand_in = tmp_path / "built.csv" if argv[0] == "sweep" else tmp_path / "model-5lb.toml"
    stand_in.write_text("kept\n", encoding="utf-8")
    monkeypatch.setattr(common, "builtin_files", lambda: [str(stand_in)])
    monkeypatch.chdir(tmp_path)
    names = {"builtin": str(stand_in), "folder": str(tmp_path)}
    code, out, err = run(capsys, *[a.format(**names) for a in argv])
    assert code == EXIT_BAD_INPUT and "one of the inputs" in _one_line(err) and out == ""
    assert stand_in.read_text(encoding="utf-8") == "kept\n"


# work lost late: outputs checked up front; a set written whole or not at all; I/O is not input

@pytest.mark.parametrize("command", ["sweep", "figures"])
def test_a_read_only_out_folder_is_refused_before_the_work(capsys, tmp_path, monkeypatch, tmpfs,
                                                           command):
    import samara_mj.cli.studies as studies_cli
    ro = tmpfs("1m", readonly=True)
    monkeypatch.setattr(studies_cli, command, _must_not_run)
    monkeypatch.chdir(tmp_path)
    argv = (["sweep", "model-5lb", "--vary", "wing.span_in=5:10:3"] if command == "sweep"
            else ["figures"])
    code, out, err = run(capsys, *argv, "--out", str(ro / "x"))
    assert code == EXIT_BAD_INPUT and "--out" in _one_line(err) and "not writable" in err


@pytest.mark.parametrize("argv, flag", [
    (["mjcf", "model-5lb", "-o", "{ro}/m.xml"], "-o"),
    (["drop", "model-5lb", "--rrd", "{ro}/d.rrd"], "--rrd"),
    (["drop", "model-5lb", "--no-rrd", "--csv", "{ro}/d.csv"], "--csv"),
    (["drop", "model-5lb", "--no-rrd", "--png", "{ro}/d.png"], "--png"),
    (["compare", "model-5lb", "--rrd", "{ro}/c.rrd"], "--rrd"),
])
def test_a_read_only_folder_is_refused_before_the_run(capsys, tmp_path, monkeypatch, tmpfs, argv,
                                                      flag):
    import samara_mj.cli.sim as sim_cli
    ro = tmpfs("1m", readonly=True)
    monkeypatch.setattr(sim_cli, "run_drop", _must_not_run)
    monkeypatch.setattr(sim_cli, "compare", _must_not_run)
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *[a.format(ro=ro) for a in argv])
    assert code == EXIT_BAD_INPUT and flag in _one_line(err) and "writable" in err, err
    assert out == "" and os.listdir(ro) == []


@pytest.mark.parametrize("command", ["sweep", "figures"])
def test_a_full_disk_under_out_is_one_line_exit_1_before_the_work(capsys, tmp_path, monkeypatch,
                                                                  tmpfs, command):
    import samara_mj.cli.studies as studies_cli
    full = tmpfs("64k")
    (full / "filler").write_bytes(b"\0" * 60_000)
    monkeypatch.setattr(studies_cli, command, _must_not_run)
    monkeypatch.chdir(tmp_path)
    argv = (["sweep", "model-5lb", "--vary", "wing.span_in=5:10:3"] if command == "sweep"
            else ["figures"])
    code, out, err = run(capsys, *argv, "--out", str(full / "o"))
    assert code == EXIT_FAILED and "the disk is full" in _one_line(err), err
    assert str(full / "o") in err and out == ""


def test_a_sweep_that_cannot_write_its_figure_leaves_none_of_its_files(capsys, tmp_path,
                                                                         monkeypatch):
    import samara_mj.studies.sweep.plot as plot

    def full(result, path):
        Path(path).write_bytes(b"\x89PNG half")
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(plot, "plot_png", full)
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "sweep", "model-5lb", "--vary", "wing.span_in=7:8:2",
                         "--stability", "none", "--out", "o")
    assert code == EXIT_FAILED and out == ""  # an I/O failure, not bad input
    assert _one_line(err) == f"samara: cannot write {Path('o') / 'model-5lb.png'}: No space " \
                             "left on device\n"
    assert _tree(tmp_path) in ([], ["o"])  # no csv, no json without the png, no temporary file


def test_a_drop_that_cannot_write_one_series_file_leaves_none(capsys, tmp_path, monkeypatch):
    import samara_mj.sim.export as export

    def full(log, *, title="", steady=None):
        def write(dest):
            Path(dest).write_bytes(b"half")
            raise OSError(27, "File too large")
        return write
    monkeypatch.setattr(export, "png_writer", full)
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "drop", "model-5lb", "--duration", "0.1", "--no-rrd",
                         "--csv", "s.csv", "--png", "s.png")
    assert code == EXIT_FAILED and _one_line(err) == "samara: cannot write s.png: File too large\n"
    assert os.listdir(tmp_path) == []


def _fsize_limit(n_bytes: int):
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, n_bytes))
    return limit


@pytest.mark.parametrize("argv, name", [
    (["mjcf", "model-5lb", "-o", "m.xml"], "m.xml"),
    (["drop", "model-5lb", "--duration", "0.5", "--no-rrd", "--png", "d.png"], "d.png"),
])
@pytest.mark.slow  # a fresh process (or several): seconds each
def test_a_file_size_limit_is_a_failure_not_bad_input(tmp_path, argv, name):
    """ulimit -f: exit 1, one line naming the file; never exit 2 'bad input'."""
    proc = subprocess.run(_samara() + argv, cwd=tmp_path, capture_output=True, text=True,
                          timeout=300, preexec_fn=_fsize_limit(2000))
    assert proc.returncode == EXIT_FAILED, proc.stderr
    assert _one_line(proc.stderr).startswith(f"samara: cannot write {name}: ")
    assert os.listdir(tmp_path) == []


# a full disk during a drop: stop early, keep what ran, one line

def _check_kept(path: Path, err: str):
    from samara_mj.sim.reader import read_recording

    assert "Traceback" not in err and "ERROR" not in err and "WARN" not in err, err
    m = re.search(r"stopped at t = ([0-9.]+) s", err)
    assert m, err
    s = read_recording(path)
    times, _ = s.series["sink_rate_ft_s"]
    assert 0.2 < times[-1] <= float(m.group(1)) + 1e-9
    assert s.has_blueprint and all(np.all(np.isfinite(v)) for _, v in s.series.values())
    return times[-1]


@pytest.mark.slow  # a fresh process (or several): seconds each
def test_a_disk_that_fills_during_a_drop_stops_it_and_keeps_the_recording(tmp_path, tmpfs):
    disk = tmpfs("3m")  # the whole drop would need about 5 MB
    proc = subprocess.run(_samara() + ["drop", "model-5lb", "--duration", "60", "--rrd",
                                       str(disk / "d.rrd"), "--json"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == EXIT_FAILED and proc.stdout == ""
    err = _one_line(proc.stderr)
    assert err.startswith(f"samara: cannot write {disk / 'd.rrd'}: the disk is full")
    t_kept = _check_kept(disk / "d.rrd", err)
    assert t_kept < 50  # it stopped early, not at the end of the 60 s asked for
    assert os.listdir(disk) == ["d.rrd"]


@pytest.mark.slow  # a fresh process (or several): seconds each
def test_a_file_size_limit_during_a_drop_stops_it_and_keeps_the_recording(tmp_path):
    limit = 3_000_000  # the whole drop would need about 5 MB
    proc = subprocess.run(_samara() + ["drop", "model-5lb", "--duration", "60", "--rrd", "d.rrd",
                                       "--csv", "d.csv"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, preexec_fn=_fsize_limit(limit))
    assert proc.returncode == EXIT_FAILED and proc.stdout == ""
    err = _one_line(proc.stderr)
    assert err.startswith("samara: cannot write d.rrd: the file-size limit (ulimit -f)")
    t_kept = _check_kept(tmp_path / "d.rrd", err)
    assert (tmp_path / "d.rrd").stat().st_size < limit
    rows = (tmp_path / "d.csv").read_text().splitlines()  # the series of what ran, too
    assert float(rows[-1].split(",")[0]) >= t_kept - 1e-9
    assert sorted(os.listdir(tmp_path)) == ["d.csv", "d.rrd"]


def test_a_full_disk_before_a_drop_is_one_line_at_once(capsys, tmp_path, monkeypatch, tmpfs):
    disk = tmpfs("64k")
    monkeypatch.chdir(tmp_path)
    started = _forbid_the_work(monkeypatch)
    for argv in (["--rrd", str(disk / "d.rrd")], ["--no-rrd", "--csv", str(disk / "d.csv")]):
        code, out, err = run(capsys, "drop", "model-5lb", "--duration", "60", *argv)
        assert started == [], argv  # found before the drop, not after it
        assert code == EXIT_FAILED and out == ""
        assert "the disk is full" in _one_line(err) and str(disk) in err
        assert os.listdir(disk) == []


# bad input that once was an internal error

def test_outputs_relative_to_a_deleted_working_directory_are_bad_input(capsys, tmp_path,
                                                                       monkeypatch):
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    for argv, flag in ((["drop", "model-5lb"], "--rrd"), (["compare", "model-5lb"], "--rrd"),
                       (["mjcf", "model-5lb", "-o", "m.xml"], "-o"),
                       (["drop", "model-5lb", "--no-rrd", "--csv", "d.csv"], "--csv"),
                       (["sweep", "model-5lb", "--vary", "wing.span_in=7:8:2"], "--out"),
                       (["figures"], "--out")):
        code, out, err = run(capsys, *argv)
        assert code == EXIT_BAD_INPUT and out == "", (argv, err)
        assert _one_line(err).startswith(f"samara: error: {flag}: the working directory no "
                                         "longer exists")
    monkeypatch.chdir(tmp_path)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("command", ["sweep", "figures"])
def test_dask_at_a_closed_port_or_an_unknown_host_is_one_line_at_once(capsys, tmp_path,
                                                                        monkeypatch, command):
    pytest.importorskip("dask.distributed")
    monkeypatch.chdir(tmp_path)
    argv = ["sweep", "model-5lb", "--vary", "wing.span_in=7:8:2"] if command == "sweep" \
        else ["figures"]
    for address, words in (("127.0.0.1:1", "nothing listens"), ("tcp://127.0.0.1:1", "refused"),
                           ("no-such-host.invalid:8786", "unknown host"),
                           ("127.0.0.1:99999", "65535")):
        t0 = time.perf_counter()
        code, out, err = run(capsys, *argv, "--dask", address)
        # a deadline is the property: one line at once, not after Dask's 20 s of retries
        assert time.perf_counter() - t0 < 15, address
        assert code == EXIT_BAD_INPUT and out == ""
        assert _one_line(err).startswith("samara: error: --dask ") and words in err, err


def test_a_dask_scheduler_without_workers_is_a_bounded_wait_with_a_message(monkeypatch):
    distributed = pytest.importorskip("dask.distributed")
    from samara_mj.studies import parallel

    monkeypatch.setattr(parallel, "DASK_TIMEOUT", 1.0)
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as cl:
        t0 = time.perf_counter()
        with pytest.raises(ValueError, match=r"--dask .*: the scheduler has no workers"):
            parallel.dask_client(cl.scheduler_address)
        # a deadline is the property: the wait ends near DASK_TIMEOUT (1 s), never hangs
        assert time.perf_counter() - t0 < 10


def test_a_400_digit_number_is_not_reported_as_inf(capsys):
    big = "9" * 400
    for argv in (["steady", "model-5lb", "--set", f"wing.span_in={big}"],
                 ["drop", "model-5lb", "--duration", big],
                 ["design", "design-a", "--sink", "100", "--spin", "25", "--cone", "30",
                  "--fix", f"span_in={big}"],
                 ["design", "design-a", "--sink", big, "--spin", "25", "--cone", "30"],
                 ["sweep", "model-5lb", "--vary", f"wing.span_in=5:{big}:3"]):
        code, out, err = run(capsys, *argv)
        assert code == EXIT_BAD_INPUT, (argv, err)
        assert "inf" not in _one_line(err).replace("information", "") and big not in err, err
        assert len(err) < 300, err
    code, out, err = run(capsys, "steady", "model-5lb", "--set", f"wing.span_in={big}")
    assert "an integer of 400 digits" in err


@pytest.mark.slow  # a fresh process (or several): seconds each
def test_an_unreachable_design_gives_no_numbers(capsys):
    argv = ["design", "design-a", "--sink", "500", "--spin", "2", "--cone", "80"]
    code, out, err = run(capsys, *argv, "--json")
    assert code == EXIT_FAILED and err == ""
    d = strict_json(out)
    assert d["converged"] is False and d["status"] == "unreachable"
    for key in ("span_in", "tip_mass_lbm", "tip_cg_pct_chord", "sink_rate_ft_s", "spin_rate_hz",
                "cone_angle_deg", "branch", "stable"):
        assert d[key] is None, key
    assert d["nearest"]["span_in"] > 0  # the nearest achievable wing is under its own key
    code, out, err = run(capsys, *argv)
    assert code == EXIT_FAILED and "NOT CONVERGED (unreachable)" in out
    assert "span  " not in out and "nearest:" in out  # no table of a wing that does not exist


def test_control_characters_never_reach_the_terminal_raw(capsys, tmp_path):
    weird = tmp_path / "a\x1b[31mred\x07.toml"
    (tmp_path / "f\x1b").write_text("a file")
    for argv in (["steady", str(weird)], ["mjcf", "model-5lb", "-o", str(tmp_path / "f\x1b/m")],
                 ["drop", "model-5lb", "--rrd", str(tmp_path / "no\x1b[2J/d.rrd")]):
        code, out, err = run(capsys, *argv)
        assert code == EXIT_BAD_INPUT, (argv, err)
        assert "\x1b" not in err and "\x07" not in err and "\\x1b" in _one_line(err), err
    # an odd but printable name is escaped in the MJCF: well-formed XML
    code, xml, err = run(capsys, "mjcf", "model-5lb", "--set", "name=<\"'&> caf\u00e9 \u2603")
    assert code == EXIT_OK and ET.fromstring(xml).get("model").endswith("<\"'&> caf\u00e9 \u2603")


def test_a_device_that_never_ends_as_a_configuration_is_refused_quickly(capsys, devices):
    t0 = time.perf_counter()
    code, out, err = run(capsys, "steady", str(devices["zero"]))
    assert code == EXIT_BAD_INPUT and "larger than" in _one_line(err)
    # a deadline is the property: the read stops at the size limit, not after gigabytes
    assert time.perf_counter() - t0 < 10


# stdout that fails: one line and exit 1; silence on a broken pipe

STDOUT_COMMANDS = [["steady", "model-5lb"], ["steady", "model-5lb", "--json"],
                   ["mjcf", "model-5lb"], ["mjcf", "model-5lb", "--json"], ["--help"],
                   ["--version"], ["steady", "--help"]]


@pytest.mark.slow  # a fresh process (or several): seconds each
@pytest.mark.parametrize("argv", STDOUT_COMMANDS, ids=" ".join)
def test_a_full_stdout_is_one_line_and_exit_1(tmp_path, argv):
    full = _make_devices(tmp_path / "dev")["full"]
    with open(full, "w") as stdout:
        proc = subprocess.run(_samara() + argv, cwd=tmp_path, stdout=stdout,
                              stderr=subprocess.PIPE, text=True, timeout=300)
    assert proc.returncode == EXIT_FAILED
    assert _one_line(proc.stderr) == "samara: cannot write standard output: No space left on " \
                                     "device\n"
    assert "Exception ignored" not in proc.stderr


@pytest.mark.parametrize("argv", [["mjcf", "model-5lb"], ["--help"],
                                  ["drop", "model-5lb", "--duration", "0.05", "--no-rrd",
                                   "--json"]], ids=" ".join)
@pytest.mark.slow  # a fresh process (or several): seconds each
def test_a_broken_pipe_is_silent(tmp_path, argv):
    proc = subprocess.Popen(_samara() + argv, cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before anything is written (| head -c 0)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == EXIT_FAILED and err == b"", err


@pytest.mark.parametrize("argv", [["steady", "model-5lb"], ["--version"]], ids=" ".join)
def test_a_closed_stdout_is_one_line_and_exit_1(tmp_path, argv):
    proc = subprocess.run(_samara() + argv, cwd=tmp_path, stderr=subprocess.PIPE, text=True,
                          timeout=300, preexec_fn=lambda: os.close(1))
    assert proc.returncode == EXIT_FAILED
    assert "standard output" in _one_line(proc.stderr)


# stray stderr

@pytest.mark.parametrize("argv", [
    ["drop", "model-5lb", "--spin", "1000", "--duration", "0.3", "--no-rrd", "--json"],
    ["drop", "model-5lb", "--sink", "30000", "--duration", "0.3", "--no-rrd", "--json"],
    ["design", "design-a", "--sink", "0.1", "--spin", "25", "--cone", "30", "--json"],
    ["steady", "model-5lb", "--set", "wing.span_in=1e-30", "--json"],
], ids=lambda a: "-".join(a[:4]))
def test_extreme_but_accepted_values_leave_stderr_empty(capfd, tmp_path, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capfd, *argv)
    assert code == EXIT_FAILED and err == "", err  # numpy/scipy warnings never leak
    d = strict_json(out)
    if argv[0] == "drop" and d["status"] == "diverged":  # the advice fits the cause
        assert "--dt" not in d["message"] and ("--spin" in d["message"] or
                                               "--sink" in d["message"]), d["message"]


@pytest.mark.slow  # a fresh process (or several): seconds each
def test_a_read_only_home_gives_no_matplotlib_warning(tmp_path):
    home = tmp_path / "home"
    home.write_text("a file, not a folder: nothing can be made under it")
    env = {**os.environ, "HOME": str(home), "NUMBA_CACHE_DIR": os.environ["NUMBA_CACHE_DIR"]}
    for key in ("MPLCONFIGDIR", "XDG_CONFIG_HOME", "XDG_CACHE_HOME"):
        env.pop(key, None)
    proc = subprocess.run(_samara() + ["drop", "model-5lb", "--duration", "0.2", "--no-rrd",
                                       "--png", "d.png"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == EXIT_FAILED and proc.stderr == "", proc.stderr
    assert (tmp_path / "d.png").read_bytes()[:4] == b"\x89PNG"


def test_a_long_name_records_to_its_default_path_quietly(capfd, tmp_path, monkeypatch):
    from samara_mj.sim.reader import read_recording

    monkeypatch.chdir(tmp_path)
    code, out, err = run(capfd, "drop", "model-5lb", "--duration", "0.1", "--set",
                         "name=" + "\u00e9n" * 200, "--json")
    assert code == EXIT_FAILED and err == "", err
    path = Path(strict_json(out)["rrd"])
    assert path.parent == Path("recordings") and len(path.name.encode()) < 255
    assert read_recording(tmp_path / path).n_times > 0


# caches

def test_an_unwritable_numba_cache_dir_falls_back_to_a_temporary_folder_once(tmp_path):
    (tmp_path / "afile").write_text("x")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "afile" / "cache"),
           "TMPDIR": str(tmp_path / "tmp")}
    (tmp_path / "tmp").mkdir()
    proc = subprocess.run([sys.executable, "-c", "import os, samara_mj; "
                           "print(os.environ['NUMBA_CACHE_DIR'])"], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    folder = Path(proc.stdout.strip())
    assert folder.is_relative_to(tmp_path / "tmp") and folder.is_dir()
    assert _one_line(proc.stderr).startswith(f"samara: NUMBA_CACHE_DIR={tmp_path / 'afile'}")
    assert str(folder) in proc.stderr


@pytest.mark.parametrize("home", ["", "/", "relative/home"])
def test_no_usable_home_puts_no_cache_at_the_root_or_in_the_sources(tmp_path, home):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update(HOME=home, TMPDIR=str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", "import os, samara_mj; "
                           "print(os.environ['NUMBA_CACHE_DIR'])"], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    folder = Path(proc.stdout.strip())
    assert folder.is_relative_to(tmp_path), folder  # the temporary folder, not / nor the sources
    assert "no usable home" in _one_line(proc.stderr) and str(folder) in proc.stderr


def test_the_kernel_cache_is_keyed_on_every_source_file():
    # a kernel bakes in the constants it reads from other modules, and the userdata slots'
    # module never mentions numba: editing it alone must still start a fresh cache
    from samara_mj.core.numba_cache import kernel_sources

    repo = Path(__file__).resolve().parent.parent
    keyed = {(p.parent.name, p.name) for p in kernel_sources()}  # wherever it is installed
    every = {(p.parent.name, p.name) for d in ("samara_mj", "sim", "steady")
             for p in (repo / d).rglob("*.py")}
    assert ("mj", "userdata.py") in keyed
    assert every <= keyed


def test_a_new_version_removes_the_caches_no_process_used_for_a_month(tmp_path):
    # every source change or upgrade starts a fresh keyed folder: the old ones must not pile up
    from samara_mj.core.numba_cache import STALE_S

    ours = tmp_path / "cache" / "samara_mj"
    now = time.time()
    for name, age in (("numba-0000000000000old", STALE_S + 86400), ("numba-00000000000recent", 86400),
                      ("notes-of-the-user", STALE_S + 86400)):
        (ours / name).mkdir(parents=True)
        (ours / name / "index.nbi").write_text("x")
        os.utime(ours / name, (now - age, now - age))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-c", "import os, samara_mj; "
                           "print(os.environ['NUMBA_CACHE_DIR'])"], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    left = sorted(p.name for p in ours.iterdir())
    assert "numba-0000000000000old" not in left
    assert {"numba-00000000000recent", "notes-of-the-user", Path(proc.stdout.strip()).name} <= \
        set(left)
    # a folder the user names is theirs: nothing beside it is touched
    named = tmp_path / "named" / "mine"
    (tmp_path / "named" / "numba-0000000000000old").mkdir(parents=True)
    os.utime(tmp_path / "named" / "numba-0000000000000old", (now - 2 * STALE_S,) * 2)
    env.update(NUMBA_CACHE_DIR=str(named))
    subprocess.run([sys.executable, "-c", "import samara_mj"], env=env, cwd=tmp_path, check=True,
                   timeout=120)
    assert (tmp_path / "named" / "numba-0000000000000old").exists()


def test_a_shared_temporary_cache_folder_of_another_user_is_not_used(tmp_path):
    if os.getuid() != 0:
        pytest.skip("needs root to give a folder to another user")
    from samara_mj.core.numba_cache import cache_key

    theirs = tmp_path / f"samara_mj-{os.getuid()}" / f"numba-{cache_key()}"
    theirs.mkdir(parents=True)
    (theirs / "planted.nbi").write_text("not ours")
    os.chown(theirs, 65534, 65534)
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update(HOME="", TMPDIR=str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", "import os, samara_mj; "
                           "print(os.environ['NUMBA_CACHE_DIR'])"], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    folder = Path(proc.stdout.strip())
    assert folder != theirs and folder.is_relative_to(tmp_path) and folder.stat().st_uid == 0


# small ones

def test_the_small_ones(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # -o LINK writes the link's target; the link stays a link
    (tmp_path / "t.xml").write_text("old")
    os.symlink("t.xml", tmp_path / "link.xml")
    code, out, err = run(capsys, "mjcf", "model-5lb", "-o", "link.xml")
    assert code == EXIT_OK and err == "" and out == ""
    assert os.path.islink(tmp_path / "link.xml") and (tmp_path / "t.xml").read_text().startswith(
        "<mujoco")
    # a loop of links is refused in one line
    os.symlink("loop2", tmp_path / "loop1")
    os.symlink("loop1", tmp_path / "loop2")
    code, out, err = run(capsys, "mjcf", "model-5lb", "-o", "loop1")
    assert code == EXIT_BAD_INPUT and "-o" in _one_line(err)
    # --dask errors name the flag (and say what a port must be)
    code, out, err = run(capsys, "sweep", "model-5lb", "--vary", "wing.span_in=7:8:2", "--dask",
                         "host:port")
    assert code == EXIT_BAD_INPUT and _one_line(err).startswith("samara: error: --dask ")
    # view of an empty name, of a folder
    code, out, err = run(capsys, "view", "")
    assert code == EXIT_BAD_INPUT and "empty" in _one_line(err)
    (tmp_path / "d.rrd").mkdir()
    code, out, err = run(capsys, "view", "d.rrd")
    assert code == EXIT_BAD_INPUT and "directory" in _one_line(err)


@pytest.mark.parametrize("value", ["0", "", "no", "false", "off"])
def test_samara_debug_off_means_no_traceback(capsys, monkeypatch, value):
    import samara_mj.cli.steady as steady_cli

    def boom(args):
        raise RuntimeError("boom")
    monkeypatch.setattr(steady_cli, "cmd_steady", boom)
    monkeypatch.setenv("SAMARA_DEBUG", value)
    code, out, err = run(capsys, "steady", "model-5lb")
    assert code == EXIT_FAILED and "internal error (RuntimeError): boom" in err
    assert err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.slow  # a fresh process (or several): seconds each
def test_an_ascii_terminal_with_a_non_ascii_name(tmp_path):
    env = {**os.environ, "PYTHONIOENCODING": "ascii"}
    for argv, code in ((["steady", "model-5lb", "--set", "name=caf\u00e9 \u2603"], EXIT_OK),
                       (["steady", "model-5lb", "--set", "name=caf\u00e9", "--json"], EXIT_OK),
                       (["steady", "caf\u00e9.toml"], EXIT_BAD_INPUT)):
        proc = subprocess.run(_samara() + argv, cwd=tmp_path, env=env, capture_output=True,
                              timeout=300)
        assert proc.returncode == code, proc.stderr
        assert b"internal error" not in proc.stderr and b"Traceback" not in proc.stderr
        if code == EXIT_OK and "--json" in argv:
            assert strict_json(proc.stdout.decode("ascii"))["name"] == "caf\u00e9"
        elif code == EXIT_OK:
            assert b"caf\\xe9 \\u2603" in proc.stdout


# pickle over the network: documented

def test_the_docs_say_a_dask_scheduler_must_be_trusted():
    root = Path(__file__).resolve().parents[1]
    for page in (root / "README.md", root / "docs" / "errors.md"):
        text = " ".join(page.read_text(encoding="utf-8").split())
        assert "pickle" in text and "trusted like code you run" in text, page.name
    readme = (root / "README.md").read_text(encoding="utf-8")
    assert "## Running on a Dask cluster" in readme


def test_a_sweep_over_two_keys_plots_without_a_warning(capfd, tmp_path, monkeypatch):
    """More than eight curves get a colorbar: its layout is no news on stderr."""
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capfd, "sweep", "model-5lb", "--vary", "wing.span_in=7:8:9", "--vary",
                         "wing.tip_mass_lbm=0.1:0.12:2", "--stability", "none", "--workers", "1",
                         "--out", "o", "--json")
    assert code == EXIT_OK and err == "", err
    assert (tmp_path / "o" / "model-5lb.png").read_bytes()[:4] == b"\x89PNG"
