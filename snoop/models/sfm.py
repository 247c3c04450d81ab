"""The structure-from-motion bundle block: a COLMAP sparse model adjusted as COLMAP's
own bundle adjustment does, with every redundancy number.

Observations: the image points of the 3-D points' tracks, kind ``image-point``, in
pixels (x right, y down; COLMAP's image convention), group = image name, point = the
point3D id, components x and y, one test unit each; v = computed - observed.

Functional model (:mod:`snoop.geometry.colmap_cameras`, COLMAP's ``ImgFromCam``):

    X_cam = R_i X + t_i,   (u, v) = (X_cam / Z_cam, Y_cam / Z_cam),   xy = K_c(u, v)

with R_i = exp([w_i]x) R0_i: the image's rotation from its file (R0_i, cam_from_world)
turned by the rotation vector w_i (rad, the unknown; 0 at the start), t_i the file's
translation (model units), X the 3-D point, and K_c the projection of camera c (focal
length(s), principal point and distortion in COLMAP's order, shared by its images).

Unknowns, in this order: per image w (3) and t (3); per camera the intrinsics it
refines (``refine_intrinsics``: the focal length(s) and distortion parameters;
``refine_principal_point``: cx, cy; COLMAP's defaults; minus ``held_params``, by default
FULL_OPENCV's k4-k6, see DEFAULT_HELD); per 3-D point X Y Z (a point block, eliminated
first by the solver).

Datum (gauge) of a block without control: 7 parameters are held, as COLMAP's bundle
adjustment holds them: the whole pose of the first gauge image and the translation
component of the second along which the baseline between the two (in the second
image's camera frame) is largest, which fixes the scale. The gauge images are
``case.gauge_images`` when given, else the image with the most observations (ties: the
smaller id) and the image that shares the most 3-D points with it (ties: the smaller
id). Redundancy numbers, residuals and tests do not depend on that choice (only the
precision of poses and points is expressed relative to the gauge).

Points with fewer than two active observations are not adjustable: they get no
unknowns and their observations are not rows of the model (listed in ``warnings``);
images with no row get no unknowns.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from snoop.data.sfm import SfMKind
from snoop.errors import AdjustmentError
from snoop.geometry import colmap_cameras as cams
from snoop.geometry.rotations import QUAT, angles_from_matrix, rotation_matrix
from snoop.problem import Action, FunctionalModel, ObservationTable, ParameterTable

CONVERGENCE_PX = 1e-2     # an update converges when no unknown moves an image point by more than this (px)
LISTED = 10               # points named in a warning
# intrinsics held unless a case says otherwise ([camera] held): FULL_OPENCV's rational
# denominator, which to first order repeats k1-k3 (with all twelve free: a datum defect)
DEFAULT_HELD = {"FULL_OPENCV": ("k4", "k5", "k6")}


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (k, 3, 3) of unit quaternions (k, 4) = (w, x, y, z) (Hamilton,
    COLMAP's order; the same as DGAP's ext-ori-quaternion, :mod:`snoop.geometry.rotations`)."""
    return rotation_matrix(QUAT, np.asarray(q, float).reshape(-1, 4))


def matrix_quaternion(r: np.ndarray) -> np.ndarray:
    """Unit quaternions (k, 4) = (w, x, y, z), w >= 0, of rotation matrices (k, 3, 3)."""
    out = np.array([angles_from_matrix(QUAT, m) for m in np.asarray(r, float).reshape(-1, 3, 3)]).reshape(-1, 4)
    out[out[:, 0] < 0] *= -1
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]x for vectors (k, 3): (k, 3, 3)."""
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], -1), np.stack([v[:, 2], z, -v[:, 0]], -1),
                     np.stack([-v[:, 1], v[:, 0], z], -1)], 1)


def rotation_and_left_jacobian(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """exp([w]x) and the left Jacobian J_l(w) of SO(3) for rotation vectors (k, 3):
    exp([w + d]x) = exp([J_l(w) d]x) exp([w]x) to first order in d."""
    w = np.asarray(w, float).reshape(-1, 3)
    theta = np.linalg.norm(w, axis=1)
    k = _skew(w)
    k2 = k @ k
    small = theta < 1e-5
    t = np.where(small, 1.0, theta)
    a = np.where(small, 1 - theta ** 2 / 6, np.sin(t) / t)                 # sin t / t
    b = np.where(small, 0.5 - theta ** 2 / 24, (1 - np.cos(t)) / t ** 2)   # (1 - cos t) / t^2
    c = np.where(small, 1 / 6 - theta ** 2 / 120, (t - np.sin(t)) / t ** 3)
    eye = np.eye(3)[None]
    rot = eye + a[:, None, None] * k + b[:, None, None] * k2
    jac = eye + b[:, None, None] * k + c[:, None, None] * k2
    return rot, jac


class SfMModel(FunctionalModel):
    """The bundle block of an :class:`snoop.data.sfm.SfMCase` (see the module docstring)."""

    linear = False
    factorised_iterations = 2     # then simplified Gauss-Newton: from COLMAP's solution the steps are small
    display_scale = (1.0, "px")
    observation_unit = "px"

    def __init__(self, case):
        self.case = case
        self.warnings: list[str] = list(case.warnings)
        self.max_iterations = 20
        self._setup_points()
        self._setup_images_and_cameras()
        self._build_parameters()
        self._build_observations()
        self.convergence_tolerance = self._tolerances()

    # -- set-up ---------------------------------------------------------------------
    def _setup_points(self):
        case = self.case
        active = ~case.removed
        # the 3-D points with at least two active observations get unknowns
        order = np.argsort(case.point_ids, kind="stable")
        pos = np.searchsorted(case.point_ids[order], case.obs_point3d)
        pos = np.minimum(pos, len(order) - 1)
        if len(order) == 0 or np.any(case.point_ids[order][pos] != case.obs_point3d):
            raise AdjustmentError("an observation names a 3-D point the model does not have")
        obs_point = order[pos]                              # index into case.point_ids
        counts = np.bincount(obs_point[active], minlength=len(case.point_ids))
        usable = counts >= 2
        self.unusable_points = case.point_ids[~usable]
        if len(self.unusable_points):
            ids = ", ".join(str(p) for p in self.unusable_points[:LISTED])
            more = f" and {len(self.unusable_points) - LISTED} more" if len(self.unusable_points) > LISTED else ""
            self.warnings.append(f"{len(self.unusable_points)} points3D with fewer than two observations are not "
                                 f"adjustable (no unknowns; their observations are not tested): {ids}{more}")
        self.rows_of = np.flatnonzero(usable[obs_point])    # case observations that are model rows
        self.point_rank = np.full(len(case.point_ids), -1, np.int64)
        self.point_rank[usable] = np.arange(int(usable.sum()))
        self.point_of_obs = self.point_rank[obs_point[self.rows_of]]
        self.point_ids = case.point_ids[usable]

    def _setup_images_and_cameras(self):
        case = self.case
        obs_image = case.obs_image[self.rows_of]
        self.image_ids = np.array(sorted({int(i) for i in obs_image.tolist()}), np.int64)
        self.image_of_obs = np.searchsorted(self.image_ids, obs_image)
        images = [case.images[int(i)] for i in self.image_ids]
        self.image_names = [im.name for im in images]
        self.image_id_of = {im.name: int(i) for i, im in case.images.items()}     # name -> COLMAP image id
        self.r0 = quaternion_matrix(np.array([im.qvec for im in images]).reshape(-1, 4))
        self.t0 = np.array([im.tvec for im in images], float).reshape(-1, 3)
        self.camera_ids = sorted({im.camera_id for im in images})
        cam_of_image = np.array([self.camera_ids.index(im.camera_id) for im in images], np.int64)
        self.camera_of_obs = cam_of_image[self.image_of_obs]
        for cid in self.camera_ids:
            if case.cameras[cid].model not in cams.SUPPORTED:
                raise AdjustmentError(f"camera {cid}: model {case.cameras[cid].model} is not supported "
                                      f"(supported: {', '.join(cams.SUPPORTED)})")

    def gauge(self) -> tuple[int, int, int]:
        """(first gauge image, second gauge image, held translation component of the
        second), as indices into ``image_ids`` (see the module docstring)."""
        n_img = len(self.image_ids)
        if n_img < 2:
            raise AdjustmentError("a structure-from-motion block needs at least two images with observations")
        if self.case.gauge_images:
            wanted = [int(i) for i in self.case.gauge_images]
            missing = [i for i in wanted if i not in set(self.image_ids.tolist())]
            if missing or len(wanted) != 2 or wanted[0] == wanted[1]:
                raise AdjustmentError(f"the gauge needs two distinct images with observations, got {wanted}")
            g1, g2 = (int(np.searchsorted(self.image_ids, i)) for i in wanted)
        else:
            counts = np.bincount(self.image_of_obs, minlength=n_img)
            g1 = int(np.argmax(counts))                              # first maximum: the smaller id
            in_g1 = np.zeros(len(self.point_ids), bool)
            in_g1[self.point_of_obs[self.image_of_obs == g1]] = True
            shared = np.bincount(self.image_of_obs[in_g1[self.point_of_obs]], minlength=n_img)
            shared[g1] = -1
            g2 = int(np.argmax(shared))
        centre = lambda k: -self.r0[k].T @ self.t0[k]                # noqa: E731
        baseline = self.r0[g2] @ (centre(g2) - centre(g1))
        if not np.any(baseline):
            raise AdjustmentError(f"gauge images {self.image_names[g1]} and {self.image_names[g2]} have the same "
                                  f"projection centre: they cannot fix the scale")
        return g1, g2, int(np.argmax(np.abs(baseline)))

    def _build_parameters(self):
        case = self.case
        n_img, n_pts = len(self.image_ids), len(self.point_ids)
        g1, g2, k2 = self.gauge()
        self.gauge_images = (int(self.image_ids[g1]), int(self.image_ids[g2]), "xyz"[k2])
        held = np.zeros((n_img, 6), bool)
        held[g1] = True
        held[g2, 3 + k2] = True
        blocks, names, initial = [], [], []
        self.pose_index = np.full((n_img, 6), -1, np.int64)
        j = 0
        for i in range(n_img):
            for k, name in enumerate(("wx", "wy", "wz", "tx", "ty", "tz")):
                if held[i, k]:
                    continue
                self.pose_index[i, k] = j
                blocks.append(f"image {self.image_names[i]}")
                names.append(name)
                initial.append(0.0 if k < 3 else self.t0[i, k - 3])
                j += 1
        self.camera_params = []           # initial params per camera (COLMAP order)
        self.camera_index = []            # unknown index per param (-1: held)
        for cid in self.camera_ids:
            cam = case.cameras[cid]
            params = np.asarray(cam.params, float)
            free = set()
            if case.refine_intrinsics:
                free |= set(cams.focal_indices(cam.model)) | set(cams.extra_indices(cam.model))
            if case.refine_principal_point:
                free |= set(cams.principal_point_indices(cam.model))
            held = DEFAULT_HELD.get(cam.model, ()) if case.held_params is None else case.held_params
            free -= {k for k, name in enumerate(cams.CAMERA_MODELS[cam.model].params) if name in held}
            index = np.full(len(params), -1, np.int64)
            info = cams.CAMERA_MODELS[cam.model]
            for k in sorted(free):
                index[k] = j
                blocks.append(f"camera {cid}")
                names.append(info.params[k])
                initial.append(params[k])
                j += 1
            self.camera_params.append(params)
            self.camera_index.append(index)
        first_point = j
        self.point_index = first_point + np.arange(3 * n_pts, dtype=np.int64).reshape(n_pts, 3)
        point_rows = np.searchsorted(case.point_ids, self.point_ids) if np.all(np.diff(case.point_ids) > 0) else \
            np.array([int(np.flatnonzero(case.point_ids == p)[0]) for p in self.point_ids], np.int64)
        xyz = case.xyz[point_rows]
        block = np.empty(3 * n_pts + j, dtype=object)
        block[:j] = blocks
        block[j:] = np.repeat(np.array([f"point3D {p}" for p in self.point_ids], dtype=object), 3)
        name = np.empty(len(block), dtype=object)
        name[:j] = names
        name[j:] = np.tile(np.array(["X", "Y", "Z"], dtype=object), n_pts)
        init = np.concatenate([np.asarray(initial, float), xyz.reshape(-1)])
        self.parameters = ParameterTable(block=block, name=name, initial=init,
                                         point_blocks=list(self.point_index))
        self._width = 6 + max((len(p) for p in self.camera_params), default=0) + 3

    def _build_observations(self):
        case = self.case
        rows = self.rows_of
        n = len(rows)
        xy = case.obs_xy[rows]
        names = np.array(self.image_names, dtype=object)
        self.observations = ObservationTable(
            kind=np.full(2 * n, SfMKind.IMAGE_POINT, dtype=object),
            group=np.repeat(names[self.image_of_obs], 2),
            point=np.repeat(np.array([str(p) for p in case.obs_point3d[rows]], dtype=object), 2),
            component=np.tile(np.array(["x", "y"], dtype=object), n),
            observed=xy.reshape(-1),
            sigma=np.full(2 * n, float(case.image_sigma_px)),
            active=np.repeat(~case.removed[rows], 2),
            test_unit=np.repeat(np.arange(n, dtype=np.int64), 2))
        self.row_of_observation = np.full(len(case.obs_image), -1, np.int64)   # case observation -> first row
        self.row_of_observation[rows] = 2 * np.arange(n)
        # the Jacobian's column pattern, the same at every x: pose, intrinsics, point
        cols = np.full((n, self._width), -1, np.int64)
        cols[:, :6] = self.pose_index[self.image_of_obs]
        for c, index in enumerate(self.camera_index):
            sel = self.camera_of_obs == c
            cols[sel, 6:6 + len(index)] = index
        cols[:, -3:] = self.point_index[self.point_of_obs]
        self._mask = np.repeat(cols >= 0, 2, axis=0)                          # (2n, W)
        self._indices = np.repeat(cols, 2, axis=0)[self._mask].astype(np.int32 if len(self.parameters) < 2 ** 31 else np.int64)
        self._indptr = np.concatenate([[0], np.cumsum(self._mask.sum(axis=1))]).astype(np.int64)

    def _tolerances(self) -> np.ndarray:
        """Per unknown: the step below which it changes no image point by more than
        CONVERGENCE_PX (from the RMS of its Jacobian column at the start)."""
        computed, jac = self.evaluate(self.parameters.initial)
        self._first = (self.parameters.initial.copy(), computed, jac)     # the adjustment's first evaluation
        sq = np.asarray(jac.multiply(jac).sum(axis=0)).ravel()
        count = np.maximum(np.diff(sp.csc_matrix(jac).indptr), 1)
        rms = np.sqrt(sq / count)
        return np.where(rms > 0, CONVERGENCE_PX / np.where(rms > 0, rms, 1.0), np.inf)

    # -- the functional model -------------------------------------------------------
    def poses(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R (I, 3, 3) cam_from_world, t (I, 3), J_l of the rotation vectors (I, 3, 3)) at x."""
        x = np.asarray(x, float)
        full = np.concatenate([np.zeros_like(self.t0), self.t0], axis=1)
        known = self.pose_index >= 0
        full[known] = x[self.pose_index[known]]
        rot, jl = rotation_and_left_jacobian(full[:, :3])
        return rot @ self.r0, full[:, 3:], jl

    def intrinsics(self, x) -> list:
        """The params of every camera at x (COLMAP order)."""
        out = []
        for params, index in zip(self.camera_params, self.camera_index):
            p = params.copy()
            p[index >= 0] = np.asarray(x, float)[index[index >= 0]]
            out.append(p)
        return out

    def points(self, x) -> np.ndarray:
        return np.asarray(x, float)[self.point_index]

    def evaluate(self, x):
        first = self.__dict__.pop("_first", None)       # made for the tolerances: used once, then let go
        if first is not None and np.array_equal(first[0], x):
            return first[1], first[2]
        rot, t, jl = self.poses(x)
        xyz = self.points(x)
        io, po = self.image_of_obs, self.point_of_obs
        r = rot[io]
        world = xyz[po]
        rx = np.einsum("nij,nj->ni", r, world)
        xc = rx + t[io]
        z = xc[:, 2]
        if np.any(~(z > 0)):
            bad = int(np.flatnonzero(~(z > 0))[0])
            raise AdjustmentError(f"{self.observations.label(2 * bad)}: the point is behind the camera "
                                  f"(depth {z[bad]:.6g})")
        uv = xc[:, :2] / z[:, None]
        n = len(io)
        computed = np.empty((n, 2))
        vals = np.zeros((n, 2, self._width))
        d_uv = np.empty((n, 2, 2))
        for c, (cid, params) in enumerate(zip(self.camera_ids, self.intrinsics(x))):
            sel = np.flatnonzero(self.camera_of_obs == c)
            if not len(sel):
                continue
            model = self.case.cameras[cid].model
            xy, j_uv, j_par = cams.projection_jacobians(model, params, uv[sel])
            computed[sel] = xy
            d_uv[sel] = j_uv
            vals[sel, :, 6:6 + len(params)] = j_par
        # d(u, v)/d X_cam, then the chain through X_cam = R X + t
        inv_z = 1.0 / z
        d_xc = np.zeros((n, 2, 3))
        d_xc[:, 0, 0] = inv_z
        d_xc[:, 1, 1] = inv_z
        d_xc[:, 0, 2] = -uv[:, 0] * inv_z
        d_xc[:, 1, 2] = -uv[:, 1] * inv_z
        d_xy_xc = d_uv @ d_xc                                          # (n, 2, 3)
        vals[:, :, 3:6] = d_xy_xc                                      # translation
        vals[:, :, 0:3] = -(d_xy_xc @ _skew(rx)) @ jl[io]              # rotation vector
        vals[:, :, -3:] = d_xy_xc @ r                                  # the point
        data = vals.reshape(2 * n, self._width)[self._mask]
        jac = sp.csr_matrix((data, self._indices, self._indptr), shape=(2 * n, len(self.parameters)))
        return computed.reshape(-1), jac

    # -- screening ------------------------------------------------------------------
    def elimination_action(self, kind, group, point, component):
        """An image point is removed from its image (still listed with its discrepancy)."""
        return Action.REMOVE if kind == SfMKind.IMAGE_POINT else None

    def apply_edit(self, case, e, undo=False):
        """An image point removed or put back in place while its 3-D point keeps two
        active observations; anything else changes the structure (None)."""
        if e.kind != SfMKind.IMAGE_POINT:
            return None
        k = case.observation_index(e.group, e.point)
        if len(k) != 1 or self.row_of_observation[k[0]] < 0:
            return None
        row = int(self.row_of_observation[k[0]])
        obs = self.observations
        p = self.point_of_obs[row // 2]
        members = np.flatnonzero(self.point_of_obs == p)
        active = ~case.removed[self.rows_of[members]]
        if active.sum() < 2:
            return None
        rows = np.array([row, row + 1], np.int64)
        obs.active[rows] = not case.removed[k[0]]
        self.case = case
        return rows

    # -- results in COLMAP's terms --------------------------------------------------
    def adjusted_poses(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(qvec (I, 4), tvec (I, 3)) of the images at x, cam_from_world as COLMAP stores them."""
        rot, t, _ = self.poses(x)
        return matrix_quaternion(rot), t

    def projection_centres(self, x) -> np.ndarray:
        """The images' projection centres C = -R' t (I, 3), model units."""
        rot, t, _ = self.poses(x)
        return -np.einsum("nji,nj->ni", rot, t)
