"""COLMAP's camera models: their ids, parameters and projections.

The table :data:`CAMERA_MODELS` lists every model COLMAP defines (its files name a model
by name in text and by id in binary); :data:`SUPPORTED` those that snoop adjusts.

Conventions (COLMAP's, ``src/colmap/sensor/models.h``):

* camera frame: the camera looks along +z, x to the right, y down in the image;
* image coordinates in pixels, x to the right (column), y down (row); the upper-left
  *corner* of the image is (0, 0), so the centre of the upper-left pixel is (0.5, 0.5)
  and that of the lower-right pixel is (width - 0.5, height - 0.5);
* parameters in COLMAP's order (:attr:`CameraModelInfo.params`): focal length(s) and
  principal point in pixels, distortion coefficients of the *normalised* coordinates
  (dimensionless: k1 multiplies r^2, k2 r^4, ... with r^2 = u^2 + v^2);
* projection (``ImgFromCam``): u = x / z, v = y / z; (du, dv) = Distortion(extra, u, v);
  x_img = f_x (u + du) + c_x, y_img = f_y (v + dv) + c_y (f_x = f_y = f for the models
  with one focal length). The distortion is applied to the projection, not to the
  measurement. The supported models' distortions, with r2 = u^2 + v^2:

  - SIMPLE_PINHOLE, PINHOLE: none;
  - SIMPLE_RADIAL: du = u k r2,  dv = v k r2;
  - RADIAL: radial = k1 r2 + k2 r2^2,  du = u radial,  dv = v radial;
  - OPENCV: du = u radial + 2 p1 u v + p2 (r2 + 2 u^2),
    dv = v radial + 2 p2 u v + p1 (r2 + 2 v^2);
  - FULL_OPENCV: R = (1 + k1 r2 + k2 r4 + k3 r6) / (1 + k4 r2 + k5 r4 + k6 r6),
    du = u R + 2 p1 u v + p2 (r2 + 2 u^2) - u,  dv = v R + 2 p2 u v + p1 (r2 + 2 v^2) - v
    (parameter order fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6).

All projection functions are vectorised over points (plain numpy array arithmetic, no
per-point Python work) and accept ``params`` either as one camera's vector (P,) or as
one vector per point (n, P). Derivatives are analytic; their last axis follows COLMAP's
parameter order. A ``model`` is given by its COLMAP name (e.g. ``"OPENCV"``) or id.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: names of the focal-length, principal-point and metadata parameters in the table below;
#: every other parameter is an extra (distortion) parameter, as in COLMAP
_FOCAL_NAMES = ("f", "fx", "fy")
_PP_NAMES = ("cx", "cy")
_METADATA_NAMES = ("w", "h")
#: COLMAP rejects a projection when z < std::numeric_limits<double>::epsilon()
_EPS = float(np.finfo(np.float64).eps)


@dataclass(frozen=True)
class CameraModelInfo:
    """A COLMAP camera model: its id in binary files, its name in text files and the names
    of its parameters in COLMAP's order.

    The index properties are COLMAP's ``focal_length_idxs``, ``principal_point_idxs``,
    ``extra_params_idxs`` and ``metadata_idxs`` (positions in :attr:`params`)."""

    id: int
    name: str
    params: tuple

    @property
    def num_params(self) -> int:
        return len(self.params)

    @property
    def focal_length_idxs(self) -> tuple:
        return tuple(i for i, p in enumerate(self.params) if p in _FOCAL_NAMES)

    @property
    def principal_point_idxs(self) -> tuple:
        return tuple(i for i, p in enumerate(self.params) if p in _PP_NAMES)

    @property
    def metadata_params_idxs(self) -> tuple:
        return tuple(i for i, p in enumerate(self.params) if p in _METADATA_NAMES)

    @property
    def extra_params_idxs(self) -> tuple:
        special = _FOCAL_NAMES + _PP_NAMES + _METADATA_NAMES
        return tuple(i for i, p in enumerate(self.params) if p not in special)


CAMERA_MODELS = {m.name: m for m in (
    CameraModelInfo(0, "SIMPLE_PINHOLE", ("f", "cx", "cy")),
    CameraModelInfo(1, "PINHOLE", ("fx", "fy", "cx", "cy")),
    CameraModelInfo(2, "SIMPLE_RADIAL", ("f", "cx", "cy", "k")),
    CameraModelInfo(3, "RADIAL", ("f", "cx", "cy", "k1", "k2")),
    CameraModelInfo(4, "OPENCV", ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")),
    CameraModelInfo(5, "OPENCV_FISHEYE", ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4")),
    CameraModelInfo(6, "FULL_OPENCV", ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")),
    CameraModelInfo(7, "FOV", ("fx", "fy", "cx", "cy", "omega")),
    CameraModelInfo(8, "SIMPLE_RADIAL_FISHEYE", ("f", "cx", "cy", "k")),
    CameraModelInfo(9, "RADIAL_FISHEYE", ("f", "cx", "cy", "k1", "k2")),
    CameraModelInfo(10, "THIN_PRISM_FISHEYE", ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4",
                                               "sx1", "sy1")),
    CameraModelInfo(11, "RAD_TAN_THIN_PRISM_FISHEYE", ("fx", "fy", "cx", "cy", "k0", "k1", "k2", "k3", "k4",
                                                       "k5", "p0", "p1", "s0", "s1", "s2", "s3")),
    CameraModelInfo(12, "SIMPLE_DIVISION", ("f", "cx", "cy", "k")),
    CameraModelInfo(13, "DIVISION", ("fx", "fy", "cx", "cy", "k")),
    CameraModelInfo(14, "SIMPLE_FISHEYE", ("f", "cx", "cy")),
    CameraModelInfo(15, "FISHEYE", ("fx", "fy", "cx", "cy")),
    CameraModelInfo(16, "EUCM", ("fx", "fy", "cx", "cy", "alpha", "beta")),
    CameraModelInfo(17, "EQUIRECTANGULAR", ("w", "h")),
)}
CAMERA_MODELS_BY_ID = {m.id: m for m in CAMERA_MODELS.values()}
#: the models snoop adjusts (projection and Jacobians below)
SUPPORTED = ("SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV", "FULL_OPENCV")


# ----------------------------------------------------------------------------------------
# model look-up and parameter groups

def model_info(model) -> CameraModelInfo:
    """The :class:`CameraModelInfo` of a COLMAP model given by name (``"OPENCV"``) or id
    (4); ValueError for a model COLMAP does not define."""
    if isinstance(model, CameraModelInfo):
        return model
    if isinstance(model, str):
        info = CAMERA_MODELS.get(model)
    elif isinstance(model, (int, np.integer)) and not isinstance(model, bool):
        info = CAMERA_MODELS_BY_ID.get(int(model))
    else:
        info = None
    if info is None:
        raise ValueError(f"unknown COLMAP camera model {model!r}; snoop supports "
                         f"{', '.join(SUPPORTED)}")
    return info


def _supported_info(model) -> CameraModelInfo:
    info = model_info(model)
    if info.name not in SUPPORTED:
        raise ValueError(f"COLMAP camera model {info.name} is not supported; snoop supports "
                         f"{', '.join(SUPPORTED)}")
    return info


def focal_indices(model) -> list:
    """Indices of the focal length(s) in the model's parameter vector (COLMAP's
    ``FocalLengthIdxs``): [0] for one focal length f, [0, 1] for fx, fy. Pixels."""
    return list(model_info(model).focal_length_idxs)


def principal_point_indices(model) -> list:
    """Indices of the principal point (cx, cy) in the parameter vector (COLMAP's
    ``PrincipalPointIdxs``). Pixels, in the image convention of the module docstring."""
    return list(model_info(model).principal_point_idxs)


def extra_indices(model) -> list:
    """Indices of the extra (distortion) parameters in the parameter vector (COLMAP's
    ``ExtraParamsIdxs``); empty for the pinhole models. Dimensionless."""
    return list(model_info(model).extra_params_idxs)


def num_params(model) -> int:
    """Number of parameters P of the model (length of its COLMAP parameter vector)."""
    return model_info(model).num_params


# ----------------------------------------------------------------------------------------
# distortions of the normalised coordinates
#
# Each returns (ud, vd, J, E): the distorted normalised coordinates ud = u + du, vd = v + dv;
# J = (j00, j01, j11), the derivative d(ud, vd)/d(u, v) (symmetric for all these models:
# j10 = j01), or None for the identity; E, per extra parameter, (d ud/dk, d vd/dk).
# With jac False, J and E are None.

def _distortion_none(e, u, v, jac):
    return u, v, None, ([] if jac else None)


def _distortion_simple_radial(e, u, v, jac):
    (k,) = e
    u2 = u * u
    v2 = v * v
    r2 = u2 + v2
    radial = k * r2
    ud = u + u * radial
    vd = v + v * radial
    if not jac:
        return ud, vd, None, None
    s = 1.0 + radial
    two_k = 2.0 * k
    J = (s + two_k * u2, two_k * (u * v), s + two_k * v2)
    return ud, vd, J, [(u * r2, v * r2)]


def _distortion_radial(e, u, v, jac):
    k1, k2 = e
    u2 = u * u
    v2 = v * v
    r2 = u2 + v2
    r4 = r2 * r2
    radial = k1 * r2 + k2 * r4
    ud = u + u * radial
    vd = v + v * radial
    if not jac:
        return ud, vd, None, None
    s = 1.0 + radial
    g2 = 2.0 * (k1 + 2.0 * k2 * r2)          # 2 d radial / d r2
    J = (s + g2 * u2, g2 * (u * v), s + g2 * v2)
    return ud, vd, J, [(u * r2, v * r2), (u * r4, v * r4)]


def _distortion_opencv(e, u, v, jac):
    k1, k2, p1, p2 = e
    u2 = u * u
    uv = u * v
    v2 = v * v
    r2 = u2 + v2
    r4 = r2 * r2
    radial = k1 * r2 + k2 * r4
    two_uv = 2.0 * uv
    tu = r2 + 2.0 * u2                        # d du / d p2
    tv = r2 + 2.0 * v2                        # d dv / d p1
    ud = u + (u * radial + p1 * two_uv + p2 * tu)
    vd = v + (v * radial + p2 * two_uv + p1 * tv)
    if not jac:
        return ud, vd, None, None
    s = 1.0 + radial
    g2 = 2.0 * (k1 + 2.0 * k2 * r2)
    two_p1 = 2.0 * p1
    two_p2 = 2.0 * p2
    J = (s + g2 * u2 + two_p1 * v + 3.0 * two_p2 * u,
         g2 * uv + two_p1 * u + two_p2 * v,
         s + g2 * v2 + two_p2 * u + 3.0 * two_p1 * v)
    E = [(u * r2, v * r2), (u * r4, v * r4), (two_uv, tv), (tu, two_uv)]
    return ud, vd, J, E


def _distortion_full_opencv(e, u, v, jac):
    k1, k2, p1, p2, k3, k4, k5, k6 = e
    u2 = u * u
    uv = u * v
    v2 = v * v
    r2 = u2 + v2
    r4 = r2 * r2
    r6 = r4 * r2
    num = 1.0 + k1 * r2 + k2 * r4 + k3 * r6
    den = 1.0 + k4 * r2 + k5 * r4 + k6 * r6
    R = num / den
    two_uv = 2.0 * uv
    tu = r2 + 2.0 * u2
    tv = r2 + 2.0 * v2
    # COLMAP: du = u R + ... - u, ud = u + du; the same up to rounding of u
    ud = u * R + p1 * two_uv + p2 * tu
    vd = v * R + p2 * two_uv + p1 * tv
    if not jac:
        return ud, vd, None, None
    inv_den = 1.0 / den
    # dR/dr2 = (num' - R den') / den
    d_num = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4
    d_den = k4 + 2.0 * k5 * r2 + 3.0 * k6 * r4
    g2 = 2.0 * (d_num - R * d_den) * inv_den
    two_p1 = 2.0 * p1
    two_p2 = 2.0 * p2
    J = (R + g2 * u2 + two_p1 * v + 3.0 * two_p2 * u,
         g2 * uv + two_p1 * u + two_p2 * v,
         R + g2 * v2 + two_p2 * u + 3.0 * two_p1 * v)
    a = u * inv_den                           # d ud / d num
    b = v * inv_den
    aR = -(a * R)                             # d ud / d den
    bR = -(b * R)
    E = [(a * r2, b * r2), (a * r4, b * r4), (two_uv, tv), (tu, two_uv), (a * r6, b * r6),
         (aR * r2, bR * r2), (aR * r4, bR * r4), (aR * r6, bR * r6)]
    return ud, vd, J, E


_DISTORTIONS = {
    "SIMPLE_PINHOLE": _distortion_none,
    "PINHOLE": _distortion_none,
    "SIMPLE_RADIAL": _distortion_simple_radial,
    "RADIAL": _distortion_radial,
    "OPENCV": _distortion_opencv,
    "FULL_OPENCV": _distortion_full_opencv,
}


# ----------------------------------------------------------------------------------------
# evaluation

def _as_points(a, width: int, what: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != width:
        raise ValueError(f"{what} must have shape (n, {width}), got {a.shape}")
    return a


def _as_params(info: CameraModelInfo, params, n: int) -> np.ndarray:
    p = np.asarray(params, dtype=np.float64)
    P = info.num_params
    if not ((p.ndim == 1 and p.shape[0] == P) or (p.ndim == 2 and p.shape == (n, P))):
        raise ValueError(f"{info.name} takes {P} parameters ({', '.join(info.params)}): params "
                         f"must have shape ({P},) or ({n}, {P}), got {p.shape}")
    return p


def _evaluate(info: CameraModelInfo, p: np.ndarray, u: np.ndarray, v: np.ndarray, jac: bool):
    """Pixels xy (n, 2) of normalised (u, v); with jac also the components
    (a00, a01, a10, a11) of d xy / d uv (arrays or scalars) and d xy / d params (n, 2, P)."""
    cols = [p[..., i] for i in range(info.num_params)]
    if len(info.focal_length_idxs) == 1:
        fx = fy = cols[0]
        cx, cy = cols[1], cols[2]
        first_extra = 3
    else:
        fx, fy, cx, cy = cols[:4]
        first_extra = 4
    ud, vd, J, E = _DISTORTIONS[info.name](cols[first_extra:], u, v, jac)
    n = u.shape[0]
    xy = np.empty((n, 2))
    xy[:, 0] = fx * ud + cx
    xy[:, 1] = fy * vd + cy
    if not jac:
        return xy, None, None
    if J is None:
        a = (fx, 0.0, 0.0, fy)
    else:
        j00, j01, j11 = J
        a = (fx * j00, fx * j01, fy * j01, fy * j11)
    dp = np.zeros((n, 2, info.num_params))
    if first_extra == 3:
        dp[:, 0, 0] = ud
        dp[:, 1, 0] = vd
    else:
        dp[:, 0, 0] = ud
        dp[:, 1, 1] = vd
    dp[:, 0, first_extra - 2] = 1.0
    dp[:, 1, first_extra - 1] = 1.0
    for j, (du_dk, dv_dk) in enumerate(E):
        dp[:, 0, first_extra + j] = fx * du_dk
        dp[:, 1, first_extra + j] = fy * dv_dk
    return xy, a, dp


def _normalise(xyz: np.ndarray):
    """u = x / z, v = y / z, with NaN where COLMAP refuses to project (z < eps, or z NaN);
    also returns the mask of those points (or None if there are none)."""
    z = xyz[:, 2]
    bad = ~(z >= _EPS)
    if bad.any():
        z = np.where(bad, np.nan, z)
    else:
        bad = None
    return xyz[:, 0] / z, xyz[:, 1] / z, z, bad


def project(model, params, xyz_cam) -> np.ndarray:
    """Pixel coordinates (n, 2) of points ``xyz_cam`` (n, 3) given in the camera frame
    (camera looks along +z), as COLMAP's ``ImgFromCam``.

    ``params``: the model's parameters in COLMAP order, (P,) or one row per point (n, P).
    Points with z < machine epsilon (behind or on the camera's plane), for which COLMAP
    returns no projection, give NaN. No other check (COLMAP does none either): points far
    outside the image or beyond the distortion's fold-over are projected as the formula
    says. ValueError for an unsupported or unknown model or for wrong shapes."""
    info = _supported_info(model)
    xyz = _as_points(xyz_cam, 3, "xyz_cam")
    p = _as_params(info, params, xyz.shape[0])
    u, v, _, _ = _normalise(xyz)
    return _evaluate(info, p, u, v, False)[0]


def project_normalised(model, params, uv) -> np.ndarray:
    """Pixel coordinates (n, 2) of normalised image coordinates ``uv`` (n, 2) = (x/z, y/z):
    distortion, then focal length(s) and principal point. ``params`` (P,) or (n, P) in
    COLMAP order."""
    info = _supported_info(model)
    uv = _as_points(uv, 2, "uv")
    p = _as_params(info, params, uv.shape[0])
    return _evaluate(info, p, uv[:, 0], uv[:, 1], False)[0]


def projection_jacobians(model, params, uv):
    """Pixels and analytic derivatives for normalised coordinates ``uv`` (n, 2).

    Returns ``(xy, d_xy_d_uv, d_xy_d_params)``: pixels (n, 2); d xy / d (u, v) (n, 2, 2)
    (row: x or y, column: u or v), in pixels per normalised unit; d xy / d params
    (n, 2, P), columns in COLMAP's parameter order. ``params`` (P,) or (n, P)."""
    info = _supported_info(model)
    uv = _as_points(uv, 2, "uv")
    p = _as_params(info, params, uv.shape[0])
    xy, a, dp = _evaluate(info, p, uv[:, 0], uv[:, 1], True)
    d_uv = np.empty((uv.shape[0], 2, 2))
    d_uv[:, 0, 0], d_uv[:, 0, 1], d_uv[:, 1, 0], d_uv[:, 1, 1] = a
    return xy, d_uv, dp


def camera_point_jacobian(model, params, xyz_cam):
    """Pixels and analytic derivatives for points ``xyz_cam`` (n, 3) in the camera frame.

    Returns ``(xy, d_xy_d_xyz, d_xy_d_params)``: pixels (n, 2) as :func:`project`;
    d xy / d (x, y, z) (n, 2, 3), pixels per unit of the camera-frame coordinates, by the
    chain rule through u = x/z, v = y/z; d xy / d params (n, 2, P) in COLMAP's order.
    Rows of points that COLMAP does not project (z < machine epsilon) are NaN in all
    three arrays."""
    info = _supported_info(model)
    xyz = _as_points(xyz_cam, 3, "xyz_cam")
    p = _as_params(info, params, xyz.shape[0])
    u, v, z, bad = _normalise(xyz)
    xy, (a00, a01, a10, a11), dp = _evaluate(info, p, u, v, True)
    inv_z = 1.0 / z
    d_xyz = np.empty((xyz.shape[0], 2, 3))
    for row, (ax, ay) in enumerate(((a00, a01), (a10, a11))):
        bx = ax * inv_z                         # d/dx = (d/du) / z
        by = ay * inv_z                         # d/dy = (d/dv) / z
        d_xyz[:, row, 0] = bx
        d_xyz[:, row, 1] = by
        d_xyz[:, row, 2] = -(bx * u + by * v)   # d/dz = -(u d/du + v d/dv) / z
    if bad is not None:
        dp[bad] = np.nan
    return xy, d_xyz, dp
