"""The one place where the paper's units meet SI.

The paper (and therefore the configuration files, the command line and the reports) speaks in
pound-mass, inches, lb·in^2, ft/s, Hz, degrees and percent; every engine works in SI, radians and
fractions. Every conversion in the project goes through the functions below (compiled kernels,
which cannot call them, read the constants: numba takes a module's float as a fixed number), so a
wrong factor can only live here.

All constants are exact by definition (international yard and pound, 1959; standard gravity for the
pound-force), except where they are derived from those by exact arithmetic. Each function takes a
float, an int, a numpy array or a sequence of numbers and returns a float or a numpy array.
"""
from __future__ import annotations

import math
from typing import Union

import numpy as np

ArrayLike = Union[float, int, np.ndarray, "list[float]", "tuple[float, ...]"]

#: 1 lbm in kg (exact).
LBM = 0.45359237
#: 1 in in m (exact).
INCH = 0.0254
#: 1 ft in m (exact).
FOOT = 0.3048
#: Standard gravity g0 in m/s^2 (exact), which defines the pound-force.
STANDARD_GRAVITY = 9.80665
#: 1 lbf in N: lbm * g0 = 4.4482216152605 N (exact).
LBF = 4.4482216152605
# The two below are the exact quotients correctly rounded to a double (computed in decimal); the
# float expressions LBF / FOOT and LBF / FOOT**4 land one ulp low.
#: 1 slug in kg: lbf s^2 / ft = 14.593902937206364829... kg.
SLUG = 14.593902937206364
#: 1 slug/ft^3 in kg/m^3: lbf s^2 / ft^4 = 515.37881839319620344... kg/m^3.
SLUG_PER_FT3 = 515.3788183931962
#: 1 lbm in^2 (the paper's "lb·in.^2" moment of inertia) in kg m^2.
LB_IN2 = LBM * INCH**2
#: 1 lbf/ft (the cords' "lb/ft" stiffness) in N/m (numerically equal to SLUG).
LBF_PER_FT = SLUG
#: 1 knot (international nautical mile, 1852 m, per hour) in m/s (exact quotient 1852 / 3600).
KNOT = 1852.0 / 3600.0
#: 1 Hz (revolutions per second) in rad/s.
HZ = 2.0 * math.pi
#: 1 deg in rad.
DEG = math.pi / 180.0
#: 100 % in the fraction it stands for.
PERCENT = 100.0


def _scale(x: ArrayLike, k: float) -> float | np.ndarray:
    """x * k; sequences become float arrays, scalars stay Python floats."""
    if isinstance(x, np.ndarray):
        return x * k
    if isinstance(x, (list, tuple)):
        return np.asarray(x, dtype=float) * k
    return float(x) * k


def _unscale(x: ArrayLike, k: float) -> float | np.ndarray:
    """x / k (divide rather than multiply by 1/k: the round trip x -> x*k -> /k is then exact more often)."""
    if isinstance(x, np.ndarray):
        return x / k
    if isinstance(x, (list, tuple)):
        return np.asarray(x, dtype=float) / k
    return float(x) / k


# --- mass -------------------------------------------------------------------------------------
def lbm_to_kg(x: ArrayLike) -> float | np.ndarray:
    """Mass, lbm -> kg."""
    return _scale(x, LBM)


def kg_to_lbm(x: ArrayLike) -> float | np.ndarray:
    """Mass, kg -> lbm."""
    return _unscale(x, LBM)


def slug_to_kg(x: ArrayLike) -> float | np.ndarray:
    """Mass, slug -> kg."""
    return _scale(x, SLUG)


def kg_to_slug(x: ArrayLike) -> float | np.ndarray:
    """Mass, kg -> slug."""
    return _unscale(x, SLUG)


# --- length -----------------------------------------------------------------------------------
def in_to_m(x: ArrayLike) -> float | np.ndarray:
    """Length, in -> m."""
    return _scale(x, INCH)


def m_to_in(x: ArrayLike) -> float | np.ndarray:
    """Length, m -> in."""
    return _unscale(x, INCH)


def ft_to_m(x: ArrayLike) -> float | np.ndarray:
    """Length, ft -> m."""
    return _scale(x, FOOT)


def m_to_ft(x: ArrayLike) -> float | np.ndarray:
    """Length, m -> ft."""
    return _unscale(x, FOOT)


# --- speed and acceleration -------------------------------------------------------------------
def ft_s_to_m_s(x: ArrayLike) -> float | np.ndarray:
    """Speed, ft/s -> m/s."""
    return _scale(x, FOOT)


def m_s_to_ft_s(x: ArrayLike) -> float | np.ndarray:
    """Speed, m/s -> ft/s."""
    return _unscale(x, FOOT)


def kt_to_m_s(x: ArrayLike) -> float | np.ndarray:
    """Speed, knots -> m/s."""
    return _scale(x, KNOT)


def ft_s2_to_m_s2(x: ArrayLike) -> float | np.ndarray:
    """Acceleration, ft/s^2 -> m/s^2."""
    return _scale(x, FOOT)


def m_s2_to_ft_s2(x: ArrayLike) -> float | np.ndarray:
    """Acceleration, m/s^2 -> ft/s^2."""
    return _unscale(x, FOOT)


# --- rotation ---------------------------------------------------------------------------------
def hz_to_rad_s(x: ArrayLike) -> float | np.ndarray:
    """Rotation rate, Hz (rev/s) -> rad/s."""
    return _scale(x, HZ)


def rad_s_to_hz(x: ArrayLike) -> float | np.ndarray:
    """Rotation rate, rad/s -> Hz (rev/s)."""
    return _unscale(x, HZ)


def deg_to_rad(x: ArrayLike) -> float | np.ndarray:
    """Angle, deg -> rad."""
    return _scale(x, DEG)


def rad_to_deg(x: ArrayLike) -> float | np.ndarray:
    """Angle, rad -> deg."""
    return _unscale(x, DEG)


# --- fractions ---------------------------------------------------------------------------------
def pct_to_fraction(x: ArrayLike) -> float | np.ndarray:
    """Share, % -> fraction (e.g. the tip-mass c.g., % chord -> fraction of the chord)."""
    return _unscale(x, PERCENT)


def fraction_to_pct(x: ArrayLike) -> float | np.ndarray:
    """Share, fraction -> %."""
    return _scale(x, PERCENT)


# --- inertia ----------------------------------------------------------------------------------
def lb_in2_to_kg_m2(x: ArrayLike) -> float | np.ndarray:
    """Moment of inertia, lbm in^2 (the paper's "lb·in.^2") -> kg m^2."""
    return _scale(x, LB_IN2)


def kg_m2_to_lb_in2(x: ArrayLike) -> float | np.ndarray:
    """Moment of inertia, kg m^2 -> lbm in^2."""
    return _unscale(x, LB_IN2)


# --- force, stiffness, density ----------------------------------------------------------------
def lbf_to_n(x: ArrayLike) -> float | np.ndarray:
    """Force, lbf -> N."""
    return _scale(x, LBF)


def n_to_lbf(x: ArrayLike) -> float | np.ndarray:
    """Force, N -> lbf."""
    return _unscale(x, LBF)


def lbf_per_ft_to_n_per_m(x: ArrayLike) -> float | np.ndarray:
    """Stiffness, lbf/ft (the paper's "lb/ft") -> N/m."""
    return _scale(x, LBF_PER_FT)


def n_per_m_to_lbf_per_ft(x: ArrayLike) -> float | np.ndarray:
    """Stiffness, N/m -> lbf/ft."""
    return _unscale(x, LBF_PER_FT)


def slug_ft3_to_kg_m3(x: ArrayLike) -> float | np.ndarray:
    """Density, slug/ft^3 -> kg/m^3."""
    return _scale(x, SLUG_PER_FT3)


def kg_m3_to_slug_ft3(x: ArrayLike) -> float | np.ndarray:
    """Density, kg/m^3 -> slug/ft^3."""
    return _unscale(x, SLUG_PER_FT3)


def lbf_ft_to_n_m(x: ArrayLike) -> float | np.ndarray:
    """Moment (torque), lbf ft -> N m."""
    return _scale(x, LBF * FOOT)


def n_m_to_lbf_ft(x: ArrayLike) -> float | np.ndarray:
    """Moment (torque), N m -> lbf ft."""
    return _unscale(x, LBF * FOOT)


__all__ = [
    "LBM", "INCH", "FOOT", "STANDARD_GRAVITY", "LBF", "SLUG", "SLUG_PER_FT3", "LB_IN2",
    "LBF_PER_FT", "KNOT", "HZ", "DEG", "PERCENT",
    "lbm_to_kg", "kg_to_lbm", "slug_to_kg", "kg_to_slug",
    "in_to_m", "m_to_in", "ft_to_m", "m_to_ft",
    "ft_s_to_m_s", "m_s_to_ft_s", "kt_to_m_s", "ft_s2_to_m_s2", "m_s2_to_ft_s2",
    "hz_to_rad_s", "rad_s_to_hz", "deg_to_rad", "rad_to_deg",
    "pct_to_fraction", "fraction_to_pct",
    "lb_in2_to_kg_m2", "kg_m2_to_lb_in2",
    "lbf_to_n", "n_to_lbf", "lbf_per_ft_to_n_per_m", "n_per_m_to_lbf_per_ft",
    "slug_ft3_to_kg_m3", "kg_m3_to_slug_ft3",
    "lbf_ft_to_n_m", "n_m_to_lbf_ft",
]
