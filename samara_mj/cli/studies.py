"""``samara sweep``, ``samara design`` and ``samara figures``.

Exit codes as the rest of the command line: 0 success, 1 not converged (a design that misses its
targets, a sweep in which no point converged) or a worker lost, 2 bad input (one line naming the
flag or key). A study that ends early (Ctrl-C, a stop signal, a lost worker) writes the work
that finished under names of its own (``STEM-partial.csv``, ...), never over a whole study's
files, and its one line says where.
"""
from __future__ import annotations

import dataclasses
import math
import re
import sys
from pathlib import Path

from samara_mj.core.config import ConfigError
from samara_mj.core.files import OutputRefused, check_folder, check_room
from samara_mj.studies.design import DesignOptions, design, design_by_matrix
from samara_mj.studies.design.variables import KEYS
from samara_mj.studies.figures import figures
from samara_mj.studies.report import design_dict, design_table
from samara_mj.studies.stops import PARTIAL, STOPS, keep_partial
from samara_mj.studies.sweep import SweepOptions, results_table, sweep, to_dict, write_all
from samara_mj.studies.parallel import WorkerLost, close_client, dask_client

from .common import EXIT_FAILED, EXIT_OK, BadInput, capped, emit, inputs, shown, too_large

_EXAMPLE = "e.g. --vary wing.span_in=5:10:11"
#: the most points a sweep from the command line may have, all --vary together (planning alone
#: takes about 2 s per 100,000 points, and the solves at least 10 ms each)
MAX_SWEEP_POINTS = 100_000
#: a file-name stem: letters, digits, dot, dash, underscore (no folders, no leading dot)
_STEM = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9._-]{0,120}$")
#: bytes an output folder must have free before a study starts (its files are a few hundred KiB)
MIN_ROOM = 1 << 20


def parse_vary(text: str) -> tuple[str, float, float, int]:
    """``KEY=START:STOP:N`` -> (key, start, stop, n); BadInput on a malformed item."""
    key, eq, spec = text.partition("=")
    parts = spec.split(":")
    item = shown(text, 60)
    if not eq or not key.strip() or len(parts) != 3:
        raise BadInput(f"--vary {item!r}: expected KEY=START:STOP:N, {_EXAMPLE}")
    try:
        start, stop = float(parts[0]), float(parts[1])
    except ValueError:
        raise BadInput(f"--vary {item!r}: START and STOP must be numbers, {_EXAMPLE}") from None
    try:
        n = int(parts[2])
    except ValueError:
        raise BadInput(f"--vary {item!r}: N must be an integer, {_EXAMPLE}") from None
    if too_large(parts[0], start) or too_large(parts[1], stop):
        raise BadInput(f"--vary {item!r}: START and STOP must be within [-1e308, 1e308]")
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise BadInput(f"--vary {item!r}: START and STOP must be finite")
    if not 1 <= n <= MAX_SWEEP_POINTS:
        raise BadInput(f"--vary {item!r}: N must be from 1 to {MAX_SWEEP_POINTS}")
    return key.strip(), start, stop, n


def stem_of(text: str, flag: str) -> str:
    """A safe file-name stem (BadInput for a path, a folder or odd characters)."""
    if not _STEM.match(text) or text in (".", ".."):
        raise BadInput(f"{flag}: {text!r} is not a plain file name (letters, digits, '.', '-', "
                       "'_'; no folders)")
    return text


def safe_stem(name: str) -> str:
    """A configuration name made a safe file-name stem (a config must not choose where a run
    writes)."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "sweep"
    return s[:120]


def out_dir(text: str, flag: str = "--out") -> Path:
    """An output folder that is one or can be made one, writable: checked before the work (a
    file, a read-only folder, a relative path in a deleted working directory are bad input)."""
    if not text:
        raise BadInput(f"{flag}: the path is empty")
    if "\0" in text:
        raise BadInput(f"{flag}: the path holds a NUL character")
    try:
        check_folder(text, flag)
    except OutputRefused as err:
        raise BadInput(str(err)) from None
    check_room(text, MIN_ROOM)  # a full disk: one line (exit 1) before the work, not after it
    return Path(text)


def _check_dask(args) -> None:
    if getattr(args, "dask", None) is None:
        return
    try:
        client, _ = dask_client(args.dask)
    except ValueError as err:
        raise BadInput(str(err)) from None
    args.dask = client  # reuse the checked connection


def _close_dask(args) -> None:
    if getattr(args, "dask", None) is not None and not isinstance(args.dask, str):
        close_client(args.dask)


def lost(err: WorkerLost) -> int:
    """The one line of a study whose worker was lost (after what finished is written): exit 1."""
    text = " ".join(str(err).split())
    try:
        sys.stderr.write(f"samara: {capped(text)}\n")
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):  # stderr gone: the exit code still says it
        pass
    return EXIT_FAILED


def cmd_sweep(args) -> int:
    vary = [parse_vary(v) for v in args.vary]
    n_points = math.prod(n for _, _, _, n in vary)
    if n_points > MAX_SWEEP_POINTS:
        raise BadInput(f"--vary: the grid has {n_points} points; at most {MAX_SWEEP_POINTS} "
                       "(fewer values per key, or several sweeps)")
    out = out_dir(args.out)
    stem = stem_of(args.stem, "--stem") if args.stem else None
    _check_dask(args)
    try:
        result = sweep(args.config, args.overrides, vary,
                       options=SweepOptions(method=args.method, workers=args.workers,
                                            dask_address=args.dask, start_value=args.start_from,
                                            stability=args.stability))
    except ConfigError:
        raise
    except ValueError as err:
        raise BadInput(str(err)) from None
    except STOPS as err:  # what finished is written under its own name
        part = err.partial[0]
        name = (stem or safe_stem(part.name)) + PARTIAL
        keep_partial(err, part.n_points, "point", lambda: ", ".join(
            str(v) for v in write_all(part, out, name, inputs=inputs(args)).values()))
        if isinstance(err, WorkerLost):
            return lost(err)
        raise
    finally:
        _close_dask(args)
    stem = stem or safe_stem(result.name)
    try:
        files = write_all(result, out, stem, inputs=inputs(args))
    except OutputRefused as err:
        raise BadInput(str(err)) from None
    payload = {"converged": result.n_failed < result.n_points, "n_points": result.n_points,
               "n_failed": result.n_failed, "files": {k: str(v) for k, v in files.items()},
               **to_dict(result)}
    lines = [result.title, *results_table(result),
             f"  {result.n_points} points, {result.n_points - result.n_failed} "
             f"converged, {result.n_failed} not ({result.backend}, {result.workers} worker(s), "
             f"{result.wall_s:.2f} s; stability: {result.stability})"]
    jumps = [pt for pt in result.points if pt.jump]
    if jumps:
        lines.append(f"  {len(jumps)} jump(s) to another branch (not joined in the plot)")
    failed = [pt for pt in result.points if not pt.result.converged]
    for pt in failed[:10]:
        where = ", ".join(f"{k}={result.value(pt.index, k):g}" for k in result.keys)
        lines.append(f"  not converged at {where}: {pt.result.status.value}")
    if len(failed) > 10:
        lines.append(f"  ... and {len(failed) - 10} more (see the CSV)")
    lines.append("  wrote " + ", ".join(str(v) for v in files.values()))
    emit(args, payload, "\n".join(lines))
    return EXIT_OK if result.n_failed < result.n_points else EXIT_FAILED


def _pairs(items, flag: str, *, ranged: bool) -> dict:
    """--fix KEY=VALUE / --bound KEY=LO:HI items as a dict (the wing. prefix optional)."""
    out = {}
    for item in items or ():
        key, eq, value = item.partition("=")
        key = key.strip()
        if key and "." not in key:
            key = f"wing.{key}"
        if not eq or key not in KEYS:
            raise BadInput(f"{flag} {shown(item, 60)!r}: expected KEY={'LO:HI' if ranged else 'VALUE'}"
                           f" with KEY one of {', '.join(KEYS)}")
        texts = value.partition(":")[::2] if ranged else (value,)
        try:
            numbers = tuple(float(t) for t in texts)
        except ValueError:
            raise BadInput(f"{flag} {shown(item, 60)!r}: expected numbers") from None
        if any(too_large(t, v) for t, v in zip(texts, numbers)):
            raise BadInput(f"{flag} {key}: {shown(value)} is far outside the range of the wing "
                           "variable")
        out[key] = numbers if ranged else numbers[0]
    return out


def cmd_design(args) -> int:
    fixed = _pairs(args.fix, "--fix", ranged=False)
    bounds = _pairs(args.bound, "--bound", ranged=True)
    targets = dict(sink_ft_s=args.sink, spin_hz=args.spin, cone_deg=args.cone)
    # --workers is the matrices' (the Newton's coarse matrix runs in this process)
    newton = DesignOptions(method=args.method, bounds=bounds, fixed=fixed)
    matrix = dataclasses.replace(newton, workers=args.workers)
    try:
        if args.approach == "matrix":
            result = design_by_matrix(args.config, args.overrides, options=matrix, **targets)
            check = None
        else:
            result = design(args.config, args.overrides, options=newton, **targets)
            check = (design_by_matrix(args.config, args.overrides, options=matrix, **targets)
                     if args.approach == "both" else None)
    except ConfigError:
        raise
    except ValueError as err:
        raise BadInput(str(err)) from None
    except WorkerLost as err:  # a design's matrix is not a result of its own: nothing to keep
        return lost(err)
    payload = design_dict(result)
    text = design_table(payload)
    ok = result.converged
    if check is not None:
        agreement = _agreement(result, check)
        payload["matrix"] = design_dict(check)
        payload["agreement_max_rel_diff"] = agreement
        text += "\n" + design_table(payload["matrix"]) + (
            f"\n  direct vs matrix: largest relative difference of the wing {agreement:.2%}"
            if agreement is not None else "")
        ok = ok and check.converged
    emit(args, payload, text)
    return EXIT_OK if ok else EXIT_FAILED


def _agreement(a, b) -> float | None:
    """The largest relative difference of the two designs' wing values (config units)."""
    if not (a.converged and b.converged):
        return None
    wa, wb = a.wing.config(), b.wing.config()
    return max(abs(wa[k] / wb[k] - 1.0) for k in KEYS)


def cmd_figures(args) -> int:
    out = out_dir(args.out)
    _check_dask(args)
    try:
        paths = figures(out, workers=args.workers, dask_address=args.dask, method=args.method)
    except OutputRefused as err:
        raise BadInput(str(err)) from None
    except STOPS as err:  # figures() wrote what finished under its own names
        if isinstance(err, WorkerLost):
            return lost(err)
        raise
    finally:
        _close_dask(args)
    emit(args, {"converged": True, "out": str(out), "files": [str(p) for p in paths]},
         "wrote " + "\n      ".join(str(p) for p in paths))
    return EXIT_OK


__all__ = ["cmd_design", "cmd_figures", "cmd_sweep", "design_dict", "lost", "parse_vary"]
