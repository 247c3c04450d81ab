"""Benchmark: screening a dozen small cases and 40 mixed ones with the default
``--jobs``, one after the other (``--jobs 1``), with two worker processes and (the 40)
on a local Dask cluster; the per-case overhead of the worker paths.

    python benchmarks/batch.py [--cases 40] [--rounds 2] [--small-rounds 5] [--keep DIR]

The small cases: planar blocks of 12 to 30 models with 1 or 2 blunders and aerial DGAP
blocks of 8 and 15 images (8-18 kB of input, about a second of work in all). The 40:
planar blocks of 300 to 800 models with 3 to 6 blunders (PAT-M 4) and aerial DGAP
blocks of 72 to 180 images. Both are written into a temporary directory. Each way is
one ``snoop screen DIR --out OUT --quiet`` command (its wall time includes the start of
the command and of its workers); the results must be byte-identical. The default's
line says where it screened (snoop.batch.runners.AutoPool: in the command's process,
or how many cases there before it started how many workers). The overhead per case is
the wall time of many tiny cases on one worker minus the time the worker spent in
them, divided by their number.

Two processes get at most what the machine gives them: before every round the
benchmark measures how much faster two CPU-bound processes get through the same work
than one (on a shared or loaded machine far less than 2x) and prints the load average.
The ways take turns, ``--rounds`` times (the small cases ``--small-rounds`` times); the
best time of each way counts.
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
SMALL_PLANAR = [(3, 4, 1), (4, 5, 1), (4, 6, 2), (5, 6, 2)]      # the dozen small cases
SMALL_AERIAL = [(2, 4), (3, 5)]
SMALL_CASES = 12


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


def make_small_cases(root: Path, count: int = SMALL_CASES) -> None:
    for k in range(count):
        if k % 3 == 2:
            s, m = SMALL_AERIAL[k % len(SMALL_AERIAL)]
            make_aerial_block(s, m, seed=k, directory=root / f"aerial-{k:02d}")
        else:
            s, m, b = SMALL_PLANAR[k % len(SMALL_PLANAR)]
            write_planar_case(inject_blunders(make_planar_block(s, m, seed=k), b, 3.0, seed=k).case,
                              root / f"planar-{k:02d}")


def screen(cases: Path, out: Path, *options) -> tuple:
    """Wall seconds of one command, and how many of its cases it screened in its own
    process and on how many worker processes (from batch.jsonl)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "snoop", "screen", str(cases), "--out", str(out), "--quiet",
                             "--force", *options], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, stderr = proc.communicate()
    seconds = time.perf_counter() - t0
    if proc.returncode not in (0, 1):
        raise SystemExit(f"snoop screen failed ({proc.returncode}): {stderr.strip()}")
    lines = [json.loads(t) for t in (out / "batch.jsonl").read_text().splitlines()]
    last = {r["slug"]: r["worker"] for r in lines}           # this run's lines come last
    here = sum(1 for w in last.values() if w.endswith(f":{proc.pid}"))
    return seconds, here, len({w for w in last.values() if not w.endswith(f":{proc.pid}")})


def where(here: int, workers: int) -> str:
    if not workers:
        return "all in its own process"
    return f"{here} case(s) in its own process, then {workers} workers" if here else f"{workers} workers at once"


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


WAYS = {"default": (), "--jobs 1": ("--jobs", "1"), "--jobs 2": ("--jobs", "2")}


def _dir(way: str) -> str:
    return {"default": "default", "--jobs 1": "jobs-1", "--jobs 2": "jobs-2"}.get(way, "dask")


def rounds(label: str, cases: Path, root: Path, count: int, dask_address=None) -> dict:
    """Best wall seconds of each way over ``count`` rounds, and where the default screened."""
    ways = dict(WAYS)
    if dask_address:
        ways["Dask (2)"] = ("--scheduler", dask_address)
    times, default = {w: [] for w in ways}, None
    for k in range(count):
        print(f"{label}, round {k + 1}: load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; two "
              f"processes do {capacity():.2f}x the work of one")
        for way, options in ways.items():
            seconds, here, workers = screen(cases, root / _dir(way), *options)
            times[way].append(seconds)
            if way == "default":
                default = (here, workers)
        print("  " + ", ".join(f"{way} {t[-1]:.2f} s" for way, t in times.items()))
    return {"best": {w: min(t) for w, t in times.items()}, "default": default,
            "same": all(results(root / _dir(w)) == results(root / _dir("--jobs 1")) for w in ways),
            "n": len(results(root / _dir("--jobs 1")))}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--small-rounds", type=int, default=5)
    ap.add_argument("--keep", help="write the cases and outputs here instead of a temporary directory")
    args = ap.parse_args(argv)
    from distributed import LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep or tmp)
        make_small_cases(root / "small-cases")
        small = rounds(f"{SMALL_CASES} small cases", root / "small-cases", root / "small", args.small_rounds)
        make_cases(root / "cases", args.cases)
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            mixed = rounds(f"{args.cases} mixed cases", root / "cases", root / "mixed", args.rounds,
                           cluster.scheduler_address)

        print()
        print(f"{'best wall time':24s}" + "".join(f"{w:>11s}" for w in (*WAYS, "Dask (2)")))
        for label, r in ((f"{SMALL_CASES} small cases", small), (f"{args.cases} mixed cases", mixed)):
            b = r["best"]
            print(f"{label:24s}" + "".join(f"{b[w]:9.2f} s" if w in b else f"{'-':>11s}"
                                           for w in (*WAYS, "Dask (2)")))
        for label, r in ((f"{SMALL_CASES} small cases", small), (f"{args.cases} mixed cases", mixed)):
            b = r["best"]
            print(f"{label}: default / --jobs 1 = {b['default'] / b['--jobs 1']:.2f}, --jobs 1 / --jobs 2 = "
                  f"{b['--jobs 1'] / b['--jobs 2']:.2f}x; the default screened {where(*r['default'])}; "
                  f"result.json byte-identical in every way: {r['same']} ({r['n']} cases)")
        lines = [json.loads(t) for t in (root / "mixed" / _dir("--jobs 1") / "batch.jsonl").read_text().splitlines()]
        lines = lines[-args.cases:]
        print(f"worker time of the {args.cases} mixed cases (last --jobs 1 run): "
              f"{sum(r['seconds'] for r in lines):.1f} s (largest {max(r['seconds'] for r in lines):.2f} s)")

        tasks = tiny_tasks(root / "tiny", 41)
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            runner = DaskCluster(cluster.scheduler_address)
            try:
                per_case = overhead(runner, tasks)
            finally:
                runner.close()
        print(f"overhead per case, Dask:  {per_case:6.3f} s")
        print(f"overhead per case, local: {overhead(LocalPool(1), tasks):6.3f} s")
        if not (small["same"] and mixed["same"]):
            raise SystemExit("results differ between the ways of running")


if __name__ == "__main__":
    main()
