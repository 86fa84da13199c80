"""The compiled-kernel cache: what a cold cache shows while numba compiles, and what a damaged or
unwritable cache, or a home folder that does not exist, costs (samara_mj/core/numba_cache.py).

The commands run in fresh processes (``python -m samara_mj``), each on a copy of this session's
warm cache (the ``kernels`` fixture fills it), with one kernel's files damaged or removed: a
damaged file costs that kernel one recompile, not a command that fails until the cache is
deleted by hand.
"""
from __future__ import annotations

import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from samara_mj.core import numba_cache
from samara_mj.core.numba_cache import CompileProgress, DamagedCacheFile, sealed, unsealed

#: a small kernel that `samara steady` calls from Python (so it is loaded on its own)
SMALL = "walk.walk_distance-"
#: the kernels whose loss makes `samara steady` compile for several seconds
HEAVY = ("walk.family_walk-", "equations.paper_residual-", "powell.seed_trial-")
PROGRESS = re.compile(r"^samara: compiling kernels: (\d+) done \(([\w.<>]+)\), (\d+) s$")
SUMMARY = re.compile(r"^samara: compiling kernels: done, (\d+) in (\d+) s$")


def _cache() -> Path:
    return Path(os.environ["NUMBA_CACHE_DIR"])


@pytest.fixture
def cache_copy(tmp_path, kernels) -> Path:
    """A copy of the session's warm kernel cache."""
    copy = tmp_path / "cache"
    shutil.copytree(_cache(), copy)
    return copy


def _files(cache: Path, stem: str) -> list[Path]:
    """The cache files of `stem` (a steady/ kernel) that this checkout's processes load: numba
    keeps each source folder's kernels in a subfolder named by the folder's path, and two
    checkouts of the same sources share the keyed cache (each has a subfolder of its own)."""
    import hashlib

    import samara_mj.steady as steady

    folder = os.path.dirname(os.path.abspath(steady.__file__))
    mine = cache / f"{os.path.basename(folder)}_{hashlib.sha1(folder.encode()).hexdigest()}"
    found = sorted(mine.glob(f"{stem}*.nb[ic]"))
    assert found, f"no cache file of {stem} in {mine}"
    return found


def _steady(cache: Path, tmp_path: Path, *, preexec=None) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    env.pop("SAMARA_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "samara_mj", "steady", "model-5lb", "--json"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
                          preexec_fn=preexec)


def _numbers(stdout: str) -> dict:
    d = json.loads(stdout)
    return {k: d[k] for k in ("sink_rate_ft_s", "spin_rate_hz", "cone_angle_deg", "q",
                              "residual_norm")}


@pytest.fixture(scope="module")
def reference(tmp_path_factory, kernels) -> dict:
    """What `samara steady model-5lb --json` answers from the intact cache."""
    proc = _steady(_cache(), tmp_path_factory.mktemp("reference"))
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    return _numbers(proc.stdout)


# the compile display

class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _event(module: str, qualname: str):
    return SimpleNamespace(data={"dispatcher": SimpleNamespace(
        py_func=SimpleNamespace(__module__=module, __qualname__=qualname))})


def test_the_compile_display_writes_a_line_every_few_seconds_and_the_total_last():
    lines, clock = [], _Clock()
    progress = CompileProgress(lines.append, every=5.0, clock=clock)
    walk = _event("samara_mj.steady.walk", "family_walk")
    helper = _event("numba.np.arrayobj", "ol_np_empty.<locals>.impl")
    for k in range(20):  # 20 kernels of 1 s each, each compiling one of numba's helpers inside
        progress.started(walk)
        progress.started(helper)
        clock.t += 0.25
        progress.ended(helper)
        clock.t += 0.75
        progress.ended(walk)
    clock.t += 100.0  # the command runs on: not compile time
    progress.summary()
    assert all(line.endswith("\n") and line.count("\n") == 1 for line in lines)
    shown = [PROGRESS.match(line.rstrip("\n")) for line in lines[:-1]]
    assert all(shown) and len(shown) == 4, lines  # at 5, 10, 15, 20 s: never closer than 5 s
    assert [int(m.group(1)) for m in shown] == [5, 10, 15, 20]
    assert {m.group(2) for m in shown} == {"steady.walk.family_walk"}  # numba's helpers uncounted
    assert [int(m.group(3)) for m in shown] == [5, 10, 15, 20]
    assert SUMMARY.match(lines[-1].rstrip("\n")).groups() == ("20", "20")


def test_nothing_compiled_says_nothing():
    lines = []
    with numba_cache.compile_progress(lines.append) as progress:
        pass
    assert lines == [] and progress.done == 0


@pytest.mark.slow  # fresh processes, and seconds of compiling
def test_a_cold_cache_shows_what_compiles_even_when_stderr_is_not_a_terminal(cache_copy, tmp_path,
                                                                           reference):
    for stem in HEAVY:
        for f in _files(cache_copy, stem):
            f.unlink()
    proc = _steady(cache_copy, tmp_path)  # stderr is a pipe here
    assert proc.returncode == 0, proc.stderr
    assert _numbers(proc.stdout) == reference
    lines = proc.stderr.splitlines()
    assert lines and SUMMARY.match(lines[-1]), proc.stderr
    progress = [PROGRESS.match(line) for line in lines[:-1]]
    assert all(progress), proc.stderr
    done = int(SUMMARY.match(lines[-1]).group(1))
    assert done >= len(HEAVY)
    if int(SUMMARY.match(lines[-1]).group(2)) >= 2 * numba_cache.PROGRESS_S:
        assert progress, proc.stderr  # a line at least once in a compile this long
    counts = [int(m.group(1)) for m in progress]
    assert counts == sorted(counts) and all(c <= done for c in counts)
    # the kernels were kept: the next run loads them and says nothing
    again = _steady(cache_copy, tmp_path)
    assert again.returncode == 0 and again.stderr == "", again.stderr


# a damaged cache

def _garble(data: bytes) -> bytes:
    return bytes((b * 131 + 7) % 256 for b in data)


def _flip(data: bytes, at: int) -> bytes:
    out = bytearray(data)
    for i in range(at, min(at + 8, len(out))):
        out[i] ^= 0xFF
    return bytes(out)


DAMAGES = {
    "index-halved": (".nbi", lambda b: b[:len(b) // 2]),
    "index-garbled": (".nbi", _garble),
    "data-emptied": (".nbc", lambda b: b""),
    "data-halved": (".nbc", lambda b: b[:len(b) // 2]),
    "data-flipped-header": (".nbc", lambda b: _flip(b, 40)),      # LLVM aborts the process
    "data-flipped-middle": (".nbc", lambda b: _flip(b, len(b) // 2)),
    "data-flipped-end": (".nbc", lambda b: _flip(b, len(b) - 200)),
}


@pytest.mark.slow  # fresh processes
@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_a_damaged_cache_file_costs_one_recompile_and_one_line(cache_copy, tmp_path, reference,
                                                               damage):
    suffix, change = DAMAGES[damage]
    target = next(f for f in _files(cache_copy, SMALL) if f.suffix == suffix)
    target.write_bytes(change(target.read_bytes()))
    proc = _steady(cache_copy, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert _numbers(proc.stdout) == reference
    lines = [line for line in proc.stderr.splitlines() if not SUMMARY.match(line)]
    assert len(lines) == 1, proc.stderr
    assert "damaged" in lines[0] and str(cache_copy) in lines[0] and "compiled again" in lines[0]
    assert "internal error" not in proc.stderr and "Traceback" not in proc.stderr
    again = _steady(cache_copy, tmp_path)  # written afresh: loaded, nothing said
    assert again.returncode == 0 and again.stderr == "", again.stderr
    assert _numbers(again.stdout) == reference


def test_a_sealed_file_is_checked_before_it_is_read():
    body = b"\x80\x04K\x01." * 10
    assert unsealed(sealed(body), "f") == body
    for bad, why in ((b"", "empty"), (sealed(body)[:-1], "not sealed"),
                     (_flip(sealed(body), 3), "does not match")):
        with pytest.raises(DamagedCacheFile, match=why):
            unsealed(bad, "f")


def _file_size_limit(limit: int):
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past it fails (EFBIG) instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


@pytest.mark.slow  # fresh processes
def test_a_cache_that_cannot_be_written_is_one_line_and_the_command_goes_on(cache_copy, tmp_path,
                                                                          reference):
    # a write that fails as on a full disk: the file-size limit stops the kernel's data file
    for f in _files(cache_copy, SMALL):
        f.unlink()
    proc = _steady(cache_copy, tmp_path, preexec=_file_size_limit(4096))
    assert proc.returncode == 0, proc.stderr
    assert _numbers(proc.stdout) == reference
    lines = [line for line in proc.stderr.splitlines() if not SUMMARY.match(line)]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("samara: cannot write the compiled-kernel cache in "), lines
    assert str(cache_copy) in lines[0] and "File too large" in lines[0]
    assert "without keeping them" in lines[0]


# the home folder

@pytest.mark.slow  # a fresh process
def test_a_home_that_does_not_exist_is_not_created(tmp_path):
    home = tmp_path / "gone" / "home"
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "XDG_CONFIG_HOME", "MPLCONFIGDIR")}
    env.update(HOME=str(home), TMPDIR=str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    proc = subprocess.run([sys.executable, "-c", "import os, samara_mj; "
                           "print(os.environ['NUMBA_CACHE_DIR']); "
                           "print(os.environ['MPLCONFIGDIR'])"], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert not (tmp_path / "gone").exists()
    cache, mpl = (Path(line) for line in proc.stdout.split())
    assert cache.is_relative_to(tmp_path / "tmp") and mpl.is_relative_to(tmp_path / "tmp")
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "no usable home" in lines[0], proc.stderr
    assert f"HOME={home} does not exist" in lines[0] and str(cache) in lines[0]
