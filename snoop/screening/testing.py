"""*Test*: every test unit of one adjustment, tested at the run's levels.

:func:`test_all` returns a :class:`RunTests` table (arrays, one row per tested unit:
the active units first, then, on request, the inactive ones for the re-tests) and the
run's one-dimensional level. :class:`UnitResult` is one row as a record.

Statistics on the |w| scale: with the w test (a priori sigma0) sqrt(T) of the group
test T ~ chi2(b)/b, for b = 1 that is |w|; with the tau test (a posteriori sigma0)
|tau| for one component, sqrt(F) of the external group test for b > 1 and for
re-tests. ratio = statistic / critical; significant when ratio > 1. Units whose
members are all below the minimum redundancy are not checkable. Constraint rows are
never tested.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snoop.problem import kind_priority, unit_label
from snoop.screening.settings import TIE_TOLERANCE, ScreenSettings, Unit
from snoop.statistics import CriticalValues, Statistic, observation_statistics, unit_tests


@dataclass
class UnitResult:
    """The test of one unit in one run."""

    unit: int
    members: list                 # observation indices tested (checkable members)
    all_members: list
    kind: str
    group: str
    point: str
    component: str                # "x", "y", "xy", ...
    statistic: float              # |w|-like: sqrt(T) of the group test, |w| or |tau| for b = 1
    critical: float
    ratio: float                  # statistic / critical
    significant: bool
    checkable: bool
    w: float                      # of the dominant component (largest |w|)
    tau: float
    redundancy_number: float
    nabla: float
    mdb: float
    dominant: str                 # component with the largest |w|
    dominant_index: int           # its observation index
    order: int                    # position in the model's observation order
    active: bool = True

    def describe(self) -> dict:
        return {"kind": self.kind, "group": self.group, "point": self.point, "component": self.component}

    def label(self) -> str:
        return unit_label(self.kind, self.group, self.point, self.component)


class RunTests:
    """The tests of one run as arrays (one row per tested unit), cheap to keep for every
    run; rows become :class:`UnitResult` records on request."""

    def __init__(self, observations, members: list, tested: list, statistic, critical, dominant, active,
                 stats, alpha: float):
        self.observations = observations
        self.alpha = alpha
        m = len(members)
        self.size = m
        self._members = members
        self._tested = tested
        self.statistic = np.asarray(statistic, float)
        self.critical = np.asarray(critical, float)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.ratio = np.where(np.isfinite(self.statistic) & (self.critical > 0),
                                  self.statistic / self.critical, np.nan)
        self.significant = np.isfinite(self.ratio) & (self.ratio > 1.0)
        self.checkable = np.array([len(t) > 0 for t in tested], bool)
        self.active = np.asarray(active, bool)
        self.dominant_index = np.asarray(dominant, np.int64)
        self.first = np.array([int(mm[0]) for mm in members], np.int64) if m else np.zeros(0, np.int64)
        self.order = np.array([int(np.min(mm)) for mm in members], np.int64) if m else np.zeros(0, np.int64)
        d = self.dominant_index
        self.w = stats.w[d]
        self.tau = stats.tau[d]
        self.redundancy_number = stats.redundancy_numbers[d]
        self.nabla = stats.nabla[d]
        self.mdb = stats.mdb[d]

    def __len__(self):
        return self.size

    def row(self, k: int) -> UnitResult:
        obs = self.observations
        members = self._members[k].tolist()
        first = members[0]
        comp = obs.component
        d = int(self.dominant_index[k])
        return UnitResult(
            unit=k, members=self._tested[k].tolist(), all_members=members, kind=obs.kind[first],
            group=str(obs.group[first]), point=str(obs.point[first]),
            component="".join(str(comp[i]) for i in members), statistic=float(self.statistic[k]),
            critical=float(self.critical[k]), ratio=float(self.ratio[k]), significant=bool(self.significant[k]),
            checkable=bool(self.checkable[k]), w=float(self.w[k]), tau=float(self.tau[k]),
            redundancy_number=float(self.redundancy_number[k]), nabla=float(self.nabla[k]),
            mdb=float(self.mdb[k]), dominant=str(comp[d]), dominant_index=d, order=int(self.order[k]),
            active=bool(self.active[k]))

    def rows(self, mask=None) -> list:
        idx = range(self.size) if mask is None else np.flatnonzero(mask)
        return [self.row(int(k)) for k in idx]

    def active_significant(self) -> list:
        return self.rows(self.active & self.significant)

    def not_checkable(self) -> list:
        return self.rows(self.active & ~self.checkable)

    def largest(self) -> UnitResult | None:
        """The checkable active unit with the largest ratio (the first in the model's
        order among equal ratios)."""
        sel = np.flatnonzero(self.active & self.checkable)
        if not len(sel):
            return None
        ratio = np.nan_to_num(self.ratio[sel], nan=-np.inf)
        best = sel[np.lexsort((self.order[sel], -ratio))[0]]
        return self.row(int(best))

    def of_observation(self, i: int) -> UnitResult | None:
        """The unit that contains observation i, or None."""
        for k, mm in enumerate(self._members):
            if i in mm:
                return self.row(k)
        return None

    def inactive(self) -> list:
        return self.rows(~self.active)

    @property
    def tested(self) -> int:
        return int(np.sum(self.active & self.checkable))

    def unit_maxima(self, values: np.ndarray) -> np.ndarray:
        """max of ``values`` (one per observation) over each unit's members."""
        if not self.size:
            return np.zeros(0)
        flat = np.concatenate(self._members)
        starts = np.cumsum([0] + [len(mm) for mm in self._members[:-1]])
        return np.maximum.reduceat(np.asarray(values)[flat], starts)


def test_units(model, unit: Unit) -> tuple[list, np.ndarray, np.ndarray]:
    """The test units (observation index arrays, constraint rows left out) and, per unit,
    whether all and whether any of its observations are active."""
    obs = model.observations
    candidates = np.flatnonzero(~obs.constraint)
    if unit == Unit.COMPONENT:
        units = [np.array([i]) for i in candidates]
        return units, obs.active[candidates].copy(), obs.active[candidates].copy()
    if not len(candidates):
        return [], np.zeros(0, bool), np.zeros(0, bool)
    tu = obs.test_unit[candidates]
    order = candidates[np.argsort(tu, kind="stable")]
    bounds = np.flatnonzero(np.diff(obs.test_unit[order])) + 1
    units = np.split(order, bounds)
    starts = np.concatenate([[0], bounds])
    act = obs.active[order].astype(np.int8)
    all_active = np.minimum.reduceat(act, starts).astype(bool)
    any_active = np.maximum.reduceat(act, starts).astype(bool)
    return units, all_active, any_active


def test_all(model, result, settings: ScreenSettings, include_inactive: bool = False) -> RunTests:
    """Test every unit of the adjustment (see the module doc). With
    ``include_inactive`` the units that are entirely inactive (eliminated, weight 0) are
    re-tested too, leave-one-out, after the active ones."""
    units, all_active, any_active = test_units(model, settings.unit)
    active_units = [u for u, a in zip(units, all_active) if a]
    inactive_units = [u for u, a in zip(units, any_active) if not a] if include_inactive else []
    tested_units = active_units + inactive_units
    ut = unit_tests(result, active_units, settings.min_redundancy)
    if inactive_units:
        # a discrepancy can always be re-tested: its cofactor 1/p + a Qxx a' is positive
        ui = unit_tests(result, inactive_units, 0.0)
        ut.members += ui.members
        ut.dimension = np.concatenate([ut.dimension, ui.dimension])
        ut.statistic = np.concatenate([ut.statistic, ui.statistic])
        ut.statistic_external = np.concatenate([ut.statistic_external, ui.statistic_external])
        ut.nabla += ui.nabla
    st = observation_statistics(result, settings.bmethod())
    m = int(sum(1 for k in range(len(active_units)) if ut.dimension[k] > 0))
    levels = CriticalValues(settings.bmethod(), settings.familywise, m)

    # dominant member (largest |w|) of every unit, vectorised over a padded index matrix
    n_units = len(tested_units)
    pools = [ut.members[k] if ut.dimension[k] > 0 else tested_units[k] for k in range(n_units)]
    width = max((len(p) for p in pools), default=1)
    pad = np.full((n_units, width), -1, np.int64)
    for k, p in enumerate(pools):
        pad[k, :len(p)] = p
    absw = np.nan_to_num(np.abs(st.w), nan=-1.0)
    score = np.where(pad >= 0, absw[np.maximum(pad, 0)], -2.0)
    dominant = pad[np.arange(n_units), np.argmax(score, axis=1)] if n_units else np.zeros(0, np.int64)
    f_obs = result.redundancy_of_observation().tolist()
    tau_l = st.tau.tolist()
    stat_l, ext_l = ut.statistic.tolist(), ut.statistic_external.tolist()
    statistic = np.full(n_units, np.nan)
    critical = np.full(n_units, np.nan)
    for k in range(n_units):
        tested = ut.members[k]
        b = int(ut.dimension[k])
        if b == 0 or not math.isfinite(stat_l[k]):
            continue
        is_active = k < len(active_units)
        f = int(f_obs[tested[0]])
        if settings.test == Statistic.W:
            statistic[k] = math.sqrt(max(stat_l[k], 0.0))
            critical[k] = levels.critical_w(b)
        elif b == 1 and is_active:
            statistic[k] = abs(tau_l[tested[0]])
            critical[k] = levels.critical_tau(f)
        else:
            statistic[k] = math.sqrt(max(ext_l[k], 0.0))
            critical[k] = levels.critical_f(b, max(f - b, 1) if is_active else max(f, 1))
    active = np.arange(n_units) < len(active_units)
    return RunTests(result.observations, tested_units, [np.asarray(t, np.int64) for t in ut.members],
                    statistic, critical, dominant, active, st, levels.alpha)


def ranked(units: list) -> list:
    """Largest ratio first. Statistics that agree to TIE_TOLERANCE (perfectly correlated
    tests: a control point measured once, a tie point in two models) are ordered
    control first, then model points, then image points, then file order."""
    rest = sorted(units, key=lambda u: -u.ratio)
    out = []
    while rest:
        top = rest[0].ratio
        tied = [u for u in rest if abs(u.ratio - top) <= TIE_TOLERANCE * abs(top)]
        pick = min(tied, key=lambda u: (kind_priority(u.kind), u.order))
        out.append(pick)
        rest.remove(pick)
    return out
