"""Dispersion studies: how a design flies when its build, its release and the air vary.

:mod:`~samara_mj.studies.dispersion.plan` (distributions, samples, each sample's drop),
:mod:`~samara_mj.studies.dispersion.run` (the batch path here or on Dask; the steady fast path),
:mod:`~samara_mj.studies.dispersion.summary` (statistics, fractions, sensitivity) and
:mod:`~samara_mj.studies.dispersion.write` (CSV, Parquet, JSON and PNG); the names a study is
planned with are in :mod:`~samara_mj.studies.dispersion.keys`.

The package's names load with their modules on first use (scipy.stats, SALib, pyarrow and
matplotlib come with them), so reading the keys costs nothing.
"""
from __future__ import annotations

from .keys import METHODS, RELEASES, SAMPLINGS, SETTLE, STUDY_KEYS

_WHERE = {
    "PlanError": "plan", "Study": "plan", "Vary": "plan", "parse_vary": "plan", "samples": "plan",
    "DispersionResult": "run", "SampleResult": "run", "run_study": "run",
    "Summary": "summary", "summarize": "summary",
    "summary_dict": "write", "write_all": "write",
}


_loading = False  # while the modules load, the import system's own look-ups must miss


def __getattr__(name: str):
    global _loading
    if _loading or (name not in _WHERE and name not in ("plan", "plot", "run", "summary", "write")):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    _loading = True
    try:
        from . import plan, plot, run, summary, write  # the study's modules, on first use
    finally:
        _loading = False
    modules = {"plan": plan, "plot": plot, "run": run, "summary": summary, "write": write}
    return modules[name] if name in modules else getattr(modules[_WHERE[name]], name)


__all__ = ["DispersionResult", "METHODS", "PlanError", "RELEASES", "SAMPLINGS", "SETTLE",
           "STUDY_KEYS", "SampleResult", "Study", "Summary", "Vary", "parse_vary", "run_study",
           "samples", "summarize", "summary_dict", "write_all"]
