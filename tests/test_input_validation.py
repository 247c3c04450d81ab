"""Every validation rule: one line naming file, line and field, exit code 2, no traceback."""
import pytest

from snoop.cli import main

MODELS = """model,point,x,y,code
11,1,0.0,0.0,HO 1
11,2,100.0,0.0,TP 2
11,3,100.0,100.0,TP 2
11,4,0.0,100.0,HO 1
12,2,0.0,0.0,TP 2
12,3,0.0,100.0,TP 2
12,5,100.0,0.0,HO 1
12,6,100.0,100.0,HO 1
"""
CONTROL = """point,X,Y
1,0.0,0.0
4,0.0,100.0
5,200.0,0.0
6,200.0,100.0
"""
TOML = """[case]
name = "tiny"
model = "planar-block"
[files]
models = "models.csv"
control = "control.csv"
[stochastic]
sigma0 = 0.1
"""


def make_case(tmp_path, models=MODELS, control=CONTROL, toml=TOML):
    d = tmp_path / "case"
    d.mkdir(exist_ok=True)
    if models is not None:
        (d / "models.csv").write_text(models)
    if control is not None:
        (d / "control.csv").write_text(control)
    if toml is not None:
        (d / "case.toml").write_text(toml)
    return d


def run_error(capsys, path, verb="adjust"):
    code = main([verb, str(path)])
    err = capsys.readouterr().err.strip()
    return code, err


def test_valid_tiny_case_adjusts(tmp_path, capsys):
    assert main(["adjust", str(make_case(tmp_path))]) == 0


@pytest.mark.parametrize("verb", ["adjust", "screen"])
@pytest.mark.parametrize("change, where, text", [
    (dict(models=None), "models.csv", "file not found"),
    (dict(control=None), "control.csv", "file not found"),
    (dict(toml=None), "case.toml", "file not found"),
    (dict(models=MODELS.replace("model,point,x,y,code", "model,point,x,code")), "models.csv:1", "missing column(s) y"),
    (dict(control=CONTROL.replace("point,X,Y", "point,X")), "control.csv:1", "missing column(s) Y"),
    (dict(models=MODELS.replace("11,2,100.0,0.0", "11,2,1OO.0,0.0")), "models.csv:3", "field 'x': '1OO.0' is not a number"),
    (dict(models=MODELS.replace("11,3,100.0,100.0", "11,3,100.0,nan")), "models.csv:4", "field 'y': 'nan' is not a finite number"),
    (dict(control=CONTROL.replace("5,200.0,0.0", "5,inf,0.0")), "control.csv:4", "field 'X': 'inf' is not a finite number"),
    (dict(models=MODELS + "11,2,5.0,5.0,TP 2\n"), "models.csv:10", "point 2 measured twice in model 11 (first on line 3)"),
    (dict(control=CONTROL + "1,1.0,1.0\n"), "control.csv:6", "control point 1 given twice"),
    (dict(toml=TOML.replace('"planar-block"', '"levelling"')), "case.toml:3", "unknown model type 'levelling'"),
    (dict(toml=TOML.replace("sigma0 = 0.1", "sigma0 = -1")), "case.toml", "sigma0 must be a positive number"),
    (dict(toml=TOML.replace("[files]", "[files")), "case.toml:4", "TOML"),
    (dict(models=MODELS.replace("11,1,0.0,0.0,HO 1", "11,1,0.0,HO 1")), "models.csv:2", "4 fields, the header has 5"),
    (dict(control="point,X,Y,sx,sy,group\n1,0,0,0.1,0.1,3\n"), "control.csv:2", "weight group must be 1"),
    (dict(control="point,X,Y,sx,sy\n1,0,0,0,0.1\n"), "control.csv:2", "field 'sx': sigma must be positive"),
    (dict(models=""), "models.csv", "file is empty"),
])
def test_validation_rule(tmp_path, capsys, verb, change, where, text):
    case = make_case(tmp_path, **change)
    code, err = run_error(capsys, case, verb)
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert where in err and text in err, err
    assert "Traceback" not in err


def test_missing_case_directory(tmp_path, capsys):
    code, err = run_error(capsys, tmp_path / "nothing")
    assert code == 2 and "no such case" in err


def test_unknown_option_exit_code(capsys):
    assert main(["screen", "--strategy", "magic"]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_input_files_are_not_modified(tmp_path, capsys):
    case = make_case(tmp_path)
    before = {p.name: p.read_bytes() for p in case.iterdir()}
    main(["screen", str(case), "--clean-out", str(tmp_path / "clean"), "--json", str(tmp_path / "r.json")])
    assert {p.name: p.read_bytes() for p in case.iterdir()} == before


def test_internal_error_is_one_line_exit_4(monkeypatch, capsys, tmp_path):
    import snoop.cli as cli

    def boom(args, console):
        raise RuntimeError("something unexpected")
    monkeypatch.setattr(cli, "cmd_adjust", boom)
    monkeypatch.delenv("SNOOP_DEBUG", raising=False)
    assert cli.main(["adjust", str(make_case(tmp_path))]) == 4
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "internal error" in err and "SNOOP_DEBUG" in err


@pytest.mark.parametrize("toml, text", [
    (TOML.replace('models = "models.csv"', "models = 0"), "models must be a file name"),
    (TOML.replace('name = "tiny"', "name = 3"), "name must be a string"),
    (TOML.replace("sigma0 = 0.1", "sigma0 = true"), "sigma0 must be a positive number"),
])
def test_case_toml_types(tmp_path, capsys, toml, text):
    code, err = run_error(capsys, make_case(tmp_path, toml=toml))
    assert code == 2 and text in err and len(err.splitlines()) == 1
