"""The wing variables a design finds, declared once: each one's configuration key and unit, its
conversion to SI, how the search scales it, how the matrices of solutions space it and its
physical bounds. Every part of the design (the search's coordinates, the matrices, the
interpolation, telling two designs apart, the result's SI wing and the report's paper units)
reads these rows instead of testing key names.

The search runs on the configuration's values (the numbers a designer gives and reads, and that
:func:`samara_mj.core.config.update_params` takes); a result holds the SI :class:`Wing`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from samara_mj.core import units


@dataclass(frozen=True)
class Variable:
    """One wing variable of the design.

    key : its configuration key (its value in `unit`); field : the :class:`Wing` attribute (SI)
    it gives; label : how it reads in a sentence; unit : the key's unit in words; to_si,
    from_si : the conversions between the two (:mod:`samara_mj.core.units`); log : the search
    and the interpolation take its logarithm (a factor of it matters, not an amount); step : one
    unit of the search's scaled coordinate (of the key's value, or of its logarithm where
    `log`); geometric : the matrices space it geometrically, and two designs differ in it by a
    relative amount (else evenly, and by an amount in SI); bounds : (lo, hi) that keep the wing
    physical, in the key's unit.
    """

    key: str
    field: str
    label: str
    unit: str
    to_si: Callable[[float], float]
    from_si: Callable[[float], float]
    log: bool
    step: float
    geometric: bool
    bounds: tuple[float, float]

    @property
    def name(self) -> str:
        """The key without its table ("span_in"): its name in the report."""
        return self.key.partition(".")[2]

    def coord(self, x):
        """The interpolation's coordinate of value(s) x (config units): ln x where `log`."""
        if not self.log:
            return x
        return np.log(x) if isinstance(x, np.ndarray) else math.log(x)

    def value(self, y):
        """The value(s) (config units) of interpolation coordinate(s) y: the inverse of coord."""
        if not self.log:
            return y if isinstance(y, np.ndarray) else float(y)
        return np.exp(y) if isinstance(y, np.ndarray) else math.exp(y)

    def scaled(self, x: float) -> float:
        """The search's scaled coordinate of value x (config units)."""
        return self.coord(x) / self.step

    def unscaled(self, z: float) -> float:
        """The value (config units) of scaled coordinate z."""
        return self.value(z * self.step)


#: the three wing variables, in the order of :data:`KEYS`: span linear in steps of 2 in, the
#: tip mass by factors of e, the tip-mass c.g. linear in steps of 10 % chord
VARIABLES: tuple[Variable, ...] = (
    Variable("wing.span_in", "span", "span", "in", units.in_to_m, units.m_to_in,
             log=False, step=2.0, geometric=True, bounds=(2.0, 40.0)),
    Variable("wing.tip_mass_lbm", "tip_mass", "tip mass", "lbm", units.lbm_to_kg,
             units.kg_to_lbm, log=True, step=1.0, geometric=True, bounds=(0.005, 2.0)),
    Variable("wing.tip_cg_pct_chord", "tip_cg", "c.g.", "% chord", units.pct_to_fraction,
             units.fraction_to_pct, log=False, step=10.0, geometric=False, bounds=(0.0, 100.0)),
)
#: the variables' configuration keys, in order (the configuration's wing-solution keys)
KEYS: tuple[str, ...] = tuple(v.key for v in VARIABLES)
#: the variables by configuration key and by Wing field
BY_KEY: dict[str, Variable] = {v.key: v for v in VARIABLES}
BY_FIELD: dict[str, Variable] = {v.field: v for v in VARIABLES}
#: bounds that keep the wing physical (config units)
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {v.key: v.bounds for v in VARIABLES}


@dataclass(frozen=True)
class Wing:
    """A wing of a design (SI): span, m; tip_mass, kg (the tip weight, without the half of the
    fabric that Params adds to it); tip_cg, the tip mass's c.g. as a fraction of the chord from
    the leading edge.

    given : the configuration values a wing of :meth:`of` was made of (the ones its steady state
    was solved with), which :meth:`config` gives back as they were: a conversion to SI and back
    can move the last digit (28 % -> 0.28 -> 28.000000000000004). Not compared, not copied by
    ``dataclasses.replace``.
    """

    span: float
    tip_mass: float
    tip_cg: float
    given: tuple[float, ...] | None = field(default=None, init=False, repr=False, compare=False)

    @classmethod
    def of(cls, x: Mapping[str, float]) -> "Wing":
        """The wing of configuration values {key: value} (every key of :data:`KEYS`)."""
        w = cls(**{v.field: float(v.to_si(x[v.key])) for v in VARIABLES})
        object.__setattr__(w, "given", tuple(float(x[k]) for k in KEYS))
        return w

    def config(self) -> dict[str, float]:
        """The configuration values {key: value}, in the order of :data:`KEYS`."""
        if self.given is not None:
            return dict(zip(KEYS, self.given))
        return {v.key: float(v.from_si(getattr(self, v.field))) for v in VARIABLES}


def distinct(a: Wing, b: Wing, tol: float = 1e-4) -> bool:
    """Whether two wings are two designs: some variable differs by more than `tol`, relatively
    where it is geometric, else in SI (the c.g.: a fraction of the chord)."""
    def apart(v: Variable) -> float:
        x, y = getattr(a, v.field), getattr(b, v.field)
        return abs(x / y - 1.0) if v.geometric else abs(x - y)
    return max(apart(v) for v in VARIABLES) > tol


def wing_words(x: Mapping[str, float]) -> str:
    """A wing's configuration values in words: "span 10.58 in, tip mass 0.0774 lbm, c.g. 21.6 %
    chord"."""
    return ", ".join(f"{v.label} {x[v.key]:.4g} {v.unit}" for v in VARIABLES)


__all__ = ["BY_FIELD", "BY_KEY", "DEFAULT_BOUNDS", "KEYS", "VARIABLES", "Variable", "Wing",
           "distinct", "wing_words"]
