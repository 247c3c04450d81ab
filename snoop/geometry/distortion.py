"""Additional parameters of the image geometry (seed 000, chapter 11): the partial
derivatives of the corrections dx, dy with respect to the parameters of one AP set.

Every AP set of DGAP is linear in its parameters, dx = fx @ values, dy = fy @ values,
evaluated at reduced image coordinates (x - xp, y - yp, -c) in metres.
"""
from __future__ import annotations

import numpy as np


def ap_basis(ap_type: str, xb, yb, zb, base=None):
    """Partial derivatives (fx, fy), each (m, n_par), of dx, dy w.r.t. the parameters of
    one AP set at reduced image coordinates xb, yb, zb = -c (metres); dx = fx @ values."""
    dtype = np.result_type(xb, yb, zb, float)          # complex for ap_gradient's complex step
    xb, yb, zb = np.asarray(xb, dtype), np.asarray(yb, dtype), np.asarray(zb, dtype)
    one, zero = np.ones_like(xb), np.zeros_like(xb)
    r2 = xb * xb + yb * yb
    sx, sy = xb / zb, yb / zb
    if ap_type == "inner-or":
        cols = [(one, zero), (zero, one), (-sx, -sy)]
    elif ap_type == "radial-dist":
        cols = [(xb * r2, yb * r2), (xb * r2 ** 2, yb * r2 ** 2), (xb * r2 ** 3, yb * r2 ** 3)]
    elif ap_type == "decentering-dist":
        cols = [(3 * xb ** 2 + yb ** 2, 2 * xb * yb), (2 * xb * yb, 3 * yb ** 2 + xb ** 2)]
    elif ap_type == "in-plane":
        x2y2 = xb ** 2 * yb ** 2
        cols = [(xb, zero), (yb, zero), (xb * yb, zero), (yb ** 2, zero), (xb ** 2 * yb, zero),
                (xb * yb ** 2, zero), (x2y2, zero), (zero, xb * yb), (zero, xb ** 2), (zero, xb ** 2 * yb),
                (zero, xb * yb ** 2), (zero, x2y2)]
    elif ap_type == "out-of-plane":
        d2, x2y2, d4 = xb ** 2 - yb ** 2, xb ** 2 * yb ** 2, xb ** 4 - yb ** 4
        cols = [(d2 * sx, d2 * sy), (x2y2 * sx, x2y2 * sy), (d4 * sx, d4 * sy)]
    elif ap_type == "p12":
        b2 = base ** 2
        k, l_ = xb ** 2 - 2 / 3 * b2, yb ** 2 - 2 / 3 * b2
        cols = [(xb, -yb), (yb, xb), (-2 * k, xb * yb), (xb * yb, -2 * l_), (l_, zero), (zero, k),
                (xb * l_, zero), (zero, yb * k), (yb * k, zero), (zero, xb * l_), (k * l_, zero), (zero, k * l_)]
    elif ap_type == "p44":
        cols = _p44(xb, yb, base, one, zero)
    elif ap_type in ("gap", "australis"):
        radial = [(xb * r2, yb * r2), (xb * r2 ** 2, yb * r2 ** 2), (xb * r2 ** 3, yb * r2 ** 3)]
        dec = [(r2 + 2 * xb ** 2, 2 * xb * yb), (2 * xb * yb, r2 + 2 * yb ** 2)]
        io = [(one, zero), (zero, one), (-sx, -sy)]
        if ap_type == "gap":
            cols = io + [(-xb, zero), (yb, xb)] + radial + dec
        else:
            cols = io + radial + dec + [(xb, zero), (yb, zero)]
    else:
        raise ValueError(f"unknown AP set type {ap_type!r}")
    fx = np.stack([c[0] for c in cols], axis=-1)
    fy = np.stack([c[1] for c in cols], axis=-1)
    return fx, fy


def ap_gradient(ap_type: str, xb, yb, zb, base, values) -> np.ndarray:
    """(m, 2, 2) derivatives d(dx, dy) / d(xb, yb) of one AP set's corrections with the
    parameter ``values`` at reduced coordinates xb, yb, zb (metres), by complex steps
    (exact to rounding: every basis is a rational function of xb, yb)."""
    xb, yb, zb = np.asarray(xb, float), np.asarray(yb, float), np.asarray(zb, float)
    values = np.asarray(values, float)
    h = 1e-30 * max(1.0, float(np.max(np.abs(np.concatenate([xb.ravel(), yb.ravel()])), initial=0.0)))
    out = np.empty(xb.shape + (2, 2))
    for k, (xs, ys) in enumerate(((xb + 1j * h, yb), (xb, yb + 1j * h))):
        fx, fy = ap_basis(ap_type, xs, ys, zb, base)
        out[..., 0, k] = (fx @ values).imag / h
        out[..., 1, k] = (fy @ values).imag / h
    return out


def _p44(x, y, b, one, zero):
    """Gruen's 44-parameter orthogonal polynomial (eq. 11.8, as printed)."""
    b2, b4 = b * b, b ** 4
    k, l_ = x * x - b2 / 2, y * y - b2 / 2
    p, q = x * x - 17 / 20 * b2, y * y - 17 / 20 * b2
    r = x * x * (x * x - 31 / 28 * b2) + 9 / 70 * b4
    s = y * y * (y * y - 31 / 28 * b2) + 9 / 70 * b4
    xy = x * y
    fx = {1: x, 2: y, 3: xy, 4: l_, 6: -10 / 7 * k, 7: x * p, 8: y * k, 9: x * l_, 10: y * q, 15: r, 16: xy * p,
          17: k * l_, 18: xy * q, 19: s, 25: y * r, 26: x * l_ * p, 27: y * k * q, 28: x * s, 33: l_ * r,
          34: xy * p * q, 35: k * s, 39: y * q * r, 40: x * p * s, 43: r * s}
    fy = {1: -y, 2: x, 3: -10 / 7 * l_, 5: k, 6: xy, 11: x * p, 12: y * k, 13: x * l_, 14: y * q, 20: r,
          21: xy * p, 22: k * l_, 23: xy * q, 24: s, 29: y * r, 30: x * l_ * p, 31: y * k * q, 32: x * s,
          36: l_ * r, 37: xy * p * q, 38: k * s, 41: y * q * r, 42: x * p * s, 44: r * s}
    return [(fx.get(i, zero), fy.get(i, zero)) for i in range(1, 45)]
