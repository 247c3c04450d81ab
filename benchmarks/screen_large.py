"""Benchmark: screening large horizontal blocks with a few blunders.

    python benchmarks/screen_large.py [MODELS ...]      # default 1000 10000

Each run re-adjusts the whole block (refactorisation; low-rank updates are future
work), so the time grows with the number of eliminations. Prints models, blunders,
runs, recall, false eliminations, total and per-run time.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from snoop.registry import screen  # noqa: E402
from snoop.synthetic.planar import inject_blunders, make_planar_block, score  # noqa: E402
from benchmarks.planar_blocks import shape_for  # noqa: E402


def main(argv):
    sizes = [int(a) for a in argv] or [1000, 10000]
    print(f"{'models':>7} {'blunders':>8} {'runs':>5} {'found':>6} {'false':>6} {'total s':>8} {'s/run':>7}")
    for m in sizes:
        strips, per = shape_for(m)
        block = make_planar_block(strips, per, seed=2)
        bad = inject_blunders(block, 5, 4.0, seed=2, control_share=0.2)     # 4 m: about 5 MDB
        t0 = time.perf_counter()
        sr = screen(bad.case)
        dt = time.perf_counter() - t0
        sc = score(sr, bad.blunders)
        print(f"{strips * per:>7} {sc['blunders']:>8} {len(sr.runs):>5} {sc['found']:>6} {sc['false']:>6} "
              f"{dt:8.1f} {dt / len(sr.runs):7.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
