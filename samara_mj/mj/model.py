"""The MuJoCo model of the decelerator, built with MuJoCo's model-editing API (``mujoco.MjSpec``).

Two free bodies and four tension-only cords (docs/design.md, section 3):

* ``centerbody``: body frame at its c.m., aligned with the centerbody frame of
  :mod:`samara_mj.geometry` (z1 along the cylinder axis toward the face carrying the wing root,
  y1 along the unflapped span, x1 along the chord with the leading edge at -x1).
* ``tip``: the tip rod, body frame at its c.m., z2 along the rod from its leading-edge end to its
  trailing-edge end.

Mass and principal inertia of both bodies are set explicitly, equal to :class:`Params`; the geoms
(a cylinder for the centerbody, a capsule for the rod) are visual only: no collisions (contype =
conaffinity = 0), no density, no mass, in geom group :data:`VISUAL_GROUP`. The wing fabric is a
skin named ``wing`` (MuJoCo's purely visual, body-driven mesh): its root edge is bound to the
centerbody and its tip edge to the tip rod, so it is drawn between the root chord and the rod
however the tip moves (flap, lag, twist), and it has no mass, no forces and no collisions: the
dynamics are those of the two bodies and the four cords alone (a flex would be simulated; a geom
fixed to either body would show a wrong shape in flight). The cords are drawn with explicit widths
and one colour each (:data:`CORD_RGBA`).

Sites ``root_le``, ``root_te`` (centerbody) and ``tip_le``, ``tip_te`` (tip) carry the eight cord
ends (each site serves two cords). The spatial tendons ``cord_<name>`` (``geometry.CORD_NAMES``)
have stiffness ``params.cord_stiffness`` and the spring dead band ``springlength = (0, L0)`` with L0
the unloaded length, so a cord pulls with ``k (L - L0)`` when stretched and with nothing when
slack; no limits. Each has the damping ``params.cord_damping`` = 2 zeta sqrt(k m2) on its
length's rate (``model.cord_damping_ratio``, zeta = 0.02 by default), which is zero in lunar
rotation, where no cord stretches, and makes the cords' own modes decay by a property of the
cords rather than of the integrator.

Options: gravity ``(0, 0, -g)``, contacts disabled, air density and viscosity 0 (the aerodynamics
is added by the caller through ``mujoco.set_mjcb_passive``, adding to ``qfrc_passive``).

Integrator and time step (measured by ``benchmarks/cord_frequency.py``): the stiffest cord mode of
the Table-1 built-ins lies at 0.79-1.30 kHz (model-1.5lb highest), so ``omega dt`` is 0.50-0.82 at
the builder's default ``dt = 1e-4`` s, well inside RK4's stability limit (2.83). The MJCF written
for users (:func:`mjcf_xml`, ``mjcf/*.xml``, ``samara mjcf``) carries the drop's time step instead,
``samara_mj.core.choices.DROP_DT`` = 2e-4 s (``omega dt`` 1.0-1.6, still inside the limit), so a
model loaded from the file and stepped as it is behaves as ``samara drop`` does. RK4 is the default
because it is 4th order for the rigid-body rotation that the steady state is made of: over 1 s of a
wobbling, 10 Hz spinning pair with vibrating cords, the angular momentum changes by 3e-8
(model-5lb) and 1.3e-7 (model-1.5lb) at dt = 1e-4, against 4.5e-4 and 5e-5 with the semi-implicit
Euler or implicitfast integrators (1st order; nearly the same here, as nothing in the model depends
on velocity). RK4's price is a small numerical damping of the stiff cord modes (damping ratio
2.4e-3 for model-1.5lb's 1.3 kHz mode at dt = 1e-4, 8e-4 for model-5lb's 1.05 kHz mode; with
``model.cord_damping_ratio = 0`` this is the only damping of those modes), which is what its energy
drift of 4e-5 (model-5lb) to 7e-3 (model-1.5lb) per second in that run is; at dt = 5e-5 the drift
is 2e-6 and 3e-4. RK4 evaluates the forces, and the passive callback, four times per step; bare
stepping runs ~1e5 steps/s, 10x real time at 1e-4 s. Halve the step for energy-exact studies of
cord vibration.

Free-joint state convention (MuJoCo; checked by ``tests/test_model.py``):
``qpos = (position of the body frame origin, world, m (3); orientation quaternion w, x, y, z of
the body frame relative to the world (4))`` and ``qvel = (linear velocity of the body frame
origin in WORLD axes, m/s (3); angular velocity in BODY axes, rad/s (3))``. Here the body frame
origin is the c.m.
"""
from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Iterable, Sequence

import mujoco
import numpy as np

from samara_mj.core import geometry
from samara_mj.core.choices import DROP_DT
from samara_mj.core.config import ConfigError, load_params
from samara_mj.core.params import Params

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

#: geom/skin group of everything that is only drawn (MuJoCo's viewer shows groups 0-2)
VISUAL_GROUP = 1
WING_SKIN = "wing"

_CB_RGBA = (0.55, 0.58, 0.62, 1.0)
_ROD_RGBA = (0.85, 0.45, 0.15, 1.0)
_WING_RGBA = (0.92, 0.78, 0.35, 0.85)
_SITE_RGBA = (0.9, 0.1, 0.1, 1.0)
#: cord colours (geometry.CORD_NAMES order): leading edge, trailing edge, the two diagonals
CORD_RGBA = ((0.15, 0.45, 0.95, 1.0), (0.95, 0.55, 0.1, 1.0), (0.3, 0.75, 0.35, 1.0),
             (0.85, 0.2, 0.2, 1.0))
#: cord width drawn, in chords (1 % of the chord: 1 mm on the 4 in chord of model-5lb)
CORD_WIDTH_CHORDS = 0.01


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
        group=VISUAL_GROUP,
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
        group=VISUAL_GROUP,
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
            damping=[float(params.cord_damping), 0.0, 0.0],
            limited=0,
            width=CORD_WIDTH_CHORDS * params.chord,
            rgba=list(CORD_RGBA[i]),
        )
        ten.wrap_site(ROOT_SITE_NAMES[i_root])
        ten.wrap_site(TIP_SITE_NAMES[i_tip])

    _add_wing_skin(spec, params, tip_pos, tip_rot)
    # a light from above (visual only), besides the viewer's headlight
    spec.worldbody.add_light(name="sun", pos=[0.0, 0.0, 5.0], dir=[0.0, 0.0, -1.0],
                             diffuse=[0.5, 0.5, 0.5], specular=[0.1, 0.1, 0.1])
    return spec


def _add_wing_skin(spec, params: Params, tip_pos, tip_rot) -> None:
    """The wing as a two-triangle skin: vertices root LE, root TE (bound to the centerbody) and
    tip TE, tip LE (bound to the tip), given in world coordinates at the bind pose (the model's
    initial pose: centerbody at the origin, tip at its unloaded pose). Visual only."""
    roots = geometry.root_sites(params)
    tips = np.asarray(tip_pos) + geometry.tip_sites(params) @ np.asarray(tip_rot).T
    skin = spec.add_skin()
    skin.name = WING_SKIN
    skin.vert = [float(v) for v in np.concatenate([roots[0], roots[1], tips[1], tips[0]])]
    skin.face = [0, 1, 2, 0, 2, 3]
    skin.bodyname = [BODY_NAMES[0], BODY_NAMES[1]]
    skin.bindpos = [0.0, 0.0, 0.0] + [float(v) for v in tip_pos]
    skin.bindquat = [1.0, 0.0, 0.0, 0.0] + [float(v) for v in quat_from_matrix(tip_rot)]
    skin.vertid = [[0, 1], [2, 3]]
    skin.vertweight = [[1.0, 1.0], [1.0, 1.0]]
    skin.rgba = list(_WING_RGBA)
    skin.group = VISUAL_GROUP


def _compile(spec, params: Params) -> mujoco.MjModel:
    """``spec.compile()``; a model MuJoCo refuses (a mass, inertia or length too small for it)
    is a configuration that cannot be used: ConfigError, one line."""
    try:
        return spec.compile()
    except ValueError as err:
        why = " ".join(str(err).split()).removeprefix("Error: ")
        keys = next((k for body, k in _BODY_KEYS.items() if f"Element name '{body}'" in why),
                    "a mass, inertia or length")
        raise ConfigError(f"{params.name}: MuJoCo cannot build this model: {why} (check {keys}: "
                          "too small or too large for MuJoCo)") from None


#: the configuration keys behind each body's mass and inertia (named when MuJoCo refuses one)
_BODY_KEYS = {
    BODY_NAMES[0]: "centerbody.mass_lbm, centerbody.inertia_xy_lb_in2, centerbody.inertia_z_lb_in2",
    BODY_NAMES[1]: "wing.tip_mass_lbm, model.tip_rod_inertia_lb_in2, "
                   "model.tip_rod_axial_inertia_lb_in2",
}


def build_model(params: Params, **kw) -> mujoco.MjModel:
    """The compiled ``mujoco.MjModel`` of `params`; keywords as :func:`build_spec`.

    Raises ConfigError when MuJoCo refuses the model."""
    return _compile(build_spec(params, **kw), params)


def mjcf_xml(params: Params, **kw) -> str:
    """The MJCF text of the model of `params`; keywords as :func:`build_spec`.

    Numbers carry MuJoCo's XML-writer precision (6 significant digits). The time step is the
    drop's, ``samara_mj.core.choices.DROP_DT`` (s), unless `timestep` is given.
    """
    kw.setdefault("timestep", DROP_DT)
    spec = build_spec(params, **kw)
    _compile(spec, params)  # raise on an invalid model here rather than in the viewer
    return spec.to_xml()


# ----------------------------------------------------------------------------- saved MJCF


def mjcf_summary(params: Params, xml: str) -> dict:
    """What an MJCF text holds, for ``samara mjcf --json``: sizes, masses (kg), the time step and
    integrator, the cords."""
    model = mujoco.MjModel.from_xml_string(xml)
    return {"name": params.name, "bytes": len(xml.encode()), "nbody": int(model.nbody - 1),
            "ntendon": int(model.ntendon), "nuserdata": int(model.nuserdata),
            "timestep_s": float(model.opt.timestep),
            "integrator": mujoco.mjtIntegrator(model.opt.integrator).name.removeprefix("mjINT_"),
            "body_mass_kg": float(model.body_mass[1]), "tip_mass_kg": float(model.body_mass[2]),
            "cords": [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TENDON, i)
                      for i in range(model.ntendon)]}


# ----------------------------------------------------------------------------- scene files

#: a scene file is ``<name>-scene.xml`` beside ``<name>.xml``, which it includes (MuJoCo
#: Menagerie's pair of a model file for programs and a scene file for the viewer)
SCENE_SUFFIX = "-scene"
#: the scene's keyframe: steady lunar rotation of the configuration
LUNAR_KEY = "lunar"
#: the scene's camera and light that follow the vehicle: mode ``trackcom`` in the world body keeps
#: them at a fixed offset from the centre of mass of the whole model (both bodies), their
#: orientation fixed in the world, however far the vehicle falls
CHASE_CAMERA = "chase"
CHASE_LIGHT = "chase_light"
#: the chase camera's offset from the centre of mass, in extents (``statistic/extent``: the wing's
#: diameter, 2 (root_y + span)): behind (-y) and above (+z), looking at the centre of mass
CHASE_CAMERA_OFFSET = (0.0, -1.5, 0.75)
#: the chase light's offset from the centre of mass, in extents: straight above, shining down
CHASE_LIGHT_OFFSET = (0.0, 0.0, 4.0)
#: the ground plane's name (z = 0: the ground of a drop, whose release is at altitude above it)
GROUND = "ground"

_SKY_TOP, _SKY_HORIZON = (0.35, 0.55, 0.85), (0.85, 0.9, 0.97)
_GROUND_RGB1, _GROUND_RGB2 = (0.36, 0.45, 0.3), (0.3, 0.38, 0.25)

_SCENE = """<mujoco model="samara {name} scene">
  <!-- {comment} -->
  <include file="{model_file}"/>

  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="{sky_top}" rgb2="{sky_horizon}" width="512" height="3072"/>
    <texture name="{ground}" type="2d" builtin="checker" rgb1="{ground1}" rgb2="{ground2}" width="300" height="300"/>
    <material name="{ground}" texture="{ground}" texuniform="true" texrepeat="10 10"/>
  </asset>

  <worldbody>
    <geom name="{ground}" type="plane" size="0 0 1" material="{ground}" contype="0" conaffinity="0" group="{group}"/>
    <light name="{light}" mode="trackcom" pos="{light_pos}" dir="0 0 -1" cutoff="45" diffuse="0.6 0.6 0.6" specular="0.2 0.2 0.2"/>
    <camera name="{camera}" mode="trackcom" pos="{camera_pos}" xyaxes="{camera_xyaxes}"/>
  </worldbody>

  <keyframe>
    <key name="{key}" qpos="{qpos}" qvel="{qvel}"/>
  </keyframe>
</mujoco>
"""


def _g(values) -> str:
    """Numbers as MuJoCo's XML writer prints them (6 significant digits)."""
    return " ".join(f"{float(v) + 0.0:.6g}" for v in values)  # + 0.0: no "-0"


def _exact(values) -> str:
    """Numbers that read back to the same double (Python's shortest round-trip repr)."""
    return " ".join(repr(float(v)) for v in values)


def scene_xml(params: Params, qpos, qvel, *, model_file: str | None = None,
              note: str = "steady lunar rotation") -> str:
    """The MJCF text of the scene of `params`: an ``<include>`` of its model file, a sky box, a
    ground plane at z = 0, a light and a camera in mode ``trackcom`` (:data:`CHASE_LIGHT`,
    :data:`CHASE_CAMERA`) and the keyframe :data:`LUNAR_KEY` with `qpos` (14,) and `qvel` (12,)
    (MuJoCo's free-joint convention, the module docstring), written to the last bit.

    model_file : the model file's name, relative to the scene file's folder (default
    ``<name>.xml``). note : what the file's opening comment says of the keyframe.
    A trackcom camera or light keeps the offset it has from the centre of mass at the model's
    initial pose (both bodies as built, the centerbody at the origin); the positions written
    are that centre of mass plus the chase offsets, so that the camera looks at it.
    """
    qpos = np.asarray(qpos, dtype=float).reshape(-1)
    qvel = np.asarray(qvel, dtype=float).reshape(-1)
    model = build_model(params)
    if qpos.shape != (model.nq,) or qvel.shape != (model.nv,):
        raise ValueError(f"keyframe: expected qpos ({model.nq},) and qvel ({model.nv},), got "
                         f"{qpos.shape} and {qvel.shape}")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    com0 = data.subtree_com[0].copy()
    extent = float(model.stat.extent)
    cam = np.asarray(CHASE_CAMERA_OFFSET) * extent
    # camera axes: x horizontal, y up in the image, looking along -z (toward the centre of mass)
    back = cam / np.linalg.norm(cam)
    x_axis = np.array([1.0, 0.0, 0.0])
    y_axis = np.cross(back, x_axis)
    model_file = model_file or f"{params.name}.xml"
    comment = (f"{model_file} is the model (bodies, cords, options); this scene adds a sky, the "
               f"ground (z = 0), a light and a camera that follow the vehicle, and the keyframe "
               f'"{LUNAR_KEY}": {note}')
    if "--" in comment or comment.endswith("-"):
        raise ValueError(f"an XML comment cannot hold '--' or end with '-': {comment!r}")
    return _SCENE.format(
        name=params.name, model_file=model_file, key=LUNAR_KEY,
        comment="\n       ".join(textwrap.wrap(comment, width=88, break_on_hyphens=False)),
        sky_top=_g(_SKY_TOP), sky_horizon=_g(_SKY_HORIZON), ground=GROUND,
        ground1=_g(_GROUND_RGB1), ground2=_g(_GROUND_RGB2), group=0, light=CHASE_LIGHT,
        light_pos=_g(com0 + np.asarray(CHASE_LIGHT_OFFSET) * extent), camera=CHASE_CAMERA,
        camera_pos=_g(com0 + cam), camera_xyaxes=_g(np.concatenate([x_axis, y_axis])),
        qpos=_exact(qpos), qvel=_exact(qvel))


def scene_file(name: str) -> str:
    """The scene file's name of configuration `name` (``<name>-scene.xml``)."""
    return f"{name}{SCENE_SUFFIX}.xml"


def write_builtin_mjcf(outdir: str | Path = "mjcf") -> list[Path]:
    """Write ``<outdir>/<name>.xml`` for the Table-1 built-ins (:data:`MJCF_BUILTINS`).

    design-a and design-b are skipped: their wing (span, tip mass, tip c.g.) is what the design
    mode solves for, so any saved model of them would show a wing nobody chose.
    MuJoCo's XML writer prints 6 significant digits, so a model loaded from these files matches
    the Params to ~1e-6 relative, not exactly; simulations use :func:`build_model`.
    Returns the paths written.
    """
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
