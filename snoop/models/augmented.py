"""A functional model with the parameters of accepted hypotheses added: f(x) + C nabla.

When the screening accommodates a systematic error (:mod:`snoop.screening.accommodate`)
its b parameters join the model: their Jacobian columns are C, fixed when the hypothesis
is accepted (exact for shifts and deformations; for a freed control point the
derivatives at the solution of the time). The parameters follow the base model's, so
x[:u_base] are the base model's unknowns.

Every part of the :class:`~snoop.problem.FunctionalModel` contract is delegated
explicitly below; the per-parameter arrays (``parameters``, ``param_kind``,
``convergence_tolerance``) are extended by the hypotheses' parameters. The base model's
own bookkeeping (a bundle's stations, a network's points) is read from ``base_model``,
as for any model (where it is the model itself).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from snoop.problem import FunctionalModel, Hypothesis, ParameterTable


class AugmentedModel(FunctionalModel):
    """``base`` with the parameters of the accepted ``hypotheses`` (in that order) added."""

    def __init__(self, base: FunctionalModel, hypotheses: list):
        self.base = base
        self._accepted = list(hypotheses)
        cols = [h.matrix() for h in self._accepted]
        self._extra = sp.hstack(cols).tocsr() if cols else sp.csr_matrix((len(base.observations), 0))
        par = base.parameters
        blocks = [f"hypothesis {h.label}" for h in hypotheses for _ in h.names]
        names = [n for h in hypotheses for n in h.names]
        self.parameters = ParameterTable(
            block=np.concatenate([par.block, np.array(blocks, dtype=object)]),
            name=np.concatenate([par.name, np.array(names, dtype=object)]),
            initial=np.concatenate([np.asarray(par.initial, float), np.zeros(len(names))]),
            point_blocks=par.point_blocks)
        self.u_base = len(par)

    @property
    def base_model(self) -> FunctionalModel:
        return self.base.base_model

    @property
    def accepted(self) -> list:
        """The accepted hypotheses, in the order of their parameters."""
        return self._accepted

    # -- the contract's attributes: the base model's --------------------------------------
    @property
    def observations(self):
        return self.base.observations

    @property
    def linear(self) -> bool:
        return self.base.linear

    @property
    def max_iterations(self) -> int:
        return self.base.max_iterations

    @property
    def factorised_iterations(self) -> int | None:
        return self.base.factorised_iterations

    @property
    def display_scale(self) -> tuple:
        return self.base.display_scale

    @property
    def display_scales(self) -> dict:
        return self.base.display_scales

    @property
    def sigma0_scale(self) -> tuple:
        return self.base.sigma0_scale

    @property
    def warnings(self):
        return self.base.warnings

    @property
    def covariance_blocks(self):
        return self.base.covariance_blocks

    @property
    def observation_unit(self) -> str:
        return self.base.observation_unit

    # -- per parameter: the base's, then the hypotheses' ----------------------------------
    @property
    def convergence_tolerance(self):
        tol = self.base.convergence_tolerance
        if tol is None:
            return None
        return np.concatenate([tol, np.full(self._extra.shape[1], np.inf)])

    @property
    def param_kind(self):
        return np.concatenate([np.asarray(self.base.param_kind, dtype=object),
                               np.array(["hypothesis"] * self._extra.shape[1], dtype=object)])

    # -- the contract's methods -----------------------------------------------------------
    def evaluate(self, x):
        u0 = self.u_base
        f, jac = self.base.evaluate(x[:u0])
        return f + self._extra @ x[u0:], sp.hstack([sp.csr_matrix(jac), self._extra]).tocsr()

    def update(self, x, dx):
        u0 = self.u_base
        return np.concatenate([self.base.update(x[:u0], dx[:u0]), x[u0:] + dx[u0:]])

    def hypotheses(self, x):
        """The base model's hypotheses at x, less the accepted ones."""
        accepted = {h.key for h in self.accepted}
        return [h for h in self.base.hypotheses(x[:self.u_base]) if h.key not in accepted]

    def elimination_action(self, kind, group, point, component):
        return self.base.elimination_action(kind, group, point, component)

    def variance_groups(self) -> np.ndarray:
        return self.base.variance_groups()

    def corrected_case(self, case, hypothesis: Hypothesis, estimate: np.ndarray):
        return self.base.corrected_case(case, hypothesis, estimate)

    def apply_edit(self, case, elimination, undo: bool = False):
        return self.base.apply_edit(case, elimination, undo)

    def check_edits(self) -> None:
        return self.base.check_edits()

    def snapshot(self) -> "AugmentedModel":
        return AugmentedModel(self.base.snapshot(), self.accepted)


def with_hypotheses(model: FunctionalModel, hypotheses: list) -> FunctionalModel:
    """``model`` (a base model or an AugmentedModel) with exactly ``hypotheses`` accepted:
    the base model itself when there are none."""
    base = model.base if isinstance(model, AugmentedModel) else model
    return AugmentedModel(base, hypotheses) if hypotheses else base
