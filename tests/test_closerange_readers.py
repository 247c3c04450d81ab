"""Readers of DBAT's and PhotoModeler's formats (snoop.io.dbat, snoop.io.photomodeler),
the case files, the conversion to snoop's bundle case and the writer of cleaned
projects. The data are DBAT's demo projects in ../shared/cases/real (BSD licence,
never copied into the repository); the tests skip when they are absent."""
import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest

from snoop.errors import InputError
from snoop.problem import Action, Elimination
from snoop.io.closerange import (eliminated, read_closerange_case, to_bundle_case, write_cleaned)
from snoop.io.dbat import read_dbat
from snoop.io.photomodeler import read_photomodeler

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "cases" / "real"
CASES = ROOT / "cases" / "real"
need_data = pytest.mark.skipif(not (DATA / "dbat-sxb" / "raw" / "sxb.xml").exists(),
                               reason=f"DBAT's demo data not found in {DATA} (../shared/cases/real)")
CAMCAL = DATA / "dbat-camcal" / "raw"
SXB = DATA / "dbat-sxb" / "raw"
ROMA = DATA / "dbat-roma" / "raw"


def camcal(control="camcal-fixed.txt", fmt="id,label,x,y,z"):
    return read_photomodeler(CAMCAL / "camcal-pmexport.txt", control=CAMCAL / control, control_format=fmt)


def digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(Path(folder).iterdir()) if p.is_file()}


# -- PhotoModeler ----------------------------------------------------------------------------------
@need_data
def test_photomodeler_export():
    p = camcal()
    assert (len(p.photos), len(p.marks), len(p.approximations)) == (21, 2074, 100)
    cam = p.cameras["1"]
    # line 2 (image size) and line 4 (camera) of the export
    assert cam.image_size == (2272, 1704)
    assert (cam.cc, cam.px, cam.py, cam.K, cam.P) == (7.4653, 3.6173, 2.6128, (0.00498, -0.0001, 0.0),
                                                       (-0.00006, -0.00004))
    assert cam.pixel_size == pytest.approx(5.43764 / 1704)        # DBAT: "Pixel height 0.0031911"
    assert cam.aspect == pytest.approx((7.25319 / 2272) / (5.43764 / 1704) - 1)
    # photo block 0: "0 0.455 1.794 1.468 -179.839 -1.181 -39.420" (X Y Z kappa phi omega)
    eo = p.photos["1"].eo
    np.testing.assert_allclose(eo[:3], [0.455, 1.794, 1.468])
    np.testing.assert_allclose(np.degrees(eo[3:]), [-39.420, -1.181, -179.839])
    assert p.photos["21"].path.endswith("P8250041.JPG")
    assert all(m.sx == m.sy == 0.1 for m in p.marks)
    assert set(p.control) == {"1001", "1002", "1003", "1004"}
    assert all(c.sigma == (0, 0, 0) for c in p.control.values())
    np.testing.assert_allclose(p.control["1001"].xyz, [0, 1, 0])
    weighted = camcal("camcal-1mm.txt", "id,label,x,y,z,sxyz")
    assert weighted.control["1004"].sigma == (1e-3, 1e-3, 1e-3)


@need_data
def test_photomodeler_photo_numbers_are_dbats_image_ids():
    """DBAT's top residual list names image 5 for point 1003 at (1901.09, 1200.42):
    the export's zero-based photo 4."""
    marks = {(m.image, m.point): (m.col, m.row) for m in camcal().marks}
    for line in (CAMCAL / "top_residuals.txt").read_text().splitlines():
        if line.startswith("#"):
            continue
        pid, img, x, y = (t.strip() for t in line.split(",")[:4])
        col, row = marks[(img, pid)]
        assert (round(col, 2), round(row, 2)) == pytest.approx((float(x), float(y)), abs=0.006)


# -- DBAT -------------------------------------------------------------------------------------------
@need_data
def test_dbat_sxb():
    p = read_dbat(SXB / "sxb.xml")
    assert (len(p.photos), len(p.marks)) == (5, 1196)
    # sxy="0.5" for markpts.txt, sxy="1.0" for smartpts.txt
    assert sum(m.sx == 0.5 for m in p.marks) == 47 and sum(m.sx == 1.0 for m in p.marks) == 1149
    assert set(p.check_points) == {"351", "410"} and len(p.control_points) == 14
    assert p.control["317"].sigma == (0.02, 0.02, 0.04) and p.control["317"].label == "B2.16"
    cam = p.cameras["1"]
    assert (cam.cc, cam.px, cam.py, cam.pixel_size, cam.image_size) == (123.9392, 26.577, 38.811, 0.006, (8858, 12996))
    assert cam.estimate == set()                               # <io>false</io>
    assert all(ph.eo is None for ph in p.photos.values())      # no prior EO: resection
    assert p.min_rays == 2


def _report_fixed_eo(report):
    """(photo, parameter) pairs that DBAT's report prints without a deviation."""
    fixed, photo, param = set(), None, None
    lines = Path(report).read_text().splitlines()
    for i, ln in enumerate(lines):
        t = ln.strip()
        if t.startswith("Photo ") and ":" in t and t.split()[1].rstrip(":").isdigit():
            photo = t.split()[1].rstrip(":")
        elif t == "Quality":
            photo = None
        elif photo and t.rstrip(":") in ("Omega", "Phi", "Kappa", "Xc", "Yc", "Zc"):
            param = t.rstrip(":")
            if not lines[i + 2].strip().startswith("Deviation"):
                fixed.add((photo, param))
    return fixed


@need_data
def test_dbat_roma_camera_and_datum():
    p = read_dbat(ROMA / "romabundledemo.xml")
    assert (len(p.photos), len(p.marks), len(p.control)) == (60, 90561, 0)
    cam = p.cameras["1"]
    assert (cam.cc, cam.px, cam.py, cam.K) == (24.3581, 18.1143, 12.0, (2.174e-4, -1.518e-7, 0.0))
    assert cam.pixel_size == pytest.approx(24 / 3744)
    # DBAT's report: "Calibration: yes (cc px py K1 K2)"
    assert cam.estimate == {"cc", "px", "py", "K1", "K2"}
    np.testing.assert_allclose(p.photos["19"].eo, [3.48, 19.89, -11.75] + list(np.radians([-64.14, 9.70, -15.46])))
    names = ("Xc", "Yc", "Zc", "Omega", "Phi", "Kappa")
    fixed = {(k, names[j]) for k, ph in p.photos.items() for j, f in enumerate(ph.fixed) if f}
    assert fixed == _report_fixed_eo(ROMA / "report.txt")      # photo 1 and photo 19's Yc


# -- malformed input ----------------------------------------------------------------------------------
@pytest.fixture
def sxb_copy(tmp_path):
    if not SXB.exists():
        pytest.skip(f"DBAT's demo data not found in {DATA}")
    d = tmp_path / "sxb"
    shutil.copytree(SXB, d)
    return d


def edit(path, lineno, new):
    lines = path.read_text(encoding="utf-8").splitlines()
    lines[lineno - 1] = new
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


@pytest.mark.parametrize("lineno, text, message", [
    (3, "333, 1, 2158.2500,  x", "y: 'x' is not a number"),
    (3, "333, 1, 2158.2500", "3 field(s), want 4 (id,im,x,y)"),
    (3, "333, 9, 2158.2500, 1135.5", "im: image 9 is not in the image list"),
    (3, "33.5, 1, 2158.2500, 1135.5", "id: '33.5' is not a non-negative integer id"),
    (3, "333, 1, 2158.2500, nan", "y: 'nan' is not a finite number"),
    (3, "333, 1, 2_158.25, 1135.5", "x: '2_158.25' is not a number"),
    (3, "333, 1, 2158.25, 2e6", "outside the plausible range of a pixel coordinate"),
    (3, "317, 1, 2158.2500, 1135.5", "id: point 317 measured twice in image 1"),
])
def test_bad_table_lines(sxb_copy, lineno, text, message):
    edit(sxb_copy / "markpts.txt", lineno, text)
    with pytest.raises(InputError) as e:
        read_dbat(sxb_copy / "sxb.xml")
    assert Path(e.value.path).name == "markpts.txt" and e.value.line == lineno
    assert message in e.value.message


@pytest.mark.parametrize("file, lineno, text, message", [
    ("sxb.xml", 51, '      <file format="id,label,x,y,q">reference/sxb-control.txt</file>', "unknown field 'q'"),
    ("sxb.xml", 51, '      <file format="id,label,x,y,z">reference/nothere.txt</file>', "file 'reference/nothere.txt' not found"),
    ("sxb.xml", 51, '      <file format="id,label,x,y,z">reference/sxb-control.txt</fil>', "XML: mismatched tag"),
    ("sxb.xml", 74, "        <sensor>53.14800</sensor>", "<sensor>: want 'width,height'"),
    ("sxb.xml", 81, "        <model>2</model>", "lens model 2 not supported"),
    ("sxb-control.txt", 2, "317, B2.16, 999604.580, 112344.443, 139.453, 0.02, -0.02, 0.04", "sy: a standard deviation must not be negative"),
    ("sxb-control.txt", 2, "317, B2.16, 3e8, 112344.443, 139.453, 0.02, 0.02, 0.04",
     "outside the plausible range of a coordinate"),
    ("sxb-control.txt", 2, "317, B2.16, 999604.580, 112344.443, 139.453, 0.02, 1e-13, 0.04",
     "outside the plausible range of a standard deviation"),
    ("images.txt", 3, "1, data/prague2016/sxb/images/8936.jpg", "id: image 1 given twice"),
])
def test_bad_project_files(sxb_copy, file, lineno, text, message):
    edit(sxb_copy / file, lineno, text)
    with pytest.raises(InputError) as e:
        read_dbat(sxb_copy / "sxb.xml")
    assert Path(e.value.path).name == file and e.value.line == lineno, str(e.value)
    assert message in e.value.message


def test_bom_and_encoding(sxb_copy):
    ref = read_dbat(sxb_copy / "sxb.xml")
    for f in ("sxb.xml", "markpts.txt", "sxb-control.txt"):
        p = sxb_copy / f
        p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    with_bom = read_dbat(sxb_copy / "sxb.xml")
    assert [(m.point, m.col, m.row) for m in with_bom.marks] == [(m.point, m.col, m.row) for m in ref.marks]
    assert set(with_bom.control) == set(ref.control)
    (sxb_copy / "smartpts.txt").write_bytes(b"# id, image, x, y\n65257, 1, 3025.6\xe9, 749.5\n")
    with pytest.raises(InputError) as e:
        read_dbat(sxb_copy / "sxb.xml")
    assert e.value.line == 2 and "not UTF-8" in e.value.message


@need_data
@pytest.mark.parametrize("lineno, text, message", [
    (2, " 0.000500 20", "the image width and height in pixels are missing"),
    (4, " 7.4653  3.6173  2.6128 7.25319 5.43764 0.00498 -0.00010 0.00000 -0.00006", "9 field(s), want 10"),
    (7, "   0    0.455    1.794    1.468 -179.839   -1.181", "6 field(s), want 7"),
    (13, "   2    0.470    2.027    1.640  -90.124   -1.818  -39.740", "photo number 2, want 1"),
    (12, "   7 data/dbat/images/cam/P8250022.JPG", None),
    (236, "   0        3 1217.8557 1456.1798  0.10000", "marked point: 5 field(s), want 6"),
    (236, "   0        3 1217.8557 1456.1798  0.10000 -1", "must not be negative"),
    (236, "  25        3 1217.8557 1456.1798  0.10000 0.1", "photo 25 has no photo block"),
    (236, "   0        2 1217.8557 1456.1798  0.10000 0.1", "point 2 marked twice on photo 0"),
    # the input rules of every reader: strict decimal numbers, plausible ranges
    (236, "   0        3 1217.8557 1_456.1798  0.10000 0.1", "marked point y: '1_456.1798' is not a number"),
    (236, "   0        3 1217.8557 1.4e7  0.10000 0.1", "outside the plausible range of a pixel coordinate"),
    (7, "   0    0.455    1.794    1.468 -179.839   -1.181  -3900", "outside the plausible range of an angle"),
    (4, "  0.01  3.6173  2.6128 7.25319 5.43764 0.00498 -0.00010 0.00000 -0.00006 -0.00004",
     "outside the plausible range of a camera constant"),
    (141, "       8    0.85697    1.14312    0.00019   0.000043   0.000041   0.000073", "point 8 given twice"),
])
def test_bad_photomodeler_lines(tmp_path, lineno, text, message):
    src = CAMCAL / "camcal-pmexport.txt"
    p = tmp_path / src.name
    shutil.copy(src, p)
    edit(p, lineno, text)
    with pytest.raises(InputError) as e:
        read_photomodeler(p)
    assert Path(e.value.path) == p and e.value.line is not None
    if message:
        assert message in e.value.message and e.value.line == lineno


# -- the case files -----------------------------------------------------------------------------------
@need_data
@pytest.mark.parametrize("name, n_marks, estimate", [
    ("dbat-camcal", 2074, {"cc", "px", "py", "as", "K1", "K2", "K3", "P1", "P2"}),
    ("dbat-sxb", 1196, set()), ("dbat-roma", 90561, {"cc", "px", "py", "K1", "K2"})])
def test_case_files(name, n_marks, estimate):
    p = read_closerange_case(CASES / name)
    assert p.name == name and len(p.marks) == n_marks and p.cameras["1"].estimate == estimate
    assert p.sigma0_prior == 1.0
    case = to_bundle_case(p)                       # the bundle case keeps the case's name
    assert case.name == name and case.origin is p and len(case.image_points) == n_marks


def test_case_file_errors(tmp_path):
    t = tmp_path / "case.toml"
    t.write_text('[case]\nname = "x"\nmodel = "bundle"\n[files]\nformat = "australis"\n')
    with pytest.raises(InputError) as e:
        read_closerange_case(tmp_path)
    assert e.value.line == 5 and "format" in e.value.message
    t.write_text('[case]\nmodel = "bundle"\n[files]\nformat = "photomodeler"\n')
    with pytest.raises(InputError) as e:
        read_closerange_case(tmp_path)
    assert "needs 'export'" in e.value.message
    t.write_text('[files]\nformat = "photomodeler"\nexport = "x.txt"\n[camera]\nestimate = ["cc", "K9"]\n')
    with pytest.raises(InputError) as e:
        read_closerange_case(tmp_path)
    assert e.value.line == 5 and "K9" in e.value.message


# -- conversion to snoop's bundle case ---------------------------------------------------------------------
@need_data
def test_to_bundle_case_reproduces_dbat_sxb_with_snoops_bundle_model():
    """The conversion's conventions (pixel size, image system, principal point), and
    snoop's bundle model on it gives DBAT's published sigma0 1.1786 and redundancy 1261."""
    from snoop.adjustment import adjust
    from snoop.registry import build_model
    case = to_bundle_case(read_closerange_case(CASES / "dbat-sxb"))
    cam = case.cameras["1"]
    assert cam.type == "ccd" and cam.pixels == (8858, 12996) and cam.pixel_size == (6e-6, 6e-6)
    assert cam.xp == pytest.approx((26.577 - 8857 / 2 * 0.006) * 1e-3)
    assert cam.yp == pytest.approx((12995 / 2 * 0.006 - 38.811) * 1e-3)
    ip = case.image_points[0]                       # markpts.txt: 317, 1, 5007.6667, 7275.6667
    assert (ip.image, ip.point) == ("1", "317")
    assert (ip.x, ip.y, ip.sx) == pytest.approx(((5007.6667 - 8857 / 2) * 6e-6, (12995 / 2 - 7275.6667) * 6e-6, 3e-6))
    res = adjust(build_model(case), case.sigma0)
    assert (res.n, res.u, res.redundancy) == (2434, 1173, 1261)
    assert round(res.sigma0 / case.sigma0, 4) == 1.1786


@need_data
def test_to_bundle_case_camcal_lens_as_a_brown_set():
    case = to_bundle_case(camcal())
    (aps,) = case.ap_sets
    assert aps.type == "brown" and aps.names == ("dxp", "dyp", "dc", "K1", "K2", "K3", "P1", "P2", "aspect", "skew")
    # DBAT's K, P with their sign in metre units (K1 mm^-2 x 1e6, K2 mm^-4 x 1e12, P1 mm^-1 x 1e3),
    # the aspect from the format width; nothing estimated without [camera] estimate
    np.testing.assert_allclose(aps.values[:8], [0, 0, 0, 4980.0, -1e8, 0.0, -0.06, -0.04])
    assert aps.values[8] == pytest.approx((7.25319 / 2272) / (5.43764 / 1704) - 1)
    assert np.all(aps.sigmas < 1e-30)
    assert case.lsp.sigma0 == pytest.approx(5.43764 / 1704 * 1e-3)
    p = camcal()
    p.cameras["1"].estimate = {"cc", "px", "py", "K1", "K2"}            # roma's choice
    est = to_bundle_case(p).ap_sets[0]
    assert [n for n, s in zip(est.names, est.sigmas) if s > 1e30] == ["dxp", "dyp", "dc", "K1", "K2"]


# -- writing cleaned projects ------------------------------------------------------------------------------
@need_data
def test_write_cleaned_dbat(tmp_path):
    before = digest(SXB)
    p = read_closerange_case(CASES / "dbat-sxb")
    removed = {("5", "552"), ("1", "65257")}
    xml = write_cleaned(p, tmp_path / "out", removed=removed, to_check={"492"})
    assert digest(SXB) == before                     # input files are never modified
    q = read_dbat(xml)
    assert len(q.marks) == len(p.marks) - 2
    assert {(m.image, m.point) for m in q.marks} == {(m.image, m.point) for m in p.marks} - removed
    assert set(q.check_points) == {"351", "410", "492"} and len(q.control_points) == 13
    assert q.control["317"].sigma == (0.02, 0.02, 0.04)
    assert {m.sx for m in q.marks} == {0.5, 1.0}
    with pytest.raises(InputError, match="never modified"):
        write_cleaned(p, SXB)


@need_data
def test_write_cleaned_from_bundle_case(tmp_path):
    p = camcal()
    p.cameras["1"].estimate = {"cc", "px", "py"}
    case = to_bundle_case(p)
    case, _ = case.apply(Elimination("image-point", "5", "1003", "xy", Action.REMOVE))
    case, _ = case.apply(Elimination("control", "control", "1004", "XYZ", Action.WEIGHT_0))
    removed, checks = eliminated(case)
    assert removed == {("5", "1003")} and checks == {"1004"}
    export = write_cleaned(p, tmp_path, removed, checks)
    q = read_closerange_case(tmp_path)
    assert len(q.marks) == 2073 and ("5", "1003") not in {(m.image, m.point) for m in q.marks}
    assert set(q.check_points) == {"1004"} and set(q.control_points) == {"1001", "1002", "1003"}
    assert q.cameras["1"].estimate == {"cc", "px", "py"}
    assert export.name == "camcal-pmexport.txt"


# -- a small synthetic DBAT project (no shared data needed) -------------------------------------------
SCRIPT = """<?xml version="1.0" encoding="UTF-8"?>
<document dbat_script_version="1.0">
  <c>a comment block</c>
  <input base_dir="$HERE">
    <ctrl_pts><file format="id,x,y,z,sxyz">ref/ctrl.txt</file></ctrl_pts>
    <images><file format="id,path">images.txt</file></images>
    <prior_eo><file format="id,x,y,z,omega,phi,kappa" units="radians">eo.txt</file></prior_eo>
    <image_pts><file format="im,id,x,y,sxy">pts.txt</file></image_pts>
    <cameras>
      <camera>
        <id>7</id><unit>mm</unit><sensor>36,auto</sensor><image>6000,4000</image>
        <focal>35</focal><cc>35.2</cc><pp>18.1,12.05</pp><K>1e-4</K><nK>2</nK><nP>0</nP>
      </camera>
    </cameras>
  </input>
  <operations>
    <operation>
      <set_initial_values><io><aspect>1.001</aspect></io></set_initial_values>
    </operation>
    <operation><set_bundle_estimate_params><io>true</io></set_bundle_estimate_params></operation>
    <operation><set_datum ref_cam="1" ref_base="3">depend</set_datum></operation>
  </operations>
</document>
"""


def synthetic(tmp_path):
    (tmp_path / "ref").mkdir()
    (tmp_path / "ref" / "ctrl.txt").write_text("# id,x,y,z,s\n5, 1, 2, 3, 0.01\n", encoding="utf-8")
    (tmp_path / "images.txt").write_text("1, a.jpg\n2, b.jpg\n3, c.jpg\n", encoding="utf-8")
    (tmp_path / "eo.txt").write_text("1 0 0 10 0 0 0\n2 1 0 10 0 0 0.1\n3 2 -5 10 0 0 0.2\n", encoding="utf-8")
    (tmp_path / "pts.txt").write_text("1,5,100.5,200.25,0.3\n2,5,110,210,0.3\n3,5,120,220,0.4\n", encoding="utf-8")
    (tmp_path / "s.xml").write_text(SCRIPT, encoding="utf-8")
    return read_dbat(tmp_path / "s.xml")


def test_synthetic_dbat_script(tmp_path):
    p = synthetic(tmp_path)
    cam = p.cameras["7"]
    assert cam.pixel_size == pytest.approx(36 / 6000)                 # width given, height auto
    assert (cam.cc, cam.px, cam.py, cam.K, cam.focal) == (35.2, 18.1, 12.05, (1e-4, 0.0, 0.0), 35.0)
    assert cam.aspect == pytest.approx(0.001)                          # <aspect> 1.001 -> as
    assert cam.estimate == {"cc", "px", "py", "as", "sk", "K1", "K2"}  # <io>true</io>, nK 2, nP 0
    assert all(ph.camera == "7" for ph in p.photos.values())
    np.testing.assert_allclose(p.photos["3"].eo, [2, -5, 10, 0, 0, 0.2])
    assert p.photos["1"].fixed == (True,) * 6
    assert p.photos["3"].fixed == (False, True, False, False, False, False)   # |dY| 5 > |dX| 2
    assert [(m.image, m.point, m.col, m.row, m.sx) for m in p.marks][0] == ("1", "5", 100.5, 200.25, 0.3)
    assert p.control["5"].sigma == (0.01, 0.01, 0.01)


def test_case_file_settings(tmp_path):
    synthetic(tmp_path)
    (tmp_path / "case.toml").write_text('[case]\nname = "syn"\nmodel = "bundle"\n[files]\nformat = "dbat"\n'
                                        'project = "s.xml"\n[files.paths]\n"ref/ctrl.txt" = "other.txt"\n'
                                        '[camera]\nestimate = ["cc"]\n[stochastic]\nsigma0 = 2.0\n'
                                        'image_sigma_px = 0.25\n', encoding="utf-8")
    with pytest.raises(InputError) as e:          # [files.paths] wins over the XML's path
        read_closerange_case(tmp_path)
    assert Path(e.value.path).name == "other.txt" and "not found" in e.value.message
    shutil.copy(tmp_path / "ref" / "ctrl.txt", tmp_path / "other.txt")
    p = read_closerange_case(tmp_path)
    assert p.cameras["7"].estimate == {"cc"} and p.sigma0_prior == 2.0
    assert {m.sx for m in p.marks} == {0.25}
    case = to_bundle_case(p)
    assert case.lsp.sigma0 == pytest.approx(2.0 * 36 / 6000 * 1e-3)
    st = case.stations["3"]
    assert st.sX0[1] < 1e-30 and st.sX0[0] > 1e30                     # Yc fixed by the datum


# -- through the command line: one line naming file, line and field, exit 2 ---------------------------
def _dbat_case(d: Path, extra: str = "") -> Path:
    (d / "case.toml").write_text('[case]\nname = "x"\nmodel = "bundle"\n[files]\nformat = "dbat"\n'
                                 f'project = "sxb.xml"\n{extra}', encoding="utf-8")
    return d


@pytest.mark.parametrize("file, lineno, text, where, message", [
    ("markpts.txt", 3, "333, 1, 2158.2500,  x", "markpts.txt:3", "y: 'x' is not a number"),
    ("sxb.xml", 81, "        <model>2</model>", "sxb.xml:81", "lens model 2 not supported"),
    ("case.toml", 5, 'format = "australis"', "case.toml:5", "[files] format: want one of photomodeler, dbat"),
    ("case.toml", 6, 'project = "nothere.xml"', "nothere.xml", "file not found"),
    ("case.toml", 6, 'project = "sxb.xml"\n[camera]\nestimate = ["cc", "K9"]', "case.toml:8", "unknown parameter(s) K9"),
    ("case.toml", 6, 'project = "sxb.xml"\n[stochastic]\nimage_sigma_px = -1', "case.toml:8", "image_sigma_px"),
])
def test_bad_close_range_input_through_the_cli(sxb_copy, capsys, file, lineno, text, where, message):
    from snoop.cli import main
    _dbat_case(sxb_copy)
    before = digest(sxb_copy)
    edit(sxb_copy / file, lineno, text)
    code = main(["adjust", str(sxb_copy)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert where in err and message in err, err
    edited = digest(sxb_copy)
    assert {k for k in before if before[k] != edited[k]} <= {file}           # nothing else written


def test_clean_out_never_writes_into_the_input(sxb_copy, capsys):
    from snoop.cli import main
    _dbat_case(sxb_copy)
    before = digest(sxb_copy)
    code = main(["screen", str(sxb_copy), "--max-eliminations", "1", "--quiet", "--clean-out", str(sxb_copy)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "never modified" in err and len(err.splitlines()) == 1, err
    assert digest(sxb_copy) == before


def test_clean_out_in_the_projects_format_reads_back(sxb_copy, tmp_path, capsys):
    """--clean-out writes the DBAT project with the removed marks left out and a
    case.toml; reading it gives the cleaned adjustment."""
    from snoop.cli import main
    _dbat_case(sxb_copy, '[stochastic]\nsigma0 = 1.0\n')
    out = tmp_path / "clean"
    code = main(["screen", str(sxb_copy), "--max-eliminations", "2", "--quiet", "--no-hypotheses",
                 "--bulk-from", "0", "--clean-out", str(out)])      # one per run: the two largest marks
    assert code == 1
    case = registry_read(out)
    assert case.origin.format == "dbat" and (out / "sxb.xml").exists()
    removed = {(m.image, m.point) for m in read_dbat(sxb_copy / "sxb.xml").marks} - \
        {(m.image, m.point) for m in case.origin.marks}
    assert removed == {("5", "552"), ("5", "563")}


def test_clean_out_writes_the_marks_an_accommodated_shift_corrected(sxb_copy, tmp_path):
    """A shift of one class of an image's marks accommodated by the screening: the
    cleaned tables carry those marks' corrected pixel coordinates (the rest unchanged),
    and the cleaned project adjusts to the clean solution's v'Pv (its unknowns lack
    the shift's two)."""
    from snoop import registry
    from snoop.screening import ScreenSettings
    _dbat_case(sxb_copy)
    sr = registry.screen(registry.read_case(sxb_copy), ScreenSettings(max_eliminations=1))
    (e,) = sr.kept_out
    assert e.kind == "hypothesis" and e.hypothesis.label.endswith("marks in image 5")
    out = registry.write_case(sr.cleaned_case, tmp_path / "clean")        # what --clean-out writes
    again = registry.read_case(out)
    before = {(m.image, m.point): (m.col, m.row) for m in read_dbat(sxb_copy / "sxb.xml").marks}
    after = {(m.image, m.point): (m.col, m.row) for m in again.origin.marks}
    moved = {k for k in before if before[k] != after[k]}
    assert moved and {i for i, _ in moved} == {"5"} and len(moved) == e.hypothesis.observations // 2
    dcol = {round(after[k][0] - before[k][0], 6) for k in moved}
    assert len(dcol) == 1 and abs(dcol.pop() - e.hypothesis.estimate[0] / -6e-6) < 1e-6
    _, res = registry.adjust_case(again)
    assert res.vtpv == pytest.approx(sr.final_result.vtpv, rel=1e-6)
    assert res.u == sr.final_result.u - 2


def registry_read(path):
    from snoop import registry
    return registry.read_case(path)


@need_data
def test_mark_classes_of_the_image_tables():
    """sxb measures with two tables: markpts (marked by hand) and smartpts (PhotoModeler's
    smart points); the bundle case's image points carry the class (the screening's
    hypotheses shift a class of an image's marks, its variance groups are classes).
    One table (roma, camcal's export) gives no class."""
    case = to_bundle_case(read_closerange_case(CASES / "dbat-sxb"))
    by_file = {}
    for ip in case.image_points:
        by_file.setdefault(ip.file, set()).add(ip.mark_class)
    assert by_file == {"markpts.txt": {"manual"}, "smartpts.txt": {"automatic"}}
    assert {ip.mark_class for ip in to_bundle_case(camcal()).image_points} == {""}
