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

Progress: ``screen(..., progress=callable)`` reports the phases of every adjustment,
each run's size, sigma0 and largest test, and every elimination as it is made
(records of :mod:`snoop.screening.progress`); None (the default) reports nothing.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from snoop.adjust import AdjustOptions
from snoop.errors import AdjustmentError, DatumDefect
from snoop.problem import Action, Elimination, HypothesisKind
from snoop.screening.danish import danish_pass
from snoop.screening.eliminate import RunCorrelations, make_eliminations, prepare_elimination, try_eliminate
from snoop.screening.engine import ExactEngine
from snoop.screening.fast import FastEngine
from snoop.screening.hypotheses import (best_member, break_ties, conditional_ratio, retest_accommodated,
                                        rivals, test_hypotheses)
from snoop.screening.progress import RETEST, TEST, Eliminated, Phase, run_tested, watched_build
from snoop.screening.result import Retest, RunRecord, ScreeningResult
from snoop.screening.settings import (BULK_CANDIDATES, BULK_CORRELATION, BULK_FRACTION, REINSTATEMENT_ROUNDS,
                                     SCHNEIDER_CANDIDATES, ScreenSettings, Strategy)
from snoop.screening.testing import RunTests, UnitResult, ranked, test_all
from snoop.statistics import (UNCONTROLLED, CriticalValues, Statistic, discrepancy_cofactor,
                              global_test, normal_critical, observation_statistics)
from snoop.variance import estimate_variance_components


def screen(case, settings: ScreenSettings | None = None, *, build_model,
           options: AdjustOptions | None = None, progress: Callable | None = None) -> ScreeningResult:
    """Screen ``case`` for gross errors; returns the whole history and the clean result.

    ``build_model``: case -> functional model (``snoop.registry.build_model``; the
    top-level :func:`snoop.screen` passes it for you). ``progress``: called with the
    records of :mod:`snoop.screening.progress` as the screening goes on."""
    settings = (settings or ScreenSettings()).validate()
    engine = (ExactEngine if settings.exact else FastEngine)(case, watched_build(build_model, progress), options)
    warnings = list(engine.model.warnings)
    state = _State(engine, warnings, progress=progress)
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
    engine.finalize()
    retests = _retest_and_reinstate(state, settings) if state.eliminations else []
    variance = None
    if settings.variance_components:
        variance = estimate_variance_components(engine.model, engine.case.sigma0, options=options,
                                                x0=engine.result.x)
    return ScreeningResult(case_name=case.name, model_type=case.model_type, settings=settings, runs=state.runs,
                           eliminations=state.eliminations, retests=retests, final_case=engine.case,
                           final_model=engine.model, final_result=engine.result, initial_case=case,
                           danish_weights=danish_weights, warnings=warnings,
                           cleaned_case=_cleaned_case(engine, state, warnings), variance_components=variance)


JOINT_TEST_ENTRIES = 20_000_000   # re-test: the correlations of the units put back, while u x m stays below


@dataclass
class _State:
    """What the loop carries from run to run."""

    engine: ExactEngine | FastEngine
    warnings: list = field(default_factory=list)
    runs: list = field(default_factory=list)
    eliminations: list = field(default_factory=list)
    refused_hypotheses: set = field(default_factory=set)   # keys whose accommodation failed
    hypothesis_memo: dict = field(default_factory=dict)    # hypotheses tested before (test_hypotheses)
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
                    tests=tests if settings.keep_runs else None, not_checkable=tests.not_checkable(),
                    parts=[{"part": p.index + 1, "observations": p.n, "unknowns": p.u,
                            "redundancy": p.redundancy, "sigma0": p.sigma0} for p in result.parts])
    if settings.keep_runs:
        # a persistent model changes with later edits: the run keeps a copy of its state
        rec.model = engine.snapshot_model()
        rec.result = result if rec.model is engine.model else replace(result, model=rec.model)
    return rec


def _loop(state: _State, settings: ScreenSettings, strategy: Strategy, reinstated: list = ()) -> None:
    """Adjust-test-eliminate until nothing is significant (the runs go to state.runs)."""
    engine = state.engine
    first = True
    # the loop ends by itself: every run eliminates (or accommodates) something that stays
    # out, and the reinstatement passes are bounded (REINSTATEMENT_ROUNDS)
    while True:
        if settings.max_runs is not None and len(state.runs) >= settings.max_runs:
            note = f"stopped after {settings.max_runs} runs (--max-runs): the last run still had significant tests"
            if note not in state.warnings:
                state.warnings.append(note)
            break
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
        elim = None
        for hypothesis in _winning_hypotheses(engine, tests, settings, rec, candidates, state.refused_hypotheses,
                                              state.hypothesis_memo):
            elim, refusal = _accommodate(engine, hypothesis, rec.run)
            if elim is not None:
                break
            # it would leave the block undetermined (a second corner of a four-corner
            # datum): not tried again in this screening
            state.refused_hypotheses.add(hypothesis.hypothesis.key)
            rec.refused.append((f"{hypothesis.label} ({hypothesis.hypothesis.kind})", refusal))
        if elim is not None:
            rec.eliminated = [elim]
            state.eliminations.append(elim)
            state.notify(Eliminated(rec.run, elim.label, str(elim.action)))
            continue
        if not candidates:
            break
        rho_cache = RunCorrelations(engine.result, tests)      # this run's correlations, computed once
        several = strategy == Strategy.SCHNEIDER or _bulk(tests, candidates, settings)
        if several:
            rule = settings if strategy == Strategy.SCHNEIDER else \
                replace(settings, correlation_limit=BULK_CORRELATION, run_fraction=BULK_FRACTION)
            chosen, waiting = _select_uncorrelated(
                candidates, rule, tests.alpha, rho_cache,
                SCHNEIDER_CANDIDATES if strategy == Strategy.SCHNEIDER else BULK_CANDIDATES)
            rec.waiting = [c.label() for c in waiting]
        made = []
        result_of_run = engine.result
        if several:
            prepared, labels = [], {}
            for cand in chosen:
                elim, refusal = prepare_elimination(engine.model, result_of_run, tests, cand, rec.run, settings,
                                                    cache=rho_cache)
                if elim is None:
                    rec.refused.append((cand.label(), refusal))
                    continue
                labels[id(elim)] = cand.label()
                prepared.append(elim)
            for elim, m, refusal in make_eliminations(engine, prepared, limit_left):
                if m is None:
                    rec.refused.append((labels[id(elim)], refusal))
                    continue
                made.append(m)
                state.notify(Eliminated(rec.run, m.label, str(m.action)))
        if not made and strategy != Strategy.SCHNEIDER:
            # one per run: the most significant unit the model lets go (in a bulk run whose
            # chosen units were all refused, the first of the others that can go)
            tried = {c.unit for c in chosen} if several else set()
            for cand in candidates:
                if cand.unit in tried:
                    continue
                elim, refusal = try_eliminate(engine, result_of_run, tests, cand, rec.run, settings, cache=rho_cache)
                if elim is None:
                    rec.refused.append((cand.label(), refusal))
                    continue
                made.append(elim)
                state.notify(Eliminated(rec.run, elim.label, str(elim.action)))
                break
        if not made:
            break
        rec.eliminated = made
        state.eliminations.extend(made)


def _bulk(tests: RunTests, candidates: list, settings: ScreenSettings) -> bool:
    """The iterative strategy takes several units in one run when the run has many
    significant units but they are a small share of the tested ones (``bulk_from``,
    ``bulk_share``): scattered blunders of a large block (automatic tie points bring 1 %
    and more). Those that do not see each other are eliminated together by Schneider's
    rule (:func:`_select_uncorrelated`); eliminating them one per run would only repeat
    the same decisions at the cost of a run each. When a large share is significant,
    one error (or a wrong a priori sigma) spreads through the block, and the loop goes
    one unit at a time."""
    if not settings.bulk_from or len(candidates) < settings.bulk_from:
        return False
    return len(candidates) <= settings.bulk_share * max(tests.tested, 1)


def _winning_hypotheses(engine, tests, settings: ScreenSettings, rec: RunRecord, candidates: list,
                        refused=frozenset(), memo: dict | None = None) -> list:
    """The tested hypotheses that explain more than any single unit, best first: ratio
    above 1 and above the largest single ratio, and still significant given a blunder in
    its most suspicious member, and given one in the run's largest unit (each alone,
    :func:`conditional_ratio`).
    Hypotheses in ``refused`` are not tested. The run records every hypothesis tested."""
    if not settings.hypotheses:
        return []
    stats = observation_statistics(engine.result, settings.bmethod())
    to_beat = candidates[0].ratio if candidates else 0.0
    tested = break_ties(test_hypotheses(engine.model, engine.result, settings, tests, stats, to_beat, refused, memo))
    rec.hypotheses = [{"kind": t.hypothesis.kind, "label": t.label, "dimension": t.hypothesis.dimension,
                       "statistic": t.statistic, "critical": t.critical, "ratio": t.ratio,
                       "redundancy_number": t.redundancy_number, "mean_redundancy": t.mean_redundancy}
                      for t in tested]
    out = []
    for best, record in zip(tested, rec.hypotheses):
        if not best.significant or (candidates and candidates[0].ratio >= best.ratio):
            break                         # a single unit explains as much: it goes first
        if not best.mean_redundancy >= settings.min_hypothesis_redundancy:
            # the adjustment absorbs nearly all of it (a shift of a whole image is mostly
            # its orientation's): like a unit below min_redundancy, it is not checkable;
            # what it stands for is left to the single units
            record["not_checkable"] = True
            continue
        # no single blunder explains it: neither its most suspicious member, nor the
        # run's largest unit (which would go first)
        alternatives = list(dict.fromkeys(k for k in (best_member(best, tests),
                                                      candidates[0].unit if candidates else None)
                                          if k is not None))
        ratios = [conditional_ratio(best, engine.result, settings, tests, k) for k in alternatives]
        ratio = min(ratios, default=best.ratio)
        record["given_blunder"] = [{"unit": tests.row(k).label(), "ratio": r} for k, r in zip(alternatives, ratios)]
        if np.isfinite(ratio) and ratio > 1.0:
            best.rivals = rivals(best, tested)
            out.append(best)
        # else: single blunders in its members explain it
    return out


def _accommodate(engine, test, run: int) -> tuple[Elimination | None, str | None]:
    """Accept a hypothesis: made as its ordinary edit where it has one (a fixed control
    point becomes a check point), else its parameters join the model; the record of the
    history, or (None, why it was refused)."""
    h = test.hypothesis
    obs = engine.model.observations
    members = sorted({obs.label(int(i)) for i in h.rows if obs.active[int(i)]})
    edit = None
    try:
        if h.elimination is not None:
            edit = engine.eliminate(replace(h.elimination, run=run))
        else:
            engine.accommodate(h)
    except DatumDefect as exc:
        return None, f"would leave the block undetermined: {exc}"
    except AdjustmentError as exc:
        return None, f"the adjustment fails with it: {exc}"
    return Elimination(kind=HypothesisKind.HYPOTHESIS, group=h.kind, point=h.label, component="+".join(h.names),
                       action=edit.action if edit is not None else Action.ACCOMMODATE,
                       statistic=test.statistic, critical=test.critical, ratio=test.ratio, run=run, edit=edit,
                       ambiguous_with=[{"kind": "hypothesis", "group": r["kind"], "point": r["label"],
                                        "component": "", "rho": r["rho"]} for r in test.rivals],
                       hypothesis={"type": h.kind, "label": h.label, "parameters": list(h.names), "unit": h.unit,
                                   "display": list(h.display), "redundancy_number": test.redundancy_number,
                                   "accommodated_as": "parameters" if edit is None else edit.label,
                                   "estimate": test.estimate.tolist(), "sigma": test.sigma.tolist(),
                                   "estimate_when_accepted": test.estimate.tolist(),
                                   "sigma_when_accepted": test.sigma.tolist(),
                                   "observations": int(np.sum(obs.active[np.asarray(h.rows, np.int64)])),
                                   "members": members,
                                   "rivals": test.rivals}), None


def _select_uncorrelated(candidates: list, settings: ScreenSettings, alpha: float,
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
    run's (:class:`snoop.screening.eliminate.RunCorrelations`)."""
    top = candidates[:max_candidates]
    chosen, waiting = [], []
    crit1 = normal_critical(alpha)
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


def _find_unit(units: list, e: Elimination) -> UnitResult | None:
    for u in units:
        if u.kind == e.kind and u.point == e.listed_point and u.group == e.group \
                and set(e.component) <= set(u.component):
            return u
    return None


def _cleaned_case(engine, state: _State, warnings: list):
    """The final case with the accommodated systematic errors taken out of its data
    (the model's ``corrected_case``): what ``--clean-out`` writes."""
    case = engine.case
    accepted = {h.key: h for h in getattr(engine.model, "accepted", [])}
    for e in state.eliminations:
        if e.reinstated or e.kind != HypothesisKind.HYPOTHESIS or e.edit is not None:
            continue                 # an edit (a freed control point) is in the case already
        h = accepted.get(_hypothesis_key(e))
        corrected = None if h is None else engine.model.corrected_case(case, h, np.asarray(e.hypothesis["estimate"]))
        if corrected is None:
            warnings.append(f"cleaned case: {e.hypothesis['label']} ({e.hypothesis['type']}) cannot be written "
                            f"into the data; the cleaned case still contains it")
            continue
        case = corrected
    return case


def _edit_retest(result, inactive: list, e: Elimination):
    """The clean re-test of a hypothesis made as an edit: the leave-out test of the
    edit's unit (a freed control point: its given coordinates against the adjusted
    ones), with the discrepancies as the estimate (true = given + estimate)."""
    u = _find_unit(inactive, e.edit)
    if u is None:
        return None
    rows = np.asarray(u.members, np.int64)
    s0 = result.sigma0 if np.isfinite(result.sigma0) else result.sigma0_prior
    return replace(u, estimate=result.v[rows].copy(),
                   estimate_sigma=s0 * np.sqrt(np.maximum(result.qvv_pairs(rows, rows), 0.0)))


def _hypothesis_key(e: Elimination) -> tuple:
    return (e.hypothesis["type"], e.hypothesis["label"])


def _retest_and_reinstate(state: _State, settings: ScreenSettings) -> list:
    """Re-test every eliminated unit against the clean solution (leave one out: its
    discrepancy with the cofactor P^-1 + A Qxx A'), and every accommodated hypothesis
    (its estimate against its cofactor); then put back what the clean solution no
    longer rejects, or cannot test, and screen again: a unit that masked a smaller error
    elsewhere (too many eliminations in one run) comes back and the error it hid is
    found. Units that depend on each other (their discrepancies correlated, or the rays
    of one point) are put back only as a group whose joint test passes: rays that are
    each unremarkable but together wrong (a bad control point) stay out, instead of
    coming back together and leaving again one by one. Units eliminated again stay out
    for good. Returns the re-tests of the first clean solution."""
    engine = state.engine

    def retest_all():
        state.notify(Phase(RETEST))
        tests = test_all(engine.model, engine.result, settings, include_inactive=True)
        inactive = tests.inactive()
        hyp = retest_accommodated(engine.model, engine.result, settings, tests.tested)
        found = []
        for e in state.eliminations:
            if e.reinstated:
                continue
            if e.kind == HypothesisKind.HYPOTHESIS:
                u = hyp.get(_hypothesis_key(e)) if e.edit is None else _edit_retest(engine.result, inactive, e)
                if u is not None:
                    e.hypothesis["estimate"] = u.estimate.tolist()
                    e.hypothesis["sigma"] = u.estimate_sigma.tolist()
                found.append((e, u))
            else:
                found.append((e, _find_unit(inactive, e)))
        return found, tests

    found, tests = retest_all()
    retests = [Retest(e, u, tests.alpha) for e, u in found]
    by_elimination = {id(rt.elimination): rt for rt in retests}
    if not settings.reinstate:
        return retests
    for _ in range(REINSTATEMENT_ROUNDS):
        back = [(e, u) for e, u in found if not e.final and (u is None or not np.isfinite(u.ratio) or u.ratio <= 1.0)]
        if not back:
            break
        released = []
        for e, _u in back:
            if e.kind == HypothesisKind.HYPOTHESIS and e.edit is not None:
                if engine.reinstate([e.edit]):
                    released.append(e)
            elif e.kind == HypothesisKind.HYPOTHESIS:
                h = next(h for h in engine.model.accepted if h.key == _hypothesis_key(e))
                engine.release(h)
                released.append(e)
        singles, held = _dependent_groups(engine.result, [(e, u) for e, u in back
                                                          if e.kind != HypothesisKind.HYPOTHESIS],
                                          settings, tests.tested)
        for group, joint in held:
            for e in group:
                if id(e) in by_elimination and by_elimination[id(e)].joint is None:
                    by_elimination[id(e)].joint = joint
        put_back = released + (engine.reinstate(singles) if singles else [])
        if not put_back:
            break
        for e in put_back:
            e.reinstated = True
            e.reinstated_after_run = state.run
        before = len(state.eliminations)
        _loop(state, settings, Strategy.ITERATIVE, reinstated=[e.label for e in put_back])
        engine.finalize()
        for e in state.eliminations[before:]:
            e.final = True           # eliminated again, or newly found: stays out
        found, tests = retest_all()
    for rt in retests:
        rt.reinstated = rt.elimination.reinstated
    return retests


def _dependent_groups(result, back: list, settings: ScreenSettings, tested: int) -> tuple[list, list]:
    """Split the units the clean solution no longer rejects (``back``: (elimination,
    UnitResult or None)) into those put back and the groups held out. Two units depend
    on each other when they are the same point (rays of one point in several images)
    or their discrepancies correlate by at least ``correlation_limit``; a group of
    dependent units is tested as a whole (T = d' K^-1 d / (m sigma0^2), K the cofactor
    of its m discrepancies, at the run's family-wise level for dimension m) and put
    back only when that test passes. Units the clean solution cannot test come back
    one point at a time. Returns (eliminations to put back, [(group, joint-test
    record)] held out)."""
    testable = [(e, u) for e, u in back if u is not None and len(u.members)]
    # units the clean solution cannot test (a point left with too few rays): the rays
    # of one point come back together, one point per round
    untestable = [e for e, u in back if not (u is not None and len(u.members))]
    out = [e for e in untestable if e.listed_point == untestable[0].listed_point] if untestable else []
    if len(testable) < 2:
        return out + [e for e, _ in testable], []
    rows = np.concatenate([np.asarray(u.members, np.int64) for _, u in testable])
    owner = np.concatenate([np.full(len(u.members), k) for k, (_, u) in enumerate(testable)])
    parent = list(range(len(testable)))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    by_point = {}
    for k, (e, _u) in enumerate(testable):
        by_point.setdefault(e.listed_point, []).append(k)
    for ks in by_point.values():
        for k in ks[1:]:
            parent[find(k)] = find(ks[0])
    cofactor = None
    if len(rows) * result.u <= JOINT_TEST_ENTRIES:
        cofactor = discrepancy_cofactor(result, rows)
        d = np.sqrt(np.diag(cofactor))
        rho = np.abs(cofactor / np.outer(d, d))
        a, b = np.nonzero(np.triu(rho >= settings.correlation_limit, 1))
        for i, j in zip(owner[a], owner[b]):
            if i != j:
                parent[find(int(i))] = find(int(j))
    groups = {}
    for k in range(len(testable)):
        groups.setdefault(find(k), []).append(k)
    levels = CriticalValues(settings.bmethod(), settings.familywise, tested)
    held = []
    for ks in groups.values():
        if len(ks) == 1:
            out.append(testable[ks[0]][0])
            continue
        sel = np.flatnonzero(np.isin(owner, ks))
        k_g = cofactor[np.ix_(sel, sel)] if cofactor is not None else discrepancy_cofactor(result, rows[sel])
        joint = _joint_test(result, rows[sel], k_g, settings, levels)
        members = [testable[k][0] for k in ks]
        if joint is not None and joint["significant"]:
            joint["members"] = [e.label for e in members]
            held.append((members, joint))
        else:
            out.extend(members)
    return out, held


def _joint_test(result, rows, cofactor, settings: ScreenSettings, levels) -> dict | None:
    """The joint leave-out test of the discrepancies ``rows`` (cofactor ``cofactor``)."""
    m = len(rows)
    d = result.v[rows]
    try:
        quad = float(d @ np.linalg.solve(cofactor, d))
    except np.linalg.LinAlgError:
        return None
    if settings.test == Statistic.W:
        stat, crit = np.sqrt(max(quad / (m * result.sigma0_prior ** 2), 0.0)), levels.critical_w(m)
    else:
        s2 = float(result.sigma0_of_observation()[rows[0]]) ** 2
        f = int(result.redundancy_of_observation()[rows[0]])
        if not (np.isfinite(s2) and s2 > 0 and f > 0):
            return None
        stat, crit = np.sqrt(max(quad / m / s2, 0.0)), levels.critical_f(m, f)
    return {"observations": m, "statistic": float(stat), "critical": float(crit), "ratio": float(stat / crit),
            "significant": bool(stat > crit)}
