"""The drop's time step: what a longer RK4 step would save, and what it would cost in accuracy.

Run by hand: ``python benchmarks/time_step.py [--configs NAME ...] [--steps DT ...] [--quick]``
(``--quick``: model-5lb, two steps, 1 s of flight each: a few seconds, no lunar rotation). For each
configuration (default model-5lb and model-1.5lb, whose cords are the stiffest) it drops the wing
from release at each RK4 step (default 2e-4, the drop's step, then 2.5e-4 and 3e-4 s) until lunar
rotation, and prints the outcome, the wall time, x real time, and how far the drop's lunar
rotation lies from the steady Newton's (``steady_state``): sink, spin and cone, and whether sink
and spin agree with it within AGREEMENT.
"""
from __future__ import annotations

import math

from samara_mj.core import units
from samara_mj.core.config import load_params
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.steady import steady_state

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script

#: the largest relative difference of sink and spin from the Newton's that a step may leave
AGREEMENT = 1e-3


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--configs", nargs="+", default=["model-5lb", "model-1.5lb"],
                    help="built-in names or TOML paths")
    ap.add_argument("--steps", nargs="+", type=float, default=[2e-4, 2.5e-4, 3e-4],
                    help="RK4 steps to compare, s")
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds: model-5lb at two steps, 1 s of flight each")
    a = ap.parse_args(argv)
    duration = None
    if a.quick:
        a.configs, a.steps, duration = ["model-5lb"], a.steps[:2], 1.0
    print(machine_line())
    run_drop(load_params("model-5lb"), DropOptions(duration=0.05), progress=False)  # caches
    for name in a.configs:
        p = load_params(name)
        s = steady_state(p, with_stability=False)
        if not s.converged:
            print(f"{name}: the steady solve did not converge ({s.message}); skipped")
            continue
        print(f"{name}: steady Newton sink {units.m_s_to_ft_s(s.sink_rate):.3f} ft/s, spin "
              f"{units.rad_s_to_hz(s.spin_rate):.3f} Hz, cone {math.degrees(s.cone_angle):.3f} deg")
        print(f"  {'dt s':>8} {'status':>10} {'settled s':>9} {'steps':>7} {'wall s':>7} "
              f"{'x real':>6} | {'sink':>9} {'spin':>9} {'cone deg':>9}  vs the Newton")
        for dt in a.steps:
            opts = DropOptions(dt=dt) if duration is None else DropOptions(dt=dt, duration=duration)
            r = run_drop(p, opts, progress=False)
            if r.converged:
                sink, spin = r.sink_rate / s.sink_rate - 1, r.spin_rate / s.spin_rate - 1
                diff = (f"{sink:+9.1e} {spin:+9.1e} "
                        f"{math.degrees(r.cone_angle - s.cone_angle):+9.4f}")
                worst = max(abs(sink), abs(spin))
                verdict = f"  {'within' if worst <= AGREEMENT else 'NOT within'} {AGREEMENT:g}"
                settled = f"{r.time_to_steady:9.2f}"
            else:
                diff, settled = f"{'-':>9} {'-':>9} {'-':>9}", f"{'-':>9}"
                verdict = f"  ({r.reason or r.status})"
            print(f"  {dt:8.2e} {str(r.status):>10} {settled} {r.steps:7d} {r.wall_s:7.3f} "
                  f"{r.realtime_factor:6.1f} | {diff}{verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
