"""Systematic errors as hypotheses: planted in synthetic blocks, named by the loop
(kind ``hypothesis``, its members, its estimate), accommodated instead of removed
observation by observation; and single blunders still win where they explain as much."""
import collections
import dataclasses

import numpy as np
import pytest

import snoop
from snoop.data.bundle import ObjectPoint
from snoop.io.dgap import read_dgap_case
from snoop.screening import ScreenSettings
from snoop.synthetic.aerial import inject_image_blunders, make_aerial_block
from snoop.synthetic.planar import inject_blunders, make_planar_block, mdb_sizes


def marks_shift_block(seed, tmp_path, shift=(-5.0, 2.0), marks=6):
    """A 3 x 8 aerial block whose ``marks`` points in one image were measured by hand
    ("manual" marks) with a common offset of ``shift`` sigmas."""
    blk = make_aerial_block(3, 8, seed=seed, directory=tmp_path / f"b{seed}")
    case = read_dgap_case(blk["cfg"])
    rays = collections.Counter(ip.point for ip in case.image_points)
    rng = np.random.default_rng(seed)
    images = sorted({ip.image for ip in case.image_points})
    image = images[len(images) // 2]
    mine = [k for k, ip in enumerate(case.image_points) if ip.image == image and rays[ip.point] >= 3]
    chosen = set(rng.choice(mine, marks, replace=False).tolist())
    ips = []
    for k, ip in enumerate(case.image_points):
        if k in chosen:
            dx, dy = shift[0] * ip.sx, shift[1] * ip.sy
            raw = (ip.raw[0] + dx / ip.scale, ip.raw[1] + dy / ip.scale) + tuple(ip.raw[2:])
            ip = dataclasses.replace(ip, x=ip.x + dx, y=ip.y + dy, raw=raw, mark_class="manual")
        ips.append(ip)
    return dataclasses.replace(case, image_points=ips), image, np.array(shift) * case.image_points[0].sx


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_shift_of_the_manual_marks_of_one_image_is_named_not_removed(seed, tmp_path):
    case, image, shift = marks_shift_block(seed, tmp_path)
    sr = snoop.screen(case)
    hyps = [e for e in sr.kept_out if e.kind == "hypothesis"]
    assert [e.point for e in hyps] == [f"manual marks in image {image}"], [e.label for e in sr.kept_out]
    h = hyps[0].hypothesis
    est, sig = np.array(h.estimate), np.array(h.sigma)
    assert np.all(np.abs(est - shift) <= 3 * sig), (est, shift, sig)
    assert h.observations == 12 and h.parameters == ["dx", "dy"]
    # the marks themselves are not removed one by one
    assert not [e for e in sr.kept_out if e.kind == "image-point" and e.group == image]
    assert sr.runs[-1].significant == 0


@pytest.mark.parametrize("seed", [4, 5])
def test_a_displaced_fixed_control_point_is_freed(seed, tmp_path):
    """A tie point seen in five or more images made a fixed control point with given
    coordinates 0.25 m off (2.5 image sigmas per ray at scale 1:10 000): named as a
    whole (kind control-point, freed), with the displacement as its estimate, instead of
    its rays removed one by one."""
    blk = make_aerial_block(3, 8, seed=seed, directory=tmp_path / "b")
    case = read_dgap_case(blk["cfg"])
    rays = collections.Counter(ip.point for ip in case.image_points)
    p = max(sorted(set(rays) - set(case.points)), key=lambda q: rays[q])
    assert rays[p] >= 5
    delta = np.array([0.25, -0.15, 0.0])
    points = dict(case.points)
    points[p] = ObjectPoint(p, blk["truth"]["points"][p] + delta, np.full(3, 1e-31))
    sr = snoop.screen(dataclasses.replace(case, points=points))
    hyps = [e for e in sr.kept_out if e.kind == "hypothesis"]
    assert [e.point for e in hyps] == [f"control point {p}"], [e.label for e in sr.kept_out]
    h = hyps[0].hypothesis
    est, sig = np.array(h.estimate), np.array(h.sigma)
    assert h.parameters == ["X", "Y", "Z"] and h.observations == rays[p] * 2
    assert np.all(np.abs(est + delta) <= 3 * sig), (est, delta, sig)     # the correction of the given coordinates
    assert not [e for e in sr.kept_out if e.kind == "image-point" and e.point == p]
    assert sr.runs[-1].significant == 0


def test_a_deformed_model_of_a_planar_block_is_named(tmp_path):
    """One model of a 4 x 8 block measured with an affinity of 2e-3 (up to 0.6 m at
    its edges, sigma 0.1 m): the model as a whole, not its points one by one."""
    block = make_planar_block(4, 8, seed=6)
    target = block.case.model_ids[13]
    ms = block.case.measurements
    own = [m for m in ms if m.model == target]
    cx, cy = np.mean([m.x for m in own]), np.mean([m.y for m in own])
    e1 = 2e-3
    deformed = [dataclasses.replace(m, x=m.x + e1 * (m.x - cx), y=m.y - e1 * (m.y - cy)) if m.model == target else m
                for m in ms]
    sr = snoop.screen(block.case.copy(measurements=deformed))
    hyps = [e for e in sr.kept_out if e.kind == "hypothesis"]
    assert [e.point for e in hyps] == [f"model {target}"], [e.label for e in sr.kept_out]
    est, sig = np.array(hyps[0].hypothesis.estimate), np.array(hyps[0].hypothesis.sigma)
    assert abs(est[0] - e1) <= 3 * sig[0] and abs(est[1]) <= 3 * sig[1]
    assert len(sr.kept_out) <= 2


@pytest.mark.parametrize("seed", range(5))
def test_single_blunders_still_win(seed):
    """Blunders of 3 to 6 MDB: no hypothesis is accepted, the same eliminations as with
    hypotheses switched off."""
    block = make_planar_block(4, 8, seed=seed)
    bad = inject_blunders(block, 3, mdb_sizes(block, 5.0), seed=seed, control_share=0.2)
    on = snoop.screen(bad.case)
    off = snoop.screen(bad.case, ScreenSettings(hypotheses=False))
    assert [e.label for e in on.eliminations] == [e.label for e in off.eliminations]
    assert not [e for e in on.eliminations if e.kind == "hypothesis"]


@pytest.mark.parametrize("seed", range(3))
def test_single_image_blunders_still_win_in_a_bundle_block(seed, tmp_path):
    """Aerial block, four blunders of 8 to 12 sigma: the same eliminations with and
    without hypotheses, no hypothesis accepted."""
    blk = make_aerial_block(3, 8, seed=seed, directory=tmp_path / "b")
    case, bad = inject_image_blunders(read_dgap_case(blk["cfg"]), 4, seed=seed)
    on = snoop.screen(case)
    off = snoop.screen(case, ScreenSettings(hypotheses=False))
    assert [e.label for e in on.eliminations] == [e.label for e in off.eliminations]
    assert not [e for e in on.eliminations if e.kind == "hypothesis"]
    assert len({(e.group, e.point) for e in on.kept_out} & bad) >= 3


def test_the_clean_re_test_of_a_hypothesis_is_its_acceptance_test(tmp_path):
    """Accepted alone, a hypothesis' re-test in the clean solution (nabla' Q^-1 nabla)
    is the generalised test that accepted it (u' G^-1 u in the solution without it):
    the same statistic, up to the Gauss-Newton linearisation."""
    case, image, shift = marks_shift_block(1, tmp_path)
    sr = snoop.screen(case)
    (e,) = sr.kept_out
    (rt,) = sr.retests
    assert rt.unit.kind == "hypothesis" and rt.unit.significant
    assert rt.unit.statistic == pytest.approx(e.statistic, rel=1e-4)
    assert np.allclose(e.hypothesis.estimate, e.hypothesis.estimate_when_accepted, rtol=1e-3)


def test_the_json_and_the_listing_name_the_hypothesis(tmp_path):
    from snoop.output.json import screening_document
    from snoop.registry import presenter_for
    case, image, shift = marks_shift_block(2, tmp_path)
    sr = snoop.screen(case)
    doc = screening_document(sr, presenter_for(sr.model_type))
    (rec,) = doc["eliminations"]
    assert rec["kind"] == "hypothesis" and rec["action"] == "accommodate" and rec["group"] == "marks-shift"
    assert rec["hypothesis"]["parameters"] == ["dx", "dy"] and len(rec["hypothesis"]["members"]) == 12
    (fh,) = doc["final"]["hypotheses"]
    assert fh["label"] == f"manual marks in image {image}" and fh["significant"] is True
    assert fh["estimate"] == pytest.approx(rec["hypothesis"]["estimate"])
    assert any(h["label"] == fh["label"] for h in doc["runs"][0]["hypotheses"])
    text = sr.summary() if hasattr(sr, "summary") else ""
    from io import StringIO

    from rich.console import Console

    from snoop.output.history import print_screening
    buf = StringIO()
    print_screening(sr, Console(file=buf, width=250))
    out = buf.getvalue()
    assert "systematic errors accommodated" in out and f"manual marks in image {image}" in out
    assert text


def test_the_cleaned_bundle_case_has_the_offset_taken_out(tmp_path):
    """--clean-out: the marks corrected by the estimated offset (in the file's numbers
    too), and the cleaned case screens clean; the input stays as it was."""
    from snoop.registry import write_case
    case, image, shift = marks_shift_block(0, tmp_path)
    sr = snoop.screen(case)
    (e,) = sr.kept_out
    est = np.array(e.hypothesis.estimate)
    out = write_case(sr.cleaned_case, tmp_path / "clean")
    back = read_dgap_case(out)
    truth = read_dgap_case(tmp_path / "b0" / "block.cfg")      # the block before the planted offset
    mine = {(ip.image, ip.point): ip for ip in case.image_points if ip.mark_class == "manual"}
    for ip, orig in zip(back.image_points, truth.image_points):
        if (ip.image, ip.point) in mine:
            assert ip.x == pytest.approx(mine[ip.image, ip.point].x - est[0], abs=1e-12)
            assert ip.y == pytest.approx(mine[ip.image, ip.point].y - est[1], abs=1e-12)
            assert abs(ip.x - orig.x) < 3 * e.hypothesis.sigma[0] + 1e-12
        else:
            assert (ip.x, ip.y) == pytest.approx((orig.x, orig.y), abs=1e-12)
    again = snoop.screen(back)
    assert not again.kept_out


def test_the_cleaned_case_frees_the_control_point_and_corrects_the_model(tmp_path):
    blk = make_aerial_block(3, 8, seed=5, directory=tmp_path / "b")
    case = read_dgap_case(blk["cfg"])
    rays = collections.Counter(ip.point for ip in case.image_points)
    p = max(sorted(set(rays) - set(case.points)), key=lambda q: rays[q])
    points = dict(case.points)
    points[p] = ObjectPoint(p, blk["truth"]["points"][p] + np.array([0.25, -0.15, 0.0]), np.full(3, 1e-31))
    sr = snoop.screen(dataclasses.replace(case, points=points))
    assert sr.cleaned_case.check_components[p] == {0, 1, 2}
    assert not snoop.screen(sr.cleaned_case).kept_out

    block = make_planar_block(4, 8, seed=6)
    target = block.case.model_ids[13]
    own = [m for m in block.case.measurements if m.model == target]
    cx, cy = np.mean([m.x for m in own]), np.mean([m.y for m in own])
    deformed = [dataclasses.replace(m, x=m.x + 2e-3 * (m.x - cx), y=m.y - 2e-3 * (m.y - cy))
                if m.model == target else m for m in block.case.measurements]
    sr = snoop.screen(block.case.copy(measurements=deformed))
    assert [e.point for e in sr.kept_out if e.kind == "hypothesis"] == [f"model {target}"]
    again = snoop.screen(sr.cleaned_case)
    assert not [e for e in again.kept_out if e.kind == "hypothesis"]
    assert again.final_result.sigma0 <= sr.final_result.sigma0 * 1.05


@pytest.mark.parametrize("offset, held", [(0.25, True), (0.0, False)])
def test_dependent_rays_come_back_only_as_a_group(offset, held, tmp_path):
    """Four of the six rays of a fixed control point eliminated: in the clean solution
    each ray on its own passes, but together they show the point's offset of 0.25 m:
    they stay out as a group. Without the offset the group passes and comes back."""
    from snoop.problem import Elimination
    from snoop.screening.fast import FastEngine
    from snoop.screening.reinstate import dependent_groups as _dependent_groups, find_unit as _find_unit
    from snoop.screening.testing import test_all
    from snoop.registry import build_model
    blk = make_aerial_block(3, 8, seed=5, directory=tmp_path / "b")
    case = read_dgap_case(blk["cfg"])
    rays = collections.Counter(ip.point for ip in case.image_points)
    p = max(sorted(set(rays) - set(case.points)), key=lambda q: rays[q])
    points = dict(case.points)
    points[p] = ObjectPoint(p, blk["truth"]["points"][p] + np.array([offset, -0.6 * offset, 0.0]),
                            np.full(3, 1e-31))
    engine = FastEngine(dataclasses.replace(case, points=points), build_model, None)
    elims = [engine.eliminate(Elimination("image-point", ip.image, p, "xy", "remove"))
             for ip in [q for q in case.image_points if q.point == p][:-2]]
    engine.finalize()
    settings = ScreenSettings().validate()
    tests = test_all(engine.model, engine.result, settings, include_inactive=True)
    back = [(e, _find_unit(tests.inactive(), e)) for e in elims]
    assert all(u is not None and not u.significant for _, u in back)      # each one alone passes
    put_back, groups = _dependent_groups(engine.result, back, settings, tests.tested)
    assert bool(groups) == held
    assert len(put_back) == (0 if held else len(elims))
    if held:
        assert groups[0][1]["observations"] == 2 * len(elims) and groups[0][1]["ratio"] > 1


SEED_CASES = ["cases/schneider", "cases/schneider/completed", "cases/dgap-schw-ack-dpe/test.cfg"]


@pytest.mark.parametrize("path", SEED_CASES)
@pytest.mark.parametrize("strategy", ["iterative", "schneider", "danish"])
@pytest.mark.parametrize("unit", ["point", "component"])
def test_the_seed_cases_do_not_change(path, strategy, unit):
    """Schneider's block (as printed and completed) and the DGAP example: every strategy
    and unit gives the same eliminations with hypotheses as without."""
    from pathlib import Path
    case = snoop.read_case(Path(__file__).resolve().parents[1] / path)
    on = snoop.screen(case, ScreenSettings(strategy=strategy, unit=unit))
    off = snoop.screen(case, ScreenSettings(strategy=strategy, unit=unit, hypotheses=False))
    assert [e.label for e in on.eliminations] == [e.label for e in off.eliminations]
    assert on.final_result.sigma0 == pytest.approx(off.final_result.sigma0, rel=1e-12)


def test_the_augmented_model_honours_the_contract(tmp_path):
    """With a hypothesis accommodated the model is still a model: its Jacobian is the
    finite difference of its computed values, and everything else of the contract
    (display scales, warnings, groups, actions) is the base model's."""
    from snoop.problem import FunctionalModel
    from snoop.registry import build_model
    from snoop.models.augmented import AugmentedModel
    case, image, shift = marks_shift_block(0, tmp_path)
    base = build_model(case)
    h = next(h for h in base.hypotheses(base.parameters.initial) if h.kind == "marks-shift")
    model = AugmentedModel(base, [h])
    x = np.concatenate([base.parameters.initial, [1e-5, -2e-5]])
    f, jac = model.evaluate(x)
    rng = np.random.default_rng(0)
    for j in list(rng.choice(len(x) - 2, 5, replace=False)) + [len(x) - 2, len(x) - 1]:
        step = np.zeros(len(x))
        step[j] = 1e-6 * max(1.0, abs(x[j]))
        fd = (model.evaluate(x + step)[0] - model.evaluate(x - step)[0]) / (2 * step[j])
        assert np.allclose(jac[:, j].toarray().ravel(), fd, rtol=1e-5, atol=1e-9)
    for name in ("display_scale", "display_scales", "warnings", "linear", "max_iterations", "observations"):
        assert getattr(model, name) is getattr(base, name) or getattr(model, name) == getattr(base, name)
    assert list(model.variance_groups()) == list(base.variance_groups())
    assert len(model.parameters) == len(base.parameters) + 2
    assert all(name in vars(AugmentedModel) for name in vars(FunctionalModel) if not name.startswith("__"))


@pytest.mark.parametrize("seed", range(3))
def test_a_wrong_time_tag_of_a_stretch_of_images_is_named(seed, tmp_path):
    """A GNSS/IMU block (drift polynomials per strip): the last four exposures of strip 2
    tagged 15 ms late, so their observed projection centres sit v dt = 1.05 m along the
    track. Named as one time-tag error of those images, dt estimated, no centre removed."""
    from snoop.synthetic.aerial import make_gnss_block
    blk = make_gnss_block(3, 8, seed=seed, directory=tmp_path / "g", imu=True)
    case = read_dgap_case(blk["cfg"])
    times = blk["truth"]["times"]
    order = sorted(blk["strips"]["strip2"], key=lambda i: times[case.images[i].station])
    st = [case.images[i].station for i in order]
    xo = np.array([case.stations[s].X0 for s in st])
    v = np.gradient(xo, np.array([times[s] for s in st]), axis=0)
    dt = 0.015
    stations = dict(case.stations)
    for k in range(4, 8):
        stations[st[k]] = dataclasses.replace(stations[st[k]], X0=stations[st[k]].X0 + v[k] * dt)
    sr = snoop.screen(dataclasses.replace(case, stations=stations))
    hyps = [e for e in sr.kept_out if e.kind == "hypothesis"]
    assert [e.point for e in hyps] == [f"time tags of images {order[4]} to {order[7]}"], \
        [e.label for e in sr.kept_out]
    est, sig = hyps[0].hypothesis.estimate[0], hyps[0].hypothesis.sigma[0]
    assert abs(est - dt) <= 3 * sig and sig < dt / 5
    assert not [e for e in sr.kept_out if e.kind == "projection-centre" and e.group in order[4:]]
    cleaned = sr.cleaned_case.stations
    assert all(np.linalg.norm(cleaned[s].X0 - case.stations[s].X0) < 0.2 for s in st[4:])
