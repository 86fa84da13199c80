"""What every command shares: the bad-input error, argument types that name their flag, the
common flags, output of text or one JSON object, and the checks of output paths."""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import Any

from samara_mj.core.config import BUILTIN_NAMES
from samara_mj.core.files import OutputRefused, check_output

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(Exception):
    """Bad input found outside the configuration (a flag's value): exit 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints usage on two)
        raise BadInput(" ".join(message.split()))


def number(*, strict: bool, limit: float = 1e12):
    """argparse type: a finite number > 0 (strict) or >= 0, at most `limit`; argparse names the
    flag."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not (math.isfinite(v) and (v > 0 if strict else v >= 0)):
            raise argparse.ArgumentTypeError(
                f"must be a finite number {'> 0' if strict else '>= 0'}, got {text}")
        if v > limit:
            raise argparse.ArgumentTypeError(f"must be at most {limit:g}, got {text}")
        return v
    return parse


def angle(text: str) -> float:
    """argparse type: a finite angle in degrees within [-90, 90]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not -90.0 <= v <= 90.0:
        raise argparse.ArgumentTypeError(f"must be a finite angle within [-90, 90] deg, got {text}")
    return v


def whole(low: int, limit: int):
    """argparse type: an integer from `low` to `limit`."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}") from None
        if not low <= v <= limit:
            raise argparse.ArgumentTypeError(f"expected an integer from {low} to {limit}, got "
                                             f"{text}")
        return v
    return parse


def positive_int(limit: int = 10_000):
    """argparse type: an integer from 1 to `limit`."""
    return whole(1, limit)


def add_config(p: argparse.ArgumentParser) -> None:
    """The configuration argument, --set and --json."""
    p.add_argument("config", help=f"a built-in name ({', '.join(BUILTIN_NAMES)}) or a TOML file")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a configuration key, e.g. --set wing.span_in=10.77 (repeatable)")
    add_json(p)


def add_json(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def inputs(args) -> list[str]:
    """The files the command reads (its configuration, when it is a file): never outputs."""
    cfg = getattr(args, "config", None)
    return [cfg] if cfg and cfg not in BUILTIN_NAMES and os.path.exists(cfg) else []


def output_path(args, path, flag: str):
    """The checked output path (a link's target); BadInput on a refusal (a directory, a device
    that is not a character device, one of the inputs)."""
    try:
        return check_output(path, inputs=inputs(args), flag=flag)
    except OutputRefused as err:
        raise BadInput(str(err)) from None


def emit(args, payload: dict, text: str) -> None:
    """One JSON object (with --json) or the text, on stdout."""
    if getattr(args, "json", False):
        out = json.dumps(payload, indent=2, allow_nan=False, default=_json_default) + "\n"
    else:
        out = text + "\n"
    sys.stdout.write(out)
    sys.stdout.flush()


def _json_default(o: Any):
    if hasattr(o, "value") and isinstance(getattr(o, "value"), str):  # Status
        return o.value
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(f"cannot write {type(o).__name__} as JSON")


__all__ = ["BadInput", "EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_OK", "Parser", "add_config",
           "add_json", "angle", "emit", "inputs", "number", "output_path", "positive_int"]
