"""The air each drop falls through, written into its userdata before every sample step.

:func:`blow` evaluates each drop's wind (:mod:`samara_mj.core.wind`: the mean wind at each body's
height and the Dryden gusts, advanced by the sample step) at the state the step starts from; the
aerodynamic callback reads it for the whole sample step. One pass serves one drop and a batch, as
the detection pass does.
"""
from __future__ import annotations

import numba
import numpy as np

from samara_mj.core.wind import air_at
from samara_mj.mj.userdata import U


@numba.njit(cache=True, error_model="numpy")
def blow(qpos, user, rows, dt, winds):
    """Set the air velocity of the drops `rows` (k,) int64 from their winds (n, W_SIZE),
    advancing the turbulence by dt, s: qpos (n, 14), user (n, nu)."""
    out = np.empty(6)
    for r in range(rows.shape[0]):
        i = rows[r]
        air_at(winds[i], qpos[i, 2], qpos[i, 9], dt, out)
        for k in range(6):
            user[i, U.WIND + k] = out[k]


__all__ = ["blow"]
