"""The *problem*: observations, parameters and the functional-model interface.

A functional model (planar block, bundle block, later levelling and networks) describes
its observations in an :class:`ObservationTable` and its unknowns in a
:class:`ParameterTable`, and computes, for a parameter vector x, the computed values
f(x) of *all* observations (active or not) and the sparse Jacobian df/dx.

Conventions used everywhere in snoop:

* residual v = f(x_hat) - l  (computed minus observed, seed 000 Table 3.2; for the
  planar block the same as PAT-M's "adjusted = transformed + v");
* weights p_i = sigma0^2 / sigma_i^2 for active observations, 0 for inactive ones
  (weight-0 check points, eliminated observations): inactive observations take no part
  in the estimate but are still evaluated, so their discrepancies can be tested;
* ``test_unit`` groups the observations that are tested and eliminated together
  (the x and y of one point in one model, the X and Y of one control point, the x and y
  of one image point).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp


@dataclass
class ObservationTable:
    """One row per observation; arrays of equal length n."""

    kind: np.ndarray        # "model-point", "control", "image-point", "eo", ...
    group: np.ndarray       # model id, image id, or "control"
    point: np.ndarray       # point id (string of the input file)
    component: np.ndarray   # "x", "y", "z", ...
    observed: np.ndarray    # l, units of the observation
    sigma: np.ndarray       # a priori standard deviation, units of the observation
    active: np.ndarray      # bool: takes part in the estimate (weight > 0)
    test_unit: np.ndarray   # int: observations with the same value are tested together

    def __post_init__(self):
        n = len(self.observed)
        for name in ("kind", "group", "point", "component", "sigma", "active", "test_unit"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"ObservationTable.{name} has {len(getattr(self, name))} rows, want {n}")
        self.observed = np.asarray(self.observed, float)
        self.sigma = np.asarray(self.sigma, float)
        self.active = np.asarray(self.active, bool)
        self.test_unit = np.asarray(self.test_unit, int)

    def __len__(self):
        return len(self.observed)

    def label(self, i) -> str:
        """A readable name of observation i, e.g. ``model 35 point 221 y``."""
        kind = self.kind[i]
        if kind == "control":
            return f"control {self.point[i]} {self.component[i]}"
        if kind == "model-point":
            return f"model {self.group[i]} point {self.point[i]} {self.component[i]}"
        if kind == "image-point":
            return f"image {self.group[i]} point {self.point[i]} {self.component[i]}"
        return f"{kind} {self.group[i]} {self.point[i]} {self.component[i]}"


@dataclass
class ParameterTable:
    """The unknowns: names, initial values and the point blocks.

    ``point_blocks`` lists index arrays of parameters that couple only among themselves
    in the normal equations (the coordinates of one point): the solver eliminates them
    first (reduced normal equations, seed 001 eq. 12a) and works on the Schur complement
    of the remaining parameters (orientations, transformations).
    """

    block: np.ndarray        # owner of the parameter: "model 11", "point 221", "image 1"
    name: np.ndarray         # "a", "b", "c", "d", "X", "Y", "Xo", ...
    initial: np.ndarray
    point_blocks: list = field(default_factory=list)

    def __len__(self):
        return len(self.initial)

    def label(self, j) -> str:
        return f"{self.block[j]} {self.name[j]}"


class FunctionalModel:
    """Base class of functional models. Subclasses set ``observations``, ``parameters``
    and ``linear``, and implement :meth:`evaluate`.

    ``convergence_tolerance`` (per parameter, units of the parameter) and
    ``max_iterations`` steer Gauss-Newton for nonlinear models.
    """

    observations: ObservationTable
    parameters: ParameterTable
    linear: bool = True
    max_iterations: int = 10
    display_scale: tuple = (1.0, "")       # factor and unit for v, nabla, MDB in terminal tables
    convergence_tolerance: np.ndarray | None = None

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """Computed values f(x) of all n observations and the Jacobian (n x u, sparse)."""
        raise NotImplementedError

    def update(self, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """Apply a Gauss-Newton step; models with constrained parameters override it."""
        return x + dx
