"""A user's first hour, the rest (issue 23): ``snoop --help`` names the default case
short, not by the absolute path of the installation; ``snoop report --all`` finds the
bundled cases from any directory; a misspelt ``[case]`` table gets a "did you mean";
a batch of several cases on a terminal prints one line per case beside its progress
bar, the full history with ``-v``, alone, or into a file (item 14)."""
from __future__ import annotations

import argparse
import tomllib

import pytest

from snoop import cli
from snoop.cli import build_parser, main
from snoop.io.case import DEFAULT_CASE


# -- --help ------------------------------------------------------------------------------
@pytest.mark.parametrize("verb", ["adjust", "screen", "report", "compare"])
def test_the_help_names_the_default_case_short(verb, capsys):
    assert main([verb, "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert str(DEFAULT_CASE) not in out and str(DEFAULT_CASE.parents[3]) not in out
    assert "the bundled sample" in out and "snoop/samples/schneider/completed" in out


# -- report --all -----------------------------------------------------------------------------
def test_report_all_finds_the_bundled_cases_from_any_directory(tmp_path, monkeypatch, capsys):
    pytest.importorskip("matplotlib")
    pairs = cli.bundled_cases()
    assert all(case.is_absolute() and case.is_dir() for case, _ in pairs)
    assert all(log is None or log.is_file() for _, log in pairs)
    monkeypatch.chdir(tmp_path)                        # not the repository root
    assert main(["report", "--all", "--report", str(tmp_path / "out"), "--quiet"]) == 1
    written = sorted(p.parent.name for p in (tmp_path / "out").glob("*/index.html"))
    assert written == ["schneider", "schneider-completed"]
    text = (tmp_path / "out" / "schneider-completed" / "report.md").read_text(encoding="utf-8")
    assert "## Comparison with the manual Fehlersuche" in text      # its manual log was found too


# -- [kase] -----------------------------------------------------------------------------------
@pytest.mark.parametrize("text, line, table", [("[kase]\nname = 'x'\nmodel = 'planar-block'\n", 1, "kase"),
                                                ("# a comment\n[Case]\nmodel = 'network'\n", 2, "Case"),
                                                ("[files]\nmodels = 'm.csv'\n\n[cas]\nmodel = 'x'\n", 4, "cas")])
def test_a_misspelt_case_table_gets_a_did_you_mean(text, line, table):
    from snoop.io.keys import missing_table
    err = missing_table("case.toml", text, tomllib.loads(text), "case")
    assert err.line == line
    assert str(err) == (f"case.toml:{line}: [{table}]: unknown table (known: camera, case, datum, files, network, "
                        f"stochastic); did you mean [case]?")


@pytest.mark.parametrize("text", ["[camera]\nestimate = []\n", "[files]\nmodels = 'm.csv'\n", "name = 'x'\n"])
def test_a_known_table_is_not_taken_for_case(text):
    from snoop.io.keys import missing_table
    err = missing_table("case.toml", text, tomllib.loads(text), "case")
    assert str(err) == "case.toml: missing table [case]" and err.line is None


# -- item 14: what a batch prints per case ---------------------------------------------------
def _args(*argv):
    return build_parser().parse_args(list(argv))


def test_several_cases_on_a_terminal_print_a_line_each_unless_verbose():
    batch_text = cli.batch_text
    assert batch_text(_args("screen", "a", "b"), 2, terminal=True) == ""
    assert batch_text(_args("screen", "a", "b", "-v"), 2, terminal=True) == "history"
    assert batch_text(_args("screen", "a", "b", "--verbose"), 2, terminal=True) == "history"
    assert batch_text(_args("screen", "a", "b"), 2, terminal=False) == "history"        # a log: everything
    assert batch_text(_args("screen", "a", "--out", "o"), 1, terminal=True) == "history"  # alone
    assert batch_text(_args("report", "a", "b"), 2, terminal=True) == ""
    assert batch_text(_args("compare", "a", "b"), 2, terminal=True) == "comparison"


def test_verbose_is_an_option_of_the_screening_verbs_only(capsys):
    assert isinstance(_args("screen", "-v"), argparse.Namespace)
    assert main(["adjust", "-v"]) == 2
    assert "unrecognized arguments: -v" in capsys.readouterr().err
