"""The records of a geodetic network as gama-local describes it, its observation
kinds, and the case record with the edits of screening.

Internal units everywhere: metres and radians; standard deviations in metres and
radians; covariances in m^2 / rad^2 (mixed for a cluster that mixes kinds). The a
priori sigma of unit weight (``sigma-apr``) is dimensionless: Gama's weights are
p = sigma_apr^2 / sigma^2 with sigma in mm or cc, and since v / sigma does not depend
on the unit, the same p in metres and radians gives the same adjustment.

A test unit is named by (kind, group, point): group the stand-point (``from``),
point the target (``to``; an angle ``bs-fs``); a repeated observation of the same
kind between the same points gets ``#2``, ``#3``, ... on its point
(:func:`unit_keys`). A GNSS vector is one unit of three components, an observed
point of ``<coordinates>`` one unit of its given components.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from snoop.problem import Action, Elimination, ObservationKind

#: one gon in radians, one cc (centicentigon, 1e-4 gon) and one arc second in radians
GON = np.pi / 200.0
CC = GON * 1e-4
ARCSEC = np.pi / (180.0 * 3600.0)
MM = 1e-3


class NetworkKind(ObservationKind):
    """The observations of a geodetic network: Gama's element names (the JSON ``kind``),
    the priority of ties between tests that cannot be told apart (observed coordinates
    first, like control points; then distances and height differences; then angles),
    and the label of one test unit."""

    COORDINATE = ("coordinate", 0, "coordinate {point} {component}")
    HEIGHT_DIFF = ("height-diff", 1, "height-diff {group}-{point}")
    DISTANCE = ("distance", 1, "distance {group}-{point}")
    S_DISTANCE = ("s-distance", 1, "s-distance {group}-{point}")
    VECTOR = ("vector", 1, "vector {group}-{point}")
    DIRECTION = ("direction", 2, "direction {group}-{point}")
    ANGLE = ("angle", 2, "angle {point} at {group}")
    Z_ANGLE = ("z-angle", 2, "z-angle {group}-{point}")
    AZIMUTH = ("azimuth", 2, "azimuth {group}-{point}")
    # the minimum-norm datum of a free network: conditions, not measurements
    CONSTRAINT = ("datum", 9, "datum condition {component}", True)

    def __str__(self):
        return self.value


Kind = NetworkKind      # the short name used throughout the network modules

#: the component of a scalar observation in the ObservationTable (the observed value);
#: vectors and observed coordinates have x, y, z (one character each, as the loop's
#: unit components are strings of components)
SCALAR = "l"
#: the component names of the JSON and of Gama: per kind, per table component
GAMA_COMPONENT = {Kind.HEIGHT_DIFF: "dh", Kind.DISTANCE: "d", Kind.S_DISTANCE: "s", Kind.DIRECTION: "dir",
                  Kind.ANGLE: "ang", Kind.Z_ANGLE: "zen", Kind.AZIMUTH: "az"}


def json_component(kind, component: str) -> str:
    """The component as the JSON shows it: ``dx``/``dy``/``dz`` of a vector, ``x``/``y``/
    ``z`` of an observed coordinate, Gama's short name of a scalar (``d``, ``dir``, ...)."""
    if kind == Kind.VECTOR:
        return "d" + component
    return GAMA_COMPONENT.get(Kind.lookup(kind), component)


#: kinds whose value is an angle (radians internally, gon / d-m-s in the input)
ANGULAR = frozenset({Kind.DIRECTION, Kind.ANGLE, Kind.Z_ANGLE, Kind.AZIMUTH})
#: kinds whose observation equations are linear in the coordinates
LINEAR = frozenset({Kind.HEIGHT_DIFF, Kind.VECTOR, Kind.COORDINATE, Kind.CONSTRAINT})


@dataclass
class GamaPoint:
    """A ``<point>`` of ``<points-observations>``. Coordinates in metres (None: not
    given). ``fix`` and ``adj`` as written (``xy``, ``XY``, ``z``, ``Z``, ``xyz``,
    ``XYZ``, ``xyZ``, ``XYz``); upper case in ``adj`` = constrained (datum point of a
    free network), ``fix`` takes precedence over ``adj``."""

    id: str
    x: float | None = None
    y: float | None = None
    z: float | None = None
    fix: str = ""
    adj: str = ""
    line: int | None = None

    @property
    def fixed_xy(self) -> bool:
        return "x" in self.fix.lower()

    @property
    def fixed_z(self) -> bool:
        return "z" in self.fix.lower()

    @property
    def adjusted_xy(self) -> bool:
        return not self.fixed_xy and "x" in self.adj.lower()

    @property
    def adjusted_z(self) -> bool:
        return not self.fixed_z and "z" in self.adj.lower()

    @property
    def constrained_xy(self) -> bool:
        return self.adjusted_xy and "X" in self.adj

    @property
    def constrained_z(self) -> bool:
        return self.adjusted_z and "Z" in self.adj


@dataclass
class GamaObservation:
    """One observation element of the input (a scalar observation, a ``<vec>`` with
    three components, or a ``<point>`` of ``<coordinates>`` with its given components).

    ``value``: metres / radians (for a vector (dx, dy, dz) in metres, for a coordinate
    point the given components in ``components`` order). ``sigma``: the a priori
    standard deviations of the components, metres / radians, as Gama reads them
    (explicit ``stdev``, the default of ``<points-observations>``, sigma_apr sqrt(D km)
    for levelling, or the cluster's ``cov-mat``). Angles: directions and angles are
    measured in the sense of the network's ``angles`` attribute; zenith angles from
    the zenith. ``from_dh`` / ``to_dh``: instrument and target heights, metres.
    """

    kind: Kind
    element: str                  # the input element: dh, distance, direction, angle, ...
    cluster: int                  # index into GamaNetwork.clusters
    line: int | None
    from_id: str | None = None
    to_id: str | None = None      # angle: None (see left_id / right_id)
    left_id: str | None = None    # angle: the backsight (bs / left)
    right_id: str | None = None   # angle: the foresight (fs / right)
    value: np.ndarray = field(default_factory=lambda: np.zeros(0))
    components: tuple = ()        # "dh", "d", "s", "dir", "ang", "zen", "az", "dx", "x", ...
    sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sigma_source: str = ""        # "stdev", "default", "dist", "cov-mat"
    unit_scale: np.ndarray = field(default_factory=lambda: np.zeros(0))  # input unit of sigma -> internal
    dms: bool = False             # the angle was given in degrees-minutes-seconds
    from_dh: float | None = None
    to_dh: float | None = None
    dist_km: float | None = None  # levelling section length
    extern: str | None = None

    @property
    def size(self) -> int:
        return len(self.components)


@dataclass
class GamaCluster:
    """An observation group of the input: ``<obs>`` (a station's set), ``<height-
    differences>``, ``<coordinates>`` or ``<vectors>``; ``covariance`` (internal
    units, k x k over the cluster's scalar components in input order) when the input
    has a ``<cov-mat>``, else None."""

    tag: str
    index: int
    label: str
    line: int | None
    from_id: str | None = None
    from_dh: float | None = None
    observations: list = field(default_factory=list)     # indices into GamaNetwork.observations
    covariance: np.ndarray | None = None
    cov_band: int | None = None
    cov_line: int | None = None


@dataclass
class GamaParameters:
    """``<parameters>``: sigma_apr (dimensionless, Gama's default 10), conf_pr (0.95),
    tol_abs (mm, 1000), sigma_act ("aposteriori" or "apriori")."""

    sigma_apr: float = 10.0
    conf_pr: float = 0.95
    tol_abs: float = 1000.0
    sigma_act: str = "aposteriori"
    update_constrained_coordinates: bool = False
    algorithm: str | None = None
    cov_band: int | None = None


@dataclass
class GamaNetwork:
    """A gama-local network: points, observation records, clusters, parameters, the
    axes orientation (``axes_xy``: first letter the direction of x, second of y) and
    the sense of observed angles (``angles``: left-handed = clockwise)."""

    path: str
    axes_xy: str = "ne"
    angles: str = "left-handed"
    description: str = ""
    parameters: GamaParameters = field(default_factory=GamaParameters)
    points: dict = field(default_factory=dict)            # id -> GamaPoint, input order
    observations: list = field(default_factory=list)      # GamaObservation, input order
    clusters: list = field(default_factory=list)          # GamaCluster, input order
    tree: object = field(default=None, repr=False)        # the parsed element tree (writer)


# -- test units and the case record ----------------------------------------------------
def table_components(o: GamaObservation) -> tuple:
    """The ObservationTable components of one record: ``l`` for a scalar, ``x y z`` for
    a vector (its dx dy dz), the given components of an observed point."""
    if o.kind == Kind.VECTOR:
        return ("x", "y", "z")
    if o.kind == Kind.COORDINATE:
        return tuple(o.components)
    return (SCALAR,)


def unit_keys(network: GamaNetwork) -> list:
    """(kind, group, point) of every observation record, in input order: group = the
    stand-point, point = the target (angles ``bs-fs``); repeats get ``#2``, ``#3``."""
    seen: dict = {}
    out = []
    for o in network.observations:
        if o.kind == Kind.ANGLE:
            point = f"{o.left_id}-{o.right_id}"
        else:
            point = o.to_id if o.to_id is not None else o.from_id
        key = (o.kind.value, o.from_id, point)
        k = seen.get(key, 0) + 1
        seen[key] = k
        out.append((o.kind.value, o.from_id, point if k == 1 else f"{point}#{k}"))
    return out


@dataclass
class NetworkCase:
    """A network to adjust and screen: the records read (``network``), where they came
    from (``path``, ``source_format`` "gama" for gama-local XML or "csv" for the plain
    case.toml format), and the eliminated components (``removed``: record index ->
    table components taken out). Edits make new records; the network itself is shared
    and never changed."""

    name: str
    network: GamaNetwork
    path: Path
    source_format: str = "gama"
    removed: dict = field(default_factory=dict)
    notes: dict = field(default_factory=dict)      # record index -> why it was eliminated (the cleaned .gkf says so)
    description: str = ""
    toml_text: str = ""
    model_type: str = "network"
    warnings: list = field(default_factory=list)
    _keys: list | None = field(default=None, repr=False, compare=False)

    @property
    def sigma0(self) -> float:
        """Gama's sigma-apr (dimensionless; sigmas in metres and radians give the same p)."""
        return self.network.parameters.sigma_apr

    @property
    def keys(self) -> list:
        if self._keys is None:
            self._keys = unit_keys(self.network)
        return self._keys

    def records_of(self, kind, group, point) -> list:
        """Indices of the records that make the unit (kind, group, point)."""
        key = (str(kind), str(group), str(point))
        return [k for k, kk in enumerate(self.keys) if kk == key]

    def kept(self) -> np.ndarray:
        """Mask over the records: True unless every component was eliminated."""
        mask = np.ones(len(self.network.observations), bool)
        for k, comps in self.removed.items():
            if set(table_components(self.network.observations[k])) <= set(comps):
                mask[k] = False
        return mask

    def _unit_components(self, k: int, component: str) -> str:
        """What an elimination of ``component`` of record k takes out: a vector always
        as a whole (Gama has no partial vector), an observed point's x and y together."""
        o = self.network.observations[k]
        comps = set(component) & set(table_components(o)) or set(table_components(o))
        if o.kind == Kind.VECTOR:
            comps = set("xyz")
        elif o.kind == Kind.COORDINATE and comps & set("xy"):
            comps |= set("xy") & set(o.components)
        return "".join(c for c in table_components(o) if c in comps)

    def apply(self, e: Elimination) -> tuple["NetworkCase", Elimination]:
        """A new case with the unit of ``e`` taken out (its rows become weight-0 rows of
        the next model: still listed with their discrepancies); returns it and ``e`` as
        made (the components actually taken out)."""
        ks = self.records_of(e.kind, e.group, e.point)
        if not ks:
            raise ValueError(f"no observation {e.label} in {self.name}")
        removed, notes = dict(self.removed), dict(self.notes)
        made = e
        why = f"run {e.run}, {e.label}: test {e.statistic:.2f} > {e.critical:.2f}" \
            if np.isfinite(e.statistic) and np.isfinite(e.critical) else f"run {e.run}, {e.label}"
        for k in ks:
            comps = self._unit_components(k, e.component)
            removed[k] = "".join(sorted(set(removed.get(k, "")) | set(comps)))
            notes[k] = why
            if comps != e.component:
                made = replace(e, component=comps)
        return replace(self, removed=removed, notes=notes), made

    def revert(self, e: Elimination) -> "NetworkCase":
        """A new case with ``e`` undone (the observation is put back)."""
        removed, notes = dict(self.removed), dict(self.notes)
        for k in self.records_of(e.kind, e.group, e.point):
            left = set(removed.get(k, "")) - set(self._unit_components(k, e.component))
            if left:
                removed[k] = "".join(sorted(left))
            else:
                removed.pop(k, None)
                notes.pop(k, None)
        return replace(self, removed=removed, notes=notes)

    def action(self, kind) -> Action | None:
        """How a unit of ``kind`` is eliminated: observed coordinates go to weight 0 (a
        check value, like control points), observations are removed, datum conditions
        cannot be."""
        kind = Kind.lookup(kind)
        if kind == Kind.CONSTRAINT:
            return None
        return Action.WEIGHT_0 if kind == Kind.COORDINATE else Action.REMOVE
