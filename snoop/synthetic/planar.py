"""Regular horizontal blocks of independent models (the paper's geometry scaled up).

``make_planar_block(strips, models)`` lays models of ``base`` x ``height`` metres
(Schneider's block: about 630 m x 1070 m) in ``strips`` strips of ``models`` models.
Every model has 6 points on its two transition lines (top, middle, bottom): tie points
between neighbours along the strip, 4-fold points between strips. Control points lie
around the block's edge, one every ``control_spacing`` models, and in every corner.
Each model is measured in its own frame: a random planar similarity of the truth plus
Gaussian noise of ``sigma`` metres (ground scale); control coordinates get noise too.
``inject_blunders`` adds errors in the model frame, so they show in both ground
coordinates, as real measuring errors do.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from snoop.adjustment import adjust
from snoop.data.planar import ControlPoint, Measurement, PlanarCase
from snoop.models.planar import PlanarBlockModel
from snoop.statistics import BMethod, observation_statistics
from snoop.synthetic import Sample


@dataclass
class SyntheticPlanar:
    case: PlanarCase
    truth: dict                    # point -> (X, Y)
    similarity: dict               # model -> (a, b, c, d) mapping model -> ground
    blunders: list                 # (kind, model or "control", point, dx, dy) in ground metres


def make_planar_block(strips: int, models: int, seed: int = 0, sigma: float = 0.1,
                      base: float = 630.0, height: float = 1070.0, control_spacing: int = 2,
                      origin=(770000.0, 2048000.0), sigma0: float | None = None) -> SyntheticPlanar:
    rng = np.random.default_rng(seed)
    truth = {}

    def pid(i, j):  # i: transition line along the strip (0..models), j: level (0..2*strips)
        return f"{i + 1}{j + 1:04d}" if False else str(10000 * (j + 1) + i + 1)

    for i in range(models + 1):
        for j in range(2 * strips + 1):
            X = origin[0] + i * base + rng.normal(0, 20)
            Y = origin[1] + j * height / 2 + rng.normal(0, 20)
            truth[pid(i, j)] = (X, Y)
    measurements, similarity = [], {}
    for s in range(strips):
        for k in range(models):
            mid = f"{s + 1}{k + 1:03d}"
            angle = rng.uniform(-np.pi, np.pi)
            scale = rng.uniform(0.9, 1.1)
            a, b = scale * np.cos(angle), scale * np.sin(angle)
            c, d = rng.uniform(-1e4, 1e4), rng.uniform(-1e4, 1e4)
            similarity[mid] = (a, b, c, d)   # ground = [a -b; b a] model + (c, d)
            det = a * a + b * b
            for i in (k, k + 1):
                for j in (2 * s, 2 * s + 1, 2 * s + 2):
                    p = pid(i, j)
                    X, Y = truth[p]
                    X += rng.normal(0, sigma)
                    Y += rng.normal(0, sigma)
                    # inverse similarity: model = R^-1 (ground - t) / scale^2 ...
                    dx, dy = X - c, Y - d
                    x = (a * dx + b * dy) / det
                    y = (-b * dx + a * dy) / det
                    n_models = _fold(i, j, models, strips)
                    measurements.append(Measurement(model=mid, point=p, x=x, y=y, code=f"TP {n_models}"))
    control = []
    for i in range(models + 1):
        for j in range(2 * strips + 1):
            edge_x = i in (0, models)
            edge_y = j in (0, 2 * strips)
            if not (edge_x or edge_y):
                continue
            along = (i % control_spacing == 0 or i == models) if edge_y else (j % (2 * control_spacing) == 0 or j == 2 * strips)
            if edge_x and edge_y or along:
                X, Y = truth[pid(i, j)]
                control.append(ControlPoint(point=pid(i, j), X=X + rng.normal(0, sigma), Y=Y + rng.normal(0, sigma)))
    ctrl_ids = {c.point for c in control}
    measurements = [replace(m, code=m.code.replace("TP", "HO")) if m.point in ctrl_ids else m for m in measurements]
    case = PlanarCase(name=f"synthetic-{strips}x{models}-seed{seed}", directory=Path("."),
                      sigma0=sigma if sigma0 is None else sigma0, measurements=measurements, control=control,
                      description=f"synthetic block {strips} strips x {models} models, seed {seed}",
                      model_columns=["model", "point", "x", "y", "code"], control_columns=["point", "X", "Y"])
    return SyntheticPlanar(case, truth, similarity, [])


def _fold(i, j, models, strips):
    n_i = 1 if i in (0, models) else 2
    n_j = 2 if (j % 2 == 0 and 0 < j < 2 * strips) else 1
    return n_i * n_j


def inject_blunders(block: SyntheticPlanar, count: int, size, seed: int = 0,
                    control_share: float = 0.0) -> SyntheticPlanar:
    """Add ``count`` gross errors; ``size(kind, index) -> metres`` or a number (ground
    metres). Model-point errors are made in the model frame (a random direction there),
    control errors in the given coordinates. Errors go to distinct, non-neighbouring
    measurements. Returns a new SyntheticPlanar with ``blunders`` listed."""
    rng = np.random.default_rng(10_000 + seed)
    ms = list(block.case.measurements)
    ctrl = list(block.case.control)
    blunders = []
    used_points = set()
    used_models = set()
    neighbours = {}
    models_of = {}
    for m in ms:
        models_of.setdefault(m.point, set()).add(m.model)
    for pts in models_of.values():
        for a in pts:
            neighbours.setdefault(a, set()).update(pts)

    def near(models):
        return any(neighbours.get(m, {m}) & used_models for m in models)

    tries = 0
    while len(blunders) < count and tries < 100 * count:
        tries += 1
        kind = "control" if rng.random() < control_share else "model-point"
        if kind == "control":
            k = int(rng.integers(len(ctrl)))
            c = ctrl[k]
            if c.point in used_points or near(models_of.get(c.point, ())):
                continue
            mag = size(kind, k) if callable(size) else float(size)
            ang = rng.uniform(0, 2 * np.pi)
            ddx, ddy = mag * np.cos(ang), mag * np.sin(ang)
            ctrl[k] = replace(c, X=c.X + ddx, Y=c.Y + ddy)
            used_points.add(c.point)
            used_models.update(models_of.get(c.point, ()))
            blunders.append(("control", "control", c.point, ddx, ddy))
        else:
            k = int(rng.integers(len(ms)))
            m = ms[k]
            if m.point in used_points or near(models_of[m.point]):
                continue
            mag = size(kind, k) if callable(size) else float(size)
            a, b, _, _ = block.similarity[m.model]
            scale = np.hypot(a, b)
            ang = rng.uniform(0, 2 * np.pi)
            # error in the model frame of ground length mag
            ex, ey = mag * np.cos(ang) / scale, mag * np.sin(ang) / scale
            ms[k] = replace(m, x=m.x + ex, y=m.y + ey)
            gx, gy = a * ex - b * ey, b * ex + a * ey
            used_points.add(m.point)
            used_models.update(models_of[m.point])
            blunders.append(("model-point", m.model, m.point, gx, gy))
    case = block.case.copy(measurements=ms, control=ctrl, name=block.case.name + f"-blunders{count}")
    return SyntheticPlanar(case, block.truth, block.similarity, blunders)


def mdb_sizes(block: SyntheticPlanar, factor: float, bmethod=None):
    """A ``size`` function for inject_blunders: ``factor`` x the MDB (the larger of the
    point's x and y MDBs in the clean block), in ground metres."""
    model = PlanarBlockModel(block.case)
    res = adjust(model, block.case.sigma0)
    st = observation_statistics(res, bmethod or BMethod())
    ctrl_index = {c.point: k for k, c in enumerate(block.case.control)}

    def size(kind, k):
        if kind == "control":
            idx = model.observation_of_control[block.case.control[k].point]
        else:
            idx = model.observation_of_measurement[k]
        mdb = np.max(st.mdb[list(idx)]) if min(idx) >= 0 else np.inf
        f = factor(kind, k) if callable(factor) else factor
        return f * mdb if np.isfinite(mdb) else 0.0
    del ctrl_index
    return size


def score(screening, blunders: list) -> dict:
    """Recall and false eliminations of a screening against the injected blunders.

    A blunder counts as found when its unit (model measurement or control point) was
    eliminated, or when the eliminated unit names it in ``ambiguous_with`` (the two
    tests cannot be told apart: a tie point in two models, a control point measured
    once). Every other elimination that is kept out is a false elimination."""
    def key(kind, group, point):
        return (kind, "control" if kind == "control" else str(group), str(point))

    wanted = {key(k, g, p) for k, g, p, *_ in blunders}
    found = set()
    false = []
    for e in screening.kept_out:
        keys = {key(e.kind, e.group, e.point)}
        keys |= {key(a["kind"], a["group"], a["point"]) for a in e.ambiguous_with}
        hit = keys & wanted
        if hit:
            found |= hit
        else:
            false.append(e)
    return {"blunders": len(wanted), "found": len(found), "false": len(false),
            "missed": sorted(wanted - found), "false_items": [(e.kind, e.group, e.point) for e in false]}


def planar_sample(directory: Path, seed: int = 3) -> Sample:
    """A 2 x 4 model block (sigma 0.1 m) with a 3 m error in one model measurement."""
    block = inject_blunders(make_planar_block(2, 4, seed=seed), 1, 3.0, seed=seed)
    return Sample(block.case, {tuple(b[:3]) for b in block.blunders})


def inject_multi_blunders(block: SyntheticPlanar, count: int, lo: float = 1.0, hi: float = 3.0, seed: int = 0,
                          pair_share: float = 0.4, control_share: float = 0.0,
                          opposite_share: float = 0.5) -> SyntheticPlanar:
    """Add ``count`` gross errors of ``lo``..``hi`` ground metres (uniform), some of them
    two in one model (issue 21: model 304 with +2.81 m and -2.81 m in x on two of its
    points).

    ``round(pair_share * count / 2)`` pairs: two different points of one model. A pair is
    "opposite" with probability ``opposite_share`` (one magnitude, along the model's x or
    y axis, +mag on one point and -mag on the other), else two independent errors in
    random directions. The remaining errors are single: on control points with
    probability ``control_share`` (in the given coordinates), else on a model
    measurement in a random direction. Model errors are made in the model frame as
    :func:`inject_blunders` makes them (ground length ``mag``). Every error is on its
    own point (a point hit in one model is not hit in another, nor as control), and only
    the two errors of a pair share a model. Blunders are listed as inject_blunders lists
    them (("model-point", model, point, gx, gy) in ground metres, or ("control",
    "control", point, dX, dY)), a pair's two one after the other. Deterministic by
    ``seed``; ``block`` is not modified."""
    if count < 0 or not 0 <= pair_share <= 1 or lo > hi:
        raise ValueError("count >= 0, 0 <= pair_share <= 1 and lo <= hi wanted")
    rng = np.random.default_rng(40_000 + seed)
    ms = list(block.case.measurements)
    ctrl = list(block.case.control)
    n_pairs = min(int(round(pair_share * count / 2)), count // 2)
    n_single = count - 2 * n_pairs
    by_model = {}
    for k, m in enumerate(ms):
        by_model.setdefault(m.model, []).append(k)
    models_of = {}
    for m in ms:
        models_of.setdefault(m.point, set()).add(m.model)
    model_ids = list(by_model)
    used_points, used_models = set(), set()
    blunders = []

    def hit(k, ex, ey):
        """Add (ex, ey) model-frame metres to measurement k; its blunder record."""
        m = ms[k]
        a, b, _, _ = block.similarity[m.model]
        ms[k] = replace(m, x=m.x + ex, y=m.y + ey)
        used_points.add(m.point)
        used_models.add(m.model)
        return ("model-point", m.model, m.point, float(a * ex - b * ey), float(b * ex + a * ey))

    def random_error(model):
        a, b, _, _ = block.similarity[model]
        scale = np.hypot(a, b)
        mag, ang = rng.uniform(lo, hi), rng.uniform(0, 2 * np.pi)
        return mag * np.cos(ang) / scale, mag * np.sin(ang) / scale

    tries = 0
    while len(blunders) < 2 * n_pairs and tries < 100 * count:
        tries += 1
        mid = model_ids[int(rng.integers(len(model_ids)))]
        free = [k for k in by_model[mid] if ms[k].point not in used_points]
        if mid in used_models or len(free) < 2:
            continue
        k1, k2 = (free[int(i)] for i in rng.choice(len(free), 2, replace=False))
        if rng.random() < opposite_share:
            a, b, _, _ = block.similarity[mid]
            mag = rng.uniform(lo, hi) / np.hypot(a, b)
            axis = int(rng.integers(2))
            e = (mag, 0.0) if axis == 0 else (0.0, mag)
            blunders += [hit(k1, *e), hit(k2, -e[0], -e[1])]
        else:
            blunders += [hit(k1, *random_error(mid)), hit(k2, *random_error(mid))]
    tries = 0
    while len(blunders) < 2 * n_pairs + n_single and tries < 100 * count:
        tries += 1
        if ctrl and rng.random() < control_share:
            k = int(rng.integers(len(ctrl)))
            c = ctrl[k]
            if c.point in used_points:
                continue
            mag, ang = rng.uniform(lo, hi), rng.uniform(0, 2 * np.pi)
            ddx, ddy = mag * np.cos(ang), mag * np.sin(ang)
            ctrl[k] = replace(c, X=c.X + ddx, Y=c.Y + ddy)
            used_points.add(c.point)
            blunders.append(("control", "control", c.point, float(ddx), float(ddy)))
        else:
            k = int(rng.integers(len(ms)))
            m = ms[k]
            if m.point in used_points or m.model in used_models:
                continue
            blunders.append(hit(k, *random_error(m.model)))
    if len(blunders) < count:
        raise ValueError(f"room for {len(blunders)} of {count} blunders only in {block.case.name}")
    case = block.case.copy(measurements=ms, control=ctrl, name=block.case.name + f"-multi{count}")
    return SyntheticPlanar(case, block.truth, block.similarity, blunders)


def blunder_mdb_factors(block: SyntheticPlanar, bad, bmethod=None) -> list:
    """Each blunder's size in MDBs: its ground length over the MDB of the hit unit in
    the clean ``block`` (the larger of its x and y MDBs, as :func:`mdb_sizes` takes
    it); ``bad`` is the SyntheticPlanar with the blunders (or their list). In the
    blunders' order; 0.0 for a unit the clean block cannot test (infinite MDB)."""
    blunders = bad.blunders if isinstance(bad, SyntheticPlanar) else list(bad)
    model = PlanarBlockModel(block.case)
    res = adjust(model, block.case.sigma0)
    st = observation_statistics(res, bmethod or BMethod())
    index = {(m.model, m.point): k for k, m in enumerate(block.case.measurements)}
    out = []
    for kind, group, point, gx, gy in blunders:
        if kind == "control":
            idx = list(model.observation_of_control.get(point, (-1,)))
        else:
            idx = list(model.observation_of_measurement[index[(group, point)]])
        mdb = float(np.max(st.mdb[idx])) if min(idx) >= 0 else np.inf
        out.append(float(np.hypot(gx, gy) / mdb) if np.isfinite(mdb) and mdb > 0 else 0.0)
    return out
