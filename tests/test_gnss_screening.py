"""Acceptance of GNSS/IMU-supported aerial triangulation (issue: seed 000 ch. 12) on
generated 3 x 8 image blocks over 10 seeds: GNSS positions (5 cm) and IMU attitudes
(0.003 gon) with a linear drift per strip in both, their correction polynomials per
strip, 4 corner control points; one GNSS blunder of 0.5-1.5 m (a cycle slip) and two
image blunders of 8-12 sigma per block.

GNSS-only blocks (no IMU) are in benchmarks/gnss_blocks.py: there the horizontal GNSS
coordinates have redundancy numbers of about 0.08 (the projection centre trades with
the tilt of a vertical image), below the default --min-redundancy 0.1."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from snoop.registry import adjust_case, read_case, screen
from snoop.output.bundle_results import correction_results
from snoop.statistics import global_test
from snoop.synthetic.aerial import inject_gnss_blunders, inject_image_blunders, make_aerial_block, make_gnss_block

# one expensive module fixture: the module on one xdist worker (computed once)
pytestmark = pytest.mark.xdist_group("gnss-screening")
SEEDS = range(10)
SIGMA_IMAGE = 5e-6


@pytest.fixture(scope="module")
def blocks(tmp_path_factory):
    d = tmp_path_factory.mktemp("gnss-accept")
    out = []
    for seed in SEEDS:
        blk = make_gnss_block(3, 8, seed=seed, directory=d / f"g{seed}", imu=True, attitude_offset_gon=0.005,
                              attitude_rate_gon_s=2e-5)
        case = read_case(blk["cfg"])
        bad, gnss_bad = inject_gnss_blunders(case, 1, seed)
        bad, image_bad = inject_image_blunders(bad, 2, seed)
        out.append({"seed": seed, "blk": blk, "case": case, "sr": screen(bad), "gnss": gnss_bad, "image": image_bad,
                    "dir": d})
    return out


def _classify(b):
    """(GNSS blunders put on their image, image blunders found, other eliminations)."""
    gnss = image = other = 0
    for e in b["sr"].kept_out:
        keys = {(e.group, e.point)} | {(a["group"], a["point"]) for a in e.ambiguous_with}
        if e.kind == "projection-centre" and e.group in b["gnss"]:
            gnss += 1
        elif e.kind == "image-point" and keys & b["image"]:
            image += 1
        else:
            other += 1
    return gnss, image, other


def test_drift_coefficients_are_recovered_within_their_sigmas(blocks):
    """Every coefficient (3 strips x 2 polynomials x 3 components x a0, a1 per block)
    against the generator's truth: |error| / sigma is N(0, 1)-like: at most 1 % beyond
    3 sigma, none beyond 4, RMS about 1 (sigmas neither too large nor too small)."""
    z = []
    for b in blocks:
        truth = b["blk"]["truth"]
        for r in correction_results(b["sr"].final_model, b["sr"].final_result):
            true = truth["position_drift" if r["kind"] == "position" else "attitude_drift"][r["id"]]
            z += list(((r["values"] - true) / r["sigmas"]).ravel())
    z = np.abs(np.array(z))
    assert len(z) == 10 * 36
    assert np.mean(z > 3) <= 0.01 and z.max() < 4, (np.sort(z)[-5:])
    assert 0.8 < np.sqrt(np.mean(z ** 2)) < 1.25


def test_sigma0_after_screening_is_the_a_priori_value(blocks):
    ratios = [b["sr"].final_result.sigma0 / SIGMA_IMAGE for b in blocks]
    assert all(abs(r - 1) < 0.1 for r in ratios), ratios
    assert all(b["sr"].runs[-1].global_test["passed"] for b in blocks)


def test_without_the_correction_polynomials_the_global_test_rejects(blocks):
    for b in blocks:
        case = dataclasses.replace(b["case"], position_corrections=[], attitude_corrections=[])
        _, res = adjust_case(case)
        gt = global_test(res.vtpv, res.sigma0_prior, res.redundancy, 0.05)
        assert not gt["passed"] and gt["statistic"] > 1.5 * gt["critical"], b["seed"]


def test_a_gnss_blunder_is_found_and_put_on_its_image(blocks):
    for b in blocks:
        pc = [e for e in b["sr"].kept_out if e.kind == "projection-centre"]
        assert [e.group for e in pc] == sorted(b["gnss"]), (b["seed"], [e.label for e in b["sr"].kept_out])
        assert pc[0].action == "weight-0"


def test_image_blunders_are_found_as_on_conventional_blocks(blocks):
    """The same image points and blunders on the conventional block of the seed (control
    along the edges, free EOs): GNSS/IMU blocks find as many."""
    found = conventional = total = 0
    for b in blocks:
        found += _classify(b)[1]
        total += len(b["image"])
        blk = make_aerial_block(3, 8, seed=b["seed"], directory=b["dir"] / f"c{b['seed']}")
        case, bad = inject_image_blunders(read_case(blk["cfg"]), 2, b["seed"])
        assert bad == b["image"]
        sr = screen(case)
        conventional += sum(1 for e in sr.kept_out
                            if {(e.group, e.point)} | {(a["group"], a["point"]) for a in e.ambiguous_with} & bad)
    assert total == 20
    assert found >= conventional - 1 and found >= 0.85 * total, (found, conventional)


def test_false_eliminations_stay_at_most_half_a_block(blocks):
    other = sum(_classify(b)[2] for b in blocks)
    assert other <= 0.5 * len(blocks), [e.label for b in blocks for e in b["sr"].kept_out]
