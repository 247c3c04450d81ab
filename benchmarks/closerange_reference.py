"""A small, self-contained reference bundle adjustment for close-range projects, to pin
down the conventions that reproduce DBAT's published results.

    .venv/bin/python benchmarks/closerange_reference.py [camcal|sxb|roma|variants ...]

It reads a project with snoop's readers (:mod:`snoop.io.photomodeler`,
:mod:`snoop.io.dbat`), models the images with :mod:`snoop.geometry.brown` (DBAT's
backward model 3) and adjusts by Gauss-Newton with a backtracking line search; the
object points are eliminated blockwise (Schur complement, scipy.sparse), so roma
(26 321 points) takes some seconds per iteration. Independent of snoop's bundle model.

The model (DBAT's conventions, see docs/closerange.md):

* image observation (col, row) in pixels -> x = col s, y = -row s (mm, y up), s the
  camera's square pixel size; sigma sx s, sy s;
* residual v = (-c u/w, -c v/w) - correct(x, y) (:func:`snoop.geometry.brown.residuals`)
  with (u, v, w) = R' (X - X0), R = Rx(omega) Ry(phi) Rz(kappa);
* control coordinates with a sigma are observations (v = X - X_given), sigma 0 fixed;
  check points are free and compared afterwards;
* sigma0 = sqrt(v' P v / (n - u)) with P = diag(1/sigma^2): DBAT's sigma0 (a priori 1).

:class:`Conventions` switches single conventions to their alternatives, for the
discovery table in docs/closerange.md.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from snoop.geometry.brown import PARAMETERS, BrownCamera, correct, residuals  # noqa: E402

DATA = ROOT.parent / "shared" / "cases" / "real"
REPORTS = {"camcal": DATA / "dbat-camcal" / "raw" / "camcal-dbatreport.txt",     # DBAT's published results
           "sxb": DATA / "dbat-sxb" / "raw" / "report.txt",
           "roma": DATA / "dbat-roma" / "raw" / "report.txt"}
CAM_NAMES = {"cc": "c", "px": "xp", "py": "yp", "as": "aspect", "sk": "skew", "K1": "K1", "K2": "K2", "K3": "K3",
             "P1": "P1", "P2": "P2"}


@dataclass(frozen=True)
class Conventions:
    """The conventions of the reference model; the defaults are DBAT's.

    ``distortion_centre``: "estimated" (the principal point being estimated, DBAT) or
    "initial" (the lens terms evaluated around the initial principal point, the shift
    of the principal point applied after them, as DGAP's APs do); ``pixel_size``:
    "height" (s = sensor height / rows, DBAT) or "width"; ``pixel_origin``: 0.0 (DBAT:
    x = col s) or 0.5 (x = (col + 0.5) s, pixel centres at half-integers)."""

    distortion_centre: str = "estimated"
    pixel_size: str = "height"
    pixel_origin: float = 0.0


DBAT = Conventions()


# -- rotations ----------------------------------------------------------------------------------
def rotation(angles):
    """R = Rx(omega) Ry(phi) Rz(kappa) and dR/d(omega, phi, kappa): (n,3,3), (n,3,3,3)."""
    a = np.atleast_2d(np.asarray(angles, float))
    o, p, k = a[:, 0], a[:, 1], a[:, 2]
    n = len(a)

    def elementary(t, axis, i, j):
        """The rotation by t about ``axis`` (i, j the other two, in the order that gives
        +sin at (j, i)) and its derivative."""
        c, s = np.cos(t), np.sin(t)
        m = np.zeros((n, 3, 3)); d = np.zeros((n, 3, 3))
        m[:, axis, axis] = 1; m[:, i, i] = c; m[:, i, j] = -s; m[:, j, i] = s; m[:, j, j] = c
        d[:, i, i] = -s; d[:, i, j] = -c; d[:, j, i] = c; d[:, j, j] = -s
        return m, d

    (mx, dx), (my, dy), (mz, dz) = elementary(o, 0, 1, 2), elementary(p, 1, 2, 0), elementary(k, 2, 0, 1)
    r = mx @ my @ mz
    dr = np.stack([dx @ my @ mz, mx @ dy @ mz, mx @ my @ dz], axis=1)
    return r, dr


def angles_from_rotation(r):
    """(omega, phi, kappa) of R = Rx Ry Rz."""
    return np.array([np.arctan2(-r[1, 2], r[2, 2]), np.arcsin(np.clip(r[0, 2], -1, 1)), np.arctan2(-r[0, 1], r[0, 0])])


# -- the adjustment --------------------------------------------------------------------------------
@dataclass
class Result:
    sigma0: float
    vtpv: float
    n: int
    u: int
    redundancy: int
    iterations: int
    converged: bool
    cameras: dict                 # id -> BrownCamera (mm, image system y up)
    camera_sigmas: dict           # id -> {DBAT name: sigma} (a posteriori)
    eo: dict                      # photo id -> (X0, Y0, Z0 m, omega, phi, kappa rad)
    eo_sigmas: dict
    points: dict                  # id -> xyz (m)
    control_residuals: dict       # id -> adjusted - given (m), control points
    check_residuals: dict         # id -> adjusted - given (m), check points
    image_rms_px: float
    history: list = field(default_factory=list)
    seconds: float = 0.0

    def dbat_camera(self, cid="1") -> dict:
        """DBAT's printed camera values (cc, px, py downwards, K1.., as, sk)."""
        from snoop.geometry.brown import dbat_values
        return dbat_values(self.cameras[cid])


class ReferenceBundle:
    """The reference adjustment of a :class:`snoop.io.closerange.CloseRangeProject`."""

    def __init__(self, project, conventions: Conventions = DBAT, verbose: bool = False):
        self.project = project
        self.conv = conventions
        self.verbose = verbose
        self._setup()

    # -- set-up ----------------------------------------------------------------------------
    def _setup(self):
        pr, conv = self.project, self.conv
        self.cam_ids = list(pr.cameras)
        self.cam_values = np.zeros((len(self.cam_ids), len(PARAMETERS)))
        self.cam_free = np.zeros((len(self.cam_ids), len(PARAMETERS)), bool)
        self.pixel = np.zeros(len(self.cam_ids))
        for j, cid in enumerate(self.cam_ids):
            c = pr.cameras[cid]
            cam = c.brown()
            if conv.pixel_size == "width":
                # square pixels from the format width: s_w = s (1 + aspect); the aspect then
                # starts at 0 and the principal point and lens terms are in those units
                s = c.pixel_size * (1 + c.aspect)
                cam = cam.with_values(aspect=0.0)
            else:
                s = c.pixel_size
            self.pixel[j] = s
            self.cam_values[j] = cam.vector()
            for name in c.estimate:
                self.cam_free[j, PARAMETERS.index(CAM_NAMES[name])] = True
        self.cam_initial = self.cam_values.copy()
        # points: measured by >= min_rays images, or control (with >= 1 ray)
        rays = pr.rays()
        ctrl = pr.control
        self.point_ids = [p for p in rays if rays[p] >= pr.min_rays or (p in ctrl and ctrl[p].is_control)]
        self.pindex = {p: i for i, p in enumerate(self.point_ids)}
        marks = [m for m in pr.marks if m.point in self.pindex]
        self.marks = marks
        imaged = {m.image for m in marks}
        self.photo_ids = [p for p in pr.photos if p in imaged]
        self.phindex = {p: i for i, p in enumerate(self.photo_ids)}
        self.m_photo = np.array([self.phindex[m.image] for m in marks])
        self.m_point = np.array([self.pindex[m.point] for m in marks])
        self.m_cam = np.array([self.cam_ids.index(pr.photos[m.image].camera) for m in marks])
        col = np.array([m.col for m in marks]) + conv.pixel_origin
        row = np.array([m.row for m in marks]) + conv.pixel_origin
        s = self.pixel[self.m_cam]
        self.x_obs, self.y_obs = col * s, -row * s
        self.sx = np.array([m.sx for m in marks]) * s
        self.sy = np.array([m.sy for m in marks]) * s
        # EO
        self.eo = np.zeros((len(self.photo_ids), 6))
        self.eo_free = np.ones((len(self.photo_ids), 6), bool)
        self.have_eo = np.zeros(len(self.photo_ids), bool)
        for i, p in enumerate(self.photo_ids):
            ph = pr.photos[p]
            if ph.eo is not None:
                self.eo[i] = ph.eo
                self.have_eo[i] = True
            self.eo_free[i] = ~np.array(ph.fixed, bool)
        # object points
        npnt = len(self.point_ids)
        self.xyz = np.full((npnt, 3), np.nan)
        self.pt_free = np.ones((npnt, 3), bool)
        self.ctrl_sigma = np.zeros((npnt, 3))      # > 0: observed coordinate
        self.ctrl_value = np.full((npnt, 3), np.nan)
        for i, p in enumerate(self.point_ids):
            if p in pr.approximations:
                self.xyz[i] = pr.approximations[p]
            if p in ctrl:
                c = ctrl[p]
                self.xyz[i] = c.xyz
                if c.is_control:
                    sig = np.array(c.sigma, float)
                    self.ctrl_value[i] = c.xyz
                    self.pt_free[i] = sig > 0
                    self.ctrl_sigma[i] = sig
        if not self.have_eo.all():
            self._resect(~self.have_eo)
        need = np.isnan(self.xyz).any(axis=1)
        if need.any():
            self.xyz[need] = self.intersect(np.flatnonzero(need))

    def _camera(self, j, values=None) -> BrownCamera:
        return BrownCamera.from_vector(self.cam_values[j] if values is None else values[j])

    def _corrected(self, values=None):
        """Corrected image coordinates (mm) of all marks with the current cameras."""
        xc, yc = np.empty(len(self.marks)), np.empty(len(self.marks))
        for j in range(len(self.cam_ids)):
            sel = self.m_cam == j
            cor = correct(self.x_obs[sel], self.y_obs[sel], self._camera(j, values))
            xc[sel], yc[sel] = cor.x, cor.y
        return xc, yc

    def intersect(self, points):
        """Forward intersection of the points (indices) from the current EO and cameras."""
        xc, yc = self._corrected()
        r, _ = rotation(self.eo[:, 3:])
        c = self.cam_values[self.m_cam, 0]
        d = np.einsum("mij,mj->mi", r[self.m_photo], np.column_stack([xc, yc, -c]))
        d /= np.linalg.norm(d, axis=1)[:, None]
        o = self.eo[self.m_photo, :3]
        proj = np.eye(3)[None] - d[:, :, None] * d[:, None, :]
        want = np.zeros(len(self.point_ids), bool)
        want[points] = True
        sel = want[self.m_point]
        nmat = np.zeros((len(self.point_ids), 3, 3))
        rhs = np.zeros((len(self.point_ids), 3))
        np.add.at(nmat, self.m_point[sel], proj[sel])
        np.add.at(rhs, self.m_point[sel], np.einsum("mij,mj->mi", proj[sel], o[sel]))
        return np.linalg.solve(nmat[points], rhs[points][:, :, None])[:, :, 0]

    def _resect(self, which):
        """Initial EO of the photos ``which`` (bool mask) from the control points they see:
        a plane homography (control roughly planar), then Gauss-Newton on the 6 EO."""
        xc, yc = self._corrected()
        known = ~np.isnan(self.xyz).any(axis=1)
        for i in np.flatnonzero(which):
            sel = (self.m_photo == i) & known[self.m_point]
            if sel.sum() < 4:
                raise ValueError(f"photo {self.photo_ids[i]}: fewer than 4 control points for a resection")
            X = self.xyz[self.m_point[sel]]
            c = self.cam_values[self.m_cam[sel][0], 0]
            d = np.column_stack([xc[sel], yc[sel], np.full(sel.sum(), -c)])
            cen = X.mean(axis=0)
            _, _, vt = np.linalg.svd(X - cen)
            B = vt.T                                    # columns e1, e2, normal
            if np.linalg.det(B) < 0:
                B[:, 2] = -B[:, 2]
            q = (X - cen) @ B
            sq = float(np.sqrt(np.mean(q[:, :2] ** 2)))
            rows = []
            for (q1, q2, _), (a, b, cc) in zip(q / sq, d / c):
                p = np.array([q1, q2, 1.0])
                rows.append(np.concatenate([np.zeros(3), -cc * p, b * p]))
                rows.append(np.concatenate([cc * p, np.zeros(3), -a * p]))
            _, _, vh = np.linalg.svd(np.array(rows))
            H = vh[-1].reshape(3, 3) @ np.diag([1 / sq, 1 / sq, 1.0])
            mu = np.einsum("ij,nj,ni->n", H, np.column_stack([q[:, 0], q[:, 1], np.ones(len(q))]), d)
            if np.median(mu) < 0:
                H = -H
            H /= (np.linalg.norm(H[:, 0]) + np.linalg.norm(H[:, 1])) / 2.0
            m1, m2 = H[:, 0], H[:, 1]
            u_, _, vt_ = np.linalg.svd(np.column_stack([m1, m2, np.cross(m1, m2)]))
            MB = u_ @ vt_
            M = MB @ B.T                               # world -> camera
            X0 = cen - M.T @ H[:, 2]
            self.eo[i] = np.concatenate([X0, angles_from_rotation(M.T)])
            self._refine_resection(i, X, d)

    def _refine_resection(self, i, X, d):
        for _ in range(30):
            r, dr = rotation(self.eo[i:i + 1, 3:])
            diff = X - self.eo[i, :3]
            uvw = diff @ r[0]
            c = -d[0, 2]
            f = np.column_stack([-c * uvw[:, 0] / uvw[:, 2] - d[:, 0], -c * uvw[:, 1] / uvw[:, 2] - d[:, 1]]).ravel()
            J = np.zeros((len(X), 2, 6))
            du = np.zeros((len(X), 2, 3))
            du[:, 0, 0] = -c / uvw[:, 2]; du[:, 0, 2] = c * uvw[:, 0] / uvw[:, 2] ** 2
            du[:, 1, 1] = -c / uvw[:, 2]; du[:, 1, 2] = c * uvw[:, 1] / uvw[:, 2] ** 2
            J[:, :, :3] = -du @ r[0].T
            for k in range(3):
                J[:, :, 3 + k] = np.einsum("nij,nj->ni", du, diff @ dr[0, k])
            step = np.linalg.lstsq(J.reshape(-1, 6), -f, rcond=None)[0]
            self.eo[i] += step
            if np.max(np.abs(step)) < 1e-12:
                break

    # -- unknowns ------------------------------------------------------------------------------
    def _layout(self):
        nc = int(self.cam_free.sum())
        ne = int(self.eo_free.sum())
        self.cam_col = np.full(self.cam_free.shape, -1)
        self.cam_col[self.cam_free] = np.arange(nc)
        self.eo_col = np.full(self.eo_free.shape, -1)
        self.eo_col[self.eo_free] = nc + np.arange(ne)
        self.n_cam = nc + ne                          # the reduced ("camera") block
        self.pt_col = self.n_cam + np.arange(3 * len(self.point_ids)).reshape(-1, 3)

    def _evaluate(self, cam_values, eo, xyz, jacobian=True):
        """Whitened residuals r (image x, y per mark, then observed control coordinates)
        and, with ``jacobian``, the sparse Jacobian (point columns of fixed coordinates
        are zero)."""
        m = len(self.marks)
        r, dr = rotation(eo[:, 3:])
        R = r[self.m_photo]
        diff = xyz[self.m_point] - eo[self.m_photo, :3]
        uvw = np.einsum("mji,mj->mi", R, diff)        # R' (X - X0)
        v = np.zeros((m, 2))
        jp = np.zeros((m, 2, len(PARAMETERS)))
        juvw = np.zeros((m, 2, 3))
        for j in range(len(self.cam_ids)):
            sel = self.m_cam == j
            cam = BrownCamera.from_vector(cam_values[j])
            if self.conv.distortion_centre == "initial":
                c0 = BrownCamera.from_vector(self.cam_initial[j])
                base = cam.with_values(xp=c0.xp, yp=c0.yp)
                res = residuals(self.x_obs[sel], self.y_obs[sel], base, uvw[sel])
                res.v[:, 0] += cam.xp - c0.xp
                res.v[:, 1] += cam.yp - c0.yp
                res.d_params[:, :, 1:3] = np.eye(2)[None]
            else:
                res = residuals(self.x_obs[sel], self.y_obs[sel], cam, uvw[sel])
            v[sel], jp[sel], juvw[sel] = res.v, res.d_params, res.d_uvw
        w = np.column_stack([1 / self.sx, 1 / self.sy])
        ctrl = self.ctrl_sigma > 0
        rc = ((xyz - self.ctrl_value)[ctrl]) / self.ctrl_sigma[ctrl]
        rvec = np.concatenate([(v * w).ravel(), rc])
        if not jacobian:
            return rvec, None
        rows, cols, vals = [], [], []
        ri = np.arange(m)
        for comp in (0, 1):
            rr = 2 * ri + comp
            wc = w[:, comp]
            # camera parameters
            for k in range(len(PARAMETERS)):
                colk = self.cam_col[self.m_cam, k]
                sel = colk >= 0
                rows.append(rr[sel]); cols.append(colk[sel]); vals.append(jp[sel, comp, k] * wc[sel])
            # d uvw: point (R'), centre (-R'), angles (dR_k' diff)
            g = juvw[:, comp, :]                       # (m, 3)
            dpt = np.einsum("mi,mji->mj", g, R)        # g R'  -> d/dX = g @ R'
            for k in range(3):
                colk = self.eo_col[self.m_photo, k]
                sel = colk >= 0
                rows.append(rr[sel]); cols.append(colk[sel]); vals.append(-dpt[sel, k] * wc[sel])
                colk = self.eo_col[self.m_photo, 3 + k]
                sel = colk >= 0
                da = np.einsum("mi,mji,mj->m", g, dr[self.m_photo, k], diff)
                rows.append(rr[sel]); cols.append(colk[sel]); vals.append(da[sel] * wc[sel])
                free = self.pt_free[self.m_point, k]
                rows.append(rr[free]); cols.append(self.pt_col[self.m_point[free], k])
                vals.append(dpt[free, k] * wc[free])
        pi, ki = np.nonzero(ctrl)
        rows.append(2 * m + np.arange(len(pi))); cols.append(self.pt_col[pi, ki]); vals.append(1 / self.ctrl_sigma[pi, ki])
        n = self.n_cam + 3 * len(self.point_ids)
        jac = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                            shape=(len(rvec), n))
        return rvec, jac

    def _step(self, jac, rvec):
        """Gauss-Newton step by the reduced normal equations (points eliminated)."""
        nc = self.n_cam
        np_ = len(self.point_ids)
        jac = jac.tocsc()
        jc, jpt = jac[:, :nc], jac[:, nc:]
        ncc = (jc.T @ jc).toarray()
        ncp = (jc.T @ jpt).tocsr()
        npp = (jpt.T @ jpt).tocsr()
        bc = -(jc.T @ rvec)
        bp = -(jpt.T @ rvec)
        # 3x3 blocks of npp; fixed coordinates: unit diagonal (their column is zero)
        blocks = np.zeros((np_, 3, 3))
        coo = npp.tocoo()
        same = coo.row // 3 == coo.col // 3
        blocks[coo.row[same] // 3, coo.row[same] % 3, coo.col[same] % 3] = coo.data[same]
        fixed = ~self.pt_free
        blocks[fixed.nonzero()[0], fixed.nonzero()[1], fixed.nonzero()[1]] = 1.0
        inv = np.linalg.inv(blocks)
        inv[fixed.nonzero()[0], :, fixed.nonzero()[1]] = 0.0
        inv[fixed.nonzero()[0], fixed.nonzero()[1], :] = 0.0
        ii = np.repeat(np.arange(3 * np_).reshape(-1, 3), 3, axis=1).ravel()
        jj = np.tile(np.arange(3 * np_).reshape(-1, 3), (1, 3)).ravel()
        binv = sp.csr_matrix((inv.reshape(np_, 9).ravel(), (ii, jj)), shape=(3 * np_, 3 * np_))
        t = ncp @ binv
        schur = ncc - (t @ ncp.T).toarray()
        rhs = bc - t @ bp
        cho = sla.cho_factor(schur)
        dc = sla.cho_solve(cho, rhs)
        dp = binv @ (bp - ncp.T @ dc)
        self._cho, self._binv, self._t = cho, binv, t
        return dc, dp

    def _apply(self, dc, dp, alpha=1.0):
        cam = self.cam_values.copy()
        cam[self.cam_free] += alpha * dc[self.cam_col[self.cam_free]]
        eo = self.eo.copy()
        eo[self.eo_free] += alpha * dc[self.eo_col[self.eo_free]]
        xyz = self.xyz + alpha * dp.reshape(-1, 3)
        return cam, eo, xyz

    def solve(self, max_iter: int = 50, tol: float = 1e-12) -> Result:
        t0 = time.time()
        self._layout()
        history = []
        rvec, jac = self._evaluate(self.cam_values, self.eo, self.xyz)
        cost = float(rvec @ rvec)
        converged = False
        it = 0
        for it in range(1, max_iter + 1):
            dc, dp = self._step(jac, rvec)
            alpha = 1.0
            while True:
                cam, eo, xyz = self._apply(dc, dp, alpha)
                r_new, _ = self._evaluate(cam, eo, xyz, jacobian=False)
                c_new = float(r_new @ r_new)
                if c_new <= cost or c_new - cost <= tol * cost or alpha < 1e-4:
                    break
                alpha /= 2.0                           # backtracking (Armijo-like)
            history.append({"iteration": it, "cost": c_new, "alpha": alpha})
            if self.verbose:
                print(f"  iteration {it}: sqrt(v'Pv) {np.sqrt(c_new):.6f} (step {alpha:g})", flush=True)
            done = alpha == 1.0 and abs(cost - c_new) <= tol * cost
            if c_new <= cost:
                self.cam_values, self.eo, self.xyz = cam, eo, xyz
                cost = c_new
            if done:
                converged = True
                break
            rvec, jac = self._evaluate(self.cam_values, self.eo, self.xyz)
        rvec, jac = self._evaluate(self.cam_values, self.eo, self.xyz)
        self._step(jac, rvec)                          # factorisation at the solution
        cost = float(rvec @ rvec)
        n = len(rvec)
        u = int(self.cam_free.sum() + self.eo_free.sum() + self.pt_free.sum())
        f = n - u
        s0 = float(np.sqrt(cost / f))
        qcc = sla.cho_solve(self._cho, np.eye(self.n_cam))
        sig = s0 * np.sqrt(np.diag(qcc))
        cams, cam_sig = {}, {}
        inv_names = {v: k for k, v in CAM_NAMES.items()}
        for j, cid in enumerate(self.cam_ids):
            cams[cid] = BrownCamera.from_vector(self.cam_values[j])
            cam_sig[cid] = {inv_names[PARAMETERS[k]]: float(sig[self.cam_col[j, k]])
                            for k in range(len(PARAMETERS)) if self.cam_col[j, k] >= 0}
        eo, eo_sig = {}, {}
        for i, p in enumerate(self.photo_ids):
            eo[p] = self.eo[i].copy()
            eo_sig[p] = np.array([sig[c] if c >= 0 else 0.0 for c in self.eo_col[i]])
        pts = {p: self.xyz[i].copy() for i, p in enumerate(self.point_ids)}
        ctrl_res, chk_res = {}, {}
        for pid, c in self.project.control.items():
            if pid in self.pindex:
                (chk_res if c.check else ctrl_res)[pid] = pts[pid] - c.xyz
        m = len(self.marks)
        v_px = rvec[:2 * m].reshape(-1, 2) * np.column_stack([self.sx, self.sy]) / self.pixel[self.m_cam][:, None]
        return Result(s0, cost, n, u, f, it, converged, cams, cam_sig, eo, eo_sig, pts, ctrl_res, chk_res,
                      float(np.sqrt(np.mean(np.sum(v_px ** 2, axis=1)))), history, time.time() - t0)


# -- the three projects ------------------------------------------------------------------------------
def load(name: str, data: Path = DATA):
    """The DBAT project ``name`` (camcal, sxb, roma) from the shared data."""
    if name == "camcal":
        from snoop.io.photomodeler import read_photomodeler
        raw = data / "dbat-camcal" / "raw"
        return read_photomodeler(raw / "camcal-pmexport.txt", control=raw / "camcal-fixed.txt",
                                 estimate={"cc", "px", "py", "as", "K1", "K2", "K3", "P1", "P2"})
    from snoop.io.dbat import read_dbat
    if name == "sxb":
        return read_dbat(data / "dbat-sxb" / "raw" / "sxb.xml")
    if name == "roma":
        return read_dbat(data / "dbat-roma" / "raw" / "romabundledemo.xml")
    raise ValueError(f"unknown project {name!r}")


PUBLISHED = {
    "camcal": {"sigma0": 1.6148, "redundancy": 3725, "u": 423, "last_error": 98.556,
               "camera": {"cc": 7.457, "px": 3.61546, "py": 2.61329, "K1": 4.58861e-3, "K2": -4.51351e-5,
                          "K3": -2.05253e-6, "P1": -6.12803e-5, "P2": -4.41172e-5, "as": 3.89598e-4}},
    "sxb": {"sigma0": 1.1786, "redundancy": 1261, "u": 1173, "last_error": 41.8527},
    "roma": {"sigma0": 0.582769, "redundancy": 101801, "u": 79321, "last_error": 185.94,
             "camera": {"cc": 24.5425, "px": 18.0816, "py": 12.0164, "K1": 2.21523e-4, "K2": -1.86985e-7}},
}


def report(name: str, res: Result):
    pub = PUBLISHED[name]
    print(f"{name}: sigma0 {res.sigma0:.6f} (DBAT {pub['sigma0']}), sqrt(v'Pv) {np.sqrt(res.vtpv):.4f} "
          f"(DBAT {pub['last_error']}), n {res.n}, u {res.u} (DBAT {pub['u']}), redundancy {res.redundancy} "
          f"(DBAT {pub['redundancy']}), {res.iterations} iterations, {res.seconds:.1f} s")
    if "camera" in pub:
        v = res.dbat_camera()
        for k, want in pub["camera"].items():
            print(f"    {k:3s} {v[k]: .6g}  (DBAT {want:g}, sigma {res.camera_sigmas['1'].get(k, 0):.3g})")


def variants(names=("camcal", "sxb")):
    """sigma0 under single changes of convention (the table in docs/closerange.md)."""
    rows = [("DBAT (distortion centre at the estimated pp, s from the height, x = col s)", DBAT),
            ("distortion centre at the initial pp (DGAP's APs)", Conventions(distortion_centre="initial")),
            ("square pixel from the sensor width", Conventions(pixel_size="width")),
            ("pixel centres at col + 0.5", Conventions(pixel_origin=0.5))]
    for name in names:
        for label, conv in rows:
            res = ReferenceBundle(load(name), conv).solve()
            cam = res.dbat_camera()
            extra = f", cc {cam['cc']:.4f}, K1 {cam['K1']:.6g}, px {cam['px']:.5f}" if name == "camcal" else ""
            print(f"{name:7s} {label:75s} sigma0 {res.sigma0:.6f}{extra}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("what", nargs="*", default=["camcal", "sxb"], help="camcal, sxb, roma, variants")
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args(argv)
    for w in args.what:
        if w == "variants":
            variants()
            continue
        res = ReferenceBundle(load(w), verbose=args.verbose).solve()
        report(w, res)


if __name__ == "__main__":
    main()


# -- DBAT's result files ------------------------------------------------------------------------------
def read_dbat_report(path) -> dict:
    """The numbers of a DBAT result file (report.txt) as printed (strings, so that a
    check knows the printed digits): "sigma0", "redundancy", "params", "last_error",
    "point_rms_px"; "camera" {name: (value, deviation or None)} with DBAT's names
    (cc px py K1 K2 K3 P1 P2 as sk); "photos" {id: {Omega/Phi/Kappa (deg), Xc/Yc/Zc:
    (value, deviation or None)}}; "ctrl_posterior", "check_posterior", "check_diff"
    {id: (x, y, z)}; "ctrl_rms"."""
    import re
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    out = {"photos": {}, "camera": {}, "ctrl_posterior": {}, "check_posterior": {}, "check_diff": {}}
    cam_keys = {"Camera Constant": "cc", "px - principal point x": "px", "py - principal point y": "py",
                "K1 - radial distortion 1": "K1", "K2 - radial distortion 2": "K2", "K3 - radial distortion 3": "K3",
                "P1 - decentering distortion 1": "P1", "P2 - decentering distortion 2": "P2",
                "as - off-unit aspect parameter": "as", "sk - skew": "sk"}
    head = {"Sigma0:": "sigma0", "Redundancy": "redundancy", "Last error:": "last_error"}
    photo, section = None, None
    for i, ln in enumerate(lines):
        t = ln.strip()
        for k, name in head.items():
            if t.startswith(k) and name not in out:
                out[name] = t[len(k):].split()[0]
        if t.startswith("Number of params:"):
            out["params"] = t.split(":")[1].split()[0]
        if t.startswith("Overall point RMS:"):
            out["point_rms_px"] = t.split(":")[1].split()[0]
        if t.startswith("RMS:") and section == "ctrl":
            out["ctrl_rms"] = t.split()[1]
        m = re.match(r"Photo (\d+): ", t)
        if m:
            photo = m.group(1)
            out["photos"][photo] = {}
            continue
        if t == "Quality":
            photo = None
        key = t.rstrip(":")
        target = None
        if key in cam_keys and photo is None:
            target, name = out["camera"], cam_keys[key]
        elif photo is not None and key in ("Omega", "Phi", "Kappa", "Xc", "Yc", "Zc"):
            target, name = out["photos"][photo], key
        if target is not None:
            value = lines[i + 1].split("Value:")[1].split()[0]
            dev = lines[i + 2].split("Deviation:")[1].split()[0] if "Deviation:" in lines[i + 2] else None
            target[name] = (value, dev)
        if t in ("Ctrl measurements", "Check measurements"):
            section = "ctrl" if t.startswith("Ctrl") else "check"
        if section and t in ("Posterior", "Diff (pos=abs diff, std=rel diff)"):
            kind = "posterior" if t == "Posterior" else "diff"
            for row in lines[i + 2:]:
                f = [x.strip() for x in row.split(",")]
                if len(f) < 5 or not f[0].isdigit():
                    break
                if kind == "posterior":
                    out[f"{section}_posterior"][f[0]] = tuple(f[1:4])
                elif section == "check":
                    out["check_diff"][f[0]] = tuple(f[1:4])
    return out


def printed_ulp(text: str) -> float:
    """One unit in the last printed digit of ``text`` (e.g. '-4.51351e-05' -> 1e-10)."""
    t = text.strip().lower().lstrip("+-")
    mant, _, exp = t.partition("e")
    decimals = len(mant.split(".")[1]) if "." in mant else 0
    return 10.0 ** (-decimals + (int(exp) if exp else 0))


def agrees(value: float, text: str, ulps: float = 0.5) -> bool:
    """True when ``value`` rounds to the printed ``text`` (within ``ulps`` units of its
    last digit; 0.5: the same printed digits)."""
    return abs(value - float(text)) <= ulps * printed_ulp(text) * (1 + 1e-9)
