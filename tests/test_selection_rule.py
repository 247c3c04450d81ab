"""Schneider's rule of several eliminations per run (eliminate.select_uncorrelated), on test
units whose correlations are given: which units go together and which wait."""
from __future__ import annotations

import numpy as np

from snoop.screening.eliminate import select_uncorrelated as _select_uncorrelated
from snoop.screening.settings import BULK_CORRELATION, BULK_FRACTION, ScreenSettings
from snoop.screening.testing import UnitResult
from snoop.statistics import normal_critical

ALPHA = 0.001
CRIT1 = normal_critical(ALPHA)         # 3.29


def _unit(k, members, ratio, w):
    return UnitResult(unit=k, members=list(members), all_members=list(members), kind="image", group=str(k),
                      point=str(k), component="xy" if len(members) > 1 else "x", statistic=ratio * 4.0,
                      critical=4.0, ratio=ratio, significant=ratio > 1, checkable=True, w=w, tau=w,
                      redundancy_number=0.5, nabla=0.0, mdb=0.0, dominant="x", dominant_index=members[0],
                      order=k)


class _GivenCorrelations:
    """The run's correlations (RunCorrelations' interface) from a given matrix ``rho``
    of the observations' tests (n x n, signed); the units are those of ``units``."""

    def __init__(self, rho, units):
        self.rho, self.units = rho, units

    def prefetch(self, units):
        pass

    def unit_maxima(self, unit):
        return np.array([np.abs(self.rho[np.ix_(unit.members, u.members)]).max() for u in self.units])

    def with_units(self, unit, others):
        return self.unit_maxima(unit)[[o.unit for o in others]]

    def between(self, i, j):
        return float(self.rho[i, j])

    def among(self, rows, cols):
        return self.rho[np.ix_(rows, cols)]


def _select(units, rho):
    """``rho``: the signed correlations of the observations' tests (n x n)."""
    rule = ScreenSettings(correlation_limit=BULK_CORRELATION, run_fraction=BULK_FRACTION)
    chosen, waiting = _select_uncorrelated(units, rule, ALPHA, _GivenCorrelations(rho, units))
    return [u.unit for u in chosen], [u.unit for u in waiting]


def test_two_dimensional_units_are_judged_by_their_own_test():
    """Three uncorrelated 2-D units, each significant (ratio > 1) with its dominant |w|
    below the one-dimensional critical value: nothing of one is in another, so all three
    go in one run (judged by the dominant component's 1-D test, the second and third
    waited, and a block of such units went one per run)."""
    units = [_unit(0, [0, 1], 1.2, 0.9 * CRIT1), _unit(1, [2, 3], 1.1, 0.85 * CRIT1),
             _unit(2, [4, 5], 1.05, 0.8 * CRIT1)]
    chosen, waiting = _select(units, np.eye(6))
    assert chosen == [0, 1, 2] and waiting == []


def test_a_unit_that_is_significant_only_through_a_larger_one_waits():
    """rho 0.09 (below the correlation limit) with a unit of w 10: w|S = (3.5 - 0.9) /
    sqrt(1 - 0.0081) = 2.61 < 3.29, so the unit of w 3.5 waits; the same on a 2-D unit's
    own scale (ratio 1.06 x 2.61 / 3.5 < 1)."""
    for members in ([1], [1, 2]):
        n = 3
        rho = np.eye(n)
        rho[0, 1] = rho[1, 0] = 0.09
        ratio = 3.5 / CRIT1
        units = [_unit(0, [0], 10.0 / CRIT1, 10.0), _unit(1, members, ratio, 3.5)]
        chosen, waiting = _select(units, rho)
        assert chosen == [0] and waiting == [1]
        # uncorrelated, it goes along
        chosen, waiting = _select(units, np.eye(n))
        assert chosen == [0, 1] and waiting == []
