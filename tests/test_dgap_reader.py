"""DGAP project reader (seed 000, section 15): every file type, errors with file and line."""
from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest

from snoop.errors import InputError
from snoop.io.dgap import read_dgap_case, write_dgap_case

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "cases" / "dgap-schw-ack-dpe"
GON = np.pi / 200


@pytest.fixture
def project(tmp_path):
    """A writable copy of the example project; returns its directory."""
    d = tmp_path / "p"
    shutil.copytree(EXAMPLE, d)
    for f in d.iterdir():
        f.chmod(0o644)
    return d


def _write(d, name, text, cfg_line=None):
    (d / name).write_text(text)
    if cfg_line:
        cfg = (d / "test.cfg").read_text().replace("stop-dep", cfg_line + "\nstop-dep")
        (d / "test.cfg").write_text(cfg)


# -- the example ---------------------------------------------------------------------------
def test_example_counts_and_values():
    case = read_dgap_case(EXAMPLE / "test.cfg")
    assert case.model_type == "bundle"
    assert case.sigma0 == 6.0e-6
    assert len(case.images) == 2 and len(case.cameras) == 1 and len(case.stations) == 2
    assert len(case.image_points) == 18
    assert len(case.points) == 9
    # text after the closing stop-dep is ignored
    assert "4711" not in {ip.point for ip in case.image_points}
    assert "111" not in case.points
    ip = case.image_points[0]
    assert (ip.image, ip.point) == ("1", "11")
    assert ip.x == pytest.approx(16.012e-3) and ip.y == pytest.approx(79.963e-3)
    assert ip.sx == pytest.approx(6e-6) and ip.raw == (16.012, 79.963, 0.006, 0.006)
    cam = case.cameras["101"]
    assert (cam.c, cam.xp, cam.yp) == (pytest.approx(0.150), 0.0, 0.0)
    assert cam.format == (pytest.approx(0.23), pytest.approx(0.23))
    st = case.stations["2"]
    assert st.eo_type == "ext-ori-pok-rot" and st.unit == "gon"
    np.testing.assert_allclose(st.X0, [5918.253, 5134.023, 2022.014])
    np.testing.assert_allclose(st.angles, np.array([0, 0, 6.89616]) * GON)
    np.testing.assert_allclose(case.points["33"].xyz, [5909.264, 4314.283, 455.484])
    assert case.points["33"].sxyz[0] == 1e-31 and case.points["32"].sxyz[2] == 1e31


def test_example_lsp_and_pr():
    case = read_dgap_case(EXAMPLE / "test.cfg")
    o = case.lsp
    assert o.max_iter == 10 and o.check == (False, False, True, False)
    assert o.conv == (0.001, 0.001, 1.57e-6, 1e-8)
    assert (o.smin, o.smax, o.smin_u, o.smax_u) == (1e-30, 1e30, 1e-31, 1e31)
    assert (o.unksup_wt, o.constr_wt, o.ccoef_lim) == (1e10, 1e10, 0.8)
    assert (o.incr_crd, o.incr_rot, o.t_quantile, o.atpv_lim, o.res_lim) == (1.0, 1e-3, 1.96, 1e-4, 0.0)
    assert (o.unit_objc, o.unit_angle, o.adj_interface, o.ap_derivs) == ("m", "gon", "lapack",
                                                                         "image-coords-plus-aps")
    assert [o.state(s) for s in (1e-31, 1e-2, 1e31)] == ["fixed", "observed", "unknown"]
    pr = case.pr
    assert pr.single_ray is True and pr.print_intersection and pr.print_image_coords
    assert pr.print_unknowns == (False, True, False, False, False)
    assert pr.files == ("none",) * 4


def test_input_files_are_not_modified(tmp_path):
    before = {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in EXAMPLE.iterdir()}
    from snoop.adjustment import adjust
    from snoop.models.bundle import BundleBlockModel
    case = read_dgap_case(EXAMPLE / "test.cfg")
    adjust(BundleBlockModel(case), case.sigma0)
    write_dgap_case(case, tmp_path / "out")
    after = {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in EXAMPLE.iterdir()}
    assert before == after
    with pytest.raises(InputError, match="input directory"):
        write_dgap_case(case, EXAMPLE)


# -- single file types ----------------------------------------------------------------------
def test_image_coords_minus_one_and_scale(project):
    _write(project, "test.ic", "1 1e-6\n 11 16012 79963 6 6\n 13 88560 81134 6 6\n-1\n"
                               "2 1e-3\n 11 -73.930 78.706 0.006 0.006\n-1\nstop-dep\n 99 1 1 1 1\n")
    case = read_dgap_case(project / "test.cfg")
    assert [(ip.image, ip.point) for ip in case.image_points] == [("1", "11"), ("1", "13"), ("2", "11")]
    assert case.image_points[1].x == pytest.approx(0.08856)
    assert case.image_points[0].sx == pytest.approx(6e-6)


def test_camera_ccd_pixel_coordinates(project):
    _write(project, "test.ca", "camera-ccd\n101 DCS\n20.0 0.1 -0.2\n3000 2000\n9.0 9.0\nstop-dep\n")
    _write(project, "test.ic", "1 1.0\n 11 1499.5 999.5 0.5 0.5\n 13 0 0 0.5 0.5\nstop-dep\n")
    case = read_dgap_case(project / "test.cfg")
    cam = case.cameras["101"]
    assert cam.type == "ccd" and cam.pixels == (3000, 2000) and cam.pixel_size == (9e-6, 9e-6)
    assert (cam.c, cam.xp, cam.yp) == (pytest.approx(0.02), pytest.approx(1e-4), pytest.approx(-2e-4))
    a, b = case.image_points
    assert (a.x, a.y) == (pytest.approx(0.0), pytest.approx(0.0))     # sensor centre
    assert b.x == pytest.approx(-1499.5 * 9e-6) and b.y == pytest.approx(999.5 * 9e-6)   # top left, y up
    assert a.sx == pytest.approx(4.5e-6)


@pytest.mark.parametrize("unit,factor", [("rad", 1.0), ("deg", np.pi / 180), ("gon", np.pi / 200)])
def test_eo_units_common_type_time_flag(project, unit, factor):
    _write(project, "test.eo", f"common-type\next-ori-opk-rot {unit} 1 0\n0.5 0.5 0.5\n0.01 0.02 0.03\n\n"
                               "1 12.5 5000.0 5027.0 1997.0 0.1 0.2 6.5\n"
                               "2 13.5 5918.0 5134.0 2022.0 -0.1 0.0 6.9\nstop-dep\n")
    case = read_dgap_case(project / "test.cfg")
    st = case.stations["1"]
    assert st.time == 12.5 and st.eo_type == "ext-ori-opk-rot"
    np.testing.assert_allclose(st.angles, np.array([0.1, 0.2, 6.5]) * factor)
    np.testing.assert_allclose(st.s_angles, np.array([0.01, 0.02, 0.03]) * factor)
    np.testing.assert_allclose(st.sX0, [0.5, 0.5, 0.5])
    np.testing.assert_allclose(case.stations["2"].X0, [5918.0, 5134.0, 2022.0])


def test_eo_matrix_flag_and_quaternion(project):
    from snoop.geometry.rotations import rotation_matrix
    ang = np.array([0.01, -0.02, 0.4])
    r = rotation_matrix("ext-ori-opk-fix", ang)
    q = np.array([0.9, 0.1, -0.2, 0.3])
    _write(project, "test.eo", "indiv-type\n"
           "ext-ori-opk-fix 1 rad 0 1\n5000 5027 1997\n1e31 1e31 1e31\n" + " ".join(repr(float(v)) for v in r.ravel()) +
           "\n1e31 1e31 1e31\n"
           "ext-ori-quaternion 2 rad 0 0\n5918 5134 2022\n1e31 1e31 1e31\n" + " ".join(map(str, q)) +
           "\n1e31 1e31 1e31 1e31\nstop-dep\n")
    case = read_dgap_case(project / "test.cfg")
    np.testing.assert_allclose(case.stations["1"].angles, ang, atol=1e-12)
    assert case.stations["1"].matrix_given
    np.testing.assert_allclose(case.stations["2"].angles, q / np.linalg.norm(q))
    assert len(case.stations["2"].s_angles) == 4


def test_object_coords_common_sdev_and_control_support(project):
    _write(project, "test.oc", "common-sdev\n0.05 0.05 0.1\n\n 11 5083.205 5852.099 527.925\n"
                               " 13 5780.020 5906.365 571.549\n 31 5210.879 4258.446 461.810\n"
                               " 33 5909.264 4314.283 455.484\n 12 5430.762 5877.971 504.192\nstop-dep\n")
    _write(project, "test.cs", "# a comment line: ignored\n11 co xyz\n13 ch xy\n31 in z\n#33 ch xyz\n12 in xyz\n"
                               "stop-dep\n", "ctrl-supp test.cs")
    case = read_dgap_case(project / "test.cfg")
    assert case.points["11"].sxyz.tolist() == [0.05, 0.05, 0.1]
    assert [(c.point, c.type, c.components) for c in case.control_support] == [
        ("11", "co", "xyz"), ("13", "ch", "xy"), ("31", "in", "z"), ("12", "in", "xyz")]
    sig = case.point_sigmas()
    assert sig["11"][0].tolist() == [0.05, 0.05, 0.1] and sig["11"][1] == set()
    assert sig["13"][0].tolist() == [1e31, 1e31, 0.1] and sig["13"][1] == {0, 1}
    assert sig["31"][0].tolist() == [0.05, 0.05, 1e31]
    assert sig["33"][1] == set()          # commented out


def test_ap_sets_all_types(project):
    from snoop.geometry.dgap_tables import AP_TYPES
    text = []
    for k, (t, names) in enumerate(AP_TYPES.items()):
        text.append(f"{t} set{k} 101" + (" 92.0" if t in ("p12", "p44") else ""))
        text += [f"0.0 {'1e-31' if j == 0 else '1e+31'}" for j in range(len(names))]
    _write(project, "test.ap", "\n".join(text) + "\nstop-dep\n", "ap-set test.ap")
    case = read_dgap_case(project / "test.cfg")
    assert [s.type for s in case.ap_sets] == list(AP_TYPES)
    counts = {s.type: len(s.values) for s in case.ap_sets}
    assert counts == {"inner-or": 3, "radial-dist": 3, "decentering-dist": 2, "in-plane": 12, "out-of-plane": 3,
                      "p12": 12, "p44": 44, "gap": 10, "australis": 10, "brown": 10}
    p12 = next(s for s in case.ap_sets if s.type == "p12")
    assert p12.base == pytest.approx(0.092) and p12.sigmas[0] == 1e-31


def test_ap_set_layout_of_seed_example(project):
    _write(project, "test.ap", "inner-or\nset1\n101\n0.0 1e+31\n0.0 1e+31\n0.0 1e+31\nstop-dep\n", "ap-set test.ap")
    case = read_dgap_case(project / "test.cfg")
    (s,) = case.ap_sets
    assert (s.type, s.id, s.camera) == ("inner-or", "set1", "101")


# -- errors: one InputError naming file, line and field -----------------------------------------
BAD = [
    ("test.lsp", "6.0e-6\nten\n", 2, "max_iter"),
    ("test.lsp", "6.0e-6\n10\n0 0 2 0\n", 3, "chk_rot"),
    ("test.lsp", "6.0e-6\n10\n0 0 1 0\n0.001 0.001 1.57e-6 1e-8\n1e-30 1e+30\n1e-31 1e+31\n1e+10 1e+10\n0.80\n"
                 "1e0 1e-3\n1.96\n1e-4\n0.\nm grad\n", 13, "unit_angle"),
    ("test.lsp", "-6.0e-6\n", 1, "sigma0"),
    ("test.ca", "camera-frame\n101 RMK\n150.000 0.0 x\n", 3, "yp"),
    ("test.ca", "camera-round\n", 1, "camera type"),
    ("test.im", "image-frame 1 1 101\nimage-frame 2 2\n", 2, "camera_id"),
    ("test.im", "image-frame 1 1 999\n", 1, "camera_id"),
    ("test.ic", "1 1e-3\n 11 16.012 79.963 0.006\n 13 88.560 81.134 0.006 0.006\n", 2, "4 field(s)"),
    ("test.ic", "1 1e-3\n 11 16.012 79.963 0.006\n", 2, "sy"),
    ("test.ic", "1 1e-3\n 11 16.012 79.963 0.006 -0.006\n", 2, "sy"),
    ("test.ic", "7 1e-3\n 11 16.012 79.963 0.006 0.006\n", 1, "image_id"),
    ("test.ic", "1 1e-3\n 11 16.012 79.963 0.006 0.006\n 11 16.012 79.963 0.006 0.006\n", 3, "twice"),
    ("test.eo", "indiv-type\next-ori-pok-rot 1 gon 0 0\n5000.765 5027.343\nstop-dep\n", 3, "Zo"),
    ("test.eo", "indiv-type\next-ori-xyz 1 gon 0 0\n", 2, "eo_type"),
    ("test.eo", "indiv-type\next-ori-pok-rot 1 grad 0 0\n", 2, "unit_angle"),
    ("test.eo", "per-station\n", 1, "sdev_type"),
    ("test.oc", "indiv-sdev\n 11 5083.205 5852.099 527.925 1e-31 1e-31\n 13 1 2 3 1 1 1\n", 2, "6 field(s)"),
    ("test.oc", "indiv-sdev\n 11 5083.205 5852.099 527.925 1e-31 1e-31\nstop-dep\n", 2, "sZ"),
    ("test.oc", "every-sdev\n", 1, "sdev type"),
    ("test.pr", "1\n0 0 1 1\n0 1 0 0 x\n", 3, "pr_att_cor"),
    ("test.cfg", "params test.pr\nfoo test.x\n", 2, "unknown keyword"),
    ("test.cfg", "params test.pr\ncamera missing.ca\n", 2, "not found"),
    ("test.cfg", "params test.pr\npos-cor missing.pcor\n", 2, "pos-cor: file 'missing.pcor' not found"),
    ("test.cfg", "att-cor missing.acor\n", 1, "att-cor: file 'missing.acor' not found"),
]


@pytest.mark.parametrize("name,text,line,field", BAD)
def test_parse_errors_name_file_line_field(project, name, text, line, field):
    if name == "test.cfg":
        (project / "test.pcor").write_text("x\n")
        (project / "test.acor").write_text("x\n")
    (project / name).write_text(text)
    with pytest.raises(InputError) as exc:
        read_dgap_case(project / "test.cfg")
    e = exc.value
    assert Path(e.path).name == name
    assert e.line == line
    assert field in e.message
    assert "\n" not in str(e)


def test_control_support_errors(project):
    _write(project, "test.cs", "11 co xyz\n12 cx xyz\n", "ctrl-supp test.cs")
    with pytest.raises(InputError) as exc:
        read_dgap_case(project / "test.cfg")
    assert (Path(exc.value.path).name, exc.value.line) == ("test.cs", 2) and "cs type" in exc.value.message
    _write(project, "test.cs", "11 co xyz\n99 ch xy\n")
    with pytest.raises(InputError) as exc:
        read_dgap_case(project / "test.cfg")
    assert exc.value.line == 2 and "99" in exc.value.message


def test_ap_set_errors(project):
    _write(project, "test.ap", "radial-dist r1 101\n0 1e31\n0 1e31\n", "ap-set test.ap")
    with pytest.raises(InputError) as exc:
        read_dgap_case(project / "test.cfg")
    assert Path(exc.value.path).name == "test.ap" and exc.value.line == 3 and "K3" in exc.value.message
    _write(project, "test.ap", "radial-dist r1 999\n")
    with pytest.raises(InputError) as exc:
        read_dgap_case(project / "test.cfg")
    assert exc.value.line == 1 and "camera" in exc.value.message


def test_cli_bad_input_exit_code_2_one_line(project, capsys):
    from snoop.cli import main
    (project / "test.lsp").write_text("6.0e-6\nten\n")
    code = main(["adjust", str(project / "test.cfg")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.count("\n") == 0 and "test.lsp:2" in err and "max_iter" in err and "Traceback" not in err


def test_write_roundtrip(tmp_path):
    case = read_dgap_case(EXAMPLE / "test.cfg")
    cfg = write_dgap_case(case, tmp_path / "copy")
    again = read_dgap_case(cfg)
    assert [(i.image, i.point, i.raw) for i in again.image_points] == [(i.image, i.point, i.raw)
                                                                      for i in case.image_points]
    assert again.lsp == case.lsp and again.pr == case.pr
    for s in case.stations:
        np.testing.assert_allclose(again.stations[s].angles, case.stations[s].angles, rtol=1e-15)
        np.testing.assert_array_equal(again.stations[s].file_sigmas(), case.stations[s].file_sigmas())
    for p in case.points:
        np.testing.assert_array_equal(again.points[p].xyz, case.points[p].xyz)
