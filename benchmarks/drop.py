"""Drop speed: bare MuJoCo stepping against a drop with the aerodynamics, with and without
recording.

Run by hand: ``python benchmarks/drop.py [--config NAME] [--repeats N] [--steps N]
[--duration S] [--quick]``. All figures come from one run on this machine, each the median of
``--repeats`` (3); the plain and the recorded drops alternate within each repeat, so a passing
load on the machine hits them alike.

It measures, for the model of CONFIG (default model-5lb) at the drop's RK4 step:
  (a) bare ``mj_step``: RK4 steps per second of the model with no callback, from the release;
  (b) ``mj_step`` with the aerodynamic callback held over the RK4 stages (what a drop installs);
  (c) a drop from release (``run_drop``, default options: until lunar rotation, or ``--duration``
      s of flight): its steps per second and its speed as x real time;
  (d) the same drop recorded with ``DropRecorder`` (the file written to a temporary folder; the
      recorder's open and close counted): the extra wall time in %.
Targets: drop steps/s >= 0.6 x bare steps/s; the model-5lb drop >= 12x real time; recording
adds <= 10 %.
"""
from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import mujoco

from samara_mj.core.config import load_params
from samara_mj.mj import callback
from samara_mj.mj import model as mjmodel
from samara_mj.mj.state import set_lunar_state
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.sim.recording import DropRecorder
from samara_mj.sim.scenarios import release

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script

RATIO_TARGET = 0.6      # drop steps/s over bare steps/s, at least
REALTIME_TARGET = 12.0  # the drop from release, x real time, at least
RECORDING_TARGET = 0.10  # recording's extra wall time, at most



def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def mj_steps_per_second(p, options: DropOptions, steps: int, *, aero: bool) -> float:
    """RK4 steps per wall-clock second of mj_step from the release state (one call of nstep)."""
    m = mjmodel.build_model(p, timestep=options.dt, integrator=options.integrator)
    d = mujoco.MjData(m)
    q0, upflow = release(p, options.scenario, spin=options.spin, sink=options.sink)
    callback.configure(m, d, p, hold=options.aero_hold)
    set_lunar_state(m, d, p, q0, altitude=options.altitude)
    callback.set_wind(d, (0.0, 0.0, upflow))
    mujoco.mj_forward(m, d)
    if not aero:
        t = time.perf_counter()
        mujoco.mj_step(m, d, nstep=steps)
        return steps / (time.perf_counter() - t)
    with callback.installed():
        t = time.perf_counter()
        mujoco.mj_step(m, d, nstep=steps)
        return steps / (time.perf_counter() - t)


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--config", default="model-5lb", help="built-in name or TOML path")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of each figure (median)")
    ap.add_argument("--steps", type=int, default=20000, help="mj_step steps per bare timing")
    ap.add_argument("--duration", type=float, default=None,
                    help="s of flight per drop (default: until lunar rotation, 60 s at most)")
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds: 1 repeat, 2,000 steps, 1 s drops")
    a = ap.parse_args(argv)
    if a.quick:
        a.repeats, a.steps, a.duration = 1, 2000, 1.0
    a.repeats, a.steps = max(1, a.repeats), max(1, a.steps)
    print(machine_line())
    p = load_params(a.config)
    if a.duration is None:
        opts = DropOptions()
        what = "from release until lunar rotation"
    else:  # a fixed flight time: no steadiness test before it ends
        opts = DropOptions(duration=a.duration, min_time=a.duration + 1.0)
        what = f"from release, {a.duration:g} s of flight"
    med = statistics.median
    with tempfile.TemporaryDirectory() as tmp:
        # compile or load numba's cache, import rerun: not timed
        run_drop(p, DropOptions(duration=0.05), progress=False)
        with DropRecorder(Path(tmp) / "warm.rrd", name="warm-up") as rec:
            run_drop(p, DropOptions(duration=0.05), recorder=rec, progress=False)
        mj_steps_per_second(p, opts, 100, aero=True)
        bare = med(mj_steps_per_second(p, opts, a.steps, aero=False) for _ in range(a.repeats))
        held = med(mj_steps_per_second(p, opts, a.steps, aero=True) for _ in range(a.repeats))
        plain, recorded, recorded_loop = [], [], []
        r0 = r1 = None
        for k in range(a.repeats):
            t = time.perf_counter()
            r0 = run_drop(p, opts, progress=False)
            plain.append(time.perf_counter() - t)
            t = time.perf_counter()
            with DropRecorder(Path(tmp) / f"drop{k}.rrd", name=f"bench{k}") as rec:
                r1 = run_drop(p, opts, recorder=rec, progress=False)
            recorded.append(time.perf_counter() - t)
            recorded_loop.append(r1.wall_s)
            size = (Path(tmp) / f"drop{k}.rrd").stat().st_size
    dt = opts.dt
    drop_sps = r0.steps / med(plain)
    rtf = r0.sim_time / med(plain)
    extra = med(recorded) / med(plain) - 1.0
    extra_loop = med(recorded_loop) / med(plain) - 1.0
    print(f"{p.name}, {opts.integrator}, dt {dt:g} s, aerodynamics held over the RK4 stages "
          f"(aero_hold {opts.aero_hold}); medians of {a.repeats}")
    print(f"  bare mj_step (no callback)            {bare:10.0f} steps/s  ({bare * dt:6.1f}x real "
          f"time; {a.steps} steps a timing)")
    print(f"  mj_step + aerodynamics callback       {held:10.0f} steps/s  ({held * dt:6.1f}x real "
          f"time; {held / bare:.2f} of bare)")
    print(f"  drop {what}: {r0.sim_time:.2f} s of flight, {r0.steps} steps, "
          f"{r0.status.value}")
    print(f"    no recording                        {drop_sps:10.0f} steps/s  ({rtf:6.1f}x real "
          f"time; {med(plain):.3f} s wall)")
    print(f"    drop / bare steps/s                 {drop_sps / bare:10.2f}           target >= "
          f"{RATIO_TARGET}: {_met(drop_sps / bare >= RATIO_TARGET)}")
    print(f"    x real time                         {rtf:10.1f}           target >= "
          f"{REALTIME_TARGET:g}x: {_met(rtf >= REALTIME_TARGET)}"
          + ("" if p.name == "model-5lb" and a.duration is None else
             "  (the target is for the model-5lb drop until lunar rotation)"))
    print(f"    recorded (DropRecorder)             {r1.steps / med(recorded):10.0f} steps/s  "
          f"({r1.sim_time / med(recorded):6.1f}x real time; {med(recorded):.3f} s wall with open "
          f"and close, file {size / 1e6:.2f} MB)")
    print(f"    recording adds                      {100 * extra:+9.1f} %          target <= "
          f"+{100 * RECORDING_TARGET:.0f} %: {_met(extra <= RECORDING_TARGET)}  (inside run_drop "
          f"alone {100 * extra_loop:+.1f} %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
