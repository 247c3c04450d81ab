"""The fast screening engine (weight edits on one persistent model, low-rank updates,
warm starts) against the exact reference loop (rebuild and re-adjust after every
edit): the same eliminations in the same order, and the clean solution's sigma0 and
every r_i, w and nabla within 1e-9.

Tolerances: sigma0 and r relative / absolute 1e-9; w relative to max(|w|, 1) and nabla
relative to max(|nabla|, sigma_i), for observations with r >= 1e-3 (below that w and
nabla are v / sqrt(r), v / r of an uncontrolled observation: rounding noise, not
numbers)."""
import collections
import dataclasses
from pathlib import Path

import numpy as np
import pytest

import snoop
from snoop.io.dgap import read_dgap_case
from snoop.screening import ScreenSettings
from snoop.screening.fast import FastEngine
from snoop.statistics import observation_statistics
from snoop.synthetic.aerial import displaced, make_aerial_block
from snoop.synthetic.planar import inject_blunders, make_planar_block, mdb_sizes

CASES = Path(__file__).resolve().parents[1] / "cases"
TOL = 1e-9


def screen_both(case, **kw):
    exact = snoop.screen(case, ScreenSettings(exact=True, **kw))
    fast = snoop.screen(case, ScreenSettings(exact=False, **kw))
    return exact, fast


def assert_same(exact, fast):
    key = lambda e: (e.label, e.action, e.run, e.reinstated, e.new_point)   # noqa: E731
    assert [key(e) for e in fast.eliminations] == [key(e) for e in exact.eliminations]
    assert len(fast.runs) == len(exact.runs)
    ra, rb = exact.final_result, fast.final_result
    assert rb.sigma0 == pytest.approx(ra.sigma0, rel=TOL)
    la, lb = _row_keys(ra), _row_keys(rb)
    assert sorted(la) == sorted(lb)
    where = {key: i for i, key in enumerate(lb)}
    ia = np.arange(len(la))
    ib = np.array([where[key] for key in la])
    sa, sb = observation_statistics(ra), observation_statistics(rb)
    np.testing.assert_allclose(sb.redundancy_numbers[ib], sa.redundancy_numbers[ia], rtol=0, atol=TOL)
    ok = sa.redundancy_numbers[ia] >= 1e-3
    # below 1e-9 of the value, the rounding of v = computed - observed itself: 16 ulps of
    # the larger of the two (a direction of 5e-7 rad computed from coordinates of 1e3 m
    # has v to about 1e-15 rad; both solutions agree to a few ulps of the coordinates)
    v_floor = 16 * np.finfo(float).eps * np.maximum(np.abs(ra.computed), np.abs(ra.observations.observed))[ia]
    with np.errstate(invalid="ignore", divide="ignore"):
        w_floor = v_floor / (ra.sigma0_prior * np.sqrt(np.abs(ra.qvv[ia])))
        nabla_floor = v_floor / np.maximum(sa.redundancy_numbers[ia], 1e-3)
    for name, floor, rounding in (("w", np.ones(len(ia)), w_floor), ("nabla", sa.sigma[ia], nabla_floor)):
        x, y = getattr(sa, name)[ia][ok], getattr(sb, name)[ib][ok]
        fin = np.isfinite(x)
        assert np.array_equal(fin, np.isfinite(y))
        scale = np.maximum(np.abs(x[fin]), floor[ok][fin])
        err = np.maximum(np.abs(x[fin] - y[fin]) - rounding[ok][fin], 0.0) / scale
        assert err.max(initial=0.0) <= TOL, (name, err.max())


def _row_keys(result) -> list:
    """One key per observation row: its label, component and occurrence (a model
    rebuilt from the edited case may list its rows in another order)."""
    seen = collections.Counter()
    keys = []
    obs = result.observations
    for i in range(len(result.v)):
        key = (obs.label(i), str(obs.component[i]))
        keys.append(key + (seen[key],))
        seen[key] += 1
    return keys


@pytest.fixture(scope="module")
def completed():
    return snoop.read_case(CASES / "schneider" / "completed")


@pytest.mark.parametrize("kw", [{}, {"strategy": "schneider"}, {"strategy": "danish"}, {"unit": "component"},
                                {"test": "tau"}, {"strategy": "schneider", "correlation_limit": 1.01,
                                                  "run_fraction": 0.0}],
                         ids=["iterative", "schneider", "danish", "component", "tau", "schneider-loose"])
def test_bundled_planar_case(completed, kw):
    assert_same(*screen_both(completed, **kw))


def test_published_and_dgap_cases():
    assert_same(*screen_both(snoop.read_case(CASES / "schneider")))
    assert_same(*screen_both(snoop.read_case(CASES / "dgap-schw-ack-dpe" / "test.cfg")))


@pytest.mark.parametrize("seed", range(3))
def test_synthetic_planar_blocks_with_several_blunders(seed):
    block = make_planar_block(4, 8, seed=seed)
    bad = inject_blunders(block, 4, mdb_sizes(block, 5.0), seed=seed, control_share=0.25)
    assert_same(*screen_both(bad.case))


def _aerial(seed, tmp_path, count=4, two_ray=False):
    blk = make_aerial_block(3, 8, seed=seed, directory=tmp_path / f"b{seed}")
    case = read_dgap_case(blk["cfg"])
    rays = collections.Counter(ip.point for ip in case.image_points)
    rng = np.random.default_rng(seed)
    ips = list(case.image_points)
    pool = [k for k, ip in enumerate(ips) if (rays[ip.point] == 2) == two_ray]
    for k in rng.choice(pool, count, replace=False):
        ips[k] = displaced(ips[k], rng, 8, 12)
    return dataclasses.replace(case, image_points=ips)


@pytest.mark.parametrize("seed", range(2))
def test_synthetic_bundle_blocks_with_several_blunders(seed, tmp_path):
    assert_same(*screen_both(_aerial(seed, tmp_path)))


def test_bundle_blunders_on_two_ray_points_change_the_structure(tmp_path):
    """A two-ray point that loses a ray has no unknowns any more: the fast engine
    builds the model again (warm) where the exact loop always does."""
    exact, fast = screen_both(_aerial(5, tmp_path, count=3, two_ray=True))
    assert_same(exact, fast)


def test_the_fast_engine_edits_in_place(completed):
    """Eliminations and re-tests cost solves, not factorisations: the base is
    factorised for the first adjustment and for the clean solution (one per clean
    solution of a reinstatement round), never per elimination."""
    engines = []
    original = FastEngine.__init__

    def spy(self, *args, **kwargs):
        original(self, *args, **kwargs)
        engines.append(self)

    FastEngine.__init__ = spy
    try:
        sr = snoop.screen(completed)
    finally:
        FastEngine.__init__ = original
    assert len(sr.kept_out) == 3
    assert engines[0].refactorisations == 2          # the first adjustment and the clean solution


def test_networks_with_several_blunders_and_correlated_vectors(tmp_path):
    """A direction/distance network with a distance and a direction error, and a GNSS
    network (full 3 x 3 covariances: block P) with two vector errors."""
    import re
    from snoop.data.network import GON
    from snoop.io.network import read_gama_case
    from snoop.synthetic.network import Blunder, direction_distance_network, gnss_network

    net = direction_distance_network(5, 4, seed=2, blunders=[Blunder("distance", "P7", "P8", 0.05),
                                                             Blunder("direction", "P12", "P13", 20e-4 * GON)])
    assert_same(*screen_both(read_gama_case(net.write(tmp_path / "dd.gkf"))))
    probe = gnss_network(12, seed=1)
    vecs = re.findall(r'<vec from="(G\d+)" to="(G\d+)"', probe.text)
    gnss = gnss_network(12, seed=1, blunders=[Blunder("vector", *vecs[3], (0.03, -0.025, 0.04)),
                                              Blunder("vector", *vecs[9], (-0.04, 0.03, 0.02))])
    exact, fast = screen_both(read_gama_case(gnss.write(tmp_path / "gnss.gkf")))
    assert fast.final_result.correlated and len(fast.kept_out) >= 2
    assert_same(exact, fast)


def test_an_edit_whose_refactorisation_fails_is_undone(tmp_path, monkeypatch):
    """When the refactorisation after an edit fails (a diverging Gauss-Newton, a datum
    defect the low-rank step did not see), the edit is undone: the engine is as before
    (its case, weights and solution), the loop records a refusal, and the next edit works."""
    from snoop.errors import AdjustmentError
    from snoop.problem import Elimination
    from snoop.registry import build_model
    case = _aerial(1, tmp_path)
    engine = FastEngine(case, build_model, None)
    computed0, active0 = engine.computed.copy(), engine.model.observations.active.copy()
    ip = case.image_points[10]
    original = FastEngine._after_edit

    def failing(self):
        raise AdjustmentError("adjustment diverges (planted)")

    monkeypatch.setattr(FastEngine, "_after_edit", failing)
    with pytest.raises(AdjustmentError):
        engine.eliminate(Elimination("image-point", ip.image, ip.point, "xy", "remove"))
    assert engine.case is case and np.array_equal(engine.model.observations.active, active0)
    sigma = engine.model.observations.sigma
    assert np.max(np.abs(engine.computed - computed0) / sigma) < 1e-3 and engine.base is not None   # re-converged
    monkeypatch.setattr(FastEngine, "_after_edit", original)
    engine.eliminate(Elimination("image-point", ip.image, ip.point, "xy", "remove"))
    assert engine.model.observations.active.sum() == active0.sum() - 2
    from snoop.screening.eliminate import try_eliminate  # the loop's view: a refusal, not a crash
    monkeypatch.setattr(FastEngine, "_after_edit", failing)
    from snoop.screening.testing import test_all
    settings = ScreenSettings().validate()
    tests = test_all(engine.model, engine.result, settings)
    unit = next(u for u in tests.active_significant() or [tests.row(0)])
    made, why = try_eliminate(engine, engine.result, tests, unit, 1, settings)
    assert made is None and "adjustment fails without it" in why


def _control_eliminations(engine):
    """Eliminations of every control point of the engine's case, as the loop prepares them."""
    from snoop.screening.eliminate import prepare_elimination
    from snoop.screening.testing import test_all
    settings = ScreenSettings().validate()
    tests = test_all(engine.model, engine.result, settings)
    units = [u for u in tests.rows(tests.active) if u.kind == "control"]
    return [prepare_elimination(engine.model, engine.result, tests, u, 1, settings)[0] for u in units]


def test_eliminations_that_cannot_be_made_together_are_made_one_by_one(completed):
    """All nine control points of Schneider's block at once would leave no datum: the
    joint edit changes nothing, and one by one the first seven are made and the last two
    refused (a part needs two), by both engines, with the same solution. (The fast
    engine once made the eighth in place: its low-rank step missed the model's datum
    rule.)"""
    from snoop.registry import build_model
    from snoop.screening.eliminate import make_eliminations
    from snoop.screening.engine import ExactEngine
    outcomes = []
    for engine_type in (ExactEngine, FastEngine):
        engine = engine_type(completed, build_model, None)
        elims = _control_eliminations(engine)
        assert len(elims) == 9
        x0 = engine.result.x.copy()
        assert engine.eliminate_together(elims) is None
        np.testing.assert_array_equal(engine.result.x, x0)                     # no change
        made = make_eliminations(engine, elims)
        assert [m is not None for _, m, _ in made] == [True] * 7 + [False] * 2
        assert all("needs at least 2 control points" in why for _, m, why in made if m is None)
        outcomes.append((engine.result.sigma0, engine.result.redundancy))
    assert outcomes[1][1] == outcomes[0][1]
    assert outcomes[1][0] == pytest.approx(outcomes[0][0], rel=TOL)


def test_eliminations_made_together_equal_the_same_made_one_by_one(completed):
    """Three control points in one rank-k step of the fast engine: the same solution and
    hat values as the exact loop's adjustment without them, and as three edits."""
    from snoop.registry import build_model
    from snoop.screening.engine import ExactEngine
    from snoop.screening.eliminate import make_eliminations
    results = []
    for engine_type, limit in ((ExactEngine, None), (FastEngine, None), (FastEngine, 1)):
        engine = engine_type(completed, build_model, None)
        elims = _control_eliminations(engine)[:3]
        if limit:
            for e in elims:
                assert make_eliminations(engine, [e])[0][1] is not None
        else:
            assert engine.eliminate_together(elims) is not None
        results.append(engine.result)
    for other in results[1:]:
        np.testing.assert_allclose(other.x, results[0].x, rtol=0, atol=1e-9 * np.abs(results[0].x).max())
        np.testing.assert_allclose(other.redundancy_numbers, results[0].redundancy_numbers, rtol=0, atol=TOL)
        assert other.sigma0 == pytest.approx(results[0].sigma0, rel=TOL)


def _scattered(tmp_path, seed=3, count=16):
    """An 84-image block with ``count`` scattered image blunders: enough significant
    units for the iterative strategy's bulk rule, a small share of the tested ones."""
    from snoop.synthetic.aerial import inject_image_blunders
    blk = make_aerial_block(6, 14, seed=seed, directory=tmp_path / f"scattered{seed}")
    return inject_image_blunders(read_dgap_case(blk["cfg"]), count, seed=seed)


def test_the_bulk_rule_takes_scattered_blunders_together(tmp_path):
    """Scattered blunders of one block, screened with the bulk rule and one per run: the
    same eliminations (fewer runs), the same clean solution; every blunder is found."""
    case, truth = _scattered(tmp_path, seed=4)
    bulk = snoop.screen(case)
    one = snoop.screen(case, ScreenSettings(bulk_from=0))
    assert max(len(r.eliminated) for r in bulk.runs) > 1
    assert all(len(r.eliminated) <= 1 for r in one.runs)
    assert len(bulk.runs) < len(one.runs) / 2
    key = lambda e: (str(e.kind), e.group, e.point, e.component)   # noqa: E731
    assert sorted(map(key, bulk.kept_out)) == sorted(map(key, one.kept_out))
    # every blunder found, as the point eliminated or one it cannot be told apart from
    # (another ray of a three-ray point, |rho| 1); nothing else
    for e in bulk.kept_out:
        named = {(e.group, e.point)} | {(a["group"], a["point"]) for a in e.ambiguous_with}
        assert len(named & truth) == 1
    assert len(bulk.kept_out) == len(truth)
    assert bulk.final_result.sigma0 == pytest.approx(one.final_result.sigma0, rel=TOL)


def test_bulk_runs_against_the_exact_loop(tmp_path):
    case, _ = _scattered(tmp_path, seed=5)
    exact, fast = screen_both(case)
    assert max(len(r.eliminated) for r in fast.runs) > 1
    assert_same(exact, fast)


def test_sixty_blunders_bulk_against_one_per_run(tmp_path):
    """60 blunders in a 128-image block: the first run eliminates dozens together, and
    the screening keeps out what one per run does, up to rays of one point that the data
    cannot tell apart (|rho| >= 0.95, named in each other's ambiguous_with)."""
    from snoop.synthetic.aerial import inject_image_blunders
    blk = make_aerial_block(8, 16, seed=2, directory=tmp_path / "sixty")
    case, truth = inject_image_blunders(read_dgap_case(blk["cfg"]), 60, seed=2)
    bulk = snoop.screen(case)
    one = snoop.screen(case, ScreenSettings(bulk_from=0))
    assert len(bulk.runs[0].eliminated) > 20
    assert len(bulk.runs) < len(one.runs) / 5
    key = lambda e: (e.group, e.point)                               # noqa: E731
    named = lambda e: {key(e)} | {(a["group"], a["point"]) for a in e.ambiguous_with}   # noqa: E731
    bulk_keys, one_keys = {key(e) for e in bulk.kept_out}, {key(e) for e in one.kept_out}
    assert len(bulk_keys) == len(one_keys)
    for e in bulk.kept_out:
        assert named(e) & one_keys
    for e in one.kept_out:
        assert named(e) & bulk_keys
    assert len(bulk_keys ^ one_keys) <= 4
    # a swapped ray leaves slightly other residuals than the one it stands for
    assert bulk.final_result.sigma0 == pytest.approx(one.final_result.sigma0, rel=1e-3)


@pytest.mark.parametrize("hat_chunk", [None, 3], ids=["whole", "chunks-of-3-rows"])
def test_the_low_rank_state_against_dense_normals(tmp_path, monkeypatch, hat_chunk):
    """After two bulk edits of a bundle block (the second's columns come from the first's
    kept base columns Y_R), the engine's solves, hat values and run correlations equal
    those of the dense normals N = A0' P A0 with the edited weights (A0 the base
    Jacobian, which the engine's statistics keep): the Woodbury state is the edited
    problem's, not an approximation of it."""
    from snoop.registry import build_model
    from snoop.screening.correlations import RunCorrelations
    from snoop.screening.eliminate import prepare_elimination
    from snoop.screening.testing import ranked, test_all
    from snoop.synthetic.aerial import inject_image_blunders
    blk = make_aerial_block(4, 8, seed=7, directory=tmp_path / "dense")
    case, _ = inject_image_blunders(read_dgap_case(blk["cfg"]), 12, seed=7)
    settings = ScreenSettings()
    engine = FastEngine(case, build_model, None)
    if hat_chunk:                # the hat update 3 rows at a time (edits of 8 rows): pairs straddle chunks
        import snoop.screening.lowrank as lowrank
        monkeypatch.setattr(lowrank, "HAT_CHUNK", 8 * hat_chunk)
    tests = test_all(engine.model, engine.result, settings)
    cands, points = [], set()
    for c in ranked(tests.active_significant()):          # one ray per point: no point loses its rays
        if c.kind == "image-point" and c.point not in points:
            cands.append(c)
            points.add(c.point)
    assert len(cands) >= 8
    elims = [prepare_elimination(engine.model, engine.result, tests, c, 1, settings)[0] for c in cands[:8]]
    for part in (elims[:4], elims[4:]):
        assert engine.eliminate_together(part) is not None
    assert engine.edited_rows.size >= 16 and engine.kept_blocks == 2 and engine.refactorisations == 1
    a0 = engine.jac.toarray()
    p = engine.weights().diagonal
    q = np.linalg.inv(a0.T @ (p[:, None] * a0))
    rng = np.random.default_rng(7)
    b = rng.standard_normal((a0.shape[1], 3))
    normals = engine.result.normal_equations                  # with the current weights
    np.testing.assert_allclose(normals.solve(b), q @ b, rtol=0, atol=1e-8 * np.abs(q @ b).max())
    h = np.einsum("ij,jk,ik->i", a0, q, a0)
    nominal = engine.result.nominal_weights
    np.testing.assert_allclose(nominal * normals.hat_diagonal(), nominal * h, rtol=0, atol=1e-9)    # 1 - r_i
    pi, pj = engine.pair_rows
    assert len(pi) > 100
    h_pairs = np.einsum("ij,jk,ik->i", a0[pi], q, a0[pj])
    np.testing.assert_allclose(np.sqrt(nominal[pi] * nominal[pj]) * normals.hat_pairs(pi, pj),
                               np.sqrt(nominal[pi] * nominal[pj]) * h_pairs, rtol=0, atol=1e-9)
    # the correlations of the next run's tests
    result = engine.result
    tests = test_all(engine.model, result, settings)
    act = result.active
    qvv = -(a0 @ q @ a0.T)
    qvv[np.diag_indices_from(qvv)] += np.where(act, 1.0 / result.nominal_weights, 0.0)
    d = np.sqrt(np.abs(np.diag(qvv)))
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.nan_to_num(qvv / np.outer(d, d))
    correlations = RunCorrelations(result, tests)
    units = ranked(tests.active_significant())[:3] or [tests.row(0), tests.row(1)]
    correlations.prefetch(units)
    members = [tests.row(k).all_members for k in range(len(tests))]
    # units with a member of r below 1e-3: their rho is rounding noise (as w in assert_same)
    r = 1.0 - nominal * h
    controlled = tests.active & np.array([r[m].min() >= 1e-3 for m in members])
    assert controlled.sum() > 0.5 * tests.active.sum()
    for u in units:
        expect = np.array([np.abs(rho[np.ix_(u.members, m)]).max() for m in members])
        got = correlations.unit_maxima(u)
        np.testing.assert_allclose(got[controlled], expect[controlled], rtol=0, atol=1e-9)
        for o in units:
            assert correlations.between(u.dominant_index, o.dominant_index) == \
                pytest.approx(rho[u.dominant_index, o.dominant_index], abs=1e-9)
    dominant = [u.dominant_index for u in units]
    np.testing.assert_allclose(correlations.among(dominant, dominant), rho[np.ix_(dominant, dominant)],
                               rtol=0, atol=1e-9)
    other = [int(i) for i in np.flatnonzero(act)[:2]]            # not watched: full columns
    np.testing.assert_allclose(correlations.among(dominant, other), rho[np.ix_(dominant, other)],
                               rtol=0, atol=1e-9)
    # a unit asked for later is prefetched on its own: its dominant joins the watched
    # set after the first units' signed rows were made
    later = next(tests.row(k) for k in range(len(tests))
                 if tests.active[k] and tests.row(k).dominant_index not in dominant)
    correlations.unit_maxima(later)
    both = dominant + [later.dominant_index]
    np.testing.assert_allclose(correlations.among(both, both), rho[np.ix_(both, both)], rtol=0, atol=1e-9)



def test_the_kept_columns_are_bounded_by_the_factor(tmp_path):
    """Y_R may hold at most as many numbers as the base factor: past that, the edit
    refactorises (once, at the polished solution) and Y_R starts empty. With a factor
    budget of a single edit, the second edit refactorises, and the engine's solution
    and hat values are still those of a fresh adjustment of the edited case."""
    from snoop.registry import build_model
    from snoop.screening.engine import ExactEngine
    from snoop.screening.eliminate import prepare_elimination
    from snoop.screening.testing import ranked, test_all
    from snoop.synthetic.aerial import inject_image_blunders
    blk = make_aerial_block(4, 8, seed=7, directory=tmp_path / "bounded")
    case, _ = inject_image_blunders(read_dgap_case(blk["cfg"]), 12, seed=7)
    settings = ScreenSettings()
    engine = FastEngine(case, build_model, None)
    tests = test_all(engine.model, engine.result, settings)
    cands, points = [], set()
    for c in ranked(tests.active_significant()):
        if c.kind == "image-point" and c.point not in points:
            cands.append(c)
            points.add(c.point)
    elims = [prepare_elimination(engine.model, engine.result, tests, c, 1, settings)[0] for c in cands[:8]]
    u_r = len(engine.base.normal_equations.r)
    engine.max_kept_entries = 8 * u_r                  # room for one edit of 8 rows
    assert engine.eliminate_together(elims[:4]) is not None
    assert engine.refactorisations == 1 and engine.kept_entries == 8 * u_r
    assert engine.eliminate_together(elims[4:]) is not None
    assert engine.refactorisations == 2 and engine.edited_rows.size == 0 and not engine.kept_blocks
    exact = ExactEngine(case, build_model, None)
    assert exact.eliminate_together(elims) is not None
    scale = np.abs(exact.result.x).max()
    np.testing.assert_allclose(engine.result.x, exact.result.x, rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose(engine.result.redundancy_numbers, exact.result.redundancy_numbers, rtol=0, atol=1e-6)


def test_one_percent_outliers_against_the_exact_loop(tmp_path):
    """A 300-image block with 1 % outliers (59): several bulk runs of dozens of
    eliminations, so the kept columns Y_R grow over several edits; the fast engine makes
    the same eliminations in the same order as the exact loop, with the same clean
    solution."""
    from snoop.synthetic.aerial import inject_image_blunders
    blk = make_aerial_block(10, 30, seed=1, directory=tmp_path / "one-percent")
    case = read_dgap_case(blk["cfg"])
    case, _ = inject_image_blunders(case, int(round(0.01 * len(case.image_points))), seed=1)
    exact, fast = screen_both(case)
    assert len(fast.runs) >= 4 and max(len(r.eliminated) for r in fast.runs) >= 20
    assert_same(exact, fast)


def test_a_pickled_base_result_carries_the_solver_alone(tmp_path):
    """The base result hands out its normal equations through the low-rank state's
    column cache (held by a weak reference, which does not pickle): its pickled copy
    solves with the solver alone, to the same numbers."""
    import pickle

    from snoop.registry import build_model, read_case
    from snoop.synthetic.network import levelling_network
    case = read_case(levelling_network(4, 4, seed=2).write(tmp_path / "level.gkf"))
    result = FastEngine(case, build_model, None).result
    copy = pickle.loads(pickle.dumps(result))
    rows = [0, 3]
    np.testing.assert_array_equal(copy.normal_equations.solve_rows(rows, copy.jacobian),
                                  result.normal_equations.solve_rows(rows, result.jacobian))
    np.testing.assert_array_equal(copy.x, result.x)
