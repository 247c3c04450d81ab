"""The format registry (snoop.io.formats, dispatched by snoop.registry): every
registered format round-trips (read a sample of it, write it with its own writer, read
that back: the adjustment gives the same x, v and redundancy numbers); a case.toml's
[files] format, a project file's suffix and a directory's signature say the format;
an unknown or mismatched [files] format is a one-line error; and no two formats claim
the same name, suffix, signature, [files] format or case.toml (a new entry that does
fails here). A new format needs a sample in SAMPLES below."""
from __future__ import annotations

import dataclasses
import importlib.util
import json
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from snoop import registry
from snoop.errors import InputError, UsageError
from snoop.io.case import cases_below
from snoop.io.formats import FORMATS, FileFormat, by_name, conflicts

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "cases"
REAL = ROOT.parent / "shared" / "cases" / "real"
COLMAP_TXT = ("cameras.txt", "images.txt", "points3D.txt")
COLMAP_BIN = ("cameras.bin", "images.bin", "points3D.bin")


# -- samples: format name -> (what writes or names the sample in a directory, why it may be absent) ------
def _real(name: str, raw: str):
    def sample(d: Path) -> Path:
        if not (REAL / name / "raw" / raw).exists():
            pytest.skip(f"{REAL / name} not available (DBAT's real projects, ../shared)")
        return CASES / "real" / name
    return sample


def _gama(d: Path) -> Path:
    from snoop.synthetic.network import direction_distance_network
    return direction_distance_network(3, 3, seed=3).write(d / "grid.gkf")


def _network_csv(d: Path) -> Path:
    from corpus import network_csv
    d.mkdir(parents=True, exist_ok=True)
    network_csv.write_case(d)
    return d


def _dgap_toml(d: Path) -> Path:
    import shutil
    shutil.copytree(CASES / "dgap-schw-ack-dpe", d / "case")
    (d / "case" / "case.toml").write_text('[case]\nname = "dgap"\nmodel = "bundle"\n[files]\ncfg = "test.cfg"\n')
    return d / "case"


def _written_sample(model_type: str):
    """The plug-in's synthetic sample written by registry.write_case (its model type's
    first format with a writer)."""
    def sample(d: Path) -> Path:
        return registry.write_case(registry.plugin(model_type).sample(d / "sample").case, d / "written")
    return sample


def _colmap(d: Path) -> Path:
    pytest.importorskip("snoop.io.colmap", reason="snoop.io.colmap (the COLMAP reader) is not there yet")
    if "sfm" not in registry.PLUGINS:
        pytest.skip("no 'sfm' model plug-in registered yet (snoop.registry.PLUGINS)")
    return _written_sample("sfm")(d)


def _colmap_directory(d: Path) -> Path:
    """The model directory alone (its directory signature), without the case.toml."""
    model = _colmap(d)
    (model / "case.toml").unlink()
    return model


SAMPLES = {
    "planar": [lambda d: CASES / "schneider" / "completed", _written_sample("planar-block")],
    "dgap": [lambda d: CASES / "dgap-schw-ack-dpe" / "test.cfg", _dgap_toml, _written_sample("bundle")],
    "photomodeler": [_real("dbat-camcal", "camcal-pmexport.txt")],
    "dbat": [_real("dbat-sxb", "sxb.xml")],
    "gama": [_gama, _written_sample("network")],
    "network-csv": [_network_csv],
    "colmap": [_colmap, _colmap_directory],
}
ROUND_TRIPS = [(f.name, k) for f in FORMATS for k in range(len(SAMPLES.get(f.name, [None])))]


def _same(a: np.ndarray, b: np.ndarray, what: str):
    assert a.shape == b.shape, what
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9 * max(float(np.abs(a).max(initial=0.0)), 1e-300),
                               err_msg=what)


@pytest.mark.parametrize("name, k", ROUND_TRIPS, ids=[f"{n}-{k}" for n, k in ROUND_TRIPS])
def test_every_format_round_trips(name, k, tmp_path):
    assert name in SAMPLES, f"format {name!r} has no sample: add one to SAMPLES in tests/test_formats.py"
    fmt = by_name(name)
    src = SAMPLES[name][k](tmp_path)
    assert registry.locate(src).format == name, "the sample is not of its format"
    case = registry.read_case(src)
    assert registry.case_format(case) is fmt
    _, first = registry.adjust_case(case)
    written = fmt.write(case, tmp_path / "out")
    assert registry.locate(written).format == name
    again = registry.read_case(written)
    assert registry.case_format(again) is fmt
    _, second = registry.adjust_case(again)
    assert (second.n, second.u, second.redundancy) == (first.n, first.u, first.redundancy)
    _same(first.x, second.x, "x")
    _same(first.v, second.v, "v")
    _same(first.redundancy_numbers, second.redundancy_numbers, "redundancy numbers")


def test_write_case_writes_a_case_in_the_format_it_was_read_in(tmp_path):
    dgap = registry.read_case(CASES / "dgap-schw-ack-dpe" / "test.cfg")
    assert dgap.file_format == "dgap" and registry.write_case(dgap, tmp_path / "d").suffix == ".cfg"
    net = registry.read_case(_network_csv(tmp_path / "net"))
    out = registry.write_case(net, tmp_path / "n")
    assert registry.locate(out).format == "network-csv" and (out / "observations.csv").exists()
    # an edit that rebuilds the record (dataclasses.replace) drops the attribute: the
    # format's writer is still the model type's
    assert registry.case_format(dataclasses.replace(net)).write is by_name("network-csv").write


# -- how a case says its format ------------------------------------------------------------------
def test_suffixes_and_case_tomls_map_to_their_formats(tmp_path):
    assert registry.locate(CASES / "dgap-schw-ack-dpe" / "test.cfg").format == "dgap"
    prj = tmp_path / "block.PRJ"
    prj.write_text("")
    assert (registry.locate(prj).format, registry.locate(prj).model_type) == ("dgap", "bundle")
    gkf = _gama(tmp_path)
    assert (registry.locate(gkf).format, registry.locate(gkf).model_type) == ("gama", "network")
    assert registry.locate(CASES / "schneider" / "completed").format == "planar"
    assert registry.locate(_dgap_toml(tmp_path)).format == "dgap"
    assert registry.locate(_network_csv(tmp_path / "net")).format == "network-csv"
    for fmt in ("dbat", "photomodeler"):
        d = tmp_path / fmt
        d.mkdir()
        (d / "case.toml").write_text(f'[case]\nmodel = "bundle"\n[files]\nformat = "{fmt}"\n')
        assert registry.locate(d).format == fmt
    assert registry.project_suffixes().items() >= {".cfg": "bundle", ".prj": "bundle", ".gkf": "network"}.items()


def _toml(d: Path, model: str, fmt: str) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    (d / "case.toml").write_text(f'[case]\nname = "x"\nmodel = "{model}"\n[files]\nformat = "{fmt}"\n')
    return d


def test_an_unknown_files_format_is_a_one_line_error_with_a_guess(tmp_path, capsys):
    d = _toml(tmp_path / "case", "bundle", "photomodler")
    with pytest.raises(InputError) as e:
        registry.read_case(d)
    assert e.value.line == 5
    assert e.value.message == ("[files] format: want one of photomodeler, dbat, got 'photomodler'; "
                               "did you mean 'photomodeler'?")
    from snoop.cli import main
    assert main(["adjust", str(d)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{d / 'case.toml'}:5" in err and "did you mean 'photomodeler'?" in err
    with pytest.raises(InputError) as e:           # nothing close: the known ones only
        registry.read_case(_toml(tmp_path / "far", "bundle", "australis"))
    assert e.value.message == "[files] format: want one of photomodeler, dbat, got 'australis'"


def test_the_model_must_be_the_formats(tmp_path):
    with pytest.raises(InputError) as e:
        registry.read_case(_toml(tmp_path / "case", "planar-block", "dbat"))
    assert e.value.line == 3 and "[case] model 'planar-block'" in e.value.message
    assert "format of model 'bundle'" in e.value.message and "\n" not in e.value.message


# -- directory signatures (generic; COLMAP's is the registered one) -------------------------------------
def _fake_plugin(monkeypatch, model_type: str):
    """A plug-in for ``model_type`` (the bundle's, renamed), so that its formats are active."""
    monkeypatch.setitem(registry.PLUGINS, model_type,
                        dataclasses.replace(registry.PLUGINS["bundle"], model_type=model_type))


def _colmap_copy(read=None, write=None, **changes) -> FileFormat:
    """The COLMAP entry with other reader and writer (without resolving its own)."""
    colmap = by_name("colmap")
    fields = {f.name: object.__getattribute__(colmap, f.name) for f in dataclasses.fields(colmap)}
    return FileFormat(**{**fields, "read": read, "write": write, "inputs": None, **changes})


def _model(d: Path, files=COLMAP_TXT) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    for f in files:
        (d / f).write_text("# empty\n")
    return d


def test_a_directory_signature_makes_a_directory_a_case(tmp_path, monkeypatch):
    model = _model(tmp_path / "project" / "sparse" / "0")
    binary = _model(tmp_path / "project" / "sparse" / "1", COLMAP_BIN)
    partial = _model(tmp_path / "project" / "sparse" / "2", COLMAP_TXT[:2])
    # the sfm model is not registered: its formats are not looked for
    if "sfm" not in registry.PLUGINS:
        with pytest.raises(UsageError, match="no cases found below"):
            registry.locate(tmp_path / "project")
    _fake_plugin(monkeypatch, "sfm")
    cf = registry.locate(model)
    assert (cf.format, cf.model_type, cf.path, cf.directory) == ("colmap", "sfm", model / "cameras.txt", model)
    assert cf.is_project_file
    assert registry.locate(model / "points3D.txt").path == model / "cameras.txt"     # a file of it: the directory
    assert registry.locate(binary).path == binary / "cameras.bin"
    with pytest.raises(InputError, match="a case directory needs a case.toml"):
        registry.locate(partial)
    # below a directory, for batches: every model directory, named after it
    from snoop.batch.discover import discover
    refs = discover([tmp_path / "project"])
    assert [(r.path.relative_to(tmp_path).as_posix(), r.slug) for r in refs] == [
        ("project/sparse/0/cameras.txt", "sparse-0"), ("project/sparse/1/cameras.bin", "sparse-1")]
    assert [(r.path, r.slug) for r in discover([model])] == [(model / "cameras.txt", "0")]
    with pytest.raises(UsageError, match="2 cases below it"):
        registry.locate(tmp_path / "project")
    # a case.toml naming the model directory is that case, the directory not one of its own
    (tmp_path / "project" / "case.toml").write_text('[case]\nname = "p"\nmodel = "sfm"\n[files]\nformat = "colmap"\n'
                                                    'model = "sparse/0"\n')
    found = cases_below(tmp_path, registry.project_suffixes(), formats=registry.formats())
    assert [p.relative_to(tmp_path).as_posix() for p in found] == ["project/case.toml", "project/sparse/1/cameras.bin"]
    assert registry.locate(tmp_path / "project").format == "colmap"
    # a batch packs a model directory as the case's files, and not another case's with a case.toml
    from snoop.batch.pack import materialise, pack
    inputs = pack(registry.locate(model))
    assert sorted(inputs.files) == sorted(COLMAP_TXT) and inputs.case_file == "cameras.txt"
    assert registry.locate(materialise(inputs, tmp_path / "tmp")).format == "colmap"
    assert "sparse/1/cameras.bin" not in pack(registry.locate(tmp_path / "project")).files


def test_a_signature_directory_is_read_by_its_formats_reader(tmp_path, monkeypatch):
    calls = []

    def read(path, spec=None, text=""):
        calls.append((Path(path), spec is None))
        return types.SimpleNamespace(model_type="sfm")

    _fake_plugin(monkeypatch, "sfm")
    monkeypatch.setattr(registry, "FORMATS", tuple(f for f in FORMATS if f.name != "colmap") + (_colmap_copy(read),))
    model = _model(tmp_path / "m")
    case = registry.read_case(model)
    assert calls == [(model, True)] and case.file_format == "colmap"
    registry.read_case(_toml(tmp_path / "t", "sfm", "colmap"))
    assert calls[-1] == (tmp_path / "t" / "case.toml", False)
    # [case] model must be the format's; a model type whose case.toml needs a format says so
    with pytest.raises(InputError, match="format of model 'sfm'"):
        registry.read_case(_toml(tmp_path / "b", "bundle", "colmap"))
    (tmp_path / "n").mkdir()
    (tmp_path / "n" / "case.toml").write_text('[case]\nmodel = "sfm"\n[files]\nmodel = "."\n')
    with pytest.raises(InputError, match=r"\[files\] needs 'format' \(colmap\) for model 'sfm'"):
        registry.read_case(tmp_path / "n")


def test_a_directory_of_two_formats_is_an_error_that_says_so(tmp_path, monkeypatch):
    _fake_plugin(monkeypatch, "sfm")
    other = _colmap_copy(name="other", toml_format=None, directory_signature=(("cameras.txt", "frames.txt"),))
    monkeypatch.setattr(registry, "FORMATS", FORMATS + (other,))
    model = _model(tmp_path / "m", COLMAP_TXT + ("frames.txt",))
    with pytest.raises(InputError, match="holds the files of colmap and other"):
        registry.locate(model)


# -- what formats claim -------------------------------------------------------------------------------
def test_no_two_formats_claim_the_same_suffix_signature_or_toml_name():
    assert conflicts(FORMATS) == []
    assert len({f.name for f in FORMATS}) == len(FORMATS)


def test_the_claims_check_finds_a_clash():
    dgap, colmap, dbat = by_name("dgap"), by_name("colmap"), by_name("dbat")

    def like(f, **changes):
        fields = {x.name: object.__getattribute__(f, x.name) for x in dataclasses.fields(f)}
        return FileFormat(**{**fields, **changes})

    clashes = conflicts(FORMATS + (
        like(dgap, name="dgap2", case_toml=False),                                  # .cfg, .prj again
        like(dbat, name="dbat2"),                                                   # [files] format "dbat" again
        like(colmap, name="colmap2", toml_format=None, directory_signature=(COLMAP_TXT + ("extra.txt",),)),
        like(colmap, name="planar2", model_type="planar-block", toml_format=None, directory_signature=(),
             case_toml=True),                                                       # the planar case.toml again
        like(colmap, name="txt", model_type="x", toml_format=None, directory_signature=(), suffixes=(".txt",)),
    ))
    text = "\n".join(clashes)
    for piece in ("suffix '.cfg' claimed by dgap, dgap2", "suffix '.prj' claimed by dgap, dgap2",
                  "[files] format 'dbat' claimed by dbat, dbat2", "of colmap and",
                  "the case.toml of model 'planar-block' claimed by planar, planar2",
                  "signature file 'cameras.txt' of colmap has the suffix of txt's project files"):
        assert piece in text, text


def test_formats_name_their_readers_lazily_and_the_registry_imports_none():
    """Start-up: locating a case and asking for a plug-in's reader import no reader."""
    code = ("import json, sys\nfrom snoop import registry\n"
            f"registry.locate({str(CASES / 'dgap-schw-ack-dpe' / 'test.cfg')!r})\n"
            "registry.plugin('bundle').read, registry.plugin('bundle').write, registry.formats()\n"
            "print(json.dumps(sorted(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    mods = set(json.loads(out.stdout))
    assert not {m for m in mods if m.startswith(("snoop.io.dgap", "snoop.io.closerange", "snoop.io.planar",
                                                 "snoop.io.network", "snoop.io.colmap", "numpy"))}
    for f in FORMATS:                           # dotted names that name a module and an attribute
        for field in ("read", "write", "inputs"):
            value = object.__getattribute__(f, field)
            assert value is None or callable(value) or (isinstance(value, str) and ":" in value), (f.name, field)
            if isinstance(value, str) and importlib.util.find_spec(value.partition(":")[0]) is not None:
                assert callable(getattr(f, field)), (f.name, field)


def test_every_plugin_but_the_linear_model_reads_and_writes_through_formats():
    for t, p in registry.PLUGINS.items():
        mine = [f for f in FORMATS if f.model_type == t]
        assert (p.read is not None) == bool(mine) and (p.write is not None) == bool(mine), t
    assert registry.readable_types() == [t for t in registry.PLUGINS if t != "linear"]
