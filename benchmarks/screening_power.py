"""Benchmark: how well ``snoop screen`` finds blunders of a given size in synthetic blocks.

    python benchmarks/screening_power.py [--seeds 20] [--strategy iterative] [--blunders 3]

For blunder sizes of 1 to 6 MDB (the MDB of the hit point in the clean block, B-method
with alpha0 0.1 % and power 80 %), made in the model frames of 4 x 8 model blocks (20 %
of them on control points), prints recall, false eliminations per block and the mean
number of runs. The acceptance figure is recall >= 95 % at 3 MDB and more with at most
0.5 false eliminations per block; smaller blunders show where the power runs out.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from snoop.registry import screen  # noqa: E402
from snoop.screening import ScreenSettings  # noqa: E402
from snoop.synthetic.planar import inject_blunders, make_planar_block, mdb_sizes, score  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--strategy", default="iterative")
    ap.add_argument("--blunders", type=int, default=3)
    ap.add_argument("--sizes", default="1,1.5,2,3,4,6")
    a = ap.parse_args()
    print(f"strategy {a.strategy}, {a.seeds} blocks of 4 x 8 models, {a.blunders} blunders each")
    print(f"{'size/MDB':>8} {'recall':>7} {'false/block':>11} {'runs':>5} {'s/block':>8}")
    for factor in [float(s) for s in a.sizes.split(",")]:
        tot = {"blunders": 0, "found": 0, "false": 0}
        runs = 0
        t0 = time.perf_counter()
        for seed in range(a.seeds):
            block = make_planar_block(4, 8, seed=seed)
            bad = inject_blunders(block, a.blunders, mdb_sizes(block, factor), seed=seed, control_share=0.2)
            sr = screen(bad.case, ScreenSettings(strategy=a.strategy))
            sc = score(sr, bad.blunders)
            runs += len(sr.runs)
            for k in tot:
                tot[k] += sc[k]
        dt = (time.perf_counter() - t0) / a.seeds
        print(f"{factor:8.1f} {tot['found'] / tot['blunders']:7.1%} {tot['false'] / a.seeds:11.2f} "
              f"{runs / a.seeds:5.1f} {dt:8.2f}")


if __name__ == "__main__":
    main()
