"""The block plan of a bundle block's report: the images and the points of the clean
solution seen from above, the eliminations marked, drawn as SVG text (no matplotlib:
the plan of a 26 000-point block stays a small figure that the page shows as it is).

What it shows, in the two object axes along which the points spread most (an aerial
block: X and Y; the third axis is the viewing depth, dropped):

* the points: tie points as grey dots (a large block thinned to one dot per cell of
  the drawing, :data:`CELLS`), control points as black triangles, check points as
  hollow ones;
* the images: each projection centre as a blue square with the image's number, and
  the image's footprint, the convex hull of the points it sees, as a thin outline;
* the eliminations kept out (``ScreeningResult.kept_out``): an image point as a red
  ring at its object point and a red line along its ray to the projection centre; a
  control point (or the control-point hypothesis) as an orange diamond; a shift of an
  image or of a class of its marks, and an observed projection centre or attitude, as
  a red ring around the image's projection centre;
* a scale bar in the object unit and the legend below the drawing, where they hide
  nothing.

Every mark of an elimination is an element of class ``eliminated`` (``data-label``
names it), the drawing's border is the element of class ``frame``, the root ``<svg>``
has the id ``block-plan``: the report's browser test finds them there.
"""
from __future__ import annotations

import html
import math
from dataclasses import dataclass

import numpy as np

from snoop.output.figures import BLUE, ORANGE, RED, convex_hull, nice_step
from snoop.output.presenter import SvgFigure

PLOT_WIDTH, PLOT_HEIGHT = 760.0, 560.0     # the drawing area at most, px (one scale for both axes)
MARGIN = 30.0                              # around the drawing area
TITLE_HEIGHT, FOOT_HEIGHT = 30.0, 62.0     # above: the title; below: scale bar and legend
CELLS = 250                                # tie points: at most one dot per 1/CELLS of the drawing's width
LABELLED_IMAGES = 40                       # more images: only those with eliminations are numbered
AXES = "XYZ"
MIN_WIDTH = 640.0                          # the title and the legend need this much
LEGEND_COLUMN = 250.0                      # px per legend entry
LEGEND = [("square", BLUE, "projection centre (image number)"), ("dot", "#6b7785", "tie point"),
          ("triangle", "#1d2733", "control point"), ("hollow", "#1d2733", "check point"),
          ("ring", RED, "eliminated image point (its ray red)"), ("diamond", ORANGE, "eliminated control point"),
          ("big-ring", RED, "image with an eliminated shift or orientation")]


def _fmt(x: float) -> str:
    return f"{x:.1f}"


def _plan_axes(points: np.ndarray, centres: np.ndarray) -> tuple:
    """The two axes of the plan: the object axes along which the points spread most
    (their depth, the axis of least spread, is dropped); the projection centres when
    there are no points."""
    pts = points[np.isfinite(points).all(axis=1)]
    if len(pts) < 2:
        pts = centres[np.isfinite(centres).all(axis=1)]
    spread = np.ptp(pts, axis=0) if len(pts) else np.ones(3)
    drop = int(np.argmin(spread))
    return tuple(k for k in range(3) if k != drop)


class _Canvas:
    """Object plan coordinates to SVG pixels: one scale, y up."""

    def __init__(self, lo, hi):
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        ext = np.maximum(self.hi - self.lo, 1e-9)
        self.scale = float(min(PLOT_WIDTH / ext[0], PLOT_HEIGHT / ext[1]))
        self.width, self.height = float(ext[0] * self.scale), float(ext[1] * self.scale)
        self.x0, self.y0 = MARGIN, MARGIN + TITLE_HEIGHT

    def xy(self, p) -> tuple:
        p = np.asarray(p, float)
        return self.x0 + (p[..., 0] - self.lo[0]) * self.scale, self.y0 + (self.hi[1] - p[..., 1]) * self.scale


def _eliminations(sr, base) -> dict:
    """What to mark: image points (image, point), control points, images (whose centre
    is marked), each with the labels of the eliminations."""
    rays, control, images, other = {}, {}, {}, []
    images_of = {s: [i for i in base.image_ids if base.case.images[i].station == s] for s in base.station_ids}
    for e in sr.kept_out:
        kind = str(e.kind)
        h = e.hypothesis
        if h is not None:
            if h.type == "control-point":
                for p in dict.fromkeys(m.split()[3] for m in h.members if m.startswith("image ")):
                    control.setdefault(p, []).append(e.label)
            elif h.type in ("image-shift", "marks-shift"):
                for img in dict.fromkeys(m.split()[1] for m in h.members if m.startswith("image ")):
                    images.setdefault(img, []).append(e.label)
            else:
                other.append(e.label)
        elif kind == "image-point":
            rays.setdefault((str(e.group), str(e.point)), []).append(e.label)
        elif kind == "control":
            control.setdefault(str(e.point), []).append(e.label)
        elif kind in ("projection-centre", "attitude"):
            images.setdefault(str(e.group), []).append(e.label)
        elif kind == "eo":
            for img in images_of.get(str(e.group), []):
                images.setdefault(img, []).append(e.label)
        else:
            other.append(e.label)
    return {"rays": rays, "control": control, "images": images, "other": other}


def _centres(base, x) -> dict:
    """image -> its projection centre (object coordinates; the corrected camera
    position of a GNSS/IMU block)."""
    eo = base.effective_eo_matrix(x) if hasattr(base, "effective_eo_matrix") else base.full_eo_matrix(x)
    return {img: eo[base.station_index[base.case.images[img].station], :3] for img in base.image_ids}


def _footprints(base) -> dict:
    """image -> the indices of the points it sees (its footprint's corners come from
    them)."""
    obs = base.observations
    n = base.n_image_rows
    rows = np.flatnonzero(obs.component[:n] == "x")
    out: dict = {}
    groups, points = obs.group[rows], obs.point[rows]
    for img in base.image_ids:
        sel = points[groups == img]
        out[img] = [base.point_index[p] for p in sel if p in base.point_index]
    return out


@dataclass
class _Plan:
    """What the parts of one block plan draw from: the block (``base``), the points
    and the projection centres in the plan's two axes (``p2``, ``c2``; ``finite``: the
    points that have coordinates), the canvas and the eliminations to mark."""

    base: object
    p2: np.ndarray
    c2: dict
    finite: np.ndarray
    cv: "_Canvas"
    marks: dict


def block_plan(sr) -> SvgFigure | None:
    """The plan of ``sr``'s bundle block (module doc) as an :class:`SvgFigure`, None for
    a block without points or images."""
    model, result = sr.final_model, sr.final_result
    base = model.base_model
    if not base.image_ids:
        return None
    points = base.full_points(result.x)
    centres = _centres(base, result.x)
    c_all = np.array(list(centres.values()), float).reshape(-1, 3)
    axes = _plan_axes(points, c_all)
    p2 = points[:, axes]
    c2 = {img: c[list(axes)] for img, c in centres.items()}
    finite = np.isfinite(p2).all(axis=1)
    every = np.vstack([p2[finite], np.array(list(c2.values())).reshape(-1, 2)])
    every = every[np.isfinite(every).all(axis=1)]
    if not len(every):
        return None
    lo, hi = every.min(axis=0), every.max(axis=0)
    ext = float(max(np.max(hi - lo), 1e-6))
    pad = 0.04 * ext
    plan = _Plan(base, p2, c2, finite, _Canvas(lo - pad, hi + pad), _eliminations(sr, base))
    title = (f"{sr.case_name}: block plan of the clean solution ({len(base.image_ids)} images, "
             f"{len(base.point_ids)} points)")
    out = []
    foot = _Foot(plan.cv, ext)
    _frame(out, plan.cv, foot, title)
    _draw_footprints(out, plan)
    _draw_points(out, plan)
    _draw_centres(out, plan)
    _draw_eliminations(out, plan)
    _draw_foot(out, plan.cv, foot, axes, getattr(base.lsp, "unit_objc", "m"))
    out.append("</svg>")
    svg = "\n".join(out) + "\n"
    return SvgFigure("block-plan.svg", svg, _caption(axes, plan.marks))


class _Foot:
    """Where the figure puts what is below the drawing: its size (``width``,
    ``height``), the scale bar (``bar`` in the object unit, ``bar_px`` long, at
    ``y``) and the legend (from ``lx``, ``ly``, ``per_row`` entries a row)."""

    def __init__(self, cv, ext):
        self.width = max(cv.width + 2 * MARGIN, MIN_WIDTH)
        self.bar = nice_step(0.2 * ext)
        self.bar_px = self.bar * cv.scale
        self.y = cv.y0 + cv.height + 36                 # below the line that names the axes
        self.lx, self.ly = cv.x0 + max(self.bar_px, 60) + 24, self.y + 4
        self.per_row = max(1, int((self.width - self.lx - MARGIN / 2) // LEGEND_COLUMN))
        self.height = max(cv.y0 + cv.height + FOOT_HEIGHT, self.ly + math.ceil(len(LEGEND) / self.per_row) * 15 + 8)


def _frame(out, cv, foot, title) -> None:
    """The root element, the white ground, the title and the drawing's border."""
    e = html.escape
    out.append(f'<svg xmlns="http://www.w3.org/2000/svg" id="block-plan" class="block-plan" '
               f'width="{foot.width:.0f}" height="{foot.height:.0f}" viewBox="0 0 {foot.width:.0f} {foot.height:.0f}" '
               f'font-family="Helvetica, Arial, sans-serif" role="img" aria-label="{e(title)}">')
    out.append(f'<rect x="0" y="0" width="{foot.width:.0f}" height="{foot.height:.0f}" fill="#ffffff"/>')
    out.append(f'<text x="{MARGIN:.0f}" y="{MARGIN + 12:.0f}" font-size="13">{e(title)}</text>')
    out.append(f'<rect class="frame" x="{cv.x0:.1f}" y="{cv.y0:.1f}" width="{cv.width:.1f}" '
               f'height="{cv.height:.1f}" fill="none" stroke="#d8dee6"/>')


def _draw_footprints(out, plan: _Plan) -> None:
    """Each image's footprint: the convex hull of the points it sees."""
    foot = _footprints(plan.base)
    out.append('<g class="footprints" fill="none" stroke="#9aa5b1" stroke-width="0.8" stroke-opacity="0.7">')
    for img in plan.base.image_ids:
        pts = plan.p2[[k for k in foot[img] if plan.finite[k]]]
        hull = convex_hull(pts) if len(pts) else None
        if hull is None:
            continue
        u, w = plan.cv.xy(hull)
        out.append(f'<polygon data-image="{html.escape(str(img))}" points="'
                   + " ".join(f"{_fmt(a)},{_fmt(b)}" for a, b in zip(u, w)) + '"/>')
    out.append("</g>")


def _draw_points(out, plan: _Plan) -> None:
    """The tie points, thinned to one dot per cell, and the control and check points."""
    base, cv, finite = plan.base, plan.cv, plan.finite
    ids = list(base.point_ids)
    control_ids = [p for p in ids if any(s != "unknown" for s in base.point_state.get(p, ()))]
    check_ids = [p for p in ids if base.point_checks.get(p) and p not in control_ids]
    special = set(control_ids) | set(check_ids)
    tie = np.array([k for k, p in enumerate(ids) if finite[k] and p not in special], np.int64)
    if len(tie):
        u, w = cv.xy(plan.p2[tie])
        cell = max(cv.width, cv.height) / CELLS
        keys = np.unique(np.column_stack([np.floor(u / cell), np.floor(w / cell)]).astype(np.int64), axis=0)
        d = "".join(f"M{_fmt((a + 0.5) * cell - 1.2)} {_fmt((b + 0.5) * cell - 1.2)}h2.4v2.4h-2.4z" for a, b in keys)
        out.append(f'<path class="tie-points" fill="#6b7785" d="{d}"/>')
    for which, face in ((control_ids, "#1d2733"), (check_ids, "none")):
        pts = [base.point_index[p] for p in which]
        pts = [k for k in pts if finite[k]]
        if not pts:
            continue
        u, w = cv.xy(plan.p2[pts])
        klass = "control-points" if face != "none" else "check-points"
        out.append(f'<g class="{klass}" fill="{face}" stroke="#1d2733" stroke-width="1">')
        out += [f'<path d="M{_fmt(a)} {_fmt(b - 5)}l4.5 8h-9z"/>' for a, b in zip(u, w)]
        out.append("</g>")


def _draw_centres(out, plan: _Plan) -> None:
    """The projection centres, numbered (in a large block only those with eliminations)."""
    e = html.escape
    labelled = len(plan.base.image_ids) <= LABELLED_IMAGES
    out.append(f'<g class="projection-centres" fill="{BLUE}" font-size="10">')
    for img, c in plan.c2.items():
        if not np.isfinite(c).all():
            continue
        a, b = plan.cv.xy(c)
        out.append(f'<rect data-image="{e(str(img))}" x="{_fmt(a - 3.5)}" y="{_fmt(b - 3.5)}" width="7" height="7"/>')
        if labelled or img in plan.marks["images"]:
            out.append(f'<text x="{_fmt(a + 9)}" y="{_fmt(b - 8)}">{e(str(img))}</text>')     # beside a ring
    out.append("</g>")


def _draw_eliminations(out, plan: _Plan) -> None:
    """The eliminations kept out: image points with their rays, control points, and
    rings around the projection centres of images with an eliminated shift or
    orientation."""
    e = html.escape
    base, cv, p2, c2, finite, marks = plan.base, plan.cv, plan.p2, plan.c2, plan.finite, plan.marks
    out.append('<g class="eliminations" fill="none">')
    for (img, p), labels in marks["rays"].items():
        k = base.point_index.get(p)
        if k is None or not finite[k]:
            continue
        a, b = cv.xy(p2[k])
        label = e("; ".join(labels))
        if img in c2 and np.isfinite(c2[img]).all():
            ca, cb = cv.xy(c2[img])
            out.append(f'<line class="ray" x1="{_fmt(ca)}" y1="{_fmt(cb)}" x2="{_fmt(a)}" y2="{_fmt(b)}" '
                       f'stroke="{RED}" stroke-width="1" stroke-opacity="0.6"/>')
        out.append(f'<circle class="eliminated image-point" data-label="{label}" cx="{_fmt(a)}" cy="{_fmt(b)}" '
                   f'r="7" stroke="{RED}" stroke-width="2.5"/>')
    for p, labels in marks["control"].items():
        k = base.point_index.get(p)
        if k is None or not finite[k]:
            continue
        a, b = cv.xy(p2[k])
        out.append(f'<path class="eliminated control" data-label="{e("; ".join(labels))}" '
                   f'd="M{_fmt(a)} {_fmt(b - 9)}l9 9l-9 9l-9 -9z" stroke="{ORANGE}" stroke-width="2.5"/>')
        out.append(f'<text x="{_fmt(a + 10)}" y="{_fmt(b - 8)}" fill="{ORANGE}" font-size="11" '
                   f'font-weight="bold">{e(p)}</text>')
    for img, labels in marks["images"].items():
        if img not in c2 or not np.isfinite(c2[img]).all():
            continue
        a, b = cv.xy(c2[img])
        out.append(f'<circle class="eliminated image" data-label="{e("; ".join(labels))}" cx="{_fmt(a)}" '
                   f'cy="{_fmt(b)}" r="11" stroke="{RED}" stroke-width="2.5"/>')
    out.append("</g>")


def _draw_foot(out, cv, foot: _Foot, axes, unit) -> None:
    """Below the drawing: the names of the axes, the scale bar and the legend."""
    e = html.escape
    out.append(f'<text x="{cv.x0:.1f}" y="{cv.y0 + cv.height + 15:.1f}" font-size="10" fill="#4a5663">'
               f'{AXES[axes[0]]} to the right, {AXES[axes[1]]} up ({AXES[3 - sum(axes)]}: depth, '
               f'not drawn)</text>')
    out.append(f'<g class="scale-bar"><line x1="{cv.x0:.1f}" y1="{foot.y:.1f}" x2="{cv.x0 + foot.bar_px:.1f}" '
               f'y2="{foot.y:.1f}" stroke="#1d2733" stroke-width="3"/>'
               f'<text x="{cv.x0:.1f}" y="{foot.y + 14:.1f}" font-size="10">{foot.bar:g} {e(unit)}</text></g>')
    out.append('<g class="legend" font-size="10">')
    for n, (shape, colour, text) in enumerate(LEGEND):
        x = foot.lx + (n % foot.per_row) * LEGEND_COLUMN
        y = foot.ly + (n // foot.per_row) * 15
        out.append(_legend_symbol(shape, colour, x, y))
        out.append(f'<text x="{x + 10:.1f}" y="{y:.1f}">{e(text)}</text>')
    out.append("</g>")


def _legend_symbol(shape, colour, x, y) -> str:
    if shape == "square":
        return f'<rect x="{x - 3.5:.1f}" y="{y - 7.5:.1f}" width="7" height="7" fill="{colour}"/>'
    if shape == "dot":
        return f'<rect x="{x - 1:.1f}" y="{y - 5:.1f}" width="2" height="2" fill="{colour}"/>'
    if shape in ("triangle", "hollow"):
        face = colour if shape == "triangle" else "none"
        return f'<path d="M{x:.1f} {y - 9:.1f}l4.5 8h-9z" fill="{face}" stroke="{colour}"/>'
    if shape == "diamond":
        return (f'<path d="M{x:.1f} {y - 10:.1f}l5 5l-5 5l-5 -5z" fill="none" stroke="{colour}" '
                f'stroke-width="2"/>')
    r = 4.5 if shape == "ring" else 6
    return f'<circle cx="{x:.1f}" cy="{y - 4:.1f}" r="{r}" fill="none" stroke="{colour}" stroke-width="2"/>'


def _caption(axes, marks) -> str:
    n_marked = sum(len(v) for k, v in marks.items() if k != "other")
    return (f"Block plan of the clean solution, seen along {AXES[3 - sum(axes)]}: projection centres (blue "
            f"squares) with each image's footprint (the outline of the points it sees), tie points (grey; one dot "
            f"per cell where they are dense), control points (black triangles), check points (hollow). "
            f"Eliminations kept out: image points as red rings with their rays, control points as orange "
            f"diamonds, shifts of an image or of its marks and eliminated orientations as red rings around the "
            f"projection centre" + (f" ({n_marked} marked)" if n_marked else "; none")
            + (f"; not drawn: {', '.join(marks['other'])}" if marks["other"] else "") + ".")
