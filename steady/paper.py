"""Method `paper`: the paper's iteration on our own equations of motion, as one system object.

:class:`PaperSystem` is what the searches call: the residual of :mod:`samara_mj.steady.equations`
and the compiled solvers built on it (:mod:`samara_mj.steady.powell`,
:mod:`samara_mj.steady.walk`), each taking the configuration packed once (docs/design.md, the
three ways to the steady state). MuJoCo's system (:mod:`samara_mj.steady.mujoco_newton`) has
the residual alone; the searches take their Python paths for it.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from samara_mj.core.layout import O, O_SIZE
from samara_mj.core.params import Params

from .equations import (INFLOW, Packed, fd_jacobian, new_memory, pack, paper_residual,
                        scaled_residual)
from .powell import Subsystem, TrialSettings, seed_trial, start_geometry, sub_eval, sub_solve
from .walk import WalkSettings, family_correct, family_walk, new_points


@dataclass(frozen=True)
class PaperSystem:
    """The paper's residual of one configuration: params, its packed form (:class:`Packed`) and
    a memory (:func:`samara_mj.steady.equations.new_memory`): the last in-flow and the kernel's
    scratch, which each evaluation starts from and updates."""

    params: Params
    packed: Packed
    memory: np.ndarray

    def fresh(self) -> "PaperSystem":
        """This system with a memory of its own (a part of a search started afresh, so that its
        result does not depend on what ran before it)."""
        return dataclasses.replace(self, memory=new_memory(self.params))

    def raw_residual(self, q, *, aero_scale: float = 1.0, gravity_on: bool = True):
        """(G (11,), aero output (O_SIZE,), tensions (4,)) in SI for unknowns q (11,)."""
        G = np.empty(11)
        out = np.empty(O_SIZE)
        ten = np.empty(4)
        paper_residual(np.ascontiguousarray(q, dtype=float), self.packed, float(aero_scale),
                       gravity_on, self.memory[INFLOW], G, out, ten)
        if np.isfinite(out[O.INFLOW]):  # the next state is a neighbour: start from this in-flow
            self.memory[INFLOW] = out[O.INFLOW]
        return G, out, ten

    def residual(self, q, aero_scale: float = 1.0):
        """Scaled residual (11,): forces over the weight, moments over weight x rotor radius."""
        return scaled_residual(np.ascontiguousarray(q, dtype=float), self.packed, self.memory,
                               float(aero_scale))

    def correct(self, up, t, J, walk: WalkSettings):
        """The continuation's corrector, compiled (see
        :func:`samara_mj.steady.walk.family_correct`): (iterations or -1, u, full scaled
        residual); J is updated in place."""
        return family_correct(up, t, J, walk, self.packed, self.memory)

    def walk(self, at, steps: int, stretch, walked, walk: WalkSettings):
        """Continuation steps of the held-spin family from at = (u, J, t, h) (compiled; see
        :func:`samara_mj.steady.walk.family_walk`; stretch is updated in place, walked = (u (m,
        11), starts (m,))): (why, steps taken, points (:class:`~samara_mj.steady.walk.WalkPoints`
        of those written), u, J, t, h, evaluations)."""
        u, J, t, h = at
        points = new_points(steps)
        why, k, n, u, J, t, h, nfev = family_walk(
            (np.ascontiguousarray(u, dtype=float), np.ascontiguousarray(J, dtype=float),
             np.ascontiguousarray(t, dtype=float), float(h)), int(steps), stretch, walked, walk,
            self.packed, self.memory, points)
        return why, k, type(points)(*(a[:n] for a in points)), u, J, t, h, nfev

    def sub_residual(self, z, q0, sub: Subsystem):
        """Rows sub.rows of :meth:`residual` at q0 with q0[sub.cols] = z * sub.zscale, 1e6 in
        every row where it is not finite: the subsystem :func:`~samara_mj.steady.powell.sub_solve`
        solves (its compiled residual)."""
        f = np.empty(len(sub.rows))
        sub_eval(np.ascontiguousarray(z, dtype=float), np.array(q0, dtype=float), sub,
                 self.packed, self.memory, f, np.empty(O_SIZE), np.empty(11))
        return f

    def sub_solve(self, z0, q0, sub: Subsystem):
        """A root of the subsystem `sub` from z0 (compiled; see
        :func:`samara_mj.steady.powell.sub_solve`): (z, max |residual|, evaluations)."""
        return sub_solve(z0, q0, sub, self.packed, self.memory)

    def seed_trial(self, spin, sink, twist, trial: TrialSettings):
        """One trial of the branch search's first equilibria (compiled; see
        :func:`samara_mj.steady.powell.seed_trial`): (settled, q (11,), evaluations); it starts
        from this system's memory."""
        return seed_trial(float(spin), float(sink), float(twist), trial, self.packed,
                          self.memory)

    def trial_settings(self, cones, full, structure, no_spin, tols) -> TrialSettings:
        """The :class:`~samara_mj.steady.powell.TrialSettings` of this configuration: cones
        (rad), unknowns' sizes full (11,), the structure's and the released sink's indices, and
        tols = (maxfev, xtol, tol)."""
        maxfev, xtol, tol = tols
        return TrialSettings(np.ascontiguousarray(cones, dtype=float),
                             start_geometry(self.params), np.ascontiguousarray(full, dtype=float),
                             np.asarray(structure, dtype=np.int64),
                             np.asarray(no_spin, dtype=np.int64), int(maxfev), float(xtol),
                             float(tol))

    def jacobian(self, q, steps, cols=None, *, central: bool = True, aero_scale: float = 1.0):
        """Finite-difference Jacobian (11, len(cols)) of :meth:`residual` at q (compiled: one
        call for all the columns); steps (11,) per unknown; cols default all 11."""
        cols = np.arange(11) if cols is None else np.asarray(cols, dtype=np.int64)
        return fd_jacobian(np.ascontiguousarray(q, dtype=float),
                           np.ascontiguousarray(steps, dtype=float), cols, central, self.packed,
                           self.memory, float(aero_scale))


def system(p: Params) -> PaperSystem:
    """The residual system of `p` (the paper's equations)."""
    return PaperSystem(p, pack(p), new_memory(p))

__all__ = ["PaperSystem", "system"]
