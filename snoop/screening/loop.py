"""*Decide*: the automatic Fehlersuche (blunder search) by data snooping.

:func:`screen` adjusts, tests every unit, decides what to eliminate, re-adjusts and
repeats until nothing is significant; then it re-tests every eliminated unit against
the clean solution and puts back what is no longer significant. Every run is kept.

Strategies
  iterative  each run eliminates the one most significant unit (largest ratio of its
             statistic to its critical value), then everything is re-tested. A run with
             many significant units that are a small share of the tested ones
             (``bulk_from``, ``bulk_share``: scattered blunders of a large block) takes
             the ones that do not see each other together (:func:`_bulk`).
  schneider  several eliminations per run, as Schneider did by hand in his run 1:
             every significant unit of the same order as the largest (ratio at least
             ``run_fraction`` = 30 % of it) that is not strongly correlated (|rho| >=
             ``correlation_limit``, default 0.3) with a larger significant one and stays
             significant once the chosen ones' effect is taken out of it.
  danish     robust reweighting (Danish method) first, then a confirming iterative
             pass; the final weight factors are reported (:mod:`snoop.screening.danish`).

Test units (``unit``)
  point      the coordinates of one point in one model (or image), or of one control
             point, tested together (F test of dimension b = 2 or 3) and eliminated as a
             whole, as Schneider did.
  component  every coordinate on its own (w or tau test).

Levels: :class:`snoop.statistics.CriticalValues` (B-method levels capped by the
family-wise Sidak level over the run's tests). MDBs always come from the B-method with
alpha0 and the power, so they stay comparable between blocks.

Safeguards. Components with redundancy number below ``min_redundancy`` (0.1) are never
tested or eliminated: they are reported as not checkable with their MDB; a hypothesis
whose mean redundancy number is below ``min_hypothesis_redundancy`` (0.01) is not
accepted. An elimination
that would leave part of the block undetermined is refused (and reported). Units whose
tests cannot be told apart (|rho| >= 0.95) are named in ``ambiguous_with``.

The decisions live in their own modules, and a run reads as the loop a
photogrammetrist would describe: adjust and test every unit
(:mod:`~snoop.screening.testing`); accept a systematic error that explains more than
single blunders (:mod:`~snoop.screening.accommodate`); else eliminate the most
significant unit, or several separated ones (:mod:`~snoop.screening.eliminate`);
repeat. Then the clean solution re-tests what went out and puts back what it no longer
rejects (:mod:`~snoop.screening.reinstate`). The edits are the engine's
(:mod:`~snoop.screening.engine`: the fast one by default, :mod:`~snoop.screening.fast`).

Progress: ``screen(..., progress=callable)`` reports the phases of every adjustment,
each run's size, sigma0 and largest test, and every elimination as it is made
(records of :mod:`snoop.screening.progress`); None (the default) reports nothing.
"""
from __future__ import annotations

from typing import Callable

from snoop.adjustment import AdjustOptions
from snoop.screening.accommodate import accommodate_in_run, cleaned_case
from snoop.screening.danish import danish_pass
from snoop.screening.eliminate import eliminate_in_run
from snoop.screening.engine import ExactEngine
from snoop.screening.fast import FastEngine
from snoop.screening.progress import TEST, Eliminated, Phase, run_tested, watched_build
from snoop.screening.reinstate import retest_and_reinstate
from snoop.screening.result import ScreeningResult
from snoop.screening.settings import ScreenSettings, Strategy
from snoop.screening.state import LoopState, run_record
from snoop.screening.testing import ranked, test_all
from snoop.variance import estimate_variance_components


def screen(case, settings: ScreenSettings | None = None, *, build_model,
           options: AdjustOptions | None = None, progress: Callable | None = None) -> ScreeningResult:
    """Screen ``case`` for gross errors; returns the whole history and the clean result.

    ``build_model``: case -> functional model (``snoop.registry.build_model``; the
    top-level :func:`snoop.screen` passes it for you). ``progress``: called with the
    records of :mod:`snoop.screening.progress` as the screening goes on."""
    settings = (settings or ScreenSettings()).for_case(case).validate()
    engine = (ExactEngine if settings.exact else FastEngine)(case, watched_build(build_model, progress), options)
    state = LoopState(engine, list(engine.model.warnings), progress=progress)
    danish_weights = None
    if settings.strategy == Strategy.DANISH:
        # run 1 is the ordinary first adjustment; the reweighting decides its eliminations
        first = run_record(1, engine, test_all(engine.model, engine.result, settings), settings)
        danish_weights, made = danish_pass(engine, settings)
        for e in made:
            e.run = 1
        first.eliminated = made
        state.notify(run_tested(first))
        for e in made:
            state.notify(Eliminated(1, e.label, str(e.action)))
        state.runs.append(first)
        state.eliminations.extend(made)
    strategy = Strategy.SCHNEIDER if settings.strategy == Strategy.SCHNEIDER else Strategy.ITERATIVE
    run_loop(state, settings, strategy)
    engine.finalize()

    def screen_again(state, reinstated):
        run_loop(state, settings, Strategy.ITERATIVE, reinstated)
        engine.finalize()

    retests = retest_and_reinstate(state, settings, screen_again) if state.eliminations else []
    variance = None
    if settings.variance_components:
        variance = estimate_variance_components(engine.model, engine.case.sigma0, options=options,
                                                x0=engine.result.x)
    return ScreeningResult(case_name=case.name, model_type=case.model_type, settings=settings, runs=state.runs,
                           eliminations=state.eliminations, retests=retests, final_case=engine.case,
                           final_model=engine.model, final_result=engine.result, initial_case=case,
                           danish_weights=danish_weights, warnings=state.warnings,
                           cleaned_case=cleaned_case(engine, state.eliminations, state.warnings),
                           variance_components=variance, judgements=state.judgements)


def run_loop(state: LoopState, settings: ScreenSettings, strategy: Strategy, reinstated: list = ()) -> None:
    """Adjust, test, decide, until nothing is significant (the runs go to ``state.runs``).

    The loop ends by itself: every run eliminates or accommodates something that stays
    out, and the rounds of putting back are bounded (REINSTATEMENT_ROUNDS)."""
    engine = state.engine
    while True:
        if settings.max_runs is not None and len(state.runs) >= settings.max_runs:
            note = f"stopped after {settings.max_runs} runs (--max-runs): the last run still had significant tests"
            if note not in state.warnings:
                state.warnings.append(note)
            return
        # adjust (the engine holds the current adjustment) and test every unit
        state.notify(Phase(TEST))
        tests = test_all(engine.model, engine.result, settings)
        rec = run_record(state.run + 1, engine, tests, settings)
        if reinstated:
            rec.reinstated, reinstated = list(reinstated), ()
        state.runs.append(rec)
        state.notify(run_tested(rec))
        limit = None if settings.max_eliminations is None else settings.max_eliminations - state.kept_out
        if limit is not None and limit <= 0:
            return
        candidates = ranked(tests.active_significant())
        # a systematic error that explains more than single blunders is accommodated first
        if accommodate_in_run(state, rec, tests, candidates, settings) is not None:
            continue
        if not candidates:
            return
        # else the most significant unit goes (several separated ones in a bulk run)
        made = eliminate_in_run(state, rec, tests, candidates, settings, strategy, limit)
        if not made:
            return
        rec.eliminated = made
        state.eliminations.extend(made)
