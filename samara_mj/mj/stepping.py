"""Stepping MuJoCo with the aerodynamics on: what drops, stability shooting and batches share.

MuJoCo reports a state gone bad (NaN, Inf or huge values) by a warning and resets the data,
time included; :func:`collect_warnings` turns its warnings into lines in a list instead of text on
stderr and in ``MUJOCO_LOG.TXT``, and :func:`bad_state` says whether the last steps went wrong and
when.
"""
from __future__ import annotations

import contextlib
import re

import mujoco
import numpy as np

#: MuJoCo's warnings of a state gone bad; on each it resets the data (time back to 0)
BAD_STATE = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
             mujoco.mjtWarning.mjWARN_BADQACC)
_TIME = re.compile(r"Time = (-?[0-9]+(?:\.[0-9]+)?)")


@contextlib.contextmanager
def collect_warnings(sink: list):
    """Collect MuJoCo's warnings, one line each, in `sink` for the duration of a block."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: sink.append(" ".join(str(msg).split())))
    try:
        yield sink
    finally:
        mujoco.set_mju_user_warning(previous)


def bad_state(data: mujoco.MjData) -> bool:
    """Whether the state is not finite or MuJoCo has flagged a bad state since the data was made."""
    if any(data.warning[w].number > 0 for w in BAD_STATE):
        return True
    return not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all())


def blow_up(warnings: list[str], fallback_time: float) -> tuple[float, str]:
    """(time s, what) of the last bad-state warning in `warnings` (MuJoCo's own words), or the
    fallback time and "non-finite state" when MuJoCo said nothing."""
    found = [w for w in warnings if "Time =" in w]
    when = _TIME.search(found[-1]) if found else None
    t = float(when.group(1)) if when else fallback_time
    what = (f"MuJoCo: {found[-1].partition(' Time =')[0].rstrip('.')}" if found
            else "non-finite state")
    return t, what


__all__ = ["BAD_STATE", "bad_state", "blow_up", "collect_warnings"]
