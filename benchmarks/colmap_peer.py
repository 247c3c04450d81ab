"""snoop against COLMAP (pycolmap) on generated structure-from-motion models, side by
side in one run, whole processes.

For every size: a block from :func:`snoop.synthetic.sfm.sfm_block` (images on a ring,
every point in 6 random images that see it, 0.5 px noise, 1 % of the observations
displaced by 3-30 px) is written as a binary COLMAP model, then

* **adjust**: pycolmap's ``bundle_adjustment`` (COLMAP's defaults) against
  ``snoop adjust`` (every redundancy number): wall time and peak memory of each whole
  process, and pycolmap's time for the bundle adjustment alone;
* **screen**: COLMAP's end-of-mapping refinement (IterativeGlobalRefinement: bundle
  adjustment, then the 4 px reprojection filter, up to 5 rounds until fewer than 0.05 %
  of the observations change) against ``snoop screen``: recall of the planted outliers
  of at least 5 px, and good observations removed.

Usage: python benchmarks/colmap_peer.py [SIZES ...]   (default: 60 300 1000 images;
points per size: 2 500, 20 000, 60 000). Needs pycolmap (the test extra).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from snoop.io.colmap import read_colmap_model, write_colmap_model
from snoop.synthetic.sfm import sfm_block

POINTS = {60: 2500, 300: 20000, 1000: 60000}

PEER_ADJUST = r"""
import sys, time, pycolmap
t = time.perf_counter()
rec = pycolmap.Reconstruction(sys.argv[1])
o = pycolmap.BundleAdjustmentOptions(); o.print_summary = False
t1 = time.perf_counter(); pycolmap.bundle_adjustment(rec, o); t2 = time.perf_counter()
print(f"BA {t2 - t1:.3f}")
"""

PEER_REFINE = r"""
import sys, time, pycolmap
rec = pycolmap.Reconstruction(sys.argv[1])
o = pycolmap.BundleAdjustmentOptions(); o.print_summary = False
for _ in range(5):                               # IterativeGlobalRefinement, max_num_refinements 5
    before = rec.compute_num_observations()
    pycolmap.bundle_adjustment(rec, o)
    filtered = pycolmap.ObservationManager(rec).filter_all_points3D(4.0, 1.5)   # 4 px, 1.5 deg
    if filtered < 0.0005 * before:                # max_refinement_change
        break
rec.write_binary(sys.argv[2])
"""


def _run(cmd: list, env=None) -> tuple[float, float, str]:
    """(wall seconds, peak memory GB, stdout) of a whole process (GNU time)."""
    t = time.perf_counter()
    out = subprocess.run(["/usr/bin/time", "-f", "%M"] + cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t
    if out.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd)}: exit {out.returncode}\n{out.stderr[-2000:]}")
    peak_kb = int(out.stderr.strip().splitlines()[-1])
    return wall, peak_kb / 1024 ** 2, out.stdout


def _kept(model_dir: Path) -> np.ndarray:
    """For the observations of the original model (in its order), whether a model
    directory still has them (the 2-D point still belongs to its 3-D point)."""
    case = read_colmap_model(model_dir)
    return {(int(i), int(j)) for i, j in zip(case.obs_image, case.obs_point2d)}


def main(sizes) -> None:
    py = sys.executable
    print(f"{'images':>6} {'obs':>8} | {'pycolmap BA':>11} {'whole':>7} {'GB':>5} | {'snoop adjust':>12} {'GB':>5} "
          f"{'ratio':>6} {'whole':>6} | {'COLMAP refine':>13} {'recall':>7} {'good out':>9} | {'snoop screen':>12} {'recall':>7} "
          f"{'good out':>9} {'sigma0':>7}")
    for n_img in sizes:
        block = sfm_block(n_img, POINTS.get(n_img, 60 * n_img), track_length=6, outlier_share=0.01, noise_px=0.5,
                          seed=1)
        case = block.case
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            model = tmp / "sparse" / "0"
            write_colmap_model(case, model, fmt="binary")
            keys = [(int(i), int(j)) for i, j in zip(case.obs_image, case.obs_point2d)]
            big = block.displacement >= 5
            good = ~block.outliers
            # adjust
            wall_peer, gb_peer, out = _run([py, "-c", PEER_ADJUST, str(model)])
            ba = float(out.split()[-1])
            env = dict(os.environ, COLUMNS="200")
            wall_ours, gb_ours, _ = _run([py, "-m", "snoop", "adjust", str(model)], env=env)
            # screen
            refined = tmp / "refined"
            refined.mkdir()
            wall_ref, _, _ = _run([py, "-c", PEER_REFINE, str(model), str(refined)])
            still = _kept(refined)
            removed_peer = np.array([k not in still for k in keys])
            wall_scr, _, _ = _run([py, "-m", "snoop", "screen", str(model), "--quiet", "--json", str(tmp / "r.json"),
                                   "--clean-out", str(tmp / "clean")], env=env)
            doc = json.loads((tmp / "r.json").read_text())
            still = _kept(tmp / "clean")
            removed_ours = np.array([k not in still for k in keys])
            print(f"{n_img:>6} {len(keys):>8} | {ba:>10.1f}s {wall_peer:>6.1f}s {gb_peer:>5.2f} | {wall_ours:>11.1f}s "
                  f"{gb_ours:>5.2f} {wall_ours / ba:>5.2f}x {wall_ours / wall_peer:>5.2f}x | {wall_ref:>12.1f}s {removed_peer[big].mean():>7.1%} "
                  f"{removed_peer[good].mean():>9.2%} | {wall_scr:>11.1f}s {removed_ours[big].mean():>7.1%} "
                  f"{removed_ours[good].mean():>9.3%} {doc['final']['sigma0']:>7.3f}", flush=True)
    print("ratio: snoop adjust (whole process, every r_i) / pycolmap's bundle adjustment alone; whole: / pycolmap's "
          "whole process (read + bundle adjustment); recall: planted "
          "outliers >= 5 px removed; good out: share of the good observations removed")


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [60, 300, 1000])
