"""The records of a close-range project (DBAT, PhotoModeler) as read from its files.

Conventions (those of the files, DBAT's):

* image measurements in **pixels**: column ``col`` to the right, ``row`` downwards,
  origin at the top-left of the image; their sigmas in pixels;
* the camera as DBAT prints it: camera constant ``cc``, principal point ``px``, ``py``
  in mm from the top-left corner (``py`` downwards), K1..K3 (mm^-2, mm^-4, mm^-6),
  P1, P2 (mm^-1), ``aspect`` (DBAT's "as": the pixel width is s (1 + as)), ``skew``;
  the pixel size ``s`` is square, from the sensor height: s = height_mm / height_px;
* object coordinates in metres; exterior orientation X0, Y0, Z0 in metres and omega,
  phi, kappa in radians with R = Rx(omega) Ry(phi) Rz(kappa) (DGAP's
  ``ext-ori-opk-rot``); (u, v, w) = R' (X - X0), camera looking along -w;
* sigmas: 0 means fixed, None means free (no observation).

The readers are :mod:`snoop.io.photomodeler` and :mod:`snoop.io.dbat`; the conversion
to a bundle case and the case file are in :mod:`snoop.io.closerange`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from snoop.geometry.brown import dbat_camera

#: DBAT's camera parameter names (report and XML) -> :data:`snoop.geometry.brown.PARAMETERS`
DBAT_PARAMETERS = {"cc": "c", "px": "xp", "py": "yp", "K1": "K1", "K2": "K2", "K3": "K3", "P1": "P1",
                   "P2": "P2", "as": "aspect", "sk": "skew"}


# -- records --------------------------------------------------------------------------------
@dataclass
class CRCamera:
    """A camera: DBAT's interior orientation (see the module docstring) and which of its
    parameters the adjustment estimates (``estimate``: a set of DBAT names, cc px py as
    sk K1 K2 K3 P1 P2)."""

    id: str
    name: str
    image_size: tuple             # (width, height) in pixels
    pixel_size: float             # s in mm (square; x scaled by 1 + aspect)
    cc: float
    px: float
    py: float
    K: tuple = (0.0, 0.0, 0.0)
    P: tuple = (0.0, 0.0)
    aspect: float = 0.0
    skew: float = 0.0
    estimate: set = field(default_factory=set)
    focal: float | None = None    # nominal (EXIF) focal length, mm: DBAT's default cc
    unit: str = "mm"
    file: str = ""
    line: int | None = None

    def brown(self):
        """The camera as a :class:`snoop.geometry.brown.BrownCamera` (mm, image system
        x right / y up: yp = -py)."""
        return dbat_camera(self.cc, self.px, self.py, self.K, self.P, self.aspect, self.skew)

    def values(self) -> dict:
        return {"cc": self.cc, "px": self.px, "py": self.py, "K1": self.K[0], "K2": self.K[1], "K3": self.K[2],
                "P1": self.P[0], "P2": self.P[1], "as": self.aspect, "sk": self.skew}


@dataclass
class CRPhoto:
    """An image: its camera, file name and, when the project gives one, the initial
    exterior orientation ``eo`` = (X0, Y0, Z0 in m, omega, phi, kappa in rad).
    ``fixed``: the six flags of the datum (True = not estimated)."""

    id: str
    camera: str
    path: str = ""
    eo: np.ndarray | None = None
    fixed: tuple = (False,) * 6
    file: str = ""
    line: int | None = None


@dataclass
class CRMark:
    """One image measurement: ``col``, ``row`` and the sigmas ``sx``, ``sy`` in pixels."""

    image: str
    point: str
    col: float
    row: float
    sx: float
    sy: float
    file: str = ""
    line: int | None = None


@dataclass
class CRPoint:
    """An object point: coordinates (m), sigmas (m; 0 = fixed coordinate, None = no
    observation: a new point, or a check point), ``label``, ``check`` (compared only)."""

    id: str
    xyz: np.ndarray
    sigma: tuple | None = None
    label: str = ""
    check: bool = False
    file: str = ""
    line: int | None = None

    @property
    def is_control(self) -> bool:
        return self.sigma is not None and not self.check


@dataclass
class CloseRangeProject:
    """A close-range project as read from its files (see the module docstring).

    ``points``: control and check points (from the control files) and the object
    points the project gives approximations for (``approximations``); ``marks``: all
    image measurements. ``source``: what the writer needs to write the project back in
    its own format."""

    name: str
    format: str                     # "photomodeler" or "dbat"
    cameras: dict
    photos: dict
    marks: list
    control: dict                   # id -> CRPoint (control and check points)
    approximations: dict = field(default_factory=dict)    # id -> xyz (m), approximate
    min_rays: int = 2
    sigma0_prior: float = 1.0       # a priori sigma of unit weight, relative to the given sigmas (DBAT: 1)
    warnings: list = field(default_factory=list)
    source: dict = field(default_factory=dict)
    files: list = field(default_factory=list)             # paths read

    @property
    def control_points(self) -> dict:
        return {k: p for k, p in self.control.items() if not p.check}

    @property
    def check_points(self) -> dict:
        return {k: p for k, p in self.control.items() if p.check}

    def rays(self) -> dict:
        """Number of images that measure each point."""
        out: dict = {}
        for m in self.marks:
            out[m.point] = out.get(m.point, 0) + 1
        return out


