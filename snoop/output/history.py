"""Terminal output of a screening: the elimination history, re-tests (the summary of
several cases: :mod:`snoop.output.batch`)."""
from __future__ import annotations

import numpy as np

from rich.markup import escape
from rich.table import Table

from snoop.numbers import sigma0_text
from snoop.output.format import ScaledColumns, fmt_like_sigma, fmt_with_sigma, sigma0_scale
from snoop.output.format import fmt as _f
from snoop.problem import unit_label

SCALAR = "l"         # the component of a scalar observation (a distance, a height difference): not named


def _scales(sr, kinds) -> ScaledColumns:
    return ScaledColumns(sr.final_model, kinds)


def history_table(sr) -> Table:
    """One row per adjustment run: size, sigma0 (in the case's unit), vtPv, global
    test, largest test."""
    t = Table(title=f"elimination history: {sr.case_name} ({sr.settings.strategy}, test {sr.settings.test}, "
                    f"unit {sr.settings.unit})")
    scale = sigma0_scale(sr.final_model)
    for col in ("run", "n", "u", "f", "sigma0", "vtPv", "global test", "largest test (ratio)", "eliminated"):
        label = f"sigma0 \\[{scale[1]}]" if col == "sigma0" and scale[1] else col
        t.add_column(label, justify="left" if col in ("largest test (ratio)", "global test") else "right")
    for rec in sr.runs:
        gt = rec.global_test
        gtext = f"{gt['statistic']:.4g} {'<=' if gt['passed'] else '>'} {gt['critical']:.4g}"
        largest = "-" if rec.largest is None else f"{rec.largest.label()} ({rec.largest.ratio:.2f})"
        t.add_row(str(rec.run), str(rec.n), str(rec.u), str(rec.redundancy), sigma0_text(rec.sigma0, (scale[0], "")),
                  f"{rec.vtpv:.4g}", gtext, largest, str(len(rec.eliminated)))
    return t


def elimination_table(sr) -> Table:
    """One row per elimination (and refusal, and putting back), run by run."""
    sc = _scales(sr, [e.kind for rec in sr.runs for e in rec.eliminated])
    t = Table(title="eliminations")
    for col in ("run", "observation", "stat/crit", "w", "tau", "r", "nabla", "MDB", "action"):
        label = sc.header(col) if col in ("nabla", "MDB") else col
        t.add_column(label, justify="left" if col in ("observation", "action") else "right",
                     overflow="fold" if col in ("observation", "action") else "ellipsis")
    for rec in sr.runs:
        for label in rec.reinstated:
            t.add_row(str(rec.run), f"[green]{label}[/green]", "", "", "", "", "", "", "put back")
        for e in rec.eliminated:
            t.add_row(str(rec.run), e.label, f"{e.statistic:.2f}/{e.critical:.2f}", _f(e.w, 1),
                      _f(e.tau, 2), _f(e.redundancy_number, 2), sc.value(e.kind, e.nabla), sc.value(e.kind, e.mdb),
                      str(e.action) + (" (put back later)" if e.reinstated else ""))
        for label, reason in rec.refused:
            t.add_row(str(rec.run), f"[yellow]{label}[/yellow]", "", "", "", "", "", "", "refused: " + escape(reason))
    return t


def _estimated_error(sc, e, u) -> str:
    """The re-test's estimated error: the dominant component's nabla (its component
    named, "35.827 (y)"; a scalar observation's without one), or a hypothesis'
    estimate of its most significant parameter in its own display unit."""
    if u is None:
        return "-"
    if u.estimate is not None and e.hypothesis is not None:
        k, unit = e.hypothesis.display
        j = list(e.hypothesis.parameters).index(u.dominant) if u.dominant in e.hypothesis.parameters else 0
        sigma = None if u.estimate_sigma is None else k * u.estimate_sigma[j]
        return f"{fmt_like_sigma(k * u.estimate[j], sigma)} {unit} ({u.dominant})"     # 0.000123 m, not 0.00 m
    value = sc.value(e.kind, u.nabla)
    return value if not u.dominant or u.dominant == SCALAR else f"{value} ({u.dominant})"


def renumbered(sr) -> bool:
    """Whether a re-test tests an eliminated measurement under another point number than
    its own (a detached tie measurement of a planar block gets a new one, 221 ->
    1000221): only then does the re-test table show the "listed as" column."""
    return any(rt.unit is not None and rt.elimination.hypothesis is None
               and str(rt.unit.point) != str(rt.elimination.point) for rt in sr.retests)


RETEST_CAPTION = ("estimated error: the clean solution's estimate of the error of the eliminated observation "
                  "(nabla = -v/r of its leave-one-out discrepancy), of its largest component (x, y, X, ...)")
LISTED_CAPTION = ("listed as: the point number under which the eliminated measurement is re-tested and listed "
                  "(a detached tie measurement gets a new number, --detach-format)")


def retest_table(sr) -> Table:
    sc = _scales(sr, [rt.elimination.kind for rt in sr.retests])
    listed = renumbered(sr)
    t = Table(title="re-test of the eliminated observations against the clean solution"
                    + (f" (errors in {sc.common})" if sc.common else ""),
              caption=RETEST_CAPTION + ("; " + LISTED_CAPTION if listed else ""), caption_justify="left")
    cols = ("observation", "listed as", "statistic", "critical", "significant", "estimated error", "r", "result")
    for col in cols:
        if col == "listed as" and not listed:
            continue
        t.add_column(col, justify="left" if col in ("observation", "listed as", "result") else "right",
                     overflow="fold" if col in ("observation", "result") else "ellipsis")
    for rt in sr.retests:
        e, u = rt.elimination, rt.unit
        row = [e.label, "-" if u is None else str(u.point), _f(None if u is None else u.statistic, 2),
               _f(None if u is None else u.critical, 2),
               "-" if u is None else ("yes" if u.significant else "no"),
               _estimated_error(sc, e, u),
               _f(None if u is None else u.redundancy_number, 2),
               "put back" if e.reinstated else
               ("kept out" if rt.joint is None else
                f"kept out: jointly significant with {len(rt.joint['members']) - 1} dependent "
                f"({rt.joint['statistic']:.2f}/{rt.joint['critical']:.2f})")]
        if not listed:
            del row[1]
        t.add_row(*row)
    return t


def hypothesis_table(sr) -> Table | None:
    """The systematic errors accommodated: estimate and sigma in the clean solution,
    their re-test there, their rivals."""
    rows = [(e, rt) for e in sr.kept_out if e.hypothesis is not None
            for rt in [next((r for r in sr.retests if r.elimination is e), None)]]
    if not rows:
        return None
    t = Table(title="systematic errors accommodated (hypotheses; estimates in the clean solution)")
    for col in ("run", "hypothesis", "observations", "estimate +- sigma", "stat/crit", "clean re-test",
                "cannot be told apart from"):
        text = col in ("hypothesis", "estimate +- sigma", "cannot be told apart from")
        t.add_column(col, justify="left" if text else "right", overflow="fold" if text else "ellipsis")
    for e, rt in rows:
        h = e.hypothesis
        k, unit = h.display
        est = ", ".join(f"{n} {fmt_with_sigma(k * v, k * s)}" for n, v, s in zip(h.parameters, h.estimate, h.sigma))
        u = None if rt is None else rt.unit
        re = "-" if u is None else f"{u.statistic:.2f}/{u.critical:.2f} " + ("yes" if u.significant else "no")
        t.add_row(str(e.run), f"{h.label} ({h.type})", str(h.observations), f"{est} {unit}",
                  f"{e.statistic:.2f}/{e.critical:.2f}", re,
                  ", ".join(f"{r['label']} (rho {r['rho']:.2f})" for r in h.rivals) or "-")
    return t


def judgement_table(sr) -> Table | None:
    """The units the clean solution could not test, put back tentatively and judged
    there (:mod:`snoop.screening.reinstate`): their test then and the verdict."""
    if not sr.judgements:
        return None
    t = Table(title="put back tentatively (the clean solution could not test them) and judged")
    for col in ("after run", "unit", "stat/crit", "verdict"):
        t.add_column(col, justify="right" if col == "after run" else "left", overflow="fold")   # reasons: never cut
    for j in sr.judgements:
        u = j.unit
        stat = "-" if u is None or not np.isfinite(u.ratio) else f"{u.statistic:.2f}/{u.critical:.2f}"
        t.add_row(str(j.after_run), j.elimination.label, stat, ("back: " if j.back else "out: ") + escape(j.reason))
    return t


def not_checkable_table(sr, limit: int = 12) -> Table | None:
    rec = sr.runs[-1]
    if not rec.not_checkable:
        return None
    t = Table(title=f"not checkable (redundancy number below {sr.settings.min_redundancy}): "
                    f"{len(rec.not_checkable)} units in the final run")
    shown = sorted(rec.not_checkable, key=lambda u: u.redundancy_number)[:limit]
    sc = _scales(sr, [u.kind for u in shown])
    for col in ("observation", "r", "MDB"):
        t.add_column(sc.header(col) if col == "MDB" else col, justify="left" if col == "observation" else "right")
    for u in shown:
        t.add_row(u.label(), _f(u.redundancy_number, 3), sc.value(u.kind, u.mdb))
    return t


def ambiguity_lines(sr) -> list:
    """One line per kept-out elimination whose test cannot be told apart from others."""
    return [f"{e.label} cannot be told apart from "
            + ", ".join(f"{unit_label(a['kind'], a['group'], a['point'], a['component'])} (|rho| {a['rho']:.3f})"
                        for a in e.ambiguous_with)
            for e in sr.kept_out if e.ambiguous_with]


def print_screening(sr, console) -> None:
    for w in sr.warnings:
        console.print(f"[yellow]warning:[/yellow] {w}")
    if len(sr.final_result.parts) > 1:
        console.print(f"the block falls into {len(sr.final_result.parts)} unconnected parts, adjusted and "
                      f"tested separately: " + "; ".join(
                          f"part {p['part']}: n {p['observations']}, u {p['unknowns']}, f {p['redundancy']}"
                          for p in sr.runs[-1].parts))
    console.print(history_table(sr))
    if sr.eliminations:
        console.print(elimination_table(sr))
    if sr.retests:
        console.print(retest_table(sr))
    t = judgement_table(sr)
    if t is not None:
        console.print(t)
    t = hypothesis_table(sr)
    if t is not None:
        console.print(t)
    if sr.variance_components is not None:
        from snoop.output.variance import variance_table
        console.print(variance_table(sr.variance_components, "variance components of the clean solution"))
    for line in ambiguity_lines(sr):
        console.print(f"[yellow]ambiguous:[/yellow] {line}")
    t = not_checkable_table(sr)
    if t is not None:
        console.print(t)
    if sr.danish_weights is not None:
        low = sorted(sr.danish_weights, key=lambda w: w["weight_factor"])[:10]
        t = Table(title="Danish method: smallest final weight factors")
        for col in ("observation", "weight factor", "statistic"):
            t.add_column(col)
        for w in low:
            t.add_row(unit_label(w["kind"], w["group"], w["point"], w["component"]), f"{w['weight_factor']:.3g}",
                      f"{w['statistic']:.2f}")
        console.print(t)
    # one line, never wrapped or cut: scripts grep it
    console.print(sr.verdict(), markup=False, soft_wrap=True)
