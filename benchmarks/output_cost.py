"""What writing the results costs beside the adjustment, as whole processes.

    python benchmarks/output_cost.py                    # aerial-1000, aerial-10000, roma
    python benchmarks/output_cost.py aerial-1000 roma

Per case, side by side in one run: ``snoop adjust`` without and with ``--json``, with
``--table x.parquet`` and ``--table x.csv``, and ``snoop screen`` without and with
``--json``; wall time and peak memory (the process's maximum resident set, from
``/usr/bin/time`` where it exists, else ``resource``), and the size of what was written.
The aim of issue 22: ``--json`` adds at most 15 % to the time and the peak memory of
``snoop adjust`` on the 1 000-image block and on roma. ``roma`` needs DBAT's data in
``../shared/cases/real`` (skipped with a message where it is absent); the aerial blocks
are generated (``snoop.synthetic.aerial``) and written as DGAP projects first.
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CASES = ("aerial-1000", "aerial-10000", "roma")


def prepare(name: str, tmp: Path) -> Path | None:
    """The path to give snoop for case ``name``, or None (with a message) where it is absent."""
    if name == "roma":
        shared = ROOT.parent / "shared" / "cases" / "real" / "dbat-roma"
        if not shared.exists():
            print(f"roma: {shared} is absent (the real projects stay in ../shared): skipped")
            return None
        return ROOT / "cases" / "real" / "dbat-roma"
    from snoop.synthetic.aerial import make_aerial_block
    strips, per = {"aerial-1000": (20, 50), "aerial-10000": (50, 200)}[name]
    blk = make_aerial_block(strips, per, seed=1, directory=tmp / name)
    return Path(blk["cfg"])


def run(cmd: list) -> tuple[float, float]:
    """(wall seconds, peak resident MB) of one whole process."""
    timer = shutil.which("time") or ("/usr/bin/time" if os.path.exists("/usr/bin/time") else None)
    if timer:
        with tempfile.NamedTemporaryFile("r", suffix=".time") as tf:
            t0 = time.perf_counter()
            subprocess.run([timer, "-f", "%M", "-o", tf.name] + cmd, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, check=False)
            wall = time.perf_counter() - t0
            kb = float(open(tf.name).read().split()[-1])
        return wall, kb / 1024
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    wall = time.perf_counter() - t0
    return wall, max(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, before) / 1024


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("cases", nargs="*", metavar="CASE", help=f"of {', '.join(CASES)} (default: all)")
    ap.add_argument("--no-screen", action="store_true", help="adjust only")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="snoop-output-"))
    snoop_cmd = [sys.executable, "-m", "snoop.cli"]
    print(f"{'case':<13} {'command':<34} {'time s':>7} {'x':>6} {'peak MB':>8} {'x':>6} {'written MB':>10}")
    for name in args.cases or CASES:
        path = prepare(name, tmp)
        if path is None:
            continue
        out = tmp / f"{name}-out"
        out.mkdir(exist_ok=True)
        variants = [("adjust", []), ("adjust --json", ["--json", str(out / "a.json")]),
                    ("adjust --table parquet", ["--table", str(out / "a.parquet")]),
                    ("adjust --table csv", ["--table", str(out / "a.csv")])]
        if not args.no_screen:
            variants += [("screen", []), ("screen --json", ["--json", str(out / "s.json")])]
        base = {}
        for label, extra in variants:
            verb = label.split()[0]
            wall, peak = run(snoop_cmd + [verb, str(path)] + extra)
            base.setdefault(verb, (wall, peak))
            written = sum(f.stat().st_size for f in out.iterdir()
                          if extra and f.name == Path(extra[-1]).name) / 2 ** 20
            bw, bp = base[verb]
            print(f"{name:<13} {'snoop ' + label:<34} {wall:7.1f} {wall / bw:5.2f}x {peak:8.0f} {peak / bp:5.2f}x "
                  f"{written:10.1f}", flush=True)


if __name__ == "__main__":
    main()
