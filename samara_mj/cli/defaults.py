"""``samara defaults``: every configuration key with its default, unit and reason."""
from __future__ import annotations

from samara_mj.core.config import format_defaults

from .common import EXIT_OK, emit


def cmd_defaults(args) -> int:
    table = format_defaults()
    rows = []
    for line in table.splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4:
            key, default, unit, reason = cells
            rows.append({"key": key.strip("`"), "default": default.strip("`"), "unit": unit,
                         "reason": reason})
    emit(args, {"keys": rows}, table)
    return EXIT_OK


__all__ = ["cmd_defaults"]
