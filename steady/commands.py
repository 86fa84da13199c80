"""The `samara sweep`, `samara design` and `samara figures` commands (issue 5).

Registered in :mod:`samara_mj.cli` through ``_EXTRA_COMMANDS`` (``add_parsers``). Exit codes as
the rest of the command line: 0 success, 1 not converged (a design that misses its targets, a
sweep in which no point converged), 2 bad input (one line naming the flag or key).
"""
from __future__ import annotations

import math
from pathlib import Path


def _cli():
    from samara_mj import cli  # inside functions: cli imports this module's add_parsers

    return cli


def parse_vary(text: str) -> tuple[str, float, float, int]:
    """``KEY=START:STOP:N`` -> (key, start, stop, n); BadInput on a malformed item."""
    cli = _cli()
    key, eq, spec = text.partition("=")
    parts = spec.split(":")
    example = "e.g. --vary wing.span_in=5:10:11"
    if not eq or not key.strip() or len(parts) != 3:
        raise cli.BadInput(f"--vary {text!r}: expected KEY=START:STOP:N, {example}")
    try:
        start, stop = float(parts[0]), float(parts[1])
    except ValueError:
        raise cli.BadInput(f"--vary {text!r}: START and STOP must be numbers, {example}") from None
    try:
        n = int(parts[2])
    except ValueError:
        raise cli.BadInput(f"--vary {text!r}: N must be an integer, {example}") from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise cli.BadInput(f"--vary {text!r}: START and STOP must be finite")
    if n < 1:
        raise cli.BadInput(f"--vary {text!r}: N must be >= 1")
    return key.strip(), start, stop, n


def _positive_int(flag: str):
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise _cli().BadInput(f"{flag}: expected an integer >= 1, got {text!r}") from None
        if v < 1:
            raise _cli().BadInput(f"{flag}: expected an integer >= 1, got {text!r}")
        return v
    return conv


def _number(flag: str):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise _cli().BadInput(f"{flag}: expected a number, got {text!r}") from None
        if not math.isfinite(v):
            raise _cli().BadInput(f"{flag}: must be finite, got {text!r}")
        return v
    return conv


# --- samara sweep -----------------------------------------------------------------------------
def cmd_sweep(args) -> int:
    from .sweep import write_all

    cli = _cli()
    vary = [parse_vary(v) for v in args.vary]
    out = Path(args.out)
    _check_out_dir(out)  # before the work, not after it
    try:
        result = _run_sweep(args, vary)
    except ValueError as err:
        from samara_mj.config import ConfigError

        if isinstance(err, ConfigError):
            raise
        raise cli.BadInput(str(err)) from None
    stem = args.stem or result.name
    try:
        files = write_all(result, out, stem)
    except OSError as err:
        raise cli.BadInput(f"--out: cannot write in {out}: {err.strerror or err}") from None
    payload = result.to_dict()
    payload = {"converged": result.n_failed < result.n_points, "n_points": result.n_points,
               "n_failed": result.n_failed, "files": {k: str(v) for k, v in files.items()},
               **payload}
    lines = [result.title, f"  {result.n_points} points, {result.n_points - result.n_failed} "
             f"converged, {result.n_failed} not ({result.backend}, {result.workers} worker(s), "
             f"{result.wall_s:.2f} s)"]
    failed = [pt for pt in result.points if not pt["converged"]]
    for pt in failed[:10]:
        where = ", ".join(f"{k}={pt[k]:g}" for k in result.keys)
        lines.append(f"  not converged at {where}: {pt['status']}")
    if len(failed) > 10:
        lines.append(f"  ... and {len(failed) - 10} more (see the CSV)")
    lines.append("  wrote " + ", ".join(str(v) for v in files.values()))
    cli._emit(args, payload, "\n".join(lines))
    return cli.EXIT_OK if result.n_failed < result.n_points else cli.EXIT_FAILED


def _check_out_dir(out: Path) -> None:
    """BadInput unless `out` is a folder or can be made one (its nearest existing parent is a
    folder)."""
    p = out
    while not p.exists() and p != p.parent:
        p = p.parent
    if p.exists() and not p.is_dir():
        raise _cli().BadInput(f"--out: {p} is not a directory")


def _run_sweep(args, vary):
    from .sweep import sweep

    try:
        return sweep(args.config, args.overrides, vary, method=args.method,
                     workers=args.workers, dask_address=args.dask, start_value=args.start_from)
    except RuntimeError as err:
        if "dask" in str(err):
            raise _cli().BadInput(str(err)) from None
        raise


# --- samara design ----------------------------------------------------------------------------
DESIGN_KEYS = ("converged", "span_in", "tip_mass_lbm", "tip_cg_pct_chord", "sink_rate_ft_s",
               "spin_rate_hz", "cone_angle_deg")


def cmd_design(args) -> int:
    from .design import design, design_by_matrix

    cli = _cli()
    kw = dict(sink_ft_s=args.sink, spin_hz=args.spin, cone_deg=args.cone, method=args.method)
    try:
        if args.approach == "matrix":
            result = design_by_matrix(args.config, args.overrides, workers=args.workers, **kw)
            check = None
        else:
            result = design(args.config, args.overrides, **kw)
            check = (design_by_matrix(args.config, args.overrides, workers=args.workers, **kw)
                     if args.approach == "both" else None)
    except ValueError as err:
        from samara_mj.config import ConfigError

        if isinstance(err, ConfigError):
            raise
        raise cli.BadInput(str(err)) from None
    payload = result.to_dict()
    text = _design_text(result)
    ok = result.converged
    if check is not None:
        agreement = _agreement(result, check)
        payload["matrix"] = check.to_dict()
        payload["agreement_max_rel_diff"] = agreement
        text += "\n" + _design_text(check) + (
            f"\n  direct vs matrix: largest relative difference of the wing "
            f"{agreement:.2%}" if agreement is not None else "")
        ok = ok and check.converged
    cli._emit(args, payload, text)
    return cli.EXIT_OK if ok else cli.EXIT_FAILED


def _agreement(a, b) -> float | None:
    if None in (a.span_in, b.span_in):
        return None
    return max(abs(a.span_in / b.span_in - 1.0), abs(a.tip_mass_lbm / b.tip_mass_lbm - 1.0),
               abs(a.tip_cg_pct_chord / b.tip_cg_pct_chord - 1.0))


def _fmt(v, spec=".4f") -> str:
    return "n/a" if v is None else format(v, spec)


def _design_text(r) -> str:
    t = r.targets
    head = (f"{r.name}: design ({r.approach}, {r.method} method) for sink "
            f"{t.get('sink_rate_ft_s', float('nan')):g} ft/s, spin {t.get('spin_rate_hz', float('nan')):g} Hz, "
            f"cone {t.get('cone_angle_deg', float('nan')):g} deg: "
            + ("CONVERGED" if r.converged else f"NOT CONVERGED ({r.status})"))
    rows = [
        ("span", r.span_in, "in"), ("tip mass", r.tip_mass_lbm, "lbm"),
        ("tip mass c.g.", r.tip_cg_pct_chord, "% chord"),
        ("sink rate", r.sink_rate_ft_s, "ft/s"), ("spin rate", r.spin_rate_hz, "Hz"),
        ("cone angle", r.cone_angle_deg, "deg"),
    ]
    lines = [head] + [f"  {k:<16}{_fmt(v):>12}  {u}" for k, v, u in rows]
    if r.branch:
        lines.append(f"  branch {r.branch}")
    for alt in r.alternatives:
        lines.append(f"  also: span {alt['span_in']:.4f} in, tip mass {alt['tip_mass_lbm']:.4f} "
                     f"lbm, c.g. {alt['tip_cg_pct_chord']:.3f} % ({alt['branch']} branch)")
    lines.append(f"  {r.message}; {r.iterations} iterations, {r.steady_solves} steady solves, "
                 f"{r.wall_s:.1f} s")
    return "\n".join(lines)


# --- samara figures ---------------------------------------------------------------------------
def cmd_figures(args) -> int:
    from .figures import figures

    cli = _cli()
    try:
        paths = figures(args.out, workers=args.workers, dask_address=args.dask,
                        method=args.method)
    except RuntimeError as err:
        if "dask" in str(err):
            raise cli.BadInput(str(err)) from None
        raise
    payload = {"converged": True, "out": str(args.out), "files": [str(p) for p in paths]}
    cli._emit(args, payload, "wrote " + "\n      ".join(str(p) for p in paths))
    return cli.EXIT_OK


# --- registration -----------------------------------------------------------------------------
def add_parsers(sub) -> None:
    """Add sweep, design and figures to the `samara` subparsers object."""
    cli = _cli()
    methods = ("paper", "mujoco")

    sw = sub.add_parser("sweep", help="steady states over a grid of parameter values (CSV, JSON, "
                        "PNG), continuation from point to point")
    cli._common(sw)
    sw.add_argument("--vary", action="append", required=True, metavar="KEY=START:STOP:N",
                    help="a key to vary over N evenly spaced values, ends included (repeatable; "
                         "the last runs fastest), e.g. --vary wing.span_in=5:10:11")
    sw.add_argument("--method", choices=methods, default="paper",
                    help="the paper's iteration or Newton on MuJoCo's dynamics")
    sw.add_argument("--out", default="sweeps", metavar="DIR",
                    help="folder for CONFIG.csv, CONFIG.json, CONFIG.png (default ./sweeps)")
    sw.add_argument("--stem", default=None, help="file name stem (default: the configuration name)")
    sw.add_argument("--workers", type=_positive_int("--workers"), default=None, metavar="N",
                    help="local worker processes (default min(2, CPUs))")
    sw.add_argument("--dask", default=None, metavar="ADDRESS",
                    help="run on the Dask distributed scheduler at ADDRESS instead")
    sw.add_argument("--from", dest="start_from", type=_number("--from"), default=None,
                    metavar="VALUE", help="start each chain at this value of the last key and "
                    "continue both ways (default: its first value)")
    sw.set_defaults(func=cmd_sweep)

    de = sub.add_parser("design", help="the wing (span, tip mass, tip c.g.) that gives a wanted "
                        "sink, spin and cone")
    cli._common(de)
    de.add_argument("--sink", type=_number("--sink"), required=True, metavar="FT_S",
                    help="sink rate wanted, ft/s")
    de.add_argument("--spin", type=_number("--spin"), required=True, metavar="HZ",
                    help="spin rate wanted, Hz")
    de.add_argument("--cone", type=_number("--cone"), required=True, metavar="DEG",
                    help="cone angle wanted, deg")
    de.add_argument("--method", choices=methods, default="paper")
    de.add_argument("--approach", choices=("newton", "matrix", "both"), default="newton",
                    help="Newton over the steady solver (default), the paper's matrix of "
                    "solutions and interpolation, or both (the matrix as a check)")
    de.add_argument("--workers", type=_positive_int("--workers"), default=None, metavar="N",
                    help="local worker processes for the matrix of solutions")
    de.set_defaults(func=cmd_design)

    fi = sub.add_parser("figures", help="the computed curves of the paper's Figs. 6-14 (PNG, CSV, "
                        "index.html)")
    fi.add_argument("--out", default="figures", metavar="DIR", help="output folder (./figures)")
    fi.add_argument("--workers", type=_positive_int("--workers"), default=None, metavar="N")
    fi.add_argument("--dask", default=None, metavar="ADDRESS")
    fi.add_argument("--method", choices=methods, default="paper")
    fi.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    fi.set_defaults(func=cmd_figures)


__all__ = ["add_parsers", "cmd_design", "cmd_figures", "cmd_sweep", "parse_vary"]
