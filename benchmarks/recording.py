"""Cost of recording a drop (samara_mj.sim.recording.DropRecorder), printed.

Run by hand: ``python benchmarks/recording.py [--sim-s 60] [--sample-dt 1e-3] [--rate 60] [--real S]``.

(a) Synthetic: `--sim-s` seconds of precomputed fake drop data (so only the recorder is timed),
    a sample every `--sample-dt` s with the ten series of a drop, a scene frame at `--rate` Hz.
    Prints the wall time per sample (add_sample, the batched send_columns included) and per
    frame (log_frame, batched sends included), close() (the final sends, the footer, the check
    and the rename), the file size, and read_recording() of it.
(b) For comparison, the unbatched way: one ``rr.log`` per series per sample and one ``rr.log``
    per scene entity per frame, on a short run.
(c) With ``--real S``: a real ``model-5lb`` drop of S s sim time, run without and with a
    recorder, alternately, 3 times each; prints the median wall times and the difference.
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from samara_mj.sim.recording import DropRecorder, read_recording

CORDS = ("leading_edge", "trailing_edge", "diagonal_le_te", "diagonal_te_le")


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
    return dict(body_pos=x1, body_rot=R, tip_pos=x2, tip_rot=R, cord_ends=ends,
                cord_tensions=np.array([1.0, 2.0, 3.0, 4.0]), wing_corners=ends[[0, 1, 1, 0], [0, 0, 1, 1]],
                body_radius=0.0635, body_height=0.11, rod_length=0.1016,
                scan_point=np.array([x1[0] + 1.0, x1[1], 0.0]))


def synthetic(sim_s, sample_dt, rate, folder):
    n = int(round(sim_s / sample_dt))
    samples = fake_samples(n, sample_dt)
    path = Path(folder) / "bench.rrd"
    t_open = time.perf_counter()
    rec = DropRecorder(path, name="bench", display_rate_hz=rate)
    t_open = time.perf_counter() - t_open
    t_s = t_f = 0.0
    clock = time.perf_counter
    for t, v in samples:
        a = clock()
        rec.add_sample(t, **v)
        due = rec.frame_due(t)
        t_s += clock() - a
        if due:
            fr = fake_frame(t)          # the fake physics is not timed
            b = clock()
            rec.log_frame(t, **fr)
            t_f += clock() - b
    a = clock()
    rec.close()
    t_close = clock() - a
    a = clock()
    s = read_recording(path)
    t_read = clock() - a
    assert s.n_times == n
    print(f"(a) synthetic, {sim_s:g} s sim time: {n} samples every {sample_dt:g} s "
          f"({len(samples[0][1])} series), {rec.n_frames} frames at {rate:g} Hz")
    print(f"    open (checks, file, blueprint) {t_open * 1e3:8.2f} ms")
    print(f"    per sample (with frame_due)    {t_s / n * 1e6:8.2f} us   (total {t_s * 1e3:.1f} ms)")
    print(f"    per frame                      {t_f / rec.n_frames * 1e6:8.2f} us   (total {t_f * 1e3:.1f} ms)")
    print(f"    close                          {t_close * 1e3:8.2f} ms")
    print(f"    recording cost per sim second  {(t_s + t_f) / sim_s * 1e3:8.2f} ms")
    print(f"    file                           {path.stat().st_size / 1e6:8.2f} MB "
          f"({path.stat().st_size / sim_s / 1e3:.0f} kB per sim second)")
    print(f"    read_recording                 {t_read * 1e3:8.1f} ms")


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
            rec.log("/world/tip", rr.Transform3D(translation=fr["tip_pos"], mat3x3=fr["tip_rot"]))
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
          f"(one rr.log per series), per frame {t_f / nf * 1e6:.1f} us (5 rr.log), "
          f"flush+close {t_close * 1e3:.1f} ms")


def real(sim_s, folder):
    from samara_mj.config import load_params
    from samara_mj.sim.drop import DropOptions, run_drop
    p = load_params("model-5lb", [])
    opts = DropOptions(duration=sim_s)
    run_drop(p, DropOptions(duration=0.05), progress=False)      # compile / warm caches
    plain, recorded = [], []
    for k in range(3):
        t0 = time.perf_counter()
        run_drop(p, opts, progress=False)
        plain.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        with DropRecorder(Path(folder) / f"real{k}.rrd", name="model-5lb") as rec:
            run_drop(p, opts, progress=False, recorder=rec)
        recorded.append(time.perf_counter() - t0)
    a, b = statistics.median(plain), statistics.median(recorded)
    print(f"(c) real model-5lb drop, {sim_s:g} s sim time (dt {opts.dt:g} s, samples every "
          f"{opts.sample_dt:g} s): without recorder {a:.3f} s, with {b:.3f} s (median of 3, "
          f"recorder included close): +{(b - a) * 1e3:.0f} ms = {100 * (b - a) / a:+.1f} %")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-s", type=float, default=60.0)
    ap.add_argument("--sample-dt", type=float, default=1e-3)
    ap.add_argument("--rate", type=float, default=60.0)
    ap.add_argument("--real", type=float, default=0.0, metavar="S")
    args = ap.parse_args(argv)
    import rerun
    print(f"python {platform.python_version()}, rerun-sdk {rerun.__version__}, numpy {np.__version__}, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory() as d:
        synthetic(args.sim_s, args.sample_dt, args.rate, d)
        unbatched(args.sample_dt, args.rate, d)
        if args.real > 0:
            real(args.real, d)
    return 0


if __name__ == "__main__":
    sys.exit(main())
