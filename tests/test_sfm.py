"""Structure from motion (COLMAP models): the adjustment and its statistics.

The solver's dense point-by-point path against the level factorisation, the gauge
(redundancy numbers and tests do not depend on which images hold it), planted outliers
found with COLMAP's noise, and the adjustment against pycolmap's bundle adjustment."""
import numpy as np
import pytest

from snoop import registry, solver
from snoop.adjustment import AdjustOptions, adjust
from snoop.errors import AdjustmentError
from snoop.models.sfm import SfMModel, matrix_quaternion, quaternion_matrix, rotation_and_left_jacobian
from snoop.screening import ScreenSettings
from snoop.synthetic.sfm import sfm_block

# one expensive module fixture: the module on one xdist worker (computed once)
pytestmark = pytest.mark.xdist_group("sfm")


@pytest.fixture(scope="module")
def block():
    return sfm_block(200, 3000, outlier_share=0.01, seed=4)     # 1 195 reduced unknowns: dense


@pytest.fixture(scope="module")
def adjusted(block):
    model = SfMModel(block.case)
    return model, adjust(model, block.case.sigma0)


def test_rotations_round_trip_and_left_jacobian():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    r = quaternion_matrix(q)
    assert np.allclose(r @ r.transpose(0, 2, 1), np.eye(3), atol=1e-14)
    assert np.allclose(matrix_quaternion(r), q, atol=1e-12)
    w = rng.normal(size=(20, 3)) * 0.7
    d = rng.normal(size=(20, 3)) * 1e-6
    rot, jl = rotation_and_left_jacobian(w)
    moved, _ = rotation_and_left_jacobian(w + d)
    turn, _ = rotation_and_left_jacobian(np.einsum("nij,nj->ni", jl, d))
    assert np.abs(moved - turn @ rot).max() < 1e-11


def test_dense_point_build_equals_the_level_factorisation(block, adjusted, monkeypatch):
    model, dense = adjusted
    assert isinstance(dense.normal_equations.factor, solver.DenseFactor)
    monkeypatch.setattr(solver, "DENSE_MAX", 0)        # the rule then keeps the level factorisation
    levels = adjust(model, block.case.sigma0)
    assert isinstance(levels.normal_equations.factor, solver.BlockTridiagonalFactor)
    assert np.abs(dense.x - levels.x).max() < 1e-9
    assert np.abs(dense.redundancy_numbers - levels.redundancy_numbers).max() < 1e-10
    assert np.abs(dense.normal_equations.qxx_diagonal() - levels.normal_equations.qxx_diagonal()).max() < 1e-10
    i = np.arange(0, 400, 2)
    assert np.abs(dense.normal_equations.hat_pairs(i, i + 1) - levels.normal_equations.hat_pairs(i, i + 1)).max() \
        < 1e-12


def test_the_point_by_point_schur_complement_is_the_sparse_products(adjusted):
    """S = N_rr - N_re N_ee^-1 N_er of the dense build (one W'V^-1W per point, summed into
    S by flat index) against the same matrix from scipy.sparse products of the weighted
    Jacobian's blocks."""
    import scipy.sparse as sp
    from snoop import schur
    from snoop.solver import invert_spd_blocks
    model, res = adjusted
    ne = res.normal_equations
    pattern = ne.factor.ordering.point_pattern
    p = np.asarray(res.weights, float)
    built = schur.build(pattern, res.jacobian, p, lambda v: invert_spd_blocks(v, lambda bad: []))
    s = built["schur"]
    a = res.jacobian.tocsc()
    pa = sp.diags(p) @ a
    a_e, a_r, pa_e, pa_r = a[:, ne.e], a[:, ne.r], pa[:, ne.e], pa[:, ne.r]
    from scipy.sparse.linalg import splu
    n_er = (pa_e.T @ a_r).toarray()
    y = splu((pa_e.T @ a_e).tocsc()).solve(n_er)                   # N_ee^-1 N_er (N_ee: 3 x 3 blocks)
    reference = (pa_r.T @ a_r).toarray() - n_er.T @ y
    assert np.abs(s - reference).max() < 1e-9 * np.abs(reference).max()


def test_redundancy_numbers_sum_to_the_redundancy(adjusted):
    model, res = adjusted
    assert res.redundancy == int(res.active.sum()) - len(model.parameters)
    assert res.redundancy_numbers[res.active].sum() == pytest.approx(res.redundancy, abs=1e-6)


def test_statistics_do_not_depend_on_the_gauge(block, adjusted):
    case = block.case
    tight = AdjustOptions(step_tolerance=1e-10)      # both to convergence: what differs is the gauge alone
    res = adjust(adjusted[0], case.sigma0, tight)
    other = SfMModel(_with_gauge(case, (7, 93)))
    assert other.gauge_images[:2] == (7, 93) and other.gauge_images != SfMModel(case).gauge_images
    res2 = adjust(other, case.sigma0, tight)
    assert abs(res2.vtpv - res.vtpv) < 1e-8 * res.vtpv
    assert np.abs(res2.v - res.v).max() < 1e-7
    assert np.abs(res2.redundancy_numbers - res.redundancy_numbers).max() < 1e-9
    w1, w2 = (r.v / (r.sigma0_prior * np.sqrt(r.qvv)) for r in (res, res2))
    assert np.abs(w1 - w2).max() < 1e-7
    # the points differ by a similarity transformation (the datum), not in their shape
    p1, p2 = (m.points(r.x) for m, r in ((adjusted[0], res), (other, res2)))
    d1 = np.linalg.norm(p1[1:] - p1[:-1], axis=1)
    d2 = np.linalg.norm(p2[1:] - p2[:-1], axis=1)
    assert np.abs(d1 / d2 - np.median(d1 / d2)).max() < 1e-6


def _with_gauge(case, images):
    import copy
    new = copy.copy(case)
    new.gauge_images = tuple(images)
    return new


def test_a_gauge_image_without_observations_is_refused(block):
    with pytest.raises(AdjustmentError, match="gauge"):
        SfMModel(_with_gauge(block.case, (1, 100_000)))


def test_planted_outliers_are_found_and_sigma0_is_the_noise():
    """COLMAP's setting of the issue: 0.5 px noise with a 1 px a priori sigma, 1 % of the
    observations displaced by 3-30 px: snoop's default test for SfM (tau) finds those of
    at least 5 px and eliminates no good observation."""
    block = sfm_block(40, 1500, outlier_share=0.01, noise_px=0.5, seed=11)
    case = block.case
    sr = registry.screen(case, ScreenSettings(test=None))
    assert sr.settings.test == "tau"
    removed = np.zeros(len(case.obs_xy), bool)
    for e in sr.kept_out:
        removed[case.observation_index(e.group, e.point)] = True
    big = block.displacement >= 5
    assert big.sum() >= 60
    assert removed[big].mean() >= 0.97
    assert removed[~block.outliers].sum() <= 0.001 * (~block.outliers).sum()
    assert sr.final_result.sigma0 == pytest.approx(0.5, rel=0.05)


def test_an_elimination_that_leaves_a_point_one_ray_drops_the_point(block):
    from snoop.problem import Action, Elimination
    case = block.case
    pid = int(case.point_ids[0])
    rays = np.flatnonzero(case.obs_point3d == pid)
    base = _with_gauge(case, ())
    base.removed = case.removed.copy()
    base.removed[rays[2:]] = True                                  # the point keeps two rays
    model = SfMModel(base)
    assert pid not in set(model.unusable_points.tolist())
    name = case.images[int(case.obs_image[rays[0]])].name
    e = Elimination("image-point", name, str(pid), "xy", Action.REMOVE)
    new, _ = base.apply(e)
    assert model.apply_edit(new, e) is None                       # a structure change: built again
    rebuilt = SfMModel(new)
    assert pid in set(rebuilt.unusable_points.tolist())
    assert any("fewer than two observations" in w for w in rebuilt.warnings)


def test_the_bundled_colmap_case_finds_its_planted_outliers():
    """cases/sfm-ring (README there): the 20 displaced observations, nothing else."""
    import re
    from pathlib import Path
    root = Path(__file__).resolve().parents[1] / "cases" / "sfm-ring"
    planted = {(int(i), int(p)) for i, p, _ in re.findall(r"\((\d+), (\d+), ([\d.]+)\)", (root / "README.md").read_text())}
    case = registry.read_case(root / "sparse" / "0")
    sr = registry.screen(case, ScreenSettings(test=None))       # the command line's default: the case's test
    ids = {im.name: i for i, im in case.images.items()}
    found = {(ids[e.group], int(e.point)) for e in sr.kept_out}
    assert len(planted) == 20 and found == planted
    assert sr.final_result.sigma0 == pytest.approx(0.5, rel=0.1)
    # the verdict line names the first ten and counts the rest; the record has all 20
    from snoop.screening.result import LISTED_LABELS
    record, labels = sr.verdict_record(), [e.label for e in sr.kept_out]
    assert record["eliminated"] == labels and LISTED_LABELS == 10
    assert record["text"].startswith("20 gross error(s) found and eliminated: " + ", ".join(labels[:10])
                                     + " and 10 more; final sigma0 ")
    assert labels[10] not in record["text"]


def test_a_defect_of_the_dense_system_names_its_unknowns():
    """FULL_OPENCV with all twelve parameters free (k4-k6 repeat k1-k3 to first order) in
    a block large enough for the dense factor: the rank check names the distortion
    parameters, from the rebuilt system (the factorisation overwrote its own)."""
    from snoop.errors import DatumDefect
    case = sfm_block(200, 3000, camera_model="FULL_OPENCV", seed=2).case
    case.held_params = ()
    model = SfMModel(case)
    with pytest.raises(DatumDefect) as err:
        adjust(model, case.sigma0)
    assert isinstance(err.value, DatumDefect) and "datum defect of rank 3" in str(err.value)
    named = set(err.value.parameters)
    assert {"camera 1 k4", "camera 1 k5", "camera 1 k6"} <= named
    assert not any(p.startswith("image ") for p in named)
