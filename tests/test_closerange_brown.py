"""The Brown camera model (snoop.geometry.brown): derivatives against central
differences, the inverse, units, and the formulas written out independently."""
import numpy as np
import pytest

from snoop.geometry.brown import (PARAMETERS, BrownCamera, correct, dbat_camera, dbat_values, distort,
                                  from_dbat_pixels, residuals, to_dbat_pixels)

# a camera like DBAT's camcal result (mm), with skew switched on to test its terms too
CAM = BrownCamera(7.457, 3.61546, -2.61329, (4.58861e-3, -4.51351e-5, -2.05253e-6), (-6.12803e-5, -4.41172e-5),
                  3.89598e-4, 2e-4)


def points(n=40, seed=3):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 7.25, n)             # DBAT image system: x = col s, y = -row s
    y = -rng.uniform(0.0, 5.44, n)
    uvw = np.column_stack([rng.normal(0, 0.4, n), rng.normal(0, 0.3, n), -rng.uniform(1.0, 2.0, n)])
    return x, y, uvw


# central-difference steps: large enough against rounding (the terms are tiny in mm),
# small against curvature (K and P enter linearly)
STEP = {"c": 1e-5, "xp": 1e-6, "yp": 1e-6, "K1": 1e-7, "K2": 1e-9, "K3": 1e-11, "P1": 1e-7, "P2": 1e-7,
        "aspect": 1e-7, "skew": 1e-7}


def central(fun, v0, k):
    h = STEP[PARAMETERS[k]]
    vp, vm = v0.copy(), v0.copy()
    vp[k] += h
    vm[k] -= h
    return (fun(vp) - fun(vm)) / (2 * h)


@pytest.mark.parametrize("k", range(len(PARAMETERS)))
def test_residual_derivatives_against_central_differences(k):
    x, y, uvw = points()
    res = residuals(x, y, CAM, uvw)
    fd = central(lambda v: residuals(x, y, BrownCamera.from_vector(v), uvw).v, CAM.vector(), k)
    scale = max(np.abs(fd).max(), 1e-12)
    assert np.abs(res.d_params[:, :, k] - fd).max() <= 1e-7 * scale, PARAMETERS[k]


def test_correction_does_not_depend_on_c_and_projection_does():
    x, y, uvw = points()
    cor = correct(x, y, CAM)
    assert np.all(cor.d_params[:, :, 0] == 0)
    res = residuals(x, y, CAM, uvw)
    np.testing.assert_allclose(res.d_params[:, 0, 0], -uvw[:, 0] / uvw[:, 2])
    np.testing.assert_allclose(res.d_params[:, 1, 0], -uvw[:, 1] / uvw[:, 2])


def test_principal_point_moves_the_distortion_centre():
    # the derivative w.r.t. xp is not -1: the distortion is evaluated around xp
    x, y, _ = points()
    cor = correct(x, y, CAM)
    assert np.abs(cor.d_params[:, 0, 1] + 1).max() > 1e-2
    # shifting the measurements and the principal point together changes nothing
    shifted = CAM.with_values(xp=CAM.xp + 1.0, yp=CAM.yp - 2.0)
    c2 = correct(x + 1.0, y - 2.0, shifted)
    np.testing.assert_allclose(c2.x, cor.x, atol=1e-12)
    np.testing.assert_allclose(c2.y, cor.y, atol=1e-12)


def test_derivatives_wrt_measurements_and_uvw():
    x, y, uvw = points()
    res = residuals(x, y, CAM, uvw)
    h = 1e-6
    for j, (dx, dy) in enumerate(((h, 0.0), (0.0, h))):
        fd = (residuals(x + dx, y + dy, CAM, uvw).v - residuals(x - dx, y - dy, CAM, uvw).v) / (2 * h)
        np.testing.assert_allclose(res.d_xy[:, :, j], fd, rtol=1e-6, atol=1e-9)
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1e-6
        fd = (residuals(x, y, CAM, uvw + e).v - residuals(x, y, CAM, uvw - e).v) / 2e-6
        np.testing.assert_allclose(res.d_uvw[:, :, j], fd, rtol=1e-6, atol=1e-9)


def test_formulas_written_out():
    """Brown (1971) in its textbook form: radial dr = K1 r^3 + K2 r^5 + K3 r^7 along the
    radius, decentering P1 (r^2 + 2x^2) + 2 P2 xy, 2 P1 xy + P2 (r^2 + 2y^2)."""
    x, y, _ = points()
    cam = CAM.with_values(skew=0.0)
    a = (1 + cam.aspect) * (x - cam.xp)
    b = y - cam.yp
    r = np.hypot(a, b)
    k1, k2, k3 = cam.K
    p1, p2 = cam.P
    dr = k1 * r ** 3 + k2 * r ** 5 + k3 * r ** 7
    xc = a + dr * a / r + p1 * (r * r + 2 * a * a) + 2 * p2 * a * b
    yc = b + dr * b / r + 2 * p1 * a * b + p2 * (r * r + 2 * b * b)
    cor = correct(x, y, cam)
    np.testing.assert_allclose(cor.x, xc, rtol=0, atol=1e-13)
    np.testing.assert_allclose(cor.y, yc, rtol=0, atol=1e-13)
    # skew: x' = x + skew y after the distortion
    cs = correct(x, y, CAM)
    np.testing.assert_allclose(cs.x, xc + CAM.skew * yc, atol=1e-13)


def test_distort_inverts_correct():
    x, y, _ = points()
    cor = correct(x, y, CAM)
    xx, yy = distort(cor.x, cor.y, CAM)
    np.testing.assert_allclose(xx, x, atol=1e-10)
    np.testing.assert_allclose(yy, y, atol=1e-10)


def test_change_of_unit():
    x, y, uvw = points()
    f = 1e-3        # mm -> m
    cam_m = CAM.in_unit(f)
    assert cam_m.K[0] == pytest.approx(CAM.K[0] / f ** 2) and cam_m.P[1] == pytest.approx(CAM.P[1] / f)
    np.testing.assert_allclose(residuals(x * f, y * f, cam_m, uvw).v, residuals(x, y, CAM, uvw).v * f,
                               rtol=1e-10, atol=1e-18)


def test_dbat_conventions():
    cam = dbat_camera(7.457, 3.61546, 2.61329)
    assert cam.yp == -2.61329 and dbat_values(cam)["py"] == 2.61329
    x, y = from_dbat_pixels([0.0, 2272.0], [0.0, 1704.0], 0.0031911)
    assert x[1] == pytest.approx(2272 * 0.0031911) and y[1] == pytest.approx(-1704 * 0.0031911)
    c, r = to_dbat_pixels(x, y, 0.0031911)
    np.testing.assert_allclose([c, r], [[0, 2272], [0, 1704]])


def test_vector_roundtrip_and_names():
    assert BrownCamera.from_vector(CAM.vector()) == CAM
    assert CAM.with_values(K2=1.0).K == (CAM.K[0], 1.0, CAM.K[2])
    with pytest.raises(KeyError):
        CAM.with_values(K4=1.0)
    with pytest.raises(ValueError):
        BrownCamera(1.0, K=(1, 2, 3, 4))
