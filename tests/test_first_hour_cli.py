"""A user's first hour with the command line (issue 23, items 6, 8 and 9): an option
error is one line with a pointer to the verb's --help (no usage block), ``snoop`` alone
names the verbs, ``--version``; every verb finds a case in a directory the same way
(``adjust`` of a directory that holds one project file, "no cases found below DIR" for
an empty one, before any batch is written); the default case is package data and works
from any directory."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

from snoop import cli
from snoop.cli import SCREENING_VERBS, main
from snoop.io.case import DEFAULT_CASE, SAMPLES

ROOT = Path(__file__).resolve().parents[1]
DGAP = ROOT / "cases" / "dgap-schw-ack-dpe"


def _err_lines(capsys) -> list:
    return capsys.readouterr().err.strip().splitlines()


# -- item 6: option errors, snoop alone, --version ------------------------------------
@pytest.mark.parametrize("verb", ["adjust", *SCREENING_VERBS])
def test_a_bad_option_value_is_one_line_and_a_pointer_to_the_verbs_help(verb, capsys):
    assert main([verb, str(DGAP / "test.cfg"), "--alpha0", "2"]) == 2
    err = _err_lines(capsys)
    assert err == [f"snoop: error: --alpha0: 2 is not between 0 and 1; snoop {verb} --help lists the options"]


def test_an_unknown_option_and_an_unknown_choice_print_no_usage_block(capsys):
    assert main(["screen", "--alpah0", "0.01"]) == 2
    err = _err_lines(capsys)
    assert err == ["snoop: error: unrecognized arguments: --alpah0; snoop screen --help lists the options"]
    assert main(["screen", "--strategy", "magic"]) == 2
    err = _err_lines(capsys)
    assert len(err) == 1 and err[0].startswith("snoop: error: --strategy: invalid choice: 'magic'")
    assert "usage:" not in err[0] and err[0].endswith("; snoop screen --help lists the options")


def test_snoop_alone_names_the_verbs(capsys):
    assert main([]) == 2
    err = _err_lines(capsys)
    assert err == ["snoop: error: give a verb: adjust, screen, report or compare; snoop --help says what each does"]
    assert main(["scren"]) == 2
    err = _err_lines(capsys)
    assert err == ["snoop: error: unknown verb 'scren': give adjust, screen, report or compare; snoop --help says "
                   "what each does"]


def _pyproject_version() -> str:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]


def test_version_prints_the_installed_version_without_numpy():
    script = ("import io, sys\nfrom snoop.cli import main\nsys.stdout = io.StringIO()\nrc = main(['--version'])\n"
              "out = sys.stdout.getvalue()\nsys.stdout = sys.__stdout__\n"
              "print(repr((rc, out, 'numpy' in sys.modules, 'scipy' in sys.modules)))")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    rc, out, numpy, scipy = eval(done.stdout.strip().splitlines()[-1])
    assert rc == 0 and not numpy and not scipy
    assert out == f"snoop {metadata.version('snoop-qa')}\n"


def test_version_falls_back_to_pyproject(monkeypatch):
    def missing(name):
        raise metadata.PackageNotFoundError(name)
    monkeypatch.setattr(metadata, "version", missing)
    assert cli.installed_version() == _pyproject_version()


# -- item 8: every verb finds a case in a directory the same way -------------------------
def test_adjust_of_a_directory_finds_its_project_file(tmp_path, capsys):
    assert main(["adjust", str(DGAP), "--json", str(tmp_path / "dir.json")]) == 0
    by_dir = capsys.readouterr().out
    assert main(["adjust", str(DGAP / "test.cfg"), "--json", str(tmp_path / "cfg.json")]) == 0
    by_file = capsys.readouterr().out
    assert by_dir == by_file
    assert json.loads((tmp_path / "dir.json").read_text()) == json.loads((tmp_path / "cfg.json").read_text())


def test_adjust_of_a_directory_of_several_cases_names_them(tmp_path, capsys):
    for name in ("a", "b"):
        shutil.copytree(DGAP, tmp_path / name)
    assert main(["adjust", str(tmp_path)]) == 2
    err = _err_lines(capsys)
    assert len(err) == 1 and "a/test.cfg" in err[0] and "b/test.cfg" in err[0], err
    assert "adjust takes one case" in err[0]


@pytest.mark.parametrize("verb", ["adjust", *SCREENING_VERBS])
def test_an_empty_directory_has_no_cases_below_it(verb, tmp_path, capsys):
    empty = tmp_path / "empty"
    (empty / ".hidden").mkdir(parents=True)
    (empty / ".hidden" / "case.toml").write_text("[case]\n")        # hidden: not searched
    assert main([verb, str(empty)]) == 2
    err = _err_lines(capsys)
    assert len(err) == 1 and err[0].startswith(f"snoop: error: no cases found below {empty}"), err


@pytest.mark.parametrize("verb", SCREENING_VERBS)
def test_an_empty_directory_with_out_writes_no_batch(verb, tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main([verb, str(empty), "--out", str(tmp_path / "results")]) == 2
    assert f"no cases found below {empty}" in capsys.readouterr().err
    assert not (tmp_path / "results").exists()
    # an existing --out directory is left as it was; with a good case beside it, too
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "keep.txt").write_text("x")
    assert main([verb, str(DGAP / "test.cfg"), str(empty), "--out", str(tmp_path / "results")]) == 2
    assert "no cases found below" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == ["keep.txt"]


def test_a_case_directory_without_its_case_toml_says_so_and_writes_no_batch(tmp_path, capsys):
    case = tmp_path / "case"
    case.mkdir()
    (case / "models.csv").write_text("model,point,x,y\n")
    assert main(["screen", str(case), "--out", str(tmp_path / "results")]) == 2
    err = _err_lines(capsys)
    assert err == [f"snoop: error: {case / 'case.toml'}: file not found (a case directory needs a case.toml; no "
                   f"cases found below {case} either)"]
    assert not (tmp_path / "results").exists()


# -- item 9: the default case is package data -----------------------------------------
def test_the_default_case_is_the_packages_sample_and_the_same_as_the_repositorys():
    import snoop
    package = Path(snoop.__file__).resolve().parent
    assert DEFAULT_CASE.is_relative_to(package) and (DEFAULT_CASE / "case.toml").is_file()
    pairs = [(DEFAULT_CASE / f, ROOT / "cases" / "schneider" / "completed" / f)
             for f in ("case.toml", "models.csv", "control.csv")]
    pairs.append((SAMPLES / "schneider" / "manual.toml", ROOT / "cases" / "schneider" / "manual.toml"))
    for shipped, repository in pairs:
        assert shipped.read_bytes() == repository.read_bytes(), f"{shipped} differs from {repository}"
    # every file of the sample is package data (pyproject's globs)
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["snoop"]
    shipped = {p for g in globs for p in package.glob(g)}
    assert {p for p in SAMPLES.rglob("*") if p.is_file() and "__pycache__" not in p.parts} <= shipped


def test_the_default_case_works_from_any_directory(tmp_path, monkeypatch, capsys):
    done = subprocess.run([sys.executable, "-m", "snoop", "screen", "--quiet"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert done.returncode == 1, done.stderr
    assert "221" in done.stdout and "3142" in done.stdout and "206" in done.stdout
    monkeypatch.chdir(tmp_path)
    assert main(["adjust", "--json", "adjust.json"]) == 0
    assert json.loads((tmp_path / "adjust.json").read_text())["case"] == "schneider-completed"
    capsys.readouterr()
    assert main(["compare", "--quiet"]) == 1                # its manual log is shipped beside it
    assert "manual.toml" in capsys.readouterr().out


def test_the_top_level_help_names_the_inputs_and_the_exit_codes(capsys):
    from snoop.cli import main
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for text in ("*.cfg", "*.gkf", "case.toml", "PhotoModeler", "DBAT", "exit codes", "1 gross errors found",
                 "3 the adjustment failed", "4 internal error"):
        assert text in out, text
