"""DBAT's published results reproduced by the reference adjustment
(benchmarks/closerange_reference.py: snoop's readers + snoop.geometry.brown +
Gauss-Newton). Every expected number is read from DBAT's own result files in
../shared/cases/real and compared to its printed digits; the tests skip when the data
are absent. Roma (26 321 points, ~10 s) is marked slow: it runs with ``-m slow``."""
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.closerange_reference import (DATA, REPORTS, Conventions, ReferenceBundle, agrees,  # noqa: E402
                                             load, read_dbat_report)

pytestmark = pytest.mark.skipif(not all(p.exists() for p in REPORTS.values()),
                                reason=f"DBAT's demo data and reports not found in {DATA} (../shared/cases/real)")

_cache = {}


def solved(name, conventions=Conventions()):
    key = (name, conventions)
    if key not in _cache:
        _cache[key] = ReferenceBundle(load(name), conventions).solve()
    return _cache[key]


def check_global(name):
    rep, res = read_dbat_report(REPORTS[name]), solved(name)
    assert res.converged
    assert agrees(res.sigma0, rep["sigma0"]), (res.sigma0, rep["sigma0"])
    # DBAT's "Last error" is sqrt(v'Pv): one more digit of sigma0
    assert agrees(np.sqrt(res.vtpv), rep["last_error"]), (np.sqrt(res.vtpv), rep["last_error"])
    assert res.redundancy == int(rep["redundancy"]) and res.u == int(rep["params"])
    return rep, res


def check_eo(rep, res):
    """Every photo's EO to DBAT's printed digits (6 decimals; within one unit of the last
    digit: DBAT stops at a relative change of 1e-6) and their deviations (3 digits)."""
    for pid, vals in rep["photos"].items():
        eo = res.eo[pid]
        mine = dict(zip(("Xc", "Yc", "Zc", "Omega", "Phi", "Kappa"), [*eo[:3], *np.degrees(eo[3:])]))
        sig = dict(zip(("Xc", "Yc", "Zc", "Omega", "Phi", "Kappa"), [*res.eo_sigmas[pid][:3],
                                                                      *np.degrees(res.eo_sigmas[pid][3:])]))
        for k, (value, dev) in vals.items():
            v = mine[k]
            if k == "Kappa":       # DBAT prints kappa outside (-180, 180] at times
                v += 360.0 * round((float(value) - v) / 360.0)
            assert agrees(v, value, ulps=1.0), (pid, k, v, value)
            if dev is None:
                assert sig[k] == 0.0, (pid, k)            # fixed by the datum
            else:
                assert agrees(sig[k], dev), (pid, k, sig[k], dev)


# -- camcal: self-calibration, PhotoModeler export ------------------------------------------------------
def test_camcal_sigma0_and_redundancy():
    check_global("camcal")


def test_camcal_camera_to_every_printed_digit():
    """cc 7.457, px 3.61546, py 2.61329, K1 4.58861e-3, K2 -4.51351e-5, K3 -2.05253e-6,
    P1 -6.12803e-5, P2 -4.41172e-5, as 3.89598e-4 and their deviations."""
    rep, res = read_dbat_report(REPORTS["camcal"]), solved("camcal")
    mine, sig = res.dbat_camera(), res.camera_sigmas["1"]
    for k, (value, dev) in rep["camera"].items():
        assert agrees(mine[k], value), (k, mine[k], value)
        if dev is not None:
            assert agrees(sig[k], dev), (k, sig[k], dev)
        else:
            assert k not in sig                             # skew: not estimated


def test_camcal_exterior_orientation_and_residuals():
    rep, res = read_dbat_report(REPORTS["camcal"]), solved("camcal")
    check_eo(rep, res)
    assert agrees(res.image_rms_px, rep["point_rms_px"])    # "Overall point RMS: 0.216 pixels"


# -- sxb: aerial, weighted control, check points ------------------------------------------------------------
def test_sxb_sigma0_and_redundancy():
    check_global("sxb")


def test_sxb_exterior_orientation():
    rep, res = read_dbat_report(REPORTS["sxb"]), solved("sxb")
    check_eo(rep, res)
    assert agrees(res.image_rms_px, rep["point_rms_px"])    # 1.101 pixels


def test_sxb_control_and_check_points():
    rep, res = read_dbat_report(REPORTS["sxb"]), solved("sxb")
    for pid, xyz in rep["ctrl_posterior"].items():
        for v, t in zip(res.points[pid], xyz):
            assert agrees(v, t), (pid, v, t)
    for pid, xyz in rep["check_posterior"].items():
        for v, t in zip(res.points[pid], xyz):
            assert agrees(v, t), (pid, v, t)
    for pid, d in rep["check_diff"].items():                # 351 (0.167, 0.008, -0.459) ...
        for v, t in zip(res.check_residuals[pid], d):
            assert agrees(v, t), (pid, v, t)
    rms = np.sqrt(np.mean([v @ v for v in res.control_residuals.values()]))
    assert agrees(rms, rep["ctrl_rms"])                     # 0.035


# -- the conventions that matter: alternatives do not reproduce DBAT -----------------------------------------
def test_distortion_centre_must_be_the_estimated_principal_point():
    rep = read_dbat_report(REPORTS["camcal"])
    alt = solved("camcal", Conventions(distortion_centre="initial"))
    assert not agrees(alt.sigma0, rep["sigma0"], ulps=1.0)
    assert not agrees(alt.dbat_camera()["cc"], rep["camera"]["cc"][0], ulps=1.0)


def test_pixel_size_is_square_from_the_sensor_height():
    # the same sigma0 (a change of image unit), other cc and K
    rep = read_dbat_report(REPORTS["camcal"])
    alt = solved("camcal", Conventions(pixel_size="width"))
    assert agrees(alt.sigma0, rep["sigma0"])
    assert not agrees(alt.dbat_camera()["cc"], rep["camera"]["cc"][0], ulps=1.0)
    assert not agrees(alt.dbat_camera()["K1"], rep["camera"]["K1"][0], ulps=1.0)


def test_pixel_coordinates_are_not_shifted_by_half_a_pixel():
    rep = read_dbat_report(REPORTS["sxb"])      # fixed interior orientation: the shift shows
    alt = solved("sxb", Conventions(pixel_origin=0.5))
    assert not agrees(np.sqrt(alt.vtpv), rep["last_error"], ulps=1.0)


# -- roma: 26 321 points, datum by EO ------------------------------------------------------------------------
@pytest.mark.slow         # roma (26 321 points, ~10 s): python -m pytest -m slow
def test_roma_sigma0_camera_and_eo():
    from snoop.io.dbat import XmlDoc
    rep, res = check_global("roma")
    mine, sig = res.dbat_camera(), res.camera_sigmas["1"]
    for k, (value, dev) in rep["camera"].items():
        assert agrees(mine[k], value), (k, mine[k], value)
        if dev is not None:
            assert agrees(sig[k], dev), (k, sig[k], dev)
    # DBAT's result camera file has all digits: agreement to ~1e-9 relative
    cam = XmlDoc(DATA / "dbat-roma" / "raw" / "EOS5DMarkII-result.xml").root.find("cameras/camera")
    px, py = (float(v) for v in cam.find("pp").text.split(","))
    k1, k2 = (float(v) for v in cam.find("K").text.split(",")[:2])
    for k, v in (("cc", float(cam.find("cc").text)), ("px", px), ("py", py), ("K1", k1), ("K2", k2)):
        assert abs(mine[k] - v) <= 1e-4 * sig[k], (k, mine[k], v)
    check_eo(rep, res)
