"""Method `mujoco`: Newton on MuJoCo's own dynamics (docs/design.md, the three ways to the steady
state).

The paper's 11 unknowns are mapped to the MuJoCo state (qpos, qvel) of steady lunar rotation;
``mj_forward`` (cords as MuJoCo tendons, aerodynamics from the passive-force callback) gives qacc,
and the residuals are qacc minus what the prescribed motion needs: the centripetal accelerations
of both c.m. (world axes), zero angular acceleration of the centerbody (body axes) and of the tip
rod about its two transverse axes (its spin about its own axis is dropped). They are scaled like
the paper's residuals (forces over the weight, moments over weight x rotor radius) by the masses
and inertias, and solved by the same damped Newton.
"""
from __future__ import annotations

import mujoco
import numpy as np

from samara_mj.core import geometry
from samara_mj.core.params import Params
from samara_mj.mj import callback
from samara_mj.mj import model as mjmodel
from samara_mj.mj.state import cord_tensions, set_lunar_state, tendon_ids


class MujocoSystem:
    """A MuJoCo model and data of one configuration, evaluated at lunar-rotation states."""

    def __init__(self, p: Params):
        self.params = p
        self.model = mjmodel.build_model(p)
        self.data = mujoco.MjData(self.model)
        self._tendons = tendon_ids(self.model)
        callback.configure(self.model, self.data, p)
        inertia = np.concatenate([geometry.body_inertia(p), geometry.tip_mass_inertia(p)])
        moment = p.weight * p.rotor_radius
        # rows in the order of the paper's G1..G11: body angular x1, y1, z1; body linear Z; tip
        # angular x2, y2; tip linear X, Y, Z; body linear X, Y
        m1, m2 = p.body_mass / p.weight, p.tip_mass / p.weight
        self.row_scale = np.array(list(inertia[0:3] / moment) + [m1] + list(inertia[3:5] / moment)
                                  + [m2, m2, m2, m1, m1])
        self._gravity = self.model.opt.gravity.copy()

    def forward(self, q: np.ndarray, *, aero_scale: float = 1.0, gravity_on: bool = True):
        """Run mj_forward at the lunar-rotation state of q; returns the required accelerations."""
        a1, a2 = set_lunar_state(self.model, self.data, self.params, q)
        callback.set_aero_scale(self.data, aero_scale)
        callback.forget_inflow(self.data)  # each state on its own, as method 1
        self.model.opt.gravity[:] = self._gravity if gravity_on else 0.0
        with callback.installed():
            mujoco.mj_forward(self.model, self.data)
        return a1, a2

    def raw_residual(self, q, *, aero_scale: float = 1.0, gravity_on: bool = True):
        """(acceleration residuals (11,) SI in the order of G1..G11, aero kernel output, cord
        tensions (4,) N)."""
        a1, a2 = self.forward(q, aero_scale=aero_scale, gravity_on=gravity_on)
        qacc = self.data.qacc
        res = np.empty(11)
        res[0:3] = qacc[3:6]
        res[3] = qacc[2] - a1[2]
        res[4:6] = qacc[9:11]
        res[6:9] = qacc[6:9] - a2
        res[9:11] = qacc[0:2] - a1[0:2]
        return (res, callback.diagnostics(self.data),
                cord_tensions(self.model, self.data, self._tendons))

    def residual(self, q, aero_scale: float = 1.0):
        """Scaled residual (11,), comparable with the paper method's."""
        res, _, _ = self.raw_residual(q, aero_scale=aero_scale)
        return res * self.row_scale


def system(p: Params) -> MujocoSystem:
    """The residual system of `p` (MuJoCo's dynamics)."""
    return MujocoSystem(p)


__all__ = ["MujocoSystem", "system"]
