"""Many drops: serial `run_drop` against `run_batch` on MuJoCo's thread pool, in one process.

Run by hand: ``python benchmarks/batch.py [--drops N] [--duration S] [--repeats N]``.
The drops are model-5lb released at spins spread over +-20 % of the default; each repeat times
the serial loop and the batch on 1 and on all cores back to back, so a passing load on the
machine hits them alike, and the median and best ratios are printed. Every batched result is
checked against its serial twin bit for bit. Target: >= 1.8x over serial on 2 cores.
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import statistics
import time

import numpy as np

from samara_mj.core.config import load_params
from samara_mj.core.lunar import release_rates
from samara_mj.sim.batch import DropCase, default_threads, run_batch
from samara_mj.sim.drop import DropOptions, run_drop

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script


def _identical(a, b) -> bool:
    fa, fb = dataclasses.asdict(a), dataclasses.asdict(b)
    for k in fa:
        if k in ("wall_s", "realtime_factor"):
            continue
        x, y = fa[k], fb[k]
        if not (np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y):
            return False
    return True


def _one_thread(cases):
    """A process pool's task: the cases in one batch on one thread."""
    return run_batch(cases, nthread=1, progress=False)


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--drops", type=int, default=8)
    ap.add_argument("--duration", type=float, default=6.0, help="s of flight per drop")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds: 2 drops of 0.5 s, 1 repeat")
    a = ap.parse_args()
    print(machine_line())
    if a.quick:
        a.drops, a.duration, a.repeats = 2, 0.5, 1
    p = load_params("model-5lb")
    spin0, _ = release_rates(p)
    cases = [DropCase(p, DropOptions(duration=a.duration, spin=spin0 * f))
             for f in np.linspace(0.8, 1.2, a.drops)]
    cores = default_threads()
    run_batch(cases[:2], nthread=1, progress=False)  # compile and warm the caches
    print(f"{a.drops} drops of model-5lb, {a.duration:g} s of flight each, RK4 dt "
          f"{cases[0].options.dt:g} s; {cores} cores; {a.repeats} repeats")
    serial_s, one_s, all_s, proc_s = [], [], [], []
    # processes, for comparison: whether the cores scale apart from MuJoCo's thread pool
    pool = cf.ProcessPoolExecutor(cores) if cores > 1 else None
    if pool is not None:
        list(pool.map(_one_thread, [cases[:1]] * cores))  # start and warm the workers
    ok = True
    for _ in range(a.repeats):
        t = time.perf_counter()
        serial = [run_drop(c.params, c.options, progress=False) for c in cases]
        serial_s.append(time.perf_counter() - t)
        t = time.perf_counter()
        one = run_batch(cases, nthread=1, progress=False)
        one_s.append(time.perf_counter() - t)
        t = time.perf_counter()
        every = run_batch(cases, nthread=cores, progress=False)
        all_s.append(time.perf_counter() - t)
        if pool is not None:  # the same drops split over processes, a 1-thread batch each
            t = time.perf_counter()
            list(pool.map(_one_thread, [cases[j::cores] for j in range(cores)]))
            proc_s.append(time.perf_counter() - t)
        ok &= all(_identical(x, y) and _identical(x, z) for x, y, z in zip(serial, one, every))
    flight = sum(r.sim_time for r in serial)
    med = statistics.median
    print(f"  serial run_drop          {med(serial_s):7.3f} s  ({flight / med(serial_s):5.1f}x real "
          "time)")
    print(f"  run_batch, 1 thread      {med(one_s):7.3f} s  ({med(serial_s) / med(one_s):5.2f}x "
          "serial)")
    ratios = [s / b for s, b in zip(serial_s, all_s)]
    print(f"  run_batch, {cores} threads     {med(all_s):7.3f} s  ({med(ratios):5.2f}x serial, "
          f"median of the repeats; best {max(ratios):.2f}x)")
    if pool is not None:
        pool.shutdown()
        pr = [s / b for s, b in zip(serial_s, proc_s)]
        print(f"  {cores} processes, each a 1-thread batch of 1/{cores} of the drops "
              f"{med(proc_s):7.3f} s  ({med(pr):5.2f}x serial, median; best {max(pr):.2f}x)")
    print(f"  batched results identical to serial, bit for bit: {'yes' if ok else 'NO'}")
    target = 1.8
    print(f"  target >= {target}x on 2 cores: {'met' if med(ratios) >= target else 'NOT met'}"
          f" (median), {'met' if max(ratios) >= target else 'NOT met'} (best)")


if __name__ == "__main__":
    main()
