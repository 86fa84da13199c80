"""Write mjcf/: the MuJoCo model of each Table-1 configuration (``<name>.xml``, for programs) and
its scene (``<name>-scene.xml``, for MuJoCo's viewer: the model included, with sky, ground, a
camera and a light that follow the vehicle and the keyframe ``lunar`` at steady lunar rotation).

Run from the repository root: ``python mjcf/generate.py`` (a few seconds). The model files are
:func:`samara_mj.mj.model.write_builtin_mjcf`'s (``python -m samara_mj.mj.model`` writes them
alone); the scenes need the steady solver, which the model layer may not import, so they are
written here. ``tests/test_model.py`` checks that the files are current.
"""
from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np

from samara_mj.core.config import load_params
from samara_mj.core.params import Params
from samara_mj.mj import model as M
from samara_mj.mj.state import set_lunar_state
from samara_mj.sim.drop import DropOptions
from samara_mj.steady import steady_state

HERE = Path(__file__).resolve().parent
#: the steady solver of the keyframe: Newton on MuJoCo's own dynamics, so that MuJoCo's
#: accelerations at the keyframe are those of lunar rotation to the solver's tolerance
METHOD = "mujoco"
#: the keyframe's height of the centerbody c.m. above the ground plane z = 0, m: the drop's
#: release height
ALTITUDE = DropOptions().altitude


def steady_q(p: Params) -> np.ndarray:
    """The paper's 11 unknowns (SI) of the steady lunar rotation of `p` (``samara steady
    --method mujoco``'s answer); SystemExit when there is none."""
    r = steady_state(p, method=METHOD)
    if not r.converged:
        raise SystemExit(f"{p.name}: no steady lunar rotation for the keyframe: {r.message}")
    return r.q


def lunar_keyframe(p: Params, q: np.ndarray, altitude: float = ALTITUDE
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(qpos (14,), qvel (12,)) of lunar rotation with unknowns `q`, the centerbody's c.m.
    `altitude` m above the origin: the state the steady solvers and the drops set
    (:func:`samara_mj.mj.state.set_lunar_state`)."""
    model = M.build_model(p)
    data = mujoco.MjData(model)
    set_lunar_state(model, data, p, q, altitude=altitude)
    return data.qpos.copy(), data.qvel.copy()


def note(p: Params) -> str:
    """The scene file's words on its keyframe."""
    return (f"steady lunar rotation (samara steady {p.name}, method {METHOD}), the centerbody's "
            f"c.m. {ALTITUDE:g} m up (a drop's release height)")


def scene_text(name: str) -> str:
    """The scene file of built-in `name`, as :func:`write` writes it."""
    p = load_params(name)
    q = steady_q(p)
    qpos, qvel = lunar_keyframe(p, q)
    return M.scene_xml(p, qpos, qvel, note=note(p))


def write(outdir: Path = HERE) -> list[Path]:
    """Write the model and the scene of every :data:`samara_mj.mj.model.MJCF_BUILTINS` into
    `outdir`; returns the paths written."""
    paths = M.write_builtin_mjcf(outdir)
    for name in M.MJCF_BUILTINS:
        path = Path(outdir) / M.scene_file(name)
        path.write_text(scene_text(name))
        paths.append(path)
    return paths


if __name__ == "__main__":
    for _path in write(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE):
        print(_path)
