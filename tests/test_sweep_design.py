"""Sweeps, design mode and the paper's figures.

- a sweep's points are the steady solves at the same parameters (replayed with the same warm
  starts: identical; against cold individual solves: 1e-8 relative where both found the same
  state);
- 1 and 2 local workers, and a Dask LocalCluster on loopback, give identical tables;
- a point that does not converge is kept and marked; a jump to another branch is flagged and
  never joined; the stability is marked;
- `samara figures` writes the nine figures and the index, and the checked-in copies are current;
- `samara design` recovers a wing from the descent it gives, both ways; unreachable targets get the
  lift-capacity bound or the nearest descent; a fixed variable stays fixed.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from samara_mj import cli
from samara_mj.core import units
from samara_mj.core.config import config_value
from samara_mj.core.status import Status
from samara_mj.steady import steady_state
from samara_mj.steady.solve import TOLERANCE
from samara_mj.studies.design import design, design_by_matrix, lift_capacity
from samara_mj.studies.design.common import Targets, base_params
from samara_mj.studies.figures import FIGURES
from samara_mj.studies.sweep import (CSV_COLUMNS, read_csv, rows, sweep, without_timing,
                                     write_all)
from samara_mj.studies.sweep import run as run_mod
from samara_mj.studies.sweep.plan import chunks, plan

from .conftest import answer, params

REPO = Path(__file__).resolve().parents[1]


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


# --- sweeps -----------------------------------------------------------------------------------
SPAN_SWEEP = ("model-5lb", [], [("wing.span_in", 6.0, 9.0, 7)])


@pytest.fixture(scope="module")
def span_sweep():
    return sweep(*SPAN_SWEEP, workers=1, progress=False, stability="none")


def test_sweep_replays_as_individual_warm_started_solves(span_sweep):
    """Each point is exactly steady_state at its parameters, started from the point it names."""
    res = span_sweep
    replayed: dict[int, object] = {}
    pl = plan(*SPAN_SWEEP, stability="none")
    for pt in res.points:
        start = replayed[pt.warm_from] if pt.warm_from is not None else None
        r = steady_state(pl.params[pt.index], start=start, with_stability=False)
        replayed[pt.index] = r
        assert r.converged == pt.result.converged
        if r.converged:
            np.testing.assert_array_equal(r.q, pt.result.q)  # bit for bit: same solver, same start


def test_sweep_points_equal_cold_individual_solves(span_sweep):
    """Against cold solves (what `samara steady` does): the same root to 1e-8 relative."""
    res = span_sweep
    compared = 0
    for pt in res.points:
        span = res.value(pt.index, "wing.span_in")
        cold = answer("model-5lb", f"wing.span_in={span!r}")
        if not (pt.result.converged and cold.converged):
            continue
        compared += 1
        for attr in ("sink_rate", "spin_rate", "cone_angle"):
            assert rel(getattr(pt.result, attr), getattr(cold, attr)) <= 1e-8, (span, attr)
    assert compared >= len(res.points) - 1


def test_sweep_points_are_params_updates_of_the_base():
    pl = plan("model-5lb", ["wing.tip_mass_lbm=0.12"], [("wing.span_in", 6.0, 9.0, 4)])
    for i, p in enumerate(pl.params):
        assert config_value(p, "wing.span_in") == pytest.approx(6.0 + i, rel=1e-15)
        assert config_value(p, "wing.tip_mass_lbm") == pytest.approx(0.12, rel=1e-15)


@pytest.mark.slow
def test_one_and_two_workers_give_identical_tables():
    vary = [("wing.tip_mass_lbm", 0.08, 0.14, 3), ("wing.span_in", 6.0, 9.0, 4)]
    a = sweep("model-5lb", [], vary, workers=1, progress=False, chunk_points=4)
    b = sweep("model-5lb", [], vary, workers=2, progress=False, chunk_points=4)
    assert b.backend == "processes" and b.workers == 2
    assert without_timing(rows(a)) == without_timing(rows(b))


def test_chunks_do_not_depend_on_workers_and_cover_the_grid():
    c = chunks((3, 5), 7)
    flat = sorted(i for chain in c for i, _ in chain)
    assert flat == list(range(15))
    for chain in c:
        assert chain[0][1] == ()  # each chunk starts cold
        seen = set()
        for i, nb in chain:
            assert all(n in seen for n in nb)  # neighbours solved earlier in the same chain
            seen.add(i)


def test_failed_point_is_marked_not_dropped(monkeypatch, tmp_path):
    real = run_mod.steady_state

    def flaky(p, **kw):
        if abs(p.span - units.in_to_m(7.5)) < 1e-9:
            raise RuntimeError("solver blew up")
        return real(p, **kw)

    monkeypatch.setattr(run_mod, "steady_state", flaky)
    res = sweep(*SPAN_SWEEP, workers=1, progress=False, stability="none")
    bad = [pt for pt in res.points if not pt.result.converged]
    assert len(bad) == 1 and bad[0].result.status is Status.ERROR
    assert "solver blew up" in bad[0].result.message
    files = write_all(res, tmp_path, "s")
    cols, table = read_csv(files["csv"])
    assert cols[:1] == ["wing.span_in"] and tuple(cols[1:]) == CSV_COLUMNS
    row = [r for r in table if r["converged"] == "false"]
    assert len(row) == 1 and row[0]["sink_rate_ft_s"] == "" and row[0]["status"] == "error"
    data = json.loads(files["json"].read_text())
    assert data["n_failed"] == 1 and files["png"].stat().st_size > 1000


def test_a_jump_to_another_branch_is_flagged_and_its_stability_computed():
    # design-a with the paper's tip weight, given 3 m2 c^2 / 12 (0.225 lbm in^2: it reaches
    # 0.38 in beyond each end of the 3 in chord; within it, at most 0.0977): the stalled branch
    # ends near 12.7 in, where the continuation fails and the cold search lands on the low-alpha
    # branch (spin 27 -> 39 Hz)
    res = sweep("design-a", ["wing.tip_mass_lbm=0.1", "wing.tip_cg_pct_chord=12.4",
                             "model.tip_rod_inertia_lb_in2=0.225", "model.tip_weight_reach_in=0.38"],
                [("wing.span_in", 11.5, 13.5, 5)], workers=1, progress=False,
                stability="changes")
    jumps = [pt for pt in res.points if pt.jump]
    assert len(jumps) == 1
    j = jumps[0]
    assert j.result.stability is not None
    before = res.points[j.neighbour].result
    assert before.stability is not None  # the other side of the jump too
    assert rel(j.result.spin_rate, before.spin_rate) > 0.2
    from samara_mj.studies.sweep.plot import _broken

    broken = _broken(res, 1)
    assert broken[0].sum() == 1  # the plot breaks the curve there, and only there


def test_physically_failing_points_are_marked():
    res = sweep("model-5lb", [], [("wing.tip_mass_lbm", 0.001, 0.1065, 2)], workers=1,
                progress=False, stability="none")
    assert not res.points[0].result.converged and res.points[1].result.converged


def test_sweep_command(tmp_path, capsys):
    code, out, err = run(capsys, "sweep", "model-5lb", "--vary", "wing.span_in=6:8:3",
                         "--out", str(tmp_path / "made" / "here"), "--json", "--stem", "spans")
    assert code == 0, err
    d = json.loads(out)
    assert d["n_points"] == 3 and d["stability"] == "all"
    for f in d["files"].values():
        assert Path(f).exists() and Path(f).parent == tmp_path / "made" / "here"
    assert all(pt["stable"] is not None for pt in d["points"])


def test_a_config_name_cannot_choose_where_a_sweep_writes(tmp_path, capsys):
    code, out, err = run(capsys, "sweep", "model-5lb", "--set", "name=../../escaped", "--vary",
                         "wing.span_in=7:7.5:2", "--out", str(tmp_path / "out"), "--json")
    assert code == 0, err
    files = json.loads(out)["files"]
    assert all(Path(f).parent == tmp_path / "out" for f in files.values())
    code, out, err = run(capsys, "sweep", "model-5lb", "--vary", "wing.span_in=7:7.5:2",
                         "--out", str(tmp_path), "--stem", "../x")
    assert code == 2 and "--stem" in err


@pytest.mark.slow
def test_dask_local_cluster_matches_local_run():
    distributed = pytest.importorskip("dask.distributed")
    vary = [("wing.span_in", 6.0, 9.0, 4)]
    local = sweep("model-5lb", [], vary, workers=1, progress=False, chunk_points=2,
                  stability="none")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = sweep("model-5lb", [], vary, dask_address=client, progress=False,
                       chunk_points=2, stability="none")
    assert remote.backend == "dask"
    assert without_timing(rows(local)) == without_timing(rows(remote))


# --- figures ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_checked_in_figures_are_what_samara_figures_makes_now(tmp_path, capsys):
    code, out, err = run(capsys, "figures", "--out", str(tmp_path), "--json")
    assert code == 0, err
    written = json.loads(out)["files"]
    assert len([f for f in written if f.endswith(".png")]) == len(FIGURES) == 9
    committed = REPO / "docs" / "figures"
    for spec in FIGURES:
        # the CSV, comment lines, header, text and counts exactly, the numbers to round-off
        now_csv = (tmp_path / f"{spec.stem}.csv").read_text().splitlines()
        then_csv = (committed / f"{spec.stem}.csv").read_text().splitlines()
        assert len(now_csv) == len(then_csv), f"{spec.stem}.csv is stale"
        table = [line for line in then_csv if not line.startswith("#")]
        header = next(csv.reader(table[:1]))
        for a, b in zip(now_csv, then_csv):
            if a.startswith("#") or b.startswith("#") or a == table[0]:
                assert a == b, f"{spec.stem}.csv is stale"
                continue
            for key, x, y in zip(header, *csv.reader([a, b]), strict=True):
                _same_to_roundoff(_cell(x), _cell(y), f"{spec.stem}.csv {key}", key)
        now = json.loads((tmp_path / f"{spec.stem}.json").read_text())
        then = json.loads((committed / f"{spec.stem}.json").read_text())
        _same_to_roundoff(without_timing(now["points"]), without_timing(then["points"]),
                          spec.stem)
    assert (tmp_path / "index.html").read_text() == (committed / "index.html").read_text()


#: The figures are the same bit for bit on one machine; on another CPU, with the same library
#: versions, the compiled kernels, libm and BLAS round differently. Measured between the machine
#: that wrote the checked-in copies and an AMD EPYC one: the steady states agree to 3e-11
#: relative, and the stability's return-map multipliers to 3e-5 (a finite difference over 19
#: revolutions of RK4 lifts round-off to there). Every text, count, flag and label must be the
#: same; the numbers to ~30x those differences.
STATE_RTOL, STATE_ATOL = 1e-9, 1e-9  # relative; absolute floor, paper units
MULTIPLIER_ATOL = 1e-3  # |mu| and arg mu (rad) of a return-map multiplier
#: stability numbers that follow from a multiplier and the revolution period (compared there);
#: near neutral, a decay time swings far on a small change of |mu|
DERIVED = {"rate_1_s", "decay_time_s", "growth_time_s", "frequency_hz", "period_s"}
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?")


def _cell(text: str):
    """A CSV cell as the JSON holds it: a number where it reads as one, else the text."""
    try:
        return float(text) if text not in ("true", "false", "") else text
    except ValueError:
        return text


def _same_to_roundoff(now, then, where: str, key: str = "") -> None:
    """now == then with the tolerances above, recursively over dicts and lists."""
    if isinstance(then, dict):
        assert isinstance(now, dict) and set(now) == set(then), f"{where}: keys differ"
        for k in then:
            _same_to_roundoff(now[k], then[k], f"{where}/{k}", k)
    elif isinstance(then, list):
        assert isinstance(now, list) and len(now) == len(then), f"{where}: lengths differ"
        for i, (a, b) in enumerate(zip(now, then)):
            _same_to_roundoff(a, b, f"{where}[{i}]", key)
    elif isinstance(then, float) and isinstance(now, float):
        if key in DERIVED:
            return
        if key == "residual_norm":  # the Newton's last residual, at its tolerance: noise
            assert (now <= TOLERANCE) == (then <= TOLERANCE), where
        elif "multiplier" in key:
            d = abs(now - then)
            if key.endswith("arg_rad"):
                d = min(d, 2.0 * math.pi - d)
            assert d <= MULTIPLIER_ATOL, f"{where}: {now!r} != {then!r}"
        else:
            assert now == pytest.approx(then, rel=STATE_RTOL, abs=STATE_ATOL), where
    elif isinstance(then, str) and key == "message" and "/stability" in where:
        # the stability's message quotes its decay and growth times (DERIVED)
        assert NUMBER.sub("#", now) == NUMBER.sub("#", then), f"{where}: {now!r} != {then!r}"
    else:
        assert now == then and type(now) is type(then), f"{where}: {now!r} != {then!r}"


# --- design -----------------------------------------------------------------------------------

def _targets_of(name, *overrides):
    r = answer(name, *overrides)
    assert r.converged
    return (units.m_s_to_ft_s(r.sink_rate), units.rad_s_to_hz(r.spin_rate),
            units.rad_to_deg(r.cone_angle))


@pytest.mark.slow
def test_design_recovers_a_wing_from_its_descent_both_ways():
    # the descent of model-5lb with a wing of 8.5 in, 0.12 lbm, 28 %: the design finds a wing
    # whose cold solve (the stable state a release reaches) meets it (0.5 %, 0.2 deg)
    sink, spin, cone = _targets_of("model-5lb", "wing.span_in=8.5", "wing.tip_mass_lbm=0.12",
                                   "wing.tip_cg_pct_chord=28")
    direct = design("model-5lb", sink_ft_s=sink, spin_hz=spin, cone_deg=cone)
    assert direct.converged, direct.message
    matrix = design_by_matrix("model-5lb", sink_ft_s=sink, spin_hz=spin, cone_deg=cone, workers=1)
    assert matrix.converged, matrix.message
    for r in (direct, matrix):
        a = r.achieved
        assert rel(units.m_s_to_ft_s(a.sink_rate), sink) <= 0.005
        assert rel(units.rad_s_to_hz(a.spin_rate), spin) <= 0.005
        assert abs(units.rad_to_deg(a.cone_angle) - cone) <= 0.2
        assert a.stable
    for k in ("wing.span_in", "wing.tip_mass_lbm", "wing.tip_cg_pct_chord"):
        assert rel(direct.wing[k], matrix.wing[k]) < 0.02


def test_targets_beyond_the_lift_capacity_are_refused_with_the_bound(capsys):
    code, out, err = run(capsys, "design", "model-17lb", "--sink", "5", "--spin", "1",
                         "--cone", "20", "--json")
    assert code == 1, err
    d = json.loads(out)
    assert d["converged"] is False and d["status"] == "unreachable"
    assert "lift capacity" in d["message"] and "lbf" in d["message"]
    assert d["span_in"] is None and d["sink_rate_ft_s"] is None


def test_lift_capacity_bounds_what_a_steady_state_carries():
    # a real steady state carries its weight: below the bound at its own sink and spin
    p = params("model-5lb")
    s = answer("model-5lb")
    most, wing, body = lift_capacity(p, Targets(s.sink_rate, s.spin_rate, s.cone_angle), p.span)
    assert p.weight < most and wing > body > 0


@pytest.mark.slow
def test_a_fixed_span_stays_fixed_and_the_others_are_solved_for(capsys):
    sink, spin, cone = _targets_of("model-5lb", "wing.span_in=8", "wing.tip_mass_lbm=0.12",
                                   "wing.tip_cg_pct_chord=28")
    code, out, err = run(capsys, "design", "model-5lb", "--sink", f"{sink!r}", "--spin",
                         f"{spin!r}", "--cone", f"{cone!r}", "--fix", "span_in=8", "--json")
    d = json.loads(out)
    assert d["fixed"] == {"span_in": 8.0}
    wing = d if d["converged"] else d["nearest"]
    assert wing["span_in"] == 8.0
    if not d["converged"]:  # two free variables for three targets: the nearest, and by how much
        assert d["status"] == "unreachable" and "%" in d["message"]


def test_design_bad_input(capsys):
    for argv, needle in ((["--sink", "-5", "--spin", "25", "--cone", "30"], "--sink"),
                         (["--sink", "100", "--spin", "25", "--cone", "95"], "--cone"),
                         (["--sink", "100", "--spin", "25", "--cone", "30", "--fix", "spam=3"],
                          "--fix"),
                         (["--sink", "100", "--spin", "25", "--cone", "30", "--bound",
                           "span_in=9:5"], "--bound")):
        code, out, err = run(capsys, "design", "design-a", *argv)
        assert code == 2 and needle in err and err.count("\n") == 1, (argv, err)


def test_base_params_fills_a_placeholder_wing():
    p = base_params("design-b")
    assert config_value(p, "wing.chord_in") == pytest.approx(3.6, rel=1e-15)


def test_a_region_without_lunar_rotation_is_searched_every_fourth_point():
    """Past the last tip c.g. with a lunar rotation, the cold search runs at the first failing
    point and then at every fourth; the points between say so. Every point the sweep fails is a
    point a full cold solve fails too (nothing is lost by the skips)."""
    from samara_mj.studies.sweep import sweep as run_sweep
    from samara_mj.studies.sweep.run import SKIP_COLD

    r = run_sweep("model-1.5lb", ["wing.span_in=7.1"], [("wing.tip_cg_pct_chord", 38.0, 46.0, 9)],
                  workers=1, progress=False, stability="none")
    failed = [pt for pt in r.points if not pt.result.converged]
    assert len(failed) >= SKIP_COLD + 1, [pt.result.message for pt in r.points]
    skipped = [pt for pt in failed if "not run again" in pt.result.message]
    assert 0 < len(skipped) < len(failed)
    for pt in failed:
        cg = r.value(pt.index, "wing.tip_cg_pct_chord")
        alone = answer("model-1.5lb", "wing.span_in=7.1", f"wing.tip_cg_pct_chord={cg!r}")
        assert not alone.converged, cg


def test_unstable_points_do_not_stop_the_search_for_stable_ones():
    """With the stability computed, points where only unstable states exist (1.5 lb, 7.1 in:
    37 and 38 % chord) are not a region without lunar rotation: the stable states beyond them
    (39 and 40 %) are found as by a full search at every point. (A sweep keeps an unstable
    state it continues onto, marked unstable, as at 36 %; a cold solve answers only stable.)"""
    vary = [("wing.tip_cg_pct_chord", 35.0, 42.0, 8)]
    r = sweep("model-1.5lb", ["wing.span_in=7.1"], vary, workers=1, progress=False,
              stability="all")
    found = {round(r.value(pt.index, "wing.tip_cg_pct_chord"), 6) for pt in r.points
             if pt.result.converged}
    for pt in r.points:  # a stable state that a cold solve finds alone, the sweep finds too
        cg = r.value(pt.index, "wing.tip_cg_pct_chord")
        alone = answer("model-1.5lb", "wing.span_in=7.1", f"wing.tip_cg_pct_chord={cg!r}")
        if alone.converged:
            assert pt.result.converged, (cg, pt.result.message)
            assert pt.result.spin_rate == pytest.approx(alone.spin_rate, rel=1e-6), cg
    assert {39.0, 40.0} <= found and 37.0 not in found  # paper-method states, this model


def test_skipped_points_are_continued_back_from_a_branch_that_comes_back(monkeypatch):
    """A region where the cold search finds nothing (23 % chord here, made barren by a stand-in
    solver that also fails every forward continuation at 24-26 %) is skipped for SKIP_COLD
    points; where the search runs again and finds the branch (27 %), the skipped points are
    continued backwards from it and get the states a solve from that side gives."""
    real = run_mod.steady_state

    def stand_in(params, *, start=None, cold=True, **kw):
        cg = round(params.tip_cg_fraction * 100, 6)
        backwards = start is not None and start.params.tip_cg_fraction > params.tip_cg_fraction
        if cg == 23.0 or (24.0 <= cg <= 26.0 and not backwards):
            fail = run_mod._crash(params, "paper", "stand-in: nothing here")
            return dataclasses.replace(fail, status=Status.NO_START)
        return real(params, start=start, cold=cold, **kw)

    monkeypatch.setattr(run_mod, "steady_state", stand_in)
    assert run_mod.SKIP_COLD == 3  # 24, 25, 26 skip the search; 27 searches again
    r = sweep("model-1.5lb", ["wing.span_in=7.1"], [("wing.tip_cg_pct_chord", 20.0, 28.0, 9)],
              workers=1, progress=False, stability="none")
    by_cg = {round(r.value(pt.index, "wing.tip_cg_pct_chord"), 6): pt for pt in r.points}
    assert [cg for cg, pt in by_cg.items() if not pt.result.converged] == [23.0]
    for cg in (24.0, 25.0, 26.0):
        pt = by_cg[cg]
        assert pt.warm_from == by_cg[cg + 1].index  # continued from the point after it
        alone = real(params("model-1.5lb", "wing.span_in=7.1", f"wing.tip_cg_pct_chord={cg!r}"))
        assert alone.converged
        # the same steady state to the Newton tolerance (residual ~1e-10 of the unknowns)
        assert pt.result.spin_rate == pytest.approx(alone.spin_rate, rel=1e-6)
        assert pt.result.sink_rate == pytest.approx(alone.sink_rate, rel=1e-6)
