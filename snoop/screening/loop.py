"""*Decide*: the automatic Fehlersuche (blunder search) by data snooping.

:func:`screen` adjusts, tests every unit, decides what to eliminate, re-adjusts and
repeats until nothing is significant; then it re-tests every eliminated unit against
the clean solution and puts back what is no longer significant. Every run is kept.

Strategies
  iterative  each run eliminates the one most significant unit (largest ratio of its
             statistic to its critical value), then everything is re-tested.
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
tested or eliminated: they are reported as not checkable with their MDB. An elimination
that would leave part of the block undetermined is refused (and reported). Units whose
tests cannot be told apart (|rho| >= 0.95) are named in ``ambiguous_with``.

Progress: ``screen(..., progress=callable)`` reports the phases of every adjustment,
each run's size, sigma0 and largest test, and every elimination as it is made
(records of :mod:`snoop.screening.progress`); None (the default) reports nothing.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from snoop.adjust import AdjustOptions
from snoop.problem import Elimination
from snoop.screening.danish import danish_pass
from snoop.screening.eliminate import try_eliminate, unit_correlations
from snoop.screening.engine import ExactEngine
from snoop.screening.progress import RETEST, TEST, Eliminated, Phase, run_tested, watched_build
from snoop.screening.result import Retest, RunRecord, ScreeningResult
from snoop.screening.settings import REINSTATEMENT_ROUNDS, SCHNEIDER_CANDIDATES, ScreenSettings, Strategy
from snoop.screening.testing import RunTests, UnitResult, ranked, test_all
from snoop.statistics import UNCONTROLLED, correlation_column, global_test, normal_critical


def screen(case, settings: ScreenSettings | None = None, *, build_model,
           options: AdjustOptions | None = None, progress: Callable | None = None) -> ScreeningResult:
    """Screen ``case`` for gross errors; returns the whole history and the clean result.

    ``build_model``: case -> functional model (``snoop.registry.build_model``; the
    top-level :func:`snoop.screen` passes it for you). ``progress``: called with the
    records of :mod:`snoop.screening.progress` as the screening goes on."""
    settings = (settings or ScreenSettings()).validate()
    engine = ExactEngine(case, watched_build(build_model, progress), options)
    warnings = list(engine.model.warnings)
    state = _State(engine, progress=progress)
    danish_weights = None
    if settings.strategy == Strategy.DANISH:
        # run 1 is the ordinary first adjustment; the reweighting decides its eliminations
        first = _run_record(1, engine, test_all(engine.model, engine.result, settings), settings)
        danish_weights, made = danish_pass(engine, settings)
        for e in made:
            e.run = 1
        first.eliminated = made
        state.notify(run_tested(first))
        for e in made:
            state.notify(Eliminated(1, e.label, str(e.action)))
        state.runs.append(first)
        state.eliminations.extend(made)
    _loop(state, settings, Strategy.SCHNEIDER if settings.strategy == Strategy.SCHNEIDER else Strategy.ITERATIVE)
    retests = _retest_and_reinstate(state, settings) if state.eliminations else []
    return ScreeningResult(case_name=case.name, model_type=case.model_type, settings=settings, runs=state.runs,
                           eliminations=state.eliminations, retests=retests, final_case=engine.case,
                           final_model=engine.model, final_result=engine.result, initial_case=case,
                           danish_weights=danish_weights, warnings=warnings)


@dataclass
class _State:
    """What the loop carries from run to run."""

    engine: ExactEngine
    runs: list = field(default_factory=list)
    eliminations: list = field(default_factory=list)
    progress: Callable | None = None

    @property
    def run(self) -> int:
        return self.runs[-1].run if self.runs else 0

    def notify(self, event) -> None:
        if self.progress is not None:
            self.progress(event)


def _run_record(run: int, engine, tests: RunTests, settings: ScreenSettings) -> RunRecord:
    result = engine.result
    gt = global_test(result.vtpv, result.sigma0_prior, result.redundancy, settings.alpha_global)
    rec = RunRecord(run=run, n=result.n, u=result.u, redundancy=result.redundancy, sigma0=result.sigma0,
                    vtpv=result.vtpv, global_test=gt, alpha=tests.alpha, tested=tests.tested,
                    significant=int(np.sum(tests.active & tests.significant)), largest=tests.largest(),
                    tests=tests, not_checkable=tests.not_checkable(),
                    parts=[{"part": p.index + 1, "observations": p.n, "unknowns": p.u,
                            "redundancy": p.redundancy, "sigma0": p.sigma0} for p in result.parts])
    if settings.keep_runs:
        rec.model, rec.result = engine.model, engine.result
    return rec


def _loop(state: _State, settings: ScreenSettings, strategy: Strategy, reinstated: list = ()) -> None:
    """Adjust-test-eliminate until nothing is significant (the runs go to state.runs)."""
    engine = state.engine
    first = True
    while len(state.runs) < settings.max_runs:
        state.notify(Phase(TEST))
        tests = test_all(engine.model, engine.result, settings)
        rec = _run_record(state.run + 1, engine, tests, settings)
        if first and reinstated:
            rec.reinstated = list(reinstated)
        first = False
        state.runs.append(rec)
        state.notify(run_tested(rec))
        kept = sum(1 for e in state.eliminations if not e.reinstated)
        limit_left = None if settings.max_eliminations is None else settings.max_eliminations - kept
        if limit_left is not None and limit_left <= 0:
            break
        candidates = ranked(tests.active_significant())
        if not candidates:
            break
        if strategy == Strategy.SCHNEIDER:
            chosen, waiting = _select_uncorrelated(engine.result, candidates, settings, tests.alpha)
            rec.waiting = [c.label() for c in waiting]
        else:
            chosen = candidates
        made = []
        result_of_run = engine.result
        for cand in chosen:
            if limit_left is not None and len(made) >= limit_left:
                break
            elim, refusal = try_eliminate(engine, result_of_run, tests, cand, rec.run, settings)
            if elim is None:
                rec.refused.append((cand.label(), refusal))
                continue
            made.append(elim)
            state.notify(Eliminated(rec.run, elim.label, str(elim.action)))
            if strategy != Strategy.SCHNEIDER:
                break
        if not made:
            break
        rec.eliminated = made
        state.eliminations.extend(made)


def _select_uncorrelated(result, candidates: list, settings: ScreenSettings, alpha: float) -> tuple[list, list]:
    """Schneider's rule, made objective: a significant unit is eliminated in this run
    unless (0) its ratio is below ``run_fraction`` of the run's largest (errors of a
    smaller order hide next to large ones and are decided in a later run: Schneider's
    206, 0.17 m next to 3142's 4.8 m), (a) its test is correlated (|rho| >=
    correlation_limit) with that of a larger significant one, or (b) it is no longer
    significant once the effect of the units already chosen is taken out of it: with w
    the dominant components' w-values and R their correlations,
    w_j|S = (w_j - R_jS R_SS^-1 w_S) / sqrt(1 - R_jS R_SS^-1 R_Sj), tested at the run's
    one-dimensional level. Those wait for the next run, and so do the candidates beyond
    the SCHNEIDER_CANDIDATES largest."""
    top = candidates[:SCHNEIDER_CANDIDATES]
    chosen, waiting = [], []
    cols = {}
    crit1 = normal_critical(alpha)

    def column(i):
        if i not in cols:
            cols[i] = correlation_column(result, i)
        return cols[i]

    for k, cand in enumerate(top):
        larger = top[:k]
        if larger and cand.ratio < settings.run_fraction * top[0].ratio:
            waiting.append(cand)
            continue
        if larger and np.any(unit_correlations(result, cand, larger) >= settings.correlation_limit):
            waiting.append(cand)
            continue
        if chosen:
            idx = [c.dominant_index for c in chosen]
            r_ss = np.array([[column(a)[b] for b in idx] for a in idx])
            r_js = np.array([column(a)[cand.dominant_index] for a in idx])
            w_s = np.array([c.w for c in chosen])
            coef = np.linalg.lstsq(r_ss, r_js, rcond=None)[0]
            w_cond = (cand.w - coef @ w_s) / np.sqrt(max(1.0 - r_js @ coef, UNCONTROLLED))
            if abs(w_cond) <= crit1:
                waiting.append(cand)
                continue
        chosen.append(cand)
    return chosen, waiting + candidates[SCHNEIDER_CANDIDATES:]


def _find_unit(units: list, e: Elimination) -> UnitResult | None:
    for u in units:
        if u.kind == e.kind and u.point == e.listed_point and u.group == e.group \
                and set(e.component) <= set(u.component):
            return u
    return None


def _retest_and_reinstate(state: _State, settings: ScreenSettings) -> list:
    """Re-test every eliminated unit against the clean solution (leave one out: its
    discrepancy with the cofactor P^-1 + A Qxx A'), then put back what the clean
    solution no longer rejects, or cannot test, and screen again one at a time: a unit
    that masked a smaller error elsewhere (too many eliminations in one run) comes back
    and the error it hid is found. Units eliminated again stay out for good. Returns
    the re-tests of the first clean solution."""
    engine = state.engine

    def retest_all():
        state.notify(Phase(RETEST))
        tests = test_all(engine.model, engine.result, settings, include_inactive=True)
        inactive = tests.inactive()
        return [(e, _find_unit(inactive, e)) for e in state.eliminations if not e.reinstated], tests.alpha

    found, alpha = retest_all()
    retests = [Retest(e, u, alpha) for e, u in found]
    if not settings.reinstate:
        return retests
    for _ in range(REINSTATEMENT_ROUNDS):
        back = [e for e, u in found if not e.final and (u is None or not np.isfinite(u.ratio) or u.ratio <= 1.0)]
        if not back:
            break
        put_back = engine.reinstate(back)
        if not put_back:
            break
        for e in put_back:
            e.reinstated = True
            e.reinstated_after_run = state.run
        before = len(state.eliminations)
        _loop(state, settings, Strategy.ITERATIVE, reinstated=[e.label for e in put_back])
        for e in state.eliminations[before:]:
            e.final = True           # eliminated again, or newly found: stays out
        found, alpha = retest_all()
    for rt in retests:
        rt.reinstated = rt.elimination.reinstated
    return retests
