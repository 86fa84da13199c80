"""Outputs are checked against each other, the recording's default path included, and against
standard output, before any work; nothing is written onto what the user did not name."""
from __future__ import annotations

import subprocess
import sys

import pytest

from samara_mj import cli

KERNELS = False  # every case is refused before a kernel runs


def _never(*args, **kwargs):
    raise AssertionError("the work started")


@pytest.mark.parametrize("flag", ["--csv", "--parquet", "--png"])
def test_a_series_file_on_the_recordings_default_path_is_refused_before_the_drop(
        capsys, tmp_path, monkeypatch, flag):
    import samara_mj.cli.sim as cli_sim

    monkeypatch.setattr(cli_sim, "run_drop", _never)
    monkeypatch.chdir(tmp_path)
    # the default recording of this drop is recordings/model-5lb-drop.rrd
    path = "recordings/model-5lb-drop.rrd" if flag != "--png" else "recordings/x.png"
    argv = ["drop", "model-5lb", flag, path]
    if flag == "--png":
        argv += ["--rrd", "recordings/x.png"]
    code = cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "name the same file" in err[0], err
    assert not (tmp_path / "recordings").exists() or not any((tmp_path / "recordings").iterdir())


def test_an_output_to_standard_output_beside_the_json_is_refused(tmp_path):
    # --rrd /dev/stdout --json > x.out: the recording's rename would replace x.out and the JSON
    # with it; refused, and x.out is left as the shell made it
    out = tmp_path / "x.out"
    with open(out, "w") as fh:
        proc = subprocess.run([sys.executable, "-m", "samara_mj", "drop", "model-5lb",
                               "--duration", "0.2", "--rrd", "/dev/stdout", "--json"],
                              cwd=tmp_path, stdout=fh, stderr=subprocess.PIPE, text=True,
                              timeout=300)
    lines = [ln for ln in proc.stderr.splitlines() if not ln.startswith("samara: compiling")]
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "--rrd: /dev/stdout is standard output" in lines[0]
    assert out.read_text() == "" and sorted(p.name for p in tmp_path.iterdir()) == ["x.out"]


def test_recording_a_sample_that_has_no_drop_is_refused_before_the_study(
        capsys, tmp_path, monkeypatch):
    # a c.g. drawn outside the chord makes some samples invalid: recording one of them is bad
    # input found before any drop, and nothing is written
    from samara_mj.studies import dispersion as ds
    from samara_mj.studies.dispersion import plan as ds_plan

    import samara_mj.cli.dispersion_study as cli_ds

    vary = "wing.tip_cg_pct_chord=uniform:-50:150"
    argv = ["dispersion", "model-5lb", "--n", "8", "--duration", "1", "--vary", vary,
            "--out", str(tmp_path / "o")]
    from samara_mj.cli import build_parser

    study = cli_ds._study(build_parser().parse_args(argv),
                          cli_ds.load_params("model-5lb", []))
    bad = next(i for i in range(8) if ds_plan.sample(study, i).case is None)
    monkeypatch.setattr(ds, "run_study", _never)
    code = cli.main(argv + ["--record", str(bad)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "that sample has no drop" in err[0], err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
