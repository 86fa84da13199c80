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
from samara_mj.steady.result import TOLERANCE
from samara_mj.studies.design import design, design_by_matrix, lift_capacity, torque_free_lift
from samara_mj.studies.design.common import Targets, base_params
from samara_mj.studies.figures import FIGURES
from samara_mj.studies.sweep import (CSV_COLUMNS, SweepOptions, read_csv, rows, sweep,
                                     without_timing, write_all)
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


def test_a_sweep_takes_its_options_whole_or_as_keywords(span_sweep):
    # the module's sweep, again with a SweepOptions: the same points; a title only in the latter
    o = SweepOptions(workers=1, progress=False, stability="none", title="spans")
    again = sweep(*SPAN_SWEEP, options=o)
    assert without_timing(rows(again)) == without_timing(rows(span_sweep))
    assert again.title == "spans" != span_sweep.title
    mixed = sweep("model-5lb", [], [("wing.span_in", 6.0, 6.5, 2)], options=o, chunk_points=1)
    assert (mixed.stability, mixed.title, mixed.chunk_points, mixed.workers) == (
        "none", "spans", 1, 1)
    with pytest.raises(TypeError, match="'stabilty'.*SweepOptions"):
        sweep(*SPAN_SWEEP, stabilty="none")
    with pytest.raises(TypeError):
        SweepOptions("paper")  # keyword-only
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.workers = 2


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
    for field in ("span", "tip_mass", "tip_cg"):  # SI: m, kg, fraction of the chord
        assert rel(getattr(direct.wing, field), getattr(matrix.wing, field)) < 0.02


def test_targets_beyond_the_lift_capacity_are_refused_with_the_bound(capsys):
    code, out, err = run(capsys, "design", "model-17lb", "--sink", "5", "--spin", "1",
                         "--cone", "20", "--json")
    assert code == 1, err
    d = json.loads(out)
    assert d["converged"] is False and d["status"] == "unreachable"
    assert "lift capacity" in d["message"] and "lbf" in d["message"]
    assert d["span_in"] is None and d["sink_rate_ft_s"] is None


@pytest.mark.parametrize("name", ["model-1.5lb", "model-5lb", "model-8lb", "model-17lb"])
def test_lift_capacity_bounds_what_a_steady_state_carries(name):
    # a real steady state carries its weight: below the torque-free maximum at its own sink,
    # spin and cone, which is below the bound (any cone, every strip at the largest coefficient)
    p = params(name)
    s = answer(name)
    most = lift_capacity(p, s.sink_rate, s.spin_rate, p.span)
    free = torque_free_lift(p, s.sink_rate, s.spin_rate, s.cone_angle, p.span)
    assert p.weight < free.total < most.total and most.wing > most.body > 0
    assert free.body == most.body


def test_the_lift_capacity_takes_each_strip_at_its_largest_distance_from_the_spin_axis():
    # a strip at (y1w + eta, z1w) is r = cos(theta) (y1w + eta) + sin(theta) z1w from the axis
    # at cone theta, at most sqrt((y1w + eta)^2 + z1w^2): the root's height raises the bound
    p = params("model-5lb")
    s = answer("model-5lb")
    most = lift_capacity(p, s.sink_rate, s.spin_rate, p.span)
    flat = lift_capacity(p.with_(root_z=0.0), s.sink_rate, s.spin_rate, p.span)
    assert most.wing > flat.wing and most.body == flat.body
    # by hand for a one-strip wing: q c c_max at the strip's centre
    from samara_mj.core.tables import samara_section

    table, _ = samara_section(p.section_table)
    c_max = float(np.max(np.hypot(table[0], table[1])))
    r2 = (p.root_y + p.span / 2) ** 2 + p.root_z**2
    one = lift_capacity(p, s.sink_rate, s.spin_rate, p.span, n=1)
    want = 0.5 * p.air_density * (s.spin_rate**2 * r2 + s.sink_rate**2) * p.chord * c_max * p.span
    assert one.wing == pytest.approx(want, rel=1e-12)
    # and every cone gives no more than the bound: the torque-free maximum over cones 0-80 deg
    for cone in np.radians([0.0, 20.0, 40.0, 60.0, 80.0]):
        free = torque_free_lift(p, s.sink_rate, s.spin_rate, cone, p.span)
        assert free.total < most.total, math.degrees(cone)


def test_the_torque_free_maximum_is_the_best_of_the_angles_that_turn_the_wing_neither_way():
    # brute force on a 3-strip wing: every choice of the three strips' angles on a 20 deg grid,
    # those with a spin torque of either sign mixed to zero torque (two choices, the
    # mixture linear in both sums), the largest lift; the dual gives the same on that grid
    import itertools

    from samara_mj.studies.design import capacity

    p = params("model-8lb")
    s = answer("model-8lb")
    grid = np.arange(0, 361, 20)
    table, _ = capacity.samara_section(p.section_table)
    eta = (np.arange(3) + 0.5) * p.span / 3
    r = math.cos(s.cone_angle) * (p.root_y + eta) + math.sin(s.cone_angle) * p.root_z
    ut = s.spin_rate * r
    phi = np.arctan2(s.sink_rate, ut)[:, None]
    qcd = (0.5 * p.air_density * (ut**2 + s.sink_rate**2) * p.chord * p.span / 3)[:, None]
    cl, cd = table[0][grid][None, :], table[1][grid][None, :]
    lift = qcd * (cl * np.cos(phi) + cd * np.sin(phi))
    drive = qcd * (cl * np.sin(phi) - cd * np.cos(phi)) * r[:, None]
    combos = list(itertools.product(range(grid.size), repeat=3))
    L = np.array([sum(lift[i, a] for i, a in enumerate(c)) for c in combos])
    T = np.array([sum(drive[i, a] for i, a in enumerate(c)) for c in combos])
    best = max(L[T == 0.0], default=-np.inf)
    pos, neg = T > 0, T < 0
    w = T[pos][:, None] / (T[pos][:, None] - T[neg][None, :])  # weight of the negative one
    best = max(best, float(np.max((1 - w) * L[pos][:, None] + w * L[neg][None, :])))

    monkey = pytest.MonkeyPatch()
    monkey.setattr(capacity, "samara_section", lambda name: (table[:, grid], False))
    try:  # the section table thinned to the same grid
        free = torque_free_lift(p, s.sink_rate, s.spin_rate, s.cone_angle, p.span, n=3)
    finally:
        monkey.undo()
    assert free.wing == pytest.approx(best, rel=1e-9)


def test_design_a_at_the_papers_goals_returns_a_stable_wing_with_its_lift_capacity(capsys):
    # the paper's Table 2 goals for Design A's body (100 ft/s, 25 Hz, 30 deg): the default tip
    # inertia (m2 p (1 - p) c^2) gives a stable stalled wing that meets them
    code, out, err = run(capsys, "design", "design-a", "--sink", "100", "--spin", "25",
                         "--cone", "30", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["converged"] and d["status"] == "converged" and d["stable"] is True
    assert abs(d["sink_rate_ft_s"] / 100 - 1) <= 0.005 and abs(d["spin_rate_hz"] / 25 - 1) <= 0.005
    assert abs(d["cone_angle_deg"] - 30) <= 0.2
    p = params("design-a", f"wing.span_in={d['span_in']!r}",
               f"wing.tip_mass_lbm={d['tip_mass_lbm']!r}",
               f"wing.tip_cg_pct_chord={d['tip_cg_pct_chord']!r}")
    weight = units.n_to_lbf(p.weight)
    # the bound at the largest span allowed (40 in) and at the wing's own span, both above
    assert d["lift_capacity_lbf"] > d["wing_lift_capacity_lbf"] > weight
    assert d["wing_lift_capacity_lbf"] == pytest.approx(units.n_to_lbf(lift_capacity(
        p, units.ft_s_to_m_s(100), units.hz_to_rad_s(25), p.span).total), rel=1e-12)
    code, out, _ = run(capsys, "design", "design-a", "--sink", "100", "--spin", "25",
                       "--cone", "30")
    assert code == 0 and "CONVERGED" in out and "lift capacity" in out and "stable" in out


def test_where_only_unstable_wings_meet_the_targets_the_nearest_stable_one_is_given(capsys):
    # Design A's own wing at the default inertia: low-alpha, 51.0 ft/s, 53.18 Hz, 36.28 deg,
    # unstable (coning); asking for that descent finds only unstable wings
    code, out, err = run(capsys, "design", "design-a", "--sink", "51.0", "--spin", "53.18",
                         "--cone", "36.28", "--json")
    assert code == 1, err
    d = json.loads(out)
    assert d["converged"] is False and d["status"] == "unstable" and d["span_in"] is None
    u, n = d["unstable"], d["nearest"]
    assert u["stable"] is False and "growth" in u["least_damped"]
    assert abs(u["sink_miss_pct"]) < 0.5 and abs(u["spin_miss_pct"]) < 0.5
    assert abs(u["cone_miss_deg"]) < 0.2
    assert n["stable"] is True and n["sink_rate_ft_s"] is not None
    # the nearest stable wing is one: a cold solve of it finds the stable state it reports
    wing = [f"wing.{k}={n[k]!r}" for k in ("span_in", "tip_mass_lbm", "tip_cg_pct_chord")]
    again = steady_state(params("design-a", *wing))
    assert again.converged and again.stable
    assert units.m_s_to_ft_s(again.sink_rate) == pytest.approx(n["sink_rate_ft_s"], rel=1e-6)
    assert n["sink_miss_pct"] == pytest.approx(100 * (n["sink_rate_ft_s"] / 51.0 - 1), rel=1e-9)
    assert d["lift_capacity_lbf"] > 0 and d["wing_lift_capacity_lbf"] > 0
    code, out, _ = run(capsys, "design", "design-a", "--sink", "51.0", "--spin", "53.18",
                       "--cone", "36.28")
    assert code == 1 and "nearest stable:" in out and "unstable:" in out


def test_the_default_tip_inertia_follows_the_cg_in_design_and_sweep():
    from samara_mj.core.config import tip_inertia_bound
    from samara_mj.studies.design.common import Evaluator

    ev = Evaluator(base_params("design-a"), "paper")
    for cg in (12.4, 25.0, 40.0):
        p = ev.params({"wing.span_in": 10.0, "wing.tip_mass_lbm": 0.1,
                       "wing.tip_cg_pct_chord": cg})
        assert p.tip_inertia_transverse == pytest.approx(
            tip_inertia_bound(p.tip_mass, cg / 100, p.chord), rel=1e-12)
    pl = plan("model-5lb", [], [("wing.tip_cg_pct_chord", 15.0, 35.0, 3)])
    for q in pl.params:
        assert q.tip_inertia_transverse == pytest.approx(
            tip_inertia_bound(q.tip_mass, q.tip_cg_fraction, q.chord), rel=1e-12)
    assert len({q.tip_inertia_transverse for q in pl.params}) == 3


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
    """With the stability computed, a point where only unstable states exist (1.5 lb, 7.1 in:
    37 % chord) is not a region without lunar rotation: the stable states beyond it (38 to
    40 %) are found as by a full search at every point. (A sweep keeps an unstable state it
    continues onto, marked unstable, as at 36 %; a cold solve answers only stable.)"""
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
    assert {38.0, 39.0, 40.0} <= found and 37.0 not in found  # paper-method states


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
