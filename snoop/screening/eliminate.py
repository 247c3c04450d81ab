"""How one elimination is made: the action the model allows, the units it cannot be
told apart from (``ambiguous_with``), and the attempt on the engine (refused when the
block would be left undetermined)."""
from __future__ import annotations

import numpy as np

from snoop.errors import AdjustmentError, DatumDefect
from snoop.problem import Elimination
from snoop.screening.settings import ScreenSettings
from snoop.screening.testing import RunTests, UnitResult
from snoop.statistics import correlation_column, correlation_columns


PREFETCH_COLUMNS = 32            # RunCorrelations.prefetch: columns per solve (the solver's own chunk)


class RunCorrelations:
    """The correlations of one run's tests that its decisions use, computed once per unit
    and kept small: per unit, the largest |rho| of its members' tests with each test
    unit's (one number per unit of the run, not per observation: the ambiguity check and
    the correlation limit of Schneider's rule), and the signed correlations among the
    dominant observations of the units prefetched together (his conditional test).
    ``result`` is the run's adjustment, ``tests`` its RunTests."""

    def __init__(self, result, tests: RunTests):
        self.result, self.tests = result, tests
        self._maxima = {}            # unit -> max |rho| per unit of tests
        self._watch = {}             # observation -> position in the signed rows
        self._signed = {}            # dominant observation -> rho with the watched ones
        self._full = {}              # signed columns outside the watched set (rarely needed)

    def unit_maxima(self, unit: UnitResult) -> np.ndarray:
        """max |rho| of ``unit``'s members' tests with each unit's of the run."""
        if unit.unit not in self._maxima:
            self.prefetch([unit])
        return self._maxima[unit.unit]

    def with_units(self, unit: UnitResult, others: list) -> np.ndarray:
        """max |rho| between the tests of ``unit``'s members and each of ``others``'
        (units of the same run)."""
        return self.unit_maxima(unit)[[o.unit for o in others]]

    def _kept(self, i: int, j: int) -> bool:
        """rho_ij is among the signed rows kept (j was watched when i's row was made)."""
        return i in self._signed and self._watch.get(j, np.iinfo(np.int64).max) < len(self._signed[i])

    def between(self, i: int, j: int) -> float:
        """The signed rho_ij of the tests of observations i and j."""
        if self._kept(i, j):
            return float(self._signed[i][self._watch[j]])
        if i not in self._full:
            self._full[i] = correlation_column(self.result, i)
        return float(self._full[i][j])

    def among(self, rows: list, cols: list) -> np.ndarray:
        """The signed rho of the tests of observations ``rows`` with those of ``cols``
        (len(rows) x len(cols)), for dominant observations of units prefetched together
        one gather (else through :meth:`between`)."""
        if all(self._kept(i, j) for i in rows for j in cols):
            pos = [self._watch[j] for j in cols]
            return np.array([self._signed[i][pos] for i in rows]).reshape(len(rows), len(cols))
        return np.array([[self.between(i, j) for j in cols] for i in rows]).reshape(len(rows), len(cols))

    def prefetch(self, units: list) -> None:
        """Compute the correlations of ``units`` with one multi-column solve per chunk of
        PREFETCH_COLUMNS columns (instead of one solve per unit)."""
        todo = [(u, u.members or u.all_members) for u in units if u.unit not in self._maxima]
        for u, m in todo:
            if not m:
                self._maxima[u.unit] = np.zeros(len(self.tests))
        todo = [(u, m) for u, m in todo if m]
        for u, m in todo:
            if u.dominant_index in m:
                self._watch.setdefault(u.dominant_index, len(self._watch))
        watched = np.fromiter(self._watch, np.int64, len(self._watch))
        while todo:
            width, n_part = 0, 0
            while n_part < len(todo) and (not n_part or width + len(todo[n_part][1]) <= PREFETCH_COLUMNS):
                width += len(todo[n_part][1])
                n_part += 1
            part, todo = todo[:n_part], todo[n_part:]
            # one column per row: a column of the n x k result is a strided read
            cols = np.ascontiguousarray(correlation_columns(self.result, [j for _, m in part for j in m]).T)
            k = 0
            for u, m in part:
                if u.dominant_index in m:
                    self._signed[u.dominant_index] = cols[k + m.index(u.dominant_index), watched]
                k += len(m)
            np.abs(cols, out=cols)
            if width > len(part):                  # units of several members: their maxima first
                starts = np.cumsum([0] + [len(m) for _, m in part[:-1]])
                cols = np.maximum.reduceat(cols, starts, axis=0)
            for u, rho in zip([u for u, _ in part], self.tests.unit_maxima(cols)):
                self._maxima[u.unit] = rho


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
    or (None, why it was refused)."""
    elim, refusal = prepare_elimination(engine.model, result, tests, unit, run, settings, reason, cache)
    if elim is None:
        return None, refusal
    return make_elimination(engine, elim)
