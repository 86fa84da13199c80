"""The `samara` command line: thin wrappers over the package (docs/design.md, interfaces).

Exit codes: 0 success, 1 a solve or run did not converge (or an output could not be written, or
an internal error), 2 bad input; a run stopped by a signal exits 128 + the signal's number (130
for Ctrl-C) after keeping what it computed. Every error is one line on stderr; ``--json`` prints
one JSON object on stdout. Set SAMARA_DEBUG=1 to see the traceback of an internal error.
"""
from __future__ import annotations

import argparse
import errno
import os
import signal
import sys
from typing import Sequence

from samara_mj import __version__
from samara_mj.core import numba_cache
from samara_mj.core.config import ConfigError

from .common import EXIT_BAD_INPUT, EXIT_FAILED, BadInput, Parser


class Terminated(BaseException):
    """A run stopped by SIGTERM or SIGHUP (handled like Ctrl-C: what ran is kept)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _on_signal(signum, frame):  # noqa: ARG001
    raise Terminated(signum)


def build_parser() -> argparse.ArgumentParser:
    # The command modules import MuJoCo, numba and the kernels: importing them here, not at the
    # top, lets --version and a first run's compile note come before that (~1 s, and the first
    # compile after an install ~15 s).
    from . import defaults, dispersion, sim, steady, studies, view

    parser = Parser(prog="samara", description="Samara-wing decelerator: steady lunar rotation, "
                    "MuJoCo drops, design, sweeps and dispersion studies.")
    parser.add_argument("--version", action="version", version=f"samara_mj {__version__}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    steady.add_parser(sub)
    sim.add_parsers(sub)
    studies.add_parsers(sub)
    dispersion.add_parser(sub)
    defaults.add_parser(sub)
    view.add_parser(sub)
    return parser


def _write_err(text: str) -> None:
    try:
        sys.stderr.write(text)
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):
        pass


def _silence_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so that the interpreter's final flush says
    nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def _debug() -> bool:
    return os.environ.get("SAMARA_DEBUG", "").strip().lower() in ("1", "true", "yes", "on")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    if sys.stdout is None or sys.stderr is None:
        return EXIT_FAILED
    for stream in (sys.stdout, sys.stderr):  # a non-ASCII name on an ASCII terminal
        try:
            stream.reconfigure(errors="backslashreplace")
        except (AttributeError, ValueError):
            pass
    previous = {}
    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is not None:
            try:
                previous[sig] = signal.signal(sig, _on_signal)
            except (ValueError, OSError):  # not the main thread
                pass
    try:
        args_list = list(sys.argv[1:] if argv is None else argv)
        if not numba_cache.is_warm() and not {"-h", "--help", "--version"} & set(args_list):
            _write_err("samara: compiling the aerodynamic kernels once (about 15 s; later runs "
                       "load them from the cache)\n")
        args = build_parser().parse_args(args_list)
        return int(args.func(args))
    except (ConfigError, BadInput) as err:
        _write_err(f"samara: error: {err}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as err:  # a drop says when; its recording keeps what ran
        detail = " ".join(str(err).split())
        _write_err(f"samara: {detail or 'interrupted'}\n")
        return 130
    except Terminated as err:
        _write_err(f"samara: stopped by {err} (what ran was kept)\n")
        return 128 + err.signum
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_FAILED
    except OSError as err:
        if err.errno == errno.EPIPE:
            _silence_stdout()
            return EXIT_FAILED
        where = f" {err.filename}" if getattr(err, "filename", None) else ""
        _write_err(f"samara: cannot write{where}: {err.strerror or err}\n")
        _silence_stdout()  # stdout itself may be what failed: no second complaint at exit
        return EXIT_FAILED
    except RecursionError:
        _write_err("samara: error: the input is nested too deeply\n")
        return EXIT_BAD_INPUT
    except Exception as err:  # one line, never a traceback, unless asked for
        if _debug():
            raise
        msg = " ".join(str(err).split())
        _write_err(f"samara: internal error ({type(err).__name__}): {msg} "
                   "(set SAMARA_DEBUG=1 for the traceback)\n")
        return EXIT_FAILED
    finally:
        for sig, handler in previous.items():
            try:
                signal.signal(sig, handler)
            except (ValueError, OSError, TypeError):
                pass


__all__ = ["Terminated", "build_parser", "main"]
