"""Stability of a lunar rotation: the one-revolution map of the drop's own dynamics about it.

Seen from axes that turn with the wing, steady lunar rotation is an equilibrium: the 18 reduced
coordinates of :func:`samara_mj.mj.state.reduced_state` are constant in it, and the dynamics (no
wind, gravity along the spin axis) do not depend on the heading or the position. The map that
advances those coordinates by one revolution of a drop (MuJoCo, RK4 at the drop's step, the
aerodynamics held over the stages exactly as a drop holds them) is differentiated by finite
differences of whole-revolution runs (shooting); its eigenvalues are the Floquet multipliers mu,
and each mode's rate is lambda = ln(mu) / T: the decay (or growth) rate Re lambda and the
frequency in the turning axes Im lambda / 2 pi, known modulo the spin rate (the map sees the
motion once a revolution). The eigenvector says what moves.

The shooting sees the drop's numerical damping of the stiff cord modes (RK4 at the drop's
step), the only damping those undamped cords have, so the verdict is that of a drop. A one-step
map would be cheaper, but the drop's discrete motion is not stationary at the continuous steady
state to the accuracy the marginal modes need (RK4's local error in the stiff rod and cord modes
is O((omega dt)^5)): composed over a revolution it misjudges modes within 1e-3 of neutral, so the
whole revolution is run. :func:`stability` perturbs the 18 reduced coordinates with forward
differences (19 revolutions); :func:`stability_by_revolution` all 24 tangent directions with
central differences (48 revolutions), as an independent check.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np
from mujoco.batch import Batch

from samara_mj.core.params import Params
from samara_mj.core.threads import default_threads
from samara_mj.mj import callback
from samara_mj.mj import model as mjmodel
from samara_mj.mj.state import GROUPS, N_REDUCED, reduced_scales, reduced_state, set_lunar_state

#: the drop's time step, s (the stability is that of the drop's dynamics)
DEFAULT_DT = 2e-4
#: a mode that grows more slowly than this (1/s: an e-fold in 100 s) is called neutral, not
#: unstable: such a drift lies below the damping the model leaves out (the cords' and the
#: fabric's own) and is slower than any drop takes to reach the ground from its release
NEUTRAL_RATE = 0.01


@dataclass(frozen=True)
class Mode:
    """One mode of the linearized motion about the lunar rotation.

    multiplier : Floquet multiplier over one revolution. rate : Re lambda, 1/s (negative: decays).
    time_constant : 1/|rate|, s (inf when neutral): a decay time when rate < 0, a growth time when
    rate > 0. frequency : Hz in the turning axes (0 for a real mode). period : s (inf for a real
    mode). label : the coordinate group that moves most. share : fraction of the (scaled)
    eigenvector in each group.
    """

    multiplier: complex
    rate: float
    time_constant: float
    frequency: float
    period: float
    label: str
    share: dict = field(repr=False)
    vector: np.ndarray = field(repr=False, default=None)

    @property
    def growing(self) -> bool:
        """Grows faster than NEUTRAL_RATE (an e-fold in under 100 s)."""
        return self.rate > NEUTRAL_RATE

    def describe(self) -> str:
        """'flap and lag, decay time 9.1 s, 0.312 Hz' (or 'growth time ...'; the frequency in
        the turning axes, modulo the spin where the method samples once a revolution)."""
        kind = "growth time" if self.rate > 0 else "decay time"
        text = f"{self.label}, {kind} {self.time_constant:.3g} s"
        if self.frequency > 0:
            text += f", {self.frequency:.4g} Hz"
        return text


@dataclass(frozen=True)
class StabilityResult:
    """Modes sorted least damped first; stable when no mode grows faster than
    :data:`NEUTRAL_RATE` (one that grows more slowly, or whose rate lies within the
    resolution, makes it "marginal"). wall_s : s the analysis took. method : "continuous" (the
    linearized equations, :mod:`.linear`), "revolution" (the drop's one-revolution map, 18
    reduced directions, forward differences) or "tangent" (24 tangent directions, central).
    dt : the map's time step, s (0: continuous). resolution : 1/s, the measured uncertainty of
    the rates (continuous; nan where not measured)."""

    stable: bool
    revolution_period: float
    modes: tuple[Mode, ...]
    dt: float
    message: str
    wall_s: float
    method: str
    jacobian: np.ndarray = field(repr=False, default=None)  # (18, 18) map of the method
    to_tangent: np.ndarray = field(repr=False, default=None)  # (24, 18) reduced -> MuJoCo tangent
    reference: np.ndarray = field(repr=False, default=None)  # (18,) reduced steady state
    resolution: float = math.nan  # 1/s: the measured uncertainty of the rates (nan: not measured)

    @property
    def least_damped(self) -> Mode:
        return self.modes[0]

    @property
    def steps_per_revolution(self) -> int:
        return max(1, int(round(self.revolution_period / self.dt)))


def seen_once_a_revolution(frequency: float, spin_hz: float) -> float:
    """The frequency (Hz) at which a map sampled once a revolution (spin `spin_hz`, Hz) shows a
    motion of true `frequency` (Hz): |f - k f_spin| for the nearest whole k, in [0, f_spin / 2]."""
    return abs(frequency - round(frequency / spin_hz) * spin_hz)


def _setup(p: Params, steady, dt: float, hold: bool = True):
    period = 2.0 * math.pi / steady.spin_rate
    n = max(1, int(round(period / dt)))
    model = mjmodel.build_model(p, timestep=period / n)
    data = mujoco.MjData(model)
    callback.configure(model, data, p, hold=hold)
    set_lunar_state(model, data, p, steady.q)
    return model, data, period, n


def _runner(model, data):
    q0, v0 = data.qpos.copy(), data.qvel.copy()
    nv = model.nv

    def run(dx, steps):
        data.qpos[:] = q0
        mujoco.mj_integratePos(model, data.qpos, dx[:nv], 1.0)
        data.qvel[:] = v0 + dx[nv:]
        data.time = 0.0
        callback.forget_inflow(data)
        callback.reset_hold(data)
        if steps:
            mujoco.mj_step(model, data, nstep=steps)
        return reduced_state(data.qpos, data.qvel)

    return run, nv


def _many_runner(model, data, run, nthread):
    """run_many(dxs (m, 2 nv), steps) -> (m, N_REDUCED): `run` of each perturbation, the
    revolutions stepped together on `nthread` threads (MuJoCo's batch: each run bit for bit as
    alone)."""
    spec = mujoco.mjtState.mjSTATE_INTEGRATION

    def run_many(dxs, steps):
        dxs = np.atleast_2d(dxs)
        if nthread <= 1:
            return np.array([run(dx, steps) for dx in dxs])
        batch = Batch(model, len(dxs), nthread=min(nthread, len(dxs)))
        for j, dx in enumerate(dxs):
            run(dx, 0)  # the perturbed start, not stepped
            mujoco.mj_getState(model, data, batch.state[j], spec)
        batch.step(None, nstep=steps)
        qpos, qvel = batch.bind("qpos"), batch.bind("qvel")
        return np.array([reduced_state(qpos[j], qvel[j]) for j in range(len(dxs))])

    return run_many


def _modes(p: Params, steady, rates: np.ndarray, vectors: np.ndarray, period: float):
    """Modes from continuous rates lambda (1/s) and eigenvectors, one per complex pair, least
    damped first."""
    scale = reduced_scales(p, steady.spin_rate)
    modes = []
    for k in range(rates.size):
        lam = complex(rates[k])
        if not np.isfinite(lam):
            continue
        w = np.abs(vectors[:, k]) / scale
        w = w / w.sum()
        share = {name: float(w[list(idx)].sum()) for name, idx in GROUPS}
        label = max(share, key=share.get)
        freq = abs(lam.imag) / (2 * math.pi)
        mu = complex(np.exp(lam * period))
        modes.append(Mode(mu, float(lam.real), math.inf if lam.real == 0 else 1.0 / abs(lam.real),
                          freq, math.inf if freq == 0 else 1.0 / freq, label, share, vectors[:, k]))
    unique: list[Mode] = []
    for md in sorted(modes, key=lambda x: (-x.rate, -x.frequency, -np.sign(x.multiplier.imag))):
        if any(abs(u.rate - md.rate) <= 1e-9 * (1 + abs(md.rate))
               and abs(u.frequency - md.frequency) <= 1e-9 * (1 + md.frequency) for u in unique):
            continue  # the conjugate of a mode already listed
        unique.append(md)
    return tuple(unique)


def _result(modes, period, dt, t0, method, jac, lift, y0, *,
            resolution: float = math.nan) -> StabilityResult:
    stable = not any(m.growing and not m.rate <= resolution for m in modes)
    worst = modes[0]
    if not stable:
        msg = f"UNSTABLE: least damped mode {worst.describe()}"
    elif abs(worst.rate) <= resolution:
        msg = (f"stable (marginal: {worst.label}, rate within the resolution "
               f"{resolution:.1e} 1/s" + (f", {worst.frequency:.4g} Hz" if worst.frequency > 0
                                           else "") + ")")
    elif worst.rate > 0.0:
        msg = (f"stable (marginal: {worst.describe()}, slower than the {1 / NEUTRAL_RATE:.0f} s "
               "called neutral)")
    else:
        msg = f"stable: least damped mode {worst.describe()}"
    return StabilityResult(stable, period, modes, dt, msg, time.perf_counter() - t0, method, jac,
                           lift, y0, resolution)


def _lift(run, nv, eps):
    """dR/dx (18, 24) of the reduced coordinates at the steady state, and its pseudo-inverse."""
    B = np.empty((N_REDUCED, 2 * nv))
    for j in range(2 * nv):
        e = np.zeros(2 * nv)
        e[j] = eps
        B[:, j] = (run(e, 0) - run(-e, 0)) / (2 * eps)
    return B, np.linalg.pinv(B, rcond=1e-9)


def stability(p: Params, steady, *, dt: float = DEFAULT_DT, eps: float = 1e-6,
              central: bool = False, nthread: int | None = None,
              hold: bool = True) -> StabilityResult:
    """Modes of the lunar rotation `steady` of configuration `p` from the one-revolution map of
    the drop's dynamics, differentiated along the 18 reduced coordinates (lifted to MuJoCo's
    state by the pseudo-inverse of their Jacobian).

    dt : the drop's time step (s), adjusted so that a revolution is a whole number of steps.
    eps : size of the perturbations (rad, m, rad/s, m/s). central : central differences (twice
    the revolutions) instead of forward ones. nthread : threads stepping the revolutions
    (default: samara_mj.core.threads.default_threads; the same result at any count). hold :
    the aerodynamics held over the RK4 stages, as a drop holds them (off: every stage).
    """
    if not steady.converged and steady.status.value not in ("converged", "unstable"):
        raise ValueError("steady: the stability of a state that did not converge means nothing")
    if nthread is None:
        nthread = default_threads()
    if not (isinstance(nthread, int) and nthread >= 1):
        raise ValueError(f"nthread: must be a whole number >= 1, got {nthread!r}")
    t0 = time.perf_counter()
    model, data, period, n = _setup(p, steady, dt, hold)
    run, nv = _runner(model, data)
    run_many = _many_runner(model, data, run, nthread)
    with callback.installed():
        y0 = run(np.zeros(2 * nv), 0)
        _, lift = _lift(run, nv, eps)
        dx = (lift * eps).T  # (N_REDUCED, 2 nv): one perturbation a row
        if central:
            ends = run_many(np.vstack([dx, -dx]), n)
            monodromy = ((ends[:N_REDUCED] - ends[N_REDUCED:]) / (2 * eps)).T
        else:
            ends = run_many(np.vstack([np.zeros(2 * nv), dx]), n)
            monodromy = ((ends[1:] - ends[0]) / eps).T
    return _from_map(p, steady, monodromy, period, model.opt.timestep, t0, "revolution", lift,
                     y0)


def _from_map(p: Params, steady, monodromy, period, dt, t0, method, lift, y0) -> StabilityResult:
    """The modes of a one-revolution map (18, 18): its eigenvalues are the Floquet multipliers,
    ln(mu) / T the rates."""
    mu, vecs = np.linalg.eig(monodromy)
    keep = np.abs(mu) > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        rates = np.log(mu[keep].astype(complex)) / period
    return _result(_modes(p, steady, rates, vecs[:, keep], period), period, dt, t0, method,
                   monodromy, lift, y0)


def stability_by_revolution(p: Params, steady, *, dt: float = DEFAULT_DT,
                            eps: float = 1e-6) -> StabilityResult:
    """The same modes from the whole-revolution map differentiated along all 24 directions of
    MuJoCo's tangent space by central differences, then reduced: the slower, independent check
    of :func:`stability`."""
    t0 = time.perf_counter()
    model, data, period, n = _setup(p, steady, dt)
    run, nv = _runner(model, data)
    run_many = _many_runner(model, data, run, default_threads())
    with callback.installed():
        y0 = run(np.zeros(2 * nv), 0)
        _, lift = _lift(run, nv, eps)
        e = eps * np.eye(2 * nv)  # one tangent direction a row
        ends = run_many(np.vstack([e, -e]), n)
    A = np.ascontiguousarray(((ends[:2 * nv] - ends[2 * nv:]) / (2 * eps)).T)  # (18, 2 nv)
    monodromy = A @ lift
    return _from_map(p, steady, monodromy, period, model.opt.timestep, t0, "tangent", lift, y0)


def simulate_mode(p: Params, steady, result: StabilityResult, mode: Mode, *,
                  amplitude: float = 1e-3, revolutions: int = 200) -> tuple[float, float]:
    """Excite `mode` with a small perturbation, simulate whole revolutions in MuJoCo (the
    nonlinear dynamics), and measure its (rate 1/s, frequency Hz) from the revolution-by-
    revolution amplitude along the mode's left eigenvector of the difference from an
    unperturbed run beside it: a check on the linear analysis. The frequency is seen once per
    revolution, so it is known modulo the spin rate."""
    model, data, period, n = _setup(p, steady, result.dt)
    ref = mujoco.MjData(model)  # the unperturbed drop from the same state
    ref.qpos[:], ref.qvel[:], ref.userdata[:] = data.qpos, data.qvel, data.userdata
    _, right = np.linalg.eig(result.jacobian)
    k = int(np.argmax(np.abs(right.conj().T @ mode.vector)))  # the mode's own eigenvector
    left = np.linalg.inv(right)[k]
    v = right[:, k]
    dy = np.real(v) / np.max(np.abs(np.real(v)) / reduced_scales(p, steady.spin_rate))
    dx = result.to_tangent @ (amplitude * dy)
    mujoco.mj_integratePos(model, data.qpos, dx[:model.nv], 1.0)
    data.qvel[:] += dx[model.nv:]
    amps = []
    with callback.installed():
        for _ in range(revolutions):
            amps.append(left @ (reduced_state(data.qpos, data.qvel)
                                - reduced_state(ref.qpos, ref.qvel)))
            mujoco.mj_step(model, data, nstep=n)
            mujoco.mj_step(model, ref, nstep=n)
    amps = np.array(amps)
    keep = slice(revolutions // 10, None)  # past the other, faster modes
    t = np.arange(revolutions)[keep] * period
    sigma = np.polyfit(t, np.log(np.abs(amps[keep])), 1)[0]
    turns = np.unwrap(np.angle(amps[keep]))
    freq = abs(np.polyfit(t, turns, 1)[0]) / (2 * math.pi)
    return float(sigma), float(freq)


__all__ = ["DEFAULT_DT", "Mode", "NEUTRAL_RATE", "StabilityResult", "seen_once_a_revolution",
           "simulate_mode", "stability", "stability_by_revolution"]
