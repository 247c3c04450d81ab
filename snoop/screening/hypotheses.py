"""*Test* and *decide*, beyond single observations: systematic errors as hypotheses.

A model offers :class:`snoop.problem.Hypothesis` records (``FunctionalModel.hypotheses``):
a bias C nabla on the computed values of a group of observations: a shift of one image,
or of one class of its marks; a fixed control point that is wrong as a whole (freed, as
if it were a new point); a planar model deformed beyond its similarity. Baarda's test of
such a bias (Teunissen's generalised w-test):

    u = C'P v,   G = C'P Qvv P C = C'PC - (A'PC)' Qxx (A'PC),   T = u' G^-1 u / (b sigma0^2)

with estimate nabla = -G^-1 u (units of the parameters), T ~ chi2(b)/b under H0; with
the tau test the external version F(b, f - b). The statistic on the |w| scale sqrt(T)
is compared with the critical value of dimension b (the B-method level capped by the
family-wise level over the run's unit tests and tested hypotheses), so that a
hypothesis of many parameters must explain correspondingly more.

Cost: b solves per hypothesis. A hypothesis is tested only when its observations
suggest it and it could win: at least two of its test units have |w| above
SUSPICIOUS_W, one of its proxy ratios (:func:`candidates`: the coherent part of its
residuals, or their sum of squares) reaches PROXY_MARGIN of the run's largest single
ratio, and one (the coherent one, or the sum of squares without its largest unit's
share) reaches PROXY_MARGIN of 1; of those, the MAX_TESTED with the largest coherent
proxy are tested exactly.
Blocks without systematic errors cost almost nothing extra and their results do not
change (a single blunder's own test beats every group containing it).

Accepting a hypothesis *accommodates* it (:mod:`snoop.screening.accommodate`):
:class:`snoop.models.augmented.AugmentedModel` adds its b parameters to the functional
model (their columns are C), instead of removing observation after observation.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from snoop.problem import Hypothesis
from snoop.screening.settings import ScreenSettings
from snoop.statistics import (COND_LIMIT, CriticalValues, Statistic, TauVariant, snooping_critical,
                              snooping_statistic, snooping_test)

SUSPICIOUS_W = 2.0          # |w| from which a unit counts as suspicious for the candidate filter
PROXY_MARGIN = 0.8          # a candidate is tested when its proxy ratio reaches this share of the ratio to beat
MAX_TESTED = 8              # hypotheses tested exactly per run (the largest proxy ratios)
HYPOTHESIS_AMBIGUITY = 0.9  # canonical correlation from which two hypothesis tests cannot be told apart
TIE_RATIO = 1e-3            # relative difference of ratios below which two equivalent hypotheses tie
TIE_RHO = 0.999             # ... and the canonical correlation from which they are equivalent


@dataclass
class HypothesisTest:
    """The test of one hypothesis in one run."""

    hypothesis: Hypothesis
    statistic: float              # sqrt(T) (w test) or sqrt(T_ext) (tau test): the |w| scale
    critical: float
    ratio: float
    estimate: np.ndarray          # nabla, units of the parameters
    sigma: np.ndarray             # a posteriori standard deviations of nabla
    _g: np.ndarray = field(repr=False, default=None)
    _cp: sp.spmatrix = field(repr=False, default=None)    # P C (n x b, sparse)
    _z: np.ndarray = field(repr=False, default=None)      # Qxx A'PC (u x b)
    _atpc: np.ndarray = field(repr=False, default=None)   # A'PC (u x b)
    rivals: list = field(default_factory=list)            # the hypotheses it cannot be told apart from
    levels: CriticalValues | None = field(repr=False, default=None)  # the run's levels it was tested at
    redundancy_number: float = float("nan")   # the share of it the adjustment does not absorb (below)
    mean_redundancy: float = float("nan")     # the mean share over its directions (below)

    @property
    def significant(self) -> bool:
        return bool(np.isfinite(self.ratio) and self.ratio > 1.0)

    @property
    def label(self) -> str:
        return self.hypothesis.label


def candidates(hyps: list, result, stats, tests) -> list:
    """The hypotheses whose observations suggest them (module doc), each with two proxy
    statistics: T~ = sum over its columns c of (c'Pv)^2 / (sum c_i^2 (PQvvP)_ii) / (b
    sigma0^2), the test as if its columns were uncorrelated with the rest (the coherent
    part of the residuals: a shift needs residuals of one sign, a whole image of noise
    scores nothing), and the excess of sum w^2 over its m observations above noise,
    (sum w^2 - (m - b)) / b (what it could explain if the rest absorbed nothing: a
    stretch of projection centres whose signs a drift polynomial has mixed), also
    without its largest unit's share (what it could explain beyond its best single
    blunder). Returns [(hypothesis, the quadratic form of T~ (T~ b sigma0^2), excess,
    excess beyond the best unit)]."""
    if not hyps:
        return []
    w = np.nan_to_num(stats.w, nan=0.0)
    act = result.active
    if result.test_vector is not None:
        pv, q = result.test_vector, result.test_cofactor
    else:
        pv, q = result.weights * result.v, result.weights * result.redundancy_numbers
    pv = np.where(act, np.nan_to_num(pv), 0.0)
    q = np.where(act, np.nan_to_num(q), 0.0)
    unit_of = tests.units_of_observations()
    suspicious = act & (np.abs(w) > SUSPICIOUS_W)
    # all hypotheses at once: their columns side by side (n x sum b), their rows
    parts = [h.triplets() for h in hyps]
    dims = np.array([h.dimension for h in hyps], np.int64)
    col_start = np.concatenate([[0], np.cumsum(dims)[:-1]])
    rr = np.concatenate([p[0] for p in parts])
    cc = np.concatenate([p[1] + off for p, off in zip(parts, col_start)])
    vv = np.concatenate([p[2] for p in parts])
    num = np.bincount(cc, weights=vv * pv[rr], minlength=int(dims.sum())) ** 2
    den = np.bincount(cc, weights=vv * vv * q[rr], minlength=int(dims.sum()))
    with np.errstate(invalid="ignore", divide="ignore"):
        t_col = np.where(den > 0, num / den, 0.0)
    q_coherent = np.add.reduceat(t_col, col_start)
    mrows = np.concatenate([np.asarray(h.rows, np.int64) for h in hyps])
    mh = np.repeat(np.arange(len(hyps)), [len(h.rows) for h in hyps])
    w2 = (w * w * act)[mrows]
    t_sum = np.bincount(mh, weights=w2, minlength=len(hyps))
    # ... less its largest unit's share: what it explains beyond its best single blunder
    units = np.where(unit_of[mrows] >= 0, unit_of[mrows], len(w) + mrows)
    pair, pair_of = np.unique(mh * (2 * len(w) + 1) + units, return_inverse=True)
    pair_w2 = np.bincount(pair_of, weights=w2, minlength=len(pair))
    pair_m = np.bincount(pair_of, weights=act[mrows].astype(float), minlength=len(pair))
    owner = pair // (2 * len(w) + 1)
    top = np.full(len(hyps), -1, np.int64)            # the pair (unit) with the largest sum of w^2
    order = np.lexsort((pair_w2, owner))
    top[owner[order]] = order
    best_w2 = np.where(top >= 0, pair_w2[np.maximum(top, 0)], 0.0)
    best_m = np.where(top >= 0, pair_m[np.maximum(top, 0)], 0.0)
    m = np.bincount(mh, weights=act[mrows].astype(float), minlength=len(hyps))
    # the excess over what noise gives its m observations (m - b of them are not explained)
    excess = np.maximum(t_sum - np.maximum(m - dims, 0), 0.0) / dims
    beyond = np.maximum(t_sum - best_w2 - np.maximum(m - best_m - dims, 0), 0.0) / dims
    sus = suspicious[mrows] & (unit_of[mrows] >= 0)
    pairs = np.unique(np.column_stack([mh[sus], unit_of[mrows[sus]]]), axis=0)
    n_suspicious = np.bincount(pairs[:, 0], minlength=len(hyps)) if len(pairs) else np.zeros(len(hyps), np.int64)
    return [(h, float(q_coherent[k]), float(excess[k]), float(beyond[k]))
            for k, h in enumerate(hyps) if n_suspicious[k] >= 2]


def test_hypotheses(model, result, settings: ScreenSettings, tests, stats, to_beat: float = 0.0,
                    skip=frozenset(), memo: dict | None = None) -> list:
    """Test the candidate hypotheses of ``model`` in ``result`` that could beat the
    single ratio ``to_beat`` (see the module doc), except those whose key is in
    ``skip``; HypothesisTest records, largest ratio first.

    ``memo`` (kept by the loop from run to run): a hypothesis tested before on the same
    model is not tested again while its ratio then, plus what the change of its
    observations' w since can add (sqrt(sum dw^2 / b) / critical), stays below the ratio
    it must beat: a screening of many blunders does not test the same image shifts in
    every run."""
    if memo is not None and memo.get("model") != (id(model), len(model.observations)):
        memo.clear()
        memo["model"] = (id(model), len(model.observations))
    cands = candidates([h for h in model.hypotheses(result.x) if h.key not in skip], result, stats, tests)
    if not cands:
        return []
    w = np.nan_to_num(stats.w, nan=0.0)
    levels = CriticalValues(settings.bmethod(), settings.familywise, tests.tested + len(cands))
    f = max(int(result.redundancy), 1)
    ranked_cands = []
    for h, q_coherent, t_sum, t_beyond in cands:
        b = h.dimension
        crit = snooping_critical(b, settings.test, levels, redundancy=f)
        # the proxies on the w scale (the a priori sigma0), whichever test decides
        coherent = snooping_statistic(q_coherent, b, Statistic.W, sigma0_prior=result.sigma0_prior)
        proxy = coherent / crit
        # it could beat the largest single unit, and could stay significant without its best member
        if max(coherent, np.sqrt(t_sum)) / crit > PROXY_MARGIN * max(to_beat, 1.0) and \
                max(coherent, np.sqrt(t_beyond)) / crit > PROXY_MARGIN:
            ranked_cands.append((proxy, h, crit))
    ranked_cands.sort(key=lambda t: -t[0])           # the coherent proxy decides which are tested
    need = max(to_beat, 1.0)
    if memo is not None:
        kept = []
        for proxy, h, crit in ranked_cands:
            seen = memo.get(h.key)
            rows = np.asarray(h.rows, np.int64)
            if seen is not None and np.array_equal(seen[2], rows):
                reach = seen[0] + np.sqrt(np.sum((w[rows] - seen[1]) ** 2) / h.dimension) / crit
                if reach < need:
                    continue
            kept.append((proxy, h, crit))
        ranked_cands = kept
    chosen = ranked_cands[:MAX_TESTED]
    columns = [h.matrix() for _, h, _ in chosen]
    parts = _parts_many(columns, result)
    out = [_test(h, result, settings, crit, cd, pt) for (_, h, crit), cd, pt in zip(chosen, columns, parts)]
    for t in out:
        t.levels = levels
    if memo is not None:
        for t in out:
            if np.isfinite(t.ratio):
                rows = np.asarray(t.hypothesis.rows, np.int64)
                memo[t.hypothesis.key] = (t.ratio, w[rows].copy(), rows.copy())
    out.sort(key=lambda t: -t.ratio if np.isfinite(t.ratio) else np.inf)
    return out


class HypothesisColumns(NamedTuple):
    """The products of a hypothesis' columns C (sparse n x b) that its test needs."""

    pc: sp.spmatrix         # P C
    u: np.ndarray           # C'P v
    atpc: np.ndarray        # A'P C
    qxx_atpc: np.ndarray    # Qxx A'P C
    g: np.ndarray           # C'P Qvv P C (symmetrised)


def _parts(cd: sp.spmatrix, result) -> HypothesisColumns:
    """:class:`HypothesisColumns` of the columns ``cd`` (sparse n x b: a hypothesis
    touches a few rows of a large block)."""
    return _parts_many([cd], result)[0]


def _dense(m) -> np.ndarray:
    return m.toarray() if sp.issparse(m) else np.asarray(m)


def _parts_many(columns: list, result) -> list:
    """:func:`_parts` of several hypotheses, with one multi-column solve for all."""
    if not columns:
        return []
    pmat = result.weighting.matrix() if result.weighting is not None else result.weights
    if not sp.issparse(pmat):
        pmat = sp.diags(np.asarray(pmat, float))          # diagonal weights: the vector
    firsts = []
    for cd in columns:
        cp = sp.csc_matrix(pmat @ cd)
        firsts.append((cp, _dense(cp.T @ result.v).ravel(), _dense(result.jacobian.T @ cp)))
    z_all = result.normal_equations.solve(np.hstack([atpc for _, _, atpc in firsts]))
    out, k = [], 0
    for cd, (cp, u, atpc) in zip(columns, firsts):
        z = z_all[:, k:k + atpc.shape[1]]
        k += atpc.shape[1]
        g = _dense(cd.T @ cp) - atpc.T @ z
        out.append(HypothesisColumns(cp, u, atpc, z, 0.5 * (g + g.T)))
    return out


def _statistic(quad: float, b: int, result, settings: ScreenSettings, extra_b: int = 0) -> float:
    """sqrt(T) of a quadratic form u'G^-1u of dimension b (tau: external, over the
    redundancy left after b + extra_b more unknowns)."""
    return snooping_statistic(quad, b, settings.test, sigma0_prior=result.sigma0_prior, vtpv=result.vtpv,
                              redundancy=result.redundancy - extra_b)


def _test(h: Hypothesis, result, settings: ScreenSettings, crit: float, cd: sp.spmatrix | None = None,
          parts: tuple | None = None) -> HypothesisTest:
    """The test of ``h`` (``cd``, ``parts``: its columns C and :func:`_parts`, when
    made already)."""
    b = h.dimension
    if cd is None:
        cd = h.matrix()
    cp, u, atpc, z, g = _parts(cd, result) if parts is None else parts
    try:
        ginv_u = np.linalg.solve(g, u)
        ginv = np.linalg.inv(g)
    except np.linalg.LinAlgError:
        return HypothesisTest(h, np.nan, crit, np.nan, np.full(b, np.nan), np.full(b, np.nan), g, cp, z, atpc)
    stat = _statistic(float(u @ ginv_u), b, result, settings)
    s0 = result.sigma0_or_prior
    sigma = s0 * np.sqrt(np.maximum(np.diag(ginv), 0.0))
    # the analogue of r_i: the smallest generalised eigenvalue of G against C'PC (1: the
    # adjustment absorbs none of the bias, 0: all of it; its tests lose log10(1/r) digits)
    # and their mean, the analogue of a unit's mean r (what decides whether it is checkable)
    try:
        eig = np.real(scipy.linalg.eigvals(g, _dense(cd.T @ cp)))
        r_h, r_mean = float(np.min(eig)), float(np.mean(eig))
    except (np.linalg.LinAlgError, ValueError):
        r_h = r_mean = float("nan")
    return HypothesisTest(h, stat, crit, float(stat / crit) if crit > 0 else np.nan, -ginv_u, sigma, g, cp, z,
                          atpc, redundancy_number=r_h, mean_redundancy=r_mean)


def ranked_members(test: HypothesisTest, tests) -> list:
    """The RunTests rows of the checkable active units among those the hypothesis
    touches, the most suspicious (largest single ratio) first."""
    rows = np.asarray(test.hypothesis.rows, np.int64)
    unit_of = tests.units_of_observations()
    units = np.unique(unit_of[rows])
    units = units[(units >= 0)]
    units = units[tests.active[units] & tests.checkable[units] & np.isfinite(tests.ratio[units])]
    order = np.lexsort((units, -tests.ratio[units]))
    return [int(k) for k in units[order]]


def given_blunders(test: HypothesisTest, result, settings: ScreenSettings, tests, units) -> tuple[float, float]:
    """``test``'s hypothesis against single blunders in ``units`` (RunTests rows): the
    ratio of the hypothesis given those blunders, the test of C with the units' rows as
    further bias parameters E, T = (q([C E]) - q(E)) / (b sigma0^2), q the quadratic
    form u'G^-1u (below 1: the blunders explain what the hypothesis does, a model
    "deformed" by two bad points, a shifted image by bad marks; NaN when the hypothesis
    cannot be estimated once they are taken out); and the ratio of the blunders' own
    joint test q(E) at the run's level for their dimension (the explanation the
    hypothesis competes with)."""
    h = test.hypothesis
    rows_e = np.unique(np.concatenate([np.asarray(tests.tested_groups[k], np.int64) for k in units]))
    n = len(result.v)
    e = sp.csc_matrix((np.ones(len(rows_e)), (rows_e, np.arange(len(rows_e)))), shape=(n, len(rows_e)))
    cd = sp.hstack([h.matrix(), e]).tocsc()
    _, u, _, _, g = _parts(cd, result)
    b, d = h.dimension, len(rows_e)
    try:
        q_e = float(u[b:] @ np.linalg.solve(g[b:, b:], u[b:]))
    except np.linalg.LinAlgError:
        return np.nan, np.nan
    joint, crit_e = snooping_test(q_e, d, settings.test, test.levels, sigma0_prior=result.sigma0_prior,
                                  vtpv=result.vtpv, redundancy=int(result.redundancy))
    joint_ratio = joint / crit_e if np.isfinite(joint) and crit_e > 0 else np.nan
    if np.linalg.cond(g) >= COND_LIMIT:
        return np.nan, joint_ratio
    q_full = float(u @ np.linalg.solve(g, u))
    stat = _statistic(q_full - q_e, b, result, settings, extra_b=d)
    return (stat / test.critical if test.critical > 0 else np.nan), joint_ratio


def explained_by_blunders(test: HypothesisTest, result, settings: ScreenSettings, tests,
                          largest: int | None) -> tuple[bool, list]:
    """Whether single blunders explain what ``test``'s hypothesis of b parameters does,
    so that they go first and the hypothesis is not accepted. It must stay significant
    given a blunder in its most suspicious member, and given one in the run's largest
    unit ``largest`` (a RunTests row or None); and it must explain more than b blunders
    among its members, its b most suspicious units: its ratio above theirs jointly, or
    still significant given them (two bad points of one model are two blunders, not a
    deformed model). Returns (explained, [record per alternative])."""
    members = ranked_members(test, tests)
    b = test.hypothesis.dimension
    checks = []
    if members:
        checks.append((members[:1], "conditional"))
    if len(members) > 1 and b > 1:
        checks.append((members[:b], "conditional or ratio"))
    if largest is not None and [largest] != members[:1]:
        checks.append(([largest], "conditional"))
    explained, records = False, []
    for units, rule in checks:
        given, joint = given_blunders(test, result, settings, tests, units)
        beaten = not (np.isfinite(given) and given > 1.0)
        if rule == "conditional or ratio":
            beaten = beaten and not (np.isfinite(joint) and test.ratio > joint)
        explained |= beaten
        records.append({"unit": ", ".join(tests.row(k).label() for k in units), "ratio": given,
                        "joint_ratio": joint, "explains_it": bool(beaten)})
    return explained, records


def rivals(best: HypothesisTest, others: list, limit: float = HYPOTHESIS_AMBIGUITY) -> list:
    """The other tested hypotheses that cannot be told apart from ``best``: their tests'
    canonical correlation (the largest singular value of G1^-1/2 K12 G2^-1/2, with
    K12 = C1'P Qvv P C2 = C1'P C2 - (A'P C1)' Qxx (A'P C2)) reaches ``limit``."""
    out = []
    try:
        l1 = np.linalg.cholesky(best._g)
    except np.linalg.LinAlgError:
        return out
    c1 = best.hypothesis.matrix()
    for o in others:
        if o is best or o._g is None:
            continue
        try:
            l2 = np.linalg.cholesky(o._g)
        except np.linalg.LinAlgError:
            continue
        k12 = _dense(c1.T @ o._cp) - best._atpc.T @ o._z
        m = np.linalg.solve(l1, k12) @ np.linalg.inv(l2).T
        rho = float(np.linalg.svd(m, compute_uv=False).max()) if m.size else 0.0
        if rho >= limit:
            out.append({"kind": o.hypothesis.kind, "label": o.label, "ratio": o.ratio, "rho": min(rho, 1.0)})
    return out


def break_ties(tested: list) -> list:
    """``tested`` (largest ratio first) with the tie at the top broken: hypotheses the
    data cannot tell apart (canonical correlation >= TIE_RHO) with ratios equal to within
    TIE_RATIO explain the data equally well, and the best controlled one (the largest
    redundancy number: the adjustment absorbs least of it, usually the one that touches
    fewer observations) goes first. sxb's image 5: a shift of its 5 manual marks and of
    its 180 automatic marks are one hypothesis up to the image's orientation; the manual
    marks (r 0.22 against 0.04) are named."""
    if len(tested) < 2 or not np.isfinite(tested[0].ratio):
        return tested
    top = tested[0]
    near = [t for t in tested[1:] if np.isfinite(t.ratio) and t.ratio >= top.ratio * (1 - TIE_RATIO)]
    if not near:
        return tested
    tied = {r["label"] for r in rivals(top, near, TIE_RHO)}
    group = [top] + [t for t in near if t.label in tied]
    best = max(group, key=lambda t: (np.nan_to_num(t.redundancy_number, nan=-1.0), t.ratio))
    return [best] + [t for t in tested if t is not best]


# -- the clean solution -----------------------------------------------------------------
def retest_accommodated(model, result, settings: ScreenSettings, tests: int) -> dict:
    """The accommodated hypotheses tested again in the clean solution: their estimate
    nabla with its cofactor block Q (of Qxx), T = nabla' Q^-1 nabla / (b sigma0^2) (the
    tau test: over the a posteriori sigma0^2, F(b, f)); the same statistic as the test
    that accepted it, now with every other decision of the loop made. ``tests``: the
    number of unit tests of the run (the family-wise cap). Returns {key: HypothesisRetest}
    (kind ``hypothesis``; ``nabla`` and ``mdb`` are vectors there: see ``estimate``)."""
    from snoop.screening.testing import HypothesisRetest
    if not model.accepted:
        return {}
    levels = CriticalValues(settings.bmethod(), settings.familywise, tests + len(model.accepted))
    out, k = {}, model.u_base
    u = len(model.parameters)
    f = result.redundancy
    for h in model.accepted:
        b = h.dimension
        idx = np.arange(k, k + b)
        k += b
        e = np.zeros((u, b))
        e[idx, np.arange(b)] = 1.0
        q = result.normal_equations.solve(e)[idx]
        q = 0.5 * (q + q.T)
        est = result.x[idx]
        try:
            quad = float(est @ np.linalg.solve(q, est))
        except np.linalg.LinAlgError:
            quad = np.nan
        stat, crit = snooping_test(quad, b, settings.test, levels, sigma0_prior=result.sigma0_prior,
                                   vtpv=result.vtpv, redundancy=int(f), variant=TauVariant.LEAVE_OUT)
        ratio = stat / crit if np.isfinite(stat) else np.nan
        s0 = result.sigma0_or_prior
        sigma = s0 * np.sqrt(np.maximum(np.diag(q), 0.0))
        dominant = int(np.argmax(np.abs(est) / np.where(sigma > 0, sigma, np.inf))) if b else 0
        rows = [int(i) for i in h.rows]
        out[h.key] = HypothesisRetest.of(h, rows, float(stat), float(crit), float(ratio),
                                         h.names[dominant] if b else "", est.copy(), sigma)
    return out
