"""The Brown lens model as DBAT, Australis and PhotoModeler use it ("backward" model).

Everything here is in one *image system*: x to the right, y **up**, in the camera's
length unit (mm in DBAT's reports, pixels or metres elsewhere); the principal point
(xp, yp) is given in the same system. The *measured* coordinates are corrected:

    a  = (1 + aspect) (x - xp)               (aspect scales x about the principal point)
    b  = y - yp
    r2 = a^2 + b^2
    D  = K1 r2 + K2 r2^2 + K3 r2^3
    xd = a (1 + D) + P1 (r2 + 2 a^2) + 2 P2 a b
    yd = b (1 + D) + 2 P1 a b + P2 (r2 + 2 b^2)
    xc = xd + skew yd,   yc = yd

so the distortion centre is the (estimated) principal point and moves with it. The
corrected point is compared with the pinhole projection of the object point,

    x_proj = -c u / w,   y_proj = -c v / w,   (u, v, w) = R' (X - X0),

(the camera looks along -w), and the residual is v = projected - corrected, in the
camera's unit (DBAT's residual; weights from the measuring sigma in the same unit).
K1, K2, K3 multiply r^2, r^4, r^6 (unit^-2, ^-4, ^-6; DBAT's report labels them
"mm^(-3)", "mm^(-5)", "mm^(-7)", the numbers are the same), P1, P2 are in unit^-1,
aspect and skew dimensionless. These are DBAT's conventions exactly: with them a
reference adjustment reproduces DBAT's published camcal calibration to every printed
digit (docs/closerange.md).

DBAT's pixel coordinates (column, row; origin at the top-left pixel, rows downwards)
enter this system as x = col * s, y = -row * s with s DBAT's (square) pixel size, and
DBAT's principal point (px, py), printed from the top-left corner with py downwards,
is (xp, yp) = (px, -py): see :func:`from_dbat_pixels`. DBAT's pixel width is
s (1 + aspect). Any other origin of the image system works as well (the principal
point is then given in it): the model depends on x - xp and y - yp only.

All functions are vectorised over points and differentiable: derivatives are returned
with respect to every camera parameter in the order :data:`PARAMETERS`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: camera parameters, the column order of every derivative array
PARAMETERS = ("c", "xp", "yp", "K1", "K2", "K3", "P1", "P2", "aspect", "skew")
#: the power of the length unit of each parameter (for a change of unit)
UNIT_POWER = {"c": 1, "xp": 1, "yp": 1, "K1": -2, "K2": -4, "K3": -6, "P1": -1, "P2": -1,
              "aspect": 0, "skew": 0}


@dataclass(frozen=True)
class BrownCamera:
    """Interior orientation with the Brown lens model, lengths in one unit (see the
    module docstring): camera constant ``c`` (> 0), principal point ``xp``, ``yp``,
    radial ``K`` = (K1, K2, K3), tangential ``P`` = (P1, P2), ``aspect`` and ``skew``."""

    c: float
    xp: float = 0.0
    yp: float = 0.0
    K: tuple = (0.0, 0.0, 0.0)
    P: tuple = (0.0, 0.0)
    aspect: float = 0.0
    skew: float = 0.0

    def __post_init__(self):
        k = tuple(float(v) for v in self.K) + (0.0,) * (3 - len(self.K))
        p = tuple(float(v) for v in self.P) + (0.0,) * (2 - len(self.P))
        if len(k) != 3 or len(p) != 2:
            raise ValueError(f"BrownCamera: at most 3 K and 2 P terms (got {len(self.K)} and {len(self.P)})")
        object.__setattr__(self, "K", k)
        object.__setattr__(self, "P", p)

    def vector(self) -> np.ndarray:
        """The parameters in :data:`PARAMETERS` order."""
        return np.array([self.c, self.xp, self.yp, *self.K, *self.P, self.aspect, self.skew], dtype=float)

    @classmethod
    def from_vector(cls, values) -> "BrownCamera":
        v = [float(t) for t in np.asarray(values, dtype=float).ravel()]
        if len(v) != len(PARAMETERS):
            raise ValueError(f"want {len(PARAMETERS)} values ({', '.join(PARAMETERS)}), got {len(v)}")
        return cls(v[0], v[1], v[2], tuple(v[3:6]), tuple(v[6:8]), v[8], v[9])

    def in_unit(self, factor: float) -> "BrownCamera":
        """The same camera in another length unit, new = factor * old (e.g. mm -> m:
        factor 1e-3; K1 is then multiplied by factor^-2, and so on)."""
        v = self.vector() * np.array([factor ** UNIT_POWER[n] for n in PARAMETERS])
        return BrownCamera.from_vector(v)

    def with_values(self, **values) -> "BrownCamera":
        """A copy with some parameters changed by name (K1.. and P1.. accepted)."""
        v = dict(zip(PARAMETERS, self.vector()))
        for name, val in values.items():
            if name not in v:
                raise KeyError(f"unknown camera parameter {name!r} (known: {', '.join(PARAMETERS)})")
            v[name] = float(val)
        return BrownCamera.from_vector([v[n] for n in PARAMETERS])


@dataclass
class Correction:
    """Corrected coordinates and their derivatives.

    ``x``, ``y``: (m,) corrected coordinates; ``d_params``: (m, 2, 10) d(xc, yc) /
    d(parameters) in :data:`PARAMETERS` order (the column of c is zero: the correction
    does not depend on it); ``d_xy``: (m, 2, 2) d(xc, yc) / d(x, y) of the measured
    coordinates."""

    x: np.ndarray
    y: np.ndarray
    d_params: np.ndarray = field(repr=False)
    d_xy: np.ndarray = field(repr=False)


def correct(x, y, camera: BrownCamera) -> Correction:
    """Correct measured image coordinates ``x``, ``y`` (image system, camera unit) for
    the lens distortion of ``camera``: the formulas of the module docstring."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    k1, k2, k3 = camera.K
    p1, p2 = camera.P
    s, sk = camera.aspect, camera.skew
    dx = x - camera.xp
    a = (1.0 + s) * dx
    b = y - camera.yp
    r2 = a * a + b * b
    d = r2 * (k1 + r2 * (k2 + r2 * k3))
    dd = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3)         # dD / d r2
    xd = a * (1.0 + d) + p1 * (r2 + 2.0 * a * a) + 2.0 * p2 * a * b
    yd = b * (1.0 + d) + 2.0 * p1 * a * b + p2 * (r2 + 2.0 * b * b)
    # d(xd, yd) / d(a, b)
    xa = 1.0 + d + 2.0 * a * a * dd + 6.0 * p1 * a + 2.0 * p2 * b
    xb = 2.0 * a * b * dd + 2.0 * p1 * b + 2.0 * p2 * a
    ya = 2.0 * a * b * dd + 2.0 * p1 * b + 2.0 * p2 * a
    yb = 1.0 + d + 2.0 * b * b * dd + 2.0 * p1 * a + 6.0 * p2 * b
    m = a.shape
    zero = np.zeros(m)
    # columns: c, xp, yp, K1, K2, K3, P1, P2, aspect, skew (d a/d xp = -(1 + aspect),
    # d a/d aspect = x - xp)
    q = 1.0 + s
    gx = [zero, -q * xa, -xb, a * r2, a * r2 * r2, a * r2 ** 3, r2 + 2.0 * a * a, 2.0 * a * b, xa * dx, zero]
    gy = [zero, -q * ya, -yb, b * r2, b * r2 * r2, b * r2 ** 3, 2.0 * a * b, r2 + 2.0 * b * b, ya * dx, zero]
    gx = np.stack(gx, axis=-1)
    gy = np.stack(gy, axis=-1)
    jac = np.empty(m + (2, len(PARAMETERS)))
    jac[..., 0, :] = gx + sk * gy
    jac[..., 1, :] = gy
    jac[..., 0, 9] = yd
    dxy = np.empty(m + (2, 2))
    dxy[..., 0, 0] = (xa + sk * ya) * (1.0 + s)
    dxy[..., 0, 1] = xb + sk * yb
    dxy[..., 1, 0] = ya * (1.0 + s)
    dxy[..., 1, 1] = yb
    return Correction(xd + sk * yd, yd, jac, dxy)


def distort(xc, yc, camera: BrownCamera, tolerance: float = 1e-12, max_iter: int = 50):
    """Inverse of :func:`correct`: the measured coordinates whose correction is (xc, yc)
    (Newton's method from the undistorted point). Returns (x, y); raises ValueError
    when it does not converge (distortion too strong for the point)."""
    xc = np.asarray(xc, dtype=float)
    yc = np.asarray(yc, dtype=float)
    # start: undo skew, shift and aspect without distortion
    yy = yc + camera.yp
    xx = (xc - camera.skew * yc) / (1.0 + camera.aspect) + camera.xp
    scale = max(1.0, float(np.max(np.abs(np.concatenate([xc.ravel(), yc.ravel()])), initial=0.0)))
    for _ in range(max_iter):
        cor = correct(xx, yy, camera)
        rx, ry = cor.x - xc, cor.y - yc
        if np.all(np.abs(rx) <= tolerance * scale) and np.all(np.abs(ry) <= tolerance * scale):
            return xx, yy
        j = cor.d_xy
        det = j[..., 0, 0] * j[..., 1, 1] - j[..., 0, 1] * j[..., 1, 0]
        xx = xx - (j[..., 1, 1] * rx - j[..., 0, 1] * ry) / det
        yy = yy - (-j[..., 1, 0] * rx + j[..., 0, 0] * ry) / det
    raise ValueError("brown.distort: no convergence (the distortion is not invertible there)")


@dataclass
class Residuals:
    """Residuals v = projected - corrected (camera unit) and their derivatives.

    ``v``: (m, 2); ``d_params``: (m, 2, 10) d v / d(camera parameters) in
    :data:`PARAMETERS` order; ``d_uvw``: (m, 2, 3) d v / d(u, v, w) (chain with
    d(u, v, w)/d(X, X0, angles) for the object point and the exterior orientation);
    ``d_xy``: (m, 2, 2) d v / d(measured x, y), for propagating the measuring error."""

    v: np.ndarray
    d_params: np.ndarray = field(repr=False)
    d_uvw: np.ndarray = field(repr=False)
    d_xy: np.ndarray = field(repr=False)


def residuals(x, y, camera: BrownCamera, uvw) -> Residuals:
    """DBAT's image residuals for measured (x, y) and camera-frame vectors ``uvw`` (m, 3),
    (u, v, w) = R' (X - X0): v = (-c u/w - xc, -c v/w - yc) with (xc, yc) = correct(x, y)."""
    uvw = np.asarray(uvw, dtype=float)
    u, v, w = uvw[..., 0], uvw[..., 1], uvw[..., 2]
    c = camera.c
    cor = correct(x, y, camera)
    res = np.stack([-c * u / w - cor.x, -c * v / w - cor.y], axis=-1)
    d_params = -cor.d_params
    d_params[..., 0, 0] = -u / w
    d_params[..., 1, 0] = -v / w
    d_uvw = np.zeros(u.shape + (2, 3))
    d_uvw[..., 0, 0] = -c / w
    d_uvw[..., 0, 2] = c * u / (w * w)
    d_uvw[..., 1, 1] = -c / w
    d_uvw[..., 1, 2] = c * v / (w * w)
    return Residuals(res, d_params, d_uvw, -cor.d_xy)


# -- DBAT's pixel and principal-point conventions -------------------------------------------
def from_dbat_pixels(col, row, pixel_size: float):
    """Image-system coordinates (x right, y up, unit of ``pixel_size``) of DBAT pixel
    coordinates (origin top-left, rows down): x = col * s, y = -row * s."""
    return np.asarray(col, dtype=float) * pixel_size, -np.asarray(row, dtype=float) * pixel_size


def to_dbat_pixels(x, y, pixel_size: float):
    """Inverse of :func:`from_dbat_pixels`: (col, row)."""
    return np.asarray(x, dtype=float) / pixel_size, -np.asarray(y, dtype=float) / pixel_size


def dbat_camera(cc, px, py, K=(0.0, 0.0, 0.0), P=(0.0, 0.0), aspect=0.0, skew=0.0) -> BrownCamera:
    """A :class:`BrownCamera` from DBAT's printed values (cc, px, py in mm with py
    measured downwards from the top-left corner): yp = -py."""
    return BrownCamera(float(cc), float(px), -float(py), tuple(K), tuple(P), float(aspect), float(skew))


def dbat_values(camera: BrownCamera) -> dict:
    """DBAT's printed values of a camera in the image system (inverse of
    :func:`dbat_camera`): cc, px, py (downwards), K1..K3, P1, P2, as, sk."""
    return {"cc": camera.c, "px": camera.xp, "py": -camera.yp, "K1": camera.K[0], "K2": camera.K[1],
            "K3": camera.K[2], "P1": camera.P[0], "P2": camera.P[1], "as": camera.aspect, "sk": camera.skew}


__all__ = ["PARAMETERS", "UNIT_POWER", "BrownCamera", "Correction", "Residuals", "correct", "distort", "residuals",
           "from_dbat_pixels", "to_dbat_pixels", "dbat_camera", "dbat_values"]
