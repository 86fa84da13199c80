"""Stability of a lunar rotation from the continuous dynamics: the eigenvalues of the equations of
motion linearized in the axes that turn with the wing, with no integrator inside.

Seen from those axes a lunar rotation in still air is an equilibrium of the 18 reduced
coordinates y of :func:`samara_mj.mj.state.reduced_state`: their rate dy/dt = F(y) is zero there.
F is the drop's own model (MuJoCo's forward dynamics with the aerodynamic callback evaluated at
the state itself, no hold over Runge-Kutta stages, the in-flow solved afresh): at a state x,
``mj_forward`` gives the accelerations, and F is the rate of change of y along the state's own
motion, by a central difference over +-h in time along (qvel, qacc) (error (Omega h)^2 / 6 of
F, 4e-7 at h = 1e-5 s and 25 Hz). The Jacobian A = dF/dy comes from central differences of F
along the 18 reduced coordinates, lifted to MuJoCo's state as :func:`.stability.stability` does.
Its eigenvalues lambda are the modes: the decay (or growth) rate Re lambda and the true frequency
Im lambda / 2 pi in the turning axes (no aliasing: nothing is sampled once a revolution).

The resolution of a rate is measured, not assumed: A is formed at (eps, h) and at
(eps / 2, h / 2), and the largest change of any mode's rate between the two is the resolution
(1e-4 to 5e-4 1/s on the built-ins). Where it exceeds RESOLUTION_WANTED (a perturbation that
reaches a jump of the section data gives a spurious rate), the pair is halved again, up to
REFINEMENTS times, and the pair that agrees best is used; the result reports its resolution. A
mode whose rate lies within it is "marginal", and one that grows, but more slowly than
NEUTRAL_RATE, too. Where no pair resolves the rates to NEUTRAL_RATE (a state on kinks of the
section data, where the linearization from either side differs), the answer is the
one-revolution map at FALLBACK_DT with the aerodynamics at every stage, said so in its method
and message.
"""
from __future__ import annotations

import dataclasses
import math
import time

import mujoco
import numpy as np

from samara_mj.core.params import Params
from samara_mj.mj import callback
from samara_mj.mj import model as mjmodel
from samara_mj.mj.state import reduced_state, set_lunar_state

from .stability import NEUTRAL_RATE, _lift, _modes, _result, stability

#: the perturbation of the reduced coordinates (rad, m, rad/s, m/s): round-off grows below
#: 1e-5, the cords' slack (tension only) is met near 1e-4
EPS = 2e-5
#: the time difference along the state's motion, s
TIME_STEP = 1e-5
#: a resolution of the rates (1/s) good enough to stop halving (a fifth of NEUTRAL_RATE)
RESOLUTION_WANTED = 2e-3
#: the most halvings of (eps, h) tried
REFINEMENTS = 3
#: the step of the one-revolution map (aerodynamics at every stage) that answers where no pair
#: resolves the rates to NEUTRAL_RATE, s
FALLBACK_DT = 2.5e-5


def _rate_function(model, data):
    """F(dx) (18,): the rate of the reduced coordinates at the steady state moved by the tangent
    perturbation dx (2 nv,); and the runner of :func:`.stability._lift` (dx -> y)."""
    q0, v0 = data.qpos.copy(), data.qvel.copy()
    nv = model.nv
    qpos = np.empty_like(q0)
    side = np.empty_like(q0)

    def at(dx):
        qpos[:] = q0
        mujoco.mj_integratePos(model, qpos, dx[:nv], 1.0)
        return qpos.copy(), v0 + dx[nv:]

    def run(dx, steps=0):
        q, v = at(dx)
        return reduced_state(q, v)

    def rate(dx, h):
        q, v = at(dx)
        data.qpos[:], data.qvel[:] = q, v
        data.time = 0.0
        callback.forget_inflow(data)
        mujoco.mj_forward(model, data)
        a = data.qacc.copy()
        ends = []
        for s in (h, -h):
            side[:] = q
            mujoco.mj_integratePos(model, side, v, s)
            ends.append(reduced_state(side, v + s * a))
        return (ends[0] - ends[1]) / (2.0 * h)

    return rate, run, nv


def _jacobian(rate, dx, eps, h):
    """A (18, 18): central differences of F along the lifted reduced directions dx (18, 2 nv)
    of size 1 (scaled by eps)."""
    cols = [(rate(eps * d, h) - rate(-eps * d, h)) / (2.0 * eps) for d in dx]
    return np.array(cols).T


def linear_stability(p: Params, steady, *, eps: float = EPS, h: float = TIME_STEP):
    """Modes of the lunar rotation `steady` of configuration `p` from the continuous dynamics
    linearized in the turning axes (see the module docstring): a StabilityResult with method
    "continuous", its ``jacobian`` the (18, 18) A (1/s), ``dt`` 0 (no integrator) and
    ``resolution`` the measured uncertainty of the rates (1/s).

    eps : size of the perturbations (rad, m, rad/s, m/s). h : time difference (s)."""
    if not steady.converged and steady.status.value not in ("converged", "unstable"):
        raise ValueError("steady: the stability of a state that did not converge means nothing")
    for name, v in (("eps", eps), ("h", h)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be a positive number, got {v!r}")
    t0 = time.perf_counter()
    period = 2.0 * math.pi / steady.spin_rate
    model = mjmodel.build_model(p)
    data = mujoco.MjData(model)
    callback.configure(model, data, p, hold=False)
    set_lunar_state(model, data, p, steady.q)
    rate, run, nv = _rate_function(model, data)
    with callback.installed():
        y0 = run(np.zeros(2 * nv))
        _, lift = _lift(run, nv, eps)
        dx = lift.T  # one lifted reduced direction a row
        # pairs (eps, h), (eps / 2, h / 2), ... until two agree to RESOLUTION_WANTED: a pair
        # whose perturbation reaches a jump of the section data disagrees, and the smaller pair
        # beside it decides
        last = _jacobian(rate, dx, eps, h)
        last_eig = np.linalg.eigvals(last)
        best = (math.inf, None)
        for k in range(1, REFINEMENTS + 1):
            finer = _jacobian(rate, dx, eps / 2**k, h / 2**k)
            finer_eig = np.linalg.eigvals(finer)
            res = _resolution(last_eig, finer_eig)
            if res < best[0]:
                best = (res, last)
            if res <= RESOLUTION_WANTED:
                break
            last, last_eig = finer, finer_eig
    resolution, A = best
    if resolution > NEUTRAL_RATE:
        # no pair of differences resolves the rates (the state sits on kinks of the section
        # data): the one-revolution map at a small step, with the aerodynamics at every stage,
        # which converges to the same rates where both resolve them (tests/test_stability.py)
        fine = stability(p, steady, dt=FALLBACK_DT, hold=False)
        return dataclasses.replace(
            fine, wall_s=time.perf_counter() - t0, method="revolution (fallback)",
            message=fine.message + f" (by revolutions at {FALLBACK_DT:g} s: the linearized "
            f"rates were resolved only to {resolution:.2g} 1/s)")
    lam, vecs = np.linalg.eig(A)
    modes = _modes(p, steady, lam, vecs, period)
    return _result(modes, period, 0.0, t0, "continuous", A, lift, y0, resolution=resolution)


def _resolution(lam: np.ndarray, other: np.ndarray) -> float:
    """The largest change of a rate (1/s) between two estimates of the same eigenvalues, each
    matched to its nearest in the other."""
    worst = 0.0
    for x in lam:
        y = other[int(np.argmin(np.abs(other - x)))]
        worst = max(worst, abs(x.real - y.real))
    return float(worst)


__all__ = ["EPS", "FALLBACK_DT", "REFINEMENTS", "RESOLUTION_WANTED", "TIME_STEP",
           "linear_stability"]
