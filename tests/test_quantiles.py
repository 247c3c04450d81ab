"""The quantiles of snoop.statistics (through scipy.special, without importing
scipy.stats at start-up) are scipy.stats' numbers: every level and critical value to
1e-12 relative, over grids of levels, dimensions and degrees of freedom."""
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

from snoop.output.network import gama_critical
from snoop.statistics import BMethod, CriticalValues, global_test, normal_critical, tau_critical

RTOL = 1e-12
ALPHAS = [1e-6, 1e-4, 0.001, 0.005, 0.01, 0.05, 0.1, 0.3]
POWERS = [0.5, 0.7, 0.8, 0.9, 0.95, 0.99]
DOFS = [1, 2, 3, 4, 5, 7, 10, 20, 50, 100, 1000, 10_000, 1_000_000]
DIMENSIONS = range(1, 7)


def close(a, b):
    np.testing.assert_allclose(a, b, rtol=RTOL, atol=0)


def _scipy_tau(alpha, f):
    if f <= 1:
        return np.sqrt(max(f, 0))
    t = stats.t.ppf(1.0 - alpha / 2.0, f - 1)
    return np.sqrt(f) * t / np.sqrt(f - 1 + t * t)


def _scipy_alpha(bm, b):
    if b == 1:
        return bm.alpha0
    delta0 = stats.norm.ppf(1 - bm.alpha0 / 2) + stats.norm.ppf(bm.beta0)
    return stats.chi2.sf(stats.ncx2.ppf(1.0 - bm.beta0, b, delta0 ** 2), b)


@pytest.mark.parametrize("alpha", ALPHAS)
def test_normal_and_tau_critical_values(alpha):
    close(normal_critical(alpha), stats.norm.ppf(1.0 - alpha / 2.0))
    for f in [0, *DOFS]:
        close(tau_critical(alpha, f), _scipy_tau(alpha, f))


@pytest.mark.parametrize("alpha0", ALPHAS)
def test_b_method_delta0_and_levels(alpha0):
    for beta0 in POWERS:
        bm = BMethod(alpha0, beta0)
        close(bm.delta0, stats.norm.ppf(1 - alpha0 / 2) + stats.norm.ppf(beta0))
        for b in DIMENSIONS:
            close(bm.alpha(b), _scipy_alpha(bm, b))


def test_b_method_without_noncentrality_is_the_central_chi2():
    bm = BMethod(0.5, 0.25)                    # delta0 = N(0.75) + N(0.25) = 0
    assert bm.lambda0 == 0.0                   # scipy.stats takes the central chi2 here
    for b in DIMENSIONS:
        close(bm.alpha(b), _scipy_alpha(bm, b))


@pytest.mark.parametrize("familywise", [None, 0.05, 0.001])
@pytest.mark.parametrize("alpha0,beta0", [(0.001, 0.8), (0.01, 0.9), (0.05, 0.5), (1e-5, 0.95)])
def test_critical_values_of_a_run(alpha0, beta0, familywise):
    bm = BMethod(alpha0, beta0)
    for tests in (1, 17, 5000):
        cv = CriticalValues(bm, familywise, tests)
        sidak = 1 - (1 - familywise) ** (1 / tests) if familywise else 1.0
        level = {b: min(_scipy_alpha(bm, b), sidak) for b in DIMENSIONS}
        for b in DIMENSIONS:
            close(cv.level(b), level[b])
            close(cv.critical_w(b), np.sqrt(stats.chi2.isf(level[b], b) / b))
            for dof in DOFS:
                close(cv.critical_f(b, dof), np.sqrt(stats.f.isf(level[b], b, dof)))
        for dof in DOFS:
            close(cv.critical_tau(dof), _scipy_tau(min(alpha0, sidak), dof))


@pytest.mark.parametrize("alpha", [0.001, 0.01, 0.05, 0.1, 0.5])
def test_global_test_critical_value(alpha):
    for f in DOFS:
        close(global_test(1.5 * f, 1.0, f, alpha)["critical"], stats.chi2.isf(alpha, f))
    assert np.isnan(global_test(0.0, 1.0, 0, alpha)["critical"])


@pytest.mark.parametrize("conf_pr", [0.9, 0.95, 0.99, 0.999])
def test_gama_critical_std_residual(conf_pr):
    q = 1 - (1 - conf_pr) / 2
    for sigma_act in ("apriori", "aposteriori"):
        for f in [0, *DOFS]:
            model = SimpleNamespace(base_model=SimpleNamespace(network=SimpleNamespace(
                parameters=SimpleNamespace(conf_pr=conf_pr, sigma_act=sigma_act))))
            result = SimpleNamespace(sigma0=1.1, sigma0_prior=1.0, redundancy=f)
            expected = stats.norm.ppf(q) if sigma_act == "apriori" or f <= 0 else stats.t.ppf(q, f)
            close(gama_critical(model, result), expected)
