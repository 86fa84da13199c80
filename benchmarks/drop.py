"""Drop speed: bare MuJoCo stepping against the drop with aerodynamics, with and without recording.

Run by hand: python benchmarks/drop.py [CONFIG]. All figures from one run on this machine.
Targets (issue 3): the drop at least 10x faster than real time at the default step; the
aerodynamics costing no more than 1.5 bare steps; recording adding at most 25 %.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import mujoco

from samara_mj.config import load_params
from samara_mj import model as mjmodel
from samara_mj.sim import callback
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.steady.mujoco_newton import set_lunar_state
from samara_mj.sim.recording import DropRecorder
from samara_mj.steady import steady_state


def steps_per_second(p, q, *, aero: bool, hold: bool, steps: int = 20000, dt: float = 2e-4) -> float:
    m = mjmodel.build_model(p, timestep=dt)
    d = mujoco.MjData(m)
    callback.configure(m, d, p, hold=hold)
    set_lunar_state(m, d, p, q)
    if aero:
        with callback.installed():
            mujoco.mj_step(m, d, nstep=100)
            t = time.perf_counter()
            mujoco.mj_step(m, d, nstep=steps)
            return steps / (time.perf_counter() - t)
    t = time.perf_counter()
    mujoco.mj_step(m, d, nstep=steps)
    return steps / (time.perf_counter() - t)


def main(name: str = "model-5lb") -> None:
    p = load_params(name)
    s = steady_state(p)
    dt = DropOptions().dt
    print(f"{name}, RK4, dt {dt:g} s, from the steady state; steps/s (median of 3)")
    med = lambda f: sorted(f() for _ in range(3))[1]  # noqa: E731
    bare = med(lambda: steps_per_second(p, s.q, aero=False, hold=False))
    staged = med(lambda: steps_per_second(p, s.q, aero=True, hold=False))
    held = med(lambda: steps_per_second(p, s.q, aero=True, hold=True))
    print(f"  bare MuJoCo step                      {bare:10.0f}  ({bare * dt:6.1f}x real time)")
    print(f"  + aerodynamics at every RK4 stage      {staged:10.0f}  ({staged * dt:6.1f}x)  "
          f"aero cost {bare / staged - 1:5.2f} bare steps")
    print(f"  + aerodynamics held over the stages    {held:10.0f}  ({held * dt:6.1f}x)  "
          f"aero cost {bare / held - 1:5.2f} bare steps   target <= 1.5: {'met' if bare / held - 1 <= 1.5 else 'NOT met'}")
    opts = DropOptions(duration=5.0, min_time=1e9)
    r0 = run_drop(p, opts, progress=False)
    with tempfile.TemporaryDirectory() as tmp:
        with DropRecorder(Path(tmp) / "b.rrd", name="bench") as rec:
            r1 = run_drop(p, opts, recorder=rec, progress=False)
    print(f"  drop from release, 5 s, no recording   {r0.steps / r0.wall_time:10.0f}  ({r0.realtime_factor:6.1f}x real time)"
          f"   target >= 10x: {'met' if r0.realtime_factor >= 10 else 'NOT met'}")
    extra = r1.wall_time / r0.wall_time - 1
    print(f"  drop from release, 5 s, recording      {r1.steps / r1.wall_time:10.0f}  ({r1.realtime_factor:6.1f}x)"
          f"   recording adds {100 * extra:4.1f} %   target <= 25 %: {'met' if extra <= 0.25 else 'NOT met'}")


if __name__ == "__main__":
    main(*sys.argv[1:])
