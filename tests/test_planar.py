"""The PAT-M 4 planar block: independent dense computation and Schneider's numbers."""
import json

import numpy as np
import pytest

from snoop.adjustment import adjust
from snoop.cli import main
from snoop.errors import DatumDefect
from snoop.registry import build_model, read_case
from snoop.statistics import observation_statistics
from snoop.synthetic.planar import make_planar_block


def independent_adjustment(case):
    """Dense least squares written from the paper's equations, without snoop's model:
    unknowns a, b, c, d per model and X, Y per point measured in >= 2 models or control."""
    ms = case.measurements
    models = list(dict.fromkeys(m.model for m in ms))
    count = {}
    for m in ms:
        count[m.point] = count.get(m.point, 0) + 1
    ctrl = {c.point: c for c in case.control if c.point in count}
    pts = [p for p in dict.fromkeys(m.point for m in ms) if count[p] >= 2 or p in ctrl]
    col = {p: 4 * len(models) + 2 * k for k, p in enumerate(pts)}
    rows, rhs = [], []
    u = 4 * len(models) + 2 * len(pts)
    for m in ms:
        if m.point not in col:
            continue
        k = 4 * models.index(m.model)
        # X - (a x - b y + c) = v ;  Y - (b x + a y + d) = v
        r = np.zeros(u); r[col[m.point]] = 1; r[k] = -m.x; r[k + 1] = m.y; r[k + 2] = -1
        rows.append(r); rhs.append(0.0)
        r = np.zeros(u); r[col[m.point] + 1] = 1; r[k] = -m.y; r[k + 1] = -m.x; r[k + 3] = -1
        rows.append(r); rhs.append(0.0)
    for p, c in ctrl.items():
        r = np.zeros(u); r[col[p]] = 1; rows.append(r); rhs.append(c.X)
        r = np.zeros(u); r[col[p] + 1] = 1; rows.append(r); rhs.append(c.Y)
    a = np.array(rows); l = np.array(rhs)
    x, *_ = np.linalg.lstsq(a, l, rcond=None)
    v = a @ x - l
    q = np.linalg.inv(a.T @ a)
    r = 1 - np.einsum("ij,jk,ik->i", a, q, a)
    return v, r, len(l) - u


def test_planar_against_independent_dense_computation():
    # origin 0: the independent dense formulation works in unreduced coordinates and
    # would lose about 1 cm to conditioning at 770 000 m
    block = make_planar_block(3, 4, seed=2, origin=(0.0, 0.0))
    case = block.case
    model = build_model(case)
    res = adjust(model, case.sigma0)
    v, r, f = independent_adjustment(case)
    assert res.redundancy == f
    # the same observation order: measurements in file order (x, y), then control
    np.testing.assert_allclose(res.v, v, atol=1e-6)
    np.testing.assert_allclose(res.redundancy_numbers, r, atol=1e-8)
    assert abs(res.sigma0 - np.sqrt(v @ v / f) / 1.0) < 1e-6


def test_planar_result_does_not_depend_on_the_coordinate_origin():
    """Centroid reduction: the same block at 770 000 / 2 048 000 m and at 0 / 0."""
    far = make_planar_block(3, 4, seed=2)
    near = make_planar_block(3, 4, seed=2, origin=(0.0, 0.0))
    r_far = adjust(build_model(far.case), 0.1)
    r_near = adjust(build_model(near.case), 0.1)
    np.testing.assert_allclose(r_far.v, r_near.v, atol=2e-6)
    np.testing.assert_allclose(r_far.redundancy_numbers, r_near.redundancy_numbers, atol=1e-9)


def test_schneider_completed_first_run(cases_dir):
    case = read_case(cases_dir / "schneider" / "completed")
    model = build_model(case)
    res = adjust(model, case.sigma0)
    assert (res.n, res.u, res.redundancy) == (230, 164, 66)
    assert abs(res.sigma0 - 2.82) < 0.01          # the paper's full block: 2.741 with f = 70
    st = observation_statistics(res)
    obs = model.observations
    for mod in ("35", "36"):
        i = int(np.flatnonzero((obs.group == mod) & (obs.point == "221") & (obs.component == "y"))[0])
        assert abs(st.redundancy_numbers[i] - 0.344) < 0.01     # the paper: about 35 %
        assert abs(abs(st.nabla[i]) - 35.7) < 0.2               # the paper: 35.84 m
    # the paper's run-1 residual of 221 y in model 35 is -12.26 (Abb. 6); ours is close
    i = int(np.flatnonzero((obs.group == "35") & (obs.point == "221") & (obs.component == "y"))[0])
    assert abs(res.v[i] - (-12.27)) < 0.3


def test_published_block_two_parts_and_poorly_controlled(cases_dir, capsys, tmp_path):
    case = read_case(cases_dir / "schneider")
    model = build_model(case)
    assert any("129" in w for w in model.warnings) and any("217" in w for w in model.warnings)
    res = adjust(model, case.sigma0)
    assert len(res.parts) == 2
    assert sum(p.redundancy for p in res.parts) == res.redundancy
    obs = model.observations
    i = int(np.flatnonzero((obs.kind == "control") & (obs.point == "214") & (obs.component == "x"))[0])
    assert abs(res.redundancy_numbers[i] - 0.03) < 0.01
    out = tmp_path / "r.json"
    assert main(["adjust", str(cases_dir / "schneider"), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "2 unconnected parts" in text
    assert "poorly controlled" in text and "control 214 x" in text
    doc = json.loads(out.read_text())
    rec = next(o for o in doc["final"]["observations"] if o["kind"] == "control" and o["point"] == "214"
               and o["component"] == "x")
    assert rec["poorly_controlled"] is True
    assert len(doc["runs"][0]["parts"]) == 2


def test_undetermined_part_is_named(tmp_path, cases_dir):
    # the published block without control 3141: the west half keeps 206, 214 and 3142 ...
    # remove all west control but one: that half is no longer determined
    src = (cases_dir / "schneider" / "control.csv").read_text().splitlines()
    keep = [l for l in src if not l.split(",")[0] in ("206", "214", "3142")]
    d = tmp_path / "case"
    d.mkdir()
    (d / "control.csv").write_text("\n".join(keep) + "\n")
    (d / "models.csv").write_text((cases_dir / "schneider" / "models.csv").read_text())
    (d / "case.toml").write_text((cases_dir / "schneider" / "case.toml").read_text())
    with pytest.raises(DatumDefect) as err:
        build_model(read_case(d))
    assert "part with model(s) 11" in str(err.value) and "3141" in str(err.value)
    assert main(["adjust", str(d)]) == 3


def test_json_contract_fields(cases_dir, tmp_path):
    out = tmp_path / "a.json"
    assert main(["adjust", str(cases_dir / "schneider" / "completed"), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["schema"] == "snoop.result/1" and doc["model"] == "planar-block"
    run = doc["runs"][0]
    assert (run["observations"], run["unknowns"], run["redundancy"]) == (230, 164, 66)
    assert set(run["global_test"]) >= {"statistic", "critical", "passed"}
    fin = doc["final"]
    assert abs(fin["sigma0"] - run["sigma0"]) < 1e-12
    o = fin["observations"][0]
    assert set(o) >= {"kind", "group", "point", "component", "v", "redundancy_number", "w", "tau", "mdb", "status"}
    assert set(fin["points"]["221"]) >= {"X", "Y", "sX", "sY"}
    assert fin["points"]["221"]["sX"] > 0
