"""``samara drop``, ``samara compare`` and ``samara mjcf``: the MuJoCo side of the command line."""
from __future__ import annotations

import argparse
import json
import os
import secrets
import sys
import time

from samara_mj.core import units
from samara_mj.core.config import load_params
from samara_mj.core.files import OutputRefused, write_atomic
from samara_mj.mj.model import mjcf_summary, mjcf_xml
from samara_mj.sim.drop import DEFAULT_DT, DropOptions, run_drop
from samara_mj.sim.recording import DropRecorder, default_path
from samara_mj.sim.series import SeriesLog, Tee, parse_channels
from samara_mj.studies.compare import compare
from samara_mj.studies.report import comparison_dict, drop_dict, drop_table

from .common import (EXIT_FAILED, EXIT_OK, BadInput, add_config, angle, emit, inputs, number,
                     output_path)


def drop_options(args) -> DropOptions:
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
        raise BadInput(f"--{str(err).partition(':')[0].replace('_', '-')}:"
                       f"{str(err).partition(':')[2]}") from None


def run_id() -> str:
    """A recording id of its own for each run (two runs opened together never merge)."""
    return f"{time.strftime('%Y%m%dT%H%M%S')}-{secrets.token_hex(3)}"


def recorder(args, params, label: str):
    """The recorder the flags ask for (or None); output problems are bad input (exit 2)."""
    if args.no_rrd:
        return None
    if args.rrd is not None and args.rrd == "":
        raise BadInput("--rrd: the path is empty")
    path = output_path(args, args.rrd if args.rrd else default_path(f"{params.name}-{label}"),
                       "--rrd")
    try:
        return DropRecorder(path, name=f"{params.name} {label}",
                            recording_id=f"{params.name}-{label}-{run_id()}",
                            vehicle_size_m=params.root_y + params.span)
    except OSError as err:
        raise BadInput(f"--rrd: {err}") from None


def _drop(params, options, rec):
    if rec is None:
        return run_drop(params, options)
    with rec:
        return run_drop(params, options, recorder=rec)


def _series_outputs(args) -> dict:
    """The checked paths of --csv, --parquet, --png (None where not asked) and the --channels;
    bad flags are bad input (exit 2), found before the drop runs."""
    paths = {}
    for key in ("csv", "parquet", "png"):
        value = getattr(args, key)
        if value is not None and value == "":
            raise BadInput(f"--{key}: the path is empty")
        paths[key] = None if value is None else output_path(args, value, f"--{key}")
    chosen = [p for p in paths.values() if p is not None]
    if len({os.path.realpath(p) for p in chosen}) < len(chosen):
        raise BadInput("--csv, --parquet, --png: two outputs name the same file")
    if args.rrd and any(os.path.realpath(p) == os.path.realpath(args.rrd) for p in chosen):
        raise BadInput("--rrd: the recording and a series file name the same file")
    channels = None
    if args.channels is not None:
        if paths["csv"] is None and paths["parquet"] is None:
            raise BadInput("--channels: selects the series of --csv or --parquet; give one of them")
        try:
            channels = parse_channels(args.channels)
        except ValueError as err:
            raise BadInput(f"--channels: {err}") from None
    return {"paths": paths, "channels": channels}


def _write_series(args, params, log: SeriesLog, outputs: dict) -> dict:
    """Write the series files of a drop; refusals found only now are bad input."""
    from samara_mj.sim.export import write_outputs
    try:
        written = write_outputs(log, **outputs["paths"], channels=outputs["channels"],
                                name=params.name, inputs=inputs(args))
    except OutputRefused as err:
        raise BadInput(str(err)) from None
    return {k: (str(v) if v is not None else None) for k, v in written.items()}


def cmd_drop(args) -> int:
    params = load_params(args.config, args.overrides)
    options = drop_options(args)
    outputs = _series_outputs(args)
    if args.open and args.no_rrd:
        raise BadInput("--open: there is no recording to open (--no-rrd)")
    rec = recorder(args, params, "drop")
    log = SeriesLog() if any(outputs["paths"].values()) else None
    try:
        if log is None:
            result = _drop(params, options, rec)
        elif rec is None:
            result = run_drop(params, options, recorder=log)
        else:
            with rec:
                result = run_drop(params, options, recorder=Tee(rec, log))
    except BaseException:
        # stopped (Ctrl-C, a signal) or failed: keep the series of what ran, as the recording does
        if log is not None and len(log):
            try:
                _write_series(args, params, log, outputs)
            except (OSError, BadInput) as err:
                sys.stderr.write(f"samara: warning: the series files were not written: {err}\n")
        raise
    d = drop_dict(result)
    d["rrd"] = str(rec.path) if rec is not None else None
    files = _write_series(args, params, log, outputs) if log is not None else {}
    for key in ("csv", "parquet", "png"):
        d[key] = files.get(key)
    emit(args, d, drop_table(d))
    if args.open and rec is not None:
        from .view import open_recording
        started, line = open_recording(rec.path)
        if not started:
            sys.stderr.write(f"samara: {line}\n")
            sys.stderr.flush()
    return EXIT_OK if result.converged else EXIT_FAILED


def cmd_compare(args) -> int:
    params = load_params(args.config, args.overrides)
    options = drop_options(args)
    rec = recorder(args, params, "compare")
    if rec is None:
        c = compare(params, options, cant=units.deg_to_rad(args.cant))
    else:
        with rec:
            c = compare(params, options, recorder=rec, cant=units.deg_to_rad(args.cant))
    out = comparison_dict(c)
    out["transient"]["rrd"] = str(rec.path) if rec is not None else None
    emit(args, out, compare_text(out))
    return EXIT_OK if c.converged else EXIT_FAILED


def compare_text(d: dict) -> str:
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
    v = d.get("validation")
    if v:
        drift = max(v["max_rel_drift"].values())
        lines.append(f"  started at the MuJoCo Newton state: {v['revolutions']} revolutions, "
                     f"largest drift {drift:.1e} (relative): {v['status']}")
    st = d.get("stability")
    if st:
        lines.append(f"  stability: {st['message']}")
        for m in st["modes"][:5]:
            per = f", period {m['period_s']:.3g} s" if m["period_s"] else ""
            if m["growth_time_s"]:
                tc = f"growth time {m['growth_time_s']:.3g} s"
            elif m["decay_time_s"]:
                tc = f"decay time {m['decay_time_s']:.3g} s"
            else:
                tc = "neutral"
            lines.append(f"    |mu| {m['multiplier_abs']:.5f}  {m['label']:<13} {tc}{per}")
    sc = d.get("scan")
    if sc:
        radii = ", ".join(("never" if r is None else f"{r:.1f} ft") + f" at {h} ft"
                          for h, r in sc["radius_ft_at_altitude_ft"].items())
        lines.append(f"  scan: {sc['scan_rate_hz']:.2f} Hz, {sc['advance_per_revolution_ft']:.2f} ft per "
                     f"revolution, half-angle {sc['half_angle_deg']:.2f} deg; radius {radii}")
    if d["transient"].get("rrd"):
        lines.append(f"  recording: {d['transient']['rrd']}")
    return "\n".join(lines)


def cmd_mjcf(args) -> int:
    params = load_params(args.config, args.overrides)
    xml = mjcf_xml(params)
    if args.output is not None:
        if args.output == "":
            raise BadInput("-o: the path is empty")
        target = output_path(args, args.output, "-o")
        try:
            written = write_atomic(target, xml, flag="-o")
        except OutputRefused as err:
            raise BadInput(str(err)) from None
        if args.json:
            emit(args, {"path": str(written), **mjcf_summary(params, xml)}, "")
    elif args.json:
        emit(args, {"path": None, **mjcf_summary(params, xml), "xml": xml}, "")
    else:
        sys.stdout.write(xml)
        sys.stdout.flush()
    return EXIT_OK


def add_drop_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--duration", type=number(strict=True, limit=1e5), metavar="S",
                   help="simulated seconds at most (default 60)")
    p.add_argument("--dt", type=number(strict=True), metavar="S",
                   help=f"time step, s (default {DEFAULT_DT:g})")
    p.add_argument("--tunnel", action="store_true",
                   help="in a vertical wind tunnel whose speed holds the model (the paper's tests)")
    p.add_argument("--hand-launch", action="store_true", help="hand-launched into the tunnel at 2 Hz")
    p.add_argument("--spin", type=number(strict=False, limit=1e3), metavar="HZ",
                   help="spin at release, Hz")
    p.add_argument("--sink", type=number(strict=False, limit=3e4), metavar="FT_S",
                   help="descent speed at release, ft/s")
    p.add_argument("--rrd", metavar="PATH",
                   help="Rerun recording (default recordings/NAME-COMMAND.rrd; folders are made)")
    p.add_argument("--no-rrd", action="store_true", help="write no recording")


def add_output_flags(p: argparse.ArgumentParser) -> None:
    """The drop's outputs beyond the recording: series files, a figure, the viewer."""
    from samara_mj.sim.series import CHANNELS
    p.add_argument("--open", action="store_true",
                   help="open the recording in the Rerun viewer when the drop ends (with a display; "
                        "otherwise print how to open it)")
    p.add_argument("--csv", metavar="PATH",
                   help="write the time series as CSV (t_s, then one column per channel, units in "
                        "the names; folders are made)")
    p.add_argument("--parquet", metavar="PATH",
                   help="write the time series as Parquet (the same columns, units in the metadata)")
    p.add_argument("--png", metavar="PATH",
                   help="write a figure of sink (ft/s), spin (Hz), cone and tip twist (deg) and the "
                        "cord tensions (lbf) against time (s)")
    p.add_argument("--channels", metavar="A,B,...",
                   help="the series of --csv/--parquet, comma-separated (default all): "
                        + ", ".join(CHANNELS))


def add_parsers(sub) -> None:
    dr = sub.add_parser("drop", help="a MuJoCo drop until lunar rotation, recorded for Rerun")
    add_config(dr)
    add_drop_flags(dr)
    add_output_flags(dr)
    dr.set_defaults(func=cmd_drop)
    cp = sub.add_parser("compare", help="paper iteration, MuJoCo Newton and a drop side by side, "
                        "with stability and scan pattern")
    add_config(cp)
    add_drop_flags(cp)
    cp.add_argument("--cant", type=angle, default=0.0, metavar="DEG",
                    help="sensor boresight cant from the centerbody axis, deg (default 0)")
    cp.set_defaults(func=cmd_compare)
    mj = sub.add_parser("mjcf", help="the MuJoCo model (MJCF XML); with --json a summary")
    add_config(mj)
    mj.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    mj.set_defaults(func=cmd_mjcf)


__all__ = ["add_drop_flags", "add_output_flags", "add_parsers", "cmd_compare", "cmd_drop", "cmd_mjcf",
           "compare_text", "drop_options", "recorder", "run_id"]
