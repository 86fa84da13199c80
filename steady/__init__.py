"""Steady lunar rotation: kinematics, the paper's iteration, the MuJoCo Newton, stability, design."""
from __future__ import annotations

from samara_mj.params import Params

from .lunar import Q_NAMES, Q_UNITS
from .solve import SteadyResult

METHODS = ("paper", "mujoco")


def steady_state(p: Params, *, method: str = "paper", start=None, **kw) -> SteadyResult:
    """Steady lunar rotation of configuration `p` (SI :class:`~samara_mj.params.Params`).

    method : "paper" (our equations, the paper's iteration) or "mujoco" (Newton on mj_forward).
    start : a previous result or q (11,) to warm-start from.
    """
    if method == "paper":
        from .paper import steady_paper

        return steady_paper(p, start=start, **kw)
    if method == "mujoco":
        from .mujoco_newton import steady_mujoco

        return steady_mujoco(p, start=start, **kw)
    raise ValueError(f"method: expected one of {METHODS}, got {method!r}")


def steady_branches(p: Params, *, method: str = "paper") -> list[SteadyResult]:
    """Every steady branch of `p` that the spin search finds, lowest spin first."""
    from .solve import branches

    if method == "paper":
        from .equations import build

        system = build(p)
    elif method == "mujoco":
        from .mujoco_newton import MujocoSystem

        system = MujocoSystem(p)
    else:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    return branches(p, system.residual, system.raw_residual, method=method)


__all__ = ["steady_branches", "METHODS", "Q_NAMES", "Q_UNITS", "SteadyResult", "steady_state"]
