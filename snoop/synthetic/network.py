"""Synthetic geodetic networks in gama-local XML: levelling grids, direction/distance
grids, GNSS vector networks, with normally distributed errors and planted blunders;
the sample case of the contract tests; the networks of the benchmark.

Axes ``ne`` (x north, y east), clockwise angles: the bearing from a to b is
atan2(y_b - y_a, x_b - x_a). Directions in gon with sigmas in cc, distances in metres
with sigmas in mm, sigma-apr 1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from snoop.io.network import read_gama_case
from snoop.synthetic import Sample

GON = math.pi / 200


@dataclass
class Blunder:
    """A gross error added to one observation: ``kind`` (Gama's name), stand-point,
    target, and the error (metres; cc for angles; metres per component for vectors)."""

    kind: str
    frm: str
    to: str
    error: object


@dataclass
class SyntheticNetwork:
    """A network as gama-local XML (``text``), its true coordinates, and the
    (kind, group, point) of its planted blunders."""

    text: str
    truth: dict
    blunders: set = field(default_factory=set)
    n_points: int = 0
    n_observations: int = 0

    def write(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.text)
        return path


def _header(description: str, sigma_apr: float = 1.0) -> list:
    return ['<?xml version="1.0" ?>',
            '<gama-local xmlns="http://www.gnu.org/software/gama/gama-local">',
            '<network axes-xy="ne" angles="left-handed">',
            f"<description>{description}</description>",
            f'<parameters sigma-apr="{sigma_apr}" conf-pr="0.95" tol-abs="1000" sigma-act="apriori" />',
            "<points-observations>"]


_FOOTER = ["</points-observations>", "</network>", "</gama-local>", ""]


def _point_line(pid, xyz, fix: str, adj: str, give: str) -> str:
    attrs = "".join(f' {c}="{xyz["xyz".index(c)]:.4f}"' for c in give)
    flag = f' fix="{fix}"' if fix else f' adj="{adj}"'
    return f'<point id="{pid}"{attrs}{flag} />'


def _bearing(a, b) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


def _blunder_for(blunders, kind, frm, to):
    for b in blunders:
        if (b.kind, b.frm, b.to) == (kind, frm, to):
            return b
    return None


def levelling_network(nx: int, ny: int, seed: int = 0, blunders=(), spacing_km: float = 1.0) -> SyntheticNetwork:
    """A levelling grid of nx * ny points, height differences to the right and lower
    neighbours (sigma sqrt(D km) mm, Gama's ``dist``), point 1 fixed."""
    rng = np.random.default_rng(seed)
    ids = [str(k + 1) for k in range(nx * ny)]
    h = 200 + np.cumsum(rng.normal(0, 2, nx * ny))
    lines = _header(f"synthetic levelling grid {nx} x {ny}, seed {seed}")
    truth = {}
    for k, pid in enumerate(ids):
        truth[pid] = (0.0, 0.0, float(h[k]))
        lines.append(f'<point id="{pid}" z="{h[k]:.4f}" fix="z" />' if k == 0 else f'<point id="{pid}" adj="z" />')
    lines.append("<height-differences>")
    n_obs = 0
    found = set()
    noise = rng.normal(0, 1e-3 * math.sqrt(spacing_km), 2 * nx * ny)
    for i in range(ny):
        for j in range(nx):
            a = i * nx + j
            for b in ([a + 1] if j + 1 < nx else []) + ([a + nx] if i + 1 < ny else []):
                val = h[b] - h[a] + noise[n_obs]
                bl = _blunder_for(blunders, "height-diff", ids[a], ids[b])
                if bl is not None:
                    val += bl.error
                    found.add(("height-diff", ids[a], ids[b]))
                lines.append(f'<dh from="{ids[a]}" to="{ids[b]}" val="{val:.5f}" dist="{spacing_km}" />')
                n_obs += 1
    lines.append("</height-differences>")
    return SyntheticNetwork("\n".join(lines + _FOOTER), truth, found, nx * ny, n_obs)


def direction_distance_network(nx: int, ny: int, seed: int = 0, blunders=(), spacing: float = 400.0,
                               approximate: float | None = None, sigma_dir_cc: float = 3.0,
                               sigma_dist_mm: tuple = (2.0, 2.0), centring: dict | None = None) -> SyntheticNetwork:
    """A horizontal grid of nx * ny points (``spacing`` metres, jittered): every point
    a station with one direction set to its up to eight neighbours and distances to
    its right and lower neighbours (a + b ppm mm); the four corners fixed. The other
    points get approximate coordinates off by N(0, ``approximate``) metres, or none
    (None: snoop computes them, as Gama does). ``centring``: {station: (dx, dy)} metres,
    its set measured with the instrument that far off the mark (a centring error)."""
    rng = np.random.default_rng(seed)
    n = nx * ny
    ids = [f"P{k + 1}" for k in range(n)]
    xy = np.array([(i * spacing, j * spacing) for i in range(ny) for j in range(nx)], float)
    xy += rng.normal(0, 0.1 * spacing, xy.shape)
    corners = {0, nx - 1, n - nx, n - 1}
    lines = _header(f"synthetic direction/distance grid {nx} x {ny}, seed {seed}")
    truth = {}
    for k, pid in enumerate(ids):
        truth[pid] = (float(xy[k, 0]), float(xy[k, 1]), 0.0)
        if k in corners:
            lines.append(_point_line(pid, (*xy[k], 0.0), "xy", "", "xy"))
        elif approximate is not None:
            off = rng.normal(0, approximate, 2)
            lines.append(_point_line(pid, (*(xy[k] + off), 0.0), "", "xy", "xy"))
        else:
            lines.append(_point_line(pid, (0, 0, 0), "", "xy", ""))
    s_dir = sigma_dir_cc * 1e-4 * GON
    found = set()
    n_obs = 0
    for i in range(ny):
        for j in range(nx):
            a = i * nx + j
            nbrs = [(i + di) * nx + (j + dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)
                    if (di or dj) and 0 <= i + di < ny and 0 <= j + dj < nx]
            omega = rng.uniform(0, 2 * math.pi)
            lines.append(f'<obs from="{ids[a]}">')
            at = xy[a] + np.asarray((centring or {}).get(ids[a], (0.0, 0.0)), float)   # the instrument
            for b in nbrs:
                val = (_bearing(at, xy[b]) - omega + rng.normal(0, s_dir)) % (2 * math.pi) / GON
                bl = _blunder_for(blunders, "direction", ids[a], ids[b])
                if bl is not None:
                    val += bl.error * 1e-4
                    found.add(("direction", ids[a], ids[b]))
                lines.append(f'  <direction to="{ids[b]}" val="{val % 400:.6f}" stdev="{sigma_dir_cc}" />')
                n_obs += 1
            for b in ([a + 1] if j + 1 < nx else []) + ([a + nx] if i + 1 < ny else []):
                d = float(np.hypot(*(xy[b] - xy[a])))
                sd = sigma_dist_mm[0] + sigma_dist_mm[1] * d / 1000
                val = float(np.hypot(*(xy[b] - at))) + rng.normal(0, sd * 1e-3)
                bl = _blunder_for(blunders, "distance", ids[a], ids[b])
                if bl is not None:
                    val += bl.error
                    found.add(("distance", ids[a], ids[b]))
                lines.append(f'  <distance to="{ids[b]}" val="{val:.5f}" stdev="{sd:.3f}" />')
                n_obs += 1
            lines.append("</obs>")
    return SyntheticNetwork("\n".join(lines + _FOOTER), truth, found, n, n_obs)


def gnss_network(n: int, seed: int = 0, blunders=(), sigma_mm: float = 5.0, extent: float = 8000.0,
                 neighbours: int = 3, correlation: float = 0.3, session_size: int = 1,
                 session_bias: dict | None = None) -> SyntheticNetwork:
    """``n`` points scattered over ``extent`` metres, GNSS vectors from every point to
    its ``neighbours`` nearest (each pair once), each with a full 3 x 3 covariance
    (sigma_mm, correlations ``correlation``); two points fixed. ``session_size``
    vectors share one ``<vectors>`` element (a session; block-diagonal covariance);
    ``session_bias``: {session number (1-based): (dx, dy, dz) metres} added to every
    vector of that session."""
    rng = np.random.default_rng(seed)
    ids = [f"G{k + 1}" for k in range(n)]
    xyz = np.column_stack([rng.uniform(0, extent, n), rng.uniform(0, extent, n), rng.normal(300, 30, n)])
    lines = _header(f"synthetic GNSS network of {n} points, seed {seed}")
    truth = {}
    for k, pid in enumerate(ids):
        truth[pid] = tuple(float(v) for v in xyz[k])
        lines.append(_point_line(pid, xyz[k], "xyz", "", "xyz") if k < 2
                     else _point_line(pid, xyz[k], "", "xyz", ""))
    corr = np.full((3, 3), correlation) + (1 - correlation) * np.eye(3)
    cov = corr * sigma_mm ** 2
    chol = np.linalg.cholesky(cov)
    pairs = set()
    for a in range(n):
        dist = np.linalg.norm(xyz - xyz[a], axis=1)
        for b in np.argsort(dist)[1:neighbours + 1]:
            pairs.add((min(a, int(b)), max(a, int(b))))
    found = set()
    pairs = sorted(pairs)
    for start in range(0, len(pairs), session_size):
        session = pairs[start:start + session_size]
        bias = np.asarray((session_bias or {}).get(start // session_size + 1, (0.0, 0.0, 0.0)), float)
        lines.append("<vectors>")
        for a, b in session:
            d = xyz[b] - xyz[a] + chol @ rng.normal(0, 1, 3) * 1e-3 + bias
            bl = _blunder_for(blunders, "vector", ids[a], ids[b])
            if bl is not None:
                d = d + np.asarray(bl.error, float)
                found.add(("vector", ids[a], ids[b]))
            lines.append(f'  <vec from="{ids[a]}" to="{ids[b]}" dx="{d[0]:.5f}" dy="{d[1]:.5f}" dz="{d[2]:.5f}" />')
        k = 3 * len(session)
        full = np.kron(np.eye(len(session)), cov)
        lines.append(f'  <cov-mat dim="{k}" band="2">')
        lines.append("    " + " ".join(f"{full[i, j]:.6g}" for i in range(k) for j in range(i, min(i + 3, k))))
        lines.append("  </cov-mat>")
        lines.append("</vectors>")
    return SyntheticNetwork("\n".join(lines + _FOOTER), truth, found, n, 3 * len(pairs))


def network_sample(directory: Path, seed: int = 3) -> Sample:
    """A 3 x 3 direction/distance grid without approximate coordinates (snoop computes
    them) and one 5 cm error in the distance P5-P6."""
    net = direction_distance_network(3, 3, seed=seed, blunders=[Blunder("distance", "P5", "P6", 0.05)])
    path = net.write(Path(directory) / "sample-network.gkf")
    return Sample(read_gama_case(path), net.blunders)
