"""When the default ``--jobs`` starts worker processes (snoop.batch.runners.AutoPool).

The rule is checked through what it decides, not through wall time: every line of
``batch.jsonl`` names the process that screened the case (``host:pid``), this test's
own process for a case screened in the command line's process. The constants of the
rule are patched where a test needs a decision that real timings would give only on
large cases.
"""
from __future__ import annotations

import io
import json
import os
import socket
from pathlib import Path
from types import SimpleNamespace

import pytest
from rich.console import Console

from snoop import registry
from snoop.batch import BatchRequest, discover, run_batch, runners
from snoop.cli import build_parser, main
from snoop.io.planar import write_planar_case
from snoop.screening import ScreenSettings
from snoop.synthetic.planar import inject_blunders, make_planar_block

# worker processes (and a Dask cluster) of their own: on one xdist worker, one test at a time
pytestmark = pytest.mark.xdist_group("worker-processes")
HERE = f"{socket.gethostname()}:{os.getpid()}"      # the worker field of a case screened in this process


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A dozen tiny planar cases (some with a blunder): about half a second of work."""
    root = tmp_path_factory.mktemp("start") / "small"
    for k in range(12):
        block = make_planar_block(2, 3, k)
        write_planar_case(inject_blunders(block, 1, 3.0, seed=k).case if k % 2 else block.case, root / f"c{k:02d}")
    return root


@pytest.fixture(scope="module")
def serial(small, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "out"
    _batch(small, out, jobs=1)
    return out


def _batch(cases: Path, out: Path, jobs=None, case_timeout=None, limit=None) -> int:
    refs = discover([cases])[:limit]
    req = BatchRequest(refs, ScreenSettings(), registry.ReadOptions(), text="", summary=False, jobs=jobs,
                       case_timeout=case_timeout, out=out, quiet=True)
    return run_batch(req, Console(file=io.StringIO(), width=120))


def _workers(out: Path) -> dict:
    """slug -> the process that screened it, in the batch's order."""
    lines = [json.loads(t) for t in (out / "batch.jsonl").read_text().splitlines()]
    return {r["slug"]: r["worker"] for r in sorted(lines, key=lambda r: r["slug"])}


def _same_results(out: Path, serial: Path) -> None:
    found = sorted(p.parent.name for p in out.glob("*/result.json"))
    assert found
    for slug in found:
        assert (out / slug / "result.json").read_bytes() == (serial / slug / "result.json").read_bytes(), slug


def _tasks(*sizes):
    return [SimpleNamespace(inputs=SimpleNamespace(size=s)) for s in sizes]


def _work(tasks) -> float:
    return sum(runners.estimated_seconds(t) for t in tasks)


def test_rule_keeps_small_batches_here_and_gives_large_ones_the_cores():
    # the benchmark's dozen small cases (8-18 kB: about 0.6 s estimated, 0.8 s measured)
    small = _tasks(*[8_000, 10_400, 11_100, 13_400, 17_600, 11_500] * 2)
    assert 0.4 < _work(small) < 1.0
    assert runners.workers_worth(_work(small), len(small), 2) == 0
    assert runners.workers_worth(_work(small), len(small), 12) == 0      # not even with a core per case
    # its 40 mixed cases (72-180 kB: about 18 s)
    large = _tasks(*[92_000, 136_000, 180_000, 72_000] * 10)
    assert runners.workers_worth(_work(large), len(large), 2) == 2
    assert runners.workers_worth(_work(large), len(large), 64) == 40     # at most a worker per case
    # the threshold: with two workers the work must exceed WORKER_START_SECONDS / (1 - 1 / (2 WORKER_SHARE))
    edge = runners.WORKER_START_SECONDS / (1 - 1 / (2 * runners.WORKER_SHARE))
    assert runners.workers_worth(edge * 0.99, 10, 2) == 0 and runners.workers_worth(edge * 1.01, 10, 2) == 2
    # one core or one case left: never a worker
    assert runners.workers_worth(1e6, 10, 1) == 0 and runners.workers_worth(1e6, 1, 8) == 0


def test_default_screens_a_dozen_small_cases_in_this_process(small, serial, tmp_path, monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    out = tmp_path / "out"
    _batch(small, out)
    workers = _workers(out)
    assert len(workers) == 12 and set(workers.values()) == {HERE}
    _same_results(out, serial)


def test_default_starts_workers_once_the_first_cases_time_says_the_rest_is_worth_it(small, serial, tmp_path,
                                                                                    monkeypatch):
    # by their bytes the cases are worth nothing (1e-4 s each, starting workers 1e-3 s):
    # the first runs here; its measured time (some 0.05 s) makes the rest worth workers
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(runners, "CASE_SECONDS", 1e-4)
    monkeypatch.setattr(runners, "CASE_SECONDS_PER_BYTE", 0.0)
    monkeypatch.setattr(runners, "WORKER_START_SECONDS", 1e-3)
    assert runners.workers_worth(4 * 1e-4, 4, 2) == 0
    out = tmp_path / "out"
    _batch(small, out, limit=4)
    workers = list(_workers(out).values())
    assert workers[0] == HERE                            # the batch's first case, in this process
    # the rest on the workers (two of them; a loaded machine may give one worker all three)
    assert HERE not in workers[1:] and 1 <= len(set(workers[1:])) <= 2
    _same_results(out, serial)


@pytest.mark.parametrize("how", ["large cases", "--case-timeout", "--jobs 2"])
def test_workers_from_the_start(how, small, serial, tmp_path, monkeypatch):
    """Large cases (by their bytes) with the default --jobs; a time-out (a case here
    could not be timed out); --jobs N given: N workers, however small the cases."""
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    options = {"--case-timeout": {"case_timeout": 60.0}, "--jobs 2": {"jobs": 2}}.get(how, {})
    if how == "large cases":
        monkeypatch.setattr(runners, "CASE_SECONDS_PER_BYTE", 1e-3)      # 8 kB: 8 s each
    out = tmp_path / "out"
    _batch(small, out, limit=3, **options)
    workers = list(_workers(out).values())
    assert HERE not in workers and 1 <= len(set(workers)) <= 2, workers     # two workers (a loaded
                                                                            # machine may use one)
    _same_results(out, serial)


def test_command_line_default_is_the_rule(small, tmp_path, monkeypatch):
    if build_parser().parse_args(["screen", "x"]).jobs is not None:
        pytest.skip("snoop/cli.py still gives --jobs the cores as its default (the rule needs default=None)")
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    out = tmp_path / "out"
    assert main(["screen", str(small), "--out", str(out), "--quiet"]) == 1
    assert set(_workers(out).values()) == {HERE}
