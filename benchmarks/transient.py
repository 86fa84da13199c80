"""The drop's transient against the converged one: what holding the aerodynamics over the RK4
stages, at the drop's step, does to the time to lunar rotation and to the flight modes.

Run by hand: ``python benchmarks/transient.py [--configs NAME ...] [--undamped NAME ...]
[--quick]`` (default the four Table-1 models, and model-5lb again on undamped cords,
``model.cord_damping_ratio=0``; ``--quick``: model-5lb only). For each it drops the wing from
release (default options: RK4 2e-4 s, the aerodynamics held over the stages) and again with the
aerodynamics at every stage at half and a quarter of the step (the reference: the finest), and
prints the time to lunar rotation, x real time, and the rates (1/s) of the two least damped flight
modes (below CORD_HZ: the cords' own modes, hundreds of Hz, which any RK4 step near the drop's
damps, are left to the continuous analysis) from the one-revolution map of each setting's own
dynamics, matched to the continuous modes by frequency modulo the spin; and each setting's
difference from the reference, against the 5 % the drop is held to.
"""
from __future__ import annotations

import math

from samara_mj.core import units
from samara_mj.core.config import load_params
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.steady import steady_branches
from samara_mj.steady.linear import linear_stability
from samara_mj.steady.stability import seen_once_a_revolution, stability

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script

#: modes at or above this frequency (Hz) are the cords'
CORD_HZ = 100.0
#: (label, step s, the aerodynamics held over the RK4 stages)
SETTINGS = (("drop: 2e-4 s, held", 2e-4, True), ("1e-4 s, every stage", 1e-4, False),
            ("5e-5 s, every stage (reference)", 5e-5, False))
#: the largest relative difference from the reference the drop is held to
TOLERANCE = 0.05


def _matched(modes, freq: float, spin_hz: float):
    """The mode of a revolution map seen at `freq` (Hz, true) modulo the spin, or None."""
    seen = seen_once_a_revolution(freq, spin_hz)
    near = [(abs(m.frequency - seen), i) for i, m in enumerate(modes)
            if abs(m.frequency - seen) <= 0.05]
    return modes[min(near)[1]] if near else None


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--configs", nargs="+",
                    default=["model-1.5lb", "model-5lb", "model-8lb", "model-17lb"])
    ap.add_argument("--quick", action="store_true", help="model-5lb only")
    ap.add_argument("--undamped", nargs="*", default=["model-5lb"],
                    help="configurations also run on undamped cords (model.cord_damping_ratio=0)")
    a = ap.parse_args(argv)
    if a.quick:
        a.configs, a.undamped = ["model-5lb"], []
    print(machine_line())
    print("| model | setting | time to lunar rotation s | x real time | mode 1 rate 1/s | "
          "mode 2 rate 1/s | largest difference from the reference |")
    print("|---|---|---:|---:|---:|---:|---:|")
    cases = [(n, []) for n in a.configs] + [(n, ["model.cord_damping_ratio=0"])
                                             for n in a.undamped]
    for name, overrides in cases:
        p = load_params(name, overrides)
        name = name + (" (cords undamped)" if overrides else "")
        s = steady_branches(p, with_stability=False)[0][0]
        spin_hz = units.rad_s_to_hz(s.spin_rate)
        flight = [m for m in linear_stability(p, s).modes if m.frequency < CORD_HZ][:2]
        rows = []
        for label, dt, hold in SETTINGS:
            d = run_drop(p, DropOptions(duration=120.0, dt=dt, aero_hold=hold), progress=False)
            st = stability(p, s, dt=dt, hold=hold)
            rates = []
            for m in flight:
                got = _matched(st.modes, m.frequency, spin_hz)
                rates.append(got.rate if got is not None else math.nan)
            rows.append((label, d.time_to_steady if d.converged else math.nan,
                         d.sim_time / d.wall_s, rates))
        ref = rows[-1]
        for label, t, speed, rates in rows:
            diffs = [abs(t / ref[1] - 1.0)] + [abs(r / q - 1.0) for r, q in zip(rates, ref[3])]
            worst = max(diffs)
            mark = "" if worst <= TOLERANCE else " (beyond 5 %)"
            cells = " | ".join(f"{r:+.4f}" for r in rates)
            print(f"| {name} | {label} | {t:.2f} | {speed:.1f} | {cells} | "
                  f"{100 * worst:.1f} %{mark} |")
        print(f"| {name} | continuous (`steady/linear.py`) | - | - | "
              + " | ".join(f"{m.rate:+.4f} ({m.label}, {m.frequency:.2f} Hz)" for m in flight)
              + " | - |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
