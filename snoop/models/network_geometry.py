"""The plane of a geodetic network as GNU Gama defines it: where its x and y axes point
(``axes-xy``) and the sense of its angles (``angles``), bearings with their
derivatives, polar points, and the wrap of angles to (-pi, pi]. Shared by the
network's functional model (:mod:`snoop.models.network`) and its approximate
coordinates (:mod:`snoop.models.network_approximations`)."""
from __future__ import annotations

import numpy as np

from snoop.data.network import GON

_AXIS = {"n": (1.0, 0.0), "s": (-1.0, 0.0), "e": (0.0, 1.0), "w": (0.0, -1.0)}


def wrap_angle(a):
    """Angle to (-pi, pi]."""
    return -((np.pi - np.asarray(a)) % (2 * np.pi) - np.pi)


class Geometry:
    """Axes orientation and angle sense: bearings and their derivatives."""

    def __init__(self, axes_xy: str = "ne", angles: str = "left-handed"):
        self.axes_xy = axes_xy
        ux, uy = np.array(_AXIS[axes_xy[0]]), np.array(_AXIS[axes_xy[1]])
        self.m = np.column_stack([ux, uy])        # (dN, dE) = m @ (dx, dy)
        self.minv = np.linalg.inv(self.m)
        self.h = -1.0 if angles == "right-handed" else 1.0

    def bearing(self, dx, dy):
        """a and its derivatives d a / d dx, d a / d dy (radians per metre)."""
        dn = self.m[0, 0] * dx + self.m[0, 1] * dy
        de = self.m[1, 0] * dx + self.m[1, 1] * dy
        d2 = dn * dn + de * de
        a = self.h * np.arctan2(de, dn)
        g_n, g_e = -self.h * de / d2, self.h * dn / d2
        return a, g_n * self.m[0, 0] + g_e * self.m[1, 0], g_n * self.m[0, 1] + g_e * self.m[1, 1]

    def polar(self, a, d):
        """(dx, dy) of a point at bearing a (angle sense) and horizontal distance d."""
        beta = self.h * a
        dn, de = d * np.cos(beta), d * np.sin(beta)
        return self.minv @ np.array([dn, de])

    def x_north(self) -> float:
        """Gama's xNorthAngle (radians): converts orientations to Gama's printed ones."""
        val = {"e": 300, "n": 0, "s": 200, "w": 100}[self.axes_xy[0]]
        if self.h < 0:
            val = (400 - val) % 400
        return val * GON
