"""Outputs of geodetic networks (issue 23, items 4 and 14): the datum of a free network
is its own field of the JSON (``final.datum``), not observations of kind ``datum``
(nor rows of ``--table``); ``snoop adjust X.gkf`` prints the adjusted coordinates with
their standard deviations; ``--clean-out`` of a ``.gkf`` keeps the input's comments and
the eliminated observation commented out."""
from __future__ import annotations

import csv
import hashlib
import json
import re

import numpy as np
import pytest

from network_reference import case_paths, load
from snoop import registry
from snoop.cli import main
from snoop.io.gama import read_gama, write_gama
from snoop.models.network import NetworkModel
from test_network_screening import plant_file


def _measured(model) -> np.ndarray:
    """The model rows that are observations (the datum condition rows left out)."""
    return np.setdiff1d(np.arange(len(model.observations)), model.constraint_rows)


# -- item 4: the datum is no observation ---------------------------------------------------------
@pytest.mark.parametrize("name,points,coords,motions", [
    ("wolf-free", [str(k) for k in range(1, 10)], "xy", ["translation x", "translation y", "rotation"]),
    ("niemeier-free", ["1", "3", "5"], "z", ["translation z"]),
])
def test_free_network_json_has_datum_and_no_datum_rows(tmp_path, name, points, coords, motions):
    gkf, _ = case_paths(name)
    out = tmp_path / "r.json"
    assert main(["adjust", str(gkf), "--json", str(out)]) == 0
    fin = json.loads(out.read_text())["final"]
    _, model, _ = load(name)
    assert len(model.constraint_rows) == len(motions)         # the model has its datum rows
    datum = fin["datum"]
    assert datum["type"] == "free" and datum["defect"] == len(motions) == datum["conditions"]
    assert datum["motions"] == motions
    assert datum["points"] == points and datum["coordinates"] == {p: coords for p in points}
    rows = fin["observations"]
    assert not [r for r in rows if r["kind"] == "datum" or r["group"] == "datum"]
    real = _measured(model)
    assert len(rows) == fin["observations_count"] == len(real) == len(model.observations) - len(motions)
    # the rows are the measured ones, in order, with their own values
    np.testing.assert_array_equal([r["observed"] for r in rows], model.observations.observed[real])
    assert [r["line"] for r in rows] == [int(model.obs_line[i]) for i in real]
    assert all(r["gama"] is not None for r in rows)
    assert sum(r["redundancy_number"] for r in rows) == pytest.approx(fin["redundancy"], abs=1e-9)


def test_fixed_network_datum_lists_its_fixed_points(tmp_path):
    gkf, _ = case_paths("gama-local")
    out = tmp_path / "r.json"
    assert main(["adjust", str(gkf), "--json", str(out)]) == 0
    fin = json.loads(out.read_text())["final"]
    net = read_gama(gkf)
    fixed = [pid for pid, p in net.points.items() if p.fixed_xy]
    assert fin["datum"] == {"type": "fixed", "defect": 0, "motions": [], "conditions": 0, "points": fixed,
                            "coordinates": {p: "xy" for p in fixed}}
    assert len(fin["observations"]) == fin["observations_count"] == 69


def test_free_network_screening_keeps_status_aligned_and_table_without_datum(tmp_path):
    """A blunder in a free levelling network: the eliminated row is the planted one in
    the JSON and in --table, and neither lists a datum row."""
    gkf, _ = case_paths("niemeier-free")
    text = gkf.read_text()
    assert "<dh from='3' to='4' val='-6.909'" in text
    planted = tmp_path / "planted.gkf"
    planted.write_text(text.replace("val='-6.909'", "val='-6.929'"))          # dh 3-4 (line 41), 2 cm
    out, table = tmp_path / "r.json", tmp_path / "t.csv"
    assert main(["screen", str(planted), "--json", str(out), "--table", str(table), "--quiet"]) == 1
    doc = json.loads(out.read_text())
    assert doc["final"]["datum"]["points"] == ["1", "3", "5"]
    rows = doc["final"]["observations"]
    assert len(rows) == 9 and {r["kind"] for r in rows} == {"height-diff"}
    gone = [(r["from"], r["to"], r["line"]) for r in rows if r["status"] == "eliminated"]
    assert ("3", "4", 41) in gone                        # the planted one (the network's own misfit adds more)
    assert sorted(gone, key=lambda g: g[2]) == sorted(((e["from"], e["to"], e["line"]) for e in doc["eliminations"]),
                                                      key=lambda g: g[2])
    assert all(r["in_adjustment"] == (r["status"] != "eliminated") for r in rows)
    with table.open() as fh:
        trows = list(csv.DictReader(fh))
    assert len(trows) == 9 and {r["kind"] for r in trows} == {"height-diff"}
    assert [r["action"] for r in trows] == [("remove" if r["status"] == "eliminated" else "") for r in rows]
    assert [float(t["observed"]) for t in trows] == [r["observed"] for r in rows]


# -- item 14: adjusted coordinates in snoop adjust ---------------------------------------------
def _printed_points(text: str) -> dict:
    """The rows of the adjusted-coordinates table: point -> its cells."""
    head = re.search(r"^ *adjusted coordinates *$", text, re.M).start()
    rows = {}
    for line in text[head:].splitlines():
        cells = [c.strip() for c in line.strip().strip("│").split("│")]
        if line.startswith("│") and len(cells) > 1:
            rows[cells[0]] = cells[1:]
        elif rows and line.startswith("└"):
            break
    return rows


@pytest.mark.parametrize("name", ["gama-local", "wolf-3d", "niemeier-free", "ghilani-gnss"])
def test_adjust_prints_the_adjusted_coordinates(capsys, monkeypatch, name):
    monkeypatch.setenv("COLUMNS", "200")
    gkf, _ = case_paths(name)
    assert main(["adjust", str(gkf)]) == 0
    printed = _printed_points(capsys.readouterr().out)
    case = registry.read_case(gkf)
    model, result = registry.adjust_case(case)
    base = model.base_model
    sig = result.parameter_sigmas()
    par = base.coordinate_parameter
    cols = [c for c in range(3) if (par[:, c] >= 0).any()]
    adjusted = [pid for k, pid in enumerate(base.point_ids) if (par[k] >= 0).any()]
    assert list(printed) == adjusted and adjusted              # only adjusted points, input order
    for pid in adjusted:
        k = base.point_ids.index(pid)
        cells = printed[pid]
        assert len(cells) == 2 * len(cols)
        for n, c in enumerate(cols):
            j = par[k, c]
            if j < 0:                                        # a fixed coordinate: not shown
                assert cells[n] == "" and cells[len(cols) + n] == ""
                continue
            assert cells[n] == f"{result.x[j]:.5f}"
            assert cells[len(cols) + n] == f"{sig[j] * 1e3:.1f}"


def test_adjusted_coordinates_agree_with_gama(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    gkf, xml = case_paths("wolf-3d")
    assert main(["adjust", str(gkf)]) == 0
    printed = _printed_points(capsys.readouterr().out)
    text = xml.read_text()
    adj = re.search(r"<adjusted>.*?<point> <id>P</id> <x>([-0-9.]+)</x> <y>([-0-9.]+)</y> <z>([-0-9.]+)</z>",
                    text, re.S)
    assert printed["P"][:3] == [f"{float(v):.5f}" for v in adj.groups()]


# -- item 14: --clean-out of a .gkf ------------------------------------------------------------
def _comments(text: str) -> list:
    return re.findall(r"<!--(.*?)-->", text, re.S)


def test_clean_out_keeps_comments_and_the_eliminated_observation_commented_out(tmp_path):
    gkf, _ = case_paths("benning83")
    lines = gkf.read_text().splitlines()
    line = [i + 1 for i, t in enumerate(lines) if "<distance" in t][2]          # distance 2-3
    planted = plant_file(gkf, line, "val", 0.05, tmp_path / "planted.gkf")
    digest = hashlib.sha256(planted.read_bytes()).hexdigest()
    assert main(["screen", str(planted), "--clean-out", str(tmp_path / "clean"), "--quiet"]) == 1
    assert hashlib.sha256(planted.read_bytes()).hexdigest() == digest          # the input is untouched
    cleaned = tmp_path / "clean" / "planted.gkf"
    text = cleaned.read_text()
    original = _comments(planted.read_text())
    assert original and all(c in _comments(text) for c in original)            # every comment, verbatim
    marks = [c for c in _comments(text) if "snoop: eliminated" in c]
    assert len(marks) == 1
    o = [o for o in read_gama(planted).observations if o.line == line][0]
    assert f'from="{o.from_id}"' in marks[0] and f'to="{o.to_id}"' in marks[0] and "<distance " in marks[0]
    assert re.search(r'val="1414\.29', marks[0])                                # the planted value
    # it reads back with the same observations less the eliminated one
    before, after = read_gama(planted), read_gama(cleaned)
    expected = [(x.kind, x.from_id, x.to_id, tuple(x.value)) for x in before.observations if x.line != line]
    assert [(x.kind, x.from_id, x.to_id, tuple(x.value)) for x in after.observations] == expected
    assert after.parameters == before.parameters and list(after.points) == list(before.points)
    sr = registry.screen(cleaned)
    assert not sr.kept_out


def test_writer_comments_out_with_the_reason_and_keeps_comments(tmp_path):
    """write_gama: the reason given per record, a cluster whose only observation is
    eliminated, eliminated components of an observed point, comments inside sections."""
    src = tmp_path / "net.gkf"
    src.write_text("""<?xml version="1.0" ?>
<!-- before the root -->
<gama-local xmlns="http://www.gnu.org/software/gama/gama-local">
<network>
<points-observations direction-stdev="10" distance-stdev="3">
<!-- the points -->
<point id="A" x="0" y="0" fix="xy" /> <point id="B" x="100" y="0" fix="xy" /> <point id="C" x="0" y="100" z="10" adj="xyz" />
<obs from="A"> <direction to="B" val="0" /> <!-- inside a set --> <direction to="C" val="100" />
  <distance to="C" val="100.01" /> </obs>
<obs from="B"> <distance to="C" val="141.42" stdev="2" /> </obs>
<coordinates> <point id="C" x="0.001" y="100.002" z="10.003" /> <!-- last in coordinates -->
<cov-mat dim="3" band="0"> 4 4 9 </cov-mat> </coordinates>
</points-observations>
</network>
</gama-local>
<!-- after the root -->
""")
    net = read_gama(src)
    keep = np.ones(len(net.observations), bool)
    keep[3] = False                                      # the distance B-C, alone in its <obs>
    out = tmp_path / "out.gkf"
    write_gama(net, out, keep=keep, dropped={4: "xy"}, notes={3: "eliminated in run 1 (w 5.3 > 3.3)"})
    text = out.read_text()
    for c in (" before the root ", " the points ", " inside a set ", " last in coordinates ", " after the root "):
        assert f"<!--{c}-->" in text
    assert ('<!-- snoop: eliminated (eliminated in run 1 (w 5.3 > 3.3)): '
            '<distance to="C" val="141.42" stdev="2" /> -->') in text
    assert '<!-- snoop: eliminated x y: <point id="C" x="0.001" y="100.002" z="10.003" /> -->' in text
    assert text.index(" inside a set ") < text.index('<direction to="C"')
    back = read_gama(out)
    assert [(o.kind, o.from_id, o.to_id) for o in back.observations] == \
        [(o.kind, o.from_id, o.to_id) for k, o in enumerate(net.observations) if keep[k]]
    assert list(back.observations[-1].components) == ["z"]
    NetworkModel(back)


def test_the_cleaned_gkf_says_why_an_observation_was_eliminated(tmp_path):
    """The comment that keeps an eliminated observation names the run and its test."""
    import snoop
    from snoop.io.network import read_gama_case
    from snoop.registry import write_case
    from snoop.synthetic.network import Blunder, direction_distance_network
    gkf = direction_distance_network(4, 3, seed=1, blunders=[Blunder("distance", "P5", "P6", 0.05)]).write(
        tmp_path / "net.gkf")
    sr = snoop.screen(read_gama_case(gkf))
    (e,) = sr.kept_out
    out = write_case(sr.cleaned_case, tmp_path / "clean").read_text()
    want = f"<!-- snoop: eliminated (run {e.run}, {e.label}: test {e.statistic:.2f} > {e.critical:.2f}): <distance"
    assert want in out
