"""A user's first hour, what a batch prints and records (issue 23, items 11 and 14): a
batch of several cases on a terminal printed every case's full history beside its
progress bar; it prints one line per case (``-v``, one case alone, or output into a
file: the history). batch.jsonl records a bundle case's sigma0 unit, so that the
summary, index.html and summary.md show sigma0 in the case's unit (px, um) beside
sigma0/prior. A misspelt ``[case]`` gets a "did you mean"; the shipped sample's
case.toml no longer points to a ../README.md that the package does not have."""
from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
from rich.console import Console

from snoop import registry
from snoop.batch import BatchRequest, discover, run_batch
from snoop.cli import main
from snoop.io.case import DEFAULT_CASE
from snoop.output.batch import case_line
from snoop.screening import ScreenSettings
from snoop.synthetic.aerial import make_aerial_block

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def two(tmp_path_factory):
    root = tmp_path_factory.mktemp("two")
    make_aerial_block(2, 4, seed=1, directory=root / "aerial")
    import shutil
    shutil.copytree(DEFAULT_CASE, root / "planar")
    return root


def _batch(root, text, out=None):
    buf = io.StringIO()
    console = Console(file=buf, force_terminal=True, width=200, color_system=None)
    code = run_batch(BatchRequest(discover([str(root)]), ScreenSettings(), registry.ReadOptions(), text=text,
                                  jobs=1, out=out), console)
    return code, buf.getvalue()


def test_several_cases_on_a_terminal_print_one_line_each(two, tmp_path):
    code, out = _batch(two, "", out=tmp_path / "out")
    assert code == 1
    assert "elimination history" not in out
    records = [json.loads(line) for line in (tmp_path / "out" / "batch.jsonl").read_text().splitlines()]
    assert len(records) == 2
    for rec in records:
        assert case_line(rec) in out.replace("\n", "")
    planar = next(r for r in records if r["model"] == "planar-block")
    assert case_line(planar).startswith("schneider-completed: 3 eliminated (model 35 point 221 xy, control 3142 xy, "
                                        "control 206 xy); sigma0 0.1056 = 1.056 x a priori; global test passed")


def test_verbose_and_a_log_print_every_history(two):
    code, out = _batch(two, "history")
    assert out.count("elimination history") == 2


def test_a_batch_line_records_the_unit_of_sigma0(two, tmp_path):
    _batch(two, "", out=tmp_path / "out")
    records = {r["model"]: r for r in map(json.loads, (tmp_path / "out" / "batch.jsonl").read_text().splitlines())}
    bundle = records["bundle"]
    assert bundle["sigma0_unit"] == "um" and bundle["sigma0_factor"] == pytest.approx(1e6)
    assert records["planar-block"]["sigma0_unit"] == "" and records["planar-block"]["sigma0_factor"] == 1.0
    sr = registry.screen(registry.read_case(next(two.rglob("*.cfg"))))
    shown = f"{1e6 * sr.runs[-1].sigma0:.4g} um"
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert f"| {shown} | {sr.runs[-1].sigma0 / sr.final_result.sigma0_prior:.4g} |" in summary
    assert f">{shown}<" in (tmp_path / "out" / "index.html").read_text()


def test_a_misspelt_case_table_is_named_with_a_did_you_mean(tmp_path, capsys):
    case = tmp_path / "kase"
    import shutil
    shutil.copytree(DEFAULT_CASE, case)
    text = (case / "case.toml").read_text().replace("[case]", "[kase]")
    (case / "case.toml").write_text(text)
    assert main(["screen", str(case), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"snoop: error: {case / 'case.toml'}:1: [kase]: unknown table (known: camera, case, datum, files, "
                   f"network, stochastic); did you mean [case]?")


def test_the_shipped_sample_names_no_file_the_package_lacks():
    import tomllib
    for toml in (DEFAULT_CASE / "case.toml", ROOT / "cases" / "schneider" / "completed" / "case.toml"):
        description = tomllib.loads(toml.read_text())["case"]["description"]
        assert "../README.md" not in description and "cases/schneider/README.md in snoop's source tree" in description
