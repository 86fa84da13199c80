"""Transient drops in MuJoCo: they reach the lunar rotation that the steady solvers find."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from samara_mj import cli
from samara_mj.core.status import Status
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.sim.reader import read_recording

from .conftest import answer, params, steady


def _agree(r, s, tol):
    assert r.converged, r.message
    for f in ("sink_rate", "spin_rate", "cone_angle"):
        got, want = getattr(r, f), getattr(s, f)
        assert abs(got - want) <= tol * abs(want), f"{f}: drop {got} vs steady {want}"


@pytest.mark.slow
def test_drop_of_model_5lb_from_release_reaches_the_steady_state():
    # docs/design.md: a converged drop within 0.5 % of the Newton
    r = run_drop(params("model-5lb"), DropOptions(), progress=False)
    _agree(r, steady("model-5lb"), 0.005)
    assert r.time_to_steady > 1.0
    assert r.max_tension > 0.0


@pytest.mark.slow
def test_drop_in_the_wind_tunnel_reaches_the_steady_state():
    r = run_drop(params("model-5lb"), DropOptions(scenario="tunnel"), progress=False)
    _agree(r, steady("model-5lb"), 0.005)


def test_started_at_the_newton_solution_the_simulation_stays_there():
    # 20 revolutions from the steady state: drift below 0.1 %
    s = steady("model-5lb")
    revolutions = 20 * 2 * math.pi / s.spin_rate
    opts = DropOptions(duration=revolutions + 0.05, min_time=revolutions, window_time=0.2)
    r = run_drop(params("model-5lb"), opts, start_q=s.q, progress=False)
    means = r.revolutions
    assert len(means) >= 19
    for t, sink, spin, cone in means:
        assert abs(sink - s.sink_rate) < 1e-3 * s.sink_rate
        assert abs(spin - s.spin_rate) < 1e-3 * s.spin_rate
        assert abs(cone - s.cone_angle) < 1e-3 * s.cone_angle


def test_a_drop_that_runs_out_of_time_says_so_and_where_it_got_to():
    r = run_drop(params("model-5lb"), DropOptions(duration=3.0), progress=False)
    assert not r.converged and r.status is Status.NOT_STEADY
    assert r.sink_rate is None and "not reached" in r.message
    # the last window's means are reported all the same, under their own key
    assert r.last_window is not None and all(math.isfinite(v) for v in r.last_window)
    assert "still settling" in r.message or "varies within each revolution" in r.message


def test_a_recorded_drop_is_the_unrecorded_one(tmp_path):
    # the recorders only read the state: every field of the result but the timing is the same,
    # to the bit (the stepping, the detection and the maximum tension alike)
    import dataclasses

    from samara_mj.sim.recording import DropRecorder
    from samara_mj.sim.series import SeriesLog, Tee
    opts = DropOptions(duration=1.5, min_time=1.0, window_time=0.5)
    plain = run_drop(params("model-5lb"), opts, progress=False)
    log = SeriesLog()
    with DropRecorder(tmp_path / "d.rrd", name="d") as rec:
        recorded = run_drop(params("model-5lb"), opts, recorder=Tee(rec, log), progress=False)
    for f in dataclasses.fields(plain):
        if f.name in ("wall_s", "realtime_factor"):
            continue
        a, b = getattr(plain, f.name), getattr(recorded, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), f.name
        else:
            assert a == b, f.name
    assert len(plain.revolutions) > 3
    assert len(log) == 750 and rec.n_frames > 20 * len(plain.revolutions)
    rr = read_recording(tmp_path / "d.rrd")
    assert rr.n_frames == rec.n_frames and len(rr.series["rev_spin_rate_hz"][0]) == len(plain.revolutions)


def test_a_time_step_too_large_for_the_cords_is_refused():
    with pytest.raises(ValueError, match="dt"):
        DropOptions(dt=5e-3)
    with pytest.raises(ValueError, match="dt"):
        DropOptions(dt=1e-12)


@pytest.mark.slow
def test_samara_drop_writes_a_recording_whose_last_means_are_the_json_output(tmp_path, capsys):
    path = tmp_path / "m5.rrd"
    code = cli.main(["drop", "model-5lb", "--json", "--rrd", str(path)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["converged"] and out["rrd"] == str(path)
    rec = read_recording(path)
    for entity in ("/world/vehicle/centerbody", "/world/vehicle/tip", "/world/vehicle/cords",
                   "/world/vehicle/wing", "/world/trail", "/world/scan",
                   "/series/sink/sink_rate_ft_s", "/series/spin/spin_rate_hz",
                   "/series/angles/cone_angle_deg", "/series/angles/tip_twist_deg",
                   "/series/tensions/tension_leading_edge_lbf", "/series/inflow/inflow_ft_s",
                   "/series/strobe/rev_spin_rate_hz"):
        assert any(p == entity or p.startswith(entity + "/") for p in rec.entity_paths), entity
    # at least 20 scene frames in every whole revolution, up to the fastest spin of the drop
    ends = rec.series["rev_spin_rate_hz"][0]
    counts = np.diff(np.searchsorted(rec.frame_times, ends, side="right"))
    assert len(ends) > 100 and counts.min() >= 20, counts.min()
    assert rec.series["rev_spin_rate_hz"][1][-1] == pytest.approx(out["spin_rate_hz"], rel=1e-3)
    # the drop reports the means over its last window of revolutions: the last logged means
    assert rec.last["mean_sink_rate_ft_s"] == pytest.approx(out["sink_rate_ft_s"], rel=1e-12)
    assert rec.last["mean_spin_rate_hz"] == pytest.approx(out["spin_rate_hz"], rel=1e-12)
    assert rec.last["mean_cone_angle_deg"] == pytest.approx(out["cone_angle_deg"], rel=1e-12)
    assert rec.has_blueprint
    assert not list(tmp_path.glob("*.part"))


# --- the branch a release reaches -----------------------------------------------------------------

@pytest.mark.slow
def test_model_8lb_with_an_8_in_span_has_a_stable_answer_the_drop_reaches():
    # once "slack_cord ... a shorter span" (exit 1) although a stable stalled branch exists
    r = answer("model-8lb", "wing.span_in=8")
    assert r.converged and r.stable
    d = run_drop(params("model-8lb", "wing.span_in=8"), DropOptions(duration=120.0), progress=False)
    _agree(d, r, 0.005)


@pytest.mark.slow
def test_model_1p5lb_at_22_pct_cg_is_found_where_the_drop_goes():
    # a wing whose held-spin family runs through a slack diagonal before its steady state
    r = answer("model-1.5lb", "wing.tip_cg_pct_chord=22")
    assert r.converged and r.stable
    d = run_drop(params("model-1.5lb", "wing.tip_cg_pct_chord=22"), DropOptions(), progress=False)
    _agree(d, r, 0.005)


UNSTABLE_WING = ("design-a", "wing.span_in=9", "wing.tip_mass_lbm=0.05", "wing.tip_cg_pct_chord=15")


@pytest.mark.slow
def test_an_unstable_only_answer_is_one_a_drop_never_settles_into():
    # a light tip mass far forward: one steady state, unstable in twist (growth under 1 s); the
    # drop grows into a wobble instead of lunar rotation
    r = answer(*UNSTABLE_WING)
    assert r.status is Status.UNSTABLE
    d = run_drop(params(*UNSTABLE_WING), DropOptions(duration=40.0), progress=False)
    assert not d.converged and "varies within each revolution" in d.message
    assert d.reason == "wobble"  # its outcome class, as a dispersion sample's
    # and `samara steady` says the same of it: the state is unstable and a release departs
    from samara_mj.studies.outcome import outcome

    o = outcome(params(*UNSTABLE_WING), r)
    assert o.outcome == "departs" and not o.keeps_lunar_rotation


def test_lunar_rotation_is_judged_by_its_means_and_keeps_a_small_oscillation_reported():
    # revolutions of 0.1 s whose means stand still: a variation of 0.5 % of the spin within each
    # is a bounded oscillation, kept and reported; 2 % (beyond SPREAD_SPIN) is a wobble
    from samara_mj.sim.detect import K, K_SIZE, SPREAD_SPIN, RevolutionMeans

    def revs(spread_rel):
        r = RevolutionMeans()
        row = np.zeros(K_SIZE)
        row[K.REV_SINK], row[K.REV_SPIN], row[K.REV_CONE] = 25.0, 100.0, 0.3
        row[K.REV_DSPIN], row[K.REV_DCONE] = spread_rel * 100.0, 0.001
        for i in range(40):
            r.complete(0.1 * (i + 1), row)
        return r

    kept = revs(0.5 * SPREAD_SPIN)
    assert kept.steady(1.0, 1e-4, 1e-4) == pytest.approx((25.0, 100.0, 0.3), rel=1e-12)
    assert kept.window_spread(1.0) == pytest.approx((0.5, 0.001))
    assert revs(2.0 * SPREAD_SPIN).steady(1.0, 1e-4, 1e-4) is None


def test_a_drop_reports_the_oscillation_its_lunar_rotation_keeps(capsys):
    from samara_mj import cli

    assert cli.main(["drop", "model-5lb", "--json", "--duration", "40", "--no-rrd"]) == 0
    d = json.loads(capsys.readouterr().out)
    osc = d["oscillation"]
    assert d["converged"] and osc is not None and d["outcome"] == "lunar rotation"
    assert 0 < osc["spin_hz"] < 0.01 * d["spin_rate_hz"] and 0 <= osc["cone_deg"] < 1.0
