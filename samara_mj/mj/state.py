"""The state of the two free bodies in MuJoCo: reading and writing it, the lunar-rotation state of
the paper's 11 unknowns, the reduced coordinates of lunar rotation, cords, energies and momenta.

Free-joint state convention (MuJoCo; checked by the tests): ``qpos = (position of the body frame
origin, world, m (3); orientation quaternion w, x, y, z of the body frame relative to the world
(4))`` and ``qvel = (linear velocity of the body frame origin in WORLD axes, m/s (3); angular
velocity in BODY axes, rad/s (3))``. The body frame origins are the c.m.s here.
"""
from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

from samara_mj.core import geometry
from samara_mj.core.lunar import lunar_state
from samara_mj.core.params import Params

from .model import BODY_NAMES, TENDON_PREFIX, matrix_from_quat, quat_from_matrix

def body_ids(model: mujoco.MjModel) -> tuple[int, int]:
    """(centerbody id, tip id) in `model`."""
    ids = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in BODY_NAMES)
    if min(ids) < 0:
        raise KeyError(f"model lacks the bodies {BODY_NAMES}")
    return ids  # type: ignore[return-value]


def tendon_ids(model: mujoco.MjModel) -> np.ndarray:
    """Tendon ids (n,) of the cords present in `model`, in ``geometry.CORD_NAMES`` order (n = 4
    for the full model)."""
    ids = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, TENDON_PREFIX + n)
        for n in geometry.CORD_NAMES
    ]
    return np.array([i for i in ids if i >= 0], dtype=np.int64)


def cord_names(model: mujoco.MjModel) -> tuple[str, ...]:
    """Names (from ``geometry.CORD_NAMES``) of the cords present in `model`, as :func:`tendon_ids`."""
    return tuple(
        n
        for n in geometry.CORD_NAMES
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, TENDON_PREFIX + n) >= 0
    )


def _free_adr(model: mujoco.MjModel, body: int) -> tuple[int, int]:
    j = int(model.body_jntadr[body])
    return int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])


def set_state(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    *,
    body_pos: np.ndarray,
    body_quat: np.ndarray,
    body_linvel_world: np.ndarray,
    body_angvel_body: np.ndarray,
    tip_pos: np.ndarray,
    tip_quat: np.ndarray,
    tip_linvel_world: np.ndarray,
    tip_angvel_body: np.ndarray,
) -> None:
    """Write qpos and qvel of the two free joints (does not call mj_forward).

    body_pos, tip_pos : c.m. positions, world, m (3,).
    body_quat, tip_quat : orientation quaternions (w, x, y, z) (4,) of the body frames relative
        to the world (normalised here).
    body_linvel_world, tip_linvel_world : c.m. velocities in world axes, m/s (3,).
    body_angvel_body, tip_angvel_body : angular velocities in each body's own axes, rad/s (3,).

    MuJoCo's free joint stores exactly these: qpos = (pos (3), quat (4)), qvel = (linear velocity
    of the body frame origin in world axes (3), angular velocity in body axes (3)); the body frame
    origins are the c.m.s here.
    """
    for b, pos, quat, v, w in (
        (body_ids(model)[0], body_pos, body_quat, body_linvel_world, body_angvel_body),
        (body_ids(model)[1], tip_pos, tip_quat, tip_linvel_world, tip_angvel_body),
    ):
        qa, da = _free_adr(model, b)
        q = np.asarray(quat, dtype=float)
        data.qpos[qa : qa + 3] = np.asarray(pos, dtype=float)
        data.qpos[qa + 3 : qa + 7] = q / np.linalg.norm(q)
        data.qvel[da : da + 3] = np.asarray(v, dtype=float)
        data.qvel[da + 3 : da + 6] = np.asarray(w, dtype=float)


def get_state(model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, np.ndarray]:
    """The state of both bodies from qpos/qvel, keys and conventions as :func:`set_state`
    (copies)."""
    out: dict[str, np.ndarray] = {}
    for prefix, b in zip(("body", "tip"), body_ids(model)):
        qa, da = _free_adr(model, b)
        out[f"{prefix}_pos"] = data.qpos[qa : qa + 3].copy()
        out[f"{prefix}_quat"] = data.qpos[qa + 3 : qa + 7].copy()
        out[f"{prefix}_linvel_world"] = data.qvel[da : da + 3].copy()
        out[f"{prefix}_angvel_body"] = data.qvel[da + 3 : da + 6].copy()
    return out




def cord_stretch(model: mujoco.MjModel, data: mujoco.MjData, ids: np.ndarray | None = None
                 ) -> np.ndarray:
    """Stretch beyond the rest length, max(L - L0, 0) (n,), m, of the cords in :func:`tendon_ids`
    order (or of the tendons `ids`); needs ``ten_length`` (mj_fwdPosition / mj_forward)."""
    ids = tendon_ids(model) if ids is None else ids
    return np.maximum(data.ten_length[ids] - model.tendon_lengthspring[ids, 1], 0.0)


def cord_tensions(model: mujoco.MjModel, data: mujoco.MjData, ids: np.ndarray | None = None
                  ) -> np.ndarray:
    """Cord tensions k max(L - L0, 0) (n,), N, in :func:`tendon_ids` order (as MuJoCo's spring);
    `ids` (from :func:`tendon_ids`) saves the name look-ups in a loop."""
    ids = tendon_ids(model) if ids is None else ids
    return model.tendon_stiffness[ids] * cord_stretch(model, data, ids)


def cord_energy(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Elastic energy of the cords, sum k s^2 / 2, J."""
    ids = tendon_ids(model)
    s = cord_stretch(model, data)
    return float(0.5 * np.sum(model.tendon_stiffness[ids] * s * s))


def kinetic_energy(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Kinetic energy of both bodies, J, from qvel (c.m. frames: translation plus rotation)."""
    t = 0.0
    for b in body_ids(model):
        _, da = _free_adr(model, b)
        v = data.qvel[da : da + 3]
        w = data.qvel[da + 3 : da + 6]
        t += 0.5 * model.body_mass[b] * v @ v + 0.5 * w @ (model.body_inertia[b] * w)
    return float(t)


def momenta(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """Total linear momentum (3,), kg m/s, and angular momentum about the system c.m. (3,),
    kg m^2/s, world axes, from qpos/qvel (body frames at the c.m.s, principal axes)."""
    ms, rs, vs, hs = [], [], [], []
    for b in body_ids(model):
        qa, da = _free_adr(model, b)
        R = matrix_from_quat(data.qpos[qa + 3 : qa + 7])
        w = data.qvel[da + 3 : da + 6]
        ms.append(model.body_mass[b])
        rs.append(data.qpos[qa : qa + 3].copy())
        vs.append(data.qvel[da : da + 3].copy())
        hs.append(R @ (model.body_inertia[b] * w))
    m = np.array(ms)
    r = np.array(rs)
    v = np.array(vs)
    rc = (m[:, None] * r).sum(0) / m.sum()
    p = (m[:, None] * v).sum(0)
    h = sum(np.cross(r[i] - rc, m[i] * v[i]) + hs[i] for i in range(len(m)))
    return p, np.asarray(h)


def set_lunar_state(model, data, p: Params, q: np.ndarray, *, altitude: float = 0.0):
    """Write the lunar-rotation state of unknowns q (11,) into the two free joints, the
    centerbody's c.m. `altitude` m above the origin; returns the required accelerations
    (a1, a2) of both c.m. (world, m/s^2)."""
    x1, R1, v1, w1, x2, R2, v2, w2, a1, a2, _ = lunar_state(
        np.ascontiguousarray(q, dtype=float), p.body_mass, p.tip_mass)
    lift = np.array([0.0, 0.0, altitude])
    set_state(model, data, body_pos=x1 + lift, body_quat=quat_from_matrix(R1),
              body_linvel_world=v1, body_angvel_body=R1.T @ w1, tip_pos=x2 + lift,
              tip_quat=quat_from_matrix(R2), tip_linvel_world=v2, tip_angvel_body=R2.T @ w2)
    return a1, a2


def move_rigidly(model, data, p: Params, *, rotation: np.ndarray | None = None,
                 velocity=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0)) -> None:
    """Turn the two bodies as one rigid whole about the system c.g. by `rotation` (3, 3), then
    add the velocity `velocity` (world, m/s, (3,)) and the rigid rotation `rates` (world, rad/s,
    (3,)) about the c.g. to their motion (a carrier's release: its speed, the attitude and rates
    the vehicle leaves it with). The relative motion of the bodies turns with them."""
    s = get_state(model, data)
    m1, m2 = p.body_mass, p.tip_mass
    cg = (m1 * s["body_pos"] + m2 * s["tip_pos"]) / (m1 + m2)
    Q = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    if Q.shape != (3, 3) or not np.allclose(Q @ Q.T, np.eye(3), atol=1e-9):
        raise ValueError("rotation: expected a (3, 3) rotation matrix")
    v0 = np.asarray(velocity, dtype=float)
    w0 = np.asarray(rates, dtype=float)
    new = {}
    for b in ("body", "tip"):
        R = Q @ matrix_from_quat(s[f"{b}_quat"])
        r = Q @ (s[f"{b}_pos"] - cg)
        new[f"{b}_pos"] = cg + r
        new[f"{b}_quat"] = quat_from_matrix(R)
        new[f"{b}_linvel_world"] = Q @ s[f"{b}_linvel_world"] + v0 + np.cross(w0, r)
        new[f"{b}_angvel_body"] = s[f"{b}_angvel_body"] + R.T @ w0
    set_state(model, data, **new)


# --- reduced coordinates ----------------------------------------------------------------------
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


@numba.njit(cache=True, error_model="numpy")
def _unit_quat_matrix(q, i, R):
    """R (3, 3) of the quaternion q[i:i+4] (w, x, y, z), normalised first (as
    :func:`samara_mj.mj.model.matrix_from_quat`)."""
    n = math.sqrt(q[i] * q[i] + q[i + 1] * q[i + 1] + q[i + 2] * q[i + 2] + q[i + 3] * q[i + 3])
    w, x, y, z = q[i] / n, q[i + 1] / n, q[i + 2] / n, q[i + 3] / n
    R[0, 0] = w * w + x * x - y * y - z * z
    R[1, 1] = w * w - x * x + y * y - z * z
    R[2, 2] = w * w - x * x - y * y + z * z
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)


@numba.njit(cache=True, error_model="numpy")
def _reduced_into(qpos, qvel, out):
    """The 18 reduced coordinates of qpos (14,), qvel (12,) into out (18,) (see
    :func:`reduced_state`); compiled, since the stability takes about ninety a solve."""
    R1 = np.empty((3, 3))
    R2 = np.empty((3, 3))
    _unit_quat_matrix(qpos, 3, R1)
    _unit_quat_matrix(qpos, 10, R2)
    out[0] = math.acos(max(-1.0, min(1.0, R1[2, 2])))  # cone
    out[1] = math.atan2(R1[2, 0], R1[2, 1])  # phi
    psi = math.atan2(R1[0, 2], -R1[1, 2])  # heading
    c, s = math.cos(psi), math.sin(psi)
    rel = np.empty(3)
    d = np.empty(3)
    vrel = np.empty(3)
    w2 = np.empty(3)
    w2w = np.empty(3)
    for i in range(3):
        w2w[i] = R2[i, 0] * qvel[9] + R2[i, 1] * qvel[10] + R2[i, 2] * qvel[11]
    for i in range(3):  # R1^T (...)
        rel[i] = (R1[0, i] * (qpos[7] - qpos[0]) + R1[1, i] * (qpos[8] - qpos[1])
                  + R1[2, i] * (qpos[9] - qpos[2]))
        d[i] = R1[0, i] * R2[0, 2] + R1[1, i] * R2[1, 2] + R1[2, i] * R2[2, 2]
        vrel[i] = (R1[0, i] * (qvel[6] - qvel[0]) + R1[1, i] * (qvel[7] - qvel[1])
                   + R1[2, i] * (qvel[8] - qvel[2]))
        w2[i] = R1[0, i] * w2w[0] + R1[1, i] * w2w[1] + R1[2, i] * w2w[2]
    out[2], out[3], out[4] = rel[0], rel[1], rel[2]
    # the rod direction d as z-x-z angles (geometry.zxz_of_axis)
    dn = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    out[6] = math.acos(min(max(d[2] / dn, -1.0), 1.0))
    out[5] = math.atan2(d[0] / dn, -(d[1] / dn))
    out[7], out[8], out[9] = qvel[3], qvel[4], qvel[5]  # body angular velocity, body axes
    out[10] = c * qvel[0] + s * qvel[1]  # c.m. velocity in the turned axes
    out[11] = -s * qvel[0] + c * qvel[1]
    out[12] = qvel[2]
    out[13], out[14], out[15] = vrel[0], vrel[1], vrel[2]
    # the tip's angular velocity normal to the rod: along ea = d x y1 / |.| and eb = d x ea
    ea0, ea2 = -d[2], d[0]
    na = math.sqrt(ea0 * ea0 + ea2 * ea2)
    ea0, ea2 = ea0 / na, ea2 / na
    eb0, eb1, eb2 = d[1] * ea2, d[2] * ea0 - d[0] * ea2, -d[1] * ea0
    out[16] = w2[0] * ea0 + w2[2] * ea2
    out[17] = w2[0] * eb0 + w2[1] * eb1 + w2[2] * eb2


def reduced_state(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """The 18 coordinates (SI) of a MuJoCo state that are constant in lunar rotation.

    Seen from axes that turn with the wing, steady lunar rotation is an equilibrium: the
    centerbody's cone and roll, the tip's position and rod direction relative to the centerbody,
    the angular velocity in body axes, the c.m. velocity in axes turned with the heading, the
    tip's relative velocity and its angular velocity normal to the rod. The absolute position,
    the heading and the rod's roll about its own axis, on which the dynamics do not depend, are
    left out. Order: cone, phi, tip position relative to the centerbody (3, centerbody axes), rod
    psi2, theta2, body angular velocity (3, body axes), c.m. velocity (3, turned axes), tip
    velocity relative to the centerbody (3, centerbody axes), tip angular velocity along the
    two rod normals.
    """
    out = np.empty(N_REDUCED)
    _reduced_into(np.ascontiguousarray(qpos, dtype=float), np.ascontiguousarray(qvel, dtype=float),
                  out)
    return out


def reduced_scales(p: Params, spin: float) -> np.ndarray:
    """Typical sizes (18,) of the reduced coordinates at spin rate `spin` (rad/s), to weigh the
    modes' eigenvectors."""
    length = p.span
    speed = spin * p.rotor_radius
    return np.array([0.1, 0.1, length, length, length, 0.1, 0.1, spin * 0.1, spin * 0.1, spin * 0.1,
                     speed * 0.1, speed * 0.1, speed * 0.1, speed * 0.1, speed * 0.1, speed * 0.1,
                     spin * 0.1, spin * 0.1])
