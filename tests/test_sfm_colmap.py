"""COLMAP models made by pycolmap (the test extra's peer and data generator): snoop reads
text and binary to the same adjustment, reaches the same least-squares minimum as
pycolmap's bundle adjustment, finds the planted outliers, and writes a cleaned model
that pycolmap reads back."""
import sys
from pathlib import Path

import numpy as np
import pytest

pycolmap = pytest.importorskip("pycolmap", reason="pycolmap (the test extra) is not installed: "
                                                  "the COLMAP peer tests need it")
sys.path.insert(0, str(Path(__file__).parent))
from colmap_models import synthesize  # noqa: E402

from snoop import registry  # noqa: E402
from snoop.adjustment import AdjustOptions, adjust  # noqa: E402
from snoop.cli import main  # noqa: E402
from snoop.io.colmap import read_colmap_model  # noqa: E402
from snoop.models.sfm import SfMModel  # noqa: E402

TIGHT = AdjustOptions(step_tolerance=1e-10)


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    root = tmp_path_factory.mktemp("colmap")
    text = synthesize(root / "text", num_images=16, num_points=400, track_length=6, noise_px=0.5, seed=5,
                      camera_model="OPENCV")
    binary = synthesize(root / "binary", num_images=16, num_points=400, track_length=6, noise_px=0.5, seed=5,
                        camera_model="OPENCV", fmt="binary")
    return root, text, binary


def test_text_and_binary_give_the_same_adjustment(noisy):
    _, text, binary = noisy
    results = []
    for m in (text, binary):
        case = read_colmap_model(m.model_dir)
        assert case.format == m.fmt
        results.append(adjust(SfMModel(case), case.sigma0, TIGHT))
    a, b = results
    assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v)
    assert np.array_equal(a.redundancy_numbers, b.redundancy_numbers)


def test_the_minimum_is_pycolmaps_bundle_adjustment(noisy, tmp_path):
    """pycolmap's bundle adjustment (COLMAP's defaults: focal length and distortion
    refined, principal point held) from the same start; its solution evaluated in snoop's
    model has snoop's vtPv, and the point clouds agree up to the gauge."""
    _, text, _ = noisy
    case = read_colmap_model(text.model_dir)
    ours = adjust(SfMModel(case), case.sigma0, TIGHT)
    rec = pycolmap.Reconstruction(str(text.model_dir))
    options = pycolmap.BundleAdjustmentOptions()
    options.print_summary = False
    options.ceres.solver_options.function_tolerance = 1e-14
    options.ceres.solver_options.gradient_tolerance = 1e-14
    options.ceres.solver_options.parameter_tolerance = 1e-14
    pycolmap.bundle_adjustment(rec, options)
    rec.write_text(str(tmp_path))
    theirs_case = read_colmap_model(tmp_path)
    theirs = adjust(SfMModel(theirs_case), theirs_case.sigma0, AdjustOptions(max_iterations=0))
    assert theirs.vtpv == pytest.approx(ours.vtpv, rel=1e-7)
    p1 = SfMModel(case).points(ours.x)
    p2 = theirs_case.xyz[np.searchsorted(theirs_case.point_ids, case.point_ids)]
    d1, d2 = (np.linalg.norm(p[1:] - p[:-1], axis=1) for p in (p1, p2))
    assert np.abs(d1 / d2 / np.median(d1 / d2) - 1).max() < 1e-6
    assert ours.redundancy_numbers[ours.active].sum() == pytest.approx(ours.redundancy, abs=1e-6)


def test_planted_outliers_are_found_and_the_clean_model_reads_in_pycolmap(tmp_path, capsys):
    m = synthesize(tmp_path / "model", num_images=20, num_points=500, track_length=6, noise_px=0.5,
                   outlier_share=0.02, outlier_px=(5.0, 30.0), seed=8, fmt="binary")
    out = tmp_path / "clean"
    code = main(["screen", str(m.model_dir), "--clean-out", str(out), "--json", str(tmp_path / "r.json")])
    assert code == 1
    import json
    doc = json.loads((tmp_path / "r.json").read_text())
    eliminated = {(e["image_id"], int(e["point3D_id"])) for e in doc["eliminations"] if not e["reinstated"]}
    names = {v: k for k, v in m.names.items()}
    case = read_colmap_model(m.model_dir)
    planted = {(iid, int(case.images[iid].point3d_ids[j])) for iid, j in m.outlier_set}
    assert len(planted) >= 20
    assert planted <= eliminated, sorted(planted - eliminated)
    assert len(eliminated - planted) <= 0.001 * m.num_observations + 1
    rec = pycolmap.Reconstruction(str(out))
    before = pycolmap.Reconstruction(str(m.model_dir))
    lost = before.compute_num_observations() - rec.compute_num_observations()
    assert lost >= len(eliminated)
    for iid, pid in eliminated:
        img = rec.image(iid)
        assert pid not in {p.point3D_id for p in img.points2D if p.has_point3D()}, (names, iid, pid)
    assert doc["final"]["sigma0"] == pytest.approx(0.5, rel=0.1)
    assert registry.read_case(out).format == "binary"
