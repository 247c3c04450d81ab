"""Figures of the report, drawn with matplotlib's Agg renderer (no display, no pyplot
state): the planar block overview (the paper's Abb. 1 and 2: model outlines as the
convex hull of each model's points, points, residual vectors to scale with a scale bar,
flagged and eliminated points marked), sigma0 per run, and the distribution of w
against N(0, 1). Which model gets which overview is its presenter's business
(:mod:`snoop.output.presenter`).
"""
from __future__ import annotations

import io
import math

import numpy as np
from matplotlib.figure import Figure

from snoop.statistics import normal_critical, observation_statistics

RED, ORANGE, BLUE, GREY = "#c0392b", "#e67e22", "#1f5fa8", "#9aa5b1"


def png_bytes(fig: Figure, dpi: int = 100) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return buf.getvalue()


def nice_step(x: float) -> float:
    """1, 2 or 5 times a power of ten, at most x."""
    if not x > 0 or not math.isfinite(x):
        return 1.0
    e = math.floor(math.log10(x))
    for m in (5, 2, 1):
        if m * 10 ** e <= x:
            return m * 10 ** e
    return 10 ** e


def convex_hull(points: np.ndarray) -> np.ndarray | None:
    """Convex hull (closed polygon) of 2-D points; None for fewer than 2 points."""
    pts = np.unique(np.asarray(points, float), axis=0)
    if len(pts) < 2:
        return None
    if len(pts) < 3:
        return np.vstack([pts, pts[:1]])
    # Andrew's monotone chain: robust for collinear points, no scipy.spatial needed
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    hull = np.array(lower[:-1] + upper[:-1])
    return np.vstack([hull, hull[:1]])


def block_overview(model, result, title: str, flagged=(), eliminated=()) -> Figure:
    """Planar block: model outlines, points and residual vectors of one run.

    ``flagged``: (model, point) pairs with a CHV digit in this run; ``eliminated``:
    Elimination records to mark (point ids are marked wherever they appear)."""
    case = model.base_model.case
    active = result.active
    xy = model.base_model.transformed(result.x)
    fig = Figure(figsize=(8.2, 6.6))
    ax = fig.add_subplot(1, 1, 1)
    ext = float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1]), 1.0))
    # model outlines
    for mid in model.base_model.model_ids:
        ks = [k for k, m in enumerate(case.measurements) if m.model == mid]
        hull = convex_hull(xy[ks])
        if hull is not None:
            ax.plot(hull[:, 0], hull[:, 1], color=GREY, lw=0.9, zorder=1)
            ax.fill(hull[:, 0], hull[:, 1], color=GREY, alpha=0.06, zorder=0)
            c = xy[ks].mean(axis=0)
            ax.text(c[0], c[1], mid, color="#6b7785", fontsize=9, ha="center", va="center", zorder=1)
    # residual vectors of the model points (adjusted = transformed + v)
    base, vec = [], []
    for k, (ix, iy) in enumerate(model.base_model.observation_of_measurement):
        if ix < 0 or not (active[ix] and active[iy]):
            continue
        base.append(xy[k])
        vec.append((result.v[ix], result.v[iy]))
    for p, (ix, iy) in model.base_model.observation_of_control.items():
        if active[ix] and active[iy]:
            c = model.base_model.control[p]
            base.append((c.X, c.Y))
            vec.append((result.v[ix], result.v[iy]))
    base, vec = np.array(base).reshape(-1, 2), np.array(vec).reshape(-1, 2)
    length = np.hypot(vec[:, 0], vec[:, 1])
    typical = float(np.percentile(length, 90)) if len(length) else 0.0
    factor = nice_step(0.035 * ext / typical) if typical > 0 else 1.0
    cap = 0.12 * ext
    drawn = vec * factor
    dl = np.hypot(drawn[:, 0], drawn[:, 1])
    long_ = dl > cap
    drawn[long_] *= (cap / dl[long_])[:, None]
    if len(base):
        ok = ~long_
        ax.quiver(base[ok, 0], base[ok, 1], drawn[ok, 0], drawn[ok, 1], angles="xy", scale_units="xy", scale=1,
                  color=BLUE, width=0.0028, zorder=3)
        if long_.any():
            ax.quiver(base[long_, 0], base[long_, 1], drawn[long_, 0], drawn[long_, 1], angles="xy",
                      scale_units="xy", scale=1, color=RED, width=0.0035, zorder=4)
            for b, d, L in zip(base[long_], drawn[long_], length[long_]):
                ax.text(b[0] + d[0], b[1] + d[1], f"{L:.1f} m", color=RED, fontsize=7, zorder=5)
    # points
    pts = model.base_model.point_coordinates(result.x)
    tie = np.array([xy_ for p, xy_ in pts.items() if p not in model.base_model.control]).reshape(-1, 2)
    ax.plot(tie[:, 0], tie[:, 1], ".", color="black", ms=3, zorder=2, label="tie point")
    for group, face in ((1, "black"), (2, "none")):
        cp = np.array([pts[p] for p, c in model.base_model.control.items() if p in pts and
                       (active[model.base_model.observation_of_control[p][0]] or
                        active[model.base_model.observation_of_control[p][1]]) == (group == 1)]).reshape(-1, 2)
        if len(cp):
            ax.plot(cp[:, 0], cp[:, 1], "^", mfc=face, mec="black", ms=7, zorder=2,
                    label="control point" if group == 1 else "control point, weight 0")
    singles = [k for k in range(len(case.measurements))
               if model.base_model.observation_of_measurement[k][0] < 0 or case.measurements[k].original_point]
    if singles:
        ax.plot(xy[singles, 0], xy[singles, 1], "x", color="#555", ms=5, zorder=2, label="single point (SP)")
    # flagged and eliminated
    index = {(m.model, m.point): k for k, m in enumerate(case.measurements)}
    fl = [index[f] for f in flagged if f in index]
    if fl:
        ax.plot(xy[fl, 0], xy[fl, 1], "o", mfc="none", mec=ORANGE, ms=11, mew=1.6, zorder=6,
                label="CHV flag (|v| >= check value)")
    marked = set()
    for e in eliminated:
        p = e.point
        if p in marked:
            continue
        marked.add(p)
        where = [pts[p]] if p in pts else []
        where += [xy[k] for k, m in enumerate(case.measurements) if m.observes == p]
        if not where:
            continue
        w0 = np.array(where)
        ax.plot(w0[:, 0], w0[:, 1], "o", mfc="none", mec=RED, ms=16, mew=2.0, zorder=7,
                label="eliminated" if len(marked) == 1 else None)
        ax.annotate(p, w0[0], xytext=(9, 9), textcoords="offset points", color=RED, fontsize=10,
                    fontweight="bold", zorder=8)
    # scale bar for the residuals
    bar = nice_step(typical * 3) if typical > 0 else 1.0
    x0, y0 = xy[:, 0].min(), xy[:, 1].min() - 0.06 * ext
    ax.plot([x0, x0 + bar * factor], [y0, y0], color=BLUE, lw=3, solid_capstyle="butt")
    ax.text(x0, y0 - 0.012 * ext, f"residual {bar:g} m (x {factor:g});  longer than {cap / factor:.2g} m: "
                                  f"red, shortened", fontsize=8, va="top", color=BLUE)
    ax.set_aspect("equal", adjustable="datalim")
    ax.ticklabel_format(useOffset=False, style="plain")
    ax.tick_params(labelsize=7)
    ax.set_xlabel("X [m]", fontsize=8)
    ax.set_ylabel("Y [m]", fontsize=8)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.grid(alpha=0.2)
    return fig


def sigma0_plot(sr) -> Figure:
    """sigma0 of every run (log scale, in the case's unit: a bundle block's in px or um)
    against the a priori sigma0, with what each run eliminated. The labels stay inside
    the axes, below the title: the y range leaves room above the highest point."""
    from snoop.output.format import sigma0_scale
    factor, unit = sigma0_scale(sr.final_model)
    fig = Figure(figsize=(7.0, 3.4))
    ax = fig.add_subplot(1, 1, 1)
    runs = [r.run for r in sr.runs]
    s = [factor * r.sigma0 for r in sr.runs]
    ax.plot(runs, s, "-", color=GREY, zorder=1)
    for r, y in zip(sr.runs, s):
        ok = r.global_test["passed"]
        ax.plot([r.run], [y], "o", color="#2e8b57" if ok else RED, ms=7, zorder=2)
        label = ", ".join(f"{e.point} {e.component}" for e in r.eliminated)
        if r.reinstated:
            label = "put back " + ", ".join(r.reinstated)
        ax.annotate(f"{y:.3g}" + (f"\nthen out: {label}" if label else ""), (r.run, y),
                    xytext=(6, 4), textcoords="offset points", fontsize=7, va="bottom")
    prior = factor * sr.final_result.sigma0_prior
    ax.axhline(prior, color=BLUE, ls="--", lw=1)
    ax.text(runs[0], prior, f" a priori {prior:g}" + (f" {unit}" if unit else ""), color=BLUE, fontsize=7,
            va="top")
    finite = [v for v in s + [prior] if math.isfinite(v)]
    if finite and min(finite) > 0:
        from matplotlib.ticker import FuncFormatter, NullFormatter
        ax.set_yscale("log")
        lo, hi = math.log10(min(finite)), math.log10(max(finite))
        span = max(hi - lo, 0.05)
        # room for the two-line labels above the highest point and the prior's below it
        ax.set_ylim(10 ** (lo - 0.18 * span), 10 ** (hi + 0.5 * span))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}") if span < 1 else NullFormatter())
    ax.set_xticks(runs)
    ax.set_xlim(runs[0] - 0.3, runs[-1] + 0.9)
    ax.set_xlabel("adjustment run", fontsize=8)
    ax.set_ylabel("sigma0 (a posteriori)" + (f" [{unit}]" if unit else ""), fontsize=8)
    ax.set_title("sigma0 per run (red: global test rejects, green: passes)", fontsize=10, pad=8)
    ax.tick_params(labelsize=7)
    ax.tick_params(which="minor", labelsize=6)
    ax.grid(alpha=0.2, which="both")
    return fig


def w_histogram(sr) -> Figure:
    """Distribution of w (active, checkable observations) in the final run, with the
    first run's outline, against the density of N(0, 1)."""
    fig = Figure(figsize=(7.0, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    bm = sr.settings.bmethod()
    lim = 6.0
    bins = np.linspace(-lim, lim, 49)

    def ws(result):
        st = observation_statistics(result, bm)
        sel = result.active & (st.redundancy_numbers >= sr.settings.min_redundancy) & np.isfinite(st.w)
        return st.w[sel]

    final = ws(sr.final_result)
    first = ws(sr.runs[0].result) if sr.runs[0].result is not None else None
    ax.hist(np.clip(final, -lim, lim), bins=bins, density=True, color=BLUE, alpha=0.55,
            label=f"final run (n = {len(final)})")
    if first is not None and len(sr.runs) > 1:
        out = int(np.sum(np.abs(first) > lim))
        ax.hist(np.clip(first, -lim, lim), bins=bins, density=True, histtype="step", color=RED, lw=1.2,
                label=f"run 1 ({out} beyond +-{lim:g}, piled at the edges)")
    z = np.linspace(-lim, lim, 400)
    ax.plot(z, np.exp(-z * z / 2) / math.sqrt(2 * math.pi), color="black", lw=1.3, label="N(0, 1)")
    crit = normal_critical(sr.runs[-1].alpha)
    for c in (-crit, crit):
        ax.axvline(c, color=ORANGE, ls="--", lw=1)
    ax.text(crit, ax.get_ylim()[1] * 0.9, f" critical {crit:.2f}", color=ORANGE, fontsize=7)
    ax.set_xlabel("w (Baarda, a priori sigma0)", fontsize=8)
    ax.set_ylabel("density", fontsize=8)
    ax.set_title("distribution of w against N(0, 1)", fontsize=10)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=7, frameon=False)
    return fig
