"""The names a dispersion study is planned with: its own keys, the releases, the samplings and
the tolerances of lunar rotation (no heavy imports: the command line reads these to build its
help)."""
from __future__ import annotations

import math

RELEASES = ("still", "tumble")
SAMPLINGS = ("sobol", "lhs", "saltelli")
KINDS = ("normal", "uniform", "pct", "fixed")

#: The study's own keys (release and air), their defaults in the key's unit, and what they are.
#: A default of None is the wing's own (the release rates of the still-air scenario).
STUDY_KEYS: dict[str, tuple[float | None, str]] = {
    "release.altitude_ft": (3000.0, "release height above the ground, ft"),
    "release.speed_ft_s": (0.0, "the carrier's speed through the air at release, ft/s"),
    "release.heading_deg": (0.0, "the carrier's heading, deg from +X toward +Y"),
    "release.spin_hz": (None, "spin at release, Hz (default the wing's release spin)"),
    "release.sink_ft_s": (None, "descent speed through the air at release, ft/s"),
    "release.pitch_deg": (0.0, "the vehicle's attitude at release: pitch of the whole, deg"),
    "release.roll_deg": (0.0, "the vehicle's attitude at release: roll of the whole, deg"),
    "release.tumble_rate_hz": (2.0, "a tumbling release: the largest rate of the tumble, Hz"),
    "wind.speed_ft_s": (0.0, "mean wind at 20 ft, ft/s"),
    "wind.direction_deg": (0.0, "where the wind blows toward, deg from +X toward +Y"),
    "wind.shear": (1.0 / 7.0, "exponent of the wind's height profile (0: uniform)"),
    "wind.w20_ft_s": (0.0, "turbulence severity: the wind at 20 ft of MIL-F-8785C, ft/s"),
}

#: Lunar rotation as a dispersion study declares it (engineering tolerances a scanning sensor
#: lives with; a single drop's defaults are a hundred times tighter): the means of two successive
#: 1-s windows of whole revolutions agree within 0.2 % (sink, spin) and 0.1 deg (cone), and within
#: every revolution the spin varies by less than 1 % and the cone by less than 0.5 deg.
SETTLE = {"rel_tol": 2e-3, "cone_tol": math.radians(0.1), "spread_spin": 1e-2,
          "spread_cone": math.radians(0.5)}
#: the most samples a study runs, as many as a sweep's points from the command line: every
#: sample's result is held until the study is written, and writing it takes about 3 KB a sample
#: more (its rows, its tables): about 300 MB for 100,000 samples, a few GB for a million
MAX_SAMPLES = 100_000


#: how each sample is answered: dropped, or by its steady state (the fast path)
METHODS = ("drop", "steady")


__all__ = ["KINDS", "MAX_SAMPLES", "METHODS", "RELEASES", "SAMPLINGS", "SETTLE", "STUDY_KEYS"]
