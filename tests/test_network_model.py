"""The network model on synthetic networks: Jacobians against finite differences for
every observation kind and axes orientation, the axes / angle-sense conventions from
first principles, the stochastic model as Gama defines it, datum defects."""
from __future__ import annotations

import math

import numpy as np
import pytest

from network_reference import case_paths
from snoop.adjustment import adjust
from snoop.data.network import ARCSEC, CC, GON, MM
from snoop.errors import DatumDefect
from snoop.io.gama import read_gama
from snoop.models.network import NetworkModel

AXES = ["ne", "sw", "es", "wn", "en", "nw", "se", "ws"]
EAST_NORTH = {"n": (0.0, 1.0), "s": (0.0, -1.0), "e": (1.0, 0.0), "w": (-1.0, 0.0)}


def xy_of(axes, east, north):
    """(x, y) of a point `east` metres east and `north` metres north of the origin."""
    ex, ey = EAST_NORTH[axes[0]], EAST_NORTH[axes[1]]     # geographic (E, N) of the x / y axes
    # (E, N) = x * ex + y * ey  ->  solve for x, y
    m = np.array([[ex[0], ey[0]], [ex[1], ey[1]]])
    return np.linalg.solve(m, [east, north])


def gkf(body, axes="ne", angles="left-handed", po_attrs=""):
    return f"""<?xml version="1.0" ?>
<gama-local xmlns="http://www.gnu.org/software/gama/gama-local">
<network axes-xy="{axes}" angles="{angles}">
<parameters sigma-apr="10" />
<points-observations {po_attrs}>
{body}
</points-observations>
</network>
</gama-local>
"""


def all_kinds(axes, angles):
    pts = {"A": (0, 0, 100), "B": (500, 100, 110), "C": (300, 400, 120), "D": (-200, 350, 95), "E": (100, -300, 90)}
    lines = []
    for pid, (e, n, z) in pts.items():
        x, y = xy_of(axes, e, n)
        flags = 'fix="xyz"' if pid in "AB" else ('fix="z" adj="xy"' if pid == "E" else 'adj="xyz"')
        lines.append(f'<point id="{pid}" x="{x:.4f}" y="{y:.4f}" z="{z}" {flags} />')
    lines += [
        '<obs from="A">',
        '  <direction to="B" val="0" stdev="10" /> <direction to="C" val="50" stdev="10" />',
        '  <direction to="D" val="300" stdev="10" /> <direction to="E" val="150-30-0" stdev="3" />',
        '  <distance to="C" val="500" stdev="3" />',
        '  <s-distance to="D" val="403" stdev="3" from_dh="1.5" to_dh="1.7" />',
        '  <z-angle to="C" val="96" stdev="20" from_dh="1.5" to_dh="1.6" />',
        '</obs>',
        '<obs from="C">',
        '  <direction to="A" val="0" stdev="10" /> <direction to="E" val="20" stdev="10" />',
        '  <angle bs="A" fs="D" val="100" stdev="15" /> <azimuth to="B" val="170" stdev="10" />',
        '  <distance to="E" val="710" stdev="3" /> <s-distance to="D" val="503" stdev="3" />',
        '</obs>',
        '<height-differences> <dh from="A" to="C" val="20" stdev="2" /> <dh from="C" to="D" val="-25" dist="1.2" />'
        '</height-differences>',
        '<vectors> <vec from="B" to="D" dx="-700" dy="250" dz="-15" />',
        '<cov-mat dim="3" band="2"> 9 1 0.5 8 0.7 10 </cov-mat> </vectors>',
        '<coordinates> <point id="D" x="-200" y="350" z="95" />',
        '<cov-mat dim="3" band="1"> 25 2 25 1 30 </cov-mat> </coordinates>',
    ]
    return gkf("\n".join(lines), axes, angles)


@pytest.mark.parametrize("axes,angles", [(a, "left-handed") for a in AXES] + [("en", "right-handed"),
                                                                               ("ne", "right-handed"),
                                                                               ("sw", "right-handed")])
def test_jacobian_against_finite_differences(tmp_path, axes, angles):
    path = tmp_path / "all.gkf"
    path.write_text(all_kinds(axes, angles))
    model = NetworkModel(read_gama(path))
    kinds = set(model.observations.kind)
    assert kinds >= {"direction", "distance", "angle", "s-distance", "z-angle", "azimuth", "height-diff",
                     "vector", "coordinate"}
    rng = np.random.default_rng(7)
    x0 = model.parameters.initial + rng.normal(0, 0.05, len(model.parameters))
    f0, jac = model.evaluate(x0)
    model.observations.observed = f0.copy()          # angles wrap next to the value
    jac = jac.toarray()
    num = np.zeros_like(jac)
    for j in range(len(x0)):
        h = 1e-4 if model.parameters.name[j] != "orientation" else 1e-7
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        num[:, j] = (model.evaluate(xp)[0] - model.evaluate(xm)[0]) / (2 * h)
    for kind in kinds:
        rows = model.observations.kind == kind
        scale = np.abs(jac[rows]).max()
        assert np.abs(jac[rows] - num[rows]).max() < 1e-6 * max(scale, 1e-12), kind
    # one test unit per scalar, a vector's and a coordinate point's components share one
    obs = model.observations
    for kind in ("vector", "coordinate"):
        assert len(set(obs.test_unit[obs.kind == kind])) == 1
    scalar = ~np.isin(obs.kind, ["vector", "coordinate"])
    assert len(set(obs.test_unit[scalar])) == scalar.sum()
    # the cluster covariances: converted from mm^2, sigma = sqrt(diag)
    assert len(model.covariance_blocks) == 2
    rows, cov = model.covariance_blocks[0]
    np.testing.assert_allclose(cov * 1e6, [[9, 1, 0.5], [1, 8, 0.7], [0.5, 0.7, 10]])
    rows, cov = model.covariance_blocks[1]
    np.testing.assert_allclose(cov * 1e6, [[25, 2, 0], [2, 25, 1], [0, 1, 30]])
    assert obs.sigma[rows] == pytest.approx(np.sqrt([25e-6, 25e-6, 30e-6]))


@pytest.mark.parametrize("axes", AXES)
@pytest.mark.parametrize("angles", ["left-handed", "right-handed"])
def test_axes_and_angle_sense_from_first_principles(tmp_path, axes, angles):
    """B due east, C due north of A (geographically), whatever the axes: the azimuth A->B
    is 100 gon clockwise from north (left-handed angles) or 300 gon (counterclockwise);
    the angle at A from C to B likewise; the direction set's bearing differences too."""
    b, c = xy_of(axes, 100, 0), xy_of(axes, 0, 100)
    d = xy_of(axes, 70, 70)
    rb, rd = (100, 50) if angles == "left-handed" else (300, 350)
    body = f"""
<point id="A" x="0" y="0" fix="xy" /> <point id="B" x="{b[0]}" y="{b[1]}" fix="xy" />
<point id="C" x="{c[0]}" y="{c[1]}" fix="xy" /> <point id="D" x="{d[0]}" y="{d[1]}" adj="xy" />
<obs from="A"> <azimuth to="B" val="100" stdev="10" /> <angle bs="C" fs="B" val="100" stdev="10" />
  <direction to="C" val="0" stdev="10" /> <direction to="B" val="{rb}" stdev="10" />
  <direction to="D" val="{rd}" stdev="10" /> <distance to="D" val="98.99" stdev="2" /> </obs>
<obs from="B"> <distance to="D" val="76.16" stdev="2" /> </obs>
"""
    path = tmp_path / "conv.gkf"
    path.write_text(gkf(body, axes, angles))
    model = NetworkModel(read_gama(path))
    f, _ = model.evaluate(model.parameters.initial)
    obs = model.observations
    expect = 100.0 if angles == "left-handed" else 300.0
    az = f[obs.kind == "azimuth"][0] / GON % 400
    ang = f[obs.kind == "angle"][0] / GON % 400
    assert az == pytest.approx(expect, abs=1e-9)
    assert ang == pytest.approx(expect, abs=1e-9)
    dirs = f[obs.kind == "direction"] / GON
    assert (dirs[1] - dirs[0]) % 400 == pytest.approx(expect, abs=1e-9)
    assert (dirs[2] - dirs[0]) % 400 == pytest.approx(50.0 if angles == "left-handed" else 350.0, abs=1e-9)
    # the approximate orientation makes the first direction its observed value 0
    assert abs(((dirs[0] + 200) % 400) - 200) < 1e-9
    # D: adjusted from consistent observations stays where it is
    res = adjust(model, model.sigma0_apriori)
    assert res.converged


def test_stochastic_model_as_gama_reads_it(tmp_path):
    """Defaults of <points-observations>: distance a + b D^c (mm, D in km), directions
    etc. in cc; d-m-s angles with stdev in arc seconds; levelling sigma_apr sqrt(km)."""
    body = """
<point id="A" x="0" y="0" z="0" fix="xyz" /> <point id="B" x="1500" y="0" z="5" adj="xyz" />
<point id="C" x="0" y="2500" z="8" adj="xyz" />
<obs from="A"> <direction to="B" val="0" /> <direction to="C" val="100" />
  <direction to="C" val="100" stdev="7" />
  <distance to="B" val="1500" /> <distance to="C" val="2500" stdev="4" /> <s-distance to="C" val="2500.01" />
  <angle bs="B" fs="C" val="90-0-0" /> <angle bs="B" fs="C" val="90-0-0.5" stdev="2" />
  <z-angle to="B" val="99.8" /> <azimuth to="B" val="0" /> </obs>
<obs from="B"> <distance to="C" val="2915.48" /> </obs>
<height-differences> <dh from="A" to="B" val="5" dist="2.25" /> <dh from="A" to="C" val="8" stdev="3" />
</height-differences>
"""
    po = ('distance-stdev="2 3 1.5" direction-stdev="10" angle-stdev="12" zenith-angle-stdev="30" '
          'azimuth-stdev="40"')
    path = tmp_path / "sigma.gkf"
    path.write_text(gkf(body, po_attrs=po))
    net = read_gama(path)
    model = NetworkModel(net)
    obs = model.observations
    sig = obs.sigma
    kinds = list(obs.kind)
    d = [i for i, k in enumerate(kinds) if k == "distance"]
    assert sig[d[0]] == pytest.approx((2 + 3 * 1.5 ** 1.5) * MM)
    assert sig[d[1]] == pytest.approx(4 * MM)
    assert sig[d[2]] == pytest.approx((2 + 3 * 2.91548 ** 1.5) * MM)
    sd = kinds.index("s-distance")
    assert sig[sd] == pytest.approx((2 + 3 * 2.50001 ** 1.5) * MM)
    di = [i for i, k in enumerate(kinds) if k == "direction"]
    assert sig[di] == pytest.approx([10 * CC, 10 * CC, 7 * CC])
    an = [i for i, k in enumerate(kinds) if k == "angle"]
    assert sig[an[0]] == pytest.approx(12 * CC)
    assert sig[an[1]] == pytest.approx(2 * math.pi / (180 * 3600))
    assert obs.observed[an[1]] == pytest.approx((90 + 0.5 / 3600) * math.pi / 180)
    assert sig[kinds.index("z-angle")] == pytest.approx(30 * CC)
    assert sig[kinds.index("azimuth")] == pytest.approx(40 * CC)
    dh = [i for i, k in enumerate(kinds) if k == "height-diff"]
    assert sig[dh] == pytest.approx([10 * math.sqrt(2.25) * MM, 3 * MM])
    # Gama's manual: 1 arc second = 1 cc / 0.324
    assert ARCSEC == pytest.approx(CC / 0.324)


def test_free_network_without_constrained_points_is_a_datum_defect(tmp_path):
    gkf_path, _ = case_paths("wolf-free")
    text = gkf_path.read_text().replace("adj='XY'", "adj='xy'")
    path = tmp_path / "free.gkf"
    path.write_text(text)
    with pytest.raises(DatumDefect) as exc:
        NetworkModel(read_gama(path))
    assert "free network" in str(exc.value) and "translation x" in str(exc.value)
    assert "rotation" in str(exc.value)


def test_point_not_determined_is_named(tmp_path):
    gkf_path, _ = case_paths("benning83")
    text = gkf_path.read_text().replace(
        "<obs>\n<distance", '<obs from="1"><direction to="Q" val="10" stdev="10" />'
        '<direction to="3" val="50.001" stdev="10" /></obs>\n<obs>\n<distance')
    text = text.replace("<point id='4'", "<point id='Q' x='300' y='300' adj='xy' />\n<point id='4'")
    path = tmp_path / "und.gkf"
    path.write_text(text)
    with pytest.raises(DatumDefect) as exc:
        NetworkModel(read_gama(path))
    assert "point Q" in str(exc.value)
    assert any("point Q" in p for p in exc.value.parameters)


def test_single_direction_set_is_passive_as_in_gama(tmp_path):
    gkf_path, _ = case_paths("gama-local")
    text = gkf_path.read_text().replace(
        '<obs from="424">\n   <direction to=  "1" val=  "0.0000" />\n',
        '<obs from="424">\n')
    path = tmp_path / "single.gkf"
    path.write_text(text)
    net = read_gama(path)
    model = NetworkModel(net)
    assert len(model.removed) == 1 and "single direction" in model.removed[0][1]
    assert "station 424" not in set(model.parameters.block)
    assert len(model.observations) == len(net.observations) - 1


def test_levelling_is_linear_and_directions_are_not():
    from network_reference import load
    _, lev, _ = load("ghilani-12-6-levelling")
    _, hor, _ = load("gama-local")
    assert lev.linear and not hor.linear
    assert hor.convergence_tolerance.max() == 1e-7
    assert hor.convergence_tolerance[list(hor.orientation_parameter.values())].max() == 1e-9
    # point blocks handed to the core never share an observation
    blocks = hor.parameters.point_blocks
    assert blocks
    _, jac = hor.evaluate(hor.parameters.initial)
    jac = jac.tocsc()
    owner = {}
    for k, b in enumerate(blocks):
        for j in b:
            owner[j] = k
    for r in range(jac.shape[0]):
        cols = jac.tocsr()[r].indices
        assert len({owner[j] for j in cols if j in owner}) <= 1
    assert set(hor.point_parameters) == {f"{p}" for p in (403, 407, 409, 411, 413, 416, 418, 420, 422, 424)}


def test_vector_antenna_heights_reduce_dz(tmp_path):
    body = """
<point id="A" x="0" y="0" z="0" fix="xyz" /> <point id="B" x="100" y="50" z="10" adj="xyz" />
<vectors> <vec from="A" to="B" dx="100" dy="50" dz="10" from_dh="1.5" to_dh="1.2" />
<cov-mat dim="3" band="0"> 4 4 9 </cov-mat> </vectors>
"""
    path = tmp_path / "vec.gkf"
    path.write_text(gkf(body))
    model = NetworkModel(read_gama(path))
    np.testing.assert_allclose(model.raw_observed, [100, 50, 10])
    # antennas 1.5 m above A, 1.2 m above B: the marks' dz is 0.3 m larger
    np.testing.assert_allclose(model.observations.observed, [100, 50, 10.3])
    res = adjust(model, model.sigma0_apriori)
    np.testing.assert_allclose(model.coordinates(res.x)[1], [100, 50, 10.3], atol=1e-12)


def _exact_network(tmp_path):
    """Points without coordinates placed by intersection (N1), free station (N2),
    resection (N3), levelling and trigonometric heights; exact observations computed
    here with the geodetic convention of axes ne / left-handed: bearing = atan2(dy, dx)."""
    true = {"F1": (0.0, 0.0, 100.0), "F2": (1000.0, 0.0, 105.0), "F3": (500.0, 900.0, 110.0),
            "N1": (600.0, 350.0, 112.0), "N2": (-300.0, 500.0, 98.0), "N3": (450.0, -400.0, 101.0)}

    def brg(a, b):
        return math.atan2(true[b][1] - true[a][1], true[b][0] - true[a][0]) / GON % 400

    def dist(a, b):
        return math.hypot(true[b][0] - true[a][0], true[b][1] - true[a][1])

    lines = []
    for p, (x, y, z) in true.items():
        if p.startswith("F"):
            lines.append(f'<point id="{p}" x="{x}" y="{y}" z="{z}" fix="xyz" />')
        else:
            lines.append(f'<point id="{p}" adj="xyz" />')

    def dset(st, targets, omega=37.0):
        return "".join(f'<direction to="{t}" val="{(brg(st, t) - omega) % 400:.12f}" />' for t in targets)

    lines.append(f'<obs from="F1">{dset("F1", ["F2", "N1", "N3"])}</obs>')
    lines.append(f'<obs from="F2">{dset("F2", ["F1", "N1", "F3"])}</obs>')
    lines.append(f'<obs from="N2">{dset("N2", ["F1", "F3", "N1"])}'
                 f'<distance to="F1" val="{dist("N2", "F1"):.12f}" /><distance to="F3" val="{dist("N2", "F3"):.12f}" />'
                 '</obs>')
    lines.append(f'<obs from="N3">{dset("N3", ["F1", "F2", "F3", "N1"])}</obs>')
    dh = lambda a, b: true[b][2] - true[a][2]  # noqa: E731
    lines.append(f'<height-differences><dh from="F1" to="N2" val="{dh("F1", "N2"):.12f}" dist="0.6" />'
                 f'<dh from="N3" to="F2" val="{dh("N3", "F2"):.12f}" stdev="1" /></height-differences>')
    s = math.hypot(dist("F3", "N1"), dh("F3", "N1"))
    zen = math.atan2(dist("F3", "N1"), dh("F3", "N1") + 1.55 - 1.40) / GON
    s_i = math.hypot(dist("F3", "N1"), dh("F3", "N1") + 1.55 - 1.40)
    lines.append(f'<obs from="F3"><s-distance to="N1" val="{s_i:.12f}" from_dh="1.40" to_dh="1.55" />'
                 f'<z-angle to="N1" val="{zen:.12f}" from_dh="1.40" to_dh="1.55" /></obs>')
    path = tmp_path / "exact.gkf"
    path.write_text(gkf("\n".join(lines), po_attrs='distance-stdev="2" direction-stdev="5" '
                                                    'zenith-angle-stdev="10"'))
    return path, true, s


def test_approximate_coordinates_intersection_free_station_resection_heights(tmp_path):
    path, true, s = _exact_network(tmp_path)
    model = NetworkModel(read_gama(path))
    for p, t in true.items():
        np.testing.assert_allclose(model.approximate[p], t, atol=1e-6, err_msg=p)
    res = adjust(model, model.sigma0_apriori)
    assert res.converged and res.iterations <= 2
    assert np.abs(res.v).max() < 1e-8
    # the slope distance is reduced to the marks: exactly the true mark-to-mark value
    assert model.observations.observed[model.observations.kind == "s-distance"][0] == pytest.approx(s, abs=1e-9)


def test_unobserved_coordinates_get_no_unknowns(tmp_path):
    body = """
<point id="A" x="0" y="0" fix="xy" /> <point id="B" x="100" y="0" fix="xy" />
<point id="C" x="50" y="80" z="10" adj="xyz" /> <point id="D" x="1" y="2" adj="xy" />
<obs from="A"> <distance to="C" val="94.34" stdev="2" /> </obs>
<obs from="B"> <distance to="C" val="94.34" stdev="2" /> </obs>
"""
    path = tmp_path / "unobs.gkf"
    path.write_text(gkf(body))
    model = NetworkModel(read_gama(path))
    assert list(model.parameters.name) == ["x", "y"]
    assert set(model.point_parameters) == {"C"}
    assert any("point C: coordinate z" in w for w in model.warnings)
    assert any("point D" in w for w in model.warnings)
