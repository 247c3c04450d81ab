"""What the screening loop carries from run to run (:class:`LoopState`), and the record
of one run (:func:`run_record`). The decisions (:mod:`~snoop.screening.eliminate`,
:mod:`~snoop.screening.accommodate`, :mod:`~snoop.screening.reinstate`) read and extend it."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from snoop.screening.engine import Engine
from snoop.screening.result import RunRecord
from snoop.screening.settings import ScreenSettings
from snoop.screening.testing import RunTests
from snoop.statistics import global_test


@dataclass
class LoopState:
    """The engine (the current case, model and adjustment), the runs and eliminations
    so far, and what the decisions remember between runs."""

    engine: Engine
    warnings: list = field(default_factory=list)
    runs: list = field(default_factory=list)               # RunRecord, in order
    eliminations: list = field(default_factory=list)       # Elimination, in order (reinstated ones flagged)
    judgements: list = field(default_factory=list)         # reinstate.Judgement of units put back tentatively
    refused_hypotheses: set = field(default_factory=set)   # keys whose accommodation failed
    hypothesis_memo: dict = field(default_factory=dict)    # hypotheses tested before (test_hypotheses)
    bulk: bool = False                                     # a bulk run has been made (eliminate.is_bulk_run)
    progress: Callable | None = None

    @property
    def run(self) -> int:
        """The number of the last run (0 before the first)."""
        return self.runs[-1].run if self.runs else 0

    @property
    def kept_out(self) -> int:
        return sum(1 for e in self.eliminations if not e.reinstated)

    def notify(self, event) -> None:
        if self.progress is not None:
            self.progress(event)


def run_record(run: int, engine: Engine, tests: RunTests, settings: ScreenSettings) -> RunRecord:
    """The record of run ``run``: the engine's current adjustment and its ``tests``."""
    result = engine.result
    gt = global_test(result.vtpv, result.sigma0_prior, result.redundancy, settings.alpha_global)
    rec = RunRecord(run=run, n=result.n, u=result.u, redundancy=result.redundancy, sigma0=result.sigma0,
                    vtpv=result.vtpv, global_test=gt, alpha=tests.alpha, tested=tests.tested,
                    significant=int(np.sum(tests.active & tests.significant)), largest=tests.largest(),
                    tests=tests if settings.keep_runs else None, not_checkable=tests.not_checkable(),
                    parts=[{"part": p.index + 1, "observations": p.n, "unknowns": p.u,
                            "redundancy": p.redundancy, "sigma0": p.sigma0} for p in result.parts])
    if settings.keep_runs:
        # a persistent model changes with later edits: the run keeps a copy of its state
        rec.model = engine.snapshot_model()
        rec.result = result if rec.model is engine.model else replace(result, model=rec.model)
    return rec
