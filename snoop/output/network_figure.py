"""The network plot of reports (matplotlib's Agg renderer, no pyplot state): points
(fixed ones as triangles), every observation as a grey line, residuals to scale as
bars (along the line for distances and height differences, across it at the target
for directions, azimuths and angles, the horizontal part for GNSS vectors and
observed coordinates), observations with |w| above the critical value in orange,
eliminated ones red and dashed. A levelling network without plan coordinates is drawn
on a circle in input order; a GNSS network in geocentric X, Y, Z in local east and
north from its centroid. The frame holds every point with its label and residual bar;
the legend sits outside it, the scale bar in a band below the points."""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from snoop.data.network import Kind
from snoop.output.figures import BLUE, GREY, ORANGE, RED, nice_step
from snoop.statistics import BMethod, normal_critical, observation_statistics

EARTH = (6.3e6, 6.4e6)      # |X| of geocentric coordinates [m]: about the earth's radius
GRS80_A, GRS80_F = 6378137.0, 1 / 298.257222101


def geocentric(model, xyz) -> bool:
    """Whether the network's coordinates are geocentric X, Y, Z (a GNSS network: only
    vectors and observed coordinates, the points about an earth radius from the
    origin): its plan is then drawn in local east / north, not in X / Y."""
    kinds = {model.observations.kind[i] for i in range(len(model.observations)) if not model.observations.constraint[i]}
    if not kinds or not kinds <= {Kind.VECTOR, Kind.COORDINATE}:
        return False
    ok = np.isfinite(xyz).all(axis=1)
    if not ok.any():
        return False
    r = float(np.median(np.linalg.norm(xyz[ok], axis=1)))
    return EARTH[0] < r < EARTH[1]


def local_frame(xyz) -> tuple:
    """(origin, rows east, north, up) of the local frame at the centroid of geocentric
    points ``xyz`` (GRS80 geodetic latitude; the plan of a GNSS network)."""
    origin = np.nanmean(xyz, axis=0)
    x, y, z = origin
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    e2 = GRS80_F * (2 - GRS80_F)
    lat = math.atan2(z, p * (1 - e2))
    for _ in range(5):                                  # the geodetic latitude, iterated
        n = GRS80_A / math.sqrt(1 - e2 * math.sin(lat) ** 2)
        h = p / math.cos(lat) - n
        lat = math.atan2(z, p * (1 - e2 * n / (n + h)))
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    east = np.array([-so, co, 0.0])
    north = np.array([-sl * co, -sl * so, cl])
    up = np.array([cl * co, cl * so, sl])
    return origin, np.vstack([east, north, up])


def _plan(model, xyz) -> tuple:
    """Plan positions of the points and the axis labels: x, y (north up: y to the right
    when x is north); geocentric coordinates in local east / north from their centroid;
    a circle where the network has no plan coordinates. The third item turns a residual
    (vx, vy, vz) into the plan (2 x 3)."""
    xy = xyz[:, :2].copy()
    if not np.isfinite(xy).all(axis=1).any():
        n = len(xy)
        t = 2 * math.pi * np.arange(n) / max(n, 1)
        return (np.column_stack([np.cos(t), np.sin(t)]) * 1000.0,
                ("(no plan coordinates: the points on a circle in input order)", ""), np.zeros((2, 3)))
    if geocentric(model, xyz):
        origin, enu = local_frame(xyz)
        full = xyz.copy()
        full[~np.isfinite(full).all(axis=1)] = origin
        plan = (full - origin) @ enu[:2].T
        return plan, ("east [m] (local, from the centroid; geocentric X, Y, Z turned)", "north [m] (local)"), enu[:2]
    xy[~np.isfinite(xy).all(axis=1)] = np.nanmean(xy, axis=0)
    g = model.base_model.geometry
    dne = xy @ g.m.T          # (north, east)
    turn = np.zeros((2, 3))
    turn[:, :2] = np.array([g.m[1], g.m[0]])        # (east, north) = (m[1], m[0]) @ (vx, vy)
    return np.column_stack([dne[:, 1], dne[:, 0]]), ("east [m]", "north [m]"), turn      # east right, north up


def network_overview(model, result, title: str, flagged=(), eliminated=(), critical: float | None = None) -> Figure:
    """The plot of one run (module doc). ``flagged``: (kind, group, point, components)
    of this run's suspects; ``eliminated``: Elimination records to mark; ``critical``:
    the |w| above which an observation is drawn orange (default: at the default
    alpha0; reports pass the run's, snoop.output.presenter.critical_w)."""
    xyz = model.base_model.coordinates(result.x)
    plan, (xlabel, ylabel), turn = _plan(model, xyz)
    obs = model.observations
    st = observation_statistics(result)
    crit = normal_critical(BMethod().alpha0) if critical is None else critical
    ext = float(max(np.ptp(plan[:, 0]), np.ptp(plan[:, 1]), 1.0))
    ifr = np.array([model.base_model.point_index.get(p, -1) if p is not None else -1 for p in model.base_model.obs_from])
    ito = np.array([model.base_model.point_index.get(p, -1) if p is not None else -1 for p in model.base_model.obs_to])
    iri = np.array([model.base_model.point_index.get(p, -1) if p is not None else -1 for p in model.base_model.obs_right])
    ito = np.where(ito >= 0, ito, iri)
    flagged_keys = {(str(k), str(g), str(p)) for k, g, p, _ in flagged}
    elim_keys = {(str(e.kind), str(e.group), str(e.listed_point)) for e in eliminated}
    fig = Figure(figsize=(8.2, 6.6))
    ax = fig.add_subplot(1, 1, 1)
    base, vec, colour = [], [], []
    for i in range(len(obs)):
        if obs.constraint[i] or ifr[i] < 0:
            continue
        a, b = plan[ifr[i]], plan[ito[i]] if ito[i] >= 0 else plan[ifr[i]]
        key = (str(obs.kind[i]), str(obs.group[i]), str(obs.point[i]))
        is_elim = key in elim_keys or not result.active[i]
        is_flag = key in flagged_keys or (result.active[i] and abs(np.nan_to_num(st.w[i])) > crit)
        style = dict(color=RED, lw=1.2, ls="--", zorder=2) if is_elim else (
            dict(color=ORANGE, lw=1.2, zorder=2) if is_flag else dict(color=GREY, lw=0.6, zorder=1))
        if ito[i] != ifr[i]:
            ax.plot([a[0], b[0]], [a[1], b[1]], **style)
        d = b - a
        length = float(np.hypot(*d))
        u = d / length if length > 0 else np.array([1.0, 0.0])
        nrm = np.array([-u[1], u[0]])
        v = result.v[i]
        kind = obs.kind[i]
        if kind in (Kind.DISTANCE, Kind.S_DISTANCE, Kind.HEIGHT_DIFF):
            base.append((a + b) / 2)
            vec.append(v * u)
        elif kind in (Kind.DIRECTION, Kind.AZIMUTH, Kind.ANGLE, Kind.Z_ANGLE):
            hd = float(np.hypot(*(xyz[ito[i], :2] - xyz[ifr[i], :2]))) if np.isfinite(xyz[ito[i], :2]).all() else length
            base.append(b if kind != Kind.Z_ANGLE else (a + b) / 2)
            vec.append(v * hd * nrm)
        elif obs.component[i] in "xyz" and kind in (Kind.VECTOR, Kind.COORDINATE):
            # the plan part of a vector / an observed point: one arrow for its components
            unit = [j for j in range(max(i - 2, 0), min(i + 3, len(obs))) if obs.test_unit[j] == obs.test_unit[i]]
            if i != unit[0]:
                continue
            v3 = np.zeros(3)
            for j in unit:
                v3["xyz".index(obs.component[j])] = result.v[j]
            base.append(b if kind == Kind.VECTOR else a)
            vec.append(turn @ v3)
        else:
            continue
        colour.append(RED if is_elim else (ORANGE if is_flag else BLUE))
    base = np.array(base).reshape(-1, 2)
    vec = np.array(vec).reshape(-1, 2)
    lengths = np.hypot(vec[:, 0], vec[:, 1])
    typical = float(np.percentile(lengths, 90)) if len(lengths) else 0.0
    factor = nice_step(0.04 * ext / typical) if typical > 0 else 1.0
    drawn = vec * factor
    cap = 0.12 * ext
    dl = np.hypot(drawn[:, 0], drawn[:, 1])
    long_ = dl > cap
    drawn[long_] *= (cap / dl[long_])[:, None]
    if len(base):
        ax.quiver(base[:, 0], base[:, 1], drawn[:, 0], drawn[:, 1], angles="xy", scale_units="xy", scale=1,
                  color=colour, width=0.003, zorder=3)
    fixed = np.array([bool(model.base_model.network.points[p].fix) for p in model.base_model.point_ids])
    ax.plot(plan[~fixed, 0], plan[~fixed, 1], "o", color="black", ms=3, zorder=4, label="adjusted point")
    if fixed.any():
        ax.plot(plan[fixed, 0], plan[fixed, 1], "^", mfc="black", mec="black", ms=7, zorder=4, label="fixed point")
    if len(model.base_model.point_ids) <= 60:
        for k, pid in enumerate(model.base_model.point_ids):
            ax.annotate(pid, plan[k], xytext=(3, 3), textcoords="offset points", fontsize=7, zorder=5)
    # the frame: every point, its label and the residual bars inside, a band below for the scale bar
    tips = np.vstack([plan, base + drawn]) if len(base) else plan
    (x_lo, y_lo), (x_hi, y_hi) = tips.min(axis=0), tips.max(axis=0)
    ax.set_xlim(x_lo - 0.06 * ext, x_hi + 0.10 * ext)
    ax.set_ylim(y_lo - 0.17 * ext, y_hi + 0.08 * ext)
    # scale bar of the residuals, in that band
    bar = nice_step(0.15 * ext / factor) if factor > 0 else 0.0
    x0, y0 = x_lo, y_lo - 0.08 * ext
    ax.plot([x0, x0 + bar * factor], [y0, y0], color=BLUE, lw=2)
    unit = "m" if bar >= 1 else "mm"
    ax.text(x0, y0 - 0.015 * ext, f"residual {bar if unit == 'm' else bar * 1e3:g} {unit} (drawn x {factor:g})",
            fontsize=8, color=BLUE, va="top")
    ax.set_aspect("equal")                 # the box fits the limits: every point stays inside
    ax.ticklabel_format(useOffset=False, style="plain")
    ax.tick_params(labelsize=7)
    ax.set_title(title, fontsize=10)
    # outside the axes: a legend inside would hide the points under it
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    return fig
