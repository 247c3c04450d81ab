"""Benchmark: screening 40 mixed cases one after the other, with two worker processes,
and on a local Dask cluster; the per-case overhead of the worker paths.

    python benchmarks/batch.py [--cases 40] [--rounds 2] [--keep DIR]

The cases: planar blocks of 300 to 800 models with 3 to 6 blunders (PAT-M 4) and
aerial DGAP blocks of 72 to 180 images, written into a temporary directory. Each way
is one ``snoop screen DIR --out OUT --quiet`` command (its wall time includes the
start of the command and of its workers); the results must be byte-identical. The
overhead per case is the wall time of many tiny cases on one worker minus the time
the worker spent in them, divided by their number.

Two processes get at most what the machine gives them: before every round the
benchmark measures how much faster two CPU-bound processes get through the same work
than one (on a shared or loaded machine far less than 2x) and prints the load average.
The three ways take turns, ``--rounds`` times; the best time of each way counts.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from snoop.batch import discover  # noqa: E402
from snoop.batch.pack import content_key, locate, pack  # noqa: E402
from snoop.batch.runners import DaskCluster, LocalPool  # noqa: E402
from snoop.batch.work import CaseTask  # noqa: E402
from snoop.io.planar import write_planar_case  # noqa: E402
from snoop.registry import ReadOptions  # noqa: E402
from snoop.screening import ScreenSettings  # noqa: E402
from snoop.synthetic.aerial import make_aerial_block  # noqa: E402
from snoop.synthetic.planar import inject_blunders, make_planar_block  # noqa: E402

PLANAR = [(10, 30, 3), (15, 30, 4), (20, 30, 5), (20, 40, 6)]     # strips, models per strip, blunders
AERIAL = [(6, 12), (8, 15), (10, 18)]                            # strips, images per strip


SPIN = "x = 0\nfor i in range(20_000_000):\n    x += i\n"


def capacity() -> float:
    """Throughput of two CPU-bound processes relative to one."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", SPIN], check=True)
    one = time.perf_counter() - t0
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(2)]
    for p in procs:
        p.wait()
    return 2 * one / (time.perf_counter() - t0)


def make_cases(root: Path, count: int) -> None:
    for k in range(count):
        if k % 4 == 3:
            s, m = AERIAL[k % len(AERIAL)]
            make_aerial_block(s, m, seed=k, directory=root / f"aerial-{k:02d}")
        else:
            s, m, b = PLANAR[k % len(PLANAR)]
            write_planar_case(inject_blunders(make_planar_block(s, m, seed=k), b, 3.0, seed=k).case,
                              root / f"planar-{k:02d}")


def screen(cases: Path, out: Path, *options) -> float:
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "snoop", "screen", str(cases), "--out", str(out), "--quiet",
                          *options], capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if run.returncode not in (0, 1):
        raise SystemExit(f"snoop screen failed ({run.returncode}): {run.stderr.strip()}")
    return seconds


def results(out: Path) -> dict:
    return {p.parent.name: p.read_bytes() for p in sorted(out.glob("*/result.json"))}


def tiny_tasks(root: Path, count: int) -> list:
    for k in range(count):
        write_planar_case(make_planar_block(2, 3, seed=k).case, root / f"tiny-{k:02d}")
    tasks = []
    for i, ref in enumerate(discover([root])):
        inputs = pack(locate(ref.path))
        tasks.append(CaseTask(i, str(ref.path), ref.slug, content_key(inputs, {}), inputs, ScreenSettings(),
                              ReadOptions(), text=""))
    return tasks


def overhead(runner, tasks: list) -> float:
    """Seconds per case beyond the worker's own time for it (after one warm-up case)."""
    list(runner.run(tasks[:1]))
    t0 = time.perf_counter()
    spent = sum(o.seconds for o in runner.run(tasks[1:]))
    return (time.perf_counter() - t0 - spent) / (len(tasks) - 1)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--keep", help="write the cases and outputs here instead of a temporary directory")
    args = ap.parse_args(argv)
    from distributed import LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep or tmp)
        cases = root / "cases"
        make_cases(cases, args.cases)
        print(f"{args.cases} cases in {cases}")
        best = {"serial": [], "pool": [], "dask": []}
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            for k in range(args.rounds):
                print(f"round {k + 1}: load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; two "
                      f"processes do {capacity():.2f}x the work of one")
                best["serial"].append(screen(cases, root / "serial", "--jobs", "1", "--force"))
                best["pool"].append(screen(cases, root / "pool", "--jobs", "2", "--force"))
                best["dask"].append(screen(cases, root / "dask", "--scheduler", cluster.scheduler_address, "--force"))
                print("  " + ", ".join(f"{way} {t[-1]:.1f} s" for way, t in best.items()))
        serial, pool, dask = (min(best[w]) for w in ("serial", "pool", "dask"))
        print(f"serial (--jobs 1):        {serial:6.1f} s")
        print(f"--jobs 2:                 {pool:6.1f} s   ({serial / pool:.2f}x)")
        print(f"Dask, 2 workers:          {dask:6.1f} s   ({serial / dask:.2f}x)")
        ref = results(root / "serial")
        same = all(results(root / way) == ref for way in ("pool", "dask"))
        print(f"result.json byte-identical in all three: {same} ({len(ref)} cases)")
        lines = [json.loads(t) for t in (root / "serial" / "batch.jsonl").read_text().splitlines()][-args.cases:]
        print(f"worker time of the cases (last serial run): {sum(r['seconds'] for r in lines):.1f} s "
              f"(largest {max(r['seconds'] for r in lines):.2f} s)")

        tasks = tiny_tasks(root / "tiny", 41)
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            runner = DaskCluster(cluster.scheduler_address)
            try:
                per_case = overhead(runner, tasks)
            finally:
                runner.close()
        print(f"overhead per case, Dask:  {per_case:6.3f} s")
        print(f"overhead per case, local: {overhead(LocalPool(1), tasks):6.3f} s")
        if not same:
            raise SystemExit("results differ between the ways of running")


if __name__ == "__main__":
    main()
