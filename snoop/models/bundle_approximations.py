"""PAT-B's automatic approximations of a bundle block's exterior orientations (seed
001, 3.3.1), for a case with ``approximations = "auto"``.

A planar similarity block of all images (PAT-M style: X = a x - b y + c,
Y = b x + a y + d per image, x, y the image coordinates reduced to the principal
point) is fitted to the horizontal control by least squares, the tie points' X, Y
unknowns with it. Each image's similarity gives its station: Xo, Yo = the principal
point's position, kappa = atan2(b, a), Zo = the mean control height (quadratic mean,
as PAT-B) + scale x c, phi = omega = 0. Stations that are fixed keep their given
values. :class:`snoop.models.bundle.BundleBlockModel` calls :func:`automatic_eo`
before it intersects the points.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from snoop.adjustment import adjust
from snoop.errors import AdjustmentError, DatumDefect
from snoop.geometry.rotations import angles_from_matrix
from snoop.models.linear import LinearModel


def automatic_eo(block, x) -> dict:
    """Write the approximations of every EO unknown of ``block`` (a BundleBlockModel
    being built) into ``x``; return per image its ``scale``, ``kappa_rad`` and ``X0``
    (metres), as the listing prints them. DatumDefect when the control is too little
    or the planar block is not determined."""
    ctrl, heights = _control(block)
    if len(ctrl) < 2 or not heights:
        raise DatumDefect("automatic approximations need at least 2 horizontal control points and 1 height "
                          f"control point (found {len(ctrl)} and {len(heights)})", [])
    z_mean = float(np.sqrt(np.mean(np.square(heights)))) * np.sign(np.mean(heights) or 1.0)
    off = np.mean(np.array(list(ctrl.values()))[:, :2], axis=0)
    sol = _planar_block(block, ctrl, off)
    case = block.case
    planar = {}
    for k, i in enumerate(block.image_ids):
        a_, b_, c_, d_ = sol[4 * k:4 * k + 4]
        cam = case.cameras[case.images[i].camera]
        s = case.images[i].station
        scale_i = float(np.hypot(a_, b_))
        theta = float(np.arctan2(b_, a_))
        X0 = np.array([c_ + off[0], d_ + off[1], z_mean + scale_i * abs(cam.c)])
        st = block.stations[s]
        rv = np.array([[np.cos(theta), -np.sin(theta), 0.0], [np.sin(theta), np.cos(theta), 0.0], [0, 0, 1.0]])
        full = np.concatenate([X0, angles_from_matrix(st.eo_type, rv)])
        planar[i] = {"scale": scale_i, "kappa_rad": theta, "X0": X0}
        idx = block.eo_index[s]
        for j in range(len(full)):
            if idx[j] >= 0:
                x[idx[j]] = full[j]
    return planar


def _control(block) -> tuple[dict, list]:
    """The horizontal control (point -> given coordinates) and the control heights."""
    ctrl = {}
    for p in block.point_ids:
        st = block.point_state[p]
        if st[0] != "unknown" and st[1] != "unknown" and block.point_given[p] is not None:
            ctrl[p] = block.point_given[p]
    heights = [block.point_given[p][2] for p in block.point_ids
               if block.point_state[p][2] != "unknown" and block.point_given[p] is not None]
    return ctrl, heights


def _planar_block(block, ctrl: dict, off) -> np.ndarray:
    """The solution of the planar similarity block: a, b, c, d of every image (in the
    order of ``block.image_ids``), then X, Y of the tie points; c, d and the control
    relative to ``off``."""
    case = block.case
    imgs = block.image_ids
    ii = {i: k for k, i in enumerate(imgs)}
    tie = [p for p in block.point_ids if p not in ctrl]
    ti = {p: len(imgs) * 4 + 2 * k for k, p in enumerate(tie)}
    rows, cols, vals, rhs = [], [], [], []
    r = 0
    for k in block.obs_rows:
        ip = case.image_points[k]
        if ip.removed:
            continue
        cam = case.cameras[case.images[ip.image].camera]
        xb, yb = ip.x - cam.xp, ip.y - cam.yp
        m = 4 * ii[ip.image]
        for comp in (0, 1):
            if comp == 0:   # a x - b y + c - X = 0
                cc, vv = [m, m + 1, m + 2], [xb, -yb, 1.0]
            else:           # b x + a y + d - Y = 0
                cc, vv = [m, m + 1, m + 3], [yb, xb, 1.0]
            if ip.point in ctrl:
                rhs.append(ctrl[ip.point][comp] - off[comp])
            else:
                cc = cc + [ti[ip.point] + comp]
                vv = vv + [-1.0]
                rhs.append(0.0)
            rows += [r] * len(cc)
            cols += cc
            vals += vv
            r += 1
    u = 4 * len(imgs) + 2 * len(tie)
    a = sp.csr_matrix((vals, (rows, cols)), shape=(r, u))
    scale = 1.0 / np.maximum(np.sqrt(np.asarray(a.multiply(a).sum(axis=0)).ravel()), 1e-300)
    similarity = LinearModel(a @ sp.diags(scale), np.array(rhs))
    similarity.parameters.point_blocks = [np.array([4 * len(imgs) + 2 * k, 4 * len(imgs) + 2 * k + 1])
                                          for k in range(len(tie))]
    try:
        return adjust(similarity, 1.0).x * scale
    except AdjustmentError:
        raise DatumDefect("automatic approximations: the planar similarity block is not determined "
                          "(images not connected to 2 control points)", []) from None
