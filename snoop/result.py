"""The machine-readable result (``--json FILE``), schema ``snoop.result/1``.

Field names follow ``docs/result-json.md`` (a contract: other programs read them);
extra fields are additions, never renames.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from snoop.report.text import POORLY_CONTROLLED
from snoop.statistics import BMethod, global_test, observation_statistics

SCHEMA = "snoop.result/1"


def clean(value):
    """JSON-safe: numpy scalars to Python, nan/inf to None."""
    if isinstance(value, dict):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return [clean(v) for v in value.tolist()]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def observation_records(result, stats=None, bmethod: BMethod = BMethod(), status=None) -> list:
    """One OBSERVATION record per observation, in the model's order."""
    obs = result.observations
    st = stats or observation_statistics(result, bmethod)
    out = []
    for i in range(len(obs)):
        rec = {"kind": obs.kind[i], "group": str(obs.group[i]), "point": str(obs.point[i]),
               "component": obs.component[i], "v": result.v[i],
               "redundancy_number": st.redundancy_numbers[i], "w": st.w[i], "tau": st.tau[i],
               "mdb": st.mdb[i], "t": st.t[i], "nabla": st.nabla[i], "sigma": st.sigma[i],
               "external_reliability": st.external_reliability[i],
               "observed": obs.observed[i], "computed": result.computed[i],
               "status": status[i] if status is not None else "active",
               "part": int(result.part_of_observation[i]) + 1,
               "in_adjustment": bool(obs.active[i]),
               "poorly_controlled": bool(obs.active[i] and st.redundancy_numbers[i] < POORLY_CONTROLLED)}
        out.append(rec)
    return out


def run_record(run_number: int, result, alpha_global: float = 0.05, eliminated=()) -> dict:
    gt = global_test(result.vtpv, result.sigma0_prior, result.redundancy, alpha_global)
    return {"run": run_number, "observations": result.n, "unknowns": result.u,
            "redundancy": result.redundancy, "sigma0": result.sigma0, "vtpv": result.vtpv,
            "sigma0_prior": result.sigma0_prior, "iterations": result.iterations,
            "global_test": {"statistic": gt["statistic"], "critical": gt["critical"],
                            "passed": gt["passed"], "alpha": gt["alpha"]},
            "parts": [{"part": p.index + 1, "observations": p.n, "unknowns": p.u,
                       "redundancy": p.redundancy, "sigma0": p.sigma0, "vtpv": p.vtpv}
                      for p in result.parts],
            "eliminated": list(eliminated)}


def final_record(model, result, bmethod: BMethod = BMethod(), status=None) -> dict:
    rec = {"sigma0": result.sigma0, "sigma0_prior": result.sigma0_prior,
           "redundancy": result.redundancy, "vtpv": result.vtpv, "iterations": result.iterations,
           "observations_count": result.n, "unknowns": result.u,
           "observations": observation_records(result, bmethod=bmethod, status=status),
           "points": model.points_json(result) if hasattr(model, "points_json") else {},
           "stations": model.stations_json(result) if hasattr(model, "stations_json") else {}}
    if hasattr(model, "extra_json"):
        rec.update(model.extra_json(result))
    return rec


def adjust_document(case, model, result, settings: dict) -> dict:
    """The JSON of ``snoop adjust``: one run, no eliminations."""
    return clean({"schema": SCHEMA, "case": case.name, "model": case.model_type,
                  "settings": settings, "warnings": list(getattr(model, "warnings", [])),
                  "runs": [run_record(1, result, settings.get("alpha_global", 0.05))],
                  "eliminations": [],
                  "final": final_record(model, result, BMethod(settings.get("alpha0", 0.001),
                                                               settings.get("power", 0.8)))})


def write_json(document: dict, path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(clean(document), indent=1, allow_nan=False) + "\n")
