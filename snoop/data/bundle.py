"""The records of a bundle block (a DGAP project, seed 000 section 15) and its edits.

``io.dgap`` reads them, ``models.bundle`` adjusts them. Conventions inside snoop:

* lengths in metres: camera constant, principal point and image format of the camera
  file are given in mm (15.4) and converted; image coordinates and their sigmas are
  multiplied by the file's scale factor (15.6) and are then metres (frame cameras) or
  pixels (CCD cameras; converted to metres with the pixel size, see :class:`Camera`);
* angles in radians (the unit of every EO record is given in the file: rad, deg, gon);
  quaternion elements are dimensionless;
* exposure times (15.7, time flag) in seconds; the correction polynomials of chapter 12
  (:class:`Correction`) are polynomials in dt = t - t0, t0 the smallest exposure time of
  the block (eq. 12.3, 12.4);
* ids are the strings of the files.

Eliminations are made on a copy (:meth:`BundleCase.apply`, :meth:`BundleCase.revert`).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from snoop.geometry.dgap_tables import ANGLE_UNITS, AP_TYPES, CS_COMPONENTS, EO_TYPES
from snoop.problem import Elimination, ObservationKind


class BundleKind(ObservationKind):
    """The observations of a bundle block."""

    CONTROL = ("control", 0, "control {point} {component}")              # given object coordinates
    IMAGE_POINT = ("image-point", 2, "image {group} point {point} {component}")   # measured x, y
    EO = ("eo", 3, "station {group} {component}")                         # observed EO parameters (partly)
    AP = ("ap", 4, "AP set {group} {component}")                          # observed additional parameters
    # GNSS/IMU (seed 000 ch. 12): an observed projection centre (Xo Yo Zo) and an observed
    # attitude (all rotation parameters) are one unit each; group the image, point the station
    PROJECTION_CENTRE = ("projection-centre", 1, "projection centre {group}")
    ATTITUDE = ("attitude", 1, "attitude {group}")
    POSITION_CORRECTION = ("position-correction", 5, "position correction {group} {component}")
    ATTITUDE_CORRECTION = ("attitude-correction", 5, "attitude correction {group} {component}")
    CONSTRAINT = ("constraint", 9, "constraint {group} {component}", True)   # unit quaternion (eq. 10.6)


# the kinds of observed exterior orientation parameters, and of observed correction
# coefficients: eliminated as weight-0 rows (the parameter stays an unknown)
EO_KINDS = (BundleKind.EO, BundleKind.PROJECTION_CENTRE, BundleKind.ATTITUDE)
CORRECTION_KINDS = (BundleKind.POSITION_CORRECTION, BundleKind.ATTITUDE_CORRECTION)


@dataclass
class PrOptions:
    """Parameter/options file (15.2); only the single-ray option changes the result."""

    single_ray: bool = False
    print_check_approx: bool = False
    print_check_rays: bool = False
    print_intersection: bool = False
    print_image_coords: bool = False
    print_unknowns: tuple = (False, False, False, False, False)   # obj, eo, ap, pos, att
    debug_upari: bool = False
    debug_intersection: bool = False
    ap_grid: tuple = (0, 0)
    files: tuple = ("none", "none", "none", "none")


@dataclass
class LspOptions:
    """Least-squares options (15.3). Sigmas and limits in metres / radians."""

    sigma0: float = 1e-6
    max_iter: int = 10
    check: tuple = (False, False, True, True)          # obj, pcc, rot, geo(APs)
    conv: tuple = (0.001, 0.001, 1e-6, 1e-8)
    smin: float = 1e-30
    smax: float = 1e30
    smin_u: float = 1e-31
    smax_u: float = 1e31
    unksup_wt: float = 1e-10
    constr_wt: float = 1e-10
    ccoef_lim: float = 0.8
    incr_crd: float = 1.0
    incr_rot: float = 1e-3
    t_quantile: float = 1.96
    atpv_lim: float = 1e-4
    res_lim: float = 1e-5
    unit_objc: str = "m"
    unit_angle: str = "rad"
    adj_interface: str = "native"
    ap_derivs: str = "image-coords-plus-aps"

    def state(self, sigma: float) -> str:
        """DGAP's status of a parameter by its sigma (8.1): fixed, observed or unknown."""
        if sigma < self.smin:
            return "fixed"
        if sigma > self.smax:
            return "unknown"
        return "observed"


@dataclass
class Camera:
    """A camera (15.4). ``c``, ``xp``, ``yp`` in metres. Frame cameras: ``format`` (sx, sy)
    in metres, image coordinates metric. CCD cameras: ``pixels`` (nc, nr) and
    ``pixel_size`` (sc, sr) in metres; image coordinates are pixel coordinates (column,
    row) converted to metric image coordinates by x = (col - (nc-1)/2) sc,
    y = ((nr-1)/2 - row) sr (origin at the sensor centre, y up; an assumption: seed 000
    does not print the conversion)."""

    id: str
    name: str
    type: str            # "frame" or "ccd"
    c: float
    xp: float
    yp: float
    format: tuple = (0.0, 0.0)
    pixels: tuple = (0, 0)
    pixel_size: tuple = (0.0, 0.0)
    line: int | None = None

    def to_metric(self, col, row):
        if self.type != "ccd":
            return col, row
        nc, nr = self.pixels
        sc, sr = self.pixel_size
        return (col - (nc - 1) / 2.0) * sc, ((nr - 1) / 2.0 - row) * sr


@dataclass
class Image:
    id: str
    station: str
    camera: str
    type: str = "image-frame"
    line: int | None = None


@dataclass
class ImagePoint:
    """One measured image point. ``x``, ``y``, ``sx``, ``sy`` metric (metres) in the image
    system; ``raw`` the four numbers of the file, ``scale`` the file's scale factor."""

    image: str
    point: str
    x: float
    y: float
    sx: float
    sy: float
    raw: tuple
    scale: float
    file: str = ""
    line: int | None = None
    removed: bool = False    # eliminated by screening: listed, not an observation
    mark_class: str = ""     # how it was measured, where the reader knows ("manual", "automatic", ...)


@dataclass
class Station:
    """Exterior orientation (15.7): projection centre (m), rotation parameters in radians
    (quaternion: dimensionless), their sigmas, the file's angle unit and flags."""

    id: str
    eo_type: str
    unit: str
    X0: np.ndarray
    sX0: np.ndarray
    angles: np.ndarray
    s_angles: np.ndarray
    time: float | None = None
    matrix_given: bool = False
    file: str = ""
    line: int | None = None
    s_angles_file: np.ndarray | None = None   # sigmas as in the file (decide the state, 8.1)

    def __post_init__(self):
        if self.s_angles_file is None:
            k = 1.0 if self.eo_type == "ext-ori-quaternion" else ANGLE_UNITS[self.unit]
            self.s_angles_file = np.asarray(self.s_angles, float) / k

    def file_sigmas(self) -> np.ndarray:
        """sXo, sYo, sZo, sa1.. as given in the file (metres, file angle unit)."""
        return np.concatenate([self.sX0, self.s_angles_file])


@dataclass
class ObjectPoint:
    """Given object coordinates (approximate for new points) and their sigmas, metres."""

    id: str
    xyz: np.ndarray
    sxyz: np.ndarray
    file: str = ""
    line: int | None = None


@dataclass
class ControlSupport:
    point: str
    type: str            # in, co, ch
    components: str      # xyz, xy, z
    commented: bool = False
    line: int | None = None


@dataclass
class APSet:
    """A set of additional parameters (15.10) for the images of one camera. Values in
    the units of metric reduced image coordinates in metres (dxp, dyp, dc in m; K1 in
    m^-2, ...); ``base`` (p12, p44) in metres (the file gives mm)."""

    type: str
    id: str
    camera: str
    values: np.ndarray
    sigmas: np.ndarray
    base: float | None = None
    line: int | None = None

    @property
    def names(self):
        return AP_TYPES[self.type]


@dataclass
class Correction:
    """A position correction (.pcor, 15.11) or an attitude correction (.acor, 15.12):
    one polynomial of degree n = num_coeff - 1 in dt = t - t0 (s) per component
    (eq. 12.5: X, Y, Z; eq. 12.6: the three rotation parameters a1, a2, a3 of the images'
    parameterisation), added to the exterior orientation of the listed images (eq. 12.1).

    ``values`` and ``sigmas`` have shape (3, n + 1): row = component, column = power of
    dt, i.e. the file's order X a0..an, Y a0..an, Z a0..an. Units: metres per s^j
    (position), radians per s^j (attitude). ``components`` names the rows ("X", "Y", "Z";
    or the rotation parameters, "phi", "omega", "kappa", ...)."""

    kind: str                 # "position" or "attitude"
    id: str
    images: list
    values: np.ndarray
    sigmas: np.ndarray
    components: tuple = ("X", "Y", "Z")
    file: str = ""
    line: int | None = None
    image_lines: dict = field(default_factory=dict)

    @property
    def degree(self) -> int:
        return self.values.shape[1] - 1

    @property
    def names(self) -> list:
        """Coefficient names in the file's order: "X.a0", "X.a1", ..., "Z.an"."""
        return [f"{c}.a{j}" for c in self.components for j in range(self.degree + 1)]

    @property
    def kind_of_rows(self) -> "BundleKind":
        return BundleKind.POSITION_CORRECTION if self.kind == "position" else BundleKind.ATTITUDE_CORRECTION


# -- the case ---------------------------------------------------------------------------
@dataclass
class BundleCase:
    """A DGAP project as :class:`snoop.models.bundle.BundleBlockModel` adjusts it."""

    name: str
    directory: Path
    cfg_path: Path
    files: list                      # [(keyword, filename, line)] of the .cfg
    pr: PrOptions
    lsp: LspOptions
    cameras: dict
    images: dict
    image_points: list
    stations: dict
    points: dict
    control_support: list
    ap_sets: list
    approximations: str = "given"    # "given", or "auto": PAT-B's automatic approximations
    check_components: dict = field(default_factory=dict)   # from screening: point -> set of 0,1,2
    correlations: bool = False       # list correlations above ccoef_lim
    description: str = ""
    warnings: list = field(default_factory=list)
    model_type: str = "bundle"
    # sigmas of observed AP parameters freed by screening: (kind, group, name) -> sigmas
    original_sigmas: dict = field(default_factory=dict)
    # the project this case was converted from when it is not a DGAP project (a
    # snoop.data.closerange.CloseRangeProject): cleaned cases are written in its format
    origin: object = None
    position_corrections: list = field(default_factory=list)    # Correction records (.pcor)
    attitude_corrections: list = field(default_factory=list)    # Correction records (.acor)
    # observed parameters whose observation screening set to weight 0 (a check value, like
    # a check point): ("eo", station, "Xo") or ("position"/"attitude", correction id, "X.a0")
    check_parameters: frozenset = frozenset()

    @property
    def sigma0(self) -> float:
        """A priori sigma of unit weight in metres (.lsp)."""
        return self.lsp.sigma0

    # -- stochastic status of object points ------------------------------------------
    def point_sigmas(self) -> dict:
        """Effective sigmas per point after control support (15.9) and screening, and
        the components that are check coordinates: {id: (sigma (3,), set of checks)}."""
        out = {p: (pt.sxyz.copy(), set()) for p, pt in self.points.items()}
        for cs in self.control_support:
            if cs.commented or cs.point not in out:
                continue
            s, checks = out[cs.point]
            for k in CS_COMPONENTS[cs.components]:
                if cs.type == "in":
                    s[k] = self.lsp.smax_u
                    checks.discard(k)
                elif cs.type == "co":
                    if s[k] > self.lsp.smax:
                        s[k] = self.lsp.smin_u
                    checks.discard(k)
                else:
                    s[k] = self.lsp.smax_u
                    checks.add(k)
        for p, comps in self.check_components.items():
            if p in out:
                s, checks = out[p]
                for k in comps:
                    s[k] = self.lsp.smax_u
                    checks.add(k)
        return out

    # -- edits ----------------------------------------------------------------------
    def image_point_rows(self, image: str, point: str) -> list:
        """The indices into ``image_points`` of point ``point`` in image ``image``. The
        index belongs to one list object; an edit that only flags points (``apply``,
        ``revert``) hands it on to the new case's list."""
        index = self.__dict__.get("_ip_index")
        if index is None or index[0] is not self.image_points:
            table = {}
            for k, ip in enumerate(self.image_points):
                table.setdefault((ip.image, ip.point), []).append(k)
            index = self.__dict__["_ip_index"] = (self.image_points, table)
        return index[1].get((image, point), [])

    def apply(self, e: Elimination) -> tuple["BundleCase", Elimination]:
        """A new case with ``e`` made: an image point is removed from its image (it stays
        listed), a control point becomes a check point (all its coordinates), an observed
        projection centre or attitude (all its observed parameters) or an observed
        correction coefficient gets weight 0 (a check value; the parameter stays an
        unknown), an observed AP parameter becomes a free unknown. Returns the case and
        ``e``."""
        return self._change(e, undo=False), e

    def revert(self, e: Elimination) -> "BundleCase":
        """A new case with ``e`` undone."""
        return self._change(e, undo=True)

    def shifted(self, indices, dx: float, dy: float) -> "BundleCase":
        """A new case with the image points ``indices`` (into ``image_points``) corrected
        by (-dx, -dy) metres of metric image coordinates, in their file's numbers too
        (``raw``: the file's scale, and for CCD cameras its pixels and row direction):
        a systematic offset of the measurements taken out of the data."""
        new = copy.copy(self)
        pts = list(self.image_points)
        for k in indices:
            ip = pts[k]
            cam = self.cameras[self.images[ip.image].camera]
            if cam.type == "ccd":
                dcol, drow = dx / (ip.scale * cam.pixel_size[0]), -dy / (ip.scale * cam.pixel_size[1])
            else:
                dcol, drow = dx / ip.scale, dy / ip.scale
            raw = (ip.raw[0] - dcol, ip.raw[1] - drow) + tuple(ip.raw[2:])
            pts[k] = replace(ip, x=ip.x - dx, y=ip.y - dy, raw=raw)
        new.image_points = pts
        return new

    def freed(self, point: str) -> "BundleCase":
        """A new case in which control point ``point`` is a check point (its given
        coordinates are kept and compared, not used): its coordinates are estimated."""
        new = copy.copy(self)
        checks = {p: set(c) for p, c in self.check_components.items()}
        checks[point] = set(range(3))
        new.check_components = checks
        return new

    def _change(self, e: Elimination, undo: bool) -> "BundleCase":
        new = copy.copy(self)
        kind, group, point = e.kind, str(e.group), str(e.point)
        if kind == BundleKind.IMAGE_POINT:
            ks = self.image_point_rows(group, point)
            if not ks:
                raise ValueError(f"image {group} has no point {point}")
            pts = list(self.image_points)
            for k in ks:
                pts[k] = replace(pts[k], removed=not undo)
            new.image_points = pts
            new.__dict__["_ip_index"] = (pts, self.__dict__["_ip_index"][1])   # the same points, in the same order
        elif kind == BundleKind.CONTROL:
            if point not in self.points:
                raise ValueError(f"no object point {point}")
            checks = {p: set(c) for p, c in self.check_components.items()}
            cur = checks.setdefault(point, set())
            if undo:
                cur -= set(_components(e.component))
            else:
                cur |= set(range(3))      # the whole point becomes a check point
            if not cur:
                del checks[point]
            new.check_components = checks
        elif kind in EO_KINDS:
            new.check_parameters = self._checked(self.eo_unit(point, kind, e.component), undo)
        elif kind in CORRECTION_KINDS:
            new.check_parameters = self._checked(self.correction_unit(kind, group, e.component), undo)
        elif kind == BundleKind.AP:
            new.ap_sets = list(self.ap_sets)
            new.original_sigmas = dict(self.original_sigmas)
            for i, s in enumerate(self.ap_sets):
                if s.id == group:
                    new.ap_sets[i] = _free_ap(s, e.component, undo, new.original_sigmas, self.lsp.smax_u)
        else:
            raise ValueError(f"bundle block: cannot eliminate {kind!r}")
        return new

    def _checked(self, keys, undo: bool) -> frozenset:
        keys = set(keys)
        if not keys:
            raise ValueError("no observed parameter to eliminate")
        return frozenset(self.check_parameters - keys if undo else self.check_parameters | keys)

    def eo_unit(self, station: str, kind, component: str = "") -> list:
        """The observed parameters of a station's projection centre (kind
        projection-centre, or eo with a position component) or of its attitude, as
        ``check_parameters`` keys: an elimination takes the whole unit, as a control
        point's."""
        st = self.stations.get(station)
        if st is None:
            raise ValueError(f"no station {station}")
        names = ["Xo", "Yo", "Zo"] + list(EO_TYPES[st.eo_type][1])
        if kind == BundleKind.PROJECTION_CENTRE:
            part = range(3)
        elif kind == BundleKind.ATTITUDE:
            part = range(3, len(names))
        else:
            first = _parameter_names(component, names)[0]
            part = range(3) if names.index(first) < 3 else range(3, len(names))
        sig = st.file_sigmas()
        return [("eo", station, names[k]) for k in part if self.lsp.state(sig[k]) == "observed"]

    def correction_unit(self, kind, cid: str, component: str) -> list:
        """The ``check_parameters`` keys of the coefficients a unit of a correction names
        ("X.a0", or several concatenated)."""
        c = self.correction(kind, cid)
        return [(c.kind, c.id, n) for n in _parameter_names(component, c.names)]

    def correction(self, kind, cid: str) -> Correction:
        pool = self.position_corrections if kind == BundleKind.POSITION_CORRECTION else self.attitude_corrections
        for c in pool:
            if c.id == cid:
                return c
        raise ValueError(f"no {kind} {cid}")


def _components(comp) -> tuple:
    comp = str(comp or "xyz").lower()
    out = tuple(sorted({"xyz".index(c) for c in comp if c in "xyz"}))
    return out or (0, 1, 2)


def _parameter_names(component: str, names) -> list:
    """The parameter names that a tested component string concatenates ("Xo",
    "XoYoZo", "a13"), split from the left, longest name first."""
    out, rest = [], component
    ordered = sorted(names, key=len, reverse=True)
    while rest:
        name = next((n for n in ordered if rest.startswith(n)), None)
        if name is None:
            raise ValueError(f"no parameter {component!r} among {', '.join(names)}")
        out.append(name)
        rest = rest[len(name):]
    return out


def _free_ap(s: APSet, component: str, undo: bool, store: dict, free_sigma: float) -> APSet:
    """weight 0 for observed additional parameters (undo: back)."""
    s = copy.deepcopy(s)
    for name in _parameter_names(component, s.names):
        k = list(s.names).index(name)
        key = ("ap", s.id, name)
        if undo:
            s.sigmas[k] = store.get(key, s.sigmas[k])
        else:
            store[key] = s.sigmas[k]
            s.sigmas[k] = free_sigma
    return s
