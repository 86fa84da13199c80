"""Dispersion studies: the air (Galilean invariance of a uniform wind, Dryden statistics), the
plan (distributions, seeds, degenerate spreads), determinism across workers and Dask, the fast
steady path against drops, and the command line."""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from samara_mj.cli import main
from samara_mj.core import units
from samara_mj.core.config import config_value
from samara_mj.core.status import Status
from samara_mj.core.wind import SEVERITY, W, air_at, dryden_scales, wind_row
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.sim.scenarios import Carrier, uniform_direction, uniform_rotation
from samara_mj.studies import dispersion as ds
from samara_mj.studies.dispersion import plan as ds_plan
from samara_mj.studies.dispersion import write as ds_write

from .conftest import params, steady


# --- the air ------------------------------------------------------------------------------------
def test_a_uniform_steady_wind_changes_nothing_but_the_drift():
    """Galilean invariance: released with the air, a drop in a uniform wind is the still-air drop
    carried along. Sink, spin and cone agree to round-off (the positions differ, so the sums do
    too, by ~1e-12); the c.g.'s mean horizontal velocity is the wind's (plus the still-air
    drop's own drift, ~1e-4 m/s)."""
    p = params("model-5lb")
    q = steady("model-5lb").q
    opts = DropOptions(duration=4.0)
    still = run_drop(p, opts, start_q=q, progress=False)
    wind = 12.0 * np.array([math.cos(2.1), math.sin(2.1), 0.0])
    moving = run_drop(p, opts, start_q=q, progress=False,
                      wind=wind_row(speed=12.0, direction=2.1, shear=0.0),
                      carrier=Carrier(velocity=tuple(wind)))
    assert still.converged and moving.converged, (still.message, moving.message)
    assert moving.time_to_steady == still.time_to_steady
    for a, b in ((moving.sink_rate, still.sink_rate), (moving.spin_rate, still.spin_rate)):
        assert abs(a - b) <= 1e-9 * abs(b)  # relative, round-off of the moved positions
    assert abs(moving.cone_angle - still.cone_angle) <= 1e-9  # rad
    drift = np.array(moving.drift_velocity) - np.array(still.drift_velocity)
    assert np.max(np.abs(drift - wind[:2])) <= 1e-6  # m/s
    assert abs(moving.altitude_lost - still.altitude_lost) <= 1e-6  # m


def test_the_wind_profile_and_the_air_at_each_body():
    """The power law U (h / 20 ft)^shear at each body's height; the same gust at both."""
    row = wind_row(speed=5.0, direction=0.0, shear=1.0 / 7.0)
    out = np.empty(6)
    air_at(row, 100.0, 99.8, 0.0, out)
    ref = units.ft_to_m(20.0)
    assert out[0] == pytest.approx(5.0 * (100.0 / ref) ** (1 / 7), rel=1e-12)
    assert out[3] == pytest.approx(5.0 * (99.8 / ref) ** (1 / 7), rel=1e-12)
    assert out[1] == pytest.approx(0.0, abs=1e-12) and out[2] == 0.0


def test_dryden_scales_follow_the_low_altitude_forms():
    """MIL-F-8785C 3.7.2.2 below 1000 ft (h in ft): L_w = h, L_u = h / (0.177 + 0.000823 h)^1.2,
    sigma_w = 0.1 W20, sigma_u = sigma_w / (0.177 + 0.000823 h)^0.4; the 1000-ft values above,
    the scales growing to 1750 ft at 2000 ft."""
    w20 = SEVERITY["moderate"]  # 30 kt
    for h_ft in (50.0, 300.0, 900.0):
        su, sv, sw, lu, lv, lw = dryden_scales(units.ft_to_m(h_ft), w20)
        d = 0.177 + 0.000823 * h_ft
        assert lw == pytest.approx(units.ft_to_m(h_ft), rel=1e-12)
        assert lu == pytest.approx(units.ft_to_m(h_ft / d ** 1.2), rel=1e-12)
        assert sw == pytest.approx(0.1 * w20, rel=1e-12)
        assert su == pytest.approx(0.1 * w20 / d ** 0.4, rel=1e-12) and sv == su
    s1000 = dryden_scales(units.ft_to_m(1000.0), w20)
    high = dryden_scales(units.ft_to_m(5000.0), w20)
    assert high[:3] == pytest.approx(s1000[:3], rel=1e-12)
    assert high[3] == pytest.approx(units.ft_to_m(1750.0), rel=1e-12)


def test_the_turbulence_has_the_dryden_variance_and_correlation():
    """At 10 ft (L_u = 75 ft, tau_u = L_u / V ~ 0.9 s; L_w = 10 ft) a 2000-s record holds over
    2000 correlation times of u (the sampling error of the estimates below is ~0.02): the
    standard deviation of each component within 5 % of sigma, and the autocorrelation at one
    scale length what the Dryden forms give: exp(-1) for u, (1 - 1/2) exp(-1) for w (within
    0.05)."""
    v_air, dt, n = 25.0, 2e-3, 1_000_000
    h = units.ft_to_m(10.0)
    row = wind_row(w20=SEVERITY["moderate"], airspeed=v_air, key=2024)
    out = np.empty(6)
    g = np.empty((n, 3))
    for k in range(n):
        air_at(row, h, h, dt, out)
        g[k] = out[:3]
    g = g[n // 20:]
    su, sv, sw, lu, lv, lw = dryden_scales(h, SEVERITY["moderate"])
    assert g.std(axis=0) == pytest.approx([su, sv, sw], rel=0.05)
    for c, length, expected in ((0, lu, math.exp(-1.0)), (2, lw, 0.5 * math.exp(-1.0))):
        lag = int(round(length / v_air / dt))
        x = g[:, c] - g[:, c].mean()
        rho = float(np.mean(x[:-lag] * x[lag:]) / x.var())
        assert rho == pytest.approx(expected, abs=0.05), c


def test_a_turbulence_stream_depends_on_its_key_alone():
    def record(key, steps=500):
        row = wind_row(w20=SEVERITY["light"], airspeed=20.0, key=key)
        out = np.empty(6)
        rows = []
        for _ in range(steps):
            air_at(row, 300.0, 300.0, 2e-3, out)
            rows.append(out.copy())
        return np.array(rows), row
    a, row_a = record(7)
    b, _ = record(7)
    c, _ = record(8)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert row_a[W.COUNTER] == 1000.0  # two draws of two normals per step


def test_random_release_attitudes_are_rotations_and_directions_unit_vectors():
    rng = np.random.default_rng(3)
    for u in rng.random((50, 3)):
        R = uniform_rotation(u)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0.999999
        assert np.linalg.norm(uniform_direction(u[:2])) == pytest.approx(1.0, abs=1e-12)
    # uniform over rotations: the body z axis is uniform on the sphere, mean cos ~ 0
    z = np.array([uniform_rotation(u)[:, 2] for u in rng.random((4000, 3))])
    assert abs(z[:, 2].mean()) < 0.05 and abs(z[:, 0].mean()) < 0.05


# --- the plan -----------------------------------------------------------------------------------
@pytest.mark.parametrize("text, message", [
    ("wing.tip_mass_lbm", "expected KEY=DISTRIBUTION"),
    ("wing.tip_mass_lbm=normal:0.1", "expected wing.tip_mass_lbm=normal:MEAN:SD"),
    ("wing.tip_mass_lbm=normal:0.1:-1", "SD must be >= 0"),
    ("wing.tip_mass_lbm=uniform:2:1", "HIGH must be >= LOW"),
    ("wing.tip_mass_lbm=pct:150", "P must be from 0"),
    ("wing.tip_mass_lbm=gauss:1:2", "unknown distribution"),
    ("wing.tip_mass_lbm=normal:nan:1", "must be finite"),
    ("wing.nothing=pct:2", "unknown key"),
    ("name=pct:2", "name is not a number"),
    ("release.spin_hz=uniform:x:2", "LOW must be a number"),
])
def test_a_bad_distribution_is_refused_by_name(text, message):
    with pytest.raises(ds.PlanError, match=message):
        ds.parse_vary(text)


def test_samples_are_the_same_for_the_same_seed_and_differ_for_another():
    p = params("model-5lb")
    varies = (ds.parse_vary("wing.tip_mass_lbm=normal:0.1065:0.002"),
              ds.parse_vary("wing.span_in=uniform:7:8"), ds.parse_vary("release.spin_hz=pct:20"))
    a = ds.Study(p, varies=varies, n=16, seed=5)
    b = ds.Study(p, varies=varies, n=16, seed=5)
    c = ds.Study(p, varies=varies, n=16, seed=6)
    va = [s.values for s in ds.samples(a)]
    assert va == [s.values for s in ds.samples(b)]
    assert va != [s.values for s in ds.samples(c)]
    spans = np.array([v["wing.span_in"] for v in va])
    assert spans.min() >= 7.0 and spans.max() <= 8.0
    # quasi-random: the 16 Sobol points fill each of 16 strata of the unit interval once
    u = ds_plan.unit_samples(a)
    assert sorted(np.floor(u[:, 0] * 16).astype(int)) == list(range(16))


def test_a_zero_spread_study_is_the_nominal_drop_in_every_sample():
    """Every distribution degenerate (sd 0, +-0 %, a fixed value at the nominal): each sample is
    the nominal configuration's drop, bit for bit."""
    p = params("model-5lb")
    tip = config_value(p, "wing.tip_mass_lbm")
    spin = ds_plan.nominal_value(p, "release.spin_hz")
    study = ds.Study(p, varies=(ds.parse_vary(f"wing.tip_mass_lbm=normal:{tip!r}:0"),
                                ds.parse_vary("wing.span_in=pct:0"),
                                ds.parse_vary(f"release.spin_hz={spin!r}")),
                     n=3, seed=1, duration=2.0)
    assert study.dimensions == 0
    result = ds.run_study(study, workers=2, progress=False)
    case = ds.samples(study)[0].case
    assert case.params == p
    nominal = run_drop(p, case.options, carrier=case.carrier, wind=case.wind, progress=False)
    for r in result.results:
        assert r.values == result.results[0].values
        assert (r.status, r.reason, r.sim_time, r.max_tension) == (
            nominal.status, nominal.reason, nominal.sim_time, nominal.max_tension)
        assert isinstance(r.status, Status)


def test_a_sample_carries_its_revolutions_and_its_last_cone_as_its_drop_counts_them(tmp_path):
    # what a tumbling sample's row says of where it ended: numbers, not words to parse
    study = ds.Study(params("model-5lb"), varies=(ds.parse_vary("release.spin_hz=uniform:4:8"),),
                     n=2, seed=3, duration=1.0)
    result = ds.run_study(study, workers=1, progress=False)
    for s, r in zip(ds.samples(study), result.results):
        drop = run_drop(s.case.params, s.case.options, carrier=s.case.carrier, wind=s.case.wind,
                        progress=False)
        assert r.revolutions == len(drop.revolutions) >= 1
        assert r.last_cone == drop.revolutions[-1][3]
        row = ds_write.row(r, ["release.spin_hz"], None)
        assert row["revolutions"] == r.revolutions
        assert row["last_revolution_cone_deg"] == pytest.approx(math.degrees(r.last_cone),
                                                                rel=1e-12)
        assert f"({r.revolutions} revolutions)" in r.message


@pytest.mark.parametrize("stop", ["KeyboardInterrupt", "SIGTERM"])
def test_a_stopped_study_keeps_the_samples_that_finished(stop):
    # the stop lands as the third drop finishes: the three drops that finished are kept (the
    # batch hands each back as it finishes, not a chunk at a time)
    from samara_mj.core.signals import Terminated

    study = ds.Study(params("model-5lb"), varies=(ds.parse_vary("release.spin_hz=uniform:4:8"),),
                     n=6, seed=3, duration=0.5)

    def progress(done, _total):
        if done >= 3:
            raise KeyboardInterrupt if stop == "KeyboardInterrupt" else Terminated(15)

    with pytest.raises((KeyboardInterrupt, Terminated)) as info:
        ds.run_study(study, workers=1, chunk=2, progress=progress)
    partial = info.value.partial
    name = "SIGINT" if stop == "KeyboardInterrupt" else "SIGTERM"
    assert partial.stopped == f"{name} after 3 of 6 samples"
    assert "after 3 of 6 samples" in str(info.value)
    whole = ds.run_study(study, workers=1, chunk=2, progress=False)
    assert partial.results == whole.results[:3]  # the same samples, exactly as a whole study
    d = ds.summary_dict(partial, ds.summarize(partial))
    assert (d["samples"], d["study"]["n"], d["stopped"]) == (3, 6, partial.stopped)
    full = ds.summary_dict(whole, ds.summarize(whole))
    assert "stopped" not in full
    # the outcome classes count every sample, each with its interval
    assert sum(o["count"] for o in full["outcomes"].values()) == 6
    assert all(o["ci95"][0] <= o["fraction"] <= o["ci95"][1] for o in full["outcomes"].values())


def _strip(results):
    return [dataclasses.replace(r, message="") for r in results]


@pytest.fixture(scope="module")
def gusty_study():
    """A small study that exercises everything a sample can carry: build, release and gusts."""
    p = params("model-5lb")
    varies = (ds.parse_vary("wing.tip_mass_lbm=pct:3"),
              ds.parse_vary("release.spin_hz=uniform:4:8"),
              ds.parse_vary("wind.speed_ft_s=uniform:0:20"),
              ds.parse_vary(f"wind.w20_ft_s={units.m_s_to_ft_s(SEVERITY['light'])!r}"))
    return ds.Study(p, varies=varies, n=6, seed=11, duration=1.5)


def test_the_same_seed_gives_the_same_study_in_one_or_two_processes(gusty_study):
    one = ds.run_study(gusty_study, workers=1, chunk=6, progress=False)
    two = ds.run_study(gusty_study, workers=2, chunk=4, progress=False)
    assert (one.backend, two.backend, two.workers) == ("serial", "processes", 2)
    assert one.results == two.results
    assert any(r.sim_time > 1.0 for r in one.results)


@pytest.mark.slow
def test_the_same_seed_gives_the_same_study_on_a_dask_cluster(gusty_study):
    distributed = pytest.importorskip("dask.distributed")
    local = ds.run_study(gusty_study, workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = ds.run_study(gusty_study, dask=client, chunk=2, progress=False)
    assert remote.backend == "dask" and remote.results == local.results


def test_the_fast_path_agrees_with_drops_on_the_samples_both_ran():
    """Tolerances only: each sample's steady state by continuation, checked by dropping three of
    them; the drops settle to within the study's tolerances (0.2 % between windows), so they
    agree with the steady states to about that."""
    p = params("model-5lb")
    study = ds.Study(p, varies=(ds.parse_vary("wing.tip_mass_lbm=pct:5"),
                                ds.parse_vary("wing.span_in=normal:7.5:0.1")), n=16, seed=2)
    assert study.tolerance_only
    result = ds.run_study(study, method="steady", check=3, progress=False)
    assert all(r.reached for r in result.results)
    a = result.agreement
    assert a.n == 3
    assert a.sink <= 5e-3 and a.spin <= 5e-3 and a.cone <= math.radians(0.3)
    sinks = np.array([r.sink_rate for r in result.results])
    assert sinks.std() > 0.0  # the tip mass moves the sink


def test_a_samples_status_is_the_solves_and_its_row_writes_the_word():
    # the steady path: converged samples carry the solve's Status, an invalid configuration
    # (a negative span) ERROR; the CSV row and the Parquet table get the plain word
    study = ds.Study(params("model-5lb"), varies=(ds.parse_vary("wing.span_in=uniform:-2:8"),),
                     n=4, seed=0)
    result = ds.run_study(study, method="steady", check=0, progress=False)
    by_reason = {r.reason: r for r in result.results}
    assert set(by_reason) == {"", "invalid"}
    assert by_reason[""].status is Status.CONVERGED
    assert by_reason["invalid"].status is Status.ERROR and "span_in" in by_reason["invalid"].message
    statuses = [row["status"] for row in ds_write.rows(result)]
    assert sorted(set(statuses)) == ["converged", "error"]
    assert all(type(x) is str for x in statuses)
    assert ",error,invalid," in ds_write.csv_text(result)


def test_the_fast_path_refuses_a_study_that_varies_the_release():
    study = ds.Study(params("model-5lb"), varies=(ds.parse_vary("release.spin_hz=pct:5"),), n=2)
    with pytest.raises(ValueError, match="method steady"):
        ds.run_study(study, method="steady", progress=False)


def test_sobol_indices_on_the_saltelli_plan():
    """The tip mass moves the sink strongly, the air density by a tenth of a percent hardly at
    all: the tip mass takes nearly all of the variance (S1 and ST near 1), the density little."""
    p = params("model-5lb")
    study = ds.Study(p, varies=(ds.parse_vary("wing.tip_mass_lbm=pct:10"),
                                ds.parse_vary("air.density_slug_ft3=pct:0.1")), n=384,
                     sampling="saltelli", seed=3)
    assert study.dimensions == 2  # N (2 D + 2) = 384 with N = 64
    result = ds.run_study(study, method="steady", check=0, progress=False)
    summary = ds.summarize(result)
    assert summary.sensitivity_method == "sobol"
    s1, _, st, _ = summary.sensitivity["sink_rate"]["wing.tip_mass_lbm"]
    assert s1 == pytest.approx(1.0, abs=0.1) and st == pytest.approx(1.0, abs=0.1)
    _, _, st_rho, _ = summary.sensitivity["sink_rate"]["air.density_slug_ft3"]
    assert abs(st_rho) < 0.1


def test_a_saltelli_plan_of_the_wrong_size_says_which_sizes_fit():
    with pytest.raises(ds.PlanError, match=r"use --n 8 or 12"):
        ds.Study(params("model-5lb"), varies=(ds.parse_vary("wing.tip_mass_lbm=pct:5"),), n=10,
                 sampling="saltelli")


# --- the command line ---------------------------------------------------------------------------
def test_the_command_writes_every_file_and_a_tumbling_sample_can_be_recorded(tmp_path, capsys):
    code = main(["dispersion", "model-5lb", "--n", "2", "--release", "tumble", "--duration", "1",
                 "--vary", "wing.tip_mass_lbm=pct:2", "--out", str(tmp_path), "--record", "1",
                 "--json"])
    out = capsys.readouterr().out
    d = json.loads(out)
    assert code in (0, 1) and d["samples"] == 2
    files = d["files"]
    for kind in ("csv", "parquet", "json", "histograms", "sink-spin", "altitude", "footprints",
                 "recording"):
        assert kind in files and (tmp_path / files[kind].rsplit("/", 1)[-1]).exists(), kind
    table = pq.read_table(files["parquet"]).to_pylist()
    assert [r["index"] for r in table] == [0, 1]
    assert "wing.tip_mass_lbm" in table[0] and "reason" in table[0]
    from samara_mj.sim.reader import read_recording

    rec = read_recording(files["recording"])
    assert rec is not None


@pytest.mark.parametrize("args, message", [
    (["--vary", "wing.tip_mass_lbm=normal:1"], "--vary"),
    (["--vary", "bogus.key=pct:1"], "unknown key"),
    (["--n", "0"], "--n"),
    (["--record", "5", "--n", "2"], "--record"),
    (["--method", "steady", "--release", "tumble"], "--method steady"),
    (["--sampling", "saltelli", "--vary", "wing.tip_mass_lbm=pct:1", "--n", "5"], "--n 4"),
    (["--dask", "localhost:99999"], "--dask"),
])
def test_bad_input_is_one_line_and_exit_2(args, message, capsys, tmp_path):
    code = main(["dispersion", "model-5lb", "--out", str(tmp_path), *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("samara: error: ") and err.count("\n") == 1 and message in err


# --- outcome classes and their shares -------------------------------------------------------
def test_each_outcome_class_has_its_share_with_a_bootstrap_interval():
    from samara_mj.studies.dispersion.summary import CONFIDENCE, class_shares

    labels = ["lunar rotation"] * 54 + ["tumble"] * 6 + ["wobble"] * 4
    shares = class_shares(labels)
    assert list(shares) == ["lunar rotation", "tumble", "wobble"]
    assert sum(s.count for s in shares.values()) == 64
    assert sum(s.fraction for s in shares.values()) == pytest.approx(1.0, abs=1e-12)
    for s in shares.values():
        assert s.lo <= s.fraction <= s.hi
    # the bootstrap of a proportion is near the normal interval p +- z sqrt(p (1 - p) / n)
    from scipy import stats as sps

    z = sps.norm.ppf((1 + CONFIDENCE) / 2)
    p = 54 / 64
    half = z * (p * (1 - p) / 64) ** 0.5
    lr = shares["lunar rotation"]
    assert lr.hi - lr.lo == pytest.approx(2 * half, rel=0.15)
    assert class_shares(labels) == shares  # a fixed seed: the same study, the same interval
    # one class only: no spread to resample
    one = class_shares(["lunar rotation"] * 10)["lunar rotation"]
    assert (one.fraction, one.lo, one.hi) == (1.0, 1.0, 1.0)
    assert class_shares([]) == {}
