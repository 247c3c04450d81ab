"""The multi-blunder generators of issue 21: several blunders in one model or image."""
from __future__ import annotations

import collections
import copy

import numpy as np
import pytest

from snoop.synthetic.planar import (blunder_mdb_factors, inject_multi_blunders, make_planar_block, mdb_sizes,
                                    score)


@pytest.fixture(scope="module")
def block():
    return make_planar_block(4, 8, seed=5)


@pytest.fixture(scope="module")
def aerial(tmp_path_factory):
    from snoop.io.dgap import read_dgap_case
    from snoop.synthetic.aerial import make_aerial_block

    blk = make_aerial_block(3, 8, seed=2, directory=tmp_path_factory.mktemp("aerial"))
    return read_dgap_case(blk["cfg"])


def _pairs(blunders):
    models = collections.Counter(b[1] for b in blunders if b[0] == "model-point")
    return {m for m, n in models.items() if n == 2}, models


@pytest.mark.parametrize("count", [1, 5, 6, 10])
def test_multi_blunders_count_pairs_and_distinct_points(block, count):
    bad = inject_multi_blunders(block, count, seed=count, pair_share=0.4)
    assert len(bad.blunders) == count
    points = [b[2] for b in bad.blunders]
    assert len(set(points)) == count                       # every error on its own point
    pairs, models = _pairs(bad.blunders)
    assert len(pairs) == min(round(0.4 * count / 2), count // 2)
    assert max(models.values()) <= 2                        # only the pairs share a model
    for m in pairs:                                         # two different points of one model
        two = [b for b in bad.blunders if b[1] == m]
        assert two[0][2] != two[1][2]
        assert {(m, b[2]) for b in two} <= {(x.model, x.point) for x in block.case.measurements}


def test_multi_blunders_magnitudes_and_frame(block):
    lo, hi = 1.0, 3.0
    bad = inject_multi_blunders(block, 12, lo, hi, seed=3, pair_share=1.0, opposite_share=0.5)
    before = {(m.model, m.point): m for m in block.case.measurements}
    after = {(m.model, m.point): m for m in bad.case.measurements}
    hit = {(b[1], b[2]) for b in bad.blunders}
    for kind, model, point, gx, gy in bad.blunders:
        assert lo - 1e-9 <= np.hypot(gx, gy) <= hi + 1e-9
        m0, m1 = before[(model, point)], after[(model, point)]
        a, b, _, _ = block.similarity[model]                # the error is in the model frame
        ex, ey = m1.x - m0.x, m1.y - m0.y
        assert np.allclose([a * ex - b * ey, b * ex + a * ey], [gx, gy], atol=1e-6)
    assert all(before[k] == after[k] for k in before if k not in hit)
    # opposite pairs: one magnitude, +e and -e along one model axis (as model 304 of issue 21)
    pairs, _ = _pairs(bad.blunders)
    opposite = [m for m in pairs if np.allclose(*[np.array(b[3:]) * s for b, s in
                                                 zip([x for x in bad.blunders if x[1] == m], (1, -1))])]
    assert 0 < len(opposite) < len(pairs)
    for m in opposite:
        k1, k2 = [(x[1], x[2]) for x in bad.blunders if x[1] == m]
        d1 = (after[k1].x - before[k1].x, after[k1].y - before[k1].y)
        assert min(abs(d1[0]), abs(d1[1])) < 1e-12          # along the model's x or y axis


def test_multi_blunders_control_share(block):
    bad = inject_multi_blunders(block, 6, seed=1, pair_share=0.4, control_share=1.0)
    kinds = collections.Counter(b[0] for b in bad.blunders)
    assert kinds == {"model-point": 2, "control": 4}
    ctrl0 = {c.point: c for c in block.case.control}
    for kind, _, point, dx, dy in bad.blunders:
        if kind == "control":
            c = next(c for c in bad.case.control if c.point == point)
            assert np.allclose([c.X - ctrl0[point].X, c.Y - ctrl0[point].Y], [dx, dy])
            assert 1.0 <= np.hypot(dx, dy) <= 3.0


def test_multi_blunders_deterministic_and_input_untouched(block):
    ms0, ctrl0 = copy.deepcopy(block.case.measurements), copy.deepcopy(block.case.control)
    a = inject_multi_blunders(block, 6, seed=11)
    b = inject_multi_blunders(block, 6, seed=11)
    c = inject_multi_blunders(block, 6, seed=12)
    assert a.blunders == b.blunders and a.case.measurements == b.case.measurements
    assert a.blunders != c.blunders
    assert block.case.measurements == ms0 and block.case.control == ctrl0 and block.blunders == []


def test_multi_blunders_scored_and_mdb_factors(block):
    bad = inject_multi_blunders(block, 5, seed=2)
    f = blunder_mdb_factors(block, bad)
    assert len(f) == 5 and all(v > 0 for v in f)
    assert f == blunder_mdb_factors(block, bad.blunders)
    # the factor is the length over the MDB that mdb_sizes uses: size(kind, k) at factor 1
    size = mdb_sizes(block, 1.0)
    index = {(m.model, m.point): k for k, m in enumerate(block.case.measurements)}
    for (kind, model, point, gx, gy), v in zip(bad.blunders, f):
        assert np.isclose(np.hypot(gx, gy) / size(kind, index[(model, point)]), v)

    class Nothing:
        kept_out = []
    sc = score(Nothing(), bad.blunders)
    assert sc["blunders"] == 5 and sc["found"] == 0 and len(sc["missed"]) == 5


def test_image_pair_blunders(aerial):
    from snoop.synthetic.aerial import image_blunder_mdb_factors, inject_image_pair_blunders

    ips0 = list(aerial.image_points)
    rays = collections.Counter(ip.point for ip in ips0)
    case, bad = inject_image_pair_blunders(aerial, 6, seed=4, lo=8.0, hi=12.0)
    assert len(bad) == 6
    images = collections.Counter(im for im, _ in bad)
    assert sorted(images.values()) == [2, 2, 2]             # pairs, each in its own image
    assert len({p for _, p in bad}) == 6                    # distinct points
    assert all(rays[p] >= 3 for _, p in bad)
    before = {(ip.image, ip.point): ip for ip in ips0}
    for ip in case.image_points:
        ref = before[(ip.image, ip.point)]
        d = np.hypot(ip.x - ref.x, ip.y - ref.y)
        if (ip.image, ip.point) in bad:
            assert 8.0 * ref.sx - 1e-15 <= d <= 12.0 * ref.sx + 1e-15
            assert np.isclose((ip.raw[0] - ref.raw[0]) * ip.scale, ip.x - ref.x)
        else:
            assert ip == ref
    assert aerial.image_points == ips0                      # the input is not modified
    again, bad2 = inject_image_pair_blunders(aerial, 6, seed=4)
    assert bad2 == bad and again.image_points == case.image_points
    assert inject_image_pair_blunders(aerial, 6, seed=5)[1] != bad
    with pytest.raises(ValueError):
        inject_image_pair_blunders(aerial, 3)
    f = image_blunder_mdb_factors(aerial, case, bad)
    assert set(f) == bad and all(0.5 < v < 3 for v in f.values())
