"""The *adjuster*: Gauss-Markov estimation by (Gauss-Newton iterated) least squares.

Model-agnostic: any :class:`snoop.problem.FunctionalModel` plugs in. The entry point is
:func:`adjust`, which returns an :class:`AdjustmentResult` with the estimates, residuals
v = f(x_hat) - l (computed minus observed), vtPv, the a posteriori sigma0, the
redundancy, diag(Qvv) and the redundancy numbers of every observation, per connected
part of the block as well as overall. Nothing n x n is formed: see :mod:`snoop.solver`.

Inactive observations (weight 0: check points, eliminated observations) are carried
along. Their v is the *discrepancy* against the adjustment that does not contain them,
their ``qvv`` the cofactor of that discrepancy (1/p + a Qxx a'), and their
``redundancy_numbers`` the value they would have if they were put back,
r = 1 / (1 + p a Qxx a') (Sherman-Morrison): the same numbers a leave-one-out test uses.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from snoop.errors import AdjustmentError
from snoop.problem import FunctionalModel, canonical_part_numbers, connected_parts
from snoop.solver import ReducedNormalEquations
from snoop.weights import Weights

DIVERGENCE_FACTOR = 1.001   # PAT-B: stop when the weighted RMS grows by more than this between iterations


@dataclass(frozen=True)
class AdjustOptions:
    """How :func:`adjust` iterates: ``max_iterations`` (None: the model's own; linear
    models take one step; 0: no step, the statistics of a nonlinear model at ``x0``),
    ``divergence_factor``, and ``step_tolerance``: when set,
    Gauss-Newton goes on until the last step changes no computed value by more than
    this many of its standard deviations (|a_i dx| <= step_tolerance sigma_i, whatever
    the model's per-unknown tolerances check), or until the steps stop shrinking (the
    rounding floor). Used for the clean solution of a screening."""

    max_iterations: int | None = None
    divergence_factor: float = DIVERGENCE_FACTOR
    step_tolerance: float | None = None


@dataclass
class IterationRecord:
    """One Gauss-Newton step: vtPv at the values before it, vtPv of the linearised
    system after it (what DGAP prints per iteration), vtPv at the new values, and the
    step dx (units of the unknowns)."""

    iteration: int
    vtpv_before: float
    vtpv_linearised: float
    vtpv_after: float
    step: np.ndarray = field(repr=False)


@dataclass
class Part:
    """A connected part of the block: it is determined and tested on its own."""

    index: int
    observations: np.ndarray      # indices of the part's observations (active or not)
    parameters: np.ndarray        # indices of its unknowns
    n: int                        # active observations (constraint rows not counted)
    u: int
    redundancy: int               # n + active constraints - u
    vtpv: float
    sigma0: float                 # a posteriori; nan when redundancy == 0


@dataclass
class AdjustmentResult:
    model: FunctionalModel
    x: np.ndarray                 # estimates of the unknowns
    computed: np.ndarray          # f(x_hat) for every observation
    v: np.ndarray                 # residuals / discrepancies, computed - observed
    weights: np.ndarray           # diag(P) used (0 for inactive observations)
    nominal_weights: np.ndarray   # sigma0^2 / sigma_i^2 for every observation
    sigma0_prior: float
    n: int                        # active observations (constraint rows not counted)
    u: int
    redundancy: int               # n + active constraints - u
    vtpv: float
    sigma0: float                 # a posteriori sigma of unit weight (overall)
    iterations: int
    converged: bool
    rms_history: list
    hat: np.ndarray               # h_i = a_i Qxx a_i'
    qvv: np.ndarray               # diag(Qvv) (inactive: cofactor of the discrepancy)
    redundancy_numbers: np.ndarray
    parts: list
    part_of_observation: np.ndarray
    part_of_parameter: np.ndarray
    normal_equations: ReducedNormalEquations = field(repr=False)
    jacobian: sp.csr_matrix = field(repr=False)
    active: np.ndarray = field(repr=False, default=None)   # which observations took part
    constraints: int = 0          # active constraint rows
    iteration_log: list = field(default_factory=list, repr=False)   # IterationRecord per step
    weighting: Weights | None = field(default=None, repr=False)     # P, with its correlated clusters
    # correlated observations only (see statistics): (P v)_i and (P Qvv P)_ii; for
    # inactive rows v_i / qvv_i and 1 / qvv_i (the leave-one-out test of the discrepancy)
    test_vector: np.ndarray | None = field(default=None, repr=False)
    test_cofactor: np.ndarray | None = field(default=None, repr=False)
    # diag(Qxx) once computed, with the normal equations it came from (a result copied
    # with other normal equations computes its own)
    _qxx_diagonal: tuple | None = field(default=None, repr=False, compare=False)

    @property
    def correlated(self) -> bool:
        return self.weighting is not None and self.weighting.correlated

    @property
    def observations(self):
        return self.model.observations

    @property
    def sigma0_or_prior(self) -> float:
        """The a posteriori sigma0, or the a priori one where it is not defined (no
        redundancy): the sigma0 that scales the cofactors into standard deviations."""
        return self.sigma0 if np.isfinite(self.sigma0) else self.sigma0_prior

    # -- cofactors on request --------------------------------------------------
    def qvv_pairs(self, i, j) -> np.ndarray:
        """Qvv[i, j] for pairs of observations in one neighbourhood (one point's
        coordinates in one model or image, or one control point's coordinates);
        for inactive observations the cofactor of their discrepancies."""
        i = np.asarray(i, np.int64)
        j = np.asarray(j, np.int64)
        h = self.normal_equations.hat_pairs(i, j)
        act_i, act_j = self.active[i], self.active[j]
        diag_part = (self.weighting.cofactor_pairs(i, j) if self.correlated
                     else np.where(i == j, 1.0 / self.nominal_weights[i], 0.0))
        # active: Qvv = P^-1 - A Qxx A'; inactive discrepancies: P^-1 + A Qxx A';
        # an active residual and an inactive discrepancy are uncorrelated (v is
        # uncorrelated with x_hat), so mixed pairs are 0.
        out = np.where(act_i & act_j, diag_part - h, diag_part + h)
        out[act_i != act_j] = 0.0
        return out

    def qvv_column(self, j: int) -> np.ndarray:
        """Exact column j of Qvv for all observations (one solve, no dense matrices).
        Used for the correlation of a test statistic with all others."""
        return self.qvv_columns([j])[:, 0]

    def qvv_columns(self, js) -> np.ndarray:
        """Columns ``js`` of Qvv (n x k), one solve with k right-hand sides."""
        js = [int(j) for j in js]
        z = self.normal_equations.solve_rows(js, self.jacobian)
        hs = np.asarray(self.jacobian @ z)
        # -h between active rows, +h between inactive ones (their discrepancies), 0
        # between an active and an inactive one: one pass per activity of the columns
        # (in place: n x k is large, and a boolean row index would copy the rows twice)
        act, act_j = self.active, self.active[js]
        for kind, sign in ((True, np.where(act, -1.0, 0.0)), (False, np.where(act, 0.0, 1.0))):
            cols = np.flatnonzero(act_j == kind)
            if len(cols) == len(js):
                hs *= sign[:, None]
            elif len(cols):
                hs[:, cols] *= sign[:, None]
        # ... plus Q_ll: 1/p_j, or the column of j's correlated cluster (same activity)
        for t, j in enumerate(js):
            if self.correlated and self.weighting.cluster_of[j] >= 0:
                c = self.weighting.clusters[self.weighting.cluster_of[j]]
                same = c.indices[c.active == bool(act[j])]
                hs[same, t] += self.weighting.cofactor_pairs(same, np.full(len(same), j))
            else:
                hs[j, t] += 1.0 / self.nominal_weights[j]
        return hs

    def test_cofactor_column(self, j: int) -> np.ndarray:
        """Column j of P Qvv P for the active observations (0 for inactive ones), one solve:
        P Qvv P e_j = P (Q_ll y - A Qxx A' y) with y = P e_j."""
        e = np.zeros(len(self.v))
        e[j] = 1.0
        y = self.weighting.times(e)
        qll_y = np.zeros_like(y)
        w = self.weighting
        plain = self.active & ~w.clustered
        qll_y[plain] = y[plain] / w.nominal[plain]
        for c in w.clusters:
            if c.weight is not None:
                ia = c.active_indices
                qll_y[ia] = np.linalg.solve(c.weight, y[ia])
        hy = self.jacobian @ self.normal_equations.solve(self.jacobian.T @ y)
        out = w.times(np.where(self.active, qll_y - hy, 0.0))
        return np.where(self.active, out, 0.0)

    def test_cofactor_block(self, idx) -> np.ndarray:
        """(P Qvv P)[idx, idx] of active observations, correlated ones included: the
        cofactor matrix of P v, whose group test is u' G^-1 u (Baarda's test of a bias
        in these observations)."""
        idx = np.asarray(idx, np.int64)
        w = self.weighting
        support = np.unique(np.concatenate([w.clusters[w.cluster_of[i]].active_indices if w.cluster_of[i] >= 0
                                            else np.array([i]) for i in idx]))
        k = len(support)
        p_sk = dense_weights(w, support)
        h = self.normal_equations.hat_pairs(np.repeat(support, k), np.tile(support, k)).reshape(k, k)
        g = p_sk - p_sk @ h @ p_sk
        pos = np.searchsorted(support, idx)
        return g[np.ix_(pos, pos)]

    def qvv_block(self, idx) -> np.ndarray:
        """The dense Qvv block of a group of observations in one neighbourhood (a point's
        x and y in one model or image, a control point's coordinates)."""
        idx = np.asarray(idx, np.int64)
        b = len(idx)
        return self.qvv_pairs(np.repeat(idx, b), np.tile(idx, b)).reshape(b, b)

    def qvv_term(self, i: int, j: int) -> float:
        """Qvv[i, j] of any two observations (exact, one solve)."""
        return float(self.qvv_column(j)[i])

    def qxx_pairs(self, i, j) -> np.ndarray:
        return self.normal_equations.qxx_pairs(i, j)

    def qxx_block(self, idx) -> np.ndarray:
        """The dense Qxx block of a few unknowns in one neighbourhood (a point's
        coordinates, a station's six parameters)."""
        idx = np.asarray(idx, np.int64)
        b = len(idx)
        return self.qxx_pairs(np.repeat(idx, b), np.tile(idx, b)).reshape(b, b)

    def qxx_diagonal(self) -> np.ndarray:
        """diag(Qxx), computed once per result (read-only: every output's parameter
        sigmas read it)."""
        if self._qxx_diagonal is None or self._qxx_diagonal[0] is not self.normal_equations:
            d = np.asarray(self.normal_equations.qxx_diagonal(), float)
            d.flags.writeable = False
            self._qxx_diagonal = (self.normal_equations, d)
        return self._qxx_diagonal[1]

    def parameter_sigmas(self) -> np.ndarray:
        """A posteriori standard deviations of the unknowns, sigma0_hat * sqrt(Qxx_ii)
        (a priori sigma0 when there is no redundancy)."""
        return self.sigma0_or_prior * np.sqrt(np.maximum(self.qxx_diagonal(), 0.0))

    def sigma0_of_observation(self) -> np.ndarray:
        """The a posteriori sigma0 of the part each observation belongs to."""
        s = np.array([p.sigma0 for p in self.parts] + [np.nan])
        return s[self.part_of_observation]

    def redundancy_of_observation(self) -> np.ndarray:
        f = np.array([p.redundancy for p in self.parts] + [0])
        return f[self.part_of_observation]

    def summary(self) -> str:
        """n, u, f, sigma0 a priori / a posteriori and the largest |w| (plain text; the
        tables of ``snoop adjust`` are in :mod:`snoop.output.text`)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(self.active, self.v / (self.sigma0_prior * np.sqrt(self.qvv)), np.nan)
        lines = [f"adjustment: n {self.n}, u {self.u}, f {self.redundancy}, {self.iterations} iteration(s)"
                 + ("" if self.converged else " (NOT converged)"),
                 f"sigma0 a priori {self.sigma0_prior:.6g}, a posteriori {self.sigma0:.6g}, vtPv {self.vtpv:.6g}"]
        if len(self.parts) > 1:
            lines.append(f"{len(self.parts)} unconnected parts, each adjusted on its own")
        if np.any(np.isfinite(w)):
            i = int(np.nanargmax(np.abs(w)))
            lines.append(f"largest |w| {abs(w[i]):.3g}: {self.observations.label(i)}")
        return "\n".join(lines)


def dense_weights(weighting: Weights, rows: np.ndarray) -> np.ndarray:
    """P[rows, rows] as a dense matrix (rows sorted)."""
    k = len(rows)
    out = np.diag(weighting.diagonal[rows]).astype(float)
    for c in weighting.clusters:
        if c.weight is None:
            continue
        ia = c.active_indices
        pos = np.searchsorted(rows, ia)
        ok = (pos < k) & (rows[np.minimum(pos, k - 1)] == ia)
        if ok.any():
            sel = np.flatnonzero(ok)
            out[np.ix_(pos[sel], pos[sel])] = c.weight[np.ix_(sel, sel)]
    return out


def _numerically_checked(fn):
    """Run ``fn`` with numpy's floating-point warnings off: overflow and invalid values
    are detected by :func:`_check_finite` and reported as AdjustmentError naming the
    observation or unknown, never printed as RuntimeWarnings."""
    @functools.wraps(fn)
    def checked(*args, **kwargs):
        with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
            return fn(*args, **kwargs)
    return checked


def _check_finite(values, name, what: str) -> None:
    """AdjustmentError (exit 3) naming the first entry of ``values`` that is not finite;
    ``name(i)`` names entry i (an observation or an unknown)."""
    bad = np.flatnonzero(~np.isfinite(np.asarray(values, float)))
    if len(bad):
        _raise_not_finite(name(int(bad[0])), len(bad), what)


def _raise_not_finite(label: str, count: int, what: str):
    more = f" (and {count - 1} more)" if count > 1 else ""
    raise AdjustmentError(f"{label}{more}: {what} is not finite (numerical overflow: absurd numbers or "
                          f"approximations in the case)")


def _checked_vtpv(weighting: Weights, dl, obs, what: str) -> float:
    """v' P v, or AdjustmentError naming the observation whose term overflows."""
    vtpv = weighting.quadratic(dl)
    if not np.isfinite(vtpv):
        _check_finite(dl * weighting.times(dl), obs.label, what)
        _raise_not_finite("the sum of the weighted squared residuals", 1, what)
    return vtpv


def _check_evaluation(computed, jac, obs, it: int) -> None:
    """f(x) and the Jacobian at the values of iteration ``it`` must be finite."""
    where = "at the approximate values" if it == 1 else f"after iteration {it - 1}"
    _check_finite(computed, obs.label, f"the computed value {where}")
    jac = sp.csr_matrix(jac)
    bad = np.flatnonzero(~np.isfinite(jac.data))
    if len(bad):
        rows = np.unique(np.searchsorted(jac.indptr, bad, side="right") - 1)
        _raise_not_finite(obs.label(int(rows[0])), len(rows), f"the derivative {where}")


@_numerically_checked
def adjust(model: FunctionalModel, sigma0: float = 1.0, options: AdjustOptions | None = None,
           x0: np.ndarray | None = None, ordering=None, sigma_scale: np.ndarray | None = None) -> AdjustmentResult:
    """Adjust ``model`` by least squares; ``sigma0`` is the a priori sigma of unit weight
    in the units of the observations' sigmas (weights p = sigma0^2 / sigma^2).

    Linear models take one step. Nonlinear models iterate Gauss-Newton from ``x0``
    (default: the model's initial values) until every update is below
    ``model.convergence_tolerance`` or the maximum number of iterations is reached;
    if the weighted RMS of the residuals grows by more than ``divergence_factor``
    between iterations, the adjustment is stopped as diverging (PAT-B's rule).
    The solver orders the unknowns once (``ordering``: reuse an earlier adjustment's,
    whose sparsity pattern covers this one) and computes the selected inverse only for
    the final statistics. ``sigma_scale``: factors on the a priori sigmas, one per
    observation (a correlated cluster's covariance scales with them; variance
    components). Raises AdjustmentError / DatumDefect (exit code 3).
    """
    options = options or AdjustOptions()
    obs = model.observations
    par = model.parameters
    if not np.all(np.isfinite(obs.sigma)) or np.any(obs.sigma <= 0):
        bad = int(np.flatnonzero(~(obs.sigma > 0) | ~np.isfinite(obs.sigma))[0])
        raise AdjustmentError(f"{obs.label(bad)}: a priori sigma must be positive and finite")
    if not (np.isfinite(sigma0) and sigma0 > 0):
        raise AdjustmentError(f"sigma0 a priori must be positive and finite, got {sigma0!r}")
    _check_finite(obs.observed, obs.label, "the observed value")
    active = obs.active.copy()
    sigma, blocks = obs.sigma, model.covariance_blocks
    if sigma_scale is not None:
        scale = np.asarray(sigma_scale, float)
        sigma = sigma * scale
        blocks = tuple((idx, np.asarray(cov, float) * np.outer(scale[np.asarray(idx)], scale[np.asarray(idx)]))
                       for idx, cov in blocks)
    weighting = Weights(sigma, active, np.float64(sigma0), blocks)
    nominal = weighting.nominal
    _check_finite(np.where(nominal > 0, nominal, np.nan), obs.label, "the weight sigma0^2/sigma^2")
    _check_finite(weighting.diagonal, obs.label, "the weight")
    p = weighting.diagonal
    pmat = weighting.matrix()
    labels = [par.label(j) for j in range(len(par))]
    x = np.asarray(par.initial if x0 is None else x0, float).copy()
    _check_finite(x, par.label, "the approximate value")
    max_it = 1 if model.linear else (model.max_iterations if options.max_iterations is None
                                     else options.max_iterations)     # 0: the statistics at x0, no step
    tol = model.convergence_tolerance
    if options.step_tolerance is not None and not model.linear:
        max_it = max(max_it, 2 * model.max_iterations)
    previous_effect = np.inf
    rms_history, log = [], []
    converged = model.linear
    n = int(np.sum(active & ~obs.constraint))
    n_equations = int(active.sum())
    computed, jac = model.evaluate(x)
    it = 0
    rne = None
    for it in range(1, max_it + 1):
        _check_evaluation(computed, jac, obs, it)
        dl = obs.observed - computed
        vtpv = _checked_vtpv(weighting, dl, obs, f"the weighted squared residual (iteration {it})")
        rms_history.append(np.sqrt(vtpv / max(n_equations, 1)))
        if len(rms_history) >= 3 and rms_history[-1] > options.divergence_factor * rms_history[-2]:
            raise AdjustmentError(
                f"adjustment diverges: RMS of the weighted residuals grew from "
                f"{rms_history[-2]:.6g} to {rms_history[-1]:.6g} in iteration {it}")
        jac = sp.csr_matrix(jac)
        if rne is None or model.factorised_iterations is None or it <= model.factorised_iterations:
            rne = None                   # the previous factorisation goes first (peak memory)
            rne = ReducedNormalEquations(jac, pmat, par.point_blocks, labels, ordering, owner=par.block)
            ordering = rne.ordering
        dx = rne.solve(jac.T @ weighting.times(dl))     # later: simplified Gauss-Newton, the exact gradient
        _check_finite(dx, par.label, f"the update (iteration {it})")
        linearised = weighting.quadratic(computed + jac @ dx - obs.observed)
        x = model.update(x, dx)
        computed, jac_new = model.evaluate(x)
        if model.linear:
            jac_new = jac
        log.append(IterationRecord(it, vtpv, linearised, weighting.quadratic(computed - obs.observed), dx))
        jac_prev = jac
        jac = sp.csr_matrix(jac_new)
        if not model.linear and options.step_tolerance is not None:
            effect = float(np.max(np.abs(jac_prev @ dx) / obs.sigma)) if len(dx) else 0.0
            if effect <= options.step_tolerance or effect >= 0.5 * previous_effect:
                converged = True
                break
            previous_effect = effect
        elif not model.linear and tol is not None and np.all(np.abs(dx) <= tol):
            converged = True
            break
    _check_evaluation(computed, jac, obs, it + 1)
    jac_prev = jac_new = None            # only the final Jacobian is kept (peak memory)
    if not model.linear:
        rne = None
        rne = ReducedNormalEquations(jac, pmat, par.point_blocks, labels, ordering, owner=par.block)
    v = computed - obs.observed
    vtpv = _checked_vtpv(weighting, v, obs, "the weighted squared residual")
    u = len(par)
    f = n_equations - u
    if f < 0:
        raise AdjustmentError(f"fewer observations ({n}) than unknowns ({u}): no adjustment possible")
    h = rne.hat_diagonal()
    qvv, r, test_vector, test_cofactor, parts, obs_part, par_part = residual_statistics(
        weighting, rne, v, h, active, jac, par, obs.constraint)
    return AdjustmentResult(
        model=model, x=x, computed=computed, v=v, weights=p, nominal_weights=nominal,
        sigma0_prior=sigma0, n=n, u=u, redundancy=f, vtpv=vtpv,
        sigma0=np.sqrt(vtpv / f) if f > 0 else np.nan, iterations=it, converged=converged,
        rms_history=rms_history, hat=h, qvv=qvv, redundancy_numbers=r, parts=parts,
        part_of_observation=obs_part, part_of_parameter=par_part,
        normal_equations=rne, jacobian=jac, active=active, constraints=n_equations - n, iteration_log=log,
        weighting=weighting, test_vector=test_vector, test_cofactor=test_cofactor)


class ResidualStatistics(NamedTuple):
    """What :func:`residual_statistics` gives, as AdjustmentResult holds it."""

    qvv: np.ndarray                   # diag(Qvv) (inactive rows: the discrepancy's cofactor)
    redundancy_numbers: np.ndarray    # r_i
    test_vector: np.ndarray | None    # P v with correlated clusters (None: diagonal weights)
    test_cofactor: np.ndarray | None  # diag(P Qvv P) with correlated clusters
    parts: list                       # Part records
    part_of_observation: np.ndarray
    part_of_parameter: np.ndarray


def residual_statistics(weighting: Weights, normals, v, h, active, jac, parameters, constraint) -> ResidualStatistics:
    """From the hat diagonal h = diag(A Qxx A'P) (inactive rows: the leave-one-out
    a Qxx a'): the residual statistics of an adjustment (:class:`ResidualStatistics`).
    ``normals`` solves with Qxx (correlated weights)."""
    nominal, p = weighting.nominal, weighting.diagonal
    qvv = np.where(active, 1.0 / nominal - h, 1.0 / nominal + h)
    r = np.where(active, 1.0 - p * h, 1.0 / (1.0 + nominal * h))
    test_vector = test_cofactor = None
    if weighting.correlated:
        r, test_vector, test_cofactor = _correlated_statistics(weighting, normals, v, qvv, r, active)
    r = np.clip(r, 0.0, 1.0)
    # rows of one correlated cluster are one part: the covariance couples them
    n_parts, par_part, obs_part = connected_parts(jac, active, [(c.indices, c.covariance) for c in weighting.clusters])
    par_part, obs_part = canonical_part_numbers(n_parts, par_part, obs_part, parameters)
    parts = []
    for k in range(n_parts):
        oi = np.flatnonzero(obs_part == k)
        pi = np.flatnonzero(par_part == k)
        nk = int(np.sum(active[oi] & ~constraint[oi]))
        fk = int(active[oi].sum()) - len(pi)
        vk = float(np.sum(p[oi] * v[oi] ** 2)) if not weighting.correlated else float(
            v[oi] @ weighting.times(v)[oi])
        parts.append(Part(k, oi, pi, nk, len(pi), fk, vk, np.sqrt(vk / fk) if fk > 0 else np.nan))
    return ResidualStatistics(qvv, r, test_vector, test_cofactor, parts, obs_part, par_part)


def _correlated_statistics(weighting: Weights, rne, v, qvv, r, active):
    """Redundancy numbers r_i = (Qvv P)_ii, P v and diag(P Qvv P) with correlated
    clusters: Qvv P = I - A Qxx A' P, P Qvv P = P - P (A Qxx A') P within each cluster."""
    r = r.copy()
    with np.errstate(invalid="ignore", divide="ignore"):
        pv = np.where(active, weighting.times(v), v / qvv)
        g = np.where(active, weighting.diagonal * r, 1.0 / qvv)
    for c in weighting.clusters:
        if c.weight is None:
            continue
        ia = c.active_indices
        k = len(ia)
        h = rne.hat_pairs(np.repeat(ia, k), np.tile(ia, k)).reshape(k, k)
        hp = h @ c.weight
        r[ia] = 1.0 - np.diag(hp)
        g[ia] = np.diag(c.weight - c.weight @ hp)
    return r, pv, g
