"""Small cases with one planted gross error per model type, for the contract tests of
the model registry (every registered model is checked the same way) and for trying
things out. Each returns a :class:`Sample`: the case and the (kind, group, point) of
the planted blunder."""
from __future__ import annotations

import collections
import dataclasses
from pathlib import Path

import numpy as np

from snoop.data.linear import LinearCase
from snoop.io.dgap import read_dgap_case
from snoop.synthetic.aerial import make_aerial_block
from snoop.synthetic.planar import inject_blunders, make_planar_block


@dataclasses.dataclass
class Sample:
    case: object
    blunders: set          # {(kind, group, point)}


def planar_sample(directory: Path, seed: int = 3) -> Sample:
    """A 2 x 4 model block (sigma 0.1 m) with a 3 m error in one model measurement."""
    block = inject_blunders(make_planar_block(2, 4, seed=seed), 1, 3.0, seed=seed)
    return Sample(block.case, {tuple(b[:3]) for b in block.blunders})


def bundle_sample(directory: Path, seed: int = 2) -> Sample:
    """A 2 x 5 image aerial block (sigma 5 um) with a 20-sigma error on an image point
    seen in three or more images."""
    blk = make_aerial_block(2, 5, seed=seed, directory=Path(directory) / "aerial")
    case = read_dgap_case(blk["cfg"])
    rays = collections.Counter(ip.point for ip in case.image_points)
    ips = list(case.image_points)
    k = next(k for k, ip in enumerate(ips) if rays[ip.point] >= 3 and abs(ip.x) < 0.05 and abs(ip.y) < 0.05)
    ip = ips[k]
    dx = 20 * ip.sx
    ips[k] = dataclasses.replace(ip, x=ip.x + dx, raw=(ip.raw[0] + dx / ip.scale,) + tuple(ip.raw[1:]))
    return Sample(dataclasses.replace(case, image_points=ips), {("image-point", ip.image, ip.point)})


def linear_sample(directory: Path, seed: int = 1) -> Sample:
    """A levelling network of 8 points (point 1 fixed by one observed height), height
    differences between all neighbours up to 3 apart (sigma 1 mm), one 15 mm error."""
    rng = np.random.default_rng(seed)
    heights = 100 + rng.normal(0, 5, 8)
    rows, obs = [], []
    for i in range(8):
        for j in range(i + 1, min(i + 4, 8)):
            a = np.zeros(8)
            a[i], a[j] = -1.0, 1.0
            rows.append(a)
            obs.append(heights[j] - heights[i] + rng.normal(0, 0.001))
    a = np.zeros(8)
    a[0] = 1.0
    rows.append(a)
    obs.append(heights[0] + rng.normal(0, 0.001))
    observed = np.array(obs)
    bad = 7
    observed[bad] += 0.015
    case = LinearCase(name="levelling-sample", design=np.array(rows), observed=observed,
                      sigma=np.full(len(obs), 0.001), sigma0=0.001, names=[f"H{k + 1}" for k in range(8)],
                      description="8-point levelling network with one 15 mm error")
    return Sample(case, {("observation", "-", str(bad + 1))})
