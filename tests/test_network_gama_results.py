"""The ten networks of GNU Gama's test suite against gama-local's own printed results.

Every expected number is read from gama-local's output (``*.xml``) or computed
independently here (a dense least-squares reference). Gama conventions used:
r = 1 - (1 - f/100)^2; std-residual = |v| / (m0_used sqrt(qvv)), so
|w| = std-residual * m0_used / m0_apriori with Baarda's w = v / (sigma sqrt(r));
err-obs = v / r (v = adj - obs) in mm / cc.
"""
from __future__ import annotations

import numpy as np
import pytest

from network_reference import CASES, dense_adjustment, gama_linearisation_point, load
from snoop.adjustment import AdjustOptions, adjust
from snoop.data.network import GON
from snoop.statistics import observation_statistics

UNCORRELATED = [c for c in CASES if c != "ghilani-gnss"]
GAMA_TAG = {"direction": "direction", "distance": "distance", "angle": "angle",
            "slope-distance": "s-distance", "zenith-angle": "z-angle", "height-diff": "height-diff",
            "azimuth": "azimuth", "dx": "vector", "dy": "vector", "dz": "vector",
            "coordinate-x": "coordinate", "coordinate-y": "coordinate", "coordinate-z": "coordinate"}
SUMMARY = {"distances": "distance", "directions": "direction", "angles": "angle", "h-diffs": "height-diff",
           "z-angles": "z-angle", "s-dists": "s-distance", "azimuths": "azimuth", "xyz-coords": "coordinate"}

_cache = {}


def solved(name):
    if name not in _cache:
        net, model, gama = load(name)
        res = adjust(model, model.sigma0_apriori)
        _cache[name] = (net, model, gama, res)
    return _cache[name]


def real_rows(model):
    return np.setdiff1d(np.arange(len(model.observations)), model.constraint_rows)


@pytest.mark.parametrize("name", list(CASES))
def test_counts_as_gama_prints_them(name):
    net, model, gama = load(name)
    obs = model.observations
    real = real_rows(model)
    # Gama: equations = observations, unknowns = coordinates + orientations,
    # degrees of freedom = n - u + defect
    assert len(real) == gama.equations
    assert len(model.parameters) == gama.unknowns
    assert model.defect == gama.defect
    assert len(real) - len(model.parameters) + model.defect == gama.degrees_of_freedom
    kinds = obs.kind[real]
    for tag, kind in SUMMARY.items():
        if tag in gama.counts:
            assert np.sum(kinds == kind) == gama.counts[tag], tag
    if "vectors" in gama.counts:
        assert np.sum(kinds == "vector") == 3 * gama.counts["vectors"]
    assert np.sum(kinds == "constraint") == 0


@pytest.mark.parametrize("name", list(CASES))
def test_observations_in_gamas_order_and_units(name):
    net, model, gama = load(name)
    obs = model.observations
    real = real_rows(model)
    assert len(real) == len(gama.observations)
    for i, g in zip(real, gama.observations):
        assert obs.kind[i] == GAMA_TAG[g.tag]
        if g.tag == "angle":
            assert (model.obs_from[i], model.obs_left[i], model.obs_right[i]) == (g.from_id, g.left_id, g.right_id)
        else:
            assert (model.obs_from[i], model.obs_to[i]) == (g.from_id, g.to_id)
        # Gama prints the observation it adjusts: angles in gon (reduced to the marks
        # for slope distances and zenith angles with instrument heights)
        if obs.kind[i] in ("direction", "angle", "z-angle", "azimuth"):
            val = obs.observed[i] / GON
            assert abs((val - g.obs + 200) % 400 - 200) < 1e-9, (i, val, g.obs)
        else:
            assert abs(obs.observed[i] - g.obs) < 1e-9, (i, obs.observed[i], g.obs)


@pytest.mark.parametrize("name", UNCORRELATED)
def test_sigma0_and_coordinates_at_gamas_linearisation_point(name):
    """gama-local stops re-linearising when its linearisation test passes: its printed
    numbers are the linearised step from its last approximate coordinates (printed).
    The dense reference from there reproduces every printed digit."""
    net, model, gama = load(name)
    d = dense_adjustment(model, gama_linearisation_point(model, gama))
    # Gama's sigma0 scales with the sigma-apr it used (printed as <apriori>)
    s0 = d.sigma0 * gama.sigma_apriori / model.sigma0_apriori
    assert s0 == pytest.approx(gama.sigma_aposteriori, rel=1e-7)
    assert d.vtpv * (gama.sigma_apriori / model.sigma0_apriori) ** 2 == pytest.approx(gama.sum_of_squares, rel=1e-7)
    xyz = model.coordinates(d.x)
    for pid, comps in gama.adjusted.items():
        for c, val in comps.items():
            assert xyz[model.point_index[pid], "xyz".index(c)] == pytest.approx(val, abs=1e-8), (pid, c)


@pytest.mark.parametrize("name", UNCORRELATED)
def test_snoop_adjustment_against_gama(name):
    """snoop's own adjuster (Gauss-Newton to convergence): n, f, sigma0, coordinates."""
    net, model, gama, res = solved(name)
    assert res.converged
    assert res.redundancy == gama.degrees_of_freedom            # constraint rows count as n there
    s0 = res.sigma0 * gama.sigma_apriori / model.sigma0_apriori
    # fully iterated vs Gama's last linearised step (carosio: residuals of 0.02 mm,
    # Gama's linearisation error shows in the 4th digit)
    assert s0 == pytest.approx(gama.sigma_aposteriori, rel=1e-3)
    xyz = model.coordinates(res.x)
    for pid, comps in gama.adjusted.items():
        for c, val in comps.items():
            assert xyz[model.point_index[pid], "xyz".index(c)] == pytest.approx(val, abs=1e-6), (pid, c)
    # the same adjustment densely, iterated to convergence, agrees with the sparse one
    d = dense_adjustment(model, iterations=8)
    assert res.sigma0 == pytest.approx(d.sigma0, rel=1e-9)
    np.testing.assert_allclose(res.x, d.x, rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", UNCORRELATED)
def test_redundancy_numbers_and_w(name):
    net, model, gama, res = solved(name)
    real = real_rows(model)
    st = observation_statistics(res)
    units = model.gama_units()
    scale = gama.m0_used / gama.sigma_apriori
    r = res.redundancy_numbers[real]
    assert r.sum() == pytest.approx(gama.degrees_of_freedom, abs=1e-8)
    for k, (i, g) in enumerate(zip(real, gama.observations)):
        assert r[k] == pytest.approx(g.redundancy, abs=2e-4), (i, g.tag, g.from_id, g.to_id)
        if g.std_residual is None:          # Gama prints none for an uncontrolled observation
            assert r[k] < 1e-6 and g.f < 0.1
        else:
            assert abs(st.w[i]) == pytest.approx(g.std_residual * scale, abs=2e-3), (i, g.tag)
        if g.err_obs is not None and r[k] > 1e-3:
            # err-obs = v / r in mm / cc, printed to 3 decimals
            assert res.v[i] * units[i] / r[k] == pytest.approx(g.err_obs, abs=2e-3 + 1e-3 * abs(g.err_obs))
        if g.stdev is not None:
            # standard deviation of the adjusted observation, m0_used sqrt(a Qxx a')
            sd = gama.m0_used * model.sigma0_apriori / gama.sigma_apriori * np.sqrt(res.hat[i]) * units[i]
            assert sd == pytest.approx(g.stdev, abs=1e-4 + 2e-4 * g.stdev), (i, g.tag)


@pytest.mark.parametrize("name", [c for c in UNCORRELATED if c not in ("ghilani-12-6-levelling",)])
def test_orientations_as_gama_prints_them(name):
    net, model, gama, res = solved(name)
    for cl, j in model.orientation_parameter.items():
        label = net.clusters[cl].label
        approx, adj = gama.orientations[label][0]
        got = model.gama_orientation(res.x[j])
        assert abs((got - adj + 200) % 400 - 200) < 5e-6, (label, got, adj)


def test_free_levelling_same_residuals_as_fixed():
    """Niemeier: minimum norm over points 1, 3, 5 or one fixed height: same v and r,
    different heights (README); the free datum keeps the mean correction of the
    constrained heights zero."""
    _, m_free, g_free, r_free = solved("niemeier-free")
    _, m_fix, g_fix, r_fix = solved("niemeier-fix1")
    real_free, real_fix = real_rows(m_free), real_rows(m_fix)
    np.testing.assert_allclose(r_free.v[real_free], r_fix.v[real_fix], atol=1e-10)
    np.testing.assert_allclose(r_free.redundancy_numbers[real_free], r_fix.redundancy_numbers[real_fix], atol=1e-10)
    assert m_free.defect == 1 and m_free.defect_names == ["translation z"]
    sel = [m_free.point_parameters[p][0] for p in ("1", "3", "5")]
    dz = r_free.x[sel] - m_free.parameters.initial[sel]
    assert abs(dz.sum()) < 1e-10
    assert np.abs(dz).max() > 1e-4        # the heights did move: the datum is not trivial


def test_free_network_datum_defect_is_three():
    _, model, gama, res = solved("wolf-free")
    assert model.defect == gama.defect == 3
    assert model.defect_names == ["translation x", "translation y", "rotation"]
    # the constraint rows hold exactly and take no residual
    assert np.abs(res.v[model.constraint_rows]).max() < 1e-9
    assert np.all(gama.constrained == set(gama.adjusted))


def test_approximate_coordinates_of_gama_local():
    """gama-local.gkf gives coordinates of the two fixed points only: the rest is placed
    by polar points from oriented stations, like gama-local's own approximations."""
    net, model, gama = load("gama-local")
    assert all(net.points[p].x is None for p in gama.approximate)
    for pid, comps in gama.approximate.items():
        a = model.approximate[pid]
        assert abs(a[0] - comps["x"]) < 0.05 and abs(a[1] - comps["y"]) < 0.05, pid


def test_correlated_gnss_vectors_dense_reference():
    """Ghilani's GNSS network: 13 vectors with full 3 x 3 covariances. snoop's core has
    a diagonal P today; the dense reference with P = s0^2 C^-1 from
    ``model.covariance_blocks`` reproduces Gama's coordinates and sigma0 (to 3 digits:
    Gama's printed sum of squares does not equal vtPv of its printed residuals)."""
    net, model, gama = load("ghilani-gnss")
    assert len(model.covariance_blocks) == 13
    for rows, cov in model.covariance_blocks:
        assert len(rows) == 3 and cov.shape == (3, 3)
        np.testing.assert_allclose(model.observations.sigma[rows], np.sqrt(np.diag(cov)))
        assert len(set(model.observations.test_unit[rows])) == 1
    assert model.linear
    d = dense_adjustment(model)
    assert d.f == gama.degrees_of_freedom
    assert float(f"{d.sigma0:.3g}") == float(f"{gama.sigma_aposteriori:.3g}")
    xyz = model.coordinates(d.x)
    for pid, comps in gama.adjusted.items():
        for c, val in comps.items():
            assert xyz[model.point_index[pid], "xyz".index(c)] == pytest.approx(val, abs=1e-4), (pid, c)
    # Gama's own residuals: their vtPv is the 13.5145 of the README
    v_gama = np.array([g.adj - g.obs for g in gama.observations])
    assert float(v_gama @ d.p @ v_gama) == pytest.approx(13.5145, abs=5e-4)
    np.testing.assert_allclose(d.v, v_gama, atol=5e-5)
    # textbook redundancy numbers r = diag(Qvv P) sum to f; Gama's f whitens each cluster
    # by Cholesky (C = L L', observations L^-1 l): r_white = 1 - diag of the whitened hat
    assert d.r.sum() == pytest.approx(d.f, abs=1e-9)
    _, jac = model.evaluate(d.x)
    a = jac.toarray()
    chol = np.zeros((len(a), len(a)))
    for rows, cov in model.covariance_blocks:
        chol[np.ix_(rows, rows)] = np.linalg.cholesky(cov)
    aw = np.linalg.solve(chol, a)
    r_white = 1 - np.einsum("ij,jk,ik->i", aw, np.linalg.inv(aw.T @ aw), aw)
    r_gama = np.array([g.redundancy for g in gama.observations])
    np.testing.assert_allclose(r_white, r_gama, atol=2e-4)
    np.testing.assert_allclose(d.r, r_gama, atol=2e-4)     # here the correlations are ~1 %
    # std-residual: |v| / (m0 sqrt(qvv)); Gama's v differ from the reference by <= 0.04 mm
    sr = np.abs(d.v) / (gama.m0_used * np.sqrt(np.diag(d.qvv)) / model.sigma0_apriori)
    np.testing.assert_allclose(sr, [g.std_residual for g in gama.observations], atol=6e-3)


def test_textbook_redundancy_differs_from_whitened_for_strong_correlation():
    """With strongly correlated components, diag(Qvv P) and the Cholesky-whitened
    redundancy differ, and the whitened ones depend on the order in the cluster."""
    net, model, gama = load("ghilani-gnss")
    rows, cov = model.covariance_blocks[0]
    sd = np.sqrt(np.diag(cov))
    corr = np.array([[1, 0.8, 0.5], [0.8, 1, 0.6], [0.5, 0.6, 1]])
    model.covariance_blocks[0] = (rows, corr * np.outer(sd, sd))
    d = dense_adjustment(model)
    _, jac = model.evaluate(d.x)
    a = jac.toarray()

    def whitened(order):
        chol = np.zeros((len(a), len(a)))
        for k, (rw, cv) in enumerate(model.covariance_blocks):
            if k == 0:
                perm = rw[order]
                chol[np.ix_(perm, perm)] = np.linalg.cholesky(cv[np.ix_(order, order)])
            else:
                chol[np.ix_(rw, rw)] = np.linalg.cholesky(cv)
        aw = np.linalg.solve(chol, a)
        rwh = 1 - np.einsum("ij,jk,ik->i", aw, np.linalg.inv(aw.T @ aw), aw)
        return rwh[rows], rwh.sum()     # row rows[k] keeps its place: values per observation

    r1, s1 = whitened(np.array([0, 1, 2]))
    r2, s2 = whitened(np.array([2, 1, 0]))
    assert s1 == pytest.approx(d.f) and s2 == pytest.approx(d.f)   # both sum to f
    assert np.abs(r1 - d.r[rows]).max() > 1e-2                     # not the textbook r
    assert np.abs(r1 - r2).max() > 1e-2                            # order dependent
    assert d.r.sum() == pytest.approx(d.f, abs=1e-9)


def test_correlated_gnss_through_adjust():
    """The core's block-diagonal P: snoop's adjust() on the GNSS network equals the dense
    full-weight reference (P = s0^2 C^-1): sigma0, coordinates, the textbook redundancy
    numbers r_i = (Qvv P)_ii and w_i = (P v)_i / (s0 sqrt((P Qvv P)_ii)); it reproduces
    Gama's n, f, sigma0 (3 digits), coordinates (0.1 mm) and f (r within 2e-4: the
    correlations are about 1 %)."""
    net, model, gama, res = solved("ghilani-gnss")
    assert res.correlated and res.n == gama.equations and res.redundancy == gama.degrees_of_freedom
    d = dense_adjustment(model)
    assert res.sigma0 == pytest.approx(d.sigma0, rel=1e-10)
    np.testing.assert_allclose(res.x, d.x, rtol=0, atol=1e-8)
    assert float(f"{res.sigma0:.3g}") == float(f"{gama.sigma_aposteriori:.3g}")
    xyz = model.coordinates(res.x)
    for pid, comps in gama.adjusted.items():
        for c, val in comps.items():
            assert xyz[model.point_index[pid], "xyz".index(c)] == pytest.approx(val, abs=1e-4), (pid, c)
    np.testing.assert_allclose(res.redundancy_numbers, d.r, atol=1e-10)
    assert res.redundancy_numbers.sum() == pytest.approx(gama.degrees_of_freedom, abs=1e-9)
    np.testing.assert_allclose(res.redundancy_numbers, [g.redundancy for g in gama.observations], atol=2e-4)
    st = observation_statistics(res)
    pqp = d.p @ d.qvv @ d.p
    w_dense = (d.p @ d.v) / (model.sigma0_apriori * np.sqrt(np.diag(pqp)))
    np.testing.assert_allclose(st.w, w_dense, atol=1e-6)
    # the vector is one test unit: its group test u' G^-1 u with u = P v, G = P Qvv P
    from snoop.screening import ScreenSettings, testing
    tests = testing.test_all(model, res, ScreenSettings())
    rows, _ = model.covariance_blocks[0]
    u = d.p @ d.v
    g = pqp[np.ix_(rows, rows)]
    t = float(u[rows] @ np.linalg.solve(g, u[rows])) / model.sigma0_apriori ** 2 / 3
    k = next(k for k in range(len(tests)) if set(tests.row(k).all_members) == set(rows.tolist()))
    assert tests.statistic[k] == pytest.approx(np.sqrt(t), rel=1e-8)


@pytest.mark.parametrize("name", UNCORRELATED)
def test_adjust_at_gamas_linearisation_point_reproduces_every_printed_digit(name):
    """snoop's own adjust(), one Gauss-Newton step from gama-local's last approximate
    coordinates: the linearised vtPv gives Gama's sigma0 to its 8 printed digits and its
    f and coordinates (1e-8 m): the difference of the fully iterated solution is Gama's
    linearisation, not a different model."""
    net, model, gama = load(name)
    res = adjust(model, model.sigma0_apriori, AdjustOptions(max_iterations=1),
                 x0=gama_linearisation_point(model, gama))
    assert res.n == gama.equations and res.redundancy == gama.degrees_of_freedom
    lin = res.iteration_log[0].vtpv_linearised
    s0 = np.sqrt(lin / res.redundancy) * gama.sigma_apriori / model.sigma0_apriori
    assert float(f"{s0:.7e}") == pytest.approx(gama.sigma_aposteriori, rel=2e-8)
    x = gama_linearisation_point(model, gama) + res.iteration_log[0].step
    xyz = model.coordinates(x)
    for pid, comps in gama.adjusted.items():
        for c, val in comps.items():
            assert xyz[model.point_index[pid], "xyz".index(c)] == pytest.approx(val, abs=1e-8), (pid, c)
