"""What a dispersion study found: statistics of each output, the fractions that reach lunar
rotation (and within the altitude budget), why the others did not, and which keys drive the
spread.

Sensitivity: with the Saltelli plan, first-order and total Sobol indices (SALib's estimators,
with their bootstrap confidence intervals) of each output to each spread key, computed where every
sample has the output (lunar rotation reached by all) and, for the reached fraction, of the 0/1
outcome itself; otherwise Spearman rank correlations over the samples that have the output.
All values are in SI here; :mod:`samara_mj.studies.dispersion.write` converts them.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from samara_mj.core import units

from .plan import saltelli_base
from .run import DispersionResult, SampleResult

#: the outputs summarised: name, the SampleResult attribute or a function of one, SI unit
OUTPUTS = ("sink_rate", "spin_rate", "cone_angle", "time_to_steady", "altitude_lost",
           "drift_speed", "scan_pitch", "max_tension")
#: each output's column name in the user's unit and its conversion from SI (all linear)
UNITS = {
    "sink_rate": ("sink_rate_ft_s", units.m_s_to_ft_s),
    "spin_rate": ("spin_rate_hz", units.rad_s_to_hz),
    "cone_angle": ("cone_angle_deg", math.degrees),
    "time_to_steady": ("time_to_steady_s", float),
    "altitude_lost": ("altitude_lost_ft", units.m_to_ft),
    "drift_speed": ("drift_speed_ft_s", units.m_s_to_ft_s),
    "scan_pitch": ("scan_pitch_ft", units.m_to_ft),
    "max_tension": ("max_tension_lbf", units.n_to_lbf),
}
#: percentiles reported
PERCENTILES = (5, 50, 95)
#: the outcome class of a sample in lunar rotation (the others are named by their reason)
IN_LUNAR_ROTATION = "lunar rotation"
#: bootstrap resamples of the outcome shares, and the seed that makes them reproducible
BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED = 2000, 0
#: the confidence level of the shares' intervals
CONFIDENCE = 0.95
#: bootstrap draws (sample indices) made at once (8 bytes each)
_DRAWS_AT_ONCE = 1 << 22


@dataclass(frozen=True)
class Share:
    """The share of the samples in one outcome class: count, fraction, and its percentile
    bootstrap interval (lo, hi) at CONFIDENCE."""

    count: int
    fraction: float
    lo: float
    hi: float


def class_shares(labels, *, resamples: int = BOOTSTRAP_RESAMPLES,
                 seed: int = BOOTSTRAP_SEED) -> dict[str, Share]:
    """Each outcome class's share of `labels` (one class name a sample) with a percentile
    bootstrap interval: the samples drawn again with replacement `resamples` times (a fixed
    seed: the same study gives the same interval), the class's fraction in each draw, its
    (1 - CONFIDENCE) / 2 and (1 + CONFIDENCE) / 2 quantiles. The lunar-rotation class first,
    the others by name."""
    labels = np.asarray(list(labels), dtype=object)
    n = labels.size
    if n == 0:
        return {}
    names = sorted(set(labels.tolist()), key=lambda c: (c != IN_LUNAR_ROTATION, c))
    hits = {name: labels == name for name in names}
    boots = {name: np.empty(resamples) for name in names}
    rng = np.random.default_rng(seed)
    rows = max(1, _DRAWS_AT_ONCE // n)  # the draws a block at a time: the same numbers as all
    for a in range(0, resamples, rows):  # at once, in bounded memory
        draws = rng.integers(0, n, size=(min(rows, resamples - a), n))
        for name in names:
            boots[name][a:a + draws.shape[0]] = hits[name][draws].mean(axis=1)
    out = {}
    for name in names:
        hit, boot = hits[name], boots[name]
        lo, hi = np.quantile(boot, [(1 - CONFIDENCE) / 2, (1 + CONFIDENCE) / 2])
        out[name] = Share(int(hit.sum()), float(hit.mean()), float(lo), float(hi))
    return out


def output(r: SampleResult, name: str) -> float:
    """One output of a sample, SI, NaN where the sample does not have it.

    drift_speed : m/s, the c.g.'s horizontal speed in lunar rotation. scan_pitch : m, how far the
    sensor's scan circle shrinks each revolution (sink per revolution times tan(cone): the spacing
    of the spiral's turns on the ground)."""
    if name == "drift_speed":
        return math.hypot(*r.drift) if r.drift is not None else math.nan
    if name == "scan_pitch":
        if r.sink_rate is None or not r.spin_rate:
            return math.nan
        return r.sink_rate * 2.0 * math.pi / abs(r.spin_rate) * math.tan(r.cone_angle)
    v = getattr(r, name)
    return math.nan if v is None else float(v)


def column(result: DispersionResult, name: str) -> np.ndarray:
    """One output of every sample (n,), SI, NaN where a sample does not have it."""
    return np.array([output(r, name) for r in result.results])


def user_column(result: DispersionResult, name: str) -> np.ndarray:
    """One output of every sample (n,) in the user's unit (UNITS), NaN where missing."""
    conv = UNITS[name][1]
    return np.array([conv(x) if math.isfinite(x) else math.nan for x in column(result, name)])


@dataclass(frozen=True)
class Stat:
    """Statistics of one output over the samples that have it (SI)."""

    n: int
    mean: float
    sd: float
    minimum: float
    maximum: float
    percentiles: dict


def stat(x: np.ndarray) -> Stat | None:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return None
    return Stat(int(x.size), float(np.mean(x)), float(np.std(x, ddof=1)) if x.size > 1 else 0.0,
                float(np.min(x)), float(np.max(x)),
                {p: float(np.percentile(x, p)) for p in PERCENTILES})


@dataclass(frozen=True)
class Summary:
    """n samples; reached : fraction in lunar rotation; within_budget : fraction in lunar
    rotation within the altitude budget (None without one); reasons : why the others were not
    (reason -> count); outcomes : each outcome class (IN_LUNAR_ROTATION or the reason) -> Share,
    with its bootstrap interval; stats : output -> Stat; sensitivity : method ("sobol" or "spearman") and
    output -> key -> index (or (S1, S1 conf, ST, ST conf) for Sobol); notes : lines about what
    could not be computed."""

    n: int
    reached: float
    within_budget: float | None
    reasons: dict
    stats: dict
    sensitivity_method: str
    sensitivity: dict
    notes: tuple[str, ...]
    outcomes: dict = field(default_factory=dict)


def summarize(result: DispersionResult) -> Summary:
    study = result.study
    rs = result.results
    n = len(rs)
    reached = np.array([r.reached for r in rs], dtype=float)
    budget = study.budget
    within = None if budget is None else float(np.mean([r.within(budget) for r in rs]))
    reasons = dict(sorted(Counter(r.reason for r in rs if not r.reached).items()))
    columns = {name: column(result, name) for name in OUTPUTS}
    stats_ = {name: stat(x) for name, x in columns.items()}
    keys = [v.key for v in study.spread_keys]
    notes: list[str] = []
    sens: dict = {}
    method = "none"
    if keys and study.sampling == "saltelli":
        method = "sobol"
        sens, notes = _sobol(study, keys, reached, columns)
    elif keys:
        method = "spearman"
        X = np.array([[r.values[k] for k in keys] for r in rs])
        for name, y in [("reached", reached)] + list(columns.items()):
            ok = np.isfinite(y)
            if ok.sum() < 3 or np.ptp(y[ok]) == 0.0:
                continue
            sens[name] = {}
            for j, k in enumerate(keys):
                xj = X[ok, j]
                if np.ptp(xj) == 0.0:
                    continue
                rho = stats.spearmanr(xj, y[ok]).statistic
                sens[name][k] = float(rho)
    outcomes = class_shares(IN_LUNAR_ROTATION if r.reached else r.reason for r in rs)
    return Summary(n, float(reached.mean()) if n else 0.0, within, reasons, stats_, method, sens,
                   tuple(notes), outcomes)


def _sobol(study, keys, reached, columns):
    """Sobol indices (SALib) on the Saltelli plan."""
    from SALib.analyze import sobol as salib_sobol

    d = study.dimensions
    problem = {"num_vars": d, "names": keys + [f"tumble_{i}" for i in range(d - len(keys))],
               "bounds": [[0.0, 1.0]] * d}
    base = saltelli_base(study)
    out, notes = {}, []
    for name, y in [("reached", reached)] + list(columns.items()):
        y = np.asarray(y, dtype=float)
        if y.size != base * (2 * d + 2):
            notes.append(f"{name}: the plan is not a whole Saltelli plan")
            continue
        if not np.all(np.isfinite(y)):
            missing = int(np.sum(~np.isfinite(y)))
            notes.append(f"{name}: Sobol indices need it at every sample; {missing} of {y.size} "
                         "samples do not have it")
            continue
        if np.ptp(y) == 0.0:
            continue
        si = salib_sobol.analyze(problem, y, calc_second_order=True, print_to_console=False,
                                 seed=study.seed)
        out[name] = {k: (float(si["S1"][j]), float(si["S1_conf"][j]), float(si["ST"][j]),
                         float(si["ST_conf"][j])) for j, k in enumerate(keys)}
    return out, notes


__all__ = ["OUTPUTS", "PERCENTILES", "Stat", "Summary", "UNITS", "column", "output", "stat",
           "summarize", "user_column"]
