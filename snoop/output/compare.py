"""Comparison of snoop's screening with a manual Fehlersuche (``snoop compare``).

The log format: :mod:`snoop.io.manual`.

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

from dataclasses import dataclass

from rich.table import Table

from snoop.io.manual import ManualLog
from snoop.output.format import fmt as _f
from snoop.output.presenter import Presenter
from snoop.problem import unit_label
from snoop.statistics import observation_statistics

# -- the comparison ----------------------------------------------------------------
def _find_obs(result, kind, group, point, comp):
    obs = result.observations
    for i in range(len(obs)):
        if obs.kind[i] == kind and str(obs.point[i]) == point and obs.component[i] == comp and \
                (group is None or str(obs.group[i]) == group):
            return i
    return None


def pair_runs(sr, log: ManualLog) -> dict:
    """Manual run index -> index of snoop's equivalent run: the one made with the same
    points eliminated before it (snoop eliminates one point per run, the operator
    several); without such a run, the run of the same number when it is not taken."""
    manual_state, out, done = set(), {}, set()
    auto_states = []
    for j, rec in enumerate(sr.runs):
        auto_states.append({e.point for e in sr.eliminations if e.run < rec.run and not
                            (e.reinstated and (e.reinstated_after_run or 0) < rec.run)})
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


def run_views(sr, presenter: Presenter) -> list:
    """The presenter's view of every run (built once; the report shares it)."""
    from snoop.output.patm import run_title
    _require_runs(sr)
    return [presenter.run_view(rec.model, rec.result, run_title(sr, rec), sr.settings, rec.alpha) for rec in sr.runs]


def _require_runs(sr) -> None:
    if any(rec.result is None for rec in sr.runs):
        raise ValueError("the runs' adjustments were not kept: screen with ScreenSettings(keep_runs=True)")


def compare(sr, log: ManualLog, presenter: Presenter | None = None, views: list | None = None) -> Comparison:
    """Compare a ScreeningResult with a manual log (see the module doc). Reads the
    runs' tests and adjustments (``keep_runs``); ``views``: the runs' RunViews when
    the caller has them."""
    _require_runs(sr)
    views = views if views is not None else run_views(sr, presenter or Presenter())
    bm = sr.settings.bmethod()
    pairing = pair_runs(sr, log)
    auto_pts = _eliminated_points(sr)
    points = _compare_points(sr, log, auto_pts)
    estimates = _estimates(sr, log, auto_pts, bm)
    return Comparison(case_name=sr.case_name, log=log, runs=_paired_runs(sr, log, views, pairing),
                      items=points.items, flagged=_flagged(sr, log, pairing, auto_pts, bm), estimates=estimates,
                      agree=points.agree, manual_only=points.manual_only, auto_only=points.auto_only,
                      runs_needed=_runs_needed(sr, log), verdict=_verdict(sr, log, points, estimates),
                      notes=_notes(sr, log, pairing))


def _auto_run(rec, view) -> dict:
    """What the comparison shows of one of snoop's runs."""
    sig = sorted(rec.tests.active_significant(), key=lambda u: -u.ratio)
    chv = [unit_label(k, g, p, comps) for k, g, p, comps in view.flagged]
    return {"run": rec.run, "sigma0": rec.sigma0, "check_values": view.check_values, "chv": chv,
            "significant": [f"{u.label()} ({u.ratio:.1f})" for u in sig],
            "eliminated": [f"{e.label} {e.action}" for e in rec.eliminated],
            "reinstated": list(rec.reinstated),
            "global_test_passed": rec.global_test["passed"]}


def _paired_runs(sr, log: ManualLog, views: list, pairing: dict) -> list:
    """snoop's runs, each with the manual run paired with it, then the manual runs
    paired with none."""
    runs = []
    for j, a in enumerate(_auto_run(rec, view) for rec, view in zip(sr.runs, views)):
        m = next((log.runs[k] for k, jj in pairing.items() if jj == j), None)
        runs.append({"manual": m, "auto": a})
    for k, m in enumerate(log.runs):
        if pairing.get(k) is None:
            runs.append({"manual": m, "auto": None})
    return runs


def _eliminated_points(sr) -> dict:
    """point -> snoop's first elimination of it."""
    auto_pts = {}
    for e in sr.eliminations:
        auto_pts.setdefault(e.point, e)
    return auto_pts


@dataclass
class _PointComparison:
    """What each side eliminated, matched by point number: a row per point
    (``items``), and the points both, only the operator and only snoop eliminated."""

    items: list
    agree: list
    manual_only: list
    auto_only: list


def _compare_points(sr, log: ManualLog, auto_pts: dict) -> _PointComparison:
    manual_pts = {}
    for r in log.runs:
        for act in r.actions:
            manual_pts.setdefault(act.point, (r.run, act))
    out = _PointComparison([], [], [], [])
    for p in list(manual_pts) + [p for p in auto_pts if p not in manual_pts]:
        m = manual_pts.get(p)
        e = auto_pts.get(p)
        kept = e is not None and not e.reinstated
        if m and kept:
            status = "both"
            out.agree.append(p)
        elif m:
            status = "manual only" + (" (snoop eliminated it, then put it back)" if e else "")
            out.manual_only.append(p)
        else:
            status = "snoop only" if kept else "snoop: eliminated, then put back"
            if kept:
                out.auto_only.append(p)
        out.items.append({"point": p, "manual": None if m is None else f"run {m[0]}: {m[1].label()}",
                          "auto": None if e is None else f"run {e.run}: {e.label} {e.action}"
                          + (" (put back)" if e.reinstated else ""),
                          "auto_statistic": None if e is None else e.statistic,
                          "auto_critical": None if e is None else e.critical, "status": status})
    return out


def _flagged(sr, log: ManualLog, pairing: dict, auto_pts: dict, bm) -> list:
    """The operator's flags, against snoop's tests in the run of the same number."""
    flagged = []
    for k, r in enumerate(log.runs):
        j = pairing.get(k)
        if j is None:
            continue
        rec = sr.runs[j]
        st = observation_statistics(rec.result, bm)
        for it in r.flagged:
            i = _find_obs(rec.result, it.kind, it.model, it.point, it.component[0])
            unit = None if i is None else rec.tests.of_observation(i)
            e = auto_pts.get(it.point)
            eliminated = e is not None and not e.reinstated
            agrees = (it.judged == "error") == eliminated
            if eliminated:
                outcome = f"eliminated in run {e.run}"
            elif unit is not None and not unit.checkable:
                outcome = "kept: not checkable (redundancy number too small)"
                agrees = None
            else:
                outcome = "kept (not a gross error)"
            flagged.append({"run": r.run, "auto_run": rec.run, "item": it.label(), "manual_v": it.v,
                            "judged": it.judged,
                            "auto_v": None if i is None else float(rec.result.v[i]),
                            "auto_w": None if i is None else float(st.w[i]),
                            "unit": None if unit is None else ("not checkable" if not unit.checkable else
                                                               f"{unit.statistic:.2f}/{unit.critical:.2f}"
                                                               + (" significant" if unit.significant else "")),
                            "outcome": outcome, "agrees": agrees})
    return flagged


def _estimates(sr, log: ManualLog, auto_pts: dict, bm) -> list:
    """The operator's error estimates and fractions beside snoop's."""
    final = sr.runs[-1].result
    st_final = observation_statistics(final, bm)
    estimates = []
    for est in log.estimates:
        e = auto_pts.get(est.point)
        row = {"item": unit_label(est.kind, est.model, est.point, est.component), "manual_error": est.error,
               "manual_printed": est.estimate, "manual_fraction": est.fraction, "auto_error": None,
               "difference": None, "auto_r_clean": None, "auto_r_run": None, "auto_fraction": None,
               "auto_run": None, "auto_item": None}
        if e is not None:
            group = e.group
            comp = est.component if est.component in e.component else e.dominant_component
            i = _find_obs(final, e.kind, group, e.listed_point, comp)
            if i is not None:
                row["auto_error"] = float(st_final.nabla[i])
                row["auto_r_clean"] = float(st_final.redundancy_numbers[i])
                row["difference"] = row["auto_error"] - est.error
            rec = sr.runs[e.run - 1]
            j = _find_obs(rec.result, e.kind, group, e.point, comp)
            if j is not None:
                row["auto_r_run"] = float(rec.result.redundancy_numbers[j])
                if row["auto_error"]:
                    row["auto_fraction"] = abs(float(rec.result.v[j])) / abs(row["auto_error"])
            row["auto_run"] = e.run
            row["auto_item"] = e.label
        estimates.append(row)
    return estimates


def _runs_needed(sr, log: ManualLog) -> dict:
    n_elim = len(sr.kept_out)
    elim_runs = sum(1 for rec in sr.runs if rec.eliminated)
    extra = len(sr.runs) - elim_runs
    return {"manual": len(log.runs), "manual_eliminating": log.eliminating_runs,
            "auto": len(sr.runs), "auto_eliminating": elim_runs, "auto_eliminations": n_elim,
            "text_manual": f"{len(log.runs)} runs ({log.eliminating_runs} with changes"
                           f"{', the last clean' if log.runs[-1].verdict == 'clean' else ''})",
            "text_auto": f"{n_elim} elimination(s) in {elim_runs} run(s) + "
                         + ("final" if extra == 1 else f"{extra} more (final, re-tests)")
                         + f" = {len(sr.runs)} runs"}


def _verdict(sr, log: ManualLog, points: _PointComparison, estimates: list) -> str:
    n_elim = len(sr.kept_out)
    elim_runs = sum(1 for rec in sr.runs if rec.eliminated)
    diffs = [abs(r["difference"]) for r in estimates if r["difference"] is not None]
    if not points.manual_only and not points.auto_only:
        verdict = (f"agreement: snoop and the operator eliminate the same {len(points.agree)} point(s) "
                   f"({', '.join(points.agree) or 'none'})")
    else:
        verdict = (f"disagreement: both {', '.join(points.agree) or 'none'}; only the operator "
                   f"{', '.join(points.manual_only) or 'none'}; only snoop {', '.join(points.auto_only) or 'none'}")
    if diffs:
        verdict += f"; error estimates within {max(diffs):.2f} {log.units}"
    verdict += (f"; runs: snoop {len(sr.runs)} ({n_elim} eliminations in {elim_runs} runs + final), "
                f"manual {len(log.runs)}")
    return verdict


def _notes(sr, log: ManualLog, pairing: dict) -> list:
    notes = []
    if log.block:
        notes.append(f"the manual runs were made on {log.block}; snoop screened case '{sr.case_name}' "
                     f"({sr.initial_case.description}): sigma0 and residuals differ by "
                     f"that much")
    if any(j != k for k, j in pairing.items()):
        notes.append("snoop eliminates one point per run (strategy iterative), the operator several: each "
                     "manual run is compared with snoop's run made with the same points eliminated")
    return notes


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
