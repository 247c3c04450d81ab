"""The *problem*: observations, parameters, eliminations and the functional-model contract.

Every functional model (planar block, bundle block, linear models, later networks)
describes its observations in an :class:`ObservationTable` and its unknowns in a
:class:`ParameterTable`, and computes, for a parameter vector x, the computed values
f(x) of *all* observations (active or not) and the sparse Jacobian df/dx
(:meth:`FunctionalModel.evaluate`). That is all the adjuster needs; the screening loop
needs in addition which observations may be eliminated and how
(:meth:`FunctionalModel.elimination_action`).

Conventions used everywhere in snoop:

* residual v = f(x_hat) - l  (computed minus observed, seed 000 Table 3.2; for the
  planar block the same as PAT-M's "adjusted = transformed + v");
* weights p_i = sigma0^2 / sigma_i^2 for active observations, 0 for inactive ones
  (weight-0 check points, eliminated observations): inactive observations take no part
  in the estimate but are still evaluated, so their discrepancies can be tested;
* ``test_unit`` groups the observations that are tested and eliminated together
  (the x and y of one point in one model, the X Y Z of one control point, the x and y
  of one image point);
* constraint rows (kind with ``constraint=True``: the unit norm of a quaternion, a
  datum condition) are conditions, not measurements: they are neither counted as
  observations nor tested nor eliminated.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph


# -- kinds and actions ---------------------------------------------------------------
_KINDS: dict = {}     # value -> kind, filled as the models define their kinds


class ObservationKind(StrEnum):
    """Base of the observation kinds of a functional model.

    A member is its JSON string (``"model-point"``) and carries ``priority`` (ties
    between tests that cannot be told apart go to the lower number: control before
    model points before image points), ``template`` (how one unit is named in every
    listing, with ``{group}``, ``{point}``, ``{component}``) and ``constraint`` (a
    condition, not a measurement). Each model defines its own subclass; values are
    compared as strings, so kinds of different models with the same name agree.
    """

    def __new__(cls, value: str, priority: int = 9, template: str = "{kind} {group} {point} {component}",
                constraint: bool = False):
        obj = str.__new__(cls, value)
        obj._value_ = value
        obj.priority = priority
        obj.template = template
        obj.constraint = constraint
        _KINDS[value] = obj
        return obj

    @staticmethod
    def lookup(value):
        """The kind of a string (as the JSON or a manual log writes it), once the model
        that defines it is imported; the string itself otherwise."""
        return _KINDS.get(str(value), value)

    def describe(self, group, point, component) -> str:
        return self.template.format(kind=self.value, group=group, point=point, component=component)


class Action(StrEnum):
    """What an elimination does to its observations (seed 002's terms)."""

    WEIGHT_0 = "weight-0"     # a control point (or observed parameter) goes to weight 0: a check value
    DETACH = "detach"         # a tie measurement becomes a single point (PAT-M renumbering)
    REMOVE = "remove"         # the observation leaves the adjustment, still listed with its discrepancy
    ACCOMMODATE = "accommodate"   # a systematic error (Hypothesis): its parameters join the model


KIND_PRIORITY_UNKNOWN = 9     # priority of a kind given as a plain string


def kind_priority(kind) -> int:
    return getattr(ObservationKind.lookup(kind), "priority", KIND_PRIORITY_UNKNOWN)


_DIGITS = re.compile(r"(\d+)")


def natural_key(text) -> tuple:
    """Sort key of an id in which runs of digits compare as numbers: "2" < "10" < "S501";
    ids that differ only in leading zeros ("05", "5") are still told apart."""
    return tuple((0, int(part), part) if part.isdigit() else (1, part)
                 for part in _DIGITS.split(str(text)) if part)


def unit_sort_key(kind, group, point, component) -> tuple:
    """The canonical order of test units, independent of the order of the input rows:
    kind priority (control before model points before image points), then the kind,
    the group (model, image) and the point by :func:`natural_key`, then the
    components. It breaks ties between tests that cannot be told apart (a control
    point measured once and its model measurement, a tie point in two models)."""
    return (kind_priority(kind), str(kind), natural_key(group), natural_key(point), str(component))


def unit_label(kind, group, point, component) -> str:
    """The one readable name of an observation or test unit, e.g. ``model 35 point 221
    y``, ``control 3142 xy``, ``image 12 point 4711 x``, ``station 12 Xo``."""
    kind = ObservationKind.lookup(kind)
    if isinstance(kind, ObservationKind):
        return kind.describe(group, point, component)
    return f"{kind} {group} {point} {component}"


@dataclass
class AcceptedHypothesis:
    """A systematic error the screening accepted (an Elimination of kind ``hypothesis``):
    the model's :class:`Hypothesis` as accommodated, with its estimate in the units of
    its parameters (``unit``; true = measured + estimate for an offset of measured
    coordinates, true = given + estimate for a freed control point). ``estimate`` and
    ``sigma`` are those of the clean solution's re-test once it is made, the
    ``*_when_accepted`` ones those of the run that accepted it."""

    type: str                     # the hypothesis kind: image-shift, marks-shift, control-point, ...
    label: str
    parameters: list              # the parameter names (dx, dy; X, Y, Z; ...)
    unit: str                     # unit of the parameters
    display: tuple                # (factor, unit) the listings show the estimates in
    redundancy_number: float      # the share of the bias the adjustment does not absorb
    accommodated_as: str          # "parameters", or the label of the edit that made it
    estimate: list
    sigma: list
    estimate_when_accepted: list
    sigma_when_accepted: list
    observations: int             # active observations it touched when accepted
    members: list                 # their labels
    rivals: list = field(default_factory=list)   # hypotheses it cannot be told apart from

    @property
    def key(self) -> tuple:
        """The model's key of the hypothesis (``Hypothesis.key``)."""
        return (self.type, self.label)

    def to_dict(self) -> dict:
        """The JSON record (``docs/result-json.md``: ``eliminations[].hypothesis``)."""
        return {"type": self.type, "label": self.label, "parameters": list(self.parameters), "unit": self.unit,
                "redundancy_number": self.redundancy_number, "accommodated_as": self.accommodated_as,
                "estimate": list(self.estimate), "sigma": list(self.sigma),
                "estimate_when_accepted": list(self.estimate_when_accepted),
                "sigma_when_accepted": list(self.sigma_when_accepted), "observations": self.observations,
                "members": list(self.members), "rivals": list(self.rivals)}


@dataclass
class Elimination:
    """One elimination decided by the screening loop: the unit (kind, group, point,
    component), the test that decided, the action, and its bookkeeping.

    ``component`` lists the unit's components ("xy", "x", "xyz", "Xo"); ``nabla`` and
    ``mdb`` are those of the dominant component (units of the observation);
    ``new_point`` is the number a detached tie measurement got; ``code`` its PAT-M code
    before detachment (to undo it). The loop sets ``reinstated`` when the clean
    solution accepted it and it was put back, and ``final`` when it must stay out."""

    kind: str
    group: str
    point: str
    component: str
    action: Action
    statistic: float = float("nan")
    critical: float = float("nan")
    ratio: float = float("nan")
    w: float = float("nan")
    tau: float = float("nan")
    redundancy_number: float = float("nan")
    nabla: float = float("nan")
    mdb: float = float("nan")
    dominant_component: str = ""
    run: int = 0
    ambiguous_with: list = field(default_factory=list)
    reinstated: bool = False
    reason: str = ""
    new_point: str | None = None
    code: str | None = None
    reinstated_after_run: int | None = None
    final: bool = False
    hypothesis: AcceptedHypothesis | None = None   # kind "hypothesis": what was accepted
    edit: "Elimination | None" = None  # kind "hypothesis" made as an ordinary edit (a control point freed)

    @property
    def label(self) -> str:
        return unit_label(self.kind, self.group, self.point, self.component)

    @property
    def listed_point(self) -> str:
        """The point number the eliminated observations carry afterwards."""
        return self.new_point or self.point


class HypothesisKind(ObservationKind):
    """What the history calls an accepted systematic error (its label: the hypothesis'
    own, then its kind: ``image 12 (image-shift)``)."""

    HYPOTHESIS = ("hypothesis", 8, "{point} ({group})")


@dataclass
class Hypothesis:
    """A systematic error the data may show, beyond one observation or one point: a
    bias C nabla on the computed values, b parameters. ``key`` names it for good
    (kind, label); ``rows`` are the observations it touches; ``columns`` is C (n x b,
    units of the observations per unit of the parameter); ``names`` the parameters
    (``dx``, ``dy``; ``X``, ``Y``, ``Z``; ``affinity``, ``shear``) and ``unit`` theirs
    (SI: m, or 1 for a scale); ``display`` how listings print them.
    Accepting it adds the b parameters to the model (the error is accommodated, not
    removed observation by observation)."""

    kind: str                    # "image-shift", "marks-shift", "control-point", "model-deformation", ...
    label: str                   # "image 12", "manual marks of image 12", "control point 1004", "model 35"
    rows: np.ndarray
    columns: "sp.csr_matrix | tuple"   # C, or (n, rows, cols, values) of C: made a matrix when needed
    names: tuple
    unit: str = ""
    display: tuple = (1.0, "")   # (factor, label) for listings: the estimate times factor, in label
    subject: str = ""            # what it concerns in the case: the image, point or model id
    # the ordinary edit that accommodates it exactly, where there is one (a fixed control
    # point becomes a check point: its coordinates unknowns of the nonlinear model); else
    # its parameters are added to the model (AugmentedModel)
    elimination: "Elimination | None" = None

    @property
    def key(self) -> tuple:
        return (self.kind, self.label)

    def __post_init__(self):
        if isinstance(self.columns, tuple):
            # the triplets of C (a model handing out thousands of hypotheses per run
            # builds no matrix for those the screening does not test)
            n, r, c, v = self.columns
            self.__dict__["_triplets"] = (np.asarray(r, np.int64), np.asarray(c, np.int64), np.asarray(v, float))
            self.__dict__["_n"] = int(n)
            self.columns = None

    @property
    def dimension(self) -> int:
        return len(self.names)

    def matrix(self) -> sp.csr_matrix:
        """C (n x b), as a sparse matrix."""
        if self.columns is None:
            r, c, v = self.__dict__["_triplets"]
            self.columns = sp.csr_matrix((v, (r, c)), shape=(self.__dict__["_n"], self.dimension))
        return self.columns

    def triplets(self) -> tuple:
        """(rows, columns, values) of C, kept with it (a model hands out the same
        hypotheses run after run)."""
        if "_triplets" not in self.__dict__:
            coo = self.matrix().tocoo()
            self.__dict__["_triplets"] = (coo.row.astype(np.int64), coo.col.astype(np.int64), coo.data)
        return self.__dict__["_triplets"]


# -- tables ---------------------------------------------------------------------------
@dataclass
class ObservationTable:
    """One row per observation; arrays of equal length n."""

    kind: np.ndarray        # ObservationKind members (or their strings)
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
        return unit_label(self.kind[i], self.group[i], self.point[i], self.component[i])

    @property
    def constraint(self) -> np.ndarray:
        """True for constraint rows (conditions, not measurements); kinds never change,
        so it is computed once."""
        cached = self.__dict__.get("_constraint")
        if cached is None or len(cached) != len(self.kind):
            kinds = set(self.kind.tolist())
            flagged = [k for k in kinds if getattr(ObservationKind.lookup(k), "constraint", False)]
            cached = np.isin(self.kind, flagged) if flagged else np.zeros(len(self.kind), bool)
            self.__dict__["_constraint"] = cached
        return cached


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


# -- the contract ----------------------------------------------------------------------
class FunctionalModel:
    """Base class and contract of functional models.

    A model sets ``observations`` (:class:`ObservationTable`), ``parameters``
    (:class:`ParameterTable`) and ``linear``, and implements :meth:`evaluate`. The
    screening loop asks :meth:`elimination_action` which units may be eliminated and
    how; the default allows none. ``warnings`` are shown to the user.

    ``convergence_tolerance`` (per parameter, units of the parameter) and
    ``max_iterations`` steer Gauss-Newton for nonlinear models; ``display_scale``
    (factor, unit) is used by terminal tables for v, nabla and MDB, and
    ``display_scales`` (kind -> (factor, unit)) overrides it for single kinds;
    ``sigma0_scale`` (factor, unit) is the one in which outputs show sigma0, a priori and
    a posteriori (a bundle block's sigma0 is a length in its image plane: px or um).
    """

    observations: ObservationTable
    parameters: ParameterTable
    linear: bool = True
    max_iterations: int = 10
    display_scale: tuple = (1.0, "")
    display_scales: dict = {}
    sigma0_scale: tuple = (1.0, "")
    convergence_tolerance: np.ndarray | None = None
    warnings: tuple = ()
    # correlated clusters: (row indices, covariance matrix in the observations' units
    # squared); ObservationTable.sigma holds the square roots of their diagonals
    covariance_blocks: tuple = ()
    # Gauss-Newton factorises the normal equations anew in the first this many iterations
    # only, then takes simplified steps (the last factorisation, the exact gradient) until
    # it converges; the statistics always come from a factorisation at the solution. None:
    # every iteration (the default)
    factorised_iterations: int | None = None
    accepted: tuple = ()          # the hypotheses accommodated as parameters (models.augmented)
    observation_unit: str = ""    # the unit of every observation's values where all kinds share one

    @property
    def base_model(self) -> "FunctionalModel":
        """The model that holds the model-specific bookkeeping (a bundle's stations, a
        network's points) that presenters read: the model itself; for a model with
        accommodated hypotheses (:class:`snoop.models.augmented.AugmentedModel`) its base."""
        return self

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """Computed values f(x) of all n observations and the Jacobian (n x u, sparse)."""
        raise NotImplementedError

    def update(self, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """Apply a Gauss-Newton step; models with constrained parameters override it."""
        return x + dx

    def elimination_action(self, kind, group, point, component) -> Action | None:
        """How a unit (its kind, group, point and tested components) is eliminated, or
        None when it cannot be (a constraint, an observation the model cannot drop)."""
        return None

    def hypotheses(self, x: np.ndarray) -> list:
        """The systematic errors this model can test at x (:class:`Hypothesis`), beyond
        single observations and points; the default: none."""
        return []

    def variance_groups(self) -> np.ndarray:
        """The observation group of every row for variance component estimation (a
        string; "" for rows that belong to none: constraints). The default: the kind."""
        obs = self.observations
        return np.where(obs.constraint, "", np.array([str(k) for k in obs.kind], dtype=object))

    def corrected_case(self, case, hypothesis: Hypothesis, estimate: np.ndarray):
        """``case`` (this model's case, or one made from it) with the accommodated
        systematic error ``hypothesis`` taken out of its data (``estimate``: the
        hypothesis' parameters in the clean solution): the cleaned data a user adjusts
        next. None when the case cannot express the correction."""
        return None

    def apply_edit(self, case, elimination: Elimination, undo: bool = False):
        """Bring this model in place to ``case`` = the model's case with ``elimination``
        made (``undo``: put back): the weights (``observations.active``) and labels of
        the rows it changes, and the model's own bookkeeping. Returns the changed rows,
        or None when the edit changes the structure (unknowns, rows), so the model must
        be built again from ``case``. The default: always None."""
        return None

    def check_edits(self) -> None:
        """After in-place edits (:meth:`apply_edit`): raise DatumDefect when the model's
        own datum rules, which its build applies, no longer hold (the normal equations
        may stay numerically regular). The default: nothing to check."""
        return None

    def snapshot(self) -> "FunctionalModel":
        """A copy that later in-place edits do not change (for the records of a run)."""
        import copy
        new = copy.copy(self)
        o = self.observations
        new.observations = ObservationTable(o.kind, o.group, o.point.copy(), o.component, o.observed,
                                            o.sigma.copy(), o.active.copy(), o.test_unit)
        return new


def connected_parts(jacobian: sp.spmatrix, active: np.ndarray, correlated=()) -> tuple[int, np.ndarray, np.ndarray]:
    """Connected parts of a problem: unknowns linked through common active observations,
    or through active observations correlated with each other (``correlated``: the
    covariance blocks, (row indices, covariance); two active rows of a block with a
    non-zero covariance are joined, as the weight block couples them).

    Returns (number of parts, part of every unknown, part of every observation); parts
    are numbered by their first unknown; an inactive observation belongs to the part of
    its last unknown in column order, an observation with no unknown to part
    ``n_parts`` ("none"). The graph is the bipartite one of unknowns and active
    observations (no A'A product)."""
    jac = sp.csr_matrix(jacobian)
    if not jac.has_sorted_indices:
        jac = jac.copy()
        jac.sort_indices()
    n, u = jac.shape
    act = np.asarray(active, bool)
    # the bipartite graph as CSR without a COO detour: node u + i (observation i) points to
    # the unknowns of its row when it is active (connected_components treats edges as
    # undirected); correlated active rows of one cluster are joined row to row
    per_row = np.diff(jac.indptr)
    counts = np.where(act, per_row, 0)
    indices = jac.indices[np.repeat(act, per_row)]
    extra = []
    for idx, cov in correlated:
        idx = np.asarray(idx, np.int64)
        a, b = np.nonzero(np.triu(np.asarray(cov) != 0, 1))
        both = act[idx[a]] & act[idx[b]]
        extra.append((u + idx[a[both]], u + idx[b[both]]))
    indptr = np.concatenate([np.zeros(u + 1, np.int64), np.cumsum(counts)])
    graph = sp.csr_matrix((np.ones(len(indices), bool), indices, indptr), shape=(u + n, u + n))
    if extra:
        src = np.concatenate([e[0] for e in extra])
        dst = np.concatenate([e[1] for e in extra])
        graph = (graph + sp.csr_matrix((np.ones(len(src), bool), (src, dst)), shape=(u + n, u + n))).tocsr()
    _, label_all = csgraph.connected_components(graph, directed=False)
    # renumber: parts in the order of their first unknown (as csgraph numbers unknowns first)
    uniq, first_index, inverse = np.unique(label_all[:u], return_index=True, return_inverse=True)
    rank = np.empty(len(uniq), np.int64)
    rank[np.argsort(first_index, kind="stable")] = np.arange(len(uniq))
    label = rank[inverse].astype(np.int64)
    n_parts = len(uniq)
    obs_part = np.full(n, n_parts, np.int64)
    has = per_row > 0
    obs_part[has] = label[jac.indices[jac.indptr[1:][has] - 1]]     # the row's last unknown
    return n_parts, label, obs_part


class IndexGroups:
    """Groups of observation indices (test units, their checkable members), stored flat:
    group k is ``flat[start[k]:start[k + 1]]``. Vectorised where lists of arrays were
    Python loops over tens of thousands of units."""

    def __init__(self, flat: np.ndarray, start: np.ndarray):
        self.flat = np.asarray(flat, np.int64)
        self.start = np.asarray(start, np.int64)

    @classmethod
    def from_lists(cls, groups) -> "IndexGroups":
        groups = [np.asarray(g, np.int64) for g in groups]
        sizes = np.array([len(g) for g in groups], np.int64)
        start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        flat = np.concatenate(groups) if groups else np.zeros(0, np.int64)
        return cls(flat, start)

    def __len__(self) -> int:
        return len(self.start) - 1

    def __getitem__(self, k: int) -> np.ndarray:
        return self.flat[self.start[k]:self.start[k + 1]]

    def __iter__(self):
        for k in range(len(self)):
            yield self[k]

    @property
    def sizes(self) -> np.ndarray:
        return np.diff(self.start)

    @property
    def group_of_flat(self) -> np.ndarray:
        """For every entry of ``flat``: the group it belongs to."""
        return np.repeat(np.arange(len(self)), self.sizes)

    def first(self) -> np.ndarray:
        """The first member of every group (-1 for an empty one)."""
        out = np.full(len(self), -1, np.int64)
        ne = self.sizes > 0
        out[ne] = self.flat[self.start[:-1][ne]]
        return out

    def reduce(self, values: np.ndarray, ufunc=np.maximum, empty=np.nan, axis: int = -1) -> np.ndarray:
        """``ufunc`` over each group's entries of ``values`` (one per flat entry; a 2-D
        ``values`` has them along ``axis``, by default its last, and gives one group per
        entry along that axis)."""
        values = np.asarray(values)
        axis = axis % values.ndim
        size = self.common_size()
        if ufunc in (np.maximum, np.minimum) and 0 < size < 8 and values.shape[axis] == len(self.flat):
            # groups of one size (the x, y of image points): entry by entry, ten times
            # faster than reduceat's many short segments, and the same numbers (the
            # maximum does not depend on the order; a sum would, in the last bit)
            def entry(i):
                return values[(slice(None),) * axis + (slice(i, None, size),)]
            out = np.array(entry(0), dtype=np.result_type(values, float))
            for i in range(1, size):
                ufunc(out, entry(i), out=out)
            return out
        shape = list(values.shape)
        shape[axis] = len(self)
        out = np.full(shape, empty, dtype=np.result_type(values, float))
        ne = self.sizes > 0
        if ne.any():
            where = [slice(None)] * values.ndim
            where[axis] = ne
            out[tuple(where)] = ufunc.reduceat(values, self.start[:-1][ne], axis=axis)
        return out

    def gather(self, values: np.ndarray, axis: int = -1) -> np.ndarray:
        """The entries of ``values`` (one per index along ``axis``) in the order of
        ``flat``, for :meth:`reduce`; ``values`` itself when ``flat`` is 0, 1, ..., n-1
        (no copy of a large array)."""
        values = np.asarray(values)
        if self.identity_of(values.shape[axis]):
            return values
        return np.take(values, self.flat, axis=axis)

    def common_size(self) -> int:
        """The size every group has, 0 if they differ (or there are none)."""
        if "_common_size" not in self.__dict__:
            sizes = self.sizes
            self._common_size = int(sizes[0]) if len(sizes) and np.all(sizes == sizes[0]) else 0
        return self._common_size

    def identity_of(self, n: int) -> bool:
        """``flat`` is 0, 1, ..., n - 1 (every index once, in order)."""
        if "_identity" not in self.__dict__:
            f = self.flat
            self._identity = len(f) if (not len(f) or (f[0] == 0 and np.all(np.diff(f) == 1))) else -1
        return self._identity == n

    def keep(self, mask: np.ndarray) -> "IndexGroups":
        """The groups with only the entries where ``mask`` (one per flat entry) holds."""
        mask = np.asarray(mask, bool)
        counts = np.bincount(self.group_of_flat[mask], minlength=len(self))
        return IndexGroups(self.flat[mask], np.concatenate([[0], np.cumsum(counts)]))

    def take(self, groups: np.ndarray) -> "IndexGroups":
        """The groups ``groups`` (indices), in that order."""
        groups = np.asarray(groups, np.int64)
        sizes = self.sizes[groups]
        start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        offs = np.repeat(self.start[groups] - start[:-1], sizes) + np.arange(int(start[-1]))
        return IndexGroups(self.flat[offs], start)

    def concat(self, other: "IndexGroups") -> "IndexGroups":
        return IndexGroups(np.concatenate([self.flat, other.flat]),
                           np.concatenate([self.start, self.start[-1] + other.start[1:]]))

    def padded(self, groups: np.ndarray, width: int) -> np.ndarray:
        """(len(groups), width) member indices of groups of exactly ``width`` members."""
        return self.flat[self.start[np.asarray(groups, np.int64)][:, None] + np.arange(width)[None, :]]


def canonical_part_numbers(n_parts: int, part_of_parameter: np.ndarray, part_of_observation: np.ndarray,
                           parameters: "ParameterTable") -> tuple[np.ndarray, np.ndarray]:
    """The parts of :func:`connected_parts` renumbered independently of the order of the
    unknowns (and so of the input rows): by the natural order (:func:`natural_key`) of
    the first label of their unknowns. Observations of no part keep ``n_parts``. Every
    caller of connected_parts that reports parts uses it (adjust, the fast engine)."""
    if n_parts <= 1:
        return part_of_parameter, part_of_observation
    first: dict = {}
    for j, k in enumerate(part_of_parameter.tolist()):
        key = natural_key(parameters.label(j))
        if k not in first or key < first[k]:
            first[k] = key
    order = sorted(range(n_parts), key=lambda k: first.get(k, ()))
    new = np.empty(n_parts + 1, np.int64)
    new[order] = np.arange(n_parts)
    new[n_parts] = n_parts
    return new[part_of_parameter], new[part_of_observation]
