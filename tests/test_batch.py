"""Batch screening (snoop.batch): discovery, the --out directory and resume, worker
processes and their failures, a real Dask cluster, Ctrl-C, the index in a browser.

One mixed tree of tiny cases is screened once per way (in this process, two worker
processes, a two-worker Dask LocalCluster); the tests read those runs. The worker
failures are made by the test hooks of snoop.batch.work (its TEST_HOOKS, set here, and
a file ``snoop-test-hook`` in the case directory), which act in worker processes only,
so the serial run screens those cases normally.
"""
from __future__ import annotations

import dataclasses
import json
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import browser as chromium
import pytest

from snoop import registry
from snoop.batch import discover, runners, work
from snoop.batch.pack import content_key, locate, materialise, pack
from snoop.batch.work import HOOK_FILE
from snoop.cli import main
from snoop.io.planar import write_planar_case
from snoop.synthetic.aerial import make_aerial_block
from snoop.synthetic.planar import inject_blunders, make_planar_block

# worker processes (and a Dask cluster) of their own: on one xdist worker, one test at a time
pytestmark = pytest.mark.xdist_group("worker-processes")
TIMEOUT = 4.0
HOOKS = {"hook-exit-once": "exit-once", "hook-exit": "exit", "hook-sleep": "sleep 120", "hook-raise": "raise"}
BAD_MODELS = "model,point,x,y\n1001,1,abc,2\n"
NO_DASK = "dask.distributed is not installed: pip install -e '.[test]' (or '.[dask]')"


def _write_tree(root: Path) -> Path:
    """planar/p0..p2 (blunders), an aerial DGAP project, a bundle case.toml naming its
    cfg, a case with bad input, an undetermined block, a hidden case, the hook cases."""
    for k in range(3):
        write_planar_case(inject_blunders(make_planar_block(2, 3, k), 1, 3.0, seed=k).case, root / "planar" / f"p{k}")
    make_aerial_block(2, 4, 1, directory=root / "aerial")
    make_aerial_block(2, 4, 2, directory=root / "bundle-toml")
    (root / "bundle-toml" / "case.toml").write_text('[case]\nname = "bundle-via-toml"\nmodel = "bundle"\n'
                                                    '[files]\ncfg = "block.cfg"\n')
    bad = write_planar_case(make_planar_block(2, 3, 4).case, root / "bad")
    (Path(bad) / "models.csv").write_text(BAD_MODELS)
    block = make_planar_block(2, 3, 5)
    write_planar_case(dataclasses.replace(block.case, control=block.case.control[:1]), root / "undetermined")
    write_planar_case(make_planar_block(2, 3, 6).case, root / ".hidden" / "x")
    for name, word in HOOKS.items():
        write_planar_case(inject_blunders(make_planar_block(2, 3, 7), 1, 3.0, seed=7).case, root / "hooks" / name)
        (root / "hooks" / name / HOOK_FILE).write_text(word + "\n")
    return root


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return _write_tree(tmp_path_factory.mktemp("batch") / "tree")


@pytest.fixture(scope="module")
def hooks_env(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    marks = tmp_path_factory.mktemp("marks")
    mp.setattr(work, "TEST_HOOKS", str(marks))
    yield marks
    mp.undo()


def _lines(out: Path) -> list:
    return [json.loads(t) for t in (out / "batch.jsonl").read_text().splitlines()]


def _by_slug(out: Path) -> dict:
    return {r["slug"]: r for r in _lines(out)}


def _screen(tree, out, *extra) -> int:
    return main(["screen", str(tree), "--out", str(out), "--quiet", *extra])


@pytest.fixture(scope="module")
def serial(tree, hooks_env, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "out"
    code = _screen(tree, out, "--jobs", "1")
    return out, code


@pytest.fixture(scope="module")
def pool(tree, hooks_env, tmp_path_factory):
    out = tmp_path_factory.mktemp("pool") / "out"
    t0 = time.perf_counter()
    code = _screen(tree, out, "--jobs", "2", "--case-timeout", str(TIMEOUT))
    return out, code, time.perf_counter() - t0


# slug -> exit code, the same however the batch runs
EXPECTED = {"planar-p0": 1, "planar-p1": 1, "planar-p2": 0, "aerial-block": 0, "bundle-toml": 0, "bad": 2,
            "undetermined": 3}


# -- discovery and packing -------------------------------------------------------------
def test_discovery_finds_every_case_once_in_sorted_order(tree, tmp_path, monkeypatch):
    refs = discover([tree], exclude=[tree / "hooks"])
    rel = [r.path.relative_to(tree).as_posix() for r in refs]
    assert rel == ["aerial/block.cfg", "bad/case.toml", "bundle-toml/case.toml", "planar/p0/case.toml",
                   "planar/p1/case.toml", "planar/p2/case.toml", "undetermined/case.toml"]
    assert [r.slug for r in refs] == ["aerial-block", "bad", "bundle-toml", "planar-p0", "planar-p1", "planar-p2",
                                      "undetermined"]
    # a path given twice (as directory and as its case.toml) is one case
    assert len(discover([tree / "bad", tree / "bad" / "case.toml"])) == 1
    # the suffixes of project files come from the registry: a new plug-in's files are found
    (tmp_path / "net").mkdir()
    (tmp_path / "net" / "survey.surv").write_text("")
    assert [r.path for r in discover([tmp_path])] == [tmp_path]     # no case below: itself, which fails as one
    fake = dataclasses.replace(registry.PLUGINS["bundle"], model_type="survey", project_suffixes=(".surv",))
    monkeypatch.setitem(registry.PLUGINS, "survey", fake)
    assert [r.path.name for r in discover([tmp_path])] == ["survey.surv"]


def test_packed_case_reads_back_with_the_same_name_and_its_key_follows_the_content(tree, tmp_path):
    cf = locate(tree / "planar" / "p0")
    inputs = pack(cf)
    assert inputs.top == "p0" and inputs.case_file == "case.toml"
    assert sorted(inputs.files) == ["case.toml", "control.csv", "models.csv"]
    copy = materialise(inputs, tmp_path)
    assert registry.read_case(copy).name == registry.read_case(cf.path).name
    # a bundle case.toml and its DGAP files travel together
    assert "block.cfg" in pack(locate(tree / "bundle-toml")).files
    settings = {"strategy": "iterative"}
    key = content_key(inputs, settings)
    assert key == content_key(pack(locate(tree / "planar" / "p0")), settings)
    assert key != content_key(inputs, {"strategy": "schneider"})
    edited = dataclasses.replace(inputs, files={**inputs.files, "models.csv": inputs.files["models.csv"] + b"\n"})
    assert key != content_key(edited, settings)
    # ... and snoop's version (the source tree's, the one pyproject.toml declares)
    import tomllib
    import snoop.batch.pack as pack_module
    declared = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]["version"]
    assert pack_module.SNOOP_VERSION == declared
    monkey = pack_module.SNOOP_VERSION
    try:
        pack_module.SNOOP_VERSION = monkey + ".next"
        assert content_key(inputs, settings) != key
    finally:
        pack_module.SNOOP_VERSION = monkey


# -- serial run, --out -------------------------------------------------------------------
def test_serial_batch_writes_results_lines_index_and_summary(tree, serial):
    out, code = serial
    assert code == 3                                   # the worst: the undetermined block
    lines = _by_slug(out)
    for slug, code_ in EXPECTED.items():
        assert lines[slug]["exit_code"] == code_, (slug, lines[slug])
        assert lines[slug]["status"] == "done"
        assert (out / slug / "result.json").exists() == (code_ < 2)
    assert lines["bad"]["reason"] == f"{tree / 'bad' / 'models.csv'}:2: field 'x': 'abc' is not a number"
    assert "not determined (datum defect" in lines["undetermined"]["reason"]
    assert lines["undetermined"]["reason"].startswith(str(tree / "undetermined"))
    assert lines["planar-p0"]["eliminated"] and lines["planar-p0"]["observations"] > 0
    assert lines["planar-p0"]["seconds"] > 0 and lines["planar-p0"]["key"].startswith("sha256:")
    for name in HOOKS:                                  # no hooks in the command line's own process
        assert lines[f"hooks-{name}"]["exit_code"] == 1
    page = (out / "index.html").read_text()
    assert page.count("<tr class=") == len(lines) and "planar-p0/result.json" in page
    summary = (out / "summary.md").read_text()
    assert "1 bad input (2)" in summary and "1 adjustment failed (3)" in summary


def test_batch_result_is_byte_identical_to_a_single_screen(tree, serial, tmp_path):
    """No temporary path or batch detail leaks into result.json."""
    out, _ = serial
    for case, slug in ((tree / "planar" / "p1", "planar-p1"), (tree / "aerial" / "block.cfg", "aerial-block")):
        single = tmp_path / f"{slug}.json"
        main(["screen", str(case), "--quiet", "--json", str(single)])
        assert (out / slug / "result.json").read_bytes() == single.read_bytes()


# -- worker processes ----------------------------------------------------------------------
def test_worker_processes_give_the_serial_results_to_the_byte(serial, pool):
    (s_out, _), (p_out, _, _) = serial, pool
    same = [slug for slug in EXPECTED if (s_out / slug / "result.json").exists()]
    assert len(same) == 5
    for slug in same + ["hooks-hook-exit-once"]:
        assert (p_out / slug / "result.json").read_bytes() == (s_out / slug / "result.json").read_bytes(), slug


def test_every_failure_stays_with_its_case(tree, pool, hooks_env):
    out, code, seconds = pool
    lines = _by_slug(out)
    assert code == 4
    for slug, code_ in EXPECTED.items():
        assert lines[slug]["exit_code"] == code_
    died = lines["hooks-hook-exit"]
    assert (died["status"], died["exit_code"], died["attempts"]) == ("worker-died", 4, 2)
    assert died["reason"].startswith(str(tree / "hooks" / "hook-exit")) and "died on both attempts" in died["reason"]
    retried = lines["hooks-hook-exit-once"]
    assert (retried["status"], retried["exit_code"], retried["attempts"]) == ("done", 1, 2)
    slow = lines["hooks-hook-sleep"]
    assert (slow["status"], slow["exit_code"]) == ("timeout", 4) and "--case-timeout" in slow["reason"]
    assert TIMEOUT <= slow["seconds"] < TIMEOUT + 3
    boom = lines["hooks-hook-raise"]
    assert boom["exit_code"] == 4 and "internal error: RuntimeError: test hook" in boom["reason"]
    assert "\n" not in "".join(r["reason"] or "" for r in lines.values())
    assert seconds < 60                               # the sleeping case did not hold the batch up


# -- resume ---------------------------------------------------------------------------------
def _count_screenings(monkeypatch) -> dict:
    calls = {"n": 0}
    original = registry.screen

    def counting(*args, **kwargs):
        calls["n"] += 1
        return original(*args, **kwargs)
    monkeypatch.setattr(registry, "screen", counting)
    return calls


def test_resume_screens_only_new_or_changed_cases(tree, tmp_path, monkeypatch):
    src = tmp_path / "cases"
    for name in ("p0", "p1", "p2"):
        shutil.copytree(tree / "planar" / name, src / name)
    out = tmp_path / "out"
    calls = _count_screenings(monkeypatch)
    assert _screen(src, out, "--jobs", "1") == 1 and calls["n"] == 3
    first = (out / "p1" / "result.json").read_bytes()
    assert _screen(src, out, "--jobs", "1") == 1 and calls["n"] == 3       # nothing screened again
    assert len(_lines(out)) == 3
    models = src / "p1" / "models.csv"
    models.write_text(models.read_text() + "\n")                        # an edit: a blank line
    assert _screen(src, out, "--jobs", "1") == 1 and calls["n"] == 4       # only the edited case
    assert [r["slug"] for r in _lines(out)] == ["p0", "p1", "p2", "p1"]
    assert (out / "p1" / "result.json").read_bytes() == first
    assert _screen(src, out, "--jobs", "1", "--strategy", "schneider") == 1 and calls["n"] == 7   # new settings
    assert _screen(src, out, "--jobs", "1", "--strategy", "schneider", "--force") == 1 and calls["n"] == 10
    assert "3 case(s): 1 nothing found (0), 2 gross errors found (1)" in (out / "summary.md").read_text()


def test_report_into_out_and_files_of_a_previous_run_are_replaced(tree, tmp_path, monkeypatch):
    from snoop.output import figures
    monkeypatch.setattr(figures, "png_bytes", lambda fig, dpi=100: b"\x89PNG\r\n\x1a\n" + b"0" * 64)
    src = tmp_path / "cases"
    shutil.copytree(tree / "planar" / "p0", src / "p0")
    out = tmp_path / "out"
    assert _screen(src, out, "--jobs", "1", "--report") == 1
    assert (out / "p0" / "index.html").exists() and (out / "p0" / "report.md").exists()
    assert "p0/index.html" in (out / "index.html").read_text()
    assert _screen(src, out, "--jobs", "1") == 1                            # no report asked: screened again
    assert not (out / "p0" / "index.html").exists() and (out / "p0" / "result.json").exists()


# -- options --------------------------------------------------------------------------------
def test_batch_options_are_checked(tree, tmp_path, capsys, monkeypatch):
    case = str(tree / "planar" / "p0")
    assert main(["screen", case, "--out", str(tmp_path / "o"), "--report", str(tmp_path / "r")]) == 2
    assert main(["screen", case, "--report"]) == 2
    assert main(["screen", case, "--jobs", "0"]) == 2
    assert main(["screen", case, "--case-timeout", "-1"]) == 2
    # --out must not hold an input case: nothing is written there
    assert main(["screen", str(tree / "planar"), "--out", str(tree)]) == 2
    assert not (tree / "batch.jsonl").exists()
    err = capsys.readouterr().err
    assert "holds the input case" in err and "Traceback" not in err
    monkeypatch.setitem(sys.modules, "distributed", None)          # dask not installed
    assert main(["screen", case, "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "pip install 'snoop-qa[dask]'" in capsys.readouterr().err


def test_scheduler_addresses_are_checked(tree, capsys, monkeypatch):
    pytest.importorskip("distributed", reason=NO_DASK)
    case = str(tree / "planar" / "p0")
    monkeypatch.setattr(runners, "CONNECT_TIMEOUT", 1)
    assert main(["screen", case, "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert main(["screen", case, "--scheduler", "nonsense"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "cannot connect" in err and "not an address" in err


def test_several_cases_json_and_clean_out(tree, tmp_path):
    js, clean = tmp_path / "batch.json", tmp_path / "clean"
    code = main(["screen", str(tree / "planar" / "p0"), str(tree / "bad"), "--jobs", "1", "--quiet",
                 "--json", str(js), "--clean-out", str(clean)])
    assert code == 2
    doc = json.loads(js.read_text())
    assert doc["schema"] == "snoop.batch/1" and len(doc["results"]) == 1
    assert doc["errors"][0]["exit_code"] == 2 and "abc" in doc["errors"][0]["error"]
    assert registry.read_case(clean / "p0").name.endswith("-cleaned")


# -- progress ---------------------------------------------------------------------------------
def test_loop_progress_callback_reports_every_run_and_elimination(cases_dir):
    from snoop.output.json import screening_document
    from snoop.screening.progress import Eliminated, Phase, RunTested
    case = registry.read_case(cases_dir / "schneider" / "completed")
    events = []
    sr = registry.screen(case, progress=events.append)
    runs = [e for e in events if isinstance(e, RunTested)]
    assert [r.run for r in runs] == [rec.run for rec in sr.runs]
    assert [r.sigma0 for r in runs] == [rec.sigma0 for rec in sr.runs]
    assert [e.label for e in events if isinstance(e, Eliminated)] == [e.label for e in sr.eliminations]
    assert {e.name for e in events if isinstance(e, Phase)} == {"build", "adjust", "test", "retest"}
    presenter = registry.presenter_for(sr.model_type)
    assert screening_document(sr, presenter) == screening_document(registry.screen(case), presenter)


def test_live_line_and_bar_on_a_terminal_nothing_otherwise(cases_dir, tree, capsys):
    import io

    from rich.console import Console

    from snoop.output.progress import BatchProgress, RunLine
    buf = io.StringIO()
    console = Console(file=buf, force_terminal=True, width=200)
    shown = []   # the transient status (what a refresh would show: its timing is the spinner's)
    with RunLine(console, "completed") as line:
        update = line.status.update
        line.status.update = lambda text: (shown.append(text), update(text))
        registry.screen(registry.read_case(cases_dir / "schneider" / "completed"), progress=line)
    text = buf.getvalue()
    assert re.search(r"run 1: n 230, f 66, sigma0 2\.82, largest model 35 point 221 xy \(53\.27\).*"
                     r"eliminated model 35 point 221 xy \(detach\)", text)
    assert re.findall(r"run (\d+): n \d+", text) == ["1", "2", "3", "4"] and "run 4: n 224" in text
    assert "completed: run 1: adjusting (normal equations, factorisation, selected inverse)" in shown
    assert shown[-1] == "completed: re-testing the eliminations against the clean solution"
    buf = io.StringIO()
    with BatchProgress(Console(file=buf, force_terminal=True, width=120), 2) as bar:
        bar.done()
        bar.done(failed=True)
    assert "2/2" in buf.getvalue() and "1 failed" in buf.getvalue()
    # not a terminal: no live line, no bar
    main(["screen", str(tree / "planar" / "p0"), str(tree / "planar" / "p1"), "--jobs", "1"])
    out = capsys.readouterr().out
    assert "ETA" not in out and "adjusting" not in out and "elimination history" in out


# -- Dask -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dask_run(tree, hooks_env, tmp_path_factory):
    distributed = pytest.importorskip("distributed", reason=NO_DASK)
    dask = pytest.importorskip("dask", reason=NO_DASK)
    out = tmp_path_factory.mktemp("dask") / "out"
    # retry a case once; a worker holds only the case it runs, so a dying or restarted
    # worker cannot take a waiting case with it
    with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                          "distributed.scheduler.worker-saturation": 1.0}):
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None) as cluster:
            code = _screen(tree, out, "--scheduler", cluster.scheduler_address, "--case-timeout", str(TIMEOUT))
    return out, code


def test_dask_cluster_gives_the_serial_results_and_keeps_failures_apart(serial, dask_run, hooks_env):
    (s_out, _), (d_out, code) = serial, dask_run
    lines = _by_slug(d_out)
    assert code == 4
    for slug, code_ in EXPECTED.items():
        assert lines[slug]["exit_code"] == code_, slug
        if code_ < 2:
            assert (d_out / slug / "result.json").read_bytes() == (s_out / slug / "result.json").read_bytes(), slug
            assert lines[slug]["worker"].startswith("tcp://")
    # the worker died on the first attempt (its marker is there) and the case still finished
    retried = lines["hooks-hook-exit-once"]
    assert retried["status"] == "done" and retried["exit_code"] == 1
    assert any(hooks_env.iterdir())
    assert (d_out / "hooks-hook-exit-once" / "result.json").read_bytes() == \
        (s_out / "hooks-hook-exit-once" / "result.json").read_bytes()
    assert lines["hooks-hook-exit"]["status"] == "worker-died"
    assert lines["hooks-hook-sleep"]["status"] == "timeout"
    assert lines["hooks-hook-raise"]["exit_code"] == 4


# -- Ctrl-C -----------------------------------------------------------------------------------
def test_ctrl_c_keeps_finished_results_and_writes_the_index(tree, tmp_path):
    psutil = pytest.importorskip("psutil")
    src = tmp_path / "cases"
    for k in range(6):
        shutil.copytree(tree / "planar" / "p0", src / f"c{k}")
        (src / f"c{k}" / HOOK_FILE).write_text("sleep 1.5\n")
    out = tmp_path / "out"
    # the command line in a process of its own, with the test hooks set (argv[1]: their directory)
    with_hooks = ("import sys\nfrom snoop.batch import work\nfrom snoop.cli import main\n"
                  "work.TEST_HOOKS = sys.argv[1]\nraise SystemExit(main(sys.argv[2:]))")
    proc = subprocess.Popen([sys.executable, "-c", with_hooks, str(tmp_path), "screen", str(src), "--out", str(out),
                             "--jobs", "2", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not ((out / "batch.jsonl").exists()
                                                   and (out / "batch.jsonl").read_text().count("\n") >= 2):
            time.sleep(0.1)
        workers = psutil.Process(proc.pid).children(recursive=True)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    finished = _lines(out)
    assert 2 <= len(finished) < 6
    for rec in finished:
        assert (out / rec["slug"] / "result.json").exists()
    page = (out / "index.html").read_text()
    assert "Interrupted" in page and page.count('<tr class="not-screened"') == 6 - len(finished)
    assert "not screened" in (out / "summary.md").read_text()
    gone, alive = psutil.wait_procs(workers, timeout=10)
    assert not alive


# -- the index in a browser -------------------------------------------------------------------
def _rendered(browser, page: Path, fragment: str, profile: Path) -> str:
    return chromium.dump_dom(browser, chromium.flags(profile), page.resolve().as_uri() + fragment)


def test_index_table_sorts_when_a_header_is_clicked(serial, tmp_path):
    browser = chromium.browser()
    out, _ = serial
    lines = _by_slug(out)

    def order(fragment):
        dom = _rendered(browser, out / "index.html", fragment, tmp_path / "profile")
        return re.findall(r'<tr class="[^"]*" data-slug="([^"]*)"', dom), dom

    unsorted, _ = order("")
    assert unsorted == list(lines)                    # as written: the batch's order
    by_time, dom = order("#click=time")
    assert 'data-sorted="time"' in dom
    times = [lines[s]["seconds"] for s in by_time]
    assert times == sorted(times) and by_time != unsorted
    by_time_desc, dom = order("#click=time,time")
    assert 'data-sorted="time:desc"' in dom
    assert [lines[s]["seconds"] for s in by_time_desc] == sorted(times, reverse=True)
    by_exit, _ = order("#click=exit")
    assert [lines[s]["exit_code"] for s in by_exit] == sorted(r["exit_code"] for r in lines.values())
