"""One decision procedure (issue 21): hypotheses must explain more than blunders in their
members, units the clean solution cannot test are judged in one step, and every test
statistic and critical value of a decision comes from one function
(``statistics.snooping_test``)."""
from __future__ import annotations

import ast
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import snoop
from snoop.io.dgap import read_dgap_case
from snoop.output.json import screening_document
from snoop.problem import HypothesisKind
from snoop.registry import plugin
from snoop.screening import ScreenSettings
from snoop.statistics import BMethod, CriticalValues, Statistic, TauVariant, snooping_test
from snoop.synthetic.aerial import inject_image_blunders, inject_image_pair_blunders, make_aerial_block
from snoop.synthetic.planar import inject_multi_blunders, make_planar_block, score

PACKAGE = Path(__file__).resolve().parents[1] / "snoop"


def _hypotheses(sr) -> list:
    return [e for e in sr.kept_out if e.kind == HypothesisKind.HYPOTHESIS]


# -- two blunders in one model or image are two blunders --------------------------------
def _opposite_pair(seed: int, mag: float = 2.81):
    """A 4 x 8 block with x errors of +mag and -mag (ground metres) on two points of one
    model: issue 21's model 304, whose deformation hypothesis (affinity, shear) beat
    the largest single test."""
    blk = make_planar_block(4, 8, seed=seed)
    ms = list(blk.case.measurements)
    rng = np.random.default_rng(seed)
    models = sorted({m.model for m in ms})
    mid = models[int(rng.integers(len(models)))]
    k1, k2 = rng.choice([k for k, m in enumerate(ms) if m.model == mid], 2, replace=False)
    blunders = []
    for k, sign in ((k1, 1.0), (k2, -1.0)):
        m = ms[k]
        a, b, _, _ = blk.similarity[m.model]
        det = a * a + b * b
        gx = sign * mag                                    # along ground X, in the model frame
        ms[k] = dataclasses.replace(m, x=m.x + a * gx / det, y=m.y - b * gx / det)
        blunders.append(("model-point", m.model, m.point, gx, 0.0))
    return blk.case.copy(measurements=ms, name=f"pair-{seed}"), blunders


@pytest.mark.parametrize("seed", [6, 0, 2])
def test_two_blunders_in_one_model_are_not_a_deformation(seed):
    """Seed 6 is the block where the old rule accommodated model 2007's deformation and
    then eliminated two good points in its place."""
    case, blunders = _opposite_pair(seed)
    sr = snoop.screen(case)
    assert not _hypotheses(sr), [e.label for e in sr.kept_out]
    off = snoop.screen(case, ScreenSettings(hypotheses=False))
    assert sorted(e.label for e in sr.kept_out) == sorted(e.label for e in off.kept_out)
    assert score(sr, blunders)["found"] == 2
    # the record says why: the b most suspicious members together explain it
    tested = [h for rec in sr.runs for h in rec.hypotheses if h.get("given_blunder")]
    if seed == 6:
        assert any(len(g["unit"].split(", ")) == 2 and g["explains_it"] for h in tested for g in h["given_blunder"])


@pytest.mark.parametrize("seed", [3, 11, 12, 29])
def test_multi_blunder_blocks_accept_no_hypothesis(seed):
    """5-6 blunders of 1-3 m with some pairs in one model: the defaults eliminate what
    --no-hypotheses eliminates and accept no hypothesis (seeds 12 and 29 accepted a
    deformation before)."""
    block = make_planar_block(4, 8, seed=seed)
    bad = inject_multi_blunders(block, 5 + seed % 2, lo=1.0, hi=3.0, seed=seed)
    sr = snoop.screen(bad.case)
    off = snoop.screen(bad.case, ScreenSettings(hypotheses=False))
    assert not _hypotheses(sr)
    assert sorted(e.label for e in sr.kept_out) == sorted(e.label for e in off.kept_out)


@pytest.mark.parametrize("seed", [0, 1])
def test_two_blunders_in_one_image_are_not_a_shift(seed, tmp_path):
    blk = make_aerial_block(3, 8, seed=seed, directory=tmp_path / "b")
    case, bad = inject_image_pair_blunders(read_dgap_case(blk["cfg"]), 4, seed=seed, lo=13.0, hi=20.0)
    sr = snoop.screen(case)
    assert not _hypotheses(sr), [e.label for e in sr.kept_out]
    assert {(e.group, e.point) for e in sr.kept_out} == bad


# -- the put-back judgement -------------------------------------------------------------
def _two_ray_block(tmp_path, shape, seed):
    blk = make_aerial_block(*shape, seed=seed, directory=tmp_path / f"b{seed}")
    case = read_dgap_case(blk["cfg"])
    count = max(4, int(round(0.02 * len(case.image_points))))
    return inject_image_blunders(case, count, seed=seed, min_rays=2)


@pytest.mark.parametrize("shape, seed", [((3, 8), 0), ((3, 8), 2), ((4, 10), 3)])
def test_the_judgement_gives_the_one_point_per_round_result_in_fewer_runs(shape, seed, tmp_path):
    """Outliers on two-ray points: a ray taken out leaves a point the clean solution
    cannot test. Judged in one step, the result is that of putting them back one point
    per round and screening again, in fewer runs; every judgement is recorded."""
    case, _ = _two_ray_block(tmp_path, shape, seed)
    sr = snoop.screen(case)
    ref = snoop.screen(case, ScreenSettings(judge_untestable=False))
    assert sorted(e.label for e in sr.kept_out) == sorted(e.label for e in ref.kept_out)
    assert sr.final_result.sigma0 == pytest.approx(ref.final_result.sigma0, rel=1e-9)
    assert sr.judgements and len(sr.runs) < len(ref.runs)
    assert not ref.judgements
    for j in sr.judgements:
        assert j.elimination in sr.eliminations
        assert j.back == j.elimination.reinstated          # back: put back; out: stays out for good
        if not j.back:
            assert j.unit is not None and j.unit.significant and j.elimination.final
    doc = json.loads(json.dumps(screening_document(sr, plugin(sr.model_type).presenter)))
    assert [j["label"] for j in doc["judgements"]] == [j.elimination.label for j in sr.judgements]
    assert {j["back"] for j in doc["judgements"]} == {j.back for j in sr.judgements}


def test_a_judged_unit_that_a_larger_neighbour_explains_is_left_to_the_loop():
    """Schneider's completed block, danish strategy, one coordinate per unit: control
    129 x cannot be tested in the clean solution; put back, its test (ratio 5.1) is
    beaten by control 206 x's (6.5), which it correlates with. It stays back and the
    loop eliminates 206 x, as the one-point-per-round loop does."""
    case = snoop.read_case(Path(__file__).resolve().parents[1] / "cases" / "schneider" / "completed")
    settings = dict(strategy="danish", unit="component")
    sr = snoop.screen(case, ScreenSettings(**settings))
    ref = snoop.screen(case, ScreenSettings(judge_untestable=False, **settings))
    assert [(e.label, e.run, e.reinstated) for e in sr.eliminations] == \
        [(e.label, e.run, e.reinstated) for e in ref.eliminations]
    judged = {j.elimination.label: j for j in sr.judgements}
    assert judged["control 129 x"].back and judged["control 129 x"].unit.significant


def test_the_judgement_is_the_same_with_the_exact_engine(tmp_path):
    case, _ = _two_ray_block(tmp_path, (3, 8), 2)
    fast, exact = snoop.screen(case), snoop.screen(case, ScreenSettings(exact=True))
    assert [(e.label, e.run, e.reinstated) for e in fast.eliminations] == \
        [(e.label, e.run, e.reinstated) for e in exact.eliminations]
    assert [j.record()["back"] for j in fast.judgements] == [j.record()["back"] for j in exact.judgements]
    assert fast.final_result.sigma0 == pytest.approx(exact.final_result.sigma0, rel=1e-9)


# -- one statistic, one critical value ------------------------------------------------
FORBIDDEN_CALLS = {"critical_w", "critical_f", "critical_tau", "tau_critical", "normal_critical", "sidak"}


def _decision_modules():
    return sorted((PACKAGE / "screening").glob("*.py"))


@pytest.mark.parametrize("path", _decision_modules(), ids=lambda p: p.name)
def test_decisions_take_statistics_and_critical_values_from_the_one_function(path):
    """No decision module computes a critical value, divides by sigma0^2 or uses
    scipy.stats itself: a copy of the w/tau computation fails here."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            if name in FORBIDDEN_CALLS:
                found.append(f"{name}() line {node.lineno}")
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            mods = [a.name for a in node.names] + ([node.module] if isinstance(node, ast.ImportFrom) else [])
            names = [a.name for a in node.names]
            if any(m and m.startswith("scipy.stats") for m in mods) or \
                    (isinstance(node, ast.ImportFrom) and node.module == "scipy" and "stats" in names):
                found.append(f"scipy.stats line {node.lineno}")
            if isinstance(node, ast.ImportFrom) and node.module == "snoop.statistics":
                found += [f"import {n} line {node.lineno}" for n in names if n in FORBIDDEN_CALLS]
        elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            if isinstance(node.left, ast.Attribute) and node.left.attr == "sigma0_prior":
                found.append(f"sigma0_prior ** line {node.lineno}")
    assert not found, f"{path.name}: " + ", ".join(found)


def test_the_tau_variants_are_the_f_tests_of_an_independent_regression():
    """EXTERNAL: the F test of b bias parameters added to the model (statsmodels' OLS
    f_test of dummy columns); LEAVE_OUT: the discrepancies of observations left out,
    against the a posteriori sigma0 of the fit without them; INTERNAL: Pope's tau.
    Critical values: scipy's quantiles at the run's level."""
    import statsmodels.api as sm
    rng = np.random.default_rng(3)
    n, u = 40, 3
    a = rng.normal(size=(n, u))
    y = a @ rng.normal(size=u) + 0.2 * rng.normal(size=n)
    y[[5, 6]] += [1.0, -0.7]
    levels = CriticalValues(BMethod(), 0.05, 20)
    fit = sm.OLS(y, a).fit()
    v = fit.fittedvalues - y
    vtpv = float(v @ v)
    f = n - u
    hat = a @ np.linalg.solve(a.T @ a, a.T)
    qvv = np.eye(n) - hat
    rows = [5, 6]
    quad = float(v[rows] @ np.linalg.solve(qvv[np.ix_(rows, rows)], v[rows]))
    # EXTERNAL: two dummy columns for rows 5 and 6
    e = np.zeros((n, 2))
    e[5, 0] = e[6, 1] = 1.0
    aug = sm.OLS(y, np.hstack([a, e])).fit()
    want = aug.f_test(np.hstack([np.zeros((2, u)), np.eye(2)])).fvalue
    stat, crit = snooping_test(quad, 2, Statistic.TAU, levels, sigma0_prior=0.2, vtpv=vtpv, redundancy=f,
                               variant=TauVariant.EXTERNAL)
    assert stat ** 2 == pytest.approx(float(np.squeeze(want)), rel=1e-9)
    assert crit == pytest.approx(np.sqrt(stats.f.isf(levels.level(2), 2, f - 2)), rel=1e-12)
    # LEAVE_OUT: rows 5 and 6 out of the fit, their discrepancies against it
    keep = np.setdiff1d(np.arange(n), rows)
    out = sm.OLS(y[keep], a[keep]).fit()
    d = a[rows] @ out.params - y[rows]
    k = np.eye(2) + a[rows] @ np.linalg.inv(a[keep].T @ a[keep]) @ a[rows].T
    q_out = float(d @ np.linalg.solve(k, d))
    stat, crit = snooping_test(q_out, 2, Statistic.TAU, levels, sigma0_prior=0.2, vtpv=float(out.ssr),
                               redundancy=f - 2, variant=TauVariant.LEAVE_OUT)
    assert stat ** 2 == pytest.approx(q_out / 2 / out.scale, rel=1e-12)
    assert stat ** 2 == pytest.approx(float(np.squeeze(want)), rel=1e-9)      # the same test, seen from outside
    assert crit == pytest.approx(np.sqrt(stats.f.isf(levels.level(2), 2, f - 2)), rel=1e-12)
    # INTERNAL: Pope's tau of one residual; W: Baarda's w
    stat, crit = snooping_test(v[5] ** 2 / qvv[5, 5], 1, Statistic.TAU, levels, sigma0_prior=0.2, vtpv=vtpv,
                               redundancy=f, variant=TauVariant.INTERNAL)
    assert stat == pytest.approx(abs(v[5]) / np.sqrt(vtpv / f * qvv[5, 5]), rel=1e-12)
    t = stats.t.isf(levels.alpha / 2, f - 1)
    assert crit == pytest.approx(np.sqrt(f) * t / np.sqrt(f - 1 + t * t), rel=1e-12)
    stat, crit = snooping_test(quad, 2, Statistic.W, levels, sigma0_prior=0.2)
    assert stat == pytest.approx(np.sqrt(quad / 2 / 0.04), rel=1e-12)
    assert crit == pytest.approx(np.sqrt(stats.chi2.isf(levels.level(2), 2) / 2), rel=1e-12)
