"""Geodetic networks (1-D, 2-D, 3-D) as GNU Gama's gama-local defines them.

Observations (rows of the ObservationTable, in input order; ``kind`` = Gama's name):

===============  =========================================  ==========  =============
kind             computed value f(x)                        component   unit
===============  =========================================  ==========  =============
height-diff      z_to - z_from                              dh          m
distance         sqrt(dx^2 + dy^2)                          d           m
s-distance       sqrt(dx^2 + dy^2 + dz^2)                   s           m
direction        a(from, to) - omega_set                    dir         rad
angle            a(from, fs) - a(from, bs)                  ang         rad
z-angle          atan2(horizontal distance, dz)             zen         rad
azimuth          a(from, to)                                az          rad
vector           (x, y, z)_to - (x, y, z)_from              dx, dy, dz  m
coordinate       x, y or z of the point                     x, y, z     m
constraint       E'(x_S - x_S0), the free-network datum     c1, c2 ...  m
===============  =========================================  ==========  =============

Residuals v = f(x_hat) - l (computed minus observed). a(from, to) is the bearing in
the sense of the network's ``angles``: with (dN, dE) the coordinate differences
mapped to north/east by ``axes-xy`` (first letter: where x points, second: where y
points), beta = atan2(dE, dN) is clockwise from north; a = beta for left-handed
(clockwise) angles, a = -beta for right-handed ones. Directions of one ``<obs>`` share
one orientation unknown omega (radians). Slope distances and zenith angles observed
with instrument / target heights are reduced to the marks the way gama-local does it
(with the approximate coordinates: l_marks = l + f_marks(x0) - f_instrument(x0)).

Datum: fixed coordinates are no unknowns; adjusted ones are; in a network with a
datum defect (a free network) the points whose ``adj`` is in capitals (XY, Z) carry
the minimum-norm datum: constraint rows E'(x_S - x_S0) = 0, E the null space of the
design restricted to those coordinates (translations, rotation, scale: whatever
the observations leave free, determined numerically as Gama does), rows of kind
``constraint`` with residual 0. Without a defect, capitals mean adjusted.
"""
from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from snoop.data.network import (ANGULAR, CC, GON, LINEAR, GamaNetwork, Kind, NetworkCase, table_components,
                                 unit_keys)
from snoop.errors import DatumDefect, InputError
from snoop.models.network_approximations import approximate_coordinates
from snoop.models.network_geometry import Geometry, wrap_angle
from snoop.problem import Action, FunctionalModel, Hypothesis, ObservationTable, ParameterTable

#: networks up to this many unknowns get a dense rank check that names what a defect leaves
#: undetermined; larger ones rely on the core's factorisation (DatumDefect naming the pivots)
DENSE_RANK_CHECK = 400
#: coordinate components needed by each kind (of the points it involves)
_NEEDS = {Kind.HEIGHT_DIFF: "z", Kind.DISTANCE: "xy", Kind.DIRECTION: "xy", Kind.ANGLE: "xy",
          Kind.AZIMUTH: "xy", Kind.S_DISTANCE: "xyz", Kind.Z_ANGLE: "xyz", Kind.VECTOR: "xyz"}


class NetworkModel(FunctionalModel):
    """The functional model of a gama-local network (see the module docstring).

    Attributes besides the FunctionalModel contract:

    * ``network``: the GamaNetwork read; ``geometry``: axes and angle sense;
    * ``sigma0_apriori``: Gama's sigma-apr (pass it to ``adjust``);
    * ``covariance_blocks``: [(row indices, covariance k x k in m^2 / rad^2)] of the
      clusters with a ``<cov-mat>`` (``ObservationTable.sigma`` holds sqrt(diag));
    * per-row metadata (arrays of length n): ``obs_from``, ``obs_to``, ``obs_left``,
      ``obs_right``, ``obs_line`` (input line), ``obs_element`` (input element name),
      ``obs_cluster`` (cluster index), ``obs_record`` (index into
      ``network.observations``, -1 for constraint rows), ``raw_observed`` (before the
      instrument-height reduction); ``row_metadata()`` returns them as a dict;
    * ``point_parameters``: point id -> parameter indices of its adjusted coordinates
      (one block per point); ``parameters.point_blocks`` lists those of the points
      that share no observation with another adjusted point (the core's solver
      eliminates only uncoupled point blocks);
    * ``orientation_parameter``: cluster index -> parameter index of its orientation;
    * ``constraint_rows``: indices of the datum rows; ``defect``: the datum defect
      (number of constraint rows); ``defect_names``: what the defect is;
    * ``approximate``: point id -> approximate (x, y, z), the linearisation start;
    * ``removed``: [(record index, reason)] of observations Gama would set passive;
      ``warnings``: adjusted coordinates that no observation uses (no unknowns).
    """

    def __init__(self, network: GamaNetwork | NetworkCase):
        if isinstance(network, NetworkCase):
            self.case, network = network, network.network
        else:
            self.case = NetworkCase(Path(network.path).stem, network, Path(network.path))
        self.network = network
        self.removed_components = self.case.removed
        self.geometry = Geometry(network.axes_xy, network.angles)
        self.sigma0_apriori = network.parameters.sigma_apr
        self.removed: list = []
        self.warnings: list = []
        pts = network.points
        self.point_ids = list(pts)
        self.point_index = {p: i for i, p in enumerate(self.point_ids)}
        usable = self._usable_records()
        self._needed = set()     # (point, component) that some observation uses
        for k in usable:
            o = network.observations[k]
            comps = _NEEDS.get(o.kind, "".join(o.components))
            for pid in (o.from_id, o.to_id, o.left_id, o.right_id):
                if pid is not None:
                    self._needed.update((pid, c) for c in comps)
        required = {(pid, c) for pid in network.points for c in "xz"
                    if self._coordinate_state(pid, c) == "adj" and (pid, c) in self._needed}
        self.approximate = approximate_coordinates(network.points, [network.observations[k] for k in usable],
                                                   self.geometry, required)
        self._build_parameters(usable)
        if not len(self.parameters.initial):
            raise InputError(network.path, None, "nothing to adjust: no observation uses an adjusted coordinate "
                                                 "(adj) and there is no direction set")
        self._build_rows(usable)
        self.linear = all(Kind(k) in LINEAR for k in self.observations.kind)
        # terminal tables of snoop adjust: lengths in mm, angles in mrad (the listings: mm and cc)
        self.display_scale = (1000.0, "mm")
        self.display_scales = {k: (1000.0, "mrad") for k in (Kind.DIRECTION, Kind.ANGLE, Kind.Z_ANGLE, Kind.AZIMUTH)}
        self.max_iterations = 25
        tol = np.full(len(self.parameters), 1e-7)
        tol[self._orientation_params] = 1e-9
        self.convergence_tolerance = tol
        self._check_active()
        self._datum()
        self._check_rank()

    # -- which observations take part ------------------------------------------------
    def _coordinate_state(self, pid, comp):
        """'adj', 'fix' or None (unusable) for one coordinate of a point."""
        p = self.network.points[pid]
        if comp in "xy":
            if p.fixed_xy:
                return "fix" if p.x is not None else None
            return "adj" if p.adjusted_xy else None
        if p.fixed_z:
            return "fix" if p.z is not None else None
        return "adj" if p.adjusted_z else None

    def _usable_records(self):
        net = self.network
        usable = []
        for k, o in enumerate(net.observations):
            comps = _NEEDS.get(o.kind, "".join(o.components))
            pids = [p for p in (o.from_id, o.to_id, o.left_id, o.right_id) if p is not None]
            bad = [(p, c) for p in dict.fromkeys(pids) for c in comps if self._coordinate_state(p, c) is None]
            if bad:
                p, c = bad[0]
                self.removed.append((k, f"point {p}: coordinate {c} neither fixed (with a value) nor adjusted"))
                continue
            if o.kind == Kind.COORDINATE and all(self._coordinate_state(o.from_id, c) == "fix"
                                                 for c in o.components):
                self.removed.append((k, f"point {o.from_id}: observed coordinates of a fixed point"))
                continue
            usable.append(k)
        # direction sets with fewer than two directions (to distinct targets) are passive
        by_cluster = defaultdict(list)
        for k in usable:
            if net.observations[k].kind == Kind.DIRECTION:
                by_cluster[net.observations[k].cluster].append(k)
        drop = set()
        for cl, ks in by_cluster.items():
            if len({net.observations[k].to_id for k in ks}) < 2:
                drop.update(ks)
                for k in ks:
                    self.removed.append((k, f"direction set {net.clusters[cl].label}: a single direction"))
        return [k for k in usable if k not in drop]

    # -- unknowns ----------------------------------------------------------------------
    def _build_parameters(self, usable):
        net = self.network
        block, name, initial = [], [], []
        self.point_parameters = {}
        self.coordinate_parameter = np.full((len(self.point_ids), 3), -1, np.int64)
        needed = self._needed
        for i, pid in enumerate(self.point_ids):
            idx = []
            ax = self.approximate.get(pid)
            for c, comp in enumerate("xyz"):
                if self._coordinate_state(pid, comp) != "adj":
                    continue
                if (pid, comp) not in needed:
                    self.warnings.append(f"point {pid}: coordinate {comp} is adjusted but not observed: left out")
                    continue
                if ax is None or not np.isfinite(ax[c]):
                    continue
                self.coordinate_parameter[i, c] = len(initial)
                idx.append(len(initial))
                block.append(f"point {pid}")
                name.append(comp)
                initial.append(ax[c])
            if idx:
                self.point_parameters[pid] = np.array(idx)
        self.orientation_parameter = {}
        dirs = defaultdict(list)
        for k in usable:
            o = net.observations[k]
            if o.kind == Kind.DIRECTION:
                dirs[o.cluster].append(k)
        for cl, ks in dirs.items():
            self.orientation_parameter[cl] = len(initial)
            block.append(f"station {net.clusters[cl].label}")
            name.append("orientation")
            initial.append(self._approximate_orientation(ks))
        self._orientation_params = np.array(list(self.orientation_parameter.values()), np.int64)
        self.base = np.array([self.approximate.get(pid, (np.nan,) * 3) for pid in self.point_ids], float)
        self.parameters = ParameterTable(
            block=np.array(block, dtype=object), name=np.array(name, dtype=object),
            initial=np.array(initial, float), point_blocks=[])

    def _approximate_orientation(self, ks):
        net = self.network
        diffs = []
        for k in ks:
            o = net.observations[k]
            a = self._bearing0(o.from_id, o.to_id)
            diffs.append(a - o.value[0])
        return float(np.angle(np.mean(np.exp(1j * np.array(diffs)))))

    def _bearing0(self, a, b):
        pa, pb = self.approximate[a], self.approximate[b]
        return float(self.geometry.bearing(pb[0] - pa[0], pb[1] - pa[1])[0])

    # -- observation rows ----------------------------------------------------------------
    def _build_rows(self, usable):
        net = self.network
        cols = defaultdict(list)
        cov_rows = defaultdict(list)
        keys = self.case.keys if self.case.network is net else unit_keys(net)
        removed = self.removed_components
        unit = 0
        for k in usable:
            o = net.observations[k]
            raw = o.value.copy()
            val = self._reduce(o) if o.kind in (Kind.S_DISTANCE, Kind.Z_ANGLE, Kind.VECTOR) else raw
            kind, group, point = keys[k]
            out = removed.get(k, "")
            for c, comp in enumerate(table_components(o)):
                r = len(cols["kind"])
                cols["kind"].append(o.kind)
                cols["group"].append(group)
                cols["point"].append(point)
                cols["component"].append(comp)
                cols["active"].append(comp not in out)
                cols["observed"].append(val[c])
                cols["raw"].append(raw[c])
                cols["sigma"].append(o.sigma[c])
                cols["unit"].append(unit)
                cols["from"].append(o.from_id)
                cols["to"].append(o.to_id)
                cols["left"].append(o.left_id)
                cols["right"].append(o.right_id)
                cols["line"].append(o.line if o.line is not None else -1)
                cols["element"].append(o.element)
                cols["cluster"].append(o.cluster)
                cols["record"].append(k)
                cols["ci"].append(c)
                if net.clusters[o.cluster].covariance is not None:
                    cov_rows[o.cluster].append((r, self._cluster_position(o, k) + c))
            unit += 1          # one test unit per record: a vector, an observed point, a scalar
        self._cols = cols
        self._finish_rows()
        self.covariance_blocks = []
        for cl, pairs in cov_rows.items():
            rows = np.array([p[0] for p in pairs], np.int64)
            pos = np.array([p[1] for p in pairs], np.int64)
            cov = net.clusters[cl].covariance[np.ix_(pos, pos)]
            self.covariance_blocks.append((rows, cov))

    def _cluster_position(self, o, k):
        cl = self.network.clusters[o.cluster]
        pos = 0
        for i in cl.observations:
            if i == k:
                return pos
            pos += self.network.observations[i].size
        raise AssertionError

    def _finish_rows(self):
        c = self._cols
        obj = lambda key: np.array(c[key], dtype=object)  # noqa: E731
        self.observations = ObservationTable(
            kind=obj("kind"), group=obj("group"), point=obj("point"), component=obj("component"),
            observed=np.array(c["observed"], float), sigma=np.array(c["sigma"], float),
            active=np.array(c["active"], bool), test_unit=np.array(c["unit"], np.int64))
        self.raw_observed = np.array(c["raw"], float)
        self.obs_from, self.obs_to = obj("from"), obj("to")
        self.obs_left, self.obs_right = obj("left"), obj("right")
        self.obs_line = np.array(c["line"], np.int64)
        self.obs_element = obj("element")
        self.obs_cluster = np.array(c["cluster"], np.int64)
        self.obs_record = np.array(c["record"], np.int64)
        self._prepare_evaluation()

    def row_metadata(self) -> dict:
        """Per-row metadata for writers: from, to, left, right, line, element, cluster, record."""
        return {"from": self.obs_from, "to": self.obs_to, "left": self.obs_left, "right": self.obs_right,
                "line": self.obs_line, "element": self.obs_element, "cluster": self.obs_cluster,
                "record": self.obs_record}

    def _reduce(self, o):
        """Reduce a slope distance / zenith angle observed with instrument and target
        heights to the marks, with the approximate coordinates (as gama-local does);
        a vector's dz by the antenna heights (z is the local vertical)."""
        hi = o.from_dh or 0.0
        ht = o.to_dh or 0.0
        if hi == 0.0 and ht == 0.0:
            return o.value.copy()
        if o.kind == Kind.VECTOR:         # antenna heights along the local vertical z
            return o.value + np.array([0.0, 0.0, hi - ht])
        a, b = self.approximate[o.from_id], self.approximate[o.to_id]
        d = math.hypot(b[0] - a[0], b[1] - a[1])
        h = b[2] - a[2]
        if o.kind == Kind.S_DISTANCE:
            return o.value + (math.hypot(d, h) - math.hypot(d, h + ht - hi))
        return o.value + (math.atan2(d, h) - math.atan2(d, h + ht - hi))

    # -- evaluation ----------------------------------------------------------------------
    def _prepare_evaluation(self):
        c = self._cols
        pi = self.point_index
        n = len(c["kind"])
        self._kind = np.array(c["kind"], dtype=object)
        self._i_from = np.array([pi[f] if f is not None else -1 for f in c["from"]], np.int64)
        self._i_to = np.array([pi[t] if t is not None else -1 for t in c["to"]], np.int64)
        self._i_left = np.array([pi[t] if t is not None else -1 for t in c["left"]], np.int64)
        self._i_right = np.array([pi[t] if t is not None else -1 for t in c["right"]], np.int64)
        self._ci = np.array(c["ci"], np.int64)
        self._ori = np.array([self.orientation_parameter.get(cl, -1) if k == Kind.DIRECTION.value else -1
                              for k, cl in zip(c["kind"], c["cluster"])], np.int64)
        self._constraint = None       # (rows, columns, E') set by _datum
        self.angular = np.isin(self._kind, [k.value for k in ANGULAR])   # rows whose values are angles (rad)
        self.n_real = n

    def coordinates(self, x) -> np.ndarray:
        """Point coordinates (npoints x 3, metres) for parameters x; fixed from input."""
        xyz = self.base.copy()
        m = self.coordinate_parameter >= 0
        xyz[m] = x[self.coordinate_parameter[m]]
        return xyz

    def evaluate(self, x):
        x = np.asarray(x, float)
        return self._evaluate(x, self.coordinates(x))

    def _evaluate(self, x, xyz):
        """f and the Jacobian for parameters x with the point coordinates ``xyz``."""
        n = len(self.observations)
        f = np.zeros(n)
        rows, pts, comps, vals = [], [], [], []   # derivatives wrt point coordinates
        extra_r, extra_c, extra_v = [], [], []    # wrt other parameters (orientations, constraints)
        kind = self._kind
        ifr, ito = self._i_from, self._i_to

        def add(r, p, comp, v):
            rows.append(r)
            pts.append(p)
            comps.append(np.full(len(r), comp))
            vals.append(v)

        # height differences
        r = np.flatnonzero(kind == Kind.HEIGHT_DIFF.value)
        if len(r):
            f[r] = xyz[ito[r], 2] - xyz[ifr[r], 2]
            add(r, ito[r], 2, np.ones(len(r)))
            add(r, ifr[r], 2, -np.ones(len(r)))
        # horizontal and slope distances, zenith angles
        for kd in (Kind.DISTANCE, Kind.S_DISTANCE, Kind.Z_ANGLE):
            r = np.flatnonzero(kind == kd.value)
            if not len(r):
                continue
            d = xyz[ito[r]] - xyz[ifr[r]]
            dh = np.hypot(d[:, 0], d[:, 1])
            if kd == Kind.DISTANCE:
                f[r] = dh
                g = [d[:, 0] / dh, d[:, 1] / dh]
            elif kd == Kind.S_DISTANCE:
                s = np.sqrt(dh ** 2 + d[:, 2] ** 2)
                f[r] = s
                g = [d[:, 0] / s, d[:, 1] / s, d[:, 2] / s]
            else:
                s2 = dh ** 2 + d[:, 2] ** 2
                f[r] = np.arctan2(dh, d[:, 2])
                gd = d[:, 2] / s2             # d zen / d dh
                g = [gd * d[:, 0] / dh, gd * d[:, 1] / dh, -dh / s2]
            for comp, gc in enumerate(g):
                add(r, ito[r], comp, gc)
                add(r, ifr[r], comp, -gc)
        # directions and azimuths
        for kd in (Kind.DIRECTION, Kind.AZIMUTH):
            r = np.flatnonzero(kind == kd.value)
            if not len(r):
                continue
            d = xyz[ito[r]] - xyz[ifr[r]]
            a, gx, gy = self.geometry.bearing(d[:, 0], d[:, 1])
            if kd == Kind.DIRECTION:
                a = a - x[self._ori[r]]
                extra_r.append(r)
                extra_c.append(self._ori[r])
                extra_v.append(-np.ones(len(r)))
            f[r] = a
            add(r, ito[r], 0, gx)
            add(r, ito[r], 1, gy)
            add(r, ifr[r], 0, -gx)
            add(r, ifr[r], 1, -gy)
        # angles: a(from, right) - a(from, left)
        r = np.flatnonzero(kind == Kind.ANGLE.value)
        if len(r):
            il, ir = self._i_left[r], self._i_right[r]
            dl = xyz[il] - xyz[ifr[r]]
            dr = xyz[ir] - xyz[ifr[r]]
            al, glx, gly = self.geometry.bearing(dl[:, 0], dl[:, 1])
            ar, grx, gry = self.geometry.bearing(dr[:, 0], dr[:, 1])
            f[r] = ar - al
            add(r, ir, 0, grx)
            add(r, ir, 1, gry)
            add(r, il, 0, -glx)
            add(r, il, 1, -gly)
            add(r, ifr[r], 0, glx - grx)
            add(r, ifr[r], 1, gly - gry)
        # vectors and observed coordinates
        r = np.flatnonzero(kind == Kind.VECTOR.value)
        if len(r):
            ci = self._ci[r]
            f[r] = xyz[ito[r], ci] - xyz[ifr[r], ci]
            for comp in range(3):
                m = ci == comp
                add(r[m], ito[r[m]], comp, np.ones(m.sum()))
                add(r[m], ifr[r[m]], comp, -np.ones(m.sum()))
        r = np.flatnonzero(kind == Kind.COORDINATE.value)
        if len(r):
            comp_of = {"x": 0, "y": 1, "z": 2}
            ci = np.array([comp_of[c] for c in self.observations.component[r]], np.int64)
            f[r] = xyz[ifr[r], ci]
            for comp in range(3):
                m = ci == comp
                add(r[m], ifr[r[m]], comp, np.ones(m.sum()))
        # datum constraints
        if self._constraint is not None:
            crow, ccol, e = self._constraint
            f[crow] = e @ x[ccol]
            extra_r.append(np.repeat(crow, len(ccol)))
            extra_c.append(np.tile(ccol, len(crow)))
            extra_v.append(e.ravel())
        # angular rows: computed value next to the observed one
        ang = self.angular
        f[ang] = self.observations.observed[ang] + wrap_angle(f[ang] - self.observations.observed[ang])
        rr = np.concatenate(rows) if rows else np.zeros(0, np.int64)
        pp = np.concatenate(pts) if pts else np.zeros(0, np.int64)
        cc = np.concatenate(comps) if comps else np.zeros(0, np.int64)
        vv = np.concatenate(vals) if vals else np.zeros(0)
        col = self.coordinate_parameter[pp, cc] if len(pp) else np.zeros(0, np.int64)
        keep = col >= 0
        rr = np.concatenate([rr[keep]] + extra_r)
        col = np.concatenate([col[keep]] + extra_c)
        vv = np.concatenate([vv[keep]] + extra_v)
        jac = sp.csr_matrix((vv, (rr, col)), shape=(n, len(self.parameters)))
        return f, jac

    # -- datum -----------------------------------------------------------------------------
    def _datum(self):
        """Datum defect from the observations (numerically, over the candidate motions
        translation x, y, z, rotation about z, horizontal and 3-D scale) and, for a
        free network, the minimum-norm constraint rows over the constrained points."""
        self.defect, self.defect_names = 0, []
        self.constraint_rows = np.zeros(0, np.int64)
        x0 = self.parameters.initial
        _, jac = self.evaluate(x0)
        jw_all = (sp.diags(1.0 / self.observations.sigma) @ jac).tocsc()
        jw = (sp.diags(np.where(self.observations.active, 1.0 / self.observations.sigma, 0.0)) @ jac).tocsc()
        u = len(x0)
        ori = self._orientation_params
        coord = np.setdiff1d(np.arange(u), ori)
        if not len(coord):
            return
        motions = self._motions(x0)
        if motions is None:
            return
        e, names = motions
        active = self.observations.active
        if not active.all():
            # an elimination must not open a defect that the full network does not have
            _, null_all = _nullspace(jw_all, e, ori, coord)
            e, null = _nullspace(jw, e, ori, coord)
            if null.shape[1] > null_all.shape[1]:
                opened = [nm for nm, w in zip(names, np.abs(null).sum(axis=1) - np.abs(null_all).sum(axis=1)
                                              if null_all.shape[1] else np.abs(null).sum(axis=1)) if w > 1e-6]
                raise DatumDefect(f"without the eliminated observations the network has a datum defect "
                                  f"{null.shape[1]} instead of {null_all.shape[1]} ({', '.join(opened)} not "
                                  f"determined)", opened)
        else:
            e, null = _nullspace(jw, e, ori, coord)
        d = null.shape[1]
        if d == 0:
            return
        ndiag = np.asarray(jw[:, coord].multiply(jw[:, coord]).sum(axis=0)).ravel()
        basis = e[coord] @ null                   # coordinate part of the null space
        weights = np.abs(null).sum(axis=1)
        self.defect_names = [nm for nm, w in zip(names, weights) if w > 1e-6]
        sel = self._constrained_parameters()
        what = f"datum defect {d} ({', '.join(self.defect_names)})"
        if not len(sel):
            raise DatumDefect(
                f"free network: {what} and no constrained points; mark the datum points with capitals "
                f"(adj=\"XY\" / \"Z\") or fix points", [self.parameters.label(j) for j in coord])
        pos = {j: k for k, j in enumerate(coord)}
        es = basis[[pos[j] for j in sel]]         # |S| x d
        q, rr = np.linalg.qr(es)
        if len(sel) < d or np.min(np.abs(np.diag(rr))) < 1e-8 * np.max(np.abs(np.diag(rr))):
            names_s = sorted({self.parameters.block[j] for j in sel})
            raise DatumDefect(f"{what}: the constrained points ({', '.join(names_s)}) do not fix it",
                              [self.parameters.label(j) for j in sel])
        self.defect = d
        # constraint rows Q'(x_S - x_S0) = 0; sigma so that the weight is of the order of
        # the coordinate normals (any positive weight gives the same solution)
        self._add_constraint_rows(q, sel, x0, 1.0 / math.sqrt(float(np.median(ndiag))))

    def _motions(self, x0):
        """The candidate motions of the coordinate unknowns that are independent of
        each other (u x k, normalised, about the centre of the points) and their names;
        None when there are none."""
        u = len(x0)
        cand, names = [], []
        xyz = self.coordinates(x0)
        has = self.coordinate_parameter >= 0
        centre = np.array([np.mean(xyz[has[:, c], c]) if has[:, c].any() else 0.0 for c in range(3)])
        rel = xyz - centre
        for label, motion in (("translation x", lambda p: (1, 0, 0)), ("translation y", lambda p: (0, 1, 0)),
                              ("translation z", lambda p: (0, 0, 1)),
                              ("rotation", lambda p: (-p[1], p[0], 0)),
                              ("scale", lambda p: (p[0], p[1], 0)), ("scale 3-D", lambda p: tuple(p))):
            e = np.zeros(u)
            for i in range(len(self.point_ids)):
                mv = motion(rel[i])
                for c in range(3):
                    j = self.coordinate_parameter[i, c]
                    if j >= 0:
                        e[j] = mv[c]
            if np.linalg.norm(e) > 0:
                cand.append(e / np.linalg.norm(e))
                names.append(label)
        if not cand:
            return None
        e = np.array(cand).T                      # u x k (k may exceed u: few unknowns)
        # drop candidates that repeat earlier ones (Gram-Schmidt in order; at most u kept)
        basis_q, indep = np.zeros((u, 0)), []
        for k in range(e.shape[1]):
            r = e[:, k] - basis_q @ (basis_q.T @ e[:, k])
            r = r - basis_q @ (basis_q.T @ r)     # re-orthogonalise
            indep.append(np.linalg.norm(r) > 1e-9)
            if indep[-1]:
                basis_q = np.column_stack([basis_q, r / np.linalg.norm(r)])
        indep = np.array(indep)
        return e[:, indep], [nm for nm, k in zip(names, indep) if k]

    def _constrained_parameters(self) -> np.ndarray:
        """The unknowns of the constrained coordinates (adj in capitals), which carry
        a free network's datum."""
        sel = []
        for i, pid in enumerate(self.point_ids):
            p = self.network.points[pid]
            for c in range(3):
                j = self.coordinate_parameter[i, c]
                if j >= 0 and ((c < 2 and p.constrained_xy) or (c == 2 and p.constrained_z)):
                    sel.append(j)
        return np.array(sel, np.int64)

    def _add_constraint_rows(self, q, sel, x0, sigma) -> None:
        """The datum rows Q'(x_S - x_S0) = 0 over the unknowns ``sel``, each with
        ``sigma``, after the real rows."""
        c = self._cols
        n0 = len(c["kind"])
        d = q.shape[1]
        for k in range(d):
            c["kind"].append(Kind.CONSTRAINT)
            c["active"].append(True)
            c["group"].append("datum")
            c["point"].append("-")
            c["component"].append(f"c{k + 1}")
            c["observed"].append(float(q[:, k] @ x0[sel]))
            c["raw"].append(float(q[:, k] @ x0[sel]))
            c["sigma"].append(sigma)
            c["unit"].append(max(c["unit"], default=-1) + 1)
            for key in ("from", "to", "left", "right"):
                c[key].append(None)
            c["line"].append(-1)
            c["element"].append("constraint")
            c["cluster"].append(-1)
            c["record"].append(-1)
            c["ci"].append(0)
        self._finish_rows()
        self.constraint_rows = np.arange(n0, n0 + d)
        self._constraint = (self.constraint_rows, sel, q.T.copy())
        self.n_real = n0

    def _check_active(self):
        """Every unknown needs an active observation: a direction set whose directions
        were all eliminated leaves its orientation undetermined, a point whose
        observations were all eliminated its coordinates (DatumDefect, which the
        screening loop reports as a refused elimination)."""
        act = self.observations.active
        if act.all():
            return
        _, jac = self.evaluate(self.parameters.initial)
        counts = np.asarray((sp.csr_matrix(jac)[np.flatnonzero(act)] != 0).sum(axis=0)).ravel()
        dead = np.flatnonzero(counts == 0)
        if not len(dead):
            return
        names = [self.parameters.label(j) for j in dead]
        ori = set(self._orientation_params.tolist())
        sets = [self.parameters.block[j].removeprefix("station ") for j in dead if j in ori]
        if sets:
            raise DatumDefect(f"direction set at {', '.join(sets)}: no direction left to determine its orientation",
                              names)
        raise DatumDefect(f"{', '.join(names[:8])}: not determined without the eliminated observations", names)

    def _check_rank(self):
        """Name the unknowns of a datum defect that is left (a dense SVD for networks up to
        400 unknowns; beyond that the core's factorisation reports what is singular);
        then choose the point blocks that the core can eliminate."""
        x0 = self.parameters.initial
        _, jac = self.evaluate(x0)
        u = len(x0)
        if 0 < u <= DENSE_RANK_CHECK and jac.shape[0] * u <= 400 * DENSE_RANK_CHECK:
            wt = np.where(self.observations.active, 1.0 / self.observations.sigma, 0.0)
            jw = (sp.diags(wt) @ jac).toarray()
            norms = np.linalg.norm(jw, axis=0)
            dead = np.flatnonzero(norms == 0)
            if len(dead):
                names = [self.parameters.label(j) for j in dead]
                raise DatumDefect(f"{', '.join(names[:8])}: not determined (no observation acts on it)", names)
            _, s, vt = np.linalg.svd(jw / norms, full_matrices=False)
            null = vt[s < 1e-9 * s[0]]
            if len(null):
                w = np.abs(null).max(axis=0)
                inv = np.flatnonzero(w > 0.05 * w.max())
                names = [self.parameters.label(j) for j in inv]
                raise DatumDefect(f"{', '.join(names[:8])}{' ...' if len(names) > 8 else ''}: not determined "
                                  f"(datum defect of rank {len(null)})", names)
        # point blocks that share no observation (the core eliminates them first)
        coupled = set()
        jc = sp.csr_matrix(jac)
        point_of = np.full(u, -1, np.int64)
        for k, pid in enumerate(self.point_parameters):
            point_of[self.point_parameters[pid]] = k
        taken, blocks = set(), []
        neighbours = defaultdict(set)
        for r in range(jc.shape[0]):
            ps = {point_of[j] for j in jc.indices[jc.indptr[r]:jc.indptr[r + 1]] if point_of[j] >= 0}
            for a in ps:
                neighbours[a].update(ps - {a})
        for k, pid in enumerate(self.point_parameters):
            if k in coupled or k in taken:
                continue
            blocks.append(self.point_parameters[pid])
            taken.add(k)
            coupled.update(neighbours[k])
        self.parameters.point_blocks = blocks

    # -- screening -------------------------------------------------------------------------
    def hypotheses(self, x):
        """A station's set (an ``<obs>`` cluster with three or more observations in the
        adjustment): the instrument off its mark, a centring error (dx, dy) whose columns
        are the derivatives of the set's observations with respect to the stand-point's
        horizontal coordinates (central differences, 1 mm); a GNSS session (a
        ``<vectors>`` cluster with two or more vectors): a common bias (dx, dy, dz) of
        its vectors."""
        x = np.asarray(x, float)
        obs = self.observations
        n = len(obs)
        xyz = self.coordinates(x)
        live = obs.active & (self.obs_record >= 0)
        out = []
        for cl in self.network.clusters:
            rows = np.flatnonzero(live & (self.obs_cluster == cl.index))
            if cl.tag == "obs" and cl.from_id is not None and len(rows) >= 3:
                j = self.point_index[cl.from_id]
                cols = []
                for comp in (0, 1):
                    h = np.zeros_like(xyz)
                    h[j, comp] = 1e-3
                    fp = self._evaluate(x, xyz + h)[0][rows]
                    fm = self._evaluate(x, xyz - h)[0][rows]
                    d = fp - fm
                    ang = self.angular[rows]
                    d[ang] = wrap_angle(d[ang])
                    cols.append(d / 2e-3)
                c = (n, np.tile(rows, 2), np.repeat([0, 1], len(rows)), np.concatenate(cols))
                out.append(Hypothesis("station-setup", f"set at {cl.label}", rows, c, ("dx", "dy"), "m",
                                      (1000.0, "mm"), cl.from_id))
            elif cl.tag == "vectors":
                vec = rows[self._kind[rows] == Kind.VECTOR.value]
                if len(np.unique(self.obs_record[vec])) < 2:
                    continue
                c = (n, vec, self._ci[vec], np.ones(len(vec)))
                out.append(Hypothesis("session-bias", f"session {cl.label}", vec, c, ("dx", "dy", "dz"), "m",
                                      (1000.0, "mm"), cl.label))
        return out

    def elimination_action(self, kind, group, point, component) -> Action | None:
        """Observations are removed, observed coordinates go to weight 0 (a check value,
        as for control points), datum conditions are never eliminated."""
        return self.case.action(kind)

    def apply_edit(self, case, e, undo=False):
        """Weight edits in place (see FunctionalModel.apply_edit): an eliminated unit's
        rows stay in the model as weight-0 rows, so making or undoing an elimination only
        sets their ``active`` flags from the case's removed components."""
        if case.network is not self.case.network:
            return None
        rows = np.flatnonzero(np.isin(self.obs_record, case.records_of(e.kind, e.group, e.point)))
        if not len(rows):
            return None
        obs = self.observations
        for r in rows:
            obs.active[r] = obs.component[r] not in case.removed.get(int(self.obs_record[r]), "")
        self.case = case
        self.removed_components = case.removed
        return rows

    # -- Gama's terms ----------------------------------------------------------------------
    def gama_orientation(self, omega) -> float:
        """An orientation unknown (radians) as gama-local prints it (gon, 0..400)."""
        g = self.geometry
        consistent = (g.h > 0) == (np.linalg.det(g.m) > 0)
        s = 1.0 if consistent else -1.0
        return float((s * (omega + g.x_north()) / GON) % 400.0)

    def gama_units(self) -> np.ndarray:
        """Factor from internal units to Gama's printed v / stdev units per row (mm or cc;
        arc seconds are printed by Gama as cc too)."""
        return np.where(self.angular, 1.0 / CC, 1000.0)


def _nullspace(jw, e, ori, coord):
    """The motions (columns of ``e``, the orientations ``ori`` following) that leave
    every row of ``jw`` unchanged: (e with its orientation rows, k x d null vectors)."""
    ee = e.copy()
    if len(ori):                          # orientations follow the motion
        # each direction row has one orientation: jo'jo is diagonal
        jo = jw[:, ori]
        ee[ori] = -(jo.T @ (jw[:, coord] @ ee[coord])) / np.asarray(
            jo.multiply(jo).sum(axis=0)).ravel()[:, None]
    m = jw @ ee
    ndiag = np.asarray(jw[:, coord].multiply(jw[:, coord]).sum(axis=0)).ravel()
    scale = np.median(np.sqrt(ndiag))
    _, sv, vt = np.linalg.svd(m, full_matrices=False)
    return ee, vt[sv < 1e-7 * scale].T
