"""The manual Fehlersuche log (TOML) that ``snoop compare`` sets beside the screening.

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

Geodetic networks use Gama's element names as kinds (``distance``, ``direction``,
``height-diff``, ...), ``point`` the target, ``model`` (optional) the stand-point and
component ``l``. Point and model ids may be strings or integers. Unknown keys, missing required keys,
wrong types and runs out of order are errors: ``InputError(path, line, message)``,
one line ``file:line: message`` on the command line, exit 2.
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from snoop.data.network import NetworkKind
from snoop.errors import InputError
from snoop.io.text import read_text
from snoop.problem import unit_label

MAX_INTEGER = 10 ** 300      # a TOML integer can be larger than any float (math.isfinite would overflow)
# networks: Gama's element names, ``model`` the stand-point (from), component l (the value)
NETWORK_KINDS = tuple(k.value for k in NetworkKind if not k.constraint)
KINDS = ("model-point", "control") + NETWORK_KINDS
COMPONENTS = ("x", "y", "z", "xy", "xyz", "l")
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
        return unit_label(self.kind, self.model, self.point, self.component)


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
        return f"{unit_label(self.kind, '/'.join(self.models) or '-', self.point, self.component)}: {self.action}"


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
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_INTEGER:
        raise InputError(path, line, f"{what} must be a number, got an integer of {len(str(abs(value)))} digits")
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
    if kind in NETWORK_KINDS and "model" in item:
        return kind, _id(item["model"], path, lines.key("model", span), f"{what}: model (the stand-point)")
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
    text = read_text(path)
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
    sigma0_prior = _read_head(head, path, lines, whole)
    runs_doc = doc.get("runs")
    if not isinstance(runs_doc, list) or not runs_doc:
        raise InputError(path, None, "no [[runs]]: the log needs at least one run")
    runs = [_read_run(r, k, path, lines) for k, r in enumerate(runs_doc)]
    est_doc = doc.get("estimates", [])
    if not isinstance(est_doc, list):
        raise InputError(path, lines.key("estimates", whole), "'estimates' must be an array of tables [[estimates]]")
    estimates = [_read_estimate(e, j, len(runs), path, lines) for j, e in enumerate(est_doc)]
    return ManualLog(path=path, runs=runs, estimates=estimates, title=head.get("title", ""),
                     source=head.get("source", ""), operator=head.get("operator", ""), block=head.get("block", ""),
                     program=head.get("program", ""), sigma0_prior=sigma0_prior, units=head.get("units", "m"))


def _read_head(head, path, lines: _Lines, whole) -> float | None:
    """``[log]``, checked; its sigma0_prior (None when not given)."""
    span = lines.table("log", 0)
    if not isinstance(head, dict):
        raise InputError(path, lines.key("log", whole), "'log' must be a table [log]")
    _check_keys(head, {"title", "source", "operator", "block", "program", "sigma0_prior", "units"}, set(),
                path, lines, span, "[log]")
    for k in ("title", "source", "operator", "block", "program", "units"):
        if k in head:
            _text(head[k], path, lines.key(k, span), f"[log] {k}")
    if "sigma0_prior" in head:
        return _num(head["sigma0_prior"], path, lines.key("sigma0_prior", span), "[log] sigma0_prior", True)
    return None


def _read_run(r, k: int, path, lines: _Lines) -> ManualRun:
    """The ``k``-th ``[[runs]]`` table with its flagged items and actions."""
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
        run.flagged.append(_read_flagged(f, j, run_no, span, path, lines))
    for j, a in enumerate(_array(r, "actions", path, lines, span, what)):
        run.actions.append(_read_action(a, j, run_no, span, path, lines))
    return run


def _read_flagged(f: dict, j: int, run_no: int, span, path, lines: _Lines) -> ManualItem:
    """The ``j``-th ``[[runs.flagged]]`` of run ``run_no`` (its table at ``span``)."""
    fs = lines.table("runs.flagged", j, span)
    fw = f"run {run_no}, flagged #{j + 1}"
    _check_keys(f, {"kind", "model", "point", "component", "v", "judged", "note"}, {"point", "component"},
                path, lines, fs, fw)
    kind, model = _kind_and_model(f, path, lines, fs, fw)
    return ManualItem(
        kind=kind, model=model, point=_id(f["point"], path, lines.key("point", fs), f"{fw}: point"),
        component=_choice(f["component"], COMPONENTS, path, lines.key("component", fs), f"{fw}: component"),
        v=_num(f["v"], path, lines.key("v", fs), f"{fw}: v") if "v" in f else None,
        judged=_choice(f.get("judged", "suspect"), JUDGED, path, lines.key("judged", fs), f"{fw}: judged"),
        note=_text(f.get("note", ""), path, lines.key("note", fs), "note"), line=fs[0])


def _read_action(a: dict, j: int, run_no: int, span, path, lines: _Lines) -> ManualAction:
    """The ``j``-th ``[[runs.actions]]`` of run ``run_no`` (its table at ``span``)."""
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
    return ManualAction(
        kind=_choice(a.get("kind", "model-point"), KINDS, path, lines.key("kind", as_), f"{aw}: kind"),
        point=_id(a["point"], path, lines.key("point", as_), f"{aw}: point"),
        action=_choice(a["action"], ACTIONS, path, lines.key("action", as_), f"{aw}: action"),
        component=_choice(a.get("component", "xy"), COMPONENTS, path, lines.key("component", as_),
                          f"{aw}: component"),
        models=lists["models"], new_points=lists["new_points"],
        note=_text(a.get("note", ""), path, lines.key("note", as_), "note"), line=as_[0])


def _read_estimate(e, j: int, n_runs: int, path, lines: _Lines) -> ManualEstimate:
    """The ``j``-th ``[[estimates]]`` table (its runs between 1 and ``n_runs``)."""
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
            if isinstance(val, bool) or not isinstance(val, int) or not 1 <= val <= n_runs:
                raise InputError(path, lines.key(key, es), f"{ew}: {key} must be a run number 1..{n_runs}, "
                                                           f"got {val!r}")
            ints[key] = val
    fraction = None
    if "fraction" in e:
        fraction = _num(e["fraction"], path, lines.key("fraction", es), f"{ew}: fraction")
        if not 0 <= fraction <= 1:
            raise InputError(path, lines.key("fraction", es), f"{ew}: fraction must be between 0 and 1 "
                                                              f"(27 % is 0.27), got {fraction}")
    return ManualEstimate(
        kind=kind, model=model, point=_id(e["point"], path, lines.key("point", es), f"{ew}: point"),
        component=_choice(e["component"], ("x", "y", "z"), path, lines.key("component", es), f"{ew}: component"),
        estimate=_num(e["estimate"], path, lines.key("estimate", es), f"{ew}: estimate"),
        convention=_choice(e.get("convention", "error"), CONVENTIONS, path, lines.key("convention", es),
                           f"{ew}: convention"),
        from_run=ints.get("from_run"), exposed_in_run=ints.get("exposed_in_run"),
        residual=_num(e["residual"], path, lines.key("residual", es), f"{ew}: residual") if "residual" in e else None,
        fraction=fraction, line=es[0])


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


