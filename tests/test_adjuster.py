"""Core adjuster: properties that can fail, against dense computations and statsmodels."""
import numpy as np
import pytest
import scipy.sparse as sp
import statsmodels.api as smapi
from statsmodels.stats.outliers_influence import OLSInfluence

from snoop.adjustment import adjust
from snoop.errors import DatumDefect
from snoop.registry import build_model, read_case
from snoop.models.linear import LinearModel
from snoop.solver import BlockTridiagonalFactor
from snoop.statistics import observation_statistics, unit_tests
from snoop.synthetic.planar import make_planar_block


def dense_pieces(result):
    a = result.jacobian.toarray()
    p = result.weights
    n_mat = a.T @ (p[:, None] * a)
    q = np.linalg.inv(n_mat)
    h = a @ q @ a.T
    return a, p, q, h


@pytest.mark.parametrize("which", ["completed", "published", "synthetic"])
def test_sum_of_redundancy_numbers_is_redundancy(cases_dir, which):
    if which == "synthetic":
        case = make_planar_block(4, 7, seed=3).case
    else:
        case = read_case(cases_dir / "schneider" / ("completed" if which == "completed" else ""))
    res = adjust(build_model(case), case.sigma0)
    act = res.active
    assert res.redundancy == res.n - res.u
    assert abs(res.redundancy_numbers[act].sum() - res.redundancy) < 1e-9
    assert np.all((res.redundancy_numbers >= 0) & (res.redundancy_numbers <= 1))


def test_qvv_p_idempotent_and_matches_dense(cases_dir):
    block = make_planar_block(3, 5, seed=11)
    res = adjust(build_model(block.case), block.case.sigma0)
    a, p, q, h = dense_pieces(res)
    qvv = np.diag(1 / p) - h
    qvvp = qvv * p[None, :]
    assert np.abs(qvvp @ qvvp - qvvp).max() < 1e-9
    assert abs(np.trace(qvvp) - res.redundancy) < 1e-9
    np.testing.assert_allclose(res.qvv, np.diag(qvv), atol=1e-12)
    np.testing.assert_allclose(res.redundancy_numbers, np.diag(qvvp), atol=1e-12)
    # pairs inside a point's x and y, and a whole column
    obs = res.observations
    i = np.flatnonzero(obs.component == "x")
    j = i + 1
    np.testing.assert_allclose(res.qvv_pairs(i, j), qvv[i, j], atol=1e-12)
    np.testing.assert_allclose(res.qvv_column(5), qvv[:, 5], atol=1e-12)
    # a point's block, any term, a station's Qxx block
    np.testing.assert_allclose(res.qvv_block([0, 1]), qvv[np.ix_([0, 1], [0, 1])], atol=1e-12)
    assert abs(res.qvv_term(3, 40) - qvv[3, 40]) < 1e-12
    model = res.model
    np.testing.assert_allclose(res.qxx_block([0, 1, 2, 3]), q[:4, :4], rtol=1e-9, atol=1e-14)
    pb = model.parameters.point_blocks[0]
    np.testing.assert_allclose(res.qxx_block(pb), q[np.ix_(pb, pb)], rtol=1e-9, atol=1e-14)
    # Qxx diagonal without a dense inverse
    np.testing.assert_allclose(res.qxx_diagonal(), np.diag(q), rtol=1e-9, atol=1e-14)
    # estimate equals the dense least-squares solution
    xd = np.linalg.solve(a.T @ (p[:, None] * a), a.T @ (p * (res.observations.observed - res.model.constant)))
    np.testing.assert_allclose(res.x, xd, atol=1e-7)


def test_inactive_observations_are_leave_one_out(cases_dir):
    """A weight-0 observation's discrepancy test equals the w-test it gets when included."""
    case = read_case(cases_dir / "schneider" / "completed")
    model = build_model(case)
    res_in = adjust(model, case.sigma0)
    st_in = observation_statistics(res_in)
    i = int(np.flatnonzero((model.observations.kind == "control") & (model.observations.point == "135"))[0])
    model.observations.active[i] = False
    res_out = adjust(model, case.sigma0)
    st_out = observation_statistics(res_out)
    assert abs(st_out.w[i] - st_in.w[i]) < 1e-8
    assert abs(st_out.redundancy_numbers[i] - st_in.redundancy_numbers[i]) < 1e-10
    assert abs(st_out.nabla[i] - st_in.nabla[i]) < 1e-8
    assert abs(st_out.tau[i] - st_in.tau[i]) < 1e-8
    assert res_out.redundancy == res_in.redundancy - 1


@pytest.mark.parametrize("seed", range(5))
def test_against_statsmodels(seed):
    rng = np.random.default_rng(seed)
    n, u = 40, 5
    x = rng.normal(size=(n, u))
    y = x @ rng.normal(size=u) + rng.normal(size=n)
    y[3] += 6.0
    res = adjust(LinearModel(x, y), sigma0=1.0)
    st = observation_statistics(res)
    infl = OLSInfluence(smapi.OLS(y, x).fit())
    np.testing.assert_allclose(1 - res.redundancy_numbers, infl.hat_matrix_diag, atol=1e-12)
    # statsmodels' residual is observed - fitted = -v
    np.testing.assert_allclose(st.tau, -infl.resid_studentized_internal, atol=1e-10)
    np.testing.assert_allclose(st.t, -infl.resid_studentized_external, atol=1e-10)
    assert abs(res.sigma0 ** 2 - smapi.OLS(y, x).fit().scale) < 1e-10


def test_group_test_reduces_to_w_squared_and_matches_dense():
    rng = np.random.default_rng(7)
    n, u = 30, 4
    x = rng.normal(size=(n, u))
    y = x @ rng.normal(size=u) + 0.1 * rng.normal(size=n)
    res = adjust(LinearModel(x, y, sigma=0.1), sigma0=0.1)
    st = observation_statistics(res)
    ut = unit_tests(res, [[k] for k in range(n)] + [[0, 1]])
    np.testing.assert_allclose(ut.statistic[:n], st.w ** 2, rtol=1e-10)
    a, p, q, h = dense_pieces(res)
    qvv = np.diag(1 / p) - h
    v = res.v[[0, 1]]
    t_dense = v @ np.linalg.solve(qvv[np.ix_([0, 1], [0, 1])], v) / (2 * 0.1 ** 2)
    assert abs(ut.statistic[n] - t_dense) < 1e-9 * t_dense


def test_selected_inverse_of_random_block_tridiagonal():
    rng = np.random.default_rng(5)
    n = 300
    # a random sparse SPD matrix with a graph that is not a simple band
    m = sp.random(n, n, density=0.01, random_state=3) + sp.eye(n)
    spd = (m @ m.T + sp.eye(n) * 0.5).tocsr()
    f = BlockTridiagonalFactor(spd, min_level_size=10)
    dense_inv = np.linalg.inv(spd.toarray())
    coo = spd.tocoo()
    np.testing.assert_allclose(f.inverse_entries(coo.row, coo.col), dense_inv[coo.row, coo.col], rtol=1e-8, atol=1e-12)
    b = rng.normal(size=n)
    np.testing.assert_allclose(f.solve(b), dense_inv @ b, rtol=1e-8, atol=1e-10)


def test_rank_defect_is_named():
    x = np.ones((10, 2))
    x[:, 1] = 2.0          # second column = 2 x first: not determined
    with pytest.raises(DatumDefect) as err:
        adjust(LinearModel(x, np.arange(10.0)), 1.0)
    assert "not determined" in str(err.value)


def test_hat_pairs_kept_from_the_diagonal_pass_match_dense(tmp_path):
    """The hat diagonal's pass keeps t_i Qrr t_j' of every pair of rows of one group
    (the rays of one point); hat_pairs then looks them up: equal to the dense A Qxx A'
    for every such pair, on a bundle block (points with 2-4 rays) and a planar one."""
    from snoop.io.dgap import read_dgap_case
    from snoop.synthetic.aerial import make_aerial_block
    blk = make_aerial_block(3, 5, seed=2, directory=tmp_path / "aerial")
    for case in (read_dgap_case(blk["cfg"]), make_planar_block(3, 5, seed=11).case):
        res = adjust(build_model(case), case.sigma0)
        ne = res.normal_equations
        assert ne._groups.kept_pairs(np.array([0]), np.array([0])) is not None
        a, p, q, h = dense_pieces(res)
        grp = ne._row_group
        i, j = np.nonzero(grp[:, None] == grp[None, :])
        assert np.any(i != j)
        kept = ne.hat_pairs(i, j)
        # the dense inverse of the bundle's normals (condition ~1e12) is good to ~1e-10
        np.testing.assert_allclose(kept, h[i, j], rtol=1e-6, atol=1e-9 * np.abs(h).max())
        groups, ne._groups.pair_values = ne._groups.pair_values, None     # the products made anew
        np.testing.assert_allclose(kept, ne.hat_pairs(i, j), rtol=1e-9, atol=1e-12 * np.abs(h).max())
        ne._groups.pair_values = groups
