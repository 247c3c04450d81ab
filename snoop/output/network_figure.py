"""The network plot of reports (matplotlib's Agg renderer, no pyplot state): points
(fixed ones as triangles), every observation as a grey line, residuals to scale as
bars (along the line for distances and height differences, across it at the target
for directions, azimuths and angles, the horizontal part for GNSS vectors and
observed coordinates), observations with |w| above the critical value in orange,
eliminated ones red and dashed. A levelling network without plan coordinates is drawn
on a circle in input order."""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from snoop.data.network import Kind
from snoop.output.figures import BLUE, GREY, ORANGE, RED, _nice
from snoop.statistics import BMethod, normal_critical, observation_statistics


def _plan(model, xyz) -> np.ndarray:
    """Plan positions of the points: x, y (north up: y to the right when x is north),
    or a circle where the network has no plan coordinates."""
    xy = xyz[:, :2].copy()
    if not np.isfinite(xy).all(axis=1).any():
        n = len(xy)
        t = 2 * math.pi * np.arange(n) / max(n, 1)
        return np.column_stack([np.cos(t), np.sin(t)]) * 1000.0
    xy[~np.isfinite(xy).all(axis=1)] = np.nanmean(xy, axis=0)
    g = model.base_model.geometry
    dne = xy @ g.m.T          # (north, east)
    return np.column_stack([dne[:, 1], dne[:, 0]])      # plot east to the right, north up


def network_overview(model, result, title: str, flagged=(), eliminated=()) -> Figure:
    """The plot of one run (module doc). ``flagged``: (kind, group, point, components)
    of this run's suspects; ``eliminated``: Elimination records to mark."""
    xyz = model.base_model.coordinates(result.x)
    plan = _plan(model, xyz)
    obs = model.observations
    st = observation_statistics(result)
    crit = normal_critical(BMethod().alpha0)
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
        elif obs.component[i] in "xy" and kind in (Kind.VECTOR, Kind.COORDINATE):
            # the horizontal part of a vector / an observed point: one arrow for x and y
            if obs.component[i] != "x":
                continue
            j = i + 1
            vy = result.v[j] if j < len(obs) and obs.test_unit[j] == obs.test_unit[i] else 0.0
            dne = model.base_model.geometry.m @ np.array([v, vy])
            base.append(b if kind == Kind.VECTOR else a)
            vec.append(np.array([dne[1], dne[0]]))
        else:
            continue
        colour.append(RED if is_elim else (ORANGE if is_flag else BLUE))
    base = np.array(base).reshape(-1, 2)
    vec = np.array(vec).reshape(-1, 2)
    lengths = np.hypot(vec[:, 0], vec[:, 1])
    typical = float(np.percentile(lengths, 90)) if len(lengths) else 0.0
    factor = _nice(0.04 * ext / typical) if typical > 0 else 1.0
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
    # scale bar of the residuals
    bar = _nice(0.15 * ext / factor) if factor > 0 else 0.0
    x0, y0 = plan[:, 0].min(), plan[:, 1].min() - 0.06 * ext
    ax.plot([x0, x0 + bar * factor], [y0, y0], color=BLUE, lw=2)
    unit = "m" if bar >= 1 else "mm"
    ax.text(x0, y0 - 0.03 * ext, f"residuals: {bar if unit == 'm' else bar * 1e3:g} {unit} "
                                 f"(angles as displacement at the target), x {factor:g}", fontsize=8, color=BLUE)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper right", fontsize=7)
    ax.set_xlabel("east [m]" if model.base_model.network.axes_xy else "")
    ax.set_ylabel("north [m]")
    return fig
