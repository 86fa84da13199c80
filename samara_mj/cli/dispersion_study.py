"""The body of ``samara dispersion``: plan, run, summarise and write a study (the parser is in
:mod:`samara_mj.cli.parsers`, which loads this module only when the command runs, so that other
commands start without scipy.stats, SALib, pyarrow and matplotlib)."""
from __future__ import annotations

import math

from samara_mj.core import units
from samara_mj.core.config import load_params
from samara_mj.core.files import OutputRefused
from samara_mj.sim.drop import run_drop
from samara_mj.sim.recording import DropRecorder
from samara_mj.studies import dispersion as ds
from samara_mj.studies.dispersion import plan as ds_plan
from samara_mj.studies.dispersion.summary import UNITS
from samara_mj.studies.parallel import WorkerLost, close_client, dask_client
from samara_mj.studies.stops import PARTIAL, STOPS, keep_partial

from .common import EXIT_FAILED, EXIT_OK, BadInput, emit, inputs
from .studies import lost, out_dir, safe_stem, stem_of

_ROWS = ("sink_rate", "spin_rate", "cone_angle", "time_to_steady", "altitude_lost",
         "scan_pitch", "drift_speed", "max_tension")


def _study(args, params) -> ds.Study:
    try:
        varies = tuple(ds.parse_vary(v) for v in args.vary)
        if args.turbulence != "none":
            varies = ds_plan.with_fixed(varies, "wind.w20_ft_s",
                                        ds_plan.severity_w20_ft_s(args.turbulence))
        settle = dict(ds.SETTLE)
        settle["spread_cone"] = math.radians(args.wobble_deg)
        settle["spread_spin"] = units.pct_to_fraction(args.wobble_spin_pct)
        budget = None if args.altitude_budget_ft is None else units.ft_to_m(args.altitude_budget_ft)
        return ds.Study(params, varies=varies, n=args.n, seed=args.seed, sampling=args.sampling,
                        release=args.release, budget=budget, duration=args.duration,
                        settle=settle)
    except ds.PlanError as err:
        raise BadInput(str(err)) from None


def _record(args, study: ds.Study, out, stem: str) -> str | None:
    """Drop sample --record again with a recorder (the same drop: it depends on nothing else)."""
    if args.record is None:
        return None
    sample = ds_plan.sample(study, args.record)
    if sample.case is None:
        raise BadInput(f"--record {args.record}: that sample has no drop ({sample.error})")
    path = out / f"{stem}-sample{args.record}.rrd"
    c = sample.case
    with DropRecorder(path, name=f"{study.params.name} dispersion sample {args.record}",
                      recording_id=f"{stem}-sample{args.record}") as rec:
        run_drop(c.params, c.options, recorder=rec, progress=args.progress, carrier=c.carrier,
                 wind=c.wind)
    return str(path)


def _fmt(name: str, v) -> str:
    return "-" if v is None else f"{v:.4g}"


def _text(result, summary, d: dict, files: dict) -> str:
    s = result.study
    lines = [f"{s.params.name}: dispersion of {summary.n} samples ({result.method}, {s.sampling}"
             f" sampling, seed {s.seed}, release {s.release}; {result.backend}, "
             f"{result.workers} worker(s), {result.wall_s:.1f} s)"]
    for v in s.varies:
        lines.append(f"  {v.key}: {v.describe()}")
    lines.append(f"  in lunar rotation: {summary.reached:.1%}"
                 + (f"; within the {units.m_to_ft(s.budget):.0f} ft budget: "
                    f"{summary.within_budget:.1%}" if s.budget is not None else ""))
    if summary.reasons:
        lines.append("  not in lunar rotation: " + ", ".join(f"{n} {why}" for why, n in
                                                             summary.reasons.items()))
    if summary.outcomes:
        lines.append("  outcomes (95 % bootstrap interval): " + ", ".join(
            f"{name} {sh.fraction:.1%} ({sh.lo:.1%}-{sh.hi:.1%})"
            for name, sh in summary.outcomes.items()))
    lines.append(f"  {'output':28s} {'mean':>10s} {'sd':>10s} {'p5':>10s} {'p50':>10s} "
                 f"{'p95':>10s}")
    for name in _ROWS:
        col = UNITS[name][0]
        st = d["stats"].get(col)
        if st is None:
            continue
        lines.append(f"  {col:28s} " + " ".join(f"{_fmt(col, st[k]):>10s}" for k in
                                                ("mean", "sd", "p5", "p50", "p95")))
    sens = d["sensitivity"]
    if sens["indices"]:
        how = ("total Sobol index ST" if sens["method"] == "sobol"
               else "Spearman rank correlation")
        lines.append(f"  what drives the spread ({how}):")
        for col, by_key in sens["indices"].items():
            if not by_key:
                continue
            value = (lambda x: x["ST"]) if sens["method"] == "sobol" else (lambda x: x)
            ranked = sorted(by_key.items(), key=lambda kv: -abs(value(kv[1]) or 0.0))
            lines.append(f"    {col}: " + ", ".join(f"{k} {value(x):+.2f}" for k, x in ranked[:3]
                                                    if value(x) is not None))
    for note in sens["notes"]:
        lines.append(f"  note: {note}")
    if "drop_check" in d:
        c = d["drop_check"]
        lines.append(f"  checked by drops on {c['samples']} samples: sink within "
                     f"{_pct(c['max_sink_rel'])}, spin within {_pct(c['max_spin_rel'])}, cone "
                     f"within {_fmt('', c['max_cone_deg'])} deg")
    lines.append("  wrote " + ", ".join(str(v) for v in files.values()))
    return "\n".join(lines)


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.2f} %"


def _write_partial(err: BaseException, args, out, stem: str) -> None:
    """A study that ended early (a stop signal, a lost worker): write the samples that finished
    (the files of a whole study under STEM-partial-..., their summary marked "stopped"), never
    over a whole study's files, and say so in the one line."""
    partial = getattr(err, "partial", None)
    if partial is None:
        return

    def write() -> str:
        files = ds.write_all(partial, ds.summarize(partial), out, stem + PARTIAL,
                             inputs=inputs(args))
        return f"{files['csv']}, {files['parquet']}, {files['json']} (and the pictures)"
    keep_partial(err, len(partial.results), "sample", write)


def cmd_dispersion(args) -> int:
    """Run the study of the parsed arguments; the exit code."""
    params = load_params(args.config, args.overrides)
    study = _study(args, params)
    if args.record is not None and args.record >= study.n:
        raise BadInput(f"--record: sample {args.record} is beyond --n {study.n} (0 to "
                       f"{study.n - 1})")
    if args.record is not None:  # before any work: a sample with no drop has nothing to record
        recorded = ds_plan.sample(study, args.record)
        if recorded.case is None:
            raise BadInput(f"--record {args.record}: that sample has no drop ({recorded.error})")
    if args.method == "steady" and not study.tolerance_only:
        raise BadInput("--method steady: only a study that varies configuration keys alone "
                       "(no release.* or wind.* key, no --release tumble, no --turbulence) has a "
                       "steady answer per sample")
    out = out_dir(args.out)
    stem = stem_of(args.stem, "--stem") if args.stem else f"{safe_stem(params.name)}-dispersion"
    client = None
    if args.dask is not None:
        try:
            client, _ = dask_client(args.dask)
        except ValueError as err:
            raise BadInput(str(err)) from None
    try:
        result = ds.run_study(study, method=args.method, workers=args.workers, dask=client,
                              chunk=args.chunk, check=args.check_drops,
                              with_stability=args.stability, progress=args.progress)
    except STOPS as err:
        _write_partial(err, args, out, stem)
        if isinstance(err, WorkerLost):
            return lost(err)
        raise
    finally:
        if client is not None:
            close_client(client)
    summary = ds.summarize(result)
    try:
        files = ds.write_all(result, summary, out, stem, inputs=inputs(args))
        recording = _record(args, study, out, stem)
    except OutputRefused as err:
        raise BadInput(str(err)) from None
    if recording is not None:
        files["recording"] = recording
    d = ds.summary_dict(result, summary)
    payload = {"converged": summary.reached > 0.0, **d,
               "files": {k: str(v) for k, v in files.items()}}
    emit(args, payload, _text(result, summary, d, files))
    return EXIT_OK if summary.reached > 0.0 else EXIT_FAILED


__all__ = ["cmd_dispersion"]
