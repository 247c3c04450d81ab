"""Bundle block model (DGAP / PAT-B): the printed example, rotations, Jacobian,
redundancy, intersection, automatic approximations, APs and the screening hooks."""
from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from snoop.adjustment import adjust
from snoop.data.bundle import APSet
from snoop.geometry.dgap_tables import EO_TYPES
from snoop.io.dgap import read_dgap_case, write_dgap_case
from snoop.output import bundle_results as br
from snoop.output.dgap_listing import dgap_listing
from snoop.problem import Action, Elimination
from snoop.models.bundle import BundleBlockModel
from snoop.geometry.rotations import (angles_from_matrix, rotation_derivatives,
                                 rotation_matrix)
from snoop.synthetic.aerial import make_aerial_block

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "cases" / "dgap-schw-ack-dpe"
EXPECTED = json.loads((EXAMPLE / "expected.json").read_text())
GON = np.pi / 200


@pytest.fixture(scope="module")
def example():
    case = read_dgap_case(EXAMPLE / "test.cfg")
    model = BundleBlockModel(case)
    return case, model, adjust(model, sigma0=case.sigma0)


def _solve(case):
    m = BundleBlockModel(case)
    return m, adjust(m, sigma0=case.sigma0)


# -- the printed example (seed 000, Anhang A) -------------------------------------------------
def test_example_global_figures(example):
    case, m, r = example
    assert r.iterations == EXPECTED["iterations"] == 3 and r.converged
    assert r.n == 36 and r.u == 27 and r.redundancy == 9
    assert round(r.vtpv, 13) == pytest.approx(2.864e-10)
    assert round(r.sigma0 * 1e6, 2) == 5.64
    hist = br.iteration_history(m, r)
    assert [(f"{h['vtpv']:.2e}", f"{h['sigma0']:.2e}") for h in hist] == [
        (f"{e['vtpv']:.2e}", f"{e['sigma0']:.2e}") for e in EXPECTED["iteration_history"]]
    assert [h["convergence_failed_at"] for h in hist] == ["station 1 phi", "station 1 phi", None]


def test_example_residuals_to_printed_digits(example):
    case, m, r = example
    obs = m.observations
    got = {}
    for i in range(len(obs)):
        got.setdefault(obs.group[i], {}).setdefault(obs.point[i], [None, None])["xy".index(obs.component[i])] = \
            round(r.v[i] * 1e6, 2)
    for img, pts in EXPECTED["residuals_um"].items():
        for p, v in pts.items():
            assert got[img][p] == pytest.approx(v, abs=1e-9), (img, p)
    res = br.image_residuals(m, r)
    for img in ("1", "2"):
        assert np.round(res["images"][img]["rms"] * 1e6, 2).tolist() == EXPECTED["rms_residuals_um"][img]
    assert np.round(np.asarray(res["all"]["rms"]) * 1e6, 2).tolist() == EXPECTED["rms_residuals_um"]["all"]


def test_example_points_and_stations_to_printed_digits(example):
    case, m, r = example
    pts = br.points_json(m, r)
    for p, xyz in EXPECTED["adjusted_object_points_m"].items():
        assert [round(pts[p][k], 3) for k in "XYZ"] == xyz
    for p, s in EXPECTED["object_point_std_m"].items():
        assert [round(pts[p][k], 3) for k in ("sX", "sY", "sZ")] == s
    assert pts["11"]["X"] == 5083.205 and pts["11"]["sX"] == 0.0
    st = br.stations_json(m, r)
    for sid, eo in EXPECTED["exterior_orientations"].items():
        a = eo["adjusted"]
        assert [round(st[sid][k], 3) for k in ("Xo", "Yo", "Zo")] == [a["Xo"], a["Yo"], a["Zo"]]
        assert [round(st[sid][k], 5) for k in ("a1", "a2", "a3")] == [a["phi"], a["omega"], a["kappa"]]
        s = eo["std"]
        assert [round(st[sid][k], 3) for k in ("sXo", "sYo", "sZo")] == [s["Xo"], s["Yo"], s["Zo"]]
        assert [round(st[sid][k], 5) for k in ("sa1", "sa2", "sa3")] == [s["phi"], s["omega"], s["kappa"]]
        assert np.round(st[sid]["rotation_matrix"], 7).tolist() == eo["rotation_matrix"]


def test_example_listing_sections(example):
    case, m, r = example
    text = dgap_listing(m, r)
    for section in ("Input data", "Least-squares parameters/options", "Iteration number 3",
                    "Residuals of image coords.", "*** Final (adjusted) unknown parameters ***",
                    "Check point analysis", "*** Precision from Qxx and Sigma 0 a posteriori ***"):
        assert section in text
    assert "vtpv                   : 4.72e-09" in text
    assert "- object point coords.        : 1.213e+01 m" in text          # printed in Anhang A
    assert "Xo      unk          5000.765      -1.292      4999.473" in text
    assert "Average of std. devs. :    0.053    0.078    0.158" in text
    assert "Contribution to vtpv and sigma 0: 2.864e-10 m^2 5.64 um" in text


def test_redundancy_numbers_sum_to_redundancy(example):
    case, m, r = example
    act = m.observations.active
    assert r.redundancy_numbers[act].sum() == pytest.approx(r.redundancy, abs=1e-8)


# -- rotations (eq. 10.1-10.5) against elementary rotations -----------------------------------
def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _quat(q):
    """Rotation by the unit quaternion q: v -> q v q* with Hamilton products."""
    def mul(a, b):
        return np.array([a[0] * b[0] - a[1:] @ b[1:], *(a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:]))])
    q = q / np.linalg.norm(q)
    qc = q * np.array([1, -1, -1, -1])
    return np.column_stack([mul(mul(q, np.r_[0, e]), qc)[1:] for e in np.eye(3)])


@pytest.mark.parametrize("a", [(0.1, -0.2, 0.3), (-0.7, 0.4, 2.5), (0.01, 0.02, -3.0)])
def test_rotation_matrices_independent_construction(a):
    a1, a2, a3 = a
    # 10.1: omega-phi-kappa about fixed axes, clockwise: R = Rz(k) Ry(p) Rx(o) with cw elementary rotations
    np.testing.assert_allclose(rotation_matrix("ext-ori-opk-fix", np.array(a)),
                               _rz(-a3) @ _ry(-a2) @ _rx(-a1), atol=1e-15)
    np.testing.assert_allclose(rotation_matrix("ext-ori-opk-rot", np.array(a)), _rx(a1) @ _ry(a2) @ _rz(a3),
                               atol=1e-15)
    np.testing.assert_allclose(rotation_matrix("ext-ori-pok-rot", np.array(a)), _ry(a1) @ _rx(a2) @ _rz(a3),
                               atol=1e-15)
    # 10.4 (Australis): azimuth about z, elevation about x (0 = horizontal view), roll about z
    np.testing.assert_allclose(rotation_matrix("ext-ori-australis", np.array(a)),
                               _rz(a1) @ _rx(a2 + np.pi / 2) @ _rz(a3), atol=1e-15)
    q = np.array([0.8, a1, a2, a3])
    q /= np.linalg.norm(q)
    np.testing.assert_allclose(rotation_matrix("ext-ori-quaternion", q), _quat(q), atol=1e-15)


@pytest.mark.parametrize("eo_type", list(EO_TYPES))
def test_angles_from_matrix_inverts_and_derivatives(eo_type):
    rng = np.random.default_rng(3)
    for _ in range(5):
        a = rng.uniform(-1.2, 1.2, 3) if eo_type != "ext-ori-quaternion" else rng.normal(size=4)
        if eo_type == "ext-ori-quaternion":
            a /= np.linalg.norm(a)
            a *= np.sign(a[0])
        r = rotation_matrix(eo_type, a)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(r) == pytest.approx(1.0)
        np.testing.assert_allclose(angles_from_matrix(eo_type, r), a, atol=1e-12)
        d = rotation_derivatives(eo_type, a[None, :])[0]
        h = 1e-6
        for k in range(len(a)):
            e = np.zeros(len(a))
            e[k] = h
            fd = (rotation_matrix(eo_type, a + e) - rotation_matrix(eo_type, a - e)) / (2 * h)
            np.testing.assert_allclose(d[k], fd, atol=1e-9)


def test_example_rotation_matrix_of_the_approximations():
    # Anhang A prints R of the approximations of station 1: kappa 6.56071 gon
    r = rotation_matrix("ext-ori-pok-rot", np.array([0, 0, 6.56071]) * GON)
    np.testing.assert_allclose(np.round(r, 7), [[0.9946945, -0.1028731, 0], [0.1028731, 0.9946945, 0], [0, 0, 1]])


# -- synthetic blocks ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_block(tmp_path_factory):
    d = tmp_path_factory.mktemp("block")
    return make_aerial_block(2, 4, seed=7, directory=d)


def _mixed_case(block):
    """The synthetic block with every EO parameterisation, observed EO and control
    coordinates, and AP sets of several types (image-coords derivatives)."""
    case = read_dgap_case(block["cfg"])
    case.lsp.ap_derivs = "image-coords"
    types = list(EO_TYPES)
    for k, (sid, st) in enumerate(case.stations.items()):
        t = types[k % len(types)]
        r = rotation_matrix(st.eo_type, st.angles)
        st.eo_type = t
        st.angles = angles_from_matrix(t, r)
        n = len(st.angles)
        st.s_angles = np.full(n, 1e31)
        st.s_angles_file = np.full(n, 1e31)
    first = next(iter(case.stations.values()))
    first.sX0 = np.array([0.5, 0.5, 1e31])
    p = block["control"][0]
    case.points[p].sxyz = np.array([0.02, 0.02, 0.05])
    case.ap_sets = [
        APSet("inner-or", "io", "101", np.zeros(3), np.array([1e31, 1e31, 1e-31])),
        APSet("radial-dist", "rd", "101", np.array([1e-3, 0.0, 0.0]), np.array([1e31, 1e-31, 1e-31])),
        APSet("decentering-dist", "dd", "101", np.zeros(2), np.array([1e31, 1e31])),
        APSet("p12", "eb", "101", np.zeros(12), np.r_[1e31, 1e31, np.full(10, 1e-31)], base=0.092),
    ]
    return case


def test_jacobian_against_finite_differences(small_block):
    case = _mixed_case(small_block)
    m = BundleBlockModel(case)
    kinds = set(m.observations.kind)
    assert {"image-point", "control", "eo", "constraint"} <= kinds
    rng = np.random.default_rng(1)
    x = m.parameters.initial + rng.normal(0, 1e-3, len(m.parameters))
    f0, jac = m.evaluate(x)
    jac = jac.toarray()
    for j in range(len(x)):
        col = np.abs(jac[:, j]).max()
        h = 1e-6 / max(col, 1e-12)
        e = np.zeros(len(x))
        e[j] = h
        fd = (m.evaluate(x + e)[0] - m.evaluate(x - e)[0]) / (2 * h)
        assert np.abs(fd - jac[:, j]).max() <= 1e-5 * max(col, 1e-12), m.parameters.label(j)


def test_mixed_parameterisations_converge_and_redundancy(small_block):
    case = _mixed_case(small_block)
    m, r = _solve(case)
    assert r.converged
    assert r.redundancy_numbers[m.observations.active].sum() == pytest.approx(r.redundancy, abs=1e-6)
    # the quaternions stay unit quaternions
    for s in m.station_ids:
        if m.stations[s].eo_type == "ext-ori-quaternion":
            q = m.full_eo(r.x)[s][3:]
            assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    assert r.sigma0 == pytest.approx(5e-6, rel=0.35)


def test_parameterisation_does_not_change_the_solution(small_block):
    base = read_dgap_case(small_block["cfg"])
    m0, r0 = _solve(base)
    for t in ("ext-ori-opk-fix", "ext-ori-quaternion"):
        case = read_dgap_case(small_block["cfg"])
        for st in case.stations.values():
            rr = rotation_matrix(st.eo_type, st.angles)
            st.eo_type = t
            st.angles = angles_from_matrix(t, rr)
            st.s_angles = st.s_angles_file = np.full(len(st.angles), 1e31)
        m, r = _solve(case)
        assert r.sigma0 == pytest.approx(r0.sigma0, rel=1e-7)
        p0, p1 = br.points_json(m0, r0), br.points_json(m, r)
        for p in p0:
            for k in ("X", "Y", "Z", "sZ"):
                assert p1[p][k] == pytest.approx(p0[p][k], abs=1e-5)
        s0, s1 = br.stations_json(m0, r0), br.stations_json(m, r)
        for s in s0:
            np.testing.assert_allclose(s1[s]["rotation_matrix"], s0[s]["rotation_matrix"], atol=1e-9)


def test_intersection_of_new_points_on_noise_free_block(tmp_path):
    b = make_aerial_block(2, 3, seed=4, directory=tmp_path, sigma_image=0.0 + 1e-12)
    case = read_dgap_case(b["cfg"])
    m = BundleBlockModel(case)
    x = m.parameters.initial.copy()
    for s in m.station_ids:        # the true EOs
        X0, ang = b["truth"]["stations"][s]
        idx = m.eo_index[s]
        x[idx] = np.concatenate([X0, ang])
    new = [p for p in m.point_ids if p not in b["control"]]
    xyz, e = m.intersect(new, x)
    truth = np.array([b["truth"]["points"][p] for p in new])
    np.testing.assert_allclose(xyz, truth, atol=1e-4)
    assert e.max() < 1e-4
    # from the approximate EOs the points are intersected as approximations
    assert set(m.approximation_info["intersected"]) == set(new)


def test_example_without_point_approximations(tmp_path):
    d = tmp_path / "p"
    shutil.copytree(EXAMPLE, d)
    for f in d.iterdir():
        f.chmod(0o644)
    lines = (d / "test.oc").read_text().splitlines()
    (d / "test.oc").write_text("\n".join(lines[:5] + ["stop-dep"]) + "\n")
    case = read_dgap_case(d / "test.cfg")
    m, r = _solve(case)
    assert set(m.approximation_info["intersected"]) == {"12", "21", "22", "23", "32"}
    pts = br.points_json(m, r)
    for p, xyz in EXPECTED["adjusted_object_points_m"].items():
        assert [round(pts[p][k], 3) for k in "XYZ"] == xyz
    assert round(r.sigma0 * 1e6, 2) == 5.64
    # intersection from the adjusted EOs lands on the adjusted points (two rays, cm level)
    xyz, e = m.intersect(["12", "22"], r.x)
    np.testing.assert_allclose(xyz, [[pts[p][k] for k in "XYZ"] for p in ("12", "22")], atol=0.02)


def test_automatic_approximations_converge_to_truth(tmp_path):
    b = make_aerial_block(3, 6, seed=11, directory=tmp_path, write_eo=False)
    case = read_dgap_case(b["cfg"])
    assert case.approximations == "auto"
    m, r = _solve(case)
    assert r.converged and r.iterations <= 8
    assert r.sigma0 == pytest.approx(5e-6, rel=0.2)
    planar = m.approximation_info["planar"]
    assert len(planar) == 18
    st = br.stations_json(m, r)
    for s, (X0, ang) in b["truth"]["stations"].items():
        assert np.abs(planar[s]["X0"] - X0).max() < 60          # the planar block is already close
        for k, c in enumerate(("Xo", "Yo", "Zo")):               # the truth, within 4 sigma
            assert abs(st[s][c] - X0[k]) < 4 * st[s]["s" + c] + 0.01, (s, c)
        for k in range(3):                                       # angles in gon, within 4 sigma
            d = (st[s][f"a{k + 1}"] - ang[k] / GON + 200) % 400 - 200
            assert abs(d) < 4 * st[s][f"sa{k + 1}"] + 1e-4, (s, k)
    # the same least-squares solution as from good approximations (EOs given to the truth)
    given = read_dgap_case(b["cfg"])
    from snoop.data.bundle import Station
    for s, (X0, ang) in b["truth"]["stations"].items():
        given.stations[s] = Station(s, "ext-ori-pok-rot", "rad", X0 + 1.0, np.full(3, 1e31), ang + 1e-3,
                                    np.full(3, 1e31))
    given.approximations = "given"
    mg, rg = _solve(given)
    assert rg.vtpv == pytest.approx(r.vtpv, rel=1e-8)
    sg = br.stations_json(mg, rg)
    for s in st:
        assert sg[s]["Xo"] == pytest.approx(st[s]["Xo"], abs=1e-4)
    pts = br.points_json(m, r)
    err = np.array([[pts[p][k] - b["truth"]["points"][p][i] for i, k in enumerate("XYZ")] for p in pts])
    sig = np.array([[pts[p][k] for k in ("sX", "sY", "sZ")] for p in pts])
    assert np.all(np.abs(err) < 4.5 * sig + 1e-3)               # the truth within the precision
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    assert rms[0] < 0.1 and rms[1] < 0.1 and rms[2] < 0.6


def test_additional_parameters_t_test(tmp_path):
    b = make_aerial_block(3, 6, seed=7, directory=tmp_path)
    case = read_dgap_case(b["cfg"])
    case.lsp.ap_derivs = "image-coords"
    k1 = 1.5e-2                                     # 50 um at r = 0.15 m
    for ip in case.image_points:
        r2 = ip.x ** 2 + ip.y ** 2
        ip.x += k1 * ip.x * r2
        ip.y += k1 * ip.y * r2
    case.ap_sets = [APSet("radial-dist", "rd", "101", np.zeros(3), np.array([1e31, 1e-31, 1e-31]))]
    m, r = _solve(case)
    aps = {a["parameter"]: a for a in br.additional_parameters(m, r)}
    assert aps["K1"]["state"] == "significant" and abs(aps["K1"]["t"]) > 5
    assert aps["K1"]["t"] == pytest.approx(aps["K1"]["value"] / aps["K1"]["sigma"])
    assert abs(aps["K1"]["value"] - k1) < 3 * aps["K1"]["sigma"]
    assert aps["K2"]["state"] == "eliminated" and aps["K2"]["sigma"] == 0.0
    assert r.sigma0 == pytest.approx(5e-6, rel=0.35)


# -- screening hooks ------------------------------------------------------------------------
def test_remove_image_point_stays_listed(example):
    case, m0, r0 = example
    e = Elimination("image-point", "1", "21", "xy", m0.elimination_action("image-point", "1", "21", "xy"))
    assert e.action == "remove"
    new, _ = case.apply(e)
    assert not any(ip.removed for ip in case.image_points)        # the old case is untouched
    m, r = _solve(new)
    # point 21 keeps 1 ray in image 2: fewer than 2 -> no unknowns, rays listed only
    assert "21" not in m.point_ids
    assert {(d["image"], d["point"]) for d in br.model_json(m, r)["unused_rays"]} == {("1", "21"), ("2", "21")}
    assert r.n == 32 and r.u == 24 and r.redundancy == 8
    back = new.revert(e)
    m2, r2 = _solve(back)
    assert r2.vtpv == pytest.approx(r0.vtpv, rel=1e-9)


def test_removed_image_point_is_inactive_with_discrepancy(small_block):
    case = read_dgap_case(small_block["cfg"])
    m0, r0 = _solve(case)
    counts = {}
    for ip in case.image_points:
        counts[ip.point] = counts.get(ip.point, 0) + 1
    ip = next(ip for ip in case.image_points if counts[ip.point] >= 3)
    e = Elimination("image-point", ip.image, ip.point, "x", Action.REMOVE)
    new, _ = case.apply(e)
    m, r = _solve(new)
    sel = (m.observations.group == ip.image) & (m.observations.point == ip.point)
    assert sel.sum() == 2 and not m.observations.active[sel].any()
    assert r.n == r0.n - 2
    assert np.all(np.abs(r.v[sel]) < 5e-5) and np.all(r.v[sel] != 0)      # a discrepancy, not 0
    out = write_dgap_case(new, small_block["cfg"].parent.parent / "cleaned")
    again = read_dgap_case(out)
    assert (ip.image, ip.point) not in {(i.image, i.point) for i in again.image_points}
    assert len(again.image_points) == len(case.image_points) - 1


def test_control_point_weight_0_becomes_check_point(example, tmp_path):
    case, m0, r0 = example
    assert m0.elimination_action("control", "control", "31", "XYZ") == "weight-0"
    new, _ = case.apply(Elimination("control", "control", "31", "XYZ", Action.WEIGHT_0))
    m, r = _solve(new)
    assert m.point_type("31") == "ch"
    assert r.u == 30 and r.redundancy == 6
    ca = br.model_json(m, r)["check_point_analysis"]
    pts = br.points_json(m, r)
    d = ca["points"]["31"]
    assert d["X"] == pytest.approx(5210.879 - pts["31"]["X"])
    assert ca["summary"]["Z"]["n"] == 1 and ca["summary"]["Z"]["rms"] == pytest.approx(abs(d["Z"]))
    chk = m.observations.kind == "control"
    assert chk.sum() == 3 and not m.observations.active[chk].any()
    # same unit for the three coordinates, the discrepancies listed as v = adjusted - given
    assert len(set(m.observations.test_unit[chk])) == 1
    np.testing.assert_allclose(r.v[chk], [-d["X"], -d["Y"], -d["Z"]])
    # written as a check point (control support 'ch'), read back the same
    cfg = write_dgap_case(new, tmp_path / "w")
    again = read_dgap_case(cfg)
    m2, r2 = _solve(again)
    assert m2.point_type("31") == "ch" and r2.vtpv == pytest.approx(r.vtpv, rel=1e-9)


def test_test_units(example):
    case, m, r = example
    obs = m.observations
    img = obs.kind == "image-point"
    units = obs.test_unit[img]
    assert len(set(units)) == 18
    for u_ in set(units):
        sel = obs.test_unit == u_
        assert sorted(obs.component[sel]) == ["x", "y"] and len(set(obs.point[sel])) == 1


def test_cli_json(tmp_path):
    from snoop.cli import main
    out = tmp_path / "r.json"
    assert main(["adjust", str(EXAMPLE / "test.cfg"), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    fin = doc["final"]
    assert doc["model"] == "bundle" and fin["redundancy"] == 9
    assert [round(h["sigma0"], 8) for h in fin["iteration_history"]] == [2.291e-05, 5.65e-06, 5.64e-06]
    assert fin["stations"]["1"]["parameters"] == ["phi", "omega", "kappa"]


def test_correlations_on_request(example):
    case, m, r = example
    cor = br.correlations(m, r, limit=0.8)
    assert cor and all(abs(c["r"]) > 0.8 for c in cor)
    par = m.parameters
    lab = {par.label(j): j for j in range(len(par))}
    c = cor[0]
    i, j = lab[c["a"]], lab[c["b"]]
    q = r.qxx_pairs(np.array([i]), np.array([j]))[0]
    d = r.qxx_diagonal()
    assert c["r"] == pytest.approx(q / np.sqrt(d[i] * d[j]))
    assert "correlations" not in br.model_json(m, r)
    case2 = copy.copy(case)
    case2.correlations = True
    m2, r2 = _solve(case2)
    assert len(br.model_json(m2, r2)["correlations"]) == len(cor)


def test_single_ray_option_allows_resection_rays(example):
    case, m, r = example
    # remove point 11 from image 2: control point 11 keeps one ray; single ray option is on
    new, _ = case.apply(Elimination("image-point", "2", "11", "xy", Action.REMOVE))
    m1, r1 = _solve(new)
    assert "11" in m1.point_ids and r1.n == 34 and r1.redundancy == 7
    off = copy.copy(new)
    off.pr = copy.copy(new.pr)
    off.pr.single_ray = False
    m2, r2 = _solve(off)
    assert "11" not in m2.point_ids and r2.n == 32 and r2.redundancy == 5
