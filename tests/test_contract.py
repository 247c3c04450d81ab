"""The functional-model contract, checked the same way on every registered model
(a new model in snoop.registry is picked up here without touching this file): the
Jacobian against finite differences, sum r_i = f, which units may be eliminated and
how, constraint rows never tested, and screening its sample case end to end."""
import numpy as np
import pytest

from snoop import registry
from snoop.adjustment import adjust
from snoop.problem import Action
from snoop.screening import ScreenSettings, testing

PLUGINS = sorted(registry.PLUGINS)


@pytest.fixture(scope="module", params=PLUGINS)
def sample(request, tmp_path_factory):
    plugin = registry.plugin(request.param)
    s = plugin.sample(tmp_path_factory.mktemp(request.param))
    model = plugin.build(s.case)
    return plugin, s, model, adjust(model, s.case.sigma0)


def test_jacobian_against_central_differences(sample):
    _, _, model, res = sample
    x = res.x
    _, jac = model.evaluate(x)
    jac = jac.toarray()
    rng = np.random.default_rng(0)
    cols = rng.choice(len(x), size=min(len(x), 40), replace=False)
    for j in cols:
        h = 1e-6 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (model.evaluate(xp)[0] - model.evaluate(xm)[0]) / (2 * h)
        scale = max(np.abs(jac[:, j]).max(), 1e-12)
        assert np.abs(fd - jac[:, j]).max() <= 1e-6 * scale + 1e-9, model.parameters.label(j)


def test_redundancy_numbers_sum_to_the_redundancy(sample):
    _, _, model, res = sample
    act = res.active
    assert res.redundancy == int(act.sum()) - res.u
    assert res.redundancy_numbers[act].sum() == pytest.approx(res.redundancy, abs=1e-6)
    assert res.n == int(np.sum(act & ~model.observations.constraint))


def test_every_kind_says_how_it_is_eliminated(sample):
    _, _, model, _ = sample
    obs = model.observations
    for i in np.unique(obs.test_unit, return_index=True)[1]:
        action = model.elimination_action(obs.kind[i], obs.group[i], obs.point[i], obs.component[i])
        if obs.constraint[i]:
            assert action is None
        else:
            assert action in set(Action)


def test_constraint_rows_are_never_tested(sample):
    _, _, model, res = sample
    tests = testing.test_all(model, res, ScreenSettings(), include_inactive=True)
    tested = {int(i) for k in range(len(tests)) for i in tests.row(k).all_members}
    assert not tested & set(np.flatnonzero(model.observations.constraint).tolist())


def test_screening_the_sample_finds_its_blunder(sample, tmp_path):
    plugin, s, _, _ = sample
    sr = registry.screen(s.case, ScreenSettings(keep_runs=True))
    found = set()
    for e in sr.kept_out:
        found |= {(e.kind, e.group, e.point)} | {(a["kind"], a["group"], a["point"]) for a in e.ambiguous_with}
    assert s.blunders <= found, (s.blunders, [e.label for e in sr.kept_out])
    assert sr.exit_code == 1 and sr.runs[-1].significant == 0
    assert all(rec.tests is not None and len(rec.tests) > 0 for rec in sr.runs)
    if plugin.write is not None:          # the cleaned case in its own format, read back as cleaned
        out = registry.write_case(sr.final_case, tmp_path / "clean")
        again = registry.read_case(out)
        _, res = registry.adjust_case(again)
        assert res.sigma0 == pytest.approx(sr.final_result.sigma0, rel=1e-6)
