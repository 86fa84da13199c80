"""Wall time of a 1,000-point steady sweep on this machine's cores, without and with stability.

Run by hand: ``python benchmarks/sweep.py [--workers N] [--repeats N] [--method paper|mujoco]
[--spans N] [--cgs N] [--quick]``.

The sweep (``samara_mj.studies.sweep.sweep``): model-5lb, span 5-10 in (``--spans`` 40 values) x
tip-mass c.g. 20-35 % chord (``--cgs`` 25 values, the fast key: rows warm-started point to point,
cut into chunks of 100 points, each chunk one cold start), on ``--workers`` local processes
(default ``samara_mj.studies.parallel.default_workers()``, min(2, CPUs)). It is run with
``stability="none"`` (no per-point stability) and then with the default mode (``"auto"``: above
200 points, ``"changes"``: the stability at the cold starts and at jumps of branch), each timed
end to end with time.perf_counter as a user would see it (worker start-up, the solves,
collecting the results); the median of ``--repeats`` (3) is reported. A small sweep is run first
and not counted, so that numba's on-disk cache is written (a changed source recompiles once).
Target: 1,000 points without per-point stability in <= 3 s on two cores.
"""
from __future__ import annotations

import os
import statistics
import sys
import time

from samara_mj.studies.parallel import default_workers
from samara_mj.studies.sweep import CHUNK_POINTS, sweep

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script

TARGET_S = 3.0



def _summary(result) -> list[str]:
    pts = result.points
    solves = [pt.result.wall_s for pt in pts]
    cold = [pt.result.wall_s for pt in pts if pt.warm_from is None]
    warm = [pt.result.wall_s for pt in pts if pt.warm_from is not None]
    stab = [pt.result.stability.wall_s for pt in pts if pt.result.stability is not None]
    cpu = sum(pt.cpu_s for pt in pts)
    branches = {}
    for pt in pts:
        if pt.result.converged:
            branches[pt.result.branch] = branches.get(pt.result.branch, 0) + 1
    med_warm = f"{statistics.median(warm) * 1e3:.2f} ms" if warm else "-"
    return [
        f"    points {result.n_points}, not converged {result.n_failed}, cold solves {len(cold)};"
        f" branches {branches}; jumps {sum(pt.jump for pt in pts)}; backend {result.backend} x "
        f"{result.workers}",
        f"    solve wall_s summed {sum(solves):.2f} s (cold {sum(cold):.2f} s, warm "
        f"{sum(warm):.2f} s, median warm {med_warm}); stability computed at {len(stab)} points, "
        f"{sum(stab):.2f} s; CPU time of the points {cpu:.2f} s, / {result.workers} workers = "
        f"{cpu / result.workers:.2f} s",
    ]


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--workers", type=int, default=default_workers(),
                    help="local worker processes (default min(2, CPUs))")
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats per mode (median)")
    ap.add_argument("--method", default="paper", choices=("paper", "mujoco"))
    ap.add_argument("--spans", type=int, default=40, help="span values (slow key)")
    ap.add_argument("--cgs", type=int, default=25, help="tip-mass c.g. values (fast key)")
    ap.add_argument("--chunk-points", type=int, default=CHUNK_POINTS,
                    help="points per chunk (one cold start each)")
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds: 4 x 10 points in chunks of 10, 1 repeat, and the "
                         "stability mode \"changes\" (what \"auto\" is at 1,000 points)")
    a = ap.parse_args(argv)
    modes = ("none", "auto")
    if a.quick:
        a.spans, a.cgs, a.repeats, a.chunk_points = 4, 10, 1, 10
        modes = ("none", "changes")
    print(machine_line())
    vary = [("wing.span_in", 5.0, 10.0, a.spans), ("wing.tip_cg_pct_chord", 20.0, 35.0, a.cgs)]
    n = a.spans * a.cgs

    t0 = time.perf_counter()
    first = sweep("model-5lb", [], [("wing.span_in", 5.0, 10.0, 4)], workers=1, progress=False,
                  method=a.method, stability="none")
    print(f"sweep of model-5lb, {n} points, method {a.method}, {a.workers} workers; warm-up "
          f"(numba cache, not counted) {time.perf_counter() - t0:.1f} s, {first.n_points} points")
    walls = {}
    for mode in modes:
        times, result, load = [], None, float("nan")
        for _ in range(max(1, a.repeats)):
            load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
            t = time.perf_counter()
            result = sweep("model-5lb", [], vary, workers=a.workers, method=a.method,
                           progress=False, stability=mode, chunk_points=a.chunk_points)
            times.append(time.perf_counter() - t)
        wall = walls[mode] = statistics.median(times)
        label = {"none": "stability \"none\"",
                 "auto": f"default stability (\"auto\" -> \"{result.stability}\")"}.get(
                     mode, f"stability \"{mode}\"")
        print(f"  {label}: wall time {wall:.2f} s (median of {len(times)}: "
              f"{', '.join(f'{x:.2f}' for x in times)}; {1e3 * wall / n:.2f} ms a point; "
              f"load average before the last run {load:.2f})")
        for line in _summary(result):
            print(line)
    if n == 1000:
        print(f"  1,000 points without per-point stability: {walls['none']:.2f} s; target <= "
              f"{TARGET_S:g} s on two cores: {'met' if walls['none'] <= TARGET_S else 'NOT met'}")
    else:
        print(f"  {n} points, not 1,000: the target (1,000 points in <= {TARGET_S:g} s without "
              "per-point stability) is not judged")
    print(f"  with stability \"{modes[1]}\" the sweep takes {walls[modes[1]] / walls['none']:.2f}x "
          "as long as without")
    return 0


if __name__ == "__main__":
    sys.exit(main())
