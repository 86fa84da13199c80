"""Layout of ``mjData.userdata`` for the aerodynamic callback (float64 slots), declared once.

The model builder reserves the space (:data:`N_USERDATA`); :mod:`samara_mj.mj.callback` fills
and reads it. The kernel's blocks (parameters, output) take their sizes from
:mod:`samara_mj.core.layout`, so the userdata cannot disagree with the kernel.
"""
from __future__ import annotations

from samara_mj.core.layout import O_SIZE, P_SIZE, slots
from samara_mj.core.tables import GRID_DEG

#: marks data that carries our aerodynamics (any other model's userdata is left alone)
MAGIC = 2718281.828459045
#: rows of the section table (cl, cd, cm) times its angles
N_TABLE = 3 * GRID_DEG.size

U, N_USERDATA = slots("U", (
    ("MAGIC", 1),        # MAGIC when configured
    ("SCALE", 1),        # factor on the aerodynamic loads (0 switches them off)
    ("INFLOW", 1),       # the last in-flow, m/s (NaN: none), the start of the next solve
    ("WIND", 6),         # air velocity at the centerbody c.m., then at the tip c.m., world, m/s
    ("CALLS", 1),        # kernel evaluations so far
    ("HOLD", 1),         # 1: evaluate once per step, hold over the Runge-Kutta stages
    ("HOLD_TIME", 1),    # time of the held evaluation, s
    ("TIMESTEP", 1),     # the model's time step, s
    ("HOLD_LOADS", 12),  # held loads in body axes: F1, M1 (centerbody), F2, M2 (tip)
    ("SCRATCH", 24),     # the callback's work space: R1, R2 (3 x 3 each), w1, w2 (world, rad/s)
    ("PARAMS", P_SIZE),  # the kernel's parameter vector (core.layout.P)
    ("OUT", O_SIZE),     # the kernel's output of the last evaluation (core.layout.O)
    ("TABLE", N_TABLE),  # the samara section table, (3, 361) row-major
))

__all__ = ["MAGIC", "N_TABLE", "N_USERDATA", "U"]
