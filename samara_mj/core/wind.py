"""The air a drop falls through: a steady wind with a height profile and Dryden turbulence.

The wind blows horizontally toward a fixed direction with the power-law profile
U(h) = U_ref (h / h_ref)^shear (shear 0: the same at every height). Continuous turbulence follows
the Dryden forms of MIL-F-8785C (section 3.7.2.2; the same forms as MIL-HDBK-1797): gust
components u (along the mean wind), v (across it) and w (vertical), frozen in the air and swept
past the vehicle at the speed it moves through the air, with spectra

    Phi_u(W) = sigma_u^2 (2 L_u / pi) / (1 + (L_u W)^2)
    Phi_w(W) = sigma_w^2 (L_w / pi) (1 + 3 (L_w W)^2) / (1 + (L_w W)^2)^2   (and v like w)

and, below 1000 ft, the low-altitude intensities and scales (h in ft, W20 the wind speed at
20 ft that sets the severity: 15 kt light, 30 kt moderate, 45 kt severe):

    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2

Above 1000 ft the 1000-ft intensity is held (the medium- and high-altitude intensities of the
specification come from exceedance-probability charts that this model does not carry) and the
scale lengths grow linearly to the specification's 1750 ft at 2000 ft and stay there. Below 10 ft
the 10-ft values are used.

The u component is a first-order Gauss-Markov process, advanced exactly; v and w are the
second-order shaping filter (1 + sqrt(3) tau s) / (1 + tau s)^2, tau = L / V, driven so that its
variance is sigma^2, advanced by Euler-Maruyama (the sample step is 2 ms against tau >= 0.1 s).
The white noise is counter-based (a hash of the stream's key and the draw number), so a drop's
gusts depend only on its key, never on what else runs beside it.

Everything here is SI: heights and lengths m, speeds m/s, angles rad. A wind is one row of
:data:`W`; :func:`air_at` gives the air velocity at the two bodies.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from . import units
from .layout import slots
from .units import FOOT

#: height of the reference wind speed and of the turbulence severity W20, m (20 ft)
REF_HEIGHT = units.ft_to_m(20.0)
#: W20 of the specification's severities, m/s (MIL-F-8785C figure 10: 15, 30, 45 kt)
SEVERITY = {"none": 0.0, "light": units.kt_to_m_s(15.0), "moderate": units.kt_to_m_s(30.0),
            "severe": units.kt_to_m_s(45.0)}

W, W_SIZE = slots("W", (
    ("SPEED", 1),        # mean wind at REF_HEIGHT, m/s
    ("DIRECTION", 1),    # where the wind blows toward, rad from +X toward +Y
    ("SHEAR", 1),        # power-law exponent of the height profile
    ("GROUND", 1),       # height of the ground (world z), m
    ("W20", 1),          # turbulence severity: the wind speed at 20 ft, m/s; 0: no turbulence
    ("AIRSPEED", 1),     # the vehicle's speed through the air that sweeps the gusts past, m/s
    ("KEY", 2),          # the turbulence stream's key, two 32-bit halves
    ("COUNTER", 1),      # draws taken from the stream
    ("GUST", 5),         # filter states: u; v, v'; w, w' (m/s and m)
))


def wind_row(*, speed: float = 0.0, direction: float = 0.0, shear: float = 0.0,
             ground: float = 0.0, w20: float = 0.0, airspeed: float = 20.0,
             key: int = 0) -> np.ndarray:
    """One wind (W_SIZE,). speed : mean wind at 20 ft, m/s. direction : where it blows toward,
    rad from +X toward +Y. shear : profile exponent (1/7 over open ground; 0 uniform). ground :
    world z of the ground, m. w20 : turbulence severity, m/s (:data:`SEVERITY`). airspeed : the
    speed at which the vehicle moves through the air (its descent), m/s. key : the turbulence
    stream, an integer in [0, 2^64)."""
    for name, v in (("speed", speed), ("shear", shear), ("w20", w20), ("airspeed", airspeed)):
        if not (math.isfinite(v) and v >= 0.0):
            raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
    if not math.isfinite(direction) or not math.isfinite(ground):
        raise ValueError("direction, ground: must be finite")
    if w20 > 0.0 and airspeed <= 0.0:
        raise ValueError("airspeed: must be > 0 with turbulence")
    if not (isinstance(key, (int, np.integer)) and 0 <= int(key) < 2**64):
        raise ValueError(f"key: must be an integer in [0, 2^64), got {key!r}")
    row = np.zeros(W_SIZE)
    row[W.SPEED], row[W.DIRECTION], row[W.SHEAR] = speed, direction, shear
    row[W.GROUND], row[W.W20], row[W.AIRSPEED] = ground, w20, airspeed
    row[W.KEY], row[W.KEY + 1] = float(int(key) >> 32), float(int(key) & 0xFFFFFFFF)
    return row


@numba.njit(cache=True, error_model="numpy")
def dryden_scales(h, w20):
    """(sigma_u, sigma_v, sigma_w) m/s and (L_u, L_v, L_w) m of the turbulence at height h, m,
    for severity w20, m/s (see the module's text; its forms take heights in ft, of FOOT m)."""
    hf = min(max(h / FOOT, 10.0), 1000.0)
    d = 0.177 + 0.000823 * hf
    sig_w = 0.1 * w20
    sig_u = sig_w / d ** 0.4
    l_w = hf * FOOT
    l_u = hf / d ** 1.2 * FOOT
    above = h / FOOT
    if above > 1000.0:
        top = 1750.0 * FOOT
        f = min((above - 1000.0) / 1000.0, 1.0)
        l_w = l_w + f * (top - l_w)
        l_u = l_u + f * (top - l_u)
    return sig_u, sig_u, sig_w, l_u, l_u, l_w


@numba.njit(cache=True)
def _mix(z):
    """splitmix64's finalizer: a well-mixed 64-bit word from z."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@numba.njit(cache=True, error_model="numpy")
def _normals(w):
    """Four standard normal draws from the stream of wind row w; advances its counter."""
    key = (np.uint64(w[W.KEY]) << np.uint64(32)) | np.uint64(w[W.KEY + 1])
    base = np.uint64(w[W.COUNTER])
    w[W.COUNTER] += 2.0
    out = np.empty(4)
    for k in range(2):
        z = _mix(key ^ ((base + np.uint64(k + 1)) * np.uint64(0x9E3779B97F4A7C15)))
        # two uniforms in (0, 1] from the two 32-bit halves
        u1 = (float(z >> np.uint64(32)) + 1.0) / 4294967296.0
        u2 = (float(z & np.uint64(0xFFFFFFFF)) + 0.5) / 4294967296.0
        r = math.sqrt(-2.0 * math.log(u1))
        out[2 * k] = r * math.cos(2.0 * math.pi * u2)
        out[2 * k + 1] = r * math.sin(2.0 * math.pi * u2)
    return out


@numba.njit(cache=True, error_model="numpy")
def _second_order(w, at, sigma, tau, n, dt):
    """Advance the (1 + sqrt(3) tau s) / (1 + tau s)^2 filter at w[at:at+2] by dt with the
    normal draw n; its output variance is sigma^2 (white-noise intensity sigma^2 tau)."""
    x1, x2 = w[at], w[at + 1]
    drive = sigma * math.sqrt(tau / dt) * n
    w[at] = x1 + dt * x2
    w[at + 1] = x2 + dt * (drive - x1 - 2.0 * tau * x2) / (tau * tau)
    return x1 + math.sqrt(3.0) * tau * x2


@numba.njit(cache=True, error_model="numpy")
def air_at(w, z1, z2, dt, out):
    """The air velocity at the centerbody (height z1, m) and at the tip (z2), world, m/s, into
    out (6,); advances the turbulence of wind row w (W_SIZE,) by dt, s (0: not at all)."""
    h1 = max(z1 - w[W.GROUND], 0.1)
    h2 = max(z2 - w[W.GROUND], 0.1)
    cd, sd = math.cos(w[W.DIRECTION]), math.sin(w[W.DIRECTION])
    gu = gv = gw = 0.0
    if w[W.W20] > 0.0:
        hc = 0.5 * (h1 + h2)
        su, sv, sw, lu, lv, lw = dryden_scales(hc, w[W.W20])
        v_air = w[W.AIRSPEED]
        n = _normals(w) if dt > 0.0 else np.zeros(4)
        if dt > 0.0:
            a = math.exp(-v_air * dt / lu)
            w[W.GUST] = a * w[W.GUST] + su * math.sqrt(1.0 - a * a) * n[0]
        gu = w[W.GUST]
        if dt > 0.0:
            gv = _second_order(w, W.GUST + 1, sv, lv / v_air, n[1], dt)
            gw = _second_order(w, W.GUST + 3, sw, lw / v_air, n[2], dt)
        else:
            gv = w[W.GUST + 1] + math.sqrt(3.0) * lv / v_air * w[W.GUST + 2]
            gw = w[W.GUST + 3] + math.sqrt(3.0) * lw / v_air * w[W.GUST + 4]
    if w[W.SHEAR] == 0.0:
        m1 = m2 = w[W.SPEED]
    else:
        m1 = w[W.SPEED] * (h1 / REF_HEIGHT) ** w[W.SHEAR]
        m2 = w[W.SPEED] * (h2 / REF_HEIGHT) ** w[W.SHEAR]
    # the gust is one field at the vehicle (its size, under a foot, is far below the smallest
    # scale length, 10 ft); the mean wind is taken at each body's height
    for k, m in ((0, m1), (3, m2)):
        out[k] = (m + gu) * cd - gv * sd
        out[k + 1] = (m + gu) * sd + gv * cd
        out[k + 2] = gw


__all__ = ["REF_HEIGHT", "SEVERITY", "W", "W_SIZE", "air_at", "dryden_scales", "wind_row"]
