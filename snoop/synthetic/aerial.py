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
        ips[k] = displaced(ips[k], rng, lo, hi)
        bad.add((ips[k].image, ips[k].point))
    return dataclasses.replace(case, image_points=ips), bad



def inject_image_pair_blunders(case, count: int, seed: int = 0, lo: float = 8.0, hi: float = 12.0,
                               min_rays: int = 3) -> tuple:
    """A copy of a bundle case with ``count`` (even) image-point blunders of ``lo``..``hi``
    times the point's sigma in random directions (:func:`displaced`), in pairs: two
    different points of one image, each pair in its own image, every blunder on its own
    point seen in at least ``min_rays`` images. Returns (case, {(image, point)});
    deterministic by ``seed``, ``case`` is not modified."""
    if count < 0 or count % 2:
        raise ValueError(f"an even number of blunders wanted, not {count}")
    rays = collections.Counter(ip.point for ip in case.image_points)
    rng = np.random.default_rng(50_000 + seed)
    ips = list(case.image_points)
    rows_of = {}
    for k, ip in enumerate(ips):
        if rays[ip.point] >= min_rays:
            rows_of.setdefault(ip.image, []).append(k)
    images = sorted(rows_of)
    pairs, seen = [], set()
    for t in rng.permutation(len(images)):
        if len(pairs) == count // 2:
            break
        free = [k for k in rows_of[images[int(t)]] if ips[k].point not in seen]
        if len(free) < 2:
            continue
        ks = [free[int(i)] for i in rng.choice(len(free), 2, replace=False)]
        pairs.append(ks)
        seen.update(ips[k].point for k in ks)
    if len(pairs) < count // 2:
        raise ValueError(f"room for {len(pairs)} of {count // 2} pairs only")
    bad = set()
    for ks in pairs:
        for k in ks:
            ips[k] = displaced(ips[k], rng, lo, hi)
            bad.add((ips[k].image, ips[k].point))
    return dataclasses.replace(case, image_points=ips), bad


def image_blunder_mdb_factors(clean, bad_case, bad, bmethod=None) -> dict:
    """{(image, point): the blunder's length over its MDB} for image-point blunders
    ``bad`` (a set of (image, point)) of ``bad_case``: the displacement against the
    ``clean`` case over the larger of the x and y MDBs in the clean adjustment; 0.0
    where the clean adjustment cannot test it."""
    from snoop.adjustment import adjust
    from snoop.models.bundle import BundleBlockModel
    from snoop.statistics import BMethod, observation_statistics

    model = BundleBlockModel(clean)
    res = adjust(model, clean.sigma0)
    st = observation_statistics(res, bmethod or BMethod())
    obs = model.observations
    rows = {}
    for i in range(len(obs)):
        if str(obs.kind[i]) == "image-point":
            rows.setdefault((str(obs.group[i]), str(obs.point[i])), []).append(i)
    before = {(ip.image, ip.point): ip for ip in clean.image_points}
    out = {}
    for ip in bad_case.image_points:
        key = (ip.image, ip.point)
        if key not in bad:
            continue
        ref = before[key]
        idx = rows.get((str(ip.image), str(ip.point)), [])
        mdb = float(np.max(st.mdb[idx])) if idx else np.inf
        size = float(np.hypot(ip.x - ref.x, ip.y - ref.y))
        out[key] = size / mdb if np.isfinite(mdb) and mdb > 0 else 0.0
    return out


def displaced(ip, rng, lo: float, hi: float):
    """The image point ``ip`` moved by lo to hi of its sigma in a random direction (its
    raw file coordinates too)."""
    ang = rng.uniform(0, 2 * np.pi)
    mag = rng.uniform(lo, hi) * ip.sx
    dx, dy = mag * np.cos(ang), mag * np.sin(ang)
    raw = (ip.raw[0] + dx / ip.scale, ip.raw[1] + dy / ip.scale) + tuple(ip.raw[2:])
    return dataclasses.replace(ip, x=ip.x + dx, y=ip.y + dy, raw=raw)


# -- GNSS/IMU-supported blocks (seed 000 ch. 12) ---------------------------------------------
GPS_START = 378_000.0        # GPS seconds of the week at the first exposure


def make_gnss_block(strips: int = 3, images_per_strip: int = 8, seed: int = 0, directory=None, *,
                    sigma_gnss: float = 0.05, offset_m: float = 0.3, rate_m_s: float = 0.004,
                    imu: bool = False, sigma_imu_gon: float = 0.003, attitude_offset_gon: float = 0.0,
                    attitude_rate_gon_s: float = 0.0, degree: int = 1, corrections: bool = True,
                    attitude_corrections: bool | None = None, control_sigma: float | None = None,
                    speed_m_s: float = 70.0, turn_s: float = 180.0, name: str = "gnss", **block) -> dict:
    """A GNSS(/IMU)-supported aerial block written as a DGAP project (``directory``).

    The geometry and the image points are those of :func:`make_aerial_block` (same
    ``seed``, its keyword arguments in ``block``). Strips are flown in alternate
    directions at ``speed_m_s`` with ``turn_s`` between them; every station has its
    exposure time (GPS seconds of the week, EO time flag 1). The observed projection
    centres (sigma ``sigma_gnss`` m) carry a drift per strip, the correction of eq. 12.1
    with true polynomial dXo(t) = a0 + a1 dt (dt = t - t0, t0 the first exposure): its
    value in the middle of the strip is N(0, ``offset_m``) per coordinate and its rate
    N(0, ``rate_m_s``), so that GNSS = camera - dXo(t) + noise. With ``imu`` the
    attitudes are observed too (sigma ``sigma_imu_gon``), with a drift per strip of the
    same kind (``attitude_offset_gon``, ``attitude_rate_gon_s``); without, the angles are
    free unknowns with approximations 0.3 gon off. Control: the 4 points nearest the
    block's corners that are seen in 3 or more images (fixed, or ``control_sigma`` m).

    ``corrections`` writes one position correction per strip (``.pcor``, polynomials of
    ``degree``, all coefficients free, values 0), ``attitude_corrections`` (default:
    with IMU attitudes that drift) one attitude correction per strip (``.acor``).

    Returns a dict: ``cfg``, ``control`` (ids), ``strips`` {correction id: [image ids]},
    ``truth``: ``points``, ``stations`` {id: (camera X0, (phi, omega, kappa) rad)},
    ``times`` {id: s}, ``t0``, ``position_drift`` / ``attitude_drift`` {id: (3, 2)
    coefficients a0, a1 per coordinate: m, m/s; rad, rad/s}.
    """
    from snoop.data.bundle import (BundleCase, Camera, Correction, Image, ImagePoint, LspOptions, ObjectPoint,
                                   PrOptions, Station)
    from snoop.io.dgap import write_dgap_case

    if attitude_corrections is None:
        attitude_corrections = imu and (attitude_offset_gon > 0 or attitude_rate_gon_s > 0)
    c, image_format, scale = block.get("c", 0.153), block.get("image_format", 0.23), block.get("scale", 10000.0)
    sigma_image = block.get("sigma_image", 5e-6)
    blk = make_aerial_block(strips, images_per_strip, seed=seed, **block)
    truth = blk["truth"]
    rng = np.random.default_rng(100_000 + seed)
    base = (1 - block.get("forward", 0.60)) * image_format * scale
    step = base / speed_m_s
    ids = list(truth["stations"])
    strip_of = {sid: int(sid[0]) - 1 if strips < 10 else None for sid in ids}
    times, strip_ids = {}, {}
    for j in range(strips):
        mine = ids[j * images_per_strip:(j + 1) * images_per_strip]
        start = GPS_START + j * (images_per_strip * step + turn_s)
        order = mine if j % 2 == 0 else mine[::-1]
        for k, sid in enumerate(order):
            times[sid] = start + k * step
            strip_of[sid] = j
        strip_ids[f"strip{j + 1}"] = mine
    t0 = min(times.values())

    def drifts(offset, rate):
        out = {}
        for j, (cid, mine) in enumerate(strip_ids.items()):
            mid = np.mean([times[s] for s in mine]) - t0
            b0, b1 = rng.normal(0, offset, 3), rng.normal(0, rate, 3)
            out[cid] = np.column_stack([b0 - b1 * mid, b1])
        return out

    pos_drift = drifts(offset_m, rate_m_s)
    att_drift = drifts(attitude_offset_gon * GON, attitude_rate_gon_s * GON) if imu else {}
    cid_of = {sid: cid for cid, mine in strip_ids.items() for sid in mine}
    stations = {}
    for sid, (X0, ang) in truth["stations"].items():
        dt = times[sid] - t0
        d = pos_drift[cid_of[sid]] @ np.array([1.0, dt])
        gnss = X0 - d + rng.normal(0, sigma_gnss, 3)
        if imu:
            da = att_drift[cid_of[sid]] @ np.array([1.0, dt])
            a = ang - da + rng.normal(0, sigma_imu_gon * GON, 3)
            s_file = np.full(3, sigma_imu_gon)
        else:
            a = ang + rng.normal(0, block.get("eo_error_gon", 0.3) * GON, 3)
            s_file = np.full(3, 1e31)
        stations[sid] = Station(sid, "ext-ori-pok-rot", "gon", gnss, np.full(3, sigma_gnss), a, s_file * GON,
                                time=times[sid], s_angles_file=s_file)
    # control: the four points nearest the corners, seen in 3 or more images
    rays = collections.Counter(pid for _, pid, _, _ in blk["image_points"])
    pool = [p for p in truth["points"] if rays[p] >= 3]
    xyz = np.array([truth["points"][p] for p in pool])
    lo, hi = xyz[:, :2].min(axis=0), xyz[:, :2].max(axis=0)
    control = []
    for corner in ([lo[0], lo[1]], [hi[0], lo[1]], [lo[0], hi[1]], [hi[0], hi[1]]):
        p = pool[int(np.argmin(np.linalg.norm(xyz[:, :2] - corner, axis=1)))]
        if p not in control:
            control.append(p)
    s_ctrl = 1e-31 if control_sigma is None else control_sigma
    points = {p: ObjectPoint(p, truth["points"][p].copy(), np.full(3, s_ctrl)) for p in control}
    cam = Camera("101", "RC30", "frame", c, 0.0, 0.0, format=(image_format, image_format))
    images = {s: Image(s, s, "101") for s in ids}
    ips = [ImagePoint(sid, pid, x, y, sigma_image, sigma_image, (x * 1e3, y * 1e3, sigma_image * 1e3,
                                                                  sigma_image * 1e3), 1e-3)
           for sid, pid, x, y in blk["image_points"]]
    n = degree + 1
    pcor = [Correction("position", cid, list(mine), np.zeros((3, n)), np.full((3, n), 1e31))
            for cid, mine in strip_ids.items()] if corrections else []
    acor = [Correction("attitude", cid, list(mine), np.zeros((3, n)), np.full((3, n), 1e31), ("phi", "omega", "kappa"))
            for cid, mine in strip_ids.items()] if attitude_corrections else []
    lsp = LspOptions(sigma0=sigma_image, check=(False, False, True, False), conv=(0.001, 0.001, 1.57e-6, 1e-8),
                     unit_angle="gon", adj_interface="lapack")
    out = {"cfg": None, "control": control, "strips": strip_ids,
           "truth": {**truth, "times": times, "t0": t0, "position_drift": pos_drift, "attitude_drift": att_drift}}
    if directory is None:
        return out
    d = Path(directory)
    case = BundleCase(name=name, directory=d / "..generated", cfg_path=d / f"{name}.cfg", files=[], pr=PrOptions(),
                      lsp=lsp, cameras={"101": cam}, images=images, image_points=ips, stations=stations,
                      points=points, control_support=[], ap_sets=[], position_corrections=pcor,
                      attitude_corrections=acor)
    out["cfg"] = write_dgap_case(case, d)
    return out


def inject_gnss_blunders(case, count: int, seed: int = 0, lo: float = 0.5, hi: float = 1.5) -> tuple:
    """A copy of a bundle case with ``count`` GNSS blunders (a cycle slip: one observed
    projection centre shifted by ``lo``..``hi`` metres in a random 3-D direction) on
    distinct stations with observed centres. Returns (case, {image id}) (the image of
    each station, the group of its ``projection-centre`` unit)."""
    rng = np.random.default_rng(30_000 + seed)
    image_of = {}
    for iid, im in case.images.items():
        image_of.setdefault(im.station, iid)
    pool = [s for s, st in case.stations.items() if s in image_of
            and all(case.lsp.state(v) == "observed" for v in st.sX0)]
    stations = dict(case.stations)
    bad = set()
    for s in rng.choice(pool, count, replace=False):
        d = rng.normal(size=3)
        d *= rng.uniform(lo, hi) / np.linalg.norm(d)
        stations[s] = dataclasses.replace(stations[s], X0=stations[s].X0 + d)
        bad.add(image_of[s])
    return dataclasses.replace(case, stations=stations), bad
