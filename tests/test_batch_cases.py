"""Every bundled case and every shared real case gives the same result alone and in a
batch (without --out, with --out, with --jobs 2), and a failed case is screened again.

The real DBAT cases live in ../shared/cases/real (their case.toml files in cases/real
point there with relative paths; the DBAT script names further tables): the batch packs
every file a case reads, in its relative layout, so that the paths land in the temporary
directory where the case is screened. dbat-roma is left out (too slow for a test).
"""
from __future__ import annotations

import json
import posixpath
import shutil
from pathlib import Path

import pytest

from snoop.batch.pack import locate, pack
from snoop.batch.store import BatchLine, OutDir
from snoop.batch.work import DONE, TIMEOUT, WORKER_DIED, CaseOutcome
from snoop.cli import main

# worker processes (and a Dask cluster) of their own: on one xdist worker, one test at a time
pytestmark = pytest.mark.xdist_group("worker-processes")
ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "cases" / "real"
BUNDLED = [ROOT / "cases" / "schneider", ROOT / "cases" / "schneider" / "completed",
           ROOT / "cases" / "dgap-schw-ack-dpe" / "test.cfg", ROOT / "cases" / "sfm-ring" / "sparse" / "0"]
REAL = ["dbat-sxb", "dbat-camcal"]
BAD_MODELS = "model,point,x,y\n1001,1,abc,2\n"


def _cases() -> list:
    real = [ROOT / "cases" / "real" / name for name in REAL if (SHARED / name).is_dir()]
    return BUNDLED + real


def _listed(case: Path) -> str:
    """The path a batch lists for a case: a model directory that is a case by its format's
    signature (COLMAP) by its first signature file, every other case as given."""
    cf = locate(case)
    return str(cf.path) if case.is_dir() and cf.path.name != "case.toml" else str(case)


def _lines(out: Path) -> list:
    return [json.loads(t) for t in (out / "batch.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def alone(tmp_path_factory) -> dict:
    """str(case) -> (exit code, result.json bytes) of ``snoop screen CASE --json``."""
    d = tmp_path_factory.mktemp("alone")
    got = {}
    for k, case in enumerate(_cases()):
        target = d / f"{k}.json"
        code = main(["screen", str(case), "--quiet", "--json", str(target)])
        got[str(case)] = (code, target.read_bytes())
    return got


def test_real_cases_are_present_or_skipped():
    if not SHARED.is_dir():
        pytest.skip(f"{SHARED} is absent: the real DBAT cases are not screened (only the bundled ones)")
    missing = [name for name in REAL if not (SHARED / name).is_dir()]
    assert not missing, f"real cases missing below {SHARED}: {missing}"


def test_a_dbat_case_packs_the_tables_its_script_names():
    if not (SHARED / "dbat-sxb").is_dir():
        pytest.skip(f"{SHARED / 'dbat-sxb'} is absent")
    inputs = pack(locate(ROOT / "cases" / "real" / "dbat-sxb"))
    names = {Path(rel).name for rel in inputs.files}
    assert {"case.toml", "sxb.xml", "images.txt", "markpts.txt", "smartpts.txt", "sxb-control.txt"} <= names
    # the relative layout is kept: the case.toml's relative path lands on the packed script
    toml = Path(inputs.case_file)
    project = (toml.parent / "../../../../shared/cases/real/dbat-sxb/raw/sxb.xml").as_posix()
    assert posixpath.normpath(project) in inputs.files


def test_every_case_gives_the_same_result_alone_and_in_a_batch(alone, tmp_path):
    cases = _cases()
    worst = max(code for code, _ in alone.values())
    assert all(code < 2 for code, _ in alone.values()), alone
    # without --out: the batch document holds each case's document
    together = tmp_path / "together.json"
    assert main(["screen", *map(str, cases), "--quiet", "--json", str(together)]) == worst
    doc = json.loads(together.read_text())
    assert doc["errors"] == []
    assert doc["results"] == [json.loads(alone[str(c)][1]) for c in cases]
    # --out (the default runner) and --jobs 2 (worker processes): result.json to the byte
    for extra in ([], ["--jobs", "2"]):
        out = tmp_path / ("out-" + "-".join(extra or ["default"]))
        assert main(["screen", *map(str, cases), "--quiet", "--out", str(out), *extra]) == worst, extra
        lines = {r["path"]: r for r in _lines(out)}
        assert set(lines) == {_listed(c) for c in cases}
        for case in cases:
            code, data = alone[str(case)]
            line = lines[_listed(case)]
            assert (line["status"], line["exit_code"], line.get("reason")) == (DONE, code, None), (extra, line)
            assert (out / line["slug"] / "result.json").read_bytes() == data, (extra, case)


def test_a_dgap_project_named_from_another_directory_travels_with_its_files(tmp_path):
    shutil.copytree(ROOT / "cases" / "dgap-schw-ack-dpe", tmp_path / "data")
    case = tmp_path / "case"
    case.mkdir()
    (case / "case.toml").write_text('[case]\nname = "elsewhere"\nmodel = "bundle"\n[files]\ncfg = "../data/test.cfg"\n')
    single = tmp_path / "single.json"
    code = main(["screen", str(case), "--quiet", "--json", str(single)])
    assert code < 2
    out = tmp_path / "out"
    assert main(["screen", str(case), "--quiet", "--out", str(out)]) == code
    (line,) = _lines(out)
    assert line["exit_code"] == code and (out / line["slug"] / "result.json").read_bytes() == single.read_bytes()


def test_a_failed_case_is_screened_again_on_the_next_run(tmp_path, capsys):
    src = tmp_path / "schneider"
    shutil.copytree(ROOT / "cases" / "schneider", src, ignore=shutil.ignore_patterns("completed"))
    models = src / "models.csv"
    good = models.read_bytes()
    models.write_text(BAD_MODELS)
    out = tmp_path / "out"
    assert main(["screen", str(src), "--quiet", "--out", str(out)]) == 2
    assert main(["screen", str(src), "--quiet", "--out", str(out)]) == 2       # the same input: screened again
    first, again = _lines(out)
    assert (first["exit_code"], again["exit_code"]) == (2, 2) and first["key"] == again["key"]
    assert "field 'x': 'abc' is not a number" in again["reason"]
    assert "not screened again" not in " ".join(capsys.readouterr().out.split())
    models.write_bytes(good)                                                   # fixed: screened, then taken
    code = main(["screen", str(src), "--quiet", "--out", str(out)])
    assert code == 1 and _lines(out)[-1]["exit_code"] == 1 and (out / "schneider" / "result.json").is_file()
    capsys.readouterr()
    assert main(["screen", str(src), "--out", str(out)]) == 1
    assert len(_lines(out)) == 3 and "not screened again" in " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("status,code,taken", [(DONE, 0, True), (DONE, 1, True), (DONE, 2, False), (DONE, 3, False),
                                               (DONE, 4, False), (TIMEOUT, 4, False), (WORKER_DIED, 4, False)])
def test_only_a_screened_case_is_taken_as_done(tmp_path, status, code, taken):
    store = OutDir(tmp_path)
    store.append(BatchLine.of("case", "case", "sha256:k", "planar-block", CaseOutcome(0, status, code)))
    assert (OutDir(tmp_path).finished("case", "sha256:k") is not None) == taken
