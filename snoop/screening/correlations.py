"""The correlations of one run's tests that its decisions use (:class:`RunCorrelations`):
computed once per unit with multi-column solves, and kept small."""
from __future__ import annotations

import numpy as np

from snoop.problem import IndexGroups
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
            # n x k, one column per member: the reductions run down the rows (observations
            # in unit order), so the large array is neither transposed nor gathered
            cols = correlation_columns(self.result, [j for _, m in part for j in m])
            k = 0
            for u, m in part:
                if u.dominant_index in m:
                    self._signed[u.dominant_index] = cols[watched, k + m.index(u.dominant_index)]
                k += len(m)
            np.abs(cols, out=cols)
            per_unit = self.tests.unit_maxima(cols, axis=0)        # units of the run x members
            if width > len(part):                  # units of several members: their maxima
                members = IndexGroups(np.arange(width), np.cumsum([0] + [len(m) for _, m in part]))
                per_unit = members.reduce(per_unit, np.maximum, 0.0, axis=1)
            for u, rho in zip([u for u, _ in part], np.ascontiguousarray(per_unit.T)):
                self._maxima[u.unit] = rho
