"""The JSON writer (orjson, records built column by column) against the writer before it,
and the per-observation table (--table .csv / .parquet). Issue 22."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

import snoop
import snoop.output.json as sj
from snoop.cli import main
from snoop.output.json import JsonFormat, json_bytes, screening_document
from snoop.output.table import COLUMNS, observation_table, write_table
from snoop.registry import plugin
from snoop.statistics import POORLY_CONTROLLED, BMethod, observation_statistics

ROOT = Path(__file__).resolve().parents[1]
CASES = [ROOT / "cases" / "schneider" / "completed", ROOT / "cases" / "schneider",
         ROOT / "cases" / "dgap-schw-ack-dpe" / "test.cfg"]


# -- the writer before issue 22, as the reference ------------------------------------
def _old_clean(value):
    if isinstance(value, dict):
        return {str(k): _old_clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_old_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_old_clean(v) for v in value.tolist()]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, str):
        return str(value)
    return value


def _old_observation_records(result, stats=None, bmethod=BMethod(), status=None, extra=None, columns=False):
    obs = result.observations
    st = stats or observation_statistics(result, bmethod)
    out = []
    active = result.active
    for i in range(len(obs)):
        out.append({"kind": obs.kind[i], "group": str(obs.group[i]), "point": str(obs.point[i]),
                    "component": obs.component[i], "v": result.v[i],
                    "redundancy_number": st.redundancy_numbers[i], "w": st.w[i], "tau": st.tau[i],
                    "mdb": st.mdb[i], "t": st.t[i], "nabla": st.nabla[i], "sigma": st.sigma[i],
                    "external_reliability": st.external_reliability[i],
                    "observed": obs.observed[i], "computed": result.computed[i],
                    "status": status[i] if status is not None else "active",
                    "part": int(result.part_of_observation[i]) + 1,
                    "in_adjustment": bool(active[i]),
                    "poorly_controlled": bool(active[i] and st.redundancy_numbers[i] < POORLY_CONTROLLED)})
        if extra is not None:
            out[-1].update(extra[i])
    return out


def _old_bytes(sr, monkeypatch) -> bytes:
    with monkeypatch.context() as m:
        m.setattr(sj, "observation_records", _old_observation_records)
        m.setattr(sj, "clean", _old_clean)
        doc = screening_document(sr, plugin(sr.model_type).presenter)
    return (json.dumps(_old_clean(doc), indent=1, allow_nan=False) + "\n").encode()


def _network_case(tmp_path):
    from snoop.io.network import read_gama_case
    from snoop.synthetic.network import Blunder, direction_distance_network
    net = direction_distance_network(4, 3, seed=1, blunders=[Blunder("distance", "P5", "P6", 0.05)])
    return read_gama_case(net.write(tmp_path / "net.gkf"))


@pytest.mark.parametrize("which", [0, 1, 2, "network", "hypothesis"])
def test_the_document_is_the_old_writers(which, tmp_path, monkeypatch):
    """The same document, field for field and value for value (numbers in their
    shortest round-trip form, nan as null), on the bundled cases, a network (its
    presenter adds per-observation fields) and a bundle with an accommodated shift."""
    if which == "network":
        case = _network_case(tmp_path)
    elif which == "hypothesis":
        from test_hypotheses import marks_shift_block
        case = marks_shift_block(0, tmp_path)[0]
    else:
        case = snoop.read_case(CASES[which])
    sr = snoop.screen(case)
    new = json_bytes(screening_document(sr, plugin(sr.model_type).presenter))
    old = _old_bytes(sr, monkeypatch)
    assert json.loads(new) == json.loads(old)
    if which == "hypothesis":
        assert any(e["kind"] == "hypothesis" for e in json.loads(new)["eliminations"])


def test_the_bytes_do_not_change_and_the_layouts_agree():
    sr = snoop.screen(snoop.read_case(CASES[0]))
    doc = screening_document(sr, plugin(sr.model_type).presenter)
    indented = json_bytes(doc, JsonFormat.INDENTED)
    compact = json_bytes(doc, JsonFormat.COMPACT)
    assert json_bytes(screening_document(sr, plugin(sr.model_type).presenter), "indented") == indented
    assert json.loads(indented) == json.loads(compact)
    assert compact.count(b"\n") == 1 and indented.count(b"\n") > 1000
    assert json_bytes(doc) == indented                        # auto: 230 observations, indented


def test_auto_is_compact_for_large_documents(monkeypatch):
    sr = snoop.screen(snoop.read_case(CASES[0]))
    doc = screening_document(sr, plugin(sr.model_type).presenter)
    monkeypatch.setattr(sj, "INDENT_UP_TO", 100)
    assert json_bytes(doc) == json_bytes(doc, JsonFormat.COMPACT)


def test_json_format_on_the_command_line(tmp_path):
    out = tmp_path / "c.json"
    code = main(["screen", str(CASES[0]), "--json", str(out), "--json-format", "compact", "--quiet"])
    assert code == 1 and out.read_bytes().count(b"\n") == 1
    assert json.loads(out.read_bytes())["final"]["redundancy"] == 60


# -- the table -------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_the_table_has_one_row_per_observation(suffix, tmp_path):
    """Read back in pandas: one row per observation, the redundancy numbers of the rows
    in the adjustment sum to f, the values are the JSON's, the eliminated rows carry
    the action and the run of their elimination."""
    pd = pytest.importorskip("pandas")
    if suffix == ".parquet":
        pytest.importorskip("pyarrow")
    table, js = tmp_path / f"t{suffix}", tmp_path / "s.json"
    assert main(["screen", str(CASES[0]), "--table", str(table), "--json", str(js), "--quiet"]) == 1
    df = pd.read_csv(table, keep_default_na=False, na_values=[""]) if suffix == ".csv" else pd.read_parquet(table)
    doc = json.loads(js.read_bytes())
    obs = doc["final"]["observations"]
    assert list(df.columns) == list(COLUMNS) and len(df) == len(obs)
    assert df.redundancy_number[df.in_adjustment.astype(bool)].sum() == pytest.approx(doc["final"]["redundancy"],
                                                                                     abs=1e-9)
    for name in ("v", "w", "observed", "mdb"):
        want = np.array([np.nan if o[name] is None else o[name] for o in obs], float)
        np.testing.assert_array_equal(df[name].to_numpy(float), want)
    out = df[df.action.fillna("") != ""]
    kept = {(e["group"], e.get("new_point", e["point"])): e for e in doc["eliminations"]}
    assert set(zip(out.group.astype(str), out.point.astype(str))) == set(kept)
    for _, row in out.iterrows():
        e = kept[(str(row.group), str(row.point))]
        assert row.action == e["action"] and row.eliminated_after_run == e["run"]
    assert set(df.unit) == {"m"}


def test_the_parquet_columns_carry_their_units(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    case = snoop.read_case(CASES[2])
    model, result = snoop.adjust_case(case)
    path = write_table(observation_table(model, result), tmp_path / "t.parquet")
    schema = pq.read_schema(path)
    assert schema.field("v").metadata[b"description"].decode() == COLUMNS["v"]
    t = pq.read_table(path).to_pandas()
    img = t[t.kind == "image-point"]
    assert set(img.unit) == {"m"} and set(img.display_unit) == {"um"} and set(img.display_factor) == {1e6}


def test_a_table_of_another_suffix_or_of_several_cases_is_refused(tmp_path, capsys):
    assert main(["adjust", str(CASES[0]), "--table", str(tmp_path / "t.xlsx")]) == 2
    assert "--table" in capsys.readouterr().err
    assert main(["screen", str(CASES[0]), str(CASES[1]), "--table", str(tmp_path / "t.csv")]) == 2
    assert "one case" in capsys.readouterr().err
    assert not (tmp_path / "t.csv").exists()


def test_the_csv_writes_numbers_that_read_back_exactly(tmp_path):
    case = snoop.read_case(CASES[0])
    model, result = snoop.adjust_case(case)
    table = observation_table(model, result)
    path = write_table(table, tmp_path / "t.csv")
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["v"]) for r in rows] == list(table["v"])


def test_the_streamed_document_is_the_same_bytes(tmp_path, monkeypatch):
    """A compact document with its observations as columns is written in pieces of
    STREAM_ROWS records: the bytes are those of the whole document at once."""
    sr = snoop.screen(snoop.read_case(CASES[2]))
    presenter = plugin(sr.model_type).presenter
    monkeypatch.setattr(sj, "STREAM_ROWS", 7)
    whole = json_bytes(screening_document(sr, presenter), JsonFormat.COMPACT)
    streamed = tmp_path / "s.json"
    sj.write_json(screening_document(sr, presenter, columns=True), streamed, JsonFormat.COMPACT)
    assert streamed.read_bytes() == whole
    sj.write_json(screening_document(sr, presenter, columns=True), tmp_path / "i.json", JsonFormat.INDENTED)
    assert (tmp_path / "i.json").read_bytes() == json_bytes(screening_document(sr, presenter), JsonFormat.INDENTED)
