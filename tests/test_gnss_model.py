"""GNSS/IMU-supported bundle blocks (seed 000 ch. 12): the correction polynomials of
eq. 12.1-12.6 against a direct construction and finite differences, t0, the observed
projection centres and attitudes as test units eliminated in place, the datum check,
and the outputs (listing, JSON, report figure)."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import snoop
import snoop.models.bundle as mb
from snoop.adjustment import adjust
from snoop.cli import main
from snoop.data.bundle import Correction
from snoop.errors import DatumDefect
from snoop.geometry.rotations import angles_from_matrix, rotation_matrix
from snoop.io.dgap import read_dgap_case, write_dgap_case
from snoop.models.bundle import BundleBlockModel
from snoop.output.bundle_results import correction_results, model_json
from snoop.output.dgap_listing import dgap_listing
from snoop.problem import Action, Elimination
from snoop.screening import ScreenSettings
from snoop.screening.fast import FastEngine
from snoop.synthetic.aerial import inject_gnss_blunders, make_gnss_block
from test_fast_engine import assert_same, screen_both

GON = np.pi / 200


@pytest.fixture(scope="module")
def gnss_dir(tmp_path_factory):
    """A 3 x 5 GNSS/IMU block with position and attitude drift per strip (and its
    corrections), and a GNSS-only one without drift and corrections."""
    d = tmp_path_factory.mktemp("gnss")
    imu = make_gnss_block(3, 5, seed=4, directory=d / "imu", imu=True, attitude_offset_gon=0.005,
                          attitude_rate_gon_s=2e-5)
    plain = make_gnss_block(3, 5, seed=5, directory=d / "plain", corrections=False, offset_m=0.0, rate_m_s=0.0)
    return imu, plain


def _with_corrections(case, pos_deg=2, att_deg=1, fixed=False):
    """The case with a position correction of degree ``pos_deg`` and an attitude one of
    ``att_deg`` per strip; ``fixed``: all coefficients fixed at nonzero values."""
    rng = np.random.default_rng(3)
    strips = {}
    for iid in case.images:
        strips.setdefault(iid[0], []).append(iid)
    pcor, acor = [], []
    for k, (sid, imgs) in enumerate(strips.items()):
        for kind, deg, pool, scale in (("position", pos_deg, pcor, (0.3, 3e-3, 2e-5)),
                                       ("attitude", att_deg, acor, (2e-4, 2e-6))):
            n = deg + 1
            vals = rng.normal(0, 1, (3, n)) * np.array(scale[:n])
            sig = np.full((3, n), 1e-31 if fixed else 1e31)
            comps = ("X", "Y", "Z") if kind == "position" else ("phi", "omega", "kappa")
            pool.append(Correction(kind, f"s{sid}", imgs, vals, sig, comps))
    return dataclasses.replace(case, position_corrections=pcor, attitude_corrections=acor)


# -- eq. 12.1-12.6 -------------------------------------------------------------------------------
def test_corrections_act_as_eq_12_1_with_t0_the_smallest_gps_time(gnss_dir):
    """Fixed corrections = the stations moved by dXo(t) and turned by da(t), dt = t - t0,
    t0 = min t_i (eq. 12.3-12.6): the computed image coordinates agree to rounding."""
    imu, _ = gnss_dir
    case = _with_corrections(read_dgap_case(imu["cfg"]), fixed=True)
    m = BundleBlockModel(case)
    times = {s: st.time for s, st in case.stations.items()}
    assert m.t0 == min(times.values()) == imu["truth"]["t0"]
    stations = {}
    for c in case.position_corrections + case.attitude_corrections:
        for iid in c.images:
            s = case.images[iid].station
            st = stations.get(s) or dataclasses.replace(case.stations[s], X0=case.stations[s].X0.copy(),
                                                        angles=case.stations[s].angles.copy())
            dt = times[s] - m.t0
            d = np.polyval(c.values.T[::-1], dt)          # per component: a0 + a1 dt + a2 dt^2
            if c.kind == "position":
                st.X0 = st.X0 + d
            else:
                st.angles = st.angles + d
            stations[s] = st
    moved = dataclasses.replace(case, stations=stations, position_corrections=[], attitude_corrections=[])
    ref = BundleBlockModel(moved)
    n = m.n_image_rows
    f, _ = m.evaluate(m.parameters.initial)
    g, _ = ref.evaluate(ref.parameters.initial)
    assert np.abs(f[:n] - g[:n]).max() < 1e-12
    assert np.abs(f[:n] - m.observations.observed[:n]).max() > 1e-5      # the corrections do act


def test_jacobian_against_finite_differences(gnss_dir):
    """Free quadratic position and linear attitude corrections, one strip in another
    parameterisation, an observed and a fixed coefficient, observed GNSS and IMU."""
    imu, _ = gnss_dir
    case = _with_corrections(read_dgap_case(imu["cfg"]))
    for s, st in case.stations.items():
        if s.startswith("2"):
            r = rotation_matrix(st.eo_type, st.angles)
            case.stations[s] = dataclasses.replace(st, eo_type="ext-ori-opk-fix",
                                                   angles=angles_from_matrix("ext-ori-opk-fix", r))
    c = case.position_corrections[0]
    c.sigmas[0, 0], c.sigmas[1, 2], c.values[1, 2] = 0.1, 1e-31, 1e-5
    case.points[imu["control"][0]].sxyz = np.array([0.02, 0.02, 0.05])
    m = BundleBlockModel(case)
    kinds = set(m.observations.kind)
    assert {"image-point", "control", "projection-centre", "attitude", "position-correction"} <= kinds
    assert sum(1 for k in m.param_kind if k == "pos-cor") == 3 * 3 * 3 - 1
    rng = np.random.default_rng(1)
    x = m.parameters.initial + rng.normal(0, 1e-4, len(m.parameters))
    f0, jac = m.evaluate(x)
    jac = jac.toarray()
    cols = [j for j in range(len(x)) if m.param_kind[j] in ("pos-cor", "att-cor", "eo")]
    for j in cols:
        col = np.abs(jac[:, j]).max()
        h = 1e-6 / max(col, 1e-12)
        e = np.zeros(len(x))
        e[j] = h
        fd = (m.evaluate(x + e)[0] - m.evaluate(x - e)[0]) / (2 * h)
        assert np.abs(fd - jac[:, j]).max() <= 1e-5 * max(col, 1e-12), m.parameters.label(j)


def test_units_kinds_and_redundancy(gnss_dir):
    imu, _ = gnss_dir
    case = read_dgap_case(imu["cfg"])
    m, r = BundleBlockModel(case), None
    r = adjust(m, case.sigma0)
    obs = m.observations
    pc = np.flatnonzero(obs.kind == "projection-centre")
    at = np.flatnonzero(obs.kind == "attitude")
    assert len(pc) == len(at) == 3 * len(case.stations)
    for rows, comps in ((pc, ["Xo", "Yo", "Zo"]), (at, ["phi", "omega", "kappa"])):
        for u in np.unique(obs.test_unit[rows]):
            sel = rows[obs.test_unit[rows] == u]
            assert list(obs.component[sel]) == comps and len(set(obs.group[sel])) == 1
            assert obs.group[sel[0]] in case.images and obs.point[sel[0]] == case.images[obs.group[sel[0]]].station
    assert obs.label(pc[0]) == f"projection centre {obs.group[pc[0]]}"
    assert r.redundancy_numbers[r.active].sum() == pytest.approx(r.redundancy, abs=1e-6)
    assert r.sigma0 == pytest.approx(5e-6, rel=0.15)


# -- eliminations: weight 0, in place ------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["projection-centre", "attitude", "eo", "position-correction"])
def test_edits_in_place_equal_a_rebuilt_model(gnss_dir, kind):
    imu, _ = gnss_dir
    case = read_dgap_case(imu["cfg"])
    st = case.stations["2003"]
    if kind == "eo":                 # Zo alone observed: a partly observed centre stays kind eo
        case.stations["2003"] = dataclasses.replace(st, sX0=np.array([1e31, 1e31, 0.05]))
        e = Elimination("eo", "2003", "2003", "Zo", Action.WEIGHT_0)
    elif kind == "position-correction":
        case.position_corrections[1].sigmas[2, 0] = 0.2
        e = Elimination(kind, "strip2", "strip2", "Z.a0", Action.WEIGHT_0)
    else:
        e = Elimination(kind, "2003", "2003", "XoYoZo" if kind == "projection-centre" else "phiomegakappa",
                        Action.WEIGHT_0)
    m = BundleBlockModel(case)
    assert m.elimination_action(kind, e.group, e.point, e.component) == Action.WEIGHT_0
    u = len(m.parameters)
    new, _ = case.apply(e)
    rows = m.apply_edit(new, e)
    assert rows is not None and len(rows) == (1 if kind in ("eo", "position-correction") else 3)
    assert not m.observations.active[rows].any()
    rebuilt = BundleBlockModel(new)
    assert len(rebuilt.parameters) == u                        # the parameters stay unknowns
    np.testing.assert_array_equal(rebuilt.observations.active, m.observations.active)
    back = new.revert(e)
    assert back.check_parameters == case.check_parameters
    assert m.apply_edit(back, e, undo=True) is not None
    np.testing.assert_array_equal(m.observations.active, BundleBlockModel(case).observations.active)
    assert m.observations.active[rows].all()


def test_gnss_blunder_is_eliminated_as_weight_0_in_place(gnss_dir):
    imu, _ = gnss_dir
    case = read_dgap_case(imu["cfg"])
    bad, (img,) = inject_gnss_blunders(case, 1, seed=2, lo=1.0, hi=1.0)
    s = case.images[img].station
    shift = bad.stations[s].X0 - case.stations[s].X0
    engines, rebuilds = [], []
    original, rebuild = FastEngine.__init__, FastEngine._rebuild

    def spy(self, *a, **k):
        original(self, *a, **k)
        engines.append(self)

    FastEngine.__init__ = spy
    FastEngine._rebuild = lambda self, c: (rebuilds.append(c), rebuild(self, c))[1]
    try:
        sr = snoop.screen(bad)
    finally:
        FastEngine.__init__, FastEngine._rebuild = original, rebuild
    assert [(e.kind, e.group, e.point, e.action) for e in sr.kept_out] == [("projection-centre", img, s, "weight-0")]
    assert not rebuilds and engines[0].refactorisations == 2
    m, res = sr.final_model, sr.final_result
    rows = np.flatnonzero((m.observations.kind == "projection-centre") & (m.observations.group == img))
    assert len(rows) == 3 and not res.active[rows].any()
    assert res.u == len(m.parameters) == len(BundleBlockModel(case).parameters)
    # the discrepancy (adjusted - observed) shows the whole shift, not a share of it
    assert np.linalg.norm(res.v[rows] + shift) < 0.3
    rt = sr.retests[0]
    assert rt.significant and not rt.reinstated


def test_fast_and_exact_engines_agree_on_gnss_blocks(gnss_dir):
    imu, plain = gnss_dir
    from snoop.synthetic.aerial import inject_image_blunders
    for blk, seed in ((imu, 1), (plain, 3)):
        case = read_dgap_case(blk["cfg"])
        case, _ = inject_gnss_blunders(case, 1, seed, lo=2.0, hi=2.5)
        case, _ = inject_image_blunders(case, 1, seed)
        exact, fast = screen_both(case, min_redundancy=0.05)
        assert any(e.kind == "projection-centre" for e in fast.kept_out)
        assert_same(exact, fast)


def test_gnss_without_corrections_no_longer_crashes(gnss_dir, tmp_path, capsys):
    """On main this exited 4 ('XoYoZo' is not in list): observed projection centres and
    no pos-cor, the loop eliminating a projection centre. The cleaned project writes the
    eliminated centre as a free unknown (sigma smax_u) with its observed value kept:
    the same adjustment."""
    _, plain = gnss_dir
    case, (img,) = inject_gnss_blunders(read_dgap_case(plain["cfg"]), 1, seed=0, lo=2.5, hi=2.5)
    cfg = write_dgap_case(case, tmp_path / "bad")
    code = main(["screen", str(cfg), "--clean-out", str(tmp_path / "clean"), "--json", str(tmp_path / "r.json"),
                 "--quiet", "--min-redundancy", "0.05"])
    assert code == 1, capsys.readouterr().err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert [(e["kind"], e["group"]) for e in doc["eliminations"]] == [("projection-centre", img)]
    again = read_dgap_case(tmp_path / "clean" / cfg.name)
    s = case.images[img].station
    assert again.stations[s].sX0.tolist() == [1e31] * 3
    np.testing.assert_array_equal(again.stations[s].X0, case.stations[s].X0)
    m = BundleBlockModel(again)
    r = adjust(m, again.sigma0)
    assert r.redundancy == doc["final"]["redundancy"] and r.u == doc["final"]["unknowns"]
    assert r.vtpv == pytest.approx(doc["final"]["vtpv"], rel=1e-8)
    assert main(["screen", str(tmp_path / "clean" / cfg.name), "--quiet", "--min-redundancy", "0.05"]) == 0


# -- the datum ---------------------------------------------------------------------------------------
def _no_control(blk, **changes):
    return dataclasses.replace(read_dgap_case(blk["cfg"]), points={}, **changes)


def test_gnss_centres_alone_determine_the_block(gnss_dir):
    imu, plain = gnss_dir
    case = _no_control(plain)
    m = BundleBlockModel(case)
    r = adjust(m, case.sigma0)
    sig = r.parameter_sigmas()
    truth = plain["truth"]["points"]
    for j, p in enumerate(m.point_ids):
        idx = m.pt_index[j]
        err = r.x[idx] - truth[p]
        assert np.all(np.abs(err) < 4.5 * sig[idx] + 1e-3), p


def test_a0_in_every_strip_without_control_is_a_named_datum_defect(gnss_dir, tmp_path, capsys):
    imu, plain = gnss_dir
    case = _no_control(imu)
    with pytest.raises(DatumDefect) as exc:
        BundleBlockModel(_with_corrections(case, pos_deg=0, att_deg=0))
    msg = str(exc.value)
    assert "shift in X, shift in Y, shift in Z not determined (datum defect of rank 3)" in msg
    assert "position correction s1" in msg and "give control points" in msg and "rotation" not in msg.split(":")[0]
    # the solver finds the same rank when the model does not check first
    check = mb.BundleBlockModel._check_correction_datum
    mb.BundleBlockModel._check_correction_datum = lambda self: None
    try:
        with pytest.raises(DatumDefect, match="datum defect of rank 3"):
            m = BundleBlockModel(_with_corrections(case, pos_deg=0, att_deg=0))
            adjust(m, case.sigma0)
    finally:
        mb.BundleBlockModel._check_correction_datum = check
    # a0 fixed in one strip: determined again
    fixed = _with_corrections(case, pos_deg=0, att_deg=0)
    fixed.position_corrections[0].sigmas[:] = 1e-31
    fixed.position_corrections[0].values[:] = 0.0
    r = adjust(BundleBlockModel(fixed), case.sigma0)
    assert np.isfinite(r.sigma0) and r.sigma0 == pytest.approx(5e-6, rel=0.5)
    # through the command line: exit 3, one line naming the defect
    cfg = write_dgap_case(dataclasses.replace(case, position_corrections=[
        dataclasses.replace(c, values=np.zeros((3, 1)), sigmas=np.full((3, 1), 1e31))
        for c in read_dgap_case(imu["cfg"]).position_corrections], attitude_corrections=[]), tmp_path / "nc")
    assert main(["adjust", str(cfg)]) == 3
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "shift in X" in err and "Traceback" not in err


def test_linear_drift_with_imu_leaves_shift_and_nearly_the_scale(gnss_dir):
    imu, _ = gnss_dir
    with pytest.raises(DatumDefect) as exc:
        BundleBlockModel(dataclasses.replace(_with_corrections(_no_control(imu), pos_deg=1), attitude_corrections=[]))
    msg = str(exc.value)
    assert "shift in X, shift in Y, shift in Z not determined (datum defect of rank 3), nearly so its scale" in msg


def test_corrections_without_observed_centres_or_times(gnss_dir):
    imu, _ = gnss_dir
    case = _with_corrections(read_dgap_case(imu["cfg"]), pos_deg=1, att_deg=0)
    free = {s: dataclasses.replace(st, sX0=np.full(3, 1e31)) for s, st in case.stations.items()}
    with pytest.raises(DatumDefect, match=r"position correction s1: X not determined: Xo of all its images is a "
                                          r"free unknown"):
        BundleBlockModel(dataclasses.replace(case, stations=free))
    case.position_corrections[0].images = case.position_corrections[0].images[:2]
    case.position_corrections[0].values = np.zeros((3, 3))
    case.position_corrections[0].sigmas = np.full((3, 3), 1e31)
    with pytest.raises(DatumDefect, match="degree 2 needs 3 distinct exposure times, its images have 2"):
        BundleBlockModel(case)


# -- outputs --------------------------------------------------------------------------------------------
def test_json_listing_and_report_of_the_corrections(gnss_dir, tmp_path):
    imu, _ = gnss_dir
    out = tmp_path / "r.json"
    assert main(["adjust", str(imu["cfg"]), "--json", str(out)]) == 0
    fin = json.loads(out.read_text())["final"]
    case = read_dgap_case(imu["cfg"])
    m = BundleBlockModel(case)
    r = adjust(m, case.sigma0)
    res = {c["id"]: c for c in correction_results(m, r) if c["kind"] == "position"}
    assert set(fin["position_corrections"]) == set(res) == {"strip1", "strip2", "strip3"}
    assert set(fin["attitude_corrections"]) == {"strip1", "strip2", "strip3"}
    for cid, rec in fin["position_corrections"].items():
        assert rec["t0"] == imu["truth"]["t0"] == fin["time_interval"]["t0"]
        # file order X a0 a1, Y a0 a1, Z a0 a1; the drift in metres and m/s
        np.testing.assert_allclose(rec["coefficients"], res[cid]["values"].ravel(), rtol=1e-6, atol=1e-9)
        assert rec["names"] == ["X.a0", "X.a1", "Y.a0", "Y.a1", "Z.a0", "Z.a1"]
        assert all(s > 0 for s in rec["sigmas"])
        assert rec["t"] == pytest.approx([v / s for v, s in zip(rec["coefficients"], rec["sigmas"])], rel=1e-9)
        assert rec["significance"] == ["significant" if abs(t) > 1.96 else "not significant" for t in rec["t"]]
    st = fin["stations"]["1001"]
    assert st["time"] == case.stations["1001"].time
    text = dgap_listing(m, r)
    for section in ("Position corrections", "Attitude corrections", "Reference time t0 (= t_min) = 378000.0000 s",
                    "Observed projection centre residuals", "Observed attitude residuals",
                    "Position corrections         :    18      0     0", "t-test: |t| > 1.96 significant"):
        assert section in text, section
    a = fin["position_corrections"]["strip2"]
    assert f"X.a0        unk    {a['coefficients'][0]:14.6e}{a['sigmas'][0]:12.4e}" in text
    assert "correlations" not in model_json(m, r)
    # correlations (seed 000 ch. 14): within a correction, with its stations' EOs, position with attitude
    from snoop.output.bundle_results import correlations
    every = {(c["a"], c["b"]): c["r"] for c in correlations(m, r, limit=0.0)}
    assert ("pos-cor strip1 X.a0", "pos-cor strip1 X.a1") in every
    assert ("station 1001 Xo", "pos-cor strip1 X.a0") in every
    assert ("station 2001 Xo", "pos-cor strip1 X.a0") not in every          # strip 2 is not strip1's
    assert every[("pos-cor strip1 X.a0", "att-cor strip1 phi.a0")] > case.lsp.ccoef_lim   # a shift against a tilt
    lab = {m.parameters.label(j): j for j in range(len(m.parameters))}
    i, j = lab["station 1001 Xo"], lab["pos-cor strip1 X.a0"]
    d = r.qxx_diagonal()
    assert every[("station 1001 Xo", "pos-cor strip1 X.a0")] == pytest.approx(
        r.qxx_pairs(np.array([i]), np.array([j]))[0] / np.sqrt(d[i] * d[j]))
    listed = model_json(BundleBlockModel(dataclasses.replace(case, correlations=True)), r)["correlations"]
    assert {(c["a"], c["b"]) for c in listed} == {k for k, v in every.items() if abs(v) > case.lsp.ccoef_lim}


def test_report_plots_the_drift_per_strip_against_time(gnss_dir, tmp_path, monkeypatch):
    imu, _ = gnss_dir
    from snoop.output import figures
    from snoop.output.html import write_report
    from snoop.registry import presenter_for
    case = read_dgap_case(imu["cfg"])
    m = BundleBlockModel(case)
    r = adjust(m, case.sigma0)
    figs = presenter_for("bundle").figures(m, r)
    assert [name for name, _, _ in figs] == ["drift-position.png", "drift-attitude.png"]
    for name, fig, caption in figs:
        ax = fig.axes[0]
        assert len(ax.lines) >= 3 * 2 and "drift" in caption     # a curve per strip, a dot per exposure
        xs = np.concatenate([line.get_xdata() for line in ax.lines])
        assert xs.min() == pytest.approx(0.0) and xs.max() == pytest.approx(max(m.dt))   # time since t0
    assert len(figures.png_bytes(figs[0][1])) > 5000
    # wired into the report (rendering stubbed: test_report renders)
    monkeypatch.setattr(figures, "png_bytes", lambda fig, dpi=100: b"png")
    sr = snoop.screen(case, ScreenSettings(keep_runs=True))
    page = write_report(sr, tmp_path / "rep", presenter_for("bundle"))
    assert (page.parent / "drift-position.png").exists() and (page.parent / "drift-attitude.png").exists()
    assert "GNSS drift per correction" in page.read_text() and "IMU drift per correction" in page.read_text()
