"""Image points tested as 2-D units (x and y together) or one coordinate at a time?

    python benchmarks/image_point_units.py [--seeds 20] [--blunders 3]

On the synthetic bundle test blocks (3 strips x 8 images, seed 0..N-1) every seed gets
``--blunders`` image-point errors of 8 to 12 sigma on points seen in three or more
images, half of them in one coordinate only (x or y), half in a random direction.
Both units screen the same blocks. Printed per kind of error: recall (the error is
eliminated in its own image), mislocated (not eliminated in its own image but in
another ray of the same object point, flagged ambiguous or not: the cleaned data keep
the error), and false eliminations per block (elsewhere).
"""
from __future__ import annotations

import argparse
import collections
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import snoop  # noqa: E402
from snoop.io.dgap import read_dgap_case  # noqa: E402
from snoop.screening import ScreenSettings  # noqa: E402
from snoop.synthetic.aerial import make_aerial_block  # noqa: E402


def blundered(seed: int, directory: Path, count: int):
    blk = make_aerial_block(3, 8, seed=seed, directory=directory / f"b{seed}")
    case = read_dgap_case(blk["cfg"])
    rays = collections.Counter(ip.point for ip in case.image_points)
    rng = np.random.default_rng(500 + seed)
    ips = list(case.image_points)
    pool = [k for k, ip in enumerate(ips) if rays[ip.point] >= 3]
    chosen, points = [], set()
    for k in rng.permutation(pool):
        if ips[k].point not in points:
            chosen.append(int(k))
            points.add(ips[k].point)
        if len(chosen) == count:
            break
    truth = []
    for t, k in enumerate(chosen):
        ip = ips[k]
        mag = rng.uniform(8, 12) * ip.sx
        if t % 2 == 0:                                   # one coordinate
            comp = "x" if rng.random() < 0.5 else "y"
            dx, dy = (mag, 0.0) if comp == "x" else (0.0, mag)
            dx, dy = dx * rng.choice([-1, 1]), dy * rng.choice([-1, 1])
        else:
            comp = "xy"
            ang = rng.uniform(0, 2 * np.pi)
            dx, dy = mag * np.cos(ang), mag * np.sin(ang)
        raw = (ip.raw[0] + dx / ip.scale, ip.raw[1] + dy / ip.scale) + tuple(ip.raw[2:])
        ips[k] = dataclasses.replace(ip, x=ip.x + dx, y=ip.y + dy, raw=raw)
        truth.append((ip.image, ip.point, "1-D" if comp != "xy" else "2-D"))
    return dataclasses.replace(case, image_points=ips), truth


def score(sr, truth) -> dict:
    out = collections.Counter()
    used = set()
    kept = list(sr.kept_out)
    for image, point, kind in truth:
        out[f"{kind} errors"] += 1
        own = [e for e in kept if (e.group, e.point) == (image, point)]
        other_ray = [e for e in kept if e.point == point and e.group != image]
        if own:
            out[f"{kind} found"] += 1
            used.update(id(e) for e in own)
        elif other_ray:
            out[f"{kind} mislocated"] += 1
        used.update(id(e) for e in other_ray)
    out["false"] += sum(1 for e in kept if id(e) not in used)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--blunders", type=int, default=4)
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="snoop-units-"))
    totals = {u: collections.Counter() for u in ("point", "component")}
    for seed in range(args.seeds):
        case, truth = blundered(seed, tmp, args.blunders)
        for unit in totals:
            totals[unit] += score(snoop.screen(case, ScreenSettings(unit=unit)), truth)
    print(f"{args.seeds} blocks of 3 x 8 images, {args.blunders} image-point errors of 8-12 sigma each "
          f"(half in one coordinate only)")
    print(f"{'unit':<10} {'1-D found':>10} {'1-D misloc.':>11} {'2-D found':>10} {'2-D misloc.':>11} "
          f"{'false/block':>11}")
    for unit, t in totals.items():
        def share(kind, what):
            n = t[f"{kind} errors"]
            return f"{t[f'{kind} {what}']}/{n}"
        print(f"{unit:<10} {share('1-D', 'found'):>10} {share('1-D', 'mislocated'):>11} {share('2-D', 'found'):>10} "
              f"{share('2-D', 'mislocated'):>11} {t['false'] / args.seeds:11.2f}")


if __name__ == "__main__":
    main()
