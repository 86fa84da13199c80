"""A recording that cannot be finished says so: one line, the truth about what was kept, no wait
without end on Rerun's file writer."""
from __future__ import annotations

import threading

import pytest

from samara_mj import cli
from samara_mj.sim import recording
from samara_mj.sim.recording import DropRecorder


def test_a_disk_that_fills_while_the_recording_is_finished_says_nothing_was_kept(
        capsys, tmp_path, monkeypatch):
    # the room check stops the drop (another process is filling the disk), and then the file
    # cannot be finished either (Rerun's writer gave up): the line must not say it was kept
    import samara_mj.cli.sim as cli_sim

    calls = {"n": 0}
    real_room = cli_sim.room

    def filling(path, size=0):
        calls["n"] += 1
        return (0.0, 28) if calls["n"] > 3 else real_room(path, size)

    def writer_gone(tmp, path):
        raise OSError("File-writer thread shut down prematurely")

    monkeypatch.setattr(cli_sim, "room", filling)
    monkeypatch.setattr(recording, "move_into_place", writer_gone)
    monkeypatch.setattr(cli_sim, "_WATCH_EVERY", 1)
    monkeypatch.chdir(tmp_path)
    code = cli.main(["drop", "model-5lb", "--duration", "2", "--rrd", "d.rrd"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1, err
    assert "no recording was kept" in err[0] and "stopped at t = " in err[0], err
    assert "keeps what ran" not in err[0] and "File-writer thread" in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_file_writer_that_never_finishes_is_waited_on_for_a_bounded_time(tmp_path, monkeypatch):
    rec = DropRecorder(tmp_path / "x.rrd", name="x")
    rec.add_sample(0.001, sink_rate_ft_s=1.0)
    release = threading.Event()
    real = rec._rec.disconnect

    def stuck():
        release.wait()  # a writer blocked on a full disk
        real()

    monkeypatch.setattr(recording, "FILE_FLUSH_S", 0.5)
    monkeypatch.setattr(rec._rec, "disconnect", stuck)
    try:
        with pytest.raises(OSError, match="did not finish closing the file within 0.5 s"):
            rec.close()
    finally:
        release.set()
    assert list(tmp_path.iterdir()) == []  # no file, never a truncated one


def test_a_stop_whose_recording_cannot_be_finished_keeps_its_exit_code_and_says_so(
        capsys, tmp_path, monkeypatch):
    import samara_mj.cli.sim as cli_sim

    def ctrl_c(self):
        raise KeyboardInterrupt("interrupted at t = 0.100 s of simulated time")

    def writer_gone(tmp, path):
        raise OSError("File-writer thread shut down prematurely")

    monkeypatch.setattr(cli_sim.Recording, "_check", ctrl_c)
    monkeypatch.setattr(cli_sim, "_WATCH_EVERY", 1)
    monkeypatch.setattr(recording, "move_into_place", writer_gone)
    monkeypatch.chdir(tmp_path)
    code = cli.main(["drop", "model-5lb", "--duration", "2", "--rrd", "d.rrd"])
    err = capsys.readouterr().err
    assert code == 130, err
    assert "samara: warning: no recording was kept (it could not be finished: File-writer" in err
    assert "samara: interrupted at t = " in err and list(tmp_path.iterdir()) == []  # the drop's time
