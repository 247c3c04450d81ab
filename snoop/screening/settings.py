"""The settings of the screening loop, and the thresholds of its decisions, named.

The thresholds of one mechanism are named beside it, and are no option of a user
(docs/architecture.md lists them all): what a test can compute at all in
:mod:`snoop.statistics` (POORLY_CONTROLLED, the default ``min_redundancy``;
UNCONTROLLED, COND_LIMIT); the candidate filter of the systematic-error tests in
:mod:`snoop.screening.hypotheses` (SUSPICIOUS_W, PROXY_MARGIN, MAX_TESTED,
HYPOTHESIS_AMBIGUITY, TIE_RATIO, TIE_RHO); the fast engine's refactorisation rule in
:mod:`snoop.screening.fast` (MAX_RANK, JACOBIAN_CHANGE, POLISH_*) and its low-rank state
in :mod:`snoop.screening.lowrank` (SINGULAR, CACHED_ENTRIES, HAT_CHUNK): numerics, the
exact engine makes the same decisions; the sizes of a run's correlation solves
(:mod:`snoop.screening.correlations`, PREFETCH_COLUMNS) and of the re-tests' joint test
(:mod:`snoop.screening.reinstate`, JOINT_TEST_ENTRIES); below the screening, the
adjustment's stop (:mod:`snoop.adjustment`, DIVERGENCE_FACTOR), the factorisation
(:mod:`snoop.solver`: PIVOT_TOLERANCE, NULL_SPACE, DENSE_*, chunk sizes; :mod:`snoop.schur`:
FLAT_CACHE, SCHUR_CHUNK) and the variance components (:mod:`snoop.variance`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum

from snoop.errors import UsageError
from snoop.statistics import POORLY_CONTROLLED, BMethod, Statistic


class Strategy(StrEnum):
    ITERATIVE = "iterative"     # one elimination per run, the most significant unit (several
                                # separated ones when many scattered units are significant: bulk_from)
    SCHNEIDER = "schneider"     # several uncorrelated eliminations per run, as Schneider did by hand
    DANISH = "danish"           # robust reweighting, then a confirming iterative pass


class Unit(StrEnum):
    POINT = "point"             # a point's coordinates in one model / image, tested together
    COMPONENT = "component"     # every coordinate on its own


# -- thresholds -------------------------------------------------------------------------
AMBIGUITY_LIMIT = 0.95          # |rho| from which two tests cannot be told apart
TIE_TOLERANCE = 1e-6            # ratios this close (relative) are the same test seen twice
SCHNEIDER_CANDIDATES = 40       # schneider: the largest significant units considered per run (each
                                # costs a correlation column, one solve); the rest wait
BULK_FROM = 10                  # iterative: a run with this many significant units ...
BULK_SHARE = 0.05               # ... that are at most this share of the tested ones eliminates the
                                # separated ones together (Schneider's rule); see loop._bulk
BULK_CORRELATION = 0.1          # ... Schneider's rule with this correlation limit (his 0.3 let
                                # the real projects sxb and camcal lose other rays than one per run)
BULK_FRACTION = 0.3             # ... and this run fraction
BULK_CANDIDATES = 80            # ... among the largest this many significant units (the columns
                                # of 160 rows fit the fast engine's cache on a 3 000-image block)
REINSTATEMENT_ROUNDS = 5        # put back and screen again at most this often
DANISH_MAX_ADJUSTMENTS = 30     # Danish reweighting: at most this many adjustments
DANISH_CONVERGENCE = 1e-3       # ... until no weight factor changes by more than this
DANISH_MIN_FACTOR = 1e-8        # smallest weight factor (keeps the weights finite)
MIN_HYPOTHESIS_REDUNDANCY = 0.01  # a hypothesis the adjustment absorbs 99 % of is not checkable
FINAL_STEP = 1e-10              # the clean solution of a nonlinear model: iterated until the last
                                # step changes no computed value by more than this many sigmas


@dataclass
class ScreenSettings:
    """How :func:`snoop.screening.screen` tests and decides (README: ``snoop screen``)."""

    strategy: Strategy = Strategy.ITERATIVE
    test: Statistic | None = Statistic.W  # w: a priori sigma0 (Baarda) | tau: a posteriori (Pope);
                                          # None: the case's own (``default_test``: tau for structure
                                          # from motion, whose a priori image sigma is a convention; else w),
                                          # resolved when the screening starts (snoop.screening.screen)
    alpha0: float = 0.001                 # B-method: level of the one-dimensional test
    power: float = 0.80                   # B-method: power beta0 (the MDBs)
    familywise: float | None = 0.05       # Sidak cap over a run's tests; None: no cap
    unit: Unit = Unit.POINT
    min_redundancy: float = POORLY_CONTROLLED   # never test or eliminate below this r
    max_eliminations: int | None = None
    correlation_limit: float = 0.3        # schneider: |rho| from which a smaller test waits
    run_fraction: float = 0.3             # schneider: ratios below this share of the largest wait
    bulk_from: int = BULK_FROM            # iterative: from this many significant units in a run (and
    bulk_share: float = BULK_SHARE        # at most this share of the tested ones) several per run; 0: never
    ambiguity_limit: float = AMBIGUITY_LIMIT
    reinstate: bool = True                # put back what the clean solution no longer rejects
    judge_untestable: bool = True         # units the clean solution cannot test: judged together in one
                                          # step (reinstate.judge_untestable); False: the reference loop,
                                          # one point per round of putting back and screening again
    alpha_global: float = 0.05            # level of the global test
    danish_c: float = 3.0                 # Danish method: weight 1 up to c, then exp decay
    danish_eliminate_below: float = 0.1   # weight factor below which Danish suspects are eliminated
    max_runs: int | None = None           # stop after this many runs (None: when nothing is significant)
    keep_runs: bool = False               # keep each run's (model, result) on its RunRecord (reports)
    exact: bool = False                   # the reference loop: rebuild and re-adjust after every edit
    hypotheses: bool = True               # test systematic errors (image shifts, control points, ...) too
    min_hypothesis_redundancy: float = MIN_HYPOTHESIS_REDUNDANCY   # never accept a hypothesis below this r
    variance_components: bool = False     # estimate a variance factor per observation group in the clean solution

    def __post_init__(self):
        self.strategy = _choice(Strategy, self.strategy, "strategy")
        self.test = None if self.test is None else _choice(Statistic, self.test, "test")
        self.unit = _choice(Unit, self.unit, "unit")

    def validate(self) -> "ScreenSettings":
        """UsageError (exit 2) for values outside their range."""
        if self.familywise is not None and not 0 < self.familywise < 1:
            raise UsageError("--familywise must be between 0 and 1 (0 switches it off)")
        for name in ("alpha0", "power", "alpha_global"):
            if not 0 < getattr(self, name) < 1:
                raise UsageError(f"--{name.replace('_', '-')} must be between 0 and 1")
        if not 0 <= self.min_redundancy < 1:
            raise UsageError("--min-redundancy must be between 0 and 1")
        if not 0 <= self.min_hypothesis_redundancy < 1:
            raise UsageError("--min-hypothesis-redundancy must be between 0 and 1")
        if self.max_eliminations is not None and self.max_eliminations < 0:
            raise UsageError("--max-eliminations must not be negative")
        if self.max_runs is not None and self.max_runs < 1:
            raise UsageError("--max-runs must be at least 1")
        if not self.correlation_limit > 0:
            raise UsageError("--correlation-limit must be positive (above 1: never wait)")
        if self.bulk_from < 0:
            raise UsageError("--bulk-from must not be negative (0: always one elimination per run)")
        if not 0 < self.bulk_share <= 1:
            raise UsageError("--bulk-share must be above 0 and at most 1")
        if not 0 <= self.run_fraction <= 1:
            raise UsageError("--run-fraction must be between 0 and 1")
        return self

    def for_case(self, case) -> "ScreenSettings":
        """These settings with ``test`` None resolved: the case's ``default_test``, else w."""
        if self.test is not None:
            return self
        return replace(self, test=Statistic(getattr(case, "default_test", Statistic.W)))

    def bmethod(self) -> BMethod:
        return BMethod(self.alpha0, self.power)


def _choice(enum, value, name):
    try:
        return enum(value)
    except ValueError:
        raise ValueError(f"unknown {name} {value!r} (known: {', '.join(e.value for e in enum)})") from None
