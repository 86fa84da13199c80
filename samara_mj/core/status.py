"""Outcomes of solves and runs, as one enumeration (a ``str``: JSON writes the value).

Every result of the package (steady states, drops, designs, sweep points, dispersion samples)
carries one of these with a one-line message for a person.
"""
from __future__ import annotations

from enum import Enum


class Status(str, Enum):
    """Why a solve or run ended."""

    CONVERGED = "converged"            # a solution, checked (steady), or lunar rotation (drop)
    UNSTABLE = "unstable"              # steady states exist, none of them stable
    NO_START = "no_start"              # no lunar rotation found (no start, no root)
    MAX_ITERATIONS = "max_iterations"  # the iteration ran out
    STALLED = "stalled"                # no step reduced the residual
    SINGULAR = "singular"              # a singular Jacobian (a fold)
    SLACK_CORD = "slack_cord"          # a state with a slack cord is no lunar rotation
    NO_SPIN = "no_spin"                # the false, non-spinning solution
    ERROR = "error"                    # a solver raised (a sweep point, a sample)
    NOT_STEADY = "not_steady"          # a drop that ran out of time before lunar rotation
    DIVERGED = "diverged"              # a drop whose state blew up
    INTERRUPTED = "interrupted"        # a run stopped by a signal
    GROUND = "ground"                  # a drop that reached the ground first
    UNREACHABLE = "unreachable"        # design targets beyond what the wing can do
    OTHER_BRANCH = "other_branch"      # a design met by continuation on a state a release misses
    INACCURATE = "inaccurate"          # a matrix design outside the tolerances
    FAILED = "failed"                  # a design that found no wing

    def __str__(self) -> str:  # print the value, as JSON does
        return self.value


__all__ = ["Status"]
