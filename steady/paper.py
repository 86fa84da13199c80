"""Method `paper`: the paper's iteration on our own equations of motion (DESIGN section 2, method 1)."""
from __future__ import annotations

from samara_mj.params import Params

from . import equations
from .solve import SteadyResult, solve


def steady_paper(p: Params, *, start=None, tol: float | None = None, max_iter: int = 40) -> SteadyResult:
    """Steady lunar rotation of `p` by the paper's iteration.

    start : a previous :class:`SteadyResult` or q (11,) to warm-start from (a neighbouring
    configuration); tol : scaled residual tolerance (default solve.TOLERANCE); max_iter : of the
    final Newton.
    """
    system = equations.build(p)
    kw = {} if tol is None else {"tol": tol}
    return solve(p, system.residual, system.raw_residual, method="paper", start=start,
                 max_iter=max_iter, **kw)
