"""How a study takes its options: one frozen, keyword-only dataclass per study (a sweep's, a
design's), passed whole as ``options=`` or field by field as keywords, as the studies took them
before they had one (``sweep(..., workers=1, stability="none")``)."""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping, TypeVar

T = TypeVar("T")


def options_of(cls: type[T], options: T | None, given: Mapping[str, Any]) -> T:
    """`options` (cls() where None) with the keyword arguments `given` in place of its fields.

    Raises TypeError naming a keyword that is not a field of `cls`, or an `options` that is not
    a `cls`."""
    if options is None:
        options = cls()
    elif not isinstance(options, cls):
        raise TypeError(f"options: expected a {cls.__name__}, got {type(options).__name__}")
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(given) - fields)
    if unknown:
        raise TypeError(f"unexpected keyword argument(s) {', '.join(map(repr, unknown))} (not "
                        f"an option of {cls.__name__}: {', '.join(sorted(fields))})")
    return dataclasses.replace(options, **given) if given else options


__all__ = ["options_of"]
