"""Sweeps, design mode and the paper's figures (issue 5).

- a sweep's points are the steady solves at the same parameters (replayed with the same warm
  starts: identical; against cold individual solves, `samara steady` included: 1e-8 relative
  wherever both found the same branch);
- 1 and 2 local workers, and a Dask LocalCluster on loopback, give identical tables;
- a point that does not converge is kept and marked, in the table, the CSV, the JSON and the plot;
- `samara figures` writes the nine figures and the index; the 1.5 lb cone falls as the c.g.
  moves aft;
- `samara design` of design-a and design-b converges, and the wing, run through `samara steady`,
  meets the targets (0.5 %, 0.2 deg); the matrix designs agree with the direct ones within 2 %;
- unreachable targets (5 ft/s for the 17 lb model) give exit 1 and the nearest achievable descent.
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from samara_mj import cli
from samara_mj.config import load_params
from samara_mj.steady import commands, steady_state
from samara_mj.steady import sweep as sweep_mod
from samara_mj.steady.design import design_by_matrix
from samara_mj.steady.figures import FIGURES
from samara_mj.steady.sweep import CSV_COLUMNS, read_csv, sweep, write_all

TARGETS = {"sink_rate_ft_s": 100.0, "spin_rate_hz": 25.0, "cone_angle_deg": 30.0}
DESIGN_KEYS = ("converged", "span_in", "tip_mass_lbm", "tip_cg_pct_chord", "sink_rate_ft_s",
               "spin_rate_hz", "cone_angle_deg")
COMPARED = ("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg")


def _has_command(name: str) -> bool:
    import argparse

    parser = cli.build_parser()
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return any(name in a.choices for a in subs)


@pytest.fixture(scope="module", autouse=True)
def registered():
    """The three commands registered in the CLI for this module, unless samara_mj.cli already
    registers them (however it does: a second registration would clash)."""
    added = not _has_command("sweep")
    if added:
        cli._EXTRA_COMMANDS.append(commands.add_parsers)
    yield
    if added:
        cli._EXTRA_COMMANDS.remove(commands.add_parsers)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def steady_json(capsys, name: str, overrides) -> dict:
    argv = ["steady", name, "--json"]
    for o in overrides:
        argv += ["--set", o]
    code, out, _ = run(capsys, *argv)
    d = json.loads(out)
    assert (code == 0) == d["converged"]
    return d


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


# --- sweeps -----------------------------------------------------------------------------------
SPAN_SWEEP = ("model-5lb", [], [("wing.span_in", 6.0, 9.0, 7)])


@pytest.fixture(scope="module")
def span_sweep():
    return sweep(*SPAN_SWEEP, workers=1, progress=False)


def _point_params(res, i, source="model-5lb", overrides=()):
    items = [f"{k}={sweep_mod._value_text(res.points[i][k])}" for k in res.keys]
    return load_params(source, list(overrides) + items)


def test_sweep_replays_as_individual_warm_started_solves(span_sweep):
    """Each point is exactly steady_state at its parameters, started from the point it names."""
    res = span_sweep
    replayed: dict[int, object] = {}
    for pt in res.points:
        i, frm = pt["index"], pt["warm_from"]
        start = replayed[frm] if frm is not None else None
        r = steady_state(_point_params(res, i), start=start)
        replayed[i] = r
        assert r.converged == pt["converged"]
        if r.converged:
            np.testing.assert_array_equal(r.q, res.q[i])  # bit for bit: same solver, same start


def test_sweep_points_equal_cold_individual_solves(span_sweep, capsys):
    """Against cold solves (what `samara steady` does): the same root to 1e-8 relative wherever
    both are on the same branch of solutions (continuation may follow the other one)."""
    res = span_sweep
    same_branch = 0
    for i, pt in enumerate(res.points):
        cold = steady_state(_point_params(res, i))
        if not (pt["converged"] and cold.converged):
            continue
        from samara_mj.report import steady_dict

        d = steady_dict(cold)
        if d["branch"] != pt["branch"]:
            continue
        same_branch += 1
        for k in COMPARED:
            assert rel(pt[k], d[k]) <= 1e-8, (pt["wing.span_in"], k, pt[k], d[k], pt["branch"])
    assert same_branch >= len(res.points) // 2, "too few points to compare"
    # and through the command line, for two of them
    for i in (0, len(res.points) - 1):
        pt = res.points[i]
        d = steady_json(capsys, "model-5lb", [f"wing.span_in={pt['wing.span_in']!r}"])
        if d["converged"] and pt["converged"] and d["branch"] == pt["branch"]:
            for k in COMPARED:
                assert rel(pt[k], d[k]) <= 1e-8


def test_one_and_two_workers_give_identical_tables():
    vary = [("wing.span_in", 6.0, 8.0, 3), ("wing.tip_cg_pct_chord", 22.0, 28.0, 4)]
    one = sweep("model-5lb", [], vary, workers=1, chunk_points=4, progress=False)
    two = sweep("model-5lb", [], vary, workers=2, chunk_points=4, progress=False)
    assert one.backend == "serial" and two.backend == "processes" and two.workers == 2
    assert one.shape == two.shape == (3, 4)
    assert one.without_timing() == two.without_timing()
    np.testing.assert_array_equal(one.q, two.q)
    assert [pt["index"] for pt in one.points] == list(range(12))
    # each chunk (of 4: one row) starts cold; rows are chains
    assert [pt["warm_from"] for pt in one.points[:4]] == [None, 0, 1, 2]


def test_chunks_do_not_depend_on_workers_and_cover_the_grid():
    for shape, size, anchor in (((7,), 3, None), ((3, 4), 100, 1), ((250,), 100, 120),
                                ((2, 5), 3, 2), ((40, 25), 100, None)):
        chunks = sweep_mod._chunks(shape, size, anchor)
        flat = [i for ch in chunks for i, _ in ch]
        assert sorted(flat) == list(range(int(np.prod(shape))))
        for ch in chunks:
            assert ch[0][1] == ()  # a chunk starts cold
            seen = set()
            for i, nbs in ch:
                assert all(n in seen for n in nbs)  # neighbours solved before, in the chunk
                seen.add(i)


def test_failed_point_is_marked_not_dropped(monkeypatch, tmp_path, capsys):
    """Force one point to fail: it stays in the table, the CSV, the JSON and the plot, without
    numbers; the next point starts from the last converged one."""
    import samara_mj.steady as steady_pkg

    real = steady_pkg.steady_state
    bad_span = load_params("model-5lb", ["wing.span_in=7"]).span

    def flaky(params, **kw):
        r = real(params, **kw)
        if math.isclose(params.span, bad_span, rel_tol=1e-12):
            return dataclasses.replace(r, converged=False, status="forced", message="forced")
        return r

    monkeypatch.setattr(steady_pkg, "steady_state", flaky)
    res = sweep("model-5lb", [], [("wing.span_in", 6.0, 8.0, 5)], workers=1, progress=True)
    assert "points" in capsys.readouterr().err  # the progress bar, forced on
    assert res.n_points == 5 and res.n_failed == 1
    bad = res.points[2]
    assert bad["wing.span_in"] == 7.0 and not bad["converged"] and bad["status"] == "forced"
    assert all(bad[k] is None for k in COMPARED)
    assert np.all(np.isnan(res.q[2]))
    assert res.points[3]["converged"] and res.points[3]["warm_from"] == 1
    files = write_all(res, tmp_path, "forced")
    cols, rows = read_csv(files["csv"])
    assert cols == ["wing.span_in", *CSV_COLUMNS] and len(rows) == 5
    assert rows[2]["converged"] == "false" and rows[2]["sink_rate_ft_s"] == ""
    assert rows[2]["status"] == "forced"
    assert all(rows[i]["converged"] == "true" for i in (0, 1, 3, 4))
    data = json.loads(files["json"].read_text())
    assert data["n_failed"] == 1 and data["points"][2]["sink_rate_ft_s"] is None
    assert files["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*tmp"))  # written atomically, nothing left behind


def test_physically_failing_points_are_marked():
    """Far aft c.g. on the 1.5 lb model: the stalled branch ends (no lunar rotation found)."""
    res = sweep("model-1.5lb", [], [("wing.tip_cg_pct_chord", 30.0, 45.0, 6)], workers=1,
                progress=False)
    assert res.n_points == 6
    assert res.n_failed >= 1
    for pt in res.points:
        assert pt["converged"] == (pt["sink_rate_ft_s"] is not None)


def test_sweep_command(tmp_path, capsys):
    code, out, err = run(capsys, "sweep", "model-5lb", "--vary", "wing.span_in=6:8:3", "--out",
                         str(tmp_path), "--json", "--workers", "1")
    assert code == 0, err
    d = json.loads(out)
    assert d["converged"] and d["n_points"] == 3 and d["keys"] == ["wing.span_in"]
    assert [pt["wing.span_in"] for pt in d["points"]] == [6.0, 7.0, 8.0]
    for kind in ("csv", "json", "png"):
        assert Path(d["files"][kind]).exists()
    for bad, text in ((["--vary", "wing.span_in=6:8"], "KEY=START:STOP:N"),
                      (["--vary", "wing.span_in=6:8:x"], "N must be an integer"),
                      (["--vary", "wing.spam_in=6:8:3"], "wing.spam_in"),
                      (["--vary", "wing.tip_cg_pct_chord=90:110:3"], "wing.tip_cg_pct_chord"),
                      (["--vary", "wing.span_in=6:8:3", "--workers", "0"], "--workers")):
        code, out, err = run(capsys, "sweep", "model-5lb", *bad, "--out", str(tmp_path))
        assert code == 2 and text in err and len(err.strip().splitlines()) == 1, (bad, err)


def test_dask_local_cluster_matches_local_run():
    distributed = pytest.importorskip("distributed")
    vary = [("wing.span_in", 6.0, 8.0, 3), ("wing.tip_cg_pct_chord", 22.0, 28.0, 3)]
    local = sweep("model-5lb", [], vary, workers=1, chunk_points=3, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        remote = sweep("model-5lb", [], vary, dask_address=cluster.scheduler_address,
                       chunk_points=3, progress=False)
    assert remote.backend == "dask"
    assert remote.without_timing() == local.without_timing()
    np.testing.assert_array_equal(remote.q, local.q)


# --- figures ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_figures_writes_nine_figures_and_index(tmp_path, capsys):
    code, out, err = run(capsys, "figures", "--out", str(tmp_path), "--json")
    assert code == 0, err
    files = [Path(p) for p in json.loads(out)["files"]]
    assert len(files) == 19
    for spec in FIGURES:
        csv_path, png = tmp_path / f"{spec.stem}.csv", tmp_path / f"{spec.stem}.png"
        assert csv_path in files and png in files
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        head = csv_path.read_text().splitlines()[0]
        assert head.startswith(f"# Fig. {spec.number} ") and "range ours" in head
        cols, rows = read_csv(csv_path)
        assert cols == [spec.key, *CSV_COLUMNS]
        assert len(rows) == spec.n
        assert float(rows[0][spec.key]) == spec.start and float(rows[-1][spec.key]) == spec.stop
        assert sum(r["converged"] == "true" for r in rows) >= spec.n // 2, spec.stem
        for r in rows:
            assert (r["converged"] == "true") == (r["sink_rate_ft_s"] != "")
    index = (tmp_path / "index.html").read_text()
    for spec in FIGURES:
        assert f"{spec.stem}.png" in index and f"{spec.stem}.csv" in index
    # the 1.5 lb model (Figs. 6 and 7): the cone angle falls as the tip-mass c.g. moves aft
    for stem in ("fig06", "fig07"):
        _, rows = read_csv(tmp_path / f"{stem}.csv")
        ok = [(float(r["wing.tip_cg_pct_chord"]), float(r["cone_angle_deg"])) for r in rows
              if r["converged"] == "true"]
        cg, cone = np.array(ok).T
        assert cone[-1] < cone[0], (stem, ok)
        assert np.polyfit(cg, cone, 1)[0] < 0.0, (stem, ok)


# --- design -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def designs():
    """`samara design NAME --sink 100 --spin 25 --cone 30 --json` of design-a and design-b."""
    out = {}
    for name in ("design-a", "design-b"):
        code = None
        import contextlib
        import io

        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = cli.main(["design", name, "--sink", "100", "--spin", "25", "--cone", "30",
                             "--json"])
        out[name] = (code, json.loads(buf.getvalue()))
    return out


@pytest.mark.parametrize("name", ["design-a", "design-b"])
def test_design_converges_and_steady_meets_the_targets(designs, name, capsys):
    code, d = designs[name]
    assert code == 0, d["message"]
    assert all(k in d for k in DESIGN_KEYS)
    assert d["converged"] and d["status"] == "converged"
    wing = [f"wing.span_in={d['span_in']!r}", f"wing.tip_mass_lbm={d['tip_mass_lbm']!r}",
            f"wing.tip_cg_pct_chord={d['tip_cg_pct_chord']!r}"]
    s = steady_json(capsys, name, wing)  # the wing through `samara steady` (a cold solve)
    assert s["converged"], s["message"]
    assert rel(s["sink_rate_ft_s"], 100.0) <= 0.005
    assert rel(s["spin_rate_hz"], 25.0) <= 0.005
    assert abs(s["cone_angle_deg"] - 30.0) <= 0.2
    for k in COMPARED:  # the design reports what the wing achieves
        assert rel(d[k], s[k]) <= 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("name", ["design-a", "design-b"])
def test_matrix_design_agrees_with_direct_design(designs, name):
    _, direct = designs[name]
    m = design_by_matrix(name, [], sink_ft_s=100.0, spin_hz=25.0, cone_deg=30.0)
    assert m.converged, m.message
    assert m.approach == "matrix"
    assert rel(m.span_in, direct["span_in"]) <= 0.02
    assert rel(m.tip_mass_lbm, direct["tip_mass_lbm"]) <= 0.02
    assert rel(m.tip_cg_pct_chord, direct["tip_cg_pct_chord"]) <= 0.02


def test_unreachable_target_gives_nearest_descent(capsys):
    code, out, err = run(capsys, "design", "model-17lb", "--sink", "5", "--spin", "25",
                         "--cone", "30", "--json")
    assert code == 1, err
    d = json.loads(out)
    assert d["converged"] is False and d["status"] == "unreachable"
    # the nearest achievable descent: a real steady state, far above the 5 ft/s asked for
    assert d["sink_rate_ft_s"] is not None and d["sink_rate_ft_s"] > 10.0
    assert d["spin_rate_hz"] is not None and d["cone_angle_deg"] is not None
    assert d["span_in"] is not None and "nearest achievable descent" in d["message"]
    assert d["active_bounds"] or "no bound active" in d["message"]
    assert d["miss"][0] > 1.0  # the sink miss, scaled by the target


def test_design_bad_input(capsys):
    for argv, text in ((["--sink", "-5", "--spin", "25", "--cone", "30"], "sink"),
                       (["--sink", "100", "--spin", "x", "--cone", "30"], "--spin"),
                       (["--sink", "100", "--spin", "25", "--cone", "95"], "cone"),
                       (["--sink", "100", "--spin", "25"], "--cone")):
        code, out, err = run(capsys, "design", "design-a", *argv)
        assert code == 2 and text in err and len(err.strip().splitlines()) == 1, (argv, err)


@pytest.mark.slow
def test_checked_in_figures_are_what_samara_figures_makes_now(tmp_path, capsys):
    # docs/figures is generated by `samara figures --out docs/figures`; regenerate and compare
    repo = Path(__file__).resolve().parent.parent / "docs" / "figures"
    code, _, err = run(capsys, "figures", "--out", str(tmp_path), "--json")
    assert code == 0, err
    for spec in FIGURES:
        cols_new, rows_new = read_csv(tmp_path / f"{spec.stem}.csv")
        cols_old, rows_old = read_csv(repo / f"{spec.stem}.csv")
        assert cols_new == cols_old and len(rows_new) == len(rows_old), spec.stem
        for a, b in zip(rows_new, rows_old):
            assert a["converged"] == b["converged"] and a["branch"] == b["branch"], spec.stem
            for c in ("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg"):
                if a[c] or b[c]:
                    # a deterministic solver: equal to the solver tolerance across machines
                    assert float(a[c]) == pytest.approx(float(b[c]), rel=1e-8), (spec.stem, c)
    assert (repo / "index.html").exists()
