"""Dispersion speed: a drop alone against the drops of a study (its local worker processes, each
stepping its chunks in a 1-thread batch), in one run, and the 1,000-sample tolerance study on the
steady fast path.

Run by hand: ``python benchmarks/dispersion.py [--drops N] [--full]``. The study varies the tip
mass (+-3 %) and the release spin (+-20 %) of model-5lb, dropped with the study's tolerances.
``--full`` also runs 1,000 drops and prints their wall time (target: under 10 minutes on two
cores); without it the 1,000-drop time is the per-drop time of the smaller batch times 1,000.
"""
from __future__ import annotations

import time

from samara_mj.core.config import load_params
from samara_mj.sim.batch import default_threads
from samara_mj.sim.drop import run_drop
from samara_mj.studies import dispersion as ds

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script


def study(p, n: int, *, release_too: bool = True) -> ds.Study:
    varies = [ds.parse_vary("wing.tip_mass_lbm=pct:3")]
    if release_too:
        varies.append(ds.parse_vary("release.spin_hz=pct:20"))
    return ds.Study(p, varies=tuple(varies), n=n, seed=1)


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--drops", type=int, default=64, help="drops in the measured batch")
    ap.add_argument("--full", action="store_true", help="also run 1,000 drops")
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds: 4 drops, a 50-sample fast-path study with 2 check drops")
    a = ap.parse_args()
    print(machine_line())
    n_fast, n_check = 1000, 8
    if a.quick:
        a.drops, a.full, n_fast, n_check = 4, False, 50, 2
    p = load_params("model-5lb")
    cores = default_threads()
    small = study(p, a.drops)
    case = ds.samples(small)[0].case
    run_drop(case.params, case.options, progress=False)  # compile and warm the caches
    t = time.perf_counter()
    alone = run_drop(case.params, case.options, carrier=case.carrier, wind=case.wind,
                     progress=False)
    single = time.perf_counter() - t
    print(f"model-5lb dispersion on {cores} cores (tip mass +-3 %, release spin +-20 %)")
    print(f"  one drop alone            {single:7.2f} s  ({alone.sim_time:.1f} s of flight, "
          f"{alone.status})")
    r = ds.run_study(small, workers=cores, progress=False)
    flight = sum(x.sim_time for x in r.results)
    per = r.wall_s / a.drops
    print(f"  {a.drops} drops in the study    {r.wall_s:7.2f} s  ({per:.3f} s a drop, "
          f"{r.workers} worker(s), {r.backend}; "
          f"{flight / a.drops:.1f} s of flight each on average; "
          f"{sum(x.reached for x in r.results)} in lunar rotation)")
    print(f"  a drop in the study costs {per / single * alone.sim_time / (flight / a.drops):.2f}"
          " of a drop alone (per second of flight)")
    print(f"  1,000 drops, projected    {1000 * per / 60:7.2f} min  (target < 10 min: "
          f"{'met' if 1000 * per < 600 else 'NOT met'})")
    if a.full:
        big = ds.run_study(study(p, 1000), workers=cores, progress=False)
        print(f"  1,000 drops, measured     {big.wall_s / 60:7.2f} min  (target < 10 min: "
              f"{'met' if big.wall_s < 600 else 'NOT met'}; "
              f"{sum(x.reached for x in big.results)} in lunar rotation)")
    fast = study(p, n_fast, release_too=False)
    t = time.perf_counter()
    f = ds.run_study(fast, method="steady", check=n_check, progress=False)
    wall = time.perf_counter() - t
    ag = f.agreement
    print(f"  {n_fast:,}-sample tolerance study, steady fast path: {wall:6.2f} s ({n_check} drops "
          f"of the check included); drops agree within {100 * ag.sink:.2f} % sink, "
          f"{100 * ag.spin:.2f} % spin")


if __name__ == "__main__":
    main()
