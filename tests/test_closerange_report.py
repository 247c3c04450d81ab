"""The report of a bundle block (close-range projects first of all): the camera with
sigmas and correlations, one figure per image with its residual vectors over the
image frame and the eliminated points marked, and the hook that lists the screening's
error hypotheses when it has any."""
import json
from dataclasses import dataclass

import numpy as np
import pytest

from snoop import registry
from snoop.output.bundle import MAX_IMAGE_FIGURES
from snoop.output.bundle_results import brown_cameras
from snoop.output.html import write_report
from snoop.screening import ScreenSettings

from realdata import SXB, need_sxb as need_data


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    plugin = registry.plugin("bundle")
    s = plugin.sample(tmp_path_factory.mktemp("sample"))
    sr = registry.screen(s.case, ScreenSettings(keep_runs=True))
    return s, sr


def test_sample_report_has_camera_and_images(sample, tmp_path):
    s, sr = sample
    page = write_report(sr, tmp_path, registry.presenter_for("bundle"))
    html = page.read_text()
    md = (page.parent / "report.md").read_text()
    (kind, image, point), = s.blunders
    assert '<section id="camera">' in html and '<section id="images">' in html
    assert "Brown camera 101 (AP set brown-101): metres, in the camera's image system" in md
    assert "correlations of the estimated parameters" in md
    # every image drawn (fewer than MAX_IMAGE_FIGURES), the one with the blunder first
    images = sr.final_model.image_ids
    assert len(images) <= MAX_IMAGE_FIGURES
    for img in images:
        assert (page.parent / f"image-{img}.png").stat().st_size > 1000
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and ln.count("|") == 7]
    first = next(r for r in rows if r.split("|")[1].strip() in images)
    assert first.split("|")[1].strip() == image and point in first.split("|")[5]
    assert html.count("data:image/png;base64,") >= len(images) + 2        # + sigma0 and w figures
    assert "Error hypotheses" not in html                                # no records, no section


def test_camera_correlations_are_those_of_qxx(sample):
    _, sr = sample
    (cam,) = brown_cameras(sr.final_model, sr.final_result)
    c = cam["correlations"]
    assert c.shape == (8, 8) and np.allclose(np.diag(c), 1.0) and np.allclose(c, c.T)
    assert np.all(np.abs(c) <= 1 + 1e-12)
    assert cam["estimated"] == ["c", "xp", "yp", "K1", "P1", "P2", "aspect", "skew"]
    assert "dbat" not in cam                                            # a frame camera: metres only
    model, res = sr.final_model, sr.final_result
    idx = model.ap_index[model.brown_sets[0]]
    s = res.parameter_sigmas()
    assert cam["sigmas"]["c"] == pytest.approx(s[idx[2]]) and cam["sigmas"]["xp"] == pytest.approx(s[idx[0]])


def test_hypotheses_are_listed_when_the_screening_has_them(sample, tmp_path):
    """The hook for the screening's records of hypotheses beyond single observations:
    whatever records ScreeningResult.hypotheses holds are listed, the chosen one named."""
    _, sr = sample

    @dataclass
    class Hypothesis:
        label: str
        statistic: float
        chosen: bool

    from snoop.output.html import hypotheses_section, render_html
    assert hypotheses_section(sr) is None
    sr.hypotheses = [Hypothesis("shift of image 3", 2.5, False), Hypothesis("control point 1004", 7.25, True)]
    try:
        html = render_html(sr, [hypotheses_section(sr)])
    finally:
        del sr.hypotheses
    assert '<section id="hypotheses">' in html and "chosen: control point 1004" in html
    assert "shift of image 3" in html and "7.25" in html


@need_data
def test_sxb_report_in_pixels_with_image_5_first(tmp_path):
    """sxb: no Brown set to estimate (no camera section), the images over their 8858 x
    12996 pixel frames, those with eliminations or accommodated shifts first, image 5's
    shift of one class of its marks named in its row; the JSON has the run's numbers."""
    case = registry.read_case(SXB)
    sr = registry.screen(case, ScreenSettings(keep_runs=True, max_eliminations=3))
    page = write_report(sr, tmp_path, registry.presenter_for("bundle"))
    md = (page.parent / "report.md").read_text()
    assert page.parent.name == "dbat-sxb"
    assert "## Camera" not in md and "## Images" in md and "Residuals in px" in md
    lines = md[md.index("**image residuals"):].splitlines()[4:]
    rows = lines[:lines.index("")]                             # the table, to its end
    flagged = [r for r in rows if r.split("|")[5].strip() != "-" or r.split("|")[6].strip() != "-"]
    assert rows[:len(flagged)] == flagged                      # images with eliminations or shifts first
    five = next(r for r in rows if r.startswith("| 5 |"))
    # image 5: the shift of its manual marks (dx about +3.4 px) accommodated
    assert five in flagged and "manual marks in image 5: dx 3." in five and " px" in five
    assert (page.parent / "image-5.png").exists()
    doc = json.loads((page.parent / "result.json").read_text())
    assert doc["final"]["brown_cameras"] == []
