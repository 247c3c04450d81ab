"""*Statistics*: the hypothesis tests of data snooping and Baarda's reliability measures.

Formulas as in ``docs/statistics.md`` (copied from the project's shared notes):
residuals v = computed - observed, cofactors qvv from :mod:`snoop.adjustment`.

* global test  T = vtPv / sigma0^2 ~ chi2(f)
* Baarda's w   w_i = v_i / (sigma0 sqrt(qvv_ii))          ~ N(0, 1)   (a priori sigma0)
* Pope's tau   tau_i = v_i / (sigma0_hat sqrt(qvv_ii))     ~ tau(f)    (a posteriori)
* studentised  t_i = tau_i sqrt((f-1)/(f-tau_i^2))         ~ t(f-1)    (leave one out)
* groups of b coordinates (a point): T = v' Qvv_CC^-1 v / (b sigma0^2) ~ F(b, inf)
* B-method: delta0 = N(1-alpha0/2) + N(beta0), lambda0 = delta0^2; a b-dimensional test
  keeps lambda0 and the power and gets its own alpha_b
* MDB  nabla0_i = delta0 sigma_i / sqrt(r_i); estimated error nabla_i = -v_i / r_i

For inactive observations (weight 0, eliminated) v is the discrepancy against the
adjustment without them and qvv its cofactor: the same statistics then are the
leave-one-out tests, and nabla = -v.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from scipy import special

from snoop.problem import IndexGroups

POORLY_CONTROLLED = 0.1   # redundancy number below which an observation is poorly controlled:
                          # its error barely shows in its residual (also the default minimum
                          # redundancy for testing and eliminating, see snoop.screening)
UNCONTROLLED = 1e-12      # redundancy number (or relative cofactor) below which nabla, MDB and w
                          # are undefined: the observation is not checked at all
COND_LIMIT = 1e12         # a group's Qvv block with a larger condition number is not tested


# -- distributions ---------------------------------------------------------------
# The quantiles through scipy.special, the functions scipy.stats' distributions call
# (norm.ppf = ndtri, t.ppf = stdtrit, chi2.isf = chdtri, chi2.sf = chdtrc, F.isf =
# fdtri at 1 - q, ncx2.ppf = chndtrix): the same numbers without importing
# scipy.stats (half a second at start-up). tests/test_quantiles.py compares them.
def normal_critical(alpha: float) -> float:
    """Two-sided critical value of N(0, 1): 3.29 for alpha = 0.001."""
    return float(special.ndtri(1.0 - alpha / 2.0))


def tau_critical(alpha: float, f: int) -> float:
    """Two-sided critical value of Pope's tau distribution with f degrees of freedom:
    tau = sqrt(f) t / sqrt(f - 1 + t^2), t ~ Student t(f - 1)."""
    if f <= 1:
        return float(np.sqrt(max(f, 0)))
    t = special.stdtrit(f - 1, 1.0 - alpha / 2.0)
    return float(np.sqrt(f) * t / np.sqrt(f - 1 + t * t))


def tau_to_t(tau, f):
    """Externally studentised residual from tau: t = tau sqrt((f-1)/(f-tau^2))."""
    tau = np.asarray(tau, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return tau * np.sqrt((f - 1) / np.maximum(f - tau * tau, 1e-300))


def t_to_tau(t, f):
    """tau from a Student t with f - 1 degrees of freedom (the inverse of tau_to_t)."""
    t = np.asarray(t, float)
    return np.sqrt(f) * t / np.sqrt(f - 1 + t * t)


def sidak(alpha_familywise: float, m: int) -> float:
    """Per-test level that keeps the family-wise level over m tests (Pope's choice)."""
    return float(1.0 - (1.0 - alpha_familywise) ** (1.0 / max(m, 1)))


# -- B-method --------------------------------------------------------------------
@dataclass(frozen=True)
class BMethod:
    """Baarda's B-method: one alpha0 and power beta0 for all tests of any dimension."""

    alpha0: float = 0.001
    beta0: float = 0.80

    @property
    def delta0(self) -> float:
        """Non-centrality (lower bound) of the one-dimensional test: 4.13 for 0.1 %, 80 %."""
        return float(special.ndtri(1 - self.alpha0 / 2) + special.ndtri(self.beta0))

    @property
    def lambda0(self) -> float:
        return self.delta0 ** 2

    def alpha(self, b: int) -> float:
        """Level of a b-dimensional chi2 test with the same lambda0 and power."""
        if b == 1:
            return self.alpha0
        q = 1.0 - self.beta0
        # scipy.stats.ncx2.ppf: the central chi2 quantile when lambda0 is 0
        crit = special.chndtrix(q, b, self.lambda0) if self.lambda0 != 0 else 2 * special.gammaincinv(b / 2, q)
        return float(special.chdtrc(b, crit))


class Statistic(StrEnum):
    """Which sigma0 the tests of data snooping use."""

    W = "w"        # Baarda: the a priori sigma0, N(0, 1) / chi2(b)/b
    TAU = "tau"    # Pope: the a posteriori sigma0, tau(f) / F(b, f - b)


@dataclass
class CriticalValues:
    """Levels and critical values of the tests of one run.

    A test of dimension b gets the B-method level alpha_b (the level at which it has
    the same non-centrality lambda0 and power as the one-dimensional test at alpha0),
    capped by the family-wise Sidak level 1 - (1 - familywise)^(1/m) over the run's m
    tests (Pope); ``familywise`` None switches the cap off. Critical values are on the
    |w| scale: sqrt of the chi2(b)/b or F(b, dof) quantile, or Pope's tau quantile."""

    bmethod: BMethod
    familywise: float | None
    tests: int
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def sidak_level(self) -> float:
        return sidak(self.familywise, self.tests) if self.familywise else 1.0

    @property
    def alpha(self) -> float:
        """Level of the one-dimensional test."""
        return min(self.bmethod.alpha0, self.sidak_level)

    def level(self, b: int) -> float:
        return min(self.bmethod.alpha(b), self.sidak_level)

    def critical_w(self, b: int) -> float:
        """sqrt(chi2(b)/b) quantile at level(b): the group test with the a priori sigma0."""
        key = ("w", b)
        if key not in self._cache:
            self._cache[key] = math.sqrt(special.chdtri(b, self.level(b)) / b)
        return self._cache[key]

    def critical_tau(self, dof: int) -> float:
        """Pope's tau quantile with ``dof`` degrees of freedom at the one-dimensional level."""
        key = ("tau", dof)
        if key not in self._cache:
            self._cache[key] = tau_critical(self.alpha, dof)
        return self._cache[key]

    def critical_f(self, b: int, dof: int) -> float:
        """sqrt(F(b, dof)) quantile at level(b): the group test with an external sigma0."""
        key = ("F", b, dof)
        if key not in self._cache:
            self._cache[key] = math.sqrt(special.fdtri(b, dof, 1.0 - self.level(b)))
        return self._cache[key]



class TauVariant(StrEnum):
    """Which a posteriori sigma0 a Pope (tau) test of b bias parameters divides by.
    ``q`` is the quadratic form u'G^-1 u of the parameters (for one observation v^2/qvv),
    vtPv and f those of the adjustment (or of the unit's part)."""

    INTERNAL = "internal"     # sigma0_hat^2 = vtPv / f of the same adjustment: Pope's tau, tau(f) (b = 1)
    EXTERNAL = "external"     # sigma0_hat^2 of the adjustment with the b parameters added (the unit
                              # taken out): (vtPv - q) / (f - b); F = (q / b) / that ~ F(b, f - b)
    LEAVE_OUT = "leave-out"   # the unit is out of the adjustment already (eliminated at weight 0, or an
                              # accommodated hypothesis' parameters in it): vtPv / f; F(b, f)


def snooping_test(quad, dimension, test: Statistic, levels: CriticalValues, *, sigma0_prior: float,
                  vtpv=None, redundancy=None, variant: TauVariant = TauVariant.EXTERNAL):
    """The test of a bias of ``dimension`` b parameters with quadratic form ``quad``
    (u'G^-1 u; v^2/qvv for one observation): (statistic, critical value), both on the
    |w| scale, scalars or arrays as ``quad`` is. The one place every decision of the
    screening takes its statistics and critical values from
    (:func:`snooping_statistic`, :func:`snooping_critical`)."""
    stat = snooping_statistic(quad, dimension, test, sigma0_prior=sigma0_prior, vtpv=vtpv,
                              redundancy=redundancy, variant=variant)
    return stat, snooping_critical(dimension, test, levels, redundancy=redundancy, variant=variant,
                                   like=stat)


def snooping_statistic(quad, dimension, test: Statistic, *, sigma0_prior: float, vtpv=None, redundancy=None,
                       variant: TauVariant = TauVariant.EXTERNAL):
    """The statistic of :func:`snooping_test` on the |w| scale. w test (Baarda, a
    priori sigma0): sqrt(q / (b sigma0^2)) ~ sqrt(chi2(b)/b), |w| for b = 1. tau test
    (Pope, a posteriori), by ``variant`` (:class:`TauVariant`), with ``vtpv`` and
    ``redundancy`` f of the adjustment or of the unit's part: INTERNAL |tau| =
    sqrt(q f / vtPv); EXTERNAL sqrt(F), F = (q/b) / ((vtPv - q) / (f - b)); LEAVE_OUT
    sqrt(F), F = (q/b) / (vtPv / f). NaN where it cannot be formed (f too small, vtPv
    not above q, q NaN)."""
    scalar = np.ndim(quad) == 0 and np.ndim(dimension) == 0
    q = np.atleast_1d(np.asarray(quad, float))
    b = np.broadcast_to(np.asarray(dimension, np.int64), q.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        if test == Statistic.W:
            ratio = q / (b * sigma0_prior ** 2)
        else:
            vt = np.broadcast_to(np.asarray(vtpv, float), q.shape)
            f = np.broadcast_to(np.asarray(redundancy, float), q.shape)
            if variant == TauVariant.INTERNAL and np.any(b != 1):
                raise ValueError("Pope's internal tau is a test of one observation (b = 1)")
            # sigma0_hat^2 of the variant (module doc); not positive: no statistic
            s2 = (vt - q) / (f - b) if variant == TauVariant.EXTERNAL else vt / f
            ratio = np.where(s2 > 0, (q / b) / np.where(s2 > 0, s2, 1.0), np.nan)
        stat = np.where(np.isfinite(ratio), np.sqrt(np.maximum(ratio, 0.0)), np.nan)
    return float(stat[0]) if scalar else stat


def snooping_critical(dimension, test: Statistic, levels: CriticalValues, *, redundancy=None,
                      variant: TauVariant = TauVariant.EXTERNAL, like=None):
    """The critical value of :func:`snooping_test` on the |w| scale at the run's levels:
    w test sqrt(chi2(b)/b) (``levels.critical_w``); tau test Pope's tau(f) quantile
    (INTERNAL), sqrt(F(b, f - b)) (EXTERNAL), sqrt(F(b, f)) (LEAVE_OUT), the degrees of
    freedom at least 1. ``like``: the shape of the result (a scalar when None and the
    arguments are scalars)."""
    shape = np.shape(like) if like is not None else np.broadcast_shapes(np.shape(dimension), np.shape(redundancy)
                                                                          if redundancy is not None else ())
    scalar = shape == ()
    b = np.broadcast_to(np.asarray(dimension, np.int64), shape if shape else (1,))
    if test == Statistic.W:
        crit = _critical(levels.critical_w, b)
    else:
        f = np.broadcast_to(np.asarray(redundancy, np.int64), b.shape)
        if variant == TauVariant.INTERNAL:
            crit = _critical(levels.critical_tau, f)
        elif variant == TauVariant.EXTERNAL:
            crit = _critical(lambda bb, dof: levels.critical_f(bb, max(dof, 1)), b, f - b)
        else:
            crit = _critical(lambda bb, dof: levels.critical_f(bb, max(dof, 1)), b, f)
    return float(crit[0]) if scalar else crit


def _critical(fn, *keys) -> np.ndarray:
    """fn(*key) for every element, once per distinct key (the levels cache them too)."""
    cols = [np.asarray(k).ravel() for k in keys]
    out = np.empty(len(cols[0]))
    if not len(out):
        return out
    table = np.column_stack(cols)
    uniq, inverse = np.unique(table, axis=0, return_inverse=True)
    vals = np.array([fn(*(int(x) for x in row)) for row in uniq])
    out[:] = vals[np.asarray(inverse).ravel()]
    return out


# -- single observations ---------------------------------------------------------
def global_test(vtpv: float, sigma0_prior: float, f: int, alpha: float = 0.05) -> dict:
    """T = vtPv / sigma0^2 against the upper chi2(f) quantile."""
    stat = vtpv / sigma0_prior ** 2
    crit = float(special.chdtri(f, alpha)) if f > 0 else float("nan")
    return {"statistic": float(stat), "critical": crit, "alpha": alpha, "redundancy": int(f),
            "passed": bool(f > 0 and stat <= crit),
            "variance_factor": float(stat / f) if f > 0 else float("nan")}


@dataclass
class ObservationStatistics:
    """Per-observation statistics (arrays over all observations)."""

    v: np.ndarray
    redundancy_numbers: np.ndarray
    w: np.ndarray
    tau: np.ndarray
    t: np.ndarray
    nabla: np.ndarray
    mdb: np.ndarray
    external_reliability: np.ndarray   # normalised: delta0 sqrt((1 - r) / r)
    sigma: np.ndarray                  # a priori sigma of each observation


def observation_statistics(result, bmethod: BMethod = BMethod()) -> ObservationStatistics:
    """w, tau, t, nabla, MDB and external reliability of every observation.

    tau and t use the a posteriori sigma0 and redundancy of the observation's part."""
    obs = result.observations
    active = result.active
    v, q, r = result.v, result.qvv, result.redundancy_numbers
    s0 = result.sigma0_prior
    s0_hat = result.sigma0_of_observation()
    f = result.redundancy_of_observation().astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        sq = np.sqrt(q)
        w = np.where(sq > UNCONTROLLED * obs.sigma / s0, v / (s0 * sq), np.nan)
        raw = v / (s0_hat * sq)
        # active: raw is tau; inactive: raw is an externally studentised t with f dof
        tau = np.where(active, raw, t_to_tau(raw, f + 1))
        t = np.where(active, tau_to_t(raw, f), raw)
        tau = np.where(np.isfinite(tau), tau, np.nan)
        nabla = np.where(active, np.where(r > UNCONTROLLED, -v / r, np.nan), -v)
        mdb = np.where(r > UNCONTROLLED, bmethod.delta0 * obs.sigma / np.sqrt(r), np.inf)
        ext = np.where(r > UNCONTROLLED, bmethod.delta0 * np.sqrt(np.maximum(1 - r, 0) / r), np.inf)
        if result.correlated:
            # Baarda's test of a bias in one correlated observation: u = (P v)_i with
            # cofactor g = (P Qvv P)_ii; w = u / (sigma0 sqrt g), nabla = -u / g,
            # MDB = delta0 sigma0 / sqrt(g) (all equal to the formulas above when P is diagonal)
            c = result.weighting.clustered & active
            u, g = result.test_vector[c], result.test_cofactor[c]
            sg = np.sqrt(np.maximum(g, 0.0))
            w[c] = np.where(sg > 0, u / (s0 * sg), np.nan)
            raw_c = u / (s0_hat[c] * sg)
            tau[c] = np.where(np.isfinite(raw_c), raw_c, np.nan)
            t[c] = tau_to_t(raw_c, f[c])
            nabla[c] = np.where(g > 0, -u / g, np.nan)
            mdb[c] = np.where(g > 0, bmethod.delta0 * s0 / sg, np.inf)
    return ObservationStatistics(v, r, w, tau, t, nabla, mdb, ext, obs.sigma.copy())


def external_reliability_effect(result, i: int, bias: float) -> np.ndarray:
    """Effect of a bias in observation i on the unknowns: Qxx a_i' p_i bias."""
    a = result.jacobian[i].toarray().ravel()
    return result.normal_equations.solve(a * result.nominal_weights[i] * bias)


def correlation_column(result, j: int) -> np.ndarray:
    """rho_ij of the test statistic of observation j with those of all observations:
    Qvv_ij / sqrt(Qvv_ii Qvv_jj) (P diagonal cancels); with correlated observations
    (P Qvv P)_ij / sqrt((P Qvv P)_ii (P Qvv P)_jj), the correlation of the w-tests."""
    return correlation_columns(result, [j])[:, 0]


def correlation_columns(result, js) -> np.ndarray:
    """correlation_column for several observations at once (n x k, one solve)."""
    js = [int(j) for j in js]
    if result.correlated and any(result.active[j] for j in js):
        return np.column_stack([correlation_column_correlated(result, j) if result.active[j]
                                else _plain_correlation(result, j) for j in js])
    rho = result.qvv_columns(js)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if np.all(result.qvv[js] >= 0):
            scale = 1.0 / np.sqrt(result.qvv)         # in place: n x k is large
            rho *= scale[:, None]
            rho *= scale[js][None, :]
            finite = bool(np.all(np.isfinite(scale)))
        else:
            rho = rho / np.sqrt(result.qvv[:, None] * result.qvv[js][None, :])
            finite = False
    if not finite:                                # some qvv_ii <= 0: 0/0 and x/0 there
        np.nan_to_num(rho, copy=False)
    return np.clip(rho, -1.0, 1.0, out=rho)


def _plain_correlation(result, j: int) -> np.ndarray:
    col = result.qvv_column(j)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = col / np.sqrt(result.qvv * result.qvv[j])
    return np.clip(np.nan_to_num(rho), -1.0, 1.0)


def correlation_column_correlated(result, j: int) -> np.ndarray:
    col = result.test_cofactor_column(j)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = col / np.sqrt(result.test_cofactor * result.test_cofactor[j])
    return np.clip(np.nan_to_num(rho), -1.0, 1.0)


# -- groups (test units) -----------------------------------------------------------
def discrepancy_cofactor(result, rows) -> np.ndarray:
    """Cofactor of the discrepancies of the eliminated (weight 0) observations ``rows``
    against the solution: K = Q_ll + A_rows Qxx A_rows' (m x m, one solve with m
    right-hand sides; rows in any part of the block). Their joint test is
    T = d' K^-1 d / (m sigma0^2) with d their discrepancies (``result.v``)."""
    rows = np.asarray(rows, np.int64)
    z = result.normal_equations.solve_rows(rows, result.jacobian)
    h = np.asarray(result.jacobian[rows] @ z)
    ii, jj = np.meshgrid(rows, rows, indexing="ij")
    if result.correlated:
        q = result.weighting.cofactor_pairs(ii.ravel(), jj.ravel()).reshape(len(rows), len(rows))
    else:
        q = np.diag(1.0 / result.nominal_weights[rows])
    k = q + h
    return 0.5 * (k + k.T)


@dataclass
class UnitTests:
    """Tests of groups of observations (a point's coordinates), one row per unit: the
    quadratic form of each unit's bias and the adjustment it is tested in; the
    statistics follow from :func:`snooping_statistic`."""

    members: IndexGroups          # the observations tested (checkable members) of each unit
    dimension: np.ndarray         # b
    quadratic: np.ndarray         # q = v' Qvv^-1 v (u' G^-1 u correlated; the discrepancies inactive); NaN: none
    vtpv: np.ndarray              # vtPv of the unit's part of the block
    redundancy: np.ndarray        # f of the unit's part
    active: np.ndarray            # the unit is in the adjustment (False: eliminated, re-tested leave-one-out)
    sigma0_prior: float
    nabla: np.ndarray             # estimated errors, one per member (flat, as members.flat)
    checkable: np.ndarray         # False: all members below the minimum redundancy

    @property
    def variant(self) -> np.ndarray:
        """The tau test of each unit: EXTERNAL in the adjustment, LEAVE_OUT when out of it."""
        return np.where(self.active, TauVariant.EXTERNAL, TauVariant.LEAVE_OUT)

    @property
    def statistic(self) -> np.ndarray:
        """T = q / (b sigma0^2) ~ chi2(b)/b with the a priori sigma0 (the w test squared)."""
        return snooping_statistic(self.quadratic, self.dimension, Statistic.W, sigma0_prior=self.sigma0_prior) ** 2

    @property
    def statistic_external(self) -> np.ndarray:
        """F with the a posteriori sigma0 of the adjustment without the unit (the tau test
        squared: F(b, f - b) in the adjustment, F(b, f) out of it)."""
        out = np.full(len(self.quadratic), np.nan)
        for variant in (TauVariant.EXTERNAL, TauVariant.LEAVE_OUT):
            sel = (self.active if variant == TauVariant.EXTERNAL else ~self.active) & (self.dimension > 0)
            out[sel] = snooping_statistic(self.quadratic[sel], self.dimension[sel], Statistic.TAU,
                                          sigma0_prior=self.sigma0_prior, vtpv=self.vtpv[sel],
                                          redundancy=self.redundancy[sel], variant=variant) ** 2
        return out

    def nabla_of(self, k: int) -> np.ndarray:
        """The estimated error vector of unit k (units of the observations)."""
        return self.nabla[self.members.start[k]:self.members.start[k + 1]]


def unit_tests(result, units, min_redundancy: float = 0.0) -> UnitTests:
    """Group tests of ``units`` (IndexGroups, or lists of observation indices in one
    neighbourhood).

    Members with r below ``min_redundancy`` are left out of their unit's test (they are
    not checkable); a unit with no member left gets statistic nan and checkable False.
    Active units: T = v' Qvv^-1 v / (b sigma0^2); with correlated members the general
    T = u' G^-1 u / (b sigma0^2), u = C'P v, G = C'P Qvv P C (Baarda's test of a bias in
    the unit; the same T when P is diagonal); inactive units (all members weight 0): the
    discrepancies with their cofactor Q_ll + A Qxx A'.
    """
    if not isinstance(units, IndexGroups):
        units = IndexGroups.from_lists(units)
    r = result.redundancy_numbers
    s0 = result.sigma0_prior
    members = units.keep(r[units.flat] >= min_redundancy) if min_redundancy > 0 else units
    m = len(members)
    dim = members.sizes
    quadratic = np.full(m, np.nan)
    nabla = np.full(len(members.flat), np.nan)
    s0_hat = result.sigma0_of_observation()
    f_obs = result.redundancy_of_observation()
    first = members.first()
    general = np.zeros(m, bool)
    if result.correlated:
        clustered = result.weighting.clustered
        general = (dim > 0) & result.active[np.maximum(first, 0)] & \
            (members.reduce(clustered[members.flat].astype(float), np.maximum, 0.0) > 0)
        for k in np.flatnonzero(general):
            idx = members[k]
            b = len(idx)
            g = result.test_cofactor_block(idx)
            if np.linalg.cond(g) >= COND_LIMIT:
                continue
            u = result.test_vector[idx]
            sol = np.linalg.solve(g, u)
            quadratic[k] = float(u @ sol)
            nabla[members.start[k]:members.start[k + 1]] = -sol
    for b in np.unique(dim):
        if b == 0:
            continue
        which = np.flatnonzero((dim == b) & ~general)
        if not len(which):
            continue
        idx = members.padded(which, b)                             # (mb, b)
        ii = np.repeat(idx, b, axis=1).reshape(-1)
        jj = np.tile(idx, (1, b)).reshape(-1)
        q = result.qvv_pairs(ii, jj).reshape(len(which), b, b)
        v = result.v[idx]                                          # (mb, b)
        ev = np.linalg.eigvalsh(q)                                 # symmetric: cheaper than cond (svd)
        with np.errstate(invalid="ignore", divide="ignore"):
            ok = (ev[:, 0] > 0) & (ev[:, -1] < COND_LIMIT * ev[:, 0])
        qs = np.where(ok[:, None, None], q, np.eye(b))
        sol = np.linalg.solve(qs, v[:, :, None])[:, :, 0]          # Q^-1 v
        quad = np.einsum("ki,ki->k", v, sol)
        act = result.active[idx[:, 0]]
        p = result.nominal_weights[idx]
        nab = np.where(act[:, None], -sol / p, -v)
        good = which[ok]
        quadratic[good] = quad[ok]
        pos = members.start[good][:, None] + np.arange(b)[None, :]
        nabla[pos] = nab[ok]
    checkable = dim > 0
    at = np.maximum(first, 0)
    f = f_obs[at].astype(float) if m else np.zeros(0)
    vtpv = s0_hat[at] ** 2 * f if m else np.zeros(0)
    active = result.active[at] if m else np.zeros(0, bool)
    return UnitTests(members, dim, quadratic, vtpv, f, active, s0, nabla, checkable)
