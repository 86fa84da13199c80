"""`samara sweep` prints a table of its results, and writes a plain CSV (its header row first, as
any CSV reader takes it) with what the sweep was in the JSON beside it."""
from __future__ import annotations

import csv
import json

import pandas as pd
import pytest

from samara_mj.cli import main
from samara_mj.core import units
from samara_mj.studies.sweep import CSV_COLUMNS, read_csv, sweep
from samara_mj.studies.sweep import write as sweep_write
from samara_mj.studies.sweep.write import csv_text


@pytest.fixture(scope="module")
def two_keys():
    """A sweep of two keys, small enough for every row of its table."""
    return sweep("model-5lb", [], [("wing.span_in", 6.0, 8.0, 3), ("wing.tip_mass_lbm", 0.1, 0.2, 2)],
                 workers=1, stability="none", progress=False)


def test_the_csv_is_a_plain_table_with_its_header_first(two_keys, tmp_path):
    text = csv_text(two_keys)
    rows = list(csv.reader(text.splitlines()))
    assert rows[0] == ["wing.span_in", "wing.tip_mass_lbm", *CSV_COLUMNS]
    assert len(rows) == 1 + 6
    path = tmp_path / "s.csv"
    path.write_text(text)
    frame = pd.read_csv(path)
    assert list(frame.columns) == rows[0] and len(frame) == 6
    assert frame["wing.span_in"].tolist() == [6.0, 6.0, 7.0, 7.0, 8.0, 8.0]
    assert frame["sink_rate_ft_s"].notna().all()
    cols, table = read_csv(path)  # the package's own reader agrees
    assert cols == rows[0] and len(table) == 6


def test_what_the_sweep_was_is_in_its_json(capsys, tmp_path):
    code = main(["sweep", "model-5lb", "--set", "wing.chord_in=4", "--vary", "wing.span_in=6:8:3",
                 "--workers", "1", "--stability", "none", "--out", str(tmp_path), "--stem", "s"])
    assert code == 0
    capsys.readouterr()
    assert not (tmp_path / "s.csv").read_text().startswith("#")
    d = json.loads((tmp_path / "s.json").read_text())
    assert d["title"] == "model-5lb: wing.span_in 6 to 8 (3 points)"
    assert (d["source"], d["name"], d["overrides"], d["method"], d["stability"]) == (
        "model-5lb", "model-5lb", ["wing.chord_in=4"], "paper", "none")
    assert d["varied"] == [{"key": "wing.span_in", "start": 6.0, "stop": 8.0, "points": 3}]
    assert (d["n_points"], d["n_failed"]) == (3, 0)
    assert d["csv"]["columns"] == ["wing.span_in", *CSV_COLUMNS]
    notes = d["csv"]["notes"]
    assert "paper units" in notes["units"] and "never filled" in notes["not_converged"]
    assert "another branch" in notes["jump"]
    assert "partial" not in d and "stopped" not in d  # a whole sweep


def _table(out: str) -> list[list[str]]:
    """The rows of the results table in the text (the lines after its header, split)."""
    lines = out.splitlines()
    head = next(i for i, ln in enumerate(lines) if "sink ft/s" in ln)
    rows = []
    for ln in lines[head + 1:]:
        parts = ln.split()
        if not parts or parts[1] == "points," or not (parts[0][0].isdigit()
                                                      or parts[0] == "..."):
            break  # the line after the table: "N points, M converged, ..."
        rows.append(parts)
    return rows


def test_the_command_prints_each_points_values_and_results(capsys, tmp_path, two_keys):
    code = main(["sweep", "model-5lb", "--vary", "wing.span_in=6:8:3", "--vary",
                 "wing.tip_mass_lbm=0.1:0.2:2", "--workers", "1", "--stability", "none",
                 "--out", str(tmp_path)])
    out, _ = capsys.readouterr()
    assert code == 0
    header = next(ln for ln in out.splitlines() if "sink ft/s" in ln)
    assert header.split() == ["wing.span_in", "wing.tip_mass_lbm", "sink", "ft/s", "spin", "Hz",
                              "cone", "deg", "status"]
    rows = _table(out)
    assert len(rows) == 6
    for row, pt in zip(rows, two_keys.points):
        r = pt.result
        assert [float(x) for x in row[:2]] == [two_keys.value(pt.index, k) for k in two_keys.keys]
        assert float(row[2]) == pytest.approx(units.m_s_to_ft_s(r.sink_rate), rel=1e-3)
        assert float(row[3]) == pytest.approx(units.rad_s_to_hz(r.spin_rate), rel=1e-3)
        assert float(row[4]) == pytest.approx(units.rad_to_deg(r.cone_angle), rel=1e-3)
        assert row[5] == r.status.value


def test_a_long_sweep_shows_its_first_and_last_rows_and_counts_the_rest(capsys, tmp_path):
    n, ends = sweep_write.TABLE_ROWS + 25, sweep_write.TABLE_ENDS
    code = main(["sweep", "model-5lb", "--vary", f"wing.span_in=5:10:{n}", "--workers", "1",
                 "--stability", "none", "--out", str(tmp_path), "--stem", "long"])
    out, _ = capsys.readouterr()
    assert code == 0
    rows = _table(out)
    assert len(rows) == 2 * ends + 1
    assert rows[ends][:3] == ["...", str(n - 2 * ends), "more"]
    shown = rows[:ends] + rows[ends + 1:]
    result = sweep("model-5lb", [], [("wing.span_in", 5.0, 10.0, n)], workers=1,
                   stability="none", progress=False)
    first_last = result.points[:ends] + result.points[-ends:]
    assert [float(r[0]) for r in shown] == pytest.approx(  # printed to 6 digits
        [result.value(pt.index, "wing.span_in") for pt in first_last], rel=1e-5)
    assert [r[4] for r in shown] == [pt.result.status.value for pt in first_last]
