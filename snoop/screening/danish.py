"""Robust reweighting (Krarup/Kubik, the Danish method) as the first pass of the
``danish`` strategy.

Each unit's weight factor is 1 while its statistic s (|w|-like, computed with the
original sigmas: s = |nabla| sqrt(r0) / sigma for one component, the quadratic mean of
its components for a point) stays within c, and exp(1 - (s/c)^2) beyond; iterated to
convergence (at most DANISH_MAX_ADJUSTMENTS adjustments, until no factor changes by
more than DANISH_CONVERGENCE). Units whose factor ends below
``danish_eliminate_below`` are suspects: largest s first, each is tested in the
current adjustment and eliminated only if the test confirms it (the weights propose,
the test decides), refusing datum-breaking ones. The iterative loop then confirms.
"""
from __future__ import annotations

import numpy as np

from snoop.problem import unit_sort_key
from snoop.screening.eliminate import try_eliminate
from snoop.screening.settings import (DANISH_CONVERGENCE, DANISH_MAX_ADJUSTMENTS, DANISH_MIN_FACTOR,
                                      ScreenSettings)
from snoop.screening.testing import test_all, test_units
from snoop.statistics import observation_statistics


def danish_pass(engine, settings: ScreenSettings) -> tuple[list, list]:
    """Reweight, then eliminate the confirmed suspects on ``engine``. Returns (the final
    weight factor of every active unit as records, the eliminations made)."""
    model, result = engine.model, engine.result
    obs = model.observations
    sigma_orig = obs.sigma.copy()
    units, all_active, _ = test_units(model, settings.unit)
    active_units = [u for u, a in zip(units, all_active) if a]
    factor = np.ones(len(active_units))
    r0 = result.redundancy_numbers.copy()
    c = settings.danish_c
    res = result
    s = np.zeros(len(active_units))
    for _ in range(DANISH_MAX_ADJUSTMENTS):
        st = observation_statistics(res, settings.bmethod())
        s = np.zeros(len(active_units))
        for k, mem in enumerate(active_units):
            with np.errstate(invalid="ignore", divide="ignore"):
                comp = np.abs(st.nabla[mem]) * np.sqrt(r0[mem]) / sigma_orig[mem]
            comp = comp[r0[mem] >= settings.min_redundancy]
            s[k] = np.sqrt(np.mean(comp ** 2)) if len(comp) else 0.0
        new = np.where(s <= c, 1.0, np.exp(1.0 - (s / c) ** 2))
        new = np.maximum(new, DANISH_MIN_FACTOR)
        change = np.max(np.abs(new - factor)) if len(new) else 0.0
        factor = new
        sigma = sigma_orig.copy()
        for k, mem in enumerate(active_units):
            sigma[mem] = sigma_orig[mem] / np.sqrt(factor[k])
        res = engine.reweighted(sigma)
        if change < DANISH_CONVERGENCE:
            break
    weights, suspects = [], []
    for k, mem in enumerate(active_units):
        i = int(mem[0])
        rec = {"kind": obs.kind[i], "group": str(obs.group[i]), "point": str(obs.point[i]),
               "component": "".join(obs.component[j] for j in mem), "weight_factor": float(factor[k]),
               "statistic": float(s[k])}
        weights.append(rec)
        if factor[k] < settings.danish_eliminate_below:
            suspects.append((s[k], rec))
    suspects.sort(key=lambda t: (-round(t[0], 6), unit_sort_key(t[1]["kind"], t[1]["group"], t[1]["point"],
                                                                t[1]["component"])))
    engine.refresh()
    made = []
    for _, rec in suspects:
        # a suspect that the eliminations made so far explain (its twin of a perfectly
        # correlated pair, a smeared neighbour) is no longer significant: it stays
        tests = test_all(engine.model, engine.result, settings)
        unit = next((u for u in tests.rows(tests.active) if u.kind == rec["kind"] and u.point == rec["point"]
                     and u.group == rec["group"]), None)
        if unit is None or not unit.significant:
            continue
        elim, _ = try_eliminate(engine, engine.result, tests, unit, 0,
                                settings, reason=f"Danish weight factor {rec['weight_factor']:.3g}")
        if elim is not None:
            made.append(elim)
    return weights, made
