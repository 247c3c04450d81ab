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

from dataclasses import dataclass, field, replace

import numpy as np

from snoop.problem import IndexGroups, unit_label, unit_sort_key
from snoop.screening.settings import TIE_TOLERANCE, ScreenSettings, Unit
from snoop.statistics import CriticalValues, Statistic, TauVariant, observation_statistics, snooping_test, unit_tests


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
    estimate: object = None       # a hypothesis' re-test: its parameters' estimates (units of the parameters)
    estimate_sigma: object = None  # ... and their standard deviations

    def describe(self) -> dict:
        return {"kind": self.kind, "group": self.group, "point": self.point, "component": self.component}

    def label(self) -> str:
        return unit_label(self.kind, self.group, self.point, self.component)

    def sort_key(self) -> tuple:
        """The canonical order of units (:func:`snoop.problem.unit_sort_key`)."""
        return unit_sort_key(self.kind, self.group, self.point, self.component)


@dataclass
class HypothesisRetest(UnitResult):
    """A hypothesis re-tested in the clean solution, in the fields of a unit test: the
    joint test of its parameters (leave-out), their estimates and sigmas; no observation
    unit of its own (``unit`` -1, no w, tau, MDB)."""

    @classmethod
    def of(cls, hypothesis, rows: list, statistic: float, critical: float, ratio: float, dominant: str,
           estimate, estimate_sigma) -> "HypothesisRetest":
        return cls(unit=-1, members=rows, all_members=rows, kind="hypothesis", group=hypothesis.kind,
                   point=hypothesis.label, component="+".join(hypothesis.names), statistic=statistic,
                   critical=critical, ratio=ratio, significant=bool(np.isfinite(ratio) and ratio > 1.0),
                   checkable=bool(np.isfinite(ratio)), w=statistic, tau=np.nan, redundancy_number=np.nan,
                   nabla=np.nan, mdb=np.nan, dominant=dominant, dominant_index=-1, order=-1,
                   estimate=estimate, estimate_sigma=estimate_sigma)


@dataclass(eq=False, repr=False)
class RunTests:
    """The tests of one run as arrays (one row per tested unit), cheap to keep for every
    run; rows become :class:`UnitResult` records on request. ``member_groups``: each
    unit's observations; ``tested_groups``: the checkable ones among them (above the
    minimum redundancy); the other arrays have one entry per unit (their names as in
    :class:`UnitResult`, ``first`` a unit's first observation). Made by
    :meth:`from_statistics` (:func:`test_all`) and :meth:`take`."""

    observations: object
    alpha: float                  # the run's one-dimensional level
    member_groups: IndexGroups
    tested_groups: IndexGroups
    statistic: np.ndarray
    critical: np.ndarray
    ratio: np.ndarray
    significant: np.ndarray
    checkable: np.ndarray
    active: np.ndarray
    dominant_index: np.ndarray
    first: np.ndarray
    order: np.ndarray
    w: np.ndarray
    tau: np.ndarray
    redundancy_number: np.ndarray
    nabla: np.ndarray
    mdb: np.ndarray
    _unit_of: np.ndarray | None = field(default=None, init=False)   # per observation its unit, on first use

    # the arrays with one entry per unit (what take() selects)
    PER_UNIT = ("statistic", "critical", "ratio", "significant", "checkable", "active", "dominant_index", "first",
                "order", "w", "tau", "redundancy_number", "nabla", "mdb")

    @classmethod
    def from_statistics(cls, observations, members: IndexGroups, tested: IndexGroups, statistic, critical,
                        dominant, active, stats, alpha: float) -> "RunTests":
        """The table of units ``members`` (``tested``: their checkable members) with
        their statistics and critical values, the dominant member of each and the
        observation statistics ``stats`` (:func:`snoop.statistics.observation_statistics`)."""
        statistic = np.asarray(statistic, float)
        critical = np.asarray(critical, float)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(np.isfinite(statistic) & (critical > 0), statistic / critical, np.nan)
        d = np.asarray(dominant, np.int64)
        return cls(observations, alpha, members, tested, statistic, critical, ratio,
                   significant=np.isfinite(ratio) & (ratio > 1.0), checkable=tested.sizes > 0,
                   active=np.asarray(active, bool), dominant_index=d, first=members.first(),
                   order=members.reduce(members.flat, np.minimum, -1).astype(np.int64), w=stats.w[d],
                   tau=stats.tau[d], redundancy_number=stats.redundancy_numbers[d], nabla=stats.nabla[d],
                   mdb=stats.mdb[d])

    @property
    def size(self) -> int:
        return len(self.member_groups)

    def __len__(self):
        return self.size

    def __iter__(self):
        for k in range(self.size):
            yield self.row(k)

    def subset(self, mask) -> "RunTests":
        """The tests of the units where ``mask`` holds (their own RunTests, compact)."""
        return self.take(np.flatnonzero(mask))

    def take(self, keep) -> "RunTests":
        """The tests of units ``keep`` (indices), in that order (their own RunTests)."""
        keep = np.asarray(keep, np.int64)
        return replace(self, member_groups=self.member_groups.take(keep), tested_groups=self.tested_groups.take(keep),
                       **{name: getattr(self, name)[keep] for name in self.PER_UNIT})

    def row(self, k: int) -> UnitResult:
        obs = self.observations
        members = self.member_groups[k].tolist()
        first = members[0]
        comp = obs.component
        d = int(self.dominant_index[k])
        return UnitResult(
            unit=k, members=self.tested_groups[k].tolist(), all_members=members, kind=obs.kind[first],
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

    def not_checkable(self) -> "RunTests":
        """The active units with no member above the minimum redundancy (compact), in
        the canonical order of units (:meth:`sort_key`), not the order of the rows."""
        keep = np.flatnonzero(self.active & ~self.checkable)
        return self.take(sorted(keep.tolist(), key=self.sort_key))

    def largest(self) -> UnitResult | None:
        """The checkable active unit with the largest ratio; among ratios equal to
        TIE_TOLERANCE the first in the canonical order (:meth:`sort_key`), so that the
        order of the input rows does not decide."""
        sel = np.flatnonzero(self.active & self.checkable)
        if not len(sel):
            return None
        ratio = np.nan_to_num(self.ratio[sel], nan=-np.inf)
        top = ratio.max()
        tied = sel[ratio >= top - TIE_TOLERANCE * abs(top)] if np.isfinite(top) else sel
        return self.row(min((int(k) for k in tied), key=self.sort_key))

    def sort_key(self, k: int) -> tuple:
        """The canonical order key of unit k (:func:`snoop.problem.unit_sort_key`)."""
        obs = self.observations
        members = self.member_groups[k]
        first = int(members[0])
        return unit_sort_key(obs.kind[first], obs.group[first], obs.point[first],
                             "".join(str(obs.component[i]) for i in members))

    def units_of_observations(self) -> np.ndarray:
        """Per observation, the row of the unit that contains it, or -1 (read-only)."""
        if self._unit_of is None:
            unit_of = np.full(len(self.observations), -1, np.int64)
            unit_of[self.member_groups.flat] = self.member_groups.group_of_flat
            unit_of.flags.writeable = False
            self._unit_of = unit_of
        return self._unit_of

    def of_observation(self, i: int) -> UnitResult | None:
        """The unit that contains observation i, or None."""
        k = int(self.units_of_observations()[i])
        return None if k < 0 else self.row(k)

    def inactive(self) -> list:
        return self.rows(~self.active)

    @property
    def tested(self) -> int:
        return int(np.sum(self.active & self.checkable))

    def unit_maxima(self, values: np.ndarray, axis: int = -1) -> np.ndarray:
        """max of ``values`` (one per observation; or rows of them, k x n; or with
        ``axis=0`` columns, n x k) over each unit's members."""
        groups = self.member_groups
        return groups.reduce(groups.gather(values, axis), np.maximum, 0.0, axis)


def test_units(model, unit: Unit) -> tuple[IndexGroups, np.ndarray, np.ndarray]:
    """The test units (constraint rows left out) and, per unit, whether all and whether
    any of its observations are active."""
    obs = model.observations
    candidates = np.flatnonzero(~obs.constraint)
    if unit == Unit.COMPONENT:
        units = IndexGroups(candidates, np.arange(len(candidates) + 1))
        return units, obs.active[candidates].copy(), obs.active[candidates].copy()
    if not len(candidates):
        return IndexGroups(np.zeros(0, np.int64), np.zeros(1, np.int64)), np.zeros(0, bool), np.zeros(0, bool)
    order = candidates[np.argsort(obs.test_unit[candidates], kind="stable")]
    bounds = np.flatnonzero(np.diff(obs.test_unit[order])) + 1
    starts = np.concatenate([[0], bounds])
    units = IndexGroups(order, np.concatenate([starts, [len(order)]]))
    act = obs.active[order].astype(np.int8)
    all_active = np.minimum.reduceat(act, starts).astype(bool)
    any_active = np.maximum.reduceat(act, starts).astype(bool)
    return units, all_active, any_active


def test_all(model, result, settings: ScreenSettings, include_inactive: bool = False) -> RunTests:
    """Test every unit of the adjustment (see the module doc). With
    ``include_inactive`` the units that are entirely inactive (eliminated, weight 0) are
    re-tested too, leave-one-out, after the active ones."""
    units, all_active, any_active = test_units(model, settings.unit)
    active_units = units.take(np.flatnonzero(all_active))
    n_active = len(active_units)
    ut = unit_tests(result, active_units, settings.min_redundancy)
    tested_units, tested = active_units, ut.members
    dim, quad, vtpv, f = ut.dimension, ut.quadratic, ut.vtpv, ut.redundancy
    if include_inactive:
        # a discrepancy can always be re-tested: its cofactor 1/p + a Qxx a' is positive
        inactive_units = units.take(np.flatnonzero(~any_active))
        ui = unit_tests(result, inactive_units, 0.0)
        tested_units = tested_units.concat(inactive_units)
        tested = tested.concat(ui.members)
        dim = np.concatenate([dim, ui.dimension])
        quad = np.concatenate([quad, ui.quadratic])
        vtpv = np.concatenate([vtpv, ui.vtpv])
        f = np.concatenate([f, ui.redundancy])
    st = observation_statistics(result, settings.bmethod())
    m = int(np.sum(ut.dimension > 0))
    levels = CriticalValues(settings.bmethod(), settings.familywise, m)

    # dominant member (largest |w|) of every unit: among the tested members, or all
    # members of a unit that is not checkable
    n_units = len(tested_units)
    in_pool = np.ones(len(tested_units.flat), bool)
    n_flat_active = len(active_units.flat)
    if settings.min_redundancy > 0:
        in_pool[:n_flat_active] = result.redundancy_numbers[active_units.flat] >= settings.min_redundancy
    in_pool |= (dim == 0)[tested_units.group_of_flat]
    pools = tested_units.keep(in_pool)
    absw = np.nan_to_num(np.abs(st.w), nan=-1.0)[pools.flat]
    dominant = np.zeros(n_units, np.int64)
    if n_units:
        best = pools.reduce(absw, np.maximum, -np.inf)
        grp_of = pools.group_of_flat
        hits = np.flatnonzero(absw == best[grp_of])
        groups, first_hit = np.unique(grp_of[hits], return_index=True)
        dominant[groups] = pools.flat[hits[first_hit]]
    statistic = np.full(n_units, np.nan)
    critical = np.full(n_units, np.nan)
    is_active = np.arange(n_units) < n_active
    # one component in the adjustment: Pope's tau; a group: the external F; a unit out of
    # the adjustment (a re-test): leave-one-out (statistics.TauVariant)
    one = (dim == 1) & is_active
    variants = [(TauVariant.EXTERNAL, (dim > 0) & is_active & (settings.test == Statistic.W or ~one)),
                (TauVariant.LEAVE_OUT, (dim > 0) & ~is_active)]
    if settings.test == Statistic.TAU:
        variants.append((TauVariant.INTERNAL, (dim > 0) & one))
    for variant, sel in variants:
        statistic[sel], critical[sel] = snooping_test(quad[sel], dim[sel], settings.test, levels,
                                                      sigma0_prior=result.sigma0_prior, vtpv=vtpv[sel],
                                                      redundancy=f[sel], variant=variant)
    critical[~np.isfinite(statistic)] = np.nan
    return RunTests.from_statistics(result.observations, tested_units, tested, statistic, critical, dominant,
                                    is_active, st, levels.alpha)


def ranked(units: list) -> list:
    """Largest ratio first. Statistics that agree to TIE_TOLERANCE (perfectly correlated
    tests: a control point measured once, a tie point in two models) are ordered by the
    canonical rule of :func:`snoop.problem.unit_sort_key` (control first, then model
    points, then image points; then group and point by their natural order, then the
    components), never by the order of the input rows."""
    rest = sorted(units, key=lambda u: (-u.ratio, u.sort_key()))
    out = []
    while rest:
        top = rest[0].ratio
        tied = [u for u in rest if abs(u.ratio - top) <= TIE_TOLERANCE * abs(top)]
        pick = min(tied, key=UnitResult.sort_key)
        out.append(pick)
        rest.remove(pick)
    return out
