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

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from snoop.errors import AdjustmentError
from snoop.problem import FunctionalModel, connected_parts
from snoop.solver import ReducedNormalEquations

DIVERGENCE_FACTOR = 1.001   # PAT-B: stop when the weighted RMS grows by more than this between iterations


@dataclass(frozen=True)
class AdjustOptions:
    """How :func:`adjust` iterates: ``max_iterations`` (None: the model's own; linear
    models take one step) and ``divergence_factor``."""

    max_iterations: int | None = None
    divergence_factor: float = DIVERGENCE_FACTOR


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
    weights: np.ndarray           # p_i used (0 for inactive observations)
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

    @property
    def observations(self):
        return self.model.observations

    # -- cofactors on request --------------------------------------------------
    def qvv_pairs(self, i, j) -> np.ndarray:
        """Qvv[i, j] for pairs of observations in one neighbourhood (one point's
        coordinates in one model or image, or one control point's coordinates);
        for inactive observations the cofactor of their discrepancies."""
        i = np.asarray(i, np.int64)
        j = np.asarray(j, np.int64)
        h = self.normal_equations.hat_pairs(i, j)
        act_i, act_j = self.active[i], self.active[j]
        diag_part = np.where(i == j, 1.0 / self.nominal_weights[i], 0.0)
        # active: Qvv = P^-1 - A Qxx A'; inactive discrepancies: P^-1 + A Qxx A';
        # an active residual and an inactive discrepancy are uncorrelated (v is
        # uncorrelated with x_hat), so mixed pairs are 0.
        out = np.where(act_i & act_j, diag_part - h, diag_part + h)
        out[act_i != act_j] = 0.0
        return out

    def qvv_column(self, j: int) -> np.ndarray:
        """Exact column j of Qvv for all observations (one solve, no dense matrices).
        Used for the correlation of a test statistic with all others."""
        a = self.jacobian
        z = self.normal_equations.solve(np.asarray(a[j].todense()).ravel())
        h = a @ z
        col = np.where(self.active, -h, h) if self.active[j] else np.where(self.active, 0.0, h)
        if self.active[j]:
            col[~self.active] = 0.0
        col[j] += 1.0 / self.nominal_weights[j]
        return col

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
        return self.normal_equations.qxx_diagonal()

    def parameter_sigmas(self) -> np.ndarray:
        """A posteriori standard deviations of the unknowns, sigma0_hat * sqrt(Qxx_ii)
        (a priori sigma0 when there is no redundancy)."""
        s0 = self.sigma0 if np.isfinite(self.sigma0) else self.sigma0_prior
        return s0 * np.sqrt(np.maximum(self.qxx_diagonal(), 0.0))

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


def adjust(model: FunctionalModel, sigma0: float = 1.0, options: AdjustOptions | None = None,
           x0: np.ndarray | None = None) -> AdjustmentResult:
    """Adjust ``model`` by least squares; ``sigma0`` is the a priori sigma of unit weight
    in the units of the observations' sigmas (weights p = sigma0^2 / sigma^2).

    Linear models take one step. Nonlinear models iterate Gauss-Newton from ``x0``
    (default: the model's initial values) until every update is below
    ``model.convergence_tolerance`` or the maximum number of iterations is reached;
    if the weighted RMS of the residuals grows by more than ``divergence_factor``
    between iterations, the adjustment is stopped as diverging (PAT-B's rule).
    Raises AdjustmentError / DatumDefect (exit code 3).
    """
    options = options or AdjustOptions()
    obs = model.observations
    par = model.parameters
    if not np.all(np.isfinite(obs.sigma)) or np.any(obs.sigma <= 0):
        bad = int(np.flatnonzero(~(obs.sigma > 0) | ~np.isfinite(obs.sigma))[0])
        raise AdjustmentError(f"{obs.label(bad)}: a priori sigma must be positive and finite")
    active = obs.active.copy()
    nominal = sigma0 ** 2 / obs.sigma ** 2
    p = np.where(active, nominal, 0.0)
    labels = [par.label(j) for j in range(len(par))]
    x = np.asarray(par.initial if x0 is None else x0, float).copy()
    max_it = 1 if model.linear else (options.max_iterations or model.max_iterations)
    tol = model.convergence_tolerance
    rms_history, log = [], []
    converged = model.linear
    n = int(np.sum(active & ~obs.constraint))
    n_equations = int(active.sum())
    computed, jac = model.evaluate(x)
    it = 0
    for it in range(1, max_it + 1):
        dl = obs.observed - computed
        vtpv = float(np.sum(p * dl ** 2))
        rms_history.append(np.sqrt(vtpv / max(n_equations, 1)))
        if len(rms_history) >= 3 and rms_history[-1] > options.divergence_factor * rms_history[-2]:
            raise AdjustmentError(
                f"adjustment diverges: RMS of the weighted residuals grew from "
                f"{rms_history[-2]:.6g} to {rms_history[-1]:.6g} in iteration {it}")
        jac = sp.csr_matrix(jac)
        rne = ReducedNormalEquations(jac, p, par.point_blocks, labels)
        dx = rne.solve(jac.T @ (p * dl))
        linearised = float(np.sum(p * (computed + jac @ dx - obs.observed) ** 2))
        x = model.update(x, dx)
        computed, jac_new = model.evaluate(x)
        if model.linear:
            jac_new = jac
        log.append(IterationRecord(it, vtpv, linearised, float(np.sum(p * (computed - obs.observed) ** 2)), dx))
        jac = sp.csr_matrix(jac_new)
        if not model.linear and tol is not None and np.all(np.abs(dx) <= tol):
            converged = True
            break
    if not model.linear:
        rne = ReducedNormalEquations(jac, p, par.point_blocks, labels)
    v = computed - obs.observed
    vtpv = float(np.sum(p * v ** 2))
    u = len(par)
    f = n_equations - u
    if f < 0:
        raise AdjustmentError(f"fewer observations ({n}) than unknowns ({u}): no adjustment possible")
    h = rne.hat_diagonal()
    qvv = np.where(active, 1.0 / nominal - h, 1.0 / nominal + h)
    r = np.where(active, 1.0 - p * h, 1.0 / (1.0 + nominal * h))
    r = np.clip(r, 0.0, 1.0)
    n_parts, par_part, obs_part = connected_parts(jac, active)
    is_constraint = obs.constraint
    parts = []
    for k in range(n_parts):
        oi = np.flatnonzero(obs_part == k)
        pi = np.flatnonzero(par_part == k)
        nk = int(np.sum(active[oi] & ~is_constraint[oi]))
        fk = int(active[oi].sum()) - len(pi)
        vk = float(np.sum(p[oi] * v[oi] ** 2))
        parts.append(Part(k, oi, pi, nk, len(pi), fk, vk, np.sqrt(vk / fk) if fk > 0 else np.nan))
    return AdjustmentResult(
        model=model, x=x, computed=computed, v=v, weights=p, nominal_weights=nominal,
        sigma0_prior=sigma0, n=n, u=u, redundancy=f, vtpv=vtpv,
        sigma0=np.sqrt(vtpv / f) if f > 0 else np.nan, iterations=it, converged=converged,
        rms_history=rms_history, hat=h, qvv=qvv, redundancy_numbers=r, parts=parts,
        part_of_observation=obs_part, part_of_parameter=par_part,
        normal_equations=rne, jacobian=jac, active=active, constraints=n_equations - n, iteration_log=log)
