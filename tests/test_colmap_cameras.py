"""COLMAP camera models (snoop.geometry.colmap_cameras) against pycolmap and against
central differences."""
import numpy as np
import pytest

from snoop.geometry import colmap_cameras as cc

pycolmap = pytest.importorskip("pycolmap", reason="pycolmap (test extra) is not installed: "
                                                  "the COLMAP camera checks need it")

WIDTH, HEIGHT = 1920, 1080

#: realistic parameters, COLMAP order
PARAMS = {
    "SIMPLE_PINHOLE": [1450.0, 957.3, 541.8],
    "PINHOLE": [2310.0, 2296.5, 963.1, 537.4],
    "SIMPLE_RADIAL": [1180.0, 958.2, 543.5, -0.08],
    "RADIAL": [1620.0, 961.7, 538.9, -0.1, 0.02],
    "OPENCV": [1050.0, 1043.0, 955.4, 546.1, -0.1, 0.02, 1e-3, -7e-4],
    "FULL_OPENCV": [2900.0, 2885.0, 964.8, 535.2, -0.1, 0.02, 1e-3, -7e-4,
                    -3e-3, 0.01, -2e-3, 5e-4],
}
MODELS = list(PARAMS)


def test_every_supported_model_has_test_parameters():
    assert tuple(MODELS) == cc.SUPPORTED
    for name, p in PARAMS.items():
        assert len(p) == cc.CAMERA_MODELS[name].num_params == cc.num_params(name)


def _camera(model):
    return pycolmap.Camera(model=model, width=WIDTH, height=HEIGHT, params=PARAMS[model])


def _points(model, n=400, seed=0):
    """Camera-frame points at depths 0.5 .. 80 whose images cover the whole image (random
    pixels, the four corners and the principal point, lifted with pycolmap's undistortion)."""
    rng = np.random.default_rng(seed)
    px = np.column_stack([rng.uniform(0, WIDTH, n), rng.uniform(0, HEIGHT, n)])
    nf = len(cc.focal_indices(model))
    pp = PARAMS[model][nf:nf + 2]
    px = np.vstack([px, [[0, 0], [WIDTH, 0], [0, HEIGHT], [WIDTH, HEIGHT], pp]])
    uv = _camera(model).cam_from_img(px)
    assert np.all(np.isfinite(uv))
    z = rng.uniform(0.5, 80.0, len(uv))
    return np.column_stack([uv * z[:, None], z])


@pytest.mark.parametrize("model", MODELS)
def test_project_equals_pycolmap(model):
    xyz = _points(model)
    ours = cc.project(model, PARAMS[model], xyz)
    theirs = _camera(model).img_from_cam(xyz)
    assert ours.shape == theirs.shape == (xyz.shape[0], 2)
    assert np.all(np.isfinite(theirs))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)
    # the points do cover the image
    assert ours[:, 0].min() < 1e-3 and ours[:, 0].max() > WIDTH - 1e-3
    assert ours[:, 1].min() < 1e-3 and ours[:, 1].max() > HEIGHT - 1e-3


@pytest.mark.parametrize("model", MODELS)
def test_project_normalised_equals_pycolmap(model):
    xyz = _points(model, seed=1)
    uv = xyz[:, :2] / xyz[:, 2:]
    ours = cc.project_normalised(model, PARAMS[model], uv)
    theirs = _camera(model).img_from_cam(np.column_stack([uv, np.ones(len(uv))]))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)
    xy, _, _ = cc.projection_jacobians(model, PARAMS[model], uv)
    np.testing.assert_allclose(xy, theirs, rtol=0, atol=1e-9)
    xy, _, _ = cc.camera_point_jacobian(model, PARAMS[model], xyz)
    np.testing.assert_allclose(xy, theirs, rtol=0, atol=1e-9)


def test_distortion_is_modelled():
    """The distortion terms move the corners by many pixels (so the pycolmap comparison
    checks them) and principal point maps to itself."""
    for model in ("SIMPLE_RADIAL", "RADIAL", "OPENCV", "FULL_OPENCV"):
        p = PARAMS[model]
        nf = len(cc.focal_indices(model))
        pinhole = np.array(p[:nf + 2])
        pin_model = "SIMPLE_PINHOLE" if nf == 1 else "PINHOLE"
        uv = np.array([[0.6, 0.35], [0.0, 0.0]])
        d = cc.project_normalised(model, p, uv) - cc.project_normalised(pin_model, pinhole, uv)
        assert np.hypot(*d[0]) > 5.0
        np.testing.assert_array_equal(d[1], 0.0)
        np.testing.assert_allclose(cc.project_normalised(model, p, uv)[1], p[nf:nf + 2],
                                   rtol=0, atol=1e-9)


def test_full_opencv_rational_and_tangential_terms_against_hand_formula():
    fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6 = PARAMS["FULL_OPENCV"]
    u, v = 0.31, -0.22
    r2 = u * u + v * v
    R = (1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3) / (1 + k4 * r2 + k5 * r2 ** 2 + k6 * r2 ** 3)
    x = fx * (u * R + 2 * p1 * u * v + p2 * (r2 + 2 * u * u)) + cx
    y = fy * (v * R + 2 * p2 * u * v + p1 * (r2 + 2 * v * v)) + cy
    got = cc.project_normalised("FULL_OPENCV", PARAMS["FULL_OPENCV"], [[u, v]])
    np.testing.assert_allclose(got[0], [x, y], rtol=0, atol=1e-9)


def _assert_close(analytic, numeric, rtol=1e-6):
    """Entry-wise within rtol of the largest magnitude of the same Jacobian entry over
    the points (a zero entry must be zero)."""
    scale = np.maximum(np.abs(numeric).max(axis=0, keepdims=True), 1e-300)
    err = np.abs(analytic - numeric) / scale
    assert err.max() < rtol, err.max()


def _uv(model, seed):
    xyz = _points(model, n=200, seed=seed)
    return xyz[:, :2] / xyz[:, 2:]


@pytest.mark.parametrize("model", MODELS)
def test_jacobian_uv_central_differences(model):
    p = PARAMS[model]
    uv = _uv(model, 2)
    xy, J, _ = cc.projection_jacobians(model, p, uv)
    assert J.shape == (len(uv), 2, 2)
    h = 1e-6
    num = np.empty_like(J)
    for j in range(2):
        d = np.zeros(2)
        d[j] = h
        num[:, :, j] = (cc.project_normalised(model, p, uv + d)
                        - cc.project_normalised(model, p, uv - d)) / (2 * h)
    _assert_close(J, num)
    # at the principal axis: the focal lengths on the diagonal
    _, J0, _ = cc.projection_jacobians(model, p, np.zeros((1, 2)))
    nf = len(cc.focal_indices(model))
    np.testing.assert_allclose(J0[0], np.diag([p[0], p[nf - 1]]), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("model", MODELS)
def test_jacobian_params_central_differences(model):
    p = np.array(PARAMS[model])
    uv = _uv(model, 3)
    _, _, Jp = cc.projection_jacobians(model, p, uv)
    P = len(p)
    assert Jp.shape == (len(uv), 2, P)
    num = np.empty_like(Jp)
    for j in range(P):
        h = 1e-3 if j < len(cc.focal_indices(model)) + 2 else 1e-6   # pixels / dimensionless
        d = np.zeros(P)
        d[j] = h
        num[:, :, j] = (cc.project_normalised(model, p + d, uv)
                        - cc.project_normalised(model, p - d, uv)) / (2 * h)
    _assert_close(Jp, num)
    # principal point: identity
    pp = cc.principal_point_indices(model)
    np.testing.assert_array_equal(Jp[:, 0, pp[0]], 1.0)
    np.testing.assert_array_equal(Jp[:, 1, pp[1]], 1.0)
    np.testing.assert_array_equal(Jp[:, 0, pp[1]], 0.0)
    np.testing.assert_array_equal(Jp[:, 1, pp[0]], 0.0)


@pytest.mark.parametrize("model", MODELS)
def test_jacobian_xyz_central_differences(model):
    p = np.array(PARAMS[model])
    xyz = _points(model, n=200, seed=4)
    xy, Jx, Jp = cc.camera_point_jacobian(model, p, xyz)
    assert Jx.shape == (len(xyz), 2, 3) and Jp.shape == (len(xyz), 2, len(p))
    h = 1e-6 * xyz[:, 2]
    num = np.empty_like(Jx)
    for j in range(3):
        d = np.zeros_like(xyz)
        d[:, j] = h
        num[:, :, j] = (cc.project(model, p, xyz + d)
                        - cc.project(model, p, xyz - d)) / (2 * h[:, None])
    _assert_close(Jx, num)
    # the parameter derivatives are those at the normalised coordinates
    _, _, Jp_uv = cc.projection_jacobians(model, p, xyz[:, :2] / xyz[:, 2:])
    np.testing.assert_allclose(Jp, Jp_uv, rtol=1e-12, atol=1e-12)
    # scaling a point along its ray does not move its image
    np.testing.assert_allclose(np.einsum("nij,nj->ni", Jx, xyz), 0.0, atol=1e-7 * np.abs(Jx).max())


@pytest.mark.parametrize("model", MODELS)
def test_per_point_params(model):
    """params (n, P), one row per point, equal the single-camera evaluation row by row."""
    rng = np.random.default_rng(5)
    xyz = _points(model, n=30, seed=5)
    p = np.array(PARAMS[model])
    rows = p * (1 + 0.05 * rng.standard_normal((len(xyz), len(p))))
    xy, Jx, Jp = cc.camera_point_jacobian(model, rows, xyz)
    uv = xyz[:, :2] / xyz[:, 2:]
    xy2, Juv, Jp2 = cc.projection_jacobians(model, rows, uv)
    for i in range(0, len(xyz), 7):
        xy_i, Jx_i, Jp_i = cc.camera_point_jacobian(model, rows[i], xyz[i:i + 1])
        np.testing.assert_allclose(xy[i], xy_i[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(Jx[i], Jx_i[0], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(Jp[i], Jp_i[0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cc.project(model, rows[i], xyz[i:i + 1])[0], xy_i[0],
                                   rtol=0, atol=1e-9)
        _, Juv_i, Jp2_i = cc.projection_jacobians(model, rows[i], uv[i:i + 1])
        np.testing.assert_allclose(Juv[i], Juv_i[0], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(Jp2[i], Jp2_i[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(xy2, xy, rtol=0, atol=1e-9)
    theirs = np.array([pycolmap.Camera(model=model, width=WIDTH, height=HEIGHT, params=r)
                       .img_from_cam(x[None])[0] for r, x in zip(rows, xyz)])
    np.testing.assert_allclose(xy, theirs, rtol=0, atol=1e-9)


@pytest.mark.parametrize("model", ["SIMPLE_PINHOLE", "OPENCV", "FULL_OPENCV"])
def test_points_not_in_front_are_nan_like_pycolmap(model):
    xyz = np.array([[0.1, 0.2, 2.0], [0.1, 0.2, -2.0], [0.1, 0.2, 0.0], [0.1, 0.2, 1e-20],
                    [0.1, 0.2, np.nan], [0.3, -0.1, 1.0]])
    ours = cc.project(model, PARAMS[model], xyz)
    theirs = _camera(model).img_from_cam(xyz)
    bad = np.array([False, True, True, True, True, False])
    np.testing.assert_array_equal(np.isnan(ours).any(axis=1), bad)
    np.testing.assert_array_equal(np.isnan(theirs).any(axis=1), bad)
    np.testing.assert_allclose(ours[~bad], theirs[~bad], rtol=0, atol=1e-9)
    xy, Jx, Jp = cc.camera_point_jacobian(model, PARAMS[model], xyz)
    np.testing.assert_array_equal(np.isnan(xy), np.isnan(ours))
    assert np.isnan(Jx[bad]).all() and np.isnan(Jp[bad]).all()
    assert np.isfinite(Jx[~bad]).all() and np.isfinite(Jp[~bad]).all()


def test_empty_input():
    for model in MODELS:
        assert cc.project(model, PARAMS[model], np.zeros((0, 3))).shape == (0, 2)
        xy, Jx, Jp = cc.camera_point_jacobian(model, PARAMS[model], np.zeros((0, 3)))
        assert xy.shape == (0, 2) and Jx.shape == (0, 2, 3)
        assert Jp.shape == (0, 2, len(PARAMS[model]))


@pytest.mark.parametrize("name", list(cc.CAMERA_MODELS))
def test_index_groups_and_table_agree_with_pycolmap(name):
    cam = pycolmap.Camera(model=name, width=WIDTH, height=HEIGHT)
    info = cc.CAMERA_MODELS[name]
    assert int(cam.model.value) == info.id
    assert cc.CAMERA_MODELS_BY_ID[info.id] is info
    assert cam.params_info.replace(" ", "") == ",".join(info.params)
    assert cc.focal_indices(name) == list(cam.focal_length_idxs())
    assert cc.principal_point_indices(name) == list(cam.principal_point_idxs())
    assert cc.extra_indices(name) == list(cam.extra_params_idxs())
    assert list(info.metadata_params_idxs) == list(cam.metadata_params_idxs())
    assert cc.focal_indices(info.id) == cc.focal_indices(name)


def test_index_groups_of_supported_models():
    assert cc.focal_indices("SIMPLE_RADIAL") == [0]
    assert cc.principal_point_indices("SIMPLE_RADIAL") == [1, 2]
    assert cc.extra_indices("SIMPLE_RADIAL") == [3]
    assert cc.focal_indices("FULL_OPENCV") == [0, 1]
    assert cc.principal_point_indices("FULL_OPENCV") == [2, 3]
    assert cc.extra_indices("FULL_OPENCV") == list(range(4, 12))
    assert cc.extra_indices("PINHOLE") == []
    # usable as numpy indices
    p = np.array(PARAMS["OPENCV"])
    np.testing.assert_array_equal(p[cc.focal_indices("OPENCV")], [1050.0, 1043.0])


@pytest.mark.parametrize("model", ["OPENCV_FISHEYE", "FOV", "EQUIRECTANGULAR", 5])
def test_unsupported_model_raises(model):
    n = cc.num_params(model)
    for call, arg in ((cc.project, np.ones((1, 3))), (cc.project_normalised, np.zeros((1, 2))),
                      (cc.projection_jacobians, np.zeros((1, 2))),
                      (cc.camera_point_jacobian, np.ones((1, 3)))):
        with pytest.raises(ValueError) as err:
            call(model, np.ones(n), arg)
        for s in cc.SUPPORTED:
            assert s in str(err.value)


def test_unknown_model_and_bad_shapes_raise():
    with pytest.raises(ValueError, match="OPENCV"):
        cc.project("NO_SUCH_MODEL", [1.0, 2.0, 3.0], np.ones((1, 3)))
    with pytest.raises(ValueError):
        cc.focal_indices("NO_SUCH_MODEL")
    with pytest.raises(ValueError):
        cc.project(99, [1.0, 2.0, 3.0], np.ones((1, 3)))
    with pytest.raises(ValueError, match="4 parameters"):
        cc.project("SIMPLE_RADIAL", [1.0, 2.0, 3.0], np.ones((1, 3)))
    with pytest.raises(ValueError):
        cc.project("SIMPLE_RADIAL", np.ones((2, 4)), np.ones((3, 3)))
    with pytest.raises(ValueError):
        cc.project("PINHOLE", [1.0, 1.0, 0.0, 0.0], np.ones((3, 2)))
    with pytest.raises(ValueError):
        cc.projection_jacobians("PINHOLE", [1.0, 1.0, 0.0, 0.0], np.ones(2))
