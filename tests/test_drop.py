"""Transient drops in MuJoCo: they reach the lunar rotation that the steady solvers find."""
from __future__ import annotations

import math

import pytest

from samara_mj.sim.drop import DropOptions, run_drop

from .conftest import params, steady


def _agree(r, s, tol):
    assert r.converged, r.message
    for f in ("sink_rate", "spin_rate", "cone_angle"):
        got, want = getattr(r, f), getattr(s, f)
        assert abs(got - want) <= tol * abs(want), f"{f}: drop {got} vs steady {want}"


@pytest.mark.slow
def test_drop_of_model_5lb_from_release_reaches_the_steady_state():
    # issue: within 1 % of `samara steady model-5lb` (DESIGN section 5 asks 0.5 % of Newton)
    r = run_drop(params("model-5lb"), DropOptions(), progress=False)
    _agree(r, steady("model-5lb"), 0.005)
    assert r.time_to_steady > 1.0


@pytest.mark.slow
def test_drop_in_the_wind_tunnel_reaches_the_steady_state():
    r = run_drop(params("model-5lb"), DropOptions(scenario="tunnel"), progress=False)
    _agree(r, steady("model-5lb"), 0.005)


def test_started_at_the_newton_solution_the_simulation_stays_there():
    # 20 revolutions from the steady state: drift below 0.1 % (issue 4)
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


def test_a_drop_that_runs_out_of_time_says_so():
    r = run_drop(params("model-5lb"), DropOptions(duration=0.5), progress=False)
    assert not r.converged and r.status == "not_steady"
    assert r.sink_rate is None and "not reached" in r.message


def test_a_time_step_too_large_for_the_cords_is_refused():
    with pytest.raises(ValueError, match="dt"):
        DropOptions(dt=5e-3)


@pytest.mark.slow
def test_samara_drop_writes_a_recording_whose_last_means_are_the_json_output(tmp_path, capsys):
    import json

    from samara_mj import cli
    from samara_mj.sim.recording import read_recording

    path = tmp_path / "m5.rrd"
    code = cli.main(["drop", "model-5lb", "--json", "--rrd", str(path)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["converged"] and out["rrd"] == str(path)
    rec = read_recording(path)
    for entity in ("/world/centerbody", "/world/tip", "/world/cords", "/world/wing", "/world/trail",
                   "/series/rates/sink_rate_ft_s", "/series/rates/spin_rate_hz",
                   "/series/angles/cone_angle_deg", "/series/angles/tip_twist_deg",
                   "/series/tensions/tension_leading_edge_lbf", "/series/inflow/inflow_ft_s"):
        assert any(p == entity or p.startswith(entity + "/") for p in rec.entity_paths), entity
    # one sample every 2 ms of simulated time (DropOptions.sample_dt), 60 frames a second
    n = round(out["sim_time_s"] / 2e-3)
    assert abs(len(rec.series["sink_rate_ft_s"][0]) - n) <= 1
    assert abs(rec.n_frames - out["sim_time_s"] * 60) <= 2
    # the drop reports the means over its last window of revolutions: the last logged means
    assert rec.last["mean_sink_rate_ft_s"] == pytest.approx(out["sink_rate_ft_s"], rel=1e-12)
    assert rec.last["mean_spin_rate_hz"] == pytest.approx(out["spin_rate_hz"], rel=1e-12)
    assert rec.last["mean_cone_angle_deg"] == pytest.approx(out["cone_angle_deg"], rel=1e-12)
    assert rec.has_blueprint
    assert not list(tmp_path.glob("*.part"))
