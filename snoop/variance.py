"""*Test* the priors: variance components per observation group.

Real priors are often only scales (manual marks 0.5 px, automatic points 1 px; a
camera file's sigma ten times too small), and then the global test and every w say
more about the priors than about blunders. With the observations split into groups k
(``FunctionalModel.variance_groups``: the kind; image points by their mark class), the
variance factor of group k is estimated by Foerstner's estimator

    s_k^2 = v_k' P_k v_k / (sigma0^2 r_k),    r_k = sum of the redundancy numbers of group k

(r_k = tr (Qvv P)_kk; the r_k add up to the redundancy f), iterated: the group's a
priori sigmas are multiplied by s_k and the block adjusted again, until no s_k differs
from 1 by more than ``tolerance``. Its fixed point solves the REML (restricted maximum
likelihood) score equations tr(W Q_k) = v'P Q_k P v, i.e. it is the estimate Helmert's
method converges to. The factor ``factor`` multiplies the group's a priori sigmas
(sigma0 stays); its standard deviation is factor / sqrt(2 r_k). A group with r_k below
MIN_GROUP_REDUNDANCY cannot be estimated: its factor stays 1 and it is flagged.

Entry point: :func:`estimate_variance_components` (a model and its sigma0; the loop's
clean solution: ``x0`` its unknowns).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from snoop.adjustment import AdjustmentResult, AdjustOptions, adjust
from snoop.problem import FunctionalModel

MIN_GROUP_REDUNDANCY = 1.0     # a group needs this much redundancy to have its variance estimated
MAX_ITERATIONS = 30
TOLERANCE = 1e-4


@dataclass
class VarianceComponent:
    """One observation group: its estimated factor on the a priori sigmas."""

    group: str
    observations: int             # active observations of the group
    redundancy: float             # r_k, the sum of their redundancy numbers
    vtpv: float                   # v_k' P_k v_k with the a priori weights (as AdjustmentResult.vtpv)
    factor: float                 # s_k: the a priori sigmas of the group times this
    sigma: float                  # standard deviation of s_k: s_k / sqrt(2 r_k)
    estimable: bool = True
    prior_sigma: float = float("nan")   # median a priori sigma of the group (units of its observations)

    @property
    def variance(self) -> float:
        """s_k^2, the variance factor of the group."""
        return self.factor ** 2


@dataclass
class VarianceComponents:
    """The result: one :class:`VarianceComponent` per group, the iterations, and the
    adjustment with the estimated factors on the sigmas."""

    components: list
    iterations: int
    converged: bool
    result: AdjustmentResult = field(repr=False)
    scale: np.ndarray = field(repr=False, default=None)    # per observation: the factor of its group

    def factor_of(self, group: str) -> float:
        return next(c.factor for c in self.components if c.group == group)

    def summary(self) -> str:
        lines = [f"variance components ({'converged' if self.converged else 'not converged'} after "
                 f"{self.iterations} iteration(s); factor on the a priori sigmas):"]
        for c in self.components:
            lines.append(f"  {c.group:<28} n {c.observations:6d}  r {c.redundancy:9.2f}  factor "
                         + (f"{c.factor:.4f} +- {c.sigma:.4f}" if c.estimable else "- (not estimable)"))
        return "\n".join(lines)


def estimate_variance_components(model: FunctionalModel, sigma0: float, groups=None,
                                 options: AdjustOptions | None = None, x0=None,
                                 max_iterations: int = MAX_ITERATIONS,
                                 tolerance: float = TOLERANCE) -> VarianceComponents:
    """Estimate one variance factor per observation group (module doc). ``groups``: a
    label per observation ("" for none; default ``model.variance_groups()``).
    Eliminated (weight 0) observations take no part. A correlated cluster must lie in
    one group."""
    obs = model.observations
    labels = np.asarray(model.variance_groups() if groups is None else groups, dtype=object)
    if len(labels) != len(obs):
        raise ValueError(f"variance groups: {len(labels)} labels for {len(obs)} observations")
    for idx, _cov in model.covariance_blocks:
        if len(set(labels[np.asarray(idx)])) > 1:
            raise ValueError("variance groups: a correlated cluster spans several groups")
    names = [g for g in dict.fromkeys(labels) if g != ""]
    member = {g: np.flatnonzero(labels == g) for g in names}
    scale = np.ones(len(obs))
    result = adjust(model, sigma0, options, x0=x0)
    converged, it = False, 0
    estimable = {}
    for it in range(1, max_iterations + 1):
        factors, estimable = _factors(result, member, sigma0)
        step = max((abs(f - 1.0) for g, f in factors.items() if estimable[g]), default=0.0)
        for g, f in factors.items():
            if estimable[g]:
                scale[member[g]] *= f
        if step <= tolerance:
            converged = True
            break
        result = adjust(model, sigma0, options, x0=result.x, sigma_scale=scale)
    comps = []
    active = result.active & ~obs.constraint
    for g in names:
        rows = member[g][active[member[g]]]
        r_k = float(result.redundancy_numbers[rows].sum())
        vtpv = _group_vtpv(result, rows)
        f = float(scale[member[g]][0]) if len(member[g]) else 1.0
        comps.append(VarianceComponent(
            group=str(g), observations=len(rows), redundancy=r_k, vtpv=vtpv * f ** 2,
            factor=f if estimable.get(g, False) else 1.0,
            sigma=f / np.sqrt(2 * r_k) if estimable.get(g, False) and r_k > 0 else float("nan"),
            estimable=bool(estimable.get(g, False)),
            prior_sigma=float(np.median(obs.sigma[member[g]])) if len(member[g]) else float("nan")))
    return VarianceComponents(comps, it, converged, result, scale)


def _group_vtpv(result, rows) -> float:
    """v_k' P_k v_k with the weights of ``result`` (a correlated cluster: its block)."""
    if not len(rows):
        return 0.0
    if result.correlated:
        return float(result.v[rows] @ result.test_vector[rows])
    return float(np.sum(result.weights[rows] * result.v[rows] ** 2))


def _factors(result, member: dict, sigma0: float) -> tuple[dict, dict]:
    """s_k = sqrt(v_k'P_k v_k / (sigma0^2 r_k)) of every group in ``result``."""
    obs = result.observations
    active = result.active & ~obs.constraint
    factors, estimable = {}, {}
    for g, idx in member.items():
        rows = idx[active[idx]]
        r_k = float(result.redundancy_numbers[rows].sum()) if len(rows) else 0.0
        ok = r_k >= MIN_GROUP_REDUNDANCY
        estimable[g] = ok
        factors[g] = float(np.sqrt(_group_vtpv(result, rows) / (sigma0 ** 2 * r_k))) if ok else 1.0
    return factors, estimable
