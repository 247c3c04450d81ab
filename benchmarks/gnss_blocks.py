"""GNSS(/IMU)-supported aerial triangulation: how well are GNSS blunders found?

    python benchmarks/gnss_blocks.py [--seeds 30] [--strips 3] [--images 8]

Synthetic blocks of :func:`snoop.synthetic.aerial.make_gnss_block` (1:10 000, 5 um
image noise, GNSS 5 cm with a linear drift per strip and its position correction per
strip, 4 corner control points), GNSS-only or with IMU attitudes (0.003 gon). Every
block gets one GNSS blunder (a cycle slip: 0.5-1.5 m, or 1.5-3 m, in a random 3-D
direction) and two image blunders of 8-12 sigma. Printed per setting: the median
redundancy number and MDB of the GNSS coordinates, the GNSS blunders put on their
image, the image blunders found, the other eliminations per block, and the seconds
per block; for GNSS-only blocks with the default --min-redundancy 0.1 and with 0.05.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import snoop  # noqa: E402
from snoop.io.dgap import read_dgap_case  # noqa: E402
from snoop.registry import adjust_case  # noqa: E402
from snoop.screening import ScreenSettings  # noqa: E402
from snoop.statistics import observation_statistics  # noqa: E402
from snoop.synthetic.aerial import inject_gnss_blunders, inject_image_blunders, make_gnss_block  # noqa: E402


def study(seeds, strips, images, imu, lo, hi, min_redundancy, directory: Path) -> dict:
    gnss = image = other = 0
    r_med, mdb_med, seconds = [], [], []
    for seed in seeds:
        blk = make_gnss_block(strips, images, seed=seed, directory=directory / f"{imu}-{seed}", imu=imu)
        case = read_dgap_case(blk["cfg"])
        model, res = adjust_case(case)
        st = observation_statistics(res)
        pc = model.observations.kind == "projection-centre"
        r_med.append(np.median(res.redundancy_numbers[pc].reshape(-1, 3), axis=0))
        mdb_med.append(np.median(st.mdb[pc].reshape(-1, 3), axis=0))
        bad, gbad = inject_gnss_blunders(case, 1, seed, lo, hi)
        bad, ibad = inject_image_blunders(bad, 2, seed)
        t = time.perf_counter()
        sr = snoop.screen(bad, ScreenSettings(min_redundancy=min_redundancy))
        seconds.append(time.perf_counter() - t)
        for e in sr.kept_out:
            keys = {(e.group, e.point)} | {(a["group"], a["point"]) for a in e.ambiguous_with}
            if e.kind == "projection-centre" and e.group in gbad:
                gnss += 1
            elif e.kind == "image-point" and keys & ibad:
                image += 1
            else:
                other += 1
    n = len(seeds)
    return {"r": np.median(r_med, axis=0), "mdb": np.median(mdb_med, axis=0), "gnss": gnss / n,
            "image": image / (2 * n), "other": other / n, "seconds": float(np.mean(seconds))}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--strips", type=int, default=3)
    ap.add_argument("--images", type=int, default=8)
    args = ap.parse_args(argv)
    seeds = range(args.seeds)
    print(f"{args.strips} x {args.images} images, {args.seeds} seeds; r and MDB: medians of the GNSS Xo, Yo, Zo")
    print(f"{'setting':<34} {'r Xo Yo Zo':>16} {'MDB/m Xo Yo Zo':>17} {'GNSS found':>10} {'image':>7} "
          f"{'other/block':>11} {'s/block':>7}")
    with tempfile.TemporaryDirectory() as tmp:
        for imu, lo, hi, minr in ((True, 0.5, 1.5, 0.1), (True, 1.5, 3.0, 0.1), (False, 0.5, 1.5, 0.1),
                                  (False, 1.5, 3.0, 0.1), (False, 0.5, 1.5, 0.05), (False, 1.5, 3.0, 0.05)):
            s = study(seeds, args.strips, args.images, imu, lo, hi, minr, Path(tmp))
            name = f"{'GNSS/IMU' if imu else 'GNSS only'}, {lo}-{hi} m, min r {minr}"
            print(f"{name:<34} {' '.join(f'{v:4.2f}' for v in s['r']):>16} "
                  f"{' '.join(f'{v:5.2f}' for v in s['mdb']):>17} {s['gnss']:10.0%} {s['image']:7.0%} "
                  f"{s['other']:11.2f} {s['seconds']:7.2f}")


if __name__ == "__main__":
    main()
