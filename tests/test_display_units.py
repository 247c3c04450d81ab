"""Units a user reads: the outputs show v, nabla and MDB in the display unit of each
observation kind (snoop.output.format.display_scale_of): bundle image points in pixels
for pixel projects (CCD cameras with one square pixel size: DBAT, PhotoModeler, DGAP
camera-ccd) and in micrometres otherwise, control coordinates in the object unit."""
import dataclasses

import numpy as np
import pytest

from snoop import registry
from snoop.data.bundle import BundleKind, Camera
from snoop.io.dgap import read_dgap_case
from snoop.output.format import ScaledColumns, display_scale, display_scale_of
from snoop.output.patm import modern_listing, modern_rows
from snoop.output.text import adjustment_summary
from snoop.synthetic.aerial import make_aerial_block

from realdata import SXB, need_sxb as need_data


@pytest.fixture(scope="module")
def block(tmp_path_factory):
    return read_dgap_case(make_aerial_block(2, 3, seed=5, directory=tmp_path_factory.mktemp("u"))["cfg"])


def as_ccd(case, sc, sr):
    """The block with its frame camera turned into a CCD camera (the metric image
    coordinates stay: only the display unit is looked at)."""
    c = case.cameras["101"]
    ccd = Camera(c.id, c.name, "ccd", c.c, c.xp, c.yp, pixels=(10000, 10000), pixel_size=(sc, sr))
    return dataclasses.replace(case, cameras={"101": ccd})


def test_metric_images_in_micrometres_control_in_metres(block):
    model = registry.build_model(block)
    assert display_scale_of(model, BundleKind.IMAGE_POINT) == (1e6, "um")
    assert display_scale_of(model, "image-point") == (1e6, "um")          # kinds as strings (JSON, logs)
    assert display_scale_of(model, BundleKind.CONTROL) == (1.0, "m")
    assert model.display_scale == (1e6, "um")


def test_pixel_projects_in_pixels(block):
    model = registry.build_model(as_ccd(block, 6e-6, 6e-6))
    factor, unit = display_scale_of(model, BundleKind.IMAGE_POINT)
    assert unit == "px" and factor == pytest.approx(1 / 6e-6)
    assert display_scale_of(model, BundleKind.CONTROL) == (1.0, "m")
    # non-square pixels: a pixel is no unit, micrometres
    model = registry.build_model(as_ccd(block, 6e-6, 7e-6))
    assert display_scale_of(model, BundleKind.IMAGE_POINT) == (1e6, "um")


def test_object_unit_of_the_lsp_file(block):
    case = dataclasses.replace(block, lsp=dataclasses.replace(block.lsp, unit_objc="mm"))
    assert display_scale_of(registry.build_model(case), BundleKind.CONTROL) == (1000.0, "mm")


def test_models_without_scales_fall_back():
    class Plain:
        display_scale = (1.0, "")
    assert display_scale_of(Plain(), "model-point") == (1.0, "")
    assert display_scale_of(object(), "x") == (1.0, "")
    assert display_scale is display_scale_of                         # one helper under both names


def test_unit_columns_share_a_unit_or_carry_their_own(block):
    model = registry.build_model(as_ccd(block, 5e-6, 5e-6))
    one = ScaledColumns(model, [BundleKind.IMAGE_POINT] * 3)
    assert one.header("MDB") == "MDB \\[px]" and one.value(BundleKind.IMAGE_POINT, 1e-5) == "2.000"
    mixed = ScaledColumns(model, [BundleKind.IMAGE_POINT, BundleKind.CONTROL])
    assert mixed.header("MDB") == "MDB"
    assert mixed.value(BundleKind.IMAGE_POINT, 1e-5) == "2.000 px"
    assert mixed.value(BundleKind.CONTROL, -0.0464) == "-0.046 m"
    assert mixed.value(BundleKind.CONTROL, float("nan")) == "-"


@need_data
def test_sxb_tables_and_listing_in_pixels_and_metres():
    """The numbers of a pixel project as DBAT's users read them: the largest image
    residual -2.461 px (-14.76 um), control 492 X -0.046 m (not -46404.853 um)."""
    case = registry.read_case(SXB)
    model, res = registry.adjust_case(case)
    text = adjustment_summary(res)
    assert "-2.461 px" in text and "-0.046 m" in text and "um" not in text
    assert "sigma0 / a priori" in text and "1.1786" in text
    rows = modern_rows(res, order="worst", limit=12)
    listing = modern_listing(rows)
    assert "unit" in listing.splitlines()[0]
    line = next(ln for ln in listing.splitlines() if ln.startswith("control 492 X"))
    assert " m " in line and "-0.046" in line
    line = next(ln for ln in listing.splitlines() if ln.startswith("image 5 point 552 x"))
    assert " px " in line and "-2.461" in line
    images = [r for r in rows if r["kind"] == BundleKind.IMAGE_POINT]
    np.testing.assert_allclose([r["v"] * r["scale"] for r in images], [r["v"] / 6e-6 for r in images])
