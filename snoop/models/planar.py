"""The planar independent-model block (PAT-M 4, seed 002).

One planar similarity per model, with 4 unknowns (a, b, c, d):
    X = a x - b y + c,   Y = b x + a y + d
(linear in the unknowns), two unknowns (X, Y) per tie or control point.
Observations, all in the ground system as PAT-M has them:

* the transformed model coordinates of every measured point; residuals
  vx = X_point - (a x - b y + c), vy = Y_point - (b x + a y + d), i.e. PAT-M's
  "adjusted = transformed + v" (kind ``model-point``, group = model id);
* the given coordinates of control points, v = adjusted - given (kind ``control``,
  group ``control``). Weight group 2 means weight 0: a check point, carried along, its
  v the discrepancy to the transformed model coordinates.

Single points (measured in one model only and not a control point) get no unknown:
they are transformed and listed only. A detached tie measurement (PAT-M renumbering,
``Measurement.original_point``) and every eliminated component stay in the model as
inactive observations of the original point, so their discrepancies are evaluated and
tested leave-one-out; a weight-0 control point keeps its unknowns (then determined by
its model measurements alone). A control point measured in no model is
left out with a warning. Model coordinates are reduced to each model's centroid and
ground coordinates to the block's centroid before the adjustment, for conditioning;
everything reported is in the input's coordinates.
"""
from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from snoop.data.planar import PlanarCase, PlanarKind
from snoop.errors import DatumDefect
from snoop.problem import (Action, FunctionalModel, Hypothesis, ObservationTable, ParameterTable, connected_parts,
                           natural_key)

MIN_DEFORMATION_POINTS = 6     # a model's deformation is tested from this many points in the adjustment

class PlanarBlockModel(FunctionalModel):
    linear = True
    observation_unit = "m"        # model and control coordinates

    def __init__(self, case: PlanarCase):
        self.case = case
        self.warnings: list[str] = []
        ms = case.measurements
        self.model_ids = case.model_ids
        model_index = {m: k for k, m in enumerate(self.model_ids)}
        models_of = defaultdict(list)
        for k, m in enumerate(ms):
            models_of[m.observes].append(k)
        control = {}
        for c in case.control:
            if c.point not in models_of:
                self.warnings.append(f"control point {c.point} is measured in no model: left out")
                continue
            control[c.point] = c
        self.control = control
        self.unknown_points = [p for p in models_of if len(models_of[p]) >= 2 or p in control]
        point_index = {p: k for k, p in enumerate(self.unknown_points)}
        self.point_index = point_index
        n_models = len(self.model_ids)
        # centroids
        xy = np.array([[m.x, m.y] for m in ms])
        midx = np.array([model_index[m.model] for m in ms])
        self.measurement_model = midx
        cnt = np.bincount(midx, minlength=n_models)
        self.model_centroid = np.column_stack([np.bincount(midx, xy[:, 0], n_models) / cnt,
                                               np.bincount(midx, xy[:, 1], n_models) / cnt])
        self.ground_offset = xy.mean(axis=0)
        red = xy - self.model_centroid[midx]          # reduced model coordinates
        self.reduced_xy = red
        u_models = 4 * n_models
        u = u_models + 2 * len(self.unknown_points)
        self.u_models = u_models

        s0 = case.sigma0
        # -- model observations, vectorised: two rows (x, y) per measurement with unknowns
        pidx = np.array([point_index.get(m.observes, -1) for m in ms], np.int64)
        has = pidx >= 0
        meas = np.flatnonzero(has)
        self.single_points = np.flatnonzero(~has).tolist()
        nm_obs = 2 * len(meas)
        j = u_models + 2 * pidx[meas]
        mo = 4 * midx[meas]
        xr, yr = red[meas, 0], red[meas, 1]
        one = np.ones(len(meas))
        # vx = X - (a x - b y + c);  vy = Y - (b x + a y + d)
        rx = np.repeat(2 * np.arange(len(meas)), 4)
        ry = rx + 1
        cx = np.column_stack([j, mo, mo + 1, mo + 2]).ravel()
        cy = np.column_stack([j + 1, mo, mo + 1, mo + 3]).ravel()
        vx = np.column_stack([one, -xr, yr, -one]).ravel()
        vy = np.column_stack([one, -yr, -xr, -one]).ravel()
        use = ["" if ms[k].original_point else ms[k].use for k in meas]
        act_m = np.empty(nm_obs, bool)
        act_m[0::2] = ["x" in u_ for u_ in use]
        act_m[1::2] = ["y" in u_ for u_ in use]
        sig_m = np.empty(nm_obs)
        sig_m[0::2] = [ms[k].sx or s0 for k in meas]
        sig_m[1::2] = [ms[k].sy or s0 for k in meas]
        self.observation_of_measurement = np.full((len(ms), 2), -1, np.int64)
        self.observation_of_measurement[meas, 0] = 2 * np.arange(len(meas))
        self.observation_of_measurement[meas, 1] = 2 * np.arange(len(meas)) + 1
        self._obs_model = np.repeat(midx[meas], 2)
        self._obs_point = np.repeat(pidx[meas], 2)
        # -- control observations
        x0, y0 = self.ground_offset
        ctrl = list(control.values())
        nc = len(ctrl)
        cj = u_models + 2 * np.array([point_index[c.point] for c in ctrl], np.int64)
        c_rows = nm_obs + np.arange(2 * nc)
        c_cols = np.empty(2 * nc, np.int64)
        c_cols[0::2], c_cols[1::2] = cj, cj + 1
        c_use = [c.use if c.group == 1 else "" for c in ctrl]
        act_c = np.empty(2 * nc, bool)
        act_c[0::2] = ["x" in u_ for u_ in c_use]
        act_c[1::2] = ["y" in u_ for u_ in c_use]
        sig_c = np.empty(2 * nc)
        sig_c[0::2] = [c.sx or s0 for c in ctrl]
        sig_c[1::2] = [c.sy or s0 for c in ctrl]
        l_c = np.empty(2 * nc)
        l_c[0::2] = [c.X for c in ctrl]
        l_c[1::2] = [c.Y for c in ctrl]
        self.observation_of_control = {c.point: (nm_obs + 2 * t, nm_obs + 2 * t + 1) for t, c in enumerate(ctrl)}
        n = nm_obs + 2 * nc
        rows = np.concatenate([rx, ry, c_rows])
        cols = np.concatenate([cx, cy, c_cols])
        vals = np.concatenate([vx, vy, np.ones(2 * nc)])
        self.jacobian = sp.csr_matrix((vals, (rows, cols)), shape=(n, u))
        self.constant = np.concatenate([np.zeros(nm_obs), np.tile([x0, y0], nc)])
        xy_comp = np.tile(np.array(["x", "y"], dtype=object), len(meas) + nc)
        self.observations = ObservationTable(
            kind=np.array([PlanarKind.MODEL_POINT] * nm_obs + [PlanarKind.CONTROL] * (2 * nc), dtype=object),
            group=np.array([ms[k].model for k in meas for _ in (0, 1)] + ["control"] * (2 * nc), dtype=object),
            point=np.array([ms[k].point for k in meas for _ in (0, 1)] + [c.point for c in ctrl for _ in (0, 1)],
                           dtype=object),
            component=xy_comp, observed=np.concatenate([np.zeros(nm_obs), l_c]),
            sigma=np.concatenate([sig_m, sig_c]), active=np.concatenate([act_m, act_c]),
            test_unit=np.repeat(np.arange(len(meas) + nc), 2))
        # The reduced ground coordinates of a point: X - X0; model shifts c, d are relative
        # to (model centroid - X0) through the reduced model coordinates.
        block = [f"model {m}" for m in self.model_ids for _ in range(4)] + \
                [f"point {p}" for p in self.unknown_points for _ in range(2)]
        name = ["a", "b", "c", "d"] * n_models + ["X", "Y"] * len(self.unknown_points)
        initial = np.zeros(u)
        initial[0:u_models:4] = 1.0
        self.parameters = ParameterTable(
            block=np.array(block, dtype=object), name=np.array(name, dtype=object), initial=initial,
            point_blocks=[np.array([u_models + 2 * k, u_models + 2 * k + 1]) for k in range(len(self.unknown_points))])
        self.models_of_point = {p: [ms[k].model for k in ks] for p, ks in models_of.items()}
        self._check_datum()

    # -- functional model ----------------------------------------------------------
    def evaluate(self, x):
        return self.jacobian @ x + self.constant, self.jacobian

    def apply_edit(self, case, e, undo=False):
        """Weight edits in place (see FunctionalModel.apply_edit): a control point's rows
        follow its weight group and ``use``; a measurement's rows follow its ``use``, a
        detached one is inactive and carries its new number."""
        obs = self.observations
        if len(case.measurements) != len(self.case.measurements) or \
                [c.point for c in case.control] != [c.point for c in self.case.control]:
            return None                        # not a weight edit: build the model again
        if e.kind == PlanarKind.CONTROL:
            if e.point not in self.observation_of_control:
                return None
            c = next(c for c in case.control if c.point == e.point)
            rows = np.array(self.observation_of_control[e.point], np.int64)
            use = c.use if c.group == 1 else ""
            obs.active[rows] = ["x" in use, "y" in use]
            self.control[e.point] = c
        elif e.kind == PlanarKind.MODEL_POINT:
            k = next((k for k, m in enumerate(case.measurements)
                      if m.model == str(e.group) and m.observes == e.point), None)
            if k is None or self.observation_of_measurement[k][0] < 0:
                return None
            m = case.measurements[k]
            rows = np.array(self.observation_of_measurement[k], np.int64)
            use = "" if m.original_point else m.use
            obs.active[rows] = ["x" in use, "y" in use]
            obs.point[rows] = m.point
        else:
            return None
        self.case = case
        return rows

    def check_edits(self):
        """The rules the build applies (a similarity per model, 2 control points of
        normal weight per part), after in-place edits."""
        self._check_datum()

    def snapshot(self):
        new = super().snapshot()
        new.control = dict(self.control)
        return new

    def hypotheses(self, x):
        """Every model with MIN_DEFORMATION_POINTS or more points in the adjustment (both
        coordinates),
        deformed beyond its similarity: an affinity e1 (dx = e1 x, dy = -e1 y) and a shear
        e2 (dx = e2 y, dy = e2 x) of its reduced model coordinates, mapped through the
        model's similarity at x. A model of fewer points has too little redundancy of its
        own to tell a deformation from one bad point (Schneider's models have 3 to 7)."""
        n = len(self.observations)
        rows_x = self.observation_of_measurement[:, 0]
        active = np.zeros(len(rows_x), bool)        # a measured point with both coordinates in
        has = rows_x >= 0
        act = self.observations.active
        active[has] = act[rows_x[has]] & act[rows_x[has] + 1]
        # the active measurements of every model, models in their order, measurements in theirs
        meas = np.flatnonzero(active)
        meas = meas[np.argsort(self.measurement_model[meas], kind="stable")]
        models, start, count = np.unique(self.measurement_model[meas], return_index=True, return_counts=True)
        keep = count >= MIN_DEFORMATION_POINTS
        if not keep.any():
            return []
        # the triplets of all models at once, each model's block contiguous: its rows
        # (x rows, y rows, x rows, y rows), columns (affinity, affinity, shear, shear), values
        group = np.repeat(np.arange(len(models)), count)
        offset = np.arange(len(meas)) - start[group]
        m, base = count[group], 4 * start[group]
        k = models[group]
        a, b = x[4 * k], x[4 * k + 1]
        xr, yr = self.reduced_xy[meas, 0], self.reduced_xy[meas, 1]
        rx = rows_x[meas]
        rows, cols, vals = (np.empty(4 * len(meas), np.int64), np.empty(4 * len(meas), np.int64),
                            np.empty(4 * len(meas)))
        # the computed values move with the model coordinates (seed 002's observation
        # equations): nabla is the deformation of the measured model coordinates
        for part, (r, c, v) in enumerate([(rx, 0, a * xr + b * yr), (rx + 1, 0, b * xr - a * yr),       # affinity
                                          (rx, 1, a * yr - b * xr), (rx + 1, 1, b * yr + a * xr)]):    # shear
            at = base + part * m + offset
            rows[at], cols[at], vals[at] = r, c, v
        out = []
        for g in np.flatnonzero(keep):
            lo, hi = 4 * start[g], 4 * (start[g] + count[g])
            mid = self.model_ids[models[g]]
            out.append(Hypothesis("model-deformation", f"model {mid}", rows[lo:lo + 2 * count[g]],
                                  (n, rows[lo:hi], cols[lo:hi], vals[lo:hi]), ("affinity", "shear"), "1",
                                  (1e6, "ppm"), mid))
        return out

    def corrected_case(self, case, hypothesis, estimate):
        """A deformed model: its measured coordinates corrected by the estimated affinity
        e1 and shear e2 about the model's centroid (dx = e1 x + e2 y, dy = -e1 y + e2 x
        taken off)."""
        if hypothesis.kind != "model-deformation":
            return None
        e1, e2 = float(estimate[0]), float(estimate[1])
        k = self.model_ids.index(hypothesis.subject)
        cx, cy = self.model_centroid[k]
        ms = [replace(m, x=m.x - (e1 * (m.x - cx) + e2 * (m.y - cy)), y=m.y - (-e1 * (m.y - cy) + e2 * (m.x - cx)))
              if m.model == hypothesis.subject else m for m in case.measurements]
        return case.copy(measurements=ms)

    def elimination_action(self, kind, group, point, component):
        """Seed 002: a control point goes to weight group 2 (weight 0), a tie point
        measurement (both coordinates) is detached into a single point, a single
        component is removed (kept in the listing with its discrepancy)."""
        if kind == PlanarKind.CONTROL:
            return Action.WEIGHT_0
        if kind == PlanarKind.MODEL_POINT:
            tie = len(self.models_of_point.get(point, ())) >= 2
            return Action.DETACH if tie and component in ("xy", "yx") else Action.REMOVE
        return None

    # -- datum ---------------------------------------------------------------------
    def _check_datum(self):
        """Name models and parts that cannot be determined, before any factorisation."""
        obs = self.observations
        per_model = Counter(obs.group[(obs.kind == PlanarKind.MODEL_POINT) & obs.active])
        weak = sorted((m for m in self.model_ids if per_model[m] < 4), key=natural_key)
        if weak:
            raise DatumDefect(
                f"model(s) {', '.join(weak)}: not determined (a similarity needs at least 2 tie or control "
                f"points, 4 coordinates; found {', '.join(str(per_model[m]) for m in weak)} coordinates)",
                [f"model {m}" for m in weak])
        labels = self.model_parts()
        part_of_model = dict(zip(self.model_ids, labels))
        control_of_part = defaultdict(list)
        for p, c in self.control.items():
            if c.group == 1 and c.use:
                control_of_part[part_of_model[self.models_of_point[p][0]]].append(p)
        for part in range(labels.max() + 1):
            models = sorted((m for m, lab in zip(self.model_ids, labels) if lab == part), key=natural_key)
            ctrl = sorted(control_of_part[part], key=natural_key)
            if len(ctrl) < 2:
                shown = ", ".join(models[:12]) + (" ..." if len(models) > 12 else "")
                raise DatumDefect(
                    f"part with model(s) {shown}: not determined (datum defect: a planar block needs at least "
                    f"2 control points of normal weight, the part has {len(ctrl)}"
                    + (f": {', '.join(ctrl)}" if ctrl else "") + ")",
                    [f"model {m}" for m in models])

    def model_parts(self) -> np.ndarray:
        """Connected part of each model (models linked through common unknown points),
        numbered in the natural order of the model ids (not the order of the rows)."""
        _, par_part, _ = connected_parts(self.jacobian, self.observations.active)
        labels = par_part[0:self.u_models:4]
        first: dict = {}
        for k in sorted(range(len(self.model_ids)), key=lambda k: natural_key(self.model_ids[k])):
            first.setdefault(labels[k], len(first))
        return np.array([first[lab] for lab in labels], np.int64)

    # -- results in the input's terms ---------------------------------------------
    def transformed(self, x) -> np.ndarray:
        """Transformed (ground) coordinates of every measurement, single points included."""
        mo = 4 * self.measurement_model
        a, b, c, d = x[mo], x[mo + 1], x[mo + 2], x[mo + 3]
        xr, yr = self.reduced_xy[:, 0], self.reduced_xy[:, 1]
        return np.column_stack([a * xr - b * yr + c + self.ground_offset[0],
                                b * xr + a * yr + d + self.ground_offset[1]])

    def point_coordinates(self, x) -> dict:
        """Adjusted ground coordinates of the unknown points."""
        out = {}
        for p, k in self.point_index.items():
            j = self.u_models + 2 * k
            out[p] = (x[j] + self.ground_offset[0], x[j + 1] + self.ground_offset[1])
        return out

    def transformation(self, x, model) -> dict:
        """Scale, rotation (gon) and shifts of a model's similarity in input units."""
        k = self.model_ids.index(model)
        a, b, c, d = x[4 * k:4 * k + 4]
        cx, cy = self.model_centroid[k]
        # X = a (x - cx) - b (y - cy) + c + X0  =>  shift at the model origin
        c0 = c + self.ground_offset[0] - a * cx + b * cy
        d0 = d + self.ground_offset[1] - b * cx - a * cy
        return {"scale": float(np.hypot(a, b)), "rotation_gon": float(np.arctan2(b, a) * 200 / np.pi),
                "a": float(a), "b": float(b), "c": float(c0), "d": float(d0)}
