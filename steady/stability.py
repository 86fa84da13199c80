"""Stability of a lunar rotation: the one-revolution map of MuJoCo's dynamics and its multipliers.

Seen from axes that turn with the wing, steady lunar rotation is an equilibrium. The state is
reduced to 18 coordinates that are constant in that motion (the centerbody's cone and roll, the
tip's position and rod direction relative to the centerbody, the angular velocity in body axes,
the c.m. velocity in axes turned with the heading, the tip's relative velocity and its angular
velocity normal to the rod); the absolute position, the heading and the rod's roll about its own
axis, which the dynamics do not depend on, are left out. The one-revolution map of those
coordinates is differentiated by shooting (central differences of whole-revolution MuJoCo runs,
the same model, time step and callback as a drop), and its eigenvalues, the Floquet multipliers,
give each mode's decay rate sigma = ln|mu| / T and frequency arg(mu) / (2 pi T) (seen in the
turning axes, modulo the spin rate). The eigenvector says what moves.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from samara_mj import geometry
from samara_mj import model as mjmodel
from samara_mj.params import Params
from samara_mj.sim import callback

from .solve import SteadyResult

#: coordinate groups of the reduced state and the motion they stand for
GROUPS = (
    ("coning", (0, 1, 7, 8)),  # cone, roll phi, body angular velocity x, y
    ("spin", (9,)),
    ("descent", (12,)),
    ("drift", (10, 11)),  # horizontal velocity of the centerbody
    ("flap and lag", (3, 4, 5, 14, 15, 16)),  # tip position and velocity (out of the chord line)
    ("twist", (6, 17)),  # rod direction, pitch rate
    ("cord stretch", (2, 13)),
)
N_REDUCED = 18


def reduced_state(p: Params, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """The 18 coordinates (SI) of a MuJoCo state that are constant in lunar rotation."""
    R1 = mjmodel.matrix_from_quat(qpos[3:7])
    R2 = mjmodel.matrix_from_quat(qpos[10:14])
    theta = math.acos(max(-1.0, min(1.0, R1[2, 2])))
    phi = math.atan2(R1[2, 0], R1[2, 1])
    psi = math.atan2(R1[0, 2], -R1[1, 2])
    c, s = math.cos(psi), math.sin(psi)
    heading = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # world -> turned axes
    rel = R1.T @ (qpos[7:10] - qpos[0:3])
    d = R1.T @ R2[:, 2]
    psi2, theta2 = geometry.zxz_of_axis(d)
    w1b = qvel[3:6]
    v1h = heading @ qvel[0:3]
    vrel = R1.T @ (qvel[6:9] - qvel[0:3])
    w2 = R1.T @ (R2 @ qvel[9:12])
    ea = np.cross(d, [0.0, 1.0, 0.0])
    ea /= np.linalg.norm(ea)
    eb = np.cross(d, ea)
    # order: cone, phi, rel (x, y, z), rod psi2, theta2, w1b, v1h, vrel, w2 . ea, w2 . eb
    return np.array([theta, phi, rel[0], rel[1], rel[2], psi2, theta2, *w1b, *v1h, *vrel,
                     w2 @ ea, w2 @ eb])


@dataclass(frozen=True)
class Mode:
    """One mode of the linearized motion about the lunar rotation.

    multiplier : Floquet multiplier over one revolution. decay_rate : sigma, 1/s (negative:
    decays). decay_time : 1/|sigma|, s (inf when neutral). frequency : Hz in the turning axes
    (0 for a real mode). period : s (inf for a real mode). label : the coordinate group that moves
    most. share : fraction of the (scaled) eigenvector in each group.
    """

    multiplier: complex
    decay_rate: float
    decay_time: float
    frequency: float
    period: float
    label: str
    share: dict = field(repr=False)
    vector: np.ndarray = field(repr=False, default=None)


@dataclass(frozen=True)
class StabilityResult:
    """Modes sorted least damped first; stable when every multiplier is inside the unit circle."""

    stable: bool
    revolution_period: float
    modes: tuple[Mode, ...]
    steps_per_revolution: int
    message: str
    monodromy: np.ndarray = field(repr=False, default=None)  # (18, 18) one-revolution map
    to_tangent: np.ndarray = field(repr=False, default=None)  # (24, 18) reduced -> MuJoCo tangent
    reference: np.ndarray = field(repr=False, default=None)  # (18,) reduced steady state

    @property
    def least_damped(self) -> Mode:
        return self.modes[0]


def _scales(p: Params, y0: np.ndarray, spin: float) -> np.ndarray:
    """Typical sizes of the reduced coordinates, to weigh the eigenvectors."""
    length = p.span
    speed = spin * p.rotor_radius
    return np.array([0.1, 0.1, length, length, length, 0.1, 0.1, spin * 0.1, spin * 0.1, spin * 0.1,
                     speed * 0.1, speed * 0.1, speed * 0.1, speed * 0.1, speed * 0.1, speed * 0.1,
                     spin * 0.1, spin * 0.1])


def stability(p: Params, steady: SteadyResult, *, dt: float = 2e-4, eps: float = 1e-6) -> StabilityResult:
    """Floquet multipliers and modes of the lunar rotation `steady` of configuration `p`.

    dt : the drop's time step (s), adjusted so a revolution is a whole number of steps.
    eps : size of the tangent-space perturbations (rad, m, rad/s, m/s).
    """
    from .mujoco_newton import set_lunar_state

    if not steady.converged:
        raise ValueError("steady: the stability of a state that did not converge means nothing")
    period = 2.0 * math.pi / steady.spin_rate
    n = max(1, int(round(period / dt)))
    model = mjmodel.build_model(p, timestep=period / n)
    data = mujoco.MjData(model)
    callback.configure(model, data, p, hold=True)
    set_lunar_state(model, data, p, steady.q)
    q0, v0 = data.qpos.copy(), data.qvel.copy()
    nv = model.nv

    def run(dx, steps):
        data.qpos[:] = q0
        mujoco.mj_integratePos(model, data.qpos, dx[:nv], 1.0)
        data.qvel[:] = v0 + dx[nv:]
        data.time = 0.0
        data.userdata[callback.U_INFLOW] = np.nan
        data.userdata[callback.U_HOLD_TIME] = -np.inf
        if steps:
            mujoco.mj_step(model, data, nstep=steps)
        return reduced_state(p, data.qpos, data.qvel)

    A = np.empty((N_REDUCED, 2 * nv))
    B = np.empty((N_REDUCED, 2 * nv))
    with callback.installed():
        y0 = run(np.zeros(2 * nv), 0)
        for j in range(2 * nv):
            e = np.zeros(2 * nv)
            e[j] = eps
            A[:, j] = (run(e, n) - run(-e, n)) / (2 * eps)
            B[:, j] = (run(e, 0) - run(-e, 0)) / (2 * eps)
    monodromy = A @ np.linalg.pinv(B, rcond=1e-9)
    mu, vecs = np.linalg.eig(monodromy)
    scale = _scales(p, y0, steady.spin_rate)
    modes = []
    for k in range(mu.size):
        m = complex(mu[k])
        if abs(m) < 1e-12:
            continue
        lam = np.log(m) / period
        w = np.abs(vecs[:, k]) / scale
        w = w / w.sum()
        share = {name: float(w[list(idx)].sum()) for name, idx in GROUPS}
        label = max(share, key=share.get)
        freq = abs(lam.imag) / (2 * math.pi)
        modes.append(Mode(m, float(lam.real), math.inf if lam.real == 0 else 1.0 / abs(lam.real),
                          freq, math.inf if freq == 0 else 1.0 / freq, label, share, vecs[:, k]))
    # one entry per complex pair, least damped first
    unique = []
    for md in sorted(modes, key=lambda x: (-x.decay_rate, -x.multiplier.imag)):
        if md.multiplier.imag < -1e-12 and any(abs(u.multiplier - md.multiplier.conjugate()) < 1e-9
                                                for u in unique):
            continue
        unique.append(md)
    stable = all(abs(md.multiplier) < 1.0 for md in unique)
    worst = unique[0]
    msg = (("stable" if stable else "UNSTABLE") + f": least damped mode {worst.label}, decay time "
           f"{worst.decay_time:.3g} s" + (f", period {worst.period:.3g} s" if worst.frequency > 0 else ""))
    return StabilityResult(stable, period, tuple(unique), n, msg, monodromy,
                           np.linalg.pinv(B, rcond=1e-9), y0)


def simulate_mode(p: Params, steady: SteadyResult, result: StabilityResult, mode: Mode, *,
                  amplitude: float = 1e-3, revolutions: int = 200) -> tuple[float, float]:
    """Excite `mode` with a small perturbation, simulate whole revolutions in MuJoCo (the
    nonlinear dynamics), and measure its (decay rate 1/s, frequency Hz) from the revolution-by-
    revolution amplitude of the mode's left eigenvector: a check on the linear analysis."""
    from .mujoco_newton import set_lunar_state

    period = result.revolution_period
    n = result.steps_per_revolution
    model = mjmodel.build_model(p, timestep=period / n)
    data = mujoco.MjData(model)
    callback.configure(model, data, p, hold=True)
    set_lunar_state(model, data, p, steady.q)
    mu, right = np.linalg.eig(result.monodromy)
    k = int(np.argmin(np.abs(mu - mode.multiplier)))
    left = np.linalg.inv(right)[k]
    v = right[:, k]
    dy = np.real(v) / np.max(np.abs(np.real(v)) / _scales(p, result.reference, steady.spin_rate))
    dx = result.to_tangent @ (amplitude * dy)
    mujoco.mj_integratePos(model, data.qpos, dx[:model.nv], 1.0)
    data.qvel[:] += dx[model.nv:]
    amps = []
    with callback.installed():
        for _ in range(revolutions):
            amps.append(left @ (reduced_state(p, data.qpos, data.qvel) - result.reference))
            mujoco.mj_step(model, data, nstep=n)
    amps = np.array(amps)
    keep = slice(revolutions // 10, None)  # past the other, faster modes
    t = np.arange(revolutions)[keep] * period
    sigma = np.polyfit(t, np.log(np.abs(amps[keep])), 1)[0]
    turns = np.unwrap(np.angle(amps[keep]))
    freq = abs(np.polyfit(t, turns, 1)[0]) / (2 * math.pi)
    return float(sigma), float(freq)
