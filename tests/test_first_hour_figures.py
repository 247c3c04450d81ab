"""A user's first hour, the figures (issue 23, item 13): the network plot keeps every
point, its label and the scale bar's text inside its frame and its legend outside; a
GNSS network in geocentric X, Y, Z is drawn in local east / north (it called X and Y
"east" and "north"); the labels of the sigma0 plot stay below its title; bundle and
close-range reports get a block plan of the images and points with the eliminations
marked (an SVG figure, checked in headless Chromium against a screenshot); no report
promises a "PAT-M 4 listing ... as in seed 002" it does not show."""
from __future__ import annotations

import math
import re
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import snoop
from snoop import registry
from snoop.io.case import DEFAULT_CASE
from snoop.screening import ScreenSettings
from snoop.synthetic.aerial import inject_image_blunders, make_aerial_block
from snoop.synthetic.network import direction_distance_network, gnss_network

import browser as chromium
from realdata import SXB, need_sxb

# one expensive module fixture: the module on one xdist worker (computed once)
pytestmark = pytest.mark.xdist_group("first-hour-figures")

pytest.importorskip("matplotlib")
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GHILANI_GNSS = ROOT.parent / "shared" / "cases" / "networks" / "ghilani-gnss-baselines" / "Ghilani_GNSS_Baselines.gkf"
SVG = "{http://www.w3.org/2000/svg}"
RED = (0xC0, 0x39, 0x2B)        # snoop.output.figures.RED: the marked eliminations
BLUE = (0x1F, 0x5F, 0xA8)       # the projection centres


def _drawn(fig):
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def _inside(inner, outer, pad: float = 0.0) -> bool:
    return (inner.x0 >= outer.x0 + pad and inner.x1 <= outer.x1 - pad and inner.y0 >= outer.y0 + pad
            and inner.y1 <= outer.y1 - pad)


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


# -- the network plot ---------------------------------------------------------------------
GAMA_LOCAL = ROOT.parent / "shared" / "cases" / "networks" / "gama-local" / "gama-local.gkf"


@pytest.fixture(scope="module", params=["grid", "gama-local"])
def network(request, tmp_path_factory):
    if request.param == "grid":
        path = direction_distance_network(4, 4, seed=2).write(tmp_path_factory.mktemp("net") / "grid.gkf")
    elif GAMA_LOCAL.exists():
        path = GAMA_LOCAL                 # its point 403 sat on the frame, the scale text below the axes
    else:
        pytest.skip(f"{GAMA_LOCAL} is absent (the shared networks)")
    return registry.adjust_case(registry.read_case(path))


def test_the_network_plot_keeps_points_labels_and_scale_text_inside_and_the_legend_outside(network):
    from snoop.output.network_figure import network_overview
    model, result = network
    fig = network_overview(model, result, "grid, run 1")
    renderer = _drawn(fig)
    ax = fig.axes[0]
    frame = ax.get_window_extent(renderer)
    points = np.vstack([ln.get_xydata() for ln in ax.lines if ln.get_label() in ("adjusted point", "fixed point")])
    assert len(points) == len(model.base_model.point_ids)
    for x, y in ax.transData.transform(points):
        assert frame.x0 + 5 <= x <= frame.x1 - 5 and frame.y0 + 5 <= y <= frame.y1 - 5     # no marker cut
    labels = [t for t in ax.texts if t.get_text() in model.base_model.point_ids]
    assert len(labels) == len(model.base_model.point_ids)
    for t in labels:
        assert _inside(t.get_window_extent(renderer), frame), t.get_text()
    (scale,) = [t for t in ax.texts if t.get_text().startswith("residual")]          # the scale bar's
    assert _inside(scale.get_window_extent(renderer), frame, pad=1)        # not over the tick labels
    legend = ax.get_legend().get_window_extent(renderer)
    assert not _overlap(legend, frame)                                      # it hides no point


def test_a_local_gnss_network_keeps_east_and_north():
    from snoop.output.network_figure import geocentric, network_overview
    with tempfile.TemporaryDirectory() as d:
        model, result = registry.adjust_case(registry.read_case(gnss_network(6, seed=1).write(Path(d) / "g.gkf")))
    assert not geocentric(model, model.base_model.coordinates(result.x))
    ax = network_overview(model, result, "local").axes[0]
    assert ax.get_xlabel() == "east [m]" and ax.get_ylabel() == "north [m]"


@pytest.mark.skipif(not GHILANI_GNSS.exists(), reason=f"{GHILANI_GNSS} is absent (the shared networks)")
def test_a_geocentric_gnss_network_is_drawn_in_local_east_and_north():
    """Ghilani's baselines have geocentric coordinates: drawn as X and Y, the plan
    distorts every distance (Z dropped); in local east / north the plan distances are
    the baselines' horizontal lengths (here with the vertical along the centroid's
    direction from the earth's centre: within 0.2 degrees of the ellipsoid's normal)."""
    from snoop.output.network_figure import network_overview
    model, result = registry.adjust_case(registry.read_case(GHILANI_GNSS))
    ax = network_overview(model, result, "gnss").axes[0]
    assert "local" in ax.get_xlabel() and ax.get_xlabel().startswith("east") and ax.get_ylabel().startswith("north")
    base = model.base_model
    fixed = np.array([bool(base.network.points[p].fix) for p in base.point_ids])
    xyz = base.coordinates(result.x)
    order = np.concatenate([np.flatnonzero(~fixed), np.flatnonzero(fixed)])
    by_label = {ln.get_label(): ln.get_xydata() for ln in ax.lines}
    plan = np.vstack([by_label["adjusted point"], by_label["fixed point"]])
    xyz = xyz[order]
    up = xyz.mean(axis=0) / np.linalg.norm(xyz.mean(axis=0))
    flat = []
    for i in range(len(xyz)):
        for j in range(i + 1, len(xyz)):
            d = xyz[i] - xyz[j]
            horizontal = math.sqrt(d @ d - (d @ up) ** 2)
            assert np.linalg.norm(plan[i] - plan[j]) == pytest.approx(horizontal, rel=1e-3)
            flat.append(np.linalg.norm(d[:2]) / horizontal)
    assert max(abs(f - 1) for f in flat) > 0.1                # X and Y as the plan would be far off


# -- the sigma0 plot ---------------------------------------------------------------------
@pytest.mark.parametrize("which", ["planar", "bundle"])
def test_the_sigma0_labels_stay_below_the_title(which, tmp_path):
    from snoop.output.figures import sigma0_plot
    if which == "planar":
        sr = snoop.screen(snoop.read_case(DEFAULT_CASE))
        factor = 1.0
    else:
        blk = make_aerial_block(2, 4, seed=3, directory=tmp_path / "a")
        case, _ = inject_image_blunders(registry.read_case(blk["cfg"]), 2, seed=1)
        sr = snoop.screen(case)
        factor = 1e6                                                     # a metric block: sigma0 in um
    fig = sigma0_plot(sr)
    renderer = _drawn(fig)
    ax = fig.axes[0]
    frame, title = ax.get_window_extent(renderer), ax.title.get_window_extent(renderer)
    notes = [t for t in ax.texts if t.get_text()]
    assert len(notes) >= len(sr.runs)
    for t in notes:
        box = t.get_window_extent(renderer)
        assert _inside(box, frame) and not _overlap(box, title), t.get_text()
    (line,) = [ln for ln in ax.lines if len(ln.get_xydata()) == len(sr.runs)]
    assert np.allclose(line.get_xydata()[:, 1], [factor * r.sigma0 for r in sr.runs])
    assert ax.get_ylabel() == ("sigma0 (a posteriori)" if which == "planar" else "sigma0 (a posteriori) [um]")


# -- the block plan of a bundle block ---------------------------------------------------------
@pytest.fixture(scope="module")
def blundered(tmp_path_factory):
    """A synthetic aerial block with one image blunder that the screening eliminates, and
    its report."""
    from snoop.output.html import write_report
    tmp = tmp_path_factory.mktemp("plan")
    blk = make_aerial_block(2, 4, seed=3, directory=tmp / "aerial")
    case, bad = inject_image_blunders(registry.read_case(blk["cfg"]), 1, seed=1)
    sr = registry.screen(case, ScreenSettings(keep_runs=True))
    assert {(str(e.group), str(e.point)) for e in sr.kept_out if str(e.kind) == "image-point"} == bad
    page = write_report(sr, tmp / "report", registry.presenter_for("bundle"))
    return sr, bad, page


def _svg(page) -> ET.Element:
    return ET.fromstring((page.parent / "block-plan.svg").read_text(encoding="utf-8"))


def _rect_centre(el) -> np.ndarray:
    return np.array([float(el.get("x")) + float(el.get("width")) / 2, float(el.get("y")) + float(el.get("height")) / 2])


def test_the_bundle_report_draws_a_block_plan_with_the_elimination_marked(blundered):
    sr, bad, page = blundered
    ((image, point),) = bad
    html = page.read_text(encoding="utf-8")
    assert html.count('<svg xmlns="http://www.w3.org/2000/svg" id="block-plan"') == 1      # inline: one file
    assert "No block overview" not in html
    assert "](block-plan.svg)" in (page.parent / "report.md").read_text(encoding="utf-8")
    root = _svg(page)
    marks = [el for el in root.iter() if "eliminated" in (el.get("class") or "").split()]
    assert [m.get("data-label") for m in marks] == [f"image {image} point {point} xy"]
    (ring,) = marks
    at = np.array([float(ring.get("cx")), float(ring.get("cy"))])
    (ray,) = [el for el in root.iter(f"{SVG}line") if el.get("class") == "ray"]
    assert np.allclose([float(ray.get("x2")), float(ray.get("y2"))], at)
    centres = {el.get("data-image"): _rect_centre(el) for el in root.iter(f"{SVG}rect") if el.get("data-image")}
    base = sr.final_model.base_model
    assert set(centres) == set(base.image_ids)
    assert np.allclose([float(ray.get("x1")), float(ray.get("y1"))], centres[image])
    # one scale: pixels per metre between two projection centres = between the point and its image's centre
    eo = base.full_eo_matrix(sr.final_result.x)
    xy = {img: eo[base.station_index[base.case.images[img].station], :2] for img in base.image_ids}
    a, b = base.image_ids[0], base.image_ids[-1]
    scale = np.linalg.norm(centres[a] - centres[b]) / np.linalg.norm(xy[a] - xy[b])
    p = base.full_points(sr.final_result.x)[base.point_index[point], :2]
    assert np.linalg.norm(at - centres[image]) == pytest.approx(scale * np.linalg.norm(p - xy[image]), rel=1e-3)
    # y up: north of the centre is above it in the drawing
    assert np.sign(centres[a][1] - centres[b][1]) == -np.sign(xy[a][1] - xy[b][1]) or xy[a][1] == xy[b][1]


@need_sxb
def test_the_sxb_plan_marks_the_shifted_images_and_the_control_point():
    from snoop.output.bundle_plan import block_plan
    sr = snoop.screen(snoop.read_case(SXB))
    fig = block_plan(sr)
    root = ET.fromstring(fig.svg)
    marks = {(el.get("class"), el.get("data-label")) for el in root.iter() if "eliminated" in (el.get("class") or "")}
    assert marks == {("eliminated image", "manual marks in image 5 (marks-shift)"),
                     ("eliminated image", "manual marks in image 1 (marks-shift)"),
                     ("eliminated control", "control 492 XYZ")}
    assert "X to the right, Y up" in fig.svg and "(3 marked)" in fig.caption


def test_no_report_promises_a_listing_it_does_not_show(blundered, tmp_path):
    from snoop.output.html import build_sections
    sr, _, _ = blundered
    texts = {}
    net = registry.read_case(direction_distance_network(3, 3, seed=4).write(tmp_path / "n.gkf"))
    for name, s in (("bundle", sr), ("network", registry.screen(net, ScreenSettings(keep_runs=True))),
                    ("planar-block", registry.screen(registry.read_case(DEFAULT_CASE), ScreenSettings(keep_runs=True)))):
        sections, _, _ = build_sections(s, registry.presenter_for(name))
        (listings,) = [x for x in sections if x.anchor == "listings"]
        texts[name] = listings.blocks[0]
    assert all("seed 002" not in t for t in texts.values())
    assert texts["planar-block"].startswith("PAT-M 4 listing of every adjustment run")
    assert "PAT-M" not in texts["bundle"] and "PAT-M" not in texts["network"]
    assert texts["network"].startswith("Every observation of every adjustment run in GNU Gama's conventions")
    assert texts["bundle"].startswith("Per adjustment run, the observations with the largest |w|")


# -- the block plan in a browser ------------------------------------------------------------
def _boxes(text: str) -> list:
    return [tuple(float(v) for v in part.split(",")) for part in text.split(";") if part]


def test_the_block_plan_renders_in_headless_chromium_with_the_elimination_in_red(blundered, tmp_path):
    """The report page in headless Chromium: its load script says where the plan and
    the marked elimination are drawn; a screenshot must show the plan there (not
    blank, the blue projection centres) and the mark's red in its box, and hardly any
    of that red elsewhere in the plan."""
    _, _, page = blundered
    browser = chromium.browser()
    width = 1200
    flags = chromium.flags(tmp_path / "profile", "--hide-scrollbars", "--force-device-scale-factor=1")
    url = page.resolve().as_uri()
    dom = chromium.dump_dom(browser, [*flags, f"--window-size={width},1600"], url)
    m = re.search(r'<div id="render-check"[^>]* data-svgs="([^"]*)" data-marks="([^"]*)" data-frames="([^"]*)"',
                  dom)
    assert m, "the page's load-time script did not run"
    svgs = [s.split(":", 1) for s in m.group(1).split(";") if s]
    plans = [_boxes(box)[0] for sid, box in svgs if sid == "block-plan"]
    assert len(plans) == 1, svgs
    px, py, pw, ph = plans[0]
    assert pw > 400 and ph > 250
    (mark,) = _boxes(m.group(2))
    mx, my, mw, mh = mark
    (frame,) = _boxes(m.group(3))                  # the drawing, without the title and the legend below it
    fx, fy, fw, fh = frame
    assert px <= fx and fx + fw <= px + pw and py <= fy and fy + fh <= py + ph
    assert fx <= mx and mx + mw <= fx + fw and fy <= my and my + mh <= fy + fh
    height = int(py + ph + 40)
    shot = tmp_path / "shot.png"
    subprocess.run([browser, *flags, f"--window-size={width},{height}", f"--screenshot={shot}", url],
                   capture_output=True, timeout=90)
    assert shot.exists() and shot.stat().st_size > 20000
    from matplotlib.image import imread
    img = (imread(shot)[..., :3] * 255).astype(int)
    assert img.shape[0] >= height - 1 and img.shape[1] == width

    def near(colour, region, tol=45):
        return (np.abs(region - np.array(colour)).max(axis=-1) <= tol)

    drawing = img[int(fy):int(fy + fh), int(fx):int(fx + fw)]
    assert drawing.std() > 10                                              # not blank
    assert near(BLUE, drawing).sum() >= 8 * 20                             # the projection centres (8 images)
    box = img[int(my) - 2:int(my + mh) + 2, int(mx) - 2:int(mx + mw) + 2]
    in_mark = near(RED, box).sum()
    assert in_mark >= 30                                                   # the ring, in red, where the DOM has it
    red = near(RED, drawing)
    red[int(my - fy) - 3:int(my - fy + mh) + 3, int(mx - fx) - 3:int(mx - fx + mw) + 3] = False
    assert red.sum() <= 0.2 * in_mark                                      # and not somewhere else
