"""Issue 23, items 3 and 5: a user's first hour with networks.

* a plain case whose points.csv marks no point ``adj`` is a one-line input error
  (exit 2), not an internal error;
* a small 2-D network with fewer coordinate unknowns than candidate datum motions
  adjusts (the same coordinates as an independent least squares), or is a datum
  defect (exit 3) when it is free;
* the X, Y and Z rows of a correlated GNSS vector are one part: the covariance
  couples them (the numbers are those of an independent GLS)."""
from __future__ import annotations

import numpy as np
import pytest

from snoop import registry
from snoop.cli import main
from snoop.errors import DatumDefect, InputError
from snoop.io.network import read_gama_case
from snoop.synthetic.network import gnss_network

TOML = """[case]
name = "first-hour"
model = "network"

[files]
points = "points.csv"
observations = "observations.csv"

[stochastic]
sigma0 = 1.0
"""

FIXED = {"A": (0.0, 0.0), "B": (100.0, 0.0)}
NEW = {"C": (30.0, 80.0), "D": (80.0, 70.0)}
PAIRS = [("A", "C"), ("B", "C"), ("A", "D"), ("B", "D"), ("C", "D"), ("A", "B")]
NOISE_MM = [1.5, -2.0, 0.7, 2.4, -1.1, 0.3]
STDEV_MM = 2.0


def _observed():
    xy = {**FIXED, **NEW}
    return [float(np.hypot(*np.subtract(xy[b], xy[a]))) + e * 1e-3 for (a, b), e in zip(PAIRS, NOISE_MM)]


def _write(directory, points, pairs=PAIRS, values=None):
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "case.toml").write_text(TOML)
    (directory / "points.csv").write_text("\n".join(points) + "\n")
    values = _observed() if values is None else values
    rows = ["kind,from,to,val,stdev"] + [f"distance,{a},{b},{v!r},{STDEV_MM}" for (a, b), v in zip(pairs, values)]
    (directory / "observations.csv").write_text("\n".join(rows) + "\n")
    return directory


# -- item 3 (a): no adjusted point -------------------------------------------------------
@pytest.mark.parametrize("points, needle", [
    (["id,x,y,fix", "A,0,0,xy", "B,100,0,xy", "C,30,80,", "D,80,70,"], "no column 'adj'"),
    (["id,x,y,fix,adj", "A,0,0,xy,", "B,100,0,xy,", "C,30,80,,", "D,80,70,,"], "no point is adjusted"),
], ids=["no-adj-column", "empty-adj-column"])
def test_points_without_adj_is_a_one_line_input_error(tmp_path, capsys, points, needle):
    d = _write(tmp_path / "case", points)
    with pytest.raises(InputError) as exc:
        registry.read_case(d)
    assert exc.value.path == str(d / "points.csv") and exc.value.line == 1
    assert needle in exc.value.message and "nothing to adjust" in exc.value.message
    assert main(["adjust", str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"snoop: error: {d / 'points.csv'}:1: ")
    assert "internal error" not in err[0]


def test_gama_network_without_adjusted_points_is_an_input_error(tmp_path, capsys):
    gkf = tmp_path / "noadj.gkf"
    gkf.write_text("""<?xml version="1.0" ?>
<gama-local xmlns="http://www.gnu.org/software/gama/gama-local">
<network axes-xy="ne"><parameters sigma-apr="1" />
<points-observations distance-stdev="2">
<point id="A" x="0" y="0" fix="xy"/><point id="B" x="100" y="0" fix="xy"/><point id="C" x="50" y="80"/>
<obs><distance from="A" to="C" val="94.34"/><distance from="B" to="C" val="94.34"/>
<distance from="A" to="B" val="100.0"/></obs>
</points-observations></network></gama-local>
""")
    with pytest.raises(InputError, match="nothing to adjust"):
        registry.adjust_case(read_gama_case(gkf))
    assert main(["adjust", str(gkf)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing to adjust" in err[0] and "internal error" not in err[0]


# -- item 3 (b): fewer unknowns than candidate datum motions ----------------------------
def _gauss_newton(values):
    """Independent least squares of the two new points from the distances (numpy)."""
    fixed = {k: np.array(v) for k, v in FIXED.items()}
    x = np.array([*NEW["C"], *NEW["D"]]) + np.array([0.3, -0.2, -0.25, 0.4])   # perturbed start
    col = {"C": 0, "D": 2}
    w = np.full(len(PAIRS), 1.0 / (STDEV_MM * 1e-3))
    for _ in range(20):
        pos = lambda p: x[col[p]:col[p] + 2] if p in col else fixed[p]  # noqa: E731
        a, r = np.zeros((len(PAIRS), 4)), np.zeros(len(PAIRS))
        for i, (p, q) in enumerate(PAIRS):
            d = pos(q) - pos(p)
            s = np.hypot(*d)
            r[i] = values[i] - s
            if q in col:
                a[i, col[q]:col[q] + 2] += d / s
            if p in col:
                a[i, col[p]:col[p] + 2] -= d / s
        dx = np.linalg.lstsq(a * w[:, None], r * w, rcond=None)[0]
        x = x + dx
        if np.abs(dx).max() < 1e-12:
            break
    v = -r
    aw = a * w[:, None]
    redundancy = 1.0 - np.diag(aw @ np.linalg.solve(aw.T @ aw, aw.T))
    return x, v, redundancy


def test_two_new_points_in_2d_adjust_as_an_independent_least_squares(tmp_path, capsys):
    # u = 4 coordinate unknowns, 5 candidate motions: the datum QR was 4 x 5 (exit 4)
    d = _write(tmp_path / "case", ["id,x,y,fix,adj", "A,0,0,xy,", "B,100,0,xy,", "C,30.2,79.9,,xy",
                                   "D,79.8,70.3,,xy"])
    model, res = registry.adjust_case(registry.read_case(d))
    assert model.defect == 0 and res.u == 4
    # A-B joins two fixed points: it is in n, but part of no part
    assert res.n == 6 and res.redundancy == 2
    x_ref, v_ref, r_ref = _gauss_newton(_observed())
    got = {(model.parameters.block[j], model.parameters.name[j]): res.x[j] for j in range(res.u)}
    np.testing.assert_allclose([got["point C", "x"], got["point C", "y"], got["point D", "x"], got["point D", "y"]],
                               x_ref, atol=1e-9)
    np.testing.assert_allclose(res.v, v_ref, atol=1e-9)
    np.testing.assert_allclose(res.redundancy_numbers, r_ref, atol=1e-9)
    assert res.redundancy_numbers.sum() == pytest.approx(res.redundancy, abs=1e-9)
    sigma0 = np.sqrt(np.sum((v_ref / (STDEV_MM * 1e-3)) ** 2) / 2)
    assert res.sigma0 == pytest.approx(sigma0, rel=1e-9)
    assert main(["adjust", str(d)]) == 0
    assert "internal error" not in capsys.readouterr().err


def test_two_new_points_free_in_rotation_is_a_datum_defect(tmp_path, capsys):
    # A fixed, C and D only measured from A and each other: the rotation about A is free
    pairs = [("A", "C"), ("A", "D"), ("C", "D"), ("C", "D"), ("A", "C")]
    values = [85.440, 106.301, 50.990, 50.991, 85.441]
    d = _write(tmp_path / "case", ["id,x,y,fix,adj", "A,0,0,xy,", "C,30,80,,xy", "D,80,70,,xy"], pairs, values)
    with pytest.raises(DatumDefect, match="datum defect 1"):
        registry.adjust_case(registry.read_case(d))
    assert main(["adjust", str(d)]) == 3
    err = capsys.readouterr().err
    assert "internal error" not in err and "datum defect 1" in err
    # the same with C and D as the datum points of a free network: adjusts, f = n + 1 - u
    (d / "points.csv").write_text("id,x,y,fix,adj\nA,0,0,xy,\nC,30,80,,XY\nD,80,70,,XY\n")
    model, res = registry.adjust_case(registry.read_case(d))
    assert model.defect == 1 and res.u == 4 and res.redundancy == 2
    assert res.redundancy_numbers.sum() == pytest.approx(res.redundancy, abs=1e-9)


# -- item 5: correlated GNSS vectors are one part -----------------------------------------
def test_correlated_gnss_vectors_are_one_part(tmp_path):
    case = read_gama_case(gnss_network(6, seed=3, correlation=0.3).write(tmp_path / "gnss.gkf"))
    model, res = registry.adjust_case(case)
    assert len(res.parts) == 1                     # was 3: X, Y and Z "unconnected"
    part = res.parts[0]
    assert part.u == res.u and set(part.parameters) == set(range(res.u))
    # an independent GLS with the full 3 x 3 covariances (numpy)
    a = res.jacobian.toarray()
    n = a.shape[0]
    cov = np.zeros((n, n))
    for idx, c in model.covariance_blocks:
        cov[np.ix_(idx, idx)] = c
    assert len(model.covariance_blocks) == n // 3
    p = np.linalg.inv(cov)
    computed0, jac0 = model.evaluate(model.parameters.initial)
    dl = model.observations.observed - computed0
    dx = np.linalg.solve(a.T @ p @ a, a.T @ p @ dl)
    v = a @ dx - dl
    np.testing.assert_allclose(res.v, v, atol=1e-9)
    np.testing.assert_allclose(res.x, model.parameters.initial + dx, atol=1e-9)
    assert res.vtpv == pytest.approx(float(v @ p @ v), rel=1e-9)
    # the part: every row with an unknown (the vector between the two fixed points has none)
    rows = np.flatnonzero(np.abs(a).sum(axis=1) > 0)
    assert sorted(part.observations) == list(rows)
    assert part.redundancy == len(rows) - res.u
    vp = float(v[rows] @ (p @ v)[rows])
    assert part.vtpv == pytest.approx(vp, rel=1e-9)
    assert part.sigma0 == pytest.approx(np.sqrt(vp / part.redundancy), rel=1e-9)


def test_uncorrelated_vector_components_stay_separate_parts(tmp_path):
    # a diagonal covariance couples nothing: X, Y and Z are still three parts
    case = read_gama_case(gnss_network(6, seed=3, correlation=0.0).write(tmp_path / "gnss.gkf"))
    _, res = registry.adjust_case(case)
    assert len(res.parts) == 3
    assert sum(pt.redundancy for pt in res.parts) == sum(len(pt.observations) for pt in res.parts) - res.u
