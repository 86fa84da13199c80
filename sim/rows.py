"""The state buffer's row copy (:class:`samara_mj.sim.series.StateBuffer`), compiled: a module
of its own, so that importing the series module (the command line's parsers do, for the channel
names) loads no numba."""
from __future__ import annotations

import numba

from samara_mj.core.layout import O_SIZE


@numba.njit(numba.boolean(numba.float64[:, ::1], numba.int64, numba.float64, numba.float64[:],
                         numba.float64[:], numba.int64, numba.float64[:], numba.float64[:]),
            cache=True, nogil=True)
def copy_row(rows, i, t, motion, userdata, k0, qpos, lengths):
    """Row i of `rows` (capacity, 4 + O_SIZE + len(qpos) + len(lengths)): t, motion (3,),
    userdata[k0:k0 + O_SIZE], qpos (nq,; empty when not kept), lengths (ntendon,); False, and
    nothing written, when a size does not fit the row (the caller then says which). One
    compiled call for what would be five numpy copies (a drop takes ~10,000 samples)."""
    if (i < 0 or i >= rows.shape[0] or motion.shape[0] != 3 or k0 < 0
            or userdata.shape[0] < k0 + O_SIZE
            or 4 + O_SIZE + qpos.shape[0] + lengths.shape[0] != rows.shape[1]):
        return False
    r = rows[i]
    r[0] = t
    j = 1
    for a in range(3):
        r[j] = motion[a]
        j += 1
    for a in range(k0, k0 + O_SIZE):
        r[j] = userdata[a]
        j += 1
    for a in range(qpos.shape[0]):
        r[j] = qpos[a]
        j += 1
    for a in range(lengths.shape[0]):
        r[j] = lengths[a]
        j += 1
    return True


__all__ = ["copy_row"]
