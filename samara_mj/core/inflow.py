"""Momentum in-flow of the wing as a rotor, with a continuous extension where momentum theory fails.

The paper's windmill-brake formula (descent speed V_d = -W0, thrust T, disc area A = pi R^2):

    w_i = V_d / 2 - sqrt(V_d^2 / 4 - T / (2 rho A))

is used, unchanged, wherever its square root is real. It has no real root for T > 0 and
|V_d| < 2 v_h, v_h^2 = T / (2 rho A): slow descent (the vortex-ring and turbulent-wake states, the
first moments of every drop from rest), hover and slow climb. There it is continued by

    w_i = V_d / 2 + sqrt(v_h^2 - V_d^2 / 4),

which meets the paper's formula at V_d = +-2 v_h (w_i = +-v_h) and gives w_i = v_h at hover. In
thrust coefficient on the descent speed (a = w_i / V_d) the continuation is C_T = 1 + 4 (a - 1/2)^2:
a Glauert-type empirical branch that leaves the momentum curve at a = 1/2 (C_T = 1) and passes
C_T = 2 at a = 1, as the Glauert and Buhl corrections of wind-turbine codes do. In v_h units it
rises from 1 at hover to a peak of sqrt(2) at V_d = sqrt(2) v_h and returns to 1 at V_d = 2 v_h,
the shape of the measured vortex-ring in-flow. The result is finite and continuous for all finite
(V_d, T). In fast climb with positive thrust (V_d < -2 v_h, which a samara does not meet) the
paper's formula is kept as written although its root is the other branch of the momentum
quadratic.
"""
from __future__ import annotations

import math

import numba


@numba.njit(cache=True, error_model="numpy")
def induced_velocity(descent_speed: float, thrust: float, density: float, disc_area: float) -> float:
    """In-flow w_i, m/s, positive opposing the up-flow of descent (the paper's sign).

    descent_speed : V_d = -W0, the axial speed of descent relative to the air, m/s.
    thrust : T, the rotor force along the body axis, N (positive up).
    density : rho, kg/m^3. disc_area : pi R^2, m^2.
    """
    disc = 0.25 * descent_speed * descent_speed - thrust / (2.0 * density * disc_area)
    if disc >= 0.0:
        return 0.5 * descent_speed - math.sqrt(disc)
    return 0.5 * descent_speed + math.sqrt(-disc)
