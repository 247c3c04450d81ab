"""Approximate coordinates of a geodetic network where its input has none, computed
from the observations as gama-local computes them, repeated until nothing more can be
placed: the orientation of direction sets at placed stations, polar points (direction
+ distance), intersections (directions from two or more oriented stations), free
stations (directions and distances to two or more placed points, a similarity fit),
resections (directions to three or more), heights by levelling, trigonometric heights
and vectors; when nothing more can be placed, a local frame moved onto the placed
points. :class:`snoop.models.network.NetworkModel` linearises at them."""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field, replace

import numpy as np

from snoop.data.network import Kind
from snoop.errors import DatumDefect
from snoop.models.network_geometry import Geometry, wrap_angle


def approximate_coordinates(points: dict, observations: list, geometry: Geometry, required: set) -> dict:
    """Point id -> approximate (x, y, z), NaN where a coordinate is neither given nor
    computed. ``points``: the network's points (given coordinates, None where not
    given); ``observations``: those that take part, in input order; ``required``: the
    (point, "x" or "z") whose approximations the adjustment needs (x standing for x
    and y). DatumDefect naming the points that need one that cannot be computed."""
    frame = ApproximateCoordinates(observations, geometry, rounds=4 * len(points) + 8)
    xy, z = frame.xy, frame.z
    for pid, p in points.items():
        if p.x is not None:
            xy[pid] = np.array([p.x, p.y])
        if p.z is not None:
            z[pid] = p.z
    for o in observations:                              # observed coordinates
        if o.kind == Kind.COORDINATE:
            comp = dict(zip(o.components, o.value))
            if "x" in comp and o.from_id not in xy:
                xy[o.from_id] = np.array([comp["x"], comp["y"]])
            if "z" in comp and o.from_id not in z:
                z[o.from_id] = comp["z"]
    frame._propagate()
    while frame._local_frames():
        frame._propagate()
    missing = []
    out = {}
    for pid in points:
        if ((pid, "x") in required and pid not in xy) or ((pid, "z") in required and pid not in z):
            missing.append(pid)
        c = np.full(3, np.nan)
        if pid in xy:
            c[:2] = xy[pid]
        if pid in z:
            c[2] = z[pid]
        out[pid] = c
    if missing:
        raise DatumDefect(f"point(s) {', '.join(missing)}: approximate coordinates cannot be computed "
                          "from the observations (not determined)", [f"point {p}" for p in missing])
    return out


@dataclass(frozen=True)
class _Lookups:
    """What the placing methods look up in the observations: the first horizontal
    distance of each pair of points (either way), the first slope distance and zenith
    angle of each (from, to), and the direction sets (cluster -> its directions)."""

    dist: dict
    sdist: dict
    zen: dict
    sets: dict

    @classmethod
    def of(cls, observations) -> "_Lookups":
        dist, sdist, zen, sets = {}, {}, {}, defaultdict(list)
        for o in observations:
            if o.kind == Kind.DISTANCE:
                dist.setdefault(frozenset((o.from_id, o.to_id)), o.value[0])
            elif o.kind == Kind.S_DISTANCE:
                sdist.setdefault((o.from_id, o.to_id), o.value[0])
            elif o.kind == Kind.Z_ANGLE:
                zen.setdefault((o.from_id, o.to_id), o.value[0])
            elif o.kind == Kind.DIRECTION:
                sets[o.cluster].append(o)
        return cls(dist, sdist, zen, dict(sets))


@dataclass
class ApproximateCoordinates:
    """One frame of placed points: ``xy`` (point -> (x, y)), ``z`` (point -> z) and
    ``orient`` (direction set -> its orientation), grown by the placing methods from
    the ``observations`` (at most ``rounds`` rounds). A local frame is the same with
    other placed points (:meth:`_local_frames`)."""

    observations: list
    geometry: Geometry
    rounds: int
    xy: dict = field(default_factory=dict)
    z: dict = field(default_factory=dict)
    orient: dict = field(default_factory=dict)
    lookups: _Lookups | None = None

    def __post_init__(self):
        if self.lookups is None:
            self.lookups = _Lookups.of(self.observations)

    def _propagate(self):
        """Place what can be placed from what is placed, until nothing changes. The
        methods are tried in the order of their accuracy (heights and vectors, oriented
        sets, polar points, free stations, intersections, resections), and a less
        accurate one only when the ones before it place nothing: in a large network
        errors then grow as little as the observations allow."""
        methods = (self._heights, self._vectors, self._orientations, self._polar, self._free_stations,
                   self._intersections, self._resections)
        state = lambda: (len(self.xy), len(self.z), len(self.orient))  # noqa: E731
        for _ in range(self.rounds):
            before = state()
            for method in methods:
                method()
                if state() != before:
                    break
            else:
                break

    def _local_frames(self) -> bool:
        """When nothing more can be placed (no station sees two placed points): build the
        network in a local frame from one station with directions and distances (its
        set's orientation 0) and move it onto the placed points by a similarity
        transformation fitted to the points both frames know (at least two). Gama does
        the same. True when points were placed."""
        unplaced = [o for o in self.observations if o.kind in (Kind.DIRECTION, Kind.DISTANCE) and
                    (o.from_id not in self.xy or o.to_id not in self.xy)]
        if not unplaced or len(self.xy) < 2:
            return False
        tried = set()
        for o in unplaced:
            st = o.from_id
            if st in tried:
                continue
            tried.add(st)
            local = replace(self, xy={st: np.zeros(2)}, z={}, orient={})
            first = next((k for k, ds in self.lookups.sets.items() if ds[0].from_id == st), None)
            if first is None:
                continue
            local.orient[first] = 0.0
            local._propagate()
            common = [p for p in local.xy if p in self.xy]
            new = [p for p in local.xy if p not in self.xy]
            if len(common) < 2 or not new:
                continue
            src = np.array([local.xy[p] for p in common])
            dst = np.array([self.xy[p] for p in common])
            ms, md = src.mean(0), dst.mean(0)
            h = (src - ms).T @ (dst - md)
            uu, sv, vt = np.linalg.svd(h)
            d = np.sign(np.linalg.det(vt.T @ uu.T))
            rot = vt.T @ np.diag([1.0, d]) @ uu.T
            scale = float(np.sum(sv * np.array([1.0, d])) / max(np.sum((src - ms) ** 2), 1e-300))
            if not 0.5 < scale < 2.0:
                continue
            for p in new:
                self.xy[p] = md + scale * rot @ (local.xy[p] - ms)
            return True
        return False

    # horizontal distance between two points, from a distance or slope distance + zenith angle
    def _hdist(self, a, b):
        d = self.lookups.dist.get(frozenset((a, b)))
        if d is not None:
            return d
        for p, q in ((a, b), (b, a)):
            sd = self.lookups.sdist.get((p, q))
            if sd is None:
                continue
            zk = self.lookups.zen.get((p, q))
            if zk is not None:
                return sd * math.sin(zk)
            if a in self.z and b in self.z and sd > abs(self.z[b] - self.z[a]):
                return math.sqrt(sd ** 2 - (self.z[b] - self.z[a]) ** 2)
        return None

    def _heights(self):
        z = self.z
        for o in self.observations:
            if o.kind == Kind.HEIGHT_DIFF:
                if o.from_id in z and o.to_id not in z:
                    z[o.to_id] = z[o.from_id] + o.value[0]
                elif o.to_id in z and o.from_id not in z:
                    z[o.from_id] = z[o.to_id] - o.value[0]
            elif o.kind == Kind.Z_ANGLE:
                a, b = o.from_id, o.to_id
                if (a in z) == (b in z):
                    continue
                s = self.lookups.sdist.get((a, b))
                if s is not None:
                    dz = s * math.cos(o.value[0])
                elif a in self.xy and b in self.xy:
                    d = float(np.hypot(*(self.xy[b] - self.xy[a])))
                    dz = d / math.tan(o.value[0])
                else:
                    continue
                dz += (o.from_dh or 0.0) - (o.to_dh or 0.0)
                if a in z:
                    z[b] = z[a] + dz
                else:
                    z[a] = z[b] - dz

    def _vectors(self):
        for o in self.observations:
            if o.kind != Kind.VECTOR:
                continue
            a, b = o.from_id, o.to_id
            for src, dst, sign in ((a, b, 1.0), (b, a, -1.0)):
                if src in self.xy and src in self.z and (dst not in self.xy or dst not in self.z):
                    self.xy.setdefault(dst, self.xy[src] + sign * o.value[:2])
                    self.z.setdefault(dst, self.z[src] + sign * o.value[2])

    def _orientations(self):
        for cl, ds in self.lookups.sets.items():
            if cl in self.orient:
                continue
            st = ds[0].from_id
            if st not in self.xy:
                continue
            diffs = [self._bearing(st, o.to_id) - o.value[0] for o in ds if o.to_id in self.xy]
            if diffs:
                self.orient[cl] = float(np.angle(np.mean(np.exp(1j * np.array(diffs)))))

    def _bearing(self, a, b):
        d = self.xy[b] - self.xy[a]
        return float(self.geometry.bearing(d[0], d[1])[0])

    def _polar(self):
        for cl, ds in self.lookups.sets.items():
            if cl not in self.orient:
                continue
            for o in ds:
                if o.to_id in self.xy:
                    continue
                d = self._hdist(o.from_id, o.to_id)
                if d is not None:
                    self.xy[o.to_id] = self.xy[o.from_id] + self.geometry.polar(o.value[0] + self.orient[cl], d)
        for o in self.observations:               # azimuth + distance
            if o.kind == Kind.AZIMUTH and o.from_id in self.xy and o.to_id not in self.xy:
                d = self._hdist(o.from_id, o.to_id)
                if d is not None:
                    self.xy[o.to_id] = self.xy[o.from_id] + self.geometry.polar(o.value[0], d)

    def _rays(self):
        """Rays to unplaced points: target -> [(station xy, bearing)]."""
        rays = defaultdict(list)
        for cl, ds in self.lookups.sets.items():
            if cl not in self.orient:
                continue
            for o in ds:
                if o.to_id not in self.xy:
                    rays[o.to_id].append((self.xy[o.from_id], o.value[0] + self.orient[cl]))
        for o in self.observations:
            if o.kind == Kind.AZIMUTH and o.from_id in self.xy and o.to_id not in self.xy:
                rays[o.to_id].append((self.xy[o.from_id], o.value[0]))
        return rays

    def _intersections(self):
        for pid, rays in self._rays().items():
            if len(rays) < 2 or pid in self.xy:
                continue
            a = np.zeros((2, 2))
            b = np.zeros(2)
            for p0, brg in rays:
                dv = self.geometry.polar(brg, 1.0)
                nrm = np.array([-dv[1], dv[0]])
                a += np.outer(nrm, nrm)
                b += nrm * (nrm @ p0)
            if np.linalg.cond(a) < 50.0:      # rays that cross at 16 gon or more
                self.xy[pid] = np.linalg.solve(a, b)

    def _free_stations(self):
        """Unplaced station with directions and distances to >= 2 placed points."""
        for cl, ds in self.lookups.sets.items():
            st = ds[0].from_id
            if st in self.xy:
                continue
            local, world = [], []
            for o in ds:
                if o.to_id in self.xy:
                    d = self._hdist(st, o.to_id)
                    if d is not None:
                        local.append(self.geometry.polar(o.value[0], d))
                        world.append(self.xy[o.to_id])
            if len(local) >= 2:
                lc, wc = np.array(local), np.array(world)
                ml, mw = lc.mean(0), wc.mean(0)
                h = (lc - ml).T @ (wc - mw)
                uu, _, vt = np.linalg.svd(h)
                r = vt.T @ np.diag([1.0, np.sign(np.linalg.det(vt.T @ uu.T))]) @ uu.T
                self.xy[st] = mw - r @ ml

    def _resections(self):
        """Unplaced station with directions to >= 3 placed points: Gauss-Newton from
        several starts around the targets."""
        for cl, ds in self.lookups.sets.items():
            st = ds[0].from_id
            if st in self.xy:
                continue
            tg = [(self.xy[o.to_id], o.value[0]) for o in ds if o.to_id in self.xy]
            if len(tg) < 3:
                continue
            pts = np.array([t[0] for t in tg])
            obs = np.array([t[1] for t in tg])
            c = pts.mean(0)
            rad = np.max(np.linalg.norm(pts - c, axis=1))
            best = None
            for k in range(9):
                p = c + (0 if k == 0 else rad * np.array([math.cos(k * math.pi / 4), math.sin(k * math.pi / 4)]))
                w = 0.0
                for _ in range(30):
                    d = pts - p
                    a, gx, gy = self.geometry.bearing(d[:, 0], d[:, 1])
                    w = float(np.angle(np.mean(np.exp(1j * (a - obs)))))
                    res = wrap_angle(a - w - obs)
                    jm = np.column_stack([-gx, -gy, -np.ones(len(obs))])
                    step = np.linalg.lstsq(jm, -res, rcond=None)[0]
                    p = p + step[:2]
                    if np.linalg.norm(step[:2]) < 1e-6:
                        break
                d = pts - p
                a, _, _ = self.geometry.bearing(d[:, 0], d[:, 1])
                err = float(np.sum(wrap_angle(a - w - obs) ** 2))
                if np.all(np.isfinite(p)) and (best is None or err < best[0]):
                    best = (err, p)
            if best is not None and best[0] < 1e-6 * len(obs):
                self.xy[st] = best[1]
