"""How long a `samara` command takes as a user runs it: a fresh process each time, the compiled
kernels already in their cache.

Run by hand: ``python benchmarks/startup.py [--repeats N] [--quick]``.

Each command runs ``--repeats`` (5) times in a fresh process (the installed ``samara`` script)
from a temporary folder; the median wall time is printed. For ``samara steady`` the solve and
the stability report their own time in the JSON (``wall_s``, ``stability.wall_s``): the rest of
the process's wall time is its start (the interpreter, the imports, loading the compiled kernels
from the cache) and its exit. First, one run with an empty cache of its own times the first
command after an install, which compiles the kernels; then a run writes the user's cache if a
source changed, and is not counted. Target: a process starts in under a second (the start of
``samara steady``, and the whole of the commands that do little work). The imports behind the
start are then timed one at a time, each in a fresh interpreter, then ``import mujoco`` as a
command that draws nothing runs it (MUJOCO_GL=disable: no OpenGL context), and last what the
interpreter's teardown at exit costs, which the ``samara`` program skips (cli.run).
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import machine_line, parser  # benchmarks/_machine.py, beside this script

TARGET_S = 1.0
COMMANDS = (
    ("--version", ["--version"]),
    ("defaults", ["defaults", "--json"]),
    ("mjcf", ["mjcf", "model-5lb", "-o", "m.xml"]),
    ("steady", ["steady", "model-5lb", "--json"]),
    ("drop, 0.5 s of flight", ["drop", "model-5lb", "--duration", "0.5", "--no-rrd", "--json"]),
)

#: the imports behind a steady solve's start: the libraries, then the package's compiled
#: callback (numba loads its compiler target with the first kernel) and the steady solvers
IMPORTS = ("numpy", "mujoco", "scipy.linalg", "numba", "samara_mj.mj.callback",
           "samara_mj.steady")


def _samara() -> list[str]:
    exe = Path(sys.executable).parent / ("samara.exe" if os.name == "nt" else "samara")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "samara_mj.cli"]


def _run(argv: list[str], cwd: str, cache: str | None = None) -> tuple[float, str]:
    """(wall s, stdout) of one command in a fresh process; cache: its numba cache folder."""
    env = None if cache is None else {**os.environ, "NUMBA_CACHE_DIR": cache}
    t = time.perf_counter()
    proc = subprocess.run(_samara() + argv, cwd=cwd, capture_output=True, text=True, timeout=600,
                          env=env)
    return time.perf_counter() - t, proc.stdout


def main() -> int:
    ap = parser(__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="a few seconds: 1 repeat")
    a = ap.parse_args()
    if a.quick:
        a.repeats = 1
    print(machine_line())
    with tempfile.TemporaryDirectory() as tmp:
        # the first command after an install: an empty kernel cache of its own (not the user's)
        cold = _run(["steady", "model-5lb"], tmp, cache=str(Path(tmp) / "cache"))[0]
        print(f"first command after an install (an empty cache: it compiles the kernels) "
              f"samara steady {cold:6.1f} s")
        _run(["steady", "model-5lb"], tmp)  # the cache written if a source changed: not timed
        print(f"a fresh process per run, median of {a.repeats}")
        worst_start = 0.0
        for label, argv in COMMANDS:
            walls, work = [], []
            for _ in range(max(1, a.repeats)):
                wall, out = _run(argv, tmp)
                walls.append(wall)
                if label == "steady":
                    d = json.loads(out)
                    work.append(d["wall_s"] + d["stability"]["wall_s"])
            wall = statistics.median(walls)
            line = f"  samara {label:<24s} {wall:6.2f} s"
            if work:
                start = wall - statistics.median(work)
                worst_start = max(worst_start, start)
                line += (f"  (the solve and its stability {statistics.median(work):.2f} s, as "
                         f"reported; the process's start and exit {start:.2f} s)")
            elif label != "drop, 0.5 s of flight":
                worst_start = max(worst_start, wall)
            print(line)
    met = "met" if worst_start < TARGET_S else "NOT met"
    print(f"  longest start {worst_start:.2f} s (target: under {TARGET_S:g} s: {met})")
    print("what the start is made of: one import in a fresh interpreter, median of "
          f"{a.repeats} (each includes what it imports in turn)")
    for module, env in [(m, None) for m in IMPORTS] + [("mujoco", {"MUJOCO_GL": "disable"})]:
        code = f"import time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
        times = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                      check=True, env={**os.environ, **(env or {})}).stdout)
                 for _ in range(max(1, a.repeats))]
        label = module + (" (MUJOCO_GL=disable)" if env else "")
        print(f"  import {label:<28s} {statistics.median(times):6.2f} s")
    # what cli.run saves at the end: the interpreter's teardown (freeing every module and object)
    exits = {}
    for how, tail in (("teardown", ""), ("os._exit", "; import os; os._exit(0)")):
        runs = []
        for _ in range(max(1, a.repeats)):
            t = time.perf_counter()
            subprocess.run([sys.executable, "-c", f"import samara_mj.steady{tail}"], check=True)
            runs.append(time.perf_counter() - t)
        exits[how] = statistics.median(runs)
    print(f"  teardown after import samara_mj.steady {exits['teardown'] - exits['os._exit']:6.2f} s"
          f"  (the process {exits['teardown']:.2f} s with the interpreter's teardown, "
          f"{exits['os._exit']:.2f} s without it, as samara ends: cli.run)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
