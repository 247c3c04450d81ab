"""The COLMAP sparse-model reader and writer (snoop.io.colmap) against pycolmap: the
same values as pycolmap reads, text and binary alike, byte-identical round trips, the
cleaned model as pycolmap's own deletions write it, and every bad input an InputError
naming the file and the line or byte."""
from __future__ import annotations

import filecmp
import math
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest

pycolmap = pytest.importorskip("pycolmap", reason="pycolmap is not installed (the test extra: pip install -e .[test]); "
                              "the COLMAP reader and writer are checked against it")

from colmap_models import synthesize                          # noqa: E402
from snoop.errors import InputError, UsageError                # noqa: E402
from snoop.geometry.colmap_cameras import SUPPORTED            # noqa: E402
from snoop.io.colmap import (clean_notes, input_files, read_colmap_case, read_colmap_model,  # noqa: E402
                             write_colmap_case, write_colmap_model)

KINDS = ("cameras", "images", "points3D", "rigs", "frames")
SUF = {"text": ".txt", "binary": ".bin"}


# -- fixtures --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """The same synthetic model (2 rigs of 2 cameras, noise and outliers) as text and
    binary, and a small one for the bad-input tests."""
    root = tmp_path_factory.mktemp("colmap")
    kw = dict(num_images=12, num_points=150, track_length=4, num_rigs=2, cameras_per_rig=2, noise_px=0.7,
              outlier_share=0.05, seed=7, points2D_without_point3D=5, trim=True)
    text = synthesize(root / "text", fmt="text", **kw)
    binary = synthesize(root / "binary", fmt="binary", **kw)
    small = synthesize(root / "small", fmt="text", num_images=4, num_points=20, track_length=3, cameras_per_rig=2,
                       points2D_without_point3D=2, seed=1)
    small_bin = root / "small_bin"
    small_bin.mkdir()
    pycolmap.Reconstruction(str(small.model_dir)).write_binary(str(small_bin))
    return {"text": text, "binary": binary, "small": small.model_dir, "small_bin": small_bin, "root": root}


def _arrays(case):
    """Everything of a case as plain values, to compare two cases exactly."""
    cams = {i: (c.model, c.width, c.height, c.params.tolist()) for i, c in case.cameras.items()}
    imgs = {i: (im.name, im.camera_id, im.qvec.tolist(), im.tvec.tolist(), im.xy.tolist(), im.point3d_ids.tolist())
            for i, im in case.images.items()}
    rigs = [(r.rig_id, r.sensors) for r in case.rigs]
    frames = [(f.frame_id, f.rig_id, f.rig_from_world, f.data_ids) for f in case.frames]
    return dict(cams=cams, imgs=imgs, order=list(case.images), ids=case.point_ids.tolist(), xyz=case.xyz.tolist(),
                rgb=case.rgb.tolist(), err=case.point_errors.tolist(), obs=(case.obs_image.tolist(),
                case.obs_point2d.tolist(), case.obs_point3d.tolist(), case.obs_xy.tolist()),
                removed=case.removed.tolist(), rigs=rigs, frames=frames)


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _same_files(a: Path, b: Path, fmt: str, kinds=KINDS) -> list:
    """The model files that differ between two directories."""
    return [k for k in kinds if not filecmp.cmp(a / (k + SUF[fmt]), b / (k + SUF[fmt]), shallow=False)]


# -- the generator -------------------------------------------------------------------------------
def test_generator_is_seeded_and_plants_what_it_says(models, tmp_path):
    kw = dict(num_images=12, num_points=150, track_length=4, num_rigs=2, cameras_per_rig=2, noise_px=0.7,
              outlier_share=0.05, seed=7, points2D_without_point3D=5, trim=True)
    again = synthesize(tmp_path / "again", fmt="text", **kw)
    assert _same_files(models["text"].model_dir, again.model_dir, "text") == []
    other = synthesize(tmp_path / "other", fmt="text", **{**kw, "seed": 8})
    assert "images" in _same_files(models["text"].model_dir, other.model_dir, "text")
    m = models["text"]
    assert m.num_observations == 150 * 4 and len(m.outliers) == round(0.05 * 600)
    for key, length in m.outliers.items():
        assert 3.0 <= length <= 30.0
        assert key in m.true_xy
    # without noise an outlier's displacement is exactly its length, other points are exact
    clean = synthesize(tmp_path / "clean", num_images=6, num_points=40, track_length=3, outlier_share=0.1,
                       outlier_px=(5.0, 6.0), seed=3)
    shift = {k: float(np.hypot(*(clean.observed_xy[k] - clean.true_xy[k]))) for k in clean.true_xy}
    assert {k for k, v in shift.items() if v > 0} == clean.outlier_set
    for k, length in clean.outliers.items():
        assert shift[k] == pytest.approx(length, rel=1e-9)


# -- reading ---------------------------------------------------------------------------------------------
def test_text_and_binary_read_to_identical_cases(models):
    t = read_colmap_model(models["text"].model_dir)
    b = read_colmap_model(models["binary"].model_dir)
    assert (t.format, b.format) == ("text", "binary")
    assert _arrays(t) == _arrays(b)
    assert len(t.rigs) == 2 and len(t.frames) == 6 and len(t.images) == 12
    assert not t.removed.any() and len(t.obs_image) == 600


@pytest.mark.parametrize("fmt", ["text", "binary"])
def test_values_agree_with_pycolmap(models, fmt):
    m = models[fmt]
    case = read_colmap_model(m.model_dir)
    rec = pycolmap.Reconstruction(str(m.model_dir))
    assert set(case.cameras) == set(rec.cameras)
    for cid, cam in rec.cameras.items():
        c = case.cameras[cid]
        assert (c.model, c.width, c.height) == (cam.model.name, cam.width, cam.height)
        assert c.params.tolist() == list(cam.params)
    assert list(case.images) == sorted(rec.images)
    for iid, img in rec.images.items():
        im = case.images[iid]
        pose = img.cam_from_world()
        x, y, z, w = pose.rotation.quat
        assert (im.name, im.camera_id) == (img.name, img.camera_id)
        np.testing.assert_allclose(im.qvec, [w, x, y, z], rtol=0, atol=2e-16)
        assert im.tvec.tolist() == list(pose.translation)
        assert im.xy.tolist() == [list(p.xy) for p in img.points2D]
        assert im.point3d_ids.tolist() == [p.point3D_id if p.has_point3D() else -1 for p in img.points2D]
    # the true values of the generator
    for iid, (q, tvec) in m.poses.items():
        np.testing.assert_allclose(case.images[iid].qvec, q, atol=2e-16)
        assert case.images[iid].tvec.tolist() == tvec.tolist()
    assert set(case.point_ids.tolist()) == set(rec.points3D)
    for k, pid in enumerate(case.point_ids.tolist()):
        p = rec.point3D(pid)
        assert case.xyz[k].tolist() == list(p.xyz) == m.points[pid].tolist()
        assert case.rgb[k].tolist() == list(p.color)
        assert case.point_errors[k] == p.error
    # observations: every 2-D point of a track, by image id then 2-D point index
    want = [(iid, j, p.point3D_id, list(p.xy)) for iid in sorted(rec.images)
            for j, p in enumerate(rec.image(iid).points2D) if p.has_point3D()]
    got = list(zip(case.obs_image.tolist(), case.obs_point2d.tolist(), case.obs_point3d.tolist(),
                   case.obs_xy.tolist()))
    assert got == want
    assert {(i, j): xy for i, j, _, xy in got} == {k: v.tolist() for k, v in m.observed_xy.items()}
    tracks = {(pid, e.image_id, e.point2D_idx) for pid, p in rec.points3D.items() for e in p.track.elements}
    assert tracks == set(zip(case.obs_point3d.tolist(), case.obs_image.tolist(), case.obs_point2d.tolist()))
    # rigs and frames
    assert [r.rig_id for r in case.rigs] == sorted(rec.rigs)
    for f in case.frames:
        frame = rec.frame(f.frame_id)
        assert f.rig_id == frame.rig_id
        assert sorted(f.image_ids) == sorted(int(d.id) for d in frame.data_ids)
        x, y, z, w = frame.rig_from_world.rotation.quat
        assert list(f.rig_from_world) == [w, x, y, z, *frame.rig_from_world.translation]
    for r in case.rigs:
        rig = rec.rig(r.rig_id)
        assert r.sensors[0][:2] == ("CAMERA", rig.ref_sensor_id.id) and r.sensors[0][2] is None
        assert len(r.sensors) == rig.num_sensors()


def test_default_settings_and_name(models):
    case = read_colmap_case(models["text"].model_dir)
    assert (case.image_sigma_px, case.refine_principal_point, case.refine_intrinsics, case.gauge_images) == \
        (1.0, False, True, ())
    assert case.model_type == "sfm" and case.name == "text" and case.warnings == []
    sparse = _copy(models["small"], models["root"] / "project" / "sparse" / "0")
    assert read_colmap_model(sparse).name == "project"


def test_observation_index_finds_observations(models):
    case = read_colmap_model(models["text"].model_dir)
    k = 17
    name = case.images[int(case.obs_image[k])].name
    assert k in case.observation_index(name, str(case.obs_point3d[k])).tolist()


# -- writing ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("src", ["text", "binary"])
@pytest.mark.parametrize("fmt", ["text", "binary"])
def test_unchanged_model_written_byte_identical(models, tmp_path, src, fmt):
    """Written in either format, an unchanged model is what pycolmap writes for it."""
    if src == fmt:                      # COLMAP's own writer is deterministic: its rewrite is the input
        (tmp_path / "pycolmap").mkdir()
        rec = pycolmap.Reconstruction(str(models[src].model_dir))
        (rec.write_text if fmt == "text" else rec.write_binary)(str(tmp_path / "pycolmap"))
        assert _same_files(models[fmt].model_dir, tmp_path / "pycolmap", fmt) == []
    case = read_colmap_model(models[src].model_dir)
    out, notes = write_colmap_model(case, tmp_path / "out", fmt)
    assert notes == ["no observation was eliminated: the model is written as read"]
    assert _same_files(models[fmt].model_dir, out, fmt) == []
    again = read_colmap_model(out)
    assert again.format == fmt and _arrays(again) == _arrays(case)


def test_write_in_the_format_read(models, tmp_path):
    case = read_colmap_model(models["binary"].model_dir)
    out, _ = write_colmap_model(case, tmp_path / "b")
    assert sorted(p.name for p in out.iterdir()) == sorted(k + ".bin" for k in KINDS)


def _eliminate(case, rng, share=0.2):
    """Mark a share of the observations removed, and two of a point whose track then
    keeps one (so that it is deleted)."""
    removed = rng.random(len(case.removed)) < share
    pid = int(case.point_ids[0])
    removed[np.flatnonzero(case.obs_point3d == pid)[:-1]] = True
    case.removed = removed
    return case


def _pycolmap_cleaned(model_dir, case, out, fmt):
    """The cleaned model as pycolmap writes it: delete_observation for each eliminated
    observation (it deletes a point whose track would drop below two)."""
    rec = pycolmap.Reconstruction(str(model_dir))
    for i, j in zip(case.obs_image[case.removed].tolist(), case.obs_point2d[case.removed].tolist()):
        if rec.image(i).points2D[j].has_point3D():
            rec.delete_observation(i, j)
    out.mkdir()
    (rec.write_text if fmt == "text" else rec.write_binary)(str(out))
    return rec


@pytest.mark.parametrize("fmt", ["text", "binary"])
def test_cleaned_model_is_what_pycolmap_writes(models, tmp_path, fmt):
    case = _eliminate(read_colmap_model(models[fmt].model_dir), np.random.default_rng(5))
    out, notes = write_colmap_model(case, tmp_path / "clean")
    ref = _pycolmap_cleaned(models[fmt].model_dir, case, tmp_path / "ref", fmt)
    assert _same_files(tmp_path / "ref", out, fmt) == []
    back = pycolmap.Reconstruction(str(out))
    removed = set(zip(case.obs_image[case.removed].tolist(), case.obs_point2d[case.removed].tolist()))
    for i, j in removed:
        assert not back.image(i).points2D[j].has_point3D()
    for pid, p in back.points3D.items():
        els = {(e.image_id, e.point2D_idx) for e in p.track.elements}
        assert not els & removed and len(els) >= 2
    # the deleted points: those that lost observations and kept fewer than two
    obs_pid = case.obs_point3d
    kept = {int(p): int(((obs_pid == p) & ~case.removed).sum()) for p in case.point_ids.tolist()}
    lost = {int(p) for p in obs_pid[case.removed].tolist()}
    deleted = sorted(p for p in lost if kept[p] < 2)
    assert deleted and int(case.point_ids[0]) in deleted
    assert set(back.points3D) == set(case.point_ids.tolist()) - set(deleted)
    assert set(ref.points3D) == set(back.points3D)
    n = int(case.removed.sum())
    assert notes[0].startswith(f"{n} observations eliminated by screening were set to POINT3D_ID -1")
    ids = ", ".join(map(str, deleted[:10])) + (f" and {len(deleted) - 10} more" if len(deleted) > 10 else "")
    word = "points3D" if len(deleted) > 1 else "point3D"
    assert f"{len(deleted)} {word} left with fewer than two observations" in notes[1]
    assert notes[1].split(" deleted: ")[1].startswith(ids)
    assert clean_notes(case) == notes
    # read back: the eliminated observations are gone, nothing else changed
    again = read_colmap_model(out)
    keep = ~case.removed & ~np.isin(case.obs_point3d, deleted)
    assert again.obs_image.tolist() == case.obs_image[keep].tolist()
    assert again.obs_point2d.tolist() == case.obs_point2d[keep].tolist()
    assert again.obs_xy.tolist() == case.obs_xy[keep].tolist()
    for iid, im in case.images.items():
        assert again.images[iid].xy.tolist() == im.xy.tolist()
        assert again.images[iid].tvec.tolist() == im.tvec.tolist()
    assert _same_files(models[fmt].model_dir, out, fmt, ("cameras", "rigs", "frames")) == []


def test_cleaned_model_in_the_other_format(models, tmp_path):
    case = _eliminate(read_colmap_model(models["text"].model_dir), np.random.default_rng(6))
    out, _ = write_colmap_model(case, tmp_path / "clean", "binary")
    _pycolmap_cleaned(models["text"].model_dir, case, tmp_path / "ref", "binary")
    assert _same_files(tmp_path / "ref", out, "binary") == []


def test_notes_name_ten_ids_then_the_count(models):
    case = read_colmap_model(models["text"].model_dir)
    case.removed = np.ones(len(case.removed), bool)
    notes = clean_notes(case)
    assert notes[0].startswith("600 observations eliminated by screening")
    assert notes[0].endswith(" and 590 more")
    ids = ", ".join(str(p) for p in case.point_ids[:10].tolist())
    assert notes[1] == f"150 points3D left with fewer than two observations were deleted: {ids} and 140 more"
    case.removed = np.zeros(len(case.removed), bool)
    case.removed[0] = True
    notes = clean_notes(case)
    image = case.images[int(case.obs_image[0])].name
    assert notes == [f"1 observation eliminated by screening was set to POINT3D_ID -1 in its image and left its "
                     f"point's track: image {image} point3D {case.obs_point3d[0]}"]


def test_writer_refuses_the_input_directory_and_mixed_output(models, tmp_path):
    src = _copy(models["small"], tmp_path / "model")
    before = {p.name: p.read_bytes() for p in src.iterdir()}
    case = read_colmap_model(src)
    with pytest.raises(UsageError, match="input model's directory"):
        write_colmap_model(case, src)
    with pytest.raises(UsageError, match="input model's directory"):
        write_colmap_model(case, tmp_path / "x" / ".." / "model")
    out = tmp_path / "out"
    write_colmap_model(case, out, "binary")
    with pytest.raises(UsageError, match="would not replace"):
        write_colmap_model(case, out, "text")
    with pytest.raises(UsageError, match="format"):
        write_colmap_model(case, tmp_path / "y", "json")
    assert {p.name: p.read_bytes() for p in src.iterdir()} == before


def test_legacy_model_without_rigs_and_frames(models, tmp_path):
    src = _copy(models["small"], tmp_path / "model")
    (src / "rigs.txt").unlink()
    (src / "frames.txt").unlink()
    case = read_colmap_model(src)
    assert case.rigs == [] and case.frames == []
    out, _ = write_colmap_model(case, tmp_path / "out", "binary")
    assert sorted(p.name for p in out.iterdir()) == ["cameras.bin", "images.bin", "points3D.bin"]
    assert pycolmap.Reconstruction(str(out)).num_points3D() == len(case.point_ids)


def test_plugin_writer_writes_a_case_that_reads_back(models, tmp_path):
    m = models["text"]
    toml = _case_toml(tmp_path, m.model_dir, "[stochastic]\nimage_sigma_px = 0.5\n[camera]\n"
                      "refine_principal_point = true\n[datum]\ngauge_images = "
                      f'["{m.names[3]}", "{m.names[5]}"]\n')
    case = read_colmap_case(toml, *_spec(toml))
    case.removed[::7] = True
    out = write_colmap_case(case, tmp_path / "cleaned")
    assert out == tmp_path / "cleaned"
    back = read_colmap_case(out / "case.toml", *_spec(out / "case.toml"))
    assert (back.image_sigma_px, back.refine_principal_point, back.refine_intrinsics, back.gauge_images) == \
        (0.5, True, True, (3, 5))
    assert back.name == "my-case-cleaned" and back.format == "text"
    assert _arrays(read_colmap_case(out)) == _arrays(back) and read_colmap_case(out).image_sigma_px == 0.5
    assert len(back.obs_image) == int((~case.removed).sum()) - _lost(case)
    assert input_files(out / "case.toml") == [out / "case.toml"] + [out / f"{k}.txt" for k in
                                                                   ("cameras", "images", "points3D", "rigs", "frames")]


def _lost(case) -> int:
    """Active observations that go with the points the cleaning deletes."""
    n = 0
    for p in set(case.obs_point3d[case.removed].tolist()):
        mine = case.obs_point3d == p
        if (mine & ~case.removed).sum() < 2:
            n += int((mine & ~case.removed).sum())
    return n


# -- case.toml ----------------------------------------------------------------------------------------
def _case_toml(tmp_path, model_dir, extra="", files=None) -> Path:
    files = files if files is not None else f'[files]\nformat = "colmap"\nmodel = "{model_dir.as_posix()}"\n'
    path = tmp_path / "case.toml"
    path.write_text(f'[case]\nmodel = "sfm"\nname = "my-case"\n{files}{extra}', encoding="utf-8")
    return path


def _spec(path):
    import tomllib
    text = path.read_text(encoding="utf-8")
    return tomllib.loads(text), text


def test_case_toml_settings(models, tmp_path):
    m = models["binary"]
    toml = _case_toml(tmp_path, m.model_dir)
    case = read_colmap_case(toml, *_spec(toml))
    assert (case.name, case.directory, case.image_sigma_px, case.refine_intrinsics, case.gauge_images) == \
        ("my-case", tmp_path, 1.0, True, ())
    assert read_colmap_case(toml).name == "my-case"                 # the case.toml read here
    toml = _case_toml(tmp_path, m.model_dir, '[stochastic]\nimage_sigma_px = 2\n[camera]\nrefine_intrinsics = false\n'
                      f'[datum]\ngauge_images = ["{m.names[2]}", "{m.names[1]}"]\n')
    case = read_colmap_case(toml, *_spec(toml))
    assert (case.image_sigma_px, case.refine_intrinsics, case.refine_principal_point, case.gauge_images) == \
        (2.0, False, False, (2, 1))
    rel = tmp_path / "sub"
    rel.mkdir()
    _copy(models["small"], rel / "sparse" / "0")
    toml = _case_toml(rel, None, files='[files]\nformat = "colmap"\nmodel = "sparse/0"\n')
    assert len(read_colmap_case(toml, *_spec(toml)).images) == 4


@pytest.mark.parametrize("extra, files, line, words", [
    ("[stochastic]\nimage_sigma = 1\n", None, 8, ["[stochastic] image_sigma: unknown setting",
                                                   "did you mean 'image_sigma_px'?"]),
    ("[stocastic]\nimage_sigma_px = 1\n", None, 7, ["[stocastic]: unknown table", "did you mean [stochastic]?"]),
    ("[camera]\nrefine_intrinsic = true\n", None, 8, ["did you mean 'refine_intrinsics'?"]),
    ("[stochastic]\nimage_sigma_px = -1\n", None, 8, ["image_sigma_px: want a positive number"]),
    ("[stochastic]\nimage_sigma_px = nan\n", None, 8, ["image_sigma_px: want a positive number"]),
    ('[stochastic]\nimage_sigma_px = "1"\n', None, 8, ["image_sigma_px: want a positive number"]),
    ("[camera]\nrefine_intrinsics = 1\n", None, 8, ["refine_intrinsics: want true or false"]),
    ('[datum]\ngauge_images = ["nope.png", "camera000001_frame000000.png"]\n', None, 8,
     ["no image named 'nope.png'"]),
    ('[datum]\ngauge_images = ["camera000001_frame000001.pngx", "camera000001_frame000000.png"]\n', None, 8,
     ["did you mean 'camera000001_frame000001.png'?"]),
    ('[datum]\ngauge_images = ["camera000001_frame000000.png"]\n', None, 8, ["want two image names, got 1 name"]),
    ("", '[files]\nformat = "colmap"\nmodle = "x"\n', 6, ["[files] modle: unknown setting", "did you mean 'model'?"]),
    ("", '[files]\nformat = "colmap"\n', 4, ["[files] needs 'model'"]),
    ("", '[files]\nformat = "dbat"\nmodel = "x"\n', 5, ["[files] format: want \"colmap\""]),
    ("", '[files]\nformat = "colmap"\nmodel = "nowhere"\n', 6, ["[files] model: 'nowhere' is not a directory"]),
    ("", '[file]\nformat = "colmap"\n', 4, ["[file]: unknown table", "did you mean [files]?"]),
])
def test_case_toml_errors(models, tmp_path, extra, files, line, words):
    toml = _case_toml(tmp_path, models["small"], extra, files)
    with pytest.raises(InputError) as e:
        read_colmap_case(toml, *_spec(toml))
    assert str(e.value).startswith(f"{toml}:{line}: ")
    for w in words:
        assert w in str(e.value)
    assert e.value.exit_code == 2


# -- bad input -----------------------------------------------------------------------------------------
def _data_line(path: Path, k: int = 0, pred=None) -> int:
    """The (1-based) number of the k-th data line (not a comment) of a text file, of
    those ``pred`` accepts."""
    lines = path.read_text().split("\n")
    found = [i + 1 for i, s in enumerate(lines) if s.strip() and not s.startswith("#") and (pred is None or pred(s))]
    return found[k]


def _edit(path: Path, line: int, fn) -> None:
    lines = path.read_text().split("\n")
    lines[line - 1] = fn(lines[line - 1])
    path.write_text("\n".join(lines))


def _tok(i: int, value: str):
    def fn(s):
        t = s.split(" ")
        t[i] = value
        return " ".join(t)
    return fn


def _image_lines(path: Path, image: int = 1) -> tuple[int, int]:
    """(pose line, POINTS2D line) of an image of images.txt."""
    line = _data_line(path, 0, lambda s: s.split(" ")[0] == str(image) and s.endswith(".png"))
    return line, line + 1


def _points2d(path: Path, image: int = 1) -> list:
    line = _image_lines(path, image)[1]
    t = path.read_text().split("\n")[line - 1].split()
    return [int(t[k + 2]) for k in range(0, len(t), 3)]


def _text_case(name):
    """(file, line of the error or None, words, edit(model_dir) -> line) for the text model."""
    def first_point(d):
        return _data_line(d / "points3D.txt")

    def track_missing_image(d):
        line = first_point(d)
        _edit(d / "points3D.txt", line, _tok(8, "999"))
        return line

    def track_index_out_of_range(d):
        line = first_point(d)
        _edit(d / "points3D.txt", line, _tok(9, "5000"))
        return line

    def image_disowns_point(d):           # a track names a 2-D point whose POINT3D_ID is -1
        ids = _points2d(d / "images.txt")
        j = next(k for k, v in enumerate(ids) if v != -1)
        _edit(d / "images.txt", _image_lines(d / "images.txt")[1], _tok(3 * j + 2, "-1"))
        pid = ids[j]
        return _data_line(d / "points3D.txt", 0, lambda s: s.split(" ")[0] == str(pid))

    def image_claims_point(d):            # a 2-D point names a point whose track lacks it
        ids = _points2d(d / "images.txt")
        j = ids.index(-1)
        line = _image_lines(d / "images.txt")[1]
        _edit(d / "images.txt", line, _tok(3 * j + 2, "1"))
        return line

    def image_names_missing_point(d):
        ids = _points2d(d / "images.txt")
        j = ids.index(-1)
        line = _image_lines(d / "images.txt")[1]
        _edit(d / "images.txt", line, _tok(3 * j + 2, "777"))
        return line

    def missing_camera(d):
        line = _image_lines(d / "images.txt", 2)[0]
        _edit(d / "images.txt", line, _tok(8, "9"))
        return line

    def duplicate_image(d):
        line = _image_lines(d / "images.txt", 2)[0]
        _edit(d / "images.txt", line, _tok(0, "1"))
        return line

    def duplicate_point(d):
        line = _data_line(d / "points3D.txt", 1)
        _edit(d / "points3D.txt", line, _tok(0, "1"))
        return line

    def duplicate_camera(d):
        line = _data_line(d / "cameras.txt", 1)
        _edit(d / "cameras.txt", line, _tok(0, "1"))
        return line

    def unknown_model(d):
        line = _data_line(d / "cameras.txt")
        _edit(d / "cameras.txt", line, _tok(1, "SIMPLE_RADIA"))
        return line

    def unsupported_model(d):
        line = _data_line(d / "cameras.txt")
        _edit(d / "cameras.txt", line, lambda s: "1 FOV 1024 768 1280 1280 512 384 0.1")
        return line

    def param_count(d):
        line = _data_line(d / "cameras.txt")
        _edit(d / "cameras.txt", line, lambda s: s.rsplit(" ", 1)[0])
        return line

    def nan_param(d):
        line = _data_line(d / "cameras.txt")
        _edit(d / "cameras.txt", line, _tok(4, "inf"))
        return line

    def nan_point(d):
        line = first_point(d)
        _edit(d / "points3D.txt", line, _tok(2, "nan"))
        return line

    def nan_xy(d):
        line = _image_lines(d / "images.txt")[1]
        _edit(d / "images.txt", line, _tok(3, "inf"))
        return line

    def inf_pose(d):
        line = _image_lines(d / "images.txt")[0]
        _edit(d / "images.txt", line, _tok(6, "-inf"))
        return line

    def quaternion(d):
        line = _image_lines(d / "images.txt")[0]
        _edit(d / "images.txt", line, _tok(1, "0.5"))
        return line

    def non_numeric_point(d):
        line = first_point(d)
        _edit(d / "points3D.txt", line, _tok(1, "abc"))
        return line

    def underscore_number(d):
        line = first_point(d)
        _edit(d / "points3D.txt", line, _tok(3, "1_000"))
        return line

    def non_numeric_xy(d):
        line = _image_lines(d / "images.txt")[1]
        _edit(d / "images.txt", line, _tok(4, "x1"))
        return line

    def non_integer_id(d):
        line = _image_lines(d / "images.txt")[1]
        _edit(d / "images.txt", line, _tok(2, "1.5"))
        return line

    def points_not_triples(d):
        line = _image_lines(d / "images.txt")[1]
        _edit(d / "images.txt", line, lambda s: s.rstrip() + " 12.5")
        return line

    def missing_points_line(d):
        path = d / "images.txt"
        lines = path.read_text().split("\n")
        path.write_text("\n".join(lines[:-2]) + "\n")        # the last POINTS2D line gone
        return len(lines) - 2

    def rgb(d):
        line = first_point(d)
        _edit(d / "points3D.txt", line, _tok(4, "256"))
        return line

    def frame_rig(d):
        line = _data_line(d / "frames.txt")
        _edit(d / "frames.txt", line, _tok(1, "5"))
        return line

    def frame_fields(d):
        line = _data_line(d / "frames.txt")
        _edit(d / "frames.txt", line, lambda s: s + " CAMERA")
        return line

    def rig_sensor(d):
        line = _data_line(d / "rigs.txt")
        _edit(d / "rigs.txt", line, _tok(2, "LIDAR"))
        return line

    def image_in_no_frame(d):
        line = _data_line(d / "frames.txt")
        _edit(d / "frames.txt", line, lambda s: s.rsplit(" ", 3)[0].rsplit(" ", 4)[0] + " 1 CAMERA 1 1")
        return _image_lines(d / "images.txt", 2)[0]

    cases = {
        "track_missing_image": ("points3D.txt", track_missing_image, ["its track names image 999",
                                                                       "which images.txt does not have"]),
        "track_index_out_of_range": ("points3D.txt", track_index_out_of_range,
                                     ["its track names point2D 5000 of image", "points2D (indices 0 to"]),
        "image_disowns_point": ("points3D.txt", image_disowns_point, ["whose POINT3D_ID in images.txt", "is -1"]),
        "image_claims_point": ("images.txt", image_claims_point, ["names point3D 1, whose track (points3D.txt line",
                                                                   "does not have it"]),
        "image_names_missing_point": ("images.txt", image_names_missing_point,
                                      ["names point3D 777, which points3D.txt does not have"]),
        "missing_camera": ("images.txt", missing_camera, ["image 2: camera 9 is not in cameras.txt"]),
        "duplicate_image": ("images.txt", duplicate_image, ["duplicate image id 1 (first at line"]),
        "duplicate_point": ("points3D.txt", duplicate_point, ["duplicate point3D id 1 (first at line 4)"]),
        "duplicate_camera": ("cameras.txt", duplicate_camera, ["duplicate camera id 1 (first at line 4)"]),
        "unknown_model": ("cameras.txt", unknown_model, ["unknown camera model 'SIMPLE_RADIA'",
                                                         "did you mean SIMPLE_RADIAL?"]),
        "unsupported_model": ("cameras.txt", unsupported_model, ["model FOV is not supported by snoop (supported: "
                                                                 + ", ".join(SUPPORTED) + ")"]),
        "param_count": ("cameras.txt", param_count, ["model SIMPLE_RADIAL has 4 parameters (f, cx, cy, k), got 3"]),
        "nan_param": ("cameras.txt", nan_param, ["parameter f is inf (want a finite number)"]),
        "nan_point": ("points3D.txt", nan_point, ["point3D 1: X Y Z = ", "nan", "(want finite numbers)"]),
        "nan_xy": ("images.txt", nan_xy, ["image 1: point2D 1: X Y = inf", "(want finite numbers)"]),
        "inf_pose": ("images.txt", inf_pose, ["image 1: TY: -inf is not a finite number"]),
        "quaternion": ("images.txt", quaternion, ["image 1: the quaternion", "has norm", "not 1"]),
        "non_numeric_point": ("points3D.txt", non_numeric_point, ["point3D 1: X 'abc' is not a number"]),
        "underscore_number": ("points3D.txt", underscore_number, ["Z: '1_000' is not a number"]),
        "non_numeric_xy": ("images.txt", non_numeric_xy, ["image 1: point2D 1: Y 'x1' is not a number"]),
        "non_integer_id": ("images.txt", non_integer_id, ["image 1: point2D 0: POINT3D_ID '1.5' is not an integer"]),
        "points_not_triples": ("images.txt", points_not_triples, ["want POINTS2D as X Y POINT3D_ID triples"]),
        "missing_points_line": ("images.txt", missing_points_line, ["its POINTS2D line is missing"]),
        "rgb": ("points3D.txt", rgb, ["point3D 1: R 256 is out of range (0 to 255)"]),
        "frame_rig": ("frames.txt", frame_rig, ["frame 1: rig 5 is not in rigs.txt"]),
        "frame_fields": ("frames.txt", frame_fields, ["frame 1: 1 fields too many"]),
        "rig_sensor": ("rigs.txt", rig_sensor, ["rig 1: REF_SENSOR_TYPE 'LIDAR' is not a sensor type"]),
        "image_in_no_frame": ("images.txt", image_in_no_frame, ["image 2 (", "is in no frame of frames.txt"]),
    }
    return cases[name]


TEXT_CASES = ["track_missing_image", "track_index_out_of_range", "image_disowns_point", "image_claims_point",
              "image_names_missing_point", "missing_camera", "duplicate_image", "duplicate_point", "duplicate_camera",
              "unknown_model", "unsupported_model", "param_count", "nan_param", "nan_point", "nan_xy", "inf_pose",
              "quaternion", "non_numeric_point", "underscore_number", "non_numeric_xy", "non_integer_id",
              "points_not_triples", "missing_points_line", "rgb", "frame_rig", "frame_fields", "rig_sensor",
              "image_in_no_frame"]


@pytest.mark.parametrize("name", TEXT_CASES)
def test_bad_text_input(models, tmp_path, name):
    d = _copy(models["small"], tmp_path / "model")
    file, edit, words = _text_case(name)
    line = edit(d)
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    with pytest.raises(InputError) as e:
        read_colmap_model(d)
    msg = str(e.value)
    where = f"{d / file}:{line}: " if line is not None else f"{d / file}: "
    assert msg.startswith(where), msg
    for w in words:
        assert w in msg, msg
    assert "\n" not in msg and e.value.exit_code == 2
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before        # nothing modified


def test_small_quaternion_deviation_is_normalised_and_written_back(models, tmp_path):
    d = _copy(models["small"], tmp_path / "model")
    line = _image_lines(d / "images.txt")[0]
    qw = float((d / "images.txt").read_text().split("\n")[line - 1].split()[1])
    _edit(d / "images.txt", line, _tok(1, "%.17g" % (qw * (1 + 1e-9))))
    case = read_colmap_model(d)
    assert np.linalg.norm(case.images[1].qvec) == pytest.approx(1.0, abs=1e-15)
    out, _ = write_colmap_model(case, tmp_path / "out")
    assert (out / "images.txt").read_bytes() == (d / "images.txt").read_bytes()


@pytest.mark.parametrize("setup, file, words", [
    (lambda d: (d / "points3D.txt").unlink(), "points3D.txt", ["file not found", "missing: points3D.txt"]),
    (lambda d: [(d / f).unlink() for f in ("images.txt", "points3D.txt")], "images.txt",
     ["missing: images.txt, points3D.txt"]),
    (lambda d: (d / "frames.txt").unlink(), "frames.txt", ["rigs.txt needs frames.txt"]),
    (lambda d: (d / "rigs.txt").unlink(), "rigs.txt", ["frames.txt needs rigs.txt"]),
    (lambda d: [(d / f).unlink() for f in ("cameras.txt", "images.txt", "points3D.txt", "rigs.txt", "frames.txt")],
     "", ["no COLMAP model here"]),
])
def test_missing_files(models, tmp_path, setup, file, words):
    d = _copy(models["small"], tmp_path / "model")
    setup(d)
    with pytest.raises(InputError) as e:
        read_colmap_model(d)
    assert str(e.value).startswith(f"{d / file}: " if file else f"{d}: ")
    for w in words:
        assert w in str(e.value)


def test_mixed_text_and_binary(models, tmp_path):
    d = _copy(models["small"], tmp_path / "model")
    for k in ("images", "points3D"):
        (d / f"{k}.txt").unlink()
        shutil.copy(models["small_bin"] / f"{k}.bin", d / f"{k}.bin")
    with pytest.raises(InputError, match=r"mixed text and binary model files \(cameras.txt, .*images.bin"):
        read_colmap_model(d)
    # a complete set of one kind is read; the stray files are named in a warning
    shutil.copy(models["small_bin"] / "cameras.bin", d / "cameras.bin")
    with pytest.raises(InputError, match="the binary model has no rigs.bin/frames.bin, the rigs.txt/frames.txt"):
        read_colmap_model(d)
    for k in ("rigs", "frames"):
        (d / f"{k}.txt").unlink()
        shutil.copy(models["small_bin"] / f"{k}.bin", d / f"{k}.bin")
    case = read_colmap_model(d)
    assert case.format == "binary" and "cameras.txt ignored" in case.warnings[0]
    both = _copy(models["small"], tmp_path / "both")
    for p in models["small_bin"].iterdir():
        shutil.copy(p, both / p.name)
    case = read_colmap_model(both)
    assert case.format == "binary" and "the binary files were read" in case.warnings[0]
    with pytest.raises(InputError, match="no such directory"):
        read_colmap_model(tmp_path / "nowhere")


def _bin_layout(d: Path) -> dict:
    """Offsets of the records of a small binary model, parsed here independently."""
    buf = (d / "images.bin").read_bytes()
    images, off = [], 8
    for _ in range(struct.unpack_from("<Q", buf)[0]):
        iid = struct.unpack_from("<I", buf, off)[0]
        end = buf.index(b"\x00", off + 64)
        n = struct.unpack_from("<Q", buf, end + 1)[0]
        images.append((iid, off, end + 9, n))
        off = end + 9 + 24 * n
    buf = (d / "points3D.bin").read_bytes()
    points, off = [], 8
    for _ in range(struct.unpack_from("<Q", buf)[0]):
        pid = struct.unpack_from("<Q", buf, off)[0]
        n = struct.unpack_from("<Q", buf, off + 43)[0]
        points.append((pid, off, n))
        off += 51 + 8 * n
    return {"images": images, "points": points}


def _patch(path: Path, offset: int, fmt: str, *values) -> None:
    data = bytearray(path.read_bytes())
    struct.pack_into(fmt, data, offset, *values)
    path.write_bytes(bytes(data))


def _truncate(path: Path, size: int) -> None:
    path.write_bytes(path.read_bytes()[:size])


def test_bad_binary_input(models, tmp_path):
    src = models["small_bin"]
    lay = _bin_layout(src)
    iid, ioff, poff, n2d = lay["images"][0]
    last_pid, last_off, last_n = lay["points"][-1]

    def check(edit, file, words):
        d = tmp_path / f"m{check.k}"
        check.k += 1
        shutil.copytree(src, d)
        edit(d)
        before = {p.name: p.read_bytes() for p in d.iterdir()}
        with pytest.raises(InputError) as e:
            read_colmap_model(d)
        msg = str(e.value)
        assert msg.startswith(f"{d / file}: byte "), msg
        for w in words:
            assert w in msg, msg
        assert {p.name: p.read_bytes() for p in d.iterdir()} == before
    check.k = 0

    check(lambda d: _truncate(d / "images.bin", ioff + 30), "images.bin",
          [f"byte {ioff}: truncated record of image {iid} (want 64 bytes, 30 left)"])
    check(lambda d: _truncate(d / "images.bin", poff + 24 * n2d - 5), "images.bin",
          [f"byte {poff}: truncated record of image {iid} ({n2d} points2D of 24 bytes) (want {24 * n2d} bytes, "
           f"{24 * n2d - 5} left)"])
    size = (src / "points3D.bin").stat().st_size
    check(lambda d: _truncate(d / "points3D.bin", size - 4), "points3D.bin",
          [f"byte {last_off + 51}: truncated record of point3D {last_pid} (a track of {last_n} elements",
           f"(want {8 * last_n} bytes, {8 * last_n - 4} left)"])
    check(lambda d: _truncate(d / "points3D.bin", 5), "points3D.bin", ["byte 0: truncated file"])
    check(lambda d: _truncate(d / "cameras.bin", 8 + 24 + 10), "cameras.bin",
          ["byte 32: truncated record of camera 1 (SIMPLE_RADIAL: 4 parameters) (want 32 bytes, 10 left)"])
    check(lambda d: (d / "frames.bin").write_bytes((src / "frames.bin").read_bytes() + b"\x00"), "frames.bin",
          ["1 byte after the last of the 2 frames"])
    size = (src / "images.bin").stat().st_size
    check(lambda d: _patch(d / "images.bin", 0, "<Q", 10 ** 12), "images.bin",
          [f"byte {size}: truncated record of image #5 of 1000000000000 (want 64 bytes, 0 left)"])
    check(lambda d: _patch(d / "cameras.bin", 12, "<i", 99), "cameras.bin",
          ["byte 12: camera 1: unknown camera model id 99 (COLMAP's models: 0 SIMPLE_PINHOLE"])
    check(lambda d: _patch(d / "cameras.bin", 12, "<i", 7), "cameras.bin",
          ["camera 1: model FOV is not supported by snoop"])
    check(lambda d: _patch(d / "cameras.bin", 32, "<d", math.nan), "cameras.bin",
          ["byte 8: camera 1: parameter f is nan"])
    check(lambda d: _patch(d / "images.bin", ioff + 60, "<I", 99), "images.bin",
          [f"byte {ioff}: image {iid}: camera 99 is not in cameras.bin"])
    check(lambda d: _patch(d / "images.bin", ioff + 4, "<d", 2.0), "images.bin",
          [f"byte {ioff}: image {iid}: the quaternion", "has norm"])
    check(lambda d: _patch(d / "images.bin", poff + 8, "<d", math.inf), "images.bin",
          [f"byte {poff}: image {iid}: point2D 0: X Y = "])
    check(lambda d: _patch(d / "points3D.bin", 8 + 51, "<I", 999), "points3D.bin",
          [f"byte {8 + 51}: point3D {lay['points'][0][0]}: its track names image 999, which images.bin does not "
           "have"])
    check(lambda d: _patch(d / "points3D.bin", 8 + 51 + 4, "<I", 4000), "points3D.bin",
          [f"byte {8 + 55 - 4}: point3D {lay['points'][0][0]}: its track names point2D 4000 of image"])
    check(lambda d: _patch(d / "points3D.bin", 8 + 8, "<d", math.nan), "points3D.bin",
          ["byte 8: point3D 1: X Y Z = nan"])
    check(lambda d: _patch(d / "points3D.bin", lay["points"][1][1], "<Q", lay["points"][0][0]), "points3D.bin",
          [f"byte {lay['points'][1][1]}: duplicate point3D id {lay['points'][0][0]} (first at byte 8)"])
    j = next(k for k in range(n2d) if struct.unpack_from("<Q", (src / "images.bin").read_bytes(), poff + 24 * k + 16)[0]
             == 2 ** 64 - 1)
    check(lambda d: _patch(d / "images.bin", poff + 24 * j + 16, "<Q", 3), "images.bin",
          [f"byte {poff + 24 * j}: image {iid}: point2D {j} names point3D 3, whose track (points3D.bin byte"])
    check(lambda d: (d / "images.bin").write_bytes((src / "images.bin").read_bytes()[:ioff + 64] + b"abc"),
          "images.bin", [f"byte {ioff + 64}: truncated record of image {iid}: its name has no terminating NUL"])


def test_damaged_files_never_give_a_traceback(models, tmp_path):
    """Truncations and flipped bytes anywhere: an InputError or a model, nothing else."""
    rng = np.random.default_rng(0)
    outcomes = set()
    for fmt, src in (("binary", models["small_bin"]), ("text", models["small"])):
        for k, kind in enumerate(KINDS * 4):
            d = tmp_path / f"{fmt}{k}"
            shutil.copytree(src, d)
            path = d / (kind + SUF[fmt])
            data = bytearray(path.read_bytes())
            if k < len(KINDS) * 2:
                data = data[:int(rng.integers(0, len(data)))]
            else:
                for pos in rng.integers(0, len(data), 3):
                    data[pos] = int(rng.integers(0, 256)) if fmt == "binary" else ord(rng.choice(list(" 1x-.\n#")))
            path.write_bytes(bytes(data))
            try:
                read_colmap_model(d)
                outcomes.add("read")
            except InputError as e:
                assert "\n" not in str(e) and str(e).startswith(str(d))
                outcomes.add("error")
    assert "error" in outcomes


def test_speed_of_a_larger_model(tmp_path):
    """Reading stays fast (no per-number Python loops): 60 images, 4000 points,
    16 000 observations read in well under a second in both formats."""
    import time
    m = synthesize(tmp_path / "t", num_images=60, num_points=4000, track_length=4, trim=True, seed=2)
    b = tmp_path / "b"
    b.mkdir()
    pycolmap.Reconstruction(str(m.model_dir)).write_binary(str(b))
    for d in (m.model_dir, b):
        t = time.perf_counter()
        case = read_colmap_model(d)
        assert time.perf_counter() - t < 1.0
        assert len(case.obs_image) == 16000


def test_image_without_points2D_and_short_tracks_as_pycolmap_reads_them(models, tmp_path):
    """An empty POINTS2D line, and tracks of one element (points the input already has
    with fewer than two observations are written as read, not deleted)."""
    d = _copy(models["small"], tmp_path / "model")
    pose, points = _image_lines(d / "images.txt", 4)
    _edit(d / "images.txt", points, lambda s: "")
    lines = (d / "points3D.txt").read_text().split("\n")
    for k, s in enumerate(lines):
        if s and not s.startswith("#"):
            t = s.split(" ")
            pairs = [(t[j], t[j + 1]) for j in range(8, len(t), 2) if t[j] != "4"]
            lines[k] = " ".join(t[:8] + [v for p in pairs for v in p])
    k = next(k for k, s in enumerate(lines) if s and not s.startswith("#"))
    t = lines[k].split(" ")
    img, j = t[-2], int(t[-1])
    lines[k] = " ".join(t[:-2])                              # a track of one element
    (d / "points3D.txt").write_text("\n".join(lines))
    _edit(d / "images.txt", _image_lines(d / "images.txt", int(img))[1], _tok(3 * j + 2, "-1"))
    case = read_colmap_model(d)
    rec = pycolmap.Reconstruction(str(d))
    assert case.images[4].xy.shape == (0, 2) and rec.image(4).num_points2D() == 0
    short = [pid for pid, p in rec.points3D.items() if p.track.length() < 2]
    assert short
    assert len(case.obs_image) == rec.compute_num_observations()
    ref = tmp_path / "ref"
    ref.mkdir()
    rec.write_text(str(ref))
    out, _ = write_colmap_model(case, tmp_path / "out")
    assert _same_files(ref, out, "text") == []
    case.removed[np.flatnonzero(case.obs_image == 1)[0]] = True
    out, notes = write_colmap_model(case, tmp_path / "out2", "binary")
    back = pycolmap.Reconstruction(str(out))
    assert set(short) <= set(back.points3D)


def test_duplicate_frame_and_case_directory(models, tmp_path):
    d = _copy(models["small"], tmp_path / "model")
    line = _data_line(d / "frames.txt", 1)
    _edit(d / "frames.txt", line, _tok(0, "1"))
    with pytest.raises(InputError) as e:
        read_colmap_model(d)
    assert str(e.value).startswith(f"{d / 'frames.txt'}:{line}: duplicate frame id 1 (first at line 4)")
    toml = _case_toml(tmp_path, models["small"])
    case = read_colmap_case(toml, *_spec(toml))
    with pytest.raises(UsageError, match="input case's directory"):
        write_colmap_case(case, tmp_path)
    assert input_files(models["small"]) == [models["small"] / f"{k}.txt" for k in
                                            ("cameras", "images", "points3D", "rigs", "frames")]
