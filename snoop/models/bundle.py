"""The bundle block (DGAP / PAT-B, seeds 000 and 001).

Collinearity with DGAP's conventions (seed 000 eq. 2.2-2.4, 7.1, 11.14):

    x = xp - c u/w + dx,   y = yp - c v/w + dy,   (u, v, w) = R' (X - Xo)

i.e. reduced image coordinates (x - xp, y - yp, -c) and the rotation matrices of eq.
10.1-10.5 (:func:`rotation_matrix`). Observations (all in metres or radians):

* ``image-point``: image coordinates, group = image id, point = point id, component
  x / y; residual v = computed - observed (seed 000 Table 3.2, v = phi(X) - L);
* ``control``: object coordinates with sigma between smin and smax (observed), and the
  coordinates of check points (inactive, v = adjusted - given, a discrepancy);
* ``projection-centre`` / ``attitude``: an observed projection centre (GNSS: Xo Yo Zo)
  and an observed attitude (IMU: all rotation parameters), one test unit each; ``eo``
  for a station whose centre or attitude is observed only in part;
* ``ap``: observed additional parameters; ``position-correction`` /
  ``attitude-correction``: observed coefficients of the correction polynomials;
* ``constraint``: the unit-norm condition of a quaternion (weight constr_wt, eq. 10.6).

GNSS/IMU-supported blocks (seed 000 ch. 12, eq. 12.1-12.6): the station parameters Xo
and a1..a3 are what GNSS and IMU observe; the camera is at Xo + dXo(t) with the
rotation R(a + da(t)), dXo and da polynomials in dt = t - t0 (s) with one set of
coefficients per correction (``.pcor``/``.acor``, usually one per strip), t0 the
smallest exposure time of the block's stations. Eliminated observed parameters stay
unknowns; their observation row gets weight 0 and keeps its discrepancy.

Unknowns by DGAP's sigma rule (seed 000 ch. 8): sigma < smin fixed (no unknown),
smin <= sigma <= smax observed (unknown + observation), sigma > smax free. Object points
are eliminated blockwise (``point_blocks``, reduced normal equations seed 001 eq. 12a/15).
Points without approximations are intersected from the approximate EOs; with
``case.approximations == "auto"`` the EOs come from PAT-B's planar similarity block
(seed 001, 3.3.1; :mod:`snoop.models.bundle_approximations`).
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import replace
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from snoop.data.bundle import CORRECTION_KINDS, EO_KINDS, BundleKind, Station
from snoop.errors import AdjustmentError, DatumDefect
from snoop.geometry.brown import PARAMETERS as BROWN_MODEL_PARAMETERS
from snoop.geometry.brown import BrownCamera, correct
from snoop.geometry.dgap_tables import ANGLE_UNITS, AP_TYPES, EO_TYPES, LENGTH_UNITS
from snoop.geometry.distortion import ap_basis, ap_gradient
from snoop.geometry.rotations import QUAT, rotation_derivatives, rotation_matrix
from snoop.models.bundle_approximations import automatic_eo
from snoop.problem import Action, Elimination, FunctionalModel, Hypothesis, ObservationTable, ParameterTable

PARALLEL_RAYS = 1e-10    # smallest relative eigenvalue of an intersection's normal matrix
# a brown AP set's parameters (dgap_tables.AP_TYPES) -> columns of snoop.geometry.brown's derivatives
BROWN_PARAMETERS = [BROWN_MODEL_PARAMETERS.index({"dxp": "xp", "dyp": "yp", "dc": "c"}.get(n, n))
                    for n in AP_TYPES["brown"]]
BROWN_DC = AP_TYPES["brown"].index("dc")
# datum check of the correction polynomials: a similarity motion of the block keeps less
# than this share of the information (control, observed centres and attitudes) it has
# without the polynomials: a datum defect (DATUM_DEFECT) or a warning (DATUM_WEAK)
DATUM_DEFECT = 1e-9
DATUM_WEAK = 1e-4
MOTIONS = ("shift in X", "shift in Y", "shift in Z", "rotation about X", "rotation about Y", "rotation about Z",
           "scale")


def _motion_names(vectors: np.ndarray) -> list:
    """The similarity motions that span most of a subspace (columns: unit vectors in
    the 7 normalised motions)."""
    if not vectors.shape[1]:
        return []
    share = np.sum(vectors ** 2, axis=1)
    names = [MOTIONS[k] for k in np.flatnonzero(share > 0.5)]
    return names or [MOTIONS[k] for k in np.argsort(-share)[:vectors.shape[1]]]


class _Cor:
    """A correction as the model uses it: its record, the stations (indices) of its
    used images, their dt = t - t0 (s), the unknown index of every coefficient (3, n+1;
    -1: fixed) and the EO column it corrects (0: Xo Yo Zo, 3: the rotation parameters)."""

    def __init__(self, record, stations, dt):
        self.record = record
        self.stations = np.asarray(stations, np.int64)
        self.dt = np.asarray(dt, float)
        self.base = 0 if record.kind == "position" else 3
        self.index = np.full(record.values.shape, -1, np.int64)
        self.rows = np.zeros(0, np.int64)          # image-point rows (pairs' first) of its stations

    @property
    def powers(self) -> np.ndarray:
        """(stations, n+1): dt^j."""
        return self.dt[:, None] ** np.arange(self.record.degree + 1)[None, :]


class _EOTable(NamedTuple):
    """The stations' EO in (S, 7) tables (:meth:`BundleBlockModel._eo_tables`)."""

    values: np.ndarray          # the stations' values (the file's parameterisation; radians)
    index: np.ndarray           # their unknowns, -1: fixed or no such parameter
    width: np.ndarray           # parameters per station (6, or 7 for a quaternion)
    by_type: dict               # EO type -> the stations (rows) of that type


class _Rows:
    """The columns of the observation table while it is built (one list each)."""

    def __init__(self):
        self.kind, self.group, self.point, self.comp = [], [], [], []
        self.obs, self.sig, self.act, self.unit = [], [], [], []

    def add(self, kind, group, point, comp, observed, sigma, active, unit) -> int:
        """One row; its index."""
        self.kind.append(kind)
        self.group.append(group)
        self.point.append(point)
        self.comp.append(comp)
        self.obs.append(observed)
        self.sig.append(sigma)
        self.act.append(active)
        self.unit.append(unit)
        return len(self.kind) - 1

    def table(self) -> ObservationTable:
        return ObservationTable(
            kind=np.array(self.kind, dtype=object), group=np.array(self.group, dtype=object),
            point=np.array(self.point, dtype=object), component=np.array(self.comp, dtype=object),
            observed=np.array(self.obs, float), sigma=np.array(self.sig, float), active=np.array(self.act, bool),
            test_unit=np.array(self.unit, np.int64))


class BundleBlockModel(FunctionalModel):
    """Bundle block of a :class:`snoop.io.dgap.BundleCase` (see the module docstring)."""

    linear = False
    # outputs show residuals, estimated errors and MDBs of image points in micrometres
    # (pixel projects: pixels) and those of other kinds per kind: _display_scales
    display_scale = (1e6, "um")

    def __init__(self, case):
        self.case = case
        lsp = case.lsp
        self.lsp = lsp
        self.display_scales = {BundleKind.CONTROL: (1.0, lsp.unit_objc), BundleKind.EO: (1.0, ""),
                               BundleKind.AP: (1.0, "")}
        self.warnings: list[str] = list(case.warnings)
        self.max_iterations = lsp.max_iter
        self._setup_points()
        self._setup_stations()
        self._setup_aps()
        self._setup_corrections()
        self._build_parameters()
        self._approximations()
        self._build_observations()
        if self.corrections:
            self._check_correction_datum()
        self.display_scales = self._display_scales()
        self.display_scale = self.display_scales[BundleKind.IMAGE_POINT]
        self.sigma0_scale = self.display_scale         # sigma0 weighs image points: their unit

    # -- set-up ---------------------------------------------------------------------
    def _display_scales(self) -> dict:
        """(factor, unit) per kind in which the outputs show v, nabla and MDB: image points
        in pixels when every camera of the block is a CCD camera with the same square
        pixels (PhotoModeler, DBAT, DGAP camera-ccd projects), else in micrometres;
        control coordinates in the .lsp object unit; EO and AP parameters as they are."""
        cams = [self.case.cameras[c] for c in self.camera_ids]
        sizes = {tuple(c.pixel_size) for c in cams}
        image = (1e6, "um")
        if cams and all(c.type == "ccd" for c in cams) and len(sizes) == 1:
            sc, sr = next(iter(sizes))
            if sc > 0 and abs(sc - sr) <= 1e-12 * sc:
                image = (1.0 / sc, "px")
        lu = self.lsp.unit_objc
        return {BundleKind.IMAGE_POINT: image, BundleKind.CONTROL: (1.0 / LENGTH_UNITS[lu], lu),
                BundleKind.EO: (1.0, ""), BundleKind.AP: (1.0, ""), BundleKind.CONSTRAINT: (1.0, "")}

    def _setup_points(self):
        case, lsp = self.case, self.lsp
        sig = case.point_sigmas()
        ips = case.image_points
        # rays per point in the order of first appearance (as the files list them)
        names = np.array([ip.point for ip in ips], dtype=object)
        if len(ips):
            uniq, first, inv = np.unique(names.astype(str), return_index=True, return_inverse=True)
        else:
            uniq, first, inv = np.zeros(0, str), np.zeros(0, np.int64), np.zeros(0, np.int64)
        order = np.argsort(first, kind="stable")
        rank = np.empty(len(uniq), np.int64)
        rank[order] = np.arange(len(uniq))
        pid = rank[inv.ravel()]                                     # point number of every image point
        point_names = [ips[k].point for k in first[order]]
        removed = np.array([ip.removed for ip in ips], bool)
        n_active = np.bincount(pid[~removed], minlength=len(point_names))
        rows_by_point = np.argsort(pid, kind="stable")
        starts = np.searchsorted(pid[rows_by_point], np.arange(len(point_names) + 1))
        rays = {p: rows_by_point[starts[j]:starts[j + 1]].tolist() for j, p in enumerate(point_names)}
        self.removed_points = [p for p in case.points if p not in rays]
        used, self.unused_rays = [], []
        self.point_state, self.point_sigma, self.point_checks, self.point_given = {}, {}, {}, {}
        free_states = ["unknown"] * 3
        for j, p in enumerate(point_names):
            na = int(n_active[j])
            if p in case.points:
                s, checks = sig[p]
                given = case.points[p].xyz.copy()
                states = [lsp.state(v) for v in s]
            elif na >= 2:                     # a new point (the common case)
                used.append(p)
                self.point_state[p] = list(free_states)
                self.point_sigma[p] = np.full(3, lsp.smax_u)
                self.point_checks[p] = set()
                self.point_given[p] = None
                continue
            else:
                s, checks, given = np.full(3, lsp.smax_u), set(), None
                states = list(free_states)
            control = any(st != "unknown" for st in states)
            ok = na >= 2 or (na >= 1 and case.pr.single_ray and control)
            if not ok:
                why = (f"point {p}: {na} ray(s)"
                       + ("" if case.pr.single_ray and control else " (needs 2, or 1 for a control point "
                                                                    "with the single ray option)"))
                for k in rays[p]:
                    self.unused_rays.append((k, why))
                if checks:
                    self.warnings.append(f"check point {p} is not determined ({na} ray(s)): not analysed")
                continue
            used.append(p)
            self.point_state[p] = states
            self.point_sigma[p] = s
            self.point_checks[p] = checks
            self.point_given[p] = given
        self.point_ids = used
        self.point_index = {p: j for j, p in enumerate(used)}
        if self.unused_rays:
            pts = sorted({self.case.image_points[k].point for k, _ in self.unused_rays})
            self.warnings.append(f"{len(pts)} object point(s) with too few rays get no unknowns, their rays are "
                                 f"listed only: {', '.join(pts[:10])}" + (" ..." if len(pts) > 10 else ""))
        for p in case.points:
            if p not in rays and (any(lsp.state(v) != "unknown" for v in sig[p][0]) or sig[p][1]):
                self.warnings.append(f"control/check point {p} is measured in no image: left out")

    def _setup_stations(self):
        case = self.case
        unused = {k for k, _ in self.unused_rays}
        self.obs_rows = [k for k in range(len(case.image_points)) if k not in unused]
        img_used = []
        for k in self.obs_rows:
            iid = case.image_points[k].image
            if iid not in img_used:
                img_used.append(iid)
        self.image_ids = [i for i in case.images if i in set(img_used)]
        st_used = []
        for i in self.image_ids:
            s = case.images[i].station
            if s not in st_used:
                st_used.append(s)
        self.station_ids = st_used
        self.station_index = {s: j for j, s in enumerate(st_used)}
        default_type = next((s.eo_type for s in case.stations.values()), "ext-ori-pok-rot")
        self.stations = {}
        for s in st_used:
            if s in case.stations:
                self.stations[s] = case.stations[s]
            else:   # automatic approximations only: a free station
                n = EO_TYPES[default_type][0]
                self.stations[s] = Station(s, default_type, self.lsp.unit_angle, np.zeros(3),
                                           np.full(3, self.lsp.smax_u), np.zeros(n), np.full(n, self.lsp.smax_u))
        self.camera_ids = []
        for i in self.image_ids:
            c = case.images[i].camera
            if c not in self.camera_ids:
                self.camera_ids.append(c)

    def _setup_aps(self):
        self.ap_sets = [s for s in self.case.ap_sets if s.camera in self.camera_ids]

    def _setup_corrections(self):
        """t0 = the smallest exposure time of the stations in the adjustment (eq. 12.3;
        0 when none is given) and the corrections with images in the adjustment."""
        times = [self.stations[s].time for s in self.station_ids if self.stations[s].time is not None]
        self.time_interval = (min(times), max(times)) if times else (0.0, 0.0)
        self.t0 = self.time_interval[0]
        self.dt = np.array([np.nan if self.stations[s].time is None else self.stations[s].time - self.t0
                            for s in self.station_ids])
        used = set(self.image_ids)
        self.corrections = []
        for c in list(self.case.position_corrections) + list(self.case.attitude_corrections):
            st = []
            for i in c.images:
                if i in used:
                    j = self.station_index[self.case.images[i].station]
                    if j not in st:
                        st.append(j)
            if st and np.isnan(self.dt[st]).any():
                raise AdjustmentError(f"{c.kind} correction {c.id}: images without an exposure time")
            if st:
                self.corrections.append(_Cor(c, st, self.dt[st]))
        kept = {(c.record.kind, c.record.id) for c in self.corrections}
        self.removed_corrections = {
            k: sum(1 for c in pool if (k, c.id) not in kept)
            for k, pool in (("position", self.case.position_corrections), ("attitude", self.case.attitude_corrections))}
        self.station_image = {}
        for i in self.image_ids:
            self.station_image.setdefault(self.case.images[i].station, i)

    def _build_parameters(self):
        lsp = self.lsp
        block, name, init, tol, kinds = [], [], [], [], []
        check = lsp.check if any(lsp.check) else (True, True, True, True)
        lim = [c if on else np.inf for c, on in zip(lsp.conv, check)]

        def add(b, n, v, t, kind):
            block.append(b)
            name.append(n)
            init.append(v)
            tol.append(t)
            kinds.append(kind)
            return len(init) - 1

        # stations: full parameter vectors (constants + unknowns)
        self.eo_values = {}
        self.eo_index = {}
        self.eo_names = {}
        for s in self.station_ids:
            st = self.stations[s]
            names = ["Xo", "Yo", "Zo"] + list(EO_TYPES[st.eo_type][1])
            vals = np.concatenate([st.X0, st.angles]).astype(float)
            sig = st.file_sigmas()
            idx = np.full(len(vals), -1, np.int64)
            for k, (n, v, sg) in enumerate(zip(names, vals, sig)):
                if lsp.state(sg) != "fixed":
                    idx[k] = add(f"station {s}", n, v, lim[1] if k < 3 else lim[2], "eo")
            self.eo_values[s] = vals
            self.eo_index[s] = idx
            self.eo_names[s] = names
        self.ap_index = []
        for a in self.ap_sets:
            idx = np.full(len(a.values), -1, np.int64)
            for k, (n, v, sg) in enumerate(zip(a.names, a.values, a.sigmas)):
                if lsp.state(sg) != "fixed":
                    idx[k] = add(f"ap-set {a.id}", n, v, lim[3], "ap")
            self.ap_index.append(idx)
        for cor in self.corrections:
            c = cor.record
            span = max(float(np.max(np.abs(cor.dt))), 1.0)
            tag = "pos-cor" if c.kind == "position" else "att-cor"
            for i in range(3):
                for j in range(c.degree + 1):
                    if lsp.state(c.sigmas[i, j]) != "fixed":
                        tol_j = (lim[1] if c.kind == "position" else lim[2]) / span ** j
                        cor.index[i, j] = add(f"{tag} {c.id}", c.names[i * (c.degree + 1) + j], c.values[i, j],
                                              tol_j, tag)
        # object points: the unknowns of every point's non-fixed coordinates, in order
        npts = len(self.point_ids)
        self.pt_values = np.full((npts, 3), np.nan)
        for j, p in enumerate(self.point_ids):
            if self.point_given[p] is not None:
                self.pt_values[j] = self.point_given[p]
        free = (np.array([self.point_state[p] for p in self.point_ids], dtype=object).reshape(npts, 3)
                != "fixed")
        self.pt_index = np.full((npts, 3), -1, np.int64)
        self.pt_index[free] = len(init) + np.arange(int(free.sum()))
        jj, kk = np.nonzero(free)
        block += [f"point {self.point_ids[j]}" for j in jj]
        name += ["XYZ"[k] for k in kk]
        init += np.nan_to_num(self.pt_values[jj, kk], nan=0.0).tolist()
        tol += [lim[0]] * len(jj)
        kinds += ["point"] * len(jj)
        counts = free.sum(axis=1)
        blocks = np.split(self.pt_index[free], np.cumsum(counts[counts > 0])[:-1]) if len(jj) else []
        self.parameters = ParameterTable(block=np.array(block, dtype=object), name=np.array(name, dtype=object),
                                         initial=np.array(init, float), point_blocks=blocks)
        self.param_kind = np.array(kinds, dtype=object)
        self.convergence_tolerance = np.array(tol, float)

    # -- approximations ---------------------------------------------------------------
    def _approximations(self):
        """Initial values: PAT-B's automatic EO approximations on request, then spatial
        intersection of the points that have no given approximation."""
        x = self.parameters.initial
        self.approximation_info = {"mode": self.case.approximations, "intersected": {}}
        if self.case.approximations == "auto":
            self.approximation_info["planar"] = automatic_eo(self, x)
        need = [p for p in self.point_ids if self.point_given[p] is None]
        if need:
            xyz, e = self.intersect(need, x)
            for p, v, ee in zip(need, xyz, e):
                j = self.point_index[p]
                self.pt_values[j] = v
                for k in range(3):
                    if self.pt_index[j, k] >= 0:
                        x[self.pt_index[j, k]] = v[k]
                self.approximation_info["intersected"][p] = (v, ee)
        self.parameters.initial = x

    def _eo_tables(self) -> "_EOTable":
        """(S, 7) tables of the stations' values and unknown indices (-1: fixed or no
        such parameter), and the stations of each EO type: built once."""
        if getattr(self, "_eo_table", None) is None:
            ns = len(self.station_ids)
            vals = np.zeros((ns, 7))
            idx = np.full((ns, 7), -1, np.int64)
            width = np.zeros(ns, np.int64)
            by_type = defaultdict(list)
            for j, s in enumerate(self.station_ids):
                k = len(self.eo_values[s])
                vals[j, :k] = self.eo_values[s]
                idx[j, :k] = self.eo_index[s]
                width[j] = k
                by_type[self.stations[s].eo_type].append(j)
            self._eo_table = _EOTable(vals, idx, width, {t: np.array(js) for t, js in by_type.items()})
        return self._eo_table

    def full_eo_matrix(self, x) -> np.ndarray:
        """(S, 7) EO values of all stations at x (the file's parameterisation, radians;
        rows of 3-angle stations padded with 0)."""
        table = self._eo_tables()
        vals, idx = table.values, table.index
        out = vals.copy()
        m = idx >= 0
        out[m] = x[idx[m]]
        return out

    def full_corrections(self, x) -> list:
        """The coefficients (3, n+1) of every correction in the adjustment at x."""
        out = []
        for cor in self.corrections:
            v = cor.record.values.astype(float).copy()
            m = cor.index >= 0
            v[m] = x[cor.index[m]]
            out.append(v)
        return out

    def correction_offsets(self, x) -> np.ndarray:
        """(S, 7) corrections dXo(t), da(t) of every station at x (eq. 12.5, 12.6)."""
        off = np.zeros((len(self.station_ids), 7))
        for cor, coef in zip(self.corrections, self.full_corrections(x)):
            off[cor.stations, cor.base:cor.base + 3] += cor.powers @ coef.T
        return off

    def effective_eo_matrix(self, x) -> np.ndarray:
        """(S, 7) EO of the cameras at x: the stations' parameters plus their corrections
        (eq. 12.1); the same as :meth:`full_eo_matrix` without corrections."""
        eo = self.full_eo_matrix(x)
        if self.corrections:
            eo = eo + self.correction_offsets(x)
        return eo

    def full_eo(self, x):
        """{station: its EO values at x} (metres, radians; quaternion elements)."""
        mat = self.full_eo_matrix(x)
        width = self._eo_tables().width
        return {s: mat[j, :width[j]].copy() for j, s in enumerate(self.station_ids)}

    def full_aps(self, x):
        out = []
        for a, idx in zip(self.ap_sets, self.ap_index):
            v = a.values.astype(float).copy()
            m = idx >= 0
            v[m] = x[idx[m]]
            out.append(v)
        return out

    def full_points(self, x):
        v = self.pt_values.copy()
        m = self.pt_index >= 0
        v[m] = x[self.pt_index[m]]
        return v

    def _image_vectors(self, rows, x):
        """Reduced image vectors (x - xp - dx, y - yp - dy, -c) of image point rows at the
        approximations x (the APs at their current values; a Brown camera's corrected
        coordinates)."""
        case = self.case
        ips = [case.image_points[k] for k in rows]
        cam_of = [case.images[ip.image].camera for ip in ips]
        cams = {c: case.cameras[c] for c in set(cam_of)}
        xs = np.array([ip.x for ip in ips], float)
        ys = np.array([ip.y for ip in ips], float)
        xb = xs - np.array([cams[c].xp for c in cam_of])
        yb = ys - np.array([cams[c].yp for c in cam_of])
        zb = -np.array([cams[c].c for c in cam_of], float)
        cam_arr = np.array(cam_of, dtype=object)
        aps = self.full_aps(x)
        order = sorted(range(len(aps)), key=lambda k: self.ap_sets[k].type != "brown")   # Brown first
        for k in order:
            a, vals = self.ap_sets[k], aps[k]
            sel = cam_arr == a.camera
            if not sel.any():
                continue
            if a.type == "brown":             # the corrected image vector (xc, yc, -c)
                bc = self.brown_camera(k, vals)
                cor = correct(xs[sel], ys[sel], bc)
                xb[sel], yb[sel], zb[sel] = cor.x, cor.y, -bc.c
                continue
            fx, fy = ap_basis(a.type, xb[sel], yb[sel], zb[sel], a.base)
            xb[sel] -= fx @ vals
            yb[sel] -= fy @ vals
        return np.column_stack([xb, yb, zb])

    def intersect(self, points, x):
        """Spatial intersection (least squares over all rays) of ``points`` from the EOs in
        x. Returns coordinates (k, 3) and the RMS distance of the rays (k,) in metres.
        Vectorised: the normal matrices of all points are accumulated at once."""
        case = self.case
        where = {p: i for i, p in enumerate(points)}
        ips = case.image_points
        rows = [k for k in self.obs_rows if ips[k].point in where and not ips[k].removed]
        vec = self._image_vectors(rows, x)
        eo = self.effective_eo_matrix(x)             # the cameras' EO (corrected, eq. 12.1)
        st = np.array([self.station_index[case.images[ips[k].image].station] for k in rows], np.int64)
        rot = np.zeros((len(self.station_ids), 3, 3))
        for j in np.unique(st):
            s = self.station_ids[j]
            n = EO_TYPES[self.stations[s].eo_type][0]
            rot[j] = rotation_matrix(self.stations[s].eo_type, eo[j, 3:3 + n])
        r, o = rot[st], eo[st, :3]
        d = np.einsum("mij,mj->mi", r, vec)
        d /= np.linalg.norm(d, axis=1)[:, None]
        proj = np.eye(3)[None] - d[:, :, None] * d[:, None, :]
        pi = np.array([where[ips[k].point] for k in rows], np.int64)
        nmat = np.zeros((len(points), 9))
        rhs = np.zeros((len(points), 3))
        for c in range(9):
            nmat[:, c] = np.bincount(pi, proj.reshape(-1, 9)[:, c], len(points))
        po = np.einsum("mij,mj->mi", proj, o)
        for c in range(3):
            rhs[:, c] = np.bincount(pi, po[:, c], len(points))
        nmat = nmat.reshape(-1, 3, 3)
        ev = np.linalg.eigvalsh(nmat)
        bad = np.flatnonzero(~(ev[:, 0] >= PARALLEL_RAYS * np.maximum(ev[:, -1], 1e-300)))
        if len(bad):
            p = points[int(bad[0])]
            raise DatumDefect(f"point {p}: spatial intersection not possible (rays parallel or fewer than 2)",
                              [f"point {p}"])
        out = np.linalg.solve(nmat, rhs[:, :, None])[:, :, 0]
        w = out[pi] - o
        dist2 = np.bincount(pi, np.einsum("mi,mi->m", w, w) - np.einsum("mi,mi->m", w, d) ** 2, len(points))
        cnt = np.bincount(pi, minlength=len(points))
        return out, np.sqrt(np.maximum(dist2, 0) / np.maximum(cnt, 1))

    # -- observations -------------------------------------------------------------------
    def _build_observations(self):
        """The observation table: the image points, the observed object coordinates,
        EO parameters, APs and correction coefficients, and the quaternion conditions,
        in that order, each with its test unit; then the static arrays of the image
        rows."""
        rows = _Rows()
        u_id = self._image_point_rows(rows)
        self.n_image_rows = len(rows.kind)
        u_id = self._coordinate_rows(rows, u_id)
        self.param_rows = []           # (row, unknown index)
        self.checkable_rows = {}       # check_parameters key -> row
        u_id = self._station_rows(rows, u_id)
        u_id = self._ap_parameter_rows(rows, u_id)
        u_id = self._correction_rows(rows, u_id)
        self._quaternion_rows(rows, u_id)
        self.observations = rows.table()
        self._image_arrays()

    def _image_point_rows(self, rows) -> int:
        """Image points: two rows each (x, y), one test unit. Returns the next unit."""
        ips = [self.case.image_points[k] for k in self.obs_rows]
        rows.kind = [BundleKind.IMAGE_POINT] * (2 * len(ips))
        rows.group = [ip.image for ip in ips for _ in "xy"]
        rows.point = [ip.point for ip in ips for _ in "xy"]
        rows.comp = ["x", "y"] * len(ips)
        rows.obs = [v for ip in ips for v in (ip.x, ip.y)]
        rows.sig = [v for ip in ips for v in (ip.sx, ip.sy)]
        rows.act = [not ip.removed for ip in ips for _ in "xy"]
        rows.unit = np.repeat(np.arange(len(ips)), 2).tolist()
        return len(ips)

    def _coordinate_rows(self, rows, u_id: int) -> int:
        """Object coordinates: observed control and check coordinates (inactive), one
        unit per point."""
        case, lsp = self.case, self.lsp
        self.coord_rows = []           # (row, point index, component, unknown index)
        for j, p in enumerate(self.point_ids):
            has = False
            for k in range(3):
                st = self.point_state[p][k]
                is_check = k in self.point_checks[p]
                if st == "observed" or is_check:
                    sig = (self.point_sigma[p][k] if st == "observed" else
                           case.points[p].sxyz[k] if case.points[p].sxyz[k] <= lsp.smax else 1.0)
                    row = rows.add(BundleKind.CONTROL, "control", p, "XYZ"[k], self.point_given[p][k], sig,
                                   not is_check and st == "observed", u_id)
                    self.coord_rows.append((row, j, k, self.pt_index[j, k]))
                    has = True
            if has:
                u_id += 1
        return u_id

    def _station_rows(self, rows, u_id: int) -> int:
        """Observed EO parameters: the projection centre and the attitude of a station
        are one unit each (projection-centre, attitude; eo when only some of their
        parameters are observed); inactive those screening released."""
        released = self.case.check_parameters
        for s in self.station_ids:
            st = self.stations[s]
            sig_all = np.concatenate([st.sX0, st.s_angles])
            val_all = np.concatenate([st.X0, st.angles])
            file_sig = st.file_sigmas()
            observed = [self.lsp.state(v) == "observed" for v in file_sig]
            for part, kk in ((BundleKind.PROJECTION_CENTRE, range(3)), (BundleKind.ATTITUDE, range(3, len(file_sig)))):
                whole = all(observed[k] for k in kk)
                for k in kk:
                    if not observed[k]:
                        continue
                    n = self.eo_names[s][k]
                    row = rows.add(part if whole else BundleKind.EO, self.station_image.get(s, s) if whole else s, s,
                                   n, val_all[k], sig_all[k], ("eo", s, n) not in released, u_id + (0 if k < 3 else 1))
                    self.param_rows.append((row, self.eo_index[s][k]))
                    self.checkable_rows[("eo", s, n)] = row
            u_id += 2
        return u_id

    def _ap_parameter_rows(self, rows, u_id: int) -> int:
        """Observed additional parameters, one unit each."""
        for a, idx in zip(self.ap_sets, self.ap_index):
            for k, n in enumerate(a.names):
                if self.lsp.state(a.sigmas[k]) == "observed":
                    row = rows.add(BundleKind.AP, a.id, a.camera, n, a.values[k], a.sigmas[k], True, u_id)
                    self.param_rows.append((row, idx[k]))
                    u_id += 1
        return u_id

    def _correction_rows(self, rows, u_id: int) -> int:
        """Observed coefficients of the correction polynomials, one unit each."""
        released = self.case.check_parameters
        for cor in self.corrections:
            c = cor.record
            for i in range(3):
                for j in range(c.degree + 1):
                    if self.lsp.state(c.sigmas[i, j]) != "observed":
                        continue
                    n = c.names[i * (c.degree + 1) + j]
                    row = rows.add(c.kind_of_rows, c.id, c.id, n, c.values[i, j], c.sigmas[i, j],
                                   (c.kind, c.id, n) not in released, u_id)
                    u_id += 1
                    self.param_rows.append((row, cor.index[i, j]))
                    self.checkable_rows[(c.kind, c.id, n)] = row
        return u_id

    def _quaternion_rows(self, rows, u_id: int) -> None:
        """Quaternion unit-norm conditions (eq. 10.6), weight constr_wt."""
        self.quat_rows = []
        for s in self.station_ids:
            if self.stations[s].eo_type == QUAT:
                idx = self.eo_index[s][3:]
                if np.any(idx >= 0):
                    row = rows.add(BundleKind.CONSTRAINT, s, s, "q'q", 1.0,
                                   self.case.sigma0 / np.sqrt(self.lsp.constr_wt), True, u_id)
                    u_id += 1
                    self.quat_rows.append((row, s))

    def _image_arrays(self):
        """Static arrays of the image rows; where each image point's rows are."""
        case = self.case
        self._image_row = {k: 2 * t for t, k in enumerate(self.obs_rows)}
        self._rays_of = defaultdict(list)
        for k, ip in enumerate(case.image_points):
            self._rays_of[ip.point].append(k)
        ips = [case.image_points[k] for k in self.obs_rows]
        self._img_station = np.array([self.station_index[case.images[ip.image].station] for ip in ips], np.int64)
        self._img_point = np.array([self.point_index[ip.point] for ip in ips], np.int64)
        cams = [case.cameras[case.images[ip.image].camera] for ip in ips]
        self._img_cam = np.array([self.camera_ids.index(c.id) for c in cams], np.int64)
        self._c = np.array([c.c for c in cams])
        self._xp = np.array([c.xp for c in cams])
        self._yp = np.array([c.yp for c in cams])
        self._xobs = np.array([ip.x for ip in ips])
        self._yobs = np.array([ip.y for ip in ips])
        self._ap_rows = [np.flatnonzero(np.array([c.id == a.camera for c in cams], bool)) for a in self.ap_sets]
        self.brown_sets = [k for k, a in enumerate(self.ap_sets) if a.type == "brown"]
        for cor in self.corrections:
            cor.rows = np.flatnonzero(np.isin(self._img_station, cor.stations))
            cor.row_dt = self.dt[self._img_station[cor.rows]]

    # -- datum of the correction polynomials ------------------------------------------------
    def _check_correction_datum(self):
        """Refuse corrections that leave the block undetermined, naming why (DatumDefect):
        a polynomial with fewer distinct exposure times than coefficients, one whose
        images' observed parameters are all free (nothing to correct), and polynomials
        that absorb what fixes the datum (a0 in every strip with no control: the block
        shifts with them). The last is found by testing the seven similarity motions of
        the block (shift, rotation, scale; the image geometry is invariant under them)
        against the information that fixes them: control, observed projection centres
        and attitudes, with and without the polynomials taking up their share (a
        weighted least-squares fit per correction). A motion that keeps less than
        DATUM_DEFECT of its information is undetermined; less than DATUM_WEAK: a warning."""
        lsp = self.lsp
        for cor in self.corrections:
            c = cor.record
            free = [n for n, j in zip(c.names, cor.index.ravel()) if j >= 0]
            times = len(np.unique(np.round(cor.dt, 6)))
            label = f"{c.kind} correction {c.id}"
            if free and times < c.degree + 1:
                raise DatumDefect(f"{label}: degree {c.degree} needs {c.degree + 1} distinct exposure times, its "
                                  f"images have {times}", [f"{c.kind} correction {c.id} {n}" for n in free])
            for i in range(3):
                if not np.any(cor.index[i] >= 0):
                    continue
                k = cor.base + i
                states = [lsp.state(self.stations[self.station_ids[j]].file_sigmas()[k]) for j in cor.stations]
                if all(st == "unknown" for st in states):
                    name = self.eo_names[self.station_ids[cor.stations[0]]][k]
                    mine = [f"{c.kind} correction {c.id} {n}" for n in free if n.startswith(c.components[i])]
                    raise DatumDefect(f"{label}: {c.components[i]} not determined: {name} of all its images is a "
                                      f"free unknown (sigma > smax), which the correction only shifts", mine)
        q0, q1 = self._datum_information()
        d = np.diag(q0)
        if not np.all(d > 0):
            return                                       # a defect without the polynomials: the solver's
        scale = 1.0 / np.sqrt(d)
        lam0, _ = np.linalg.eigh(q0 * scale[:, None] * scale[None, :])
        if lam0[0] < DATUM_WEAK:
            return
        lam, vec = np.linalg.eigh(q1 * scale[:, None] * scale[None, :])
        exact, weak = lam < DATUM_DEFECT, (lam >= DATUM_DEFECT) & (lam < DATUM_WEAK)
        if not (exact | weak).any():
            return
        self.datum_motions = {"undetermined": _motion_names(vec[:, exact]), "weak": _motion_names(vec[:, weak]),
                              "information": lam.tolist()}
        ids = [f"{c.record.kind} correction {c.record.id}" for c in self.corrections]
        ids = ", ".join(ids[:4]) + (f" and {len(ids) - 4} more" if len(ids) > 4 else "")
        nearly = ", ".join(self.datum_motions["weak"])
        if exact.any():
            coefs = [self.parameters.label(j) for c in self.corrections for j in c.index.ravel() if j >= 0]
            gone = ", ".join(self.datum_motions["undetermined"])
            raise DatumDefect(
                f"the correction polynomials absorb the datum: the block's {gone} not determined (datum defect of "
                f"rank {int(exact.sum())})" + (f", nearly so its {nearly}" if nearly else "")
                + f": no control fixes what the coefficients of {ids} take up (a0 in every strip: a shift; a1: "
                  f"rotations and scale); give control points, or fix those coefficients (sigma < smin) in one "
                  f"correction", coefs)
        self.warnings.append(f"the correction polynomials nearly absorb the datum: the block's {nearly} keeps "
                             f"{lam[weak].min():.1e} of the information it has without them (more control fixes it)")

    def _datum_information(self):
        """(7, 7) information of the block's similarity motions without and with the
        correction polynomials (see :meth:`_check_correction_datum`). Motions: shifts of
        1 m, rotations and a scale that move the block's edge by 1 m."""
        x = self.parameters.initial
        obs = self.observations
        w_obs = np.where(obs.active, (self.case.sigma0 / obs.sigma) ** 2, 0.0)
        w_fix = float(w_obs.max(initial=0.0)) or 1.0       # a fixed parameter: it cannot move
        eo = self.effective_eo_matrix(x)
        centres = eo[:, :3]
        mid = centres.mean(axis=0)
        size = max(float(np.max(np.linalg.norm(centres - mid, axis=1))), 1.0)

        def motion(xyz):                                   # (n, 3, 7) displacement per motion
            r = (np.asarray(xyz, float) - mid) / size
            out = np.zeros((len(r), 3, 7))
            out[:, :, :3] = np.eye(3)[None]
            for a in range(3):
                out[:, :, 3 + a] = np.cross(np.eye(3)[a][None, :], r)
            out[:, :, 6] = r
            return out

        q0 = np.zeros((7, 7))
        # object coordinates: observed (active control rows) or fixed
        pts = self.full_points(x)
        w_pt = np.zeros(pts.shape)
        for row, j, k, ui in self.coord_rows:
            w_pt[j, k] = w_obs[row]
        w_pt[self.pt_index < 0] = w_fix
        t = motion(pts)
        q0 += np.einsum("nk,nka,nkb->ab", w_pt, t, t)
        # station parameters: weights of their observations (fixed: w_fix), and what each
        # motion asks of them (the centre moves with the block, the attitude turns with it)
        ns = len(self.station_ids)
        w_st = np.zeros((ns, 7))
        for row, ui in self.param_rows:
            if obs.kind[row] in EO_KINDS:
                s = str(obs.point[row])
                w_st[self.station_index[s], self.eo_names[s].index(obs.component[row])] = w_obs[row]
        table = self._eo_tables()
        idx, width, by_type = table.index, table.width, table.by_type
        w_st[(idx < 0) & (np.arange(7)[None, :] < width[:, None])] = w_fix
        need = np.zeros((ns, 7, 7))
        need[:, :3] = motion(centres)
        rr, dr, _, _ = self._rotations(x)
        for typ, js in by_type.items():
            n_rot = EO_TYPES[typ][0]
            basis = dr[js, :n_rot].reshape(len(js), n_rot, 9)
            for a in range(3):
                # the block turned by w = e_a / size: R -> (I + [w]x) R, dR = [w]x R
                skew = np.cross(np.eye(3)[a], -np.eye(3)) / size
                target = np.einsum("ij,mjk->mik", skew, rr[js]).reshape(len(js), 9)
                for pos, m in enumerate(js):
                    need[m, 3:3 + n_rot, 3 + a] = np.linalg.lstsq(basis[pos].T, target[pos], rcond=None)[0]
        q1 = q0.copy()
        covered = np.zeros((ns, 7), bool)
        for cor in self.corrections:
            c = cor.record
            for i in range(3):
                k = cor.base + i
                st = cor.stations
                a = need[st, k]                              # (m, 7)
                w = w_st[st, k]
                keep = cor.index[i] >= 0
                if not keep.any():
                    continue
                pw = cor.powers[:, keep]
                pw_scale = np.maximum(np.abs(pw).max(axis=0), 1e-300)
                pw = pw / pw_scale                           # columns of comparable size
                rows = [self.checkable_rows.get((c.kind, c.id, c.names[i * (c.degree + 1) + j]))
                        for j in np.flatnonzero(keep)]
                prior = np.array([0.0 if r is None else w_obs[r] for r in rows]) * pw_scale ** 2
                # min |sqrt(w) (a - P c)|^2 + c' prior c, stacked (the condition of P, not its square)
                lhs = np.vstack([np.sqrt(w)[:, None] * pw, np.diag(np.sqrt(prior))])
                rhs = np.vstack([np.sqrt(w)[:, None] * a, np.zeros((len(prior), 7))])
                fit = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
                res = rhs - lhs @ fit
                q1 += res.T @ res
                covered[st, k] = True
        for k in range(7):
            sel = w_st[:, k] > 0
            q0 += need[sel, k].T @ (w_st[sel, k][:, None] * need[sel, k])
            own = sel & ~covered[:, k]                   # not taken up by a correction
            q1 += need[own, k].T @ (w_st[own, k][:, None] * need[own, k])
        return q0, q1

    # -- functional model --------------------------------------------------------------------
    def _rotations(self, x):
        """R (S,3,3), dR (S,4,3,3), the projection centres (S,3) of the cameras at x
        (corrected, eq. 12.1) and the stations' unknown indices (S,7)."""
        eo = self.effective_eo_matrix(x)
        table = self._eo_tables()
        idx, by_type = table.index, table.by_type
        ns = len(self.station_ids)
        rr = np.zeros((ns, 3, 3))
        dr = np.zeros((ns, 4, 3, 3))
        for t, js in by_type.items():
            a = eo[js, 3:3 + EO_TYPES[t][0]]
            rr[js] = rotation_matrix(t, a)
            dr[js, :a.shape[1]] = rotation_derivatives(t, a)
        return rr, dr, eo[:, :3].copy(), idx

    def evaluate(self, x):
        """Computed values of all observations at x and the sparse Jacobian (n x u)."""
        x = np.asarray(x, float)
        n, u = len(self.observations), len(x)
        comp = np.zeros(n)
        rows, cols, vals = [], [], []
        rr, dr, x0, sidx = self._rotations(x)
        pts = self.full_points(x)
        m = len(self.obs_rows)
        if m:
            st, pj = self._img_station, self._img_point
            r = rr[st]                                   # (m,3,3)
            d = pts[pj] - x0[st]                         # (m,3)
            p = np.einsum("mji,mj->mi", r, d)            # R' d
            uu, vv, ww = p[:, 0], p[:, 1], p[:, 2]
            aps = self.full_aps(x) if self.ap_sets else []
            c = self._row_c(aps)                         # camera constant per row (a brown set's dc added)
            fx = self._xp - c * uu / ww
            fy = self._yp - c * vv / ww
            gx = np.column_stack([-c / ww, np.zeros(m), c * uu / ww ** 2])   # d fx / d p
            gy = np.column_stack([np.zeros(m), -c / ww, c * vv / ww ** 2])
            ra = np.arange(m)
            rx, ry = 2 * ra, 2 * ra + 1
            if self.ap_sets:                             # lens corrections (fx, fy, AP columns in place)
                gx, gy = self._ap_terms(aps, uu, vv, ww, c, fx, fy, gx, gy, rx, ry, rows, cols, vals)
            dxd = np.einsum("mij,mj->mi", r, gx)         # d fx / d X (point)
            dyd = np.einsum("mij,mj->mi", r, gy)
            comp[0:2 * m:2] = fx
            comp[1:2 * m:2] = fy
            # point unknowns
            pidx = self.pt_index[pj]                     # (m,3)
            for k in range(3):
                sel = pidx[:, k] >= 0
                rows += [rx[sel], ry[sel]]
                cols += [pidx[sel, k], pidx[sel, k]]
                vals += [dxd[sel, k], dyd[sel, k]]
            # projection centre
            eidx = sidx[st]
            for k in range(3):
                sel = eidx[:, k] >= 0
                rows += [rx[sel], ry[sel]]
                cols += [eidx[sel, k], eidx[sel, k]]
                vals += [-dxd[sel, k], -dyd[sel, k]]
            # rotation parameters: d f / d a_k = d' dR_k g
            drm = dr[st]                                 # (m,4,3,3)
            for k in range(4):
                sel = eidx[:, 3 + k] >= 0
                if not sel.any():
                    continue
                t = np.einsum("mj,mji->mi", d[sel], drm[sel, k])   # d' dR_k
                rows += [rx[sel], ry[sel]]
                cols += [eidx[sel, 3 + k], eidx[sel, 3 + k]]
                vals += [np.einsum("mi,mi->m", t, gx[sel]), np.einsum("mi,mi->m", t, gy[sel])]
            # correction coefficients: d f / d a_ij = d f / d (EO component i) * dt^j
            for cor in self.corrections:
                sel = cor.rows
                if not len(sel):
                    continue
                for i in range(3):
                    if cor.base == 0:
                        bx, by = -dxd[sel, i], -dyd[sel, i]
                    else:
                        t = np.einsum("mj,mji->mi", d[sel], drm[sel, i])
                        bx, by = np.einsum("mi,mi->m", t, gx[sel]), np.einsum("mi,mi->m", t, gy[sel])
                    for j in np.flatnonzero(cor.index[i] >= 0):
                        pw = cor.row_dt ** j
                        rows += [rx[sel], ry[sel]]
                        cols += [np.full(len(sel), cor.index[i, j]), np.full(len(sel), cor.index[i, j])]
                        vals += [bx * pw, by * pw]
        # object coordinate observations
        for row, j, k, ui in self.coord_rows:
            comp[row] = pts[j, k]
            if ui >= 0:
                rows.append(np.array([row])); cols.append(np.array([ui])); vals.append(np.array([1.0]))
        for row, ui in self.param_rows:
            comp[row] = x[ui]
            rows.append(np.array([row])); cols.append(np.array([ui])); vals.append(np.array([1.0]))
        eo_all = self.full_eo(x) if self.quat_rows else {}
        for row, s in self.quat_rows:
            q = eo_all[s][3:]
            comp[row] = q @ q
            idx = self.eo_index[s][3:]
            sel = idx >= 0
            rows.append(np.full(sel.sum(), row)); cols.append(idx[sel]); vals.append(2 * q[sel])
        return comp, self._assemble(rows, cols, vals, n, u)

    def _row_c(self, aps) -> np.ndarray:
        """The camera constant of every image row: the camera file's, plus the ``dc`` of
        a brown set (the Brown model's c acts on the projection)."""
        if not self.brown_sets:
            return self._c
        c = self._c.copy()
        for k in self.brown_sets:
            c[self._ap_rows[k]] += aps[k][BROWN_DC]
        return c

    def brown_camera(self, k: int, values) -> BrownCamera:
        """The Brown camera of AP set ``k`` (a ``brown`` set) with the set's ``values``:
        metres, in the camera's image system (DGAP's; CCD: centred, y up)."""
        a = self.ap_sets[k]
        cam = self.case.cameras[a.camera]
        v = np.asarray(values, float)
        return BrownCamera(cam.c + v[2], cam.xp + v[0], cam.yp + v[1], tuple(v[3:6]), tuple(v[6:8]), v[8], v[9])

    def _ap_terms(self, aps, uu, vv, ww, c, fx, fy, gx, gy, rx, ry, rows, cols, vals):
        """Add the lens corrections of the AP sets to ``fx``, ``fy`` (in place) and their
        columns to the Jacobian pieces; returns d(fx, fy)/d(u, v, w).

        DGAP's linear sets are evaluated at reduced coordinates chosen by ``ap_derivs``
        (seed 000 eq. 11.17-11.19); in ``collinear-equation`` mode those are the
        projection -c u/w, -c v/w, so the corrections depend on the orientation and the
        points too: d(fx, fy)/d(u, v, w) = (I + d(dx, dy)/d(xb, yb)) d(xb, yb)/d(u, v, w)
        (exact). A ``brown`` set replaces xp - c u/w by x + (-c u/w - xc(x)): DBAT's
        residual in the corrected frame, the correction at the measured x, y around the
        current principal point (its Jacobian is exact in every mode)."""
        linear = [k for k, a in enumerate(self.ap_sets) if a.type != "brown" and len(self._ap_rows[k])]
        chain = None
        if linear:
            xb, yb = self._xobs - self._xp, self._yobs - self._yp
            zb = -self._c
            mode = self.lsp.ap_derivs
            if mode == "collinear-equation":
                xb, yb = -c * uu / ww, -c * vv / ww
                chain = np.zeros((len(uu), 2, 2))        # d(dx, dy) / d(xb, yb)
            elif mode == "image-coords-plus-aps":         # eq. 11.18: corrected by the current APs
                xb, yb = xb.copy(), yb.copy()
                x00, y00 = xb.copy(), yb.copy()
                for k in linear:
                    a, sel = self.ap_sets[k], self._ap_rows[k]
                    bx, by = ap_basis(a.type, x00[sel], y00[sel], zb[sel], a.base)
                    xb[sel] -= bx @ aps[k]
                    yb[sel] -= by @ aps[k]
            for k in linear:
                a, v, idx, sel = self.ap_sets[k], aps[k], self.ap_index[k], self._ap_rows[k]
                bx, by = ap_basis(a.type, xb[sel], yb[sel], zb[sel], a.base)
                fx[sel] += bx @ v
                fy[sel] += by @ v
                if chain is not None:
                    chain[sel] += ap_gradient(a.type, xb[sel], yb[sel], zb[sel], a.base, v)
                for j in np.flatnonzero(idx >= 0):
                    rows.append(rx[sel]); cols.append(np.full(len(sel), idx[j])); vals.append(bx[:, j])
                    rows.append(ry[sel]); cols.append(np.full(len(sel), idx[j])); vals.append(by[:, j])
            if chain is not None:
                gx, gy = ((1.0 + chain[:, 0, 0, None]) * gx + chain[:, 0, 1, None] * gy,
                          chain[:, 1, 0, None] * gx + (1.0 + chain[:, 1, 1, None]) * gy)
        for k in self.brown_sets:
            idx, sel = self.ap_index[k], self._ap_rows[k]
            cor = correct(self._xobs[sel], self._yobs[sel], self.brown_camera(k, aps[k]))
            fx[sel] += self._xobs[sel] - cor.x - self._xp[sel]
            fy[sel] += self._yobs[sel] - cor.y - self._yp[sel]
            for j in np.flatnonzero(idx >= 0):
                if j == BROWN_DC:                        # d/dc of -c u/w (and of the projection's lens terms)
                    du, dv = -uu[sel] / ww[sel], -vv[sel] / ww[sel]
                    if chain is not None:
                        ch = chain[sel]
                        du, dv = (1 + ch[:, 0, 0]) * du + ch[:, 0, 1] * dv, ch[:, 1, 0] * du + (1 + ch[:, 1, 1]) * dv
                else:
                    q = BROWN_PARAMETERS[j]
                    du, dv = -cor.d_params[:, 0, q], -cor.d_params[:, 1, q]
                rows.append(rx[sel]); cols.append(np.full(len(sel), idx[j])); vals.append(du)
                rows.append(ry[sel]); cols.append(np.full(len(sel), idx[j])); vals.append(dv)
        return gx, gy

    def _assemble(self, rows, cols, vals, n, u) -> sp.csr_matrix:
        """The sparse Jacobian from its (row, col, value) pieces. The pattern is the same
        at every x: its CSR structure is computed once and only the values are filled in."""
        if not rows:
            return sp.csr_matrix((n, u))
        # the pieces' lengths and ends identify the pattern of this model's Jacobian (its
        # index tables do not change after set-up); the full pattern is built once
        signature = (n, u) + tuple((len(r), int(r[0]), int(r[-1]), int(c[0]), int(c[-1]))
                                   for r, c in zip(rows, cols) if len(r))
        v = np.concatenate(vals)
        cached = getattr(self, "_pattern", None)
        if cached is None or cached[0] != signature:
            flat = np.concatenate(rows).astype(np.int64) * u + np.concatenate(cols)
            keys, inverse = np.unique(flat, return_inverse=True)
            indptr = np.searchsorted(keys // u, np.arange(n + 1)).astype(np.int64)
            index_type = np.int32 if len(keys) < 2 ** 31 else np.int64
            cached = (signature, inverse.ravel().astype(index_type), (keys % u).astype(np.int64), indptr)
            self._pattern = cached
        _, inverse, indices, indptr = cached
        data = np.bincount(inverse, weights=v, minlength=len(indices))
        return sp.csr_matrix((data, indices, indptr), shape=(n, u))

    def apply_edit(self, case, e, undo=False):
        """Weight edits in place (see FunctionalModel.apply_edit): an image point removed
        or put back while its object point keeps enough rays; a control point turned
        into a check point (or back) while none of its coordinates changes between fixed
        and unknown; an observed projection centre, attitude or correction coefficient
        to weight 0 (or back). Anything else changes the structure (None)."""
        obs = self.observations
        if e.kind == BundleKind.IMAGE_POINT:
            k = next(iter(case.image_point_rows(str(e.group), e.point)), None)
            row = self._image_row.get(k) if k is not None else None
            if row is None:
                return None
            p = e.point
            active_rays = sum(1 for kk in self._rays_of[p] if not case.image_points[kk].removed)
            control = any(st != "unknown" for st in self.point_state[p])
            if not (active_rays >= 2 or (active_rays >= 1 and case.pr.single_ray and control)):
                return None
            rows = np.array([row, row + 1], np.int64)
            obs.active[rows] = not case.image_points[k].removed
        elif e.kind == BundleKind.CONTROL:
            p = e.point
            if p not in self.point_index:
                return None
            s, checks = case.point_sigmas()[p]
            states = [self.lsp.state(v) for v in s]
            if any((a == "fixed") != (b == "fixed") for a, b in zip(states, self.point_state[p])):
                return None
            rows = []
            j = self.point_index[p]
            for row, jj, k, _ in self.coord_rows:
                if jj == j:
                    obs.active[row] = k not in checks and states[k] == "observed"
                    rows.append(row)
            if len(rows) != sum(1 for k in range(3) if states[k] == "observed" or k in checks):
                return None
            self.point_state[p], self.point_sigma[p], self.point_checks[p] = states, s, checks
            rows = np.array(rows, np.int64)
        elif e.kind in EO_KINDS or e.kind in CORRECTION_KINDS:
            keys = (case.eo_unit(str(e.point), e.kind, e.component) if e.kind in EO_KINDS else
                    case.correction_unit(e.kind, str(e.group), e.component))
            if not keys or any(k not in self.checkable_rows for k in keys):
                return None
            rows = np.array([self.checkable_rows[k] for k in keys], np.int64)
            obs.active[rows] = [k not in case.check_parameters for k in keys]
        else:
            return None
        self.case = case
        return rows

    def _shift_hypotheses(self, special: dict, n: int) -> list:
        """The image and marks shifts (see :meth:`hypotheses`); ``special``: the type of
        every point that is not a new point ("co", "ch")."""
        cache = self.__dict__.setdefault("_shift_cache", {})

        def shift(ts, kind, label, image):
            key = (label, tuple(ts))
            if key not in cache:
                ts = np.asarray(ts, np.int64)
                k = len(ts)
                rows = np.concatenate([2 * ts, 2 * ts + 1])
                c = (n, rows, np.repeat([0, 1], k), np.ones(2 * k))
                cache[key] = Hypothesis(kind, label, rows, c, ("dx", "dy"), "m", tuple(self.display_scale), image)
            return cache[key]

        ips = [self.case.image_points[k] for k in self.obs_rows]
        by_image = defaultdict(list)
        for t, ip in enumerate(ips):
            by_image[ip.image].append(t)
        out = []
        for img, ts in by_image.items():
            if len(ts) < 3:
                continue
            out.append(shift(ts, "image-shift", f"image {img}", img))
            groups = defaultdict(list)
            for t in ts:
                ip = ips[t]
                if ip.mark_class:
                    groups[f"{ip.mark_class} marks"].append(t)
                kind = special.get(ip.point)
                if kind == "co":
                    groups["control points"].append(t)
                elif kind == "ch":
                    groups["check points"].append(t)
            for cls, sub in groups.items():
                if 2 <= len(sub) < len(ts):
                    out.append(shift(sub, "marks-shift", f"{cls} in image {img}", img))
        return out

    def hypotheses(self, x):
        """A shift (dx, dy) of every image, and of every class of its marks (the reader's
        mark classes, control points, check points) that is not the whole image; a fixed
        control point seen in three or more images, freed (tested as a bias on its fixed
        coordinates, C = df/dX; accommodated as a check point, its coordinates unknowns)."""
        n = len(self.observations)
        if not len(self.obs_rows):
            return []
        # the shifts do not depend on x; the classes of the marks only on the points'
        # types (a control point eliminated becomes a check point): made again when those change
        if "_special_points" not in self.__dict__:        # control and check points (they stay so)
            self.__dict__["_special_points"] = [p for p in self.point_ids if self.point_type(p) != "in"]
        special = tuple((p, self.point_type(p)) for p in self.__dict__["_special_points"])
        cached = self.__dict__.get("_shifts")
        if cached is None or cached[0] != special:
            self.__dict__["_shifts"] = (special, self._shift_hypotheses(dict(special), n))
        out = list(self.__dict__["_shifts"][1])
        rr, _, x0, _ = self._rotations(x)
        pts = self.full_points(x)
        c_row = self._row_c(self.full_aps(x) if self.ap_sets else [])    # a Brown set's dc included
        for p in self.__dict__["_special_points"]:
            fixed = [k for k in range(3) if self.point_state[p][k] == "fixed"]
            j = self.point_index[p]
            ts = np.flatnonzero(self._img_point == j)
            if not fixed or len(ts) < 3:
                continue
            st = self._img_station[ts]
            r = rr[st]
            d = pts[j] - x0[st]
            q = np.einsum("mji,mj->mi", r, d)
            c = c_row[ts]
            gx = np.column_stack([-c / q[:, 2], np.zeros(len(ts)), c * q[:, 0] / q[:, 2] ** 2])
            gy = np.column_stack([np.zeros(len(ts)), -c / q[:, 2], c * q[:, 1] / q[:, 2] ** 2])
            dxd = np.einsum("mij,mj->mi", r, gx)[:, fixed]
            dyd = np.einsum("mij,mj->mi", r, gy)[:, fixed]
            rows = np.concatenate([2 * ts, 2 * ts + 1])
            cols = np.tile(np.arange(len(fixed)), 2 * len(ts))
            vals = np.concatenate([dxd.ravel(), dyd.ravel()])
            rr_rows = np.repeat(rows, len(fixed))
            out.append(Hypothesis("control-point", f"control point {p}", rows, (n, rr_rows, cols, vals),
                                  tuple("XYZ"[k] for k in fixed), "m", tuple(self.display_scales[BundleKind.CONTROL]),
                                  p, Elimination(kind=BundleKind.CONTROL, group="control", point=p,
                                                 component="".join("XYZ"[k] for k in fixed), action=Action.WEIGHT_0)))
        return out + self._time_tag_hypotheses()

    def _time_tag_hypotheses(self) -> list:
        """Wrong time tags of a stretch of images (a clock jump): their GNSS projection
        centres were taken from the trajectory at t + dt, so the observed centres are off
        by v dt (v the flight velocity, from the observed centres over their times). One
        parameter dt (s) per stretch: the images of a strip (a position correction, else
        a run of exposures without a gap of more than three times the median interval)
        from one image to the strip's end, and (without corrections, where a shift of the
        whole strip is not absorbed by the drift's a0) from its start to one image, two
        images or more. The drift polynomials' own change a1 dt is left out (mm/s
        against tens of m/s)."""
        obs = self.observations
        n = len(obs)
        pc = {}
        for s in self.station_ids:
            rows = [self.checkable_rows.get(("eo", s, self.eo_names[s][k])) for k in range(3)]
            if all(r is not None for r in rows) and obs.kind[rows[0]] == BundleKind.PROJECTION_CENTRE \
                    and obs.active[rows].all() and self.stations[s].time is not None:
                pc[s] = np.asarray(rows, np.int64)
        if len(pc) < 4:
            return []
        strips = []
        position = [c for c in self.corrections if c.record.kind == "position"]
        if position:
            for cor in position:
                strips.append((cor.record.id, [self.station_ids[j] for j in cor.stations if self.station_ids[j] in pc]))
        else:
            order = sorted(pc, key=lambda s: self.stations[s].time)
            t = np.array([self.stations[s].time for s in order])
            gaps = np.diff(t)
            cut = np.flatnonzero(gaps > 3 * np.median(gaps)) + 1 if len(gaps) else []
            for k, part in enumerate(np.split(np.array(order, dtype=object), cut)):
                strips.append((str(k + 1), list(part)))
        out = []
        for strip, ids in strips:
            ids = sorted(ids, key=lambda s: self.stations[s].time)
            if len(ids) < 4:
                continue
            t = np.array([self.stations[s].time for s in ids])
            xo = np.array([self.stations[s].X0 for s in ids])
            v = np.gradient(xo, t, axis=0)                   # m/s at every exposure
            stretches = [(k, len(ids)) for k in range(1, len(ids) - 1)]
            if not position:
                stretches += [(0, k) for k in range(2, len(ids))] + [(0, len(ids))]
            for a, b in stretches:
                rows = np.concatenate([pc[s] for s in ids[a:b]])
                c = (n, rows, np.zeros(len(rows), np.int64), v[a:b].ravel())
                first, last = self.station_image.get(ids[a], ids[a]), self.station_image.get(ids[b - 1], ids[b - 1])
                out.append(Hypothesis("time-tag", f"time tags of images {first} to {last}", rows, c, ("dt",), "s",
                                      (1000.0, "ms"), f"{strip}:{a}:{b}"))
        return out

    def variance_groups(self):
        """Image points by their mark class where the reader knows it ("image-point
        manual", "image-point automatic"), else by kind."""
        groups = super().variance_groups()
        for t, k in enumerate(self.obs_rows):
            cls = self.case.image_points[k].mark_class
            if cls:
                groups[2 * t] = groups[2 * t + 1] = f"{BundleKind.IMAGE_POINT} {cls}"
        return groups

    def corrected_case(self, case, hypothesis, estimate):
        """Shifts: the member image points corrected by the estimated offset; a freed
        control point: a check point; wrong time tags: the stretch's observed projection
        centres moved back by v dt."""
        if hypothesis.kind == "time-tag":
            stations = dict(case.stations)
            col = hypothesis.matrix().tocsc()
            rows = np.asarray(hypothesis.rows, np.int64)
            by_station = {}
            for r in rows:
                s = self.observations.point[r]
                by_station.setdefault(s, []).append(r)
            dense = col[:, 0].toarray().ravel()
            for s, rr in by_station.items():
                st = stations[s]
                shift = np.array([dense[r] for r in rr]) * float(estimate[0])
                stations[s] = replace(st, X0=st.X0 - shift)
            return replace(case, stations=stations)
        if hypothesis.kind in ("image-shift", "marks-shift"):
            rows = np.asarray(hypothesis.rows, np.int64)
            indices = sorted({self.obs_rows[int(t)] for t in rows // 2})
            return case.shifted(indices, float(estimate[0]), float(estimate[1]))
        if hypothesis.kind == "control-point":
            return case.freed(hypothesis.subject)
        return None

    def snapshot(self):
        new = super().snapshot()
        new.point_state, new.point_sigma = dict(self.point_state), dict(self.point_sigma)
        new.point_checks = {p: set(c) for p, c in self.point_checks.items()}
        return new

    def elimination_action(self, kind, group, point, component):
        """An image point is removed from its image (still listed with its discrepancy);
        a control point, an observed projection centre, attitude, EO or AP parameter or
        correction coefficient gets weight 0 (a check value whose discrepancy is
        listed). Constraints are not eliminated."""
        if kind == BundleKind.IMAGE_POINT:
            return Action.REMOVE
        if kind in (BundleKind.CONTROL, BundleKind.AP) or kind in EO_KINDS or kind in CORRECTION_KINDS:
            return Action.WEIGHT_0
        return None

    def update(self, x, dx):
        """x + dx; quaternions are normalised afterwards (eq. 10.6)."""
        x = x + np.asarray(dx, float)
        for s in self.station_ids:
            if self.stations[s].eo_type == QUAT:
                idx = self.eo_index[s][3:]
                if np.all(idx >= 0):
                    q = x[idx]
                    x[idx] = q / np.linalg.norm(q)
        return x

    # -- results in the model's terms ---------------------------------------------------
    def angle_factor(self, eo_type):
        """Factor from radians to the output angle unit (.lsp unit_angle)."""
        return 1.0 if eo_type == QUAT else 1.0 / ANGLE_UNITS[self.lsp.unit_angle]

    def initial_eo(self, s):
        return self.full_eo(self.parameters.initial)[s]

    def point_type(self, p) -> str:
        """DGAP's classification: co (any coordinate not free), ch (check), in (new point)."""
        if any(s != "unknown" for s in self.point_state[p]):
            return "co"
        if self.point_checks[p]:
            return "ch"
        return "in"
