"""The records of a structure-from-motion reconstruction (a COLMAP sparse model) as
:class:`snoop.models.sfm.SfMModel` adjusts it.

Conventions (COLMAP's own, kept so that a cleaned model is written back unchanged in
everything but the eliminations):

* an image's pose is ``cam_from_world``: X_cam = R(q) X + t, q = (qw, qx, qy, qz) a unit
  quaternion (Hamilton, COLMAP's order in its files), t in the model's length unit;
  the camera looks along +z;
* image coordinates in **pixels**, x to the right, y downwards, the centre of the
  upper-left pixel at (0.5, 0.5);
* a camera is one set of intrinsics shared by its images, ``params`` in COLMAP's order
  for its model (:mod:`snoop.geometry.colmap_cameras`);
* ids are COLMAP's integers; an image is named by its file name in listings;
* an observation (image point) is a 2-D measurement of one image that belongs to the
  track of one 3-D point (``point3D_id`` >= 0). A 2-D point with POINT3D_ID -1 is kept
  for writing back but is not an observation.

Eliminations are made on a copy (:meth:`SfMCase.apply`, :meth:`SfMCase.revert`): the
observation's flag in ``removed`` is set; the arrays are shared.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from snoop.problem import Elimination, ObservationKind


class SfMKind(ObservationKind):
    """The observations of a structure-from-motion block."""

    IMAGE_POINT = ("image-point", 2, "image {group} point {point} {component}")   # measured x, y (px); point: the point3D id


@dataclass
class SfMCamera:
    """A COLMAP camera: ``model`` (its name, e.g. "OPENCV"), image size in pixels and
    ``params`` in COLMAP's order; ``source``: (file, line or byte offset) where it was read."""

    id: int
    model: str
    width: int
    height: int
    params: np.ndarray
    source: tuple = ("", None)


@dataclass
class SfMImage:
    """A COLMAP image: its pose cam_from_world (``qvec`` = (qw, qx, qy, qz), ``tvec``),
    its camera and its 2-D points (``xy`` (k, 2) px and ``point3d_ids`` (k,), -1 where a
    2-D point belongs to no 3-D point), as in the file."""

    id: int
    name: str
    camera_id: int
    qvec: np.ndarray
    tvec: np.ndarray
    xy: np.ndarray
    point3d_ids: np.ndarray
    source: tuple = ("", None)


@dataclass
class SfMCase:
    """A COLMAP sparse model as a case.

    ``points``: the 3-D points (``point_ids`` (P,), ``xyz`` (P, 3), ``rgb`` (P, 3) uint8,
    ``point_errors`` (P,) COLMAP's mean reprojection error, px); the tracks are given by
    the images' 2-D points. ``observations`` are the image points that belong to a 3-D
    point, as flat arrays in a fixed order (by image id, then 2-D point index):
    ``obs_image`` (image id), ``obs_point2d`` (index into that image's 2-D points),
    ``obs_point3d`` (point3D id), ``obs_xy`` (n, 2) px. ``removed`` (n,) bool marks the
    observations screening eliminated.

    ``rigs`` and ``frames`` are kept as read (COLMAP 3.12 and later; raw records that
    the writer writes back); ``format`` is "text" or "binary" (as read), ``model_dir``
    the directory the model files are in.
    """

    name: str
    directory: Path
    model_dir: Path
    format: str
    cameras: dict
    images: dict
    point_ids: np.ndarray
    xyz: np.ndarray
    rgb: np.ndarray
    point_errors: np.ndarray
    obs_image: np.ndarray
    obs_point2d: np.ndarray
    obs_point3d: np.ndarray
    obs_xy: np.ndarray
    removed: np.ndarray
    image_sigma_px: float = 1.0              # a priori sigma of an image coordinate, px
    refine_principal_point: bool = False     # COLMAP's default: the principal point is held
    refine_intrinsics: bool = True           # focal length(s) and distortion estimated
    # parameter names held in every camera that has them; None: the default, FULL_OPENCV's
    # rational denominator k4 k5 k6 (with them free, k1-k6 are not determined: a datum defect)
    held_params: tuple | None = None
    gauge_images: tuple = ()                 # image ids that hold the datum (empty: the default)
    rigs: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    description: str = ""
    warnings: list = field(default_factory=list)
    model_type: str = "sfm"
    # the screening's test unless one is chosen (ScreenSettings.test None): Pope's tau, with
    # the a posteriori sigma0, as the a priori sigma of a matched feature is a convention
    default_test: str = "tau"

    @property
    def sigma0(self) -> float:
        """A priori sigma of unit weight, px: that of one image coordinate."""
        return self.image_sigma_px

    @property
    def image_names(self) -> dict:
        return {i: im.name for i, im in self.images.items()}

    # -- edits ----------------------------------------------------------------------
    def observation_index(self, image_name: str, point3d: str) -> np.ndarray:
        """The observations (indices) of 3-D point ``point3d`` (its id as a string) in the
        image named ``image_name``."""
        index = self.__dict__.get("_obs_index")
        if index is None or index[0] is not self.obs_image:
            names = self.image_names
            table = {}
            for k, (i, p) in enumerate(zip(self.obs_image.tolist(), self.obs_point3d.tolist())):
                table.setdefault((names[i], str(p)), []).append(k)
            index = self.__dict__["_obs_index"] = (self.obs_image, table)
        return np.asarray(index[1].get((str(image_name), str(point3d)), []), np.int64)

    def apply(self, e: Elimination) -> tuple["SfMCase", Elimination]:
        """A new case with the image point of ``e`` removed (it stays listed with its
        discrepancy). Returns the case and ``e``."""
        return self._change(e, undo=False), e

    def revert(self, e: Elimination) -> "SfMCase":
        """A new case with ``e`` undone."""
        return self._change(e, undo=True)

    def _change(self, e: Elimination, undo: bool) -> "SfMCase":
        if str(e.kind) != SfMKind.IMAGE_POINT:
            raise ValueError(f"structure from motion: cannot eliminate {e.kind!r}")
        k = self.observation_index(e.group, e.point)
        if not len(k):
            raise ValueError(f"image {e.group} has no point3D {e.point}")
        new = copy.copy(self)
        new.removed = self.removed.copy()
        new.removed[k] = not undo
        return new
