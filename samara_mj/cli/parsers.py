"""The parsers of every ``samara`` command, built without importing the engines.

Each command's body lives in its own module (:mod:`samara_mj.cli.steady`, ``sim``, ``mjcf``,
``studies``, ``dispersion_study``, ``view``, ``defaults``); :func:`run` imports it only when that
command runs: ``samara steady`` does not load matplotlib or the drop and recording stack,
``samara mjcf`` loads MuJoCo's model builder alone, and ``samara defaults`` and ``--help`` load
no MuJoCo, compiled kernel or scipy. The choices the flags offer come from
:mod:`samara_mj.core.choices`, which the engines take theirs from too.
"""
from __future__ import annotations

import argparse
import math
import os
import sys

from samara_mj.core.choices import DROP_DT, STABILITY_MODES, STEADY_METHODS
from samara_mj.sim.series import CHANNELS
from samara_mj.studies.dispersion import keys as dispersion_keys

from . import defaults  # light: the configuration's table of keys
from .common import add_config, add_json, angle, flag_number, number, positive_int, whole


def run(args) -> int:
    """Run the parsed command: its module is imported here, when it runs (the engines come with
    it), and its body looked up then, so that a replaced attribute is the one called."""
    command = args.command
    if command == "steady":
        from . import steady as body
    elif command in ("drop", "compare"):
        if getattr(args, "draws", False):
            headless_gl(args)    # before the drop stack imports mujoco, which reads MUJOCO_GL
        from . import sim as body
    elif command == "mjcf":
        from . import mjcf as body
    elif command in ("sweep", "design", "figures"):
        from . import studies as body
    elif command == "dispersion":
        from . import dispersion_study as body
    elif command == "view":
        from . import view as body
    else:
        body = defaults
    return getattr(body, f"cmd_{command}")(args)


def add_steady(sub) -> None:
    st = sub.add_parser("steady", help="the steady lunar rotation a release reaches (sink, spin, "
                        "cone), with its branch and stability")
    add_config(st)
    st.add_argument("--method", choices=STEADY_METHODS, default="paper",
                    help="the paper's iteration on our equations, or Newton on MuJoCo's dynamics")
    st.add_argument("--branches", action="store_true",
                    help="list every steady state the branch search finds, with its stability")


def add_drop_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--duration", type=number(strict=True, limit=1e5), metavar="S",
                   help="simulated seconds at most (default 60)")
    p.add_argument("--dt", type=number(strict=True), metavar="S",
                   help=f"time step, s (default {DROP_DT:g})")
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


#: where a Rerun viewer listens by default: samara_mj.sim.recording.DEFAULT_VIEWER_URL (the
#: parsers load no rerun)
VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"
#: the port --serve listens on without one (Rerun's)
SERVE_PORT = "9876"
#: seconds --serve keeps serving once the drop has ended, unless --serve-for says otherwise
SERVE_FOR_S = 600.0
#: the kinds of video of --mp4-mode: samara_mj.sim.video.MODES (the parsers load no MuJoCo)
VIDEO_MODES = ("strobe", "slow")


def add_live_flags(p: argparse.ArgumentParser) -> None:
    """Watching the drop while it runs: streamed to a viewer, or served to viewers."""
    p.add_argument("--connect", nargs="?", const=VIEWER_URL, metavar="URL",
                   help="also stream the recording, as it is made, to a running Rerun viewer "
                        f"(default {VIEWER_URL}; a port alone is one on this machine); where "
                        "none answers, a warning and the file only")
    p.add_argument("--serve", nargs="?", const=SERVE_PORT, metavar="[HOST:]PORT",
                   help="serve the recording over gRPC while the drop runs and after it "
                        f"(default port {SERVE_PORT} on 127.0.0.1; 0.0.0.0:PORT for every "
                        "interface): prints the URL to open with `rerun URL`")
    p.add_argument("--serve-for", type=number(strict=False, limit=86400.0), metavar="S",
                   help=f"with --serve, seconds to keep serving once the drop has ended (default "
                        f"{SERVE_FOR_S:g}; 0: stop with the drop); Ctrl-C or SIGTERM stops sooner")


class _Draws(argparse.Action):
    """Store the value and note that the command draws with MuJoCo's renderer, so that it gets
    an OpenGL backend (:func:`headless_gl`)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        namespace.draws = True


class _DrawsAppend(argparse.Action):
    """Append the value (a repeatable flag) and note that the command draws, as :class:`_Draws`."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, [*(getattr(namespace, self.dest, None) or []), values])
        namespace.draws = True


def snapshot(text: str) -> tuple[float, str]:
    """argparse type of --snapshot: 'T:FILE' as (T s, FILE), T a finite number >= 0."""
    head, sep, path = str(text).partition(":")
    try:
        t = float(head) if sep else math.nan
    except ValueError:
        t = math.nan
    if not sep or not path or not (math.isfinite(t) and t >= 0.0):
        raise argparse.ArgumentTypeError(
            f"expected T:FILE (T the simulated time, s, a number >= 0; FILE a .png), got "
            f"{text if len(text) <= 40 else text[:20] + '...'!r}")
    return t, path


def add_video_flags(p: argparse.ArgumentParser) -> None:
    """The drop drawn by MuJoCo's offscreen renderer: a video, pictures."""
    p.add_argument("--mp4", metavar="FILE", action=_Draws,
                   help="draw the drop into an H.264 video (640x480, 30 frames a second) with "
                        "MuJoCo's offscreen renderer (EGL without a display)")
    p.add_argument("--mp4-mode", choices=VIDEO_MODES, default="strobe",
                   help="strobe (default): one frame a revolution, the spin standing still; slow: "
                        "16 frames a revolution, in slow motion")
    p.add_argument("--snapshot", type=snapshot, action=_DrawsAppend, metavar="T:FILE",
                   help="a PNG of the vehicle at T s of simulated time (repeatable), e.g. "
                        "--snapshot 2.5:at-2.5s.png")
    p.set_defaults(draws=False)


def display_available(env=None) -> bool:
    """Whether a window system is there: DISPLAY or WAYLAND_DISPLAY set (Linux and the other
    Unixes), or macOS or Windows."""
    env = os.environ if env is None else env
    if sys.platform == "darwin" or sys.platform.startswith("win"):
        return True
    return bool(env.get("DISPLAY", "").strip() or env.get("WAYLAND_DISPLAY", "").strip())


def headless_gl(args, env=None, modules=None) -> None:
    """Give a command that draws an OpenGL backend before MuJoCo is imported (it reads
    MUJOCO_GL once, then): without a display and with MUJOCO_GL unset, EGL (or the platform
    PYOPENGL_PLATFORM names, egl or osmesa). ``args.gl_chosen`` records the backend chosen here
    (None: MUJOCO_GL was the user's, or MuJoCo's default with a display). Nothing changes once
    mujoco is loaded (a call from Python that has imported it already; modules: sys.modules)."""
    env = os.environ if env is None else env
    modules = sys.modules if modules is None else modules
    args.gl_chosen = None
    if "mujoco" in modules or env.get("MUJOCO_GL") is not None or display_available(env):
        return
    platform = env.get("PYOPENGL_PLATFORM", "").strip().lower()
    env["MUJOCO_GL"] = args.gl_chosen = platform if platform in ("egl", "osmesa") else "egl"


def add_sim(sub) -> None:
    dr = sub.add_parser("drop", help="a MuJoCo drop until lunar rotation, recorded for Rerun")
    add_config(dr)
    add_drop_flags(dr)
    add_live_flags(dr)
    add_output_flags(dr)
    add_video_flags(dr)
    cp = sub.add_parser("compare", help="paper iteration, MuJoCo Newton and a drop side by side, "
                        "with stability and scan pattern")
    add_config(cp)
    add_drop_flags(cp)
    add_live_flags(cp)
    cp.add_argument("--cant", type=angle, default=0.0, metavar="DEG",
                    help="sensor boresight cant from the centerbody axis, deg (default 0)")
    mj = sub.add_parser("mjcf", help="the MuJoCo model (MJCF XML); with --json a summary")
    add_config(mj)
    mj.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    mj.set_defaults(compiles=False)  # the model builder alone


def add_studies(sub) -> None:
    sw = sub.add_parser("sweep", help="steady states over a grid of parameter values (CSV, JSON, "
                        "PNG), continuation from point to point")
    add_config(sw)
    sw.add_argument("--vary", action="append", required=True, metavar="KEY=START:STOP:N",
                    help="a key to vary over N evenly spaced values, ends included (repeatable; "
                         "the last runs fastest), e.g. --vary wing.span_in=5:10:11")
    sw.add_argument("--method", choices=STEADY_METHODS, default="paper",
                    help="the paper's iteration or Newton on MuJoCo's dynamics")
    sw.add_argument("--stability", choices=STABILITY_MODES, default="auto",
                    help="where to compute the stability: every point (all; the default up to 200 "
                         "points), at cold starts and jumps (changes), or nowhere (none)")
    sw.add_argument("--out", default="sweeps", metavar="DIR",
                    help="folder for STEM.csv, STEM.json, STEM.png (default ./sweeps, made if missing)")
    sw.add_argument("--stem", default=None, metavar="NAME",
                    help="file name stem (default: the configuration name, made file-safe)")
    sw.add_argument("--workers", type=positive_int(256), default=None, metavar="N",
                    help="local worker processes (default min(2, CPUs))")
    sw.add_argument("--dask", default=None, metavar="ADDRESS",
                    help="run on the Dask distributed scheduler at HOST:PORT instead (it must be "
                    "trusted like code you run: work and results travel pickled)")
    sw.add_argument("--from", dest="start_from", type=flag_number("--from"), default=None,
                    metavar="VALUE", help="start each chain at this value of the last key and "
                    "continue both ways (default: its first value)")

    de = sub.add_parser("design", help="the wing (span, tip mass, tip c.g.) that gives a wanted "
                        "sink, spin and cone")
    add_config(de)
    de.add_argument("--sink", type=flag_number("--sink"), required=True, metavar="FT_S",
                    help="sink rate wanted, ft/s")
    de.add_argument("--spin", type=flag_number("--spin"), required=True, metavar="HZ",
                    help="spin rate wanted, Hz")
    de.add_argument("--cone", type=flag_number("--cone"), required=True, metavar="DEG",
                    help="cone angle wanted, deg")
    de.add_argument("--fix", action="append", metavar="KEY=VALUE",
                    help="hold a wing variable fixed, e.g. --fix span_in=8 (repeatable; KEY one of "
                         "span_in, tip_mass_lbm, tip_cg_pct_chord)")
    de.add_argument("--bound", action="append", metavar="KEY=LO:HI",
                    help="bound a wing variable, e.g. --bound span_in=5:9 (repeatable)")
    de.add_argument("--method", choices=STEADY_METHODS, default="paper",
                    help="the steady solver of the trial wings")
    de.add_argument("--approach", choices=("newton", "matrix", "both"), default="newton",
                    help="Newton over the steady solver (default), the paper's matrix of "
                    "solutions and interpolation, or both (the matrix as a check)")
    de.add_argument("--workers", type=positive_int(256), default=None, metavar="N",
                    help="local worker processes for the matrix of solutions")

    fi = sub.add_parser("figures", help="the computed curves of the paper's Figs. 6-14 (PNG, CSV, "
                        "JSON, index.html)")
    fi.add_argument("--out", default="figures", metavar="DIR",
                    help="output folder (default ./figures, made if missing)")
    fi.add_argument("--workers", type=positive_int(256), default=None, metavar="N",
                    help="local worker processes (default min(2, CPUs))")
    fi.add_argument("--dask", default=None, metavar="ADDRESS",
                    help="run on the Dask distributed scheduler at HOST:PORT instead")
    fi.add_argument("--method", choices=STEADY_METHODS, default="paper",
                    help="the paper's iteration or Newton on MuJoCo's dynamics")
    add_json(fi)


def add_view(sub) -> None:
    v = sub.add_parser("view", help="open a recording (.rrd) in the Rerun viewer, or fly a "
                       "configuration's drop in MuJoCo's viewer (needs a display)")
    v.add_argument("file", metavar="FILE",
                   help="a recording (.rrd), a built-in configuration name or a TOML file")
    v.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a configuration key, e.g. --set wing.span_in=10.77 (repeatable)")


def add_defaults(sub) -> None:
    p = sub.add_parser("defaults", help="every configuration key: its default, unit and reason",
                       description="Every configuration key, with its default (or how it is "
                       "derived), its unit and the reason for it, as a markdown table.")
    add_json(p)
    p.set_defaults(compiles=False)


def add_dispersion(sub) -> None:
    names = ", ".join(sorted(dispersion_keys.STUDY_KEYS))
    p = sub.add_parser(
        "dispersion", help="how often a design reaches lunar rotation when its build, release "
        "and the air vary; the spread of sink, spin, cone and scan",
        description="Drops of sampled variations of a configuration (every core, or a Dask "
        "cluster): the fraction that reaches lunar rotation, the altitude it takes, the spread of "
        "the steady outputs, what drives it; CSV and Parquet of every sample, a JSON summary, "
        f"PNG plots. Keys besides the configuration's numeric ones: {names}.")
    add_config(p)
    p.add_argument("--n", type=positive_int(dispersion_keys.MAX_SAMPLES), default=64, metavar="N",
                   help="samples (default 64)")
    p.add_argument("--seed", type=whole(0, 2**63 - 1), default=0, metavar="SEED",
                   help="fixes the samples and the turbulence (default 0)")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=DIST",
                   help="a key's distribution: normal:MEAN:SD, uniform:LOW:HIGH, pct:P (nominal "
                   "+-P %%) or a number (fixed), in the key's unit, e.g. "
                   "--vary wing.tip_mass_lbm=normal:0.1065:0.002 (repeatable)")
    p.add_argument("--sampling", choices=dispersion_keys.SAMPLINGS, default="sobol",
                   help="scrambled Sobol points (default), Latin hypercube, or Saltelli's scheme "
                   "(n = N (2 D + 2); Sobol sensitivity indices)")
    p.add_argument("--release", choices=dispersion_keys.RELEASES, default="still",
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
    p.add_argument("--method", choices=dispersion_keys.METHODS, default="drop",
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
    p.add_argument("--record", type=whole(0, dispersion_keys.MAX_SAMPLES), default=None, metavar="INDEX",
                   help="also record sample INDEX's drop as a Rerun .rrd beside the results")
    p.add_argument("--out", default="dispersion", metavar="DIR",
                   help="folder of the results (default ./dispersion)")
    p.add_argument("--stem", default=None, metavar="NAME",
                   help="file-name stem (default NAME-dispersion)")
    p.set_defaults(progress=None)


__all__ = ["SERVE_FOR_S", "SERVE_PORT", "VIDEO_MODES", "VIEWER_URL", "add_defaults",
           "add_dispersion", "add_drop_flags", "add_live_flags", "add_output_flags", "add_sim",
           "add_steady", "add_studies", "add_video_flags", "add_view", "display_available",
           "headless_gl", "run", "snapshot"]
