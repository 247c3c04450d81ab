"""Timing of the bundle block on synthetic aerial blocks (DGAP projects).

    .venv/bin/python benchmarks/aerial_blocks.py [--sizes 4x10 8x20 ...] [--keep DIR]

The generator lives in :mod:`snoop.synthetic.aerial` (importable from tests); this
script re-exports :func:`make_aerial_block` and prints, per block size, the numbers of
images, image points, observations and unknowns, and the wall-clock seconds for
writing + reading the project, building the model, the adjustment (Gauss-Newton with
reduced normal equations and diag(Qvv)), and the point accuracy against the truth.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from snoop.synthetic.aerial import make_aerial_block  # noqa: E402,F401

DEFAULT_SIZES = ("2x6", "4x10", "6x20", "10x30")


def run(strips: int, images: int, directory: Path, seed: int = 1) -> dict:
    from snoop.adjustment import adjust
    from snoop.io.dgap import read_dgap_case
    from snoop.models.bundle import BundleBlockModel

    t0 = time.perf_counter()
    block = make_aerial_block(strips, images, seed=seed, directory=directory / f"b{strips}x{images}")
    case = read_dgap_case(block["cfg"])
    t1 = time.perf_counter()
    model = BundleBlockModel(case)
    t2 = time.perf_counter()
    result = adjust(model, sigma0=case.sigma0)
    t3 = time.perf_counter()
    pts = model.points_json(result)
    truth = block["truth"]["points"]
    err = np.array([[pts[p][k] - truth[p][i] for i, k in enumerate("XYZ")] for p in pts])
    return {"images": len(case.images), "image_points": len(case.image_points), "n": result.n, "u": result.u,
            "iterations": result.iterations, "sigma0": result.sigma0, "read": t1 - t0, "model": t2 - t1,
            "adjust": t3 - t2, "rms_xyz": np.sqrt(np.mean(err ** 2, axis=0))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="*", default=list(DEFAULT_SIZES), help="STRIPSxIMAGES, e.g. 4x10")
    ap.add_argument("--keep", help="write the projects here (default: a temporary directory)")
    a = ap.parse_args(argv)
    base = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="snoop-aerial-"))
    print(f"{'block':>7} {'images':>6} {'img.pts':>7} {'n':>7} {'u':>6} {'it':>3} {'sigma0/um':>9} "
          f"{'write+read/s':>12} {'model/s':>8} {'adjust/s':>9}  rms X Y Z / m")
    for size in a.sizes:
        s, i = (int(v) for v in size.lower().split("x"))
        r = run(s, i, base)
        print(f"{size:>7} {r['images']:6d} {r['image_points']:7d} {r['n']:7d} {r['u']:6d} {r['iterations']:3d} "
              f"{r['sigma0'] * 1e6:9.2f} {r['read']:12.2f} {r['model']:8.2f} {r['adjust']:9.2f}  "
              + " ".join(f"{v:.3f}" for v in r["rms_xyz"]), flush=True)


if __name__ == "__main__":
    main()
