"""Synthetic structure-from-motion blocks (numpy only): cameras around an object,
points seen by random subsets of the images that see them, Gaussian noise and planted
outliers, as a :class:`snoop.data.sfm.SfMCase` (COLMAP's conventions). The tests and
``benchmarks/colmap_peer.py`` write them as COLMAP models (:mod:`snoop.io.colmap`), so
that COLMAP (pycolmap) adjusts the same data."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from snoop.data.sfm import SfMCamera, SfMCase, SfMImage
from snoop.geometry import colmap_cameras as cams
from snoop.synthetic import Sample

DEFAULT_PARAMS = {"SIMPLE_PINHOLE": [1000.0, 512.0, 384.0], "PINHOLE": [1000.0, 1005.0, 512.0, 384.0],
                  "SIMPLE_RADIAL": [1000.0, 512.0, 384.0, -0.05], "RADIAL": [1000.0, 512.0, 384.0, -0.05, 0.01],
                  "OPENCV": [1000.0, 1005.0, 512.0, 384.0, -0.05, 0.01, 1e-3, -1e-3],
                  "FULL_OPENCV": [1000.0, 1005.0, 512.0, 384.0, -0.05, 0.01, 1e-3, -1e-3, 1e-3, 0.01, 1e-3, 1e-4]}
WIDTH, HEIGHT = 1024, 768


@dataclass
class SyntheticSfM:
    """A block and what was planted: ``outliers`` (n,) bool over ``case``'s observations,
    ``displacement`` (n,) their lengths (px; 0 for good observations), the true
    observations ``true_xy`` (n, 2) px."""

    case: SfMCase
    outliers: np.ndarray
    displacement: np.ndarray
    true_xy: np.ndarray


def _look_at(centre: np.ndarray, target: np.ndarray, rng) -> np.ndarray:
    """cam_from_world rotation of a camera at ``centre`` looking at ``target`` (+z), with
    a random roll of a few degrees."""
    z = target - centre
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    roll = rng.normal(0, 0.05)
    c, s = np.cos(roll), np.sin(roll)
    x, y = c * x + s * y, -s * x + c * y
    return np.stack([x, y, z])


def _quaternion(r: np.ndarray) -> np.ndarray:
    from snoop.models.sfm import matrix_quaternion
    return matrix_quaternion(r[None])[0]


def sfm_block(num_images: int = 30, num_points: int = 1500, track_length: int = 6, camera_model="SIMPLE_RADIAL",
              noise_px: float = 0.5, outlier_share: float = 0.0, outlier_px=(3.0, 30.0), seed: int = 0,
              cameras_per_block: int = 1, name: str = "synthetic-sfm") -> SyntheticSfM:
    """Images on a ring (radius 4, heights +-0.5) around points in the unit ball, all looking
    at the centre; every point is observed in ``track_length`` of the images that see
    it (chosen at random: the images see each other irregularly), with Gaussian noise
    ``noise_px`` per coordinate and a share ``outlier_share`` of the observations
    displaced by a random vector of length uniform in ``outlier_px``. ``cameras_per_block``
    cameras (intrinsics sets) are shared round-robin by the images; ``camera_model`` may
    also be a list of models, one camera each."""
    rng = np.random.default_rng(seed)
    models = [camera_model] * cameras_per_block if isinstance(camera_model, str) else list(camera_model)
    cameras_per_block = len(models)
    cameras = {}
    for k, name in enumerate(models):
        params = np.asarray(DEFAULT_PARAMS[name], float)
        scale = np.ones(len(params))
        scale[cams.focal_indices(name)] = 1 + 0.01 * k          # the cameras differ in focal length
        cameras[k + 1] = SfMCamera(k + 1, name, WIDTH, HEIGHT, params * scale)
    angle = 2 * np.pi * np.arange(num_images) / num_images + rng.normal(0, 0.02, num_images)
    centres = np.stack([4 * np.cos(angle), 4 * np.sin(angle), rng.uniform(-0.5, 0.5, num_images)], 1)
    rot = np.stack([_look_at(c, rng.normal(0, 0.05, 3), rng) for c in centres])
    tvec = -np.einsum("nij,nj->ni", rot, centres)
    direction = rng.normal(size=(num_points, 3))
    xyz = direction / np.linalg.norm(direction, axis=1, keepdims=True) * rng.uniform(0, 1, (num_points, 1)) ** (1 / 3)
    # which images see each point (in front, inside the image with a margin)
    cam_of_image = (np.arange(num_images) % cameras_per_block) + 1
    pix = np.empty((num_images, num_points, 2))
    for i in range(num_images):
        xc = xyz @ rot[i].T + tvec[i]
        cam = cameras[cam_of_image[i]]
        pix[i] = cams.project(cam.model, cam.params, xc)
    inside = (pix[..., 0] > 20) & (pix[..., 0] < WIDTH - 20) & (pix[..., 1] > 20) & (pix[..., 1] < HEIGHT - 20)
    visible = []
    for p in range(num_points):
        seen = np.flatnonzero(inside[:, p])
        if len(seen) >= 2:
            visible.append((p, np.sort(rng.choice(seen, size=min(track_length, len(seen)), replace=False))))
    point_ids = np.array([p + 1 for p, _ in visible], np.int64)
    obs = sorted((int(i), int(p)) for p, seen in visible for i in seen)
    obs_image = np.array([i + 1 for i, _ in obs], np.int64)
    obs_point = np.array([p + 1 for _, p in obs], np.int64)
    true_xy = np.array([pix[i, p] for i, p in obs]).reshape(-1, 2)
    n = len(obs)
    xy = true_xy + rng.normal(0, noise_px, (n, 2))
    outliers = rng.random(n) < outlier_share
    length = np.where(outliers, rng.uniform(outlier_px[0], outlier_px[1], n), 0.0)
    ang = rng.uniform(0, 2 * np.pi, n)
    xy += np.stack([np.cos(ang), np.sin(ang)], 1) * length[:, None]
    images, obs_p2d = {}, np.empty(n, np.int64)
    starts = np.searchsorted(obs_image, np.arange(1, num_images + 2))
    for i in range(num_images):
        a, b = starts[i], starts[i + 1]
        obs_p2d[a:b] = np.arange(b - a)
        images[i + 1] = SfMImage(i + 1, f"image{i + 1:05d}.jpg", int(cam_of_image[i]), _quaternion(rot[i]),
                                 tvec[i].copy(), xy[a:b].copy(), obs_point[a:b].copy())
    keep = np.isin(point_ids, obs_point)
    case = SfMCase(name=name, directory=Path("."), model_dir=Path("."), format="text", cameras=cameras,
                   images=images, point_ids=point_ids[keep], xyz=xyz[point_ids[keep] - 1],
                   rgb=np.full((int(keep.sum()), 3), 128, np.uint8), point_errors=np.zeros(int(keep.sum())),
                   obs_image=obs_image, obs_point2d=obs_p2d, obs_point3d=obs_point, obs_xy=xy,
                   removed=np.zeros(n, bool))
    return SyntheticSfM(case, outliers, length, true_xy)


def sfm_sample(directory: Path, seed: int = 3) -> Sample:
    """An 18-image block of 400 points with one camera of each supported COLMAP model (3
    images each; 0.5 px noise, sigma a priori 0.5 px; FULL_OPENCV's k4-k6 held, the default), one
    observation of a 6-ray point displaced by 15 px: the contract tests check every
    camera model's Jacobian in the block."""
    block = sfm_block(18, 400, track_length=6, noise_px=0.5, seed=seed, camera_model=list(cams.SUPPORTED))
    case = block.case
    case.image_sigma_px = 0.5
    case.directory = case.model_dir = Path(directory)
    rays = np.bincount(np.searchsorted(case.point_ids, case.obs_point3d), minlength=len(case.point_ids))
    k = int(np.flatnonzero(rays[np.searchsorted(case.point_ids, case.obs_point3d)] >= 6)[0])
    case.obs_xy[k] += (15.0 / np.sqrt(2), 15.0 / np.sqrt(2))
    image = case.images[int(case.obs_image[k])]
    image.xy[case.obs_point2d[k]] = case.obs_xy[k]
    return Sample(case, {("image-point", image.name, str(case.obs_point3d[k]))})
