"""Wall time of a steady solve (method `paper`) on the built-in Table-1 models.

Run by hand: ``python benchmarks/steady.py [--cold N] [--warm N]``.

For each model and both kinematics options it times, with time.perf_counter:
  (a) a cold solve (the automatic start), median of >= 5 repeats;
  (b) a warm solve started from the solution of a neighbouring configuration (span + 1 %),
      median of >= 20 repeats;
and prints the sink, spin and cone found, the iterations and residual evaluations, against the
targets (DESIGN section 5: "milliseconds, not seconds"; the issue's figures: cold <= 50 ms,
warm <= 5 ms). The first solve in the process (numba compiling or loading its cache) is done
before any timing and not counted.
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time

from samara_mj import units
from samara_mj.config import load_params
from samara_mj.steady import steady_state

MODELS = ("model-1.5lb", "model-5lb", "model-8lb", "model-17lb")
KINEMATICS = ("paper", "exact")
COLD_TARGET_S = 0.050
WARM_TARGET_S = 0.005
NEIGHBOUR_SPAN = 1.01


def _timed(fn, repeats: int):
    """(median wall s, last result) of `repeats` calls of fn()."""
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def _ok(t: float, target: float) -> str:
    return "yes" if t <= target else "NO"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cold", type=int, default=5, help="repeats of the cold solve (>= 5)")
    ap.add_argument("--warm", type=int, default=20, help="repeats of the warm solve (>= 20)")
    args = ap.parse_args(argv)
    n_cold, n_warm = max(5, args.cold), max(20, args.warm)

    t0 = time.perf_counter()
    first = steady_state(load_params("model-5lb"))  # numba compile / cache load: not timed
    warmup = time.perf_counter() - t0
    print(f"steady solve benchmark (method paper), python {platform.python_version()}, "
          f"{platform.machine()}, {os.cpu_count()} CPUs; first solve in process (numba, not "
          f"counted) {warmup * 1e3:.0f} ms, converged={first.converged}")
    print(f"cold: median of {n_cold} (target <= {COLD_TARGET_S * 1e3:.0f} ms); warm: from the "
          f"solution at span x {NEIGHBOUR_SPAN}, median of {n_warm} (target <= "
          f"{WARM_TARGET_S * 1e3:.0f} ms)")
    head = (f"{'model':<12} {'kinem.':<6} {'sink ft/s':>9} {'spin Hz':>8} {'cone deg':>8} "
            f"{'branch':<9} | {'cold ms':>8} {'it':>3} {'nfev':>5} {'met':>3} | "
            f"{'warm ms':>8} {'it':>3} {'nfev':>5} {'met':>3} {'|d sink|':>9}")
    print(head)
    print("-" * len(head))
    all_cold, all_warm, failures = [], [], []
    for name in MODELS:
        for kin in KINEMATICS:
            p = load_params(name, [f"model.kinematics={kin}"])
            t_cold, cold = _timed(lambda: steady_state(p), n_cold)
            neighbour = steady_state(p.with_(span=p.span * NEIGHBOUR_SPAN))
            t_warm, warm = _timed(lambda: steady_state(p, start=neighbour), n_warm)
            all_cold.append(t_cold)
            all_warm.append(t_warm)
            if not (cold.converged and warm.converged and neighbour.converged):
                failures.append(f"{name}/{kin}: cold {cold.status}, neighbour {neighbour.status}, "
                                f"warm {warm.status}")
            sink = units.m_s_to_ft_s(cold.sink_rate) if cold.converged else math.nan
            spin = units.rad_s_to_hz(cold.spin_rate) if cold.converged else math.nan
            cone = units.rad_to_deg(cold.cone_angle) if cold.converged else math.nan
            dsink = abs(units.m_s_to_ft_s(warm.sink_rate - cold.sink_rate))
            print(f"{name:<12} {kin:<6} {sink:>9.3f} {spin:>8.3f} {cone:>8.3f} "
                  f"{cold.branch if cold.converged else '-':<9} | "
                  f"{t_cold * 1e3:>8.1f} {cold.iterations:>3d} {cold.nfev:>5d} "
                  f"{_ok(t_cold, COLD_TARGET_S):>3} | "
                  f"{t_warm * 1e3:>8.2f} {warm.iterations:>3d} {warm.nfev:>5d} "
                  f"{_ok(t_warm, WARM_TARGET_S):>3} {dsink:>9.1e}")
            sys.stdout.flush()
    print("-" * len(head))
    cold_max, warm_max = max(all_cold), max(all_warm)
    print(f"worst cold {cold_max * 1e3:.1f} ms (target {COLD_TARGET_S * 1e3:.0f} ms: "
          f"{'met' if cold_max <= COLD_TARGET_S else 'NOT met'}); worst warm "
          f"{warm_max * 1e3:.2f} ms (target {WARM_TARGET_S * 1e3:.0f} ms: "
          f"{'met' if warm_max <= WARM_TARGET_S else 'NOT met'})")
    print("it = iterations of the final Newton; nfev = residual evaluations in all (the cold "
          "start's included); |d sink| = warm minus cold solution, ft/s")
    for f in failures:
        print("NOT CONVERGED:", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
