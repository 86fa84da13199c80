"""Where a drop starts: the release states of the scenarios, in the paper's 11 unknowns.

* ``still-air`` (default): released at altitude with the wing spread (the geometric pose of the
  steady solver's start), a modest spin and descent speed, the body coned as the wing's pull
  dictates; the air is at rest.
* ``tunnel``: the vertical wind tunnel of the paper's tests: an up-flow whose speed is controlled
  to hold the model at its release height; the model is released with no vertical speed.
* ``hand-launch``: the tunnel entered by hand at very low spin, as the paper's 8 and 17 lb models
  were.
"""
from __future__ import annotations

import math

import numpy as np

from samara_mj.core.lunar import first_guess_rates, release_rates, start_from
from samara_mj.core.params import Params

SCENARIOS = ("still-air", "tunnel", "hand-launch")
#: spin of a hand launch, rad/s (2 Hz)
HAND_LAUNCH_SPIN = 2.0 * math.pi * 2.0


def in_tunnel(scenario: str) -> bool:
    """Whether the scenario holds the model in a tunnel's up-flow."""
    return scenario in ("tunnel", "hand-launch")


def release(p: Params, scenario: str, *, spin: float | None = None, sink: float | None = None
            ) -> tuple[np.ndarray, float]:
    """(q (11,) of the release, the tunnel's initial up-flow m/s) of a scenario; spin (rad/s) and
    sink (m/s) replace the scenario's own when given."""
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario: expected one of {SCENARIOS}, got {scenario!r}")
    _, guess_sink = first_guess_rates(p)
    release_spin, release_sink = release_rates(p)
    if spin is None:
        spin = HAND_LAUNCH_SPIN if scenario == "hand-launch" else release_spin
    tunnel = in_tunnel(scenario)
    if sink is None:
        sink = 0.0 if tunnel else release_sink
    return start_from(p, spin=spin, sink=sink), (guess_sink if tunnel else 0.0)


__all__ = ["HAND_LAUNCH_SPIN", "SCENARIOS", "in_tunnel", "release"]
