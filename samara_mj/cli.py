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
        raise BadInput(" ".join(message.split()))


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
    if args.branches:
        return _branches(args, params)
    result = steady_state(params, method=args.method)
    d = steady_dict(result)
    _emit(args, d, steady_table(d))
    return EXIT_OK if result.converged else EXIT_FAILED


def _branches(args, params) -> int:
    from .compare import stability_dict
    from .report import steady_dict
    from .steady import steady_branches
    from .steady.stability import stability

    found = steady_branches(params, method=args.method)
    rows = []
    for r in found:
        d = steady_dict(r)
        d["stability"] = stability_dict(stability(params, r))
        rows.append(d)
    lines = [f"{params.name}: {len(rows)} steady branch(es) ({args.method} method)"]
    for d in rows:
        lines.append(f"  {d['sink_rate_ft_s']:8.2f} ft/s {d['spin_rate_hz']:7.2f} Hz {d['cone_angle_deg']:6.2f} deg"
                     f"  tip alpha {d['tip_alpha_deg']:6.2f} deg ({d['branch']}): {d['stability']['message']}")
    _emit(args, {"name": params.name, "method": args.method, "count": len(rows), "branches": rows},
          "\n".join(lines))
    return EXIT_OK if rows else EXIT_FAILED


def _number(*, strict: bool):
    """argparse type: a finite number > 0 (strict) or >= 0; argparse names the flag."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not (v < float("inf") and (v > 0 if strict else v >= 0)):
            raise argparse.ArgumentTypeError(
                f"must be a finite number {'> 0' if strict else '>= 0'}, got {text}")
        return v
    return parse


def _angle(text: str) -> float:
    """argparse type: a finite angle in degrees within [-90, 90]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not -90.0 <= v <= 90.0:
        raise argparse.ArgumentTypeError(f"must be a finite angle within [-90, 90] deg, got {text}")
    return v


def _drop_options(args):
    from . import units
    from .sim.drop import DropOptions

    scenario = "hand-launch" if args.hand_launch else ("tunnel" if args.tunnel else "still-air")
    kw = {"scenario": scenario}
    if args.duration is not None:
        kw["duration"] = args.duration
    if args.dt is not None:
        kw["dt"] = args.dt
    if args.spin is not None:
        kw["spin"] = units.hz_to_rad_s(args.spin)
    if args.sink is not None:
        kw["sink"] = units.ft_s_to_m_s(args.sink)
    try:
        return DropOptions(**kw)
    except ValueError as err:
        raise BadInput(str(err)) from None


def _recorder(args, params, label: str):
    """The recorder the flags ask for (or None); output problems are bad input (exit 2)."""
    if args.no_rrd:
        return None
    from .sim.recording import DropRecorder, default_path

    path = args.rrd if args.rrd else default_path(f"{params.name}-{label}")
    try:
        return DropRecorder(path, name=f"{params.name} {label}", recording_id=f"{params.name}-{label}")
    except OSError as err:
        raise BadInput(f"--rrd: {err}") from None


def _drop(params, options, recorder):
    from .sim.drop import run_drop

    if recorder is None:
        return run_drop(params, options)
    with recorder:
        return run_drop(params, options, recorder=recorder)


def cmd_drop(args) -> int:
    from .config import load_params
    from .report import drop_dict, drop_table

    params = load_params(args.config, args.overrides)
    options = _drop_options(args)
    recorder = _recorder(args, params, "drop")
    result = _drop(params, options, recorder)
    d = drop_dict(result)
    d["rrd"] = str(recorder.path) if recorder is not None else None
    _emit(args, d, drop_table(d))
    return EXIT_OK if result.converged else EXIT_FAILED


def cmd_compare(args) -> int:
    from . import units
    from .compare import (relative_differences, scan_dict, scan_pattern, stability_dict,
                          validate_steady)
    from .config import load_params
    from .report import drop_dict, steady_dict
    from .steady import steady_state
    from .steady.stability import stability

    params = load_params(args.config, args.overrides)
    options = _drop_options(args)
    recorder = _recorder(args, params, "compare")
    paper = steady_state(params, method="paper")
    mujoco_ = steady_state(params, method="mujoco")
    transient = _drop(params, options, recorder)
    results = {"paper": paper, "mujoco": mujoco_, "transient": transient}
    diffs = relative_differences(results)
    out = {"name": params.name, "paper": steady_dict(paper), "mujoco": steady_dict(mujoco_),
           "transient": drop_dict(transient), "rel_diff": diffs,
           "max_rel_diff": max((v for d in diffs.values() for v in d.values()), default=None)}
    out["transient"]["rrd"] = str(recorder.path) if recorder is not None else None
    ok = paper.converged and mujoco_.converged and transient.converged
    if mujoco_.converged:
        st = stability(params, mujoco_)
        out["stability"] = stability_dict(st)
        out["validation"] = validate_steady(params, mujoco_)
        out["scan"] = scan_dict(scan_pattern(params, mujoco_, cant=units.deg_to_rad(args.cant)))
    else:
        out["stability"] = out["validation"] = out["scan"] = None
    _emit(args, out, _compare_table(out))
    return EXIT_OK if ok else EXIT_FAILED


def _compare_table(d: dict) -> str:
    lines = [f"{d['name']}: three ways to the steady descent"]
    lines.append(f"  {'':<12}{'sink ft/s':>12}{'spin Hz':>12}{'cone deg':>12}   status")
    for key in ("paper", "mujoco", "transient"):
        r = d[key]
        if r["converged"]:
            lines.append(f"  {key:<12}{r['sink_rate_ft_s']:>12.4f}{r['spin_rate_hz']:>12.4f}"
                         f"{r['cone_angle_deg']:>12.4f}   {r['message']}")
        else:
            lines.append(f"  {key:<12}{'-':>12}{'-':>12}{'-':>12}   NOT CONVERGED: {r['message']}")
    for key, diff in d["rel_diff"].items():
        lines.append(f"  {key} vs paper: sink {diff['sink_rate']:.1e}, spin {diff['spin_rate']:.1e}, "
                     f"cone {diff['cone_angle']:.1e} (relative)")
    if d.get("validation"):
        v = d["validation"]
        drift = max(v["max_rel_drift"].values())
        lines.append(f"  started at the MuJoCo Newton state: {v['revolutions']} revolutions, "
                     f"largest drift {drift:.1e} (relative)")
    if d.get("stability"):
        st = d["stability"]
        lines.append(f"  stability: {st['message']}")
        for m in st["modes"][:5]:
            per = f", period {m['period_s']:.3g} s" if m["period_s"] else ""
            dec = f"decay time {m['decay_time_s']:.3g} s" if m["decay_time_s"] else "neutral"
            lines.append(f"    |mu| {m['multiplier_abs']:.5f}  {m['label']:<13} {dec}{per}")
    if d.get("scan"):
        sc = d["scan"]
        radii = ", ".join(("never" if r is None else f"{r:.1f} ft") + f" at {h} ft"
                          for h, r in sc["radius_ft_at_altitude_ft"].items())
        lines.append(f"  scan: {sc['scan_rate_hz']:.2f} Hz, {sc['advance_per_revolution_ft']:.2f} ft per "
                     f"revolution, half-angle {sc['half_angle_deg']:.2f} deg; radius {radii}")
    if d["transient"].get("rrd"):
        lines.append(f"  recording: {d['transient']['rrd']}")
    return "\n".join(lines)


def cmd_mjcf(args) -> int:
    from .config import load_params
    from .model import mjcf_xml

    params = load_params(args.config, args.overrides)
    xml = mjcf_xml(params)
    if args.output:
        from .files import write_text_atomic

        try:
            write_text_atomic(args.output, xml)
        except OSError as err:
            raise BadInput(f"-o: cannot write {args.output}: {err.strerror or err}") from None
        if args.json:
            _emit(args, {"path": str(args.output), "bytes": len(xml.encode())}, "")
    else:
        sys.stdout.write(xml)
    return EXIT_OK


def _drop_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--duration", type=_number(strict=True), metavar="S",
                   help="simulated seconds at most (default 60)")
    p.add_argument("--dt", type=_number(strict=True), metavar="S", help="time step, s (default 2e-4)")
    p.add_argument("--tunnel", action="store_true",
                   help="in a vertical wind tunnel whose speed holds the model (the paper's tests)")
    p.add_argument("--hand-launch", action="store_true", help="hand-launched into the tunnel at 2 Hz")
    p.add_argument("--spin", type=_number(strict=False), metavar="HZ", help="spin at release, Hz")
    p.add_argument("--sink", type=_number(strict=False), metavar="FT_S",
                   help="descent speed at release, ft/s")
    p.add_argument("--rrd", metavar="PATH", help="Rerun recording (default recordings/NAME-COMMAND.rrd)")
    p.add_argument("--no-rrd", action="store_true", help="write no recording")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="samara", description="Samara-wing decelerator: steady lunar rotation, "
                     "MuJoCo drops, design.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    st = sub.add_parser("steady", help="steady lunar rotation (sink, spin, cone)")
    _common(st)
    st.add_argument("--method", choices=("paper", "mujoco"), default="paper",
                    help="the paper's iteration on our equations, or Newton on MuJoCo's dynamics")
    st.add_argument("--branches", action="store_true",
                    help="search the whole spin range for every steady branch, with its stability")
    st.set_defaults(func=cmd_steady)
    dr = sub.add_parser("drop", help="a MuJoCo drop until lunar rotation, recorded for Rerun")
    _common(dr)
    _drop_flags(dr)
    dr.set_defaults(func=cmd_drop)
    cp = sub.add_parser("compare", help="paper iteration, MuJoCo Newton and a drop side by side, "
                        "with stability and scan pattern")
    _common(cp)
    _drop_flags(cp)
    cp.add_argument("--cant", type=_angle, default=0.0, metavar="DEG",
                    help="sensor boresight cant from the centerbody axis, deg (default 0)")
    cp.set_defaults(func=cmd_compare)
    mj = sub.add_parser("mjcf", help="the MuJoCo model (MJCF XML)")
    _common(mj)
    mj.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    mj.set_defaults(func=cmd_mjcf)
    for extra in _EXTRA_COMMANDS:
        extra(sub)
    return parser


#: further commands register themselves here: callables taking the subparsers object
_EXTRA_COMMANDS: list[Callable] = []


def _steady_design_commands(sub):
    from .steady.commands import add_parsers  # lazy: steady.commands imports this module

    add_parsers(sub)


_EXTRA_COMMANDS.append(_steady_design_commands)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except (ConfigError, BadInput) as err:
        sys.stderr.write(f"samara: error: {err}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as err:  # the drop says when; its recording keeps what ran
        detail = " ".join(str(err).split())
        sys.stderr.write(f"samara: {detail or 'interrupted'}\n")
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
