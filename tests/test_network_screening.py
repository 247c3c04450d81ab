"""Screening geodetic networks: planted blunders (5 cm in a distance, 20 cc in a
direction, a 3-D error in a GNSS vector, each in several networks) are found and
eliminated by the same loop as for blocks, re-tested in the clean solution, written
out cleaned in the input's format; eliminations that would leave an orientation or
a datum undetermined are refused; JSON, the Gama listing, reports and compare work."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from network_reference import case_paths, load
from snoop import registry
from snoop.cli import main
from snoop.data.network import GON, Kind
from snoop.errors import DatumDefect
from snoop.io.network import read_gama_case
from snoop.problem import Action, Elimination
from snoop.screening import ScreenSettings
from snoop.screening.engine import ExactEngine
from snoop.synthetic.network import Blunder, direction_distance_network, gnss_network

SETTINGS = ScreenSettings(keep_runs=True)


def plant(tmp_path, name, line, attr, delta, stem="planted"):
    """A copy of shared network ``name`` with ``delta`` added to attribute ``attr`` of
    the element on ``line`` (metres, or gon for angles)."""
    gkf, _ = case_paths(name)
    return plant_file(gkf, line, attr, delta, tmp_path / f"{stem}.gkf")


def plant_file(gkf, line, attr, delta, out=None):
    """``gkf`` with ``delta`` added to ``attr`` on ``line``, written to ``out`` (default: itself)."""
    lines = gkf.read_text().splitlines(keepends=True)
    pat = re.compile(rf'({attr}\s*=\s*")\s*([-+0-9.eE]+)\s*(")')
    m = pat.search(lines[line - 1])
    assert m, (line, lines[line - 1])
    new = float(m.group(2)) + delta
    lines[line - 1] = lines[line - 1][:m.start()] + f'{m.group(1)}{new:.6f}{m.group(3)}' + lines[line - 1][m.end():]
    out = out or gkf
    out.write_text("".join(lines))
    return out


def found_units(sr) -> set:
    out = set()
    for e in sr.kept_out:
        out |= {(e.kind, e.group, e.point)} | {(a["kind"], a["group"], a["point"]) for a in e.ambiguous_with}
    return out


def check_screening(sr, blunders: set, tmp_path):
    """The blunder is eliminated (nothing else significant is left), its re-test in the
    clean solution is significant, and the cleaned case reads back with the same sigma0."""
    assert blunders <= found_units(sr), (blunders, [e.label for e in sr.kept_out])
    assert sr.exit_code == 1 and sr.runs[-1].significant == 0
    assert len(sr.kept_out) <= len(blunders) + 1
    for rt in sr.retests:
        if (rt.elimination.kind, rt.elimination.group, rt.elimination.point) in blunders:
            assert rt.significant and not rt.reinstated
    out = registry.write_case(sr.final_case, tmp_path / "clean")
    again = registry.read_case(out)
    model, res = registry.adjust_case(again)
    assert res.n == sr.final_result.n
    assert res.sigma0 == pytest.approx(sr.final_result.sigma0, rel=1e-6)
    return model, res


# -- 5 cm distance errors -------------------------------------------------------------------
@pytest.mark.parametrize("line,target", [(45, "422"), (48, "407"), (60, "407")])
def test_5cm_distance_error_in_gama_local(tmp_path, line, target):
    station = "1" if line < 50 else "2"
    path = plant(tmp_path, "gama-local", line, "val", 0.05)
    sr = registry.screen(read_gama_case(path), SETTINGS)
    check_screening(sr, {("distance", station, target)}, tmp_path)
    e = sr.kept_out[0]
    # nabla estimates the planted error plus the observation's own (Gama's err-obs: v / r)
    assert e.nabla == pytest.approx(0.05, abs=0.02)
    assert e.action == Action.REMOVE


@pytest.mark.parametrize("nx,ny,seed,frm,to", [(3, 4, 1, "P5", "P6"), (4, 4, 2, "P6", "P10"), (5, 3, 5, "P7", "P8")])
def test_5cm_distance_error_in_synthetic_grids(tmp_path, nx, ny, seed, frm, to):
    net = direction_distance_network(nx, ny, seed=seed, blunders=[Blunder("distance", frm, to, 0.05)])
    sr = registry.screen(read_gama_case(net.write(tmp_path / "grid.gkf")), SETTINGS)
    check_screening(sr, net.blunders, tmp_path)


# -- 20 cc direction errors ------------------------------------------------------------------
@pytest.mark.parametrize("nx,ny,seed,frm,to", [(3, 4, 1, "P5", "P8"), (4, 4, 2, "P6", "P7"), (5, 3, 5, "P8", "P3"),
                                                (4, 3, 7, "P6", "P10")])
def test_20cc_direction_error(tmp_path, nx, ny, seed, frm, to):
    """Precise directions (2 cc): a 20 cc error is about 7 sigma at r ~ 0.5."""
    net = direction_distance_network(nx, ny, seed=seed, sigma_dir_cc=2.0,
                                     blunders=[Blunder("direction", frm, to, 20.0)])
    sr = registry.screen(read_gama_case(net.write(tmp_path / "grid.gkf")), SETTINGS)
    check_screening(sr, net.blunders, tmp_path)
    e = next(e for e in sr.kept_out if (e.kind, e.group, e.point) == ("direction", frm, to))
    assert e.nabla / GON * 1e4 == pytest.approx(20.0, abs=6.0)      # cc


# -- 3-D vector errors -------------------------------------------------------------------------
def test_vector_error_in_ghilanis_gnss_network(tmp_path):
    """Ghilani's vectors have sigmas of 2 to 4 cm (full 3 x 3 covariances): a 3-D error
    of (+0.20, -0.15, +0.20) m in the vector F->C (line 101) is eliminated as one unit."""
    path = plant(tmp_path, "ghilani-gnss", 101, "dx", 0.20)
    path = plant_file(path, 101, "dy", -0.15)
    path = plant_file(path, 101, "dz", 0.20)
    case = read_gama_case(path)
    key = ("vector", "F", "C")
    sr = registry.screen(case, SETTINGS)
    check_screening(sr, {key}, tmp_path)
    e = next(e for e in sr.kept_out if (e.kind, e.group, e.point) == key)
    assert e.component == "xyz" and e.action == Action.REMOVE
    rows = np.flatnonzero(sr.final_model.obs_line == 101)
    assert len(rows) == 3 and not sr.final_result.active[rows].any()


@pytest.mark.parametrize("seed", [1, 4])
def test_vector_error_in_synthetic_gnss_networks(tmp_path, seed):
    probe = gnss_network(12, seed=seed)
    vec = re.findall(r'<vec from="(G\d+)" to="(G\d+)"', probe.text)[6]      # the 7th vector
    net = gnss_network(12, seed=seed, blunders=[Blunder("vector", vec[0], vec[1], (0.03, -0.025, 0.04))])
    sr = registry.screen(read_gama_case(net.write(tmp_path / "gnss.gkf")), SETTINGS)
    check_screening(sr, net.blunders, tmp_path)
    assert sr.final_result.correlated
    # in component mode a vector still goes as a whole (Gama has no partial vector)
    sc = registry.screen(read_gama_case(net.write(tmp_path / "gnss2.gkf")), ScreenSettings(unit="component"))
    e = next(e for e in sc.kept_out if e.kind == "vector")
    assert e.component == "xyz"


def test_clean_networks_lose_nothing(tmp_path):
    for k, net in enumerate((direction_distance_network(4, 4, seed=11), gnss_network(10, seed=12))):
        sr = registry.screen(read_gama_case(net.write(tmp_path / f"clean{k}.gkf")), ScreenSettings())
        assert sr.exit_code == 0 and not sr.kept_out


# -- refused eliminations --------------------------------------------------------------------------
def _elim(kind, group, point, component="l"):
    return Elimination(kind=kind, group=group, point=point, component=component, action=Action.REMOVE)


def test_emptying_a_direction_set_is_refused_as_a_datum_defect(tmp_path):
    """Eliminating one of the two directions of a set leaves its orientation determined;
    eliminating both would not, and the engine refuses it without changing anything."""
    net = direction_distance_network(3, 3, seed=2)
    case = read_gama_case(net.write(tmp_path / "g.gkf"))
    engine = ExactEngine(case, registry.build_model)
    targets = [o.to_id for o in case.network.observations if o.from_id == "P1" and o.kind == Kind.DIRECTION]
    assert len(targets) == 3
    engine.eliminate(_elim("direction", "P1", targets[0]))
    engine.eliminate(_elim("direction", "P1", targets[1]))
    before = engine.case
    with pytest.raises(DatumDefect, match="direction set at P1: no direction left"):
        engine.eliminate(_elim("direction", "P1", targets[2]))
    assert engine.case is before
    engine.reinstate([_elim("direction", "P1", targets[0])])
    assert not engine.model.observations.active[:3].all()


def test_eliminating_the_only_distance_opens_a_scale_defect_and_is_refused(tmp_path):
    """A free network (corners constrained, adj="XY": datum defect 3 with one distance):
    without that distance the scale would be free too (defect 4) -- refused."""
    text = direction_distance_network(3, 3, seed=4).text.replace('fix="xy"', 'adj="XY"')
    # keep a single distance: directions alone leave the scale free
    dist = re.findall(r"  <distance [^>]*/>\n", text)
    for d in dist[1:]:
        text = text.replace(d, "", 1)
    path = tmp_path / "one-distance.gkf"
    path.write_text(text)
    case = read_gama_case(path)
    engine = ExactEngine(case, registry.build_model)
    assert engine.model.defect == 3
    o = next(o for o in case.network.observations if o.kind == Kind.DISTANCE)
    with pytest.raises(DatumDefect, match="datum defect 4 instead of 3.*scale"):
        engine.eliminate(_elim("distance", o.from_id, o.to_id))


def test_set_of_two_directions_keeps_its_orientation(tmp_path):
    """Station P5 of a grid keeps two directions, one 300 cc wrong: the loop eliminates
    it; the direction left determines the orientation alone (r = 0: reported as not
    checkable, never eliminated), so no elimination empties the set."""
    net = direction_distance_network(3, 3, seed=2, sigma_dir_cc=2.0,
                                     blunders=[Blunder("direction", "P5", "P1", 300.0)])
    lines = net.text.splitlines()
    start = lines.index('<obs from="P5">')
    dirs = [k for k in range(start, start + 10) if "<direction" in lines[k]]
    keep = [k for k in dirs if 'to="P1"' in lines[k] or 'to="P9"' in lines[k]]
    lines = [ln for k, ln in enumerate(lines) if k not in dirs or k in keep]
    path = tmp_path / "set-of-two.gkf"
    path.write_text("\n".join(lines))
    sr = registry.screen(read_gama_case(path), ScreenSettings(keep_runs=True))
    assert ("direction", "P5", "P1") in found_units(sr)
    model, res = sr.final_model, sr.final_result
    rows = [i for i in range(len(model.observations)) if model.obs_from[i] == "P5"
            and model.observations.kind[i] == "direction"]
    assert [bool(res.active[i]) for i in rows] == [False, True]
    assert res.redundancy_numbers[rows[1]] < 1e-9
    assert any(u.point == "P9" and u.kind == "direction" for u in sr.runs[-1].not_checkable)


# -- outputs -------------------------------------------------------------------------------------
def test_cli_json_rows_in_input_order_with_gama_fields(tmp_path):
    path = plant(tmp_path, "gama-local", 45, "val", 0.05)
    out = tmp_path / "r.json"
    assert main(["screen", str(path), "--json", str(out), "--quiet"]) == 1
    doc = json.loads(out.read_text())
    rows = doc["final"]["observations"]
    _, model, gama = load("gama-local")
    assert len(rows) == 69
    assert [r["line"] for r in rows] == sorted(r["line"] for r in rows)
    for r, g in zip(rows, gama.observations):
        assert r["kind"] == g.tag and r["from"] == g.from_id
        if g.tag == "angle":
            assert (r["left"], r["right"]) == (g.left_id, g.right_id)
        else:
            assert r["to"] == g.to_id
    e = doc["eliminations"][0]
    assert (e["kind"], e["from"], e["to"], e["line"], e["components"]) == ("distance", "1", "422", 45, ["d"])
    assert doc["runs"][0]["eliminated"][0]["line"] == 45
    elim_row = next(r for r in rows if r["line"] == 45)
    assert elim_row["status"] == "eliminated" and elim_row["gama"] is None
    # a GNSS vector gives three rows dx, dy, dz
    gnss, _ = case_paths("ghilani-gnss")
    assert main(["adjust", str(gnss), "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["final"]["observations"]
    assert [r["component"] for r in rows[:6]] == ["dx", "dy", "dz"] * 2
    assert all(r["kind"] == "vector" for r in rows) and rows[0]["line"] == rows[2]["line"]


@pytest.mark.parametrize("name,tol", [("gama-local", 2e-3), ("wolf-free", 2e-3), ("baumann-3d", 2e-3),
                                      ("ghilani16-1-traverse", 2e-3), ("ghilani-gnss", 8e-3)])
def test_gama_listing_prints_gamas_f_std_residual_and_err_obs(capsys, name, tol):
    """``snoop adjust --gama``: every observation's f, |std-residual| (with the m0 Gama
    used) and err-obs agree with gama-local's own output (the GNSS network: r within
    2e-4, std-residual within 8e-3: Gama's own v there differ from its printed vtPv by 0.04 mm)."""
    gkf, _ = case_paths(name)
    assert main(["adjust", str(gkf), "--gama"]) == 0
    text = capsys.readouterr().out
    _, model, gama = load(name)
    kinds = {"direction", "distance", "angle", "s-distance", "z-angle", "vector", "height-diff", "azimuth"}
    rows = [ln.split() for ln in text.splitlines() if len(ln.split()) > 3 and ln.split()[0].isdigit()
            and ln.split()[2] in kinds]
    assert len(rows) == len(gama.observations)
    flags = {"eliminated", "weak", "uncontrolled", "critical"}
    for parts, g in zip(rows, gama.observations):
        while parts[-1] in flags:
            parts = parts[:-1]
        f, std_res, err_obs = (None if x == "-" else float(x) for x in parts[-3:])
        assert f == pytest.approx(g.f, abs=0.02), parts
        if g.std_residual is not None:
            assert std_res == pytest.approx(g.std_residual, abs=tol), parts
        if g.err_obs is not None and err_obs is not None and name != "ghilani-gnss":
            assert err_obs == pytest.approx(g.err_obs, abs=2e-3 + 1e-3 * abs(g.err_obs)), parts


def test_report_and_compare_for_a_network(tmp_path):
    path = plant(tmp_path, "gama-local", 45, "val", 0.05)
    manual = tmp_path / "manual.toml"
    manual.write_text("""
[log]
title = "hand search in gama-local's output"
sigma0_prior = 10

[[runs]]
run = 1
sigma0 = 14.8

  [[runs.flagged]]
  kind = "distance"
  model = "1"
  point = "422"
  component = "l"
  judged = "error"

  [[runs.actions]]
  kind = "distance"
  point = "422"
  models = ["1"]
  action = "remove"

[[runs]]
run = 2
sigma0 = 9.45
verdict = "clean"
""")
    rep = tmp_path / "rep"
    assert main(["report", str(path), "--out", str(rep), "--manual", str(manual)]) == 1
    here = rep / f"{tmp_path.name}-planted"    # a project file's directory under --out: <dir>-<stem>
    page = (here / "index.html").read_text()
    assert "distance 1-422" in page and "Network plot" in page
    assert (here / "overview-run1.png").stat().st_size > 10_000
    assert main(["compare", str(path), "--manual", str(manual), "--json", str(tmp_path / "c.json")]) == 1
    from snoop.io.manual import read_manual_log
    from snoop.output.compare import compare
    sr = registry.screen(read_gama_case(path), SETTINGS)
    cmp = compare(sr, read_manual_log(manual), registry.presenter_for("network"))
    assert cmp.agree == ["422"] and not cmp.manual_only and not cmp.auto_only
    assert cmp.flagged[0]["outcome"].startswith("eliminated") and cmp.flagged[0]["agrees"]


def test_rebuilt_models_keep_the_approximations(tmp_path):
    """The loop compares runs: the model rebuilt after an elimination starts from the same
    approximate coordinates and reduces the same observations (here a polar point whose
    distance is eliminated keeps its approximation)."""
    net = direction_distance_network(3, 3, seed=3, blunders=[Blunder("distance", "P5", "P6", 0.05)])
    case = read_gama_case(net.write(tmp_path / "g.gkf"))
    first = registry.build_model(case)
    edited, made = case.apply(_elim("distance", "P5", "P6"))
    again = registry.build_model(edited)
    assert made.component == "l" and edited.removed and not case.removed
    for p in first.approximate:
        np.testing.assert_array_equal(first.approximate[p], again.approximate[p])
    np.testing.assert_array_equal(first.parameters.initial, again.parameters.initial)
    np.testing.assert_array_equal(first.observations.observed, again.observations.observed)
    assert (~again.observations.active).sum() == 1
    assert registry.build_model(edited.revert(made)).observations.active.all()


def test_free_network_without_datum_points_exits_3_naming_the_defect(tmp_path, capsys):
    text = direction_distance_network(3, 3, seed=4).text.replace('fix="xy"', 'adj="xy"')
    path = tmp_path / "free.gkf"
    path.write_text(text)
    assert main(["adjust", str(path)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "datum defect 3 (translation x, translation y, rotation)" in err[0]
    assert "capitals" in err[0]
