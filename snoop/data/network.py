"""Plain input records of a geodetic network as gama-local describes it.

Internal units everywhere: metres and radians; standard deviations in metres and
radians; covariances in m^2 / rad^2 (mixed for a cluster that mixes kinds). The a
priori sigma of unit weight (``sigma-apr``) is dimensionless: Gama's weights are
p = sigma_apr^2 / sigma^2 with sigma in mm or cc, and since v / sigma does not depend
on the unit, the same p in metres and radians gives the same adjustment.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

#: one gon in radians, one cc (centicentigon, 1e-4 gon) and one arc second in radians
GON = np.pi / 200.0
CC = GON * 1e-4
ARCSEC = np.pi / (180.0 * 3600.0)
MM = 1e-3


class Kind(str, Enum):
    """Observation kinds (the row ``kind`` of the ObservationTable)."""

    HEIGHT_DIFF = "height-diff"
    DISTANCE = "distance"
    DIRECTION = "direction"
    ANGLE = "angle"
    S_DISTANCE = "s-distance"
    Z_ANGLE = "z-angle"
    AZIMUTH = "azimuth"
    VECTOR = "vector"
    COORDINATE = "coordinate"
    CONSTRAINT = "constraint"

    def __str__(self):
        return self.value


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

    @property
    def right_handed_angles(self) -> bool:
        return self.angles == "right-handed"
