"""Design mode: the wing (span, tip mass, tip-mass c.g.) that gives a wanted steady descent, by
Newton over the steady solver (:mod:`.newton`) or the paper's matrices of solutions
(:mod:`.matrix`); what they share is in :mod:`.common`, the wing variables in :mod:`.variables`."""
from __future__ import annotations

from .capacity import Capacity, lift_capacity, torque_free_lift
from .common import (CONE_ATOL_DEG, SINK_SPIN_RTOL, DesignOptions, DesignResult, Targets, Trial,
                     meets)
from .matrix import design_by_matrix
from .newton import design
from .variables import DEFAULT_BOUNDS, KEYS, VARIABLES, Variable, Wing

__all__ = ["CONE_ATOL_DEG", "Capacity", "DEFAULT_BOUNDS", "DesignOptions", "DesignResult", "KEYS",
           "SINK_SPIN_RTOL", "Targets", "Trial", "VARIABLES", "Variable", "Wing", "design",
           "design_by_matrix", "lift_capacity", "meets", "torque_free_lift"]
