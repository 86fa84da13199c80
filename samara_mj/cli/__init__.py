"""The `samara` command line: thin wrappers over the package (docs/design.md, interfaces).

Exit codes: 0 success, 1 a solve or run did not converge (or an output could not be written, or
an internal error), 2 bad input; a run stopped by a signal exits 128 + the signal's number (130
for Ctrl-C) after keeping what it computed. Every error is one line on stderr; ``--json`` prints
one JSON object on stdout. Set SAMARA_DEBUG=1 to see the traceback of an internal error.
"""
from __future__ import annotations

import argparse
import atexit
import contextlib
import errno
import os
import signal
import sys
import threading
from typing import NoReturn, Sequence

from samara_mj import __version__
from samara_mj.core import numba_cache
from samara_mj.core.config import ConfigError
from samara_mj.core.signals import STOP_SIGNALS, Terminated, raise_terminated

from . import parsers
from .common import EXIT_BAD_INPUT, EXIT_FAILED, BadInput, Parser, cannot_write, capped


#: the signals main() turns into Terminated (SIGINT stays Python's KeyboardInterrupt)
_TERMINATING = tuple(sig for sig in STOP_SIGNALS if sig != signal.SIGINT)
#: the exit codes of a run stopped by one of them (128 + the signal's number)
_STOPPED = frozenset(128 + int(sig) for sig in STOP_SIGNALS)


#: the libraries whose versions --version prints beside samara_mj's (distribution names)
VERSIONED = ("mujoco", "rerun-sdk", "numba", "numpy", "scipy")


def versions() -> str:
    """'samara_mj 0.x, mujoco 4.2.0, rerun-sdk 0.41.0, ...' (read from the installed
    distributions' metadata: nothing is imported)."""
    from importlib import metadata

    parts = [f"samara_mj {__version__}"]
    for dist in VERSIONED:
        try:
            parts.append(f"{dist} {metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            parts.append(f"{dist} not installed")
    return ", ".join(parts)


class _Versions(argparse.Action):
    """--version, its line made only when asked for (the metadata read costs a start nothing)."""

    def __call__(self, parser, namespace, values, option_string=None):
        parser._print_message(versions() + "\n", sys.stdout)
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command (:mod:`samara_mj.cli.parsers`: no engine is imported)."""
    parser = Parser(prog="samara", description="Samara-wing decelerator: steady lunar rotation, "
                    "MuJoCo drops, design, sweeps and dispersion studies.")
    parser.add_argument("--version", action=_Versions, nargs=0,
                        help="print the versions of samara_mj and of the libraries its results "
                             "depend on, and exit")
    parser.set_defaults(compiles=True)  # whether the command runs compiled kernels
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    parsers.add_steady(sub)
    parsers.add_sim(sub)
    parsers.add_studies(sub)
    parsers.add_dispersion(sub)
    parsers.add_defaults(sub)
    parsers.add_view(sub)
    return parser


def _printable(text: str) -> str:
    """A message made safe for a terminal: control characters (from a path or a value the user
    gave) shown as escapes, never sent raw."""
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii")
                   for ch in text)


def _write_err(text: str) -> None:
    """One line on stderr (`text` ends with its newline), long values the user gave cut short
    (:func:`common.capped`); nothing when stderr is gone."""
    body, newline = (text[:-1], "\n") if text.endswith("\n") else (text, "")
    try:
        sys.stderr.write(capped(_printable(body)) + newline)
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):
        pass


def _calm() -> None:
    """After the first stop signal: further ones are ignored while the one line is written
    (main() puts every handler back when it returns)."""
    for sig in STOP_SIGNALS:
        try:
            signal.signal(sig, signal.SIG_IGN)
        except (ValueError, OSError):
            pass


def _silence_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so that the interpreter's final flush says
    nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def _quiet_stderr() -> None:
    """Started with stderr closed (``2>&-``): file descriptor 2 and sys.stderr go to /dev/null,
    so that the command runs as usual and ends with its own exit code (2 for bad input), and no
    file the command opens later takes descriptor 2 and receives what MuJoCo, numba or Rerun
    write there."""
    try:
        os.fstat(2)
        free = False
    except OSError:
        free = True
    try:
        if free:
            fd = os.open(os.devnull, os.O_WRONLY)
            if fd != 2:
                os.dup2(fd, 2)
                os.close(fd)
        sys.stderr = open(os.devnull, "w")  # noqa: SIM115 - the process's stderr from now on
    except OSError:
        pass


#: MUJOCO_GL's values that MuJoCo accepts (any case, spaces around): its backends on this
#: platform, the default ('', on, glfw), and those that switch OpenGL off
_GL_OFF = ("disable", "disabled", "off", "false", "0")
_GL_ON = ("enable", "enabled", "on", "true", "1", "glfw", "")
_GL_PLATFORM = {"linux": ("egl", "osmesa", "glx"), "win32": ("wgl",), "darwin": ("cgl",)}


def _gl_backends() -> tuple[str, ...]:
    platform = "linux" if sys.platform.startswith("linux") else sys.platform
    return ("glfw", *_GL_PLATFORM.get(platform, ()), "disable")


def check_environment(env=None) -> None:
    """The environment variables the libraries read at import, checked before any is imported
    (each would otherwise stop the command with an internal error or a warning's traceback):
    BadInput naming the variable and what it accepts. An empty NUMBA_NUM_THREADS is unset."""
    env = os.environ if env is None else env
    threads = env.get("NUMBA_NUM_THREADS")
    if threads is not None and not threads.strip():
        env.pop("NUMBA_NUM_THREADS")  # numba warns with a traceback on an empty value
    elif threads is not None:
        try:
            n = int(threads)
        except ValueError:
            n = 0
        if n < 1:
            raise BadInput(f"NUMBA_NUM_THREADS: expected an integer >= 1 (the threads numba may "
                           f"start), got {threads!r}")
    gl = env.get("MUJOCO_GL")
    if gl is not None:
        platform = "linux" if sys.platform.startswith("linux") else sys.platform
        if gl.strip().lower() not in _GL_OFF + _GL_ON + _GL_PLATFORM.get(platform, ()):
            raise BadInput(f"MUJOCO_GL: expected one of {', '.join(_gl_backends())} (or unset), "
                           f"got {gl!r}")


def _debug() -> bool:
    return os.environ.get("SAMARA_DEBUG", "").strip().lower() in ("1", "true", "yes", "on")


def main(argv: Sequence[str] | None = None, *, process: bool = False) -> int:
    """Run the command line; returns the exit code.

    process : True when main() is the program (:func:`run`), not a call from Python: a command
        that draws nothing then tells MuJoCo, unless MUJOCO_GL says otherwise, to skip its
        OpenGL context (loading GLFW is ~40 ms of a start).
    """
    if sys.stderr is None:  # started with stderr closed: nothing can be said, all else runs
        _quiet_stderr()
    if sys.stdout is None:  # started with stdout closed
        _write_err("samara: error: standard output is closed; nothing can be printed\n")
        return EXIT_FAILED
    for stream in (sys.stdout, sys.stderr):  # a non-ASCII name on an ASCII terminal
        try:
            stream.reconfigure(errors="backslashreplace")
        except (AttributeError, ValueError):
            pass
    previous = {}
    for sig in STOP_SIGNALS:
        try:
            previous[sig] = signal.getsignal(sig)
            if sig in _TERMINATING and previous[sig] is signal.SIG_DFL:  # nohup's SIGHUP stays
                signal.signal(sig, raise_terminated)                     # ignored
        except (ValueError, OSError):  # not the main thread
            previous.pop(sig, None)
    try:
        args_list = list(sys.argv[1:] if argv is None else argv)
        args = build_parser().parse_args(args_list)
        check_environment()
        if process and args.command != "view" and not getattr(args, "draws", False):
            os.environ.setdefault("MUJOCO_GL", "disable")  # (a drop with --mp4 draws)
        if args.compiles and not numba_cache.is_warm():  # before the command loads its kernels
            _write_err("samara: compiling the aerodynamic kernels once (about a minute on "
                       "two cores; later runs load them from the cache)\n")
        # what is compiling, every few seconds, while numba compiles (nothing from a warm cache)
        with (numba_cache.compile_progress(_write_err) if args.compiles
              else contextlib.nullcontext()):
            return int(parsers.run(args))
    except (ConfigError, BadInput) as err:
        _write_err(f"samara: error: {err}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as err:  # a drop says when; its recording keeps what ran
        _calm()
        detail = " ".join(str(err).split())
        _write_err(f"samara: {detail or 'interrupted'}\n")
        return 130
    except Terminated as err:  # the same for SIGTERM and SIGHUP
        _calm()
        detail = f" {err.detail}" if err.detail else ""
        _write_err(f"samara: stopped by {err.name}{detail}\n")
        return 128 + err.signum
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_FAILED
    except OSError as err:
        if err.errno == errno.EPIPE:
            _silence_stdout()
            return EXIT_FAILED
        _write_err(f"samara: {cannot_write(err)}\n")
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
                if handler is not None:
                    signal.signal(sig, handler)
            except (ValueError, OSError, TypeError):
                pass


def run() -> NoReturn:
    """The ``samara`` program: :func:`main`, then an exit without the interpreter's teardown.

    Freeing every module and object at exit (numba's compiled libraries among them) takes ~0.1 s
    of a ~1 s command. Once main() has returned, the exit handlers have run and both streams are
    flushed, nothing is left to keep, so the process ends there; while another thread that the
    interpreter waits for (not a daemon) still runs it exits the usual way, which waits for it.
    (A daemon thread would be left either way.)
    """
    try:
        code = main(process=True)
    except SystemExit as stop:  # argparse: --help, --version, a usage error (already printed)
        code = stop.code
    if code is None:
        code = 0
    elif not isinstance(code, int):
        _write_err(f"{code}\n")
        code = EXIT_FAILED
    if code in _STOPPED:  # a signal stopped the run: one that follows it (an impatient
        _calm()           # supervisor) must not cut the exit handlers (rerun's) short
    main_thread = threading.main_thread()
    if any(t is not main_thread and not t.daemon and t.is_alive() for t in threading.enumerate()):
        sys.exit(code)
    atexit._run_exitfuncs()  # what the interpreter's exit would run first (logging, rerun)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):  # a closed pipe: nothing more to say
            code = code or EXIT_FAILED
    os._exit(code)


__all__ = ["Terminated", "build_parser", "check_environment", "main", "run"]
