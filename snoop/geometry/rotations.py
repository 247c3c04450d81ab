"""Rotation matrices of the exterior orientation (seed 000, eq. 10.1-10.5).

R maps image-space directions to object space: (u, v, w) = R' (X - Xo). Angles in
radians; quaternion elements dimensionless (Hamilton, unit norm, eq. 10.6).
"""
from __future__ import annotations

import numpy as np

QUAT = "ext-ori-quaternion"


def rotation_matrix(eo_type: str, a) -> np.ndarray:
    """R for rotation parameters ``a`` (radians; quaternion dimensionless), shape (..., n)
    -> (..., 3, 3). Works for complex arguments (complex-step derivatives)."""
    a = np.asarray(a)
    if eo_type == QUAT:
        q0, q1, q2, q3 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
        rows = [[q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
                [2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1)],
                [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3]]
        return _stack(rows)
    c, s = np.cos(a), np.sin(a)
    if eo_type in ("ext-ori-opk-fix", "ext-ori-opk-rot"):
        co, cp, ck = c[..., 0], c[..., 1], c[..., 2]
        so, sp_, sk = s[..., 0], s[..., 1], s[..., 2]
        # eq. 10.2: R = Rx(omega) Ry(phi) Rz(kappa), rotated axes, counter-clockwise
        rows = [[cp * ck, -cp * sk, sp_],
                [co * sk + so * sp_ * ck, co * ck - so * sp_ * sk, -so * cp],
                [so * sk - co * sp_ * ck, so * ck + co * sp_ * sk, co * cp]]
        r = _stack(rows)
        if eo_type == "ext-ori-opk-fix":        # eq. 10.1 = transpose of 10.2 (fixed axes, clockwise)
            r = np.swapaxes(r, -1, -2)
        return r
    if eo_type == "ext-ori-pok-rot":           # eq. 10.3: R = Ry(phi) Rx(omega) Rz(kappa)
        cp, co, ck = c[..., 0], c[..., 1], c[..., 2]
        sp_, so, sk = s[..., 0], s[..., 1], s[..., 2]
        rows = [[cp * ck + sp_ * so * sk, -cp * sk + sp_ * so * ck, sp_ * co],
                [co * sk, co * ck, -so],
                [-sp_ * ck + cp * so * sk, sp_ * sk + cp * so * ck, cp * co]]
        return _stack(rows)
    if eo_type == "ext-ori-australis":         # eq. 10.4 (azimuth alpha, elevation nu, roll kappa)
        ca, cn, ck = c[..., 0], c[..., 1], c[..., 2]
        sa, sn, sk = s[..., 0], s[..., 1], s[..., 2]
        rows = [[ca * ck + sa * sn * sk, -ca * sk + sa * sn * ck, sa * cn],
                [sa * ck - ca * sn * sk, -sa * sk - ca * sn * ck, -ca * cn],
                [cn * sk, cn * ck, -sn]]
        return _stack(rows)
    raise ValueError(f"unknown EO type {eo_type!r}")


def _stack(rows):
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def rotation_derivatives(eo_type: str, a) -> np.ndarray:
    """dR/da_k for parameters a (m, n): shape (m, n, 3, 3), by complex step (exact to
    rounding: the matrices are analytic in their parameters)."""
    a = np.asarray(a, float)
    m, n = a.shape
    out = np.empty((m, n, 3, 3))
    h = 1e-30
    for k in range(n):
        ac = a.astype(complex)
        ac[:, k] += 1j * h
        out[:, k] = rotation_matrix(eo_type, ac).imag / h
    return out


def angles_from_matrix(eo_type: str, r) -> np.ndarray:
    """Rotation parameters (radians; quaternion) of a rotation matrix, inverse of
    :func:`rotation_matrix` (angles in the principal range)."""
    r = np.asarray(r, float)
    if eo_type == "ext-ori-opk-rot":
        return np.array([np.arctan2(-r[1, 2], r[2, 2]), np.arcsin(np.clip(r[0, 2], -1, 1)),
                         np.arctan2(-r[0, 1], r[0, 0])])
    if eo_type == "ext-ori-opk-fix":
        return angles_from_matrix("ext-ori-opk-rot", r.T)
    if eo_type == "ext-ori-pok-rot":
        return np.array([np.arctan2(r[0, 2], r[2, 2]), np.arcsin(np.clip(-r[1, 2], -1, 1)),
                         np.arctan2(r[1, 0], r[1, 1])])
    if eo_type == "ext-ori-australis":
        return np.array([np.arctan2(r[0, 2], -r[1, 2]), np.arcsin(np.clip(-r[2, 2], -1, 1)),
                         np.arctan2(r[2, 0], r[2, 1])])
    if eo_type == QUAT:
        tr = np.trace(r)
        cand = np.array([tr, r[0, 0], r[1, 1], r[2, 2]])
        k = int(np.argmax(cand))
        if k == 0:
            q0 = 0.5 * np.sqrt(max(1 + tr, 0.0))
            q = [q0, (r[2, 1] - r[1, 2]) / (4 * q0), (r[0, 2] - r[2, 0]) / (4 * q0), (r[1, 0] - r[0, 1]) / (4 * q0)]
        elif k == 1:
            q1 = 0.5 * np.sqrt(max(1 + r[0, 0] - r[1, 1] - r[2, 2], 0.0))
            q = [(r[2, 1] - r[1, 2]) / (4 * q1), q1, (r[0, 1] + r[1, 0]) / (4 * q1), (r[0, 2] + r[2, 0]) / (4 * q1)]
        elif k == 2:
            q2 = 0.5 * np.sqrt(max(1 - r[0, 0] + r[1, 1] - r[2, 2], 0.0))
            q = [(r[0, 2] - r[2, 0]) / (4 * q2), (r[0, 1] + r[1, 0]) / (4 * q2), q2, (r[1, 2] + r[2, 1]) / (4 * q2)]
        else:
            q3 = 0.5 * np.sqrt(max(1 - r[0, 0] - r[1, 1] + r[2, 2], 0.0))
            q = [(r[1, 0] - r[0, 1]) / (4 * q3), (r[0, 2] + r[2, 0]) / (4 * q3), (r[1, 2] + r[2, 1]) / (4 * q3), q3]
        q = np.array(q)
        return q if q[0] >= 0 else -q
    raise ValueError(f"unknown EO type {eo_type!r}")
