"""The `samara` command line: thin wrappers over the package (DESIGN section 4).

Exit codes: 0 success, 1 a solve or run did not converge (or an internal error), 2 bad input.
Every error is one line on stderr; `--json` prints one JSON object on stdout.
Set SAMARA_DEBUG=1 to see the traceback of an internal error.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Callable, Sequence

from .config import BUILTIN_NAMES, ConfigError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(Exception):
    """Bad input found outside the configuration (a flag's value): exit 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints usage on two)
        raise BadInput(message)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help=f"a built-in name ({', '.join(BUILTIN_NAMES)}) or a TOML file")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a configuration key, e.g. --set wing.span_in=10.77 (repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def _emit(args, payload: dict, text: str) -> None:
    if args.json:
        sys.stdout.write(json.dumps(payload, indent=2, allow_nan=False) + "\n")
    else:
        sys.stdout.write(text + "\n")


def cmd_steady(args) -> int:
    from .config import load_params
    from .report import steady_dict, steady_table
    from .steady import steady_state

    params = load_params(args.config, args.overrides)
    result = steady_state(params, method=args.method)
    d = steady_dict(result)
    _emit(args, d, steady_table(d))
    return EXIT_OK if result.converged else EXIT_FAILED


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="samara", description="Samara-wing decelerator: steady lunar rotation, "
                     "MuJoCo drops, design.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    st = sub.add_parser("steady", help="steady lunar rotation (sink, spin, cone)")
    _common(st)
    st.add_argument("--method", choices=("paper", "mujoco"), default="paper",
                    help="the paper's iteration on our equations, or Newton on MuJoCo's dynamics")
    st.set_defaults(func=cmd_steady)
    for extra in _EXTRA_COMMANDS:
        extra(sub)
    return parser


#: further commands register themselves here: callables taking the subparsers object
_EXTRA_COMMANDS: list[Callable] = []


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except (ConfigError, BadInput) as err:
        sys.stderr.write(f"samara: error: {err}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("samara: interrupted\n")
        return 130
    except Exception as err:  # one line, never a traceback, unless asked for
        if os.environ.get("SAMARA_DEBUG"):
            raise
        msg = " ".join(str(err).split())
        sys.stderr.write(f"samara: internal error ({type(err).__name__}): {msg} "
                         "(set SAMARA_DEBUG=1 for the traceback)\n")
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
