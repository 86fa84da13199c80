"""Cord mode frequencies of the built-ins and integrator accuracy/cost, to choose the default
integrator and time step of the MuJoCo model.

Run by hand: ``python benchmarks/cord_frequency.py [--configs NAME ...] [--t-end S] [--quick]``.
It prints two tables (no speed target: the figures are what the choice of RK4 at the drop's
default step, ``samara_mj.sim.drop.DEFAULT_DT``, rests on; docs/model.md section 7):

1. Modes: the two-body model, gravity off, at rest with every cord stretched 10 um (taut but
   with negligible geometric stiffness), linearised by central differences of
   ``qfrc_passive - qfrc_bias`` in MuJoCo's tangent space (mj_integratePos); the generalised
   eigenvalues of (K, M) give the frequencies. The four cords of the flat wing lie in one
   plane, so only the three in-plane relative motions of the tip rod stretch them to first order:
   those are the three highest modes. The other relative motions are held by the cord tension
   alone (here nearly none; in flight it is the centrifugal tension) and are not listed. The
   stiffest mode sets the time step: ``omega dt`` must stay well inside RK4's stability limit
   (2.83) and small enough for little numerical damping. For RK4 the damping ratio that the integrator adds to a mode is
   ``-ln|R(i z)| / z`` with ``z = omega dt`` and ``R`` the RK4 amplification factor; semi-implicit
   Euler adds none to a linear oscillator (symplectic) but shifts its frequency by ``~z^2 / 24``
   and is 1st order for the rigid-body rotation.
   The table gives ``omega dt`` and RK4's damping ratio at the default step.
2. Drift: a tilted, wobbling pair spinning at 10 Hz with vibrating cords (gravity off, no
   aerodynamics) run for ``--t-end`` (1) s with Euler, implicitfast and RK4 at dt = 5e-5, 1e-4,
   2e-4 s:
   max |E - E0| / E0 (kinetic + cord energy), the relative change of the angular momentum about
   the system c.m., and mj_step speed (steps per wall-clock second, one core) bare and with a
   no-op Python mjcb_passive (RK4 calls the callback 4 times per step, Euler once). No trajectory error is listed: in this
   state cords go slack and taut again, and at those kinks of the cord force a fixed-step
   trajectory converges only erratically (differences of 1e-5..1e-3 rad in attitude after 1 s
   between RK4 runs at 2.5e-5..6.25e-6 s), so a reference run would not be one.
``--quick``: the modes of every built-in, the drift of model-5lb only, over 0.1 s, at the default
step, with fewer timed steps.
"""
from __future__ import annotations

import time

import mujoco
import numpy as np

from samara_mj.core import geometry
from samara_mj.core.config import load_params
from samara_mj.core.params import Params
from samara_mj.mj import state as mjstate
from samara_mj.mj.model import MJCF_BUILTINS, build_model, quat_from_matrix
from samara_mj.sim.drop import DEFAULT_DT

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script



def params_of(name: str) -> Params:
    return load_params(name)


def _rest_state(m, d, p: Params, pre: float) -> None:
    tp, tr = geometry.unloaded_tip_pose(p)
    mjstate.set_state(
        m, d,
        body_pos=np.zeros(3), body_quat=[1.0, 0.0, 0.0, 0.0],
        body_linvel_world=np.zeros(3), body_angvel_body=np.zeros(3),
        tip_pos=tp + np.array([0.0, pre, 0.0]), tip_quat=quat_from_matrix(tr),
        tip_linvel_world=np.zeros(3), tip_angvel_body=np.zeros(3),
    )


def cord_modes(p: Params, *, pre: float = 1e-5, eps: float = 1e-8) -> np.ndarray:
    """Frequencies (12,), Hz, ascending, of the linearised model (6 rigid-body zeros first)."""
    m = build_model(p)
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    _rest_state(m, d, p, pre)
    q0 = d.qpos.copy()
    K = np.zeros((m.nv, m.nv))
    for j in range(m.nv):
        f = []
        for s in (1.0, -1.0):
            dq = np.zeros(m.nv)
            dq[j] = s * eps
            q = q0.copy()
            mujoco.mj_integratePos(m, q, dq, 1.0)
            d.qpos[:] = q
            mujoco.mj_forward(m, d)
            f.append(d.qfrc_passive - d.qfrc_bias)
        K[:, j] = -(f[0] - f[1]) / (2.0 * eps)
    d.qpos[:] = q0
    mujoco.mj_forward(m, d)
    Mm = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, Mm)
    L = np.linalg.cholesky(Mm)
    Li = np.linalg.inv(L)
    lam = np.linalg.eigvalsh(Li @ (0.5 * (K + K.T)) @ Li.T)
    return np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * np.pi)


def rk4_damping_ratio(z: float) -> float:
    """Numerical damping ratio of RK4 on x'' = -omega^2 x at z = omega dt."""
    iz = 1j * z
    r = 1 + iz + iz**2 / 2 + iz**3 / 6 + iz**4 / 24
    return float(-np.log(abs(r)) / z)


def spin_state(m, d, p: Params, *, spin_hz: float = 10.0, stretch_factor: float = 1.5) -> None:
    """Tilted pair spinning at spin_hz about z1 with a wobble, the tip pushed out along y1 by
    stretch_factor times the quasi-static centrifugal stretch (as tests/test_model.py)."""
    omega = 2.0 * np.pi * spin_hz
    R = geometry.euler_zxz(0.3, 0.4, 0.1)
    w_b = np.array([1.0, -2.0, omega])
    w = R @ w_b
    tp, tr = geometry.unloaded_tip_pose(p)
    mu = p.body_mass * p.tip_mass / p.total_mass
    S, c = p.span, p.chord
    k_span = 2.0 * p.cord_stiffness * (1.0 + S**2 / (S**2 + c**2))  # all four cords along y1
    s_eq = mu * omega**2 * np.linalg.norm(tp) / k_span  # quasi-static centrifugal stretch, m
    rt = R @ (tp + np.array([0.0, stretch_factor * s_eq, 0.0]))
    Rt = R @ tr
    v0 = np.array([0.3, -0.2, 0.1])
    mjstate.set_state(
        m, d,
        body_pos=np.zeros(3), body_quat=quat_from_matrix(R),
        body_linvel_world=v0, body_angvel_body=w_b, tip_pos=rt, tip_quat=quat_from_matrix(Rt), tip_linvel_world=v0 + np.cross(w, rt),
        tip_angvel_body=Rt.T @ w,
    )
    mujoco.mj_forward(m, d)


def run(p: Params, integrator: str, dt: float, t_end: float = 1.0, *, every: int = 5):
    """(max rel energy error, rel angular-momentum change) over t_end, s."""
    m = build_model(p, timestep=dt, integrator=integrator)
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    spin_state(m, d, p)
    _, h0 = mjstate.momenta(m, d)
    e0 = mjstate.kinetic_energy(m, d) + mjstate.cord_energy(m, d)
    err = 0.0
    n = int(round(t_end / dt))
    for i in range(n):
        mujoco.mj_step(m, d)
        if i % every == every - 1:
            mujoco.mj_fwdPosition(m, d)
            err = max(err, abs(mjstate.kinetic_energy(m, d) + mjstate.cord_energy(m, d) - e0) / e0)
    _, h1 = mjstate.momenta(m, d)
    return err, float(np.linalg.norm(h1 - h0) / np.linalg.norm(h0))


def _noop_passive(m, d) -> None:
    """Stand-in for the aerodynamic callback: measures the cost of calling into Python."""


def steps_per_second(p: Params, integrator: str, dt: float, n: int = 20000, *, callback=None) -> float:
    """Bare mj_step rate (steps per wall-clock second), optionally with an mjcb_passive callback."""
    m = build_model(p, timestep=dt, integrator=integrator)
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    spin_state(m, d, p)
    mujoco.set_mjcb_passive(callback)
    try:
        t = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(m, d)
        return n / (time.perf_counter() - t)
    finally:
        mujoco.set_mjcb_passive(None)


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--configs", nargs="+", default=["model-5lb", "model-1.5lb"],
                    help="configurations of the drift table (default model-5lb model-1.5lb)")
    ap.add_argument("--t-end", type=float, default=1.0, help="s simulated per drift run")
    ap.add_argument("--quick", action="store_true",
                    help="a few seconds: drift of model-5lb over 0.1 s at the default step only")
    a = ap.parse_args(argv)
    configs, dts, t_end, n_bare, n_cb = a.configs, (5e-5, 1e-4, 2e-4), a.t_end, 20000, 5000
    if a.quick:
        configs, dts, t_end, n_bare, n_cb = ["model-5lb"], (DEFAULT_DT,), 0.1, 2000, 500
    print(machine_line())
    print("Cord-stretch modes (gravity off, cords taut at rest; the three highest)")
    print(f"{'config':12s} {'modes, Hz':>26s} {'stiffest':>9s} {f'w*dt@{DEFAULT_DT:g}':>12s} "
          f"{f'RK4 zeta@{DEFAULT_DT:g}':>15s}")
    for name in MJCF_BUILTINS:
        p = params_of(name)
        f = cord_modes(p)
        z = 2.0 * np.pi * f[-1] * DEFAULT_DT
        el = "  ".join(f"{x:7.1f}" for x in f[-3:])
        print(f"{name:12s} {el:>26s} {f[-1]:9.1f} {z:12.3f} {rk4_damping_ratio(z):15.2e}")
    print(f"(RK4 is stable for w*dt < 2.83; the drop's default step is {DEFAULT_DT:g} s)")

    for name in configs:
        p = params_of(name)
        print(f"\nDrift over {t_end:g} s, {name}, spinning 10 Hz with wobble and vibrating cords, "
              "gravity off")
        print(
            f"{'integrator':13s} {'dt, s':>8s} {'max dE/E':>10s} {'dH/H':>10s} {'steps/s':>10s}"
            f" {'sim s/wall s':>13s} {'steps/s, no-op py cb':>21s}"
        )
        for integ in ("Euler", "implicitfast", "RK4"):
            for dt in dts:
                de, dh = run(p, integ, dt, t_end)
                sps = steps_per_second(p, integ, dt, n=n_bare)
                spc = steps_per_second(p, integ, dt, n=n_cb, callback=_noop_passive)
                print(
                    f"{integ:13s} {dt:8.0e} {de:10.2e} {dh:10.2e} {sps:10.0f} {sps * dt:13.1f}"
                    f" {spc:21.0f}"
                )
    print("\nmax dE/E: largest relative change of kinetic + cord energy; dH/H: relative change "
          "of the angular momentum about the c.m.; steps/s: mj_step per wall-clock second, one "
          "core (no-op py cb: with a Python mjcb_passive that does nothing)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
