"""The Brown camera in snoop's bundle model (a ``brown`` AP set) and the exact
``collinear-equation`` AP-derivative mode: Jacobians against central differences on a
small synthetic block, the DGAP file format, and DBAT's published results for its three
demo projects through ``snoop.read_case`` (numbers read from DBAT's report files in
../shared/cases/real; skipped with a message where they are absent; roma is marked
slow: it runs with ``-m slow``)."""
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from snoop import registry
from snoop.adjustment import adjust
from snoop.data.bundle import APSet
from snoop.errors import InputError
from snoop.geometry.dgap_tables import AP_DERIVS, AP_TYPES
from snoop.io.dgap import read_dgap_case, write_dgap_case
from snoop.output.bundle_results import brown_cameras
from snoop.synthetic.aerial import make_aerial_block

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.closerange_reference import DATA, REPORTS, agrees, read_dbat_report  # noqa: E402

CASES = ROOT / "cases" / "real"
need_data = pytest.mark.skipif(not all(p.exists() for p in REPORTS.values()),
                               reason=f"DBAT's demo data and reports not found in {DATA} (../shared/cases/real)")
FREE, FIXED = 1e31, 1e-31
# a strong lens (metres): K1 r^3 ~ 0.3 mm at the format corner, P ~ 10 um
BROWN_VALUES = np.array([1e-4, -2e-4, 3e-4, 0.3, 2.0, 20.0, 1e-4, -2e-4, 1e-4, -2e-4])


# -- synthetic blocks ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def block(tmp_path_factory):
    b = make_aerial_block(2, 3, seed=5, directory=tmp_path_factory.mktemp("brown"))
    return read_dgap_case(b["cfg"])


def with_sets(case, sets, mode="image-coords"):
    return dataclasses.replace(case, ap_sets=list(sets), lsp=dataclasses.replace(case.lsp, ap_derivs=mode))


def brown_set(values=BROWN_VALUES, sigmas=None):
    sig = np.full(10, FREE) if sigmas is None else np.asarray(sigmas, float)
    return APSet("brown", "b1", "101", np.array(values, float), sig)


def australis_set():
    vals = np.array([2e-5, -1e-5, 3e-5, -0.2, 1.0, 0.0, 5e-5, -3e-5, 1e-4, 2e-4])
    return APSet("australis", "a1", "101", vals, np.full(10, FREE))


def jacobian_errors(model, x, columns):
    """max |J - central differences| / max |J| per column, with steps that change the
    computed image coordinates by about 0.1 um (K3's column is ~1e-7 m wide)."""
    _, jac = model.evaluate(x)
    jac = jac.toarray()
    out = {}
    for j in columns:
        h = 1e-7 / max(np.abs(jac[:, j]).max(), 1e-30)
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (model.evaluate(xp)[0] - model.evaluate(xm)[0]) / (2 * h)
        scale = max(np.abs(jac[:, j]).max(), np.abs(fd).max(), 1e-12)
        out[model.parameters.label(j)] = np.abs(fd - jac[:, j]).max() / scale
    return out


def perturbed(model, seed=0):
    """Initial values moved off the solution (the Jacobian must hold anywhere)."""
    rng = np.random.default_rng(seed)
    x = model.parameters.initial.copy()
    kind = model.param_kind
    x[kind == "point"] += rng.normal(0, 0.5, int(np.sum(kind == "point")))
    x[kind == "eo"] += rng.normal(0, 1e-3, int(np.sum(kind == "eo")))
    return x


def columns(model, n_other=40, seed=1):
    """Every AP column and a sample of the point and EO columns."""
    rng = np.random.default_rng(seed)
    ap = np.flatnonzero(model.param_kind == "ap")
    other = np.flatnonzero(model.param_kind != "ap")
    return list(ap) + list(rng.choice(other, size=min(n_other, len(other)), replace=False))


@pytest.mark.parametrize("mode", AP_DERIVS)
def test_brown_jacobian_against_central_differences(block, mode):
    """Every Brown parameter, and the points and EO through the Brown model's projection
    (c = camera file + dc), in every AP-derivative mode (the Brown set ignores it)."""
    model = registry.build_model(with_sets(block, [brown_set()], mode))
    errs = jacobian_errors(model, perturbed(model), columns(model))
    assert max(errs.values()) < 1e-6, {k: v for k, v in errs.items() if v >= 1e-6}


def test_collinear_equation_jacobian_is_exact(block):
    """DGAP's linear AP sets at the projected coordinates depend on the orientation and
    the points: their chain through d(xb, yb)/d(u, v, w) is in the Jacobian."""
    model = registry.build_model(with_sets(block, [australis_set()], "collinear-equation"))
    errs = jacobian_errors(model, perturbed(model), columns(model))
    assert max(errs.values()) < 1e-6, {k: v for k, v in errs.items() if v >= 1e-6}
    # the chain matters: the point columns differ from those of the image-coords mode
    x = perturbed(model)
    other = registry.build_model(with_sets(model.case, [australis_set()], "image-coords"))
    pts = np.flatnonzero(model.param_kind == "point")
    a, b = model.evaluate(x)[1][:, pts].toarray(), other.evaluate(x)[1][:, pts].toarray()
    assert np.abs(a - b).max() > 1e-3 * np.abs(b).max()


def test_brown_with_collinear_aps_on_the_same_camera(block):
    """A Brown set's dc moves the projection at which collinear-mode sets are evaluated."""
    model = registry.build_model(with_sets(block, [brown_set(), australis_set()], "collinear-equation"))
    errs = jacobian_errors(model, perturbed(model), columns(model))
    assert max(errs.values()) < 1e-6, {k: v for k, v in errs.items() if v >= 1e-6}


def test_brown_model_is_dbats_residual(block):
    """computed - observed = (-c u/w, -c v/w) - corrected(observed), written out for one
    image point with the Brown formulas of docs/closerange.md; the camera's c, xp, yp
    are the camera file's plus dc, dxp, dyp."""
    model = registry.build_model(with_sets(block, [brown_set()]))
    x = model.parameters.initial
    f, _ = model.evaluate(x)
    obs = model.observations
    cam = block.cameras["101"]
    ip = block.image_points[model.obs_rows[0]]
    st = model.full_eo(x)[ip.image]
    from snoop.geometry.rotations import rotation_matrix
    r = rotation_matrix(model.stations[ip.image].eo_type, st[3:])
    uvw = r.T @ (model.full_points(x)[model.point_index[ip.point]] - st[:3])
    dxp, dyp, dc, k1, k2, k3, p1, p2, asp, sk = BROWN_VALUES
    c, xp, yp = cam.c + dc, cam.xp + dxp, cam.yp + dyp
    a, b = (1 + asp) * (ip.x - xp), ip.y - yp
    r2 = a * a + b * b
    d = k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = a * (1 + d) + p1 * (r2 + 2 * a * a) + 2 * p2 * a * b
    yd = b * (1 + d) + 2 * p1 * a * b + p2 * (r2 + 2 * b * b)
    v = np.array([-c * uvw[0] / uvw[2] - (xd + sk * yd), -c * uvw[1] / uvw[2] - yd])
    np.testing.assert_allclose(f[:2] - obs.observed[:2], v, rtol=1e-12, atol=1e-15)


def test_zero_brown_set_is_the_pinhole_model(block):
    """Fixed zero lens terms and corrections: the same adjustment as without the set."""
    plain = adjust(registry.build_model(block), block.sigma0)
    zero = adjust(registry.build_model(with_sets(block, [brown_set(np.zeros(10), np.full(10, FIXED))])),
                  block.sigma0)
    assert zero.sigma0 == pytest.approx(plain.sigma0, rel=1e-10)
    np.testing.assert_allclose(zero.v, plain.v, atol=1e-12)


def test_brown_parameters_recovered_from_simulated_distortion(block):
    """Image points distorted with a known radial Brown distortion (the inverse of the
    correction) and adjusted with K1, K2 free give them back; fixed at zero they leave a
    sigma0 far above the noise. (In a flat vertical block the decentering terms are
    nearly those of a tilt, so they are left out here.)"""
    from snoop.geometry.brown import distort
    true = np.array([0.0, 0.0, 0.0, 0.5, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    model = registry.build_model(with_sets(block, [brown_set(true, np.full(10, FIXED))]))
    cam = model.brown_camera(0, true)
    ips = []
    for ip in block.image_points:
        x, y = distort(np.array([ip.x - cam.xp]), np.array([ip.y - cam.yp]), cam)   # measured x, y
        ips.append(dataclasses.replace(ip, x=float(x[0]), y=float(y[0])))
    sig = np.array([FIXED, FIXED, FIXED, FREE, FREE, FIXED, FIXED, FIXED, FIXED, FIXED])
    case = dataclasses.replace(with_sets(block, [brown_set(np.zeros(10), sig)]), image_points=ips)
    m, res = registry.adjust_case(case)
    got = m.full_aps(res.x)[0]
    sig = res.parameter_sigmas()[m.ap_index[0][[3, 4]]]
    assert np.all(np.abs(got[[3, 4]] - true[[3, 4]]) < 4 * sig), (got[[3, 4]], sig)
    assert np.all(sig < 0.2 * np.abs(true[[3, 4]]))                 # determined, not just consistent
    fixed = dataclasses.replace(case, ap_sets=[brown_set(np.zeros(10), np.full(10, FIXED))])
    assert registry.adjust_case(fixed)[1].sigma0 > 5 * res.sigma0


# -- the DGAP file format ---------------------------------------------------------------------------------------
def test_dgap_project_declares_a_brown_camera(tmp_path):
    """``brown <id> <camera>`` and ten 'value sigma' lines in the .ap file; written back
    by --clean-out; one brown set per camera."""
    b = make_aerial_block(2, 3, seed=5, directory=tmp_path / "p")
    cfg = Path(b["cfg"])
    lines = ["brown cam-brown 101"] + [f"{float(v)!r} {'1e+31' if k in (3, 6) else '1e-31'}"
                                        for k, v in enumerate(BROWN_VALUES)] + ["stop-dep"]
    (cfg.parent / "test.ap").write_text("\n".join(lines) + "\n")
    cfg.write_text(cfg.read_text().replace("stop-dep", "ap-set test.ap\nstop-dep", 1))
    case = read_dgap_case(cfg)
    (s,) = case.ap_sets
    assert (s.type, s.id, s.camera, s.names) == ("brown", "cam-brown", "101", AP_TYPES["brown"])
    np.testing.assert_array_equal(s.values, BROWN_VALUES)
    model = registry.build_model(case)
    assert [model.parameters.name[j] for j in np.flatnonzero(model.param_kind == "ap")] == ["K1", "P1"]
    out = write_dgap_case(case, tmp_path / "clean")
    again = read_dgap_case(out)
    np.testing.assert_array_equal(again.ap_sets[0].values, BROWN_VALUES)
    assert again.ap_sets[0].type == "brown"
    # a second brown set for the same camera: one line naming the .ap file and line
    (cfg.parent / "test.ap").write_text("\n".join(lines[:-1] + ["brown other-set 101"] + lines[1:]) + "\n")
    with pytest.raises(InputError) as e:
        read_dgap_case(cfg)
    assert e.value.path.endswith("test.ap") and e.value.line == 12 and "one per camera" in e.value.message


def test_bad_brown_set_lines(tmp_path):
    b = make_aerial_block(2, 3, seed=5, directory=tmp_path / "p")
    cfg = Path(b["cfg"])
    cfg.write_text(cfg.read_text().replace("stop-dep", "ap-set test.ap\nstop-dep", 1))
    for text, line, what in (("brown b 101\n0 1e31\n0 1e31\n0 1e31\nx 1e31\n", 5, "K1 (value)"),
                             ("brown b 101\n" + "0 1e31\n" * 9, 10, "skew (value)"),
                             ("brown b 999\n", 1, "camera 999")):
        (cfg.parent / "test.ap").write_text(text)
        with pytest.raises(InputError) as e:
            read_dgap_case(cfg)
        assert e.value.line == line and what in e.value.message, e.value


# -- DBAT's published results -------------------------------------------------------------------------------------
_cache = {}


def adjusted(name):
    if name not in _cache:
        case = registry.read_case(CASES / f"dbat-{name}")
        model, res = registry.adjust_case(case)
        _cache[name] = case, model, res
    return _cache[name]


def check_global(name):
    rep = read_dbat_report(REPORTS[name])
    case, model, res = adjusted(name)
    assert res.converged
    s0 = res.sigma0 / res.sigma0_prior                 # DBAT's sigma0 (a priori 1)
    assert agrees(s0, rep["sigma0"]), (s0, rep["sigma0"])
    # DBAT's "Last error" sqrt(v'Pv) with P = 1/sigma^2: one more digit
    assert agrees(np.sqrt(res.vtpv) / res.sigma0_prior, rep["last_error"])
    assert res.redundancy == int(rep["redundancy"]) and res.u == int(rep["params"])
    return rep, model, res


def check_camera(rep, model, res):
    (cam,) = brown_cameras(model, res)
    for k, (value, dev) in rep["camera"].items():
        assert agrees(cam["dbat"][k], value), (k, cam["dbat"][k], value)
        if dev is not None:
            assert agrees(cam["dbat_sigmas"][k], dev), (k, cam["dbat_sigmas"][k], dev)
        else:
            assert k not in cam["dbat_sigmas"]
    return cam


def check_eo(rep, model, res):
    """Every photo's EO (degrees, metres) within one unit of DBAT's 6th decimal (DBAT
    stops at a relative change of 1e-6) and the deviations to the printed digits."""
    from snoop.output.bundle_results import station_results
    st = station_results(model, res)
    for pid, vals in rep["photos"].items():
        v, s = st[pid]["values"], st[pid]["sigmas"]
        mine = dict(zip(("Xc", "Yc", "Zc", "Omega", "Phi", "Kappa"), [*v[:3], *np.degrees(v[3:6])]))
        sig = dict(zip(("Xc", "Yc", "Zc", "Omega", "Phi", "Kappa"), [*s[:3], *np.degrees(s[3:6])]))
        for k, (value, dev) in vals.items():
            x = mine[k]
            if k == "Kappa":
                x += 360.0 * round((float(value) - x) / 360.0)
            assert agrees(x, value, ulps=1.0), (pid, k, x, value)
            if dev is None:
                assert sig[k] == 0.0, (pid, k)
            else:
                assert agrees(sig[k], dev), (pid, k, sig[k], dev)


def point_rms_px(model, res):
    """DBAT's "Overall point RMS": sqrt(mean(vx^2 + vy^2)) over the image points, pixels."""
    from snoop.data.bundle import BundleKind
    act = res.active & (model.observations.kind == BundleKind.IMAGE_POINT)
    v = res.v[act] * model.display_scales[BundleKind.IMAGE_POINT][0]
    return float(np.sqrt(2 * np.mean(v ** 2)))


@need_data
def test_camcal_through_read_case():
    """sigma0 1.6148, last error 98.556, 3725, 423; cc 7.457, px 3.61546, py 2.61329,
    K1 4.58861e-3, K2 -4.51351e-5, K3 -2.05253e-6, P1 -6.12803e-5, P2 -4.41172e-5,
    as 3.89598e-4 with their deviations; the EO of 21 photos; point RMS 0.216 px."""
    rep, model, res = check_global("camcal")
    cam = check_camera(rep, model, res)
    assert cam["estimated"] == ["c", "xp", "yp", "K1", "K2", "K3", "P1", "P2", "aspect"]
    check_eo(rep, model, res)
    assert agrees(point_rms_px(model, res), rep["point_rms_px"])


@need_data
def test_sxb_through_read_case():
    """sigma0 1.1786, the EO, control posteriors, the check points 351 (0.167, 0.008,
    -0.459) and 410 (0.096, -0.296, 0.136) m as adjusted - given, control RMS 0.035."""
    from snoop.output.bundle_results import point_results
    rep, model, res = check_global("sxb")
    assert brown_cameras(model, res) == []                 # no lens terms, nothing estimated
    check_eo(rep, model, res)
    assert agrees(point_rms_px(model, res), rep["point_rms_px"])
    pts = point_results(model, res)
    for table in ("ctrl_posterior", "check_posterior"):
        for pid, xyz in rep[table].items():
            for v, t in zip(pts[pid]["xyz"], xyz):
                assert agrees(v, t), (pid, v, t)
    given = {p: model.point_given[p] for p in rep["check_diff"]}
    for pid, d in rep["check_diff"].items():
        for v, t in zip(pts[pid]["xyz"] - given[pid], d):
            assert agrees(v, t), (pid, v, t)
    ctrl = [pts[p]["xyz"] - model.point_given[p] for p in rep["ctrl_posterior"]]
    assert agrees(np.sqrt(np.mean([v @ v for v in ctrl])), rep["ctrl_rms"])


@need_data
def test_dgap_project_with_a_brown_camera_gives_dbats_camcal(tmp_path):
    """The same camcal as a DGAP project (written by snoop: camera-ccd, a brown set in
    the .ap file) read as a .cfg: DBAT's sigma0 and camera."""
    case, _, _ = adjusted("camcal")
    cfg = write_dgap_case(dataclasses.replace(case, origin=None), tmp_path / "dgap")
    assert "brown cam1-brown 1" in " ".join((tmp_path / "dgap").joinpath(cfg.stem + ".ap").read_text().split())
    again = registry.read_case(cfg)
    model, res = registry.adjust_case(again)
    rep = read_dbat_report(REPORTS["camcal"])
    assert agrees(res.sigma0 / res.sigma0_prior, rep["sigma0"])
    check_camera(rep, model, res)


@need_data
def test_collinear_equation_mode_reaches_the_least_squares_minimum():
    """The shared DGAP conversion of camcal (australis, DBAT's values negated) in the
    collinear-equation mode: with the lens terms' dependence on the orientation and the
    points in the Jacobian, Gauss-Newton ends at the least-squares minimum of that model,
    1.54882 (the Jacobian without it stopped at 1.55096, where J'Pv is not 0)."""
    import shutil
    import tempfile
    d = Path(tempfile.mkdtemp())
    shutil.copytree(DATA / "dbat-camcal" / "dgap", d / "p")
    lsp = d / "p" / "project.lsp"
    lsp.write_text(lsp.read_text().replace("image-coords", "collinear-equation"))
    case = registry.read_case(d / "p" / "project.cfg")
    assert case.lsp.ap_derivs == "collinear-equation"
    model, res = registry.adjust_case(case)
    assert res.converged and round(res.sigma0 / res.sigma0_prior, 5) == 1.54882
    # the gradient of v'Pv vanishes with the central-difference Jacobian of the
    # lens parameters at the solution: it is the minimum, not a point where J's
    # approximation balances
    _, jac = model.evaluate(res.x)
    g = jac.T @ (res.weights * res.v)
    ap = np.flatnonzero(model.param_kind == "ap")
    scale = np.sqrt(np.asarray(jac.multiply(jac).T @ res.weights).ravel()) * np.sqrt(res.vtpv)
    assert np.all(np.abs(g[ap]) <= 1e-6 * scale[ap])


@need_data
@pytest.mark.slow         # roma (26 321 points, 181 122 observations): python -m pytest -m slow
def test_roma_through_read_case():
    """sigma0 0.582769, last error 185.94, 101801, 79321; the camera to DBAT's printed
    digits and to ~1e-9 of DBAT's full-precision result file; the EO of 59 photos."""
    from snoop.io.dbat import XmlDoc
    rep, model, res = check_global("roma")
    cam = check_camera(rep, model, res)
    xml = XmlDoc(DATA / "dbat-roma" / "raw" / "EOS5DMarkII-result.xml").root.find("cameras/camera")
    px, py = (float(v) for v in xml.find("pp").text.split(","))
    k1, k2 = (float(v) for v in xml.find("K").text.split(",")[:2])
    for k, v in (("cc", float(xml.find("cc").text)), ("px", px), ("py", py), ("K1", k1), ("K2", k2)):
        assert abs(cam["dbat"][k] - v) <= 1e-4 * cam["dbat_sigmas"][k], (k, cam["dbat"][k], v)
    check_eo(rep, model, res)


# -- the fast engine's weight edits with a Brown camera ---------------------------------------------------
def test_fast_engine_agrees_with_the_exact_loop_with_a_brown_camera(tmp_path):
    """Eliminations as weight edits on one model with Brown unknowns (some observed,
    some free) give the exact loop's eliminations and numbers to 1e-9."""
    from test_fast_engine import assert_same, screen_both

    from snoop.synthetic.aerial import inject_image_blunders
    case = read_dgap_case(make_aerial_block(3, 6, seed=3, directory=tmp_path)["cfg"])
    sig = np.array([1e-5, 1e-5, 1e-5, FREE, FIXED, FIXED, 1e-4, 1e-4, 1e-5, FIXED])
    case = dataclasses.replace(case, ap_sets=[brown_set(np.zeros(10), sig)])
    bad, planted = inject_image_blunders(case, 3, seed=1)
    exact, fast = screen_both(bad)
    assert len(fast.kept_out) >= 2 and fast.final_model.brown_sets == [0]
    assert_same(exact, fast)


@need_data
@pytest.mark.parametrize("name, n", [("sxb", 6)])
def test_fast_engine_agrees_with_the_exact_loop_on_dbats_projects(name, n, monkeypatch):
    """The same on DBAT's sxb (camcal: the same, 6 s). sxb's object coordinates are ~1e6 m (UTM): the two
    clean solutions differ by the rounding of x (1e-11 m, eps |X|), which shows at
    1.4e-9 in the nabla of a poorly controlled image point (r 0.16): 1e-8 here."""
    import test_fast_engine
    monkeypatch.setattr(test_fast_engine, "TOL", 1e-8)
    case = registry.read_case(CASES / f"dbat-{name}")
    test_fast_engine.assert_same(*test_fast_engine.screen_both(case, max_eliminations=n, hypotheses=False))


def test_control_point_hypothesis_with_a_brown_camera(block):
    """The hypothesis "control point as a whole" (main's screening) is a bias C on the
    fixed coordinates, C = df/dX: with a Brown camera the projection's c is the camera
    file's plus dc (central differences of the computed values in X)."""
    model = registry.build_model(with_sets(block, [brown_set()]))
    x = perturbed(model)
    hyps = [h for h in model.hypotheses(x) if h.kind == "control-point"]
    assert hyps
    h = hyps[0]
    j = model.point_index[h.subject]
    for col, k in enumerate("XYZ".index(n) for n in h.names):
        base = model.pt_values[j, k]
        step = 1e-3
        model.pt_values[j, k] = base + step
        fp = model.evaluate(x)[0]
        model.pt_values[j, k] = base - step
        fm = model.evaluate(x)[0]
        model.pt_values[j, k] = base
        fd = (fp - fm) / (2 * step)
        c = h.matrix()[:, col].toarray().ravel()
        rows = np.asarray(h.rows)
        np.testing.assert_allclose(c[rows], fd[rows], rtol=1e-6, atol=1e-8 * np.abs(fd).max())
