"""How one elimination is made: the action the model allows, the units it cannot be
told apart from (``ambiguous_with``), and the attempt on the engine (refused when the
block would be left undetermined)."""
from __future__ import annotations

import numpy as np

from snoop.errors import AdjustmentError, DatumDefect
from snoop.problem import Elimination
from snoop.screening.settings import ScreenSettings
from snoop.screening.testing import RunTests, UnitResult
from snoop.statistics import correlation_columns


def unit_correlations(result, unit: UnitResult, others: list, cache: dict | None = None) -> np.ndarray:
    """max |rho| between the tests of ``unit``'s members and each of ``others``' members."""
    rho = _rho(result, unit, cache)
    return np.array([rho[o.all_members].max() if o.all_members else 0.0 for o in others])


def _rho(result, unit: UnitResult, cache: dict | None = None) -> np.ndarray:
    """max |rho| of the tests of ``unit``'s members with the test of every observation
    (``cache``: a dict for one ``result``, by unit; one solve per unit)."""
    if cache is not None and unit.unit in cache:
        return cache[unit.unit]
    cols = correlation_columns(result, unit.members or unit.all_members)
    rho = np.max(np.abs(cols), axis=1)
    if cache is not None:
        cache[unit.unit] = rho
    return rho


PREFETCH_COLUMNS = 32            # prefetch_correlations: columns per solve (the solver's own chunk)


def prefetch_correlations(result, units: list, cache: dict) -> None:
    """Fill ``cache`` (see :func:`_rho`) for ``units`` with one multi-column solve per
    chunk of PREFETCH_COLUMNS instead of one solve per unit;
    the correlation column of each unit's dominant observation goes to
    ``cache[("column", j)]``."""
    todo = [(u, u.members or u.all_members) for u in units if u.unit not in cache and (u.members or u.all_members)]
    while todo:
        width, n_part = 0, 0
        while n_part < len(todo) and (not n_part or width + len(todo[n_part][1]) <= PREFETCH_COLUMNS):
            width += len(todo[n_part][1])
            n_part += 1
        part, members = [u for u, _ in todo[:n_part]], [m for _, m in todo[:n_part]]
        todo = todo[n_part:]
        cols = correlation_columns(result, [j for m in members for j in m])
        k = 0
        for u, m in zip(part, members):
            if u.dominant_index in m:           # its signed column (Schneider's conditional test)
                cache[("column", u.dominant_index)] = cols[:, k + m.index(u.dominant_index)].copy()
            k += len(m)
        np.abs(cols, out=cols)
        k = 0
        for u, m in zip(part, members):
            cache[u.unit] = cols[:, k].copy() if len(m) == 1 else np.maximum.reduce(
                [cols[:, t] for t in range(k, k + len(m))])
            k += len(m)


def _ambiguous(result, chosen: UnitResult, tests: RunTests, limit: float, cache: dict | None = None) -> list:
    """The active units whose tests cannot be told apart from ``chosen``'s (|rho| >= limit),
    in the canonical order of units (not the order of the input rows)."""
    rho = tests.unit_maxima(_rho(result, chosen, cache))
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
                        reason: str = "", cache: dict | None = None) -> tuple[Elimination | None, str | None]:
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
                  reason: str = "", cache: dict | None = None) -> tuple[Elimination | None, str | None]:
    """Eliminate ``unit`` (tested in ``tests`` of adjustment ``result``) if the model
    allows it and the block stays determined; returns (the elimination as made, None)
    or (None, why it was refused)."""
    elim, refusal = prepare_elimination(engine.model, result, tests, unit, run, settings, reason, cache)
    if elim is None:
        return None, refusal
    return make_elimination(engine, elim)
