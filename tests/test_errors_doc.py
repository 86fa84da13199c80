"""docs/errors.md says what each stop signal, a full disk, a lost worker and an unanswering peer
lead to, as the code does it."""
from __future__ import annotations

import re
import signal
from pathlib import Path

from samara_mj.core.signals import STOP_SIGNALS

KERNELS = False

PAGE = Path(__file__).resolve().parents[1] / "docs" / "errors.md"


def _signal_rows() -> dict[str, str]:
    """The rows of the signals table, by each signal named in its first cell."""
    text = PAGE.read_text(encoding="utf-8")
    table = text[text.index("## Signals"):]
    table = table[:table.index("\n## ", 3)]
    rows = {}
    for line in table.splitlines():
        if line.startswith("| SIG"):
            first = line.split("|")[1]
            for name in re.findall(r"SIG[A-Z0-9]+", first):
                rows[name] = line
    return rows


def test_every_stop_signal_is_in_the_table_as_a_stop_with_its_exit_code():
    rows = _signal_rows()
    for sig in STOP_SIGNALS:
        name = signal.Signals(sig).name
        assert name in rows, f"{name} is a stop in the code but not in docs/errors.md"
        cells = [c.strip() for c in rows[name].split("|")]
        assert "a stop" in cells[3], (name, cells)
        assert str(128 + int(sig)) in cells[4], (name, cells)  # the shell's 128 + signal number
    # and what is not a stop is not said to be one
    for name in ("SIGQUIT", "SIGKILL"):
        assert name in rows and "a stop" not in rows[name].split("|")[3].replace("not a stop", "")


def test_a_full_disk_a_lost_worker_and_an_unanswering_peer_are_explained():
    text = " ".join(PAGE.read_text(encoding="utf-8").split())
    for said in ("no recording was kept", "the disk is full",          # a full disk
                 "a worker process died, killed by signal 9",          # a lost worker
                 "accepted the connection but sent nothing in 20 s",   # a silent peer
                 "does not speak Dask's protocol",                     # a peer that is not Dask
                 "no process reads from the pipe"):                    # an output pipe unread
        assert said in text, said
