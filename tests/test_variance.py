"""Variance components per observation group: Foerstner's iterated estimator against an
independent REML maximisation, its properties (sum of r_k = f, the global test at
convergence), and the groups of the models (mark classes, kinds)."""
import collections

import numpy as np
import pytest
from scipy.optimize import minimize

from snoop.models.linear import LinearModel
from snoop.variance import estimate_variance_components


def _two_groups(seed, n=80, u=5, sigmas=(1.0, 3.0)):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, u))
    x = rng.normal(size=u)
    true_sigma = np.where(np.arange(n) < n // 2, sigmas[0], sigmas[1])
    y = a @ x + rng.normal(size=n) * true_sigma
    model = LinearModel(a, y, sigma=np.ones(n))
    groups = np.where(np.arange(n) < n // 2, "first", "second").astype(object)
    return model, groups, a, y


def _reml(a, y, groups):
    """Independent: maximise the restricted log-likelihood over the two variances."""
    g1 = groups == "first"

    def nll(logt):
        d = np.where(g1, np.exp(logt[0]), np.exp(logt[1]))
        wi = 1.0 / d
        n_mat = a.T @ (a * wi[:, None])
        xh = np.linalg.solve(n_mat, a.T @ (wi * y))
        r = y - a @ xh
        return 0.5 * (np.sum(np.log(d)) + np.linalg.slogdet(n_mat)[1] + np.sum(wi * r * r))

    res = minimize(nll, np.zeros(2), method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12,
                                                                     "maxiter": 4000})
    return np.sqrt(np.exp(res.x))


@pytest.mark.parametrize("seed", range(4))
def test_foerstner_converges_to_the_reml_estimate(seed):
    model, groups, a, y = _two_groups(seed)
    vc = estimate_variance_components(model, 1.0, groups, tolerance=1e-9, max_iterations=200)
    assert vc.converged
    reml = _reml(a, y, groups)
    assert [c.factor for c in vc.components] == pytest.approx(reml, rel=1e-4)


@pytest.mark.parametrize("seed", range(3))
def test_redundancies_add_up_and_the_global_test_is_met(seed):
    model, groups, _, _ = _two_groups(seed, sigmas=(0.5, 2.0))
    vc = estimate_variance_components(model, 1.0, groups, tolerance=1e-10, max_iterations=300)
    f = vc.result.redundancy
    assert sum(c.redundancy for c in vc.components) == pytest.approx(f, rel=1e-9)
    # at the fixed point every group's v'Pv equals its redundancy: vtpv / sigma0^2 = f
    assert vc.result.vtpv == pytest.approx(f, rel=1e-6)
    for c in vc.components:
        assert c.sigma == pytest.approx(c.factor / np.sqrt(2 * c.redundancy))


def test_the_factors_recover_the_true_scales_on_average():
    est = np.array([[c.factor for c in estimate_variance_components(*_two_groups(s, n=200)[:1], 1.0,
                                                                     _two_groups(s, n=200)[1]).components]
                    for s in range(20)])
    assert est.mean(axis=0) == pytest.approx([1.0, 3.0], rel=0.05)


def test_a_group_without_redundancy_is_not_estimable():
    model, groups, _, _ = _two_groups(0, n=40, u=3)
    groups = groups.copy()
    groups[0] = "alone"
    vc = estimate_variance_components(model, 1.0, groups)
    alone = next(c for c in vc.components if c.group == "alone")
    assert not alone.estimable and alone.factor == 1.0 and np.isnan(alone.sigma)


def test_bundle_groups_follow_the_mark_classes(tmp_path):
    """Manual marks measured with twice the sigma the prior says: their factor near 2,
    the automatic points' near 1 (an aerial block, 3 x 8 images)."""
    import dataclasses

    from snoop.io.dgap import read_dgap_case
    from snoop.registry import build_model
    from snoop.synthetic.aerial import make_aerial_block
    blk = make_aerial_block(3, 8, seed=3, directory=tmp_path / "b")
    case = read_dgap_case(blk["cfg"])
    rng = np.random.default_rng(3)
    ips = []
    for k, ip in enumerate(case.image_points):
        if k % 3 == 0:       # every third point measured by hand, with sigma sqrt(5) x prior
            dx, dy = rng.normal(0, 2 * ip.sx, 2)
            ip = dataclasses.replace(ip, x=ip.x + dx, y=ip.y + dy, mark_class="manual")
        else:
            ip = dataclasses.replace(ip, mark_class="automatic")
        ips.append(ip)
    model = build_model(dataclasses.replace(case, image_points=ips))
    counts = collections.Counter(model.variance_groups())
    assert set(counts) == {"image-point manual", "image-point automatic"}
    vc = estimate_variance_components(model, case.sigma0)
    assert vc.factor_of("image-point manual") == pytest.approx(np.sqrt(5.0), rel=0.12)
    assert vc.factor_of("image-point automatic") == pytest.approx(1.0, rel=0.1)


def test_the_cli_prints_and_writes_the_components(tmp_path, capsys):
    """adjust and screen --variance-components: the table, and final.variance_components
    in the JSON (the components of the clean solution for screen)."""
    import json

    from snoop.cli import main
    from snoop.io.planar import write_planar_case
    from snoop.synthetic.planar import make_planar_block
    block = make_planar_block(3, 4, seed=2)
    write_planar_case(block.case, tmp_path / "case")
    assert main(["adjust", str(tmp_path / "case"), "--variance-components", "--json", str(tmp_path / "a.json")]) == 0
    out = capsys.readouterr().out
    assert "variance components" in out and "model-point" in out
    doc = json.loads((tmp_path / "a.json").read_text())
    groups = {g["group"]: g for g in doc["final"]["variance_components"]["groups"]}
    assert set(groups) == {"model-point", "control"}
    assert sum(g["redundancy"] for g in groups.values()) == pytest.approx(doc["runs"][0]["redundancy"], rel=1e-9)
    main(["screen", str(tmp_path / "case"), "--variance-components", "--json", str(tmp_path / "s.json")])
    doc = json.loads((tmp_path / "s.json").read_text())
    vc = doc["final"]["variance_components"]
    assert vc["converged"] and all(g["factor"] > 0 for g in vc["groups"] if g["estimable"])
    assert "variance components of the clean solution" in capsys.readouterr().out
