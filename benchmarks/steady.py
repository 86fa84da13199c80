"""Wall time of a steady solve (method `paper`) on every built-in configuration, cold and warm.

Run by hand: ``python benchmarks/steady.py [--cold N] [--warm N] [--set KEY=VALUE ...]
[--quick]``.

For each built-in (samara_mj.core.config.BUILTIN_NAMES; design-a and design-b, whose wing the
paper withholds, with a trial wing, TRIAL_WING) it times:
  (a) a cold solve, ``steady_state(p)`` (the branch search, every branch's stability, the
      choice), median of ``--cold`` (5) repeats: the solve's own ``wall_s`` (the stability's time
      left out, as SteadyResult reports it) and, beside it, the stability's own ``wall_s`` summed
      over the branches found;
  (b) a warm solve, ``steady_state(p2, start=previous)``: a chain of ``--warm`` (20) solves, the
      span 0.1 % longer at each, each started from the result before (a sweep's continuation);
      median of the solves' ``wall_s``, and how many fell back to the cold search.
Targets: cold solve (its own wall_s) <= 10 ms; warm solve <= 0.5 ms. The first solve in the
process (numba compiling or loading its cache) is done before any timing and not counted.
"""
from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from samara_mj.core import units
from samara_mj.core.config import BUILTIN_NAMES, config_value, load_params, update_params
from samara_mj.core.lunar import body_euler, first_guess_rates
from samara_mj.core.threads import default_threads
from samara_mj.steady import continuation, paper, solve, steady_state
from samara_mj.steady.result import x_scale

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script

COLD_TARGET_S = 0.010
WARM_TARGET_S = 0.0005
SPAN_STEP = 1.001  # the warm chain's span ratio from one solve to the next
#: a trial wing for the built-ins that have none (Table 2's designs: the paper withholds it)
TRIAL_WING = {
    "design-a": ["wing.span_in=10", "wing.tip_mass_lbm=0.15", "wing.tip_cg_pct_chord=20"],
    "design-b": ["wing.span_in=11", "wing.tip_mass_lbm=0.2", "wing.tip_cg_pct_chord=20"],
}



def _met(t: float, target: float) -> str:
    return "met" if t <= target else "NOT met"


def _stability_s(r) -> float:
    """Seconds the stability of the states of a cold solve took (its branches, or the answer)."""
    states = r.branches or (r,)
    return sum(s.stability.wall_s for s in states if s.stability is not None)


def _residual_s(r, repeats: int = 2000) -> float:
    """Seconds of one residual evaluation of r's configuration, the compiled finite-difference
    Jacobian's 12 evaluations a call (no Python between them)."""
    system = paper.system(r.params)
    steps = 1e-7 * x_scale(r.params)
    system.jacobian(r.q, steps, None, central=False)
    t = time.perf_counter()
    for _ in range(repeats):
        system.jacobian(r.q, steps, None, central=False)
    return (time.perf_counter() - t) / (12 * repeats)


def _both_ways(overrides: list[str], name: str, other) -> tuple[str, bool]:
    """Each built-in's branch search as it is and with the module global `name` of
    samara_mj.steady.continuation set to `other`: ("config nfev/nfev, ...", whether the steady states
    found are the same both ways, in sink, spin and cone to 1e-9, as the golden table pins them)."""
    counts, same = [], True
    kept = getattr(continuation, name)
    for config in BUILTIN_NAMES:
        p = load_params(config, TRIAL_WING.get(config, []) + overrides)
        found = []
        for value in (kept, other):
            setattr(continuation, name, value)
            try:
                found.append(solve.branch_search(p, paper.system(p)))
            finally:
                setattr(continuation, name, kept)
        a, b = found
        counts.append(f"{config} {a.nfev}/{b.nfev}")
        same &= len(a.roots) == len(b.roots) and all(
            np.allclose(_sink_spin_cone(x), _sink_spin_cone(y), rtol=1e-9, atol=0.0)
            for x, y in zip(a.roots, b.roots))
    return ", ".join(counts), same


def _sink_spin_cone(q: np.ndarray) -> np.ndarray:
    """(sink m/s, spin rad/s, cone rad) of a root q (11,)."""
    _, cone, spin = body_euler(np.ascontiguousarray(q[0:3], dtype=float))
    return np.array([q[3], spin, cone])


def _stops_line(overrides: list[str]) -> str:
    """What the walks' stops save (docs/model.md, section 5): each built-in's branch search with
    them and with them off (every walk on to its step limit, the spin range or a collapse)."""
    counts, same = _both_ways(overrides, "STRETCH_LIMITS",
                              np.full(4, continuation.MAX_STEPS + 1, dtype=np.int64))
    return (f"the walks' stops (slack cords, the spin falling, a family walked before): "
            f"evaluations of the branch search with them / without: {counts}; "
            f"the same steady states both ways: {'yes' if same else 'NO'}")


def _corrector_line(overrides: list[str]) -> str:
    """What settling the walk's points to CORRECTOR_TOL (1e-6) rather than 1e-8 saves."""
    counts, same = _both_ways(overrides, "CORRECTOR_TOL", 1e-8)
    return (f"the walk's points settled to {continuation.CORRECTOR_TOL:g} of the weight: evaluations of "
            f"the branch search / with 1e-8: {counts}; the same steady states both ways: "
            f"{'yes' if same else 'NO'}")


def _two_thread_search(p, pool) -> tuple:
    """The branch search's parts shared between two threads (what the search did before it ran
    on its caller alone): each first equilibrium's two walks at once, then the walks' polishes
    at once (the compiled walks and Newtons' residuals hold no GIL). The search's own steps,
    from samara_mj.steady's modules; the evaluations of the trials and walks."""
    from samara_mj.steady.brackets import polish_walk
    from samara_mj.steady.continuation import Family, Walked, trace
    from samara_mj.steady.seeds import equilibria

    system = paper.system(p)
    _, guess_sink = first_guess_rates(p)
    spin_range = tuple(r * guess_sink / p.rotor_radius for r in solve.TIP_SPEED_RATIO_RANGE)
    fam, walked, walks, nfev = Family(p, system), Walked(), [], 0

    def walk(q0, direction, walked):
        f = Family(p, system.fresh())
        points, _ = trace(f, q0, direction, spin_range, walked)
        return points, f.nfev

    for q0, n in equilibria(p, system):
        nfev += n
        if q0 is None or walked.near(fam.u(q0)):
            continue
        down, up = pool.map(lambda d: walk(q0, d, walked), (-1.0, 1.0))
        nfev += down[1] + up[1]
        walks.append(down[0][::-1] + up[0][1:])
        walked = walked.add(fam.u_of_points(walks[-1]))
    list(pool.map(lambda w: polish_walk(p, w, system.fresh(), tol=solve.TOLERANCE, max_iter=40),
                  walks))
    return nfev


def _two_threads_line(overrides: list[str], repeats: int = 9) -> str:
    """The branch search on its caller alone against its parts shared with a second thread
    (:func:`_two_thread_search`): median of interleaved runs on every built-in, and the gain
    (one-thread time / two-thread time). The search keeps a helper thread only at >= 1.3x."""
    import concurrent.futures as cf

    cores = default_threads()
    if cores < 2:
        return "the search's parts on two threads: not measured (one core)"
    rows = []
    with cf.ThreadPoolExecutor(2) as pool:
        for config in BUILTIN_NAMES:
            p = load_params(config, TRIAL_WING.get(config, []) + overrides)
            one, two = [], []
            _two_thread_search(p, pool)
            for _ in range(repeats):
                t = time.perf_counter()
                solve.branch_search(p, paper.system(p))
                one.append(time.perf_counter() - t)
                t = time.perf_counter()
                _two_thread_search(p, pool)
                two.append(time.perf_counter() - t)
            rows.append(f"{config} {statistics.median(one) / statistics.median(two):.2f}x")
    return (f"the branch search with its parts (each seed's walks, the polishes) shared with a "
            f"second thread, against one thread (median of {repeats} interleaved runs each, "
            f"{cores} cores): gain {', '.join(rows)}; the search runs on its caller alone "
            f"(a helper pays at >= 1.3x)")


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--cold", type=int, default=5, help="repeats of the cold solve (median)")
    ap.add_argument("--warm", type=int, default=20, help="warm solves in the chain (median)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override for every configuration, e.g. model.kinematics=exact")
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds: 1 cold solve, 3 warm solves per configuration")
    a = ap.parse_args(argv)
    n_cold, n_warm = (1, 3) if a.quick else (max(1, a.cold), max(1, a.warm))
    print(machine_line())

    t0 = time.perf_counter()
    first = steady_state(load_params("model-5lb"))  # numba compile / cache load: not timed
    print(f"steady solve, method paper{'; ' + ', '.join(a.overrides) if a.overrides else ''}; "
          f"first solve in the process (numba, not counted) {(time.perf_counter() - t0) * 1e3:.0f}"
          f" ms, {first.status.value}")
    print(f"cold: median of {n_cold} (target <= {COLD_TARGET_S * 1e3:g} ms, the solve's own "
          f"wall_s); warm: a chain of {n_warm} solves, span x {SPAN_STEP} each from the one "
          f"before, median (target <= {WARM_TARGET_S * 1e3:g} ms)")
    head = (f"{'config':<12} {'status':<10} {'sink ft/s':>9} {'spin Hz':>8} {'cone deg':>8} "
            f"{'branches':>8} | {'cold ms':>8} {'stab. ms':>8} {'total ms':>8} {'nfev':>5} "
            f"{'met':>7} | {'warm ms':>8} {'it':>3} {'nfev':>4} {'cold fb':>7} {'met':>7}")
    print(head)
    print("-" * len(head))
    worst_cold, worst_warm, failed, per_eval, evals = 0.0, 0.0, [], [], []
    for name in BUILTIN_NAMES:
        p = load_params(name, TRIAL_WING.get(name, []) + a.overrides)
        cold_s, stab_s, total_s, cold = [], [], [], None
        for _ in range(n_cold):
            t = time.perf_counter()
            cold = steady_state(p)
            total_s.append(time.perf_counter() - t)
            cold_s.append(cold.wall_s)
            stab_s.append(_stability_s(cold))
        t_cold = statistics.median(cold_s)
        worst_cold = max(worst_cold, t_cold)
        per_eval.append(t_cold / max(cold.nfev, 1))
        evals.append(cold.nfev)
        sink = spin = cone = float("nan")
        if cold.converged:
            sink = units.m_s_to_ft_s(cold.sink_rate)
            spin = units.rad_s_to_hz(cold.spin_rate)
            cone = units.rad_to_deg(cold.cone_angle)
        row = (f"{name:<12} {cold.status.value:<10} {sink:>9.3f} {spin:>8.3f} {cone:>8.3f} "
               f"{len(cold.branches):>8d} | {t_cold * 1e3:>8.1f} "
               f"{statistics.median(stab_s) * 1e3:>8.1f} {statistics.median(total_s) * 1e3:>8.1f} "
               f"{cold.nfev:>5d} {_met(t_cold, COLD_TARGET_S):>7} | ")
        # the chain starts from the answer, or from a steady state of an unstable configuration
        previous = cold if cold.converged else (cold.branches[0] if cold.branches else None)
        if previous is None:
            failed.append(f"{name}: {cold.message}")
            print(row + "no steady state to start the warm chain from")
            continue
        span = config_value(p, "wing.span_in")
        warm_s, its, nfev, fallbacks = [], [], [], 0
        for k in range(1, n_warm + 1):
            p2 = update_params(p, {"wing.span_in": span * SPAN_STEP ** k})
            r = steady_state(p2, start=previous)
            warm_s.append(r.wall_s)
            its.append(r.iterations)
            nfev.append(r.nfev)
            fallbacks += not r.warm
            if r.warm:
                previous = r
        t_warm = statistics.median(warm_s)
        worst_warm = max(worst_warm, t_warm)
        print(row + f"{t_warm * 1e3:>8.3f} {statistics.median(its):>3.0f} "
                    f"{statistics.median(nfev):>4.0f} {fallbacks:>7d} "
                    f"{_met(t_warm, WARM_TARGET_S):>7}")
        sys.stdout.flush()
    print("-" * len(head))
    print(f"worst cold {worst_cold * 1e3:.1f} ms (target <= {COLD_TARGET_S * 1e3:g} ms: "
          f"{_met(worst_cold, COLD_TARGET_S)}); worst warm {worst_warm * 1e3:.3f} ms (target <= "
          f"{WARM_TARGET_S * 1e3:g} ms: {_met(worst_warm, WARM_TARGET_S)})")
    print("cold ms = the solve's own wall_s (stability left out); stab. ms = the stability's own "
          "wall_s, summed over the branches; total ms = the call as timed from outside; nfev = "
          "residual evaluations; warm: it = iterations, cold fb = solves that fell back to the "
          "cold search; a configuration with no stable state (status unstable) starts its warm "
          "chain from its first branch")
    kernel = _residual_s(first)
    wall = statistics.median(per_eval)
    print(f"one residual evaluation (model-5lb, compiled, inside a finite-difference Jacobian) "
          f"{kernel * 1e6:.2f} us; a cold solve spends {wall * 1e6:.2f} us of its wall_s per "
          f"evaluation (median over the built-ins; the search compiled, on one thread); at that rate "
          f"{COLD_TARGET_S * 1e3:g} ms is {COLD_TARGET_S / wall:.0f} evaluations, and the "
          f"searches take {min(evals)}-{max(evals)}")
    print(_stops_line(a.overrides))
    print(_corrector_line(a.overrides))
    print(_two_threads_line(a.overrides))
    for name, wing in TRIAL_WING.items():
        print(f"{name} has no wing in its file: solved with the trial wing {', '.join(wing)}")
    for f in failed:
        print("NO STEADY STATE:", f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
