"""Dispersion studies: how a design flies when its build, its release and the air vary.

:mod:`~samara_mj.studies.dispersion.plan` (distributions, samples, each sample's drop),
:mod:`~samara_mj.studies.dispersion.run` (the batch path here or on Dask; the steady fast path),
:mod:`~samara_mj.studies.dispersion.summary` (statistics, fractions, sensitivity) and
:mod:`~samara_mj.studies.dispersion.write` (CSV, Parquet, JSON and PNG).
"""
from .plan import (RELEASES, SAMPLINGS, SETTLE, STUDY_KEYS, PlanError, Study, Vary, parse_vary,
                   samples)
from .run import METHODS, DispersionResult, SampleResult, run_study
from .summary import Summary, summarize
from .write import summary_dict, write_all

__all__ = ["DispersionResult", "METHODS", "PlanError", "RELEASES", "SAMPLINGS", "SETTLE",
           "STUDY_KEYS", "SampleResult", "Study", "Summary", "Vary", "parse_vary", "run_study",
           "samples", "summarize", "summary_dict", "write_all"]
