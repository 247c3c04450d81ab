"""The bundle block's presenter: its JSON parts, DGAP's listing, for GNSS/IMU blocks the
drift of the correction polynomials against time, and the report's own sections: the
camera (the Brown camera in DBAT's terms with sigmas and correlations, the other AP
sets) and one figure per image with its points and residual vectors over the image
frame, eliminated ones marked; the report's block plan (images and points seen from
above, eliminations marked: :mod:`snoop.output.bundle_plan`). No per-run listing."""
from __future__ import annotations

import numpy as np

from snoop.data.bundle import BundleKind
from snoop.output.bundle_results import additional_parameters, brown_cameras, image_residuals, model_json
from snoop.output.dgap_listing import dgap_listing
from snoop.output.format import display_scale_of
from snoop.output.gnss_figure import DRIFT_CAPTION, drift_figures
from snoop.output.presenter import Presenter, ReportSection

MAX_IMAGE_FIGURES = 24     # images shown in a report: those with eliminations first
# DBAT's units of the Brown parameters (cc px py in mm, K1 mm^-2 ...) and of snoop's (metres)
DBAT_UNITS = {"cc": "mm", "px": "mm", "py": "mm", "K1": "mm^-2", "K2": "mm^-4", "K3": "mm^-6", "P1": "mm^-1",
              "P2": "mm^-1", "as": "", "sk": ""}
METRE_UNITS = {"c": "m", "xp": "m", "yp": "m", "K1": "m^-2", "K2": "m^-4", "K3": "m^-6", "P1": "m^-1",
               "P2": "m^-1", "aspect": "", "skew": ""}
DBAT_NAME = {"c": "cc", "xp": "px", "yp": "py", "K1": "K1", "K2": "K2", "K3": "K3", "P1": "P1", "P2": "P2",
             "aspect": "as", "skew": "sk"}


class BundlePresenter(Presenter):
    def model_json(self, model, result) -> dict:
        return model_json(model, result)

    def listing(self, model, result) -> str:
        return dgap_listing(model, result)

    def figures(self, model, result) -> list:
        return [(name, fig, DRIFT_CAPTION[kind]) for name, kind, fig in drift_figures(model, result)]

    def plan(self, sr):
        from snoop.output.bundle_plan import block_plan     # with the report's figures
        return block_plan(sr)

    def report_sections(self, sr) -> list:
        model, result = sr.final_model, sr.final_result
        out = []
        cam = camera_section(model, result)
        if cam is not None:
            out.append(cam)
        out.append(images_section(sr))
        return out


def _g(x, digits: int = 6) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def camera_section(model, result) -> ReportSection | None:
    """The interior orientation of the clean solution: per Brown camera its parameters
    with a posteriori sigmas (DBAT's terms for CCD cameras: mm from the top-left corner,
    py downwards) and the correlations of the estimated ones; the other AP sets with
    their t-test (seed 000, 11.10). None when the block has no AP set."""
    if not model.base_model.ap_sets:
        return None
    sec = ReportSection("Camera", "camera")
    for cam in brown_cameras(model, result):
        dbat = "dbat" in cam
        rows = []
        for name, value in cam["values"].items():
            est = name in cam["sigmas"]
            if dbat:
                key = DBAT_NAME[name]
                v, s, u = cam["dbat"][key], cam["dbat_sigmas"].get(key), DBAT_UNITS[key]
            else:
                key, v, s, u = name, value, cam["sigmas"].get(name), METRE_UNITS[name]
            rows.append([key, _g(v), _g(s, 3) if est else "-", u, "estimated" if est else "fixed"])
        where = ("DBAT's conventions: cc, px, py in mm, px and py from the top-left corner of the sensor, py "
                 "downwards; K1..K3, P1, P2 of the Brown correction of the measured coordinates around the estimated "
                 "principal point" if dbat else "metres, in the camera's image system")
        sec.blocks.append(f"Brown camera {cam['camera']} (AP set {cam['set']}): {where}; sigmas a posteriori.")
        sec.blocks.append(("table", f"camera {cam['camera']}: interior orientation", ["parameter", "value", "sigma",
                                                                                     "unit", "state"], rows))
        est = cam["estimated"]
        if len(est) > 1:
            names = [DBAT_NAME[n] if dbat else n for n in est]
            corr = cam["correlations"]
            sec.blocks.append(("table", f"camera {cam['camera']}: correlations of the estimated parameters",
                               [""] + names, [[names[i]] + [f"{corr[i, j]:.2f}" for j in range(len(est))]
                                              for i in range(len(est))]))
    other = [r for r in additional_parameters(model, result) if r["type"] != "brown"]
    if other:
        sec.blocks.append(("table", "additional parameters (DGAP AP sets; values in metre units, t = (X - X0) / s)",
                           ["set", "type", "parameter", "value", "sigma", "t", "state"],
                           [[r["set"], r["type"], r["parameter"], _g(r["value"]), _g(r["sigma"], 3),
                             _g(r["t"], 3) if r["t"] is not None else "-", r["state"]] for r in other]))
    return sec


def images_section(sr) -> ReportSection:
    """One figure per image of the clean solution (images with eliminations first, at
    most MAX_IMAGE_FIGURES) with a table of every image's residual RMS."""
    from snoop.output import figures                      # matplotlib: the report extra
    from snoop.output.bundle_figure import image_figure
    model, result = sr.final_model, sr.final_result
    removed: dict = {}
    control = set()
    for e in sr.kept_out:
        if e.kind == BundleKind.IMAGE_POINT:
            removed.setdefault(str(e.group), set()).add(str(e.point))
        elif e.kind == BundleKind.CONTROL:
            control.add(str(e.point))
    factor, unit = display_scale_of(model, BundleKind.IMAGE_POINT)
    shifts = image_shifts(sr)
    res = image_residuals(model, result)["images"]
    sec = ReportSection("Images", "images")
    sec.blocks.append(f"The image points of the clean solution over each image's frame, residual vectors v = computed "
                      f"- observed to scale (magnified, see the bar); red circles: image points eliminated (their "
                      f"discrepancies in red); orange diamonds: control points eliminated. Residuals in {unit}; "
                      f"shifts accommodated (systematic offsets of an image or of a class of its marks, estimated in "
                      f"the clean solution) are taken out of the points drawn.")
    order = sorted(res, key=lambda i: (i not in removed and i not in shifts,
                                       model.base_model.image_ids.index(i) if i in model.base_model.image_ids else 0))
    rows = []
    for img in order:
        r = res[img]
        rows.append([img, str(r["n"]), f"{factor * r['rms'][0]:.3f}", f"{factor * r['rms'][1]:.3f}",
                     ", ".join(sorted(removed.get(img, ()))) or "-", "; ".join(shifts.get(img, ())) or "-"])
    sec.blocks.append(("table", f"image residuals (RMS of the active points, {unit})",
                       ["image", "points", "RMS vx", "RMS vy", "eliminated", "shift accommodated"], rows))
    shown = order[:MAX_IMAGE_FIGURES]
    for img in shown:
        fig = image_figure(model, result, img, removed.get(img, ()), control)
        r = res[img]
        caption = (f"image {img}: {r['n']} points, RMS {factor * r['rms'][0]:.3f} / {factor * r['rms'][1]:.3f} {unit}"
                   + (f"; eliminated {', '.join(sorted(removed[img]))}" if img in removed else "")
                   + (f"; shift accommodated: {'; '.join(shifts[img])}" if img in shifts else ""))
        sec.blocks.append(("figure", f"image-{_slug(img)}.png", figures.png_bytes(fig, dpi=80), caption))
    if len(order) > len(shown):
        sec.blocks.append(f"{len(order) - len(shown)} more image(s) without eliminations are not drawn: "
                          + ", ".join(order[len(shown):]))
    return sec


def image_shifts(sr) -> dict:
    """image -> texts of the shifts the screening accommodated in it (hypotheses of type
    image-shift and marks-shift: "manual marks in image 5: dx 3.40, dy -0.07 px")."""
    out: dict = {}
    for e in sr.kept_out:
        h = e.hypothesis
        if h is None or h.type not in ("image-shift", "marks-shift"):
            continue
        k, unit = h.display
        text = f"{h.label}: " + ", ".join(f"{n} {k * v:.2f}" for n, v in zip(h.parameters, h.estimate)) \
            + f" {unit}"
        for img in dict.fromkeys(m.split()[1] for m in h.members if m.startswith("image ")):
            out.setdefault(img, []).append(text)
    return out


def _slug(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in str(text))
