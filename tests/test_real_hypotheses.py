"""The hypotheses on DBAT's real projects (their DGAP conversions in ../shared; the data
is third-party and stays there): sxb's manually marked points of one image share an
offset, and camcal's four fixed corners of a sheet that is not flat. Skipped where
../shared is absent."""
from pathlib import Path

import numpy as np
import pytest

import snoop
from snoop.screening import ScreenSettings

REAL = Path(__file__).resolve().parents[2] / "shared" / "cases" / "real"


def _case(name):
    cfg = REAL / name / "dgap" / "project.cfg"
    if not cfg.exists():
        pytest.skip(f"{cfg} is absent (the real projects stay in ../shared)")
    return snoop.read_case(cfg)


def test_sxb_names_the_offset_of_the_marks_in_image_5():
    """Without hypotheses the loop removes image 5's points 563, 552, 351, 651 and 607
    one per run (x residuals of -12 to -15 um, all in one direction); with them it names
    the offset of that image's control points (the manually marked ones) as a whole,
    about +20 um in x, and removes none of them."""
    sr = snoop.screen(_case("dbat-sxb"))
    first = sr.eliminations[0]
    assert first.kind == "hypothesis" and first.group == "marks-shift"
    assert first.point == "control points in image 5"
    est, sig = np.array(first.hypothesis.estimate), np.array(first.hypothesis.sigma)
    assert 15e-6 < est[0] < 26e-6 and abs(est[0]) > 5 * sig[0] and abs(est[1]) < 3 * sig[1]
    removed = {e.point for e in sr.kept_out if e.kind == "image-point" and e.group == "5"}
    assert not removed & {"563", "552", "651", "607"}
    off = snoop.screen(_case("dbat-sxb"), ScreenSettings(hypotheses=False, bulk_from=0))
    assert [e.point for e in off.eliminations[:5]] == ["563", "552", "351", "651", "607"]
    # the default takes 492 (control) and 422 (image 1), which do not see image 5's tests,
    # together with 563 in run 1: the same eliminations, in fewer runs
    bulk = snoop.screen(_case("dbat-sxb"), ScreenSettings(hypotheses=False))
    assert [e.label for e in bulk.runs[0].eliminated] == ["image 5 point 563 xy", "control 492 XYZ",
                                                           "image 1 point 422 xy"]
    assert sorted(e.label for e in bulk.kept_out) == sorted(e.label for e in off.kept_out)
    assert len(bulk.runs) < len(off.runs)


def test_camcal_frees_one_corner_of_the_sheet_and_names_the_others_as_rivals():
    """The four control points are fixed at the nominal corners of a sheet that is not
    flat: freeing any one of them explains the twist (their tests cannot be told apart),
    freeing a second would leave the datum undetermined (refused when tried). Before,
    the loop removed 20 of the 21 rays of 1004 one by one."""
    sr = snoop.screen(_case("dbat-camcal"), ScreenSettings(test="tau", max_eliminations=3))
    first = sr.eliminations[0]
    corners = {"1001", "1002", "1003", "1004"}
    assert first.kind == "hypothesis" and first.group == "control-point" and first.run == 1
    freed = first.point.split()[-1]
    assert freed in corners and first.action == "weight-0"
    rivals = {r["label"].split()[-1]: r["rho"] for r in first.hypothesis.rivals}
    assert set(rivals) == corners - {freed} and min(rivals.values()) > 0.99
    assert sr.cleaned_case.check_components[freed] == {0, 1, 2}
    refused = [why for rec in sr.runs for label, why in rec.refused if "control-point" in label]
    assert all("undetermined" in why for why in refused)
    assert [e.group for e in sr.kept_out].count("control-point") == 1          # one corner only
    assert not [e for e in sr.kept_out if e.kind == "image-point" and e.point == freed]


def test_sxb_from_dbat_s_own_files_names_the_manual_marks_of_image_5():
    """Read from DBAT's tables (cases/real/dbat-sxb/case.toml), image 5's marks have two
    classes: 9 points marked by hand and 180 automatic (smart) points. A shift of either
    class explains the same (the image's orientation takes up a common shift: rho
    0.99998); the tie goes to the better controlled hypothesis, the manual marks (r 0.22
    against 0.04), which is what the DBAT user would check. Its estimate is the DGAP
    conversion's (+20 um in x), and without hypotheses the same five points go."""
    toml = Path(__file__).resolve().parents[1] / "cases" / "real" / "dbat-sxb" / "case.toml"
    if not (REAL / "dbat-sxb" / "raw" / "sxb.xml").exists():
        pytest.skip(f"{REAL / 'dbat-sxb' / 'raw'} is absent (the real projects stay in ../shared)")
    sr = snoop.screen(snoop.read_case(toml))
    first = sr.eliminations[0]
    assert first.kind == "hypothesis" and first.point == "manual marks in image 5"
    h = first.hypothesis
    assert h.observations == 18 and h.redundancy_number > 0.1
    assert [(r["label"], r["rho"] > 0.999) for r in h.rivals] == [("automatic marks in image 5", True)]
    est, sig = np.array(h.estimate), np.array(h.sigma)
    assert 15e-6 < est[0] < 26e-6 and abs(est[0]) > 5 * sig[0] and abs(est[1]) < 3 * sig[1]
    assert not {e.point for e in sr.kept_out if e.kind == "image-point" and e.group == "5"}
    off = snoop.screen(snoop.read_case(toml), ScreenSettings(hypotheses=False, bulk_from=0))
    assert [e.point for e in off.eliminations[:5]] == ["563", "552", "351", "651", "607"]


def test_camcal_from_the_photomodeler_export_frees_a_corner_and_removes_a_handful_of_rays():
    """camcal read from PhotoModeler's export (cases/real/dbat-camcal): the loop (tau)
    frees one corner of the sheet, then removes single rays, of which at most a handful
    belong to the other control points (before hypotheses: 20 of 21 rays of 1004, 86
    runs). A shift of a whole image is not accepted: its orientation absorbs more than
    99 % of it (mean redundancy number about 1e-3); with the gate off (R = 0) one is."""
    toml = Path(__file__).resolve().parents[1] / "cases" / "real" / "dbat-camcal" / "case.toml"
    if not (REAL / "dbat-camcal" / "raw").exists():
        pytest.skip(f"{REAL / 'dbat-camcal' / 'raw'} is absent (the real projects stay in ../shared)")
    sr = snoop.screen(snoop.read_case(toml), ScreenSettings(test="tau"))
    first, rest = sr.eliminations[0], sr.eliminations[1:]
    assert first.group == "control-point" and first.point.split()[-1] in {"1001", "1002", "1003", "1004"}
    assert all(e.kind == "image-point" for e in rest) and len(rest) <= 20
    assert sum(e.point in {"1001", "1002", "1003", "1004"} for e in rest) <= 5
    tested = [h for rec in sr.runs for h in rec.hypotheses]
    gated = [h for h in tested if h.get("not_checkable")]
    assert gated and all(h["mean_redundancy"] < 0.01 and h["kind"] == "image-shift" for h in gated)
    open_gate = snoop.screen(snoop.read_case(toml), ScreenSettings(test="tau", max_eliminations=2,
                                                                    min_hypothesis_redundancy=0.0))
    second = open_gate.eliminations[1]
    assert second.group == "image-shift" and second.hypothesis.redundancy_number < 0.01
