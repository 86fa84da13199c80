"""Drop recordings (.rrd, Rerun 0.41): what is in them, read back; interruption; output errors.

Synthetic runs: 3 s of fake data sampled every 1 ms, scene frames at 24 per revolution of a
3-3.3 Hz spin, a strobe point every whole revolution, values known in closed form, so the
read-back can be checked exactly (the series are stored as float64, the sim time as integer
nanoseconds; the scene as float32).

A drop's raw states (``start``/``add_state``, processed in bulk): 1.2 s of a synthetic spinning,
coning vehicle whose recording must be the one the per-sample path (``add_sample``, ``frame_due``,
``log_frame``, the conversions a drop used to do sample by sample) makes of the same states.
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest

from samara_mj.core.layout import O_SIZE
from samara_mj.sim import recording
from samara_mj.sim.reader import content_digest, read_recording
from samara_mj.sim.recording import (DropRecorder, FramePoses, FrameRule, _Trail, _quats_xyzw,
                                     default_path)

DT = 1e-3
DURATION = 3.0
CORDS = ("leading_edge", "trailing_edge", "diagonal_le_te", "diagonal_te_le")
SERIES = ("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg", "flap_angle_deg", "tip_twist_deg",
          "inflow_ft_s") + tuple(f"tension_{c}_lbf" for c in CORDS)
SCENE = ("/world", "/world/vehicle", "/world/vehicle/centerbody", "/world/vehicle/centerbody/body",
         "/world/vehicle/tip", "/world/vehicle/tip/rod", "/world/vehicle/cords", "/world/vehicle/wing",
         "/world/trail", "/world/scan", "/world/sensor_ray")
STROBE = ("rev_sink_rate_ft_s", "rev_spin_rate_hz", "rev_cone_angle_deg")
FT, LBF = 0.3048, 4.4482216152605


def spin_hz(t: float) -> float:
    """The synthetic spin, Hz (as values(t)["spin_rate_hz"])."""
    return 3.0 + 0.1 * t


def turns(t: float) -> float:
    """Revolutions turned by time t (the integral of spin_hz)."""
    return 3.0 * t + 0.05 * t * t


def revolution_means(k: int) -> dict:
    """The SI means handed to revolution() at the end of the k-th revolution (known values)."""
    return {"sink": (10.0 + k) * FT, "spin": 2 * math.pi * (3.0 + 0.01 * k), "cone": math.radians(20.0 + k)}


def values(t: float) -> dict:
    """The fake series at time t (closed form, so the expected values are exact)."""
    v = {
        "sink_rate_ft_s": 10.0 + 2.0 * math.sin(t),
        "spin_rate_hz": 3.0 + 0.1 * t,
        "cone_angle_deg": 20.0 + t,
        "flap_angle_deg": 5.0 * math.cos(t),
        "tip_twist_deg": -2.0 + 0.5 * t * t,
        "inflow_ft_s": 1.0 / (1.0 + t),
    }
    for k, c in enumerate(CORDS):
        v[f"tension_{c}_lbf"] = (k + 1) * t
    return v


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def scene(t: float) -> dict:
    """A spinning, sinking pair of bodies; the scan misses the ground for t in [1, 1.5)."""
    R = rot_z(2 * math.pi * 3.0 * t)
    x1 = np.array([0.0, 0.0, 10.0 - 3.0 * t])
    x2 = x1 + R @ [0.0, 0.25, 0.05]
    roots = x1 + np.array([[-0.05, 0.06, 0.05], [0.05, 0.06, 0.05]]) @ R.T
    tips = x2 + np.array([[-0.025, 0.0, 0.0], [0.075, 0.0, 0.0]]) @ R.T
    ends = np.array([[roots[0], tips[0]], [roots[1], tips[1]], [roots[0], tips[1]], [roots[1], tips[0]]])
    scan = None if 1.0 <= t < 1.5 else np.array([x1[0] + 0.5, x1[1], 0.0])
    return dict(body_pos=x1, body_rot=R, tip_pos=x2, tip_rot=R, cord_ends=ends,
                cord_tensions=np.array([1.0, 2.0, 0.0, 4.0 * t]),
                wing_corners=np.array([roots[0], roots[1], tips[1], tips[0]]),
                body_radius=0.0635, body_height=0.11, rod_length=0.1016, scan_point=scan)


def frame_args(sc: dict) -> dict:
    """log_frame's arguments for a scene of :func:`scene`: the two bodies' poses as FramePoses."""
    poses = FramePoses(sc["body_pos"], sc["body_rot"], sc["tip_pos"], sc["tip_rot"])
    return dict(poses=poses, **{k: v for k, v in sc.items() if not k.endswith(("_pos", "_rot"))})


def run(path, *, name="synthetic", recording_id="synthetic-1", stop_at=None, exc=None,
        duration=DURATION, **kw) -> DropRecorder:
    """Record a synthetic drop; raise `exc` once t reaches `stop_at` (inside the with block).

    The spin given to frame_due is the synthetic one (rad/s); revolution() comes at each whole
    turn with :func:`revolution_means`."""
    n = int(round(duration / DT))
    done = 0
    with DropRecorder(path, name=name, recording_id=recording_id, **kw) as rec:
        for i in range(1, n + 1):
            t = i * DT
            rec.add_sample(t, **values(t))
            if rec.frame_due(t, 2 * math.pi * spin_hz(t)):
                rec.log_frame(t, **frame_args(scene(t)))
            if int(turns(t)) > done:
                done = int(turns(t))
                rec.revolution(t, **revolution_means(done))
            if stop_at is not None and i == int(round(stop_at / DT)):
                raise exc
    return rec


def sample_part(last: dict) -> dict:
    """The per-sample series of a RecordingSummary.last (the strobe left out)."""
    return {k: v for k, v in last.items() if k in SERIES}


def chunks(path, entity):
    from rerun.chunk import RrdReader
    reader = RrdReader(path)
    return [c.to_record_batch() for c in reader.stream() if c.entity_path == entity and not c.is_static]


def last_row(path, entity, column):
    """The component value of `entity` at its latest sim time."""
    import pyarrow as pa
    best = None
    for rb in chunks(path, entity):
        tn = rb.column("sim_time").cast(pa.int64()).to_numpy()
        i = int(np.argmax(tn))
        if best is None or tn[i] >= best[0]:
            best = (tn[i], rb.column(column)[i].as_py())
    return best


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    path = d / "drop.rrd"
    rec = run(path)
    return path, rec, read_recording(path)


def test_contents_read_back(synthetic):
    path, rec, s = synthetic
    n = int(round(DURATION / DT))
    for e in SCENE:
        assert e in s.entity_paths, e
    for k in SERIES:
        assert recording.series_entity(k) in s.entity_paths
    assert s.n_times == n == rec.n_samples
    assert set(s.series) == set(SERIES) | set(STROBE)
    expected = values(n * DT)
    for k in SERIES:
        times, vals = s.series[k]
        assert len(times) == n
        assert s.last[k] == expected[k]                 # float64 stored: exact
        np.testing.assert_allclose(times, np.arange(1, n + 1) * DT, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(vals, [values(i * DT)[k] for i in range(1, n + 1)])
    assert s.n_frames == rec.n_frames
    assert s.timelines == ("sim_time",)                  # no wall-clock log_time
    assert s.application_id == recording.APPLICATION_ID
    assert s.recording_id == "synthetic-1" and s.recording_name == "synthetic"


def test_blueprint_embedded(synthetic):
    _, _, s = synthetic
    assert s.has_blueprint
    views = {(cls, origin) for cls, origin, _ in s.blueprint_views}
    assert ("3D", "/world") in views and ("3D", "/world/vehicle") in views
    for g in ("sink", "spin", "angles", "tensions", "inflow"):
        assert ("TimeSeries", f"/series/{g}") in views


def test_only_the_final_file(synthetic):
    path, rec, _ = synthetic
    assert sorted(os.listdir(path.parent)) == [path.name]
    assert rec.close() == path                           # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        rec.add_sample(9.0, sink_rate_ft_s=1.0)


def test_scene_read_back(synthetic):
    path, _, summary = synthetic
    t = round(summary.frame_times[-1] / DT) * DT            # the last scene frame
    assert DURATION - t < 1.0 / (20 * spin_hz(DURATION))
    sc = scene(t)
    # the vehicle's frame: the centerbody c.m., world axes; its parts relative to it
    x1 = sc["body_pos"]
    tn, pos = last_row(path, "/world/vehicle", "Transform3D:translation")
    assert tn == round(t * 1e9)
    np.testing.assert_allclose(pos, [x1], rtol=0, atol=1e-6)       # float32
    _, q = last_row(path, "/world/vehicle/centerbody", "Transform3D:quaternion")
    np.testing.assert_allclose(np.abs(np.dot(q[0], _quats_xyzw(sc["body_rot"])[0])), 1.0, atol=1e-6)
    _, tip = last_row(path, "/world/vehicle/tip", "Transform3D:translation")
    np.testing.assert_allclose(tip, [sc["tip_pos"] - x1], rtol=0, atol=1e-6)
    _, strips = last_row(path, "/world/vehicle/cords", "LineStrips3D:strips")
    np.testing.assert_allclose(np.array(strips), sc["cord_ends"] - x1, atol=1e-6)
    _, colors = last_row(path, "/world/vehicle/cords", "LineStrips3D:colors")
    rgba = [((c >> 24) & 255, (c >> 16) & 255, (c >> 8) & 255) for c in colors]
    assert rgba[2] == recording._SLACK_RGB                 # zero tension: slack, grey
    assert rgba[3] == tuple(recording._HIGH_RGB.astype(int))  # the largest tension: red
    assert rgba[0][2] > rgba[0][0]                          # a small tension: blue
    _, verts = last_row(path, "/world/vehicle/wing", "Mesh3D:vertex_positions")
    np.testing.assert_allclose(np.array(verts), sc["wing_corners"] - x1, atol=1e-6)
    _, ray = last_row(path, "/world/sensor_ray", "LineStrips3D:strips")
    np.testing.assert_allclose(np.array(ray[0]), [sc["body_pos"], sc["scan_point"]], atol=1e-6)


def test_trail_is_continuous():
    line = _Trail()
    pts = np.arange(1000 * 3, dtype=np.float32).reshape(1000, 3)
    segments = [line.add(p) for p in pts]
    # the first point has nothing before it; every later one draws the segment from the one
    # before: end to end, the segments are the line through every point, in order
    assert segments[0] is None and all(s is not None for s in segments[1:])
    drawn = np.stack(segments[1:])                     # (999, 2, 3)
    np.testing.assert_array_equal(drawn[:, 0], pts[:-1])
    np.testing.assert_array_equal(drawn[:, 1], pts[1:])


def test_scan_breaks_where_the_boresight_misses():
    line = _Trail()
    got = [line.add(None if p is None else np.array(p, float))
           for p in ([0, 0, 0], [1, 0, 0], None, None, [5, 0, 0], [6, 0, 0], [7, 0, 0])]
    # no segment across the break: the line starts afresh at the first point after it
    assert [g is not None for g in got] == [False, True, False, False, False, True, True]
    np.testing.assert_array_equal(got[1], [[0, 0, 0], [1, 0, 0]])
    np.testing.assert_array_equal(got[5], [[5, 0, 0], [6, 0, 0]])


@pytest.mark.parametrize("miss", [0.0, 0.02, 0.4], ids=["unbroken", "few-breaks", "many-breaks"])
def test_trail_in_batches_is_the_trail_point_by_point(miss):
    rng = np.random.default_rng(7)
    for _ in range(30):
        m = int(rng.integers(1, 500))
        pts = rng.normal(size=(m, 3)).astype(np.float32).astype(float)
        gap = rng.random(m) < miss
        pts[gap] = np.nan
        ref = _Trail()
        want = [ref.add(None if gap[i] else pts[i]) for i in range(m)]
        line, got, i = _Trail(), [], 0
        while i < m:                      # batches of any size: the last point carries over
            k = int(rng.integers(1, 80))
            has, segments = line.add_many(pts[i:i + k])
            it = iter(segments)
            got += [next(it) if h else None for h in has]
            i += k
        assert len(got) == m
        for a, b in zip(want, got):
            assert (a is None) == (b is None)
            if a is not None:
                np.testing.assert_array_equal(a, b)


def test_quaternions_match_rotations():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(200, 3, 3))
    Q, _ = np.linalg.qr(A)
    Q *= np.sign(np.linalg.det(Q))[:, None, None]
    Q = np.concatenate([Q, [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]),
                            np.diag([-1.0, -1.0, 1.0]), np.eye(3)]])
    q = _quats_xyzw(Q)
    x, y, z, w = q.T
    R = np.empty_like(Q)
    R[:, 0] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], 1)
    R[:, 1] = np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], 1)
    R[:, 2] = np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], 1)
    np.testing.assert_allclose(R, Q, atol=1e-12)


@pytest.mark.parametrize("exc", [KeyboardInterrupt(), RuntimeError("the simulation blew up")],
                         ids=["ctrl-c", "fault"])
def test_interrupted_run_keeps_what_ran(tmp_path, exc):
    path = tmp_path / "stopped.rrd"
    with pytest.raises(type(exc)):
        run(path, stop_at=1.5, exc=exc)
    assert sorted(os.listdir(tmp_path)) == [path.name]   # no temporary file left
    s = read_recording(path)
    n = int(round(1.5 / DT))
    assert s.n_times == n
    assert sample_part(s.last) == values(n * DT)
    assert all(len(s.series[k][0]) == n for k in SERIES)
    assert s.n_frames == np.count_nonzero(s.frame_times <= 1.5) > 20 * turns(1.5) and s.has_blueprint
    assert len(s.series["rev_spin_rate_hz"][0]) == int(turns(1.5))   # the strobe up to the stop


_CTRL_C = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[2])
    import test_recording as T
    T.run(sys.argv[1], duration=3600.0)
""")


@pytest.mark.slow  # a fresh process (or several): seconds each
def test_real_ctrl_c(tmp_path):
    """SIGINT to a recording process: the file is complete and readable, nothing else is left."""
    import signal
    import time
    from .test_reliability import default_stop_signals
    from .test_reliability_signals import _cpu_seconds

    path = tmp_path / "sigint.rrd"
    # SIGINT at its default in the child, whatever the runner has (a background job ignores it)
    proc = subprocess.Popen([sys.executable, "-c", _CTRL_C, str(path), str(Path(__file__).parent)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_stop_signals)
    try:
        deadline = time.monotonic() + 60  # (bounds the waits only)
        while not any(n.endswith(".part") for n in os.listdir(tmp_path)):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        # at work: a second of processor time into its recording (not a pause: the same work
        # however loaded the machine is)
        start = _cpu_seconds([proc.pid])
        while _cpu_seconds([proc.pid]) < start + 1.0:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline + 60
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0 and "KeyboardInterrupt" in err
    assert sorted(os.listdir(tmp_path)) == [path.name]
    s = read_recording(path)
    assert s.n_times > 0 and s.has_blueprint
    lengths = {len(s.series[k][0]) for k in SERIES}
    assert lengths == {s.n_times}                            # every series up to the same sample
    i = round(s.series["sink_rate_ft_s"][0][-1] / DT)           # the last sample's index
    assert s.n_times == i and sample_part(s.last) == values(i * DT)


def test_abort_leaves_no_file(tmp_path):
    rec = DropRecorder(tmp_path / "x.rrd", name="x")
    rec.add_sample(0.001, sink_rate_ft_s=1.0)
    assert len(os.listdir(tmp_path)) == 1                 # the temporary file, hidden
    assert os.listdir(tmp_path)[0].startswith(".x.rrd.")
    rec.abort()
    rec.abort()
    assert os.listdir(tmp_path) == []
    with pytest.raises(OSError, match="not written"):
        rec.close()


def test_stale_temporary_file_removed(tmp_path):
    """A temporary file of a killed process (kill -9 leaves one) is removed by the next run."""
    stale = tmp_path / ".x.rrd.999999999.part"              # no such process
    stale.write_bytes(b"partial")
    other = tmp_path / ".y.rrd.999999999.part"              # another output's: left alone
    other.write_bytes(b"partial")
    with DropRecorder(tmp_path / "x.rrd", name="x"):
        pass
    assert sorted(os.listdir(tmp_path)) == [".y.rrd.999999999.part", "x.rrd"]


def test_failure_while_finishing_leaves_no_file(tmp_path, monkeypatch):
    """A write that fails at the end (e.g. a full disk) leaves no file, and says so."""
    def broken(path, recording_id):
        raise RuntimeError("Failed to write: No space left on device (os error 28)")
    monkeypatch.setattr(recording, "_validate_rrd", broken)
    path = tmp_path / "full.rrd"
    with pytest.raises(OSError, match=r"full\.rrd.*No space left"):
        run(path, duration=0.1)
    assert os.listdir(tmp_path) == []


_FILE_LIMIT = textwrap.dedent("""
    import resource, signal, sys
    sys.path.insert(0, sys.argv[2])
    import test_recording as T
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)     # writes past the limit fail with EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
    try:
        T.run(sys.argv[1], duration=3.0)
    except OSError as e:
        print("REFUSED", e)
    else:
        print("WROTE")
""")


def test_write_error_leaves_no_file(tmp_path):
    """A real write failure (a file-size limit, as a full disk): an OSError and no file at all."""
    resource = pytest.importorskip("resource")
    if not hasattr(resource, "RLIMIT_FSIZE"):
        pytest.skip("no file-size limit on this platform")
    path = tmp_path / "big.rrd"
    out = subprocess.run([sys.executable, "-c", _FILE_LIMIT, str(path), str(Path(__file__).parent)],
                         capture_output=True, text=True, timeout=120)
    line = out.stdout.strip()
    assert line.startswith("REFUSED") and str(path) in line, (out.stdout, out.stderr[-2000:])
    assert os.listdir(tmp_path) == []


def test_truncated_file_is_refused(synthetic, tmp_path):
    path, _, _ = synthetic
    data = path.read_bytes()
    for n in (len(data) - 10, len(data) // 2):
        cut = tmp_path / "cut.rrd"
        cut.write_bytes(data[:n])
        with pytest.raises(Exception):
            recording._validate_rrd(cut, "synthetic-1")
    recording._validate_rrd(path, "synthetic-1")


def test_missing_directory_refused_before_writing(tmp_path):
    path = tmp_path / "no" / "such" / "dir" / "drop.rrd"
    with pytest.raises(FileNotFoundError) as e:
        DropRecorder(path, name="x")
    msg = str(e.value)
    assert str(path) in msg and "does not exist" in msg and "\n" not in msg
    assert os.listdir(tmp_path) == []


_READ_ONLY = textwrap.dedent("""
    import sys
    from samara_mj.sim.recording import DropRecorder
    try:
        DropRecorder(sys.argv[1], name="x")
    except PermissionError as e:
        print("REFUSED", e)
    else:
        print("WROTE")
""")


def test_read_only_directory_refused_before_writing(tmp_path):
    ro = Path(tempfile.mkdtemp(prefix="samara-ro-"))
    try:
        path = ro / "drop.rrd"
        os.chmod(ro, 0o555)
        if os.access(ro, os.W_OK):
            # root ignores the mode: ask again as an unprivileged user, if there is one
            if not hasattr(os, "geteuid") or os.geteuid() != 0:
                pytest.skip("the directory stays writable")
            try:
                out = subprocess.run([sys.executable, "-c", _READ_ONLY, str(path)], user=65534,
                                     group=65534, capture_output=True, text=True, timeout=120,
                                     cwd="/", env={**os.environ, "HOME": str(ro)})
            except (OSError, subprocess.SubprocessError) as e:
                pytest.skip(f"cannot run as an unprivileged user: {e}")
            if "REFUSED" not in out.stdout and "WROTE" not in out.stdout:
                pytest.skip(f"the unprivileged check did not run: {out.stderr.strip()[-300:]}")
            line = out.stdout.strip()
        else:
            with pytest.raises(PermissionError) as e:
                DropRecorder(path, name="x")
            line = f"REFUSED {e.value}"
        assert line.startswith("REFUSED"), line
        assert str(path) in line and "not writable" in line and "\n" not in line
        assert os.listdir(ro) == []
    finally:
        os.chmod(ro, 0o755)
        shutil.rmtree(ro, ignore_errors=True)


def test_unwritable_directory_message(tmp_path, monkeypatch):
    """The refusal itself (also where the real check above cannot run, e.g. as root)."""
    real = os.access
    monkeypatch.setattr(recording.os, "access",
                        lambda p, mode: False if Path(p) == tmp_path else real(p, mode))
    with pytest.raises(PermissionError, match=f"{tmp_path / 'drop.rrd'}.*not writable"):
        DropRecorder(tmp_path / "drop.rrd", name="x")
    assert os.listdir(tmp_path) == []


def test_file_that_cannot_be_created(tmp_path):
    """The SDK's own failure to create the file becomes one OSError naming the path."""
    path = tmp_path / "drop.rrd"
    (tmp_path / f".drop.rrd.{os.getpid()}.part").mkdir()     # the temporary name is taken
    with pytest.raises(OSError) as e:
        DropRecorder(path, name="x")
    assert str(path) in str(e.value) and "\n" not in str(e.value)
    assert not path.exists()


def test_default_path_creates_recordings_dir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert default_path("model-5lb") == Path("recordings") / "model-5lb.rrd"
    assert default_path("a b/c") == Path("recordings") / "a_b_c.rrd"
    with DropRecorder(None, name="model-5lb") as rec:
        rec.add_sample(0.001, sink_rate_ft_s=1.0)
    assert rec.path_written == Path("recordings") / "model-5lb.rrd"
    assert (tmp_path / "recordings" / "model-5lb.rrd").is_file()
    assert read_recording(rec.path_written).last == {"sink_rate_ft_s": 1.0}
    shutil.rmtree(tmp_path / "recordings")
    with DropRecorder(default_path("b"), name="b"):          # as the command line does
        pass
    assert (tmp_path / "recordings" / "b.rrd").is_file()


def test_bad_series_key_refused(tmp_path):
    with DropRecorder(tmp_path / "k.rrd", name="k") as rec:
        with pytest.raises(ValueError, match="series key"):
            rec.add_sample(0.001, **{"sink rate": 1.0})
        with pytest.raises(TypeError, match="not a number"):
            rec.add_sample(0.001, sink_rate_ft_s="fast")


def test_bad_value_later_keeps_the_recording(tmp_path):
    """A non-number under a known key fails its batch, naming it; what was sent before is kept."""
    path = tmp_path / "v.rrd"
    with pytest.raises(TypeError, match=r"'spin_rate_hz' at t = 0.003 s"):
        with DropRecorder(path, name="v", sample_batch=2) as rec:
            rec.add_sample(0.001, spin_rate_hz=1.0)
            rec.add_sample(0.002, spin_rate_hz=2.0)          # a batch, sent
            rec.add_sample(0.003, spin_rate_hz="fast")
            rec.add_sample(0.004, spin_rate_hz=4.0)
    s = read_recording(path)
    assert s.n_times == 2 and s.last == {"spin_rate_hz": 2.0}


def test_same_run_same_recording(tmp_path, synthetic):
    """Same inputs and recording id: the same decoded recording (not the same bytes; see below)."""
    path, _, _ = synthetic
    again = tmp_path / "again.rrd"
    run(again)
    assert content_digest(again) == content_digest(path)
    a, b = read_recording(path), read_recording(again)
    assert a.entity_paths == b.entity_paths and a.last == b.last and a.n_times == b.n_times
    # Byte identity does not hold with Rerun 0.41: row and chunk ids are TUIDs (wall-clock ns +
    # random counter) and the embedded blueprint store has a random id and view UUIDs.
    other = tmp_path / "other.rrd"
    run(other, duration=1.0)
    assert content_digest(other) != content_digest(path)


# --- watching a drop: the blueprint, the frame rate against the spin, the strobe -----------------

def static_names(path, entity):
    """The series name logged (static) for a series entity (SeriesLines or SeriesPoints)."""
    from rerun.chunk import RrdReader
    for c in RrdReader(path).stream():
        if c.entity_path == entity and c.is_static:
            rb = c.to_record_batch()
            for col in ("SeriesLines:names", "SeriesPoints:names"):
                if col in rb.schema.names:
                    return rb.column(col).to_pylist()[-1]
    return None


def test_main_view_follows_the_vehicle_and_a_world_view_shows_trail_and_scan(synthetic):
    _, _, s = synthetic
    main, world = s.blueprint[0], s.blueprint[1]
    # the first (largest) view: origin on the entity that moves with the centerbody
    assert (main.cls, main.origin, main.contents) == ("3D", "/world/vehicle", ("$origin/**",))
    assert (world.cls, world.origin) == ("3D", "/world")
    assert {"/world/vehicle", "/world/trail", "/world/scan"} <= set(s.entity_paths)
    assert not any(e.startswith("/world/vehicle/trail") or e.startswith("/world/vehicle/scan")
                   for e in s.entity_paths)            # trail and scan stay out of the main view
    # the world view draws every segment of the trail and the scan logged from the release up
    # to the time cursor (the line grown so far); its other entities, and the main view, show
    # their latest value
    whole = (("sim_time", None, ("cursor", 0)),)        # (timeline, start: unbounded, cursor)
    assert world.time_ranges == {"/world/trail": whole, "/world/scan": whole}
    assert main.time_ranges == {}


def test_sink_and_spin_on_separate_plots_with_legends_out_of_the_way(synthetic):
    _, _, s = synthetic
    plots = {v.origin: v for v in s.blueprint if v.cls == "TimeSeries"}
    assert set(plots) == {f"/series/{g}" for g in ("sink", "spin", "angles", "tensions", "inflow")}
    assert recording.series_entity("sink_rate_ft_s").startswith("/series/sink/")
    assert recording.series_entity("spin_rate_hz").startswith("/series/spin/")
    assert recording.series_entity("mean_spin_rate_hz").startswith("/series/spin/")
    for v in plots.values():
        assert v.legend == ("RightBottom", True), v
    # the strobe is drawn on the plot of its own unit
    assert plots["/series/sink"].contents == ("$origin/**", "/series/strobe/rev_sink_rate_ft_s")
    assert plots["/series/spin"].contents == ("$origin/**", "/series/strobe/rev_spin_rate_hz")
    assert plots["/series/angles"].contents == ("$origin/**", "/series/strobe/rev_cone_angle_deg")
    assert "(ft/s)" in plots["/series/sink"].name and "(Hz)" in plots["/series/spin"].name


def test_every_series_is_named_with_its_unit(synthetic):
    path, _, _ = synthetic
    units = (("_ft_s", "[ft/s]"), ("_hz", "[Hz]"), ("_deg", "[deg]"), ("_lbf", "[lbf]"))
    for key in SERIES + STROBE:
        name = static_names(path, recording.series_entity(key))
        assert name is not None, key
        name = name[0] if isinstance(name, list) else name
        unit = next(u for suffix, u in units if key.endswith(suffix))
        assert unit in name, (key, name)


def test_frames_keep_up_with_the_spin(synthetic):
    _, _, s = synthetic
    ft = s.frame_times
    # every gap between frames is at most a twentieth of a revolution (plus the sample step)
    gaps = np.diff(ft) * np.array([spin_hz(t) for t in ft[:-1]])
    assert gaps.max() <= 1.0 / 20.0 + DT * spin_hz(DURATION), gaps.max()
    # and every whole revolution holds at least 20 frames (24 asked for)
    ends = [0.0] + list(s.series["rev_spin_rate_hz"][0])
    counts = np.diff(np.searchsorted(ft, ends, side="right"))
    assert len(counts) == int(turns(DURATION)) and counts.min() >= 20 and counts.max() <= 26


def test_frame_rate_follows_the_spin_between_a_floor_and_a_cap(tmp_path):
    with DropRecorder(tmp_path / "r.rrd", name="r", frames=FrameRule(display_rate_hz=30.0,
                      frames_per_revolution=24, max_frame_rate_hz=600.0)) as rec:
        assert rec.frame_rate(0.0) == 30.0                       # a slow start: the floor
        assert rec.frame_rate(2 * math.pi * 10.0) == pytest.approx(240.0)
        assert rec.frame_rate(2 * math.pi * 100.0) == 600.0      # the cap
        n, dt = 0, 2e-3                                          # a drop's sample step
        for i in range(1, 501):                                  # 1 s at 15.4 Hz
            t = i * dt
            if rec.frame_due(t, -2 * math.pi * 13.9):           # the sign does not matter
                rec.log_frame(t, **frame_args(scene(t)))
                n += 1
        assert abs(n - 24 * 13.9) <= 2                           # 24 a revolution, on average
        assert rec.max_spin == pytest.approx(2 * math.pi * 13.9)
    for bad in (dict(frames_per_revolution=10), dict(display_rate_hz=0.0),
                dict(max_frame_rate_hz=10.0), dict(frames_per_revolution=math.nan)):
        with pytest.raises(ValueError):
            DropRecorder(tmp_path / "bad.rrd", name="bad", frames=FrameRule(**bad))


def test_strobe_series_one_point_per_revolution(synthetic):
    _, rec, s = synthetic
    n = int(turns(DURATION))
    assert rec.n_revolutions == n
    t, sink = s.series["rev_sink_rate_ft_s"]
    _, spin = s.series["rev_spin_rate_hz"]
    _, cone = s.series["rev_cone_angle_deg"]
    assert len(t) == n
    k = np.arange(1, n + 1)
    np.testing.assert_allclose(sink, 10.0 + k, rtol=1e-12)       # ft/s
    np.testing.assert_allclose(spin, 3.0 + 0.01 * k, rtol=1e-12)  # Hz
    np.testing.assert_allclose(cone, 20.0 + k, rtol=1e-12)       # deg
    # each at the end of its revolution (the first sample past the whole turn)
    np.testing.assert_allclose([turns(x) for x in t], k, atol=spin_hz(DURATION) * DT + 1e-9)
    assert "[ft/s]" in str(static_names(synthetic[0], "/series/strobe/rev_sink_rate_ft_s"))


def test_vehicle_view_camera_is_set_from_the_wing_size(tmp_path):
    path = tmp_path / "eye.rrd"
    with DropRecorder(path, name="eye", vehicle_size_m=0.25) as rec:
        rec.add_sample(0.001, sink_rate_ft_s=1.0)
    main = read_recording(path).blueprint[0]
    assert main.origin == "/world/vehicle"
    np.testing.assert_allclose(main.eye["position"], [0.55, -0.55, 0.35], rtol=1e-6)
    np.testing.assert_allclose(main.eye["look_target"], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(main.eye["eye_up"], [0.0, 0.0, 1.0])


def test_digest_does_not_depend_on_the_recording_id(tmp_path):
    a, b = tmp_path / "a.rrd", tmp_path / "b.rrd"
    run(a, recording_id="model-5lb-drop-20250101T000000-aaaaaa", duration=0.5)
    run(b, recording_id="model-5lb-drop-20250101T000001-bbbbbb", duration=0.5)
    assert read_recording(a).recording_id != read_recording(b).recording_id
    assert content_digest(a) == content_digest(b)


# --- a drop's raw states (add_state): the same recording, made in bulk ----------------------------

KERNEL_AT = 5          # where the kernel's output row starts in the synthetic userdata
STATE_DT = 2e-3        # a drop's sample step


def state_layout(cant: float = 0.3):
    from samara_mj.sim.series import DropLayout
    return DropLayout(
        nq=14, ntendon=4, tendons=np.array([2, 0, 3, 1]),
        cord_stiffness=np.array([900.0, 800.0, 700.0, 600.0]), cord_rest=np.array([0.30, 0.31, 0.32, 0.33]),
        root_sites=np.array([[-0.05, 0.06, 0.05], [0.05, 0.06, 0.05]]),
        tip_sites=np.array([[0.0, 0.0, -0.025], [0.0, 0.0, 0.075]]),
        body_radius=0.0635, body_height=0.11, rod_length=0.1016, scan_cant=cant,
        kernel_offset=KERNEL_AT)


def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def state(t: float):
    """A synthetic raw state at time t: (qpos (14,), ten_length (4,), motion (3,), userdata).

    The centerbody spins at 3-4 Hz about z, tilted by the cone; from 0.5 s to 0.6 s it tilts past
    the horizontal, so the canted boresight misses the ground (the scan breaks). The quaternions
    are not normalised (as MuJoCo's may drift), one cord is slack from 0.4 s on."""
    spin = 2 * math.pi * (3.0 + t)
    psi = 2 * math.pi * (3.0 * t + 0.5 * t * t)
    cone = 1.9 if 0.5 <= t < 0.6 else 0.3 + 0.1 * math.sin(5 * t)
    q1 = quat_mul([math.cos(psi / 2), 0, 0, math.sin(psi / 2)],
                  [math.cos(cone / 2), math.sin(cone / 2), 0, 0])
    q2 = quat_mul(q1, [math.cos(0.2), 0, math.sin(0.2), 0])
    x1 = np.array([0.1 * t, -0.2 * t, 600.0 - 3.0 * t])
    x2 = x1 + np.array([0.2 * math.cos(psi), 0.2 * math.sin(psi), 0.05])
    qpos = np.concatenate([x1, 1.001 * q1, x2, 0.999 * q2])
    lengths = np.array([0.32 + 0.01 * math.sin(t), 0.30 + 0.02 * t, 0.33 + 0.001 * t,
                        0.29 if t >= 0.4 else 0.34])
    motion = np.array([10.0 * FT + math.sin(t), spin, cone])
    userdata = np.full(KERNEL_AT + O_SIZE + 3, np.nan)
    userdata[KERNEL_AT:KERNEL_AT + O_SIZE] = np.arange(O_SIZE) * 0.01 + t
    return qpos, lengths, motion, userdata


def by_hand(rec, layout, t, qpos, lengths, motion, userdata):
    """What a drop did before add_state, sample by sample (the reference): the series converted
    in Python, frame_due with the spin, the frame's geometry from MuJoCo's quaternion-to-matrix."""
    from samara_mj.core import geometry, units
    from samara_mj.core.layout import O
    from samara_mj.mj import model as mjmodel
    tensions = layout.cord_stiffness * np.maximum(lengths[layout.tendons] - layout.cord_rest, 0.0)
    k = userdata[layout.kernel_offset:]
    values = {"sink_rate_ft_s": units.m_s_to_ft_s(motion[0]), "spin_rate_hz": units.rad_s_to_hz(motion[1]),
              "cone_angle_deg": math.degrees(motion[2]), "flap_angle_deg": math.degrees(k[O.FLAP]),
              "tip_twist_deg": math.degrees(k[O.TWIST]), "inflow_ft_s": units.m_s_to_ft_s(k[O.INFLOW])}
    for name, ten in zip(geometry.CORD_NAMES, tensions):
        values[f"tension_{name}_lbf"] = units.n_to_lbf(ten)
    rec.add_sample(t, **values)
    if not rec.frame_due(t, motion[1]):
        return
    x1, R1 = qpos[0:3], mjmodel.matrix_from_quat(qpos[3:7])
    x2, R2 = qpos[7:10], mjmodel.matrix_from_quat(qpos[10:14])
    roots = x1 + layout.root_sites @ R1.T
    tips = x2 + layout.tip_sites @ R2.T
    axis = -(math.cos(layout.scan_cant) * R1[:, 2] + math.sin(layout.scan_cant) * R1[:, 1])
    scan = None if axis[2] >= -1e-9 else x1 + (-x1[2] / axis[2]) * axis
    rec.log_frame(t, poses=FramePoses(x1, R1, x2, R2),
                  cord_ends=np.array([[roots[r], tips[c]] for _, r, c in geometry.CORDS]),
                  cord_tensions=tensions, wing_corners=np.array([roots[0], roots[1], tips[1], tips[0]]),
                  body_radius=layout.body_radius, body_height=layout.body_height,
                  rod_length=layout.rod_length, scan_point=scan)


def entity_rows(path) -> dict:
    """entity -> component -> [(t ns, value)] in time order (static rows at t = -1)."""
    import pyarrow as pa
    from rerun.chunk import RrdReader
    reader = RrdReader(path)
    out: dict = {}
    for c in reader.stream(store=next(iter(reader.recordings()))):
        rb = c.to_record_batch()
        t = [-1] * rb.num_rows if c.is_static else rb.column("sim_time").cast(pa.int64()).to_pylist()
        for name in rb.schema.names:
            if ":" in name:
                rows = out.setdefault(c.entity_path, {}).setdefault(name, [])
                rows.extend((ti, v) for ti, v in zip(t, rb.column(name).to_pylist()) if v is not None)
    for comps in out.values():
        for rows in comps.values():
            rows.sort(key=lambda r: r[0])
    return out


def flat(v) -> list:
    """A component value (nested lists) as one flat list."""
    return [x for item in v for x in flat(item)] if isinstance(v, (list, tuple)) else [v]


def record_states(path, duration=1.2, batch=8192, cant=0.3):
    layout = state_layout(cant)
    with DropRecorder(path, name="states", sample_batch=batch) as rec:
        rec.start(layout)
        for i in range(1, int(round(duration / STATE_DT)) + 1):
            rec.add_state(i * STATE_DT, *state(i * STATE_DT))
    return rec


def record_by_hand(path, duration=1.2, cant=0.3):
    layout = state_layout(cant)
    with DropRecorder(path, name="states") as rec:
        for i in range(1, int(round(duration / STATE_DT)) + 1):
            by_hand(rec, layout, i * STATE_DT, *state(i * STATE_DT))
    return rec


def test_states_make_the_recording_the_samples_and_frames_made(tmp_path):
    bulk, hand = tmp_path / "bulk.rrd", tmp_path / "hand.rrd"
    a, b = record_states(bulk), record_by_hand(hand)
    assert a.n_samples == b.n_samples == 600 and a.n_frames == b.n_frames > 0
    assert a.max_spin == b.max_spin
    A, B = entity_rows(bulk), entity_rows(hand)
    assert A.keys() == B.keys()
    for entity in A:
        assert A[entity].keys() == B[entity].keys(), entity
        for comp, rows in A[entity].items():
            other = B[entity][comp]
            assert [r[0] for r in rows] == [r[0] for r in other], (entity, comp)   # same times
            if entity.startswith("/series/"):
                assert rows == other, (entity, comp)            # the same float64 numbers
                continue
            for (t, x), (_, y) in zip(rows, other):
                fx, fy = flat(x), flat(y)
                assert len(fx) == len(fy), (entity, comp, t)
                if not all(isinstance(v, float) for v in fx):
                    assert fx == fy, (entity, comp, t)          # colours, labels, indices
                else:   # float32 geometry, got another way (quaternions without the matrix)
                    np.testing.assert_allclose(fx, fy, rtol=0, atol=2e-5, err_msg=f"{entity} {comp} {t}")
    # the scan broke while the boresight pointed up, and the ray was empty then
    rays = A["/world/sensor_ray"]["LineStrips3D:strips"]
    missed = [t for t, strips in rays if not strips]
    assert missed and all(0.5e9 <= t < 0.6e9 + 1 for t in missed)


def test_frames_of_states_do_not_depend_on_the_batches(tmp_path):
    """The frame rule's state carries from batch to batch: a batch of 7 states gives the recording
    one batch of all of them gives (and the frames keep 24 a revolution)."""
    whole, small = tmp_path / "whole.rrd", tmp_path / "small.rrd"
    a, b = record_states(whole), record_states(small, batch=7)
    assert a.n_frames == b.n_frames
    assert content_digest(whole) == content_digest(small)
    s = read_recording(whole)
    assert s.n_frames == a.n_frames and s.n_times == 600
    turns = np.sum([3.0 + i * STATE_DT for i in range(600)]) * STATE_DT
    assert abs(s.n_frames - 24 * turns) <= 3


def test_add_state_needs_a_start_and_an_open_recording(tmp_path):
    rec = DropRecorder(tmp_path / "s.rrd", name="s")
    with pytest.raises(RuntimeError, match="start"):
        rec.add_state(0.002, *state(0.002))
    rec.start(state_layout())
    rec.add_state(0.002, *state(0.002))
    assert rec.n_samples == 1
    rec.close()
    with pytest.raises(RuntimeError, match="closed"):
        rec.add_state(0.004, *state(0.004))
    assert read_recording(tmp_path / "s.rrd").n_frames == 1




def test_trail_seconds_bound_the_world_views_trail_and_scan(tmp_path):
    path = tmp_path / "t.rrd"
    with DropRecorder(path, name="t", trail_s=5.0) as rec:
        rec.start(state_layout())
        for i in range(1, 50):
            rec.add_state(i * STATE_DT, *state(i * STATE_DT))
    world = read_recording(path).blueprint[1]
    back = (("sim_time", ("cursor", -5_000_000_000), ("cursor", 0)),)   # 5 s behind the cursor
    assert world.time_ranges == {"/world/trail": back, "/world/scan": back}
    for bad in (0.0, -1.0, math.nan, math.inf, "5"):
        with pytest.raises(ValueError, match="trail_s"):
            DropRecorder(tmp_path / "u.rrd", name="u", trail_s=bad)


def test_state_buffer_rows_are_the_samples_copied():
    from samara_mj.core.layout import O_SIZE
    from samara_mj.sim.series import StateBuffer
    buf = StateBuffer(3, nq=14, ntendon=4, kernel_offset=5)
    userdata = np.arange(5 + O_SIZE + 2, dtype=float)
    qpos, lengths, motion = np.arange(14.0) + 100, np.arange(4.0) + 200, np.array([1.0, 2.0, 3.0])
    assert not buf.append(0.25, qpos, lengths, motion, userdata)
    # lists (not float arrays) are taken too, converted by numpy
    assert not buf.append(0.5, list(qpos + 1), list(lengths + 1), [4, 5, 6], list(userdata))
    assert buf.n == 2
    np.testing.assert_array_equal(buf.t[:2], [0.25, 0.5])
    np.testing.assert_array_equal(buf.motion[:2], [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(buf.kernel[0], userdata[5:5 + O_SIZE])
    np.testing.assert_array_equal(buf.qpos[1], qpos + 1)
    np.testing.assert_array_equal(buf.lengths[:2], [lengths, lengths + 1])
    # sizes that do not fit the row are refused, naming the shapes, and count no sample
    for bad in ((qpos[:3], lengths, motion, userdata), (qpos, lengths[:3], motion, userdata),
                (qpos, np.arange(5.0), motion, userdata), (qpos, lengths, motion[:2], userdata)):
        with pytest.raises(ValueError, match="shape"):
            buf.append(1.0, *bad)
    with pytest.raises(ValueError, match="kernel"):
        buf.append(1.0, qpos, lengths, motion, userdata[:O_SIZE])
    assert buf.n == 2
    assert buf.append(0.75, qpos, lengths, motion, userdata)   # full now
    buf.grow()
    assert buf.capacity == 6 and buf.n == 3
    np.testing.assert_array_equal(buf.t[:3], [0.25, 0.5, 0.75])
    np.testing.assert_array_equal(buf.qpos[2], qpos)
