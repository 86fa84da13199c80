"""Wall time of a 1,000-point steady sweep on this machine's cores (the paper's iteration).

Run by hand: ``python benchmarks/sweep.py [--workers N] [--repeats N]``.

The sweep: model-5lb, span 5-10 in (40 values) x tip-mass c.g. 20-35 % chord (25 values, the
fast key: rows of 25 points warm-started point to point, 4 rows per chunk of 100 points, each
chunk one cold start). Timed end to end with time.perf_counter, as a user would see it: worker
start-up, numba cache loading in the workers, the solves, collecting the results. One sweep is run
first and not counted, so that numba's on-disk cache is written (a changed source recompiles
once, 10-20 s, in whichever process first needs it). Target (DESIGN section 5 and issue 5): 1,000
points in 10 s or less on two cores.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

from samara_mj.steady.sweep import default_workers, sweep

TARGET_S = 10.0
VARY = [("wing.span_in", 5.0, 10.0, 40), ("wing.tip_cg_pct_chord", 20.0, 35.0, 25)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=default_workers(),
                    help="local worker processes (default min(2, CPUs))")
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats (median reported)")
    ap.add_argument("--method", default="paper", choices=("paper", "mujoco"))
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    first = sweep("model-5lb", [], [("wing.span_in", 5.0, 10.0, 4)], workers=1, progress=False,
                  method=args.method)
    print(f"sweep benchmark: python {platform.python_version()}, {platform.machine()}, "
          f"{os.cpu_count()} CPUs, {args.workers} workers, method {args.method}; warm-up (numba "
          f"cache, not counted) {time.perf_counter() - t0:.1f} s, {first.n_points} points")
    times, result, load = [], None, float("nan")
    for _ in range(max(1, args.repeats)):
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        t = time.perf_counter()
        result = sweep("model-5lb", [], VARY, workers=args.workers, method=args.method,
                       progress=None)
        times.append(time.perf_counter() - t)
    wall = statistics.median(times)
    solves = [pt["wall_s"] for pt in result.points]
    cpu = sum(pt["cpu_s"] for pt in result.points)
    cold = [pt["wall_s"] for pt in result.points if pt["warm_from"] is None]
    warm = [pt["wall_s"] for pt in result.points if pt["warm_from"] is not None]
    branches = {b: sum(1 for pt in result.points if pt["branch"] == b)
                for b in ("low-alpha", "stalled")}
    print(f"{result.title}")
    print(f"  points {result.n_points}, not converged {result.n_failed}, cold starts {len(cold)} "
          f"(chunk starts and points with no converged neighbour); branches {branches}; "
          f"backend {result.backend} x {result.workers}")
    print(f"  solve wall time summed over points {sum(solves):.2f} s (cold {sum(cold):.2f} s, "
          f"warm {sum(warm):.2f} s, median warm {statistics.median(warm) * 1e3:.1f} ms); CPU "
          f"time of the solves {cpu:.2f} s, / {result.workers} workers = {cpu / result.workers:.2f}"
          f" s (what an idle machine would take, less start-up)")
    print(f"  load average before the last run {load:.2f} (other processes on this machine slow "
          f"the wall time)")
    print(f"  wall time of the 1,000-point sweep: {wall:.2f} s (median of {len(times)}: "
          f"{', '.join(f'{t:.2f}' for t in times)}); target <= {TARGET_S:.0f} s: "
          f"{'met' if wall <= TARGET_S else 'NOT met'}")
    return 0 if wall <= TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
