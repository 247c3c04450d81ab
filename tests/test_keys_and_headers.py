"""Issue 23, items 2 and 7: a misspelt table or key of case.toml, and a misspelt or
missing CSV column, are errors (exit 2) with one line naming the file, the line and
the field, and a "did you mean" -- never a silent default (``sigam0`` once gave Gama's
sigma0 of 10 and a wrong verdict). Every model type's case.toml (planar-block, network
plain and gama-local, bundle with [files] format = photomodeler / dbat, bundle with
[files] cfg) and every table its reader accepts; the headers of the plain network's
points.csv / observations.csv and of the planar models.csv / control.csv."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from snoop.cli import main
from snoop.errors import InputError
from snoop.io.keys import check_case_toml, did_you_mean, key_line, table_line
from test_input_validation import CONTROL, MODELS      # the same tiny planar block

ROOT = Path(__file__).resolve().parents[1]
CAMCAL = ROOT.parent / "shared" / "cases" / "real" / "dbat-camcal" / "raw"
need_camcal = pytest.mark.skipif(not (CAMCAL / "camcal-pmexport.txt").exists(),
                                 reason="DBAT's camcal data (../shared/cases/real) not available")


def run(capsys, path, verb="adjust"):
    """(exit code, the one line on stderr) of ``snoop VERB path``."""
    code = main([verb, str(path), "--quiet"] if verb == "screen" else [verb, str(path)])
    err = capsys.readouterr().err.strip()
    return code, err


def assert_rejected(capsys, path, where: str, text: str, verb="adjust"):
    code, err = run(capsys, path, verb)
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert f"{where}: " in err and text in err, err
    assert err.startswith("snoop: error: ")


# -- the cases -----------------------------------------------------------------------------------
PLANAR_TOML = """[case]
name = "tiny"
model = "planar-block"
description = "two models"

[files]
models = "models.csv"
control = "control.csv"

[stochastic]
sigma0 = 0.1
"""


def planar_case(d: Path, toml=PLANAR_TOML, models=MODELS, control=CONTROL) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    (d / "case.toml").write_text(toml)
    (d / "models.csv").write_text(models)
    (d / "control.csv").write_text(control)
    return d


NETWORK_TOML = """[case]
name = "levelling"
model = "network"

[files]
points = "points.csv"
observations = "observations.csv"

[network]
angle-unit = "gon"

[stochastic]
sigma0 = 1.0
"""
POINTS = "id,z,fix,adj\nA,100.0,z,\nB,,,z\nC,,,z\n"
OBSERVATIONS = ("kind,from,to,val,stdev\nheight-diff,A,B,1.002,1.0\nheight-diff,B,C,0.998,1.0\n"
                "height-diff,C,A,-2.003,1.0\nheight-diff,A,C,2.001,1.4\n")


def network_case(d: Path, toml=NETWORK_TOML, points=POINTS, observations=OBSERVATIONS) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    (d / "case.toml").write_text(toml)
    (d / "points.csv").write_text(points)
    (d / "observations.csv").write_text(observations)
    return d


def test_the_cases_as_written_adjust(tmp_path, capsys):
    assert main(["adjust", str(planar_case(tmp_path / "p"))]) == 0
    assert main(["adjust", str(network_case(tmp_path / "n"))]) == 0


# -- item 2: case.toml, planar-block -------------------------------------------------------------
PLANAR_KEYS = [
    ("sigam0", ("sigma0 = 0.1", "sigam0 = 0.1"), 11,
     "[stochastic] sigam0: unknown setting (known: sigma0); did you mean 'sigma0'?"),
    ("sigma_0", ("sigma0 = 0.1", "sigma_0 = 0.1"), 11,
     "[stochastic] sigma_0: unknown setting (known: sigma0); did you mean 'sigma0'?"),
    ("Sigma0", ("sigma0 = 0.1", "Sigma0 = 0.1"), 11, "did you mean 'sigma0'?"),
    ("stocastic", ("[stochastic]", "[stocastic]"), 10,
     "[stocastic]: unknown table (known: case, files, stochastic); did you mean [stochastic]?"),
    ("nmae", ('name = "tiny"', 'nmae = "tiny"'), 2,
     "[case] nmae: unknown setting (known: description, model, name); did you mean 'name'?"),
    ("descripton", ("description =", "descripton ="), 4, "[case] descripton: unknown setting"),
    ("files-key", ('control = "control.csv"', 'contrl = "control.csv"'), 8,
     "[files] contrl: unknown setting for model 'planar-block' (known: control, models); did you mean 'control'?"),
    ("files-table", ("[files]", "[file]"), 6,
     "[file]: unknown table (known: case, files, stochastic); did you mean [files]?"),
    ("unknown-table", ("[stochastic]", "[survey]\nteam = 3\n\n[stochastic]"), 10,
     "[survey]: unknown table (known: case, files, stochastic)"),
    ("dotted-key", ("sigma0 = 0.1", "sigma0 = 0.1\nsigma.0 = 0.2"), 12, "[stochastic] sigma: unknown setting"),
    ("inline-table", ("[case]", 'stocastic = { sigma0 = 0.1 }\n[case]'), 1,
     "[stocastic]: unknown table (known: case, files, stochastic); did you mean [stochastic]?"),
    ("key-in-the-wrong-table", ('[stochastic]\nsigma0 = 0.1\n', 'sigma0 = 0.1\n'), 10,
     "[files] sigma0: unknown setting for model 'planar-block' (known: control, models)"),
    ("outside-any-table", ("[case]", "sigma0 = 0.1\n[case]"), 1,
     "sigma0: unknown setting outside any table (known tables: case, files, stochastic); "
     "it belongs in a table: [stochastic] sigma0"),
]


@pytest.mark.parametrize("edit, line, text", [k[1:] for k in PLANAR_KEYS], ids=[k[0] for k in PLANAR_KEYS])
def test_planar_case_toml(tmp_path, capsys, edit, line, text):
    d = planar_case(tmp_path / "case", toml=PLANAR_TOML.replace(*edit))
    assert_rejected(capsys, d, f"{d / 'case.toml'}:{line}", text)


def test_planar_screen_says_the_same(tmp_path, capsys):
    d = planar_case(tmp_path / "case", toml=PLANAR_TOML.replace("sigma0", "sigam0"))
    assert_rejected(capsys, d, f"{d / 'case.toml'}:11", "did you mean 'sigma0'?", verb="screen")


# -- item 2: case.toml, network (plain and gama-local) --------------------------------------------
NETWORK_KEYS = [
    # the case: sigam0 fell back to Gama's default of 10 ("a priori 10")
    ("sigam0", ("sigma0 = 1.0", "sigam0 = 1.0"), 13,
     "[stochastic] sigam0: unknown setting (known: sigma0); did you mean 'sigma0'?"),
    ("stocastic", ("[stochastic]", "[stocastic]"), 12,
     "[stocastic]: unknown table (known: case, files, network, stochastic); did you mean [stochastic]?"),
    ("angle_unit", ("angle-unit", "angle_unit"), 10,
     "[network] angle_unit: unknown setting (known: angle-stdev, angle-unit, angles, axes-xy, azimuth-stdev, "
     "direction-stdev, distance-stdev, zenith-angle-stdev); did you mean 'angle-unit'?"),
    ("network-table", ("[network]", "[netwrok]"), 9, "[netwrok]: unknown table"),
    ("nmae", ('name = "levelling"', 'nmae = "levelling"'), 2, "[case] nmae: unknown setting"),
    ("files-key", ("observations =", "observation ="), 7,
     "[files] observation: unknown setting for model 'network' (known: gkf, observations, points); "
     "did you mean 'observations'?"),
    ("files-table", ("[files]", "[fils]"), 5, "[fils]: unknown table (known: case, files, network, stochastic); "
                                              "did you mean [files]?"),
]


@pytest.mark.parametrize("edit, line, text", [k[1:] for k in NETWORK_KEYS], ids=[k[0] for k in NETWORK_KEYS])
def test_network_case_toml(tmp_path, capsys, edit, line, text):
    d = network_case(tmp_path / "case", toml=NETWORK_TOML.replace(*edit))
    assert_rejected(capsys, d, f"{d / 'case.toml'}:{line}", text)


def _gkf_case(d: Path, extra: str) -> Path:
    from snoop.synthetic.network import direction_distance_network
    d.mkdir(parents=True)
    (d / "net.gkf").write_text(direction_distance_network(3, 3, seed=3).text)
    (d / "case.toml").write_text('[case]\nname = "net"\nmodel = "network"\n[files]\ngkf = "net.gkf"\n' + extra)
    return d


@pytest.mark.parametrize("extra, line, text", [
    ("[stochastic]\nsigma0 = 3.0\n", 6,
     "[stochastic]: not read for a gama-local case ([files] gkf): the XML's sigma-apr says it; remove the table"),
    ('[network]\nangle-unit = "deg"\n', 6, "[network]: not read for a gama-local case ([files] gkf)"),
    ("[stocastic]\nsigma0 = 3.0\n", 6, "did you mean [stochastic]?"),
    ('description = "x"\n', 6, "[files] description: unknown setting for model 'network'"),
    ('[case.more]\nx = 1\n', 6, "[case] more: unknown setting (known: description, model, name)"),
])
def test_gama_case_toml(tmp_path, capsys, extra, line, text):
    d = _gkf_case(tmp_path / "case", extra)
    assert_rejected(capsys, d, f"{d / 'case.toml'}:{line}", text)


# -- item 2: case.toml, bundle: PhotoModeler, DBAT, DGAP -----------------------------------------
def _dbat_case(d: Path, toml: str) -> Path:
    from test_closerange_readers import synthetic
    d.mkdir(parents=True)
    synthetic(d)
    (d / "case.toml").write_text(toml, encoding="utf-8")
    return d


DBAT_TOML = """[case]
name = "syn"
model = "bundle"
[files]
format = "dbat"
project = "s.xml"
[files.paths]
"ref/ctrl.txt" = "ref/ctrl.txt"
[camera]
estimate = ["cc"]
[stochastic]
sigma0 = 1.0
image_sigma_px = 0.25
"""
DBAT_KEYS = [
    ("image_sigma_pixel", ("image_sigma_px", "image_sigma_pixel"), 13,
     "[stochastic] image_sigma_pixel: unknown setting (known: image_sigma_px, sigma0); "
     "did you mean 'image_sigma_px'?"),
    ("sigam0", ("sigma0 =", "sigam0 ="), 12, "[stochastic] sigam0: unknown setting"),
    ("camra", ("[camera]", "[camra]"), 9,
     "[camra]: unknown table (known: camera, case, files, stochastic); did you mean [camera]?"),
    ("estimates", ("estimate =", "estimates ="), 10,
     "[camera] estimates: unknown setting (known: estimate); did you mean 'estimate'?"),
    ("nmae", ('name = "syn"', 'nmae = "syn"'), 2, "[case] nmae: unknown setting (known: description, model, name); "
                                                  "did you mean 'name'?"),
    ("projct", ("project =", "projct ="), 6,
     "[files] projct: unknown setting for format 'dbat' (known: format, paths, project); did you mean 'project'?"),
    ("a-photomodeler-key", ('project = "s.xml"', 'project = "s.xml"\ncontrol_format = "id,x,y,z"'), 7,
     "[files] control_format: unknown setting for format 'dbat' (known: format, paths, project)"),
    ("stocastic", ("[stochastic]", "[stocastic]"), 11, "did you mean [stochastic]?"),
    ("outside-any-table", ("[case]", "image_sigma_px = 0.25\n[case]"), 1,
     "image_sigma_px: unknown setting outside any table (known tables: camera, case, files, stochastic); "
     "it belongs in a table: [stochastic] image_sigma_px"),
]


@pytest.mark.parametrize("edit, line, text", [k[1:] for k in DBAT_KEYS], ids=[k[0] for k in DBAT_KEYS])
def test_dbat_case_toml(tmp_path, capsys, edit, line, text):
    d = _dbat_case(tmp_path / "case", DBAT_TOML.replace(*edit))
    assert_rejected(capsys, d, f"{d / 'case.toml'}:{line}", text)


def test_dbat_formt_is_guessed(tmp_path):
    from snoop.io.closerange import read_closerange_case
    d = _dbat_case(tmp_path / "case", DBAT_TOML.replace('format = "dbat"', 'formt = "dbat"'))
    with pytest.raises(InputError) as e:
        read_closerange_case(d)
    assert e.value.line == 5 and e.value.message.endswith("did you mean 'format'?"), e.value.message


def test_dbat_case_toml_as_written_reads(tmp_path):
    from snoop.io.closerange import read_closerange_case
    p = read_closerange_case(_dbat_case(tmp_path / "case", DBAT_TOML))
    assert p.cameras["7"].estimate == {"cc"} and {m.sx for m in p.marks} == {0.25}


def test_cleaned_close_range_case_reads_back(tmp_path):
    """The case.toml that --clean-out writes passes the check (it names only known keys)."""
    from snoop.io.closerange import read_closerange_case, to_bundle_case, write_bundle_case
    p = read_closerange_case(_dbat_case(tmp_path / "case", DBAT_TOML))
    toml = write_bundle_case(to_bundle_case(p), tmp_path / "clean")
    q = read_closerange_case(toml)
    assert len(q.marks) == len(p.marks) and q.sigma0_prior == p.sigma0_prior


def _camcal_case(d: Path, extra: str = "", files_extra: str = "") -> Path:
    d.mkdir(parents=True)
    (d / "case.toml").write_text(
        f'[case]\nname = "camcal"\nmodel = "bundle"\n[files]\nformat = "photomodeler"\n'
        f'export = "{CAMCAL / "camcal-pmexport.txt"}"\ncontrol = "{CAMCAL / "camcal-fixed.txt"}"\n'
        f'control_format = "id,label,x,y,z"\n{files_extra}' + extra, encoding="utf-8")
    return d


@need_camcal
@pytest.mark.parametrize("files_extra, extra, line, text", [
    ("", "[camra]\nestimate = [\"cc\"]\n", 9,
     "[camra]: unknown table (known: camera, case, files, stochastic); did you mean [camera]?"),
    ("", "[stochastic]\nimage_sigma_pixel = 0.5\n", 10,
     "[stochastic] image_sigma_pixel: unknown setting (known: image_sigma_px, sigma0); "
     "did you mean 'image_sigma_px'?"),
    ('check_fromat = "id,label,x,y,z"\n', "", 9,
     "[files] check_fromat: unknown setting for format 'photomodeler' (known: check, check_format, control, "
     "control_format, export, format); did you mean 'check_format'?"),
    ('project = "x.xml"\n', "", 9, "[files] project: unknown setting for format 'photomodeler'"),
    ("", '[camera]\nestimate = ["cc"]\nfix = ["K3"]\n', 11, "[camera] fix: unknown setting (known: estimate)"),
])
def test_photomodeler_case_toml(tmp_path, capsys, files_extra, extra, line, text):
    d = _camcal_case(tmp_path / "case", extra, files_extra)
    assert_rejected(capsys, d, f"{d / 'case.toml'}:{line}", text)


@need_camcal
def test_photomodeler_case_toml_as_written_adjusts(tmp_path, capsys):
    d = _camcal_case(tmp_path / "case", '[camera]\nestimate = ["cc"]\n[stochastic]\nsigma0 = 1.0\n')
    assert main(["adjust", str(d)]) == 0, capsys.readouterr().err


@pytest.mark.parametrize("files, extra, line, text", [
    ('cfg = "test.cfg"\n', "[stochastic]\nsigma0 = 2.0\n", 6, "[stochastic]: unknown table (known: case, files)"),
    ('cfg = "test.cfg"\n', "", 2, "[case] nmae: unknown setting (known: description, model, name); "
                                   "did you mean 'name'?"),
    ('formt = "dbat"\n', "", 5, "[files] formt: unknown setting (known: cfg); did you mean 'format'?"),
])
def test_dgap_case_toml(tmp_path, capsys, files, extra, line, text):
    d = tmp_path / "case"
    shutil.copytree(ROOT / "cases" / "dgap-schw-ack-dpe", d)
    (d / "case.toml").write_text(f'[case]\n{"nmae" if line == 2 else "name"} = "dgap"\nmodel = "bundle"\n'
                                 f'[files]\n{files}{extra}')
    assert_rejected(capsys, d, f"{d / 'case.toml'}:{line}", text)


def test_dgap_case_toml_check():
    """The check the DGAP case.toml needs (the registry calls it), on its own."""
    from snoop.io.keys import check_dgap_case_toml
    text = '[case]\nname = "dgap"\nmodel = "bundle"\n[files]\nformt = "dbat"\n'
    with pytest.raises(InputError) as e:
        check_dgap_case_toml("case.toml", text, {"case": {"name": "dgap", "model": "bundle"},
                                                 "files": {"formt": "dbat"}})
    assert str(e.value) == ("case.toml:5: [files] formt: unknown setting (known: cfg); did you mean 'format'?")
    check_dgap_case_toml("case.toml", "", {"case": {"model": "bundle"}, "files": {"cfg": "test.cfg"}})


# -- item 7: the CSV headers -----------------------------------------------------------------------
NETWORK_HEADERS = [
    ("value-for-val", "observations.csv", OBSERVATIONS.replace(",val,", ",value,"), None, 1,
     "column 'value': unknown (known: kind, from, to, val, stdev, set, bs, fs, from_dh, to_dh, dist, dx, dy, dz, "
     "sdx, sdy, sdz, x, y, z, sx, sy, sz); did you mean 'val'?"),
    ("stdev-column-missing", "observations.csv",
     "\n".join(r.rsplit(",", 1)[0] for r in OBSERVATIONS.splitlines()) + "\n", None, 1,
     "missing column stdev or dist (the height difference on line 2 needs one of them; "
     "header has kind, from, to, val)"),
    ("stddev-for-stdev", "observations.csv", OBSERVATIONS.replace(",stdev", ",stddev"), None, 1,
     "column 'stddev': unknown (known: "),
    ("fixed-for-fix", "points.csv", POINTS.replace(",fix,", ",fixed,"), None, 1,
     "column 'fixed': unknown (known: id, x, y, z, fix, adj); did you mean 'fix'?"),
    ("adj-capitalised", "points.csv", POINTS.replace(",adj", ",Adj"), None, 1, "did you mean 'adj'?"),
    ("id-capitalised", "points.csv", POINTS.replace("id,", "ID,"), None, 1,
     "missing column(s) id (header has ID, z, fix, adj); did you mean 'id' for 'ID'?"),
    ("semicolons", "observations.csv", OBSERVATIONS.replace(",", ";"), None, 1,
     "the header is separated by semicolons, not commas: write the file comma-separated, "
     "with '.' as the decimal point"),
    ("tabs", "points.csv", POINTS.replace(",", "\t"), None, 1, "the header is separated by tabs, not commas"),
    ("decimal-commas-in-a-row", "observations.csv", OBSERVATIONS.replace("1.002,1.0", "1,002,1,0"), None, 2,
     "7 fields, the header has 5 (decimal commas? write numbers as 12.5, not 12,5: the comma separates fields)"),
    ("decimal-comma-quoted", "observations.csv", OBSERVATIONS.replace("1.002,1.0", '"1,002",1.0'), None, 2,
     "field 'val': '1,002' is not a number (a decimal comma? write 1.002)"),
    ("distance-stdev-column-missing", "observations.csv", "kind,from,to,val\ndistance,A,B,100.0\n",
     "id,x,y,fix,adj\nA,0,0,xy,\nB,100,0,,xy\n", 1,
     "missing column stdev (the distance on line 2 has no stdev and [network] has no distance-stdev; "
     "header has kind, from, to, val)"),
    ("vector-columns-missing", "observations.csv", "kind,from,to,dx,dy,dz\nvector,A,B,1,2,3\n",
     "id,x,y,z,fix,adj\nA,0,0,0,xyz,\nB,,,,,xyz\n", 1,
     "missing column sdx (the vector on line 2 needs it; header has kind, from, to, dx, dy, dz)"),
]


@pytest.mark.parametrize("name, text, points, line, message", [h[1:] for h in NETWORK_HEADERS],
                         ids=[h[0] for h in NETWORK_HEADERS])
def test_network_csv_header(tmp_path, capsys, name, text, points, line, message):
    d = network_case(tmp_path / "case", **{name.split(".")[0]: text}, **({"points": points} if points else {}))
    assert_rejected(capsys, d, f"{d / name}:{line}", message)


PLANAR_HEADERS = [
    ("codes-for-code", "models.csv", MODELS.replace(",code", ",codes"), 1,
     "column 'codes': unknown (known: model, point, x, y, code, sx, sy, use, original_point); did you mean 'code'?"),
    ("X-Y-lower-case", "control.csv", CONTROL.replace("X,Y", "x,y"), 1,
     "missing column(s) X, Y (header has point, x, y); did you mean 'X' for 'x', 'Y' for 'y'?"),
    ("yy-for-y", "models.csv", MODELS.replace(",y,", ",yy,"), 1,
     "missing column(s) y (header has model, point, x, yy, code); did you mean 'y' for 'yy'?"),
    ("semicolons", "models.csv", MODELS.replace(",", ";"), 1, "the header is separated by semicolons, not commas"),
    ("semicolons-and-decimal-commas", "control.csv", CONTROL.replace(",", ";").replace(".", ","), 1,
     "the header is separated by semicolons, not commas: write the file comma-separated, "
     "with '.' as the decimal point"),
    ("tabs", "control.csv", CONTROL.replace(",", "\t"), 1, "the header is separated by tabs, not commas"),
    ("decimal-commas-in-a-row", "control.csv", CONTROL.replace("5,200.0,0.0", "5,200,0,0,0"), 4,
     "5 fields, the header has 3 (decimal commas? write numbers as 12.5, not 12,5: the comma separates fields)"),
    ("decimal-comma-quoted", "models.csv", MODELS.replace("11,2,100.0,", '11,2,"100,0",'), 3,
     "field 'x': '100,0' is not a number (a decimal comma? write 100.0)"),
    ("thousands-and-decimal-comma", "control.csv", CONTROL.replace("5,200.0,", '5,"1.200,5",'), 4,
     "field 'X': '1.200,5' is not a number (a decimal comma? write 1200.5)"),
]


@pytest.mark.parametrize("name, text, line, message", [h[1:] for h in PLANAR_HEADERS],
                         ids=[h[0] for h in PLANAR_HEADERS])
def test_planar_csv_header(tmp_path, capsys, name, text, line, message):
    d = planar_case(tmp_path / "case", **{name.split(".")[0]: text})
    assert_rejected(capsys, d, f"{d / name}:{line}", message)


def test_extra_columns_are_still_kept(tmp_path, capsys):
    """A column whose name is not close to a known one is kept, as documented."""
    d = planar_case(tmp_path / "p", models=MODELS.replace(",code\n", ",code,operator\n").replace(" 1\n", " 1,ws\n")
                    .replace(" 2\n", " 2,ws\n"))
    assert main(["adjust", str(d)]) == 0, capsys.readouterr().err
    d = network_case(tmp_path / "n", points=POINTS.replace("adj\n", "adj,note\n").replace(",z\n", ",z,x\n")
                     .replace("z,\n", "z,,\n"))
    assert main(["adjust", str(d)]) == 0, capsys.readouterr().err


# -- the helpers ---------------------------------------------------------------------------------
def test_did_you_mean():
    assert did_you_mean("sigam0", {"sigma0"}) == "sigma0"
    assert did_you_mean("angle_unit", {"angle-unit", "angles"}) == "angle-unit"
    assert did_you_mean("SIGMA0", {"sigma0"}) == "sigma0"
    assert did_you_mean("stocastic", {"case", "files", "stochastic"}) == "stochastic"
    assert did_you_mean("survey", {"case", "files", "stochastic"}) is None


def test_lines_are_found_in_their_table():
    text = ('# a comment\n[case]\nname = "x"\ndescription = """\nname = "in a string"\n[not a table]\n"""\n'
            '[files]\n"name" = "a"\n[files.paths]\n"ref/a.txt" = "b"\nstochastic.sigma0 = 1\n')
    assert key_line(text, "case", "name") == 3
    assert key_line(text, "files", "name") == 9
    assert key_line(text, "files", "paths") == 10
    assert key_line(text, "files.paths", "ref/a.txt") == 11
    assert key_line(text, "files.paths", "stochastic") == 12         # a dotted key inside [files.paths]
    assert table_line(text, "case") == 2 and table_line(text, "not a table") is None
    assert key_line(text, None, "case") == 2


def test_check_case_toml_leaves_a_table_that_is_no_table_to_the_reader():
    check_case_toml("c.toml", "stochastic = 3\n", {"stochastic": 3}, {"stochastic": {"sigma0"}})
    with pytest.raises(InputError, match=r"c.toml:2: \[stochastic\] s: unknown setting \(known: sigma0\)$"):
        check_case_toml("c.toml", "[stochastic]\ns = 1\n", {"stochastic": {"s": 1}}, {"stochastic": {"sigma0"}})
