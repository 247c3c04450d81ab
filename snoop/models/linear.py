"""A generic linear Gauss-Markov model l + v = A x (v = A x - l, computed - observed).

Used for cross-checks against statsmodels and as the template for further linear
functional models (levelling networks: one height unknown per point, observed height
differences). ``design`` may be dense or sparse (n x u). Every row is its own test
unit and can be removed (weight 0).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from snoop.data.linear import LinearCase
from snoop.problem import Action, FunctionalModel, ObservationKind, ObservationTable, ParameterTable


class LinearKind(ObservationKind):
    OBSERVATION = ("observation", 5, "observation {point}")


class LinearModel(FunctionalModel):
    linear = True

    def __init__(self, design, observed, sigma=None, names=None, active=None, test_unit=None):
        a = sp.csr_matrix(design)
        n, u = a.shape
        self.jacobian = a
        self.warnings = []
        sigma = np.ones(n) if sigma is None else np.broadcast_to(np.asarray(sigma, float), (n,)).copy()
        self.observations = ObservationTable(
            kind=np.array([LinearKind.OBSERVATION] * n, dtype=object), group=np.array(["-"] * n, dtype=object),
            point=np.array([str(i + 1) for i in range(n)], dtype=object),
            component=np.array(["l"] * n, dtype=object), observed=np.asarray(observed, float),
            sigma=sigma, active=np.ones(n, bool) if active is None else np.asarray(active, bool),
            test_unit=np.arange(n) if test_unit is None else np.asarray(test_unit))
        names = names or [f"x{j + 1}" for j in range(u)]
        self.parameters = ParameterTable(block=np.array(["unknown"] * u, dtype=object),
                                         name=np.array(names, dtype=object), initial=np.zeros(u))

    @classmethod
    def from_case(cls, case: LinearCase) -> "LinearModel":
        sigma = case.sigma if case.sigma is not None else case.sigma0
        model = cls(case.design, case.observed, sigma, case.names, case.active_rows())
        model.case = case
        return model

    def evaluate(self, x):
        return self.jacobian @ x, self.jacobian

    def elimination_action(self, kind, group, point, component):
        return Action.REMOVE

    def apply_edit(self, case, e, undo=False):
        row = int(e.point) - 1
        self.observations.active[row] = case.active_rows()[row]
        self.case = case
        return np.array([row])
