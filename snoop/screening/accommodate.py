"""*Decide* whether a run accommodates a systematic error: the tested hypotheses
(:mod:`snoop.screening.hypotheses`) that explain more than single blunders, and the
accommodation of the best of them on the engine (its parameters join the model, or a
fixed control point is freed). The accepted hypothesis is recorded as an
:class:`snoop.problem.Elimination` of kind ``hypothesis`` with its
:class:`snoop.problem.AcceptedHypothesis`."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from snoop.errors import AdjustmentError, DatumDefect
from snoop.problem import AcceptedHypothesis, Action, Elimination, HypothesisKind
from snoop.screening.hypotheses import break_ties, explained_by_blunders, rivals, test_hypotheses
from snoop.screening.progress import Eliminated
from snoop.screening.settings import ScreenSettings
from snoop.statistics import observation_statistics


def accommodate_in_run(state, rec, tests, candidates: list, settings: ScreenSettings) -> Elimination | None:
    """Accommodate the best hypothesis of run ``rec`` that no single blunder explains
    (:func:`winning_hypotheses`) and that the block allows; the record made, or None.
    A hypothesis whose accommodation would leave the block undetermined (a second
    corner of a four-corner datum) is refused and not tried again in this screening."""
    engine = state.engine
    for hypothesis in winning_hypotheses(engine, tests, settings, rec, candidates, state.refused_hypotheses,
                                         state.hypothesis_memo):
        elim, refusal = accommodate(engine, hypothesis, rec.run)
        if elim is not None:
            rec.eliminated = [elim]
            state.eliminations.append(elim)
            state.notify(Eliminated(rec.run, elim.label, str(elim.action)))
            return elim
        state.refused_hypotheses.add(hypothesis.hypothesis.key)
        rec.refused.append((f"{hypothesis.label} ({hypothesis.hypothesis.kind})", refusal))
    return None


def winning_hypotheses(engine, tests, settings: ScreenSettings, rec, candidates: list,
                       refused=frozenset(), memo: dict | None = None) -> list:
    """The tested hypotheses that explain more than any single unit, best first: ratio
    above 1 and above the largest single ratio, and not explained by single blunders
    (:func:`snoop.screening.hypotheses.explained_by_blunders`: in its most suspicious
    member, in its b most suspicious members, in the run's largest unit).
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
        explained, record["given_blunder"] = explained_by_blunders(
            best, engine.result, settings, tests, candidates[0].unit if candidates else None)
        if not explained:
            best.rivals = rivals(best, tested)
            out.append(best)
        # else: single blunders in its members explain it
    return out


def accommodate(engine, test, run: int) -> tuple[Elimination | None, str | None]:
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
                       hypothesis=AcceptedHypothesis(
                           type=h.kind, label=h.label, parameters=list(h.names), unit=h.unit,
                           display=tuple(h.display), redundancy_number=test.redundancy_number,
                           accommodated_as="parameters" if edit is None else edit.label,
                           estimate=test.estimate.tolist(), sigma=test.sigma.tolist(),
                           estimate_when_accepted=test.estimate.tolist(), sigma_when_accepted=test.sigma.tolist(),
                           observations=int(np.sum(obs.active[np.asarray(h.rows, np.int64)])),
                           members=members, rivals=test.rivals)), None


def cleaned_case(engine, eliminations: list, warnings: list):
    """The final case with the accommodated systematic errors taken out of its data
    (the model's ``corrected_case``): what ``--clean-out`` writes."""
    case = engine.case
    accepted = {h.key: h for h in engine.model.accepted}
    for e in eliminations:
        if e.reinstated or e.kind != HypothesisKind.HYPOTHESIS or e.edit is not None:
            continue                 # an edit (a freed control point) is in the case already
        h = accepted.get(e.hypothesis.key)
        corrected = None if h is None else engine.model.corrected_case(case, h, np.asarray(e.hypothesis.estimate))
        if corrected is None:
            warnings.append(f"cleaned case: {e.hypothesis.label} ({e.hypothesis.type}) cannot be written "
                            f"into the data; the cleaned case still contains it")
            continue
        case = corrected
    return case


