"""Where the first run's compile time goes: every compiled function's own compile time, slowest
first, from an empty kernel cache.

Run by hand: ``python benchmarks/compile.py [--top N] [--quick]``.

The kernels are compiled into a temporary ``NUMBA_CACHE_DIR`` of this run's own (the user's cache
is neither read nor written), by the work the test session loads them with: a steady solve of
the 5 lb model with its stability, a short drop recorded to Rerun and to the series, and a batch
drop in turbulent wind (``--quick``: the aerodynamic loads alone, a tenth of it). numba's
``numba:compile`` event
brackets the compilation of each function; a function compiles the functions it calls inside its
own bracket, so a function's own time is its bracket less its callees' brackets. MuJoCo's passive
callback (a ``cfunc``, compiled when its module is imported, outside those events) is timed as
that import less the functions it compiles. Times are CPU seconds of the compiling thread (a
machine shared with other work changes them less than wall time). The lines: own seconds, share
of the total, the bracket's seconds (callees included), how many signatures, the function; then
the same by module, the total compile time, and the CPU and wall time of the whole run (the
imports and the work included).
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script


def main() -> int:
    ap = parser(__doc__)
    ap.add_argument("--top", type=int, default=25, help="functions listed (default 25)")
    ap.add_argument("--quick", action="store_true", help="the aerodynamic loads' kernels alone")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="samara-compile-") as tmp:
        os.environ["NUMBA_CACHE_DIR"] = str(Path(tmp) / "cache")
        return _measure(a, Path(tmp))


def _measure(a, tmp: Path) -> int:
    wall0 = time.perf_counter()
    import numba
    from numba.core import event

    own: dict[str, float] = defaultdict(float)
    inclusive: dict[str, float] = defaultdict(float)
    signatures: dict[str, int] = defaultdict(int)
    module: dict[str, str] = {}
    stack: list[list] = []  # [name, start, callees' seconds]
    clock = time.thread_time  # numba compiles on the calling thread: CPU s, as load-proof as can be

    class Timer(event.Listener):
        def on_start(self, ev):
            f = ev.data["dispatcher"].py_func
            name = f"{f.__module__}.{f.__qualname__}"
            module[name] = f.__module__ if f.__module__.startswith("samara_mj") else \
                "numba's own overloads"
            stack.append([name, clock(), 0.0])

        def on_end(self, ev):
            name, t0, callees = stack.pop()
            took = clock() - t0
            own[name] += took - callees
            inclusive[name] += took
            signatures[name] += 1
            if stack:
                stack[-1][2] += took

    event.register("numba:compile", Timer())
    print(machine_line(numba=numba.__version__))

    cpu0 = time.process_time()
    from samara_mj.core.config import load_params

    p = load_params("model-5lb")
    if a.quick:
        import numpy as np

        from samara_mj.core import aero

        eye, still = np.eye(3), np.zeros(3)
        aero.evaluate(p, still, eye, np.array([0.0, 0.0, -5.0]), np.array([0.0, 0.0, 30.0]),
                      np.array([0.1, 0.0, 0.0]), eye, still, still)
    else:
        name = "samara_mj.mj.callback._passive (cfunc)"
        module[name] = "samara_mj.mj.callback"
        stack.append([name, clock(), 0.0])
        import samara_mj.mj.callback  # noqa: F401 - compiles the passive callback
        name, t0, callees = stack.pop()
        own[name] += clock() - t0 - callees
        inclusive[name] += clock() - t0
        signatures[name] += 1

        from samara_mj.core.wind import wind_row
        from samara_mj.sim.batch import DropCase, run_batch
        from samara_mj.sim.drop import DropOptions, run_drop
        from samara_mj.sim.recording import DropRecorder
        from samara_mj.sim.series import SeriesLog, Tee
        from samara_mj.steady import steady_state

        steady_state(p)
        short = DropOptions(duration=0.05)
        with DropRecorder(tmp / "kernels.rrd", name="kernels") as rec:
            run_drop(p, short, recorder=Tee(rec, SeriesLog()))
        run_batch([DropCase(p, short, wind=wind_row(speed=1.0, w20=1.0, key=1))])
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0

    total = sum(own.values())
    print(f"{len(own)} functions, {sum(signatures.values())} signatures compiled; own compile "
          f"time (CPU s), slowest first (top {a.top})")
    print(f"{'own s':>7} {'share':>6} {'with callees s':>14} {'sigs':>4}  function")
    for name in sorted(own, key=own.get, reverse=True)[:a.top]:
        print(f"{own[name]:7.2f} {own[name] / total:6.1%} {inclusive[name]:14.2f} "
              f"{signatures[name]:4d}  {name}")
    modules: dict[str, float] = defaultdict(float)
    for name, s in own.items():
        modules[module[name]] += s
    print("by module: " + ", ".join(f"{m} {s:.1f} s" for m, s in
                                    sorted(modules.items(), key=lambda kv: -kv[1])))
    print(f"total compile time {total:.1f} CPU s; the whole run (imports, work) {cpu:.1f} CPU s, "
          f"{wall:.1f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
