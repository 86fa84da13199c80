"""The choices and defaults the command line offers before any engine loads.

The parsers of ``samara`` are built from these (so that ``samara --help`` and a command's flag
errors come without importing MuJoCo, the compiled kernels or matplotlib), and each engine takes its own from
here, so that the two cannot disagree.
"""
from __future__ import annotations

#: steady solvers: our equations by the paper's iteration, or Newton on MuJoCo's dynamics
STEADY_METHODS = ("paper", "mujoco")
#: a sweep's stability modes: every point, only where the branch changes (cold starts and
#: jumps), none, or by the sweep's size (auto)
STABILITY_MODES = ("auto", "all", "changes", "none")
#: a drop's default time step, s (docs/performance.md: agreement with the Newton and speed); also
#: the step the MJCF files carry (samara_mj.mj.model.mjcf_xml), so a model loaded from one and
#: stepped as it is behaves as a drop does
DROP_DT = 2e-4

__all__ = ["DROP_DT", "STABILITY_MODES", "STEADY_METHODS"]
