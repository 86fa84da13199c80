"""Cost of recording a drop (samara_mj.sim.recording.DropRecorder), printed, with its target.

Run by hand: ``python benchmarks/recording.py [--sim-s 60] [--sample-dt 2e-3] [--real 5]
[--repeats 3] [--quick]`` (``--quick``: 2 s synthetic, 0.5 s unbatched, a 1 s real drop once; a
few seconds). Target: recording adds at most 10 % to the wall time of a drop of 5 s or more (the
recorder's open and close included; they cost ~15 ms whatever the length).

(a) Synthetic: `--sim-s` seconds of a fake drop's raw states (precomputed, so only the recorder is
    timed), a sample every `--sample-dt` s, fed to ``add_state`` as a drop does. Prints the wall
    time per sample (the copy into the state buffer, and the sends of full buffers), close() (the
    bulk work on the rest: the conversions, the choice of the frames, the scene, the sends; then
    the footer, the check and the rename), the frames, the file size, and
    ``samara_mj.sim.reader.read_recording()`` of it.
(b) For comparison, the unbatched way: one ``rr.log`` per series per sample and one ``rr.log``
    per scene entity per frame, on a short run.
(c) A real ``model-5lb`` drop of ``--real`` s (default 5; 0: skipped), run without and with a
    recorder, alternately, ``--repeats`` times each; prints the best and the median wall times,
    the overhead in %, and whether the target is met.
The first line gives the machine and the load average the figures were taken under (on a loaded
machine, and more so on two cores, the overhead swings by several per cent from run to run).
"""
from __future__ import annotations

import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from samara_mj.core import geometry
from samara_mj.core.config import load_params
from samara_mj.core.layout import O, O_SIZE
from samara_mj.sim.reader import read_recording
from samara_mj.sim.recording import DropRecorder
from samara_mj.sim.series import DropLayout

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script

#: recording adds at most this much to the wall time of a drop of TARGET_SIM_S s or more
OVERHEAD_TARGET = 0.10
TARGET_SIM_S = 5.0
CORDS = ("leading_edge", "trailing_edge", "diagonal_le_te", "diagonal_te_le")


def fake_layout() -> DropLayout:
    """model-5lb's sites and bodies, fake cord springs."""
    p = load_params("model-5lb")
    return DropLayout(nq=14, ntendon=4, tendons=np.arange(4), cord_stiffness=np.full(4, 800.0),
                      cord_rest=np.full(4, 0.3), root_sites=geometry.root_sites(p),
                      tip_sites=geometry.tip_sites(p), body_radius=0.5 * p.body_diameter,
                      body_height=p.body_height, rod_length=p.chord)


def fake_states(n: int, dt: float) -> list[tuple]:
    """n samples of a wing spinning up from 3 Hz, coned 20 deg, sinking at 3 m/s: the arguments
    of add_state, (t, qpos (14,), ten_length (4,), motion (3,), kernel row (O_SIZE,))."""
    out = []
    for i in range(1, n + 1):
        t = i * dt
        spin = 2 * math.pi * (3.0 + 0.05 * t)
        psi = 2 * math.pi * (3.0 * t + 0.025 * t * t)
        cone = math.radians(20.0) + 0.01 * math.sin(t)
        c, s = math.cos(psi / 2), math.sin(psi / 2)
        cc, sc = math.cos(cone / 2), math.sin(cone / 2)
        q = np.array([c * cc, c * sc, s * sc, s * cc])        # about z by psi, then x by cone
        x1 = np.array([0.0, 0.0, 600.0 - 3.0 * t])
        x2 = x1 + np.array([0.2 * math.cos(psi), 0.2 * math.sin(psi), 0.05])
        kernel = np.zeros(O_SIZE)
        kernel[[O.INFLOW, O.FLAP, O.TWIST]] = (0.5, 0.07, -0.03)
        out.append((t, np.concatenate([x1, q, x2, q]), 0.3 + 0.01 * (1 + np.sin(t + np.arange(4))),
                    np.array([3.0, spin, cone]), kernel))
    return out


def synthetic(sim_s, sample_dt, folder):
    n = int(round(sim_s / sample_dt))
    states = fake_states(n, sample_dt)
    path = Path(folder) / "bench.rrd"
    warm = DropRecorder(Path(folder) / "warm.rrd", name="warm-up")   # import rerun, and load
    warm.start(fake_layout())  # the compiled row copy (numba, which a drop has loaded): not timed
    warm.abort()
    clock = time.perf_counter
    t_open = clock()
    rec = DropRecorder(path, name="bench")
    rec.start(fake_layout())
    t_open = clock() - t_open
    a = clock()
    for state in states:
        rec.add_state(*state)
    t_s = clock() - a
    a = clock()
    rec.close()
    t_close = clock() - a
    a = clock()
    s = read_recording(path)
    t_read = clock() - a
    assert s.n_times == n
    print(f"(a) synthetic states, {sim_s:g} s sim time: {n} samples every {sample_dt:g} s, "
          f"{rec.n_frames} frames ({rec.n_frames / sim_s:.0f} a second)")
    print(f"    open (checks, file, blueprint) {t_open * 1e3:8.2f} ms")
    print(f"    per sample (add_state)         {t_s / n * 1e6:8.2f} us   (total {t_s * 1e3:.1f} ms, "
          f"the sends of full buffers included)")
    print(f"    close (the bulk work, sends)   {t_close * 1e3:8.2f} ms")
    print(f"    recording cost per sim second  {(t_open + t_s + t_close) / sim_s * 1e3:8.2f} ms")
    print(f"    file                           {path.stat().st_size / 1e6:8.2f} MB "
          f"({path.stat().st_size / sim_s / 1e3:.0f} kB per sim second)")
    print(f"    read_recording                 {t_read * 1e3:8.1f} ms")


def fake_samples(n, dt):
    out = []
    for i in range(1, n + 1):
        t = i * dt
        v = {"sink_rate_ft_s": 10.0 + math.sin(t), "spin_rate_hz": 3.0 + 0.01 * t,
             "cone_angle_deg": 20.0 + math.cos(t), "flap_angle_deg": 4.0, "tip_twist_deg": -2.0,
             "inflow_ft_s": 1.5}
        for k, c in enumerate(CORDS):
            v[f"tension_{c}_lbf"] = (k + 1) * (1.0 + 0.1 * math.sin(t))
        out.append((t, v))
    return out


def fake_frame(t):
    a = 2 * math.pi * 3.0 * t
    c, s = math.cos(a), math.sin(a)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    x1 = np.array([0.0, 0.0, 600.0 - 3.0 * t])
    x2 = x1 + R @ [0.0, 0.25, 0.05]
    ends = np.stack([np.stack([x1 + R @ [0.05 * k, 0.06, 0.05], x2 + R @ [0.02 * k, 0, 0]]) for k in range(4)])
    return dict(body_pos=x1, body_rot=R, tip_pos=x2, cord_ends=ends, wing_corners=ends[[0, 1, 1, 0], [0, 0, 1, 1]],
                scan_point=np.array([x1[0] + 1.0, x1[1], 0.0]))


def unbatched(sample_dt, rate, folder, sim_s=2.0):
    import rerun as rr
    n = int(round(sim_s / sample_dt))
    samples = fake_samples(n, sample_dt)
    rec = rr.RecordingStream("samara_mj_bench", recording_id="unbatched", send_properties=False)
    rec.set_log_time_enabled(False)
    rec.save(Path(folder) / "unbatched.rrd")
    clock = time.perf_counter
    t_s = t_f = 0.0
    nf = 0
    next_frame = 0.0
    for t, v in samples:
        a = clock()
        rec.set_time("sim_time", duration=t)
        for k, x in v.items():
            rec.log(f"/series/{k}", rr.Scalars(x))
        b = clock()
        t_s += b - a
        if t >= next_frame:
            fr = fake_frame(t)
            b = clock()
            rec.log("/world/centerbody", rr.Transform3D(translation=fr["body_pos"], mat3x3=fr["body_rot"]))
            rec.log("/world/tip", rr.Transform3D(translation=fr["tip_pos"], mat3x3=fr["body_rot"]))
            rec.log("/world/cords", rr.LineStrips3D(fr["cord_ends"], colors=[(255, 0, 0)] * 4))
            rec.log("/world/wing", rr.Mesh3D(vertex_positions=fr["wing_corners"], triangle_indices=[[0, 1, 2], [0, 2, 3]]))
            rec.log("/world/sensor_ray", rr.LineStrips3D([[fr["body_pos"], fr["scan_point"]]]))
            t_f += clock() - b
            nf += 1
            next_frame += 1.0 / rate
    a = clock()
    rec.flush()
    rec.disconnect()
    t_close = clock() - a
    print(f"(b) unbatched rr.log, {sim_s:g} s sim time: per sample {t_s / n * 1e6:.1f} us "
          f"(one rr.log per series), per frame {t_f / nf * 1e6:.1f} us (5 rr.log, {rate:g} frames "
          f"a second), flush+close {t_close * 1e3:.1f} ms")


def real(sim_s, folder, repeats=3):
    from samara_mj.sim.drop import DropOptions, run_drop
    p = load_params("model-5lb")
    opts = DropOptions(duration=sim_s, min_time=1e9)             # the whole sim_s, never steady
    run_drop(p, DropOptions(duration=0.1), progress=False)       # compile / warm caches
    with DropRecorder(Path(folder) / "warm.rrd", name="warm-up") as rec:   # import rerun
        run_drop(p, DropOptions(duration=0.1), recorder=rec, progress=False)
    plain, recorded = [], []
    for k in range(repeats):
        t0 = time.perf_counter()
        run_drop(p, opts, progress=False)
        plain.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        with DropRecorder(Path(folder) / f"real{k}.rrd", name="model-5lb") as rec:
            run_drop(p, opts, progress=False, recorder=rec)
        recorded.append(time.perf_counter() - t0)
    a, b = min(plain), min(recorded)
    over = b / a - 1.0
    if sim_s >= TARGET_SIM_S:
        verdict = "met" if over <= OVERHEAD_TARGET else "NOT met"
    else:   # the open and the close (~15 ms) weigh more on a short drop
        verdict = f"not judged on a drop shorter than {TARGET_SIM_S:g} s"
    print(f"(c) real model-5lb drop, {sim_s:g} s sim time (dt {opts.dt:g} s, a sample every "
          f"{opts.sample_dt:g} s, {rec.n_frames} frames), the recorder's open and close included:")
    print(f"    plain {a:.3f} s, recorded {b:.3f} s, {100 * over:+.0f} % (best of {repeats}; target "
          f"at most +{100 * OVERHEAD_TARGET:.0f} %: {verdict})")
    if repeats > 1:
        ma, mb = statistics.median(plain), statistics.median(recorded)
        print(f"    medians: plain {ma:.3f} s, recorded {mb:.3f} s, {100 * (mb / ma - 1):+.0f} %")


def main(argv=None):
    ap = parser(__doc__)
    ap.add_argument("--sim-s", type=float, default=60.0, help="s of synthetic drop states")
    ap.add_argument("--sample-dt", type=float, default=2e-3,
                    help="s between samples (a drop's default, DropOptions.sample_dt)")
    ap.add_argument("--rate", type=float, default=60.0,
                    help="scene frames per sim second of the unbatched comparison (b), Hz")
    ap.add_argument("--real", type=float, default=5.0, metavar="S",
                    help="s of the real model-5lb drop timed without and with a recorder (0: none)")
    ap.add_argument("--repeats", type=int, default=3, help="timings of each in (c); the best is the figure")
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds: 2 s synthetic, 0.5 s unbatched, a 1 s real drop once")
    args = ap.parse_args(argv)
    unbatched_s = 2.0
    if args.quick:
        args.sim_s, args.real, unbatched_s, args.repeats = 2.0, 1.0, 0.5, 1
    import rerun
    print(machine_line(rerun_sdk=rerun.__version__, numpy=np.__version__))
    with tempfile.TemporaryDirectory() as d:
        synthetic(args.sim_s, args.sample_dt, d)
        unbatched(args.sample_dt, args.rate, d, sim_s=unbatched_s)
        if args.real > 0:
            real(args.real, d, max(1, args.repeats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
