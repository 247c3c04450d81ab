"""Synthetic COLMAP sparse models for the tests and the benchmark, made by pycolmap
(``pycolmap.synthesize_dataset``) and written by pycolmap (text or binary), with
planted Gaussian noise and outliers on the image points of the tracks.

:func:`synthesize` returns a :class:`SyntheticModel`: where the files are, the true
values (cameras, poses, points, and the 2-D points of the tracks before noise) and the
planted outliers. The same seed gives the same files.

pycolmap gives every image a 2-D point for every 3-D point it sees, also for those whose
track does not include the image; ``trim=True`` keeps only the 2-D points of the
tracks and ``points2D_without_point3D`` others per image (a realistic model, for the
benchmark: a 1000-image model untrimmed has 60 million 2-D points).

Benchmark (not a test): ``python tests/colmap_models.py [DIRECTORY]`` times the reader
on a 1000-image model with 60 000 points and 360 000 observations, both formats.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: default parameters per parameter name (COLMAP's order per model: snoop.geometry.colmap_cameras)
DEFAULT_PARAMS = {"f": 1280.0, "fx": 1280.0, "fy": 1275.0, "cx": 512.0, "cy": 384.0, "k": 0.05, "k1": 0.05,
                  "k2": -0.01, "p1": 0.001, "p2": -0.0005}


@dataclass
class SyntheticModel:
    """A synthetic model written to ``model_dir`` in ``fmt``; the true values:
    ``cameras`` id -> (model, width, height, params), ``poses`` image id -> (qvec (w, x,
    y, z), tvec) cam_from_world, ``names`` image id -> name, ``points`` point3D id ->
    xyz, ``true_xy`` (image id, point2D idx) -> the exact projection (every 2-D point of
    a track), ``observed_xy`` the same with noise and outliers (as written);
    ``outliers`` (image id, point2D idx) -> the length of its planted displacement, px."""

    model_dir: Path
    fmt: str
    cameras: dict
    poses: dict
    names: dict
    points: dict
    true_xy: dict
    observed_xy: dict
    outliers: dict = field(default_factory=dict)

    @property
    def outlier_set(self) -> set:
        return set(self.outliers)

    @property
    def num_observations(self) -> int:
        return len(self.true_xy)


def _camera_params(camera_model: str) -> list:
    from snoop.geometry.colmap_cameras import CAMERA_MODELS
    return [DEFAULT_PARAMS.get(p, 0.0) for p in CAMERA_MODELS[camera_model].params]


def synthesize(directory, *, num_images: int = 12, num_points: int = 300, track_length: int = -1,
               camera_model: str = "SIMPLE_RADIAL", camera_params=None, noise_px: float = 0.0,
               outlier_share: float = 0.0, outlier_px=(3.0, 30.0), seed: int = 0, fmt: str = "text",
               num_rigs: int = 1, cameras_per_rig: int = 1, points2D_without_point3D: int = 10,
               trim: bool = False) -> SyntheticModel:
    """Synthesize a model with pycolmap and write it into ``directory`` (created).

    ``num_images`` = ``num_rigs`` x ``cameras_per_rig`` x frames per rig; ``track_length``
    -1: every point in every image (pycolmap's default); ``camera_params`` None: the
    model's parameters from DEFAULT_PARAMS. Noise: N(0, ``noise_px``) on both coordinates
    of every 2-D point of a track; then a share ``outlier_share`` of those observations is
    displaced by a vector of random direction and a length uniform in ``outlier_px``."""
    import pycolmap

    if fmt not in ("text", "binary"):
        raise ValueError(f"fmt: want 'text' or 'binary', got {fmt!r}")
    per_frame = num_rigs * cameras_per_rig
    if num_images % per_frame:
        raise ValueError(f"num_images {num_images} is not a multiple of num_rigs x cameras_per_rig = {per_frame}")
    pycolmap.set_random_seed(seed)
    o = pycolmap.SyntheticDatasetOptions()
    o.num_rigs = num_rigs
    o.num_cameras_per_rig = cameras_per_rig
    o.num_frames_per_rig = num_images // per_frame
    o.num_points3D = num_points
    o.track_length = track_length
    o.camera_model_id = getattr(pycolmap.CameraModelId, camera_model)
    o.camera_params = list(camera_params) if camera_params is not None else _camera_params(camera_model)
    o.num_points2D_without_point3D = points2D_without_point3D
    rec = pycolmap.synthesize_dataset(o)
    rng = np.random.default_rng(seed)
    if trim:
        rec = _trimmed(rec, points2D_without_point3D, rng, pycolmap)
    true_xy, keys = {}, []
    for iid in sorted(rec.images):
        img = rec.image(iid)
        for j in sorted(img.get_observation_point2D_idxs()):
            keys.append((iid, j))
            true_xy[(iid, j)] = np.array(img.points2D[j].xy, float)
    n = len(keys)
    shift = rng.normal(0.0, noise_px, (n, 2)) if noise_px > 0 else np.zeros((n, 2))
    outliers = {}
    m = int(round(outlier_share * n))
    if m:
        chosen = np.sort(rng.choice(n, m, replace=False))
        angle = rng.uniform(0.0, 2 * math.pi, m)
        length = rng.uniform(outlier_px[0], outlier_px[1], m)
        shift[chosen] += length[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
        outliers = {keys[k]: float(v) for k, v in zip(chosen.tolist(), length)}
    observed = {}
    for k, (iid, j) in enumerate(keys):
        if shift[k].any():
            p = rec.image(iid).points2D[j]
            p.xy = true_xy[(iid, j)] + shift[k]
        observed[(iid, j)] = np.array(rec.image(iid).points2D[j].xy, float)
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    (rec.write_text if fmt == "text" else rec.write_binary)(str(out))
    cameras = {cid: (c.model.name, int(c.width), int(c.height), np.array(c.params, float))
               for cid, c in rec.cameras.items()}
    poses, names = {}, {}
    for iid, img in rec.images.items():
        t = img.cam_from_world()
        x, y, z, w = np.array(t.rotation.quat, float)
        poses[iid] = (np.array([w, x, y, z]), np.array(t.translation, float))
        names[iid] = img.name
    points = {pid: np.array(p.xyz, float) for pid, p in rec.points3D.items()}
    return SyntheticModel(out, fmt, cameras, poses, names, points, true_xy, observed, outliers)


def _trimmed(rec, extra: int, rng, pycolmap):
    """``rec`` with only the 2-D points of tracks and ``extra`` others per image."""
    new = pycolmap.Reconstruction()
    for cid in sorted(rec.cameras):
        new.add_camera(rec.camera(cid))
    for rid in sorted(rec.rigs):
        new.add_rig(rec.rig(rid))
    for fid in sorted(rec.frames):
        old = rec.frame(fid)
        frame = pycolmap.Frame()
        frame.frame_id, frame.rig_id, frame.rig_from_world = fid, old.rig_id, old.rig_from_world
        for data_id in old.data_ids:
            frame.add_data_id(data_id)
        new.add_frame(frame)
    index = {}
    for iid in sorted(rec.images):
        img = rec.image(iid)
        tracked = sorted(img.get_observation_point2D_idxs())
        taken = set(tracked)
        others = [int(j) for j in rng.permutation(img.num_points2D())[:len(tracked) + extra + 10]
                  if int(j) not in taken][:extra]
        keep = sorted(tracked + others)
        pts = img.points2D
        xy = np.array([pts[j].xy for j in keep], float).reshape(-1, 2)
        image = pycolmap.Image(name=img.name, keypoints=xy, camera_id=img.camera_id, image_id=iid)
        image.frame_id = img.frame_id
        new.add_image(image)
        index.update({(iid, j): k for k, j in enumerate(keep)})
    for pid in sorted(rec.points3D):
        p = rec.point3D(pid)
        q = pycolmap.Point3D()
        q.xyz, q.color, q.error = p.xyz, p.color, p.error
        q.track = pycolmap.Track([pycolmap.TrackElement(e.image_id, index[(e.image_id, e.point2D_idx)])
                                  for e in p.track.elements])
        new.add_point3D_with_id(pid, q)
    return new


def benchmark(directory) -> None:
    """Time the reader and the writer on a 1000-image model with 60 000 points and
    360 000 observations (track length 6), binary and text (the model is synthesized
    once into ``directory``/binary, pycolmap writes its text copy)."""
    import pycolmap

    from snoop.io.colmap import read_colmap_model, write_colmap_model
    root = Path(directory)
    if not (root / "binary" / "images.bin").exists():
        t = time.perf_counter()
        synthesize(root / "binary", num_images=1000, num_points=60000, track_length=6, fmt="binary", trim=True,
                   seed=1)
        print(f"synthesized in {time.perf_counter() - t:.1f} s")
    if not (root / "text" / "images.txt").exists():
        (root / "text").mkdir(parents=True, exist_ok=True)
        pycolmap.Reconstruction(str(root / "binary")).write_text(str(root / "text"))
    for fmt in ("binary", "text"):
        t = time.perf_counter()
        case = read_colmap_model(root / fmt)
        print(f"read {fmt}: {len(case.images)} images, {len(case.point_ids)} points3D, {len(case.obs_image)} "
              f"observations in {time.perf_counter() - t:.2f} s")
        case.removed[::50] = True
        t = time.perf_counter()
        write_colmap_model(case, root / f"{fmt}-cleaned")
        print(f"wrote {fmt} (cleaned) in {time.perf_counter() - t:.2f} s")


if __name__ == "__main__":
    benchmark(sys.argv[1] if len(sys.argv) > 1 else "/tmp/colmap-benchmark")
