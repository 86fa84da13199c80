"""``samara dispersion``: how a design flies when its build, its release and the air vary.

Exit codes as the rest of the command line: 0 the study ran (whatever fraction reached lunar
rotation), 1 no sample reached it, 2 bad input (one line naming the flag or key).
"""
from __future__ import annotations

from samara_mj.studies.dispersion import keys

from .common import add_config, number, positive_int, whole


def cmd_dispersion(args) -> int:
    """``samara dispersion``: the study's modules load here, when it runs."""
    from .dispersion_study import cmd_dispersion as run

    return run(args)


def add_parser(sub) -> None:
    names = ", ".join(sorted(keys.STUDY_KEYS))
    p = sub.add_parser(
        "dispersion", help="how often a design reaches lunar rotation when its build, release "
        "and the air vary; the spread of sink, spin, cone and scan",
        description="Drops of sampled variations of a configuration (every core, or a Dask "
        "cluster): the fraction that reaches lunar rotation, the altitude it takes, the spread of "
        "the steady outputs, what drives it; CSV and Parquet of every sample, a JSON summary, "
        f"PNG plots. Keys besides the configuration's numeric ones: {names}.")
    add_config(p)
    p.add_argument("--n", type=positive_int(keys.MAX_SAMPLES), default=64, metavar="N",
                   help="samples (default 64)")
    p.add_argument("--seed", type=whole(0, 2**63 - 1), default=0, metavar="SEED",
                   help="fixes the samples and the turbulence (default 0)")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=DIST",
                   help="a key's distribution: normal:MEAN:SD, uniform:LOW:HIGH, pct:P (nominal "
                   "+-P %%) or a number (fixed), in the key's unit, e.g. "
                   "--vary wing.tip_mass_lbm=normal:0.1065:0.002 (repeatable)")
    p.add_argument("--sampling", choices=keys.SAMPLINGS, default="sobol",
                   help="scrambled Sobol points (default), Latin hypercube, or Saltelli's scheme "
                   "(n = N (2 D + 2); Sobol sensitivity indices)")
    p.add_argument("--release", choices=keys.RELEASES, default="still",
                   help="still: the still-air release with the carrier's speed and attitude; "
                   "tumble: random attitudes and rates (release.tumble_rate_hz) to map the basin "
                   "of lunar rotation")
    p.add_argument("--turbulence", choices=("none", "light", "moderate", "severe"),
                   default="none", help="Dryden turbulence of this severity (W20 15, 30, 45 kt)")
    p.add_argument("--altitude-budget-ft", type=number(strict=True, limit=1e6), default=None,
                   metavar="FT", help="report the fraction in lunar rotation within this much "
                   "altitude from the release")
    p.add_argument("--duration", type=number(strict=True, limit=600.0), default=40.0,
                   metavar="S", help="s of flight at most per sample (default 40)")
    p.add_argument("--wobble-deg", type=number(strict=True, limit=45.0), default=0.5,
                   metavar="DEG", help="the largest cone variation within a revolution that "
                   "counts as lunar rotation (default 0.5)")
    p.add_argument("--wobble-spin-pct", type=number(strict=True, limit=50.0), default=1.0,
                   metavar="PCT", help="the largest spin variation within a revolution, %% "
                   "(default 1)")
    p.add_argument("--method", choices=keys.METHODS, default="drop",
                   help="drop every sample (default), or steady: each sample's steady state by "
                   "continuation (configuration keys only; seconds)")
    p.add_argument("--check-drops", type=whole(0, 10_000), default=8, metavar="K",
                   help="with --method steady, drop the first K samples too and report the "
                   "agreement (default 8; 0: none)")
    p.add_argument("--stability", action="store_true",
                   help="with --method steady, the stability of every sample's state")
    p.add_argument("--workers", type=positive_int(256), default=None, metavar="N",
                   help="local worker processes stepping the drops (default every core)")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the chunks on this Dask scheduler (HOST:PORT) instead")
    p.add_argument("--chunk", type=positive_int(100_000), default=None, metavar="N",
                   help="drops per chunk (default: one local batch; 64 per Dask task)")
    p.add_argument("--record", type=whole(0, keys.MAX_SAMPLES), default=None, metavar="INDEX",
                   help="also record sample INDEX's drop as a Rerun .rrd beside the results")
    p.add_argument("--out", default="dispersion", metavar="DIR",
                   help="folder of the results (default ./dispersion)")
    p.add_argument("--stem", default=None, metavar="NAME",
                   help="file-name stem (default NAME-dispersion)")
    p.set_defaults(func=cmd_dispersion, progress=None)


__all__ = ["add_parser", "cmd_dispersion"]
