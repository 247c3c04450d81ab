"""The PAT-M 4 listing of one adjustment run (seed 002, Abb. 3 to 10), and the modern
per-observation listing beside it.

PAT-M listing (planar block only), laid out as the paper prints it::

    STATISTICS                        n-fold point counts, observations, unknowns,
                                      redundancy, RMS MP / RMS CH / RMS CP per weight
                                      group with NRES, SIGMA NAUGHT       (Abb. 4)
    TRANSFORMED PHOTOGRAMMETRIC MODEL COORDINATES    RESIDUALS IN M
    AFTER THE LAST ITERATION STEP IN M
    CHECK VALUES FOR THE RESIDUALS                   3 x RMS MP X, 3 x RMS MP Y
    POINT NUMBER  X  Y  CODE  VX  VY  CHV
    MODEL NUMBER 11  ...                             models in the file's order,
                                                     points by number
    CONTROL POINT COORDINATES IN M ... MM.           given X Y, residuals, weight group

Numbers are the adjustment's (the JSON's): X Y are the transformed model coordinates
(``PlanarBlockModel.transformed``), VX VY the residuals v with adjusted = transformed + v,
RMS MP X = sqrt([vx vx] / NRES X) over the model points taking part in the adjustment,
CHECK VALUES = 3 x RMS MP. Control rows: given coordinates, v = adjusted - given; for a
point of weight group 2 (weight 0) the printed v is the discrepancy between the given
coordinates and the point as the models alone place it (PAT-M's meaning). Single points
(SP) and detached tie measurements (renumbered, e.g. 1000221) are transformed and listed
without residuals. snoop additions, not in PAT-M: a component eliminated on its own is
listed without its residual and with ``-`` in CHV; a control point with only one
component at weight 0 shows ``2x`` or ``2y`` in the MM. column.

CHV rule. One character per coordinate: ``.`` when |v| < check value; otherwise a
digit that grows with the order of magnitude of the exceedance ("je nach
Größenordnung des Überschreitens", the paper gives no formula)::

    digit = min(9, 1 + floor(log3(|v| / check value)))

so 1 for 1 <= |v|/check < 3, 2 up to 9 times, 3 up to 27 times, ..., 9 from 3^8 = 6561
times. Every flag printed in the paper's listings is ``1``, for ratios between 1.0 and
2.46 (3142 x in run 1): the rule reproduces all of them (tests/test_report.py). Single
points print ``..`` as in the paper.

Modern listing: per observation v, r, w, tau, nabla, MDB and a flag (``w!`` the w test
rejects at the run's per-test level, ``r<`` not checkable, ``wt0`` weight 0 / eliminated:
v is then the leave-one-out discrepancy, ``ELIM`` eliminated after this run); in the
model's order or worst |w| first.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from snoop.data.planar import PlanarKind
from snoop.output.format import display_scale_of
from snoop.output.format import fmt as _f
from snoop.statistics import POORLY_CONTROLLED, BMethod, normal_critical, observation_statistics

CHV_BASE = 3.0


# -- CHV and number formats -------------------------------------------------------
def chv_char(v, check) -> str:
    """One CHV character: '.' below the check value, else 1-9 (see the module doc)."""
    if v is None or check is None or not np.isfinite(v) or not np.isfinite(check):
        return "."
    if check <= 0:
        return "." if v == 0 else "9"
    ratio = abs(v) / check
    if ratio < 1.0:
        return "."
    return str(min(9, 1 + int(math.floor(math.log(ratio) / math.log(CHV_BASE) + 1e-12))))


def chv_flag(vx, vy, cx, cy) -> str:
    """The two-character CHV column (x then y)."""
    return chv_char(vx, cx) + chv_char(vy, cy)


def patm_number(v, decimals: int = 3) -> str:
    """PAT-M's way: no leading zero (.306, -.917), zero as 0.000."""
    if v is None or not np.isfinite(v):
        return ""
    text = f"{v:.{decimals}f}"
    if float(text) == 0.0:
        return f"{0:.{decimals}f}"
    if text.startswith("0."):
        return text[1:]
    if text.startswith("-0."):
        return "-" + text[2:]
    return text


def point_sort_key(point: str):
    """Point numbers in numeric order, non-numeric ids after them."""
    p = str(point)
    return (0, int(p), "") if re.fullmatch(r"\d+", p) else (1, 0, p)


# -- rows --------------------------------------------------------------------------
@dataclass
class ListingRow:
    section: str            # "model" | "control"
    model: str              # model id ("" for control rows)
    point: str
    X: float
    Y: float
    code: str
    vx: float | None        # None: no residual (single point, detached, eliminated component)
    vy: float | None
    flag: str               # CHV for model rows, weight group (MM.) for control rows
    measurement: int = -1   # index into case.measurements (model rows)


@dataclass
class PatmStatistics:
    nfold: dict             # n -> number of points measured in n models
    block_points: int
    observations: int
    unknowns: int
    redundancy: int
    rms: dict               # (group, comp) -> (rms, nres); groups "MP", "CH", "CP1", "CP2"
    sigma0: float
    check_values: tuple     # (cx, cy) = 3 x RMS MP
    parts: int


def _rms(values) -> tuple[float, int]:
    values = np.asarray(values, float)
    if len(values) == 0:
        return 0.0, 0
    return float(np.sqrt(np.mean(values ** 2))), int(len(values))


def patm_statistics(model, result) -> PatmStatistics:
    """The STATISTICS block (Abb. 4) of one run of the planar block."""
    case = model.base_model.case
    obs = result.observations
    active = result.active
    mp = (obs.kind == PlanarKind.MODEL_POINT) & active
    control_points = set(model.base_model.control)
    in_control = np.array([p in control_points for p in obs.point], bool)
    ctl = obs.kind == PlanarKind.CONTROL
    rms = {}
    for comp in ("x", "y"):
        c = obs.component == comp
        rms[("MP", comp)] = _rms(result.v[mp & c])
        rms[("CH", comp)] = _rms(result.v[mp & c & in_control])
        rms[("CP1", comp)] = _rms(result.v[ctl & c & active])
        rms[("CP2", comp)] = _rms(result.v[ctl & c & ~active])
    models_of = {}
    for m in case.measurements:
        models_of.setdefault(m.point, set()).add(m.model)
    nfold = {}
    for p, ms in models_of.items():
        nfold[len(ms)] = nfold.get(len(ms), 0) + 1
    cx, cy = 3 * rms[("MP", "x")][0], 3 * rms[("MP", "y")][0]
    return PatmStatistics(nfold=dict(sorted(nfold.items())), block_points=len(models_of),
                          observations=int(result.n), unknowns=int(result.u),
                          redundancy=int(result.redundancy), rms=rms, sigma0=float(result.sigma0),
                          check_values=(cx, cy), parts=len(result.parts))


def _code(model, m, single: bool) -> str:
    if single:
        return "SP 1"
    if m.code:
        return m.code
    n = len(model.base_model.models_of_point.get(m.observes, [m.model]))
    return f"{'HO' if m.observes in model.base_model.control else 'TP'} {n}"


def listing_rows(model, result, check_values=None) -> list:
    """Model rows (models in file order, points by number) then control rows."""
    case = model.base_model.case
    if check_values is None:
        check_values = patm_statistics(model, result).check_values
    cx, cy = check_values
    xy = model.base_model.transformed(result.x)
    by_model = {mid: [] for mid in model.base_model.model_ids}
    for k, m in enumerate(case.measurements):
        by_model[m.model].append(k)
    # a tie left with one measurement after its partner was detached is a single point
    # now, as PAT-M lists it (its residuals are zero, r = 0)
    attached = {}
    for k, m in enumerate(case.measurements):
        if model.base_model.observation_of_measurement[k][0] >= 0 and not m.original_point:
            attached[m.point] = attached.get(m.point, 0) + 1
    rows = []
    for mid in model.base_model.model_ids:
        for k in sorted(by_model[mid], key=lambda k: point_sort_key(case.measurements[k].point)):
            m = case.measurements[k]
            ix, iy = model.base_model.observation_of_measurement[k]
            single = ix < 0 or bool(m.original_point) or (attached.get(m.point, 0) == 1
                                                          and m.point not in model.base_model.control)
            X, Y = float(xy[k, 0]), float(xy[k, 1])
            if single:
                rows.append(ListingRow("model", mid, m.point, X, Y, _code(model, m, True), None, None, "..", k))
                continue
            vals, flag = [], ""
            for i, check in ((ix, cx), (iy, cy)):
                if result.active[i]:
                    v = float(result.v[i])
                    vals.append(v)
                    flag += chv_char(v, check)
                else:
                    vals.append(None)
                    flag += "-"
            rows.append(ListingRow("model", mid, m.point, X, Y, _code(model, m, False), vals[0], vals[1], flag, k))
    codes = {}
    for m in case.measurements:
        if m.code.startswith("HO"):
            codes.setdefault(m.observes, m.code)
    for p in sorted(model.base_model.observation_of_control, key=point_sort_key):
        c = model.base_model.control[p]
        ix, iy = model.base_model.observation_of_control[p]
        code = codes.get(p) or f"HO {len(model.base_model.models_of_point.get(p, []))}"
        act_x, act_y = bool(result.active[ix]), bool(result.active[iy])
        group = "1" if act_x and act_y else "2" if not (act_x or act_y) else ("2y" if act_x else "2x")
        rows.append(ListingRow("control", "", p, float(c.X), float(c.Y), code,
                               float(result.v[ix]), float(result.v[iy]), group))
    return rows


# -- text ------------------------------------------------------------------------
W_POINT, W_XY, W_CODE, W_V = 12, 14, 7, 10
_LEFT = W_POINT + 2 * W_XY + W_CODE


def _row_text(r: ListingRow) -> str:
    return (f"{r.point:>{W_POINT}}{r.X:>{W_XY}.3f}{r.Y:>{W_XY}.3f}  {r.code:<{W_CODE - 2}}"
            f"{patm_number(r.vx):>{W_V}}{patm_number(r.vy):>{W_V}}    {r.flag}").rstrip()


def statistics_text(st: PatmStatistics) -> str:
    lines = ["STATISTICS", ""]
    for n, count in st.nfold.items():
        lines.append(f" {n:>2}-FOLD POINTS = {count:>5}")
    lines.append(f" NUMBER OF BLOCK POINTS = {st.block_points:>5}")
    lines += ["",
              f" OBSERVATIONS FOR HORIZONTAL BLOCK = {st.observations:>6}",
              f" UNKNOWN FOR HORIZONTAL BLOCK      = {st.unknowns:>6}",
              f" REDUNDANCY FOR HORIZONTAL BLOCK   = {st.redundancy:>6}",
              "", " ROOT MEAN SQUARE VALUES OF THE RESIDUALS IN M", ""]
    for title, key, name in (("MODEL POINTS", "MP", "MP"), ("CONTROL POINTS IN THE MODEL", "CH", "CH"),
                             ("CONTROL POINTS WITH W.M. 1", "CP1", "CP"),
                             ("CONTROL POINTS WITH W.M. 2", "CP2", "CP")):
        lines.append(f" {title}")
        for comp in ("x", "y"):
            value, nres = st.rms[(key, comp)]
            lines.append(f"   RMS {name} {comp.upper()} = {patm_number(value):>8}   NRES {comp.upper()} = {nres:>5}")
        lines.append("")
    lines += [" SIGMA NAUGHT IN M", "",
              f" SIGMA NAUGHT FOR HORIZONTAL BLOCK = {patm_number(st.sigma0)}"]
    if st.parts > 1:
        lines += ["", f" (snoop: the block falls into {st.parts} unconnected parts, each adjusted on its own)"]
    return "\n".join(lines)


def patm_listing(model, result, title: str | None = None) -> str:
    """The whole PAT-M 4 listing of one run as plain text."""
    st = patm_statistics(model, result)
    return patm_text(st, listing_rows(model, result, st.check_values), title)


def patm_text(st: PatmStatistics, rows: list, title: str | None = None) -> str:
    """The PAT-M 4 listing from its statistics block and rows."""
    cx, cy = st.check_values
    out = []
    if title:
        out += [title, "=" * len(title), ""]
    out += [statistics_text(st), "", ""]
    out.append(f"{'TRANSFORMED PHOTOGRAMMETRIC MODEL COORDINATES':<{_LEFT}}{'RESIDUALS IN M':>{2 * W_V}}")
    out.append("AFTER THE LAST ITERATION STEP IN M")
    out.append("")
    out.append(f"{'CHECK VALUES FOR THE RESIDUALS':<{_LEFT}}{patm_number(cx):>{W_V}}{patm_number(cy):>{W_V}}")
    out.append("")
    out.append(f"{'POINT NUMBER':<{W_POINT}}{'X':>{W_XY}}{'Y':>{W_XY}}  {'CODE':<{W_CODE - 2}}"
               f"{'VX':>{W_V}}{'VY':>{W_V}}    CHV")
    current = None
    for r in rows:
        if r.section == "model" and r.model != current:
            current = r.model
            out.append(f"MODEL NUMBER {r.model:>6}")
        if r.section == "control" and current != "<control>":
            current = "<control>"
            out.append(f"{'CONTROL POINT COORDINATES IN M':<{_LEFT + 2 * W_V}}    MM.")
        out.append(_row_text(r))
    return "\n".join(out) + "\n"


# -- modern listing --------------------------------------------------------------
def modern_rows(result, bmethod: BMethod = BMethod(), alpha: float | None = None,
                min_redundancy: float = POORLY_CONTROLLED, eliminated=(), order: str = "file",
                limit: int | None = None) -> list:
    """Per observation v, r, w, tau, nabla, MDB and a flag, as dicts.

    ``alpha`` the per-test level of the run's one-dimensional test (default alpha0);
    ``eliminated`` the Elimination records decided after this run (flagged ``ELIM``);
    ``order`` "file" or "worst" (largest |w| first)."""
    obs = result.observations
    st = observation_statistics(result, bmethod)
    crit = normal_critical(alpha if alpha is not None else bmethod.alpha0)
    elim = set()
    for e in eliminated:
        for comp in e.component:
            elim.add((e.kind, str(e.group), str(e.point), comp))
    rows = []
    active = result.active
    for i in range(len(obs)):
        flags = []
        w = float(st.w[i])
        if not active[i]:
            flags.append("wt0")
        elif st.redundancy_numbers[i] < min_redundancy:
            flags.append("r<")
        elif np.isfinite(w) and abs(w) > crit:
            flags.append("w!")
        if (obs.kind[i], str(obs.group[i]), str(obs.point[i]), obs.component[i]) in elim:
            flags.append("ELIM")
        factor, unit = display_scale_of(result.model, obs.kind[i])
        rows.append({"index": i, "kind": obs.kind[i], "group": str(obs.group[i]), "point": str(obs.point[i]),
                     "component": obs.component[i], "label": obs.label(i), "v": float(result.v[i]),
                     "scale": factor, "unit": unit,
                     "r": float(st.redundancy_numbers[i]), "w": w, "tau": float(st.tau[i]),
                     "nabla": float(st.nabla[i]), "mdb": float(st.mdb[i]), "active": bool(active[i]),
                     "flag": " ".join(flags)})
    if order == "worst":
        rows.sort(key=lambda r: -abs(r["w"]) if np.isfinite(r["w"]) else math.inf)
    elif order != "file":
        raise ValueError(f"order must be 'file' or 'worst', not {order!r}")
    return rows[:limit] if limit else rows


def modern_listing(rows: list, critical: float | None = None) -> str:
    """The rows of :func:`modern_rows` as text; v, nabla and MDB in the display unit of
    their kind (:func:`snoop.output.format.display_scale_of`): in the header when all
    rows share it, else in a unit column."""
    units = {r.get("unit", "") for r in rows}
    shared = units.pop() if len(units) == 1 else None
    tag = f" [{shared}]" if shared else ""
    unit_col = shared is None
    head = (f"{'observation':<30}{'v' + tag:>11}{'r':>7}{'w':>9}{'tau':>9}{'nabla' + tag:>11}{'MDB' + tag:>9}"
            + (f"  {'unit':<4}" if unit_col else "") + "  flag")
    out = [head, "-" * len(head)]
    for r in rows:
        k = r.get("scale", 1.0)
        out.append(f"{r['label']:<30}{_f(k * r['v']):>11}{_f(r['r'], 2):>7}{_f(r['w'], 2):>9}{_f(r['tau'], 2):>9}"
                   f"{_f(k * r['nabla']):>11}{_f(k * r['mdb']):>9}" + (f"  {r.get('unit', ''):<4}" if unit_col else "")
                   + f"  {r['flag']}".rstrip())
    if critical is not None:
        out.append(f"(w! : |w| > {critical:.2f}; r< : redundancy number below the minimum, not checkable; "
                   f"wt0 : weight 0, v is the discrepancy; ELIM : eliminated after this run)")
    return "\n".join(out) + "\n"


# -- per run -------------------------------------------------------------------
def run_title(sr, rec) -> str:
    kind = "clean solution" if rec is sr.runs[-1] else f"run {rec.run}"
    return f"{sr.case_name}: adjustment run {rec.run} of {len(sr.runs)} ({kind}), sigma0 {rec.sigma0:.4g}"
