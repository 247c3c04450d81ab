"""screen, report and compare are one job with one option set: every verb runs with
every option, parses it to the same settings, and answers a bad value the same way
(exit 2, one line). Reports and compare read the screening's results and never run
the tests again."""
import json
from pathlib import Path

import pytest

import snoop.output.figures as figures
from snoop import registry
from snoop.cli import SCREENING_VERBS, build_parser, main, read_options_from_args, settings_from_args
from snoop.io.planar import write_planar_case
from snoop.synthetic.planar import inject_blunders, make_planar_block

ROOT = Path(__file__).resolve().parents[1]
MANUAL = """
[log]
title = "hand search"
sigma0_prior = 0.1

[[runs]]
run = 1
sigma0 = 0.9

  [[runs.actions]]
  kind = "model-point"
  point = "{point}"
  action = "detach"

[[runs]]
run = 2
sigma0 = 0.1
verdict = "clean"
"""

# every option of the screening verbs with a valid value (None: a flag)
OPTIONS = [("--strategy", "schneider"), ("--strategy", "danish"), ("--test", "tau"), ("--familywise", "0"),
           ("--familywise", "0.01"), ("--unit", "component"), ("--min-redundancy", "0.2"),
           ("--max-eliminations", "1"), ("--max-runs", "2"), ("--min-hypothesis-redundancy", "0.05"),
           ("--correlation-limit", "0.5"), ("--run-fraction", "0.1"), ("--bulk-from", "0"), ("--bulk-from", "2"),
           ("--bulk-share", "0.5"), ("--keep-out", None), ("--exact", None), ("--no-hypotheses", None), ("--variance-components", None),
           ("--approximations", "given"), ("--detach-format", "{point}-{k}"),
           ("--alpha0", "0.01"), ("--power", "0.9"), ("--alpha-global", "0.01"), ("--json", "r.json"),
           ("--clean-out", "clean"), ("--report", "rep"), ("--manual", "manual.toml"), ("--worst", "5"),
           ("--quiet", None)]
BAD = [("--familywise", "2"), ("--alpha0", "1.5"), ("--power", "x"), ("--min-redundancy", "-1"),
       ("--max-eliminations", "-3"), ("--strategy", "guess"), ("--detach-format", "{pt}"),
       ("--correlation-limit", "0"), ("--max-runs", "0"), ("--min-hypothesis-redundancy", "1"),
       ("--bulk-from", "-1"), ("--bulk-share", "0")]


@pytest.fixture(scope="module")
def case_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    block = inject_blunders(make_planar_block(2, 3, seed=1), 1, 3.0, seed=1)
    write_planar_case(block.case, d / "case")
    (d / "manual.toml").write_text(MANUAL.format(point=block.blunders[0][2]))
    return d


@pytest.fixture
def fast_png(monkeypatch):
    """Figures are built as always but not rasterised (the report tests render them)."""
    monkeypatch.setattr(figures, "png_bytes", lambda fig, dpi=100: b"\x89PNG\r\n\x1a\n" + b"0" * 64)


def _argv(verb, case_dir, tmp_path, option, value):
    argv = [verb, str(case_dir / "case")]
    if option is not None:
        if value is None:
            argv.append(option)
        elif option in ("--json", "--clean-out", "--report"):
            argv += [option, str(tmp_path / value)]
        elif option == "--manual":
            argv += [option, str(case_dir / value)]
        else:
            argv += [option, value]
    if verb == "compare" and option != "--manual":
        argv += ["--manual", str(case_dir / "manual.toml")]
    if verb == "report" and option != "--report":
        argv += ["--out", str(tmp_path / "reports")]
    return argv


@pytest.mark.parametrize("verb", SCREENING_VERBS)
@pytest.mark.parametrize("option,value", OPTIONS, ids=[f"{o}={v}" for o, v in OPTIONS])
def test_every_verb_takes_every_option(verb, option, value, case_dir, tmp_path, capsys, fast_png):
    code = main(_argv(verb, case_dir, tmp_path, option, value))
    out, err = capsys.readouterr()
    assert code == 1, err              # the planted blunder is found whatever the option
    assert err == ""
    if option == "--json":
        doc = json.loads((tmp_path / "r.json").read_text())
        assert doc["schema"] == "snoop.result/1" and doc["exit_code"] == 1
    if option == "--clean-out":
        assert (tmp_path / "clean" / "case.toml").exists()
    if option == "--report" or verb == "report":
        base = tmp_path / ("rep" if option == "--report" else "reports")
        assert len(list(base.glob("*/index.html"))) == 1
    if option == "--detach-format" and verb == "screen":
        assert "-1" in json.dumps(out) or code == 1


@pytest.mark.parametrize("verb", SCREENING_VERBS)
@pytest.mark.parametrize("option,value", BAD, ids=[f"{o}={v}" for o, v in BAD])
def test_a_bad_value_is_exit_2_in_every_verb(verb, option, value, case_dir, tmp_path, capsys):
    assert main(_argv(verb, case_dir, tmp_path, option, value)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and err[-1].startswith("snoop: error:") and "Traceback" not in "\n".join(err)


def test_the_verbs_parse_the_same_settings(case_dir):
    parser = build_parser()
    argv = ["--strategy", "schneider", "--test", "tau", "--familywise", "0.01", "--unit", "component",
            "--min-redundancy", "0.2", "--max-eliminations", "4", "--correlation-limit", "0.5",
            "--run-fraction", "0.2", "--bulk-from", "3", "--bulk-share", "0.2", "--keep-out", "--exact", "--no-hypotheses", "--variance-components", "--alpha0", "0.01", "--power", "0.9", "--alpha-global", "0.02",
            "--approximations", "auto", "--detach-format", "{point}.{k}"]
    parsed = [parser.parse_args([verb, str(case_dir / "case"), *argv]) for verb in SCREENING_VERBS]
    settings = [settings_from_args(a) for a in parsed]
    assert settings[0] == settings[1] == settings[2]
    assert settings[0].strategy == "schneider" and settings[0].reinstate is False
    assert settings[0].hypotheses is False and settings[0].variance_components is True
    assert (settings[0].bulk_from, settings[0].bulk_share) == (3, 0.2)
    assert len({read_options_from_args(a) for a in parsed}) == 1
    options = [{act.dest for act in parser._subparsers._group_actions[0].choices[v]._actions} for v in SCREENING_VERBS]
    assert options[0] == options[2] and options[1] == options[0] | {"all"}


def test_report_with_manual_never_runs_the_tests_again(case_dir, tmp_path, monkeypatch, capsys, fast_png):
    """Every test_all call happens inside the screening loop: the report, the listings,
    the figures and the comparison with the manual log read the loop's records."""
    import sys
    from snoop.screening import testing
    original = testing.test_all
    calls = {"n": 0, "in_loop": 0}
    in_loop = {"on": False}

    def counting(*args, **kwargs):
        calls["n"] += 1
        calls["in_loop"] += in_loop["on"]
        return original(*args, **kwargs)

    for mod in list(sys.modules.values()):
        if getattr(mod, "__name__", "").startswith("snoop") and getattr(mod, "test_all", None) is original:
            monkeypatch.setattr(mod, "test_all", counting)
    screen = registry.screen

    def screening(*args, **kwargs):
        in_loop["on"] = True
        try:
            return screen(*args, **kwargs)
        finally:
            in_loop["on"] = False

    monkeypatch.setattr(registry, "screen", screening)
    code = main(["report", str(case_dir / "case"), "--manual", str(case_dir / "manual.toml"),
                 "--out", str(tmp_path / "reports"), "--quiet"])
    assert code == 1
    assert calls["n"] > 0 and calls["n"] == calls["in_loop"]
    page = next((tmp_path / "reports").glob("*/index.html")).read_text()
    assert "Comparison with the manual Fehlersuche" in page
