"""Aerodynamics in MuJoCo: a compiled passive-force callback calling the one aerodynamic kernel.

MuJoCo's ``mjcb_passive`` is process-global. The callback here is a numba ``cfunc`` (native code,
no Python in the loop) that finds everything it needs in the ``mjData`` it is handed: the
configuration's packed parameters, the section table, the wind, the last in-flow and the
diagnostics of the last evaluation all live in ``mjData.userdata`` behind a marker. Data without
the marker (any other model) is left untouched, so two simulations in one process never see each
other's aerodynamics, and :func:`installed` puts back whatever callback was there before.

The callback adds to ``qfrc_passive`` (after MuJoCo's own tendon springs): for each free joint the
aerodynamic force at the c.m. in world axes and the moment about the c.m. in body axes, which are
the generalized forces of the free joint's (world linear, body angular) velocities.
"""
from __future__ import annotations

import contextlib
import math

import mujoco
import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from samara_mj.core import aero
from samara_mj.core.layout import O, O_SIZE, P_SIZE
from samara_mj.core.params import Params

from .structs import checked_offsets
from .userdata import MAGIC, N_TABLE, N_USERDATA, U


def _pointer_cast(target):
    """An intrinsic turning an int64 address into a pointer to `target` (a numba type)."""
    @intrinsic
    def cast(typingctx, addr):
        sig = types.CPointer(target)(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(target)))

        return sig, codegen

    return cast


_f64_ptr = _pointer_cast(types.float64)
_i64_ptr = _pointer_cast(types.int64)

# byte offsets in mjModel / mjData, from MuJoCo's own struct description (mj.structs)
_OFF = checked_offsets()
O_NUSER = _OFF["model.nuserdata"]
O_TIME = _OFF["data.time"]
O_QPOS = _OFF["data.qpos"]
O_QVEL = _OFF["data.qvel"]
O_QFRC = _OFF["data.qfrc_passive"]
O_USER = _OFF["data.userdata"]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _quat_into(q, i, R):
    """The rotation matrix of the quaternion q[i:i+4] (w, x, y, z) into R (3, 3)."""
    w, x, y, z = q[i], q[i + 1], q[i + 2], q[i + 3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _rotate(q, i, v, j):
    """R(q[i:i+4]) v[j:j+3] as three numbers, without building R (the held stages)."""
    w, x, y, z = q[i], q[i + 1], q[i + 2], q[i + 3]
    a, b, c = v[j], v[j + 1], v[j + 2]
    return ((1 - 2 * (y * y + z * z)) * a + 2 * (x * y - w * z) * b + 2 * (x * z + w * y) * c,
            2 * (x * y + w * z) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z - w * x) * c,
            2 * (x * z - w * y) * a + 2 * (y * z + w * x) * b + (1 - 2 * (x * x + y * y)) * c)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _mv_into(R, v, j, out, k):
    """out[k:k+3] = R v[j:j+3]."""
    for r in range(3):
        out[k + r] = R[r, 0] * v[j] + R[r, 1] * v[j + 1] + R[r, 2] * v[j + 2]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _mtv_into(R, v, j, out, k):
    """out[k:k+3] = R^T v[j:j+3]."""
    for r in range(3):
        out[k + r] = R[0, r] * v[j] + R[1, r] * v[j + 1] + R[2, r] * v[j + 2]


@numba.njit(cache=True, error_model="numpy")
def apply_aero(qpos, qvel, qfrc, user, time, timestep):
    """Add the aerodynamic generalized forces of the two free bodies to qfrc (12,).

    With the hold on (user[U.HOLD] = 1), the kernel runs once per time step, at the first call
    of a step, and the later Runge-Kutta stages of that step reuse its loads expressed in each
    body's own axes (exact in steady lunar rotation, where those are constant); with it off, every
    call evaluates the kernel (mj_forward for the steady Newton). The matrices and angular
    velocities live in the userdata's scratch block; the kernel's one allocation is its strips'
    working rows (once a step with the hold), and the held stages allocate nothing: they rotate
    the held loads straight from the quaternions.
    """
    scale = user[U.SCALE]
    held = user[U.HOLD_LOADS:U.HOLD_LOADS + 12]
    fresh = not (user[U.HOLD] > 0.5 and user[U.HOLD_TIME] <= time < user[U.HOLD_TIME] + 0.999 * timestep)
    if fresh:
        prm = user[U.PARAMS:U.PARAMS + P_SIZE]
        out = user[U.OUT:U.OUT + O_SIZE]
        table = user[U.TABLE:U.TABLE + N_TABLE].reshape((3, N_TABLE // 3))
        R1 = user[U.SCRATCH:U.SCRATCH + 9].reshape((3, 3))
        R2 = user[U.SCRATCH + 9:U.SCRATCH + 18].reshape((3, 3))
        w = user[U.SCRATCH + 18:U.SCRATCH + 24]
        _quat_into(qpos, 3, R1)
        _quat_into(qpos, 10, R2)
        _mv_into(R1, qvel, 3, w, 0)  # the free joint's angular velocity is in body axes
        _mv_into(R2, qvel, 9, w, 3)
        aero.aero_loads(prm, table, qpos[0:3], R1, qvel[0:3], w[0:3], qpos[7:10], R2,
                        qvel[6:9], w[3:6], user[U.WIND:U.WIND + 6], user[U.INFLOW], out)
        user[U.INFLOW] = out[O.INFLOW]
        user[U.CALLS] += 1.0
        user[U.HOLD_TIME] = time
        # body axes: centerbody force and moment in R1, tip force and moment in R2
        _mtv_into(R1, out, O.F1, held, 0)
        _mtv_into(R1, out, O.M1, held, 3)
        _mtv_into(R2, out, O.F2, held, 6)
        _mtv_into(R2, out, O.M2, held, 9)
    f10, f11, f12 = _rotate(qpos, 3, held, 0)
    f20, f21, f22 = _rotate(qpos, 10, held, 6)
    qfrc[0] += scale * f10
    qfrc[1] += scale * f11
    qfrc[2] += scale * f12
    qfrc[6] += scale * f20
    qfrc[7] += scale * f21
    qfrc[8] += scale * f22
    for i in range(3):
        qfrc[3 + i] += scale * held[3 + i]
        qfrc[9 + i] += scale * held[9 + i]


@intrinsic
def _addr(typingctx, ptr):
    """The address held by a pointer, as int64."""
    sig = types.int64(ptr)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], context.get_value_type(types.int64))

    return sig, codegen


@numba.cfunc(types.void(types.CPointer(types.int64), types.CPointer(types.int64)), cache=True)
def _passive(mp, dp):
    nuser = numba.carray(_i64_ptr(_addr(mp) + O_NUSER), 1)[0]
    if nuser < N_USERDATA:
        return
    user = numba.carray(_f64_ptr(dp[O_USER // 8]), N_USERDATA)
    if user[U.MAGIC] != MAGIC:
        return
    qpos = numba.carray(_f64_ptr(dp[O_QPOS // 8]), 14)
    qvel = numba.carray(_f64_ptr(dp[O_QVEL // 8]), 12)
    qfrc = numba.carray(_f64_ptr(dp[O_QFRC // 8]), 12)
    time = numba.carray(_f64_ptr(_addr(dp) + O_TIME), 1)[0]
    timestep = user[U.TIMESTEP]
    apply_aero(qpos, qvel, qfrc, user, time, timestep)


def callback_pointer():
    """The native callback (a ctypes function) for ``mujoco.set_mjcb_passive``."""
    return _passive.ctypes


def configure(model: mujoco.MjModel, data: mujoco.MjData, params: Params, *,
              wind=(0.0, 0.0, 0.0), aero_scale: float = 1.0, hold: bool = False) -> None:
    """Load a configuration's aerodynamics into `data.userdata` (the model must come from
    :func:`samara_mj.mj.model.build_model`, which reserves the space and the joint order).

    hold : evaluate the kernel once per time step and reuse it, in body axes, for the later
    Runge-Kutta stages (for drops; see :func:`apply_aero`); off, every call evaluates it.
    """
    if model.nuserdata < N_USERDATA:
        raise ValueError(f"model: nuserdata {model.nuserdata} < {N_USERDATA}; build it with "
                         "samara_mj.mj.model.build_model")
    if model.njnt != 2 or list(model.jnt_qposadr) != [0, 7] or list(model.jnt_dofadr) != [0, 6]:
        raise ValueError("model: expected the two free joints of samara_mj.model (centerbody, tip)")
    prm, table = aero.pack(params)
    u = data.userdata
    u[:] = 0.0
    u[U.PARAMS:U.PARAMS + P_SIZE] = prm
    u[U.TABLE:U.TABLE + N_TABLE] = table.ravel()
    u[U.WIND:U.WIND + 6] = aero.air_velocity(wind)
    u[U.SCALE] = aero_scale
    u[U.INFLOW] = math.nan
    u[U.HOLD] = 1.0 if hold else 0.0
    u[U.HOLD_TIME] = -math.inf
    u[U.TIMESTEP] = model.opt.timestep
    u[U.MAGIC] = MAGIC


def set_wind(data: mujoco.MjData, wind) -> None:
    """Change the air velocity seen by the callback: world, m/s, (3,) at both bodies or (2, 3)
    at the centerbody and at the tip."""
    data.userdata[U.WIND:U.WIND + 6] = aero.air_velocity(wind)


def set_aero_scale(data: mujoco.MjData, scale: float) -> None:
    """Scale the aerodynamic loads (0 switches them off)."""
    data.userdata[U.SCALE] = scale


def diagnostics(data: mujoco.MjData) -> np.ndarray:
    """A copy of the kernel output of the last evaluation (core.layout.O)."""
    return data.userdata[U.OUT:U.OUT + O_SIZE].copy()


def forget_inflow(data: mujoco.MjData) -> None:
    """Start the next in-flow solve from scratch (each state on its own, as the paper method)."""
    data.userdata[U.INFLOW] = math.nan


def reset_hold(data: mujoco.MjData) -> None:
    """Forget the held loads: the next call evaluates the kernel (after the time was reset)."""
    data.userdata[U.HOLD_TIME] = -math.inf


@contextlib.contextmanager
def installed():
    """Install the callback for the duration of a block; restore the previous one after."""
    previous = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(callback_pointer())
    try:
        yield
    finally:
        mujoco.set_mjcb_passive(previous)
