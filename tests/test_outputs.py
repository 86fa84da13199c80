"""A drop's outputs beyond Rerun: the series log, CSV, Parquet, the PNG figure, --channels, and the
help text of every flag.

The drops here are 0.6-2.5 s long (a few revolutions of model-5lb, well under a second of wall time);
the log and the writers are also checked on synthetic values known in closed form.
"""
from __future__ import annotations

import argparse
import csv
import json
import math

import numpy as np
import pytest

from samara_mj import cli
from samara_mj.core.files import OutputRefused
from samara_mj.sim import export
from samara_mj.sim.series import (ALTITUDE, CHANNELS, POSE_CHANNELS, REVOLUTION_CHANNELS,
                                  SAMPLE_CHANNELS, SeriesLog, Tee, parse_channels)

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
SHORT = ("drop", "model-5lb", "--duration", "0.6", "--no-rrd")


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def synthetic_log(n: int = 50) -> SeriesLog:
    """n samples every 2 ms of the drop's keys (value = key index + t), a revolution every 10."""
    log = SeriesLog()
    for i in range(1, n + 1):
        t = i * 2e-3
        log.add_sample(t, **{k: j + t for j, k in enumerate(SAMPLE_CHANNELS + POSE_CHANNELS)})
        if i % 10 == 0:
            log.revolution(t, sink=10 * 0.3048, spin=2 * math.pi * 5.0, cone=math.radians(20.0))
            log.add_sample(t, mean_sink_rate_ft_s=10.0, mean_spin_rate_hz=5.0, mean_cone_angle_deg=20.0)
    return log


# --- the log ------------------------------------------------------------------------------------

def test_series_log_keeps_rows_and_merges_a_time():
    log = synthetic_log()
    assert len(log) == 50                                  # the means share their sample's row
    assert log.keys == CHANNELS
    t, v = log.series("mean_spin_rate_hz")
    np.testing.assert_allclose(t, [0.02, 0.04, 0.06, 0.08, 0.1])
    np.testing.assert_array_equal(v, 5.0)
    _, rev = log.series("rev_sink_rate_ft_s")
    np.testing.assert_allclose(rev, 10.0, rtol=1e-12)      # SI in, ft/s kept
    assert log.revolutions[0][0] == 0.02 and log.revolutions[0][2] == pytest.approx(2 * math.pi * 5)
    assert np.isnan(log.column("mean_spin_rate_hz")[0])    # absent in most rows
    assert log.frame_due(0.1, 80.0) is False               # no scene
    log.log_frame(0.1, body_pos=None)                      # accepted, ignored


def test_tee_fans_out_and_frames_go_only_where_due():
    class Scene:
        def __init__(self):
            self.frames, self.samples, self.revs = [], [], []

        def add_sample(self, t, **v):
            self.samples.append((t, v))

        def frame_due(self, t, spin=None):
            return True

        def log_frame(self, t, **kw):
            self.frames.append(t)

        def revolution(self, t, **kw):
            self.revs.append((t, kw))
    scene, log = Scene(), SeriesLog()
    tee = Tee(scene, None, log)                            # None members are dropped
    tee.add_sample(0.002, sink_rate_ft_s=1.0)
    assert tee.frame_due(0.002, 10.0)
    tee.log_frame(0.002, body_pos=[0, 0, 0])
    tee.revolution(0.002, sink=1.0, spin=2.0, cone=0.1)
    assert scene.frames == [0.002] and len(scene.samples) == 1 and len(scene.revs) == 1
    assert log.keys == ("sink_rate_ft_s",) + REVOLUTION_CHANNELS


def test_states_give_the_series_that_samples_gave():
    """A drop's raw states (start, add_state: converted in bulk when read) give the log, and so
    the files, that the same values converted one sample at a time gave."""
    from .test_recording import STATE_DT, by_hand, state, state_layout
    layout = state_layout()
    bulk, hand = SeriesLog(), SeriesLog()
    bulk.start(layout)
    for i in range(1, 5001):                                # past the buffer's first size: it grows
        t = i * STATE_DT
        bulk.add_state(t, *state(t))
        by_hand(hand, layout, t, *state(t))
        hand.add_sample(t, **{ALTITUDE: state(t)[0][2] / 0.3048})   # the centerbody's z, ft
        if i % 50 == 0:                                     # a revolution and the window's means
            for log in (bulk, hand):
                log.revolution(t, sink=3.0, spin=20.0, cone=0.3)
                log.add_sample(t, mean_sink_rate_ft_s=10.0, mean_spin_rate_hz=3.0, mean_cone_angle_deg=17.0)
        if i == 2500:                                       # read half-way: converted, then more come
            assert len(bulk.series("spin_rate_hz")[0]) == 2500
    assert len(bulk) == len(hand) == 5000 and bulk.keys == hand.keys == CHANNELS
    assert export.csv_text(bulk) == export.csv_text(hand)   # the same numbers, to the last digit


def test_tee_hands_the_states_to_every_member():
    class Counting:
        def __init__(self):
            self.layouts, self.states = [], 0

        def start(self, layout):
            self.layouts.append(layout)

        def add_state(self, t, qpos, ten_length, motion, userdata):
            self.states += 1
    from .test_recording import state, state_layout
    counting, log = Counting(), SeriesLog()
    tee = Tee(counting, log)
    layout = state_layout()
    tee.start(layout)
    for i in range(1, 4):
        tee.add_state(i * 2e-3, *state(i * 2e-3))
    assert counting.layouts == [layout] and counting.states == 3 and len(log) == 3
    with pytest.raises(RuntimeError, match="start"):
        SeriesLog().add_state(0.002, *state(0.002))     # a log told nothing of the drop


def test_channels_are_parsed_and_checked():
    assert parse_channels(" spin_rate_hz,sink_rate_ft_s,spin_rate_hz ") == ("spin_rate_hz", "sink_rate_ft_s")
    assert parse_channels("t_s,cone_angle_deg") == ("cone_angle_deg",)
    for bad, why in (("sink", "unknown channel 'sink'"), ("spin_rate_hz,,sink_rate_ft_s", "empty"), ("t_s", "no channel")):
        with pytest.raises(ValueError, match=why):
            parse_channels(bad)


# --- the writers --------------------------------------------------------------------------------

def test_csv_reads_back_exactly(tmp_path):
    log = synthetic_log()
    path = export.write_outputs(log, csv=tmp_path / "a" / "s.csv")["csv"]   # the folder is made
    rows = list(csv.reader(path.open()))
    assert rows[0] == ["t_s", *CHANNELS]
    assert len(rows) == 51
    cols = log.columns()
    for j, name in enumerate(rows[0]):
        got = np.array([float(r[j]) if r[j] else math.nan for r in rows[1:]])
        np.testing.assert_array_equal(got, cols[name])       # repr round-trips, empty = NaN


def test_parquet_has_the_columns_nulls_and_units(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    log = synthetic_log()
    chosen = ("spin_rate_hz", "mean_spin_rate_hz")
    path = export.write_outputs(log, parquet=tmp_path / "s.parquet", channels=chosen, name="x")["parquet"]
    table = pq.read_table(path)
    assert table.column_names == ["t_s", *chosen]
    np.testing.assert_array_equal(table.column("spin_rate_hz").to_numpy(), log.column("spin_rate_hz"))
    assert table.column("mean_spin_rate_hz").null_count == 45
    units = json.loads(table.schema.metadata[b"units"])
    assert units == {"t_s": "s", "spin_rate_hz": "Hz", "mean_spin_rate_hz": "Hz"}
    assert table.schema.metadata[b"name"] == b"x"


def test_figure_has_a_unit_on_every_axis(tmp_path):
    fig = export.figure(synthetic_log(), title="synthetic")
    axes = fig.get_axes()
    labels = [ax.get_ylabel() for ax in axes]
    assert labels == ["sink rate (ft/s)", "spin rate (Hz)", "cone angle (deg)", "tip twist (deg)",
                      "cord tension (lbf)"]
    assert axes[-1].get_xlabel() == "simulated time (s)"
    assert len(axes[-1].get_lines()) == 4                   # the four cords
    path = export.write_outputs(synthetic_log(), png=tmp_path / "f.png")["png"]
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_writers_refuse_a_directory_and_write_a_set_or_nothing(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(OutputRefused, match="directory"):
        export.write_outputs(synthetic_log(), csv=tmp_path / "d")
    with pytest.raises(OutputRefused):
        export.write_outputs(synthetic_log(), csv=tmp_path / "ok.csv", png=tmp_path / "d")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]   # neither file, no temporary


# --- the command line ---------------------------------------------------------------------------

def test_drop_writes_csv_parquet_and_png(tmp_path, capsys):
    pytest.importorskip("pyarrow.parquet")
    import pyarrow.parquet as pq
    out = tmp_path / "out"
    code, stdout, err = run(capsys, "drop", "model-5lb", "--duration", "2.5", "--no-rrd",
                            "--json", "--csv", str(out / "d.csv"),
                            "--parquet", str(out / "d.parquet"), "--png", str(out / "d.png"))
    assert code == EXIT_FAILED, err                            # 2.5 s: not yet steady
    d = json.loads(stdout)
    assert d["csv"] == str(out / "d.csv") and d["parquet"] == str(out / "d.parquet")
    assert d["png"] == str(out / "d.png") and d["rrd"] is None
    rows = list(csv.reader(open(d["csv"])))
    assert rows[0][:len(SAMPLE_CHANNELS) + 1] == ["t_s", *SAMPLE_CHANNELS]
    assert len(rows) - 1 == 1250                               # a sample every 2 ms
    assert float(rows[-1][0]) == pytest.approx(2.5)
    table = pq.read_table(d["parquet"])
    assert table.column_names == rows[0] and table.num_rows == 1250
    assert open(d["png"], "rb").read(4) == b"\x89PNG"
    # the last window's means are still reported (the drop ended unsteady), and are the last
    # window means of the file
    assert d["last_window"]["spin_rate_hz"] == pytest.approx(
        float([r for r in rows if r[rows[0].index("mean_spin_rate_hz")]][-1][rows[0].index("mean_spin_rate_hz")]),
        rel=1e-12)
    assert sorted(p.name for p in out.iterdir()) == ["d.csv", "d.parquet", "d.png"]


def test_drop_channels_select_the_columns(tmp_path, capsys):
    path = tmp_path / "c.csv"
    code, stdout, _ = run(capsys, *SHORT, "--csv", str(path), "--channels",
                          "spin_rate_hz,sink_rate_ft_s,rev_spin_rate_hz")
    assert code == EXIT_FAILED
    header = path.read_text().splitlines()[0]
    assert header == "t_s,spin_rate_hz,sink_rate_ft_s,rev_spin_rate_hz"
    assert f"time series: {path}" in stdout


@pytest.mark.parametrize("argv, words", [
    (("--csv", "x.csv", "--channels", "sink"), ["--channels", "unknown channel 'sink'"]),
    (("--channels", "sink_rate_ft_s"), ["--channels", "--csv or --parquet"]),
    (("--csv", ""), ["--csv", "empty"]),
    (("--png", "{tmp}"), ["--png", "directory"]),
    (("--csv", "{tmp}/same", "--parquet", "{tmp}/same"), ["same file"]),
    (("--open",), ["--open", "--no-rrd"]),
], ids=["unknown-channel", "channels-without-file", "empty-path", "png-directory", "same-file",
        "open-without-recording"])
def test_bad_output_flags_are_one_line_and_exit_2(tmp_path, capsys, argv, words):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, stdout, err = run(capsys, *SHORT, *argv)
    assert code == EXIT_BAD_INPUT and stdout == ""
    assert err.startswith("samara: error:") and err.count("\n") == 1, err
    for w in words:
        assert w in err, err
    assert list(tmp_path.iterdir()) == []                      # checked before the drop ran


def _every_action(parser: argparse.ArgumentParser, trail=()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _every_action(sub, trail + (name,))
        else:
            yield trail, action


def test_every_flag_has_help_text():
    parser = cli.build_parser()
    missing = [(trail, a.option_strings or a.dest) for trail, a in _every_action(parser)
               if not a.help or a.help == argparse.SUPPRESS]
    assert missing == []
    flags = {a.dest for trail, a in _every_action(parser) if trail == ("drop",)}
    assert {"csv", "parquet", "png", "channels", "open"} <= flags


def test_an_interrupted_drop_keeps_the_series_that_ran(tmp_path, capsys, monkeypatch):
    """Ctrl-C during the drop: the files hold what ran (as the recording does), exit 130."""
    import samara_mj.cli.sim as sim_cli

    def stopped(params, options, *, recorder=None, **kw):
        for i in range(1, 11):
            recorder.add_sample(i * 2e-3, sink_rate_ft_s=float(i), spin_rate_hz=2.0 * i)
        raise KeyboardInterrupt("interrupted at t = 0.020 s of simulated time")
    monkeypatch.setattr(sim_cli, "run_drop", stopped)
    path = tmp_path / "stopped.csv"
    code, out, err = run(capsys, "drop", "model-5lb", "--no-rrd", "--csv", str(path))
    assert code == 130 and "interrupted at t = 0.020 s" in err
    rows = path.read_text().splitlines()
    assert rows[0] == "t_s,sink_rate_ft_s,spin_rate_hz" and len(rows) == 11
    assert rows[-1] == "0.02,10.0,20.0"
