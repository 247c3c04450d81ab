"""Plausible ranges, strict numbers, one-line messages, numerical overflow as exit 3,
and the display scale per observation kind."""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from corpus import run_snoop
from snoop.adjustment import adjust
from snoop.errors import AdjustmentError, InputError, one_line
from snoop.geometry.dgap_tables import ANGLE_UNITS
from snoop.io import limits
from snoop.models.linear import LinearModel
from snoop.problem import natural_key, unit_sort_key

ROOT = Path(__file__).resolve().parents[1]
DGAP = ROOT / "cases" / "dgap-schw-ack-dpe"
PLANAR = ROOT / "cases" / "schneider" / "completed"


# -- what real data contains is plausible -----------------------------------------------------
@pytest.mark.parametrize("value", [770_000.0, 5.8e6, 9_999_999.0, 32_512_345.678, -6.4e6, 0.0])
def test_real_coordinates_are_plausible(value):
    assert limits.COORDINATE.contains(value)


@pytest.mark.parametrize("value", [1e8, -1e9, 1e308, math.inf, math.nan])
def test_absurd_coordinates_are_not(value):
    assert not limits.COORDINATE.contains(value)


def test_ranges_of_the_other_fields():
    assert limits.SIGMA.contains(1e-12) and limits.SIGMA.contains(5e5) and not limits.SIGMA.contains(1e-13)
    assert not limits.SIGMA.contains(1e6) and limits.SIGMA0.contains(6e-6)
    # 10 turns in any unit: 4000 gon, 3600 deg, 20 pi rad
    for unit, turn in (("gon", 400.0), ("deg", 360.0), ("rad", 2 * math.pi)):
        factor = ANGLE_UNITS["gon"] / ANGLE_UNITS[unit]
        assert limits.ANGLE.contains(9.99 * turn, factor) and not limits.ANGLE.contains(10.01 * turn, factor)
    assert limits.PIXEL_COORDINATE.contains(1e5) and limits.IMAGE_COORDINATE.contains(0.115)
    assert limits.CAMERA_CONSTANT.contains(2.0) and limits.CAMERA_CONSTANT.contains(13_000.0)
    assert not limits.CAMERA_CONSTANT.contains(1e9)


def test_range_message_names_field_value_and_range():
    with pytest.raises(InputError) as exc:
        limits.COORDINATE.check("control.csv", 4, "X", 1e308)
    assert str(exc.value) == ("control.csv:4: field 'X': 1e+308 is outside the plausible range of a coordinate "
                              "(|X| < 1e+08 m)")
    with pytest.raises(InputError) as exc:
        limits.COORDINATE.check("test.oc", 2, "X", 2e11, 1e3, "mm")
    assert "(|X| < 1e+11 mm)" in str(exc.value)


def test_a_block_in_zone_prefixed_utm_is_accepted(tmp_path):
    """German UTM eastings carry the zone: 32 512 345 m. The planar block shifted there
    (and to a southern-hemisphere northing) gives the same result."""
    d = tmp_path / "case"
    shutil.copytree(PLANAR, d)
    for name, (cx, cy) in (("models.csv", (2, 3)), ("control.csv", (1, 2))):
        lines = (d / name).read_text().splitlines()
        out = [lines[0]]
        for line in lines[1:]:
            f = line.split(",")
            f[cx] = f"{float(f[cx]) + 31_700_000:.3f}"
            f[cy] = f"{float(f[cy]) + 7_900_000:.3f}"
            out.append(",".join(f))
        (d / name).write_text("\n".join(out) + "\n")
    shifted = run_snoop(["screen", d, "--quiet"])
    original = run_snoop(["screen", PLANAR, "--quiet"])
    assert shifted.code == original.code == 1 and shifted.err == ""
    assert shifted.out.split("final")[0] == original.out.split("final")[0]      # the same eliminations


# -- numbers and messages ---------------------------------------------------------------------
@pytest.mark.parametrize("text, value", [("12", 12.0), ("-1.5", -1.5), (".5", 0.5), ("1e-3", 1e-3),
                                          ("+7.", 7.0), (" 3 ", 3.0), ("1E+31", 1e31)])
def test_numbers_as_files_write_them(text, value):
    assert limits.parse_number(text) == value


@pytest.mark.parametrize("text", ["1_000", "\u0661\u0662", "1,5", "0x10", "", "e3", "1e", "--1", "1.2.3"])
def test_what_float_would_guess_is_not_a_number(text):
    assert limits.parse_number(text) is None


def test_not_finite_numbers_are_recognised_for_the_message():
    assert math.isnan(limits.parse_number("nan")) and limits.parse_number("-inf") == -math.inf
    assert limits.parse_integer("12") == 12 and limits.parse_integer("1_2") is None


def test_messages_are_one_line():
    assert one_line("a\x0cb\nc\u2028d\ufeff") == "a\\x0cb\\nc\\u2028d\\ufeff"
    assert "\n" not in str(InputError("dir/x\ny.csv", 3, "field 'x': 'a\rb' is not a number"))


def test_canonical_order_of_units():
    assert sorted(["S501", "10", "2", "1000221", "221"], key=natural_key) == ["2", "10", "221", "1000221", "S501"]
    assert natural_key("05") != natural_key("5")
    ranked = sorted([("model-point", "36", "221", "xy"), ("model-point", "35", "221", "xy"),
                     ("control", "control", "3142", "xy")], key=lambda u: unit_sort_key(*u))
    assert [u[1] for u in ranked] == ["control", "35", "36"]


# -- numerical overflow is exit 3 naming the observation --------------------------------------
def test_overflow_in_the_weights_names_the_observation():
    model = LinearModel(np.array([[1.0], [1.0], [1.0]]), np.array([1.0, 2.0, 3.0]), sigma=np.array([1.0, 1e-200, 1.0]))
    with pytest.raises(AdjustmentError, match=r"^observation 2: the weight .* is not finite"):
        adjust(model, sigma0=1.0)
    with pytest.raises(AdjustmentError, match="sigma0 a priori must be positive and finite"):
        adjust(model, sigma0=math.inf)


def test_a_projection_centre_in_the_object_plane_is_named(tmp_path):
    d = tmp_path / "p"
    shutil.copytree(DGAP, d)
    eo = (d / "test.eo").read_text().replace("5000.765 5027.343 1997.357", "5000.765 5027.343 504.192")
    (d / "test.eo").write_text(eo)
    run = run_snoop(["adjust", d / "test.cfg"])
    assert run.code == 3 and not run.warnings and len(run.err.strip().splitlines()) == 1
    assert "image 1 point" in run.err and "not finite" in run.err and "not determined" not in run.err


# -- display scales ---------------------------------------------------------------------------------
def test_bundle_tables_show_image_points_in_um_and_control_in_metres(tmp_path):
    d = tmp_path / "p"
    shutil.copytree(DGAP, d)
    oc = (d / "test.oc").read_text().replace("1e-31  1e-31  1e-31", "0.05 0.05 0.05")   # observed control
    (d / "test.oc").write_text(oc)
    nc = run_snoop(["screen", d / "test.cfg", "--min-redundancy", "0.25"])
    table = nc.out[nc.out.index("not checkable"):]
    assert "MDB [m]" in table and "control 11 XYZ" in table
    mdb = float(table.split("control 11 XYZ")[1].split("│")[2])
    assert 0.1 < mdb < 2.0                          # metres, not micrometres (1e5 and more)
    worst = run_snoop(["adjust", d / "test.cfg", "--worst", "30"]).out
    rows = {line.split("│")[1].strip(): line for line in worst.splitlines() if line.count("│") > 5}
    assert " m │" in rows["control 31 X"] and " um │" in rows["image 2 point 33 x"]
