"""The image figure of a bundle block's report: one image's points over its frame with
their residual vectors to scale, the eliminated ones marked (matplotlib, Agg; only
imported when a report is written).

The frame is the image as the user measures it: a CCD camera's pixel grid (columns to
the right, rows downwards, origin at the top-left pixel, as DBAT's and PhotoModeler's
tables give them), a frame camera's format in mm around the principal point (y up).
The arrows are v = computed - observed (the camera's corrected frame for a Brown
camera), drawn from the measured point, magnified by the factor in the scale bar.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from snoop.data.bundle import BundleKind
from snoop.output.figures import BLUE, GREY, ORANGE, RED, nice_step
from snoop.output.format import display_scale_of

VECTOR_SHARE = 0.04        # the 90th percentile of the residuals is drawn this share of the frame


def image_frame(camera) -> tuple:
    """(to_plot(x, y) -> (u, w), frame (u0, w0, width, height), unit, invert_y) of a
    camera: pixel coordinates for CCD cameras, mm for frame cameras."""
    if camera.type == "ccd":
        (nc, nr), (sc, sr) = camera.pixels, camera.pixel_size

        def to_plot(x, y):
            return x / sc + (nc - 1) / 2.0, (nr - 1) / 2.0 - y / sr
        return to_plot, (-0.5, -0.5, nc, nr), "px", True
    fx, fy = camera.format if camera.format != (0.0, 0.0) else (0.23, 0.23)

    def to_plot(x, y):
        return 1e3 * x, 1e3 * y
    return to_plot, (-fx * 500, -fy * 500, fx * 1e3, fy * 1e3), "mm", False


def image_figure(model, result, image: str, eliminated=(), control_eliminated=()) -> Figure:
    """The points of ``image`` in the run ``result`` of ``model``: dots, residual
    vectors to scale; ``eliminated``: point ids removed from this image (red circles,
    their discrepancies in red); ``control_eliminated``: control points turned into
    check points (orange diamonds)."""
    obs = model.observations
    case = model.base_model.case
    cam = case.cameras[case.images[image].camera]
    to_plot, (u0, w0, width, height), unit, invert = image_frame(cam)
    rows = np.flatnonzero((obs.kind[:model.base_model.n_image_rows] == BundleKind.IMAGE_POINT)
                          & (obs.group[:model.base_model.n_image_rows] == image))
    xr, yr = rows[obs.component[rows] == "x"], rows[obs.component[rows] == "y"]
    pts = obs.point[xr]
    u, w = to_plot(obs.observed[xr], obs.observed[yr])
    du, dw = to_plot(obs.observed[xr] + result.v[xr], obs.observed[yr] + result.v[yr])
    du, dw = du - u, dw - w                                   # the residual in plot units
    active = result.active[xr] & result.active[yr]
    gone = np.isin(pts, list(eliminated))
    length = np.hypot(du, dw)
    typical = float(np.percentile(length[active], 90)) if active.any() else 0.0
    factor = nice_step(VECTOR_SHARE * max(width, height) / typical) if typical > 0 else 1.0

    fig = Figure(figsize=(7.6, 7.6 * height / width + 0.9 if width else 6.0))
    ax = fig.add_subplot(1, 1, 1)
    ax.add_patch(Rectangle((u0, w0), width, height, fill=False, edgecolor=GREY, lw=1.2))
    ax.plot(u[~gone], w[~gone], ".", color="black", ms=2, zorder=2)
    ok = active & ~gone
    ax.quiver(u[ok], w[ok], factor * du[ok], factor * dw[ok], angles="xy", scale_units="xy", scale=1,
              color=BLUE, width=0.0022, zorder=3)
    if gone.any():
        ax.quiver(u[gone], w[gone], factor * du[gone], factor * dw[gone], angles="xy", scale_units="xy", scale=1,
                  color=RED, width=0.003, zorder=4)
        ax.plot(u[gone], w[gone], "o", mfc="none", mec=RED, ms=9, mew=1.4, zorder=5, label="eliminated")
        for k in np.flatnonzero(gone):
            ax.annotate(str(pts[k]), (u[k], w[k]), xytext=(5, 4), textcoords="offset points", color=RED, fontsize=7)
    ctrl = np.isin(pts, list(control_eliminated))
    if ctrl.any():
        ax.plot(u[ctrl], w[ctrl], "D", mfc="none", mec=ORANGE, ms=8, mew=1.3, zorder=5,
                label="control point eliminated")
    # scale bar: a nice residual length (in the display unit of image points), magnified
    disp_factor, disp_unit = display_scale_of(model, BundleKind.IMAGE_POINT)
    per_plot = (1.0 / cam.pixel_size[0]) if unit == "px" else 1e3      # plot units per metre
    bar_display = nice_step(2.0 * typical / per_plot * disp_factor) if typical > 0 else 1.0
    bar_metres = bar_display / disp_factor
    bar = bar_metres * per_plot * factor
    bx = u0 + 0.04 * width
    by = w0 + 0.04 * height if invert else w0 + 0.96 * height
    ax.plot([bx, bx + bar], [by, by], color="black", lw=2.5, zorder=6)
    ax.text(bx, by + (-0.025 if invert else 0.025) * height,
            f"{bar_display:g} {disp_unit} residual (drawn x {factor:g})", fontsize=8)
    ax.set_xlim(u0 - 0.03 * width, u0 + 1.03 * width)
    if invert:
        ax.set_ylim(w0 + 1.03 * height, w0 - 0.03 * height)
    else:
        ax.set_ylim(w0 - 0.03 * height, w0 + 1.03 * height)
    ax.set_aspect("equal")
    ax.set_xlabel("column [px]" if unit == "px" else "x [mm]")
    ax.set_ylabel("row [px]" if unit == "px" else "y [mm]")
    if gone.any() or ctrl.any():
        ax.legend(loc="lower right", fontsize=8)
    return fig
