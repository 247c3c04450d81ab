"""Progress of one screening, for whoever shows it (the command line's live line).

:func:`snoop.screening.screen` takes ``progress=callable`` and calls it with small,
picklable records while it works; nothing here knows how they are shown:

``Phase(name)``        the next adjustment starts a phase: "build" (the functional model),
                       "adjust" (Gauss-Newton: normal equations, factorisation, selected
                       inverse), "test" (every unit of the run), "retest" (the eliminated
                       units against the clean solution)
``RunTested(...)``     a run is adjusted and tested: its size, sigma0, the largest test
``Eliminated(...)``    the run eliminated one unit (several per run: schneider)

A run is decided when the next "test" phase starts, or when :func:`screen` returns.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

BUILD, ADJUST, TEST, RETEST = "build", "adjust", "test", "retest"


@dataclass(frozen=True)
class Phase:
    name: str                     # BUILD, ADJUST, TEST or RETEST


@dataclass(frozen=True)
class RunTested:
    run: int
    n: int
    redundancy: int
    sigma0: float
    largest: str | None           # label of the largest test, None when nothing was tested
    ratio: float | None           # its statistic / critical value
    significant: int


@dataclass(frozen=True)
class Eliminated:
    run: int
    label: str
    action: str


def watched_build(build_model: Callable, progress: Callable | None) -> Callable:
    """``build_model`` that reports the build and the adjustment that follows it (the
    engine adjusts every model it builds)."""
    if progress is None:
        return build_model

    def build(case):
        progress(Phase(BUILD))
        model = build_model(case)
        progress(Phase(ADJUST))
        return model
    return build


def run_tested(rec) -> RunTested:
    """The record of a :class:`snoop.screening.result.RunRecord`."""
    top = rec.largest
    return RunTested(rec.run, rec.n, rec.redundancy, float(rec.sigma0), None if top is None else top.label(),
                     None if top is None else float(top.ratio), int(rec.significant))
