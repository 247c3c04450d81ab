"""*Decide* what comes back: every eliminated unit and accommodated hypothesis re-tested
against the clean solution, and put back when the clean solution no longer rejects it.

The re-test of an eliminated unit is its leave-one-out test (its discrepancies with
the cofactor P^-1 + A Qxx A'); of an accommodated hypothesis, its estimate against its
cofactor block of Qxx. What passes comes back, and the loop screens again: a unit that
masked a smaller error elsewhere (too many eliminations in one run) comes back and the
error it hid is found. Two refinements:

- Units that depend on each other (the rays of one point, correlated discrepancies)
  come back only as a group whose joint test passes (:func:`dependent_groups`): rays
  that are each unremarkable but together show a wrong control point stay out.
- Units the clean solution cannot test (a ray of a two-ray point: with it out the
  point has one ray) are judged all in one step (:func:`judge_untestable`): put back
  together tentatively, one edit, and tested there as a run would test them; those
  the bulk rule would eliminate in that run go out again for good, the others stay
  back. The loop then screens again only when something came back. (Before, they came back one point per round, each costing a clean run and the
  run that eliminated it again with the same ratio.)

Units eliminated again stay out for good. The history keeps every judgement
(:class:`Judgement`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from snoop.problem import Elimination, HypothesisKind
from snoop.screening.correlations import RunCorrelations
from snoop.screening.eliminate import make_eliminations, select_uncorrelated
from snoop.screening.hypotheses import retest_accommodated
from snoop.screening.progress import RETEST, Phase
from snoop.screening.result import Retest
from snoop.screening.settings import (BULK_CANDIDATES, BULK_CORRELATION, BULK_FRACTION, REINSTATEMENT_ROUNDS,
                                      ScreenSettings)
from snoop.screening.testing import UnitResult, ranked, test_all
from snoop.statistics import CriticalValues, Statistic, TauVariant, discrepancy_cofactor, snooping_test

JOINT_TEST_ENTRIES = 20_000_000   # re-test: the correlations of the units put back, while u x m stays below


@dataclass
class Judgement:
    """A unit the clean solution could not test, put back tentatively after run
    ``after_run`` and tested there as an active unit; ``back``: it stays back (its test
    passed, it is not checkable, or a larger unit judged with it explains it),
    else it went out again for good. ``unit``: its test, None when the model could not
    test it even then."""

    elimination: Elimination
    after_run: int
    unit: UnitResult | None
    back: bool
    reason: str

    def record(self) -> dict:
        u = self.unit
        return {"label": self.elimination.label, "after_run": self.after_run, "back": self.back,
                "reason": self.reason, "statistic": None if u is None else u.statistic,
                "critical": None if u is None else u.critical, "ratio": None if u is None else u.ratio}


def retest_and_reinstate(state, settings: ScreenSettings, screen_again) -> list:
    """Re-test every eliminated unit and accommodated hypothesis in the clean solution,
    put back what passes (module doc) and screen again (``screen_again(state,
    reinstated_labels)``: the loop, then the clean solution), at most
    REINSTATEMENT_ROUNDS times. Returns the re-tests of the first clean solution."""
    engine = state.engine
    found, tests = _retest_all(state, settings)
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
                h = next(h for h in engine.model.accepted if h.key == e.hypothesis.key)
                engine.release(h)
                released.append(e)
        units = [(e, u) for e, u in back if e.kind != HypothesisKind.HYPOTHESIS]
        untestable = [e for e, u in units if not (u is not None and len(u.members))]
        singles, held = dependent_groups(engine.result, [(e, u) for e, u in units if e not in untestable],
                                         settings, tests.tested)
        for group, joint in held:
            for e in group:
                if id(e) in by_elimination and by_elimination[id(e)].joint is None:
                    by_elimination[id(e)].joint = joint
        if untestable and not settings.judge_untestable:
            # the reference: the rays of one point come back with the others, one point per round
            singles = [e for e in untestable if e.listed_point == untestable[0].listed_point] + singles
            untestable = []
        put_back = released + (engine.reinstate(singles) if singles else [])
        if untestable:
            put_back += judge_untestable(state, settings, untestable)
        if not put_back:
            if untestable:
                engine.finalize()        # all went out again: the clean solution once more
            break
        for e in put_back:
            e.reinstated = True
            e.reinstated_after_run = state.run
        before = len(state.eliminations)
        screen_again(state, [e.label for e in put_back])
        for e in state.eliminations[before:]:
            e.final = True           # eliminated again, or newly found: stays out
        found, tests = _retest_all(state, settings)
    for rt in retests:
        rt.reinstated = rt.elimination.reinstated
    return retests


def _retest_all(state, settings: ScreenSettings) -> tuple[list, object]:
    """[(elimination, its re-test or None)] of everything kept out, and the RunTests."""
    engine = state.engine
    state.notify(Phase(RETEST))
    tests = test_all(engine.model, engine.result, settings, include_inactive=True)
    inactive = tests.inactive()
    hyp = retest_accommodated(engine.model, engine.result, settings, tests.tested)
    found = []
    for e in state.eliminations:
        if e.reinstated:
            continue
        if e.kind == HypothesisKind.HYPOTHESIS:
            u = hyp.get(e.hypothesis.key) if e.edit is None else _edit_retest(engine.result, inactive, e)
            if u is not None:
                e.hypothesis.estimate = u.estimate.tolist()
                e.hypothesis.sigma = u.estimate_sigma.tolist()
            found.append((e, u))
        else:
            found.append((e, find_unit(inactive, e)))
    return found, tests


def judge_untestable(state, settings: ScreenSettings, untestable: list) -> list:
    """Put the units ``untestable`` (eliminations the clean solution cannot test) back
    together, tentatively (one edit), and test every unit there, as a run would. A
    judged unit goes out again for good when the bulk rule would eliminate it in that
    run (:func:`snoop.screening.eliminate.select_uncorrelated` with BULK_CORRELATION
    and BULK_FRACTION: significant, no larger significant unit correlated with it, still
    significant given the larger ones chosen) -- what a run of the loop would decide for
    it, without the run. The others stay back: their test passes, or they are not
    checkable even so, or a larger unit may explain them (two rays of a two-ray point
    are one error; a put-back control point that shows in a neighbour's larger test),
    and the loop that follows decides. Eliminating the chosen ones again is one more
    edit. The judgements go to ``state.judgements``; returns the eliminations that stay
    back."""
    engine = state.engine
    tried = engine.reinstate(untestable)
    for e in untestable:
        if e not in tried:
            e.final = True             # putting it back would leave the block undetermined
            state.judgements.append(Judgement(e, state.run, None, False,
                                              "putting it back leaves the block undetermined"))
    if not tried:
        return []
    tests = test_all(engine.model, engine.result, settings)
    obs, first = tests.observations, tests.first
    units = {}
    for e in tried:               # the units of the same point (a few), not a record of every unit
        near = np.flatnonzero(tests.active & (obs.point[first] == e.listed_point))
        units[id(e)] = find_unit([tests.row(int(k)) for k in near], e)
    candidates = ranked(tests.active_significant())
    chosen = []
    if candidates:
        rule = replace(settings, correlation_limit=BULK_CORRELATION, run_fraction=BULK_FRACTION)
        chosen, _waiting = select_uncorrelated(candidates, rule, tests.alpha, RunCorrelations(engine.result, tests),
                                               BULK_CANDIDATES)
    chosen_ids = {u.unit for u in chosen}
    out = [e for e in tried if units[id(e)] is not None and units[id(e)].unit in chosen_ids]
    for e, made, _refusal in make_eliminations(engine, out):
        if made is None:
            out.remove(e)              # cannot go out again: back, and the next run decides
        else:
            e.new_point = made.new_point
    for e in tried:
        u = units[id(e)]
        if e in out:
            e.final = True
            reason = "significant when put back: out again"
        elif u is None or not u.checkable:
            reason = "not checkable when put back"
        elif u.significant:
            reason = "significant when put back, but a larger unit may explain it: the next run decides"
        else:
            reason = "passes when put back"
        state.judgements.append(Judgement(e, state.run, u, e not in out, reason))
    return [e for e in tried if e not in out]


def find_unit(units: list, e: Elimination) -> UnitResult | None:
    for u in units:
        if u.kind == e.kind and u.point == e.listed_point and u.group == e.group \
                and set(e.component) <= set(u.component):
            return u
    return None


def _edit_retest(result, inactive: list, e: Elimination):
    """The clean re-test of a hypothesis made as an edit: the leave-out test of the
    edit's unit (a freed control point: its given coordinates against the adjusted
    ones), with the discrepancies as the estimate (true = given + estimate)."""
    u = find_unit(inactive, e.edit)
    if u is None:
        return None
    rows = np.asarray(u.members, np.int64)
    s0 = result.sigma0_or_prior
    return replace(u, estimate=result.v[rows].copy(),
                   estimate_sigma=s0 * np.sqrt(np.maximum(result.qvv_pairs(rows, rows), 0.0)))


def dependent_groups(result, back: list, settings: ScreenSettings, tested: int) -> tuple[list, list]:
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
    out = [e for e, u in back if not (u is not None and len(u.members))]     # judged (judge_untestable)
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
    s2 = float(result.sigma0_of_observation()[rows[0]]) ** 2
    f = int(result.redundancy_of_observation()[rows[0]])
    if settings.test == Statistic.TAU and not (np.isfinite(s2) and s2 > 0 and f > 0):
        return None
    # the discrepancies are out of the adjustment: the leave-out test (tau: F(m, f))
    stat, crit = snooping_test(quad, m, settings.test, levels, sigma0_prior=result.sigma0_prior, vtpv=s2 * f,
                               redundancy=f, variant=TauVariant.LEAVE_OUT)
    return {"observations": m, "statistic": float(stat), "critical": float(crit), "ratio": float(stat / crit),
            "significant": bool(stat > crit)}
