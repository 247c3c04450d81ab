"""*Decide* what a run eliminates: the unit(s) chosen by the strategy (one per run, the
bulk rule for scattered blunders, Schneider's rule), the action the model allows, the
units each cannot be told apart from (``ambiguous_with``), and the attempt on the
engine (refused when the block would be left undetermined)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from snoop.errors import AdjustmentError, DatumDefect
from snoop.problem import Elimination
from snoop.screening.correlations import RunCorrelations
from snoop.screening.progress import Eliminated
from snoop.screening.settings import (BULK_CANDIDATES, BULK_CORRELATION, BULK_FRACTION, SCHNEIDER_CANDIDATES,
                                      ScreenSettings, Strategy)
from snoop.screening.testing import RunTests, UnitResult
from snoop.statistics import UNCONTROLLED, BMethod, CriticalValues, Statistic, snooping_critical


def eliminate_in_run(state, rec, tests: RunTests, candidates: list, settings: ScreenSettings,
                     strategy: Strategy, limit: int | None) -> list:
    """Decide and make the eliminations of run ``rec`` (``candidates``: its significant
    units, ranked; at most ``limit`` of them): several separated units together (the
    schneider strategy, or a bulk run of the iterative one: :func:`is_bulk_run`,
    :func:`select_uncorrelated`), else the most significant unit the model lets go.
    Refusals and the units left waiting go to ``rec``; returns the eliminations made.

    The eliminations are prepared (their ambiguities, from the run's correlations)
    before any is made, and the run's adjustment is let go of then: an edit that
    changes the structure builds the next factorisation, and two are never kept."""
    engine = state.engine
    bulk = strategy != Strategy.SCHNEIDER and is_bulk_run(tests, candidates, settings, state.bulk)
    state.bulk |= bulk
    made, chosen = [], []
    if strategy == Strategy.SCHNEIDER or bulk:
        chosen, prepared, labels = _prepare_several(engine, rec, tests, candidates, settings, strategy)
        for elim, m, refusal in make_eliminations(engine, prepared, limit):
            if m is None:
                rec.refused.append((labels[id(elim)], refusal))
                continue
            made.append(m)
            state.notify(Eliminated(rec.run, m.label, str(m.action)))
    if not made and strategy != Strategy.SCHNEIDER:
        # one per run: the most significant unit the model lets go (in a bulk run whose
        # chosen units were all refused, the first of the others that can go)
        tried = {c.unit for c in chosen}
        for cand in candidates:
            if cand.unit in tried:
                continue
            elim, refusal = try_eliminate(engine, engine.result, tests, cand, rec.run, settings)
            if elim is None:
                rec.refused.append((cand.label(), refusal))
                continue
            made.append(elim)
            state.notify(Eliminated(rec.run, elim.label, str(elim.action)))
            break
    return made


def _prepare_several(engine, rec, tests: RunTests, candidates: list, settings: ScreenSettings,
                     strategy: Strategy) -> tuple[list, list, dict]:
    """The units a run eliminates together (Schneider's rule; the bulk rule with its
    limits), prepared: (chosen units, eliminations, {id(elimination): unit label}); the
    ones that wait and the refused go to ``rec``."""
    result = engine.result
    correlations = RunCorrelations(result, tests)          # this run's correlations, computed once
    rule = settings if strategy == Strategy.SCHNEIDER else \
        replace(settings, correlation_limit=BULK_CORRELATION, run_fraction=BULK_FRACTION)
    chosen, waiting = select_uncorrelated(candidates, rule, tests.alpha, correlations,
                                          SCHNEIDER_CANDIDATES if strategy == Strategy.SCHNEIDER else BULK_CANDIDATES)
    rec.waiting = [c.label() for c in waiting]
    prepared, labels = [], {}
    for cand in chosen:
        elim, refusal = prepare_elimination(engine.model, result, tests, cand, rec.run, settings, cache=correlations)
        if elim is None:
            rec.refused.append((cand.label(), refusal))
            continue
        labels[id(elim)] = cand.label()
        prepared.append(elim)
    return chosen, prepared, labels


def is_bulk_run(tests: RunTests, candidates: list, settings: ScreenSettings, after_bulk: bool = False) -> bool:
    """The iterative strategy takes several units in one run when the run has many
    significant units but they are a small share of the tested ones (``bulk_from``,
    ``bulk_share``): scattered blunders of a large block (automatic tie points bring 1 %
    and more). Those that do not see each other are eliminated together by Schneider's
    rule (:func:`select_uncorrelated`); eliminating them one per run would only repeat
    the same decisions at the cost of a run each. Once a screening has had such a run
    (``after_bulk``), the block is known to hold scattered blunders, and the rule goes
    on for the few left (two or more). When a large share is significant, one error (or
    a wrong a priori sigma) spreads through the block, and the loop goes one unit at a
    time."""
    if not settings.bulk_from or len(candidates) < (2 if after_bulk else settings.bulk_from):
        return False
    return len(candidates) <= settings.bulk_share * max(tests.tested, 1)


def select_uncorrelated(candidates: list, settings: ScreenSettings, alpha: float,
                         correlations: RunCorrelations,
                         max_candidates: int = SCHNEIDER_CANDIDATES) -> tuple[list, list]:
    """Schneider's rule, made objective: a significant unit is eliminated in this run
    unless (0) its ratio is below ``run_fraction`` of the run's largest (errors of a
    smaller order hide next to large ones and are decided in a later run: Schneider's
    206, 0.17 m next to 3142's 4.8 m), (a) its test is correlated (|rho| >=
    correlation_limit) with that of a larger significant one, or (b) it is no longer
    significant once the effect of the units already chosen is taken out of it: with w
    the dominant components' w-values and R their correlations,
    w_j|S = (w_j - R_jS R_SS^-1 w_S) / sqrt(1 - R_jS R_SS^-1 R_Sj), and the unit's ratio
    reduced in the same proportion, ratio_j |w_j|S| / |w_j|, is at most 1 (for a
    one-dimensional w-test: |w_j|S| at most the run's critical value; a 2-D unit is
    judged by its own test, not its dominant component's). Those wait for the next run,
    and so do the candidates beyond the ``max_candidates`` largest (SCHNEIDER_CANDIDATES for
    the schneider strategy, BULK_CANDIDATES for the bulk rule). ``correlations``: the
    run's (:class:`snoop.screening.correlations.RunCorrelations`)."""
    top = candidates[:max_candidates]
    chosen, waiting = [], []
    crit1 = snooping_critical(1, Statistic.W, CriticalValues(BMethod(alpha0=alpha), None, 1))
    correlations.prefetch([c for c in top if c.ratio >= settings.run_fraction * top[0].ratio])

    for k, cand in enumerate(top):
        larger = top[:k]
        if larger and cand.ratio < settings.run_fraction * top[0].ratio:
            waiting.append(cand)
            continue
        if larger and np.any(correlations.with_units(cand, larger) >= settings.correlation_limit):
            waiting.append(cand)
            continue
        if chosen:
            idx = [c.dominant_index for c in chosen]
            r_ss = correlations.among(idx, idx)
            r_js = correlations.among(idx, [cand.dominant_index])[:, 0]
            w_s = np.array([c.w for c in chosen])
            coef = np.linalg.lstsq(r_ss, r_js, rcond=None)[0]
            w_cond = (cand.w - coef @ w_s) / np.sqrt(max(1.0 - r_js @ coef, UNCONTROLLED))
            # the unit's own test, reduced as its dominant component's w is: a 2-D unit
            # is significant with a dominant |w| below the one-dimensional critical value
            ratio_cond = cand.ratio * abs(w_cond) / abs(cand.w) if cand.w else abs(w_cond) / crit1
            if ratio_cond <= 1.0:
                waiting.append(cand)
                continue
        chosen.append(cand)
    return chosen, waiting + candidates[max_candidates:]


def _ambiguous(result, chosen: UnitResult, tests: RunTests, limit: float,
               cache: RunCorrelations | None = None) -> list:
    """The active units whose tests cannot be told apart from ``chosen``'s (|rho| >= limit),
    in the canonical order of units (not the order of the input rows)."""
    rho = (cache or RunCorrelations(result, tests)).unit_maxima(chosen)
    sel = np.flatnonzero(tests.active & (rho >= limit) & (np.arange(len(tests)) != chosen.unit))
    return [{**tests.row(k).describe(), "rho": float(rho[k])} for k in sorted(map(int, sel), key=tests.sort_key)]


def _elimination(model, unit: UnitResult, run: int, ambiguous: list, reason: str = "") -> Elimination | None:
    action = model.elimination_action(unit.kind, unit.group, unit.point, unit.component)
    if action is None:
        return None
    return Elimination(kind=unit.kind, group=unit.group,
                       point=unit.point, component=unit.component, action=action, statistic=unit.statistic,
                       critical=unit.critical, ratio=unit.ratio, w=unit.w, tau=unit.tau,
                       redundancy_number=unit.redundancy_number, nabla=unit.nabla, mdb=unit.mdb,
                       dominant_component=unit.dominant, run=run, ambiguous_with=ambiguous, reason=reason)


def prepare_elimination(model, result, tests: RunTests, unit: UnitResult, run: int, settings: ScreenSettings,
                        reason: str = "", cache: RunCorrelations | None = None) -> tuple[Elimination | None, str | None]:
    """The record of eliminating ``unit`` (tested in ``tests`` of adjustment ``result``)
    before it is made: (elimination, None), or (None, why the model does not allow it)."""
    elim = _elimination(model, unit, run, _ambiguous(result, unit, tests, settings.ambiguity_limit, cache), reason)
    if elim is None:
        return None, "this kind of observation cannot be eliminated"
    return elim, None


def make_elimination(engine, elim: Elimination) -> tuple[Elimination | None, str | None]:
    """Make ``elim`` on the engine if the block stays determined: (as made, None) or
    (None, why it was refused; nothing changed)."""
    try:
        return engine.eliminate(elim), None
    except DatumDefect as exc:
        return None, f"would leave the block undetermined: {exc}"
    except AdjustmentError as exc:
        return None, f"the adjustment fails without it: {exc}"


def make_eliminations(engine, elims: list, limit: int | None = None) -> list:
    """Make several eliminations of one run, at most ``limit`` of them: (elimination,
    as made or None, refusal) for each one tried. All at once (one edit of the engine)
    when the block stays determined with all of them; else one by one, each refused
    that would leave the block undetermined given the ones before it (what one by one
    gives anyway)."""
    take = elims if limit is None else elims[:limit]
    if len(take) > 1:
        made = engine.eliminate_together(take)
        if made is not None:
            return [(e, m, None) for e, m in zip(take, made)]
    out, count = [], 0
    for e in elims:
        if limit is not None and count >= limit:
            break
        m, refusal = make_elimination(engine, e)
        count += m is not None
        out.append((e, m, refusal))
    return out


def try_eliminate(engine, result, tests: RunTests, unit: UnitResult, run: int, settings: ScreenSettings,
                  reason: str = "", cache: RunCorrelations | None = None) -> tuple[Elimination | None, str | None]:
    """Eliminate ``unit`` (tested in ``tests`` of adjustment ``result``) if the model
    allows it and the block stays determined; returns (the elimination as made, None)
    or (None, why it was refused). The run's adjustment is let go of before the edit
    (an edit that rebuilds makes the next factorisation; the caller's reference is the
    only other one)."""
    elim, refusal = prepare_elimination(engine.model, result, tests, unit, run, settings, reason, cache)
    del result, cache
    if elim is None:
        return None, refusal
    return make_elimination(engine, elim)
