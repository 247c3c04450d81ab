"""The records of a general linear Gauss-Markov problem l + v = A x, for
:class:`snoop.models.linear.LinearModel`: design matrix, observations, sigmas, and
which rows take part. An elimination removes rows (weight 0)."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from snoop.problem import Elimination


@dataclass
class LinearCase:
    name: str
    design: object                   # n x u, dense or scipy.sparse
    observed: np.ndarray
    sigma: np.ndarray | None = None  # a priori sigmas (default: sigma0, weight 1)
    sigma0: float = 1.0
    names: list | None = None        # names of the unknowns
    active: np.ndarray | None = None
    description: str = ""
    model_type: str = "linear"
    warnings: list = field(default_factory=list)

    def active_rows(self) -> np.ndarray:
        n = len(self.observed)
        return np.ones(n, bool) if self.active is None else np.asarray(self.active, bool)

    def apply(self, e: Elimination) -> tuple["LinearCase", Elimination]:
        """Rows are named by their number (1-based, ``point``): removed."""
        act = self.active_rows().copy()
        act[int(e.point) - 1] = False
        return replace(self, active=act), e

    def revert(self, e: Elimination) -> "LinearCase":
        act = self.active_rows().copy()
        act[int(e.point) - 1] = True
        return replace(self, active=act)
