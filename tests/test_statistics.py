"""The statistics module against published constants, distributions and dense algebra."""
import numpy as np
import pytest
from scipy import stats

from snoop.adjustment import adjust
from snoop.models.linear import LinearModel
from snoop.statistics import (BMethod, correlation_column, external_reliability_effect, global_test,
                              normal_critical, observation_statistics, sidak, tau_critical, tau_to_t,
                              t_to_tau, unit_tests)


def test_b_method_constants():
    bm = BMethod(0.001, 0.80)
    assert round(normal_critical(0.001), 2) == 3.29
    assert round(bm.delta0, 2) == 4.13          # Baarda: alpha0 0.1 %, beta0 80 %
    assert round(bm.lambda0, 2) == 17.07
    assert bm.alpha(1) == 0.001


@pytest.mark.parametrize("b", [2, 3])
def test_b_method_keeps_power_in_higher_dimensions(b):
    bm = BMethod(0.001, 0.80)
    a = bm.alpha(b)
    assert a > 0.001                             # higher dimension, larger alpha (Baarda's tables)
    crit = stats.chi2.isf(a, b)
    power = stats.ncx2.sf(crit, b, bm.lambda0)
    assert abs(power - 0.80) < 1e-9


def test_tau_distribution_by_simulation():
    """tau_i of a normal linear model follows Pope's tau(f): compare the critical value
    with the empirical quantile of simulated internally studentised residuals."""
    rng = np.random.default_rng(1)
    n, u = 12, 3
    x = rng.normal(size=(n, u))
    res = adjust(LinearModel(x, np.zeros(n)), 1.0)
    f = res.redundancy
    h = 1 - res.redundancy_numbers
    taus = []
    for _ in range(4000):
        e = rng.normal(size=n)
        beta = np.linalg.lstsq(x, e, rcond=None)[0]
        v = x @ beta - e
        s = np.sqrt(v @ v / f)
        taus.append(v[0] / (s * np.sqrt(1 - h[0])))
    q = np.quantile(np.abs(taus), 0.95)
    assert abs(q - tau_critical(0.05, f)) < 0.05
    assert tau_critical(0.05, f) < np.sqrt(f)      # tau is bounded by sqrt(f)


def test_tau_t_round_trip_and_sidak():
    t = np.array([-3.0, 0.5, 2.2])
    assert np.allclose(tau_to_t(t_to_tau(t, 20), 20), t)
    assert abs(sidak(0.05, 100) - (1 - 0.95 ** 0.01)) < 1e-15
    assert abs(1 - (1 - sidak(0.05, 37)) ** 37 - 0.05) < 1e-12


def test_global_test():
    g = global_test(vtpv=0.66, sigma0_prior=0.1, f=60, alpha=0.05)
    assert abs(g["statistic"] - 66.0) < 1e-12
    assert abs(g["critical"] - stats.chi2.isf(0.05, 60)) < 1e-12 and g["passed"]
    assert not global_test(0.9, 0.1, 60)["passed"]


def _res(seed=3, n=25, u=4, sigma=0.2):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, u))
    y = x @ rng.normal(size=u) + sigma * rng.normal(size=n)
    return adjust(LinearModel(x, y, sigma=sigma), sigma0=sigma), x, y


def test_w_nabla_mdb_external_reliability_against_dense():
    res, x, y = _res()
    st = observation_statistics(res)
    p = res.weights
    q = np.linalg.inv(x.T @ (p[:, None] * x))
    qvv = np.diag(1 / p) - x @ q @ x.T
    r = np.diag(qvv) * p
    np.testing.assert_allclose(st.w, res.v / (0.2 * np.sqrt(np.diag(qvv))), rtol=1e-10)
    np.testing.assert_allclose(st.nabla, -res.v / r, rtol=1e-10)
    np.testing.assert_allclose(st.mdb, 4.13214 * 0.2 / np.sqrt(r), rtol=1e-4)
    np.testing.assert_allclose(st.external_reliability, BMethod().delta0 * np.sqrt((1 - r) / r), rtol=1e-10)
    eff = external_reliability_effect(res, 4, 1.0)
    np.testing.assert_allclose(eff, q @ x[4] * p[4], rtol=1e-10)
    rho = correlation_column(res, 4)
    np.testing.assert_allclose(rho, qvv[:, 4] / np.sqrt(np.diag(qvv) * qvv[4, 4]), atol=1e-12)
    assert abs(rho[4] - 1) < 1e-12


def test_group_test_external_version_is_f_distributed_statistic():
    res, x, y = _res(seed=8)
    ut = unit_tests(res, [[0, 1]])
    v = res.v[[0, 1]]
    q = np.linalg.inv(x.T @ x / 1.0)
    qvv = (np.eye(len(y)) - x @ q @ x.T)[np.ix_([0, 1], [0, 1])]
    quad = v @ np.linalg.solve(qvv, v)
    f = res.redundancy
    # the same as the F statistic of the adjustment without the two observations
    keep = np.arange(2, len(y))
    b2 = np.linalg.lstsq(x[keep], y[keep], rcond=None)[0]
    vtpv_without = np.sum((x[keep] @ b2 - y[keep]) ** 2)
    expect = (quad / 2) / (vtpv_without / (f - 2))
    assert abs(ut.statistic_external[0] - expect) < 1e-9 * expect
    assert abs(vtpv_without - (res.vtpv / 0.04 * 0.04 - quad)) < 1e-9  # unit weights here
