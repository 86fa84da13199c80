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
from dataclasses import dataclass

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


@dataclass(frozen=True)
class Carrier:
    """How a carrier lets the vehicle go, on top of a scenario's release (SI, world axes).

    velocity : the carrier's velocity, added to both bodies, m/s (3,). attitude : a rotation
    (3, 3) that turns the released vehicle, as one rigid whole, about its c.g. (None: the
    scenario's pose). rates : an angular velocity added to the whole, rad/s (3,) (a tumble).
    """

    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude: tuple | None = None
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for name in ("velocity", "rates"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"{name}: expected three finite numbers, got {getattr(self, name)!r}")
        if self.attitude is not None:
            Q = np.asarray(self.attitude, dtype=float)
            if Q.shape != (3, 3) or not np.allclose(Q @ Q.T, np.eye(3), atol=1e-9) \
                    or np.linalg.det(Q) < 0:
                raise ValueError("attitude: expected a (3, 3) rotation matrix")

    @property
    def is_still(self) -> bool:
        """Whether the carrier changes nothing."""
        return (self.attitude is None and not np.any(self.velocity) and not np.any(self.rates))


def uniform_rotation(u) -> np.ndarray:
    """The rotation (3, 3) of three numbers in [0, 1) (3,), uniform over all rotations when
    they are (Shoemake's subgroup algorithm)."""
    u1, u2, u3 = (float(x) for x in u)
    a, b = math.sqrt(1.0 - u1), math.sqrt(u1)
    x, y = a * math.sin(2 * math.pi * u2), a * math.cos(2 * math.pi * u2)
    z, w = b * math.sin(2 * math.pi * u3), b * math.cos(2 * math.pi * u3)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def uniform_direction(u) -> np.ndarray:
    """The unit vector (3,) of two numbers in [0, 1) (2,), uniform over the sphere when they are."""
    z = 2.0 * float(u[0]) - 1.0
    r = math.sqrt(max(0.0, 1.0 - z * z))
    phi = 2.0 * math.pi * float(u[1])
    return np.array([r * math.cos(phi), r * math.sin(phi), z])


__all__ = ["Carrier", "HAND_LAUNCH_SPIN", "SCENARIOS", "in_tunnel", "release", "uniform_direction",
           "uniform_rotation"]
