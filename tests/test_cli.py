"""The `samara` command line: exit codes, one-line errors, the JSON and text of `samara steady`.

All but one test call :func:`samara_mj.cli.main` in-process (capsys); one runs the installed
console script in a subprocess to check that the entry point works.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

import dataclasses

from samara_mj import cli
from samara_mj.core.config import dump_toml, load_config
from samara_mj.core.status import Status
from samara_mj.steady import Q_NAMES

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

STEADY_KEYS = ("converged", "sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg", "flap_angle_deg",
               "tip_twist_deg", "iterations", "residual_norm", "wall_s", "q")
NUMBER_KEYS = ("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg", "flap_angle_deg",
               "tip_twist_deg")

DESIGN_A_WING = ("--set", "wing.span_in=10", "--set", "wing.tip_mass_lbm=0.15",
                 "--set", "wing.tip_cg_pct_chord=20")


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of `samara ARGV` run in-process."""
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# --- files for the catalogue of bad input -----------------------------------------------------

def _valid_toml() -> str:
    return dump_toml(load_config("model-5lb", fill_derived=False))


FILES = {
    # written into tmp_path before the case runs: name -> bytes
    "broken.toml": b"name = \"broken\"\n[wing\nspan_in = 7.5\n",
    "latin1.toml": "name = \"caf\u00e9\"\n".encode("latin-1"),
    "wings.toml": None,  # filled below: a valid file plus an unknown table
    "string_mass.toml": None,
    "no_mass.toml": None,
}


def _file_bytes(name: str) -> bytes:
    if FILES[name] is not None:
        return FILES[name]
    text = _valid_toml()
    if name == "wings.toml":
        return (text + "\n[wings]\nspan_in = 7.5\n").encode()
    if name == "string_mass.toml":
        return text.replace("mass_lbm = 4.63", 'mass_lbm = "4.63"').encode()
    if name == "no_mass.toml":
        return "\n".join(ln for ln in text.splitlines() if not ln.startswith("mass_lbm")).encode()
    raise KeyError(name)


# (id, argv after 'steady' with {tmp} for the temporary folder, text the error line must contain)
BAD_INPUT = [
    ("unknown-key-did-you-mean", ["model-5lb", "--set", "wing.spam_in=3"],
     ["wing.spam_in", "did you mean 'wing.span_in'"]),
    ("unknown-key-wrong-table", ["model-5lb", "--set", "wing.strips=12"],
     ["wing.strips", "did you mean 'model.strips'"]),
    ("unknown-table-set", ["model-5lb", "--set", "foo.bar=1"], ["foo.bar"]),
    ("unknown-table-file", ["{tmp}/wings.toml"], ["wings", "did you mean 'wing'"]),
    ("set-a-whole-table", ["model-5lb", "--set", "wing=3"], ["wing"]),
    ("wrong-type-set", ["model-5lb", "--set", "centerbody.mass_lbm=abc"],
     ["centerbody.mass_lbm", "number"]),
    ("wrong-type-bool", ["model-5lb", "--set", "wing.span_in=true"], ["wing.span_in"]),
    ("wrong-type-file", ["{tmp}/string_mass.toml"], ["centerbody.mass_lbm", "number"]),
    ("missing-key-file", ["{tmp}/no_mass.toml"], ["centerbody.mass_lbm", "missing"]),
    ("negative-mass", ["model-5lb", "--set", "centerbody.mass_lbm=-1"], ["centerbody.mass_lbm"]),
    ("negative-tip-mass", ["model-5lb", "--set", "wing.tip_mass_lbm=-0.1"], ["wing.tip_mass_lbm"]),
    ("zero-span", ["model-5lb", "--set", "wing.span_in=0"], ["wing.span_in"]),
    ("nan-chord", ["model-5lb", "--set", "wing.chord_in=nan"], ["wing.chord_in", "finite"]),
    ("inf-chord", ["model-5lb", "--set", "wing.chord_in=inf"], ["wing.chord_in", "finite"]),
    ("minus-inf-density", ["model-5lb", "--set", "air.density_slug_ft3=-inf"],
     ["air.density_slug_ft3"]),
    ("tip-cg-120-pct", ["model-5lb", "--set", "wing.tip_cg_pct_chord=120"],
     ["wing.tip_cg_pct_chord"]),
    ("strips-1", ["model-5lb", "--set", "model.strips=1"], ["model.strips"]),
    ("strips-2.5", ["model-5lb", "--set", "model.strips=2.5"], ["model.strips", "integer"]),
    ("unknown-section-table", ["model-5lb", "--set", "model.section_table=naca4412"],
     ["model.section_table", "tn3361", "sheldahl"]),
    ("unknown-kinematics", ["model-5lb", "--set", "model.kinematics=fast"], ["model.kinematics"]),
    ("root-off-the-body", ["model-5lb", "--set", "model.root_y_in=3"], ["model.root_y_in"]),
    ("malformed-set-no-equals", ["model-5lb", "--set", "wing.span_in"], ["wing.span_in", "="]),
    ("malformed-set-no-key", ["model-5lb", "--set", "=3"], ["--set"]),
    ("missing-file", ["{tmp}/nowhere.toml"], ["nowhere.toml", "not found"]),
    ("builtin-typo", ["model-5b"], ["model-5b", "did you mean 'model-5lb'"]),
    ("directory", ["{tmp}"], ["{tmp}", "directory"]),
    ("broken-toml", ["{tmp}/broken.toml"], ["broken.toml", "TOML"]),
    ("non-utf8", ["{tmp}/latin1.toml"], ["latin1.toml", "UTF-8"]),
    ("design-a-without-wing", ["design-a"], ["design-a", "wing.span_in"]),
    ("design-a-part-of-wing", ["design-a", "--set", "wing.span_in=10"],
     ["wing.tip_mass_lbm", "wing.tip_cg_pct_chord"]),
    ("unknown-method", ["model-5lb", "--method", "fastest"], ["--method", "fastest"]),
    ("inertia-triangle", ["model-5lb", "--set", "centerbody.inertia_z_lb_in2=40"],
     ["centerbody.inertia_z_lb_in2", "centerbody.inertia_xy_lb_in2"]),
    ("tip-rod-inertia-triangle", ["model-5lb", "--set", "model.tip_rod_axial_inertia_lb_in2=1"],
     ["model.tip_rod_axial_inertia_lb_in2"]),
]


@pytest.mark.parametrize("argv, expected", [pytest.param(a, e, id=i) for i, a, e in BAD_INPUT])
def test_bad_input_one_line_exit_2(capsys, tmp_path, argv, expected):
    for name in FILES:
        (tmp_path / name).write_bytes(_file_bytes(name))
    tmp = str(tmp_path)
    argv = [a.replace("{tmp}", tmp) for a in argv]
    code, out, err = run(capsys, "steady", *argv)
    assert code == EXIT_BAD_INPUT, err
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert "Traceback" not in err
    assert err.startswith("samara: error: "), err
    for text in expected:
        assert text.replace("{tmp}", tmp) in err, err


def test_catalogue_is_distinct():
    ids = [i for i, _, _ in BAD_INPUT]
    argvs = [tuple(a) for _, a, _ in BAD_INPUT]
    assert len(set(ids)) == len(ids) and len(set(argvs)) == len(argvs) >= 12


@pytest.mark.parametrize("argv, expected", [
    pytest.param([], "COMMAND", id="no-command"),
    pytest.param(["stedy", "model-5lb"], "stedy", id="unknown-command"),
    pytest.param(["steady"], "config", id="no-config"),
    pytest.param(["steady", "model-5lb", "--jsn"], "--jsn", id="unknown-flag"),
])
def test_bad_command_line_one_line_exit_2(capsys, argv, expected):
    code, out, err = run(capsys, *argv)
    assert code == EXIT_BAD_INPUT
    assert out == ""
    assert err.count("\n") == 1 and "Traceback" not in err
    assert expected in err


# --- good input -------------------------------------------------------------------------------

def _check_steady_json(d: dict) -> None:
    for key in STEADY_KEYS:
        assert key in d, key
    assert isinstance(d["converged"], bool)
    assert isinstance(d["iterations"], int)
    assert isinstance(d["wall_s"], float) and d["wall_s"] >= 0.0
    assert len(d["q"]) == len(Q_NAMES) == 11
    for key, name in zip(d["q"], Q_NAMES):  # the paper's unknowns in order, unit in the name
        assert key.startswith(name + "_"), (key, name)
    if d["converged"]:
        for key in NUMBER_KEYS:
            assert isinstance(d[key], float) and math.isfinite(d[key]), key
        assert all(isinstance(v, float) for v in d["q"].values())
        assert d["residual_norm"] is not None and d["residual_norm"] < 1e-8
    else:
        for key in NUMBER_KEYS:
            assert d[key] is None, key  # never a number as if it had converged
        assert all(v is None for v in d["q"].values())


def test_steady_json_model_5lb(capsys):
    code, out, err = run(capsys, "steady", "model-5lb", "--json")
    assert code == EXIT_OK, err
    assert err == ""
    d = json.loads(out)
    _check_steady_json(d)
    assert d["converged"] is True
    assert 10.0 < d["sink_rate_ft_s"] < 300.0
    assert d["spin_rate_hz"] > 1.0 and d["spin_rate_hz"] < 200.0
    assert 0.0 < d["cone_angle_deg"] < 90.0


def test_steady_text_model_5lb(capsys):
    code, out, err = run(capsys, "steady", "model-5lb")
    assert code == EXIT_OK, err
    assert err == ""
    assert "sink rate" in out and "ft/s" in out
    assert "spin rate" in out and "Hz" in out
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


def test_file_config_same_as_builtin(capsys, tmp_path):
    path = tmp_path / "five.toml"
    path.write_text(_valid_toml(), encoding="utf-8")
    code, out, _ = run(capsys, "steady", "model-5lb", "--json")
    assert code == EXIT_OK
    builtin = json.loads(out)
    code, out, err = run(capsys, "steady", str(path), "--json")
    assert code == EXIT_OK, err
    from_file = json.loads(out)
    for key in NUMBER_KEYS:
        assert from_file[key] == pytest.approx(builtin[key], rel=1e-9, abs=1e-9), key


def test_set_override_changes_result_and_last_wins(capsys):
    code, out, _ = run(capsys, "steady", "model-5lb", "--json")
    base = json.loads(out)
    code, out, err = run(capsys, "steady", "model-5lb", "--json", "--set", "wing.span_in=3",
                         "--set", "wing.span_in=8.0")
    assert code == EXIT_OK, err
    longer = json.loads(out)
    assert longer["converged"]
    assert longer["sink_rate_ft_s"] != base["sink_rate_ft_s"]
    code, out, _ = run(capsys, "steady", "model-5lb", "--json", "--set", "wing.span_in=8.0")
    assert json.loads(out)["sink_rate_ft_s"] == pytest.approx(longer["sink_rate_ft_s"], rel=1e-9)


def test_design_a_with_a_wing(capsys):
    code, out, err = run(capsys, "steady", "design-a", "--json", *DESIGN_A_WING)
    assert code in (EXIT_OK, EXIT_FAILED), err
    d = json.loads(out)
    _check_steady_json(d)
    assert d["converged"] is (code == EXIT_OK)
    if not d["converged"]:
        assert d["sink_rate_ft_s"] is None
    code_text, text, _ = run(capsys, "steady", "design-a", *DESIGN_A_WING)
    assert code_text == code
    if code == EXIT_OK:
        assert "sink rate" in text and "ft/s" in text
    else:
        assert "NOT CONVERGED" in text


def test_not_converged_exit_1_null_numbers(capsys, monkeypatch):
    """A solve that stops short: exit 1, JSON with converged false and null sink, no fake numbers."""
    import samara_mj.cli.steady as command

    real = command.steady_state

    def starved(p, **kw):  # the solve's numbers are there, but it did not finish
        r = real(p, **kw)
        return dataclasses.replace(r, converged=False, status=Status.MAX_ITERATIONS,
                                   message="no convergence in 3 iterations")

    monkeypatch.setattr(command, "steady_state", starved)
    code, out, err = run(capsys, "steady", "model-5lb", "--json")
    assert code == EXIT_FAILED
    d = json.loads(out)  # strict JSON (no NaN / Infinity tokens)
    assert d["converged"] is False
    assert d["sink_rate_ft_s"] is None
    _check_steady_json(d)
    code, out, err = run(capsys, "steady", "model-5lb")
    assert code == EXIT_FAILED
    assert "NOT CONVERGED" in out
    assert "Traceback" not in out + err


def test_internal_error_is_one_line(capsys, monkeypatch):
    import samara_mj.cli.steady as command

    def broken(p, **kw):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(command, "steady_state", broken)
    monkeypatch.delenv("SAMARA_DEBUG", raising=False)
    code, out, err = run(capsys, "steady", "model-5lb", "--json")
    assert code == EXIT_FAILED
    assert out == ""
    assert err.count("\n") == 1 and "Traceback" not in err and "boom" in err


# --- the installed console script -------------------------------------------------------------

def _console_script() -> str | None:
    here = Path(sys.executable).parent / ("samara.exe" if os.name == "nt" else "samara")
    return str(here) if here.exists() else shutil.which("samara")


def test_console_script_steady_json():
    exe = _console_script()
    if exe is None:
        pytest.fail("the `samara` console script is not installed (pip install -e .)")
    proc = subprocess.run([exe, "steady", "model-5lb", "--json"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == EXIT_OK, proc.stderr
    d = json.loads(proc.stdout)
    _check_steady_json(d)
    assert d["converged"] is True


# --- the program's exit (cli.run) -------------------------------------------------------------

_RUN = ("import atexit, json, os, sys, threading, time\nfrom samara_mj.cli import run\n{setup}\n"
        "sys.argv = ['samara'] + {argv!r}\nrun()\n")


def _program(tmp_path, argv, setup="", env=None) -> subprocess.CompletedProcess:
    """cli.run() as the program, in a fresh interpreter, after the lines `setup`."""
    return subprocess.run([sys.executable, "-c", _RUN.format(setup=setup, argv=list(argv))],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600,
                          env={**os.environ, **(env or {})})


_SEEN = ("atexit.register(lambda: open('seen', 'w').write(json.dumps("
         "[os.environ.get('MUJOCO_GL'), 'glfw' in sys.modules])))")


@pytest.mark.slow  # fresh interpreters
def test_the_program_runs_the_exit_handlers_and_keeps_what_it_printed(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    proc = subprocess.run([sys.executable, "-c", _RUN.format(setup=_SEEN, argv=["defaults",
                          "--json"])], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600, env=env)
    assert proc.returncode == EXIT_OK and proc.stderr == ""
    assert "keys" in json.loads(proc.stdout)  # all of it: flushed before the process ended
    # an exit handler registered before the command ran, ran after it
    assert json.loads((tmp_path / "seen").read_text()) == ["disable", False]
    # a command that draws nothing never loads MuJoCo's OpenGL context (GLFW)
    (tmp_path / "seen").unlink()
    proc = subprocess.run([sys.executable, "-c", _RUN.format(setup=_SEEN, argv=["mjcf",
                          "model-5lb", "-o", "m.xml"])], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600, env=env)
    assert proc.returncode == EXIT_OK, proc.stderr
    assert json.loads((tmp_path / "seen").read_text()) == ["disable", False]
    assert (tmp_path / "m.xml").read_text().startswith("<mujoco")
    # the user's own choice of OpenGL backend stands
    proc = _program(tmp_path, ["defaults"], setup=_SEEN, env={"MUJOCO_GL": "egl"})
    assert proc.returncode == EXIT_OK
    assert json.loads((tmp_path / "seen").read_text())[0] == "egl"


@pytest.mark.slow  # fresh interpreters
def test_the_program_exits_with_each_commands_code(tmp_path):
    proc = _program(tmp_path, ["--version"])  # argparse's own exit
    assert proc.returncode == EXIT_OK and proc.stdout.startswith("samara_mj ")
    proc = _program(tmp_path, ["steady", "model-5lb", "--method", "nope"])
    assert proc.returncode == EXIT_BAD_INPUT and proc.stdout == ""
    assert len(proc.stderr.strip().splitlines()) == 1 and "nope" in proc.stderr


@pytest.mark.slow  # fresh interpreters
def test_the_program_waits_for_a_thread_that_still_runs(tmp_path):
    late = ("threading.Thread(target=lambda: (time.sleep(0.5), "
            "open('late', 'w').write('done'))).start()")
    proc = _program(tmp_path, ["defaults", "--json"], setup=late)
    assert proc.returncode == EXIT_OK and "keys" in json.loads(proc.stdout)
    assert (tmp_path / "late").read_text() == "done"


@pytest.mark.slow  # fresh interpreters
def test_the_program_does_not_wait_for_a_daemon_thread(tmp_path):
    # a daemon thread is left, as the interpreter leaves it
    idle = "threading.Thread(target=lambda: time.sleep(60), daemon=True).start()"
    t0 = time.perf_counter()
    proc = _program(tmp_path, ["defaults", "--json"], setup=idle)
    assert proc.returncode == EXIT_OK and "keys" in json.loads(proc.stdout)
    assert time.perf_counter() - t0 < 30.0  # not the daemon's 60 s


_LATE_SIGNALS = (
    "import signal, samara_mj.cli as cli\n"
    "cli.main = lambda process=False: 143  # a run that SIGTERM stopped\n"
    "def late():  # more signals while the exit handlers (a recording's close) still run\n"
    "    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):\n"
    "        os.kill(os.getpid(), sig)\n"
    "    time.sleep(0.2)\n"
    "    open('finished', 'w').write('yes')\n"
    "atexit.register(late)")


@pytest.mark.slow  # fresh interpreters
def test_signals_after_a_stop_do_not_cut_the_exit_handlers_short(tmp_path):
    proc = _program(tmp_path, ["defaults"], setup=_LATE_SIGNALS)
    assert proc.returncode == 143, (proc.returncode, proc.stderr)  # the stop's code, not killed
    assert proc.stderr == ""  # no "Exception ignored in atexit callback ... KeyboardInterrupt"
    assert (tmp_path / "finished").read_text() == "yes"


# --- what a command loads ----------------------------------------------------------------------

_LOADED = ("import json, sys\nfrom samara_mj.cli import main\ncode = main({argv!r})\n"
           "print(code, json.dumps([m for m in {names!r} if m in sys.modules]), file=sys.stderr)\n")
_ENGINES = ("mujoco", "numba", "scipy", "matplotlib", "rerun", "pyarrow",
            "samara_mj.sim.drop", "samara_mj.mj.callback")


def _loaded(tmp_path, *argv: str) -> tuple[int, list[str]]:
    """(exit code, which of _ENGINES the command loaded), in a fresh interpreter."""
    proc = subprocess.run([sys.executable, "-c", _LOADED.format(argv=list(argv), names=_ENGINES)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    code, _, names = proc.stderr.strip().splitlines()[-1].partition(" ")
    return int(code), json.loads(names)


@pytest.mark.slow  # fresh interpreters
def test_each_command_loads_only_the_engines_it_runs(tmp_path):
    # the parsers load no engine, so --help, defaults and a flag error start at once
    assert _loaded(tmp_path, "defaults", "--json") == (0, [])
    assert _loaded(tmp_path, "steady", "model-5lb", "--method", "nope") == (2, [])
    # mjcf builds the model without the compiled kernels; steady solves without the drop stack
    code, mods = _loaded(tmp_path, "mjcf", "model-5lb", "-o", "m.xml")
    assert code == 0 and mods == ["mujoco"]
    code, mods = _loaded(tmp_path, "steady", "model-5lb", "--json")
    assert code == 0 and {"matplotlib", "rerun", "pyarrow", "samara_mj.sim.drop"}.isdisjoint(mods)
    assert {"mujoco", "numba", "scipy"} <= set(mods)


@pytest.mark.parametrize("argv, noted", [
    (["steady", "model-5lb"], True), (["drop", "model-5lb"], True),
    (["mjcf", "model-5lb"], False), (["defaults"], False),
    (["steady", "model-5lb", "--method", "nope"], False),  # bad input: nothing to compile
])
def test_the_compile_note_comes_only_before_a_command_that_compiles(capsys, monkeypatch, argv,
                                                                   noted):
    from samara_mj.cli import defaults, mjcf, sim, steady
    from samara_mj.core import numba_cache

    monkeypatch.setattr(numba_cache, "is_warm", lambda folder=None: False)  # a cold cache
    for module, name in ((steady, "cmd_steady"), (sim, "cmd_drop"), (mjcf, "cmd_mjcf"),
                         (defaults, "cmd_defaults")):
        monkeypatch.setattr(module, name, lambda args: 0)  # the command itself not run
    code, out, err = run(capsys, *argv)
    assert code == (2 if "nope" in argv else 0)
    assert ("compiling the aerodynamic kernels" in err) is noted, err


def test_a_tip_inertia_no_weight_within_the_chord_can_have_is_refused_in_one_line(capsys):
    # model-5lb: m2 = 0.1065 lbm, c.g. 25 %, chord 4 in: at most 0.1065 * 0.25 * 0.75 * 16 =
    # 0.3195 lbm in^2 within the chord; 3 m2 c^2 / 12 = 0.426 needs a stated reach
    code, out, err = run(capsys, "steady", "model-5lb", "--set",
                         "model.tip_rod_inertia_lb_in2=0.426")
    assert code == EXIT_BAD_INPUT and out == "" and err.count("\n") == 1
    assert "model.tip_rod_inertia_lb_in2" in err and "0.3195" in err
    assert "model.tip_weight_reach_in" in err
    # with the weight reaching 0.25 in beyond each end: (1 + 0.25)(3 + 0.25) 0.1065 = 0.4327
    code, out, err = run(capsys, "steady", "model-5lb", "--set",
                         "model.tip_rod_inertia_lb_in2=0.426", "--set",
                         "model.tip_weight_reach_in=0.25", "--json")
    assert code in (0, 1) and err == "", err


def test_python_dash_m_runs_the_program_and_the_version_names_the_libraries(tmp_path):
    from importlib import metadata

    proc = subprocess.run([sys.executable, "-m", "samara_mj", "--version"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == EXIT_OK and proc.stderr == "", proc.stderr
    line = proc.stdout.strip()
    assert line.startswith("samara_mj ") and len(proc.stdout.splitlines()) == 1
    for dist in ("mujoco", "rerun-sdk", "numba"):
        assert f"{dist} {metadata.version(dist)}" in line, line
    proc = subprocess.run([sys.executable, "-m", "samara_mj", "steady", "model-5lb", "--set",
                           "wing.span_in=-1"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == EXIT_BAD_INPUT and "wing.span_in" in proc.stderr


@pytest.mark.parametrize("name", ["x.jpg", "plot", "x.PNG.svg"])
def test_a_png_path_that_does_not_say_png_is_refused_before_the_drop(capsys, tmp_path, name):
    code, out, err = run(capsys, "drop", "model-5lb", "--no-rrd", "--png", str(tmp_path / name))
    assert code == EXIT_BAD_INPUT and out == "" and err.count("\n") == 1
    assert "--png" in err and ".png" in err and not (tmp_path / name).exists()
