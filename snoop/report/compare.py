"""Comparison of snoop's screening with a manual Fehlersuche (``snoop compare``).

The manual log (TOML)
---------------------
One file describes what an operator did by hand, run by run, the way Schneider
reports it (seed 002; ``cases/schneider/manual.toml`` is that log)::

    [log]                          # all optional, free text except sigma0_prior
    title = "..."
    source = "..."
    operator = "..."
    block = "..."                  # what the operator adjusted (may differ from the case)
    program = "PAT-M 4"
    sigma0_prior = 0.1             # expected sigma of unit weight
    units = "m"

    [[runs]]                       # one per adjustment run, in order: run = 1, 2, ...
    run = 1
    sigma0 = 2.741                 # required: SIGMA NAUGHT of the run
    check_values = [1.955, 6.033]  # optional: CHECK VALUES x, y (3 x RMS MP)
    listing = "Abb. 5/6"           # optional
    verdict = "gross errors"       # optional: "gross errors" | "clean"
    note = "..."

      [[runs.flagged]]             # what the operator saw flagged or suspicious
      kind = "model-point"         # "model-point" (default) | "control"
      model = "21"                 # required for model-point
      point = "3142"
      component = "x"              # x | y | z | xy | xyz
      v = 4.811                    # optional: the printed residual
      judged = "error"             # error | consequence | suspect (default) | accepted
      note = "..."

      [[runs.actions]]             # what the operator changed before the next run
      kind = "control"             # "control" | "model-point"
      point = "3142"
      component = "x"              # the component in error (default xy)
      action = "weight-0"          # weight-0 | detach | remove | correct
      models = ["35", "36"]        # optional (detach: the models)
      new_points = ["2000221", "1000221"]   # optional (detach: the new numbers)
      note = "..."

    [[estimates]]                  # the operator's estimates of the gross errors
    kind = "control"
    model = "35"                   # model-point only
    point = "3142"
    component = "x"                # one coordinate
    estimate = -17.976             # as the operator printed it
    convention = "residual"        # "residual": a residual / discrepancy (adjusted - observed),
                                   #   the error is -estimate; "error": the error itself
                                   #   (observed - true), e.g. a coordinate difference
    from_run = 3                   # optional: the run it was read from
    exposed_in_run = 1             # optional: the run whose residual exposed it
    residual = 4.811               # optional: that residual
    fraction = 0.27                # optional: share of the error in that residual (0..1)

Point and model ids may be strings or integers. Unknown keys, missing required keys,
wrong types and runs out of order are errors: ``InputError(path, line, message)``,
one line ``file:line: message`` on the command line, exit 2.

The comparison
--------------
Side by side per run: sigma0 and check values manual vs automatic, what each flagged
(the operator's CHV flags; snoop's CHV flags in its own listing and its significant
test units), what each eliminated. Then the items: agreements, what one found and the
other not, how snoop judged what the operator called a consequence; the error
estimates against snoop's re-test in the clean solution and the operator's fractions
against snoop's redundancy numbers; the runs needed; a one-line verdict. Items are
matched by point number (a manual action on a point matches snoop's elimination of
that point, whatever the component or model). Automatic error estimates follow the
observation-error convention: nabla = observed - true (given coordinate or
transformed model coordinate).
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rich.table import Table

from snoop.errors import InputError
from snoop.report.history import _f, _item as _auto_item

KINDS = ("model-point", "control")
COMPONENTS = ("x", "y", "z", "xy", "xyz")
JUDGED = ("error", "consequence", "suspect", "accepted")
ACTIONS = ("weight-0", "detach", "remove", "correct")
VERDICTS = ("gross errors", "clean")
CONVENTIONS = ("residual", "error")


# -- the log -------------------------------------------------------------------------
@dataclass
class ManualItem:
    kind: str
    model: str | None
    point: str
    component: str
    v: float | None = None
    judged: str = "suspect"
    note: str = ""
    line: int | None = None

    def label(self) -> str:
        return f"control {self.point} {self.component}" if self.kind == "control" else \
            f"model {self.model} {self.point} {self.component}"


@dataclass
class ManualAction:
    kind: str
    point: str
    action: str
    component: str = "xy"
    models: list = field(default_factory=list)
    new_points: list = field(default_factory=list)
    note: str = ""
    line: int | None = None

    def label(self) -> str:
        where = "control" if self.kind == "control" else "model" + (f" {'/'.join(self.models)}" if self.models else "")
        return f"{where} {self.point} {self.component}: {self.action}"


@dataclass
class ManualRun:
    run: int
    sigma0: float
    check_values: tuple | None = None
    listing: str = ""
    verdict: str = ""
    note: str = ""
    flagged: list = field(default_factory=list)
    actions: list = field(default_factory=list)
    line: int | None = None


@dataclass
class ManualEstimate:
    kind: str
    model: str | None
    point: str
    component: str
    estimate: float
    convention: str = "error"
    from_run: int | None = None
    exposed_in_run: int | None = None
    residual: float | None = None
    fraction: float | None = None
    line: int | None = None

    @property
    def error(self) -> float:
        """The estimated error, observed - true."""
        return self.estimate if self.convention == "error" else -self.estimate


@dataclass
class ManualLog:
    path: Path
    runs: list
    estimates: list
    title: str = ""
    source: str = ""
    operator: str = ""
    block: str = ""
    program: str = ""
    sigma0_prior: float | None = None
    units: str = "m"

    @property
    def eliminating_runs(self) -> int:
        return sum(1 for r in self.runs if r.actions)


class _Lines:
    """Line numbers of the array-of-tables headers and keys of a TOML text (tomllib
    gives none), for error messages."""

    def __init__(self, text: str):
        self.lines = text.splitlines()
        self.headers = []           # (line number, name)
        for i, ln in enumerate(self.lines, 1):
            m = re.match(r"\s*\[\[\s*([A-Za-z0-9_.\- ]+?)\s*\]\]", ln) or re.match(r"\s*\[\s*([A-Za-z0-9_.\- ]+?)\s*\]", ln)
            if m:
                self.headers.append((i, m.group(1).replace(" ", "")))

    def table(self, name: str, k: int, parent: tuple | None = None) -> tuple:
        """(start, end) lines of the k-th [[name]] (within the parent's range); a table
        ends at the next header that is not one of its sub-tables."""
        lo, hi = parent if parent else (1, len(self.lines) + 1)
        found = [i for i, n in self.headers if n == name and lo <= i < hi]
        if k >= len(found):          # inline tables: the parent's range
            return (lo, hi) if parent else (None, None)
        start = found[k]
        later = [i for i, n in self.headers if i > start and not n.startswith(name + ".")]
        return start, min(later + [hi])

    def key(self, key: str, span: tuple) -> int | None:
        lo, hi = span
        if lo is None:
            return None
        for i in range(lo, min(hi, len(self.lines) + 1)):
            if re.match(rf"\s*{re.escape(key)}\s*=", self.lines[i - 1]):
                return i
        return lo


def _id(value, path, line, what) -> str:
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise InputError(path, line, f"{what} must be a string or an integer, got {value!r}")
    text = str(value).strip()
    if not text:
        raise InputError(path, line, f"{what} is empty")
    return text


def _num(value, path, line, what, positive=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(path, line, f"{what} must be a number, got {value!r}")
    if positive and value <= 0:
        raise InputError(path, line, f"{what} must be positive, got {value!r}")
    return float(value)


def _choice(value, choices, path, line, what) -> str:
    if value not in choices:
        raise InputError(path, line, f"{what} must be one of {', '.join(choices)}, got {value!r}")
    return value


def _kind_and_model(item: dict, path, lines, span, what: str):
    """The item's kind (default model-point) and, for a model point, its model id."""
    kind = _choice(item.get("kind", "model-point"), KINDS, path, lines.key("kind", span), f"{what}: kind")
    if kind != "model-point":
        return kind, None
    if "model" not in item:
        raise InputError(path, span[0], f"{what}: a model point needs 'model'")
    return kind, _id(item["model"], path, lines.key("model", span), f"{what}: model")


def _check_keys(table: dict, allowed: set, required: set, path, lines: _Lines, span, what: str):
    for k in table:
        if k not in allowed:
            raise InputError(path, lines.key(k, span), f"{what}: unknown key '{k}' (known: {', '.join(sorted(allowed))})")
    for k in sorted(required):
        if k not in table:
            raise InputError(path, span[0], f"{what}: missing '{k}'")


def _text(value, path, line, what) -> str:
    if not isinstance(value, str):
        raise InputError(path, line, f"{what} must be a string, got {value!r}")
    return value


def read_manual_log(path) -> ManualLog:
    """Read and check a manual log; raises InputError(path, line, message)."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, None, "manual log not found")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(path, None, f"not UTF-8 text ({exc.reason})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+)", str(exc))
        raise InputError(path, int(m.group(1)) if m else getattr(exc, "lineno", None),
                         f"TOML: {str(exc).split(' (at line')[0]}") from None
    lines = _Lines(text)
    whole = (1, len(lines.lines) + 1)
    for k in doc:
        if k not in ("log", "runs", "estimates"):
            raise InputError(path, lines.key(k, whole) if not isinstance(doc[k], dict) else
                             next((i for i, n in lines.headers if n == k), None),
                             f"unknown table or key '{k}' (known: log, runs, estimates)")
    head = doc.get("log", {})
    span = lines.table("log", 0)
    if not isinstance(head, dict):
        raise InputError(path, lines.key("log", whole), "'log' must be a table [log]")
    _check_keys(head, {"title", "source", "operator", "block", "program", "sigma0_prior", "units"}, set(),
                path, lines, span, "[log]")
    for k in ("title", "source", "operator", "block", "program", "units"):
        if k in head:
            _text(head[k], path, lines.key(k, span), f"[log] {k}")
    sigma0_prior = None
    if "sigma0_prior" in head:
        sigma0_prior = _num(head["sigma0_prior"], path, lines.key("sigma0_prior", span), "[log] sigma0_prior", True)
    runs_doc = doc.get("runs")
    if not isinstance(runs_doc, list) or not runs_doc:
        raise InputError(path, None, "no [[runs]]: the log needs at least one run")
    runs = []
    for k, r in enumerate(runs_doc):
        span = lines.table("runs", k)
        what = f"[[runs]] #{k + 1}"
        if not isinstance(r, dict):
            raise InputError(path, span[0], f"{what} must be a table")
        _check_keys(r, {"run", "sigma0", "check_values", "listing", "verdict", "note", "flagged", "actions"},
                    {"run", "sigma0"}, path, lines, span, what)
        run_no = r["run"]
        if isinstance(run_no, bool) or not isinstance(run_no, int):
            raise InputError(path, lines.key("run", span), f"{what}: run must be an integer, got {run_no!r}")
        if run_no != k + 1:
            raise InputError(path, lines.key("run", span), f"{what}: runs must be numbered 1, 2, ... in order, "
                                                            f"got run = {run_no}")
        sigma0 = _num(r["sigma0"], path, lines.key("sigma0", span), f"run {run_no}: sigma0", True)
        check = None
        if "check_values" in r:
            cv = r["check_values"]
            ln = lines.key("check_values", span)
            if not isinstance(cv, list) or len(cv) not in (2, 3):
                raise InputError(path, ln, f"run {run_no}: check_values must be a list [x, y] (or [x, y, z])")
            check = tuple(_num(c, path, ln, f"run {run_no}: check value", True) for c in cv)
        verdict = ""
        if "verdict" in r:
            verdict = _choice(r["verdict"], VERDICTS, path, lines.key("verdict", span), f"run {run_no}: verdict")
        run = ManualRun(run=run_no, sigma0=sigma0, check_values=check,
                        listing=_text(r.get("listing", ""), path, lines.key("listing", span), "listing"),
                        verdict=verdict, note=_text(r.get("note", ""), path, lines.key("note", span), "note"),
                        line=span[0])
        for j, f in enumerate(_array(r, "flagged", path, lines, span, what)):
            fs = lines.table("runs.flagged", j, span)
            fw = f"run {run_no}, flagged #{j + 1}"
            _check_keys(f, {"kind", "model", "point", "component", "v", "judged", "note"}, {"point", "component"},
                        path, lines, fs, fw)
            kind, model = _kind_and_model(f, path, lines, fs, fw)
            run.flagged.append(ManualItem(
                kind=kind, model=model, point=_id(f["point"], path, lines.key("point", fs), f"{fw}: point"),
                component=_choice(f["component"], COMPONENTS, path, lines.key("component", fs), f"{fw}: component"),
                v=_num(f["v"], path, lines.key("v", fs), f"{fw}: v") if "v" in f else None,
                judged=_choice(f.get("judged", "suspect"), JUDGED, path, lines.key("judged", fs), f"{fw}: judged"),
                note=_text(f.get("note", ""), path, lines.key("note", fs), "note"), line=fs[0]))
        for j, a in enumerate(_array(r, "actions", path, lines, span, what)):
            as_ = lines.table("runs.actions", j, span)
            aw = f"run {run_no}, action #{j + 1}"
            _check_keys(a, {"kind", "point", "component", "action", "models", "new_points", "note"},
                        {"point", "action"}, path, lines, as_, aw)
            lists = {}
            for key in ("models", "new_points"):
                val = a.get(key, [])
                if not isinstance(val, list):
                    raise InputError(path, lines.key(key, as_), f"{aw}: {key} must be a list")
                lists[key] = [_id(x, path, lines.key(key, as_), f"{aw}: {key}") for x in val]
            run.actions.append(ManualAction(
                kind=_choice(a.get("kind", "model-point"), KINDS, path, lines.key("kind", as_), f"{aw}: kind"),
                point=_id(a["point"], path, lines.key("point", as_), f"{aw}: point"),
                action=_choice(a["action"], ACTIONS, path, lines.key("action", as_), f"{aw}: action"),
                component=_choice(a.get("component", "xy"), COMPONENTS, path, lines.key("component", as_),
                                  f"{aw}: component"),
                models=lists["models"], new_points=lists["new_points"],
                note=_text(a.get("note", ""), path, lines.key("note", as_), "note"), line=as_[0]))
        runs.append(run)
    estimates = []
    est_doc = doc.get("estimates", [])
    if not isinstance(est_doc, list):
        raise InputError(path, lines.key("estimates", whole), "'estimates' must be an array of tables [[estimates]]")
    for j, e in enumerate(est_doc):
        es = lines.table("estimates", j)
        ew = f"[[estimates]] #{j + 1}"
        if not isinstance(e, dict):
            raise InputError(path, es[0], f"{ew} must be a table")
        _check_keys(e, {"kind", "model", "point", "component", "estimate", "convention", "from_run",
                        "exposed_in_run", "residual", "fraction"}, {"point", "component", "estimate"},
                    path, lines, es, ew)
        kind, model = _kind_and_model(e, path, lines, es, ew)
        ints = {}
        for key in ("from_run", "exposed_in_run"):
            if key in e:
                val = e[key]
                if isinstance(val, bool) or not isinstance(val, int) or not 1 <= val <= len(runs):
                    raise InputError(path, lines.key(key, es), f"{ew}: {key} must be a run number 1..{len(runs)}, "
                                                               f"got {val!r}")
                ints[key] = val
        fraction = None
        if "fraction" in e:
            fraction = _num(e["fraction"], path, lines.key("fraction", es), f"{ew}: fraction")
            if not 0 <= fraction <= 1:
                raise InputError(path, lines.key("fraction", es), f"{ew}: fraction must be between 0 and 1 "
                                                                  f"(27 % is 0.27), got {fraction}")
        estimates.append(ManualEstimate(
            kind=kind, model=model, point=_id(e["point"], path, lines.key("point", es), f"{ew}: point"),
            component=_choice(e["component"], ("x", "y", "z"), path, lines.key("component", es), f"{ew}: component"),
            estimate=_num(e["estimate"], path, lines.key("estimate", es), f"{ew}: estimate"),
            convention=_choice(e.get("convention", "error"), CONVENTIONS, path, lines.key("convention", es),
                               f"{ew}: convention"),
            from_run=ints.get("from_run"), exposed_in_run=ints.get("exposed_in_run"),
            residual=_num(e["residual"], path, lines.key("residual", es), f"{ew}: residual") if "residual" in e else None,
            fraction=fraction, line=es[0]))
    return ManualLog(path=path, runs=runs, estimates=estimates, title=head.get("title", ""),
                     source=head.get("source", ""), operator=head.get("operator", ""), block=head.get("block", ""),
                     program=head.get("program", ""), sigma0_prior=sigma0_prior, units=head.get("units", "m"))


def _array(table, key, path, lines, span, what) -> list:
    val = table.get(key, [])
    if not isinstance(val, list) or not all(isinstance(x, dict) for x in val):
        raise InputError(path, lines.key(key, span), f"{what}: '{key}' must be an array of tables [[runs.{key}]]")
    return val


def find_manual_log(case_path) -> Path | None:
    """``manual.toml`` in the case directory or its parent (cases/schneider/completed ->
    cases/schneider/manual.toml), or None."""
    p = Path(case_path)
    d = p if p.is_dir() else p.parent
    for cand in (d / "manual.toml", d.parent / "manual.toml"):
        if cand.exists():
            return cand
    return None


# -- the comparison ----------------------------------------------------------------
def _find_obs(result, kind, group, point, comp):
    obs = result.observations
    for i in range(len(obs)):
        if obs.kind[i] == kind and str(obs.point[i]) == point and obs.component[i] == comp and \
                (kind == "control" or group is None or str(obs.group[i]) == group):
            return i
    return None


def pair_runs(sr, log: ManualLog) -> dict:
    """Manual run index -> index of snoop's equivalent run: the one made with the same
    points eliminated before it (snoop eliminates one point per run, the operator
    several); without such a run, the run of the same number when it is not taken."""
    manual_state, out, done = set(), {}, set()
    auto_states = []
    for j, rec in enumerate(sr.runs):
        auto_states.append({e["point"] for e in sr.eliminations if e["run"] < rec.run and not
                            (e.get("reinstated") and e.get("reinstated_after_run", 0) < rec.run)})
    for k, run in enumerate(log.runs):
        j = next((j for j, st in enumerate(auto_states) if st == manual_state and j not in done), None)
        if j is None and k < len(sr.runs) and k not in done:
            j = k
        out[k] = j
        if j is not None:
            done.add(j)
        manual_state = manual_state | {a.point for a in run.actions}
    return out


@dataclass
class Comparison:
    case_name: str
    log: ManualLog
    runs: list            # per run dicts: manual / auto side by side
    items: list           # per point: manual action, auto elimination, status
    flagged: list         # the operator's flags against snoop's tests of the same run
    estimates: list
    agree: list
    manual_only: list
    auto_only: list
    runs_needed: dict
    verdict: str
    notes: list


def compare(sr, log: ManualLog) -> Comparison:
    """Compare a ScreeningResult with a manual log (see the module doc)."""
    from snoop.report.patm import is_planar, listing_rows, patm_statistics
    from snoop.statistics import observation_statistics
    from snoop.strategy import test_all

    from snoop.report.patm import ensure_runs
    sr = ensure_runs(sr)
    bm = sr.settings.bmethod()
    auto_runs = []
    unit_tests_of_run = []
    for rec in sr.runs:
        units, alpha = test_all(rec.model, rec.result, sr.settings)
        unit_tests_of_run.append(units)
        sig = sorted([u for u in units if u.active and u.significant], key=lambda u: -u.ratio)
        chv, check = [], None
        if is_planar(rec.model):
            st = patm_statistics(rec.model, rec.result)
            check = st.check_values
            for r in listing_rows(rec.model, rec.result, check):
                if r.section == "model" and any(ch.isdigit() for ch in r.flag):
                    comps = "".join(c for c, ch in zip("xy", r.flag) if ch.isdigit())
                    chv.append(f"model {r.model} {r.point} {comps}")
        auto_runs.append({"run": rec.run, "sigma0": rec.sigma0, "check_values": check, "chv": chv,
                          "significant": [f"{u.label()} ({u.ratio:.1f})" for u in sig],
                          "eliminated": [_auto_item(e) + f" {e['action']}" for e in rec.eliminated],
                          "reinstated": list(getattr(rec, "reinstated", [])),
                          "global_test_passed": rec.global_test["passed"]})
    pairing = pair_runs(sr, log)
    runs = []
    for j, a in enumerate(auto_runs):
        m = next((log.runs[k] for k, jj in pairing.items() if jj == j), None)
        runs.append({"manual": m, "auto": a})
    for k, m in enumerate(log.runs):
        if pairing.get(k) is None:
            runs.append({"manual": m, "auto": None})

    # items: what each eliminated, matched by point number
    manual_pts = {}
    for r in log.runs:
        for act in r.actions:
            manual_pts.setdefault(act.point, (r.run, act))
    auto_pts = {}
    for e in sr.eliminations:
        auto_pts.setdefault(e["point"], e)
    items = []
    agree, manual_only, auto_only = [], [], []
    for p in list(manual_pts) + [p for p in auto_pts if p not in manual_pts]:
        m = manual_pts.get(p)
        e = auto_pts.get(p)
        kept = e is not None and not e.get("reinstated")
        if m and kept:
            status = "both"
            agree.append(p)
        elif m:
            status = "manual only" + (" (snoop eliminated it, then put it back)" if e else "")
            manual_only.append(p)
        else:
            status = "snoop only" if kept else "snoop: eliminated, then put back"
            if kept:
                auto_only.append(p)
        items.append({"point": p, "manual": None if m is None else f"run {m[0]}: {m[1].label()}",
                      "auto": None if e is None else f"run {e['run']}: {_auto_item(e)} {e['action']}"
                      + (" (put back)" if e.get("reinstated") else ""),
                      "auto_statistic": None if e is None else e["statistic"],
                      "auto_critical": None if e is None else e["critical"], "status": status})

    # the operator's flags, against snoop's tests in the run of the same number
    flagged = []
    for k, r in enumerate(log.runs):
        j = pairing.get(k)
        if j is None:
            continue
        rec = sr.runs[j]
        st = observation_statistics(rec.result, bm)
        for it in r.flagged:
            i = _find_obs(rec.result, it.kind, it.model, it.point, it.component[0])
            unit = None
            for u in unit_tests_of_run[j]:
                if i is not None and i in u.all_members:
                    unit = u
                    break
            e = auto_pts.get(it.point)
            eliminated = e is not None and not e.get("reinstated")
            agrees = (it.judged == "error") == eliminated
            if eliminated:
                outcome = f"eliminated in run {e['run']}"
            elif unit is not None and not unit.checkable:
                outcome = "kept: not checkable (redundancy number too small)"
                agrees = None
            else:
                outcome = "kept (not a gross error)"
            flagged.append({"run": r.run, "auto_run": rec.run, "item": it.label(), "manual_v": it.v, "judged": it.judged,
                            "auto_v": None if i is None else float(rec.result.v[i]),
                            "auto_w": None if i is None else float(st.w[i]),
                            "unit": None if unit is None else ("not checkable" if not unit.checkable else
                                                               f"{unit.statistic:.2f}/{unit.critical:.2f}"
                                                               + (" significant" if unit.significant else "")),
                            "outcome": outcome, "agrees": agrees})

    # error estimates and fractions
    final = sr.runs[-1].result
    st_final = observation_statistics(final, bm)
    estimates = []
    for est in log.estimates:
        e = auto_pts.get(est.point)
        row = {"item": f"{'control' if est.kind == 'control' else 'model ' + str(est.model)} {est.point} "
                       f"{est.component}", "manual_error": est.error, "manual_printed": est.estimate,
               "manual_fraction": est.fraction, "auto_error": None, "difference": None, "auto_r_clean": None,
               "auto_r_run": None, "auto_fraction": None, "auto_run": None, "auto_item": None}
        if e is not None:
            group = e["group"] if e["kind"] != "control" else None
            comp = est.component if est.component in e["component"] else e["dominant_component"]
            i = _find_obs(final, e["kind"], group, e.get("new_point") or e["point"], comp)
            if i is not None:
                row["auto_error"] = float(st_final.nabla[i])
                row["auto_r_clean"] = float(st_final.redundancy_numbers[i])
                row["difference"] = row["auto_error"] - est.error
            rec = sr.runs[e["run"] - 1]
            j = _find_obs(rec.result, e["kind"], group, e["point"], comp)
            if j is not None:
                row["auto_r_run"] = float(rec.result.redundancy_numbers[j])
                if row["auto_error"]:
                    row["auto_fraction"] = abs(float(rec.result.v[j])) / abs(row["auto_error"])
            row["auto_run"] = e["run"]
            row["auto_item"] = _auto_item(e)
        estimates.append(row)

    n_elim = len(sr.kept_out)
    elim_runs = sum(1 for rec in sr.runs if rec.eliminated)
    extra = len(sr.runs) - elim_runs
    runs_needed = {"manual": len(log.runs), "manual_eliminating": log.eliminating_runs,
                   "auto": len(sr.runs), "auto_eliminating": elim_runs, "auto_eliminations": n_elim,
                   "text_manual": f"{len(log.runs)} runs ({log.eliminating_runs} with changes"
                                  f"{', the last clean' if log.runs[-1].verdict == 'clean' else ''})",
                   "text_auto": f"{n_elim} elimination(s) in {elim_runs} run(s) + "
                                + ("final" if extra == 1 else f"{extra} more (final, re-tests)")
                                + f" = {len(sr.runs)} runs"}
    diffs = [abs(r["difference"]) for r in estimates if r["difference"] is not None]
    if not manual_only and not auto_only:
        verdict = (f"agreement: snoop and the operator eliminate the same {len(agree)} point(s) "
                   f"({', '.join(agree) or 'none'})")
    else:
        verdict = (f"disagreement: both {', '.join(agree) or 'none'}; only the operator "
                   f"{', '.join(manual_only) or 'none'}; only snoop {', '.join(auto_only) or 'none'}")
    if diffs:
        verdict += f"; error estimates within {max(diffs):.2f} {log.units}"
    verdict += (f"; runs: snoop {len(sr.runs)} ({n_elim} eliminations in {elim_runs} runs + final), "
                f"manual {len(log.runs)}")
    notes = []
    if log.block:
        notes.append(f"the manual runs were made on {log.block}; snoop screened case '{sr.case_name}' "
                     f"({getattr(sr.initial_case, 'description', '')}): sigma0 and residuals differ by "
                     f"that much")
    if any(j != k for k, j in pairing.items()):
        notes.append("snoop eliminates one point per run (strategy iterative), the operator several: each "
                     "manual run is compared with snoop's run made with the same points eliminated")
    return Comparison(case_name=sr.case_name, log=log, runs=runs, items=items, flagged=flagged,
                      estimates=estimates, agree=agree, manual_only=manual_only, auto_only=auto_only,
                      runs_needed=runs_needed, verdict=verdict, notes=notes)


# -- tables (rendered as rich, Markdown or HTML) -------------------------------------
@dataclass
class Tab:
    title: str
    headers: list
    rows: list            # lists of str


def comparison_tables(c: Comparison) -> list:
    t_runs = Tab("per run: manual (operator) and automatic (snoop); a manual run is set beside snoop's run "
                 "made with the same points eliminated",
                 ["run manual / snoop", "sigma0 manual", "sigma0 snoop", "check values manual", "check values snoop",
                  "flagged manual", "flagged snoop (CHV / significant tests)", "done manual", "done snoop"], [])
    for r in c.runs:
        m, a = r["manual"], r["auto"]
        t_runs.rows.append([
            f"{'-' if m is None else m.run} / {'-' if a is None else a['run']}",
            "-" if m is None else _f(m.sigma0),
            "-" if a is None else _f(a["sigma0"]),
            "-" if m is None or not m.check_values else " / ".join(_f(x) for x in m.check_values),
            "-" if a is None or not a["check_values"] else " / ".join(_f(x) for x in a["check_values"]),
            "-" if m is None else ("; ".join(f"{it.label()} ({it.judged})" for it in m.flagged) or "none"),
            "-" if a is None else ("CHV: " + (", ".join(a["chv"]) or "none") + " | tests: "
                                   + (", ".join(a["significant"][:4]) or "none")
                                   + (f" and {len(a['significant']) - 4} more" if len(a["significant"]) > 4 else "")),
            "-" if m is None else ("; ".join(act.label() for act in m.actions) or (m.verdict or "nothing")),
            "-" if a is None else ("; ".join(a["eliminated"] + [f"put back {x}" for x in a["reinstated"]])
                                   or ("clean" if a["global_test_passed"] else "nothing eliminated")),
        ])
    t_items = Tab("eliminated points", ["point", "manual", "snoop", "snoop statistic / critical", "result"],
                  [[it["point"], it["manual"] or "-", it["auto"] or "-",
                    "-" if it["auto_statistic"] is None else f"{it['auto_statistic']:.2f} / {it['auto_critical']:.2f}",
                    it["status"]] for it in c.items])
    t_flag = Tab("the operator's flags and snoop's tests in the equivalent run",
                 ["run manual / snoop", "observation", "v manual", "judged", "v snoop", "w snoop", "snoop unit test", "snoop outcome",
                  "agree"],
                 [[f"{f['run']} / {f['auto_run']}", f["item"], _f(f["manual_v"]), f["judged"], _f(f["auto_v"]), _f(f["auto_w"], 1),
                   f["unit"] or "-", f["outcome"], "n/a" if f["agrees"] is None else "yes" if f["agrees"] else "NO"]
                  for f in c.flagged])
    t_est = Tab(f"error estimates ({c.log.units}, error = observed - true) and the share in the residual",
                ["observation", "manual", "snoop (clean re-test)", "difference", "manual fraction",
                 "snoop |v|/|error|", "snoop r (run)", "snoop r (clean)"],
                [[e["item"], _f(e["manual_error"]), _f(e["auto_error"]), _f(e["difference"]),
                  "-" if e["manual_fraction"] is None else f"{100 * e['manual_fraction']:.0f} %",
                  "-" if e["auto_fraction"] is None else f"{100 * e['auto_fraction']:.0f} %",
                  "-" if e["auto_r_run"] is None else f"{100 * e['auto_r_run']:.0f} % (run {e['auto_run']})",
                  "-" if e["auto_r_clean"] is None else f"{100 * e['auto_r_clean']:.0f} %"]
                 for e in c.estimates])
    rn = c.runs_needed
    t_runs_needed = Tab("runs needed", ["", "manual", "snoop"],
                        [["adjustment runs", str(rn["manual"]), str(rn["auto"])],
                         ["runs with eliminations", str(rn["manual_eliminating"]), str(rn["auto_eliminating"])],
                         ["summary", rn["text_manual"], rn["text_auto"]]])
    return [t_runs, t_items, t_flag, t_est, t_runs_needed]


def to_rich(tab: Tab) -> Table:
    t = Table(title=tab.title)
    for h in tab.headers:
        t.add_column(h)
    for row in tab.rows:
        t.add_row(*row)
    return t


def print_comparison(c: Comparison, console) -> None:
    head = c.log.title or str(c.log.path)
    console.print(f"[bold]comparison with the manual Fehlersuche[/bold]: {head}", highlight=False)
    for note in c.notes:
        console.print(f"[yellow]note:[/yellow] {note}", highlight=False)
    for tab in comparison_tables(c):
        console.print(to_rich(tab))
    console.print(f"[bold]verdict:[/bold] {c.verdict}", highlight=False)
