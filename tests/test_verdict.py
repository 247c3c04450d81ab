"""Issue 21: a global test that rejects while no single test is significant is explained
in the verdict (the a priori sigmas look too optimistic by sigma0 a posteriori / a
priori, or the error is one the single tests cannot see), in the text, the JSON and on
the command line; it still exits 0."""
import json
import math

import pytest

import snoop
from snoop import registry
from snoop.cli import main
from snoop.io.planar import write_planar_case
from snoop.output.json import screening_document
from snoop.screening.result import Explanation
from snoop.synthetic.planar import inject_blunders, make_planar_block

# simulated noise 0.1, a priori sigma0 0.075: the global test rejects (T / critical about
# 1.11), no single test is significant (largest ratio about 0.88)
SIGMA, SIGMA0_PRIOR, SEED = 0.1, 0.075, 3


def _factor_text(sr) -> tuple:
    """sqrt(vtPv / f) / sigma0 a priori, computed here from the clean solution."""
    fin = sr.final_result
    factor = math.sqrt(fin.vtpv / fin.redundancy) / fin.sigma0_prior
    return factor, f"{factor:.3g}"


@pytest.fixture(scope="module")
def optimistic():
    return make_planar_block(2, 4, seed=SEED, sigma=SIGMA, sigma0=SIGMA0_PRIOR).case


@pytest.fixture(scope="module")
def optimistic_sr(optimistic):
    sr = snoop.screen(optimistic, snoop.ScreenSettings())
    # the preconditions of the case: rejected, nothing significant, nothing found
    fin = sr.runs[-1]
    assert not sr.kept_out and len(sr.runs) == 1
    assert not fin.global_test["passed"]
    assert fin.significant == 0 and fin.largest.ratio < 1
    return sr


def test_rejected_global_test_without_a_significant_test_is_explained(optimistic_sr):
    sr = optimistic_sr
    assert sr.exit_code == 0
    factor, shown = _factor_text(sr)
    assert factor > 1
    text = sr.verdict()
    assert text.startswith("no gross error found;") and "global test REJECTED" in text
    assert f"the a priori sigmas look too optimistic by a factor of {shown} " in text
    assert "cannot see" in text and "--test tau" in text and "--variance-components" in text
    rec = sr.verdict_record()
    assert rec["explanation"] == Explanation.SIGMAS_OR_UNDETECTABLE == "sigmas-too-optimistic-or-undetectable"
    assert rec["gross_errors"] == 0 and rec["eliminated"] == [] and rec["global_test_passed"] is False
    assert rec["sigma_factor"] == pytest.approx(factor, rel=1e-9)
    assert rec["text"] == text and rec["hint"] in text


def test_the_options_already_used_are_not_suggested(optimistic):
    sr = snoop.screen(optimistic, snoop.ScreenSettings(test="tau"))
    assert not sr.kept_out and not sr.runs[-1].global_test["passed"]
    assert "--test tau" not in sr.verdict() and "try --variance-components" in sr.verdict()


def test_the_json_document_carries_the_verdict(optimistic_sr):
    sr = optimistic_sr
    doc = screening_document(sr, registry.presenter_for(sr.model_type))
    v = doc["verdict"]
    factor, shown = _factor_text(sr)
    assert v["explanation"] == "sigmas-too-optimistic-or-undetectable"
    assert v["sigma_factor"] == pytest.approx(factor, rel=1e-9)
    assert v["global_test_passed"] is False and v["gross_errors"] == 0
    assert f"factor of {shown} " in v["hint"] and v["text"] == sr.verdict()
    assert doc["exit_code"] == 0
    json.dumps(doc, allow_nan=False)


def test_the_command_line_exits_0_and_prints_the_hint(optimistic, optimistic_sr, tmp_path, capsys):
    write_planar_case(optimistic, tmp_path / "case")
    out = tmp_path / "r.json"
    for extra in ([], ["--quiet"]):
        capsys.readouterr()
        assert main(["screen", str(tmp_path / "case"), "--json", str(out), *extra]) == 0
        printed = capsys.readouterr().out
        # the verdict is one line, whole (not wrapped at the console's width)
        line = next(ln for ln in printed.splitlines() if ln.startswith("no gross error found"))
        assert line.rstrip() == optimistic_sr.verdict()
        assert "--test tau" in line and "--variance-components" in line
    doc = json.loads(out.read_text())
    _, shown = _factor_text(optimistic_sr)
    assert doc["verdict"]["explanation"] == "sigmas-too-optimistic-or-undetectable"
    assert f"{doc['verdict']['sigma_factor']:.3g}" == shown
    assert doc["verdict"]["text"] == optimistic_sr.verdict()


def test_adjust_prints_a_short_hint_when_the_global_test_rejects(optimistic, tmp_path, capsys):
    write_planar_case(optimistic, tmp_path / "case")
    assert main(["adjust", str(tmp_path / "case"), "--worst", "1"]) == 0
    printed = capsys.readouterr().out
    assert "REJECTED" in printed and "a priori sigmas too optimistic by a factor of" in printed


def test_a_passing_case_has_no_hint():
    sr = snoop.screen(make_planar_block(2, 4, seed=2, sigma=0.1).case, snoop.ScreenSettings())
    assert not sr.kept_out and sr.runs[-1].global_test["passed"]
    rec = sr.verdict_record()
    assert rec["explanation"] == "consistent" and rec["hint"] is None and rec["sigma_factor"] is None
    assert sr.verdict().startswith("no gross error found;") and sr.verdict().endswith(f"f = {sr.runs[-1].redundancy})")
    assert sr.exit_code == 0


def test_a_found_blunder_keeps_exit_1():
    block = inject_blunders(make_planar_block(2, 4, seed=2, sigma=0.1), 1, 3.0, seed=1)
    sr = snoop.screen(block.case, snoop.ScreenSettings())
    assert sr.kept_out and sr.exit_code == 1 and sr.runs[-1].global_test["passed"]
    rec = sr.verdict_record()
    assert rec["explanation"] == "gross-errors" and rec["hint"] is None and rec["sigma_factor"] is None
    assert sr.verdict().endswith(f"f = {sr.runs[-1].redundancy})")
    assert rec["gross_errors"] == len(sr.kept_out)
    assert rec["eliminated"] == [e.label for e in sr.kept_out]


def test_gross_errors_and_a_remaining_misfit():
    # simulated noise 0.1 against an a priori 0.065: the screening eliminates one unit and
    # the clean solution still fails the global test
    sr = snoop.screen(make_planar_block(2, 4, seed=0, sigma=0.1, sigma0=0.065).case, snoop.ScreenSettings())
    fin = sr.runs[-1]
    assert sr.kept_out and not fin.global_test["passed"] and fin.significant == 0
    assert sr.exit_code == 1
    _, shown = _factor_text(sr)
    rec = sr.verdict_record()
    assert rec["explanation"] == "gross-errors-remaining-misfit"
    assert f"the remaining misfit means the a priori sigmas look too optimistic by a factor of {shown} " in sr.verdict()
    assert "--test tau" in sr.verdict()
