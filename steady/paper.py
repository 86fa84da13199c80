"""Method `paper`: the paper's iteration on our own equations of motion (docs/design.md, the
three ways to the steady state)."""
from __future__ import annotations

from samara_mj.core.params import Params

from . import equations


def system(p: Params) -> equations.PaperSystem:
    """The residual system of `p` (the paper's equations)."""
    return equations.build(p)


__all__ = ["system"]
