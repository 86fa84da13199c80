"""The plan of a dispersion study: what varies and how, the samples, and the drop of each sample.

A study varies configuration keys (in their configuration units, e.g. ``wing.tip_mass_lbm``) and
the keys of the release and of the air below, each by a distribution:

* ``normal:MEAN:SD``, ``uniform:LOW:HIGH``, ``pct:P`` (the nominal value +-P %, uniform), or a
  bare number (fixed at it).

The samples are quasi-random points of the unit cube (scrambled Sobol by default, Latin
hypercube, or Saltelli's scheme for Sobol sensitivity indices), one dimension per spread key,
mapped through each distribution's inverse. A tumbling release adds six dimensions of its own (a
uniformly random attitude, the direction and size of the release rates). Each sample's
turbulence stream is keyed by the seed and the sample's index, so every sample is fixed by
(seed, index) alone: the same seed gives the same study on any number of workers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Iterator, Mapping, Sequence

import numpy as np
from scipy.special import ndtri
from scipy.stats import qmc

from samara_mj.core import units
from samara_mj.core.config import ConfigError, config_value, key_kind, update_params
from samara_mj.core.lunar import first_guess_rates, release_rates
from samara_mj.core.params import Params
from samara_mj.core.wind import REF_HEIGHT, SEVERITY, wind_row
from samara_mj.sim.batch import DropCase
from samara_mj.sim.drop import DropOptions
from samara_mj.sim.scenarios import Carrier, uniform_direction, uniform_rotation

from .keys import KINDS, MAX_SAMPLES, RELEASES, SAMPLINGS, SETTLE, STUDY_KEYS

class PlanError(ValueError):
    """A study that cannot be planned (the message names the flag or key)."""


@dataclass(frozen=True)
class Vary:
    """One key's distribution. kind : one of KINDS; a, b : (mean, sd), (low, high), (P, -) or
    (value, -), in the key's unit."""

    key: str
    kind: str
    a: float
    b: float = 0.0

    @property
    def spread(self) -> bool:
        """Whether the key takes more than one value."""
        if self.kind == "normal":
            return self.b > 0.0
        if self.kind == "uniform":
            return self.b > self.a
        if self.kind == "pct":
            return self.a > 0.0
        return False

    def value(self, u: float, nominal: float) -> float:
        """The key's value at the unit-cube coordinate u in (0, 1)."""
        if self.kind == "normal":
            return self.a + self.b * float(ndtri(u)) if self.b > 0.0 else self.a
        if self.kind == "uniform":
            return self.a + (self.b - self.a) * u
        if self.kind == "pct":
            return nominal * (1.0 + units.pct_to_fraction(self.a) * (2.0 * u - 1.0))
        return self.a

    def describe(self) -> str:
        """The distribution in words."""
        return {"normal": f"normal, mean {self.a:g}, sd {self.b:g}",
                "uniform": f"uniform from {self.a:g} to {self.b:g}",
                "pct": f"nominal +-{self.a:g} % (uniform)"}.get(self.kind, f"fixed at {self.a:g}")

    def spec(self) -> str:
        """The distribution as --vary writes it (after KEY=)."""
        return {"normal": f"normal:{self.a!r}:{self.b!r}", "uniform": f"uniform:{self.a!r}:{self.b!r}",
                "pct": f"pct:{self.a!r}"}.get(self.kind, repr(self.a))


def parse_vary(text: str) -> Vary:
    """``KEY=normal:MEAN:SD`` | ``KEY=uniform:LOW:HIGH`` | ``KEY=pct:P`` | ``KEY=VALUE``."""
    key, eq, spec = text.partition("=")
    key = key.strip()
    example = "e.g. --vary wing.tip_mass_lbm=normal:0.1065:0.002"
    if not eq or not key or not spec.strip():
        raise PlanError(f"--vary {text!r}: expected KEY=DISTRIBUTION, {example}")
    parts = [s.strip() for s in spec.split(":")]
    kind = parts[0].lower()
    sizes = {"normal": 3, "uniform": 3, "pct": 2}

    def num(s: str, what: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise PlanError(f"--vary {text!r}: {what} must be a number, got {s!r}") from None
        if not math.isfinite(v) or abs(v) > 1e12:
            raise PlanError(f"--vary {text!r}: {what} must be finite and within 1e12")
        return v

    if kind in sizes:
        if len(parts) != sizes[kind]:
            form = {"normal": "normal:MEAN:SD", "uniform": "uniform:LOW:HIGH", "pct": "pct:P"}
            raise PlanError(f"--vary {text!r}: expected {key}={form[kind]}")
        if kind == "normal":
            v = Vary(key, kind, num(parts[1], "MEAN"), num(parts[2], "SD"))
            if v.b < 0:
                raise PlanError(f"--vary {text!r}: SD must be >= 0")
        elif kind == "uniform":
            v = Vary(key, kind, num(parts[1], "LOW"), num(parts[2], "HIGH"))
            if v.b < v.a:
                raise PlanError(f"--vary {text!r}: HIGH must be >= LOW")
        else:
            v = Vary(key, kind, num(parts[1], "P"))
            if not 0.0 <= v.a < 100.0:
                raise PlanError(f"--vary {text!r}: P must be from 0 to below 100 (%)")
    elif len(parts) == 1:
        v = Vary(key, "fixed", num(parts[0], "the value"))
    else:
        raise PlanError(f"--vary {text!r}: unknown distribution {parts[0]!r}; expected one of "
                        "normal, uniform, pct, or a number")
    check_key(v.key, f"--vary {text!r}")
    return v


def check_key(key: str, where: str) -> None:
    """PlanError unless `key` is a study key or a numeric configuration key."""
    if key in STUDY_KEYS:
        return
    try:
        kind = key_kind(key)
    except ConfigError:
        keys = ", ".join(sorted(STUDY_KEYS))
        raise PlanError(f"{where}: unknown key {key!r}; a numeric configuration key (see "
                        f"`samara defaults`) or one of {keys}") from None
    if kind not in ("number", "int"):
        raise PlanError(f"{where}: {key} is not a number; only numeric keys can vary")


@dataclass(frozen=True)
class Study:
    """What a dispersion study runs (see the module's text).

    params : the nominal configuration. varies : the distributions (one per key). n : samples.
    seed : fixes the samples and the turbulence. sampling : one of SAMPLINGS. release : "still"
    (the still-air release with the carrier's speed and attitude) or "tumble". budget : the
    altitude a sample may lose before lunar rotation, m (None: no budget). duration : s of flight
    at most per sample. settle : the lunar-rotation tolerances (SETTLE).
    """

    params: Params
    varies: tuple[Vary, ...] = ()
    n: int = 64
    seed: int = 0
    sampling: str = "sobol"
    release: str = "still"
    budget: float | None = None
    duration: float = 40.0
    settle: Mapping[str, float] = field(default_factory=lambda: dict(SETTLE))

    def __post_init__(self):
        if not (isinstance(self.n, int) and 1 <= self.n <= MAX_SAMPLES):
            raise PlanError(f"--n: expected a whole number from 1 to {MAX_SAMPLES}, got {self.n!r}")
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**63):
            raise PlanError(f"--seed: expected a whole number from 0 to 2^63 - 1, got {self.seed!r}")
        if self.sampling not in SAMPLINGS:
            raise PlanError(f"--sampling: expected one of {SAMPLINGS}, got {self.sampling!r}")
        if self.release not in RELEASES:
            raise PlanError(f"--release: expected one of {RELEASES}, got {self.release!r}")
        seen = set()
        for v in self.varies:
            if v.key in seen:
                raise PlanError(f"--vary: {v.key} is given twice")
            seen.add(v.key)
        if self.budget is not None and not (math.isfinite(self.budget) and self.budget > 0):
            raise PlanError("--altitude-budget-ft: must be a finite number > 0")
        if self.sampling == "saltelli":
            if not self.spread_keys:
                raise PlanError("--sampling saltelli: needs at least one key with a spread")
            d = self.dimensions
            fits = saltelli_base(self) * (2 * d + 2)
            if fits != self.n:
                raise PlanError(f"--n {self.n}: the Saltelli scheme takes N (2 D + 2) samples "
                                f"for D = {d} dimensions; use --n {fits} or "
                                f"{fits + 2 * d + 2}")

    @property
    def spread_keys(self) -> tuple[Vary, ...]:
        """The keys that take more than one value, in the order given."""
        return tuple(v for v in self.varies if v.spread)

    @property
    def dimensions(self) -> int:
        """Dimensions of the sample cube: the spread keys, and six for a tumble."""
        return len(self.spread_keys) + (6 if self.release == "tumble" else 0)

    @property
    def tolerance_only(self) -> bool:
        """Whether only the configuration varies (no release or air key, no tumble): the
        steady solver can then answer each sample."""
        return self.release == "still" and not any(v.key in STUDY_KEYS for v in self.varies)


def unit_samples(study: Study) -> np.ndarray:
    """The samples' coordinates in the unit cube (n, dimensions), open at both ends."""
    d = study.dimensions
    if d == 0:
        return np.full((study.n, 0), 0.5)
    if study.sampling == "saltelli":
        u = _saltelli(study.seed, saltelli_base(study), d)
    elif study.sampling == "lhs":
        u = qmc.LatinHypercube(d=d, seed=np.random.default_rng(study.seed)).random(study.n)
    else:
        sobol = qmc.Sobol(d=d, scramble=True, seed=np.random.default_rng(study.seed))
        m = max(0, math.ceil(math.log2(study.n)))
        u = sobol.random_base2(m)[:study.n]  # a whole power of two, then the first n
    return np.clip(u, 1e-12, 1.0 - 1e-12)


def saltelli_base(study: Study) -> int:
    """N of Saltelli's scheme for this study's n: n = N (2 D + 2)."""
    d = study.dimensions
    return max(1, study.n // (2 * d + 2))


def _saltelli(seed: int, base: int, d: int) -> np.ndarray:
    """Saltelli's cross sampling (SALib): rows A, AB_1..AB_D, BA_1..BA_D, B for N base points."""
    from SALib.sample import sobol as salib_sobol

    problem = {"num_vars": d, "names": [f"x{i}" for i in range(d)], "bounds": [[0.0, 1.0]] * d}
    return salib_sobol.sample(problem, base, calc_second_order=True, scramble=True, seed=seed)


def nominal_value(p: Params, key: str) -> float:
    """The key's nominal value in its unit for configuration p."""
    if key in STUDY_KEYS:
        default, _ = STUDY_KEYS[key]
        if default is not None:
            return default
        spin, sink = release_rates(p)
        return units.rad_s_to_hz(spin) if key == "release.spin_hz" else units.m_s_to_ft_s(sink)
    return float(config_value(p, key))


@dataclass(frozen=True)
class Sample:
    """One sample: its index, the value of every key given (key unit), and its drop."""

    index: int
    values: Mapping[str, float]
    case: DropCase | None
    error: str = ""


def turbulence_key(seed: int, index: int) -> int:
    """The turbulence stream of sample `index` of a study with `seed` (64 bits)."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1, np.uint64)[0])


def sample_maker(study: Study) -> Callable[[int], Sample]:
    """A function of a sample's index that makes that sample (its drop planned then, not
    before): a study of many samples starts at once and holds only the samples in flight. The
    unit-cube coordinates of all of them are drawn first (8 bytes a dimension a sample)."""
    u = unit_samples(study)
    spread = study.spread_keys
    p0 = study.params
    nominal = {v.key: nominal_value(p0, v.key) for v in study.varies}
    column = {v.key: spread.index(v) for v in spread}

    def make(i: int) -> Sample:
        values = {v.key: v.value(float(u[i, column[v.key]]) if v.spread else 0.5,
                                 nominal[v.key]) for v in study.varies}
        tumble = u[i, len(spread):] if study.release == "tumble" else None
        try:
            return Sample(i, values, _case(study, i, values, tumble))
        except (ConfigError, ValueError) as err:
            return Sample(i, values, None, " ".join(str(err).split()))
    return make


def iter_samples(study: Study) -> Iterator[Sample]:
    """Every sample of the study in order, each planned when it is asked for."""
    make = sample_maker(study)
    return (make(i) for i in range(study.n))


def samples(study: Study) -> list[Sample]:
    """Every sample of the study, with its drop (a sample whose configuration is invalid keeps
    its values and the reason, and no drop)."""
    return list(iter_samples(study))


def sample(study: Study, index: int) -> Sample:
    """Sample `index` of the study alone (the same as samples(study)[index])."""
    if not 0 <= index < study.n:
        raise IndexError(f"sample {index}: the study has samples 0 to {study.n - 1}")
    return sample_maker(study)(index)


def _key(values: Mapping[str, float], p: Params, key: str) -> float:
    return values[key] if key in values else nominal_value(p, key)


def _case(study: Study, index: int, values: Mapping[str, float], tumble) -> DropCase:
    """The drop of one sample."""
    config = {k: v for k, v in values.items() if k not in STUDY_KEYS}
    for k, v in config.items():
        if key_kind(k) == "int":
            config[k] = int(round(v))
    p = update_params(study.params, config) if config else study.params
    get = lambda k: _key(values, p, k)  # noqa: E731
    altitude = units.ft_to_m(get("release.altitude_ft"))
    if not (math.isfinite(altitude) and altitude > 1.0):
        raise ValueError(f"release.altitude_ft: must be above 3 ft, got {get('release.altitude_ft'):g}")
    spin = units.hz_to_rad_s(get("release.spin_hz"))
    sink = units.ft_s_to_m_s(get("release.sink_ft_s"))
    if study.release == "tumble":
        if "release.spin_hz" not in values:
            spin = 0.0
        if "release.sink_ft_s" not in values:
            sink = 0.0
    for name, v in (("release.spin_hz", spin), ("release.sink_ft_s", sink)):
        if not (math.isfinite(v) and 0.0 <= v <= 1e4):
            raise ValueError(f"{name}: must be from 0 to 1e4, got {v:g}")
    # the air at the release height, which the carrier flies through
    heading = math.radians(get("release.heading_deg"))
    airspeed = units.ft_s_to_m_s(get("release.speed_ft_s"))
    w_speed = units.ft_s_to_m_s(get("wind.speed_ft_s"))
    w_dir = math.radians(get("wind.direction_deg"))
    shear = get("wind.shear")
    w20 = units.ft_s_to_m_s(get("wind.w20_ft_s"))
    if w_speed < 0 or shear < 0 or w20 < 0 or airspeed < 0:
        raise ValueError("wind.speed_ft_s, wind.shear, wind.w20_ft_s and release.speed_ft_s must "
                         "be >= 0")
    mean_at_release = w_speed * (altitude / REF_HEIGHT) ** shear if w_speed > 0 else 0.0
    velocity = (airspeed * math.cos(heading) + mean_at_release * math.cos(w_dir),
                airspeed * math.sin(heading) + mean_at_release * math.sin(w_dir), 0.0)
    pitch, roll = math.radians(get("release.pitch_deg")), math.radians(get("release.roll_deg"))
    attitude = _attitude(pitch, roll) if (pitch or roll) else None
    rates = (0.0, 0.0, 0.0)
    if tumble is not None:
        attitude = uniform_rotation(tumble[0:3])
        rate = units.hz_to_rad_s(get("release.tumble_rate_hz")) * float(tumble[5])
        rates = tuple(rate * uniform_direction(tumble[3:5]))
    carrier = Carrier(velocity=velocity, attitude=attitude, rates=rates)
    wind = None
    if w_speed > 0 or w20 > 0:
        _, guess_sink = first_guess_rates(p)
        wind = wind_row(speed=w_speed, direction=w_dir, shear=shear, w20=w20,
                        airspeed=max(guess_sink, 1.0), key=turbulence_key(study.seed, index))
    options = DropOptions(duration=study.duration, altitude=altitude, spin=spin, sink=sink,
                          stop_at_ground=True, **study.settle)
    return DropCase(p, options, carrier=carrier, wind=wind)


def _attitude(pitch: float, roll: float) -> np.ndarray:
    """The rotation of a pitch about Y, then a roll about X (rad), world axes."""
    cp, sp, cr, sr = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return Rx @ Ry


def severity_w20_ft_s(name: str) -> float:
    """W20 of a turbulence severity (none, light, moderate, severe), ft/s."""
    if name not in SEVERITY:
        raise PlanError(f"--turbulence: expected one of {tuple(SEVERITY)}, got {name!r}")
    return units.m_s_to_ft_s(SEVERITY[name])


def with_fixed(varies: Sequence[Vary], key: str, value: float) -> tuple[Vary, ...]:
    """The distributions with `key` fixed at `value` unless it is already given."""
    if any(v.key == key for v in varies):
        return tuple(varies)
    return tuple(varies) + (Vary(key, "fixed", value),)



__all__ = ["KINDS", "MAX_SAMPLES", "PlanError", "RELEASES", "SAMPLINGS", "SETTLE", "STUDY_KEYS",
           "Sample", "Study", "Vary", "check_key", "iter_samples", "nominal_value", "parse_vary",
           "sample", "sample_maker", "saltelli_base", "samples", "severity_w20_ft_s",
           "turbulence_key", "unit_samples", "with_fixed"]
