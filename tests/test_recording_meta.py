"""What a recording says about its drop, read back: the configuration, overrides, command line,
versions (Rerun recording properties), the overrides' digest in the default file name, the steady
state as a reference line on the sink, spin and cone plots (and on the ``--png`` figure), and the
view that turns with the centerbody.
"""
from __future__ import annotations

import math
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from samara_mj import cli
from samara_mj.core.config import load_config, load_params
from samara_mj.sim.about import RecordingAbout, SteadyReference, overrides_digest
from samara_mj.sim.reader import read_recording
from samara_mj.sim.recording import DropRecorder, default_path
from samara_mj.sim.recording_about import read_about
from samara_mj.steady import steady_state

from .test_recording import STATE_DT, state, state_layout

SET = ("wing.span_in=8", "wing.tip_mass_lbm=0.11")


@pytest.fixture(scope="module")
def drop_with_overrides(tmp_path_factory):
    """``samara drop model-5lb --set ... --duration 0.3`` run in an empty folder, so that the
    recording goes to its default name; returns that folder."""
    where = tmp_path_factory.mktemp("drop")
    argv = ["drop", "model-5lb", "--duration", "0.3", "--json"]
    for s in SET:
        argv += ["--set", s]
    mp = pytest.MonkeyPatch()
    try:
        mp.chdir(where)
        mp.setattr(sys, "argv", ["samara", *argv])
        code = cli.main(argv)
    finally:
        mp.undo()
    assert code in (0, 1)                 # 0.3 s is too short for lunar rotation: exit 1
    return where


def test_the_overrides_digest_names_the_default_file(drop_with_overrides):
    digest = overrides_digest(SET)
    assert len(digest) == 6 and int(digest, 16) >= 0
    assert sorted(p.name for p in (drop_with_overrides / "recordings").iterdir()) == \
        [f"model-5lb-drop-{digest}.rrd"]
    # the nominal name is unchanged; other overrides (or the same in another order) another name
    assert default_path("model-5lb-drop") == default_path("model-5lb-drop", ()) == \
        Path("recordings") / "model-5lb-drop.rrd"
    assert default_path("model-5lb-drop", SET) == Path("recordings") / f"model-5lb-drop-{digest}.rrd"
    assert overrides_digest(SET[::-1]) != digest and overrides_digest(SET[:1]) != digest
    assert overrides_digest(()) == ""


def test_the_recording_holds_its_configuration_overrides_command_and_versions(drop_with_overrides):
    path = drop_with_overrides / "recordings" / f"model-5lb-drop-{overrides_digest(SET)}.rrd"
    about = read_about(path)["samara"]
    cfg = tomllib.loads(about["config_toml"])
    assert cfg == load_config("model-5lb", list(SET), fill_derived=False)
    assert cfg["wing"]["span_in"] == 8.0 and cfg["wing"]["tip_mass_lbm"] == 0.11
    assert about["overrides"] == list(SET) and about["overrides_digest"] == overrides_digest(SET)
    assert about["command_line"] == ("samara drop model-5lb --duration 0.3 --json "
                                     "--set wing.span_in=8 --set wing.tip_mass_lbm=0.11")
    for dist in ("mujoco", "rerun-sdk", "numba"):
        assert f"{dist} {metadata.version(dist)}" in about["versions"]
    import samara_mj
    assert about["versions"].startswith(f"samara_mj {samara_mj.__version__}")
    # the reader of the series still reads the recording, and the viewer's name says which one
    s = read_recording(path)
    assert s.recording_name == f"model-5lb drop {overrides_digest(SET)}" and s.n_frames > 0


def test_the_configuration_in_the_recording_runs_the_same_drop(drop_with_overrides, tmp_path):
    path = drop_with_overrides / "recordings" / f"model-5lb-drop-{overrides_digest(SET)}.rrd"
    toml = tmp_path / "again.toml"
    toml.write_text(read_about(path)["samara"]["config_toml"])
    assert load_params(toml) == load_params("model-5lb", list(SET))


def test_the_plots_show_the_steady_state_of_the_same_configuration(drop_with_overrides):
    path = drop_with_overrides / "recordings" / f"model-5lb-drop-{overrides_digest(SET)}.rrd"
    want = steady_state(load_params("model-5lb", list(SET)))
    assert want.converged
    ref = {"sink_rate_ft_s": want.sink_rate / 0.3048, "spin_rate_hz": want.spin_rate / (2 * math.pi),
           "cone_angle_deg": math.degrees(want.cone_angle)}
    s = read_recording(path)
    for key, value in ref.items():
        times, vals = s.series[f"steady_{key}"]
        np.testing.assert_allclose(vals, value, rtol=1e-12)        # a flat line at the value
        np.testing.assert_array_equal(times, s.series[key][0])      # with every sample of it
        assert len(times) == s.n_times > 100
    for group, key in (("sink", "sink_rate_ft_s"), ("spin", "spin_rate_hz"),
                       ("angles", "cone_angle_deg")):                # on the drop's plot of it
        assert f"/series/{group}/steady_{key}" in s.entity_paths
    steady = read_about(path)["steady"]
    assert steady["method"] == "paper" and steady["sink_rate_ft_s"] == pytest.approx(ref["sink_rate_ft_s"])


class _Unsolved:
    converged, method, message = False, "paper", "no lunar rotation: the spin torque never changes sign"
    sink_rate = spin_rate = cone_angle = math.nan


def test_a_steady_state_that_did_not_converge_gives_no_line_and_one_note(tmp_path):
    steady = SteadyReference.of(_Unsolved())
    assert not steady.converged and steady.value("sink_rate_ft_s") is None
    path = tmp_path / "n.rrd"
    with DropRecorder(path, name="n", about=RecordingAbout(config_toml="name = \"n\"\n")) as rec:
        rec.add_steady(steady)
        for i in range(1, 20):
            rec.add_sample(i * 1e-3, sink_rate_ft_s=20.0, spin_rate_hz=3.0, cone_angle_deg=15.0)
    s = read_recording(path)
    assert s.series["sink_rate_ft_s"][1].size == 19
    assert not any(e.startswith("/series/") and "steady" in e for e in s.entity_paths)
    about = read_about(path)
    assert about["samara"]["config_toml"] == 'name = "n"\n' and about["samara"]["overrides"] == []
    note = about["steady"]
    assert set(note) == {"method", "note"} and "did not converge" in note["note"]
    assert _Unsolved.message in note["note"]


def _quats(path, entity):
    """(times ns, quaternions (n, 4) x, y, z, w) of an entity's Transform3D rows."""
    import pyarrow as pa
    from rerun.chunk import RrdReader
    reader = RrdReader(path)
    ts, qs = [], []
    for c in reader.stream(store=reader.recordings()[0]):
        if c.entity_path == entity and not c.is_static:
            rb = c.to_record_batch()
            ts += rb.column("sim_time").cast(pa.int64()).to_pylist()
            qs += [q[0] for q in rb.column("Transform3D:quaternion").to_pylist()]
    order = np.argsort(ts)
    return np.array(ts)[order], np.array(qs, dtype=float)[order]


def _matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_a_view_turns_with_the_centerbody(tmp_path):
    path = tmp_path / "turn.rrd"
    with DropRecorder(path, name="turn") as rec:
        rec.start(state_layout())
        for i in range(1, 301):
            rec.add_state(i * STATE_DT, *state(i * STATE_DT))
    s = read_recording(path)
    main, world = s.blueprint[0], s.blueprint[1]
    assert (main.origin, world.origin) == ("/world/vehicle", "/world")   # the views there were
    turning = [v for v in s.blueprint if v.origin == "/world/vehicle/turning"]
    assert len(turning) == 1 and turning[0].cls == "3D"
    assert turning[0].contents == ("/world/vehicle/**",)                  # the whole vehicle
    t_turn, q_turn = _quats(path, "/world/vehicle/turning")
    t_body, q_body = _quats(path, "/world/vehicle/centerbody")
    assert len(t_turn) == s.n_frames > 20 and np.array_equal(t_turn, t_body)
    for qt, qb in zip(q_turn, q_body):
        assert abs(qt[0]) < 1e-7 and abs(qt[1]) < 1e-7                   # about the vertical only
        seen = _matrix(qt).T @ _matrix(qb)          # the centerbody seen from the turning frame
        assert abs(seen[1, 0]) < 1e-5 and seen[0, 0] > 0.0                # its x axis: no yaw left
    # the synthetic centerbody is turned by psi about z, then coned about its x axis: the
    # turning frame's angle is psi
    psi = 2 * math.pi * (3.0 * t_turn / 1e9 + 0.5 * (t_turn / 1e9) ** 2)
    np.testing.assert_allclose(np.abs(np.sum(q_turn[:, 2:] * np.stack(
        [np.sin(psi / 2), np.cos(psi / 2)], axis=1), axis=1)), 1.0, atol=1e-6)


def test_the_png_draws_the_steady_state_dashed_with_the_difference_at_the_end():
    from samara_mj.sim import export
    from samara_mj.sim.series import SeriesLog
    log = SeriesLog()
    for i in range(1, 101):
        t = i * 0.01
        log.add_sample(t, sink_rate_ft_s=25.0 + 1.0 / t, spin_rate_hz=3.0, cone_angle_deg=20.0 - t)
        if i % 20 == 0:
            log.add_sample(t, mean_sink_rate_ft_s=25.5 + 0.1 * (5 - i // 20))
    steady = SteadyReference(values=(("sink_rate_ft_s", 25.0), ("spin_rate_hz", 3.2),
                                     ("cone_angle_deg", 19.0)), method="paper")
    fig = export.figure(log, title="x", steady=steady)
    sink, spin, cone = fig.axes[:3]
    for ax, ref, end in ((sink, 25.0, 25.5), (spin, 3.2, 3.0), (cone, 19.0, 19.0)):
        dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"
                  and np.allclose(ln.get_ydata(), ref)]
        assert len(dashed) == 1, ax.get_ylabel()
        texts = [t.get_text() for t in ax.texts]
        assert texts == [f"end - steady: {end - ref:+.3g} {export.unit_of(ax_key(ax))}"
                         + (f" ({100 * (end - ref) / ref:+.2f} %)")], texts
    # the end of the sink is its last window mean (what the drop reports), not its last sample
    assert "+0.5 ft/s" in sink.texts[0].get_text()
    plain = export.figure(log, title="x")
    assert not plain.axes[0].texts and not any(
        np.allclose(ln.get_ydata(), 25.0) for ln in plain.axes[0].get_lines())


def ax_key(ax) -> str:
    """The series key of one of the figure's first three axes, by its label."""
    return {"sink rate (ft/s)": "sink_rate_ft_s", "spin rate (Hz)": "spin_rate_hz",
            "cone angle (deg)": "cone_angle_deg"}[ax.get_ylabel()]


def test_a_steady_reference_by_hand_follows_the_samples_of_its_key(tmp_path):
    """add_sample rows: the reference of a key comes at the times the key does, with the samples
    sent after the call (one sent before it has none; a batch of one sends each at once); keys
    without a steady value get no reference."""
    path = tmp_path / "h.rrd"
    with DropRecorder(path, name="h", sample_batch=1) as rec:
        rec.add_sample(0.001, sink_rate_ft_s=30.0)
        rec.add_steady(SteadyReference(values=(("sink_rate_ft_s", 25.0), ("spin_rate_hz", 3.0)),
                                       method="paper"))
        for i in range(2, 12):
            rec.add_sample(i * 1e-3, sink_rate_ft_s=30.0 - i, tip_twist_deg=1.0)
        rec.add_sample(0.02, spin_rate_hz=2.5)
    s = read_recording(path)
    np.testing.assert_allclose(s.series["steady_sink_rate_ft_s"][0], np.arange(2, 12) * 1e-3)
    np.testing.assert_array_equal(s.series["steady_sink_rate_ft_s"][1], 25.0)
    np.testing.assert_allclose(s.series["steady_spin_rate_hz"][0], [0.02])
    assert "steady_cone_angle_deg" not in s.series and "steady_tip_twist_deg" not in s.series
    assert read_about(path)["steady"] == {"method": "paper", "sink_rate_ft_s": 25.0,
                                          "spin_rate_hz": 3.0}
