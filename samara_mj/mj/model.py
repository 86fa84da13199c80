"""The MuJoCo model of the decelerator, built with MuJoCo's model-editing API (``mujoco.MjSpec``).

Two free bodies and four tension-only cords (DESIGN section 3):

* ``centerbody``: body frame at its c.m., aligned with the centerbody frame of
  :mod:`samara_mj.geometry` (z1 along the cylinder axis toward the face carrying the wing root,
  y1 along the unflapped span, x1 along the chord with the leading edge at -x1).
* ``tip``: the tip rod, body frame at its c.m., z2 along the rod from its leading-edge end to its
  trailing-edge end.

Mass and principal inertia of both bodies are set explicitly, equal to :class:`Params`; the geoms
(a cylinder for the centerbody, a capsule for the rod) are visual only: no collisions and no mass.
The wing fabric has no geom: it is not a rigid body, and a box fixed to either body would show a
wrong shape in flight; viewers draw it from the site positions.

Sites ``root_le``, ``root_te`` (centerbody) and ``tip_le``, ``tip_te`` (tip) carry the eight cord
ends (each site serves two cords). The spatial tendons ``cord_<name>`` (``geometry.CORD_NAMES``)
have stiffness ``params.cord_stiffness`` and the spring dead band ``springlength = (0, L0)`` with L0
the unloaded length, so a cord pulls with ``k (L - L0)`` when stretched and with nothing when
slack; no damping, no limits.

Options: gravity ``(0, 0, -g)``, contacts disabled, air density and viscosity 0 (the aerodynamics
is added by the caller through ``mujoco.set_mjcb_passive``, adding to ``qfrc_passive``).

Integrator and time step (measured by ``benchmarks/cord_frequency.py``): the stiffest cord mode
of the Table-1 built-ins lies at 0.79-1.30 kHz (model-1.5lb highest), so ``omega dt`` is 0.50-0.82
at the default ``dt = 1e-4`` s, well inside RK4's stability limit (2.83). RK4 is the default
because it is 4th order for the rigid-body rotation that the steady state is made of: over 1 s of
a wobbling, 10 Hz spinning pair with vibrating cords, the angular momentum changes by 3e-8
(model-5lb) and 1.3e-7 (model-1.5lb) at dt = 1e-4, against 4.5e-4 and 5e-5 with the semi-implicit
Euler or implicitfast integrators (1st order; nearly the same here, as nothing in the model
depends on velocity). RK4's price is a small numerical damping of the stiff cord modes (damping
ratio 2.4e-3 for model-1.5lb's 1.3 kHz mode at dt = 1e-4, 8e-4 for model-5lb's 1.05 kHz mode; the
cords have no physical damping, so this is the only damping of those modes), which is what its
energy drift of 4e-5 (model-5lb) to 7e-3 (model-1.5lb) per second in that run is; at dt = 5e-5 the drift is 2e-6 and 3e-4. RK4 evaluates the forces, and
the passive callback, four times per step; bare stepping runs ~1e5 steps/s, 10x real time at
1e-4 s. Halve the step for energy-exact studies of cord vibration.

Free-joint state convention (MuJoCo; checked by ``tests/test_model.py``):
``qpos = (position of the body frame origin, world, m (3); orientation quaternion w, x, y, z of
the body frame relative to the world (4))`` and ``qvel = (linear velocity of the body frame
origin in WORLD axes, m/s (3); angular velocity in BODY axes, rad/s (3))``. Here the body frame
origin is the c.m.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

import mujoco
import numpy as np

from . import geometry
from .params import Params
from .userdata import N_USERDATA

BODY_NAMES = ("centerbody", "tip")
ROOT_SITE_NAMES = ("root_le", "root_te")
TIP_SITE_NAMES = ("tip_le", "tip_te")
TENDON_PREFIX = "cord_"

#: The Table-1 built-ins whose MJCF is saved under ``mjcf/`` (design-a/-b have no wing until the
#: design mode solves for it, so their model would be a made-up one; they are not written).
MJCF_BUILTINS = ("model-1.5lb", "model-5lb", "model-8lb", "model-17lb")

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}

_CB_RGBA = (0.55, 0.58, 0.62, 1.0)
_ROD_RGBA = (0.85, 0.45, 0.15, 1.0)
_CORD_RGBA = (0.1, 0.1, 0.1, 1.0)
_SITE_RGBA = (0.9, 0.1, 0.1, 1.0)


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) (4,) of the rotation matrix R (3, 3) (columns: body axes in world)."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of the quaternion q (w, x, y, z) (4,); normalised first."""
    qq = np.asarray(q, dtype=float).copy()
    qq /= np.linalg.norm(qq)
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, qq)
    return m.reshape(3, 3)


def _select_cords(cords: Iterable[str] | None) -> tuple[int, ...]:
    """Indices into geometry.CORDS of the cords to build, in CORDS order."""
    if cords is None:
        return tuple(range(len(geometry.CORDS)))
    wanted = list(cords)
    unknown = [c for c in wanted if c not in geometry.CORD_NAMES]
    if unknown:
        raise ValueError(f"cords: unknown cord name(s) {unknown}; known: {geometry.CORD_NAMES}")
    return tuple(i for i, n in enumerate(geometry.CORD_NAMES) if n in wanted)


def _free_body(spec, name, joint, pos, quat, mass, inertia):
    """A free body with its frame at its c.m. and the given mass (kg) and principal inertia
    (3,) kg m^2, set explicitly (the geoms carry none)."""
    body = spec.worldbody.add_body(name=name, pos=[float(v) for v in pos], quat=[float(v) for v in quat])
    body.add_freejoint(name=joint)
    body.explicitinertial = True
    body.mass = float(mass)
    body.ipos = [0.0, 0.0, 0.0]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.inertia = [float(v) for v in inertia]
    return body


def build_spec(
    params: Params,
    *,
    timestep: float = 1e-4,
    integrator: str = "RK4",
    cords: Sequence[str] | None = None,
) -> mujoco.MjSpec:
    """The model of `params` as an (uncompiled) ``mujoco.MjSpec``.

    params : the decelerator, SI units.
    timestep : s.
    integrator : "RK4" (default, see the module docstring), "Euler", "implicitfast" or "implicit"
        (case-insensitive).
    cords : names from ``geometry.CORD_NAMES`` to include (default all four); a subset is for tests
        and studies of single cords.
    """
    key = integrator.lower()
    if key not in _INTEGRATORS:
        raise ValueError(f"integrator: {integrator!r} is not one of {sorted(_INTEGRATORS)}")
    if not timestep > 0.0:
        raise ValueError(f"timestep: must be > 0 s, got {timestep!r}")
    chosen = _select_cords(cords)

    spec = mujoco.MjSpec()
    # room for the aerodynamic callback's parameters, table and diagnostics (samara_mj.userdata)
    spec.nuserdata = N_USERDATA
    spec.modelname = f"samara {params.name}"
    spec.compiler.degree = False
    # Mass and inertia come from Params only: never from geoms.
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True

    opt = spec.option
    opt.timestep = float(timestep)
    opt.integrator = _INTEGRATORS[key]
    opt.gravity = [0.0, 0.0, -float(params.gravity)]
    opt.density = 0.0  # aerodynamics comes from mjcb_passive, not MuJoCo's fluid model
    opt.viscosity = 0.0
    opt.wind = [0.0, 0.0, 0.0]
    opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT

    # Viewer framing: the whole wing in view (visual only).
    spec.stat.extent = float(2.0 * (params.root_y + params.span))
    spec.stat.center = [0.0, 0.5 * (params.root_y + params.span), 0.0]

    # --- centerbody: frame at its c.m., axes = geometry's centerbody frame.
    cb = _free_body(spec, BODY_NAMES[0], "centerbody_free", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0],
                    params.body_mass, geometry.body_inertia(params))
    cb.add_geom(
        name="centerbody_cylinder",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.5 * params.body_diameter, 0.5 * params.body_height, 0.0],
        contype=0,
        conaffinity=0,
        density=0.0,
        mass=0.0,
        rgba=list(_CB_RGBA),
    )
    site_size = [0.02 * params.chord, 0.0, 0.0]
    for name, pos in zip(ROOT_SITE_NAMES, geometry.root_sites(params)):
        cb.add_site(name=name, pos=[float(v) for v in pos], size=site_size, rgba=list(_SITE_RGBA))

    # --- tip rod: frame at its c.m., z2 along the rod LE -> TE; placed at the unloaded pose.
    tip_pos, tip_rot = geometry.unloaded_tip_pose(params)
    tip = _free_body(spec, BODY_NAMES[1], "tip_free", tip_pos, quat_from_matrix(tip_rot),
                     params.tip_mass, geometry.tip_mass_inertia(params))
    ends = geometry.tip_sites(params)
    tip.add_geom(
        name="tip_rod",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[float(v) for v in np.concatenate([ends[0], ends[1]])],
        size=[0.03 * params.chord, 0.0, 0.0],
        contype=0,
        conaffinity=0,
        density=0.0,
        mass=0.0,
        rgba=list(_ROD_RGBA),
    )
    for name, pos in zip(TIP_SITE_NAMES, ends):
        tip.add_site(name=name, pos=[float(v) for v in pos], size=site_size, rgba=list(_SITE_RGBA))

    # --- cords: tension-only springs through the dead band (0, L0).
    rest = geometry.cord_rest_lengths(params)
    for i in chosen:
        name, i_root, i_tip = geometry.CORDS[i]
        ten = spec.add_tendon(
            name=TENDON_PREFIX + name,
            stiffness=float(params.cord_stiffness),
            springlength=[0.0, float(rest[i])],
            damping=0.0,
            limited=0,
            width=0.01 * params.chord,
            rgba=list(_CORD_RGBA),
        )
        ten.wrap_site(ROOT_SITE_NAMES[i_root])
        ten.wrap_site(TIP_SITE_NAMES[i_tip])
    return spec


def _compile(spec, params: Params) -> mujoco.MjModel:
    """``spec.compile()``; a model MuJoCo refuses (a mass, inertia or length too small for it)
    is a configuration that cannot be used: ConfigError, one line."""
    from .config import ConfigError

    try:
        return spec.compile()
    except ValueError as err:
        why = " ".join(str(err).split()).removeprefix("Error: ")
        raise ConfigError(f"{params.name}: MuJoCo cannot build this model: {why} (a mass, "
                          "inertia or length too small or too large for MuJoCo)") from None


def build_model(params: Params, **kw) -> mujoco.MjModel:
    """The compiled ``mujoco.MjModel`` of `params`; keywords as :func:`build_spec`.

    Raises ConfigError when MuJoCo refuses the model."""
    return _compile(build_spec(params, **kw), params)


def mjcf_xml(params: Params, **kw) -> str:
    """The MJCF text of the model of `params`; keywords as :func:`build_spec`.

    Numbers carry MuJoCo's XML-writer precision (6 significant digits).
    """
    spec = build_spec(params, **kw)
    _compile(spec, params)  # raise on an invalid model here rather than in the viewer
    return spec.to_xml()


# ----------------------------------------------------------------------------- ids and state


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


# ----------------------------------------------------------------------------- cord quantities


def cord_stretch(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Stretch beyond the rest length, max(L - L0, 0) (n,), m, of the cords in :func:`tendon_ids`
    order; needs ``ten_length`` (mj_fwdPosition / mj_forward)."""
    ids = tendon_ids(model)
    return np.maximum(data.ten_length[ids] - model.tendon_lengthspring[ids, 1], 0.0)


def cord_tensions(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Cord tensions k max(L - L0, 0) (n,), N, in :func:`tendon_ids` order (as MuJoCo's spring)."""
    ids = tendon_ids(model)
    return model.tendon_stiffness[ids] * cord_stretch(model, data)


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


# ----------------------------------------------------------------------------- saved MJCF


def write_builtin_mjcf(outdir: str | Path = "mjcf") -> list[Path]:
    """Write ``<outdir>/<name>.xml`` for the Table-1 built-ins (:data:`MJCF_BUILTINS`).

    design-a and design-b are skipped: their wing (span, tip mass, tip c.g.) is what the design
    mode solves for, so any saved model of them would show a wing nobody chose.
    MuJoCo's XML writer prints 6 significant digits, so a model loaded from these files matches
    the Params to ~1e-6 relative, not exactly; simulations use :func:`build_model`.
    Returns the paths written.
    """
    from .config import load_params  # lazy: config imports nothing of this module

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in MJCF_BUILTINS:
        path = out / f"{name}.xml"
        path.write_text(mjcf_xml(load_params(name)))
        paths.append(path)
    return paths


if __name__ == "__main__":
    for _p in write_builtin_mjcf():
        print(_p)
