"""``samara defaults``: every configuration key with its default, unit and reason."""
from __future__ import annotations

from samara_mj.core.config import format_defaults

from .common import EXIT_OK, add_json, emit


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


def add_parser(sub) -> None:
    p = sub.add_parser("defaults", help="every configuration key: its default, unit and reason",
                       description="Every configuration key, with its default (or how it is "
                       "derived), its unit and the reason for it, as a markdown table.")
    add_json(p)
    p.set_defaults(func=cmd_defaults)


__all__ = ["add_parser", "cmd_defaults"]
