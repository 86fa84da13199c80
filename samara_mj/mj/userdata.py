"""Layout of ``mjData.userdata`` for the aerodynamic callback (float64 slots).

The model builder reserves the space; :mod:`samara_mj.sim.callback` fills and reads it.
"""
from __future__ import annotations

from .aero import O_SIZE, P_SIZE

MAGIC = 2718281.828459045  # marks data that carries our aerodynamics
U_MAGIC, U_SCALE, U_INFLOW, U_WIND, U_CALLS, U_HOLD, U_HOLD_TIME, U_TIMESTEP = 0, 1, 2, 3, 6, 7, 8, 9
U_HOLD_LOADS = 10  # 12 slots: held loads in body axes
U_P = 24
U_OUT = U_P + P_SIZE + 2
U_TABLE = U_OUT + O_SIZE + 2
N_TABLE = 3 * 361
N_USERDATA = U_TABLE + N_TABLE
