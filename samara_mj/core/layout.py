"""The slot layouts of the float64 vectors the compiled kernels read and write, declared once.

Each layout is an ``IntEnum`` of offsets built from (name, size) pairs, with its total size
beside it. The packers (:func:`samara_mj.core.aero.pack`), the kernels (numba reads an
``IntEnum`` member as a constant) and the MuJoCo userdata (:mod:`samara_mj.mj.callback`, which
lays out its own block from these sizes) all read the same declaration, so they cannot disagree.
"""
from __future__ import annotations

from enum import IntEnum
from typing import Iterable


def slots(name: str, fields: Iterable[tuple[str, int]]) -> tuple[type[IntEnum], int]:
    """(IntEnum of the offsets of `fields`, total size): the fields laid end to end.

    fields : (NAME, size) pairs; a field of size n occupies offsets [offset, offset + n).
    """
    offsets: dict[str, int] = {}
    at = 0
    for field, size in fields:
        if size < 1:
            raise ValueError(f"{name}.{field}: size must be >= 1, got {size}")
        offsets[field] = at
        at += size
    return IntEnum(name, offsets), at


#: The packed configuration read by the aerodynamic kernel (SI; flags are 0.0 or 1.0).
P, P_SIZE = slots("P", (
    ("CHORD", 1),        # c, m
    ("SPAN", 1),         # S, m
    ("ROOT_Y", 1),       # y1w, m
    ("ROOT_Z", 1),       # z1w, m
    ("TIP_CG", 1),       # p, fraction of the chord from the leading edge
    ("RHO", 1),          # air density, kg/m^3
    ("BODY_AREA", 1),    # pi D^2 / 4, m^2
    ("CD_AXIAL", 1),     # centerbody axial drag coefficient on BODY_AREA
    ("CN_CROSS", 1),     # centerbody crossflow coefficient rescaled to BODY_AREA
    ("DISC_AREA", 1),    # pi R^2 of the in-flow's actuator disc, m^2
    ("STRIPS", 1),       # number of spanwise strips
    ("EXACT", 1),        # 1: strips on the flapped surface, in-flow along the spin axis
    ("XREF", 1),         # chordwise load point, fraction of the chord from the leading edge
    ("USE_CM", 1),       # 1: the table's moment coefficient is applied as a couple
    ("PITCH_ARM", 1),    # where the rod's own pitch rate is seen: chords behind the rod's middle
))

#: The kernel's output: loads (world axes, SI) and diagnostics.
O, O_SIZE = slots("O", (
    ("F1", 3),           # force on the centerbody c.m. (wing share + body drag), N
    ("M1", 3),           # moment about the centerbody c.m., N m
    ("F2", 3),           # force on the tip c.m., N
    ("M2", 3),           # moment about the tip c.m., N m
    ("INFLOW", 1),       # w_i, m/s
    ("THRUST", 1),       # the wing's force along the in-flow's axis (z1 or Z), N
    ("FLAP", 1),         # beta, rad
    ("TWIST", 1),        # tau, rad
    ("ALPHA_TIP", 1),    # angle of attack of the outermost strip, rad
    ("ALPHA_ROOT", 1),   # angle of attack of the innermost strip, rad
    ("VT_TIP", 1),       # Vt of the outermost strip, m/s
    ("VN_TIP", 1),       # Vn of the outermost strip, m/s
    ("INFLOW_ITER", 1),  # thrust evaluations the in-flow took
    ("BODY_F", 3),       # the centerbody's own aerodynamic force, N
    ("NORMAL_Z1", 1),    # z1 component of the wing's normal force, N
    ("WING_F", 3),       # the wing's whole aerodynamic force, N
))

__all__ = ["O", "O_SIZE", "P", "P_SIZE", "slots"]
