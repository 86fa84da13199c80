"""Three ways to the same steady state, timed in one run: the paper's iteration, Newton on
MuJoCo's residuals, and the transient drop; their agreement and the time of each.

Run by hand: ``python benchmarks/compare.py [CONFIG ...] [--repeats N] [--duration S] [--quick]``
(default the four Table-1 models; ``--quick``: model-5lb only, one repeat).

For each configuration it times (time.perf_counter, median of ``--repeats`` (3) for the solves):
  - ``steady_state(p)``: the paper's iteration from its cold start (the branch search and the
    stability of every branch); the solve's own ``wall_s`` beside the call's time;
  - ``steady_state(p, method="mujoco")``: Newton on mj_forward's residuals, from its own cold start;
  - ``steady_state(p, method="mujoco", start=paper)``: the same, warm from the paper's solution;
  - ``run_drop(p)``: a drop from release until lunar rotation (once), x real time;
and prints the relative differences of sink, spin and cone of the MuJoCo Newton and of the drop
against the paper's iteration (``samara_mj.studies.compare.relative_differences``). No target:
the figures say what each way costs and how closely they agree (the drop to ~1e-4, its
steadiness tolerance).
"""
from __future__ import annotations

import statistics
import sys
import time

from samara_mj.core.config import load_params
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.steady import steady_state
from samara_mj.studies.compare import QUANTITIES, relative_differences

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script

TABLE1 = ("model-1.5lb", "model-5lb", "model-8lb", "model-17lb")



def timed(f, repeat: int):
    """(last result, median wall s) of `repeat` calls of f()."""
    out, times = None, []
    for _ in range(max(1, repeat)):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return out, statistics.median(times)


def _diff(d: dict | None, mark: str = " ") -> str:
    if d is None:
        return f"{'-':>27}  "
    return " ".join(f"{d[q]:8.1e}" for q in QUANTITIES) + " " + mark


def _window_diff(drop, paper) -> dict | None:
    """Relative differences of a drop that did not reach lunar rotation: the means over its last
    window of whole revolutions (sink, spin, cone) against the paper's solution."""
    if drop.last_window is None or not paper.converged:
        return None
    return {q: abs(v - getattr(paper, q)) / abs(getattr(paper, q))
            for q, v in zip(QUANTITIES, drop.last_window)}


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("configs", nargs="*", help="built-in names or TOML paths (default: Table 1)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of each solve (median)")
    ap.add_argument("--duration", type=float, default=60.0, help="s of flight at most per drop")
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds: model-5lb only, one repeat")
    a = ap.parse_args(argv)
    names = a.configs or (["model-5lb"] if a.quick else list(TABLE1))
    if a.quick:
        a.repeats = 1
    print(machine_line())
    print(f"solves: median of {a.repeats}, ms (call as timed / the solve's own wall_s); drop: "
          f"once, s of wall time (x real time); agreement: |x - paper| / |paper| of sink, spin, "
          f"cone")
    head = (f"{'config':<12} {'paper ms':>15} {'mujoco ms':>15} {'warm mujoco ms':>15} "
            f"{'drop s':>14} | {'mujoco vs paper: sink spin cone':>30} | "
            f"{'drop vs paper: sink spin cone':>29}")
    print(head)
    print("-" * len(head))
    bad = []
    for name in names:
        p = load_params(name)
        steady_state(p)  # compile and load the kernels outside the timings
        paper, tp = timed(lambda: steady_state(p), a.repeats)
        mj, tm = timed(lambda: steady_state(p, method="mujoco"), a.repeats)
        warm, tw = timed(lambda: steady_state(p, method="mujoco", start=paper), a.repeats)
        drop, td = timed(lambda: run_drop(p, DropOptions(duration=a.duration), progress=False), 1)
        diffs = relative_differences({"paper": paper, "mujoco": mj, "transient": drop})
        mark = " "
        if not drop.converged and "transient" not in diffs:
            diffs["transient"], mark = _window_diff(drop, paper), "*"
        print(f"{name:<12} {tp * 1e3:7.1f}/{paper.wall_s * 1e3:7.1f} {tm * 1e3:7.1f}/"
              f"{mj.wall_s * 1e3:7.1f} {tw * 1e3:7.2f}/{warm.wall_s * 1e3:7.2f} "
              f"{td:6.2f} ({drop.realtime_factor:4.1f}x) | {_diff(diffs.get('mujoco'))}   | "
              f"{_diff(diffs.get('transient'), mark)}")
        sys.stdout.flush()
        for label, r in (("paper", paper), ("mujoco", mj), ("warm mujoco", warm), ("drop", drop)):
            if not r.converged:
                bad.append(f"{name}: {label} {r.status.value}: {r.message}")
    print("-" * len(head))
    print("cold solves include the branch search and each branch's stability (the paper's and the "
          "MuJoCo Newton's); 'warm mujoco' starts from the paper's solution (a warm solve computes "
          "no stability); the drop runs from release until lunar rotation (* not reached: the means "
          "over its last window of whole revolutions)")
    for b in bad:
        print("NOT CONVERGED:", b)
    return 0


if __name__ == "__main__":
    sys.exit(main())
