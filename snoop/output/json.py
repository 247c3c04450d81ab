"""The machine-readable result (``--json FILE``), schema ``snoop.result/1``; several
cases ``snoop.batch/1``.

Field names follow ``docs/result-json.md`` (a contract: other programs read them);
extra fields are additions, never renames. The documents are built from the results
only: :func:`adjust_document` from one adjustment, :func:`screening_document` from a
:class:`snoop.screening.ScreeningResult`. The model-specific parts (points,
stations, models, ...) come from the model's presenter (:mod:`snoop.output.presenter`).
"""
from __future__ import annotations

import math
from dataclasses import asdict
from enum import Enum
from pathlib import Path

import numpy as np
import orjson

from snoop.problem import Elimination
from snoop.statistics import POORLY_CONTROLLED, BMethod, global_test, observation_statistics

SCHEMA = "snoop.result/1"
BATCH_SCHEMA = "snoop.batch/1"
INDENT_UP_TO = 10_000        # --json-format auto: documents of at most this many observations are indented


class Records(list):
    """A list of records that are JSON-safe already (built column by column from
    arrays): :func:`clean` passes it through instead of walking its items."""

    @classmethod
    def from_columns(cls, fields: tuple, columns: list, extra: list | None = None) -> "Records":
        """One record per row of ``columns`` (lists of JSON-safe values, one per field);
        ``extra``: per row fields added to (or replacing) its record."""
        out = cls(dict(zip(fields, row)) for row in zip(*columns))
        if extra is not None:
            for rec, more in zip(out, extra):
                rec.update(more)
        return out


class Cleaned(dict):
    """A dict that is JSON-safe already (:func:`plain`): :func:`clean` passes it through."""


def plain(value):
    """A JSON-safe copy of ``value`` (what :func:`clean` makes) by a round trip through
    orjson, in C: numpy scalars and arrays to Python numbers and lists, nan and inf to
    None, keys to strings, enums to their values."""
    return orjson.loads(orjson.dumps(value, default=_plain, option=orjson.OPT_SERIALIZE_NUMPY
                                     | orjson.OPT_NON_STR_KEYS))


def clean(value):
    """JSON-safe: numpy scalars to Python, nan/inf to None (a :class:`Records` list and a
    :class:`Cleaned` dict as they are)."""
    if isinstance(value, (Records, Cleaned, ObservationColumns)):
        return value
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
    if isinstance(value, str):
        return str(value)
    return value


def _numbers(a) -> list:
    """Python floats, None for nan and inf (one pass in C)."""
    a = np.asarray(a, float)
    out = a.astype(object)
    out[~np.isfinite(a)] = None
    return out.tolist()


def _texts(a) -> list:
    """Python strings (enum members by their value, each distinct member converted once)."""
    values = a.tolist() if isinstance(a, np.ndarray) else list(a)
    if all(type(v) is str for v in values):
        return values
    made = {}
    return [made[v] if v in made else made.setdefault(v, str(v.value if isinstance(v, Enum) else v))
            for v in values]


OBSERVATION_FIELDS = ("kind", "group", "point", "component", "v", "redundancy_number", "w", "tau", "mdb", "t",
                      "nabla", "sigma", "external_reliability", "observed", "computed", "status", "part",
                      "in_adjustment", "poorly_controlled")


class ObservationColumns:
    """The OBSERVATION records of a document as columns (numbers as arrays), for a
    writer that streams them (:func:`write_json`): a 180 000-observation block then
    never holds its records as Python dicts at once. ``rows(start, stop)`` makes the
    records of a slice; :func:`json_bytes` makes all of them."""

    def __init__(self, columns: list, extra: list | None):
        self.columns, self.extra = columns, extra

    def __len__(self) -> int:
        return len(self.columns[0])

    def rows(self, start: int = 0, stop: int | None = None) -> Records:
        stop = len(self) if stop is None else min(stop, len(self))
        cols = [_numbers(c[start:stop]) if isinstance(c, np.ndarray) and c.dtype.kind == "f"
                else (c[start:stop].tolist() if isinstance(c, np.ndarray) else c[start:stop]) for c in self.columns]
        return Records.from_columns(OBSERVATION_FIELDS, cols, None if self.extra is None else self.extra[start:stop])


def observation_records(result, stats=None, bmethod: BMethod = BMethod(), status=None, extra=None,
                        columns: bool = False) -> Records | ObservationColumns:
    """One OBSERVATION record per observation, in the model's order; ``extra``: per row
    the model's own fields (its presenter's ``observation_fields``). Built column by
    column from the arrays: JSON-safe as they are (:class:`Records`); with ``columns``
    the columns themselves, for the streaming writer (:class:`ObservationColumns`).
    Constraint rows (``observations.constraint``: a free network's datum conditions, a
    quaternion's unit norm) are conditions, not measurements: left out (``status`` and
    ``extra`` are per row of the model, constraint rows included)."""
    obs = result.observations
    st = stats or observation_statistics(result, bmethod)
    keep = ~np.asarray(obs.constraint, bool)
    rows = np.flatnonzero(keep)
    every = bool(keep.all())

    def sub(a):
        return a if every else (a[rows] if isinstance(a, np.ndarray) else [a[i] for i in rows])

    n = len(rows)
    active = sub(np.asarray(result.active, bool))
    r = sub(np.asarray(st.redundancy_numbers, float))
    with np.errstate(invalid="ignore"):
        poor = active & (r < POORLY_CONTROLLED)
    numbers = [result.v, st.redundancy_numbers, st.w, st.tau, st.mdb, st.t, st.nabla, st.sigma,
               st.external_reliability, obs.observed, result.computed]
    cols = ([sub(_texts(obs.kind)), sub(_texts(obs.group)), sub(_texts(obs.point)), sub(_texts(obs.component))]
            + [sub(np.asarray(a, float)) for a in numbers]
            + [sub(list(status)) if status is not None else ["active"] * n,
               sub(np.asarray(result.part_of_observation, np.int64) + 1), active, poor])
    table = ObservationColumns(cols, None if extra is None else [clean(more) for more in sub(list(extra))])
    return table if columns else table.rows()


def run_document(run_number: int, result, alpha_global: float = 0.05, eliminated=()) -> dict:
    """The RUN record of ``snoop adjust`` (one adjustment, no tests)."""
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


def final_document(model, result, presenter, bmethod: BMethod = BMethod(), status=None,
                   columns: bool = False) -> Cleaned:
    """FINAL: the clean solution, its observations and the model's own parts (JSON-safe
    as it is: :class:`Cleaned`)."""
    rec = {"sigma0": result.sigma0, "sigma0_prior": result.sigma0_prior,
           "redundancy": result.redundancy, "vtpv": result.vtpv, "iterations": result.iterations,
           "observations_count": result.n, "unknowns": result.u, "observations": None,
           "points": {}, "stations": {}}
    rec.update(presenter.model_json(model, result))
    rec = Cleaned(plain(rec))
    rec["observations"] = observation_records(result, bmethod=bmethod, status=status,
                                              extra=presenter.observation_fields(model, result), columns=columns)
    return rec


def adjust_document(case, model, result, settings: dict, presenter, variance=None, columns: bool = False) -> dict:
    """The JSON of ``snoop adjust``: one run, no eliminations (``variance``: the
    variance components, when estimated)."""
    final = final_document(model, result, presenter, BMethod(settings.get("alpha0", 0.001), settings.get("power", 0.8)),
                           columns=columns)
    if variance is not None:
        from snoop.output.variance import variance_record
        final["variance_components"] = plain(variance_record(variance))
    return clean({"schema": SCHEMA, "case": case.name, "model": case.model_type,
                  "settings": settings, "warnings": list(model.warnings),
                  "runs": [run_document(1, result, settings.get("alpha_global", 0.05))],
                  "eliminations": [], "final": final})


def elimination_record(e: Elimination, extra: dict | None = None) -> dict:
    """An ELIMINATION record (``docs/result-json.md``); ``extra``: the model's own fields
    (its presenter's ``elimination_fields``)."""
    rec = {"kind": e.kind, "group": e.group, "point": e.point, "component": e.component,
           "statistic": e.statistic, "critical": e.critical, "ratio": e.ratio, "w": e.w, "tau": e.tau,
           "redundancy_number": e.redundancy_number, "nabla": e.nabla, "mdb": e.mdb,
           "dominant_component": e.dominant_component, "action": e.action, "run": e.run,
           "ambiguous_with": e.ambiguous_with, "reinstated": e.reinstated, "reason": e.reason}
    if e.new_point is not None:
        rec["new_point"] = e.new_point
    if e.reinstated_after_run is not None:
        rec["reinstated_after_run"] = e.reinstated_after_run
    if e.hypothesis is not None:
        rec["hypothesis"] = e.hypothesis.to_dict()
    if extra:
        rec.update(extra)
    return rec


def retest_record(rt) -> dict:
    e, u = rt.elimination, rt.unit
    if u is None:
        return {"kind": e.kind, "group": e.group, "point": e.point, "component": e.component,
                "statistic": None, "critical": None, "significant": None, "nabla": None,
                "note": "not testable in the clean solution", "reinstated": rt.reinstated}
    rec = {"kind": e.kind, "group": e.group, "point": e.point, "listed_as": u.point, "component": e.component,
           "statistic": u.statistic, "critical": u.critical, "significant": bool(u.significant), "w": u.w,
           "nabla": u.nabla, "dominant_component": u.dominant, "redundancy_number": u.redundancy_number,
           "alpha": rt.alpha, "reinstated": rt.reinstated}
    if u.estimate is not None:
        rec["estimate"], rec["sigma"] = list(u.estimate), list(u.estimate_sigma)
    if rt.joint is not None:
        rec["joint"] = rt.joint
    return rec


def hypothesis_records(sr) -> list:
    """The systematic errors accommodated in the clean solution: their estimates and
    sigmas there, and their re-test."""
    retest = {id(rt.elimination): rt for rt in sr.retests}
    out = []
    for e in sr.kept_out:
        if e.hypothesis is None:
            continue
        h = e.hypothesis
        rt = retest.get(id(e))
        u = None if rt is None else rt.unit
        out.append({"type": h.type, "label": h.label, "parameters": list(h.parameters), "unit": h.unit,
                    "estimate": list(h.estimate), "sigma": list(h.sigma), "observations": h.observations,
                    "run": e.run, "statistic": None if u is None else u.statistic,
                    "critical": None if u is None else u.critical,
                    "significant": None if u is None else bool(u.significant),
                    "rivals": [r["label"] for r in h.rivals]})
    return out


def observation_status(sr) -> list:
    """"eliminated" for every observation of a unit kept out, else "active"."""
    obs = sr.final_model.observations
    keys = set()
    for e in sr.kept_out:
        e = e if e.edit is None else e.edit          # a hypothesis made as an edit: the edit's rows
        for comp in e.component:
            keys.add((e.kind, e.group, e.listed_point, comp))
    return ["eliminated" if (obs.kind[i], str(obs.group[i]), str(obs.point[i]), obs.component[i]) in keys
            else "active" for i in range(len(obs))]


def screening_document(sr, presenter, columns: bool = False) -> dict:
    """The JSON of ``snoop screen``: every run, every elimination, the re-tests, the
    clean solution. ``columns``: the observations as :class:`ObservationColumns`, for
    :func:`write_json` to stream (the document is for writing, not for reading)."""
    def elim(e):
        return elimination_record(e, presenter.elimination_fields(sr.final_model, e))

    runs = []
    for rec in sr.runs:
        runs.append({
            "run": rec.run, "observations": rec.n, "unknowns": rec.u, "redundancy": rec.redundancy,
            "sigma0": rec.sigma0, "vtpv": rec.vtpv,
            "global_test": {k: rec.global_test[k] for k in ("statistic", "critical", "passed", "alpha")},
            "alpha": rec.alpha, "tested": rec.tested, "significant": rec.significant,
            "largest": None if rec.largest is None else {**rec.largest.describe(), "statistic": rec.largest.statistic,
                                                           "critical": rec.largest.critical,
                                                           "ratio": rec.largest.ratio},
            "eliminated": [elim(e) for e in rec.eliminated],
            "refused": [{"unit": a, "reason": b} for a, b in rec.refused],
            "not_checkable": [{**u.describe(), "redundancy_number": u.redundancy_number, "mdb": u.mdb}
                              for u in rec.not_checkable],
            "waiting": rec.waiting, "reinstated": rec.reinstated, "parts": rec.parts,
            "hypotheses": rec.hypotheses})
    final = final_document(sr.final_model, sr.final_result, presenter, sr.settings.bmethod(),
                           status=observation_status(sr), columns=columns)
    final["global_test"] = plain(global_test(sr.final_result.vtpv, sr.final_result.sigma0_prior,
                                             sr.final_result.redundancy, sr.settings.alpha_global))
    final["hypotheses"] = plain(hypothesis_records(sr))
    if sr.variance_components is not None:
        from snoop.output.variance import variance_record
        final["variance_components"] = plain(variance_record(sr.variance_components))
    doc = {"schema": SCHEMA, "case": sr.case_name, "model": sr.model_type, "settings": asdict(sr.settings),
           "warnings": sr.warnings, "runs": runs,
           "eliminations": [elim(e) for e in sr.kept_out],
           "reinstated": [elim(e) for e in sr.eliminations if e.reinstated],
           "retests": [retest_record(rt) for rt in sr.retests],
           "judgements": [j.record() for j in sr.judgements],
           "final": final, "verdict": sr.verdict_record(), "exit_code": sr.exit_code}
    if sr.danish_weights is not None:
        doc["danish_weights"] = sr.danish_weights
    return clean(doc)


def batch_document(documents: list, errors: list) -> dict:
    return {"schema": BATCH_SCHEMA, "results": documents, "errors": errors}


class JsonFormat(str, Enum):
    """How ``--json`` lays out the document (``--json-format``)."""

    AUTO = "auto"            # indented up to INDENT_UP_TO observations, compact beyond
    INDENTED = "indented"    # two spaces per level
    COMPACT = "compact"      # one line


def document_observations(document: dict) -> int:
    """The observations a document lists (its final ones; a batch: all of its results)."""
    if document.get("schema") == BATCH_SCHEMA:
        return sum(document_observations(d) for d in document.get("results", []))
    return len((document.get("final") or {}).get("observations") or ())


def json_bytes(document: dict, layout: JsonFormat | str = JsonFormat.AUTO) -> bytes:
    """The bytes of ``document`` as ``--json`` writes them (orjson: numbers in the
    shortest form that reads back to the same float; the same document gives the same
    bytes, in this process, in a worker or on a cluster), with a final newline."""
    layout = JsonFormat(layout)
    if layout == JsonFormat.AUTO:
        layout = JsonFormat.INDENTED if document_observations(document) <= INDENT_UP_TO else JsonFormat.COMPACT
    indented = layout == JsonFormat.INDENTED

    # the builders' documents are clean already (no second walk); numpy values and
    # nan (null) are orjson's own
    return orjson.dumps(document, default=_plain, option=(orjson.OPT_INDENT_2 if indented else 0)
                        | orjson.OPT_APPEND_NEWLINE | orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS)


def _plain(value):
    """What orjson does not serialise itself: numpy scalars it leaves out, enums."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, ObservationColumns):
        return value.rows()
    raise TypeError(f"not JSON: {type(value).__name__}")


STREAM_ROWS = 20_000          # write_json: observation records made and written this many at a time
_PLACEHOLDER = "\x00snoop-observations\x00"


def write_json(document: dict, path, layout: JsonFormat | str = JsonFormat.AUTO) -> None:
    """Write ``document`` as :func:`json_bytes` does. A compact document whose
    observations are :class:`ObservationColumns` is streamed: the rest first, the
    records STREAM_ROWS at a time (the same bytes, without the whole in memory)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    layout = JsonFormat(layout)
    if layout == JsonFormat.AUTO:
        layout = JsonFormat.INDENTED if document_observations(document) <= INDENT_UP_TO else JsonFormat.COMPACT
    final = document.get("final") if isinstance(document.get("final"), dict) else None
    table = final.get("observations") if final is not None else None
    if layout != JsonFormat.COMPACT or not isinstance(table, ObservationColumns):
        path.write_bytes(json_bytes(document, layout))
        return
    final["observations"] = _PLACEHOLDER
    try:
        head, tail = json_bytes(document, layout).split(orjson.dumps(_PLACEHOLDER), 1)
    finally:
        final["observations"] = table
    with path.open("wb") as fh:
        fh.write(head + b"[")
        for start in range(0, len(table), STREAM_ROWS):
            fh.write((b"," if start else b"") + orjson.dumps(table.rows(start, start + STREAM_ROWS))[1:-1])
        fh.write(b"]" + tail)
