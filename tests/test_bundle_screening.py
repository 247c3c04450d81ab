"""Data snooping on image points of synthetic aerial blocks (issue: bundle screening)."""
import collections
import dataclasses

import numpy as np

from snoop.cli import main
from snoop.registry import read_case, screen, write_case
from snoop.synthetic.aerial import displaced, make_aerial_block


def blundered_block(seed, tmp_path, count=3, lo=8.0, hi=12.0):
    """A 3 x 8 image block with ``count`` image blunders of lo..hi sigma (random
    direction) on points seen in at least 3 images. In a two-ray point the base
    direction is absorbed by the height (r near 0): no test can see an error there,
    and snoop reports such points as not checkable instead."""
    blk = make_aerial_block(3, 8, seed=seed, directory=tmp_path / f"b{seed}")
    case = read_case(blk["cfg"])
    rays = collections.Counter(ip.point for ip in case.image_points)
    rng = np.random.default_rng(seed)
    ips = list(case.image_points)
    pool = [k for k, ip in enumerate(ips) if rays[ip.point] >= 3]
    bad = set()
    for k in rng.choice(pool, count, replace=False):
        ips[k] = displaced(ips[k], rng, lo, hi)
        bad.add((ips[k].image, ips[k].point))
    return dataclasses.replace(case, image_points=ips), bad, blk


def located(sr, bad):
    found, wrong = set(), 0
    for e in sr.kept_out:
        keys = {(e.group, e.point)} | {(a["group"], a["point"]) for a in e.ambiguous_with}
        if keys & bad:
            found |= keys & bad
        else:
            wrong += 1
    return found, wrong


def test_image_blunders_of_8_sigma_and_more_are_found(tmp_path):
    found = wrong = total = eliminated = 0
    for seed in range(10):
        case, bad, _ = blundered_block(seed, tmp_path)
        sr = screen(case)
        f, w = located(sr, bad)
        found += len(f)
        wrong += w
        total += len(bad)
        eliminated += len(sr.kept_out)
        assert all(e.kind == "image-point" and e.action == "remove" for e in sr.kept_out)
    assert total == 30
    assert found / total >= 0.95, (found, total)
    assert wrong <= 0.05 * max(eliminated, 1), (wrong, eliminated)


def test_clean_aerial_blocks_lose_few_good_points(tmp_path):
    false = 0
    for seed in range(20, 30):
        blk = make_aerial_block(3, 8, seed=seed, directory=tmp_path / f"clean{seed}")
        sr = screen(read_case(blk["cfg"]))
        false += len(sr.kept_out)
        assert abs(sr.final_result.sigma0 / 5e-6 - 1) < 0.25
        assert all(e.ratio < 1.5 for e in sr.kept_out)     # only near misses
    assert false <= 2


def test_removed_image_point_stays_listed_with_its_discrepancy(tmp_path):
    case, bad, _ = blundered_block(3, tmp_path, count=1, lo=30, hi=30)
    sr = screen(case)
    (img, pt), = bad
    assert [(e.group, e.point) for e in sr.kept_out] == [(img, pt)]
    obs = sr.final_model.observations
    idx = np.flatnonzero((obs.kind == "image-point") & (obs.group == img) & (obs.point == pt))
    assert len(idx) == 2 and not obs.active[idx].any()
    # the discrepancy shows the whole error (30 sigma = 150 um), not a share of it
    assert np.hypot(*sr.final_result.v[idx]) > 120e-6
    rt = sr.retests[0]
    assert rt.significant and not rt.reinstated


def test_screen_cli_on_dgap_project_and_clean_out(tmp_path, capsys):
    case, bad, blk = blundered_block(5, tmp_path, count=1, lo=30, hi=30)
    # write the blundered case as a project, screen it from the command line
    src = tmp_path / "bad"
    write_case(case, src)
    cfg = next(src.glob("*.cfg"))
    out = tmp_path / "clean"
    code = main(["screen", str(cfg), "--clean-out", str(out), "--quiet"])
    assert code == 1
    cleaned = next(out.glob("*.cfg"))
    assert main(["screen", str(cleaned), "--quiet"]) == 0
