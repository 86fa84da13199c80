"""What a release of a configuration does: the outcome class of its steady answer.

A stable lunar rotation is kept ("stable"). An unstable one may still be what a designer calls
lunar rotation: its growing mode saturates in a small bounded oscillation about it ("bounded");
or the motion leaves it ("departs": to another state, or away); or there is no steady state
("none"). The unstable cases are told apart by a drop started at the state (its spin nudged by
NUDGE, which excites every mode), long enough for the growing mode to grow from the nudge to its
saturation: RUN_GROWTHS growth times plus SETTLE_S, within [MIN_RUN_S, MAX_RUN_S]. The state is
bounded when the per-revolution means of the last LAST_FRACTION of the drop stay within BOUND_REL
(sink, spin) and BOUND_CONE (cone) of the steady values; the oscillation's amplitude is half the
range of those means.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from samara_mj.core.params import Params
from samara_mj.core.status import Status
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.steady import SteadyResult, steady_state

#: the outcome classes, in the order of preference
OUTCOMES = ("stable", "bounded", "departs", "none")
#: relative nudge of the spin that starts the drop off the unstable state
NUDGE = 1e-3
#: growth times the drop runs (from a nudge of 1e-3 the mode reaches order one in ~7)
RUN_GROWTHS = 12.0
#: simulated seconds added for the other modes to decay and the means to settle
SETTLE_S = 10.0
#: shortest and longest drops, simulated seconds
MIN_RUN_S, MAX_RUN_S = 20.0, 240.0
#: the share of the drop's revolutions at its end that are judged
LAST_FRACTION = 0.25
#: a bounded oscillation stays within these of the steady state: relative (sink, spin), rad
BOUND_REL = 0.01
BOUND_CONE = math.radians(1.0)


@dataclass(frozen=True)
class Outcome:
    """What a release of a configuration does (SI).

    outcome : one of OUTCOMES. message : one line. state : the steady state a release reaches
    (None for "none"). amplitude : half the range of the per-revolution means over the end of
    the drop, (sink m/s, spin rad/s, cone rad), for bounded and departs (None otherwise).
    final : the means (sink m/s, spin rad/s, cone rad) over the end of the drop. sim_time : s
    simulated; wall_s : s the drop took.
    """

    outcome: str
    message: str
    state: SteadyResult | None
    amplitude: tuple[float, float, float] | None = None
    final: tuple[float, float, float] | None = None
    sim_time: float = 0.0
    wall_s: float = 0.0

    @property
    def keeps_lunar_rotation(self) -> bool:
        """A release keeps a lunar rotation (stable, or bounded about an unstable one)."""
        return self.outcome in ("stable", "bounded")


def released_state(p: Params, r: SteadyResult) -> SteadyResult | None:
    """The steady state a release of `p` reaches: `r` when it is a stable answer; for an
    unstable answer, the one of its states the spin torque leads a release to (with its
    stability); None when there is none."""
    if r.converged:
        return r
    if r.status is not Status.UNSTABLE or not r.branches:
        return None  # no steady state at all (a solve that failed carries none to keep)
    by_torque = steady_state(p, method=r.method, with_stability=False)
    if not by_torque.converged:
        return r.branches[0]
    return min(r.branches, key=lambda b: abs(b.spin_rate - by_torque.spin_rate))


def run_length(state: SteadyResult) -> float:
    """Simulated seconds the drop from an unstable state runs (see the module docstring)."""
    grow = max(m.rate for m in state.stability.modes) if state.stability else 0.0
    want = RUN_GROWTHS / grow + SETTLE_S if grow > 0 else MAX_RUN_S
    return min(MAX_RUN_S, max(MIN_RUN_S, want))


def outcome(p: Params, r: SteadyResult, *, progress=False) -> Outcome:
    """The outcome class of steady answer `r` of configuration `p` (a drop for an unstable
    one; see the module docstring)."""
    state = released_state(p, r)
    if state is None:
        return Outcome("none", f"no steady state: {r.message}", None)
    if r.converged and state.stable:
        return Outcome("stable", "the stable state a release reaches", state)
    q = np.array(state.q, dtype=float)
    q[:3] *= 1.0 + NUDGE  # the centerbody's angular velocity (rad/s): the spin, nudged
    length = run_length(state)
    d = run_drop(p, DropOptions(duration=length, min_time=2.0 * length), start_q=q,
                 progress=progress)
    revs = np.array([row[1:] for row in d.revolutions], dtype=float).reshape(-1, 3)
    steady = np.array([state.sink_rate, state.spin_rate, state.cone_angle])
    n = max(3, int(LAST_FRACTION * len(revs)))
    common = dict(state=state, sim_time=d.sim_time, wall_s=d.wall_s)
    if d.status.value in ("diverged", "ground") or len(revs) < n:
        return Outcome("departs", f"an unstable state ({_mode(state)}); a drop from it "
                       f"{d.message}", **common)
    last = revs[-n:]
    final = tuple(float(x) for x in last.mean(axis=0))
    amp = tuple(float(x) for x in 0.5 * (last.max(axis=0) - last.min(axis=0)))
    far = np.abs(last - steady)
    inside = (np.all(far[:, :2] <= BOUND_REL * np.abs(steady[:2]))
              and np.all(far[:, 2] <= BOUND_CONE))
    off = [100 * (final[i] / steady[i] - 1) for i in (0, 1)]
    pct = [100 * amp[i] / steady[i] for i in (0, 1)]
    words = (f"over the last {last.shape[0]} revolutions of a {d.sim_time:.0f} s drop from it, "
             f"spin {off[1]:+.3f} % (+-{pct[1]:.3f} %), sink {off[0]:+.3f} % (+-{pct[0]:.3f} %), "
             f"cone {math.degrees(final[2] - steady[2]):+.3f} deg "
             f"(+-{math.degrees(amp[2]):.3f} deg) from the steady state")
    if inside:
        return Outcome("bounded", f"unstable ({_mode(state)}), but bounded: {words}",
                       amplitude=amp, final=final, **common)
    return Outcome("departs", f"unstable ({_mode(state)}) and departs: {words}",
                   amplitude=amp, final=final, **common)


def _mode(state: SteadyResult) -> str:
    return state.stability.least_damped.describe() if state.stability else "stability unknown"


def with_state(r: SteadyResult, o: Outcome) -> SteadyResult:
    """The answer `r` carrying the numbers of the state a release reaches (unstable ones too),
    for reports: its status and message stay `r`'s."""
    if o.state is None or o.state is r:
        return r
    return dataclasses.replace(o.state, status=r.status, message=r.message, branches=r.branches,
                               converged=r.converged)


__all__ = ["BOUND_CONE", "BOUND_REL", "OUTCOMES", "Outcome", "outcome", "released_state",
           "run_length", "with_state"]
