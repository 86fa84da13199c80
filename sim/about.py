"""What a drop's outputs say about it: configuration, overrides, command, versions, steady state.

:class:`RecordingAbout` is written into a recording as its properties
(:mod:`samara_mj.sim.recording_about`), and so is a :class:`SteadyReference`, the steady lunar
rotation of the same configuration, which is also drawn as a reference line on the recording's
sink, spin and cone plots and on the ``--png`` figure. :func:`overrides_digest` names a recording
of a configuration with ``--set`` overrides apart from the nominal one. Nothing here loads rerun
or matplotlib.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Sequence

from samara_mj.core import units

#: the drop's series that the steady state is a reference for, in their units (ft/s, Hz, deg)
STEADY_KEYS = ("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg")
#: the property fields that are lists of texts (every other one is a single text or number)
LIST_FIELDS = frozenset({"overrides"})


def overrides_digest(overrides: Sequence[str]) -> str:
    """A short digest (6 hex digits) of the ``--set`` texts in their order; "" for none."""
    texts = [str(o).strip() for o in overrides]
    if not texts:
        return ""
    return hashlib.sha256("\n".join(texts).encode("utf-8")).hexdigest()[:6]


@dataclass(frozen=True)
class SteadyReference:
    """The steady state of the recorded configuration, in the plots' units: values, series key
    (:data:`STEADY_KEYS`) -> value (ft/s, Hz, deg); method, the solver that gave it; note, why
    there is none (values empty) when the solve did not converge."""

    values: tuple[tuple[str, float], ...] = ()
    method: str = ""
    note: str = ""

    @classmethod
    def of(cls, result) -> SteadyReference:
        """From a steady solve's result (``samara_mj.steady.SteadyResult``: converged, message,
        method, sink_rate m/s, spin_rate rad/s, cone_angle rad)."""
        method = str(getattr(result, "method", ""))
        if not result.converged:
            return cls(method=method, note=f"no steady reference: the steady state ({method}) "
                                           f"did not converge: {result.message}")
        vals = (units.m_s_to_ft_s(float(result.sink_rate)),
                units.rad_s_to_hz(float(result.spin_rate)), math.degrees(float(result.cone_angle)))
        if not all(math.isfinite(v) for v in vals):
            return cls(method=method, note=f"no steady reference: the steady state ({method}) "
                                           f"is not finite")
        return cls(values=tuple(zip(STEADY_KEYS, (float(v) for v in vals))), method=method)

    @property
    def converged(self) -> bool:
        return bool(self.values)

    def properties(self) -> dict[str, dict]:
        """The recording property ``steady``: the method and the values, or the note."""
        if self.converged:
            return {"steady": {"method": self.method, **dict(self.values)}}
        return {"steady": {"method": self.method, "note": self.note}}

    def value(self, key: str) -> float | None:
        """The steady value of a drop series key (ft/s, Hz, deg), or None."""
        return dict(self.values).get(key)


@dataclass(frozen=True)
class RecordingAbout:
    """What a recording says about its drop: config_toml, the resolved configuration as TOML
    text (defaults filled in; ``samara drop FILE.toml`` runs it again); overrides, the ``--set``
    texts; command_line, the command that ran; versions, samara_mj's and its libraries' (the line
    of ``samara --version``)."""

    config_toml: str = ""
    overrides: tuple[str, ...] = ()
    command_line: str = ""
    versions: str = ""

    def properties(self) -> dict[str, dict]:
        """The recording property ``samara``: field -> text or list of texts."""
        return {"samara": {"config_toml": self.config_toml, "overrides": list(self.overrides),
                           "overrides_digest": overrides_digest(self.overrides),
                           "command_line": self.command_line, "versions": self.versions}}
