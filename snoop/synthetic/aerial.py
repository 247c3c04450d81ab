"""Synthetic aerial bundle blocks written as DGAP projects.

:func:`make_aerial_block` simulates a regular block: ``strips`` strips of
``images_per_strip`` vertical images (wide-angle camera c = 153 mm, 230 mm format,
60 % forward and 30 % side overlap at image scale 1 : ``scale``), smooth terrain with
relief, tie points on a grid (``layout="grid"``, the default: about 3 x 3 per stereo model,
many of them in two images only) or at the von Gruber positions only (``"gruber"``: below
each image centre, on the strip axes and in the side overlaps), full control points along
the edges of the block, image coordinates with white noise (default 5 um), and
approximate exterior orientations that are metres and tenths of a gon off. Object
points other than the control points get no approximations (DGAP intersects them).
"""
from __future__ import annotations

import collections
import dataclasses
from pathlib import Path

import numpy as np

from snoop.data.bundle import APSet
from snoop.geometry.rotations import rotation_matrix
from snoop.io.dgap import read_dgap_case
from snoop.synthetic import Sample

GON = np.pi / 200.0


def _rot_pok(phi, omega, kappa):
    """Eq. 10.3 (phi-omega-kappa, rotated axes), radians."""
    return rotation_matrix("ext-ori-pok-rot", np.array([phi, omega, kappa]))


def _image_points(stations: dict, points: dict, c: float, lim: float, sigma: float, rng) -> list:
    """Project every point into every image that sees it (|x|, |y| < lim), with white
    noise; linear in the number of images: each image looks only at the points in the
    grid cells under its footprint. Noise is drawn image by image, point by point."""
    ids = list(points)
    xyz = np.array([points[p] for p in ids]).reshape(-1, 3)
    if not len(ids):
        return []
    z_low = float(xyz[:, 2].min())
    radius = max(lim / c * (max(s[0][2] for s in stations.values()) - z_low) * 1.3 + 50.0, 1.0)
    cell = radius
    keys = np.floor(xyz[:, :2] / cell).astype(np.int64)
    cells = {}
    for i, key in enumerate(map(tuple, keys)):
        cells.setdefault(key, []).append(i)
    obs = []
    for sid, (X0, ang) in stations.items():
        cx, cy = int(np.floor(X0[0] / cell)), int(np.floor(X0[1] / cell))
        cand = [i for a in (cx - 1, cx, cx + 1) for b in (cy - 1, cy, cy + 1) for i in cells.get((a, b), ())]
        if not cand:
            continue
        cand = np.sort(np.array(cand, np.int64))
        p = (xyz[cand] - X0) @ _rot_pok(*ang)          # R' (X - X0), row-wise
        front = p[:, 2] < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            x, y = -c * p[:, 0] / p[:, 2], -c * p[:, 1] / p[:, 2]
        seen = front & (np.abs(x) < lim) & (np.abs(y) < lim)
        idx = np.flatnonzero(seen)
        noise = rng.normal(0, sigma, size=(len(idx), 2))
        obs += [(sid, ids[cand[t]], x[t] + nx, y[t] + ny) for t, (nx, ny) in zip(idx, noise)]
    return obs


def terrain(X, Y, mean=500.0, relief=50.0):
    """Terrain height (m): two smooth waves, +- ``relief`` about ``mean``."""
    return mean + relief * (0.6 * np.sin(X / 1700.0 + 0.3) * np.cos(Y / 1300.0) + 0.4 * np.sin((X + Y) / 900.0))


def make_aerial_block(strips: int, images_per_strip: int, seed: int = 0, directory=None, *,
                      c: float = 0.153, scale: float = 10000.0, image_format: float = 0.23,
                      forward: float = 0.60, side: float = 0.30, relief: float = 50.0,
                      sigma_image: float = 5e-6, eo_error_m: float = 3.0, eo_error_gon: float = 0.3,
                      attitude_gon: float = 1.0, control_sigma: float | None = None,
                      write_eo: bool = True, name: str = "block", layout: str = "grid") -> dict:
    """Simulate a block and (with ``directory``) write it as a DGAP project.

    Returns a dict: ``cfg`` (path or None), ``truth`` {"points": {id: xyz},
    "stations": {id: (X0, (phi, omega, kappa) rad)}}, ``control`` (ids), and the
    simulated ``image_points`` [(image, point, x, y)] in metres (noisy).
    Control: fixed (sigma 1e-31) unless ``control_sigma`` (m) is given.
    """
    rng = np.random.default_rng(seed)
    H = c * scale
    foot = image_format * scale
    base = (1 - forward) * foot
    dist = (1 - side) * foot
    z_mean = 500.0
    stations = {}
    for j in range(strips):
        for i in range(images_per_strip):
            sid = f"{j + 1}{i + 1:03d}"
            X0 = np.array([i * base, j * dist, z_mean + H]) + rng.normal(0, [5.0, 5.0, 3.0])
            kappa = (0.0 if j % 2 == 0 else 200.0) * GON + rng.normal(0, 0.5) * GON
            ang = np.array([rng.normal(0, attitude_gon) * GON, rng.normal(0, attitude_gon) * GON, kappa])
            stations[sid] = (X0, ang)
    # ground points on a grid over the covered area
    half = 0.45 * foot
    if layout == "gruber":
        # von Gruber positions: below every image centre (3 rays along the strip) on the
        # strip axes and in the middle of the side overlaps (6 rays)
        xs = np.arange(0.0, (images_per_strip - 1) * base + 1, base)
        ys = np.arange(-0.5 * dist, (strips - 1) * dist + 0.5 * dist + 1, dist / 2)
    elif layout == "grid":
        xs = np.arange(-0.5 * base, (images_per_strip - 1) * base + 0.5 * base + 1, base / 2)
        ys = np.arange(-half * 0.6, (strips - 1) * dist + half * 0.6 + 1, dist / 3)
    else:
        raise ValueError(f"layout must be 'gruber' or 'grid', not {layout!r}")
    points = {}
    k = 0
    edge = set()
    for a, X in enumerate(xs):
        for b, Y in enumerate(ys):
            k += 1
            pid = str(10000 + k)
            Xj, Yj = X + rng.normal(0, 20), Y + rng.normal(0, 20)
            points[pid] = np.array([Xj, Yj, terrain(Xj, Yj, z_mean, relief)])
            on_edge = a in (0, len(xs) - 1) or b in (0, len(ys) - 1)
            if on_edge and (a + b) % 2 == 0:
                edge.add(pid)
    lim = 0.5 * image_format * 0.96
    obs = _image_points(stations, points, c, lim, sigma_image, rng)
    rays = {}
    for _, pid, _, _ in obs:
        rays[pid] = rays.get(pid, 0) + 1
    obs = [o for o in obs if rays[o[1]] >= 2]
    used = {o[1] for o in obs}
    points = {p: v for p, v in points.items() if p in used}
    control = sorted(p for p in edge if p in used)
    out = {"truth": {"points": points, "stations": stations}, "control": control, "image_points": obs,
           "cfg": None}
    if directory is None:
        return out
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    (d / f"{name}.cfg").write_text("\n".join(
        [f"params     {name}.pr", f"ls-params  {name}.lsp", f"camera     {name}.ca", f"image      {name}.im",
         f"image-crds {name}.ic"] + ([f"ext-ori    {name}.eo"] if write_eo else []) +
        [f"obj-crds   {name}.oc", "stop-dep"]) + "\n")
    (d / f"{name}.pr").write_text("0\n0 0 0 0\n0 0 0 0 0\n0 0\n0 0\nnone\nnone\nnone\nnone\n")
    (d / f"{name}.lsp").write_text(
        f"{sigma_image:g}\n10\n0 0 1 0\n0.001 0.001 1.57e-6 1e-8\n1e-30 1e+30\n1e-31 1e+31\n1e+10 1e+10\n"
        "0.80\n1e0 1e-3\n1.96\n1e-4\n0.\nm gon\nlapack\nimage-coords-plus-aps\n")
    (d / f"{name}.ca").write_text(f"camera-frame\n101 RC30\n{c * 1e3:.3f} 0.000 0.000\n"
                                  f"{image_format * 1e3:.1f} {image_format * 1e3:.1f}\nstop-dep\n")
    (d / f"{name}.im").write_text("".join(f"image-frame {s} {s} 101\n" for s in stations) + "stop-dep\n")
    lines = []
    by_station = {}
    for o in obs:
        by_station.setdefault(o[0], []).append(o)
    for sid in stations:
        mine = by_station.get(sid, [])
        if not mine:
            continue
        lines.append(f"{sid} 1e-3")
        lines += [f"  {pid} {x * 1e3:.6f} {y * 1e3:.6f} {sigma_image * 1e3:g} {sigma_image * 1e3:g}"
                  for _, pid, x, y in mine]
        lines.append("stop-dep")
    (d / f"{name}.ic").write_text("\n".join(lines + ["stop-dep"]) + "\n")
    if write_eo:
        lines = ["indiv-type", ""]
        for sid, (X0, ang) in stations.items():
            Xa = X0 + rng.normal(0, eo_error_m, 3)
            aa = ang / GON + rng.normal(0, eo_error_gon, 3)
            lines += [f"ext-ori-pok-rot {sid} gon 0 0", " ".join(f"{v:.3f}" for v in Xa), "1e+31 1e+31 1e+31",
                      " ".join(f"{v:.5f}" for v in aa), "1e+31 1e+31 1e+31", ""]
        (d / f"{name}.eo").write_text("\n".join(lines + ["stop-dep"]) + "\n")
    s = "1e-31" if control_sigma is None else f"{control_sigma:g}"
    (d / f"{name}.oc").write_text("indiv-sdev\n" + "".join(
        f" {p} {points[p][0]:.3f} {points[p][1]:.3f} {points[p][2]:.3f} {s} {s} {s}\n" for p in control)
        + "stop-dep\n")
    out["cfg"] = d / f"{name}.cfg"
    return out


def bundle_sample(directory: Path, seed: int = 2) -> Sample:
    """A 2 x 5 image aerial block (sigma 5 um) with a 20-sigma error on an image point
    seen in three or more images, and a Brown camera whose parameters are observed."""
    blk = make_aerial_block(2, 5, seed=seed, directory=Path(directory) / "aerial")
    case = read_dgap_case(blk["cfg"])
    rays = collections.Counter(ip.point for ip in case.image_points)
    ips = list(case.image_points)
    k = next(k for k, ip in enumerate(ips) if rays[ip.point] >= 3 and abs(ip.x) < 0.05 and abs(ip.y) < 0.05)
    ip = ips[k]
    dx = 20 * ip.sx
    ips[k] = dataclasses.replace(ip, x=ip.x + dx, raw=(ip.raw[0] + dx / ip.scale,) + tuple(ip.raw[1:]))
    # a Brown camera with observed parameters (the contract tests then check its
    # Jacobian, its AP rows and the cleaned case's AP file too); the image points are
    # simulated without distortion, so the observed values 0 agree with them
    brown = APSet("brown", "brown-101", "101", np.zeros(10),
                  np.array([1e-5, 1e-5, 1e-5, 1e-2, 1e-31, 1e-31, 1e-4, 1e-4, 1e-5, 1e-5]))
    return Sample(dataclasses.replace(case, image_points=ips, ap_sets=list(case.ap_sets) + [brown]),
                  {("image-point", ip.image, ip.point)})


def inject_image_blunders(case, count: int, seed: int = 0, lo: float = 8.0, hi: float = 12.0,
                          min_rays: int = 3) -> tuple:
    """A copy of a bundle case with ``count`` image-point blunders of ``lo``..``hi`` times
    the point's sigma in a random direction, on distinct points seen in at least
    ``min_rays`` images (in a two-ray point the base direction is not controlled).
    Returns (case, {(image, point)})."""
    rays = collections.Counter(ip.point for ip in case.image_points)
    rng = np.random.default_rng(20_000 + seed)
    ips = list(case.image_points)
    pool, seen = [], set()
    for k in rng.permutation(len(ips)):
        ip = ips[k]
        if rays[ip.point] >= min_rays and ip.point not in seen:
            pool.append(int(k))
            seen.add(ip.point)
        if len(pool) == count:
            break
    bad = set()
    for k in pool:
        ip = ips[k]
        ang = rng.uniform(0, 2 * np.pi)
        mag = rng.uniform(lo, hi) * ip.sx
        dx, dy = mag * np.cos(ang), mag * np.sin(ang)
        raw = (ip.raw[0] + dx / ip.scale, ip.raw[1] + dy / ip.scale) + tuple(ip.raw[2:])
        ips[k] = dataclasses.replace(ip, x=ip.x + dx, y=ip.y + dy, raw=raw)
        bad.add((ip.image, ip.point))
    return dataclasses.replace(case, image_points=ips), bad
