"""DGAP's tables (seed 000, section 15): units, EO parameterisations, AP set types,
control support keywords. Facts of the file format, shared by the reader, the bundle
model and the listing."""
from __future__ import annotations

import math

ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0, "gon": math.pi / 200.0}
LENGTH_UNITS = {"um": 1e-6, "mm": 1e-3, "cm": 1e-2, "m": 1.0}
EO_TYPES = {
    # keyword: (number of rotation parameters, parameter names in file order, description)
    "ext-ori-opk-fix": (3, ("omega", "phi", "kappa"), "omega-phi-kappa, fixed axes"),
    "ext-ori-opk-rot": (3, ("omega", "phi", "kappa"), "omega-phi-kappa, rotated"),
    "ext-ori-pok-rot": (3, ("phi", "omega", "kappa"), "phi-omega-kappa, rotated"),
    "ext-ori-australis": (3, ("alpha", "nu", "kappa"), "azimuth-elevation-roll, Australis"),
    "ext-ori-quaternion": (4, ("q0", "q1", "q2", "q3"), "Hamilton quaternion"),
}
# additional parameter sets (table 15.21): keyword -> parameter names (in file order)
AP_TYPES = {
    "inner-or": ("dxp", "dyp", "dc"),
    "radial-dist": ("K1", "K2", "K3"),
    "decentering-dist": ("P1", "P2"),
    "in-plane": tuple(f"a{k}" for k in range(1, 13)),
    "out-of-plane": ("a13", "a14", "a15"),
    "p12": tuple(f"b{k}" for k in range(1, 13)),
    "p44": tuple(f"a{k}" for k in range(1, 45)),
    "gap": ("dxp", "dyp", "dc", "sx", "a", "K1", "K2", "K3", "P1", "P2"),
    "australis": ("dxp", "dyp", "dc", "K1", "K2", "K3", "P1", "P2", "b1", "b2"),
    # snoop's extension: the Brown camera as DBAT, Australis and PhotoModeler use it
    # (docs/closerange.md): corrections dxp, dyp, dc of the camera file's interior
    # orientation (m) and the lens terms with Brown's sign, corrected = measured + terms,
    # around the estimated principal point (K1 m^-2, K2 m^-4, K3 m^-6, P1 P2 m^-1)
    "brown": ("dxp", "dyp", "dc", "K1", "K2", "K3", "P1", "P2", "aspect", "skew"),
}
AP_WITH_BASE = ("p12", "p44")
AP_DERIVS = ("image-coords", "image-coords-plus-aps", "collinear-equation")
CS_TYPES = ("in", "co", "ch")
CS_COMPONENTS = {"xyz": (0, 1, 2), "xy": (0, 1), "z": (2,), "x": (0,), "y": (1,)}
