"""Synthetic linear problems: a small levelling network as a general linear model."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from snoop.data.linear import LinearCase
from snoop.synthetic import Sample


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
