"""Correlated observations (covariance clusters, P not diagonal): the sparse adjuster
and the statistics against an independent dense computation with the full P.

Textbook definitions: r_i = (Qvv P)_ii, Baarda's w-test of a bias in observation i
w_i = (P v)_i / (sigma0 sqrt((P Qvv P)_ii)), the group test of a cluster
T = u' G^-1 u / (b sigma0^2) with u = C'P v, G = C'P Qvv P C, and the leave-one-out
test of an eliminated cluster with its discrepancy's cofactor Q_ll + A Qxx A'."""
import numpy as np
import pytest

from snoop.adjustment import adjust
from snoop.models.linear import LinearModel
from snoop.screening import ScreenSettings, Unit, testing
from snoop.statistics import correlation_column, observation_statistics, unit_tests

SIGMA0 = 2.0


class CorrelatedLinear(LinearModel):
    def __init__(self, design, observed, blocks, active=None):
        sigma = np.sqrt(np.concatenate([np.diag(c) for _, c in blocks]))
        super().__init__(design, observed, sigma, active=active,
                         test_unit=np.concatenate([np.full(len(i), k) for k, (i, _) in enumerate(blocks)]))
        self.covariance_blocks = blocks


def _problem(seed=0, clusters=12, size=3, u=5):
    rng = np.random.default_rng(seed)
    n = clusters * size
    a = rng.normal(size=(n, u))
    blocks = []
    for k in range(clusters):
        m = rng.normal(size=(size, size))
        cov = (m @ m.T + size * np.eye(size)) * rng.uniform(0.5, 2.0)
        blocks.append((np.arange(k * size, (k + 1) * size), cov))
    cov = np.zeros((n, n))
    for idx, c in blocks:
        cov[np.ix_(idx, idx)] = c
    x_true = rng.normal(size=u)
    l_obs = a @ x_true + np.linalg.cholesky(cov) @ rng.normal(size=n)
    return a, l_obs, blocks, cov


def _dense(a, l_obs, cov, active):
    p = np.zeros_like(cov)
    act = np.flatnonzero(active)
    p[np.ix_(act, act)] = SIGMA0 ** 2 * np.linalg.inv(cov[np.ix_(act, act)])
    qxx = np.linalg.inv(a.T @ p @ a)
    x = qxx @ a.T @ p @ l_obs
    v = a @ x - l_obs
    qll = cov / SIGMA0 ** 2
    qvv = qll - a @ qxx @ a.T
    return x, v, p, qvv, qxx


def test_adjustment_and_redundancy_numbers_against_dense():
    a, l_obs, blocks, cov = _problem()
    res = adjust(CorrelatedLinear(a, l_obs, blocks), SIGMA0)
    x, v, p, qvv, _ = _dense(a, l_obs, cov, np.ones(len(l_obs), bool))
    np.testing.assert_allclose(res.x, x, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res.v, v, rtol=1e-9, atol=1e-11)
    assert res.vtpv == pytest.approx(v @ p @ v, rel=1e-10)
    r = np.diag(qvv @ p)
    np.testing.assert_allclose(res.redundancy_numbers, r, atol=1e-10)
    assert res.redundancy_numbers.sum() == pytest.approx(res.redundancy, abs=1e-9)
    # the correlation really matters here: the diagonal-only formula is off
    assert np.max(np.abs(r - (1 - np.diag(a @ np.linalg.inv(a.T @ p @ a) @ a.T) * np.diag(p)))) > 0.01


def test_w_nabla_mdb_and_correlations_against_dense():
    a, l_obs, blocks, cov = _problem(seed=1)
    res = adjust(CorrelatedLinear(a, l_obs, blocks), SIGMA0)
    _, v, p, qvv, _ = _dense(a, l_obs, cov, np.ones(len(l_obs), bool))
    g = p @ qvv @ p
    st = observation_statistics(res)
    np.testing.assert_allclose(st.w, (p @ v) / (SIGMA0 * np.sqrt(np.diag(g))), rtol=1e-8)
    np.testing.assert_allclose(st.nabla, -(p @ v) / np.diag(g), rtol=1e-8)
    np.testing.assert_allclose(st.mdb, 4.13 * SIGMA0 / np.sqrt(np.diag(g)), rtol=2e-3)
    for j in (0, 7, 20):
        rho = g[:, j] / np.sqrt(np.diag(g) * g[j, j])
        np.testing.assert_allclose(correlation_column(res, j), rho, atol=1e-9)


def test_group_tests_of_clusters_and_single_components_against_dense():
    a, l_obs, blocks, cov = _problem(seed=2)
    res = adjust(CorrelatedLinear(a, l_obs, blocks), SIGMA0)
    _, v, p, qvv, _ = _dense(a, l_obs, cov, np.ones(len(l_obs), bool))
    g = p @ qvv @ p
    u = p @ v
    units = [idx for idx, _ in blocks] + [np.array([4]), np.array([4, 5])]
    ut = unit_tests(res, units)
    for k, idx in enumerate(units):
        gcc = g[np.ix_(idx, idx)]
        want = u[idx] @ np.linalg.solve(gcc, u[idx]) / (len(idx) * SIGMA0 ** 2)
        assert ut.statistic[k] == pytest.approx(want, rel=1e-8)
        np.testing.assert_allclose(ut.nabla_of(k), -np.linalg.solve(gcc, u[idx]), rtol=1e-7)
    # a whole cluster: the same T as v' Qvv^-1 v (the formula for diagonal P)
    idx = blocks[3][0]
    assert ut.statistic[3] == pytest.approx(v[idx] @ np.linalg.solve(qvv[np.ix_(idx, idx)], v[idx])
                                           / (3 * SIGMA0 ** 2), rel=1e-8)


def test_an_eliminated_cluster_is_retested_leave_one_out():
    a, l_obs, blocks, cov = _problem(seed=3)
    l_obs = l_obs.copy()
    l_obs[blocks[5][0]] += 25.0                     # a gross error in cluster 5
    active = np.ones(len(l_obs), bool)
    active[blocks[5][0]] = False
    res = adjust(CorrelatedLinear(a, l_obs, blocks, active=active), SIGMA0)
    x, _, _, _, qxx = _dense(a, l_obs, cov, active)
    idx = blocks[5][0]
    d = a[idx] @ x - l_obs[idx]                     # the discrepancy against the solution without it
    np.testing.assert_allclose(res.v[idx], d, rtol=1e-9)
    qdd = cov[np.ix_(idx, idx)] / SIGMA0 ** 2 + a[idx] @ qxx @ a[idx].T
    ut = unit_tests(res, [idx])
    assert ut.statistic[0] == pytest.approx(d @ np.linalg.solve(qdd, d) / (3 * SIGMA0 ** 2), rel=1e-8)
    tests = testing.test_all(CorrelatedLinear(a, l_obs, blocks, active=active), res,
                             ScreenSettings(unit=Unit.POINT), include_inactive=True)
    retest = [u for u in tests.rows() if not u.active]
    assert len(retest) == 1 and retest[0].significant


def test_part_of_a_cluster_keeps_the_marginal_weights_of_the_rest():
    a, l_obs, blocks, cov = _problem(seed=4)
    active = np.ones(len(l_obs), bool)
    active[blocks[2][0][0]] = False                 # one component of cluster 2 out
    res = adjust(CorrelatedLinear(a, l_obs, blocks, active=active), SIGMA0)
    x, v, p, qvv, _ = _dense(a, l_obs, cov, active)
    np.testing.assert_allclose(res.x, x, rtol=1e-10, atol=1e-12)
    act = np.flatnonzero(active)
    np.testing.assert_allclose(res.redundancy_numbers[act], np.diag(qvv @ p)[act], atol=1e-10)
