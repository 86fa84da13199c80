"""Three ways to the same steady state, timed in one run: the paper's iteration, Newton on
MuJoCo's residuals, and the transient drop. Run by hand: python benchmarks/compare.py [CONFIG...]
"""
from __future__ import annotations

import statistics
import sys
import time

from samara_mj.config import load_params
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.steady import steady_state


def timed(f, repeat):
    out, times = None, []
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return out, statistics.median(times)


def main(names):
    print(f"{'config':<12} {'paper ms':>9} {'mujoco ms':>10} {'warm mujoco ms':>15} {'drop s':>8}"
          f" {'mujoco/paper':>13} {'drop/paper':>11} {'drop/mujoco':>12}")
    for name in names:
        p = load_params(name)
        steady_state(p)  # compile and load the kernels outside the timings
        paper, tp = timed(lambda: steady_state(p), 3)
        mj, tm = timed(lambda: steady_state(p, method="mujoco"), 3)
        _, tw = timed(lambda: steady_state(p, method="mujoco", start=paper), 5)
        drop, td = timed(lambda: run_drop(p, DropOptions(), progress=False), 1)
        ok = paper.converged and mj.converged and drop.converged
        print(f"{name:<12} {tp * 1e3:9.1f} {tm * 1e3:10.1f} {tw * 1e3:15.1f} {td:8.2f} {tm / tp:13.2f}"
              f" {td / tp:11.0f} {td / tm:12.0f}" + ("" if ok else "   (a method did not converge)"))
    print("cold solves include the automatic start; 'warm mujoco' starts from the paper's solution;"
          " the drop runs from release until lunar rotation")


if __name__ == "__main__":
    main(sys.argv[1:] or ["model-1.5lb", "model-5lb", "model-8lb", "model-17lb"])
