"""What every command shares: the bad-input error, argument types that name their flag, the
common flags, output of text or one JSON object, and the checks of output paths."""
from __future__ import annotations

import argparse
import json
import math
import os
import stat
import re
import sys
from typing import Any

from samara_mj.core.config import BUILTIN_NAMES, builtin_files
from samara_mj.core.files import OutputRefused, check_output

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(Exception):
    """Bad input found outside the configuration (a flag's value): exit 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints usage on two)
        raise BadInput(" ".join(message.split()))

    def _print_message(self, message, file=None):  # --help, --version: a failed write is an error
        if message:
            if file is None or file is sys.stdout:
                write_stdout(message)
            else:
                file.write(message)


def shown(text: str, limit: int = 40) -> str:
    """Text the user gave, for a message: as typed, or its start and its length when long."""
    text = str(text)
    return text if len(text) <= limit else f"{text[:limit // 2]}... ({len(text)} characters)"


#: the most characters of one word (a run without spaces: a value, a name or a path the user
#: gave) that an error line echoes; a path of a deep folder is still shown whole
ECHO_LIMIT = 120
#: the most characters of a whole error line (a value of many words)
LINE_LIMIT = 2000


def capped(message: str, limit: int = ECHO_LIMIT, line: int = LINE_LIMIT) -> str:
    """An error line with every word longer than `limit` characters cut to its start and its
    end around '...', its length beside it (``'xxxxx...xxx' (65536 characters)``), and the whole
    within `line` characters (its start and end kept). Every error of the command line passes
    here, whichever module made it: a 65 KB flag's value is never echoed in full."""
    head = (limit - 3) * 2 // 3
    tail = limit - 3 - head

    def cut(m: re.Match) -> str:
        word = m.group(0)
        return f"{word[:head]}...{word[-tail:]} ({len(word)} characters)"
    out = re.sub(r"\S{%d,}" % (limit + 1), cut, message)
    if len(out) > line:
        keep = line - 5
        out = f"{out[:keep * 2 // 3]} ... {out[-(keep - keep * 2 // 3):]}"
    return out


def too_large(text: str, v: float) -> bool:
    """Whether float(text) overflowed: a finite number written with too many digits (400), not
    'inf' itself."""
    return math.isinf(v) and "inf" not in text.lower()


def number(*, strict: bool, limit: float = 1e12):
    """argparse type: a finite number > 0 (strict) or >= 0, at most `limit`; argparse names the
    flag."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {shown(text)!r}") from None
        if too_large(text, v) and v > 0:
            raise argparse.ArgumentTypeError(f"must be at most {limit:g}, got {shown(text)}")
        if not (math.isfinite(v) and (v > 0 if strict else v >= 0)):
            raise argparse.ArgumentTypeError(
                f"must be a finite number {'> 0' if strict else '>= 0'}, got {shown(text)}")
        if v > limit:
            raise argparse.ArgumentTypeError(f"must be at most {limit:g}, got {shown(text)}")
        return v
    return parse


def flag_number(flag: str):
    """argparse type: a finite number, any sign; errors name `flag` (BadInput)."""
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise BadInput(f"{flag}: expected a number, got {shown(text)!r}") from None
        if too_large(text, v):
            raise BadInput(f"{flag}: must be within [-1e308, 1e308], got {shown(text)}")
        if not math.isfinite(v):
            raise BadInput(f"{flag}: must be finite, got {shown(text)!r}")
        return v
    return conv


def angle(text: str) -> float:
    """argparse type: a finite angle in degrees within [-90, 90]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {shown(text)!r}") from None
    if not -90.0 <= v <= 90.0:
        raise argparse.ArgumentTypeError(f"must be a finite angle within [-90, 90] deg, got "
                                         f"{shown(text)}")
    return v


def whole(low: int, limit: int):
    """argparse type: an integer from `low` to `limit`."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got "
                                             f"{shown(text)!r}") from None
        if not low <= v <= limit:
            raise argparse.ArgumentTypeError(f"expected an integer from {low} to {limit}, got "
                                             f"{shown(text)}")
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
    """The files the command reads, which no output may replace: its configuration when it is a
    file, and the built-in configurations' files (a built-in name reads one of them)."""
    cfg = getattr(args, "config", None)
    given = [cfg] if cfg and cfg not in BUILTIN_NAMES and os.path.exists(cfg) else []
    return given + builtin_files()


def output_path(args, path, flag: str):
    """The checked output path (a link's target); BadInput on a refusal (a directory, or a path
    ending in a separator, which names one; '-', which is no file name here; a device that is
    not a character device; one of the inputs)."""
    text = os.fspath(path)
    if text == "-":
        raise BadInput(f"{flag}: '-' would be a file named '-'; give /dev/stdout to write to "
                       "standard output")
    if text.endswith(os.sep) or (os.altsep and text.endswith(os.altsep)):
        raise BadInput(f"{flag}: {text} names a folder (it ends in {text[-1]!r}); give the "
                       "file's name")
    if _is_standard_output(text) and (getattr(args, "json", False) or _stdout_is_file()):
        # the command prints its answer there too: with --json the JSON would be spoilt, and
        # into a file the output's rename would replace what stdout wrote (the answer lost)
        raise BadInput(f"{flag}: {text} is standard output, where the command prints its answer"
                       f"{' (--json)' if getattr(args, 'json', False) else ''}; give a file")
    try:
        return check_output(path, inputs=inputs(args), flag=flag)
    except OutputRefused as err:
        raise BadInput(str(err)) from None


def _is_standard_output(text: str) -> bool:
    """Whether the path is this process's standard output (/dev/stdout, /dev/fd/1, or the very
    file stdout is redirected to)."""
    try:
        out, st = os.fstat(1), os.stat(text)
    except (OSError, ValueError):
        return False
    return (out.st_dev, out.st_ino) == (st.st_dev, st.st_ino)


def _stdout_is_file() -> bool:
    try:
        return stat.S_ISREG(os.fstat(1).st_mode)
    except (OSError, ValueError):
        return False


def emit(args, payload: dict, text: str) -> None:
    """One JSON object (with --json) or the text, on stdout."""
    if getattr(args, "json", False):
        out = json.dumps(payload, indent=2, allow_nan=False, default=_json_default) + "\n"
    else:
        out = text + "\n"
    write_stdout(out)


def write_stdout(text: str) -> None:
    """Write and flush stdout; a failure (a full disk, a closed stream) is an OSError naming
    standard output (a broken pipe stays a BrokenPipeError: the command line is then silent)."""
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except (OSError, ValueError, AttributeError) as err:
        code = getattr(err, "errno", None)
        raise OSError(code, getattr(err, "strerror", None) or str(err) or "the stream is closed",
                      "standard output") from None


def cannot_write(err: OSError) -> str:
    """The line for an output that could not be written: 'cannot write PATH: why'."""
    where = f" {err.filename}" if getattr(err, "filename", None) else ""
    why = err.strerror or " ".join(str(err).split()) or type(err).__name__
    return f"cannot write{where}: {why}"


def _json_default(o: Any):
    if hasattr(o, "value") and isinstance(getattr(o, "value"), str):  # Status
        return o.value
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(f"cannot write {type(o).__name__} as JSON")


__all__ = ["BadInput", "ECHO_LIMIT", "EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_OK", "LINE_LIMIT",
           "Parser", "add_config", "add_json", "angle", "cannot_write", "capped", "emit",
           "flag_number", "inputs", "number", "output_path", "positive_int", "shown", "too_large",
           "write_stdout"]
