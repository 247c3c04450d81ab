"""*Strategy*: the automatic Fehlersuche (blunder search) by data snooping.

Entry point :func:`screen`: adjust, test every test unit, decide what to eliminate,
re-adjust, repeat until nothing is significant; then re-test every eliminated item
against the clean solution and put back what is no longer significant. Every run is
kept (:class:`RunRecord`).

Strategies
  iterative  each run eliminates the one most significant unit (largest ratio of its
             statistic to its critical value), then everything is re-tested.
  schneider  several eliminations per run, as Schneider did by hand in his run 1:
             every significant unit of the same order as the largest (ratio at least
             ``run_fraction`` = 30 % of it) that is not strongly correlated (|rho| >=
             ``correlation_limit``, default 0.3) with a larger significant one and stays
             significant once the chosen ones' effect is taken out of it.
  danish     robust reweighting (Danish method) first, then a confirming iterative
             pass; the final weight factors are reported.

Test units (``unit``)
  point      the coordinates of one point in one model (or image), or of one control
             point, tested together (F test of dimension b = 2 or 3) and eliminated as a
             whole, as Schneider did.
  component  every coordinate on its own (w or tau test).

Levels. A block has hundreds of tests per run. A test of dimension b gets the B-method
level alpha_b (the level at which it has the same non-centrality lambda0 and power as
the one-dimensional test at alpha0), capped by the family-wise Sidak level
``1 - (1 - familywise)^(1/m)`` with m the number of units tested in the run (as Pope
did). Default familywise = 0.05: a clean block loses a good point in at most about one
run in twenty. MDBs always come from the B-method with alpha0 and the power
(``--alpha0``, ``--power``), so they stay comparable between blocks.

Safeguards. Components with redundancy number below ``min_redundancy`` (0.1) are never
tested or eliminated: they are reported as not checkable with their MDB. An elimination
that would leave part of the block undetermined is refused (and reported). Units whose
tests cannot be told apart (|rho| >= 0.95) are named in ``ambiguous_with``.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats as sstats

from snoop.adjust import adjust
from snoop.errors import DatumDefect, SnoopError, UsageError
from snoop.models import build_model
from snoop.statistics import (BMethod, correlation_column, global_test, observation_statistics,
                              normal_critical, sidak, tau_critical, unit_tests)

KIND_PRIORITY = {"control": 0, "model-point": 1, "image-point": 2}


@dataclass
class ScreenSettings:
    strategy: str = "iterative"           # iterative | schneider | danish
    test: str = "w"                       # w (a priori sigma0, Baarda) | tau (a posteriori, Pope)
    alpha0: float = 0.001
    power: float = 0.80
    familywise: float | None = 0.05       # None: no family-wise correction
    unit: str = "point"                   # point | component
    min_redundancy: float = 0.10
    max_eliminations: int | None = None
    correlation_limit: float = 0.3        # schneider strategy: |rho| from which a smaller test waits
    run_fraction: float = 0.3             # schneider strategy: smaller ratios than this share of the largest wait
    ambiguity_limit: float = 0.95
    reinstate: bool = True                # put back what the clean solution no longer rejects
    alpha_global: float = 0.05
    danish_c: float = 3.0                 # Danish method: weight 1 up to c, then exp decay
    danish_eliminate_below: float = 0.1   # weight factor below which Danish suspects are eliminated
    max_runs: int = 200
    keep_runs: bool = False               # keep each run's (model, result) on its RunRecord (reports)

    def bmethod(self) -> BMethod:
        return BMethod(self.alpha0, self.power)


@dataclass
class UnitResult:
    """The test of one unit in one run."""

    unit: int
    members: list                 # observation indices tested (checkable members)
    all_members: list
    kind: str
    group: str
    point: str
    component: str                # "x", "y", "xy", ...
    statistic: float              # |w|-like: sqrt(T) of the group test, |w| or |tau| for b = 1
    critical: float
    ratio: float                  # statistic / critical
    significant: bool
    checkable: bool
    w: float                      # of the dominant component (largest |w|)
    tau: float
    redundancy_number: float
    nabla: float
    mdb: float
    dominant: str                 # component with the largest |w|
    dominant_index: int           # its observation index
    order: int                    # position in the model's observation order
    active: bool = True

    def describe(self) -> dict:
        return {"kind": self.kind, "group": self.group, "point": self.point, "component": self.component}

    def label(self) -> str:
        if self.kind == "control":
            return f"control {self.point} {self.component}"
        where = "model" if self.kind == "model-point" else "image" if self.kind == "image-point" else self.kind
        return f"{where} {self.group} point {self.point} {self.component}"


@dataclass
class RunRecord:
    run: int
    n: int
    u: int
    redundancy: int
    sigma0: float
    vtpv: float
    global_test: dict
    alpha: float                  # per-test level of the one-dimensional test
    tested: int
    significant: int
    largest: UnitResult | None
    eliminated: list = field(default_factory=list)
    refused: list = field(default_factory=list)        # (unit label, reason)
    not_checkable: list = field(default_factory=list)  # units below the minimum redundancy
    waiting: list = field(default_factory=list)        # schneider: significant, left for the next run
    reinstated: list = field(default_factory=list)     # put back before this run
    parts: list = field(default_factory=list)
    # with ScreenSettings.keep_runs: the run's functional model and adjustment (not in the JSON)
    model: object = field(default=None, repr=False, compare=False)
    result: object = field(default=None, repr=False, compare=False)


@dataclass
class ScreeningResult:
    case_name: str
    model_type: str
    settings: ScreenSettings
    runs: list
    eliminations: list            # ELIMINATION dicts in order (reinstated ones included, flagged)
    retests: list                 # re-tests of eliminated items against the clean solution
    final_case: object
    final_model: object
    final_result: object
    initial_case: object
    danish_weights: list | None = None
    warnings: list = field(default_factory=list)

    @property
    def kept_out(self) -> list:
        return [e for e in self.eliminations if not e.get("reinstated")]

    @property
    def exit_code(self) -> int:
        return 1 if self.kept_out else 0

    def summary(self) -> str:
        from snoop.report.history import screening_summary
        return screening_summary(self)


# -- testing -------------------------------------------------------------------
def _units(model, unit: str) -> tuple[list, np.ndarray, np.ndarray]:
    """The test units (observation index arrays) and, per unit, whether all and whether
    any of its observations are active."""
    obs = model.observations
    n = len(obs)
    if unit == "component":
        units = [np.array([i]) for i in range(n)]
        return units, obs.active.copy(), obs.active.copy()
    order = np.argsort(obs.test_unit, kind="stable")
    bounds = np.flatnonzero(np.diff(obs.test_unit[order])) + 1
    units = np.split(order, bounds)
    starts = np.concatenate([[0], bounds]) if n else np.zeros(0, np.int64)
    act = obs.active[order].astype(np.int8)
    all_active = np.minimum.reduceat(act, starts).astype(bool) if n else np.zeros(0, bool)
    any_active = np.maximum.reduceat(act, starts).astype(bool) if n else np.zeros(0, bool)
    return units, all_active, any_active


def test_all(model, result, settings: ScreenSettings, include_inactive: bool = False) -> tuple[list, float]:
    """Test every unit of the adjustment; returns (UnitResults, per-test alpha)."""
    obs = model.observations
    units, all_active, any_active = _units(model, settings.unit)
    active_units = [u for u, a in zip(units, all_active) if a]
    inactive_units = [u for u, a in zip(units, any_active) if not a] if include_inactive else []
    tested_units = active_units + inactive_units
    ut = unit_tests(result, active_units, settings.min_redundancy)
    if inactive_units:
        # a discrepancy can always be re-tested: its cofactor 1/p + a Qxx a' is positive
        ui = unit_tests(result, inactive_units, 0.0)
        ut.members += ui.members
        ut.dimension = np.concatenate([ut.dimension, ui.dimension])
        ut.statistic = np.concatenate([ut.statistic, ui.statistic])
        ut.statistic_external = np.concatenate([ut.statistic_external, ui.statistic_external])
        ut.nabla += ui.nabla
    st = observation_statistics(result, settings.bmethod())
    m = int(sum(1 for k in range(len(active_units)) if ut.dimension[k] > 0))
    alpha = settings.alpha0
    sidak_level = sidak(settings.familywise, m) if settings.familywise else 1.0
    alpha = min(alpha, sidak_level)

    def level(b):
        """Level of a b-dimensional test: the B-method's (same lambda0 and power as the
        one-dimensional test at alpha0), capped by the family-wise Sidak level."""
        return min(BMethod(settings.alpha0, settings.power).alpha(b), sidak_level)

    f_obs = result.redundancy_of_observation()
    cache = {}

    def critical(kind, b, dof):
        """Critical value on the |w| scale: sqrt of the chi2(b)/b, F(b, dof) quantile at
        the B-method level of dimension b, or Pope's tau quantile."""
        key = (kind, b, dof)
        if key not in cache:
            ab = level(b)
            if kind == "w":
                cache[key] = math.sqrt(sstats.chi2.isf(ab, b) / b)
            elif kind == "tau":
                cache[key] = tau_critical(alpha, dof)
            else:
                cache[key] = math.sqrt(sstats.f.isf(ab, b, dof))
        return cache[key]

    # dominant member (largest |w|) of every unit, vectorised over a padded index matrix
    n_units = len(tested_units)
    pools = [ut.members[k] if ut.dimension[k] > 0 else tested_units[k] for k in range(n_units)]
    width = max((len(p) for p in pools), default=1)
    pad = np.full((n_units, width), -1, np.int64)
    for k, p in enumerate(pools):
        pad[k, :len(p)] = p
    absw = np.nan_to_num(np.abs(st.w), nan=-1.0)
    score = np.where(pad >= 0, absw[np.maximum(pad, 0)], -2.0)
    dom_all = pad[np.arange(n_units), np.argmax(score, axis=1)] if n_units else np.zeros(0, np.int64)
    w_l, tau_l, r_l = st.w.tolist(), st.tau.tolist(), st.redundancy_numbers.tolist()
    nab_l, mdb_l = st.nabla.tolist(), st.mdb.tolist()
    f_l = f_obs.tolist()
    stat_l, ext_l = ut.statistic.tolist(), ut.statistic_external.tolist()
    kind, group, point = obs.kind, obs.group, obs.point
    comp_a = obs.component.tolist()
    out = []
    for k, members in enumerate(tested_units):
        tested = ut.members[k]
        b = int(ut.dimension[k])
        is_active = k < len(active_units)
        all_m = members.tolist()
        dom = int(dom_all[k])
        stat, crit = math.nan, math.nan
        if b > 0 and math.isfinite(stat_l[k]):
            f = int(f_l[tested[0]])
            if settings.test == "w":
                stat = math.sqrt(max(stat_l[k], 0.0))
                crit = critical("w", b, 0)
            elif b == 1 and is_active:
                stat = abs(tau_l[tested[0]])
                crit = critical("tau", 1, f)
            else:
                stat = math.sqrt(max(ext_l[k], 0.0))
                crit = critical("F", b, max(f - b, 1) if is_active else max(f, 1))
        ratio = stat / crit if math.isfinite(stat) and crit > 0 else math.nan
        first = all_m[0]
        out.append(UnitResult(
            unit=k, members=tested.tolist(), all_members=all_m, kind=kind[first],
            group=str(group[first]), point=str(point[first]), component="".join([comp_a[i] for i in all_m]),
            statistic=stat, critical=crit, ratio=ratio, significant=bool(math.isfinite(ratio) and ratio > 1.0),
            checkable=b > 0, w=w_l[dom], tau=tau_l[dom], redundancy_number=r_l[dom], nabla=nab_l[dom],
            mdb=mdb_l[dom], dominant=str(comp_a[dom]), dominant_index=dom, order=min(all_m),
            active=is_active))
    return out, alpha


TIE_TOLERANCE = 1e-6   # ratios this close (relative) are the same test seen twice


def _ranked(units: list) -> list:
    """Largest ratio first. Statistics that agree to TIE_TOLERANCE (perfectly
    correlated tests: a control point measured once, a tie point in two models) are
    ordered control first, then model points, then image points, then file order."""
    rest = sorted(units, key=lambda u: -u.ratio)
    out = []
    while rest:
        top = rest[0].ratio
        tied = [u for u in rest if abs(u.ratio - top) <= TIE_TOLERANCE * abs(top)]
        pick = min(tied, key=lambda u: (KIND_PRIORITY.get(u.kind, 9), u.order))
        out.append(pick)
        rest.remove(pick)
    return out


def _unit_correlations(result, unit: UnitResult, others: list) -> np.ndarray:
    """max |rho| between the tests of ``unit``'s members and each of ``others``' members."""
    cols = [correlation_column(result, i) for i in unit.members or unit.all_members]
    rho = np.max(np.abs(np.vstack(cols)), axis=0)
    return np.array([rho[o.all_members].max() if o.all_members else 0.0 for o in others])


def _elimination(case, unit: UnitResult, run: int, ambiguous: list, reason: str = "") -> dict:
    action = case.action_for(unit.kind, unit.group, unit.point, unit.component)
    return {"kind": unit.kind, "group": unit.group if unit.kind != "control" else "control",
            "point": unit.point, "component": unit.component, "statistic": unit.statistic,
            "critical": unit.critical, "ratio": unit.ratio, "w": unit.w, "tau": unit.tau,
            "redundancy_number": unit.redundancy_number, "nabla": unit.nabla, "mdb": unit.mdb,
            "dominant_component": unit.dominant, "action": action, "run": run,
            "ambiguous_with": ambiguous, "reinstated": False, "reason": reason}


def _try(case, sigma0_case=None):
    """Build and adjust a case; DatumDefect propagates."""
    model = build_model(case)
    return model, adjust(model, case.sigma0)


def _run_record(run, result, units, alpha, settings) -> RunRecord:
    gt = global_test(result.vtpv, result.sigma0_prior, result.redundancy, settings.alpha_global)
    active = [u for u in units if u.active]
    sig = [u for u in active if u.significant]
    checkable = [u for u in active if u.checkable]
    largest = max(checkable, key=lambda u: (u.ratio, -u.order)) if checkable else None
    return RunRecord(run=run, n=result.n, u=result.u, redundancy=result.redundancy,
                     sigma0=result.sigma0, vtpv=result.vtpv, global_test=gt, alpha=alpha,
                     tested=len(checkable), significant=len(sig), largest=largest,
                     not_checkable=[u for u in active if not u.checkable],
                     parts=[{"part": p.index + 1, "observations": p.n, "unknowns": p.u,
                             "redundancy": p.redundancy, "sigma0": p.sigma0} for p in result.parts])


def _ambiguous(result, chosen: UnitResult, units: list, limit: float) -> list:
    others = [u for u in units if u is not chosen and u.active]
    if not others:
        return []
    rho = _unit_correlations(result, chosen, others)
    return [{**o.describe(), "rho": float(r)} for o, r in zip(others, rho) if r >= limit]


# -- the loop ------------------------------------------------------------------
@dataclass
class _State:
    """What the loop carries from run to run."""

    case: object
    model: object
    result: object
    runs: list = field(default_factory=list)
    eliminations: list = field(default_factory=list)

    @property
    def run(self) -> int:
        return self.runs[-1].run if self.runs else 0


def screen(case, settings: ScreenSettings | None = None) -> ScreeningResult:
    """Screen ``case`` for gross errors; returns the whole history and the clean result."""
    settings = settings or ScreenSettings()
    if settings.strategy not in ("iterative", "schneider", "danish"):
        raise ValueError(f"unknown strategy {settings.strategy!r}")
    initial_case = case
    model, result = _try(case)
    warnings = list(getattr(model, "warnings", []))
    state = _State(case, model, result)
    danish_weights = None
    if settings.strategy == "danish":
        # run 1 is the ordinary first adjustment; the reweighting decides its eliminations
        units, alpha = test_all(model, result, settings)
        first = _run_record(1, result, units, alpha, settings)
        if settings.keep_runs:
            first.model, first.result = model, result
        state.case, state.model, state.result, danish_weights, pre = _danish(case, model, result, settings)
        for e in pre:
            e["run"] = 1
        first.eliminated = pre
        state.runs.append(first)
        state.eliminations.extend(pre)
    _loop(state, settings, "schneider" if settings.strategy == "schneider" else "iterative")
    retests = []
    if state.eliminations:
        retests = _retest_and_reinstate(state, settings)
    return ScreeningResult(case_name=initial_case.name, model_type=initial_case.model_type,
                           settings=settings, runs=state.runs, eliminations=state.eliminations,
                           retests=retests, final_case=state.case, final_model=state.model,
                           final_result=state.result, initial_case=initial_case,
                           danish_weights=danish_weights, warnings=warnings)


def _loop(state: _State, settings: ScreenSettings, strategy: str, reinstated: list = ()) -> None:
    """Adjust-test-eliminate until nothing is significant (the runs go to state.runs)."""
    first = True
    while len(state.runs) < settings.max_runs:
        units, alpha = test_all(state.model, state.result, settings)
        rec = _run_record(state.run + 1, state.result, units, alpha, settings)
        if first and reinstated:
            rec.reinstated = list(reinstated)
        first = False
        if settings.keep_runs:
            rec.model, rec.result = state.model, state.result
        state.runs.append(rec)
        kept = sum(1 for e in state.eliminations if not e.get("reinstated"))
        limit_left = None if settings.max_eliminations is None else settings.max_eliminations - kept
        if limit_left is not None and limit_left <= 0:
            break
        candidates = _ranked([u for u in units if u.active and u.significant])
        if not candidates:
            break
        if strategy == "schneider":
            chosen, waiting = _select_uncorrelated(state.result, candidates, settings, alpha)
            rec.waiting = [c.label() for c in waiting]
        else:
            chosen = candidates
        made = []
        new_case, model, result = state.case, state.model, state.result
        for cand in chosen:
            if limit_left is not None and len(made) >= limit_left:
                break
            amb = _ambiguous(state.result, cand, units, settings.ambiguity_limit)
            elim = _elimination(new_case, cand, rec.run, amb)
            trial = new_case.apply(elim)
            try:
                t_model, t_result = _try(trial)
            except DatumDefect as exc:
                rec.refused.append((cand.label(), f"would leave the block undetermined: {exc}"))
                continue
            made.append(elim)
            new_case, model, result = trial, t_model, t_result
            if strategy != "schneider":
                break
        if not made:
            break
        rec.eliminated = made
        state.eliminations.extend(made)
        state.case, state.model, state.result = new_case, model, result


def _select_uncorrelated(result, candidates: list, settings: ScreenSettings, alpha: float) -> tuple[list, list]:
    """Schneider's rule, made objective: a significant unit is eliminated in this run
    unless (0) its ratio is below ``run_fraction`` of the run's largest (errors of a
    smaller order hide next to large ones and are decided in a later run: Schneider's
    206, 0.17 m next to 3142's 4.8 m), (a) its test is correlated (|rho| >= correlation_limit) with that of a larger
    significant one, or (b) it is no longer significant once the effect of the units
    already chosen is taken out of it: with w the dominant components' w-values and R
    their correlations, w_j|S = (w_j - R_jS R_SS^-1 w_S) / sqrt(1 - R_jS R_SS^-1 R_Sj),
    tested at the run's one-dimensional level. Those wait for the next run."""
    top = candidates[:40]
    chosen, waiting = [], []
    cols = {}
    crit1 = normal_critical(alpha)

    def column(i):
        if i not in cols:
            cols[i] = correlation_column(result, i)
        return cols[i]

    for k, cand in enumerate(top):
        larger = top[:k]
        if larger and cand.ratio < settings.run_fraction * top[0].ratio:
            waiting.append(cand)
            continue
        if larger and np.any(_unit_correlations(result, cand, larger) >= settings.correlation_limit):
            waiting.append(cand)
            continue
        if chosen:
            idx = [c.dominant_index for c in chosen]
            r_ss = np.array([[column(a)[b] for b in idx] for a in idx])
            r_js = np.array([column(a)[cand.dominant_index] for a in idx])
            w_s = np.array([c.w for c in chosen])
            coef = np.linalg.lstsq(r_ss, r_js, rcond=None)[0]
            w_cond = (cand.w - coef @ w_s) / np.sqrt(max(1.0 - r_js @ coef, 1e-12))
            if abs(w_cond) <= crit1:
                waiting.append(cand)
                continue
        chosen.append(cand)
    return chosen, waiting + candidates[40:]


def _find_unit(units: list, elim: dict) -> UnitResult | None:
    point = elim.get("new_point") or elim["point"]
    for u in units:
        if u.kind == elim["kind"] and u.point == point and (u.kind == "control" or u.group == elim["group"]) \
                and set(elim["component"]) <= set(u.component):
            return u
    return None


def _same_unit(a: dict, b: dict) -> bool:
    return (a["kind"], a["group"], a["point"]) == (b["kind"], b["group"], b["point"])


def _retest_and_reinstate(state: _State, settings: ScreenSettings) -> list:
    """Re-test every eliminated item against the clean solution (leave-one-out: its
    discrepancy with the cofactor P^-1 + A Qxx A'), then put back what the clean
    solution no longer rejects, or cannot test, and screen again one at a time: an item
    that masked a smaller error elsewhere (too many eliminations in one run) comes back
    and the error it hid is found. Items eliminated again stay out for good. Returns
    the re-test records of the first clean solution."""

    def retest_all():
        units, alpha = test_all(state.model, state.result, settings, include_inactive=True)
        inactive = [x for x in units if not x.active]
        return [(e, _find_unit(inactive, e)) for e in state.eliminations if not e.get("reinstated")], alpha

    found, alpha = retest_all()
    retests = [_retest_record(e, u, alpha) for e, u in found]
    if not settings.reinstate:
        return retests
    for _ in range(3):
        back = [e for e, u in found if not e.get("final") and
                (u is None or not np.isfinite(u.ratio) or u.ratio <= 1.0)]
        if not back:
            break
        case = state.case
        put_back = []
        for e in back:
            trial = case.revert(e)
            try:
                _try(trial)
            except DatumDefect:
                continue
            case = trial
            put_back.append(e)
        if not put_back:
            break
        model, result = _try(case)
        for e in put_back:
            e["reinstated"] = True
            e["reinstated_after_run"] = state.run
        state.case, state.model, state.result = case, model, result
        before = len(state.eliminations)
        _loop(state, settings, "iterative",
              reinstated=[f"{e['kind']} {e['group']} {e['point']} {e['component']}" for e in put_back])
        for e in state.eliminations[before:]:
            e["final"] = True           # eliminated again, or newly found: stays out
        found, alpha = retest_all()
    for rt in retests:
        rt["reinstated"] = bool(rt["elimination"].get("reinstated"))
    return retests


def _retest_record(e: dict, u: UnitResult | None, alpha: float) -> dict:
    if u is None:
        return {"elimination": e, "kind": e["kind"], "group": e["group"], "point": e["point"],
                "component": e["component"], "statistic": None, "critical": None, "significant": None,
                "nabla": None, "note": "not testable in the clean solution", "reinstated": False}
    return {"elimination": e, "kind": e["kind"], "group": e["group"], "point": e["point"],
            "listed_as": u.point, "component": e["component"], "statistic": u.statistic,
            "critical": u.critical, "significant": bool(u.significant), "w": u.w,
            "nabla": u.nabla, "dominant_component": u.dominant,
            "redundancy_number": u.redundancy_number, "alpha": alpha, "reinstated": False}


# -- Danish method -------------------------------------------------------------
def _danish(case, model, result, settings: ScreenSettings):
    """Robust reweighting (Krarup/Kubik, Danish method).

    Each unit's weight factor is 1 while its statistic s (|w|-like, computed with the
    original sigmas: s = |nabla| sqrt(r0) / sigma for one component, the group test for
    a point) stays within c, and exp(1 - (s/c)^2) beyond; iterated to convergence
    (at most 30 adjustments). Units whose factor ends below ``danish_eliminate_below``
    are then eliminated (largest s first, refusing datum-breaking ones), and the
    iterative loop confirms. Returns the reweighted history as dicts."""
    obs = model.observations
    sigma_orig = obs.sigma.copy()
    units, all_active, _ = _units(model, settings.unit)
    active_units = [u for u, a in zip(units, all_active) if a]
    factor = np.ones(len(active_units))
    r0 = result.redundancy_numbers.copy()
    c = settings.danish_c
    res = result
    for _ in range(30):
        st = observation_statistics(res, settings.bmethod())
        s = np.zeros(len(active_units))
        for k, mem in enumerate(active_units):
            with np.errstate(invalid="ignore", divide="ignore"):
                comp = np.abs(st.nabla[mem]) * np.sqrt(r0[mem]) / sigma_orig[mem]
            comp = comp[r0[mem] >= settings.min_redundancy]
            s[k] = np.sqrt(np.mean(comp ** 2)) if len(comp) else 0.0
        new = np.where(s <= c, 1.0, np.exp(1.0 - (s / c) ** 2))
        new = np.maximum(new, 1e-8)
        change = np.max(np.abs(new - factor))
        factor = new
        for k, mem in enumerate(active_units):
            obs.sigma[mem] = sigma_orig[mem] / np.sqrt(factor[k])
        res = adjust(model, case.sigma0)
        if change < 1e-3:
            break
    weights = []
    suspects = []
    for k, mem in enumerate(active_units):
        i = int(mem[0])
        rec = {"kind": obs.kind[i], "group": str(obs.group[i]), "point": str(obs.point[i]),
               "component": "".join(obs.component[j] for j in mem), "weight_factor": float(factor[k]),
               "statistic": float(s[k])}
        weights.append(rec)
        if factor[k] < settings.danish_eliminate_below:
            suspects.append((s[k], rec))
    obs.sigma[:] = sigma_orig
    suspects.sort(key=lambda t: (-round(t[0], 6), KIND_PRIORITY.get(t[1]["kind"], 9)))
    eliminations = []
    model, result = _try(case)
    for s_k, rec in suspects:
        # the weights propose, the test decides: a suspect that the eliminations made so
        # far explain (its twin of a perfectly correlated pair, a smeared neighbour) stays
        units, _ = test_all(model, result, settings)
        unit = next((u for u in units if u.active and u.kind == rec["kind"] and u.point == rec["point"]
                     and (u.kind == "control" or u.group == rec["group"])), None)
        if unit is None or not unit.significant:
            continue
        amb = _ambiguous(result, unit, units, settings.ambiguity_limit)
        elim = _elimination(case, unit, 0, amb, reason=f"Danish weight factor {rec['weight_factor']:.3g}")
        trial = case.apply(elim)
        try:
            t_model, t_result = _try(trial)
        except DatumDefect:
            continue
        eliminations.append(elim)
        case, model, result = trial, t_model, t_result
    return case, model, result, weights, eliminations


# -- JSON ------------------------------------------------------------------------
def screening_document(sr: ScreeningResult) -> dict:
    from snoop.result import SCHEMA, clean, final_record
    settings = asdict(sr.settings)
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
            "eliminated": [_public(e) for e in rec.eliminated],
            "refused": [{"unit": a, "reason": b} for a, b in rec.refused],
            "not_checkable": [{**u.describe(), "redundancy_number": u.redundancy_number, "mdb": u.mdb}
                              for u in rec.not_checkable],
            "waiting": rec.waiting, "reinstated": rec.reinstated, "parts": rec.parts})
    status = _status(sr)
    final = final_record(sr.final_model, sr.final_result, sr.settings.bmethod(), status=status)
    final["global_test"] = global_test(sr.final_result.vtpv, sr.final_result.sigma0_prior,
                                       sr.final_result.redundancy, sr.settings.alpha_global)
    doc = {"schema": SCHEMA, "case": sr.case_name, "model": sr.model_type, "settings": settings,
           "warnings": sr.warnings, "runs": runs,
           "eliminations": [_public(e) for e in sr.kept_out],
           "reinstated": [_public(e) for e in sr.eliminations if e.get("reinstated")],
           "retests": [{k: v for k, v in rt.items() if k != "elimination"} for rt in sr.retests],
           "final": final, "exit_code": sr.exit_code}
    if sr.danish_weights is not None:
        doc["danish_weights"] = sr.danish_weights
    return clean(doc)


def _public(e: dict) -> dict:
    return {k: v for k, v in e.items() if k not in ("code", "final")}


def _status(sr: ScreeningResult) -> list:
    obs = sr.final_model.observations
    keys = set()
    for e in sr.kept_out:
        point = e.get("new_point") or e["point"]
        for comp in e["component"]:
            keys.add((e["kind"], "control" if e["kind"] == "control" else e["group"], point, comp))
    return ["eliminated" if (obs.kind[i], str(obs.group[i]), str(obs.point[i]), obs.component[i]) in keys
            else "active" for i in range(len(obs))]


# -- command line ----------------------------------------------------------------
def add_screen_arguments(p):
    from snoop.io.case import DEFAULT_CASE
    d = ScreenSettings()
    p.add_argument("paths", nargs="*", metavar="PATH",
                   help=f"cases to screen (default: the bundled {DEFAULT_CASE})")
    p.add_argument("--json", metavar="FILE", help="write the result as JSON (schema snoop.result/1; "
                                                  "several cases: snoop.batch/1 with one result each)")
    p.add_argument("--strategy", choices=["iterative", "schneider", "danish"], default=d.strategy,
                   help="iterative: one elimination per run (default); schneider: several uncorrelated "
                        "ones per run; danish: robust reweighting, then an iterative pass")
    p.add_argument("--test", choices=["w", "tau"], default=d.test,
                   help="w: Baarda, a priori sigma0 (default); tau: Pope, a posteriori sigma0")
    p.add_argument("--familywise", type=float, default=d.familywise, metavar="ALPHA",
                   help="family-wise level over all tests of a run, Sidak (default 0.05; 0 switches it off)")
    p.add_argument("--unit", choices=["point", "component"], default=d.unit,
                   help="test and eliminate whole points (default) or single coordinates")
    p.add_argument("--min-redundancy", type=float, default=d.min_redundancy, metavar="R",
                   help="never eliminate observations with redundancy number below R (default 0.1)")
    p.add_argument("--max-eliminations", type=int, default=None, metavar="N")
    p.add_argument("--correlation-limit", type=float, default=d.correlation_limit, metavar="RHO",
                   help="schneider strategy: |rho| from which a smaller significant test waits (default 0.3)")
    p.add_argument("--run-fraction", type=float, default=d.run_fraction, metavar="F",
                   help="schneider strategy: tests below F x the run's largest ratio wait (default 0.3)")
    p.add_argument("--detach-format", default=None, metavar="FMT",
                   help="new number of a detached tie measurement, a Python format with {k} (1, 2, ...) "
                        "and {point}; default PAT-M's '{k}{point:0>6}': 221 -> 1000221")
    p.add_argument("--keep-out", action="store_true",
                   help="do not put back eliminated observations that the clean solution accepts")
    p.add_argument("--clean-out", metavar="DIR", help="write the cleaned case(s) here (one sub-directory per case)")
    p.add_argument("--report", metavar="DIR", help="write HTML and Markdown reports here")
    p.add_argument("--manual", metavar="FILE", help="manual Fehlersuche log to compare with (for --report)")
    p.add_argument("--quiet", action="store_true", help="only the verdict (one case) or the summary table")


def settings_from_args(args) -> ScreenSettings:
    return ScreenSettings(strategy=args.strategy, test=args.test, alpha0=args.alpha0, power=args.power,
                          familywise=args.familywise or None, unit=args.unit,
                          min_redundancy=args.min_redundancy, max_eliminations=args.max_eliminations,
                          correlation_limit=args.correlation_limit, run_fraction=args.run_fraction,
                          reinstate=not args.keep_out,
                          alpha_global=args.alpha_global)


def _check_detach_format(fmt: str) -> None:
    try:
        a, b = fmt.format(k=1, point="221"), fmt.format(k=2, point="221")
    except (KeyError, IndexError, ValueError) as exc:
        raise UsageError(f"--detach-format {fmt!r}: not a format with {{k}} and {{point}} ({exc})") from None
    if a == b or a == "221":
        raise UsageError(f"--detach-format {fmt!r} must use {{k}} so that new numbers differ")


def cmd_screen(args, console) -> int:
    from snoop.io import read_case
    from snoop.io.case import DEFAULT_CASE
    from snoop.report.history import print_batch_table, print_screening, verdict
    from snoop.result import write_json

    settings = settings_from_args(args)
    if args.report:
        settings.keep_runs = True      # the report prints every run's listing
    if settings.familywise is not None and not 0 < settings.familywise < 1:
        raise UsageError("--familywise must be between 0 and 1 (0 switches it off)")
    paths = args.paths or [str(DEFAULT_CASE)]
    rows, documents, codes = [], [], []
    for path in paths:
        try:
            case = read_case(path, getattr(args, "approximations", None))
            if getattr(args, "detach_format", None):
                _check_detach_format(args.detach_format)
                case.detach_format = args.detach_format
            sr = screen(case, settings)
        except SnoopError as exc:
            if len(paths) == 1:
                raise
            console.print(f"[red]{path}: {exc}[/red]")
            rows.append({"path": path, "error": str(exc), "exit_code": exc.exit_code})
            codes.append(exc.exit_code)
            continue
        if not args.quiet:
            print_screening(sr, console)
        elif len(paths) == 1:
            console.print(verdict(sr))
        doc = screening_document(sr)
        documents.append(doc)
        codes.append(sr.exit_code)
        rows.append({"path": path, "result": sr, "exit_code": sr.exit_code})
        if args.clean_out:
            out = Path(args.clean_out) if len(paths) == 1 else Path(args.clean_out) / Path(path).name
            sr.final_case.write(out)
            console.print(f"cleaned case written to {out}")
        if args.report:
            from snoop.report.html import write_report
            out = write_report(sr, Path(args.report), manual=args.manual)
            console.print(f"report written to {out}")
    if len(paths) > 1:
        print_batch_table(rows, console)
    if args.json:
        if len(paths) == 1:
            write_json(documents[0], args.json)
        else:
            write_json({"schema": "snoop.batch/1", "results": documents,
                        "errors": [r for r in rows if "error" in r]}, args.json)
    # worst code: 3 > 2 > 1 > 0
    return max(codes) if codes else 0
